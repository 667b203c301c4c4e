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
//! * [`stats`]: the Student-t quantile of the confidence bounds (on statrs's
//!   distribution functions);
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
pub use stats::student_t_quantile;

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

pub mod lm;
pub mod stats;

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
/// (curvature factor), `a` [1/N] and `b` \[N] (peak factor D = a·Fz² + b,
/// seed Eq. 10, written there as `Fz·(a·Fz) + b`), `c` [–] and `d` \[N]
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
    /// b: constant term of the peak factor \[N].
    pub b: f64,
    /// c: load coefficient of the vertical shift Sv = c·Fz + d [–].
    pub c: f64,
    /// d: constant vertical shift \[N].
    pub d: f64,
}

impl PacejkaFit {
    /// Lateral force \[N] at slip angle `alpha_rad` \[rad] and vertical load `fz` \[N].
    pub fn eval(&self, alpha_rad: f64, fz: f64) -> f64 {
        let x = self.big_b * alpha_rad;
        let phi = x - self.big_e * (x - x.atan());
        self.peak_factor(fz) * (self.big_c * phi.atan()).sin() + self.vertical_shift(fz)
    }

    /// Peak factor D = a·Fz² + b \[N] (seed Eq. 10).
    pub fn peak_factor(&self, fz: f64) -> f64 {
        self.a * fz * fz + self.b
    }

    /// Vertical shift Sv = c·Fz + d \[N] (seed Eq. 11).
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
    /// Sum of squared errors \[N²].
    pub sse: f64,
    /// 1 − SSE/SST.
    pub r_squared: f64,
    /// 1 − (SSE/(n − p)) / (SST/(n − 1)).
    pub adj_r_squared: f64,
    /// sqrt(SSE/(n − p)) \[N] (as MATLAB's curve-fitting toolbox).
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
    /// Range of the fitted slip angles \[rad] (the model is unreliable outside).
    pub alpha_range: [f64; 2],
    /// Range of the fitted loads \[N].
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

/// Fits seed Eq. 9 to (α \[rad], Fz \[N], Fy \[N]) data by Levenberg–Marquardt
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
