//! First-order Takagi–Sugeno blocks on coarse grids, fitted in one linear
//! least-squares solve.
//!
//! Each normalized input (`[-1, 1]`) gets a strong partition of triangles
//! whose peaks `p_{i,0} = -1 < … < p_{i,n-1} = 1` sit part-way between a
//! uniform spacing, the data's quantiles (more terms where the data are
//! dense) and where the target bends along the input. A rule per grid cell (corner) `k`, product conjunction, and a
//! linear consequent written about the rule's corner:
//! `y_k(x) = v_k + Σ_i g_{k,i} (x_i − p_{k,i})`. The weighted average is
//! `y(x) = Σ_k w_k(x) y_k(x)` with the multilinear weights `w_k` (Σ w_k = 1),
//! linear in the unknowns `(v_k, g_k)`: one ridge/smoothness-regularized
//! least-squares solve fits them. `v_k` is the block's value at corner `k`;
//! a gradient field that is the same at every corner adds nothing
//! (`Σ_k w_k (x − p_k) = 0`), so the `g_k` only bend the surface inside the
//! cells (a quadratic bump `t(1 − t)·h·(g_0 − g_1)` along an edge).
//!
//! The penalty: second differences of `v` along each axis (divided
//! differences on the non-uniform grid, scaled to the local spacing, so a
//! multilinear surface is free) and first differences of `g` along each axis;
//! a tiny ridge makes the system definite. The exported term is MATLAB's /
//! fuzzylite's `linear` `[a_1 … a_n c]` with `a_i = g_{k,i}`,
//! `c = v_k − Σ_i g_{k,i} p_{k,i}`, rounded to [`COEFFICIENT_QUANTUM`].

use crate::error::{Error, Result};
use crate::estimator::fuzzy::{
    Connective, Defuzz, EngineDef, InputVariable, NoRule, OutputVariable, Proposition, Rule, SNorm, TNorm,
    Term, strong_partition,
};

/// The exported coefficients are multiples of this (normalized units): the
/// files stay short, and the rounding moves an output by at most
/// `(1 + n)·5e-6` of the normalized calibration range.
pub const COEFFICIENT_QUANTUM: f64 = 1e-5;

/// How a first-order block is laid out and fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderSettings {
    /// Terms per input (≥ 2 each).
    pub terms: Vec<usize>,
    /// Linear consequents (first order); false: constants, the corner
    /// values alone (zero order: the multilinear interpolation of the `v_k`).
    pub linear: bool,
    /// Share of a term peak's position taken from the data's quantiles
    /// (0: uniform; 1: at the quantiles).
    pub quantile_share: f64,
    /// Share taken from where the data bend: the quantiles of a density
    /// ∝ √|y''| of the binned mean of the target along the input.
    pub curvature_share: f64,
    /// Weight of the second differences of the corner values.
    pub smoothness: f64,
    /// Weight of the first differences of the corner gradients.
    pub gradient_smoothness: f64,
    /// Weight of the first differences of the corner values: keeps the
    /// block flat across the data where they lie on a thin manifold of a
    /// coarse cell (there the corners are extrapolations, and without it the
    /// surface may slope steeply off the manifold, amplifying feature noise).
    pub flatness: f64,
    /// Ridge on every unknown (only to make the system definite).
    pub ridge: f64,
    /// Further ridge on the corner gradients: pulls the block toward the
    /// multilinear interpolation of its corner values where the data allow.
    pub gradient_ridge: f64,
}

/// Term peaks of one normalized input column: `n` points from −1 to 1,
/// `quantile_share` of the way from uniform spacing to the column's
/// quantiles and `curvature_share` to where the targets `ys` bend along it.
pub fn term_peaks(
    column: &[f64],
    ys: &[f64],
    n: usize,
    quantile_share: f64,
    curvature_share: f64,
) -> Vec<f64> {
    let mut sorted: Vec<f64> = column.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
    sorted.sort_by(f64::total_cmp);
    let quantile = |q: f64| -> f64 {
        if sorted.is_empty() {
            return -1.0 + 2.0 * q;
        }
        let pos = q * (sorted.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos - pos.floor());
        let j = (i + 1).min(sorted.len() - 1);
        sorted[i] + f * (sorted[j] - sorted[i])
    };
    let bend = if curvature_share > 0.0 { bend_quantiles(column, ys) } else { Vec::new() };
    let mut peaks: Vec<f64> = (0..n)
        .map(|j| {
            let q = j as f64 / (n - 1) as f64;
            let at_bend = if bend.is_empty() { -1.0 + 2.0 * q } else { interpolate(&bend, q) };
            (1.0 - quantile_share - curvature_share) * (-1.0 + 2.0 * q)
                + quantile_share * quantile(q)
                + curvature_share * at_bend
        })
        .collect();
    peaks[0] = -1.0;
    peaks[n - 1] = 1.0;
    // Keep every spacing at least a fifth of the uniform one (repeated
    // data values would otherwise stack peaks).
    let min_gap = 0.4 / (n - 1) as f64;
    for j in 1..n {
        peaks[j] = peaks[j].max(peaks[j - 1] + min_gap);
    }
    for j in (0..n - 1).rev() {
        peaks[j] = peaks[j].min(peaks[j + 1] - min_gap);
    }
    peaks[0] = -1.0;
    peaks.iter().map(|&p| quantize(p)).collect()
}

/// Bins of the bend density along an input.
const BEND_BINS: usize = 48;

/// The inverse CDF, at `BEND_BINS + 1` evenly spaced probabilities, of a
/// density on [−1, 1] ∝ √|second divided difference| of the mean of `ys`
/// per bin of `column` (smoothed over neighbouring bins, with a floor of a
/// tenth of its mean so that no stretch is left without terms).
fn bend_quantiles(column: &[f64], ys: &[f64]) -> Vec<f64> {
    let width = 2.0 / BEND_BINS as f64;
    let (mut sum, mut count) = (vec![0.0; BEND_BINS], vec![0usize; BEND_BINS]);
    for (&x, &y) in column.iter().zip(ys) {
        let b = (((x.clamp(-1.0, 1.0) + 1.0) / width) as usize).min(BEND_BINS - 1);
        sum[b] += y;
        count[b] += 1;
    }
    let filled: Vec<(f64, f64)> = (0..BEND_BINS)
        .filter(|&b| count[b] > 0)
        .map(|b| (-1.0 + (b as f64 + 0.5) * width, sum[b] / count[b] as f64))
        .collect();
    let mut raw = vec![0.0; BEND_BINS];
    for w in filled.windows(3) {
        let [(x0, y0), (x1, y1), (x2, y2)] = [w[0], w[1], w[2]];
        let d2 = 2.0 * ((y2 - y1) / (x2 - x1) - (y1 - y0) / (x1 - x0)) / (x2 - x0);
        let b = (((x1 + 1.0) / width) as usize).min(BEND_BINS - 1);
        raw[b] = d2.abs().sqrt();
    }
    let smooth: Vec<f64> = (0..BEND_BINS)
        .map(|b| {
            let lo = b.saturating_sub(2);
            let hi = (b + 3).min(BEND_BINS);
            raw[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    let mean = smooth.iter().sum::<f64>() / BEND_BINS as f64;
    if !(mean > 0.0 && mean.is_finite()) {
        return Vec::new();
    }
    let density: Vec<f64> = smooth.iter().map(|d| d.max(0.1 * mean)).collect();
    let total: f64 = density.iter().sum();
    // Cumulative probability at each bin edge, then inverted at even steps.
    let mut edges = vec![(0.0, -1.0)];
    let mut acc = 0.0;
    for (b, d) in density.iter().enumerate() {
        acc += d / total;
        edges.push((acc, -1.0 + (b + 1) as f64 * width));
    }
    (0..=BEND_BINS)
        .map(|k| {
            let q = k as f64 / BEND_BINS as f64;
            let i = edges.partition_point(|e| e.0 < q).clamp(1, edges.len() - 1);
            let ((q0, x0), (q1, x1)) = (edges[i - 1], edges[i]);
            if q1 > q0 { x0 + (q - q0) / (q1 - q0) * (x1 - x0) } else { x1 }
        })
        .collect()
}

/// `table` (values at evenly spaced points of [0, 1]) read at `q`.
fn interpolate(table: &[f64], q: f64) -> f64 {
    let pos = q.clamp(0.0, 1.0) * (table.len() - 1) as f64;
    let i = (pos.floor() as usize).min(table.len() - 2);
    table[i] + (pos - i as f64) * (table[i + 1] - table[i])
}

/// The double nearest to `v` rounded to [`COEFFICIENT_QUANTUM`] (a short
/// decimal in the files).
fn quantize(v: f64) -> f64 {
    let digits = (-COEFFICIENT_QUANTUM.log10()).round() as usize;
    format!("{v:.digits$}").parse().unwrap_or(v)
}

/// The grid: peaks per input, row-major strides and the cell count.
struct Grid {
    peaks: Vec<Vec<f64>>,
    strides: Vec<usize>,
    cells: usize,
}

impl Grid {
    fn new(peaks: Vec<Vec<f64>>) -> Grid {
        let mut strides = vec![0; peaks.len()];
        let mut cells = 1;
        for i in (0..peaks.len()).rev() {
            strides[i] = cells;
            cells *= peaks[i].len();
        }
        Grid { peaks, strides, cells }
    }

    /// Term index of corner `cell` along input `i`.
    fn index(&self, cell: usize, i: usize) -> usize {
        (cell / self.strides[i]) % self.peaks[i].len()
    }

    /// The corners `x` fires and their multilinear weights (Σ = 1).
    fn corners(&self, x: &[f64], out: &mut Vec<(usize, f64)>) {
        out.clear();
        out.push((0, 1.0));
        for (i, p) in self.peaks.iter().enumerate() {
            let xi = x[i].clamp(-1.0, 1.0);
            let lo = p.partition_point(|&b| b <= xi).saturating_sub(1).min(p.len() - 2);
            let f = ((xi - p[lo]) / (p[lo + 1] - p[lo])).clamp(0.0, 1.0);
            let len = out.len();
            for k in 0..len {
                let (c, w) = out[k];
                out[k] = (c + lo * self.strides[i], w * (1.0 - f));
                out.push((c + (lo + 1) * self.strides[i], w * f));
            }
        }
        out.retain(|&(_, w)| w > 0.0);
    }
}

/// Fits a first-order block on normalized columns `cols` (one per input)
/// and targets `ys`; returns its definition (inputs `names`, output `output`).
pub fn fit_first_order(
    names: &[&str],
    output: &str,
    cols: &[&[f64]],
    ys: &[f64],
    settings: &FirstOrderSettings,
) -> Result<EngineDef> {
    use nalgebra::{DMatrix, DVector};
    let n = names.len();
    if n == 0 || cols.len() != n || settings.terms.len() != n || settings.terms.iter().any(|&t| t < 2) {
        return Err(Error::Other(format!(
            "first-order block `{output}`: {n} inputs, {} columns, terms {:?} (≥ 2 each)",
            cols.len(),
            settings.terms
        )));
    }
    let grid = Grid::new(
        cols.iter()
            .zip(&settings.terms)
            .map(|(c, &t)| term_peaks(c, ys, t, settings.quantile_share, settings.curvature_share))
            .collect(),
    );
    // Unknowns per corner: v, then the gradient (first order only).
    let slopes = if settings.linear { n } else { 0 };
    let per = 1 + slopes;
    let unknowns = grid.cells * per;
    let mut ata = DMatrix::<f64>::zeros(unknowns, unknowns);
    let mut aty = DVector::<f64>::zeros(unknowns);
    let mut corners = Vec::new();
    let mut entries: Vec<(usize, f64)> = Vec::new();
    let mut x = vec![0.0; n];
    for (k, &y) in ys.iter().enumerate() {
        for i in 0..n {
            x[i] = cols[i][k].clamp(-1.0, 1.0);
        }
        grid.corners(&x, &mut corners);
        entries.clear();
        for &(c, w) in &corners {
            entries.push((c * per, w));
            for (i, xi) in x.iter().enumerate().take(slopes) {
                entries.push((c * per + 1 + i, w * (xi - grid.peaks[i][grid.index(c, i)])));
            }
        }
        for &(a, wa) in &entries {
            aty[a] += wa * y;
            for &(b, wb) in &entries {
                ata[(a, b)] += wa * wb;
            }
        }
    }
    // Penalty rows r (Σ coefficient·unknown), added as rᵀr·smoothness.
    let mut add_row = |weight: f64, row: &[(usize, f64)]| {
        for &(a, ca) in row {
            for &(b, cb) in row {
                ata[(a, b)] += weight * ca * cb;
            }
        }
    };
    for cell in 0..grid.cells {
        for i in 0..n {
            let p = &grid.peaks[i];
            let j = grid.index(cell, i);
            let s = grid.strides[i];
            if j + 1 < p.len() {
                // Gradient components change little from corner to corner.
                let h = p[j + 1] - p[j];
                for m in 0..slopes {
                    add_row(
                        settings.gradient_smoothness,
                        &[(cell * per + 1 + m, h), ((cell + s) * per + 1 + m, -h)],
                    );
                }
            }
            if j + 1 < p.len() && settings.flatness > 0.0 {
                add_row(settings.flatness, &[(cell * per, 1.0), ((cell + s) * per, -1.0)]);
            }
            if j > 0 && j + 1 < p.len() {
                // Second divided difference of v, times the mean spacing².
                let (hl, hr) = (p[j] - p[j - 1], p[j + 1] - p[j]);
                let hm = 0.5 * (hl + hr);
                let (l, r) = (hm / hl, hm / hr);
                add_row(
                    settings.smoothness,
                    &[((cell - s) * per, l), (cell * per, -(l + r)), ((cell + s) * per, r)],
                );
            }
        }
    }
    for a in 0..unknowns {
        ata[(a, a)] += settings.ridge + if a % per == 0 { 0.0 } else { settings.gradient_ridge };
    }
    let solution = ata
        .cholesky()
        .map(|ch| ch.solve(&aty))
        .ok_or_else(|| Error::Other(format!("first-order block `{output}`: singular normal equations")))?;
    let round = quantize;
    let mut out_terms = Vec::with_capacity(grid.cells);
    let mut rules = Vec::with_capacity(grid.cells);
    let mut bound = 1.0f64;
    for cell in 0..grid.cells {
        let v = solution[cell * per];
        let term = if settings.linear {
            let g: Vec<f64> = (0..n).map(|i| solution[cell * per + 1 + i]).collect();
            let c = v - (0..n).map(|i| g[i] * grid.peaks[i][grid.index(cell, i)]).sum::<f64>();
            let mut coefs: Vec<f64> = g.iter().copied().map(round).collect();
            coefs.push(round(c));
            // The largest |y_k| on [-1, 1]ⁿ bounds the output (a weighted average).
            bound = bound.max(coefs[n].abs() + coefs[..n].iter().map(|a| a.abs()).sum::<f64>());
            Term::linear(format!("r{cell}"), &coefs).ok_or_else(|| {
                Error::Other(format!("first-order block `{output}`: {n} inputs is too many"))
            })?
        } else {
            bound = bound.max(round(v).abs());
            Term::constant(format!("r{cell}"), round(v))
        };
        out_terms.push(term);
        rules.push(Rule {
            antecedent: (0..n)
                .map(|i| Proposition { input: i, term: grid.index(cell, i), negated: false })
                .collect(),
            connective: Connective::And,
            consequent: vec![(0, cell)],
            weight: 1.0,
        });
    }
    // The output range only has to hold every value the block can give.
    let span = bound.max(2.0).ceil();
    Ok(EngineDef {
        name: output.to_string(),
        inputs: names
            .iter()
            .zip(&grid.peaks)
            .map(|(name, p)| InputVariable {
                name: name.to_string(),
                min: -1.0,
                max: 1.0,
                lock_range: true,
                terms: strong_partition("t", p),
            })
            .collect(),
        outputs: vec![OutputVariable {
            name: output.to_string(),
            min: -span,
            max: span,
            lock_range: true,
            terms: out_terms,
            aggregation: SNorm::Sum,
            defuzz: Defuzz::WeightedAverage,
            // Every input in the ranges fires some corner; should none, the
            // last estimate is kept.
            no_rule: NoRule::HoldPrevious,
            default: f64::NAN,
        }],
        rules,
        conjunction: TNorm::Prod,
        disjunction: SNorm::Max,
        implication: TNorm::Prod,
    })
}
