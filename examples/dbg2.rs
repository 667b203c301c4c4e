use itire::tire::*;
fn main() {
    let p = TireParams::from_file(std::path::Path::new("vehicles/f3_front.tir")).unwrap();
    let mf = MagicFormula::new(p, MfOptions::default());
    for vx in [5.0, 0.5, 0.0, -0.5, -5.0] {
        for k in [-0.1, 0.1] {
            let o = mf.eval(&SlipInput { fz: 1100.0, kappa: k, alpha: 0.0, gamma: 0.0, vx, pressure: 0.0, omega: 0.0 }, false);
            println!("vx={vx} kappa={k} fx={:.1} kxk={:.0}", o.fx, o.kxk);
        }
    }
}
