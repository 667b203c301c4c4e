//! The Magic Formula tire: `.tir` parsing, golden values, dynamics, the CLI.
//!
//! One test binary per room: each binary links the whole dependency tree
//! again, so fewer binaries build faster (README, Build cost).

mod cli;
mod common;
mod dynamics;
mod golden;
mod tir;
