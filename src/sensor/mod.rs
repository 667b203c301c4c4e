//! The intelligent tire's sensing chain, per wheel: gauge layout, strain
//! synthesis, the measurement chain (gain, bias, drift, noise, anti-alias,
//! ADC, faults) and feature extraction. Knows the tire's geometry and its
//! `TireState`; knows nothing of the vehicle or the estimator.
