//! Column maps: which column of a CSV file holds which quantity of which
//! wheel, in which unit and which sign convention (a TOML file; see
//! `docs/replay.md` and the shipped maps in `replay/columns/`).
//!
//! Every value is turned into itire's own convention, ISO-W (TYDEX-W: x
//! forward along the wheel's heading, y left, z up; SI units), as it is read:
//! SI value = file value × unit factor, then the convention's sign, then
//! (ISO 8855 vehicle axes only) the turn from the vehicle's axes into the
//! wheel's by the road-wheel steer angle.

use crate::error::{InputError, Result};
use crate::record::csv::TIRE_COLUMNS;
use crate::types::Wheel;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The quantities of a tire state a column map can name, in the order of
/// [`TIRE_COLUMNS`] (and of [`crate::record::csv::tire_values`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Field {
    Fz,
    Fx,
    Fy,
    Mz,
    My,
    Alpha,
    Kappa,
    Gamma,
    Vx,
    Vy,
    Omega,
    SpinAngle,
    Steer,
    Re,
    Pressure,
    MuX,
    MuY,
}

impl Field {
    pub const ALL: [Field; 17] = [
        Field::Fz,
        Field::Fx,
        Field::Fy,
        Field::Mz,
        Field::My,
        Field::Alpha,
        Field::Kappa,
        Field::Gamma,
        Field::Vx,
        Field::Vy,
        Field::Omega,
        Field::SpinAngle,
        Field::Steer,
        Field::Re,
        Field::Pressure,
        Field::MuX,
        Field::MuY,
    ];
    pub fn index(self) -> usize {
        self as usize
    }
    /// The key in a column map (and the column suffix of `timeseries.csv`).
    pub fn name(self) -> &'static str {
        TIRE_COLUMNS[self as usize]
    }
    pub fn from_name(s: &str) -> Option<Field> {
        Field::ALL.into_iter().find(|f| f.name() == s)
    }
    fn kind(self) -> Kind {
        match self {
            Field::Fz | Field::Fx | Field::Fy => Kind::Force,
            Field::Mz | Field::My => Kind::Moment,
            Field::Alpha | Field::Gamma | Field::SpinAngle | Field::Steer => Kind::Angle,
            Field::Kappa | Field::MuX | Field::MuY => Kind::Ratio,
            Field::Vx | Field::Vy => Kind::Speed,
            Field::Omega => Kind::AngularSpeed,
            Field::Re => Kind::Length,
            Field::Pressure => Kind::Pressure,
        }
    }
    /// The sign that turns a value of this quantity in `convention` into
    /// ISO-W. SAE J670's tire axes are ISO-W turned half a turn about x (y
    /// right, z down): lateral components, the slip angle, moments about y
    /// and z and the steer angle change sign; x components, κ and the
    /// inclination angle (a rotation about the shared x axis) do not. The
    /// load Fz and the spin (ω, spin angle) are read as magnitudes in every
    /// convention: Fz > 0 for a loaded tire, ω > 0 rolling forward, as data
    /// files write them (a file that counts either along SAE's downward z or
    /// rightward y sets `negate = true`).
    fn sign(self, convention: Convention) -> f64 {
        let flips =
            matches!(self, Field::Fy | Field::Vy | Field::Alpha | Field::Mz | Field::My | Field::Steer);
        if convention == Convention::SaeJ670 && flips { -1.0 } else { 1.0 }
    }
}

/// What a unit measures; each accepts its own unit names.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Force,
    Moment,
    Angle,
    Ratio,
    Speed,
    AngularSpeed,
    Length,
    Pressure,
    Time,
}

impl Kind {
    /// (unit name, factor to SI), the SI unit first.
    fn units(self) -> &'static [(&'static str, f64)] {
        use std::f64::consts::PI;
        match self {
            Kind::Force => &[("N", 1.0), ("kN", 1e3), ("lbf", 4.448_221_615_260_5)],
            Kind::Moment => &[("N*m", 1.0), ("Nm", 1.0), ("kN*m", 1e3), ("lbf*ft", 1.355_817_948_331_400_4)],
            Kind::Angle => &[("rad", 1.0), ("deg", PI / 180.0)],
            Kind::Ratio => &[("1", 1.0), ("-", 1.0), ("%", 0.01)],
            Kind::Speed => &[("m/s", 1.0), ("km/h", 1.0 / 3.6), ("mph", 0.447_04)],
            Kind::AngularSpeed => &[("rad/s", 1.0), ("rpm", 2.0 * PI / 60.0), ("deg/s", PI / 180.0)],
            Kind::Length => &[("m", 1.0), ("mm", 1e-3)],
            Kind::Pressure => &[("Pa", 1.0), ("kPa", 1e3), ("bar", 1e5), ("psi", 6_894.757_293_168_361)],
            Kind::Time => &[("s", 1.0), ("ms", 1e-3)],
        }
    }
    fn factor(self, unit: &str) -> Option<f64> {
        self.units().iter().find(|(u, _)| *u == unit).map(|(_, f)| *f)
    }
    fn names(self) -> String {
        self.units().iter().map(|(u, _)| *u).collect::<Vec<_>>().join(", ")
    }
}

/// The sign convention a file's quantities are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
pub enum Convention {
    /// ISO-W (TYDEX-W), itire's own: x forward along the wheel, y left, z
    /// up; tan α = Vcy/|Vcx|, so α > 0 gives Fy < 0.
    #[default]
    #[serde(rename = "iso-w")]
    IsoW,
    /// SAE J670 tire axes: x forward, y right, z down (see `Field::sign`).
    #[serde(rename = "sae-j670")]
    SaeJ670,
    /// ISO 8855 vehicle axes (x forward along the car, y left, z up):
    /// signs as ISO-W, but Fx, Fy (and Vx, Vy) are along the car's axes and
    /// are turned into the wheel's by the road-wheel steer angle δ:
    /// Fx_w = Fx cos δ + Fy sin δ, Fy_w = −Fx sin δ + Fy cos δ.
    #[serde(rename = "iso-8855")]
    Iso8855,
}

impl Convention {
    pub fn name(self) -> &'static str {
        match self {
            Convention::IsoW => "iso-w",
            Convention::SaeJ670 => "sae-j670",
            Convention::Iso8855 => "iso-8855",
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    #[serde(default)]
    convention: Convention,
    #[serde(default)]
    file: FileSpec,
    time: TimeSpec,
    #[serde(default)]
    wheels: Option<WheelNames>,
    quantities: BTreeMap<String, QuantitySpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    #[serde(default = "comma")]
    delimiter: String,
    /// Rows after the header that hold no data (e.g. a row of units).
    #[serde(default)]
    skip_rows: usize,
}

impl Default for FileSpec {
    fn default() -> Self {
        FileSpec { delimiter: comma(), skip_rows: 0 }
    }
}

fn comma() -> String {
    ",".into()
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TimeSpec {
    column: String,
    #[serde(default = "seconds")]
    unit: String,
}

fn seconds() -> String {
    "s".into()
}

/// A name per wheel, as the file writes them.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct WheelNames {
    L1: String,
    R1: String,
    L2: String,
    R2: String,
}

impl WheelNames {
    fn of(&self, w: Wheel) -> &str {
        match w {
            Wheel::L1 => &self.L1,
            Wheel::R1 => &self.R1,
            Wheel::L2 => &self.L2,
            Wheel::R2 => &self.R2,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct QuantitySpec {
    /// The column name, `{wheel}` standing for the wheel's name.
    column: Option<String>,
    /// Or one column name per wheel.
    columns: Option<WheelNames>,
    unit: Option<String>,
    convention: Option<Convention>,
    #[serde(default)]
    negate: bool,
}

/// One quantity of the four wheels, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantityColumns {
    pub field: Field,
    /// The column of each wheel (L1, R1, L2, R2).
    pub columns: [String; 4],
    pub unit: String,
    pub convention: Convention,
    /// SI value = file value × `factor` (the unit's factor, the
    /// convention's sign and `negate` in one).
    pub factor: f64,
}

/// A column map, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnMap {
    pub path: PathBuf,
    pub delimiter: u8,
    pub skip_rows: usize,
    pub time_column: String,
    pub time_factor: f64,
    pub quantities: Vec<QuantityColumns>,
}

/// Map files are short: more than this is not one.
const MAX_MAP_BYTES: u64 = 1 << 20;

/// The folder of the shipped column maps.
pub fn builtin_dir() -> PathBuf {
    crate::scenario::data_root().join("replay/columns")
}

/// A built-in map's name (`itire`, `carsim`) or a path.
pub fn map_path(name: &str) -> PathBuf {
    let p = Path::new(name);
    if p.extension().is_some() || p.components().count() > 1 {
        p.to_path_buf()
    } else {
        builtin_dir().join(format!("{name}.toml"))
    }
}

impl ColumnMap {
    /// The default map: itire's own `timeseries.csv`.
    pub const DEFAULT: &'static str = "itire";

    /// Loads a map by built-in name or path.
    pub fn load_named(name: &str) -> Result<ColumnMap> {
        let path = map_path(name);
        if !path.exists() && path.parent() == Some(builtin_dir().as_path()) {
            return Err(InputError::new(
                "<command line>",
                format!("no built-in column map `{name}` (built-in: itire, carsim) and no file of that name"),
            )
            .field("--columns")
            .into());
        }
        ColumnMap::load(&path)
    }

    pub fn load(path: &Path) -> Result<ColumnMap> {
        // The one capped reader of input files: UTF-8 (else the line and byte
        // offset of the first bad byte), a leading byte-order mark skipped.
        let text = crate::error::read_input_capped(path, MAX_MAP_BYTES)?;
        let file: MapFile = toml::from_str(&text).map_err(|e| InputError::from_toml(path, &text, &e))?;
        let at = |key: &str, message: String| {
            let mut e = InputError::new(path, message).field(key);
            e.line = crate::error::line_of_field(&text, key);
            e
        };
        let delimiter = match file.file.delimiter.as_str() {
            "," => b',',
            ";" => b';',
            "\t" => b'\t',
            d => return Err(at("file.delimiter", format!("`{d}`: expected \",\", \";\" or \"\\t\"")).into()),
        };
        let time_factor = Kind::Time.factor(&file.time.unit).ok_or_else(|| {
            at("time.unit", format!("`{}`: expected {}", file.time.unit, Kind::Time.names()))
        })?;
        if file.time.column.trim().is_empty() {
            return Err(at("time.column", "empty: expected the name of the time column".into()).into());
        }
        let mut quantities = Vec::new();
        for (key, spec) in &file.quantities {
            let qkey = format!("quantities.{key}");
            let field = Field::from_name(key).ok_or_else(|| {
                let names: Vec<&str> = Field::ALL.iter().map(|f| f.name()).collect();
                at(&qkey, format!("unknown quantity `{key}`: expected one of {}", names.join(", ")))
            })?;
            let columns: [String; 4] = match (&spec.column, &spec.columns) {
                (Some(pattern), None) => {
                    if !pattern.contains("{wheel}") {
                        return Err(at(
                            &qkey,
                            format!(
                                "column `{pattern}` names no wheel: write `{{wheel}}` where the wheel's name goes, \
                                 or give `columns = {{ L1 = ..., R1 = ..., L2 = ..., R2 = ... }}`"
                            ),
                        )
                        .into());
                    }
                    let name = |w: Wheel| file.wheels.as_ref().map_or(w.name(), |n| n.of(w));
                    Wheel::ALL.map(|w| pattern.replace("{wheel}", name(w)))
                }
                (None, Some(names)) => Wheel::ALL.map(|w| names.of(w).trim().to_string()),
                _ => {
                    return Err(
                        at(&qkey, "expected either `column` (with `{wheel}`) or `columns`".into()).into()
                    );
                }
            };
            if columns.iter().any(|c| c.trim().is_empty()) {
                return Err(at(&qkey, "every wheel needs a non-empty column name".into()).into());
            }
            let kind = field.kind();
            let unit = spec.unit.clone().unwrap_or_else(|| kind.units()[0].0.to_string());
            let scale = kind
                .factor(&unit)
                .ok_or_else(|| at(&qkey, format!("unit `{unit}` for {key}: expected {}", kind.names())))?;
            let convention = spec.convention.unwrap_or(file.convention);
            let negate = if spec.negate { -1.0 } else { 1.0 };
            quantities.push(QuantityColumns {
                field,
                columns,
                unit,
                convention,
                factor: scale * field.sign(convention) * negate,
            });
        }
        let map = ColumnMap {
            path: path.to_path_buf(),
            delimiter,
            skip_rows: file.file.skip_rows,
            time_column: file.time.column.trim().to_string(),
            time_factor,
            quantities,
        };
        // ISO 8855 turns Fx with Fy (and Vx with Vy) by the steer angle.
        for (a, b) in [(Field::Fx, Field::Fy), (Field::Vx, Field::Vy)] {
            let (qa, qb) = (map.get(a), map.get(b));
            let vehicle_axes =
                |q: Option<&QuantityColumns>| q.is_some_and(|q| q.convention == Convention::Iso8855);
            if vehicle_axes(qa) || vehicle_axes(qb) {
                if !(vehicle_axes(qa) && vehicle_axes(qb)) {
                    let key = if vehicle_axes(qa) { a } else { b };
                    return Err(at(
                        &format!("quantities.{}", key.name()),
                        format!(
                            "{} and {} are turned together from the car's axes into the wheel's (iso-8855): map \
                             both, both in iso-8855",
                            a.name(),
                            b.name()
                        ),
                    )
                    .into());
                }
                if map.get(Field::Steer).is_none() {
                    return Err(at(
                        &format!("quantities.{}", a.name()),
                        "iso-8855 (vehicle axes) needs the road-wheel steer angle to turn the forces into the \
                         wheel's axes: map `steer`"
                            .into(),
                    )
                    .into());
                }
            }
        }
        Ok(map)
    }

    pub fn get(&self, field: Field) -> Option<&QuantityColumns> {
        self.quantities.iter().find(|q| q.field == field)
    }
}
