//! Extraction accuracy on a signal with known peaks: the rig tire's own strain
//! model, evaluated densely and noise-free, gives the true tared peaks; the
//! full chain (noise 3 µε, ADC, anti-alias, encoder quantization) at 20 kHz
//! must recover them within the noise, while the seed's 1 kHz DAQ is biased.

use crate::common;
use common::*;
use itire::Feature::{self, *};
use itire::sensor::{IntelligentTire, OperatingPoint, SensorConfig, TireGeometry};

/// (feature, gauge) pairs of the seed layout: ch1 = 0, ch2 = 1, ch3 = 2.
const PEAKS: [(Feature, usize, bool); 5] =
    [(Ex, 1, false), (Ey1f, 0, true), (Ey1r, 0, false), (Ey2f, 2, true), (Ey2r, 2, false)];

/// True tared peak of gauge `g`: gain·(max over the front/rear half − unloaded offset).
fn true_peak(tire: &IntelligentTire, op: &Op, g: usize, front: bool, axial: bool) -> f64 {
    let m = tire.model();
    let st = state(op, 0.0);
    let o = OperatingPoint::from_state(&st, 25.0, false);
    let p = m.params(g, &o);
    let n = 200_000;
    let mut best = f64::NEG_INFINITY;
    for k in 0..=n {
        let s = -0.13 + 0.26 * k as f64 / n as f64;
        if axial && (front != (s < 0.0)) {
            continue;
        }
        best = best.max(m.eval(g, &p, s));
    }
    let unl = m.offset(g, &OperatingPoint::unloaded(st.pressure, 25.0));
    let (gain, _, _, _) = tire.channel_constants(g);
    gain * (best - unl)
}

fn stats(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt())
}

fn bias(cfg: &SensorConfig, v_kmh: f64) -> Vec<(Feature, f64, f64, f64)> {
    let op = Op { v_kmh, alpha_deg: 4.0, ..Default::default() };
    let seconds = 25.0 * std::f64::consts::TAU * RE / (v_kmh / 3.6);
    let fs = run(cfg, "rig", &op, seconds, 11);
    let tire = IntelligentTire::new(cfg, TireGeometry::default(), "rig", false, 11);
    PEAKS
        .iter()
        .map(|&(f, g, front)| {
            let truth = true_peak(&tire, &op, g, front, f != Ex);
            let v: Vec<f64> = fs.iter().filter_map(|x| x.get(f)).collect();
            let (m, sd) = stats(&v);
            (f, truth, m - truth, sd)
        })
        .collect()
}

#[test]
fn peaks_recovered_at_20khz_and_biased_at_1khz() {
    let modern = SensorConfig::default();
    let seed = SensorConfig::preset("seed-daq").unwrap();
    let mut worst_1k: f64 = 0.0;
    for v in [10.0, 30.0, 50.0] {
        for (name, cfg) in [("20 kHz", &modern), ("1 kHz", &seed)] {
            for (f, truth, b, sd) in bias(cfg, v) {
                println!(
                    "{v:>4} km/h {name:>6} {:>8}: true {truth:7.1}  bias {b:+7.1} ± {sd:5.1} µε",
                    f.name()
                );
                if name == "20 kHz" {
                    // Within the noise: |bias| below 2σ of a 3 µε sample, scatter ~σ.
                    assert!(b.abs() < 6.0, "{f:?} at {v} km/h, 20 kHz: bias {b:.1}");
                    assert!(sd < 6.0, "{f:?} at {v} km/h, 20 kHz: sd {sd:.1}");
                } else if f != Ex {
                    worst_1k = worst_1k.min(b);
                }
            }
        }
    }
    // The seed DAQ under-reads the narrow edge peaks at speed.
    assert!(worst_1k < -40.0, "1 kHz bias only {worst_1k:.1} µε");
}
