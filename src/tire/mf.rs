//! MF 6.1 / 6.2 steady-state equations (Pacejka 2012 4.E1–4.E78, as MFeval).

use super::tir::TireParams;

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
    /// Inflation pressure [Pa]; 0 or negative means INFLPRES.
    pub pressure: f64,
    /// Spin rate [rad/s] (used by the radius model; may be 0).
    pub omega: f64,
}

/// Which inputs were clamped to the file's ranges in one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clamped(pub u8);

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
        let _ = c;
        todo!()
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
    /// Slip stiffnesses Kxκ [N] and Kyα [N/rad].
    pub kxk: f64,
    pub kya: f64,
    pub clamped: Clamped,
}

#[derive(Debug, Clone)]
pub struct MagicFormula {
    pub params: TireParams,
    pub options: MfOptions,
}

impl MagicFormula {
    pub fn new(params: TireParams, options: MfOptions) -> Self {
        Self { params, options }
    }

    /// Steady-state forces. `mirrored` is true for a tire mounted on the side
    /// opposite to the file's TYRESIDE (α → −α, γ → −γ; Fy, Mx, Mz negated).
    pub fn eval(&self, input: &SlipInput, mirrored: bool) -> MfOutput {
        let _ = (input, mirrored);
        todo!()
    }

    /// Relaxation lengths (σκ, σα) [m] at this load, pressure and camber.
    pub fn relaxation_lengths(&self, fz: f64, pressure: f64, gamma: f64) -> (f64, f64) {
        let _ = (fz, pressure, gamma);
        todo!()
    }

    /// Contact patch half-length a and half-width b [m].
    pub fn contact_patch(&self, fz: f64, pressure: f64) -> (f64, f64) {
        let _ = (fz, pressure);
        todo!()
    }

    /// Effective rolling radius Re [m] at this load, spin and pressure.
    pub fn effective_rolling_radius(&self, fz: f64, omega: f64, pressure: f64) -> f64 {
        let _ = (fz, omega, pressure);
        todo!()
    }
}
