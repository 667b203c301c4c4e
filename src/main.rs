//! The `itire` command line: parses arguments, calls the library, maps errors
//! to exit codes (docs/exit-codes.md).

use clap::{Args, Parser, Subcommand};
use itire::campaign::{self, CampaignFile, CampaignSpec};
use itire::error::{Error, Result, write_atomic};
use itire::gate::Gate;
use itire::scenario::{Protocol, Scenario, default_vehicle_path, maneuver_path};
use itire::sweep::{self, SweepSpec};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "itire",
    version,
    about = "Co-simulation testbed for strain-based intelligent tires",
    long_about = "itire drives a Formula-3-like car (rapier3d-f64, Magic Formula tires) through DLC, LC, \
ISO 3888-2 and FMVSS 126 sine-with-dwell maneuvers, synthesizes the inner-liner strain gauges of each tire, \
extracts the seed paper's eight features per passage and runs the calibrated cascade of fuzzy blocks in \
the loop. `itire sweep` reproduces the seed's Tables 1 and 3.",
    after_long_help = "Exit codes (docs/exit-codes.md):
  0    success
  1    an accuracy gate failed (`--gate`), or a speed target was missed (`bench --check`)
  2    bad input: a file or command-line value (the message names file, line, field)
  3    the simulation blew up (non-finite state, rollover, an output that is not finite)
  4    an output could not be written (full disk, failed standard output)
  5    any other failure (a fit without a solution, a missing font, a plotting backend)
  141  standard output was closed (`itire run lc --json | head -1`), quietly"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the seed's validation sweep (DLC, LC, SWD × 30, 50, 80 km/h) and print Tables 1 and 3.
    Sweep(SweepArgs),
    /// Join the JSON parts of a sharded sweep or campaign (`sweep|campaign --shard i/n --json`).
    Merge(MergeArgs),
    /// Run a campaign file: Table 1 as a band over run seeds, sensor-unit draws and roads
    /// (campaigns/table1-bands.toml; docs/campaigns.md).
    Campaign(CampaignArgs),
    /// Run one scenario headless.
    Run(RunArgs),
    /// Replay a per-wheel tire-state time series (another simulator's run, or `run --out`'s
    /// timeseries.csv) through the intelligent tires and the estimator, and score it like a run.
    Replay(itire::replay::ReplayArgs),
    /// Score any estimator's estimates (CSV: t, wheel, est_alpha, est_fz, est_fx, est_fy) against a
    /// truth series with the seed's Eq. 1–3, as a run scores its own.
    Score(itire::replay::score::ScoreArgs),
    /// Run the virtual indoor tire rig and fit the feature trends.
    Rig(itire::calibrate::RigArgs),
    /// Calibrate the estimator from rig data and write its .fis blocks and manifest.
    Calibrate(itire::calibrate::CalibrateArgs),
    /// Evaluate one Magic Formula operating point of a .tir file.
    Tire(itire::tire::cli::TireArgs),
    /// Fuzzy engine tools (.fis / .fll).
    #[command(subcommand)]
    Fuzzy(itire::estimator::cli::FuzzyCommand),
    /// Write an FMI 2.0 (or, with --fmi 3, FMI 3.0) co-simulation FMU of a vehicle's four intelligent tires (docs/fmu.md).
    Fmu(itire::fmu::package::FmuArgs),
    /// Speed benchmarks (ratios against a baseline measured in the same process).
    Bench(itire::bench::BenchArgs),
}

#[derive(Debug, Args)]
struct SweepArgs {
    /// Maneuvers (names of files in maneuvers/, or paths), comma separated.
    #[arg(long, value_delimiter = ',', default_value = "dlc,lc,swd")]
    maneuvers: Vec<String>,
    /// Entry speeds [km/h], comma separated.
    #[arg(long, value_delimiter = ',', default_value = "30,50,80")]
    speeds: Vec<f64>,
    /// Vehicle file (default: the built-in F3-like car).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Seed of every random stream (sensor noise, tire-to-tire variation).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Parallel runs, 1 to 256 (default: all cores; never more than there are runs).
    #[arg(long)]
    jobs: Option<usize>,
    /// Print the numbers as one JSON object instead of Markdown.
    #[arg(long)]
    json: bool,
    /// Exit with code 1 when an accuracy gate fails. Without a value: the shipped
    /// regression limits for the sweep's protocol and sensor preset
    /// (gates/regression-<preset>.toml, gates/seed-protocol-<preset>.toml); `seed`: the
    /// seed's worst Table 1 cells; or a gate file (TOML, see docs/accuracy.md).
    #[arg(long, num_args = 0..=1, default_missing_value = "", value_name = "FILE.toml|seed")]
    gate: Option<String>,
    /// Run only the i-th of n slices of the sweep, e.g. `--shard 2/3`.
    #[arg(long)]
    shard: Option<String>,
    /// Sensor preset override: `modern` (20 kHz) or `seed-daq` (1 kHz).
    #[arg(long)]
    sensor: Option<String>,
    /// Write PNG figures like the seed's Figures 11, 12 and 14 into this folder.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Also write the JSON report to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Record every run as a Rerun file in this folder (`dlc_80kmh.rrd`, ...).
    #[arg(long = "rrd-dir")]
    rrd_dir: Option<PathBuf>,
    /// Replace the generated regions of this Markdown file (between
    /// `<!-- itire:PRESET.TABLE begin -->` and `<!-- itire:PRESET.TABLE end -->`,
    /// TABLE one of table1, table1-summary, table1-held, table1-nowcast, table3)
    /// with this sweep's tables, e.g. `--markdown-into docs/accuracy.md`.
    #[arg(long = "markdown-into", value_name = "FILE")]
    markdown_into: Option<PathBuf>,
    /// The value table instead of the accuracy tables: the braking maneuvers (default
    /// braking-straight, braking-split, braking-step, braking-turn) on each of their roads, with
    /// no controller and with each built-in controller fed by the truth, the estimates and the
    /// conventional sensors (docs/control.md). With --json/--out the JSON
    /// control[maneuver][road][controller][source]; with --plots, control.png.
    #[arg(long, conflicts_with_all = ["gate", "shard", "markdown_into", "rrd_dir"])]
    control: bool,
    #[command(flatten)]
    route: RouteArgs,
}

/// What `sweep` and `run` share beyond the maneuver: where the features come
/// from, and the road and steering amplitude off the calibration.
#[derive(clap::Args, Debug)]
struct RouteArgs {
    /// Where the features come from: `realistic` (the sensor chain) or `seed`
    /// (the seed's validation route: the truth through the rig's fitted feature
    /// trends, noise-free, once per revolution; the Table 1 comparable with the paper's).
    #[arg(long, value_enum, default_value_t = Protocol::Realistic)]
    protocol: Protocol,
    /// Road friction scale of every run, in place of the vehicle file's `[road] friction_scale`
    /// (0.05 to 2; 1 = the dry surface the .tir files were fitted on, ~0.5 a wet road).
    #[arg(long, value_name = "MU", conflicts_with = "road")]
    friction: Option<f64>,
    /// The maneuver file's road of this name (its `[[road]]` tables; default: the first, or one
    /// friction everywhere when it has none).
    #[arg(long, value_name = "NAME")]
    road: Option<String>,
    /// Controller in the loop: `none`, `abs` (classic slip control), `abs-force` (friction-aware
    /// ABS) or `yaw` (yaw control by differential braking over ABS); default: the maneuver file's
    /// `[control]`, or none.
    #[arg(long, value_name = "NAME")]
    controller: Option<String>,
    /// What the controller reads: `estimate` (the intelligent tire's estimates, the default),
    /// `conventional` (wheel speeds, yaw rate, ay, steering angle) or `truth` (the ideal reference).
    #[arg(long, value_name = "SOURCE")]
    source: Option<String>,
    /// Steer the sine-with-dwell runs at this multiple of A, the steering-wheel angle at 0.3 g
    /// from the slowly increasing steer (in place of the maneuver file's amplitude rule; the
    /// file's default is 6.5, as FMVSS 126's largest step; 0.1 to 20).
    #[arg(long = "swd-amplitude", value_name = "MULTIPLE")]
    swd_amplitude: Option<f64>,
}

#[derive(Debug, Args)]
struct MergeArgs {
    /// JSON parts written by `itire sweep --shard i/n --json` (or `itire campaign --shard i/n --json`).
    parts: Vec<PathBuf>,
    /// Print the merged report as one JSON object instead of Markdown.
    #[arg(long)]
    json: bool,
    /// Exit with code 1 when an accuracy gate fails (as `sweep --gate`, or `campaign --gate` for
    /// campaign parts).
    #[arg(long, num_args = 0..=1, default_missing_value = "", value_name = "FILE.toml|seed")]
    gate: Option<String>,
    /// Campaign parts only: write the merged results into this folder (as `campaign --out`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Campaign parts only: fill the bands' regions of this Markdown file (as `campaign --markdown-into`).
    #[arg(long = "markdown-into", value_name = "FILE")]
    markdown_into: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct CampaignArgs {
    /// Campaign file (TOML: maneuvers, speeds, roads, sensor preset, run seeds, sensor-unit
    /// draws; docs/campaigns.md).
    file: PathBuf,
    /// Print the report (bands, draws and runs) as one JSON object instead of Markdown.
    #[arg(long)]
    json: bool,
    /// Run only the i-th of n slices of the campaign's runs, e.g. `--shard 2/9`; `itire merge`
    /// joins the parts' JSON into the one-process report, byte for byte.
    #[arg(long)]
    shard: Option<String>,
    /// Write the results into this folder: campaign.json (the report), runs.csv (one row per
    /// run × wheel × quantity), summary.json (bands[speed][wheel][quantity] per road) and box
    /// plots per quantity (boxplot-alpha.png, …).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Parallel runs, 1 to 256 (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Exit with code 1 when a gate on the distribution fails. Without a value: the campaign
    /// file's `gate`; or a gate file (TOML; its `percentile` bounds that percentile of each cell
    /// over the draws, without one the worst draw).
    #[arg(long, num_args = 0..=1, default_missing_value = "", value_name = "FILE.toml")]
    gate: Option<String>,
    /// The first run seed, in place of the file's `run_seeds.base`.
    #[arg(long)]
    seed: Option<u64>,
    /// The first sensor-unit draw (`variation.seed`), in place of the file's `unit_draws.base`.
    #[arg(long = "unit-seed")]
    unit_seed: Option<u64>,
    /// Replace the generated regions `<!-- itire:PRESET.table1-bands begin/end -->` of this
    /// Markdown file with the campaign's bands (other roads: PRESET.table1-bands-ROAD).
    #[arg(long = "markdown-into", value_name = "FILE")]
    markdown_into: Option<PathBuf>,
    /// No progress on standard error (runs done / total, ETA).
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Maneuver file (or a built-in name: dlc, lc, swd, iso3888-2).
    maneuver: String,
    /// Vehicle file (default: the built-in F3-like car, vehicles/f3.toml).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Entry speed [km/h] (default: the maneuver's).
    #[arg(long = "speed-kmh")]
    speed_kmh: Option<f64>,
    /// Seed of every random stream (sensor noise, drift, faults); the same seed gives the same run.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the CSV files: timeseries.csv (car state, driver inputs, per-wheel
    /// TireState), features.csv (per passage) and estimates.csv (estimate and truth).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary and Table 1 (the sweep's layout: table1[speed][wheel][quantity], with
    /// the rms errors in table1_rms) as one JSON object.
    #[arg(long)]
    json: bool,
    /// Sensor preset override: `modern` or `seed-daq`.
    #[arg(long)]
    sensor: Option<String>,
    /// Record the run headless as a Rerun file (open it with `rerun FILE`).
    #[arg(long, group = "viewer")]
    rrd: Option<PathBuf>,
    /// Stream the run to a running Rerun viewer (default URL: rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, group = "viewer", num_args = 0..=1, default_missing_value = itire::record::DEFAULT_CONNECT_URL)]
    connect: Option<String>,
    /// Start a Rerun viewer from PATH and stream the run to it (needs a display).
    #[arg(long, group = "viewer")]
    spawn: bool,
    /// Rate of the recording's 3D view [Hz] (the time series keep the full step rate).
    #[arg(long = "rrd-rate-hz", default_value_t = itire::record::rerun::RerunOptions::DEFAULT_RATE_HZ, requires = "viewer")]
    rrd_rate_hz: f64,
    /// Also record the raw strain-gauge signals at the sensor's full rate (heavy).
    #[arg(long = "log-strain", requires = "viewer")]
    log_strain: bool,
    /// Run the four tires' sensor chains on a second thread, pipelined with the vehicle: the same
    /// outputs bit for bit, less wall time where a second core is free (docs/speed.md); not with
    /// --log-strain, which reads the raw signals on the loop's thread.
    #[arg(long = "sensor-thread", conflicts_with = "log_strain")]
    sensor_thread: bool,
    #[command(flatten)]
    route: RouteArgs,
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::usage(format!("--shard `{s}`: expected i/n with 1 ≤ i ≤ n"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

fn cmd_value(a: &SweepArgs) -> Result<()> {
    let default: Vec<String> = ["dlc", "lc", "swd"].map(String::from).to_vec();
    let maneuvers = if a.maneuvers == default {
        itire::value::BRAKING_SET.map(String::from).to_vec()
    } else {
        a.maneuvers.clone()
    };
    if a.route.friction.is_some()
        || a.route.road.is_some()
        || a.route.controller.is_some()
        || a.route.source.is_some()
    {
        return Err(Error::usage(
            "sweep --control runs every road of each maneuver file with every controller and source: \
             --friction, --road, --controller and --source do not apply",
        ));
    }
    let spec = itire::value::ValueSpec {
        maneuvers,
        vehicle: a.vehicle.clone().unwrap_or_else(default_vehicle_path),
        seed: a.seed,
        sensor_preset: a.sensor.clone(),
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(sweep::MAX_JOBS)));
    if let Some(path) = &a.out {
        itire::error::check_output_file(path)?;
    }
    if let Some(dir) = &a.plots {
        itire::error::create_dir_all(dir)?;
    }
    let report = itire::value::run(&spec, jobs)?;
    let json = serde_json::to_string_pretty(&report).map_err(|e| Error::Other(e.to_string()))?;
    if let Some(path) = &a.out {
        write_atomic(path, json.as_bytes())?;
    }
    if let Some(dir) = &a.plots {
        itire::value::figure(&dir.join("control.png"), &report)?;
    }
    if a.json {
        itire::outln!("{json}")?;
    } else {
        itire::outln!("{}", itire::value::to_markdown(&report))?;
    }
    Ok(())
}

fn cmd_sweep(a: &SweepArgs) -> Result<()> {
    if a.control {
        return cmd_value(a);
    }
    let spec = SweepSpec {
        maneuvers: a.maneuvers.clone(),
        speeds_kmh: a.speeds.clone(),
        vehicle: a.vehicle.clone().unwrap_or_else(default_vehicle_path),
        seed: a.seed,
        sensor_preset: a.sensor.clone(),
        shard: a.shard.as_deref().map(parse_shard).transpose()?,
        trace_every: a.plots.as_ref().map(|_| 10),
        protocol: a.route.protocol,
        road_friction: a.route.friction,
        swd_amplitude: a.route.swd_amplitude,
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(sweep::MAX_JOBS)));
    for &v in &a.speeds {
        itire::scenario::check_speed(v, "--speeds")?;
    }
    if !(1..=sweep::MAX_JOBS).contains(&jobs) {
        return Err(Error::usage(format!("--jobs {jobs}: expected 1 ..= {} parallel runs", sweep::MAX_JOBS)));
    }
    let gate = match a.gate.as_deref() {
        Some(arg) => Some(gate_before(Some(arg))?),
        None => None,
    };
    // Refuse unwritable outputs before the runs, not after them.
    if let Some(path) = &a.out {
        itire::error::check_output_file(path)?;
    }
    let markdown = match &a.markdown_into {
        Some(path) => {
            let doc = itire::error::read_input(path)?;
            itire::markdown::check_regions(path, &doc)?;
            Some((path, doc))
        }
        None => None,
    };
    for dir in [&a.plots, &a.rrd_dir].into_iter().flatten() {
        itire::error::create_dir_all(dir)?;
    }
    let started = std::time::Instant::now();
    let outcome = sweep::run_recorded(&spec, jobs, !a.json, a.rrd_dir.as_deref())?;
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }
    let report = &outcome.report;
    let json = serde_json::to_string_pretty(report).map_err(|e| Error::Other(e.to_string()))?;
    if let Some(path) = &a.out {
        write_atomic(path, json.as_bytes())?;
    }
    if let Some(dir) = &a.plots {
        itire::plots::sweep_figures(dir, &outcome.traces)?;
    }
    if let Some((path, doc)) = &markdown {
        let regions = sweep::markdown_regions(report);
        let filled = itire::markdown::fill_regions(path, doc, &regions)?;
        write_atomic(path, filled.as_bytes())?;
        let names = itire::markdown::region_names(doc);
        let written: Vec<&str> =
            regions.iter().map(|(n, _)| n.as_str()).filter(|n| names.iter().any(|m| m == n)).collect();
        eprintln!("wrote {} into {}", written.join(", "), path.display());
    }
    if a.json {
        itire::outln!("{json}")?;
    } else {
        itire::outln!("{}", sweep::to_markdown(report))?;
        let n = report.runs.len();
        let runs = if n == 1 { "run" } else { "runs" };
        eprintln!("{n} {runs} in {:.1} s on {jobs} threads", started.elapsed().as_secs_f64());
    }
    match &gate {
        Some(g) => apply_gate(g, report),
        None => Ok(()),
    }
}

/// The gate `--gate` names: a file or `seed` is read before the runs (a bad
/// file fails before any work), the shipped default once the sweep's preset
/// is known (None here).
fn gate_before(arg: Option<&str>) -> Result<Option<Gate>> {
    match arg {
        None | Some("") => Ok(None),
        Some(a) => Gate::resolve(Some(a), Protocol::Realistic, "").map(Some),
    }
}

/// Checks `report` against the gate (`given`, or the shipped default for
/// its protocol and preset); exit code 1 when one fails.
fn apply_gate(given: &Option<Gate>, report: &sweep::SweepReport) -> Result<()> {
    let gate = match given {
        Some(g) => g.clone(),
        None => Gate::resolve(None, report.protocol, &report.sensor_preset)?,
    };
    let results = gate.check(report)?;
    let failed = itire::gate::failures(&results);
    eprintln!("gate {}: {} of {} passed", gate.source, results.len() - failed.len(), results.len());
    for f in &failed {
        eprintln!("- FAILED {f}");
    }
    if results.is_empty() {
        return Err(Error::usage(format!(
            "the gate {} sets no limit on any cell of this sweep",
            gate.source
        )));
    }
    if !failed.is_empty() {
        return Err(Error::Gate(format!(
            "{} of {} gates of {} failed",
            failed.len(),
            results.len(),
            gate.source
        )));
    }
    Ok(())
}

fn cmd_merge(a: &MergeArgs) -> Result<()> {
    let mut parts = Vec::new();
    let mut texts = Vec::new();
    for p in &a.parts {
        texts.push(itire::error::read_input(p)?);
    }
    if texts.first().is_some_and(|t| campaign::is_campaign_json(t)) {
        return merge_campaign(a, &texts);
    }
    if a.out.is_some() || a.markdown_into.is_some() {
        return Err(Error::usage("--out and --markdown-into of `merge` are for campaign parts"));
    }
    for (p, text) in a.parts.iter().zip(texts) {
        if campaign::is_campaign_json(&text) {
            return Err(itire::InputError::new(p, "a campaign part among sweep parts").into());
        }
        let part = sweep::parse_part(&text).map_err(|e| {
            itire::InputError::new(p, format!("not a sweep JSON part: {e}")).at_line(e.line())
        })?;
        parts.push((p.clone(), part));
    }
    let merged = sweep::merge(&parts)?;
    for w in &merged.warnings {
        eprintln!("warning: {w}");
    }
    let report = merged.report;
    if a.json {
        itire::outln!("{}", serde_json::to_string_pretty(&report).map_err(|e| Error::Other(e.to_string()))?)?;
    } else {
        itire::outln!("{}", sweep::to_markdown(&report))?;
    }
    match a.gate.as_deref() {
        Some(arg) => apply_gate(&gate_before(Some(arg))?, &report),
        None => Ok(()),
    }
}

fn merge_campaign(a: &MergeArgs, texts: &[String]) -> Result<()> {
    let mut parts = Vec::new();
    for (p, text) in a.parts.iter().zip(texts) {
        if !campaign::is_campaign_json(text) {
            return Err(itire::InputError::new(p, "a sweep part among campaign parts").into());
        }
        let part = campaign::parse_part(text).map_err(|e| {
            itire::InputError::new(p, format!("not a campaign JSON part: {e}")).at_line(e.line())
        })?;
        parts.push((p.clone(), part));
    }
    let merged = campaign::merge(&parts)?;
    for w in &merged.warnings {
        eprintln!("warning: {w}");
    }
    let gate = campaign_gate_before(a.gate.as_deref(), None)?;
    let markdown = markdown_before(a.markdown_into.as_ref())?;
    finish_campaign(&merged.report, a.json, a.out.as_deref(), markdown, gate.as_ref())
}

/// `--gate` of a campaign: a file, or (no value) the campaign file's `gate`.
fn campaign_gate_before(arg: Option<&str>, file: Option<&CampaignFile>) -> Result<Option<Gate>> {
    match arg {
        None => Ok(None),
        Some("") => match file.and_then(|f| f.gate.as_ref()) {
            Some(path) => Gate::load(path).map(Some),
            None => Err(Error::usage(
                "--gate without a file: the campaign file names no `gate` (give one with --gate FILE.toml)",
            )),
        },
        Some(path) => Gate::load(std::path::Path::new(path)).map(Some),
    }
}

/// The Markdown file `--markdown-into` names and its text, its regions checked.
fn markdown_before(path: Option<&PathBuf>) -> Result<Option<(PathBuf, String)>> {
    match path {
        Some(path) => {
            let doc = itire::error::read_input(path)?;
            itire::markdown::check_regions(path, &doc)?;
            Ok(Some((path.clone(), doc)))
        }
        None => Ok(None),
    }
}

fn cmd_campaign(a: &CampaignArgs) -> Result<()> {
    let file = CampaignFile::load(&a.file)?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(sweep::MAX_JOBS)));
    if !(1..=sweep::MAX_JOBS).contains(&jobs) {
        return Err(Error::usage(format!("--jobs {jobs}: expected 1 ..= {} parallel runs", sweep::MAX_JOBS)));
    }
    let gate = campaign_gate_before(a.gate.as_deref(), Some(&file))?;
    let markdown = markdown_before(a.markdown_into.as_ref())?;
    if let Some(dir) = &a.out {
        itire::error::create_dir_all(dir)?;
    }
    let spec = CampaignSpec {
        file,
        run_seed_base: a.seed,
        unit_seed_base: a.unit_seed,
        shard: a.shard.as_deref().map(parse_shard).transpose()?,
    };
    let started = std::time::Instant::now();
    let outcome = campaign::run(&spec, jobs, a.quiet)?;
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }
    if !a.quiet {
        let n = outcome.report.runs.len();
        eprintln!("{n} runs in {:.1} s on {jobs} threads", started.elapsed().as_secs_f64());
    }
    finish_campaign(&outcome.report, a.json, a.out.as_deref(), markdown, gate.as_ref())
}

/// Prints (and writes) a campaign's report, fills the Markdown regions, applies the gate.
fn finish_campaign(
    report: &campaign::CampaignReport,
    json: bool,
    out: Option<&std::path::Path>,
    markdown: Option<(PathBuf, String)>,
    gate: Option<&Gate>,
) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::Other(e.to_string()))?;
    if let Some(dir) = out {
        let written = campaign::write_outputs(dir, report, &text)?;
        eprintln!("wrote {} files into {}", written.len(), dir.display());
    }
    if let Some((path, doc)) = &markdown {
        let regions = campaign::markdown_regions(report);
        let filled = itire::markdown::fill_regions(path, doc, &regions)?;
        write_atomic(path, filled.as_bytes())?;
        let names = itire::markdown::region_names(doc);
        let written: Vec<&str> =
            regions.iter().map(|(n, _)| n.as_str()).filter(|n| names.iter().any(|m| m == n)).collect();
        eprintln!("wrote {} into {}", written.join(", "), path.display());
    }
    if json {
        itire::outln!("{text}")?;
    } else {
        itire::outln!("{}", campaign::to_markdown(report))?;
    }
    let Some(gate) = gate else { return Ok(()) };
    let results = campaign::check_gate(gate, report)?;
    let p = gate.percentile.map_or_else(|| "the worst draw".to_string(), |p| format!("P{p}"));
    let total: usize = results.iter().map(|(_, r)| r.len()).sum();
    let failed: Vec<String> = results
        .iter()
        .flat_map(|(road, r)| itire::gate::failures(r).into_iter().map(move |f| format!("road {road}: {f}")))
        .collect();
    eprintln!("gate {} on {p} of each cell: {} of {total} passed", gate.source, total - failed.len());
    for f in &failed {
        eprintln!("- FAILED {f}");
    }
    if total == 0 {
        return Err(Error::usage(format!(
            "the gate {} sets no limit on any cell of this campaign",
            gate.source
        )));
    }
    if !failed.is_empty() {
        return Err(Error::Gate(format!("{} of {total} gates of {} failed", failed.len(), gate.source)));
    }
    Ok(())
}

fn cmd_run(a: &RunArgs) -> Result<()> {
    let vehicle = a.vehicle.clone().unwrap_or_else(default_vehicle_path);
    let scenario =
        Scenario::load(&vehicle, &maneuver_path(&a.maneuver), a.speed_kmh, a.seed, a.sensor.as_deref())?
            .with_road_friction(a.route.friction, "--friction")?
            .with_road(a.route.road.as_deref(), "--road")?
            .with_controller(a.route.controller.as_deref(), a.route.source.as_deref(), "--controller")?
            .with_swd_amplitude(a.route.swd_amplitude, "--swd-amplitude")?
            .with_protocol(a.route.protocol)?;
    if scenario.car.estimator.is_none() {
        eprintln!(
            "warning: {} has no [estimator] section: the run has no estimates (`itire calibrate --in-place` makes one)",
            vehicle.display()
        );
    }
    use itire::record::rerun::{RerunOptions, Sink};
    let sink = match (&a.rrd, &a.connect, a.spawn) {
        (Some(p), _, _) => Some(Sink::File(p.clone())),
        (_, Some(url), _) => Some(Sink::Connect(url.clone())),
        (_, _, true) => Some(Sink::Spawn),
        _ => None,
    };
    let rr = sink.map(|sink| RerunOptions { sink, rate_hz: a.rrd_rate_hz, log_strain: a.log_strain });
    itire::record::run_with_recording(&scenario, a.out.as_deref(), rr.as_ref(), a.json, a.sensor_thread)
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Sweep(a) => cmd_sweep(a),
        Command::Merge(a) => cmd_merge(a),
        Command::Campaign(a) => cmd_campaign(a),
        Command::Run(a) => cmd_run(a),
        Command::Replay(a) => itire::replay::run_replay(a),
        Command::Score(a) => itire::replay::score::run_score(a),
        Command::Rig(a) => itire::calibrate::run_rig(a),
        Command::Calibrate(a) => itire::calibrate::run_calibrate(a),
        Command::Tire(args) => itire::tire::cli::run(args),
        Command::Fuzzy(cmd) => itire::estimator::cli::run(cmd),
        Command::Fmu(a) => itire::fmu::package::run(a),
        Command::Bench(a) => itire::bench::run(a),
    };
    if let Err(e) = result {
        if !e.is_closed_pipe() {
            eprintln!("error: {e}");
        }
        std::process::exit(e.exit_code());
    }
}
