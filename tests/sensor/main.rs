//! The intelligent tire: strain synthesis, DAQ, faults, feature extraction.
//!
//! One test binary per room: each binary links the whole dependency tree
//! again, so fewer binaries build faster (README, Build cost).

mod common;
mod determinism;
mod extract;
mod faults;
mod trends;
