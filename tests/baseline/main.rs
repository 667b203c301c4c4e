//! The Pacejka-fit baseline (seed Eq. 9): fitting, Levenberg–Marquardt, statistics.
//!
//! One test binary per room: each binary links the whole dependency tree
//! again, so fewer binaries build faster (README, Build cost).

mod fit;
mod lm;
mod stats;
