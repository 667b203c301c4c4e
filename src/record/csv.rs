//! CSV time series of one run: `timeseries.csv` (one row per step: car
//! state, driver inputs, and per wheel the full `TireState`, the held
//! estimate and the now-cast), `features.csv` (one row per passage) and `estimates.csv` (one
//! row per estimate: its instant, when it was released, the estimate and the
//! truth at its instant, the grip estimate and the truth's utilization, the
//! validity: `inside` 0/1 and `region` unknown/below/near/peak) and `control.csv` (one row per
//! step: the road's friction under each patch, each wheel's brake pressure
//! and, with a controller, what it read and what it asked for). Written to temp files
//! and renamed when the run ends, so a failed run leaves no partial file.
//!
//! Numbers are written in Rust's shortest round-trip form (`{}` of an f64:
//! the fewest digits that parse back to the same bits, never an exponent),
//! so `itire replay` of a `timeseries.csv` feeds the run's own states, bit
//! for bit. The first row of `timeseries.csv` is the state before the first
//! step (t = 0: no driver input or estimate yet, their cells are empty); a
//! replay has no car, and leaves the car's cells empty too. A non-finite
//! value is an empty cell.

use crate::cosim::{RunSummary, StepObserver, StepView};
use crate::error::{InputError, Result};
use crate::types::{Estimate, Feature, Features, Quantity, TireState, Wheel};
use crate::vehicle::{CarState, Controls};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub const TIRE_COLUMNS: [&str; 17] = [
    "fz",
    "fx",
    "fy",
    "mz",
    "my",
    "alpha",
    "kappa",
    "gamma",
    "vx",
    "vy",
    "omega",
    "spin_angle",
    "steer",
    "re",
    "pressure",
    "mu_x",
    "mu_y",
];

/// A tire state's values in the order of [`TIRE_COLUMNS`].
pub fn tire_values(s: &TireState) -> [f64; 17] {
    [
        s.fz,
        s.fx,
        s.fy,
        s.mz,
        s.my,
        s.alpha,
        s.kappa,
        s.gamma,
        s.vx,
        s.vy,
        s.omega,
        s.spin_angle,
        s.steer,
        s.re,
        s.pressure,
        s.mu_x,
        s.mu_y,
    ]
}

/// Appends `,v` to a CSV line, or an empty cell where `v` is not finite.
fn push_cell(l: &mut String, v: f64) {
    if v.is_finite() {
        let _ = write!(l, ",{v}");
    } else {
        l.push(',');
    }
}

/// The `fresh` column of `estimates.csv`: bit q set when quantity q (α, Fz,
/// Fx, Fy = bits 0–3) brings news (15: all four).
pub fn fresh_mask(fresh: &[bool; 4]) -> u8 {
    fresh.iter().enumerate().filter(|(_, f)| **f).map(|(q, _)| 1u8 << q).sum()
}

/// The flags of a `fresh` mask ([`fresh_mask`]).
pub fn fresh_of_mask(mask: u8) -> [bool; 4] {
    std::array::from_fn(|q| mask & (1 << q) != 0)
}

/// The tire state at `t` of values in the order of [`TIRE_COLUMNS`] (the
/// inverse of [`tire_values`]).
pub fn tire_state(t: f64, v: &[f64; 17]) -> TireState {
    TireState {
        t,
        fz: v[0],
        fx: v[1],
        fy: v[2],
        mz: v[3],
        my: v[4],
        alpha: v[5],
        kappa: v[6],
        gamma: v[7],
        vx: v[8],
        vy: v[9],
        omega: v[10],
        spin_angle: v[11],
        steer: v[12],
        re: v[13],
        pressure: v[14],
        mu_x: v[15],
        mu_y: v[16],
    }
}

pub struct CsvRecorder {
    dir: PathBuf,
    series: BufWriter<std::fs::File>,
    features: BufWriter<std::fs::File>,
    estimates: BufWriter<std::fs::File>,
    control: BufWriter<std::fs::File>,
    /// This step's controller record, written with the step's row.
    pending: Option<crate::control::ControlRecord>,
    line: String,
    error: Option<std::io::Error>,
    /// The folder did not exist before this recorder (removed again, if
    /// still empty, when the run fails).
    made_dir: bool,
}

const FILES: [&str; 4] = ["timeseries.csv", "features.csv", "estimates.csv", "control.csv"];

/// The header of `control.csv`.
fn control_header() -> String {
    let mut h = String::from("t,controller,source");
    let per_wheel = [
        "road_mu",
        "brake_pressure",
        "driver_pressure",
        "cmd_pressure",
        "sensor_wheel_speed",
        "slip",
        "target_slip",
        "ctl_mu",
        "in_est_fx",
        "in_est_fz",
        "in_est_alpha",
        "in_mu_hat",
    ];
    for c in per_wheel {
        for w in Wheel::ALL {
            let _ = write!(h, ",{w}_{c}");
        }
    }
    h.push_str(",sensor_yaw_rate,sensor_ay,sensor_steer_sw,v_ref,yaw_rate_ref,drive_torque_limit");
    h
}

fn tmp(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!(".{name}.tmp{}", std::process::id()))
}

/// Creates the temp file of `name` in `dir`; the error names the file.
fn create(dir: &Path, name: &str) -> Result<std::fs::File> {
    std::fs::File::create(tmp(dir, name))
        .map_err(|e| InputError::new(dir.join(name), format!("cannot write: {e}")).into())
}

impl CsvRecorder {
    pub fn create(dir: &Path) -> Result<CsvRecorder> {
        let made_dir = !dir.exists();
        crate::error::create_dir_all(dir)?;
        let mut series = BufWriter::new(create(dir, "timeseries.csv")?);
        let mut header = String::from("t,x,y,z,yaw,roll,pitch,vx,vy,yaw_rate,ax,ay,steer_sw,throttle,brake");
        for w in Wheel::ALL {
            for c in TIRE_COLUMNS {
                let _ = write!(header, ",{w}_{c}");
            }
            for kind in ["est", "now"] {
                for c in ["alpha", "fz", "fx", "fy"] {
                    let _ = write!(header, ",{w}_{kind}_{c}");
                }
            }
        }
        writeln!(series, "{header}")?;
        let mut features = BufWriter::new(create(dir, "features.csv")?);
        let mut fh = String::from("t,t_offset,t_front,t_rear,wheel,station,quality");
        for f in Feature::ALL {
            let _ = write!(fh, ",{}", f.name());
        }
        writeln!(features, "{fh}")?;
        let mut estimates = BufWriter::new(create(dir, "estimates.csv")?);
        let mut eh = String::from("t,released,wheel,quality");
        for side in ["est", "true"] {
            for q in Quantity::ALL {
                let _ = write!(eh, ",{side}_{}", q.name());
            }
        }
        eh.push_str(",fresh,est_grip,true_grip,inside,region");
        writeln!(estimates, "{eh}")?;
        let mut control = BufWriter::new(create(dir, "control.csv")?);
        writeln!(control, "{}", control_header())?;
        Ok(CsvRecorder {
            dir: dir.to_path_buf(),
            series,
            features,
            estimates,
            control,
            pending: None,
            line: String::with_capacity(4096),
            error: None,
            made_dir,
        })
    }

    /// Flushes and renames the files into place.
    pub fn commit(mut self) -> Result<()> {
        let failed =
            |e: std::io::Error| InputError::new(&self.dir, format!("cannot write the CSV files: {e}"));
        if let Some(e) = self.error.take() {
            return Err(failed(e).into());
        }
        for w in [&mut self.series, &mut self.features, &mut self.estimates, &mut self.control] {
            w.flush().map_err(failed)?;
        }
        for name in FILES {
            std::fs::rename(tmp(&self.dir, name), self.dir.join(name))
                .map_err(|e| InputError::new(self.dir.join(name), format!("cannot write: {e}")))?;
        }
        self.made_dir = false;
        Ok(())
    }
}

impl Drop for CsvRecorder {
    fn drop(&mut self) {
        // A run that ended in an error leaves no partial file behind, nor
        // the folder if this run made it.
        for name in FILES {
            let _ = std::fs::remove_file(tmp(&self.dir, name));
        }
        if self.made_dir {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

impl CsvRecorder {
    /// One row of `timeseries.csv` at `t`: the car and the driver's inputs
    /// when there are (empty cells otherwise), each wheel's state, held
    /// estimate and now-cast.
    pub fn row(
        &mut self,
        t: f64,
        car: Option<&CarState>,
        controls: Option<&Controls>,
        tires: &[TireState; 4],
        held: &[Option<Estimate>; 4],
        nowcast: &[Option<Estimate>; 4],
    ) {
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{t}");
        match car {
            Some(car) => {
                let p = car.position;
                let _ = write!(
                    l,
                    ",{},{},{},{},{},{},{},{},{},{},{}",
                    p[0],
                    p[1],
                    p[2],
                    car.yaw,
                    car.roll,
                    car.pitch,
                    car.vx,
                    car.vy,
                    car.yaw_rate,
                    car.ax,
                    car.ay
                );
            }
            None => l.push_str(",,,,,,,,,,,"),
        }
        match controls {
            Some(c) => {
                let _ = write!(l, ",{},{},{}", c.steer_sw, c.throttle, c.brake);
            }
            None => l.push_str(",,,"),
        }
        for (k, s) in tires.iter().enumerate() {
            for v in tire_values(s) {
                push_cell(l, v);
            }
            for e in [&held[k], &nowcast[k]] {
                match e {
                    Some(e) => {
                        let _ = write!(l, ",{},{},{},{}", e.alpha, e.fz, e.fx, e.fy);
                    }
                    None => l.push_str(",,,,"),
                }
            }
        }
        l.push('\n');
        if self.error.is_none()
            && let Err(e) = self.series.write_all(l.as_bytes())
        {
            self.error = Some(e);
        }
    }
}

impl CsvRecorder {
    /// One row of `control.csv`: the car's road and brakes, the controller's record.
    fn control_row(&mut self, car: &CarState) {
        let rec = self.pending.take();
        let mut l = String::with_capacity(1024);
        let _ = write!(l, "{}", car.t);
        match &rec {
            Some(r) => {
                let _ = write!(l, ",{},{}", r.spec.kind.as_str(), r.spec.source.as_str());
            }
            None => l.push_str(",none,"),
        }
        let nan = [f64::NAN; 4];
        let columns: [[f64; 4]; 12] = match &rec {
            Some(r) => [
                car.road_mu,
                car.brake_pressure,
                r.driver_pressure,
                r.output.brake_pressure,
                r.sensors.wheel_speed,
                r.telemetry.slip,
                r.telemetry.target_slip,
                r.telemetry.mu,
                r.estimate_inputs.map(|e| e[0]),
                r.estimate_inputs.map(|e| e[1]),
                r.estimate_inputs.map(|e| e[2]),
                r.estimate_inputs.map(|e| e[3]),
            ],
            None => [car.road_mu, car.brake_pressure, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan],
        };
        let tail = match &rec {
            Some(r) => [
                r.sensors.yaw_rate,
                r.sensors.ay,
                r.sensors.steer_sw,
                r.telemetry.v_ref,
                r.telemetry.yaw_rate_ref,
                r.output.drive_torque_limit,
            ],
            None => [f64::NAN; 6],
        };
        for v in columns.iter().flatten().chain(tail.iter()) {
            push_cell(&mut l, *v);
        }
        l.push('\n');
        if self.error.is_none()
            && let Err(e) = self.control.write_all(l.as_bytes())
        {
            self.error = Some(e);
        }
    }
}

impl StepObserver for CsvRecorder {
    fn control(&mut self, record: &crate::control::ControlRecord) {
        self.pending = Some(*record);
    }

    fn initial(&mut self, car: &CarState, tires: &[TireState; 4]) {
        self.row(car.t, Some(car), None, tires, &[None; 4], &[None; 4]);
    }

    fn step(&mut self, s: StepView<'_>) {
        self.row(s.car.t, Some(s.car), Some(s.controls), s.tires, s.held, s.nowcast);
        self.control_row(s.car);
    }

    fn features(&mut self, f: &Features) {
        let mut l = format!(
            "{},{},{},{},{},{},{}",
            f.t, f.t_offset, f.t_front, f.t_rear, f.wheel, f.station, f.quality.0
        );
        for v in f.values {
            push_cell(&mut l, v);
        }
        l.push('\n');
        if self.error.is_none()
            && let Err(e) = self.features.write_all(l.as_bytes())
        {
            self.error = Some(e);
        }
    }

    fn estimate(&mut self, e: &Estimate, released: f64, truth: Option<&TireState>) {
        let mut l = format!("{},{},{},{}", e.t, released, e.wheel, e.quality.0);
        for q in Quantity::ALL {
            let _ = write!(l, ",{}", q.of_estimate(e));
        }
        for q in Quantity::ALL {
            match truth {
                Some(t) => {
                    let _ = write!(l, ",{}", q.of_state(t));
                }
                None => l.push(','),
            }
        }
        let _ = write!(l, ",{}", fresh_mask(&e.fresh));
        let true_grip = truth.map_or(f64::NAN, crate::scoring::truth_utilization);
        for v in [e.grip, true_grip] {
            push_cell(&mut l, v);
        }
        let _ = write!(l, ",{},{}", u8::from(e.validity.inside), e.validity.region.name());
        l.push('\n');
        if self.error.is_none()
            && let Err(err) = self.estimates.write_all(l.as_bytes())
        {
            self.error = Some(err);
        }
    }

    fn finish(&mut self, _summary: &RunSummary) -> Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tire_state_inverts_tire_values() {
        let v: [f64; 17] = std::array::from_fn(|i| i as f64 + 0.5);
        let s = tire_state(2.0, &v);
        assert_eq!(tire_values(&s), v);
        assert_eq!((s.t, s.fz, s.mu_y, s.spin_angle), (2.0, 0.5, 16.5, 11.5));
    }

    #[test]
    fn fresh_masks_round_trip() {
        for mask in 0..16u8 {
            assert_eq!(fresh_mask(&fresh_of_mask(mask)), mask);
        }
        assert_eq!(fresh_mask(&[true; 4]), 15);
        assert_eq!(fresh_of_mask(2), [false, true, false, false]);
    }
}
