//! The in-loop estimator's timing: every estimate is dated at the newest
//! instant all its features have reached (each at the instant it was read,
//! offsets at their window), newer readings are interpolated back to it, and a
//! station that stops reporting no longer holds the estimates back.
//! (`align.rs` tests what the feature walk adds to the straight lines.)

use itire::estimator::cascade::{Cascade, WheelEstimator};
use itire::scenario::default_vehicle_path;
use itire::types::{Estimate, Feature, Features, Quality, Wheel};
use std::sync::Arc;

fn load() -> Cascade {
    let dir = default_vehicle_path().parent().unwrap().join("f3/estimator/front");
    Cascade::load(&dir).expect("the built-in front estimator")
}

fn cascade() -> Arc<Cascade> {
    Arc::new(load())
}

/// The same estimator aligning each feature on the line between its own readings.
fn cascade_on_lines() -> Arc<Cascade> {
    let mut c = load();
    assert!(c.manifest.feature_walk.is_some(), "the built-in estimator has a feature walk");
    c.manifest.feature_walk = None;
    Arc::new(c)
}

/// Straight running at 80 km/h on the front-left tire (values of a run's
/// features.csv): station 1 reads ch1 and ch3, station 0 reads ch2.
const STRAIGHT: [f64; Feature::COUNT] = [0.3, -0.1, -58.1, 1408.0, 1105.0, 1120.0, 1054.0, 1070.0];

fn passage(station: usize, t: f64, offset_lag: f64, scale: f64) -> Features {
    let mut values = [f64::NAN; Feature::COUNT];
    let own: &[Feature] = if station == 1 {
        &[Feature::OSx, Feature::OSy2, Feature::Ex, Feature::Ey2f, Feature::Ey2r]
    } else {
        &[Feature::OSy1, Feature::Ey1f, Feature::Ey1r]
    };
    for f in own {
        values[f.index()] = STRAIGHT[f.index()] * scale;
    }
    Features {
        t,
        t_offset: t - offset_lag,
        t_front: t,
        t_rear: t,
        wheel: Wheel::L1,
        station,
        values,
        quality: Quality::OK,
    }
}

/// One revolution is 0.07 s; station 0 passes 123.75° after station 1.
const REV: f64 = 0.07;
const GAP: f64 = REV * 123.75 / 360.0;
const LAG: f64 = REV * 80.0 / 360.0;

#[test]
fn estimates_are_dated_at_the_newest_common_instant() {
    let mut est = WheelEstimator::new(cascade(), Wheel::L1);
    let mut instants = Vec::new();
    for k in 0..6 {
        let t1 = 0.1 + k as f64 * REV;
        for f in [passage(1, t1, LAG, 1.0), passage(0, t1 + GAP, LAG, 1.0)] {
            if let Some(e) = est.consume(&f) {
                instants.push((f.t, e.t));
            }
        }
    }
    assert!(instants.len() >= 9, "estimates: {instants:?}");
    for (released, instant) in &instants {
        assert!(instant < released, "an estimate dated {instant} s after its release {released} s");
        // Never older than the other station's offsets: one station gap plus
        // the offset window's lag behind the passage that completes it.
        assert!(released - instant <= REV - GAP + LAG + 1e-12, "{released} − {instant} too old");
    }
    assert!(instants.windows(2).all(|w| w[1].1 > w[0].1), "instants not increasing: {instants:?}");
    // At a station-0 passage the newest common instant is station 1's offsets.
    let (released, instant) = instants.last().unwrap();
    let t1 = 0.1 + 5.0 * REV;
    assert!((released - (t1 + GAP)).abs() < 1e-12 && (instant - (t1 - LAG)).abs() < 1e-12);
}

/// The estimate of features ramping linearly in time, and the estimate of
/// the features held at the ramp's value at the first one's instant.
fn ramp_and_frozen(cascade: &Arc<Cascade>) -> (Estimate, Estimate) {
    let ramp = |t: f64| 1.0 + 0.02 * t;
    let mut moving = WheelEstimator::new(cascade.clone(), Wheel::L1);
    let mut last = None;
    for k in 0..4 {
        let t1 = 0.1 + k as f64 * REV;
        for (st, t) in [(1, t1), (0, t1 + GAP)] {
            // Peaks and offsets at their own instants, on one ramp.
            let mut f = passage(st, t, 0.0, 1.0);
            for feat in Feature::ALL {
                let at = if feat.is_offset() { t - LAG } else { t };
                f.values[feat.index()] *= ramp(at);
            }
            f.t_offset = t - LAG;
            if let Some(e) = moving.consume(&f) {
                last = Some(e);
            }
        }
    }
    let e = last.expect("estimates");
    let mut frozen = WheelEstimator::new(cascade.clone(), Wheel::L1);
    let mut reference = None;
    // A revolution before as well, so that it measures the same spin rate.
    for (st, t) in [(1, e.t - REV), (0, e.t - REV), (1, e.t), (0, e.t)] {
        let f = Features { t_offset: t, ..passage(st, t, 0.0, ramp(e.t)) };
        reference = frozen.consume(&f).or(reference);
    }
    (e, reference.expect("a reference estimate"))
}

#[test]
fn features_read_after_the_instant_are_interpolated_back_to_it() {
    // On straight lines the two estimates are equal. The walk reads every
    // feature's three readings and how the features moved together on the
    // rig, which is not this ramp: it comes within 0.1 N (the ramp moves Fz
    // by 1.7 N per revolution; measured: 0.04 N).
    for (cascade, newtons, how) in [(cascade_on_lines(), None, "lines"), (cascade(), Some(0.1), "walk")] {
        let (e, r) = ramp_and_frozen(&cascade);
        // Not α: it reads the offsets' Fy after the drift tracker, whose state
        // depends on the estimates before (the frozen estimator has had one).
        for (a, b, what) in [(e.fz, r.fz, "Fz"), (e.fy, r.fy, "Fy"), (e.fx, r.fx, "Fx")] {
            assert!(
                (a - b).abs() <= newtons.unwrap_or(1e-6 * b.abs().max(1.0)),
                "{how}, {what}: {a} interpolated vs {b} at the instant"
            );
        }
    }
}

#[test]
fn a_silent_station_stops_holding_estimates_back() {
    let mut est = WheelEstimator::new(cascade(), Wheel::L1);
    for k in 0..3 {
        let t1 = 0.1 + k as f64 * REV;
        est.consume(&passage(1, t1, LAG, 1.0));
        est.consume(&passage(0, t1 + GAP, LAG, 1.0));
    }
    // Station 0's gauge dies: only station 1 reports from here on.
    let mut late = Vec::new();
    for k in 3..10 {
        let t1 = 0.1 + k as f64 * REV;
        if let Some(e) = est.consume(&passage(1, t1, LAG, 1.0)) {
            late.push((t1, e));
        }
    }
    let (t1, e) = late.last().expect("estimates go on without station 0");
    assert!((t1 - e.t - LAG).abs() < 1e-12, "dated {} s, expected its own offsets' instant", e.t);
    assert!(e.quality.contains(Quality::STALE), "a dead station's features must flag the estimate");
}

#[test]
fn the_offsets_drift_is_tracked_out_of_alpha() {
    // Straight running for 6 s while the three offsets drift by +0.5 µε/s
    // (the peaks above them do not move): the cascade alone reads that as
    // slip; the in-loop estimator takes it out against the peaks' Fy.
    let cascade = cascade();
    let drift = |t: f64| 0.5 * t;
    let mut est = WheelEstimator::new(Arc::clone(&cascade), Wheel::L1);
    let mut last = None;
    let mut t1 = 0.1;
    while t1 < 6.0 {
        for (st, t) in [(1, t1), (0, t1 + GAP)] {
            let mut f = passage(st, t, LAG, 1.0);
            for feat in Feature::ALL {
                let v = &mut f.values[feat.index()];
                if v.is_finite() {
                    // The drift moves a gauge's whole signal: offsets and peaks.
                    *v += drift(t);
                }
            }
            if let Some(e) = est.consume(&f) {
                last = Some(e);
            }
        }
        t1 += REV;
    }
    let e = last.expect("estimates");
    // The same unit's cascade without the tracker, with and without drift.
    let unit = cascade.unit_correction("L1");
    let mut scratch = cascade.scratches();
    let mut alpha = |f: &[f64; Feature::COUNT]| {
        cascade.evaluate_corrected(&unit.features(f), &mut scratch, &unit.blocks, f64::NAN).0[0]
    };
    let clean = alpha(&STRAIGHT);
    let raw = alpha(&std::array::from_fn(|i| STRAIGHT[i] + drift(e.t)));
    let (untracked, tracked) = ((raw - clean).abs(), (e.alpha - clean).abs());
    assert!(untracked > 1e-4, "the drift should move the cascade's α: {untracked} rad");
    eprintln!("α error {tracked:.2e} rad with tracking, {untracked:.2e} rad without");
    assert!(tracked < 0.2 * untracked, "α error {tracked} rad with tracking, {untracked} rad without");
}

#[test]
fn without_drift_the_tracker_leaves_alpha_alone() {
    // Straight running without drift: the tracker must hold the unit's
    // offsets' Fy at the difference the span check measured on the rig
    // (`drift_zero`), so α stays the cascade's own; pulled onto the peaks'
    // Fy instead (zero 0), α takes on the peaks' Fy error. Here the zero is
    // set to this condition's own difference, which the tracker must then
    // leave exactly where it is.
    let cascade = cascade();
    let unit = cascade.unit_correction("L1");
    let blocks = cascade.drift_blocks().expect("the itire cascade has a drift tracker");
    let mut scratch = cascade.scratches();
    let mut outputs = vec![f64::NAN; cascade.defs().count()];
    let features = unit.features(&STRAIGHT);
    let n = outputs.len();
    let clean =
        cascade.evaluate_with(&features, &mut scratch, &unit.blocks, f64::NAN, &[], n, &mut outputs).0[0];
    let own_difference = blocks.difference(&outputs, &unit.blocks, 0.0, f64::NAN);
    assert!(own_difference.abs() > 0.5, "the blocks should disagree a little: {own_difference} N");
    let run = |drift_zero: f64| {
        let correction = itire::estimator::cascade::UnitCorrection { drift_zero, ..unit.clone() };
        let mut est = WheelEstimator::new(Arc::clone(&cascade), Wheel::L1).with_unit_correction(correction);
        let mut last = None;
        let mut t1 = 0.1;
        while t1 < 6.0 {
            for f in [passage(1, t1, LAG, 1.0), passage(0, t1 + GAP, LAG, 1.0)] {
                if let Some(e) = est.consume(&f) {
                    last = Some(e);
                }
            }
            t1 += REV;
        }
        (last.expect("estimates").alpha - clean).abs()
    };
    let (held, pulled) = (run(own_difference), run(0.0));
    eprintln!(
        "difference {own_difference:.2} N: α moved {held:.2e} rad held at it, {pulled:.2e} rad pulled to 0"
    );
    assert!(pulled > 2e-5, "pulled onto the peaks' Fy, α should move: {pulled} rad");
    assert!(held < 0.02 * pulled, "α moved {held} rad held at its own difference, {pulled} rad pulled to 0");
    // And the span check measures such zeros for the car's units.
    let zeros: Vec<f64> = ["L1", "R1"].map(|u| cascade.unit_correction(u).drift_zero).into();
    assert!(zeros.iter().any(|z| z.abs() > 0.5), "the span check should measure a zero: {zeros:?} N");
}
