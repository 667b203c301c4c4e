//! The Student-t quantile of the Pacejka-fit confidence bounds, against
//! table values and statrs's distribution function.

mod baseline {
    use itire::estimator::baseline::student_t_quantile;
    use statrs::distribution::{ContinuousCDF, StudentsT};

    fn close(got: f64, want: f64, tol: f64) {
        assert!((got - want).abs() <= tol, "got {got}, want {want} (tol {tol})");
    }

    #[test]
    fn t_quantile_brief_values() {
        close(student_t_quantile(0.975, 10.0), 2.228139, 1e-5);
        close(student_t_quantile(0.975, 30.0), 2.042272, 1e-5);
        close(student_t_quantile(0.975, f64::INFINITY), 1.959964, 1e-5);
        close(student_t_quantile(0.975, 1e9), 1.959964, 1e-5);
    }

    #[test]
    fn t_quantile_more_table_values() {
        // Standard tables (8-digit values from R's qt).
        close(student_t_quantile(0.975, 1.0), 12.706205, 1e-5);
        close(student_t_quantile(0.975, 2.0), 4.302653, 1e-6);
        close(student_t_quantile(0.975, 5.0), 2.570582, 1e-6);
        close(student_t_quantile(0.995, 5.0), 4.032143, 1e-6);
        close(student_t_quantile(0.95, 20.0), 1.724718, 1e-6);
        close(student_t_quantile(0.975, 100.0), 1.983972, 1e-6);
        close(student_t_quantile(0.975, 4993.0), 1.960439, 1e-5);
        close(student_t_quantile(0.75, 3.0), 0.764892, 1e-6);
        // Exact closed forms: ν = 1 is Cauchy, ν = 2 has t = (2p−1)/sqrt(2p(1−p)).
        for p in [0.6, 0.9, 0.99, 0.9999] {
            close(student_t_quantile(p, 1.0), (std::f64::consts::PI * (p - 0.5)).tan(), 1e-8 * (1.0 + p));
            let want = (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
            close(student_t_quantile(p, 2.0), want, 1e-9 * want.max(1.0));
        }
    }

    #[test]
    fn t_quantile_symmetry_and_edges() {
        close(student_t_quantile(0.025, 10.0), -2.228139, 1e-5);
        assert_eq!(student_t_quantile(0.5, 7.0), 0.0);
        assert!(student_t_quantile(1.0, 7.0).is_infinite());
        assert!(student_t_quantile(0.0, 7.0) == f64::NEG_INFINITY);
        assert!(student_t_quantile(1.5, 7.0).is_nan());
        assert!(student_t_quantile(0.9, 0.0).is_nan());
        assert!(student_t_quantile(0.9, f64::NAN).is_nan());
        assert!(student_t_quantile(f64::NAN, 3.0).is_nan());
    }

    #[test]
    fn t_quantile_continuous_across_the_expansion_threshold() {
        // Numerical inversion below ν = 1e4, Cornish–Fisher above.
        let a = student_t_quantile(0.975, 9999.0);
        let b = student_t_quantile(0.975, 10001.0);
        assert!(a > b && a - b < 1e-7, "{a} {b}");
        // Monotone decreasing in ν.
        let mut prev = f64::INFINITY;
        for nu in [1.0, 2.0, 3.0, 5.0, 8.0, 13.0, 30.0, 100.0, 1e3, 1e4, 1e5, 1e7] {
            let t = student_t_quantile(0.975, nu);
            assert!(t < prev, "ν = {nu}");
            prev = t;
        }
        // Round trip through the distribution function.
        for nu in [1.5, 4.0, 17.0, 250.0, 5000.0] {
            for p in [0.55, 0.8, 0.975, 0.999] {
                let t = student_t_quantile(p, nu);
                close(StudentsT::new(0.0, 1.0, nu).unwrap().cdf(t), p, 1e-12);
            }
        }
    }
}
