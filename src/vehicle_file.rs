//! The vehicle file (`vehicles/*.toml`): the car ([`crate::vehicle`]), its
//! sensing chain (`[sensor]`, resolved by [`crate::scenario::sensor_config`])
//! and where its calibrated estimator lives (`[estimator]`). This room sits
//! above the vehicle, the sensor and the estimator, so that none of them
//! reads the others' sections.

use crate::error::{InputError, line_of_key};
use crate::estimator::cascade::Architecture;
use crate::vehicle::VehicleModel;
use crate::vehicle::config::{
    AeroConfig, BrakeConfig, ChassisConfig, DrivelineConfig, RoadConfig, SteeringConfig, SuspensionConfig,
    TireConfig, VehicleConfig,
};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// A loaded and checked vehicle file.
#[derive(Debug, Clone)]
pub struct VehicleFile {
    /// The car, its tire files resolved.
    pub vehicle: VehicleModel,
    /// The intelligent-tire sensing chain as written (defaults: the `modern`
    /// preset).
    pub sensor: toml::Table,
    /// Where the calibrated estimator lives (relative to the vehicle file).
    pub estimator: Option<EstimatorRef>,
}

/// The `[estimator]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorRef {
    /// Folder with the calibrated `.fis` blocks and their manifest.
    pub dir: String,
    /// Block structure `itire calibrate` learns into it: `seed` (default),
    /// `itire` or `itire-offsets`.
    #[serde(default)]
    pub cascade: Architecture,
    /// Per sensor preset, another block structure (e.g. `seed-daq =
    /// "itire-offsets"`).
    #[serde(default)]
    pub cascade_by_preset: BTreeMap<String, Architecture>,
}

impl EstimatorRef {
    /// The block structure to learn for the sensor preset `preset`.
    pub fn cascade_for(&self, preset: &str) -> Architecture {
        self.cascade_by_preset.get(preset).copied().unwrap_or(self.cascade)
    }
}

/// The file as written: the car's sections (their types are the vehicle's)
/// beside `[sensor]` and `[estimator]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSections {
    name: String,
    chassis: ChassisConfig,
    suspension: SuspensionConfig,
    steering: SteeringConfig,
    driveline: DrivelineConfig,
    brakes: BrakeConfig,
    aero: AeroConfig,
    tires: TireConfig,
    road: RoadConfig,
    #[serde(default)]
    sensor: toml::Table,
    #[serde(default)]
    estimator: Option<EstimatorRef>,
}

impl VehicleFile {
    /// Reads, parses and checks the file (the car's ranges and tire files,
    /// the estimator's preset names) and loads its tires.
    pub fn load(path: &Path) -> Result<VehicleFile, InputError> {
        let text = crate::error::read_input(path)?;
        let f: FileSections = toml::from_str(&text).map_err(|e| InputError::from_toml(path, &text, &e))?;
        let config = VehicleConfig {
            name: f.name,
            chassis: f.chassis,
            suspension: f.suspension,
            steering: f.steering,
            driveline: f.driveline,
            brakes: f.brakes,
            aero: f.aero,
            tires: f.tires,
            road: f.road,
        };
        config.validate(path, &text)?;
        if let Some(e) = &f.estimator {
            check_presets(e, path, &text)?;
        }
        let vehicle = VehicleModel::new(config, path.parent().unwrap_or(Path::new(".")))?;
        Ok(VehicleFile { vehicle, sensor: f.sensor, estimator: f.estimator })
    }
}

/// `cascade_by_preset` names sensor presets that exist.
fn check_presets(e: &EstimatorRef, path: &Path, text: &str) -> Result<(), InputError> {
    use crate::sensor::config::PRESETS;
    let Some(p) = e.cascade_by_preset.keys().find(|p| !PRESETS.contains(&p.as_str())) else {
        return Ok(());
    };
    let m = format!("unknown sensor preset `{p}`: expected one of {}", PRESETS.join(", "));
    // An inline table (`cascade_by_preset = { … }`) has no line of its own per key.
    let key = if line_of_key(text, p).is_some() { p.as_str() } else { "cascade_by_preset" };
    let e = InputError::new(path, m).field(format!("estimator.cascade_by_preset.{p}"));
    Err(match line_of_key(text, key) {
        Some(line) => e.at_line(line),
        None => e,
    })
}
