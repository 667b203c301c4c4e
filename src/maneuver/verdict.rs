//! What a run ends with: cones hit per gate (courses) or the FMVSS 126
//! criteria (sine with dwell). Serialised into the result files, so units
//! are named in the fields.

use serde::Serialize;

use super::course::{ConeCheck, ConeHit, Course};
use super::spec::Kind;
use super::swd::SwdVerdict;

const G: f64 = 9.80665;

#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    pub maneuver: String,
    pub kind: Kind,
    pub speed_kmh: f64,
    pub finished: bool,
    /// Courses: finished with no cone hit. SWD: every applicable S5.2 criterion met.
    pub passed: bool,
    /// The ISO 3888-1 lateral-offset convention used (or why none applies).
    pub offset_convention: String,
    pub course: Option<CourseVerdict>,
    pub swd: Option<SwdVerdict>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub braking: Option<super::braking::BrakingVerdict>,
    pub notes: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct GateVerdict {
    pub name: String,
    pub x_start_m: f64,
    pub x_end_m: f64,
    pub width_m: f64,
    pub centre_m: f64,
    pub cones: usize,
    pub cones_hit: usize,
    /// Smallest distance from a contact-patch edge to a lane limit while in
    /// the gate (negative: outside); None if no patch entered the gate.
    pub min_margin_m: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CourseVerdict {
    pub vehicle_width_m: f64,
    pub lane_widths_m: Vec<f64>,
    pub centre_shift_m: f64,
    pub transition_length_m: Option<f64>,
    pub path: String,
    pub cones_total: usize,
    pub cones_hit: usize,
    pub gates: Vec<GateVerdict>,
    pub hits: Vec<ConeHit>,
    pub timed_out: bool,
    pub entry_speed_kmh: Option<f64>,
    pub exit_speed_kmh: Option<f64>,
    pub max_abs_ay_g: f64,
    pub peak_path_ay_g: f64,
    pub max_abs_steer_sw_deg: f64,
    pub max_cg_path_error_m: f64,
}

pub(crate) struct CourseStats<'a> {
    pub course: &'a Course,
    pub check: &'a ConeCheck,
    pub timed_out: bool,
    pub entry_speed: Option<f64>,
    pub exit_speed: Option<f64>,
    pub max_ay: f64,
    pub max_steer: f64,
    pub max_cg_error: f64,
    pub speed: f64,
}

pub(crate) fn course_verdict(
    name: &str,
    kind: Kind,
    speed_kmh: f64,
    finished: bool,
    notes: &[String],
    s: CourseStats<'_>,
) -> Verdict {
    let c = s.course;
    let gates = c
        .gates
        .iter()
        .enumerate()
        .map(|(i, g)| GateVerdict {
            name: g.name.clone(),
            x_start_m: g.x_start,
            x_end_m: g.x_end,
            width_m: g.width(),
            centre_m: g.centre(),
            cones: c.cones.iter().filter(|k| k.gate == i).count(),
            cones_hit: s.check.hits_in_gate(c, i),
            min_margin_m: s.check.min_margin.get(i).copied().filter(|m| m.is_finite()),
        })
        .collect();
    let hit = s.check.hits.len();
    let mut notes = notes.to_vec();
    if s.timed_out {
        notes.push("time limit reached before the end of the course".to_string());
    }
    Verdict {
        maneuver: name.to_string(),
        kind,
        speed_kmh,
        finished,
        passed: finished && !s.timed_out && hit == 0,
        offset_convention: c.offset_convention.clone(),
        course: Some(CourseVerdict {
            vehicle_width_m: c.vehicle_width,
            lane_widths_m: c.lane_widths(),
            centre_shift_m: c.centre_shift,
            transition_length_m: c.transition_length,
            path: c.path_kind.clone(),
            cones_total: c.cones.len(),
            cones_hit: hit,
            gates,
            hits: s.check.hits.clone(),
            timed_out: s.timed_out,
            entry_speed_kmh: s.entry_speed.map(|v| v * 3.6),
            exit_speed_kmh: s.exit_speed.map(|v| v * 3.6),
            max_abs_ay_g: s.max_ay / G,
            peak_path_ay_g: c.peak_path_ay(s.speed) / G,
            max_abs_steer_sw_deg: s.max_steer.to_degrees(),
            max_cg_path_error_m: s.max_cg_error,
        }),
        swd: None,
        braking: None,
        notes,
    }
}

/// A verdict (as a run summary holds it, in JSON) in one readable line: the
/// FMVSS 126 criteria with their values and limits for a sine with dwell,
/// pass or fail and the offset convention for a course.
pub fn describe(verdict: &serde_json::Value) -> String {
    let num = |x: &serde_json::Value| x.as_f64().map_or("–".to_string(), |f| format!("{f:.2}"));
    let limit = |x: &serde_json::Value| x.as_f64().map_or("–".to_string(), |f| format!("{f}"));
    if let Some(swd) = verdict.get("swd").filter(|x| !x.is_null()) {
        let ext = if swd["extension_of_standard"].as_bool() == Some(true) {
            " (extension of FMVSS 126)"
        } else {
            ""
        };
        let why = swd["error"].as_str().map(|e| format!(": {e}")).unwrap_or_default();
        let displacement = if swd["responsiveness_applies"].as_bool() == Some(false) {
            format!("Y(BOS+1.07) {} m (criterion not applicable)", num(&swd["lateral_displacement_m"]))
        } else {
            format!(
                "Y(BOS+1.07) {} m ≥ {}",
                num(&swd["lateral_displacement_m"]),
                limit(&swd["limit_displacement_m"])
            )
        };
        return format!(
            "SWD {}·A: r(COS+1.0) {} % ≤ {}, r(COS+1.75) {} % ≤ {}, {displacement} → {}{ext}{why}",
            num(&swd["amplitude_over_a"]),
            num(&swd["ratio_1_00_pct"]),
            limit(&swd["limit_1_00_pct"]),
            num(&swd["ratio_1_75_pct"]),
            limit(&swd["limit_1_75_pct"]),
            if swd["passed"].as_bool() == Some(true) { "pass" } else { "fail" }
        );
    }
    let passed = if verdict["passed"].as_bool() == Some(true) { "pass" } else { "fail" };
    format!("{passed} ({})", verdict["offset_convention"].as_str().unwrap_or(""))
}

#[cfg(test)]
mod tests {
    use super::describe;

    #[test]
    fn verdicts_read_as_one_line_of_criteria() {
        let swd = serde_json::json!({
            "passed": true,
            "swd": {
                "amplitude_over_a": 6.5, "ratio_1_00_pct": -0.0616, "ratio_1_75_pct": -0.0617,
                "lateral_displacement_m": 2.3935, "limit_1_00_pct": 35.0, "limit_1_75_pct": 20.0,
                "limit_displacement_m": 1.83, "responsiveness_applies": true, "passed": true,
                "extension_of_standard": true, "error": null
            }
        });
        assert_eq!(
            describe(&swd),
            "SWD 6.50·A: r(COS+1.0) -0.06 % ≤ 35, r(COS+1.75) -0.06 % ≤ 20, Y(BOS+1.07) 2.39 m ≥ 1.83 → pass \
             (extension of FMVSS 126)"
        );
        let failed = serde_json::json!({
            "swd": { "passed": false, "responsiveness_applies": false, "error": "no yaw-rate peak after the reversal" }
        });
        let line = describe(&failed);
        assert!(line.contains("→ fail: no yaw-rate peak") && line.contains("not applicable"), "{line}");
        let course = serde_json::json!({ "passed": true, "offset_convention": "right-boundaries 3.5 m" });
        assert_eq!(describe(&course), "pass (right-boundaries 3.5 m)");
    }
}
