//! fuzzylite's shipped MATLAB-derived engines: our importer + engine must
//! reproduce fuzzylite's expected outputs (`.fld`, Centroid 200, 9 decimals)
//! to 1e-6, and the `.fis` versions must agree with the `.fll` versions.

use crate::common::*;
use itire::estimator::fuzzy::{self, Defuzz, Engine, fld};
use std::path::Path;

const ENGINES: [&str; 6] = ["mam21", "mam22", "shower", "tank", "tank2", "tipper"];

/// Max |ours − expected| over the fld rows (NaN must match NaN).
fn check_against_fld(engine: &Engine, fld_path: &Path) -> f64 {
    let data = fld::read(fld_path).unwrap();
    let n_in = engine.n_inputs();
    let header = data.header.as_ref().expect("fld header");
    for (i, v) in engine.def().inputs.iter().enumerate() {
        assert_eq!(header[i], v.name, "column order");
    }
    assert_eq!(data.rows[0].len(), n_in + engine.n_outputs());
    let inputs: Vec<Vec<f64>> = data.rows.iter().map(|r| r[..n_in].to_vec()).collect();
    let ours = eval_all(engine, &inputs);
    let mut worst = 0.0f64;
    for (row, y) in data.rows.iter().zip(&ours) {
        for (o, &v) in y.iter().enumerate() {
            let d = diff(v, row[n_in + o]);
            assert!(
                d <= 1e-6,
                "{}: inputs {:?}: ours {v} vs fuzzylite {}",
                fld_path.display(),
                &row[..n_in],
                row[n_in + o]
            );
            worst = worst.max(d);
        }
    }
    worst
}

#[test]
fn shipped_fll_engines_match_fuzzylite_expected_outputs() {
    for name in ENGINES {
        let engine = fuzzy::load(&shared_data(&format!("fuzzylite-examples/{name}.fll"))).unwrap();
        for o in &engine.def().outputs {
            assert_eq!(o.defuzz, Defuzz::Midpoint(200), "{name}: the file's Centroid 200");
        }
        let worst = check_against_fld(&engine, &shared_data(&format!("fuzzylite-examples/{name}.fld")));
        println!("{name}: max |ours − fld| = {worst:.2e}");
    }
}

#[test]
fn shipped_fis_engines_agree_with_their_fll_versions() {
    for name in ENGINES {
        let fll = fuzzy::load(&shared_data(&format!("fuzzylite-examples/{name}.fll"))).unwrap();
        let fis = fuzzy::load(&shared_data(&format!("fuzzylite-examples/{name}.fis"))).unwrap();
        // Same engine once the resolution the .fis cannot carry is set.
        let fis = fis.with_defuzz(Defuzz::Midpoint(200)).unwrap();
        let mut a = fll.def().clone();
        let mut b = fis.def().clone();
        a.name.clear();
        b.name.clear();
        assert_eq!(a.inputs, b.inputs, "{name}: inputs");
        assert_eq!(a.outputs, b.outputs, "{name}: outputs");
        assert_eq!(a.rules, b.rules, "{name}: rules");
        let ops = |d: &fuzzy::EngineDef| (d.conjunction, d.disjunction, d.implication);
        assert_eq!(ops(&a), ops(&b), "{name}: operators");
        let rows = random_rows(&fll, 2000, 11);
        let (ya, yb) = (eval_all(&fll, &rows), eval_all(&fis, &rows));
        for (r, (p, q)) in rows.iter().zip(ya.iter().zip(&yb)) {
            for (u, v) in p.iter().zip(q) {
                assert!(diff(*u, *v) <= 1e-12, "{name} at {r:?}: fll {u} vs fis {v}");
            }
        }
        // And the .fis version reproduces fuzzylite's expected outputs too.
        check_against_fld(&fis, &shared_data(&format!("fuzzylite-examples/{name}.fld")));
    }
}

use itire::estimator::fuzzy::random_rows;

#[test]
fn simple_dimmer_nan_rows_are_nan_under_the_nan_policy() {
    // Debian's copy (not a MathWorks example); has `nan` where no rule fires.
    let dir = Path::new("/usr/share/doc/fuzzylite/examples/mamdani");
    let (fll, fld_path) = (dir.join("SimpleDimmer.fll"), dir.join("SimpleDimmer.fld"));
    if !fll.exists() || !fld_path.exists() {
        eprintln!(
            "\n!!!!! SKIPPING simple_dimmer test: {} missing (apt-get install -y fuzzylite) !!!!!\n",
            fll.display()
        );
        return;
    }
    let engine = fuzzy::load(&fll).unwrap();
    let data = fld::read(&fld_path).unwrap();
    assert!(data.rows.iter().any(|r| r[1].is_nan()), "the reference has nan rows");
    check_against_fld(&engine, &fld_path);
}
