//! The rig data calibration learns from: the DOE by name, the rig CSV of
//! each axle's tire under `--rig`, and the report of how well first- and
//! second-order fits explain each feature (`fits.md`).

use crate::error::{Error, InputError, Result};
use crate::fit;
use crate::rig::{Doe, RigRow};
use crate::scenario::AXLE_DIRS;
use crate::types::Feature;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The rig CSV of the `axle` tire under `--rig path` (see [`super::CalibrateArgs::rig`]).
pub(super) fn rig_csv_of(path: &Path, axle: &str) -> Result<PathBuf, InputError> {
    if !path.is_dir() {
        if axle == AXLE_DIRS[0] && path.is_file() {
            eprintln!("warning: {} is the rig data of both axles' tires", path.display());
        }
        return Ok(path.to_path_buf());
    }
    let candidates = [path.join(axle).join("rig.csv"), path.join(format!("{axle}.csv"))];
    candidates.iter().find(|p| p.is_file()).cloned().ok_or_else(|| {
        InputError::new(
            path,
            format!(
                "no rig data for the {axle} tire: expected {} (`itire rig --axle {axle} --out {}`) or {}",
                candidates[0].display(),
                path.join(axle).display(),
                candidates[1].display()
            ),
        )
    })
}

/// The rig DOE `name`; `vehicle` is the car's envelope at `pressure_bar`
/// (the pressure of the axle whose tire goes on the rig).
pub fn doe_by_name(name: &str, pressure_bar: f64) -> Result<Doe> {
    match name {
        "seed" => Ok(Doe::seed()),
        "vehicle" => Ok(Doe::vehicle(pressure_bar)),
        "vehicle-surfaces" => Ok(Doe::vehicle_surfaces(pressure_bar)),
        other => {
            Err(Error::usage(format!("--preset `{other}`: expected `seed`, `vehicle` or `vehicle-surfaces`")))
        }
    }
}

/// R² of first- and second-order curves and surfaces of each feature against
/// the working conditions (the seed's Figures 6–7 and matrix \[A]).
pub fn fit_report(rows: &[RigRow]) -> String {
    let col = |f: &dyn Fn(&RigRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let fz = col(&|r| r.condition.fz);
    let alpha = col(&|r| r.condition.alpha_deg);
    let speed = col(&|r| r.condition.speed_kmh);
    let fy = col(&|r| r.fy);
    let fx = col(&|r| r.fx);
    let vars: [(&str, &Vec<f64>); 5] = [("Fz", &fz), ("α", &alpha), ("V", &speed), ("Fy", &fy), ("Fx", &fx)];
    let pairs: [(usize, usize); 4] = [(0, 1), (1, 2), (0, 3), (0, 4)];
    let mut s = String::from("## Rig fits: R² of each feature against the working conditions\n\n");
    let _ = write!(s, "| feature |");
    for (n, _) in &vars {
        let _ = write!(s, " {n} (1st/2nd) |");
    }
    for (i, j) in pairs {
        let _ = write!(s, " {},{} surface (1st/2nd) |", vars[i].0, vars[j].0);
    }
    s.push('\n');
    s.push_str(&"|---".repeat(1 + vars.len() + pairs.len()));
    s.push_str("|\n");
    for f in Feature::ALL {
        let y = col(&|r| r.features[f.index()]);
        let _ = write!(s, "| {} |", f.name());
        let r2 = |x1: &Vec<f64>, x2: Option<&Vec<f64>>, o: usize| {
            fit::fit(&["x", "y"], x1, x2.map(|v| v.as_slice()), &y, o).map(|p| p.r2).unwrap_or(f64::NAN)
        };
        for (_, x) in &vars {
            let _ = write!(s, " {:.3}/{:.3} |", r2(x, None, 1), r2(x, None, 2));
        }
        for (i, j) in pairs {
            let _ = write!(
                s,
                " {:.3}/{:.3} |",
                r2(vars[i].1, Some(vars[j].1), 1),
                r2(vars[i].1, Some(vars[j].1), 2)
            );
        }
        s.push('\n');
    }
    s
}
