//! Braking maneuvers: straight-line braking (the driver holds the lane) and
//! braking in a turn (ISO 7975: a constant radius at the entry speed, then
//! the brake with the steering wheel held where it was).
//!
//! The car runs at the entry speed until it has travelled `brake_at_m`, then
//! the pedal rises to `pedal` in `pedal_rise_s` and stays until the car is
//! slower than `stop_kmh`. The verdict ([`BrakingVerdict`]) measures from the
//! brake's onset: stopping distance, mean deceleration, time with any wheel
//! locked and the longest lock of one wheel, heading and lateral deviation
//! from the onset, peak yaw rate.

use serde::Serialize;

use super::spec::{BrakingFile, Side};
use super::{CarObservation, DriverCommand, PathDriver, RefPath, SpeedController};

/// A wheel counts as locked when its circumferential speed is under this
/// share of its centre's speed, the centre moving faster than [`LOCK_MIN_SPEED`].
pub const LOCK_SPEED_SHARE: f64 = 0.1;
pub const LOCK_MIN_SPEED: f64 = 2.0;

/// What a braking run ends with (units in the field names).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BrakingVerdict {
    /// The car stopped (below `stop_kmh`) before the time limit.
    pub stopped: bool,
    pub turn_radius_m: Option<f64>,
    pub brake_onset_s: Option<f64>,
    pub brake_speed_kmh: Option<f64>,
    /// Distance travelled from the brake's onset to the stop \[m].
    pub stopping_distance_m: f64,
    pub stopping_time_s: f64,
    /// Speed at onset over stopping time [m/s²] and in g.
    pub mean_decel_mps2: f64,
    pub mean_decel_g: f64,
    /// Time with any wheel locked \[s], and each wheel's.
    pub locked_s: f64,
    pub locked_s_per_wheel: [f64; 4],
    /// The longest time one wheel stayed locked in a row \[s].
    pub longest_lock_s: f64,
    /// Largest heading change from the onset \[deg] (in a turn: against the
    /// circle's tangent where the car is).
    pub heading_dev_deg: f64,
    /// Largest lateral move from the onset \[m] (in a turn: radial).
    pub lateral_dev_m: f64,
    /// Peak |yaw rate| during braking [deg/s] (in a turn it starts at the
    /// circle's steady-state yaw rate).
    pub peak_yaw_rate_dps: f64,
}

#[derive(Debug, Clone)]
pub(crate) struct BrakingRun {
    file: BrakingFile,
    driver: PathDriver,
    speed_ctl: SpeedController,
    path: RefPath,
    travelled: f64,
    onset: Option<Onset>,
    held_steer: Option<f64>,
    pub(crate) time_limit: f64,
    pub(crate) timed_out: bool,
    lock_run: [f64; 4],
    /// Wheelbase \[m], steering ratio, understeer gradient \[rad/(m/s²)].
    geometry: (f64, f64, f64),
    verdict: BrakingVerdict,
}

#[derive(Debug, Clone, Copy)]
struct Onset {
    t: f64,
    v: f64,
    travelled: f64,
    heading: f64,
    lateral: f64,
}

fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI
}

impl BrakingRun {
    pub(crate) fn new(
        file: &BrakingFile,
        driver: PathDriver,
        speed_ctl: SpeedController,
        speed: f64,
        geometry: (f64, f64, f64),
    ) -> Self {
        let time_limit = file.brake_at_m / speed.max(1.0) + 30.0;
        BrakingRun {
            file: file.clone(),
            driver,
            speed_ctl,
            path: RefPath::straight(0.0),
            travelled: 0.0,
            onset: None,
            held_steer: None,
            time_limit,
            timed_out: false,
            lock_run: [0.0; 4],
            geometry,
            verdict: BrakingVerdict {
                stopped: false,
                turn_radius_m: file.radius_m,
                brake_onset_s: None,
                brake_speed_kmh: None,
                stopping_distance_m: f64::NAN,
                stopping_time_s: f64::NAN,
                mean_decel_mps2: f64::NAN,
                mean_decel_g: f64::NAN,
                locked_s: 0.0,
                locked_s_per_wheel: [0.0; 4],
                longest_lock_s: 0.0,
                heading_dev_deg: 0.0,
                lateral_dev_m: 0.0,
                peak_yaw_rate_dps: 0.0,
            },
        }
    }

    /// The signed turn radius (left positive) and the circle's centre.
    fn circle(&self) -> Option<(f64, [f64; 2])> {
        self.file.radius_m.map(|r| {
            let r = if self.file.direction == Side::Left { r } else { -r };
            (r, [0.0, r])
        })
    }

    /// (heading, lateral) of the car against the course: the lane (y along
    /// x) or the circle (the tangent's heading, the radial offset).
    fn course_frame(&self, obs: &CarObservation) -> (f64, f64) {
        match self.circle() {
            None => (obs.yaw, obs.y),
            Some((r, c)) => {
                let (dx, dy) = (obs.x - c[0], obs.y - c[1]);
                let theta = dy.atan2(dx);
                let tangent = theta + r.signum() * 0.5 * std::f64::consts::PI;
                (wrap(obs.yaw - tangent), dx.hypot(dy) - r.abs())
            }
        }
    }

    /// Pure pursuit on the circle: the point `ld` ahead on it.
    fn circle_steer(&self, obs: &CarObservation, wheelbase: f64, ratio: f64, usg: f64) -> f64 {
        let (r, c) = self.circle().expect("a turn has a radius");
        let v = obs.vx.max(1.0);
        let ld = (self.file.preview_s * v).max(4.0);
        let theta = (obs.y - c[1]).atan2(obs.x - c[0]);
        let ahead = theta + r.signum() * ld / r.abs();
        let (tx, ty) = (c[0] + r.abs() * ahead.cos(), c[1] + r.abs() * ahead.sin());
        let eta = (ty - obs.y).atan2(tx - obs.x) - obs.yaw;
        let delta = (2.0 * wheelbase * wrap(eta).sin() / ld).atan() + usg * v * v / r;
        delta * ratio
    }

    pub(crate) fn step(
        &mut self,
        t: f64,
        obs: &CarObservation,
        dt: f64,
        target_speed: f64,
    ) -> (DriverCommand, bool) {
        self.travelled += obs.vx.max(0.0) * dt;
        let (heading, lateral) = self.course_frame(obs);
        let (wheelbase, ratio, usg) = self.geometry;
        if self.onset.is_none() && self.travelled >= self.file.brake_at_m {
            self.onset = Some(Onset { t, v: obs.vx, travelled: self.travelled, heading, lateral });
            self.verdict.brake_onset_s = Some(t);
            self.verdict.brake_speed_kmh = Some(obs.vx * 3.6);
            if self.file.radius_m.is_some() {
                self.held_steer = Some(obs.steer_sw);
            }
        }
        let steer_sw = match (self.held_steer, self.file.radius_m) {
            (Some(s), _) => s,
            (None, Some(_)) => self.circle_steer(obs, wheelbase, ratio, usg),
            (None, None) => self.driver.steer(obs, &self.path, dt),
        };
        let Some(on) = self.onset else {
            let (throttle, brake) = self.speed_ctl.command(target_speed, obs.vx, dt);
            return (DriverCommand { steer_sw, throttle, brake }, false);
        };
        let since = t - on.t;
        let pedal = if self.file.pedal_rise_s > 0.0 {
            self.file.pedal * (since / self.file.pedal_rise_s).min(1.0)
        } else {
            self.file.pedal
        };
        let v = &mut self.verdict;
        let mut any = false;
        for k in 0..4 {
            let g = obs.wheel_ground_speed[k];
            let locked = g > LOCK_MIN_SPEED && obs.wheel_speed[k] < LOCK_SPEED_SHARE * g;
            if locked {
                any = true;
                v.locked_s_per_wheel[k] += dt;
                self.lock_run[k] += dt;
                v.longest_lock_s = v.longest_lock_s.max(self.lock_run[k]);
            } else {
                self.lock_run[k] = 0.0;
            }
        }
        if any {
            v.locked_s += dt;
        }
        v.heading_dev_deg = v.heading_dev_deg.max(wrap(heading - on.heading).abs().to_degrees());
        v.lateral_dev_m = v.lateral_dev_m.max((lateral - on.lateral).abs());
        v.peak_yaw_rate_dps = v.peak_yaw_rate_dps.max(obs.yaw_rate.abs().to_degrees());
        let stopped = obs.vx < self.file.stop_kmh / 3.6;
        if stopped {
            v.stopped = true;
            v.stopping_distance_m = self.travelled - on.travelled;
            v.stopping_time_s = since;
            v.mean_decel_mps2 = if since > 0.0 { (on.v - obs.vx) / since } else { f64::NAN };
            v.mean_decel_g = v.mean_decel_mps2 / 9.80665;
        }
        if t > self.time_limit {
            self.timed_out = true;
        }
        (DriverCommand { steer_sw, throttle: 0.0, brake: pedal }, stopped || self.timed_out)
    }

    pub(crate) fn verdict(&self) -> BrakingVerdict {
        let mut v = self.verdict.clone();
        if !v.stopped
            && let Some(on) = self.onset
        {
            v.stopping_distance_m = self.travelled - on.travelled;
        }
        v
    }

    /// Where the brake comes on along the course (world x on a straight) [m].
    pub(crate) fn brake_at(&self) -> f64 {
        self.file.brake_at_m
    }
}
