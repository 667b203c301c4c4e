//! A general Levenberg–Marquardt solver for `min_x Σ r_i(x)²`.
//!
//! The damped Gauss–Newton step solves `(JᵀJ + μ·D) h = −Jᵀr` where `D` is
//! Marquardt's scaling, the diagonal of `JᵀJ` (kept as the running maximum
//! over the iterations, as MINPACK does, so a column that fades out cannot
//! collapse the scaling). The system is solved in the scaled variables
//! `h̃ = D^{1/2} h` by Cholesky. A trial step is accepted when the gain ratio
//! `ρ = (SSE − SSE_new) / (hᵀ(μDh − g))` is positive; μ is then updated with
//! Nielsen's rule `μ ← μ·max(1/3, 1 − (2ρ − 1)³)`, otherwise `μ ← μ·ν`,
//! `ν ← 2ν`.
//!
//! Stops on (in this order of checking): an exact fit, a small scaled gradient
//! (`max_j |J_jᵀr| / (‖J_j‖·‖r‖) ≤ gtol`), a small relative step
//! (`‖D^{1/2}h‖ ≤ xtol·(‖D^{1/2}x‖ + xtol)`), a small relative cost reduction
//! (actual and predicted reductions both `≤ ftol·SSE`), the iteration cap, or
//! a damping overflow (no acceptable step can be found).
//!
//! Why not the `levenberg-marquardt` crate (MINPACK's LMDER on nalgebra):
//! measured on `itire calibrate`'s rig fits, it reaches the same minimum
//! (SSE equal within 1e-14), but the coefficients move by up to 2e-7
//! (relative) and the sweep's Pacejka cells by up to 1.5e-8, so the committed
//! estimator files would change; and its newest release (0.15) builds on
//! nalgebra 0.34 while this crate is on 0.35, which adds a second nalgebra,
//! simba, wide and safe_arch (5 crates, ~31 s of a clean build). Worth
//! revisiting once it moves to our nalgebra.

use super::FitError;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// A nonlinear least-squares problem `min_x Σ r_i(x)²`.
pub trait LeastSquaresProblem {
    /// Number of parameters p.
    fn n_params(&self) -> usize;
    /// Number of residuals n.
    fn n_residuals(&self) -> usize;
    /// Writes the n residuals at `x` into `out`. Non-finite values are
    /// allowed (the step that produced them is rejected).
    fn residuals(&self, x: &[f64], out: &mut [f64]);
    /// Writes the n × p Jacobian `∂r_i/∂x_j` at `x`. Defaults to central
    /// differences ([`central_difference_jacobian`]).
    fn jacobian(&self, x: &[f64], jac: &mut DMatrix<f64>) {
        central_difference_jacobian(self, x, jac);
    }
    /// Typical magnitude of parameter `j`, used for the finite-difference
    /// step when `x_j` is near zero.
    fn param_scale(&self, _j: usize) -> f64 {
        1.0
    }
}

/// Central-difference Jacobian with step `h_j = ε^{1/3}·max(|x_j|, scale_j)`
/// (the step is made exactly representable: `h = (x + h) − x`).
pub fn central_difference_jacobian<P: LeastSquaresProblem + ?Sized>(
    problem: &P,
    x: &[f64],
    jac: &mut DMatrix<f64>,
) {
    let n = problem.n_residuals();
    let p = problem.n_params();
    if jac.shape() != (n, p) {
        *jac = DMatrix::zeros(n, p);
    }
    let mut xt = x.to_vec();
    let mut rp = vec![0.0; n];
    let mut rm = vec![0.0; n];
    let cbrt_eps = f64::EPSILON.cbrt();
    for j in 0..p.min(x.len()) {
        let scale = problem.param_scale(j).abs();
        let h0 = cbrt_eps * x[j].abs().max(if scale > 0.0 { scale } else { 1.0 });
        let xp = x[j] + h0;
        let xm = x[j] - h0;
        let h2 = xp - xm;
        xt[j] = xp;
        problem.residuals(&xt, &mut rp);
        xt[j] = xm;
        problem.residuals(&xt, &mut rm);
        xt[j] = x[j];
        for i in 0..n {
            jac[(i, j)] = (rp[i] - rm[i]) / h2;
        }
    }
}

/// Solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LmOptions {
    /// Maximum number of trial steps (accepted or rejected).
    pub max_iterations: usize,
    /// Relative step tolerance (scaled norm).
    pub xtol: f64,
    /// Relative cost-reduction tolerance.
    pub ftol: f64,
    /// Scaled-gradient tolerance (cosine between residual and columns of J).
    pub gtol: f64,
    /// Initial damping μ₀ (dimensionless thanks to Marquardt scaling).
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self { max_iterations: 500, xtol: 1e-10, ftol: 1e-12, gtol: 1e-10, initial_damping: 1e-3 }
    }
}

impl LmOptions {
    fn validate(&self) -> Result<(), FitError> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(self.xtol) && ok(self.ftol) && ok(self.gtol)) {
            return Err(FitError::InvalidOptions("tolerances must be finite and ≥ 0".into()));
        }
        if !(self.initial_damping.is_finite() && self.initial_damping > 0.0) {
            return Err(FitError::InvalidOptions("initial_damping must be finite and > 0".into()));
        }
        Ok(())
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// All residuals are exactly zero.
    ExactFit,
    /// The scaled gradient is below `gtol`.
    Gradient,
    /// The relative step is below `xtol`.
    SmallStep,
    /// The relative cost reduction is below `ftol`.
    SmallCostReduction,
    /// The iteration cap was reached.
    MaxIterations,
    /// No acceptable step could be found (damping overflowed).
    DampingOverflow,
}

impl Termination {
    /// True for the four convergence criteria.
    pub fn converged(self) -> bool {
        matches!(self, Self::ExactFit | Self::Gradient | Self::SmallStep | Self::SmallCostReduction)
    }
}

/// The solver's result.
#[derive(Debug, Clone)]
pub struct LmSolution {
    /// Parameters at the solution.
    pub x: Vec<f64>,
    /// Residuals at `x`.
    pub residuals: Vec<f64>,
    /// Jacobian at `x` (n × p).
    pub jacobian: DMatrix<f64>,
    /// Sum of squared residuals at `x`.
    pub sse: f64,
    /// Trial steps taken (accepted and rejected).
    pub iterations: usize,
    /// Residual evaluations (Jacobian evaluations not counted).
    pub evaluations: usize,
    pub termination: Termination,
    pub converged: bool,
}

fn first_non_finite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

/// Minimises `Σ r_i(x)²` from `x0`.
///
/// Errors (never panics): wrong `x0` length, p = 0, n < p, invalid
/// options, non-finite `x0`, residuals or Jacobian at `x0`, or a Jacobian
/// column that is identically zero at `x0` (a parameter without influence:
/// singular problem). Hitting the iteration cap is not an error: the best
/// point so far is returned with `converged = false`.
pub fn levenberg_marquardt<P: LeastSquaresProblem + ?Sized>(
    problem: &P,
    x0: &[f64],
    opts: &LmOptions,
) -> Result<LmSolution, FitError> {
    let n = problem.n_residuals();
    let p = problem.n_params();
    opts.validate()?;
    if p == 0 {
        return Err(FitError::InvalidOptions("the problem has no parameters".into()));
    }
    if x0.len() != p {
        return Err(FitError::InvalidOptions(format!(
            "initial guess has {} values, the problem {p} parameters",
            x0.len()
        )));
    }
    if n < p {
        return Err(FitError::TooFewPoints { n, p });
    }
    if let Some(index) = first_non_finite(x0) {
        return Err(FitError::NonFinite { field: "initial guess".into(), index });
    }
    let mut x = DVector::from_column_slice(x0);
    let mut r = DVector::zeros(n);
    problem.residuals(x.as_slice(), r.as_mut_slice());
    if let Some(index) = first_non_finite(r.as_slice()) {
        return Err(FitError::NonFinite { field: "residuals at the initial guess".into(), index });
    }
    let mut sse = r.norm_squared();
    let mut jac = DMatrix::zeros(n, p);
    problem.jacobian(x.as_slice(), &mut jac);
    if jac.shape() != (n, p) {
        return Err(FitError::InvalidOptions("jacobian has the wrong shape".into()));
    }
    if let Some(index) = first_non_finite(jac.as_slice()) {
        return Err(FitError::NonFinite { field: "jacobian at the initial guess".into(), index });
    }
    let mut jtj = jac.tr_mul(&jac);
    let mut g = jac.tr_mul(&r);
    let mut diag = DVector::from_fn(p, |j, _| jtj[(j, j)]);
    if let Some(j) = diag.iter().position(|&d| d <= 0.0) {
        return Err(FitError::Singular(format!(
            "parameter {j} has no influence on the residuals at the initial guess"
        )));
    }
    let mut mu = opts.initial_damping;
    let mut nu = 2.0;
    let mut iterations = 0;
    let mut evaluations = 1;
    let mut r_new = DVector::zeros(n);
    let mut jac_new = DMatrix::zeros(n, p);
    let mut m = DMatrix::zeros(p, p);
    let termination = loop {
        if sse == 0.0 {
            break Termination::ExactFit;
        }
        let rnorm = sse.sqrt();
        let gmax = (0..p).map(|j| g[j].abs() / (diag[j].sqrt() * rnorm)).fold(0.0, f64::max);
        if gmax <= opts.gtol {
            break Termination::Gradient;
        }
        if iterations >= opts.max_iterations {
            break Termination::MaxIterations;
        }
        iterations += 1;
        // Scaled damped normal equations: (S JᵀJ S + μ I) h̃ = −S g, h = S h̃.
        let s = diag.map(|d| 1.0 / d.sqrt());
        for i in 0..p {
            for j in 0..p {
                m[(i, j)] = jtj[(i, j)] * s[i] * s[j];
            }
            m[(i, i)] += mu;
        }
        let rhs = DVector::from_fn(p, |i, _| -g[i] * s[i]);
        let step = m.clone().cholesky().map(|ch| ch.solve(&rhs)).filter(|h| h.iter().all(|v| v.is_finite()));
        let Some(ht) = step else {
            mu *= nu;
            nu *= 2.0;
            if mu.is_nan() || mu >= 1e32 {
                break Termination::DampingOverflow;
            }
            continue;
        };
        let h = ht.component_mul(&s);
        let xs_norm = (0..p).map(|j| diag[j] * x[j] * x[j]).sum::<f64>().sqrt();
        if ht.norm() <= opts.xtol * (xs_norm + opts.xtol) {
            break Termination::SmallStep;
        }
        let x_new = &x + &h;
        problem.residuals(x_new.as_slice(), r_new.as_mut_slice());
        evaluations += 1;
        let sse_new =
            if first_non_finite(r_new.as_slice()).is_none() { r_new.norm_squared() } else { f64::INFINITY };
        let pred = (0..p).map(|j| h[j] * (mu * diag[j] * h[j] - g[j])).sum::<f64>();
        let actual = sse - sse_new;
        let rho = if pred > 0.0 && sse_new.is_finite() { actual / pred } else { -1.0 };
        let mut accepted = false;
        if rho > 0.0 {
            problem.jacobian(x_new.as_slice(), &mut jac_new);
            if jac_new.shape() == (n, p) && first_non_finite(jac_new.as_slice()).is_none() {
                accepted = true;
            }
        }
        if accepted {
            let old = sse;
            x = x_new;
            std::mem::swap(&mut r, &mut r_new);
            std::mem::swap(&mut jac, &mut jac_new);
            sse = sse_new;
            jtj = jac.tr_mul(&jac);
            g = jac.tr_mul(&r);
            for j in 0..p {
                diag[j] = diag[j].max(jtj[(j, j)]);
            }
            let t = 2.0 * rho - 1.0;
            mu = (mu * (1.0_f64 / 3.0).max(1.0 - t * t * t)).max(1e-20);
            nu = 2.0;
            if actual <= opts.ftol * old && pred <= opts.ftol * old {
                break Termination::SmallCostReduction;
            }
        } else {
            mu *= nu;
            nu *= 2.0;
            if mu.is_nan() || mu >= 1e32 {
                break Termination::DampingOverflow;
            }
        }
    };
    Ok(LmSolution {
        x: x.as_slice().to_vec(),
        residuals: r.as_slice().to_vec(),
        jacobian: jac,
        sse,
        iterations,
        evaluations,
        converged: termination.converged(),
        termination,
    })
}

/// Linearised covariance of the parameters.
#[derive(Debug, Clone)]
pub struct Covariance {
    /// `σ²·(JᵀJ)⁻¹` (p × p). Rows/columns of unidentifiable parameters hold
    /// +∞ on the diagonal and NaN elsewhere.
    pub matrix: DMatrix<f64>,
    /// Numerical rank of J.
    pub rank: usize,
    /// Per parameter: true when it lies in the (numerical) null space of J.
    pub unidentified: Vec<bool>,
}

/// `σ²·(JᵀJ)⁻¹` computed stably: columns of J are scaled to unit norm, a
/// QR factorisation reduces it to the p × p factor R, and the SVD of R gives
/// the pseudo-inverse. Singular values below `σ_max·max(n, p)·ε` are
/// treated as zero; parameters with a component above 1e-6 along such a
/// null direction are reported as unidentified (infinite variance).
pub fn parameter_covariance(jac: &DMatrix<f64>, sigma2: f64) -> Covariance {
    let (n, p) = jac.shape();
    let mut unidentified = vec![false; p];
    let mut scale = vec![0.0; p];
    let mut js = jac.clone();
    for j in 0..p {
        let c = jac.column(j).norm();
        if c > 0.0 && c.is_finite() {
            scale[j] = 1.0 / c;
            js.column_mut(j).scale_mut(1.0 / c);
        } else {
            unidentified[j] = true;
            js.column_mut(j).fill(0.0);
        }
    }
    let finite = js.iter().all(|v| v.is_finite());
    let r = if n > p && finite { js.qr().r() } else { js };
    let svd =
        if finite { nalgebra::linalg::SVD::try_new(r, false, true, f64::EPSILON, 10_000) } else { None };
    let mut cov_s = DMatrix::<f64>::zeros(p, p);
    let mut rank = 0;
    match svd.as_ref().and_then(|s| s.v_t.as_ref().map(|vt| (s, vt))) {
        Some((svd, vt)) => {
            let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
            let tol = smax * (n.max(p) as f64) * f64::EPSILON;
            for (k, &sk) in svd.singular_values.iter().enumerate() {
                if sk > tol && smax > 0.0 {
                    rank += 1;
                    let inv = 1.0 / (sk * sk);
                    for i in 0..p {
                        for j in 0..p {
                            cov_s[(i, j)] += vt[(k, i)] * vt[(k, j)] * inv;
                        }
                    }
                } else {
                    for (j, u) in unidentified.iter_mut().enumerate() {
                        if vt[(k, j)].abs() > 1e-6 {
                            *u = true;
                        }
                    }
                }
            }
        }
        None => unidentified.iter_mut().for_each(|u| *u = true),
    }
    let mut matrix = DMatrix::<f64>::zeros(p, p);
    for i in 0..p {
        for j in 0..p {
            matrix[(i, j)] = if unidentified[i] || unidentified[j] {
                if i == j { f64::INFINITY } else { f64::NAN }
            } else {
                cov_s[(i, j)] * scale[i] * scale[j] * sigma2
            };
        }
    }
    Covariance { matrix, rank, unidentified }
}
