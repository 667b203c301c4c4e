//! Scoring: the normalized error of the seed's Eq. 1–3,
//! E = ε/σ with ε² = ∫(y − ŷ)² dt and σ² = ∫(y − μ)² dt, where y is the
//! truth, ŷ the estimate and μ the mean of the truth over the period.
//!
//! Samples are equally weighted: the 1 kHz truth has a constant dt, and the
//! pairs at the estimates' instants are scored as a sequence, as a data
//! logger would.
//! Accumulators merge, so the three maneuvers of one speed combine into one
//! cell as in the seed's Table 1.

use serde::{Deserialize, Serialize};

/// Running sums for one (truth, estimate) series. Welford's update keeps σ²
/// accurate when μ is large against the spread (Fz!).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorAccumulator {
    pub n: u64,
    mean: f64,
    m2: f64,
    sum_sq_err: f64,
}

impl ErrorAccumulator {
    pub fn push(&mut self, truth: f64, estimate: f64) {
        if !(truth.is_finite() && estimate.is_finite()) {
            return;
        }
        self.n += 1;
        let d = truth - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (truth - self.mean);
        let e = truth - estimate;
        self.sum_sq_err += e * e;
    }

    /// Chan et al.'s pairwise merge.
    pub fn merge(&mut self, other: &ErrorAccumulator) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = *other;
            return;
        }
        let n = self.n + other.n;
        let d = other.mean - self.mean;
        self.m2 += other.m2 + d * d * (self.n as f64) * (other.n as f64) / n as f64;
        self.mean += d * other.n as f64 / n as f64;
        self.n = n;
        self.sum_sq_err += other.sum_sq_err;
    }

    /// The normalized error E = ε/σ (NaN when there is no sample or no spread).
    pub fn normalized_error(&self) -> f64 {
        if self.n == 0 || self.m2 <= 0.0 {
            return f64::NAN;
        }
        (self.sum_sq_err / self.m2).sqrt()
    }

    /// Root-mean-square error, in the quantity's unit.
    pub fn rmse(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { (self.sum_sq_err / self.n as f64).sqrt() }
    }

    /// Standard deviation of the truth.
    pub fn std(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { (self.m2 / self.n as f64).sqrt() }
    }

    pub fn mean(&self) -> f64 {
        self.mean
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_estimate_scores_zero_and_mean_scores_one() {
        let mut perfect = ErrorAccumulator::default();
        let mut mean_only = ErrorAccumulator::default();
        let ys: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.01).sin() * 3.0 + 10.0).collect();
        let mu = ys.iter().sum::<f64>() / ys.len() as f64;
        for &y in &ys {
            perfect.push(y, y);
            mean_only.push(y, mu);
        }
        assert_eq!(perfect.normalized_error(), 0.0);
        assert!((mean_only.normalized_error() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn merge_equals_one_pass() {
        let mut all = ErrorAccumulator::default();
        let mut a = ErrorAccumulator::default();
        let mut b = ErrorAccumulator::default();
        for i in 0..500 {
            let y = 1000.0 + (i as f64 * 0.37).cos() * 50.0;
            let e = y + (i as f64 * 1.3).sin() * 4.0;
            all.push(y, e);
            if i < 200 { a.push(y, e) } else { b.push(y, e) }
        }
        a.merge(&b);
        assert!((a.normalized_error() - all.normalized_error()).abs() < 1e-12);
        assert_eq!(a.n, all.n);
    }
}
