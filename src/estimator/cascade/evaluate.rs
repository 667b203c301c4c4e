//! A loaded cascade: its blocks built from a manifest and their `.fis`
//! engines, the folder loaded and saved, and the blocks run on one feature
//! vector.

use super::correction::{OutputCorrection, UnitCorrection};
use super::manifest::{BlockManifest, MANIFEST, Manifest, Range};
use super::structure::{BlockDef, Source, prepare};
use crate::error::{Error, InputError, Result, write_atomic};
use crate::estimator::baseline::PacejkaFit;
use crate::estimator::fuzzy::{self, Engine, EngineDef, Scratch};
use crate::types::{Feature, Quality, Quantity};
use std::path::Path;

pub(super) struct Block {
    pub(super) def: BlockDef,
    pub(super) peaks_above_offset: bool,
    engine: Engine,
    input_ranges: Vec<Range>,
    output_range: Range,
}

/// A loaded, ready-to-run cascade (shared by the four wheels).
pub struct Cascade {
    pub(super) blocks: Vec<Block>,
    /// Per output quantity, the features it depends on through its block and
    /// the blocks upstream of it.
    pub(super) depends: [[bool; Feature::COUNT]; 4],
    pub manifest: Manifest,
    pub baseline: Option<PacejkaFit>,
    /// The folder's grip model (`grip.json`), when it has one.
    pub grip: Option<crate::estimator::grip::GripModel>,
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
        Ok(Cascade { blocks, depends, manifest, baseline, grip: None })
    }

    pub fn load(dir: &Path) -> Result<Cascade> {
        let path = dir.join(MANIFEST);
        let text = crate::error::read_input(&path)?;
        let manifest: Manifest = serde_json::from_str(&text)
            .map_err(|e| InputError::new(&path, format!("not a cascade manifest: {e}")).at_line(e.line()))?;
        manifest.validate().map_err(|(field, m)| InputError::new(&path, m).field(field))?;
        // The blocks parse and compile in parallel (a learned block is ~0.7 MB
        // of text); the readers validate them, so they compile unchecked.
        use rayon::prelude::*;
        let engines = manifest
            .blocks
            .par_iter()
            .map(|b| {
                let def = fuzzy::read_def(&dir.join(&b.file))?;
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
                Ok(Engine::compile(def))
            })
            .collect::<Result<Vec<_>>>()?;
        let grip = crate::estimator::grip::GripModel::load(dir)?;
        Ok(Cascade { grip, ..Cascade::from_engines(manifest, engines)? })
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
