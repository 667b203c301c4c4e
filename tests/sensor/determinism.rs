//! Determinism, unit-to-unit variation, config handling and the throughput figure.

use crate::common;
use common::*;
use itire::sensor::{IntelligentTire, SensorConfig, TireGeometry};

#[test]
fn same_seed_bit_identical_and_units_differ() {
    let cfg = SensorConfig::default();
    let op = Op { alpha_deg: 5.0, kappa: 0.02, ..Default::default() };
    let a = run(&cfg, "L1", &op, 2.0, 42);
    let b = run(&cfg, "L1", &op, 2.0, 42);
    assert!(a.len() > 10);
    assert!(same_bits(&a, &b), "same seed, different features");
    let c = run(&cfg, "L1", &op, 2.0, 43);
    assert!(!same_bits(&a, &c), "a different noise seed changed nothing");

    let units = ["rig", "L1", "R1", "L2", "R2"];
    let tires: Vec<IntelligentTire> =
        units.iter().map(|u| IntelligentTire::new(&cfg, TireGeometry::default(), u, false, 1)).collect();
    for i in 0..units.len() {
        for j in i + 1..units.len() {
            let (mi, mj) = (tires[i].model(), tires[j].model());
            assert_ne!(mi.constants, mj.constants, "{} and {} share strain constants", units[i], units[j]);
            assert_ne!(mi.gauges, mj.gauges, "{} and {} share gauge positions", units[i], units[j]);
            assert_ne!(tires[i].channel_constants(0), tires[j].channel_constants(0));
        }
    }
    // The spreads are as documented.
    for t in &tires {
        let c = &t.model().constants;
        assert!((c.b_e / 160.0 - 1.0).abs() <= 0.03 && (c.edge_width / 0.015 - 1.0).abs() <= 0.10);
        for g in 0..3 {
            let (gain, bias, thermal, _) = t.channel_constants(g);
            assert!((gain - 1.0).abs() <= 0.02 && bias.abs() <= 50.0 && (thermal / 8.0 - 1.0).abs() <= 0.25);
        }
        println!(
            "b_e {:.1} λ_b {:.4} k_f {:.3} ch1 y {:+.4} gain {:.4}",
            c.b_e,
            c.edge_width,
            c.k_f,
            t.model().gauges[0].y,
            t.channel_constants(0).0
        );
    }
    // Rig and car tires give different features for the same operating point.
    let rig = run(&cfg, "rig", &op, 2.0, 42);
    assert!(!same_bits(&a, &rig));
}

#[test]
fn tare_leaves_only_small_residuals() {
    // At rest, unloaded, at the tare temperature, the tared reading is ~0;
    // 10 K warmer it moves by the thermal apparent strain.
    let cfg = SensorConfig::default();
    let mut tire = IntelligentTire::new(&cfg, TireGeometry::default(), "L1", false, 9);
    tire.set_signal_tap(true);
    let rest = |t: f64| itire::TireState { t, pressure: 1.2e5, ..Default::default() };
    let mut out = Vec::new();
    tire.advance(&rest(0.0), &rest(0.5), 25.0, &mut out);
    let sig = tire.take_signals();
    assert_eq!(sig.len(), 10_000);
    let mean0: Vec<f64> =
        (0..3).map(|g| sig.iter().map(|s| s.1[g]).sum::<f64>() / sig.len() as f64).collect();
    tire.advance(&rest(0.5), &rest(1.0), 35.0, &mut out);
    let sig = tire.take_signals();
    for (g, &m0) in mean0.iter().enumerate() {
        let m1 = sig.iter().map(|s| s.1[g]).sum::<f64>() / sig.len() as f64;
        let (_, _, thermal, _) = tire.channel_constants(g);
        println!("gauge {g}: tared rest {m0:+.2} µε, +10 K {m1:+.1} µε (c_T {thermal:.2} µε/K)");
        assert!(m0.abs() < 1.5, "residual after tare {m0}");
        assert!((m1 - 10.0 * thermal).abs() < 2.0);
    }
    assert!(out.is_empty());
}

#[test]
fn config_errors_name_the_field() {
    let e = SensorConfig::from_toml_str("[daq]\nnoise_ue = -1.0\n").unwrap_err();
    assert_eq!(e.field.as_deref(), Some("sensor.daq.noise_ue"));
    let e = SensorConfig::from_toml_str("[daq]\nnoise = 1.0\n").unwrap_err();
    assert!(e.message.contains("noise"), "{e}");
    let e = SensorConfig::from_toml_str("preset = \"fast\"\n").unwrap_err();
    assert_eq!(e.field.as_deref(), Some("sensor.preset"));
    let e =
        SensorConfig::from_toml_str("preset = \"seed-daq\"\n[daq]\nsynth_rate_hz = 1500.0\n").unwrap_err();
    assert_eq!(e.field.as_deref(), Some("sensor.daq.synth_rate_hz"));
    let e = SensorConfig::from_toml_str("[[layout.gauges]]\norientation = \"axial\"\nrole = \"x\"\n")
        .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("sensor.layout.gauges[0].role"));
    assert!(SensorConfig::preset("nope").is_err());
    // An absurd sample rate names itself, not the synthesis rate it defaults.
    let e = SensorConfig::from_toml_str("[daq]\nsample_rate_hz = 1e300\n").unwrap_err();
    assert_eq!(e.field.as_deref(), Some("sensor.daq.sample_rate_hz"), "{e}");
    // Noise or drift of the ADC full scale saturates every sample (the run
    // used to report NaN errors from 0 estimates, exit 0).
    for (toml, field) in [
        ("[daq]\nnoise_ue = 1e300\n", "sensor.daq.noise_ue"),
        ("[daq]\nadc_range_ue = 100.0\nnoise_ue = 100.0\n", "sensor.daq.noise_ue"),
        ("[daq]\ndrift_ue_per_sqrt_s = 2e4\n", "sensor.daq.drift_ue_per_sqrt_s"),
    ] {
        let e = SensorConfig::from_toml_str(toml).unwrap_err();
        assert_eq!(e.field.as_deref(), Some(field), "{toml}: {e}");
        assert!(e.message.contains("ADC full scale"), "{e}");
    }
    SensorConfig::from_toml_str("[daq]\nnoise_ue = 30.0\ndrift_ue_per_sqrt_s = 50.0\n").unwrap();
    let ok = SensorConfig::from_toml_str("preset = \"seed-daq\"\n[faults]\nspike_rate = 1.0\n").unwrap();
    assert_eq!(ok.rates().unwrap().decimation, 20);
    let r =
        IntelligentTire::try_new(&ok, TireGeometry { r_liner: 0.3, ..Default::default() }, "rig", false, 1);
    assert_eq!(r.unwrap_err().field.as_deref(), Some("r_liner"));
}

#[test]
fn throughput() {
    let (sps, pps) = itire::sensor::bench_throughput(30.0);
    println!(
        "sensor throughput: {:.1} M gauge-samples/s per core, {pps:.0} passages/s ({:.0}× real time for a 4-tire car)",
        sps / 1e6,
        sps / (4.0 * 3.0 * 20_000.0)
    );
    assert!(sps > 2e6);
}

/// Errors in a vehicle file's `[sensor]` table name the line the user wrote:
/// wrong types and unknown keys (they gave byte offsets into a re-serialized
/// table and no line), a gauge's field in the second `[[…gauges]]` (it named
/// the first `angle_deg =` of the file) and dotted keys (no line).
#[test]
fn vehicle_file_sensor_errors_name_the_line() {
    let dir = std::env::temp_dir().join(format!("itire-sensor-lines-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("f3.toml");
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/f3.toml")).unwrap();
    let gauges = "[sensor.variation]\nangle_deg = 0.5\n\
                  [[sensor.layout.gauges]]\nangle_deg = 0.0\nrole = \"y1\"\n\
                  [[sensor.layout.gauges]]\nangle_deg = 400.0\n";
    let cases = [
        ("[sensor.daq]\nsample_rate_hz = \"fast\"\n", "sample_rate_hz", "sample_rate_hz"),
        ("[sensor]\nsample_rate_hz = 1000.0\n", "sample_rate_hz", "sample_rate_hz"),
        ("[sensor.daq]\nadc_bits = 99999999999\n", "adc_bits", "adc_bits"),
        (gauges, "sensor.layout.gauges[1].angle_deg", "angle_deg = 400.0"),
        ("[sensor]\ndaq.noise_ue = -1.0\n", "sensor.daq.noise_ue", "daq.noise_ue"),
    ];
    for (table, field, written) in cases {
        let text = format!("{base}\n{table}");
        std::fs::write(&path, &text).unwrap();
        let vehicle: toml::Table = toml::from_str(&text).unwrap();
        let sensor = vehicle["sensor"].as_table().unwrap();
        let e = itire::scenario::sensor_config(&path, sensor, None).unwrap_err();
        let line = text.lines().position(|l| l.starts_with(written)).unwrap() + 1;
        assert_eq!((e.line, e.field.as_deref()), (Some(line), Some(field)), "{table}: {e}");
        assert_eq!(e.file, path);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
