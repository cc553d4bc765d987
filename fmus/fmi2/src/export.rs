//! Export glue: serves a safe [`Model`] as the 34 `fmi2*` C functions of a Co-Simulation FMU
//! (25 common + 9 Co-Simulation; FMI 2.0 has no more for CS). [`crate::export_fmu!`] emits the
//! symbols, each a one-line call into the generic functions here.
//!
//! What every entry point does, in the manner of the Modelica Reference FMUs:
//! - null-checks the instance and checks a magic word (a freed or foreign pointer is refused,
//!   as far as that can be detected);
//! - checks the call against the FMI 2.0 Co-Simulation state machine (instantiated,
//!   initialisation mode, step complete, step failed, terminated, error, fatal);
//! - checks every pointer, value reference, type, causality/variability and value (finite,
//!   inside the variable's range, a valid enumeration item) before changing anything, so a
//!   refused call changes nothing;
//! - runs the model inside `catch_unwind`: a panic becomes fmi2Fatal, never an unwind into C;
//! - logs every refused call through the host's logger with the instance name, the function,
//!   the reason and a category (`logStatusError`, ...).
//!
//! Refused arguments return fmi2Error and leave the instance as it was (a host that carries on
//! loses nothing); a model failure inside fmi2DoStep moves to the error state (or to step
//! failed for fmi2Discard) as the standard says.

#![allow(non_upper_case_globals)] // the FMI status names are the standard's

use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

use serde::{Deserialize, Serialize};

use crate::ffi::*;
use crate::model::{
    Context, EventLog, Kind, LOG_CATEGORIES, Model, ModelError, ModelInfo, Value, Values,
};
use crate::uri::file_uri_to_path;

/// FMI 2.0 Co-Simulation states (FMI 2.0.4, section 4.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Instantiated => "instantiated",
            Mode::InitializationMode => "initializationMode",
            Mode::StepComplete => "stepComplete",
            Mode::StepFailed => "stepFailed",
            Mode::Terminated => "terminated",
            Mode::Error => "error",
            Mode::Fatal => "fatal",
        }
    }
}

use Mode::*;

/// Where each function may be called (the state machine; fmi2Instantiate is "start").
pub mod allowed {
    use super::Mode::{self, *};
    pub const ALIVE: &[Mode] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    pub const GET: &[Mode] = &[
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    pub const SET: &[Mode] = &[Instantiated, InitializationMode, StepComplete];
    pub const SETUP: &[Mode] = &[Instantiated];
    pub const ENTER_INIT: &[Mode] = &[Instantiated];
    pub const EXIT_INIT: &[Mode] = &[InitializationMode];
    pub const DO_STEP: &[Mode] = &[StepComplete];
    pub const TERMINATE: &[Mode] = &[StepComplete, StepFailed];
    pub const GET_STATE: &[Mode] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
    ];
    pub const STATUS: &[Mode] = &[StepComplete, StepFailed, Terminated];
}

const MAGIC: u64 = 0x534b_4950_464d_5532; // "SKIPFMU2"

/// An FMI variable type as the get/set functions name it (an Enumeration is an Integer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ty {
    Real,
    Integer,
    Boolean,
    String,
}

impl Ty {
    pub(crate) fn of(kind: &Kind) -> Ty {
        match kind {
            Kind::Real { .. } => Ty::Real,
            Kind::Integer { .. } | Kind::Enumeration { .. } => Ty::Integer,
            Kind::Boolean { .. } => Ty::Boolean,
            Kind::String { .. } => Ty::String,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Ty::Real => "Real",
            Ty::Integer => "Integer",
            Ty::Boolean => "Boolean",
            Ty::String => "String",
        }
    }
}

/// The tag every live instance of model `M` carries in its first word: derived from the
/// model's type (its `TypeId`, which differs between models and between builds of different
/// crate versions) and the instance's size, so that one FMU's instance handed to another
/// FMU's functions is refused instead of read with the wrong layout. Never 0 (a freed
/// instance's tag).
fn tag<M: Model>() -> u64 {
    use std::hash::{Hash, Hasher};
    /// FNV-1a over what TypeId feeds it, a word at a time (no allocation; every FMI call
    /// checks its instance's tag, and the byte-wise loop over TypeId's 16 bytes was 9 % of
    /// a run of water.fmu).
    struct Fnv(u64);
    impl Hasher for Fnv {
        fn finish(&self) -> u64 {
            self.0
        }
        fn write(&mut self, bytes: &[u8]) {
            self.0 = crate::fnv1a(self.0, bytes);
        }
        fn write_u64(&mut self, x: u64) {
            const PRIME: u64 = 0x0000_0100_0000_01b3;
            self.0 = (self.0 ^ x).wrapping_mul(PRIME);
        }
        fn write_u128(&mut self, x: u128) {
            self.write_u64(x as u64);
            self.write_u64((x >> 64) as u64);
        }
        fn write_usize(&mut self, x: usize) {
            self.write_u64(x as u64);
        }
    }
    let mut h = Fnv(MAGIC);
    std::any::TypeId::of::<M>().hash(&mut h);
    (std::mem::size_of::<Instance<M>>() as u64).hash(&mut h);
    h.finish().max(1)
}

/// The instances with a call in progress on this thread, innermost last: a callback that
/// calls back into the same instance is refused (and reported by the outer call), and one
/// that frees it has the free deferred until the outer call returns.
mod active {
    use std::cell::RefCell;

    struct Call {
        instance: usize,
        reentered: Option<&'static str>,
        free: bool,
    }

    thread_local! {
        static CALLS: RefCell<Vec<Call>> = const { RefCell::new(Vec::new()) };
    }

    /// Starts a call of `function` on `instance`; `Err` if one is already in progress
    /// (re-entry), which is recorded for the outer call to report.
    pub fn enter(instance: usize, function: &'static str) -> Result<(), ()> {
        CALLS.with_borrow_mut(|calls| {
            if let Some(c) = calls.iter_mut().find(|c| c.instance == instance) {
                c.reentered = Some(function);
                return Err(());
            }
            calls.push(Call {
                instance,
                reentered: None,
                free: false,
            });
            Ok(())
        })
    }

    /// The function that re-entered the call in progress on `instance`, once.
    pub fn take_reentry(instance: usize) -> Option<&'static str> {
        CALLS.with_borrow_mut(|calls| {
            calls
                .iter_mut()
                .rfind(|c| c.instance == instance)
                .and_then(|c| c.reentered.take())
        })
    }

    /// Ends the call; whether a free was asked during it.
    pub fn leave(instance: usize) -> bool {
        CALLS.with_borrow_mut(
            |calls| match calls.iter().rposition(|c| c.instance == instance) {
                Some(i) => calls.remove(i).free,
                None => false,
            },
        )
    }

    /// fmi2FreeInstance while a call on `instance` is in progress: deferred (true) or not.
    pub fn defer_free(instance: usize) -> bool {
        CALLS.with_borrow_mut(
            |calls| match calls.iter_mut().find(|c| c.instance == instance) {
                Some(c) => {
                    c.free = true;
                    true
                }
                None => false,
            },
        )
    }
}
const STATE_MAGIC: u64 = 0x534b_4950_5354_4154; // "SKIPSTAT"

/// The tag of model `M`'s saved states (fmi2GetFMUstate), distinct from its instances' and
/// from other models' states.
fn state_tag<M: Model>() -> u64 {
    (tag::<M>() ^ STATE_MAGIC).max(1)
}
const STATE_HEADER: &[u8] = b"skipsim-fmi2-state-v2\0";

/// The serialized state's checksum (FNV-1a: against corruption, not forgery; the restored
/// values are range-checked as well).
fn checksum(bytes: &[u8]) -> u64 {
    crate::fnv1a(crate::FNV_OFFSET, bytes)
}

/// The host's logging callback: FMI 2.0's (variadic, printf-style, with the instance name)
/// or FMI 3.0's (the message as it is).
#[derive(Clone, Copy)]
pub(crate) enum Callback {
    Fmi2(fmi2CallbackLogger),
    Fmi3(crate::fmi3::ffi::fmi3LogMessageCallback),
}

/// The host's logger and the instance's logging switches.
pub struct Logger {
    pub(crate) callback: Callback,
    pub(crate) env: fmi2ComponentEnvironment,
    pub(crate) name: CString,
    pub(crate) on: bool,
    pub(crate) enabled: [bool; LOG_CATEGORIES.len()],
}

impl Logger {
    fn category_index(category: &str) -> Option<usize> {
        LOG_CATEGORIES.iter().position(|(n, _)| *n == category)
    }

    /// Calls the host's logger. The message goes as the format string with every `%` doubled:
    /// a host that formats it (printf-style, as the standard says) and a host that shows the
    /// string as it is (ctypes callbacks, which cannot see variadic arguments) both show the
    /// text.
    pub fn log(&self, status: fmi2Status, category: &str, message: &str) {
        let important = status >= fmi2Warning;
        let wanted = self.on
            && (Self::category_index(category).is_some_and(|i| self.enabled[i])
                || self.enabled[LOG_CATEGORIES.len() - 1]);
        if !(important || wanted) {
            return;
        }
        match self.callback {
            Callback::Fmi2(None) | Callback::Fmi3(None) => {}
            Callback::Fmi2(Some(cb)) => {
                let text = message.replace('%', "%%").replace('\0', " ");
                let (Ok(msg), Ok(cat)) = (CString::new(text), CString::new(category)) else {
                    return;
                };
                // SAFETY: the host gave this function pointer for exactly this call
                // signature; every string is a valid NUL-terminated C string that outlives
                // the call.
                unsafe {
                    cb(
                        self.env,
                        self.name.as_ptr(),
                        status,
                        cat.as_ptr(),
                        msg.as_ptr(),
                    )
                };
            }
            Callback::Fmi3(Some(cb)) => {
                // FMI 3.0's logger is not printf-style, and it is not told the instance's
                // name: the message starts with it
                let text = format!("{}: {message}", self.name.to_string_lossy()).replace('\0', " ");
                let (Ok(msg), Ok(cat)) = (CString::new(text), CString::new(category)) else {
                    return;
                };
                // SAFETY: as above, FMI 3.0's signature (instanceEnvironment, status,
                // category, message).
                unsafe { cb(self.env, status, cat.as_ptr(), msg.as_ptr()) };
            }
        }
    }

    pub(crate) fn refuse(&self, function: &str, r: &Refusal) {
        let function = match self.callback {
            Callback::Fmi3(_) => crate::fmi3::export::function_name(function),
            Callback::Fmi2(_) => function,
        };
        let cat = match r.status {
            fmi2Warning => "logStatusWarning",
            fmi2Discard => "logStatusDiscard",
            fmi2Fatal => "logStatusFatal",
            _ => "logStatusError",
        };
        self.log(r.status, cat, &format!("{function}: {}", r.message));
    }
}

impl EventLog for Logger {
    fn event(&mut self, message: &str) {
        self.log(fmi2OK, "logEvents", message);
    }
}

/// A refused or failed call: the status to return and the reason to log.
#[derive(Debug)]
pub struct Refusal {
    pub status: fmi2Status,
    pub message: String,
}

pub(crate) fn refuse<T>(message: impl Into<String>) -> Result<T, Refusal> {
    Err(Refusal {
        status: fmi2Error,
        message: message.into(),
    })
}

/// One instance: what fmi2Component points to. `repr(C)` keeps the tag the first word
/// whatever the model.
#[repr(C)]
pub struct Instance<M: Model> {
    magic: u64,
    logger: Logger,
    pub(crate) info: ModelInfo,
    ctx: Context,
    mode: Mode,
    pub(crate) time: f64,
    stop_time: Option<f64>,
    model: M,
    pub(crate) values: Values,
    outputs_stale: bool,
    /// Backing store of the pointers the last fmi2GetString returned.
    pub(crate) strings: Vec<CString>,
    /// Each value reference's type (`None`: no variable), compact, for the getters' check of
    /// every value (the variables themselves are large and spread over memory).
    types: Vec<Option<Ty>>,
    /// A setter's converted values, checked before any is stored; kept between calls, so a
    /// setter converts each value once and allocates only when a call sets more values than
    /// any before it.
    pub(crate) staged: Vec<Value>,
    /// FMI 3.0 instances: each FMI 3.0 value reference's variable (its elements' value
    /// references are it and the `len - 1` after it); empty for FMI 2.0 instances.
    pub(crate) arrays: Vec<Option<crate::fmi3::export::Slot>>,
}

#[derive(Clone, Serialize, Deserialize)]
struct Snapshot<M> {
    mode: Mode,
    time: f64,
    stop_time: Option<f64>,
    model: M,
    values: Values,
    outputs_stale: bool,
}

#[repr(C)]
struct StateBox<M> {
    magic: u64,
    snap: Snapshot<M>,
    /// The encoded state from fmi2SerializedFMUstateSize, kept for the
    /// fmi2SerializeFMUstate that follows it (so a state is encoded once, not twice);
    /// cleared when the state is overwritten.
    encoded: std::cell::RefCell<Option<Vec<u8>>>,
}

impl<M: Model> StateBox<M> {
    fn new(snap: Snapshot<M>) -> StateBox<M> {
        StateBox {
            magic: state_tag::<M>(),
            snap,
            encoded: std::cell::RefCell::new(None),
        }
    }

    fn overwrite(&mut self, snap: Snapshot<M>) {
        self.snap = snap;
        self.encoded.get_mut().take();
    }
}

impl<M: Model> Instance<M> {
    /// Inputs or parameters were set: outputs are recomputed before they are next read.
    pub(crate) fn mark_inputs_changed(&mut self) {
        self.outputs_stale = true;
    }

    /// A state's name as this instance's standard calls it.
    pub(crate) fn mode_name(&self, mode: Mode) -> &'static str {
        match self.logger.callback {
            Callback::Fmi3(_) => crate::fmi3::export::mode_name(mode),
            Callback::Fmi2(_) => mode.name(),
        }
    }

    fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            mode: self.mode,
            time: self.time,
            stop_time: self.stop_time,
            model: self.model.clone(),
            values: self.values.clone(),
            outputs_stale: self.outputs_stale,
        }
    }

    fn restore(&mut self, s: Snapshot<M>) {
        self.mode = s.mode;
        self.time = s.time;
        self.stop_time = s.stop_time;
        self.model = s.model;
        self.values = s.values;
        self.outputs_stale = s.outputs_stale;
    }

    /// Recomputes outputs if inputs changed since they were last computed (only where the
    /// state machine allows calculation).
    pub(crate) fn refresh_outputs(&mut self) -> Result<(), Refusal> {
        if self.outputs_stale && matches!(self.mode, InitializationMode | StepComplete) {
            self.model
                .update_outputs(&mut self.values, self.time)
                .or_else(|e| refuse(format!("cannot compute outputs: {e}")))?;
            self.outputs_stale = false;
        }
        Ok(())
    }

    /// That `vr` is a variable of type `ty` (what a getter needs; [`Self::variable`] says why
    /// not).
    pub(crate) fn check_type(&self, vr: u32, ty: Ty) -> Result<(), Refusal> {
        match self.types.get(vr as usize) {
            Some(Some(t)) if *t == ty => Ok(()),
            _ => self.variable(vr, ty).map(drop),
        }
    }

    fn variable(&self, vr: u32, ty: Ty) -> Result<&crate::model::Variable, Refusal> {
        let Some(v) = self.info.by_vr(vr) else {
            return refuse(format!("unknown value reference {vr}"));
        };
        if Ty::of(&v.kind) != ty {
            return refuse(format!(
                "value reference {vr} (`{}`) is a {}, not a {}",
                v.name,
                v.kind.type_name(),
                ty.name()
            ));
        }
        Ok(v)
    }

    /// Checks a value for a variable before it is stored.
    pub(crate) fn check_value(&self, vr: u32, ty: Ty, value: &Value) -> Result<(), Refusal> {
        let v = self.variable(vr, ty)?;
        v.settable_in(self.mode).or_else(refuse)?;
        check_range(&self.info, v, value)
    }

    fn get_values(&mut self, ty: Ty, vrs: &[u32]) -> Result<Vec<Value>, Refusal> {
        self.refresh_outputs()?;
        vrs.iter()
            .map(|vr| {
                self.variable(*vr, ty)?;
                Ok(self.values.get(*vr).clone())
            })
            .collect()
    }
}

/// [`ModelInfo::check_value`] as a refusal (fmi2Error).
fn check_range(info: &ModelInfo, v: &crate::model::Variable, value: &Value) -> Result<(), Refusal> {
    info.check_value(v, value).or_else(refuse)
}

/// A snapshot decoded from bytes, checked like a fresh initialisation before it may replace
/// the instance's state: a restorable mode, finite times, every parameter and input present
/// with its variable's type and inside its declared range, and the model's own invariants.
/// Outputs are recomputed after a restore, so they are not checked here.
fn verify_snapshot<M: Model>(info: &ModelInfo, snap: &Snapshot<M>) -> Result<(), Refusal> {
    if !allowed::GET_STATE.contains(&snap.mode) {
        return refuse(format!(
            "the state's mode {} cannot be restored",
            snap.mode.name()
        ));
    }
    if !snap.time.is_finite() || snap.stop_time.is_some_and(|t| !t.is_finite()) {
        return refuse("the state's time is not a finite number");
    }
    for v in &info.variables {
        if !matches!(
            v.causality,
            crate::model::Causality::Parameter | crate::model::Causality::Input
        ) {
            continue;
        }
        let value = snap.values.get(v.vr);
        let type_ok = matches!(
            (&v.kind, value),
            (Kind::Real { .. }, Value::Real(_))
                | (
                    Kind::Integer { .. } | Kind::Enumeration { .. },
                    Value::Integer(_)
                )
                | (Kind::Boolean { .. }, Value::Boolean(_))
                | (Kind::String { .. }, Value::String(_))
        );
        if !type_ok {
            return refuse(format!(
                "the state's value of `{}` is not a {}",
                v.name,
                v.kind.type_name()
            ));
        }
        check_range(info, v, value).map_err(|r| Refusal {
            status: r.status,
            message: format!("the state is refused: {}", r.message),
        })?;
    }
    snap.model
        .check_state()
        .or_else(|e| refuse(format!("the state is refused: {e}")))
}

/// Runs `body` on the instance behind `c` if `function` is allowed in its state, catching
/// panics and logging refusals.
///
/// # Safety
/// `c` must be null or a pointer returned by [`instantiate`] for the same `M` and not freed.
pub(crate) unsafe fn with_instance<M: Model>(
    c: fmi2Component,
    function: &'static str,
    modes: &[Mode],
    body: impl FnOnce(&mut Instance<M>) -> Result<fmi2Status, Refusal>,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Error;
    }
    let p = c as *mut Instance<M>;
    if active::enter(p as usize, function).is_err() {
        // a callback of a call on this instance called back into it (the standard forbids
        // it): refused without touching the instance; the outer call logs it
        return fmi2Error;
    }
    // SAFETY: non-null and, by the contract above, a live Instance<M>. The tag is the first
    // field: another model's instance (another FMU's, or a freed one) fails the check before
    // anything else is read.
    if unsafe { (*p).magic } != tag::<M>() {
        active::leave(p as usize);
        return fmi2Error;
    }
    // SAFETY: as above; no other reference is live (re-entry is refused).
    let status = unsafe { run_on::<M>(p, function, modes, body) };
    if let Some(what) = active::take_reentry(p as usize) {
        // logged while the call is still active, so the logger cannot re-enter either
        // SAFETY: the call's body has returned; the instance is live (a free is deferred).
        let inst = unsafe { &mut *p };
        inst.logger.refuse(
            what,
            &Refusal {
                status: fmi2Error,
                message: format!(
                    "called from a callback during {function} on the same instance: refused \
                     (the standard forbids re-entrant calls)"
                ),
            },
        );
    }
    if active::leave(p as usize) {
        // fmi2FreeInstance from a callback during this call: done now that it returned
        // SAFETY: the tag was checked on entry; nothing refers to the instance any more.
        unsafe { free_now::<M>(p) };
    }
    status
}

/// The body of [`with_instance`] once the tag and re-entry were checked.
///
/// # Safety
/// `p` is a live `Instance<M>` with no other reference to it.
unsafe fn run_on<M: Model>(
    p: *mut Instance<M>,
    function: &'static str,
    modes: &[Mode],
    body: impl FnOnce(&mut Instance<M>) -> Result<fmi2Status, Refusal>,
) -> fmi2Status {
    // SAFETY: caller contract.
    let inst = unsafe { &mut *p };
    if !modes.contains(&inst.mode) {
        let r = Refusal {
            status: fmi2Error,
            message: format!(
                "not allowed in state {} (allowed in: {})",
                inst.mode_name(inst.mode),
                modes
                    .iter()
                    .map(|m| inst.mode_name(*m))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        inst.logger.refuse(function, &r);
        return r.status;
    }
    match catch_unwind(AssertUnwindSafe(|| body(inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(r)) => {
            // SAFETY: the closure has returned; no other reference to the instance is live.
            let inst = unsafe { &mut *p };
            inst.logger.refuse(function, &r);
            r.status
        }
        Err(payload) => {
            // SAFETY: as above.
            let inst = unsafe { &mut *p };
            inst.mode = Fatal;
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            let r = Refusal {
                status: fmi2Fatal,
                message: format!("internal error (panic): {what}; the instance is unusable"),
            };
            inst.logger.refuse(function, &r);
            fmi2Fatal
        }
    }
}

/// A slice from a C array; `n == 0` accepts a null pointer.
///
/// # Safety
/// If non-null, `ptr` must point to `n` readable elements.
pub(crate) unsafe fn c_slice<'a, T>(
    ptr: *const T,
    n: usize,
    what: &str,
) -> Result<&'a [T], Refusal> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return refuse(format!("{what} is NULL but its length is {n}"));
    }
    // SAFETY: caller contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// # Safety
/// If non-null, `ptr` must point to `n` writable elements.
pub(crate) unsafe fn c_slice_mut<'a, T>(
    ptr: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [T], Refusal> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return refuse(format!("{what} is NULL but its length is {n}"));
    }
    // SAFETY: caller contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// # Safety
/// `s` must be null or a NUL-terminated string.
pub(crate) unsafe fn c_str(s: fmi2String) -> Option<String> {
    if s.is_null() {
        None
    } else {
        // SAFETY: caller contract.
        Some(unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned())
    }
}

pub fn types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn version() -> *const c_char {
    c"2.0".as_ptr()
}

/// The resource context for a model from the URI the host passed.
fn resource_context(name: &str, uri: Option<String>) -> Context {
    let folder = match uri {
        None => Err("fmuResourceLocation is NULL".to_string()),
        Some(u) => file_uri_to_path(&u),
    };
    context_of(name, folder)
}

/// The resource context for a model from the folder the host named (FMI 2.0: its URI, FMI
/// 3.0: its path), or why there is none: the folder must exist.
pub(crate) fn context_of(name: &str, folder: Result<std::path::PathBuf, String>) -> Context {
    let (resources, resource_error) = match folder {
        Err(e) => (None, Some(e)),
        Ok(p) if p.is_dir() => (Some(p), None),
        Ok(p) => (
            None,
            Some(format!("resource folder {} does not exist", p.display())),
        ),
    };
    Context {
        instance_name: name.to_string(),
        resources,
        resource_error,
    }
}

/// fmi2Instantiate.
///
/// # Safety
/// Arguments as the FMI 2.0 standard defines them (strings NUL-terminated or null, `functions`
/// null or valid).
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null, and the host passes a valid struct.
    let cb = unsafe { *functions };
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: strings from the host, NUL-terminated or null.
        let name = unsafe { c_str(instance_name) };
        // SAFETY: as above, the host's GUID: NUL-terminated or null (`c_str` takes null).
        let guid = unsafe { c_str(guid) };
        // SAFETY: as above, the host's resource location: NUL-terminated or null.
        let uri = unsafe { c_str(resource_location) };
        let logger = Logger {
            callback: Callback::Fmi2(cb.logger),
            env: cb.componentEnvironment,
            name: CString::new(
                name.clone()
                    .unwrap_or_else(|| "(null)".into())
                    .replace('\0', " "),
            )
            .unwrap_or_default(),
            on: logging_on != fmi2False,
            enabled: [true; LOG_CATEGORIES.len()],
        };
        if fmu_type != fmi2CoSimulation {
            logger.log(
                fmi2Error,
                "logStatusError",
                &format!(
                    "fmi2Instantiate: fmuType {fmu_type} refused: {} is a Co-Simulation FMU \
                     only (fmi2CoSimulation = 1)",
                    M::info().model_identifier
                ),
            );
            return std::ptr::null_mut();
        }
        let Some(inst) = create::<M>(
            "fmi2Instantiate",
            name,
            guid,
            |name| resource_context(name, uri),
            logger,
            false,
        ) else {
            return std::ptr::null_mut();
        };
        Box::into_raw(inst) as fmi2Component
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// What fmi2Instantiate and fmi3InstantiateCoSimulation share once the host's arguments are
/// read: the instance name and the GUID (FMI 3.0: the instantiation token) checked, the model
/// created, the value store filled with the start values. A refusal is logged through
/// `logger` as `function`'s and gives `None`.
pub(crate) fn create<M: Model>(
    function: &str,
    name: Option<String>,
    guid: Option<String>,
    resources: impl FnOnce(&str) -> Context,
    logger: Logger,
    fmi3: bool,
) -> Option<Box<Instance<M>>> {
    let fail = |msg: String| {
        logger.log(fmi2Error, "logStatusError", &format!("{function}: {msg}"));
        None
    };
    let Some(name) = name else {
        return fail("instanceName is NULL".into());
    };
    if name.trim().is_empty() {
        return fail("instanceName is empty (the standard asks for a non-empty name)".into());
    }
    let info = M::info();
    let expected = info.guid();
    let what = if fmi3 { "instantiationToken" } else { "GUID" };
    match guid {
        Some(g) if g == expected => {}
        g => {
            return fail(format!(
                "{what} mismatch: this binary is {expected}, the host passed {} (the \
                 modelDescription.xml does not belong to this binary)",
                g.as_deref().unwrap_or("NULL")
            ));
        }
    }
    let ctx = resources(&name);
    let model = match M::instantiate(&ctx) {
        Ok(m) => m,
        Err(e) => return fail(e),
    };
    let values = info.start_values();
    let n_vr = info
        .variables
        .iter()
        .map(|v| v.vr as usize + 1)
        .max()
        .unwrap_or(0);
    let mut types = vec![None; n_vr];
    for v in &info.variables {
        types[v.vr as usize] = Some(Ty::of(&v.kind));
    }
    let arrays = if fmi3 {
        crate::fmi3::export::slots(&info)
    } else {
        Vec::new()
    };
    Some(Box::new(Instance {
        magic: tag::<M>(),
        logger,
        info,
        ctx,
        mode: Instantiated,
        time: 0.0,
        stop_time: None,
        model,
        values,
        outputs_stale: true,
        strings: Vec::new(),
        types,
        staged: Vec::new(),
        arrays,
    }))
}

/// fmi2FreeInstance; NULL, a freed instance and another model's instance are harmless
/// (refused by the tag). Called from a callback during a call on the same instance, the free
/// happens when that call returns.
///
/// # Safety
/// `c` null or from [`instantiate`] with the same `M`.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let p = c as *mut Instance<M>;
    // a call on it in progress (this is its callback): freed when that call returns; checked
    // first, without reading the instance
    if active::defer_free(p as usize) {
        return;
    }
    // SAFETY: caller contract; only the tag is read.
    if unsafe { (*p).magic } != tag::<M>() {
        return;
    }
    // SAFETY: tag checked, no call in progress on it.
    unsafe { free_now::<M>(p) };
}

/// Frees a tagged instance; its tag is cleared first so that a second free is caught (best
/// effort: the memory may be reused).
///
/// # Safety
/// `p` is a live `Instance<M>` nothing else refers to.
unsafe fn free_now<M: Model>(p: *mut Instance<M>) {
    // SAFETY: caller contract.
    unsafe {
        (*p).magic = 0;
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(p))));
    }
}

/// # Safety
/// See [`with_instance`]; `categories` valid for `n` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `categories` holds `n` strings, each NUL-terminated or null
    // (`c_slice` and `c_str` take null).
    unsafe {
        with_instance::<M>(c, "fmi2SetDebugLogging", allowed::ALIVE, |inst| {
            let cats = c_slice(categories, n, "categories")?;
            let mut enabled = [false; LOG_CATEGORIES.len()];
            for &cat in cats {
                let name = c_str(cat).unwrap_or_default();
                match Logger::category_index(&name) {
                    Some(i) => enabled[i] = true,
                    None => {
                        return refuse(format!(
                            "unknown log category `{name}` (known: {})",
                            LOG_CATEGORIES.map(|c| c.0).join(", ")
                        ));
                    }
                }
            }
            inst.logger.on = on != fmi2False;
            inst.logger.enabled = if cats.is_empty() {
                [true; LOG_CATEGORIES.len()]
            } else {
                enabled
            };
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe {
        with_instance::<M>(c, "fmi2SetupExperiment", allowed::SETUP, |inst| {
            setup(inst, start, stop_defined != fmi2False, stop)
        })
    }
}

/// The experiment's start and stop times, checked (fmi2SetupExperiment and
/// fmi3EnterInitializationMode).
pub(crate) fn setup<M: Model>(
    inst: &mut Instance<M>,
    start: f64,
    stop_defined: bool,
    stop: f64,
) -> Result<fmi2Status, Refusal> {
    if !start.is_finite() {
        return refuse(format!("startTime {start} is not finite"));
    }
    let stop = stop_defined.then_some(stop);
    if let Some(s) = stop
        && !(s.is_finite() && s >= start)
    {
        return refuse(format!(
            "stopTime {s} is not a finite time >= startTime {start}"
        ));
    }
    inst.time = start;
    inst.stop_time = stop;
    Ok(fmi2OK)
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe {
        with_instance::<M>(
            c,
            "fmi2EnterInitializationMode",
            allowed::ENTER_INIT,
            |inst| {
                enter_initialization(inst);
                Ok(fmi2OK)
            },
        )
    }
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe {
        with_instance::<M>(
            c,
            "fmi2ExitInitializationMode",
            allowed::EXIT_INIT,
            |inst| exit_initialization(inst),
        )
    }
}

/// Initialisation mode entered (fmi2EnterInitializationMode, fmi3EnterInitializationMode).
pub(crate) fn enter_initialization<M: Model>(inst: &mut Instance<M>) {
    inst.mode = InitializationMode;
    inst.outputs_stale = true;
}

/// Initialisation ended: the model checks its parameters and computes its outputs
/// (fmi2ExitInitializationMode, fmi3ExitInitializationMode).
pub(crate) fn exit_initialization<M: Model>(inst: &mut Instance<M>) -> Result<fmi2Status, Refusal> {
    // A refused parameter combination leaves the instance in initialisation mode, so
    // the host can correct it and try again.
    inst.model
        .exit_initialization(&inst.values, inst.time, &mut inst.logger)
        .or_else(|e| refuse(format!("initialisation refused: {e}")))?;
    inst.model
        .update_outputs(&mut inst.values, inst.time)
        .or_else(|e| refuse(format!("cannot compute initial outputs: {e}")))?;
    inst.outputs_stale = false;
    inst.mode = StepComplete;
    Ok(fmi2OK)
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe {
        with_instance::<M>(c, "fmi2Terminate", allowed::TERMINATE, |inst| {
            inst.mode = Terminated;
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe {
        with_instance::<M>(c, "fmi2Reset", allowed::ALIVE, |inst| {
            let model = M::instantiate(&inst.ctx)
                .or_else(|e| refuse(format!("cannot re-create the model: {e}")))?;
            inst.model = model;
            inst.values = inst.info.start_values();
            inst.mode = Instantiated;
            inst.time = 0.0;
            inst.stop_time = None;
            inst.outputs_stale = true;
            Ok(fmi2OK)
        })
    }
}

macro_rules! getter {
    ($fn_name:ident, $c_name:literal, $ty:expr, $c_ty:ty, $variant:ident, $conv:expr) => {
        /// # Safety
        /// See [`with_instance`]; arrays valid for `n` elements.
        pub unsafe fn $fn_name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            out: *mut $c_ty,
        ) -> fmi2Status {
            // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `vr` and `out` hold `n` elements (the contract; `c_slice`
            // and `c_slice_mut` refuse null unless `n` is 0).
            unsafe {
                with_instance::<M>(c, $c_name, allowed::GET, |inst| {
                    let vrs = c_slice(vr, n, "vr")?;
                    let out = c_slice_mut(out, n, "value")?;
                    // straight from the store into the host's array: no allocation per call
                    inst.refresh_outputs()?;
                    for (o, vr) in out.iter_mut().zip(vrs) {
                        inst.check_type(*vr, $ty)?;
                        let Value::$variant(x) = inst.values.get(*vr) else {
                            return refuse("internal: stored value has the wrong type");
                        };
                        *o = $conv(*x);
                    }
                    Ok(fmi2OK)
                })
            }
        }
    };
}

macro_rules! setter {
    ($fn_name:ident, $c_name:literal, $ty:expr, $c_ty:ty, $conv:expr) => {
        /// # Safety
        /// See [`with_instance`]; arrays valid for `n` elements.
        pub unsafe fn $fn_name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            n: usize,
            value: *const $c_ty,
        ) -> fmi2Status {
            // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `vr` and `value` hold `n` elements (the contract; `c_slice`
            // refuses null unless `n` is 0).
            unsafe {
                with_instance::<M>(c, $c_name, allowed::SET, |inst| {
                    let vrs = c_slice(vr, n, "vr")?;
                    let vals = c_slice(value, n, "value")?;
                    // each value converted once and checked before any is stored (a
                    // refused call changes nothing), staged in the instance's own buffer
                    let mut staged = std::mem::take(&mut inst.staged);
                    staged.clear();
                    for (r, v) in vrs.iter().zip(vals) {
                        let x = $conv(*v)?;
                        inst.check_value(*r, $ty, &x)?;
                        staged.push(x);
                    }
                    for (r, x) in vrs.iter().zip(staged.drain(..)) {
                        inst.values.put(*r, x);
                    }
                    inst.staged = staged;
                    inst.outputs_stale = true;
                    Ok(fmi2OK)
                })
            }
        }
    };
}

getter!(
    get_real,
    "fmi2GetReal",
    Ty::Real,
    fmi2Real,
    Real,
    |x: f64| x
);
getter!(
    get_integer,
    "fmi2GetInteger",
    Ty::Integer,
    fmi2Integer,
    Integer,
    |x: i32| x
);
getter!(
    get_boolean,
    "fmi2GetBoolean",
    Ty::Boolean,
    fmi2Boolean,
    Boolean,
    |x: bool| { if x { fmi2True } else { fmi2False } }
);
setter!(set_real, "fmi2SetReal", Ty::Real, fmi2Real, |x: f64| Ok::<
    _,
    Refusal,
>(
    Value::Real(x)
));
setter!(
    set_integer,
    "fmi2SetInteger",
    Ty::Integer,
    fmi2Integer,
    |x: i32| { Ok::<_, Refusal>(Value::Integer(x)) }
);
setter!(
    set_boolean,
    "fmi2SetBoolean",
    Ty::Boolean,
    fmi2Boolean,
    |x: i32| {
        match x {
            fmi2False => Ok(Value::Boolean(false)),
            fmi2True => Ok(Value::Boolean(true)),
            other => refuse(format!(
                "fmi2Boolean value {other} refused: fmi2True is 1 and fmi2False 0"
            )),
        }
    }
);
setter!(
    set_string,
    "fmi2SetString",
    Ty::String,
    fmi2String,
    |s: fmi2String| {
        if s.is_null() {
            return refuse("a string value is NULL");
        }
        // SAFETY: the host passes NUL-terminated strings (this closure is expanded inside the
        // setter's unsafe block).
        let s = CStr::from_ptr(s);
        s.to_str()
            .map(|t| Value::String(t.to_string()))
            .or_else(|_| refuse("a string value is not UTF-8"))
    }
);

/// fmi2GetString: the pointers stay valid until the next call on this instance.
///
/// # Safety
/// See [`with_instance`]; arrays valid for `n` elements.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `vr` and `value` hold `n` elements (`c_slice` refuses null).
    unsafe {
        with_instance::<M>(c, "fmi2GetString", allowed::GET, |inst| {
            let vrs = c_slice(vr, n, "vr")?;
            let out = c_slice_mut(out, n, "value")?;
            let values = inst.get_values(Ty::String, vrs)?;
            inst.strings = values
                .into_iter()
                .map(|v| match v {
                    Value::String(s) => CString::new(s.replace('\0', " ")).unwrap_or_default(),
                    _ => CString::default(),
                })
                .collect();
            for (o, s) in out.iter_mut().zip(&inst.strings) {
                *o = s.as_ptr();
            }
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// See [`with_instance`].
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe { with_instance::<M>(c, "fmi2DoStep", allowed::DO_STEP, |inst| step(inst, t, h)) }
}

/// A communication step from `t` by `h`, its arguments checked first (fmi2DoStep and
/// fmi3DoStep).
pub(crate) fn step<M: Model>(
    inst: &mut Instance<M>,
    t: f64,
    h: f64,
) -> Result<fmi2Status, Refusal> {
    if !(h.is_finite() && h > 0.0) {
        return refuse(format!(
            "communication step size {h} is not a positive number"
        ));
    }
    let tol = 1e-9 * inst.time.abs().max(1.0);
    if !t.is_finite() || (t - inst.time).abs() > tol {
        return refuse(format!(
            "currentCommunicationPoint {t} does not match the instance time {}",
            inst.time
        ));
    }
    if let Some(stop) = inst.stop_time
        && t + h > stop + 1e-9 * stop.abs().max(1.0)
    {
        return refuse(format!("step to {} goes past stopTime {stop}", t + h));
    }
    // time must advance by the step at double precision (at t = 1e15 a 1 ms step
    // does not advance it at all)
    if ((t + h) - t - h).abs() > 1e-6 * h {
        return refuse(format!(
            "a step of {h} s cannot advance the time {t} s at double precision \
             (it would advance it by {} s)",
            (t + h) - t
        ));
    }
    let outcome = inst.model.do_step(&mut inst.values, t, h, &mut inst.logger);
    match outcome {
        Ok(()) => {}
        Err(ModelError::Discard(e)) => {
            inst.mode = StepFailed;
            return Err(Refusal {
                status: fmi2Discard,
                message: format!("step from t = {t} discarded: {e}"),
            });
        }
        Err(ModelError::Error(e)) => {
            inst.mode = Error;
            return refuse(format!("step from t = {t} failed: {e}"));
        }
    }
    inst.time = t + h;
    if let Err(e) = inst.model.update_outputs(&mut inst.values, inst.time) {
        inst.mode = Error;
        return refuse(format!("cannot compute outputs at t = {}: {e}", inst.time));
    }
    inst.outputs_stale = false;
    Ok(fmi2OK)
}

/// # Safety
/// See [`with_instance`]; `state` valid.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `state` is checked for null, and a non-null `*state` is a state
    // this FMU handed out (the contract; its tag refuses others on a best-effort basis).
    unsafe {
        with_instance::<M>(c, "fmi2GetFMUstate", allowed::GET_STATE, |inst| {
            if state.is_null() {
                return refuse("FMUstate pointer is NULL");
            }
            let snap = inst.snapshot();
            let existing = *state as *mut StateBox<M>;
            if existing.is_null() {
                *state = Box::into_raw(Box::new(StateBox::new(snap))) as fmi2FMUstate;
            } else if (*existing).magic == state_tag::<M>() {
                (*existing).overwrite(snap);
            } else {
                return refuse("*FMUstate is not NULL and not a state of this FMU");
            }
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// `state` null or from [`get_fmu_state`] / [`deserialize_fmu_state`] with the same `M`.
unsafe fn state_ref<'a, M: Model>(state: fmi2FMUstate) -> Result<&'a StateBox<M>, Refusal> {
    let p = state as *const StateBox<M>;
    // SAFETY: caller contract; the magic catches foreign pointers (best effort).
    if p.is_null() || unsafe { (*p).magic } != state_tag::<M>() {
        return refuse("FMUstate is NULL or not a state of this FMU");
    }
    // SAFETY: non-null and tagged as a `StateBox<M>` (checked above); the host keeps it alive
    // until fmi2FreeFMUstate (the contract).
    Ok(unsafe { &*p })
}

/// # Safety
/// See [`with_instance`] and [`state_ref`].
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `state` is null or one of its states ([`state_ref`] checks).
    unsafe {
        with_instance::<M>(c, "fmi2SetFMUstate", allowed::GET_STATE, |inst| {
            let s = state_ref::<M>(state)?;
            inst.restore(s.snap.clone());
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// See [`with_instance`] and [`state_ref`].
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `state` is checked for null, `*state` is null or one of its
    // states ([`state_ref`] checks).
    unsafe {
        with_instance::<M>(c, "fmi2FreeFMUstate", allowed::ALIVE, |_inst| {
            if state.is_null() || (*state).is_null() {
                return Ok(fmi2OK);
            }
            state_ref::<M>(*state)?;
            let p = *state as *mut StateBox<M>;
            (*p).magic = 0;
            drop(Box::from_raw(p));
            *state = std::ptr::null_mut();
            Ok(fmi2OK)
        })
    }
}

fn encode_state<M: Model>(guid: &str, snap: &Snapshot<M>) -> Result<Vec<u8>, Refusal> {
    // header, GUID, NUL, body length (u64 LE), body checksum (u64 LE), body
    let body =
        postcard::to_stdvec(snap).or_else(|e| refuse(format!("cannot serialize state: {e}")))?;
    let mut bytes = STATE_HEADER.to_vec();
    bytes.extend_from_slice(guid.as_bytes());
    bytes.push(0);
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&checksum(&body).to_le_bytes());
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// # Safety
/// See [`with_instance`] and [`state_ref`]; `size` valid.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `state` per [`state_ref`]; `size` is checked for null and
    // writable (the contract).
    unsafe {
        with_instance::<M>(c, "fmi2SerializedFMUstateSize", allowed::ALIVE, |inst| {
            let s = state_ref::<M>(state)?;
            if size.is_null() {
                return refuse("size pointer is NULL");
            }
            let bytes = encode_state(&inst.info.guid(), &s.snap)?;
            *size = bytes.len();
            *s.encoded.borrow_mut() = Some(bytes);
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// See [`with_instance`] and [`state_ref`]; `buf` valid for `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    buf: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `state` per [`state_ref`]; `buf` holds `size` bytes and only
    // the state's length, checked to fit, is written.
    unsafe {
        with_instance::<M>(c, "fmi2SerializeFMUstate", allowed::ALIVE, |inst| {
            let s = state_ref::<M>(state)?;
            let cached = s.encoded.borrow_mut().take();
            let bytes = match cached {
                Some(b) => b,
                None => encode_state(&inst.info.guid(), &s.snap)?,
            };
            if bytes.len() > size {
                return refuse(format!(
                    "buffer of {size} bytes is too small for the {}-byte state",
                    bytes.len()
                ));
            }
            let out = c_slice_mut(buf as *mut u8, bytes.len(), "serializedState")?;
            out.copy_from_slice(&bytes);
            Ok(fmi2OK)
        })
    }
}

/// # Safety
/// See [`with_instance`]; `bytes` valid for `size` bytes; `state` valid.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `bytes` holds `size` bytes; `state` is checked for null and
    // writable (the contract).
    unsafe {
        with_instance::<M>(c, "fmi2DeSerializeFMUstate", allowed::ALIVE, |inst| {
            let data = c_slice(bytes as *const u8, size, "serializedState")?;
            if state.is_null() {
                return refuse("FMUstate pointer is NULL");
            }
            let guid = inst.info.guid();
            let rest = data
                .strip_prefix(STATE_HEADER)
                .ok_or(())
                .or_else(|_| refuse("the bytes are not a serialized skipsim FMU state"))?;
            let nul = rest
                .iter()
                .position(|b| *b == 0)
                .ok_or(())
                .or_else(|_| refuse("serialized state is truncated"))?;
            let their = String::from_utf8_lossy(&rest[..nul]);
            if their != guid {
                return refuse(format!(
                    "serialized state belongs to the FMU with GUID {their}, not {guid}"
                ));
            }
            let after = &rest[nul + 1..];
            if after.len() < 16 {
                return refuse("serialized state is truncated");
            }
            let declared = u64::from_le_bytes(after[..8].try_into().expect("8 bytes"));
            let sum = u64::from_le_bytes(after[8..16].try_into().expect("8 bytes"));
            let body = &after[16..];
            if declared != body.len() as u64 {
                return refuse(format!(
                    "serialized state declares a {declared}-byte body but {} bytes follow",
                    body.len()
                ));
            }
            if checksum(body) != sum {
                return refuse("serialized state is corrupt (checksum mismatch)");
            }
            let (snap, left): (Snapshot<M>, _) = postcard::take_from_bytes(body)
                .or_else(|e| refuse(format!("serialized state is corrupt: {e}")))?;
            if !left.is_empty() {
                return refuse(format!(
                    "serialized state is corrupt: {} bytes after its end",
                    left.len()
                ));
            }
            verify_snapshot(&inst.info, &snap)?;
            let existing = *state as *mut StateBox<M>;
            if !existing.is_null() && (*existing).magic == state_tag::<M>() {
                (*existing).overwrite(snap);
            } else {
                *state = Box::into_raw(Box::new(StateBox::new(snap))) as fmi2FMUstate;
            }
            Ok(fmi2OK)
        })
    }
}

/// Capability the FMU declares false; the call is refused with a reason.
///
/// # Safety
/// See [`with_instance`].
pub unsafe fn unsupported<M: Model>(
    c: fmi2Component,
    function: &'static str,
    why: &str,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s).
    unsafe { with_instance::<M>(c, function, allowed::ALIVE, |_| refuse(why.to_string())) }
}

/// # Safety
/// See [`with_instance`]; `value` valid.
pub unsafe fn get_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `value` is checked for null and writable (the contract).
    unsafe {
        with_instance::<M>(c, "fmi2GetStatus", allowed::STATUS, |_| {
            let _ = value;
            refuse(format!(
                "status kind {kind}: no asynchronous step is ever pending (canRunAsynchronuously \
                 is false)"
            ))
        })
    }
}

/// fmi2GetRealStatus: fmi2LastSuccessfulTime.
///
/// # Safety
/// See [`with_instance`]; `value` valid.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `value` is checked for null and writable (the contract).
    unsafe {
        with_instance::<M>(c, "fmi2GetRealStatus", allowed::STATUS, |inst| {
            if value.is_null() {
                return refuse("value pointer is NULL");
            }
            if kind != fmi2LastSuccessfulTime {
                return refuse(format!("status kind {kind} has no Real value"));
            }
            *value = inst.time;
            Ok(fmi2OK)
        })
    }
}

/// fmi2GetBooleanStatus: fmi2Terminated (this FMU never asks to terminate early).
///
/// # Safety
/// See [`with_instance`]; `value` valid.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` is null or a live instance of this `M` (this function's contract, which is [`with_instance`]'s); `value` is checked for null and writable (the contract).
    unsafe {
        with_instance::<M>(c, "fmi2GetBooleanStatus", allowed::STATUS, |_| {
            if value.is_null() {
                return refuse("value pointer is NULL");
            }
            if kind != fmi2Terminated {
                return refuse(format!("status kind {kind} has no Boolean value"));
            }
            *value = fmi2False;
            Ok(fmi2OK)
        })
    }
}

/// Writes the model description XML into `buf` (NUL-terminated if it fits) and returns its
/// length without the NUL, like `snprintf`. The packager calls this on the built library so
/// that the shipped XML always matches the binary. Not an FMI function.
///
/// # Safety
/// `buf` null or valid for `size` bytes.
pub unsafe fn model_description_xml<M: Model>(buf: *mut c_char, size: usize) -> usize {
    // SAFETY: the caller's contract.
    unsafe { write_description(|| M::info().description().to_xml(), buf, size) }
}

/// The XML `make` writes (nothing if it fails or panics), copied into `buf` as
/// [`model_description_xml`] says, for either standard's description.
///
/// # Safety
/// `buf` null or valid for `size` bytes.
pub(crate) unsafe fn write_description<E>(
    make: impl FnOnce() -> Result<String, E> + std::panic::UnwindSafe,
    buf: *mut c_char,
    size: usize,
) -> usize {
    let xml = catch_unwind(make).ok().and_then(Result::ok);
    let Some(xml) = xml else { return 0 };
    if !buf.is_null() && size > xml.len() {
        // SAFETY: caller contract; size > len so the NUL fits.
        unsafe {
            std::ptr::copy_nonoverlapping(xml.as_ptr() as *const c_char, buf, xml.len());
            *buf.add(xml.len()) = 0;
        }
    }
    xml.len()
}

/// Exports the 34 FMI 2.0 Co-Simulation functions for a [`Model`] type, plus
/// `skipsim_fmi2_model_description` for the packager. Call once, in the crate root of a
/// `cdylib`:
///
/// ```ignore
/// fmi2::export_fmu!(crate::fmu::WaterFmu);
/// ```
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        #[allow(
            unsafe_code,
            non_snake_case,
            unused_imports,
            clippy::missing_safety_doc
        )]
        mod __fmi2_exports {
            use super::*;
            use std::ffi::c_char;
            use $crate::export as e;
            use $crate::ffi::*;
            type M = $model;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                e::types_platform()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                e::version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                unsafe { e::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: fmi2Type,
                guid: fmi2String,
                res: fmi2String,
                f: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                logging: fmi2Boolean,
            ) -> fmi2Component {
                unsafe { e::instantiate::<M>(name, ty, guid, res, f, visible, logging) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                unsafe { e::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                tol_defined: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                stop_defined: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                unsafe { e::setup_experiment::<M>(c, tol_defined, tol, start, stop_defined, stop) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                unsafe { e::enter_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                unsafe { e::exit_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                unsafe { e::terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                unsafe { e::reset::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { e::get_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe { e::get_integer::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { e::get_boolean::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                unsafe { e::get_string::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                unsafe { e::set_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                unsafe { e::set_integer::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                unsafe { e::set_boolean::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                unsafe { e::set_string::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { e::get_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { e::set_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { e::free_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                unsafe { e::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                buf: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                unsafe { e::serialize_fmu_state::<M>(c, s, buf, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                buf: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                unsafe { e::deserialize_fmu_state::<M>(c, buf, size, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                _u: *const fmi2ValueReference,
                _nu: usize,
                _z: *const fmi2ValueReference,
                _nz: usize,
                _dv: *const fmi2Real,
                _df: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    e::unsupported::<M>(
                        c,
                        "fmi2GetDirectionalDerivative",
                        "providesDirectionalDerivative is false",
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *const fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    e::unsupported::<M>(
                        c,
                        "fmi2SetRealInputDerivatives",
                        "canInterpolateInputs is false",
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe {
                    e::unsupported::<M>(
                        c,
                        "fmi2GetRealOutputDerivatives",
                        "maxOutputDerivativeOrder is 0",
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_prior: fmi2Boolean,
            ) -> fmi2Status {
                unsafe { e::do_step::<M>(c, t, h, no_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                unsafe {
                    e::unsupported::<M>(
                        c,
                        "fmi2CancelStep",
                        "no asynchronous step to cancel (canRunAsynchronuously is false)",
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Status,
            ) -> fmi2Status {
                unsafe { e::get_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                unsafe { e::get_real_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                _k: fmi2StatusKind,
                _v: *mut fmi2Integer,
            ) -> fmi2Status {
                unsafe {
                    e::unsupported::<M>(c, "fmi2GetIntegerStatus", "no Integer status is defined")
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                unsafe { e::get_boolean_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                _k: fmi2StatusKind,
                _v: *mut fmi2String,
            ) -> fmi2Status {
                unsafe {
                    e::unsupported::<M>(
                        c,
                        "fmi2GetStringStatus",
                        "no asynchronous step is ever pending",
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn skipsim_fmi2_model_description(
                buf: *mut c_char,
                size: usize,
            ) -> usize {
                unsafe { e::model_description_xml::<M>(buf, size) }
            }
        }
    };
}

#[cfg(test)]
// The tests call the glue's `unsafe fn`s with instances they created and freed themselves and
// with stack values of the stated lengths, which is each call's whole contract; a comment on
// each of the forty-odd calls would only repeat that.
#[allow(clippy::undocumented_unsafe_blocks)]
mod tests {
    //! The call-sequence state machine, driven through the generic entry points with a tiny
    //! counter model (no dlopen needed; the importer tests cover the C boundary).
    use super::*;
    use crate::model::{Causality::*, ModelInfo};

    #[derive(Clone, Serialize, Deserialize)]
    struct Counter {
        n: f64,
    }

    impl Model for Counter {
        fn info() -> ModelInfo {
            let mut m = ModelInfo::new("counter", "test");
            m.real(0, "n", Output, "1").doc("count").depends_on(&[]);
            m.real(1, "rate", Input, "1/s").start(1.0).doc("rate");
            m.real(2, "gain", Parameter, "1")
                .start(1.0)
                .range(0.0, 10.0)
                .doc("fixed gain");
            m.real(3, "bias", Parameter, "1")
                .start(0.0)
                .range(-1.0, 1.0)
                .tunable()
                .doc("tunable bias");
            m.finish()
        }
        fn instantiate(_: &Context) -> Result<Self, String> {
            Ok(Counter { n: 0.0 })
        }
        fn exit_initialization(
            &mut self,
            v: &Values,
            _: f64,
            _: &mut dyn EventLog,
        ) -> Result<(), String> {
            if v.real(2) > 5.0 {
                return Err("gain above 5 is refused at initialisation".into());
            }
            Ok(())
        }
        fn update_outputs(&self, v: &mut Values, _: f64) -> Result<(), String> {
            v.set_real(0, self.n + v.real(3));
            Ok(())
        }
        fn do_step(
            &mut self,
            v: &mut Values,
            _: f64,
            h: f64,
            _: &mut dyn EventLog,
        ) -> Result<(), ModelError> {
            if v.real(1) < 0.0 {
                return Err(ModelError::Discard("negative rate".into()));
            }
            if v.real(1) > 100.0 {
                panic!("rate too high for the test model");
            }
            self.n += v.real(2) * v.real(1) * h;
            Ok(())
        }
    }

    type M = Counter;

    const NO_CALLBACKS: fmi2CallbackFunctions = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };

    fn try_new(ty: fmi2Type, guid: &CStr, cb: *const fmi2CallbackFunctions) -> fmi2Component {
        unsafe { instantiate::<M>(c"a".as_ptr(), ty, guid.as_ptr(), std::ptr::null(), cb, 0, 0) }
    }

    fn new() -> fmi2Component {
        let guid = CString::new(M::info().guid()).unwrap();
        let c = try_new(fmi2CoSimulation, &guid, &NO_CALLBACKS);
        assert!(!c.is_null());
        c
    }

    fn mode(c: fmi2Component) -> Mode {
        unsafe { (*(c as *mut Instance<M>)).mode }
    }

    fn get(c: fmi2Component, vr: u32) -> (fmi2Status, f64) {
        let mut x = f64::NAN;
        let s = unsafe { get_real::<M>(c, &vr, 1, &mut x) };
        (s, x)
    }

    fn set(c: fmi2Component, vr: u32, x: f64) -> fmi2Status {
        unsafe { set_real::<M>(c, &vr, 1, &x) }
    }

    fn step(c: fmi2Component, t: f64, h: f64) -> fmi2Status {
        unsafe { do_step::<M>(c, t, h, 1) }
    }

    #[test]
    fn lifecycle_and_refusals_per_state() {
        let c = new();
        // instantiated: no getters, no steps, no exit, no terminate
        assert_eq!(mode(c), Instantiated);
        assert_eq!(get(c, 0).0, fmi2Error);
        assert_eq!(step(c, 0.0, 0.1), fmi2Error);
        assert_eq!(unsafe { exit_initialization_mode::<M>(c) }, fmi2Error);
        assert_eq!(unsafe { terminate::<M>(c) }, fmi2Error);
        assert_eq!(mode(c), Instantiated, "refusals change nothing");
        assert_eq!(set(c, 2, 2.0), fmi2OK);
        assert_eq!(
            unsafe { setup_experiment::<M>(c, 0, 0.0, 0.0, 1, 1.0) },
            fmi2OK
        );
        assert_eq!(unsafe { enter_initialization_mode::<M>(c) }, fmi2OK);
        // initialisation mode: setup and step refused, getters work
        assert_eq!(
            unsafe { setup_experiment::<M>(c, 0, 0.0, 0.0, 0, 0.0) },
            fmi2Error
        );
        assert_eq!(step(c, 0.0, 0.1), fmi2Error);
        assert_eq!(get(c, 0), (fmi2OK, 0.0));
        assert_eq!(unsafe { exit_initialization_mode::<M>(c) }, fmi2OK);
        // step complete: fixed parameter refused, tunable and input accepted, outputs not settable
        assert_eq!(mode(c), StepComplete);
        assert_eq!(set(c, 2, 3.0), fmi2Error);
        assert_eq!(set(c, 3, 0.5), fmi2OK);
        assert_eq!(set(c, 0, 1.0), fmi2Error);
        assert_eq!(step(c, 0.0, 0.5), fmi2OK);
        assert_eq!(get(c, 0), (fmi2OK, 2.0 * 0.5 + 0.5));
        // wrong time, bad step size, beyond stop time
        assert_eq!(step(c, 0.2, 0.1), fmi2Error);
        assert_eq!(step(c, 0.5, 0.0), fmi2Error);
        assert_eq!(step(c, 0.5, f64::NAN), fmi2Error);
        assert_eq!(step(c, 0.5, 0.6), fmi2Error);
        assert_eq!(mode(c), StepComplete);
        // discard -> step failed: getters and terminate only
        assert_eq!(set(c, 1, -1.0), fmi2OK);
        assert_eq!(step(c, 0.5, 0.1), fmi2Discard);
        assert_eq!(mode(c), StepFailed);
        assert_eq!(step(c, 0.5, 0.1), fmi2Error);
        assert_eq!(set(c, 1, 1.0), fmi2Error);
        assert_eq!(get(c, 0).0, fmi2OK);
        assert_eq!(unsafe { terminate::<M>(c) }, fmi2OK);
        assert_eq!(mode(c), Terminated);
        assert_eq!(step(c, 0.5, 0.1), fmi2Error);
        assert_eq!(get(c, 0).0, fmi2OK);
        // reset returns to instantiated with start values
        assert_eq!(unsafe { reset::<M>(c) }, fmi2OK);
        assert_eq!(mode(c), Instantiated);
        assert_eq!(unsafe { enter_initialization_mode::<M>(c) }, fmi2OK);
        assert_eq!(get(c, 0), (fmi2OK, 0.0));
        unsafe { free_instance::<M>(c) };
        unsafe { free_instance::<M>(std::ptr::null_mut()) };
    }

    #[test]
    fn bad_values_are_refused_atomically() {
        let c = new();
        let vrs = [2u32, 3];
        // the second value is out of range: neither is applied
        let vals = [4.0, 7.0];
        assert_eq!(
            unsafe { set_real::<M>(c, vrs.as_ptr(), 2, vals.as_ptr()) },
            fmi2Error
        );
        unsafe { enter_initialization_mode::<M>(c) };
        let mut out = [0.0; 2];
        assert_eq!(
            unsafe { get_real::<M>(c, vrs.as_ptr(), 2, out.as_mut_ptr()) },
            fmi2OK
        );
        assert_eq!(out, [1.0, 0.0]);
        assert_eq!(set(c, 1, f64::NAN), fmi2Error);
        assert_eq!(set(c, 1, f64::INFINITY), fmi2Error);
        assert_eq!(set(c, 99, 1.0), fmi2Error);
        let mut i = 0;
        assert_eq!(
            unsafe { get_integer::<M>(c, &0, 1, &mut i) },
            fmi2Error,
            "type check"
        );
        assert_eq!(
            unsafe { get_real::<M>(c, std::ptr::null(), 1, out.as_mut_ptr()) },
            fmi2Error
        );
        assert_eq!(
            unsafe { get_real::<M>(c, std::ptr::null(), 0, std::ptr::null_mut()) },
            fmi2OK
        );
        // a refused initialisation stays in initialisation mode and can be retried
        assert_eq!(set(c, 2, 6.0), fmi2OK);
        assert_eq!(unsafe { exit_initialization_mode::<M>(c) }, fmi2Error);
        assert_eq!(mode(c), InitializationMode);
        assert_eq!(set(c, 2, 1.0), fmi2OK);
        assert_eq!(unsafe { exit_initialization_mode::<M>(c) }, fmi2OK);
        unsafe { free_instance::<M>(c) };
    }

    #[test]
    fn a_panic_becomes_fatal_and_nothing_else_is_allowed() {
        let c = new();
        unsafe {
            enter_initialization_mode::<M>(c);
            exit_initialization_mode::<M>(c);
        }
        assert_eq!(set(c, 1, 1000.0), fmi2OK);
        assert_eq!(step(c, 0.0, 0.1), fmi2Fatal);
        assert_eq!(mode(c), Fatal);
        assert_eq!(get(c, 0).0, fmi2Error);
        assert_eq!(unsafe { reset::<M>(c) }, fmi2Error);
        unsafe { free_instance::<M>(c) };
    }

    #[test]
    fn instantiate_checks_type_and_guid() {
        let good = CString::new(M::info().guid()).unwrap();
        assert!(try_new(fmi2ModelExchange, &good, &NO_CALLBACKS).is_null());
        assert!(try_new(fmi2CoSimulation, c"{0}", &NO_CALLBACKS).is_null());
        assert!(try_new(fmi2CoSimulation, &good, std::ptr::null()).is_null());
    }

    #[test]
    fn state_round_trip_in_memory_and_serialized() {
        let c = new();
        unsafe {
            enter_initialization_mode::<M>(c);
            exit_initialization_mode::<M>(c);
        }
        assert_eq!(step(c, 0.0, 1.0), fmi2OK);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(unsafe { get_fmu_state::<M>(c, &mut s) }, fmi2OK);
        assert_eq!(step(c, 1.0, 1.0), fmi2OK);
        assert_eq!(get(c, 0).1, 2.0);
        assert_eq!(unsafe { set_fmu_state::<M>(c, s) }, fmi2OK);
        assert_eq!(get(c, 0).1, 1.0);
        assert_eq!(step(c, 1.0, 1.0), fmi2OK, "time restored too");
        // fmi2SerializedFMUstateSize, then fmi2SerializeFMUstate into a buffer of that size
        let encode = |s: fmi2FMUstate| {
            let mut size = 0;
            assert_eq!(
                unsafe { serialized_fmu_state_size::<M>(c, s, &mut size) },
                fmi2OK
            );
            let mut buf = vec![0 as fmi2Byte; size];
            assert_eq!(
                unsafe { serialize_fmu_state::<M>(c, s, buf.as_mut_ptr(), size) },
                fmi2OK
            );
            buf
        };
        let mut buf = encode(s);
        let size = buf.len();
        assert_eq!(
            unsafe { serialize_fmu_state::<M>(c, s, buf.as_mut_ptr(), size - 1) },
            fmi2Error
        );
        let mut s2: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            unsafe { deserialize_fmu_state::<M>(c, buf.as_ptr(), size, &mut s2) },
            fmi2OK
        );
        assert_eq!(unsafe { set_fmu_state::<M>(c, s2) }, fmi2OK);
        assert_eq!(get(c, 0).1, 1.0);
        // corrupt bytes are refused
        buf[size - 1] ^= 0x7f;
        buf.truncate(size - 3);
        let mut s3: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            unsafe { deserialize_fmu_state::<M>(c, buf.as_ptr(), buf.len(), &mut s3) },
            fmi2Error
        );
        assert!(s3.is_null());
        // the size call's encoding is what the next serialization writes, unless the state
        // was overwritten in between (then the new one is written)
        let before = encode(s);
        let mut size = 0;
        assert_eq!(
            unsafe { serialized_fmu_state_size::<M>(c, s, &mut size) },
            fmi2OK
        );
        assert_eq!(step(c, 1.0, 1.0), fmi2OK);
        assert_eq!(
            unsafe { get_fmu_state::<M>(c, &mut s) },
            fmi2OK,
            "overwritten"
        );
        // serialized without asking the size again: the new state, not the cached encoding
        let mut after = vec![0 as fmi2Byte; size];
        assert_eq!(
            unsafe { serialize_fmu_state::<M>(c, s, after.as_mut_ptr(), size) },
            fmi2OK
        );
        assert_ne!(
            before, after,
            "the overwritten state is written, not the cached one"
        );
        assert_eq!(after, encode(s));
        let mut s4: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            unsafe { deserialize_fmu_state::<M>(c, after.as_ptr(), after.len(), &mut s4) },
            fmi2OK
        );
        assert_eq!(unsafe { set_fmu_state::<M>(c, s4) }, fmi2OK);
        assert_eq!(get(c, 0).1, 2.0);
        unsafe {
            assert_eq!(free_fmu_state::<M>(c, &mut s4), fmi2OK);
            assert_eq!(free_fmu_state::<M>(c, &mut s), fmi2OK);
            assert!(s.is_null());
            assert_eq!(free_fmu_state::<M>(c, &mut s2), fmi2OK);
            assert_eq!(free_fmu_state::<M>(c, &mut s3), fmi2OK);
            free_instance::<M>(c);
        }
    }
}
