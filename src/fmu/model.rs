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

use crate::estimator::cascade::{Cascade, WheelEstimator};
use crate::node::TireNode;
use crate::sensor::{SensorConfig, TireGeometry};
use crate::tire::{MagicFormula, MfOptions, Side, SlipInput, TireParams};
use crate::types::{Feature, TireState, Wheel};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::vars::{BooleanVar, Defaults, Input, IntegerOutput, IntegerVar, RealOutput, RealVar, StringVar};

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
}

pub const SETUP_FORMAT: &str = "itire-fmu-1";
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

/// A call's result: the warnings to log, or the error.
pub type Outcome = Result<Vec<String>, String>;

pub struct Model {
    setup: Arc<Setup>,
    phase: Phase,
    temperature_c: f64,
    seed: i32,
    spin_angle_input: bool,
    preset: String,
    inputs: [[f64; Input::ALL.len()]; 4],
    nodes: Vec<TireNode>,
    /// The tire states at the previous step's communication point, and that step's size.
    prev: Option<([TireState; 4], f64)>,
    /// Where the sensors are: the newest communication point they reached.
    sensor_time: f64,
    /// The end of the last successful step (t + h).
    step_end: f64,
    /// Per wheel, the newest reading of each feature.
    features: [[f64; Feature::COUNT]; 4],
}

impl Model {
    pub fn new(setup: Arc<Setup>) -> Model {
        let d = setup.defaults();
        Model {
            phase: Phase::Instantiated,
            temperature_c: d.temperature_c,
            seed: d.seed,
            spin_angle_input: false,
            preset: d.preset,
            inputs: std::array::from_fn(|k| Input::ALL.map(|i| super::vars::input_start(i, d.pressure[k]))),
            nodes: Vec::new(),
            prev: None,
            sensor_time: 0.0,
            step_end: 0.0,
            features: [[0.0; Feature::COUNT]; 4],
            setup,
        }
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
        let dir = s.dir.join(preset_dir(&self.preset));
        let sensor_path = dir.join("sensor.toml");
        let sensor = SensorConfig::from_toml_str(&read(&dir, "sensor.toml")?)
            .map_err(|e| format!("{}: {e}", sensor_path.display()))?;
        let cascades: Option<[Arc<Cascade>; 2]> =
            crate::scenario::load_estimator(&dir.join("estimator")).map_err(|e| e.to_string())?;
        let mut nodes = Vec::with_capacity(4);
        for w in Wheel::ALL {
            let estimator = cascades.as_ref().map(|c| WheelEstimator::new(Arc::clone(&c[Setup::axle(w)]), w));
            let node = TireNode::new(&sensor, s.geometry[Setup::axle(w)], w, self.seed as u64, estimator)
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
                self.temperature_c = v;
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
                RealVar::Temperature => self.temperature_c,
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
                self.seed = v;
                Ok(())
            }
        }
    }

    pub fn get_integer(&self, vr: u32) -> Result<i32, String> {
        let var =
            IntegerVar::from_vr(vr).ok_or_else(|| format!("no Integer variable has value reference {vr}"))?;
        let count = |n: u64| i32::try_from(n).unwrap_or(i32::MAX);
        Ok(match var {
            IntegerVar::Seed => self.seed,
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
                self.spin_angle_input = v;
                Ok(())
            }
        }
    }

    pub fn get_boolean(&self, vr: u32) -> Result<bool, String> {
        BooleanVar::from_vr(vr)
            .map(|_| self.spin_angle_input)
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
                self.preset = v.to_string();
                Ok(())
            }
        }
    }

    pub fn get_string(&self, vr: u32) -> Result<&str, String> {
        StringVar::from_vr(vr)
            .map(|_| self.preset.as_str())
            .ok_or_else(|| format!("no String variable has value reference {vr}"))
    }

    /// The tire state of wheel `k` at `t` from its inputs, checked; warnings
    /// go to `warnings`.
    fn state(
        &self,
        k: usize,
        t: f64,
        prev: Option<&(TireState, f64)>,
        warnings: &mut Vec<String>,
    ) -> Result<TireState, String> {
        let w = Wheel::ALL[k];
        let u = &self.inputs[k];
        let get = |i: Input| u[i as usize];
        for i in Input::ALL {
            if i == Input::SpinAngle && !self.spin_angle_input {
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
            warnings.push(format!("{w}.Fz = {fz} N < 0: read as 0 (airborne)"));
        }
        if omega < 0.0 && vx > 0.0 {
            warnings.push(format!(
                "{w}.omega = {omega} rad/s < 0 while {w}.vx = {vx} m/s > 0: the wheel spins backwards while rolling forward"
            ));
        }
        let spin_angle = if self.spin_angle_input {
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
        if let Some((prev, h_prev)) = &self.prev {
            let expected = prev[0].t + h_prev;
            if (t - expected).abs() > 1e-9 * expected.abs().max(1.0) {
                return Err(format!(
                    "currentCommunicationPoint = {t} s: expected {expected} s (the previous point plus its step)"
                ));
            }
        }
        let mut warnings = Vec::new();
        let mut states = [TireState::default(); 4];
        for (k, s) in states.iter_mut().enumerate() {
            let prev = self.prev.as_ref().map(|(p, h)| (p[k], *h));
            *s = self.state(k, t, prev.as_ref(), &mut warnings)?;
        }
        if let Some((prev, _)) = &self.prev {
            for (k, node) in self.nodes.iter_mut().enumerate() {
                for p in node.advance(&prev[k], &states[k], self.temperature_c) {
                    for f in Feature::ALL {
                        if let Some(v) = p.features.get(f) {
                            self.features[k][f.index()] = v;
                        }
                    }
                }
            }
        }
        self.prev = Some((states, h));
        self.sensor_time = t;
        self.step_end = t + h;
        Ok(warnings)
    }

    /// The end of the last successful step (fmi2GetRealStatus(fmi2LastSuccessfulTime)).
    pub fn last_successful_time(&self) -> f64 {
        self.step_end
    }

    /// The nodes (bench, tests).
    pub fn nodes(&self) -> &[TireNode] {
        &self.nodes
    }
}
