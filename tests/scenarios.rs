//! The built-in car in the maneuvers (issue "Maneuvers and driver"), run
//! through the co-simulation master and the `itire run` binary.

use itire::cosim::{self, RunOptions, RunResult};
use itire::scenario::{Scenario, default_vehicle_path, maneuver_path};
use std::path::Path;
use std::process::Command;

fn run(maneuver: &Path, speed: f64) -> RunResult {
    let s = Scenario::load(&default_vehicle_path(), maneuver, Some(speed), 1, None).expect("scenario");
    cosim::run(&s, RunOptions::default()).expect("run")
}

#[test]
fn the_car_drives_every_course_without_hitting_a_cone() {
    let mut cases: Vec<(&str, f64)> = Vec::new();
    for m in ["dlc", "lc"] {
        for v in [30.0, 50.0, 80.0] {
            cases.push((m, v));
        }
    }
    cases.push(("iso3888-2", 50.0));
    for (m, v) in cases {
        let r = run(&maneuver_path(m), v);
        assert_eq!(r.summary.cones_hit, 0, "{m} at {v} km/h: {} cones hit", r.summary.cones_hit);
        assert!(r.summary.verdict["finished"].as_bool().unwrap_or(false), "{m} at {v} km/h did not finish");
        // DLC and LC hold the entry speed within 3 km/h; ISO 3888-2 coasts
        // from the entry gate, as the standard says.
        if m != "iso3888-2" {
            let s = &r.summary;
            assert!(s.min_speed_kmh > v - 3.0 && s.max_speed_kmh < v + 3.0, "{m} {v}: {s:?}");
        }
    }
}

#[test]
fn a_course_too_narrow_for_the_car_gets_cones_counted() {
    let text = std::fs::read_to_string(maneuver_path("dlc")).unwrap();
    let narrow = text.replace("width_factor = 1.0", "width_factor = 0.7");
    assert_ne!(text, narrow);
    let dir = std::env::temp_dir().join(format!("itire-narrow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("narrow_dlc.toml");
    std::fs::write(&path, narrow).unwrap();
    let r = run(&path, 80.0);
    assert!(r.summary.cones_hit > 0, "a 0.7× lane must be hit");
}

#[test]
fn sine_with_dwell_at_80_kmh_reports_the_fmvss_126_criteria() {
    let r = run(&maneuver_path("swd"), 80.0);
    let swd = &r.summary.verdict["swd"];
    let a = r.summary.swd_amplitude_deg.expect("A from the slowly increasing steer");
    assert!((5.0..30.0).contains(&a), "A = {a}° steering wheel");
    for key in ["ratio_1_00_pct", "ratio_1_75_pct", "lateral_displacement_m"] {
        assert!(swd[key].as_f64().is_some_and(f64::is_finite), "{key} missing: {swd}");
    }
    assert_eq!(swd["amplitude_over_a"].as_f64(), Some(6.5));
    // Plausible for an F3 on slicks at 6.5·A: front slip beyond 4°, 1–2 g.
    let front = r.summary.peak_slip_deg[0].max(r.summary.peak_slip_deg[1]);
    assert!(front >= 4.0, "front peak slip {front}°");
    let g = r.summary.max_ay_mps2 / 9.81;
    assert!((1.0..2.2).contains(&g), "peak ay {g} g");
}

fn itire(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_itire")).args(args).output().expect("itire runs")
}

#[test]
fn same_scenario_same_seed_gives_bit_identical_csv() {
    let base = std::env::temp_dir().join(format!("itire-det-{}", std::process::id()));
    let mut files = Vec::new();
    for k in 0..2 {
        let dir = base.join(format!("run{k}"));
        let out = itire(&["run", "lc", "--speed-kmh", "50", "--seed", "7", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        files.push((
            std::fs::read(dir.join("timeseries.csv")).unwrap(),
            std::fs::read(dir.join("features.csv")).unwrap(),
        ));
    }
    assert!(files[0].0.len() > 100_000);
    assert!(files[0] == files[1], "two runs with the same seed differ");
}

#[test]
fn run_json_has_the_summary_keys() {
    let out = itire(&["run", "swd", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in ["maneuver", "speed_kmh", "duration_s", "cones_hit", "max_ay_mps2"] {
        assert!(!v[key].is_null(), "{key} missing");
    }
    for key in ["yaw_ratio_1_0", "yaw_ratio_1_75", "lateral_displacement_m"] {
        assert!(v[key].is_number(), "{key} missing");
    }
}

#[test]
fn bad_maneuver_files_exit_2_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("itire-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    let p = path.to_str().unwrap();
    // (maneuver, from, to, what follows the file's path in the error)
    let cases = [
        ("lc", "[course]", "[course]\nlead_in_mm = 3.0", ":20: field `lead_in_mm`"),
        // Below the run speeds: the file's field is named, not --speed-kmh.
        ("lc", "speed_kmh = 80.0", "speed_kmh = 2.0", ":16: field `maneuver.speed_kmh`"),
        // Lanes narrower than the gap between the wheels used to pass.
        ("dlc", "width_factor = 1.0", "width_factor = 0.2", ":32: field `course.width_factor`"),
        // Amplitudes that never reach the start of steer used to exit 0 with "no BOS".
        (
            "swd",
            "amplitude_rule = \"multiple\"",
            "amplitude_rule = \"fixed\"\namplitude_deg = 4.0",
            ":29: field `swd.amplitude_deg`: the amplitude 4° is not above the 5°",
        ),
        (
            "swd",
            "amplitude_multiple = 6.5",
            "amplitude_multiple = 0.2",
            ":29: field `swd.amplitude_multiple`",
        ),
    ];
    for (maneuver, from, to, expected) in cases {
        let text = std::fs::read_to_string(maneuver_path(maneuver)).unwrap();
        assert!(text.contains(from), "{from}");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let out = itire(&["run", p]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains(&format!("{p}{expected}")), "{to}: {err}");
    }
}

/// Command lines that cannot produce their output are refused (exit 2,
/// naming the option or path) before any run starts, and leave no file.
#[test]
fn unusable_command_lines_are_refused_before_running() {
    let dir = std::env::temp_dir().join(format!("itire-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let folder = dir.to_str().unwrap();
    let rig_out = dir.join("rig");
    let cases: [(&[&str], &str); 9] = [
        (&["sweep", "--jobs", "0"], "--jobs"),
        (&["bench", "--only", "sensors"], "--only `sensors`: expected one of all, vehicle"),
        (&["bench", "--repeat", "0"], "--repeat"),
        (&["sweep", "--speeds=30,-5"], "--speeds"),
        (
            &["sweep", "--maneuvers", "dlc,dcl"],
            "no built-in maneuver `dcl` (built-in: braking-split, braking-step, braking-straight, braking-turn, dlc, iso3888-2, lc, swd)",
        ),
        (&["run", "lc", "--speed-kmh", "400"], "--speed-kmh"),
        (&["sweep", "--maneuvers", "lc", "--speeds", "30", "--out", folder], "not a regular file"),
        (&["rig", "--unit", "L3", "--out", rig_out.to_str().unwrap()], "--unit"),
        (&["rig", "--axle", "middle", "--out", rig_out.to_str().unwrap()], "--axle"),
    ];
    for (args, expected) in cases {
        let out = itire(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {expected:?} missing from: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!rig_out.exists(), "a refused rig made its output folder");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "a refused command left a file");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `bench --check` reports every issue-24 target; one whose figure the run
/// did not measure (here: only the Magic Formula timing) is not a failure.
/// (The verdicts themselves: `bench::tests`; no test times anything.)
#[test]
fn bench_check_reports_the_targets() {
    let out = itire(&["bench", "--only", "tire", "--check", "--json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    for key in ["loop_over_vehicle", "startup_share", "process_over_loop", "fuzzy_over_fuzzylite"] {
        assert!(err.contains(&format!("{key}: not measured in this run")), "{key}: {err}");
    }
    let figures: serde_json::Value = serde_json::from_slice(&out.stdout).expect("bench --json prints JSON");
    assert!(figures["startup_s"].as_f64().is_some_and(|s| s > 0.0), "{figures}");
}

/// The safety stop catches a stuck run, not a slow one: a DLC at the
/// lowest entry speed takes 155 s, and finishes.
#[test]
fn a_slow_run_of_a_course_finishes() {
    let out = itire(&["run", "dlc", "--speed-kmh", "5", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["duration_s"].as_f64().unwrap() > 120.0, "{}", v["duration_s"]);
    assert_eq!(v["cones_hit"], serde_json::json!(0));
}

#[test]
fn timing_the_phases_leaves_the_run_unchanged() {
    let s =
        Scenario::load(&default_vehicle_path(), &maneuver_path("lc"), Some(80.0), 1, None).expect("scenario");
    let plain = cosim::run(&s, RunOptions::default()).expect("run");
    let timed = cosim::run(&s, RunOptions { time_phases: true, ..Default::default() }).expect("run");
    assert!(plain.phase_times.is_none());
    let p = timed.phase_times.expect("phase times");
    for (name, t) in
        [("vehicle", p.vehicle), ("sensors", p.sensors), ("estimator", p.estimator), ("maneuver", p.maneuver)]
    {
        assert!(t > 0.0 && t.is_finite(), "{name}: {t} s");
    }
    let json = |r: &RunResult| serde_json::to_string(&(&r.summary, &r.scores)).unwrap();
    assert_eq!(json(&plain), json(&timed));
}

/// `itire run --sensor-thread` (the sensor chains on a second thread,
/// `RunOptions::pipeline`) writes the serial loop's files bit for bit.
#[test]
fn the_sensor_thread_gives_the_serial_runs_files() {
    let base = std::env::temp_dir().join(format!("itire-pipe-{}", std::process::id()));
    let mut outputs = Vec::new();
    for flag in [None, Some("--sensor-thread")] {
        let dir = base.join(if flag.is_some() { "pipelined" } else { "serial" });
        let mut args =
            vec!["run", "lc", "--speed-kmh", "50", "--seed", "7", "--json", "--out", dir.to_str().unwrap()];
        args.extend(flag);
        let out = itire(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let files: Vec<Vec<u8>> = ["timeseries.csv", "features.csv", "estimates.csv"]
            .iter()
            .map(|f| std::fs::read(dir.join(f)).unwrap())
            .collect();
        outputs.push((out.stdout, files));
    }
    let _ = std::fs::remove_dir_all(&base);
    assert!(outputs[0].1[1].len() > 10_000, "features.csv holds the passages");
    assert!(outputs[0] == outputs[1], "the pipelined run's outputs differ from the serial run's");
}

/// What an observer sees, in order (a digest of every call).
#[derive(Default)]
struct CallLog(Vec<String>);

impl cosim::StepObserver for CallLog {
    fn step(&mut self, s: cosim::StepView<'_>) {
        self.0.push(format!("step {:?} {:?} {:?}", s.car.t, s.tires[0].fy, s.held.map(|e| e.map(|e| e.fy))));
    }
    fn features(&mut self, f: &itire::types::Features) {
        self.0.push(format!("features {:?} {:?} {:?}", f.wheel, f.t, f.values));
    }
    fn estimate(
        &mut self,
        e: &itire::types::Estimate,
        released: f64,
        _truth: Option<&itire::types::TireState>,
    ) {
        self.0.push(format!("estimate {:?} {:?} {released:?}", e.t, e.fy));
    }
    fn abort(&mut self, error: &itire::Error) {
        self.0.push(format!("abort {error}"));
    }
}

/// The pipelined loop calls an observer as the serial loop does, call for
/// call, also when the run stops with an error part-way (here the safety
/// stop after 1.5 s): the steps before the error are finished, none after.
#[test]
fn the_pipelined_loop_observes_and_fails_as_the_serial_loop() {
    let mut s =
        Scenario::load(&default_vehicle_path(), &maneuver_path("lc"), Some(80.0), 1, None).expect("scenario");
    s.car.settings.max_duration = 1.5;
    let mut logs = Vec::new();
    for pipeline in [false, true] {
        let mut log = CallLog::default();
        let r = cosim::run(&s, RunOptions { observer: Some(&mut log), pipeline, ..Default::default() });
        let err = r.expect_err("the safety stop ends the run");
        assert!(err.to_string().contains("did not finish within 1.5 s"), "{err}");
        logs.push(log.0);
    }
    assert!(logs[0].iter().filter(|l| l.starts_with("features")).count() > 50, "{} calls", logs[0].len());
    assert!(logs[0].last().is_some_and(|l| l.starts_with("abort")));
    assert_eq!(logs[0].len(), logs[1].len());
    assert!(logs[0] == logs[1], "the observer's calls differ");
}
