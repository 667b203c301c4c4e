//! The rig's feature trends and the seed's validation route (`--protocol
//! seed`, seed §2 and the orange path of its Figure 5): each strain feature
//! as a least-squares polynomial surface of the working conditions, fitted to
//! the calibration rig's rows, and a feature source that turns a tire-state
//! history into one noise-free [`Features`] per revolution through them.
//!
//! The trends come from the rig (calibration data) only: `itire calibrate`
//! fits them from the rows it learns from and writes them beside the
//! estimator (`trends.json` in each axle's folder). The variables are what the
//! strain model reads of the tire state: Fz, the lateral force in the tire's
//! own frame, Fx and the rolling speed (not α: the gauges feel forces, not
//! slip; the estimator reads α from F̂y/F̂z as it does in the loop).

use crate::error::{Error, InputError, Result, write_atomic};
use crate::fit::{self, PolyFit};
use crate::rig::RigRow;
use crate::types::{Feature, Features, Quality, TireState, Wheel};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file beside an axle's estimator blocks.
pub const TRENDS_FILE: &str = "trends.json";
pub const TRENDS_FORMAT: &str = "itire-trends-1";
/// The variables of every surface, in order: Fz \[N], lateral force in the
/// tire frame (ISO-W Fy of an unmirrored tire) \[N], Fx \[N], speed \[km/h].
pub const VARIABLES: [&str; 4] = ["fz", "fy", "fx", "speed_kmh"];
/// Total degree of the surfaces. On the front tire's 4590 vehicle-DOE rows
/// (modern preset) the peaks' rms residual is 9.7 / 5.1 / 3.3 / 2.5 µε at
/// orders 3 / 4 / 5 / 6 (the offsets' 0.35 µε, their noise, at every order).
pub const ORDER: usize = 5;

/// One fitted surface per feature, in [`Feature::ALL`] order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureTrends {
    pub format: String,
    /// Rig rows the surfaces were fitted to.
    pub rows: usize,
    /// RMS residual of each surface over those rows \[µε].
    pub rms_residual: Vec<f64>,
    /// Per feature: the surface fitted to the rows with a lateral force ≥ 0
    /// in the tire frame, and the one of the rows ≤ 0. The gauges feel the
    /// lateral load transfer on one side only (the loaded shoulder), which
    /// puts a kink at Fy = 0 that one polynomial smears over tens of µε.
    pub lateral_positive: Vec<PolyFit>,
    pub lateral_negative: Vec<PolyFit>,
}

impl FeatureTrends {
    /// Fits every feature's surfaces to the rig rows that read every feature.
    pub fn fit(rows: &[RigRow]) -> Result<FeatureTrends> {
        let rows: Vec<&RigRow> = rows.iter().filter(|r| r.has_every_feature()).collect();
        let side = |positive: bool| -> Result<Vec<PolyFit>> {
            let rows: Vec<&&RigRow> =
                rows.iter().filter(|r| if positive { r.fy >= 0.0 } else { r.fy <= 0.0 }).collect();
            let column = |f: &dyn Fn(&RigRow) -> f64| rows.iter().map(|r| f(r)).collect::<Vec<f64>>();
            let vars = [
                column(&|r| r.condition.fz),
                column(&|r| r.fy),
                column(&|r| r.fx),
                column(&|r| r.condition.speed_kmh),
            ];
            let xs: Vec<&[f64]> = vars.iter().map(Vec::as_slice).collect();
            Feature::ALL
                .iter()
                .map(|f| {
                    let y = column(&|r| r.features[f.index()]);
                    fit::fit_n(&VARIABLES, &xs, &y, ORDER).ok_or_else(|| {
                        Error::Other(format!(
                            "too few rig rows ({}) to fit the trend of {} in {} variables",
                            rows.len(),
                            f.name(),
                            VARIABLES.len()
                        ))
                    })
                })
                .collect()
        };
        let mut t = FeatureTrends {
            format: TRENDS_FORMAT.into(),
            rows: rows.len(),
            rms_residual: Vec::new(),
            lateral_positive: side(true)?,
            lateral_negative: side(false)?,
        };
        t.rms_residual = Feature::ALL
            .iter()
            .map(|f| {
                let sq: f64 = rows
                    .iter()
                    .map(|r| {
                        let c = &r.condition;
                        (t.features_at(c.fz, r.fy, r.fx, c.speed_kmh)[f.index()] - r.features[f.index()])
                            .powi(2)
                    })
                    .sum();
                (sq / rows.len() as f64).sqrt()
            })
            .collect();
        Ok(t)
    }

    /// One line: rows, order and each feature's rms residual.
    pub fn summary(&self) -> String {
        let res: Vec<String> = Feature::ALL
            .iter()
            .zip(&self.rms_residual)
            .map(|(f, r)| format!("{} {r:.2}", f.name()))
            .collect();
        format!(
            "order-{ORDER} surfaces in {} over {} rig rows, rms residual µε: {}",
            VARIABLES.join(", "),
            self.rows,
            res.join(", ")
        )
    }

    /// The eight features \[µε] of the calibration tire at a working condition
    /// (`fy` in the tire's own frame).
    pub fn features_at(&self, fz: f64, fy: f64, fx: f64, speed_kmh: f64) -> [f64; Feature::COUNT] {
        let x = [fz, fy, fx, speed_kmh];
        let side = if fy >= 0.0 { &self.lateral_positive } else { &self.lateral_negative };
        std::array::from_fn(|i| side[i].eval(&x))
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).map_err(|e| Error::Other(e.to_string()))?;
        write_atomic(&dir.join(TRENDS_FILE), json.as_bytes())?;
        Ok(())
    }

    /// Reads `dir/trends.json`; the error names the file, line and field.
    pub fn load(dir: &Path) -> Result<FeatureTrends> {
        let path = dir.join(TRENDS_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            InputError::new(
                &path,
                format!(
                    "cannot read the rig's feature trends ({e}); `itire calibrate` writes them, \
                     `itire calibrate --trends-only --in-place` adds them to the vehicle's estimator"
                ),
            )
        })?;
        let t: FeatureTrends = serde_json::from_str(&text)
            .map_err(|e| InputError::new(&path, format!("not a trends file: {e}")).at_line(e.line()))?;
        let bad = |field: &str, m: String| Error::Input(InputError::new(&path, m).field(field));
        if t.format != TRENDS_FORMAT {
            return Err(bad("format", format!("expected `{TRENDS_FORMAT}`, found `{}`", t.format)));
        }
        for (name, side) in
            [("lateral_positive", &t.lateral_positive), ("lateral_negative", &t.lateral_negative)]
        {
            if side.len() != Feature::COUNT {
                return Err(bad(name, format!("expected {} surfaces, found {}", Feature::COUNT, side.len())));
            }
            for (f, s) in Feature::ALL.iter().zip(side) {
                let field = format!("{name}[{}] ({})", f.index(), f.name());
                if s.variables != VARIABLES {
                    return Err(bad(
                        &field,
                        format!("expected the variables {VARIABLES:?}, found {:?}", s.variables),
                    ));
                }
                let terms = fit::monomials_n(s.order, VARIABLES.len()).len();
                if s.coefficients.len() != terms
                    || s.centre.len() != VARIABLES.len()
                    || s.scale.len() != VARIABLES.len()
                {
                    return Err(bad(
                        &field,
                        format!(
                            "expected {terms} coefficients and {} centres and scales for order {}",
                            VARIABLES.len(),
                            s.order
                        ),
                    ));
                }
                let finite = s.coefficients.iter().chain(&s.centre).all(|v| v.is_finite());
                if !finite || s.scale.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                    return Err(bad(
                        &field,
                        "every coefficient and centre must be finite, every scale > 0".into(),
                    ));
                }
            }
        }
        Ok(t)
    }
}

/// The seed protocol's feature source of one wheel: one [`Features`] per
/// revolution, at the instant the first gauge station crosses the patch
/// centre (where the sensor chain dates its εx), all eight features at that
/// instant from the rig's trends at the tire state there (linear between
/// the steps). No noise, no drift, no DAQ, no extraction lag.
#[derive(Debug, Clone)]
pub struct TrendSensor {
    trends: std::sync::Arc<FeatureTrends>,
    wheel: Wheel,
    mirrored: bool,
    /// Spin angle [rad] at which the station is at the patch centre (mod 2π).
    phase: f64,
}

impl TrendSensor {
    /// `patch_phase`: the encoder angle of the patch centre for a 0° station,
    /// `station_angle` the first station's mounting angle \[rad] (both as the
    /// sensor config gives them).
    pub fn new(
        trends: std::sync::Arc<FeatureTrends>,
        wheel: Wheel,
        patch_phase: f64,
        station_angle: f64,
    ) -> Self {
        TrendSensor { trends, wheel, mirrored: !wheel.is_left(), phase: patch_phase - station_angle }
    }

    /// Appends the passages whose patch-centre instant lies in (before.t, after.t].
    pub fn advance(&self, before: &TireState, after: &TireState, out: &mut Vec<Features>) {
        use std::f64::consts::TAU;
        let turns = |psi: f64| ((psi - self.phase) / TAU).floor();
        let (k0, k1) = (turns(before.spin_angle), turns(after.spin_angle));
        if !(k0.is_finite() && k1.is_finite()) || k1 == k0 {
            return;
        }
        // Rolling forward the crossings are k0+1 … k1; backward k1+1 … k0.
        let (lo, hi) = if k1 > k0 { (k0 + 1.0, k1) } else { (k1 + 1.0, k0) };
        let mut k = lo;
        while k <= hi {
            let psi = self.phase + k * TAU;
            let w = (psi - before.spin_angle) / (after.spin_angle - before.spin_angle);
            let t = before.t + w.clamp(0.0, 1.0) * (after.t - before.t);
            let s = TireState::lerp(before, after, t);
            // The rig tire is unmirrored: a right-side tire's own lateral force is −Fy.
            let fy = if self.mirrored { -s.fy } else { s.fy };
            let values = self.trends.features_at(s.fz, fy, s.fx, s.vx.abs() * 3.6);
            out.push(Features {
                t,
                t_offset: t,
                t_front: t,
                t_rear: t,
                wheel: self.wheel,
                station: 0,
                values,
                quality: Quality::OK,
            });
            k += 1.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Trends whose every feature is the constant `k` of its index.
    fn constant_trends() -> FeatureTrends {
        let surface = |k: f64| PolyFit {
            variables: VARIABLES.iter().map(|v| v.to_string()).collect(),
            order: 0,
            coefficients: vec![k],
            centre: vec![0.0; 4],
            scale: vec![1.0; 4],
            r2: 1.0,
            n: 1,
        };
        let side: Vec<PolyFit> = (0..Feature::COUNT).map(|i| surface(i as f64)).collect();
        FeatureTrends {
            format: TRENDS_FORMAT.into(),
            rows: 1,
            rms_residual: vec![0.0; Feature::COUNT],
            lateral_positive: side.clone(),
            lateral_negative: side,
        }
    }

    #[test]
    fn one_passage_per_revolution_at_the_patch_centre() {
        let omega = 20.0;
        let phase = 1.0;
        let sensor = TrendSensor::new(std::sync::Arc::new(constant_trends()), Wheel::R1, phase + 0.5, 0.5);
        let state =
            |t: f64| TireState { t, omega, spin_angle: omega * t, fz: 1000.0, vx: 5.0, ..Default::default() };
        let mut out = Vec::new();
        let dt = 1e-3;
        for k in 0..2000 {
            sensor.advance(&state(k as f64 * dt), &state((k + 1) as f64 * dt), &mut out);
        }
        // Two seconds at 20 rad/s: the station crosses at 1 + 2πk ≤ 40 rad, k = 0..=6.
        assert_eq!(out.len(), 7);
        for (k, f) in out.iter().enumerate() {
            let expected = (phase + k as f64 * std::f64::consts::TAU) / omega;
            assert!((f.t - expected).abs() < 1e-12, "{} vs {expected}", f.t);
            assert_eq!((f.t_offset, f.t_front, f.t_rear), (f.t, f.t, f.t));
            assert_eq!(f.wheel, Wheel::R1);
            assert_eq!(f.values, std::array::from_fn(|i| i as f64));
        }
    }

    #[test]
    fn a_fit_reproduces_a_polynomial_of_four_variables() {
        let mut xs = vec![Vec::new(); 4];
        let mut y = Vec::new();
        for i in 0..600 {
            let v =
                [(i % 7) as f64 * 300.0, ((i / 7) % 9) as f64 - 4.0, (i % 5) as f64 * 10.0, (i % 11) as f64];
            for (x, v) in xs.iter_mut().zip(v) {
                x.push(v);
            }
            y.push(1.0 + 0.002 * v[0] * v[1] - 0.3 * v[2] * v[3] * v[1] + 1e-7 * v[0] * v[0] * v[0]);
        }
        let slices: Vec<&[f64]> = xs.iter().map(Vec::as_slice).collect();
        let f = fit::fit_n(&VARIABLES, &slices, &y, 3).unwrap();
        assert!((f.r2 - 1.0).abs() < 1e-10, "{}", f.r2);
        let at: [f64; 4] = [1234.0, 0.5, 17.0, 3.3];
        let truth = 1.0 + 0.002 * at[0] * at[1] - 0.3 * at[2] * at[3] * at[1] + 1e-7 * at[0].powi(3);
        assert!((f.eval(&at) - truth).abs() < 1e-6 * truth.abs().max(1.0), "{} vs {truth}", f.eval(&at));
    }
}
