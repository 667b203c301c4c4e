//! Roads: the friction under each contact patch, by position.
//!
//! A road is a base friction scale and zones over it (the last zone that
//! holds a point wins). The four kinds a maneuver file names are sugar over
//! that one model:
//! - `uniform`: one friction everywhere (`mu`);
//! - `split`: `left_mu` where world y ≥ `split_y_m`, `right_mu` below it
//!   (split-µ);
//! - `step`: `mu` before world x = `step_x_m` along the course, `after_mu`
//!   from there on (dry → wet, wet → dry);
//! - `patches`: `mu` with rectangles of another friction (`patches`).
//!
//! The friction is a scale of the tire's friction factors (LMUX, LMUY) against
//! the surface the `.tir` files were fitted on (1 = that surface, ~0.5 a wet
//! road). The vehicle evaluates it at each contact patch every step
//! ([`Road::mu_at`]) and scales that wheel's tire with it, so the truth's
//! `mu_x`/`mu_y` carry the road under the patch.

use std::path::Path;

use serde::Deserialize;

use crate::error::{InputError, line_of_field, num};

/// The friction scales a road may have (the vehicle file's `[road]
/// friction_scale` and `--friction` are held to the same range).
pub const MU_RANGE: std::ops::RangeInclusive<f64> = 0.05..=2.0;

/// A rectangle of the road, world frame; a missing bound is open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zone {
    pub x_from: f64,
    pub x_to: f64,
    pub y_from: f64,
    pub y_to: f64,
    pub mu: f64,
}

impl Zone {
    fn holds(&self, x: f64, y: f64) -> bool {
        x >= self.x_from && x < self.x_to && y >= self.y_from && y < self.y_to
    }
}

/// A road: a base friction and zones over it.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// The road's name (a maneuver file's `[[road]] name`, `uniform-MU` for one friction).
    pub name: String,
    pub base: f64,
    pub zones: Vec<Zone>,
    /// Where the friction changes along the course (step roads): world x \[m].
    pub step_x: Option<f64>,
}

impl Road {
    /// One friction everywhere.
    pub fn uniform(mu: f64) -> Road {
        Road { name: format!("uniform-{}", num(mu)), base: mu, zones: Vec::new(), step_x: None }
    }

    /// The friction scale at world (x, y).
    #[inline]
    pub fn mu_at(&self, x: f64, y: f64) -> f64 {
        self.zones.iter().rev().find(|z| z.holds(x, y)).map_or(self.base, |z| z.mu)
    }

    /// The friction scale when the road is one friction everywhere.
    pub fn uniform_mu(&self) -> Option<f64> {
        self.zones.is_empty().then_some(self.base)
    }
}

/// How a maneuver file describes a road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoadKind {
    Uniform,
    Split,
    Step,
    Patches,
}

/// One rectangle of a `patches` road.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchFile {
    #[serde(default)]
    pub x_from_m: Option<f64>,
    #[serde(default)]
    pub x_to_m: Option<f64>,
    #[serde(default)]
    pub y_from_m: Option<f64>,
    #[serde(default)]
    pub y_to_m: Option<f64>,
    pub mu: f64,
}

/// A `[[road]]` table of a maneuver file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadFile {
    pub name: String,
    pub kind: RoadKind,
    /// uniform, step (before the step), patches (around them).
    #[serde(default)]
    pub mu: Option<f64>,
    /// split: friction left and right of `split_y_m`.
    #[serde(default)]
    pub left_mu: Option<f64>,
    #[serde(default)]
    pub right_mu: Option<f64>,
    #[serde(default)]
    pub split_y_m: Option<f64>,
    /// step: world x of the step and the friction after it.
    #[serde(default)]
    pub step_x_m: Option<f64>,
    #[serde(default)]
    pub after_mu: Option<f64>,
    #[serde(default)]
    pub patches: Vec<PatchFile>,
}

impl RoadFile {
    /// The road this table describes, checked: `index` is the table's place
    /// among the file's `[[road]]` tables, `text` the file's text (for lines).
    pub fn build(&self, path: &Path, text: &str, index: usize) -> Result<Road, InputError> {
        let err = |field: &str, msg: String| {
            let full = format!("road[{index}].{field}");
            let mut e = InputError::new(path, msg).field(full.clone());
            if let Some(line) = line_of_field(text, &full) {
                e = e.at_line(line);
            }
            e
        };
        let mu = |field: &str, v: Option<f64>| -> Result<f64, InputError> {
            let Some(v) = v else {
                return Err(err(field, format!("a {:?} road needs {field}", self.kind).to_lowercase()));
            };
            if v.is_finite() && MU_RANGE.contains(&v) {
                Ok(v)
            } else {
                Err(err(
                    field,
                    format!(
                        "friction scale {}: expected {} ..= {} (1 = the surface the .tir files were fitted on)",
                        num(v),
                        MU_RANGE.start(),
                        MU_RANGE.end()
                    ),
                ))
            }
        };
        let finite = |field: &str, v: Option<f64>, open: f64| -> Result<f64, InputError> {
            match v {
                None => Ok(open),
                Some(v) if v.is_finite() && v.abs() <= 1e5 => Ok(v),
                Some(v) => Err(err(field, format!("{}: expected a position within ±100 km", num(v)))),
            }
        };
        let unused = |fields: &[(&str, bool)]| -> Result<(), InputError> {
            for (field, present) in fields {
                if *present {
                    return Err(err(
                        field,
                        format!("does not apply to a {:?} road", self.kind).to_lowercase(),
                    ));
                }
            }
            Ok(())
        };
        if self.name.trim().is_empty() || self.name.contains(['/', ',', ' ']) {
            return Err(err("name", "expected a non-empty name without spaces, commas or slashes".into()));
        }
        let inf = f64::INFINITY;
        let (base, zones, step_x) = match self.kind {
            RoadKind::Uniform => {
                unused(&[
                    ("left_mu", self.left_mu.is_some()),
                    ("right_mu", self.right_mu.is_some()),
                    ("split_y_m", self.split_y_m.is_some()),
                    ("step_x_m", self.step_x_m.is_some()),
                    ("after_mu", self.after_mu.is_some()),
                    ("patches", !self.patches.is_empty()),
                ])?;
                (mu("mu", self.mu)?, Vec::new(), None)
            }
            RoadKind::Split => {
                unused(&[
                    ("mu", self.mu.is_some()),
                    ("step_x_m", self.step_x_m.is_some()),
                    ("after_mu", self.after_mu.is_some()),
                    ("patches", !self.patches.is_empty()),
                ])?;
                let left = mu("left_mu", self.left_mu)?;
                let right = mu("right_mu", self.right_mu)?;
                let y = finite("split_y_m", self.split_y_m, 0.0)?;
                (left, vec![Zone { x_from: -inf, x_to: inf, y_from: -inf, y_to: y, mu: right }], None)
            }
            RoadKind::Step => {
                unused(&[
                    ("left_mu", self.left_mu.is_some()),
                    ("right_mu", self.right_mu.is_some()),
                    ("split_y_m", self.split_y_m.is_some()),
                    ("patches", !self.patches.is_empty()),
                ])?;
                let before = mu("mu", self.mu)?;
                let after = mu("after_mu", self.after_mu)?;
                let Some(x) = self.step_x_m else {
                    return Err(err("step_x_m", "a step road needs step_x_m (world x of the step)".into()));
                };
                let x = finite("step_x_m", Some(x), 0.0)?;
                (before, vec![Zone { x_from: x, x_to: inf, y_from: -inf, y_to: inf, mu: after }], Some(x))
            }
            RoadKind::Patches => {
                unused(&[
                    ("left_mu", self.left_mu.is_some()),
                    ("right_mu", self.right_mu.is_some()),
                    ("split_y_m", self.split_y_m.is_some()),
                    ("step_x_m", self.step_x_m.is_some()),
                    ("after_mu", self.after_mu.is_some()),
                ])?;
                let base = mu("mu", self.mu)?;
                if self.patches.is_empty() {
                    return Err(err("patches", "a patches road needs at least one patch".into()));
                }
                let mut zones = Vec::new();
                for (i, p) in self.patches.iter().enumerate() {
                    let f = |name: &str| format!("patches[{i}].{name}");
                    let zone = Zone {
                        x_from: finite(&f("x_from_m"), p.x_from_m, -inf)?,
                        x_to: finite(&f("x_to_m"), p.x_to_m, inf)?,
                        y_from: finite(&f("y_from_m"), p.y_from_m, -inf)?,
                        y_to: finite(&f("y_to_m"), p.y_to_m, inf)?,
                        mu: mu(&f("mu"), Some(p.mu))?,
                    };
                    if zone.x_from >= zone.x_to {
                        return Err(err(&f("x_to_m"), "expected x_to_m > x_from_m".into()));
                    }
                    if zone.y_from >= zone.y_to {
                        return Err(err(&f("y_to_m"), "expected y_to_m > y_from_m".into()));
                    }
                    zones.push(zone);
                }
                (base, zones, None)
            }
        };
        Ok(Road { name: self.name.clone(), base, zones, step_x })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn road(toml_text: &str) -> Result<Road, InputError> {
        #[derive(Deserialize)]
        struct F {
            road: Vec<RoadFile>,
        }
        let f: F = toml::from_str(toml_text).unwrap();
        f.road[0].build(Path::new("m.toml"), toml_text, 0)
    }

    #[test]
    fn kinds_give_the_friction_under_a_point() {
        let r =
            road("[[road]]\nname = \"split\"\nkind = \"split\"\nleft_mu = 1.0\nright_mu = 0.3\n").unwrap();
        assert_eq!(r.mu_at(10.0, 0.5), 1.0);
        assert_eq!(r.mu_at(10.0, -0.5), 0.3);
        let r = road("[[road]]\nname = \"s\"\nkind = \"step\"\nmu = 1.0\nafter_mu = 0.5\nstep_x_m = 80.0\n")
            .unwrap();
        assert_eq!(r.mu_at(79.9, 0.0), 1.0);
        assert_eq!(r.mu_at(80.0, 3.0), 0.5);
        let r = road(
            "[[road]]\nname = \"p\"\nkind = \"patches\"\nmu = 0.8\npatches = [{ x_from_m = 5.0, x_to_m = 6.0, mu = 0.2 }]\n",
        )
        .unwrap();
        assert_eq!(r.mu_at(5.5, -100.0), 0.2);
        assert_eq!(r.mu_at(6.0, 0.0), 0.8);
    }

    #[test]
    fn bad_roads_name_file_line_and_field() {
        let e =
            road("[[road]]\nname = \"s\"\nkind = \"split\"\nleft_mu = 1.0\nright_mu = 7.0\n").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("road[0].right_mu"));
        assert_eq!(e.line, Some(5));
        assert!(e.message.contains("expected 0.05 ..= 2"), "{e}");
        let e = road("[[road]]\nname = \"s\"\nkind = \"step\"\nmu = 1.0\nafter_mu = 0.5\n").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("road[0].step_x_m"));
        let e = road("[[road]]\nname = \"u\"\nkind = \"uniform\"\nmu = 1.0\nleft_mu = 0.5\n").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("road[0].left_mu"));
        assert_eq!(e.line, Some(5));
    }
}
