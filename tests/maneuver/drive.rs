//! Closed-loop driving of the courses with a test car written here: a
//! nonlinear single-track model with saturating (Magic-Formula-shaped) axle
//! forces, μ = 1.5, F3-like mass and geometry. The real chassis is not used.

use std::path::Path;

use itire::maneuver::{
    CarObservation, DriverCommand, ManeuverRun, ManeuverSpec, SisRun, VehicleInfo, Verdict,
};

const G: f64 = 9.80665;

/// Nonlinear bicycle model. State: x, y, ψ, vx, vy, r (CG, world / body).
#[derive(Debug, Clone)]
struct Bicycle {
    m: f64,
    iz: f64,
    a: f64,
    b: f64,
    mu: f64,
    track_f: f64,
    track_r: f64,
    ratio: f64,
    steer_lag: f64,
    drive_max: f64,
    brake_max: f64,
    drag: f64,
    tire_b: f64,
    s: [f64; 6],
    sw: f64,
    ax: f64,
    ay: f64,
}

impl Bicycle {
    fn new(x: f64, y: f64, yaw: f64, v: f64) -> Self {
        Bicycle {
            m: 565.0,
            iz: 800.0,
            a: 1.68,
            b: 1.12,
            mu: 1.5,
            track_f: 1.585,
            track_r: 1.535,
            ratio: 10.0,
            steer_lag: 0.02,
            drive_max: 565.0 * 5.0,
            brake_max: 565.0 * 12.0,
            drag: 0.5 * 1.2 * 0.9,
            tire_b: 10.0,
            s: [x, y, yaw, v, 0.0, 0.0],
            sw: 0.0,
            ax: 0.0,
            ay: 0.0,
        }
    }

    fn info(&self) -> VehicleInfo {
        VehicleInfo {
            width: 1.845,
            wheelbase: self.a + self.b,
            track_front: self.track_f,
            track_rear: self.track_r,
            tire_width: 0.24,
            steering_ratio: self.ratio,
            max_steer_sw: 250f64.to_radians(),
            mass: self.m,
        }
    }

    /// Axle lateral force: MF shape, B = 10, C = 1.9 (peak near 6°).
    fn fy(&self, alpha: f64, fz: f64, scale: f64) -> f64 {
        -self.mu * fz * scale * (1.9 * (self.tire_b * alpha).atan()).sin()
    }

    /// Derivatives and (ax, ay) for state `s`, road-wheel angle `d`.
    fn deriv(&self, s: &[f64; 6], d: f64, cmd: &DriverCommand) -> ([f64; 6], f64, f64) {
        let [_, _, psi, vx, vy, r] = *s;
        let l = self.a + self.b;
        let (fzf, fzr) = (self.m * G * self.b / l, self.m * G * self.a / l);
        let vxs = vx.max(1.0);
        let af = (vy + self.a * r).atan2(vxs) - d;
        let ar = (vy - self.b * r).atan2(vxs);
        let brake = cmd.brake.clamp(0.0, 1.0) * self.brake_max;
        let fxf = -0.6 * brake;
        let mut fxr = cmd.throttle.clamp(0.0, 1.0) * self.drive_max - 0.4 * brake;
        fxr = fxr.clamp(-0.95 * self.mu * fzr, 0.95 * self.mu * fzr);
        let rear_scale = (1.0 - (fxr / (self.mu * fzr)).powi(2)).max(0.0).sqrt();
        let fyf = self.fy(af, fzf, 1.0);
        let fyr = self.fy(ar, fzr, rear_scale);
        let flong = fxr + fxf * d.cos() - fyf * d.sin() - self.drag * vx * vx.abs();
        let flat = fyf * d.cos() + fxf * d.sin() + fyr;
        let ds = [
            vx * psi.cos() - vy * psi.sin(),
            vx * psi.sin() + vy * psi.cos(),
            r,
            flong / self.m + vy * r,
            flat / self.m - vx * r,
            (self.a * (fyf * d.cos() + fxf * d.sin()) - self.b * fyr) / self.iz,
        ];
        (ds, flong / self.m, flat / self.m)
    }

    fn step(&mut self, cmd: &DriverCommand, dt: f64) {
        self.sw += (cmd.steer_sw - self.sw) * (1.0 - (-dt / self.steer_lag).exp());
        let d = self.sw / self.ratio;
        let add =
            |s: &[f64; 6], k: &[f64; 6], h: f64| -> [f64; 6] { std::array::from_fn(|i| s[i] + h * k[i]) };
        let (k1, ax, ay) = self.deriv(&self.s, d, cmd);
        let (k2, _, _) = self.deriv(&add(&self.s, &k1, dt / 2.0), d, cmd);
        let (k3, _, _) = self.deriv(&add(&self.s, &k2, dt / 2.0), d, cmd);
        let (k4, _, _) = self.deriv(&add(&self.s, &k3, dt), d, cmd);
        self.s = std::array::from_fn(|i| self.s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        self.ax = ax;
        self.ay = ay;
    }

    fn observe(&self, t: f64) -> CarObservation {
        let [x, y, psi, vx, vy, r] = self.s;
        let (c, s) = (psi.cos(), psi.sin());
        let p = |lx: f64, ly: f64| [x + lx * c - ly * s, y + lx * s + ly * c];
        CarObservation {
            t,
            x,
            y,
            yaw: psi,
            vx,
            vy,
            yaw_rate: r,
            ax: self.ax,
            ay: self.ay,
            steer_sw: self.sw,
            contact_points: [
                p(self.a, self.track_f / 2.0),
                p(self.a, -self.track_f / 2.0),
                p(-self.b, self.track_r / 2.0),
                p(-self.b, -self.track_r / 2.0),
            ],
            ..Default::default()
        }
    }
}

fn drive(spec: &ManeuverSpec, speed_kmh: f64) -> Verdict {
    drive_with(spec, speed_kmh, |_| {})
}

/// Drives `spec` with the test car, modified by `tweak` (model mismatch).
fn drive_with(spec: &ManeuverSpec, speed_kmh: f64, tweak: impl Fn(&mut Bicycle)) -> Verdict {
    let info = Bicycle::new(0.0, 0.0, 0.0, 0.0).info();
    let mut run = ManeuverRun::new(spec, speed_kmh, &info, None).expect("run");
    let (x, y, yaw, v) = run.initial_state();
    let mut car = Bicycle::new(x, y, yaw, v);
    tweak(&mut car);
    let dt = 1e-3;
    let mut t = 0.0;
    let mut n = 0;
    while !run.finished() && n < 200_000 {
        let cmd = run.step(&car.observe(t), dt);
        car.step(&cmd, dt);
        t += dt;
        n += 1;
    }
    let v = run.verdict();
    let c = v.course.as_ref().unwrap();
    eprintln!(
        "{} @ {speed_kmh} km/h: cones {}/{} margins {:?} max ay {:.2} g (path {:.2} g) steer {:.1}° cg err {:.3} m entry {:?} exit {:?}",
        v.maneuver,
        c.cones_hit,
        c.cones_total,
        c.gates.iter().map(|g| g.min_margin_m.map(|m| (m * 1000.0).round() / 1000.0)).collect::<Vec<_>>(),
        c.max_abs_ay_g,
        c.peak_path_ay_g,
        c.max_abs_steer_sw_deg,
        c.max_cg_path_error_m,
        c.entry_speed_kmh.map(|v| v.round()),
        c.exit_speed_kmh.map(|v| v.round()),
    );
    v
}

fn spec(name: &str) -> ManeuverSpec {
    ManeuverSpec::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("maneuvers").join(name)).expect("spec")
}

fn assert_clean(v: &Verdict) {
    let c = v.course.as_ref().unwrap();
    assert!(v.finished && !c.timed_out, "{} did not finish", v.maneuver);
    assert_eq!(c.cones_hit, 0, "{} @ {}: hits {:?}", v.maneuver, v.speed_kmh, c.hits);
    assert!(v.passed);
    // Every gate was driven through, with room to spare.
    for g in &c.gates {
        assert!(g.min_margin_m.is_some_and(|m| m > 0.0), "{}: {:?}", v.maneuver, g);
    }
}

#[test]
fn dlc_zero_cones_at_30_50_80() {
    let s = spec("dlc.toml");
    for kmh in [30.0, 50.0, 80.0] {
        let v = drive(&s, kmh);
        assert_clean(&v);
        let c = v.course.as_ref().unwrap();
        // Speed held within 3 km/h at the gates.
        assert!((c.entry_speed_kmh.unwrap() - kmh).abs() < 3.0, "{:?}", c.entry_speed_kmh);
        assert!((c.exit_speed_kmh.unwrap() - kmh).abs() < 3.0, "{:?}", c.exit_speed_kmh);
        assert!(v.offset_convention.starts_with("right-boundaries"));
    }
}

#[test]
fn lc_zero_cones_at_30_50_80() {
    let s = spec("lc.toml");
    for kmh in [30.0, 50.0, 80.0] {
        let v = drive(&s, kmh);
        assert_clean(&v);
        // The centre line asks for the target 0.4 g, and the car delivers about that.
        let c = v.course.as_ref().unwrap();
        // (3 % less at 30 km/h, where the steep slope lowers the curvature for the same y''.)
        assert!(c.peak_path_ay_g > 0.37 && c.peak_path_ay_g < 0.401, "{}", c.peak_path_ay_g);
        assert!(c.max_abs_ay_g > 0.3 && c.max_abs_ay_g < 0.55, "{}", c.max_abs_ay_g);
    }
}

#[test]
fn iso3888_2_zero_cones_at_50() {
    let v = drive(&spec("iso3888-2.toml"), 50.0);
    assert_clean(&v);
    // Coasting from section 1: the car is slower at the exit than at the entry.
    let c = v.course.as_ref().unwrap();
    assert!(c.exit_speed_kmh.unwrap() < c.entry_speed_kmh.unwrap());
}

#[test]
fn too_narrow_course_hits_cones() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("maneuvers").join("dlc.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace("width_factor = 1.0", "width_factor = 0.75");
    let s = ManeuverSpec::parse(Path::new("dlc-narrow.toml"), &text).unwrap();
    // Lane 1 is now 1.71 m, narrower than the 1.825 m wheel span.
    let v = drive(&s, 50.0);
    let c = v.course.as_ref().unwrap();
    assert!(c.lane_widths_m[0] < 1.825);
    assert!(c.path.contains("infeasible"), "{}", c.path);
    assert!(c.cones_hit > 0);
    assert!(!v.passed);
    assert_eq!(c.cones_hit, c.gates.iter().map(|g| g.cones_hit).sum::<usize>());
    // Each cone counts once even though the car rubs along the line.
    let mut ids: Vec<usize> = c.hits.iter().map(|h| h.cone).collect();
    ids.dedup();
    assert_eq!(ids.len(), c.hits.len());
}

#[test]
fn chrono_convention_is_harder_than_default() {
    // Same car, same driver: the 4.73 m Chrono shift asks for more a_y.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("maneuvers").join("dlc.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("offset_convention = \"right-boundaries\"", "offset_convention = \"chrono\"");
    let chrono = ManeuverSpec::parse(Path::new("dlc-chrono.toml"), &text).unwrap();
    let a = drive(&spec("dlc.toml"), 50.0);
    let b = drive(&chrono, 50.0);
    assert!(b.offset_convention.starts_with("chrono"));
    let (ca, cb) = (a.course.unwrap(), b.course.unwrap());
    assert!((cb.centre_shift_m - 4.732).abs() < 1e-3);
    assert!(cb.peak_path_ay_g > 1.2 * ca.peak_path_ay_g);
}

#[test]
fn deterministic() {
    let s = spec("dlc.toml");
    let a = serde_json::to_string(&drive(&s, 80.0)).unwrap();
    let b = serde_json::to_string(&drive(&s, 80.0)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn driver_tolerates_a_different_car() {
    // Softer, slower-steering, lower-grip car than the one the defaults were
    // tuned on: the driver still clears the courses.
    let sluggish = |c: &mut Bicycle| {
        c.steer_lag = 0.06;
        c.iz = 950.0;
        c.tire_b = 7.0;
        c.mu = 1.3;
    };
    for (file, kmh) in [("dlc.toml", 80.0), ("lc.toml", 80.0), ("iso3888-2.toml", 50.0), ("dlc.toml", 30.0)] {
        let v = drive_with(&spec(file), kmh, sluggish);
        assert_clean(&v);
    }
}

/// The master's SWD flow on the test car: SIS both ways, mean |A|, then the
/// sine with dwell at 6.5 A, coasting from 80 km/h.
#[test]
fn sis_then_swd_closed_loop() {
    let info = Bicycle::new(0.0, 0.0, 0.0, 0.0).info();
    let dt = 1e-3;
    let mut a_sum = 0.0;
    for dir in [1.0, -1.0] {
        let mut sis = SisRun::new(&info, 80.0, dir);
        let (x, y, yaw, v) = sis.initial_state();
        let mut car = Bicycle::new(x, y, yaw, v);
        let mut t = 0.0;
        while !sis.finished() && t < 60.0 {
            let cmd = sis.step(&car.observe(t), dt);
            car.step(&cmd, dt);
            t += dt;
        }
        let a = sis.amplitude().expect("A");
        a_sum += a;
        // Near-neutral test car: A ≈ ratio · L · a_y / v² at 0.3 g (+ tire nonlinearity).
        let kin = 10.0 * 2.8 * 0.3 * G / (80.0f64 / 3.6).powi(2);
        assert!(
            a > kin && a < 1.15 * kin,
            "A = {:.2}° vs kinematic {:.2}°",
            a.to_degrees(),
            kin.to_degrees()
        );
    }
    let a = a_sum / 2.0;
    let spec = ManeuverSpec::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("maneuvers/swd.toml")).unwrap();
    let mut run = ManeuverRun::new(&spec, 80.0, &info, Some(a)).unwrap();
    let (x, y, yaw, v) = run.initial_state();
    let mut car = Bicycle::new(x, y, yaw, v);
    let mut t = 0.0;
    while !run.finished() && t < 30.0 {
        let cmd = run.step(&car.observe(t), dt);
        if t > 2.0 {
            assert_eq!(cmd.throttle, 0.0, "coasting from the start of steer");
        }
        car.step(&cmd, dt);
        t += dt;
    }
    let verdict = run.verdict();
    let s = verdict.swd.as_ref().unwrap();
    eprintln!("{}", serde_json::to_string_pretty(s).unwrap());
    assert!(s.error.is_none(), "{:?}", s.error);
    assert!((s.amplitude_over_a.unwrap() - 6.5).abs() < 1e-9);
    assert!((s.speed_at_bos_kmh.unwrap() - 80.0).abs() < 1.0);
    // The stable test car settles: both yaw ratios well under the limits.
    assert!(s.pass_1_00.unwrap() && s.pass_1_75.unwrap());
    // The S7.11 displacement (body a_y integrated twice) and the position
    // across the BOS heading agree to a few per cent (they differ by the yaw
    // and sideslip the car builds up in 1.07 s).
    let (d, dp) = (s.lateral_displacement_m.unwrap(), s.lateral_displacement_from_position_m.unwrap());
    assert!((d - dp).abs() < 0.06 * dp, "{d} vs {dp}");
    assert!(s.pass_responsiveness == Some(d >= 1.83));
    assert_eq!(verdict.passed, s.passed);
}
