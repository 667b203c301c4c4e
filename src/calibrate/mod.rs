//! `itire rig` and `itire calibrate`: run the virtual rig (or read its CSV),
//! learn the cascade (seed or `itire` blocks) by Wang–Mendel and a least-
//! squares consequent fit, score it on held-out and off-grid rig conditions,
//! check each car tire's gauges on the rig (span check), fit the Pacejka
//! baseline, and write one `.fis` per block plus a manifest.
//!
//! Only calibration data reaches the estimator: the rig's conditions and
//! features. Nothing from the runs that are later scored.
//!
//! The rooms, in pipeline order: `rig_data` (the DOE, rig CSVs, the fit
//! report), `learn` (block plans and the cascade's learning) with
//! `consequents` (the least-squares consequent fit), `rig_score` (scoring on
//! rig rows), `span` (the span check of each car tire); this file holds the
//! command-line arguments and the orchestration.

pub mod compact;
mod consequents;
pub mod first_order;
mod learn;
mod rig_data;
mod rig_score;
mod span;

pub use learn::{BlockPlan, CascadeSettings, Learned, learn_cascade};
pub use rig_data::{doe_by_name, fit_report};
pub use rig_score::score_on_rig;
pub use span::{span_check, span_check_units};

use crate::error::{Error, Result, write_atomic};
use crate::estimator::baseline::{FitOptions, PacejkaFit};
use crate::estimator::cascade::{Architecture, Cascade, MANIFEST, RESIDUAL_KNOTS};
use crate::estimator::grip::{GRIP_FILE, GripModel, RigPoint};
use crate::metrics::ErrorAccumulator;
use crate::rig::{self, Doe, RigSettings};
use crate::scenario::{AXLE_DIRS, default_vehicle_path};
use crate::sensor::SensorConfig;
use crate::trends::{FeatureTrends, TRENDS_FILE};
use crate::types::{Feature, Quantity, Wheel};
use crate::vehicle_file::VehicleFile;
use rig_data::rig_csv_of;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct RigArgs {
    /// Output folder for rig.csv, fits.md (and plots).
    #[arg(long, default_value = "out/rig")]
    pub out: PathBuf,
    /// Design of experiment: `seed` (the paper's), `vehicle` (the car's envelope, what
    /// `calibrate` learns from) or `vehicle-surfaces` (out to 130 km/h, 3 kN and ±10° on the dry
    /// surface, plus two wetter ones, friction 0.7 and 0.4; for `calibrate --rig`).
    #[arg(long, default_value = "vehicle")]
    pub preset: String,
    /// Vehicle file whose front tire and sensor go on the rig.
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Seed of the rig's random streams (sensor noise, drift); the same seed gives the same rig.csv.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sensor unit on the rig: `rig` (the calibration tire) or a car wheel (L1, R1, L2, R2).
    #[arg(long, default_value = "rig")]
    pub unit: String,
    /// Which of the car's tires goes on the rig: `front` or `rear`.
    #[arg(long, default_value = "front")]
    pub axle: String,
    /// Write PNG plots of the main trends.
    #[arg(long)]
    pub plots: bool,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("destination").required(true).args(["out", "in_place"])))]
pub struct CalibrateArgs {
    /// Learn from recorded rig data instead of running the rig: a folder with
    /// `front/rig.csv` and `rear/rig.csv` (what `itire rig --axle front --out
    /// DIR/front` and `--axle rear --out DIR/rear` write) or `front.csv` and
    /// `rear.csv`; or one CSV for both axles' tires.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Sensor preset of the DAQ to calibrate for (default: the vehicle's);
    /// another preset's estimator goes to `<estimator dir>-<preset>`.
    #[arg(long)]
    pub sensor: Option<String>,
    /// Output folder for the new estimator (`DIR/front`, `DIR/rear`). Give this
    /// or `--in-place`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite the vehicle's own estimator folder (for the built-in car the
    /// committed `vehicles/f3/estimator/`, which every run and test loads).
    #[arg(long = "in-place")]
    pub in_place: bool,
    /// Vehicle file whose tires and sensor are calibrated (default: the built-in F3-like car).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Seed of the rig runs' random streams and of the learning; the same seed gives the same blocks.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Block structure to learn (default: the vehicle file's `[estimator] cascade`, else `seed`).
    #[arg(long, value_enum)]
    pub cascade: Option<Architecture>,
    /// Rule bases to learn.
    #[arg(long, value_enum, default_value_t = crate::calibrate::compact::RuleBase::default())]
    pub rule_base: crate::calibrate::compact::RuleBase,
    /// Only fit the rig's feature trends (what `--protocol seed` reads) and
    /// write `trends.json` into each axle's estimator folder, leaving the
    /// estimator's own files as they are.
    #[arg(long)]
    pub trends_only: bool,
    /// Only fit the grip model (the rig's peak force coefficient per load,
    /// `grip.json`: the grip estimate and the validity flags) into each
    /// axle's estimator folder, leaving the estimator's other files as they are.
    #[arg(long, conflicts_with = "trends_only")]
    pub grip_only: bool,
}

fn sensor_of(vehicle_path: &Path, file: &VehicleFile) -> Result<SensorConfig> {
    Ok(crate::scenario::sensor_config(vehicle_path, &file.sensor, None)?)
}

fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(len);
    pb.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{spinner}} {what} {{bar:30}} {{pos}}/{{len}} [{{elapsed}}]"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    pb
}

pub fn run_rig(a: &RigArgs) -> Result<()> {
    let vehicle = a.vehicle.clone().unwrap_or_else(default_vehicle_path);
    let file = VehicleFile::load(&vehicle)?;
    let sensor = sensor_of(&vehicle, &file)?;
    let model = &file.vehicle;
    if a.unit != "rig" && Wheel::from_name(&a.unit).is_none() {
        return Err(Error::usage(format!("--unit `{}`: expected rig, L1, R1, L2 or R2", a.unit)));
    }
    let wheel = match a.axle.as_str() {
        "front" => Wheel::L1,
        "rear" => Wheel::L2,
        other => return Err(Error::usage(format!("--axle `{other}`: expected `front` or `rear`"))),
    };
    let tire = model.tire_params(wheel);
    let doe = doe_by_name(&a.preset, model.pressure(wheel) / 1e5)?;
    let settings = RigSettings { seed: a.seed, unit: a.unit.clone(), ..Default::default() };
    // Refuse an unusable output folder before the rig runs, not after.
    crate::error::create_dir_all(&a.out)?;
    let pb = progress(doe.conditions().len() as u64, "rig");
    let rows = rig::run_doe(tire, &sensor, &doe, &settings, Some(&pb));
    pb.finish_and_clear();
    rig::write_csv(&a.out.join("rig.csv"), &rows)?;
    let fits = fit_report(&rows);
    write_atomic(&a.out.join("fits.md"), fits.as_bytes())?;
    crate::outln!("{fits}")?;
    if a.plots {
        crate::plots::rig_figures(&a.out, &rows)?;
    }
    eprintln!("{} conditions → {}", rows.len(), a.out.join("rig.csv").display());
    Ok(())
}

pub fn run_calibrate(a: &CalibrateArgs) -> Result<()> {
    let vehicle = a.vehicle.clone().unwrap_or_else(default_vehicle_path);
    let file = VehicleFile::load(&vehicle)?;
    let model = &file.vehicle;
    let sensor = crate::scenario::sensor_config(&vehicle, &file.sensor, a.sensor.as_deref())?;
    let out = match &a.out {
        Some(o) => o.clone(),
        None => match &file.estimator {
            Some(e) => crate::scenario::estimator_dir(
                &model.base_dir.join(&e.dir),
                &file.sensor,
                a.sensor.as_deref(),
            ),
            None => {
                return Err(Error::usage(format!(
                    "--in-place: {} names no estimator folder ([estimator] dir); give --out DIR",
                    vehicle.display()
                )));
            }
        },
    };
    // Every axle's rig data is found before anything is learned.
    let rig_csvs: Option<Vec<PathBuf>> = a
        .rig
        .as_ref()
        .map(|path| AXLE_DIRS.iter().map(|axle| rig_csv_of(path, axle)).collect::<Result<_, _>>())
        .transpose()?;
    // One calibration per axle's tire: the car runs different front and rear tires.
    for (axle, dir) in AXLE_DIRS.iter().enumerate() {
        let wheels = if axle == 0 { [Wheel::L1, Wheel::R1] } else { [Wheel::L2, Wheel::R2] };
        let tire = model.tire_params(wheels[0]);
        let pressure_bar = model.pressure(wheels[0]) / 1e5;
        let doe = Doe::vehicle(pressure_bar);
        let rows = match &rig_csvs {
            Some(csvs) => rig::from_csv(&csvs[axle])?,
            None => {
                let settings = RigSettings { seed: a.seed, ..Default::default() };
                let pb = progress(doe.conditions().len() as u64, &format!("rig, {dir} tire"));
                let rows = rig::run_doe(tire, &sensor, &doe, &settings, Some(&pb));
                pb.finish_and_clear();
                rows
            }
        };
        let trends = FeatureTrends::fit(&rows)?;
        let points: Vec<RigPoint> = rows
            .iter()
            .map(|r| RigPoint { friction: r.condition.friction, fz: r.condition.fz, fx: r.fx, fy: r.fy })
            .collect();
        let grip = GripModel::fit(&points, rig::REFERENCE_SURFACE)?;
        let axle_dir = out.join(dir);
        if a.grip_only {
            grip.save(&axle_dir)?;
            eprintln!("wrote {} ({})", axle_dir.join(GRIP_FILE).display(), grip.summary());
            continue;
        }
        if a.trends_only {
            crate::error::create_dir_all(&axle_dir)?;
            trends.save(&axle_dir)?;
            eprintln!("wrote {} ({})", axle_dir.join(TRENDS_FILE).display(), trends.summary());
            continue;
        }
        let doe_json = match &rig_csvs {
            Some(csvs) => {
                serde_json::json!({ "rig_csv": csvs[axle].display().to_string(), "conditions": rows.len() })
            }
            None => serde_json::to_value(&doe).unwrap_or_default(),
        };
        let architecture = a
            .cascade
            .or_else(|| file.estimator.as_ref().map(|e| e.cascade_for(&sensor.preset)))
            .unwrap_or_default();
        let settings = crate::calibrate::compact::settings_for(a.rule_base, architecture);
        let mut learned = learn_cascade(&rows, &settings, a.seed, doe_json, &sensor.preset)?;
        // Conditions between the learning levels, with their own noise.
        let off_grid = match &rig_csvs {
            Some(_) => None,
            None => {
                let mid = doe.midpoints();
                let rig_settings = RigSettings { seed: a.seed + 1, ..Default::default() };
                let pb = progress(mid.conditions().len() as u64, &format!("off-grid check, {dir} tire"));
                let rows = rig::run_doe(tire, &sensor, &mid, &rig_settings, Some(&pb));
                pb.finish_and_clear();
                let cascade = Cascade::from_parts(learned.manifest.clone(), learned.defs.clone())?;
                Some((mid.conditions().len(), score_on_rig(&cascade, &rows, settings.max_utilisation)))
            }
        };
        let uncorrected = Cascade::from_parts(learned.manifest.clone(), learned.defs.clone())?;
        for w in wheels {
            let correction = span_check(tire, &sensor, w.name(), pressure_bar, a.seed, &uncorrected);
            learned.manifest.unit_corrections.push(correction);
        }
        let alpha: Vec<f64> = rows.iter().map(|r| r.condition.alpha_deg.to_radians()).collect();
        let fz: Vec<f64> = rows.iter().map(|r| r.condition.fz).collect();
        let fy: Vec<f64> = rows.iter().map(|r| r.fy).collect();
        let fit = PacejkaFit::fit(&alpha, &fz, &fy, &FitOptions::default())?;
        learned.manifest.baseline = Some(fit.model);
        if a.in_place {
            eprintln!("overwriting the vehicle's estimator in {}", axle_dir.display());
        }
        Cascade::save(&axle_dir, &learned.manifest, &learned.defs)?;
        trends.save(&axle_dir)?;
        grip.save(&axle_dir)?;
        crate::outln!(
            "# {} tire ({})\n",
            dir,
            if axle == 0 { &model.config.tires.front_file } else { &model.config.tires.rear_file }
        )?;
        if let Some(s) = rig::tire_sample_scaling(&sensor.variation, "rig") {
            crate::outln!(
                "The rig's calibration tire is another sample of this tire: LKX ×{:.4}, LKY ×{:.4}, LMUX ×{:.4}, \
                 LMUY ×{:.4} against the file.\n",
                s[0],
                s[1],
                s[2],
                s[3]
            )?;
        }
        crate::outln!("{}", learned.report)?;
        if let Some(w) = &learned.manifest.feature_walk {
            crate::outln!("{}", w.summary())?;
        }
        if let Some((n, [all, below_peak])) = &off_grid {
            let e = |acc: &[ErrorAccumulator; 4]| {
                Quantity::ALL.map(|q| format!("{:.4}", acc[q as usize].normalized_error())).join(" / ")
            };
            crate::outln!(
                "Off the learning grid ({n} conditions at the mid-points of every level, own noise), \
                 E for α / Fz / Fx / Fy: {} (below the force peak: {}).\n",
                e(all),
                e(below_peak)
            )?;
        }
        crate::outln!(
            "Span check of the car's tires (gain per feature: {}; then gain, offset per block: {}):\n",
            Feature::ALL.map(|f| f.name()).join(" / "),
            learned
                .manifest
                .blocks
                .iter()
                .map(|b| b.file.trim_end_matches(".fis"))
                .collect::<Vec<_>>()
                .join(" / ")
        )?;
        for c in &learned.manifest.unit_corrections {
            crate::outln!(
                "- {}: {}; {}",
                c.unit,
                c.gain.map(|g| format!("{g:.4}")).join(" / "),
                c.blocks
                    .iter()
                    .map(|o| format!("{:.4}, {:.4}", o.gain, o.offset))
                    .collect::<Vec<_>>()
                    .join(" / ")
            )?;
            for t in c.blocks.iter().filter_map(|o| o.table.as_ref()) {
                let last = t.x0 + (RESIDUAL_KNOTS - 1) as f64 * t.dx;
                let rows = t.residual.iter().zip(&t.spin).map(|(r, spin)| {
                    let (lo, hi) =
                        r.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
                    format!("{lo:+.1} … {hi:+.1} N at {spin:.1} rad/s")
                });
                crate::outln!(
                    "  Fz residual table, {:.0}–{last:.0} N: {}",
                    t.x0,
                    rows.collect::<Vec<_>>().join("; ")
                )?;
            }
        }
        crate::outln!("\nPacejka-fit baseline (seed Eq. 9, as its Table 2):\n\n{}", fit.to_markdown())?;
        crate::outln!("Rig feature trends for `--protocol seed` ({TRENDS_FILE}): {}.\n", trends.summary())?;
        crate::outln!("Grip model ({GRIP_FILE}): {}.\n", grip.summary())?;
        eprintln!("wrote {}", axle_dir.join(MANIFEST).display());
    }
    Ok(())
}
