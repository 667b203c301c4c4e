//! itire: a co-simulation testbed for strain-based intelligent tires.
//!
//! A car ([`vehicle`], tires from [`tire`]) drives a maneuver ([`maneuver`]);
//! each wheel's intelligent tire ([`node`]: the strain [`sensor`] and the
//! [`estimator`]) turns the tire's truth into gauge signals, features and
//! estimates of α, Fz, Fx and Fy, which [`scoring`] compares with the truth:
//!
//! ```text
//! maneuver + vehicle files ─> scenario ─> cosim master, every 1 ms ─> scoring ─> sweep tables
//!   driver ─> vehicle ─> tires (TireState = truth) ─> per-wheel TireNode:
//!             strain synthesis ─> DAQ ─> features ─> estimator ─> held estimate, now-cast
//! ```
//!
//! [`scenario::Scenario`] loads the files ([`vehicle_file`] the vehicle
//! file), [`cosim::run`] is the master loop (the only place that wires the
//! parts), [`sweep`] runs the seed's validation and tabulates it,
//! [`calibrate`] learns the estimator from the virtual [`rig`]. The estimator
//! never sees truth: it gets [`Features`] and its own calibration files only.
//!
//! `docs/architecture.md` in the repository draws this flow in full ("The
//! flow": one communication step, in order), lists every module with what it
//! may and may not use, and says how to add a maneuver, a sensor preset or a
//! tire; `docs/formats.md` describes the files.

pub mod bench;
pub mod calibrate;
pub mod campaign;
pub mod control;
pub mod cosim;
pub mod error;
pub mod estimator;
pub mod fit;
pub mod fmu;
pub mod gate;
pub mod maneuver;
pub mod markdown;
pub mod metrics;
pub mod node;
pub mod plots;
pub mod record;
pub mod replay;
pub mod rig;
pub mod rng;
pub mod road;
pub mod scenario;
pub mod scoring;
pub mod sensor;
pub mod sweep;
pub mod tables;
pub mod tire;
pub mod trends;
pub mod types;
pub mod value;
pub mod vehicle;
pub mod vehicle_file;

pub use error::{Error, InputError, Result};
pub use types::{Estimate, Feature, Features, Quality, Quantity, TireState, Wheel};
