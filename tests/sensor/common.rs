//! Shared helpers of the sensor tests.
#![allow(dead_code)]

use itire::sensor::{IntelligentTire, SensorConfig, TireGeometry};
use itire::{Feature, Features, TireState};

/// Stand-in tire: Fy = −μFz·sin(1.3·atan(10α)), Fx = μFz·sin(1.65·atan(12κ)).
pub const MU: f64 = 1.6;
pub const RE: f64 = 0.245;

pub fn fy_of(fz: f64, alpha: f64) -> f64 {
    -MU * fz * (1.3 * (10.0 * alpha).atan()).sin()
}
pub fn fx_of(fz: f64, kappa: f64) -> f64 {
    MU * fz * (1.65 * (12.0 * kappa).atan()).sin()
}

#[derive(Debug, Clone, Copy)]
pub struct Op {
    pub fz: f64,
    pub alpha_deg: f64,
    pub v_kmh: f64,
    pub p_bar: f64,
    pub kappa: f64,
}

impl Default for Op {
    fn default() -> Self {
        Op { fz: 750.0, alpha_deg: 0.0, v_kmh: 30.0, p_bar: 1.2, kappa: 0.0 }
    }
}

pub fn state(op: &Op, t: f64) -> TireState {
    let v = op.v_kmh / 3.6;
    let omega = v / RE;
    let alpha = op.alpha_deg.to_radians();
    TireState {
        t,
        fz: op.fz,
        fx: fx_of(op.fz, op.kappa),
        fy: fy_of(op.fz, alpha),
        alpha,
        kappa: op.kappa,
        vx: v,
        omega,
        spin_angle: omega * t,
        re: RE,
        pressure: op.p_bar * 1e5,
        mu_x: MU,
        mu_y: MU,
        ..Default::default()
    }
}

/// Runs `seconds` of a steady operating point in 1 ms steps; all passages.
pub fn run(cfg: &SensorConfig, unit: &str, op: &Op, seconds: f64, seed: u64) -> Vec<Features> {
    let mut tire = IntelligentTire::new(cfg, TireGeometry::default(), unit, false, seed);
    let mut out = Vec::new();
    let steps = (seconds / 1e-3).round() as usize;
    let mut prev = state(op, 0.0);
    for k in 1..=steps {
        let next = state(op, k as f64 * 1e-3);
        tire.advance(&prev, &next, 25.0, &mut out);
        prev = next;
    }
    out
}

/// Mean of a feature over the passages that give it (NaN if none).
pub fn mean(fs: &[Features], f: Feature) -> f64 {
    let v: Vec<f64> = fs.iter().filter_map(|x| x.get(f)).collect();
    if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
}

/// Mean of all eight features over ~`revs` revolutions.
pub fn features_at(cfg: &SensorConfig, op: &Op, revs: f64) -> [f64; 8] {
    let v = op.v_kmh / 3.6;
    let seconds = revs * std::f64::consts::TAU * RE / v;
    let fs = run(cfg, "rig", op, seconds, 7);
    let mut m = [0.0; 8];
    for f in Feature::ALL {
        m[f.index()] = mean(&fs, f);
    }
    m
}

/// Linear least squares y = a + b x: (a, b, R²).
pub fn linfit(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let syy: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
    let b = sxy / sxx;
    (my - b * mx, b, sxy * sxy / (sxx * syy))
}

/// Bit-identical feature streams (NaN-aware).
pub fn same_bits(a: &[Features], b: &[Features]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.t.to_bits() == y.t.to_bits()
                && x.station == y.station
                && x.wheel == y.wheel
                && x.quality == y.quality
                && x.values.iter().zip(&y.values).all(|(p, q)| p.to_bits() == q.to_bits())
        })
}
