//! Recorders: CSV time series of a run, and the run summary printout.

pub mod csv;
/// The Rerun recorder (cargo feature `rerun`, on by default: ~450 crates).
#[cfg(feature = "rerun")]
pub mod rerun;
/// A build without the `rerun` feature: recording requests are refused.
#[cfg(not(feature = "rerun"))]
#[path = "rerun_off.rs"]
pub mod rerun;

use crate::cosim::{self, RunOptions, RunSummary};
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Where a Rerun recording goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Sink {
    /// A headless `.rrd` file.
    File(PathBuf),
    /// A running viewer (gRPC URL, e.g. [`DEFAULT_CONNECT_URL`]).
    Connect(String),
    /// A viewer started from PATH (needs a display).
    Spawn,
}

/// The Rerun viewer's own default gRPC address.
#[cfg(feature = "rerun")]
pub const DEFAULT_CONNECT_URL: &str = ::rerun::DEFAULT_CONNECT_URL;
/// The Rerun viewer's own default gRPC address (the SDK's value).
#[cfg(not(feature = "rerun"))]
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

#[derive(Debug, Clone)]
pub struct RerunOptions {
    pub sink: Sink,
    /// Rate of the 3D view (car pose, wheels, force arrows, trajectory) \[Hz].
    pub rate_hz: f64,
    /// Also record the raw gauge signals at the sensor's full rate (heavy).
    pub log_strain: bool,
}

impl RerunOptions {
    pub const DEFAULT_RATE_HZ: f64 = 100.0;

    pub fn file(path: impl Into<PathBuf>) -> Self {
        RerunOptions { sink: Sink::File(path.into()), rate_hz: Self::DEFAULT_RATE_HZ, log_strain: false }
    }
}

/// File name of one sweep run's recording, e.g. `dlc_80kmh.rrd`.
pub fn sweep_file_name(maneuver: &str, speed_kmh: f64) -> String {
    let safe: String =
        maneuver.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    format!("{safe}_{}kmh.rrd", crate::types::speed_key(speed_kmh))
}

/// Joins a sweep recording path.
pub fn sweep_file(dir: &Path, maneuver: &str, speed_kmh: f64) -> PathBuf {
    dir.join(sweep_file_name(maneuver, speed_kmh))
}

/// A progress bar that stays hidden unless the work lasts longer than a second.
pub struct DelayedBar {
    pub bar: indicatif::ProgressBar,
    started: Instant,
    shown: std::cell::Cell<bool>,
}

impl DelayedBar {
    pub fn new(len: u64, template: &str) -> DelayedBar {
        let bar =
            indicatif::ProgressBar::with_draw_target(Some(len), indicatif::ProgressDrawTarget::hidden());
        bar.set_style(
            indicatif::ProgressStyle::with_template(template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        DelayedBar { bar, started: Instant::now(), shown: std::cell::Cell::new(false) }
    }
    pub fn tick(&self) {
        if !self.shown.get() && self.started.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            self.shown.set(true);
        }
    }
}

/// Hands every hook to several observers (CSV and Rerun in one run).
pub struct Fanout<'a>(pub Vec<&'a mut dyn cosim::StepObserver>);

impl cosim::StepObserver for Fanout<'_> {
    fn begin(&mut self, info: &cosim::RunInfo<'_>) {
        self.0.iter_mut().for_each(|o| o.begin(info));
    }
    fn initial(&mut self, car: &crate::vehicle::CarState, tires: &[crate::types::TireState; 4]) {
        self.0.iter_mut().for_each(|o| o.initial(car, tires));
    }
    fn wants_signals(&self) -> bool {
        self.0.iter().any(|o| o.wants_signals())
    }
    fn signals(&mut self, wheel: crate::types::Wheel, samples: Vec<(f64, Vec<f64>)>) {
        // Only the observers that asked get them (they are moved, not copied, to the last).
        let mut wanting: Vec<_> = self.0.iter_mut().filter(|o| o.wants_signals()).collect();
        if let Some(last) = wanting.pop() {
            for o in wanting {
                o.signals(wheel, samples.clone());
            }
            last.signals(wheel, samples);
        }
    }
    fn step(&mut self, step: cosim::StepView<'_>) {
        self.0.iter_mut().for_each(|o| o.step(step));
    }
    fn features(&mut self, f: &crate::types::Features) {
        self.0.iter_mut().for_each(|o| o.features(f));
    }
    fn control(&mut self, r: &crate::control::ControlRecord) {
        self.0.iter_mut().for_each(|o| o.control(r));
    }
    fn estimate(
        &mut self,
        e: &crate::types::Estimate,
        released: f64,
        truth: Option<&crate::types::TireState>,
    ) {
        self.0.iter_mut().for_each(|o| o.estimate(e, released, truth));
    }
    fn finish(&mut self, summary: &RunSummary) -> Result<()> {
        // Every observer gets to finish; the first error is reported.
        let mut first = Ok(());
        for o in self.0.iter_mut() {
            let r = o.finish(summary);
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
    fn abort(&mut self, error: &Error) {
        self.0.iter_mut().for_each(|o| o.abort(error));
    }
}

/// `itire run`: one scenario, optional CSV output, summary on stdout.
pub fn run_with_outputs(s: &Scenario, out: Option<&Path>, json: bool) -> Result<()> {
    run_with_recording(s, out, None, json, false)
}

/// `itire run` with an optional Rerun recording (file, live viewer, spawned viewer);
/// `sensor_thread`: [`RunOptions::pipeline`].
pub fn run_with_recording(
    s: &Scenario,
    out: Option<&Path>,
    rerun_opts: Option<&self::rerun::RerunOptions>,
    json: bool,
    sensor_thread: bool,
) -> Result<()> {
    // The recorder first: a bad --rrd/--spawn/--connect fails before any work.
    let mut rr = match rerun_opts {
        Some(o) => Some(self::rerun::RerunRecorder::create(o)?),
        None => None,
    };
    let mut writer = match out {
        Some(dir) => Some(csv::CsvRecorder::create(dir)?),
        None => None,
    };
    let mut observers: Vec<&mut dyn cosim::StepObserver> = Vec::new();
    if let Some(w) = writer.as_mut() {
        observers.push(w);
    }
    if let Some(r) = rr.as_mut() {
        observers.push(r);
    }
    let mut fan = Fanout(observers);
    let bar = DelayedBar::new(0, "{spinner} sim time {pos:>4} × 0.1 s  {elapsed}");
    let options = RunOptions {
        observer: if fan.0.is_empty() { None } else { Some(&mut fan as &mut dyn cosim::StepObserver) },
        progress: Some(&bar.bar),
        progress_tick: Some(&|| bar.tick()),
        pipeline: sensor_thread,
        ..Default::default()
    };
    let result = cosim::run(s, options);
    bar.bar.finish_and_clear();
    drop(fan);
    let result = result?;
    if let Some(w) = writer {
        w.commit()?;
    }
    if let Some(r) = rr {
        r.commit()?;
    }
    for m in result.warnings() {
        eprintln!("warning: {m}");
    }
    let tables = result.summary.estimator.then(|| crate::tables::Table1Set::of(s.speed_kmh, &result.scores));
    if json {
        #[derive(serde::Serialize)]
        struct RunJson<'a> {
            #[serde(flatten)]
            summary: &'a RunSummary,
            #[serde(flatten)]
            tables: &'a Option<crate::tables::Table1Set>,
        }
        let out = RunJson { summary: &result.summary, tables: &tables };
        crate::outln!("{}", serde_json::to_string_pretty(&out).map_err(|e| Error::Other(e.to_string()))?)?;
    } else {
        crate::out!("{}", summary_text(&result.summary))?;
        if let Some(t) = &tables {
            let estimates = result.scores.each_ref().map(|s| s.estimates);
            crate::outln!(
                "estimates     L1 {}  R1 {}  L2 {}  R2 {}\n",
                estimates[0],
                estimates[1],
                estimates[2],
                estimates[3]
            )?;
            crate::out!("{}", t.to_markdown())?;
        }
    }
    Ok(())
}

pub fn summary_text(s: &RunSummary) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    let _ = writeln!(t, "maneuver      {}", s.maneuver);
    let _ = writeln!(
        t,
        "speed         {:.1} km/h (min {:.1}, max {:.1})",
        s.speed_kmh, s.min_speed_kmh, s.max_speed_kmh
    );
    let _ = writeln!(t, "duration      {:.2} s", s.duration_s);
    let _ = writeln!(t, "peak |ay|     {:.2} m/s² ({:.2} g)", s.max_ay_mps2, s.max_ay_mps2 / 9.81);
    let _ = writeln!(
        t,
        "peak |α|      L1 {:.2}°  R1 {:.2}°  L2 {:.2}°  R2 {:.2}°",
        s.peak_slip_deg[0], s.peak_slip_deg[1], s.peak_slip_deg[2], s.peak_slip_deg[3]
    );
    let _ = writeln!(t, "cones hit     {}", s.cones_hit);
    if let Some(a) = s.swd_amplitude_deg {
        let _ = writeln!(t, "SIS A         {a:.1}° steering wheel");
    }
    if s.verdict.get("swd").is_some_and(|v| !v.is_null()) {
        let _ = writeln!(t, "verdict       {}", crate::maneuver::verdict::describe(&s.verdict));
    }
    t
}
