//! itire: a co-simulation testbed for strain-based intelligent tires.
//!
//! The flow (see DESIGN.md): maneuver + vehicle files → scenario → co-simulation
//! master (driver → vehicle → per-wheel intelligent tire → estimator) → metrics
//! and recorders.

pub mod error;
pub mod estimator;
pub mod maneuver;
pub mod rng;
pub mod sensor;
pub mod tire;
pub mod types;
pub mod vehicle;

pub use error::{Error, InputError, Result};
pub use types::{Estimate, Feature, Features, Quality, Quantity, TireState, Wheel};
