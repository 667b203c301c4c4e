//! A cone course's gate: one lane section, read by the course that builds it
//! and by the smooth reference path that keeps inside it.

use serde::Serialize;

/// One gated section: both lane boundaries between `x_start` and `x_end`.
#[derive(Debug, Clone, Serialize)]
pub struct Gate {
    pub name: String,
    pub x_start: f64,
    pub x_end: f64,
    /// Left (larger y) and right lane boundaries; the cones stand outside them.
    pub y_left: f64,
    pub y_right: f64,
}

impl Gate {
    pub fn width(&self) -> f64 {
        self.y_left - self.y_right
    }
    pub fn centre(&self) -> f64 {
        0.5 * (self.y_left + self.y_right)
    }
}
