//! The Student-t quantile of the fit's confidence bounds.
//!
//! The distribution functions are statrs's. Its own quantile,
//! `StudentsT::inverse_cdf` (through `inv_beta_reg`), is not used: measured
//! against the Cornish–Fisher value it is off by 3e-8 (relative) at ν = 4583,
//! the rig fit's ν, by 3.5e-6 at ν = 1e5 and by 7 % at ν = 1e7 (p = 0.975),
//! and at ν = ∞ it does not return. So the quantile is inverted here: a
//! safeguarded Newton solve of statrs's upper tail, and above ν = 1e4 the
//! Cornish–Fisher expansion (Abramowitz & Stegun 26.7.5, truncation error
//! < 1e-15 there).

use statrs::distribution::{Continuous, ContinuousCDF, Normal, StudentsT};

/// Solves `sf(x) = q` for x ≥ 0 (q ∈ (0, ½]) by Newton steps safeguarded
/// with bisection; `sf` is decreasing with derivative −pdf.
fn invert_sf(q: f64, x0: f64, sf: impl Fn(f64) -> f64, pdf: impl Fn(f64) -> f64) -> f64 {
    let mut lo = 0.0;
    let mut hi = x0.max(1.0);
    let mut guard = 0;
    while sf(hi) > q && guard < 2000 {
        lo = hi;
        hi *= 2.0;
        guard += 1;
    }
    if !hi.is_finite() {
        return f64::INFINITY;
    }
    let mut x = if x0 > lo && x0 < hi { x0 } else { 0.5 * (lo + hi) };
    for _ in 0..200 {
        let f = sf(x) - q;
        if f == 0.0 {
            return x;
        }
        if f > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let d = pdf(x);
        let mut xn = if d > 0.0 { x + f / d } else { f64::NAN };
        if !(xn > lo && xn < hi) {
            xn = 0.5 * (lo + hi);
        }
        if (xn - x).abs() <= 1e-15 * x.abs().max(1e-300) || hi - lo <= 4.0 * f64::EPSILON * hi {
            return xn;
        }
        x = xn;
    }
    x
}

/// Cornish–Fisher expansion of the t quantile about the normal quantile z
/// (Abramowitz & Stegun 26.7.5).
fn t_expansion(z: f64, dof: f64) -> f64 {
    let z2 = z * z;
    let g1 = z * (z2 + 1.0) / 4.0;
    let g2 = z * ((5.0 * z2 + 16.0) * z2 + 3.0) / 96.0;
    let g3 = z * (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) / 384.0;
    let g4 = z * ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) / 92160.0;
    let v = 1.0 / dof;
    z + v * (g1 + v * (g2 + v * (g3 + v * g4)))
}

/// Quantile of Student's t distribution with `dof` degrees of freedom
/// (`dof` > 0, may be non-integer; `f64::INFINITY` gives the normal
/// quantile). Returns NaN on invalid input, ±∞ at p = 0 and 1.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if dof.is_nan() || dof <= 0.0 || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, dof);
    }
    if p == 0.5 {
        return 0.0;
    }
    let z = Normal::standard().inverse_cdf(p);
    if dof.is_infinite() || p == 1.0 {
        return z;
    }
    if dof > 1e4 {
        return t_expansion(z, dof);
    }
    let Ok(t) = StudentsT::new(0.0, 1.0, dof) else { return f64::NAN };
    let x0 = if dof >= 3.0 { t_expansion(z, dof) } else { z };
    invert_sf(1.0 - p, x0, |x| t.sf(x), |x| t.pdf(x))
}
