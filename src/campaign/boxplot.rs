//! Box plots of a campaign: per quantity and road one PNG, a box per Table 1
//! cell (speed × wheel) over the draws: the box from the 25th to the 75th
//! percentile, the median across it, whiskers from the 5th to the 95th, the
//! draws beyond them as dots; the seed's worst cell of the quantity dashed.

use super::{CampaignReport, percentile, sorted_finite};
use crate::error::Result;
use crate::plots::{ensure_font, plot_err, write_png};
use crate::sweep::GATES;
use crate::types::{Quantity, Wheel};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Writes the box plots into `dir`; returns the files written.
pub fn write(dir: &Path, r: &CampaignReport) -> Result<Vec<PathBuf>> {
    ensure_font()?;
    let mut written = Vec::new();
    for road in &r.roads {
        let draws: Vec<_> = r.draws.iter().filter(|d| d.road == road.road).collect();
        let speeds: Vec<&String> = road.bands.keys().collect();
        for q in Quantity::ALL {
            // (label, sorted values) per cell, speed-major.
            let cells: Vec<(String, Vec<f64>)> = speeds
                .iter()
                .flat_map(|&speed| {
                    let draws = &draws;
                    Wheel::ALL.iter().map(move |w| {
                        let v = sorted_finite(draws.iter().filter_map(|d| {
                            d.table1
                                .get(speed)
                                .and_then(|t| t.get(w.name()))
                                .and_then(|c| c.get(q.name()))
                                .copied()
                        }));
                        (format!("{speed} {}", w.name()), v)
                    })
                })
                .collect();
            let hi =
                cells.iter().flat_map(|(_, v)| v.last().copied()).fold(GATES[q as usize], f64::max).max(1e-6)
                    * 1.08;
            let name = match road.friction {
                None => format!("boxplot-{}.png", q.name()),
                Some(_) => format!("boxplot-{}-{}.png", q.name(), road.road),
            };
            let path = dir.join(name);
            let title = format!(
                "{} normalized error over {} draws (road {}, preset {}); dashed: the seed's worst cell",
                super::symbol(q),
                road.draws,
                road.road,
                r.sensor_preset
            );
            write_png(&path, (1200, 600), |root| {
                root.fill(&WHITE).map_err(plot_err)?;
                let n = cells.len().max(1) as f64;
                let mut chart = ChartBuilder::on(&root)
                    .caption(title, ("sans-serif", 20))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d(-0.5..n - 0.5, 0.0..hi)
                    .map_err(plot_err)?;
                let labels: Vec<String> = cells.iter().map(|c| c.0.clone()).collect();
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_labels(cells.len().max(1))
                    .x_label_formatter(&|x| {
                        let i = x.round();
                        if (x - i).abs() < 1e-6 && i >= 0.0 {
                            labels.get(i as usize).cloned().unwrap_or_default()
                        } else {
                            String::new()
                        }
                    })
                    .x_desc("km/h, tire")
                    .y_desc(format!("E of {}", super::symbol(q)))
                    .label_style(("sans-serif", 13))
                    .draw()
                    .map_err(plot_err)?;
                let seed_worst = GATES[q as usize];
                chart
                    .draw_series(DashedLineSeries::new(
                        [(-0.5, seed_worst), (n - 0.5, seed_worst)],
                        8,
                        6,
                        RGBColor(200, 60, 60).stroke_width(2),
                    ))
                    .map_err(plot_err)?;
                let ink = RGBColor(40, 70, 140);
                for (i, (_, v)) in cells.iter().enumerate() {
                    if v.is_empty() {
                        continue;
                    }
                    let x = i as f64;
                    let [p5, p25, p50, p75, p95] = [5.0, 25.0, 50.0, 75.0, 95.0].map(|p| percentile(v, p));
                    let w = 0.3;
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x - w, p25), (x + w, p75)],
                            RGBColor(170, 190, 230).filled(),
                        )))
                        .map_err(plot_err)?;
                    let lines = [
                        vec![(x - w, p25), (x + w, p25), (x + w, p75), (x - w, p75), (x - w, p25)],
                        vec![(x - w, p50), (x + w, p50)],
                        vec![(x, p75), (x, p95)],
                        vec![(x, p25), (x, p5)],
                        vec![(x - w / 2.0, p95), (x + w / 2.0, p95)],
                        vec![(x - w / 2.0, p5), (x + w / 2.0, p5)],
                    ];
                    for (k, l) in lines.into_iter().enumerate() {
                        let width = if k == 1 { 3 } else { 1 };
                        chart.draw_series(LineSeries::new(l, ink.stroke_width(width))).map_err(plot_err)?;
                    }
                    chart
                        .draw_series(
                            v.iter()
                                .filter(|&&y| y < p5 || y > p95)
                                .map(|&y| Circle::new((x, y), 2, ink.filled())),
                        )
                        .map_err(plot_err)?;
                }
                root.present().map_err(plot_err)
            })?;
            written.push(path);
        }
    }
    Ok(written)
}
