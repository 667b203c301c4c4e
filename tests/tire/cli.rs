//! `itire tire` through the real binary: golden values in `--json`, and bad
//! files exiting with code 2 without a panic.

use crate::common::*;
use std::path::Path;
use std::process::{Command, Output};

fn itire(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_itire")).args(args).output().expect("run itire")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "itire failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("missing number `{key}` in {v}"))
}

#[test]
fn golden_table_through_the_binary() {
    let dir = temp_dir("cli-golden");
    let file = dir.join("FSAE_Defaults_original.tir");
    std::fs::write(&file, fsae_original_text()).unwrap();
    let file = file.to_str().unwrap();
    let mut max_err: f64 = 0.0;
    for &(fz, kappa, alpha, gamma, fx, fy) in &GOLDEN {
        let (fz, kappa, alpha, gamma) =
            (fz.to_string(), kappa.to_string(), alpha.to_string(), gamma.to_string());
        let v = json(&itire(&[
            "tire", file, "--fz", &fz, "--kappa", &kappa, "--alpha", &alpha, "--gamma", &gamma, "--vx", "16",
            "--json",
        ]));
        let (ex, ey) = ((f(&v, "fx") - fx).abs(), (f(&v, "fy") - fy).abs());
        max_err = max_err.max(ex).max(ey);
        assert!(ex <= GOLDEN_TOL && ey <= GOLDEN_TOL, "{fz} {kappa} {alpha} {gamma}: {v}");
        for key in
            ["mz", "my", "mx", "mu_x", "mu_y", "kxk", "kya", "sigma_kappa", "sigma_alpha", "a", "b", "re"]
        {
            assert!(f(&v, key).is_finite(), "{key}");
        }
        assert_eq!(v["clamped"]["fz"], false);
    }
    println!("binary golden max |error|: {max_err:.2e} N");

    // Reference point extras at FNOMIN.
    let v = json(&itire(&["tire", file, "--fz", "1000", "--json"]));
    assert!((f(&v, "sigma_kappa") - 0.125).abs() < 1e-12);
    assert!((f(&v, "sigma_alpha") - 0.36).abs() < 1e-12);
    assert!((f(&v, "a") - 0.030234).abs() < 5e-7 && (f(&v, "b") - 0.047375).abs() < 5e-7);
    assert_eq!(f(&v["inputs"], "vx"), 11.1, "default vx = LONGVL");
    assert_eq!(f(&v["inputs"], "pressure"), 85000.0, "default p = INFLPRES");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn options_change_the_result() {
    let dir = temp_dir("cli-options");
    let file = dir.join("fsae.tir");
    std::fs::write(&file, fsae_original_text()).unwrap();
    let file = file.to_str().unwrap();
    let base = json(&itire(&["tire", file, "--fz", "2500", "--alpha", "0.05", "--json"]));
    assert_eq!(base["clamped"]["fz"], true, "FZMAX = 2000");
    let free = json(&itire(&["tire", file, "--fz", "2500", "--alpha", "0.05", "--no-limits", "--json"]));
    assert_eq!(free["clamped"]["fz"], false);
    assert!((f(&free, "fy") - f(&base, "fy")).abs() > 1.0);
    assert_eq!(
        f(&base, "fy"),
        f(&json(&itire(&["tire", file, "--fz", "2000", "--alpha", "0.05", "--json"])), "fy")
    );
    let star = json(&itire(&["tire", file, "--fz", "1000", "--alpha", "0.05", "--alpha-star", "--json"]));
    assert!((f(&star, "fy") + 1598.9692).abs() > 1e-3);
    let mirrored = json(&itire(&["tire", file, "--fz", "1000", "--alpha", "-0.05", "--mirrored", "--json"]));
    // Mirrored: Fy(α) = −Fy_file(−α).
    assert!((f(&mirrored, "fy") - 1598.9692).abs() < GOLDEN_TOL);
    let p = json(&itire(&["tire", file, "--fz", "1000", "--pressure", "100000", "--json"]));
    assert!(f(&p, "a") < 0.030234, "stiffer tire, shorter patch");
    // Readable table.
    let out = itire(&["tire", file, "--fz", "1000", "--kappa", "0.05"]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("Fx") && table.contains("1930.035") && table.contains("sigma_alpha"), "{table}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Writes `text` to `dir/name`; the path as a string.
fn write_in(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// The 1-based line of `key = ...` in `text`.
fn line_of(text: &str, key: &str) -> usize {
    text.lines().position(|l| l.split('=').next().is_some_and(|k| k.trim() == key)).unwrap() + 1
}

fn assert_input_error(out: &Output, must_contain: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "exit code; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for s in must_contain {
        assert!(stderr.contains(s), "`{s}` not in: {stderr}");
    }
}

#[test]
fn bad_files_exit_2_naming_file_line_and_key() {
    let dir = temp_dir("cli-bad");
    let good = fsae_original_text();
    let write = |name: &str, text: &str| write_in(&dir, name, text);

    let text = remove_key(&good, "PDY1");
    let p = write("missing.tir", &text);
    let n = text.lines().count().to_string();
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p, "PDY1", "missing", &n]);

    let text = set_key(&good, "PKX1", "5O");
    let p = write("badnum.tir", &text);
    let line = format!(":{}:", line_of(&text, "PKX1"));
    assert_input_error(&itire(&["tire", &p, "--fz", "1000", "--json"]), &[&p, &line, "PKX1", "5O"]);

    let text = set_key(&good, "FITTYP", "52");
    let p = write("fittyp.tir", &text);
    let line = format!(":{}:", line_of(&text, "FITTYP"));
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p, &line, "FITTYP", "52"]);

    let text: String = good.lines().take(good.lines().count() / 2).map(|l| format!("{l}\n")).collect();
    let p = write("truncated.tir", &text);
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p, "missing", "field"]);

    let p = write("units.tir", &good.replace("'newton'", "'lbf'"));
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p, "FORCE", "SI"]);

    let p = write("garbage.tir", "\u{0}\u{1}not a tir file at all = = =\n[[[\n");
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p]);

    let missing = dir.join("does-not-exist.tir");
    let missing = missing.to_str().unwrap();
    assert_input_error(&itire(&["tire", missing, "--fz", "1000"]), &[missing]);

    // Bad command-line values are input errors too.
    let p = write("ok.tir", &good);
    assert_input_error(&itire(&["tire", &p, "--fz", "NaN"]), &["fz"]);
    assert_input_error(&itire(&["tire", &p, "--fz", "-5"]), &["fz"]);
    assert_input_error(&itire(&["tire", &p, "--fz", "100", "--pressure", "0"]), &["pressure"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runs_on_every_reference_and_vehicle_file() {
    let files = every_tir_file();
    for file in &files {
        let file = file.to_str().unwrap();
        for vx in ["0", "0.001", "0.5", "30"] {
            let v = json(&itire(&[
                "tire", file, "--fz", "1200", "--kappa", "0.1", "--alpha", "0.1", "--vx", vx, "--json",
            ]));
            for key in ["fx", "fy", "mz", "my", "mx", "re", "a", "b"] {
                assert!(f(&v, key).is_finite(), "{file} vx {vx} {key}");
            }
        }
    }
    assert!(Path::new(env!("CARGO_BIN_EXE_itire")).exists());
}

#[test]
fn repeats_quotes_impossible_values_exit_2_and_unknown_sections_warn() {
    let dir = temp_dir("cli-checks");
    let good = fsae_original_text();
    let write = |name: &str, text: &str| write_in(&dir, name, text);

    let text = set_key(&good, "PDY1", "3\nPDY1 = 9.9");
    let (first, p) = (line_of(&text, "PDY1"), write("repeat.tir", &text));
    let (at, earlier) = (format!(":{}:", first + 1), format!("line {first}"));
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p, &at, "PDY1", &earlier]);

    let text = set_key(&good, "FILE_TYPE", "'tir   $ comment");
    let p = write("quote.tir", &text);
    let at = format!(":{}:", line_of(&text, "FILE_TYPE"));
    assert_input_error(&itire(&["tire", &p, "--fz", "1000"]), &[&p, &at, "FILE_TYPE", "unclosed quote"]);

    for (key, value) in [("RIM_RADIUS", "0.3"), ("LMUY", "-0.6"), ("INFLPRES", "0")] {
        let text = set_key(&good, key, value);
        let p = write(&format!("{key}.tir"), &text);
        let at = format!(":{}:", line_of(&text, key));
        assert_input_error(&itire(&["tire", &p, "--fz", "1000", "--json"]), &[&p, &at, key, value]);
    }

    // An unknown section: one warning naming file and line, then the usual result.
    let text = good.replacen("[MODEL]", "[GOODYEAR]\nTEST_DEVICE = 'CALSPAN'\n[MODEL]", 1);
    let p = write("vendor.tir", &text);
    let out = itire(&["tire", &p, "--fz", "1000", "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let at = format!("{p}:{}:", text.lines().position(|l| l == "[GOODYEAR]").unwrap() + 1);
    assert!(stderr.contains("warning") && stderr.contains(&at) && stderr.contains("[GOODYEAR]"), "{stderr}");
    assert_eq!(stderr.matches("warning").count(), 1, "{stderr}");
    let reference = json(&itire(&["tire", &write("plain.tir", &good), "--fz", "1000", "--json"]));
    assert_eq!(json(&out)["fy"], reference["fy"]);
    let _ = std::fs::remove_dir_all(&dir);
}
