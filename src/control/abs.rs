//! Anti-lock brakes: the classic slip controller and the force/friction-aware one.
//!
//! Both hold each wheel's slip λ = (v_ref − ω·r)/v_ref near a target with an
//! integral pressure law under the driver's request,
//! dp/dt = K·(λ* − λ) (released fast, built slower), p ≤ the driver's.
//! What the source changes:
//! - the reference speed v_ref: the truth (`truth`); the fastest wheel,
//!   falling no faster than an adaptive deceleration bound (`conventional`);
//!   the fastest wheel, falling at the deceleration the estimated forces
//!   give, ΣF̂x/m + 0.3 g, while every wheel's estimate is inside its calibration,
//!   and as the conventional one otherwise (`estimate`);
//! - `abs-force` only, the friction µ under each wheel, which sets the target
//!   slip (the tire's peak slip scales with the road's friction) and a
//!   pressure ceiling (the brake torque the tire can carry, µ·Fz·r): the true
//!   road (`truth`); µ̂ or, until the estimate carries one, the friction the
//!   estimated forces reach when the wheel saturates (`estimate`); the same
//!   from a wheel-dynamics force observer, (gain·p − I·ω̇)/r (`conventional`).

use super::{
    CarConstants, ControlInput, ControlOutput, ControlTelemetry, Controller, ControllerKind, ControllerSpec,
    G, Source, TireView,
};

/// Below this reference speed \[m/s] the ABS lets the driver's pressure through.
const MIN_SPEED: f64 = 2.0;
/// Pressure law [Pa/s]: release at K_RELEASE per unit slip over the
/// target; build at BUILD_BASE plus K_BUILD per unit slip under it.
const K_RELEASE: f64 = 2.0e9;
const K_BUILD: f64 = 5.0e8;
const BUILD_BASE: f64 = 2.0e7;

/// The reference speed of the source.
#[derive(Debug, Clone)]
pub struct ReferenceSpeed {
    source: Source,
    v: Option<f64>,
    /// Last step's rate of change of the reference [m/s²].
    pub accel: f64,
}

impl ReferenceSpeed {
    pub fn new(source: Source) -> ReferenceSpeed {
        ReferenceSpeed { source, v: None, accel: 0.0 }
    }

    /// Updates and returns v_ref [m/s]: the truth, or the fastest wheel
    /// falling no faster than the deceleration the source allows (the
    /// estimated forces' plus 0.3 g when every wheel's estimate is inside
    /// its calibration, at most the dry road's; otherwise the dry road's
    /// peak, 1.1 µ_peak·g).
    pub fn update(&mut self, input: &ControlInput<'_>) -> f64 {
        let car = input.car;
        let wheel_v: [f64; 4] = std::array::from_fn(|k| input.sensors.wheel_speed[k] * car.wheel_radius[k]);
        let fastest = wheel_v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let prev = self.v.unwrap_or(fastest);
        let dry = 1.1 * G * car.peak_mu.iter().sum::<f64>() / 4.0;
        let v = match (self.source, input.truth, input.tires) {
            (Source::Truth, Some(truth), _) => truth.vx,
            (Source::Estimate, _, Some(tires)) => {
                // The estimates lag the force by up to a revolution: a margin.
                let a = estimated_decel(tires, car).map_or(dry, |a| (a + 0.3 * G).clamp(0.3 * G, dry));
                fastest.max(prev - a * input.dt)
            }
            _ => fastest.max(prev - dry * input.dt),
        };
        self.accel = if input.dt > 0.0 && self.v.is_some() { (v - prev) / input.dt } else { 0.0 };
        self.v = Some(v);
        v
    }
}

/// Whether a held estimate may be used as it is: fresh, fault-free and
/// inside what the estimator was calibrated on.
pub fn usable(view: &TireView) -> bool {
    view.held.is_some_and(|e| view.age <= 0.15 && e.quality.is_fault_free() && e.validity.inside)
}

/// The car's deceleration [m/s²] from the estimated longitudinal forces, when
/// every wheel's estimate is [`usable`].
pub fn estimated_decel(tires: &[TireView; 4], car: &CarConstants) -> Option<f64> {
    let mut sum = 0.0;
    for v in tires {
        if !usable(v) {
            return None;
        }
        sum += v.held.as_ref()?.fx;
    }
    Some(-sum / car.mass)
}

/// The friction scale (against the tire's own dry peak `peak_mu`) that a
/// wheel's estimated forces imply: |F̂|/F̂z over the dry peak. A lower bound
/// of the road's friction, reached when the wheel saturates.
/// None unless the estimate is [`usable`] (a force the estimator clamped at
/// its calibration's edge says nothing of the road).
pub fn friction_from_forces(view: &TireView, peak_mu: f64) -> Option<f64> {
    let e = view.held.as_ref()?;
    if !usable(view) || e.fz.is_nan() || e.fz <= 100.0 {
        return None;
    }
    Some((e.fx.hypot(e.fy) / e.fz) / peak_mu)
}

/// Each wheel's slip, positive braking: from the truth's wheel state
/// (`truth`) or the wheel-speed sensors against v_ref.
fn slips(input: &ControlInput<'_>, v_ref: f64) -> [f64; 4] {
    std::array::from_fn(|k| {
        if let Some(truth) = input.truth {
            let s = &truth.tires[k];
            let v = s.vx.abs().max(0.5);
            (v - s.omega * s.re) / v
        } else {
            let v = v_ref.max(0.5);
            (v - input.sensors.wheel_speed[k] * input.car.wheel_radius[k]) / v
        }
    })
}

/// The pressure loop of one wheel.
#[derive(Debug, Clone, Copy, Default)]
struct SlipLoop {
    p: f64,
    active: bool,
}

impl SlipLoop {
    /// The pressure request for this step.
    fn step(&mut self, driver: f64, ceiling: f64, slip: f64, target: f64, v_ref: f64, dt: f64) -> f64 {
        if driver <= 0.0 || v_ref < MIN_SPEED {
            self.active = false;
            self.p = driver;
            return driver;
        }
        if !self.active {
            self.active = true;
            self.p = driver.min(ceiling);
        }
        let e = target - slip;
        let rate = if e < 0.0 { K_RELEASE * e } else { BUILD_BASE + K_BUILD * e };
        self.p = (self.p + rate * dt).clamp(0.0, driver.min(ceiling));
        self.p
    }
}

/// Classic ABS: a fixed target slip (the tire's peak slip on the dry road it
/// was fitted on), the source's reference speed.
#[derive(Debug, Clone)]
pub struct Abs {
    source: Source,
    reference: ReferenceSpeed,
    loops: [SlipLoop; 4],
    telemetry: ControlTelemetry,
}

impl Abs {
    pub fn new(source: Source, _car: &CarConstants) -> Abs {
        Abs {
            source,
            reference: ReferenceSpeed::new(source),
            loops: Default::default(),
            telemetry: ControlTelemetry { yaw_rate_ref: f64::NAN, yaw_rate: f64::NAN, ..Default::default() },
        }
    }

    /// The requests for `driver` (per-wheel pressures the yaw control may
    /// have changed).
    pub(crate) fn modulate(&mut self, input: &ControlInput<'_>, driver: [f64; 4]) -> [f64; 4] {
        let v_ref = self.reference.update(input);
        let slip = slips(input, v_ref);
        let target = input.car.peak_slip;
        let mut out = [0.0; 4];
        for k in 0..4 {
            out[k] = self.loops[k].step(driver[k], f64::INFINITY, slip[k], target[k], v_ref, input.dt);
        }
        self.telemetry.v_ref = v_ref;
        self.telemetry.slip = slip;
        self.telemetry.target_slip = target;
        self.telemetry.mu = [f64::NAN; 4];
        out
    }
}

impl Controller for Abs {
    fn spec(&self) -> ControllerSpec {
        ControllerSpec { kind: ControllerKind::Abs, source: self.source }
    }
    fn step(&mut self, input: &ControlInput<'_>) -> ControlOutput {
        let brake_pressure = self.modulate(input, input.driver_pressure);
        ControlOutput { brake_pressure, drive_torque_limit: f64::INFINITY }
    }
    fn telemetry(&self) -> ControlTelemetry {
        self.telemetry
    }
}

/// The friction a wheel is believed to have: set from the wheel's forces
/// when it saturates, creeping up otherwise (so a road that gets grippier is
/// found again), starting at the dry road.
#[derive(Debug, Clone, Copy)]
struct FrictionTracker {
    mu: f64,
}

impl FrictionTracker {
    fn update(&mut self, observed: Option<f64>, saturated: bool, dt: f64) -> f64 {
        match observed {
            Some(m) if saturated => self.mu += (dt / 0.02).min(1.0) * (m.clamp(0.05, 1.5) - self.mu),
            _ => self.mu = (self.mu + 0.5 * dt).min(1.2),
        }
        self.mu
    }
}

/// The force/friction-aware ABS.
#[derive(Debug, Clone)]
pub struct ForceAbs {
    source: Source,
    reference: ReferenceSpeed,
    loops: [SlipLoop; 4],
    trackers: [FrictionTracker; 4],
    /// Conventional force observer: last filtered wheel speed \[rad/s] and its rate.
    omega_f: [Option<f64>; 4],
    omega_dot: [f64; 4],
    telemetry: ControlTelemetry,
}

impl ForceAbs {
    pub fn new(source: Source, _car: &CarConstants) -> ForceAbs {
        ForceAbs {
            source,
            reference: ReferenceSpeed::new(source),
            loops: Default::default(),
            trackers: [FrictionTracker { mu: 1.0 }; 4],
            omega_f: [None; 4],
            omega_dot: [0.0; 4],
            telemetry: ControlTelemetry { yaw_rate_ref: f64::NAN, yaw_rate: f64::NAN, ..Default::default() },
        }
    }

    /// (µ, Fz) of wheel k as the source sees them; µ a scale of the dry peak.
    fn friction(&mut self, input: &ControlInput<'_>, k: usize, slip: f64, target: f64) -> (f64, f64) {
        let car = input.car;
        let saturated = slip > 1.3 * target;
        if let Some(truth) = input.truth {
            return (truth.road_mu[k], truth.tires[k].fz);
        }
        // Longitudinal load transfer from the reference's deceleration.
        let a = (-self.reference.accel).clamp(0.0, 2.5 * G);
        let shift = 0.5 * car.mass * a * car.cg_height / car.wheelbase;
        let fz_model = (car.static_load(k) + if k < 2 { shift } else { -shift }).max(100.0);
        match (self.source, input.tires) {
            (Source::Estimate, Some(tires)) => {
                let view = &tires[k];
                let fz = view.held.map_or(fz_model, |e| if e.fz > 100.0 { e.fz } else { fz_model });
                if let (Some(mu), true) = (view.mu_hat, view.mu_hat_observable) {
                    self.trackers[k].mu = mu;
                    return (mu, fz);
                }
                let observed = friction_from_forces(view, car.peak_mu[k]);
                (self.trackers[k].update(observed, saturated, input.dt), fz)
            }
            _ => {
                // Wheel-dynamics force observer: I·ω̇ = r·Fx − T_brake (braking
                // Fx < 0), so |Fx| = (gain·p + I·ω̇)/r.
                let w = input.sensors.wheel_speed[k];
                let prev = self.omega_f[k].unwrap_or(w);
                let wf = prev + (input.dt / 0.01).min(1.0) * (w - prev);
                if input.dt > 0.0 {
                    let d = (wf - prev) / input.dt;
                    self.omega_dot[k] += (input.dt / 0.01).min(1.0) * (d - self.omega_dot[k]);
                }
                self.omega_f[k] = Some(wf);
                let torque =
                    car.brake_gain[k] * input.brake_pressure[k] + car.spin_inertia[k] * self.omega_dot[k];
                let fx = (torque / car.wheel_radius[k]).max(0.0);
                let observed = Some(fx / fz_model / car.peak_mu[k]);
                (self.trackers[k].update(observed, saturated, input.dt), fz_model)
            }
        }
    }
}

impl Controller for ForceAbs {
    fn spec(&self) -> ControllerSpec {
        ControllerSpec { kind: ControllerKind::AbsForce, source: self.source }
    }

    fn step(&mut self, input: &ControlInput<'_>) -> ControlOutput {
        let car = input.car;
        let v_ref = self.reference.update(input);
        let slip = slips(input, v_ref);
        let mut out = [0.0; 4];
        for k in 0..4 {
            let last_target = self.telemetry.target_slip[k].max(0.03);
            let (mu, fz) = self.friction(input, k, slip[k], last_target);
            // The peak slip scales with the friction (the slip stiffness does not).
            let target = (car.peak_slip[k] * mu).clamp(0.03, 0.25);
            // The torque the tire can carry, with a margin for the load's swing.
            let ceiling =
                1.15 * mu * car.peak_mu[k] * fz * car.wheel_radius[k] / car.brake_gain[k].max(1e-12);
            out[k] = self.loops[k].step(input.driver_pressure[k], ceiling, slip[k], target, v_ref, input.dt);
            self.telemetry.target_slip[k] = target;
            self.telemetry.mu[k] = mu;
        }
        self.telemetry.v_ref = v_ref;
        self.telemetry.slip = slip;
        ControlOutput { brake_pressure: out, drive_torque_limit: f64::INFINITY }
    }

    fn telemetry(&self) -> ControlTelemetry {
        self.telemetry
    }
}
