//! `.fis` and `.fll` export → import is lossless: the same definition and
//! bit-identical outputs on random inputs.

use crate::common::*;
use itire::estimator::fuzzy::{self, Defuzz, Engine, EngineDef, NoRule, fis, fll, random_rows};
use std::path::Path;

fn assert_same_outputs(a: &Engine, b: &Engine, what: &str) {
    let rows = random_rows(a, 2000, 23);
    let (ya, yb) = (eval_all(a, &rows), eval_all(b, &rows));
    for (r, (p, q)) in rows.iter().zip(ya.iter().zip(&yb)) {
        for (u, v) in p.iter().zip(q) {
            assert!(u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan()), "{what} at {r:?}: {u} vs {v}");
        }
    }
}

/// Engines to round-trip: learned blocks (with awkward numbers: 7 and 17
/// terms give non-terminating binary fractions) and the shipped examples.
fn engines() -> Vec<(String, EngineDef)> {
    let mut v = Vec::new();
    let mut a = learn(&uniform_rows(5000, 4), [7, 5, 3, 6], 17).engine.into_def();
    for (k, r) in a.rules.iter_mut().enumerate() {
        r.weight = 1.0 / (k as f64 + 1.0).sqrt(); // non-trivial weights
    }
    a.outputs[0].no_rule = NoRule::HoldPrevious;
    a.outputs[0].default = -0.1234567890123;
    v.push(("learned 7x5x3x6".to_string(), a));
    v.push((
        "learned sparse 9^4".to_string(),
        learn(&manifold_rows(3000, 5), [9, 9, 9, 9], 15).engine.into_def(),
    ));
    for name in ["mam21", "mam22", "shower", "tank", "tank2", "tipper"] {
        let path = shared_data(&format!("fuzzylite-examples/{name}.fll"));
        v.push((name.to_string(), fuzzy::read_def(&path).unwrap()));
    }
    v
}

#[test]
fn fll_round_trip_is_lossless() {
    for (name, mut def) in engines() {
        // FLL stores `Centroid N`: the midpoint modes round-trip exactly.
        def.set_defuzz(Defuzz::Midpoint(137));
        let text = fll::to_string(&def, 100).unwrap();
        let back = fll::parse(&text, Path::new("rt.fll")).unwrap();
        assert_eq!(back, def, "{name}: definition changed through FLL:\n{text}");
        assert_same_outputs(&Engine::new(def).unwrap(), &Engine::new(back).unwrap(), &name);
    }
}

#[test]
fn fis_round_trip_is_lossless() {
    for (name, def) in engines() {
        // FIS has no resolution; the imported defuzzifier is exact for
        // piecewise-linear outputs, MATLAB's 101 points otherwise.
        let mut def = def;
        let linear = def.outputs.iter().all(|o| o.terms.iter().all(|t| t.mf.is_piecewise_linear()));
        def.set_defuzz(if linear { Defuzz::Exact } else { Defuzz::MATLAB });
        let text = fis::to_string(&def).unwrap();
        let back = fis::parse(&text, Path::new("rt.fis")).unwrap();
        assert_eq!(back, def, "{name}: definition changed through FIS:\n{text}");
        assert_same_outputs(&Engine::new(def).unwrap(), &Engine::new(back).unwrap(), &name);
    }
}

#[test]
fn files_round_trip_through_save_and_load_and_convert() {
    let dir = tmp_dir("fuzzy_roundtrip");
    let def = learn(&uniform_rows(3000, 8), [7, 5, 5, 5], 9).engine.into_def();
    let (p_fis, p_fll, p_fis2) = (dir.join("a.fis"), dir.join("a.fll"), dir.join("b.fis"));
    fuzzy::save(&p_fis, &def, 100).unwrap();
    // fis → fll → fis through the CLI converter.
    let bin = env!("CARGO_BIN_EXE_itire");
    for (a, b) in [(&p_fis, &p_fll), (&p_fll, &p_fis2)] {
        let st = std::process::Command::new(bin).args(["fuzzy", "convert"]).arg(a).arg(b).status().unwrap();
        assert!(st.success());
    }
    let via_fll = fuzzy::read_def(&p_fll).unwrap();
    assert_eq!(via_fll.outputs[0].defuzz, Defuzz::Midpoint(100), "exact is written as Centroid 100");
    let mut back = fuzzy::read_def(&p_fis2).unwrap();
    back.name = def.name.clone();
    assert_eq!(back, def);
    // Numbers in the files are never rounded: 1/3-spaced partitions survive.
    let text = std::fs::read_to_string(&p_fll).unwrap();
    assert!(text.contains("0.3333333333333333") || text.contains("0.33333333333333"), "{text}");
}
