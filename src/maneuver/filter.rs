//! Zero-phase ("phaseless") Butterworth low-pass, as FMVSS 126 S7.11 asks:
//! a 6th-order Butterworth run forward and backward is the "12-pole
//! phaseless" filter of the rule.

/// One biquad in transposed direct form II.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// Filters `x` in place, starting from the steady state for `x[0]`
    /// (unit DC gain), so a constant signal passes untouched.
    fn run(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let mut z2 = (b2 - a2) * x0;
        let mut z1 = (b1 - a1) * x0 + z2;
        for v in x.iter_mut() {
            let xi = *v;
            let y = b0 * xi + z1;
            z1 = b1 * xi - a1 * y + z2;
            z2 = b2 * xi - a2 * y;
            *v = y;
        }
    }
}

/// Butterworth low-pass of even `order` (cascade of biquads, bilinear
/// transform with pre-warping).
#[derive(Debug, Clone)]
pub struct Butterworth {
    sections: Vec<Biquad>,
}

impl Butterworth {
    /// `cutoff` and `fs` in Hz; `order` is rounded up to even, at least 2.
    /// Cutoff is kept below Nyquist.
    pub fn lowpass(order: usize, cutoff: f64, fs: f64) -> Self {
        let n = order.max(2).div_ceil(2) * 2;
        let fc = cutoff.clamp(1e-6 * fs, 0.49 * fs);
        let k = (std::f64::consts::PI * fc / fs).tan();
        let sections = (1..=n / 2)
            .map(|i| {
                let q = 1.0 / (2.0 * ((2 * i - 1) as f64 * std::f64::consts::PI / (2 * n) as f64).sin());
                let norm = 1.0 / (1.0 + k / q + k * k);
                let b0 = k * k * norm;
                Biquad {
                    b: [b0, 2.0 * b0, b0],
                    a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
                }
            })
            .collect();
        Butterworth { sections }
    }

    /// Causal filtering in place.
    pub fn filter(&self, x: &mut [f64]) {
        for s in &self.sections {
            s.run(x);
        }
    }

    /// Zero-phase forward-backward filtering, with odd reflection at both ends
    /// (as scipy's filtfilt) to keep the end transients out of the data.
    pub fn filtfilt(&self, x: &[f64], pad: usize) -> Vec<f64> {
        let n = x.len();
        if n < 2 {
            return x.to_vec();
        }
        let pad = pad.min(n - 1);
        let (first, last) = (x[0], x[n - 1]);
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|i| 2.0 * first - x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|i| 2.0 * last - x[n - 1 - i]));
        self.filter(&mut ext);
        ext.reverse();
        self.filter(&mut ext);
        ext.reverse();
        ext[pad..pad + n].to_vec()
    }
}

/// The S7.11 filter: 12-pole phaseless Butterworth at `cutoff` Hz for data
/// sampled every `dt` seconds.
pub fn phaseless(x: &[f64], cutoff: f64, dt: f64) -> Vec<f64> {
    let fs = 1.0 / dt;
    // Pad by ~3 periods of the cutoff so the reflected edge settles.
    let pad = (3.0 * fs / cutoff).ceil() as usize;
    Butterworth::lowpass(6, cutoff, fs).filtfilt(x, pad)
}
