//! The built-in car: a rapier3d-f64 rigid chassis (6 DOF, no collider) with
//! four massless suspended corners, steering (ratio + Ackermann), a RWD
//! driveline with a differential and a torque/power limit, brakes with a
//! front/rear split, aero drag and downforce, a spin state per wheel, and
//! Magic Formula tire forces applied at the contact points. The road is flat
//! (z = 0); its friction ([`crate::road::Road`]) is read under each contact
//! patch every step and scales that wheel's tire. Each wheel has a hydraulic
//! brake: its line pressure follows a request (the pedal's, or a
//! controller's) with a lag and a rate limit, and its torque is proportional
//! to the pressure.
//!
//! Load transfer, roll and pitch come out of the rigid-body dynamics: the
//! corner forces act at the ground contact points, so the roll centre is at
//! ground level.

pub mod config;

use crate::error::{Error, InputError, Result};
use crate::road::Road;
use crate::tire::{ClampCounts, MagicFormula, MfOptions, MountedTire, Side, SlipInput, SlipLag, TireParams};
use crate::types::{TireState, Wheel};
pub use config::VehicleConfig;
use rapier3d_f64::prelude::*;
use std::path::{Path, PathBuf};

const GRAVITY: f64 = 9.81;

/// Driver inputs for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Controls {
    /// Steering-wheel angle \[rad], positive = left turn.
    pub steer_sw: f64,
    /// Throttle 0..1.
    pub throttle: f64,
    /// Brake pedal 0..1.
    pub brake: f64,
}

/// What the actuators are asked for in one step: the brake line pressure of
/// each wheel and a limit on the drive torque. Without a controller it is
/// the pedal's ([`Vehicle::pedal_request`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorRequest {
    /// Requested brake pressure per wheel (L1, R1, L2, R2) \[Pa].
    pub brake_pressure: [f64; 4],
    /// Largest drive torque at the axle [N·m] (infinite: no limit).
    pub drive_torque_limit: f64,
}

/// The chassis state as a driver, a data logger or a test sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CarState {
    pub t: f64,
    /// CG position, world frame \[m].
    pub position: [f64; 3],
    pub yaw: f64,
    pub roll: f64,
    pub pitch: f64,
    /// Velocity in the yaw-aligned horizontal frame [m/s].
    pub vx: f64,
    pub vy: f64,
    pub yaw_rate: f64,
    /// Acceleration in the yaw-aligned horizontal frame [m/s²] (free of
    /// gravity: what the FMVSS 126 roll correction aims at).
    pub ax: f64,
    pub ay: f64,
    pub steer_sw: f64,
    /// World (x, y) of the four contact patches L1, R1, L2, R2.
    pub contact_points: [[f64; 2]; 4],
    /// Orientation quaternion (x, y, z, w).
    pub quaternion: [f64; 4],
    /// The road's friction scale under each contact patch (L1, R1, L2, R2).
    pub road_mu: [f64; 4],
    /// Brake line pressure of each wheel \[Pa] (after the lag and rate limit).
    pub brake_pressure: [f64; 4],
    /// Each wheel's circumferential speed ω·r_e and its centre's speed along
    /// its heading [m/s] (a wheel is locked when the first is near 0 while
    /// the second is not).
    pub wheel_speed: [f64; 4],
    pub wheel_ground_speed: [f64; 4],
}

/// Everything the vehicle needs, resolved: the config and its tire files.
#[derive(Debug, Clone)]
pub struct VehicleModel {
    pub config: VehicleConfig,
    /// Folder of the vehicle file (relative paths resolve against it).
    pub base_dir: PathBuf,
    pub front_tire: TireParams,
    pub rear_tire: TireParams,
}

impl VehicleModel {
    /// The car of a checked config (see [`crate::vehicle_file`]); its tire
    /// files resolve against `base_dir`, the vehicle file's folder.
    pub fn new(config: VehicleConfig, base_dir: &Path) -> Result<VehicleModel, InputError> {
        let base_dir = base_dir.to_path_buf();
        let front_tire = TireParams::from_file(&base_dir.join(&config.tires.front_file))?;
        let rear_tire = TireParams::from_file(&base_dir.join(&config.tires.rear_file))?;
        Ok(VehicleModel { config, base_dir, front_tire, rear_tire })
    }

    pub fn tire_params(&self, wheel: Wheel) -> &TireParams {
        if wheel.is_front() { &self.front_tire } else { &self.rear_tire }
    }

    /// The Magic Formula of a wheel's tire as the car runs it (the road's
    /// friction scale and the vehicle file's MF options applied).
    pub fn magic_formula(&self, wheel: Wheel) -> MagicFormula {
        self.mounted_tire(wheel).mf
    }

    /// A wheel's tire as mounted: its Magic Formula as the car runs it and
    /// whether it runs mirrored.
    pub fn mounted_tire(&self, wheel: Wheel) -> MountedTire {
        let tires = &self.config.tires;
        let options = MfOptions { alpha_star: tires.alpha_star, limit_checks: tires.limit_checks };
        MountedTire::new(self.tire_params(wheel), side(wheel), self.config.road.friction_scale, options)
    }

    /// Puts the car on a road of friction scale `friction_scale` (in place of
    /// the file's `[road] friction_scale`; `option` names where it came from).
    pub fn set_road_friction(&mut self, friction_scale: f64, option: &str) -> Result<(), InputError> {
        let range = config::FRICTION_SCALE_RANGE;
        if !(friction_scale.is_finite() && range.contains(&friction_scale)) {
            return Err(InputError::new(
                "<command line>",
                format!(
                    "road friction scale {friction_scale}: expected {} ..= {} (1 = the surface the .tir files were fitted on)",
                    range.start(),
                    range.end()
                ),
            )
            .field(option));
        }
        self.config.road.friction_scale = friction_scale;
        Ok(())
    }

    /// Whether a wheel's tire is mounted mirrored relative to its file.
    pub fn mirrored(&self, wheel: Wheel) -> bool {
        self.tire_params(wheel).needs_mirror(side(wheel))
    }

    /// Inflation pressure of a wheel \[Pa].
    pub fn pressure(&self, wheel: Wheel) -> f64 {
        let t = &self.config.tires;
        1e5 * if wheel.is_front() { t.pressure_front_bar } else { t.pressure_rear_bar }
    }

    /// Static wheel loads at rest \[N] (L1, R1, L2, R2).
    pub fn static_loads(&self) -> [f64; 4] {
        let c = &self.config.chassis;
        let w = c.mass_kg * GRAVITY;
        let b = c.wheelbase_m - c.cg_to_front_axle_m;
        let front = 0.5 * w * b / c.wheelbase_m;
        let rear = 0.5 * w * c.cg_to_front_axle_m / c.wheelbase_m;
        [front, front, rear, rear]
    }
}

#[derive(Debug, Clone)]
struct Corner {
    wheel: Wheel,
    /// Suspension hardpoint relative to the CG, body frame: straight above the
    /// contact patch, at ground height in the static pose.
    hardpoint: Vector,
    /// World z of the hardpoint at which the corner carries no load.
    free_height: f64,
    ride_rate: f64,
    damping: f64,
    anti_roll: f64,
    spin_inertia: f64,
    pressure: f64,
    /// Inclination angle in ISO-W for this side [rad].
    gamma: f64,
    /// The right-side tires are mounted mirrored relative to the file.
    mirrored: bool,
    omega: f64,
    spin_angle: f64,
    lag: SlipLag,
    /// Last longitudinal force and slip stiffness, for the implicit spin update.
    fx_prev: f64,
    kxk_prev: f64,
    state: TireState,
}

/// The car in motion.
pub struct Vehicle {
    pub model: VehicleModel,
    world: PhysicsWorld,
    body: RigidBodyHandle,
    front: MagicFormula,
    rear: MagicFormula,
    road: Road,
    /// Each wheel's tire with the friction under its patch (`wheel_mu`).
    wheel_tires: [MagicFormula; 4],
    wheel_mu: [f64; 4],
    /// Brake line pressure per wheel \[Pa] and this step's request.
    brake_pressure: [f64; 4],
    request: ActuatorRequest,
    corners: [Corner; 4],
    /// Steps taken since the last reset: the time is `steps · dt`, a product
    /// of integers and the step, never a running sum (so every host that
    /// counts steps gets the same bits).
    steps: u64,
    t: f64,
    controls: Controls,
    /// [`Self::state`], computed once when the car moves (reset, step).
    car_state: CarState,
    prev_velocity: Vector,
    accel_world: Vector,
    pub clamp_counts: ClampCounts,
    /// Step \[s].
    pub dt: f64,
}

fn quat_to_euler(q: Rotation) -> (f64, f64, f64) {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    (roll, pitch, quat_yaw(q))
}

fn quat_yaw(q: Rotation) -> f64 {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

impl Vehicle {
    /// A car at rest-equilibrium ride height heading along `yaw` at `speed`.
    pub fn new(model: VehicleModel, dt: f64) -> Vehicle {
        let cfg = &model.config;
        let c = &cfg.chassis;
        let s = &cfg.suspension;
        let front = model.magic_formula(Wheel::L1);
        let rear = model.magic_formula(Wheel::L2);

        let a = c.cg_to_front_axle_m;
        let b = c.wheelbase_m - a;
        let h = c.cg_height_m;
        let loads = model.static_loads();
        let corners = Wheel::ALL.map(|wheel| {
            let (x, track) = if wheel.is_front() { (a, c.track_front_m) } else { (-b, c.track_rear_m) };
            let y = if wheel.is_left() { 0.5 * track } else { -0.5 * track };
            let (ride_rate, damping, anti_roll, camber_deg, inertia) = if wheel.is_front() {
                (
                    s.ride_rate_front_npm,
                    s.damping_front_nspm,
                    s.anti_roll_front_npm,
                    s.static_camber_front_deg,
                    cfg.tires.spin_inertia_front_kgm2,
                )
            } else {
                (
                    s.ride_rate_rear_npm,
                    s.damping_rear_nspm,
                    s.anti_roll_rear_npm,
                    s.static_camber_rear_deg,
                    cfg.tires.spin_inertia_rear_kgm2,
                )
            };
            // ISO-W: γ > 0 leans the wheel top to −y (right). Negative camber
            // (top inboard) is γ > 0 on the left and γ < 0 on the right.
            let camber = camber_deg.to_radians();
            let gamma = if wheel.is_left() { -camber } else { camber };
            Corner {
                wheel,
                hardpoint: Vector::new(x, y, -h),
                free_height: loads[wheel.index()] / ride_rate,
                ride_rate,
                damping,
                anti_roll,
                spin_inertia: inertia,
                pressure: model.pressure(wheel),
                gamma,
                mirrored: model.mirrored(wheel),
                omega: 0.0,
                spin_angle: 0.0,
                lag: SlipLag::default(),
                fx_prev: 0.0,
                kxk_prev: 0.0,
                state: TireState::default(),
            }
        });

        let (world, body) = chassis_world(c, dt);
        let mu = cfg.road.friction_scale;
        let wheel_tires = [front.clone(), front.clone(), rear.clone(), rear.clone()];
        let mut v = Vehicle {
            road: Road::uniform(mu),
            wheel_tires,
            wheel_mu: [mu; 4],
            brake_pressure: [0.0; 4],
            request: ActuatorRequest { brake_pressure: [0.0; 4], drive_torque_limit: f64::INFINITY },
            model,
            world,
            body,
            front,
            rear,
            corners,
            steps: 0,
            t: 0.0,
            controls: Controls::default(),
            car_state: CarState::default(),
            prev_velocity: Vector::ZERO,
            accel_world: Vector::ZERO,
            clamp_counts: ClampCounts::default(),
            dt,
        };
        v.reset(0.0, 0.0, 0.0, 0.0);
        v
    }

    /// Places the car at (x, y) heading `yaw`, moving at `speed`, at the ride
    /// height and pitch that carry its weight plus the downforce at that speed,
    /// wheels free-rolling.
    pub fn reset(&mut self, x: f64, y: f64, yaw: f64, speed: f64) {
        let cfg = &self.model.config;
        let c = &cfg.chassis;
        let a = c.cg_to_front_axle_m;
        let b = c.wheelbase_m - a;
        let h = c.cg_height_m;
        let down = 0.5 * cfg.aero.air_density_kgpm3 * cfg.aero.downforce_area_m2 * speed * speed;
        let share = cfg.aero.downforce_front_share;
        let loads = self.model.static_loads();
        let sink = |i: usize, extra: f64| (loads[i] + extra) / self.corners[i].ride_rate;
        // Hardpoint heights that carry the loads, then the pose through them.
        let z_f = self.corners[0].free_height - sink(0, 0.5 * share * down);
        let z_r = self.corners[2].free_height - sink(2, 0.5 * (1.0 - share) * down);
        let pitch = (z_r - z_f) / (a + b);
        let z_cg = z_f + h + a * pitch;
        let rotation = Rotation::from_rotation_z(yaw) * Rotation::from_rotation_y(pitch);
        let body = &mut self.world.bodies[self.body];
        body.set_translation(Vector::new(x, y, z_cg), true);
        body.set_rotation(rotation, true);
        let velocity = Vector::new(speed * yaw.cos(), speed * yaw.sin(), 0.0);
        body.set_linvel(velocity, true);
        body.set_angvel(Vector::ZERO, true);
        self.prev_velocity = velocity;
        self.accel_world = Vector::ZERO;
        self.steps = 0;
        self.t = 0.0;
        self.brake_pressure = [0.0; 4];
        for (k, &fz) in loads.iter().enumerate() {
            let tire = if k < 2 { &self.front } else { &self.rear };
            let re = tire.effective_rolling_radius(fz, speed / 0.25, self.corners[k].pressure);
            let corner = &mut self.corners[k];
            corner.omega = if re > 0.0 { speed / re } else { 0.0 };
            corner.spin_angle = 0.0;
            corner.lag = SlipLag::default();
            corner.fx_prev = 0.0;
        }
        self.update_tire_states_only();
        self.car_state = self.compute_state();
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    /// Puts the car on `road`: each wheel's tire takes the friction under its
    /// contact patch from the next step on.
    pub fn set_road(&mut self, road: Road) {
        self.road = road;
    }

    pub fn road(&self) -> &Road {
        &self.road
    }

    /// The pressures the pedal asks for: the same line pressure at every
    /// wheel, `pedal` × `max_pressure_bar` (the fixed front share is in each
    /// wheel's torque per pressure).
    pub fn pedal_request(&self, pedal: f64) -> ActuatorRequest {
        let p = pedal.clamp(0.0, 1.0) * 1e5 * self.model.config.brakes.max_pressure_bar;
        ActuatorRequest { brake_pressure: [p; 4], drive_torque_limit: f64::INFINITY }
    }

    /// Brake torque per pressure of each wheel [N·m/Pa].
    pub fn brake_gains(&self) -> [f64; 4] {
        let b = &self.model.config.brakes;
        let per_pa = b.max_torque_nm / (1e5 * b.max_pressure_bar);
        let fs = b.front_share;
        [0.5 * fs, 0.5 * fs, 0.5 * (1.0 - fs), 0.5 * (1.0 - fs)].map(|s| s * per_pa)
    }

    pub fn tire_states(&self) -> [TireState; 4] {
        self.corners.each_ref().map(|c| c.state)
    }

    pub fn tire(&self, wheel: Wheel) -> &MagicFormula {
        if wheel.is_front() { &self.front } else { &self.rear }
    }

    /// Road-wheel steer angles for a steering-wheel angle (L1, R1).
    pub fn road_wheel_angles(&self, steer_sw: f64) -> (f64, f64) {
        let st = &self.model.config.steering;
        let c = &self.model.config.chassis;
        let delta = steer_sw / st.ratio;
        if delta.abs() < 1e-9 || st.ackermann == 0.0 {
            return (delta, delta);
        }
        // Exact Ackermann for this mean angle, blended by the Ackermann share.
        let l = c.wheelbase_m;
        let half_t = 0.5 * c.track_front_m;
        let r = l / delta.tan(); // signed turn radius at the axle centre
        let left = (l / (r - half_t)).atan();
        let right = (l / (r + half_t)).atan();
        (delta + st.ackermann * (left - delta), delta + st.ackermann * (right - delta))
    }

    pub fn state(&self) -> CarState {
        self.car_state
    }

    fn compute_state(&self) -> CarState {
        let body = &self.world.bodies[self.body];
        let p = body.translation();
        let q = *body.rotation();
        let (roll, pitch, yaw) = quat_to_euler(q);
        let v = body.linvel();
        let w = body.angvel();
        let (sy, cy) = yaw.sin_cos();
        let vx = v.x * cy + v.y * sy;
        let vy = -v.x * sy + v.y * cy;
        let ax = self.accel_world.x * cy + self.accel_world.y * sy;
        let ay = -self.accel_world.x * sy + self.accel_world.y * cy;
        let mut contact_points = [[0.0; 2]; 4];
        for (k, corner) in self.corners.iter().enumerate() {
            let hp = p + q * corner.hardpoint;
            contact_points[k] = [hp.x, hp.y];
        }
        CarState {
            t: self.t,
            position: [p.x, p.y, p.z],
            yaw,
            roll,
            pitch,
            vx,
            vy,
            yaw_rate: w.z,
            ax,
            ay,
            steer_sw: self.controls.steer_sw,
            contact_points,
            quaternion: [q.x, q.y, q.z, q.w],
            road_mu: self.wheel_mu,
            brake_pressure: self.brake_pressure,
            wheel_speed: self.corners.each_ref().map(|c| c.omega * c.state.re),
            wheel_ground_speed: self.corners.each_ref().map(|c| c.state.vx),
        }
    }

    /// Recomputes the tire states for the current pose without stepping (used
    /// after a reset so the first step sees consistent truth).
    fn update_tire_states_only(&mut self) {
        let saved = self.corners.clone();
        let _ = self.compute_corner_forces(0.0);
        for (k, c) in self.corners.iter_mut().enumerate() {
            let state = c.state;
            *c = saved[k].clone();
            c.state = state;
        }
    }

    /// Advances the car by one step with these controls, the brakes asked
    /// for by the pedal.
    pub fn step(&mut self, controls: Controls) -> Result<()> {
        let request = self.pedal_request(controls.brake);
        self.step_with(controls, &request)
    }

    /// Advances the car by one step: steering and throttle from `controls`,
    /// each wheel's brake pressure following `request` (its lag and rate
    /// limit), the drive torque within the request's limit.
    pub fn step_with(&mut self, controls: Controls, request: &ActuatorRequest) -> Result<()> {
        let b = &self.model.config.brakes;
        let p_max = 1e5 * b.max_pressure_bar;
        let follow = if b.lag_s > 0.0 { 1.0 - (-self.dt / b.lag_s).exp() } else { 1.0 };
        let rate = 1e5 * b.rate_bar_per_s * self.dt;
        for (p, &req) in self.brake_pressure.iter_mut().zip(&request.brake_pressure) {
            let req = if req.is_finite() { req.clamp(0.0, p_max) } else { 0.0 };
            *p += ((req - *p) * follow).clamp(-rate, rate);
        }
        self.request = *request;
        let max_sw = self.model.config.steering.max_steering_wheel_deg.to_radians();
        self.controls = Controls {
            steer_sw: controls.steer_sw.clamp(-max_sw, max_sw),
            throttle: controls.throttle.clamp(0.0, 1.0),
            brake: controls.brake.clamp(0.0, 1.0),
        };
        let dt = self.dt;
        let forces = self.compute_corner_forces(dt);
        let aero = self.aero_forces();
        {
            let body = &mut self.world.bodies[self.body];
            body.reset_forces(false);
            body.reset_torques(false);
            for (force, point, mz) in forces {
                body.add_force_at_point(force, point, true);
                body.add_torque(Vector::new(0.0, 0.0, mz), true);
            }
            for (force, point) in aero {
                body.add_force_at_point(force, point, true);
            }
        }
        self.world.step();
        self.steps += 1;
        self.t = self.steps as f64 * dt;
        let v = self.world.bodies[self.body].linvel();
        self.accel_world = (v - self.prev_velocity) / dt;
        self.prev_velocity = v;
        for c in &mut self.corners {
            c.state.t = self.t;
        }
        self.car_state = self.compute_state();
        self.check_health()
    }

    fn check_health(&self) -> Result<()> {
        let s = &self.car_state;
        if let Some(what) = self.first_non_finite() {
            let at = if s.position[..2].iter().all(|x| x.is_finite()) {
                format!(" at x = {:.1} m, y = {:.1} m", s.position[0], s.position[1])
            } else {
                String::new()
            };
            return Err(Error::simulation(
                self.t,
                format!("non-finite vehicle state (NaN or infinity): {what}{at}"),
            ));
        }
        if s.roll.abs() > 45f64.to_radians() || s.pitch.abs() > 45f64.to_radians() {
            return Err(Error::simulation(
                self.t,
                format!(
                    "rollover: roll {:.1}°, pitch {:.1}° at x = {:.1} m, y = {:.1} m",
                    s.roll.to_degrees(),
                    s.pitch.to_degrees(),
                    s.position[0],
                    s.position[1]
                ),
            ));
        }
        if s.position[2] < 0.0 || s.position[2] > 3.0 {
            return Err(Error::simulation(
                self.t,
                format!("chassis left its envelope: CG height {:.3} m", s.position[2]),
            ));
        }
        Ok(())
    }

    /// The first state quantity that is not finite, by name.
    fn first_non_finite(&self) -> Option<String> {
        let s = &self.car_state;
        if !s.position.iter().all(|x| x.is_finite()) {
            return Some("chassis position".into());
        }
        if !s.quaternion.iter().all(|x| x.is_finite()) {
            return Some("chassis orientation".into());
        }
        if !(s.vx.is_finite() && s.vy.is_finite()) {
            return Some("chassis velocity".into());
        }
        for (w, c) in Wheel::ALL.iter().zip(&self.corners) {
            if !c.omega.is_finite() {
                return Some(format!("{} wheel spin rate", w.name()));
            }
            if !(c.state.fy.is_finite() && c.state.fx.is_finite() && c.state.fz.is_finite()) {
                return Some(format!("{} tire forces", w.name()));
            }
        }
        None
    }

    /// Aero drag (at the centre of pressure) and downforce (split over the
    /// axles), world frame.
    fn aero_forces(&self) -> [(Vector, Vector); 3] {
        let cfg = &self.model.config;
        let aero = &cfg.aero;
        let c = &cfg.chassis;
        let body = &self.world.bodies[self.body];
        let p = body.translation();
        let q = *body.rotation();
        let v = body.linvel();
        let v_h = Vector::new(v.x, v.y, 0.0);
        let speed = v_h.length();
        let half_rho = 0.5 * aero.air_density_kgpm3;
        let drag = -half_rho * aero.drag_area_m2 * speed * v_h;
        let forward = q * Vector::X;
        let u = v.dot(forward);
        let lift = half_rho * aero.downforce_area_m2 * u * u;
        let down_dir = q * Vector::new(0.0, 0.0, -1.0);
        let z_cp = aero.pressure_centre_height_m - c.cg_height_m;
        let a = c.cg_to_front_axle_m;
        let b = c.wheelbase_m - a;
        let cp = p + q * Vector::new(0.0, 0.0, z_cp);
        let front = p + q * Vector::new(a, 0.0, z_cp);
        let rear = p + q * Vector::new(-b, 0.0, z_cp);
        [
            (drag, cp),
            (down_dir * (lift * aero.downforce_front_share), front),
            (down_dir * (lift * (1.0 - aero.downforce_front_share)), rear),
        ]
    }

    /// Suspension, wheel spin and tire forces of the four corners; advances
    /// the spin and slip states by `dt` (0 = evaluate only). Returns, per
    /// corner, the world force, its point of application and the aligning
    /// moment about world z.
    fn compute_corner_forces(&mut self, dt: f64) -> [(Vector, Vector, f64); 4] {
        let cfg = &self.model.config;
        let body = &self.world.bodies[self.body];
        let p = body.translation();
        let q = *body.rotation();
        let yaw = quat_yaw(q);
        let (steer_l, steer_r) = self.road_wheel_angles(self.controls.steer_sw);

        // Suspension deflections first: the anti-roll bars couple left and right.
        let mut deflection = [0.0; 4];
        let mut points = [Vector::ZERO; 4];
        let mut velocities = [Vector::ZERO; 4];
        for (k, c) in self.corners.iter().enumerate() {
            let hp = p + q * c.hardpoint;
            points[k] = hp;
            velocities[k] = body.velocity_at_point(hp);
            deflection[k] = c.free_height - hp.z;
        }
        let mut fz = [0.0; 4];
        for k in 0..4 {
            let c = &self.corners[k];
            let other = k ^ 1; // L1<->R1, L2<->R2
            let spring = c.ride_rate * deflection[k] - c.damping * velocities[k].z;
            let bar = c.anti_roll * (deflection[k] - deflection[other]);
            // Only pressed tires carry load; a lifted wheel has Fz = 0.
            fz[k] = if deflection[k] > 0.0 { (spring + bar).max(0.0) } else { 0.0 };
        }

        // Driveline and brakes.
        let dl = &cfg.driveline;
        let throttle = self.controls.throttle;
        let rear_speed = 0.5 * (self.corners[2].omega + self.corners[3].omega);
        let power_limited = dl.max_power_w / rear_speed.abs().max(1.0);
        let limit = self.request.drive_torque_limit.max(0.0);
        let mut axle_torque = (throttle * dl.max_axle_torque_nm.min(power_limited)).min(limit);
        if throttle <= 0.0 && rear_speed > 1.0 {
            axle_torque -= dl.engine_brake_nm;
        }
        let coupling = dl.diff_coupling_nms * (self.corners[2].omega - self.corners[3].omega);
        let drive = [0.0, 0.0, 0.5 * axle_torque - 0.5 * coupling, 0.5 * axle_torque + 0.5 * coupling];
        let gains = self.brake_gains();
        let brake: [f64; 4] = std::array::from_fn(|k| self.brake_pressure[k] * gains[k]);

        // The road under each patch: a wheel's tire is rebuilt only when the
        // friction under it changes.
        for (k, point) in points.iter().enumerate() {
            let mu = self.road.mu_at(point.x, point.y);
            if mu != self.wheel_mu[k] {
                let params = self.model.tire_params(Wheel::ALL[k]);
                let tires = &self.model.config.tires;
                let options = MfOptions { alpha_star: tires.alpha_star, limit_checks: tires.limit_checks };
                self.wheel_tires[k] = MountedTire::new(params, side(Wheel::ALL[k]), mu, options).mf;
                self.wheel_mu[k] = mu;
            }
        }

        let mut out = [(Vector::ZERO, Vector::ZERO, 0.0); 4];
        let t = (self.steps + 1) as f64 * dt;
        for k in 0..4 {
            let tire = &self.wheel_tires[k];
            let c = &mut self.corners[k];
            let steer = match c.wheel {
                Wheel::L1 => steer_l,
                Wheel::R1 => steer_r,
                _ => 0.0,
            };
            let heading = yaw + steer;
            let (sh, ch) = heading.sin_cos();
            let vel = velocities[k];
            let vcx = vel.x * ch + vel.y * sh;
            let vcy = -vel.x * sh + vel.y * ch;
            let load = fz[k];
            let re = tire.effective_rolling_radius(load, c.omega, c.pressure);
            let loaded_radius =
                (tire.params.unloaded_radius - load / tire.params.vertical_stiffness.max(1.0)).max(0.05);
            let (sigma_k, sigma_a) = tire.relaxation_lengths(load.max(1.0), c.pressure, c.gamma);
            let sigma_k = sigma_k.max(0.01);
            let sigma_a = sigma_a.max(0.01);

            if dt > 0.0 {
                // Spin and longitudinal deflection together, linearised
                // backward Euler: the wheel-spin mode is stiff at low speed.
                // The zero-slip stiffness as the slope keeps the update damped
                // everywhere (beyond the peak too); the fixed point is exact.
                let kx = c.kxk_prev.abs() / sigma_k; // dFx/du
                let ax = dt * vcx.abs() / sigma_k;
                // ISO-W My < 0 resists forward rolling; faded out near
                // standstill, where its sign would flip with speed noise.
                let fade = (vcx.abs() / tire.params.vxlow.max(0.1)).min(1.0);
                let rolling = c.state.my * fade;
                let t_brake = brake[k];
                let solve = |brake_sign: f64| {
                    let t_net = drive[k] - brake_sign * t_brake + rolling;
                    // [1+ax, -dt·re] [u1]   [u0 - dt·vcx]
                    // [dt·R·kx, I   ] [Ω1] = [I·Ω0 + dt·(t_net - R·Fx0 + R·kx·u0)]
                    let m11 = 1.0 + ax;
                    let m12 = -dt * re;
                    let m21 = dt * loaded_radius * kx;
                    let m22 = c.spin_inertia;
                    let r1 = c.lag.u - dt * vcx;
                    let r2 = c.spin_inertia * c.omega
                        + dt * (t_net - loaded_radius * c.fx_prev + loaded_radius * kx * c.lag.u);
                    let det = m11 * m22 - m12 * m21;
                    let u1 = (r1 * m22 - m12 * r2) / det;
                    let w1 = (m11 * r2 - m21 * r1) / det;
                    (u1, w1)
                };
                let sign0 = if c.omega.abs() > 1e-6 { c.omega.signum() } else { 1.0 };
                let (mut u1, mut w1) = solve(sign0);
                if t_brake > 0.0 && w1 * sign0 < 0.0 {
                    // The brake stops the wheel within the step: locked.
                    w1 = 0.0;
                    u1 = (c.lag.u - dt * vcx) / (1.0 + ax);
                }
                // The lateral deflection v follows its own first-order law;
                // u is set by the coupled spin solve just below.
                c.lag.step_lateral(dt, vcy, vcx, sigma_a);
                c.lag.u = u1.clamp(-1.5 * sigma_k, 1.5 * sigma_k);
                c.omega = w1;
                c.spin_angle += w1 * dt;
            }
            let kappa = (c.lag.u / sigma_k).clamp(-1.5, 1.5);
            let alpha = (c.lag.v / sigma_a).atan();
            let input = SlipInput {
                fz: load,
                kappa,
                alpha,
                gamma: c.gamma,
                // Our lagged slips already carry the direction of sliding
                // (κ' ∝ −Vsx, α' ∝ Vcy over |Vcx|), so the MF gets |Vcx|.
                vx: vcx.abs(),
                pressure: c.pressure,
                omega: c.omega,
            };
            let mf = tire.eval(&input, c.mirrored);
            if dt > 0.0 {
                self.clamp_counts.record(mf.clamped);
            }
            let (fx, fy) = if load > 0.0 { (mf.fx, mf.fy) } else { (0.0, 0.0) };
            c.fx_prev = fx;
            c.kxk_prev = mf.kxk;
            c.state = TireState {
                t,
                fz: load,
                fx,
                fy,
                mz: if load > 0.0 { mf.mz } else { 0.0 },
                my: if load > 0.0 { mf.my } else { 0.0 },
                alpha,
                kappa,
                gamma: c.gamma,
                vx: vcx,
                vy: vcy,
                omega: c.omega,
                spin_angle: c.spin_angle,
                steer,
                re,
                pressure: c.pressure,
                mu_x: mf.mu_x,
                mu_y: mf.mu_y,
            };
            let force = Vector::new(fx * ch - fy * sh, fx * sh + fy * ch, load);
            let contact = Vector::new(points[k].x, points[k].y, 0.0);
            out[k] = (force, contact, c.state.mz);
        }
        out
    }
}

/// The rapier world of the chassis: one dynamic body (no collider) of the
/// chassis' mass and inertia at its CG height, stepped once per `dt`.
fn chassis_world(c: &config::ChassisConfig, dt: f64) -> (PhysicsWorld, RigidBodyHandle) {
    let h = c.cg_height_m;
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -GRAVITY);
    world.integration_parameters.dt = dt;
    // One substep: the chassis has no contacts or joints to resolve, and
    // the corner forces are computed once per step anyway (4 substeps, the
    // default, cost a third of the vehicle's time and changed the sweep's
    // errors in the third digit).
    world.integration_parameters.num_solver_iterations = 1;
    // Nor any position error to stabilize or collider to sweep for CCD:
    // without those passes a step runs 3 % fewer instructions (callgrind),
    // with bit-identical results.
    world.integration_parameters.num_internal_stabilization_iterations = 0;
    world.integration_parameters.max_ccd_substeps = 0;
    let mass = MassProperties::new(
        Vector::ZERO,
        c.mass_kg,
        Vector::new(c.roll_inertia_kgm2, c.pitch_inertia_kgm2, c.yaw_inertia_kgm2),
    );
    let body = world.insert_body(
        RigidBodyBuilder::dynamic()
            .additional_mass_properties(mass)
            .can_sleep(false)
            .translation(Vector::new(0.0, 0.0, h)),
    );
    (world, body)
}

/// The wall time \[s] of `steps` rapier steps of the chassis alone, with a
/// force and a torque applied as the car applies its corner forces: the
/// fixed cost of the physics engine in every vehicle step (`itire bench`).
pub fn bench_chassis_steps(model: &VehicleModel, steps: usize) -> f64 {
    let (mut world, body) = chassis_world(&model.config.chassis, 1e-3);
    let weight = model.config.chassis.mass_kg * GRAVITY;
    let start = std::time::Instant::now();
    for _ in 0..steps {
        let b = &mut world.bodies[body];
        b.reset_forces(false);
        b.reset_torques(false);
        // Four corner forces and aligning moments, three aero forces.
        for k in 0..4 {
            let point = Vector::new(if k < 2 { 1.5 } else { -1.5 }, if k % 2 == 0 { 0.7 } else { -0.7 }, 0.0);
            b.add_force_at_point(Vector::new(0.0, 0.0, 0.25 * weight), point, true);
            b.add_torque(Vector::new(0.0, 0.0, 1.0), true);
        }
        for _ in 0..3 {
            b.add_force_at_point(Vector::ZERO, Vector::new(0.0, 0.0, 0.3), true);
        }
        world.step();
    }
    start.elapsed().as_secs_f64()
}

/// The side of the car a wheel is on.
fn side(wheel: Wheel) -> Side {
    if wheel.is_left() { Side::Left } else { Side::Right }
}
