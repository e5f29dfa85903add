//! The FMI 3.0 C ABI (`fmi3Functions.h`), written here rather than generated (see
//! docs/fmu.md for why): Co-Simulation only. Every entry point checks its pointers, runs
//! the model under `catch_unwind` (a panic becomes `fmi3Fatal` with a logged message, never
//! an abort of the host) and reports every error through the importer's logger. No global
//! state: each instance owns its model.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::model::Model;
use crate::variables::Variant;

/// fmi3Status.
pub type Status = i32;
/// fmi3OK.
pub const OK: Status = 0;
/// fmi3Warning.
pub const WARNING: Status = 1;
/// fmi3Error.
pub const ERROR: Status = 3;
/// fmi3Fatal.
pub const FATAL: Status = 4;

/// fmi3LogMessageCallback.
pub type LogMessage =
    Option<unsafe extern "C" fn(env: *mut c_void, status: Status, category: *const c_char, message: *const c_char)>;

/// One FMU instance (an `fmi3Instance` is a pointer to it).
pub struct Instance {
    name: String,
    env: *mut c_void,
    log: LogMessage,
    logging_on: bool,
    model: Model,
    /// What the last fmi3GetString returned (valid until the next call).
    strings: Vec<CString>,
}

/// Send `message` to the importer's logger. Errors and warnings always; the rest only with
/// logging on.
unsafe fn log_to(log: LogMessage, env: *mut c_void, logging_on: bool, status: Status, message: &str) {
    let Some(f) = log else { return };
    if status == OK && !logging_on {
        return;
    }
    let category = match status {
        OK => c"logEvents",
        WARNING => c"logStatusWarning",
        FATAL => c"logStatusFatal",
        _ => c"logStatusError",
    };
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    f(env, status, category.as_ptr(), text.as_ptr());
}

impl Instance {
    fn log(&self, status: Status, message: &str) {
        // SAFETY: the callback and its environment are the importer's, given at instantiation.
        unsafe { log_to(self.log, self.env, self.logging_on, status, &format!("{}: {message}", self.name)) }
    }
}

/// Run `body` on the instance: an `Err` is logged and returned as fmi3Error, a panic as
/// fmi3Fatal.
unsafe fn with(
    instance: *mut Instance,
    what: &str,
    body: impl FnOnce(&mut Instance) -> Result<Status, String>,
) -> Status {
    let Some(inst) = instance.as_mut() else { return ERROR };
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(why)) => {
            inst.log(ERROR, &format!("{what}: {why}"));
            ERROR
        }
        Err(panic) => {
            let why = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("panic");
            inst.log(FATAL, &format!("{what}: internal error: {why}"));
            FATAL
        }
    }
}

/// The `n` elements at `p` (an empty slice for n = 0, whatever `p`).
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err("null array".into());
    }
    Ok(std::slice::from_raw_parts(p, n))
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err("null array".into());
    }
    Ok(std::slice::from_raw_parts_mut(p, n))
}

unsafe fn str_of<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}

fn same_count(nvr: usize, n: usize) -> Result<(), String> {
    if nvr == n {
        Ok(())
    } else {
        Err(format!("{nvr} value references but {n} values (all variables are scalars)"))
    }
}

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: *mut Instance,
    logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    with(instance, "fmi3SetDebugLogging", |inst| {
        inst.logging_on = logging_on;
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const u32,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _intermediate_update: *mut c_void,
) -> *mut Instance {
    let name = str_of(instance_name).unwrap_or("tvc-fmu").to_string();
    let fail = |why: String| {
        log_to(
            log_message,
            instance_environment,
            logging_on,
            ERROR,
            &format!("{name}: fmi3InstantiateCoSimulation: {why}"),
        );
        std::ptr::null_mut()
    };
    let token = str_of(instantiation_token).unwrap_or("");
    let Some(variant) = Variant::from_token(token) else {
        let known: Vec<&str> = Variant::ALL.iter().map(|v| v.token()).collect();
        return fail(format!("instantiation token `{token}` is none of this binary's ({})", known.join(", ")));
    };
    if event_mode_used {
        return fail("event mode is not supported (hasEventMode=\"false\")".into());
    }
    match catch_unwind(|| Model::new(variant)) {
        Ok(model) => Box::into_raw(Box::new(Instance {
            name,
            env: instance_environment,
            log: log_message,
            logging_on,
            model,
            strings: Vec::new(),
        })),
        Err(_) => fail("internal error building the model".into()),
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange() -> *mut Instance {
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution() -> *mut Instance {
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: *mut Instance) {
    if !instance.is_null() {
        drop(Box::from_raw(instance));
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: *mut Instance,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    with(instance, "fmi3EnterInitializationMode", |inst| inst.model.enter_initialization(start_time).map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: *mut Instance) -> Status {
    with(instance, "fmi3ExitInitializationMode", |inst| inst.model.exit_initialization().map(|()| OK))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: *mut Instance) -> Status {
    with(instance, "fmi3Terminate", |inst| {
        inst.model.terminate();
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: *mut Instance) -> Status {
    with(instance, "fmi3Reset", |inst| {
        inst.model.reset();
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: *mut Instance,
    vrs: *const u32,
    nvr: usize,
    values: *mut f64,
    n: usize,
) -> Status {
    with(instance, "fmi3GetFloat64", |inst| {
        same_count(nvr, n)?;
        for (vr, out) in slice(vrs, nvr)?.iter().zip(slice_mut(values, n)?) {
            *out = inst.model.get_f64(*vr)?;
        }
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: *mut Instance,
    vrs: *const u32,
    nvr: usize,
    values: *const f64,
    n: usize,
) -> Status {
    with(instance, "fmi3SetFloat64", |inst| {
        same_count(nvr, n)?;
        for (vr, v) in slice(vrs, nvr)?.iter().zip(slice(values, n)?) {
            inst.model.set_f64(*vr, *v)?;
        }
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt32(
    instance: *mut Instance,
    vrs: *const u32,
    nvr: usize,
    values: *mut i32,
    n: usize,
) -> Status {
    with(instance, "fmi3GetInt32", |inst| {
        same_count(nvr, n)?;
        for (vr, out) in slice(vrs, nvr)?.iter().zip(slice_mut(values, n)?) {
            *out = inst.model.get_i32(*vr)?;
        }
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt32(
    instance: *mut Instance,
    vrs: *const u32,
    nvr: usize,
    values: *const i32,
    n: usize,
) -> Status {
    with(instance, "fmi3SetInt32", |inst| {
        same_count(nvr, n)?;
        for (vr, v) in slice(vrs, nvr)?.iter().zip(slice(values, n)?) {
            inst.model.set_i32(*vr, *v)?;
        }
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetString(
    instance: *mut Instance,
    vrs: *const u32,
    nvr: usize,
    values: *mut *const c_char,
    n: usize,
) -> Status {
    with(instance, "fmi3GetString", |inst| {
        same_count(nvr, n)?;
        let mut strings = Vec::with_capacity(nvr);
        for vr in slice(vrs, nvr)? {
            strings.push(CString::new(inst.model.get_string(*vr)?.replace('\0', " ")).unwrap_or_default());
        }
        for (out, s) in slice_mut(values, n)?.iter_mut().zip(&strings) {
            *out = s.as_ptr();
        }
        inst.strings = strings;
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetString(
    instance: *mut Instance,
    vrs: *const u32,
    nvr: usize,
    values: *const *const c_char,
    n: usize,
) -> Status {
    with(instance, "fmi3SetString", |inst| {
        same_count(nvr, n)?;
        for (vr, v) in slice(vrs, nvr)?.iter().zip(slice(values, n)?) {
            let text = str_of(*v).ok_or_else(|| format!("value reference {vr}: null or not UTF-8"))?;
            inst.model.set_string(*vr, text)?;
        }
        Ok(OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: *mut Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with(instance, "fmi3DoStep", |inst| {
        let warned = inst.model.fractional_step_seen;
        let result = inst.model.do_step(current_communication_point, communication_step_size);
        for flag in [event_handling_needed, terminate_simulation, early_return] {
            if let Some(f) = flag.as_mut() {
                *f = false;
            }
        }
        if let Some(t) = last_successful_time.as_mut() {
            *t = current_communication_point + communication_step_size;
        }
        result?;
        if inst.model.fractional_step_seen && !warned {
            inst.log(
                OK,
                "the communication step is not a whole number of bench cycles (loop.period_s): the outputs are \
                 those of the last whole cycle, the remainder is carried to the next step (docs/fmu.md)",
            );
        }
        Ok(OK)
    })
}

/// Entry points of features this FMU does not declare: they exist (importers look all of
/// them up) and refuse with a logged error.
macro_rules! unsupported {
    ($($name:ident),* $(,)?) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: *mut Instance) -> Status {
            with(instance, stringify!($name), |_| Err("not supported by this FMU (Co-Simulation only)".into()))
        }
    )*};
}

unsupported!(
    fmi3EnterEventMode,
    fmi3GetNumberOfVariableDependencies,
    fmi3GetVariableDependencies,
    fmi3GetFMUState,
    fmi3SetFMUState,
    fmi3FreeFMUState,
    fmi3SerializedFMUStateSize,
    fmi3SerializeFMUState,
    fmi3DeserializeFMUState,
    fmi3GetDirectionalDerivative,
    fmi3GetAdjointDerivative,
    fmi3EnterConfigurationMode,
    fmi3ExitConfigurationMode,
    fmi3GetIntervalDecimal,
    fmi3GetIntervalFraction,
    fmi3GetShiftDecimal,
    fmi3GetShiftFraction,
    fmi3SetIntervalDecimal,
    fmi3SetIntervalFraction,
    fmi3SetShiftDecimal,
    fmi3SetShiftFraction,
    fmi3EvaluateDiscreteStates,
    fmi3UpdateDiscreteStates,
    fmi3EnterContinuousTimeMode,
    fmi3CompletedIntegratorStep,
    fmi3SetTime,
    fmi3SetContinuousStates,
    fmi3GetContinuousStateDerivatives,
    fmi3GetEventIndicators,
    fmi3GetContinuousStates,
    fmi3GetNominalsOfContinuousStates,
    fmi3GetNumberOfEventIndicators,
    fmi3GetNumberOfContinuousStates,
    fmi3EnterStepMode,
    fmi3GetOutputDerivatives,
    fmi3ActivateModelPartition,
);

/// Getters and setters of types the FMU has no variables of: nothing to do for no value
/// references, an error for any.
macro_rules! no_variables {
    ($($name:ident),* $(,)?) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: *mut Instance, _vrs: *const u32, nvr: usize) -> Status {
            with(instance, stringify!($name), |_| {
                if nvr == 0 { Ok(OK) } else { Err("the FMU has no variables of this type".into()) }
            })
        }
    )*};
}

no_variables!(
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
    fmi3GetBoolean,
    fmi3SetBoolean,
    fmi3GetBinary,
    fmi3SetBinary,
    fmi3GetClock,
    fmi3SetClock,
);
