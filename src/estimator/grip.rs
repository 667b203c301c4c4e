//! The grip estimate: each tire's friction utilization from its force
//! estimates and the friction its calibration measured on the rig.
//!
//! ```text
//! û = √(F̂x² + F̂y²) / (µ_ref(F̂z) · F̂z)
//! µ_ref(Fz) = the rig's peak force coefficient max √(Fx² + Fy²)/Fz at load Fz,
//!             linear between the rig's load levels, flat beyond them
//! ```
//!
//! `µ_ref` comes from the rig rows on the rig's reference surface (road
//! friction 1, the surface the tire file was fitted on): one peak per load
//! level over every speed, slip and slip ratio the rig ran there. The model is written as plain data
//! (`grip.json`, [`GRIP_FILE`]) beside the cascade's blocks; it sees the
//! cascade's estimates only, never the truth.
//!
//! What it cannot see: the road. The strain model's adhesion/sliding split
//! moves with utilization, but at the features' resolution a tire at the
//! same forces on a wet road gives the same features as on the dry rig
//! (measured: under 1 µε at equal Fy between road frictions 1.0 and 0.5,
//! docs/estimator.md), so û is the utilization of the rig's friction. On a
//! road of friction µ the true utilization is û · µ_ref/µ.

use crate::error::{InputError, Result, write_atomic};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const GRIP_FILE: &str = "grip.json";
/// The `format` of the grip files this build writes and reads.
pub const GRIP_FORMAT: &str = "itire-grip-1";

/// Below this F̂z [N] the utilization divides by it instead (an airborne
/// wheel's estimate stays finite).
const MIN_LOAD: f64 = 50.0;

/// Utilization at which α stops being observable well: below it the force
/// still grows with the slip (on the rig tire at 900 N, û = 0.80 at 2.5°,
/// the peak at 7°); from [`PAST_PEAK`] on the force barely moves with the
/// slip (û ≥ 0.95 from 4° on, and past the peak the force falls to 0.977 of
/// its peak at 14°), so α cannot be read from it.
pub const NEAR_PEAK: f64 = 0.80;
pub const PAST_PEAK: f64 = 0.95;

/// The grip model of one axle's tire (`grip.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripModel {
    pub format: String,
    /// What the numbers mean, for whoever opens the file.
    pub formula: String,
    /// The rig's road friction the peaks were read at (1 = the tire file's surface).
    pub reference_friction: f64,
    /// Load levels (N), rising, and the peak force coefficient at each.
    pub loads: Vec<f64>,
    pub peak: Vec<f64>,
    /// Utilization thresholds of the slip regions ([`NEAR_PEAK`], [`PAST_PEAK`]).
    pub near_peak: f64,
    pub past_peak: f64,
}

const FORMULA: &str = "u = sqrt(fx^2 + fy^2) / (mu_ref(fz) * fz), mu_ref linear in fz between `loads` \
                       (values `peak`), flat beyond; region: below (u < near_peak), near (u < past_peak), \
                       at or past the force peak (u >= past_peak)";

/// One steady-state rig point as the grip model reads it: the road friction
/// it ran on, its load and its forces \[N].
#[derive(Debug, Clone, Copy)]
pub struct RigPoint {
    pub friction: f64,
    pub fz: f64,
    pub fx: f64,
    pub fy: f64,
}

impl GripModel {
    /// The peak coefficient per load level of the rig points on the rig's
    /// reference surface `reference_surface` (the highest friction the
    /// points have when none ran on it).
    pub fn fit(points: &[RigPoint], reference_surface: f64) -> Result<GripModel> {
        let friction = |p: &RigPoint| p.friction;
        let reference = if points.iter().any(|p| friction(p) == reference_surface) {
            reference_surface
        } else {
            points.iter().map(friction).filter(|f| f.is_finite()).fold(f64::NAN, f64::max)
        };
        let mut levels: Vec<(f64, f64)> = Vec::new();
        for p in points.iter().filter(|p| friction(p) == reference && p.fz > MIN_LOAD) {
            let c = p.fx.hypot(p.fy) / p.fz;
            if !c.is_finite() {
                continue;
            }
            match levels.iter_mut().find(|(fz, _)| *fz == p.fz) {
                Some((_, peak)) => *peak = peak.max(c),
                None => levels.push((p.fz, c)),
            }
        }
        levels.sort_by(|a, b| a.0.total_cmp(&b.0));
        if levels.is_empty() || levels.iter().all(|(_, p)| *p <= 0.0) {
            return Err(InputError::new(
                "<rig data>",
                "no rig row with a load above 50 N and a force: the grip model needs the rig's force peaks",
            )
            .into());
        }
        Ok(GripModel {
            format: GRIP_FORMAT.into(),
            formula: FORMULA.into(),
            reference_friction: reference,
            loads: levels.iter().map(|l| l.0).collect(),
            peak: levels.iter().map(|l| l.1).collect(),
            near_peak: NEAR_PEAK,
            past_peak: PAST_PEAK,
        })
    }

    /// µ_ref at load `fz` (N).
    pub fn peak_at(&self, fz: f64) -> f64 {
        let (loads, peak) = (&self.loads, &self.peak);
        let i = loads.partition_point(|&l| l <= fz);
        if i == 0 {
            return peak[0];
        }
        if i == loads.len() {
            return peak[i - 1];
        }
        let w = (fz - loads[i - 1]) / (loads[i] - loads[i - 1]);
        peak[i - 1] + w * (peak[i] - peak[i - 1])
    }

    /// The friction utilization û of estimated forces (N) (NaN when one is missing).
    pub fn utilization(&self, fz: f64, fx: f64, fy: f64) -> f64 {
        let fz = fz.max(MIN_LOAD);
        fx.hypot(fy) / (self.peak_at(fz) * fz)
    }

    /// Checks what the runtime relies on; the error names the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let fail = |f: &str, m: &str| Err((f.to_string(), m.to_string()));
        if self.format != GRIP_FORMAT {
            return fail("format", &format!("expected \"{GRIP_FORMAT}\", got \"{}\"", self.format));
        }
        if self.loads.is_empty() || self.loads.len() != self.peak.len() {
            return fail("peak", "must have one value per load level, and at least one");
        }
        if !self.loads.iter().all(|l| l.is_finite()) || self.loads.windows(2).any(|w| w[0] >= w[1]) {
            return fail("loads", "must be finite and rising");
        }
        if !self.peak.iter().all(|p| p.is_finite() && *p > 0.0) {
            return fail("peak", "must be finite and > 0");
        }
        if !(self.near_peak.is_finite() && self.near_peak > 0.0 && self.near_peak <= self.past_peak) {
            return fail("near_peak", "must be > 0 and at most past_peak");
        }
        if !self.past_peak.is_finite() {
            return fail("past_peak", "must be finite");
        }
        Ok(())
    }

    /// The grip model of an estimator folder (None when it has no `grip.json`).
    pub fn load(dir: &Path) -> Result<Option<GripModel>> {
        let path = dir.join(GRIP_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let text = crate::error::read_input(&path)?;
        let model: GripModel = serde_json::from_str(&text)
            .map_err(|e| InputError::new(&path, format!("not a grip model: {e}")).at_line(e.line()))?;
        model.validate().map_err(|(field, m)| InputError::new(&path, m).field(field))?;
        Ok(Some(model))
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        crate::error::create_dir_all(dir)?;
        let json = serde_json::to_string_pretty(self).map_err(|e| crate::Error::Other(e.to_string()))?;
        write_atomic(&dir.join(GRIP_FILE), json.as_bytes())?;
        Ok(())
    }

    /// One line for reports: the peak coefficient over the loads.
    pub fn summary(&self) -> String {
        let n = self.loads.len() - 1;
        format!(
            "µ_ref {:.3} at {:.0} N … {:.3} at {:.0} N (rig friction {})",
            self.peak[0], self.loads[0], self.peak[n], self.loads[n], self.reference_friction
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> GripModel {
        GripModel {
            format: GRIP_FORMAT.into(),
            formula: FORMULA.into(),
            reference_friction: 1.0,
            loads: vec![500.0, 1500.0],
            peak: vec![2.0, 1.5],
            near_peak: NEAR_PEAK,
            past_peak: PAST_PEAK,
        }
    }

    #[test]
    fn the_peak_is_linear_between_loads_and_flat_beyond() {
        let m = model();
        assert_eq!(m.peak_at(1000.0), 1.75);
        assert_eq!(m.peak_at(100.0), 2.0);
        assert_eq!(m.peak_at(3000.0), 1.5);
        assert_eq!(m.utilization(1000.0, 300.0, -400.0), 500.0 / 1750.0);
        assert!(m.utilization(1000.0, f64::NAN, 0.0).is_nan());
        assert!(m.validate().is_ok());
        let bad = GripModel { loads: vec![1500.0, 500.0], ..model() };
        assert_eq!(bad.validate().unwrap_err().0, "loads");
    }
}
