//! Whether an estimate can be trusted, from what the estimator itself knows
//! (its features, its estimates, its calibration files; never the truth):
//!
//! - **inside**: every block input, normalized by the calibration's ranges,
//!   lay inside [−1, 1] (the cascade flags the others EXTRAPOLATED) and no
//!   input was stale or faulty: the tire was inside what the estimator was
//!   learned on.
//! - **slip region**: from the estimated friction utilization û
//!   ([`super::grip`]): `below` the force peak (û < near_peak: α observable
//!   from the force), `near` it (α observable, but its error grows as the
//!   force flattens), `peak` (û ≥ past_peak: at or past the force peak,
//!   where the force no longer tells the slip), `unknown` (no grip model).
//! - **valid** = inside and below the peak.

use super::cascade::Cascade;
use super::grip::GripModel;
use crate::types::{Quality, Quantity, SlipRegion, Validity};

/// The validity of an estimate of quality `quality` and estimated
/// utilization `utilization` under `grip` (None: no grip model).
pub fn classify(quality: Quality, utilization: f64, grip: Option<&GripModel>) -> Validity {
    let outside = Quality::EXTRAPOLATED | Quality::STALE | Quality::NO_RULE;
    let inside = quality.0 & outside.0 == 0 && quality.is_fault_free();
    let region = match grip {
        None => SlipRegion::Unknown,
        Some(_) if !utilization.is_finite() => SlipRegion::Unknown,
        Some(g) if utilization < g.near_peak => SlipRegion::Below,
        Some(g) if utilization < g.past_peak => SlipRegion::Near,
        Some(_) => SlipRegion::Peak,
    };
    Validity { inside, region }
}

/// The grip estimate and validity of a cascade's output `e` (α, Fz, Fx, Fy
/// in the tire frame) of quality `quality`: the estimator's one call.
pub fn assess(cascade: &Cascade, e: &[f64; 4], quality: Quality) -> (f64, Validity) {
    let grip = cascade.grip.as_ref();
    let u = grip.map_or(f64::NAN, |g| {
        g.utilization(e[Quantity::Fz as usize], e[Quantity::Fx as usize], e[Quantity::Fy as usize])
    });
    (u, classify(quality, u, grip))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_follow_the_utilization_and_validity_needs_both() {
        let g = GripModel {
            format: super::super::grip::GRIP_FORMAT.into(),
            formula: String::new(),
            reference_friction: 1.0,
            loads: vec![1000.0],
            peak: vec![1.5],
            near_peak: 0.8,
            past_peak: 0.95,
        };
        let at = |u: f64, q: Quality| classify(q, u, Some(&g));
        assert_eq!(at(0.3, Quality::OK), Validity { inside: true, region: SlipRegion::Below });
        assert!(at(0.3, Quality::OK).valid());
        assert_eq!(at(0.9, Quality::OK).region, SlipRegion::Near);
        assert_eq!(at(0.95, Quality::OK).region, SlipRegion::Peak);
        assert!(!at(0.9, Quality::OK).valid());
        assert!(!at(0.3, Quality::EXTRAPOLATED).valid(), "outside the calibration ranges");
        assert!(!at(0.3, Quality::FAULT).valid());
        assert!(at(0.3, Quality::FEW_SAMPLES).valid(), "a caveat, not a fault");
        assert_eq!(classify(Quality::OK, 0.3, None).region, SlipRegion::Unknown);
        for r in SlipRegion::ALL {
            assert_eq!(SlipRegion::from_code(r.code()), Some(r));
            assert_eq!(SlipRegion::from_name(r.name()), Some(r));
        }
    }
}
