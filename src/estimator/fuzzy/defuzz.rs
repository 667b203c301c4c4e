//! Centroid defuzzification: exact (analytic) and the two sampled rules.
//!
//! Exact mode (research note fuzzy.md §4): each fired output term, after
//! implication, is a polyline of ≤ 3 linear *pieces*. With max aggregation the
//! aggregate is the upper envelope of all pieces, piecewise linear with kinks at
//! piece ends and pairwise crossings; integrating each linear segment in
//! closed form gives the area and first moment exactly. With sum aggregation
//! it is the sum of the covering pieces (linear per segment, no crossings
//! needed). With probor it is `1 − Π(1 − lineᵢ)`, a polynomial per segment of
//! degree = number of sloped covering pieces, integrated exactly by a
//! Gauss–Legendre rule with enough nodes.

use std::sync::OnceLock;

use super::model::{SNorm, TNorm};

/// `y = m·x + q` on `[x0, x1]`; `group` identifies the contribution (term or
/// rule) it came from, so crossings are only searched between contributions.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Piece {
    pub x0: f64,
    pub x1: f64,
    pub m: f64,
    pub q: f64,
    pub group: u32,
}

/// Appends the pieces of `implication(degree, height·trapezoid(a,b,c,d))`.
#[inline]
pub(crate) fn push_pieces(
    pieces: &mut Vec<Piece>,
    [a, b, c, d]: [f64; 4],
    height: f64,
    degree: f64,
    imp: TNorm,
    group: u32,
) {
    let (top, x1, x2, rise_m, fall_m) = match imp {
        TNorm::Min => {
            let top = degree.min(height);
            let r = top / height;
            (top, a + r * (b - a), d - r * (d - c), height / (b - a), height / (d - c))
        }
        TNorm::Prod => {
            let top = degree * height;
            (top, b, c, top / (b - a), top / (d - c))
        }
    };
    if x1 > a {
        pieces.push(Piece { x0: a, x1, m: rise_m, q: -rise_m * a, group });
    }
    if x2 > x1 {
        pieces.push(Piece { x0: x1, x1: x2, m: 0.0, q: top, group });
    }
    if d > x2 {
        pieces.push(Piece { x0: x2, x1: d, m: -fall_m, q: fall_m * d, group });
    }
}

/// Area and first moment of the aggregate over `[lo, hi]`.
/// `pts` and `lines` are caller-owned scratch (cleared here, never shrunk).
pub(crate) fn exact_integrals(
    lo: f64,
    hi: f64,
    agg: SNorm,
    pieces: &[Piece],
    pts: &mut Vec<f64>,
    lines: &mut Vec<(f64, f64)>,
) -> (f64, f64) {
    pts.clear();
    pts.push(lo);
    pts.push(hi);
    for p in pieces {
        pts.push(p.x0.clamp(lo, hi));
        pts.push(p.x1.clamp(lo, hi));
    }
    if agg == SNorm::Max {
        for (i, p) in pieces.iter().enumerate() {
            for r in &pieces[i + 1..] {
                if r.group == p.group || r.m == p.m {
                    continue;
                }
                let (o0, o1) = (p.x0.max(r.x0).max(lo), p.x1.min(r.x1).min(hi));
                if o0 >= o1 {
                    continue;
                }
                let x = (r.q - p.q) / (p.m - r.m);
                if x > o0 && x < o1 {
                    pts.push(x);
                }
            }
        }
    }
    pts.sort_unstable_by(f64::total_cmp);

    let (mut area, mut moment) = (0.0, 0.0);
    for w in pts.windows(2) {
        let (u, v) = (w[0], w[1]);
        if v <= u {
            continue;
        }
        let covering = pieces.iter().filter(|p| p.x0 <= u && p.x1 >= v);
        match agg {
            SNorm::Max | SNorm::Sum => {
                let (mut yl, mut yr) = (0.0f64, 0.0f64);
                for p in covering {
                    let (a, b) = (p.m * u + p.q, p.m * v + p.q);
                    if agg == SNorm::Max {
                        yl = yl.max(a);
                        yr = yr.max(b);
                    } else {
                        yl += a;
                        yr += b;
                    }
                }
                let h = v - u;
                area += h * (yl + yr) * 0.5;
                moment += h * (u * (2.0 * yl + yr) + v * (yl + 2.0 * yr)) / 6.0;
            }
            SNorm::Probor => {
                lines.clear();
                lines.extend(covering.map(|p| (p.m, p.q)));
                if lines.is_empty() {
                    continue;
                }
                let sloped = lines.iter().filter(|l| l.0 != 0.0).count();
                // y·μ(y) has degree sloped+1; n nodes are exact up to degree 2n−1.
                let rule = gauss_legendre((sloped + 3) / 2);
                let (c, h) = ((u + v) * 0.5, (v - u) * 0.5);
                for &(t, wt) in rule {
                    let x = c + h * t;
                    let mut keep = 1.0;
                    for &(m, q) in lines.iter() {
                        keep *= 1.0 - (m * x + q);
                    }
                    let mu = 1.0 - keep;
                    area += h * wt * mu;
                    moment += h * wt * x * mu;
                }
            }
        }
    }
    (area, moment)
}

/// Largest Gauss–Legendre rule tabulated; beyond it (more than 2·MAX−3
/// overlapping sloped contributions in one segment) probor is no longer exact.
const MAX_GL: usize = 64;

/// Nodes and weights on [−1, 1] of the `n`-point Gauss–Legendre rule (n ≥ 1).
pub(crate) fn gauss_legendre(n: usize) -> &'static [(f64, f64)] {
    static TABLE: OnceLock<Vec<Vec<(f64, f64)>>> = OnceLock::new();
    let table = TABLE.get_or_init(|| (1..=MAX_GL).map(gl_rule).collect());
    &table[n.clamp(1, MAX_GL) - 1]
}

/// Newton iteration on P_n from Chebyshev-like starting guesses.
fn gl_rule(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0f64, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let (pn, pn1) = if n == 1 { (x, 1.0) } else { (p1, p0) };
            dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        if n == 1 {
            out.push((0.0, 2.0));
            break;
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

/// Σμ and Σx·μ over fuzzylite's midpoint samples.
#[inline]
pub(crate) fn midpoint_sums(lo: f64, hi: f64, n: usize, mu: impl Fn(f64) -> f64) -> (f64, f64) {
    let dx = (hi - lo) / n as f64;
    let (mut area, mut moment) = (0.0, 0.0);
    for i in 0..n {
        let x = lo + (i as f64 + 0.5) * dx;
        let y = mu(x);
        moment += y * x;
        area += y;
    }
    (area, moment)
}

/// Σμ and Σx·μ over MATLAB's `linspace(lo, hi, n)` (endpoints included).
#[inline]
pub(crate) fn discrete_sums(lo: f64, hi: f64, n: usize, mu: impl Fn(f64) -> f64) -> (f64, f64) {
    let dx = (hi - lo) / (n - 1) as f64;
    let (mut area, mut moment) = (0.0, 0.0);
    for i in 0..n {
        let x = if i == n - 1 { hi } else { lo + i as f64 * dx };
        let y = mu(x);
        moment += y * x;
        area += y;
    }
    (area, moment)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        for n in 1..=20 {
            let rule = gauss_legendre(n);
            assert_eq!(rule.len(), n);
            for deg in 0..(2 * n) {
                let got: f64 = rule.iter().map(|&(x, w)| w * x.powi(deg as i32)).sum();
                let want = if deg % 2 == 1 { 0.0 } else { 2.0 / (deg as f64 + 1.0) };
                assert!((got - want).abs() < 1e-13, "n={n} deg={deg}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn single_clipped_triangle_matches_closed_form() {
        // min(0.5, tri(0,1,2)) on [0,2]: trapezoid 0..0.5..1.5..2 at height 0.5.
        let mut pieces = Vec::new();
        push_pieces(&mut pieces, [0.0, 1.0, 1.0, 2.0], 1.0, 0.5, TNorm::Min, 0);
        let (a, m) = exact_integrals(0.0, 2.0, SNorm::Max, &pieces, &mut Vec::new(), &mut Vec::new());
        assert!((a - 0.75).abs() < 1e-15);
        assert!((m / a - 1.0).abs() < 1e-15);
    }
}

/// True when the (piecewise-linear) terms form a *chain*: ordered, only
/// neighbours overlap, and on each overlap the left term is non-increasing
/// and the right one non-decreasing (strong triangular partitions are
/// chains). Then at most two implied terms are non-zero at any point and they
/// cross at most once, which `chain_integrals` exploits.
pub(crate) fn is_chain(tz: &[[f64; 4]]) -> bool {
    tz.windows(2).all(|w| w[0][0] <= w[1][0] && w[1][0] >= w[0][2] && w[0][3] <= w[1][1])
        && tz.windows(3).all(|w| w[0][3] <= w[2][0])
}

/// An output term prepared for `chain_integrals` (reciprocal side widths
/// precomputed: ∞ for vertical sides, which never lie inside an overlap).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ChainTerm {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
    pub h: f64,
    pub inv_h: f64,
    pub ir: f64,
    pub ifl: f64,
}

impl ChainTerm {
    pub fn new([a, b, c, d]: [f64; 4], h: f64) -> ChainTerm {
        ChainTerm { a, b, c, d, h, inv_h: 1.0 / h, ir: 1.0 / (b - a), ifl: 1.0 / (d - c) }
    }

    /// (top, rise slope, fall slope magnitude, x1, x2) of the implied term.
    #[inline(always)]
    fn implied(&self, alpha: f64, imp: TNorm) -> (f64, f64, f64, f64, f64) {
        match imp {
            TNorm::Min => {
                let top = alpha.min(self.h);
                let r = top * self.inv_h;
                (
                    top,
                    self.h * self.ir,
                    self.h * self.ifl,
                    self.a + r * (self.b - self.a),
                    self.d - r * (self.d - self.c),
                )
            }
            TNorm::Prod => {
                let top = alpha * self.h;
                (top, top * self.ir, top * self.ifl, self.b, self.c)
            }
        }
    }
}

/// Area and moment of `y = m·x + q` on `[u, v] ∩ [lo, hi]`.
#[inline(always)]
fn line_seg(u: f64, v: f64, m: f64, q: f64, lo: f64, hi: f64) -> (f64, f64) {
    let (u, v) = (u.max(lo), v.min(hi));
    if v <= u {
        return (0.0, 0.0);
    }
    let (yu, yv) = (m * u + q, m * v + q);
    let h = v - u;
    (h * (yu + yv) * 0.5, h * (u * (2.0 * yu + yv) + v * (yu + 2.0 * yv)) * (1.0 / 6.0))
}

/// Area and moment of the trapezoid-shaped polygon rising from (a, 0) with
/// slope `sr` to (x1, top), flat to (x2, top), falling with slope −`sf` to
/// (d, 0), clipped to `[lo, hi]`.
#[inline(always)]
fn shape([a, x1, x2, d]: [f64; 4], top: f64, [sr, sf]: [f64; 2], lo: f64, hi: f64) -> (f64, f64) {
    let (mut ar, mut mo) = (0.0, 0.0);
    if x1 > a {
        let (p, q) = line_seg(a, x1, sr, -sr * a, lo, hi);
        ar += p;
        mo += q;
    }
    if x2 > x1 {
        let (p, q) = line_seg(x1, x2, 0.0, top, lo, hi);
        ar += p;
        mo += q;
    }
    if d > x2 {
        let (p, q) = line_seg(x2, d, -sf, sf * d, lo, hi);
        ar += p;
        mo += q;
    }
    (ar, mo)
}

/// Exact area and moment of `Σ_k implication(α_k, T_k)` over `[lo, hi]`
/// (unbounded-sum aggregation): the integral of a sum is the sum of the
/// integrals, so each implied term is integrated on its own in closed form
/// ("centre of sums"), in O(contributions) and without sorting.
pub(crate) fn sum_integrals(
    lo: f64,
    hi: f64,
    contributions: impl Iterator<Item = ([f64; 4], f64, f64)>,
    imp: TNorm,
) -> (f64, f64) {
    let (mut area, mut moment) = (0.0, 0.0);
    for (tz, h, alpha) in contributions {
        if alpha <= 0.0 || h <= 0.0 {
            continue;
        }
        let t = ChainTerm::new(tz, h);
        let (top, sr, sf, x1, x2) = t.implied(alpha, imp);
        let (a, m) = shape([t.a, x1, x2, t.d], top, [sr, sf], lo, hi);
        area += a;
        moment += m;
    }
    (area, moment)
}

/// Exact area and moment of `max_k implication(α_k, T_k)` over `[lo, hi]`
/// for a chain of terms (max aggregation), in closed form and without
/// sorting: with at most two terms non-zero anywhere,
/// `∫max = Σ∫f_k − Σ∫min(f_k−1, f_k)`, and on an overlap the minimum of the
/// left term's fall and the right term's rise, capped by the lower top, is
/// itself a triangle or trapezoid.
pub(crate) fn chain_integrals(
    lo: f64,
    hi: f64,
    terms: &[ChainTerm],
    alpha: &[f64],
    imp: TNorm,
) -> (f64, f64) {
    let (mut area, mut moment) = (0.0, 0.0);
    // (top, fall slope, d) of the previous term if it fired.
    let mut prev: Option<(f64, f64, f64)> = None;
    for (t, &al) in terms.iter().zip(alpha) {
        if al <= 0.0 {
            prev = None;
            continue;
        }
        let (top, sr, sf, x1, x2) = t.implied(al, imp);
        let (p, q) = shape([t.a, x1, x2, t.d], top, [sr, sf], lo, hi);
        area += p;
        moment += q;
        if let Some((top_j, sf_j, d_j)) = prev
            && d_j > t.a
        {
            // Tent min(rise_k, fall_j) from (a_k, 0) to (d_j, 0), capped at cap.
            let cap = top.min(top_j);
            let xc = (sr * t.a + sf_j * d_j) / (sr + sf_j);
            let yc = sr * (xc - t.a);
            let (p, q) = if yc <= cap {
                shape([t.a, xc, xc, d_j], yc, [sr, sf_j], lo, hi)
            } else {
                shape([t.a, t.a + cap / sr, d_j - cap / sf_j, d_j], cap, [sr, sf_j], lo, hi)
            };
            area -= p;
            moment -= q;
        }
        prev = Some((top, sf, t.d));
    }
    (area, moment)
}
