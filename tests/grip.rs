//! The grip estimate and the validity flags (docs/estimator.md, "Validity
//! and grip"): estimates past the force peak say so, the grip gate holds on
//! the SWD at 80 km/h, and `estimates.csv` carries both.

use itire::estimator::validity::SlipRegion;
use itire::gate::Gate;
use itire::node::Protocol;
use itire::sweep::{self, SweepReport, SweepSpec};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("itire-grip-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The built-in car on a road of friction `friction` (a vehicle file in
/// `dir` that names the shipped tires and estimator by absolute path).
fn car_on(friction: f64, dir: &Path) -> PathBuf {
    let vehicles = root().join("vehicles");
    let text = std::fs::read_to_string(vehicles.join("f3.toml")).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        let line = match key {
            "front_file" | "rear_file" | "dir" => {
                let value = line.split('"').nth(1).unwrap();
                format!("{key} = \"{}\"", vehicles.join(value).display())
            }
            "friction_scale" => format!("friction_scale = {friction}"),
            _ => line.to_string(),
        };
        out.push_str(&line);
        out.push('\n');
    }
    let path = dir.join(format!("f3-mu{friction}.toml"));
    std::fs::write(&path, out).unwrap();
    path
}

/// The shipped SWD with its amplitude at `multiple` × the SIS's A (6.5 in FMVSS 126).
fn swd_at(multiple: f64, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("maneuvers/swd.toml")).unwrap();
    assert!(text.contains("amplitude_multiple = 6.5"));
    let text = text
        .replace("amplitude_multiple = 6.5", &format!("amplitude_multiple = {multiple}"))
        .replace("name = \"swd\"", &format!("name = \"swd-x{multiple}\""));
    let path = dir.join(format!("swd-x{multiple}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn sweep(maneuver: &Path, speed: f64, vehicle: PathBuf) -> SweepReport {
    let spec = SweepSpec {
        maneuvers: vec![maneuver.display().to_string()],
        speeds_kmh: vec![speed],
        vehicle,
        seed: 1,
        sensor_preset: None,
        shard: None,
        trace_every: None,
        protocol: Protocol::Realistic,
    };
    sweep::run(&spec, 2, false).unwrap().report
}

#[test]
fn estimates_past_the_force_peak_say_so() {
    // A sine with dwell at twice the standard's amplitude takes the front
    // tires to 11° of slip, past their force peak (7° at their load).
    let dir = scratch("peak");
    let r = sweep(&swd_at(13.0, &dir), 80.0, root().join("vehicles/f3.toml"));
    for w in ["L1", "R1"] {
        let v = &r.validity["80"][w];
        assert!(v["past_peak"] >= 20.0, "{w}: only {} estimates past the peak", v["past_peak"]);
        assert!(v["past_peak_flagged"] >= 0.95, "{w}: {} of those flagged at the peak", v["past_peak_flagged"]);
        assert_eq!(v["past_peak_not_valid"], 1.0, "{w}: an estimate past the peak said valid");
        assert!(v["valid_share"] < 0.9, "{w}: {} valid in a maneuver at the limit", v["valid_share"]);
    }
    // The rear tires stay below it, and the table where valid has their cells.
    assert_eq!(r.validity["80"]["L2"]["past_peak"], 0.0);
    assert!(r.table1_valid["80"]["L2"]["alpha"].is_finite());
}

#[test]
fn the_grip_gate_holds_on_the_swd_at_80_on_a_dry_and_a_damp_road() {
    let gate = Gate::load(&root().join("gates/grip-modern.toml")).unwrap();
    let dir = scratch("gate");
    let swd = root().join("maneuvers/swd.toml");
    for friction in [1.0, 0.8] {
        let r = sweep(&swd, 80.0, car_on(friction, &dir));
        let results = gate.check(&r).unwrap();
        let grip: Vec<_> = results.iter().filter(|g| g.quantity == "grip").collect();
        assert_eq!(grip.len(), 4, "friction {friction}: one grip gate per wheel");
        let failed = itire::gate::failures(&results);
        assert!(failed.is_empty(), "friction {friction}: {failed:?}");
        // The truth reached well into the tires' friction (not a test at rest).
        assert!(r.grip["80"]["L1"]["truth_mean"] > 0.2, "{:?}", r.grip["80"]["L1"]);
    }
}

#[test]
fn estimates_csv_carries_the_grip_estimate_and_validity() {
    let dir = scratch("csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_itire"))
        .args(["run", "dlc", "--speed-kmh", "80", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join("estimates.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} column"));
    let (est, truth, inside, region) = (col("est_grip"), col("true_grip"), col("inside"), col("region"));
    let (mut n, mut sq, mut regions, mut inside_count) = (0usize, 0.0, [0usize; 4], 0usize);
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len());
        let (u, t): (f64, f64) = (cells[est].parse().unwrap(), cells[truth].parse().unwrap());
        assert!((0.0..1.5).contains(&u) && (0.0..1.5).contains(&t), "{line}");
        assert!(matches!(cells[inside], "0" | "1"), "{line}");
        inside_count += usize::from(cells[inside] == "1");
        regions[SlipRegion::from_name(cells[region]).unwrap().code() as usize] += 1;
        n += 1;
        sq += (u - t) * (u - t);
    }
    assert!(n > 1000);
    assert_eq!(regions[0], 0, "the shipped estimator has a grip model: no region unknown");
    // The dry DLC stays inside the calibration and below the force peak (û < 0.8).
    assert_eq!(regions[1], n, "regions {regions:?} of {n}");
    assert_eq!(inside_count, n, "{inside_count} of {n} inside");
    let rms = (sq / n as f64).sqrt();
    assert!(rms < 0.05, "grip rms {rms} on the dry DLC at 80 km/h");
}
