//! `itire campaign FILE.toml`: Table 1 as a distribution. A campaign runs the
//! product roads × sensor-unit draws × run seeds × maneuvers × speeds, each run
//! exactly as `itire sweep` runs it (the sweep's loading, running and scoring
//! code), and reports per Table 1 cell the band over the draws: one draw is a
//! (road, unit draw, run seed), scored as one sweep ([`crate::sweep::report`]).
//!
//! Run `j` of the plan is, in that order, road `j / (U·S·K)`, unit draw
//! `j / (S·K) % U`, run seed `j / K % S` and sweep run `j % K` (K = maneuvers ×
//! speeds, in the sweep's order). `--shard i/n` runs the runs with
//! `j % n == i − 1`; [`merge`] joins the parts into the report one process
//! writes, byte for byte (the sweep's contract, docs/scale-out.md).

pub mod boxplot;
pub mod file;

pub use file::{CampaignFile, Road};

use crate::error::{Error, InputError, Result};
use crate::estimator::cascade::UnitCorrection;
use crate::gate::Gate;
use crate::node::Protocol;
use crate::sweep::{self, GATES, GateResult, RunRecord, SweepPlan, SweepReport, SweepSpec};
use crate::tables::{Table, cell};
use crate::types::{Quantity, Wheel};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A range of seeds: `base`, `base + 1`, … (`count` of them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Draws {
    pub base: u64,
    pub count: usize,
}

impl Draws {
    pub fn seed(&self, k: usize) -> u64 {
        self.base + k as u64
    }
}

/// What a campaign was asked to run (`merge` checks its parts against it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignPlan {
    pub maneuvers: Vec<String>,
    pub speeds_kmh: Vec<f64>,
    /// The vehicle file as the campaign file writes it (none: the built-in car).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<String>,
    /// FNV-1a digest of the vehicle file and its two tire files.
    pub vehicle_digest: String,
    #[serde(default, skip_serializing_if = "Protocol::is_realistic")]
    pub protocol: Protocol,
    pub roads: Vec<Road>,
    /// The run seeds (noise, drift, faults).
    pub run_seeds: Draws,
    /// The sensor units' `variation.seed` values.
    pub unit_seeds: Draws,
    /// (i, n) of a shard; none for a whole campaign.
    pub shard: Option<(usize, usize)>,
}

/// Where run `j` of a plan sits in the product.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunKey {
    pub road: usize,
    pub unit: usize,
    pub seed: usize,
    /// The run's index in its sweep (maneuver × speed).
    pub sweep_index: usize,
}

impl CampaignPlan {
    fn sweep_runs(&self) -> usize {
        self.maneuvers.len() * self.speeds_kmh.len()
    }
    pub fn runs_planned(&self) -> usize {
        self.roads.len() * self.unit_seeds.count * self.run_seeds.count * self.sweep_runs()
    }
    /// Draws per road: unit draws × run seeds.
    pub fn draws_per_road(&self) -> usize {
        self.unit_seeds.count * self.run_seeds.count
    }
    pub fn key_of(&self, j: usize) -> RunKey {
        let k = self.sweep_runs().max(1);
        let (s, u) = (self.run_seeds.count.max(1), self.unit_seeds.count.max(1));
        RunKey { road: j / (u * s * k), unit: j / (s * k) % u, seed: j / k % s, sweep_index: j % k }
    }
    /// The run as a person reads it: `dlc at 80 km/h, seed 3, unit 2021, road vehicle`.
    pub fn describe(&self, j: usize) -> String {
        let key = self.key_of(j);
        let n = self.speeds_kmh.len().max(1);
        format!(
            "{} at {} km/h, seed {}, unit {}, road {}",
            self.maneuvers.get(key.sweep_index / n).map_or("?", String::as_str),
            self.speeds_kmh.get(key.sweep_index % n).copied().unwrap_or(f64::NAN),
            self.run_seeds.seed(key.seed),
            self.unit_seeds.seed(key.unit),
            self.roads.get(key.road).map_or_else(|| "?".into(), Road::label)
        )
    }
    /// The sweep that run `j` belongs to (its seed and road).
    fn sweep_spec(&self, vehicle: &Path, sensor_preset: Option<&str>, key: RunKey) -> SweepSpec {
        SweepSpec {
            maneuvers: self.maneuvers.clone(),
            speeds_kmh: self.speeds_kmh.clone(),
            vehicle: vehicle.to_path_buf(),
            seed: self.run_seeds.seed(key.seed),
            sensor_preset: sensor_preset.map(str::to_string),
            shard: None,
            trace_every: None,
            protocol: self.protocol,
            road_friction: self.roads[key.road].friction,
            swd_amplitude: None,
        }
    }
}

/// One run of a campaign.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CampaignRun {
    /// The run's index in the plan.
    pub index: usize,
    pub road: String,
    pub run_seed: u64,
    pub unit_seed: u64,
    /// The run as the sweep records it (`index`: its place in the sweep).
    pub run: RunRecord,
}

/// One draw (road, unit draw, run seed), scored as one sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DrawTables {
    pub road: String,
    pub run_seed: u64,
    pub unit_seed: u64,
    pub runs: usize,
    /// `table1[speed][wheel][quantity]`, as the sweep's.
    pub table1: Table,
    /// `table3[speed][wheel]{fuzzy, pacejka}`, as the sweep's.
    pub table3: Table,
    /// `grip[speed][wheel]{rms}`: the grip estimate's rms error.
    pub grip: Table,
}

/// A Table 1 cell over the draws of a road.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Draws with a finite value.
    pub n: usize,
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub min: f64,
    pub max: f64,
    /// The share of draws at or under the seed's worst Table 1 cell of the quantity.
    pub share_under_seed_worst: f64,
    /// The value of the base draw (the first run seed and the first unit draw).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<f64>,
}

/// `bands[speed][wheel][quantity]`.
pub type Bands = BTreeMap<String, BTreeMap<String, BTreeMap<String, Band>>>;

/// One road's bands.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RoadBands {
    pub road: String,
    pub friction: Option<f64>,
    pub draws: usize,
    pub bands: Bands,
}

/// A campaign's numbers, as `--json` writes them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CampaignReport {
    pub description: String,
    pub sensor_preset: String,
    pub estimator: String,
    pub campaign: CampaignPlan,
    pub runs_done: usize,
    pub runs_planned: usize,
    pub roads: Vec<RoadBands>,
    pub draws: Vec<DrawTables>,
    pub runs: Vec<CampaignRun>,
}

/// What the summary file (`summary.json`) holds: the report without its draws and runs.
#[derive(Debug, Clone, Serialize)]
pub struct Summary<'a> {
    pub description: &'a str,
    pub sensor_preset: &'a str,
    pub estimator: &'a str,
    pub runs_done: usize,
    pub runs_planned: usize,
    pub run_seeds: Draws,
    pub unit_seeds: Draws,
    pub roads: &'a [RoadBands],
}

impl CampaignReport {
    pub fn summary(&self) -> Summary<'_> {
        Summary {
            description: &self.description,
            sensor_preset: &self.sensor_preset,
            estimator: &self.estimator,
            runs_done: self.runs_done,
            runs_planned: self.runs_planned,
            run_seeds: self.campaign.run_seeds,
            unit_seeds: self.campaign.unit_seeds,
            roads: &self.roads,
        }
    }
}

/// A campaign to run: its file, the command line's overrides and shard.
#[derive(Debug, Clone)]
pub struct CampaignSpec {
    pub file: CampaignFile,
    /// `--seed`: the first run seed, in place of the file's `run_seeds.base`.
    pub run_seed_base: Option<u64>,
    /// `--unit-seed`: the first unit draw, in place of the file's `unit_draws.base`.
    pub unit_seed_base: Option<u64>,
    pub shard: Option<(usize, usize)>,
}

pub struct CampaignOutcome {
    pub report: CampaignReport,
    pub warnings: Vec<String>,
}

/// Runs done / total with an ETA on standard error: a bar on a terminal, a
/// line at every tenth of the runs otherwise (a batch job's log).
struct Progress {
    total: usize,
    done: AtomicUsize,
    started: std::time::Instant,
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
}

impl Progress {
    fn new(total: usize, quiet: bool) -> Progress {
        use std::io::IsTerminal;
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let pb = indicatif::ProgressBar::new(total as u64);
            pb.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs, ETA {eta} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            pb
        });
        Progress { total, done: AtomicUsize::new(0), started: std::time::Instant::now(), bar, quiet }
    }
    fn tick(&self, what: &str) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(pb) = &self.bar {
            pb.inc(1);
            pb.set_message(what.to_string());
        } else if !self.quiet {
            let step = self.total.div_ceil(10).max(1);
            if done.is_multiple_of(step) || done == self.total {
                let t = self.started.elapsed().as_secs_f64();
                let eta = t / done as f64 * (self.total - done) as f64;
                eprintln!("campaign: {done}/{} runs, {t:.0} s, ETA {eta:.0} s", self.total);
            }
        }
    }
    fn finish(&self) {
        if let Some(pb) = &self.bar {
            pb.finish_and_clear();
        }
    }
}

impl CampaignSpec {
    /// The plan (the unit draws' base from the sensor config when the file
    /// gives none), and the campaign's first scenario of each maneuver,
    /// loaded to check the plan before any run.
    fn plan(&self) -> Result<(CampaignPlan, Vec<crate::scenario::Scenario>)> {
        let f = &self.file;
        let vehicle = f.vehicle_path();
        let mut plan = CampaignPlan {
            maneuvers: f.maneuvers.clone(),
            speeds_kmh: f.speeds_kmh.clone(),
            vehicle: f.vehicle.clone(),
            vehicle_digest: String::new(),
            protocol: f.protocol,
            roads: f.roads.clone(),
            run_seeds: Draws { base: self.run_seed_base.unwrap_or(f.run_seed_base), count: f.run_seeds },
            unit_seeds: Draws { base: 0, count: f.unit_draws },
            shard: self.shard,
        };
        for (what, base, count) in [
            ("--seed", plan.run_seeds.base, plan.run_seeds.count),
            ("--unit-seed", self.unit_seed_base.unwrap_or(0), plan.unit_seeds.count),
        ] {
            if base.checked_add(count as u64).is_none() {
                return Err(Error::usage(format!(
                    "{what} {base}: the campaign's seeds would overflow 64 bits"
                )));
            }
        }
        let key = RunKey { road: 0, unit: 0, seed: 0, sweep_index: 0 };
        let spec = plan.sweep_spec(&vehicle, f.sensor_preset.as_deref(), key);
        let mut first = Vec::new();
        for road in 0..plan.roads.len() {
            for m in &plan.maneuvers {
                let s = sweep::load_run(
                    &SweepSpec { road_friction: plan.roads[road].friction, ..spec.clone() },
                    m,
                    plan.speeds_kmh[0],
                    None,
                )
                .map_err(|e| match e {
                    Error::Input(i) if i.file.as_os_str() == "<command line>" => {
                        Error::Input(InputError { file: f.path.clone(), ..i })
                    }
                    e => e,
                })?;
                first.push(s);
            }
        }
        let variation = first[0].car.sensor.variation.seed;
        plan.unit_seeds.base = self.unit_seed_base.or(f.unit_seed_base).unwrap_or(variation);
        if plan.unit_seeds.base.checked_add(plan.unit_seeds.count as u64).is_none() {
            return Err(InputError::new(&f.path, "unit_draws: base + count overflows a 64-bit seed").into());
        }
        plan.vehicle_digest = sweep::vehicle_digest(&first[0]);
        Ok((plan, first))
    }
}

/// Runs a campaign on a pool of `jobs` threads.
pub fn run(spec: &CampaignSpec, jobs: usize, quiet: bool) -> Result<CampaignOutcome> {
    let (plan, first) = spec.plan()?;
    let preset = first[0].car.sensor.preset.clone();
    let estimator = first[0].car.cascade_for(Wheel::L1).map(|c| c.describe()).unwrap_or_default();
    let vehicle = spec.file.vehicle_path();
    let selected: Vec<usize> =
        (0..plan.runs_planned()).filter(|j| spec.shard.is_none_or(|(i, n)| j % n == i - 1)).collect();
    let progress = Progress::new(selected.len(), quiet);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, selected.len().max(1)))
        .build()
        .map_err(|e| Error::Other(format!("thread pool: {e}")))?;
    let sis = sweep::SisCache::default();
    // Each unit draw's car units span-checked on the rig against the
    // calibration tire, as built units are; the calibration's own units keep
    // the estimator's corrections (the sweep's car).
    let needed: Vec<usize> = (0..plan.unit_seeds.count)
        .filter(|&u| selected.iter().any(|&j| plan.key_of(j).unit == u))
        .filter(|&u| plan.unit_seeds.seed(u) != first[0].car.sensor.variation.seed)
        .collect();
    let checked: Vec<(usize, [UnitCorrection; 4])> = pool.install(|| {
        needed.par_iter().map(|&u| (u, span_checked_units(&first[0], plan.unit_seeds.seed(u)))).collect()
    });
    let units: BTreeMap<usize, [UnitCorrection; 4]> = checked.into_iter().collect();
    drop(first);
    let results: Vec<Result<(CampaignRun, Vec<String>)>> = pool.install(|| {
        selected
            .par_iter()
            .map(|&j| {
                let key = plan.key_of(j);
                let sweep_spec = plan.sweep_spec(&vehicle, spec.file.sensor_preset.as_deref(), key);
                let n = plan.speeds_kmh.len();
                let (m, v) = (&plan.maneuvers[key.sweep_index / n], plan.speeds_kmh[key.sweep_index % n]);
                let unit_seed = plan.unit_seeds.seed(key.unit);
                let s = sweep::load_run(&sweep_spec, m, v, Some(unit_seed))?;
                let r = sweep::run_loaded(&s, None, &sis, None, units.get(&key.unit))
                    .map_err(|e| e.in_run(|| plan.describe(j)))?;
                progress.tick(&format!("{} {v} km/h", s.maneuver.name()));
                let warnings =
                    r.warnings().into_iter().map(|w| format!("{}: {w}", plan.describe(j))).collect();
                Ok((
                    CampaignRun {
                        index: j,
                        road: plan.roads[key.road].label(),
                        run_seed: sweep_spec.seed,
                        unit_seed,
                        run: sweep::record_of(key.sweep_index, &r),
                    },
                    warnings,
                ))
            })
            .collect()
    });
    progress.finish();
    let mut runs = Vec::new();
    let mut warnings = Vec::new();
    for r in results {
        let (run, w) = r?;
        runs.push(run);
        warnings.extend(w);
    }
    let report = build(&spec.file.description, &preset, &estimator, plan, runs);
    Ok(CampaignOutcome { report, warnings })
}

/// The span-check corrections of the four car units drawn from `unit_seed`
/// (`variation.seed`) against the calibration tire of `s`'s sensor config, with
/// the calibration's seed and the car's pressures ([`crate::calibrate::span_check_units`]).
pub fn span_checked_units(s: &crate::scenario::Scenario, unit_seed: u64) -> [UnitCorrection; 4] {
    let mut unit_sensor = s.car.sensor.clone();
    unit_sensor.variation.seed = unit_seed;
    Wheel::ALL.map(|w| match s.car.cascade_for(w) {
        Some(cascade) => crate::calibrate::span_check_units(
            s.car.vehicle.tire_params(w),
            &s.car.sensor,
            &unit_sensor,
            w.name(),
            s.car.vehicle.pressure(w) / 1e5,
            cascade.manifest.seed,
            cascade,
        ),
        None => UnitCorrection::identity(w.name()),
    })
}

/// The percentile `p` (0–100) of sorted finite values, linearly
/// interpolated between the closest ranks (NaN for none).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * p.clamp(0.0, 100.0) / 100.0;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

fn sorted_finite(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The report of a campaign's runs (also used to merge shards).
pub fn build(
    description: &str,
    sensor_preset: &str,
    estimator: &str,
    plan: CampaignPlan,
    mut runs: Vec<CampaignRun>,
) -> CampaignReport {
    runs.sort_by_key(|r| r.index);
    // The draws in plan order, each scored as one sweep.
    let mut by_draw: BTreeMap<(usize, usize, usize), Vec<RunRecord>> = BTreeMap::new();
    for r in &runs {
        let k = plan.key_of(r.index);
        by_draw.entry((k.road, k.unit, k.seed)).or_default().push(r.run.clone());
    }
    let draws: Vec<DrawTables> = by_draw
        .into_iter()
        .map(|((road, unit, seed), records)| {
            let n = records.len();
            let run_seed = plan.run_seeds.seed(seed);
            let t = sweep::report(run_seed, sensor_preset, records);
            let grip = t
                .grip
                .iter()
                .map(|(s, w)| {
                    let w = w
                        .iter()
                        .map(|(w, c)| {
                            (
                                w.clone(),
                                c.iter().filter(|(k, _)| *k == "rms").map(|(k, v)| (k.clone(), *v)).collect(),
                            )
                        })
                        .collect();
                    (s.clone(), w)
                })
                .collect();
            DrawTables {
                road: plan.roads[road].label(),
                run_seed,
                unit_seed: plan.unit_seeds.seed(unit),
                runs: n,
                table1: t.table1,
                table3: t.table3,
                grip,
            }
        })
        .collect();
    let roads = plan
        .roads
        .iter()
        .map(|road| {
            let label = road.label();
            let of_road: Vec<&DrawTables> = draws.iter().filter(|d| d.road == label).collect();
            let base = of_road
                .iter()
                .find(|d| d.run_seed == plan.run_seeds.base && d.unit_seed == plan.unit_seeds.base);
            let mut bands = Bands::new();
            for speed in
                of_road.iter().flat_map(|d| d.table1.keys()).collect::<std::collections::BTreeSet<_>>()
            {
                let mut wheels = BTreeMap::new();
                for w in Wheel::ALL {
                    let mut cells = BTreeMap::new();
                    for q in Quantity::ALL {
                        let value = |d: &DrawTables| {
                            d.table1
                                .get(speed)
                                .and_then(|t| t.get(w.name()))
                                .and_then(|c| c.get(q.name()))
                                .copied()
                        };
                        let v = sorted_finite(of_road.iter().filter_map(|d| value(d)));
                        if v.is_empty() {
                            continue;
                        }
                        let under = v.iter().filter(|&&x| x <= GATES[q as usize]).count();
                        cells.insert(
                            q.name().to_string(),
                            Band {
                                n: v.len(),
                                p5: percentile(&v, 5.0),
                                p50: percentile(&v, 50.0),
                                p95: percentile(&v, 95.0),
                                min: v[0],
                                max: v[v.len() - 1],
                                share_under_seed_worst: under as f64 / v.len() as f64,
                                base: base.and_then(|d| value(d)).filter(|x| x.is_finite()),
                            },
                        );
                    }
                    wheels.insert(w.name().to_string(), cells);
                }
                bands.insert(speed.clone(), wheels);
            }
            RoadBands { road: label, friction: road.friction, draws: of_road.len(), bands }
        })
        .collect();
    CampaignReport {
        description: description.to_string(),
        sensor_preset: sensor_preset.to_string(),
        estimator: estimator.to_string(),
        runs_done: runs.len(),
        runs_planned: plan.runs_planned(),
        campaign: plan,
        roads,
        draws,
        runs,
    }
}

/// Does this JSON text hold a campaign (its top-level `campaign` key) rather than a sweep?
pub fn is_campaign_json(text: &str) -> bool {
    serde_json::from_str::<BTreeMap<String, &serde_json::value::RawValue>>(text)
        .is_ok_and(|m| m.contains_key("campaign"))
}

/// Reads a JSON part of a sharded campaign with every number exactly as written.
pub fn parse_part(text: &str) -> serde_json::Result<CampaignReport> {
    sweep::parse_exact(text)
}

/// A merged campaign and what the merge found worth saying.
pub struct Merged {
    pub report: CampaignReport,
    /// Runs given twice (kept once) and the runs of the plan no part holds.
    pub warnings: Vec<String>,
}

/// Joins the JSON parts of a sharded campaign (each with the file it came
/// from). The parts must come from one campaign: the same plan (but the shard),
/// sensor preset, estimator and description; a run given twice must be the same run.
pub fn merge(parts: &[(PathBuf, CampaignReport)]) -> Result<Merged> {
    let (first_path, first) = parts.first().ok_or_else(|| Error::usage("merge needs at least one part"))?;
    let campaign_of = |r: &CampaignReport| CampaignPlan { shard: None, vehicle: None, ..r.campaign.clone() };
    let mut warnings = Vec::new();
    let mut runs: BTreeMap<usize, (&Path, &CampaignRun)> = BTreeMap::new();
    for (path, p) in parts {
        let differs = |what: &str, ours: String, theirs: String| {
            Error::Input(InputError::new(
                path,
                format!(
                    "not a part of the same campaign as {}: {what} {ours} (there: {theirs})",
                    first_path.display()
                ),
            ))
        };
        if p.sensor_preset != first.sensor_preset {
            return Err(differs("sensor preset", p.sensor_preset.clone(), first.sensor_preset.clone()));
        }
        if p.estimator != first.estimator {
            return Err(differs("estimator", p.estimator.clone(), first.estimator.clone()));
        }
        if p.description != first.description {
            return Err(differs("description", p.description.clone(), first.description.clone()));
        }
        if campaign_of(p) != campaign_of(first) {
            let show = |r: &CampaignReport| {
                let c = &r.campaign;
                format!(
                    "{:?} at {:?} km/h, run seeds {}+{}, unit seeds {}+{}, roads {:?}, vehicle digest {}",
                    c.maneuvers,
                    c.speeds_kmh,
                    c.run_seeds.base,
                    c.run_seeds.count,
                    c.unit_seeds.base,
                    c.unit_seeds.count,
                    c.roads.iter().map(Road::label).collect::<Vec<_>>(),
                    c.vehicle_digest
                )
            };
            return Err(differs("plan", show(p), show(first)));
        }
        for r in &p.runs {
            match runs.get(&r.index) {
                None => {
                    runs.insert(r.index, (path, r));
                }
                Some((other, kept)) => {
                    if serde_json::to_value(kept).ok() != serde_json::to_value(r).ok() {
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
                        "run {} ({}) is in both {} and {}: kept once",
                        r.index,
                        first.campaign.describe(r.index),
                        other.display(),
                        path.display()
                    ));
                }
            }
        }
    }
    let plan = CampaignPlan { shard: None, ..first.campaign.clone() };
    let missing: Vec<usize> = (0..plan.runs_planned()).filter(|j| !runs.contains_key(j)).collect();
    if !missing.is_empty() {
        const SHOWN: usize = 20;
        let mut list: Vec<String> =
            missing.iter().take(SHOWN).map(|&j| format!("{j} ({})", plan.describe(j))).collect();
        if missing.len() > SHOWN {
            list.push(format!("and {} more", missing.len() - SHOWN));
        }
        warnings.push(format!(
            "{} of {} runs of the campaign are missing (the bands are over the rest): {}",
            missing.len(),
            plan.runs_planned(),
            list.join(", ")
        ));
    }
    let runs = runs.into_values().map(|(_, r)| r.clone()).collect();
    let report = build(&first.description, &first.sensor_preset, &first.estimator, plan, runs);
    Ok(Merged { report, warnings })
}

/// Tidy results: one CSV row per run × wheel × quantity (the run's keys, its
/// normalized error E and rms error, the scored samples and the wheel's estimates).
pub fn tidy_csv(r: &CampaignReport) -> String {
    let mut s = String::from(
        "run,road,friction,run_seed,unit_seed,maneuver,speed_kmh,wheel,quantity,e,rms,samples,estimates\n",
    );
    let num = |v: f64| if v.is_finite() { format!("{v}") } else { String::new() };
    for run in &r.runs {
        let friction = r
            .campaign
            .roads
            .iter()
            .find(|road| road.label() == run.road)
            .and_then(|road| road.friction)
            .map_or_else(String::new, |f| format!("{f}"));
        for w in &run.run.scores {
            for q in Quantity::ALL {
                let a = &w.passage[q as usize];
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    run.index,
                    run.road,
                    friction,
                    run.run_seed,
                    run.unit_seed,
                    run.run.maneuver,
                    run.run.speed_kmh,
                    w.wheel.name(),
                    q.name(),
                    num(a.normalized_error()),
                    num(a.rmse()),
                    a.n,
                    w.estimates
                );
            }
        }
    }
    s
}

/// The symbol of a quantity in tables.
fn symbol(q: Quantity) -> &'static str {
    ["α", "Fz", "Fx", "Fy"][q as usize]
}

/// One road's bands as a Markdown table (`p50 [p5–p95]` per cell), and the
/// share of draws at or under the seed's worst cell.
pub fn bands_markdown(r: &CampaignReport, road: &RoadBands) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| km/h | tire | α | Fz | Fx | Fy |");
    let _ = writeln!(s, "|---:|:---:|---:|---:|---:|---:|");
    let (mut inside, mut based) = (0, 0);
    for (speed, wheels) in &road.bands {
        for w in Wheel::ALL {
            let mut row = format!("| {speed} | {} |", w.name());
            for q in Quantity::ALL {
                match wheels.get(w.name()).and_then(|c| c.get(q.name())) {
                    Some(b) => {
                        let _ = write!(row, " {} [{}–{}] |", cell(b.p50), cell(b.p5), cell(b.p95));
                        if let Some(v) = b.base {
                            based += 1;
                            inside += usize::from(b.p5 <= v && v <= b.p95);
                        }
                    }
                    None => row.push_str(" – |"),
                }
            }
            let _ = writeln!(s, "{row}");
        }
    }
    let _ = writeln!(
        s,
        "\nMedian [5 %–95 %] of each cell's normalized error over {} draws ({} run seeds from {} × {} sensor-unit \
         draws from `variation.seed` {}; road {}, sensor preset `{}`). {inside} of {based} cells of the base draw \
         (run seed {}, unit seed {}) lie inside their band.",
        road.draws,
        r.campaign.run_seeds.count,
        r.campaign.run_seeds.base,
        r.campaign.unit_seeds.count,
        r.campaign.unit_seeds.base,
        road.road,
        r.sensor_preset,
        r.campaign.run_seeds.base,
        r.campaign.unit_seeds.base
    );
    let _ = writeln!(
        s,
        "\nShare of draws at or under the seed's worst Table 1 cell (α ≤ {}, Fz ≤ {}, Fx ≤ {}, Fy ≤ {}):\n",
        GATES[0], GATES[1], GATES[2], GATES[3]
    );
    let _ = writeln!(s, "| km/h | tire | α | Fz | Fx | Fy |");
    let _ = writeln!(s, "|---:|:---:|---:|---:|---:|---:|");
    for (speed, wheels) in &road.bands {
        for w in Wheel::ALL {
            let mut row = format!("| {speed} | {} |", w.name());
            for q in Quantity::ALL {
                match wheels.get(w.name()).and_then(|c| c.get(q.name())) {
                    Some(b) => {
                        let _ = write!(row, " {:.0} % |", 100.0 * b.share_under_seed_worst);
                    }
                    None => row.push_str(" – |"),
                }
            }
            let _ = writeln!(s, "{row}");
        }
    }
    s
}

/// The report as Markdown: per road the bands.
pub fn to_markdown(r: &CampaignReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Campaign: {}\n", r.description);
    let _ = writeln!(
        s,
        "{} of {} runs ({} maneuvers × {} speeds × {} run seeds × {} unit draws × {} roads); estimator blocks: {}.\n",
        r.runs_done,
        r.runs_planned,
        r.campaign.maneuvers.len(),
        r.campaign.speeds_kmh.len(),
        r.campaign.run_seeds.count,
        r.campaign.unit_seeds.count,
        r.campaign.roads.len(),
        r.estimator
    );
    for road in &r.roads {
        let _ = writeln!(s, "## Table 1 bands, road {}\n", road.road);
        s.push_str(&bands_markdown(r, road));
        s.push('\n');
    }
    s
}

/// The generated Markdown regions this report fills: `<preset>.table1-bands` (the
/// vehicle file's road) and `<preset>.table1-bands-<road>` (the others).
pub fn markdown_regions(r: &CampaignReport) -> Vec<(String, String)> {
    r.roads
        .iter()
        .map(|road| {
            let name = match road.friction {
                None => format!("{}.table1-bands", r.sensor_preset),
                Some(_) => format!("{}.table1-bands-{}", r.sensor_preset, road.road),
            };
            (name, bands_markdown(r, road))
        })
        .collect()
}

/// Writes the results into `dir`: `campaign.json` (the report), `runs.csv`
/// (tidy rows), `summary.json` (the bands) and box plots per quantity and road
/// (`boxplot-alpha.png`, …; `boxplot-alpha-mu0.5.png` for another road).
pub fn write_outputs(dir: &Path, r: &CampaignReport, json: &str) -> Result<Vec<PathBuf>> {
    crate::error::create_dir_all(dir)?;
    let summary = serde_json::to_string_pretty(&r.summary()).map_err(|e| Error::Other(e.to_string()))?;
    let mut written = Vec::new();
    for (name, text) in
        [("campaign.json", json.to_string()), ("runs.csv", tidy_csv(r)), ("summary.json", summary)]
    {
        let path = dir.join(name);
        crate::error::write_atomic(&path, text.as_bytes())?;
        written.push(path);
    }
    written.extend(boxplot::write(dir, r)?);
    Ok(written)
}

/// The gates of `gate` on a campaign, per road: each cell's value is the
/// gate's `percentile` (default 100, the worst draw) of the cell over the
/// road's draws, checked as [`Gate::check`] checks a sweep's cell.
pub fn check_gate(gate: &Gate, r: &CampaignReport) -> Result<Vec<(String, Vec<GateResult>)>> {
    let p = gate.percentile.unwrap_or(100.0);
    let mut out = Vec::new();
    for road in &r.campaign.roads {
        if gate.road_friction.is_some() && gate.road_friction != road.friction {
            continue;
        }
        let label = road.label();
        let draws: Vec<&DrawTables> = r.draws.iter().filter(|d| d.road == label).collect();
        // Table `t` of the draws at percentile p, per speed, wheel and key.
        let at = |t: fn(&DrawTables) -> &Table| -> Table {
            let mut keys: BTreeMap<(String, String, String), Vec<f64>> = BTreeMap::new();
            for d in &draws {
                for (s, ws) in t(d) {
                    for (w, c) in ws {
                        for (k, v) in c {
                            keys.entry((s.clone(), w.clone(), k.clone())).or_default().push(*v);
                        }
                    }
                }
            }
            let mut table = Table::new();
            for ((s, w, k), v) in keys {
                let v = sorted_finite(v.into_iter());
                table.entry(s).or_default().entry(w).or_default().insert(k, percentile(&v, p));
            }
            table
        };
        let mut synthetic: SweepReport =
            sweep::report(r.campaign.run_seeds.base, &r.sensor_preset, Vec::new());
        synthetic.protocol = r.campaign.protocol;
        synthetic.table1 = at(|d| &d.table1);
        synthetic.table3 = at(|d| &d.table3);
        synthetic.grip = at(|d| &d.grip);
        synthetic.plan = Some(SweepPlan {
            maneuvers: r.campaign.maneuvers.clone(),
            speeds_kmh: r.campaign.speeds_kmh.clone(),
            vehicle: String::new(),
            vehicle_digest: r.campaign.vehicle_digest.clone(),
            shard: None,
            road_friction: road.friction,
            swd_amplitude: None,
        });
        out.push((label, gate.check_cells(&synthetic)?));
    }
    if out.is_empty() {
        return Err(Error::usage(format!(
            "the gate {} is for road friction {} (road_friction), the campaign has no such road",
            gate.source,
            gate.road_friction.map_or_else(String::new, crate::error::num)
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit draw is span-checked as the calibration checks the car's units:
    /// the calibration's own units give back the shipped corrections exactly.
    #[test]
    fn the_span_check_of_the_calibration_units_is_the_shipped_one() {
        let vehicle = crate::scenario::default_vehicle_path();
        let s = crate::scenario::Scenario::load(
            &vehicle,
            &crate::scenario::maneuver_path("lc"),
            Some(50.0),
            1,
            None,
        )
        .unwrap();
        let own = s.car.sensor.variation.seed;
        let checked = span_checked_units(&s, own);
        // The shipped manifest's numbers went through a JSON file: equal to
        // the last digits (serde_json's float parser lands within an ulp or two).
        fn numbers(v: &serde_json::Value, out: &mut Vec<f64>) {
            match v {
                serde_json::Value::Number(n) => out.push(n.as_f64().unwrap()),
                serde_json::Value::Array(a) => a.iter().for_each(|x| numbers(x, out)),
                serde_json::Value::Object(o) => o.values().for_each(|x| numbers(x, out)),
                _ => {}
            }
        }
        for w in Wheel::ALL {
            let shipped = s.car.cascade_for(w).unwrap().unit_correction(w.name());
            let (mut a, mut b) = (Vec::new(), Vec::new());
            numbers(&serde_json::to_value(&checked[w.index()]).unwrap(), &mut a);
            numbers(&serde_json::to_value(&shipped).unwrap(), &mut b);
            assert_eq!(a.len(), b.len(), "{w}");
            assert!(a.len() > 20, "{w}: a correction has gains, blocks and a table");
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0), "{w}: {x} against {y}");
            }
        }
        let other = span_checked_units(&s, own + 1);
        assert_ne!(other[0], checked[0], "another draw is other units");
    }

    #[test]
    fn percentiles_interpolate_between_ranks() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 50.0), 3.0);
        assert_eq!(percentile(&v, 100.0), 5.0);
        assert_eq!(percentile(&v, 90.0), 4.6);
        assert_eq!(percentile(&[2.0], 5.0), 2.0);
        assert!(percentile(&[], 50.0).is_nan());
    }

    #[test]
    fn run_keys_walk_the_product_in_order() {
        let plan = CampaignPlan {
            maneuvers: vec!["dlc".into(), "lc".into()],
            speeds_kmh: vec![30.0, 50.0, 80.0],
            vehicle: None,
            vehicle_digest: String::new(),
            protocol: Protocol::Realistic,
            roads: vec![Road { friction: None }, Road { friction: Some(0.5) }],
            run_seeds: Draws { base: 1, count: 4 },
            unit_seeds: Draws { base: 2019, count: 3 },
            shard: None,
        };
        assert_eq!(plan.runs_planned(), 2 * 3 * 4 * 6);
        assert_eq!(plan.key_of(0), RunKey { road: 0, unit: 0, seed: 0, sweep_index: 0 });
        assert_eq!(plan.key_of(7), RunKey { road: 0, unit: 0, seed: 1, sweep_index: 1 });
        assert_eq!(plan.key_of(24 + 5), RunKey { road: 0, unit: 1, seed: 0, sweep_index: 5 });
        assert_eq!(
            plan.key_of(72 + 24 * 2 + 6 * 3 + 4),
            RunKey { road: 1, unit: 2, seed: 3, sweep_index: 4 }
        );
        assert_eq!(plan.describe(72 + 4), "lc at 50 km/h, seed 1, unit 2019, road mu0.5");
    }
}
