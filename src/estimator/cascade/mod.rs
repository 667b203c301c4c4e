//! The cascade of fuzzy blocks: the seed's (its Figure 9: α from (OSy2,
//! εy2f, OSx); Fz from (εy2f, εy2r, εx, α̂); Fy from (εy1f, εy2r, OSy2, α̂);
//! Fx from (εx, εy1f, εy1r, F̂z)) or ours (`Architecture::Itire`, and its
//! variant for slow DAQs, `Architecture::ItireOffsets`). The
//! manifest records the blocks, so a loaded cascade runs either. A quantity
//! may be estimated more than once: the blocks in between read the earlier
//! estimate, the cascade reports the last ([`block_stem`] names the files).
//! Every input
//! and output is min–max normalized to [−1, 1] (seed Eq. 6) with ranges taken
//! from the calibration data only.
//!
//! The engines work in the tire's own frame, as calibrated on the rig. A
//! right-side tire is mounted mirrored, so its lateral quantities (α, Fy) come
//! out with the opposite sign in the car's ISO-W frame.
//!
//! The rooms, in the order a passage meets them: `structure` (sources,
//! blocks, architectures), `manifest` (the calibration record),
//! `correction` (a car tire's span-check corrections), `evaluate` (the
//! loaded cascade and its evaluation), `drift` (the offsets' drift
//! tracker), `wheel` (one wheel's estimator in the loop).

mod correction;
mod drift;
mod evaluate;
mod manifest;
mod structure;
mod wheel;

pub use correction::{OutputCorrection, RESIDUAL_KNOTS, RESIDUAL_SPEEDS, ResidualTable, UnitCorrection};
pub use drift::DriftBlocks;
pub use evaluate::Cascade;
pub use manifest::{BlockManifest, MANIFEST, MANIFEST_FORMAT, Manifest, Range};
pub use structure::{Architecture, Blend, BlockDef, Source, block_stem, is_reported, offset_of, prepare};
pub use wheel::WheelEstimator;
