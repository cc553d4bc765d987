//! Export glue for FMI 3.0: serves the same safe [`Model`] as the `fmi3*` C functions of a
//! Co-Simulation FMU. [`crate::export_fmu3!`] emits the symbols.
//!
//! One model, a glue per standard (the Modelica Reference FMUs' way): an FMI 3.0 instance is
//! the FMI 2.0 glue's [`Instance`], with the same checks of every pointer, value reference,
//! type, causality and range before anything changes, the same state machine (FMI 3.0's
//! Co-Simulation states without Event Mode map one to one onto FMI 2.0's: Instantiated,
//! Initialization Mode, Step Mode, Terminated), the same bounded fmi3DoStep, the same
//! verified FMU states and the same panic barrier. What differs is handled here:
//!
//! - **Arrays.** The table's `q[1]`..`q[7]` (consecutive value references, [`crate::model::
//!   ModelInfo::real_array`]) are one FMI 3.0 variable `q` with a `<Dimension start="7"/>`,
//!   whose value reference is its first element's; a get or set of it reads or writes its
//!   seven values, and `nValues` must be the total of the variables asked for.
//! - **Types.** Real is Float64, Integer Int32, Enumeration Int64 (as FMI 3.0 types them),
//!   Boolean a one-byte C `bool` (checked to be 0 or 1), String as before. The FMU has no
//!   variables of the other types (Float32, the other integers, Binary, Clock): a get or set
//!   of any value reference of those types is refused, naming the type; one of no value
//!   references succeeds, as the standard asks.
//! - **No event mode, no clocks.** The FMUs declare `hasEventMode="false"` and no clocks:
//!   a skip or the release is an event inside the model's own fixed internal steps, not one
//!   the importer must handle (the master reads them as outputs, `water.skips`,
//!   `planner.released`). `eventModeUsed = true` is refused at instantiation; fmi3DoStep
//!   never asks for event handling, never returns early and never asks to terminate.
//! - The logger is FMI 3.0's (not variadic, no instance name: the message starts with it).

use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

use super::ffi::*;
use crate::export::{
    self as e, Callback, Instance, Logger, Mode, Refusal, Ty, allowed, c_slice, c_slice_mut, c_str,
    refuse, with_instance,
};
use crate::ffi::fmi2OK;
use crate::model::{Context, Kind, LOG_CATEGORIES, Model, ModelInfo, Value, Variable};

/// An FMI 3.0 variable's type as the get/set functions name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty3 {
    Float64,
    Int32,
    /// An enumeration (FMI 3.0 reads and writes them as Int64).
    Int64,
    Boolean,
    String,
}

impl Ty3 {
    pub fn of(kind: &Kind) -> Ty3 {
        match kind {
            Kind::Real { .. } => Ty3::Float64,
            Kind::Integer { .. } => Ty3::Int32,
            Kind::Enumeration { .. } => Ty3::Int64,
            Kind::Boolean { .. } => Ty3::Boolean,
            Kind::String { .. } => Ty3::String,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Ty3::Float64 => "Float64",
            Ty3::Int32 => "Int32",
            Ty3::Int64 => "Int64 (an Enumeration)",
            Ty3::Boolean => "Boolean",
            Ty3::String => "String",
        }
    }

    /// The FMI 2.0 glue's type of the elements.
    fn scalar(self) -> Ty {
        match self {
            Ty3::Float64 => Ty::Real,
            Ty3::Int32 | Ty3::Int64 => Ty::Integer,
            Ty3::Boolean => Ty::Boolean,
            Ty3::String => Ty::String,
        }
    }
}

/// One FMI 3.0 variable as the glue looks it up by its value reference.
#[derive(Debug, Clone)]
pub struct Slot {
    pub name: String,
    pub ty: Ty3,
    /// Its elements are the table's value references `vr..vr + len`.
    pub len: u32,
    /// The independent variable (FMI 3.0 asks for exactly one): the instance's time, not a
    /// value of the table.
    pub time: bool,
}

/// The value reference of the independent variable `time`: the first after the table's.
pub fn time_vr(info: &ModelInfo) -> u32 {
    info.variables.iter().map(|v| v.vr + 1).max().unwrap_or(0)
}

/// One FMI 3.0 variable of a model's table: a scalar, or the elements `name[1]`..`name[n]`
/// of an array (consecutive value references, one causality, variability, type and unit).
#[derive(Debug, Clone)]
pub struct Group<'a> {
    pub name: String,
    pub elements: Vec<&'a Variable>,
    pub array: bool,
}

impl Group<'_> {
    /// The FMI 3.0 value reference: the first element's.
    pub fn vr(&self) -> u32 {
        self.elements[0].vr
    }
}

/// `base` if `name` is `base[k]`.
fn element_of(name: &str, k: usize) -> Option<&str> {
    name.strip_suffix(&format!("[{k}]"))
}

/// Whether `b` can be an element of the same array as `a`.
fn same_kind(a: &Variable, b: &Variable) -> bool {
    let unit = |v: &Variable| match &v.kind {
        Kind::Real { unit, .. } => Some(unit.clone()),
        _ => None,
    };
    a.causality == b.causality
        && a.variability == b.variability
        && a.initial == b.initial
        && Ty3::of(&a.kind) == Ty3::of(&b.kind)
        && unit(a) == unit(b)
}

/// The table's variables as FMI 3.0 variables, in the table's order: the FMI 2.0 table's
/// `x[1]`..`x[n]` become one array `x` (the description writer and the glue both use this,
/// so they cannot disagree).
pub fn groups(info: &ModelInfo) -> Vec<Group<'_>> {
    let vars = &info.variables;
    let mut out = Vec::new();
    let mut i = 0;
    while i < vars.len() {
        let v = &vars[i];
        match element_of(&v.name, 1) {
            Some(base) => {
                let mut j = i + 1;
                while j < vars.len()
                    && element_of(&vars[j].name, j - i + 1) == Some(base)
                    && vars[j].vr == v.vr + (j - i) as u32
                    && same_kind(v, &vars[j])
                {
                    j += 1;
                }
                out.push(Group {
                    name: base.to_string(),
                    elements: vars[i..j].iter().collect(),
                    array: true,
                });
                i = j;
            }
            None => {
                out.push(Group {
                    name: v.name.clone(),
                    elements: vec![v],
                    array: false,
                });
                i += 1;
            }
        }
    }
    out
}

/// Each FMI 3.0 value reference's variable, indexed by value reference.
pub(crate) fn slots(info: &ModelInfo) -> Vec<Option<Slot>> {
    let n = info
        .variables
        .iter()
        .map(|v| v.vr as usize + 1)
        .max()
        .unwrap_or(0);
    let mut slots = vec![None; n + 1];
    for g in groups(info) {
        slots[g.vr() as usize] = Some(Slot {
            name: g.name.clone(),
            ty: Ty3::of(&g.elements[0].kind),
            len: g.elements.len() as u32,
            time: false,
        });
    }
    slots[time_vr(info) as usize] = Some(Slot {
        name: "time".to_string(),
        ty: Ty3::Float64,
        len: 1,
        time: true,
    });
    slots
}

/// A state's name in FMI 3.0's words.
pub(crate) fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Instantiated => "Instantiated",
        Mode::InitializationMode => "Initialization Mode",
        Mode::StepComplete => "Step Mode",
        Mode::StepFailed => "Step Mode after a discarded step",
        Mode::Terminated => "Terminated",
        Mode::Error => "error",
        Mode::Fatal => "fatal",
    }
}

/// The FMI 3.0 name of a function the two glues share (the FMI 2.0 glue logs its own).
pub(crate) fn function_name(fmi2: &str) -> &str {
    match fmi2 {
        "fmi2SetDebugLogging" => "fmi3SetDebugLogging",
        "fmi2Terminate" => "fmi3Terminate",
        "fmi2Reset" => "fmi3Reset",
        "fmi2GetFMUstate" => "fmi3GetFMUState",
        "fmi2SetFMUstate" => "fmi3SetFMUState",
        "fmi2FreeFMUstate" => "fmi3FreeFMUState",
        "fmi2SerializedFMUstateSize" => "fmi3SerializedFMUStateSize",
        "fmi2SerializeFMUstate" => "fmi3SerializeFMUState",
        "fmi2DeSerializeFMUstate" => "fmi3DeserializeFMUState",
        other => other,
    }
}

/// A C `bool` from the host: 0 or 1, anything else refused (naming the argument).
fn boolean(x: u8, what: &str) -> Result<bool, Refusal> {
    match x {
        0 => Ok(false),
        1 => Ok(true),
        other => refuse(format!(
            "{what} = {other} refused: an fmi3Boolean is 0 (false) or 1 (true)"
        )),
    }
}

/// The resource context from FMI 3.0's resourcePath: a native path of the `resources`
/// folder (with a trailing separator), or NULL when the FMU has none.
fn resource_context(name: &str, path: Option<String>) -> Context {
    let folder = path
        .map(std::path::PathBuf::from)
        .ok_or_else(|| "resourcePath is NULL".to_string());
    e::context_of(name, folder)
}

pub fn version() -> *const c_char {
    c"3.0".as_ptr()
}

fn logger(
    name: &Option<String>,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
    on: u8,
) -> Logger {
    Logger {
        callback: Callback::Fmi3(log),
        env,
        name: CString::new(
            name.clone()
                .unwrap_or_else(|| "(null)".into())
                .replace('\0', " "),
        )
        .unwrap_or_default(),
        on: on != 0,
        enabled: [true; LOG_CATEGORIES.len()],
    }
}

/// fmi3InstantiateCoSimulation.
///
/// # Safety
/// Arguments as the FMI 3.0 standard defines them (strings NUL-terminated or null).
#[allow(clippy::too_many_arguments)] // the standard's signature
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate: *const fmi3ValueReference,
    _n_required_intermediate: usize,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: strings from the host, NUL-terminated or null (`c_str` takes null).
        let (name, token, path) =
            unsafe { (c_str(instance_name), c_str(token), c_str(resource_path)) };
        let logger = logger(&name, env, log, logging_on);
        if event_mode_used != 0 {
            logger.log(
                fmi3Error,
                "logStatusError",
                "fmi3InstantiateCoSimulation: eventModeUsed refused: this FMU has no event \
                 mode (hasEventMode=\"false\"; its events happen inside fmi3DoStep)",
            );
            return std::ptr::null_mut();
        }
        // intermediate update is not provided (providesIntermediateUpdate="false"): the
        // callback is never called, and the required intermediate variables are not needed
        match e::create::<M>(
            "fmi3InstantiateCoSimulation",
            name,
            token,
            |name| resource_context(name, path),
            logger,
            true,
        ) {
            Some(inst) => Box::into_raw(inst) as fmi3Instance,
            None => std::ptr::null_mut(),
        }
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// fmi3InstantiateModelExchange and fmi3InstantiateScheduledExecution: refused (logged
/// through the host's logger), NULL.
///
/// # Safety
/// `instance_name` NUL-terminated or null.
pub unsafe fn instantiate_other<M: Model>(
    function: &str,
    instance_name: fmi3String,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the host's string, NUL-terminated or null.
        let name = unsafe { c_str(instance_name) };
        logger(&name, env, log, 1).log(
            fmi3Error,
            "logStatusError",
            &format!(
                "{function}: refused: {} is a Co-Simulation FMU only",
                M::info().model_identifier
            ),
        );
    }));
    std::ptr::null_mut()
}

/// # Safety
/// See [`with_instance`]; `categories` valid for `n` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi3Instance,
    on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    if on > 1 {
        // SAFETY: `c` is null or a live instance of this `M` (the contract).
        return unsafe {
            with_instance::<M>(c, "fmi3SetDebugLogging", allowed::ALIVE, |_| {
                boolean(on, "loggingOn").map(|_| fmi2OK)
            })
        };
    }
    // SAFETY: the contract, which is the FMI 2.0 glue's (the same instance and arrays).
    unsafe { e::set_debug_logging::<M>(c, on.into(), n, categories) }
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    _tolerance: fmi3Float64,
    start: fmi3Float64,
    stop_defined: fmi3Boolean,
    stop: fmi3Float64,
) -> fmi3Status {
    // SAFETY: `c` is null or a live instance of this `M` (the contract).
    unsafe {
        with_instance::<M>(
            c,
            "fmi3EnterInitializationMode",
            allowed::ENTER_INIT,
            |inst| {
                boolean(tolerance_defined, "toleranceDefined")?;
                let stop_defined = boolean(stop_defined, "stopTimeDefined")?;
                e::setup(inst, start, stop_defined, stop)?;
                e::enter_initialization(inst);
                Ok(fmi3OK)
            },
        )
    }
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: `c` is null or a live instance of this `M` (the contract).
    unsafe {
        with_instance::<M>(
            c,
            "fmi3ExitInitializationMode",
            allowed::EXIT_INIT,
            e::exit_initialization,
        )
    }
}

/// fmi3DoStep: the FMI 2.0 glue's step; never an event, an early return or a request to
/// terminate; `lastSuccessfulTime` the instance's time after the call.
///
/// # Safety
/// See [`with_instance`]; the four out-pointers writable.
#[allow(clippy::too_many_arguments)] // the standard's signature
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: fmi3Float64,
    h: fmi3Float64,
    no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: `c` is null or a live instance of this `M` (the contract); the out-pointers
    // are checked for null and writable (the contract).
    unsafe {
        with_instance::<M>(c, "fmi3DoStep", allowed::DO_STEP, |inst| {
            if event_handling_needed.is_null()
                || terminate.is_null()
                || early_return.is_null()
                || last_successful_time.is_null()
            {
                return refuse(
                    "eventHandlingNeeded, terminateSimulation, earlyReturn and \
                     lastSuccessfulTime must not be NULL",
                );
            }
            boolean(no_set_prior, "noSetFMUStatePriorToCurrentPoint")?;
            let status = e::step(inst, t, h);
            *event_handling_needed = fmi3False;
            *terminate = fmi3False;
            *early_return = fmi3False;
            *last_successful_time = inst.time;
            status
        })
    }
}

/// The values the variables `vrs` of type `ty` hold in all, or why one cannot be read as one.
fn count<M: Model>(inst: &Instance<M>, vrs: &[u32], ty: Ty3) -> Result<usize, Refusal> {
    let mut total = 0usize;
    for &vr in vrs {
        match inst.arrays.get(vr as usize) {
            Some(Some(s)) if s.ty == ty => total += s.len as usize,
            Some(Some(s)) => {
                return refuse(format!(
                    "value reference {vr} (`{}`) is a {}, not a {}",
                    s.name,
                    s.ty.name(),
                    ty.name()
                ));
            }
            _ => {
                let hint = match inst.info.by_vr(vr) {
                    Some(v) => format!(
                        " (it is element {} of an array: FMI 3.0 refers to an array by its \
                         first element's value reference)",
                        v.name
                    ),
                    None => String::new(),
                };
                return refuse(format!("unknown value reference {vr}{hint}"));
            }
        }
    }
    Ok(total)
}

/// That `n_values` is what the variables hold.
fn check_count(n_values: usize, nvr: usize, total: usize) -> Result<(), Refusal> {
    if n_values == total {
        Ok(())
    } else {
        refuse(format!(
            "nValues is {n_values}, but the {nvr} variables asked for hold {total} values"
        ))
    }
}

/// fmi3GetFloat64, GetInt32, GetInt64, GetBoolean: every element of each variable in turn.
///
/// # Safety
/// See [`with_instance`]; `vr` valid for `nvr` elements, `out` for `n_values`.
unsafe fn get<M: Model, T>(
    c: fmi3Instance,
    (function, ty): (&'static str, Ty3),
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut T,
    n_values: usize,
    conv: impl Fn(&Value) -> Option<T>,
) -> fmi3Status {
    // SAFETY: `c` is null or a live instance of this `M` (the contract); `vr` and `out` hold
    // `nvr` and `n_values` elements (the contract; `c_slice` refuses null unless empty).
    unsafe {
        with_instance::<M>(c, function, allowed::GET, |inst| {
            let vrs = c_slice(vr, nvr, "valueReferences")?;
            let out = c_slice_mut(out, n_values, "values")?;
            let total = count(inst, vrs, ty)?;
            check_count(n_values, nvr, total)?;
            inst.refresh_outputs()?;
            let mut k = 0;
            for &vr in vrs {
                let slot = inst.arrays[vr as usize].as_ref();
                if slot.is_some_and(|s| s.time) {
                    let Some(x) = conv(&Value::Real(inst.time)) else {
                        return refuse("internal: the time is not a Float64");
                    };
                    out[k] = x;
                    k += 1;
                    continue;
                }
                let len = slot.map_or(0, |s| s.len);
                for e in 0..len {
                    let Some(x) = conv(inst.values.get(vr + e)) else {
                        return refuse("internal: stored value has the wrong type");
                    };
                    out[k] = x;
                    k += 1;
                }
            }
            Ok(fmi3OK)
        })
    }
}

/// fmi3SetFloat64, SetInt32, SetInt64, SetBoolean, SetString: each value converted and
/// checked (type, causality and variability in this state, range) before any is stored.
///
/// # Safety
/// See [`with_instance`]; `vr` valid for `nvr` elements, `values` for `n_values`.
unsafe fn set<M: Model, T: Copy>(
    c: fmi3Instance,
    (function, ty): (&'static str, Ty3),
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
    conv: impl Fn(T) -> Result<Value, Refusal>,
) -> fmi3Status {
    // SAFETY: as in [`get`], with `values` read only.
    unsafe {
        with_instance::<M>(c, function, allowed::SET, |inst| {
            let vrs = c_slice(vr, nvr, "valueReferences")?;
            let vals = c_slice(values, n_values, "values")?;
            if let Some(vr) = vrs.iter().find(|vr| {
                inst.arrays
                    .get(**vr as usize)
                    .is_some_and(|s| s.as_ref().is_some_and(|s| s.time))
            }) {
                return refuse(format!(
                    "value reference {vr} is `time`, the independent variable: it cannot be set"
                ));
            }
            let total = count(inst, vrs, ty)?;
            check_count(n_values, nvr, total)?;
            let mut staged = std::mem::take(&mut inst.staged);
            staged.clear();
            let mut k = 0;
            let mut checked = || -> Result<(), Refusal> {
                for &vr in vrs {
                    let len = inst.arrays[vr as usize].as_ref().map_or(0, |s| s.len);
                    for e in 0..len {
                        let x = conv(vals[k])?;
                        inst.check_value(vr + e, ty.scalar(), &x)?;
                        staged.push(x);
                        k += 1;
                    }
                }
                Ok(())
            };
            let result = checked();
            if result.is_ok() {
                let mut it = staged.drain(..);
                for &vr in vrs {
                    let len = inst.arrays[vr as usize].as_ref().map_or(0, |s| s.len);
                    for e in 0..len {
                        if let Some(x) = it.next() {
                            inst.values.put(vr + e, x);
                        }
                    }
                }
                drop(it);
                inst.mark_inputs_changed();
            }
            inst.staged = staged;
            result.map(|()| fmi3OK)
        })
    }
}

/// # Safety
/// See [`get`].
pub unsafe fn get_float64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`get`]'s.
    unsafe {
        get::<M, f64>(
            c,
            ("fmi3GetFloat64", Ty3::Float64),
            vr,
            nvr,
            out,
            n,
            |v| match v {
                Value::Real(x) => Some(*x),
                _ => None,
            },
        )
    }
}

/// # Safety
/// See [`get`].
pub unsafe fn get_int32<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut fmi3Int32,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`get`]'s.
    unsafe {
        get::<M, i32>(
            c,
            ("fmi3GetInt32", Ty3::Int32),
            vr,
            nvr,
            out,
            n,
            |v| match v {
                Value::Integer(x) => Some(*x),
                _ => None,
            },
        )
    }
}

/// # Safety
/// See [`get`].
pub unsafe fn get_int64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut fmi3Int64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`get`]'s.
    unsafe {
        get::<M, i64>(
            c,
            ("fmi3GetInt64", Ty3::Int64),
            vr,
            nvr,
            out,
            n,
            |v| match v {
                Value::Integer(x) => Some(i64::from(*x)),
                _ => None,
            },
        )
    }
}

/// # Safety
/// See [`get`].
pub unsafe fn get_boolean<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut fmi3Boolean,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`get`]'s.
    unsafe {
        get::<M, u8>(
            c,
            ("fmi3GetBoolean", Ty3::Boolean),
            vr,
            nvr,
            out,
            n,
            |v| match v {
                Value::Boolean(x) => Some(u8::from(*x)),
                _ => None,
            },
        )
    }
}

/// fmi3GetString: the pointers stay valid until the next fmi3GetString on the instance.
///
/// # Safety
/// See [`get`].
pub unsafe fn get_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut fmi3String,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: as in [`get`].
    unsafe {
        with_instance::<M>(c, "fmi3GetString", allowed::GET, |inst| {
            let vrs = c_slice(vr, nvr, "valueReferences")?;
            let out = c_slice_mut(out, n_values, "values")?;
            let total = count(inst, vrs, Ty3::String)?;
            check_count(n_values, nvr, total)?;
            inst.refresh_outputs()?;
            let mut strings = Vec::with_capacity(total);
            for &vr in vrs {
                let len = inst.arrays[vr as usize].as_ref().map_or(0, |s| s.len);
                for e in 0..len {
                    let Value::String(s) = inst.values.get(vr + e) else {
                        return refuse("internal: stored value has the wrong type");
                    };
                    strings.push(CString::new(s.replace('\0', " ")).unwrap_or_default());
                }
            }
            inst.strings = strings;
            for (o, s) in out.iter_mut().zip(&inst.strings) {
                *o = s.as_ptr();
            }
            Ok(fmi3OK)
        })
    }
}

/// # Safety
/// See [`set`].
pub unsafe fn set_float64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`set`]'s.
    unsafe {
        set::<M, f64>(
            c,
            ("fmi3SetFloat64", Ty3::Float64),
            vr,
            nvr,
            values,
            n,
            |x| Ok(Value::Real(x)),
        )
    }
}

/// # Safety
/// See [`set`].
pub unsafe fn set_int32<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int32,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`set`]'s.
    unsafe {
        set::<M, i32>(c, ("fmi3SetInt32", Ty3::Int32), vr, nvr, values, n, |x| {
            Ok(Value::Integer(x))
        })
    }
}

/// # Safety
/// See [`set`].
pub unsafe fn set_int64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`set`]'s.
    unsafe {
        set::<M, i64>(c, ("fmi3SetInt64", Ty3::Int64), vr, nvr, values, n, |x| {
            i32::try_from(x)
                .map(Value::Integer)
                .or_else(|_| refuse(format!("{x} is not an item of the enumeration")))
        })
    }
}

/// # Safety
/// See [`set`].
pub unsafe fn set_boolean<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Boolean,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`set`]'s.
    unsafe {
        set::<M, u8>(
            c,
            ("fmi3SetBoolean", Ty3::Boolean),
            vr,
            nvr,
            values,
            n,
            |x| boolean(x, "a value").map(Value::Boolean),
        )
    }
}

/// # Safety
/// See [`set`]; each string NUL-terminated.
pub unsafe fn set_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3String,
    n: usize,
) -> fmi3Status {
    // SAFETY: the contract, [`set`]'s; each non-null string is NUL-terminated (the contract).
    unsafe {
        set::<M, fmi3String>(c, ("fmi3SetString", Ty3::String), vr, nvr, values, n, |s| {
            if s.is_null() {
                return refuse("a string value is NULL");
            }
            // non-null, NUL-terminated (the contract; this closure runs inside the unsafe
            // block above)
            let s = CStr::from_ptr(s);
            Ok(Value::String(s.to_string_lossy().into_owned()))
        })
    }
}

/// A get or set of a type this FMU has no variables of (Float32, the other integer types,
/// Binary, Clock): of no value reference, nothing to do; of any, refused naming it.
///
/// # Safety
/// See [`with_instance`]; `vr` valid for `nvr` elements.
pub unsafe fn no_such_type<M: Model>(
    c: fmi3Instance,
    function: &'static str,
    type_name: &str,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    // SAFETY: `c` is null or a live instance of this `M`; `vr` holds `nvr` elements (the
    // contract; `c_slice` refuses null unless empty).
    unsafe {
        // where the standard allows a get or a set at all, whatever the type
        let modes = if function.starts_with("fmi3Get") {
            allowed::GET
        } else {
            allowed::SET
        };
        with_instance::<M>(c, function, modes, |inst| {
            let vrs = c_slice(vr, nvr, "valueReferences")?;
            match vrs.first() {
                None => Ok(fmi3OK),
                Some(vr) => {
                    let what = match inst.arrays.get(*vr as usize) {
                        Some(Some(s)) => format!("is `{}`, a {}", s.name, s.ty.name()),
                        _ => "is unknown".to_string(),
                    };
                    refuse(format!(
                        "value reference {vr} {what}: this FMU has no {type_name} variables"
                    ))
                }
            }
        })
    }
}

/// Writes the FMI 3.0 model description XML into `buf` (NUL-terminated if it fits) and
/// returns its length without the NUL, as [`e::model_description_xml`] does for FMI 2.0.
///
/// # Safety
/// `buf` null or valid for `size` bytes.
pub unsafe fn model_description_xml<M: Model>(buf: *mut c_char, size: usize) -> usize {
    // SAFETY: the caller's contract.
    unsafe { e::write_description(|| super::description::of(&M::info()).to_xml(), buf, size) }
}
