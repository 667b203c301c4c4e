//! The controller slot: brake and stability controllers in the master's step.
//!
//! A controller reads only what a car's controller could, through
//! [`ControlInput`]:
//! - the intelligent tire's held estimates and flags ([`TireView`]), when its
//!   source is [`Source::Estimate`];
//! - the conventional sensors every source has ([`ConventionalSensors`]:
//!   wheel speeds, yaw rate, lateral acceleration, steering angle, with their
//!   noise, seeded), and the hydraulic unit's own pressures;
//! - the truth, as the ideal reference ([`IdealReference`]), when its source
//!   is [`Source::Truth`] only.
//!
//! The master builds the input for the controller's source, so a
//! conventional controller cannot read an estimate and only a truth-fed one
//! sees the truth. A controller writes per-wheel brake-pressure requests and
//! a drive-torque limit ([`ControlOutput`]); the vehicle's hydraulic brakes
//! follow the requests with their lag and rate limit.
//!
//! Built in: `abs` (slip control from wheel speeds and a reference speed,
//! [`abs::Abs`]), `abs-force` (the force- and friction-aware ABS: the
//! friction sets the target slip and the pressure ceiling,
//! [`abs::ForceAbs`]), `yaw` (yaw control by differential braking over an
//! ABS, [`yaw::YawControl`]). `docs/control.md` says how to add one.

pub mod abs;
pub mod sensors;
pub mod yaw;

use serde::{Deserialize, Serialize};

use crate::types::{Estimate, TireState};

pub use sensors::{ConventionalSensors, SensorModel};

/// g \[m/s²].
pub const G: f64 = 9.81;

/// Where a controller's knowledge of the tires and the car comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The truth: the ideal reference, not a car's controller.
    Truth,
    /// The intelligent tire's held estimates (and the conventional sensors).
    Estimate,
    /// The conventional sensors only (wheel speeds, yaw rate, ay, steering).
    Conventional,
}

impl Source {
    pub const ALL: [Source; 3] = [Source::Truth, Source::Estimate, Source::Conventional];

    pub fn as_str(self) -> &'static str {
        match self {
            Source::Truth => "truth",
            Source::Estimate => "estimate",
            Source::Conventional => "conventional",
        }
    }

    pub fn from_name(s: &str) -> Option<Source> {
        Source::ALL.into_iter().find(|x| x.as_str() == s)
    }
}

/// The built-in controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum ControllerKind {
    /// Classic ABS: slip from wheel speeds and a reference speed, fixed target slip.
    #[serde(rename = "abs")]
    Abs,
    /// Force/friction-aware ABS: the friction sets the target slip and the pressure ceiling.
    #[serde(rename = "abs-force")]
    AbsForce,
    /// Yaw control by differential braking (over a classic ABS).
    #[serde(rename = "yaw")]
    Yaw,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 3] = [ControllerKind::Abs, ControllerKind::AbsForce, ControllerKind::Yaw];

    pub fn as_str(self) -> &'static str {
        match self {
            ControllerKind::Abs => "abs",
            ControllerKind::AbsForce => "abs-force",
            ControllerKind::Yaw => "yaw",
        }
    }

    pub fn from_name(s: &str) -> Option<ControllerKind> {
        ControllerKind::ALL.into_iter().find(|x| x.as_str() == s)
    }
}

/// Which controller runs, fed by which source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ControllerSpec {
    pub kind: ControllerKind,
    pub source: Source,
}

impl ControllerSpec {
    /// `none` is no controller; otherwise a name of [`ControllerKind::ALL`].
    /// Errors say what was expected.
    pub fn parse(controller: &str, source: Option<&str>) -> Result<Option<ControllerSpec>, String> {
        if controller == "none" {
            if let Some(s) = source {
                Source::from_name(s).ok_or_else(|| expected_source(s))?;
            }
            return Ok(None);
        }
        let kind = ControllerKind::from_name(controller).ok_or_else(|| {
            format!(
                "unknown controller `{controller}`: expected none, {}",
                ControllerKind::ALL.map(ControllerKind::as_str).join(", ")
            )
        })?;
        let source = match source {
            None => Source::Estimate,
            Some(s) => Source::from_name(s).ok_or_else(|| expected_source(s))?,
        };
        Ok(Some(ControllerSpec { kind, source }))
    }

    /// `abs/estimate`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.kind.as_str(), self.source.as_str())
    }
}

fn expected_source(s: &str) -> String {
    format!("unknown source `{s}`: expected truth, estimate or conventional")
}

/// What a controller knows of the car it is fitted to (its calibration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarConstants {
    pub mass: f64,
    pub wheelbase: f64,
    pub cg_to_front: f64,
    pub track_front: f64,
    pub track_rear: f64,
    pub cg_height: f64,
    pub yaw_inertia: f64,
    pub steering_ratio: f64,
    /// Nominal rolling radius of each wheel \[m] (what the wheel-speed
    /// sensor's scale assumes).
    pub wheel_radius: [f64; 4],
    /// Spin inertia of each wheel [kg·m²].
    pub spin_inertia: [f64; 4],
    /// Brake torque per line pressure of each wheel [N·m/Pa].
    pub brake_gain: [f64; 4],
    /// Line pressure at full pedal \[Pa].
    pub max_pressure: f64,
    /// Understeer gradient of the yaw-rate reference \[rad/(m/s²)].
    pub understeer_gradient: f64,
    /// Each wheel's tire on the dry road it was fitted on, at its static
    /// load: the slip of its braking-force peak and the peak |Fx|/Fz there
    /// (from the tire file: the controller's calibration, not the run's truth).
    pub peak_slip: [f64; 4],
    pub peak_mu: [f64; 4],
}

impl CarConstants {
    /// Static load of each wheel \[N].
    pub fn static_load(&self, k: usize) -> f64 {
        let b = self.wheelbase - self.cg_to_front;
        let axle = if k < 2 { b / self.wheelbase } else { self.cg_to_front / self.wheelbase };
        0.5 * self.mass * G * axle
    }
}

/// The intelligent tire's word on one wheel, as a controller may read it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TireView {
    /// The held estimate (α, Fz, Fx, Fy with its quality flags, freshness,
    /// grip utilization and validity); None before the first passage.
    pub held: Option<Estimate>,
    /// Time since the held estimate's instant \[s].
    pub age: f64,
    /// The road-friction estimate µ̂ of this wheel and whether it is
    /// observable now. None while the estimate carries no friction estimate
    /// (the contact-patch friction estimate fills it); the built-in
    /// controllers then fall back to the friction their own force
    /// estimates imply ([`abs::friction_from_forces`]).
    pub mu_hat: Option<f64>,
    pub mu_hat_observable: bool,
}

/// The truth, as the ideal reference: a controller fed by it is the bound
/// the others are measured against, not a controller a car could carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealReference {
    /// Body speeds [m/s] and yaw rate [rad/s].
    pub vx: f64,
    pub vy: f64,
    pub yaw_rate: f64,
    pub tires: [TireState; 4],
    /// The road's friction scale under each contact patch.
    pub road_mu: [f64; 4],
}

/// Everything a controller reads in one step.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    pub t: f64,
    pub dt: f64,
    /// The driver's pedal as per-wheel pressure requests \[Pa], and steering \[rad].
    pub driver_pressure: [f64; 4],
    pub driver_throttle: f64,
    pub car: &'a CarConstants,
    /// The hydraulic unit's line pressures \[Pa] (its own sensors).
    pub brake_pressure: [f64; 4],
    pub sensors: &'a ConventionalSensors,
    /// Source `estimate` only.
    pub tires: Option<&'a [TireView; 4]>,
    /// Source `truth` only.
    pub truth: Option<&'a IdealReference>,
}

/// What a controller asks of the actuators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Brake-pressure request per wheel \[Pa].
    pub brake_pressure: [f64; 4],
    /// Largest drive torque at the axle [N·m] (infinite: no limit).
    pub drive_torque_limit: f64,
}

/// What a controller reports of its own state each step, for the recorders.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ControlTelemetry {
    /// The reference speed it brakes against [m/s].
    pub v_ref: f64,
    /// Its slip of each wheel (positive braking) and its target slip.
    pub slip: [f64; 4],
    pub target_slip: [f64; 4],
    /// The friction it assumes under each wheel.
    pub mu: [f64; 4],
    /// Yaw control: reference and measured yaw rate [rad/s] (NaN otherwise).
    pub yaw_rate_ref: f64,
    pub yaw_rate: f64,
}

/// A brake or stability controller in the master's step.
pub trait Controller: Send {
    fn spec(&self) -> ControllerSpec;
    /// One step: reads `input`, returns the actuator requests.
    fn step(&mut self, input: &ControlInput<'_>) -> ControlOutput;
    /// Its state after the last step, for the recorders.
    fn telemetry(&self) -> ControlTelemetry;
}

/// A built-in controller.
pub fn build(spec: ControllerSpec, car: &CarConstants) -> Box<dyn Controller> {
    match spec.kind {
        ControllerKind::Abs => Box::new(abs::Abs::new(spec.source, car)),
        ControllerKind::AbsForce => Box::new(abs::ForceAbs::new(spec.source, car)),
        ControllerKind::Yaw => Box::new(yaw::YawControl::new(spec.source, car)),
    }
}

/// One step of the slot as the recorders see it: the controller's inputs
/// (what its source let it read) and its commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlRecord {
    pub spec: ControllerSpec,
    pub sensors: ConventionalSensors,
    pub driver_pressure: [f64; 4],
    /// The estimates it read (source `estimate`): per wheel (Fx, Fz, α, µ̂ or NaN).
    pub estimate_inputs: [[f64; 4]; 4],
    pub output: ControlOutput,
    pub telemetry: ControlTelemetry,
}

/// What the master hands the slot each step: the car before the step, as
/// the truth knows it (the slot passes on only what the source allows).
#[derive(Debug, Clone, Copy)]
pub struct PlantState<'a> {
    pub t: f64,
    pub dt: f64,
    pub vx: f64,
    pub vy: f64,
    pub yaw_rate: f64,
    pub ay: f64,
    pub steer_sw: f64,
    pub tires: &'a [TireState; 4],
    pub road_mu: [f64; 4],
    pub brake_pressure: [f64; 4],
    /// The driver's pedal as per-wheel pressure requests \[Pa], and throttle.
    pub driver_pressure: [f64; 4],
    pub throttle: f64,
    /// Each wheel's held estimate (the intelligent tire's output so far).
    pub held: [Option<Estimate>; 4],
}

/// The controller slot of a run: the controller, the conventional sensors
/// and the car's constants. It builds each step's [`ControlInput`] for the
/// controller's source: the estimates for `estimate` only, the truth for
/// `truth` only.
pub struct Slot {
    controller: Box<dyn Controller>,
    sensors: SensorModel,
    car: CarConstants,
}

impl Slot {
    pub fn new(spec: ControllerSpec, car: CarConstants, seed: u64) -> Slot {
        Slot { controller: build(spec, &car), sensors: SensorModel::new(seed, Default::default()), car }
    }

    pub fn spec(&self) -> ControllerSpec {
        self.controller.spec()
    }

    /// One step: the controller's commands and what it read.
    pub fn step(&mut self, plant: &PlantState<'_>) -> ControlRecord {
        let spec = self.controller.spec();
        let omega = plant.tires.each_ref().map(|s| s.omega);
        let sensors = self.sensors.read(omega, plant.yaw_rate, plant.ay, plant.steer_sw);
        let views: [TireView; 4] = std::array::from_fn(|k| TireView {
            held: plant.held[k],
            age: plant.held[k].map_or(f64::INFINITY, |e| plant.t - e.t),
            // The contact-patch friction estimate fills these.
            mu_hat: None,
            mu_hat_observable: false,
        });
        let truth = IdealReference {
            vx: plant.vx,
            vy: plant.vy,
            yaw_rate: plant.yaw_rate,
            tires: *plant.tires,
            road_mu: plant.road_mu,
        };
        let input = ControlInput {
            t: plant.t,
            dt: plant.dt,
            driver_pressure: plant.driver_pressure,
            driver_throttle: plant.throttle,
            car: &self.car,
            brake_pressure: plant.brake_pressure,
            sensors: &sensors,
            tires: (spec.source == Source::Estimate).then_some(&views),
            truth: (spec.source == Source::Truth).then_some(&truth),
        };
        let output = self.controller.step(&input);
        let estimate_inputs = std::array::from_fn(|k| match (spec.source, views[k].held) {
            (Source::Estimate, Some(e)) => [e.fx, e.fz, e.alpha, views[k].mu_hat.unwrap_or(f64::NAN)],
            _ => [f64::NAN; 4],
        });
        ControlRecord {
            spec,
            sensors,
            driver_pressure: plant.driver_pressure,
            estimate_inputs,
            output,
            telemetry: self.controller.telemetry(),
        }
    }
}
