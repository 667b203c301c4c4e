//! The FMI 3.0 co-simulation C API around the same [`Model`] as the FMI 2.0
//! one ([`super::abi`]): one library exports both (`fmi2*` and `fmi3*`), and
//! `itire fmu --fmi 3` packs it with an FMI 3.0 `modelDescription.xml`. The
//! calls that FMI 3.0 shares with FMI 2.0 (free, reset, terminate, FMU
//! states, strings) go through the FMI 2.0 functions: one home for each.
//! Every call runs inside `catch_unwind` as there.
//!
//! Not supported (fmi3Error and a logger message): model exchange and
//! scheduled execution (their instantiate returns null), event mode,
//! clocks, binaries, the integer and float types other than Int32 and
//! Float64, derivatives, configuration mode. Those functions are exported
//! (importers such as fmpy bind every function of the standard) with the
//! instance as their only declared argument: they read nothing else, and
//! under the platform's C calling convention the caller's further
//! arguments are ignored.

#![allow(non_snake_case, non_camel_case_types, clippy::missing_safety_doc)]

use super::abi::{self, Instance, Logger, fmi2Error, fmi2OK, log_to, slice, slice_mut, text, with_instance};
use super::model::{Model, Phase, Setup};
use std::ffi::{CString, c_char, c_void};
use std::panic::catch_unwind;
use std::sync::Arc;

pub type fmi3Instance = *mut c_void;
pub type fmi3Status = std::ffi::c_int;
pub type fmi3ValueReference = u32;
pub type fmi3FMUState = *mut c_void;
/// C `bool` as a byte: any byte a host passes is read without UB (≠ 0 = true).
pub type fmi3Boolean = u8;

/// The value reference of the independent variable `time` (FMI 3.0 only).
pub const TIME_VR: u32 = 2000;

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    c: fmi3Instance,
    _logging_on: fmi3Boolean,
    n_categories: usize,
    categories: *const *const c_char,
) -> fmi3Status {
    unsafe { abi::fmi2SetDebugLogging(c, 0, n_categories, categories) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: fmi3Boolean,
    _logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate_variables: *const fmi3ValueReference,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: abi::fmi3LogMessageCallback,
    _intermediate_update: *const c_void,
) -> fmi3Instance {
    let result = catch_unwind(|| {
        let logger = Logger::Fmi3(log_message);
        let name = unsafe { text(instance_name) }.unwrap_or("itire");
        let cname = CString::new(name).unwrap_or_default();
        let fail = |m: String| {
            unsafe {
                log_to(
                    logger,
                    instance_environment,
                    &cname,
                    fmi2Error,
                    &format!("fmi3InstantiateCoSimulation: {m}"),
                )
            };
            std::ptr::null_mut()
        };
        if event_mode_used != 0 {
            return fail("eventModeUsed = true: this FMU has no event mode (hasEventMode = false)".into());
        }
        let Some(path) = (unsafe { text(resource_path) }) else {
            return fail("resourcePath is null or not UTF-8".into());
        };
        // FMI 3.0 passes a native path; a file: URI is read too.
        let dir = abi::path_from_uri(path).unwrap_or_else(|| std::path::PathBuf::from(path));
        let setup = match Setup::load(&dir) {
            Ok(s) => s,
            Err(e) => return fail(e),
        };
        let token = unsafe { text(instantiation_token) }.unwrap_or("");
        if token != setup.file.guid {
            return fail(format!(
                "instantiationToken `{token}` is not this FMU's `{}` (modelDescription.xml and resources/ disagree)",
                setup.file.guid
            ));
        }
        let inst = Box::new(Instance {
            name: cname.clone(),
            logger,
            environment: instance_environment,
            model: Model::new(Arc::new(setup)),
            strings: Vec::new(),
            poisoned: false,
            states: std::collections::HashMap::new(),
        });
        Box::into_raw(inst) as fmi3Instance
    });
    result.unwrap_or(std::ptr::null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
    unsafe { abi::fmi2FreeInstance(c) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: fmi3Boolean,
    _stop_time: f64,
) -> fmi3Status {
    let what = "fmi3EnterInitializationMode";
    unsafe {
        with_instance(c, what, |i| {
            let o = if start_time.is_finite() {
                i.model.enter_initialization()
            } else {
                Err(format!("startTime = {}: expected a finite time", crate::error::num(start_time)))
            };
            i.report(what, o)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
    unsafe { abi::fmi2ExitInitializationMode(c) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterStepMode(c: fmi3Instance) -> fmi3Status {
    let what = "fmi3EnterStepMode";
    unsafe {
        with_instance(c, what, |i| {
            // Without event mode the instance is in step mode after initialization.
            let o = if i.model.phase() == Phase::Stepping {
                Ok(Vec::new())
            } else {
                Err("only after fmi3ExitInitializationMode".into())
            };
            i.report(what, o)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
    unsafe { abi::fmi2Terminate(c) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
    unsafe { abi::fmi2Reset(c) }
}

/// A getter and a setter of one FMI 3.0 type over the model's accessors
/// (one value per value reference: nValues must equal nValueReferences).
macro_rules! accessors3 {
    ($get:ident, $set:ident, $t:ty, |$m:ident, $vr:ident| $read:expr, |$ms:ident, $vrs:ident, $v:ident| $write:expr) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            value: *mut $t,
            n_values: usize,
        ) -> fmi3Status {
            let what = stringify!($get);
            unsafe {
                with_instance(c, what, |inst| {
                    if n_values != nvr {
                        return inst.report(
                            what,
                            Err(format!("nValues = {n_values}, expected {nvr} (all scalars)")),
                        );
                    }
                    let (Some(vrs), Some(values)) = (
                        slice(inst, what, "valueReferences", vr, nvr),
                        slice_mut(inst, what, "values", value, nvr),
                    ) else {
                        return fmi2Error;
                    };
                    for (&$vr, out) in vrs.iter().zip(values.iter_mut()) {
                        let $m = &inst.model;
                        match $read {
                            Ok(x) => *out = x,
                            Err(e) => return inst.report(what, Err(e)),
                        }
                    }
                    fmi2OK
                })
            }
        }

        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            value: *const $t,
            n_values: usize,
        ) -> fmi3Status {
            let what = stringify!($set);
            unsafe {
                with_instance(c, what, |inst| {
                    if n_values != nvr {
                        return inst.report(
                            what,
                            Err(format!("nValues = {n_values}, expected {nvr} (all scalars)")),
                        );
                    }
                    let (Some(vrs), Some(values)) = (
                        slice(inst, what, "valueReferences", vr, nvr),
                        slice(inst, what, "values", value, nvr),
                    ) else {
                        return fmi2Error;
                    };
                    for (&$vrs, &$v) in vrs.iter().zip(values) {
                        let $ms = &mut inst.model;
                        if let Err(e) = $write {
                            return inst.report(what, Err(e));
                        }
                    }
                    fmi2OK
                })
            }
        }
    };
}

accessors3!(
    fmi3GetFloat64,
    fmi3SetFloat64,
    f64,
    |m, vr| if vr == TIME_VR { Ok(m.last_successful_time()) } else { m.get_real(vr) },
    |m, vr, v| if vr == TIME_VR {
        Err("time is the independent variable: not settable".to_string())
    } else {
        m.set_real(vr, v)
    }
);
accessors3!(fmi3GetInt32, fmi3SetInt32, i32, |m, vr| m.get_integer(vr), |m, vr, v| m.set_integer(vr, v));
accessors3!(
    fmi3GetBoolean,
    fmi3SetBoolean,
    fmi3Boolean,
    |m, vr| m.get_boolean(vr).map(u8::from),
    |m, vr, v| m.set_boolean(vr, v != 0)
);

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetString(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *mut *const c_char,
    n_values: usize,
) -> fmi3Status {
    if n_values != nvr {
        return unsafe {
            refuse(c, "fmi3GetString", &format!("nValues = {n_values}, expected {nvr} (all scalars)"))
        };
    }
    unsafe { abi::fmi2GetString(c, vr, nvr, value) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetString(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value: *const *const c_char,
    n_values: usize,
) -> fmi3Status {
    if n_values != nvr {
        return unsafe {
            refuse(c, "fmi3SetString", &format!("nValues = {n_values}, expected {nvr} (all scalars)"))
        };
    }
    unsafe { abi::fmi2SetString(c, vr, nvr, value) }
}

unsafe fn refuse(c: fmi3Instance, what: &str, why: &str) -> fmi3Status {
    unsafe { with_instance(c, what, |i| i.report(what, Err(why.to_string()))) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    unsafe { abi::fmi2GetFMUstate(c, state) }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    unsafe { abi::fmi2SetFMUstate(c, state) }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    unsafe { abi::fmi2FreeFMUstate(c, state) }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    unsafe { abi::fmi2SerializedFMUstateSize(c, state, size) }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    c: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut u8,
    size: usize,
) -> fmi3Status {
    unsafe { abi::fmi2SerializeFMUstate(c, state, bytes as *mut c_char, size) }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    c: fmi3Instance,
    bytes: *const u8,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe { abi::fmi2DeSerializeFMUstate(c, bytes as *const c_char, size, state) }
}

#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    c: fmi3Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut f64,
) -> fmi3Status {
    let what = "fmi3DoStep";
    unsafe {
        with_instance(c, what, |i| {
            let o = i.model.do_step(current_communication_point, communication_step_size);
            let status = i.report(what, o);
            // The flags: no events, never asks to stop, never returns early.
            for p in [event_handling_needed, terminate_simulation, early_return] {
                if !p.is_null() {
                    *p = 0;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.model.last_successful_time();
            }
            status
        })
    }
}

/// A function this FMU does not provide: fmi3Error and a message saying so.
unsafe fn unsupported(c: fmi3Instance, what: &str) -> fmi3Status {
    unsafe {
        with_instance(c, what, |inst| {
            inst.log(fmi2Error, &format!("{what}: not supported by this co-simulation FMU (docs/fmu.md)"));
            fmi2Error
        })
    }
}

macro_rules! unsupported3 {
    ($($name:ident),* $(,)?) => {
        $(
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $name(c: fmi3Instance) -> fmi3Status {
                unsafe { unsupported(c, stringify!($name)) }
            }
        )*
    };
}

unsupported3!(
    fmi3EnterEventMode,
    fmi3EnterConfigurationMode,
    fmi3ExitConfigurationMode,
    fmi3EnterContinuousTimeMode,
    fmi3CompletedIntegratorStep,
    fmi3EvaluateDiscreteStates,
    fmi3UpdateDiscreteStates,
    fmi3ActivateModelPartition,
    fmi3GetFloat32,
    fmi3SetFloat32,
    fmi3GetInt8,
    fmi3SetInt8,
    fmi3GetUInt8,
    fmi3SetUInt8,
    fmi3GetInt16,
    fmi3SetInt16,
    fmi3GetUInt16,
    fmi3SetUInt16,
    fmi3GetUInt32,
    fmi3SetUInt32,
    fmi3GetInt64,
    fmi3SetInt64,
    fmi3GetUInt64,
    fmi3SetUInt64,
    fmi3GetBinary,
    fmi3SetBinary,
    fmi3GetClock,
    fmi3SetClock,
    fmi3GetIntervalDecimal,
    fmi3GetIntervalFraction,
    fmi3GetShiftDecimal,
    fmi3GetShiftFraction,
    fmi3SetIntervalDecimal,
    fmi3SetIntervalFraction,
    fmi3SetShiftDecimal,
    fmi3SetShiftFraction,
    fmi3GetNumberOfVariableDependencies,
    fmi3GetVariableDependencies,
    fmi3GetDirectionalDerivative,
    fmi3GetAdjointDerivative,
    fmi3GetOutputDerivatives,
    fmi3SetTime,
    fmi3SetContinuousStates,
    fmi3GetContinuousStateDerivatives,
    fmi3GetEventIndicators,
    fmi3GetContinuousStates,
    fmi3GetNominalsOfContinuousStates,
    fmi3GetNumberOfEventIndicators,
    fmi3GetNumberOfContinuousStates,
);

/// Model exchange and scheduled execution: no instance.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3InstantiateModelExchange() -> fmi3Instance {
    std::ptr::null_mut()
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi3InstantiateScheduledExecution() -> fmi3Instance {
    std::ptr::null_mut()
}
