//! `itire sweep`: the scenarios of the seed's validation (DLC, LC, SWD at 30,
//! 50 and 80 km/h) run in parallel, scored and tabulated as the seed's Table 1
//! (fuzzy estimator: α, Fz, Fx, Fy per speed and wheel) and Table 3 (Fy: fuzzy
//! against the Pacejka fit), with the seed's values beside ours.

use crate::cosim::{self, RunOptions, RunResult, Trace, WheelScores};
use crate::error::{Error, InputError, Result};
use crate::metrics::ErrorAccumulator;
use crate::node::Protocol;
use crate::scenario::{Scenario, maneuver_path};
use crate::scoring::GripScores;
use crate::tables::{
    Table, cell, cells_of, finite_cells, grip_cells, grip_markdown, seed_t1, seed_t3, validity_cells,
};
use crate::types::{Quantity, Wheel};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The accuracy gates: the seed's worst Table 1 cells (α, Fz, Fx, Fy).
pub const GATES: [f64; 4] = [0.049, 0.063, 0.419, 0.156];

#[derive(Debug, Clone)]
pub struct SweepSpec {
    pub maneuvers: Vec<String>,
    pub speeds_kmh: Vec<f64>,
    pub vehicle: PathBuf,
    pub seed: u64,
    pub sensor_preset: Option<String>,
    /// (i, n): run only jobs j with j % n == i − 1.
    pub shard: Option<(usize, usize)>,
    pub trace_every: Option<usize>,
    /// Where the features come from: the sensor chain or the seed's route.
    pub protocol: Protocol,
    /// Road friction scale of every run (None: the vehicle file's).
    pub road_friction: Option<f64>,
    /// SWD runs steered at this multiple of A (None: the maneuver file's amplitude).
    pub swd_amplitude: Option<f64>,
}

impl SweepSpec {
    /// The given maneuvers and speeds with the built-in car, seed 1, its own
    /// sensor preset, road and amplitudes, no shards or traces.
    pub fn new(maneuvers: &[&str], speeds_kmh: &[f64]) -> Self {
        SweepSpec {
            maneuvers: maneuvers.iter().map(|m| m.to_string()).collect(),
            speeds_kmh: speeds_kmh.to_vec(),
            vehicle: crate::scenario::default_vehicle_path(),
            seed: 1,
            sensor_preset: None,
            shard: None,
            trace_every: None,
            protocol: Protocol::Realistic,
            road_friction: None,
            swd_amplitude: None,
        }
    }
}

/// One scenario of the sweep and what it gave.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    pub index: usize,
    pub summary: serde_json::Value,
    pub maneuver: String,
    pub speed_kmh: f64,
    pub scores: Vec<WheelScoresRecord>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WheelScoresRecord {
    pub wheel: Wheel,
    /// Passage-instant accumulators per quantity (α, Fz, Fx, Fy).
    pub passage: [ErrorAccumulator; 4],
    pub held: [ErrorAccumulator; 4],
    #[serde(default)]
    pub nowcast: [ErrorAccumulator; 4],
    pub baseline_fy_passage: ErrorAccumulator,
    pub baseline_fy_held: ErrorAccumulator,
    pub estimates: u64,
    /// `passage` over the estimates that said valid.
    #[serde(default)]
    pub passage_valid: [ErrorAccumulator; 4],
    /// The grip estimate and the validity flags.
    #[serde(default)]
    pub grip: GripScores,
}

pub fn record_of(index: usize, r: &RunResult) -> RunRecord {
    RunRecord {
        index,
        summary: serde_json::to_value(&r.summary).unwrap_or_default(),
        maneuver: r.summary.maneuver.clone(),
        speed_kmh: r.summary.speed_kmh,
        scores: Wheel::ALL
            .iter()
            .map(|&w| {
                let s: &WheelScores = &r.scores[w.index()];
                WheelScoresRecord {
                    wheel: w,
                    passage: s.passage,
                    held: s.held,
                    nowcast: s.nowcast,
                    baseline_fy_passage: s.baseline_fy_passage,
                    baseline_fy_held: s.baseline_fy,
                    estimates: s.estimates,
                    passage_valid: s.passage_valid,
                    grip: s.grip,
                }
            })
            .collect(),
    }
}

/// The whole sweep's numbers, as `--json` writes them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepReport {
    pub seed: u64,
    pub sensor_preset: String,
    /// The estimator's blocks in evaluation order, as its manifest gives them.
    #[serde(default)]
    pub estimator: String,
    /// Where the features came from (written only for the seed protocol).
    #[serde(default, skip_serializing_if = "Protocol::is_realistic")]
    pub protocol: Protocol,
    /// `table1[speed][wheel][quantity]`: passage-instant normalized error.
    pub table1: Table,
    /// The same, held estimate against the 1 kHz truth.
    pub table1_held: Table,
    /// The same, now-cast (extrapolated) estimate against the 1 kHz truth.
    #[serde(default)]
    pub table1_nowcast: Table,
    /// `table3[speed][wheel]{fuzzy, pacejka}`.
    pub table3: Table,
    /// Table 1 over the estimates that said valid (inside the calibration,
    /// below the force peak).
    #[serde(default)]
    pub table1_valid: Table,
    /// `grip[speed][wheel]{rms, e, truth_mean, estimates}`: the grip estimate
    /// against the truth's friction utilization ([`grip_cells`]).
    #[serde(default)]
    pub grip: Table,
    /// `validity[speed][wheel]{valid_share, past_peak, …}` ([`validity_cells`]).
    #[serde(default)]
    pub validity: Table,
    pub gates: Vec<GateResult>,
    pub gates_passed: bool,
    /// What the sweep was asked to run (`merge` checks its parts against it).
    #[serde(default)]
    pub plan: Option<SweepPlan>,
    pub runs: Vec<RunRecord>,
}

/// What a sweep was asked to run: the runs are the maneuvers × speeds, in
/// that order (a run's `index`), of which a shard ran its slice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    pub maneuvers: Vec<String>,
    pub speeds_kmh: Vec<f64>,
    /// The vehicle file as given on the command line.
    pub vehicle: String,
    /// FNV-1a digest of the vehicle file and its two tire files: the same
    /// car, wherever the parts ran.
    pub vehicle_digest: String,
    /// (i, n) of a shard; none for a whole sweep.
    pub shard: Option<(usize, usize)>,
    /// `--friction`: the road friction scale of every run, when the sweep set one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road_friction: Option<f64>,
    /// `--swd-amplitude`: the SWD runs' amplitude in multiples of A, when the sweep set one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swd_amplitude: Option<f64>,
}

impl SweepPlan {
    /// The maneuver and speed of run `index`.
    pub fn run_of(&self, index: usize) -> Option<(&str, f64)> {
        let n = self.speeds_kmh.len();
        let m = self.maneuvers.get(index.checked_div(n)?)?;
        Some((m, self.speeds_kmh[index % n]))
    }
    pub fn runs_planned(&self) -> usize {
        self.maneuvers.len() * self.speeds_kmh.len()
    }
}

/// FNV-1a over the vehicle file and its tire files (a missing file hashes as
/// empty: the load that follows reports it).
pub(crate) fn vehicle_digest(s: &Scenario) -> String {
    let tires = &s.car.vehicle.config.tires;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for path in [
        s.car.vehicle_path.clone(),
        s.car.vehicle.base_dir.join(&tires.front_file),
        s.car.vehicle.base_dir.join(&tires.rear_file),
    ] {
        for b in std::fs::read(path).unwrap_or_default() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GateResult {
    pub speed_kmh: String,
    pub wheel: String,
    pub quantity: String,
    pub value: f64,
    pub limit: f64,
    pub passed: bool,
}

/// One speed's accumulators over its runs, per wheel (× quantity).
#[derive(Default)]
struct SpeedCell {
    passage: [[ErrorAccumulator; 4]; 4],
    held: [[ErrorAccumulator; 4]; 4],
    nowcast: [[ErrorAccumulator; 4]; 4],
    baseline_fy: [ErrorAccumulator; 4],
    passage_valid: [[ErrorAccumulator; 4]; 4],
    grip: [GripScores; 4],
}

/// Builds the tables from run records (also used to merge shards).
pub fn report(seed: u64, sensor_preset: &str, mut runs: Vec<RunRecord>) -> SweepReport {
    runs.sort_by_key(|r| r.index);
    let mut per_speed: BTreeMap<String, SpeedCell> = BTreeMap::new();
    for r in &runs {
        let e = per_speed.entry(crate::types::speed_key(r.speed_kmh)).or_default();
        for s in &r.scores {
            let w = s.wheel.index();
            for q in 0..4 {
                e.passage[w][q].merge(&s.passage[q]);
                e.held[w][q].merge(&s.held[q]);
                e.nowcast[w][q].merge(&s.nowcast[q]);
                e.passage_valid[w][q].merge(&s.passage_valid[q]);
            }
            e.baseline_fy[w].merge(&s.baseline_fy_passage);
            e.grip[w].merge(&s.grip);
        }
    }
    let mut table1 = BTreeMap::new();
    let mut table1_held = BTreeMap::new();
    let mut table1_nowcast = BTreeMap::new();
    let mut table3 = BTreeMap::new();
    let (mut table1_valid, mut grip, mut validity) = (BTreeMap::new(), BTreeMap::new(), BTreeMap::new());
    let mut gates = Vec::new();
    for (key, cell) in &per_speed {
        let t1 = cells_of(&cell.passage);
        let mut t3 = BTreeMap::new();
        for w in Wheel::ALL {
            let cells = &t1[w.name()];
            for q in Quantity::ALL {
                let v = cells[q.name()];
                let limit = GATES[q as usize];
                gates.push(GateResult {
                    speed_kmh: key.clone(),
                    wheel: w.name().into(),
                    quantity: q.name().into(),
                    value: v,
                    limit,
                    passed: v <= limit,
                });
            }
            let fuzzy = cells[Quantity::Fy.name()];
            let pacejka = cell.baseline_fy[w.index()].normalized_error();
            gates.push(GateResult {
                speed_kmh: key.clone(),
                wheel: w.name().into(),
                quantity: "fy_vs_pacejka".into(),
                value: fuzzy,
                limit: pacejka,
                passed: fuzzy < pacejka,
            });
            t3.insert(
                w.name().to_string(),
                BTreeMap::from([("fuzzy".to_string(), fuzzy), ("pacejka".to_string(), pacejka)]),
            );
        }
        table1.insert(key.clone(), t1);
        table1_held.insert(key.clone(), cells_of(&cell.held));
        table1_nowcast.insert(key.clone(), cells_of(&cell.nowcast));
        table3.insert(key.clone(), t3);
        table1_valid.insert(key.clone(), finite_cells(cells_of(&cell.passage_valid)));
        grip.insert(key.clone(), grip_cells(&cell.grip));
        validity.insert(key.clone(), validity_cells(&cell.grip));
    }
    let gates_passed = !gates.is_empty() && gates.iter().all(|g| g.passed);
    SweepReport {
        seed,
        sensor_preset: sensor_preset.to_string(),
        estimator: String::new(),
        protocol: Protocol::Realistic,
        table1,
        table1_held,
        table1_nowcast,
        table3,
        table1_valid,
        grip,
        validity,
        gates,
        gates_passed,
        plan: None,
        runs,
    }
}

pub struct SweepOutcome {
    pub report: SweepReport,
    pub traces: Vec<(String, f64, Trace)>,
    /// Wheels whose estimator had next to nothing to work with, by run.
    pub warnings: Vec<String>,
}

/// The most threads `--jobs` may ask for (each run holds its own car, tires
/// and sensors).
pub const MAX_JOBS: usize = 256;

/// Runs the sweep on a pool of `jobs` threads (at most one per run).
pub fn run(spec: &SweepSpec, jobs: usize, progress: bool) -> Result<SweepOutcome> {
    run_recorded(spec, jobs, progress, None)
}

/// [`run`], and with `rrd_dir` one Rerun recording per run in that folder.
pub fn run_recorded(
    spec: &SweepSpec,
    jobs: usize,
    progress: bool,
    rrd_dir: Option<&std::path::Path>,
) -> Result<SweepOutcome> {
    if spec.swd_amplitude.is_some() {
        let kinds: Vec<_> = spec
            .maneuvers
            .iter()
            .map(|m| crate::maneuver::spec::ManeuverSpec::load(&maneuver_path(m)).map(|s| s.kind()))
            .collect::<Result<_, _>>()?;
        if !kinds.contains(&crate::maneuver::spec::Kind::SineWithDwell) {
            return Err(Error::usage(format!(
                "--swd-amplitude: the sweep's maneuvers ({}) hold no sine with dwell",
                spec.maneuvers.join(", ")
            )));
        }
    }
    let mut scenarios = Vec::new();
    for m in &spec.maneuvers {
        for &v in &spec.speeds_kmh {
            scenarios.push((m.clone(), v));
        }
    }
    let selected: Vec<(usize, (String, f64))> = scenarios
        .into_iter()
        .enumerate()
        .filter(|(j, _)| spec.shard.is_none_or(|(i, n)| j % n == i - 1))
        .collect();
    let loaded: Vec<(usize, Scenario)> = selected
        .iter()
        .map(|(j, (m, v))| load_run(spec, m, *v, None).map(|s| (*j, s)))
        .collect::<Result<_>>()?;
    let preset = loaded.first().map(|(_, s)| s.car.sensor.preset.clone()).unwrap_or_default();
    let bar = if progress {
        let pb = indicatif::ProgressBar::new(loaded.len() as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(pb)
    } else {
        None
    };
    let pool = rayon::ThreadPoolBuilder::new()
        // No thread beyond one per run: more only cost memory.
        .num_threads(jobs.clamp(1, loaded.len().max(1)))
        .build()
        .map_err(|e| Error::Other(format!("thread pool: {e}")))?;
    let sis = SisCache::default();
    let results: Vec<Result<(usize, RunResult)>> = pool.install(|| {
        loaded
            .par_iter()
            .map(|(j, s)| {
                let r = run_loaded(s, spec.trace_every, &sis, rrd_dir, None);
                if let Some(pb) = &bar {
                    pb.inc(1);
                    pb.set_message(format!("{} {} km/h", s.maneuver.name(), s.speed_kmh));
                }
                r.map(|r| (*j, r))
            })
            .collect()
    });
    if let Some(pb) = &bar {
        pb.finish_and_clear();
    }
    let mut records = Vec::new();
    let mut traces = Vec::new();
    let mut warnings = Vec::new();
    for r in results {
        let (j, run) = r?;
        for m in run.warnings() {
            warnings.push(format!("{} at {} km/h: {m}", run.summary.maneuver, run.summary.speed_kmh));
        }
        records.push(record_of(j, &run));
        if let Some(t) = run.trace {
            traces.push((run.summary.maneuver.clone(), run.summary.speed_kmh, t));
        }
    }
    let mut report = report(spec.seed, &preset, records);
    report.protocol = spec.protocol;
    report.estimator = loaded
        .first()
        .and_then(|(_, s)| s.car.cascade_for(Wheel::L1))
        .map(|c| c.describe())
        .unwrap_or_default();
    report.plan = Some(SweepPlan {
        maneuvers: spec.maneuvers.clone(),
        speeds_kmh: spec.speeds_kmh.clone(),
        vehicle: spec.vehicle.display().to_string(),
        vehicle_digest: loaded.first().map(|(_, s)| vehicle_digest(s)).unwrap_or_default(),
        shard: spec.shard,
        road_friction: spec.road_friction,
        swd_amplitude: spec.swd_amplitude,
    });
    Ok(SweepOutcome { report, traces, warnings })
}

/// Run `m` at `v` km/h of the sweep `spec`, loaded as the sweep runs it (its
/// seed, sensor preset, road, SWD amplitude and protocol); `unit_seed` (a
/// campaign's sensor-unit draw) replaces the sensor units' `variation.seed`.
pub(crate) fn load_run(spec: &SweepSpec, m: &str, v: f64, unit_seed: Option<u64>) -> Result<Scenario> {
    let mut s =
        Scenario::load(&spec.vehicle, &maneuver_path(m), Some(v), spec.seed, spec.sensor_preset.as_deref())
            .and_then(|s| s.with_road_friction(spec.road_friction, "--friction"))
            .and_then(|s| {
                let swd = s.maneuver.kind() == crate::maneuver::spec::Kind::SineWithDwell;
                s.with_swd_amplitude(spec.swd_amplitude.filter(|_| swd), "--swd-amplitude")
            })
            .and_then(|s| s.with_protocol(spec.protocol))?;
    if let Some(seed) = unit_seed {
        s.car.sensor.variation.seed = seed;
    }
    if s.car.estimator.is_none() {
        return Err(InputError::new(
            &spec.vehicle,
            "no [estimator] section: the sweep scores estimates (`itire calibrate --in-place` makes an estimator)",
        )
        .into());
    }
    Ok(s)
}

/// The SIS amplitude characterizes the vehicle on its road, not the run: measured once per
/// simulation settings and road friction, by the first SWD run that needs it. A failed SIS
/// is left to each run to report.
#[derive(Default)]
pub(crate) struct SisCache(std::sync::Mutex<BTreeMap<(u64, u64, u64), Option<f64>>>);

impl SisCache {
    fn amplitude(&self, s: &Scenario) -> Option<f64> {
        if s.maneuver.kind() != crate::maneuver::spec::Kind::SineWithDwell {
            return None;
        }
        let key = (
            s.car.settings.step.to_bits(),
            s.car.settings.max_duration.to_bits(),
            s.car.vehicle.config.road.friction_scale.to_bits(),
        );
        let mut known = self.0.lock().unwrap_or_else(|p| p.into_inner());
        *known.entry(key).or_insert_with(|| cosim::sis_amplitude(s).ok())
    }
}

/// One loaded run of a sweep (or a campaign), with a Rerun recording in `rrd_dir`.
/// `units`: the span-check corrections of the car's units (by wheel index) in
/// place of the estimator's own (a campaign's sensor-unit draw).
pub(crate) fn run_loaded(
    s: &Scenario,
    trace_every: Option<usize>,
    sis: &SisCache,
    rrd_dir: Option<&Path>,
    units: Option<&[crate::estimator::cascade::UnitCorrection; 4]>,
) -> Result<RunResult> {
    let sis_amplitude = sis.amplitude(s);
    let estimator_override = units.map(|units| {
        Box::new(move |w: Wheel| {
            let cascade = s.car.cascade_for(w).cloned().expect("load_run refuses a car without an estimator");
            crate::estimator::cascade::WheelEstimator::new(cascade, w)
                .with_unit_correction(units[w.index()].clone())
        }) as Box<dyn Fn(Wheel) -> crate::estimator::cascade::WheelEstimator + '_>
    });
    match rrd_dir {
        None => {
            cosim::run(s, RunOptions { trace_every, sis_amplitude, estimator_override, ..Default::default() })
        }
        Some(dir) => {
            let path = crate::record::rerun::sweep_file(dir, s.maneuver.name(), s.speed_kmh);
            crate::record::rerun::RerunRecorder::create(&crate::record::rerun::RerunOptions::file(path))
                .and_then(|mut rec| {
                    let r = cosim::run(
                        s,
                        RunOptions {
                            trace_every,
                            observer: Some(&mut rec),
                            sis_amplitude,
                            ..Default::default()
                        },
                    );
                    rec.commit()?;
                    r
                })
        }
    }
}

/// The report as Markdown: Table 1, Table 3, verdicts, gates.
pub fn to_markdown(r: &SweepReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Table 1 — normalized error E = ε/σ of the fuzzy estimator (ours / seed)\n\n{}\n",
        table1_caption(r)
    );
    if !r.estimator.is_empty() {
        let _ = writeln!(s, "Estimator blocks: {}.\n", r.estimator);
    }
    if r.protocol == Protocol::Seed {
        let _ = writeln!(
            s,
            "Protocol `seed` (the seed's validation route): features from the truth through the rig's fitted \
             trends, one noise-free set per revolution at the patch-centre instant; no sensor chain.\n"
        );
    }
    s.push_str(&table1_markdown(r));
    for (title, table) in [
        ("Held (zero-order) estimate against the 1 kHz truth", &r.table1_held),
        (
            "Now-cast (the newest α, Fz, Fy extrapolated for at most 80 ms; Fx held) against the 1 kHz truth",
            &r.table1_nowcast,
        ),
    ] {
        if table.is_empty() {
            continue;
        }
        let _ = writeln!(s, "\n{title}:\n");
        s.push_str(&plain_table1_markdown(table));
    }
    if !r.table1_valid.is_empty() {
        let _ = writeln!(
            s,
            "\nWhere the estimator says valid (inside its calibration, below the force peak; every estimate \
             counts in Table 1 above):\n"
        );
        s.push_str(&plain_table1_markdown(&r.table1_valid));
    }
    if !r.grip.is_empty() {
        let _ = writeln!(s, "\n## Grip estimate and validity\n");
        s.push_str(&grip_markdown(&r.grip, &r.validity));
    }
    let _ = writeln!(s, "\n## Table 3 — Fy normalized error: fuzzy vs. Pacejka fit (ours / seed)\n");
    let _ = writeln!(s, "The Pacejka fit (seed Eq. 9, fitted to the rig data) is fed the true α and Fz.\n");
    s.push_str(&table3_markdown(r));
    let _ = writeln!(s, "\n## Runs\n");
    s.push_str(&runs_markdown(r));
    let failed: Vec<&GateResult> = r.gates.iter().filter(|g| !g.passed).collect();
    let _ = writeln!(
        s,
        "\n## Gates\n\n{} of {} gates passed (α ≤ {}, Fz ≤ {}, Fx ≤ {}, Fy ≤ {}, fuzzy Fy < Pacejka Fy).",
        r.gates.len() - failed.len(),
        r.gates.len(),
        GATES[0],
        GATES[1],
        GATES[2],
        GATES[3]
    );
    for g in failed {
        let _ = writeln!(
            s,
            "- FAILED {} km/h {} {}: {:.3} (limit {:.3})",
            g.speed_kmh, g.wheel, g.quantity, g.value, g.limit
        );
    }
    s
}

/// What Table 1 scores, and under which preset and seed.
fn table1_caption(r: &SweepReport) -> String {
    format!(
        "Scored at the estimates' instants: each estimate against the truth at the instant its features describe \
         (each tensile peak where it was read, εx at the patch-centre crossing, offsets at the middle of their \
         window, newer readings aligned back to it by the feature walk or on straight lines); the estimator \
         releases it up to one gauge-station gap later; sensor preset `{}`, seed {}. α in the ISO-W convention (tan α = Vcy/|Vcx|).",
        r.sensor_preset, r.seed
    )
}

/// Table 1, ours / seed per cell.
pub fn table1_markdown(r: &SweepReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| km/h | tire | α | Fz | Fx | Fy |");
    let _ = writeln!(s, "|---:|:---:|---:|---:|---:|---:|");
    for (speed, wheels) in &r.table1 {
        for w in Wheel::ALL {
            let cells = &wheels[w.name()];
            let mut row = format!("| {speed} | {} |", w.name());
            for q in Quantity::ALL {
                let seed = seed_t1(speed, w, q).map(|v| format!("{v:.3}")).unwrap_or_else(|| "–".into());
                let _ = write!(row, " {} / {seed} |", cell(cells[q.name()]));
            }
            let _ = writeln!(s, "{row}");
        }
    }
    s
}

/// A table of Table 1's layout without the seed's values (held, now-cast).
fn plain_table1_markdown(table: &Table) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| km/h | tire | α | Fz | Fx | Fy |");
    let _ = writeln!(s, "|---:|:---:|---:|---:|---:|---:|");
    for (speed, wheels) in table {
        for w in Wheel::ALL {
            // A cell without samples has no key (Table 1 where valid).
            let get = |q: &str| wheels.get(w.name()).and_then(|c| c.get(q)).copied().unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "| {speed} | {} | {} | {} | {} | {} |",
                w.name(),
                cell(get("alpha")),
                cell(get("fz")),
                cell(get("fx")),
                cell(get("fy"))
            );
        }
    }
    s
}

/// Table 3, ours / seed per cell.
pub fn table3_markdown(r: &SweepReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| km/h | tire | fuzzy | Pacejka fit |");
    let _ = writeln!(s, "|---:|:---:|---:|---:|");
    for (speed, wheels) in &r.table3 {
        for w in Wheel::ALL {
            let c = &wheels[w.name()];
            let seed = seed_t3(speed, w);
            let _ = writeln!(
                s,
                "| {speed} | {} | {} / {} | {} / {} |",
                w.name(),
                cell(c["fuzzy"]),
                seed.map(|v| format!("{:.3}", v[0])).unwrap_or_default(),
                cell(c["pacejka"]),
                seed.map(|v| format!("{:.3}", v[1])).unwrap_or_default()
            );
        }
    }
    s
}

/// One row per run: duration, peak a_y, cones, verdict.
fn runs_markdown(r: &SweepReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| maneuver | km/h | duration s | max ay m/s² | cones hit | verdict |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---|");
    for run in &r.runs {
        let sm = &run.summary;
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2} | {} | {} |",
            run.maneuver,
            run.speed_kmh,
            sm["duration_s"].as_f64().unwrap_or(f64::NAN),
            sm["max_ay_mps2"].as_f64().unwrap_or(f64::NAN),
            sm["cones_hit"],
            verdict_text(sm)
        );
    }
    s
}

/// Table 1 at a glance: per speed and quantity the worst wheel, ours beside
/// the seed's worst, and how many cells meet the seed's floor (its worst
/// cell per quantity, [`GATES`]) and the goal (half of it).
pub fn table1_summary_markdown(r: &SweepReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| km/h | α | Fz | Fx | Fy |");
    let _ = writeln!(s, "|---:|---:|---:|---:|---:|");
    let (mut cells, mut floors, mut goals) = (0, 0, 0);
    for (speed, wheels) in &r.table1 {
        let mut row = format!("| {speed} |");
        for q in Quantity::ALL {
            let ours = Wheel::ALL.iter().map(|w| wheels[w.name()][q.name()]).fold(f64::NAN, f64::max);
            let seed = Wheel::ALL.iter().filter_map(|&w| seed_t1(speed, w, q)).fold(f64::NAN, f64::max);
            let seed = if seed.is_nan() { "–".to_string() } else { format!("{seed:.3}") };
            let _ = write!(row, " {} ({seed}) |", cell(ours));
            for w in Wheel::ALL {
                let v = wheels[w.name()][q.name()];
                cells += 1;
                floors += usize::from(v <= GATES[q as usize]);
                goals += usize::from(v <= GATES[q as usize] / 2.0);
            }
        }
        let _ = writeln!(s, "{row}");
    }
    let _ = writeln!(
        s,
        "\nThe worst wheel per speed, the seed's worst Table 1 cell in brackets (sensor preset `{}`, seed {}). \
         {floors} of {cells} cells meet the seed's floor (α ≤ {}, Fz ≤ {}, Fx ≤ {}, Fy ≤ {}), {goals} meet half of it.",
        r.sensor_preset, r.seed, GATES[0], GATES[1], GATES[2], GATES[3]
    );
    s
}

/// The generated regions of a Markdown document (see
/// [`crate::markdown::fill_regions`]) this report fills, named
/// `<preset>.<table>`: `table1`, `table1-summary`, `table1-held`,
/// `table1-nowcast`, `table3`.
pub fn markdown_regions(r: &SweepReport) -> Vec<(String, String)> {
    // The seed protocol's tables get their own regions (`modern-seed-protocol.table1`, …).
    let p = match r.protocol {
        Protocol::Realistic => r.sensor_preset.clone(),
        Protocol::Seed => format!("{}-seed-protocol", r.sensor_preset),
    };
    let mut table1 = format!("{}\n\n", table1_caption(r));
    if !r.estimator.is_empty() {
        let _ = writeln!(table1, "Estimator blocks: {}.\n", r.estimator);
    }
    table1.push_str(&table1_markdown(r));
    vec![
        (format!("{p}.table1"), table1),
        (format!("{p}.table1-summary"), table1_summary_markdown(r)),
        (format!("{p}.table1-held"), plain_table1_markdown(&r.table1_held)),
        (format!("{p}.table1-nowcast"), plain_table1_markdown(&r.table1_nowcast)),
        (format!("{p}.table3"), table3_markdown(r)),
    ]
}

fn verdict_text(summary: &serde_json::Value) -> String {
    crate::maneuver::verdict::describe(&summary["verdict"])
}

/// Reads a JSON part of a sharded sweep with every number exactly as
/// written. serde_json's default float parser can land one ulp beside the
/// shortest round-trip text a part holds (its exact parser would change how
/// every estimator manifest loads), and a merge must give the one-process
/// report bit for bit. Errors carry the line of the part.
pub fn parse_part(text: &str) -> serde_json::Result<SweepReport> {
    parse_exact(text)
}

/// [`parse_part`] for any part (a sweep's, a campaign's).
pub fn parse_exact<T: serde::de::DeserializeOwned>(text: &str) -> serde_json::Result<T> {
    // The plain parse checks the part and gives errors their line.
    let _: T = serde_json::from_str(text)?;
    let raw: &serde_json::value::RawValue = serde_json::from_str(text)?;
    serde_json::from_value(exact_value(raw)?)
}

/// A JSON value whose numbers are parsed from their text by the standard
/// library (exact).
fn exact_value(raw: &serde_json::value::RawValue) -> serde_json::Result<serde_json::Value> {
    use serde_json::Value;
    use serde_json::value::RawValue;
    let text = raw.get().trim();
    Ok(match text.as_bytes().first() {
        Some(b'{') => {
            let map: BTreeMap<String, &RawValue> = serde_json::from_str(text)?;
            Value::Object(
                map.into_iter().map(|(k, v)| Ok((k, exact_value(v)?))).collect::<serde_json::Result<_>>()?,
            )
        }
        Some(b'[') => {
            let items: Vec<&RawValue> = serde_json::from_str(text)?;
            Value::Array(items.into_iter().map(exact_value).collect::<serde_json::Result<_>>()?)
        }
        Some(b'-' | b'0'..=b'9') => match (text.parse::<u64>(), text.parse::<i64>(), text.parse::<f64>()) {
            (Ok(u), _, _) => Value::from(u),
            (_, Ok(i), _) => Value::from(i),
            (_, _, Ok(f)) => serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number),
            _ => serde_json::from_str(text)?,
        },
        _ => serde_json::from_str(text)?,
    })
}

/// A merged sweep and what the merge found worth saying.
pub struct Merged {
    pub report: SweepReport,
    /// Runs given twice (kept once) and runs of the plan no part holds.
    pub warnings: Vec<String>,
}

/// Joins the JSON parts of a sharded sweep (each with the file it came from,
/// for the messages). The parts must come from one sweep: the same seed,
/// sensor preset, estimator and plan (maneuvers, speeds, vehicle); a run
/// given twice must be the same run.
pub fn merge(parts: &[(PathBuf, SweepReport)]) -> Result<Merged> {
    let (first_path, first) = parts.first().ok_or_else(|| Error::usage("merge needs at least one part"))?;
    // The sweep a part belongs to: its plan, whichever slice it ran and
    // wherever the vehicle file was (the digest says it is the same car).
    let sweep_of =
        |r: &SweepReport| r.plan.clone().map(|p| SweepPlan { shard: None, vehicle: String::new(), ..p });
    let mut warnings = Vec::new();
    let mut runs: BTreeMap<usize, (&Path, &RunRecord)> = BTreeMap::new();
    for (path, p) in parts {
        let differs = |what: &str, ours: String, theirs: String| {
            Error::Input(InputError::new(
                path,
                format!(
                    "not a part of the same sweep as {}: {what} {ours} (there: {theirs})",
                    first_path.display()
                ),
            ))
        };
        if p.seed != first.seed {
            return Err(differs("seed", p.seed.to_string(), first.seed.to_string()));
        }
        if p.sensor_preset != first.sensor_preset {
            return Err(differs("sensor preset", p.sensor_preset.clone(), first.sensor_preset.clone()));
        }
        if p.protocol != first.protocol {
            return Err(differs("protocol", p.protocol.name().into(), first.protocol.name().into()));
        }
        if p.estimator != first.estimator {
            return Err(differs("estimator", p.estimator.clone(), first.estimator.clone()));
        }
        if sweep_of(p) != sweep_of(first) {
            let show = |r: &SweepReport| match &r.plan {
                Some(q) => format!(
                    "{:?} at {:?} km/h, vehicle {} ({})",
                    q.maneuvers, q.speeds_kmh, q.vehicle, q.vehicle_digest
                ),
                None => "no plan (an older itire)".into(),
            };
            return Err(differs("plan", show(p), show(first)));
        }
        for r in &p.runs {
            match runs.get(&r.index) {
                None => {
                    runs.insert(r.index, (path, r));
                }
                Some((other, kept)) => {
                    let same = kept.maneuver == r.maneuver
                        && kept.speed_kmh.to_bits() == r.speed_kmh.to_bits()
                        && serde_json::to_value(kept).ok() == serde_json::to_value(r).ok();
                    if !same {
                        return Err(Error::Input(InputError::new(
                            path,
                            format!(
                                "run {} differs from the run {} holds under that number",
                                r.index,
                                other.display()
                            ),
                        )));
                    }
                    warnings.push(format!(
                        "run {} ({} at {} km/h) is in both {} and {}: kept once",
                        r.index,
                        r.maneuver,
                        r.speed_kmh,
                        other.display(),
                        path.display()
                    ));
                }
            }
        }
    }
    let plan = first.plan.clone().map(|p| SweepPlan { shard: None, ..p });
    if let Some(plan) = &plan {
        let missing: Vec<String> = (0..plan.runs_planned())
            .filter(|j| !runs.contains_key(j))
            .filter_map(|j| plan.run_of(j).map(|(m, v)| format!("{m} at {v} km/h")))
            .collect();
        if !missing.is_empty() {
            warnings.push(format!(
                "{} of {} runs of the sweep are missing (the tables are over the rest): {}",
                missing.len(),
                plan.runs_planned(),
                missing.join(", ")
            ));
        }
    }
    let runs = runs.into_values().map(|(_, r)| r.clone()).collect();
    let mut merged = report(first.seed, &first.sensor_preset, runs);
    merged.estimator = first.estimator.clone();
    merged.protocol = first.protocol;
    merged.plan = plan;
    Ok(Merged { report: merged, warnings })
}
