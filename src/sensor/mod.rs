//! The intelligent tire's sensing chain, per wheel: gauge layout, strain
//! synthesis, the measurement chain (gain, bias, drift, noise, anti-alias,
//! ADC, faults) and feature extraction. Knows the tire's geometry and its
//! `TireState`; knows nothing of the vehicle or the estimator.
//!
//! Flow per [`IntelligentTire::advance`] call: the TireState is interpolated
//! across the step; every gauge's true strain ([`strain`]) is synthesized at the
//! synthesis rate, run through the DAQ ([`daq`]) and sampled; the extractor
//! ([`features`]) sees only those samples plus the (quantized) encoder angle
//! and appends a [`Features`] record each time a station leaves the patch.
//! Memory is bounded: the extractor keeps one passage window per station.

pub mod config;
pub mod daq;
pub mod features;
pub mod layout;
pub mod strain;

pub use config::{DaqConfig, ExtractConfig, FaultConfig, SensorConfig, StrainConfig, VariationConfig};
pub use daq::{FaultEvent, FaultKind};
pub use layout::{GaugeConfig, LayoutConfig, Orientation, Role};
pub use strain::{GaugeModel, OperatingPoint, Patch, StrainModel};

use crate::error::InputError;
use crate::rng::Rng;
use crate::types::{Features, TireState, Wheel};
use daq::{ChannelConstants, Daq, DaqSample};
use features::{Extractor, GaugeSlot};
use strain::GaugeParams;

/// Tire geometry and MF6 vertical/contact-patch constants the strain model
/// needs. Defaults: the seed's Dunlop 175/505 R13 slick (tire.md §4.1, §5.2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TireGeometry {
    /// Unloaded radius R0 \[m]. Default 0.2525.
    pub r0: f64,
    /// Inner-liner radius R_l \[m]. Default r0 − 0.014 = 0.2385.
    pub r_liner: f64,
    /// Section width \[m]. Default 0.175.
    pub width: f64,
    /// Vertical stiffness Cz0 at nompres [N/m]. Default 150 000.
    pub cz0: f64,
    /// Pressure effect on Cz, PFZ1. Default 0.7.
    pub pfz1: f64,
    /// Centrifugal stiffening Q_V2. Default 0.04.
    pub q_v2: f64,
    /// Contact half-length law Q_RA1, Q_RA2. Defaults 0.7, 0.7 (2a ≈ 56 mm at 750 N).
    pub q_ra1: f64,
    pub q_ra2: f64,
    /// Contact half-width law Q_RB1, Q_RB2. Defaults 1.0, 0.
    pub q_rb1: f64,
    pub q_rb2: f64,
    /// Nominal pressure \[Pa]. Default 1.2e5.
    pub nompres: f64,
    /// Nominal load Fz0 \[N]. Default 1000.
    pub fnomin: f64,
    /// Reference speed V0 (LONGVL) [m/s]. Default 16.7.
    pub v0: f64,
}

impl Default for TireGeometry {
    fn default() -> Self {
        Self {
            r0: 0.2525,
            r_liner: 0.2525 - 0.014,
            width: 0.175,
            cz0: 150_000.0,
            pfz1: 0.7,
            q_v2: 0.04,
            q_ra1: 0.7,
            q_ra2: 0.7,
            q_rb1: 1.0,
            q_rb2: 0.0,
            nompres: 1.2e5,
            fnomin: 1000.0,
            v0: 16.7,
        }
    }
}

impl TireGeometry {
    /// From a `.tir`: radius, width, stiffness and the MF6 patch keys. Keys a
    /// file lacks (0) fall back to the defaults (Q_RA1/2: 0.7; MF 5.2 files:
    /// b = width/2 via Q_RB1 = Q_RB2 = 0; nompres: INFLPRES).
    pub fn from_tire(p: &crate::tire::TireParams) -> Self {
        let d = Self::default();
        let pos = |v: f64, fallback: f64| if v.is_finite() && v > 0.0 { v } else { fallback };
        let r0 = pos(p.unloaded_radius, d.r0);
        let (q_ra1, q_ra2) =
            if p.q_ra1 == 0.0 && p.q_ra2 == 0.0 { (d.q_ra1, d.q_ra2) } else { (p.q_ra1, p.q_ra2) };
        Self {
            r0,
            r_liner: r0 - 0.014,
            width: pos(p.width, d.width),
            cz0: pos(p.vertical_stiffness, d.cz0),
            pfz1: if p.pfz1.is_finite() { p.pfz1 } else { d.pfz1 },
            q_v2: if p.q_v2.is_finite() { p.q_v2 } else { 0.0 },
            q_ra1,
            q_ra2,
            q_rb1: p.q_rb1,
            q_rb2: p.q_rb2,
            nompres: pos(p.nompres, pos(p.inflpres, d.nompres)),
            fnomin: pos(p.fnomin, d.fnomin),
            v0: pos(p.longvl, d.v0),
        }
    }

    /// Checks the geometry; the error names the field.
    pub fn validate(&self) -> Result<(), InputError> {
        let e = |f: &str, m: &str| InputError::new("<tire geometry>", m).field(f);
        for (v, f) in [
            (self.r0, "r0"),
            (self.r_liner, "r_liner"),
            (self.width, "width"),
            (self.cz0, "cz0"),
            (self.nompres, "nompres"),
            (self.fnomin, "fnomin"),
            (self.v0, "v0"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(e(f, "must be > 0"));
            }
        }
        if self.r_liner >= self.r0 {
            return Err(e("r_liner", "must be below r0"));
        }
        for (v, f) in [
            (self.pfz1, "pfz1"),
            (self.q_v2, "q_v2"),
            (self.q_ra1, "q_ra1"),
            (self.q_ra2, "q_ra2"),
            (self.q_rb1, "q_rb1"),
            (self.q_rb2, "q_rb2"),
        ] {
            if !v.is_finite() {
                return Err(e(f, "must be finite"));
            }
        }
        if self.q_ra1 < 0.0 || self.q_ra2 < 0.0 || self.q_ra1 + self.q_ra2 <= 0.0 {
            return Err(e("q_ra1", "Q_RA1, Q_RA2 must be ≥ 0 and not both 0"));
        }
        Ok(())
    }
}

/// The per-wheel intelligent tire: strain model + DAQ + extractor.
#[derive(Debug, Clone)]
pub struct IntelligentTire {
    model: StrainModel,
    daq: Daq,
    extractor: Extractor,
    mirrored: bool,
    decimation: usize,
    dt_syn: f64,
    encoder_counts: u32,
    /// (counts/rad, rad/count), so the per-sample encoder needs no division.
    encoder_scale: (f64, f64),
    /// Synthesis clock: sample n at t_origin + n·dt_syn.
    t_origin: Option<f64>,
    n_syn: u64,
    /// Synthesis samples since the last output sample.
    dec_ctr: usize,
    tared: bool,
    /// The last `next` state, whose parameters are `p1` (reused as `p0`).
    last_next: Option<TireState>,
    last_temp: f64,
    p0: Vec<GaugeParams>,
    p1: Vec<GaugeParams>,
    /// [`StrainModel::reach`] of `p1`.
    reach1: Vec<f64>,
    cut: Vec<f64>,
    /// Output samples of the current block: [gauge·CHUNK + k], times, encoder.
    block: Vec<DaqSample>,
    block_t: Vec<f64>,
    block_enc: Vec<f64>,
    ebuf: Vec<f64>,
    /// Per channel: the extractor (or the tap) reads the current block in full.
    full: Vec<bool>,
    tap_on: bool,
    tap: Vec<(f64, Vec<f64>)>,
}

/// Uniform in nominal·(1 ± rel).
fn rel(r: &mut Rng, x: f64, rel: f64) -> f64 {
    x * (1.0 + r.range(-rel, rel))
}

impl IntelligentTire {
    /// Builds the tire. `unit` labels the physical tire ("rig", "L1", …):
    /// its sensor and strain constants are drawn around the nominal values
    /// from `Rng::derive(config.variation.seed, "unit:<unit>")`; noise and
    /// fault streams derive from `seed`. `mirrored`: right-side wheel (its
    /// outer side faces −y in ISO-W). The Features' wheel is `Wheel::from_name(unit)`,
    /// or L1 for other labels (the rig).
    ///
    /// Panics if `config` or `geometry` fail validation — use [`Self::try_new`]
    /// (or `SensorConfig::validate` when loading) to get the error instead.
    pub fn new(config: &SensorConfig, geometry: TireGeometry, unit: &str, mirrored: bool, seed: u64) -> Self {
        match Self::try_new(config, geometry, unit, mirrored, seed) {
            Ok(t) => t,
            Err(e) => panic!("invalid sensor configuration (validate it when loading): {e}"),
        }
    }

    /// As [`Self::new`], returning the first bad field instead of panicking.
    pub fn try_new(
        config: &SensorConfig,
        geometry: TireGeometry,
        unit: &str,
        mirrored: bool,
        seed: u64,
    ) -> Result<Self, InputError> {
        config.validate()?;
        geometry.validate()?;
        let rates = config.rates()?;
        let v = &config.variation;
        let mut r = Rng::derive(v.seed, &format!("unit:{unit}"));

        // Unit strain constants.
        let mut c = config.strain.clone();
        c.a_c = rel(&mut r, c.a_c, v.amplitude_rel);
        c.a_e = rel(&mut r, c.a_e, v.amplitude_rel);
        c.b_e = rel(&mut r, c.b_e, v.amplitude_rel);
        c.b_c = rel(&mut r, c.b_c, v.amplitude_rel);
        c.edge_width = rel(&mut r, c.edge_width, v.edge_width_rel);
        c.k_f = rel(&mut r, c.k_f, v.load_transfer_rel);
        c.k_x = rel(&mut r, c.k_x, v.kx_rel);
        c.k_xy = rel(&mut r, c.k_xy, v.kx_rel);
        c.c_m = rel(&mut r, c.c_m, v.shear_rel);
        c.c_s = rel(&mut r, c.c_s, v.shear_rel);

        // Unit gauges (positions, offsets) and chain constants.
        let mut gauges = Vec::new();
        let mut chans = Vec::new();
        for g in &config.layout.gauges {
            let mut m = GaugeModel::nominal(g);
            m.phi += r.range(-v.angle_deg, v.angle_deg).to_radians();
            m.y += r.range(-v.lateral_pos_m, v.lateral_pos_m);
            m.os_kp = rel(&mut r, m.os_kp, v.offset_rel);
            m.os_kf = rel(&mut r, m.os_kf, v.offset_rel);
            m.os_kv = rel(&mut r, m.os_kv, v.offset_rel);
            gauges.push(m);
            chans.push(ChannelConstants {
                gain: config.daq.reinforcement * (1.0 + r.range(-v.gain_rel, v.gain_rel)),
                bias: r.range(-v.bias_ue, v.bias_ue),
                thermal: rel(&mut r, config.daq.thermal_ue_per_k, v.thermal_rel),
            });
        }
        let model = StrainModel::new(geometry, c, gauges);
        let daq = Daq::new(&config.daq, rates, &config.faults, &chans, seed, seed ^ config.faults.seed, unit);

        let stations = config
            .layout
            .stations()
            .into_iter()
            .map(|(angle, idx)| {
                let slots = idx
                    .iter()
                    .map(|&i| {
                        let g = &config.layout.gauges[i];
                        GaugeSlot { channel: i, role: g.role, orientation: g.orientation }
                    })
                    .collect();
                (angle.to_radians(), slots)
            })
            .collect();
        let extractor = Extractor::new(
            &config.extract,
            Wheel::from_name(unit).unwrap_or(Wheel::L1),
            geometry.r_liner,
            config.strain.patch_phase_deg.to_radians(),
            daq.group_delay(),
            stations,
        );
        let n = config.layout.gauges.len();
        Ok(Self {
            model,
            daq,
            extractor,
            mirrored,
            decimation: rates.decimation,
            dt_syn: 1.0 / rates.synth_rate,
            encoder_counts: config.extract.encoder_counts,
            encoder_scale: (
                config.extract.encoder_counts as f64 / std::f64::consts::TAU,
                std::f64::consts::TAU / config.extract.encoder_counts as f64,
            ),
            t_origin: None,
            n_syn: 0,
            dec_ctr: 0,
            tared: false,
            last_next: None,
            last_temp: f64::NAN,
            p0: vec![GaugeParams::default(); n],
            p1: vec![GaugeParams::default(); n],
            reach1: vec![0.0; n],
            cut: vec![0.0; n],
            block: vec![DaqSample { value: 0.0, clipped: false, code: 0 }; n * CHUNK],
            block_t: vec![0.0; CHUNK],
            block_enc: vec![0.0; CHUNK],
            ebuf: vec![0.0; CHUNK],
            full: vec![true; n],
            tap_on: false,
            tap: Vec::new(),
        })
    }

    /// The unit's strain model (read-only: for plots and tests; the extractor
    /// never sees it).
    pub fn model(&self) -> &StrainModel {
        &self.model
    }
    pub fn is_mirrored(&self) -> bool {
        self.mirrored
    }
    /// Output sample rate \[Hz].
    pub fn sample_rate(&self) -> f64 {
        self.daq.rates.sample_rate
    }
    /// Injected faults so far (ground truth; at most 4096 kept).
    pub fn fault_log(&self) -> &[FaultEvent] {
        self.daq.fault_log()
    }
    /// The chain constants of gauge `ch` (gain, bias, thermal) and its tare.
    pub fn channel_constants(&self, ch: usize) -> (f64, f64, f64, f64) {
        let k = self.daq.constants(ch);
        (k.gain, k.bias, k.thermal, self.daq.tare_value(ch))
    }

    /// Optional tap of the raw sampled (tared) signals: (t, [µε per gauge]).
    pub fn set_signal_tap(&mut self, on: bool) {
        self.tap_on = on;
        if !on {
            self.tap = Vec::new();
        }
    }
    pub fn take_signals(&mut self) -> Vec<(f64, Vec<f64>)> {
        std::mem::take(&mut self.tap)
    }

    /// The number of the first synthesis sample strictly after `t`
    /// (sample n is at `t0 + n·dt_syn`).
    fn first_sample_after(&self, t0: f64, t: f64) -> u64 {
        let at = |n: u64| t0 + n as f64 * self.dt_syn;
        let rel = (t - t0) / self.dt_syn;
        let mut n = if rel.is_finite() && rel > 0.0 { rel.floor() as u64 } else { 0 };
        while n > 0 && at(n - 1) > t {
            n -= 1;
        }
        while at(n) <= t {
            n += 1;
        }
        n
    }

    /// Synthesizes and samples every gauge over (prev.t, next.t] at the sample
    /// rate, interpolating the TireState linearly (spin angle too) across the
    /// step, runs the feature extractor and appends every passage that closed
    /// to `out`. The first call tares the DAQ (wheel unloaded, at rest, at
    /// `prev.pressure` and `temperature_c`).
    pub fn advance(
        &mut self,
        prev: &TireState,
        next: &TireState,
        temperature_c: f64,
        out: &mut Vec<Features>,
    ) {
        let span = next.t - prev.t;
        if span.is_nan() || span <= 0.0 || !span.is_finite() {
            return;
        }
        let op1 = OperatingPoint::from_state(next, temperature_c, self.mirrored);
        let ng = self.model.gauges.len();
        // Consecutive steps share a state: reuse its parameters.
        let reuse = self.last_next.as_ref() == Some(prev) && self.last_temp == temperature_c;
        let start = (!reuse).then(|| {
            let op0 = OperatingPoint::from_state(prev, temperature_c, self.mirrored);
            (op0, self.model.patch(&op0))
        });
        let patch1 = self.model.patch(&op1);
        for i in 0..ng {
            let reach0 = match &start {
                None => self.reach1[i],
                Some((op0, patch)) => {
                    self.p1[i] = self.model.params_in(i, op0, patch);
                    self.model.reach(i, &self.p1[i])
                }
            };
            self.p0[i] = self.p1[i];
            self.p1[i] = self.model.params_in(i, &op1, &patch1);
            self.reach1[i] = self.model.reach(i, &self.p1[i]);
            self.cut[i] = reach0.max(self.reach1[i]);
        }
        self.last_next = Some(*next);
        self.last_temp = temperature_c;
        let t0 = *self.t_origin.get_or_insert(prev.t);
        if !self.tared {
            let unl = OperatingPoint::unloaded(prev.pressure, temperature_c);
            let unloaded: Vec<f64> = (0..ng).map(|i| self.model.offset(i, &unl)).collect();
            let first: Vec<f64> = (0..ng)
                .map(|i| self.model.eval(i, &self.p0[i], self.model.arc(i, prev.spin_angle)))
                .collect();
            self.daq.tare(&unloaded, &first, temperature_c);
            self.tared = true;
        }
        // First synthesis sample strictly after prev.t, by the same test
        // (t0 + n·dt_syn > t) that ends an interval below: contiguous
        // intervals then take every sample exactly once, whatever the last
        // bits of the interval's ends.
        let n_first = self.first_sample_after(t0, prev.t);
        if n_first > self.n_syn {
            self.n_syn = n_first;
        }
        let inv_span = 1.0 / span;
        let (psi0, dpsi) = (prev.spin_angle, next.spin_angle - prev.spin_angle);
        let (om0, dom) = (prev.omega, next.omega - prev.omega);
        let phase = self.model.constants.patch_phase_deg.to_radians();
        let r0 = self.model.geometry.r0;
        let gd = self.daq.group_delay();
        let dec = self.decimation;
        // Block processing: per chunk, the encoder's readings first (they tell
        // which gauges the extractor will read), then each gauge synthesized
        // and sampled in its own tight loop, then the extractor over the chunk.
        loop {
            let t_first = t0 + self.n_syn as f64 * self.dt_syn;
            if t_first > next.t {
                break;
            }
            let left = ((next.t - t_first) / self.dt_syn) as u64 + 1;
            // Keep the spin within a chunk below π/2 so the in-patch range is one interval.
            let per_chunk = (0.5 * std::f64::consts::PI / (dpsi.abs() * self.dt_syn * inv_span).max(1e-12))
                .clamp(1.0, CHUNK as f64) as u64;
            let mut n = left.min(per_chunk) as usize;
            while n > 1 && t0 + (self.n_syn + n as u64 - 1) as f64 * self.dt_syn > next.t {
                n -= 1;
            }
            // Output samples of this chunk: where the decimation counter wraps.
            let n_out0 = self.daq.n_out();
            let w_first = (t_first - prev.t) * inv_span;
            let dw = self.dt_syn * inv_span;
            let n_outputs = {
                // Locals: the stores into the buffers cannot then alias the
                // encoder's constants (re-read from `self` per sample before).
                let (ctr0, dt_syn, n_syn) = (self.dec_ctr, self.dt_syn, self.n_syn);
                let (counts, scale) = (self.encoder_counts, self.encoder_scale);
                let (block_t, block_enc) = (&mut self.block_t[..], &mut self.block_enc[..]);
                let mut ctr = ctr0;
                let mut k = 0;
                for j in 0..n {
                    ctr += 1;
                    if ctr == dec {
                        ctr = 0;
                        // The output instant from the sample's number.
                        let t = t0 + (n_syn + j as u64) as f64 * dt_syn;
                        let w = w_first + chunk_index(j) * dw;
                        block_t[k] = t;
                        // The encoder reads the spin angle; align it with the delayed signal.
                        block_enc[k] = encoder_angle(counts, scale, psi0 + dpsi * w) - (om0 + dom * w) * gd;
                        k += 1;
                    }
                }
                k
            };
            // Which channels' outputs the extractor reads (all of them for the
            // tap): the others only advance their chains up to the last two.
            self.full.fill(self.tap_on);
            if n_outputs > 0 {
                self.extractor.channels_read(
                    self.block_enc[0],
                    self.block_enc[n_outputs - 1],
                    n_outputs,
                    &mut self.full,
                );
            }
            for i in 0..ng {
                let (a, b) = (self.p0[i], self.p1[i]);
                let e = &mut self.ebuf[..n];
                // Away from the patch only the offset remains (kernels < 0.02 µε).
                let dos = b.os - a.os;
                for (j, v) in e.iter_mut().enumerate() {
                    *v = a.os + dos * (w_first + chunk_index(j) * dw);
                }
                // The spin angle is linear in j within the chunk, so the in-patch
                // samples form one index range.
                let x0 = strain::wrap_pi(psi0 + dpsi * w_first + self.model.gauges[i].phi - phase);
                let dx = dpsi * dw;
                let xc = self.cut[i] / r0;
                let (lo, hi) = if dx > 0.0 {
                    ((-xc - x0) / dx, (xc - x0) / dx)
                } else if dx < 0.0 {
                    ((xc - x0) / dx, (-xc - x0) / dx)
                } else if x0.abs() <= xc {
                    (0.0, n as f64)
                } else {
                    (1.0, 0.0)
                };
                // fast_floor saturates where floor would not, but the clamps to
                // [0, n − 1] give the same indices.
                let jlo = (-strain::fast_floor(-lo)).max(0.0);
                let jhi = strain::fast_floor(hi).min(n as f64 - 1.0);
                if jlo <= jhi {
                    for (j, v) in e.iter_mut().enumerate().take(jhi as usize + 1).skip(jlo as usize) {
                        let w = w_first + chunk_index(j) * dw;
                        *v = self.model.eval(i, &a.lerp(&b, w), r0 * (x0 + dx * chunk_index(j)));
                    }
                }
                let outs = &mut self.block[i * CHUNK..(i + 1) * CHUNK];
                let read_from = if self.full[i] { 0 } else { n_outputs.saturating_sub(2) };
                let made = self.daq.run_block(
                    i,
                    &self.ebuf[..n],
                    self.dec_ctr,
                    dec,
                    n_out0,
                    t_first,
                    self.dt_syn,
                    temperature_c,
                    read_from,
                    outs,
                );
                debug_assert_eq!(made, n_outputs);
            }
            self.dec_ctr = (self.dec_ctr + n) % dec;
            self.n_syn += n as u64;
            self.daq.commit(n_outputs as u64);
            self.extractor.push_block(
                &self.block_t[..n_outputs],
                &self.block_enc[..n_outputs],
                &self.block,
                CHUNK,
                out,
            );
            if self.tap_on {
                for k in 0..n_outputs {
                    let row = (0..ng).map(|i| self.block[i * CHUNK + k].value).collect();
                    self.tap.push((self.block_t[k], row));
                }
            }
        }
    }
}

/// The encoder's reading of spin angle `psi`: the middle of its count
/// (`counts` per revolution, `scale` = (counts/rad, rad/count); 0 counts: exact).
#[inline(always)]
fn encoder_angle(counts: u32, scale: (f64, f64), psi: f64) -> f64 {
    if counts == 0 {
        return psi;
    }
    let (counts_per_rad, rad_per_count) = scale;
    (strain::fast_floor(psi * counts_per_rad) + 0.5) * rad_per_count
}

/// Synthesis samples per processing block.
const CHUNK: usize = 256;

/// Sample `j` (< [`CHUNK`]) of a chunk as a float: the same value as
/// `j as f64`, by the one-instruction signed conversion (from `usize` the
/// compiler needs several, and the loops over a chunk did not vectorize).
#[inline(always)]
fn chunk_index(j: usize) -> f64 {
    debug_assert!(j < CHUNK);
    j as i32 as f64
}

/// Throughput of one tire (3 gauges, modern preset, 80 km/h, 750 N, a little
/// slip and traction) over `seconds_of_driving` of simulated time in 1 ms
/// steps: (gauge samples per second, passages per second) per core, from the
/// fastest batch of 0.25 s of driving. Short batches are robust against a
/// loaded machine, and the wall clock is precise where the per-thread CPU time
/// is not (it advances in 4 ms ticks on some hosts: a whole run is ~16 ms).
pub fn bench_throughput(seconds_of_driving: f64) -> (f64, f64) {
    let cfg = SensorConfig::default();
    let geo = TireGeometry::default();
    let mut tire = IntelligentTire::new(&cfg, geo, "bench", false, 1);
    let v = 80.0 / 3.6;
    let omega = v / 0.245;
    let state = |t: f64| TireState {
        t,
        fz: 750.0,
        fx: 150.0,
        fy: -600.0,
        alpha: 0.04,
        vx: v,
        omega,
        spin_angle: omega * t,
        pressure: 1.2e5,
        re: 0.245,
        mu_x: 1.6,
        mu_y: 1.6,
        ..Default::default()
    };
    let steps = (seconds_of_driving.max(0.001) / 1e-3).round() as usize;
    const BATCH: usize = 250;
    let mut out = Vec::with_capacity(64);
    let mut passages = 0usize;
    let mut best_step = f64::INFINITY;
    let mut prev = state(0.0);
    let mut k = 0;
    while k < steps {
        let m = BATCH.min(steps - k);
        let start = std::time::Instant::now();
        for _ in 0..m {
            k += 1;
            let next = state(k as f64 * 1e-3);
            tire.advance(&prev, &next, 25.0, &mut out);
            passages += out.len();
            out.clear();
            prev = next;
        }
        best_step = best_step.min(start.elapsed().as_secs_f64().max(1e-12) / m as f64);
    }
    let samples_per_step = 1e-3 * tire.sample_rate() * 3.0;
    (samples_per_step / best_step, passages as f64 / steps as f64 / best_step)
}
