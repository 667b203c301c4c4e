//! `itire fuzzy ...` commands.

use crate::error::Result;

#[derive(Debug, clap::Subcommand)]
pub enum FuzzyCommand {
    /// Evaluate a .fis or .fll engine on a CSV table of inputs.
    Eval {},
}

pub fn run(cmd: &FuzzyCommand) -> Result<()> {
    let _ = cmd;
    todo!()
}
