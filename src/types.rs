//! The shared vocabulary of the testbed (DESIGN.md): wheels, the truth a tire
//! produces each step (`TireState`), what a gauge passage yields (`Features`),
//! and what the estimator says (`Estimate`). SI units throughout; tire forces in
//! the ISO-W contact frame (x forward, y left, z up).

use serde::{Deserialize, Serialize};

/// A speed [km/h] as it names things (sweep table keys, recording files):
/// `80` for a whole number, `80.5` otherwise.
pub fn speed_key(kmh: f64) -> String {
    if kmh.fract() == 0.0 { format!("{}", kmh as i64) } else { format!("{kmh}") }
}

/// Wheel positions as in the seed: L1 front left, R1 front right, L2 rear
/// left, R2 rear right. The discriminant is the index used in per-wheel arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Wheel {
    L1 = 0,
    R1 = 1,
    L2 = 2,
    R2 = 3,
}

impl Wheel {
    pub const ALL: [Wheel; 4] = [Wheel::L1, Wheel::R1, Wheel::L2, Wheel::R2];

    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        match self {
            Wheel::L1 => "L1",
            Wheel::R1 => "R1",
            Wheel::L2 => "L2",
            Wheel::R2 => "R2",
        }
    }
    pub fn is_front(self) -> bool {
        matches!(self, Wheel::L1 | Wheel::R1)
    }
    pub fn is_left(self) -> bool {
        matches!(self, Wheel::L1 | Wheel::L2)
    }
    pub fn from_name(s: &str) -> Option<Wheel> {
        Wheel::ALL.into_iter().find(|w| w.name().eq_ignore_ascii_case(s))
    }
}

impl std::fmt::Display for Wheel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The truth of one tire at one instant, as the Magic Formula computed it.
/// Slip angle convention (ISO-W): tan α = Vcy / |Vcx|, so with ISO-fitted
/// files (PKY1 < 0) a positive α gives a negative Fy.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TireState {
    /// Time \[s].
    pub t: f64,
    /// Vertical load \[N] (≥ 0).
    pub fz: f64,
    /// Longitudinal force \[N], ISO-W.
    pub fx: f64,
    /// Lateral force \[N], ISO-W.
    pub fy: f64,
    /// Aligning moment [N·m].
    pub mz: f64,
    /// Rolling resistance moment [N·m].
    pub my: f64,
    /// Slip angle \[rad] (the lagged one the forces were computed from).
    pub alpha: f64,
    /// Longitudinal slip ratio [-].
    pub kappa: f64,
    /// Inclination (camber) angle \[rad].
    pub gamma: f64,
    /// Wheel-centre velocity along the wheel heading [m/s].
    pub vx: f64,
    /// Wheel-centre velocity across the wheel heading [m/s].
    pub vy: f64,
    /// Spin rate [rad/s].
    pub omega: f64,
    /// Spin angle of the wheel \[rad], the encoder angle (unwrapped).
    pub spin_angle: f64,
    /// Road-wheel steer angle \[rad].
    pub steer: f64,
    /// Effective rolling radius \[m].
    pub re: f64,
    /// Inflation pressure \[Pa].
    pub pressure: f64,
    /// Friction coefficients the MF used at this load (Dx/Fz, Dy/Fz).
    pub mu_x: f64,
    pub mu_y: f64,
}

impl TireState {
    /// The state at `t` between `a` and `b`: every field linear in time,
    /// the weight clamped to [0, 1] (`b` when both share an instant).
    pub fn lerp(a: &TireState, b: &TireState, t: f64) -> TireState {
        let dt = b.t - a.t;
        let w = if dt > 0.0 { ((t - a.t) / dt).clamp(0.0, 1.0) } else { 1.0 };
        let l = |x: f64, y: f64| x + w * (y - x);
        TireState {
            t,
            fz: l(a.fz, b.fz),
            fx: l(a.fx, b.fx),
            fy: l(a.fy, b.fy),
            mz: l(a.mz, b.mz),
            my: l(a.my, b.my),
            alpha: l(a.alpha, b.alpha),
            kappa: l(a.kappa, b.kappa),
            gamma: l(a.gamma, b.gamma),
            vx: l(a.vx, b.vx),
            vy: l(a.vy, b.vy),
            omega: l(a.omega, b.omega),
            spin_angle: l(a.spin_angle, b.spin_angle),
            steer: l(a.steer, b.steer),
            re: l(a.re, b.re),
            pressure: l(a.pressure, b.pressure),
            mu_x: l(a.mu_x, b.mu_x),
            mu_y: l(a.mu_y, b.mu_y),
        }
    }
}

/// The seed's eight strain features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Feature {
    /// Offset of the circumferential channel (ch2).
    OSx = 0,
    /// Offset of the inner axial channel (ch1).
    OSy1 = 1,
    /// Offset of the outer axial channel (ch3).
    OSy2 = 2,
    /// Tensile peak of the circumferential channel.
    Ex = 3,
    /// Front / rear tensile peaks of ch1.
    Ey1f = 4,
    Ey1r = 5,
    /// Front / rear tensile peaks of ch3.
    Ey2f = 6,
    Ey2r = 7,
}

impl Feature {
    pub const COUNT: usize = 8;
    pub const ALL: [Feature; 8] = [
        Feature::OSx,
        Feature::OSy1,
        Feature::OSy2,
        Feature::Ex,
        Feature::Ey1f,
        Feature::Ey1r,
        Feature::Ey2f,
        Feature::Ey2r,
    ];
    pub fn index(self) -> usize {
        self as usize
    }
    /// An offset (read outside the patch, at [`Features::t_offset`]) rather
    /// than a peak (read in the patch).
    pub fn is_offset(self) -> bool {
        matches!(self, Feature::OSx | Feature::OSy1 | Feature::OSy2)
    }
    /// Column / variable name used in CSV files and fuzzy engines.
    pub fn name(self) -> &'static str {
        match self {
            Feature::OSx => "os_x",
            Feature::OSy1 => "os_y1",
            Feature::OSy2 => "os_y2",
            Feature::Ex => "eps_x",
            Feature::Ey1f => "eps_y1f",
            Feature::Ey1r => "eps_y1r",
            Feature::Ey2f => "eps_y2f",
            Feature::Ey2r => "eps_y2r",
        }
    }
    pub fn from_name(s: &str) -> Option<Feature> {
        Feature::ALL.into_iter().find(|f| f.name() == s)
    }
}

/// Quality flags of a passage or an estimate (a small bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
pub struct Quality(pub u16);

impl Quality {
    pub const OK: Quality = Quality(0);
    /// A fault (dropout, spike, saturation, stuck gauge) was seen in the window.
    pub const FAULT: Quality = Quality(1 << 0);
    /// Too few samples inside the contact patch for a trustworthy peak.
    pub const FEW_SAMPLES: Quality = Quality(1 << 1);
    /// The signal hit the ADC limits.
    pub const SATURATED: Quality = Quality(1 << 2);
    /// Samples were missing (dropout).
    pub const DROPOUT: Quality = Quality(1 << 3);
    /// The gauge looked stuck (no variation).
    pub const STUCK: Quality = Quality(1 << 4);
    /// A spike was rejected.
    pub const SPIKE: Quality = Quality(1 << 5);
    /// Estimate: an input was outside its calibrated range and was clamped.
    pub const EXTRAPOLATED: Quality = Quality(1 << 6);
    /// Estimate: no fuzzy rule fired; the no-rule policy supplied the value.
    pub const NO_RULE: Quality = Quality(1 << 7);
    /// Estimate: some inputs are stale or missing (not yet seen).
    pub const STALE: Quality = Quality(1 << 8);

    pub fn contains(self, other: Quality) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }
    pub fn is_ok(self) -> bool {
        self.0 == 0
    }
    /// No fault was seen: the values are usable, perhaps with a caveat
    /// (e.g. FEW_SAMPLES at 1 kHz, a repaired spike is still a FAULT).
    pub fn is_fault_free(self) -> bool {
        self.0 & (Quality::FAULT.0 | Quality::DROPOUT.0 | Quality::SATURATED.0 | Quality::STUCK.0) == 0
    }
    pub fn insert(&mut self, other: Quality) {
        self.0 |= other.0;
    }
}

impl std::ops::BitOr for Quality {
    type Output = Quality;
    fn bitor(self, rhs: Quality) -> Quality {
        Quality(self.0 | rhs.0)
    }
}

/// What one gauge-station passage through the contact patch yields: the
/// features its gauges give (the others are NaN), at the time the station
/// crossed the patch centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// When the patch centre passed the station \[s].
    pub t: f64,
    /// The instant the offsets stand for: the mean time of their window's
    /// samples (before the patch, so earlier than `t`) \[s].
    pub t_offset: f64,
    /// When the axial gauges' front and rear tensile peaks were read (mean
    /// over the station's axial gauges; `t` where there are none) \[s]. The
    /// patch takes 10–20 ms to pass at 30 km/h, in which Fz and Fy move.
    pub t_front: f64,
    pub t_rear: f64,
    pub wheel: Wheel,
    /// Index of the gauge station (cross-section) in the layout.
    pub station: usize,
    /// Feature values in µε, indexed by `Feature::index()`; NaN where this
    /// station does not give the feature.
    pub values: [f64; Feature::COUNT],
    pub quality: Quality,
}

impl Features {
    /// The instant feature `f` stands for.
    pub fn instant(&self, f: Feature) -> f64 {
        match f {
            Feature::OSx | Feature::OSy1 | Feature::OSy2 => self.t_offset,
            Feature::Ey1f | Feature::Ey2f => self.t_front,
            Feature::Ey1r | Feature::Ey2r => self.t_rear,
            Feature::Ex => self.t,
        }
    }

    pub fn get(&self, f: Feature) -> Option<f64> {
        let v = self.values[f.index()];
        v.is_finite().then_some(v)
    }
}

/// The estimator's output for one wheel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The instant the estimate describes (its features' common instant,
    /// before the passage that completed it) \[s].
    pub t: f64,
    pub wheel: Wheel,
    pub alpha: f64,
    pub fz: f64,
    pub fx: f64,
    pub fy: f64,
    pub quality: Quality,
    /// Per quantity (indexed by `Quantity as usize`): whether a feature its
    /// blocks read is live (read within the last revolutions). A quantity
    /// fed only by dead gauges repeats old readings, and instant scoring
    /// skips it.
    pub fresh: [bool; 4],
    /// Estimated friction utilization of the tire (NaN without the
    /// estimator's grip model).
    pub grip: f64,
    /// Whether the tire was inside what the estimator was learned on, and
    /// where on its force–slip curve.
    pub validity: Validity,
}

/// Where the tire runs on its force–slip curve, as the estimator sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SlipRegion {
    /// No grip model: the region is not known.
    #[default]
    Unknown = 0,
    Below = 1,
    Near = 2,
    /// At or past the force peak.
    Peak = 3,
}

impl SlipRegion {
    pub const ALL: [SlipRegion; 4] =
        [SlipRegion::Unknown, SlipRegion::Below, SlipRegion::Near, SlipRegion::Peak];

    pub fn name(self) -> &'static str {
        match self {
            SlipRegion::Unknown => "unknown",
            SlipRegion::Below => "below",
            SlipRegion::Near => "near",
            SlipRegion::Peak => "peak",
        }
    }
    pub fn code(self) -> u8 {
        self as u8
    }
    pub fn from_code(c: u8) -> Option<SlipRegion> {
        SlipRegion::ALL.get(usize::from(c)).copied()
    }
    pub fn from_name(s: &str) -> Option<SlipRegion> {
        SlipRegion::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// The validity of one estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
pub struct Validity {
    pub inside: bool,
    pub region: SlipRegion,
}

impl Validity {
    /// Inside what the estimator learned, and below the force peak.
    pub fn valid(self) -> bool {
        self.inside && self.region == SlipRegion::Below
    }
}

/// The four estimated / true quantities, in the order of the seed's Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Quantity {
    Alpha,
    Fz,
    Fx,
    Fy,
}

impl Quantity {
    pub const ALL: [Quantity; 4] = [Quantity::Alpha, Quantity::Fz, Quantity::Fx, Quantity::Fy];
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Alpha => "alpha",
            Quantity::Fz => "fz",
            Quantity::Fx => "fx",
            Quantity::Fy => "fy",
        }
    }
    pub fn of_state(self, s: &TireState) -> f64 {
        match self {
            Quantity::Alpha => s.alpha,
            Quantity::Fz => s.fz,
            Quantity::Fx => s.fx,
            Quantity::Fy => s.fy,
        }
    }
    pub fn of_estimate(self, e: &Estimate) -> f64 {
        match self {
            Quantity::Alpha => e.alpha,
            Quantity::Fz => e.fz,
            Quantity::Fx => e.fx,
            Quantity::Fy => e.fy,
        }
    }
}
