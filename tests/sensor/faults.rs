//! Fault injection: every injected fault that falls inside a passage's windows
//! is flagged, clean passages are not flagged, and no passage ever yields a
//! value outside the physical range.

use crate::common;
use common::*;
use itire::sensor::{FaultKind, IntelligentTire, SensorConfig, TireGeometry};
use itire::{Features, Quality};

fn run_faults(cfg: &SensorConfig, op: &Op, seconds: f64) -> (Vec<Features>, Vec<itire::sensor::FaultEvent>) {
    let mut tire = IntelligentTire::new(cfg, TireGeometry::default(), "L2", false, 5);
    let mut out = Vec::new();
    let steps = (seconds / 1e-3) as usize;
    let mut prev = state(op, 0.0);
    for k in 1..=steps {
        let next = state(op, k as f64 * 1e-3);
        tire.advance(&prev, &next, 25.0, &mut out);
        prev = next;
    }
    (out, tire.fault_log().to_vec())
}

/// Station of each channel in the seed layout: ch1 → station 0, ch2/ch3 → 1.
fn station_of(ch: usize) -> usize {
    if ch == 0 { 0 } else { 1 }
}

fn check(kind: FaultKind, flag: Quality, preset: &str) {
    let mut cfg = SensorConfig::preset(preset).unwrap();
    let f = &mut cfg.faults;
    match kind {
        FaultKind::Dropout => f.dropout_rate = 2.0,
        FaultKind::Spike => f.spike_rate = 5.0,
        FaultKind::Saturation => f.saturation_rate = 2.0,
        FaultKind::Stuck => f.stuck_rate = 1.0,
    }
    let op = Op { v_kmh: 30.0, alpha_deg: 3.0, ..Default::default() };
    let omega = op.v_kmh / 3.6 / RE;
    let (fs, log) = run_faults(&cfg, &op, 30.0);
    assert!(log.len() > 10, "{kind:?}: only {} events", log.len());
    let lo = cfg.extract.physical_range_ue[0];
    let hi = cfg.extract.physical_range_ue[1];
    let deg = |d: f64| d.to_radians() / omega;
    let fs_hz = cfg.daq.sample_rate_hz.unwrap_or(if preset == "modern" { 20e3 } else { 1e3 });
    // An event must reach this far into a window to count: 2 samples, or for a
    // stuck gauge the run length the detector needs (a shorter hold is harmless).
    let need = if kind == FaultKind::Stuck { cfg.extract.stuck_run as f64 } else { 2.0 };
    let margin = need / fs_hz;
    let (mut hit, mut missed, mut clean, mut false_pos) = (0, 0, 0, 0);
    for p in &fs {
        for v in p.values.iter().filter(|v| v.is_finite()) {
            assert!((lo..=hi).contains(v), "{kind:?}: value {v} outside the physical range");
        }
        // The passage's windows in time: offset (and its mirror when on),
        // search [−30°, +30°].
        let [w0, w1] = cfg.extract.offset_window_deg;
        let mut wins = vec![(p.t + deg(w0), p.t + deg(w1)), (p.t + deg(-30.0), p.t + deg(30.0))];
        if cfg.extract.offset_mirror {
            wins.push((p.t + deg(-w1), p.t + deg(-w0)));
        }
        let inside = log.iter().any(|e| {
            station_of(e.channel) == p.station
                && wins.iter().any(|&(a, b)| e.t_start <= b - margin && e.t_end >= a + margin)
        });
        let touches = log.iter().any(|e| {
            station_of(e.channel) == p.station
                && wins.iter().any(|&(a, b)| e.t_start <= b + 20.0 / fs_hz && e.t_end >= a - 20.0 / fs_hz)
        });
        if inside {
            if p.quality.contains(flag) && p.quality.contains(Quality::FAULT) {
                hit += 1;
            } else {
                missed += 1;
                println!("missed {kind:?} at passage t {:.4} st {} q {:?}", p.t, p.station, p.quality);
            }
        } else if !touches {
            clean += 1;
            if p.quality.contains(Quality::FAULT) {
                false_pos += 1;
            }
        }
    }
    println!(
        "{preset:>8} {kind:?}: {} events, {hit} faulty passages flagged, {missed} missed, {false_pos}/{clean} clean passages flagged",
        log.len()
    );
    assert!(hit > 5, "{kind:?}: too few faulty passages to test ({hit})");
    assert_eq!(missed, 0, "{kind:?}: faulty passages not flagged");
    assert_eq!(false_pos, 0, "{kind:?}: clean passages flagged");
}

#[test]
fn dropouts_flagged() {
    check(FaultKind::Dropout, Quality::DROPOUT, "modern");
    check(FaultKind::Dropout, Quality::DROPOUT, "seed-daq");
}

#[test]
fn spikes_flagged() {
    check(FaultKind::Spike, Quality::SPIKE, "modern");
    check(FaultKind::Spike, Quality::SPIKE, "seed-daq");
}

#[test]
fn saturation_flagged() {
    check(FaultKind::Saturation, Quality::SATURATED, "modern");
    check(FaultKind::Saturation, Quality::SATURATED, "seed-daq");
}

#[test]
fn stuck_gauge_flagged() {
    check(FaultKind::Stuck, Quality::STUCK, "modern");
    check(FaultKind::Stuck, Quality::STUCK, "seed-daq");
}

#[test]
fn all_faults_at_once_stay_in_range() {
    let mut cfg = SensorConfig::default();
    cfg.faults.dropout_rate = 3.0;
    cfg.faults.spike_rate = 10.0;
    cfg.faults.saturation_rate = 3.0;
    cfg.faults.stuck_rate = 2.0;
    let (fs, _) =
        run_faults(&cfg, &Op { v_kmh: 50.0, fz: 1000.0, alpha_deg: 8.0, ..Default::default() }, 20.0);
    let flagged = fs.iter().filter(|p| !p.quality.is_ok()).count();
    println!("{} passages, {flagged} flagged", fs.len());
    assert!(flagged > 10);
    for p in &fs {
        for v in p.values.iter().filter(|v| v.is_finite()) {
            assert!((-4000.0..=6000.0).contains(v));
        }
    }
}

/// A noise-free (diagnostic) sensor holds identical ADC codes out of the patch,
/// which the stuck detector would flag on every passage: the configuration is
/// refused, naming the field, unless the detector is off (`stuck_run = 0`), and
/// then its passages are clean.
#[test]
fn noise_free_sensor_needs_the_stuck_detector_off_and_is_clean() {
    let mut cfg = SensorConfig::default();
    cfg.daq.noise_ue = 0.0;
    cfg.daq.drift_ue_per_sqrt_s = 0.0;
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field.as_deref(), Some("sensor.extract.stuck_run"), "{e}");
    assert!(e.message.contains("noise_ue"), "{e}");
    // Half an ADC step of noise is still too little; one step is enough.
    let lsb = 2.0 * cfg.daq.adc_range_ue / (1u64 << cfg.daq.adc_bits) as f64;
    cfg.daq.noise_ue = 0.5 * lsb;
    assert!(cfg.validate().is_err());
    cfg.daq.noise_ue = lsb;
    assert!(cfg.validate().is_ok());
    cfg.daq.noise_ue = 0.0;
    let op = Op { v_kmh: 50.0, fz: 1000.0, alpha_deg: 2.0, ..Default::default() };
    cfg.extract.stuck_run = 0;
    let (fs, _) = run_faults(&cfg, &op, 2.0);
    assert!(fs.len() > 20);
    for p in &fs {
        assert!(p.quality.is_ok(), "passage at {:.3} s flagged {:?}", p.t, p.quality);
        assert!(p.values.iter().filter(|v| v.is_finite()).count() >= 3);
    }
}
