//! The block structure of a cascade: where each block input comes from
//! ([`Source`]), which inputs estimate which output ([`BlockDef`], [`Blend`]),
//! the structures calibration can learn ([`Architecture`]), how the blocks'
//! files are named, and how the peaks are taken above their offsets.

use crate::types::{Feature, Quantity};
use serde::{Deserialize, Serialize};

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_blend_averages_at_small_values_and_fades_out() {
        let b = Blend { weight: 0.5, full_below: 1.0, none_above: 2.0 };
        assert_eq!(b.of(0.5, 1.5), 1.0, "the weight below full_below");
        assert_eq!(b.of(-1.5, -0.5), -1.25, "half the weight half way, by magnitude");
        assert_eq!(b.of(2.5, 0.0), 2.5, "the earlier estimate alone beyond none_above");
        assert_eq!(b.of(0.5, f64::NAN), 0.5, "a missing later estimate leaves the earlier one");
    }
}
