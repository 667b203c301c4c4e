//! The general Levenberg–Marquardt solver.

mod baseline {
    use itire::estimator::baseline::lm::{
        LeastSquaresProblem, LmOptions, central_difference_jacobian, levenberg_marquardt,
        parameter_covariance,
    };
    use itire::estimator::baseline::{FitError, PacejkaFit};
    use nalgebra::DMatrix;

    struct Rosenbrock;
    impl LeastSquaresProblem for Rosenbrock {
        fn n_params(&self) -> usize {
            2
        }
        fn n_residuals(&self) -> usize {
            2
        }
        fn residuals(&self, x: &[f64], out: &mut [f64]) {
            out[0] = 10.0 * (x[1] - x[0] * x[0]);
            out[1] = 1.0 - x[0];
        }
    }

    /// y = p0·exp(−p1·t) + p2 sampled on t ∈ [0, 10].
    struct Decay {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl LeastSquaresProblem for Decay {
        fn n_params(&self) -> usize {
            3
        }
        fn n_residuals(&self) -> usize {
            self.t.len()
        }
        fn residuals(&self, x: &[f64], out: &mut [f64]) {
            for (i, o) in out.iter_mut().enumerate() {
                *o = x[0] * (-x[1] * self.t[i]).exp() + x[2] - self.y[i];
            }
        }
    }

    /// Powell's singular function: the Jacobian is singular at the solution 0.
    struct Powell;
    impl LeastSquaresProblem for Powell {
        fn n_params(&self) -> usize {
            4
        }
        fn n_residuals(&self) -> usize {
            4
        }
        fn residuals(&self, x: &[f64], out: &mut [f64]) {
            out[0] = x[0] + 10.0 * x[1];
            out[1] = 5f64.sqrt() * (x[2] - x[3]);
            out[2] = (x[1] - 2.0 * x[2]).powi(2);
            out[3] = 10f64.sqrt() * (x[0] - x[3]).powi(2);
        }
    }

    /// A parameter with no influence.
    struct Dead;
    impl LeastSquaresProblem for Dead {
        fn n_params(&self) -> usize {
            2
        }
        fn n_residuals(&self) -> usize {
            3
        }
        fn residuals(&self, x: &[f64], out: &mut [f64]) {
            for (i, o) in out.iter_mut().enumerate() {
                *o = x[0] - i as f64;
            }
        }
    }

    /// Residuals are NaN for x < 0 (the solver must reject such steps).
    struct SqrtDomain;
    impl LeastSquaresProblem for SqrtDomain {
        fn n_params(&self) -> usize {
            1
        }
        fn n_residuals(&self) -> usize {
            2
        }
        fn residuals(&self, x: &[f64], out: &mut [f64]) {
            out[0] = x[0].sqrt() - 0.1;
            out[1] = 0.5 * (x[0].sqrt() - 0.1);
        }
    }

    #[test]
    fn rosenbrock_from_the_classic_start() {
        let sol = levenberg_marquardt(&Rosenbrock, &[-1.2, 1.0], &LmOptions::default()).unwrap();
        assert!(sol.converged, "{:?}", sol.termination);
        assert!((sol.x[0] - 1.0).abs() < 1e-8 && (sol.x[1] - 1.0).abs() < 1e-8, "{:?}", sol.x);
        assert!(sol.sse < 1e-20);
    }

    #[test]
    fn exponential_decay_noise_free() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.2).collect();
        let y = t.iter().map(|t| 5.0 * (-0.7 * t).exp() + 1.0).collect();
        let p = Decay { t, y };
        let sol = levenberg_marquardt(&p, &[1.0, 0.1, 0.0], &LmOptions::default()).unwrap();
        assert!(sol.converged, "{:?}", sol.termination);
        for (got, want) in sol.x.iter().zip([5.0, 0.7, 1.0]) {
            assert!((got - want).abs() < 1e-8 * want, "{got} vs {want}");
        }
    }

    #[test]
    fn powell_singular_at_solution() {
        // Convergence is only linear here (singular Jacobian at the solution),
        // so the relative criteria may not trigger; the cost must still vanish.
        let sol = levenberg_marquardt(&Powell, &[3.0, -1.0, 0.0, 1.0], &LmOptions::default()).unwrap();
        eprintln!("Powell: {:?} after {} iterations, SSE {:e}", sol.termination, sol.iterations, sol.sse);
        assert!(sol.sse < 1e-30, "{}", sol.sse);
        assert!(sol.x.iter().all(|v| v.abs() < 1e-3), "{:?}", sol.x);
    }

    #[test]
    fn nan_region_is_rejected_not_fatal() {
        let sol = levenberg_marquardt(&SqrtDomain, &[4.0], &LmOptions::default()).unwrap();
        assert!(sol.converged);
        assert!((sol.x[0] - 0.01).abs() < 1e-9, "{:?}", sol.x);
    }

    #[test]
    fn iteration_cap_is_reported_not_an_error() {
        let opts = LmOptions { max_iterations: 3, ..LmOptions::default() };
        let sol = levenberg_marquardt(&Rosenbrock, &[-1.2, 1.0], &opts).unwrap();
        assert!(!sol.converged);
        assert_eq!(sol.iterations, 3);
    }

    #[test]
    fn bad_problems_are_errors() {
        let o = LmOptions::default();
        assert!(matches!(levenberg_marquardt(&Dead, &[0.0, 0.0], &o), Err(FitError::Singular(_))));
        assert!(matches!(levenberg_marquardt(&Rosenbrock, &[1.0], &o), Err(FitError::InvalidOptions(_))));
        assert!(matches!(
            levenberg_marquardt(&Rosenbrock, &[f64::NAN, 1.0], &o),
            Err(FitError::NonFinite { .. })
        ));
        assert!(matches!(levenberg_marquardt(&SqrtDomain, &[-1.0], &o), Err(FitError::NonFinite { .. })));
        let bad = LmOptions { xtol: f64::NAN, ..LmOptions::default() };
        assert!(matches!(
            levenberg_marquardt(&Rosenbrock, &[0.0, 0.0], &bad),
            Err(FitError::InvalidOptions(_))
        ));
        // n < p
        assert!(matches!(
            levenberg_marquardt(&Decay { t: vec![0.0, 1.0], y: vec![1.0, 2.0] }, &[1.0, 1.0, 1.0], &o),
            Err(FitError::TooFewPoints { n: 2, p: 3 })
        ));
    }

    #[test]
    fn covariance_flags_unidentifiable_parameters() {
        // Columns 0 and 1 identical: neither is identifiable, column 2 is.
        // Column 2 is orthogonal to the others.
        let j = DMatrix::from_row_slice(4, 3, &[1.0, 1.0, 2.0, 2.0, 2.0, -1.0, 3.0, 3.0, 0.0, 4.0, 4.0, 0.0]);
        let c = parameter_covariance(&j, 1.0);
        assert_eq!(c.rank, 2);
        assert_eq!(c.unidentified, vec![true, true, false]);
        assert!(c.matrix[(0, 0)].is_infinite());
        assert!((c.matrix[(2, 2)] - 1.0 / 5.0).abs() < 1e-12);
        // Full rank: equals (JᵀJ)⁻¹·σ².
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0]);
        let c = parameter_covariance(&j, 2.0);
        let want = (j.transpose() * &j).try_inverse().unwrap() * 2.0;
        assert!((c.matrix - want).abs().max() < 1e-12);
    }

    /// Eq. 9 model as a generic problem (central differences) to check the
    /// analytic gradient of `PacejkaFit`.
    struct Eq9Fd {
        alpha: Vec<f64>,
        fz: Vec<f64>,
    }
    impl LeastSquaresProblem for Eq9Fd {
        fn n_params(&self) -> usize {
            7
        }
        fn n_residuals(&self) -> usize {
            self.alpha.len()
        }
        fn residuals(&self, x: &[f64], out: &mut [f64]) {
            let m = PacejkaFit::from_params(x).unwrap();
            for (i, o) in out.iter_mut().enumerate() {
                *o = m.eval(self.alpha[i], self.fz[i]);
            }
        }
        fn param_scale(&self, j: usize) -> f64 {
            [1.0, 1.0, 1.0, 1e-3, 100.0, 0.1, 10.0][j]
        }
    }

    #[test]
    fn analytic_gradient_matches_central_differences() {
        let m = PacejkaFit { big_b: 11.0, big_c: 1.4, big_e: -0.6, a: -6e-4, b: -300.0, c: 0.04, d: 12.0 };
        let mut alpha = Vec::new();
        let mut fz = Vec::new();
        for i in -8..=8 {
            for f in [250.0, 600.0, 1000.0] {
                alpha.push(i as f64 * 0.02);
                fz.push(f);
            }
        }
        let p = Eq9Fd { alpha: alpha.clone(), fz: fz.clone() };
        let mut jac = DMatrix::zeros(alpha.len(), 7);
        central_difference_jacobian(&p, &m.params(), &mut jac);
        for i in 0..alpha.len() {
            let g = m.gradient(alpha[i], fz[i]);
            for j in 0..7 {
                let tol = 1e-6 * (1.0 + g[j].abs());
                assert!((jac[(i, j)] - g[j]).abs() < tol, "row {i} col {j}: fd {} vs {}", jac[(i, j)], g[j]);
            }
        }
    }
}
