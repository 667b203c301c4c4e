//! The offsets' drift tracker: which blocks it compares ([`DriftBlocks`]),
//! and the running estimate of the drifting Fy block's error that the
//! wheel estimator takes off before the blocks after it read it.

use super::correction::OutputCorrection;
use super::evaluate::{Block, Cascade};
use super::structure::Source;
use crate::types::Quantity;

/// The offsets drift with their gauges (a random walk the tare cannot
/// remove), and so does a Fy read from them; a Fy read from the peaks above
/// their offsets does not. The tracker averages the difference of the two
/// over [`DRIFT_TIME_CONSTANT_S`] and takes it off the offsets' Fy before the
/// blocks after it (α) read it: the offsets' precision from one passage to
/// the next, the peaks' freedom from drift over seconds.
#[derive(Debug, Clone)]
pub(super) struct OffsetDriftTracker {
    pub(super) blocks: DriftBlocks,
    /// The unit's `drift_zero`.
    zero: f64,
    /// Current estimate of the drifting block's error [N], and the instant
    /// it was last updated.
    pub(super) error: f64,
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
    pub(super) fn for_cascade(cascade: &Cascade, zero: f64) -> Option<Self> {
        let blocks = cascade.drift_blocks()?;
        Some(OffsetDriftTracker { blocks, zero, error: 0.0, last_instant: f64::NAN })
    }

    /// Takes the block outputs of an estimate at `instant` and the unit's
    /// span-check corrections (the reference is the Fy as reported).
    pub(super) fn update(
        &mut self,
        instant: f64,
        outputs: &[f64],
        corrections: &[OutputCorrection],
        spin: f64,
    ) {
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
