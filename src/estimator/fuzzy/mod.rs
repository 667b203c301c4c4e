//! Mamdani fuzzy inference engine.
