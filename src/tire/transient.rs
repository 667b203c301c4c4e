//! First-order transient slip (contact-point deflection form).

/// Tread deflection states u (longitudinal) and v (lateral) [m].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlipLag {
    pub u: f64,
    pub v: f64,
}

impl SlipLag {
    /// Advances the deflections over `dt` and returns the lagged (κ', α').
    /// `vsx` = Vcx − Ω·Re, `vsy` = Vcy (wheel frame), `vcx` the longitudinal
    /// speed, σκ and σα the relaxation lengths.
    pub fn step(
        &mut self,
        dt: f64,
        vsx: f64,
        vsy: f64,
        vcx: f64,
        sigma_kappa: f64,
        sigma_alpha: f64,
    ) -> (f64, f64) {
        let _ = (dt, vsx, vsy, vcx, sigma_kappa, sigma_alpha);
        todo!()
    }
}
