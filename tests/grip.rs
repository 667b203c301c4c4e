//! The grip estimate and the validity flags (docs/estimator.md, "Validity
//! and grip"): estimates past the force peak say so, the grip gate holds on
//! the SWD at 80 km/h, and `estimates.csv` carries both.

use itire::gate::Gate;
use itire::sweep::{self, SweepReport, SweepSpec};
use itire::types::SlipRegion;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("itire-grip-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A sweep of one maneuver at one speed with the built-in car on a road of
/// `friction` (1: dry), the SWD's amplitude at `swd` × the SIS's A if given.
fn sweep(maneuver: &str, speed: f64, friction: f64, swd: Option<f64>) -> SweepReport {
    let spec = SweepSpec {
        vehicle: root().join("vehicles/f3.toml"),
        road_friction: Some(friction),
        swd_amplitude: swd,
        ..SweepSpec::new(&[maneuver], &[speed])
    };
    sweep::run(&spec, 2, false).unwrap().report
}

#[test]
fn estimates_past_the_force_peak_say_so() {
    // A sine with dwell at twice the standard's amplitude (13 A instead of
    // 6.5 A) takes the front tires to 11° of slip, past their force peak.
    let r = sweep("swd", 80.0, 1.0, Some(13.0));
    for w in ["L1", "R1"] {
        let v = &r.validity["80"][w];
        assert!(v["past_peak"] >= 20.0, "{w}: only {} estimates past the peak", v["past_peak"]);
        assert!(
            v["past_peak_flagged"] >= 0.95,
            "{w}: {} of those flagged at the peak",
            v["past_peak_flagged"]
        );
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
    for friction in [1.0, 0.8] {
        let r = sweep("swd", 80.0, friction, None);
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
    let col =
        |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} column"));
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

#[test]
fn a_broken_grip_model_is_refused_naming_file_and_field() {
    let builtin = root().join("vehicles/f3/estimator/front");
    for (tag, edit, field) in [
        ("loads", r#""loads": [700.0"#, "loads"),
        ("peak", r#""peak": [-1.0"#, "peak"),
        ("format", r#""format": "itire-grip-0""#, "format"),
    ] {
        let dir = scratch(&format!("broken-{tag}"));
        for f in std::fs::read_dir(&builtin).unwrap() {
            let f = f.unwrap().path();
            std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
        }
        let text = std::fs::read_to_string(dir.join("grip.json")).unwrap();
        let key = edit.split(':').next().unwrap();
        let at = text.find(key).unwrap();
        let end = at + text[at..].find(if tag == "format" { ",\n" } else { "," }).unwrap();
        let broken = format!("{}{edit}{}", &text[..at], &text[end..]);
        std::fs::write(dir.join("grip.json"), broken).unwrap();
        let e = match itire::estimator::cascade::Cascade::load(&dir) {
            Ok(_) => panic!("{tag}: a broken grip.json was accepted"),
            Err(e) => e,
        };
        let m = e.to_string();
        assert_eq!(e.exit_code(), 2, "{tag}: {m}");
        assert!(m.contains("grip.json") && m.contains(field), "{tag}: {m}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
