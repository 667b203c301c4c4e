//! The value table: what the intelligent tire buys a brake or stability
//! controller. `itire sweep --control` runs each braking maneuver on each of
//! its roads with no controller and with every built-in controller fed by
//! the truth, the estimates and the conventional sensors, and tabulates the
//! braking verdicts side by side: `control[maneuver][road][controller][source]`
//! (the controller `none` under the source `none`).
//!
//! On roads with a friction step it also reports, per wheel, how long the
//! friction-aware ABS's friction takes to settle within 0.1 of the new road
//! after the wheel's contact patch crosses the step (in seconds and wheel
//! revolutions), for each source.

use std::collections::BTreeMap;
use std::path::PathBuf;

use rayon::prelude::*;
use serde::Serialize;

use crate::control::{ControlRecord, ControllerKind, ControllerSpec, Source};
use crate::cosim::{self, RunOptions, StepObserver, StepView};
use crate::error::{Error, Result};
use crate::scenario::{Scenario, maneuver_path};

/// The braking set.
pub const BRAKING_SET: [&str; 4] = ["braking-straight", "braking-split", "braking-step", "braking-turn"];

/// One cell of the value table.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Cell {
    pub stopping_distance_m: f64,
    pub mean_decel_g: f64,
    pub locked_s: f64,
    pub longest_lock_s: f64,
    pub heading_dev_deg: f64,
    pub lateral_dev_m: f64,
    pub peak_yaw_rate_dps: f64,
    pub stopped: bool,
    /// Step roads: per wheel, seconds and revolutions from the patch's
    /// crossing until the controller's friction stays within 0.1 of the new
    /// road (None: it never crossed, or never settled; no friction: `none`, `abs`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub friction_settle_s: Option<[Option<f64>; 4]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub friction_settle_rev: Option<[Option<f64>; 4]>,
}

/// Cells by controller, then source.
pub type Controllers = BTreeMap<String, BTreeMap<String, Cell>>;
/// Cells by maneuver, road, controller, source.
pub type Table = BTreeMap<String, BTreeMap<String, Controllers>>;
/// One run's place in the table and its cell: maneuver, road, controller, source.
type Placed = (String, String, String, String, Cell);

/// The report: `control[maneuver][road][controller][source]`.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ValueReport {
    pub seed: u64,
    pub sensor_preset: String,
    pub control: Table,
}

/// What the value sweep runs.
#[derive(Debug, Clone)]
pub struct ValueSpec {
    pub maneuvers: Vec<String>,
    pub vehicle: PathBuf,
    pub seed: u64,
    pub sensor_preset: Option<String>,
}

/// The controllers of the table: None (no controller) and each built-in with each source.
pub fn configurations() -> Vec<Option<ControllerSpec>> {
    let mut v = vec![None];
    for kind in ControllerKind::ALL {
        for source in Source::ALL {
            v.push(Some(ControllerSpec { kind, source }));
        }
    }
    v
}

/// Watches the friction a controller assumes against the road under each
/// wheel, from the wheel's crossing of a friction change on.
#[derive(Default)]
struct SettleWatch {
    /// Per wheel: (time, spin angle, the new road) at the crossing.
    crossed: [Option<(f64, f64, f64)>; 4],
    /// Per wheel: the last time (and spin angle) it was outside the band.
    last_out: [Option<(f64, f64)>; 4],
    mu: Option<[f64; 4]>,
    road0: Option<[f64; 4]>,
}

impl StepObserver for SettleWatch {
    fn control(&mut self, record: &ControlRecord) {
        self.mu = Some(record.telemetry.mu);
    }

    fn step(&mut self, s: StepView<'_>) {
        let (car, tires) = (s.car, s.tires);
        let road0 = *self.road0.get_or_insert(car.road_mu);
        let mu = self.mu.take();
        for k in 0..4 {
            if self.crossed[k].is_none() && car.road_mu[k] != road0[k] {
                self.crossed[k] = Some((car.t, tires[k].spin_angle, car.road_mu[k]));
            }
            let (Some((_, _, new)), Some(mu)) = (self.crossed[k], mu) else { continue };
            // Only while the wheel still rolls at speed: near standstill the ABS lets go.
            if tires[k].vx > 2.0 && (!mu[k].is_finite() || (mu[k] - new).abs() > 0.1) {
                self.last_out[k] = Some((car.t, tires[k].spin_angle));
            }
        }
    }
}

impl SettleWatch {
    fn result(&self) -> ([Option<f64>; 4], [Option<f64>; 4]) {
        let mut s = [None; 4];
        let mut rev = [None; 4];
        for k in 0..4 {
            if let Some((t0, a0, _)) = self.crossed[k] {
                let (t1, a1) = self.last_out[k].unwrap_or((t0, a0));
                s[k] = Some((t1 - t0).max(0.0));
                rev[k] = Some(((a1 - a0) / (2.0 * std::f64::consts::PI)).abs());
            }
        }
        (s, rev)
    }
}

/// Runs the value sweep on `jobs` threads.
pub fn run(spec: &ValueSpec, jobs: usize) -> Result<ValueReport> {
    let mut scenarios = Vec::new();
    for m in &spec.maneuvers {
        let base =
            Scenario::load(&spec.vehicle, &maneuver_path(m), None, spec.seed, spec.sensor_preset.as_deref())?;
        if base.maneuver.kind() != crate::maneuver::Kind::Braking {
            return Err(Error::usage(format!(
                "--control: {m} is not a braking maneuver (kind = \"braking\"); the braking set is {}",
                BRAKING_SET.join(", ")
            )));
        }
        let roads: Vec<String> = if base.maneuver.roads.is_empty() {
            vec![base.road.name.clone()]
        } else {
            base.maneuver.roads.iter().map(|r| r.name.clone()).collect()
        };
        for road in roads {
            for c in configurations() {
                let mut s = base.clone().with_road(Some(&road), "--road")?;
                s.controller = c;
                scenarios.push(s);
            }
        }
    }
    let preset = scenarios.first().map(|s| s.car.sensor.preset.clone()).unwrap_or_default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, scenarios.len().max(1)))
        .build()
        .map_err(|e| Error::Other(format!("thread pool: {e}")))?;
    let cells: Vec<Result<Placed>> = pool.install(|| {
        scenarios
            .par_iter()
            .map(|s| {
                let mut watch = SettleWatch::default();
                let r = cosim::run(s, RunOptions { observer: Some(&mut watch), ..Default::default() })?;
                let b = r.summary.verdict.get("braking").cloned().unwrap_or(serde_json::Value::Null);
                // A NaN (no stop) is written as null.
                let num = |k: &str| b.get(k).and_then(serde_json::Value::as_f64).unwrap_or(f64::NAN);
                let step = s.road.step_x.is_some();
                let friction = matches!(s.controller, Some(c) if c.kind != ControllerKind::Abs);
                let (settle_s, settle_rev) = watch.result();
                let cell = Cell {
                    stopping_distance_m: num("stopping_distance_m"),
                    mean_decel_g: num("mean_decel_g"),
                    locked_s: num("locked_s"),
                    longest_lock_s: num("longest_lock_s"),
                    heading_dev_deg: num("heading_dev_deg"),
                    lateral_dev_m: num("lateral_dev_m"),
                    peak_yaw_rate_dps: num("peak_yaw_rate_dps"),
                    stopped: b.get("stopped").and_then(serde_json::Value::as_bool).unwrap_or(false),
                    friction_settle_s: (step && friction).then_some(settle_s),
                    friction_settle_rev: (step && friction).then_some(settle_rev),
                };
                let (c, src) = match s.controller {
                    None => ("none".to_string(), "none".to_string()),
                    Some(c) => (c.kind.as_str().to_string(), c.source.as_str().to_string()),
                };
                Ok((s.maneuver.name().to_string(), s.road.name.clone(), c, src, cell))
            })
            .collect()
    });
    let mut report = ValueReport { seed: spec.seed, sensor_preset: preset, control: BTreeMap::new() };
    for cell in cells {
        let (m, road, c, src, cell) = cell?;
        report.control.entry(m).or_default().entry(road).or_default().entry(c).or_default().insert(src, cell);
    }
    Ok(report)
}

fn f(v: f64, digits: usize) -> String {
    if v.is_finite() { format!("{v:.digits$}") } else { "–".to_string() }
}

/// The table as Markdown: one row per maneuver, road and controller; per
/// source the stopping distance, time locked (longest lock), heading
/// deviation and peak yaw rate.
pub fn to_markdown(report: &ValueReport) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "Value table (seed {}, sensor preset {}): stopping distance [m] / time with a wheel locked [s] \
         (longest lock) / heading deviation [deg] / peak yaw rate [deg/s]\n\n",
        report.seed, report.sensor_preset
    ));
    out.push_str(
        "| maneuver | road | controller | truth | estimate | conventional |\n|---|---|---|---|---|---|\n",
    );
    for (m, roads) in &report.control {
        for (road, ctls) in roads {
            let mut order: Vec<&String> = ctls.keys().collect();
            order.sort_by_key(|c| (c.as_str() != "none", c.as_str().to_string()));
            for c in order {
                let srcs = &ctls[c];
                let cell = |src: &str| {
                    srcs.get(src).map_or("".to_string(), |x| {
                        format!(
                            "{} / {} ({}) / {} / {}",
                            f(x.stopping_distance_m, 1),
                            f(x.locked_s, 2),
                            f(x.longest_lock_s, 2),
                            f(x.heading_dev_deg, 2),
                            f(x.peak_yaw_rate_dps, 1)
                        )
                    })
                };
                if c == "none" {
                    out.push_str(&format!(
                        "| {m} | {road} | none | {} (no controller) | | |\n",
                        cell("none")
                    ));
                } else {
                    out.push_str(&format!(
                        "| {m} | {road} | {c} | {} | {} | {} |\n",
                        cell("truth"),
                        cell("estimate"),
                        cell("conventional")
                    ));
                }
            }
        }
    }
    let mut settle = String::new();
    for (m, roads) in &report.control {
        for (road, ctls) in roads {
            for (c, srcs) in ctls {
                for (src, x) in srcs {
                    if let (Some(s), Some(r)) = (&x.friction_settle_s, &x.friction_settle_rev) {
                        let cells: Vec<String> = (0..4)
                            .map(|k| match (s[k], r[k]) {
                                (Some(s), Some(r)) => format!("{s:.3} s ({r:.1} rev)"),
                                _ => "–".into(),
                            })
                            .collect();
                        settle.push_str(&format!("| {m} | {road} | {c}/{src} | {} |\n", cells.join(" | ")));
                    }
                }
            }
        }
    }
    if !settle.is_empty() {
        out.push_str(
            "\nFriction settling after the step (the controller's friction within 0.1 of the new road, from \
             the wheel's crossing):\n\n| maneuver | road | controller | L1 | R1 | L2 | R2 |\n|---|---|---|---|---|---|---|\n",
        );
        out.push_str(&settle);
    }
    out
}

/// A PNG of the stopping distances: one panel per maneuver and road, a bar
/// per controller and source.
pub fn figure(path: &std::path::Path, report: &ValueReport) -> Result<()> {
    use plotters::prelude::*;
    crate::plots::ensure_font()?;
    let panels: Vec<(String, &Controllers)> = report
        .control
        .iter()
        .flat_map(|(m, roads)| roads.iter().map(move |(r, c)| (format!("{m} / {r}"), c)))
        .collect();
    let labels: Vec<(String, String)> = configurations()
        .into_iter()
        .map(|c| match c {
            None => ("none".to_string(), "none".to_string()),
            Some(c) => (c.kind.as_str().to_string(), c.source.as_str().to_string()),
        })
        .collect();
    let cols = 2usize;
    let rows = panels.len().div_ceil(cols).max(1);
    crate::plots::write_png(path, (1600, 380 * rows as u32), |root| {
        let err = |e: &dyn std::fmt::Display| Error::Other(format!("plot: {e}"));
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let root = root
            .titled(
                "stopping distance [m]: none (grey), truth (black), estimate (red), conventional (blue); white outline = a wheel locked > 0.1 s in a row",
                ("sans-serif", 20),
            )
            .map_err(|e| err(&e))?;
        let areas = root.split_evenly((rows, cols));
        for ((title, cells), area) in panels.iter().zip(areas) {
            let values: Vec<(usize, f64, bool, &str)> = labels
                .iter()
                .enumerate()
                .filter_map(|(i, (c, s))| {
                    cells
                        .get(c)
                        .and_then(|m| m.get(s))
                        .map(|x| (i, x.stopping_distance_m, x.longest_lock_s > 0.1, s.as_str()))
                })
                .collect();
            let top = values.iter().map(|v| v.1).filter(|v| v.is_finite()).fold(1.0, f64::max) * 1.15;
            let mut chart = ChartBuilder::on(&area)
                .caption(title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(45)
                .build_cartesian_2d(0f64..labels.len() as f64, 0f64..top)
                .map_err(|e| err(&e))?;
            let names: Vec<String> = labels
                .iter()
                .map(|(c, s)| if c == "none" { "none".into() } else { format!("{c}/{}", &s[..1]) })
                .collect();
            chart
                .configure_mesh()
                .x_labels(labels.len())
                .x_label_formatter(&|x| names.get(*x as usize).cloned().unwrap_or_default())
                .disable_x_mesh()
                .draw()
                .map_err(|e| err(&e))?;
            for (i, v, locked, src) in values {
                if !v.is_finite() {
                    continue;
                }
                let color = match src {
                    "truth" => BLACK,
                    "estimate" => RED,
                    "conventional" => BLUE,
                    _ => RGBColor(150, 150, 150),
                };
                let x0 = i as f64 + 0.15;
                let x1 = i as f64 + 0.85;
                chart
                    .draw_series(std::iter::once(Rectangle::new([(x0, 0.0), (x1, v)], color.filled())))
                    .map_err(|e| err(&e))?;
                if locked {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x0, 0.0), (x1, v)],
                            WHITE.stroke_width(3),
                        )))
                        .map_err(|e| err(&e))?;
                }
            }
        }
        Ok(())
    })
}
