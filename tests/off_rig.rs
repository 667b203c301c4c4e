//! The estimator off its calibration (issue "Estimates that hold off the
//! rig"): the sweep on wetter roads (`--friction`), above the rig's speeds
//! and with a larger sine with dwell (`--swd-amplitude`), each against its
//! shipped gate (gates/off-rig-*.toml: the worst wheel per speed and
//! quantity when they were set, plus 20 %; docs/estimator.md has the
//! measured tables and what is out of reach).

use itire::gate::Gate;
use itire::sweep::{self, SweepReport, SweepSpec};
use std::path::Path;
use std::process::Command;

fn sweep(
    maneuvers: &[&str],
    speeds: &[f64],
    friction: Option<f64>,
    swd_amplitude: Option<f64>,
) -> SweepReport {
    let spec = SweepSpec { road_friction: friction, swd_amplitude, ..SweepSpec::new(maneuvers, speeds) };
    sweep::run(&spec, 2, false).expect("sweep").report
}

fn gate(name: &str) -> Gate {
    Gate::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("gates").join(name)).expect("shipped gate")
}

/// Every cell of `report` within `gate`, and the gate sets a limit on each.
fn assert_within(report: &SweepReport, gate: &Gate) {
    let results = gate.check(report).expect("the gate fits the sweep");
    let cells = report.table1.values().map(|w| w.len() * 4).sum::<usize>();
    assert!(results.len() >= cells, "{} gates for {cells} cells", results.len());
    let failed = itire::gate::failures(&results);
    assert!(failed.is_empty(), "{}:\n{}\n{}", gate.source, failed.join("\n"), sweep::to_markdown(report));
}

#[test]
fn a_wet_road_mu_0_5_stays_within_its_gate() {
    assert_within(
        &sweep(&["dlc", "lc", "swd"], &[50.0, 80.0], Some(0.5), None),
        &gate("off-rig-mu0.5-modern.toml"),
    );
}

#[test]
fn a_damp_road_mu_0_8_stays_within_its_gate() {
    assert_within(
        &sweep(&["dlc", "lc", "swd"], &[50.0, 80.0], Some(0.8), None),
        &gate("off-rig-mu0.8-modern.toml"),
    );
}

#[test]
fn motorway_speed_120_kmh_stays_within_its_gate_and_a_friction_gate_refuses_it() {
    let r = sweep(&["dlc", "lc", "swd"], &[120.0], None, None);
    assert_within(&r, &gate("off-rig-120kmh-modern.toml"));
    // A gate for another road refuses the dry sweep instead of passing it.
    let err = gate("off-rig-mu0.5-modern.toml").check(&r).unwrap_err().to_string();
    assert!(err.contains("--friction 0.5") && err.contains("without --friction"), "{err}");
}

#[test]
fn a_larger_sine_with_dwell_stays_within_its_gate() {
    let r = sweep(&["swd"], &[80.0], None, Some(9.0));
    let over_a = r.runs[0].summary["verdict"]["swd"]["amplitude_over_a"].as_f64();
    assert_eq!(over_a, Some(9.0), "{}", r.runs[0].summary);
    assert_within(&r, &gate("off-rig-swd9-modern.toml"));
}

#[test]
fn friction_and_swd_amplitude_options_refuse_bad_values() {
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_itire")).args(args).output().expect("itire");
    for (args, field) in [
        (&["run", "lc", "--friction", "0"][..], "--friction"),
        (&["sweep", "--friction", "nan"][..], "--friction"),
        (&["run", "dlc", "--swd-amplitude", "9"][..], "--swd-amplitude"),
        (&["run", "swd", "--swd-amplitude", "50"][..], "--swd-amplitude"),
        (&["sweep", "--maneuvers", "lc", "--swd-amplitude", "9"][..], "--swd-amplitude"),
        (&["replay", "timeseries.csv", "--friction=-1"][..], "--friction"),
    ] {
        let out = run(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(field) && !err.contains("panicked"), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} wrote output");
    }
}
