//! Course geometry (ISO 3888-1 / -2, LC), the cone check, and maneuver-file
//! errors.

use std::path::{Path, PathBuf};

use itire::maneuver::spec::Kind;
use itire::maneuver::{CarObservation, ConeCheck, Course, ManeuverRun, ManeuverSpec};

use crate::common::f3;

fn file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maneuvers").join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(file(name)).unwrap()
}

fn course_of(spec: &ManeuverSpec, kmh: f64) -> Course {
    ManeuverRun::new(spec, kmh, &f3(), None).unwrap().course().unwrap().clone()
}

fn with(name: &str, from: &str, to: &str) -> ManeuverSpec {
    let t = text(name);
    assert!(t.contains(from), "{from}");
    ManeuverSpec::parse(&file(name), &t.replace(from, to)).unwrap()
}

#[test]
fn iso3888_1_widths_and_default_offset() {
    let s = ManeuverSpec::load(&file("dlc.toml")).unwrap();
    assert_eq!(s.kind(), Kind::Iso3888_1);
    assert_eq!(s.name(), "dlc");
    assert_eq!(s.default_speed_kmh(), 80.0);
    let c = course_of(&s, 80.0);
    let w = c.lane_widths();
    for (got, want) in w.iter().zip([2.280, 2.464, 2.649]) {
        assert!((got - want).abs() < 6e-4, "{got} vs {want}");
    }
    assert!((c.centre_shift - 3.592).abs() < 5e-4, "{}", c.centre_shift);
    // Right boundaries of sections 1 and 3 are 3.5 m apart; section 5's right
    // boundary is section 1's.
    let g = &c.gates;
    assert!((g[1].y_right - g[0].y_right - 3.5).abs() < 1e-12);
    assert!((g[2].y_right - g[0].y_right).abs() < 1e-12);
    // Section positions from the start of section 1: 0–15, 45–70, 95–125.
    let x0 = g[0].x_start;
    let pos: Vec<(f64, f64)> = g.iter().map(|g| (g.x_start - x0, g.x_end - x0)).collect();
    assert_eq!(pos, vec![(0.0, 15.0), (45.0, 70.0), (95.0, 125.0)]);
    assert!(c.offset_convention.starts_with("right-boundaries"));
}

#[test]
fn iso3888_1_convention_switch() {
    let cl = course_of(&with("dlc.toml", "\"right-boundaries\"", "\"centre-lines\""), 80.0);
    assert!((cl.centre_shift - 3.5).abs() < 1e-12);
    assert!(cl.offset_convention.starts_with("centre-lines"));
    let ch = course_of(&with("dlc.toml", "\"right-boundaries\"", "\"chrono\""), 80.0);
    assert!((ch.centre_shift - 4.732).abs() < 5e-4, "{}", ch.centre_shift);
    // The verdict carries the convention.
    let run =
        ManeuverRun::new(&with("dlc.toml", "\"right-boundaries\"", "\"chrono\""), 80.0, &f3(), None).unwrap();
    assert!(run.verdict().offset_convention.starts_with("chrono"));
    // Mirror image to the right.
    let r = course_of(&with("dlc.toml", "direction = \"left\"", "direction = \"right\""), 80.0);
    assert!((r.centre_shift + 3.592).abs() < 5e-4);
    assert!((r.gates[1].y_left - r.gates[0].y_left + 3.5).abs() < 1e-12);
}

#[test]
fn iso3888_2_geometry() {
    let c = course_of(&ManeuverSpec::load(&file("iso3888-2.toml")).unwrap(), 50.0);
    let w = c.lane_widths();
    for (got, want) in w.iter().zip([2.280, 2.845, 3.000]) {
        assert!((got - want).abs() < 6e-4, "{got} vs {want}");
    }
    assert!((c.centre_shift - 3.562).abs() < 5e-4, "{}", c.centre_shift);
    let g = &c.gates;
    assert!((g[1].y_right - g[0].y_left - 1.0).abs() < 1e-12, "1 m gap");
    assert!((g[2].y_right - g[0].y_right).abs() < 1e-12);
    let x0 = g[0].x_start;
    let pos: Vec<(f64, f64)> = g.iter().map(|g| (g.x_start - x0, g.x_end - x0)).collect();
    assert_eq!(pos, vec![(0.0, 12.0), (25.5, 36.5), (49.0, 61.0)]);
    // Lane 5 for a wide car follows 1.3 W + 0.25 once that exceeds 3 m.
    let mut wide = f3();
    wide.width = 2.2;
    let spec = ManeuverSpec::load(&file("iso3888-2.toml")).unwrap();
    let cw = ManeuverRun::new(&spec, 50.0, &wide, None).unwrap().course().unwrap().lane_widths();
    assert!((cw[2] - (1.3 * 2.2 + 0.25)).abs() < 1e-12);
}

#[test]
fn lc_transition_from_target_ay() {
    let s = ManeuverSpec::load(&file("lc.toml")).unwrap();
    for kmh in [30.0, 80.0] {
        let c = course_of(&s, kmh);
        let v: f64 = kmh / 3.6;
        let l = c.transition_length.unwrap();
        let want = v * (10.0 / 3f64.sqrt() * 3.5 / (0.4 * 9.80665)).sqrt();
        assert!((l - want).abs() < 1e-9, "{l} vs {want}");
        assert!((c.gates[1].x_start - c.gates[0].x_end - l).abs() < 1e-9);
        assert!((c.gates[1].centre() - 3.5).abs() < 1e-12);
    }
    let fixed = with("lc.toml", "target_ay_g = 0.4", "transition_length_m = 40.0");
    assert_eq!(course_of(&fixed, 50.0).transition_length, Some(40.0));
}

#[test]
fn cones_and_path() {
    let c = course_of(&ManeuverSpec::load(&file("dlc.toml")).unwrap(), 80.0);
    // Cones on both limits of every gate, tangent to them, ends included.
    for (i, g) in c.gates.iter().enumerate() {
        let cones: Vec<_> = c.cones.iter().filter(|k| k.gate == i).collect();
        assert!(cones.iter().any(|k| k.x == g.x_start) && cones.iter().any(|k| k.x == g.x_end));
        for k in &cones {
            let limit = if k.left { g.y_left + k.radius } else { g.y_right - k.radius };
            assert!((k.y - limit).abs() < 1e-12);
            assert!((k.radius - 0.15).abs() < 1e-12);
        }
        let left = cones.iter().filter(|k| k.left).count();
        assert_eq!(2 * left, cones.len());
        assert!(left as f64 >= (g.x_end - g.x_start) / 3.0);
    }
    // The reference path is C2-smooth and keeps the wheel span inside every lane.
    let half = f3().half_span();
    let mut prev = c.path.eval(0.0);
    let ds = 0.01;
    for i in 1..(c.x_end / ds) as usize {
        let x = i as f64 * ds;
        let e = c.path.eval(x);
        assert!(
            (e.0 - prev.0).abs() < 0.01 && (e.1 - prev.1).abs() < 1e-3 && (e.2 - prev.2).abs() < 1e-3,
            "x {x}"
        );
        for g in &c.gates {
            if x >= g.x_start && x <= g.x_end {
                assert!(e.0 + half < g.y_left && e.0 - half > g.y_right, "x {x}");
            }
        }
        prev = e;
    }
    // The smooth path also keeps the axles (0.6 L ahead and behind, small
    // angle) inside with its margin, and asks less a_y than the flat-in-gate one.
    assert!(c.path_kind.starts_with("smooth"), "{}", c.path_kind);
    let reach = 0.6 * 2.8;
    for i in 0..(c.x_end / 0.05) as usize {
        let x = i as f64 * 0.05;
        let (y, d1, _) = c.path.eval(x);
        for (xp, yp) in [(x + reach, y + reach * d1), (x, y), (x - reach, y - reach * d1)] {
            for g in &c.gates {
                if xp >= g.x_start && xp <= g.x_end {
                    assert!(yp + half + 0.095 < g.y_left && yp - half - 0.095 > g.y_right, "x {xp}");
                }
            }
        }
    }
    let stepped = course_of(&with("dlc.toml", "path = \"smooth\"", "path = \"transitions\""), 80.0);
    assert!(stepped.path_kind.starts_with("transitions"));
    assert!(c.peak_path_ay(22.22) < stepped.peak_path_ay(22.22));
    let pts = c.centerline(0.5);
    assert_eq!(pts.first().unwrap()[0], 0.0);
    assert!((pts.last().unwrap()[0] - c.x_end).abs() < 1e-12);
}

#[test]
fn cone_check_counts_each_cone_once() {
    let c = course_of(&ManeuverSpec::load(&file("dlc.toml")).unwrap(), 80.0);
    let g = c.gates[0].clone();
    let tire = 0.24;
    // Patches driven along the lane: left patch edge 1 cm inside the limit → no hit.
    let run = |y_left_patch: f64| {
        let mut chk = ConeCheck::new(&c, tire);
        let mut x = g.x_start - 5.0;
        while x < g.x_end + 5.0 {
            let p = [
                [x, y_left_patch],
                [x, y_left_patch - 1.5],
                [x - 2.8, y_left_patch],
                [x - 2.8, y_left_patch - 1.5],
            ];
            chk.update(&c, 0.0, &p);
            x += 0.02;
        }
        chk
    };
    let inside = run(g.y_left - tire / 2.0 - 0.01);
    assert!(inside.hits.is_empty());
    assert!((inside.min_margin[0] - 0.01).abs() < 1e-9);
    // 1 cm over the limit: every left cone of the gate, each once (two patches pass it).
    let over = run(g.y_left - tire / 2.0 + 0.01);
    let left_cones = c.cones.iter().filter(|k| k.gate == 0 && k.left).count();
    assert_eq!(over.hits.len(), left_cones);
    assert_eq!(over.hits_in_gate(&c, 0), left_cones);
    assert!(over.min_margin[0] < 0.0);
    // A jump over a cone within one step is still caught (swept segment).
    let mut chk = ConeCheck::new(&c, tire);
    let k = c.cones[0];
    let far = [[k.x - 1.0, k.y]; 4];
    let past = [[k.x + 1.0, k.y]; 4];
    chk.update(&c, 0.0, &far);
    chk.update(&c, 0.001, &past);
    assert_eq!(chk.hits.len(), 1);
}

#[test]
fn course_run_stops_on_bad_observations() {
    let spec = ManeuverSpec::load(&file("dlc.toml")).unwrap();
    let mut run = ManeuverRun::new(&spec, 50.0, &f3(), None).unwrap();
    let o = CarObservation { vx: f64::NAN, ..Default::default() };
    let cmd = run.step(&o, 1e-3);
    assert!(cmd.steer_sw.is_finite() && run.finished());
    let v = run.verdict();
    assert!(!v.passed && !v.notes.is_empty());
}

#[test]
fn bad_vehicle_and_speed() {
    let spec = ManeuverSpec::load(&file("dlc.toml")).unwrap();
    let mut v = f3();
    v.steering_ratio = 0.0;
    let e = ManeuverRun::new(&spec, 50.0, &v, None).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("steering_ratio"));
    let e = ManeuverRun::new(&spec, -5.0, &f3(), None).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("speed_kmh"));
}

/// A lane no wheel fits in (narrower than the gap between the car's wheels)
/// is refused naming the width field and its line: the car could only
/// straddle it, cones between the wheels go unseen, and it "passed".
#[test]
fn lanes_narrower_than_the_wheel_gap_are_refused() {
    let gap = f3().track_front.min(f3().track_rear) - f3().tire_width;
    let cases = [
        ("dlc.toml", "width_factor = 1.0", "width_factor = 0.2", "course.width_factor"),
        ("dlc.toml", "width_factor = 1.0", "width_factor = 0.5", "course.width_factor"),
        ("iso3888-2.toml", "width_factor = 1.0", "width_factor = 0.4", "course.width_factor"),
        ("lc.toml", "entry_width_k = 1.1", "entry_width_k = 0.5", "course.entry_width_k"),
    ];
    for (name, from, to, field) in cases {
        let spec = with(name, from, to);
        let e = ManeuverRun::new(&spec, 80.0, &f3(), None).unwrap_err();
        let key = to.split(' ').next().unwrap();
        let t = text(name);
        assert_eq!((e.line, e.field.as_deref()), (Some(line_of(&t, key)), Some(field)), "{to}: {e}");
        assert!(e.message.contains(&format!("{gap:.3} m between the car's wheels")), "{to}: {e}");
    }
    // Narrow, but a wheel fits: a valid course that the car fails on cones.
    for to in ["width_factor = 0.6", "width_factor = 0.7"] {
        ManeuverRun::new(&with("dlc.toml", "width_factor = 1.0", to), 80.0, &f3(), None).unwrap();
    }
}

/// Writes `text` into a temporary maneuver file and loads it.
fn load_text(tag: &str, text: &str) -> itire::InputError {
    let dir = std::env::temp_dir().join(format!("itire-maneuver-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.toml"));
    std::fs::write(&path, text).unwrap();
    let e = ManeuverSpec::load(&path).unwrap_err();
    assert_eq!(e.file, path, "{e}");
    let _ = std::fs::remove_file(&path);
    e
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn bad_files_name_file_line_and_field() {
    let base = text("dlc.toml");

    // Unknown field.
    let t = base.replace("cone_radius_m = 0.15", "cone_radius_m = 0.15\ncone_colour = \"orange\"");
    let e = load_text("unknown", &t);
    assert_eq!(e.line, Some(line_of(&t, "cone_colour")), "{e}");
    assert_eq!(e.field.as_deref(), Some("cone_colour"), "{e}");
    assert!(e.message.contains("unknown field"), "{e}");

    // Missing field.
    let t = base.replace("lead_in_m = 60.0", "");
    let e = load_text("missing", &t);
    assert_eq!(e.field.as_deref(), Some("lead_in_m"), "{e}");
    assert!(e.line.is_some(), "{e}");
    assert!(e.message.contains("missing field"), "{e}");

    // Out of range.
    let t = base.replace("slack_use = 0.5", "slack_use = 1.7");
    let e = load_text("range", &t);
    assert_eq!(e.line, Some(line_of(&t, "slack_use")), "{e}");
    assert_eq!(e.field.as_deref(), Some("course.slack_use"), "{e}");
    assert!(e.message.contains("out of range"), "{e}");
    let t = base.replace("speed_kmh = 80.0", "speed_kmh = -3.0");
    let e = load_text("range2", &t);
    assert_eq!((e.line, e.field.as_deref()), (Some(line_of(&t, "speed_kmh")), Some("maneuver.speed_kmh")));
    // Below the entry speeds a run may have: the file's field, not the
    // command line's --speed-kmh, is to blame.
    let t = base.replace("speed_kmh = 80.0", "speed_kmh = 2.0");
    let e = load_text("range3", &t);
    assert_eq!((e.line, e.field.as_deref()), (Some(line_of(&t, "speed_kmh")), Some("maneuver.speed_kmh")));
    assert!(e.message.contains("[5, 250]"), "{e}");

    // Wrong type.
    let t = base.replace("exit_m = 30.0", "exit_m = \"thirty\"");
    let e = load_text("type", &t);
    assert_eq!(e.line, Some(line_of(&t, "exit_m =")), "{e}");
    assert_eq!(e.field.as_deref(), Some("exit_m"), "{e}");

    // Unknown enum value.
    let t = base.replace("\"right-boundaries\"", "\"left-ish\"");
    let e = load_text("variant", &t);
    assert_eq!(e.line, Some(line_of(&t, "offset_convention =")), "{e}");
    assert_eq!(e.field.as_deref(), Some("offset_convention"), "{e}");

    // A field of another kind.
    let t = base.replace("exit_m = 30.0", "exit_m = 30.0\ntarget_ay_g = 0.4");
    let e = load_text("kind", &t);
    assert_eq!((e.line, e.field.as_deref()), (Some(line_of(&t, "target_ay_g")), Some("course.target_ay_g")));

    // SWD without its table; fixed amplitude without a value.
    let swd = text("swd.toml");
    let t = swd.replace("[swd]", "[swd_program]");
    let e = load_text("swd-table", &t);
    assert!(e.line.is_some() && e.message.contains("unknown field"), "{e}");
    let t = swd.replace("amplitude_rule = \"multiple\"", "amplitude_rule = \"fixed\"");
    let e = load_text("swd-fixed", &t);
    assert_eq!(e.field.as_deref(), Some("swd.amplitude_deg"), "{e}");

    // Unreadable file.
    let e = ManeuverSpec::load(Path::new("/nonexistent/dlc.toml")).unwrap_err();
    assert!(e.message.contains("cannot read"));
}

#[test]
fn all_shipped_files_load() {
    for (name, kind, kmh) in [
        ("dlc.toml", Kind::Iso3888_1, 80.0),
        ("lc.toml", Kind::LaneChange, 80.0),
        ("iso3888-2.toml", Kind::Iso3888_2, 50.0),
        ("swd.toml", Kind::SineWithDwell, 80.0),
    ] {
        let s = ManeuverSpec::load(&file(name)).unwrap();
        assert_eq!((s.kind(), s.default_speed_kmh()), (kind, kmh));
    }
}

#[test]
fn spline_interpolates_smoothly() {
    use itire::maneuver::smooth::Spline;
    let h = 0.5;
    let y: Vec<f64> = (0..41).map(|i| (i as f64 * h * 0.3).sin()).collect();
    let s = Spline::new(0.0, h, y);
    for k in 4..150 {
        let x = k as f64 * 0.1 + 0.013;
        let (v, d1, d2) = s.eval(x);
        assert!((v - (0.3 * x).sin()).abs() < 2e-4, "x {x}");
        assert!((d1 - 0.3 * (0.3 * x).cos()).abs() < 2e-3, "x {x}");
        assert!((d2 + 0.09 * (0.3 * x).sin()).abs() < 5e-3, "x {x}");
    }
    // Constant beyond the ends.
    assert_eq!(s.eval(-1.0), (0.0, 0.0, 0.0));
    assert_eq!(s.eval(100.0).1, 0.0);
}

/// The smooth paths' curvature has no steps: a step is a steering step for
/// the driver's feed-forward, which rings the car's lateral mode on its tire
/// relaxation (≈ 5.4 Hz; at 30 km/h it made 70 % of the front Fy variance in
/// the DLC). The least-bending path alone had dκ/dx up to 1.7·max|κ| per
/// metre on the DLC; the curvature-rate term spreads its steps over ~2 m, so
/// no curvature builds up faster than over 1.7 m.
#[test]
fn smooth_paths_have_no_curvature_steps() {
    for (name, kmh) in [("dlc.toml", 30.0), ("dlc.toml", 80.0), ("iso3888-2.toml", 50.0)] {
        let c = course_of(&ManeuverSpec::load(&file(name)).unwrap(), kmh);
        assert!(c.path_kind.starts_with("smooth"), "{}", c.path_kind);
        let (x0, x1) = (c.gates[0].x_start - 10.0, c.gates.last().unwrap().x_end + 10.0);
        let dx = 0.05;
        let (mut worst, mut k_max) = (0.0f64, 0.0f64);
        let mut prev = c.path.curvature(x0);
        let mut x = x0 + dx;
        while x <= x1 {
            let k = c.path.curvature(x);
            worst = worst.max(((k - prev) / dx).abs());
            k_max = k_max.max(k.abs());
            prev = k;
            x += dx;
        }
        eprintln!("{name} at {kmh} km/h: max |κ| {k_max:.4} 1/m, max |dκ/dx| {worst:.4} 1/m²");
        assert!(worst < 0.6 * k_max, "{name} at {kmh} km/h: dκ/dx reaches {worst} 1/m², max |κ| {k_max} 1/m");
    }
}
