//! Rerun recorder: a run as a Rerun recording (`.rrd` file, a running viewer,
//! or a viewer spawned from PATH) that carries its own layout (blueprint) and
//! name. Entity layout and layout: docs/rerun.md.
//!
//! - `world` (Z-up view coordinates), `world/course/{cones,centerline}`,
//!   `world/car` (pose + chassis box), `world/car/chase_camera` (the 3D
//!   eye's mount), `world/car/wheels/{L1,R1,L2,R2}` (steer and spin),
//!   `world/car/forces/{wheel}/{truth,estimate}` (arrows: horizontal, load),
//!   `world/trajectory` (+ `/tail`);
//! - `tires/{wheel}/{alpha,fz,fx,fy}/{truth,estimate,nowcast}` (each estimate
//!   at the instant it describes), `tires/{wheel}/features/{name}` (offsets at
//!   theirs), `tires/{wheel}/grip/{truth,estimate,valid,region}` (friction
//!   utilization and the estimate's validity), `tires/{wheel}/strain/{gauge}` (`--log-strain` only),
//!   `car/{speed,yaw_rate,ay,steer}`;
//! - `verdicts` (text log: summary, verdict, or the error that stopped the run).
//!
//! Timeline `sim_time` (duration). Everything is buffered and sent with
//! `send_columns` (one chunk per entity and flush), which is far cheaper than
//! one `log` call per sample; the truth scalars are kept at the full step
//! rate, the 3D view at `rate_hz`. The recording is closed (footer written)
//! in `finish`, in `abort` and, as a last resort, in `Drop`.

use crate::cosim::{RunInfo, RunSummary, StepObserver, StepView, WheelGeometry};
use crate::error::{Error, InputError, Result};
use crate::types::{Feature, Features, Wheel};
use rerun::{RecordingStream, TimeColumn};
use std::time::Duration;

pub use super::{RerunOptions, Sink, sweep_file, sweep_file_name};

const TIMELINE: &str = "sim_time";
const TRUTH_COLOR: [u8; 3] = [46, 160, 67];
const ESTIMATE_COLOR: [u8; 3] = [240, 120, 20];
const NOWCAST_COLOR: [u8; 3] = [150, 90, 200];
/// Force arrows, two per wheel and kind: the wheel load (vertical) and the
/// horizontal force (Fx, Fy) on their own scales [m/N], so that a 1 kN side
/// force is as long as a 4 kN load (a 2 kN load is a 0.5 m arrow).
const LOAD_SCALE: f64 = 1.0 / 4000.0;
const HORIZONTAL_SCALE: f64 = 1.0 / 1000.0;
/// Rows per chunk a file recording aims at (the fastest series): fewer,
/// larger chunks cost less to encode than one per entity and 2 s.
const FILE_CHUNK_ROWS: f64 = 32768.0;
/// The chase camera, in the car's frame: behind, above, looking down at it.
const CHASE_CAMERA: [f64; 3] = [-5.5, 0.0, 2.2];
const CHASE_FOV_Y_DEG: f64 = 55.0;
const CHASE_CAMERA_ENTITY: &str = "world/car/chase_camera";
const QUANTITIES: [(&str, &str, &str); 4] =
    [("alpha", "α", "deg"), ("fz", "Fz", "N"), ("fx", "Fx", "N"), ("fy", "Fy", "N")];
/// The grip series of a wheel, under `tires/{wheel}/grip/`: the truth's and
/// the estimate's friction utilization, and the estimate's validity (1 valid)
/// and slip region (0 unknown, 1 below, 2 near, 3 at or past the force peak).
const GRIP_SERIES: [(&str, &str); 4] = [
    ("truth", "utilization truth"),
    ("estimate", "utilization estimate"),
    ("valid", "valid (1) or not (0)"),
    ("region", "slip region (1 below, 2 near, 3 peak)"),
];
const CAR_SERIES: [(&str, &str); 4] = [
    ("speed", "speed [km/h]"),
    ("yaw_rate", "yaw rate [deg/s]"),
    ("ay", "ay [m/s²]"),
    ("steer", "steering wheel [deg]"),
];

/// Is a viewer spawnable here? Checks for a display and a `rerun` on PATH,
/// so `--spawn` fails at once with a clear message instead of after the
/// SDK's 5 s connection timeout.
pub fn check_spawn() -> Result<()> {
    let has = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    if !has("DISPLAY") && !has("WAYLAND_DISPLAY") {
        return Err(Error::usage(
            "--spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); \
             record with --rrd FILE and open it elsewhere with `rerun FILE`",
        ));
    }
    let on_path = std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("rerun").is_file()));
    if !on_path {
        return Err(Error::usage(
            "--spawn: no `rerun` viewer on PATH (install it with `pip install rerun-sdk==0.36.3`)",
        ));
    }
    Ok(())
}

/// Is anything listening at the viewer URL? The SDK's gRPC sink blocks for
/// good once its queue is full when nobody ever answers, so `--connect`
/// checks first (2 s) and fails with a clear message instead of hanging.
pub fn check_connect(url: &str) -> Result<()> {
    use std::net::{TcpStream, ToSocketAddrs};
    let bad = |m: &str| Error::usage(format!("--connect {url}: {m}"));
    let rest =
        url.split_once("://").map(|(_, r)| r).ok_or_else(|| bad("expected rerun+http://HOST:PORT/proxy"))?;
    let authority = rest.split('/').next().unwrap_or("");
    let authority = if authority.contains(':') {
        authority.to_string()
    } else {
        format!("{authority}:{}", rerun::DEFAULT_SERVER_PORT)
    };
    let addrs: Vec<_> =
        authority.to_socket_addrs().map_err(|e| bad(&format!("cannot resolve {authority}: {e}")))?.collect();
    if addrs.iter().any(|a| TcpStream::connect_timeout(a, Duration::from_secs(2)).is_ok()) {
        Ok(())
    } else {
        Err(bad(&format!(
            "no Rerun viewer is listening at {authority} (start one with `rerun`, or record with --rrd FILE)"
        )))
    }
}

fn rr_err(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Other(format!("rerun: {what}: {e}"))
}

/// One scalar series: (t, value) pairs waiting to be sent.
#[derive(Default)]
struct Series {
    t: Vec<f64>,
    v: Vec<f64>,
}

impl Series {
    fn push(&mut self, t: f64, v: f64) {
        self.t.push(t);
        self.v.push(v);
    }
}

#[derive(Default)]
struct PoseBuf {
    t: Vec<f64>,
    translation: Vec<[f32; 3]>,
    rotation: Vec<[f32; 4]>,
}

#[derive(Default)]
struct ArrowBuf {
    t: Vec<f64>,
    origin: Vec<[f32; 3]>,
    vector: Vec<[f32; 3]>,
}

/// Quaternion (x, y, z, w) of a rotation by `angle` about a unit axis.
fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let (s, c) = (0.5 * angle).sin_cos();
    [axis[0] * s, axis[1] * s, axis[2] * s, c]
}

/// Hamilton product a·b, (x, y, z, w).
fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn f32s<const N: usize>(a: [f64; N]) -> [f32; N] {
    a.map(|v| v as f32)
}

pub struct RerunRecorder {
    rec: Option<RecordingStream>,
    sink: Sink,
    log_strain: bool,
    period_3d: f64,
    next_3d: f64,
    /// Sim time between two sends (small for live viewers, large for files).
    flush_every: f64,
    last_flush: f64,
    last_t: f64,
    traj_every: f64,
    next_traj: f64,
    wheels: [WheelGeometry; 4],
    cg_height: f64,
    gauge_names: Vec<String>,
    truth: [[Series; 4]; 4],
    estimate: [[Series; 4]; 4],
    nowcast: [[Series; 4]; 4],
    /// Per wheel, [`GRIP_SERIES`].
    grip: [[Series; 4]; 4],
    car: [Series; 4],
    features: [[Series; Feature::COUNT]; 4],
    strain: [Vec<Series>; 4],
    car_pose: PoseBuf,
    wheel_pose: [PoseBuf; 4],
    arrows: [[ArrowBuf; 2]; 4],
    trajectory: Vec<[f32; 3]>,
    /// Trajectory snapshots (t, points so far) every `traj_every`: the strip
    /// grows in the view.
    traj_rows: Vec<(f64, Vec<[f32; 3]>)>,
    /// The points since the last snapshot, at every 3D step (the strip's
    /// tail, so the drawn path reaches the car instead of lagging it).
    tail_rows: Vec<(f64, Vec<[f32; 3]>)>,
    /// Index in `trajectory` where the tail starts (the last snapshot's end).
    tail_from: usize,
    /// Passage time of the last estimate logged per wheel.
    last_estimate: [f64; 4],
    error: Option<Error>,
    closed: bool,
}

impl RerunRecorder {
    pub fn create(opts: &RerunOptions) -> Result<RerunRecorder> {
        if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0 && opts.rate_hz <= 1e6) {
            return Err(Error::usage(format!(
                "--rrd-rate-hz {}: expected a rate in (0, 1e6] Hz",
                opts.rate_hz
            )));
        }
        let builder = rerun::RecordingStreamBuilder::new("itire").enabled(true);
        let rec = match &opts.sink {
            Sink::File(path) => {
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    crate::error::create_dir_all(dir)?;
                }
                builder
                    .save(path)
                    .map_err(|e| InputError::new(path, format!("cannot write the recording: {e}")))?
            }
            Sink::Connect(url) => {
                check_connect(url)?;
                builder
                    .connect_grpc_opts(url.clone())
                    .map_err(|e| Error::usage(format!("--connect {url}: {e}")))?
            }
            Sink::Spawn => {
                check_spawn()?;
                builder.spawn().map_err(|e| rr_err("cannot spawn a viewer", e))?
            }
        };
        // No wall-clock column: smaller files, and the content depends on the
        // simulation only.
        rec.set_log_time_enabled(false);
        let live = !matches!(opts.sink, Sink::File(_));
        Ok(RerunRecorder {
            rec: Some(rec),
            sink: opts.sink.clone(),
            log_strain: opts.log_strain,
            period_3d: 1.0 / opts.rate_hz,
            next_3d: 0.0,
            // Files: set in `begin` from the step (FILE_CHUNK_ROWS).
            flush_every: if live { 0.1 } else { 2.0 },
            last_flush: 0.0,
            last_t: 0.0,
            traj_every: 0.5,
            next_traj: 0.0,
            wheels: [WheelGeometry { centre: [0.0; 3], radius: 0.3, width: 0.2 }; 4],
            cg_height: 0.3,
            gauge_names: Vec::new(),
            truth: Default::default(),
            estimate: Default::default(),
            nowcast: Default::default(),
            grip: Default::default(),
            car: Default::default(),
            features: Default::default(),
            strain: Default::default(),
            car_pose: Default::default(),
            wheel_pose: Default::default(),
            arrows: Default::default(),
            trajectory: Vec::new(),
            traj_rows: Vec::new(),
            tail_rows: Vec::new(),
            tail_from: 0,
            last_estimate: [f64::NAN; 4],
            error: None,
            closed: false,
        })
    }

    /// Remembers the first logging error (the observer hooks cannot return one).
    fn note(&mut self, r: std::result::Result<(), impl std::fmt::Display>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            self.error = Some(rr_err("logging failed", e));
        }
    }

    fn log_static_all(&mut self, info: &RunInfo<'_>) -> std::result::Result<(), rerun::RecordingStreamError> {
        let Some(rec) = self.rec.as_ref() else { return Ok(()) };
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        // The 3D view's eye rides this camera (blueprint): it follows the car.
        let pitch = (CHASE_CAMERA[2] / -CHASE_CAMERA[0]).atan();
        let (sp, cp) = pitch.sin_cos();
        // Columns: the camera's right, down and forward axes (RDF) in the car frame.
        let axes = [[0.0, -1.0, 0.0], [-sp as f32, 0.0, -cp as f32], [cp as f32, 0.0, -sp as f32]];
        rec.log_static(
            CHASE_CAMERA_ENTITY,
            &rerun::Transform3D::from_translation_mat3x3(
                f32s(CHASE_CAMERA),
                rerun::datatypes::Mat3x3::from(axes),
            ),
        )?;
        rec.log_static(
            CHASE_CAMERA_ENTITY,
            // Invisible: the eye looks through it, it is not part of the scene.
            &rerun::Pinhole::from_fov_and_aspect_ratio(CHASE_FOV_Y_DEG.to_radians() as f32, 16.0 / 9.0)
                .with_image_plane_distance(0.01)
                .with_color(rerun::Color::from_unmultiplied_rgba(0, 0, 0, 0))
                .with_line_width(0.0),
        )?;
        if let Some(course) = info.course {
            let n = course.cones.len();
            rec.log_static(
                "world/course/cones",
                &rerun::Cylinders3D::from_lengths_and_radii(
                    std::iter::repeat_n(0.5f32, n),
                    course.cones.iter().map(|c| c.radius as f32),
                )
                .with_centers(course.cones.iter().map(|c| [c.x as f32, c.y as f32, 0.25]))
                .with_colors(std::iter::repeat_n(rerun::Color::from_rgb(255, 110, 0), n)),
            )?;
            let line: Vec<[f32; 3]> =
                course.centerline(0.5).into_iter().map(|[x, y]| [x as f32, y as f32, 0.005]).collect();
            rec.log_static(
                "world/course/centerline",
                &rerun::LineStrips3D::new([line])
                    .with_radii([0.03])
                    .with_colors([rerun::Color::from_rgb(120, 120, 255)]),
            )?;
        }
        // Chassis box: from the front wheels' leading edge to the rear axle
        // plus a radius, between the wheels, from the floor up.
        let fw = &info.wheels[0];
        let rw = &info.wheels[2];
        let x_front = fw.centre[0] + fw.radius;
        let x_rear = rw.centre[0] - 0.5 * rw.radius;
        let half_w = (0.5 * (fw.centre[1] - info.wheels[1].centre[1]) - 0.5 * fw.width - 0.03).max(0.2);
        let z_floor = 0.05 - info.cg_height;
        let z_top = z_floor + 0.7;
        rec.log_static(
            "world/car",
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [[(0.5 * (x_front + x_rear)) as f32, 0.0, (0.5 * (z_floor + z_top)) as f32]],
                [[(0.5 * (x_front - x_rear)) as f32, half_w as f32, (0.5 * (z_top - z_floor)) as f32]],
            )
            .with_colors([rerun::Color::from_rgb(200, 30, 30)]),
        )?;
        for (k, w) in Wheel::ALL.iter().enumerate() {
            let g = &info.wheels[k];
            let path = format!("world/car/wheels/{w}");
            // Cylinders have their axis along local z: turn it onto the axle (y).
            let to_axle = axis_angle([1.0, 0.0, 0.0], -std::f64::consts::FRAC_PI_2);
            rec.log_static(
                path.as_str(),
                &rerun::Cylinders3D::from_lengths_and_radii([g.width as f32], [g.radius as f32])
                    .with_quaternions([rerun::Quaternion::from_xyzw(f32s(to_axle))])
                    .with_colors([rerun::Color::from_rgb(75, 75, 75)]),
            )?;
            // Two spokes on the outer face so the spin is visible.
            let r = g.radius as f32;
            let y = (0.5 * g.width + 0.01) as f32 * if w.is_left() { 1.0 } else { -1.0 };
            rec.log_static(
                path.as_str(),
                &rerun::LineStrips3D::new([[[-r, y, 0.0], [r, y, 0.0]], [[0.0, y, -r], [0.0, y, r]]])
                    .with_radii([0.015])
                    .with_colors([rerun::Color::from_rgb(230, 230, 230)]),
            )?;
            // The truth thicker than the estimate drawn on it: both stay visible.
            for (kind, color, radius) in [("truth", TRUTH_COLOR, 0.05), ("estimate", ESTIMATE_COLOR, 0.03)] {
                rec.log_static(
                    format!("world/car/forces/{w}/{kind}").as_str(),
                    &rerun::Arrows3D::update_fields()
                        .with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])])
                        .with_radii([radius]),
                )?;
            }
            for (q, sym, unit) in QUANTITIES {
                for (kind, color) in
                    [("truth", TRUTH_COLOR), ("estimate", ESTIMATE_COLOR), ("nowcast", NOWCAST_COLOR)]
                {
                    // The estimate is logged once per new value and held: a staircase.
                    let mode = if kind != "estimate" {
                        rerun::components::InterpolationMode::Linear
                    } else {
                        rerun::components::InterpolationMode::StepAfter
                    };
                    rec.log_static(
                        format!("tires/{w}/{q}/{kind}").as_str(),
                        &rerun::SeriesLines::new()
                            .with_names([format!("{w} {sym} {kind} [{unit}]")])
                            .with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])])
                            .with_interpolation_mode(mode),
                    )?;
                }
            }
            for (i, (name, label)) in GRIP_SERIES.iter().enumerate() {
                let color = if i == 0 { TRUTH_COLOR } else { ESTIMATE_COLOR };
                let mode = if i == 0 {
                    rerun::components::InterpolationMode::Linear
                } else {
                    rerun::components::InterpolationMode::StepAfter
                };
                rec.log_static(
                    format!("tires/{w}/grip/{name}").as_str(),
                    &rerun::SeriesLines::new()
                        .with_names([format!("{w} {label}")])
                        .with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])])
                        .with_interpolation_mode(mode),
                )?;
            }
            for f in Feature::ALL {
                rec.log_static(
                    format!("tires/{w}/features/{}", f.name()).as_str(),
                    &rerun::SeriesPoints::new().with_names([format!("{w} {} [µε]", f.name())]),
                )?;
            }
            if self.log_strain {
                for g in &info.gauge_names {
                    rec.log_static(
                        format!("tires/{w}/strain/{g}").as_str(),
                        &rerun::SeriesLines::new().with_names([format!("{w} {g} [µε]")]),
                    )?;
                }
            }
        }
        for (name, label) in CAR_SERIES {
            rec.log_static(format!("car/{name}").as_str(), &rerun::SeriesLines::new().with_names([label]))?;
        }
        for path in ["world/trajectory", "world/trajectory/tail"] {
            rec.log_static(
                path,
                &rerun::LineStrips3D::update_fields()
                    .with_radii([0.04])
                    .with_colors([rerun::Color::from_rgb(30, 120, 220)]),
            )?;
        }
        Ok(())
    }

    /// Sends everything buffered as columns (one chunk per entity).
    fn send(&mut self) -> std::result::Result<(), rerun::RecordingStreamError> {
        let Some(rec) = self.rec.as_ref() else { return Ok(()) };
        let times = |t: &[f64]| TimeColumn::new_duration_secs(TIMELINE, t.iter().copied());
        let scalars = |path: &str, s: &mut Series| -> std::result::Result<(), rerun::RecordingStreamError> {
            if !s.t.is_empty() {
                rec.send_columns(
                    path,
                    [times(&s.t)],
                    rerun::Scalars::new(s.v.iter().copied()).columns_of_unit_batches()?,
                )?;
                s.t.clear();
                s.v.clear();
            }
            Ok(())
        };
        // One home for flushing a buffered pose track (the car and each wheel).
        let poses = |path: &str, p: &mut PoseBuf| -> std::result::Result<(), rerun::RecordingStreamError> {
            if !p.t.is_empty() {
                rec.send_columns(
                    path,
                    [times(&p.t)],
                    rerun::Transform3D::update_fields()
                        .with_many_translation(p.translation.drain(..))
                        .with_many_quaternion(p.rotation.drain(..).map(rerun::Quaternion::from_xyzw))
                        .columns_of_unit_batches()?,
                )?;
                p.t.clear();
            }
            Ok(())
        };
        for (k, w) in Wheel::ALL.iter().enumerate() {
            for (i, (q, _, _)) in QUANTITIES.iter().enumerate() {
                scalars(&format!("tires/{w}/{q}/truth"), &mut self.truth[k][i])?;
                scalars(&format!("tires/{w}/{q}/estimate"), &mut self.estimate[k][i])?;
                scalars(&format!("tires/{w}/{q}/nowcast"), &mut self.nowcast[k][i])?;
            }
            for (i, (name, _)) in GRIP_SERIES.iter().enumerate() {
                scalars(&format!("tires/{w}/grip/{name}"), &mut self.grip[k][i])?;
            }
            for f in Feature::ALL {
                scalars(&format!("tires/{w}/features/{}", f.name()), &mut self.features[k][f.index()])?;
            }
            for (g, s) in self.gauge_names.iter().zip(self.strain[k].iter_mut()) {
                scalars(&format!("tires/{w}/strain/{g}"), s)?;
            }
            poses(&format!("world/car/wheels/{w}"), &mut self.wheel_pose[k])?;
            for (j, kind) in ["truth", "estimate"].iter().enumerate() {
                let a = &mut self.arrows[k][j];
                if !a.t.is_empty() {
                    rec.send_columns(
                        format!("world/car/forces/{w}/{kind}").as_str(),
                        [times(&a.t)],
                        rerun::Arrows3D::update_fields()
                            .with_origins(a.origin.drain(..))
                            .with_vectors(a.vector.drain(..))
                            .columns(std::iter::repeat_n(2, a.t.len()))?,
                    )?;
                    a.t.clear();
                }
            }
        }
        for (i, (name, _)) in CAR_SERIES.iter().enumerate() {
            scalars(&format!("car/{name}"), &mut self.car[i])?;
        }
        poses("world/car", &mut self.car_pose)?;
        for (path, rows) in
            [("world/trajectory", &mut self.traj_rows), ("world/trajectory/tail", &mut self.tail_rows)]
        {
            if !rows.is_empty() {
                let t: Vec<f64> = rows.iter().map(|r| r.0).collect();
                rec.send_columns(
                    path,
                    [times(&t)],
                    rerun::LineStrips3D::update_fields()
                        .with_strips(rows.drain(..).map(|r| r.1))
                        .columns_of_unit_batches()?,
                )?;
            }
        }
        Ok(())
    }

    fn text(
        &self,
        t: f64,
        level: &str,
        text: String,
    ) -> std::result::Result<(), rerun::RecordingStreamError> {
        let Some(rec) = self.rec.as_ref() else { return Ok(()) };
        rec.send_columns(
            "verdicts",
            [TimeColumn::new_duration_secs(TIMELINE, [t])],
            rerun::TextLog::update_fields().with_text(text).with_level(level).columns_of_unit_batches()?,
        )
    }

    /// Sends what is buffered, the full trajectory, flushes and closes the
    /// stream (for a file: writes the footer). Idempotent.
    fn close(&mut self) -> Result<()> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        if self.trajectory.len() > 1 {
            self.traj_rows.push((self.last_t, self.trajectory.clone()));
        }
        let sent = self.send();
        self.note(sent);
        let Some(rec) = self.rec.take() else { return Ok(()) };
        let flushed = match &self.sink {
            Sink::File(_) => {
                let r = rec.flush_blocking();
                // Writes the footer (and joins the writer) now, not at some later drop.
                rec.finalize_deferred_sinks();
                drop(rec);
                r
            }
            // A viewer that went away must not hang the run: the SDK's gRPC
            // sink would block forever in its drop, so a failed stream is
            // leaked (its threads end with the process).
            _ => {
                let r = rec.flush_with_timeout(Duration::from_secs(60));
                if r.is_ok() {
                    drop(rec);
                } else {
                    std::mem::forget(rec);
                }
                r
            }
        };
        if let Err(e) = flushed {
            let what = match &self.sink {
                Sink::File(p) => format!("cannot write {}", p.display()),
                Sink::Connect(url) => format!("viewer at {url} not reachable"),
                Sink::Spawn => "spawned viewer not reachable".into(),
            };
            return Err(rr_err(&what, e));
        }
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Closes the recording and reports any logging error.
    pub fn commit(mut self) -> Result<()> {
        self.close()
    }
}

impl Drop for RerunRecorder {
    fn drop(&mut self) {
        // A run that ended early (error, panic unwinding) still leaves a
        // recording with its footer.
        let _ = self.close();
    }
}

impl StepObserver for RerunRecorder {
    fn begin(&mut self, info: &RunInfo<'_>) {
        self.wheels = info.wheels;
        self.cg_height = info.cg_height;
        self.gauge_names = info.gauge_names.clone();
        if self.log_strain {
            self.strain =
                std::array::from_fn(|_| info.gauge_names.iter().map(|_| Series::default()).collect());
        }
        if !matches!(self.sink, Sink::File(_)) {
        } else if self.log_strain {
            self.flush_every = 1.0;
        } else {
            self.flush_every = FILE_CHUNK_ROWS * info.dt;
        }
        let r = self.log_static_all(info);
        self.note(r);
        if let Some(rec) = self.rec.as_ref() {
            let named = rec.send_recording_name(recording_name(info)).map_err(|e| e.to_string());
            let r = named.and_then(|()| send_blueprint(rec, self.log_strain));
            self.note(r);
        }
    }

    fn wants_signals(&self) -> bool {
        self.log_strain
    }

    fn signals(&mut self, wheel: Wheel, samples: Vec<(f64, Vec<f64>)>) {
        let series = &mut self.strain[wheel.index()];
        for (t, values) in samples {
            for (s, v) in series.iter_mut().zip(values) {
                s.push(t, v);
            }
        }
    }

    fn step(&mut self, step: StepView<'_>) {
        let StepView { car, tires, held: estimates, nowcast, .. } = step;
        let t = car.t;
        self.last_t = t;
        for k in 0..4 {
            let s = &tires[k];
            for (i, v) in [s.alpha.to_degrees(), s.fz, s.fx, s.fy].into_iter().enumerate() {
                self.truth[k][i].push(t, v);
            }
            let truth_grip = crate::scoring::truth_utilization(s);
            if truth_grip.is_finite() {
                self.grip[k][0].push(t, truth_grip);
            }
            // Only new estimates (the viewer holds them: StepAfter), each at
            // the instant it describes, where it is scored against the truth
            // (it was released up to a station gap later).
            if let Some(e) = &estimates[k]
                && e.t.to_bits() != self.last_estimate[k].to_bits()
            {
                self.last_estimate[k] = e.t;
                for (i, v) in [e.alpha.to_degrees(), e.fz, e.fx, e.fy].into_iter().enumerate() {
                    self.estimate[k][i].push(e.t, v);
                }
                if e.grip.is_finite() {
                    self.grip[k][1].push(e.t, e.grip);
                }
                self.grip[k][2].push(e.t, f64::from(u8::from(e.validity.valid())));
                self.grip[k][3].push(e.t, f64::from(e.validity.region.code()));
            }
        }
        for (i, v) in [car.vx * 3.6, car.yaw_rate.to_degrees(), car.ay, car.steer_sw.to_degrees()]
            .into_iter()
            .enumerate()
        {
            self.car[i].push(t, v);
        }

        let took_3d = t + 1e-9 >= self.next_3d;
        if took_3d {
            // The next multiple of the period after t (no drift, no catch-up bursts).
            self.next_3d = (((t + 1e-9) / self.period_3d).floor() + 1.0) * self.period_3d;
            self.car_pose.t.push(t);
            self.car_pose.translation.push(f32s(car.position));
            self.car_pose.rotation.push(f32s(car.quaternion));
            self.trajectory.push([car.position[0] as f32, car.position[1] as f32, 0.02]);
            // The now-cast changes every step: at the 3D rate, because at every
            // step it would add half again to the file (the CSV keeps every step).
            for (k, now) in nowcast.iter().enumerate() {
                if let Some(e) = now {
                    for (i, v) in [e.alpha.to_degrees(), e.fz, e.fx, e.fy].into_iter().enumerate() {
                        self.nowcast[k][i].push(t, v);
                    }
                }
            }
            for k in 0..4 {
                let g = self.wheels[k];
                let s = &tires[k];
                let q = qmul(axis_angle([0.0, 0.0, 1.0], s.steer), axis_angle([0.0, 1.0, 0.0], s.spin_angle));
                let p = &mut self.wheel_pose[k];
                p.t.push(t);
                p.translation.push(f32s(g.centre));
                p.rotation.push(f32s(q));
                // Forces act at the contact patch, in the wheel frame turned
                // by the steer angle: the horizontal force just above the
                // ground, the load upwards (two arrows, two scales).
                let ground = f32s([g.centre[0], g.centre[1], 0.03 - self.cg_height]);
                let (sn, cs) = s.steer.sin_cos();
                let horizontal = |fx: f64, fy: f64| {
                    f32s([
                        (cs * fx - sn * fy) * HORIZONTAL_SCALE,
                        (sn * fx + cs * fy) * HORIZONTAL_SCALE,
                        0.0,
                    ])
                };
                let load = |fz: f64| [0.0, 0.0, (fz * LOAD_SCALE) as f32];
                let a = &mut self.arrows[k][0];
                a.t.push(t);
                a.origin.extend([ground, ground]);
                a.vector.extend([horizontal(s.fx, s.fy), load(s.fz)]);
                if let Some(e) = &estimates[k] {
                    let a = &mut self.arrows[k][1];
                    a.t.push(t);
                    a.origin.extend([ground, ground]);
                    a.vector.extend([horizontal(e.fx, e.fy), load(e.fz)]);
                }
            }
        }
        if t + 1e-9 >= self.next_traj && self.trajectory.len() > 1 {
            self.next_traj = t + self.traj_every;
            self.traj_rows.push((t, self.trajectory.clone()));
            self.tail_from = self.trajectory.len() - 1;
        } else if took_3d && self.trajectory.len() > self.tail_from + 1 {
            self.tail_rows.push((t, self.trajectory[self.tail_from..].to_vec()));
        }
        if t - self.last_flush >= self.flush_every {
            self.last_flush = t;
            let r = self.send();
            self.note(r);
        }
    }

    fn features(&mut self, f: &Features) {
        for feat in Feature::ALL {
            if let Some(v) = f.get(feat) {
                let t = f.instant(feat);
                self.features[f.wheel.index()][feat.index()].push(t, v);
            }
        }
    }

    fn finish(&mut self, summary: &RunSummary) -> Result<()> {
        let level = if summary.cones_hit > 0 { rerun::TextLogLevel::WARN } else { rerun::TextLogLevel::INFO };
        let r = self.text(self.last_t, level, super::summary_text(summary));
        self.note(r);
        if !summary.verdict.is_null() {
            let v = serde_json::to_string_pretty(&summary.verdict).unwrap_or_default();
            let r = self.text(self.last_t, rerun::TextLogLevel::INFO, format!("verdict:\n{v}"));
            self.note(r);
        }
        self.close()
    }

    fn abort(&mut self, error: &Error) {
        let r = self.text(self.last_t, rerun::TextLogLevel::ERROR, format!("run stopped: {error}"));
        self.note(r);
        // The caller's error is the one that matters; close quietly.
        let _ = self.close();
    }
}

/// The recording's name in the viewer, e.g. `dlc 80 km/h · seed 1 · modern sensor`.
pub fn recording_name(info: &RunInfo<'_>) -> String {
    format!(
        "{} {} km/h · seed {} · {} sensor",
        info.maneuver,
        crate::types::speed_key(info.speed_kmh),
        info.seed,
        info.sensor_preset
    )
}

/// The layout the recording opens with (docs/rerun.md), built with the SDK's
/// blueprint API. That API has no setter yet for a view's properties (the 3D
/// eye, the text log's font), so those are logged into the same blueprint
/// store before it is activated.
fn send_blueprint(rec: &RecordingStream, log_strain: bool) -> std::result::Result<(), String> {
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel,
        Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
    };
    use rerun::external::re_sdk_types::blueprint::{archetypes as bp, components as bpc, datatypes as bpd};
    use rerun::log::LogMsg;

    // A view's property lives at `<view path>/<archetype short name>`.
    let mut properties: Vec<(String, Vec<rerun::SerializedComponentBatch>)> = Vec::new();
    let mut with_property = |view: ContainerLike, name: &str, arch: &dyn rerun::AsComponents| {
        if let ContainerLike::View(v) = &view {
            properties.push((format!("{}/{name}", v.blueprint_path()), arch.as_serialized_batches()));
        }
        view
    };
    let series = |name: String, origin: String| -> ContainerLike {
        TimeSeriesView::new(name).with_origin(origin).with_contents(["$origin/**"]).into()
    };

    let world = with_property(
        Spatial3DView::new("car on the course").with_origin("/world").with_contents(["$origin/**"]).into(),
        "EyeControls3D",
        &bp::EyeControls3D::new().with_tracking_entity(CHASE_CAMERA_ENTITY),
    );
    let car =
        Grid::new(CAR_SERIES.iter().map(|(name, label)| series(label.to_string(), format!("/car/{name}"))))
            .with_grid_columns(2);
    let verdicts = with_property(
        TextLogView::new("verdicts").with_origin("/verdicts").with_contents(["$origin"]).into(),
        "TextLogFormat",
        &bp::TextLogFormat::new().with_monospace_body(true),
    );
    let verdicts = with_property(
        verdicts,
        "TextLogColumns",
        &bp::TextLogColumns::new().with_text_log_columns(
            [(bpd::TextLogColumnKind::LogLevel, true), (bpd::TextLogColumnKind::Body, true)]
                .map(|(kind, visible)| bpd::TextLogColumn { kind, visible: visible.into() }),
        ),
    );
    let left = Vertical::new([world, car.into(), verdicts]).with_row_shares([3.0, 1.6, 1.4]);
    // One tab per wheel: per quantity truth, estimate and now-cast in one view.
    let wheels = Tabs::new(Wheel::ALL.iter().map(|w| {
        let quantities = Grid::new(
            QUANTITIES
                .iter()
                .map(|(q, sym, unit)| series(format!("{w} {sym} [{unit}]"), format!("/tires/{w}/{q}"))),
        )
        .with_grid_columns(2);
        let features = series(format!("{w} features [µε]"), format!("/tires/{w}/features"));
        let grip =
            series(format!("{w} grip (friction utilization) and validity"), format!("/tires/{w}/grip"));
        Vertical::new([quantities.into(), features, grip])
            .with_row_shares([3.0, 1.0, 1.0])
            .with_name(w.to_string())
            .into()
    }));
    let run: ContainerLike = Horizontal::new([left.into(), wheels.into()])
        .with_column_shares([0.45, 0.55])
        .with_name("run")
        .into();
    let root: ContainerLike = if log_strain {
        let strain = Grid::new(
            Wheel::ALL.iter().map(|w| series(format!("{w} strain [µε]"), format!("/tires/{w}/strain"))),
        )
        .with_grid_columns(2)
        .with_name("strain");
        Tabs::new([run, strain.into()]).into()
    } else {
        run
    };
    // The side panels start collapsed: the views get the whole window.
    let blueprint = Blueprint::new(root)
        .with_auto_views(false)
        .with_auto_layout(false)
        .with_blueprint_panel(BlueprintPanel::new().with_state(bpc::PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(bpc::PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(bpc::PanelState::Collapsed)
                .with_timeline(TIMELINE)
                .with_play_state(bpc::PlayState::Playing)
                .with_loop_mode(bpc::LoopMode::All),
        );

    // The SDK's messages, caught in memory: the blueprint store and, last,
    // its activation command.
    let app = rec.store_info().map(|i| i.application_id().clone()).unwrap_or_else(|| "itire".into());
    let text = |e: rerun::RecordingStreamError| format!("blueprint: {e}");
    let (catcher, caught) = rerun::RecordingStreamBuilder::new(app.clone()).memory().map_err(text)?;
    blueprint.send(&catcher, BlueprintActivation { make_active: true, make_default: true }).map_err(text)?;
    let mut msgs = caught.take();
    let Some(LogMsg::BlueprintActivationCommand(activation)) = msgs.pop() else {
        return Err("blueprint: the SDK sent no activation command".into());
    };
    msgs.retain(|m| *m.store_id() == activation.blueprint_id);
    // The properties, into the same store.
    let (props, props_caught) = rerun::RecordingStreamBuilder::new(app)
        .recording_id(activation.blueprint_id.recording_id().clone())
        .blueprint()
        .memory()
        .map_err(text)?;
    props.set_time_sequence("blueprint", 0);
    for (path, batches) in properties {
        props.log_serialized_batches(path, false, batches).map_err(text)?;
    }
    msgs.extend(props_caught.take().into_iter().filter(|m| matches!(m, LogMsg::ArrowMsg(..))));
    rec.send_blueprint(msgs, activation);
    Ok(())
}

/// `itire bench --only rerun`: wall time of one DLC at 80 km/h without a
/// recording, with `--rrd` (defaults) and with `--log-strain`, and the file
/// sizes. The recordings go to a scratch folder that is removed afterwards.
pub fn bench_rerun() -> String {
    use std::fmt::Write as _;
    let mut out = String::from("rerun recording, dlc at 80 km/h:\n");
    let scenario = match crate::scenario::Scenario::load(
        &crate::scenario::default_vehicle_path(),
        &crate::scenario::maneuver_path("dlc"),
        Some(80.0),
        1,
        None,
    ) {
        Ok(s) => s,
        Err(e) => return format!("{out}  cannot load the scenario: {e}\n"),
    };
    let dir = std::env::temp_dir().join(format!("itire-bench-rerun-{}", std::process::id()));
    let cases: [(&str, Option<RerunOptions>); 3] = [
        ("no recording", None),
        ("--rrd", Some(RerunOptions::file(dir.join("rrd.rrd")))),
        (
            "--rrd --log-strain",
            Some(RerunOptions { log_strain: true, ..RerunOptions::file(dir.join("strain.rrd")) }),
        ),
    ];
    let mut base = f64::NAN;
    for (name, opts) in cases {
        let started = std::time::Instant::now();
        let r = match &opts {
            None => crate::cosim::run(&scenario, Default::default()).map(|_| ()),
            Some(o) => RerunRecorder::create(o).and_then(|mut rec| {
                crate::cosim::run(
                    &scenario,
                    crate::cosim::RunOptions { observer: Some(&mut rec), ..Default::default() },
                )?;
                rec.commit()
            }),
        };
        let wall = started.elapsed().as_secs_f64();
        if let Err(e) = r {
            let _ = writeln!(out, "  {name:<20} failed: {e}");
            continue;
        }
        if opts.is_none() {
            base = wall;
        }
        let size = match opts.as_ref().map(|o| &o.sink) {
            Some(Sink::File(p)) => {
                std::fs::metadata(p).map(|m| format!("{:.2} MB", m.len() as f64 / 1e6)).unwrap_or_default()
            }
            _ => "–".into(),
        };
        let _ = writeln!(out, "  {name:<20} {wall:>7.3} s  ×{:>5.2}  file {size}", wall / base);
    }
    let _ = std::fs::remove_dir_all(&dir);
    out
}
