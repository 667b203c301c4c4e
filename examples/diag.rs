use itire::cosim::{self, RunOptions};
use itire::scenario::{Scenario, default_vehicle_path, maneuver_path};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(String::as_str).unwrap_or("default");
    for (m, v) in [("dlc", 50.0), ("lc", 30.0), ("swd", 80.0)] {
        let mut s = Scenario::load(&default_vehicle_path(), &maneuver_path(m), Some(v), 1, None).unwrap();
        let c = &mut s.sensor;
        if mode.contains("novar") {
            let vv = &mut c.variation;
            vv.gain_rel = 0.0;
            vv.thermal_rel = 0.0;
            vv.amplitude_rel = 0.0;
            vv.edge_width_rel = 0.0;
            vv.load_transfer_rel = 0.0;
            vv.offset_rel = 0.0;
            vv.kx_rel = 0.0;
            vv.shear_rel = 0.0;
            vv.lateral_pos_m = 0.0;
            vv.angle_deg = 0.0;
        }
        if mode.contains("nonoise") {
            c.daq.noise_ue = 0.0;
        }
        if mode.contains("nodrift") {
            c.daq.drift_ue_per_sqrt_s = 0.0;
        }
        let r = cosim::run(&s, RunOptions::default()).unwrap();
        print!("{m:4} {v:3}: ");
        for k in 0..4 {
            let sc = &r.scores[k];
            print!(
                " [{:.3} {:.3} {:.3} {:.3}]",
                sc.passage[0].normalized_error(),
                sc.passage[1].normalized_error(),
                sc.passage[2].normalized_error(),
                sc.passage[3].normalized_error()
            );
        }
        println!(
            "  std α {:.3}° Fz {:.0} Fx {:.0} Fy {:.0} (L1)",
            r.scores[0].passage[0].std().to_degrees(),
            r.scores[0].passage[1].std(),
            r.scores[0].passage[2].std(),
            r.scores[0].passage[3].std()
        );
    }
}
