//! The seed's trends (Mendoza-Petit et al. 2019, §3.1) on steady operating
//! points of a stand-in tire, through the full chain (modern preset, noise,
//! unit variation of the "rig" tire, tare), averaged over ~12 revolutions.

use crate::common;
use common::*;
use itire::Feature::*;
use itire::sensor::SensorConfig;

const REVS: f64 = 12.0;

fn f(op: Op) -> [f64; 8] {
    features_at(&SensorConfig::default(), &op, REVS)
}

fn show(label: &str, xs: &[f64], ys: &[f64]) {
    let s: Vec<String> = xs.iter().zip(ys).map(|(x, y)| format!("{x}:{y:.1}")).collect();
    println!("{label}: {}", s.join("  "));
}

#[test]
fn ch1_peaks_linear_in_fz_and_slip_independent_ch3_slip_dependent() {
    let fzs = [250.0, 500.0, 750.0, 1000.0];
    for alpha in [0.0, 6.0] {
        let m: Vec<[f64; 8]> =
            fzs.iter().map(|&fz| f(Op { fz, alpha_deg: alpha, ..Default::default() })).collect();
        for feat in [Ey1f, Ey1r] {
            let y: Vec<f64> = m.iter().map(|v| v[feat.index()]).collect();
            let (_, slope, r2) = linfit(&fzs, &y);
            show(&format!("alpha {alpha} {} vs Fz", feat.name()), &fzs, &y);
            println!("  slope {slope:.3} µε/N, R² {r2:.5}");
            assert!(r2 > 0.99 && slope > 0.5, "{feat:?} not linear in Fz: R² {r2}");
        }
        for feat in [Ey2f, Ey2r, Ex] {
            let y: Vec<f64> = m.iter().map(|v| v[feat.index()]).collect();
            show(&format!("alpha {alpha} {} vs Fz", feat.name()), &fzs, &y);
            assert!(y.windows(2).all(|w| w[1] > w[0] + 50.0), "{feat:?} does not grow with Fz");
        }
    }
    // Slip: ch1 barely changes, ch3 changes a lot, at every load.
    for fz in fzs {
        let a0 = f(Op { fz, alpha_deg: 0.0, ..Default::default() });
        let a10 = f(Op { fz, alpha_deg: 10.0, ..Default::default() });
        let rel = |k: itire::Feature| (a10[k.index()] - a0[k.index()]) / a0[k.index()];
        println!(
            "Fz {fz}: α 0→10°: Ey1f {:+.1}%  Ey1r {:+.1}%  Ey2f {:+.1}%  Ey2r {:+.1}%",
            100.0 * rel(Ey1f),
            100.0 * rel(Ey1r),
            100.0 * rel(Ey2f),
            100.0 * rel(Ey2r)
        );
        assert!(rel(Ey1f).abs() < 0.10 && rel(Ey1r).abs() < 0.10, "ch1 depends on slip at {fz} N");
        assert!(rel(Ey2f) > 0.4 && rel(Ey2r) > 0.4, "ch3 does not depend on slip at {fz} N");
    }
}

#[test]
fn offsets_with_slip_osx_rises_and_levels_off_osy2_falls() {
    let alphas = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0];
    let m: Vec<[f64; 8]> = alphas.iter().map(|&a| f(Op { alpha_deg: a, ..Default::default() })).collect();
    let osx: Vec<f64> = m.iter().map(|v| v[OSx.index()]).collect();
    let osy2: Vec<f64> = m.iter().map(|v| v[OSy2.index()]).collect();
    let ex: Vec<f64> = m.iter().map(|v| v[Ex.index()]).collect();
    show("OSx vs α", &alphas, &osx);
    show("OSy2 vs α", &alphas, &osy2);
    show("εx vs α", &alphas, &ex);
    assert!(osx.windows(2).all(|w| w[1] > w[0]), "OSx does not rise");
    let (first, last) = (osx[1] - osx[0], osx[5] - osx[4]);
    assert!(last < 0.35 * first, "OSx does not level off: first step {first:.1}, last {last:.1}");
    assert!(osy2.windows(2).all(|w| w[1] < w[0]), "OSy2 does not fall");
    // Seed Fig. 6b: the circumferential tensile value decreases and converges.
    assert!(ex.windows(2).all(|w| w[1] < w[0]), "εx does not fall");
    assert!((ex[5] - ex[4]).abs() < 0.35 * (ex[1] - ex[0]).abs(), "εx does not converge");
}

#[test]
fn osy2_and_ch3_peaks_fall_with_speed() {
    let vs = [10.0, 20.0, 30.0, 40.0, 50.0];
    let m: Vec<[f64; 8]> =
        vs.iter().map(|&v| f(Op { v_kmh: v, alpha_deg: 4.0, ..Default::default() })).collect();
    for feat in [OSy2, Ey2f, Ey2r] {
        let y: Vec<f64> = m.iter().map(|v| v[feat.index()]).collect();
        show(&format!("{} vs V (α 4°)", feat.name()), &vs, &y);
        assert!(y.windows(2).all(|w| w[1] < w[0]), "{feat:?} does not fall with speed");
    }
}

#[test]
fn peaks_fall_with_pressure() {
    let ps = [0.8, 1.0, 1.2, 1.4];
    let m: Vec<[f64; 8]> = ps.iter().map(|&p| f(Op { p_bar: p, ..Default::default() })).collect();
    for feat in [Ey1f, Ex] {
        let y: Vec<f64> = m.iter().map(|v| v[feat.index()]).collect();
        show(&format!("{} vs p", feat.name()), &ps, &y);
        assert!(y.windows(2).all(|w| w[1] < w[0]), "{feat:?} does not fall with pressure");
    }
}

#[test]
fn front_rear_ratio_tracks_fx() {
    let fz = 750.0;
    let k_x = SensorConfig::default().strain.k_xy;
    println!("Fx [N] -> F̂x from ch1 / ch3 peak ratio (Fz/k)(R−1)/(R+1), R = (εf − OS)/(εr − OS)");
    for kappa in [-0.06, -0.03, -0.01, 0.0, 0.01, 0.03, 0.06] {
        let v = f(Op { fz, kappa, ..Default::default() });
        let fx = fx_of(fz, kappa);
        let est = |f_: itire::Feature, r_: itire::Feature, os: itire::Feature| {
            let r = (v[f_.index()] - v[os.index()]) / (v[r_.index()] - v[os.index()]);
            fz / k_x * (r - 1.0) / (r + 1.0)
        };
        let (e1, e3) = (est(Ey1f, Ey1r, OSy1), est(Ey2f, Ey2r, OSy2));
        println!("  Fx {fx:7.1}: ch1 {e1:7.1}  ch3 {e3:7.1}");
        for e in [e1, e3] {
            assert!((e - fx).abs() < 0.15 * fx.abs() + 25.0, "F̂x {e:.1} vs Fx {fx:.1}");
            if fx.abs() > 50.0 {
                assert_eq!(e.signum(), fx.signum());
            }
        }
    }
}

#[test]
fn mirrored_tire_sees_the_mirror_image() {
    use itire::sensor::{IntelligentTire, TireGeometry};
    let cfg = SensorConfig::default();
    let op = Op { alpha_deg: 6.0, ..Default::default() };
    let run_m = |mirrored: bool, sign: f64| {
        let mut tire = IntelligentTire::new(&cfg, TireGeometry::default(), "R1", mirrored, 3);
        let mut out = Vec::new();
        let st = |t: f64| {
            let mut s = state(&op, t);
            s.fy *= sign;
            s
        };
        let mut prev = st(0.0);
        for k in 1..=600 {
            let next = st(k as f64 * 1e-3);
            tire.advance(&prev, &next, 25.0, &mut out);
            prev = next;
        }
        out
    };
    // A right wheel with Fy > 0 (left turn loads its outer shoulder) equals an
    // unmirrored tire with Fy < 0.
    let a = run_m(false, 1.0);
    let b = run_m(true, -1.0);
    assert!(!a.is_empty());
    assert!(same_bits(&a, &b));
    // And a mirrored tire with the same Fy loads its inner side: ch3 drops.
    let c = run_m(true, 1.0);
    let m = |v: &[itire::Features], f: itire::Feature| mean(v, f);
    println!("ch3 front peak: unmirrored {:.1}, mirrored {:.1}", m(&a, Ey2f), m(&c, Ey2f));
    assert!(m(&c, Ey2f) < m(&a, Ey2f) - 200.0);
}
