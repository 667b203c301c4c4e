//! The values a parser accepts cannot make a run panic or hang: every
//! numeric field of the built-in vehicle file and of a short lane change and
//! sine with dwell, set in turn to an extreme (0, −1, 1e300, −1e300, 1e-300,
//! NaN, −inf), through a short run (at most 10 simulated seconds). Each
//! case must end as a run (every NaN in its summary announced by a
//! warning), as an input error naming the field, or as a simulation error
//! saying what diverged; never a panic, never more than 20 s.

use itire::cosim::{self, RunOptions};
use itire::scenario::Scenario;
use itire::{Error, InputError};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const VALUES: [&str; 7] = ["0.0", "-1.0", "1e300", "-1e300", "1e-300", "nan", "-inf"];
/// The cap of simulated time per case [s].
const CAP_S: f64 = 10.0;

/// (line index, key) of every `key = number` line of a TOML text.
fn numeric_fields(text: &str) -> Vec<(usize, String)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let code = l.split('#').next().unwrap_or("");
            let (k, v) = code.split_once('=')?;
            let (k, v) = (k.trim(), v.trim());
            let numeric = v.parse::<f64>().is_ok() && !k.is_empty() && !k.starts_with('[');
            numeric.then(|| (i, k.to_string()))
        })
        .collect()
}

fn with_value(text: &str, line: usize, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let (key, _) = lines[line].split_once('=').unwrap();
    lines[line] = format!("{key}= {value}");
    lines.join("\n") + "\n"
}

#[derive(Debug)]
enum Outcome {
    Ran,
    Refused,
    Diverged,
}

/// One case, judged; `Err` says what is wrong with how it ended.
fn judge(
    vehicle: &Path,
    maneuver: &Path,
    file: &Path,
    key: &str,
    sis: Option<f64>,
) -> Result<Outcome, String> {
    let mut s = match Scenario::load(vehicle, maneuver, None, 1, None) {
        Ok(s) => s,
        Err(Error::Input(e)) => return refused(&e, file, key),
        Err(e) => return Err(format!("load: not an input error: {e}")),
    };
    s.car.settings.max_duration = CAP_S;
    match cosim::run(&s, RunOptions { sis_amplitude: sis, ..Default::default() }) {
        Ok(r) => {
            // What `itire run` prints: the summary's figures, and per wheel
            // the normalized errors (NaN only where a warning names the wheel).
            let m = &r.summary;
            let figures = [m.duration_s, m.max_ay_mps2, m.max_speed_kmh, m.min_speed_kmh];
            if figures.iter().chain(&m.peak_slip_deg).any(|v| !v.is_finite()) {
                return Err(format!("a summary figure is not finite: {}", itire::record::summary_text(m)));
            }
            let warnings = r.warnings();
            for (w, sc) in itire::Wheel::ALL.iter().zip(&r.scores) {
                let nan = sc.passage.iter().any(|a| a.normalized_error().is_nan());
                if m.estimator && nan && !warnings.iter().any(|l| l.starts_with(w.name())) {
                    return Err(format!("{w}: a NaN error without a warning ({} estimates)", sc.estimates));
                }
            }
            Ok(Outcome::Ran)
        }
        Err(Error::Input(e)) => refused(&e, file, key),
        Err(e @ Error::Simulation { .. }) => {
            let m = e.to_string();
            if m.len() < 30 {
                return Err(format!("a simulation error that says little: {m}"));
            }
            Ok(Outcome::Diverged)
        }
        Err(e) => Err(format!("run: neither an input nor a simulation error: {e}")),
    }
}

fn refused(e: &InputError, file: &Path, key: &str) -> Result<Outcome, String> {
    let names_field = e.field.as_deref().is_some_and(|f| f.contains(key)) || e.message.contains(key);
    if e.file != file && !e.message.contains(key) {
        return Err(format!("the error names another file: {e}"));
    }
    if !names_field {
        return Err(format!("the error does not name `{key}`: {e}"));
    }
    Ok(Outcome::Refused)
}

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("itire-numfuzz-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["f3_front.tir", "f3_rear.tir"] {
        std::fs::copy(format!("{ROOT}/vehicles/{f}"), dir.join(f)).unwrap();
    }
    dir
}

fn vehicle_text() -> String {
    std::fs::read_to_string(format!("{ROOT}/vehicles/f3.toml"))
        .unwrap()
        .replace("dir = \"f3/estimator\"", &format!("dir = \"{ROOT}/vehicles/f3/estimator\""))
}

/// A lane change of about 5 s at its 80 km/h (short lead-in and exit).
fn short_lc() -> String {
    let text = std::fs::read_to_string(format!("{ROOT}/maneuvers/lc.toml")).unwrap();
    text.replace("lead_in_m = 60.0", "lead_in_m = 5.0").replace("exit_m = 30.0", "exit_m = 5.0")
}

/// Runs every case on a worker thread with a watchdog; returns the failures.
fn sweep_cases(cases: Vec<(String, PathBuf, PathBuf, PathBuf, String, Option<f64>)>) -> Vec<String> {
    let mut failures = Vec::new();
    let mut counts = [0usize; 3];
    for (name, vehicle, maneuver, file, key, sis) in cases {
        let (tx, rx) = mpsc::channel();
        let key2 = key.clone();
        std::thread::spawn(move || {
            let r = std::panic::catch_unwind(|| judge(&vehicle, &maneuver, &file, &key2, sis));
            let _ = tx.send(r.unwrap_or_else(|p| {
                let m =
                    p.downcast_ref::<String>().cloned().or(p.downcast_ref::<&str>().map(|s| s.to_string()));
                Err(format!("panicked: {}", m.unwrap_or_default()))
            }));
        });
        match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(Ok(o)) => counts[o as usize] += 1,
            Ok(Err(m)) => failures.push(format!("{name}: {}", m.chars().take(300).collect::<String>())),
            Err(_) => {
                failures.push(format!("{name}: no end within 20 s (a hang)"));
                break; // the stuck thread keeps a core
            }
        }
    }
    println!("ran {}, refused {}, diverged {}, failed {}", counts[0], counts[1], counts[2], failures.len());
    failures
}

#[test]
fn extreme_vehicle_values_end_as_a_run_an_input_error_or_a_simulation_error() {
    let dir = scratch("vehicle");
    let base = vehicle_text();
    let maneuver = dir.join("lc.toml");
    std::fs::write(&maneuver, short_lc()).unwrap();
    let mut cases = Vec::new();
    for (line, key) in numeric_fields(&base) {
        for v in VALUES {
            let path = dir.join(format!("{key}_{}.toml", cases.len()));
            std::fs::write(&path, with_value(&base, line, v)).unwrap();
            cases.push((
                format!("vehicle {key} = {v}"),
                path.clone(),
                maneuver.clone(),
                path,
                key.clone(),
                None,
            ));
        }
    }
    assert!(cases.len() > 200, "{} cases", cases.len());
    let failures = sweep_cases(cases);
    assert!(failures.is_empty(), "{} cases failed:\n{}", failures.len(), failures.join("\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn extreme_maneuver_values_end_as_a_run_an_input_error_or_a_simulation_error() {
    let dir = scratch("maneuver");
    let vehicle = dir.join("car.toml");
    std::fs::write(&vehicle, vehicle_text()).unwrap();
    let swd = std::fs::read_to_string(format!("{ROOT}/maneuvers/swd.toml")).unwrap();
    let mut cases = Vec::new();
    // The SWD's amplitude comes from its SIS run; a typical one keeps each case short.
    for (name, base, sis) in [("lc", short_lc(), None), ("swd", swd, Some(60.0f64.to_radians()))] {
        for (line, key) in numeric_fields(&base) {
            for v in VALUES {
                let path = dir.join(format!("{name}_{key}_{}.toml", cases.len()));
                std::fs::write(&path, with_value(&base, line, v)).unwrap();
                let case = format!("{name} {key} = {v}");
                cases.push((case, vehicle.clone(), path.clone(), path, key.clone(), sis));
            }
        }
    }
    assert!(cases.len() > 150, "{} cases", cases.len());
    let failures = sweep_cases(cases);
    assert!(failures.is_empty(), "{} cases failed:\n{}", failures.len(), failures.join("\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}
