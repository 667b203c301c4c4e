//! PNG figures: the sweep's truth-vs-estimate traces (like the seed's
//! Figures 11, 12 and 14) and the rig's feature trends (Figures 6–7).

use crate::cosim::Trace;
use crate::error::{Error, Result};
use crate::rig::RigRow;
use crate::types::{Feature, Wheel};
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

static FONT: OnceLock<bool> = OnceLock::new();

/// plotters' ab_glyph backend needs a font: DejaVu Sans from the system
/// (Debian `fonts-dejavu-core`).
pub(crate) fn ensure_font() -> Result<()> {
    let ok = *FONT.get_or_init(|| {
        for path in [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
        ] {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    });
    if ok {
        Ok(())
    } else {
        Err(Error::Other("plots need the DejaVu Sans font (Debian package fonts-dejavu-core)".into()))
    }
}

fn plot_err<E: std::fmt::Display>(e: E) -> Error {
    Error::Other(format!("plot: {e}"))
}

/// Draws a PNG into a temp file beside `path`, then renames it into place: a
/// failure (a full disk) names the file and leaves no temp file behind.
pub(crate) fn write_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp{}.png", std::process::id()));
    let drawn = draw(BitMapBackend::new(&tmp, size).into_drawing_area())
        .and_then(|()| std::fs::rename(&tmp, path).map_err(Error::from));
    drawn.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::Write { path: path.to_path_buf(), source: std::io::Error::other(e.to_string()) }
    })
}

const QUANTITIES: [(&str, &str, f64); 4] =
    [("α", "deg", 180.0 / std::f64::consts::PI), ("Fz", "N", 1.0), ("Fx", "N", 1.0), ("Fy", "N", 1.0)];

/// One figure per speed: per wheel (rows) and quantity (columns), the truth
/// and the fuzzy estimates (each at the instant it describes, as Table 1
/// scores them) over the maneuvers laid end to end, and the Pacejka fit for Fy.
pub fn sweep_figures(dir: &Path, traces: &[(String, f64, Trace)]) -> Result<()> {
    ensure_font()?;
    crate::error::create_dir_all(dir)?;
    let mut speeds: Vec<f64> = traces.iter().map(|t| t.1).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    for speed in speeds {
        let runs: Vec<&(String, f64, Trace)> = traces.iter().filter(|t| t.1 == speed).collect();
        let name = format!("sweep_{}kmh.png", speed as i64);
        let path = dir.join(&name);
        write_png(&path, (1800, 1400), |root| {
            root.fill(&WHITE).map_err(plot_err)?;
            let title = format!(
                "{} at {speed} km/h: truth (black), fuzzy (red), Pacejka fit (blue)",
                runs.iter().map(|r| r.0.as_str()).collect::<Vec<_>>().join(" + ")
            );
            let root = root.titled(&title, ("sans-serif", 26)).map_err(plot_err)?;
            let cells = root.split_evenly((4, 4));
            for (w, wheel) in Wheel::ALL.iter().enumerate() {
                for (q, (qname, unit, scale)) in QUANTITIES.iter().enumerate() {
                    // The runs on one time axis, each its own line (no
                    // stroke joins the end of one maneuver to the next).
                    let mut segments = Vec::new();
                    let mut offset = 0.0f64;
                    for (maneuver, _, tr) in &runs {
                        let truth: Vec<(f64, f64)> =
                            tr.t.iter()
                                .enumerate()
                                .map(|(i, &t)| (offset + t, tr.truth[w][i][q] * scale))
                                .collect();
                        let base: Vec<(f64, f64)> = if q == 3 {
                            tr.t.iter()
                                .zip(&tr.baseline_fy[w])
                                .filter(|(_, b)| b.is_finite())
                                .map(|(&t, &b)| (offset + t, b))
                                .collect()
                        } else {
                            Vec::new()
                        };
                        let est: Vec<(f64, f64)> = tr.dated[w]
                            .iter()
                            .filter(|(_, e)| e[q].is_finite())
                            .map(|(t, e)| (offset + t, e[q] * scale))
                            .collect();
                        segments.push((maneuver.as_str(), offset, truth, base, est));
                        offset += tr.t.last().copied().unwrap_or(0.0);
                    }
                    let (lo, hi) = segments
                        .iter()
                        .flat_map(|s| s.2.iter().chain(&s.4))
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p.1), h.max(p.1)));
                    let pad = ((hi - lo) * 0.08).max(1e-3);
                    let (y0, y1) = (lo - pad, hi + 2.0 * pad);
                    let area = &cells[w * 4 + q];
                    let mut chart = ChartBuilder::on(area)
                        .caption(format!("{wheel} {qname} [{unit}]"), ("sans-serif", 18))
                        .margin(6)
                        .x_label_area_size(if w == 3 { 36 } else { 24 })
                        .y_label_area_size(52)
                        .build_cartesian_2d(0.0..offset.max(1e-3), y0..y1)
                        .map_err(plot_err)?;
                    let mut mesh = chart.configure_mesh();
                    mesh.x_labels(6).y_labels(5).label_style(("sans-serif", 12));
                    if w == 3 {
                        mesh.x_desc("time [s], the maneuvers one after another");
                    }
                    mesh.draw().map_err(plot_err)?;
                    let separator = RGBColor(150, 150, 150);
                    for (maneuver, start, truth, base, est) in segments {
                        if start > 0.0 {
                            chart
                                .draw_series(LineSeries::new(
                                    [(start, y0), (start, y1)],
                                    separator.stroke_width(1),
                                ))
                                .map_err(plot_err)?;
                        }
                        let label =
                            Text::new(maneuver.to_uppercase(), (start, y1), ("sans-serif", 13).into_font());
                        chart.draw_series(std::iter::once(label)).map_err(plot_err)?;
                        chart.draw_series(LineSeries::new(truth, BLACK.stroke_width(2))).map_err(plot_err)?;
                        if !base.is_empty() {
                            chart
                                .draw_series(LineSeries::new(base, BLUE.stroke_width(1)))
                                .map_err(plot_err)?;
                        }
                        chart.draw_series(LineSeries::new(est, RED.stroke_width(1))).map_err(plot_err)?;
                    }
                }
            }
            root.present().map_err(plot_err)
        })?;
    }
    Ok(())
}

/// The rig's main trends (seed Figures 6–7): each feature against slip angle
/// (one series per load) at the middle speed, and against speed at α = 0.
pub fn rig_figures(dir: &Path, rows: &[RigRow]) -> Result<()> {
    ensure_font()?;
    crate::error::create_dir_all(dir)?;
    let mut speeds: Vec<f64> = rows.iter().map(|r| r.condition.speed_kmh).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let mid_speed = speeds[speeds.len() / 2];
    let mut loads: Vec<f64> = rows.iter().map(|r| r.condition.fz).collect();
    loads.sort_by(f64::total_cmp);
    loads.dedup();
    let base = |r: &&RigRow| r.condition.kappa == 0.0 && r.condition.gamma_deg == 0.0;
    let pressure =
        rows.iter().map(|r| r.condition.pressure_bar).fold(f64::NAN, |a, b| if a.is_nan() { b } else { a });
    let colors = [
        &RED,
        &BLUE,
        &GREEN,
        &MAGENTA,
        &CYAN,
        &BLACK,
        &RGBColor(200, 120, 0),
        &RGBColor(120, 0, 200),
        &RGBColor(0, 120, 120),
    ];
    type View = (&'static str, &'static str, fn(&RigRow) -> f64);
    let views: [View; 2] = [
        ("rig_vs_slip.png", "α [deg]", |r| r.condition.alpha_deg),
        ("rig_vs_speed.png", "V [km/h]", |r| r.condition.speed_kmh),
    ];
    for (file, xname, pick) in views {
        let by_slip = file.contains("slip");
        write_png(&dir.join(file), (1600, 900), |root| {
            root.fill(&WHITE).map_err(plot_err)?;
            let title = if by_slip {
                format!(
                    "Rig features against slip angle at {mid_speed} km/h, {pressure} bar (one line per load)"
                )
            } else {
                format!("Rig features against speed at α = 0, {pressure} bar (one line per load)")
            };
            let root = root.titled(&title, ("sans-serif", 24)).map_err(plot_err)?;
            // The legend gets a strip of its own: inside a panel it covered curves.
            let (legend, root) = root.split_vertically(30);
            let step = (1500 / loads.len().max(1) as i32).min(150);
            for (i, fz) in loads.iter().enumerate() {
                let c = colors[i % colors.len()];
                let x = 60 + step * i as i32;
                legend
                    .draw(&PathElement::new(vec![(x, 12), (x + 28, 12)], c.stroke_width(3)))
                    .map_err(plot_err)?;
                legend.draw(&Circle::new((x + 14, 12), 3, c.filled())).map_err(plot_err)?;
                legend
                    .draw(&Text::new(format!("{fz} N"), (x + 36, 4), ("sans-serif", 16)))
                    .map_err(plot_err)?;
            }
            let cells = root.split_evenly((2, 4));
            for (k, feat) in Feature::ALL.iter().enumerate() {
                let mut series: Vec<(f64, Vec<(f64, f64)>)> = Vec::new();
                for &fz in &loads {
                    let mut pts: Vec<(f64, f64)> = rows
                        .iter()
                        .filter(base)
                        .filter(|r| r.condition.fz == fz && r.condition.pressure_bar == pressure)
                        .filter(|r| {
                            if by_slip {
                                r.condition.speed_kmh == mid_speed
                            } else {
                                r.condition.alpha_deg == 0.0
                            }
                        })
                        .map(|r| (pick(r), r.features[feat.index()]))
                        .filter(|p| p.1.is_finite())
                        .collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    if !pts.is_empty() {
                        series.push((fz, pts));
                    }
                }
                let all = series.iter().flat_map(|s| s.1.iter());
                let (xl, xh, yl, yh) = all
                    .fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                        (a.0.min(p.0), a.1.max(p.0), a.2.min(p.1), a.3.max(p.1))
                    });
                if !xl.is_finite() {
                    continue;
                }
                let pad = ((yh - yl) * 0.08).max(1.0);
                let mut chart = ChartBuilder::on(&cells[k])
                    .caption(format!("{} [µε]", feat.name()), ("sans-serif", 18))
                    .margin(8)
                    .x_label_area_size(30)
                    .y_label_area_size(55)
                    .build_cartesian_2d(xl..xh.max(xl + 1e-6), (yl - pad)..(yh + pad))
                    .map_err(plot_err)?;
                chart
                    .configure_mesh()
                    .x_desc(xname)
                    .label_style(("sans-serif", 12))
                    .draw()
                    .map_err(plot_err)?;
                for (fz, pts) in series {
                    // One colour per load in every panel, as the legend strip gives it.
                    let i = loads.iter().position(|&l| l == fz).unwrap_or(0);
                    let c = colors[i % colors.len()];
                    chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))).map_err(plot_err)?;
                    chart
                        .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                        .map_err(plot_err)?;
                }
            }
            root.present().map_err(plot_err)
        })?;
    }
    Ok(())
}
