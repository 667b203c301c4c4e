//! Fitting seed Eq. 9 (the Pacejka-fit baseline) to synthetic rig data.

mod baseline {
    use itire::estimator::baseline::{FitError, FitOptions, FitReport, PacejkaFit, fit};
    use itire::rng::Rng;
    use std::time::Instant;

    /// Known Eq. 9 coefficients (B per rad, 0.349/deg): D(250 N) ≈ 297 N,
    /// D(1000 N) = 1000 N; the force peaks at α ≈ 8°, inside the rig's range.
    fn truth() -> PacejkaFit {
        PacejkaFit { big_b: 20.0, big_c: 1.35, big_e: 0.3, a: 7.5e-4, b: 250.0, c: 0.05, d: -20.0 }
    }

    /// Truth for the noisy-coverage test: peak at α ≈ 5.5°, well inside the data.
    /// (With E ≥ 0 truths the Wald bounds of B, E, C under-cover, ~65–75 %:
    /// the data only just pass the peak and a competing E ≈ 1, C ≈ 2.4 mode
    /// sometimes has the lower SSE; see the report.)
    fn truth_noisy() -> PacejkaFit {
        PacejkaFit { big_b: 25.0, big_c: 1.4, big_e: -1.0, ..truth() }
    }

    /// A harder truth whose peak (α ≈ 11.5°) lies outside the 0..10° data.
    fn truth_unpeaked() -> PacejkaFit {
        PacejkaFit { big_b: 14.0, ..truth() }
    }

    /// α grid in degrees × Fz grid 250..1000 N step 50 N.
    fn grid(alpha_deg: impl Iterator<Item = f64> + Clone) -> (Vec<f64>, Vec<f64>) {
        let mut alpha = Vec::new();
        let mut fz = Vec::new();
        for k in 0..=15 {
            for a in alpha_deg.clone() {
                alpha.push(a.to_radians());
                fz.push(250.0 + 50.0 * k as f64);
            }
        }
        (alpha, fz)
    }

    fn sample(m: &PacejkaFit, alpha: &[f64], fz: &[f64]) -> Vec<f64> {
        alpha.iter().zip(fz).map(|(a, f)| m.eval(*a, *f)).collect()
    }

    fn variance(y: &[f64]) -> f64 {
        let n = y.len() as f64;
        let m = y.iter().sum::<f64>() / n;
        y.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n
    }

    fn print(name: &str, r: &FitReport) {
        eprintln!("--- {name}\n{}", r.to_markdown());
    }

    fn assert_recovers(r: &FitReport, want: &PacejkaFit, rel: f64) {
        for (c, w) in r.coefficients.iter().zip(want.params()) {
            assert!((c.value - w).abs() <= rel * w.abs(), "{}: {} vs {} (rel {rel})", c.name, c.value, w);
        }
    }

    #[test]
    fn noise_free_positive_slip_only() {
        let (alpha, fz) = grid((0..=40).map(|i| i as f64 * 0.25));
        let fy = sample(&truth(), &alpha, &fz);
        let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        print("noise-free, α 0..10°", &r);
        assert!(r.converged);
        assert_recovers(&r, &truth(), 1e-6);
        assert!(r.r_squared > 1.0 - 1e-12);
    }

    #[test]
    fn noise_free_peak_outside_the_data() {
        let (alpha, fz) = grid((0..=40).map(|i| i as f64 * 0.25));
        let fy = sample(&truth_unpeaked(), &alpha, &fz);
        let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        assert!(r.converged);
        assert_recovers(&r, &truth_unpeaked(), 1e-6);
    }

    #[test]
    fn noise_free_symmetric_slip() {
        let (alpha, fz) = grid((-40..=40).map(|i| i as f64 * 0.25));
        let fy = sample(&truth(), &alpha, &fz);
        let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        print("noise-free, α -10..10°", &r);
        assert!(r.converged);
        assert_recovers(&r, &truth(), 1e-6);
    }

    #[test]
    fn noise_free_iso_w_sign_gives_negative_peak() {
        // ISO-W: Fy < 0 for α > 0 → D < 0 (B, C stay positive).
        let m = PacejkaFit { a: -7.5e-4, b: -250.0, ..truth() };
        let (alpha, fz) = grid((-40..=40).map(|i| i as f64 * 0.25));
        let fy = sample(&m, &alpha, &fz);
        let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        assert_recovers(&r, &m, 1e-6);
        assert!(r.model.peak_factor(500.0) < 0.0 && r.model.big_b > 0.0 && r.model.big_c > 0.0);
    }

    #[test]
    fn noisy_data_within_reported_bounds() {
        let sigma = 10.0;
        let (alpha, fz) = grid((0..=40).map(|i| i as f64 * 0.25));
        let clean = sample(&truth_noisy(), &alpha, &fz);
        let want = truth_noisy().params();
        let runs = 40;
        let mut inside = [0usize; 7];
        for seed in 0..runs {
            let mut rng = Rng::derive(seed, "baseline-noisy");
            let fy: Vec<f64> = clean.iter().map(|y| y + sigma * rng.normal()).collect();
            let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
            if seed == 0 {
                print("σ = 10 N, α 0..10°", &r);
                // Single realisation: (almost) all coefficients inside.
                let k =
                    r.coefficients.iter().zip(want).filter(|(c, w)| c.lower <= *w && *w <= c.upper).count();
                assert!(k >= 6, "only {k}/7 coefficients inside their 95 % bounds");
                // R² ≈ 1 − σ²/var(Fy).
                let expect = 1.0 - sigma * sigma / variance(&fy);
                assert!(
                    ((1.0 - r.r_squared) / (1.0 - expect) - 1.0).abs() < 0.15,
                    "{} vs {expect}",
                    r.r_squared
                );
                assert!((r.rmse / sigma - 1.0).abs() < 0.1, "rmse {}", r.rmse);
                assert!(r.adj_r_squared < r.r_squared);
            }
            assert!(r.converged && !r.rank_deficient);
            for (j, (c, w)) in r.coefficients.iter().zip(want).enumerate() {
                if c.lower <= w && w <= c.upper {
                    inside[j] += 1;
                }
            }
        }
        eprintln!("95 % bound coverage over {runs} noisy fits (B E C a b c d): {inside:?}");
        let total: usize = inside.iter().sum();
        assert!(total as f64 >= 0.88 * (7 * runs) as f64, "coverage {total}/{}", 7 * runs);
        assert!(inside.iter().all(|&k| k as f64 >= 0.8 * runs as f64), "{inside:?}");
    }

    /// A "true" MF-like tire that Eq. 9 cannot represent exactly: load-dependent
    /// friction, cornering stiffness (hence B) and curvature, ISO-W sign.
    fn mf_like(alpha: f64, fz: f64) -> f64 {
        let fz0 = 600.0;
        let dfz = (fz - fz0) / fz0;
        let mu = 1.25 - 0.2 * dfz;
        let d = mu * fz;
        let c = 1.3;
        let k = 18.0 * fz0 * (2.0 * (fz / (1.6 * fz0)).atan()).sin();
        let b = k / (c * d);
        let e = -0.3 + 0.4 * dfz;
        let x = b * alpha;
        -(d * (c * (x - e * (x - x.atan())).atan()).sin()) + 0.02 * fz - 5.0
    }

    #[test]
    fn fits_a_different_mf_like_tire() {
        let mut rng = Rng::derive(7, "baseline-mf");
        let mut alpha = Vec::new();
        let mut fz = Vec::new();
        let mut fy = Vec::new();
        for _ in 0..2000 {
            let a = rng.range(-12.0, 12.0).to_radians();
            let f = rng.range(200.0, 1100.0);
            alpha.push(a);
            fz.push(f);
            fy.push(mf_like(a, f) + 5.0 * rng.normal());
        }
        let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        print("MF-like tire, σ = 5 N", &r);
        assert!(r.r_squared > 0.98, "R² {}", r.r_squared);
        assert!(r.converged && !r.rank_deficient);
        assert!(r.model.peak_factor(600.0) < 0.0, "ISO-W sign: D must be negative");
        for c in &r.coefficients {
            assert!(c.lower.is_finite() && c.upper.is_finite() && c.lower < c.value && c.value < c.upper);
        }
        // Sensible widths: the signs of B, C, a, b are determined (half-width
        // below half the value), E is pinned to within ±1.
        for j in [0, 2, 3, 4] {
            let c = &r.coefficients[j];
            assert!(c.upper - c.value < 0.5 * c.value.abs(), "{}: bounds too wide", c.name);
        }
        assert!(r.coefficients[1].upper - r.coefficients[1].value < 1.0, "E: bounds too wide");
        // Sensible shape: stiffness and peak in the right range.
        let k = -r.model.cornering_stiffness(600.0);
        assert!((5_000.0..20_000.0).contains(&k), "cornering stiffness {k}");
        // Close to the true surface.
        let mut se = 0.0;
        for i in 0..alpha.len() {
            se += (r.model.eval(alpha[i], fz[i]) - mf_like(alpha[i], fz[i])).powi(2);
        }
        let rms = (se / alpha.len() as f64).sqrt();
        let peak = alpha.iter().zip(&fz).map(|(a, f)| mf_like(*a, *f).abs()).fold(0.0, f64::max);
        eprintln!("rms error against the true surface {rms:.2} N (peak |Fy| {peak:.0} N)");
        assert!(rms < 0.08 * peak, "rms model error {rms}");
        // JSON report.
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.contains("\"r_squared\"") && json.contains("\"big_b\""));
    }

    #[test]
    fn sign_flip_of_the_data_flips_the_peak_and_shift() {
        let (alpha, fz) = grid((-20..=20).map(|i| i as f64 * 0.5));
        let mut rng = Rng::derive(3, "baseline-flip");
        let fy: Vec<f64> = sample(&truth(), &alpha, &fz).iter().map(|y| y + 10.0 * rng.normal()).collect();
        let neg: Vec<f64> = fy.iter().map(|y| -y).collect();
        let p = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        let n = fit(&alpha, &fz, &neg, &FitOptions::default()).unwrap();
        assert!((p.sse - n.sse).abs() < 1e-6 * p.sse);
        let (pm, nm) = (p.model, n.model);
        for (x, y) in [(pm.big_b, nm.big_b), (pm.big_c, nm.big_c), (pm.big_e, nm.big_e)] {
            assert!((x - y).abs() < 1e-5 * x.abs().max(1.0));
        }
        for (x, y) in [(pm.a, -nm.a), (pm.b, -nm.b), (pm.c, -nm.c), (pm.d, -nm.d)] {
            assert!((x - y).abs() < 1e-5 * x.abs().max(1.0), "{x} vs {y}");
        }
    }

    #[test]
    fn five_thousand_points_converge() {
        let mut rng = Rng::derive(11, "baseline-speed");
        let m = truth();
        let n = 5000;
        let alpha: Vec<f64> = (0..n).map(|_| rng.range(0.0, 10.0).to_radians()).collect();
        let fz: Vec<f64> = (0..n).map(|_| rng.range(250.0, 1000.0)).collect();
        let fy: Vec<f64> = (0..n).map(|i| m.eval(alpha[i], fz[i]) + 10.0 * rng.normal()).collect();
        let t0 = Instant::now();
        let r = fit(&alpha, &fz, &fy, &FitOptions::default()).unwrap();
        let dt = t0.elapsed().as_secs_f64();
        eprintln!("5000 points: {dt:.3} s, {} starts, {} iterations in all", r.starts, r.total_iterations);
        print("5000 random points, σ = 10 N", &r);
        assert!(r.converged);
        let md = r.to_markdown();
        for key in
            ["| B (1/rad) |", "| E |", "| C |", "| a (1/N) |", "| b (N) |", "| d (N) |", "R-square", "RMSE"]
        {
            assert!(md.contains(key), "markdown lacks {key}:\n{md}");
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let o = FitOptions::default();
        let (alpha, fz) = grid((0..=10).map(|i| i as f64));
        let fy = sample(&truth(), &alpha, &fz);
        assert!(matches!(fit(&alpha[1..], &fz, &fy, &o), Err(FitError::LengthMismatch { .. })));
        assert!(matches!(fit(&alpha, &fz, &fy[..3], &o), Err(FitError::LengthMismatch { .. })));
        for field in 0..3 {
            for bad in [f64::NAN, f64::INFINITY] {
                let mut v = [alpha.clone(), fz.clone(), fy.clone()];
                v[field][5] = bad;
                let e = fit(&v[0], &v[1], &v[2], &o).unwrap_err();
                assert!(matches!(e, FitError::NonFinite { index: 5, .. }), "{e}");
            }
        }
        // Fewer points than parameters (and exactly as many: no dof left).
        for n in [0, 1, 6, 7] {
            assert!(matches!(fit(&alpha[..n], &fz[..n], &fy[..n], &o), Err(FitError::TooFewPoints { .. })));
        }
        // One load only / one slip angle only / constant force.
        let one_fz = vec![500.0; alpha.len()];
        assert!(matches!(fit(&alpha, &one_fz, &fy, &o), Err(FitError::Degenerate(_))));
        let zero_alpha = vec![0.0; alpha.len()];
        assert!(matches!(fit(&zero_alpha, &fz, &fy, &o), Err(FitError::Degenerate(_))));
        let flat = vec![3.0; alpha.len()];
        assert!(matches!(fit(&alpha, &fz, &flat, &o), Err(FitError::Degenerate(_))));
        let bad = FitOptions { confidence: 1.0, ..FitOptions::default() };
        assert!(matches!(fit(&alpha, &fz, &fy, &bad), Err(FitError::InvalidOptions(_))));
        // Garbage that is finite must not panic either.
        let mut rng = Rng::new(1);
        let junk: Vec<f64> = (0..alpha.len()).map(|_| rng.range(-1e6, 1e6)).collect();
        let _ = fit(&alpha, &fz, &junk, &o);
        let huge: Vec<f64> = alpha.iter().map(|a| a * 1e300).collect();
        let _ = fit(&huge, &fz, &fy, &o);
    }
}
