//! The least-squares fit of a Wang–Mendel rule base's consequents: a
//! zero-order Takagi–Sugeno block on uniform strong partitions is the
//! multilinear interpolation of its consequents, so they are solved for
//! (ridge least squares over the fired rules, or every rule with a
//! smoothness penalty).

use crate::error::{Error, Result};
use crate::estimator::fuzzy::EngineDef;

/// Normalized output range of a fitted block: ±1 is the calibration range.
/// Wide, because a consequent sits at a cell corner: where the data end
/// inside a cell (α = ±5° at low load), the corner beyond them must overshoot
/// ±1 for the interpolation to reach the data; a clamp at ±1.2 cost the α
/// block 0.114 → 0.047 and the Fx block 0.064 → 0.026 in held-out E.
const OUTPUT_SPAN: f64 = 2.0;
/// Its ridge toward the Wang–Mendel centres: only enough to make the system
/// definite (the penalty leaves multilinear functions free).
const SMOOTH_RIDGE: f64 = 1e-6;

/// Row-major strides of a grid with `terms` terms per axis, and its cell count.
fn grid_strides(terms: &[usize]) -> (Vec<usize>, usize) {
    let mut strides = vec![0; terms.len()];
    let mut stride = 1;
    for i in (0..terms.len()).rev() {
        strides[i] = stride;
        stride *= terms[i];
    }
    (strides, stride)
}

/// The firing strengths of the grid cells a normalized input activates in
/// uniform strong partitions, with product conjunction: (cell, strength).
/// The strengths are the multilinear weights of the cell corners; they sum to 1.
fn active_cells(x: &[f64], terms: &[usize]) -> Vec<(usize, f64)> {
    let (strides, _) = grid_strides(terms);
    let mut cells: Vec<(usize, f64)> = vec![(0, 1.0)];
    for (i, &n) in terms.iter().enumerate() {
        let step = 2.0 / (n - 1) as f64;
        let u = ((x[i].clamp(-1.0, 1.0) + 1.0) / step).min((n - 1) as f64);
        let lo = (u.floor() as usize).min(n - 2);
        let f = u - lo as f64;
        let mut next = Vec::with_capacity(cells.len() * 2);
        for &(c, m) in &cells {
            if f < 1.0 {
                next.push((c + lo * strides[i], m * (1.0 - f)));
            }
            if f > 0.0 {
                next.push((c + (lo + 1) * strides[i], m * f));
            }
        }
        cells = next;
    }
    cells
}

/// Fits the consequents of a Wang–Mendel rule base by least squares.
///
/// The fitted block is a zero-order Takagi–Sugeno system: product
/// conjunction, one constant consequent cₖ per rule, weighted average. On
/// uniform strong input partitions the firing degrees of the grid cells are
/// the multilinear weights wₖ of the cell corners (Σ wₖ = 1), so the block
/// computes Σ wₖ·cₖ, the multilinear interpolation of its consequents. That
/// is linear in the cₖ, so they are solved for exactly: ridge least squares
/// on the calibration data, pulled toward the Wang–Mendel centres where the
/// data say little. (It is what a product/sum Mamdani block with one narrow
/// triangle per rule computes with the exact centroid, but MATLAB and
/// fuzzylite evaluate it exactly at their defaults.)
pub(super) fn fit_consequents(
    def: &EngineDef,
    terms: &[usize],
    cols: &[Vec<f64>],
    ys: &[f64],
    ridge: f64,
    smoothness: f64,
) -> Result<EngineDef> {
    use crate::estimator::fuzzy::{Defuzz, NoRule, SNorm, TNorm, Term};
    let (strides, cells) = grid_strides(terms);
    let out_centres: Vec<f64> =
        def.outputs[0].terms.iter().map(|t| t.as_trapezoid().map_or(0.0, |z| 0.5 * (z[1] + z[2]))).collect();
    let mut cell_rule = vec![usize::MAX; cells];
    let mut c0 = Vec::with_capacity(def.rules.len());
    for (r, rule) in def.rules.iter().enumerate() {
        let cell: usize = rule.antecedent.iter().map(|p| p.term * strides[p.input]).sum();
        cell_rule[cell] = r;
        c0.push(out_centres[rule.consequent[0].1]);
    }
    let centre = if smoothness > 0.0 {
        solve_smooth(&cell_rule, terms, &strides, &c0, cols, ys, smoothness, SMOOTH_RIDGE)
    } else {
        solve_fired(&cell_rule, terms, &c0, cols, ys, ridge)?
    };
    let centre: Vec<f64> = centre.iter().map(|c| c.clamp(-OUTPUT_SPAN + 0.05, OUTPUT_SPAN - 0.05)).collect();
    let mut d = def.clone();
    d.conjunction = TNorm::Prod;
    d.implication = TNorm::Prod;
    let out = &mut d.outputs[0];
    // Each fired rule contributes on its own (MATLAB's Sugeno aggregation).
    out.aggregation = SNorm::Sum;
    out.defuzz = Defuzz::WeightedAverage;
    out.lock_range = true;
    // Nearest-cell coverage makes every cell fire something; should none,
    // the last estimate is kept.
    out.no_rule = NoRule::HoldPrevious;
    // The calibration range maps to ±1; the consequents may lie beyond it.
    out.min = -OUTPUT_SPAN;
    out.max = OUTPUT_SPAN;
    out.terms = centre.iter().enumerate().map(|(r, &c)| Term::constant(format!("r{r}"), c)).collect();
    for (r, rule) in d.rules.iter_mut().enumerate() {
        rule.consequent = vec![(0, r)];
    }
    Ok(d)
}

/// Per sample, the rules its inputs fire and their weights (rule, weight).
fn rule_rows(cell_rule: &[usize], terms: &[usize], cols: &[Vec<f64>], n: usize) -> Vec<Vec<(usize, f64)>> {
    (0..n)
        .map(|k| {
            let x: Vec<f64> = cols.iter().map(|c| c[k]).collect();
            active_cells(&x, terms)
                .into_iter()
                .filter(|&(c, _)| cell_rule[c] != usize::MAX)
                .map(|(c, w)| (cell_rule[c], w))
                .collect()
        })
        .collect()
}

/// Ridge least squares over the rules some sample fires; the others keep
/// their Wang–Mendel (nearest-cell) centres.
fn solve_fired(
    cell_rule: &[usize],
    terms: &[usize],
    c0: &[f64],
    cols: &[Vec<f64>],
    ys: &[f64],
    ridge: f64,
) -> Result<Vec<f64>> {
    use nalgebra::{DMatrix, DVector};
    // Only the rules some sample fires enter the solve, numbered in order of appearance.
    let mut index = vec![usize::MAX; c0.len()];
    let mut fired: Vec<usize> = Vec::new();
    let rows: Vec<Vec<(usize, f64)>> = rule_rows(cell_rule, terms, cols, ys.len())
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|(r, w)| {
                    if index[r] == usize::MAX {
                        index[r] = fired.len();
                        fired.push(r);
                    }
                    (index[r], w)
                })
                .collect()
        })
        .collect();
    let m = fired.len();
    let mut ata = DMatrix::<f64>::zeros(m, m);
    let mut aty = DVector::<f64>::zeros(m);
    for (row, &y) in rows.iter().zip(ys) {
        for &(i, wi) in row {
            aty[i] += wi * y;
            for &(j, wj) in row {
                ata[(i, j)] += wi * wj;
            }
        }
    }
    for (i, &r) in fired.iter().enumerate() {
        ata[(i, i)] += ridge;
        aty[i] += ridge * c0[r];
    }
    let solution = ata
        .cholesky()
        .map(|ch| ch.solve(&aty))
        .ok_or_else(|| Error::Other("consequent fit: singular normal equations".into()))?;
    let mut centre = c0.to_vec();
    for (i, &r) in fired.iter().enumerate() {
        centre[r] = solution[i];
    }
    Ok(centre)
}

/// Least squares over every rule with a second-difference penalty along each
/// input axis (weight `smoothness`): where the data leave cells empty (off
/// the rig's manifold, e.g. a car tire whose offsets differ a little from the
/// rig tire's), the consequents continue the fitted surface linearly instead
/// of copying the nearest learned cell. Matrix-free conjugate gradients with
/// a fixed operation order, so the result is deterministic.
#[allow(clippy::too_many_arguments)]
fn solve_smooth(
    cell_rule: &[usize],
    terms: &[usize],
    strides: &[usize],
    c0: &[f64],
    cols: &[Vec<f64>],
    ys: &[f64],
    smoothness: f64,
    ridge: f64,
) -> Vec<f64> {
    let n = c0.len();
    let rows = rule_rows(cell_rule, terms, cols, ys.len());
    // (left, centre, right) rules of every interior cell, per axis.
    let mut triples: Vec<[usize; 3]> = Vec::new();
    for (cell, &r) in cell_rule.iter().enumerate() {
        if r == usize::MAX {
            continue;
        }
        for (i, &nt) in terms.iter().enumerate() {
            let idx = (cell / strides[i]) % nt;
            if idx == 0 || idx + 1 == nt {
                continue;
            }
            let (l, rr) = (cell_rule[cell - strides[i]], cell_rule[cell + strides[i]]);
            if l != usize::MAX && rr != usize::MAX {
                triples.push([l, r, rr]);
            }
        }
    }
    let apply = |c: &[f64], out: &mut [f64]| {
        for (o, &ci) in out.iter_mut().zip(c) {
            *o = ridge * ci;
        }
        for row in &rows {
            let v: f64 = row.iter().map(|&(r, w)| w * c[r]).sum();
            for &(r, w) in row {
                out[r] += w * v;
            }
        }
        for &[l, m, r] in &triples {
            let d = smoothness * (c[l] - 2.0 * c[m] + c[r]);
            out[l] += d;
            out[m] -= 2.0 * d;
            out[r] += d;
        }
    };
    let mut b: Vec<f64> = c0.iter().map(|&c| ridge * c).collect();
    for (row, &y) in rows.iter().zip(ys) {
        for &(r, w) in row {
            b[r] += w * y;
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut x = c0.to_vec();
    let mut ax = vec![0.0; n];
    apply(&x, &mut ax);
    let mut r: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
    let mut p = r.clone();
    let mut rr = dot(&r, &r);
    let tol = 1e-24 * dot(&b, &b).max(1e-300);
    let mut ap = vec![0.0; n];
    for _ in 0..20 * n {
        if rr <= tol {
            break;
        }
        apply(&p, &mut ap);
        let alpha = rr / dot(&p, &ap);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rr_new = dot(&r, &r);
        let beta = rr_new / rr;
        for i in 0..n {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
    }
    x
}
