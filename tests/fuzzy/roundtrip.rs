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

/// A first-order Takagi–Sugeno block (MATLAB `linear`, fuzzylite `Linear`
/// terms) fitted on a non-uniform grid, its coefficients made awkward
/// (thirds), survives both formats bit for bit.
#[test]
fn first_order_blocks_round_trip() {
    use itire::calibrate::first_order::{FirstOrderSettings, fit_first_order};
    use itire::estimator::fuzzy::{Mf, Term};
    let rows = uniform_rows(3000, 31);
    let cols: Vec<Vec<f64>> = (0..4).map(|i| rows.iter().map(|r| r.0[i] * r.0[i].abs()).collect()).collect();
    let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    let ys: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let settings = FirstOrderSettings {
        terms: vec![4, 3, 5, 4],
        linear: true,
        quantile_share: 0.3,
        curvature_share: 0.3,
        smoothness: 1e-3,
        gradient_smoothness: 1e-3,
        ridge: 1e-8,
        gradient_ridge: 0.0,
        flatness: 0.0,
    };
    let mut def = fit_first_order(&["a", "b", "c", "d"], "y", &refs, &ys, &settings).unwrap();
    for t in &mut def.outputs[0].terms {
        let Mf::Linear(f) = t.mf else { panic!("{}: not linear", t.name) };
        let thirds: Vec<f64> = f.coefficients().iter().map(|c| c / 3.0).collect();
        *t = Term::linear(t.name.clone(), &thirds).unwrap();
    }
    let fis_text = fis::to_string(&def).unwrap();
    assert!(fis_text.contains("'linear',["), "{fis_text}");
    let back = fis::parse(&fis_text, Path::new("rt.fis")).unwrap();
    assert_eq!(back, def, "definition changed through FIS");
    assert_same_outputs(&Engine::new(def.clone()).unwrap(), &Engine::new(back).unwrap(), "first order, FIS");
    let fll_text = fll::to_string(&def, 100).unwrap();
    assert!(fll_text.contains(" Linear "), "{fll_text}");
    let back = fll::parse(&fll_text, Path::new("rt.fll")).unwrap();
    assert_eq!(back, def, "definition changed through FLL");
    assert_same_outputs(&Engine::new(def).unwrap(), &Engine::new(back).unwrap(), "first order, FLL");
}

/// The first-order fit reproduces what its form represents exactly (and its
/// penalty leaves free): a multilinear function comes back to the
/// coefficients' rounding, on a non-uniform grid.
#[test]
fn a_first_order_fit_reproduces_a_function_of_its_form() {
    use itire::calibrate::first_order::{FirstOrderSettings, fit_first_order};
    let mut r = Rng(5);
    let xs: Vec<[f64; 2]> = (0..4000).map(|_| [r.sym(), r.sym()]).collect();
    let f = |x: &[f64; 2]| 0.3 * x[0] - 0.2 * x[0] * x[1] + 0.1;
    let cols: Vec<Vec<f64>> = (0..2).map(|i| xs.iter().map(|x| x[i]).collect()).collect();
    let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    let ys: Vec<f64> = xs.iter().map(f).collect();
    let settings = FirstOrderSettings {
        terms: vec![5, 3],
        linear: true,
        quantile_share: 0.3,
        curvature_share: 0.3,
        smoothness: 1e-3,
        gradient_smoothness: 1e-3,
        ridge: 1e-10,
        gradient_ridge: 0.0,
        flatness: 0.0,
    };
    let engine = Engine::new(fit_first_order(&["a", "b"], "y", &refs, &ys, &settings).unwrap()).unwrap();
    let mut s = engine.scratch();
    let worst = xs.iter().map(|x| (engine.eval1(x, &mut s) - f(x)).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-5, "worst error {worst:e}");
}
