//! `itire fmu`: packs a vehicle's four intelligent tires as an FMI 2.0
//! co-simulation FMU. The zip holds `modelDescription.xml` (from the
//! variable table, [`super::vars`]), `binaries/linux64/itire.so` (a copy of
//! the `libitire.so` cargo builds next to the `itire` binary) and
//! `resources/`: `setup.toml`, the two `.tir` files, and per sensor preset
//! with a calibrated estimator its `sensor.toml` and estimator folder
//! (manifest and blocks, byte for byte). Nothing outside the zip is read
//! at run time.

use super::model::{SETUP_FILE, SETUP_FORMAT, SetupFile, TIRE_FILES, preset_dir};
use super::vars::{self, Causality, Defaults, Start};
use crate::error::{Error, InputError, Result};
use crate::estimator::cascade::{MANIFEST, Manifest};
use crate::scenario::{AXLE_DIRS, CosimSettings, estimator_dir, load_estimator, sensor_config};
use crate::sensor::config::PRESETS;
use crate::types::Wheel;
use crate::vehicle_file::VehicleFile;
use sha2::{Digest, Sha256};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The C identifier of the shared library and the FMU.
pub const MODEL_IDENTIFIER: &str = "itire";
/// The library cargo builds next to the `itire` binary.
pub const LIBRARY: &str = "libitire.so";

#[derive(Debug, Clone, clap::Args)]
pub struct FmuArgs {
    /// Vehicle file (default: the built-in F3-like car): its tires, pressures, sensor and estimator.
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Default sensor preset (the `sensor_preset` parameter's start): `modern` or `seed-daq`
    /// (default: the vehicle file's). Every preset with a calibrated estimator is packed.
    #[arg(long)]
    pub sensor: Option<String>,
    /// Default seed of the sensor noise and fault streams (the `seed` parameter's start), as `itire run --seed`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The FMU file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The FMI version of the FMU: 2 (FMI 2.0 co-simulation) or 3 (FMI 3.0 co-simulation); the same
    /// library and node either way.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub fmi: u8,
    /// The FMU's shared library (default: the libitire.so that `cargo build --release` puts next to
    /// the itire binary).
    #[arg(long)]
    pub library: Option<PathBuf>,
}

/// The unpacked content of an FMU: (path in the zip, bytes), and facts for the report.
pub struct Package {
    pub files: Vec<(String, Vec<u8>)>,
    pub guid: String,
    pub version: String,
    pub presets: Vec<String>,
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")).into())
}

/// The estimator files of one preset: each axle's manifest, the blocks it names and its grip model.
fn estimator_files(dir: &Path, into: &Path, files: &mut Vec<(String, Vec<u8>)>) -> Result<()> {
    for axle in AXLE_DIRS {
        let manifest_path = dir.join(axle).join(MANIFEST);
        let text = read_bytes(&manifest_path)?;
        // Scenario loading has checked it; this lists its blocks.
        let manifest: Manifest = serde_json::from_slice(&text)
            .map_err(|e| InputError::new(&manifest_path, format!("not a cascade manifest: {e}")))?;
        let target = into.join(axle);
        for b in &manifest.blocks {
            files.push((zip_path(&target.join(&b.file)), read_bytes(&dir.join(axle).join(&b.file))?));
        }
        files.push((zip_path(&target.join(MANIFEST)), text));
        // The grip model, where the folder has one (the FMU's grip and validity outputs).
        let grip = dir.join(axle).join(crate::estimator::grip::GRIP_FILE);
        if grip.is_file() {
            files.push((zip_path(&target.join(crate::estimator::grip::GRIP_FILE)), read_bytes(&grip)?));
        }
    }
    Ok(())
}

fn zip_path(p: &Path) -> String {
    p.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect::<Vec<_>>().join("/")
}

/// Everything `resources/` and `modelDescription.xml` hold, for `vehicle_path`.
pub fn assemble(vehicle_path: &Path, preset: Option<&str>, seed: u64) -> Result<Package> {
    assemble_fmi(vehicle_path, preset, seed, 2)
}

/// [`assemble`] for FMI `fmi` (2 or 3): the model description differs, so does the GUID.
pub fn assemble_fmi(vehicle_path: &Path, preset: Option<&str>, seed: u64, fmi: u8) -> Result<Package> {
    let describe = |s: &SetupFile, g: &str, v: &str, d: &Defaults| {
        if fmi == 3 { model_description_3(s, g, v, d) } else { model_description(s, g, v, d) }
    };
    let file = VehicleFile::load(vehicle_path)?;
    let vehicle = &file.vehicle;
    let table = &file.sensor;
    let own = table.get("preset").and_then(|v| v.as_str()).unwrap_or("modern").to_string();
    let default_preset = preset.map_or(own, str::to_string);
    let seed = i32::try_from(seed).map_err(|_| {
        InputError::new("<command line>", format!("seed {seed}: an FMI Integer, expected 0 ..= {}", i32::MAX))
            .field("--seed")
    })?;
    let Some(est) = &file.estimator else {
        return Err(InputError::new(vehicle_path, "names no estimator: an intelligent-tire FMU needs one")
            .field("estimator.dir")
            .into());
    };
    let base = vehicle.base_dir.join(&est.dir);

    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut presets = Vec::new();
    for p in PRESETS {
        let dir = estimator_dir(&base, table, Some(p));
        let is_default = p == default_preset;
        if load_estimator(&dir)?.is_none() {
            if is_default {
                return Err(InputError::new(
                    dir.join(AXLE_DIRS[0]).join(MANIFEST),
                    format!(
                        "no calibrated estimator for sensor preset `{p}`: run `itire calibrate --sensor {p} --in-place`"
                    ),
                )
                .into());
            }
            continue;
        }
        let sensor = sensor_config(vehicle_path, table, Some(p))?;
        let text =
            toml::to_string(&sensor).map_err(|e| Error::Other(format!("sensor config as TOML: {e}")))?;
        let root = Path::new("resources").join(preset_dir(p));
        files.push((zip_path(&root.join("sensor.toml")), text.into_bytes()));
        estimator_files(&dir, &root.join("estimator"), &mut files)?;
        presets.push(p.to_string());
    }
    if !presets.contains(&default_preset) {
        return Err(InputError::new(
            "<command line>",
            format!("unknown preset `{default_preset}` (expected `{}`)", PRESETS.join("` or `")),
        )
        .field("--sensor")
        .into());
    }
    let tires = &vehicle.config.tires;
    for (name, file) in TIRE_FILES.iter().zip([&tires.front_file, &tires.rear_file]) {
        files.push((format!("resources/{name}"), read_bytes(&vehicle.base_dir.join(file))?));
    }

    let faults = sensor_config(vehicle_path, table, Some(&default_preset))?.faults;
    let mut setup = SetupFile {
        format: SETUP_FORMAT.into(),
        guid: String::new(),
        itire_version: env!("CARGO_PKG_VERSION").into(),
        vehicle: vehicle.config.name.clone(),
        preset: default_preset,
        presets: presets.clone(),
        seed,
        tire_temperature_c: CosimSettings::default().tire_temperature_c,
        pressure_pa: Wheel::ALL.map(|w| vehicle.pressure(w)),
        friction_scale: vehicle.config.road.friction_scale,
        alpha_star: tires.alpha_star,
        limit_checks: tires.limit_checks,
        step_s: CosimSettings::default().step,
        faults,
    };
    let defaults = Defaults {
        pressure: setup.pressure_pa,
        temperature_c: setup.tire_temperature_c,
        seed,
        preset: setup.preset.clone(),
        presets: presets.clone(),
        grid: setup.step_s,
        faults: setup.faults.clone(),
    };
    // The GUID and version: the crate version, the setup, the variables and
    // every resource file, so a changed calibration (or tire, sensor or
    // interface) is a new FMU.
    let mut hash = Sha256::new();
    hash.update(env!("CARGO_PKG_VERSION"));
    let setup_text =
        |s: &SetupFile| toml::to_string(s).map_err(|e| Error::Other(format!("setup as TOML: {e}")));
    hash.update(setup_text(&setup)?);
    hash.update(describe(&setup, "", "", &defaults));
    files.sort();
    for (name, bytes) in &files {
        hash.update((name.len() as u64).to_le_bytes());
        hash.update(name);
        hash.update((bytes.len() as u64).to_le_bytes());
        hash.update(bytes);
    }
    let h = hash.finalize();
    let hex: String = h.iter().map(|b| format!("{b:02x}")).collect();
    let guid =
        format!("{{{}-{}-{}-{}-{}}}", &hex[0..8], &hex[8..12], &hex[12..16], &hex[16..20], &hex[20..32]);
    let version = format!("{}+{}", env!("CARGO_PKG_VERSION"), &hex[..8]);
    setup.guid = guid.clone();
    files.push((format!("resources/{SETUP_FILE}"), setup_text(&setup)?.into_bytes()));

    let xml = describe(&setup, &guid, &version, &defaults);
    files.insert(0, ("modelDescription.xml".into(), xml.into_bytes()));
    Ok(Package { files, guid, version, presets })
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// A start value as FMI writes it (Rust's shortest round-trip form).
fn real(v: f64) -> String {
    format!("{v:?}")
}

/// `modelDescription.xml` from the variable table.
pub fn model_description(setup: &SetupFile, guid: &str, version: &str, d: &Defaults) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="itire intelligent tires ({})" guid="{guid}" description="{}" author="itire" version="{version}" generationTool="itire {}" variableNamingConvention="structured" numberOfEventIndicators="0">"#,
        escape(&setup.vehicle),
        escape(
            "The four strain-based intelligent tires (L1, R1, L2, R2) of one vehicle: inner-liner strain \
             gauges, DAQ, feature extractor and calibrated fuzzy estimator of alpha, Fz, Fx, Fy. Inputs: the \
             tire state the host simulates (ISO-W, SI)."
        ),
        setup.itire_version,
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>"#
    );
    x.push_str("  <UnitDefinitions>\n");
    for (name, base) in vars::UNITS {
        let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit {base}/></Unit>"#, escape(name));
    }
    x.push_str("  </UnitDefinitions>\n");
    x.push_str("  <DefaultExperiment startTime=\"0.0\" stepSize=\"0.001\"/>\n");
    x.push_str("  <ModelVariables>\n");
    let table = vars::table(d);
    let mut outputs = Vec::new();
    for (i, v) in table.iter().enumerate() {
        let (causality, variability, initial) = match v.causality {
            Causality::Input => ("input", "continuous", None),
            Causality::Output => {
                outputs.push(i + 1);
                ("output", "discrete", Some("calculated"))
            }
            Causality::Parameter => ("parameter", "fixed", Some("exact")),
        };
        let _ = write!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}""#,
            escape(&v.name),
            v.vr,
            escape(&v.description)
        );
        if let Some(initial) = initial {
            let _ = write!(x, r#" initial="{initial}""#);
        }
        x.push_str(">\n      ");
        let unit = v.unit.map(|u| format!(r#" unit="{}""#, escape(u))).unwrap_or_default();
        match &v.start {
            Start::Real(Some(s)) => {
                let _ = write!(x, r#"<Real start="{}"{unit}/>"#, real(*s));
            }
            Start::Real(None) => {
                let _ = write!(x, r#"<Real{unit}/>"#);
            }
            Start::Integer(Some(s)) => {
                let _ = write!(x, r#"<Integer start="{s}"/>"#);
            }
            Start::Integer(None) => x.push_str("<Integer/>"),
            Start::Boolean(b) => {
                let _ = write!(x, r#"<Boolean start="{b}"/>"#);
            }
            Start::String(s) => {
                let _ = write!(x, r#"<String start="{}"/>"#, escape(s));
            }
        }
        x.push_str("\n    </ScalarVariable>\n");
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    // The outputs change only in fmi2DoStep: no direct feedthrough.
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies=""/>"#);
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies=""/>"#);
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// `modelDescription.xml` of the FMI 3.0 FMU from the same variable table
/// (plus the independent variable `time`).
pub fn model_description_3(setup: &SetupFile, token: &str, version: &str, d: &Defaults) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="itire intelligent tires ({})" instantiationToken="{token}" description="{}" author="itire" version="{version}" generationTool="itire {}" variableNamingConvention="structured">"#,
        escape(&setup.vehicle),
        escape(
            "The four strain-based intelligent tires (L1, R1, L2, R2) of one vehicle: inner-liner strain \
             gauges, DAQ, feature extractor and calibrated fuzzy estimator of alpha, Fz, Fx, Fy. Inputs: the \
             tire state the host simulates (ISO-W, SI)."
        ),
        setup.itire_version,
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false" providesEvaluateDiscreteStates="false"/>"#
    );
    x.push_str("  <UnitDefinitions>\n");
    for (name, base) in vars::UNITS {
        let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit {base}/></Unit>"#, escape(name));
    }
    x.push_str("  </UnitDefinitions>\n");
    x.push_str("  <DefaultExperiment startTime=\"0.0\" stepSize=\"0.001\"/>\n");
    x.push_str("  <ModelVariables>\n");
    let _ = writeln!(
        x,
        r#"    <Float64 name="time" valueReference="{}" causality="independent" variability="continuous" unit="s" description="simulated time: the end of the last step"/>"#,
        super::abi3::TIME_VR
    );
    let mut outputs = Vec::new();
    for v in vars::table(d) {
        let (causality, variability, initial) = match v.causality {
            Causality::Input => ("input", "continuous", None),
            Causality::Output => {
                outputs.push(v.vr);
                ("output", "discrete", Some("calculated"))
            }
            Causality::Parameter => ("parameter", "fixed", Some("exact")),
        };
        let element = match &v.start {
            Start::Real(_) => "Float64",
            Start::Integer(_) => "Int32",
            Start::Boolean(_) => "Boolean",
            Start::String(_) => "String",
        };
        let _ = write!(
            x,
            r#"    <{element} name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}""#,
            escape(&v.name),
            v.vr,
            escape(&v.description)
        );
        if let Some(initial) = initial {
            let _ = write!(x, r#" initial="{initial}""#);
        }
        if let Some(u) = v.unit {
            let _ = write!(x, r#" unit="{}""#, escape(u));
        }
        match &v.start {
            Start::Real(Some(s)) => {
                let _ = writeln!(x, r#" start="{}"/>"#, real(*s));
            }
            Start::Integer(Some(s)) => {
                let _ = writeln!(x, r#" start="{s}"/>"#);
            }
            Start::Boolean(b) => {
                let _ = writeln!(x, r#" start="{b}"/>"#);
            }
            Start::String(s) => {
                let _ = writeln!(x, r#">"#);
                let _ = writeln!(x, r#"      <Start value="{}"/>"#, escape(s));
                let _ = writeln!(x, "    </{element}>");
            }
            Start::Real(None) | Start::Integer(None) => x.push_str("/>\n"),
        }
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    // The outputs change only in fmi3DoStep: no direct feedthrough.
    for vr in &outputs {
        let _ = writeln!(x, r#"    <Output valueReference="{vr}" dependencies=""/>"#);
    }
    for vr in &outputs {
        let _ = writeln!(x, r#"    <InitialUnknown valueReference="{vr}" dependencies=""/>"#);
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// The shared library next to the running executable (`cargo build`
/// refreshes it with the binary; `cargo test` builds it into `deps/` only).
pub fn library_path() -> Result<PathBuf> {
    let exe = std::env::current_exe()
        .map_err(|e| Error::Other(format!("cannot find the itire executable: {e}")))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let lib = dir.join(LIBRARY);
    if !lib.is_file() {
        return Err(InputError::new(
            &lib,
            format!(
                "missing: the FMU's binary is the {LIBRARY} cargo builds next to the itire binary \
                 (`cargo build --release` builds both)"
            ),
        )
        .into());
    }
    Ok(lib)
}

/// Writes the files as a zip (deflated, fixed timestamps: the same inputs
/// give the same bytes).
pub fn zip(files: &[(String, Vec<u8>)]) -> Result<Vec<u8>> {
    use zip::write::SimpleFileOptions;
    let fail = |e: zip::result::ZipError| Error::Other(format!("writing the FMU zip: {e}"));
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    for (name, bytes) in files {
        w.start_file(name.as_str(), options).map_err(fail)?;
        w.write_all(bytes)?;
    }
    Ok(w.finish().map_err(fail)?.into_inner())
}

/// Writes `resources/` of a package into `dir` (bench, tests: an unpacked FMU).
pub fn write_resources(package: &Package, dir: &Path) -> Result<()> {
    for (name, bytes) in &package.files {
        if let Some(rest) = name.strip_prefix("resources/") {
            let path = dir.join(rest);
            if let Some(parent) = path.parent() {
                crate::error::create_dir_all(parent)?;
            }
            std::fs::write(&path, bytes).map_err(|e| InputError::new(&path, format!("cannot write: {e}")))?;
        }
    }
    Ok(())
}

/// `itire fmu`.
pub fn run(a: &FmuArgs) -> Result<()> {
    crate::error::check_output_file(&a.out)?;
    let vehicle = a.vehicle.clone().unwrap_or_else(crate::scenario::default_vehicle_path);
    let lib = match &a.library {
        Some(p) if p.is_file() => p.clone(),
        Some(p) => {
            return Err(InputError::new(p, "not a file: expected the FMU's shared library")
                .field("--library")
                .into());
        }
        None => library_path()?,
    };
    let mut package = assemble_fmi(&vehicle, a.sensor.as_deref(), a.seed, a.fmi)?;
    // FMI 3.0 names the platform folder <arch>-<os>.
    let platform = if a.fmi == 3 { "x86_64-linux" } else { "linux64" };
    package.files.insert(1, (format!("binaries/{platform}/{MODEL_IDENTIFIER}.so"), read_bytes(&lib)?));
    let bytes = zip(&package.files)?;
    crate::error::write_atomic(&a.out, &bytes)?;
    eprintln!(
        "wrote {} ({:.1} MB, FMI {}.0 co-simulation, GUID {}, version {}, presets {})",
        a.out.display(),
        bytes.len() as f64 / 1e6,
        a.fmi,
        package.guid,
        package.version,
        package.presets.join(", ")
    );
    Ok(())
}
