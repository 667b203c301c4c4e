//! The cascade of fuzzy blocks: the seed's (its Figure 9: α from (OSy2,
//! εy2f, OSx); Fz from (εy2f, εy2r, εx, α̂); Fy from (εy1f, εy2r, OSy2, α̂);
//! Fx from (εx, εy1f, εy1r, F̂z)) or ours (`Architecture::Itire`, and its
//! variant for slow DAQs, `Architecture::ItireOffsets`). The
//! manifest records the blocks, so a loaded cascade runs either. A quantity
//! may be estimated more than once: the blocks in between read the earlier
//! estimate, the cascade reports the last ([`block_stem`] names the files).
//! Every input
//! and output is min–max normalized to [−1, 1] (seed Eq. 6) with ranges taken
//! from the calibration data only.
//!
//! The engines work in the tire's own frame, as calibrated on the rig. A
//! right-side tire is mounted mirrored, so its lateral quantities (α, Fy) come
//! out with the opposite sign in the car's ISO-W frame.

use super::align::{FeatureWalk, Reading};
use super::baseline::PacejkaFit;
use super::fuzzy::{self, Engine, EngineDef, Scratch};
use crate::error::{Error, InputError, Result, write_atomic};
use crate::types::{Estimate, Feature, Features, Quality, Quantity, Wheel};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

pub const MANIFEST: &str = "manifest.json";

/// Where a block input comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Source {
    Feature(Feature),
    Estimate(Quantity),
    /// F̂y / F̂z, the lateral force coefficient: α as a function of it and F̂z
    /// bends far less with load than as a function of F̂y and F̂z, where the
    /// steep region near each load's peak lies across the grid.
    LateralCoefficient,
}

impl Source {
    pub fn name(self) -> String {
        match self {
            Source::Feature(f) => f.name().to_string(),
            Source::Estimate(q) => format!("{}_hat", q.name()),
            Source::LateralCoefficient => "fy_over_fz_hat".to_string(),
        }
    }

    /// The value of an estimate-fed source from upstream estimates (indexed
    /// by `Quantity as usize`); None for a feature.
    pub fn from_estimates(self, est: &[f64; 4]) -> Option<f64> {
        match self {
            Source::Feature(_) => None,
            Source::Estimate(q) => Some(est[q as usize]),
            Source::LateralCoefficient => {
                Some(est[Quantity::Fy as usize] / est[Quantity::Fz as usize].max(MIN_LOAD_FOR_COEFFICIENT))
            }
        }
    }
}

/// Below this F̂z [N] the lateral coefficient divides by it instead (an
/// airborne wheel's estimate must stay finite).
const MIN_LOAD_FOR_COEFFICIENT: f64 = 50.0;

/// One block: which inputs estimate which output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockDef {
    pub output: Quantity,
    pub inputs: Vec<Source>,
    /// Report a blend of this block's output with the quantity's estimate
    /// before it, instead of the output alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blend: Option<Blend>,
    /// Read the upstream estimates as reported (with the unit's span-check
    /// corrections) rather than as the blocks gave them.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reads_reported: bool,
}

impl BlockDef {
    fn new(output: Quantity, inputs: Vec<Source>) -> Self {
        BlockDef { output, inputs, blend: None, reads_reported: false }
    }
}

/// Two estimates of one quantity with errors of different kinds, averaged
/// where both hold: `weight` on the later one while the earlier one's
/// magnitude is at most `full_below`, falling linearly to none at
/// `none_above` (units of the quantity: rad for α).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Blend {
    pub weight: f64,
    pub full_below: f64,
    pub none_above: f64,
}

impl Blend {
    /// The blend of the `earlier` estimate and the `later` one.
    pub fn of(&self, earlier: f64, later: f64) -> f64 {
        let span = (self.none_above - self.full_below).max(f64::MIN_POSITIVE);
        let w = self.weight * ((self.none_above - earlier.abs()) / span).clamp(0.0, 1.0);
        if w > 0.0 && later.is_finite() { earlier + w * (later - earlier) } else { earlier }
    }
}

/// A block structure of the cascade. Calibration learns the blocks of one; the
/// manifest records them, so the runtime needs no knowledge of the choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Architecture {
    /// The seed's Figure 9, as published.
    #[default]
    Seed,
    /// Inputs chosen for what each quantity moves in the strain: Fz from the
    /// peaks above their offsets (load-transfer and drift free); a first Fy
    /// from the three offsets, which traction barely moves (the seed's Fy
    /// block takes εy1f and εy2r, whose difference Fx shifts as much as Fy);
    /// α from it through the tire's characteristic (from F̂y/F̂z and F̂z); Fx
    /// from the front/rear asymmetry of both axial gauges; the reported Fy
    /// from the inner/outer asymmetry of the four axial peaks; the reported
    /// Fz again, from the ch2/ch3 features and that Fy; at small slip the
    /// reported α averages the first with one read from the reported Fy/Fz.
    Itire,
    /// `itire` without its last three blocks: Fy from the three offsets, Fz
    /// from the first Fz block, α from the offsets' Fy. For sample rates that
    /// do not resolve the peaks' inner/outer asymmetry (at 1 kHz the peaks' Fy block scores 0.16
    /// on held-out rig conditions, the offsets' 0.007; the second Fz block,
    /// fed the offsets' Fy, made Fz worse in the loop there).
    #[serde(rename = "itire-offsets")]
    #[value(name = "itire-offsets")]
    ItireOffsets,
}

impl Architecture {
    /// The blocks, in evaluation order.
    pub fn blocks(self) -> Vec<BlockDef> {
        use Feature::*;
        use Source::{Estimate as E, Feature as F};
        match self {
            Architecture::Seed => vec![
                BlockDef::new(Quantity::Alpha, vec![F(OSy2), F(Ey2f), F(OSx)]),
                BlockDef::new(Quantity::Fz, vec![F(Ey2f), F(Ey2r), F(Ex), E(Quantity::Alpha)]),
                BlockDef::new(Quantity::Fy, vec![F(Ey1f), F(Ey2r), F(OSy2), E(Quantity::Alpha)]),
                BlockDef::new(Quantity::Fx, vec![F(Ex), F(Ey1f), F(Ey1r), E(Quantity::Fz)]),
            ],
            // Fz, Fy and α twice each. The first Fz rounds off the kink the axial
            // peaks have at Fy = 0 (one-sided load transfer); the first Fy
            // comes from the offsets, precise on the rig, and α reads both.
            // The reported Fy comes from the four axial peaks above their
            // offsets (free of the gauges' drift, and read in the patch,
            // without the offsets' lag), and feeds the reported Fz, which then
            // has the kink on a grid line (F̂y = 0). A Fy from the ch2/ch3
            // station alone, once used there so that all its inputs were of
            // one instant, was 100–200 N off in straight running. The second
            // α reads the reported Fy and Fz (see ALPHA_BLEND).
            Architecture::Itire | Architecture::ItireOffsets => {
                let mut blocks = vec![
                    BlockDef::new(Quantity::Fz, vec![F(OSy2), F(Ey2f), F(Ey2r), F(Ex)]),
                    BlockDef::new(Quantity::Fy, vec![F(OSx), F(OSy1), F(OSy2), E(Quantity::Fz)]),
                    BlockDef::new(Quantity::Alpha, vec![Source::LateralCoefficient, E(Quantity::Fz), F(OSx)]),
                    BlockDef::new(Quantity::Fx, vec![F(Ey1f), F(Ey1r), F(Ey2f), F(Ey2r)]),
                ];
                if self == Architecture::Itire {
                    blocks.push(BlockDef::new(Quantity::Fy, vec![F(Ey1f), F(Ey1r), F(Ey2f), F(Ey2r)]));
                    blocks.push(BlockDef::new(Quantity::Fz, vec![E(Quantity::Fy), F(OSy2), F(Ey2f), F(Ex)]));
                    // α is not span-checked, so this block reads the unit's
                    // corrected Fy and Fz.
                    blocks.push(BlockDef {
                        blend: Some(ALPHA_BLEND),
                        reads_reported: true,
                        ..BlockDef::new(Quantity::Alpha, vec![Source::LateralCoefficient, E(Quantity::Fz)])
                    });
                }
                blocks
            }
        }
    }
}

/// The reported α of the `itire` structure: the α read from the offsets' Fy
/// (precise from passage to passage, but the gauges' drift moves it: 0.01°
/// of noise in straight running even with the drift tracker) averaged with
/// one read from the reported Fy and Fz (from the peaks above their offsets:
/// drift free, but its error grows in quick maneuvers and near the force
/// peak, where α bends most against Fy), while the slip is small. Their
/// errors are of different kinds, so the average beats both. Chosen in the
/// sweep (see the README).
const ALPHA_BLEND: Blend =
    Blend { weight: 0.5, full_below: 1.0_f64.to_radians(), none_above: 2.0_f64.to_radians() };

/// File stem of block `i` of `blocks`: the output's name (`fy`) for the last
/// block of that output, whose value the cascade reports; `fy_stage1`, … for
/// earlier ones, whose value only the blocks between them read.
pub fn block_stem(blocks: &[BlockDef], i: usize) -> String {
    let q = blocks[i].output;
    if !is_reported(blocks, i) {
        let stage = blocks[..=i].iter().filter(|b| b.output == q).count();
        format!("{}_stage{stage}", q.name())
    } else {
        q.name().to_string()
    }
}

/// Whether block `i`'s output is the value the cascade reports: no later
/// block estimates the same quantity.
pub fn is_reported(blocks: &[BlockDef], i: usize) -> bool {
    blocks[i + 1..].iter().all(|b| b.output != blocks[i].output)
}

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

/// How one car tire's readings map onto the calibration tire's: one gain
/// per feature, then an affine correction of each reported quantity (what the
/// feature gains leave: a unit's gauges sit a little off, its load transfer
/// differs, and the blocks feel that in the differences between features).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitCorrection {
    pub unit: String,
    pub gain: [f64; Feature::COUNT],
    /// Per block, in evaluation order: the correction y = gain · ŷ + offset
    /// of its output where that is reported (none: identity).
    #[serde(default)]
    pub blocks: Vec<OutputCorrection>,
    /// The drift tracker's zero \[N]: on the rig (where nothing has drifted)
    /// in straight running, the unit's offsets' Fy minus its reported peaks'
    /// Fy. Without it the tracker pulls the offsets' Fy onto the peaks' Fy
    /// error, and α with it.
    #[serde(default)]
    pub drift_zero: f64,
}

/// z = gain · ŷ + offset, then plus the residual `table` read at z where
/// there is one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputCorrection {
    pub gain: f64,
    pub offset: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<ResidualTable>,
}

/// Load knots of a [`ResidualTable`].
pub const RESIDUAL_KNOTS: usize = 21;
/// Spin-rate knots of a [`ResidualTable`].
pub const RESIDUAL_SPEEDS: usize = 3;

/// What an affine correction leaves, over evenly spaced values of the
/// corrected quantity (`x0`, `x0 + dx`, …) at a few wheel spin rates
/// (`spin`, rising), linear in between and held flat beyond the ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResidualTable {
    pub x0: f64,
    pub dx: f64,
    /// Spin rates of the rows [rad/s].
    pub spin: [f64; RESIDUAL_SPEEDS],
    pub residual: [[f64; RESIDUAL_KNOTS]; RESIDUAL_SPEEDS],
}

impl ResidualTable {
    /// The residual at corrected value `x` and spin rate `spin` [rad/s]; an
    /// unknown spin rate (NaN) reads the mean of the rows.
    pub fn at(&self, x: f64, spin: f64) -> f64 {
        let last = (RESIDUAL_KNOTS - 1) as f64;
        let u = ((x - self.x0) / self.dx).clamp(0.0, last);
        if !u.is_finite() {
            return 0.0;
        }
        let i = (u as usize).min(RESIDUAL_KNOTS - 2);
        let w = u - i as f64;
        let row = |r: &[f64; RESIDUAL_KNOTS]| r[i] + w * (r[i + 1] - r[i]);
        if !spin.is_finite() {
            return self.residual.iter().map(row).sum::<f64>() / RESIDUAL_SPEEDS as f64;
        }
        let j = self.spin[1..RESIDUAL_SPEEDS - 1].iter().take_while(|&&k| k <= spin).count();
        let (k0, k1) = (self.spin[j], self.spin[j + 1]);
        let v = if k1 > k0 { ((spin - k0) / (k1 - k0)).clamp(0.0, 1.0) } else { 0.0 };
        let (a, b) = (row(&self.residual[j]), row(&self.residual[j + 1]));
        a + v * (b - a)
    }
}

impl OutputCorrection {
    pub const IDENTITY: OutputCorrection = OutputCorrection { gain: 1.0, offset: 0.0, table: None };
    /// The correction of `y` at wheel spin rate `spin` [rad/s] (NaN: unknown).
    pub fn apply(&self, y: f64, spin: f64) -> f64 {
        let z = self.gain * y + self.offset;
        match &self.table {
            Some(t) => z + t.at(z, spin),
            None => z,
        }
    }

    /// Block `k`'s output `y` corrected by `corrections[k]` (identity where
    /// there is none).
    pub(crate) fn of_block(corrections: &[OutputCorrection], k: usize, y: f64, spin: f64) -> f64 {
        corrections.get(k).map_or(y, |c| c.apply(y, spin))
    }
}

impl UnitCorrection {
    pub fn identity(unit: &str) -> Self {
        Self { unit: unit.into(), gain: [1.0; Feature::COUNT], blocks: Vec::new(), drift_zero: 0.0 }
    }
    pub fn apply(&self, f: Feature, value: f64) -> f64 {
        self.gain[f.index()] * value
    }
    /// The features with the gains applied.
    pub fn features(&self, features: &[f64; Feature::COUNT]) -> [f64; Feature::COUNT] {
        std::array::from_fn(|i| self.apply(Feature::ALL[i], features[i]))
    }
}

/// The offset feature of the gauge that gives each peak feature.
pub fn offset_of(f: Feature) -> Option<Feature> {
    match f {
        Feature::Ex => Some(Feature::OSx),
        Feature::Ey1f | Feature::Ey1r => Some(Feature::OSy1),
        Feature::Ey2f | Feature::Ey2r => Some(Feature::OSy2),
        Feature::OSx | Feature::OSy1 | Feature::OSy2 => None,
    }
}

/// The features as the cascade takes them: peaks above their offsets when
/// the calibration says so.
pub fn prepare(features: &[f64; Feature::COUNT], peaks_above_offset: bool) -> [f64; Feature::COUNT] {
    if !peaks_above_offset {
        return *features;
    }
    std::array::from_fn(|i| match offset_of(Feature::ALL[i]) {
        Some(os) => features[i] - features[os.index()],
        None => features[i],
    })
}

struct Block {
    def: BlockDef,
    peaks_above_offset: bool,
    engine: Engine,
    input_ranges: Vec<Range>,
    output_range: Range,
}

/// A loaded, ready-to-run cascade (shared by the four wheels).
pub struct Cascade {
    blocks: Vec<Block>,
    /// Per output quantity, the features it depends on through its block and
    /// the blocks upstream of it.
    depends: [[bool; Feature::COUNT]; 4],
    pub manifest: Manifest,
    pub baseline: Option<PacejkaFit>,
}

impl Cascade {
    pub fn from_parts(manifest: Manifest, defs: Vec<EngineDef>) -> Result<Cascade> {
        let engines = defs.into_iter().map(Engine::new).collect::<Result<Vec<_>, _>>()?;
        Self::from_engines(manifest, engines)
    }

    fn from_engines(manifest: Manifest, engines: Vec<Engine>) -> Result<Cascade> {
        let mut blocks = Vec::new();
        for (bm, engine) in manifest.blocks.iter().zip(engines) {
            if engine.n_inputs() != bm.def.inputs.len() || engine.n_outputs() != 1 {
                return Err(Error::Other(format!(
                    "block {}: the engine has {} inputs / {} outputs, the manifest says {} / 1",
                    bm.file,
                    engine.n_inputs(),
                    engine.n_outputs(),
                    bm.def.inputs.len()
                )));
            }
            blocks.push(Block {
                def: bm.def.clone(),
                peaks_above_offset: bm.peaks_above_offset,
                engine,
                input_ranges: bm.input_ranges.clone(),
                output_range: bm.output_range,
            });
        }
        let mut depends = [[false; Feature::COUNT]; 4];
        for b in &blocks {
            let mut d = [false; Feature::COUNT];
            for src in &b.def.inputs {
                match *src {
                    Source::Feature(f) => d[f.index()] = true,
                    Source::Estimate(q) => (0..Feature::COUNT).for_each(|i| d[i] |= depends[q as usize][i]),
                    Source::LateralCoefficient => (0..Feature::COUNT).for_each(|i| {
                        d[i] |= depends[Quantity::Fy as usize][i] | depends[Quantity::Fz as usize][i]
                    }),
                }
            }
            if b.def.blend.is_some() {
                // A blend reports both estimates.
                (0..Feature::COUNT).for_each(|i| d[i] |= depends[b.def.output as usize][i]);
            }
            depends[b.def.output as usize] = d;
        }
        let baseline = manifest.baseline;
        Ok(Cascade { blocks, depends, manifest, baseline })
    }

    pub fn load(dir: &Path) -> Result<Cascade> {
        let path = dir.join(MANIFEST);
        let text = crate::error::read_input(&path)?;
        let manifest: Manifest = serde_json::from_str(&text)
            .map_err(|e| InputError::new(&path, format!("not a cascade manifest: {e}")).at_line(e.line()))?;
        manifest.validate().map_err(|(field, m)| InputError::new(&path, m).field(field))?;
        // The blocks parse in parallel (a learned block is ~0.7 MB of text).
        use rayon::prelude::*;
        let defs = manifest
            .blocks
            .par_iter()
            .map(|b| fuzzy::read_def(&dir.join(&b.file)))
            .collect::<Result<Vec<_>>>()?;
        for (b, def) in manifest.blocks.iter().zip(&defs) {
            if def.inputs.len() != b.def.inputs.len() || def.outputs.len() != 1 {
                let m = format!(
                    "the engine has {} inputs and {} outputs; {} says {} inputs ({}) and 1 output",
                    def.inputs.len(),
                    def.outputs.len(),
                    path.display(),
                    b.def.inputs.len(),
                    b.def.inputs.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
                );
                return Err(InputError::new(dir.join(&b.file), m).into());
            }
        }
        // A block that does not compile is its file's error.
        let engines = manifest
            .blocks
            .iter()
            .zip(defs)
            .map(|(b, def)| Engine::new(def).map_err(|e| InputError::new(dir.join(&b.file), e.0)))
            .collect::<Result<Vec<_>, _>>()?;
        Cascade::from_engines(manifest, engines)
    }

    /// Writes the `.fis` blocks and the manifest (each file atomically).
    pub fn save(dir: &Path, manifest: &Manifest, defs: &[EngineDef]) -> Result<()> {
        crate::error::create_dir_all(dir)?;
        for (b, def) in manifest.blocks.iter().zip(defs) {
            fuzzy::save(&dir.join(&b.file), def, 200)?;
        }
        let json = serde_json::to_string_pretty(manifest).map_err(|e| Error::Other(e.to_string()))?;
        write_atomic(&dir.join(MANIFEST), json.as_bytes())?;
        // A block of an earlier structure (e.g. `fy_stage1.fis` after a
        // switch to `itire-offsets`) would only mislead whoever reads the folder.
        for entry in std::fs::read_dir(dir)?.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.ends_with(".fis") && !manifest.blocks.iter().any(|b| b.file == name) {
                std::fs::remove_file(entry.path())?;
                eprintln!("removed {} (not a block of the new manifest)", entry.path().display());
            }
        }
        Ok(())
    }

    /// The span-check correction of a car tire (identity for unknown units).
    pub fn unit_correction(&self, unit: &str) -> UnitCorrection {
        self.manifest
            .unit_corrections
            .iter()
            .find(|c| c.unit == unit)
            .cloned()
            .unwrap_or_else(|| UnitCorrection::identity(unit))
    }

    /// The blocks in evaluation order, by file stem, e.g. `fz_stage1 (os_y2,
    /// eps_y2f, …) → fy_stage1 (…)`; an estimate input (`fy_hat`) is the
    /// newest one before the block.
    pub fn describe(&self) -> String {
        let block = |(b, bm): (&Block, &BlockManifest)| {
            let inputs: Vec<String> = b.def.inputs.iter().map(|s| s.name()).collect();
            format!("{} ({})", bm.file.trim_end_matches(".fis"), inputs.join(", "))
        };
        self.blocks.iter().zip(&self.manifest.blocks).map(block).collect::<Vec<_>>().join(" → ")
    }

    /// The block definitions, in evaluation order.
    pub fn defs(&self) -> impl Iterator<Item = &BlockDef> {
        self.blocks.iter().map(|b| &b.def)
    }

    pub fn scratches(&self) -> Vec<Scratch> {
        self.blocks.iter().map(|b| b.engine.scratch()).collect()
    }

    /// Runs the blocks on one feature vector (tire frame). Returns (α, Fz,
    /// Fx, Fy) and the quality of the result.
    pub fn evaluate(&self, features: &[f64; Feature::COUNT], scratch: &mut [Scratch]) -> ([f64; 4], Quality) {
        self.evaluate_with(features, scratch, &[], f64::NAN, &[], self.blocks.len(), &mut [])
    }

    /// [`Self::evaluate`] with a unit's per-block output corrections, at
    /// wheel spin rate `spin` [rad/s] (NaN: unknown).
    pub fn evaluate_corrected(
        &self,
        features: &[f64; Feature::COUNT],
        scratch: &mut [Scratch],
        corrections: &[OutputCorrection],
        spin: f64,
    ) -> ([f64; 4], Quality) {
        self.evaluate_with(features, scratch, corrections, spin, &[], self.blocks.len(), &mut [])
    }

    /// Runs the first `blocks` blocks. The reported value of block `i`'s
    /// quantity is its output corrected by `corrections[i]` (identity where
    /// there is none); later blocks read the uncorrected outputs, which are
    /// what they were learned on. `spin` [rad/s] is the wheel's spin rate the
    /// corrections may read (NaN: unknown). `shifts[i]` is added to block
    /// `i`'s output before the later blocks read it, and each block's
    /// (shifted) output is written to `outputs[i]` where there is room.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_with(
        &self,
        features: &[f64; Feature::COUNT],
        scratch: &mut [Scratch],
        corrections: &[OutputCorrection],
        spin: f64,
        shifts: &[f64],
        blocks: usize,
        outputs: &mut [f64],
    ) -> ([f64; 4], Quality) {
        let relative = prepare(features, true);
        let mut est = [f64::NAN; 4]; // indexed by Quantity as usize
        let mut reported = [f64::NAN; 4];
        let mut quality = Quality::OK;
        let mut x = [0.0f64; 8];
        for (k, (b, s)) in self.blocks.iter().zip(scratch.iter_mut()).take(blocks).enumerate() {
            for (i, src) in b.def.inputs.iter().enumerate() {
                let raw = match *src {
                    Source::Feature(f) if b.peaks_above_offset => relative[f.index()],
                    Source::Feature(f) => features[f.index()],
                    other => other
                        .from_estimates(if b.def.reads_reported { &reported } else { &est })
                        .unwrap_or(f64::NAN),
                };
                let r = b.input_ranges[i];
                let mut v = r.normalize(raw);
                if !v.is_finite() {
                    quality.insert(Quality::STALE);
                    v = 0.0;
                } else if !(-1.0..=1.0).contains(&v) {
                    quality.insert(Quality::EXTRAPOLATED);
                    v = v.clamp(-1.0, 1.0);
                }
                x[i] = v;
            }
            let before = s.no_rule_count;
            let y = b.engine.eval1(&x[..b.def.inputs.len()], s);
            if s.no_rule_count != before {
                quality.insert(Quality::NO_RULE);
            }
            let y = b.output_range.denormalize(y) + shifts.get(k).copied().unwrap_or(0.0);
            if let Some(o) = outputs.get_mut(k) {
                *o = y;
            }
            let q = b.def.output as usize;
            let y = match b.def.blend {
                Some(blend) if est[q].is_finite() => blend.of(est[q], y),
                _ => y,
            };
            est[q] = y;
            reported[b.def.output as usize] = OutputCorrection::of_block(corrections, k, y, spin);
        }
        (reported, quality)
    }
}

/// A feature's newest readings, each at the instant it stands for.
#[derive(Debug, Clone, Copy)]
struct FeatureTrack {
    /// Instants [s], oldest first; NaN until seen.
    t: [f64; TRACK_LEN],
    v: [f64; TRACK_LEN],
}

/// Readings kept per feature. The feature walk reads them all (in a walk of
/// the offsets alone, three gave α, Fz and Fy geometric means 0.0007–0.0013
/// lower than two; in the whole walk four gave the same as three); the
/// straight line reads the newest two.
const TRACK_LEN: usize = 3;

impl FeatureTrack {
    const EMPTY: FeatureTrack = FeatureTrack { t: [f64::NAN; TRACK_LEN], v: [f64::NAN; TRACK_LEN] };

    fn push(&mut self, t: f64, v: f64) {
        self.t.rotate_left(1);
        self.v.rotate_left(1);
        self.t[TRACK_LEN - 1] = t;
        self.v[TRACK_LEN - 1] = v;
    }

    /// The newest reading: (instant, value).
    fn newest(&self) -> (f64, f64) {
        (self.t[TRACK_LEN - 1], self.v[TRACK_LEN - 1])
    }

    /// The value at `tau`: on the line between the two newest readings when
    /// `tau` lies between them, else the newest one.
    fn at(&self, tau: f64) -> f64 {
        let (t0, v0) = (self.t[TRACK_LEN - 2], self.v[TRACK_LEN - 2]);
        let (t1, v1) = self.newest();
        if t0.is_finite() && tau < t1 && t1 > t0 {
            let w = ((tau - t0) / (t1 - t0)).clamp(0.0, 1.0);
            v0 + w * (v1 - v0)
        } else {
            v1
        }
    }
}

/// A feature not read for this many revolutions (a dead gauge, faulty
/// passages) no longer holds the estimate's instant back; its last value is
/// used and the estimate flagged STALE.
const LIVE_REVOLUTIONS: f64 = 1.5;

/// The offsets drift with their gauges (a random walk the tare cannot
/// remove), and so does a Fy read from them; a Fy read from the peaks above
/// their offsets does not. The tracker averages the difference of the two
/// over [`DRIFT_TIME_CONSTANT_S`] and takes it off the offsets' Fy before the
/// blocks after it (α) read it: the offsets' precision from one passage to
/// the next, the peaks' freedom from drift over seconds.
#[derive(Debug, Clone)]
struct OffsetDriftTracker {
    blocks: DriftBlocks,
    /// The unit's `drift_zero`.
    zero: f64,
    /// Current estimate of the drifting block's error [N], and the instant
    /// it was last updated.
    error: f64,
    last_instant: f64,
}

/// The blocks the drift tracker compares.
#[derive(Debug, Clone, Copy)]
pub struct DriftBlocks {
    /// The first Fy block that reads an offset.
    pub drifting: usize,
    /// The reported Fy block, when it reads only peaks above their offsets.
    pub reference: usize,
    /// The last Fz block before the reference.
    pub fz_block: usize,
}

/// Averaging time of the offsets' drift [s]. The gauges drift as a random
/// walk (0.5 µε/√s by default), which moves the offsets' Fy by tens of N in
/// a few seconds; the peaks' Fy is noisier from passage to passage. Chosen
/// in the sweep (seeds 1 and 2): 0.5, 1 and 3 s gave α geometric means of
/// 0.08–0.09, 1 s the lowest.
const DRIFT_TIME_CONSTANT_S: f64 = 1.0;

/// The tracker learns only while |F̂y| ≤ this share of F̂z (the peaks' Fy,
/// read near straight running, where it is most accurate). Without the gate
/// the 80 km/h α got worse (worst cell 0.057 → 0.14 at 2 s).
const DRIFT_TRACKING_MAX_LATERAL: f64 = 0.15;

impl DriftBlocks {
    /// The drifting block's output, with `unshift` added back, minus the
    /// reference's as reported, from one evaluation's block outputs and the
    /// unit's corrections.
    pub fn difference(
        &self,
        outputs: &[f64],
        corrections: &[OutputCorrection],
        unshift: f64,
        spin: f64,
    ) -> f64 {
        (outputs[self.drifting] + unshift) - self.reported_reference(outputs, corrections, spin)
    }

    /// The reference Fy as reported (after the unit's correction).
    pub fn reported_reference(&self, outputs: &[f64], corrections: &[OutputCorrection], spin: f64) -> f64 {
        OutputCorrection::of_block(corrections, self.reference, outputs[self.reference], spin)
    }
}

impl Cascade {
    /// The blocks a drift tracker compares, when the cascade has them.
    pub fn drift_blocks(&self) -> Option<DriftBlocks> {
        let reads_offset =
            |b: &Block| b.def.inputs.iter().any(|s| matches!(s, Source::Feature(f) if f.is_offset()));
        let drifting = self.blocks.iter().position(|b| b.def.output == Quantity::Fy && reads_offset(b))?;
        let reference = self.blocks.iter().rposition(|b| b.def.output == Quantity::Fy)?;
        let r = &self.blocks[reference];
        let peaks_only = r.peaks_above_offset && r.def.inputs.iter().all(|s| matches!(s, Source::Feature(_)));
        let fz_block = self.blocks[..reference].iter().rposition(|b| b.def.output == Quantity::Fz)?;
        (reference > drifting && !reads_offset(r) && peaks_only).then_some(DriftBlocks {
            drifting,
            reference,
            fz_block,
        })
    }
}

impl OffsetDriftTracker {
    fn for_cascade(cascade: &Cascade, zero: f64) -> Option<Self> {
        let blocks = cascade.drift_blocks()?;
        Some(OffsetDriftTracker { blocks, zero, error: 0.0, last_instant: f64::NAN })
    }

    /// Takes the block outputs of an estimate at `instant` and the unit's
    /// span-check corrections (the reference is the Fy as reported).
    fn update(&mut self, instant: f64, outputs: &[f64], corrections: &[OutputCorrection], spin: f64) {
        let b = self.blocks;
        let reference = b.reported_reference(outputs, corrections, spin);
        // The drifting block's output before this tracker's shift, minus the reference.
        let difference = (outputs[b.drifting] + self.error) - reference;
        if !difference.is_finite() {
            return;
        }
        // Only near straight running: in a maneuver the two Fy differ by
        // their calibration errors, which are not drift.
        if reference.abs() > DRIFT_TRACKING_MAX_LATERAL * outputs[b.fz_block].abs() {
            self.last_instant = instant;
            return;
        }
        let dt = instant - self.last_instant;
        self.last_instant = instant;
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let w = 1.0 - (-dt / DRIFT_TIME_CONSTANT_S).exp();
        self.error += w * ((difference - self.zero) - self.error);
    }
}

/// One wheel's estimator in the loop. The two gauge stations pass the patch
/// 123.75° apart and a station's offsets are read before its peaks, so the
/// newest readings of the eight features describe different instants. Each
/// passage dates the estimate at the newest instant that every live feature
/// has reached, and the features read after it are aligned back to it (by
/// the calibration's feature walk, [`super::align`]): the inputs of a block
/// are of one instant (the estimate arrives up to one station gap later than
/// that instant).
pub struct WheelEstimator {
    cascade: Arc<Cascade>,
    wheel: Wheel,
    correction: UnitCorrection,
    tracks: [FeatureTrack; Feature::COUNT],
    /// Last passage time of each station (their spacing is the revolution).
    last_passage: Vec<f64>,
    /// The instant of the last estimate.
    last_instant: f64,
    drift: Option<OffsetDriftTracker>,
    /// Scratch: each block's output and shift.
    outputs: Vec<f64>,
    shifts: Vec<f64>,
    scratch: Vec<Scratch>,
    /// Feature permutation applied before the cascade (tests: a handicapped estimator).
    shuffle: Option<[usize; Feature::COUNT]>,
}

impl WheelEstimator {
    pub fn new(cascade: Arc<Cascade>, wheel: Wheel) -> Self {
        let correction = cascade.unit_correction(wheel.name());
        let scratch = cascade.scratches();
        let n_blocks = cascade.blocks.len();
        let drift = OffsetDriftTracker::for_cascade(&cascade, correction.drift_zero);
        Self {
            cascade,
            wheel,
            correction,
            tracks: [FeatureTrack::EMPTY; Feature::COUNT],
            last_passage: Vec::new(),
            last_instant: f64::NEG_INFINITY,
            drift,
            outputs: vec![f64::NAN; n_blocks],
            shifts: vec![0.0; n_blocks],
            scratch,
            shuffle: None,
        }
    }

    /// The estimator with another span-check correction (tests, studies).
    pub fn with_unit_correction(mut self, correction: UnitCorrection) -> Self {
        self.drift = OffsetDriftTracker::for_cascade(&self.cascade, correction.drift_zero);
        self.correction = correction;
        self
    }

    /// A deliberately degraded estimator: features reach the wrong inputs.
    pub fn with_shuffled_inputs(mut self, permutation: [usize; Feature::COUNT]) -> Self {
        self.shuffle = Some(permutation);
        self
    }

    /// The time since this station's previous passage (one revolution).
    fn revolution(&mut self, station: usize, t: f64) -> f64 {
        if self.last_passage.len() <= station {
            self.last_passage.resize(station + 1, f64::NAN);
        }
        let period = t - self.last_passage[station];
        self.last_passage[station] = t;
        if period.is_finite() && period > 0.0 { period } else { f64::INFINITY }
    }

    /// Every feature at `instant`: from the walk over all kept readings when
    /// the calibration has one, else on each feature's own line.
    fn aligned(&self, instant: f64) -> [f64; Feature::COUNT] {
        let linear = std::array::from_fn(|i| self.tracks[i].at(instant));
        let Some(walk) = &self.cascade.manifest.feature_walk else {
            return linear;
        };
        let mut readings = [Reading { t: 0.0, feature: 0, value: 0.0 }; Feature::COUNT * TRACK_LEN];
        let mut n = 0;
        for (feature, track) in self.tracks.iter().enumerate() {
            for (&t, &value) in track.t.iter().zip(&track.v) {
                if t.is_finite() && value.is_finite() {
                    readings[n] = Reading { t, feature, value };
                    n += 1;
                }
            }
        }
        walk.at(&mut readings[..n], instant, &linear)
    }

    /// Takes one passage; returns an estimate for a new instant once every
    /// feature has been seen.
    pub fn consume(&mut self, f: &Features) -> Option<Estimate> {
        // A faulty passage is dropped whole; one with a caveat (too few
        // samples in the patch) is used and its flag carried to the estimate.
        let mut flagged = Quality(f.quality.0 & Quality::FEW_SAMPLES.0);
        let revolution = self.revolution(f.station, f.t);
        if f.quality.is_fault_free() {
            for feat in Feature::ALL {
                if let Some(v) = f.get(feat) {
                    let t = f.instant(feat);
                    self.tracks[feat.index()].push(t, self.correction.apply(feat, v));
                }
            }
        } else {
            flagged.insert(Quality::FAULT);
        }
        if self.tracks.iter().any(|tr| !tr.newest().1.is_finite()) {
            return None;
        }
        let horizon = f.t - LIVE_REVOLUTIONS * revolution;
        let live: [bool; Feature::COUNT] = std::array::from_fn(|i| self.tracks[i].newest().0 >= horizon);
        let instant = (0..Feature::COUNT)
            .filter(|&i| live[i])
            .map(|i| self.tracks[i].newest().0)
            .fold(f64::INFINITY, f64::min);
        if !instant.is_finite() || instant <= self.last_instant {
            return None;
        }
        self.last_instant = instant;
        if live.iter().any(|&l| !l) {
            flagged.insert(Quality::STALE);
        }
        let aligned = self.aligned(instant);
        let input = match self.shuffle {
            Some(p) => std::array::from_fn(|i| aligned[p[i]]),
            None => aligned,
        };
        if let Some(d) = &self.drift {
            self.shifts[d.blocks.drifting] = -d.error;
        }
        // The wheel's spin rate, from this station's last revolution.
        let spin = if revolution.is_finite() { std::f64::consts::TAU / revolution } else { f64::NAN };
        let (e, mut quality) = self.cascade.evaluate_with(
            &input,
            &mut self.scratch,
            &self.correction.blocks,
            spin,
            &self.shifts,
            self.outputs.len(),
            &mut self.outputs,
        );
        if let Some(d) = &mut self.drift {
            d.update(instant, &self.outputs, &self.correction.blocks, spin);
        }
        quality.insert(flagged);
        let sign = if self.wheel.is_left() { 1.0 } else { -1.0 };
        Some(Estimate {
            t: instant,
            wheel: self.wheel,
            alpha: sign * e[Quantity::Alpha as usize],
            fz: e[Quantity::Fz as usize],
            fx: e[Quantity::Fx as usize],
            fy: sign * e[Quantity::Fy as usize],
            quality,
            fresh: self.cascade.depends.map(|d| d.iter().zip(&live).any(|(&d, &l)| d && l)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_residual_table_interpolates_and_holds_its_ends() {
        let mut residual = [[0.0; RESIDUAL_KNOTS]; RESIDUAL_SPEEDS];
        residual[0][0] = 2.0;
        residual[0][1] = 4.0;
        residual[0][RESIDUAL_KNOTS - 1] = -1.0;
        residual[1][0] = 6.0;
        residual[2][0] = 12.0;
        let t = ResidualTable { x0: 400.0, dx: 100.0, spin: [30.0, 60.0, 90.0], residual };
        assert_eq!(t.at(450.0, 30.0), 3.0, "linear between load knots");
        assert_eq!(t.at(100.0, 30.0), 2.0, "flat below the first load knot");
        assert_eq!(t.at(1e6, 0.0), -1.0, "flat above the last load knot and below the first spin rate");
        assert_eq!(t.at(400.0, 45.0), 4.0, "linear between spin rates");
        assert_eq!(t.at(400.0, 75.0), 9.0, "in the upper interval too");
        assert_eq!(t.at(400.0, 1e3), 12.0, "flat above the last spin rate");
        assert_eq!(t.at(400.0, f64::NAN), 20.0 / 3.0, "an unknown spin rate reads the rows' mean");
        assert_eq!(t.at(f64::NAN, 30.0), 0.0, "nothing for a missing value");
        let c = OutputCorrection { gain: 2.0, offset: -400.0, table: Some(t) };
        assert_eq!(c.apply(425.0, 30.0), 450.0 + 3.0, "read at the affine-corrected value");
    }

    #[test]
    fn a_blend_averages_at_small_values_and_fades_out() {
        let b = Blend { weight: 0.5, full_below: 1.0, none_above: 2.0 };
        assert_eq!(b.of(0.5, 1.5), 1.0, "the weight below full_below");
        assert_eq!(b.of(-1.5, -0.5), -1.25, "half the weight half way, by magnitude");
        assert_eq!(b.of(2.5, 0.0), 2.5, "the earlier estimate alone beyond none_above");
        assert_eq!(b.of(0.5, f64::NAN), 0.5, "a missing later estimate leaves the earlier one");
    }
}
