//! `itire tire`: evaluate one operating point of a `.tir` file.

use crate::error::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct TireArgs {
    /// The .tir property file.
    pub file: PathBuf,
    /// Vertical load [N].
    #[arg(long)]
    pub fz: f64,
    /// Longitudinal slip ratio [-].
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub kappa: f64,
    /// Slip angle [rad].
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub alpha: f64,
}

pub fn run(args: &TireArgs) -> Result<()> {
    let _ = args;
    todo!()
}
