//! Wang–Mendel rule learning: hand-checkable cases, conflict and coverage
//! policies, determinism, accuracy on a smooth target, and the table path's
//! cost independent of the rule count.

use crate::common::*;
use itire::estimator::fuzzy::{Engine, random_rows};
use itire::estimator::learn::{ConflictPolicy, CoveragePolicy, LearnSettings, wang_mendel};

fn settings(
    input_terms: Vec<usize>,
    output_terms: usize,
    conflict: ConflictPolicy,
    coverage: CoveragePolicy,
) -> LearnSettings {
    LearnSettings { input_terms, output_terms, conflict, coverage }
}

/// Consequent term of the rule whose antecedent is `cell` (None: no rule).
fn consequent(e: &Engine, cell: &[usize]) -> Option<usize> {
    e.def()
        .rules
        .iter()
        .find(|r| r.antecedent.iter().map(|p| p.term).collect::<Vec<_>>() == cell)
        .map(|r| r.consequent[0].1)
}

#[test]
fn one_rule_per_reached_cell() {
    let rows = vec![(vec![-1.0], -1.0), (vec![0.0], 0.0), (vec![1.0], 1.0), (vec![0.9], 0.95)];
    let s = settings(vec![3], 3, ConflictPolicy::MaxDegree, CoveragePolicy::None);
    let l = wang_mendel(&["x"], "y", &rows, &s).unwrap();
    assert_eq!(l.stats.rules_from_data, 3);
    assert_eq!(l.stats.cells, 3);
    assert_eq!(l.stats.conflicts, 0);
    for t in 0..3 {
        assert_eq!(consequent(&l.engine, &[t]), Some(t));
    }
    // The identity is learned: the centre maps to 0 exactly (symmetric
    // term); the end terms' centroids, cut at the range, sit at ±2/3.
    let mut sc = l.engine.scratch();
    assert!(l.engine.eval1(&[0.0], &mut sc).abs() < 1e-15);
    assert!((l.engine.eval1(&[-1.0], &mut sc) + 2.0 / 3.0).abs() < 1e-12);
    assert!((l.engine.eval1(&[1.0], &mut sc) - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn conflicts_by_max_degree_and_by_weighted_average() {
    // Same cell (x ≈ 0 → `t1`): y = 0.9 with degree 0.9·0.9 = 0.81, and
    // y = −0.5 with degree 1·0.5 (tie between t0 and t1 → the lower, t0).
    let rows = vec![(vec![0.1], 0.9), (vec![0.0], -0.5)];
    let max = settings(vec![3], 3, ConflictPolicy::MaxDegree, CoveragePolicy::None);
    let l = wang_mendel(&["x"], "y", &rows, &max).unwrap();
    assert_eq!(l.stats.conflicts, 1);
    assert_eq!(consequent(&l.engine, &[1]), Some(2), "highest degree wins");
    // Wang 2003: (0.81·0.9 + 0.5·(−0.5)) / 1.31 = 0.366 → nearest centre 0 (t1).
    let avg = LearnSettings { conflict: ConflictPolicy::WeightedAverage, ..max };
    let l = wang_mendel(&["x"], "y", &rows, &avg).unwrap();
    assert_eq!(consequent(&l.engine, &[1]), Some(1));
}

#[test]
fn nearest_cell_coverage_fills_every_cell() {
    let rows = vec![(vec![-1.0], -1.0), (vec![1.0], 1.0)];
    let s = settings(vec![5], 5, ConflictPolicy::MaxDegree, CoveragePolicy::NearestCell);
    let l = wang_mendel(&["x"], "y", &rows, &s).unwrap();
    assert_eq!((l.stats.rules_from_data, l.stats.rules_filled), (2, 3));
    let got: Vec<Option<usize>> = (0..5).map(|t| consequent(&l.engine, &[t])).collect();
    // Cell 2 is equidistant from both: the mean term (0 + 4)/2.
    assert_eq!(got, [Some(0), Some(0), Some(2), Some(4), Some(4)]);

    let l = wang_mendel(
        &NAMES,
        "y",
        &manifold_rows(2000, 3),
        &settings(vec![5, 5, 5, 5], 9, ConflictPolicy::MaxDegree, CoveragePolicy::NearestCell),
    )
    .unwrap();
    assert!(l.stats.rules_from_data < 625);
    assert_eq!(l.stats.rules_from_data + l.stats.rules_filled, 625);
    assert_eq!(l.engine.def().rules.len(), 625);
    // Complete coverage: every input fires some rule.
    let mut sc = l.engine.scratch();
    for r in random_rows(&l.engine, 2000, 4) {
        assert!(!l.engine.eval1(&r, &mut sc).is_nan());
    }
}

#[test]
fn learning_is_deterministic_and_order_independent() {
    let rows = uniform_rows(4000, 12);
    let s = settings(vec![7, 5, 5, 5], 9, ConflictPolicy::MaxDegree, CoveragePolicy::NearestCell);
    let a = wang_mendel(&NAMES, "y", &rows, &s).unwrap();
    let b = wang_mendel(&NAMES, "y", &rows, &s).unwrap();
    assert_eq!(a.engine.def(), b.engine.def());
    assert_eq!(a.stats, b.stats);
    let mut rev = rows.clone();
    rev.reverse();
    let c = wang_mendel(&NAMES, "y", &rev, &s).unwrap();
    assert_eq!(a.engine.def(), c.engine.def(), "max-degree ties are broken by index, not by sample order");
}

#[test]
fn learned_engine_approximates_the_target() {
    let l = learn(&uniform_rows(20_000, 1), [7, 5, 5, 5], 9);
    assert!(l.stats.rules_from_data > 300, "{:?}", l.stats);
    let mut sc = l.engine.scratch();
    let test = uniform_rows(3000, 77);
    let (mut se, mut n) = (0.0, 0);
    for (x, y) in &test {
        let p = l.engine.eval1(x, &mut sc);
        if !p.is_nan() {
            se += (p - y).powi(2);
            n += 1;
        }
    }
    let rmse = (se / n as f64).sqrt();
    println!("rmse {rmse:.4} on {n} of {} rows ({:?})", test.len(), l.stats);
    assert!(rmse < 0.1, "rmse {rmse}");
    assert!(n as f64 > 0.9 * test.len() as f64);
}

#[test]
fn table_path_cost_does_not_grow_with_the_rule_count() {
    // Sparse (few hundred rules) and completed (6561 rules) 9^4 blocks: each
    // inference evaluates at most 2^4 = 16 rules either way.
    let rows = manifold_rows(3000, 21);
    for coverage in [CoveragePolicy::None, CoveragePolicy::NearestCell] {
        let l =
            wang_mendel(&NAMES, "y", &rows, &settings(vec![9; 4], 17, ConflictPolicy::MaxDegree, coverage))
                .unwrap();
        let e = &l.engine;
        assert!(e.is_table_indexed());
        let mut sc = e.scratch();
        let inputs = random_rows(e, 1000, 8);
        for r in &inputs {
            let before = sc.rules_visited;
            e.eval1(r, &mut sc);
            assert!(sc.rules_visited - before <= 16, "{} rules visited", sc.rules_visited - before);
        }
        println!(
            "{} rules: {:.2} rules visited per inference",
            e.def().rules.len(),
            sc.rules_visited as f64 / 1000.0
        );
    }
}

#[test]
fn bad_learning_data_is_an_error() {
    let s = settings(vec![3, 3], 3, ConflictPolicy::MaxDegree, CoveragePolicy::None);
    assert!(wang_mendel(&["a", "b"], "y", &[(vec![0.0], 0.0)], &s).is_err(), "row width");
    assert!(wang_mendel(&["a", "b"], "y", &[(vec![0.0, f64::NAN], 0.0)], &s).is_err(), "NaN");
    assert!(wang_mendel(&["a"], "y", &[(vec![0.0], 0.0)], &s).is_err(), "term counts");
    let one = settings(vec![1, 3], 3, ConflictPolicy::MaxDegree, CoveragePolicy::None);
    assert!(wang_mendel(&["a", "b"], "y", &[(vec![0.0, 0.0], 0.0)], &one).is_err(), "1 term");
}
