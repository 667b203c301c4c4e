//! The estimator: our Mamdani fuzzy engine, the block cascades (the seed's and ours),
//! rule learning, `.fis` / `.fll` I/O and the Pacejka-fit baseline. It sees
//! `Features` and its own calibration files only: never any truth.

pub mod align;
pub mod baseline;
pub mod cascade;
pub mod cli;
pub mod fuzzy;
pub mod grip;
pub mod learn;
pub mod nowcast;
pub mod validity;
