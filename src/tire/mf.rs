//! MF 6.1 / 6.2 steady-state equations (Pacejka 2012 4.E1–4.E78, as MFeval
//! `Solver.m` codes them, including its TNO-matching deviations from the book),
//! with the MF 5.2 / PAC2002 differences where the file asks for them.
//!
//! Axes ISO-W (x forward, y left, z up), SI units. Turn slip is off (ζi = 1),
//! LMUV defaults to 0 and Aμ = 1, as in MFeval.

use super::tir::{MfVersion, RelaxModel, Side, TireParams};
use std::f64::consts::{FRAC_2_PI, FRAC_PI_2, PI};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MfOptions {
    /// Use α* = tan(α)·sgn(Vcx) and γ* = sin(γ) (MFeval useMode +20). Off by
    /// default, as TNO MF-Tyre.
    pub alpha_star: bool,
    /// Clamp inputs to the file's FZ/KPU/ALP/CAM/PRES ranges, as MF-Tyre does.
    pub limit_checks: bool,
}

impl Default for MfOptions {
    fn default() -> Self {
        Self { alpha_star: false, limit_checks: true }
    }
}

/// One operating point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlipInput {
    pub fz: f64,
    pub kappa: f64,
    pub alpha: f64,
    pub gamma: f64,
    /// Longitudinal speed of the wheel centre Vcx [m/s].
    pub vx: f64,
    /// Inflation pressure \[Pa]; 0 or negative means INFLPRES.
    pub pressure: f64,
    /// Spin rate [rad/s] (used by the radius model; may be 0).
    pub omega: f64,
}

/// Which inputs were clamped to the file's ranges in one evaluation (bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clamped(pub u8);

impl Clamped {
    /// Fz above FZMAX (forces use FZMAX) or below FZMIN (moments use FZMIN).
    pub const FZ: u8 = 1;
    pub const KAPPA: u8 = 2;
    pub const ALPHA: u8 = 4;
    pub const GAMMA: u8 = 8;
    pub const PRESSURE: u8 = 16;

    pub fn any(self) -> bool {
        self.0 != 0
    }
    pub fn contains(self, flag: u8) -> bool {
        self.0 & flag != 0
    }
    pub fn fz(self) -> bool {
        self.contains(Self::FZ)
    }
    pub fn kappa(self) -> bool {
        self.contains(Self::KAPPA)
    }
    pub fn alpha(self) -> bool {
        self.contains(Self::ALPHA)
    }
    pub fn gamma(self) -> bool {
        self.contains(Self::GAMMA)
    }
    pub fn pressure(self) -> bool {
        self.contains(Self::PRESSURE)
    }
}

/// How often each input was clamped over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClampCounts {
    pub fz: u64,
    pub kappa: u64,
    pub alpha: u64,
    pub gamma: u64,
    pub pressure: u64,
}

impl ClampCounts {
    pub fn record(&mut self, c: Clamped) {
        self.fz += c.fz() as u64;
        self.kappa += c.kappa() as u64;
        self.alpha += c.alpha() as u64;
        self.gamma += c.gamma() as u64;
        self.pressure += c.pressure() as u64;
    }

    pub fn total(&self) -> u64 {
        self.fz + self.kappa + self.alpha + self.gamma + self.pressure
    }
}

/// Forces, moments and the derived quantities of one evaluation (ISO-W).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MfOutput {
    pub fx: f64,
    pub fy: f64,
    pub mz: f64,
    pub my: f64,
    pub mx: f64,
    /// Friction coefficients Dx/Fz and Dy/Fz.
    pub mu_x: f64,
    pub mu_y: f64,
    /// Slip stiffnesses Kxκ \[N] and Kyα [N/rad].
    pub kxk: f64,
    pub kya: f64,
    pub clamped: Clamped,
}

/// Regulariser of the book (4.E6a): keeps B = K/(C·D) finite at D = 0.
const EPS: f64 = 1e-6;

/// Sign with sgn(0) = +1, for the ε regularisers.
#[inline]
fn sgn1(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// MATLAB `sign`: sgn(0) = 0.
#[inline]
fn msign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// cos(atan(x)) without the transcendental calls.
#[inline]
fn cos_atan(x: f64) -> f64 {
    1.0 / (1.0 + x * x).sqrt()
}

/// The Magic Formula sine curve D·sin(C·atan(Bx − E(Bx − atan Bx))), without D.
#[inline]
fn mf_sin(b: f64, c: f64, e: f64, x: f64) -> f64 {
    let bx = b * x;
    // E = 0 is common; skipping the inner atan is exact.
    if e == 0.0 && c == 1.0 {
        return bx / (1.0 + bx * bx).sqrt(); // sin(atan x)
    }
    let arg = if e != 0.0 { bx - e * (bx - bx.atan()) } else { bx };
    (c * arg.atan()).sin()
}

#[inline]
fn mf_cos(b: f64, c: f64, e: f64, x: f64) -> f64 {
    let bx = b * x;
    if e == 0.0 && c == 1.0 {
        return cos_atan(bx);
    }
    let arg = if e != 0.0 { bx - e * (bx - bx.atan()) } else { bx };
    (c * arg.atan()).cos()
}

/// Pure lateral force and the terms Mz re-uses.
#[derive(Debug, Clone, Copy)]
struct Fy0 {
    fy0: f64,
    muy: f64,
    kya: f64,
    shy: f64,
    svy: f64,
    by: f64,
    cy: f64,
    /// Kyα at γ = 0 when it came for free (PKY5 = 0), else NaN.
    kya_g0: f64,
}

/// Inputs after limits and low-speed handling, shared by the sub-models.
#[derive(Debug, Clone, Copy)]
struct State {
    fz: f64,
    dfz: f64,
    dpi: f64,
    alpha_s: f64,
    vcx: f64,
    /// Smooth low-speed reduction of shifts, t and Mzr (1 above VXLOW).
    red: f64,
    lmuy: f64,
}

#[derive(Debug, Clone)]
pub struct MagicFormula {
    pub params: TireParams,
    pub options: MfOptions,
}

/// A tire as mounted on one side of a car on a road: its Magic Formula with
/// the road's friction scale applied (LMUX, LMUY) and whether it runs
/// mirrored relative to its file.
#[derive(Debug, Clone)]
pub struct MountedTire {
    pub mf: MagicFormula,
    pub mirrored: bool,
}

impl MountedTire {
    pub fn new(params: &TireParams, side: Side, friction_scale: f64, options: MfOptions) -> MountedTire {
        let mut p = params.clone();
        p.scale_friction(friction_scale);
        MountedTire { mf: MagicFormula::new(p, options), mirrored: params.needs_mirror(side) }
    }
}

impl MagicFormula {
    pub fn new(params: TireParams, options: MfOptions) -> Self {
        Self { params, options }
    }

    /// Pressure to use: the input, or INFLPRES when ≤ 0, clamped when limit
    /// checks are on. Returns (p, clamped).
    #[inline]
    fn pressure(&self, p_in: f64) -> (f64, bool) {
        let p = if p_in > 0.0 { p_in } else { self.params.inflpres };
        if self.options.limit_checks {
            let c = limit(p, self.params.c.presmin, self.params.c.presmax);
            (c, c != p)
        } else {
            (p, false)
        }
    }

    #[inline]
    fn dpi(&self, p: f64) -> f64 {
        let p0 = self.params.nompres;
        if p0 > 0.0 { (p - p0) / p0 } else { 0.0 }
    }

    #[inline]
    fn fz0_prime(&self) -> f64 {
        self.params.c.lfzo * self.params.fnomin
    }

    /// γ* = sin γ with the alpha_star option, else γ.
    #[inline]
    fn gamma_star(&self, gamma: f64) -> f64 {
        if self.options.alpha_star { gamma.sin() } else { gamma }
    }

    /// Kyα (4.E25) for the given Fz, dpi and γ*.
    #[inline]
    fn kya(&self, fz: f64, dpi: f64, gamma_s: f64) -> f64 {
        let (base, _) = self.kya_base(fz, dpi, gamma_s);
        base * (1.0 - self.params.c.pky3 * gamma_s.abs())
    }

    /// Kyα without its (1 − PKY3·|γ*|) factor, and whether that base is also
    /// the γ = 0 value (true when PKY5 = 0).
    #[inline]
    fn kya_base(&self, fz: f64, dpi: f64, gamma_s: f64) -> (f64, bool) {
        let c = &self.params.c;
        let fz0p = self.fz0_prime();
        let den = (c.pky2 + c.pky5 * gamma_s * gamma_s) * (1.0 + c.ppy2 * dpi);
        // fz/0 → atan(±∞) = ±π/2 is the limit; 0/0 only at Fz = 0 where Kyα = 0.
        let ratio = if den != 0.0 {
            (fz / fz0p) / den
        } else if fz > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        // sin(2·atan r) = 2r/(1 + r²) for the usual PKY4 = 2 (→ 0 as r → ∞).
        let shape = if c.pky4 == 2.0 {
            if ratio.is_finite() { 2.0 * ratio / (1.0 + ratio * ratio) } else { 0.0 }
        } else {
            (c.pky4 * ratio.atan()).sin()
        };
        (c.pky1 * fz0p * (1.0 + c.ppy1 * dpi) * shape * c.lky, c.pky5 == 0.0)
    }

    /// Kxκ (4.E15).
    #[inline]
    fn kxk(&self, fz: f64, dfz: f64, dpi: f64) -> f64 {
        let c = &self.params.c;
        let e = if c.pkx3 != 0.0 { (c.pkx3 * dfz).exp() } else { 1.0 };
        fz * (c.pkx1 + c.pkx2 * dfz) * e * (1.0 + c.ppx1 * dpi + c.ppx2 * dpi * dpi) * c.lkx
    }

    /// Pure lateral force Fy0 (4.E19–4.E30; MF 5.2 SHy with PHY3).
    #[inline]
    fn fy0(&self, s: &State, gamma_s: f64, kya_known: f64) -> Fy0 {
        let c = &self.params.c;
        let (fz, dfz, dpi) = (s.fz, s.dfz, s.dpi);
        let gy = gamma_s * c.lgay;
        let (kya, kya_g0) = if kya_known.is_nan() {
            let (base, shared) = self.kya_base(fz, dpi, gy);
            (base * (1.0 - c.pky3 * gy.abs()), if shared { base } else { f64::NAN })
        } else {
            (kya_known, kya_known)
        };
        let svyg = fz * (c.pvy3 + c.pvy4 * dfz) * gy * c.lkyc * s.lmuy;
        let shy = if self.params.version == MfVersion::Mf52 {
            (c.phy1 + c.phy2 * dfz) * c.lhy + c.phy3 * gy * c.lkyc
        } else {
            let kyg0 = fz * (c.pky6 + c.pky7 * dfz) * (1.0 + c.ppy5 * dpi) * c.lkyc;
            (c.phy1 + c.phy2 * dfz) * c.lhy + (kyg0 * gy - svyg) / (kya + EPS * sgn1(kya))
        } * s.red;
        let svy = (fz * (c.pvy1 + c.pvy2 * dfz) * c.lvy * s.lmuy + svyg) * s.red;
        let alphay = s.alpha_s + shy;
        let cy = c.pcy1 * c.lcy;
        let mut muy = (c.pdy1 + c.pdy2 * dfz)
            * (1.0 + c.ppy3 * dpi + c.ppy4 * dpi * dpi)
            * (1.0 - c.pdy3 * gy * gy)
            * s.lmuy;
        let dy = muy * fz;
        let mut ey = (c.pey1 + c.pey2 * dfz)
            * (1.0 + c.pey5 * gy * gy - (c.pey3 + c.pey4 * gy) * sgn1(alphay))
            * c.ley;
        if self.options.limit_checks && ey > 1.0 {
            ey = 1.0;
        }
        let by = kya / (cy * dy + EPS * sgn1(dy));
        let mut fy0 = dy * mf_sin(by, cy, ey, alphay) + svy;
        if self.options.alpha_star && s.vcx < 0.0 {
            fy0 = -fy0;
        }
        if fz == 0.0 {
            muy = 0.0;
        }
        Fy0 { fy0, muy, kya, shy, svy, by, cy, kya_g0 }
    }

    /// Steady-state forces. `mirrored` is true for a tire mounted on the side
    /// opposite to the file's TYRESIDE (α → −α, γ → −γ; Fy, Mx, Mz negated).
    ///
    /// κ and α are used as given (e.g. the lagged slips of [`super::SlipLag`]),
    /// so a wheel at rest can still develop force from its tread deflection.
    /// Below VXLOW (with limit checks) the shifts, the trail and the residual
    /// torque fade out smoothly as in MFeval, so nothing acts at zero slip and
    /// zero speed. For MFeval's steady-state slip reduction at low speed use
    /// [`MagicFormula::low_speed_slip`] first.
    pub fn eval(&self, input: &SlipInput, mirrored: bool) -> MfOutput {
        self.eval_inner(input, mirrored).0
    }

    /// [`Self::eval`] plus the pure-slip Fx0 and Fy0 (mirrored like Fy).
    #[inline(always)]
    fn eval_inner(&self, input: &SlipInput, mirrored: bool) -> (MfOutput, f64, f64) {
        let prm = &self.params;
        let c = &prm.c;
        let lc = self.options.limit_checks;
        let mut clamped = 0u8;

        // Fz < 0 (wheel off the ground) is no load; NaN too.
        let fz_u = if input.fz > 0.0 { input.fz } else { 0.0 };
        let (mut alpha, mut gamma) = (input.alpha, input.gamma);
        if mirrored {
            alpha = -alpha;
            gamma = -gamma;
        }
        let mut kappa = input.kappa;
        let vcx = input.vx;
        let (p, p_clamped) = self.pressure(input.pressure);
        if p_clamped {
            clamped |= Clamped::PRESSURE;
        }

        let mut fz = fz_u;
        let mut fz_mz = fz_u; // Mz uses FZMIN as lower limit (MFeval Fz_lowLimit)
        let mut red = 1.0;
        if lc {
            let a = limit(alpha, c.alpmin, c.alpmax);
            if a != alpha {
                clamped |= Clamped::ALPHA;
                alpha = a;
            }
            let g = limit(gamma, c.cammin, c.cammax);
            if g != gamma {
                clamped |= Clamped::GAMMA;
                gamma = g;
            }
            let k = limit(kappa, c.kpumin, c.kpumax);
            if k != kappa {
                clamped |= Clamped::KAPPA;
                kappa = k;
            }
            if fz > prm.fzmax {
                clamped |= Clamped::FZ;
                fz = prm.fzmax;
            }
            fz_mz = fz;
            if fz < prm.fzmin {
                clamped |= Clamped::FZ;
                fz_mz = if fz_u > 0.0 { prm.fzmin } else { 0.0 };
            }
            if vcx.abs() <= prm.vxlow && prm.vxlow > 0.0 {
                red = 1.0 - 0.5 * (1.0 + (PI * vcx / prm.vxlow).cos());
            }
        }

        let fz0 = prm.fnomin;
        let fz0p = self.fz0_prime();
        let dfz = (fz - fz0p) / fz0p;
        let dpi = self.dpi(p);
        let r0 = prm.unloaded_radius;

        let tan_a = alpha.tan();
        let (alpha_s, gamma_s) =
            if self.options.alpha_star { (tan_a * msign(vcx), gamma.sin()) } else { (alpha, gamma) };
        // 5.2 camber scalings (1 in 6.x files).
        let gx = gamma * c.lgax;
        let gx_s = gamma_s * c.lgax;
        let gy_s = gamma_s * c.lgay;
        let gz = gamma * c.lgaz;
        let gz_s = gamma_s * c.lgaz;

        // Friction decay with slip speed (LMUV, 4.E7); Aμ = 1 so λ' = λ*.
        let (lmux, lmuy) = if c.lmuv != 0.0 {
            let vs = vcx.abs() * (kappa * kappa + tan_a * tan_a).sqrt();
            let f = 1.0 / (1.0 + c.lmuv * vs / prm.longvl);
            (c.lmux * f, c.lmuy * f)
        } else {
            (c.lmux, c.lmuy)
        };

        let st = State { fz, dfz, dpi, alpha_s, vcx, red, lmuy };

        // ---- Pure longitudinal Fx0 (4.E9–4.E18)
        let cx = c.pcx1 * c.lcx;
        let mut mux = (c.pdx1 + c.pdx2 * dfz)
            * (1.0 + c.ppx3 * dpi + c.ppx4 * dpi * dpi)
            * (1.0 - c.pdx3 * gx * gx)
            * lmux;
        if fz == 0.0 {
            mux = 0.0;
        }
        let dx = mux * fz;
        let kxk = self.kxk(fz, dfz, dpi);
        let bx = kxk / (cx * dx + EPS * sgn1(dx));
        let shx = (c.phx1 + c.phx2 * dfz) * c.lhx * red;
        let svx = fz * (c.pvx1 + c.pvx2 * dfz) * c.lvx * lmux * red;
        let kx = kappa + shx;
        let mut ex = (c.pex1 + c.pex2 * dfz + c.pex3 * dfz * dfz) * (1.0 - c.pex4 * msign(kx)) * c.lex;
        if lc && ex > 1.0 {
            ex = 1.0;
        }
        let mut fx0 = dx * mf_sin(bx, cx, ex, kx) + svx;
        if vcx < 0.0 {
            fx0 = -fx0;
        }

        // ---- Pure lateral Fy0
        let f = self.fy0(&st, gamma_s, f64::NAN);
        let (muy, kya) = (f.muy, f.kya);

        // ---- Combined Fx (4.E50–4.E57)
        let mut exa = c.rex1 + c.rex2 * dfz;
        if lc && exa > 1.0 {
            exa = 1.0;
        }
        let bxa = (c.rbx1 + c.rbx3 * gx_s * gx_s) * cos_atan(c.rbx2 * kappa) * c.lxal;
        let gxa0 = if c.rhx1 != 0.0 { mf_cos(bxa, c.rcx1, exa, c.rhx1) } else { 1.0 };
        let gxa = mf_cos(bxa, c.rcx1, exa, alpha_s + c.rhx1) / guard(gxa0);
        let fx = gxa * fx0;

        // ---- Combined Fy (4.E58–4.E67)
        let dvyk = muy * fz * (c.rvy1 + c.rvy2 * dfz + c.rvy3 * gy_s) * cos_atan(c.rvy4 * alpha_s);
        let svyk =
            if dvyk != 0.0 { dvyk * (c.rvy5 * (c.rvy6 * kappa).atan()).sin() * c.lvyka * red } else { 0.0 };
        let shyk = c.rhy1 + c.rhy2 * dfz;
        let mut eyk = c.rey1 + c.rey2 * dfz;
        if lc && eyk > 1.0 {
            eyk = 1.0;
        }
        let byk = (c.rby1 + c.rby4 * gy_s * gy_s) * cos_atan(c.rby2 * (alpha_s - c.rby3)) * c.lyka;
        let gyk0 = if shyk != 0.0 { mf_cos(byk, c.rcy1, eyk, shyk) } else { 1.0 };
        let gyk = mf_cos(byk, c.rcy1, eyk, kappa + shyk) / guard(gyk0);
        let fy = gyk * f.fy0 + svyk;

        // ---- Aligning moment Mz (4.E31–4.E49, 4.E71–4.E78 as MFeval)
        let kya_p = kya + EPS * sgn1(kya);
        let sht = c.qhz1 + c.qhz2 * dfz + (c.qhz3 + c.qhz4 * dfz) * gz_s;
        let alphar = alpha_s + f.shy + f.svy / kya_p;
        let alphat = alpha_s + sht;
        let dt = (c.qdz1 + c.qdz2 * dfz)
            * (1.0 - c.ppz1 * dpi)
            * (1.0 + c.qdz3 * gz + c.qdz4 * gz * gz)
            * fz_mz
            * (r0 / fz0p)
            * c.ltr;
        let bt =
            (c.qbz1 + c.qbz2 * dfz + c.qbz3 * dfz * dfz) * (1.0 + c.qbz4 * gz + c.qbz5 * gz.abs()) * c.lky
                / lmuy;
        let ct = c.qcz1;
        let et0 = c.qez1 + c.qez2 * dfz + c.qez3 * dfz * dfz;
        let qez45 = c.qez4 + c.qez5 * gz_s;
        let mut et = if et0 != 0.0 && qez45 != 0.0 {
            et0 * (1.0 + qez45 * FRAC_2_PI * (bt * ct * alphat).atan())
        } else {
            et0
        };
        if lc && et > 1.0 {
            et = 1.0;
        }
        let dr0 = fz_mz
            * r0
            * ((c.qdz6 + c.qdz7 * dfz) * c.lres
                + ((c.qdz8 + c.qdz9 * dfz) * (1.0 + c.ppz2 * dpi) + (c.qdz10 + c.qdz11 * dfz) * gz_s.abs())
                    * gz_s
                    * c.lkzc)
            * lmuy
            * msign(vcx);
        let dr = if dr0 == 0.0 {
            0.0
        } else if !self.options.alpha_star && alpha.abs() < FRAC_PI_2 {
            dr0 * cos_from_tan(tan_a)
        } else {
            dr0 * alpha_s.cos()
        };
        let br = c.qbz9 * c.lky / lmuy + c.qbz10 * f.by * f.cy;
        // cos(α'), α' = acos(Vcx/(Vc + ε)) (4.E6), Vcy = tan(α)·|Vcx|.
        let vc = vcx.abs() * (1.0 + tan_a * tan_a).sqrt();
        let cos_ap = vcx / (vc + EPS);
        let kr = kxk / kya_p * kappa;
        let kr2 = kr * kr;
        let tan_t = if alphat == alpha { tan_a } else { alphat.tan() };
        let alphat_eq = (tan_t * tan_t + kr2).sqrt().atan() * msign(alphat);
        let alphar_eq = (alphar.tan().powi(2) + kr2).sqrt().atan() * msign(alphar);
        let s_arm = r0 * (c.ssz1 + c.ssz2 * (fy / fz0) + (c.ssz3 + c.ssz4 * dfz) * gz) * c.ls;
        let mzr = dr * cos_atan(br * alphar_eq) * red;
        let t = dt * mf_cos(bt, ct, et, alphat_eq) * cos_ap * c.lfzo * red;
        let mz = if prm.version == MfVersion::Mf52 {
            -t * (fy - svyk) + mzr + s_arm * fx
        } else {
            // Fy' = Gyκ·Fy0(γ = 0) (4.E74).
            let fy0_g0 = if gamma_s == 0.0 { f.fy0 } else { self.fy0(&st, 0.0, f.kya_g0).fy0 };
            -t * (gyk * fy0_g0) + mzr + s_arm * fx
        };

        // ---- Overturning moment Mx (TNO equation manual, as MFeval)
        let mx = self.mx(fz, gamma, dpi, fy);

        // ---- Rolling resistance My (paper A48 / MF 5.2 manual, as MFeval)
        let my = self.my(fz_u, input.kappa, gamma, vcx, p, fx);

        let mu_y = if lc { muy.abs() } else { muy };
        let m = if mirrored { -1.0 } else { 1.0 };
        let out = MfOutput {
            fx,
            fy: m * fy,
            mz: m * mz,
            my,
            mx: m * mx,
            mu_x: mux,
            mu_y,
            kxk,
            kya,
            clamped: Clamped(clamped),
        };
        (out, fx0, m * f.fy0)
    }

    #[inline]
    fn mx(&self, fz: f64, gamma: f64, dpi: f64, fy: f64) -> f64 {
        let prm = &self.params;
        let c = &prm.c;
        let any_a = c.qsx1 != 0.0
            || c.qsx2 != 0.0
            || c.qsx3 != 0.0
            || c.qsx4 != 0.0
            || c.qsx5 != 0.0
            || c.qsx6 != 0.0
            || c.qsx7 != 0.0
            || c.qsx8 != 0.0
            || c.qsx9 != 0.0
            || c.qsx10 != 0.0
            || c.qsx11 != 0.0;
        let any_b = c.qsx12 != 0.0 || c.qsx13 != 0.0 || c.qsx14 != 0.0;
        if !any_a && !any_b {
            return 0.0;
        }
        // Below FZMIN MFeval fades Mx with (Fz/FZMIN)².
        let fz = if fz < prm.fzmin && prm.fzmin > 0.0 { fz * (fz / prm.fzmin).powi(2) } else { fz };
        let r0 = prm.unloaded_radius;
        let fz0 = prm.fnomin;
        let fzn = fz / fz0;
        let fyn = fy / fz0;
        let mut core = c.qsx1 * c.lvmx - c.qsx2 * gamma * (1.0 + c.ppmx1 * dpi) + c.qsx3 * fyn;
        if c.qsx4 != 0.0 {
            let arg = c.qsx7 * gamma + if c.qsx8 != 0.0 { c.qsx8 * (c.qsx9 * fyn).atan() } else { 0.0 };
            if arg != 0.0 {
                core += c.qsx4 * (c.qsx5 * ((c.qsx6 * fzn).powi(2)).atan()).cos() * arg.sin();
            }
        }
        if c.qsx10 != 0.0 {
            core += c.qsx10 * (c.qsx11 * fzn).atan() * gamma;
        }
        if any_a && any_b {
            // Besselink draft eq. (49), which MFeval found to match TNO.
            r0 * fz * c.lmx * (core - c.qsx12 * gamma * gamma.abs())
                + r0 * fy * c.lmx * (c.qsx13 + c.qsx14 * gamma.abs())
        } else {
            r0 * fz * c.lmx * core
                + r0 * c.lmx * (fy * (c.qsx13 + c.qsx14 * gamma.abs()) - fz * c.qsx12 * gamma * gamma.abs())
        }
    }

    #[inline]
    fn my(&self, fz_u: f64, kappa_u: f64, gamma: f64, vcx: f64, p: f64, fx: f64) -> f64 {
        let prm = &self.params;
        let c = &prm.c;
        if (c.qsy1 == 0.0
            && c.qsy2 == 0.0
            && c.qsy3 == 0.0
            && c.qsy4 == 0.0
            && c.qsy5 == 0.0
            && c.qsy6 == 0.0)
            || fz_u == 0.0
            || vcx == 0.0
        {
            return 0.0;
        }
        let fz = if fz_u < prm.fzmin && prm.fzmin > 0.0 { fz_u * (fz_u / prm.fzmin) } else { fz_u };
        let r0 = prm.unloaded_radius;
        let fz0 = prm.fnomin;
        let vn = vcx / prm.longvl;
        let base = c.qsy1 + c.qsy2 * (fx / fz0) + c.qsy3 * vn.abs() + c.qsy4 * vn.powi(4);
        let mut my = if prm.version == MfVersion::Mf52 {
            -r0 * fz * c.lmy * base
        } else {
            let pr = if prm.nompres > 0.0 { p / prm.nompres } else { 1.0 };
            let load = if c.qsy7 != 0.0 { (fz / fz0).powf(c.qsy7) } else { 1.0 };
            let press = if c.qsy8 != 0.0 && pr != 1.0 { pr.powf(c.qsy8) } else { 1.0 };
            -r0 * fz0 * c.lmy * (base + (c.qsy5 + c.qsy6 * fz / fz0) * gamma * gamma) * load * press
        };
        if vcx < 0.0 {
            my = -my;
        }
        // MFeval's low-speed shaping around the locked wheel (κ ≈ −1): My
        // fades to 0 at κ = −1 and changes sign when the wheel spins backwards.
        if prm.vxlow > 0.0 {
            let high = prm.vxlow / vcx.abs() - 1.0;
            let low = -1.0 - prm.vxlow - high;
            if kappa_u >= low && kappa_u <= high {
                let y = FRAC_PI_2 * (kappa_u + 1.0) / (high + 1.0);
                my *= y.sin();
            }
            if kappa_u < low {
                my = -my;
            }
        }
        my
    }

    /// MFeval's steady-state slip reduction below VXLOW (limit checks on):
    /// κ·|Vcx|/VXLOW and α·(|Vcx| + |Vsy|)/VXLOW, so a steady-state query at
    /// standstill gives no force. Use for one-off operating points (the CLI);
    /// not on lagged slips in a simulation, where it would stop a car starting.
    pub fn low_speed_slip(&self, input: &SlipInput) -> SlipInput {
        let vxlow = self.params.vxlow;
        let mut out = *input;
        if !self.options.limit_checks || vxlow <= 0.0 {
            return out;
        }
        let vcx = input.vx;
        if vcx.abs() <= vxlow {
            out.kappa *= vcx.abs() / vxlow;
        }
        let speed_sum = vcx.abs() + (input.alpha.tan() * vcx).abs();
        if speed_sum < vxlow {
            out.alpha *= speed_sum / vxlow;
        }
        out
    }

    /// Pure-slip forces (Fx0, Fy0) at this point, before the combined-slip
    /// weighting (same limits, low-speed fading and mirroring as [`Self::eval`]).
    pub fn pure_slip(&self, input: &SlipInput, mirrored: bool) -> (f64, f64) {
        let (_, fx0, fy0) = self.eval_inner(input, mirrored);
        (fx0, fy0)
    }

    /// Relaxation lengths (σκ, σα) \[m] at this load, pressure and camber.
    pub fn relaxation_lengths(&self, fz: f64, pressure: f64, gamma: f64) -> (f64, f64) {
        let prm = &self.params;
        let c = &prm.c;
        let mut fz = if fz > 0.0 { fz } else { 0.0 };
        let mut gamma = gamma;
        if self.options.limit_checks {
            fz = fz.min(prm.fzmax);
            gamma = limit(gamma, c.cammin, c.cammax);
        }
        let (p, _) = self.pressure(pressure);
        let fz0p = self.fz0_prime();
        let dfz = (fz - fz0p) / fz0p;
        let dpi = self.dpi(p);
        match prm.relax {
            RelaxModel::Ptx => {
                let r0 = prm.unloaded_radius;
                let sk = (c.ptx1 + c.ptx2 * dfz) * (-c.ptx3 * dfz).exp() * c.lsgkp * r0 * fz / prm.fnomin;
                let sa = c.pty1
                    * (2.0 * (fz / (c.pty2 * fz0p)).atan()).sin()
                    * (1.0 - c.pky3 * gamma.abs())
                    * r0
                    * c.lfzo
                    * c.lsgal;
                (sk.abs(), sa.abs())
            }
            RelaxModel::Structural => {
                let kxk = self.kxk(fz, dfz, dpi);
                let kya = self.kya(fz, dpi, self.gamma_star(gamma) * c.lgay);
                let cxs = c.longitudinal_stiffness
                    * (1.0 + c.pcfx1 * dfz + c.pcfx2 * dfz * dfz)
                    * (1.0 + c.pcfx3 * dpi);
                let cys =
                    c.lateral_stiffness * (1.0 + c.pcfy1 * dfz + c.pcfy2 * dfz * dfz) * (1.0 + c.pcfy3 * dpi);
                let sk = if cxs.abs() > 1e-9 { (kxk / cxs).abs() } else { 0.0 };
                let sa = if cys.abs() > 1e-9 { (kya / cys).abs() } else { 0.0 };
                (sk, sa)
            }
        }
    }

    /// Contact patch half-length a and half-width b \[m] (Besselink 2010 eqs.
    /// 9–10 for MF 6.x; MF 5.2: Q_A1/Q_A2 and b = WIDTH/2).
    pub fn contact_patch(&self, fz: f64, pressure: f64) -> (f64, f64) {
        let prm = &self.params;
        let c = &prm.c;
        let (p, _) = self.pressure(pressure);
        let r0 = prm.unloaded_radius;
        let w = prm.width;
        let ncz = prm.vertical_stiffness * (1.0 + prm.pfz1 * self.dpi(p));
        let mut fz = if fz > 0.0 { fz } else { 0.0 };
        // Bottoming: the patch stops growing once the rim is reached.
        if ncz > 0.0 && r0 - fz / ncz - (prm.rim_radius + c.bottom_offst) < 0.0 {
            fz = ((r0 - prm.rim_radius - c.bottom_offst) * ncz).max(0.0);
        }
        let mf52_length = |fz: f64| {
            let (mut qa1, mut qa2) = (c.q_a1, c.q_a2);
            if qa1 == 0.0 && qa2 == 0.0 {
                // MFeval's empirical default.
                let y = (r0 * (prm.vertical_stiffness / prm.fnomin)).log10();
                qa1 = -0.0388 * y.powi(3) + 0.2509 * y * y - 0.6283 * y + 0.6279;
                qa2 = 1.693 * qa1 * qa1;
            }
            let f = fz / prm.fnomin;
            r0 * (qa2 * f + qa1 * f.sqrt())
        };
        if prm.version == MfVersion::Mf52 {
            return (mf52_length(fz), w / 2.0);
        }
        let x = if ncz > 0.0 { fz / (ncz * r0) } else { 0.0 };
        let a = if prm.q_ra1 == 0.0 && prm.q_ra2 == 0.0 {
            mf52_length(fz)
        } else {
            r0 * (prm.q_ra2 * x + prm.q_ra1 * x.sqrt())
        };
        let b = if prm.q_rb1 == 0.0 && prm.q_rb2 == 0.0 {
            w / 2.0
        } else {
            w * (prm.q_rb2 * x + prm.q_rb1 * x.cbrt())
        };
        (a, b)
    }

    /// Effective rolling radius Re \[m] at this load, spin and pressure
    /// (Besselink 2010 eqs. 1 and 7).
    pub fn effective_rolling_radius(&self, fz: f64, omega: f64, pressure: f64) -> f64 {
        let prm = &self.params;
        let c = &prm.c;
        let (p, _) = self.pressure(pressure);
        let r0 = prm.unloaded_radius;
        let fz0 = prm.fnomin;
        let fz = if fz > 0.0 { fz } else { 0.0 };
        let r_omega = r0 * (c.q_re0 + c.q_v1 * (omega * r0 / prm.longvl).powi(2));
        let cz = prm.vertical_stiffness * (1.0 + prm.pfz1 * self.dpi(p));
        if cz <= 0.0 {
            return r_omega;
        }
        r_omega - (fz0 / cz) * (c.dreff * (c.breff * fz / fz0).atan() + c.freff * fz / fz0)
    }

    /// Free-rolling vertical deflection ρ \[m] at load `fz` (MF 6.1 vertical
    /// model, Fx = Fy = 0; 6.2's camber terms are not modelled).
    pub fn deflection(&self, fz: f64, omega: f64, pressure: f64) -> f64 {
        let prm = &self.params;
        let c = &prm.c;
        let fz = if fz > 0.0 { fz } else { return 0.0 };
        let (p, _) = self.pressure(pressure);
        let r0 = prm.unloaded_radius;
        let fz0 = prm.fnomin;
        let ext = (1.0 + prm.q_v2 * (r0 / prm.longvl) * omega.abs()) * (1.0 + prm.pfz1 * self.dpi(p)) * fz0;
        if ext <= 0.0 {
            return 0.0;
        }
        let qfz1 = self.q_fz1();
        let rhs = fz / ext;
        let x = if c.q_fz2.abs() < 1e-12 {
            if qfz1 > 0.0 { rhs / qfz1 } else { 0.0 }
        } else {
            let disc = qfz1 * qfz1 + 4.0 * c.q_fz2 * rhs;
            if disc < 0.0 { 0.0 } else { (-qfz1 + disc.sqrt()) / (2.0 * c.q_fz2) }
        };
        (x * r0).max(0.0)
    }

    /// Vertical force \[N] at deflection `rho` (inverse of [`Self::deflection`]).
    pub fn vertical_force(&self, rho: f64, omega: f64, pressure: f64) -> f64 {
        let prm = &self.params;
        if rho <= 0.0 {
            return 0.0;
        }
        let (p, _) = self.pressure(pressure);
        let r0 = prm.unloaded_radius;
        let x = rho / r0;
        let ext =
            (1.0 + prm.q_v2 * (r0 / prm.longvl) * omega.abs()) * (1.0 + prm.pfz1 * self.dpi(p)) * prm.fnomin;
        (ext * (self.q_fz1() * x + prm.c.q_fz2 * x * x)).max(0.0)
    }

    /// Q_FZ1 from Cz0 = VERTICAL_STIFFNESS (Besselink 2010 eq. 4).
    fn q_fz1(&self) -> f64 {
        let prm = &self.params;
        let k = prm.vertical_stiffness * prm.unloaded_radius / prm.fnomin;
        (k * k - 4.0 * prm.c.q_fz2).max(0.0).sqrt()
    }
}

/// Clamp that never panics (f64::clamp does on min > max or NaN bounds, and
/// the parameters are public).
#[inline]
fn limit(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// cos α from tan α for |α| < π/2.
#[inline]
fn cos_from_tan(t: f64) -> f64 {
    1.0 / (1.0 + t * t).sqrt()
}

/// Keeps a normalising denominator (Gxα0, Gyκ0) away from zero.
#[inline]
fn guard(x: f64) -> f64 {
    if x.abs() < 1e-12 { 1e-12 * sgn1(x) } else { x }
}

/// Measures the cost of one full combined-slip evaluation \[ns], on the
/// project's front tire over a spread of operating points. For `itire bench`.
pub fn bench_eval(n: usize) -> f64 {
    use std::hint::black_box;
    let params =
        TireParams::parse(include_str!("../../vehicles/f3_front.tir"), std::path::Path::new("f3_front.tir"))
            .expect("built-in vehicles/f3_front.tir parses");
    let mf = MagicFormula::new(params, MfOptions::default());
    // A deterministic spread of points (built before timing).
    let m = 1024usize;
    let pts: Vec<SlipInput> = (0..m)
        .map(|i| {
            let u = i as f64 / m as f64;
            SlipInput {
                fz: 300.0 + 2200.0 * ((u * 7.3).fract()),
                kappa: -0.25 + 0.5 * ((u * 3.1).fract()),
                alpha: -0.2 + 0.4 * ((u * 5.7).fract()),
                gamma: -0.03 + 0.06 * ((u * 11.3).fract()),
                vx: 5.0 + 25.0 * ((u * 2.9).fract()),
                pressure: 0.0,
                omega: 0.0,
            }
        })
        .collect();
    // The fastest of many short batches: robust against a loaded machine
    // (a batch of 2000 evaluations fits in one scheduler slice).
    let batch = 2000usize;
    let batches = n.div_ceil(batch).max(1);
    let mut acc = 0.0;
    let mut best = f64::INFINITY;
    for b in 0..batches {
        let start = std::time::Instant::now();
        for i in 0..batch {
            let k = b * batch + i;
            let out = mf.eval(black_box(&pts[k % m]), black_box(k & 1 == 1));
            acc += out.fx + out.fy + out.mz;
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e9 / batch as f64);
    }
    black_box(acc);
    best
}
