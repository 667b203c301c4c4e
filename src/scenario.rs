//! A scenario: one vehicle file and one maneuver file (plus command-line
//! overrides), loaded and checked into one value the co-simulation runs.

use crate::error::{Error, InputError, Result, num};
use crate::estimator::cascade::{Cascade, MANIFEST, WheelEstimator};
use crate::maneuver::ManeuverSpec;
pub use crate::node::Protocol;
use crate::node::TireNode;
use crate::sensor::{SensorConfig, TireGeometry};
use crate::trends::FeatureTrends;
use crate::vehicle::VehicleModel;
use crate::vehicle_file::VehicleFile;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the built-in files live (the crate root, so `cargo run` works from a
/// clone; an installed binary finds them through `ITIRE_HOME`).
pub fn data_root() -> PathBuf {
    if let Ok(home) = std::env::var("ITIRE_HOME") {
        return PathBuf::from(home);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn default_vehicle_path() -> PathBuf {
    data_root().join("vehicles/f3.toml")
}

/// The folder of the built-in maneuver files.
fn builtin_maneuver_dir() -> PathBuf {
    data_root().join("maneuvers")
}

pub fn maneuver_path(name: &str) -> PathBuf {
    let p = Path::new(name);
    if p.extension().is_some() || p.components().count() > 1 {
        p.to_path_buf()
    } else {
        builtin_maneuver_dir().join(format!("{name}.toml"))
    }
}

pub use crate::maneuver::spec::SPEED_RANGE_KMH;

/// Refuses a speed outside [`SPEED_RANGE_KMH`], naming the option it came from.
pub fn check_speed(speed_kmh: f64, option: &str) -> Result<(), InputError> {
    if speed_kmh.is_finite() && SPEED_RANGE_KMH.contains(&speed_kmh) {
        return Ok(());
    }
    let (lo, hi) = (SPEED_RANGE_KMH.start(), SPEED_RANGE_KMH.end());
    Err(InputError::new("<command line>", format!("speed {} km/h: expected {lo} ..= {hi}", num(speed_kmh)))
        .field(option))
}

/// The names of the built-in maneuvers (the files in `maneuvers/`), sorted.
pub fn builtin_maneuvers() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(builtin_maneuver_dir())
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names
}

/// The `[sensor]` table of a vehicle file (the `modern` preset where it is
/// silent), with an optional preset override from the command line. Errors
/// name the vehicle file and the line of the field.
pub fn sensor_config(
    vehicle_path: &Path,
    table: &toml::Table,
    preset: Option<&str>,
) -> Result<SensorConfig, InputError> {
    let text =
        toml::to_string(table).map_err(|e| InputError::new(vehicle_path, e.to_string()).field("sensor"))?;
    let locate = |mut e: InputError| {
        e.file = vehicle_path.to_path_buf();
        let file_text = crate::error::read_input(vehicle_path).unwrap_or_default();
        e.line = e.field.as_deref().and_then(|f| crate::error::line_of_field(&file_text, f));
        e
    };
    let mut config = SensorConfig::from_toml_str(&text)
        .map_err(|e| parse_error(vehicle_path).unwrap_or_else(|| locate(e)))?;
    if let Some(p) = preset {
        config.preset = p.to_string();
        config.validate().map_err(|mut e| {
            e.file = PathBuf::from("<command line>");
            e.field = Some("--sensor".into());
            e
        })?;
    }
    Ok(config)
}

/// A type error or unknown key in a vehicle file's `[sensor]` table, located in
/// the file itself (the table's own parse reports byte offsets into its
/// re-serialized text, which name no line and no key); `None` when the table
/// parses.
fn parse_error(vehicle_path: &Path) -> Option<InputError> {
    #[derive(serde::Deserialize)]
    struct SensorOnly {
        #[serde(default)]
        #[allow(dead_code)]
        sensor: SensorConfig,
    }
    let text = crate::error::read_input(vehicle_path).ok()?;
    let e = toml::from_str::<SensorOnly>(&text).err()?;
    Some(InputError::from_toml(vehicle_path, &text, &e))
}

/// The estimator folder for a sensor preset: the vehicle's own folder for the
/// preset its `[sensor]` table names (default `modern`); `<dir>-<preset>`
/// for another one (an estimator is calibrated for one DAQ).
pub fn estimator_dir(dir: &Path, sensor_table: &toml::Table, preset: Option<&str>) -> PathBuf {
    let own = sensor_table.get("preset").and_then(|v| v.as_str()).unwrap_or("modern");
    match preset {
        Some(p) if p != own => {
            let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            dir.with_file_name(format!("{name}-{p}"))
        }
        _ => dir.to_path_buf(),
    }
}

/// Files loaded once per folder and process: a sweep builds many scenarios
/// from the same calibration, which is read-only once loaded.
struct FolderCache<T>(std::sync::OnceLock<std::sync::Mutex<std::collections::HashMap<PathBuf, Arc<T>>>>);

impl<T> FolderCache<T> {
    const fn new() -> Self {
        FolderCache(std::sync::OnceLock::new())
    }

    fn get_or_load(&self, dir: &Path, load: impl FnOnce(&Path) -> Result<T>) -> Result<Arc<T>> {
        let key = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
        let cache = self.0.get_or_init(Default::default);
        if let Some(v) = cache.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Ok(v);
        }
        let v = Arc::new(load(dir)?);
        if let Ok(mut m) = cache.lock() {
            m.insert(key, Arc::clone(&v));
        }
        Ok(v)
    }
}

/// A calibrated cascade, loaded once per folder and process.
fn cached_cascade(dir: &Path) -> Result<Arc<Cascade>> {
    static CACHE: FolderCache<Cascade> = FolderCache::new();
    CACHE.get_or_load(dir, Cascade::load)
}

/// The calibrated estimator of each axle's tire (front, rear) in a vehicle's
/// estimator folder (loaded once per process), or none when the folder holds
/// neither; half an estimator is an error.
pub fn load_estimator(dir: &Path) -> Result<Option<[Arc<Cascade>; 2]>> {
    let [front, rear] = AXLE_DIRS.map(|a| dir.join(a));
    match (front.join(MANIFEST).exists(), rear.join(MANIFEST).exists()) {
        (true, true) => Ok(Some([cached_cascade(&front)?, cached_cascade(&rear)?])),
        (false, false) => Ok(None),
        // Half an estimator is a broken calibration, not none.
        (has_front, _) => {
            let missing = if has_front { &rear } else { &front };
            Err(InputError::new(
                missing.join(MANIFEST),
                "missing, while the other axle's estimator is there: run `itire calibrate --in-place` again",
            )
            .into())
        }
    }
}

/// The calibrated estimator of each axle's tire (front, rear), when there is one.
pub type AxleEstimators = Option<[Arc<Cascade>; 2]>;

/// A vehicle's estimator for the sensor preset ([`load_estimator`] of its
/// estimator folder), and the folder it is in or was looked for (none when
/// the vehicle file names no estimator).
pub fn vehicle_estimator(
    vehicle_path: &Path,
    file: &VehicleFile,
    sensor_preset: Option<&str>,
) -> Result<(AxleEstimators, Option<PathBuf>)> {
    let estimator_dir = file
        .estimator
        .as_ref()
        .map(|e| estimator_dir(&file.vehicle.base_dir.join(&e.dir), &file.sensor, sensor_preset));
    let estimator = match &estimator_dir {
        // A folder named and holding no estimator is a typo or a missing
        // calibration, not a run without estimates.
        Some(dir) => match load_estimator(dir)? {
            Some(e) => Some(e),
            None => {
                let text = crate::error::read_input(vehicle_path).unwrap_or_default();
                let mut e = InputError::new(
                    vehicle_path,
                    format!(
                        "no estimator in {} (expected {} and {}): fix the folder, run `itire calibrate \
                         --in-place`, or remove the [estimator] section to run without estimates",
                        dir.display(),
                        Path::new(AXLE_DIRS[0]).join(MANIFEST).display(),
                        Path::new(AXLE_DIRS[1]).join(MANIFEST).display(),
                    ),
                )
                .field("estimator.dir");
                e.line = crate::error::line_of_field(&text, "estimator.dir");
                return Err(e.into());
            }
        },
        None => None,
    };
    Ok((estimator, estimator_dir))
}

/// Sub-folders of a vehicle's estimator folder: one calibration per axle's
/// tire (the car runs different front and rear tires).
pub const AXLE_DIRS: [&str; 2] = ["front", "rear"];

/// Settings of the co-simulation master.
#[derive(Debug, Clone, PartialEq)]
pub struct CosimSettings {
    /// Communication step \[s].
    pub step: f64,
    /// Scoring starts this long after the start (sensors and estimator warm up).
    pub warmup: f64,
    /// Tire (and DAQ) temperature during the run [°C].
    pub tire_temperature_c: f64,
    /// Safety stop \[s]. A course ends itself (its driver gives up after
    /// twice the time the course takes at the entry speed, plus 10 s), and
    /// the SWD program has a fixed length; this stops whatever does not.
    pub max_duration: f64,
}

impl Default for CosimSettings {
    fn default() -> Self {
        Self { step: 1e-3, warmup: 0.5, tire_temperature_c: 25.0, max_duration: 600.0 }
    }
}

/// A car and its four intelligent tires, without a maneuver: the vehicle,
/// its sensor, each axle's estimator, where the features come from and the
/// seed. A run ([`Scenario`]), a replay and the FMU drive the tires from one.
#[derive(Clone)]
pub struct CarSetup {
    pub vehicle_path: PathBuf,
    pub vehicle: VehicleModel,
    pub seed: u64,
    pub sensor: SensorConfig,
    /// The calibrated estimator of each axle's tire (front, rear), when the
    /// vehicle has one.
    pub estimator: AxleEstimators,
    /// Where the vehicle's estimator is, or was looked for (none when the
    /// vehicle file names no estimator).
    pub estimator_dir: Option<PathBuf>,
    pub settings: CosimSettings,
    /// Where the nodes' features come from ([`CarSetup::with_protocol`]).
    pub protocol: Protocol,
    /// The rig's feature trends of each axle's tire (front, rear), beside its
    /// estimator: loaded for the seed protocol.
    pub trends: Option<[Arc<FeatureTrends>; 2]>,
}

impl CarSetup {
    /// The car of the vehicle file at `vehicle_path`, its sensor preset
    /// overridden by `sensor_preset`.
    pub fn load(vehicle_path: &Path, sensor_preset: Option<&str>, seed: u64) -> Result<CarSetup> {
        Self::from_file(vehicle_path, VehicleFile::load(vehicle_path)?, sensor_preset, seed)
    }

    fn from_file(
        vehicle_path: &Path,
        file: VehicleFile,
        sensor_preset: Option<&str>,
        seed: u64,
    ) -> Result<CarSetup> {
        let sensor = sensor_config(vehicle_path, &file.sensor, sensor_preset)?;
        let (estimator, estimator_dir) = vehicle_estimator(vehicle_path, &file, sensor_preset)?;
        Ok(CarSetup {
            vehicle_path: vehicle_path.to_path_buf(),
            vehicle: file.vehicle,
            seed,
            sensor,
            estimator,
            estimator_dir,
            settings: CosimSettings::default(),
            protocol: Protocol::Realistic,
            trends: None,
        })
    }

    /// The car on a road of friction scale `friction` (None: the vehicle
    /// file's `[road] friction_scale`); `option` names where it came from.
    pub fn with_road_friction(mut self, friction: Option<f64>, option: &str) -> Result<CarSetup> {
        if let Some(mu) = friction {
            self.vehicle.set_road_friction(mu, option)?;
        }
        Ok(self)
    }

    /// The car under `protocol`; the seed protocol loads the rig's feature
    /// trends from beside each axle's estimator.
    pub fn with_protocol(mut self, protocol: Protocol) -> Result<CarSetup> {
        let dir = self.estimator_dir.as_deref().filter(|_| self.estimator.is_some());
        if protocol == Protocol::Seed && self.trends.is_none() {
            self.trends = Some(load_trends(dir)?);
        }
        self.protocol = protocol;
        Ok(self)
    }

    /// The estimator calibrated for this wheel's tire.
    pub fn cascade_for(&self, wheel: crate::types::Wheel) -> Option<&Arc<Cascade>> {
        self.estimator.as_ref().map(|e| &e[axle_of(wheel)])
    }

    /// The rig trends of this wheel's tire (seed protocol).
    pub fn trends_for(&self, wheel: crate::types::Wheel) -> Option<&Arc<FeatureTrends>> {
        self.trends.as_ref().map(|t| &t[axle_of(wheel)])
    }

    /// The intelligent tire of `wheel` on this car: its sensor chain (or the
    /// rig trends, seed protocol) and `estimator`, by default its axle's
    /// calibrated one (None when the car has none).
    pub fn tire_node(
        &self,
        wheel: crate::types::Wheel,
        estimator: Option<WheelEstimator>,
    ) -> Result<TireNode> {
        let estimator =
            estimator.or_else(|| self.cascade_for(wheel).map(|c| WheelEstimator::new(c.clone(), wheel)));
        let geometry = TireGeometry::from_tire(self.vehicle.tire_params(wheel));
        TireNode::for_protocol(
            self.protocol,
            &self.sensor,
            geometry,
            self.trends_for(wheel),
            wheel,
            self.seed,
            estimator,
        )
    }
}

/// Index of a wheel's axle in the per-axle arrays (0 front, 1 rear).
fn axle_of(wheel: crate::types::Wheel) -> usize {
    if wheel.is_front() { 0 } else { 1 }
}

/// One run's inputs: a car ([`CarSetup`]) and the maneuver it drives.
#[derive(Clone)]
pub struct Scenario {
    pub car: CarSetup,
    pub maneuver_path: PathBuf,
    pub maneuver: ManeuverSpec,
    pub speed_kmh: f64,
    /// The road the run drives on: the maneuver file's first `[[road]]`, or
    /// one friction (the vehicle file's `[road] friction_scale`, `--friction`).
    pub road: crate::road::Road,
    /// The controller in the master's step (the maneuver file's `[control]`,
    /// `--controller`); None: the driver's pedal alone.
    pub controller: Option<crate::control::ControllerSpec>,
}

impl Scenario {
    pub fn load(
        vehicle_path: &Path,
        maneuver_path: &Path,
        speed_kmh: Option<f64>,
        seed: u64,
        sensor_preset: Option<&str>,
    ) -> Result<Scenario> {
        let file = VehicleFile::load(vehicle_path)?;
        if !maneuver_path.exists() && maneuver_path.parent() == Some(builtin_maneuver_dir().as_path()) {
            let name = maneuver_path.file_stem().unwrap_or_default().to_string_lossy();
            return Err(Error::usage(format!(
                "no built-in maneuver `{name}` (built-in: {}) and no file of that name",
                builtin_maneuvers().join(", ")
            )));
        }
        let maneuver = ManeuverSpec::load(maneuver_path)?;
        let speed_kmh = speed_kmh.unwrap_or_else(|| maneuver.default_speed_kmh());
        check_speed(speed_kmh, "--speed-kmh")?;
        let car = CarSetup::from_file(vehicle_path, file, sensor_preset, seed)?;
        let road = match maneuver.roads.first() {
            Some(r) => r.clone(),
            None => crate::road::Road::uniform(car.vehicle.config.road.friction_scale),
        };
        let controller = match &maneuver.control {
            None => None,
            Some(c) => crate::control::ControllerSpec::parse(&c.controller, c.source.as_deref())
                .map_err(|m| maneuver.field_err("control", "controller", m))?,
        };
        Ok(Scenario {
            car,
            maneuver_path: maneuver_path.to_path_buf(),
            maneuver,
            speed_kmh,
            road,
            controller,
        })
    }

    /// The scenario on a road of friction scale `friction` ([`CarSetup::with_road_friction`]):
    /// one friction everywhere, in place of the maneuver file's road.
    pub fn with_road_friction(mut self, friction: Option<f64>, option: &str) -> Result<Scenario> {
        self.car = self.car.with_road_friction(friction, option)?;
        if let Some(mu) = friction {
            self.road = crate::road::Road::uniform(mu);
        }
        Ok(self)
    }

    /// The scenario on the maneuver file's road named `name` (None: as it is);
    /// `option` names where the name came from.
    pub fn with_road(mut self, name: Option<&str>, option: &str) -> Result<Scenario> {
        let Some(name) = name else { return Ok(self) };
        match self.maneuver.roads.iter().find(|r| r.name == name) {
            Some(r) => self.road = r.clone(),
            None => {
                let names: Vec<&str> = self.maneuver.roads.iter().map(|r| r.name.as_str()).collect();
                let have = if names.is_empty() {
                    "it has no [[road]] tables (use --friction for one friction)".to_string()
                } else {
                    format!("expected one of {}", names.join(", "))
                };
                return Err(InputError::new(
                    "<command line>",
                    format!("{} has no road `{name}`: {have}", self.maneuver_path.display()),
                )
                .field(option)
                .into());
            }
        }
        Ok(self)
    }

    /// The scenario with `controller` fed by `source` in place of the
    /// maneuver file's `[control]` (None: as the file says; a source alone
    /// changes the file's controller's source); `option` names the options.
    pub fn with_controller(
        mut self,
        controller: Option<&str>,
        source: Option<&str>,
        option: &str,
    ) -> Result<Scenario> {
        let name = match (controller, self.controller) {
            (Some(c), _) => c.to_string(),
            (None, Some(spec)) => spec.kind.as_str().to_string(),
            (None, None) => match source {
                Some(_) => {
                    return Err(InputError::new(
                        "<command line>",
                        "a source needs a controller: give --controller abs, abs-force or yaw",
                    )
                    .field(option)
                    .into());
                }
                None => return Ok(self),
            },
        };
        let source = source.map(str::to_string).or_else(|| {
            if controller.is_some() { None } else { self.controller.map(|s| s.source.as_str().to_string()) }
        });
        self.controller = crate::control::ControllerSpec::parse(&name, source.as_deref())
            .map_err(|m| InputError::new("<command line>", m).field(option))?;
        Ok(self)
    }

    /// The scenario with its sine with dwell steered at `multiple` × A (None:
    /// the maneuver file's amplitude); `option` names where it came from.
    pub fn with_swd_amplitude(mut self, multiple: Option<f64>, option: &str) -> Result<Scenario> {
        if let Some(m) = multiple {
            self.maneuver.set_swd_multiple(m, option)?;
        }
        Ok(self)
    }

    /// The scenario under `protocol` ([`CarSetup::with_protocol`]).
    pub fn with_protocol(mut self, protocol: Protocol) -> Result<Scenario> {
        self.car = self.car.with_protocol(protocol)?;
        Ok(self)
    }
}

/// The rig's feature trends of both axles, from beside the calibrated
/// estimator in `estimator_dir` (None: the vehicle has no estimator): what
/// the seed protocol needs.
fn load_trends(estimator_dir: Option<&Path>) -> Result<[Arc<FeatureTrends>; 2]> {
    let Some(dir) = estimator_dir else {
        return Err(Error::usage(
            "--protocol seed needs the vehicle's calibrated estimator and its rig trends: run `itire calibrate` first",
        ));
    };
    let [front, rear] = AXLE_DIRS.map(|a| dir.join(a));
    Ok([cached_trends(&front)?, cached_trends(&rear)?])
}

/// [`FeatureTrends::load`], once per folder and process (a sweep loads them per run).
fn cached_trends(dir: &Path) -> Result<Arc<FeatureTrends>> {
    static CACHE: FolderCache<FeatureTrends> = FolderCache::new();
    CACHE.get_or_load(dir, FeatureTrends::load)
}
