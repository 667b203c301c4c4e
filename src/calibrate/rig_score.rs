//! Scoring a cascade on rig rows: the truth of each quantity on the rig,
//! which conditions are below the force peak, and the normalized errors on
//! all rows and on those below the peak ([`score_on_rig`]).

use crate::estimator::cascade::Cascade;
use crate::metrics::ErrorAccumulator;
use crate::rig::RigRow;
use crate::types::Quantity;

pub(super) fn truth_of(row: &RigRow, q: Quantity) -> f64 {
    match q {
        Quantity::Alpha => row.condition.alpha_deg.to_radians(),
        Quantity::Fz => row.condition.fz,
        Quantity::Fx => row.fx,
        Quantity::Fy => row.fy,
    }
}

/// Whether a rig condition's lateral force is below `max` of the largest
/// |Fy| the rig saw at that load, speed and surface (the tire is not near its peak).
pub(super) fn unsaturated(row: &RigRow, all: &[&RigRow], max: f64) -> bool {
    let c = &row.condition;
    let peak = all
        .iter()
        .filter(|r| {
            r.condition.fz == c.fz
                && r.condition.speed_kmh == c.speed_kmh
                && r.condition.kappa == c.kappa
                && r.condition.friction == c.friction
        })
        .map(|r| r.fy.abs())
        .fold(0.0, f64::max);
    row.fy.abs() <= max * peak
}

/// Normalized errors of a cascade on rig rows (α, Fz, Fx, Fy): all rows, and
/// those below the force peak (where α is observable).
pub fn score_on_rig(cascade: &Cascade, rows: &[RigRow], max_utilisation: f64) -> [[ErrorAccumulator; 4]; 2] {
    let usable: Vec<&RigRow> = rows.iter().filter(|r| r.has_every_feature()).collect();
    let mut scratch = cascade.scratches();
    let mut acc = [[ErrorAccumulator::default(); 4]; 2];
    for r in &usable {
        let (e, _) = cascade.evaluate(&r.features, &mut scratch);
        let below_peak = unsaturated(r, &usable, max_utilisation);
        for q in Quantity::ALL {
            acc[0][q as usize].push(truth_of(r, q), e[q as usize]);
            if below_peak {
                acc[1][q as usize].push(truth_of(r, q), e[q as usize]);
            }
        }
    }
    acc
}
