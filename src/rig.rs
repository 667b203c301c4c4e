//! The virtual indoor tire rig: steady-state runs of one instrumented tire on
//! a drum, like the seed's Birmingham rig. For each condition it rolls the
//! tire for a few revolutions, averages the features per revolution (as the
//! seed averages its peaks) and writes one CSV row with the conditions, the
//! Magic Formula forces and the mean features. The drum is large enough
//! (2.44 m in the seed) for its curvature to be ignored.

use crate::error::{Error, Result, write_atomic};
use crate::sensor::{IntelligentTire, SensorConfig, TireGeometry, VariationConfig};
use crate::tire::{MagicFormula, MfOptions, SlipInput, TireParams};
use crate::types::{Feature, Features, TireState};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One steady-state operating point of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RigCondition {
    pub pressure_bar: f64,
    pub fz: f64,
    pub speed_kmh: f64,
    pub alpha_deg: f64,
    pub kappa: f64,
    pub gamma_deg: f64,
    /// Road friction scale of the rig's surface on the tire file's friction
    /// (LMUX, LMUY), as the car's `[road] friction_scale` scales the car's:
    /// 1 is the surface the `.tir` was fitted on.
    pub friction: f64,
}

/// A design of experiment: the full factorial of these levels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Doe {
    pub name: String,
    pub pressure_bar: Vec<f64>,
    pub fz: Vec<f64>,
    pub speed_kmh: Vec<f64>,
    pub alpha_deg: Vec<f64>,
    pub kappa: Vec<f64>,
    pub gamma_deg: Vec<f64>,
    /// Surfaces of the rig (road friction scales, see [`RigCondition::friction`]);
    /// left out of the JSON when the rig ran on the reference surface only.
    #[serde(skip_serializing_if = "reference_surface_only")]
    pub friction: Vec<f64>,
    /// Further factorials run after this one (coarser ones on other
    /// surfaces, say): their conditions follow this one's.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub also: Vec<Doe>,
}

/// The friction levels are the reference surface alone (`[1.0]`).
fn reference_surface_only(levels: &[f64]) -> bool {
    levels == [REFERENCE_SURFACE]
}

/// Road friction scale of the surface the tire file was fitted on.
pub const REFERENCE_SURFACE: f64 = 1.0;

/// The wetter surfaces of the vehicle DOE (road friction scales): a
/// flat-track rig can change its belt's surface (docs/estimator.md).
pub const WET_SURFACES: [f64; 2] = [0.7, 0.4];

impl Doe {
    /// The seed's DOE: 0.8–1.4 bar by 0.2, 250–1000 N by 250, 10–50 km/h by
    /// 10, 0–10° by 2, camber 0 (480 conditions).
    pub fn seed() -> Doe {
        Doe {
            name: "seed".into(),
            pressure_bar: vec![0.8, 1.0, 1.2, 1.4],
            fz: vec![250.0, 500.0, 750.0, 1000.0],
            speed_kmh: vec![10.0, 20.0, 30.0, 40.0, 50.0],
            alpha_deg: vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0],
            kappa: vec![0.0],
            gamma_deg: vec![0.0],
            friction: vec![REFERENCE_SURFACE],
            also: Vec::new(),
        }
    }

    /// What the car needs: both slip signs, slip ratio for Fx, loads and
    /// speeds up to the car's envelope, at the car's inflation pressure, on
    /// the reference surface. What `itire calibrate` learns from.
    pub fn vehicle(pressure_bar: f64) -> Doe {
        // The envelope of the built-in car in DLC / LC / SWD at 30-80 km/h
        // (measured: |α| ≤ 4.5°, |κ| ≤ 0.003, |Fx| ≤ 200 N, Fz 0.4-2.5 kN),
        // with margin; slip levels are denser near zero, where the car runs.
        // Wider (130 km/h, 3 kN, past the force peak) and wetter grids
        // measured worse in the car (docs/estimator.md): see `vehicle_surfaces`.
        Doe {
            name: "vehicle".into(),
            pressure_bar: vec![pressure_bar],
            fz: vec![300.0, 600.0, 900.0, 1200.0, 1500.0, 1800.0, 2100.0, 2400.0, 2700.0],
            speed_kmh: vec![20.0, 35.0, 50.0, 65.0, 80.0, 95.0],
            alpha_deg: vec![
                -5.0, -3.5, -2.5, -1.75, -1.25, -0.85, -0.5, -0.25, 0.0, 0.25, 0.5, 0.85, 1.25, 1.75, 2.5,
                3.5, 5.0,
            ],
            kappa: vec![-0.004, -0.002, 0.0, 0.002, 0.004],
            gamma_deg: vec![0.0],
            friction: vec![REFERENCE_SURFACE],
            also: Vec::new(),
        }
    }

    /// The whole envelope the car meets on roads of friction 0.4-1 at up to
    /// 120 km/h (measured, docs/estimator.md: |α| ≤ 11° where the car stays
    /// on its wheels, past the dry force peak at ≈ 8°; |κ| ≤ 0.006; Fz
    /// 0.35-2.8 kN), with margin: the dry grid out to 130 km/h, 3 kN and
    /// ±10°, and a coarser one on two wetter surfaces ([`WET_SURFACES`]; a
    /// flat-track rig can change its belt's surface). `itire rig --preset
    /// vehicle-surfaces` records it; `itire calibrate --rig` learns from it.
    pub fn vehicle_surfaces(pressure_bar: f64) -> Doe {
        let alpha_deg = vec![
            -10.0, -7.5, -5.0, -3.5, -2.5, -1.75, -1.25, -0.85, -0.5, -0.25, 0.0, 0.25, 0.5, 0.85, 1.25,
            1.75, 2.5, 3.5, 5.0, 7.5, 10.0,
        ];
        let wet = Doe {
            name: "vehicle-wet".into(),
            pressure_bar: vec![pressure_bar],
            fz: vec![400.0, 1000.0, 1600.0, 2200.0, 2800.0],
            speed_kmh: vec![20.0, 50.0, 80.0, 130.0],
            alpha_deg: alpha_deg.clone(),
            kappa: vec![-0.004, 0.0, 0.004],
            gamma_deg: vec![0.0],
            friction: WET_SURFACES.to_vec(),
            also: Vec::new(),
        };
        Doe {
            name: "vehicle-surfaces".into(),
            fz: vec![300.0, 600.0, 900.0, 1200.0, 1500.0, 1800.0, 2100.0, 2400.0, 2700.0, 3000.0],
            speed_kmh: vec![20.0, 35.0, 50.0, 65.0, 80.0, 95.0, 110.0, 130.0],
            alpha_deg,
            also: vec![wet],
            ..Doe::vehicle(pressure_bar)
        }
    }

    /// The mid-points between consecutive levels of every factor (a factor
    /// with one level keeps it): conditions no learning run visits, to see how
    /// an estimator does between the levels it learned from.
    pub fn midpoints(&self) -> Doe {
        let mid = |v: &Vec<f64>| -> Vec<f64> {
            if v.len() < 2 { v.clone() } else { v.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect() }
        };
        Doe {
            name: format!("{}-midpoints", self.name),
            pressure_bar: mid(&self.pressure_bar),
            fz: mid(&self.fz),
            speed_kmh: mid(&self.speed_kmh),
            alpha_deg: mid(&self.alpha_deg),
            kappa: mid(&self.kappa),
            gamma_deg: mid(&self.gamma_deg),
            friction: mid(&self.friction),
            also: self.also.iter().map(Doe::midpoints).collect(),
        }
    }

    /// Every condition, surface by surface (the first surface's conditions
    /// keep their indices, and so their noise streams, whatever follows).
    pub fn conditions(&self) -> Vec<RigCondition> {
        let mut out = Vec::new();
        for &friction in &self.friction {
            self.push_conditions(friction, &mut out);
        }
        for part in &self.also {
            out.extend(part.conditions());
        }
        out
    }

    fn push_conditions(&self, friction: f64, out: &mut Vec<RigCondition>) {
        for &pressure_bar in &self.pressure_bar {
            for &fz in &self.fz {
                for &speed_kmh in &self.speed_kmh {
                    for &alpha_deg in &self.alpha_deg {
                        for &kappa in &self.kappa {
                            for &gamma_deg in &self.gamma_deg {
                                out.push(RigCondition {
                                    pressure_bar,
                                    fz,
                                    speed_kmh,
                                    alpha_deg,
                                    kappa,
                                    gamma_deg,
                                    friction,
                                });
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The outcome of one condition: forces from the MF and features averaged
/// over the revolutions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RigRow {
    pub condition: RigCondition,
    pub fx: f64,
    pub fy: f64,
    pub mz: f64,
    /// Spin rate of the wheel [rad/s], what an estimator measures from its
    /// passages (NaN for rows read from a CSV file, which does not keep it).
    pub spin: f64,
    /// Mean of each feature over the passages (µε).
    pub features: [f64; Feature::COUNT],
    /// Standard deviation of each feature over the passages (µε).
    pub feature_std: [f64; Feature::COUNT],
    pub passages: usize,
}

impl RigRow {
    /// Every feature was read at this condition (none is NaN).
    pub fn has_every_feature(&self) -> bool {
        self.features.iter().all(|v| v.is_finite())
    }
}

/// Rig settings.
#[derive(Debug, Clone)]
pub struct RigSettings {
    /// Revolutions measured per condition after one settling revolution.
    pub revolutions: usize,
    /// Integration step of the drum \[s] (the sensor samples at its own rate).
    pub step: f64,
    pub temperature_c: f64,
    pub seed: u64,
    /// Sensor unit label: "rig" for the calibration tire, or a wheel name to
    /// check one of the car's tires on the rig.
    pub unit: String,
}

impl Default for RigSettings {
    fn default() -> Self {
        Self { revolutions: 6, step: 1e-3, temperature_c: 25.0, seed: 1, unit: "rig".into() }
    }
}

/// Runs one condition.
pub fn run_condition(
    tire: &MagicFormula,
    sensor: &SensorConfig,
    settings: &RigSettings,
    cond: &RigCondition,
    index: usize,
) -> RigRow {
    let p = cond.pressure_bar * 1e5;
    let v = cond.speed_kmh / 3.6;
    let alpha = cond.alpha_deg.to_radians();
    let gamma = cond.gamma_deg.to_radians();
    let omega_guess = v / tire.params.unloaded_radius;
    let re = tire.effective_rolling_radius(cond.fz, omega_guess, p);
    // κ = (Ω·Re − Vx)/Vx
    let omega = v * (1.0 + cond.kappa) / re;
    let input = SlipInput { fz: cond.fz, kappa: cond.kappa, alpha, gamma, vx: v, pressure: p, omega };
    let mut on_surface = tire.clone();
    on_surface.params.scale_friction(cond.friction);
    let out = on_surface.eval(&input, false);
    let geometry = TireGeometry::from_tire(&tire.params);
    let seed = settings.seed.wrapping_add(index as u64);
    let mut itire = IntelligentTire::new(sensor, geometry, &settings.unit, false, seed);
    let rev_time = std::f64::consts::TAU / omega.abs().max(1e-3);
    let total = rev_time * (settings.revolutions as f64 + 1.0);
    let steps = (total / settings.step).ceil() as usize;
    let state_at = |t: f64| TireState {
        t,
        fz: cond.fz,
        fx: out.fx,
        fy: out.fy,
        mz: out.mz,
        my: out.my,
        alpha,
        kappa: cond.kappa,
        gamma,
        vx: v,
        vy: v * alpha.tan(),
        omega,
        spin_angle: omega * t,
        steer: 0.0,
        re,
        pressure: p,
        mu_x: out.mu_x,
        mu_y: out.mu_y,
    };
    let mut passages: Vec<Features> = Vec::new();
    let mut prev = state_at(0.0);
    for k in 1..=steps {
        let next = state_at(k as f64 * settings.step);
        itire.advance(&prev, &next, settings.temperature_c, &mut passages);
        prev = next;
    }
    let settle = rev_time;
    let mut sum = [0.0; Feature::COUNT];
    let mut sum2 = [0.0; Feature::COUNT];
    let mut n = [0usize; Feature::COUNT];
    let mut count = 0;
    for f in passages.iter().filter(|f| f.t > settle && f.quality.is_fault_free()) {
        count += 1;
        for feat in Feature::ALL {
            if let Some(x) = f.get(feat) {
                sum[feat.index()] += x;
                sum2[feat.index()] += x * x;
                n[feat.index()] += 1;
            }
        }
    }
    let mut features = [f64::NAN; Feature::COUNT];
    let mut feature_std = [f64::NAN; Feature::COUNT];
    for i in 0..Feature::COUNT {
        if n[i] > 0 {
            let m = sum[i] / n[i] as f64;
            features[i] = m;
            feature_std[i] = (sum2[i] / n[i] as f64 - m * m).max(0.0).sqrt();
        }
    }
    RigRow {
        condition: *cond,
        fx: out.fx,
        fy: out.fy,
        mz: out.mz,
        spin: omega,
        features,
        feature_std,
        passages: count,
    }
}

/// The tire that carries sensor unit `unit` on the rig. The calibration tire
/// (`rig`) is another sample of the car's tire type: its slip stiffnesses and
/// friction scatter around the file's by the variation config, drawn from
/// `Rng::derive(variation.seed, "tire:rig")`. A car tire (`L1`, …) is the
/// car's own, as the vehicle runs it.
pub fn tire_sample(params: &TireParams, variation: &VariationConfig, unit: &str) -> TireParams {
    let mut p = params.clone();
    if let Some([lkx, lky, lmux, lmuy]) = tire_sample_scaling(variation, unit) {
        p.scale_sample(lkx, lky, lmux, lmuy);
    }
    p
}

/// The scaling [LKX, LKY, LMUX, LMUY] of `unit`'s tire sample against the
/// file (None: the file's own tire).
pub fn tire_sample_scaling(variation: &VariationConfig, unit: &str) -> Option<[f64; 4]> {
    (unit == "rig").then(|| {
        let mut r = crate::rng::Rng::derive(variation.seed, "tire:rig");
        let (k, mu) = (variation.tire_stiffness_rel, variation.tire_friction_rel);
        [k, k, mu, mu].map(|rel| 1.0 + r.range(-rel, rel))
    })
}

/// Runs every condition of a DOE (in parallel; the result does not depend on
/// the thread count: each condition has its own noise stream).
pub fn run_doe(
    tire_params: &TireParams,
    sensor: &SensorConfig,
    doe: &Doe,
    settings: &RigSettings,
    progress: Option<&indicatif::ProgressBar>,
) -> Vec<RigRow> {
    let tire =
        MagicFormula::new(tire_sample(tire_params, &sensor.variation, &settings.unit), MfOptions::default());
    doe.conditions()
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let row = run_condition(&tire, sensor, settings, c, i);
            if let Some(pb) = progress {
                pb.inc(1);
            }
            row
        })
        .collect()
}

pub const CSV_CONDITION_COLUMNS: [&str; 7] =
    ["pressure_bar", "fz", "speed_kmh", "alpha_deg", "kappa", "gamma_deg", "friction"];

/// The rig CSV: conditions, MF forces, mean features, feature spreads.
pub fn to_csv(rows: &[RigRow]) -> String {
    let mut s = String::new();
    s.push_str(&CSV_CONDITION_COLUMNS.join(","));
    s.push_str(",fx,fy,mz,passages");
    for f in Feature::ALL {
        let _ = write!(s, ",{}", f.name());
    }
    for f in Feature::ALL {
        let _ = write!(s, ",{}_std", f.name());
    }
    s.push('\n');
    for r in rows {
        let c = &r.condition;
        let _ = write!(
            s,
            // Shortest round-trip form: `calibrate --rig` learns the same
            // blocks from the file as from the rig itself.
            "{},{},{},{},{},{},{},{},{},{},{}",
            c.pressure_bar,
            c.fz,
            c.speed_kmh,
            c.alpha_deg,
            c.kappa,
            c.gamma_deg,
            c.friction,
            r.fx,
            r.fy,
            r.mz,
            r.passages
        );
        for v in r.features.iter().chain(r.feature_std.iter()) {
            let _ = write!(s, ",{v}");
        }
        s.push('\n');
    }
    s
}

/// Reads a rig CSV written by [`to_csv`]. A file without the `friction`
/// column (written before the rig had surfaces) ran on the reference surface.
pub fn from_csv(path: &Path) -> Result<Vec<RigRow>> {
    use crate::error::InputError;
    let text = crate::error::read_input(path)?;
    let mut lines = crate::error::text_lines(&text).enumerate();
    let (_, header) = lines.next().ok_or_else(|| InputError::new(path, "empty file"))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| -> Result<usize> {
        cols.iter()
            .position(|c| *c == name)
            .ok_or_else(|| Error::Input(InputError::new(path, "missing column").at_line(1).field(name)))
    };
    let (surface, fixed) = CSV_CONDITION_COLUMNS.split_last().expect("condition columns");
    let idx_cond: Vec<usize> = fixed.iter().map(|c| col(c)).collect::<Result<_>>()?;
    let ifriction = cols.iter().position(|c| c == surface);
    let (ifx, ify, imz, ipass) = (col("fx")?, col("fy")?, col("mz")?, col("passages")?);
    let idx_feat: Vec<usize> = Feature::ALL.iter().map(|f| col(f.name())).collect::<Result<_>>()?;
    let idx_std: Vec<usize> =
        Feature::ALL.iter().map(|f| col(&format!("{}_std", f.name()))).collect::<Result<_>>()?;
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let vals: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |j: usize| -> Result<f64> {
            let raw = vals.get(j).ok_or_else(|| {
                Error::Input(InputError::new(path, "row is too short").at_line(i + 1).field(cols[j]))
            })?;
            raw.parse::<f64>().map_err(|_| {
                Error::Input(
                    InputError::new(path, format!("expected a number, found `{raw}`"))
                        .at_line(i + 1)
                        .field(cols[j]),
                )
            })
        };
        let c: Vec<f64> = idx_cond.iter().map(|&j| num(j)).collect::<Result<_>>()?;
        let mut features = [0.0; Feature::COUNT];
        let mut feature_std = [0.0; Feature::COUNT];
        for k in 0..Feature::COUNT {
            features[k] = num(idx_feat[k])?;
            feature_std[k] = num(idx_std[k])?;
        }
        rows.push(RigRow {
            condition: RigCondition {
                pressure_bar: c[0],
                fz: c[1],
                speed_kmh: c[2],
                alpha_deg: c[3],
                kappa: c[4],
                gamma_deg: c[5],
                friction: ifriction.map(num).transpose()?.unwrap_or(REFERENCE_SURFACE),
            },
            fx: num(ifx)?,
            fy: num(ify)?,
            mz: num(imz)?,
            spin: f64::NAN,
            features,
            feature_std,
            passages: num(ipass)? as usize,
        });
    }
    Ok(rows)
}

pub fn write_csv(path: &Path, rows: &[RigRow]) -> Result<()> {
    write_atomic(path, to_csv(rows).as_bytes())?;
    Ok(())
}
