//! Accuracy gates a user can set (`itire sweep --gate [FILE.toml | seed]`):
//! limits on the Table 1 cells of a sweep, per quantity for every cell, per
//! speed, per wheel or per cell, read from a gate file.
//!
//! ```toml
//! description = "what these limits hold"
//! sensor_preset = "modern"    # optional: refuse a sweep at another preset
//! protocol = "realistic"      # optional: refuse a sweep under another protocol
//! road_friction = 0.5         # optional: refuse a sweep without `--friction 0.5`
//! swd_amplitude = 9.0         # optional: refuse a sweep without `--swd-amplitude 9`
//! fy_beats_pacejka = false    # optional: also require fuzzy Fy < Pacejka Fy per cell
//! percentile = 90             # optional: a campaign gate, on each cell's P90 over the draws
//!
//! [[limit]]                   # no speed, no wheel: every cell
//! fx = 0.419
//! [[limit]]
//! speed_kmh = "30"            # optional: one speed (a Table 1 key)
//! wheel = "L1"                # optional: one wheel
//! alpha = 0.170               # any of alpha, fz, fx, fy
//! grip = 0.1                  # optional: rms error of the grip estimate (friction utilization)
//! ```
//!
//! A cell takes each quantity's limit from the most specific entry that
//! sets it (speed and wheel, then speed, then wheel, then neither); two
//! entries of the same specificity for the same cell and quantity are
//! refused. A cell the file gives no limit is not gated; a gated cell whose
//! value is NaN fails. The shipped files live in `gates/`: the project's
//! regression limits per sensor preset (what `itire sweep --gate` applies)
//! and the seed protocol's; `seed` is the seed's worst Table 1 cells.

use crate::error::{Error, InputError, Result};
use crate::node::Protocol;
use crate::sweep::{GATES, GateResult, SweepReport};
use crate::types::{Quantity, Wheel};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// The folder of the shipped gate files.
pub fn gate_dir() -> PathBuf {
    crate::scenario::data_root().join("gates")
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct GateToml {
    #[serde(default)]
    description: String,
    sensor_preset: Option<Spanned<String>>,
    protocol: Option<Spanned<String>>,
    road_friction: Option<f64>,
    swd_amplitude: Option<f64>,
    #[serde(default)]
    fy_beats_pacejka: bool,
    percentile: Option<Spanned<f64>>,
    #[serde(default)]
    limit: Vec<LimitToml>,
}

/// A speed as the file writes it: `30` or `"30"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum SpeedToml {
    Number(f64),
    Text(String),
}

impl SpeedToml {
    /// The Table 1 key of the speed (None: not a speed).
    fn key(&self) -> Option<String> {
        let v = match self {
            SpeedToml::Number(v) => *v,
            SpeedToml::Text(s) => s.trim().parse::<f64>().ok()?,
        };
        (v.is_finite() && v > 0.0).then(|| crate::types::speed_key(v))
    }
    fn shown(&self) -> String {
        match self {
            SpeedToml::Number(v) => crate::error::num(*v),
            SpeedToml::Text(s) => format!("\"{s}\""),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LimitToml {
    speed_kmh: Option<Spanned<SpeedToml>>,
    wheel: Option<Spanned<String>>,
    alpha: Option<Spanned<f64>>,
    fz: Option<Spanned<f64>>,
    fx: Option<Spanned<f64>>,
    fy: Option<Spanned<f64>>,
    grip: Option<Spanned<f64>>,
}

/// One entry: which cells, and per quantity (α, Fz, Fx, Fy) its limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    pub speed_kmh: Option<String>,
    pub wheel: Option<Wheel>,
    pub limits: [Option<f64>; 4],
    /// Limit on the grip estimate's rms error (the sweep's `grip` table).
    pub grip: Option<f64>,
    /// 1-based line of the entry's `[[limit]]` (0 for built-in gates).
    pub line: usize,
}

impl Limit {
    fn specificity(&self) -> u8 {
        2 * u8::from(self.speed_kmh.is_some()) + u8::from(self.wheel.is_some())
    }
    fn covers(&self, speed: &str, wheel: Wheel) -> bool {
        self.speed_kmh.as_deref().is_none_or(|s| s == speed) && self.wheel.is_none_or(|w| w == wheel)
    }
}

/// A set of gates read from a file (or built in).
#[derive(Debug, Clone, PartialEq)]
pub struct Gate {
    /// Where it came from: a path, or `seed`.
    pub source: String,
    pub description: String,
    pub sensor_preset: Option<String>,
    pub protocol: Option<Protocol>,
    /// The sweep's `--friction` the limits are for (None: any).
    pub road_friction: Option<f64>,
    /// The sweep's `--swd-amplitude` the limits are for (None: any).
    pub swd_amplitude: Option<f64>,
    pub fy_beats_pacejka: bool,
    /// A campaign gate: the limits bound this percentile (0–100) of each cell over
    /// the campaign's draws (`itire campaign --gate`); a sweep refuses it.
    pub percentile: Option<f64>,
    pub limits: Vec<Limit>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

impl Gate {
    /// The seed's worst Table 1 cells (α, Fz, Fx, Fy) for every cell, and
    /// the fuzzy Fy beating the Pacejka fit: the gates every sweep report
    /// carries (`gates` in its JSON).
    pub fn seed() -> Gate {
        Gate {
            source: "seed".into(),
            description: "the seed's worst Table 1 cells, and fuzzy Fy below the Pacejka fit's".into(),
            sensor_preset: None,
            protocol: None,
            road_friction: None,
            swd_amplitude: None,
            fy_beats_pacejka: true,
            percentile: None,
            limits: vec![Limit {
                speed_kmh: None,
                wheel: None,
                limits: GATES.map(Some),
                grip: None,
                line: 0,
            }],
        }
    }

    /// The shipped regression gate for a sweep under `protocol` at `sensor_preset`.
    pub fn default_path(protocol: Protocol, sensor_preset: &str) -> PathBuf {
        match protocol {
            Protocol::Realistic => gate_dir().join(format!("regression-{sensor_preset}.toml")),
            Protocol::Seed => gate_dir().join(format!("seed-protocol-{sensor_preset}.toml")),
        }
    }

    /// `--gate` as given: `seed`, a file, or (None) the shipped default for
    /// the sweep's protocol and preset.
    pub fn resolve(arg: Option<&str>, protocol: Protocol, sensor_preset: &str) -> Result<Gate> {
        match arg {
            Some("seed") => Ok(Gate::seed()),
            Some(path) => Gate::load(Path::new(path)),
            None => {
                let path = Gate::default_path(protocol, sensor_preset);
                if !path.is_file() {
                    return Err(Error::usage(format!(
                        "no shipped gate for protocol `{}` at sensor preset `{sensor_preset}` ({} is missing): \
                         give one with --gate FILE.toml or --gate seed",
                        protocol.name(),
                        path.display()
                    )));
                }
                Gate::load(&path)
            }
        }
    }

    /// Reads a gate file; errors name the file, line and field.
    pub fn load(path: &Path) -> Result<Gate> {
        let meta = std::fs::metadata(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        if !meta.is_file() || meta.len() > 1 << 20 {
            return Err(InputError::new(path, "expected a gate file (TOML, at most 1 MiB)").into());
        }
        let text =
            std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        Gate::parse(path, &text)
    }

    /// Parses the text of gate file `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Gate> {
        let raw: GateToml = toml::from_str(text).map_err(|e| InputError::from_toml(path, text, &e))?;
        let at = |offset: usize, field: &str, m: String| {
            Error::Input(InputError::new(path, m).at_line(line_of(text, offset)).field(field))
        };
        let protocol = match &raw.protocol {
            None => None,
            Some(p) => Some(match p.get_ref().as_str() {
                "realistic" => Protocol::Realistic,
                "seed" => Protocol::Seed,
                other => {
                    return Err(at(
                        p.span().start,
                        "protocol",
                        format!("expected `realistic` or `seed`, found `{other}`"),
                    ));
                }
            }),
        };
        let percentile = match &raw.percentile {
            None => None,
            Some(p) => {
                let x = *p.get_ref();
                if !(x > 0.0 && x <= 100.0) {
                    return Err(at(
                        p.span().start,
                        "percentile",
                        format!("expected a percentile in (0, 100], found {}", crate::error::num(x)),
                    ));
                }
                Some(x)
            }
        };
        let mut limits = Vec::new();
        for l in &raw.limit {
            let wheel = match &l.wheel {
                None => None,
                Some(w) => Some(Wheel::from_name(w.get_ref()).ok_or_else(|| {
                    at(w.span().start, "wheel", format!("expected L1, R1, L2 or R2, found `{}`", w.get_ref()))
                })?),
            };
            let values = [&l.alpha, &l.fz, &l.fx, &l.fy];
            let mut cells = [None; 4];
            for (q, v) in Quantity::ALL.iter().zip(values) {
                if let Some(v) = v {
                    let x = *v.get_ref();
                    if !(x.is_finite() && x > 0.0) {
                        return Err(at(
                            v.span().start,
                            q.name(),
                            format!(
                                "expected a limit > 0 on the normalized error, found {}",
                                crate::error::num(x)
                            ),
                        ));
                    }
                    cells[*q as usize] = Some(x);
                }
            }
            let grip = match &l.grip {
                None => None,
                Some(v) => {
                    let x = *v.get_ref();
                    if !(x.is_finite() && x > 0.0) {
                        return Err(at(
                            v.span().start,
                            "grip",
                            format!(
                                "expected a limit > 0 on the grip estimate's rms error, found {}",
                                crate::error::num(x)
                            ),
                        ));
                    }
                    Some(x)
                }
            };
            // The entry's line: its first key's.
            let first = [
                l.speed_kmh.as_ref().map(|s| s.span().start),
                l.wheel.as_ref().map(|w| w.span().start),
                l.grip.as_ref().map(|g| g.span().start),
            ]
            .into_iter()
            .chain(values.iter().map(|v| v.as_ref().map(|v| v.span().start)))
            .flatten()
            .min();
            let line = first.map_or(0, |o| line_of(text, o));
            if cells.iter().all(Option::is_none) && grip.is_none() {
                return Err(Error::Input(
                    InputError::new(path, "a [[limit]] entry sets none of alpha, fz, fx, fy, grip")
                        .at_line(line.max(1)),
                ));
            }
            let speed_kmh = match &l.speed_kmh {
                None => None,
                Some(s) => Some(s.get_ref().key().ok_or_else(|| {
                    at(
                        s.span().start,
                        "speed_kmh",
                        format!("expected a speed > 0 [km/h] (30 or \"30\"), found {}", s.get_ref().shown()),
                    )
                })?),
            };
            let limit = Limit { speed_kmh, wheel, limits: cells, grip, line };
            if let Some(twin) = limits.iter().find(|o: &&Limit| {
                o.speed_kmh == limit.speed_kmh
                    && o.wheel == limit.wheel
                    && ((0..4).any(|q| o.limits[q].is_some() && limit.limits[q].is_some())
                        || (o.grip.is_some() && limit.grip.is_some()))
            }) {
                return Err(Error::Input(
                    InputError::new(
                        path,
                        format!(
                            "this entry sets a limit the entry at line {} already sets for the same cells",
                            twin.line
                        ),
                    )
                    .at_line(line.max(1)),
                ));
            }
            limits.push(limit);
        }
        Ok(Gate {
            source: path.display().to_string(),
            description: raw.description,
            sensor_preset: raw.sensor_preset.map(|s| s.into_inner()),
            protocol,
            road_friction: raw.road_friction,
            swd_amplitude: raw.swd_amplitude,
            fy_beats_pacejka: raw.fy_beats_pacejka,
            percentile,
            limits,
        })
    }

    /// The limit of one cell and quantity (None: not gated).
    pub fn limit(&self, speed: &str, wheel: Wheel, q: Quantity) -> Option<f64> {
        self.limits
            .iter()
            .filter(|l| l.covers(speed, wheel) && l.limits[q as usize].is_some())
            .max_by_key(|l| l.specificity())
            .and_then(|l| l.limits[q as usize])
    }

    /// The grip limit of one cell (None: not gated).
    pub fn grip_limit(&self, speed: &str, wheel: Wheel) -> Option<f64> {
        self.limits
            .iter()
            .filter(|l| l.covers(speed, wheel) && l.grip.is_some())
            .max_by_key(|l| l.specificity())
            .and_then(|l| l.grip)
    }

    /// Every gate on `report`'s Table 1 (and its grip table). Refuses (exit 2) a report of
    /// another sensor preset or protocol than the file names.
    pub fn check(&self, report: &SweepReport) -> Result<Vec<GateResult>> {
        if let Some(p) = self.percentile {
            return Err(Error::usage(format!(
                "the gate {} bounds the P{} of each cell over a campaign's draws: give it to `itire campaign --gate`, \
                 a sweep is one draw",
                self.source,
                crate::error::num(p)
            )));
        }
        self.check_cells(report)
    }

    /// [`Self::check`] of the cells of `report` whatever they are (a campaign's
    /// percentile tables, [`crate::campaign::check_gate`]).
    pub(crate) fn check_cells(&self, report: &SweepReport) -> Result<Vec<GateResult>> {
        if let Some(p) = &self.sensor_preset
            && *p != report.sensor_preset
        {
            return Err(Error::usage(format!(
                "the gate {} is for sensor preset `{p}`, the sweep ran at `{}`",
                self.source, report.sensor_preset
            )));
        }
        if let Some(p) = self.protocol
            && p != report.protocol
        {
            return Err(Error::usage(format!(
                "the gate {} is for protocol `{}`, the sweep ran under `{}`",
                self.source,
                p.name(),
                report.protocol.name()
            )));
        }
        let plan = report.plan.as_ref();
        let cases = [
            ("road_friction", "--friction", self.road_friction, plan.and_then(|p| p.road_friction)),
            ("swd_amplitude", "--swd-amplitude", self.swd_amplitude, plan.and_then(|p| p.swd_amplitude)),
        ];
        for (key, option, want, ran) in cases {
            if let Some(want) = want
                && ran != Some(want)
            {
                let ran = ran.map_or_else(|| format!("without {option}"), |v| format!("with {option} {v}"));
                return Err(Error::usage(format!(
                    "the gate {} is for a sweep with {option} {want} ({key}), the sweep ran {ran}",
                    self.source
                )));
            }
        }
        let mut out = Vec::new();
        for (speed, wheels) in &report.table1 {
            for w in Wheel::ALL {
                if let Some(limit) = self.grip_limit(speed, w) {
                    let value = report
                        .grip
                        .get(speed)
                        .and_then(|t| t.get(w.name()))
                        .and_then(|c| c.get("rms"))
                        .copied()
                        .unwrap_or(f64::NAN);
                    out.push(GateResult {
                        speed_kmh: speed.clone(),
                        wheel: w.name().into(),
                        quantity: "grip".into(),
                        value,
                        limit,
                        passed: value <= limit,
                    });
                }
                let Some(cells) = wheels.get(w.name()) else { continue };
                for q in Quantity::ALL {
                    if let Some(limit) = self.limit(speed, w, q) {
                        let value = cells.get(q.name()).copied().unwrap_or(f64::NAN);
                        out.push(GateResult {
                            speed_kmh: speed.clone(),
                            wheel: w.name().into(),
                            quantity: q.name().into(),
                            value,
                            limit,
                            passed: value <= limit,
                        });
                    }
                }
                if self.fy_beats_pacejka
                    && let Some(t3) = report.table3.get(speed).and_then(|t| t.get(w.name()))
                {
                    let (fuzzy, pacejka) = (t3["fuzzy"], t3["pacejka"]);
                    out.push(GateResult {
                        speed_kmh: speed.clone(),
                        wheel: w.name().into(),
                        quantity: "fy_vs_pacejka".into(),
                        value: fuzzy,
                        limit: pacejka,
                        passed: fuzzy < pacejka,
                    });
                }
            }
        }
        Ok(out)
    }
}

/// The failed gates of `results`, one line each.
pub fn failures(results: &[GateResult]) -> Vec<String> {
    results
        .iter()
        .filter(|g| !g.passed)
        .map(|g| format!("{} km/h {} {}: {:.4} > {:.4}", g.speed_kmh, g.wheel, g.quantity, g.value, g.limit))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Gate> {
        Gate::parse(Path::new("g.toml"), text)
    }

    #[test]
    fn the_most_specific_entry_wins() {
        let g = parse(
            "[[limit]]\nalpha = 0.1\nfx = 0.5\n[[limit]]\nspeed_kmh = \"30\"\nalpha = 0.2\n\
             [[limit]]\nspeed_kmh = \"30\"\nwheel = \"L1\"\nalpha = 0.3\n[[limit]]\nwheel = \"R2\"\nfz = 0.05\n",
        )
        .unwrap();
        assert_eq!(g.limit("30", Wheel::L1, Quantity::Alpha), Some(0.3));
        assert_eq!(g.limit("30", Wheel::R1, Quantity::Alpha), Some(0.2));
        assert_eq!(g.limit("50", Wheel::L1, Quantity::Alpha), Some(0.1));
        assert_eq!(g.limit("30", Wheel::L1, Quantity::Fx), Some(0.5), "from the catch-all");
        assert_eq!(g.limit("80", Wheel::R2, Quantity::Fz), Some(0.05));
        assert_eq!(g.limit("80", Wheel::L2, Quantity::Fz), None, "not gated");
    }

    #[test]
    fn bad_files_name_line_and_field() {
        let cases = [
            ("[[limit]]\nalpha = -0.1\n", 2, "alpha"),
            ("[[limit]]\nwheel = \"L3\"\nalpha = 0.1\n", 2, "wheel"),
            ("[[limit]]\nalpha = 0.1\nfzz = 0.2\n", 3, "fzz"),
            ("protocol = \"carsim\"\n", 1, "protocol"),
            ("[[limit]]\nspeed_kmh = \"fast\"\nfz = 0.1\n", 2, "speed_kmh"),
            ("[[limit]]\nfx = \"big\"\n", 2, "fx"),
            ("percentile = 0\n[[limit]]\nfx = 1.0\n", 1, "percentile"),
        ];
        for (text, line, field) in cases {
            let e = parse(text).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{text}");
            let m = e.to_string();
            assert!(m.contains(&format!("g.toml:{line}")) && m.contains(field), "{text}: {m}");
        }
        let twice = parse("[[limit]]\nfx = 0.1\n[[limit]]\nfx = 0.2\n").unwrap_err().to_string();
        assert!(twice.contains("g.toml:4") && twice.contains("line 2"), "{twice}");
        let grip = parse("[[limit]]\ngrip = 0\n").unwrap_err().to_string();
        assert!(grip.contains("g.toml:2") && grip.contains("grip"), "{grip}");
        let g = parse("[[limit]]\ngrip = 0.1\n[[limit]]\nwheel = \"L1\"\ngrip = 0.2\n").unwrap();
        assert_eq!((g.grip_limit("80", Wheel::L1), g.grip_limit("80", Wheel::R1)), (Some(0.2), Some(0.1)));
        let empty = parse("[[limit]]\nspeed_kmh = \"30\"\n").unwrap_err().to_string();
        assert!(empty.contains("g.toml:2") && empty.contains("none of"), "{empty}");
    }

    #[test]
    fn the_seed_gate_is_the_seed_tables_worst_cells() {
        let worst = Quantity::ALL.map(|q| {
            crate::tables::SEED_TABLE1
                .iter()
                .flat_map(|(_, t)| t.iter().map(move |w| w[q as usize]))
                .fold(0.0, f64::max)
        });
        assert_eq!(worst, GATES);
        let g = Gate::seed();
        assert_eq!(g.limit("30", Wheel::R1, Quantity::Fx), Some(0.419));
    }
}
