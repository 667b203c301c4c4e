//! The shipped estimator blocks mean the same in other tools at their
//! defaults: the Debian `fuzzylite` CLI reading the `.fis` as it is, and our
//! MATLAB mode (`itire fuzzy eval --defuzz matlab`), give the block's value
//! as the cascade computes it. And a product/sum Mamdani block, clipped
//! terms included, has an exact Takagi–Sugeno twin (`fuzzy convert --sugeno`).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::*;
use itire::estimator::fuzzy::{
    self, Defuzz, Engine, EngineDef, InputVariable, NoRule, OutputVariable, Rule, SNorm, TNorm, Term,
    random_rows, sugeno, uniform_partition,
};

/// Every block file of a shipped estimator (`preset` is its folder), both axles.
fn shipped_blocks(preset: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("vehicles/f3");
    let mut files = Vec::new();
    for axle in ["front", "rear"] {
        let dir = root.join(preset).join(axle);
        let mut here: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "fis"))
            .collect();
        here.sort();
        files.extend(here);
    }
    files
}

/// `itire fuzzy eval FILE --defuzz matlab` on `rows`.
fn itire_matlab(dir: &Path, file: &Path, engine: &Engine, rows: &[Vec<f64>]) -> Vec<f64> {
    let csv = dir.join("inputs.csv");
    let names: Vec<&str> = engine.def().inputs.iter().map(|v| v.name.as_str()).collect();
    let mut text = names.join(",") + "\n";
    for r in rows {
        text += &r.iter().map(|x| fuzzy::fmt_num(*x)).collect::<Vec<_>>().join(",");
        text.push('\n');
    }
    std::fs::write(&csv, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_itire"))
        .args([
            "fuzzy",
            "eval",
            file.to_str().unwrap(),
            "--defuzz",
            "matlab",
            "--inputs",
            csv.to_str().unwrap(),
        ])
        .output()
        .expect("run itire fuzzy eval");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines().skip(1).map(|l| l.trim().parse::<f64>().unwrap_or(f64::NAN)).collect()
}

/// Worst |ours − theirs| over the rows, in units of the output range; a NaN
/// on one side only fails.
fn worst_of(file: &Path, what: &str, ours: &[f64], theirs: &[f64], span: f64) -> f64 {
    assert_eq!(ours.len(), theirs.len(), "{}: {what} returned {} rows", file.display(), theirs.len());
    let mut worst = 0.0f64;
    for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
        let d = diff(*a, *b);
        assert!(d.is_finite(), "{} row {k}: ours {a}, {what} {b} (one is nan)", file.display());
        worst = worst.max(d / span);
    }
    worst
}

// fuzzylite evaluates every rule on every row (about 4 s per 1000 rows of a
// 6561-rule block): one test per preset lets the harness run them in parallel.
#[test]
fn fuzzylite_and_matlab_mode_give_the_modern_estimators_values() {
    let Some(fl) = fuzzylite("fuzzylite_and_matlab_mode_give_the_modern_estimators_values") else { return };
    agree_on_blocks(&fl, "estimator", 14);
}

#[test]
fn fuzzylite_and_matlab_mode_give_the_seed_daq_estimators_values() {
    let Some(fl) = fuzzylite("fuzzylite_and_matlab_mode_give_the_seed_daq_estimators_values") else { return };
    agree_on_blocks(&fl, "estimator-seed-daq", 8);
}

/// On 1000 random inputs inside the ranges of each block of `preset`.
fn agree_on_blocks(fl: &Path, preset: &str, blocks: usize) {
    let dir = tmp_dir(&format!("fuzzy_shipped_{preset}"));
    let files = shipped_blocks(preset);
    assert_eq!(files.len(), blocks, "{preset}: blocks of both axles");
    for (i, file) in files.iter().enumerate() {
        let engine = fuzzy::load(file).unwrap();
        let out = &engine.def().outputs[0];
        assert_eq!(out.defuzz, Defuzz::WeightedAverage, "{}: a Takagi–Sugeno block", file.display());
        let span = out.max - out.min;
        let rows = random_rows(&engine, 1000, 7 + i as u64);
        let ours: Vec<f64> = eval_all(&engine, &rows).into_iter().map(|y| y[0]).collect();
        assert!(
            ours.iter().all(|y| y.is_finite()),
            "{}: every input inside the ranges fires",
            file.display()
        );
        let theirs: Vec<f64> =
            fuzzylite_eval(fl, &dir, file, engine.n_inputs(), &rows).into_iter().map(|y| y[0]).collect();
        let fl_worst = worst_of(file, "fuzzylite", &ours, &theirs, span);
        let matlab = itire_matlab(&dir, file, &engine, &rows);
        let m_worst = worst_of(file, "itire --defuzz matlab", &ours, &matlab, span);
        println!(
            "{}: {} rules; fuzzylite {fl_worst:.1e}, matlab mode {m_worst:.1e} of the output range",
            file.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap_or(file).display(),
            engine.def().rules.len()
        );
        assert!(fl_worst <= 1e-6, "{}: fuzzylite off by {fl_worst:e} of the range", file.display());
        assert!(m_worst <= 1e-6, "{}: matlab mode off by {m_worst:e} of the range", file.display());
    }
}

/// A product/sum Mamdani block whose output terms stick out of the range at
/// both ends (cut triangles and trapezoids), of different widths and heights,
/// with rule weights and a rule with two consequents.
fn clipped_mamdani() -> EngineDef {
    let mut rng = Rng(11);
    let inputs: Vec<InputVariable> = ["a", "b"]
        .iter()
        .map(|n| InputVariable {
            name: n.to_string(),
            min: -1.0,
            max: 1.0,
            lock_range: true,
            terms: uniform_partition("t", 5, -1.0, 1.0),
        })
        .collect();
    let output = |name: &str, rng: &mut Rng| {
        let mut terms = Vec::new();
        for k in 0..25 {
            let centre = -1.3 + 2.6 * rng.next();
            let (w1, w2) = (0.05 + 0.6 * rng.next(), 0.05 + 0.6 * rng.next());
            let mut t = if k % 3 == 0 {
                Term::trapezoid(
                    format!("r{k}"),
                    centre - w1,
                    centre - 0.3 * w1,
                    centre + 0.2 * w2,
                    centre + w2,
                )
            } else {
                Term::triangle(format!("r{k}"), centre - w1, centre, centre + w2)
            };
            t.height = 0.4 + 0.6 * rng.next();
            terms.push(t);
        }
        OutputVariable {
            name: name.into(),
            min: -1.0,
            max: 1.0,
            lock_range: false,
            terms,
            aggregation: SNorm::Sum,
            defuzz: Defuzz::Exact,
            no_rule: NoRule::Default,
            default: f64::NAN,
        }
    };
    let outputs = vec![output("y", &mut rng), output("z", &mut rng)];
    let mut rules = Vec::new();
    for c in 0..25 {
        let mut r = Rule::grid(&[c / 5, c % 5], 0, c, 0.2 + 0.8 * rng.next());
        if c % 4 == 0 {
            r.consequent.push((1, 24 - c));
        }
        rules.push(r);
    }
    EngineDef {
        name: "clipped".into(),
        inputs,
        outputs,
        rules,
        conjunction: TNorm::Prod,
        disjunction: SNorm::Max,
        implication: TNorm::Prod,
    }
}

#[test]
fn a_clipped_product_sum_mamdani_block_has_an_exact_sugeno_twin() {
    let mamdani = Engine::new(clipped_mamdani()).unwrap();
    let twin = Engine::new(sugeno::equivalent(mamdani.def()).unwrap()).unwrap();
    // A cut term's constant is its cut centroid, not its peak.
    let cut =
        &mamdani.def().outputs[0].terms.iter().position(|t| t.as_trapezoid().unwrap()[0] < -1.0).unwrap();
    let peak = mamdani.def().outputs[0].terms[*cut].as_trapezoid().unwrap()[1];
    let constant = twin.def().outputs[0].terms[*cut].mf.constant().unwrap();
    assert!((constant - peak).abs() > 1e-3, "term {cut}: constant {constant} vs peak {peak}");
    let rows = random_rows(&mamdani, 2000, 5);
    let (a, b) = (eval_all(&mamdani, &rows), eval_all(&twin, &rows));
    let mut worst = 0.0f64;
    for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
        worst = worst.max(diff(*x, *y));
    }
    println!("clipped Mamdani vs its Sugeno twin: {worst:.1e}");
    assert!(worst <= 1e-12, "{worst:e}");
    // The twin round-trips through both formats unchanged.
    let dir = tmp_dir("fuzzy_sugeno_twin");
    for name in ["rt.fis", "rt.fll"] {
        let path = dir.join(name);
        fuzzy::save(&path, twin.def(), 100).unwrap();
        let mut back = fuzzy::read_def(&path).unwrap();
        back.name = twin.def().name.clone();
        assert_eq!(&back, twin.def(), "{name}");
    }
    // And fuzzylite reads the twin's .fis to the same values.
    let Some(fl) = fuzzylite("a_clipped_product_sum_mamdani_block_has_an_exact_sugeno_twin") else { return };
    let path = dir.join("twin.fis");
    fuzzy::save(&path, twin.def(), 100).unwrap();
    let theirs = fuzzylite_eval(&fl, &dir, &path, 2, &rows);
    let mut worst = 0.0f64;
    for (x, y) in a.iter().flatten().zip(theirs.iter().flatten()) {
        worst = worst.max(diff(*x, *y) / 2.0);
    }
    println!("clipped Mamdani (ours, exact) vs fuzzylite on the twin: {worst:.1e} of the range");
    assert!(worst <= 1e-6, "{worst:e}");
}

/// `itire calibrate --rule-base compact` gives an estimator that fits a tire
/// module: every block at most `MAX_RULES_PER_BLOCK` rules, every axle's
/// folder (blocks, manifest, trends: everything the estimator reads) at most
/// `MAX_AXLE_BYTES`; and fuzzylite evaluates its blocks (linear and constant
/// consequents) to itire's values.
#[test]
fn a_compact_calibration_fits_a_tire_module() {
    use itire::calibrate::compact::{MAX_AXLE_BYTES, MAX_RULES_PER_BLOCK};
    let out = tmp_dir("fuzzy_compact_calibration");
    let status = Command::new(env!("CARGO_BIN_EXE_itire"))
        .args(["calibrate", "--rule-base", "compact", "--out", out.to_str().unwrap()])
        .output()
        .expect("itire calibrate");
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let fl = fuzzylite("a_compact_calibration_fits_a_tire_module");
    for axle in ["front", "rear"] {
        let dir = out.join(axle);
        let mut bytes = 0;
        let mut blocks = Vec::new();
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.unwrap().path();
            bytes += std::fs::metadata(&path).unwrap().len();
            if path.extension().is_some_and(|x| x == "fis") {
                let rules = fuzzy::load(&path).unwrap().def().rules.len();
                println!("{}: {rules} rules", path.display());
                assert!(rules <= MAX_RULES_PER_BLOCK, "{}: {rules} rules", path.display());
                blocks.push(path);
            }
        }
        println!("{}: {bytes} bytes", dir.display());
        assert_eq!(blocks.len(), 7, "{}: the `itire` cascade's seven blocks", dir.display());
        assert!(bytes <= MAX_AXLE_BYTES, "{}: {bytes} bytes, more than {MAX_AXLE_BYTES}", dir.display());
        if let Some(fl) = &fl {
            blocks.sort();
            for (i, file) in blocks.iter().enumerate() {
                let engine = fuzzy::load(file).unwrap();
                let out = &engine.def().outputs[0];
                let span = out.max - out.min;
                let rows = random_rows(&engine, 300, 41 + i as u64);
                let ours: Vec<f64> = eval_all(&engine, &rows).into_iter().map(|y| y[0]).collect();
                let theirs: Vec<f64> = fuzzylite_eval(fl, &dir, file, engine.n_inputs(), &rows)
                    .into_iter()
                    .map(|y| y[0])
                    .collect();
                let worst = worst_of(file, "fuzzylite", &ours, &theirs, span);
                assert!(worst <= 1e-6, "{}: fuzzylite off by {worst:e} of the range", file.display());
            }
        }
    }
}

/// The `.fis` reader's plain-rule scanner (the fast path the shipped blocks
/// take) gives the same engine as the general rule reader on every shipped
/// block of both presets.
#[test]
fn the_plain_rule_scanner_reads_every_shipped_block_as_the_general_reader() {
    use itire::estimator::fuzzy::fis;
    for preset in ["estimator", "estimator-seed-daq"] {
        let files = shipped_blocks(preset);
        assert!(files.len() >= 8, "{preset}: {} blocks", files.len());
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap();
            let fast = fis::parse(&text, &file).unwrap();
            let reference = fis::parse_reference(&text, &file).unwrap();
            assert!(fast.rules.len() > 100, "{}: {} rules", file.display(), fast.rules.len());
            // By their debug text: a NaN default equals itself there, and
            // every number is written in its shortest exact form.
            assert!(
                format!("{fast:?}") == format!("{reference:?}"),
                "{}: the two readers differ",
                file.display()
            );
        }
    }
}

/// On rule lines off the plain path (negation, hedges, out-of-range or
/// overlong indices, other connectives and weights, odd blanks, missing
/// parts), the scanner hands over to the general reader: same engine or same
/// error, and with errors in several parallel chunks of a 28 561-rule block
/// the first in the file is reported.
#[test]
fn the_plain_rule_scanner_agrees_with_the_general_reader_off_its_path() {
    use itire::estimator::fuzzy::fis;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("vehicles/f3/estimator/front");
    let file = dir.join("fx.fis");
    let text = std::fs::read_to_string(&file).unwrap();
    let rules_at = text.lines().position(|l| l == "[Rules]").unwrap() + 1;
    let variants = [
        "-1 1 1 1, 1 (1.0) : 1",
        "1 -0 1 1, 1 (1.0) : 1",
        "1 1.5 1 1, 1 (1.0) : 1",
        "1 1 1 14, 1 (1.0) : 1",
        "0 0 0 0, 1 (1.0) : 1",
        "1 1 1 1, 0 (1.0) : 1",
        "1 1 1 1, 28562 (1.0) : 1",
        "1 1 1 0000000001, 1 (1.0) : 1",
        "1 1 1 01, 01 (1.0) : 1",
        "+1 1 1 1, 1 (1.0) : 1",
        "1 1 1 1 1, 1 (1.0) : 1",
        "1 1 1, 1 (1.0) : 1",
        "1 1 1 1, 1 2 (1.0) : 1",
        "1 1 1 1, 1 (0.5) : 1",
        "1 1 1 1, 1 ( 0.25 ) : 2",
        "1 1 1 1, 1 (-1) : 1",
        "1 1 1 1, 1 (inf) : 1",
        "1 1 1 1, 1 (1.0) : 1.0",
        "1 1 1 1, 1 (1.0) : 3",
        "1 1 1 1, 1 (1.0) :1",
        "1\t1 1 1,1(1):2",
        "1 1 1 1, 1 (1.0)",
        "1 1 1 1, 1 1.0) : 1",
        "1 1 1 1 1 (1.0) : 1",
        "1 1 1 1x, 1 (1.0) : 1",
        "1 1 1 1, 1 (1.0) : 1 1",
        "1 1 1 1, 1, 1 (1.0) : 1",
    ];
    let edit = |edits: &[(usize, &str)]| -> String {
        let mut lines: Vec<&str> = text.lines().collect();
        for &(k, v) in edits {
            lines[rules_at + k] = v;
        }
        lines.join("\n")
    };
    let outcome = |t: &str, fast: bool| {
        let parsed = if fast { fis::parse(t, &file) } else { fis::parse_reference(t, &file) };
        // Debug text: NaN defaults compare equal, numbers are exact.
        parsed.map(|d| format!("{d:?}")).map_err(|e| e.to_string())
    };
    for v in variants {
        // In the first chunk and in a later one.
        for k in [3, 20_000] {
            let t = edit(&[(k, v)]);
            let (fast, reference) = (outcome(&t, true), outcome(&t, false));
            assert!(fast == reference, "rule `{v}` at {k}: {:?} against {:?}", fast.err(), reference.err());
        }
    }
    let t = edit(&[(25_000, "1 1 1 99, 1 (1.0) : 1"), (9_000, "1 1 1 1, 1 (1.0) : 7")]);
    let fast = outcome(&t, true).unwrap_err();
    assert_eq!(fast, outcome(&t, false).unwrap_err());
    assert!(fast.contains(&format!("fx.fis:{}:", rules_at + 9_000 + 1)), "{fast}");
}
