//! The real peer: the `fuzzylite` 6 CLI (Debian package `fuzzylite`)
//! evaluates engines we export, and our engine must agree with it. Skips
//! loudly when the command is missing; CI installs it with
//! `apt-get update && apt-get install -y fuzzylite`.

use crate::common::*;
use itire::estimator::fuzzy::{self, Defuzz, Engine, SNorm, TNorm, fld, random_rows};

/// Evaluates `rows` with fuzzylite on `engine` exported as `file` and
/// returns the max difference to `ours` (NaN must match NaN).
fn compare(
    fl: &std::path::Path,
    dir: &std::path::Path,
    file: &str,
    exported: &Engine,
    ours: &Engine,
    rows: &[Vec<f64>],
    res: usize,
) -> f64 {
    let path = dir.join(file);
    fuzzy::save(&path, exported.def(), res).unwrap();
    let theirs = fuzzylite_eval(fl, dir, &path, ours.n_inputs(), rows);
    let mine = eval_all(ours, rows);
    let mut worst = 0.0f64;
    for (r, (a, b)) in rows.iter().zip(mine.iter().zip(&theirs)) {
        for (u, v) in a.iter().zip(b) {
            let d = diff(*u, *v);
            assert!(d < f64::INFINITY, "{file} at {r:?}: ours {u}, fuzzylite {v} (one is nan)");
            worst = worst.max(d);
        }
    }
    worst
}

fn blocks() -> Vec<(&'static str, Engine)> {
    let dense = learn(&uniform_rows(20_000, 1), [7, 5, 5, 5], 9).engine;
    let sparse = learn(&manifold_rows(20_000, 2), [9, 9, 9, 9], 17).engine;
    let mut def = dense.def().clone();
    def.implication = TNorm::Prod;
    def.conjunction = TNorm::Prod;
    def.outputs[0].aggregation = SNorm::Probor;
    for (k, r) in def.rules.iter_mut().enumerate() {
        if k % 4 == 1 {
            r.weight = 0.35;
        }
    }
    vec![("dense", dense), ("sparse", sparse), ("prod_probor", Engine::new(def).unwrap())]
}

fn inputs(engine: &Engine) -> Vec<Vec<f64>> {
    let mut rows = random_rows(engine, 1500, 31);
    rows.extend(manifold_rows(500, 32).into_iter().map(|r| r.0));
    // Term vertices and range ends, where fuzzylite's 1e-6 tolerances act.
    rows.push(vec![-1.0, -1.0, -1.0, -1.0]);
    rows.push(vec![1.0, 1.0, 1.0, 1.0]);
    rows.push(vec![1.0 / 3.0, 0.5, 0.0, -0.5]);
    rows
}

#[test]
fn fuzzylite_agrees_with_our_midpoint_mode_on_exported_learned_blocks() {
    let Some(fl) = fuzzylite("fuzzylite_agrees_with_our_midpoint_mode_on_exported_learned_blocks") else {
        return;
    };
    let dir = tmp_dir("fuzzy_peer_mid");
    for (name, engine) in blocks() {
        let rows = inputs(&engine);
        for res in [100, 200] {
            let ours = engine.with_defuzz(Defuzz::Midpoint(res)).unwrap();
            let worst = compare(&fl, &dir, &format!("{name}_{res}.fll"), &ours, &ours, &rows, res);
            println!(
                "{name}: fuzzylite vs ours, midpoint:{res}: max diff {worst:.2e} over {} rows",
                rows.len()
            );
            assert!(worst <= 1e-6, "{name} res {res}: {worst:e}");
        }
    }
}

#[test]
fn fuzzylite_reads_our_fis_export() {
    let Some(fl) = fuzzylite("fuzzylite_reads_our_fis_export") else { return };
    let dir = tmp_dir("fuzzy_peer_fis");
    for (name, engine) in blocks() {
        // fuzzylite gives an imported .fis its default Centroid 100.
        let rows = inputs(&engine);
        let ours = engine.with_defuzz(Defuzz::Midpoint(100)).unwrap();
        let worst = compare(&fl, &dir, &format!("{name}.fis"), &engine, &ours, &rows, 100);
        println!("{name}: fuzzylite on our .fis vs ours midpoint:100: max diff {worst:.2e}");
        assert!(worst <= 1e-6, "{name}: {worst:e}");
    }
}

#[test]
fn exact_mode_agrees_with_fuzzylite_at_resolution_100k() {
    let Some(fl) = fuzzylite("exact_mode_agrees_with_fuzzylite_at_resolution_100k") else { return };
    let dir = tmp_dir("fuzzy_peer_exact");
    for (name, engine) in blocks().into_iter().take(2) {
        let rows: Vec<Vec<f64>> = manifold_rows(150, 40).into_iter().map(|r| r.0).collect();
        let worst = compare(
            &fl,
            &dir,
            &format!("{name}_exact.fll"),
            &engine.with_defuzz(Defuzz::Midpoint(100_000)).unwrap(),
            &engine,
            &rows,
            100_000,
        );
        println!("{name}: ours exact vs fuzzylite Centroid 100000: max diff {worst:.2e}");
        // fuzzylite's own sampling error at 1e5 (≈ 6e-10 measured) + 9 decimals.
        assert!(worst <= 1e-8, "{name}: {worst:e}");
    }
}

#[test]
fn fuzzylite_reproduces_its_examples_from_our_fll_export() {
    let Some(fl) = fuzzylite("fuzzylite_reproduces_its_examples_from_our_fll_export") else { return };
    let dir = tmp_dir("fuzzy_peer_examples");
    for name in ["mam21", "mam22", "shower", "tank", "tank2", "tipper"] {
        // Import (ours) → export (ours) → evaluate (fuzzylite) → expected .fld.
        let engine = fuzzy::load(&shared_data(&format!("fuzzylite-examples/{name}.fis"))).unwrap();
        let engine = engine.with_defuzz(Defuzz::Midpoint(200)).unwrap();
        let expected = fld::read(&shared_data(&format!("fuzzylite-examples/{name}.fld"))).unwrap();
        let n = engine.n_inputs();
        let rows: Vec<Vec<f64>> = expected.rows.iter().map(|r| r[..n].to_vec()).collect();
        let path = dir.join(format!("{name}.fll"));
        fuzzy::save(&path, engine.def(), 200).unwrap();
        let theirs = fuzzylite_eval(&fl, &dir, &path, n, &rows);
        let mut worst = 0.0f64;
        for (e, t) in expected.rows.iter().zip(&theirs) {
            for (o, v) in t.iter().enumerate() {
                worst = worst.max(diff(e[n + o], *v));
            }
        }
        println!("{name}: fuzzylite on our re-export vs its shipped .fld: {worst:.2e}");
        assert!(worst <= 1e-6, "{name}: {worst:e}");
    }
}
