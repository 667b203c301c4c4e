//! Special functions and quantiles needed for confidence bounds.
//!
//! * `ln_gamma`: Lanczos (g = 7, 9 terms), |rel. error| ≲ 1e-15;
//! * [`reg_inc_beta`]: continued fraction (modified Lentz);
//! * [`reg_upper_gamma`]: series / continued fraction;
//! * [`normal_quantile`], [`student_t_quantile`]: safeguarded Newton inversion
//!   of the upper-tail probability; for ν > 1e4 the Cornish–Fisher expansion
//!   (Abramowitz & Stegun 26.7.5, truncation error < 1e-15 there) is used.

use std::f64::consts::PI;

const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// ln Γ(x) for x > 0 (NaN otherwise).
pub fn ln_gamma(x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 || !x.is_finite() {
        return f64::NAN;
    }
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = LANCZOS[0];
    let t = x + 7.5;
    for (i, &c) in LANCZOS.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Floor of the modified Lentz algorithm's C and D (keeps them off zero).
const TINY: f64 = 1e-300;

/// One term (a, b) of a continued fraction … + a/(b + …) in the modified
/// Lentz algorithm: updates C and D and returns the factor C·D by which the
/// running value changes.
fn lentz_step(a: f64, b: f64, c: &mut f64, d: &mut f64) -> f64 {
    *d = b + a * *d;
    if d.abs() < TINY {
        *d = TINY;
    }
    *c = b + a / *c;
    if c.abs() < TINY {
        *c = TINY;
    }
    *d = 1.0 / *d;
    *d * *c
}

/// Continued fraction for the incomplete beta function (modified Lentz).
fn beta_cf(x: f64, a: f64, b: f64) -> f64 {
    let qab = a + b;
    let qap = a + 1.0;
    let qam = a - 1.0;
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..100_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        // The even and the odd term of step m.
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), 1.0, &mut c, &mut d);
        let del = lentz_step(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), 1.0, &mut c, &mut d);
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// Regularised incomplete beta function I_x(a, b), a, b > 0, x ∈ [0, 1].
pub fn reg_inc_beta(x: f64, a: f64, b: f64) -> f64 {
    if !(a > 0.0 && b > 0.0 && (0.0..=1.0).contains(&x)) {
        return f64::NAN;
    }
    if x == 0.0 || x == 1.0 {
        return x;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (-x).ln_1p();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(x, a, b) / a
    } else {
        1.0 - front * beta_cf(1.0 - x, b, a) / b
    }
}

/// Regularised upper incomplete gamma Q(a, x), a > 0, x ≥ 0.
pub fn reg_upper_gamma(a: f64, x: f64) -> f64 {
    if !(a > 0.0 && x >= 0.0) {
        return f64::NAN;
    }
    if x == 0.0 {
        return 1.0;
    }
    if x.is_infinite() {
        return 0.0;
    }
    let ln_front = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // Series for P(a, x).
        let mut ap = a;
        let mut sum = 1.0 / a;
        let mut del = sum;
        for _ in 0..100_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        1.0 - sum * ln_front.exp()
    } else {
        // Continued fraction for Q(a, x) (modified Lentz).
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            let del = lentz_step(an, b, &mut c, &mut d);
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        ln_front.exp() * h
    }
}

/// Upper tail of the standard normal, 1 − Φ(z).
pub fn normal_sf(z: f64) -> f64 {
    if z.is_nan() {
        return f64::NAN;
    }
    let q = 0.5 * reg_upper_gamma(0.5, 0.5 * z * z);
    if z >= 0.0 { q } else { 1.0 - q }
}

/// Upper tail of Student's t with ν degrees of freedom, P(T > t).
/// ν = ∞ gives the normal tail.
pub fn student_t_sf(t: f64, dof: f64) -> f64 {
    if t.is_nan() || dof.is_nan() || dof <= 0.0 {
        return f64::NAN;
    }
    if dof.is_infinite() {
        return normal_sf(t);
    }
    if t.is_infinite() {
        return if t > 0.0 { 0.0 } else { 1.0 };
    }
    let x = dof / (dof + t * t);
    let half = 0.5 * reg_inc_beta(x, 0.5 * dof, 0.5);
    if t >= 0.0 { half } else { 1.0 - half }
}

fn student_t_pdf(t: f64, dof: f64) -> f64 {
    if dof.is_infinite() {
        return (-0.5 * t * t).exp() / (2.0 * PI).sqrt();
    }
    let ln_c = ln_gamma(0.5 * (dof + 1.0)) - ln_gamma(0.5 * dof) - 0.5 * (dof * PI).ln();
    (ln_c - 0.5 * (dof + 1.0) * (t * t / dof).ln_1p()).exp()
}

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

/// The quantile of a distribution symmetric about 0 where it needs no
/// inversion: NaN outside [0, 1], ±∞ at 0 and 1, 0 at ½, and below ½ the
/// mirror of `quantile(1 − p)`; `None` for p in (½, 1).
fn symmetric_quantile_edges(p: f64, quantile: impl Fn(f64) -> f64) -> Option<f64> {
    if !(0.0..=1.0).contains(&p) {
        Some(f64::NAN)
    } else if p == 0.0 {
        Some(f64::NEG_INFINITY)
    } else if p == 1.0 {
        Some(f64::INFINITY)
    } else if p < 0.5 {
        Some(-quantile(1.0 - p))
    } else if p == 0.5 {
        Some(0.0)
    } else {
        None
    }
}

/// Quantile of the standard normal distribution (NaN outside (0, 1),
/// ±∞ at 0 and 1).
pub fn normal_quantile(p: f64) -> f64 {
    if let Some(x) = symmetric_quantile_edges(p, normal_quantile) {
        return x;
    }
    let q = 1.0 - p;
    // Starting value: a logistic-type approximation, then Newton.
    let t = (-2.0 * q.ln()).sqrt();
    let x0 = t
        - (2.515_517 + 0.802_853 * t + 0.010_328 * t * t)
            / (1.0 + 1.432_788 * t + 0.189_269 * t * t + 0.001_308 * t * t * t);
    invert_sf(q, x0.max(0.0), normal_sf, |z| (-0.5 * z * z).exp() / (2.0 * PI).sqrt())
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
    if dof.is_nan() || dof <= 0.0 {
        return f64::NAN;
    }
    if let Some(x) = symmetric_quantile_edges(p, |q| student_t_quantile(q, dof)) {
        return x;
    }
    let z = normal_quantile(p);
    if dof.is_infinite() {
        return z;
    }
    if dof > 1e4 {
        return t_expansion(z, dof);
    }
    let x0 = if dof >= 3.0 { t_expansion(z, dof) } else { z };
    invert_sf(1.0 - p, x0, |t| student_t_sf(t, dof), |t| student_t_pdf(t, dof))
}
