//! Unsupported or malformed engine files are errors naming file, line and
//! keyword; the CLI exits with code 2 and never panics on them.

use crate::common::*;
use itire::estimator::fuzzy::{fis, fll};
use std::path::Path;

const FIS_OK: &str = "[System]
Name='t'
Type='mamdani'
Version=2.0
NumInputs=1
NumOutputs=1
NumRules=2
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='x'
Range=[0 1]
NumMFs=2
MF1='lo':'trimf',[-1 0 1]
MF2='hi':'trimf',[0 1 2]

[Output1]
Name='y'
Range=[0 1]
NumMFs=2
MF1='lo':'trimf',[-1 0 1]
MF2='hi':'trimf',[0 1 2]

[Rules]
1, 1 (1) : 1
2, 2 (1) : 1
";

const FLL_OK: &str = "Engine: t
InputVariable: x
  enabled: true
  range: 0 1
  term: lo Triangle -1 0 1
  term: hi Triangle 0 1 2
OutputVariable: y
  enabled: true
  range: 0 1
  aggregation: Maximum
  defuzzifier: Centroid 100
  default: nan
  term: lo Triangle -1 0 1
  term: hi Triangle 0 1 2
RuleBlock: rb
  enabled: true
  conjunction: Minimum
  disjunction: Maximum
  implication: Minimum
  activation: General
  rule: if x is lo then y is lo
  rule: if x is hi then y is hi
";

/// Replaces the line starting with `from` by `to`; returns text and its 1-based line.
fn edit(base: &str, from: &str, to: &str) -> (String, usize) {
    let lines: Vec<&str> = base.lines().collect();
    let at =
        lines.iter().position(|l| l.trim_start().starts_with(from)).unwrap_or_else(|| panic!("no `{from}`"));
    let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    out[at] = to.to_string();
    (out.join("\n") + "\n", at + 1)
}

fn check(msg: &str, file: &str, line: usize, keyword: &str) {
    assert!(msg.starts_with(file), "`{msg}` does not name the file {file}");
    assert!(msg.contains(&format!(":{line}:")), "`{msg}` does not name line {line}");
    assert!(msg.contains(&format!("`{keyword}`")), "`{msg}` does not name the keyword {keyword}");
}

#[test]
fn good_files_parse() {
    fis::parse(FIS_OK, Path::new("ok.fis")).unwrap();
    fll::parse(FLL_OK, Path::new("ok.fll")).unwrap();
}

#[test]
fn bad_fis_files_name_file_line_and_keyword() {
    let cases = [
        ("Type=", "Type='sugeno'", "Type"),
        ("DefuzzMethod", "DefuzzMethod='bisector'", "DefuzzMethod"),
        ("DefuzzMethod", "DefuzzMethod='mom'", "DefuzzMethod"),
        ("AndMethod", "AndMethod='mycustom'", "AndMethod"),
        ("AggMethod", "AggMethod='bounded'", "AggMethod"),
        ("MF2='hi':'trimf',[0 1 2]", "MF2='hi':'sigmf',[0 1]", "MF2"),
        ("MF1='lo':'trimf',[-1 0 1]", "MF1='lo':'trimf',[-1 0]", "MF1"),
        ("MF1='lo':'trimf',[-1 0 1]", "MF1='lo':'trimf',[1 0 -1]", "MF1"),
        ("Range=[0 1]", "Range=[0 one]", "Range"),
        ("Range=[0 1]", "Range=[1 0]", "Range"),
        ("Range=[0 1]", "Range=[1 1]", "Range"),
        ("Range=[0 1]", "Range=[0 inf]", "Range"),
        ("1, 1 (1) : 1", "1.2, 1 (1) : 1", "hedge"),
        ("1, 1 (1) : 1", "1, 1 (1) : 3", "connective"),
        ("1, 1 (1) : 1", "1, 1 (-0.5) : 1", "weight"),
        ("1, 1 (1) : 1", "1, 1 (inf) : 1", "weight"),
        ("1, 1 (1) : 1", "3, 1 (1) : 1", "rule"),
        ("1, 1 (1) : 1", "1 1, 1 (1) : 1", "rule"),
        ("NumInputs", "NumInputs=2", "NumInputs"),
        ("NumRules", "NumRules=5", "NumRules"),
        ("Version", "Colour=2", "Colour"),
        ("NumMFs", "NumMFs=4", "NumMFs"),
        ("NumMFs", "NumMFs=1", "NumMFs"),
    ];
    for (from, to, kw) in cases {
        let (text, line) = edit(FIS_OK, from, to);
        let e = fis::parse(&text, Path::new("bad.fis")).expect_err(to);
        check(&e.to_string(), "bad.fis", line, kw);
    }
}

#[test]
fn inverted_ranges_say_what_is_expected() {
    let (text, line) = edit(FIS_OK, "Range=[0 1]", "Range=[1 0]");
    let msg = fis::parse(&text, Path::new("range.fis")).unwrap_err().to_string();
    check(&msg, "range.fis", line, "Range");
    assert!(msg.contains("[1, 0]") && msg.contains("min < max"), "{msg}");
    let (text, line) = edit(FLL_OK, "range: 0 1", "  range: 1 0");
    let msg = fll::parse(&text, Path::new("range.fll")).unwrap_err().to_string();
    check(&msg, "range.fll", line, "range");
    assert!(msg.contains("min < max"), "{msg}");
}

#[test]
fn bad_term_parameters_say_what_is_expected() {
    let fis_case = |to: &str| {
        let (text, line) = edit(FIS_OK, "MF1='lo':'trimf',[-1 0 1]", to);
        let msg = fis::parse(&text, Path::new("mf.fis")).unwrap_err().to_string();
        check(&msg, "mf.fis", line, "MF1");
        msg
    };
    let msg = fis_case("MF1='lo':'trimf',[1 0 -1]");
    assert!(msg.contains("a=1 b=0 c=-1") && msg.contains("a ≤ b ≤ c"), "{msg}");
    let msg = fis_case("MF1='lo':'trimf',[-1 0]");
    assert!(msg.contains("takes 3 parameters [a b c], found 2"), "{msg}");
    let msg = fis_case("MF1='lo':'gaussmf',[0 0.5]");
    assert!(msg.contains("sd=0") && msg.contains("sd > 0"), "{msg}");
    let (text, line) = edit(FLL_OK, "term: lo Triangle -1 0 1", "  term: lo Triangle -1 0");
    let msg = fll::parse(&text, Path::new("mf.fll")).unwrap_err().to_string();
    check(&msg, "mf.fll", line, "term");
    assert!(msg.contains("takes 3 parameters (a b c) and an optional height, found 2"), "{msg}");
    let (text, _) = edit(FLL_OK, "term: lo Triangle -1 0 1", "  term: lo Trapezoid 0 2 1 3");
    let msg = fll::parse(&text, Path::new("mf.fll")).unwrap_err().to_string();
    assert!(msg.contains("a ≤ b ≤ c ≤ d"), "{msg}");
}

#[test]
fn fis_num_mfs_must_match_the_mf_lines() {
    // [Output1] declares 3 but has 2: the error names the section, the count
    // expected and the count found.
    let at = FIS_OK.find("[Output1]").unwrap();
    let text = format!("{}{}", &FIS_OK[..at], FIS_OK[at..].replacen("NumMFs=2", "NumMFs=3", 1));
    let line = text.lines().position(|l| l == "NumMFs=3").unwrap() + 1;
    let e = fis::parse(&text, Path::new("count.fis")).unwrap_err();
    check(&e.to_string(), "count.fis", line, "NumMFs");
    let msg = e.to_string();
    assert!(msg.contains("[Output1]") && msg.contains("expects 3") && msg.contains("found 2"), "{msg}");
}

#[test]
fn fis_terms_may_come_in_any_order_but_once_each() {
    // Out of order: the same engine as in order.
    let swapped = FIS_OK.replacen(
        "MF1='lo':'trimf',[-1 0 1]\nMF2='hi':'trimf',[0 1 2]",
        "MF2='hi':'trimf',[0 1 2]\nMF1='lo':'trimf',[-1 0 1]",
        1,
    );
    assert_ne!(swapped, FIS_OK);
    let (a, b) = (
        fis::parse(FIS_OK, Path::new("ok.fis")).unwrap(),
        fis::parse(&swapped, Path::new("sw.fis")).unwrap(),
    );
    assert_eq!(a, b);
    // A number given twice, in order (MF1, MF2, MF2) and after one out of
    // order (MF2, MF1, MF2): the error names the second one's line.
    for (text, name) in [(FIS_OK.to_string(), "in order"), (swapped, "out of order")] {
        let (text, line) = edit(&text, "NumMFs=2", "NumMFs=3");
        let lines: Vec<&str> = text.lines().collect();
        let last_mf = (line..lines.len()).take_while(|&i| lines[i].starts_with("MF")).last().unwrap();
        let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        out.insert(last_mf + 1, "MF2='again':'trimf',[0 1 2]".into());
        let e = fis::parse(&(out.join("\n") + "\n"), Path::new("twice.fis")).expect_err(name);
        check(&e.to_string(), "twice.fis", last_mf + 2, "MF2");
        assert!(e.to_string().contains("defined twice"), "{name}: {e}");
    }
}

#[test]
fn bad_fll_files_name_file_line_and_keyword() {
    let cases = [
        ("defuzzifier", "  defuzzifier: Bisector 100", "defuzzifier"),
        ("defuzzifier", "  defuzzifier: WeightedAverage TakagiSugeno", "defuzzifier"),
        ("term: hi Triangle 0 1 2", "  term: hi Sigmoid 0.5 10", "term"),
        ("term: lo Triangle -1 0 1", "  term: lo Triangle -1 0", "term"),
        ("rule: if x is lo", "  rule: if x is very lo then y is lo", "very"),
        ("rule: if x is lo", "  rule: if x is lo then y is somewhat lo", "somewhat"),
        ("rule: if x is lo", "  rule: if x is medium then y is lo", "medium"),
        ("rule: if x is lo", "  rule: if z is lo then y is lo", "z"),
        ("rule: if x is lo", "  rule: if (x is lo) then y is lo", "(x"),
        ("rule: if x is lo", "  rule: if x is lo then y is lo with heavy", "with"),
        ("rule: if x is lo", "  rule: if x is lo then y is lo with -1", "with"),
        ("conjunction", "  conjunction: EinsteinProduct", "conjunction"),
        ("aggregation", "  aggregation: DrasticSum", "aggregation"),
        ("activation", "  activation: Highest 2", "activation"),
        ("range: 0 1", "  range: 0", "range"),
        ("range: 0 1", "  range: 1 0", "range"),
        ("range: 0 1", "  range: nan 1", "range"),
        ("enabled: true", "  enabled: maybe", "enabled"),
        ("default", "  frobnicate: 3", "frobnicate"),
    ];
    for (from, to, kw) in cases {
        let (text, line) = edit(FLL_OK, from, to);
        let e = fll::parse(&text, Path::new("bad.fll")).expect_err(to);
        check(&e.to_string(), "bad.fll", line, kw);
    }
    // A second rule block is not supported.
    let text = format!("{FLL_OK}RuleBlock: second\n");
    let e = fll::parse(&text, Path::new("bad.fll")).unwrap_err();
    check(&e.to_string(), "bad.fll", FLL_OK.lines().count() + 1, "RuleBlock");
}

#[test]
fn cli_exits_2_on_bad_engine_or_inputs() {
    let dir = tmp_dir("fuzzy_errors_cli");
    let bin = env!("CARGO_BIN_EXE_itire");
    let (bad, good, csv) = (dir.join("bad.fis"), dir.join("good.fll"), dir.join("in.csv"));
    std::fs::write(&bad, edit(FIS_OK, "Type=", "Type='sugeno'").0).unwrap();
    std::fs::write(&good, FLL_OK).unwrap();
    let run = |engine: &Path, csv_text: &str, extra: &[&str]| {
        std::fs::write(&csv, csv_text).unwrap();
        let out = std::process::Command::new(bin)
            .args(["fuzzy", "eval"])
            .arg(engine)
            .arg("--inputs")
            .arg(&csv)
            .args(extra)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    let (code, err, _) = run(&bad, "x\n0.5\n", &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("bad.fis:3:") && err.contains("Type"), "{err}");
    for (csv_text, needle) in [
        ("x,w\n0.5,1\n", "`w`"), // unknown column
        ("w\n0.5\n", "`w`"),     // missing input
        ("x\nabc\n", ":2"),      // bad number, line 2
        ("x\n0.5,1\n", ":2"),    // ragged row
        ("", "empty"),
    ] {
        let (code, err, _) = run(&good, csv_text, &[]);
        assert_eq!(code, Some(2), "{csv_text:?}: {err}");
        assert!(err.contains(needle), "{csv_text:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    for extra in [["--defuzz", "bisector"], ["--defuzz", "midpoint:0"], ["--no-rule", "sometimes"]] {
        let (code, err, _) = run(&good, "x\n0.5\n", &extra);
        assert_eq!(code, Some(2), "{extra:?}: {err}");
    }
    // Non-finite values name the file, line and column, and print no output.
    for cell in ["NaN", "nan", "inf", "-inf", "1e400"] {
        let (code, err, out) = run(&good, &format!("x\n0.5\n{cell}\n"), &[]);
        assert_eq!(code, Some(2), "{cell}: {err}");
        let at = format!("in.csv:3: field `x`: `{cell}`: expected a finite number");
        assert!(err.contains(&at), "{cell}: {err}");
        assert!(out.is_empty(), "{cell}: partial output {out}");
    }
    let (code, err, out) = run(&good, "x\n0.25\n1\n", &[]);
    assert_eq!(code, Some(0), "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "y");
    assert_eq!(lines.len(), 3);
    // A spreadsheet's byte-order mark before the header changes nothing.
    let (code, err, bom) = run(&good, "\u{feff}x\n0.25\n1\n", &[]);
    assert_eq!((code, bom), (Some(0), out), "{err}");
}
