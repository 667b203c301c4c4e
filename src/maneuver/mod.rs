//! Maneuvers: courses (ISO 3888-1, ISO 3888-2, single lane change), the FMVSS
//! 126 sine-with-dwell program with its slowly-increasing-steer step, the
//! driver, and the verdicts (cones hit, FMVSS 126 criteria).
//!
//! The co-simulation master builds a [`ManeuverRun`] from a [`ManeuverSpec`],
//! places the car at [`ManeuverRun::initial_state`], then calls
//! [`ManeuverRun::step`] once per communication step until
//! [`ManeuverRun::finished`], and reads [`ManeuverRun::verdict`].

pub mod braking;
pub mod course;
pub mod driver;
pub mod filter;
pub mod gate;
pub mod smooth;
pub mod spec;
pub mod swd;
pub mod verdict;

use std::path::Path;

pub use braking::BrakingVerdict;
pub use course::{Cone, ConeCheck, ConeHit, Course, RefPath};
pub use driver::{DriverParams, PathDriver, SpeedController, SpeedParams};
pub use gate::Gate;
pub use spec::{Kind, ManeuverSpec};
pub use swd::{SisRun, SwdProgram, SwdRecord, SwdSetup, SwdVerdict, evaluate_swd};
pub use verdict::{CourseVerdict, GateVerdict, Verdict};

use crate::error::{InputError, num};
use spec::{AmplitudeRule, SpeedMode};

/// What the driver / maneuver sees of the car each step (world frame: x
/// forward along the course, y left, z up).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CarObservation {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    /// Body forward speed.
    pub vx: f64,
    pub vy: f64,
    pub yaw_rate: f64,
    /// Body-frame accelerations.
    pub ax: f64,
    pub ay: f64,
    /// Current steering-wheel angle \[rad].
    pub steer_sw: f64,
    /// World x, y of the tire contact patches L1, R1, L2, R2.
    pub contact_points: [[f64; 2]; 4],
    /// Each wheel's circumferential speed ω·r_e and its centre's speed along
    /// its heading [m/s] (the braking verdict's lock check).
    pub wheel_speed: [f64; 4],
    pub wheel_ground_speed: [f64; 4],
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriverCommand {
    /// Steering-wheel angle \[rad].
    pub steer_sw: f64,
    /// 0..1
    pub throttle: f64,
    /// 0..1
    pub brake: f64,
}

/// What the maneuver needs of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleInfo {
    pub width: f64,
    pub wheelbase: f64,
    pub track_front: f64,
    pub track_rear: f64,
    pub tire_width: f64,
    pub steering_ratio: f64,
    pub max_steer_sw: f64,
    pub mass: f64,
}

impl VehicleInfo {
    fn validate(&self) -> Result<(), InputError> {
        let checks = [
            ("width", self.width, 0.3, 5.0),
            ("wheelbase", self.wheelbase, 0.5, 10.0),
            ("track_front", self.track_front, 0.2, 5.0),
            ("track_rear", self.track_rear, 0.2, 5.0),
            ("tire_width", self.tire_width, 0.0, 1.0),
            ("steering_ratio", self.steering_ratio, 0.5, 50.0),
            ("max_steer_sw", self.max_steer_sw, 0.01, 20.0),
            ("mass", self.mass, 1.0, 1.0e5),
        ];
        for (name, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(InputError::new("<vehicle>", format!("{} is out of range [{lo}, {hi}]", num(v)))
                    .field(name));
            }
        }
        Ok(())
    }

    /// Half the span of the outer contact-patch edges (the width that must
    /// fit between the cones).
    pub fn half_span(&self) -> f64 {
        0.5 * self.track_front.max(self.track_rear) + 0.5 * self.tire_width
    }

    /// The gap between the inner edges of the left and right tires.
    pub fn wheel_gap(&self) -> f64 {
        self.track_front.min(self.track_rear) - self.tire_width
    }
}

/// Refuses a lane narrower than the gap between the car's wheels: no wheel
/// fits in it, the car can only straddle it, and the cone check (it follows
/// the contact patches) does not see cones passing between the wheels, so
/// such a course would pass with no cone hit.
fn check_lanes_fit(
    spec: &ManeuverSpec,
    c: &spec::CourseFile,
    course: &Course,
    vehicle: &VehicleInfo,
) -> Result<(), InputError> {
    let gap = vehicle.wheel_gap();
    let Some((i, g)) = course.gates.iter().enumerate().find(|(_, g)| g.width() < gap) else {
        return Ok(());
    };
    // The lane-change lanes have their own width factor when the file gives one.
    let field = match (spec.kind(), i) {
        (Kind::LaneChange, 0) if c.entry_width_k.is_some() => "entry_width_k",
        (Kind::LaneChange, 1) if c.exit_width_k.is_some() => "exit_width_k",
        _ => "width_factor",
    };
    Err(spec.field_err(
        "course",
        field,
        format!(
            "makes lane `{}` {:.3} m wide, narrower than the {gap:.3} m between the car's wheels \
             (no wheel fits in it and the cone check would miss cones passing between them): \
             expected a lane at least {gap:.3} m wide",
            g.name,
            g.width()
        ),
    ))
}

#[derive(Debug, Clone)]
struct CourseRun {
    course: Course,
    driver: PathDriver,
    speed_ctl: SpeedController,
    mode: SpeedMode,
    check: ConeCheck,
    time_limit: f64,
    timed_out: bool,
    entry_speed: Option<f64>,
    exit_speed: Option<f64>,
    max_ay: f64,
    max_steer: f64,
}

#[derive(Debug, Clone)]
struct SwdRun {
    program: SwdProgram,
    lead_in: f64,
    tail: f64,
    driver: PathDriver,
    speed_ctl: SpeedController,
    path: Option<RefPath>,
    trim: (f64, usize),
    setup: SwdSetup,
    record: SwdRecord,
}

#[derive(Debug, Clone)]
enum Inner {
    Course(Box<CourseRun>),
    Swd(Box<SwdRun>),
    Braking(Box<braking::BrakingRun>),
}

/// One run of a maneuver at a speed.
#[derive(Debug, Clone)]
pub struct ManeuverRun {
    name: String,
    kind: Kind,
    speed: f64,
    speed_kmh: f64,
    t0: Option<f64>,
    t_last: f64,
    finished: bool,
    /// Stopped on a non-finite observation: never a pass.
    aborted: bool,
    notes: Vec<String>,
    last_cmd: DriverCommand,
    inner: Inner,
}

impl ManeuverRun {
    pub fn new(
        spec: &ManeuverSpec,
        speed_kmh: f64,
        vehicle: &VehicleInfo,
        swd_amplitude_sw: Option<f64>,
    ) -> Result<ManeuverRun, InputError> {
        if !(speed_kmh.is_finite() && spec::SPEED_RANGE_KMH.contains(&speed_kmh)) {
            let (lo, hi) = (spec::SPEED_RANGE_KMH.start(), spec::SPEED_RANGE_KMH.end());
            return Err(InputError::new(
                &spec.path,
                format!("speed {} km/h is out of range [{lo}, {hi}]", num(speed_kmh)),
            )
            .field("speed_kmh"));
        }
        vehicle.validate()?;
        let speed = speed_kmh / 3.6;
        let driver = PathDriver::new(
            DriverParams::from_file(&spec.driver),
            vehicle.wheelbase,
            vehicle.steering_ratio,
            vehicle.max_steer_sw,
        );
        let speed_ctl = SpeedController::new(SpeedParams::from_file(&spec.speed));
        let mut notes = Vec::new();
        let geometry = (
            vehicle.wheelbase,
            vehicle.steering_ratio,
            spec.driver.understeer_gradient_deg_per_g.to_radians() / 9.81,
        );
        let inner = match (spec.kind(), &spec.course, &spec.swd) {
            (Kind::Braking, _, _) if spec.braking.is_some() => {
                let b = spec.braking.as_ref().expect("checked");
                Inner::Braking(Box::new(braking::BrakingRun::new(b, driver, speed_ctl, speed, geometry)))
            }
            (Kind::SineWithDwell, _, Some(w)) => {
                let a = match swd_amplitude_sw {
                    Some(a) => Some(a.abs()),
                    None => w.a_deg.map(f64::to_radians),
                };
                if let Some(a) = a
                    && !(a.is_finite() && a > 0.0)
                {
                    return Err(InputError::new(&spec.path, format!("A = {a} rad must be positive"))
                        .field("swd.a_deg"));
                }
                let need_a = |a: Option<f64>| {
                    a.ok_or_else(|| {
                        InputError::new(
                            &spec.path,
                            "the amplitude rule needs A: run the slowly increasing steer first or set a_deg",
                        )
                        .field("swd.a_deg")
                    })
                };
                let (amplitude, rule) = match w.amplitude_rule {
                    AmplitudeRule::Multiple => {
                        (need_a(a)? * w.amplitude_multiple, format!("{} x A", w.amplitude_multiple))
                    }
                    AmplitudeRule::FmvssFinal => (
                        swd::fmvss_final_amplitude(need_a(a)?),
                        "FMVSS 126 S7.6.4: max(6.5 A, 270 deg), 300 deg if 6.5 A > 300 deg".to_string(),
                    ),
                    AmplitudeRule::Fixed => {
                        let deg = w.amplitude_deg.unwrap_or(0.0);
                        (deg.to_radians(), format!("fixed {deg} deg"))
                    }
                };
                // One check for every rule: a multiple of A is known only here.
                let deg = amplitude.to_degrees();
                if deg <= swd::BOS_THRESHOLD_DEG {
                    let field = match w.amplitude_rule {
                        AmplitudeRule::Multiple => "amplitude_multiple",
                        _ => "amplitude_deg",
                    };
                    let why = format!(
                        "the amplitude {}° is not above the {}° at which the steer starts (BOS): the FMVSS 126 \
                         criteria are measured from there ({rule})",
                        num((deg * 100.0).round() / 100.0),
                        swd::BOS_THRESHOLD_DEG
                    );
                    return Err(spec.field_err("swd", field, why));
                }
                let clamped = amplitude > vehicle.max_steer_sw;
                if clamped {
                    notes.push(format!(
                        "amplitude {:.1} deg limited to the vehicle's max steering-wheel angle {:.1} deg",
                        amplitude.to_degrees(),
                        vehicle.max_steer_sw.to_degrees()
                    ));
                }
                let amplitude = amplitude.min(vehicle.max_steer_sw);
                let program = SwdProgram::new(w.direction.sign() * amplitude, w.frequency_hz, w.dwell_s);
                let setup = SwdSetup { direction: w.direction, amplitude, a, rule, speed_kmh, clamped };
                Inner::Swd(Box::new(SwdRun {
                    program,
                    lead_in: w.lead_in_s,
                    tail: w.tail_s,
                    driver,
                    speed_ctl,
                    path: None,
                    trim: (0.0, 0),
                    setup,
                    record: SwdRecord::default(),
                }))
            }
            (kind, Some(c), _) if kind != Kind::SineWithDwell => {
                // Axles checked 0.6 L either side of the CG (covers any split up to 60/40).
                let reach = 0.6 * vehicle.wheelbase;
                let course = Course::build(kind, c, vehicle.width, vehicle.half_span(), reach, speed);
                check_lanes_fit(spec, c, &course, vehicle)?;
                let check = ConeCheck::new(&course, vehicle.tire_width);
                let time_limit = 2.0 * course.x_end / speed + 10.0;
                Inner::Course(Box::new(CourseRun {
                    course,
                    driver,
                    speed_ctl,
                    mode: spec.speed.mode,
                    check,
                    time_limit,
                    timed_out: false,
                    entry_speed: None,
                    exit_speed: None,
                    max_ay: 0.0,
                    max_steer: 0.0,
                }))
            }
            _ => {
                return Err(InputError::new(&spec.path, "maneuver file is incomplete").field("maneuver.kind"));
            }
        };
        Ok(ManeuverRun {
            name: spec.name().to_string(),
            kind: spec.kind(),
            speed,
            speed_kmh,
            t0: None,
            t_last: 0.0,
            finished: false,
            aborted: false,
            notes,
            last_cmd: DriverCommand::default(),
            inner,
        })
    }

    /// (x, y, yaw, speed m/s) where the car starts, at entry speed.
    pub fn initial_state(&self) -> (f64, f64, f64, f64) {
        match &self.inner {
            Inner::Course(r) => {
                let (y, d1, _) = r.course.path.eval(0.0);
                (0.0, y, d1.atan(), self.speed)
            }
            Inner::Swd(_) | Inner::Braking(_) => (0.0, 0.0, 0.0, self.speed),
        }
    }

    /// The command for the next step, from the current observation.
    pub fn step(&mut self, obs: &CarObservation, dt: f64) -> DriverCommand {
        if self.finished {
            return DriverCommand { steer_sw: self.last_cmd.steer_sw, throttle: 0.0, brake: 0.0 };
        }
        let finite =
            [obs.t, obs.x, obs.y, obs.yaw, obs.vx, obs.vy, obs.yaw_rate, obs.ax, obs.ay, obs.steer_sw]
                .iter()
                .chain(obs.contact_points.iter().flatten())
                .all(|v| v.is_finite());
        if !finite || dt.is_nan() || dt <= 0.0 {
            self.finished = true;
            self.aborted = true;
            self.notes
                .push(format!("run stopped at t = {:.3} s: non-finite observation or step", self.t_last));
            return DriverCommand { steer_sw: self.last_cmd.steer_sw, throttle: 0.0, brake: 0.0 };
        }
        let t0 = *self.t0.get_or_insert(obs.t);
        let t = obs.t - t0;
        self.t_last = t;
        let cmd = match &mut self.inner {
            Inner::Course(r) => {
                let r = r.as_mut();
                r.check.update(&r.course, t, &obs.contact_points);
                let first = &r.course.gates[0];
                let last = &r.course.gates[r.course.gates.len() - 1];
                if r.entry_speed.is_none() && obs.x >= first.x_start {
                    r.entry_speed = Some(obs.vx);
                }
                if r.exit_speed.is_none() && obs.x >= last.x_end {
                    r.exit_speed = Some(obs.vx);
                }
                r.max_ay = r.max_ay.max(obs.ay.abs());
                r.max_steer = r.max_steer.max(obs.steer_sw.abs());
                let steer_sw = r.driver.steer(obs, &r.course.path, dt);
                let coast = r.mode == SpeedMode::Coast && obs.x >= first.x_start;
                let (throttle, brake) =
                    if coast { (0.0, 0.0) } else { r.speed_ctl.command(self.speed, obs.vx, dt) };
                if obs.x >= r.course.x_end {
                    self.finished = true;
                } else if t > r.time_limit {
                    self.finished = true;
                    r.timed_out = true;
                }
                DriverCommand { steer_sw, throttle, brake }
            }
            Inner::Swd(r) => {
                let r = r.as_mut();
                if r.record.t.is_empty() {
                    r.record.dt = dt;
                    r.record.t_start = r.lead_in;
                }
                r.record.push(t, obs);
                let cmd = if t + dt < r.lead_in {
                    // Straight ahead at the entry speed; the trim is the mean
                    // steer of the last 0.5 s, kept under the program.
                    let path = r.path.get_or_insert_with(|| RefPath::straight(obs.y));
                    let sw = r.driver.steer(obs, path, dt);
                    if t + dt >= r.lead_in - 0.5 {
                        r.trim.0 += sw;
                        r.trim.1 += 1;
                    }
                    let (throttle, brake) = r.speed_ctl.command(self.speed, obs.vx, dt);
                    DriverCommand { steer_sw: sw, throttle, brake }
                } else {
                    // Coasting from the start of steer (S7.6.1).
                    let trim = if r.trim.1 > 0 { r.trim.0 / r.trim.1 as f64 } else { 0.0 };
                    let sw = trim + r.program.angle(t + dt - r.lead_in);
                    DriverCommand { steer_sw: sw, throttle: 0.0, brake: 0.0 }
                };
                r.record.steer_cmd.push(cmd.steer_sw);
                if t >= r.lead_in + r.program.completion() + r.tail {
                    self.finished = true;
                }
                cmd
            }
            Inner::Braking(r) => {
                let (cmd, done) = r.step(t, obs, dt, self.speed);
                if done {
                    self.finished = true;
                }
                cmd
            }
        };
        self.last_cmd = cmd;
        cmd
    }

    /// End of the course, or of the sine-with-dwell evaluation window.
    pub fn finished(&self) -> bool {
        self.finished
    }

    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// Cones and reference path, for plotting / Rerun (None for SWD).
    pub fn course(&self) -> Option<&Course> {
        match &self.inner {
            Inner::Course(r) => Some(&r.course),
            Inner::Swd(_) | Inner::Braking(_) => None,
        }
    }

    /// Braking maneuvers: where the brake comes on along the course \[m].
    pub fn brake_at(&self) -> Option<f64> {
        match &self.inner {
            Inner::Braking(r) => Some(r.brake_at()),
            _ => None,
        }
    }

    /// The sine-with-dwell program and recording (None for courses).
    pub fn swd_program(&self) -> Option<&SwdProgram> {
        match &self.inner {
            Inner::Swd(r) => Some(&r.program),
            _ => None,
        }
    }
    pub fn swd_record(&self) -> Option<&SwdRecord> {
        match &self.inner {
            Inner::Swd(r) => Some(&r.record),
            _ => None,
        }
    }

    pub fn verdict(&self) -> Verdict {
        let mut v = self.verdict_inner();
        v.passed &= !self.aborted;
        v
    }

    fn verdict_inner(&self) -> Verdict {
        match &self.inner {
            Inner::Course(r) => verdict::course_verdict(
                &self.name,
                self.kind,
                self.speed_kmh,
                self.finished,
                &self.notes,
                verdict::CourseStats {
                    course: &r.course,
                    check: &r.check,
                    timed_out: r.timed_out,
                    entry_speed: r.entry_speed,
                    exit_speed: r.exit_speed,
                    max_ay: r.max_ay,
                    max_steer: r.max_steer,
                    max_cg_error: r.driver.max_cg_error,
                    speed: self.speed,
                },
            ),
            Inner::Swd(r) => {
                let v = evaluate_swd(&r.record, &r.setup);
                Verdict {
                    maneuver: self.name.clone(),
                    kind: self.kind,
                    speed_kmh: self.speed_kmh,
                    finished: self.finished,
                    passed: self.finished && v.passed,
                    offset_convention: "n/a (no course)".to_string(),
                    course: None,
                    swd: Some(v),
                    braking: None,
                    notes: self.notes.clone(),
                }
            }
            Inner::Braking(r) => {
                let v = r.verdict();
                let mut notes = self.notes.clone();
                if r.timed_out {
                    notes.push(format!("the car did not stop within {:.0} s", r.time_limit));
                }
                Verdict {
                    maneuver: self.name.clone(),
                    kind: self.kind,
                    speed_kmh: self.speed_kmh,
                    finished: self.finished,
                    // Stopped, and no wheel locked longer than 0.1 s in a row.
                    passed: self.finished && v.stopped && v.longest_lock_s <= 0.1,
                    offset_convention: "n/a (no course)".to_string(),
                    course: None,
                    swd: None,
                    braking: Some(v),
                    notes,
                }
            }
        }
    }
}

/// Loads a maneuver file (same as [`ManeuverSpec::load`]).
pub fn load(path: &Path) -> Result<ManeuverSpec, InputError> {
    ManeuverSpec::load(path)
}
