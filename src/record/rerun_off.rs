//! The Rerun recorder's stand-in in a build without the `rerun` cargo
//! feature (the fuzz targets' build): the same entry points, and every
//! request for a recording refused with a message saying so.

use crate::cosim::StepObserver;
use crate::error::{Error, Result};

pub use super::{RerunOptions, Sink, sweep_file, sweep_file_name};

fn not_built_in() -> Error {
    Error::usage(
        "Rerun recording is not built into this itire (built without the cargo feature `rerun`, \
         which is on by default)",
    )
}

/// No recorder can exist in this build.
pub enum RerunRecorder {}

impl RerunRecorder {
    pub fn create(_opts: &RerunOptions) -> Result<RerunRecorder> {
        Err(not_built_in())
    }
    pub fn commit(self) -> Result<()> {
        match self {}
    }
}

impl StepObserver for RerunRecorder {
    fn step(&mut self, _step: crate::cosim::StepView<'_>) {
        match *self {}
    }
}

/// `itire bench --only rerun`.
pub fn bench_rerun() -> String {
    format!("rerun recording: {}\n", not_built_in())
}
