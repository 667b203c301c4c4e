//! The campaign file (TOML): what a campaign runs.
//!
//! ```toml
//! description = "what the campaign answers"
//! maneuvers = ["dlc", "lc", "swd"]   # optional (default: the sweep's dlc, lc, swd)
//! speeds_kmh = [30, 50, 80]          # optional (default: the sweep's 30, 50, 80)
//! vehicle = "../vehicles/f3.toml"    # optional, relative to this file (default: the built-in car)
//! sensor_preset = "modern"           # optional (default: the vehicle file's)
//! protocol = "realistic"             # optional: `realistic` or `seed`
//! gate = "../gates/campaign-modern.toml"  # optional: what `--gate` without a value applies
//!
//! [run_seeds]                        # the run seeds: noise, drift, faults of every run
//! base = 1                           # optional (default 1)
//! count = 20
//!
//! [unit_draws]                       # the sensor units: `variation.seed` of every tire's unit
//! base = 2019                        # optional (default: the sensor config's variation.seed)
//! count = 5
//!
//! [[road]]                           # optional, repeated: each road runs the whole product
//! friction = 0.5                     # road friction scale (default: the vehicle file's road)
//! ```
//!
//! A `[[road]]` entry without `friction` is the vehicle file's road. The key `table` of a
//! `[[road]]` entry is reserved for road tables (a friction that varies along the road); an
//! itire without them refuses it by name.

use crate::error::{InputError, Result};
use crate::node::Protocol;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// The most runs one campaign file may ask for.
pub const MAX_RUNS: usize = 1_000_000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignToml {
    #[serde(default)]
    description: String,
    maneuvers: Option<Spanned<Vec<String>>>,
    speeds_kmh: Option<Spanned<Vec<f64>>>,
    vehicle: Option<Spanned<String>>,
    sensor_preset: Option<Spanned<String>>,
    protocol: Option<Spanned<String>>,
    gate: Option<Spanned<String>>,
    run_seeds: Option<Spanned<DrawsToml>>,
    unit_draws: Option<Spanned<DrawsToml>>,
    #[serde(default)]
    road: Vec<Spanned<RoadToml>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DrawsToml {
    base: Option<Spanned<i64>>,
    count: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RoadToml {
    friction: Option<Spanned<f64>>,
    table: Option<Spanned<String>>,
}

/// One road of a campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Road {
    /// Road friction scale of every run on it (None: the vehicle file's road).
    pub friction: Option<f64>,
}

impl Road {
    /// `vehicle` (the vehicle file's road) or `mu0.5`.
    pub fn label(&self) -> String {
        match self.friction {
            None => "vehicle".into(),
            Some(mu) => format!("mu{mu}"),
        }
    }
}

/// A read campaign file.
#[derive(Debug, Clone)]
pub struct CampaignFile {
    pub path: PathBuf,
    pub description: String,
    pub maneuvers: Vec<String>,
    pub speeds_kmh: Vec<f64>,
    /// The vehicle file as the campaign file writes it (None: the built-in car).
    pub vehicle: Option<String>,
    pub sensor_preset: Option<String>,
    pub protocol: Protocol,
    /// The gate file, resolved against the campaign file's folder.
    pub gate: Option<PathBuf>,
    pub run_seed_base: u64,
    pub run_seeds: usize,
    /// None: the sensor config's `variation.seed`.
    pub unit_seed_base: Option<u64>,
    pub unit_draws: usize,
    pub roads: Vec<Road>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

impl CampaignFile {
    /// Reads a campaign file; errors name the file, line and field.
    pub fn load(path: &Path) -> Result<CampaignFile> {
        let meta = std::fs::metadata(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        if !meta.is_file() || meta.len() > 1 << 20 {
            return Err(InputError::new(path, "expected a campaign file (TOML, at most 1 MiB)").into());
        }
        let text =
            std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        Self::parse(path, &text)
    }

    /// The vehicle file the runs use.
    pub fn vehicle_path(&self) -> PathBuf {
        match &self.vehicle {
            None => crate::scenario::default_vehicle_path(),
            Some(v) => self.path.parent().unwrap_or(Path::new(".")).join(v),
        }
    }

    /// Parses the text of campaign file `path`.
    pub fn parse(path: &Path, text: &str) -> Result<CampaignFile> {
        let raw: CampaignToml = toml::from_str(text).map_err(|e| InputError::from_toml(path, text, &e))?;
        let at = |offset: usize, field: &str, m: String| {
            InputError::new(path, m).at_line(line_of(text, offset)).field(field)
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        let maneuvers = match raw.maneuvers {
            None => vec!["dlc".into(), "lc".into(), "swd".into()],
            Some(m) => {
                if m.get_ref().is_empty() || m.get_ref().iter().any(|n| n.trim().is_empty()) {
                    return Err(at(
                        m.span().start,
                        "maneuvers",
                        "expected a list of maneuver names or files, none empty".into(),
                    )
                    .into());
                }
                m.into_inner()
            }
        };
        let speeds_kmh = match raw.speeds_kmh {
            None => vec![30.0, 50.0, 80.0],
            Some(s) => {
                let (lo, hi) =
                    (crate::scenario::SPEED_RANGE_KMH.start(), crate::scenario::SPEED_RANGE_KMH.end());
                let bad =
                    s.get_ref().iter().find(|&&v| crate::scenario::check_speed(v, "speeds_kmh").is_err());
                if s.get_ref().is_empty() || bad.is_some() {
                    let found = bad.map_or("an empty list".to_string(), |v| crate::error::num(*v));
                    return Err(at(
                        s.span().start,
                        "speeds_kmh",
                        format!("expected a list of speeds in {lo} ..= {hi} km/h, found {found}"),
                    )
                    .into());
                }
                s.into_inner()
            }
        };
        let protocol = match &raw.protocol {
            None => Protocol::Realistic,
            Some(p) => match p.get_ref().as_str() {
                "realistic" => Protocol::Realistic,
                "seed" => Protocol::Seed,
                other => {
                    return Err(at(
                        p.span().start,
                        "protocol",
                        format!("expected `realistic` or `seed`, found `{other}`"),
                    )
                    .into());
                }
            },
        };
        let draws = |d: &Option<Spanned<DrawsToml>>, name: &str| -> Result<(Option<u64>, usize)> {
            let Some(d) = d else {
                return Err(InputError::new(
                    path,
                    format!("no [{name}] section: expected `count` (and an optional `base`)"),
                )
                .field(name)
                .into());
            };
            let base = match &d.get_ref().base {
                None => None,
                Some(b) => Some(u64::try_from(*b.get_ref()).map_err(|_| {
                    at(
                        b.span().start,
                        &format!("{name}.base"),
                        format!("expected a seed ≥ 0, found {}", b.get_ref()),
                    )
                })?),
            };
            let count = match &d.get_ref().count {
                None => {
                    return Err(
                        at(d.span().start, &format!("{name}.count"), "expected a count ≥ 1".into()).into()
                    );
                }
                Some(c) => match usize::try_from(*c.get_ref()) {
                    Ok(n) if (1..=MAX_RUNS).contains(&n) => n,
                    _ => {
                        return Err(at(
                            c.span().start,
                            &format!("{name}.count"),
                            format!("expected a count in 1 ..= {MAX_RUNS}, found {}", c.get_ref()),
                        )
                        .into());
                    }
                },
            };
            if let Some(b) = base
                && b.checked_add(count as u64).is_none()
            {
                return Err(InputError::new(path, format!("{name}: base + count overflows a 64-bit seed"))
                    .field(name)
                    .into());
            }
            Ok((base, count))
        };
        let (run_seed_base, run_seeds) = draws(&raw.run_seeds, "run_seeds")?;
        let (unit_seed_base, unit_draws) = draws(&raw.unit_draws, "unit_draws")?;
        let mut roads = Vec::new();
        for r in &raw.road {
            let line = line_of(text, r.span().start);
            if let Some(t) = &r.get_ref().table {
                return Err(at(
                    t.span().start,
                    "road.table",
                    "road tables are not supported by this itire (a road takes `friction` only)".into(),
                )
                .into());
            }
            let friction = match &r.get_ref().friction {
                None => None,
                Some(f) => {
                    let mu = *f.get_ref();
                    if !(0.05..=2.0).contains(&mu) {
                        return Err(at(
                            f.span().start,
                            "road.friction",
                            format!(
                                "expected a road friction scale in 0.05 ..= 2, found {}",
                                crate::error::num(mu)
                            ),
                        )
                        .into());
                    }
                    Some(mu)
                }
            };
            let road = Road { friction };
            if roads.contains(&road) {
                return Err(InputError::new(path, format!("road {} is given twice", road.label()))
                    .at_line(line)
                    .field("road")
                    .into());
            }
            roads.push(road);
        }
        if roads.is_empty() {
            roads.push(Road { friction: None });
        }
        let n = maneuvers.len() * speeds_kmh.len() * run_seeds * unit_draws * roads.len();
        if n > MAX_RUNS {
            return Err(
                InputError::new(path, format!("the campaign asks for {n} runs: at most {MAX_RUNS}")).into()
            );
        }
        Ok(CampaignFile {
            path: path.to_path_buf(),
            description: raw.description,
            maneuvers,
            speeds_kmh,
            vehicle: raw.vehicle.map(Spanned::into_inner),
            sensor_preset: raw.sensor_preset.map(Spanned::into_inner),
            protocol,
            gate: raw.gate.map(|g| dir.join(g.into_inner())),
            run_seed_base: run_seed_base.unwrap_or(1),
            run_seeds,
            unit_seed_base,
            unit_draws,
            roads,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<CampaignFile> {
        CampaignFile::parse(Path::new("c.toml"), text)
    }

    #[test]
    fn defaults_and_product() {
        let c = parse("[run_seeds]\ncount = 3\n[unit_draws]\ncount = 2\n").unwrap();
        assert_eq!(c.maneuvers, ["dlc", "lc", "swd"]);
        assert_eq!(c.speeds_kmh, [30.0, 50.0, 80.0]);
        assert_eq!((c.run_seed_base, c.run_seeds, c.unit_seed_base, c.unit_draws), (1, 3, None, 2));
        assert_eq!(c.roads, [Road { friction: None }]);
        let c = parse(
            "speeds_kmh = [40]\n[run_seeds]\nbase = 7\ncount = 1\n[unit_draws]\nbase = 5\ncount = 1\n\
             [[road]]\n[[road]]\nfriction = 0.5\n",
        )
        .unwrap();
        assert_eq!(c.roads.iter().map(Road::label).collect::<Vec<_>>(), ["vehicle", "mu0.5"]);
        assert_eq!((c.run_seed_base, c.unit_seed_base), (7, Some(5)));
    }

    #[test]
    fn bad_files_name_line_and_field() {
        let ok = "[run_seeds]\ncount = 3\n[unit_draws]\ncount = 2\n";
        let cases = [
            (format!("speeds_kmh = [30, 900]\n{ok}"), 1, "speeds_kmh"),
            (format!("maneuvers = []\n{ok}"), 1, "maneuvers"),
            (format!("protocol = \"carsim\"\n{ok}"), 1, "protocol"),
            (format!("colour = 1\n{ok}"), 1, "colour"),
            ("[run_seeds]\ncount = 0\n[unit_draws]\ncount = 2\n".into(), 2, "run_seeds.count"),
            ("[run_seeds]\ncount = 2\nbase = -1\n[unit_draws]\ncount = 2\n".into(), 3, "run_seeds.base"),
            (format!("{ok}[[road]]\nfriction = 3\n"), 6, "road.friction"),
            (format!("{ok}[[road]]\ntable = \"wet.csv\"\n"), 6, "road.table"),
            (format!("{ok}[[road]]\nfriction = 0.5\n[[road]]\nfriction = 0.5\n"), 7, "road"),
        ];
        for (text, line, field) in cases {
            let e = parse(&text).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{text}");
            let m = e.to_string();
            assert!(m.contains(&format!("c.toml:{line}")) && m.contains(field), "{text}: {m}");
        }
        let e = parse("[run_seeds]\ncount = 2\n").unwrap_err().to_string();
        assert!(e.contains("unit_draws"), "{e}");
    }
}
