//! Recorders: CSV time series of a run, and the run summary printout.

pub mod csv;

use crate::cosim::{self, RunOptions, RunSummary};
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use std::path::Path;
use std::time::{Duration, Instant};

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

/// `itire run`: one scenario, optional CSV output, summary on stdout.
pub fn run_with_outputs(s: &Scenario, out: Option<&Path>, json: bool) -> Result<()> {
    let mut writer = match out {
        Some(dir) => Some(csv::CsvRecorder::create(dir)?),
        None => None,
    };
    let bar = DelayedBar::new(0, "{spinner} sim time {pos:>4} × 0.1 s  {elapsed}");
    let options = RunOptions {
        observer: writer.as_mut().map(|w| w as &mut dyn cosim::StepObserver),
        progress: Some(&bar.bar),
        progress_tick: Some(&|| bar.tick()),
        ..Default::default()
    };
    let result = cosim::run(s, options);
    bar.bar.finish_and_clear();
    let result = result?;
    if let Some(w) = writer {
        w.commit()?;
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&result.summary).map_err(|e| Error::Other(e.to_string()))?
        );
    } else {
        print!("{}", summary_text(&result.summary));
        if result.summary.estimator {
            println!("normalized error (passage instants):");
            for (k, w) in crate::types::Wheel::ALL.iter().enumerate() {
                let sc = &result.scores[k];
                println!(
                    "  {}: α {:.3}  Fz {:.3}  Fx {:.3}  Fy {:.3}  ({} estimates)",
                    w,
                    sc.passage[0].normalized_error(),
                    sc.passage[1].normalized_error(),
                    sc.passage[2].normalized_error(),
                    sc.passage[3].normalized_error(),
                    sc.estimates
                );
            }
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
    if let Some(swd) = s.verdict.get("swd").filter(|v| !v.is_null()) {
        let _ = writeln!(t, "SWD verdict   {swd}");
    }
    t
}
