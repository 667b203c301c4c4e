//! The "no rule fired" policies: NaN (fuzzylite), a default value, hold the
//! previous value (fuzzylite lock-previous), mid-range (MATLAB); in every
//! defuzzification mode, from the API, the files and the CLI.

use crate::common::*;
use itire::estimator::fuzzy::{Defuzz, Engine, NoRule, fll};
use std::path::Path;

/// x ∈ (0.4, 0.6) fires nothing.
const GAP_FLL: &str = "Engine: gap
InputVariable: x
  enabled: true
  range: 0 1
  lock-range: false
  term: lo Triangle 0 0.2 0.4
  term: hi Triangle 0.6 0.8 1.0
OutputVariable: y
  enabled: true
  range: -2 4
  lock-range: false
  aggregation: Maximum
  defuzzifier: Centroid 200
  default: nan
  lock-previous: false
  term: neg Triangle -2 -1 0
  term: pos Triangle 1 2 3
RuleBlock: rb
  enabled: true
  conjunction: Minimum
  disjunction: Maximum
  implication: Minimum
  activation: General
  rule: if x is lo then y is neg
  rule: if x is hi then y is pos
";

fn gap_engine(d: Defuzz, policy: NoRule, default: f64) -> Engine {
    let mut def = fll::parse(GAP_FLL, Path::new("gap.fll")).unwrap();
    def.set_defuzz(d);
    def.set_no_rule(policy, Some(default));
    Engine::new(def).unwrap()
}

const MODES: [Defuzz; 3] = [Defuzz::Exact, Defuzz::Midpoint(200), Defuzz::Discrete(101)];

/// The sampled modes are off the symmetric centroid by their resolution.
fn tol(d: Defuzz) -> f64 {
    if d == Defuzz::Exact { 1e-12 } else { 0.02 }
}

#[test]
fn nan_policy_gives_nan_only_where_nothing_fires() {
    for d in MODES {
        let e = gap_engine(d, NoRule::Default, f64::NAN);
        let mut s = e.scratch();
        assert!(e.eval1(&[0.5], &mut s).is_nan(), "{d:?}");
        assert!(e.eval1(&[0.45], &mut s).is_nan(), "{d:?}");
        // Triangle (-2,-1,0) is symmetric: centroid -1 whatever the clip.
        assert!((e.eval1(&[0.2], &mut s) + 1.0).abs() < tol(d), "{d:?}");
        assert_eq!(s.no_rule_count, 2);
    }
}

#[test]
fn default_value_policy() {
    for d in MODES {
        let e = gap_engine(d, NoRule::Default, 0.75);
        let mut s = e.scratch();
        assert_eq!(e.eval1(&[0.5], &mut s), 0.75, "{d:?}");
        assert!((e.eval1(&[0.8], &mut s) - 2.0).abs() < tol(d), "{d:?}");
    }
}

#[test]
fn mid_range_policy() {
    for d in MODES {
        let e = gap_engine(d, NoRule::MidRange, f64::NAN);
        let mut s = e.scratch();
        assert_eq!(e.eval1(&[0.5], &mut s), 1.0, "{d:?}: (−2 + 4)/2");
    }
}

#[test]
fn hold_previous_policy() {
    for d in MODES {
        let e = gap_engine(d, NoRule::HoldPrevious, -7.0);
        let mut s = e.scratch();
        // Nothing valid yet: the default.
        assert_eq!(e.eval1(&[0.5], &mut s), -7.0, "{d:?}");
        let y_lo = e.eval1(&[0.3], &mut s);
        assert!((y_lo + 1.0).abs() < tol(d));
        assert_eq!(e.eval1(&[0.5], &mut s), y_lo, "{d:?}: held");
        let y_hi = e.eval1(&[0.7], &mut s);
        assert!((y_hi - 2.0).abs() < tol(d));
        assert_eq!(e.eval1(&[0.55], &mut s), y_hi, "{d:?}: held the newer value");
        // A fresh scratch has no history.
        assert_eq!(e.eval1(&[0.5], &mut e.scratch()), -7.0);
    }
}

#[test]
fn file_keys_select_the_policy() {
    let text = GAP_FLL
        .replace("default: nan", "default: 0.5")
        .replace("lock-previous: false", "lock-previous: true");
    let def = fll::parse(&text, Path::new("gap.fll")).unwrap();
    assert_eq!(def.outputs[0].no_rule, NoRule::HoldPrevious);
    assert_eq!(def.outputs[0].default, 0.5);
}

#[test]
fn cli_no_rule_option() {
    let dir = tmp_dir("fuzzy_norule_cli");
    let (engine, csv) = (dir.join("gap.fll"), dir.join("in.csv"));
    std::fs::write(&engine, GAP_FLL).unwrap();
    std::fs::write(&csv, "x\n0.5\n0.3\n0.5\n").unwrap();
    let run = |extra: &[&str]| -> Vec<f64> {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_itire"))
            .args(["fuzzy", "eval"])
            .arg(&engine)
            .arg("--inputs")
            .arg(&csv)
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).lines().skip(1).map(|l| l.parse::<f64>().unwrap()).collect()
    };
    let same = |got: Vec<f64>, want: [f64; 3]| {
        assert!(got.iter().zip(&want).all(|(g, w)| diff(*g, *w) < 1e-12), "{got:?} vs {want:?}");
    };
    let nan = f64::NAN;
    let exact = ["--defuzz", "exact"];
    same(run(&exact), [nan, -1.0, nan]);
    same(run(&[&exact[..], &["--no-rule", "nan"]].concat()), [nan, -1.0, nan]);
    same(run(&[&exact[..], &["--no-rule", "mid"]].concat()), [1.0, -1.0, 1.0]);
    same(run(&[&exact[..], &["--no-rule", "0.25"]].concat()), [0.25, -1.0, 0.25]);
    let held = run(&[&exact[..], &["--no-rule", "hold"]].concat());
    same(held.clone(), [nan, -1.0, -1.0]);
    assert_eq!(held[1].to_bits(), held[2].to_bits(), "hold repeats the value exactly");
    // Default mode is the file's Centroid 200: a sampled value near −1.
    let y = run(&[])[1];
    assert!(y != -1.0 && (y + 1.0).abs() < 0.02, "{y}");
}

#[test]
fn nan_input_fires_nothing() {
    for d in MODES {
        let e = gap_engine(d, NoRule::Default, 0.5);
        let mut s = e.scratch();
        assert_eq!(e.eval1(&[f64::NAN], &mut s), 0.5, "{d:?}");
        let lin = crate::common::learn(&crate::common::uniform_rows(2000, 3), [5, 5, 5, 5], 7).engine;
        let mut s = lin.scratch();
        assert!(lin.eval1(&[0.1, f64::NAN, 0.2, 0.3], &mut s).is_nan());
    }
}
