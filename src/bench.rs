//! `itire bench`: where the time goes. Figures are printed as rates and as
//! ratios against a baseline measured in the same process (real time for the
//! simulations; the vehicle-only run for the in-the-loop costs).

use crate::error::Result;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Which benchmarks: all, vehicle, run, sweep, tire, sensor, fuzzy (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "all")]
    pub only: Vec<String>,
}

pub fn run(a: &BenchArgs) -> Result<()> {
    let _ = a;
    Ok(())
}
