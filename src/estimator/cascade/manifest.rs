//! The calibration record beside the `.fis` files: each block's input and
//! output ranges ([`Range`], seed Eq. 6), terms and rule counts
//! ([`BlockManifest`]), and the whole [`Manifest`] with its validation.

use super::correction::UnitCorrection;
use super::structure::{BlockDef, Source};
use crate::estimator::align::FeatureWalk;
use crate::estimator::baseline::PacejkaFit;
use crate::types::Quantity;
use serde::{Deserialize, Serialize};

pub const MANIFEST: &str = "manifest.json";

/// A closed interval mapped onto [−1, 1] by the seed's Eq. 6.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl Range {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Range {
        let (min, max) = values
            .into_iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if max > min {
            Range { min, max }
        } else {
            // A constant calibration variable: a unit-wide range around it.
            let c = if min.is_finite() { min } else { 0.0 };
            Range { min: c - 0.5, max: c + 0.5 }
        }
    }
    pub fn normalize(&self, x: f64) -> f64 {
        2.0 * (x - self.min) / (self.max - self.min) - 1.0
    }
    pub fn denormalize(&self, y: f64) -> f64 {
        self.min + 0.5 * (y + 1.0) * (self.max - self.min)
    }
}

/// What the manifest records of one block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockManifest {
    pub def: BlockDef,
    /// The `.fis` file of the block, relative to the manifest.
    pub file: String,
    pub input_ranges: Vec<Range>,
    pub output_range: Range,
    pub input_terms: Vec<usize>,
    pub output_terms: usize,
    /// Rules learned from data, and rules added by the coverage policy.
    pub rules_learned: usize,
    pub rules_filled: usize,
    /// The seed's rule count for this block, for comparison.
    pub seed_rules: usize,
    /// This block takes the tensile peaks above their gauge's offset
    /// (εy2f − OSy2, …), which cancels the drift they share with it.
    #[serde(default)]
    pub peaks_above_offset: bool,
}

/// The `format` of the manifests this build writes and reads.
pub const MANIFEST_FORMAT: &str = "itire-cascade-1";

/// The calibration record written beside the `.fis` files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    /// The DOE the rig ran (name and levels).
    pub doe: serde_json::Value,
    pub seed: u64,
    pub sensor_preset: String,
    pub blocks: Vec<BlockManifest>,
    /// Per car-tire unit: the gain of each feature onto the calibration
    /// tire's, from the unit's span check on the rig.
    pub unit_corrections: Vec<UnitCorrection>,
    /// The Pacejka-fit baseline (seed Eq. 9) fitted to the same rig data.
    pub baseline: Option<PacejkaFit>,
    /// How the features move together, for aligning them to one instant;
    /// without it each feature is drawn on the line between its readings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feature_walk: Option<FeatureWalk>,
}

impl Manifest {
    /// Checks what the runtime relies on beyond the JSON's shape; the error
    /// names the field (`blocks[3].input_ranges`) and what was expected.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let fail = |field: String, m: &str| Err((field, m.to_string()));
        if self.format != MANIFEST_FORMAT {
            return fail(
                "format".into(),
                &format!("expected \"{MANIFEST_FORMAT}\", got \"{}\"", self.format),
            );
        }
        if self.blocks.is_empty() {
            return fail("blocks".into(), "must list at least one block");
        }
        let range_ok = |r: &Range| r.min.is_finite() && r.max.is_finite() && r.min < r.max;
        let mut estimated = [false; 4];
        for (i, b) in self.blocks.iter().enumerate() {
            let n = b.def.inputs.len();
            if n == 0 {
                return fail(format!("blocks[{i}].def.inputs"), "must list at least one input");
            }
            if b.input_ranges.len() != n {
                return fail(
                    format!("blocks[{i}].input_ranges"),
                    &format!("must have one range per input ({n}), has {}", b.input_ranges.len()),
                );
            }
            if b.input_terms.len() != n {
                return fail(
                    format!("blocks[{i}].input_terms"),
                    &format!("must have one term count per input ({n}), has {}", b.input_terms.len()),
                );
            }
            if let Some(k) = b.input_ranges.iter().position(|r| !range_ok(r)) {
                return fail(format!("blocks[{i}].input_ranges[{k}]"), "must be finite with min < max");
            }
            if !range_ok(&b.output_range) {
                return fail(format!("blocks[{i}].output_range"), "must be finite with min < max");
            }
            for src in &b.def.inputs {
                let needs: &[Quantity] = match src {
                    Source::Feature(_) => &[],
                    Source::Estimate(q) => std::slice::from_ref(q),
                    Source::LateralCoefficient => &[Quantity::Fy, Quantity::Fz],
                };
                if let Some(q) = needs.iter().find(|q| !estimated[**q as usize]) {
                    return fail(
                        format!("blocks[{i}].def.inputs"),
                        &format!("reads {}, which no block before it estimates", q.name()),
                    );
                }
            }
            estimated[b.def.output as usize] = true;
        }
        for (u, c) in self.unit_corrections.iter().enumerate() {
            if !c.blocks.is_empty() && c.blocks.len() != self.blocks.len() {
                return fail(
                    format!("unit_corrections[{u}].blocks"),
                    &format!(
                        "must have one entry per block ({}) or none, has {}",
                        self.blocks.len(),
                        c.blocks.len()
                    ),
                );
            }
            if let Some(k) = c.gain.iter().position(|g| !(g.is_finite() && *g > 0.0)) {
                return fail(format!("unit_corrections[{u}].gain[{k}]"), "must be finite and > 0");
            }
            for (k, o) in c.blocks.iter().enumerate() {
                let table_ok = o.table.is_none_or(|t| {
                    t.x0.is_finite()
                        && t.dx.is_finite()
                        && t.dx > 0.0
                        && t.spin.iter().all(|v| v.is_finite())
                        && t.residual.iter().flatten().all(|v| v.is_finite())
                });
                if !(o.gain.is_finite() && o.offset.is_finite() && table_ok) {
                    return fail(
                        format!("unit_corrections[{u}].blocks[{k}]"),
                        "must be finite (table: dx > 0)",
                    );
                }
            }
            if !c.drift_zero.is_finite() {
                return fail(format!("unit_corrections[{u}].drift_zero"), "must be finite");
            }
        }
        if let Some(walk) = &self.feature_walk {
            walk.validate().map_err(|m| ("feature_walk".to_string(), m))?;
        }
        Ok(())
    }
}
