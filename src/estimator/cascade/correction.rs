//! The span check's corrections of one car tire: a gain per feature, an
//! affine correction per reported block output, and the residual table the
//! reported Fz adds.

use crate::types::Feature;
use serde::{Deserialize, Serialize};

/// How one car tire's readings map onto the calibration tire's: one gain
/// per feature, then an affine correction of each reported quantity (what the
/// feature gains leave: a unit's gauges sit a little off, its load transfer
/// differs, and the blocks feel that in the differences between features).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitCorrection {
    pub unit: String,
    pub gain: [f64; Feature::COUNT],
    /// Per block, in evaluation order: the correction y = gain · ŷ + offset
    /// of its output where that is reported (none: identity).
    #[serde(default)]
    pub blocks: Vec<OutputCorrection>,
    /// The drift tracker's zero \[N]: on the rig (where nothing has drifted)
    /// in straight running, the unit's offsets' Fy minus its reported peaks'
    /// Fy. Without it the tracker pulls the offsets' Fy onto the peaks' Fy
    /// error, and α with it.
    #[serde(default)]
    pub drift_zero: f64,
}

/// z = gain · ŷ + offset, then plus the residual `table` read at z where
/// there is one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputCorrection {
    pub gain: f64,
    pub offset: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<ResidualTable>,
}

/// Load knots of a [`ResidualTable`].
pub const RESIDUAL_KNOTS: usize = 21;
/// Spin-rate knots of a [`ResidualTable`].
pub const RESIDUAL_SPEEDS: usize = 3;

/// What an affine correction leaves, over evenly spaced values of the
/// corrected quantity (`x0`, `x0 + dx`, …) at a few wheel spin rates
/// (`spin`, rising), linear in between and held flat beyond the ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResidualTable {
    pub x0: f64,
    pub dx: f64,
    /// Spin rates of the rows [rad/s].
    pub spin: [f64; RESIDUAL_SPEEDS],
    pub residual: [[f64; RESIDUAL_KNOTS]; RESIDUAL_SPEEDS],
}

impl ResidualTable {
    /// The residual at corrected value `x` and spin rate `spin` [rad/s]; an
    /// unknown spin rate (NaN) reads the mean of the rows.
    pub fn at(&self, x: f64, spin: f64) -> f64 {
        let last = (RESIDUAL_KNOTS - 1) as f64;
        let u = ((x - self.x0) / self.dx).clamp(0.0, last);
        if !u.is_finite() {
            return 0.0;
        }
        let i = (u as usize).min(RESIDUAL_KNOTS - 2);
        let w = u - i as f64;
        let row = |r: &[f64; RESIDUAL_KNOTS]| r[i] + w * (r[i + 1] - r[i]);
        if !spin.is_finite() {
            return self.residual.iter().map(row).sum::<f64>() / RESIDUAL_SPEEDS as f64;
        }
        let j = self.spin[1..RESIDUAL_SPEEDS - 1].iter().take_while(|&&k| k <= spin).count();
        let (k0, k1) = (self.spin[j], self.spin[j + 1]);
        let v = if k1 > k0 { ((spin - k0) / (k1 - k0)).clamp(0.0, 1.0) } else { 0.0 };
        let (a, b) = (row(&self.residual[j]), row(&self.residual[j + 1]));
        a + v * (b - a)
    }
}

impl OutputCorrection {
    pub const IDENTITY: OutputCorrection = OutputCorrection { gain: 1.0, offset: 0.0, table: None };
    /// The correction of `y` at wheel spin rate `spin` [rad/s] (NaN: unknown).
    pub fn apply(&self, y: f64, spin: f64) -> f64 {
        let z = self.gain * y + self.offset;
        match &self.table {
            Some(t) => z + t.at(z, spin),
            None => z,
        }
    }

    /// Block `k`'s output `y` corrected by `corrections[k]` (identity where
    /// there is none).
    pub(crate) fn of_block(corrections: &[OutputCorrection], k: usize, y: f64, spin: f64) -> f64 {
        corrections.get(k).map_or(y, |c| c.apply(y, spin))
    }
}

impl UnitCorrection {
    pub fn identity(unit: &str) -> Self {
        Self { unit: unit.into(), gain: [1.0; Feature::COUNT], blocks: Vec::new(), drift_zero: 0.0 }
    }
    pub fn apply(&self, f: Feature, value: f64) -> f64 {
        self.gain[f.index()] * value
    }
    /// The features with the gains applied.
    pub fn features(&self, features: &[f64; Feature::COUNT]) -> [f64; Feature::COUNT] {
        std::array::from_fn(|i| self.apply(Feature::ALL[i], features[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_residual_table_interpolates_and_holds_its_ends() {
        let mut residual = [[0.0; RESIDUAL_KNOTS]; RESIDUAL_SPEEDS];
        residual[0][0] = 2.0;
        residual[0][1] = 4.0;
        residual[0][RESIDUAL_KNOTS - 1] = -1.0;
        residual[1][0] = 6.0;
        residual[2][0] = 12.0;
        let t = ResidualTable { x0: 400.0, dx: 100.0, spin: [30.0, 60.0, 90.0], residual };
        assert_eq!(t.at(450.0, 30.0), 3.0, "linear between load knots");
        assert_eq!(t.at(100.0, 30.0), 2.0, "flat below the first load knot");
        assert_eq!(t.at(1e6, 0.0), -1.0, "flat above the last load knot and below the first spin rate");
        assert_eq!(t.at(400.0, 45.0), 4.0, "linear between spin rates");
        assert_eq!(t.at(400.0, 75.0), 9.0, "in the upper interval too");
        assert_eq!(t.at(400.0, 1e3), 12.0, "flat above the last spin rate");
        assert_eq!(t.at(400.0, f64::NAN), 20.0 / 3.0, "an unknown spin rate reads the rows' mean");
        assert_eq!(t.at(f64::NAN, 30.0), 0.0, "nothing for a missing value");
        let c = OutputCorrection { gain: 2.0, offset: -400.0, table: Some(t) };
        assert_eq!(c.apply(425.0, 30.0), 450.0 + 3.0, "read at the affine-corrected value");
    }
}
