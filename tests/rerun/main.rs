//! Rerun recordings, read back by the Rust decoder and the official Python SDK.
//!
//! One test binary per room: each binary links the whole dependency tree
//! again, so fewer binaries build faster (README, Build cost).

mod common;
mod python;
mod record;
