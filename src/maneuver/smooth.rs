//! The "smooth" reference path: the least-bending path (min Σ y''²) that keeps
//! the wheel span, plus a margin, inside every gate, with straight lead-in and
//! exit. This is how a good driver uses the lanes: the lane changes start
//! inside a gate and cross it diagonally, which lowers the lateral
//! acceleration the course asks for.
//!
//! Solved on a 0.5 m grid as a banded quadratic program (penalty active set),
//! then interpolated with a natural cubic spline (continuous curvature for
//! the driver's feed-forward).

use serde::Serialize;

use super::gate::Gate;

/// Natural cubic spline on a uniform grid.
#[derive(Debug, Clone, Serialize)]
pub struct Spline {
    pub x0: f64,
    pub h: f64,
    pub y: Vec<f64>,
    /// Second derivatives at the knots.
    pub m: Vec<f64>,
}

impl Spline {
    pub fn new(x0: f64, h: f64, y: Vec<f64>) -> Self {
        let n = y.len();
        let mut m = vec![0.0; n];
        if n >= 3 {
            // Thomas algorithm for M[i-1] + 4 M[i] + M[i+1] = 6 Δ²y / h², M[0] = M[n-1] = 0.
            let k = n - 2;
            let mut c = vec![0.0; k];
            let mut d = vec![0.0; k];
            for j in 0..k {
                let i = j + 1;
                let r = 6.0 * (y[i - 1] - 2.0 * y[i] + y[i + 1]) / (h * h);
                let denom = if j == 0 { 4.0 } else { 4.0 - c[j - 1] };
                c[j] = 1.0 / denom;
                d[j] = if j == 0 { r / denom } else { (r - d[j - 1]) / denom };
            }
            for j in (0..k).rev() {
                m[j + 1] = if j + 1 < k { d[j] - c[j] * m[j + 2] } else { d[j] };
            }
        }
        Spline { x0, h, y, m }
    }

    /// (y, y', y'') at `x`; constant beyond the ends.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        let n = self.y.len();
        if n == 0 {
            return (0.0, 0.0, 0.0);
        }
        let u = (x - self.x0) / self.h;
        if n == 1 || u <= 0.0 {
            return (self.y[0], 0.0, 0.0);
        }
        if u >= (n - 1) as f64 {
            return (self.y[n - 1], 0.0, 0.0);
        }
        let i = (u.floor() as usize).min(n - 2);
        let h = self.h;
        let (a, b) = ((i + 1) as f64 - u, u - i as f64);
        let (a, b) = (a * h, b * h);
        let (mi, mj, yi, yj) = (self.m[i], self.m[i + 1], self.y[i], self.y[i + 1]);
        let ci = yi / h - mi * h / 6.0;
        let cj = yj / h - mj * h / 6.0;
        let y = mi * a.powi(3) / (6.0 * h) + mj * b.powi(3) / (6.0 * h) + ci * a + cj * b;
        let d1 = -mi * a * a / (2.0 * h) + mj * b * b / (2.0 * h) - ci + cj;
        let d2 = (mi * a + mj * b) / h;
        (y, d1, d2)
    }
}

/// Length \[m] over which the path spreads a curvature step (see `smooth_path`).
pub const CURVATURE_RATE_LENGTH: f64 = 2.0;

/// Half-bandwidth of the path's normal matrix (third differences span 4 knots).
const HALF_BAND: usize = 3;

/// Symmetric positive-definite matrix with half-bandwidth [`HALF_BAND`].
struct Band {
    a: Vec<[f64; HALF_BAND + 1]>,
}

impl Band {
    fn new(n: usize) -> Self {
        Band { a: vec![[0.0; HALF_BAND + 1]; n] }
    }
    /// Adds w·v vᵀ for a sparse v with indices within `HALF_BAND` of each other.
    fn add(&mut self, v: &[(usize, f64)], w: f64) {
        for &(p, vp) in v {
            for &(q, vq) in v {
                if q >= p && q - p <= HALF_BAND {
                    self.a[p][q - p] += w * vp * vq;
                }
            }
        }
    }
    /// Solves A y = rhs by banded Cholesky; None if not positive definite.
    fn solve(&self, rhs: &[f64]) -> Option<Vec<f64>> {
        let n = self.a.len();
        // l[i][k]: L[i][i-k].
        let mut l = vec![[0.0f64; HALF_BAND + 1]; n];
        for i in 0..n {
            for j in i.saturating_sub(HALF_BAND)..=i {
                let mut s = self.a[j][i - j];
                for k in i.saturating_sub(HALF_BAND)..j {
                    s -= l[i][i - k] * l[j][j - k];
                }
                if i == j {
                    if s <= 0.0 || !s.is_finite() {
                        return None;
                    }
                    l[i][0] = s.sqrt();
                } else {
                    l[i][i - j] = s / l[j][0];
                }
            }
        }
        let mut z = vec![0.0; n];
        for i in 0..n {
            let mut s = rhs[i];
            for k in i.saturating_sub(HALF_BAND)..i {
                s -= l[i][i - k] * z[k];
            }
            z[i] = s / l[i][0];
        }
        let mut y = vec![0.0; n];
        for i in (0..n).rev() {
            let mut s = z[i];
            for k in i + 1..(i + HALF_BAND + 1).min(n) {
                s -= l[k][k - i] * y[k];
            }
            y[i] = s / l[i][0];
        }
        Some(y)
    }
}

struct Row {
    v: Vec<(usize, f64)>,
    lo: f64,
    hi: f64,
}

impl Row {
    fn value(&self, y: &[f64]) -> f64 {
        self.v.iter().map(|&(i, c)| c * y[i]).sum()
    }
}

/// The least-bending path through `gates` (in course order) for a car whose
/// wheel-span half-width is `half_span`, checked at the CG and `reach` ahead
/// of and behind it (small-angle: y ± reach·y'), keeping `margin` to the
/// lane limits. `guess` (a feasible-ish path) breaks ties. None when a lane
/// is too narrow for the car plus margin, or the solve fails.
pub fn smooth_path(
    gates: &[Gate],
    x_end: f64,
    half_span: f64,
    reach: f64,
    margin: f64,
    guess: impl Fn(f64) -> f64,
) -> Option<Spline> {
    let first = gates.first()?;
    let last = gates.last()?;
    let h = 0.5;
    let n = (x_end / h).ceil() as usize + 1;
    if n < 8 {
        return None;
    }
    let xs = |i: usize| i as f64 * h;
    let target: Vec<f64> = (0..n).map(|i| guess(xs(i))).collect();

    let mut base = Band::new(n);
    let mut base_rhs = vec![0.0; n];
    // Bending energy Σ (Δ²y)² plus ℓ²·Σ (Δ³y)² (scaled by h⁴ so the
    // penalties below stay well conditioned). Bending alone is not enough:
    // the reach rows constrain slopes, a slope constraint's multiplier acts
    // on a beam as a point couple, and a point couple makes the curvature
    // jump (a steering step for the driver's feed-forward). The curvature-rate
    // term spreads each such jump over about ℓ = CURVATURE_RATE_LENGTH.
    let w_rate = (CURVATURE_RATE_LENGTH / h).powi(2);
    for i in 1..n - 1 {
        base.add(&[(i - 1, 1.0), (i, -2.0), (i + 1, 1.0)], 1.0);
    }
    for i in 1..n - 2 {
        base.add(&[(i - 1, -1.0), (i, 3.0), (i + 1, -3.0), (i + 2, 1.0)], w_rate);
    }
    let eps = 1e-7;
    for (i, t) in target.iter().enumerate() {
        base.add(&[(i, 1.0)], eps);
        base_rhs[i] += eps * t;
    }
    // Straight lead-in up to the first gate, straight exit after the last.
    let w_eq = 1e6;
    for i in 0..n - 1 {
        if xs(i + 1) <= first.x_start || xs(i) >= last.x_end {
            base.add(&[(i, 1.0), (i + 1, -1.0)], w_eq);
        }
    }

    let mut rows = Vec::new();
    for i in 0..n {
        for l in [reach, 0.0, -reach] {
            let xp = xs(i) + l;
            let Some(g) = gates.iter().find(|g| xp >= g.x_start && xp <= g.x_end) else { continue };
            let (lo, hi) = (g.y_right + half_span + margin, g.y_left - half_span - margin);
            if lo > hi {
                return None;
            }
            let v = if l == 0.0 || i == 0 || i == n - 1 {
                vec![(i, 1.0)]
            } else {
                vec![(i - 1, -l / (2.0 * h)), (i, 1.0), (i + 1, l / (2.0 * h))]
            };
            rows.push(Row { v, lo, hi });
        }
    }

    // Penalty active set: pin violated constraints at their bound, release
    // those whose pin pulls the wrong way, until nothing changes.
    let rho = 1e6;
    let mut active: Vec<Option<f64>> = vec![None; rows.len()];
    let mut y = base.solve(&base_rhs)?;
    for _ in 0..200 {
        let mut changed = false;
        for (k, r) in rows.iter().enumerate() {
            let val = r.value(&y);
            match active[k] {
                Some(b) if (b == r.lo && val > r.lo + 1e-9) || (b == r.hi && val < r.hi - 1e-9) => {
                    active[k] = None;
                    changed = true;
                }
                None if val < r.lo - 1e-6 => {
                    active[k] = Some(r.lo);
                    changed = true;
                }
                None if val > r.hi + 1e-6 => {
                    active[k] = Some(r.hi);
                    changed = true;
                }
                _ => {}
            }
        }
        if !changed {
            break;
        }
        let mut m = Band { a: base.a.clone() };
        let mut rhs = base_rhs.clone();
        for (r, b) in rows.iter().zip(&active) {
            if let Some(b) = b {
                m.add(&r.v, rho);
                for &(i, c) in &r.v {
                    rhs[i] += rho * b * c;
                }
            }
        }
        y = m.solve(&rhs)?;
    }
    // Accept small penalty violations only (well below a centimetre).
    if rows.iter().any(|r| {
        let v = r.value(&y);
        v < r.lo - 5e-3 || v > r.hi + 5e-3
    }) || y.iter().any(|v| !v.is_finite())
    {
        return None;
    }
    Some(Spline::new(0.0, h, y))
}
