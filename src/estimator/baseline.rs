//! Pacejka-fit baseline (seed Eq. 9) fitted by Levenberg–Marquardt.
//!
//! The seed paper (Mendoza-Petit et al., Sensors 2019, §3.2.3, Table 2)
//! compares its fuzzy estimator with a Magic-Formula-like surface fitted to the
//! indoor rig's lateral force data:
//!
//! ```text
//! Fy = (Fz·(a·Fz) + b) · sin[C·atan{B·α − E·(B·α − atan(B·α))}] + c·Fz + d     (seed Eq. 9)
//! D  = a·Fz² + b        (peak factor, Eq. 10)
//! Sv = c·Fz + d         (vertical shift, Eq. 11)
//! ```
//!
//! This module provides
//! * [`lm`]: a general Levenberg–Marquardt least-squares solver (Marquardt
//!   scaling, Nielsen's damping update, analytic or central-difference
//!   Jacobian) and the linearised parameter covariance;
//! * [`stats`]: the Student-t / normal quantiles used for confidence bounds;
//! * [`PacejkaFit`] (the Eq. 9 model), [`fit`] (deterministic multi-start fit)
//!   and [`FitReport`] (coefficients with confidence bounds and the goodness of
//!   fit figures of the seed's Table 2, as MATLAB's curve-fitting toolbox
//!   reports them).
//!
//! **Units.** α is in **radians** throughout the API and forces are in N, so
//! `big_b` is per radian. The seed's Table 2 states B per *degree*
//! (B_deg = B_rad · π/180, see [`PacejkaFit::big_b_per_degree`]).
//!
//! **Signs.** Any sign convention of the data works: with ISO-W data (Fy < 0
//! for α > 0) the fit returns a negative peak factor D (negative `a`, `b`).
//! The model is invariant under (B, D) → (−B, −D) and (C, D) → (−C, −D); the
//! fit reports the canonical representative with B ≥ 0 and C ≥ 0.
//!
//! **Caveat on the bounds.** Like MATLAB's, the bounds are linearised (Wald)
//! bounds. For B, E and C they are only as good as the data pin the curve's
//! shape: when the data barely pass the force peak, or for E ≥ 0 shapes
//! where a competing E ≈ 1, C ≈ 2.4 minimum exists, their coverage in Monte
//! Carlo tests drops to ~65–75 % (a, b, c, d stay ≈ 95 %); with the peak well
//! inside the data (e.g. B = 25/rad, E = −1 on 0–10°) coverage is ≈ 95 %.

use serde::{Deserialize, Serialize};

pub use lm::{LeastSquaresProblem, LmOptions, LmSolution, Termination, levenberg_marquardt};
pub use stats::{normal_quantile, student_t_quantile};

/// Why a fit (or a least-squares solve) could not be carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("input lengths differ: alpha has {alpha}, fz has {fz}, fy has {fy} values")]
    LengthMismatch { alpha: usize, fz: usize, fy: usize },
    #[error("non-finite value in {field} at index {index}")]
    NonFinite { field: String, index: usize },
    #[error("{n} data points cannot determine {p} parameters with an error estimate (need n > p)")]
    TooFewPoints { n: usize, p: usize },
    #[error("degenerate data: {0}")]
    Degenerate(String),
    #[error("singular problem: {0}")]
    Singular(String),
    #[error("invalid options: {0}")]
    InvalidOptions(String),
}

impl From<FitError> for crate::Error {
    fn from(e: FitError) -> Self {
        crate::Error::Other(format!("Pacejka fit: {e}"))
    }
}

// ---------------------------------------------------------------------------
// Levenberg–Marquardt
// ---------------------------------------------------------------------------

/// A general Levenberg–Marquardt solver for `min_x Σ r_i(x)²`.
///
/// The damped Gauss–Newton step solves `(JᵀJ + μ·D) h = −Jᵀr` where `D` is
/// Marquardt's scaling, the diagonal of `JᵀJ` (kept as the running maximum
/// over the iterations, as MINPACK does, so a column that fades out cannot
/// collapse the scaling). The system is solved in the scaled variables
/// `h̃ = D^{1/2} h` by Cholesky. A trial step is accepted when the gain ratio
/// `ρ = (SSE − SSE_new) / (hᵀ(μDh − g))` is positive; μ is then updated with
/// Nielsen's rule `μ ← μ·max(1/3, 1 − (2ρ − 1)³)`, otherwise `μ ← μ·ν`,
/// `ν ← 2ν`.
///
/// Stops on (in this order of checking): an exact fit, a small scaled gradient
/// (`max_j |J_jᵀr| / (‖J_j‖·‖r‖) ≤ gtol`), a small relative step
/// (`‖D^{1/2}h‖ ≤ xtol·(‖D^{1/2}x‖ + xtol)`), a small relative cost reduction
/// (actual and predicted reductions both `≤ ftol·SSE`), the iteration cap, or
/// a damping overflow (no acceptable step can be found).
pub mod lm {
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
            let step =
                m.clone().cholesky().map(|ch| ch.solve(&rhs)).filter(|h| h.iter().all(|v| v.is_finite()));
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
            let sse_new = if first_non_finite(r_new.as_slice()).is_none() {
                r_new.norm_squared()
            } else {
                f64::INFINITY
            };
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
}

// ---------------------------------------------------------------------------
// Statistics: Student-t and normal quantiles
// ---------------------------------------------------------------------------

/// Special functions and quantiles needed for confidence bounds.
///
/// * `ln_gamma`: Lanczos (g = 7, 9 terms), |rel. error| ≲ 1e-15;
/// * [`reg_inc_beta`]: continued fraction (modified Lentz);
/// * [`reg_upper_gamma`]: series / continued fraction;
/// * [`normal_quantile`], [`student_t_quantile`]: safeguarded Newton inversion
///   of the upper-tail probability; for ν > 1e4 the Cornish–Fisher expansion
///   (Abramowitz & Stegun 26.7.5, truncation error < 1e-15 there) is used.
pub mod stats {
    use std::f64::consts::PI;

    const LANCZOS: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];

    /// ln Γ(x) for x > 0 (NaN otherwise).
    pub fn ln_gamma(x: f64) -> f64 {
        if x.is_nan() || x <= 0.0 || !x.is_finite() {
            return f64::NAN;
        }
        if x < 0.5 {
            // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
            return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
        }
        let x = x - 1.0;
        let mut a = LANCZOS[0];
        let t = x + 7.5;
        for (i, &c) in LANCZOS.iter().enumerate().skip(1) {
            a += c / (x + i as f64);
        }
        0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
    }

    /// Continued fraction for the incomplete beta function (modified Lentz).
    fn beta_cf(x: f64, a: f64, b: f64) -> f64 {
        const TINY: f64 = 1e-300;
        let qab = a + b;
        let qap = a + 1.0;
        let qam = a - 1.0;
        let mut c = 1.0;
        let mut d = 1.0 - qab * x / qap;
        if d.abs() < TINY {
            d = TINY;
        }
        d = 1.0 / d;
        let mut h = d;
        for m in 1..100_000 {
            let m = m as f64;
            let m2 = 2.0 * m;
            let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
            d = 1.0 + aa * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            h *= d * c;
            let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
            d = 1.0 + aa * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        h
    }

    /// Regularised incomplete beta function I_x(a, b), a, b > 0, x ∈ [0, 1].
    pub fn reg_inc_beta(x: f64, a: f64, b: f64) -> f64 {
        if !(a > 0.0 && b > 0.0 && (0.0..=1.0).contains(&x)) {
            return f64::NAN;
        }
        if x == 0.0 || x == 1.0 {
            return x;
        }
        let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (-x).ln_1p();
        let front = ln_front.exp();
        if x < (a + 1.0) / (a + b + 2.0) {
            front * beta_cf(x, a, b) / a
        } else {
            1.0 - front * beta_cf(1.0 - x, b, a) / b
        }
    }

    /// Regularised upper incomplete gamma Q(a, x), a > 0, x ≥ 0.
    pub fn reg_upper_gamma(a: f64, x: f64) -> f64 {
        if !(a > 0.0 && x >= 0.0) {
            return f64::NAN;
        }
        if x == 0.0 {
            return 1.0;
        }
        if x.is_infinite() {
            return 0.0;
        }
        let ln_front = -x + a * x.ln() - ln_gamma(a);
        if x < a + 1.0 {
            // Series for P(a, x).
            let mut ap = a;
            let mut sum = 1.0 / a;
            let mut del = sum;
            for _ in 0..100_000 {
                ap += 1.0;
                del *= x / ap;
                sum += del;
                if del.abs() < sum.abs() * 1e-17 {
                    break;
                }
            }
            1.0 - sum * ln_front.exp()
        } else {
            // Continued fraction for Q(a, x) (modified Lentz).
            const TINY: f64 = 1e-300;
            let mut b = x + 1.0 - a;
            let mut c = 1.0 / TINY;
            let mut d = 1.0 / b;
            let mut h = d;
            for i in 1..100_000 {
                let an = -(i as f64) * (i as f64 - a);
                b += 2.0;
                d = an * d + b;
                if d.abs() < TINY {
                    d = TINY;
                }
                c = b + an / c;
                if c.abs() < TINY {
                    c = TINY;
                }
                d = 1.0 / d;
                let del = d * c;
                h *= del;
                if (del - 1.0).abs() < 1e-16 {
                    break;
                }
            }
            ln_front.exp() * h
        }
    }

    /// Upper tail of the standard normal, 1 − Φ(z).
    pub fn normal_sf(z: f64) -> f64 {
        if z.is_nan() {
            return f64::NAN;
        }
        let q = 0.5 * reg_upper_gamma(0.5, 0.5 * z * z);
        if z >= 0.0 { q } else { 1.0 - q }
    }

    /// Upper tail of Student's t with ν degrees of freedom, P(T > t).
    /// ν = ∞ gives the normal tail.
    pub fn student_t_sf(t: f64, dof: f64) -> f64 {
        if t.is_nan() || dof.is_nan() || dof <= 0.0 {
            return f64::NAN;
        }
        if dof.is_infinite() {
            return normal_sf(t);
        }
        if t.is_infinite() {
            return if t > 0.0 { 0.0 } else { 1.0 };
        }
        let x = dof / (dof + t * t);
        let half = 0.5 * reg_inc_beta(x, 0.5 * dof, 0.5);
        if t >= 0.0 { half } else { 1.0 - half }
    }

    fn student_t_pdf(t: f64, dof: f64) -> f64 {
        if dof.is_infinite() {
            return (-0.5 * t * t).exp() / (2.0 * PI).sqrt();
        }
        let ln_c = ln_gamma(0.5 * (dof + 1.0)) - ln_gamma(0.5 * dof) - 0.5 * (dof * PI).ln();
        (ln_c - 0.5 * (dof + 1.0) * (t * t / dof).ln_1p()).exp()
    }

    /// Solves `sf(x) = q` for x ≥ 0 (q ∈ (0, ½]) by Newton steps safeguarded
    /// with bisection; `sf` is decreasing with derivative −pdf.
    fn invert_sf(q: f64, x0: f64, sf: impl Fn(f64) -> f64, pdf: impl Fn(f64) -> f64) -> f64 {
        let mut lo = 0.0;
        let mut hi = x0.max(1.0);
        let mut guard = 0;
        while sf(hi) > q && guard < 2000 {
            lo = hi;
            hi *= 2.0;
            guard += 1;
        }
        if !hi.is_finite() {
            return f64::INFINITY;
        }
        let mut x = if x0 > lo && x0 < hi { x0 } else { 0.5 * (lo + hi) };
        for _ in 0..200 {
            let f = sf(x) - q;
            if f == 0.0 {
                return x;
            }
            if f > 0.0 {
                lo = x;
            } else {
                hi = x;
            }
            let d = pdf(x);
            let mut xn = if d > 0.0 { x + f / d } else { f64::NAN };
            if !(xn > lo && xn < hi) {
                xn = 0.5 * (lo + hi);
            }
            if (xn - x).abs() <= 1e-15 * x.abs().max(1e-300) || hi - lo <= 4.0 * f64::EPSILON * hi {
                return xn;
            }
            x = xn;
        }
        x
    }

    /// Quantile of the standard normal distribution (NaN outside (0, 1),
    /// ±∞ at 0 and 1).
    pub fn normal_quantile(p: f64) -> f64 {
        if !(0.0..=1.0).contains(&p) {
            return f64::NAN;
        }
        if p == 0.0 {
            return f64::NEG_INFINITY;
        }
        if p == 1.0 {
            return f64::INFINITY;
        }
        if p < 0.5 {
            return -normal_quantile(1.0 - p);
        }
        if p == 0.5 {
            return 0.0;
        }
        let q = 1.0 - p;
        // Starting value: a logistic-type approximation, then Newton.
        let t = (-2.0 * q.ln()).sqrt();
        let x0 = t
            - (2.515_517 + 0.802_853 * t + 0.010_328 * t * t)
                / (1.0 + 1.432_788 * t + 0.189_269 * t * t + 0.001_308 * t * t * t);
        invert_sf(q, x0.max(0.0), normal_sf, |z| (-0.5 * z * z).exp() / (2.0 * PI).sqrt())
    }

    /// Cornish–Fisher expansion of the t quantile about the normal quantile z
    /// (Abramowitz & Stegun 26.7.5).
    fn t_expansion(z: f64, dof: f64) -> f64 {
        let z2 = z * z;
        let g1 = z * (z2 + 1.0) / 4.0;
        let g2 = z * ((5.0 * z2 + 16.0) * z2 + 3.0) / 96.0;
        let g3 = z * (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) / 384.0;
        let g4 = z * ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) / 92160.0;
        let v = 1.0 / dof;
        z + v * (g1 + v * (g2 + v * (g3 + v * g4)))
    }

    /// Quantile of Student's t distribution with `dof` degrees of freedom
    /// (`dof` > 0, may be non-integer; `f64::INFINITY` gives the normal
    /// quantile). Returns NaN on invalid input, ±∞ at p = 0 and 1.
    pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
        if !(0.0..=1.0).contains(&p) || dof.is_nan() || dof <= 0.0 {
            return f64::NAN;
        }
        if p == 0.0 {
            return f64::NEG_INFINITY;
        }
        if p == 1.0 {
            return f64::INFINITY;
        }
        if p < 0.5 {
            return -student_t_quantile(1.0 - p, dof);
        }
        if p == 0.5 {
            return 0.0;
        }
        let z = normal_quantile(p);
        if dof.is_infinite() {
            return z;
        }
        if dof > 1e4 {
            return t_expansion(z, dof);
        }
        let x0 = if dof >= 3.0 { t_expansion(z, dof) } else { z };
        invert_sf(1.0 - p, x0, |t| student_t_sf(t, dof), |t| student_t_pdf(t, dof))
    }
}

// ---------------------------------------------------------------------------
// The Eq. 9 model
// ---------------------------------------------------------------------------

/// Number of coefficients of Eq. 9.
pub const N_PARAMS: usize = 7;

/// Coefficient names in the order of [`PacejkaFit::params`] (the seed's
/// Table 2 order: B, E, C, a, b, c, d).
pub const PARAM_NAMES: [&str; N_PARAMS] = ["B", "E", "C", "a", "b", "c", "d"];

/// Units of the coefficients, same order.
pub const PARAM_UNITS: [&str; N_PARAMS] = ["1/rad", "-", "-", "1/N", "N", "-", "N"];

/// The seed's Eq. 9 lateral-force surface
/// `Fy = (a·Fz² + b)·sin[C·atan{B·α − E(B·α − atan(B·α))}] + c·Fz + d`.
///
/// Field ↔ seed symbol: `big_b` = B (stiffness factor, **per radian**; the
/// seed's Table 2 gives B per degree), `big_c` = C (shape factor), `big_e` = E
/// (curvature factor), `a` [1/N] and `b` [N] (peak factor D = a·Fz² + b,
/// seed Eq. 10, written there as `Fz·(a·Fz) + b`), `c` [–] and `d` [N]
/// (vertical shift Sv = c·Fz + d, seed Eq. 11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PacejkaFit {
    /// B: stiffness factor [1/rad].
    pub big_b: f64,
    /// C: shape factor [–].
    pub big_c: f64,
    /// E: curvature factor [–].
    pub big_e: f64,
    /// a: quadratic coefficient of the peak factor D = a·Fz² + b [1/N].
    pub a: f64,
    /// b: constant term of the peak factor [N].
    pub b: f64,
    /// c: load coefficient of the vertical shift Sv = c·Fz + d [–].
    pub c: f64,
    /// d: constant vertical shift [N].
    pub d: f64,
}

impl PacejkaFit {
    /// Lateral force [N] at slip angle `alpha_rad` [rad] and vertical load `fz` [N].
    pub fn eval(&self, alpha_rad: f64, fz: f64) -> f64 {
        let x = self.big_b * alpha_rad;
        let phi = x - self.big_e * (x - x.atan());
        self.peak_factor(fz) * (self.big_c * phi.atan()).sin() + self.vertical_shift(fz)
    }

    /// Peak factor D = a·Fz² + b [N] (seed Eq. 10).
    pub fn peak_factor(&self, fz: f64) -> f64 {
        self.a * fz * fz + self.b
    }

    /// Vertical shift Sv = c·Fz + d [N] (seed Eq. 11).
    pub fn vertical_shift(&self, fz: f64) -> f64 {
        self.c * fz + self.d
    }

    /// Cornering stiffness ∂Fy/∂α at α = 0: B·C·D [N/rad].
    pub fn cornering_stiffness(&self, fz: f64) -> f64 {
        self.big_b * self.big_c * self.peak_factor(fz)
    }

    /// B per degree, as the seed's Table 2 states it.
    pub fn big_b_per_degree(&self) -> f64 {
        self.big_b.to_radians()
    }

    /// Coefficients in the order of [`PARAM_NAMES`]: [B, E, C, a, b, c, d].
    pub fn params(&self) -> [f64; N_PARAMS] {
        [self.big_b, self.big_e, self.big_c, self.a, self.b, self.c, self.d]
    }

    /// Inverse of [`PacejkaFit::params`]; `None` unless exactly 7 values.
    pub fn from_params(p: &[f64]) -> Option<Self> {
        match *p {
            [big_b, big_e, big_c, a, b, c, d] => Some(Self { big_b, big_c, big_e, a, b, c, d }),
            _ => None,
        }
    }

    /// Analytic gradient ∂Fy/∂(B, E, C, a, b, c, d) at (α, Fz).
    pub fn gradient(&self, alpha_rad: f64, fz: f64) -> [f64; N_PARAMS] {
        let x = self.big_b * alpha_rad;
        let x_atan = x - x.atan();
        let phi = x - self.big_e * x_atan;
        let phi_atan = phi.atan();
        let theta = self.big_c * phi_atan;
        let (s, co) = theta.sin_cos();
        let dd = self.peak_factor(fz);
        let common = dd * co * self.big_c / (1.0 + phi * phi);
        let dphi_dx = 1.0 - self.big_e * x * x / (1.0 + x * x);
        [common * dphi_dx * alpha_rad, -common * x_atan, dd * co * phi_atan, fz * fz * s, s, fz, 1.0]
    }

    /// The equivalent representative with B ≥ 0 and C ≥ 0 (the model is
    /// invariant under (B, D) → (−B, −D) and (C, D) → (−C, −D)).
    pub fn canonical(&self) -> Self {
        let mut m = *self;
        if m.big_b < 0.0 {
            m.big_b = -m.big_b;
            m.a = -m.a;
            m.b = -m.b;
        }
        if m.big_c < 0.0 {
            m.big_c = -m.big_c;
            m.a = -m.a;
            m.b = -m.b;
        }
        m
    }

    /// Fits Eq. 9 to data; see [`fit`].
    pub fn fit(alpha: &[f64], fz: &[f64], fy: &[f64], options: &FitOptions) -> Result<FitReport, FitError> {
        fit(alpha, fz, fy, options)
    }
}

/// The Eq. 9 least-squares problem, residual = model − data.
struct Eq9Problem<'a> {
    alpha: &'a [f64],
    fz: &'a [f64],
    fy: &'a [f64],
}

impl lm::LeastSquaresProblem for Eq9Problem<'_> {
    fn n_params(&self) -> usize {
        N_PARAMS
    }
    fn n_residuals(&self) -> usize {
        self.fy.len()
    }
    fn residuals(&self, x: &[f64], out: &mut [f64]) {
        let Some(m) = PacejkaFit::from_params(x) else {
            out.fill(f64::NAN);
            return;
        };
        for (i, o) in out.iter_mut().enumerate() {
            *o = m.eval(self.alpha[i], self.fz[i]) - self.fy[i];
        }
    }
    fn jacobian(&self, x: &[f64], jac: &mut nalgebra::DMatrix<f64>) {
        let Some(m) = PacejkaFit::from_params(x) else {
            jac.fill(f64::NAN);
            return;
        };
        for i in 0..self.fy.len() {
            let gr = m.gradient(self.alpha[i], self.fz[i]);
            for (j, v) in gr.iter().enumerate() {
                jac[(i, j)] = *v;
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Fitting
// ---------------------------------------------------------------------------

/// Fit settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FitOptions {
    /// Levenberg–Marquardt settings.
    pub lm: LmOptions,
    /// Confidence level of the reported bounds (0.95 as the seed's Table 2).
    pub confidence: f64,
    /// How many of the best (diverse) points of the deterministic (B, C, E)
    /// grid are refined by LM, besides the data-derived heuristic start.
    pub grid_starts: usize,
    /// An extra user-supplied start, tried first.
    pub initial: Option<PacejkaFit>,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self { lm: LmOptions::default(), confidence: 0.95, grid_starts: 3, initial: None }
    }
}

/// One coefficient of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coefficient {
    /// Seed symbol (B, E, C, a, b, c, d).
    pub name: &'static str,
    pub unit: &'static str,
    pub value: f64,
    /// Standard error sqrt(s²·[(JᵀJ)⁻¹]_jj); +∞ if unidentifiable (JSON: null).
    pub std_error: f64,
    /// Lower confidence bound value − t·std_error.
    pub lower: f64,
    /// Upper confidence bound value + t·std_error.
    pub upper: f64,
}

/// Result of [`fit`]: the seed's Table 2 and more. Non-finite numbers
/// serialise as JSON `null`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    /// The fitted model (canonical: B ≥ 0, C ≥ 0).
    pub model: PacejkaFit,
    /// Coefficients with confidence bounds, order B, E, C, a, b, c, d.
    pub coefficients: Vec<Coefficient>,
    /// Confidence level of the bounds.
    pub confidence: f64,
    /// Student-t quantile t((1 + confidence)/2, n − p) used for the bounds.
    pub t_quantile: f64,
    /// Sum of squared errors [N²].
    pub sse: f64,
    /// 1 − SSE/SST.
    pub r_squared: f64,
    /// 1 − (SSE/(n − p)) / (SST/(n − 1)).
    pub adj_r_squared: f64,
    /// sqrt(SSE/(n − p)) [N] (as MATLAB's curve-fitting toolbox).
    pub rmse: f64,
    /// Number of data points.
    pub n: usize,
    /// Number of coefficients (7).
    pub p: usize,
    /// Residual degrees of freedom n − p.
    pub dof: usize,
    /// LM trial steps of the winning start.
    pub iterations: usize,
    /// LM trial steps summed over all starts.
    pub total_iterations: usize,
    /// Number of starts refined by LM.
    pub starts: usize,
    /// Whether LM met a convergence criterion for the winning start.
    pub converged: bool,
    pub termination: Termination,
    /// Numerical rank of the Jacobian at the solution (7 = all identifiable).
    pub jacobian_rank: usize,
    /// True when some coefficient is not identifiable (its bounds are ±∞).
    pub rank_deficient: bool,
    /// Parameter covariance s²·(JᵀJ)⁻¹, row-major, order B, E, C, a, b, c, d.
    pub covariance: Vec<Vec<f64>>,
    /// Range of the fitted slip angles [rad] (the model is unreliable outside).
    pub alpha_range: [f64; 2],
    /// Range of the fitted loads [N].
    pub fz_range: [f64; 2],
}

fn validate(alpha: &[f64], fz: &[f64], fy: &[f64], options: &FitOptions) -> Result<(), FitError> {
    if alpha.len() != fz.len() || alpha.len() != fy.len() {
        return Err(FitError::LengthMismatch { alpha: alpha.len(), fz: fz.len(), fy: fy.len() });
    }
    for (field, v) in [("alpha", alpha), ("fz", fz), ("fy", fy)] {
        if let Some(index) = v.iter().position(|x| !x.is_finite()) {
            return Err(FitError::NonFinite { field: field.into(), index });
        }
    }
    let n = fy.len();
    if n <= N_PARAMS {
        return Err(FitError::TooFewPoints { n, p: N_PARAMS });
    }
    if !(options.confidence > 0.0 && options.confidence < 1.0) {
        return Err(FitError::InvalidOptions(format!("confidence {} not in (0, 1)", options.confidence)));
    }
    let distinct = |v: &[f64]| {
        let mut s: Vec<f64> = v.to_vec();
        s.sort_by(f64::total_cmp);
        s.dedup();
        s.len()
    };
    if distinct(fz) < 2 {
        return Err(FitError::Degenerate("Eq. 9 needs at least two distinct vertical loads".into()));
    }
    if distinct(alpha) < 3 {
        return Err(FitError::Degenerate("Eq. 9 needs at least three distinct slip angles".into()));
    }
    let mean = fy.iter().sum::<f64>() / n as f64;
    if fy.iter().all(|&y| y == mean) {
        return Err(FitError::Degenerate("fy is constant".into()));
    }
    if alpha.iter().all(|&a| a == 0.0) {
        return Err(FitError::Degenerate("all slip angles are zero".into()));
    }
    Ok(())
}

/// Linear least squares for (a, b, c, d) with (B, E, C) fixed; returns the
/// full parameter vector and its SSE.
fn linear_subfit(
    alpha: &[f64],
    fz: &[f64],
    fy: &[f64],
    bec: [f64; 3],
    fz_scale: f64,
) -> Option<([f64; 7], f64)> {
    use nalgebra::{Matrix4, Vector4};
    let [big_b, big_e, big_c] = bec;
    let shape = |al: f64| {
        let x = big_b * al;
        (big_c * (x - big_e * (x - x.atan())).atan()).sin()
    };
    let mut ata = Matrix4::<f64>::zeros();
    let mut aty = Vector4::<f64>::zeros();
    let mut yty = 0.0;
    for i in 0..fy.len() {
        let s = shape(alpha[i]);
        let f = fz[i] / fz_scale;
        let row = Vector4::new(f * f * s, s, f, 1.0);
        ata += row * row.transpose();
        aty += row * fy[i];
        yty += fy[i] * fy[i];
    }
    // Column equilibration before Cholesky.
    let dg = Vector4::from_fn(|i, _| {
        let v = ata[(i, i)];
        if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 }
    });
    if dg.iter().any(|&v| v == 0.0) {
        return None;
    }
    let m = Matrix4::from_fn(|i, j| ata[(i, j)] * dg[i] * dg[j]);
    let rhs = aty.component_mul(&dg);
    let sol = m.cholesky()?.solve(&rhs).component_mul(&dg);
    let params = [big_b, big_e, big_c, sol[0] / (fz_scale * fz_scale), sol[1], sol[2] / fz_scale, sol[3]];
    // SSE of the linear least-squares solution, yᵀy − θᵀAᵀy (accurate
    // enough to rank starts, and saves a second pass over the data).
    let sse = (yty - sol.dot(&aty)).max(0.0);
    sse.is_finite().then_some((params, sse))
}

/// Groups the loads: distinct levels (gap > 2 % of the range) if there are
/// 3..=12 of them (or few distinct values), otherwise 8 equal-count bins.
/// Returns index lists.
fn load_groups(fz: &[f64]) -> Vec<Vec<usize>> {
    let mut idx: Vec<usize> = (0..fz.len()).collect();
    idx.sort_by(|&i, &j| fz[i].total_cmp(&fz[j]));
    let lo = fz[idx[0]];
    let hi = fz[idx[idx.len() - 1]];
    let gap = 0.02 * (hi - lo);
    let mut groups: Vec<Vec<usize>> = vec![vec![idx[0]]];
    for w in idx.windows(2) {
        if fz[w[1]] - fz[w[0]] > gap {
            groups.push(Vec::new());
        }
        if let Some(g) = groups.last_mut() {
            g.push(w[1]);
        }
    }
    // Continuous loads (no clear levels): equal-count bins instead.
    let mut distinct: Vec<f64> = fz.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    if groups.len() > 12 || (groups.len() < 3 && distinct.len() > 12) {
        let k = 8;
        let n = idx.len();
        groups = (0..k).map(|b| idx[b * n / k..(b + 1) * n / k].to_vec()).filter(|g| !g.is_empty()).collect();
    }
    groups
}

/// Simple least-squares line y = p0 + p1·x; None if x is constant.
fn line_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len() as f64;
    if x.len() < 2 {
        return None;
    }
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    (sxx > 0.0).then(|| {
        let p1 = sxy / sxx;
        (my - p1 * mx, p1)
    })
}

/// The brief's data-derived start: Sv from the smallest |α| per load, D from
/// the largest |Fy − Sv| per load, B from the initial slope, C = 1.3, E = 0.
fn heuristic_start(alpha: &[f64], fz: &[f64], fy: &[f64]) -> Option<[f64; 7]> {
    let groups = load_groups(fz);
    let amax = alpha.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
    let mut g_fz = Vec::new();
    let mut g_sv = Vec::new();
    let mut g_d = Vec::new();
    let mut g_k = Vec::new();
    for g in &groups {
        let mfz = g.iter().map(|&i| fz[i]).sum::<f64>() / g.len() as f64;
        let amin = g.iter().map(|&i| alpha[i].abs()).fold(f64::INFINITY, f64::min);
        let near: Vec<usize> = g.iter().copied().filter(|&i| alpha[i].abs() <= amin + 1e-12).collect();
        let sv = if amin <= 0.1 * amax {
            near.iter().map(|&i| fy[i]).sum::<f64>() / near.len() as f64
        } else {
            0.0
        };
        let (mut dpk, mut dabs) = (0.0, -1.0);
        for &i in g {
            let v = fy[i] - sv;
            if v.abs() > dabs {
                dabs = v.abs();
                dpk = v;
            }
        }
        // Initial slope through (0, Sv) on the points with |α| ≤ 30 % of the range.
        let small: Vec<usize> = g.iter().copied().filter(|&i| alpha[i].abs() <= 0.3 * amax).collect();
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for &i in &small {
            sxy += alpha[i] * (fy[i] - sv);
            sxx += alpha[i] * alpha[i];
        }
        let k = if sxx > 0.0 { sxy / sxx } else { f64::NAN };
        g_fz.push(mfz);
        g_sv.push(sv);
        // D takes the sign of the initial slope (B, C > 0).
        g_d.push(dabs * if k.is_finite() && k != 0.0 { k.signum() } else { dpk.signum() });
        g_k.push(k);
    }
    let (d, c) = line_fit(&g_fz, &g_sv).unwrap_or((g_sv[0], 0.0));
    let fz2: Vec<f64> = g_fz.iter().map(|f| f * f).collect();
    let (b, a) = line_fit(&fz2, &g_d).unwrap_or((g_d[0], 0.0));
    let mean_fz = fz.iter().sum::<f64>() / fz.len() as f64;
    let ks: Vec<(f64, f64)> =
        g_fz.iter().zip(&g_k).filter(|(_, k)| k.is_finite()).map(|(f, k)| (*f, *k)).collect();
    let k_mean =
        if ks.is_empty() { f64::NAN } else { ks.iter().map(|(_, k)| k).sum::<f64>() / ks.len() as f64 };
    let big_c = 1.3;
    let d_mean = a * mean_fz * mean_fz + b;
    let mut big_b = k_mean / (big_c * d_mean);
    if !(big_b.is_finite() && big_b > 0.0) {
        big_b = 3.0 / amax.max(1e-6);
    }
    let p = [big_b, 0.0, big_c, a, b, c, d];
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Deterministic starts: an optional user start, the heuristic start and the
/// best diverse points of a (B, C, E) grid, each completed by linear least
/// squares for (a, b, c, d).
fn starts(alpha: &[f64], fz: &[f64], fy: &[f64], options: &FitOptions) -> Vec<[f64; 7]> {
    let mut out: Vec<[f64; 7]> = Vec::new();
    if let Some(m) = options.initial {
        out.push(m.params());
    }
    if let Some(h) = heuristic_start(alpha, fz, fy) {
        out.push(h);
    }
    if options.grid_starts == 0 {
        return out;
    }
    let amax = alpha.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
    let fz_scale = fz.iter().fold(0.0_f64, |m, f| m.max(f.abs())).max(1e-12);
    let bx = [0.4, 0.7, 1.1, 1.6, 2.4, 3.5, 5.0, 7.5, 11.0, 16.0];
    let cs = [0.8, 1.1, 1.4, 1.7, 2.0];
    let es = [-1.5, -0.5, 0.0, 0.5, 0.9];
    let mut cand: Vec<([usize; 3], [f64; 7], f64)> = Vec::new();
    for (ib, &bxv) in bx.iter().enumerate() {
        for (ic, &cv) in cs.iter().enumerate() {
            for (ie, &ev) in es.iter().enumerate() {
                let bec = [bxv / amax, ev, cv];
                if let Some((p, sse)) = linear_subfit(alpha, fz, fy, bec, fz_scale) {
                    cand.push(([ib, ic, ie], p, sse));
                }
            }
        }
    }
    cand.sort_by(|a, b| a.2.total_cmp(&b.2));
    let mut chosen: Vec<[usize; 3]> = Vec::new();
    for (ix, p, _) in cand {
        if chosen.len() >= options.grid_starts {
            break;
        }
        let near = chosen.iter().any(|c| (0..3).all(|k| c[k].abs_diff(ix[k]) <= 1));
        if !near {
            chosen.push(ix);
            out.push(p);
        }
    }
    out
}

/// Fits seed Eq. 9 to (α [rad], Fz [N], Fy [N]) data by Levenberg–Marquardt
/// with the analytic Jacobian, from several deterministic starts (see
/// [`FitOptions`]), keeping the lowest SSE. Reports coefficients with
/// confidence bounds `value ± t((1+conf)/2, n−p)·sqrt(s²·[(JᵀJ)⁻¹]_jj)`,
/// s² = SSE/(n − p), and SSE, R², adjusted R², RMSE as MATLAB's fit does.
///
/// Errors: length mismatch, non-finite data, n ≤ 7, fewer than two distinct
/// loads or three distinct slip angles, constant Fy, invalid options, or no
/// start that LM could refine.
pub fn fit(alpha: &[f64], fz: &[f64], fy: &[f64], options: &FitOptions) -> Result<FitReport, FitError> {
    validate(alpha, fz, fy, options)?;
    let problem = Eq9Problem { alpha, fz, fy };
    let mut best: Option<LmSolution> = None;
    let mut last_err = None;
    let mut total_iterations = 0;
    let mut n_starts = 0;
    for x0 in starts(alpha, fz, fy, options) {
        n_starts += 1;
        match levenberg_marquardt(&problem, &x0, &options.lm) {
            Ok(sol) => {
                total_iterations += sol.iterations;
                let better = match &best {
                    None => true,
                    Some(b) => sol.sse < b.sse || (sol.sse == b.sse && sol.converged && !b.converged),
                };
                if better {
                    best = Some(sol);
                }
            }
            Err(e) => last_err = Some(e),
        }
    }
    let Some(sol) = best else {
        return Err(last_err.unwrap_or_else(|| FitError::Singular("no usable starting point".into())));
    };
    let model = PacejkaFit::from_params(&sol.x)
        .ok_or_else(|| FitError::Singular("solver returned a wrong parameter count".into()))?
        .canonical();
    let n = fy.len();
    let p = N_PARAMS;
    let dof = n - p;
    let mut jac = nalgebra::DMatrix::zeros(n, p);
    lm::LeastSquaresProblem::jacobian(&problem, &model.params(), &mut jac);
    let sse: f64 = (0..n).map(|i| (model.eval(alpha[i], fz[i]) - fy[i]).powi(2)).sum();
    let s2 = sse / dof as f64;
    let cov = lm::parameter_covariance(&jac, s2);
    let t = student_t_quantile(0.5 * (1.0 + options.confidence), dof as f64);
    let values = model.params();
    let coefficients = (0..p)
        .map(|j| {
            let se = cov.matrix[(j, j)].max(0.0).sqrt();
            Coefficient {
                name: PARAM_NAMES[j],
                unit: PARAM_UNITS[j],
                value: values[j],
                std_error: se,
                lower: values[j] - t * se,
                upper: values[j] + t * se,
            }
        })
        .collect();
    let mean = fy.iter().sum::<f64>() / n as f64;
    let sst: f64 = fy.iter().map(|y| (y - mean).powi(2)).sum();
    let r_squared = 1.0 - sse / sst;
    let adj_r_squared = 1.0 - (sse / dof as f64) / (sst / (n - 1) as f64);
    let range = |v: &[f64]| {
        [v.iter().cloned().fold(f64::INFINITY, f64::min), v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)]
    };
    Ok(FitReport {
        model,
        coefficients,
        confidence: options.confidence,
        t_quantile: t,
        sse,
        r_squared,
        adj_r_squared,
        rmse: s2.sqrt(),
        n,
        p,
        dof,
        iterations: sol.iterations,
        total_iterations,
        starts: n_starts,
        converged: sol.converged,
        termination: sol.termination,
        jacobian_rank: cov.rank,
        rank_deficient: cov.unidentified.iter().any(|&u| u),
        covariance: (0..p).map(|i| (0..p).map(|j| cov.matrix[(i, j)]).collect()).collect(),
        alpha_range: range(alpha),
        fz_range: range(fz),
    })
}

/// Formats a number with 5 significant digits, MATLAB-like exponent form
/// (`7.4350e-04`) outside [1e-3, 1e4).
fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "Inf".into() } else { "-Inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let e = x.abs().log10().floor() as i32;
    if !(-3..4).contains(&e) {
        let s = format!("{x:.4e}");
        match s.split_once('e') {
            Some((m, ex)) => {
                let (sign, digits) = match ex.strip_prefix('-') {
                    Some(d) => ('-', d),
                    None => ('+', ex),
                };
                format!("{m}e{sign}{digits:0>2}")
            }
            None => s,
        }
    } else {
        let dec = (4 - e).clamp(0, 8) as usize;
        format!("{x:.dec$}")
    }
}

impl FitReport {
    /// A Markdown rendering in the layout of the seed's Table 2.
    pub fn to_markdown(&self) -> String {
        let pct = self.confidence * 100.0;
        let mut s = String::new();
        s.push_str(&format!("| Coefficient | Value | Confidence bounds at {pct:.0} % |\n"));
        s.push_str("|---|---:|---|\n");
        for c in &self.coefficients {
            let unit = if c.unit == "-" { String::new() } else { format!(" ({})", c.unit) };
            s.push_str(&format!(
                "| {}{} | {} | ({}; {}) |\n",
                c.name,
                unit,
                fmt_num(c.value),
                fmt_num(c.lower),
                fmt_num(c.upper)
            ));
        }
        s.push('\n');
        s.push_str("| Goodness of fit | |\n|---|---:|\n");
        s.push_str(&format!("| SSE (N²) | {} |\n", fmt_num(self.sse)));
        s.push_str(&format!("| R-square | {:.4} |\n", self.r_squared));
        s.push_str(&format!("| Adjusted R-square | {:.4} |\n", self.adj_r_squared));
        s.push_str(&format!("| RMSE (N) | {} |\n", fmt_num(self.rmse)));
        s.push('\n');
        s.push_str(&format!(
            "B = {} per degree. n = {}, p = {}, ν = n − p = {}, t = {:.6}. LM {} ({:?}) after {} \
             iterations ({} starts, {} iterations in all); Jacobian rank {}/{}{}.\n",
            fmt_num(self.model.big_b_per_degree()),
            self.n,
            self.p,
            self.dof,
            self.t_quantile,
            if self.converged { "converged" } else { "did NOT converge" },
            self.termination,
            self.iterations,
            self.starts,
            self.total_iterations,
            self.jacobian_rank,
            self.p,
            if self.rank_deficient {
                " (rank deficient: unidentifiable coefficients have infinite bounds)"
            } else {
                ""
            },
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmt_num_matlab_like() {
        assert_eq!(fmt_num(7.435e-4), "7.4350e-04");
        assert_eq!(fmt_num(34.416), "34.416");
        assert_eq!(fmt_num(76990.0), "7.6990e+04");
        assert_eq!(fmt_num(-5973.0), "-5973.0");
        assert_eq!(fmt_num(f64::INFINITY), "Inf");
    }

    #[test]
    fn canonical_is_equivalent() {
        let m = PacejkaFit { big_b: -9.0, big_c: -1.4, big_e: 0.3, a: 1e-4, b: 500.0, c: 0.05, d: -20.0 };
        let k = m.canonical();
        assert!(k.big_b > 0.0 && k.big_c > 0.0);
        for al in [-0.2, -0.05, 0.0, 0.03, 0.17] {
            for fz in [300.0, 900.0] {
                assert!((m.eval(al, fz) - k.eval(al, fz)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn load_groups_levels_and_bins() {
        let fz = [250.0, 500.0, 250.0, 1000.0, 500.0, 750.0];
        assert_eq!(load_groups(&fz).len(), 4);
        let fz: Vec<f64> = (0..100).map(|i| 200.0 + 10.0 * i as f64).collect();
        assert_eq!(load_groups(&fz).len(), 8);
    }
}
