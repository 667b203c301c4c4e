mod fuzzy_common;
use fuzzy_common::*;
use itire::estimator::fuzzy::{Defuzz, bench_block};
#[test]
#[ignore]
fn prof() {
    let rows = manifold_rows(20_000, 7);
    let engine = learn(&rows, [9, 9, 9, 9], 17).engine;
    let on: Vec<Vec<f64>> = manifold_rows(10_000, 99).into_iter().map(|r| r.0).collect();
    for d in [Defuzz::Exact, Defuzz::Midpoint(1), Defuzz::Discrete(2)] {
        let e = engine.with_defuzz(d).unwrap();
        println!("{d:?}: {:.0}", bench_block(&e, &on, 7));
    }
}
