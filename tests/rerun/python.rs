//! Independent check of the recordings with the official Python SDK / CLI
//! (`rerun-sdk==0.36.3`, installed by `.ci/run` into `.venv-tools`):
//! `rerun rrd verify` and `rerun.experimental.RrdReader` read them back.
//! Skips loudly when the venv is absent locally; fails when CI lacks it.

use crate::common::*;
use itire::cosim::{self, RunOptions};
use itire::record::rerun::{RerunOptions, RerunRecorder};
use itire::scenario::{Scenario, default_vehicle_path, maneuver_path};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;

fn venv_bin(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-tools/bin").join(name);
    if p.is_file() {
        return Some(p);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{} missing: .ci/run should have installed rerun-sdk", p.display());
    }
    // Written past the test harness's capture, so the skip shows in the log.
    use std::io::Write as _;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED: {} not found (python3 -m venv .venv-tools && .venv-tools/bin/pip install \"rerun-sdk[datafusion]==0.36.3\")",
        p.display()
    );
    None
}

/// `rerun rrd verify`: rc 0 is not enough (an empty file gives rc 0 and
/// "0 files verified"), so the "1 file verified" line is required.
fn verify(rerun: &Path, file: &Path) -> Result<(), String> {
    let out =
        Command::new(rerun).args(["rrd", "verify"]).arg(file).env("RERUN_ANALYTICS", "0").output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    if out.status.success()
        && text.lines().any(|l| l.trim_start().starts_with("1 file verified without error"))
    {
        Ok(())
    } else {
        Err(format!("rc {:?}: {text}", out.status.code()))
    }
}

fn short_lc(max_duration: f64) -> Scenario {
    let mut s = Scenario::load(&default_vehicle_path(), &maneuver_path("lc"), Some(50.0), 1, None).unwrap();
    s.car.settings.max_duration = max_duration;
    s
}

const READER: &str = r#"
import sys
from rerun.experimental import RrdReader
store = RrdReader(sys.argv[1]).stream().collect()
tbl = store.reader("sim_time", contents="/tires/L1/fy/**").to_arrow_table()
col = tbl.column("/tires/L1/fy/truth:Scalars:scalars").combine_chunks().flatten().to_pylist()
print(len(col))
print(repr(col[0]), repr(col[-1]), repr(sum(col)))
"#;

#[test]
fn python_sdk_verifies_and_reads_the_recording() {
    let (Some(rerun), Some(python)) = (venv_bin("rerun"), venv_bin("python")) else { return };
    let dir = scratch("py");
    let path = dir.join("lc.rrd");
    let out = itire().args(["run", "lc", "--speed-kmh", "50", "--rrd"]).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    verify(&rerun, &path).expect("rerun rrd verify");

    let out = Command::new(&python).arg("-c").arg(READER).arg(&path).output().unwrap();
    assert!(out.status.success(), "python reader: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let n: usize = lines.next().unwrap().trim().parse().unwrap();
    let nums: Vec<f64> = lines.next().unwrap().split_whitespace().map(|x| x.parse().unwrap()).collect();

    // The same series through the Rust decoder: same count, ends and sum.
    let r = read(&path);
    let fy = r.values("/tires/L1/fy/truth");
    assert_eq!(n, fy.len(), "python saw {n} samples, rust {}", fy.len());
    assert_eq!(nums[0], fy[0]);
    assert_eq!(nums[1], *fy.last().unwrap());
    let sum: f64 = fy.iter().sum();
    assert!((nums[2] - sum).abs() <= 1e-9 * sum.abs().max(1.0), "sum {} vs {sum}", nums[2]);
}

#[test]
fn python_cli_verifies_an_interrupted_recording_and_rejects_a_truncated_one() {
    let Some(rerun) = venv_bin("rerun") else { return };
    let dir = scratch("pyabort");
    let path = dir.join("abort.rrd");
    let mut rec =
        RerunRecorder::create(&RerunOptions { log_strain: true, ..RerunOptions::file(&path) }).unwrap();
    let result = cosim::run(&short_lc(0.3), RunOptions { observer: Some(&mut rec), ..Default::default() });
    assert!(result.is_err());
    drop(rec);
    verify(&rerun, &path).expect("interrupted recording should verify");

    // The check has teeth: without its tail the file fails, and an empty
    // file (rc 0, "0 files verified") is not taken for a pass.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    assert!(verify(&rerun, &cut).is_err(), "a truncated file verified");
    let empty = dir.join("empty.rrd");
    std::fs::write(&empty, b"").unwrap();
    assert!(verify(&rerun, &empty).is_err(), "an empty file verified");
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Kills the headless viewer even when the test fails. The venv's `rerun` is
/// a Python launcher that starts the real viewer as its child, so the whole
/// process group goes (killing the launcher alone left the viewer running).
struct Server(std::process::Child);
impl Drop for Server {
    fn drop(&mut self) {
        let group = format!("-{}", self.0.id());
        let _ = Command::new("kill").args(["-TERM", "--", &group]).status();
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn connect_streams_the_run_to_a_listening_viewer() {
    let Some(rerun) = venv_bin("rerun") else { return };
    let dir = scratch("connect");
    let saved = dir.join("streamed.rrd");
    let port = free_port();
    // A headless gRPC receiver that writes what it gets to a file.
    let server = Server(
        Command::new(&rerun)
            .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
            .arg(&saved)
            .env("RERUN_ANALYTICS", "0")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap(),
    );
    let started = std::time::Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(started.elapsed().as_secs() < 30, "the viewer did not start listening");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = itire().args(["run", "lc", "--speed-kmh", "50", "--connect", &url]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Everything was flushed to the viewer before itire exited; give the
    // receiver a moment to write it, then stop it (its file has no footer).
    std::thread::sleep(std::time::Duration::from_secs(2));
    drop(server);
    let r = read(&saved);
    let fy = r.values("/tires/L1/fy/truth");
    assert!(fy.len() > 11_000, "the viewer got {} Fy samples", fy.len());
    assert!(r.rows.contains_key("/world/car/wheels/R2"));
    // A live viewer gets the layout and the name too.
    if let Some(python) = venv_bin("python") {
        let bp = read_blueprint(&python, &saved);
        assert_eq!(str_of(&bp, "recording_name"), "lc 50 km/h · seed 1 · modern sensor");
        let run = children(&bp["root"], "horizontal");
        view(&children(&run[0], "vertical")[0], "3D", "/world");
    }
}

/// The layout of a recording as the official SDK reads it back
/// (`read_blueprint.py`: the blueprint store's view tree, the recording name).
fn read_blueprint(python: &Path, file: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/rerun/read_blueprint.py");
    let out = Command::new(python).arg(&script).arg(file).output().unwrap();
    assert!(out.status.success(), "read_blueprint.py: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("read_blueprint.py prints JSON")
}

fn str_of<'a>(v: &'a serde_json::Value, key: &str) -> &'a str {
    v[key].as_str().unwrap_or_else(|| panic!("no string {key} in {v}"))
}

/// A container's children, checking its kind.
fn children<'a>(v: &'a serde_json::Value, kind: &str) -> &'a Vec<serde_json::Value> {
    assert_eq!(str_of(v, "container"), kind, "{v}");
    v["children"].as_array().unwrap()
}

/// A view, checking its class and origin; its contents must cover the origin's subtree.
fn view<'a>(v: &'a serde_json::Value, class: &str, origin: &str) -> &'a serde_json::Value {
    assert_eq!(str_of(v, "view"), class, "{v}");
    assert_eq!(str_of(v, "origin"), origin, "{v}");
    let contents: Vec<&str> = v["contents"].as_array().unwrap().iter().map(|q| q.as_str().unwrap()).collect();
    assert!(contents.iter().any(|q| *q == "$origin/**" || *q == "$origin"), "{v}");
    v
}

#[test]
fn python_sdk_reads_back_the_layout_the_recording_opens_with() {
    let Some(python) = venv_bin("python") else { return };
    let dir = scratch("pybp");
    let path = dir.join("lc.rrd");
    let out = itire().args(["run", "lc", "--speed-kmh", "50", "--rrd"]).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bp = read_blueprint(&python, &path);
    let r = read(&path);

    assert_eq!(str_of(&bp, "recording_name"), "lc 50 km/h · seed 1 · modern sensor");
    assert_eq!(bp["auto_views"], false, "the viewer must not add views of its own");
    assert_eq!(str_of(&bp, "timeline"), "sim_time");
    assert_eq!(bp["play_state"], 2, "opens playing (PlayState::Playing)");

    let run = children(&bp["root"], "horizontal");
    assert_eq!(run.len(), 2);
    // Left: the 3D view riding the chase camera, the car panel, the verdicts.
    let left = children(&run[0], "vertical");
    let world = view(&left[0], "3D", "/world");
    let tracked = world["properties"]["EyeControls3D"]["tracking_entity"][0].as_str().unwrap();
    assert!(r.rows.contains_key(&format!("/{tracked}")), "the eye tracks {tracked}, which is not recorded");
    assert!(tracked.starts_with("world/car/"), "the eye must ride on the car: {tracked}");
    let car = children(&left[1], "grid");
    for (v, name) in car.iter().zip(["speed", "yaw_rate", "ay", "steer"]) {
        let origin = format!("/car/{name}");
        view(v, "TimeSeries", &origin);
        assert!(!r.values(&origin).is_empty(), "{origin} has no samples");
    }
    assert_eq!(car.len(), 4);
    let verdicts = view(&left[2], "TextLog", "/verdicts");
    assert_eq!(verdicts["properties"]["TextLogFormat"]["monospace_body"][0], true);
    assert!(r.texts.iter().any(|(e, _)| e == "/verdicts"));

    // Right: one tab per wheel; per quantity one view over truth, estimate and now-cast.
    let wheels = children(&run[1], "tabs");
    assert_eq!(wheels.len(), 4);
    for (tab, w) in wheels.iter().zip(["L1", "R1", "L2", "R2"]) {
        assert_eq!(str_of(tab, "name"), w);
        let parts = children(tab, "vertical");
        let quantities = children(&parts[0], "grid");
        assert_eq!(quantities.len(), 4);
        for (v, q) in quantities.iter().zip(["alpha", "fz", "fx", "fy"]) {
            let origin = format!("/tires/{w}/{q}");
            view(v, "TimeSeries", &origin);
            for kind in ["truth", "estimate", "nowcast"] {
                assert!(!r.values(&format!("{origin}/{kind}")).is_empty(), "{origin}/{kind} has no samples");
            }
        }
        let origin = format!("/tires/{w}/features");
        view(&parts[1], "TimeSeries", &origin);
        assert!(r.scalars.keys().any(|e| e.starts_with(&format!("{origin}/"))), "no features under {origin}");
        // The grip estimate against the truth's utilization, with the validity flags.
        let origin = format!("/tires/{w}/grip");
        view(&parts[2], "TimeSeries", &origin);
        for kind in ["truth", "estimate", "valid", "region"] {
            assert!(!r.values(&format!("{origin}/{kind}")).is_empty(), "{origin}/{kind} has no samples");
        }
    }
}

#[test]
fn log_strain_recordings_get_a_strain_tab() {
    let Some(python) = venv_bin("python") else { return };
    let dir = scratch("pybpstrain");
    let path = dir.join("strain.rrd");
    let mut rec =
        RerunRecorder::create(&RerunOptions { log_strain: true, ..RerunOptions::file(&path) }).unwrap();
    let _ = cosim::run(&short_lc(0.3), RunOptions { observer: Some(&mut rec), ..Default::default() });
    drop(rec);
    let bp = read_blueprint(&python, &path);
    let r = read(&path);
    let tabs = children(&bp["root"], "tabs");
    assert_eq!(tabs.len(), 2);
    assert_eq!(str_of(&tabs[0], "name"), "run", "the run's tab comes first (the one shown)");
    children(&tabs[0], "horizontal");
    assert_eq!(str_of(&tabs[1], "name"), "strain");
    let strain = children(&tabs[1], "grid");
    assert_eq!(strain.len(), 4);
    for (v, w) in strain.iter().zip(["L1", "R1", "L2", "R2"]) {
        let origin = format!("/tires/{w}/strain");
        view(v, "TimeSeries", &origin);
        assert!(r.scalars.keys().any(|e| e.starts_with(&format!("{origin}/"))), "no gauges under {origin}");
    }
}
