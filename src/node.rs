//! The intelligent-tire node of one wheel: strain sensor and DAQ → feature
//! extractor → estimator → held estimate and now-cast.
//!
//! One home for the intelligent tire: the in-loop master ([`crate::cosim`]),
//! `itire replay` and the FMU all advance this type over a tire-state
//! interval (a co-simulation node's advance); none of them chains sensor and
//! estimator itself. The node sees the tire state only through its feature
//! source ([`Protocol`]): the sensor chain's strain model, or under the seed's
//! validation protocol the rig's feature trends; the estimator sees features
//! only.

use crate::error::InputError;
use crate::estimator::cascade::WheelEstimator;
use crate::estimator::nowcast::Nowcast;
use crate::sensor::{IntelligentTire, Role, SensorConfig, TireGeometry};
use crate::trends::{FeatureTrends, TrendSensor};
use crate::types::{Estimate, Features, Quality, TireState, Wheel};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Where a node's features come from (`--protocol`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    /// The realistic chain: strain synthesis, DAQ (noise, drift, ADC),
    /// feature extraction per gauge-station passage.
    #[default]
    Realistic,
    /// The seed's validation route (its §2, Figure 5's orange path): the
    /// truth through the rig's fitted feature trends, one noise-free set of
    /// features per revolution at the patch-centre instant.
    Seed,
}

impl Protocol {
    pub fn is_realistic(&self) -> bool {
        *self == Protocol::Realistic
    }
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Realistic => "realistic",
            Protocol::Seed => "seed",
        }
    }
}

/// A node's feature source: the sensor chain or the rig's trends.
#[derive(Clone)]
enum FeatureSource {
    Chain(Box<IntelligentTire>),
    Trends(TrendSensor),
}

/// A node's sensing half (its feature source), taken out of the node
/// ([`TireNode::take_sensor`]) so that a master can run it on another thread
/// and hand its features to [`TireNode::consume`].
#[derive(Clone)]
pub struct Sensor(FeatureSource);

impl Sensor {
    /// Senses over (before.t, after.t], appending every passage that closed to `out`.
    pub fn advance(
        &mut self,
        before: &TireState,
        after: &TireState,
        temperature_c: f64,
        out: &mut Vec<Features>,
    ) {
        match &mut self.0 {
            FeatureSource::Chain(tire) => tire.advance(before, after, temperature_c, out),
            FeatureSource::Trends(trends) => trends.advance(before, after, out),
        }
    }
}

/// One closed passage and the estimate it released (if any).
#[derive(Debug, Clone, Copy)]
pub struct Passage {
    pub features: Features,
    pub estimate: Option<Estimate>,
}

/// Wall time \[s] spent in the node's two halves (with [`TireNode::time_phases`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NodeTimes {
    pub sensor: f64,
    pub estimator: f64,
}

/// Clone: a copy continues exactly as the original would (the FMU's saved states).
#[derive(Clone)]
pub struct TireNode {
    wheel: Wheel,
    /// None while taken out ([`Self::take_sensor`]).
    source: Option<Sensor>,
    estimator: Option<WheelEstimator>,
    nowcast: Nowcast,
    /// The passages of the last advance.
    passages: Vec<Passage>,
    features_buf: Vec<Features>,
    passages_closed: u64,
    estimates_released: u64,
    last_features: Option<Features>,
    times: Option<NodeTimes>,
}

impl TireNode {
    /// The node of `wheel`: its sensor unit drawn from `sensor` (unit label
    /// = the wheel's name, mirrored on the right side, streams from `seed`),
    /// and its estimator, if any.
    pub fn new(
        sensor: &SensorConfig,
        geometry: TireGeometry,
        wheel: Wheel,
        seed: u64,
        estimator: Option<WheelEstimator>,
    ) -> Result<Self, InputError> {
        let tire = IntelligentTire::try_new(sensor, geometry, wheel.name(), !wheel.is_left(), seed)?;
        Ok(Self::with_source(wheel, FeatureSource::Chain(Box::new(tire)), estimator))
    }

    /// The node of `wheel` under `protocol`: the one place that picks the
    /// feature source (the sensor chain, or the rig's `trends` for the seed
    /// protocol) for the master, replay and the FMU.
    pub fn for_protocol(
        protocol: Protocol,
        sensor: &SensorConfig,
        geometry: TireGeometry,
        trends: Option<&Arc<FeatureTrends>>,
        wheel: Wheel,
        seed: u64,
        estimator: Option<WheelEstimator>,
    ) -> crate::Result<Self> {
        match (protocol, trends) {
            (Protocol::Realistic, _) => Ok(Self::new(sensor, geometry, wheel, seed, estimator)?),
            (Protocol::Seed, Some(trends)) => {
                Ok(Self::from_trends(sensor, Arc::clone(trends), wheel, estimator))
            }
            (Protocol::Seed, None) => Err(crate::Error::usage(
                "the seed protocol needs the rig's trends (scenario::CarSetup::with_protocol)",
            )),
        }
    }

    /// The node of `wheel` under the seed's validation protocol: features
    /// from the rig's `trends` (of the calibration tire's sensor unit, so
    /// the estimator reads them without a car unit's span-check correction),
    /// once per revolution when the station that holds the circumferential
    /// gauge (else the first station) of `sensor`'s layout crosses the
    /// patch centre.
    pub fn from_trends(
        sensor: &SensorConfig,
        trends: Arc<FeatureTrends>,
        wheel: Wheel,
        estimator: Option<WheelEstimator>,
    ) -> Self {
        let stations = sensor.layout.stations();
        let angle = stations
            .iter()
            .find(|(_, gauges)| gauges.iter().any(|&g| sensor.layout.gauges[g].role == Role::X))
            .or(stations.first())
            .map_or(0.0, |(a, _)| *a);
        let source =
            TrendSensor::new(trends, wheel, sensor.strain.patch_phase_deg.to_radians(), angle.to_radians());
        let estimator = estimator.map(|e| {
            e.with_unit_correction(crate::estimator::cascade::UnitCorrection::identity(wheel.name()))
        });
        Self::with_source(wheel, FeatureSource::Trends(source), estimator)
    }

    fn with_source(wheel: Wheel, source: FeatureSource, estimator: Option<WheelEstimator>) -> Self {
        TireNode {
            wheel,
            source: Some(Sensor(source)),
            estimator,
            nowcast: Nowcast::new(),
            passages: Vec::with_capacity(8),
            features_buf: Vec::with_capacity(8),
            passages_closed: 0,
            estimates_released: 0,
            last_features: None,
            times: None,
        }
    }

    /// Accumulate the wall time of the sensor and estimator halves
    /// ([`Self::take_times`]); a clock read per half and step.
    pub fn time_phases(&mut self, on: bool) {
        self.times = on.then(NodeTimes::default);
    }

    /// The time accumulated since the last call (zero when not timing).
    pub fn take_times(&mut self) -> NodeTimes {
        self.times.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Advances over (before.t, after.t]: the sensor samples the tire state
    /// interpolated linearly across the interval, every passage that closes
    /// goes through the estimator, each new estimate updates the held
    /// estimate and the now-cast. Returns the passages of this interval.
    ///
    /// Panics while the sensor is taken out ([`Self::take_sensor`]).
    pub fn advance(&mut self, before: &TireState, after: &TireState, temperature_c: f64) -> &[Passage] {
        let mut features = std::mem::take(&mut self.features_buf);
        features.clear();
        let start = self.times.is_some().then(std::time::Instant::now);
        let sensor = self.source.as_mut().expect("the node's sensor is taken out (TireNode::take_sensor)");
        sensor.advance(before, after, temperature_c, &mut features);
        let sensed = start.map(|s| (s, std::time::Instant::now()));
        self.consume(&features);
        if let (Some(times), Some((start, sensed))) = (self.times.as_mut(), sensed) {
            times.sensor += (sensed - start).as_secs_f64();
            times.estimator += sensed.elapsed().as_secs_f64();
        }
        self.features_buf = features;
        &self.passages
    }

    /// The estimating half of [`Self::advance`]: the passages its sensor
    /// closed over the interval go through the estimator, each new estimate
    /// updates the held estimate and the now-cast. Returns the passages.
    pub fn consume(&mut self, features: &[Features]) -> &[Passage] {
        self.passages.clear();
        for f in features {
            let estimate = self.estimator.as_mut().and_then(|est| est.consume(f));
            if let Some(e) = &estimate {
                self.nowcast.push(e);
                self.estimates_released += 1;
            }
            self.passages.push(Passage { features: *f, estimate });
        }
        self.passages_closed += features.len() as u64;
        if let Some(f) = features.last() {
            self.last_features = Some(*f);
        }
        &self.passages
    }

    /// Takes the sensing half out of the node (to run it elsewhere and hand
    /// its features to [`Self::consume`]); [`Self::restore_sensor`] puts it back.
    /// None if it is out already.
    pub fn take_sensor(&mut self) -> Option<Sensor> {
        self.source.take()
    }
    pub fn restore_sensor(&mut self, sensor: Sensor) {
        self.source = Some(sensor);
    }

    /// The passages of the last [`Self::advance`].
    pub fn passages(&self) -> &[Passage] {
        &self.passages
    }
    pub fn wheel(&self) -> Wheel {
        self.wheel
    }
    pub fn has_estimator(&self) -> bool {
        self.estimator.is_some()
    }
    /// The newest estimate (what a zero-order hold reads).
    pub fn held(&self) -> Option<&Estimate> {
        self.nowcast.held()
    }
    /// The now-cast at `t` ([`Nowcast::at`]).
    pub fn nowcast_at(&self, t: f64) -> Option<Estimate> {
        self.nowcast.at(t)
    }
    /// Estimates released so far.
    pub fn estimates_released(&self) -> u64 {
        self.estimates_released
    }
    /// Passages closed so far.
    pub fn passages_closed(&self) -> u64 {
        self.passages_closed
    }
    /// The features of the last passage, and its quality flags.
    pub fn last_features(&self) -> Option<&Features> {
        self.last_features.as_ref()
    }
    pub fn last_quality(&self) -> Quality {
        self.last_features.map_or_else(Quality::default, |f| f.quality)
    }
    /// The sensor unit (read-only: plots, tests, the raw signal tap); none
    /// under the seed protocol (or while the sensor is taken out).
    pub fn tire(&self) -> Option<&IntelligentTire> {
        match &self.source {
            Some(Sensor(FeatureSource::Chain(tire))) => Some(tire),
            _ => None,
        }
    }
    /// Taps the raw sampled gauge signals ([`IntelligentTire::set_signal_tap`];
    /// the seed protocol has none).
    pub fn set_signal_tap(&mut self, on: bool) {
        if let Some(Sensor(FeatureSource::Chain(tire))) = &mut self.source {
            tire.set_signal_tap(on);
        }
    }
    pub fn take_signals(&mut self) -> Vec<(f64, Vec<f64>)> {
        match &mut self.source {
            Some(Sensor(FeatureSource::Chain(tire))) => tire.take_signals(),
            _ => Vec::new(),
        }
    }
}
