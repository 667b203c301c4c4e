//! The compact rule bases of `itire calibrate --rule-base compact`: every
//! block a Takagi–Sugeno system on a coarse grid (`calibrate::first_order`;
//! linear consequents for Fz, Fx and the offsets' Fy, constants for α and the
//! peaks' Fy), at most [`MAX_RULES_PER_BLOCK`] rules, so that a whole axle's
//! estimator fits in a tire module's few hundred kilobytes.

use crate::calibrate::CascadeSettings;
use crate::calibrate::first_order::FirstOrderSettings;
use crate::estimator::cascade::{Architecture, BlockDef, Source, offset_of};
use crate::types::Quantity;

/// The most rules a compact block may have.
pub const MAX_RULES_PER_BLOCK: usize = 500;
/// The most bytes an axle's estimator folder may take.
pub const MAX_AXLE_BYTES: u64 = 256 * 1024;

/// Which rule bases to learn.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum RuleBase {
    /// Zero-order blocks on fine uniform grids (up to 28 561 rules), fitted by
    /// least squares with a smoothness penalty (the shipped estimators)
    #[default]
    Grid,
    /// Takagi–Sugeno blocks on coarse grids, linear consequents for Fz, Fx
    /// and the offsets' Fy, constants for α and the peaks' Fy (≤ 500 rules
    /// each, ≤ 256 KB per axle; loads in ~3 ms instead of 50–200), fitted by one
    /// least-squares solve; in the sweep α is up to 1.3× the grid's
    Compact,
}

/// Weight of the second differences of the corner values (and of the first
/// differences of the corner gradients).
const SMOOTHNESS: f64 = 1e-3;
/// Ridge on every coefficient (only to make the solve definite).
const RIDGE: f64 = 1e-8;
/// Term peaks this share of the way from uniform to the data's quantiles.
const QUANTILE_SHARE: f64 = 0.5;
/// Flatness weight of the zero-order blocks (see
/// [`FirstOrderSettings::flatness`]): without it the Fy block read from the
/// four axial peaks, whose data lie on a thin manifold of its cells, doubled
/// the rear tires' Fy error in the sweep (feature noise amplified off the
/// manifold), and the α blocks were 1.5–2.6× the fine grid's at 80 km/h.
const FLATNESS: f64 = 1e-2;

/// Flatness weight of the first α block: keeps its surface flat off the rig
/// data's manifold in (F̂y/F̂z, F̂z, OSx), where the car's low-load tire near
/// the peak reads it (0.01: 1.33× the fine grid's α there, 0.1: 1.30×, 0.3:
/// 1.39×, 1: 1.75×).
const ALPHA_FLATNESS: f64 = 0.1;

/// The compact layout of a block: terms per input, consequent order and
/// flatness, as measured in the sweep against the fine grids.
fn layout(def: &BlockDef) -> FirstOrderSettings {
    let n = def.inputs.len();
    let reads_estimate = def.inputs.iter().any(|s| matches!(s, Source::Estimate(_)));
    let all_peaks = def.inputs.iter().all(|s| matches!(s, Source::Feature(f) if offset_of(*f).is_some()));
    // (terms, linear, flatness)
    let (terms, linear, flatness) = match (def.output, n) {
        // α bends along F̂y/F̂z (steeply near each load's peak); first-order
        // bumps between the rig's levels overshot there (off the learning
        // grid α 0.12–0.22 against 0.05), so constants, many terms on F̂y/F̂z.
        // The first α block decides above 2° (see ALPHA_BLEND), where the
        // sweep's worst cell is the inner front tire at 400 N and 4° in the
        // SWD at 80 km/h. Worst α cell of the sweep against the fine grid's:
        // [20, 8, 3] 1.58×; [30, 5, 3] 1.30× (with ALPHA_FLATNESS; [25, 6, 3]
        // 1.36×, [30, 4, 4] 1.31×, OSx on 2 terms 2.0×, without OSx 4.5×,
        // first-order 1.33–6×, F̂y/(µ_ref(F̂z)·F̂z) for F̂y/F̂z 1.5–1.8×, a
        // (F̂y/F̂z, F̂z) block then an (α̂, F̂z, OSx) one 2.2–3.6×, an α read
        // from (OSx, F̂z) averaged in 2.5–4.3×). Seeds 2–5 give 1.02–1.31×.
        (Quantity::Alpha, 3) => (vec![30, 5, 3], false, ALPHA_FLATNESS),
        (Quantity::Alpha, 2) => (vec![25, 20], false, FLATNESS),
        (Quantity::Alpha, _) => (vec![6; n], false, FLATNESS),
        // [5, 5, 4, 4] made the front tires' Fy 1.2–1.6× the fine grid's.
        (Quantity::Fy, 4) if all_peaks => (vec![5, 5, 5, 4], false, FLATNESS),
        // Fz, Fx and the offsets' Fy: linear consequents on 4 terms per input
        // were as good as the 9–13-term grids on held-out rig conditions; a
        // block that also reads an estimate (F̂z, F̂y) held out as well on 3.
        (_, 4) if reads_estimate => (vec![3; 4], true, 0.0),
        (_, 4) => (vec![4; 4], true, 0.0),
        (_, 3) => (vec![7; 3], true, 0.0),
        _ => (vec![4; n], true, 0.0),
    };
    FirstOrderSettings {
        terms,
        linear,
        quantile_share: QUANTILE_SHARE,
        curvature_share: 0.0,
        smoothness: SMOOTHNESS,
        gradient_smoothness: SMOOTHNESS,
        flatness,
        ridge: RIDGE,
        gradient_ridge: 0.0,
    }
}

/// The learning settings of `architecture` with compact blocks.
pub fn settings(architecture: Architecture) -> CascadeSettings {
    let mut s = CascadeSettings::new(architecture);
    for plan in &mut s.blocks {
        let fo = layout(&plan.def);
        plan.input_terms = fo.terms.clone();
        plan.first_order = Some(fo);
    }
    s
}

/// The settings of `rule_base` for `architecture`.
pub fn settings_for(rule_base: RuleBase, architecture: Architecture) -> CascadeSettings {
    match rule_base {
        RuleBase::Compact => settings(architecture),
        RuleBase::Grid => CascadeSettings::new(architecture),
    }
}
