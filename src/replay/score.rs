//! `itire score`: any estimator's estimates against a truth series, with the
//! seed's Eq. 1–3 and the same scoring code as a run ([`WheelScorer`]): each
//! estimate against the truth at its instant, and at every truth step the
//! held estimate and the now-cast ([`Nowcast`]) of the estimates released so
//! far.
//!
//! The estimates file: one row per estimate, columns `t` (the instant it
//! describes \[s]), `wheel` (L1, R1, L2, R2) and any of `est_alpha` \[rad],
//! `est_fz`, `est_fx`, `est_fy` \[N] (ISO-W); optional `released` (when the
//! estimator released it \[s], default `t`) and `fresh` (the bit mask of the
//! quantities that bring news, α, Fz, Fx, Fy = bits 0–3, as `estimates.csv`
//! writes it; default all). An empty cell is a quantity without news: the
//! previous value is held, and the passage scoring skips it. Optional
//! `est_grip` (the estimated friction utilization), `inside` (0 or 1) and
//! `region` (unknown, below, near, peak) are the estimator's own validity
//! (docs/formats.md); without them no estimate counts as valid. Other columns
//! are ignored, so `itire run --out`'s own `estimates.csv` scores as it is.

use super::columns::ColumnMap;
use super::series::{CsvReader, Need, Row, Series, column_index, parse_number};
use crate::cosim::WheelScores;
use crate::error::{Error, InputError, Result, num};
use crate::estimator::nowcast::Nowcast;
use crate::record::csv::fresh_of_mask;
use crate::scenario::CosimSettings;
use crate::scoring::WheelScorer;
use crate::tables::Table1Set;
use crate::types::{Estimate, Quality, Quantity, Wheel};
use crate::types::{SlipRegion, Validity};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct ScoreArgs {
    /// The truth: a CSV file of per-wheel tire states over time (e.g. `DIR/timeseries.csv` of
    /// `itire run --out DIR`), read through `--columns`.
    #[arg(long)]
    pub truth: PathBuf,
    /// The estimates: a CSV file with columns t, wheel and any of est_alpha (rad), est_fz, est_fx,
    /// est_fy (N) (ISO-W); optional released (s, default t) and fresh (bit mask, default all).
    #[arg(long)]
    pub estimates: PathBuf,
    /// Column map of the truth file: a path, or `itire` (the default) or `carsim`.
    #[arg(long)]
    pub columns: Option<String>,
    /// The speed [km/h] that keys the tables (default: the truth's mean wheel speed Vx at its first
    /// instant, rounded to 1 km/h).
    #[arg(long = "speed-kmh")]
    pub speed_kmh: Option<f64>,
    /// Print Table 1 (the sweep's layout: `table1[speed][wheel][quantity]`) as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One estimate and when it was released.
#[derive(Debug, Clone, Copy)]
pub struct Released {
    pub released: f64,
    pub estimate: Estimate,
}

/// Reads an estimates file: per wheel, its estimates in file order (their
/// release times must not decrease, and none describes an instant after
/// its release).
pub fn read_estimates(path: &Path) -> Result<[Vec<Released>; 4]> {
    let mut r = CsvReader::open(path, b',')?;
    let mut row = Row::default();
    if !r.next_row(&mut row)? {
        return Err(InputError::new(path, "empty file: expected a header row and estimate rows").into());
    }
    let header = row.cells();
    let it = column_index(&r, &header, "t", "the instant each estimate describes [s]")?;
    let iw = column_index(&r, &header, "wheel", "the wheel of each estimate (L1, R1, L2, R2)")?;
    let find = |name: &str| header.iter().position(|h| h == name);
    let quantities: [Option<usize>; 4] = Quantity::ALL.map(|q| find(&format!("est_{}", q.name())));
    if quantities.iter().all(Option::is_none) {
        return Err(InputError::new(path, "no est_alpha, est_fz, est_fx or est_fy column: nothing to score")
            .at_line(1)
            .into());
    }
    let (ireleased, ifresh) = (find("released"), find("fresh"));
    let (igrip, iinside, iregion) = (find("est_grip"), find("inside"), find("region"));
    let mut out: [Vec<Released>; 4] = Default::default();
    while r.next_table_row(&mut row, header.len())? {
        let wheel = Wheel::from_name(row.cell(iw))
            .ok_or_else(|| r.error("wheel", format!("`{}`: expected L1, R1, L2 or R2", row.cell(iw))))?;
        let t = parse_number(&r, "t", row.cell(it), "s")?;
        let released = match ireleased {
            Some(i) => parse_number(&r, "released", row.cell(i), "s")?,
            None => t,
        };
        if t > released {
            return Err(r
                .error(
                    "t",
                    format!(
                        "the estimate describes t = {} s, after its release at {} s",
                        num(t),
                        num(released)
                    ),
                )
                .into());
        }
        let list = &mut out[wheel.index()];
        if let Some(prev) = list.last()
            && released < prev.released
        {
            return Err(r
                .error(
                    if ireleased.is_some() { "released" } else { "t" },
                    format!(
                        "{wheel}'s estimate released at {} s comes after one released at {} s: give each wheel's \
                         estimates in the order they were released",
                        num(released),
                        num(prev.released)
                    ),
                )
                .into());
        }
        let mut fresh = match ifresh {
            Some(i) => {
                let mask = row.cell(i).parse::<u8>().ok().filter(|m| *m <= 15).ok_or_else(|| {
                    r.error(
                        "fresh",
                        format!("`{}`: expected a bit mask 0–15 (α, Fz, Fx, Fy = 1, 2, 4, 8)", row.cell(i)),
                    )
                })?;
                fresh_of_mask(mask)
            }
            None => [true; 4],
        };
        let mut values = [f64::NAN; 4];
        for q in Quantity::ALL {
            let i = q as usize;
            let previous = list.last().map_or(f64::NAN, |p| q.of_estimate(&p.estimate));
            values[i] = match quantities[i].map(|c| (c, row.cell(c))) {
                Some((_, "")) | None => {
                    fresh[i] = false;
                    previous
                }
                Some((c, cell)) => {
                    parse_number(&r, &header[c], cell, if q == Quantity::Alpha { "rad" } else { "N" })?
                }
            };
        }
        let grip = match igrip.map(|i| row.cell(i)) {
            None | Some("") => f64::NAN,
            Some(cell) => parse_number(&r, "est_grip", cell, "utilization, 1 = the friction limit")?,
        };
        let inside = match iinside.map(|i| row.cell(i)) {
            None | Some("") => false,
            Some("0") => false,
            Some("1") => true,
            Some(other) => return Err(r.error("inside", format!("`{other}`: expected 0 or 1")).into()),
        };
        let region = match iregion.map(|i| row.cell(i)) {
            None | Some("") => SlipRegion::Unknown,
            Some(name) => SlipRegion::from_name(name).ok_or_else(|| {
                r.error("region", format!("`{name}`: expected unknown, below, near or peak"))
            })?,
        };
        let estimate = Estimate {
            t,
            wheel,
            alpha: values[0],
            fz: values[1],
            fx: values[2],
            fy: values[3],
            quality: Quality::OK,
            fresh,
            grip,
            validity: Validity { inside, region },
        };
        list.push(Released { released, estimate });
    }
    if out.iter().all(Vec::is_empty) {
        return Err(InputError::new(path, "no estimate rows").into());
    }
    Ok(out)
}

/// How far past a truth instant a release still counts at it [s].
const RELEASE_SLACK: f64 = 1e-9;

/// What scoring gives.
pub struct ScoreResult {
    pub scores: [WheelScores; 4],
    /// Per wheel: estimates released after the truth ends (not scored).
    pub after_truth: [usize; 4],
}

/// Scores `estimates` against `truth`: at each truth step, the truth, then
/// every estimate released by then (at or before the step's instant, within
/// 1 ns), then
/// the held estimate and the now-cast; samples before `warmup` after the
/// truth's start are not scored (as in a run).
pub fn score(truth: &Series, estimates: &[Vec<Released>; 4], settings: &CosimSettings) -> ScoreResult {
    let mut states = truth.states(None);
    let Some(first) = states.next() else {
        return ScoreResult { scores: Default::default(), after_truth: estimates.each_ref().map(Vec::len) };
    };
    let warmup = first[0].t + settings.warmup;
    let mut scorers = Wheel::ALL.map(|w| WheelScorer::new(w, warmup, settings.step, first[w.index()], None));
    let mut nowcasts: [Nowcast; 4] = Default::default();
    let mut next = [0usize; 4];
    for after in states {
        for k in 0..4 {
            let (scorer, nowcast) = (&mut scorers[k], &mut nowcasts[k]);
            scorer.truth(&after[k]);
            // Within a nanosecond: release times written by a run that summed
            // its steps land on a resampled grid's instant, not after it.
            while let Some(e) = estimates[k].get(next[k]).filter(|e| e.released <= after[k].t + RELEASE_SLACK)
            {
                scorer.estimate(&e.estimate);
                nowcast.push(&e.estimate);
                next[k] += 1;
            }
            scorer.step(after[k].t, &after[k], nowcast.held(), nowcast.at(after[k].t));
        }
    }
    ScoreResult {
        scores: scorers.map(|s| s.scores),
        after_truth: std::array::from_fn(|k| estimates[k].len() - next[k]),
    }
}

#[derive(Debug, Serialize)]
struct ScoreReport {
    truth: String,
    estimates_file: String,
    columns: String,
    speed_kmh: f64,
    /// Per wheel: estimates read, and those released after the truth ends.
    estimates: [u64; 4],
    after_truth: [usize; 4],
    #[serde(flatten)]
    tables: Table1Set,
}

/// `itire score`.
pub fn run_score(a: &ScoreArgs) -> Result<()> {
    let map = ColumnMap::load_named(a.columns.as_deref().unwrap_or(ColumnMap::DEFAULT))?;
    let settings = CosimSettings::default();
    let truth = Series::read(&a.truth, &map, Need::Scored, settings.step, settings.max_duration)?;
    for w in truth.sign_warnings() {
        eprintln!("warning: {w}");
    }
    let speed_kmh = super::speed_label(a.speed_kmh, &truth, None)?;
    let estimates = read_estimates(&a.estimates)?;
    let result = score(&truth, &estimates, &settings);
    for (w, n) in Wheel::ALL.iter().zip(result.after_truth) {
        if n > 0 {
            eprintln!("warning: {w}: {n} estimates released after the truth ends were not scored");
        }
    }
    let report = ScoreReport {
        truth: a.truth.display().to_string(),
        estimates_file: a.estimates.display().to_string(),
        columns: map.path.display().to_string(),
        speed_kmh,
        estimates: result.scores.each_ref().map(|s| s.estimates),
        after_truth: result.after_truth,
        tables: Table1Set::of(speed_kmh, &result.scores),
    };
    if a.json {
        crate::outln!("{}", serde_json::to_string_pretty(&report).map_err(|e| Error::Other(e.to_string()))?)?;
        return Ok(());
    }
    crate::outln!("truth         {} (column map {})", report.truth, report.columns)?;
    let e = report.estimates;
    crate::outln!(
        "estimates     {}: L1 {}  R1 {}  L2 {}  R2 {}\n",
        report.estimates_file,
        e[0],
        e[1],
        e[2],
        e[3]
    )?;
    crate::out!("{}", report.tables.to_markdown())?;
    Ok(())
}
