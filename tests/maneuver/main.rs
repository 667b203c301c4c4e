//! Maneuvers: courses, the path-following driver, the sine with dwell.
//!
//! One test binary per room: each binary links the whole dependency tree
//! again, so fewer binaries build faster (README, Build cost).

mod common;
mod course;
mod drive;
mod swd;
