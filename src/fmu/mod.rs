//! The intelligent tire as an FMI 2.0 / 3.0 co-simulation FMU (`itire fmu`,
//! docs/fmu.md): the four wheels' [`crate::node::TireNode`]s behind the FMI
//! C API, for any host simulator. The same node the in-loop master drives;
//! this module only adapts inputs, parameters and outputs.
//!
//! - [`vars`]: the variable table (names, value references, units, starts);
//! - [`model`]: one instance in plain Rust (state machine, step semantics);
//! - [`abi`]: the exported `fmi2*` functions (`libitire.so`);
//! - [`abi3`]: the exported `fmi3*` functions, over the same model;
//! - [`package`]: `modelDescription.xml`, `resources/` and the zip.

pub mod abi;
pub mod abi3;
pub mod model;
pub mod package;
pub mod vars;

use crate::cosim::{self, RunOptions, StepObserver, StepView};
use crate::error::{Error, Result};
use crate::types::TireState;

/// Keeps every step's four tire states.
struct TireRecorder(Vec<[TireState; 4]>);

impl StepObserver for TireRecorder {
    fn step(&mut self, step: StepView<'_>) {
        self.0.push(*step.tires);
    }
}

/// `itire bench`: one fmi2SetReal + fmi2DoStep of 1 ms for the four wheels
/// (through the C API, fed the tire states of the DLC at 80 km/h) against
/// the in-loop sensor chains and estimators of the same run per step.
pub fn bench(repeat: usize) -> Result<String> {
    use crate::scenario::{Scenario, default_vehicle_path, maneuver_path};
    use abi::*;
    let s = Scenario::load(&default_vehicle_path(), &maneuver_path("dlc"), Some(80.0), 1, None)?;
    let mut rec = TireRecorder(Vec::new());
    let r = cosim::run(&s, RunOptions { observer: Some(&mut rec), time_phases: true, ..Default::default() })?;
    let states = rec.0;
    let p = r.phase_times.unwrap_or_default();
    let in_loop = (p.sensors + p.estimator) / states.len().max(1) as f64;
    let run_estimates: u64 = r.scores.iter().map(|s| s.estimates).sum();

    let dir = std::env::temp_dir().join(format!("itire-bench-fmu-{}", std::process::id()));
    let package = package::assemble(&default_vehicle_path(), None, 1)?;
    package::write_resources(&package, &dir)?;
    let uri = std::ffi::CString::new(format!("file://{}", dir.display()))
        .map_err(|e| Error::Other(e.to_string()))?;
    let guid = std::ffi::CString::new(package.guid.clone()).map_err(|e| Error::Other(e.to_string()))?;
    use vars::{Input, RealVar};
    // The tire state a host sets every step: the inputs up to the pressure
    // (μ and the spin angle keep their defaults, as in a run).
    let n_state = Input::ALL.iter().position(|&i| i == Input::Pressure).map_or(Input::ALL.len(), |p| p + 1);
    let inputs = &Input::ALL[..n_state];
    let vrs: Vec<u32> = crate::types::Wheel::ALL
        .iter()
        .flat_map(|&w| inputs.iter().map(move |&i| RealVar::Input(w, i).vr()))
        .collect();
    let mut best = f64::INFINITY;
    let mut fmu_estimates = 0;
    for _ in 0..repeat.max(1) {
        let c = unsafe {
            fmi2Instantiate(c"bench".as_ptr(), 1, guid.as_ptr(), uri.as_ptr(), std::ptr::null(), 0, 0)
        };
        if c.is_null() {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(Error::Other("the FMU did not instantiate".into()));
        }
        let mut ok = unsafe {
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK
                && fmi2EnterInitializationMode(c) == fmi2OK
                && fmi2ExitInitializationMode(c) == fmi2OK
        };
        let mut values = vec![0.0; vrs.len()];
        let start = std::time::Instant::now();
        for (k, step) in std::iter::once(&states[0]).chain(&states).enumerate() {
            for (w, st) in step.iter().enumerate() {
                let v = [st.fz, st.fx, st.fy, st.alpha, st.kappa, st.gamma, st.omega, st.vx, st.pressure];
                values[w * inputs.len()..(w + 1) * inputs.len()].copy_from_slice(&v);
            }
            let t = if k == 0 { 0.0 } else { step[0].t };
            ok &= unsafe {
                fmi2SetReal(c, vrs.as_ptr(), vrs.len(), values.as_ptr()) == fmi2OK
                    && fmi2DoStep(c, t, s.car.settings.step, 1) == fmi2OK
            };
        }
        best = best.min(start.elapsed().as_secs_f64() / states.len().max(1) as f64);
        let counts: Vec<u32> = crate::types::Wheel::ALL
            .iter()
            .map(|&w| vars::IntegerVar::Output(w, vars::IntegerOutput::Estimates).vr())
            .collect();
        let mut n = [0i32; 4];
        ok &= unsafe { fmi2GetInteger(c, counts.as_ptr(), 4, n.as_mut_ptr()) == fmi2OK };
        fmu_estimates = n.iter().map(|&x| x as u64).sum();
        unsafe { fmi2FreeInstance(c) };
        if !ok {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(Error::Other("an FMI call failed in the bench".into()));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(format!(
        "FMU, DLC 80 km/h tire states at the 1 ms host step: fmi2SetReal + fmi2DoStep for 4 wheels {:.1} µs per step; \
         in the loop the 4 sensor chains + estimators {:.1} µs per step ({:.2}×); {fmu_estimates} estimates (the run {run_estimates})",
        best * 1e6,
        in_loop * 1e6,
        best / in_loop
    ))
}
