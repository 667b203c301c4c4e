//! Yaw control by differential braking, over the classic ABS of the same
//! source.
//!
//! The yaw-rate reference is the linear bicycle model's at the measured
//! steering angle and reference speed, r_lin = v·δ/(L + K_us·v²), held within
//! what the friction allows, |r| ≤ 0.85·µ·g/v. The yaw moment demanded is
//! M = −I_z·K·(r − r_ref) (plus, where the source tells the rear slip angle,
//! a term for a rear axle sliding out), outside a dead band. Braking, it is
//! made by taking pressure off the wheels of the side that yaws the car the
//! wrong way; not braking, by braking the wheels of the other side. The ABS
//! then holds every wheel's slip. What the source gives:
//! - `truth`: the true yaw rate, the road's friction, the rear slip angles;
//! - `estimate`: the yaw-rate sensor, the friction from µ̂ or the estimated
//!   forces ([`super::abs::friction_from_forces`]), the estimated rear α and
//!   the estimated grip margins (a front axle at its grip limit lowers the
//!   reference to what it can give);
//! - `conventional`: the yaw-rate sensor, the friction the lateral
//!   acceleration shows (at least 0.3), no slip angle.

use super::abs::{Abs, friction_from_forces};
use super::{
    CarConstants, ControlInput, ControlOutput, ControlTelemetry, Controller, ControllerKind, ControllerSpec,
    G, Source,
};

/// Dead band on the yaw-rate error \[rad/s].
const DEAD_BAND: f64 = 1.5 * std::f64::consts::PI / 180.0;
/// Yaw acceleration demanded per yaw-rate error [1/s].
const K_YAW: f64 = 12.0;
/// Rear slip angle from which the rear axle counts as sliding out \[rad].
const REAR_ALPHA_LIMIT: f64 = 4.0 * std::f64::consts::PI / 180.0;
const K_ALPHA: f64 = 3.0;

#[derive(Debug, Clone)]
pub struct YawControl {
    source: Source,
    abs: Abs,
    yaw_inertia: f64,
    friction: f64,
    telemetry: ControlTelemetry,
}

impl YawControl {
    pub fn new(source: Source, car: &CarConstants) -> YawControl {
        YawControl {
            source,
            abs: Abs::new(source, car),
            yaw_inertia: car.yaw_inertia,
            friction: 1.0,
            telemetry: ControlTelemetry::default(),
        }
    }

    /// The friction scale the reference is held to, as the source sees it.
    fn friction(&mut self, input: &ControlInput<'_>) -> f64 {
        let car = input.car;
        let mu = if let Some(truth) = input.truth {
            truth.road_mu.iter().sum::<f64>() / 4.0
        } else if let Some(tires) = input.tires {
            let mu_hat: Vec<f64> =
                tires.iter().filter(|v| v.mu_hat_observable).filter_map(|v| v.mu_hat).collect();
            if !mu_hat.is_empty() {
                mu_hat.iter().sum::<f64>() / mu_hat.len() as f64
            } else {
                // The largest friction any wheel's estimated forces reach,
                // remembered (it is reached only at the limit).
                let seen = (0..4)
                    .filter_map(|k| friction_from_forces(&tires[k], car.peak_mu[k]))
                    .fold(0.0, f64::max);
                self.friction = self.friction.max(seen).min(1.2) - 0.02 * input.dt;
                self.friction.max(seen).max(0.2)
            }
        } else {
            let peak = car.peak_mu.iter().sum::<f64>() / 4.0;
            (input.sensors.ay.abs() / (peak * G)).max(0.3)
        };
        mu.clamp(0.05, 1.5)
    }
}

impl Controller for YawControl {
    fn spec(&self) -> ControllerSpec {
        ControllerSpec { kind: ControllerKind::Yaw, source: self.source }
    }

    fn step(&mut self, input: &ControlInput<'_>) -> ControlOutput {
        let car = input.car;
        let v = self.abs.telemetry().v_ref.max(1.0);
        let delta = input.sensors.steer_sw / car.steering_ratio;
        let r_lin = v * delta / (car.wheelbase + car.understeer_gradient * v * v);
        let mu = self.friction(input);
        let peak = car.peak_mu.iter().sum::<f64>() / 4.0;
        let r_max = 0.85 * mu * peak * G / v;
        let mut r_ref = r_lin.clamp(-r_max, r_max);
        // The estimated grip margin of the front axle: at its limit, the
        // reference is what the axle gives now.
        if let Some(tires) = input.tires {
            let front: Vec<f64> = tires[..2].iter().filter_map(|t| t.held).map(|e| e.grip).collect();
            if front.len() == 2 && front.iter().all(|g| g.is_finite() && *g > 0.97) {
                r_ref = r_ref.clamp(-input.sensors.ay.abs() / v, input.sensors.ay.abs() / v);
            }
        }
        let r = input.truth.map_or(input.sensors.yaw_rate, |t| t.yaw_rate);
        let mut e = r - r_ref;
        // The rear axle sliding out (α of the rear tires, left positive yaw
        // means the rear slides right: α > 0 in ISO-W, tan α = vy/|vx|).
        let rear_alpha = match (input.truth, input.tires) {
            (Some(t), _) => Some(0.5 * (t.tires[2].alpha + t.tires[3].alpha)),
            (None, Some(tires)) => match (tires[2].held, tires[3].held) {
                (Some(a), Some(b)) if tires[2].age < 0.15 && tires[3].age < 0.15 => {
                    Some(0.5 * (a.alpha + b.alpha))
                }
                _ => None,
            },
            _ => None,
        };
        if let Some(a) = rear_alpha
            && a.abs() > REAR_ALPHA_LIMIT
        {
            // A sliding rear yaws the car towards −α·sign(v): add to the error.
            e += -K_ALPHA * (a.abs() - REAR_ALPHA_LIMIT) * a.signum();
        }
        let e_used = if e.abs() > DEAD_BAND { e - DEAD_BAND * e.signum() } else { 0.0 };
        let moment = -self.yaw_inertia * K_YAW * e_used;
        // Braking force per wheel that makes the moment on the front axle.
        let force = moment.abs() / (0.5 * car.track_front);
        let dp = force * car.wheel_radius[0] / car.brake_gain[0].max(1e-12);
        let mut driver = input.driver_pressure;
        let braking = driver.iter().any(|&p| p > 0.02 * car.max_pressure);
        // M < 0 wants the right side to brake harder than the left.
        let (harder, softer) = if moment < 0.0 { ([1usize, 3], [0usize, 2]) } else { ([0, 2], [1, 3]) };
        if e_used != 0.0 {
            if braking {
                driver[softer[0]] = (driver[softer[0]] - dp).max(0.0);
                driver[softer[1]] = (driver[softer[1]] - 0.5 * dp).max(0.0);
            } else {
                driver[harder[0]] = (driver[harder[0]] + dp).min(car.max_pressure);
                driver[harder[1]] = (driver[harder[1]] + 0.3 * dp).min(car.max_pressure);
            }
        }
        let brake_pressure = self.abs.modulate(input, driver);
        self.telemetry = self.abs.telemetry();
        self.telemetry.yaw_rate_ref = r_ref;
        self.telemetry.yaw_rate = r;
        self.telemetry.mu = [mu; 4];
        let drive_torque_limit = if e_used.abs() > 0.1 { 0.0 } else { f64::INFINITY };
        ControlOutput { brake_pressure, drive_torque_limit }
    }

    fn telemetry(&self) -> ControlTelemetry {
        self.telemetry
    }
}
