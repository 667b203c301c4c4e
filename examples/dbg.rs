use itire::vehicle::{Controls, Vehicle, VehicleModel};
fn main() {
    let m = VehicleModel::load(std::path::Path::new("vehicles/f3.toml")).unwrap();
    let mut car = Vehicle::new(m, 1e-3);
    car.reset(0.0, 0.0, 0.0, 0.0);
    for i in 0..40 {
        car.step(Controls::default()).unwrap();
        if i % 3 == 0 {
            let s = car.state();
            let t = car.tire_states();
            let w = &t[0];
            println!("t={:.3} vx={:.6} pitch={:.6} L1: fz={:.1} fx={:.2} kappa={:.4} vcx={:.5} om={:.4} my={:.3}", s.t, s.vx, s.pitch, w.fz, w.fx, w.kappa, w.vx, w.omega, w.my);
        }
    }
}
