//! Wang–Mendel rule learning (Wang & Mendel 1992; research note fuzzy.md §3).
//!
//! Inputs and output are normalised to [−1, 1] and partitioned by uniform
//! triangular strong partitions. Each sample votes for the cell of its
//! maximum-membership terms (ties → the lower term index) with degree
//! `D = Π μᵢ(xᵢ) · μ_B(y)`. Conflicts inside a cell are resolved by the
//! highest degree (ties → lower output term, then earlier sample) or, as in
//! Wang 2003, by the degree-weighted mean output mapped to the nearest output
//! term centre. Cells the data never reach can be filled from the nearest
//! learned cells (L1 distance in index space). Everything is deterministic.

use super::fuzzy::{
    Connective, Defuzz, Engine, EngineDef, InputVariable, NoRule, OutputVariable, Proposition,
};
use super::fuzzy::{Rule, SNorm, TNorm, Term, uniform_partition};
use crate::error::{Error, Result};

/// How rules that share an antecedent cell are merged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConflictPolicy {
    /// Keep the sample rule with the highest degree (Wang–Mendel 1992).
    MaxDegree,
    /// Degree-weighted mean of the samples' outputs → nearest output term (Wang 2003).
    WeightedAverage,
}

/// What happens to cells no sample reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoveragePolicy {
    /// Leave them empty (the engine's no-rule policy then applies there).
    None,
    /// Consequent = rounded mean term index of the learned cells at minimum
    /// L1 distance in index space (ties of the rounding → the lower term).
    NearestCell,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LearnSettings {
    /// Terms per input (≥ 2 each).
    pub input_terms: Vec<usize>,
    /// Terms of the output (≥ 2).
    pub output_terms: usize,
    pub conflict: ConflictPolicy,
    pub coverage: CoveragePolicy,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LearnStats {
    pub samples: usize,
    /// Cells in the full grid (Π input_terms).
    pub cells: usize,
    /// Distinct cells reached by the data (= rules learned from data).
    pub rules_from_data: usize,
    /// Rules added by the coverage policy.
    pub rules_filled: usize,
    /// Samples whose cell already held a rule with a different output term.
    pub conflicts: usize,
}

#[derive(Debug, Clone)]
pub struct LearnedEngine {
    pub engine: Engine,
    pub stats: LearnStats,
}

/// Output/input term prefixes of learned engines: `t0 … t{n-1}`.
pub const TERM_PREFIX: &str = "t";

/// Learns from rows `(inputs, output)`.
pub fn wang_mendel(
    names_in: &[&str],
    name_out: &str,
    rows: &[(Vec<f64>, f64)],
    settings: &LearnSettings,
) -> Result<LearnedEngine> {
    let n = names_in.len();
    if let Some((i, _)) = rows.iter().enumerate().find(|(_, r)| r.0.len() != n) {
        return Err(usage(format!("row {i}: {} inputs, expected {n}", rows[i].0.len())));
    }
    let cols: Vec<Vec<f64>> = (0..n).map(|i| rows.iter().map(|r| r.0[i]).collect()).collect();
    let ys: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    wang_mendel_columns(names_in, name_out, &refs, &ys, settings)
}

fn usage(m: String) -> Error {
    Error::usage(format!("wang_mendel: {m}"))
}

/// Learns from column-major data: `inputs[i][k]` is input `i` of sample `k`.
pub fn wang_mendel_columns(
    names_in: &[&str],
    name_out: &str,
    inputs: &[&[f64]],
    output: &[f64],
    settings: &LearnSettings,
) -> Result<LearnedEngine> {
    let n = names_in.len();
    if n == 0 || settings.input_terms.len() != n || inputs.len() != n {
        return Err(usage(format!(
            "{n} input names, {} term counts, {} input columns",
            settings.input_terms.len(),
            inputs.len()
        )));
    }
    if settings.input_terms.iter().chain([&settings.output_terms]).any(|&t| t < 2) {
        return Err(usage("every variable needs at least 2 terms".into()));
    }
    let samples = output.len();
    if let Some(i) = inputs.iter().position(|c| c.len() != samples) {
        return Err(usage(format!("input column {i} has {} samples, output has {samples}", inputs[i].len())));
    }
    for (k, &y) in output.iter().enumerate() {
        if !y.is_finite() || inputs.iter().any(|c| !c[k].is_finite()) {
            return Err(usage(format!("sample {k} is not finite")));
        }
    }
    let in_terms: Vec<Vec<Term>> =
        settings.input_terms.iter().map(|&t| uniform_partition(TERM_PREFIX, t, -1.0, 1.0)).collect();
    let out_terms = uniform_partition(TERM_PREFIX, settings.output_terms, -1.0, 1.0);
    let mut strides = vec![0usize; n];
    let mut cells = 1usize;
    for i in (0..n).rev() {
        strides[i] = cells;
        cells = cells
            .checked_mul(settings.input_terms[i])
            .filter(|&c| c <= 1 << 24)
            .ok_or_else(|| usage("the rule grid is too large (> 2^24 cells)".into()))?;
    }

    // Best term (max membership, lower index on ties) and its degree.
    let best = |terms: &[Term], x: f64| -> (usize, f64) {
        let x = x.clamp(-1.0, 1.0);
        let mut b = (0, f64::NEG_INFINITY);
        for (j, t) in terms.iter().enumerate() {
            let m = t.membership(x);
            if m > b.1 {
                b = (j, m);
            }
        }
        b
    };
    // Per cell: best (degree, out term) and weighted sums, as one flat table.
    let mut best_deg = vec![f64::NEG_INFINITY; cells];
    let mut best_term = vec![usize::MAX; cells];
    let mut wsum = vec![0.0f64; cells];
    let mut wy = vec![0.0f64; cells];
    let mut conflicts = 0;
    for k in 0..samples {
        let mut cell = 0;
        let mut degree = 1.0;
        for i in 0..n {
            let (t, m) = best(&in_terms[i], inputs[i][k]);
            cell += t * strides[i];
            degree *= m;
        }
        let y = output[k].clamp(-1.0, 1.0);
        let (ot, om) = best(&out_terms, y);
        degree *= om;
        if best_term[cell] != usize::MAX && best_term[cell] != ot {
            conflicts += 1;
        }
        // Strictly greater keeps the earlier sample on equal degrees; the
        // explicit tie rule on the term keeps the result order-independent.
        if degree > best_deg[cell] || (degree == best_deg[cell] && ot < best_term[cell]) {
            best_deg[cell] = degree;
            best_term[cell] = ot;
        }
        wsum[cell] += degree;
        wy[cell] += degree * y;
    }
    let centres: Vec<f64> = out_terms.iter().map(|t| t.as_trapezoid().unwrap()[1]).collect();
    let nearest = |y: f64| -> usize {
        let mut b = 0;
        for (j, &c) in centres.iter().enumerate() {
            if (y - c).abs() < (y - centres[b]).abs() {
                b = j;
            }
        }
        b
    };
    let mut conseq: Vec<Option<usize>> = (0..cells)
        .map(|c| {
            if best_term[c] == usize::MAX {
                None
            } else {
                Some(match settings.conflict {
                    ConflictPolicy::MaxDegree => best_term[c],
                    ConflictPolicy::WeightedAverage if wsum[c] > 0.0 => nearest(wy[c] / wsum[c]),
                    ConflictPolicy::WeightedAverage => best_term[c],
                })
            }
        })
        .collect();
    let learned: Vec<usize> = (0..cells).filter(|&c| conseq[c].is_some()).collect();
    let mut filled = 0;
    if settings.coverage == CoveragePolicy::NearestCell && !learned.is_empty() {
        let coords =
            |c: usize| -> Vec<usize> { (0..n).map(|i| (c / strides[i]) % settings.input_terms[i]).collect() };
        let learned_coords: Vec<(Vec<usize>, usize)> =
            learned.iter().map(|&c| (coords(c), conseq[c].unwrap())).collect();
        for (c, slot) in conseq.iter_mut().enumerate() {
            if slot.is_some() {
                continue;
            }
            let here = coords(c);
            let (mut dmin, mut sum, mut count) = (usize::MAX, 0usize, 0usize);
            for (lc, t) in &learned_coords {
                let d: usize = here.iter().zip(lc).map(|(a, b)| a.abs_diff(*b)).sum();
                if d < dmin {
                    (dmin, sum, count) = (d, *t, 1);
                } else if d == dmin {
                    sum += t;
                    count += 1;
                }
            }
            // Rounded mean, half-way cases to the lower term (integer arithmetic).
            let t = (2 * sum + count - 1) / (2 * count);
            *slot = Some(t);
            filled += 1;
        }
    }
    let mut rules = Vec::new();
    for (c, t) in conseq.iter().enumerate() {
        if let Some(t) = *t {
            rules.push(Rule {
                antecedent: (0..n)
                    .map(|i| Proposition {
                        input: i,
                        term: (c / strides[i]) % settings.input_terms[i],
                        negated: false,
                    })
                    .collect(),
                connective: Connective::And,
                consequent: vec![(0, t)],
                weight: 1.0,
            });
        }
    }
    let def = EngineDef {
        name: name_out.to_string(),
        inputs: names_in
            .iter()
            .zip(in_terms)
            .map(|(name, terms)| InputVariable {
                name: name.to_string(),
                min: -1.0,
                max: 1.0,
                lock_range: true,
                terms,
            })
            .collect(),
        outputs: vec![OutputVariable {
            name: name_out.to_string(),
            min: -1.0,
            max: 1.0,
            lock_range: false,
            terms: out_terms,
            aggregation: SNorm::Max,
            defuzz: Defuzz::Exact,
            no_rule: NoRule::Default,
            default: f64::NAN,
        }],
        rules,
        conjunction: TNorm::Min,
        disjunction: SNorm::Max,
        implication: TNorm::Min,
    };
    let engine = Engine::new(def).map_err(|e| usage(e.0))?;
    debug_assert!(engine.is_table_indexed());
    let stats =
        LearnStats { samples, cells, rules_from_data: learned.len(), rules_filled: filled, conflicts };
    Ok(LearnedEngine { engine, stats })
}
