//! `itire bench`: where the time goes. Every figure is a rate or a ratio
//! against a baseline measured in the same process: real time for the
//! simulations, the vehicle-only run for the cost of the in-the-loop parts.

use crate::cosim::{self, RunOptions};
use crate::error::{Error, Result};
use crate::estimator::cascade::Cascade;
use crate::scenario::{AXLE_DIRS, Scenario, default_vehicle_path, maneuver_path};
use crate::sweep::{self, SweepSpec};
use crate::types::Feature;
use crate::vehicle::{Controls, Vehicle, VehicleModel};
use crate::vehicle_file::VehicleFile;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Which benchmarks: all, vehicle, run, replay, sweep, tire, sensor, fuzzy, rerun, fmu (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "all")]
    pub only: Vec<String>,
    /// Repetitions of each timed run (the best is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Print the figures as one JSON object (keys below) on standard output; the text goes to
    /// standard error as progress. Keys include `loop_over_vehicle` (the DLC at 80 km/h in the
    /// loop against the vehicle alone; `loop_over_vehicle_pipelined` the same run with the sensor
    /// chains on a second thread, `itire run --sensor-thread`), `startup_s` (loading vehicle, tires, sensor and
    /// estimator), `dlc80_loop_s` (that run's in-bench wall time), `process_over_loop` (a whole
    /// `itire run dlc --speed-kmh 80` process against it), `fuzzy_over_fuzzylite` (where the
    /// `fuzzylite` command is installed) and `estimator_load_s`.
    #[arg(long)]
    pub json: bool,
    /// The benchmark guard: after the figures, compare each ratio with its target (docs/speed.md:
    /// `loop_over_vehicle` ≤ 1.5, `startup_share` ≤ 0.05, `process_over_loop` ≤ 1.2,
    /// `fuzzy_over_fuzzylite` ≥ 100) and exit with code 1 when one is missed. A target whose figure
    /// this run did not measure (`--only`, no `fuzzylite` installed) is reported as not measured.
    #[arg(long)]
    pub check: bool,
}

/// A speed target, as a ratio measured in one bench run.
pub struct Target {
    pub key: &'static str,
    /// True: the figure must be at most `limit`; false: at least.
    pub at_most: bool,
    pub limit: f64,
}

/// The targets `--check` holds the figures to.
pub const TARGETS: [Target; 4] = [
    Target { key: "loop_over_vehicle", at_most: true, limit: 1.5 },
    Target { key: "startup_share", at_most: true, limit: 0.05 },
    Target { key: "process_over_loop", at_most: true, limit: 1.2 },
    Target { key: "fuzzy_over_fuzzylite", at_most: false, limit: 100.0 },
];

/// One line per target (met, missed, or not measured) and whether every
/// measured target was met.
pub fn check_targets(figures: &serde_json::Map<String, serde_json::Value>) -> (Vec<String>, bool) {
    let mut all_met = true;
    let lines = TARGETS
        .iter()
        .map(|t| {
            let (op, bound) = if t.at_most { ("≤", "at most") } else { ("≥", "at least") };
            match figures.get(t.key).and_then(serde_json::Value::as_f64) {
                None => format!("{}: not measured in this run (target {op} {})", t.key, t.limit),
                Some(v) => {
                    let met = if t.at_most { v <= t.limit } else { v >= t.limit };
                    all_met &= met;
                    let verdict = if met { "met" } else { "MISSED" };
                    format!("{}: {v:.3}, target {bound} {}: {verdict}", t.key, t.limit)
                }
            }
        })
        .collect();
    (lines, all_met)
}

/// The bench's output: text lines, and the figures a script reads (`--json`).
struct Report {
    json: bool,
    figures: serde_json::Map<String, serde_json::Value>,
}

impl Report {
    fn line(&self, text: String) -> Result<()> {
        if self.json {
            eprintln!("{text}");
            Ok(())
        } else {
            crate::outln!("{text}")
        }
    }

    fn figure(&mut self, key: &str, value: f64) {
        self.figures.insert(key.to_string(), serde_json::json!(value));
    }
}

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..n.max(1) {
        let t0 = Instant::now();
        let out = f();
        best = best.min(t0.elapsed().as_secs_f64());
        last = Some(out);
    }
    (best, last.expect("at least one run"))
}

/// CPU time this thread has run [s] (Linux `schedstat`), if known: on a
/// machine shared with other work, wall time counts the waits too.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// The least CPU time [s] of `n` calls (NaN where unknown), and the last
/// result.
fn best_cpu_of<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..n.max(1) {
        let c0 = thread_cpu_s();
        let out = f();
        best = best.min(match (c0, thread_cpu_s()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        });
        last = Some(out);
    }
    (best, last.expect("at least one run"))
}

/// CPU time [s] (user + system) of this process, every thread, those that
/// ended included (Linux `/proc/self/stat`, in clock ticks of 10 ms), if known.
fn process_cpu_s() -> Option<f64> {
    // utime and stime are the 14th and 15th fields of the line.
    proc_self_stat_seconds(14)
}

/// The sum of fields `field` and `field + 1` (1-based, as `proc(5)` numbers
/// them) of `/proc/self/stat`, clock ticks of 10 ms, in seconds.
fn proc_self_stat_seconds(field: usize) -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (which may hold spaces) in
    // parentheses, the 3rd field on.
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 =
        fields.get(field - 3)?.parse::<f64>().ok()? + fields.get(field - 2)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// The least process CPU time [s] of `n` calls (None where unknown), and the last result.
fn best_of_process_cpu<T>(n: usize, mut f: impl FnMut() -> T) -> (Option<f64>, T) {
    let mut best: Option<f64> = None;
    let mut last = None;
    for _ in 0..n.max(1) {
        let c0 = process_cpu_s();
        let out = f();
        if let (Some(a), Some(b)) = (c0, process_cpu_s()) {
            best = Some(best.map_or(b - a, |x: f64| x.min(b - a)));
        }
        last = Some(out);
    }
    (best, last.expect("at least one run"))
}

/// Peak resident memory of this process [MiB] (Linux), if known.
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// 10 s of driving the car alone (no sensors) at the default 1 ms step: a
/// 0.5 Hz steering sine at 80 km/h. Returns the wall time \[s].
pub fn vehicle_10s(model: &VehicleModel) -> Result<f64> {
    vehicle_10s_clock(model, true)
}

/// [`vehicle_10s`] on the wall clock (`wall`) or this thread's CPU time.
fn vehicle_10s_clock(model: &VehicleModel, wall: bool) -> Result<f64> {
    let drive = || {
        let mut car = Vehicle::new(model.clone(), 1e-3);
        car.reset(0.0, 0.0, 0.0, 80.0 / 3.6);
        for i in 0..10_000 {
            let t = i as f64 * 1e-3;
            let sw = 0.3 * (std::f64::consts::TAU * 0.5 * t).sin();
            if let Err(e) = car.step(Controls { steer_sw: sw, throttle: 0.1, brake: 0.0 }) {
                return Some(e);
            }
        }
        None
    };
    let (t, failed) = if wall { best_of(3, drive) } else { best_cpu_of(3, drive) };
    match failed {
        Some(e) => Err(e),
        None => Ok(t),
    }
}

/// CPU time [s] (user + system, every thread) of this process's children
/// that have been waited for (Linux `/proc/self/stat`, in clock ticks of
/// 10 ms), if known.
fn children_cpu_s() -> Option<f64> {
    // cutime and cstime are the 16th and 17th fields of the line.
    proc_self_stat_seconds(16)
}

/// The benchmarks `--only` can name.
const BENCHMARKS: [&str; 11] =
    ["all", "vehicle", "run", "replay", "sweep", "tire", "sensor", "fuzzy", "control", "rerun", "fmu"];

pub fn run(a: &BenchArgs) -> Result<()> {
    if let Some(o) = a.only.iter().find(|o| !BENCHMARKS.contains(&o.as_str())) {
        return Err(Error::usage(format!("--only `{o}`: expected one of {}", BENCHMARKS.join(", "))));
    }
    if a.repeat == 0 {
        return Err(Error::usage("--repeat 0: expected at least 1 repetition"));
    }
    let want = |k: &str| a.only.iter().any(|o| o == "all" || o == k);
    let mut rep = Report { json: a.json, figures: serde_json::Map::new() };
    // Start-up as a run pays it, first in the process (the estimator's
    // blocks are cached per process after their first load).
    let t0 = Instant::now();
    let dlc80 = Scenario::load(&default_vehicle_path(), &maneuver_path("dlc"), Some(80.0), 1, None)?;
    let startup = t0.elapsed().as_secs_f64();
    rep.figure("startup_s", startup);
    // The same load again: the estimator's blocks now come from the
    // process's cache, so this is start-up without them (vehicle, tires,
    // maneuver, sensor configuration, the trends' file check).
    let t1 = Instant::now();
    let again = Scenario::load(&default_vehicle_path(), &maneuver_path("dlc"), Some(80.0), 1, None)?;
    let startup_cached = t1.elapsed().as_secs_f64();
    drop(again);
    rep.figure("startup_cached_s", startup_cached);
    rep.line(format!(
        "# itire bench ({} logical cores)\n",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    ))?;
    let mut vehicle_rtf = None;
    // The vehicle's CPU time for its 10 s [s], for the load-robust ratios.
    let mut vehicle_cpu: Option<f64> = None;
    if want("vehicle") || want("run") {
        let model = VehicleFile::load(&default_vehicle_path())?.vehicle;
        let t = vehicle_10s(&model)?;
        vehicle_rtf = Some(10.0 / t);
        rep.figure("vehicle_rtf", 10.0 / t);
        vehicle_cpu = Some(vehicle_10s_clock(&model, false)?);
        rep.line(format!(
            "vehicle alone, 10 s of driving at 1 ms: {:.1} ms wall, {:.0}× real time",
            t * 1e3,
            10.0 / t
        ))?;
        // rapier's fixed cost per step: a ceiling on any run at this step.
        let (physics, _) = best_of(3, || crate::vehicle::bench_chassis_steps(&model, 10_000));
        rep.line(format!(
            "  of which the rapier step of the chassis: {:.2} µs per step ({:.0} % of the vehicle; alone {:.0}× real time)",
            physics * 1e6 / 10_000.0,
            100.0 * physics / t,
            10.0 / physics
        ))?;
    }
    if want("tire") {
        rep.line(format!(
            "Magic Formula combined-slip evaluation: {:.0} ns",
            crate::tire::mf::bench_eval(200_000)
        ))?;
    }
    if want("sensor") {
        let (samples, passages) = crate::sensor::bench_throughput(10.0);
        rep.line(format!(
            "sensor chain (1 tire, 3 gauges, 20 kHz, 80 km/h): {:.1} M gauge samples/s, {:.0} passages/s \
             ({:.0}× real time for 4 tires)",
            samples / 1e6,
            passages,
            samples / 240_000.0
        ))?;
    }
    if want("fuzzy") {
        let estimator = VehicleFile::load(&default_vehicle_path())?.vehicle.base_dir.join("f3/estimator");
        // What a run pays at start-up for the estimator: both axles' manifests
        // and blocks read, parsed and compiled.
        let (load, bytes) = best_of(a.repeat, || -> Result<u64> {
            let mut bytes = 0;
            for axle in AXLE_DIRS {
                let dir = estimator.join(axle);
                let c = Cascade::load(&dir)?;
                for b in c.manifest.blocks.iter() {
                    bytes += std::fs::metadata(dir.join(&b.file)).map_or(0, |m| m.len());
                }
            }
            Ok(bytes)
        });
        rep.line(format!(
            "loading the vehicle's estimator (front and rear, {:.1} MB of blocks): {:.1} ms",
            bytes? as f64 / 1e6,
            load * 1e3
        ))?;
        rep.figure("estimator_load_s", load);
        let dir = estimator.join(AXLE_DIRS[0]);
        let cascade = Cascade::load(&dir)?;
        let mut scratch = cascade.scratches();
        let mut x = [0.0; Feature::COUNT];
        let n = 20_000;
        let (t, _) = best_of(a.repeat, || {
            let mut acc = 0.0;
            for k in 0..n {
                // Sweep the features across their calibrated ranges.
                let u = (k as f64 + 0.5) / n as f64;
                for (i, v) in x.iter_mut().enumerate() {
                    *v = 100.0 * (u * (i as f64 + 1.0)).sin() + 400.0 * i as f64;
                }
                acc += cascade.evaluate(&x, &mut scratch).0[0];
            }
            std::hint::black_box(acc)
        });
        rep.line(format!(
            "full cascade ({} blocks): {:.2} µs per estimate",
            cascade.manifest.blocks.len(),
            t / n as f64 * 1e6
        ))?;
        let mut largest: Option<(crate::estimator::fuzzy::Engine, f64)> = None;
        for (b, bm) in cascade.manifest.blocks.iter().enumerate() {
            let engine = crate::estimator::fuzzy::load(&dir.join(&bm.file))?;
            let rows = crate::estimator::fuzzy::random_rows(&engine, 5000, 7 + b as u64);
            let ns = crate::estimator::fuzzy::bench_block(&engine, &rows, a.repeat);
            let rules = engine.def().rules.len();
            rep.line(format!(
                "  block {} ({} rules): {:.0} ns per inference",
                bm.file.trim_end_matches(".fis"),
                rules,
                ns
            ))?;
            if largest.as_ref().is_none_or(|(e, _)| e.def().rules.len() < rules) {
                largest = Some((engine, ns));
            }
        }
        if let Some((engine, ns)) = largest
            && let Some(fl_ns) = fuzzylite_ns(&engine)?
        {
            rep.line(format!(
                "  the largest block ({} rules) in the `fuzzylite` CLI at its defaults: {:.0} ns per inference, \
                 itire {:.0}× faster",
                engine.def().rules.len(),
                fl_ns,
                fl_ns / ns
            ))?;
            rep.figure("fuzzy_over_fuzzylite", fl_ns / ns);
        }
    }
    if want("run") {
        rep.line(
            "\none scenario in the loop (4 tires × 3 gauges at 20 kHz, estimator on every passage):".into(),
        )?;
        for m in ["dlc", "lc", "swd"] {
            let s = Scenario::load(&default_vehicle_path(), &maneuver_path(m), Some(80.0), 1, None)?;
            // The SWD's SIS (vehicle only, both directions) characterizes the
            // vehicle; timed apart so the run's own factor is comparable.
            let sis = if m == "swd" {
                let (t_sis, amplitude) = best_of(a.repeat, || cosim::sis_amplitude(&s));
                Some((t_sis, amplitude?))
            } else {
                None
            };
            let options = || RunOptions { sis_amplitude: sis.map(|(_, a)| a), ..Default::default() };
            let (t, r) = best_of(a.repeat, || cosim::run(&s, options()));
            let r = r?;
            let duration = r.summary.duration_s;
            let rtf = duration / t;
            let ratio = vehicle_rtf.map(|v| v / rtf).unwrap_or(f64::NAN);
            rep.figure(&format!("{m}80_loop_s"), t);
            rep.figure(&format!("{m}80_rtf"), rtf);
            if m == "dlc" {
                rep.figure("loop_over_vehicle", ratio);
                rep.figure("startup_share", startup / (startup + t));
                // The same ratios on CPU time: what a busy machine's waits for
                // a core do not inflate (the wall-clock figures are the targets).
                let (loop_cpu, _) = best_cpu_of(a.repeat, || cosim::run(&s, options()).map(|_| ()));
                rep.figure("dlc80_loop_cpu_s", loop_cpu);
                if let Some(v) = vehicle_cpu {
                    rep.figure("loop_over_vehicle_cpu", (loop_cpu / duration) / (v / 10.0));
                }
                // The same run with the sensor chains on a second thread
                // (`RunOptions::pipeline`): wall time, and the CPU time of
                // both threads (the process's, in 10 ms ticks).
                let pipelined = || cosim::run(&s, RunOptions { pipeline: true, ..options() }).map(|_| ());
                let (tp, rp) = best_of(a.repeat, pipelined);
                rp?;
                let (cpu_p, rp) = best_of_process_cpu(a.repeat, pipelined);
                rp?;
                rep.figure("dlc80_pipelined_loop_s", tp);
                rep.figure(
                    "loop_over_vehicle_pipelined",
                    vehicle_rtf.map_or(f64::NAN, |v| v / (duration / tp)),
                );
                if let (Some(cpu_p), Some(v)) = (cpu_p, vehicle_cpu) {
                    rep.figure("dlc80_pipelined_loop_cpu_s", cpu_p);
                    rep.figure("loop_over_vehicle_pipelined_cpu", (cpu_p / duration) / (v / 10.0));
                }
                rep.line(format!(
                    "  dlc 80 km/h with the sensor chains on a second thread: {:.0} ms wall ({:.2}× the vehicle \
                     alone), {} ms of CPU in both threads",
                    tp * 1e3,
                    vehicle_rtf.map_or(f64::NAN, |v| v / (duration / tp)),
                    cpu_p.map_or("–".to_string(), |c| format!("{:.0}", c * 1e3))
                ))?;
                if let Some((process, process_cpu)) = time_process_dlc80()? {
                    rep.figure("process_dlc80_s", process);
                    rep.figure("process_over_loop", process / t);
                    if let Some(cpu) = process_cpu {
                        rep.figure("process_dlc80_cpu_s", cpu);
                        rep.figure("process_over_loop_cpu", cpu / loop_cpu);
                    }
                    rep.line(format!(
                        "    the whole `itire run dlc --speed-kmh 80` process: {:.0} ms ({:.2}× the loop); start-up \
                         (vehicle, tires, sensor, estimator) {:.0} ms, {:.1} % of start-up and loop, of which \
                         {:.1} ms without the estimator's blocks; on CPU time the process {} ms (every thread), the \
                         loop {:.0} ms",
                        process * 1e3,
                        process / t,
                        startup * 1e3,
                        100.0 * startup / (startup + t),
                        startup_cached * 1e3,
                        process_cpu.map_or("–".to_string(), |c| format!("{:.0}", c * 1e3)),
                        loop_cpu * 1e3
                    ))?;
                }
            }
            rep.line(format!(
                "  {m} 80 km/h: {duration:.2} s simulated in {:.0} ms → {rtf:.0}× real time ({ratio:.1}× the vehicle alone)",
                t * 1e3
            ))?;
            if let Some((t_sis, _)) = sis {
                rep.line(format!(
                    "    before it, once per vehicle: the SIS that sets its amplitude (vehicle only, both directions) {:.0} ms",
                    t_sis * 1e3
                ))?;
            }
            // Where a simulated second goes, timed inside one more run.
            let timed = cosim::run(&s, RunOptions { time_phases: true, ..options() })?;
            if let Some(p) = timed.phase_times {
                let ms = |x: f64| x / duration * 1e3;
                let total = p.maneuver + p.control + p.vehicle + p.sensors + p.estimator + p.rest;
                if m == "dlc" {
                    // Floors of loop_over_vehicle: the loop without its sensor
                    // chains, and without sensor chains and estimator, from the
                    // run's own phase shares.
                    let no_sensors = ratio * (1.0 - p.sensors / total);
                    let no_node = ratio * (1.0 - (p.sensors + p.estimator) / total);
                    rep.figure("sensors_share", p.sensors / total);
                    rep.figure("estimator_share", p.estimator / total);
                    rep.figure("loop_over_vehicle_without_sensors", no_sensors);
                    rep.figure("loop_over_vehicle_without_sensors_estimator", no_node);
                    rep.line(format!(
                        "    floors of the {ratio:.2}× the vehicle alone, from these shares: without the sensor chains \
                         {no_sensors:.2}×, without sensor chains and estimator {no_node:.2}×"
                    ))?;
                }
                rep.line(format!(
                    "    per simulated second, timed inside the run: {:.1} ms = vehicle {:.1} + sensor chains {:.1} \
                     + estimator {:.2} + maneuver {:.2} + scoring and the rest {:.2} (300× leaves 3.3 ms)",
                    ms(total),
                    ms(p.vehicle),
                    ms(p.sensors),
                    ms(p.estimator),
                    ms(p.maneuver),
                    ms(p.rest)
                ))?;
            }
        }
    }
    if want("replay") {
        bench_replay(&rep, a.repeat)?;
    }
    if want("sweep") {
        let spec = SweepSpec::new(&["dlc", "lc", "swd"], &[30.0, 50.0, 80.0]);
        let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
        let (t, r) = best_of(a.repeat, || sweep::run(&spec, jobs, false));
        let r = r?;
        let simulated: f64 = r.report.runs.iter().filter_map(|x| x.summary["duration_s"].as_f64()).sum();
        rep.line(format!(
            "\ndefault sweep (9 runs, {simulated:.0} s simulated) on {jobs} threads: {t:.2} s wall ({:.0}× real time)",
            simulated / t
        ))?;
    }
    if want("control") {
        bench_control(&mut rep, a.repeat)?;
    }
    if want("rerun") {
        rep.line(format!("\n{}", crate::record::rerun::bench_rerun()))?;
    }
    if want("fmu") {
        rep.line(format!("\n{}", crate::fmu::bench(a.repeat)?))?;
    }
    if let Some(m) = peak_rss_mib() {
        rep.line(format!("\npeak resident memory of this process: {m:.0} MiB"))?;
        rep.figure("peak_rss_mib", m);
    }
    drop(dlc80);
    if rep.json {
        let text = serde_json::to_string_pretty(&rep.figures).map_err(|e| Error::Other(e.to_string()))?;
        crate::outln!("{text}")?;
    }
    if a.check {
        let (lines, all_met) = check_targets(&rep.figures);
        // The verdict goes where the text goes (standard error with --json).
        rep.line(format!("\nspeed targets:\n  {}", lines.join("\n  ")))?;
        if !all_met {
            let missed: Vec<&str> =
                lines.iter().filter(|l| l.ends_with("MISSED")).map(String::as_str).collect();
            return Err(Error::Gate(format!("bench targets missed: {}", missed.join("; "))));
        }
    }
    Ok(())
}

/// The controller's cost: braking-split with the estimate-fed yaw control
/// (it runs the ABS inside) against the same run without a controller, both
/// on one thread, per simulated second (the two cars stop at different
/// times); the excess over 1 is what the controller slot costs
/// (conventional sensors, the controller, its record). Its phase share is
/// read from a timed run.
fn bench_control(rep: &mut Report, repeat: usize) -> Result<()> {
    let base = Scenario::load(&default_vehicle_path(), &maneuver_path("braking-split"), None, 1, None)?;
    let mut controlled = base.clone();
    controlled.controller = Some(crate::control::ControllerSpec {
        kind: crate::control::ControllerKind::Yaw,
        source: crate::control::Source::Estimate,
    });
    let (t_none, r0) = best_cpu_of(repeat.max(3), || cosim::run(&base, RunOptions::default()));
    let (t_ctl, r1) = best_cpu_of(repeat.max(3), || cosim::run(&controlled, RunOptions::default()));
    let (r0, r1) = (r0?, r1?);
    let timed = cosim::run(&controlled, RunOptions { time_phases: true, ..Default::default() })?;
    let share = timed.phase_times.map_or(f64::NAN, |p| {
        p.control / (p.maneuver + p.control + p.vehicle + p.sensors + p.estimator + p.rest)
    });
    let per_s0 = t_none / r0.summary.duration_s;
    let per_s1 = t_ctl / r1.summary.duration_s;
    let ratio = per_s1 / per_s0;
    rep.line(format!(
        "\ncontroller slot (braking-split, yaw/estimate over none, CPU per simulated second): {ratio:.3}x \
         ({:.1} ms/s against {:.1} ms/s); the control phase's share of the timed run {:.2} %",
        per_s1 * 1e3,
        per_s0 * 1e3,
        100.0 * share
    ))?;
    rep.figure("control_over_none", ratio);
    rep.figure("control_phase_share", share);
    Ok(())
}

/// ns per inference of `engine` in `fuzzylite benchmark` (the Debian CLI at
/// its defaults: the block exported to .fll as it is, a Takagi–Sugeno
/// weighted average), on 500 uniform random rows; None without fuzzylite.
fn fuzzylite_ns(engine: &crate::estimator::fuzzy::Engine) -> Result<Option<f64>> {
    use std::process::Command;
    if Command::new("fuzzylite").arg("--help").output().is_err() {
        return Ok(None);
    }
    let dir = std::env::temp_dir().join(format!("itire-bench-fuzzylite-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| Error::Other(format!("{}: {e}", dir.display())))?;
    let result = (|| -> Result<Option<f64>> {
        crate::estimator::fuzzy::save(&dir.join("block.fll"), engine.def(), 100)?;
        let rows = crate::estimator::fuzzy::random_rows(engine, 500, 11);
        let inputs = crate::estimator::fuzzy::fld::to_string(None, &rows);
        std::fs::write(dir.join("inputs.txt"), inputs).map_err(|e| Error::Other(e.to_string()))?;
        let run = |args: &[&str]| {
            Command::new("fuzzylite")
                .current_dir(&dir)
                .args(args)
                .output()
                .map_err(|e| Error::Other(e.to_string()))
        };
        let made =
            run(&["-i", "block.fll", "-of", "fld", "-d", "inputs.txt", "-o", "block.fld", "-decimals", "9"])?;
        if !made.status.success() {
            return Ok(None);
        }
        let out = run(&["benchmark", "block.fll", "block.fld", "3"])?;
        let text = String::from_utf8_lossy(&out.stdout);
        // TSV: a header line, then the values; mean(t) [ns] is one pass over every row.
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        let [.., header, values] = lines.as_slice() else { return Ok(None) };
        let header: Vec<&str> = header.split('\t').collect();
        let values: Vec<&str> = values.split('\t').collect();
        let col =
            |name: &str| -> Option<f64> { values.get(header.iter().position(|h| *h == name)?)?.parse().ok() };
        Ok(col("mean(t)").zip(col("evaluations")).map(|(mean, evals)| mean / evals))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// Wall time of a whole `itire run dlc --speed-kmh 80 --json` process (this
/// executable), the best of three, and its CPU time (every thread, the best
/// of three; None where unknown); None when this is not the `itire` binary.
fn time_process_dlc80() -> Result<Option<(f64, Option<f64>)>> {
    let exe = std::env::current_exe().map_err(|e| Error::Other(format!("cannot find this program: {e}")))?;
    if exe.file_stem().and_then(|s| s.to_str()) != Some("itire") {
        return Ok(None);
    }
    let mut best = f64::INFINITY;
    let mut best_cpu: Option<f64> = None;
    for _ in 0..3 {
        let c0 = children_cpu_s();
        let t0 = Instant::now();
        let status = std::process::Command::new(&exe)
            .args(["run", "dlc", "--speed-kmh", "80", "--json"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .map_err(|e| Error::Other(format!("cannot run {}: {e}", exe.display())))?;
        if !status.success() {
            return Err(Error::Other(format!("`{} run dlc --speed-kmh 80` failed: {status}", exe.display())));
        }
        best = best.min(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, children_cpu_s()) {
            best_cpu = Some(best_cpu.map_or(b - a, |c| c.min(b - a)));
        }
    }
    Ok(Some((best, best_cpu)))
}

/// `itire replay` of a run's own `timeseries.csv` against the same run in
/// the loop minus its vehicle (and maneuver): the replay does the four
/// intelligent tires, estimators and scoring without the car, plus reading
/// and parsing the file.
fn bench_replay(rep: &Report, repeat: usize) -> Result<()> {
    use crate::replay::{ReplayOptions, columns::ColumnMap, read_series, replay};
    let s = Scenario::load(&default_vehicle_path(), &maneuver_path("dlc"), Some(80.0), 1, None)?;
    let dir = std::env::temp_dir().join(format!("itire-bench-replay-{}", std::process::id()));
    let mut recorder = crate::record::csv::CsvRecorder::create(&dir)?;
    cosim::run(&s, RunOptions { observer: Some(&mut recorder), ..Default::default() })?;
    recorder.commit()?;
    let file = dir.join("timeseries.csv");
    let setup = crate::scenario::CarSetup::load(&default_vehicle_path(), None, 1)?;
    let map = ColumnMap::load_named(ColumnMap::DEFAULT)?;
    let series = read_series(&setup, &file, &map)?;
    let duration = series.duration();
    // The run's share of its vehicle (and maneuver), from its phase times.
    let timed = cosim::run(&s, RunOptions { time_phases: true, ..Default::default() })?;
    let p = timed.phase_times.unwrap_or_default();
    let total = p.maneuver + p.control + p.vehicle + p.sensors + p.estimator + p.rest;
    let (vehicle, maneuver) = (p.vehicle / total, p.maneuver / total);
    rep.line(format!(
        "\nreplay of dlc 80 km/h's timeseries.csv ({duration:.2} s, 1 kHz, 4 wheels, {} rows) against the same run \
         in the loop, per simulated second (its vehicle {:.0} % and maneuver {:.0} % of the loop):",
        series.rows,
        vehicle * 100.0,
        maneuver * 100.0
    ))?;
    let ms = |x: f64| x / duration * 1e3;
    for (clock, wall) in [("wall", true), ("CPU", false)] {
        let time = |f: &mut dyn FnMut() -> Result<()>| -> Result<f64> {
            let (t, r) = if wall { best_of(repeat, &mut *f) } else { best_cpu_of(repeat, &mut *f) };
            r.map(|()| t)
        };
        let t_run = time(&mut || cosim::run(&s, RunOptions::default()).map(|_| ()))?;
        let t_read = time(&mut || read_series(&setup, &file, &map).map(|_| ()))?;
        let t_replay = time(&mut || replay(&setup, &series, ReplayOptions::default()).map(|_| ()))?;
        let without_vehicle = t_run * (1.0 - vehicle);
        rep.line(format!(
            "  {clock}: replay {:.1} ms = read and parse {:.1} + tires, estimators, scoring {:.1}; the run {:.1}, \
             minus its vehicle {:.1}, minus vehicle and maneuver {:.1}: the replay takes {:.2}× the run without \
             its vehicle ({:.2}× without the file's parse)",
            ms(t_read + t_replay),
            ms(t_read),
            ms(t_replay),
            ms(t_run),
            ms(without_vehicle),
            ms(t_run * (1.0 - vehicle - maneuver)),
            (t_read + t_replay) / without_vehicle,
            t_replay / without_vehicle
        ))?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figures(pairs: &[(&str, f64)]) -> serde_json::Map<String, serde_json::Value> {
        pairs.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect()
    }

    #[test]
    fn check_holds_each_ratio_to_its_target() {
        let met = figures(&[
            ("loop_over_vehicle", 1.5),
            ("startup_share", 0.04),
            ("process_over_loop", 1.1),
            ("fuzzy_over_fuzzylite", 100.0),
        ]);
        let (lines, ok) = check_targets(&met);
        assert!(ok, "{lines:?}");
        assert_eq!(lines.len(), TARGETS.len());
        for (key, v) in [
            ("loop_over_vehicle", 1.51),
            ("startup_share", 0.2),
            ("process_over_loop", 1.3),
            ("fuzzy_over_fuzzylite", 99.0),
        ] {
            let mut f = met.clone();
            f.insert(key.into(), serde_json::json!(v));
            let (lines, ok) = check_targets(&f);
            assert!(!ok, "{key} = {v} passed");
            let missed: Vec<_> = lines.iter().filter(|l| l.ends_with("MISSED")).collect();
            assert_eq!(missed.len(), 1, "{lines:?}");
            assert!(missed[0].starts_with(key), "{missed:?}");
        }
    }

    #[test]
    fn check_skips_what_was_not_measured() {
        let (lines, ok) = check_targets(&figures(&[("loop_over_vehicle", 1.2)]));
        assert!(ok);
        assert_eq!(lines.iter().filter(|l| l.contains("not measured")).count(), TARGETS.len() - 1);
    }
}
