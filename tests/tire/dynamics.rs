//! Mirroring, low speed, transient slip, the project's own .tir files and the
//! cost of one evaluation.

use crate::common::*;
use itire::tire::{
    ClampCounts, Clamped, MagicFormula, MfOptions, MfOutput, Side, SlipInput, SlipLag, bench_eval,
};

fn all_finite(o: &MfOutput) -> bool {
    [o.fx, o.fy, o.mz, o.my, o.mx, o.mu_x, o.mu_y, o.kxk, o.kya].iter().all(|v| v.is_finite())
}

#[test]
fn mirroring_an_asymmetric_file() {
    let mf = load(&shared_tir("car145_70R13.tir"));
    assert_eq!(mf.params.side, Side::Left);
    assert!(mf.params.needs_mirror(Side::Right));
    // The file is asymmetric: side force at zero slip, Fy(α) ≠ −Fy(−α).
    let zero = mf.eval(&SlipInput { vx: 20.0, ..point(3500.0, 0.0, 0.0, 0.0) }, false);
    assert!(zero.fy.abs() > 5.0, "{}", zero.fy);
    let a = mf.eval(&SlipInput { vx: 20.0, ..point(3500.0, 0.0, 0.04, 0.0) }, false);
    let b = mf.eval(&SlipInput { vx: 20.0, ..point(3500.0, 0.0, -0.04, 0.0) }, false);
    assert!((a.fy + b.fy).abs() > 5.0);

    for &(kappa, alpha, gamma) in
        &[(0.0, 0.0, 0.0), (0.05, 0.04, 0.02), (-0.1, -0.12, -0.03), (0.2, 0.3, 0.05)]
    {
        let i = SlipInput { vx: 20.0, ..point(3500.0, kappa, alpha, gamma) };
        let j = SlipInput { alpha: -alpha, gamma: -gamma, ..i };
        let m = mf.eval(&i, true);
        let u = mf.eval(&j, false);
        assert_eq!(m.fy, -u.fy);
        assert_eq!(m.mz, -u.mz);
        assert_eq!(m.mx, -u.mx);
        assert_eq!((m.fx, m.my, m.kya, m.kxk), (u.fx, u.my, u.kya, u.kxk));
        // And a mirrored tire is not the same tire.
        if alpha != 0.0 || kappa == 0.0 {
            assert!((m.fy - mf.eval(&i, false).fy).abs() > 1.0);
        }
    }
    // A left/right pair rolling straight: the conicity/ply-steer forces cancel.
    let i = SlipInput { vx: 20.0, ..point(3500.0, 0.0, 0.0, 0.0) };
    assert_eq!(mf.eval(&i, false).fy + mf.eval(&i, true).fy, 0.0);
    // The project's files are symmetric: mirroring changes nothing.
    let f3 = load(&vehicle_tir("f3_front.tir"));
    let i = point(1100.0, 0.05, 0.06, 0.02);
    let (m, u) = (f3.eval(&i, true), f3.eval(&i, false));
    assert!((m.fy - u.fy).abs() < 1e-9 && (m.mz - u.mz).abs() < 1e-9);
}

#[test]
fn finite_at_standstill_zero_load_and_low_speed() {
    let files = every_tir_file();
    for file in &files {
        let base = load(file);
        for options in [
            MfOptions::default(),
            MfOptions { alpha_star: true, limit_checks: true },
            MfOptions { alpha_star: false, limit_checks: false },
            MfOptions { alpha_star: true, limit_checks: false },
        ] {
            let mf = MagicFormula::new(base.params.clone(), options);
            for vx in [0.0, 1e-3, 0.5, -0.5, 1e-300] {
                for fz in [0.0, 1e-9, -10.0, 500.0] {
                    for (kappa, alpha, gamma) in
                        [(0.0, 0.0, 0.0), (0.1, 0.1, 0.03), (-1.0, -0.2, -0.05), (2.0, 1.5, 0.0)]
                    {
                        let i = SlipInput { fz, kappa, alpha, gamma, vx, pressure: 0.0, omega: 0.0 };
                        for mirrored in [false, true] {
                            let o = mf.eval(&i, mirrored);
                            assert!(all_finite(&o), "{file:?} {options:?} {i:?}: {o:?}");
                            let l = mf.eval(&mf.low_speed_slip(&i), mirrored);
                            assert!(all_finite(&l), "{file:?} {i:?}: {l:?}");
                        }
                        if fz <= 0.0 {
                            let o = mf.eval(&i, false);
                            assert_eq!((o.fx, o.fy, o.mz, o.my), (0.0, 0.0, 0.0, 0.0), "no load, no force");
                        }
                    }
                }
                let (sk, sa) = mf.relaxation_lengths(0.0, 0.0, 0.0);
                let (a, b) = mf.contact_patch(0.0, 0.0);
                let re = mf.effective_rolling_radius(0.0, 0.0, 0.0);
                assert!([sk, sa, a, b, re].iter().all(|v| v.is_finite()));
            }
        }
    }
}

#[test]
fn at_rest_shifts_fade_but_deflection_slip_still_pushes() {
    // car145 has shifts: above VXLOW they give force at zero slip, at rest not.
    let mf = load(&shared_tir("car145_70R13.tir"));
    let rest = mf.eval(&SlipInput { vx: 0.0, ..point(3000.0, 0.0, 0.0, 0.0) }, false);
    assert_eq!((rest.fx, rest.fy, rest.mz), (0.0, 0.0, 0.0));
    let rolling = mf.eval(&SlipInput { vx: 5.0, ..point(3000.0, 0.0, 0.0, 0.0) }, false);
    assert!(rolling.fy.abs() > 1.0);
    // Half-way through the fade (Vcx = VXLOW/2) the shifts are halved, smoothly.
    let half = mf.eval(&SlipInput { vx: 0.5, ..point(3000.0, 0.0, 0.0, 0.0) }, false);
    assert!(half.fy.abs() > 0.0 && half.fy.abs() < rolling.fy.abs());
    // A lagged slip at standstill still gives traction: the car can start.
    let start = mf.eval(&SlipInput { vx: 0.0, ..point(3000.0, 0.1, 0.0, 0.0) }, false);
    assert!(start.fx > 1000.0, "{}", start.fx);
    // MFeval's steady-state reduction removes it for one-off queries.
    let i = SlipInput { vx: 0.0, ..point(3000.0, 0.1, 0.1, 0.0) };
    let r = mf.low_speed_slip(&i);
    assert_eq!((r.kappa, r.alpha), (0.0, 0.0));
    let r = mf.low_speed_slip(&SlipInput { vx: 0.5, ..i });
    assert!((r.kappa - 0.05).abs() < 1e-15);
}

#[test]
fn clamping_is_reported_and_counted() {
    let mf = fsae_original();
    let o = mf.eval(&point(2500.0, 1.5, 2.0, 0.3), false);
    assert!(o.clamped.fz() && o.clamped.kappa() && o.clamped.alpha() && o.clamped.gamma());
    assert!(!o.clamped.pressure());
    let capped = mf.eval(&point(2000.0, 1.0, 1.5, 0.175), false);
    assert_eq!((o.fx, o.fy), (capped.fx, capped.fy));
    let p = mf.eval(&SlipInput { pressure: 200000.0, ..point(1000.0, 0.0, 0.0, 0.0) }, false);
    assert_eq!(p.clamped, Clamped(Clamped::PRESSURE));
    let mut counts = ClampCounts::default();
    counts.record(o.clamped);
    counts.record(p.clamped);
    counts.record(Clamped::default());
    assert_eq!((counts.fz, counts.kappa, counts.alpha, counts.gamma, counts.pressure), (1, 1, 1, 1, 1));
    assert_eq!(counts.total(), 5);
    // Without limit checks nothing is clamped and the forces differ.
    let free = MagicFormula::new(mf.params.clone(), MfOptions { alpha_star: false, limit_checks: false });
    let f = free.eval(&point(2500.0, 1.5, 2.0, 0.3), false);
    assert!(!f.clamped.any() && f.fy != o.fy);
}

#[test]
fn slip_lag_converges_to_the_instantaneous_slip() {
    let (vcx, kappa, alpha) = (12.0, 0.06, 0.04f64);
    let (sk, sa) = (0.125, 0.36);
    let vsx = -kappa * vcx; // κ = −Vsx/|Vcx|
    let vsy = alpha.tan() * vcx;
    let mut lag = SlipLag::new();
    let mut out = (0.0, 0.0);
    for _ in 0..2000 {
        out = lag.step(1e-3, vsx, vsy, vcx, sk, sa);
    }
    assert!((out.0 - kappa).abs() < 1e-12 && (out.1 - alpha).abs() < 1e-12, "{out:?}");
    assert_eq!(lag.slips(sk, sa), out);
    // Reversing (Vcx < 0): κ = −Vsx/|Vcx| still, |Vcx| in the decay.
    let mut lag = SlipLag::new();
    for _ in 0..2000 {
        out = lag.step(1e-3, vsx, vsy, -vcx, sk, sa);
    }
    assert!((out.0 - kappa).abs() < 1e-12, "{out:?}");
}

#[test]
fn slip_lag_time_constant_is_sigma_over_speed() {
    let (vcx, kappa, alpha) = (10.0, 0.05, 0.03f64);
    for (sk, sa) in [(0.125, 0.36), (0.3, 0.1)] {
        for steps in [5usize, 50, 500] {
            let mut lag = SlipLag::new();
            let tau_k = sk / vcx;
            let tau_a = sa / vcx;
            // Reach t = τκ exactly in `steps` steps: the result must not depend on dt.
            let dt = tau_k / steps as f64;
            let mut out = (0.0, 0.0);
            for _ in 0..steps {
                out = lag.step(dt, -kappa * vcx, alpha.tan() * vcx, vcx, sk, sa);
            }
            let t = steps as f64 * dt;
            let expect = kappa * (1.0 - (-t / tau_k).exp());
            assert!((out.0 - expect).abs() < 1e-12, "σκ {sk} dt {dt}: {} vs {expect}", out.0);
            assert!((out.0 / kappa - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
            // Lateral: tan α' follows the first-order response.
            let expect = alpha.tan() * (1.0 - (-t / tau_a).exp());
            assert!((out.1.tan() - expect).abs() < 1e-12, "σα {sa} dt {dt}");
        }
    }
}

#[test]
fn slip_lag_at_standstill_and_degenerate_inputs() {
    // Vcx = 0: the deflection integrates the slip speed, κ' stays finite and
    // bounded, no division by the speed.
    let mut lag = SlipLag::new();
    let (k, _) = lag.step(0.01, -0.1, 0.0, 0.0, 0.125, 0.36);
    assert!((k - 0.1 * 0.01 / 0.125).abs() < 1e-15);
    for _ in 0..100_000 {
        let (k, a) = lag.step(1e-3, -5.0, 3.0, 0.0, 0.125, 0.36);
        assert!(k.is_finite() && a.is_finite() && k.abs() <= 2.0 && a.abs() <= 1.4 + 1e-12);
    }
    for (dt, s) in [(0.0, 0.0), (-1.0, f64::NAN), (1e-3, f64::INFINITY)] {
        let (k, a) = lag.step(dt, 1.0, 1.0, f64::NAN, s, s);
        assert!(k.is_finite() && a.is_finite());
    }
    lag.reset();
    assert_eq!(lag, SlipLag::default());
}

#[test]
fn project_tire_files() {
    let front = load(&vehicle_tir("f3_front.tir"));
    let rear = load(&vehicle_tir("f3_rear.tir"));
    for (mf, name) in [(&front, "f3_front.tir"), (&rear, "f3_rear.tir")] {
        let text = read(&vehicle_tir(name));
        assert!(text.lines().take(3).any(|l| l.contains("SYNTHETIC")), "{name} must say SYNTHETIC up front");
        assert_eq!(mf.params.unloaded_radius, 0.2525);
        assert_eq!(mf.params.rim_radius, 0.1651);
        assert_eq!((mf.params.nompres, mf.params.inflpres), (120000.0, 120000.0));
        assert!(mf.params.c.pky1 < 0.0, "ISO sign");
        // Kxκ stays positive over the whole load range (FSAE_Defaults' PKX2
        // would not), Kyα negative.
        for i in 1..=40 {
            let fz = mf.params.fzmax * i as f64 / 40.0;
            let o = mf.eval(&point(fz, 0.0, 0.0, 0.0), false);
            assert!(o.kxk > 0.0 && o.kya < 0.0, "{name} at {fz} N");
        }
    }
    // Loads: static 1108 / 1663 N, ±600 N transfer, up to +300 N aero per tire.
    for (mf, fz_static) in [(&front, 1108.0), (&rear, 1663.0)] {
        assert!(mf.params.fzmin <= fz_static - 600.0 && fz_static + 600.0 + 300.0 <= mf.params.fzmax);
    }
    let mut report = String::new();
    let mut kya_per_fz = [0.0; 2];
    for (idx, (mf, fz)) in [(&front, 1108.0), (&rear, 1663.0)].into_iter().enumerate() {
        let o = mf.eval(&point(fz, 0.0, 0.0, 0.0), false);
        // Slick on asphalt.
        assert!((1.5..=1.7).contains(&o.mu_x) && (1.5..=1.7).contains(&o.mu_y), "μ {} {}", o.mu_x, o.mu_y);
        kya_per_fz[idx] = o.kya.abs() / fz;
        // Peak of Fy(α) and Fx(κ).
        let (mut best, mut alpha_peak) = (0.0, 0.0);
        for i in 1..400 {
            let a = i as f64 * 0.001;
            let fy = -mf.eval(&point(fz, 0.0, a, 0.0), false).fy;
            if fy > best {
                best = fy;
                alpha_peak = a;
            }
        }
        let (mut bestx, mut kappa_peak) = (0.0, 0.0);
        for i in 1..400 {
            let k = i as f64 * 0.001;
            let fx = mf.eval(&point(fz, k, 0.0, 0.0), false).fx;
            if fx > bestx {
                bestx = fx;
                kappa_peak = k;
            }
        }
        assert!((4f64.to_radians()..10f64.to_radians()).contains(&alpha_peak), "α peak {alpha_peak}");
        assert!((0.04..0.15).contains(&kappa_peak), "κ peak {kappa_peak}");
        let (sk, sa) = mf.relaxation_lengths(fz, 0.0, 0.0);
        assert!((0.08..0.2).contains(&sk) && (0.2..0.45).contains(&sa), "σ {sk} {sa}");
        let (a, b) = mf.contact_patch(fz, 0.0);
        report += &format!(
            "{}: Fz {fz} N: Kya {:.0} N/rad ({:.2} /rad), Kxk {:.0} N, mu_x {:.3}, mu_y {:.3}, Fy peak {:.0} N at {:.1} deg, \
             Fx peak {:.0} N at kappa {:.3}, sigma_k {:.3} m, sigma_a {:.3} m, 2a {:.1} mm, 2b {:.1} mm\n",
            if idx == 0 { "front" } else { "rear" },
            o.kya,
            kya_per_fz[idx],
            o.kxk,
            o.mu_x,
            o.mu_y,
            best,
            alpha_peak.to_degrees(),
            bestx,
            kappa_peak,
            sk,
            sa,
            2e3 * a,
            2e3 * b
        );
    }
    // Mildly understeering: front cornering stiffness per load a little below the rear.
    let ratio = kya_per_fz[0] / kya_per_fz[1];
    assert!((0.8..0.97).contains(&ratio), "front/rear Kyα/Fz = {ratio}");
    // Understeer gradient from the axle stiffnesses, per g: Fz/Kyα front − rear.
    let k_us = 1.0 / kya_per_fz[0] - 1.0 / kya_per_fz[1];
    report +=
        &format!("front/rear Kya/Fz {ratio:.3}, tire understeer gradient {:.2} deg/g\n", k_us.to_degrees());
    // Contact length of the seed tire: 2a ≈ 57–67 mm at 0.75–1 kN (tire.md §2.6).
    let (a750, _) = front.contact_patch(750.0, 0.0);
    let (a1000, _) = front.contact_patch(1000.0, 0.0);
    assert!(
        (0.054..0.060).contains(&(2.0 * a750)) && (0.064..0.070).contains(&(2.0 * a1000)),
        "{a750} {a1000}"
    );
    println!("{report}");
}

#[test]
fn eval_cost() {
    let _ = bench_eval(20_000); // warm-up
    let ns = bench_eval(400_000);
    println!("MF combined-slip eval: {ns:.1} ns per evaluation");
    assert!(ns.is_finite() && ns > 0.0);
    if !cfg!(debug_assertions) {
        // Generous bound for a shared machine; the target is < 300 ns.
        assert!(ns < 3000.0, "{ns} ns per eval");
    }
}
