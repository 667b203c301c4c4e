//! Sine with dwell: the FMVSS 126 steering program, the slowly increasing
//! steer regression, the zero-phase filter, and the S5.2 verdicts on
//! synthetic traces.

use std::f64::consts::PI;
use std::path::Path;

use itire::maneuver::filter::{Butterworth, phaseless};
use itire::maneuver::spec::SteerDirection;
use itire::maneuver::swd::fmvss_final_amplitude;
use itire::maneuver::{
    CarObservation, ManeuverRun, ManeuverSpec, SisRun, SwdProgram, SwdRecord, SwdSetup, VehicleInfo,
    evaluate_swd,
};

const G: f64 = 9.80665;
const DT: f64 = 1e-3;

/// The SWD's steering reaches 270° at the most.
fn f3() -> VehicleInfo {
    VehicleInfo { max_steer_sw: 300f64.to_radians(), ..crate::common::f3() }
}

fn swd_spec() -> ManeuverSpec {
    ManeuverSpec::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("maneuvers/swd.toml")).unwrap()
}

fn obs(t: f64, steer: f64, ay: f64, v: f64) -> CarObservation {
    CarObservation { t, x: v * t, vx: v, steer_sw: steer, ay, yaw_rate: ay / v, ..Default::default() }
}

#[test]
fn program_time_points() {
    let a = 80f64.to_radians();
    let p = SwdProgram::fmvss(a);
    assert!((p.dwell_start() - 1.0714).abs() < 5e-5);
    assert!((p.dwell_end() - 1.5714).abs() < 5e-5);
    assert!((p.completion() - 1.9286).abs() < 5e-5);
    // Shape: first peak at T/4, dwell at -A, back to zero at COS.
    assert!((p.angle(0.25 / 0.7) - a).abs() < 1e-12);
    assert!(p.angle(0.5 / 0.7).abs() < 1e-9);
    for t in [1.072, 1.2, 1.4, 1.571] {
        assert!((p.angle(t) + a).abs() < 1e-12, "t = {t}");
    }
    assert!(p.angle(1.575) > -a && p.angle(1.575) < -0.99 * a);
    assert_eq!(p.angle(1.93), 0.0);
    assert_eq!(p.angle(-0.1), 0.0);
}

#[test]
fn run_commands_hit_the_time_points_to_1ms() {
    let a = 12f64.to_radians();
    let spec = swd_spec();
    let mut run = ManeuverRun::new(&spec, 80.0, &f3(), Some(a)).unwrap();
    let v = 80.0 / 3.6;
    let mut t = 0.0;
    let mut last = 0.0;
    while !run.finished() {
        last = run.step(&obs(t, last, 0.0, v), DT).steer_sw;
        t += DT;
    }
    let amp = run.swd_program().unwrap().amplitude;
    assert!((amp - 6.5 * a).abs() < 1e-12, "default amplitude is 6.5 A");
    let rec = run.swd_record().unwrap();
    let lead = rec.t_start;
    // The command from step k applies at t_k + dt.
    let times: Vec<f64> = rec.t.iter().map(|t| t + DT - lead).collect();
    let cmd = &rec.steer_cmd;
    let first_dwell = (0..cmd.len()).find(|&i| (cmd[i] + amp).abs() < 1e-9).unwrap();
    let last_dwell = (0..cmd.len()).rev().find(|&i| (cmd[i] + amp).abs() < 1e-9).unwrap();
    let done = (0..cmd.len()).find(|&i| times[i] > 1.0 && cmd[i..].iter().all(|c| *c == 0.0)).unwrap();
    let start = (0..cmd.len()).find(|&i| cmd[i] != 0.0).unwrap();
    assert!(times[start].abs() <= 1e-3 + 1e-9, "start {}", times[start]);
    assert!((times[first_dwell] - 0.75 / 0.7).abs() <= 1e-3 + 1e-9, "dwell start {}", times[first_dwell]);
    assert!((times[last_dwell] - (0.75 / 0.7 + 0.5)).abs() <= 1e-3 + 1e-9, "dwell end {}", times[last_dwell]);
    assert!((times[done] - (1.0 / 0.7 + 0.5)).abs() <= 1e-3 + 1e-9, "completion {}", times[done]);
    // Coasting from the start of steer, throttle before.
    let verdict = run.verdict();
    let s = verdict.swd.unwrap();
    assert!(!s.extension_of_standard);
    // BOS (5°) lies after the nominal start: asin(5/78)/(2π·0.7) = 14.6 ms.
    let bos = s.bos_s.unwrap() - lead;
    let expect = (5.0 / 78.0f64).asin() / (2.0 * PI * 0.7);
    assert!((bos - expect).abs() < 2e-3, "BOS {bos} vs {expect}");
    // COS is where the *filtered* steer is back at zero (S7.11): the 10 Hz
    // smoothing of the corner at the end of the program puts it ~14 ms after
    // the program's own completion.
    let cos = s.cos_s.unwrap() - lead;
    assert!(cos > 1.9286 && cos - 1.9286 < 0.02, "COS {cos}");
}

#[test]
fn swd_needs_a() {
    let e = ManeuverRun::new(&swd_spec(), 80.0, &f3(), None).unwrap_err();
    assert!(e.file.ends_with("swd.toml"));
    assert_eq!(e.field.as_deref(), Some("swd.a_deg"));
}

#[test]
fn fmvss_final_rule() {
    let d = f64::to_radians;
    assert!((fmvss_final_amplitude(d(12.0)) - d(270.0)).abs() < 1e-12);
    assert!((fmvss_final_amplitude(d(45.0)) - d(292.5)).abs() < 1e-12);
    assert!((fmvss_final_amplitude(d(50.0)) - d(300.0)).abs() < 1e-12);
}

/// Drives SisRun with a plant whose a_y is exactly k·steer (plus a trim).
fn sis(direction: f64, a_true_deg: f64, trim_deg: f64) -> (SisRun, f64) {
    let k = 0.3 * G / a_true_deg.to_radians();
    let mut run = SisRun::new(&f3(), 80.0, direction);
    let (_, _, _, v) = run.initial_state();
    assert!((v - 80.0 / 3.6).abs() < 1e-12);
    let trim = trim_deg.to_radians();
    let (mut t, mut steer, mut max_steer) = (0.0, trim, 0f64);
    while !run.finished() && t < 100.0 {
        let ay = k * (steer - trim);
        let o = CarObservation { yaw_rate: ay / v, ..obs(t, steer, ay, v) };
        steer = run.step(&o, DT).steer_sw;
        // The lead-in straight is held by the driver; keep the plant's trim.
        if t < 2.0 {
            steer = trim;
        }
        max_steer = max_steer.max((steer - trim).abs());
        t += DT;
    }
    assert!(run.finished());
    (run, max_steer)
}

#[test]
fn sis_regression_recovers_a() {
    for (dir, a, trim) in [(1.0, 12.0, 0.0), (-1.0, 12.0, 0.0), (1.0, 25.0, 1.5), (-1.0, 7.3, -0.8)] {
        let (run, max_steer) = sis(dir, a, trim);
        let got = run.amplitude().expect("A").to_degrees();
        assert!((got - a).abs() < 0.02, "dir {dir}: A = {got} vs {a}");
        // The ramp went to about 0.5 g, i.e. 5/3 A, and no further.
        assert!((max_steer.to_degrees() / a - 5.0 / 3.0).abs() < 0.1, "{}", max_steer.to_degrees());
    }
}

#[test]
fn sis_without_enough_lateral_acceleration_gives_none() {
    // A car that never reaches 0.3 g before the steering-wheel limit.
    let mut info = f3();
    info.max_steer_sw = 20f64.to_radians();
    let mut run = SisRun::new(&info, 80.0, 1.0);
    let k = 0.2 * G / 20f64.to_radians();
    let (mut t, mut steer) = (0.0, 0.0);
    while !run.finished() && t < 100.0 {
        steer = run.step(&obs(t, steer, k * steer, 22.2), DT).steer_sw;
        t += DT;
    }
    assert!(run.finished());
    assert_eq!(run.amplitude(), None);
}

#[test]
fn zero_phase_butterworth() {
    let fs = 1000.0;
    let n = 4000;
    // DC passes, a sine well below cutoff keeps its phase, one at the
    // cutoff is halved (|H|² of the forward-backward pass), one far above is gone.
    let dc = vec![3.0; n];
    assert!(phaseless(&dc, 6.0, 1.0 / fs).iter().all(|v| (v - 3.0).abs() < 1e-9));
    let sine = |f: f64| (0..n).map(|i| (2.0 * PI * f * i as f64 / fs).sin()).collect::<Vec<f64>>();
    let amp_mid = |x: &[f64]| x[1000..3000].iter().fold(0f64, |m, v| m.max(v.abs()));
    let slow = phaseless(&sine(1.0), 6.0, 1.0 / fs);
    let s1 = sine(1.0);
    let lag = (1000..3000).map(|i| (slow[i] - s1[i]).abs()).fold(0f64, f64::max);
    assert!(lag < 1e-3, "phase/gain error at 1 Hz: {lag}");
    let at_fc = amp_mid(&phaseless(&sine(6.0), 6.0, 1.0 / fs));
    assert!((at_fc - 0.5).abs() < 0.01, "{at_fc}");
    assert!(amp_mid(&phaseless(&sine(30.0), 6.0, 1.0 / fs)) < 1e-4);
    // The causal filter alone does lag.
    let mut causal = sine(1.0);
    Butterworth::lowpass(6, 6.0, fs).filter(&mut causal);
    let lag_causal = (1000..3000).map(|i| (causal[i] - s1[i]).abs()).fold(0f64, f64::max);
    assert!(lag_causal > 0.05);
}

/// A synthetic run: steer program from t = 2 s, yaw rate from `yaw(t_rel, δ_filtered)`.
fn record(a_deg: f64, yaw: impl Fn(f64, &[f64], usize) -> f64, v: f64) -> SwdRecord {
    let p = SwdProgram::fmvss(a_deg.to_radians());
    let n = 8000;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * DT).collect();
    let steer: Vec<f64> = t.iter().map(|t| p.angle(t - 2.0)).collect();
    let r: Vec<f64> = t.iter().enumerate().map(|(i, ti)| yaw(ti - 2.0, &steer, i)).collect();
    let ay: Vec<f64> = r.iter().map(|r| v * r).collect();
    // Position from the yaw rate (flat, no sideslip), for the cross-check.
    let (mut x, mut y, mut psi) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 1..n {
        psi[i] = psi[i - 1] + 0.5 * (r[i] + r[i - 1]) * DT;
        x[i] = x[i - 1] + v * DT * (0.5 * (psi[i] + psi[i - 1])).cos();
        y[i] = y[i - 1] + v * DT * (0.5 * (psi[i] + psi[i - 1])).sin();
    }
    SwdRecord {
        dt: DT,
        t_start: 2.0,
        steer_cmd: steer.clone(),
        steer,
        yaw_rate: r,
        ay,
        x,
        y,
        yaw: psi,
        vx: vec![v; n],
        t,
    }
}

/// First-order yaw response to the steer: stable car.
fn stable(gain: f64, tau: f64) -> impl Fn(f64, &[f64], usize) -> f64 {
    move |_, steer, i| {
        // Discrete first-order lag evaluated from the start each time (small n, fine).
        let a = DT / (tau + DT);
        let mut r = 0.0;
        for s in &steer[..=i] {
            r += a * (gain * s - r);
        }
        r
    }
}

fn setup(a_deg: f64, multiple: f64, kmh: f64) -> SwdSetup {
    SwdSetup {
        direction: SteerDirection::Ccw,
        amplitude: (a_deg * multiple).to_radians(),
        a: Some(a_deg.to_radians()),
        rule: format!("{multiple} x A"),
        speed_kmh: kmh,
        clamped: false,
    }
}

/// A trace whose yaw rate follows the stable car until the dwell ends and
/// then decays to `floor` of its value with time constant `tau`.
fn unstable(floor: f64, tau: f64) -> impl Fn(f64, &[f64], usize) -> f64 {
    let base = stable(0.25, 0.1);
    let t_de = 0.75 / 0.7 + 0.5;
    move |t, steer, i| {
        if t < t_de {
            base(t, steer, i)
        } else {
            let i_de = i - ((t - t_de) / DT).round() as usize;
            let r0 = base(t_de, steer, i_de);
            r0 * (floor + (1.0 - floor) * (-(t - t_de) / tau).exp())
        }
    }
}

#[test]
fn swd_verdict_stable_car_passes() {
    let v = 80.0 / 3.6;
    let rec = record(78.0, stable(0.25, 0.1), v);
    let s = evaluate_swd(&rec, &setup(12.0, 6.5, 80.0));
    assert!(s.error.is_none(), "{:?}", s.error);
    assert!(s.ratio_1_00_pct.unwrap().abs() < 1.0 && s.ratio_1_75_pct.unwrap().abs() < 1.0, "{s:?}");
    assert_eq!((s.pass_1_00, s.pass_1_75), (Some(true), Some(true)));
    // The peak after the reversal is toward the right (negative) and about gain·A.
    let peak = s.yaw_rate_peak_deg_s.unwrap();
    assert!(peak < 0.0 && (peak.abs() - 0.25 * 78.0).abs() < 1.0, "{peak}");
    assert!(s.responsiveness_applies);
    // Displacement: the filtered double integral agrees with the position.
    let d = s.lateral_displacement_m.unwrap();
    let dy = s.lateral_displacement_from_position_m.unwrap();
    assert!((d - dy).abs() < 0.03 * dy.abs(), "{d} vs {dy}");
    assert_eq!(s.pass_responsiveness, Some(d >= 1.83));
    assert_eq!(s.passed, d >= 1.83);
    assert_eq!(s.conformance, "FMVSS 126");
}

#[test]
fn swd_verdict_spinning_car_fails_both() {
    let rec = record(78.0, unstable(0.8, 5.0), 22.2);
    let s = evaluate_swd(&rec, &setup(12.0, 6.5, 80.0));
    assert!(s.error.is_none(), "{:?}", s.error);
    assert!(s.ratio_1_00_pct.unwrap() > 35.0 && s.ratio_1_75_pct.unwrap() > 20.0, "{s:?}");
    assert_eq!((s.pass_1_00, s.pass_1_75), (Some(false), Some(false)));
    assert!(!s.passed);
}

#[test]
fn swd_verdict_fails_only_the_late_criterion() {
    // Decays to 25 %: about 30 % at COS + 1 s (pass), 26 % at COS + 1.75 s (fail).
    let rec = record(78.0, unstable(0.25, 0.5), 22.2);
    let s = evaluate_swd(&rec, &setup(12.0, 6.5, 80.0));
    let (q1, q2) = (s.ratio_1_00_pct.unwrap(), s.ratio_1_75_pct.unwrap());
    assert!(q1 > 25.0 && q1 < 35.0, "{q1}");
    assert!(q2 > 20.0 && q2 < 30.0, "{q2}");
    assert_eq!((s.pass_1_00, s.pass_1_75), (Some(true), Some(false)));
    assert!(!s.passed);
}

#[test]
fn swd_responsiveness_threshold() {
    // a_y = c from the start of steer: displacement ≈ c·1.07²/2 at BOS + 1.07 s.
    for (c, pass) in [(3.0, false), (3.5, true)] {
        let mut rec = record(78.0, stable(0.25, 0.1), 22.2);
        for (i, t) in rec.t.clone().iter().enumerate() {
            rec.ay[i] = if *t >= 2.0 { c } else { 0.0 };
        }
        let s = evaluate_swd(&rec, &setup(12.0, 6.5, 80.0));
        let d = s.lateral_displacement_m.unwrap();
        assert!((d - 0.5 * c * 1.07 * 1.07).abs() < 0.05, "{d}");
        assert_eq!(s.pass_responsiveness, Some(pass));
        // Below 5A the displacement criterion does not apply.
        let s = evaluate_swd(&rec, &setup(12.0, 4.5, 80.0));
        assert!(!s.responsiveness_applies && s.pass_responsiveness.is_none());
    }
}

#[test]
fn swd_clockwise_and_extension_label() {
    // Mirror the stable trace: clockwise first gives the same ratios.
    let mut rec = record(78.0, stable(0.25, 0.1), 50.0 / 3.6);
    for v in
        rec.steer.iter_mut().chain(rec.yaw_rate.iter_mut()).chain(rec.ay.iter_mut()).chain(rec.y.iter_mut())
    {
        *v = -*v;
    }
    for v in rec.yaw.iter_mut() {
        *v = -*v;
    }
    let mut st = setup(12.0, 6.5, 50.0);
    st.direction = SteerDirection::Cw;
    let s = evaluate_swd(&rec, &st);
    assert!(s.error.is_none(), "{:?}", s.error);
    assert!(s.pass_1_00.unwrap() && s.pass_1_75.unwrap());
    assert!(s.yaw_rate_peak_deg_s.unwrap() > 0.0);
    assert!(s.lateral_displacement_m.unwrap() > 0.0);
    assert!(s.extension_of_standard && s.conformance.starts_with("extension of FMVSS 126"));
}

#[test]
fn swd_bad_records_give_errors_not_panics() {
    let mut rec = record(78.0, stable(0.25, 0.1), 22.2);
    rec.t.truncate(3000);
    rec.steer.truncate(3000);
    rec.yaw_rate.truncate(3000);
    rec.ay.truncate(3000);
    let s = evaluate_swd(&rec, &setup(12.0, 6.5, 80.0));
    assert!(!s.passed && s.error.is_some());
    let empty = SwdRecord::default();
    let s = evaluate_swd(&empty, &setup(12.0, 6.5, 80.0));
    assert!(!s.passed && s.error.is_some());
    let mut nan = record(78.0, stable(0.25, 0.1), 22.2);
    nan.yaw_rate[4000] = f64::NAN;
    assert!(evaluate_swd(&nan, &setup(12.0, 6.5, 80.0)).error.is_some());
}
