//! Magic Formula tire (MF 6.1 / 6.2, MF 5.2 / PAC2002 relaxation keys) and the
//! TYDEX / MDI `.tir` reader. Turns wheel kinematics into forces and moments in
//! the ISO-W contact frame.
//!
//! Public surface used by the rest of the crate (keep these signatures):
//! - [`TireParams::from_file`] / [`TireParams::parse`]
//! - [`MagicFormula::new`], [`MagicFormula::eval`], [`MagicFormula::relaxation_lengths`],
//!   [`MagicFormula::contact_patch`], [`MagicFormula::effective_rolling_radius`]
//! - [`SlipLag`] first-order transient slip states.
//!
//! Mirroring: a tire mounted on the side opposite to the file's TYRESIDE is
//! evaluated with `mirrored = params.needs_mirror(mounted_side)`.

pub mod cli;
pub mod mf;
pub mod tir;
pub mod transient;

pub use mf::{ClampCounts, Clamped, MagicFormula, MfOptions, MfOutput, MountedTire, SlipInput, bench_eval};
pub use tir::{MfCoeffs, MfVersion, RawEntry, RawValue, RelaxModel, Side, TireParams};
pub use transient::SlipLag;
