//! Measurement chain per gauge (tire.md §5.3):
//!
//! `x = G·(1 + δG)·ε` → anti-alias Butterworth low-pass at the synthesis rate →
//! decimate to the sample rate → `+ bias + drift(t) + c_T·(T − T_tare) + n(t)` →
//! faults → ADC (clip, quantize) → minus the tare.
//!
//! Bias, drift and thermal apparent strain are slow, so adding them after the
//! unity-DC-gain filter is equivalent and cheaper. White noise is specified per
//! output sample (in-band noise of the DAQ), so the `noise_ue` of a preset is
//! the σ the extractor sees. The tare is done once, before the run, with the
//! wheel unloaded and at rest: the mean of `tare_samples` noisy, quantized
//! readings. What remains afterwards is tare noise, drift since the tare,
//! thermal changes relative to the tare temperature, gain errors and noise.

use super::config::{DaqConfig, DaqRates, FaultConfig};
use crate::rng::Rng;

/// Transposed direct-form-II biquad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Biquad {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    z1: f64,
    z2: f64,
}

impl Biquad {
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.z1;
        self.z1 = self.b1 * x - self.a1 * y + self.z2;
        self.z2 = self.b2 * x - self.a2 * y;
        y
    }
    /// Steady state for a constant input `x` (unity DC gain).
    pub fn settle(&mut self, x: f64) {
        self.z1 = x * (1.0 - self.b0);
        self.z2 = x * (self.b2 - self.a2);
    }
}

/// Butterworth low-pass of even `order` as cascaded biquads (bilinear
/// transform with pre-warping).
pub fn butterworth_lowpass(order: usize, fc: f64, fs: f64) -> Vec<Biquad> {
    let k = (std::f64::consts::PI * fc / fs).tan();
    (0..order / 2)
        .map(|i| {
            let theta = std::f64::consts::PI * (2 * i + 1) as f64 / (2 * order) as f64;
            let q = 1.0 / (2.0 * theta.cos());
            let norm = 1.0 / (1.0 + k / q + k * k);
            let b0 = k * k * norm;
            Biquad {
                b0,
                b1: 2.0 * b0,
                b2: b0,
                a1: 2.0 * (k * k - 1.0) * norm,
                a2: (1.0 - k / q + k * k) * norm,
                z1: 0.0,
                z2: 0.0,
            }
        })
        .collect()
}

/// Low-frequency group delay \[s] of that filter (Σ 1/(Q_k·ω_c), pre-warped ω_c).
pub fn butterworth_group_delay(order: usize, fc: f64, fs: f64) -> f64 {
    let wc = 2.0 * fs * (std::f64::consts::PI * fc / fs).tan();
    (0..order / 2)
        .map(|i| 2.0 * (std::f64::consts::PI * (2 * i + 1) as f64 / (2 * order) as f64).cos() / wc)
        .sum()
}

/// Cheap approximately normal deviate: Irwin–Hall sum of four 16-bit uniforms
/// from one `next_u64`, scaled to unit variance (tails bounded at ±3.46σ,
/// which is fine for measurement noise and ~10× cheaper than Box–Muller).
#[inline]
pub fn fast_normal(rng: &mut Rng) -> f64 {
    let r = rng.next_u64();
    let s = (r & 0xffff) + ((r >> 16) & 0xffff) + ((r >> 32) & 0xffff) + (r >> 48);
    (s as f64 - 131_070.0) * (1.732_050_807_568_877_2 / 65_536.0)
}

/// Kinds of injected faults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    Dropout,
    Spike,
    Saturation,
    Stuck,
}

/// One injected fault (ground truth for tests): channel, kind, first and last
/// affected output-sample time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEvent {
    pub channel: usize,
    pub kind: FaultKind,
    pub t_start: f64,
    pub t_end: f64,
}

/// Per-unit constants of one gauge's chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelConstants {
    /// G·(1 + δG).
    pub gain: f64,
    /// Bias \[µε].
    pub bias: f64,
    /// Thermal apparent strain [µε/K].
    pub thermal: f64,
}

const NEVER: u64 = u64::MAX;
/// The drift random walk steps every this many output samples (power of 2).
const DRIFT_EVERY: u64 = 256;

/// Nearest ADC code, clipped to [lo, hi] (no libm call).
#[inline(always)]
fn quantize(y: f64, inv_lsb: f64, lo: i64, hi: i64) -> i64 {
    let x = y * inv_lsb;
    // Half away from zero. copysign, not a branch on the sign: the reading
    // is noise about zero between the passages, where a branch on its sign
    // is mispredicted half the time. (At x = −0.0 or NaN both give code 0.)
    let c = (x + 0.5f64.copysign(x)) as i64;
    c.clamp(lo, hi)
}

/// What a reading takes of the noise generator, without the reading: the
/// same draw as [`fast_normal`] in the `read` of [`Daq::run_block_clean`].
#[inline(always)]
fn skip_reading(noise: f64, rng: &mut Rng) {
    if noise > 0.0 {
        rng.next_u64();
    }
}

#[derive(Debug, Clone)]
struct FaultState {
    rng: Rng,
    next: [u64; 4],
    left: [u64; 4],
    sat_code: i64,
    held: Option<i64>,
}

#[derive(Debug, Clone)]
struct Channel {
    k: ChannelConstants,
    filter: [Biquad; 4],
    nst: usize,
    last_in: f64,
    drift: f64,
    tare: f64,
    noise: Rng,
    fault: FaultState,
    last_code: i64,
}

/// One output sample of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaqSample {
    /// Tared reading \[µε]; NaN for a missing sample.
    pub value: f64,
    /// The ADC code is at a rail.
    pub clipped: bool,
    /// The raw ADC code (the extractor's stuck detector compares codes).
    pub code: i64,
}

/// The measurement chain of all gauges of one tire.
#[derive(Debug, Clone)]
pub struct Daq {
    pub rates: DaqRates,
    channels: Vec<Channel>,
    lsb: f64,
    inv_lsb: f64,
    max_code: i64,
    min_code: i64,
    noise: f64,
    drift_sigma: f64,
    n_out: u64,
    faults_on: bool,
    fault_cfg: FaultConfig,
    t_tare: Option<f64>,
    tare_samples: usize,
    log: Vec<FaultEvent>,
    group_delay: f64,
}

/// At most this many fault events are kept for inspection.
const FAULT_LOG_CAP: usize = 4096;

impl Daq {
    /// `noise_seed` / `fault_seed` streams are derived per channel from `label`.
    pub fn new(
        cfg: &DaqConfig,
        rates: DaqRates,
        faults: &FaultConfig,
        constants: &[ChannelConstants],
        noise_seed: u64,
        fault_seed: u64,
        label: &str,
    ) -> Self {
        let sections = butterworth_lowpass(rates.antialias_order, rates.antialias_hz, rates.synth_rate);
        let mut filter = [Biquad::default(); 4];
        filter[..sections.len()].copy_from_slice(&sections);
        let faults_on = faults.dropout_rate > 0.0
            || faults.spike_rate > 0.0
            || faults.saturation_rate > 0.0
            || faults.stuck_rate > 0.0;
        let half = 1i64 << (cfg.adc_bits - 1);
        let channels = constants
            .iter()
            .enumerate()
            .map(|(i, &k)| Channel {
                k,
                filter,
                nst: sections.len(),
                last_in: 0.0,
                drift: 0.0,
                tare: 0.0,
                noise: Rng::derive(noise_seed, &format!("sensor:{label}:noise:{i}")),
                fault: FaultState {
                    rng: Rng::derive(fault_seed, &format!("sensor:{label}:fault:{i}")),
                    next: [NEVER; 4],
                    left: [0; 4],
                    sat_code: half - 1,
                    held: None,
                },
                last_code: 0,
            })
            .collect();
        let drift_every = DRIFT_EVERY;
        let lsb = 2.0 * cfg.adc_range_ue / (1u64 << cfg.adc_bits) as f64;
        let mut d = Self {
            rates,
            channels,
            lsb,
            inv_lsb: 1.0 / lsb,
            max_code: half - 1,
            min_code: -half,
            noise: cfg.noise_ue,
            drift_sigma: cfg.drift_ue_per_sqrt_s * (drift_every as f64 / rates.sample_rate).sqrt(),
            n_out: 0,
            faults_on,
            fault_cfg: faults.clone(),
            t_tare: cfg.tare_temperature_c,
            tare_samples: cfg.tare_samples,
            log: Vec::new(),
            group_delay: butterworth_group_delay(rates.antialias_order, rates.antialias_hz, rates.synth_rate),
        };
        if faults_on {
            for c in 0..d.channels.len() {
                for kind in 0..4 {
                    d.schedule(c, kind, 0);
                }
            }
        }
        d
    }

    /// ADC step \[µε].
    pub fn lsb(&self) -> f64 {
        self.lsb
    }
    /// Group delay of the anti-alias filter \[s] (a known DAQ property; the
    /// extractor uses it to align samples with the encoder).
    pub fn group_delay(&self) -> f64 {
        self.group_delay
    }
    pub fn tare_temperature(&self) -> Option<f64> {
        self.t_tare
    }
    pub fn fault_log(&self) -> &[FaultEvent] {
        &self.log
    }
    pub fn constants(&self, ch: usize) -> ChannelConstants {
        self.channels[ch].k
    }
    pub fn tare_value(&self, ch: usize) -> f64 {
        self.channels[ch].tare
    }

    fn rate(&self, kind: usize) -> f64 {
        let f = &self.fault_cfg;
        [f.dropout_rate, f.spike_rate, f.saturation_rate, f.stuck_rate][kind]
    }
    fn duration(&self, kind: usize) -> u64 {
        let f = &self.fault_cfg;
        let d = [f.dropout_duration_s, 0.0, f.saturation_duration_s, f.stuck_duration_s][kind];
        ((d * self.rates.sample_rate).round() as u64).max(1)
    }

    /// Draws the next event of `kind` on channel `c` (Poisson process).
    fn schedule(&mut self, c: usize, kind: usize, now: u64) {
        let rate = self.rate(kind);
        let fs = self.rates.sample_rate;
        let ch = &mut self.channels[c];
        ch.fault.next[kind] = if rate > 0.0 {
            let u = 1.0 - ch.fault.rng.uniform();
            let wait = (-u.ln() / rate * fs).ceil().min(1e18) as u64;
            now.saturating_add(wait.max(1))
        } else {
            NEVER
        };
    }

    /// Zeroes the chain: averages `tare_samples` readings of the unloaded,
    /// at-rest strains `unloaded[ch]` at `temperature_c` (unless the config
    /// fixed the tare temperature), and settles the filters on `first[ch]`.
    pub fn tare(&mut self, unloaded: &[f64], first: &[f64], temperature_c: f64) {
        let t_tare = *self.t_tare.get_or_insert(temperature_c);
        let (lsb, lo, hi, n) = (self.lsb, self.min_code, self.max_code, self.tare_samples);
        for (c, ch) in self.channels.iter_mut().enumerate() {
            let x = ch.k.gain * unloaded[c] + ch.k.bias + ch.k.thermal * (temperature_c - t_tare);
            let mut sum = 0.0;
            for _ in 0..n {
                let y = x + self.noise * fast_normal(&mut ch.noise);
                sum += quantize(y, 1.0 / lsb, lo, hi) as f64 * lsb;
            }
            ch.tare = sum / n as f64;
            let f0 = ch.k.gain * first[c];
            for b in &mut ch.filter[..ch.nst] {
                b.settle(f0);
            }
            ch.last_in = f0;
        }
    }

    /// Feeds one synthesis-rate sample of true strain into channel `c`.
    #[inline]
    pub fn feed(&mut self, c: usize, strain: f64) {
        let ch = &mut self.channels[c];
        let mut x = ch.k.gain * strain;
        for b in &mut ch.filter[..ch.nst] {
            x = b.process(x);
        }
        ch.last_in = x;
    }

    /// Output samples produced so far.
    pub fn n_out(&self) -> u64 {
        self.n_out
    }

    /// Marks `n` more output samples as produced (after `sample_channel`
    /// was called for every channel with indices n_out .. n_out + n).
    pub fn commit(&mut self, n: u64) {
        self.n_out += n;
    }

    /// The output sample number `n` of channel `c` at time `t` (call after
    /// feeding the last synthesis sample of this output period).
    #[inline]
    pub fn sample_channel(&mut self, c: usize, n: u64, t: f64, temperature_c: f64) -> DaqSample {
        let dt_temp = temperature_c - self.t_tare.unwrap_or(temperature_c);
        let (lsb, inv, lo, hi) = (self.lsb, self.inv_lsb, self.min_code, self.max_code);
        let ch = &mut self.channels[c];
        if n & (DRIFT_EVERY - 1) == 0 && n > 0 {
            ch.drift += self.drift_sigma * fast_normal(&mut ch.noise);
        }
        let mut y = ch.last_in + ch.k.bias + ch.drift + ch.k.thermal * dt_temp;
        if self.noise > 0.0 {
            y += self.noise * fast_normal(&mut ch.noise);
        }
        let mut missing = false;
        let code = if self.faults_on {
            let (sp, missing_now, forced) = self.fault_step(c, n, t);
            missing = missing_now;
            forced.unwrap_or_else(|| quantize(y + sp, inv, lo, hi))
        } else {
            quantize(y, inv, lo, hi)
        };
        let ch = &mut self.channels[c];
        ch.last_code = code;
        DaqSample {
            value: if missing { f64::NAN } else { code as f64 * lsb - ch.tare },
            clipped: code == hi || code == lo,
            code,
        }
    }

    /// Runs a block of synthesis-rate strains `e` through channel `c`: filter,
    /// and at every `dec`-th sample (counting on from `ctr`) an output sample
    /// into `out[k]`. Sample j is at time `t_first + j·dt`; output k has
    /// number `n_out0 + k`. Returns the number of outputs.
    ///
    /// Outputs before `read_from` are not read by anyone: for them the chain
    /// only advances its state (filter, drift, the noise generator by the
    /// draw the reading would take), so that the outputs from `read_from` on
    /// and every later block are bit for bit what they would be had every
    /// output been made; `out[..read_from]` is left as it was. With faults
    /// injected every output is made.
    #[allow(clippy::too_many_arguments)]
    pub fn run_block(
        &mut self,
        c: usize,
        e: &[f64],
        ctr: usize,
        dec: usize,
        n_out0: u64,
        t_first: f64,
        dt: f64,
        temperature_c: f64,
        read_from: usize,
        out: &mut [DaqSample],
    ) -> usize {
        if self.faults_on {
            return self.run_block_faulty(c, e, ctr, dec, n_out0, t_first, dt, temperature_c, out);
        }
        match self.channels[c].nst {
            1 => self.run_block_clean::<1>(c, e, ctr, dec, n_out0, temperature_c, read_from, out),
            2 => self.run_block_clean::<2>(c, e, ctr, dec, n_out0, temperature_c, read_from, out),
            3 => self.run_block_clean::<3>(c, e, ctr, dec, n_out0, temperature_c, read_from, out),
            _ => self.run_block_clean::<4>(c, e, ctr, dec, n_out0, temperature_c, read_from, out),
        }
    }

    /// [`Self::run_block`] without faults, the channel state held in locals
    /// and the filter length fixed (the hot path). Same arithmetic, in the
    /// same order, as [`Self::sample_channel`]. Where every synthesis sample
    /// is an output (`dec` = 1, the `modern` preset), the block is split where
    /// the drift steps, so that the inner loop tests neither the decimation
    /// nor the drift (20 % fewer instructions; one loop, not a filter pass
    /// and an ADC pass: the filter's recursion then runs alone and is slower).
    #[allow(clippy::too_many_arguments)]
    fn run_block_clean<const NST: usize>(
        &mut self,
        c: usize,
        e: &[f64],
        mut ctr: usize,
        dec: usize,
        n_out0: u64,
        temperature_c: f64,
        read_from: usize,
        out: &mut [DaqSample],
    ) -> usize {
        let dt_temp = temperature_c - self.t_tare.unwrap_or(temperature_c);
        let (lsb, inv, lo, hi) = (self.lsb, self.inv_lsb, self.min_code, self.max_code);
        let (noise, drift_sigma) = (self.noise, self.drift_sigma);
        let ch = &mut self.channels[c];
        let mut f: [Biquad; NST] = std::array::from_fn(|i| ch.filter[i]);
        let (gain, bias, tare) = (ch.k.gain, ch.k.bias, ch.tare);
        let thermal = ch.k.thermal * dt_temp;
        let mut drift = ch.drift;
        let mut last = ch.last_in;
        // A local copy keeps the generator in registers (written back below).
        let mut rng = ch.noise.clone();
        // One output sample from the filter's output x.
        let read = |x: f64, drift: f64, rng: &mut Rng| {
            let mut y = x + bias + drift + thermal;
            if noise > 0.0 {
                y += noise * fast_normal(rng);
            }
            let code = quantize(y, inv, lo, hi);
            DaqSample { value: code as f64 * lsb - tare, clipped: code == hi || code == lo, code }
        };
        let mut k = 0usize;
        if dec == 1 {
            let mut j = 0usize;
            while j < e.len() {
                let n = n_out0 + j as u64;
                let phase = n & (DRIFT_EVERY - 1);
                if phase == 0 && n > 0 {
                    drift += drift_sigma * fast_normal(&mut rng);
                }
                let end = e.len().min(j + (DRIFT_EVERY - phase) as usize);
                // Unread outputs first: the filter and the noise draw only.
                let mid = read_from.clamp(j, end);
                for &x in &e[j..mid] {
                    let mut x = gain * x;
                    for b in &mut f {
                        x = b.process(x);
                    }
                    skip_reading(noise, &mut rng);
                    last = x;
                }
                for (&x, o) in e[mid..end].iter().zip(&mut out[mid..end]) {
                    let mut x = gain * x;
                    for b in &mut f {
                        x = b.process(x);
                    }
                    *o = read(x, drift, &mut rng);
                    last = x;
                }
                j = end;
            }
            k = e.len();
        } else {
            for &x in e {
                let mut x = gain * x;
                for b in &mut f {
                    x = b.process(x);
                }
                last = x;
                ctr += 1;
                if ctr == dec {
                    ctr = 0;
                    let n = n_out0 + k as u64;
                    if n & (DRIFT_EVERY - 1) == 0 && n > 0 {
                        drift += drift_sigma * fast_normal(&mut rng);
                    }
                    if k >= read_from {
                        out[k] = read(x, drift, &mut rng);
                    } else {
                        skip_reading(noise, &mut rng);
                    }
                    k += 1;
                }
            }
        }
        ch.filter[..NST].copy_from_slice(&f);
        ch.last_in = last;
        if k > read_from {
            ch.last_code = out[k - 1].code;
        }
        ch.drift = drift;
        ch.noise = rng;
        k
    }

    /// [`Self::run_block`] with fault injection.
    #[allow(clippy::too_many_arguments)]
    fn run_block_faulty(
        &mut self,
        c: usize,
        e: &[f64],
        ctr: usize,
        dec: usize,
        n_out0: u64,
        t_first: f64,
        dt: f64,
        temperature_c: f64,
        out: &mut [DaqSample],
    ) -> usize {
        let nst = self.channels[c].nst;
        let gain = self.channels[c].k.gain;
        let mut f = self.channels[c].filter;
        let mut ctr = ctr;
        let mut k = 0usize;
        let mut last = self.channels[c].last_in;
        for (j, &x) in e.iter().enumerate() {
            let mut x = gain * x;
            for b in &mut f[..nst] {
                x = b.process(x);
            }
            ctr += 1;
            if ctr == dec {
                ctr = 0;
                self.channels[c].last_in = x;
                out[k] = self.sample_channel(c, n_out0 + k as u64, t_first + j as f64 * dt, temperature_c);
                k += 1;
            }
            last = x;
        }
        let ch = &mut self.channels[c];
        ch.filter = f;
        ch.last_in = last;
        k
    }

    /// Advances channel `c`'s faults by one output sample: (spike to add,
    /// sample missing, forced ADC code).
    fn fault_step(&mut self, c: usize, n: u64, t: f64) -> (f64, bool, Option<i64>) {
        let mut spike = 0.0;
        let mut forced = None;
        for kind in 0..4 {
            if self.channels[c].fault.next[kind] <= n && self.channels[c].fault.left[kind] == 0 {
                let dur = self.duration(kind);
                let fs = self.rates.sample_rate;
                if self.log.len() < FAULT_LOG_CAP {
                    let k =
                        [FaultKind::Dropout, FaultKind::Spike, FaultKind::Saturation, FaultKind::Stuck][kind];
                    self.log.push(FaultEvent {
                        channel: c,
                        kind: k,
                        t_start: t,
                        t_end: t + (dur - 1) as f64 / fs,
                    });
                }
                let ch = &mut self.channels[c];
                ch.fault.left[kind] = dur;
                match kind {
                    1 => {
                        let f = &self.fault_cfg;
                        let a = ch.fault.rng.range(f.spike_min_ue, f.spike_max_ue);
                        spike = if ch.fault.rng.chance(0.5) { a } else { -a };
                    }
                    2 => {
                        ch.fault.sat_code =
                            if ch.fault.rng.chance(0.5) { self.max_code } else { self.min_code };
                    }
                    3 => ch.fault.held = Some(ch.last_code),
                    _ => {}
                }
                self.schedule(c, kind, n);
            }
        }
        let ch = &mut self.channels[c];
        let f = &mut ch.fault;
        let missing = f.left[0] > 0;
        if f.left[2] > 0 {
            forced = Some(f.sat_code);
        }
        if f.left[3] > 0 {
            forced = f.held.or(forced);
        }
        for l in &mut f.left {
            *l = l.saturating_sub(1);
        }
        if f.left[3] == 0 {
            f.held = None;
        }
        (spike, missing, forced)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Half away from zero by a branch on the sign, as the ADC rounded before.
    fn quantize_branching(y: f64, inv_lsb: f64, lo: i64, hi: i64) -> i64 {
        let x = y * inv_lsb;
        ((x + if x >= 0.0 { 0.5 } else { -0.5 }) as i64).clamp(lo, hi)
    }

    #[test]
    fn quantize_rounds_half_away_from_zero_and_clips() {
        let (inv, lo, hi) = (1.0 / 0.3, -32_768, 32_767);
        let mut values = vec![0.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e12, -1e12];
        for k in -40..=40 {
            let x = k as f64 * 0.5;
            for d in [-1e-12, 0.0, 1e-12] {
                values.push((x + d) * 0.3);
            }
        }
        let mut r = Rng::derive(7, "quantize");
        values.extend((0..10_000).map(|_| 3.0 * fast_normal(&mut r)));
        for y in values {
            assert_eq!(quantize(y, inv, lo, hi), quantize_branching(y, inv, lo, hi), "y = {y}");
        }
        assert_eq!(quantize(0.15, 1.0 / 0.3, lo, hi), 1);
        assert_eq!(quantize(-0.15, 1.0 / 0.3, lo, hi), -1);
        assert_eq!(quantize(1e9, inv, lo, hi), hi);
        assert_eq!(quantize(-1e9, inv, lo, hi), lo);
    }
}
