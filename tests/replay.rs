//! `itire replay` and `itire score`: a run's own series replays to its own
//! Table 1 bit for bit, scoring a run's own estimates gives the run's Table 1,
//! the column maps' conventions turn known values into ISO-W, irregular
//! series are resampled linearly, and bad input exits 2 naming file, line
//! and column without leaving output behind.

use itire::replay::columns::ColumnMap;
use itire::replay::series::{Derivation, Need, Series};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn itire(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_itire")).args(args).output().expect("itire runs")
}

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("itire-replay-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json_of(out: &Output) -> Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

/// The run's tables (the grip estimate and validity flags too: dry DLC at
/// 80 km/h has no estimate past the force peak, which only the run counts).
const TABLES: [&str; 10] = [
    "table1",
    "table1_rms",
    "table1_held",
    "table1_held_rms",
    "table1_nowcast",
    "table1_nowcast_rms",
    "table1_valid",
    "table1_valid_rms",
    "grip",
    "validity",
];
const WHEELS: [&str; 4] = ["L1", "R1", "L2", "R2"];
const QUANTITIES: [&str; 4] = ["alpha", "fz", "fx", "fy"];

/// `itire run dlc --speed-kmh 80 --out DIR --json`, once for all tests:
/// (DIR, the run's JSON).
fn dlc80() -> &'static (PathBuf, Value) {
    static RUN: OnceLock<(PathBuf, Value)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = scratch("dlc80");
        let run =
            json_of(&itire(&["run", "dlc", "--speed-kmh", "80", "--out", dir.to_str().unwrap(), "--json"]));
        for q in QUANTITIES {
            for w in WHEELS {
                assert!(run["table1"]["80"][w][q].is_number(), "the run's table1 {w} {q}: {}", run["table1"]);
            }
        }
        (dir, run)
    })
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn replaying_a_runs_timeseries_reproduces_its_table1_bit_for_bit() {
    let (dir, run) = dlc80();
    let out_dir = scratch("roundtrip");
    let out_dir = out_dir.join("out");
    let ts = dir.join("timeseries.csv");
    let replay = json_of(&itire(&["replay", path(&ts), "--json", "--out", path(&out_dir)]));
    for k in TABLES {
        assert_eq!(replay[k], run[k], "{k} differs between the run and its replay");
    }
    assert_eq!(replay["resampled"], Value::Bool(false));
    let rows = std::fs::read_to_string(&ts).unwrap().lines().count() - 1;
    assert_eq!(replay["rows"].as_u64(), Some(rows as u64));
    assert_eq!(replay["steps"].as_u64(), Some(rows as u64 - 1));
    // The same passages and estimates, byte for byte.
    for f in ["features.csv", "estimates.csv"] {
        assert!(
            std::fs::read(dir.join(f)).unwrap() == std::fs::read(out_dir.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // The replay's own timeseries.csv replays again to the same tables.
    let again = json_of(&itire(&["replay", path(&out_dir.join("timeseries.csv")), "--json"]));
    for k in TABLES {
        assert_eq!(again[k], run[k], "{k} differs in the replay of the replay");
    }
}

#[test]
fn scoring_a_runs_own_estimates_gives_the_runs_table1() {
    let (dir, run) = dlc80();
    let (ts, est) = (dir.join("timeseries.csv"), dir.join("estimates.csv"));
    let score = json_of(&itire(&["score", "--truth", path(&ts), "--estimates", path(&est), "--json"]));
    for k in TABLES {
        assert_eq!(score[k], run[k], "{k} differs between the run and the score of its estimates");
    }

    // Another estimator's file: only t, wheel and est_alpha, released when
    // dated. α at the estimates' instants scores as the run's (the same
    // truth at the same instants); the held estimate, held from earlier,
    // differs; the quantities it does not give have no score.
    let text = std::fs::read_to_string(&est).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (it, iw, ia, ify) = (col("t"), col("wheel"), col("est_alpha"), col("est_fy"));
    let scratch = scratch("score");
    let mut alpha_only = String::from("wheel,t,est_alpha\n");
    let mut fy_biased = String::from("t,wheel,est_fy\n");
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        alpha_only.push_str(&format!("{},{},{}\n", c[iw], c[it], c[ia]));
        let fy: f64 = c[ify].parse().unwrap();
        fy_biased.push_str(&format!("{},{},{}\n", c[it], c[iw], fy + 50.0));
    }
    let alpha_path = scratch.join("alpha.csv");
    std::fs::write(&alpha_path, alpha_only).unwrap();
    let s = json_of(&itire(&["score", "--truth", path(&ts), "--estimates", path(&alpha_path), "--json"]));
    for w in WHEELS {
        assert_eq!(s["table1"]["80"][w]["alpha"], run["table1"]["80"][w]["alpha"], "{w} α");
        assert_ne!(s["table1_held"]["80"][w]["alpha"], run["table1_held"]["80"][w]["alpha"], "{w} held α");
        assert!(s["table1"]["80"][w]["fz"].is_null(), "{w} Fz scored without an estimate");
    }
    // A 50 N bias on Fy moves its rms error to 50 N ± the estimator's own.
    let fy_path = scratch.join("fy.csv");
    std::fs::write(&fy_path, fy_biased).unwrap();
    let s = json_of(&itire(&["score", "--truth", path(&ts), "--estimates", path(&fy_path), "--json"]));
    for w in WHEELS {
        let rms = s["table1_rms"]["80"][w]["fy"].as_f64().unwrap();
        let own = run["table1_rms"]["80"][w]["fy"].as_f64().unwrap();
        // |rms(e) − 50| ≤ rms(e − 50) ≤ rms(e) + 50 (the triangle inequality).
        assert!((50.0 - own..=50.0 + own).contains(&rms), "{w}: rms {rms} N with a 50 N bias (own {own} N)");
    }
}

/// A CSV of `header` and `rows` (one `Vec<f64>` per row) at `path`.
fn write_csv(path: &Path, header: &[String], rows: &[Vec<f64>]) {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{what}: {a} vs {b}");
}

/// CarSim-style columns in SAE J670 signs and CarSim's units: the map
/// turns them into ISO-W and SI, value for value.
#[test]
fn sae_j670_carsim_values_turn_into_iso_w() {
    let dir = scratch("sae");
    let vars = ["Fz", "Fx", "Fy", "Alpha", "Kappa", "AVy", "Vx"];
    let mut header = vec!["Time".to_string()];
    for w in WHEELS {
        header.extend(vars.iter().map(|v| format!("{v}_{w}")));
    }
    // Per wheel k: Fz 3000+k N, Fx 120 N, Fy (SAE, y right) +500 N, α (SAE)
    // +2° , κ 0.01, spin 600 rpm, Vx 72 km/h; at 1 kHz.
    let row = |t: f64| {
        let mut r = vec![t];
        for k in 0..4 {
            r.extend([3000.0 + k as f64, 120.0, 500.0, 2.0, 0.01, 600.0, 72.0]);
        }
        r
    };
    let file = dir.join("carsim.csv");
    write_csv(&file, &header, &[row(0.0), row(0.001), row(0.002)]);
    let map = ColumnMap::load_named("carsim").unwrap();
    let series = Series::read(&file, &map, Need::Sensed, 1e-3, 600.0).unwrap();
    assert!(!series.resampled());
    let states: Vec<_> = series.states(None).collect();
    assert_eq!(states.len(), 3);
    for (k, s) in states[1].iter().enumerate() {
        close(s.fz, 3000.0 + k as f64, "Fz: the load, positive");
        close(s.fx, 120.0, "Fx: x shared");
        close(s.fy, -500.0, "Fy: SAE's y is ISO's −y");
        close(s.alpha, -2f64.to_radians(), "α: SAE's slip angle is ISO-W's −α");
        close(s.kappa, 0.01, "κ");
        close(s.omega, 600.0 * std::f64::consts::TAU / 60.0, "ω from rpm");
        close(s.vx, 20.0, "Vx from km/h");
        assert!(s.mz.is_nan() && s.spin_angle.is_nan(), "not given, not derived: NaN");
    }
    // With the vehicle, the spin angle is ω integrated and the rest derived.
    let vehicle =
        itire::vehicle_file::VehicleFile::load(&itire::scenario::default_vehicle_path()).unwrap().vehicle;
    let derive = Derivation::new(
        itire::Wheel::ALL.map(|w| vehicle.mounted_tire(w)),
        itire::Wheel::ALL.map(|w| vehicle.pressure(w)),
    );
    let states: Vec<_> = series.states(Some(&derive)).collect();
    for (k, s) in states[2].iter().enumerate() {
        close(s.spin_angle, 0.002 * 600.0 * std::f64::consts::TAU / 60.0, "spin angle = ∫ω dt");
        close(s.pressure, vehicle.pressure(itire::Wheel::ALL[k]), "pressure from the vehicle file");
        close(s.gamma, 0.0, "γ 0 when not given");
        assert!(s.re > 0.2 && s.re < 0.3, "Re from the MF: {}", s.re);
        assert!(s.mu_x > 0.5 && s.mu_y > 0.5, "μ from the MF: {} {}", s.mu_x, s.mu_y);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// ISO 8855 vehicle axes: Fx, Fy along the car are turned into the wheel's
/// axes by the steer angle; α keeps its sign.
#[test]
fn iso_8855_vehicle_forces_turn_into_the_wheels_axes() {
    let dir = scratch("iso8855");
    let map_path = dir.join("vehicle-axes.toml");
    std::fs::write(
        &map_path,
        r#"convention = "iso-8855"
[time]
column = "time"
[quantities]
fz = { column = "fz_{wheel}" }
fx = { column = "fx_{wheel}" }
fy = { column = "fy_{wheel}" }
alpha = { column = "alpha_{wheel}", unit = "deg" }
steer = { column = "delta_{wheel}", unit = "deg" }
"#,
    )
    .unwrap();
    let mut header = vec!["time".to_string()];
    for w in WHEELS {
        header.extend(["fz", "fx", "fy", "alpha", "delta"].map(|v| format!("{v}_{w}")));
    }
    // In the wheel's axes: Fx 100 N, Fy −2000 N; steered 10° left at the
    // front, not at the rear. In the car's axes, rotated by δ.
    let (fx_w, fy_w) = (100.0, -2000.0);
    let steer = [10.0, 10.0, 0.0, 0.0];
    let row = |t: f64| {
        let mut r = vec![t];
        for d in steer {
            let (s, c) = f64::to_radians(d).sin_cos();
            r.extend([2500.0, fx_w * c - fy_w * s, fx_w * s + fy_w * c, 1.5, d]);
        }
        r
    };
    let file = dir.join("vehicle-axes.csv");
    write_csv(&file, &header, &[row(0.0), row(0.001)]);
    let map = ColumnMap::load(&map_path).unwrap();
    let series = Series::read(&file, &map, Need::Scored, 1e-3, 600.0).unwrap();
    for s in series.states(None).next().unwrap() {
        close(s.fx, fx_w, "Fx in the wheel's axes");
        close(s.fy, fy_w, "Fy in the wheel's axes");
        close(s.alpha, 1.5f64.to_radians(), "α unchanged");
    }
    // The pair must be turned together, and needs the steer angle.
    for (from, to, expect) in [
        (
            "fy = { column = \"fy_{wheel}\" }",
            "fy = { column = \"fy_{wheel}\", convention = \"iso-w\" }",
            ":6: field `quantities.fx`",
        ),
        ("steer = { column = \"delta_{wheel}\", unit = \"deg\" }\n", "", ":6: field `quantities.fx`"),
    ] {
        let text = std::fs::read_to_string(&map_path).unwrap().replace(from, to);
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, text).unwrap();
        let out =
            itire(&["score", "--truth", path(&file), "--estimates", path(&file), "--columns", path(&bad)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("bad.toml{expect}")), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An irregular series is interpolated linearly onto t₀ + k·1 ms.
#[test]
fn irregular_series_are_resampled_linearly_to_the_step() {
    let dir = scratch("resample");
    let mut header = vec!["t".to_string()];
    for w in WHEELS {
        header.extend(["fz", "fx", "fy", "alpha", "omega"].map(|c| format!("{w}_{c}")));
    }
    let times = [0.0, 0.0025, 0.004, 0.0101];
    let fz = [3000.0, 3100.0, 2900.0, 3050.0];
    let rows: Vec<Vec<f64>> = times
        .iter()
        .zip(fz)
        .map(|(&t, f)| {
            let mut r = vec![t];
            for _ in 0..4 {
                r.extend([f, 10.0, -100.0, 0.01, 80.0]);
            }
            r
        })
        .collect();
    let file = dir.join("irregular.csv");
    write_csv(&file, &header, &rows);
    let map_path = dir.join("map.toml");
    std::fs::write(
        &map_path,
        "[time]\ncolumn = \"t\"\n[quantities]\nfz = { column = \"{wheel}_fz\" }\nfx = { column = \"{wheel}_fx\" }\n\
         fy = { column = \"{wheel}_fy\" }\nalpha = { column = \"{wheel}_alpha\" }\nomega = { column = \"{wheel}_omega\" }\n",
    )
    .unwrap();
    let map = ColumnMap::load(&map_path).unwrap();
    let series = Series::read(&file, &map, Need::Sensed, 1e-3, 600.0).unwrap();
    assert!(series.resampled());
    let states: Vec<_> = series.states(None).collect();
    assert_eq!(states.len(), 11, "0, 1, ..., 10 ms (the last row is at 10.1 ms)");
    let lerp = |t: f64| {
        let j = times.windows(2).position(|p| p[0] <= t && t <= p[1]).unwrap();
        fz[j] + (t - times[j]) / (times[j + 1] - times[j]) * (fz[j + 1] - fz[j])
    };
    for (k, s) in states.iter().enumerate() {
        let t = k as f64 * 1e-3;
        close(s[0].t, t, "grid instant");
        close(s[3].fz, lerp(t), &format!("Fz at {t} s"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A valid series for the default (itire) map: every TireState column of
/// the four wheels, 5 rows at 1 kHz.
fn itire_series() -> (Vec<String>, Vec<Vec<f64>>) {
    let mut header = vec!["t".to_string()];
    for w in WHEELS {
        for c in itire::record::csv::TIRE_COLUMNS {
            header.push(format!("{w}_{c}"));
        }
    }
    let rows = (0..5)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let mut r = vec![t];
            for _ in 0..4 {
                r.extend([
                    3000.0,
                    10.0,
                    -100.0,
                    1.0,
                    -3.0,
                    0.01,
                    0.0,
                    0.0,
                    20.0,
                    0.2,
                    80.0,
                    80.0 * t,
                    0.0,
                    0.25,
                    1.2e5,
                    1.6,
                    1.6,
                ]);
            }
            r
        })
        .collect();
    (header, rows)
}

#[test]
fn bad_series_exit_2_naming_file_line_and_column_and_leave_no_output() {
    let dir = scratch("bad");
    let (header, rows) = itire_series();
    let good = dir.join("good.csv");
    write_csv(&good, &header, &rows);
    let text = std::fs::read_to_string(&good).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Line 3 (the second data row) with one cell changed.
    let with_cell = |col: usize, cell: &str| {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        let mut cells: Vec<&str> = lines[2].split(',').collect();
        cells[col] = cell;
        l[2] = cells.join(",");
        l.join("\n") + "\n"
    };
    let fx_l1 = header.iter().position(|h| h == "L1_fx").unwrap();
    let fz_r2 = header.iter().position(|h| h == "R2_fz").unwrap();
    let huge = format!("{}\n{}{}\n", lines[0], lines[1], ",1".repeat(600_000));
    let cases: Vec<(&str, String, &str)> = vec![
        ("missing.csv", text.replacen("L1_fz", "L1_fzz", 1), ":1: field `L1_fz`: missing column"),
        ("backwards.csv", with_cell(0, "-0.001"), ":3: field `t`: time -0.001 s is not after"),
        ("text.csv", with_cell(fx_l1, "abc"), ":3: field `L1_fx`: `abc` is not a number"),
        ("empty-cell.csv", with_cell(fx_l1, ""), ":3: field `L1_fx`: empty cell"),
        ("infinite.csv", with_cell(fz_r2, "inf"), ":3: field `R2_fz`: `inf` is not a finite number"),
        (
            "short.csv",
            format!("{}\n{}\n", lines[0], lines[1].rsplit_once(',').unwrap().0),
            ":2: 68 cells, expected 69",
        ),
        ("empty.csv", String::new(), ": empty file"),
        ("header-only.csv", format!("{}\n", lines[0]), ": 0 data row(s)"),
        ("one-row.csv", format!("{}\n{}\n", lines[0], lines[1]), ": 1 data row(s)"),
        ("huge.csv", huge, ":2: longer than 1048576 bytes"),
        ("negative-load.csv", text.replace(",3000,", ",-3000,"), ": field `L1_fz`: the load is negative"),
    ];
    for (name, content, expect) in cases {
        let file = dir.join(name);
        std::fs::write(&file, content).unwrap();
        let out_dir = dir.join(format!("out-{name}"));
        for args in [
            vec!["replay", path(&file), "--out", path(&out_dir)],
            vec!["score", "--truth", path(&file), "--estimates", path(&good)],
        ] {
            let out = itire(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
            assert!(err.contains(&format!("{name}{expect}")), "{name} {args:?}: {err}");
            assert!(!out_dir.exists(), "{name}: an output folder was left");
        }
    }
    // The good file replays (the estimates file given to score is not one).
    let out = itire(&["replay", path(&good), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_maps_and_estimates_exit_2_naming_the_line() {
    let dir = scratch("badmap");
    let (header, rows) = itire_series();
    let truth = dir.join("truth.csv");
    write_csv(&truth, &header, &rows);
    let itire_map = std::fs::read_to_string(itire::replay::columns::map_path("itire")).unwrap();
    let line_of = |key: &str| itire_map.lines().position(|l| l.starts_with(key)).unwrap() + 1;
    let map_cases = [
        (itire_map.replace("fz         =", "fzz        ="), line_of("fz "), "unknown quantity `fzz`"),
        (itire_map.replace("unit = \"rad/s\"", "unit = \"rpmm\""), line_of("omega"), "unit `rpmm` for omega"),
        (itire_map.replace("\"iso-w\"", "\"iso-y\""), line_of("convention"), "unknown variant `iso-y`"),
        (itire_map.replace("{wheel}_fx", "fx"), line_of("fx "), "names no wheel"),
    ];
    for (text, line, expect) in map_cases {
        let map = dir.join("map.toml");
        std::fs::write(&map, text).unwrap();
        let out = itire(&["replay", path(&truth), "--columns", path(&map)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("map.toml:{line}")) && err.contains(expect), "{expect}: {err}");
    }
    // A byte that is not UTF-8 (fuzz/regressions/columns/): the line and the
    // byte offset are named, as for every other input file.
    let mut bytes = itire_map.clone().into_bytes();
    let at = itire_map.find("\"iso-w\"").unwrap() + 1;
    bytes[at] = 0xff;
    let map = dir.join("map.toml");
    std::fs::write(&map, &bytes).unwrap();
    let out = itire(&["replay", path(&truth), "--columns", path(&map)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let expect = format!("map.toml:{}: not UTF-8 text: byte 0xff at byte offset {at}", line_of("convention"));
    assert!(err.contains(&expect), "{expect}: {err}");

    let out = itire(&["replay", path(&truth), "--columns", "nosuchmap"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no built-in column map `nosuchmap`"));

    let est_cases = [
        ("t,wheel,est_fy\n0.001,L1,5\n0.002,X1,5\n", ":3: field `wheel`: `X1`"),
        ("t,wheel,est_fy\n0.001,L1,5\n0.002,L1,five\n", ":3: field `est_fy`: `five` is not a number"),
        ("t,released,wheel,est_fy\n0.001,0.003,L1,5\n0.001,0.002,L1,5\n", ":3: field `released`"),
        ("t,released,wheel,est_fy\n0.004,0.003,L1,5\n", ":2: field `t`: the estimate describes"),
        ("t,wheel,quality\n0.001,L1,0\n", ":1: no est_alpha, est_fz, est_fx or est_fy column"),
        ("t,wheel,est_fz,fresh\n0.001,L1,5,16\n", ":2: field `fresh`"),
        ("wheel,est_fz\nL1,5\n", ":1: field `t`: missing column"),
    ];
    for (text, expect) in est_cases {
        let est = dir.join("est.csv");
        std::fs::write(&est, text).unwrap();
        let out = itire(&["score", "--truth", path(&truth), "--estimates", path(&est)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("est.csv{expect}")), "{expect}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
