//! The FMU's variables, in one table: `modelDescription.xml`, the
//! `fmi2Get*`/`fmi2Set*` value references and `docs/fmu.md` all read it, so
//! a name, unit or value reference cannot drift between them.
//!
//! Value references: per wheel `k` (L1, R1, L2, R2 = 0..3) a block of 64
//! (`64·k + i`: inputs 0…11, real outputs 16…33, integer outputs 40…46);
//! the instance-wide parameters from 1000. Each value reference names one
//! variable (unique across types, as FMI 3.0 requires).

use crate::types::{Feature, Wheel};

/// An input of one wheel, per time step (ISO-W, SI).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    Fz,
    Fx,
    Fy,
    Alpha,
    Kappa,
    Gamma,
    Omega,
    Vx,
    Pressure,
    MuX,
    MuY,
    SpinAngle,
}

impl Input {
    pub const ALL: [Input; 12] = [
        Input::Fz,
        Input::Fx,
        Input::Fy,
        Input::Alpha,
        Input::Kappa,
        Input::Gamma,
        Input::Omega,
        Input::Vx,
        Input::Pressure,
        Input::MuX,
        Input::MuY,
        Input::SpinAngle,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Input::Fz => "Fz",
            Input::Fx => "Fx",
            Input::Fy => "Fy",
            Input::Alpha => "alpha",
            Input::Kappa => "kappa",
            Input::Gamma => "gamma",
            Input::Omega => "omega",
            Input::Vx => "vx",
            Input::Pressure => "pressure",
            Input::MuX => "mu_x",
            Input::MuY => "mu_y",
            Input::SpinAngle => "spin_angle",
        }
    }
    pub fn unit(self) -> Option<&'static str> {
        match self {
            Input::Fz | Input::Fx | Input::Fy => Some("N"),
            Input::Alpha | Input::Gamma | Input::SpinAngle => Some("rad"),
            Input::Omega => Some("rad/s"),
            Input::Vx => Some("m/s"),
            Input::Pressure => Some("Pa"),
            Input::Kappa | Input::MuX | Input::MuY => None,
        }
    }
    pub fn description(self) -> &'static str {
        match self {
            Input::Fz => "vertical load (>= 0; 0 = airborne)",
            Input::Fx => "longitudinal force, ISO-W",
            Input::Fy => "lateral force, ISO-W",
            Input::Alpha => "slip angle, ISO-W (tan alpha = Vcy/|Vcx|)",
            Input::Kappa => "longitudinal slip ratio",
            Input::Gamma => "inclination angle, ISO-W",
            Input::Omega => "wheel spin rate (> 0 rolling forward)",
            Input::Vx => "wheel-centre speed along the wheel heading",
            Input::Pressure => "inflation pressure (start: the vehicle file's)",
            Input::MuX => {
                "longitudinal friction coefficient Dx/Fz; 0 = the vehicle's .tir at this operating point"
            }
            Input::MuY => {
                "lateral friction coefficient Dy/Fz; 0 = the vehicle's .tir at this operating point"
            }
            Input::SpinAngle => "wheel spin angle (read only when spin_angle_input = true)",
        }
    }
    fn index(self) -> u32 {
        self as u32
    }
}

/// A real output of one wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RealOutput {
    /// The instant the held estimate describes.
    EstT,
    Est(usize),
    Now(usize),
    Feature(Feature),
    /// The held estimate's friction utilization.
    EstGrip,
}

const QUANTITIES: [(&str, Option<&str>); 4] =
    [("alpha", Some("rad")), ("Fz", Some("N")), ("Fx", Some("N")), ("Fy", Some("N"))];

impl RealOutput {
    pub fn all() -> Vec<RealOutput> {
        let mut v = vec![RealOutput::EstT];
        v.extend((0..4).map(RealOutput::Est));
        v.extend((0..4).map(RealOutput::Now));
        v.extend(Feature::ALL.map(RealOutput::Feature));
        v.push(RealOutput::EstGrip);
        v
    }
    fn index(self) -> u32 {
        match self {
            RealOutput::EstT => 0,
            RealOutput::Est(q) => 1 + q as u32,
            RealOutput::Now(q) => 5 + q as u32,
            RealOutput::Feature(f) => 9 + f.index() as u32,
            RealOutput::EstGrip => 17,
        }
    }
    fn from_index(i: u32) -> Option<RealOutput> {
        Some(match i {
            0 => RealOutput::EstT,
            1..=4 => RealOutput::Est(i as usize - 1),
            5..=8 => RealOutput::Now(i as usize - 5),
            9..=16 => RealOutput::Feature(Feature::ALL[i as usize - 9]),
            17 => RealOutput::EstGrip,
            _ => return None,
        })
    }
    pub fn name(self) -> String {
        match self {
            RealOutput::EstT => "est.t".into(),
            RealOutput::Est(q) => format!("est.{}", QUANTITIES[q].0),
            RealOutput::Now(q) => format!("now.{}", QUANTITIES[q].0),
            RealOutput::Feature(f) => format!("feature.{}", f.name()),
            RealOutput::EstGrip => "est.grip".into(),
        }
    }
    pub fn unit(self) -> Option<&'static str> {
        match self {
            RealOutput::EstT => Some("s"),
            RealOutput::Est(q) | RealOutput::Now(q) => QUANTITIES[q].1,
            RealOutput::Feature(_) => Some("ue"),
            RealOutput::EstGrip => None,
        }
    }
    pub fn description(self) -> String {
        match self {
            RealOutput::EstT => "instant the held estimate describes (0 before the first estimate)".into(),
            RealOutput::Est(q) => {
                format!("held estimate of {} (the newest; 0 before the first)", QUANTITIES[q].0)
            }
            RealOutput::Now(q) => {
                format!("now-cast of {} at the sensor's time (0 before the first estimate)", QUANTITIES[q].0)
            }
            RealOutput::Feature(f) => {
                format!("feature {} of the newest passage that gave it (0 before)", f.name())
            }
            RealOutput::EstGrip => "friction utilization of the held estimate, |F|/(mu_ref Fz) with the rig's \
                                    friction (0 before the first estimate, -1 without a grip model; docs/fmu.md)"
                .into(),
        }
    }
}

/// An integer output of one wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegerOutput {
    Estimates,
    Passages,
    PassageQuality,
    EstQuality,
    EstFresh,
    EstValid,
    EstRegion,
}

impl IntegerOutput {
    pub const ALL: [IntegerOutput; 7] = [
        IntegerOutput::Estimates,
        IntegerOutput::Passages,
        IntegerOutput::PassageQuality,
        IntegerOutput::EstQuality,
        IntegerOutput::EstFresh,
        IntegerOutput::EstValid,
        IntegerOutput::EstRegion,
    ];
    pub fn name(self) -> &'static str {
        match self {
            IntegerOutput::Estimates => "estimates",
            IntegerOutput::Passages => "passages",
            IntegerOutput::PassageQuality => "quality",
            IntegerOutput::EstQuality => "est.quality",
            IntegerOutput::EstFresh => "est.fresh",
            IntegerOutput::EstValid => "est.valid",
            IntegerOutput::EstRegion => "est.region",
        }
    }
    pub fn description(self) -> &'static str {
        match self {
            IntegerOutput::Estimates => "estimates released so far (a new one arrived when it grows)",
            IntegerOutput::Passages => "gauge passages closed so far",
            IntegerOutput::PassageQuality => "quality flags of the last passage (bit set, docs/fmu.md)",
            IntegerOutput::EstQuality => "quality flags of the held estimate (bit set, docs/fmu.md)",
            IntegerOutput::EstFresh => {
                "which quantities of the held estimate bring news: bit 0 alpha, 1 Fz, 2 Fx, 3 Fy (docs/fmu.md)"
            }
            IntegerOutput::EstValid => {
                "1: the held estimate is inside the estimator's calibration and below the force peak (docs/fmu.md)"
            }
            IntegerOutput::EstRegion => {
                "slip region of the held estimate: 0 unknown, 1 below, 2 near, 3 at or past the force peak"
            }
        }
    }
    fn index(self) -> u32 {
        self as u32
    }
}

/// A gauge fault kind of `[sensor.faults]` whose rate is a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultRate {
    Dropout,
    Spike,
    Saturation,
    Stuck,
}

impl FaultRate {
    pub const ALL: [FaultRate; 4] =
        [FaultRate::Dropout, FaultRate::Spike, FaultRate::Saturation, FaultRate::Stuck];
    /// The field of `[sensor.faults]` (and the parameter's name after `faults.`).
    pub fn field(self) -> &'static str {
        match self {
            FaultRate::Dropout => "dropout_rate",
            FaultRate::Spike => "spike_rate",
            FaultRate::Saturation => "saturation_rate",
            FaultRate::Stuck => "stuck_rate",
        }
    }
    pub fn description(self) -> &'static str {
        match self {
            FaultRate::Dropout => "dropout bursts per second and gauge (samples missing; quality bit 8)",
            FaultRate::Spike => "single-sample spikes per second and gauge (quality bit 32 when rejected)",
            FaultRate::Saturation => "ADC saturation bursts per second and gauge (quality bit 4)",
            FaultRate::Stuck => "stuck-gauge episodes per second and gauge (quality bit 16)",
        }
    }
    pub fn get(self, f: &crate::sensor::config::FaultConfig) -> f64 {
        match self {
            FaultRate::Dropout => f.dropout_rate,
            FaultRate::Spike => f.spike_rate,
            FaultRate::Saturation => f.saturation_rate,
            FaultRate::Stuck => f.stuck_rate,
        }
    }
    pub fn set(self, f: &mut crate::sensor::config::FaultConfig, v: f64) {
        match self {
            FaultRate::Dropout => f.dropout_rate = v,
            FaultRate::Spike => f.spike_rate = v,
            FaultRate::Saturation => f.saturation_rate = v,
            FaultRate::Stuck => f.stuck_rate = v,
        }
    }
}

/// Which variable a value reference names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RealVar {
    Input(Wheel, Input),
    Output(Wheel, RealOutput),
    /// Parameter: tire and DAQ temperature \[°C].
    Temperature,
    /// Parameter: the step of the communication-point grid \[s] (0 = the first step's size).
    Grid,
    /// Parameter: a `[sensor.faults]` rate \[1/s].
    Fault(FaultRate),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegerVar {
    Output(Wheel, IntegerOutput),
    /// Parameter: the seed of the noise streams.
    Seed,
    /// Parameter: the seed of the fault streams (`[sensor.faults] seed`).
    FaultSeed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BooleanVar {
    /// Parameter: take the spin angle from the `spin_angle` inputs instead of
    /// integrating ω.
    SpinAngleInput,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StringVar {
    SensorPreset,
}

const WHEEL_BLOCK: u32 = 64;
const OUTPUT_BASE: u32 = 16;
/// Integer outputs after the real ones: every value reference names one
/// variable of one type (FMI 3.0 needs that; FMI 2.0 allows it).
const INTEGER_OUTPUT_BASE: u32 = 40;
const GLOBAL: u32 = 1000;
const SEED: u32 = GLOBAL + 1;
const SPIN_ANGLE_INPUT: u32 = GLOBAL + 2;
const SENSOR_PRESET: u32 = GLOBAL + 3;
const GRID: u32 = GLOBAL + 4;
const FAULT_SEED: u32 = GLOBAL + 5;
const FAULT_RATES: u32 = GLOBAL + 6;

fn wheel_of(vr: u32) -> Option<(Wheel, u32)> {
    let k = vr / WHEEL_BLOCK;
    (k < 4).then(|| (Wheel::ALL[k as usize], vr % WHEEL_BLOCK))
}

impl RealVar {
    pub fn vr(self) -> u32 {
        match self {
            RealVar::Input(w, i) => WHEEL_BLOCK * w.index() as u32 + i.index(),
            RealVar::Output(w, o) => WHEEL_BLOCK * w.index() as u32 + OUTPUT_BASE + o.index(),
            RealVar::Temperature => GLOBAL,
            RealVar::Grid => GRID,
            RealVar::Fault(f) => FAULT_RATES + f as u32,
        }
    }
    pub fn from_vr(vr: u32) -> Option<RealVar> {
        match vr {
            GLOBAL => return Some(RealVar::Temperature),
            GRID => return Some(RealVar::Grid),
            v if (FAULT_RATES..FAULT_RATES + FaultRate::ALL.len() as u32).contains(&v) => {
                return Some(RealVar::Fault(FaultRate::ALL[(v - FAULT_RATES) as usize]));
            }
            _ => {}
        }
        let (w, i) = wheel_of(vr)?;
        if i < OUTPUT_BASE {
            Input::ALL.get(i as usize).map(|&inp| RealVar::Input(w, inp))
        } else if i < INTEGER_OUTPUT_BASE {
            RealOutput::from_index(i - OUTPUT_BASE).map(|o| RealVar::Output(w, o))
        } else {
            None
        }
    }
    pub fn name(self) -> String {
        match self {
            RealVar::Input(w, i) => format!("{w}.{}", i.name()),
            RealVar::Output(w, o) => format!("{w}.{}", o.name()),
            RealVar::Temperature => "tire_temperature".into(),
            RealVar::Grid => "communication_grid".into(),
            RealVar::Fault(f) => format!("faults.{}", f.field()),
        }
    }
}

impl IntegerVar {
    pub fn vr(self) -> u32 {
        match self {
            IntegerVar::Output(w, o) => WHEEL_BLOCK * w.index() as u32 + INTEGER_OUTPUT_BASE + o.index(),
            IntegerVar::Seed => SEED,
            IntegerVar::FaultSeed => FAULT_SEED,
        }
    }
    pub fn from_vr(vr: u32) -> Option<IntegerVar> {
        match vr {
            SEED => return Some(IntegerVar::Seed),
            FAULT_SEED => return Some(IntegerVar::FaultSeed),
            _ => {}
        }
        let (w, i) = wheel_of(vr)?;
        let o = *IntegerOutput::ALL.get(i.checked_sub(INTEGER_OUTPUT_BASE)? as usize)?;
        Some(IntegerVar::Output(w, o))
    }
    pub fn name(self) -> String {
        match self {
            IntegerVar::Output(w, o) => format!("{w}.{}", o.name()),
            IntegerVar::Seed => "seed".into(),
            IntegerVar::FaultSeed => "faults.seed".into(),
        }
    }
}

impl BooleanVar {
    pub fn vr(self) -> u32 {
        SPIN_ANGLE_INPUT
    }
    pub fn from_vr(vr: u32) -> Option<BooleanVar> {
        (vr == SPIN_ANGLE_INPUT).then_some(BooleanVar::SpinAngleInput)
    }
    pub fn name(self) -> &'static str {
        "spin_angle_input"
    }
}

impl StringVar {
    pub fn vr(self) -> u32 {
        SENSOR_PRESET
    }
    pub fn from_vr(vr: u32) -> Option<StringVar> {
        (vr == SENSOR_PRESET).then_some(StringVar::SensorPreset)
    }
    pub fn name(self) -> &'static str {
        "sensor_preset"
    }
}

/// Where a variable sits in the FMI sense.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
}

/// A variable's type and start value (inputs and parameters have one).
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(Option<f64>),
    Integer(Option<i32>),
    Boolean(bool),
    String(String),
}

/// One row of the variable table.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub causality: Causality,
    pub start: Start,
    pub unit: Option<&'static str>,
    pub description: String,
}

/// What the start values depend on.
#[derive(Debug, Clone)]
pub struct Defaults {
    /// Inflation pressure per wheel \[Pa].
    pub pressure: [f64; 4],
    pub temperature_c: f64,
    pub seed: i32,
    pub preset: String,
    /// The presets whose estimator this FMU carries.
    pub presets: Vec<String>,
    /// The communication grid's step \[s] (the vehicle's step).
    pub grid: f64,
    /// The default preset's `[sensor.faults]`.
    pub faults: crate::sensor::config::FaultConfig,
}

/// Start value of a wheel's input.
pub fn input_start(input: Input, pressure: f64) -> f64 {
    match input {
        Input::Pressure => pressure,
        _ => 0.0,
    }
}

/// Every variable, in the order of `<ModelVariables>`.
pub fn table(d: &Defaults) -> Vec<Var> {
    let mut v = Vec::new();
    for w in Wheel::ALL {
        for i in Input::ALL {
            v.push(Var {
                name: RealVar::Input(w, i).name(),
                vr: RealVar::Input(w, i).vr(),
                causality: Causality::Input,
                start: Start::Real(Some(input_start(i, d.pressure[w.index()]))),
                unit: i.unit(),
                description: format!("{w}: {}", i.description()),
            });
        }
    }
    for w in Wheel::ALL {
        for o in RealOutput::all() {
            v.push(Var {
                name: RealVar::Output(w, o).name(),
                vr: RealVar::Output(w, o).vr(),
                causality: Causality::Output,
                start: Start::Real(None),
                unit: o.unit(),
                description: format!("{w}: {}", o.description()),
            });
        }
        for o in IntegerOutput::ALL {
            v.push(Var {
                name: IntegerVar::Output(w, o).name(),
                vr: IntegerVar::Output(w, o).vr(),
                causality: Causality::Output,
                start: Start::Integer(None),
                unit: None,
                description: format!("{w}: {}", o.description()),
            });
        }
    }
    v.push(Var {
        name: RealVar::Temperature.name(),
        vr: RealVar::Temperature.vr(),
        causality: Causality::Parameter,
        start: Start::Real(Some(d.temperature_c)),
        unit: Some("degC"),
        description: "tire and DAQ temperature".into(),
    });
    v.push(Var {
        name: IntegerVar::Seed.name(),
        vr: IntegerVar::Seed.vr(),
        causality: Causality::Parameter,
        start: Start::Integer(Some(d.seed)),
        unit: None,
        description: "seed of the sensor noise streams (itire run --seed)".into(),
    });
    v.push(Var {
        name: RealVar::Grid.name(),
        vr: RealVar::Grid.vr(),
        causality: Causality::Parameter,
        start: Start::Real(Some(d.grid)),
        unit: Some("s"),
        description: "step of the communication-point grid: every point is start + k*grid (to 1e-3 grid); \
                      0 = the first communication step's size (docs/fmu.md)"
            .into(),
    });
    v.push(Var {
        name: IntegerVar::FaultSeed.name(),
        vr: IntegerVar::FaultSeed.vr(),
        causality: Causality::Parameter,
        start: Start::Integer(Some(i32::try_from(d.faults.seed).unwrap_or(i32::MAX))),
        unit: None,
        description: "seed of the gauge fault streams ([sensor.faults] seed)".into(),
    });
    for f in FaultRate::ALL {
        v.push(Var {
            name: RealVar::Fault(f).name(),
            vr: RealVar::Fault(f).vr(),
            causality: Causality::Parameter,
            start: Start::Real(Some(f.get(&d.faults))),
            unit: Some("1/s"),
            description: format!("[sensor.faults] {}: {}", f.field(), f.description()),
        });
    }
    v.push(Var {
        name: BooleanVar::SpinAngleInput.name().into(),
        vr: BooleanVar::SpinAngleInput.vr(),
        causality: Causality::Parameter,
        start: Start::Boolean(false),
        unit: None,
        description: "true: read the spin angle from the <wheel>.spin_angle inputs; false: integrate omega"
            .into(),
    });
    v.push(Var {
        name: StringVar::SensorPreset.name().into(),
        vr: StringVar::SensorPreset.vr(),
        causality: Causality::Parameter,
        start: Start::String(d.preset.clone()),
        unit: None,
        description: format!("sensor preset and its calibrated estimator: {}", d.presets.join(" or ")),
    });
    v
}

/// The units the table uses, with their SI base units (`<UnitDefinitions>`).
pub const UNITS: [(&str, &str); 9] = [
    ("1/s", r#"s="-1""#),
    ("N", r#"kg="1" m="1" s="-2""#),
    ("rad", r#"rad="1""#),
    ("rad/s", r#"s="-1" rad="1""#),
    ("m/s", r#"m="1" s="-1""#),
    ("Pa", r#"kg="1" m="-1" s="-2""#),
    ("s", r#"s="1""#),
    ("degC", r#"K="1" offset="273.15""#),
    ("ue", r#"factor="1e-06""#),
];
