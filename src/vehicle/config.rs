//! The car's sections of the vehicle file (`vehicles/*.toml`, read by
//! [`crate::vehicle_file`], which also holds its `[sensor]` and `[estimator]`
//! sections). Every field is required: a vehicle file is a full
//! specification, and a typo must not silently fall back to a default.
//! Values are checked for physical range with errors naming the file and
//! field.

use crate::error::{InputError, line_of_key, num};
use serde::Deserialize;
use std::path::Path;

/// The car as its file describes it.
#[derive(Debug, Clone)]
pub struct VehicleConfig {
    pub name: String,
    pub chassis: ChassisConfig,
    pub suspension: SuspensionConfig,
    pub steering: SteeringConfig,
    pub driveline: DrivelineConfig,
    pub brakes: BrakeConfig,
    pub aero: AeroConfig,
    pub tires: TireConfig,
    pub road: RoadConfig,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisConfig {
    /// Total mass incl. driver \[kg].
    pub mass_kg: f64,
    pub wheelbase_m: f64,
    /// Horizontal distance from the CG to the front axle \[m].
    pub cg_to_front_axle_m: f64,
    pub cg_height_m: f64,
    pub roll_inertia_kgm2: f64,
    pub pitch_inertia_kgm2: f64,
    pub yaw_inertia_kgm2: f64,
    pub track_front_m: f64,
    pub track_rear_m: f64,
    /// Overall width incl. tires (sets the ISO 3888 lane widths) \[m].
    pub overall_width_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionConfig {
    /// Ride rate per corner (spring via motion ratio in series with the tire) [N/m].
    pub ride_rate_front_npm: f64,
    pub ride_rate_rear_npm: f64,
    /// Damping per corner at the wheel [N·s/m].
    pub damping_front_nspm: f64,
    pub damping_rear_nspm: f64,
    /// Anti-roll bar rate at the wheel: force per metre of left/right travel difference [N/m].
    pub anti_roll_front_npm: f64,
    pub anti_roll_rear_npm: f64,
    /// Static camber \[deg] (negative = top of wheel inboard).
    pub static_camber_front_deg: f64,
    pub static_camber_rear_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringConfig {
    /// Steering-wheel angle per road-wheel angle [-].
    pub ratio: f64,
    /// 0 = parallel steer, 1 = full Ackermann geometry.
    pub ackermann: f64,
    /// Steering-wheel lock \[deg].
    pub max_steering_wheel_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivelineConfig {
    /// Peak total torque at the driven axle (engine torque × overall ratio) [N·m].
    pub max_axle_torque_nm: f64,
    /// Engine power limit \[W].
    pub max_power_w: f64,
    /// Torque-sensitive part of the differential: coupling torque per rad/s of
    /// left/right speed difference [N·m·s] (0 = open differential).
    pub diff_coupling_nms: f64,
    /// Engine braking at the axle when the throttle is closed [N·m].
    pub engine_brake_nm: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeConfig {
    /// Total brake torque at full pedal [N·m].
    pub max_torque_nm: f64,
    /// Share of the brake torque on the front axle [-].
    pub front_share: f64,
    /// Brake-line pressure at full pedal \[bar]: `max_torque_nm` at this
    /// pressure, each wheel's torque proportional to its own pressure.
    pub max_pressure_bar: f64,
    /// Time constant of each wheel's pressure following its request \[s].
    pub lag_s: f64,
    /// Fastest rise or fall of a wheel's pressure [bar/s].
    pub rate_bar_per_s: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AeroConfig {
    pub air_density_kgpm3: f64,
    pub drag_area_m2: f64,
    pub downforce_area_m2: f64,
    /// Share of the downforce on the front axle [-].
    pub downforce_front_share: f64,
    /// Height of the centre of pressure above the ground \[m].
    pub pressure_centre_height_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TireConfig {
    /// `.tir` files, relative to the vehicle file.
    pub front_file: String,
    pub rear_file: String,
    pub pressure_front_bar: f64,
    pub pressure_rear_bar: f64,
    /// Spin inertia of wheel + tire [kg·m²].
    pub spin_inertia_front_kgm2: f64,
    pub spin_inertia_rear_kgm2: f64,
    /// MF option: α* = tan α (MFeval +20). TNO MF-Tyre default is off.
    pub alpha_star: bool,
    /// MF option: clamp inputs to the file's ranges (as MF-Tyre).
    pub limit_checks: bool,
}

/// The road friction scales a vehicle file (`[road] friction_scale`) or a
/// `--friction` option may give.
pub const FRICTION_SCALE_RANGE: std::ops::RangeInclusive<f64> = crate::road::MU_RANGE;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadConfig {
    /// Friction scaling of the road against the tire's test surface (scales LMUX, LMUY).
    pub friction_scale: f64,
}

impl VehicleConfig {
    /// Range checks and the tire files' presence; `text` is used to find the
    /// line of the offending field.
    pub fn validate(&self, path: &Path, text: &str) -> Result<(), InputError> {
        let c = &self.chassis;
        let s = &self.suspension;
        let checks: &[(&str, f64, f64, f64)] = &[
            ("mass_kg", c.mass_kg, 50.0, 5000.0),
            ("wheelbase_m", c.wheelbase_m, 0.5, 6.0),
            ("cg_to_front_axle_m", c.cg_to_front_axle_m, 0.05, c.wheelbase_m - 0.05),
            ("cg_height_m", c.cg_height_m, 0.05, 2.0),
            ("roll_inertia_kgm2", c.roll_inertia_kgm2, 1.0, 1e5),
            ("pitch_inertia_kgm2", c.pitch_inertia_kgm2, 1.0, 1e5),
            ("yaw_inertia_kgm2", c.yaw_inertia_kgm2, 1.0, 1e5),
            ("track_front_m", c.track_front_m, 0.5, 3.0),
            ("track_rear_m", c.track_rear_m, 0.5, 3.0),
            ("overall_width_m", c.overall_width_m, c.track_front_m.max(c.track_rear_m), 3.5),
            ("ride_rate_front_npm", s.ride_rate_front_npm, 1e3, 1e7),
            ("ride_rate_rear_npm", s.ride_rate_rear_npm, 1e3, 1e7),
            ("damping_front_nspm", s.damping_front_nspm, 0.0, 1e6),
            ("damping_rear_nspm", s.damping_rear_nspm, 0.0, 1e6),
            ("anti_roll_front_npm", s.anti_roll_front_npm, 0.0, 1e7),
            ("anti_roll_rear_npm", s.anti_roll_rear_npm, 0.0, 1e7),
            ("static_camber_front_deg", s.static_camber_front_deg, -10.0, 10.0),
            ("static_camber_rear_deg", s.static_camber_rear_deg, -10.0, 10.0),
            ("ratio", self.steering.ratio, 1.0, 50.0),
            ("ackermann", self.steering.ackermann, -1.0, 1.5),
            ("max_steering_wheel_deg", self.steering.max_steering_wheel_deg, 10.0, 1080.0),
            ("max_axle_torque_nm", self.driveline.max_axle_torque_nm, 0.0, 1e5),
            ("max_power_w", self.driveline.max_power_w, 0.0, 5e6),
            ("diff_coupling_nms", self.driveline.diff_coupling_nms, 0.0, 1e4),
            ("engine_brake_nm", self.driveline.engine_brake_nm, 0.0, 1e4),
            ("max_torque_nm", self.brakes.max_torque_nm, 0.0, 1e5),
            ("front_share", self.brakes.front_share, 0.0, 1.0),
            ("max_pressure_bar", self.brakes.max_pressure_bar, 1.0, 1000.0),
            ("lag_s", self.brakes.lag_s, 0.0, 1.0),
            ("rate_bar_per_s", self.brakes.rate_bar_per_s, 1.0, 1e6),
            ("air_density_kgpm3", self.aero.air_density_kgpm3, 0.0, 2.0),
            ("drag_area_m2", self.aero.drag_area_m2, 0.0, 10.0),
            ("downforce_area_m2", self.aero.downforce_area_m2, -5.0, 20.0),
            ("downforce_front_share", self.aero.downforce_front_share, 0.0, 1.0),
            ("pressure_centre_height_m", self.aero.pressure_centre_height_m, 0.0, 2.0),
            ("pressure_front_bar", self.tires.pressure_front_bar, 0.3, 10.0),
            ("pressure_rear_bar", self.tires.pressure_rear_bar, 0.3, 10.0),
            ("spin_inertia_front_kgm2", self.tires.spin_inertia_front_kgm2, 0.01, 100.0),
            ("spin_inertia_rear_kgm2", self.tires.spin_inertia_rear_kgm2, 0.01, 100.0),
            (
                "friction_scale",
                self.road.friction_scale,
                *FRICTION_SCALE_RANGE.start(),
                *FRICTION_SCALE_RANGE.end(),
            ),
        ];
        // An error at `field`, on the line where `key = ...` is written.
        let fail = |field: &str, key: &str, message: String| {
            let e = InputError::new(path, message).field(field);
            match line_of_key(text, key) {
                Some(line) => e.at_line(line),
                None => e,
            }
        };
        for &(field, value, lo, hi) in checks {
            if !value.is_finite() || value < lo || value > hi {
                let m = format!("value {} is out of range: expected {lo} ..= {hi}", num(value));
                return Err(fail(field, field, m));
            }
        }
        // A tire file that is not there is this file's mistake: name the field.
        let base = path.parent().unwrap_or(Path::new("."));
        for (field, file) in [("front_file", &self.tires.front_file), ("rear_file", &self.tires.rear_file)] {
            let tir = base.join(file);
            if !tir.is_file() {
                let why = std::fs::metadata(&tir).map_or_else(|e| e.to_string(), |_| "not a file".into());
                return Err(fail(field, field, format!("tire file {}: {why}", tir.display())));
            }
        }
        Ok(())
    }
}
