use itire::scenario::default_vehicle_path;
use itire::vehicle::{Controls, Vehicle, VehicleModel};
fn main() {
    let model = VehicleModel::load(&default_vehicle_path()).unwrap();
    let t0 = std::time::Instant::now();
    let mut car = Vehicle::new(model.clone(), 1e-3);
    car.reset(0.0, 0.0, 0.0, 80.0 / 3.6);
    for i in 0..100_000 {
        let t = i as f64 * 1e-3;
        let sw = 0.3 * (std::f64::consts::TAU * 0.5 * t).sin();
        car.step(Controls { steer_sw: sw, throttle: 0.1, brake: 0.0 }).unwrap();
    }
    println!("{:.2} us/step", t0.elapsed().as_secs_f64() * 1e6 / 1e5);
}
