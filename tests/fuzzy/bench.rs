//! Timing of a learned 4-input block (9×9×9×9 terms as the Fz and Fy blocks; a few
//! hundred rules, 17 output terms) with the exact centroid, against
//! `fuzzylite benchmark` on the same engine exported with `Centroid 100`.
//! Ignored by default (timings on a shared machine); run with
//! `cargo test --release --test fuzzy bench:: -- --ignored --nocapture`.

use crate::common::*;
use itire::estimator::fuzzy::{self, Defuzz, bench_block, random_rows};
use std::process::Command;

#[test]
#[ignore]
fn bench_largest_block_vs_fuzzylite() {
    let rows = manifold_rows(20_000, 7);
    let learned = learn(&rows, [9, 9, 9, 9], 17);
    let engine = learned.engine;
    println!(
        "block: {} rules of {} cells, table-indexed = {}",
        engine.def().rules.len(),
        learned.stats.cells,
        engine.is_table_indexed()
    );
    assert!(engine.is_table_indexed());
    // Inputs on the training manifold (where the estimator runs) and uniform.
    let on: Vec<Vec<f64>> = manifold_rows(10_000, 99).into_iter().map(|r| r.0).collect();
    let uni = random_rows(&engine, 10_000, 5);
    let ns_on = bench_block(&engine, &on, 7);
    let ns_uni = bench_block(&engine, &uni, 7);
    let mid = engine.with_defuzz(Defuzz::Midpoint(100)).unwrap();
    let ns_mid = bench_block(&mid, &on, 7);
    println!(
        "ours exact: {ns_on:.0} ns/inference on the manifold, {ns_uni:.0} ns uniform; midpoint:100 {ns_mid:.0} ns"
    );

    let Some(fl) = fuzzylite("bench_largest_block_vs_fuzzylite (fuzzylite side)") else { return };
    let dir = tmp_dir("fuzzy_bench");
    let fll = dir.join("block.fll");
    fuzzy::save(&fll, engine.def(), 100).unwrap();
    std::fs::write(dir.join("inputs.txt"), fuzzy::fld::to_string(None, &on)).unwrap();
    let st = Command::new(&fl)
        .current_dir(&dir)
        .args(["-i", "block.fll", "-of", "fld", "-d", "inputs.txt", "-o", "block.fld", "-decimals", "9"])
        .output()
        .unwrap();
    assert!(st.status.success());
    let out = Command::new(&fl)
        .current_dir(&dir)
        .args(["benchmark", "block.fll", "block.fld", "3"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // TSV: header line then values; mean(t) is ns per run over all rows.
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let header: Vec<&str> = lines[lines.len() - 2].split('\t').collect();
    let values: Vec<&str> = lines[lines.len() - 1].split('\t').collect();
    let col = |name: &str| values[header.iter().position(|h| *h == name).unwrap()];
    let mean: f64 = col("mean(t)").parse().unwrap();
    let evals: f64 = col("evaluations").parse().unwrap();
    let fl_ns = mean / evals;
    println!(
        "fuzzylite benchmark: {fl_ns:.0} ns/inference (errors = {}), speed-up ×{:.0}",
        col("errors"),
        fl_ns / ns_on
    );
    assert!(ns_on < 1000.0, "exact inference {ns_on:.0} ns ≥ 1 µs");
    assert!(fl_ns / ns_on >= 50.0, "only ×{:.0} faster than fuzzylite", fl_ns / ns_on);
}
