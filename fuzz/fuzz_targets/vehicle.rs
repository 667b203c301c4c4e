//! Vehicle TOML resolved the way `itire run` resolves it (`Scenario::load`:
//! chassis, tires, `[sensor]` with its preset and `[sensor.variation]`,
//! `[estimator]`), then each wheel's sensor node built as a run builds it and
//! the car stepped a few times. The file sits beside copies
//! of the built-in tire files and a link to the built-in estimator folder.
#![no_main]
use itire::scenario::{Scenario, maneuver_path};
use itire::vehicle::{Controls, Vehicle};
use itire_fuzz::{Needs, check, put, repo, scratch};
use libfuzzer_sys::fuzz_target;

fuzz_target!(
    init: {
        for f in ["f3_front.tir", "f3_rear.tir"] {
            std::fs::copy(repo().join("vehicles").join(f), scratch().join(f)).expect("tire file");
        }
        let _ = std::os::unix::fs::symlink(repo().join("vehicles/f3"), scratch().join("f3"));
        // The built-in estimators, loaded once (the run's cache holds them).
        let car = std::fs::read(repo().join("vehicles/f3.toml")).expect("built-in vehicle");
        for preset in [None, Some("seed-daq")] {
            Scenario::load(&put("vehicle.toml", &car), &maneuver_path("lc"), None, 1, preset).expect("built-in");
        }
    },
    |data: &[u8]| {
    let path = put("vehicle.toml", data);
    let loaded = Scenario::load(&path, &maneuver_path("lc"), None, 1, None);
    let ok_file = |f: &std::path::Path| f.starts_with(scratch()) || f == std::path::Path::new("<command line>");
    // The vehicle file's errors name a line or a field; its tire files' too.
    if let Some(s) = check(loaded, ok_file, Needs::LineOrField) {
        for w in itire::Wheel::ALL {
            if check(s.car.tire_node(w, None), ok_file, Needs::LineOrField).is_none() {
                return;
            }
        }
        let mut car = Vehicle::new(s.car.vehicle.clone(), s.car.settings.step);
        car.reset(0.0, 0.0, 0.0, 10.0);
        for _ in 0..5 {
            // A blow-up is the simulation's error (exit 3), not a panic.
            if car.step(Controls { steer_sw: 0.1, throttle: 0.2, brake: 0.0 }).is_err() {
                break;
            }
        }
    }
}
);
