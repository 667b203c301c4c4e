//! Shared helpers of the maneuver tests.

use itire::maneuver::VehicleInfo;

/// The F3-like car as the maneuvers see it.
pub fn f3() -> VehicleInfo {
    VehicleInfo {
        width: 1.845,
        wheelbase: 2.8,
        track_front: 1.585,
        track_rear: 1.535,
        tire_width: 0.24,
        steering_ratio: 10.0,
        max_steer_sw: 250f64.to_radians(),
        mass: 565.0,
    }
}
