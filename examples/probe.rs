use itire::estimator::cascade::Cascade;
use itire::rig::{self, RigCondition, RigSettings};
use itire::scenario::{default_vehicle_path, sensor_config};
use itire::tire::MagicFormula;
use itire::vehicle::VehicleModel;

fn main() {
    let path = default_vehicle_path();
    let model = VehicleModel::load(&path).unwrap();
    let sensor = sensor_config(&path, &model.config.sensor, None).unwrap();
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (axle, fz, speed, alpha, kappa) = (args[0] as usize, args[1], args[2], args[3], args[4]);
    let tire = if axle == 0 { &model.front_tire } else { &model.rear_tire };
    let dir = path.parent().unwrap().join("f3/estimator").join(if axle == 0 { "front" } else { "rear" });
    let cascade = Cascade::load(&dir).unwrap();
    let mf = MagicFormula::new(tire.clone(), Default::default());
    let cond =
        RigCondition { pressure_bar: 1.2, fz, speed_kmh: speed, alpha_deg: alpha, kappa, gamma_deg: 0.0 };
    let units: &[&str] = if axle == 0 { &["rig", "L1", "R1"] } else { &["rig", "L2", "R2"] };
    for unit in units {
        for seed in [1u64, 2, 3] {
            let s = RigSettings { seed, unit: unit.to_string(), revolutions: 10, ..Default::default() };
            let row = rig::run_condition(&mf, &sensor, &s, &cond, 50_000);
            let c = cascade.unit_correction(unit);
            let mut scratch = cascade.scratches();
            let (e, _) = cascade.evaluate_corrected(&c.features(&row.features), &mut scratch, &c.blocks);
            println!(
                "{unit} seed {seed}: alpha {:.4} deg fz {:.1} fx {:.1} fy {:.1}   (true fx {:.1} fy {:.1})",
                e[0].to_degrees(),
                e[1],
                e[2],
                e[3],
                row.fx,
                row.fy
            );
        }
    }
}
