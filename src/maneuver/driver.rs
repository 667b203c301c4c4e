//! The driver: a single-point preview path follower (as Chrono's
//! `ChPathSteeringControllerPID`, with the look-ahead scheduled as preview
//! time × speed) plus curvature feed-forward, and a PI speed controller.

use super::CarObservation;
use super::course::RefPath;
use super::spec::{DriverFile, SpeedFile};

const G: f64 = 9.80665;

/// Steering-controller parameters in SI.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct DriverParams {
    /// Look-ahead distance = max(min_preview, preview_time · v).
    pub preview_time: f64,
    pub min_preview: f64,
    /// PID gains on the preview point's lateral error, normalised by the
    /// pure-pursuit gain 2L/Ld² so one set works from 30 to 80 km/h.
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub feedforward: bool,
    /// The feed-forward reads the path curvature this far ahead of the CG
    /// (time × speed) to make up for the car's yaw lag.
    pub ff_preview: f64,
    /// δ_ff = κ (L + K_ug v²), K_ug in rad per m/s².
    pub understeer_gradient: f64,
    /// First-order lag of the steering actuator (0 = none).
    pub actuator_lag: f64,
    /// Steering-wheel rate limit [rad/s].
    pub max_steer_rate: f64,
}

impl DriverParams {
    pub fn from_file(d: &DriverFile) -> Self {
        DriverParams {
            preview_time: d.preview_time_s,
            min_preview: d.min_preview_m,
            kp: d.kp,
            ki: d.ki,
            kd: d.kd,
            feedforward: d.feedforward,
            ff_preview: d.ff_preview_s,
            understeer_gradient: d.understeer_gradient_deg_per_g.to_radians() / G,
            actuator_lag: d.actuator_lag_s,
            max_steer_rate: d.max_steer_rate_deg_s.to_radians(),
        }
    }
}

impl Default for DriverParams {
    fn default() -> Self {
        Self::from_file(&DriverFile::default())
    }
}

/// Preview path follower. Output: steering-wheel angle = road-wheel angle ×
/// steering ratio, limited in angle and rate.
#[derive(Debug, Clone)]
pub struct PathDriver {
    pub params: DriverParams,
    wheelbase: f64,
    ratio: f64,
    max_sw: f64,
    integral: f64,
    e_prev: Option<f64>,
    de: f64,
    lagged: f64,
    out: Option<f64>,
    /// Largest |lateral error| of the CG to the path seen so far.
    pub max_cg_error: f64,
}

impl PathDriver {
    pub fn new(params: DriverParams, wheelbase: f64, steering_ratio: f64, max_steer_sw: f64) -> Self {
        PathDriver {
            params,
            wheelbase,
            ratio: steering_ratio,
            max_sw: max_steer_sw,
            integral: 0.0,
            e_prev: None,
            de: 0.0,
            lagged: 0.0,
            out: None,
            max_cg_error: 0.0,
        }
    }

    /// Steering-wheel command for the next step.
    pub fn steer(&mut self, obs: &CarObservation, path: &RefPath, dt: f64) -> f64 {
        let p = self.params;
        let v = obs.vx.max(0.5);
        let (out0, lag0) = match self.out {
            Some(o) => (o, self.lagged),
            None => (obs.steer_sw, obs.steer_sw),
        };
        let ld = p.min_preview.max(p.preview_time * v);
        let kappa = if p.feedforward { path.curvature(obs.x + p.ff_preview * v) } else { 0.0 };
        // The sentinel rides the arc of the feed-forward curvature (a straight
        // line without feed-forward, as Chrono's): the feedback then sees only
        // what the feed-forward will not take care of.
        let th = kappa * ld;
        let (sx, sy) = if th.abs() < 1e-6 {
            (ld, 0.5 * kappa * ld * ld)
        } else {
            (th.sin() / kappa, (1.0 - th.cos()) / kappa)
        };
        let (c, s) = (obs.yaw.cos(), obs.yaw.sin());
        let (_, e) = path.closest(obs.x + sx * c - sy * s, obs.y + sx * s + sy * c);
        let (_, e_cg) = path.closest(obs.x, obs.y);
        self.max_cg_error = self.max_cg_error.max(e_cg.abs());

        // Derivative from a backward difference, smoothed over ~20 ms.
        if let Some(ep) = self.e_prev
            && dt > 0.0
        {
            let raw = (e - ep) / dt;
            let a = dt / (0.02 + dt);
            self.de += a * (raw - self.de);
        }
        self.e_prev = Some(e);

        let gain = 2.0 * self.wheelbase / (ld * ld);
        let mut delta = gain * (p.kp * e + p.ki * self.integral + p.kd * self.de);
        delta += kappa * (self.wheelbase + p.understeer_gradient * v * v);
        let target = (delta * self.ratio).clamp(-self.max_sw, self.max_sw);
        // Integrate only while not at the angle limit (anti-windup).
        if target.abs() < self.max_sw {
            self.integral += e * dt;
        }
        let lagged = if p.actuator_lag > 0.0 {
            lag0 + (target - lag0) * (1.0 - (-dt / p.actuator_lag).exp())
        } else {
            target
        };
        self.lagged = lagged;
        let step = p.max_steer_rate * dt;
        let out = out0 + (lagged - out0).clamp(-step, step);
        let out = if out.is_finite() { out } else { 0.0 };
        self.out = Some(out);
        out
    }
}

/// Speed-controller parameters in SI.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SpeedParams {
    /// Pedal per m/s of speed error.
    pub kp: f64,
    /// Pedal per m of integrated speed error.
    pub ki: f64,
    /// Brake only when faster than the target by more than this [m/s].
    pub brake_deadband: f64,
}

impl SpeedParams {
    pub fn from_file(s: &SpeedFile) -> Self {
        SpeedParams { kp: s.kp, ki: s.ki, brake_deadband: s.brake_deadband_kmh / 3.6 }
    }
}

impl Default for SpeedParams {
    fn default() -> Self {
        Self::from_file(&SpeedFile::default())
    }
}

/// PI speed controller on throttle and brake.
#[derive(Debug, Clone)]
pub struct SpeedController {
    pub params: SpeedParams,
    integral: f64,
}

impl SpeedController {
    pub fn new(params: SpeedParams) -> Self {
        SpeedController { params, integral: 0.0 }
    }

    /// (throttle, brake) to hold `target` m/s.
    pub fn command(&mut self, target: f64, v: f64, dt: f64) -> (f64, f64) {
        let p = self.params;
        let e = target - v;
        if !e.is_finite() {
            return (0.0, 0.0);
        }
        let u_p = p.kp * e;
        let u = u_p + p.ki * self.integral;
        // Anti-windup: stop integrating while the pedal is saturated that way.
        if !((u >= 1.0 && e > 0.0) || (u <= -1.0 && e < 0.0)) {
            self.integral += e * dt;
        }
        if p.ki > 0.0 {
            self.integral = self.integral.clamp(-1.0 / p.ki, 1.0 / p.ki);
        }
        let u = u_p + p.ki * self.integral;
        let throttle = u.clamp(0.0, 1.0);
        let brake = if e < -p.brake_deadband { (-u).clamp(0.0, 1.0) } else { 0.0 };
        (throttle, brake)
    }
}
