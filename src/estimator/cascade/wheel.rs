//! One wheel's estimator in the loop: each feature's newest readings, the
//! instant an estimate stands for, the features aligned to it, the cascade
//! run with the unit's corrections and the drift tracker.

use super::correction::UnitCorrection;
use super::drift::OffsetDriftTracker;
use super::evaluate::Cascade;
use crate::estimator::align::Reading;
use crate::estimator::fuzzy::Scratch;
use crate::types::{Estimate, Feature, Features, Quality, Quantity, Wheel};
use std::sync::Arc;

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

/// One wheel's estimator in the loop. The two gauge stations pass the patch
/// 123.75° apart and a station's offsets are read before its peaks, so the
/// newest readings of the eight features describe different instants. Each
/// passage dates the estimate at the newest instant that every live feature
/// has reached, and the features read after it are aligned back to it (by
/// the calibration's feature walk, [`crate::estimator::align`]): the inputs of a block
/// are of one instant (the estimate arrives up to one station gap later than
/// that instant).
#[derive(Clone)]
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
        let (grip, validity) = crate::estimator::validity::assess(&self.cascade, &e, quality);
        Some(Estimate {
            t: instant,
            wheel: self.wheel,
            alpha: sign * e[Quantity::Alpha as usize],
            fz: e[Quantity::Fz as usize],
            fx: e[Quantity::Fx as usize],
            fy: sign * e[Quantity::Fy as usize],
            quality,
            fresh: self.cascade.depends.map(|d| d.iter().zip(&live).any(|(&d, &l)| d && l)),
            grip,
            validity,
        })
    }
}
