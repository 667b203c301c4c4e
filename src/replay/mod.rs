//! `itire replay`: a per-wheel tire-state time series from any source (another
//! simulator's run, a car with wheel-force transducers, itire's own
//! `timeseries.csv`) through the four intelligent tires and their estimators,
//! scored like a run. No vehicle is simulated: the series is the truth.
//!
//! The replay master drives the same [`ScoredWheel`]s as the in-loop master
//! ([`crate::cosim`]): each step, every wheel's [`crate::node::TireNode`]
//! advances over the interval between two states of the series and its
//! [`crate::scoring::WheelScorer`] scores what it released. `itire score`
//! ([`score`]) scores another estimator's estimates against a series.

pub mod columns;
pub mod score;
pub mod series;

use crate::cosim::{StepObserver, WheelScores};
use crate::error::{Error, Result};
use crate::node::NodeTimes;
use crate::record::csv::CsvRecorder;
use crate::scenario::{CarSetup, Protocol, default_vehicle_path};
use crate::scoring::{ScoredWheel, WheelScorer};
use crate::tables::Table1Set;
use crate::types::{Estimate, Wheel};
use columns::ColumnMap;
use serde::Serialize;
use series::{Derivation, Need, Series};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// CSV file of per-wheel tire states over time (L1, R1, L2, R2), e.g. `DIR/timeseries.csv` of
    /// `itire run --out DIR`, or another simulator's export (then give `--columns`).
    pub file: PathBuf,
    /// Column map (TOML): which column holds which quantity of which wheel, its unit and sign
    /// convention. A path, or a shipped map: `itire` (itire's own timeseries.csv, the default) or
    /// `carsim` (CarSim-style names and units: Fz_L1 in N, Alpha_L1 in deg, AVy_L1 in rpm, ...).
    #[arg(long)]
    pub columns: Option<String>,
    /// Vehicle file: its tires' geometry, sensor and calibrated estimator (default: the built-in
    /// F3-like car).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Sensor preset override: `modern` (20 kHz) or `seed-daq` (1 kHz).
    #[arg(long)]
    pub sensor: Option<String>,
    /// Seed of the sensors' random streams (noise, unit-to-unit variation).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Folder for the CSV files, as `itire run --out` writes them: timeseries.csv (the replayed
    /// states, held estimate and now-cast; the car's cells empty), features.csv and estimates.csv.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The speed [km/h] that keys the tables (default: the series' mean wheel speed Vx at its
    /// first instant, rounded to 1 km/h).
    #[arg(long = "speed-kmh")]
    pub speed_kmh: Option<f64>,
    /// Print the summary and Table 1 (the sweep's layout: `table1[speed][wheel][quantity]`) as one
    /// JSON object.
    #[arg(long)]
    pub json: bool,
    /// Where the features come from: `realistic` (the sensor chain) or `seed` (the seed's
    /// validation route: the series' truth through the rig's fitted feature trends, noise-free,
    /// once per revolution).
    #[arg(long, value_enum, default_value_t = Protocol::Realistic)]
    pub protocol: Protocol,
    /// Road friction scale for what the replay takes from the vehicle's tires: the friction
    /// coefficients μx, μy of a series without them (in place of the vehicle file's `[road]
    /// friction_scale`; 0.05 to 2, 1 = the surface the .tir files were fitted on).
    #[arg(long, value_name = "MU")]
    pub friction: Option<f64>,
}

/// Reads a series for `setup`'s car (its step and longest duration).
pub fn read_series(setup: &CarSetup, file: &Path, map: &ColumnMap) -> Result<Series> {
    Series::read(file, map, Need::Sensed, setup.settings.step, setup.settings.max_duration)
}

/// What a replay gives.
pub struct ReplayResult {
    pub scores: [WheelScores; 4],
    /// Steps replayed (instants of the series less one).
    pub steps: usize,
    pub duration_s: f64,
    /// Peak |α| per wheel \[deg].
    pub peak_slip_deg: [f64; 4],
    pub estimator: bool,
    /// With `time_phases`: the nodes' sensor and estimator time \[s].
    pub node_times: Option<NodeTimes>,
}

impl ReplayResult {
    /// Wheels whose estimator got nothing to work with.
    pub fn warnings(&self) -> Vec<String> {
        if !self.estimator {
            return Vec::new();
        }
        Wheel::ALL.iter().zip(&self.scores).filter_map(|(&w, sc)| sc.warning(w)).collect()
    }
}

/// Options of one replay.
#[derive(Default)]
pub struct ReplayOptions<'a> {
    /// Records the replay as `itire run --out` does.
    pub recorder: Option<&'a mut CsvRecorder>,
    /// Time the nodes' sensor and estimator halves ([`NodeTimes`]).
    pub time_phases: bool,
}

/// What the replay derives from `setup`'s car: its tires as mounted and
/// their pressures.
fn derivation(setup: &CarSetup) -> Derivation {
    let car = &setup.vehicle;
    Derivation::new(Wheel::ALL.map(|w| car.mounted_tire(w)), Wheel::ALL.map(|w| car.pressure(w)))
}

/// Replays `series` through the four intelligent tires of `setup`.
pub fn replay(setup: &CarSetup, series: &Series, options: ReplayOptions<'_>) -> Result<ReplayResult> {
    let derive = derivation(setup);
    let mut states = series.states(Some(&derive));
    let first = states.next().ok_or_else(|| Error::Other("empty series".into()))?;
    let settings = &setup.settings;
    // The series' own start is the run's t = 0: scoring starts a warm-up later.
    let warmup = first[0].t + settings.warmup;
    let mut wheels: Vec<ScoredWheel> = Wheel::ALL
        .iter()
        .map(|&w| {
            let mut node = setup.tire_node(w, None)?;
            node.time_phases(options.time_phases);
            let baseline = setup.cascade_for(w).and_then(|c| c.baseline);
            let scorer = WheelScorer::new(w, warmup, settings.step, first[w.index()], baseline);
            Ok(ScoredWheel { node, scorer })
        })
        .collect::<Result<_>>()?;
    let mut recorder = options.recorder;
    if let Some(rec) = recorder.as_deref_mut() {
        rec.row(first[0].t, None, None, &first, &[None; 4], &[None; 4]);
    }
    let mut peak_slip_deg = first.map(|s| s.alpha.abs().to_degrees());
    let mut times = NodeTimes::default();
    let mut before = first;
    let mut steps = 0;
    for after in states {
        for (k, wheel) in wheels.iter_mut().enumerate() {
            wheel.advance(&before[k], &after[k], settings.tire_temperature_c);
            let released = after[k].t;
            let mut rec = recorder.as_deref_mut();
            wheel.score(&after[k], |f, estimate| {
                if let Some(rec) = rec.as_deref_mut() {
                    rec.features(f);
                    if let Some((e, truth)) = estimate {
                        rec.estimate(e, released, truth);
                    }
                }
            });
            let t = wheel.node.take_times();
            times.sensor += t.sensor;
            times.estimator += t.estimator;
            peak_slip_deg[k] = peak_slip_deg[k].max(after[k].alpha.abs().to_degrees());
        }
        if let Some(rec) = recorder.as_deref_mut() {
            let held: [Option<Estimate>; 4] = std::array::from_fn(|k| wheels[k].node.held().copied());
            let now: [Option<Estimate>; 4] = std::array::from_fn(|k| wheels[k].node.nowcast_at(after[k].t));
            rec.row(after[0].t, None, None, &after, &held, &now);
        }
        before = after;
        steps += 1;
    }
    Ok(ReplayResult {
        scores: std::array::from_fn(|k| wheels[k].scorer.scores.clone()),
        steps,
        duration_s: series.duration(),
        peak_slip_deg,
        estimator: setup.estimator.is_some(),
        node_times: options.time_phases.then_some(times),
    })
}

/// `itire replay --json`.
#[derive(Debug, Serialize)]
struct ReplayReport {
    file: String,
    columns: String,
    /// Data rows of the file, and the steps replayed (after resampling).
    rows: usize,
    steps: usize,
    resampled: bool,
    duration_s: f64,
    speed_kmh: f64,
    seed: u64,
    sensor_preset: String,
    /// Where the features came from (written only for the seed protocol).
    #[serde(skip_serializing_if = "Protocol::is_realistic")]
    protocol: Protocol,
    estimator: bool,
    estimates: [u64; 4],
    peak_slip_deg: [f64; 4],
    #[serde(flatten)]
    tables: Option<Table1Set>,
}

/// The speed that keys a series' tables: given, or the series' own.
fn speed_label(given: Option<f64>, series: &Series, derive: Option<&Derivation>) -> Result<f64> {
    if let Some(v) = given {
        crate::scenario::check_speed(v, "--speed-kmh")?;
        return Ok(v);
    }
    series.initial_speed_kmh(derive).ok_or_else(|| {
        Error::usage(format!(
            "{} gives no wheel speed Vx to key the tables with: give --speed-kmh",
            series.path.display()
        ))
    })
}

/// `itire replay`.
pub fn run_replay(a: &ReplayArgs) -> Result<()> {
    let map = ColumnMap::load_named(a.columns.as_deref().unwrap_or(ColumnMap::DEFAULT))?;
    let setup =
        CarSetup::load(&a.vehicle.clone().unwrap_or_else(default_vehicle_path), a.sensor.as_deref(), a.seed)?
            .with_road_friction(a.friction, "--friction")?
            .with_protocol(a.protocol)?;
    if let (None, Some(dir)) = (&setup.estimator, &setup.estimator_dir) {
        eprintln!(
            "warning: no calibrated estimator in {}: the replay has no estimates (`itire calibrate` makes one)",
            dir.display()
        );
    }
    let series = read_series(&setup, &a.file, &map)?;
    for w in series.sign_warnings() {
        eprintln!("warning: {w}");
    }
    let speed_kmh = speed_label(a.speed_kmh, &series, Some(&derivation(&setup)))?;
    let mut recorder = match &a.out {
        Some(dir) => Some(CsvRecorder::create(dir)?),
        None => None,
    };
    let result =
        replay(&setup, &series, ReplayOptions { recorder: recorder.as_mut(), ..Default::default() })?;
    if let Some(rec) = recorder {
        rec.commit()?;
    }
    for w in result.warnings() {
        eprintln!("warning: {w}");
    }
    let tables = result.estimator.then(|| Table1Set::of(speed_kmh, &result.scores));
    let report = ReplayReport {
        file: a.file.display().to_string(),
        columns: map.path.display().to_string(),
        rows: series.rows,
        steps: result.steps,
        resampled: series.resampled(),
        duration_s: result.duration_s,
        speed_kmh,
        seed: setup.seed,
        sensor_preset: setup.sensor.preset.clone(),
        protocol: setup.protocol,
        estimator: result.estimator,
        estimates: result.scores.each_ref().map(|s| s.estimates),
        peak_slip_deg: result.peak_slip_deg,
        tables,
    };
    if a.json {
        crate::outln!("{}", serde_json::to_string_pretty(&report).map_err(|e| Error::Other(e.to_string()))?)?;
        return Ok(());
    }
    crate::outln!("replayed      {} (column map {})", report.file, report.columns)?;
    crate::outln!(
        "series        {} rows, {:.2} s → {} steps of {} ms{}",
        report.rows,
        report.duration_s,
        report.steps,
        setup.settings.step * 1e3,
        if report.resampled { " (resampled: linear interpolation)" } else { " (at the file's own instants)" }
    )?;
    let p = report.peak_slip_deg;
    crate::outln!("peak |α|      L1 {:.2}°  R1 {:.2}°  L2 {:.2}°  R2 {:.2}°", p[0], p[1], p[2], p[3])?;
    let e = report.estimates;
    crate::outln!("estimates     L1 {}  R1 {}  L2 {}  R2 {}", e[0], e[1], e[2], e[3])?;
    match report.protocol {
        Protocol::Realistic => {
            crate::outln!("sensor        preset `{}`, seed {}\n", report.sensor_preset, report.seed)?
        }
        Protocol::Seed => {
            crate::outln!("features      seed protocol: the rig's feature trends (no sensor chain)\n")?
        }
    }
    if let Some(t) = &report.tables {
        crate::out!("{}", t.to_markdown())?;
    }
    Ok(())
}
