//! Maneuver files (`maneuvers/*.toml`): parsing and range checks. Degrees and
//! km/h appear only here, in fields named `_deg`, `_kmh`; everything handed on
//! is SI.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{InputError, num};

/// The entry speeds a run may have [km/h]: the maneuver file's default and
/// the command line's override are held to the same range.
pub const SPEED_RANGE_KMH: std::ops::RangeInclusive<f64> = 5.0..=250.0;

/// What a maneuver file describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
pub enum Kind {
    /// ISO 3888-1 double lane change.
    #[serde(rename = "iso3888-1")]
    Iso3888_1,
    /// ISO 3888-2 obstacle avoidance ("moose").
    #[serde(rename = "iso3888-2")]
    Iso3888_2,
    /// Single lane change (no ISO standard; Altair-style three sections).
    #[serde(rename = "lc")]
    LaneChange,
    /// FMVSS 126 sine with dwell.
    #[serde(rename = "swd")]
    SineWithDwell,
    /// Braking: straight (the driver holds the lane) or in a turn (ISO 7975).
    #[serde(rename = "braking")]
    Braking,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Iso3888_1 => "iso3888-1",
            Kind::Iso3888_2 => "iso3888-2",
            Kind::LaneChange => "lc",
            Kind::SineWithDwell => "swd",
            Kind::Braking => "braking",
        }
    }
}

/// How the ISO 3888-1 lateral offset of lane 3 is measured (the open
/// implementations disagree, so it is explicit and reported).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OffsetConvention {
    /// Right-hand boundaries of sections 1 and 3 are `offset_m` apart (default).
    RightBoundaries,
    /// Lane centre lines are `offset_m` apart (MathWorks).
    CentreLines,
    /// Lane 3's right edge is `offset_m` left of lane 1's centre line (Chrono).
    Chrono,
}

impl OffsetConvention {
    pub fn as_str(self) -> &'static str {
        match self {
            OffsetConvention::RightBoundaries => "right-boundaries",
            OffsetConvention::CentreLines => "centre-lines",
            OffsetConvention::Chrono => "chrono",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    Left,
    Right,
}

/// Shape of the reference path between two lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathShape {
    /// y = Y(10σ³ − 15σ⁴ + 6σ⁵): zero curvature at both ends.
    Quintic,
    /// y = Y/2 (1 − cos πσ): lower peak curvature, curvature steps at the ends.
    Cosine,
}

/// How the driver's reference path is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathKind {
    /// Least-bending path keeping the wheel span `path_margin_m` inside every
    /// gate (falls back to "transitions" when a lane is too narrow for that).
    Smooth,
    /// Flat in each gate (shifted by `slack_use`), `path_shape` transitions
    /// between gates reaching `transition_overlap_m` into them.
    Transitions,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedMode {
    /// PI control on the entry speed through the whole course.
    Hold,
    /// Throttle released (and no brake) from the first gate's entry on.
    Coast,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SteerDirection {
    /// Counter-clockwise (to the left, positive steer) first.
    Ccw,
    /// Clockwise (to the right) first.
    Cw,
}

impl SteerDirection {
    pub fn sign(self) -> f64 {
        match self {
            SteerDirection::Ccw => 1.0,
            SteerDirection::Cw => -1.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AmplitudeRule {
    /// amplitude = `amplitude_multiple` · A.
    Multiple,
    /// FMVSS 126 S7.6.4 final run: max(6.5A, 270°), but 300° if 6.5A > 300°.
    FmvssFinal,
    /// amplitude = `amplitude_deg`, whatever A is.
    Fixed,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeaderFile {
    pub name: String,
    pub kind: Kind,
    /// Default entry speed.
    pub speed_kmh: f64,
    #[serde(default)]
    pub description: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CourseFile {
    /// Straight before the first gate (sensor warm-up, settling).
    pub lead_in_m: f64,
    /// Straight after the last gate.
    pub exit_m: f64,
    #[serde(default = "d_side")]
    pub direction: Side,
    /// Scales every lane width (1 = the standard's).
    #[serde(default = "d_one")]
    pub width_factor: f64,
    #[serde(default = "d_cone_spacing")]
    pub cone_spacing_m: f64,
    #[serde(default = "d_cone_radius")]
    pub cone_radius_m: f64,
    #[serde(default = "d_path")]
    pub path: PathKind,
    /// Smooth path: clearance kept between patch edges and lane limits.
    #[serde(default = "d_margin")]
    pub path_margin_m: f64,
    #[serde(default = "d_shape")]
    pub path_shape: PathShape,
    /// How far each transition of the reference path reaches into the gates.
    #[serde(default = "d_overlap")]
    pub transition_overlap_m: f64,
    /// Fraction of each lane's free width (lane − wheel span) the reference
    /// path uses to cut the lane change shorter (0 = through lane centres).
    #[serde(default = "d_slack")]
    pub slack_use: f64,
    /// ISO 3888-1 only.
    #[serde(default)]
    pub offset_convention: Option<OffsetConvention>,
    /// ISO 3888-1: lateral offset per the convention; LC: centre-line shift.
    #[serde(default)]
    pub offset_m: Option<f64>,
    /// ISO 3888-1: length of section 5 (15 m, or 30 m for 5 + 6); LC: exit gate.
    #[serde(default)]
    pub exit_gate_m: Option<f64>,
    /// LC only: entry gate length.
    #[serde(default)]
    pub entry_gate_m: Option<f64>,
    /// LC only: transition length (give this or `target_ay_g`).
    #[serde(default)]
    pub transition_length_m: Option<f64>,
    /// LC only: transition length chosen so the lane-centre path peaks at this a_y.
    #[serde(default)]
    pub target_ay_g: Option<f64>,
    /// LC only: lane width = (k·W + 0.25 m)·width_factor.
    #[serde(default)]
    pub entry_width_k: Option<f64>,
    #[serde(default)]
    pub exit_width_k: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverFile {
    #[serde(default = "d_preview_time")]
    pub preview_time_s: f64,
    #[serde(default = "d_min_preview")]
    pub min_preview_m: f64,
    /// Gains are normalised by the pure-pursuit gain 2L/Ld² (rad per m).
    #[serde(default = "d_kp")]
    pub kp: f64,
    #[serde(default)]
    pub ki: f64,
    /// Derivative gain \[s]. Default 0: on the lateral error of the preview
    /// point it acts on the yaw rate, and at 0.05 s it fed the car's 5.4 Hz
    /// lateral mode (1.6 % of the front Fy variance above 4 Hz in the 30 km/h
    /// DLC, 0.1 % without it; no cone is hit either way).
    #[serde(default)]
    pub kd: f64,
    #[serde(default = "d_true")]
    pub feedforward: bool,
    #[serde(default = "d_ff_preview")]
    pub ff_preview_s: f64,
    #[serde(default = "d_usg")]
    pub understeer_gradient_deg_per_g: f64,
    #[serde(default = "d_lag")]
    pub actuator_lag_s: f64,
    #[serde(default = "d_rate")]
    pub max_steer_rate_deg_s: f64,
}

impl Default for DriverFile {
    fn default() -> Self {
        DriverFile {
            preview_time_s: d_preview_time(),
            min_preview_m: d_min_preview(),
            kp: d_kp(),
            ki: 0.0,
            kd: 0.0,
            feedforward: true,
            ff_preview_s: d_ff_preview(),
            understeer_gradient_deg_per_g: d_usg(),
            actuator_lag_s: d_lag(),
            max_steer_rate_deg_s: d_rate(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedFile {
    #[serde(default = "d_mode")]
    pub mode: SpeedMode,
    /// Throttle (or brake) per m/s of speed error.
    #[serde(default = "d_speed_kp")]
    pub kp: f64,
    /// Per m of integrated speed error.
    #[serde(default = "d_speed_ki")]
    pub ki: f64,
    /// No brake unless the car is this much too fast.
    #[serde(default = "d_deadband")]
    pub brake_deadband_kmh: f64,
}

impl Default for SpeedFile {
    fn default() -> Self {
        SpeedFile { mode: d_mode(), kp: d_speed_kp(), ki: d_speed_ki(), brake_deadband_kmh: d_deadband() }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwdFile {
    /// Straight, speed-held run before the steer starts.
    pub lead_in_s: f64,
    #[serde(default = "d_dir")]
    pub direction: SteerDirection,
    #[serde(default = "d_freq")]
    pub frequency_hz: f64,
    #[serde(default = "d_dwell")]
    pub dwell_s: f64,
    #[serde(default = "d_rule")]
    pub amplitude_rule: AmplitudeRule,
    #[serde(default = "d_multiple")]
    pub amplitude_multiple: f64,
    /// Used by `amplitude_rule = "fixed"`.
    #[serde(default)]
    pub amplitude_deg: Option<f64>,
    /// A to use when the caller gives none (normally A comes from the SIS runs).
    #[serde(default)]
    pub a_deg: Option<f64>,
    /// Recording time after the nominal completion of steer.
    #[serde(default = "d_tail")]
    pub tail_s: f64,
}

/// `[braking]`: when and how hard the brake comes on.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakingFile {
    /// Distance travelled at the entry speed before the brake comes on \[m].
    pub brake_at_m: f64,
    /// Pedal, 0..1 (1 = full).
    #[serde(default = "d_one")]
    pub pedal: f64,
    /// Time of the pedal's rise to `pedal` \[s].
    #[serde(default = "d_pedal_rise")]
    pub pedal_rise_s: f64,
    /// The run ends when the car is slower than this [km/h].
    #[serde(default = "d_stop")]
    pub stop_kmh: f64,
    /// Braking in a turn (ISO 7975): the circle's radius \[m]; the steering
    /// wheel is held from the brake's onset on.
    #[serde(default)]
    pub radius_m: Option<f64>,
    #[serde(default = "d_side")]
    pub direction: Side,
    /// The turn's pure-pursuit preview time \[s].
    #[serde(default = "d_preview_time")]
    pub preview_s: f64,
    /// Where the course marks something (the road's step) \[m], for the verdict and plots.
    #[serde(default)]
    pub marker_x_m: Option<f64>,
}

/// `[control]`: the controller a run has unless the command line says otherwise.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlFile {
    /// `none`, `abs`, `abs-force` or `yaw`.
    pub controller: String,
    /// `truth`, `estimate` or `conventional` (default `estimate`).
    #[serde(default)]
    pub source: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManeuverFile {
    maneuver: HeaderFile,
    #[serde(default)]
    course: Option<CourseFile>,
    #[serde(default)]
    swd: Option<SwdFile>,
    #[serde(default)]
    braking: Option<BrakingFile>,
    #[serde(default)]
    road: Vec<crate::road::RoadFile>,
    #[serde(default)]
    control: Option<ControlFile>,
    #[serde(default)]
    driver: DriverFile,
    #[serde(default)]
    speed: SpeedFile,
}

fn d_side() -> Side {
    Side::Left
}
fn d_one() -> f64 {
    1.0
}
fn d_cone_spacing() -> f64 {
    3.0
}
fn d_cone_radius() -> f64 {
    0.15
}
fn d_path() -> PathKind {
    PathKind::Smooth
}
fn d_margin() -> f64 {
    0.1
}
fn d_shape() -> PathShape {
    PathShape::Quintic
}
fn d_overlap() -> f64 {
    1.5
}
fn d_slack() -> f64 {
    0.3
}
fn d_preview_time() -> f64 {
    0.4
}
fn d_min_preview() -> f64 {
    4.0
}
fn d_kp() -> f64 {
    1.5
}
fn d_true() -> bool {
    true
}
fn d_ff_preview() -> f64 {
    0.3
}
fn d_usg() -> f64 {
    0.5
}
fn d_lag() -> f64 {
    0.03
}
fn d_rate() -> f64 {
    1000.0
}
fn d_mode() -> SpeedMode {
    SpeedMode::Hold
}
fn d_speed_kp() -> f64 {
    0.5
}
fn d_speed_ki() -> f64 {
    0.1
}
fn d_deadband() -> f64 {
    2.0
}
fn d_dir() -> SteerDirection {
    SteerDirection::Ccw
}
fn d_freq() -> f64 {
    0.7
}
fn d_dwell() -> f64 {
    0.5
}
fn d_rule() -> AmplitudeRule {
    AmplitudeRule::Multiple
}
fn d_multiple() -> f64 {
    6.5
}
fn d_tail() -> f64 {
    2.5
}
fn d_pedal_rise() -> f64 {
    0.1
}
fn d_stop() -> f64 {
    1.0
}

/// The SWD amplitudes a file's `amplitude_multiple` (or `--swd-amplitude`)
/// may give, in multiples of A.
pub const AMPLITUDE_MULTIPLE_RANGE: std::ops::RangeInclusive<f64> = 0.1..=20.0;

/// A parsed, range-checked maneuver file.
#[derive(Debug, Clone)]
pub struct ManeuverSpec {
    pub path: PathBuf,
    /// The file's text, for the line of a field a later check refuses.
    text: String,
    pub header: HeaderFile,
    pub course: Option<CourseFile>,
    pub swd: Option<SwdFile>,
    pub braking: Option<BrakingFile>,
    /// The file's roads, in order (`[[road]]`); a run takes the first unless
    /// told which ([`crate::scenario::Scenario::with_road`]).
    pub roads: Vec<crate::road::Road>,
    pub control: Option<ControlFile>,
    pub driver: DriverFile,
    pub speed: SpeedFile,
}

impl ManeuverSpec {
    pub fn load(path: &Path) -> Result<ManeuverSpec, InputError> {
        let text = crate::error::read_input(path)?;
        Self::parse(path, &text)
    }

    /// Parses `text` as if read from `path` (tests and embedded files).
    pub fn parse(path: &Path, text: &str) -> Result<ManeuverSpec, InputError> {
        let file: ManeuverFile = toml::from_str(text).map_err(|e| {
            let mut err = InputError::from_toml(path, text, &e);
            // toml names a missing field only in the message; lift it into `field`.
            if err.field.is_none()
                && let Some(rest) = err.message.split("missing field `").nth(1)
                && let Some(name) = rest.split('`').next()
            {
                err.field = Some(name.to_string());
            }
            err
        })?;
        let spec = ManeuverSpec {
            path: path.to_path_buf(),
            text: text.to_string(),
            header: file.maneuver,
            course: file.course,
            swd: file.swd,
            braking: file.braking,
            roads: Vec::new(),
            control: file.control,
            driver: file.driver,
            speed: file.speed,
        };
        let mut spec = spec;
        let mut roads: Vec<crate::road::Road> = Vec::new();
        for (i, r) in file.road.iter().enumerate() {
            let road = r.build(path, text, i)?;
            if roads.iter().any(|o| o.name == road.name) {
                return Err(spec.err(
                    Some(text),
                    "road",
                    "name",
                    format!("a second road named `{}`", road.name),
                ));
            }
            roads.push(road);
        }
        spec.roads = roads;
        spec.validate(text)?;
        Ok(spec)
    }

    pub fn name(&self) -> &str {
        &self.header.name
    }
    pub fn kind(&self) -> Kind {
        self.header.kind
    }

    /// A sine with dwell steered at `multiple` × A (the SIS amplitude), in
    /// place of the file's amplitude rule; `option` names where it came from.
    /// Refuses a course maneuver and a multiple outside
    /// [`AMPLITUDE_MULTIPLE_RANGE`].
    pub fn set_swd_multiple(&mut self, multiple: f64, option: &str) -> Result<(), InputError> {
        let range = AMPLITUDE_MULTIPLE_RANGE;
        let refuse = |message: String| InputError::new("<command line>", message).field(option);
        let Some(w) = self.swd.as_mut() else {
            return Err(refuse(format!(
                "{} is not a sine with dwell (kind = \"swd\"): it has no amplitude to set",
                self.path.display()
            )));
        };
        if !(multiple.is_finite() && range.contains(&multiple)) {
            return Err(refuse(format!(
                "SWD amplitude {multiple} x A: expected {} ..= {} (FMVSS 126 steps up to 6.5)",
                range.start(),
                range.end()
            )));
        }
        w.amplitude_rule = AmplitudeRule::Multiple;
        w.amplitude_multiple = multiple;
        Ok(())
    }
    pub fn default_speed_kmh(&self) -> f64 {
        self.header.speed_kmh
    }

    /// An error naming this file, `table.field` and its line, for checks that
    /// need more than the file (the vehicle).
    pub(crate) fn field_err(&self, table: &str, field: &str, msg: impl Into<String>) -> InputError {
        self.err(Some(&self.text), table, field, msg)
    }

    /// An error naming this file, the field and (when found) its line.
    pub(crate) fn err(
        &self,
        text: Option<&str>,
        table: &str,
        field: &str,
        msg: impl Into<String>,
    ) -> InputError {
        let mut e = InputError::new(&self.path, msg).field(format!("{table}.{field}"));
        if let Some(line) = text.and_then(|t| find_line(t, table, field)) {
            e = e.at_line(line);
        }
        e
    }

    fn validate(&self, text: &str) -> Result<(), InputError> {
        let t = Some(text);
        let range = |table: &str, field: &str, v: f64, lo: f64, hi: f64| -> Result<(), InputError> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(self.err(t, table, field, format!("{} is out of range [{lo}, {hi}]", num(v))))
            }
        };
        let h = &self.header;
        if h.name.trim().is_empty() {
            return Err(self.err(t, "maneuver", "name", "must not be empty"));
        }
        range("maneuver", "speed_kmh", h.speed_kmh, *SPEED_RANGE_KMH.start(), *SPEED_RANGE_KMH.end())?;

        let d = &self.driver;
        range("driver", "preview_time_s", d.preview_time_s, 0.05, 3.0)?;
        range("driver", "min_preview_m", d.min_preview_m, 0.5, 50.0)?;
        range("driver", "kp", d.kp, 0.0, 20.0)?;
        range("driver", "ki", d.ki, 0.0, 20.0)?;
        range("driver", "kd", d.kd, 0.0, 5.0)?;
        range("driver", "ff_preview_s", d.ff_preview_s, 0.0, 1.0)?;
        range("driver", "understeer_gradient_deg_per_g", d.understeer_gradient_deg_per_g, -5.0, 10.0)?;
        range("driver", "actuator_lag_s", d.actuator_lag_s, 0.0, 0.5)?;
        range("driver", "max_steer_rate_deg_s", d.max_steer_rate_deg_s, 1.0, 5000.0)?;

        let s = &self.speed;
        range("speed", "kp", s.kp, 0.0, 10.0)?;
        range("speed", "ki", s.ki, 0.0, 10.0)?;
        range("speed", "brake_deadband_kmh", s.brake_deadband_kmh, 0.0, 50.0)?;

        if h.kind != Kind::Braking && self.braking.is_some() {
            return Err(self.table_err(text, "braking", "only kind = \"braking\" has a [braking] table"));
        }
        if let Some(c) = &self.control {
            let known = ["none", "abs", "abs-force", "yaw"];
            if !known.contains(&c.controller.as_str()) {
                return Err(self.err(
                    t,
                    "control",
                    "controller",
                    format!("unknown controller `{}`: expected one of {}", c.controller, known.join(", ")),
                ));
            }
            if let Some(src) = &c.source
                && !["truth", "estimate", "conventional"].contains(&src.as_str())
            {
                return Err(self.err(
                    t,
                    "control",
                    "source",
                    format!("unknown source `{src}`: expected truth, estimate or conventional"),
                ));
            }
        }
        match h.kind {
            Kind::Braking => {
                if self.course.is_some() || self.swd.is_some() {
                    return Err(self.table_err(text, "braking", "a braking file has no [course] or [swd]"));
                }
                let Some(b) = &self.braking else {
                    return Err(self.table_err(
                        text,
                        "braking",
                        "kind = \"braking\" needs a [braking] table",
                    ));
                };
                range("braking", "brake_at_m", b.brake_at_m, 0.0, 5000.0)?;
                range("braking", "pedal", b.pedal, 0.0, 1.0)?;
                range("braking", "pedal_rise_s", b.pedal_rise_s, 0.0, 2.0)?;
                range("braking", "stop_kmh", b.stop_kmh, 0.1, 30.0)?;
                range("braking", "preview_s", b.preview_s, 0.05, 3.0)?;
                if let Some(r) = b.radius_m {
                    range("braking", "radius_m", r, 10.0, 5000.0)?;
                    if b.brake_at_m > 1.5 * r {
                        return Err(self.err(
                            t,
                            "braking",
                            "brake_at_m",
                            format!(
                                "{} m on a {} m circle: expected at most 1.5 × radius_m",
                                num(b.brake_at_m),
                                num(r)
                            ),
                        ));
                    }
                }
                if let Some(x) = b.marker_x_m {
                    range("braking", "marker_x_m", x, -1e5, 1e5)?;
                }
            }
            Kind::SineWithDwell => {
                if self.course.is_some() {
                    return Err(self.table_err(text, "course", "a sine-with-dwell file has no [course]"));
                }
                let Some(w) = &self.swd else {
                    return Err(self.table_err(text, "swd", "kind = \"swd\" needs a [swd] table"));
                };
                range("swd", "lead_in_s", w.lead_in_s, 0.6, 30.0)?;
                range("swd", "frequency_hz", w.frequency_hz, 0.1, 3.0)?;
                range("swd", "dwell_s", w.dwell_s, 0.0, 3.0)?;
                range(
                    "swd",
                    "amplitude_multiple",
                    w.amplitude_multiple,
                    *AMPLITUDE_MULTIPLE_RANGE.start(),
                    *AMPLITUDE_MULTIPLE_RANGE.end(),
                )?;
                range("swd", "tail_s", w.tail_s, 2.0, 20.0)?;
                if let Some(a) = w.amplitude_deg {
                    range("swd", "amplitude_deg", a, 1.0, 1080.0)?;
                }
                if let Some(a) = w.a_deg {
                    range("swd", "a_deg", a, 0.1, 360.0)?;
                }
                if w.amplitude_rule == AmplitudeRule::Fixed && w.amplitude_deg.is_none() {
                    return Err(self.err(
                        t,
                        "swd",
                        "amplitude_deg",
                        "amplitude_rule = \"fixed\" needs amplitude_deg",
                    ));
                }
            }
            kind => {
                if self.swd.is_some() {
                    return Err(self.table_err(text, "swd", "only kind = \"swd\" has a [swd] table"));
                }
                let Some(c) = &self.course else {
                    return Err(self.table_err(text, "course", "a course maneuver needs a [course] table"));
                };
                range("course", "lead_in_m", c.lead_in_m, 0.0, 5000.0)?;
                range("course", "exit_m", c.exit_m, 0.0, 5000.0)?;
                range("course", "width_factor", c.width_factor, 0.2, 5.0)?;
                range("course", "cone_spacing_m", c.cone_spacing_m, 0.5, 50.0)?;
                range("course", "cone_radius_m", c.cone_radius_m, 0.02, 1.0)?;
                range("course", "transition_overlap_m", c.transition_overlap_m, 0.0, 20.0)?;
                range("course", "slack_use", c.slack_use, 0.0, 1.0)?;
                range("course", "path_margin_m", c.path_margin_m, 0.0, 2.0)?;
                let only = |field: &str, present: bool, kinds: &str| -> Result<(), InputError> {
                    if present {
                        Err(self.err(t, "course", field, format!("applies only to kind {kinds}")))
                    } else {
                        Ok(())
                    }
                };
                if let Some(v) = c.offset_m {
                    range("course", "offset_m", v, 0.5, 20.0)?;
                }
                if let Some(v) = c.exit_gate_m {
                    range("course", "exit_gate_m", v, 2.0, 200.0)?;
                }
                if let Some(v) = c.entry_gate_m {
                    range("course", "entry_gate_m", v, 2.0, 200.0)?;
                }
                if let Some(v) = c.transition_length_m {
                    range("course", "transition_length_m", v, 5.0, 1000.0)?;
                }
                if let Some(v) = c.target_ay_g {
                    range("course", "target_ay_g", v, 0.02, 1.5)?;
                }
                if let Some(v) = c.entry_width_k {
                    range("course", "entry_width_k", v, 0.5, 5.0)?;
                }
                if let Some(v) = c.exit_width_k {
                    range("course", "exit_width_k", v, 0.5, 5.0)?;
                }
                let lc = kind == Kind::LaneChange;
                let iso1 = kind == Kind::Iso3888_1;
                only("offset_convention", c.offset_convention.is_some() && !iso1, "iso3888-1")?;
                only("offset_m", c.offset_m.is_some() && !(iso1 || lc), "iso3888-1 and lc")?;
                only("exit_gate_m", c.exit_gate_m.is_some() && !(iso1 || lc), "iso3888-1 and lc")?;
                only("entry_gate_m", c.entry_gate_m.is_some() && !lc, "lc")?;
                only("transition_length_m", c.transition_length_m.is_some() && !lc, "lc")?;
                only("target_ay_g", c.target_ay_g.is_some() && !lc, "lc")?;
                only("entry_width_k", c.entry_width_k.is_some() && !lc, "lc")?;
                only("exit_width_k", c.exit_width_k.is_some() && !lc, "lc")?;
                if lc {
                    match (c.transition_length_m, c.target_ay_g) {
                        (Some(_), Some(_)) => {
                            return Err(self.err(
                                t,
                                "course",
                                "target_ay_g",
                                "give transition_length_m or target_ay_g, not both",
                            ));
                        }
                        (None, None) => {
                            return Err(self.table_err(
                                text,
                                "course",
                                "kind = \"lc\" needs transition_length_m or target_ay_g",
                            ));
                        }
                        _ => {}
                    }
                }
            }
        }
        Ok(())
    }

    fn table_err(&self, text: &str, table: &str, msg: &str) -> InputError {
        let mut e = InputError::new(&self.path, msg).field(table);
        let header = format!("[{table}]");
        if let Some(i) = text.lines().position(|l| l.trim_start().starts_with(&header)) {
            e = e.at_line(i + 1);
        }
        e
    }
}

/// 1-based line of `key = …` inside `[table]`, ignoring comments.
fn find_line(text: &str, table: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if let Some(rest) = line.strip_prefix('[') {
            current = rest.trim_end_matches(']').trim().to_string();
            continue;
        }
        if current == table
            && let Some((k, _)) = line.split_once('=')
            && k.trim() == key
        {
            return Some(i + 1);
        }
    }
    None
}
