//! Helpers shared by the tire tests.
#![allow(dead_code)]

use itire::tire::{MagicFormula, MfOptions, SlipInput, TireParams};
use std::path::{Path, PathBuf};

/// A reference .tir file under `shared/data/tir/`: `../shared` beside the
/// checkout (CI), else `/work/shared` (engineer worktrees).
pub fn shared_tir(name: &str) -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let candidates =
        [manifest.join("../shared/data/tir").join(name), PathBuf::from("/work/shared/data/tir").join(name)];
    for c in &candidates {
        if c.is_file() {
            return c.clone();
        }
    }
    panic!("reference file {name} not found in {candidates:?}");
}

pub fn vehicle_tir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("vehicles").join(name)
}

/// Every reference `.tir` in ../shared/data and both of the car's.
pub fn every_tir_file() -> [PathBuf; 5] {
    [
        shared_tir("FSAE_Defaults.tir"),
        shared_tir("car145_70R13.tir"),
        shared_tir("fsae190_50R10.tir"),
        vehicle_tir("f3_front.tir"),
        vehicle_tir("f3_rear.tir"),
    ]
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Replaces the value of `key` (upper-case match, outside [UNITS]) keeping
/// the rest of the line.
pub fn set_key(text: &str, key: &str, value: &str) -> String {
    let mut section = String::new();
    let mut found = false;
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            section = t.trim_matches(|c| c == '[' || c == ']').to_ascii_uppercase();
        }
        let mut written = false;
        if section != "UNITS"
            && let Some(eq) = line.find('=')
            && line[..eq].trim().eq_ignore_ascii_case(key)
        {
            let rest = &line[eq + 1..];
            let comment = rest.find('$').map(|i| &rest[i..]).unwrap_or("");
            out.push_str(&format!("{} = {}   {}\n", &line[..eq].trim_end(), value, comment));
            written = true;
            found = true;
        }
        if !written {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(found, "key {key} not in text");
    out
}

/// Drops every line whose key is `key`.
pub fn remove_key(text: &str, key: &str) -> String {
    let mut out = String::new();
    let mut found = false;
    for line in text.lines() {
        if let Some(eq) = line.find('=')
            && line[..eq].trim().eq_ignore_ascii_case(key)
        {
            found = true;
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    assert!(found, "key {key} not in text");
    out
}

/// MFeval's original FSAE_Defaults.tir. The shared copy is the edited one of
/// tire.md §2.4 (LHRIC/LapSim: FNOMIN 800, INFLPRES 82737.1, R0 0.20574 ...);
/// the §3.7 golden table is for the original (nusfsae/NUS_LTS
/// doc/examples/FSAE_Defaults.tir), which differs in exactly these seven
/// values, so restore them. All MF coefficients are taken from the shared file.
pub fn fsae_original_text() -> String {
    let mut t = read(&shared_tir("FSAE_Defaults.tir"));
    for (k, v) in [
        ("UNLOADED_RADIUS", "0.26"),
        ("ASPECT_RATIO", "0.55"),
        ("INFLPRES", "85000"),
        ("MASS", "9.3"),
        ("FNOMIN", "1000"),
        ("DREFF", "0.24"),
        ("FREFF", "0.01"),
    ] {
        t = set_key(&t, k, v);
    }
    t
}

pub fn parse(text: &str) -> TireParams {
    TireParams::parse(text, Path::new("test.tir")).unwrap_or_else(|e| panic!("{e}"))
}

pub fn fsae_original() -> MagicFormula {
    MagicFormula::new(parse(&fsae_original_text()), MfOptions::default())
}

pub fn load(path: &Path) -> MagicFormula {
    MagicFormula::new(TireParams::from_file(path).unwrap_or_else(|e| panic!("{e}")), MfOptions::default())
}

pub fn point(fz: f64, kappa: f64, alpha: f64, gamma: f64) -> SlipInput {
    SlipInput { fz, kappa, alpha, gamma, vx: 16.0, pressure: 0.0, omega: 0.0 }
}

/// §3.7 golden table: (Fz, κ, α, γ, Fx, Fy); Vx = 16 m/s, p = INFLPRES,
/// alpha_star off.
pub const GOLDEN: [(f64, f64, f64, f64, f64, f64); 8] = [
    (1000.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (1000.0, 0.0, 0.05, 0.0, 0.0, -1598.9692),
    (1000.0, 0.05, 0.0, 0.0, 1930.0353, 0.0),
    (1000.0, 0.05, 0.05, 0.0, 1803.2115, -1553.5638),
    (800.0, -0.1, 0.1, 0.02, -1753.4363, -1885.9186),
    (1500.0, 0.0, -0.08, 0.0, 0.0, 2794.2869),
    (400.0, 0.15, -0.15, -0.03, 790.9179, 1039.4971),
    (2000.0, -0.02, 0.2, 0.05, 649.1287, -4713.9076),
];

/// The table is printed to 4 decimals: a correct value is within 5e-5 of it
/// after rounding; on top of that we allow the 1e-6 N of the brief.
pub const GOLDEN_TOL: f64 = 5e-5 + 1e-6;

/// A fresh scratch directory for this test process.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("itire-tire-{}-{}", tag, std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}
