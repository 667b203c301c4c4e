//! Scoring of one wheel's estimates against its truth: one home for `run`,
//! `sweep`, `replay` and `score`.
//!
//! Three views of the same estimates (seed Eq. 1–3 through
//! [`ErrorAccumulator`]): each estimate against the truth at the instant its
//! features describe ("passage"), and at every truth step the held
//! (zero-order) estimate and the now-cast. The truth is what the scorer is
//! given; the estimator never sees it.

use crate::estimator::baseline::PacejkaFit;
use crate::metrics::ErrorAccumulator;
use crate::node::TireNode;
use crate::tire::{MagicFormula, SlipInput};
use crate::types::{Estimate, Features, Quantity, SlipRegion, TireState, Wheel};
use serde::{Deserialize, Serialize};

/// Per wheel and quantity: the held estimate and the now-cast against the
/// 1 kHz truth, and each estimate against the truth at its own instant (the
/// one its features describe).
#[derive(Debug, Clone, Default, Serialize)]
pub struct WheelScores {
    pub held: [ErrorAccumulator; 4],
    pub nowcast: [ErrorAccumulator; 4],
    pub passage: [ErrorAccumulator; 4],
    /// The Pacejka-fit baseline for Fy, fed the true α and Fz (1 kHz).
    pub baseline_fy: ErrorAccumulator,
    /// The same baseline at the estimates' instants.
    pub baseline_fy_passage: ErrorAccumulator,
    pub estimates: u64,
    /// Passages the extractor closed, and those with a quality flag set.
    pub passages: u64,
    pub flagged_passages: u64,
    /// [`Self::passage`] over the estimates that say they are valid
    /// ([`crate::estimator::validity`]).
    pub passage_valid: [ErrorAccumulator; 4],
    /// The grip estimate and the validity flags at the estimates' instants.
    pub grip: GripScores,
}

/// One wheel's grip estimate against the truth's friction utilization
/// ([`truth_utilization`]) and how its validity flags fared, at the
/// estimates' instants after the warm-up.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GripScores {
    pub utilization: ErrorAccumulator,
    /// Estimates scored, and those that said valid.
    pub scored: u64,
    pub valid: u64,
    /// Scored estimates whose truth ran past the lateral force peak
    /// ([`past_lateral_peak`]; counted when the scorer knows the car's tire),
    /// those of them flagged at or past the peak, and those not flagged valid.
    pub past_peak: u64,
    pub past_peak_flagged: u64,
    pub past_peak_not_valid: u64,
}

impl GripScores {
    pub fn merge(&mut self, o: &GripScores) {
        self.utilization.merge(&o.utilization);
        self.scored += o.scored;
        self.valid += o.valid;
        self.past_peak += o.past_peak;
        self.past_peak_flagged += o.past_peak_flagged;
        self.past_peak_not_valid += o.past_peak_not_valid;
    }
}

impl WheelScores {
    /// What a user must hear of a wheel whose estimator got nothing to work
    /// with from the passages the extractor closed (a sensor whose sample
    /// rate or ADC range does not suit the run): its scores are NaN.
    pub fn warning(&self, wheel: Wheel) -> Option<String> {
        if self.estimates > 0 {
            return None;
        }
        Some(if self.passages == 0 {
            // A layout without the gauges the extractor reads closes none.
            format!(
                "{wheel}: no estimate: the sensor closed no passage (its layout needs the gauges the \
                 extractor reads, roles x, y1 and y2, and a sample rate that suits the speed); its errors are NaN"
            )
        } else {
            format!(
                "{wheel}: no estimate from {} passages (see the quality column of features.csv, and check the \
                 sensor's sample rate against the speed and its ADC range)",
                self.passages
            )
        })
    }
}

/// Scores one wheel: feed it the truth at every step, the passages and
/// estimates as the node releases them, then the held estimate and now-cast
/// at the step's end. Samples before `warmup` \[s] are not scored.
pub struct WheelScorer {
    wheel: Wheel,
    warmup: f64,
    history: TruthHistory,
    baseline: Option<PacejkaFit>,
    /// The car's tire on its road, for the past-peak truth.
    tire: Option<MagicFormula>,
    pub scores: WheelScores,
}

impl WheelScorer {
    /// `dt`: the truth's step \[s]; `first`: the truth at the start.
    pub fn new(wheel: Wheel, warmup: f64, dt: f64, first: TireState, baseline: Option<PacejkaFit>) -> Self {
        WheelScorer {
            wheel,
            warmup,
            history: TruthHistory::new(dt, first),
            baseline,
            tire: None,
            scores: WheelScores::default(),
        }
    }

    /// Also counts the estimates whose truth ran past the force peak of
    /// `tire` (the car's Magic Formula for this wheel, road friction included).
    pub fn with_tire(mut self, tire: MagicFormula) -> Self {
        self.tire = Some(tire);
        self
    }

    /// The truth at the end of a step (before that step's passages).
    pub fn truth(&mut self, state: &TireState) {
        self.history.push(*state);
    }

    /// A passage the extractor closed.
    pub fn passage(&mut self, f: &Features) {
        self.scores.passages += 1;
        if !f.quality.is_ok() {
            self.scores.flagged_passages += 1;
        }
    }

    /// A new estimate, scored against the truth at its instant; returns that
    /// truth (None before the truth window).
    pub fn estimate(&mut self, e: &Estimate) -> Option<TireState> {
        self.scores.estimates += 1;
        let truth = self.history.at(e.t);
        if e.t >= self.warmup
            && let Some(truth) = &truth
        {
            // Each quantity at the passages that bring it news.
            let valid = e.validity.valid();
            for q in Quantity::ALL.into_iter().filter(|&q| e.fresh[q as usize]) {
                self.scores.passage[q as usize].push(q.of_state(truth), q.of_estimate(e));
                if valid {
                    self.scores.passage_valid[q as usize].push(q.of_state(truth), q.of_estimate(e));
                }
            }
            let g = &mut self.scores.grip;
            g.utilization.push(truth_utilization(truth), e.grip);
            g.scored += 1;
            g.valid += u64::from(valid);
            if let Some(tire) = &self.tire
                && past_lateral_peak(tire, self.wheel, truth)
            {
                g.past_peak += 1;
                g.past_peak_flagged += u64::from(e.validity.region == SlipRegion::Peak);
                g.past_peak_not_valid += u64::from(!valid);
            }
            if let Some(b) = &self.baseline
                && e.fresh[Quantity::Fy as usize]
            {
                self.scores.baseline_fy_passage.push(truth.fy, baseline_fy(b, self.wheel, truth));
            }
        }
        truth
    }

    /// The end of a step at time `t`: the held estimate and the now-cast at
    /// `t` against the truth there, and the baseline.
    pub fn step(&mut self, t: f64, truth: &TireState, held: Option<&Estimate>, now: Option<Estimate>) {
        if t < self.warmup {
            return;
        }
        if let (Some(e), Some(now)) = (held, now) {
            for q in Quantity::ALL {
                self.scores.held[q as usize].push(q.of_state(truth), q.of_estimate(e));
                self.scores.nowcast[q as usize].push(q.of_state(truth), q.of_estimate(&now));
            }
        }
        if let Some(b) = &self.baseline {
            self.scores.baseline_fy.push(truth.fy, baseline_fy(b, self.wheel, truth));
        }
    }

    /// The baseline's Fy for `truth` (NaN without a baseline): for traces.
    pub fn baseline_fy(&self, truth: &TireState) -> f64 {
        self.baseline.as_ref().map_or(f64::NAN, |b| baseline_fy(b, self.wheel, truth))
    }
}

/// One wheel's intelligent tire and its scorer, advanced together: the loop
/// body of every master that has the truth (the in-loop run, `replay`).
pub struct ScoredWheel {
    pub node: TireNode,
    pub scorer: WheelScorer,
}

impl ScoredWheel {
    /// The truth at the end of the step, then the node's advance over
    /// (before.t, after.t].
    pub fn advance(&mut self, before: &TireState, after: &TireState, temperature_c: f64) {
        self.scorer.truth(after);
        self.node.advance(before, after, temperature_c);
    }

    /// [`Self::advance`] with the node's sensing done elsewhere
    /// ([`TireNode::take_sensor`]): `features` are the passages its sensor
    /// closed over the interval that ends at `after`.
    pub fn consume(&mut self, after: &TireState, features: &[Features]) {
        self.scorer.truth(after);
        self.node.consume(features);
    }

    /// Scores the passages of the last advance: each estimate against the
    /// truth at its instant, then the held estimate and the now-cast against
    /// `after` (the truth at the step's end). `seen` gets every passage, with
    /// its estimate and the truth at the estimate's instant when it has one.
    pub fn score(
        &mut self,
        after: &TireState,
        mut seen: impl FnMut(&Features, Option<(&Estimate, Option<&TireState>)>),
    ) {
        for p in self.node.passages() {
            self.scorer.passage(&p.features);
            match &p.estimate {
                Some(e) => {
                    let truth = self.scorer.estimate(e);
                    seen(&p.features, Some((e, truth.as_ref())));
                }
                None => seen(&p.features, None),
            }
        }
        self.scorer.step(after.t, after, self.node.held(), self.node.nowcast_at(after.t));
    }
}

/// The friction utilization the car knows of a tire: each force over the
/// friction the tire has in its direction at this load on this road (the
/// Magic Formula's µx = Dx/Fz and µy = Dy/Fz, road friction included),
/// combined on the friction ellipse: √((Fx/µx)² + (Fy/µy)²) / Fz. NaN
/// without a load or the friction coefficients.
pub fn truth_utilization(s: &TireState) -> f64 {
    if !(s.fz > 0.0 && s.mu_x > 0.0 && s.mu_y > 0.0) {
        return f64::NAN;
    }
    (s.fx / s.mu_x).hypot(s.fy / s.mu_y) / s.fz
}

/// Slip-angle step [rad] of the past-peak test (0.1°).
const PEAK_TEST_STEP: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// Whether a tire runs past its lateral force peak: its |Fy| falls as |α|
/// grows, at the truth's load, slip ratio, camber, speed and pressure
/// (`tire`: the car's Magic Formula for `wheel`, road friction included).
pub fn past_lateral_peak(tire: &MagicFormula, wheel: Wheel, s: &TireState) -> bool {
    if s.fz.is_nan() || s.fz <= 0.0 || s.alpha.abs() < 10.0 * PEAK_TEST_STEP {
        return false;
    }
    let mirrored = !wheel.is_left();
    let fy = |alpha: f64| {
        let input = SlipInput {
            fz: s.fz,
            kappa: s.kappa,
            alpha,
            gamma: s.gamma,
            vx: s.vx,
            pressure: s.pressure,
            omega: s.omega,
        };
        tire.eval(&input, mirrored).fy.abs()
    };
    fy(s.alpha + PEAK_TEST_STEP * s.alpha.signum()) < fy(s.alpha)
}

/// The baseline was fitted on the rig tire (unmirrored); a right-side tire
/// is its mirror image: Fy_R(α) = −Fy(−α).
pub fn baseline_fy(b: &PacejkaFit, wheel: Wheel, truth: &TireState) -> f64 {
    if wheel.is_left() { b.eval(truth.alpha, truth.fz) } else { -b.eval(-truth.alpha, truth.fz) }
}

/// The recent truth of one wheel at every step. An estimate is dated at the
/// instant its features describe, up to a revolution and a station gap
/// before the passage that completes it; it is scored against the truth
/// there. Bounded: the signals are streamed, only this window is kept.
struct TruthHistory {
    states: std::collections::VecDeque<TireState>,
    capacity: usize,
}

impl TruthHistory {
    /// Seconds of truth kept (a revolution at 5 km/h is 1.1 s).
    const SPAN_S: f64 = 2.0;

    fn new(dt: f64, first: TireState) -> Self {
        let capacity = (Self::SPAN_S / dt).ceil() as usize + 1;
        let mut states = std::collections::VecDeque::with_capacity(capacity);
        states.push_back(first);
        TruthHistory { states, capacity }
    }

    fn push(&mut self, s: TireState) {
        if self.states.len() == self.capacity {
            self.states.pop_front();
        }
        self.states.push_back(s);
    }

    /// The truth at `t`, linear between steps; None before the window.
    fn at(&self, t: f64) -> Option<TireState> {
        let i = self.states.partition_point(|s| s.t < t);
        if i == 0 {
            return (self.states.front()?.t == t).then(|| self.states[0]);
        }
        let b = self.states.get(i).unwrap_or(&self.states[i - 1]);
        Some(TireState::lerp(&self.states[i - 1], b, t))
    }
}
