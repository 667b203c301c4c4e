//! Cone courses (ISO 3888-1, ISO 3888-2, single lane change): lanes, cones,
//! the driver's reference path, and the cone-strike check.
//!
//! World frame: x along the course from the start of the lead-in, y to the
//! left. Lane widths follow from the vehicle width W as the standards say.

use serde::Serialize;

use super::gate::Gate;
use super::smooth::{Spline, smooth_path};
use super::spec::{CourseFile, Kind, OffsetConvention, PathKind, PathShape, Side};
use crate::types::Wheel;

/// A cone; the lane limit is tangent to its base circle.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Cone {
    pub x: f64,
    pub y: f64,
    pub radius: f64,
    /// Index into `Course::gates`.
    pub gate: usize,
    pub left: bool,
}

/// One smooth lateral step of the reference path.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Transition {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
    pub shape: PathShape,
}

impl Transition {
    /// Normalised step S(σ) and its first two derivatives in σ.
    fn step(&self, s: f64) -> (f64, f64, f64) {
        match self.shape {
            PathShape::Quintic => (
                s * s * s * (10.0 - 15.0 * s + 6.0 * s * s),
                30.0 * s * s * (1.0 - s) * (1.0 - s),
                60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
            ),
            PathShape::Cosine => {
                let p = std::f64::consts::PI;
                (0.5 * (1.0 - (p * s).cos()), 0.5 * p * (p * s).sin(), 0.5 * p * p * (p * s).cos())
            }
        }
    }
}

/// The driver's reference path y(x): constant pieces joined by transitions,
/// or a spline (the smooth path) when there is one.
#[derive(Debug, Clone, Serialize)]
pub struct RefPath {
    pub y_start: f64,
    pub transitions: Vec<Transition>,
    #[serde(skip)]
    pub spline: Option<Spline>,
}

impl RefPath {
    pub fn straight(y: f64) -> Self {
        RefPath { y_start: y, transitions: Vec::new(), spline: None }
    }

    /// (y, dy/dx, d²y/dx²) at `x`.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        if let Some(s) = &self.spline {
            return s.eval(x);
        }
        let mut y = self.y_start;
        for tr in &self.transitions {
            if x <= tr.x0 {
                break;
            }
            if x >= tr.x1 {
                y = tr.y1;
                continue;
            }
            let len = tr.x1 - tr.x0;
            let dy = tr.y1 - tr.y0;
            let (s0, s1, s2) = tr.step((x - tr.x0) / len);
            return (tr.y0 + dy * s0, dy * s1 / len, dy * s2 / (len * len));
        }
        (y, 0.0, 0.0)
    }

    pub fn y(&self, x: f64) -> f64 {
        self.eval(x).0
    }

    /// Signed curvature (left turn positive).
    pub fn curvature(&self, x: f64) -> f64 {
        let (_, d1, d2) = self.eval(x);
        d2 / (1.0 + d1 * d1).powf(1.5)
    }

    /// The path point closest to (px, py): (x on the path, signed distance,
    /// positive when the path lies to the left of the point).
    pub fn closest(&self, px: f64, py: f64) -> (f64, f64) {
        // Newton on d/dx |p − (x, y(x))|² = 0, starting at x = px (slopes are small).
        let mut x = px;
        for _ in 0..4 {
            let (y, d1, d2) = self.eval(x);
            let g = (x - px) + (y - py) * d1;
            let h = 1.0 + d1 * d1 + (y - py) * d2;
            if h.abs() < 1e-9 {
                break;
            }
            let step = (g / h).clamp(-5.0, 5.0);
            x -= step;
            if step.abs() < 1e-10 {
                break;
            }
        }
        let (y, d1, _) = self.eval(x);
        let n = (1.0 + d1 * d1).sqrt();
        // Left normal of the unit tangent (1, d1)/n is (−d1, 1)/n.
        let e = (-(x - px) * d1 + (y - py)) / n;
        (x, e)
    }
}

/// Lane geometry, cones and reference path of one course.
#[derive(Debug, Clone, Serialize)]
pub struct Course {
    pub kind: Kind,
    pub gates: Vec<Gate>,
    pub cones: Vec<Cone>,
    pub path: RefPath,
    /// The car is done when its CG passes this x.
    pub x_end: f64,
    /// Vehicle width W the lanes were sized for.
    pub vehicle_width: f64,
    /// How the lateral offset was applied (written into every verdict).
    pub offset_convention: String,
    /// Lateral offset of the shifted lane's centre from lane 1's centre.
    pub centre_shift: f64,
    /// LC: the transition length used (from the file or the target a_y).
    pub transition_length: Option<f64>,
    /// How the reference path was built.
    pub path_kind: String,
}

/// Standard lane width (k·W + 0.25 m) scaled by the file's width factor.
fn lane(k: f64, w: f64, factor: f64) -> f64 {
    (k * w + 0.25) * factor
}

/// Peak |S''| of a unit transition (peak curvature × L² / Y).
fn peak_factor(shape: PathShape) -> f64 {
    match shape {
        PathShape::Quintic => 10.0 / 3f64.sqrt(),
        PathShape::Cosine => std::f64::consts::PI.powi(2) / 2.0,
    }
}

impl Course {
    /// Builds the course for a car of overall width `width` whose outer
    /// contact-patch edges sit `half_span` either side of its centre line and
    /// whose axles are at most `reach` from the CG, driven at `speed` m/s
    /// (the LC target-a_y rule needs it).
    pub fn build(kind: Kind, c: &CourseFile, width: f64, half_span: f64, reach: f64, speed: f64) -> Course {
        let f = c.width_factor;
        let g0 = c.lead_in_m;
        // (name, x_start, x_end, centre, width) before mirroring.
        let mut lanes: Vec<(&str, f64, f64, f64, f64)> = Vec::new();
        let convention;
        let centre_shift;
        let mut transition_length = None;
        match kind {
            Kind::Iso3888_1 => {
                let (w1, w3, w5) = (lane(1.1, width, f), lane(1.2, width, f), lane(1.3, width, f));
                let off = c.offset_m.unwrap_or(3.5);
                let conv = c.offset_convention.unwrap_or(OffsetConvention::RightBoundaries);
                let c3 = match conv {
                    OffsetConvention::RightBoundaries => -w1 / 2.0 + off + w3 / 2.0,
                    OffsetConvention::CentreLines => off,
                    OffsetConvention::Chrono => off + w3 / 2.0,
                };
                // Section 5's right boundary is aligned with section 1's.
                let c5 = -w1 / 2.0 + w5 / 2.0;
                let l5 = c.exit_gate_m.unwrap_or(30.0);
                lanes.push(("section 1", g0, g0 + 15.0, 0.0, w1));
                lanes.push(("section 3", g0 + 45.0, g0 + 70.0, c3, w3));
                lanes.push(("section 5", g0 + 95.0, g0 + 95.0 + l5, c5, w5));
                convention = format!("{} {off} m", conv.as_str());
                centre_shift = c3;
            }
            Kind::Iso3888_2 => {
                let w1 = lane(1.1, width, f);
                let w3 = (width + 1.0) * f;
                let w5 = (1.3 * width + 0.25).max(3.0) * f;
                // Lane 3's near edge 1 m beyond lane 1's far edge; lane 5's right
                // edge on lane 1's.
                let c3 = w1 / 2.0 + 1.0 + w3 / 2.0;
                let c5 = -w1 / 2.0 + w5 / 2.0;
                lanes.push(("section 1", g0, g0 + 12.0, 0.0, w1));
                lanes.push(("section 3", g0 + 25.5, g0 + 36.5, c3, w3));
                lanes.push(("section 5", g0 + 49.0, g0 + 61.0, c5, w5));
                convention = "n/a: lane 3 near edge 1.0 m beyond lane 1 far edge".to_string();
                centre_shift = c3;
            }
            Kind::LaneChange | Kind::SineWithDwell | Kind::Braking => {
                let w1 = lane(c.entry_width_k.unwrap_or(1.1), width, f);
                let w2 = lane(c.exit_width_k.unwrap_or(1.2), width, f);
                let off = c.offset_m.unwrap_or(3.5);
                let l_entry = c.entry_gate_m.unwrap_or(15.0);
                let l_exit = c.exit_gate_m.unwrap_or(25.0);
                let l = match (c.transition_length_m, c.target_ay_g) {
                    (Some(l), _) => l,
                    // Peak a_y of the lane-centre path = k·Y·v²/L².
                    (None, Some(g)) => {
                        (speed * (peak_factor(c.path_shape) * off / (g * 9.80665)).sqrt()).max(5.0)
                    }
                    (None, None) => 40.0,
                };
                lanes.push(("entry lane", g0, g0 + l_entry, 0.0, w1));
                lanes.push(("exit lane", g0 + l_entry + l, g0 + l_entry + l + l_exit, off, w2));
                convention = format!("centre-lines {off} m");
                centre_shift = off;
                transition_length = Some(l);
            }
        }
        let m = if c.direction == Side::Right { -1.0 } else { 1.0 };
        let gates: Vec<Gate> = lanes
            .iter()
            .map(|&(name, x0, x1, yc, w)| {
                let (a, b) = (m * (yc + w / 2.0), m * (yc - w / 2.0));
                Gate { name: name.to_string(), x_start: x0, x_end: x1, y_left: a.max(b), y_right: a.min(b) }
            })
            .collect();

        let mut cones = Vec::new();
        for (i, g) in gates.iter().enumerate() {
            let n = ((g.x_end - g.x_start) / c.cone_spacing_m).ceil().max(1.0) as usize;
            for k in 0..=n {
                let x = g.x_start + (g.x_end - g.x_start) * k as f64 / n as f64;
                let r = c.cone_radius_m;
                cones.push(Cone { x, y: g.y_left + r, radius: r, gate: i, left: true });
                cones.push(Cone { x, y: g.y_right - r, radius: r, gate: i, left: false });
            }
        }

        // Path level in each lane: shifted by a share of the lane's free width
        // toward the neighbouring lanes, so the lane changes get shorter.
        let levels: Vec<f64> = (0..gates.len())
            .map(|i| {
                let g = &gates[i];
                let slack = (g.width() / 2.0 - half_span).max(0.0) * c.slack_use;
                let mut dir = 0.0;
                for j in [i.wrapping_sub(1), i + 1] {
                    if let Some(n) = gates.get(j) {
                        dir += (n.centre() - g.centre()).signum();
                    }
                }
                g.centre() + dir.signum() * slack
            })
            .collect();
        let mut transitions = Vec::new();
        for i in 0..gates.len().saturating_sub(1) {
            let (a, b) = (&gates[i], &gates[i + 1]);
            // Keep the two transitions touching a gate from overlapping in it.
            let oa = c.transition_overlap_m.min(0.45 * (a.x_end - a.x_start));
            let ob = c.transition_overlap_m.min(0.45 * (b.x_end - b.x_start));
            transitions.push(Transition {
                x0: a.x_end - oa,
                x1: b.x_start + ob,
                y0: levels[i],
                y1: levels[i + 1],
                shape: c.path_shape,
            });
        }
        let mut path = RefPath { y_start: levels.first().copied().unwrap_or(0.0), transitions, spline: None };
        let x_end = gates.last().map(|g| g.x_end).unwrap_or(g0) + c.exit_m;
        let mut path_kind = format!(
            "transitions ({:?}, overlap {} m, slack use {})",
            c.path_shape, c.transition_overlap_m, c.slack_use
        );
        if c.path == PathKind::Smooth {
            let guess = path.clone();
            match smooth_path(&gates, x_end, half_span, reach, c.path_margin_m, |x| guess.y(x)) {
                Some(s) => {
                    path.spline = Some(s);
                    path_kind = format!("smooth (least bending, margin {} m)", c.path_margin_m);
                }
                None => {
                    path_kind = format!(
                        "{path_kind}; smooth path infeasible: lane narrower than wheel span + margin"
                    );
                }
            }
        }
        Course {
            kind,
            gates,
            cones,
            path,
            x_end,
            vehicle_width: width,
            offset_convention: convention,
            centre_shift: m * centre_shift,
            transition_length,
            path_kind,
        }
    }

    /// Lane widths in course order.
    pub fn lane_widths(&self) -> Vec<f64> {
        self.gates.iter().map(Gate::width).collect()
    }

    /// The reference path sampled every `ds` metres (plotting, Rerun).
    pub fn centerline(&self, ds: f64) -> Vec<[f64; 2]> {
        let ds = ds.max(0.01);
        let n = (self.x_end / ds).ceil() as usize;
        (0..=n)
            .map(|i| {
                let x = (i as f64 * ds).min(self.x_end);
                [x, self.path.y(x)]
            })
            .collect()
    }

    /// Peak |a_y| the reference path asks for at `speed` (v²·κ).
    pub fn peak_path_ay(&self, speed: f64) -> f64 {
        let n = (self.x_end / 0.05).ceil() as usize;
        (0..=n).map(|i| self.path.curvature(i as f64 * 0.05).abs()).fold(0.0, f64::max) * speed * speed
    }
}

/// A cone strike.
#[derive(Debug, Clone, Serialize)]
pub struct ConeHit {
    pub gate: String,
    pub cone: usize,
    pub x: f64,
    pub y: f64,
    pub left: bool,
    pub t: f64,
    pub wheel: String,
}

/// Counts cones hit by the tire contact patches, each cone once, and the
/// smallest margin between patch edges and lane limits per gate.
#[derive(Debug, Clone)]
pub struct ConeCheck {
    half_tire: f64,
    prev: Option<[[f64; 2]; 4]>,
    hit: Vec<bool>,
    /// Cone indices sorted by x, and their x (a patch only meets the cones
    /// within a few metres of it).
    by_x: Vec<usize>,
    xs: Vec<f64>,
    pub hits: Vec<ConeHit>,
    /// Per gate: the smallest distance from a patch edge to a lane limit
    /// (negative: outside the lane); +∞ until a patch has been in the gate.
    pub min_margin: Vec<f64>,
}

impl ConeCheck {
    pub fn new(course: &Course, tire_width: f64) -> Self {
        let mut by_x: Vec<usize> = (0..course.cones.len()).collect();
        by_x.sort_by(|&a, &b| course.cones[a].x.total_cmp(&course.cones[b].x).then(a.cmp(&b)));
        let xs = by_x.iter().map(|&i| course.cones[i].x).collect();
        ConeCheck {
            half_tire: 0.5 * tire_width,
            prev: None,
            hit: vec![false; course.cones.len()],
            by_x,
            xs,
            hits: Vec::new(),
            min_margin: vec![f64::INFINITY; course.gates.len()],
        }
    }

    pub fn update(&mut self, course: &Course, t: f64, points: &[[f64; 2]; 4]) {
        let prev = self.prev.unwrap_or(*points);
        for (w, (p1, p0)) in points.iter().zip(prev.iter()).enumerate() {
            if !(p1[0].is_finite() && p1[1].is_finite()) {
                continue;
            }
            for (gi, g) in course.gates.iter().enumerate() {
                if p1[0] >= g.x_start && p1[0] <= g.x_end {
                    let m = (g.y_left - (p1[1] + self.half_tire)).min((p1[1] - self.half_tire) - g.y_right);
                    self.min_margin[gi] = self.min_margin[gi].min(m);
                }
            }
            let first = self.xs.partition_point(|&x| x < p1[0] - CONE_REACH_M);
            let last = self.xs.partition_point(|&x| x <= p1[0] + CONE_REACH_M);
            for &ci in &self.by_x[first..last] {
                let cone = &course.cones[ci];
                if self.hit[ci] {
                    continue;
                }
                // Distance from the cone centre to the patch's path over this step.
                if seg_dist(*p0, *p1, [cone.x, cone.y]) < cone.radius + self.half_tire {
                    self.hit[ci] = true;
                    self.hits.push(ConeHit {
                        gate: course.gates[cone.gate].name.clone(),
                        cone: ci,
                        x: cone.x,
                        y: cone.y,
                        left: cone.left,
                        t,
                        wheel: Wheel::ALL[w].name().to_string(),
                    });
                }
            }
        }
        self.prev = Some(*points);
    }

    pub fn hits_in_gate(&self, course: &Course, gate: usize) -> usize {
        self.hits.iter().filter(|h| course.cones[h.cone].gate == gate).count()
    }
}

/// Cones farther than this along x from a patch are not checked (a patch
/// moves < 0.1 m per step; cones and patches are < 0.5 m across).
const CONE_REACH_M: f64 = 3.0;

fn seg_dist(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (qx, qy) = (a[0] + s * dx - p[0], a[1] + s * dy - p[1]);
    (qx * qx + qy * qy).sqrt()
}
