//! Learning the cascade from rig rows: how each block is learned
//! ([`BlockPlan`], [`CascadeSettings`]), Wang–Mendel rule bases with their
//! consequents fitted by least squares, block by block in evaluation order,
//! and the held-out report of each block ([`learn_cascade`]).

use super::consequents::fit_consequents;
use super::rig_score::{truth_of, unsaturated};
use crate::calibrate::first_order::{FirstOrderSettings, fit_first_order};
use crate::error::{Error, InputError, Result};
use crate::estimator::align::FeatureWalk;
use crate::estimator::cascade::{
    Architecture, BlockDef, BlockManifest, Cascade, MANIFEST_FORMAT, Manifest, Range, Source, block_stem,
    offset_of, prepare,
};
use crate::estimator::fuzzy::EngineDef;
use crate::estimator::learn::{ConflictPolicy, CoveragePolicy, LearnSettings, wang_mendel_columns};
use crate::metrics::ErrorAccumulator;
use crate::rig::{self, RigRow};
use crate::types::Quantity;
use std::fmt::Write as _;

/// How one block is learned.
#[derive(Debug, Clone)]
pub struct BlockPlan {
    pub def: BlockDef,
    pub input_terms: Vec<usize>,
    /// Output terms of the Wang–Mendel partition (also the width of the tuned
    /// consequent triangles: half-width 2/(n − 1)).
    pub output_terms: usize,
    /// Take the tensile peaks above their gauge's offset (εy2f − OSy2, …),
    /// which cancels the drift they share with it.
    pub peaks_above_offset: bool,
    /// Learn from the free-rolling (κ = 0) conditions only, as the seed's
    /// rig, which had no traction or braking.
    pub free_rolling_only: bool,
    /// Learn only from the conditions below the force peak (see
    /// [`CascadeSettings::max_utilisation`]).
    pub below_peak_only: bool,
    /// Learn only from the rig's reference surface (friction 1): α read from
    /// the forces, whose curve against α the road's friction bends, learned
    /// on every surface came out ~10× worse on the dry road (docs/estimator.md).
    pub reference_surface_only: bool,
    /// A first-order block on a coarse grid (`crate::compact`) instead of
    /// Wang–Mendel and the zero-order consequent fit.
    pub first_order: Option<FirstOrderSettings>,
}

/// The blocks to learn and the learning options.
#[derive(Debug, Clone)]
pub struct CascadeSettings {
    pub blocks: Vec<BlockPlan>,
    /// Every n-th rig condition is held out of learning and scored.
    pub hold_out_every: usize,
    /// Fit the consequents by least squares after Wang–Mendel (product
    /// operators, one narrow consequent per rule); false = plain Wang–Mendel
    /// (min/max, consequents on the uniform output partition).
    pub fit_consequents: bool,
    /// "Below the force peak": |Fy| at most this share of the largest |Fy| at
    /// the same load, speed and κ (the seed-structure α block learns only
    /// there; every report also scores these conditions apart).
    pub max_utilisation: f64,
    /// Weight of the second-difference penalty of the consequent fit; 0: fit
    /// only the rules the data fire (the others keep Wang–Mendel's).
    pub smoothness: f64,
}

impl CascadeSettings {
    pub fn new(architecture: Architecture) -> Self {
        // Three-input blocks get finer partitions than the four-input ones.
        let uniform = |def: &BlockDef| if def.inputs.len() == 3 { vec![15; 3] } else { vec![9; 4] };
        let plan =
            |def: BlockDef, input_terms, peaks_above_offset, free_rolling_only, below_peak_only| BlockPlan {
                reference_surface_only: def.output == Quantity::Alpha,
                def,
                input_terms,
                output_terms: 81,
                peaks_above_offset,
                free_rolling_only,
                below_peak_only,
                first_order: None,
            };
        let blocks = architecture.blocks().into_iter();
        let blocks = match architecture {
            // Blocks fed by peaks only (Fz, Fx) take them above their offsets;
            // the blocks that ignore Fx learn from free rolling.
            Architecture::Seed => blocks
                .map(|d| {
                    let peaks_only =
                        d.inputs.iter().all(|s| !matches!(s, Source::Feature(f) if offset_of(*f).is_none()));
                    let free = d.output != Quantity::Fx;
                    let below_peak = d.output == Quantity::Alpha;
                    let terms = uniform(&d);
                    plan(d, terms, peaks_only, free, below_peak)
                })
                .collect(),
            // Every block's inputs are chosen to be insensitive to what it
            // does not estimate, so every block learns from all conditions.
            // α too: the rig stops at ±5°, short of the peak (≈ 8°), where Fy
            // still grows by 6–8 % from 3.5° to 5°, enough to read α from.
            // The α block's grid is finest along F̂y/F̂z, where α bends most
            // (near each load's peak); OSx only corrects it (3 terms).
            // Fx, read from the peaks' front/rear asymmetry, gets a finer grid
            // where the peaks are resolved (FX_TERMS_RESOLVED_PEAKS).
            Architecture::Itire | Architecture::ItireOffsets => blocks
                .map(|d| {
                    let terms = if d.output == Quantity::Alpha {
                        [35, 25, 3][..d.inputs.len()].to_vec()
                    } else if d.output == Quantity::Fx && architecture == Architecture::Itire {
                        vec![FX_TERMS_RESOLVED_PEAKS; d.inputs.len()]
                    } else {
                        uniform(&d)
                    };
                    plan(d, terms, true, false, false)
                })
                .collect(),
        };
        let smoothness = match architecture {
            Architecture::Seed => 0.0,
            Architecture::Itire | Architecture::ItireOffsets => SMOOTHNESS,
        };
        Self { blocks, hold_out_every: 7, fit_consequents: true, max_utilisation: 0.9, smoothness }
    }
}

impl Default for CascadeSettings {
    fn default() -> Self {
        Self::new(Architecture::Seed)
    }
}

/// Terms per input of the `itire` Fx block (εy1f, εy1r, εy2f, εy2r). Over the
/// DOE's slip ratios Fx moves the front and rear peaks apart by about
/// ±130 µε, a quarter of the 9-term spacing (536 µε): one cell's corners
/// carry Fx's whole swing and its change with the load. On the rig, Fx held
/// out / off the grid, front and rear tire: 9 terms 0.026 / 0.024 and 0.025 /
/// 0.023; 11: 0.022 / 0.020 and 0.022 / 0.020; 13: 0.020 / 0.020 and 0.0195 /
/// 0.0205; 15: 0.019 / 0.022 and 0.018 / 0.023 (between the levels it fits
/// noise). At 1 kHz (`itire-offsets`) a few samples resolve the asymmetry and
/// 13 terms were worse (off the grid 0.2136 → 0.2150): 9 there.
const FX_TERMS_RESOLVED_PEAKS: usize = 13;

/// The seed's rule count per block output (its Figure 9), for comparison.
fn seed_rules(q: Quantity) -> usize {
    match q {
        Quantity::Alpha => 21,
        Quantity::Fz => 217,
        Quantity::Fy => 460,
        Quantity::Fx => 145,
    }
}

/// Ridge weight pulling the fitted consequents toward Wang–Mendel's.
const RIDGE: f64 = 1e-3;
/// Second-difference weight of the smooth consequent fit (`itire` blocks).
const SMOOTHNESS: f64 = 1e-2;

pub struct Learned {
    pub manifest: Manifest,
    pub defs: Vec<EngineDef>,
    pub report: String,
    /// Normalized errors of the whole cascade on the held-out conditions (α, Fz, Fx, Fy).
    pub held_out: [ErrorAccumulator; 4],
    /// The same on the held-out free-rolling (κ = 0) conditions.
    pub held_out_free_rolling: [ErrorAccumulator; 4],
}

/// Learns the cascade from rig rows, block by block in evaluation order;
/// a block's estimated inputs (α̂, F̂z) are the upstream blocks' outputs on
/// the same rows, as the cascade sees them in the loop.
pub fn learn_cascade(
    rows: &[RigRow],
    settings: &CascadeSettings,
    seed: u64,
    doe: serde_json::Value,
    preset: &str,
) -> Result<Learned> {
    let usable: Vec<&RigRow> = rows.iter().filter(|r| r.has_every_feature()).collect();
    if usable.len() * 2 < rows.len() || usable.is_empty() {
        return Err(InputError::new(
            "<rig data>",
            format!(
                "only {} of {} rig conditions have every feature (the extractor flagged the rest; \
                 `itire rig --out DIR` writes the conditions and their features): a calibration needs \
                 at least half of them",
                usable.len(),
                rows.len()
            ),
        )
        .into());
    }
    let mut train: Vec<&RigRow> = Vec::new();
    let mut test: Vec<&RigRow> = Vec::new();
    for (i, r) in usable.iter().enumerate() {
        if settings.hold_out_every > 0 && i % settings.hold_out_every == 0 {
            test.push(r)
        } else {
            train.push(r)
        }
    }
    let mut blocks: Vec<BlockManifest> = Vec::new();
    let mut defs: Vec<EngineDef> = Vec::new();
    let all_defs: Vec<BlockDef> = settings.blocks.iter().map(|p| p.def.clone()).collect();
    for (index, plan) in settings.blocks.iter().enumerate() {
        let def = &plan.def;
        let stem = block_stem(&all_defs, index);
        let names: Vec<String> = def.inputs.iter().map(|s| s.name()).collect();
        let relative = plan.peaks_above_offset;
        let mut rows_b: Vec<&RigRow> = if plan.free_rolling_only {
            train.iter().copied().filter(|r| r.condition.kappa == 0.0).collect()
        } else {
            train.clone()
        };
        if plan.reference_surface_only {
            rows_b.retain(|r| r.condition.friction == rig::REFERENCE_SURFACE);
        }
        if plan.below_peak_only {
            // Near the force peak α barely moves the forces, and so the strains.
            rows_b.retain(|r| unsaturated(r, &usable, settings.max_utilisation));
        }
        // Upstream estimates on these rows, from the blocks learned so far.
        let upstream = if blocks.is_empty() {
            None
        } else {
            let partial = Manifest {
                format: String::new(),
                doe: serde_json::Value::Null,
                seed,
                sensor_preset: String::new(),
                blocks: blocks.clone(),
                unit_corrections: Vec::new(),
                baseline: None,
                feature_walk: None,
            };
            let c = Cascade::from_parts(partial, defs.clone())?;
            let mut sc = c.scratches();
            Some(rows_b.iter().map(|r| c.evaluate(&r.features, &mut sc).0).collect::<Vec<[f64; 4]>>())
        };
        let raw: Vec<Vec<f64>> = def
            .inputs
            .iter()
            .map(|&src| match src {
                Source::Feature(f) => {
                    rows_b.iter().map(|r| prepare(&r.features, relative)[f.index()]).collect()
                }
                other => match &upstream {
                    Some(u) => u.iter().map(|e| other.from_estimates(e).unwrap_or(f64::NAN)).collect(),
                    None => rows_b
                        .iter()
                        .map(|r| {
                            let truth = Quantity::ALL.map(|q| truth_of(r, q));
                            other.from_estimates(&truth).unwrap_or(f64::NAN)
                        })
                        .collect(),
                },
            })
            .collect();
        let train = &rows_b;
        let input_ranges: Vec<Range> = raw.iter().map(|c| Range::of(c.iter().copied())).collect();
        let output_range = Range::of(train.iter().map(|r| truth_of(r, def.output)));
        let cols: Vec<Vec<f64>> = raw
            .iter()
            .zip(&input_ranges)
            .map(|(c, rg)| c.iter().map(|&v| rg.normalize(v)).collect())
            .collect();
        let ys: Vec<f64> = train.iter().map(|r| output_range.normalize(truth_of(r, def.output))).collect();
        let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
        let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
        // (engine, output terms, rules learned from data, rules filled)
        let (mut engine_def, output_terms, rules_learned, rules_filled) = match &plan.first_order {
            Some(fo) => {
                let d = fit_first_order(&name_refs, def.output.name(), &refs, &ys, fo)?;
                let n = d.rules.len();
                (d, 0, n, 0)
            }
            None => {
                let ls = LearnSettings {
                    input_terms: plan.input_terms.clone(),
                    output_terms: plan.output_terms,
                    conflict: ConflictPolicy::WeightedAverage,
                    coverage: CoveragePolicy::NearestCell,
                };
                let learned = wang_mendel_columns(&name_refs, def.output.name(), &refs, &ys, &ls)?;
                let mut d = learned.engine.def().clone();
                if settings.fit_consequents {
                    d = fit_consequents(&d, &ls.input_terms, &cols, &ys, RIDGE, settings.smoothness)?;
                }
                (d, ls.output_terms, learned.stats.rules_from_data, learned.stats.rules_filled)
            }
        };
        engine_def.name = format!("{stem}_block");
        blocks.push(BlockManifest {
            def: def.clone(),
            file: format!("{stem}.fis"),
            input_ranges,
            output_range,
            input_terms: plan.input_terms.clone(),
            output_terms,
            rules_learned,
            rules_filled,
            seed_rules: seed_rules(def.output),
            peaks_above_offset: relative,
        });
        defs.push(engine_def);
    }
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        doe,
        seed,
        sensor_preset: preset.into(),
        blocks,
        unit_corrections: Vec::new(),
        baseline: None,
        feature_walk: FeatureWalk::from_rig(rows),
    };
    // Held-out check (upstream estimates, not truth): each block's row scores
    // the cascade up to it, the whole cascade gives the final figures.
    // (unsaturated() scans every row, so the flags are worked out once.)
    let test_free: Vec<bool> = test
        .iter()
        .map(|r| r.condition.kappa == 0.0 && unsaturated(r, &usable, settings.max_utilisation))
        .collect();
    let score = |n: usize| -> Result<[[ErrorAccumulator; 4]; 3]> {
        let partial = Manifest { blocks: manifest.blocks[..n].to_vec(), ..manifest.clone() };
        let cascade = Cascade::from_parts(partial, defs[..n].to_vec())?;
        let mut scratch = cascade.scratches();
        let [mut learning, mut held, mut held_free] = [[ErrorAccumulator::default(); 4]; 3];
        let push = |acc: &mut [ErrorAccumulator; 4], r: &RigRow, e: &[f64; 4]| {
            for q in Quantity::ALL {
                acc[q as usize].push(truth_of(r, q), e[q as usize]);
            }
        };
        for r in &train {
            push(&mut learning, r, &cascade.evaluate(&r.features, &mut scratch).0);
        }
        for (r, &free) in test.iter().zip(&test_free) {
            let (e, _) = cascade.evaluate(&r.features, &mut scratch);
            push(&mut held, r, &e);
            if free {
                push(&mut held_free, r, &e);
            }
        }
        Ok([learning, held, held_free])
    };
    let mut report = String::from(
        "| block | inputs | terms | rules learned (+filled) | seed's rules | E learning | E held out | E held out, κ = 0, unsaturated |\n|---|---|---|---:|---:|---:|---:|---:|\n",
    );
    let mut whole = None;
    for (i, bm) in manifest.blocks.iter().enumerate() {
        let q = bm.def.output as usize;
        let [learning, held, held_free] = score(i + 1)?;
        whole = Some((held, held_free));
        let _ = writeln!(
            report,
            "| {} | {} | {:?} → {} | {} (+{}) | {} | {:.4} | {:.4} | {:.4} |",
            bm.file.trim_end_matches(".fis"),
            bm.def.inputs.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
            bm.input_terms,
            bm.output_terms,
            bm.rules_learned,
            bm.rules_filled,
            bm.seed_rules,
            learning[q].normalized_error(),
            held[q].normalized_error(),
            held_free[q].normalized_error()
        );
    }
    let (acc, acc_free) = whole.ok_or_else(|| Error::Other("a cascade without blocks".into()))?;
    let _ = writeln!(report, "\n{} rig conditions for learning, {} held out.", train.len(), test.len());
    Ok(Learned { manifest, defs, report, held_out: acc, held_out_free_rolling: acc_free })
}
