//! The built-in car against closed-form checks (research/vehicle.md §5).

use itire::Wheel;
use itire::tire::SlipInput;
use itire::vehicle::{Controls, Vehicle, VehicleModel};
use itire::vehicle_file::VehicleFile;
use std::path::Path;

const DT: f64 = 1e-3;

fn model() -> VehicleModel {
    VehicleFile::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/f3.toml")))
        .expect("f3.toml")
        .vehicle
}

/// Runs `seconds` with a speed-holding throttle and the given steering-wheel
/// program; returns the car after the run.
fn drive(model: VehicleModel, speed: f64, seconds: f64, steer: impl Fn(f64) -> f64) -> Vehicle {
    let mut car = Vehicle::new(model, DT);
    car.reset(0.0, 0.0, 0.0, speed);
    let mut integral = 0.0;
    let steps = (seconds / DT).round() as usize;
    for _ in 0..steps {
        let s = car.state();
        let err = speed - s.vx;
        integral += err * DT;
        let u = 0.3 * err + 0.3 * integral;
        let controls = Controls { steer_sw: steer(s.t), throttle: u.max(0.0), brake: (-u).max(0.0) * 0.2 };
        car.step(controls).expect("step");
    }
    car
}

#[test]
fn static_equilibrium_carries_the_weight_split_by_the_cg() {
    let m = model();
    let c = m.config.chassis.clone();
    let mut car = Vehicle::new(m, DT);
    car.reset(0.0, 0.0, 0.0, 0.0);
    for _ in 0..3000 {
        car.step(Controls::default()).unwrap();
    }
    let fz: Vec<f64> = car.tire_states().iter().map(|s| s.fz).collect();
    let total: f64 = fz.iter().sum();
    let weight = c.mass_kg * 9.81;
    assert!((total - weight).abs() / weight < 0.005, "sum {total} vs m·g {weight}");
    let front_share = (fz[0] + fz[1]) / total;
    let expected = (c.wheelbase_m - c.cg_to_front_axle_m) / c.wheelbase_m;
    assert!((front_share - expected).abs() / expected < 0.005, "front share {front_share} vs {expected}");
    let s = car.state();
    assert!(s.position[0].abs() < 1e-3 && s.position[1].abs() < 1e-3, "drifted to {:?}", s.position);
}

#[test]
fn steady_state_matches_the_linear_bicycle_model_and_the_load_transfer_balance() {
    for speed_kmh in [30.0, 50.0, 80.0] {
        let m = model();
        let v: f64 = speed_kmh / 3.6;
        let c = m.config.chassis.clone();
        let ratio = m.config.steering.ratio;
        // A small road-wheel angle keeps |ay| near 0.1 g: linear tires.
        let delta = (0.1 * 9.81 * c.wheelbase_m / (v * v)).min(0.02);
        let car = drive(m.clone(), v, 8.0, |t| (t / 2.0).min(1.0) * delta * ratio);
        let s = car.state();
        // Axle cornering stiffnesses at the loads the car actually runs at.
        let states = car.tire_states();
        // Each tire's slip stiffness at its load and at the longitudinal slip
        // it runs (the rear tires drive against the drag): ∂Fy/∂α at α = 0.
        let kya = |w: Wheel| {
            let st = &states[w.index()];
            let at = |alpha: f64| {
                let input = SlipInput {
                    fz: st.fz,
                    kappa: st.kappa,
                    alpha,
                    vx: v,
                    pressure: st.pressure,
                    ..Default::default()
                };
                car.tire(w).eval(&input, false).fy
            };
            ((at(1e-5) - at(-1e-5)) / 2e-5).abs()
        };
        // Pneumatic trail + residual torque as a moment arm: t = −Mz/Fy at small α.
        let trail = |w: Wheel| {
            let st = &states[w.index()];
            let input = SlipInput {
                fz: st.fz,
                kappa: st.kappa,
                alpha: 1e-3,
                vx: v,
                pressure: st.pressure,
                ..Default::default()
            };
            let o = car.tire(w).eval(&input, false);
            -o.mz / o.fy
        };
        let cf = kya(Wheel::L1) + kya(Wheel::R1);
        let cr = kya(Wheel::L2) + kya(Wheel::R2);
        let tf = 0.5 * (trail(Wheel::L1) + trail(Wheel::R1));
        let tr = 0.5 * (trail(Wheel::L2) + trail(Wheel::R2));
        let a = c.cg_to_front_axle_m;
        let b = c.wheelbase_m - a;
        let l = c.wheelbase_m;
        // The linear bicycle model with the tires' aligning moments (Pacejka,
        // Tire and Vehicle Dynamics §1.3): the trails shorten the front lever
        // and lengthen the rear one.
        let l_eff = (a - tf) + (b + tr);
        let k = c.mass_kg / l_eff * ((b + tr) / cf - (a - tf) / cr);
        let r_lin = v * delta / (l + k * v * v);
        let err = (s.yaw_rate - r_lin) / r_lin;
        assert!(err.abs() < 0.02, "{speed_kmh} km/h: r = {} vs {r_lin} ({:.2} %)", s.yaw_rate, 100.0 * err);

        let dfz_f = 0.5 * (states[0].fz - states[1].fz).abs();
        let dfz_r = 0.5 * (states[2].fz - states[3].fz).abs();
        let lhs = dfz_f * c.track_front_m + dfz_r * c.track_rear_m;
        let rhs = c.mass_kg * s.ay.abs() * s.position[2];
        assert!((lhs - rhs).abs() / rhs < 0.02, "{speed_kmh} km/h: ΔFz·t {lhs} vs m·ay·h {rhs}");
    }
}

#[test]
fn coast_down_with_aero_only_follows_the_closed_form() {
    let mut m = model();
    m.config.driveline.engine_brake_nm = 0.0;
    m.front_tire.disable_rolling_resistance();
    m.rear_tire.disable_rolling_resistance();
    let c = m.config.chassis.clone();
    let aero = m.config.aero.clone();
    let inertia = 2.0 * (m.config.tires.spin_inertia_front_kgm2 + m.config.tires.spin_inertia_rear_kgm2);
    let r = m.front_tire.unloaded_radius;
    // The spinning wheels add their inertia to the translating mass.
    let m_eff = c.mass_kg + inertia / (r * r);
    let k = 0.5 * aero.air_density_kgpm3 * aero.drag_area_m2 / m_eff;
    let v0 = 80.0 / 3.6;
    let mut car = Vehicle::new(m, DT);
    car.reset(0.0, 0.0, 0.0, v0);
    for i in 1..=10_000 {
        car.step(Controls::default()).unwrap();
        if i % 1000 == 0 {
            let t = i as f64 * DT;
            let expected = v0 / (1.0 + k * v0 * t);
            let v = car.state().vx;
            assert!((v - expected).abs() / expected < 0.01, "t = {t}: v = {v} vs {expected}");
        }
    }
}

fn history_of(steer_sign: f64) -> Vec<[f64; 4]> {
    let mut car = Vehicle::new(model(), DT);
    car.reset(0.0, 0.0, 0.0, 50.0 / 3.6);
    let mut out = Vec::new();
    for i in 0..4000 {
        let t = i as f64 * DT;
        let sw = steer_sign * 0.5 * (2.0 * std::f64::consts::PI * 0.5 * t).sin();
        car.step(Controls { steer_sw: sw, throttle: 0.05, brake: 0.0 }).unwrap();
        let s = car.state();
        out.push([s.position[0], s.position[1], s.yaw, s.yaw_rate]);
    }
    out
}

#[test]
fn mirrored_inputs_give_a_mirrored_trajectory() {
    let left = history_of(1.0);
    let right = history_of(-1.0);
    let y_max = left.iter().map(|h| h[1].abs()).fold(0.0, f64::max);
    assert!(y_max > 0.5, "the car should have turned (y max {y_max})");
    for (a, b) in left.iter().zip(&right) {
        assert!((a[0] - b[0]).abs() <= 1e-9 * a[0].abs().max(1.0), "x {} vs {}", a[0], b[0]);
        assert!((a[1] + b[1]).abs() <= 1e-9 * y_max, "y {} vs {}", a[1], b[1]);
        assert!((a[2] + b[2]).abs() <= 1e-9, "yaw {} vs {}", a[2], b[2]);
    }
}

#[test]
fn two_runs_with_the_same_inputs_are_bit_identical() {
    let hash = |h: &[[f64; 4]]| {
        let mut x: u64 = 0xcbf2_9ce4_8422_2325;
        for row in h {
            for v in row {
                for b in v.to_bits().to_le_bytes() {
                    x ^= b as u64;
                    x = x.wrapping_mul(0x100_0000_01b3);
                }
            }
        }
        x
    };
    assert_eq!(hash(&history_of(1.0)), hash(&history_of(1.0)));
}

fn itire(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_itire")).args(args).output().expect("itire runs")
}

/// Writes a variant of the built-in vehicle file next to copies of its tires.
fn bad_vehicle(name: &str, edit: impl Fn(&str) -> String) -> std::path::PathBuf {
    let src = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles"));
    let dir = std::env::temp_dir().join(format!("itire-veh-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["f3_front.tir", "f3_rear.tir"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(src.join("f3.toml")).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, edit(&text)).unwrap();
    path
}

#[test]
fn bad_vehicle_files_name_file_line_and_field() {
    type Edit = Box<dyn Fn(&str) -> String>;
    let cases: [(&str, Edit, &str); 4] = [
        ("unknown", Box::new(|t: &str| t.replace("mass_kg = 565.0", "mass_kgs = 565.0")), "mass_kgs"),
        ("preset", Box::new(|t: &str| t.replace("{ seed-daq =", "{ seed-dac =")), "seed-dac"),
        ("missing", Box::new(|t: &str| t.replace("cg_height_m = 0.30", "")), "cg_height_m"),
        ("range", Box::new(|t: &str| t.replace("mass_kg = 565.0", "mass_kg = -5.0")), "mass_kg"),
    ];
    for (name, edit, field) in cases {
        let path = bad_vehicle(name, edit);
        let err = VehicleFile::load(&path).expect_err(name);
        assert!(err.file.ends_with(format!("{name}.toml")), "{name}: {err}");
        let msg = err.to_string();
        assert!(msg.contains(field), "{name}: {msg}");
        if name != "missing" {
            assert!(err.line.is_some(), "{name}: no line in {msg}");
        }
        let out = itire(&["run", "lc", "--vehicle", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(field), "{name}");
    }
}

#[test]
fn a_missing_tire_file_names_the_vehicle_file_and_field() {
    for (field, from, to) in [
        ("front_file", "front_file = \"f3_front.tir\"", "front_file = \"nope_front.tir\""),
        ("rear_file", "rear_file = \"f3_rear.tir\"", "rear_file = \"tires\""), // a folder
    ] {
        let path = bad_vehicle(field, |t| {
            assert!(t.contains(from), "{from}");
            t.replace(from, to)
        });
        std::fs::create_dir_all(path.parent().unwrap().join("tires")).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let line = text.lines().position(|l| l.starts_with(field)).unwrap() + 1;
        let missing = path.parent().unwrap().join(to.split('"').nth(1).unwrap());
        let err = VehicleFile::load(&path).expect_err(field);
        assert_eq!(
            (err.file.as_path(), err.line, err.field.as_deref()),
            (path.as_path(), Some(line), Some(field))
        );
        assert!(err.message.contains(missing.to_str().unwrap()), "{err}");
        let out = itire(&["run", "lc", "--vehicle", path.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        let at = format!("{}:{line}: field `{field}`", path.display());
        assert!(stderr.contains(&at) && stderr.contains(missing.to_str().unwrap()), "{stderr}");
    }
}

#[test]
fn a_blow_up_stops_the_run_with_exit_code_3() {
    // A car with almost no roll stiffness and a huge CG height rolls over
    // (no estimator: it does not take part).
    let path = bad_vehicle("rollover", |t| {
        t[..t.find("[estimator]").unwrap()]
            .replace("cg_height_m = 0.30", "cg_height_m = 1.95")
            .replace("anti_roll_front_npm = 40800.0", "anti_roll_front_npm = 0.0")
            .replace("anti_roll_rear_npm = 6400.0", "anti_roll_rear_npm = 0.0")
            .replace("ride_rate_front_npm = 54600.0", "ride_rate_front_npm = 1500.0")
            .replace("ride_rate_rear_npm = 97000.0", "ride_rate_rear_npm = 1500.0")
    });
    let out = itire(&["run", "swd", "--vehicle", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("simulation stopped at t ="), "{err}");
    assert!(err.contains("swd at 80 km/h, seed 1"), "the error does not name the run: {err}");
}

/// A vehicle without an `[estimator]` section runs without estimates and says
/// so; one whose estimator folder is missing (a typo, a folder not yet
/// calibrated) is refused naming the field and its line; one with only one
/// axle's estimator is refused naming the other.
#[test]
fn a_missing_estimator_is_refused_and_none_is_reported() {
    let path = bad_vehicle("no-estimator", |t| t.to_string());
    let run =
        |p: &Path| itire(&["run", "lc", "--speed-kmh", "30", "--json", "--vehicle", p.to_str().unwrap()]);
    let out = run(&path);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let line =
        std::fs::read_to_string(&path).unwrap().lines().position(|l| l.starts_with("dir =")).unwrap() + 1;
    assert!(err.contains(&format!("no-estimator.toml:{line}: field `estimator.dir`")), "{err}");
    assert!(err.contains("f3/estimator") && err.contains("no estimator in"), "{err}");

    let none = bad_vehicle("no-estimator-section", |t| t[..t.find("[estimator]").unwrap()].to_string());
    let out = run(&none);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning:") && err.contains("has no [estimator] section"), "{err}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["estimator"], serde_json::json!(false));

    copy_builtin_estimator(&path, "front");
    let out = run(&path);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("f3/estimator/rear/manifest.json") && err.contains("missing"), "{err}");
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    std::fs::remove_dir_all(none.parent().unwrap()).unwrap();
}

/// Copies one axle's built-in estimator beside the vehicle file at `vehicle`.
fn copy_builtin_estimator(vehicle: &Path, axle: &str) {
    let builtin = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/f3/estimator")).join(axle);
    let dir = vehicle.parent().unwrap().join("f3/estimator").join(axle);
    std::fs::create_dir_all(&dir).unwrap();
    for f in std::fs::read_dir(builtin).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
    }
}

/// A sensor sampled too slowly for the extractor gives no estimate: the run
/// says so for each wheel instead of printing NaN errors alone.
#[test]
fn a_sensor_too_slow_for_the_extractor_is_reported() {
    let path = bad_vehicle("slow-sensor", |t| format!("{t}\n[sensor.daq]\nsample_rate_hz = 100.0\n"));
    for axle in ["front", "rear"] {
        copy_builtin_estimator(&path, axle);
    }
    let out = itire(&["run", "lc", "--speed-kmh", "30", "--vehicle", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for w in ["L1", "R1", "L2", "R2"] {
        assert!(err.contains(&format!("warning: {w}: no estimate from")), "{w}: {err}");
    }
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}
