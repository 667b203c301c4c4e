//! The conventional sensors a car carries today, with their noise: wheel
//! speeds, yaw rate, lateral acceleration, steering-wheel angle. Seeded from
//! the run's seed (their own stream), so a run is bit-identical for a seed.

use crate::rng::Rng;

/// One step's readings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConventionalSensors {
    /// Wheel spin rates L1, R1, L2, R2 \[rad/s].
    pub wheel_speed: [f64; 4],
    /// Yaw rate \[rad/s], left positive.
    pub yaw_rate: f64,
    /// Lateral acceleration [m/s²], left positive.
    pub ay: f64,
    /// Steering-wheel angle \[rad], left positive.
    pub steer_sw: f64,
}

/// Noise of the sensors (1 σ, and the yaw-rate sensor's bias, drawn once per run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Wheel speed \[rad/s] (a 48-tooth encoder read at 1 kHz, filtered).
    pub wheel_speed: f64,
    /// Yaw rate \[rad/s] and its bias bound \[rad/s].
    pub yaw_rate: f64,
    pub yaw_rate_bias: f64,
    /// Lateral acceleration [m/s²].
    pub ay: f64,
    /// Steering-wheel angle \[rad].
    pub steer_sw: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        SensorNoise {
            wheel_speed: 0.1,
            yaw_rate: 0.3f64.to_radians(),
            yaw_rate_bias: 0.5f64.to_radians(),
            ay: 0.05,
            steer_sw: 0.1f64.to_radians(),
        }
    }
}

/// The sensors of one run.
#[derive(Debug, Clone)]
pub struct SensorModel {
    noise: SensorNoise,
    rng: Rng,
    yaw_bias: f64,
}

impl SensorModel {
    pub fn new(seed: u64, noise: SensorNoise) -> SensorModel {
        let mut rng = Rng::derive(seed, "control-sensors");
        let yaw_bias = rng.range(-noise.yaw_rate_bias, noise.yaw_rate_bias);
        SensorModel { noise, rng, yaw_bias }
    }

    /// The readings of the true values.
    pub fn read(&mut self, omega: [f64; 4], yaw_rate: f64, ay: f64, steer_sw: f64) -> ConventionalSensors {
        let n = self.noise;
        let mut wheel_speed = [0.0; 4];
        for (w, o) in wheel_speed.iter_mut().zip(omega) {
            *w = o + n.wheel_speed * self.rng.normal();
        }
        ConventionalSensors {
            wheel_speed,
            yaw_rate: yaw_rate + self.yaw_bias + n.yaw_rate * self.rng.normal(),
            ay: ay + n.ay * self.rng.normal(),
            steer_sw: steer_sw + n.steer_sw * self.rng.normal(),
        }
    }
}
