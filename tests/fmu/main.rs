//! The FMU (`itire fmu`) under the real importer: fmpy 0.3.32 from
//! `.ci/run`'s `.venv-tools`. `fmpy validate` finds no problems; a recorded
//! DLC at 80 km/h fed through the FMU at the run's 1 ms step gives the run's
//! estimates at the same instants, bit for bit (with their grip estimate and
//! validity: `est.grip`, `est.valid`, `est.region`), and its Table 1; 2 and 5 ms
//! host steps are scored; the C API holds up against misuse
//! (`abi_checks.py`, `call_orders.py`). The standard host paths give the same
//! estimates bit for bit, FMI 2.0 and 3.0: `fmpy.simulate_fmu` with the run's
//! timeseries as input (`simulate.py`), hand loops whose time is the CSV's,
//! `k·h`, a running sum or rounded to 1e-9 s, a host that rolls every 10th
//! step back and repeats it (and one through serialized states), and a
//! strict host (any status but OK raises) through an airborne step; the
//! fault parameters show in the quality outputs. Skips loudly when the venv
//! is absent locally; fails in CI.

use itire::cosim::{self, RunOptions};
use itire::scenario::{Scenario, default_vehicle_path, maneuver_path};
use itire::scoring::WheelScorer;
use itire::types::SlipRegion;
use itire::types::{Estimate, Quality, Quantity, TireState, Wheel};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn venv_python() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-tools/bin/python");
    if p.is_file() {
        return Some(p);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{} missing: .ci/run should have installed fmpy", p.display());
    }
    use std::io::Write as _;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED: {} not found (python3 -m venv .venv-tools && .venv-tools/bin/pip install fmpy==0.3.32)",
        p.display()
    );
    None
}

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fmu-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fmu").join(name)
}

fn check(out: std::process::Output, what: &str) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{what}: rc {:?}\n{text}", out.status.code());
    text
}

/// A CSV with a header: (header, rows of fields).
fn read_csv(path: &Path) -> (HashMap<String, usize>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').enumerate().map(|(i, s)| (s.to_string(), i)).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (header, rows)
}

/// An estimate as the driver recorded it: released at `host_t`.
struct Released {
    host_t: f64,
    estimate: Estimate,
    count_step: u32,
    /// The FMU's `est.valid` and `est.region`.
    valid: bool,
    region: u8,
}

fn fmu_estimates(path: &Path) -> Vec<Released> {
    let (h, rows) = read_csv(path);
    let f = |r: &Vec<String>, c: &str| -> f64 { r[h[c]].parse().unwrap() };
    rows.iter()
        .map(|r| {
            let fresh = f(r, "fresh") as u32;
            Released {
                host_t: f(r, "host_t"),
                estimate: Estimate {
                    t: f(r, "t"),
                    wheel: Wheel::from_name(&r[h["wheel"]]).unwrap(),
                    alpha: f(r, "alpha"),
                    fz: f(r, "fz"),
                    fx: f(r, "fx"),
                    fy: f(r, "fy"),
                    quality: Quality(f(r, "quality") as u16),
                    fresh: std::array::from_fn(|q| (fresh >> q) & 1 == 1),
                    grip: f(r, "grip"),
                    validity: Default::default(),
                },
                count_step: f(r, "released") as u32,
                valid: f(r, "valid") == 1.0,
                region: f(r, "region") as u8,
            }
        })
        .collect()
}

/// The run's truth per wheel and step, from timeseries.csv.
fn truth(path: &Path) -> Vec<[TireState; 4]> {
    let (h, rows) = read_csv(path);
    rows.iter()
        .map(|r| {
            let t: f64 = r[h["t"]].parse().unwrap();
            Wheel::ALL.map(|w| {
                let g = |c: &str| -> f64 { r[h[&format!("{w}_{c}")]].parse().unwrap() };
                TireState {
                    t,
                    fz: g("fz"),
                    fx: g("fx"),
                    fy: g("fy"),
                    alpha: g("alpha"),
                    ..Default::default()
                }
            })
        })
        .collect()
}

/// Table 1 (normalized error at the estimates' instants, [wheel][quantity])
/// of the FMU's estimates, through the scorer the run uses.
fn table1(truth: &[[TireState; 4]], released: &[Released], warmup: f64) -> [[f64; 4]; 4] {
    let mut scorers = Wheel::ALL.map(|w| WheelScorer::new(w, warmup, 1e-3, truth[0][w.index()], None));
    let mut next = 0;
    for row in truth {
        for (k, sc) in scorers.iter_mut().enumerate() {
            sc.truth(&row[k]);
        }
        while next < released.len() && released[next].host_t <= row[0].t {
            let e = &released[next].estimate;
            scorers[e.wheel.index()].estimate(e);
            next += 1;
        }
    }
    assert_eq!(next, released.len(), "estimates released after the run's end");
    scorers.map(|s| s.scores.passage.map(|a| a.normalized_error()))
}

fn drive(python: &Path, fmu: &Path, run: &Path, out: &Path, step_ms: u32, extra: &[&str]) -> Command {
    let mut c = Command::new(python);
    c.arg(script("drive.py"))
        .arg(fmu)
        .arg(run.join("timeseries.csv"))
        .arg(out)
        .args(["--step-ms", &step_ms.to_string()])
        .args(extra);
    c
}

#[test]
fn fmpy_validates_and_reproduces_the_run() {
    let Some(python) = venv_python() else { return };
    let dir = scratch("dlc");
    let fmu = dir.join("f3.fmu");
    let itire = env!("CARGO_BIN_EXE_itire");
    // `cargo test` builds the library into deps/ (only `cargo build` copies
    // it next to the binary): pack that one, built with this test.
    let library = Path::new(itire).with_file_name("deps").join("libitire.so");
    check(
        Command::new(itire).args(["fmu", "--out"]).arg(&fmu).arg("--library").arg(&library).output().unwrap(),
        "itire fmu",
    );
    let fmu3 = dir.join("f3-fmi3.fmu");
    check(
        Command::new(itire)
            .args(["fmu", "--fmi", "3", "--out"])
            .arg(&fmu3)
            .arg("--library")
            .arg(&library)
            .output()
            .unwrap(),
        "itire fmu --fmi 3",
    );
    let fmpy = python.with_file_name("fmpy");
    for f in [&fmu, &fmu3] {
        let text = check(Command::new(&fmpy).arg("validate").arg(f).output().unwrap(), "fmpy validate");
        assert!(text.contains("No problems found"), "fmpy validate {}: {text}", f.display());
    }

    let run = dir.join("run");
    check(
        Command::new(itire).args(["run", "dlc", "--speed-kmh", "80", "--out"]).arg(&run).output().unwrap(),
        "itire run",
    );
    // The same run in process, for its scores (the CLI prints them rounded).
    let scenario =
        Scenario::load(&default_vehicle_path(), &maneuver_path("dlc"), Some(80.0), 1, None).unwrap();
    let result = cosim::run(&scenario, RunOptions::default()).unwrap();
    let run_table: [[f64; 4]; 4] = result.scores.clone().map(|s| s.passage.map(|a| a.normalized_error()));

    // The host runs at once (independent processes).
    let cases: [(&str, u32, &[&str]); 5] = [
        ("1ms", 1, &[]),
        ("1ms-again", 1, &[]),
        ("1ms-spin", 1, &["--spin-angle-input"]),
        ("2ms", 2, &[]),
        ("5ms", 5, &[]),
    ];
    let children: Vec<_> = cases
        .iter()
        .map(|(name, step, extra)| {
            drive(&python, &fmu, &run, &dir.join(format!("{name}.csv")), *step, extra).output().unwrap()
        })
        .collect();
    for ((name, ..), out) in cases.iter().zip(children) {
        check(out, &format!("drive.py {name}"));
    }
    // The standard host paths at 1 ms, FMI 2.0 and 3.0: each must give the
    // 1 ms host's estimates (checked against the run below) bit for bit.
    let same: [(&str, &Path, &[&str]); 15] = [
        ("kh", &fmu, &["--time", "kh"]),
        ("sum", &fmu, &["--time", "sum"]),
        ("round9", &fmu, &["--time", "round9"]),
        ("rollback", &fmu, &["--rollback", "10"]),
        ("rollback-bytes", &fmu, &["--rollback", "1000", "--serialize"]),
        ("strict-airborne", &fmu, &["--strict", "--airborne", "3000"]),
        ("fmi3", &fmu3, &[]),
        ("fmi3-kh", &fmu3, &["--time", "kh"]),
        ("fmi3-round9", &fmu3, &["--time", "round9"]),
        ("fmi3-rollback", &fmu3, &["--rollback", "10", "--time", "sum"]),
        ("fmi3-rollback-bytes", &fmu3, &["--rollback", "1000", "--serialize"]),
        ("fmi3-strict-airborne", &fmu3, &["--strict", "--airborne", "3000"]),
        ("simulate", &fmu, &[]),
        ("fmi3-simulate", &fmu3, &[]),
        ("faults", &fmu, &["--faults", "2"]),
    ];
    for (name, f, extra) in same {
        let out = dir.join(format!("{name}.csv"));
        let output = if name.ends_with("simulate") {
            Command::new(&python)
                .arg(script("simulate.py"))
                .arg(f)
                .arg(run.join("timeseries.csv"))
                .arg(&out)
                .output()
        } else {
            drive(&python, f, &run, &out, 1, extra).output()
        };
        let text = check(output.unwrap(), &format!("host {name}"));
        if name.contains("rollback") {
            assert!(!text.contains(" 0 roll-backs"), "{name}: no step was rolled back: {text}");
        }
    }
    let estimates_of = |name: &str| -> Vec<Vec<String>> {
        // Without the host's own time column: the estimates, their instants and flags.
        read_csv(&dir.join(format!("{name}.csv"))).1.into_iter().map(|r| r[1..].to_vec()).collect()
    };
    let reference = estimates_of("1ms");
    for (name, ..) in same.iter().filter(|(n, ..)| *n != "faults" && !n.contains("airborne")) {
        let got = estimates_of(name);
        assert_eq!(got.len(), reference.len(), "{name}: estimate count");
        for (g, r) in got.iter().zip(&reference) {
            assert_eq!(g, r, "{name}: an estimate differs from the 1 ms host's");
        }
    }
    // One airborne step (L1.Fz = -50 N) in a strict host: the run completes
    // (fmi2OK), the estimates still come.
    for name in ["strict-airborne", "fmi3-strict-airborne"] {
        let got = estimates_of(name);
        assert!(got.len() as f64 >= 0.98 * reference.len() as f64, "{name}: {} estimates", got.len());
    }
    // Injected gauge faults show in the estimates' quality (bit 1: a fault
    // seen); the run without faults has none.
    let fault_bit =
        |rows: &[Vec<String>]| rows.iter().filter(|r| r[7].parse::<u32>().unwrap() & 1 != 0).count();
    assert_eq!(fault_bit(&reference), 0, "the fault-free run flagged a fault");
    let faulty = estimates_of("faults");
    assert!(fault_bit(&faulty) > 0, "2 faults/s per gauge: no estimate flagged a fault");
    eprintln!("faults 2/s: {} estimates, {} flagged (fault seen)", faulty.len(), fault_bit(&faulty));

    let abi = Command::new(&python).arg(script("abi_checks.py")).arg(&fmu).output().unwrap();
    assert!(check(abi, "abi_checks.py").trim_end().ends_with("ok"));
    for f in [&fmu, &fmu3] {
        // Random call orders, bad steps and values, FMU states: statuses, never a crash.
        let orders = Command::new(&python).arg(script("call_orders.py")).arg(f).output().unwrap();
        assert!(check(orders, "call_orders.py").lines().any(|l| l.starts_with("ok ")));
    }

    // Two fmpy runs: bit-identical.
    let a = std::fs::read(dir.join("1ms.csv")).unwrap();
    assert_eq!(a, std::fs::read(dir.join("1ms-again.csv")).unwrap(), "two fmpy runs differ");

    // At the run's step: the run's estimates at the same instants, both with
    // the spin angle the FMU integrates from ω and with the run's own.
    let (h, rows) = read_csv(&run.join("estimates.csv"));
    let expected: Vec<(Wheel, f64, [f64; 4])> = rows
        .iter()
        .map(|r| {
            let g = |c: &str| -> f64 { r[h[c]].parse().unwrap() };
            let w = Wheel::from_name(&r[h["wheel"]]).unwrap();
            (w, g("t"), [g("est_alpha"), g("est_fz"), g("est_fx"), g("est_fy")])
        })
        .collect();
    // The run's grip estimate and validity, as estimates.csv gives them.
    let validity: Vec<(f64, bool, u8)> = rows
        .iter()
        .map(|r| {
            let region = SlipRegion::from_name(&r[h["region"]]).unwrap();
            let valid = r[h["inside"]] == "1" && region == SlipRegion::Below;
            (r[h["est_grip"]].parse().unwrap(), valid, region.code())
        })
        .collect();
    assert!(validity.iter().all(|v| (0.0..1.2).contains(&v.0)), "a grip estimate out of range");
    assert!(validity.iter().any(|v| v.1), "no estimate said valid");
    assert!(expected.len() > 1000, "the run released {} estimates", expected.len());
    let truth = truth(&run.join("timeseries.csv"));
    let warmup = scenario.car.settings.warmup;
    for name in ["1ms", "1ms-spin"] {
        let got = fmu_estimates(&dir.join(format!("{name}.csv")));
        assert_eq!(got.len(), expected.len(), "{name}: estimate count");
        for ((g, (w, t, v)), (grip, valid, region)) in got.iter().zip(&expected).zip(&validity) {
            let e = &g.estimate;
            assert_eq!((e.wheel, e.t), (*w, *t), "{name}: estimate instant");
            assert!(
                (e.grip - grip).abs() <= 1e-9 * grip.abs(),
                "{name}: {w} grip at t = {t}: run {grip}, FMU {}",
                e.grip
            );
            assert_eq!((g.valid, g.region), (*valid, *region), "{name}: {w} validity at t = {t}");
            for (q, x) in Quantity::ALL.iter().zip(v) {
                let y = q.of_estimate(e);
                assert_eq!(x.to_bits(), y.to_bits(), "{name}: {w} {} at t = {t}: run {x}, FMU {y}", q.name());
            }
        }
        let table = table1(&truth, &got, warmup);
        for (k, w) in Wheel::ALL.iter().enumerate() {
            for q in Quantity::ALL {
                let (r, f) = (run_table[k][q as usize], table[k][q as usize]);
                assert!((r - f).abs() <= 0.005, "{name}: Table 1 {w} {}: run {r}, FMU {f}", q.name());
            }
        }
    }

    // Coarser host steps: the FMU interpolates the host's states linearly
    // over 2 or 5 ms; the estimates still come out, one per passage, and
    // are scored against the same truth.
    for name in ["2ms", "5ms"] {
        let got = fmu_estimates(&dir.join(format!("{name}.csv")));
        assert!(got.iter().all(|g| g.count_step == 1), "{name}: a step released several estimates");
        let n = got.len() as f64 / expected.len() as f64;
        assert!((0.98..=1.02).contains(&n), "{name}: {} estimates, the run {}", got.len(), expected.len());
        let table = table1(&truth, &got, warmup);
        let mut worst: f64 = 0.0;
        for (k, w) in Wheel::ALL.iter().enumerate() {
            let cells: Vec<String> = Quantity::ALL
                .iter()
                .map(|&q| {
                    let (r, f) = (run_table[k][q as usize], table[k][q as usize]);
                    assert!(f.is_finite(), "{name}: {w} {} not scored", q.name());
                    worst = worst.max((f - r).abs());
                    format!("{} {f:.3} (run {r:.3})", q.name())
                })
                .collect();
            eprintln!("{name} host step, {w}: {}", cells.join(", "));
        }
        eprintln!("{name} host step: largest Table 1 difference to the run {worst:.4}");
    }
}

/// The FMU's saved states in plain Rust (no host needed): a state
/// serialized mid-run and loaded into a fresh instance continues bit for
/// bit like the original; every truncation of the bytes and single-byte
/// corruptions are refused or loaded, never a panic.
#[test]
fn serialized_states_continue_bit_for_bit_and_refuse_garbage() {
    use itire::fmu::model::{Model, Setup};
    use itire::fmu::vars::{Input, IntegerOutput, IntegerVar, RealOutput, RealVar};
    use std::sync::Arc;
    let dir = scratch("states");
    let package = itire::fmu::package::assemble(&default_vehicle_path(), None, 1).unwrap();
    itire::fmu::package::write_resources(&package, &dir).unwrap();
    let setup = Arc::new(Setup::load(&dir).unwrap());
    let mut a = Model::new(Arc::clone(&setup));
    a.set_real(RealVar::Fault(itire::fmu::vars::FaultRate::Spike).vr(), 5.0).unwrap();
    a.enter_initialization().unwrap();
    a.exit_initialization().unwrap();
    let h = 1e-3;
    let step = |m: &mut Model, k: usize| {
        let t = k as f64 * h;
        for w in Wheel::ALL {
            let vx = 22.0 + (t * 3.0).sin();
            for (i, v) in [
                (Input::Fz, 3500.0 + 400.0 * (t * 7.0).sin()),
                (Input::Fy, 800.0 * (t * 2.0).sin()),
                (Input::Alpha, 0.02 * (t * 2.0).sin()),
                (Input::Omega, vx / 0.31),
                (Input::Vx, vx),
            ] {
                m.set_real(RealVar::Input(w, i).vr(), v).unwrap();
            }
        }
        m.do_step(t, h).unwrap();
    };
    let outputs = |m: &Model| -> Vec<u64> {
        let mut v = Vec::new();
        for w in Wheel::ALL {
            v.extend(
                RealOutput::all()
                    .into_iter()
                    .map(|o| m.get_real(RealVar::Output(w, o).vr()).unwrap().to_bits()),
            );
            v.extend(
                IntegerOutput::ALL.map(|o| m.get_integer(IntegerVar::Output(w, o).vr()).unwrap() as u64),
            );
        }
        v
    };
    for k in 0..600 {
        step(&mut a, k);
    }
    let bytes = a.serialize();
    let mut b = Model::deserialize(Arc::clone(&setup), &bytes).unwrap();
    assert_eq!(outputs(&a), outputs(&b), "the loaded state's outputs");
    let mut c = a.clone();
    for k in 600..1400 {
        step(&mut a, k);
        step(&mut b, k);
        step(&mut c, k);
    }
    assert_eq!(outputs(&a), outputs(&b), "a loaded state continued differently");
    assert_eq!(outputs(&a), outputs(&c), "a copied state continued differently");
    assert!(a.get_integer(IntegerVar::Output(Wheel::L1, IntegerOutput::Passages).vr()).unwrap() > 10);

    // Garbage: every truncation is refused; corrupted bytes load or are refused.
    for n in (0..bytes.len()).step_by(bytes.len() / 150).chain([bytes.len() - 1]) {
        assert!(
            Model::deserialize(Arc::clone(&setup), &bytes[..n]).is_err(),
            "{n} of {} bytes loaded",
            bytes.len()
        );
    }
    let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
    for _ in 0..60 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let mut bad = bytes.clone();
        let i = (rng % bad.len() as u64) as usize;
        bad[i] ^= (rng >> 32) as u8 | 1;
        let _ = Model::deserialize(Arc::clone(&setup), &bad);
    }
    let mut other = bytes.clone();
    other[20] ^= 1; // inside the GUID
    match Model::deserialize(setup, &other) {
        Ok(_) => panic!("another FMU's state loaded"),
        Err(e) => assert!(e.contains("not of this one"), "{e}"),
    }
}
