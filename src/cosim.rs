//! The co-simulation master: the only place that wires the parts together.
//!
//! One communication step (h = 1 ms by default), in this order, like a
//! co-simulation node's synchronize-then-advance:
//! 1. the driver / maneuver reads the car state and sets the inputs;
//! 2. the vehicle advances (suspension, tire forces, rapier step);
//! 3. each wheel's intelligent tire advances over the same interval: its
//!    sensor samples at its own rate from the tire state interpolated across
//!    the step, the feature extractor closes passages, and the estimator runs
//!    on each passage (the estimate is held between passages);
//! 4. metrics and recorders take what the step produced: the held estimate
//!    against this step's truth, a new estimate against the truth at its own
//!    instant (from a bounded window of recent truth).

use crate::control::{self, ControlRecord};
use crate::error::{Error, Result};
use crate::estimator::cascade::WheelEstimator;
use crate::maneuver::{CarObservation, ManeuverRun, SisRun, VehicleInfo};
use crate::node::{Protocol, TireNode};
use crate::scenario::Scenario;
pub use crate::scoring::WheelScores;
use crate::scoring::{ScoredWheel, WheelScorer};
use crate::types::{Estimate, Features, TireState, Wheel};
use crate::vehicle::{CarState, Controls, Vehicle};
use serde::Serialize;

/// What one run reports.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RunSummary {
    pub maneuver: String,
    pub speed_kmh: f64,
    pub seed: u64,
    pub duration_s: f64,
    pub max_ay_mps2: f64,
    pub max_speed_kmh: f64,
    pub min_speed_kmh: f64,
    /// Peak |α| per wheel \[deg].
    pub peak_slip_deg: [f64; 4],
    pub cones_hit: u32,
    /// The maneuver's verdict (cones per gate, offset convention, SWD criteria).
    pub verdict: serde_json::Value,
    /// SWD only: the SIS amplitude A [deg of steering wheel].
    pub swd_amplitude_deg: Option<f64>,
    /// SWD only: yaw rate at COS+1.0 s and COS+1.75 s over the first peak
    /// after reversal (fractions; FMVSS 126 limits 0.35 and 0.20).
    pub yaw_ratio_1_0: Option<f64>,
    pub yaw_ratio_1_75: Option<f64>,
    /// SWD only: lateral CG displacement at BOS+1.07 s \[m] (limit 1.83 m).
    pub lateral_displacement_m: Option<f64>,
    pub sensor_preset: String,
    pub estimator: bool,
    /// Where the features came from (written only for the seed protocol).
    #[serde(default, skip_serializing_if = "Protocol::is_realistic")]
    pub protocol: Protocol,
    /// The road's name (`uniform-1` for one friction everywhere).
    #[serde(default)]
    pub road: String,
    /// The controller in the loop, `abs/estimate` (None: the pedal alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
}

/// A thinned time series for plots: every `every`-th step.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trace {
    pub t: Vec<f64>,
    /// Per wheel: truth (α, Fz, Fx, Fy).
    pub truth: [Vec<[f64; 4]>; 4],
    /// Per wheel: every estimate at the instant it describes.
    pub dated: [Vec<(f64, [f64; 4])>; 4],
    pub baseline_fy: [Vec<f64>; 4],
}

#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub summary: RunSummary,
    pub scores: [WheelScores; 4],
    #[serde(skip)]
    pub trace: Option<Trace>,
    /// With [`RunOptions::time_phases`].
    #[serde(skip)]
    pub phase_times: Option<PhaseTimes>,
}

impl RunResult {
    /// One line per wheel whose estimator got nothing to work with
    /// ([`WheelScores::warning`]); none when the run has no estimator.
    pub fn warnings(&self) -> Vec<String> {
        if !self.summary.estimator {
            return Vec::new();
        }
        Wheel::ALL.iter().zip(&self.scores).filter_map(|(&w, sc)| sc.warning(w)).collect()
    }
}

/// A wheel's place on the car, in the chassis frame (origin at the CG, x
/// forward, y left, z up), static ride height.
#[derive(Debug, Clone, Copy)]
pub struct WheelGeometry {
    pub centre: [f64; 3],
    pub radius: f64,
    pub width: f64,
}

/// What an observer learns before the first step (course, car geometry).
pub struct RunInfo<'a> {
    pub maneuver: &'a str,
    pub speed_kmh: f64,
    pub seed: u64,
    /// The sensor preset the run's tires carry (e.g. `modern`).
    pub sensor_preset: &'a str,
    pub dt: f64,
    pub course: Option<&'a crate::maneuver::course::Course>,
    pub cg_height: f64,
    pub overall_width: f64,
    pub wheels: [WheelGeometry; 4],
    /// Gauge names in channel order (the signal tap's order).
    pub gauge_names: Vec<String>,
}

/// What an observer sees of one communication step: the car, the driver's
/// controls, the four tire states (the truth), the held estimates and the
/// now-casts.
#[derive(Clone, Copy)]
pub struct StepView<'a> {
    pub car: &'a CarState,
    pub controls: &'a Controls,
    pub tires: &'a [TireState; 4],
    pub held: &'a [Option<Estimate>; 4],
    pub nowcast: &'a [Option<Estimate>; 4],
}

/// Per-step observer: CSV and Rerun writers implement it.
pub trait StepObserver {
    fn begin(&mut self, _info: &RunInfo<'_>) {}
    /// True: the run taps each tire's raw gauge signals and hands them to
    /// [`StepObserver::signals`] every step (heavy: 20 kHz per gauge).
    fn wants_signals(&self) -> bool {
        false
    }
    /// The state before the first step (the car at its start, t = 0).
    fn initial(&mut self, _car: &CarState, _tires: &[TireState; 4]) {}
    /// The samples (t, µε per gauge) one wheel produced during the last step.
    fn signals(&mut self, _wheel: Wheel, _samples: Vec<(f64, Vec<f64>)>) {}
    /// The run stopped with an error (the observer should still close its
    /// outputs in a readable state).
    fn abort(&mut self, _error: &Error) {}
    fn step(&mut self, step: StepView<'_>);
    fn features(&mut self, _features: &Features) {}
    /// The controller's inputs and commands of this step (runs with a
    /// controller; called before [`StepObserver::step`]).
    fn control(&mut self, _record: &ControlRecord) {}
    /// An estimate, dated at the instant its features describe, released
    /// at `released`; the truth at its instant (None before the truth window).
    fn estimate(&mut self, _estimate: &Estimate, _released: f64, _truth: Option<&TireState>) {}
    fn finish(&mut self, _summary: &RunSummary) -> Result<()> {
        Ok(())
    }
}

/// Options of one run.
#[derive(Default)]
pub struct RunOptions<'a> {
    pub observer: Option<&'a mut dyn StepObserver>,
    /// Keep a thinned trace (every N steps) for plots.
    pub trace_every: Option<usize>,
    pub progress: Option<&'a indicatif::ProgressBar>,
    /// Called now and then during the run (e.g. to reveal a delayed progress bar).
    pub progress_tick: Option<&'a dyn Fn()>,
    /// Replace the estimator of every wheel (tests: a handicapped estimator).
    pub estimator_override: Option<Box<dyn Fn(Wheel) -> WheelEstimator + 'a>>,
    /// SWD: the vehicle's SIS amplitude A [rad of steering wheel] when it is
    /// already known ([`sis_amplitude`] of the same vehicle and settings; a
    /// sweep measures it once, as FMVSS 126 does per vehicle).
    pub sis_amplitude: Option<f64>,
    /// Time the run's phases ([`PhaseTimes`]; `itire bench`): a clock read
    /// at every phase boundary, a few per cent of a run.
    pub time_phases: bool,
    /// Run the four sensor chains on a second thread, pipelined with the
    /// vehicle (docs/speed.md, "The sensor thread"): the same outputs bit for bit, less wall
    /// time where a second core is free, about the same CPU time. Ignored
    /// (the loop stays on one thread) with `time_phases` or an observer that
    /// taps the raw signals.
    pub pipeline: bool,
}

/// Wall time \[s] of each phase of a run's loop, read inside the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    /// The maneuver: driver, speed control, cone check, verdict records.
    pub maneuver: f64,
    /// The controller slot: conventional sensors, the controller (0 without one).
    pub control: f64,
    /// The vehicle step (rapier, suspension, tires).
    pub vehicle: f64,
    /// The four intelligent tires: synthesis, DAQ, feature extraction.
    pub sensors: f64,
    /// The estimators: feature walk and cascade, per passage.
    pub estimator: f64,
    /// Scoring, truth history, now-cast, observers and the rest of the loop.
    pub rest: f64,
}

/// Laps of [`PhaseTimes`]: each lap adds the time since the previous one to
/// a phase.
struct PhaseClock {
    last: std::time::Instant,
    times: PhaseTimes,
}

impl PhaseClock {
    fn start(on: bool) -> Option<PhaseClock> {
        on.then(|| PhaseClock { last: std::time::Instant::now(), times: PhaseTimes::default() })
    }

    /// Books a node's advance: its own split into sensor and estimator, the
    /// rest of the time since the last lap (a node's bookkeeping) to `rest`.
    fn split_node(&mut self, node: crate::node::NodeTimes) {
        let now = std::time::Instant::now();
        let total = (now - self.last).as_secs_f64();
        self.times.sensors += node.sensor;
        self.times.estimator += node.estimator;
        self.times.rest += (total - node.sensor - node.estimator).max(0.0);
        self.last = now;
    }
}

#[inline]
fn lap(clock: &mut Option<PhaseClock>, phase: fn(&mut PhaseTimes) -> &mut f64) {
    if let Some(c) = clock {
        let now = std::time::Instant::now();
        *phase(&mut c.times) += (now - c.last).as_secs_f64();
        c.last = now;
    }
}

pub fn vehicle_info(s: &Scenario) -> VehicleInfo {
    let c = &s.car.vehicle.config.chassis;
    VehicleInfo {
        width: c.overall_width_m,
        wheelbase: c.wheelbase_m,
        track_front: c.track_front_m,
        track_rear: c.track_rear_m,
        tire_width: s.car.vehicle.front_tire.width.max(s.car.vehicle.rear_tire.width),
        steering_ratio: s.car.vehicle.config.steering.ratio,
        max_steer_sw: s.car.vehicle.config.steering.max_steering_wheel_deg.to_radians(),
        mass: c.mass_kg,
    }
}

/// What the controller knows of the car: its geometry, brakes and the dry
/// tire's braking peak at the static load (from the tire files).
pub fn car_constants(s: &Scenario) -> control::CarConstants {
    let v = &s.car.vehicle;
    let c = &v.config.chassis;
    let b = &v.config.brakes;
    let loads = v.static_loads();
    let tires = &v.config.tires;
    let options = crate::tire::MfOptions { alpha_star: tires.alpha_star, limit_checks: tires.limit_checks };
    let mut peak_slip = [0.0; 4];
    let mut peak_mu = [0.0; 4];
    let mut wheel_radius = [0.0; 4];
    for w in Wheel::ALL {
        let k = w.index();
        let mf = crate::tire::MagicFormula::new(v.tire_params(w).clone(), options);
        let (mut best, mut at) = (0.0, 0.1);
        for i in 1..=100 {
            let kappa = -0.005 * i as f64;
            let input = crate::tire::SlipInput {
                fz: loads[k],
                kappa,
                alpha: 0.0,
                gamma: 0.0,
                vx: 20.0,
                pressure: v.pressure(w),
                omega: 20.0 / v.tire_params(w).unloaded_radius,
            };
            let fx = mf.eval(&input, false).fx.abs();
            if fx > best {
                best = fx;
                at = -kappa;
            }
        }
        peak_slip[k] = at;
        peak_mu[k] = best / loads[k];
        wheel_radius[k] =
            mf.effective_rolling_radius(loads[k], 20.0 / v.tire_params(w).unloaded_radius, v.pressure(w));
    }
    let mut gains = [0.0; 4];
    let per_pa = b.max_torque_nm / (1e5 * b.max_pressure_bar);
    for (k, g) in gains.iter_mut().enumerate() {
        *g = per_pa * if k < 2 { 0.5 * b.front_share } else { 0.5 * (1.0 - b.front_share) };
    }
    control::CarConstants {
        mass: c.mass_kg,
        wheelbase: c.wheelbase_m,
        cg_to_front: c.cg_to_front_axle_m,
        track_front: c.track_front_m,
        track_rear: c.track_rear_m,
        cg_height: c.cg_height_m,
        yaw_inertia: c.yaw_inertia_kgm2,
        steering_ratio: v.config.steering.ratio,
        wheel_radius,
        spin_inertia: [
            tires.spin_inertia_front_kgm2,
            tires.spin_inertia_front_kgm2,
            tires.spin_inertia_rear_kgm2,
            tires.spin_inertia_rear_kgm2,
        ],
        brake_gain: gains,
        max_pressure: 1e5 * b.max_pressure_bar,
        understeer_gradient: s.maneuver.driver.understeer_gradient_deg_per_g.to_radians() / 9.81,
        peak_slip,
        peak_mu,
    }
}

fn observation(s: &CarState) -> CarObservation {
    CarObservation {
        t: s.t,
        x: s.position[0],
        y: s.position[1],
        yaw: s.yaw,
        vx: s.vx,
        vy: s.vy,
        yaw_rate: s.yaw_rate,
        ax: s.ax,
        ay: s.ay,
        steer_sw: s.steer_sw,
        contact_points: s.contact_points,
        wheel_speed: s.wheel_speed,
        wheel_ground_speed: s.wheel_ground_speed,
    }
}

/// The FMVSS 126 slowly increasing steer, both directions, vehicle only:
/// the mean |A| [rad of steering wheel].
pub fn sis_amplitude(s: &Scenario) -> Result<f64> {
    let info = vehicle_info(s);
    let mut amplitudes = Vec::new();
    for direction in [1.0, -1.0] {
        let mut sis = SisRun::new(&info, 80.0, direction);
        let mut car = Vehicle::new(s.car.vehicle.clone(), s.car.settings.step);
        let (x, y, yaw, v) = sis.initial_state();
        car.reset(x, y, yaw, v);
        while !sis.finished() {
            if car.time() > s.car.settings.max_duration {
                return Err(Error::simulation(car.time(), "slowly increasing steer did not finish"));
            }
            let cmd = sis.step(&observation(&car.state()), s.car.settings.step);
            car.step(Controls { steer_sw: cmd.steer_sw, throttle: cmd.throttle, brake: cmd.brake }).map_err(
                |e| match e {
                    Error::Simulation { t, what, run } => {
                        let side = if direction > 0.0 { "left" } else { "right" };
                        Error::Simulation {
                            t,
                            what: format!("in the slowly increasing steer to the {side}: {what}"),
                            run,
                        }
                    }
                    e => e,
                },
            )?;
        }
        let a = sis
            .amplitude()
            .ok_or_else(|| Error::simulation(car.time(), "slowly increasing steer never reached 0.3 g"))?;
        amplitudes.push(a.abs());
    }
    Ok(amplitudes.iter().sum::<f64>() / amplitudes.len() as f64)
}

/// Runs one scenario to the end of its maneuver.
pub fn run(s: &Scenario, mut options: RunOptions<'_>) -> Result<RunResult> {
    let result = run_inner(s, &mut options).map_err(|e| {
        e.in_run(|| format!("{} at {} km/h, seed {}", s.maneuver.name(), s.speed_kmh, s.car.seed))
    });
    if let (Err(e), Some(obs)) = (&result, options.observer.as_deref_mut()) {
        obs.abort(e);
    }
    result
}

fn wheel_geometry(s: &Scenario) -> [WheelGeometry; 4] {
    let c = &s.car.vehicle.config.chassis;
    Wheel::ALL.map(|w| {
        let tp = s.car.vehicle.tire_params(w);
        let x = if w.is_front() { c.cg_to_front_axle_m } else { c.cg_to_front_axle_m - c.wheelbase_m };
        let track = if w.is_front() { c.track_front_m } else { c.track_rear_m };
        let y = if w.is_left() { 0.5 * track } else { -0.5 * track };
        WheelGeometry {
            centre: [x, y, tp.unloaded_radius - c.cg_height_m],
            radius: tp.unloaded_radius,
            width: tp.width,
        }
    })
}

fn run_inner(s: &Scenario, options: &mut RunOptions<'_>) -> Result<RunResult> {
    let dt = s.car.settings.step;
    let info = vehicle_info(s);
    let amplitude = if s.maneuver.kind() == crate::maneuver::spec::Kind::SineWithDwell {
        Some(match options.sis_amplitude {
            Some(a) => a,
            None => sis_amplitude(s)?,
        })
    } else {
        None
    };
    let mut maneuver = ManeuverRun::new(&s.maneuver, s.speed_kmh, &info, amplitude)?;
    let mut car = Vehicle::new(s.car.vehicle.clone(), dt);
    car.set_road(s.road.clone());
    let (x0, y0, yaw0, v0) = maneuver.initial_state();
    car.reset(x0, y0, yaw0, v0);
    let slot = s.controller.map(|spec| control::Slot::new(spec, car_constants(s), s.car.seed));

    let nodes: Vec<TireNode> = Wheel::ALL
        .iter()
        .map(|&w| {
            let mut node = s.car.tire_node(w, options.estimator_override.as_ref().map(|f| f(w)))?;
            node.time_phases(options.time_phases);
            Ok(node)
        })
        .collect::<Result<_>>()?;
    let tap = options.observer.as_deref().is_some_and(|o| o.wants_signals());
    if let Some(obs) = options.observer.as_deref_mut() {
        let c = &s.car.vehicle.config.chassis;
        obs.begin(&RunInfo {
            maneuver: s.maneuver.name(),
            speed_kmh: s.speed_kmh,
            seed: s.car.seed,
            sensor_preset: &s.car.sensor.preset,
            dt,
            course: maneuver.course(),
            cg_height: c.cg_height_m,
            overall_width: c.overall_width_m,
            wheels: wheel_geometry(s),
            gauge_names: s.car.sensor.layout.gauges.iter().map(|g| g.name.clone()).collect(),
        });
    }

    let trace = options.trace_every.map(|_| Trace::default());
    let summary = RunSummary {
        maneuver: s.maneuver.name().to_string(),
        speed_kmh: s.speed_kmh,
        seed: s.car.seed,
        duration_s: 0.0,
        max_ay_mps2: 0.0,
        max_speed_kmh: 0.0,
        min_speed_kmh: f64::INFINITY,
        peak_slip_deg: [0.0; 4],
        cones_hit: 0,
        verdict: serde_json::Value::Null,
        swd_amplitude_deg: amplitude.map(f64::to_degrees),
        yaw_ratio_1_0: None,
        yaw_ratio_1_75: None,
        lateral_displacement_m: None,
        sensor_preset: s.car.sensor.preset.clone(),
        estimator: nodes.iter().any(TireNode::has_estimator),
        protocol: s.car.protocol,
        road: s.road.name.clone(),
        controller: s.controller.map(|c| c.label()),
    };

    // The state after a step is the state before the next one.
    let state = car.state();
    let after = car.tire_states();
    if let Some(obs) = options.observer.as_deref_mut() {
        obs.initial(&state, &after);
    }
    let wheels: Vec<ScoredWheel> = nodes
        .into_iter()
        .map(|mut node| {
            let w = node.wheel();
            node.set_signal_tap(tap);
            let baseline = s.car.cascade_for(w).and_then(|c| c.baseline);
            let scorer = WheelScorer::new(w, s.car.settings.warmup, dt, after[w.index()], baseline)
                .with_tire(car.tire(w).clone());
            ScoredWheel { node, scorer }
        })
        .collect();
    let mut clock = PhaseClock::start(options.time_phases);
    // The tap and the phase clock read the sensor chains where they run: on
    // the loop's thread.
    // A controller reads the estimates of the step before: the loop stays on
    // one thread.
    let pipelined = options.pipeline && !tap && !options.time_phases && slot.is_none();
    let mut tail = LoopTail { s, options, wheels, summary, trace, tap, step_index: 0, last_progress: 0.0 };
    let mut vehicle = VehicleLoop { s, maneuver: &mut maneuver, car: &mut car, state, after, control: slot };
    if pipelined {
        run_pipelined(&mut vehicle, &mut tail)?;
    } else {
        while !vehicle.maneuver.finished() {
            let held = vehicle.control.is_some().then(|| tail.held());
            let record = vehicle.step(&mut clock, held)?;
            tail.finish_step(&record, None, &mut clock);
        }
    }
    let LoopTail { options, wheels, mut summary, trace, .. } = tail;
    summary.duration_s = car.time();
    let verdict = maneuver.verdict();
    summary.cones_hit = verdict.course.as_ref().map_or(0, |c| c.cones_hit as u32);
    if let Some(swd) = &verdict.swd {
        summary.yaw_ratio_1_0 = swd.ratio_1_00_pct.map(|p| p / 100.0);
        summary.yaw_ratio_1_75 = swd.ratio_1_75_pct.map(|p| p / 100.0);
        summary.lateral_displacement_m = swd.lateral_displacement_m;
    }
    summary.verdict = serde_json::to_value(&verdict).unwrap_or(serde_json::Value::Null);
    if let Some(obs) = options.observer.as_deref_mut() {
        obs.finish(&summary)?;
    }
    let scores: [WheelScores; 4] = std::array::from_fn(|k| wheels[k].scorer.scores.clone());
    Ok(RunResult { summary, scores, trace, phase_times: clock.map(|c| c.times) })
}

/// One vehicle step as the rest of the loop takes it.
#[derive(Debug, Clone, Copy)]
struct StepRecord {
    controls: Controls,
    /// The car after the step.
    state: CarState,
    /// The tire states before and after the step.
    before: [TireState; 4],
    after: [TireState; 4],
    /// The controller's inputs and commands (runs with a controller).
    control: Option<ControlRecord>,
}

/// The driver and the car: the part of the loop that nothing downstream
/// feeds back into.
struct VehicleLoop<'a> {
    s: &'a Scenario,
    maneuver: &'a mut ManeuverRun,
    car: &'a mut Vehicle,
    /// The car and its tires after the last step.
    state: CarState,
    after: [TireState; 4],
    control: Option<control::Slot>,
}

impl VehicleLoop<'_> {
    /// The maneuver reads the car and sets the inputs, the controller (with
    /// `held`, each wheel's held estimate) sets the brakes, the car advances.
    fn step(
        &mut self,
        clock: &mut Option<PhaseClock>,
        held: Option<[Option<Estimate>; 4]>,
    ) -> Result<StepRecord> {
        let s = self.s;
        if self.state.t > s.car.settings.max_duration {
            return Err(Error::simulation(
                self.state.t,
                format!("the maneuver did not finish within {} s", s.car.settings.max_duration),
            ));
        }
        let cmd = self.maneuver.step(&observation(&self.state), s.car.settings.step);
        let controls = Controls { steer_sw: cmd.steer_sw, throttle: cmd.throttle, brake: cmd.brake };
        lap(clock, |p| &mut p.maneuver);
        let pedal = self.car.pedal_request(controls.brake);
        let mut control = None;
        let request = match self.control.as_mut() {
            None => pedal,
            Some(slot) => {
                let st = &self.state;
                let record = slot.step(&control::PlantState {
                    t: st.t,
                    dt: s.car.settings.step,
                    vx: st.vx,
                    vy: st.vy,
                    yaw_rate: st.yaw_rate,
                    ay: st.ay,
                    steer_sw: st.steer_sw,
                    tires: &self.after,
                    road_mu: st.road_mu,
                    brake_pressure: st.brake_pressure,
                    driver_pressure: pedal.brake_pressure,
                    throttle: controls.throttle,
                    held: held.unwrap_or([None; 4]),
                });
                control = Some(record);
                crate::vehicle::ActuatorRequest {
                    brake_pressure: record.output.brake_pressure,
                    drive_torque_limit: record.output.drive_torque_limit,
                }
            }
        };
        lap(clock, |p| &mut p.control);
        self.car.step_with(controls, &request)?;
        let before = std::mem::replace(&mut self.after, self.car.tire_states());
        self.state = self.car.state();
        lap(clock, |p| &mut p.vehicle);
        Ok(StepRecord { controls, state: self.state, before, after: self.after, control })
    }
}

/// What the loop does with a vehicle step: the intelligent tires, the
/// estimators, scoring, observers, trace and progress.
struct LoopTail<'a, 'o> {
    s: &'a Scenario,
    options: &'a mut RunOptions<'o>,
    wheels: Vec<ScoredWheel>,
    summary: RunSummary,
    trace: Option<Trace>,
    tap: bool,
    step_index: usize,
    last_progress: f64,
}

impl LoopTail<'_, '_> {
    /// Each wheel's held estimate now.
    fn held(&self) -> [Option<Estimate>; 4] {
        std::array::from_fn(|k| self.wheels[k].node.held().copied())
    }

    /// Finishes one step. `sensed`: the passages each wheel's sensor closed
    /// over the step, when the sensors ran elsewhere ([`run_pipelined`]);
    /// None: each node advances here, sensor and estimator.
    fn finish_step(
        &mut self,
        r: &StepRecord,
        sensed: Option<&[Vec<Features>; 4]>,
        clock: &mut Option<PhaseClock>,
    ) {
        let s = self.s;
        let (state, after) = (&r.state, &r.after);
        self.step_index += 1;
        for (k, wheel) in self.wheels.iter_mut().enumerate() {
            lap(clock, |p| &mut p.rest);
            match sensed {
                None => wheel.advance(&r.before[k], &after[k], s.car.settings.tire_temperature_c),
                Some(features) => wheel.consume(&after[k], &features[k]),
            }
            if let Some(c) = clock.as_mut() {
                c.split_node(wheel.node.take_times());
            }
            if self.tap
                && let Some(obs) = self.options.observer.as_deref_mut()
            {
                obs.signals(wheel.node.wheel(), wheel.node.take_signals());
            }
            let mut observer = self.options.observer.as_deref_mut();
            let trace = &mut self.trace;
            let released = state.t;
            wheel.score(&after[k], |f, estimate| {
                if let Some(obs) = observer.as_deref_mut() {
                    obs.features(f);
                }
                if let Some((e, truth)) = estimate {
                    if let Some(tr) = trace.as_mut() {
                        tr.dated[k].push((e.t, [e.alpha, e.fz, e.fx, e.fy]));
                    }
                    if let Some(obs) = observer.as_deref_mut() {
                        obs.estimate(e, released, truth);
                    }
                }
            });
            self.summary.peak_slip_deg[k] =
                self.summary.peak_slip_deg[k].max(after[k].alpha.abs().to_degrees());
        }
        let summary = &mut self.summary;
        summary.max_ay_mps2 = summary.max_ay_mps2.max(state.ay.abs());
        let v_kmh = state.vx * 3.6;
        summary.max_speed_kmh = summary.max_speed_kmh.max(v_kmh);
        summary.min_speed_kmh = summary.min_speed_kmh.min(v_kmh);

        let wheels = &self.wheels;
        if let (Some(obs), Some(c)) = (self.options.observer.as_deref_mut(), r.control.as_ref()) {
            obs.control(c);
        }
        if let Some(obs) = self.options.observer.as_deref_mut() {
            let held: [Option<Estimate>; 4] = std::array::from_fn(|k| wheels[k].node.held().copied());
            let now: [Option<Estimate>; 4] = std::array::from_fn(|k| wheels[k].node.nowcast_at(state.t));
            obs.step(StepView {
                car: state,
                controls: &r.controls,
                tires: after,
                held: &held,
                nowcast: &now,
            });
        }
        if let (Some(tr), Some(every)) = (self.trace.as_mut(), self.options.trace_every)
            && self.step_index.is_multiple_of(every)
        {
            tr.t.push(state.t);
            for k in 0..4 {
                let st = &after[k];
                tr.truth[k].push([st.alpha, st.fz, st.fx, st.fy]);
                tr.baseline_fy[k].push(wheels[k].scorer.baseline_fy(st));
            }
        }
        if let Some(pb) = self.options.progress
            && state.t - self.last_progress >= 0.1
        {
            pb.set_position((state.t * 10.0) as u64);
            self.last_progress = state.t;
            if let Some(tick) = self.options.progress_tick {
                tick();
            }
        }
        lap(clock, |p| &mut p.rest);
    }
}

/// Vehicle steps per batch handed to the sensor thread: long enough that a
/// hand-over (a lock, a wake-up, a message back) is a small part of a batch's work.
const PIPELINE_BATCH: usize = 32;

/// A batch of vehicle steps and, once sensed, each step's passages per wheel.
#[derive(Default)]
struct Batch {
    records: Vec<StepRecord>,
    features: Vec<[Vec<Features>; 4]>,
}

impl Batch {
    /// Advances each wheel's sensor over the batch's steps, in order.
    fn sense(&mut self, sensors: &mut [crate::node::Sensor], temperature_c: f64) {
        self.features.resize_with(self.records.len(), Default::default);
        for (r, features) in self.records.iter().zip(&mut self.features) {
            for (k, sensor) in sensors.iter_mut().enumerate() {
                features[k].clear();
                sensor.advance(&r.before[k], &r.after[k], temperature_c, &mut features[k]);
            }
        }
    }
}

/// A lock of the pipelined loop (poisoned only if the other thread panicked).
fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().expect("a thread of the pipelined loop panicked")
}

/// The batches handed to the sensor thread and not yet taken.
struct Handover {
    queue: std::collections::VecDeque<Batch>,
    closed: bool,
}

/// The loop with the four sensors on a second thread ([`RunOptions::pipeline`]):
/// this thread drives the car a batch ahead and finishes each step
/// ([`LoopTail::finish_step`]) once its batch is sensed. A batch the sensor
/// thread has not taken when this thread needs it (that thread is waiting for
/// a core) is sensed here instead, so a busy machine costs little more than
/// the one-thread loop. Batches are taken in order, and whoever takes one
/// holds the sensors before the next can be taken: each sensor sees the same
/// intervals in the same order and every step is finished in order, so the
/// outputs are the serial loop's bit for bit whatever the threads' timing. An
/// error of the car is returned after the steps before it are finished, as
/// the serial loop does.
fn run_pipelined(vehicle: &mut VehicleLoop<'_>, tail: &mut LoopTail<'_, '_>) -> Result<()> {
    use std::sync::{Condvar, Mutex};
    let temperature_c = vehicle.s.car.settings.tire_temperature_c;
    let sensors: Vec<crate::node::Sensor> = tail
        .wheels
        .iter_mut()
        .map(|w| w.node.take_sensor().expect("each node holds its sensor before the loop"))
        .collect();
    let sensors = Mutex::new(sensors);
    let handover = Mutex::new(Handover { queue: Default::default(), closed: false });
    let handed = Condvar::new();
    let (to_loop, sensed) = std::sync::mpsc::channel::<Batch>();
    let mut no_clock = None;
    let stopped = std::thread::scope(|scope| {
        scope.spawn(|| {
            loop {
                let mut h = lock(&handover);
                let mut b = loop {
                    if let Some(b) = h.queue.pop_front() {
                        break b;
                    }
                    if h.closed {
                        return;
                    }
                    h = handed.wait(h).expect("the loop thread panicked");
                };
                // Hold the sensors before letting go of the queue: batches are
                // sensed in the order they are taken.
                let mut sensors = lock(&sensors);
                drop(h);
                b.sense(&mut sensors, temperature_c);
                drop(sensors);
                if to_loop.send(b).is_err() {
                    return;
                }
            }
        });
        // Closes the handover when this thread leaves the scope, by a panic too
        // (the sensor thread would otherwise wait for batches forever).
        struct Close<'a>(&'a Mutex<Handover>, &'a Condvar);
        impl Drop for Close<'_> {
            fn drop(&mut self) {
                if let Ok(mut h) = self.0.lock() {
                    h.closed = true;
                }
                self.1.notify_one();
            }
        }
        let _close = Close(&handover, &handed);
        let mut stopped = None;
        // Batches handed over and not yet finished, oldest first in the queue
        // or with the sensor thread.
        let mut in_flight = 0usize;
        let mut spare: Vec<Batch> = Vec::new();
        loop {
            let mut b = spare.pop().unwrap_or_default();
            b.records.clear();
            while b.records.len() < PIPELINE_BATCH && !vehicle.maneuver.finished() {
                match vehicle.step(&mut no_clock, None) {
                    Ok(r) => b.records.push(r),
                    Err(e) => {
                        stopped = Some(e);
                        break;
                    }
                }
            }
            let last = stopped.is_some() || vehicle.maneuver.finished();
            if !b.records.is_empty() {
                lock(&handover).queue.push_back(b);
                handed.notify_one();
                in_flight += 1;
            }
            // Finish the older batch while the sensor thread works on the newer.
            while in_flight > usize::from(!last) {
                let mut h = lock(&handover);
                let b = if h.queue.len() == in_flight {
                    // Not taken yet: sense it here.
                    let mut b = h.queue.pop_front().expect("a batch in the queue");
                    let mut sensors = lock(&sensors);
                    drop(h);
                    b.sense(&mut sensors, temperature_c);
                    b
                } else {
                    drop(h);
                    sensed.recv().expect("the sensor thread hands back every batch it takes")
                };
                in_flight -= 1;
                for (r, features) in b.records.iter().zip(&b.features) {
                    tail.finish_step(r, Some(features), &mut no_clock);
                }
                spare.push(b);
            }
            if last {
                break;
            }
        }
        stopped
    });
    let sensors = sensors.into_inner().expect("the sensor thread panicked");
    for (w, sensor) in tail.wheels.iter_mut().zip(sensors) {
        w.node.restore_sensor(sensor);
    }
    stopped.map_or(Ok(()), Err)
}
