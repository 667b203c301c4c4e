//! Feature extraction from the sampled signals and the encoder angle only
//! (tire.md §6): per station passage the seed's offsets and tensile peaks.
//!
//! Per station, the encoder gives the station angle θ from the patch centre
//! (the mounting angle is a calibration constant; the anti-alias group delay is
//! a known DAQ property and is compensated). Each passage keeps:
//! - an offset window (default θ ∈ [−100°, −60°] before the patch; optionally
//!   also its mirror [60°, 100°] after it), thinned to at most
//!   `offset_samples` samples → robust offset = median. Both sides centre the
//!   offset on the passage in time; one side alone lags by its centre angle
//!   (80°: 25 ms at 50 km/h);
//! - a search window θ ∈ [−search, +search] (default ±30°), every sample
//!   (thinned ×2, ×4, … only at crawling speed, to stay within
//!   `buffer_capacity`) → zero-phase quadratic Savitzky–Golay smoothing,
//!   maxima (axial: front θ < 0 and rear θ ≥ 0; circumferential: one), 3-point
//!   parabolic sub-sample refinement.
//!
//! The passage closes at θ = +search (a few ms of latency), or at the end of
//! the mirrored offset window. Peaks are
//! **absolute** tared values (not peak − offset), like the seed's Figure 3; the
//! offsets are separate features. Faults are detected on every sample while
//! streaming: missing samples (DROPOUT), ADC codes at a rail (SATURATED),
//! `stuck_run` identical codes (STUCK), isolated second-difference outliers
//! (SPIKE, repaired by the neighbours' mean). Policy for flagged passages:
//! a gauge whose search window saw a dropout, saturation or stuck run gives
//! NaN peaks; its offset is NaN if the offset window was stuck or lost more
//! than half its samples (saturated samples are excluded from the median);
//! repaired spikes and FEW_SAMPLES keep their values. Finally any value
//! outside `physical_range_ue` becomes NaN (and the passage gets FAULT), so
//! no passage ever yields a value outside the physical range.

use super::config::ExtractConfig;
use super::daq::DaqSample;
use super::layout::{Orientation, Role};
use super::strain::fast_floor;
use crate::types::{Feature, Features, Quality, Wheel};
use std::f64::consts::{PI, TAU};

/// A gauge as the extractor knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaugeSlot {
    pub channel: usize,
    pub role: Role,
    pub orientation: Orientation,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tag {
    None,
    Offset,
    Window,
}

#[derive(Debug, Clone)]
struct GaugeTrack {
    off: Vec<f64>,
    win: Vec<f64>,
    flags_off: Quality,
    flags_win: Quality,
    run: usize,
    last_code: i64,
    /// x_{i−2}, x_{i−1} for the streaming spike test.
    x2: f64,
    x1: f64,
}

#[derive(Debug, Clone)]
struct Station {
    index: usize,
    /// Station angle offset (mounting angle − patch phase) [rad].
    phi: f64,
    gauges: Vec<GaugeSlot>,
    track: Vec<GaugeTrack>,
    k: i64,
    started: bool,
    closed: bool,
    saw_before: bool,
    off_next: f64,
    win_theta: Vec<f64>,
    win_t: Vec<f64>,
    /// The search window keeps every `stride`-th sample (1, doubled while crawling).
    stride: usize,
    stride_ctr: usize,
    n_patch: usize,
    t_cross: f64,
    prev_t: f64,
    prev_th: f64,
    prev_tag: Tag,
    /// Where the previous sample was stored (for spike repair).
    prev_store: Option<(Tag, usize)>,
    dth_sum: f64,
    dth_n: usize,
    /// Sum and count of the offset window's sample times (the instant the
    /// offsets stand for is their mean).
    off_t_sum: f64,
    off_t_n: usize,
}

/// Streams samples, emits `Features` per closed passage.
#[derive(Debug, Clone)]
pub struct Extractor {
    ctx: Context,
    stations: Vec<Station>,
}

/// What the stations share (kept apart from them so that a station and the
/// context can be borrowed at once in the per-sample path).
#[derive(Debug, Clone)]
struct Context {
    cfg: ExtractConfig,
    wheel: Wheel,
    r_liner: f64,
    group_delay: f64,
    /// (search, offset window lo, hi, patch half-angle) [rad].
    angles: (f64, f64, f64, f64),
    /// The passage closes at this station angle [rad].
    close_at: f64,
    scratch: Vec<f64>,
    smooth: Vec<f64>,
}

impl Extractor {
    /// `stations`: (nominal mounting angle \[rad], gauges); `patch_phase`: the
    /// encoder angle of the patch centre for a 0° station \[rad].
    pub fn new(
        cfg: &ExtractConfig,
        wheel: Wheel,
        r_liner: f64,
        patch_phase: f64,
        group_delay: f64,
        stations: Vec<(f64, Vec<GaugeSlot>)>,
    ) -> Self {
        let cap = cfg.buffer_capacity;
        let stations = stations
            .into_iter()
            .enumerate()
            .map(|(index, (angle, gauges))| Station {
                index,
                phi: angle - patch_phase,
                track: gauges
                    .iter()
                    .map(|_| GaugeTrack {
                        off: Vec::with_capacity(cfg.offset_samples + 1),
                        win: Vec::with_capacity(cap),
                        flags_off: Quality::OK,
                        flags_win: Quality::OK,
                        run: 0,
                        last_code: i64::MIN,
                        x2: f64::NAN,
                        x1: f64::NAN,
                    })
                    .collect(),
                gauges,
                k: i64::MIN,
                started: false,
                closed: false,
                saw_before: false,
                off_next: f64::NEG_INFINITY,
                win_theta: Vec::with_capacity(cap),
                win_t: Vec::with_capacity(cap),
                stride: 1,
                stride_ctr: 0,
                n_patch: 0,
                t_cross: f64::NAN,
                prev_t: f64::NAN,
                prev_th: f64::NAN,
                prev_tag: Tag::None,
                prev_store: None,
                dth_sum: 0.0,
                dth_n: 0,
                off_t_sum: 0.0,
                off_t_n: 0,
            })
            .collect();
        let ctx = Context {
            cfg: cfg.clone(),
            wheel,
            r_liner,
            group_delay,
            angles: (
                cfg.search_deg.to_radians(),
                cfg.offset_window_deg[0].to_radians(),
                cfg.offset_window_deg[1].to_radians(),
                cfg.patch_half_deg.to_radians(),
            ),
            close_at: if cfg.offset_mirror {
                -cfg.offset_window_deg[0].to_radians()
            } else {
                cfg.search_deg.to_radians()
            },
            scratch: Vec::with_capacity(cap),
            smooth: Vec::with_capacity(cap),
        };
        Self { ctx, stations }
    }

    pub fn group_delay(&self) -> f64 {
        self.ctx.group_delay
    }

    /// One output sample: time, encoder angle \[rad] (already aligned for the
    /// DAQ delay), and every channel's sample.
    pub fn push(&mut self, t: f64, enc: f64, samples: &[DaqSample], out: &mut Vec<Features>) {
        self.push_block(&[t], &[enc], samples, 1, out);
    }

    /// A block of output samples: sample k of channel c is
    /// `samples[c·stride + k]`. The encoder angle must be monotone within a
    /// block (it is linear within a step).
    pub fn push_block(
        &mut self,
        ts: &[f64],
        encs: &[f64],
        samples: &[DaqSample],
        stride: usize,
        out: &mut Vec<Features>,
    ) {
        let n = ts.len();
        if n == 0 {
            return;
        }
        for st in &mut self.stations {
            let (skip, ka) = self.ctx.block_skip(st, encs[0], encs[n - 1], n);
            if let BlockSkip::Skip { before, thb } = skip {
                if before {
                    st.saw_before = true;
                }
                for (g, slot) in st.gauges.iter().enumerate() {
                    let tr = &mut st.track[g];
                    tr.x2 = samples[slot.channel * stride + n - 2].value;
                    tr.x1 = samples[slot.channel * stride + n - 1].value;
                }
                st.prev_t = ts[n - 1];
                st.prev_th = thb;
                continue;
            }
            for k in 0..n {
                self.ctx.push_station(st, ts[k], encs[k], ka, samples, stride, k, out);
            }
        }
    }

    /// Which channels the next [`Self::push_block`] reads in full, for a
    /// block of `n` samples whose encoder angles run from `enc_first` to
    /// `enc_last`: `full[c]` is set for a channel of a station that works
    /// through the block sample by sample, and left as it is for a channel of
    /// a station that skips it (which reads only the block's last two samples,
    /// for its spike test). Channels of no station are never read.
    pub fn channels_read(&self, enc_first: f64, enc_last: f64, n: usize, full: &mut [bool]) {
        for st in &self.stations {
            if let (BlockSkip::Work, _) = self.ctx.block_skip(st, enc_first, enc_last, n) {
                for slot in &st.gauges {
                    full[slot.channel] = true;
                }
            }
        }
    }
}

/// What a station does with a block of samples.
enum BlockSkip {
    /// Sample by sample.
    Work,
    /// Nothing but the spike test's two last samples: the block lies outside
    /// both windows (`before`: ahead of the search window), ending at angle `thb`.
    Skip { before: bool, thb: f64 },
}

impl Context {
    /// The fast skip (one home for [`Extractor::push_block`] and
    /// [`Extractor::channels_read`]): the whole block lies in one passage,
    /// outside both windows, with nothing left to do there (closed, or before
    /// the search window of an already started passage: before the offset
    /// window or between the two). Also the revolution number of the block's
    /// first sample.
    #[inline]
    fn block_skip(&self, st: &Station, enc_first: f64, enc_last: f64, n: usize) -> (BlockSkip, f64) {
        let (search, w0, w1, _) = self.angles;
        let (ba, bb) = (enc_first + st.phi, enc_last + st.phi);
        let (ka, kb) = (fast_floor((ba + PI) * (1.0 / TAU)), fast_floor((bb + PI) * (1.0 / TAU)));
        let (tha, thb) = (ba - TAU * ka, bb - TAU * kb);
        let same = ka == kb && ka as i64 == st.k && st.started && n >= 2;
        let after = st.closed && tha >= search && thb >= search;
        let before = tha < w0 && thb < w0;
        let between = tha > w1 && thb > w1 && tha < -search && thb < -search;
        let before = before || between;
        if same && (after || before) && st.prev_tag == Tag::None {
            (BlockSkip::Skip { before, thb }, ka)
        } else {
            (BlockSkip::Work, ka)
        }
    }

    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn push_station(
        &mut self,
        st: &mut Station,
        t: f64,
        enc: f64,
        revolution_hint: f64,
        samples: &[DaqSample],
        stride: usize,
        k: usize,
        out: &mut Vec<Features>,
    ) {
        let (cfg_search, w0, w1, half) = self.angles;
        let big = enc + st.phi;
        // The revolution number: within a block mostly the block's first
        // (`revolution_hint`), which two comparisons confirm without the two
        // saturating float-integer conversions of the floor.
        let q = (big + PI) * (1.0 / TAU);
        let (kf, kp) = if q >= revolution_hint && q < revolution_hint + 1.0 {
            (revolution_hint, revolution_hint as i64)
        } else {
            let kf = fast_floor(q);
            (kf, kf as i64)
        };
        let th = big - TAU * kf;
        let dth = th - st.prev_th;
        // The automatic threshold is never below 300 µε: test cheaply first.
        let min_thr = self.cfg.spike_threshold_ue.unwrap_or(300.0);

        // Spike test of the previous sample, now that its right neighbour is here.
        if st.prev_tag == Tag::None {
            for (g, slot) in st.gauges.iter().enumerate() {
                let tr = &mut st.track[g];
                tr.x2 = tr.x1;
                tr.x1 = samples[slot.channel * stride + k].value;
            }
        } else {
            for (g, slot) in st.gauges.iter().enumerate() {
                let x0 = samples[slot.channel * stride + k].value;
                let tr = &mut st.track[g];
                let (x2, x1) = (tr.x2, tr.x1);
                if x0.is_finite() && x1.is_finite() && x2.is_finite() && st.prev_tag != Tag::None {
                    let mid = 0.5 * (x2 + x0);
                    let dev = x1 - mid;
                    if dev.abs() > min_thr
                        && (x1 - x2) * (x1 - x0) > 0.0
                        && dev.abs() > spike_threshold(&self.cfg, self.r_liner, dth)
                    {
                        let fl = Quality::SPIKE | Quality::FAULT;
                        match st.prev_tag {
                            Tag::Offset => tr.flags_off.insert(fl),
                            Tag::Window => tr.flags_win.insert(fl),
                            Tag::None => {}
                        }
                        match st.prev_store {
                            Some((Tag::Offset, i)) if i < tr.off.len() => tr.off[i] = mid,
                            Some((Tag::Window, i)) if i < tr.win.len() => tr.win[i] = mid,
                            _ => {}
                        }
                    }
                }
                tr.x2 = x1;
                tr.x1 = x0;
            }
        }

        if kp != st.k {
            if st.started && !st.closed && kp == st.k + 1 {
                self.close(st, out);
            }
            st.reset(kp);
        }

        st.prev_store = None;
        let in_offset = (th >= w0 && th <= w1) || (self.cfg.offset_mirror && th >= -w1 && th <= -w0);
        let tag = if st.closed {
            Tag::None
        } else if in_offset {
            Tag::Offset
        } else if th >= -cfg_search && th < cfg_search {
            Tag::Window
        } else {
            Tag::None
        };
        if !st.closed && th < -cfg_search {
            st.saw_before = true;
        }
        match tag {
            Tag::Offset => {
                let store = th >= st.off_next;
                if store {
                    st.off_t_sum += t;
                    st.off_t_n += 1;
                    let sides = if self.cfg.offset_mirror { 2.0 } else { 1.0 };
                    st.off_next = th + sides * (w1 - w0) / self.cfg.offset_samples as f64;
                }
                for (g, slot) in st.gauges.iter().enumerate() {
                    let s = samples[slot.channel * stride + k];
                    let tr = &mut st.track[g];
                    Self::stream_flags(true, tr, s, self.cfg.stuck_run);
                    if store && tr.off.len() < self.cfg.offset_samples {
                        tr.off.push(if s.clipped { f64::NAN } else { s.value });
                        st.prev_store = Some((Tag::Offset, tr.off.len() - 1));
                    }
                }
            }
            Tag::Window => {
                // The encoder step per sample, for the smoothing's width.
                if dth.is_finite() && dth.abs() < 0.5 {
                    st.dth_sum += dth.abs();
                    st.dth_n += 1;
                }
                if st.prev_th.is_finite() && st.prev_th < 0.0 && th >= 0.0 && st.t_cross.is_nan() {
                    let f = (-st.prev_th / (th - st.prev_th)).clamp(0.0, 1.0);
                    st.t_cross = st.prev_t + f * (t - st.prev_t);
                }
                if th.abs() < half {
                    st.n_patch += 1;
                }
                // The stride is a power of two: a mask, not a division per sample.
                debug_assert!(st.stride.is_power_of_two());
                let store = st.stride_ctr & (st.stride - 1) == 0;
                st.stride_ctr += 1;
                if store && st.win_t.len() == self.cfg.buffer_capacity {
                    // Crawling: keep every other sample, store half as often.
                    let keep = |v: &mut Vec<f64>| {
                        let n = v.len().div_ceil(2);
                        for i in 0..n {
                            v[i] = v[2 * i];
                        }
                        v.truncate(n);
                    };
                    keep(&mut st.win_t);
                    keep(&mut st.win_theta);
                    for tr in &mut st.track {
                        keep(&mut tr.win);
                    }
                    st.stride *= 2;
                }
                if store {
                    st.win_t.push(t);
                    st.win_theta.push(th);
                    st.prev_store = Some((Tag::Window, st.win_t.len() - 1));
                }
                for (g, slot) in st.gauges.iter().enumerate() {
                    let s = samples[slot.channel * stride + k];
                    let tr = &mut st.track[g];
                    Self::stream_flags(false, tr, s, self.cfg.stuck_run);
                    if store {
                        tr.win.push(s.value);
                    }
                }
            }
            Tag::None => {
                if st.prev_tag != Tag::None {
                    for tr in &mut st.track {
                        tr.run = 0;
                        tr.last_code = i64::MIN;
                    }
                }
            }
        }
        st.prev_t = t;
        st.prev_th = th;
        st.prev_tag = tag;
        if !st.closed && st.started && th >= self.close_at {
            self.close(st, out);
        }
    }

    #[inline]
    fn stream_flags(in_offset: bool, tr: &mut GaugeTrack, s: DaqSample, stuck_run: usize) {
        let flags = if in_offset { &mut tr.flags_off } else { &mut tr.flags_win };
        if s.value.is_nan() {
            flags.insert(Quality::DROPOUT | Quality::FAULT);
            tr.run = 0;
            tr.last_code = i64::MIN;
            return;
        }
        if s.clipped {
            flags.insert(Quality::SATURATED | Quality::FAULT);
        }
        if stuck_run > 0 && s.code == tr.last_code {
            tr.run += 1;
            if tr.run + 1 >= stuck_run {
                flags.insert(Quality::STUCK | Quality::FAULT);
            }
        } else {
            tr.run = 0;
            tr.last_code = s.code;
        }
    }

    fn close(&mut self, st: &mut Station, out: &mut Vec<Features>) {
        let cfg = &self.cfg;
        st.closed = true;
        // A passage we did not see from before the search window is partial.
        if !st.saw_before || !st.gauges.iter().any(|g| g.role != Role::None) {
            return;
        }
        let mut values = [f64::NAN; Feature::COUNT];
        let mut quality = Quality::OK;
        let n = st.win_t.len();
        let dth = if st.dth_n > 0 { st.dth_sum / st.dth_n as f64 } else { 0.0 };
        let ds_mm = self.r_liner * dth * 1e3 * st.stride as f64;
        let m = if ds_mm > 0.0 { ((cfg.smooth_mm / ds_mm).round() as usize).min(12) } else { 0 };
        let m = if n >= 2 * m + 3 { m } else { n.saturating_sub(3) / 2 };
        let few = st.n_patch < cfg.min_patch_samples || n < 5;
        if few {
            quality.insert(Quality::FEW_SAMPLES);
        }
        // Sums and counts of the axial gauges' front and rear peak positions
        // (window sample index, fractional).
        let mut peak_at = [(0.0, 0usize); 2];
        for (g, slot) in st.gauges.iter().enumerate() {
            if slot.role == Role::None {
                continue;
            }
            let tr = &mut st.track[g];
            quality.insert(tr.flags_off);
            quality.insert(tr.flags_win);
            // Offset: median of the finite (not clipped, not missing) samples.
            self.scratch.clear();
            self.scratch.extend(tr.off.iter().copied().filter(|v| v.is_finite()));
            let offset = if tr.flags_off.contains(Quality::STUCK)
                || self.scratch.len() < 3
                || 2 * self.scratch.len() < tr.off.len()
            {
                if self.scratch.len() < 3 {
                    quality.insert(Quality::FEW_SAMPLES);
                }
                f64::NAN
            } else {
                median(&mut self.scratch)
            };
            let bad_win = tr.flags_win.contains(Quality::DROPOUT)
                || tr.flags_win.contains(Quality::SATURATED)
                || tr.flags_win.contains(Quality::STUCK)
                || n < 5;
            let (front, rear, single) = if bad_win {
                (f64::NAN, f64::NAN, f64::NAN)
            } else {
                savgol2(&tr.win, m, &mut self.smooth);
                let y = &self.smooth;
                let th = &st.win_theta;
                let split = th.partition_point(|&x| x < 0.0);
                match slot.orientation {
                    Orientation::Axial => {
                        let (front, i_front) = peak(&y[..split]);
                        let (rear, i_rear) = peak(&y[split..]);
                        for (k, i) in [(0, i_front), (1, i_rear + split as f64)] {
                            if i.is_finite() {
                                peak_at[k].0 += i;
                                peak_at[k].1 += 1;
                            }
                        }
                        (front, rear, f64::NAN)
                    }
                    Orientation::Circumferential => (f64::NAN, f64::NAN, peak(y).0),
                }
            };
            let (io, ipk) = match slot.role {
                Role::X => (Feature::OSx.index(), [Feature::Ex.index(), usize::MAX]),
                Role::Y1 => (Feature::OSy1.index(), [Feature::Ey1f.index(), Feature::Ey1r.index()]),
                Role::Y2 => (Feature::OSy2.index(), [Feature::Ey2f.index(), Feature::Ey2r.index()]),
                Role::None => unreachable!(),
            };
            values[io] = offset;
            match slot.role {
                Role::X => values[ipk[0]] = single,
                _ => {
                    values[ipk[0]] = front;
                    values[ipk[1]] = rear;
                }
            }
        }
        let [lo, hi] = cfg.physical_range_ue;
        for v in &mut values {
            if v.is_finite() && !(lo..=hi).contains(v) {
                *v = f64::NAN;
                quality.insert(Quality::FAULT);
            }
        }
        let t = if st.t_cross.is_finite() {
            st.t_cross
        } else {
            // No sample pair straddled the centre (e.g. a dropout there).
            st.win_theta
                .iter()
                .zip(&st.win_t)
                .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
                .map(|(_, &t)| t)
                .unwrap_or(st.prev_t)
        };
        let t_offset = if st.off_t_n > 0 { st.off_t_sum / st.off_t_n as f64 } else { t };
        // A peak's time from its fractional sample position in the window.
        let time_at = |(sum, count): (f64, usize)| {
            if count == 0 || st.win_t.is_empty() {
                return t;
            }
            let x = (sum / count as f64).clamp(0.0, (st.win_t.len() - 1) as f64);
            let i = (x.floor() as usize).min(st.win_t.len().saturating_sub(2));
            match st.win_t.get(i + 1) {
                Some(&next) => st.win_t[i] + (x - i as f64) * (next - st.win_t[i]),
                None => st.win_t[i],
            }
        };
        let (t_front, t_rear) = (time_at(peak_at[0]), time_at(peak_at[1]));
        out.push(Features {
            t: t - self.group_delay,
            t_offset: t_offset - self.group_delay,
            t_front: t_front - self.group_delay,
            t_rear: t_rear - self.group_delay,
            wheel: self.wheel,
            station: st.index,
            values,
            quality,
        });
    }
}

impl Station {
    fn reset(&mut self, k: i64) {
        self.k = k;
        self.started = true;
        self.closed = false;
        self.saw_before = false;
        self.off_next = f64::NEG_INFINITY;
        self.win_t.clear();
        self.win_theta.clear();
        self.stride = 1;
        self.stride_ctr = 0;
        self.n_patch = 0;
        self.t_cross = f64::NAN;
        self.dth_sum = 0.0;
        self.dth_n = 0;
        self.off_t_sum = 0.0;
        self.off_t_n = 0;
        for tr in &mut self.track {
            tr.off.clear();
            tr.win.clear();
            tr.flags_off = Quality::OK;
            tr.flags_win = Quality::OK;
        }
    }
}

/// Spike threshold [µε] for an encoder step `dth` per sample. Not inlined:
/// it is only needed for the rare candidate, and inlined, the compiler
/// hoisted its division into every sample.
#[inline(never)]
fn spike_threshold(cfg: &ExtractConfig, r_liner: f64, dth: f64) -> f64 {
    if let Some(t) = cfg.spike_threshold_ue {
        return t;
    }
    if !dth.is_finite() {
        return f64::INFINITY;
    }
    let ds_mm = r_liner * dth.abs() * 1e3;
    (300.0 + 1500.0 * (ds_mm / 10.0).powi(2)).min(3000.0)
}

fn median(v: &mut [f64]) -> f64 {
    let n = v.len();
    let mid = n / 2;
    let (_, &mut hi, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    if n % 2 == 1 {
        hi
    } else {
        let lo = v[..mid].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lo + hi)
    }
}

/// Zero-phase quadratic Savitzky–Golay smoothing with half-width `m`
/// (edges: the raw samples). Weights c_j = 3(3m²+3m−1−5j²)/((2m+3)(2m+1)(2m−1)).
fn savgol2(x: &[f64], m: usize, y: &mut Vec<f64>) {
    y.clear();
    y.extend_from_slice(x);
    if m == 0 || x.len() < 2 * m + 1 {
        return;
    }
    let mf = m as f64;
    let den = (2.0 * mf + 3.0) * (2.0 * mf + 1.0) * (2.0 * mf - 1.0);
    let mut w = [0.0; 13];
    for (j, wj) in w.iter_mut().enumerate().take(m + 1) {
        let jf = j as f64;
        *wj = 3.0 * (3.0 * mf * mf + 3.0 * mf - 1.0 - 5.0 * jf * jf) / den;
    }
    for i in m..x.len() - m {
        let mut s = w[0] * x[i];
        for j in 1..=m {
            s += w[j] * (x[i - j] + x[i + j]);
        }
        y[i] = s;
    }
}

/// The largest value of `y`, refined on the parabola through its neighbours,
/// and its fractional index (NaN, NaN when `y` is empty).
fn peak(y: &[f64]) -> (f64, f64) {
    let Some((i, &v)) = y.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return (f64::NAN, f64::NAN);
    };
    if i == 0 || i + 1 >= y.len() {
        return (v, i as f64);
    }
    let (a, b, c) = (y[i - 1], v, y[i + 1]);
    let den = a - 2.0 * b + c;
    if den < 0.0 {
        (b - (a - c) * (a - c) / (8.0 * den), i as f64 + 0.5 * (a - c) / den)
    } else {
        (b, i as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn savgol_keeps_quadratics() {
        let x: Vec<f64> = (0..40).map(|i| 3.0 + 0.5 * i as f64 - 0.02 * (i * i) as f64).collect();
        let mut y = Vec::new();
        savgol2(&x, 5, &mut y);
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn parabolic_peak_is_exact_for_a_parabola() {
        let y: Vec<f64> = (0..9).map(|i| 100.0 - (i as f64 - 4.3).powi(2)).collect();
        let (v, i) = peak(&y);
        assert!((v - 100.0).abs() < 1e-9 && (i - 4.3).abs() < 1e-9, "{v} at {i}");
    }

    #[test]
    fn median_odd_even() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
    }
}
