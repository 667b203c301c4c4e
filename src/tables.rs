//! The tables of scored wheels, in one layout for `run`, `sweep`, `replay`
//! and `score`: Table 1 cells `[speed][wheel][quantity]` (normalized error,
//! rms in physical units beside it), the held, now-cast and valid-only
//! variants, the grip and validity tables, the seed's own Tables 1 and 3, and
//! their Markdown. Below the sweep and the recorder, which both print them.

use crate::metrics::ErrorAccumulator;
use crate::scoring::{GripScores, WheelScores};
use crate::types::{Quantity, Wheel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The seed's Table 1 (normalized errors of the fuzzy estimator), by speed,
/// wheel (L1, R1, L2, R2) and quantity (α, Fz, Fx, Fy).
pub const SEED_TABLE1: [(u32, [[f64; 4]; 4]); 3] = [
    (
        30,
        [
            [0.049, 0.063, 0.346, 0.156],
            [0.023, 0.039, 0.419, 0.117],
            [0.023, 0.039, 0.177, 0.121],
            [0.027, 0.037, 0.233, 0.149],
        ],
    ),
    (
        50,
        [
            [0.022, 0.036, 0.361, 0.141],
            [0.021, 0.036, 0.337, 0.151],
            [0.024, 0.026, 0.152, 0.138],
            [0.025, 0.025, 0.229, 0.146],
        ],
    ),
    (
        80,
        [
            [0.041, 0.026, 0.274, 0.119],
            [0.026, 0.032, 0.256, 0.155],
            [0.026, 0.025, 0.182, 0.142],
            [0.024, 0.025, 0.201, 0.112],
        ],
    ),
];

/// The seed's Table 3: Fy normalized error, (fuzzy, Pacejka fit), by speed and wheel.
#[allow(clippy::approx_constant)] // 0.318 is the seed's value, not 1/π
pub const SEED_TABLE3: [(u32, [[f64; 2]; 4]); 3] = [
    (30, [[0.156, 0.429], [0.117, 0.646], [0.121, 0.816], [0.149, 0.600]]),
    (50, [[0.141, 0.316], [0.151, 0.471], [0.138, 0.567], [0.146, 0.402]]),
    (80, [[0.119, 0.318], [0.155, 0.405], [0.142, 0.489], [0.112, 0.323]]),
];

/// `[speed][wheel][quantity]` (Table 1) or `[speed][wheel]{fuzzy, pacejka}`
/// (Table 3).
pub type Table = BTreeMap<String, BTreeMap<String, BTreeMap<String, f64>>>;

/// The cells with a finite value (a cell without samples is left out, so
/// that the JSON holds numbers only).
pub fn finite_cells(
    mut cells: BTreeMap<String, BTreeMap<String, f64>>,
) -> BTreeMap<String, BTreeMap<String, f64>> {
    cells.values_mut().for_each(|c| c.retain(|_, v| v.is_finite()));
    cells
}

/// `grip[speed][wheel]` of one speed's wheels: the rms and normalized error
/// of the grip estimate against the truth's utilization, the truth's mean
/// and the number of estimates scored (a wheel without any has no cell keys).
pub fn grip_cells(g: &[GripScores; 4]) -> BTreeMap<String, BTreeMap<String, f64>> {
    Wheel::ALL
        .iter()
        .map(|w| {
            let u = &g[w.index()].utilization;
            let mut cells = BTreeMap::new();
            if u.n > 0 {
                cells.insert("rms".to_string(), u.rmse());
                cells.insert("truth_mean".to_string(), u.mean());
                cells.insert("estimates".to_string(), u.n as f64);
                if u.normalized_error().is_finite() {
                    cells.insert("e".to_string(), u.normalized_error());
                }
            }
            (w.name().to_string(), cells)
        })
        .collect()
}

/// `validity[speed][wheel]` of one speed's wheels: the share of scored
/// estimates that said valid, the number whose truth ran past the force
/// peak, and of those the shares flagged at or past the peak and not valid
/// (keys left out where there is nothing to count).
pub fn validity_cells(g: &[GripScores; 4]) -> BTreeMap<String, BTreeMap<String, f64>> {
    Wheel::ALL
        .iter()
        .map(|w| {
            let s = &g[w.index()];
            let mut cells = BTreeMap::new();
            if s.scored > 0 {
                cells.insert("valid_share".to_string(), s.valid as f64 / s.scored as f64);
                cells.insert("past_peak".to_string(), s.past_peak as f64);
            }
            if s.past_peak > 0 {
                let share = |n: u64| n as f64 / s.past_peak as f64;
                cells.insert("past_peak_flagged".to_string(), share(s.past_peak_flagged));
                cells.insert("past_peak_not_valid".to_string(), share(s.past_peak_not_valid));
            }
            (w.name().to_string(), cells)
        })
        .collect()
}

/// Table 1 layout `[wheel][quantity]` of one speed's accumulators: the
/// normalized error.
pub fn cells_of(acc: &[[ErrorAccumulator; 4]; 4]) -> BTreeMap<String, BTreeMap<String, f64>> {
    cells_with(acc, |_, a| a.normalized_error())
}

/// Table 1 layout of one speed's accumulators, `value` of each cell.
pub fn cells_with(
    acc: &[[ErrorAccumulator; 4]; 4],
    value: impl Fn(Quantity, &ErrorAccumulator) -> f64,
) -> BTreeMap<String, BTreeMap<String, f64>> {
    Wheel::ALL
        .iter()
        .map(|w| {
            let cells = Quantity::ALL
                .iter()
                .map(|&q| (q.name().to_string(), value(q, &acc[w.index()][q as usize])))
                .collect();
            (w.name().to_string(), cells)
        })
        .collect()
}

/// The rms error of a cell in physical units: α in degrees, forces in N.
pub fn rms_physical(q: Quantity, a: &ErrorAccumulator) -> f64 {
    let r = a.rmse();
    if q == Quantity::Alpha { r.to_degrees() } else { r }
}

/// Table 1 of one series (`run`, `replay`, `score`), in the sweep's layout
/// (`table1[speed_kmh][wheel][alpha|fz|fx|fy]`), with the rms error in
/// physical units beside every normalized error (`*_rms`: α in degrees,
/// forces in N).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Table1Set {
    pub table1: Table,
    pub table1_rms: Table,
    pub table1_held: Table,
    pub table1_held_rms: Table,
    pub table1_nowcast: Table,
    pub table1_nowcast_rms: Table,
    /// Table 1 over the estimates that said valid.
    #[serde(default)]
    pub table1_valid: Table,
    #[serde(default)]
    pub table1_valid_rms: Table,
    /// The grip estimate ([`grip_cells`]) and the validity flags ([`validity_cells`]).
    #[serde(default)]
    pub grip: Table,
    #[serde(default)]
    pub validity: Table,
}

impl Table1Set {
    /// The tables of one series' four wheels, keyed by its speed.
    pub fn of(speed_kmh: f64, scores: &[WheelScores; 4]) -> Table1Set {
        let key = crate::types::speed_key(speed_kmh);
        let grid = |f: fn(&WheelScores) -> &[ErrorAccumulator; 4]| -> [[ErrorAccumulator; 4]; 4] {
            std::array::from_fn(|w| *f(&scores[w]))
        };
        let (passage, held, nowcast) = (grid(|s| &s.passage), grid(|s| &s.held), grid(|s| &s.nowcast));
        let valid = grid(|s| &s.passage_valid);
        let grip: [GripScores; 4] = std::array::from_fn(|w| scores[w].grip);
        let one = |cells| BTreeMap::from([(key.clone(), cells)]);
        Table1Set {
            table1: one(cells_of(&passage)),
            table1_rms: one(cells_with(&passage, rms_physical)),
            table1_held: one(cells_of(&held)),
            table1_held_rms: one(cells_with(&held, rms_physical)),
            table1_nowcast: one(cells_of(&nowcast)),
            table1_nowcast_rms: one(cells_with(&nowcast, rms_physical)),
            table1_valid: one(finite_cells(cells_of(&valid))),
            table1_valid_rms: one(finite_cells(cells_with(&valid, rms_physical))),
            grip: one(grip_cells(&grip)),
            validity: one(validity_cells(&grip)),
        }
    }

    /// The three tables as Markdown, each cell `E (rms)`, Table 1 with the
    /// seed's value beside ours where the seed has that speed.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        for (title, table, rms, with_seed) in [
            (
                "Table 1 — normalized error E = ε/σ at the estimates' instants; each cell: E (rms error, α in °, \
                 forces in N) / the seed's E",
                &self.table1,
                &self.table1_rms,
                true,
            ),
            (
                "Held (zero-order) estimate against the 1 kHz truth",
                &self.table1_held,
                &self.table1_held_rms,
                false,
            ),
            ("Now-cast against the 1 kHz truth", &self.table1_nowcast, &self.table1_nowcast_rms, false),
            (
                "Where the estimator says valid (inside its calibration, below the force peak)",
                &self.table1_valid,
                &self.table1_valid_rms,
                false,
            ),
        ] {
            let _ = writeln!(s, "{title}:\n");
            let _ = writeln!(s, "| km/h | tire | α | Fz | Fx | Fy |");
            let _ = writeln!(s, "|---:|:---:|---:|---:|---:|---:|");
            for (speed, wheels) in table {
                for w in Wheel::ALL {
                    let mut row = format!("| {speed} | {} |", w.name());
                    for q in Quantity::ALL {
                        let at = |t: &BTreeMap<String, BTreeMap<String, f64>>| {
                            t.get(w.name()).and_then(|c| c.get(q.name())).copied().unwrap_or(f64::NAN)
                        };
                        let e = at(wheels);
                        let r = rms.get(speed).map_or(f64::NAN, at);
                        let phys = match (r.is_finite(), q) {
                            (false, _) => String::new(),
                            (true, Quantity::Alpha) => format!(" ({r:.3}°)"),
                            (true, _) => format!(" ({r:.1} N)"),
                        };
                        let seed = match seed_t1(speed, w, q) {
                            Some(v) if with_seed => format!(" / {v:.3}"),
                            _ => String::new(),
                        };
                        let _ = write!(row, " {}{phys}{seed} |", cell(e));
                    }
                    let _ = writeln!(s, "{row}");
                }
            }
            s.push('\n');
        }
        s.push_str(&grip_markdown(&self.grip, &self.validity));
        s
    }
}

/// The grip estimate's errors and the validity flags, one row per speed and wheel.
pub fn grip_markdown(grip: &Table, validity: &Table) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Grip estimate (friction utilization) against the truth's, and the validity flags; past peak: \
         estimates whose truth ran past the lateral force peak, flagged: of those, the share the estimator \
         flagged at or past the peak:\n"
    );
    let _ =
        writeln!(s, "| km/h | tire | grip rms | grip E | truth mean | valid share | past peak | flagged |");
    let _ = writeln!(s, "|---:|:---:|---:|---:|---:|---:|---:|---:|");
    for (speed, wheels) in grip {
        for w in Wheel::ALL {
            let get = |t: &Table, k: &str| {
                t.get(speed).and_then(|c| c.get(w.name())).and_then(|c| c.get(k)).copied().unwrap_or(f64::NAN)
            };
            if !wheels.contains_key(w.name()) {
                continue;
            }
            let past = get(validity, "past_peak");
            let _ = writeln!(
                s,
                "| {speed} | {} | {} | {} | {} | {} | {} | {} |",
                w.name(),
                cell(get(grip, "rms")),
                cell(get(grip, "e")),
                cell(get(grip, "truth_mean")),
                cell(get(validity, "valid_share")),
                if past.is_finite() { format!("{past:.0}") } else { "–".into() },
                cell(get(validity, "past_peak_flagged"))
            );
        }
    }
    s.push('\n');
    s
}

pub fn seed_t1(speed: &str, w: Wheel, q: Quantity) -> Option<f64> {
    SEED_TABLE1.iter().find(|(v, _)| v.to_string() == speed).map(|(_, t)| t[w.index()][q as usize])
}

pub fn seed_t3(speed: &str, w: Wheel) -> Option<[f64; 2]> {
    SEED_TABLE3.iter().find(|(v, _)| v.to_string() == speed).map(|(_, t)| t[w.index()])
}

pub fn cell(v: f64) -> String {
    if v.is_finite() { format!("{v:.3}") } else { "–".into() }
}
