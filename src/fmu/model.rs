//! One FMU instance: the four wheels' [`TireNode`]s, their inputs, the
//! parameters and the FMI state machine, in plain Rust (the C ABI in
//! [`super::abi`] only converts and reports).
//!
//! Step semantics: the inputs set before `fmi2DoStep(t, h)` are the tire
//! state at `t`. The step advances every wheel's node over (t_prev, t], the
//! interval from the previous step's inputs to these, with the tire state
//! interpolated linearly across it: exactly the interval and interpolation
//! the in-loop master hands the node (the vehicle's state after its step,
//! then the tire over the same step). Linear, because a zero-order hold
//! would put a load step into the strain signal at every communication
//! point; the price is that the sensor trails the host by one step: the
//! outputs after `fmi2DoStep(t, h)` describe the passages up to `t`, and
//! every estimate carries the instant it describes (`<wheel>.est.t`).
//!
//! Time: the communication points lie on a grid `start + k·grid` (the
//! `communication_grid` parameter, by default the vehicle's step; 0 = the
//! first step's size). Each point is mapped to its grid index `k` within
//! [`GRID_TOLERANCE`] of a grid step and the nodes see `start + k·grid`,
//! never the host's own float: a host that writes its time as a running
//! sum, as `k·h` or rounded to 1e-9 s gets the same bits, the ones the
//! in-loop run's `steps · dt` has. A point (or a step) off the grid by more
//! is refused.

use crate::estimator::cascade::{Cascade, WheelEstimator};
use crate::node::TireNode;
use crate::sensor::config::FaultConfig;
use crate::sensor::{SensorConfig, TireGeometry};
use crate::tire::{MagicFormula, MfOptions, Side, SlipInput, TireParams};
use crate::types::{Feature, TireState, Wheel};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::vars::{
    BooleanVar, Defaults, FaultRate, Input, IntegerOutput, IntegerVar, RealOutput, RealVar, StringVar,
};

/// How far a communication point (or step) may lie off the grid, as a
/// fraction of the grid step (1 µs at 1 ms).
pub const GRID_TOLERANCE: f64 = 1e-3;

/// The instance-wide facts `itire fmu` writes to `resources/setup.toml`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetupFile {
    pub format: String,
    pub guid: String,
    pub itire_version: String,
    pub vehicle: String,
    /// The default sensor preset and every preset this FMU carries.
    pub preset: String,
    pub presets: Vec<String>,
    pub seed: i32,
    pub tire_temperature_c: f64,
    /// Inflation pressure per wheel (L1, R1, L2, R2) \[Pa].
    pub pressure_pa: [f64; 4],
    /// The road's friction scale on the .tir files' friction (for μ).
    pub friction_scale: f64,
    pub alpha_star: bool,
    pub limit_checks: bool,
    /// The vehicle's step \[s]: the communication grid's default.
    pub step_s: f64,
    /// The default preset's `[sensor.faults]`: the fault parameters' starts.
    pub faults: FaultConfig,
}

pub const SETUP_FORMAT: &str = "itire-fmu-2";
pub const SETUP_FILE: &str = "setup.toml";
/// The .tir files of the front and rear axle, under `resources/`.
pub const TIRE_FILES: [&str; 2] = ["tires/front.tir", "tires/rear.tir"];

/// A preset's folder under `resources/`: `sensor.toml` and `estimator/{front,rear}`.
pub fn preset_dir(preset: &str) -> PathBuf {
    Path::new("presets").join(preset)
}

/// What every instance of one unpacked FMU shares.
pub struct Setup {
    pub dir: PathBuf,
    pub file: SetupFile,
    /// Per axle: the strain model's geometry and the Magic Formula that
    /// gives μ where the host does not.
    geometry: [TireGeometry; 2],
    mf: [MagicFormula; 2],
    mirrored: [bool; 4],
}

fn read(dir: &Path, name: impl AsRef<Path>) -> Result<String, String> {
    let path = dir.join(name);
    crate::error::read_input(&path).map_err(|e| e.to_string())
}

impl Setup {
    /// Reads `setup.toml` and the tire files of an unpacked `resources/` folder.
    pub fn load(dir: &Path) -> Result<Setup, String> {
        let text = read(dir, SETUP_FILE)?;
        let file: SetupFile =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", dir.join(SETUP_FILE).display()))?;
        if file.format != SETUP_FORMAT {
            return Err(format!(
                "{}: format `{}`, expected `{SETUP_FORMAT}`",
                dir.join(SETUP_FILE).display(),
                file.format
            ));
        }
        let mut params = Vec::new();
        for name in TIRE_FILES {
            let path = dir.join(name);
            params.push(TireParams::parse(&read(dir, name)?, &path).map_err(|e| e.to_string())?);
        }
        let geometry = [0, 1].map(|a| TireGeometry::from_tire(&params[a]));
        let options = MfOptions { alpha_star: file.alpha_star, limit_checks: file.limit_checks };
        let mf = [0, 1].map(|a| {
            let mut p = params[a].clone();
            p.scale_friction(file.friction_scale);
            MagicFormula::new(p, options)
        });
        let mirrored = Wheel::ALL.map(|w| {
            let side = if w.is_left() { Side::Left } else { Side::Right };
            params[usize::from(!w.is_front())].needs_mirror(side)
        });
        Ok(Setup { dir: dir.to_path_buf(), file, geometry, mf, mirrored })
    }

    pub fn defaults(&self) -> Defaults {
        let f = &self.file;
        Defaults {
            pressure: f.pressure_pa,
            temperature_c: f.tire_temperature_c,
            seed: f.seed,
            preset: f.preset.clone(),
            presets: f.presets.clone(),
            grid: f.step_s,
            faults: f.faults.clone(),
        }
    }

    fn axle(w: Wheel) -> usize {
        usize::from(!w.is_front())
    }
}

/// The FMI 2.0 co-simulation states an instance moves through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    Initialization,
    Stepping,
    Terminated,
}

/// A call's result: the messages to log with fmi2OK (states of the car
/// worth telling, not errors), or the error.
pub type Outcome = Result<Vec<String>, String>;

/// The parameters (what a serialized state carries besides the steps).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameters {
    pub temperature_c: f64,
    pub seed: i32,
    pub spin_angle_input: bool,
    pub preset: String,
    /// The communication grid's step \[s]; 0 = the first step's size.
    pub grid: f64,
    pub faults: FaultConfig,
}

/// The communication grid once the first step fixed it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Grid {
    start: f64,
    step: f64,
    /// The grid index the next communication point must have.
    next: u64,
}

impl Grid {
    fn at(&self, k: u64) -> f64 {
        self.start + k as f64 * self.step
    }
    /// The grid steps in `h`, within the tolerance.
    fn steps_in(&self, h: f64) -> Result<u64, String> {
        let m = (h / self.step).round();
        if !(m >= 1.0 && (h - m * self.step).abs() <= GRID_TOLERANCE * self.step && m < 1e15) {
            return Err(format!(
                "communicationStepSize = {h} s: expected a multiple of the communication grid's {} s (to {GRID_TOLERANCE} of it; \
                 set the communication_grid parameter to the host's step)",
                self.step
            ));
        }
        Ok(m as u64)
    }
    /// The grid index of the point `t`, within the tolerance.
    fn index_of(&self, t: f64) -> Result<u64, String> {
        let k = ((t - self.start) / self.step).round();
        if !((0.0..1e15).contains(&k)
            && (t - (self.start + k * self.step)).abs() <= GRID_TOLERANCE * self.step)
        {
            return Err(format!(
                "currentCommunicationPoint = {t} s is off the communication grid {} + k*{} s (by more than {GRID_TOLERANCE} of a grid step)",
                self.start, self.step
            ));
        }
        Ok(k as u64)
    }
}

/// One successful fmi2DoStep as the host called it, with the inputs it had:
/// a serialized state is the parameters and these (replayed on load).
#[derive(Debug, Clone, PartialEq)]
struct StepCall {
    t: f64,
    h: f64,
    inputs: [[f64; Input::ALL.len()]; 4],
}

/// The step calls since initialization, in sealed chunks shared between
/// copies: copying an instance (fmi2GetFMUstate) copies at most one chunk's
/// calls, not the whole history.
#[derive(Debug, Clone, Default)]
struct CallLog {
    sealed: Vec<Arc<Vec<StepCall>>>,
    tail: Vec<StepCall>,
}

impl CallLog {
    const CHUNK: usize = 256;
    fn push(&mut self, c: StepCall) {
        self.tail.push(c);
        if self.tail.len() == Self::CHUNK {
            self.sealed.push(Arc::new(std::mem::take(&mut self.tail)));
        }
    }
    fn len(&self) -> usize {
        self.sealed.len() * Self::CHUNK + self.tail.len()
    }
    fn iter(&self) -> impl Iterator<Item = &StepCall> {
        self.sealed.iter().flat_map(|c| c.iter()).chain(self.tail.iter())
    }
}

#[derive(Clone)]
pub struct Model {
    setup: Arc<Setup>,
    phase: Phase,
    params: Parameters,
    inputs: [[f64; Input::ALL.len()]; 4],
    nodes: Vec<TireNode>,
    /// The tire states at the previous step's communication point, and that step's size.
    prev: Option<([TireState; 4], f64)>,
    grid: Option<Grid>,
    /// Where the sensors are: the newest communication point they reached.
    sensor_time: f64,
    /// The end of the last successful step (t + h).
    step_end: f64,
    /// Per wheel, the newest reading of each feature.
    features: [[f64; Feature::COUNT]; 4],
    /// Per wheel: airborne, rolling backwards at the last step (logged when it starts).
    conditions: [[bool; 2]; 4],
    /// Every successful step since initialization (fmi2SerializeFMUstate).
    calls: CallLog,
}

impl Model {
    pub fn new(setup: Arc<Setup>) -> Model {
        let d = setup.defaults();
        Model {
            phase: Phase::Instantiated,
            params: Parameters {
                temperature_c: d.temperature_c,
                seed: d.seed,
                spin_angle_input: false,
                preset: d.preset,
                grid: d.grid,
                faults: d.faults,
            },
            inputs: std::array::from_fn(|k| Input::ALL.map(|i| super::vars::input_start(i, d.pressure[k]))),
            nodes: Vec::new(),
            prev: None,
            grid: None,
            sensor_time: 0.0,
            step_end: 0.0,
            features: [[0.0; Feature::COUNT]; 4],
            conditions: [[false; 2]; 4],
            calls: CallLog::default(),
            setup,
        }
    }

    pub fn setup(&self) -> Arc<Setup> {
        Arc::clone(&self.setup)
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// fmi2Reset: back to the state after fmi2Instantiate (start values).
    pub fn reset(&mut self) {
        *self = Model::new(Arc::clone(&self.setup));
    }

    pub fn enter_initialization(&mut self) -> Outcome {
        if self.phase != Phase::Instantiated {
            return Err("fmi2EnterInitializationMode: only right after fmi2Instantiate or fmi2Reset".into());
        }
        self.phase = Phase::Initialization;
        Ok(Vec::new())
    }

    /// Builds the four nodes with the parameters as set.
    pub fn exit_initialization(&mut self) -> Outcome {
        if self.phase != Phase::Initialization {
            return Err("fmi2ExitInitializationMode: only in initialization mode".into());
        }
        let s = Arc::clone(&self.setup);
        let dir = s.dir.join(preset_dir(&self.params.preset));
        let sensor_path = dir.join("sensor.toml");
        let mut sensor = SensorConfig::from_toml_str(&read(&dir, "sensor.toml")?)
            .map_err(|e| format!("{}: {e}", sensor_path.display()))?;
        // The fault parameters replace the preset's rates and seed.
        sensor.faults.seed = self.params.faults.seed;
        for f in FaultRate::ALL {
            f.set(&mut sensor.faults, f.get(&self.params.faults));
        }
        let cascades: Option<[Arc<Cascade>; 2]> =
            crate::scenario::load_estimator(&dir.join("estimator")).map_err(|e| e.to_string())?;
        let mut nodes = Vec::with_capacity(4);
        for w in Wheel::ALL {
            let estimator = cascades.as_ref().map(|c| WheelEstimator::new(Arc::clone(&c[Setup::axle(w)]), w));
            let node =
                TireNode::new(&sensor, s.geometry[Setup::axle(w)], w, self.params.seed as u64, estimator)
                    .map_err(|e| e.to_string())?;
            nodes.push(node);
        }
        self.nodes = nodes;
        self.phase = Phase::Stepping;
        Ok(Vec::new())
    }

    pub fn terminate(&mut self) -> Outcome {
        if self.phase != Phase::Stepping {
            return Err("fmi2Terminate: only after fmi2ExitInitializationMode".into());
        }
        self.phase = Phase::Terminated;
        Ok(Vec::new())
    }

    fn parameters_settable(&self, name: &str) -> Result<(), String> {
        match self.phase {
            Phase::Instantiated | Phase::Initialization => Ok(()),
            _ => Err(format!("{name} is a fixed parameter: set it before fmi2ExitInitializationMode")),
        }
    }

    pub fn set_real(&mut self, vr: u32, v: f64) -> Result<(), String> {
        match RealVar::from_vr(vr) {
            None => Err(format!("no Real variable has value reference {vr}")),
            Some(RealVar::Output(w, o)) => Err(format!("{w}.{} is an output", o.name())),
            Some(RealVar::Temperature) => {
                self.parameters_settable("tire_temperature")?;
                if !(v.is_finite() && (-60.0..=200.0).contains(&v)) {
                    return Err(format!(
                        "tire_temperature = {} degC: expected -60 ..= 200",
                        crate::error::num(v)
                    ));
                }
                self.params.temperature_c = v;
                Ok(())
            }
            Some(RealVar::Grid) => {
                self.parameters_settable("communication_grid")?;
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "communication_grid = {} s: expected >= 0 (0 = the first step's size)",
                        crate::error::num(v)
                    ));
                }
                self.params.grid = v;
                Ok(())
            }
            Some(RealVar::Fault(f)) => {
                let name = format!("faults.{}", f.field());
                self.parameters_settable(&name)?;
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!("{name} = {} 1/s: expected a rate >= 0", crate::error::num(v)));
                }
                f.set(&mut self.params.faults, v);
                Ok(())
            }
            Some(RealVar::Input(w, i)) => {
                if self.phase == Phase::Terminated {
                    return Err(format!("{w}.{}: the instance is terminated", i.name()));
                }
                // Checked by fmi2DoStep, where all of a step's inputs are known.
                self.inputs[w.index()][i as usize] = v;
                Ok(())
            }
        }
    }

    pub fn get_real(&self, vr: u32) -> Result<f64, String> {
        Ok(
            match RealVar::from_vr(vr).ok_or_else(|| format!("no Real variable has value reference {vr}"))? {
                RealVar::Temperature => self.params.temperature_c,
                RealVar::Grid => self.params.grid,
                RealVar::Fault(f) => f.get(&self.params.faults),
                RealVar::Input(w, i) => self.inputs[w.index()][i as usize],
                RealVar::Output(w, o) => self.real_output(w, o),
            },
        )
    }

    fn real_output(&self, w: Wheel, o: RealOutput) -> f64 {
        let k = w.index();
        let Some(node) = self.nodes.get(k) else { return 0.0 };
        let quantity =
            |e: Option<crate::types::Estimate>, q: usize| e.map_or(0.0, |e| [e.alpha, e.fz, e.fx, e.fy][q]);
        match o {
            RealOutput::EstT => node.held().map_or(0.0, |e| e.t),
            RealOutput::Est(q) => quantity(node.held().copied(), q),
            RealOutput::Now(q) => quantity(node.nowcast_at(self.sensor_time), q),
            RealOutput::Feature(f) => self.features[k][f.index()],
            RealOutput::EstGrip => {
                node.held().map_or(0.0, |e| if e.grip.is_finite() { e.grip } else { -1.0 })
            }
        }
    }

    pub fn set_integer(&mut self, vr: u32, v: i32) -> Result<(), String> {
        match IntegerVar::from_vr(vr) {
            None => Err(format!("no Integer variable has value reference {vr}")),
            Some(IntegerVar::Output(w, o)) => Err(format!("{w}.{} is an output", o.name())),
            Some(IntegerVar::Seed) => {
                self.parameters_settable("seed")?;
                if v < 0 {
                    return Err(format!("seed = {v}: expected >= 0"));
                }
                self.params.seed = v;
                Ok(())
            }
            Some(IntegerVar::FaultSeed) => {
                self.parameters_settable("faults.seed")?;
                if v < 0 {
                    return Err(format!("faults.seed = {v}: expected >= 0"));
                }
                self.params.faults.seed = v as u64;
                Ok(())
            }
        }
    }

    pub fn get_integer(&self, vr: u32) -> Result<i32, String> {
        let var =
            IntegerVar::from_vr(vr).ok_or_else(|| format!("no Integer variable has value reference {vr}"))?;
        let count = |n: u64| i32::try_from(n).unwrap_or(i32::MAX);
        Ok(match var {
            IntegerVar::Seed => self.params.seed,
            IntegerVar::FaultSeed => i32::try_from(self.params.faults.seed).unwrap_or(i32::MAX),
            IntegerVar::Output(w, o) => match self.nodes.get(w.index()) {
                None => 0,
                Some(node) => match o {
                    IntegerOutput::Estimates => count(node.estimates_released()),
                    IntegerOutput::Passages => count(node.passages_closed()),
                    IntegerOutput::PassageQuality => i32::from(node.last_quality().0),
                    IntegerOutput::EstQuality => node.held().map_or(0, |e| i32::from(e.quality.0)),
                    IntegerOutput::EstFresh => node
                        .held()
                        .map_or(0, |e| e.fresh.iter().enumerate().map(|(q, &f)| i32::from(f) << q).sum()),
                    IntegerOutput::EstValid => node.held().map_or(0, |e| i32::from(e.validity.valid())),
                    IntegerOutput::EstRegion => {
                        node.held().map_or(0, |e| i32::from(e.validity.region.code()))
                    }
                },
            },
        })
    }

    pub fn set_boolean(&mut self, vr: u32, v: bool) -> Result<(), String> {
        match BooleanVar::from_vr(vr) {
            None => Err(format!("no Boolean variable has value reference {vr}")),
            Some(b) => {
                self.parameters_settable(b.name())?;
                self.params.spin_angle_input = v;
                Ok(())
            }
        }
    }

    pub fn get_boolean(&self, vr: u32) -> Result<bool, String> {
        BooleanVar::from_vr(vr)
            .map(|_| self.params.spin_angle_input)
            .ok_or_else(|| format!("no Boolean variable has value reference {vr}"))
    }

    pub fn set_string(&mut self, vr: u32, v: &str) -> Result<(), String> {
        match StringVar::from_vr(vr) {
            None => Err(format!("no String variable has value reference {vr}")),
            Some(s) => {
                self.parameters_settable(s.name())?;
                if !self.setup.file.presets.iter().any(|p| p == v) {
                    return Err(format!(
                        "sensor_preset = \"{v}\": this FMU carries the estimator of {} (itire fmu --sensor makes others)",
                        self.setup.file.presets.join(", ")
                    ));
                }
                self.params.preset = v.to_string();
                Ok(())
            }
        }
    }

    pub fn get_string(&self, vr: u32) -> Result<&str, String> {
        StringVar::from_vr(vr)
            .map(|_| self.params.preset.as_str())
            .ok_or_else(|| format!("no String variable has value reference {vr}"))
    }

    /// The tire state of wheel `k` at `t` from its inputs, checked; the
    /// car's conditions (airborne, rolling backwards) go to `conditions`
    /// with their messages.
    fn state(
        &self,
        k: usize,
        t: f64,
        prev: Option<&(TireState, f64)>,
        conditions: &mut [Option<String>; 2],
    ) -> Result<TireState, String> {
        let w = Wheel::ALL[k];
        let u = &self.inputs[k];
        let get = |i: Input| u[i as usize];
        for i in Input::ALL {
            if i == Input::SpinAngle && !self.params.spin_angle_input {
                continue;
            }
            if !get(i).is_finite() {
                return Err(format!(
                    "{w}.{} = {}: expected a finite number",
                    i.name(),
                    crate::error::num(get(i))
                ));
            }
        }
        let (fz, vx, omega, pressure) =
            (get(Input::Fz), get(Input::Vx), get(Input::Omega), get(Input::Pressure));
        if pressure <= 0.0 {
            return Err(format!("{w}.pressure = {pressure} Pa: expected > 0"));
        }
        for i in [Input::MuX, Input::MuY] {
            if get(i) < 0.0 {
                return Err(format!(
                    "{w}.{} = {}: expected >= 0 (0 = from the .tir)",
                    i.name(),
                    crate::error::num(get(i))
                ));
            }
        }
        if fz < 0.0 {
            conditions[0] = Some(format!("{w}.Fz = {fz} N < 0 at t = {t} s: read as 0 (airborne)"));
        }
        if omega < 0.0 && vx > 0.0 {
            conditions[1] = Some(format!(
                "{w}.omega = {omega} rad/s < 0 while {w}.vx = {vx} m/s > 0 at t = {t} s: the wheel spins backwards while rolling forward"
            ));
        }
        let spin_angle = if self.params.spin_angle_input {
            get(Input::SpinAngle)
        } else {
            // Backward Euler, as the vehicle integrates its wheels: the new
            // spin rate over the previous step.
            prev.map_or(0.0, |(p, h)| p.spin_angle + omega * h)
        };
        let fz = fz.max(0.0);
        let (alpha, kappa, gamma) = (get(Input::Alpha), get(Input::Kappa), get(Input::Gamma));
        let (mut mu_x, mut mu_y) = (get(Input::MuX), get(Input::MuY));
        if mu_x == 0.0 || mu_y == 0.0 {
            // μ of the vehicle's own tire at this operating point, as the
            // vehicle hands it to the sensor.
            let input = SlipInput { fz, kappa, alpha, gamma, vx: vx.abs(), pressure, omega };
            let out = self.setup.mf[Setup::axle(w)].eval(&input, self.setup.mirrored[k]);
            if mu_x == 0.0 {
                mu_x = out.mu_x;
            }
            if mu_y == 0.0 {
                mu_y = out.mu_y;
            }
        }
        Ok(TireState {
            t,
            fz,
            fx: get(Input::Fx),
            fy: get(Input::Fy),
            alpha,
            kappa,
            gamma,
            vx,
            omega,
            spin_angle,
            pressure,
            mu_x,
            mu_y,
            ..TireState::default()
        })
    }

    /// fmi2DoStep(t, h): the inputs are the tire state at `t`; every node
    /// advances from the previous communication point to `t` (module docs).
    /// An error leaves the instance as it was.
    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome {
        if self.phase != Phase::Stepping {
            return Err("fmi2DoStep: only after fmi2ExitInitializationMode (and before fmi2Terminate)".into());
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(format!(
                "communicationStepSize = {}: expected a finite step > 0",
                crate::error::num(h)
            ));
        }
        if !t.is_finite() {
            return Err(format!(
                "currentCommunicationPoint = {}: expected a finite time",
                crate::error::num(t)
            ));
        }
        let mut grid = match self.grid {
            Some(g) => g,
            None => {
                Grid { start: t, step: if self.params.grid > 0.0 { self.params.grid } else { h }, next: 0 }
            }
        };
        let k = grid.index_of(t)?;
        if k != grid.next {
            return Err(format!(
                "currentCommunicationPoint = {t} s: expected {} s (the previous point plus its step)",
                grid.at(grid.next)
            ));
        }
        let m = grid.steps_in(h)?;
        let t_grid = grid.at(k);
        let mut conditions = [[None, None], [None, None], [None, None], [None, None]];
        let mut states = [TireState::default(); 4];
        for (k, s) in states.iter_mut().enumerate() {
            let prev = self.prev.as_ref().map(|(p, h)| (p[k], *h));
            *s = self.state(k, t_grid, prev.as_ref(), &mut conditions[k])?;
        }
        if let Some((prev, _)) = &self.prev {
            for (k, node) in self.nodes.iter_mut().enumerate() {
                for p in node.advance(&prev[k], &states[k], self.params.temperature_c) {
                    for f in Feature::ALL {
                        if let Some(v) = p.features.get(f) {
                            self.features[k][f.index()] = v;
                        }
                    }
                }
            }
        }
        // The car's conditions are logged when they start.
        let mut messages = Vec::new();
        for (w, c) in conditions.into_iter().enumerate() {
            for (j, message) in c.into_iter().enumerate() {
                let now = message.is_some();
                if let Some(text) = message.filter(|_| !self.conditions[w][j]) {
                    messages.push(text);
                }
                self.conditions[w][j] = now;
            }
        }
        grid.next = k + m;
        // The step the spin angle integrates over: m grid steps (the
        // vehicle's own dt at m = 1).
        let h_grid = m as f64 * grid.step;
        self.calls.push(StepCall { t, h, inputs: self.inputs });
        self.grid = Some(grid);
        self.prev = Some((states, h_grid));
        self.sensor_time = t_grid;
        self.step_end = grid.at(grid.next);
        Ok(messages)
    }

    /// The end of the last successful step (fmi2GetRealStatus(fmi2LastSuccessfulTime)).
    pub fn last_successful_time(&self) -> f64 {
        self.step_end
    }

    /// The state as bytes (fmi2SerializeFMUstate): the GUID, the
    /// parameters, the phase, the inputs as set, and every successful step
    /// call since initialization with its inputs. [`Self::deserialize`]
    /// replays the calls, so the restored instance continues bit for bit
    /// (the node is deterministic); its size and load time grow with the steps taken.
    pub fn serialize(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(64 + self.calls.len() * (16 + 8 * 48));
        b.extend_from_slice(STATE_MAGIC);
        put_str(&mut b, &self.setup.file.guid);
        let p = &self.params;
        b.extend_from_slice(&p.temperature_c.to_le_bytes());
        b.extend_from_slice(&p.seed.to_le_bytes());
        b.push(u8::from(p.spin_angle_input));
        put_str(&mut b, &p.preset);
        b.extend_from_slice(&p.grid.to_le_bytes());
        b.extend_from_slice(&p.faults.seed.to_le_bytes());
        for f in FaultRate::ALL {
            b.extend_from_slice(&f.get(&p.faults).to_le_bytes());
        }
        b.push(match self.phase {
            Phase::Instantiated => 0,
            Phase::Initialization => 1,
            Phase::Stepping => 2,
            Phase::Terminated => 3,
        });
        let put_inputs = |b: &mut Vec<u8>, u: &[[f64; Input::ALL.len()]; 4]| {
            for v in u.iter().flatten() {
                b.extend_from_slice(&v.to_le_bytes());
            }
        };
        put_inputs(&mut b, &self.inputs);
        b.extend_from_slice(&(self.calls.len() as u64).to_le_bytes());
        for c in self.calls.iter() {
            b.extend_from_slice(&c.t.to_le_bytes());
            b.extend_from_slice(&c.h.to_le_bytes());
            put_inputs(&mut b, &c.inputs);
        }
        b
    }

    /// An instance of `setup` in the state [`Self::serialize`] wrote.
    pub fn deserialize(setup: Arc<Setup>, bytes: &[u8]) -> Result<Model, String> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(STATE_MAGIC.len())? != STATE_MAGIC {
            return Err("not a serialized state of this FMU (no itire state header)".into());
        }
        let guid = r.string()?;
        if guid != setup.file.guid {
            return Err(format!("the state is of the FMU `{guid}`, not of this one `{}`", setup.file.guid));
        }
        let mut m = Model::new(setup);
        let temperature = r.f64()?;
        let seed = i32::from_le_bytes(r.array()?);
        let spin = r.take(1)?[0] != 0;
        let preset = r.string()?;
        let grid = r.f64()?;
        let fault_seed = u64::from_le_bytes(r.array()?);
        let mut rates = [0.0; 4];
        for v in &mut rates {
            *v = r.f64()?;
        }
        let phase = r.take(1)?[0];
        let inputs = r.inputs()?;
        let n = u64::from_le_bytes(r.array()?);
        // The parameters go through the setters: a state cannot carry what a host could not set.
        m.set_real(RealVar::Temperature.vr(), temperature)?;
        m.set_integer(IntegerVar::Seed.vr(), seed)?;
        m.set_boolean(BooleanVar::SpinAngleInput.vr(), spin)?;
        m.set_string(StringVar::SensorPreset.vr(), &preset)?;
        m.set_real(RealVar::Grid.vr(), grid)?;
        m.set_integer(
            IntegerVar::FaultSeed.vr(),
            i32::try_from(fault_seed).map_err(|_| "faults.seed out of range")?,
        )?;
        for (f, v) in FaultRate::ALL.into_iter().zip(rates) {
            m.set_real(RealVar::Fault(f).vr(), v)?;
        }
        if phase > 3 || (phase < 2 && n > 0) {
            return Err(format!("serialized state: phase {phase} with {n} steps"));
        }
        if phase >= 1 {
            m.enter_initialization()?;
        }
        if phase >= 2 {
            m.exit_initialization()?;
            for _ in 0..n {
                let (t, h) = (r.f64()?, r.f64()?);
                m.inputs = r.inputs()?;
                m.do_step(t, h).map_err(|e| format!("serialized state: replaying a step: {e}"))?;
            }
        }
        if r.at != bytes.len() {
            return Err(format!("serialized state: {} bytes after its end", bytes.len() - r.at));
        }
        m.inputs = inputs;
        if phase == 3 {
            m.phase = Phase::Terminated;
        }
        Ok(m)
    }

    /// The nodes (bench, tests).
    pub fn nodes(&self) -> &[TireNode] {
        &self.nodes
    }
}

const STATE_MAGIC: &[u8; 16] = b"itire-fmu-state1";

fn put_str(b: &mut Vec<u8>, s: &str) {
    b.extend_from_slice(&(s.len() as u32).to_le_bytes());
    b.extend_from_slice(s.as_bytes());
}

/// Reads a serialized state; every read checks the length.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            format!(
                "serialized state: truncated ({} bytes, wanted {} more at {})",
                self.bytes.len(),
                n,
                self.at
            )
        })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    fn string(&mut self) -> Result<String, String> {
        let n = u32::from_le_bytes(self.array()?) as usize;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| "serialized state: a string is not UTF-8".into())
    }
    fn inputs(&mut self) -> Result<[[f64; Input::ALL.len()]; 4], String> {
        let mut u = [[0.0; Input::ALL.len()]; 4];
        for v in u.iter_mut().flatten() {
            *v = self.f64()?;
        }
        Ok(u)
    }
}
