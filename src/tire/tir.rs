//! `.tir` property-file reader.

use crate::error::InputError;
use std::path::Path;

/// Which side the file was fitted for (`TYRESIDE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Side {
    #[default]
    Left,
    Right,
}

/// Typed coefficients of one `.tir` file. (Fields to be completed by the tire
/// implementation; the ones listed here are used outside `tire/`.)
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TireParams {
    /// FITTYP (61, 62, 6, 21 ...).
    pub fittyp: i32,
    pub side: Side,
    /// Reference speed LONGVL [m/s].
    pub longvl: f64,
    pub vxlow: f64,
    /// UNLOADED_RADIUS [m].
    pub unloaded_radius: f64,
    pub width: f64,
    pub rim_radius: f64,
    pub nompres: f64,
    pub inflpres: f64,
    pub fnomin: f64,
    pub vertical_stiffness: f64,
    pub vertical_damping: f64,
    pub pfz1: f64,
    pub q_v2: f64,
    pub q_ra1: f64,
    pub q_ra2: f64,
    pub q_rb1: f64,
    pub q_rb2: f64,
    pub fzmin: f64,
    pub fzmax: f64,
    /// Wheel + tire mass and spin inertia from `[INERTIA]` (0 when absent).
    pub mass: f64,
    pub iyy: f64,
}

impl TireParams {
    pub fn from_file(path: &Path) -> Result<TireParams, InputError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        Self::parse(&text, path)
    }

    /// Parses the text of a `.tir` file; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<TireParams, InputError> {
        let _ = (text, path);
        todo!("tir parser")
    }
}

impl TireParams {
    /// Scales the friction factors LMUX and LMUY (road against test surface).
    pub fn scale_friction(&mut self, factor: f64) {
        let _ = factor;
        todo!()
    }
}
