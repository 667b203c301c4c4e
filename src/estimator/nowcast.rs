//! The now-cast: the estimate a controller would read at any instant between
//! passages. The held (zero-order) estimate lags its instant by the release
//! latency plus the time to the next passage; the now-cast extrapolates the
//! newest α, Fz and Fy along the slope from the estimate before, for at most
//! [`NOWCAST_HORIZON`] past its instant, then holds.
//!
//! Fx is held: its estimate's passage-to-passage noise is large against its
//! change over one passage (free-rolling fronts, slow throttle at the rear),
//! and extrapolating it measured worse than holding it in the default sweep
//! (front wheels at 80 km/h 0.86 → 1.10), while α, Fz and Fy improved at
//! every speed and wheel.
//!
//! It reads the estimator's own outputs only (their values and instants).

use crate::types::{Estimate, Quantity};

/// Longest extrapolation \[s]. Driver and road inputs reach about 2 Hz; a
/// linear extrapolation of a sine of angular frequency ω is off by about
/// (ωh)²/2 of its amplitude after h, which reaches one half at h = 1/ω
/// (80 ms at 2 Hz). Measured over the default sweep's runs, capping at 80 ms
/// beats both no cap (at 30 km/h) and shorter caps (at 50–80 km/h).
pub const NOWCAST_HORIZON: f64 = 0.08;

/// Two estimates further apart than this [s] give no slope (a gap in the
/// passages: hold instead).
const MAX_SLOPE_BASE: f64 = 0.5;

const EXTRAPOLATED: [Quantity; 3] = [Quantity::Alpha, Quantity::Fz, Quantity::Fy];

#[derive(Debug, Clone, Default)]
pub struct Nowcast {
    last: Option<Estimate>,
    /// Per quantity (`Quantity as usize`): slope between the last two
    /// estimates (0 for Fx, which is held).
    slope: [f64; 4],
}

impl Nowcast {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes a new estimate (in the order the estimator releases them).
    pub fn push(&mut self, e: &Estimate) {
        self.slope = [0.0; 4];
        if let Some(prev) = &self.last {
            let base = e.t - prev.t;
            if base > 0.0 && base <= MAX_SLOPE_BASE {
                for q in EXTRAPOLATED {
                    let i = q as usize;
                    // A quantity without news repeats its value: no slope.
                    if e.fresh[i] && prev.fresh[i] {
                        let s = (q.of_estimate(e) - q.of_estimate(prev)) / base;
                        self.slope[i] = if s.is_finite() { s } else { 0.0 };
                    }
                }
            }
        }
        self.last = Some(*e);
    }

    /// The newest estimate (what the zero-order hold reads).
    pub fn held(&self) -> Option<&Estimate> {
        self.last.as_ref()
    }

    /// The estimate extrapolated to `t` (dated `t`; None before the first).
    pub fn at(&self, t: f64) -> Option<Estimate> {
        let mut e = self.last?;
        let h = (t - e.t).clamp(0.0, NOWCAST_HORIZON);
        let [da, dz, dx, dy] = self.slope.map(|s| s * h);
        e.alpha += da;
        e.fz += dz;
        e.fx += dx;
        e.fy += dy;
        e.t = t;
        Some(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{Quality, Wheel};

    fn estimate(t: f64, v: f64) -> Estimate {
        Estimate {
            t,
            wheel: Wheel::L1,
            alpha: 0.01 * v,
            fz: 3000.0 + v,
            fx: 10.0 * v,
            fy: -v,
            quality: Quality::OK,
            fresh: [true; 4],
            grip: f64::NAN,
            validity: Default::default(),
        }
    }

    #[test]
    fn follows_a_ramp_within_the_horizon_then_holds() {
        let mut n = Nowcast::new();
        assert!(n.at(0.0).is_none());
        n.push(&estimate(0.00, 0.0));
        // One estimate: no slope yet.
        assert_eq!(n.at(0.05).unwrap().fz, 3000.0);
        n.push(&estimate(0.04, 4.0)); // slope 100 per second
        let e = n.at(0.06).unwrap();
        assert!((e.alpha - 0.06).abs() < 1e-12 && (e.fz - 3006.0).abs() < 1e-9 && (e.fy + 6.0).abs() < 1e-9);
        assert_eq!(e.t, 0.06);
        // Fx is held.
        assert_eq!(e.fx, 40.0);
        // Past the horizon the extrapolation stops.
        let late = n.at(0.04 + 1.0).unwrap();
        assert!((late.fz - (3004.0 + 100.0 * NOWCAST_HORIZON)).abs() < 1e-9);
        // Before the instant (not expected, but harmless): the estimate itself.
        assert_eq!(n.at(0.0).unwrap().fz, 3004.0);
        assert_eq!(n.held().unwrap().fz, 3004.0);
    }

    #[test]
    fn no_slope_across_a_gap_or_from_a_quantity_without_news() {
        let mut n = Nowcast::new();
        n.push(&estimate(0.0, 0.0));
        n.push(&estimate(1.0, 4.0));
        assert_eq!(n.at(1.05).unwrap().fz, 3004.0);
        let mut stale = estimate(1.04, 8.0);
        stale.fresh[Quantity::Alpha as usize] = false;
        n.push(&stale);
        n.push(&estimate(1.08, 12.0));
        let e = n.at(1.10).unwrap();
        assert!((e.fz - 3014.0).abs() < 1e-9);
        // α of the previous estimate was not news: no α slope from it.
        assert_eq!(e.alpha, 0.12);
    }
}
