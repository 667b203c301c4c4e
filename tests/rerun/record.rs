//! The Rerun recording of a run, read back with the SDK's decoder: footer,
//! entity layout, values identical to the CSV of the same run, an interrupted
//! run still finalized, strain at the sensor rate, and the CLI's errors.

use crate::common::*;
use itire::cosim::{self, RunOptions};
use itire::record::rerun::{RerunOptions, RerunRecorder};
use itire::scenario::{Scenario, default_vehicle_path, maneuver_path};

const WHEELS: [&str; 4] = ["L1", "R1", "L2", "R2"];

#[test]
fn rrd_layout_and_values_match_the_csv() {
    let dir = scratch("csv");
    let rrd = dir.join("lc.rrd");
    let out = itire()
        .args(["run", "lc", "--speed-kmh", "50", "--rrd"])
        .arg(&rrd)
        .arg("--out")
        .arg(dir.join("csv"))
        .output()
        .unwrap();
    assert!(out.status.success(), "itire run failed: {}", String::from_utf8_lossy(&out.stderr));
    let r = read(&rrd);
    assert!(r.footer, "no footer: the recording was not finalized");

    let mut expected: Vec<String> = vec![
        "/world".into(),
        "/world/course/cones".into(),
        "/world/course/centerline".into(),
        "/world/car".into(),
        "/world/trajectory".into(),
        "/world/trajectory/tail".into(),
        "/world/car/chase_camera".into(),
        "/verdicts".into(),
    ];
    for w in WHEELS {
        expected.push(format!("/world/car/wheels/{w}"));
        for k in ["truth", "estimate"] {
            expected.push(format!("/world/car/forces/{w}/{k}"));
            for q in ["alpha", "fz", "fx", "fy"] {
                expected.push(format!("/tires/{w}/{q}/{k}"));
            }
        }
        for q in ["alpha", "fz", "fx", "fy"] {
            expected.push(format!("/tires/{w}/{q}/nowcast"));
        }
        expected.push(format!("/tires/{w}/features/eps_x"));
        for g in ["truth", "estimate", "valid", "region"] {
            expected.push(format!("/tires/{w}/grip/{g}"));
        }
    }
    for c in ["speed", "yaw_rate", "ay", "steer"] {
        expected.push(format!("/car/{c}"));
    }
    for e in &expected {
        assert!(r.rows.contains_key(e), "entity {e} missing; have {:?}", r.rows.keys().collect::<Vec<_>>());
    }
    // Temporal data where the view needs it (not only the static styling).
    for e in ["/world/car", "/world/car/wheels/L1", "/world/car/forces/L1/estimate", "/world/trajectory"] {
        assert!(r.timed_rows.get(e).copied().unwrap_or(0) > 0, "{e} has no temporal rows");
    }
    // No strain unless asked for.
    assert!(!r.rows.keys().any(|k| k.contains("/strain/")));

    // Fy truth of L1: sample for sample the CSV column, at the same instants.
    let csv = dir.join("csv/timeseries.csv");
    // The CSV's first row is the state before the first step (t = 0); the
    // recording's series start with the first step.
    let fy_csv = csv_column(&csv, "L1_fy")[1..].to_vec();
    let t_csv = csv_column(&csv, "t")[1..].to_vec();
    let fy = &r.scalars["/tires/L1/fy/truth"];
    assert!(fy_csv.len() > 1000, "too short a run: {} rows", fy_csv.len());
    assert_eq!(fy.len(), fy_csv.len(), "sample count differs from the CSV");
    for (i, ((t_ns, v), (t, v_csv))) in fy.iter().zip(t_csv.iter().zip(&fy_csv)).enumerate() {
        assert_eq!(v, v_csv, "sample {i}: rrd {v} vs csv {v_csv}");
        assert!((*t_ns - (t * 1e9).round() as i64).abs() <= 1, "sample {i}: time {t_ns} ns vs {t} s");
    }
    // The estimate is logged once per new value, at the instant it
    // describes: the rows of the CSV's estimates.csv for L1, one for one.
    let est = &r.scalars["/tires/L1/fy/estimate"];
    assert!(est.len() > 50, "only {} estimates", est.len());
    let dated: Vec<(f64, f64)> = {
        let text = std::fs::read_to_string(dir.join("csv/estimates.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let (it, iw, ify) = (col("t"), col("wheel"), col("est_fy"));
        lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|c| c[iw] == "L1")
            .map(|c| (c[it].parse().unwrap(), c[ify].parse().unwrap()))
            .collect()
    };
    assert_eq!(est.len(), dated.len(), "estimate count differs from estimates.csv");
    for (i, ((t_ns, v), (t, v_csv))) in est.iter().zip(&dated).enumerate() {
        assert_eq!(v, v_csv, "estimate {i}: rrd {v} vs csv {v_csv}");
        assert!((*t_ns - (t * 1e9).round() as i64).abs() <= 1, "estimate {i}: time {t_ns} ns vs {t} s");
    }
    // The held column of timeseries.csv holds each of them from its release.
    let est_csv: Vec<Option<f64>> = csv_text_column(&csv, "L1_est_fy");
    let last_held = est_csv.iter().rev().find_map(|e| *e);
    assert_eq!(last_held, dated.last().map(|d| d.1), "the last held estimate is the last one");
    // The now-cast, at the 3D rate: each sample the CSV's value at its step.
    let now = &r.scalars["/tires/L1/fy/nowcast"];
    let now_csv = csv_text_column(&csv, "L1_now_fy")[1..].to_vec();
    assert!(now.len() > 100, "only {} now-cast samples", now.len());
    for (t_ns, v) in now {
        let i = t_csv
            .iter()
            .position(|t| ((t * 1e9).round() as i64 - t_ns).abs() <= 1)
            .expect("a step at that time");
        assert_eq!(now_csv[i], Some(*v), "now-cast at {t_ns} ns differs from the CSV");
    }
    // 3D at the default 100 Hz: about a tenth of the 1 kHz steps.
    let poses = r.timed_rows["/world/car"];
    let expect = fy.len() / 10;
    assert!(poses.abs_diff(expect) <= 2, "car poses {poses}, expected ~{expect}");
    // Force arrows of L1, per row the horizontal force (1 mm/N, just above
    // the ground) and the load (0.25 mm/N, upwards), at the CSV's values.
    let arrows = &r.arrows["/world/car/forces/L1/truth"];
    let (fx_csv, fz_csv) = (csv_column(&csv, "L1_fx")[1..].to_vec(), csv_column(&csv, "L1_fz")[1..].to_vec());
    assert!(arrows.len() > 100, "only {} arrow rows", arrows.len());
    for (t_ns, v) in arrows {
        assert_eq!(v.len(), 2, "two arrows per row at {t_ns} ns");
        let i = t_csv.iter().position(|t| ((t * 1e9).round() as i64 - t_ns).abs() <= 1).unwrap();
        let h = ((v[0][0] as f64).hypot(v[0][1] as f64), v[0][2]);
        let horizontal = fx_csv[i].hypot(fy_csv[i]) * 1e-3;
        assert!(
            (h.0 - horizontal).abs() <= 1e-5 + 1e-5 * horizontal && h.1 == 0.0,
            "{t_ns}: {h:?} vs {horizontal}"
        );
        assert_eq!((v[1][0], v[1][1]), (0.0, 0.0));
        assert!(((v[1][2] as f64) - fz_csv[i] * 0.25e-3).abs() <= 1e-5, "{t_ns}: load {:?}", v[1]);
    }
    // The drawn path ends at the car at every 3D step (no lag): the last
    // point of the newest strip (snapshot or tail) is the car's position.
    let poses = &r.translations["/world/car"];
    let mut rows: Vec<&Points> =
        r.strips["/world/trajectory"].iter().chain(&r.strips["/world/trajectory/tail"]).collect();
    rows.sort_by_key(|row| row.0);
    for (t_ns, p) in poses.iter().skip(1) {
        let newest = rows.iter().rev().find(|row| row.0 <= *t_ns).expect("a strip by then");
        let end = newest.1.last().unwrap();
        assert_eq!(
            (end[0], end[1]),
            (p[0], p[1]),
            "at {t_ns} ns the path ends at {end:?}, the car is at {p:?}"
        );
    }
    // The verdict text is there.
    assert!(
        r.texts.iter().any(|(e, t)| e == "/verdicts" && t.contains("cones hit")),
        "no verdict text: {:?}",
        r.texts
    );
}

fn short_lc(max_duration: f64) -> Scenario {
    let mut s = Scenario::load(&default_vehicle_path(), &maneuver_path("lc"), Some(50.0), 1, None).unwrap();
    s.car.settings.max_duration = max_duration;
    s
}

#[test]
fn interrupted_run_leaves_a_finalized_recording() {
    let dir = scratch("abort");
    let path = dir.join("abort.rrd");
    let s = short_lc(0.4);
    let mut rec = RerunRecorder::create(&RerunOptions::file(&path)).unwrap();
    let result = cosim::run(&s, RunOptions { observer: Some(&mut rec), ..Default::default() });
    let err = result.map(|_| ()).expect_err("the run should stop at max_duration");
    assert_eq!(err.exit_code(), 3, "{err}");
    drop(rec);
    let r = read(&path);
    assert!(r.footer, "interrupted run: no footer");
    let fy = &r.scalars["/tires/L1/fy/truth"];
    assert!(fy.len() >= 390, "only {} samples before the stop", fy.len());
    let t_last = fy.last().unwrap().0 as f64 * 1e-9;
    assert!((0.39..=0.41).contains(&t_last), "last sample at {t_last} s");
    assert!(
        r.texts
            .iter()
            .any(|(e, t)| e == "/verdicts" && t.contains("run stopped") && t.contains("did not finish")),
        "no error text: {:?}",
        r.texts
    );
}

#[test]
fn dropped_recorder_still_writes_the_footer() {
    // A recorder dropped without finish/abort (e.g. a panic unwinding).
    let dir = scratch("drop");
    let path = dir.join("drop.rrd");
    {
        let mut rec = RerunRecorder::create(&RerunOptions::file(&path)).unwrap();
        let s = short_lc(0.2);
        // Drive the observer by hand, then drop it mid-run.
        let _ =
            cosim::run(&s, RunOptions { observer: Some(&mut Forward(&mut rec, 100)), ..Default::default() });
    }
    let r = read(&path);
    assert!(r.footer);
    assert_eq!(r.values("/tires/L1/fz/truth").len(), 100);
}

/// Forwards the first `n` steps only, and never `finish`/`abort`.
struct Forward<'a>(&'a mut RerunRecorder, usize);
impl cosim::StepObserver for Forward<'_> {
    fn begin(&mut self, info: &cosim::RunInfo<'_>) {
        self.0.begin(info);
    }
    fn step(&mut self, step: cosim::StepView<'_>) {
        if self.1 > 0 {
            self.1 -= 1;
            self.0.step(step);
        }
    }
}

#[test]
fn log_strain_records_every_gauge_at_the_sensor_rate() {
    let dir = scratch("strain");
    let path = dir.join("strain.rrd");
    let s = short_lc(0.3);
    let fs = 20_000.0;
    assert_eq!(s.car.sensor.preset, "modern", "this test assumes the 20 kHz preset");
    let mut rec =
        RerunRecorder::create(&RerunOptions { log_strain: true, ..RerunOptions::file(&path) }).unwrap();
    let _ = cosim::run(&s, RunOptions { observer: Some(&mut rec), ..Default::default() });
    drop(rec);
    let r = read(&path);
    assert!(r.footer);
    for w in WHEELS {
        for g in &s.car.sensor.layout.gauges {
            let e = format!("/tires/{w}/strain/{}", g.name);
            let v = r.scalars.get(&e).unwrap_or_else(|| panic!("{e} missing"));
            let n = v.len() as f64;
            assert!((n - 0.3 * fs).abs() < 0.02 * 0.3 * fs, "{e}: {n} samples in 0.3 s");
            assert!(v.windows(2).all(|p| p[1].0 > p[0].0), "{e}: times not increasing");
            assert!(v.iter().all(|p| p.1.is_finite()));
        }
    }
}

#[test]
fn rrd_rate_sets_the_3d_rate() {
    let dir = scratch("rate");
    let path = dir.join("rate.rrd");
    let s = short_lc(0.5);
    let mut rec =
        RerunRecorder::create(&RerunOptions { rate_hz: 20.0, ..RerunOptions::file(&path) }).unwrap();
    let _ = cosim::run(&s, RunOptions { observer: Some(&mut rec), ..Default::default() });
    drop(rec);
    let r = read(&path);
    let poses = r.timed_rows["/world/car"];
    assert!((10..=11).contains(&poses), "{poses} poses in 0.5 s at 20 Hz");
    let n = r.values("/tires/L1/fy/truth").len();
    assert!((500..=501).contains(&n), "truth stays at the step rate: {n} samples");
}

#[test]
fn recording_content_is_deterministic() {
    let dir = scratch("det");
    let mut runs = Vec::new();
    for i in 0..2 {
        let path = dir.join(format!("{i}.rrd"));
        let mut rec = RerunRecorder::create(&RerunOptions::file(&path)).unwrap();
        let _ = cosim::run(&short_lc(0.3), RunOptions { observer: Some(&mut rec), ..Default::default() });
        drop(rec);
        runs.push(read(&path));
    }
    assert_eq!(runs[0].scalars, runs[1].scalars);
    assert_eq!(runs[0].timed_rows, runs[1].timed_rows);
}

fn stderr_of(args: &[&str], strip_display: bool) -> (i32, String) {
    let mut cmd = itire();
    cmd.args(args);
    if strip_display {
        cmd.env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY");
    }
    let out = cmd.output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn spawn_without_a_display_is_a_clear_input_error() {
    let (code, err) = stderr_of(&["run", "lc", "--spawn"], true);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("display") && err.contains("DISPLAY"), "{err}");
}

#[test]
fn connect_without_a_viewer_fails_fast_and_clearly() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let started = std::time::Instant::now();
    let (code, err) = stderr_of(&["run", "lc", "--connect", &url], false);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no Rerun viewer is listening"), "{err}");
    assert!(started.elapsed().as_secs() < 20, "took {:?}", started.elapsed());
    let (code, err) = stderr_of(&["run", "lc", "--connect", "localhost:9876"], false);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn bad_recording_flags_are_input_errors() {
    let dir = scratch("flags");
    let f = dir.join("x.rrd");
    let f = f.to_str().unwrap();
    for args in [
        vec!["run", "lc", "--rrd", f, "--rrd-rate-hz", "0"],
        vec!["run", "lc", "--rrd", f, "--rrd-rate-hz", "nan"],
        vec!["run", "lc", "--log-strain"],
        vec!["run", "lc", "--rrd", f, "--spawn"],
        vec!["run", "lc", "--rrd", f, "--connect"],
    ] {
        let (code, err) = stderr_of(&args, false);
        assert_eq!(code, 2, "{args:?}: {err}");
    }
    assert!(!std::path::Path::new(f).exists(), "a rejected run left a file");
}

#[test]
fn sweep_writes_one_recording_per_run() {
    let dir = scratch("sweep");
    let out = itire()
        .args(["sweep", "--maneuvers", "lc", "--speeds", "50", "--json", "--jobs", "1", "--rrd-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r = read(&dir.join("lc_50kmh.rrd"));
    assert!(r.footer);
    assert!(r.values("/tires/R2/fy/truth").len() > 1000);
}
