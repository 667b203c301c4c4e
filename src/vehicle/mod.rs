//! The built-in car: a rapier3d-f64 rigid chassis with four suspended corners,
//! steering, RWD driveline, brakes, aero and Magic Formula tires.
