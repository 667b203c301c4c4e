//! The FMI 2.0 co-simulation C API around [`Model`]: every function of the
//! standard's headers is exported (`nm -D libitire.so`), as fmpy and other
//! importers bind them all. Each call runs inside `catch_unwind`: a panic
//! becomes fmi2Error with a logger message and poisons the instance (every
//! later call but fmi2FreeInstance returns fmi2Error), it never unwinds into
//! the host. Null pointers are refused with fmi2Error.
//!
//! Statuses: fmi2OK for every successful call, with a logger message (at
//! fmi2OK) when a recoverable state of the car starts (a wheel airborne,
//! rolling backwards); fmi2Error for what the host must act on (non-finite
//! inputs, a communication point off the grid, a call out of order).
//!
//! FMU states (fmi2GetFMUstate and the rest) are copies of the instance,
//! kept by the instance: a handle it did not hand out is refused.
//!
//! Not supported, each with fmi2Error and a logger message: directional
//! derivatives, input/output derivatives, asynchronous steps
//! (fmi2CancelStep, fmi2Pending).

#![allow(non_snake_case, non_camel_case_types, non_upper_case_globals, clippy::missing_safety_doc)]

use super::model::{Model, Outcome, Phase, Setup};
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2String = *const c_char;
pub type fmi2Byte = c_char;
pub type fmi2Status = c_int;

pub const fmi2OK: fmi2Status = 0;
pub const fmi2Warning: fmi2Status = 1;
pub const fmi2Discard: fmi2Status = 2;
pub const fmi2Error: fmi2Status = 3;
pub const fmi2Fatal: fmi2Status = 4;
const FMI2_CO_SIMULATION: c_int = 1;
const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
const FMI2_TERMINATED: c_int = 3;

pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...),
>;

#[repr(C)]
pub struct fmi2CallbackFunctions {
    pub logger: fmi2CallbackLogger,
    pub allocateMemory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub freeMemory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub stepFinished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// The FMI 3.0 logger (`fmi3LogMessageCallback`).
pub type fmi3LogMessageCallback =
    Option<unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char)>;

/// The host's logger, of the FMI version the instance was made by.
#[derive(Clone, Copy)]
pub(super) enum Logger {
    Fmi2(fmi2CallbackLogger),
    Fmi3(fmi3LogMessageCallback),
}

/// What fmi2Instantiate (or fmi3InstantiateCoSimulation) hands out as the
/// instance.
pub(super) struct Instance {
    pub(super) name: CString,
    pub(super) logger: Logger,
    pub(super) environment: fmi2ComponentEnvironment,
    pub(super) model: Model,
    /// The strings fmi2GetString returned (valid until the next call).
    pub(super) strings: Vec<CString>,
    /// A panic happened inside a call: the model may be inconsistent.
    pub(super) poisoned: bool,
    /// The FMU states handed out, by handle (the address of the boxed copy).
    pub(super) states: std::collections::HashMap<usize, Box<Model>>,
}

/// Sends `message` to the host's logger (as `%s`, so a `%` in it is text).
pub(super) unsafe fn log_to(
    logger: Logger,
    env: fmi2ComponentEnvironment,
    name: &CStr,
    status: fmi2Status,
    message: &str,
) {
    let category: &CStr = match status {
        fmi2OK => c"logStatusOK",
        fmi2Warning => c"logStatusWarning",
        _ => c"logStatusError",
    };
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    match logger {
        Logger::Fmi2(Some(logger)) => unsafe {
            logger(env, name.as_ptr(), status, category.as_ptr(), c"%s".as_ptr(), text.as_ptr())
        },
        Logger::Fmi3(Some(logger)) => unsafe { logger(env, status, category.as_ptr(), text.as_ptr()) },
        _ => {}
    }
}

impl Instance {
    pub(super) fn log(&self, status: fmi2Status, message: &str) {
        unsafe { log_to(self.logger, self.environment, &self.name, status, message) };
    }

    /// Logs an outcome and turns it into a status: its messages are states
    /// of the car (logged, fmi2OK), its error fmi2Error.
    pub(super) fn report(&self, what: &str, outcome: Outcome) -> fmi2Status {
        match outcome {
            Ok(messages) => {
                for m in &messages {
                    self.log(fmi2OK, &format!("{what}: {m}"));
                }
                fmi2OK
            }
            Err(e) => {
                self.log(fmi2Error, &format!("{what}: {e}"));
                fmi2Error
            }
        }
    }
}

/// Runs `f` on the instance behind `c`, catching panics.
pub(super) unsafe fn with_instance(
    c: fmi2Component,
    what: &str,
    f: impl FnOnce(&mut Instance) -> fmi2Status,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Error;
    }
    let inst = unsafe { &mut *(c as *mut Instance) };
    if inst.poisoned {
        inst.log(fmi2Error, &format!("{what}: the instance failed earlier (internal error); free it"));
        return fmi2Error;
    }
    match catch_unwind(AssertUnwindSafe(|| f(&mut *inst))) {
        Ok(status) => status,
        Err(payload) => {
            inst.poisoned = true;
            let why = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            inst.log(fmi2Error, &format!("{what}: internal error (a panic in itire): {why}"));
            fmi2Error
        }
    }
}

/// The array `p[..n]`, or an error naming the argument when it is null.
pub(super) unsafe fn slice<'a, T>(
    inst: &Instance,
    what: &str,
    arg: &str,
    p: *const T,
    n: usize,
) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        inst.log(fmi2Error, &format!("{what}: {arg} is a null pointer"));
        return None;
    }
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

pub(super) unsafe fn slice_mut<'a, T>(
    inst: &Instance,
    what: &str,
    arg: &str,
    p: *mut T,
    n: usize,
) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        inst.log(fmi2Error, &format!("{what}: {arg} is a null pointer"));
        return None;
    }
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// A file: URI (`file:///a/b`, `file:/a/b`, `file://localhost/a/b`, %-escapes) as a path.
pub fn path_from_uri(uri: &str) -> Option<std::path::PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let rest = if let Some(r) = rest.strip_prefix("//") {
        // An authority: empty or localhost.
        let slash = r.find('/')?;
        let host = &r[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return None;
        }
        &r[slash..]
    } else {
        rest
    };
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    use std::os::unix::ffi::OsStringExt;
    Some(std::path::PathBuf::from(std::ffi::OsString::from_vec(out)))
}

pub(super) unsafe fn text<'a>(s: fmi2String) -> Option<&'a str> {
    if s.is_null() { None } else { unsafe { CStr::from_ptr(s) }.to_str().ok() }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    _logging_on: fmi2Boolean,
    _n_categories: usize,
    _categories: *const fmi2String,
) -> fmi2Status {
    // Every message this FMU logs is a warning or an error: always on.
    unsafe { with_instance(c, "fmi2SetDebugLogging", |_| fmi2OK) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: c_int,
    fmu_guid: fmi2String,
    fmu_resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    _logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(|| {
        let (logger, env) = if functions.is_null() {
            (None, std::ptr::null_mut())
        } else {
            let f = unsafe { &*functions };
            (f.logger, f.componentEnvironment)
        };
        let name = unsafe { text(instance_name) }.unwrap_or("itire");
        let cname = CString::new(name).unwrap_or_default();
        let fail = |m: String| {
            unsafe { log_to(Logger::Fmi2(logger), env, &cname, fmi2Error, &format!("fmi2Instantiate: {m}")) };
            std::ptr::null_mut()
        };
        if fmu_type != FMI2_CO_SIMULATION {
            return fail(format!(
                "fmuType = {fmu_type}: this FMU is co-simulation only (fmi2CoSimulation = 1)"
            ));
        }
        let Some(location) = (unsafe { text(fmu_resource_location) }) else {
            return fail("fmuResourceLocation is null or not UTF-8".into());
        };
        let Some(dir) = path_from_uri(location) else {
            return fail(format!("fmuResourceLocation `{location}`: expected a file: URI"));
        };
        let setup = match Setup::load(&dir) {
            Ok(s) => s,
            Err(e) => return fail(e),
        };
        let guid = unsafe { text(fmu_guid) }.unwrap_or("");
        if guid != setup.file.guid {
            return fail(format!(
                "fmuGUID `{guid}` is not this FMU's `{}` (modelDescription.xml and resources/ disagree)",
                setup.file.guid
            ));
        }
        let inst = Box::new(Instance {
            name: cname.clone(),
            logger: Logger::Fmi2(logger),
            environment: env,
            model: Model::new(Arc::new(setup)),
            strings: Vec::new(),
            poisoned: false,
            states: std::collections::HashMap::new(),
        });
        Box::into_raw(inst) as fmi2Component
    });
    result.unwrap_or(std::ptr::null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| drop(unsafe { Box::from_raw(c as *mut Instance) }));
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    _stop_time_defined: fmi2Boolean,
    _stop_time: fmi2Real,
) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2SetupExperiment", |i| {
            let outcome = if i.model.phase() != Phase::Instantiated {
                Err("only right after fmi2Instantiate or fmi2Reset".into())
            } else if !start_time.is_finite() {
                Err(format!("startTime = {}: expected a finite time", crate::error::num(start_time)))
            } else {
                Ok(Vec::new())
            };
            i.report("fmi2SetupExperiment", outcome)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2EnterInitializationMode", |i| {
            let o = i.model.enter_initialization();
            i.report("fmi2EnterInitializationMode", o)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2ExitInitializationMode", |i| {
            let o = i.model.exit_initialization();
            i.report("fmi2ExitInitializationMode", o)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2Terminate", |i| {
            let o = i.model.terminate();
            i.report("fmi2Terminate", o)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2Reset", |i| {
            i.model.reset();
            fmi2OK
        })
    }
}

/// The getters and setters: one loop over the value references; the first
/// bad one ends the call with fmi2Error naming it.
macro_rules! accessors {
    ($get:ident, $set:ident, $t:ty, $what:literal, |$m:ident, $vr:ident| $read:expr, |$ms:ident, $vrs:ident, $v:ident| $write:expr) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> fmi2Status {
            let what = concat!("fmi2Get", $what);
            unsafe {
                with_instance(c, what, |inst| {
                    let (Some(vrs), Some(values)) =
                        (slice(inst, what, "vr", vr, nvr), slice_mut(inst, what, "value", value, nvr))
                    else {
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
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> fmi2Status {
            let what = concat!("fmi2Set", $what);
            unsafe {
                with_instance(c, what, |inst| {
                    let (Some(vrs), Some(values)) =
                        (slice(inst, what, "vr", vr, nvr), slice(inst, what, "value", value, nvr))
                    else {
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

accessors!(fmi2GetReal, fmi2SetReal, fmi2Real, "Real", |m, vr| m.get_real(vr), |m, vr, v| m.set_real(vr, v));
accessors!(fmi2GetInteger, fmi2SetInteger, fmi2Integer, "Integer", |m, vr| m.get_integer(vr), |m, vr, v| m
    .set_integer(vr, v));
accessors!(
    fmi2GetBoolean,
    fmi2SetBoolean,
    fmi2Boolean,
    "Boolean",
    |m, vr| m.get_boolean(vr).map(c_int::from),
    |m, vr, v| m.set_boolean(vr, v != 0)
);

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    let what = "fmi2GetString";
    unsafe {
        with_instance(c, what, |inst| {
            let (Some(vrs), Some(values)) =
                (slice(inst, what, "vr", vr, nvr), slice_mut(inst, what, "value", value, nvr))
            else {
                return fmi2Error;
            };
            inst.strings.clear();
            for &r in vrs {
                match inst.model.get_string(r) {
                    Ok(s) => inst.strings.push(CString::new(s).unwrap_or_default()),
                    Err(e) => return inst.report(what, Err(e)),
                }
            }
            for (out, s) in values.iter_mut().zip(&inst.strings) {
                *out = s.as_ptr();
            }
            fmi2OK
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let what = "fmi2SetString";
    unsafe {
        with_instance(c, what, |inst| {
            let (Some(vrs), Some(values)) =
                (slice(inst, what, "vr", vr, nvr), slice(inst, what, "value", value, nvr))
            else {
                return fmi2Error;
            };
            for (&r, &v) in vrs.iter().zip(values) {
                let Some(s) = text(v) else {
                    return inst.report(what, Err(format!("value of vr {r} is null or not UTF-8")));
                };
                if let Err(e) = inst.model.set_string(r, s) {
                    return inst.report(what, Err(e));
                }
            }
            fmi2OK
        })
    }
}

/// A function this FMU does not provide: fmi2Error and a message saying so.
unsafe fn unsupported(c: fmi2Component, what: &str, why: &str) -> fmi2Status {
    unsafe {
        with_instance(c, what, |inst| {
            inst.log(fmi2Error, &format!("{what}: not supported ({why})"));
            fmi2Error
        })
    }
}

impl Instance {
    /// Stores `model` as the state `*state` (a new one when `*state` is null).
    pub(super) fn put_state(&mut self, what: &str, state: *mut fmi2FMUstate, model: Model) -> fmi2Status {
        if state.is_null() {
            return self.report(what, Err("FMUstate is a null pointer".into()));
        }
        let handle = unsafe { *state } as usize;
        if handle != 0 {
            match self.states.get_mut(&handle) {
                Some(m) => **m = model,
                None => {
                    return self
                        .report(what, Err(format!("FMUstate {handle:#x} is not a state of this instance")));
                }
            }
            return fmi2OK;
        }
        let boxed = Box::new(model);
        let handle = &*boxed as *const Model as usize;
        self.states.insert(handle, boxed);
        unsafe { *state = handle as fmi2FMUstate };
        fmi2OK
    }

    pub(super) fn state(&self, what: &str, state: fmi2FMUstate) -> Result<&Model, fmi2Status> {
        self.states.get(&(state as usize)).map(|m| &**m).ok_or_else(|| {
            self.report(what, Err(format!("FMUstate {:#x} is not a state of this instance", state as usize)))
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2GetFMUstate", |i| {
            let copy = i.model.clone();
            i.put_state("fmi2GetFMUstate", state, copy)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2SetFMUstate", |i| match i.state("fmi2SetFMUstate", state) {
            Ok(m) => {
                i.model = m.clone();
                fmi2OK
            }
            Err(status) => status,
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2FreeFMUstate", |i| {
            if state.is_null() || (*state).is_null() {
                // The standard: a null state is ignored.
                return fmi2OK;
            }
            if i.states.remove(&(*state as usize)).is_none() {
                return i.report(
                    "fmi2FreeFMUstate",
                    Err(format!("FMUstate {:#x} is not a state of this instance", *state as usize)),
                );
            }
            *state = std::ptr::null_mut();
            fmi2OK
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    let what = "fmi2SerializedFMUstateSize";
    unsafe {
        with_instance(c, what, |i| {
            if size.is_null() {
                return i.report(what, Err("size is a null pointer".into()));
            }
            match i.state(what, state) {
                Ok(m) => {
                    *size = m.serialize().len();
                    fmi2OK
                }
                Err(status) => status,
            }
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    let what = "fmi2SerializeFMUstate";
    unsafe {
        with_instance(c, what, |i| {
            let data = match i.state(what, state) {
                Ok(m) => m.serialize(),
                Err(status) => return status,
            };
            if data.len() > size {
                return i.report(
                    what,
                    Err(format!(
                        "size = {size}: the state has {} bytes (fmi2SerializedFMUstateSize)",
                        data.len()
                    )),
                );
            }
            let Some(out) = slice_mut(i, what, "serializedState", bytes as *mut u8, data.len()) else {
                return fmi2Error;
            };
            out.copy_from_slice(&data);
            fmi2OK
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    let what = "fmi2DeSerializeFMUstate";
    unsafe {
        with_instance(c, what, |i| {
            let Some(data) = slice(i, what, "serializedState", bytes as *const u8, size) else {
                return fmi2Error;
            };
            match Model::deserialize(i.model.setup(), data) {
                Ok(m) => i.put_state(what, state, m),
                Err(e) => i.report(what, Err(e)),
            }
        })
    }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe { unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative = false") }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe { unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs = false") }
}
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe { unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder = 0") }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2DoStep", |i| {
            let o = i.model.do_step(current_communication_point, communication_step_size);
            i.report("fmi2DoStep", o)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe { unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending") }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    unsafe { unsupported(c, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending") }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2GetRealStatus", |i| {
            if kind != FMI2_LAST_SUCCESSFUL_TIME {
                return i.report(
                    "fmi2GetRealStatus",
                    Err(format!("status kind {kind}: only fmi2LastSuccessfulTime (2)")),
                );
            }
            if value.is_null() {
                return i.report("fmi2GetRealStatus", Err("value is a null pointer".into()));
            }
            *value = i.model.last_successful_time();
            fmi2OK
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe { unsupported(c, "fmi2GetIntegerStatus", "no integer status kind is defined") }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with_instance(c, "fmi2GetBooleanStatus", |i| {
            if kind != FMI2_TERMINATED {
                return i.report(
                    "fmi2GetBooleanStatus",
                    Err(format!("status kind {kind}: only fmi2Terminated (3)")),
                );
            }
            if value.is_null() {
                return i.report("fmi2GetBooleanStatus", Err("value is a null pointer".into()));
            }
            // The FMU never asks to end the simulation.
            *value = 0;
            fmi2OK
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe { unsupported(c, "fmi2GetStringStatus", "fmi2DoStep never returns fmi2Pending") }
}
