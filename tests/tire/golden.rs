//! MF 6.1 against the golden values of tire.md §3.7 and the property checks of
//! §3.8, through the library.

use crate::common::*;
use itire::tire::{MagicFormula, MfOptions, SlipInput};

#[test]
fn golden_table_fsae_defaults() {
    let mf = fsae_original();
    let mut max_err: f64 = 0.0;
    for &(fz, kappa, alpha, gamma, fx, fy) in &GOLDEN {
        let out = mf.eval(&point(fz, kappa, alpha, gamma), false);
        let (ex, ey) = ((out.fx - fx).abs(), (out.fy - fy).abs());
        max_err = max_err.max(ex).max(ey);
        assert!(ex <= GOLDEN_TOL, "Fx at {fz} {kappa} {alpha} {gamma}: {} vs {fx}", out.fx);
        assert!(ey <= GOLDEN_TOL, "Fy at {fz} {kappa} {alpha} {gamma}: {} vs {fy}", out.fy);
        assert!(!out.clamped.any());
    }
    println!("golden max |error| vs the 4-decimal table: {max_err:.2e} N");
}

/// The table's 4 decimals hide errors below 5e-5 N; these rows have closed
/// forms (§3.7 hand check), which we hold to 1e-9 N.
#[test]
fn golden_closed_forms_to_1e9() {
    let mf = fsae_original();
    // Fz = FNOMIN: dfz = 0, Kyα = −45000·sin(2·atan(0.5)), Dy = 3000, Cy = 1.3.
    let kya = -45000.0 * (2.0 * 0.5f64.atan()).sin();
    let by = kya / (1.3 * 3000.0 + 1e-6);
    let fy = 3000.0 * (1.3 * (by * 0.05).atan()).sin();
    let out = mf.eval(&point(1000.0, 0.0, 0.05, 0.0), false);
    assert!((out.fy - fy).abs() < 1e-9, "{} vs {fy}", out.fy);
    assert!((out.kya - kya).abs() < 1e-9 && (kya + 36000.0).abs() < 1e-9);
    // Kxκ = 50·1000, Dx = 2500, Cx = 1.5.
    let bx: f64 = 50000.0 / (1.5 * 2500.0 + 1e-6);
    let fx = 2500.0 * (1.5 * (bx * 0.05).atan()).sin();
    let out = mf.eval(&point(1000.0, 0.05, 0.0, 0.0), false);
    assert!((out.fx - fx).abs() < 1e-9, "{} vs {fx}", out.fx);
    assert_eq!(out.kxk, 50000.0);
    assert!((out.mu_x - 2.5).abs() < 1e-12 && (out.mu_y - 3.0).abs() < 1e-12);
}

#[test]
fn shared_copy_is_the_edited_file() {
    // tire.md §2.4: the LHRIC edit (FNOMIN 800, INFLPRES 82737.1) gives about
    // −1457 N instead of −1599 N at 1000 N, α = 0.05. Guards the fixture choice.
    let mf = load(&shared_tir("FSAE_Defaults.tir"));
    assert_eq!(mf.params.fnomin, 800.0);
    let fy = mf.eval(&point(1000.0, 0.0, 0.05, 0.0), false).fy;
    assert!((fy + 1457.0).abs() < 1.5, "{fy}");
}

#[test]
fn relaxation_lengths_and_contact_patch_at_reference_points() {
    let mf = fsae_original();
    let (sk, sa) = mf.relaxation_lengths(1000.0, 0.0, 0.0);
    assert!((sk - 0.125).abs() < 1e-12, "{sk}");
    assert!((sa - 0.36).abs() < 1e-12, "{sa}");
    let (a, b) = mf.contact_patch(1000.0, 0.0);
    assert!((a - 0.030234).abs() < 5e-7, "{a}");
    assert!((b - 0.047375).abs() < 5e-7, "{b}");
    // σ follows §1.7 away from FNOMIN too: σκ = Kxκ/Cx, Cx = 400000 (dpi = 0).
    let out = mf.eval(&point(1500.0, 0.0, 0.0, 0.0), false);
    let (sk, sa) = mf.relaxation_lengths(1500.0, 0.0, 0.0);
    assert!((sk - out.kxk / 400000.0).abs() < 1e-12);
    assert!((sa - out.kya.abs() / 100000.0).abs() < 1e-12);
    // Pressure enters through PCFX3/PCFY3: Cx·(1 + 0.2·dpi).
    let (sk_p, _) = mf.relaxation_lengths(1000.0, 85000.0 * 1.1, 0.0);
    assert!((sk_p - 50000.0 / (400000.0 * (1.0 + 0.2 * 0.1))).abs() < 1e-12, "{sk_p}");
}

#[test]
fn odd_symmetry_with_zero_shifts() {
    // FSAE_Defaults has no shifts and PEX4 = 0.
    let mf = fsae_original();
    for fz in [300.0, 1000.0, 1800.0] {
        for s in [0.01, 0.05, 0.2, 0.6] {
            let px = mf.eval(&point(fz, s, 0.0, 0.0), false);
            let nx = mf.eval(&point(fz, -s, 0.0, 0.0), false);
            assert!((px.fx + nx.fx).abs() < 1e-9 * px.fx.abs().max(1.0), "Fx0 odd at {fz} {s}");
            let py = mf.eval(&point(fz, 0.0, s, 0.0), false);
            let ny = mf.eval(&point(fz, 0.0, -s, 0.0), false);
            assert!((py.fy + ny.fy).abs() < 1e-9 * py.fy.abs().max(1.0), "Fy0 odd at {fz} {s}");
            assert!((py.mz + ny.mz).abs() < 1e-9 * py.mz.abs().max(1.0), "Mz odd at {fz} {s}");
            // Combined: Fx even in α, Fy odd in α and even in κ.
            let a = mf.eval(&point(fz, 0.1, s, 0.0), false);
            let b = mf.eval(&point(fz, 0.1, -s, 0.0), false);
            let c = mf.eval(&point(fz, -0.1, s, 0.0), false);
            assert!((a.fx - b.fx).abs() < 1e-9 * a.fx.abs());
            assert!((a.fy + b.fy).abs() < 1e-9 * a.fy.abs());
            assert!((a.fy - c.fy).abs() < 1e-9 * a.fy.abs());
            assert!((a.fx + c.fx).abs() < 1e-9 * a.fx.abs());
        }
        // And in (α, γ) jointly, with camber.
        let a = mf.eval(&point(fz, 0.0, 0.07, 0.03), false);
        let b = mf.eval(&point(fz, 0.0, -0.07, -0.03), false);
        assert!((a.fy + b.fy).abs() < 1e-9 * a.fy.abs());
    }
}

#[test]
fn slope_at_zero_slip_equals_slip_stiffness() {
    for mf in [fsae_original(), load(&vehicle_tir("f3_front.tir")), load(&vehicle_tir("f3_rear.tir"))] {
        for fz in [400.0, 1000.0, 2000.0] {
            let h = 1e-6;
            let fp = mf.eval(&point(fz, 0.0, h, 0.0), false);
            let fm = mf.eval(&point(fz, 0.0, -h, 0.0), false);
            let dfy = (fp.fy - fm.fy) / (2.0 * h);
            assert!((dfy - fp.kya).abs() < 1e-5 * fp.kya.abs(), "dFy/dα {dfy} vs Kyα {}", fp.kya);
            assert!(fp.kya < 0.0, "ISO: Kyα < 0");
            let xp = mf.eval(&point(fz, h, 0.0, 0.0), false);
            let xm = mf.eval(&point(fz, -h, 0.0, 0.0), false);
            let dfx = (xp.fx - xm.fx) / (2.0 * h);
            assert!((dfx - xp.kxk).abs() < 1e-5 * xp.kxk.abs(), "dFx/dκ {dfx} vs Kxκ {}", xp.kxk);
        }
    }
}

#[test]
fn combined_weights_are_one_at_zero_other_slip() {
    // car145 has non-zero combined-slip shifts (RHX1), so this is not trivial.
    for mf in [fsae_original(), load(&shared_tir("car145_70R13.tir"))] {
        let fz = mf.params.fnomin * 0.8;
        for s in [-0.3, -0.08, -0.01, 0.0, 0.02, 0.1, 0.4] {
            let i = SlipInput { vx: 20.0, ..point(fz, s, 0.0, 0.01) };
            let (fx0, _) = mf.pure_slip(&i, false);
            let out = mf.eval(&i, false);
            assert!((out.fx - fx0).abs() < 1e-9 * fx0.abs().max(1.0), "Gxα(0) ≠ 1: {} vs {fx0}", out.fx);
            let j = SlipInput { vx: 20.0, ..point(fz, 0.0, s, 0.01) };
            let (_, fy0) = mf.pure_slip(&j, false);
            let out = mf.eval(&j, false);
            assert!((out.fy - fy0).abs() < 1e-9 * fy0.abs().max(1.0), "Gyκ(0) ≠ 1: {} vs {fy0}", out.fy);
        }
        // And combined slip reduces the force.
        let i = point(fz, 0.1, 0.1, 0.0);
        let (fx0, fy0) = mf.pure_slip(&i, false);
        let out = mf.eval(&i, false);
        assert!(out.fx.abs() < fx0.abs() && out.fy.abs() < fy0.abs());
    }
}

#[test]
fn longitudinal_force_within_peak() {
    let mf = fsae_original();
    for fz in [200.0, 800.0, 1600.0, 2000.0] {
        for i in 0..=80 {
            let kappa = -1.0 + i as f64 / 40.0;
            for alpha in [-0.4, -0.1, 0.0, 0.05, 0.3] {
                for gamma in [0.0, 0.04] {
                    let out = mf.eval(&point(fz, kappa, alpha, gamma), false);
                    let dx = out.mu_x * fz;
                    assert!(out.fx.abs() <= dx * (1.0 + 1e-12), "|Fx| {} > Dx {dx}", out.fx);
                    if gamma == 0.0 {
                        assert!(out.fy.abs() <= out.mu_y * fz * (1.0 + 1e-12));
                    }
                }
            }
        }
    }
}

#[test]
fn alpha_star_differs_little_at_small_angles() {
    let plain = fsae_original();
    let star = MagicFormula::new(plain.params.clone(), MfOptions { alpha_star: true, limit_checks: true });
    let i = point(1000.0, 0.0, 0.05, 0.0);
    let (a, b) = (plain.eval(&i, false).fy, star.eval(&i, false).fy);
    assert!(a != b, "the option must change α");
    assert!(((a - b) / a).abs() < 1e-3, "{a} vs {b}");
    // α* = tan α: the star result equals the plain one evaluated at tan α.
    let t = plain.eval(&point(1000.0, 0.0, 0.05f64.tan(), 0.0), false).fy;
    assert!((t - b).abs() < 1e-9);
}

#[test]
fn rolling_resistance_and_mz_signs() {
    let mf = fsae_original();
    let out = mf.eval(&point(1000.0, 0.0, 0.0, 0.0), false);
    // My = −R0·Fz0·QSY1·... (A48), opposing forward rolling.
    let vn: f64 = 16.0 / 11.1;
    let expect = -0.26 * 1000.0 * (0.01 + 0.0004 * vn + 4e-5 * vn.powi(4));
    assert!((out.my - expect).abs() < 1e-9, "{} vs {expect}", out.my);
    // Aligning: positive α → negative Fy → positive (restoring) Mz.
    let out = mf.eval(&point(1000.0, 0.0, 0.03, 0.0), false);
    assert!(out.fy < 0.0 && out.mz > 0.0);
    // No QSY keys: My = 0.
    let mf = MagicFormula::new(
        parse(
            &["QSY1", "QSY3", "QSY4", "QSY7", "QSY8"]
                .iter()
                .fold(fsae_original_text(), |t, k| remove_key(&t, k)),
        ),
        MfOptions::default(),
    );
    assert_eq!(mf.eval(&point(1000.0, 0.05, 0.03, 0.0), false).my, 0.0);
}

/// Mz in pure cornering at FNOMIN has a closed form for FSAE_Defaults: no
/// residual torque at γ = 0 (QDZ6 = 0), no shifts, Bt = QBZ1/LMUY, Ct = QCZ1.
#[test]
fn aligning_moment_closed_form() {
    let mf = fsae_original();
    for alpha in [0.001f64, 0.02, 0.08, -0.15] {
        let out = mf.eval(&point(1000.0, 0.0, alpha, 0.0), false);
        let kya = -45000.0 * (2.0 * 0.5f64.atan()).sin();
        let by = kya / (1.3 * 3000.0 + 1e-6);
        let fy0 = 3000.0 * (1.3 * (by * alpha).atan()).sin();
        let dt = 0.12 * 1000.0 * (0.26 / 1000.0);
        let cos_ap = 16.0 / (16.0 * (1.0 + alpha.tan().powi(2)).sqrt() + 1e-6);
        let t = dt * (1.1 * (10.0 * alpha).atan()).cos() * cos_ap;
        let mz = -t * fy0;
        assert!((out.mz - mz).abs() < 1e-9 * mz.abs().max(1.0), "α {alpha}: {} vs {mz}", out.mz);
    }
}
