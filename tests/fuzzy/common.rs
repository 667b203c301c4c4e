//! Shared helpers of the fuzzy tests: synthetic Wang–Mendel blocks, the
//! reference-data location and the `fuzzylite` peer.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use itire::estimator::fuzzy::{Engine, fld};
use itire::estimator::learn::{ConflictPolicy, CoveragePolicy, LearnSettings, LearnedEngine, wang_mendel};

/// splitmix64 in [0, 1).
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// A smooth nonlinear target of 4 normalised inputs, within [-1, 1].
pub fn target(x: &[f64]) -> f64 {
    ((1.8 * x[0] * (1.0 + 0.3 * x[1])).tanh() * (0.65 + 0.35 * x[2]) - 0.25 * x[3] * x[1]) / 1.25
}

/// Samples uniform in [-1,1]^4 (dense coverage of the grid).
pub fn uniform_rows(n: usize, seed: u64) -> Vec<(Vec<f64>, f64)> {
    let mut r = Rng(seed);
    (0..n)
        .map(|_| {
            let x: Vec<f64> = (0..4).map(|_| r.sym()).collect();
            let y = target(&x);
            (x, y)
        })
        .collect()
}

/// Samples near a 2-D manifold of [-1,1]^4 (correlated strain features, as
/// in the seed): the grid is only sparsely reached.
pub fn manifold_rows(n: usize, seed: u64) -> Vec<(Vec<f64>, f64)> {
    let mut r = Rng(seed);
    (0..n)
        .map(|_| {
            let (u, v) = (r.sym(), r.sym());
            let e = 0.04;
            let x = vec![
                u,
                (0.8 * u + 0.2 * v + e * r.sym()).clamp(-1.0, 1.0),
                (0.9 * (1.5 * u).sin() * 0.9 + 0.1 * v + e * r.sym()).clamp(-1.0, 1.0),
                v,
            ];
            let y = target(&x);
            (x, y)
        })
        .collect()
}

pub const NAMES: [&str; 4] = ["eps_x", "eps_y1f", "eps_y2r", "fz_hat"];

pub fn learn(rows: &[(Vec<f64>, f64)], terms: [usize; 4], out_terms: usize) -> LearnedEngine {
    let settings = LearnSettings {
        input_terms: terms.to_vec(),
        output_terms: out_terms,
        conflict: ConflictPolicy::MaxDegree,
        coverage: CoveragePolicy::None,
    };
    wang_mendel(&NAMES, "y", rows, &settings).expect("learning succeeds")
}

/// `../shared/data/<rel>` beside the checkout, else `/work/shared/data/<rel>`.
pub fn shared_data(rel: &str) -> PathBuf {
    let local = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data").join(rel);
    if local.exists() { local } else { Path::new("/work/shared/data").join(rel) }
}

/// The `fuzzylite` CLI, or `None` with a loud message.
pub fn fuzzylite(test: &str) -> Option<PathBuf> {
    let ok = Command::new("fuzzylite").arg("--help").output().is_ok();
    if ok {
        Some(PathBuf::from("fuzzylite"))
    } else {
        eprintln!(
            "\n!!!!! SKIPPING {test}: the `fuzzylite` command is not installed \
             (apt-get update && apt-get install -y fuzzylite) !!!!!\n"
        );
        None
    }
}

/// A fresh scratch directory under the target dir.
pub fn tmp_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Has fuzzylite evaluate `fll` on `rows`; returns the output columns per row.
pub fn fuzzylite_eval(
    fl: &Path,
    dir: &Path,
    fll: &Path,
    n_inputs: usize,
    rows: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    let inputs = dir.join("inputs.txt");
    std::fs::write(&inputs, fld::to_string(None, rows)).unwrap();
    let out = dir.join("out.fld");
    let st = Command::new(fl)
        .args(["-i", fll.to_str().unwrap(), "-of", "fld", "-d", inputs.to_str().unwrap()])
        .args(["-o", out.to_str().unwrap(), "-decimals", "9"])
        .output()
        .expect("run fuzzylite");
    assert!(st.status.success(), "fuzzylite failed: {}", String::from_utf8_lossy(&st.stderr));
    let f = fld::read(&out).expect("fuzzylite's fld parses");
    assert_eq!(f.rows.len(), rows.len(), "fuzzylite returned {} rows", f.rows.len());
    f.rows.into_iter().map(|r| r[n_inputs..].to_vec()).collect()
}

/// Outputs of `engine` on `rows` (fresh scratch, rows in order).
pub fn eval_all(engine: &Engine, rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut s = engine.scratch();
    rows.iter()
        .map(|r| {
            let mut y = vec![0.0; engine.n_outputs()];
            engine.eval(r, &mut s, &mut y);
            y
        })
        .collect()
}

/// |a−b|, with NaN == NaN counting as 0 and NaN vs number as infinity.
pub fn diff(a: f64, b: f64) -> f64 {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => 0.0,
        (false, false) => (a - b).abs(),
        _ => f64::INFINITY,
    }
}
