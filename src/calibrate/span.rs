//! The span check of one car tire on the rig: a gain per feature onto the
//! calibration tire's, an affine correction per reported block, the drift
//! tracker's zero, and the reported Fz's residual table.

use super::rig_score::truth_of;
use crate::estimator::cascade::{
    BlockDef, Cascade, DriftBlocks, OutputCorrection, RESIDUAL_KNOTS, RESIDUAL_SPEEDS, ResidualTable,
    UnitCorrection, is_reported,
};
use crate::rig::{self, RigCondition, RigRow, RigSettings};
use crate::sensor::SensorConfig;
use crate::types::Quantity;

/// Span check of one car tire on the rig: a few loads and speeds in straight
/// running, at ±2° slip and at ±2 % slip ratio, the same conditions for the
/// calibration tire. First one gain per feature (least squares through the
/// origin) maps the unit's features onto the calibration tire's (an affine
/// map per feature fitted worse in the loop); per feature rather than per
/// gauge, because units differ in more than gauge gain (strain amplitudes,
/// edge width, load transfer) and each feature feels those differently. Then
/// the cascade runs on the unit's corrected features, and a gain and offset
/// per reported quantity (least squares onto the calibration tire's
/// estimates) take out what the feature gains leave. Three speeds, because
/// units differ in their speed sensitivity too. Last, the reported Fz gets a
/// table of what its affine map leaves in straight running, along the load
/// and the wheel's spin rate (`fz_residual_table`). Uses rig features only.
pub fn span_check(
    tire: &crate::tire::TireParams,
    sensor: &SensorConfig,
    unit: &str,
    pressure_bar: f64,
    seed: u64,
    cascade: &Cascade,
) -> UnitCorrection {
    span_check_units(tire, sensor, sensor, unit, pressure_bar, seed, cascade)
}

/// [`span_check`] of a car unit drawn from `unit_sensor`'s `variation.seed`
/// against the calibration tire of `sensor` (the one the cascade was learned
/// on): a campaign's sensor-unit draw, span-checked as a built unit would be.
pub fn span_check_units(
    tire: &crate::tire::TireParams,
    sensor: &SensorConfig,
    unit_sensor: &SensorConfig,
    unit: &str,
    pressure_bar: f64,
    seed: u64,
    cascade: &Cascade,
) -> UnitCorrection {
    // Within the learning DOE and the car's envelope (|κ| ≤ 0.003 measured):
    // slip ratios of ±0.02 here, outside both, had put the fits where the
    // cascade extrapolates (in-loop Fz geometric mean 0.065 against 0.058).
    let mut conditions = Vec::new();
    for speed_kmh in SPAN_CHECK_SPEEDS_KMH {
        for fz in [500.0, 1000.0, 1500.0, 2000.0] {
            for (alpha_deg, kappa) in [
                (-2.0, 0.0),
                (-0.5, 0.0),
                (0.0, 0.0),
                (0.5, 0.0),
                (2.0, 0.0),
                (0.0, -0.004),
                (0.0, -0.002),
                (0.0, 0.002),
                (0.0, 0.004),
            ] {
                conditions.push(RigCondition {
                    pressure_bar,
                    fz,
                    speed_kmh,
                    alpha_deg,
                    kappa,
                    gamma_deg: 0.0,
                    friction: rig::REFERENCE_SURFACE,
                });
            }
        }
    }
    let run_unit = |label: &str, conditions: &[RigCondition], first_index: usize| -> Vec<RigRow> {
        let s = RigSettings { seed, unit: label.into(), ..Default::default() };
        let sensor = if label == "rig" { sensor } else { unit_sensor };
        let mf = crate::tire::MagicFormula::new(
            rig::tire_sample(tire, &sensor.variation, label),
            Default::default(),
        );
        conditions
            .iter()
            .enumerate()
            .map(|(i, c)| rig::run_condition(&mf, sensor, &s, c, first_index + i))
            .collect()
    };
    let master = run_unit("rig", &conditions, 10_000);
    let car = run_unit(unit, &conditions, 10_000);
    let mut c = UnitCorrection::identity(unit);
    for (i, gain) in c.gain.iter_mut().enumerate() {
        let (num, den) = master
            .iter()
            .zip(&car)
            .map(|(m, u)| (m.features[i], u.features[i]))
            .filter(|(m, u)| m.is_finite() && u.is_finite())
            .fold((0.0, 0.0), |(n, d), (m, u)| (n + m * u, d + u * u));
        if den > 0.0 {
            *gain = num / den;
        }
    }
    // Each reported output of the unit onto a reference at the same
    // conditions. Fz onto the load the rig applied, which also takes out the
    // cascade's own Fz error where the car runs (a few N; in-loop Fz
    // geometric mean 0.057 → 0.051). Fx and Fy onto the calibration tire's
    // estimates: onto the rig's forces their fits were worse (Fx 0.19 →
    // 0.25). A reported block's output is the cascade's value of its
    // quantity, so one evaluation per condition serves every block.
    let mut scratch = cascade.scratches();
    let estimates: Vec<([f64; 4], [f64; 4])> = master
        .iter()
        .zip(&car)
        .filter(|(m, u)| m.features.iter().chain(&u.features).all(|v| v.is_finite()))
        .map(|(m, u)| {
            let (mut reference, _) = cascade.evaluate(&m.features, &mut scratch);
            reference[Quantity::Fz as usize] = truth_of(u, Quantity::Fz);
            let (unit_estimate, _) = cascade.evaluate(&c.features(&u.features), &mut scratch);
            (unit_estimate, reference)
        })
        .collect();
    let defs: Vec<BlockDef> = cascade.defs().cloned().collect();
    for (i, def) in defs.iter().enumerate() {
        let q = def.output as usize;
        let fit = if is_reported(&defs, i) && CORRECTED.contains(&def.output) {
            affine_fit(&estimates.iter().map(|(u, m)| (u[q], m[q])).collect::<Vec<_>>())
        } else {
            None
        };
        c.blocks.push(fit.unwrap_or(OutputCorrection::IDENTITY));
    }
    if let Some(d) = cascade.drift_blocks() {
        c.drift_zero = drift_zero(cascade, &c, d, &car);
    }
    fz_residual_table(cascade, &mut c, &defs, &run_unit(unit, &fz_table_conditions(pressure_bar), 20_000));
    c
}

/// Straight-running loads of the reported Fz's residual table [N]: first
/// knot and spacing. The spacing is below the Fz blocks' term spacing, whose
/// ripple (±5 N, where each unit's features fall between the terms) the
/// affine map cannot take out.
const FZ_TABLE_FIRST: f64 = 400.0;
const FZ_TABLE_STEP: f64 = 100.0;
/// Speeds of the span check's conditions [km/h], and of the Fz table's rows.
const SPAN_CHECK_SPEEDS_KMH: [f64; RESIDUAL_SPEEDS] = [30.0, 55.0, 80.0];

/// The table's rig conditions: straight running at every knot's load and speed.
fn fz_table_conditions(pressure_bar: f64) -> Vec<RigCondition> {
    let mut out = Vec::new();
    for k in 0..RESIDUAL_KNOTS {
        for speed_kmh in SPAN_CHECK_SPEEDS_KMH {
            out.push(RigCondition {
                pressure_bar,
                fz: FZ_TABLE_FIRST + k as f64 * FZ_TABLE_STEP,
                speed_kmh,
                alpha_deg: 0.0,
                kappa: 0.0,
                gamma_deg: 0.0,
                friction: rig::REFERENCE_SURFACE,
            });
        }
    }
    out
}

/// Adds to the reported Fz's correction a table of what it leaves in
/// straight running on the rig (`rows`, the unit at [`fz_table_conditions`]): the
/// applied load minus the corrected estimate, per load and speed, read at the
/// corrected estimate and the wheel's spin rate (the spin rates of the rows:
/// their means over the loads).
fn fz_residual_table(cascade: &Cascade, c: &mut UnitCorrection, defs: &[BlockDef], rows: &[RigRow]) {
    let Some(k) = (0..defs.len()).rev().find(|&i| is_reported(defs, i) && defs[i].output == Quantity::Fz)
    else {
        return;
    };
    let mut scratch = cascade.scratches();
    let mut residual = [[0.0; RESIDUAL_KNOTS]; RESIDUAL_SPEEDS];
    let mut spin = [0.0; RESIDUAL_SPEEDS];
    // Rows come load by load, each at every speed (fz_table_conditions).
    for (i, r) in rows.iter().enumerate() {
        let (load, speed) = (i / RESIDUAL_SPEEDS, i % RESIDUAL_SPEEDS);
        let (e, _) = cascade.evaluate_corrected(&c.features(&r.features), &mut scratch, &c.blocks, r.spin);
        let value = r.condition.fz - e[Quantity::Fz as usize];
        if !(value.is_finite() && r.spin.is_finite()) {
            return;
        }
        residual[speed][load] = value;
        spin[speed] += r.spin / RESIDUAL_KNOTS as f64;
    }
    c.blocks[k].table = Some(ResidualTable { x0: FZ_TABLE_FIRST, dx: FZ_TABLE_STEP, spin, residual });
}

/// The unit's straight-running (α = 0, κ = 0) difference of its offsets' Fy
/// and its reported Fy on the rig, where nothing has drifted: what the drift
/// tracker must hold it to.
fn drift_zero(cascade: &Cascade, c: &UnitCorrection, d: DriftBlocks, car: &[RigRow]) -> f64 {
    let mut scratch = cascade.scratches();
    let mut outputs = vec![f64::NAN; cascade.defs().count()];
    let mut n = 0usize;
    let mut sum = 0.0;
    for u in car.iter().filter(|u| u.condition.alpha_deg == 0.0 && u.condition.kappa == 0.0) {
        if !u.has_every_feature() {
            continue;
        }
        cascade.evaluate_with(
            &c.features(&u.features),
            &mut scratch,
            &c.blocks,
            u.spin,
            &[],
            outputs.len(),
            &mut outputs,
        );
        let v = d.difference(&outputs, &c.blocks, 0.0, u.spin);
        if v.is_finite() {
            sum += v;
            n += 1;
        }
    }
    if n > 0 { sum / n as f64 } else { 0.0 }
}

/// The quantities whose reported value the span check corrects. Not α: in
/// the sweep its correction made α worse at 1 kHz (geometric mean of the
/// Table 1 cells 0.17 → 0.24) and no better at 20 kHz.
const CORRECTED: [Quantity; 3] = [Quantity::Fz, Quantity::Fx, Quantity::Fy];

/// Least-squares y = gain · x + offset over (x, y) pairs; None when x does
/// not vary (nothing to fit a gain to) or the gain comes out non-positive.
fn affine_fit(pairs: &[(f64, f64)]) -> Option<OutputCorrection> {
    let n = pairs.len() as f64;
    if pairs.len() < 3 {
        return None;
    }
    let mx = pairs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pairs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pairs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pairs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pairs.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx.is_nan() || sxx <= 1e-12 * syy.max(f64::MIN_POSITIVE) {
        return None;
    }
    let gain = sxy / sxx;
    (gain > 0.0 && gain.is_finite()).then_some(OutputCorrection { gain, offset: my - gain * mx, table: None })
}
