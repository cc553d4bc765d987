//! Stepping a [`System`]: fixed communication steps (Gauss-Seidel in a given or derived order,
//! or Jacobi) and adaptive steps with rollback, recording chosen variables.
//!
//! Adaptive stepping follows the error control of Schierz, Arnold and Clauss ("Co-simulation
//! with communication step size control in an FMI compatible master algorithm", 9th Modelica
//! Conference, 2012), as MasterSim implements it: the local error of the zero-order hold is
//! estimated from the coupling signals themselves, here as the change of every connected Real
//! signal over the step, `|u(t+h) - u(t)|` weighted by `atol + rtol |u|` (the difference
//! between the held value and the value at the step's end bounds the hold's error over the
//! step). A step whose largest weighted change exceeds 1 is rolled back through
//! fmi2GetFMUstate/fmi2SetFMUstate and retried shorter; an accepted step sets the next one
//! from the same ratio (first order: `h * 0.9 / err`, growth at most x2, shrink at most
//! x1/4). A change of a connected Boolean or Integer signal (an event: the rock touching the
//! water) is refined down to the smallest step. libcosim's ECCO (energy-conservation-based
//! control on power bonds) needs power-conjugate pairs declared in the system and is not
//! implemented.

use std::time::Instant;

use fmi2::import::{FmuState, StepOutcome};

use crate::system::{Stopwatch, System, VarRef, VarType};

/// How the components exchange values within a communication step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// Each component in order reads the latest outputs (of components already stepped: at
    /// `t + h`).
    GaussSeidel,
    /// Every component reads the outputs at `t`.
    Jacobi,
}

/// Step-size control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stepping {
    Fixed { step: f64 },
    Adaptive(AdaptiveStep),
}

/// The adaptive step's control: the first step, its bounds (s) and the tolerances of the
/// coupling signals' change over a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveStep {
    pub initial: f64,
    pub min: f64,
    pub max: f64,
    pub rtol: f64,
    pub atol: f64,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Settings {
    pub start: f64,
    pub stop: f64,
    pub coupling: Coupling,
    pub stepping: Stepping,
    /// Gauss-Seidel order (component indices); `None`: [`System::derived_order`].
    pub order: Option<Vec<usize>>,
    /// Stop early when one of these Boolean outputs becomes true.
    pub end_when: Vec<VarRef>,
    /// Variables recorded after every accepted step (and at the start).
    pub record: Vec<VarRef>,
    /// Give up on an fmi2DoStep that has not returned after this long.
    pub step_timeout: Option<std::time::Duration>,
    /// A second, sampled recording (for a replay): `None` records nothing more.
    pub sample: Option<Sampling>,
    /// Event indicators whose changes the fixed-step stepping locates (`None`: none).
    pub events: Option<Events>,
}

impl Settings {
    /// From `start` to `stop` with `stepping`, Gauss-Seidel in the derived order, recording
    /// nothing, no end condition, time-out, sampling or event location: set those fields.
    pub fn new(start: f64, stop: f64, stepping: Stepping) -> Settings {
        Settings {
            start,
            stop,
            coupling: Coupling::GaussSeidel,
            stepping,
            order: None,
            end_when: Vec::new(),
            record: Vec::new(),
            step_timeout: None,
            sample: None,
            events: None,
        }
    }
}

/// Contact-aware stepping (with [`Stepping::Fixed`]): the indicators are watched at every
/// step; a Real indicator's sign change (through 0: on is above 0) or a Boolean or Integer
/// indicator's change inside a step is located by rolling every FMU back to the step's start
/// and stepping again to trial times (the Illinois variant of the secant method for a Real
/// indicator, bisection for the others) until the change is bracketed within `tolerance`; the
/// step then ends just after it. While an indicator is on (a Real above 0, a Boolean true,
/// an Integer not 0) the step is `active_step`, elsewhere the fixed step. An FMU state is
/// saved before a step only when it may be needed: before every step while an indicator is
/// on or is Boolean or Integer, and for a Real indicator that is off when its rate over the
/// last step would bring it to 0 within two steps.
///
/// With `active_rtol`, the step while on is not fixed but follows the exchanged signals: after
/// each step the largest change of a held input from an indicator's component (a connected
/// Real output of that component that a component stepping before it received at the step's
/// start: the error of holding it),
/// relative to `active_rtol` times the largest size that signal has had so far in the run
/// (plus `ACTIVE_ATOL`), sets the next step (grown at most twice, shrunk at most five
/// times), between `active_step` and the fixed step: short where the exchanged forces change
/// fast (the entry into contact), long where they change slowly (a stone coming to rest).
#[derive(Debug, Clone)]
pub struct Events {
    pub indicators: Vec<VarRef>,
    pub tolerance: f64,
    pub active_step: f64,
    pub active_rtol: Option<f64>,
}

/// The absolute part of the signal-change measure of [`Events::active_rtol`].
const ACTIVE_ATOL: f64 = 1e-6;

/// Most trial steps spent locating one event (the bracket halves at least every other trial,
/// so 200 trials locate any event in a step of 1e20 tolerances).
const MAX_EVENT_TRIALS: usize = 200;

/// A recording at a frame rate that also keeps every step around an event: a row at the
/// start, at the first accepted step at or after each multiple of `interval`, at the end, and
/// at every step while one of `dense_when` holds (a Boolean or Integer output not 0, a Real
/// above 0) together with the step before it began and the step it ended.
#[derive(Debug, Clone)]
pub struct Sampling {
    pub vars: Vec<VarRef>,
    pub interval: f64,
    pub dense_when: Vec<VarRef>,
}

/// The rows of a [`Sampling`] (row-major as [`Record`]'s).
#[derive(Debug, Clone, Default)]
pub struct Sampled {
    pub names: Vec<String>,
    pub times: Vec<f64>,
    pub values: Vec<f64>,
}

impl Sampled {
    /// The row at index `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.names.len();
        &self.values[i * w..(i + 1) * w]
    }

    /// Appends the rows of `later` (the same variables), a recording that went on from this
    /// one's end: its first row is left out when it is at this one's last time.
    pub fn extend(&mut self, later: &Sampled) {
        let skip =
            usize::from(self.times.last().is_some() && self.times.last() == later.times.first());
        self.times
            .extend_from_slice(&later.times[skip.min(later.times.len())..]);
        let w = later.names.len();
        self.values
            .extend_from_slice(&later.values[(skip * w).min(later.values.len())..]);
    }
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    StopTime,
    Condition(String),
    /// A step failed: the component, the time and its message, as typed fields (its
    /// `Display` is the sentence the summaries write).
    Failed(StepFailure),
    /// The caller's [`Watch`] asked the run to stop (Ctrl-C): the record holds every step
    /// accepted until then.
    Interrupted,
}

/// What the caller of [`run_watched`] sees after every accepted step: the time and the record
/// so far (to show progress, or to stream the rows to disk as they are produced). Returning
/// `ControlFlow::Break` ends the run there with [`End::Interrupted`]. A closure of the time
/// is a `Watch` that never stops the run.
pub trait Watch {
    fn accepted(&mut self, t: f64, rec: &Record) -> std::ops::ControlFlow<()>;
}

impl<F: FnMut(f64)> Watch for F {
    fn accepted(&mut self, t: f64, _rec: &Record) -> std::ops::ControlFlow<()> {
        self(t);
        std::ops::ControlFlow::Continue(())
    }
}

/// A run's record and statistics.
#[derive(Debug, Clone)]
pub struct Record {
    pub names: Vec<String>,
    pub units: Vec<Option<String>>,
    pub times: Vec<f64>,
    /// Recorded values, row-major: row `i` (time `times[i]`) is `values[i * names.len()..]`.
    pub values: Vec<f64>,
    pub steps: usize,
    pub rejected: usize,
    /// Of the rejected steps, those an FMU discarded (fmi2Discard; adaptive stepping).
    pub discarded: usize,
    pub smallest_step: f64,
    pub largest_step: f64,
    pub end: End,
    pub end_time: f64,
    pub wall_s: f64,
    /// Of `wall_s`, the master's time exchanging values and recording, when timed (else 0).
    pub exchange_s: f64,
    pub record_s: f64,
    /// The sampled recording, when [`Settings::sample`] asked for one.
    pub sampled: Option<Sampled>,
    /// Events located ([`Settings::events`]), the trial steps spent on them (fmi2DoStep
    /// rounds of every component beyond the accepted steps), and indicator changes found
    /// where no state had been saved (not located: the step ended after them).
    pub events: usize,
    pub event_trials: usize,
    pub events_unlocated: usize,
}

/// A failure during stepping: which component, what, when.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFailure {
    pub time: f64,
    pub component: String,
    pub message: String,
}

impl Record {
    /// A record of the variables `names` (with their `units`) that has no row yet and
    /// ends at `start` (a run fills it).
    pub fn empty(names: Vec<String>, units: Vec<Option<String>>, start: f64) -> Record {
        Record {
            names,
            units,
            times: Vec::new(),
            values: Vec::new(),
            steps: 0,
            rejected: 0,
            discarded: 0,
            smallest_step: f64::INFINITY,
            largest_step: 0.0,
            end: End::StopTime,
            end_time: start,
            wall_s: 0.0,
            exchange_s: 0.0,
            record_s: 0.0,
            sampled: None,
            events: 0,
            event_trials: 0,
            events_unlocated: 0,
        }
    }

    /// The recorded row at index `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.names.len();
        &self.values[i * w..(i + 1) * w]
    }

    /// The rows in time order.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        (0..self.times.len()).map(|i| self.row(i))
    }
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "at t = {} s, component `{}`: {}",
            self.time, self.component, self.message
        )
    }
}

/// Buffers of the Real connections, grouped per component for one fmi2GetReal/SetReal each.
struct Plan {
    /// Per component: output value references read into `slots[..]`.
    out_vr: Vec<Vec<u32>>,
    out_slot: Vec<Vec<usize>>,
    /// Per component: input value references and the slot, scale, offset they come from.
    in_vr: Vec<Vec<u32>>,
    in_src: Vec<Vec<(usize, f64, f64)>>,
    /// Connections of other types (copied one by one).
    other: Vec<usize>,
    n_slots: usize,
    /// The recorded variables.
    rec: Columns,
}

/// Where a row's values come from: per component the Real value references and their
/// columns (one fmi2GetReal each), and the other variables one by one.
struct Columns {
    /// Per component, the recorded Reals' value references and columns (one fmi2GetReal per
    /// component and row), and the same for Integers and Booleans (one call each).
    vr: Vec<Vec<u32>>,
    col: Vec<Vec<usize>>,
    int_vr: Vec<Vec<u32>>,
    int_col: Vec<Vec<usize>>,
    bool_vr: Vec<Vec<u32>>,
    bool_col: Vec<Vec<usize>>,
    /// Strings (recorded as NaN).
    other: Vec<(usize, VarRef)>,
    width: usize,
}

impl Columns {
    fn new(n_components: usize, vars: &[VarRef]) -> Columns {
        fn per<T: Clone>(n: usize) -> Vec<Vec<T>> {
            vec![Vec::new(); n]
        }
        let n = n_components;
        let mut c = Columns {
            vr: per(n),
            col: per(n),
            int_vr: per(n),
            int_col: per(n),
            bool_vr: per(n),
            bool_col: per(n),
            other: Vec::new(),
            width: vars.len(),
        };
        for (col, v) in vars.iter().enumerate() {
            let (vrs, cols) = match v.ty {
                VarType::Real => (&mut c.vr, &mut c.col),
                VarType::Integer => (&mut c.int_vr, &mut c.int_col),
                VarType::Boolean => (&mut c.bool_vr, &mut c.bool_col),
                VarType::String => {
                    c.other.push((col, v.clone()));
                    continue;
                }
            };
            vrs[v.component].push(v.vr);
            cols[v.component].push(col);
        }
        c
    }
}

/// Values fetched through a stack buffer of this many at a time (Integers and Booleans of one
/// component in a recorded row: no allocation).
const CHUNK: usize = 32;

fn plan(sys: &System, record: &[VarRef]) -> Plan {
    let n = sys.components.len();
    let mut p = Plan {
        out_vr: vec![Vec::new(); n],
        out_slot: vec![Vec::new(); n],
        in_vr: vec![Vec::new(); n],
        in_src: vec![Vec::new(); n],
        other: Vec::new(),
        n_slots: 0,
        rec: Columns::new(n, record),
    };
    let mut slot_of: std::collections::HashMap<(usize, u32), usize> = Default::default();
    for (ci, c) in sys.connections.iter().enumerate() {
        if c.from.ty != VarType::Real {
            p.other.push(ci);
            continue;
        }
        let key = (c.from.component, c.from.vr);
        let slot = *slot_of.entry(key).or_insert_with(|| {
            p.out_vr[key.0].push(key.1);
            p.out_slot[key.0].push(p.n_slots);
            p.n_slots += 1;
            p.n_slots - 1
        });
        p.in_vr[c.to.component].push(c.to.vr);
        p.in_src[c.to.component].push((slot, c.scale, c.offset));
    }
    p
}

/// The state of a sampled recording between steps.
struct Sampler {
    cols: Columns,
    interval: f64,
    dense_when: Vec<VarRef>,
    /// The next frame time.
    next: f64,
    /// Whether the previous step was dense (an event held), and its time and row when it
    /// was not kept (so the step before an event can still be kept when the event begins).
    was_dense: bool,
    held: Option<f64>,
    held_row: Vec<f64>,
    /// The row being read (swapped with `held_row`: no allocation per step).
    row: Vec<f64>,
    out: Sampled,
}

struct Runner<'a> {
    sys: &'a System,
    p: Plan,
    step_timeout: Option<std::time::Duration>,
    slots: Vec<f64>,
    inbuf: Vec<f64>,
    outbuf: Vec<f64>,
    clock: Clock,
    sampler: Option<Sampler>,
}

/// The master's own time split, when the system is timed (`skipsim run --timing`): exchanging
/// values between the FMUs (fmi2Get/fmi2Set) and recording.
#[derive(Default)]
struct Clock {
    on: bool,
    exchange: Stopwatch,
    record: Stopwatch,
}

impl Clock {
    fn start(&self) -> Option<Instant> {
        Stopwatch::start(self.on)
    }
}

impl Runner<'_> {
    fn read_outputs(&mut self, c: usize, time: f64) -> Result<(), StepFailure> {
        let start = self.clock.start();
        let r = self.read_outputs_untimed(c, time);
        self.clock.exchange.stop(start);
        r
    }

    fn write_inputs(&mut self, c: usize, time: f64) -> Result<(), StepFailure> {
        let start = self.clock.start();
        let r = self.write_inputs_untimed(c, time);
        self.clock.exchange.stop(start);
        r
    }

    fn copy_other(&self, time: f64, into: Option<usize>) -> Result<(), StepFailure> {
        let start = self.clock.start();
        let r = self.copy_other_untimed(time, into);
        self.clock.exchange.stop(start);
        r
    }

    /// Appends the row at `t` to `rec` (its time and the recorded values), and books the
    /// sampled recording's row.
    fn record_row(&mut self, rec: &mut Record, t: f64) -> Result<(), StepFailure> {
        let start = self.clock.start();
        rec.times.push(t);
        let r = read_row(self.sys, &self.p.rec, &mut self.outbuf, &mut rec.values, t)
            .and_then(|_| self.sample(t));
        self.clock.record.stop(start);
        r
    }

    /// The sampled recording at an accepted step ending at `t` (or the start).
    fn sample(&mut self, t: f64) -> Result<(), StepFailure> {
        let Some(s) = self.sampler.as_mut() else {
            return Ok(());
        };
        let mut dense = false;
        for v in &s.dense_when {
            dense |= read_f64(self.sys, v, t)? > 0.0;
        }
        let eps = 1e-9 * s.interval;
        let frame = t >= s.next - eps;
        let keep = frame || dense || s.was_dense || s.out.times.is_empty();
        if dense
            && !s.was_dense
            && let Some(th) = s.held.take()
        {
            // the step before the event began
            s.out.times.push(th);
            s.out.values.extend_from_slice(&s.held_row);
        }
        s.row.clear();
        read_row(self.sys, &s.cols, &mut self.outbuf, &mut s.row, t)?;
        if keep {
            s.out.times.push(t);
            s.out.values.extend_from_slice(&s.row);
            s.held = None;
            if frame {
                while s.next <= t + eps {
                    s.next += s.interval;
                }
            }
        } else {
            std::mem::swap(&mut s.row, &mut s.held_row);
            s.held = Some(t);
        }
        s.was_dense = dense;
        Ok(())
    }

    /// Closes the sampled recording at the run's end (its last step kept).
    fn finish_sample(&mut self) -> Option<Sampled> {
        let mut s = self.sampler.take()?;
        if let Some(t) = s.held.take() {
            s.out.times.push(t);
            s.out.values.extend_from_slice(&s.held_row);
        }
        Some(s.out)
    }

    fn fail(&self, time: f64, c: usize, message: impl Into<String>) -> StepFailure {
        StepFailure {
            time,
            component: self.sys.components[c].name.clone(),
            message: message.into(),
        }
    }

    fn read_outputs_untimed(&mut self, c: usize, time: f64) -> Result<(), StepFailure> {
        if self.p.out_vr[c].is_empty() {
            return Ok(());
        }
        self.outbuf.resize(self.p.out_vr[c].len(), 0.0);
        self.sys.components[c]
            .instance
            .get_real_into(&self.p.out_vr[c], &mut self.outbuf)
            .map_err(|e| self.fail(time, c, e.to_string()))?;
        for (k, &s) in self.p.out_slot[c].iter().enumerate() {
            self.slots[s] = self.outbuf[k];
        }
        // a connected output that is not a number would be passed on to the other FMUs:
        // stop here, naming it (the check costs a comparison per value)
        if let Some(k) = self.outbuf.iter().position(|x| !x.is_finite()) {
            let vr = self.p.out_vr[c][k];
            let name = self.sys.components[c]
                .description()
                .model_variables
                .variables
                .iter()
                .find(|v| v.value_reference == vr && v.type_name() == "Real")
                .map_or_else(
                    || format!("value reference {vr}"),
                    |v| format!("`{}`", v.name),
                );
            return Err(self.fail(
                time,
                c,
                format!(
                    "output {name} is {} (a connected output must be a finite number)",
                    self.outbuf[k]
                ),
            ));
        }
        Ok(())
    }

    fn write_inputs_untimed(&mut self, c: usize, time: f64) -> Result<(), StepFailure> {
        if self.p.in_vr[c].is_empty() {
            return Ok(());
        }
        self.inbuf.clear();
        for &(s, scale, offset) in &self.p.in_src[c] {
            self.inbuf.push(scale * self.slots[s] + offset);
        }
        self.sys.components[c]
            .instance
            .set_real(&self.p.in_vr[c], &self.inbuf)
            .map_err(|e| self.fail(time, c, e.to_string()))
    }

    fn copy_other_untimed(&self, time: f64, into: Option<usize>) -> Result<(), StepFailure> {
        for &ci in &self.p.other {
            let c = &self.sys.connections[ci];
            if into.is_some_and(|i| i != c.to.component) {
                continue;
            }
            let src = &self.sys.components[c.from.component].instance;
            let dst = &self.sys.components[c.to.component].instance;
            let (from, to) = ([c.from.vr], [c.to.vr]);
            let r = match c.from.ty {
                VarType::Integer => {
                    let mut x = [0];
                    src.get_integer_into(&from, &mut x)
                        .and_then(|_| dst.set_integer(&to, &x))
                }
                VarType::Boolean => {
                    let mut x = [false];
                    src.get_boolean_into(&from, &mut x)
                        .and_then(|_| dst.set_boolean(&to, &x))
                }
                // strings are copied (rare; no string travels every step in this project)
                VarType::String => src.get_string(&[c.from.vr]).and_then(|x| {
                    let r: Vec<&str> = x.iter().map(String::as_str).collect();
                    dst.set_string(&[c.to.vr], &r)
                }),
                VarType::Real => Ok(()),
            };
            r.map_err(|e| self.fail(time, c.to.component, e.to_string()))?;
        }
        Ok(())
    }

    /// The non-real connected outputs into `out` (cleared first), for event detection.
    fn other_values(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.p.other.iter().map(|&ci| {
            let c = &self.sys.connections[ci];
            self.sys.get_f64(&c.from).unwrap_or(f64::NAN)
        }));
    }

    fn step_component(&mut self, c: usize, t: f64, h: f64) -> Result<Stepped, StepFailure> {
        let comp = &self.sys.components[c];
        let timeout = self.step_timeout;
        let step = || match timeout {
            Some(limit) => comp.instance.do_step_timeout(t, h, limit),
            None => comp.instance.do_step(t, h),
        };
        match comp.timing.step(step) {
            Ok(StepOutcome::Ok) => Ok(Stepped::Done),
            Ok(StepOutcome::Discard) => {
                let log: Vec<String> = comp
                    .instance
                    .take_log()
                    .iter()
                    .map(|r| r.to_string())
                    .collect();
                Ok(Stepped::Discarded {
                    component: c,
                    message: format!(
                        "fmi2DoStep({t}, {h}) discarded the step: {}",
                        log.join("; ")
                    ),
                })
            }
            Err(e) => Err(self.fail(t, c, e.to_string())),
        }
    }

    /// One communication step of every component; stops at the first component that
    /// discards the step (the others may have stepped: the caller rolls back or fails).
    fn step(
        &mut self,
        coupling: Coupling,
        order: &[usize],
        t: f64,
        h: f64,
    ) -> Result<Stepped, StepFailure> {
        match coupling {
            Coupling::GaussSeidel => {
                for &c in order {
                    self.write_inputs(c, t)?;
                    self.copy_other(t, Some(c))?;
                    if let d @ Stepped::Discarded { .. } = self.step_component(c, t, h)? {
                        return Ok(d);
                    }
                    self.read_outputs(c, t + h)?;
                }
            }
            Coupling::Jacobi => {
                for &c in order {
                    self.write_inputs(c, t)?;
                }
                self.copy_other(t, None)?;
                for &c in order {
                    if let d @ Stepped::Discarded { .. } = self.step_component(c, t, h)? {
                        return Ok(d);
                    }
                }
                for &c in order {
                    self.read_outputs(c, t + h)?;
                }
            }
        }
        Ok(Stepped::Done)
    }

    /// One communication step that must be taken: a discard is a failure (a fixed step
    /// has no smaller step to retry with).
    fn step_or_fail(
        &mut self,
        coupling: Coupling,
        order: &[usize],
        t: f64,
        h: f64,
    ) -> Result<(), StepFailure> {
        match self.step(coupling, order, t, h)? {
            Stepped::Done => Ok(()),
            Stepped::Discarded { component, message } => Err(self.fail(t, component, message)),
        }
    }
}

/// How a communication step went when no call failed.
enum Stepped {
    Done,
    /// A component returned fmi2Discard: the step was not taken.
    Discarded {
        component: usize,
        message: String,
    },
}

/// Every component's FMU state and the master's connection values at a step's start, to
/// roll back to (adaptive stepping, event location).
struct Checkpoint<'a> {
    states: Vec<FmuState<'a>>,
    slots: Vec<f64>,
}

impl<'a> Checkpoint<'a> {
    fn new(r: &Runner<'a>) -> Checkpoint<'a> {
        Checkpoint {
            states: Vec::with_capacity(r.sys.components.len()),
            slots: Vec::with_capacity(r.slots.len()),
        }
    }

    /// Saves the system as it is at `t` (the previous checkpoint's states are freed).
    fn save(&mut self, r: &Runner<'a>, t: f64) -> Result<(), StepFailure> {
        let sys: &'a System = r.sys;
        self.states.clear();
        for (i, c) in sys.components.iter().enumerate() {
            self.states.push(
                c.instance
                    .get_state()
                    .map_err(|e| r.fail(t, i, e.to_string()))?,
            );
        }
        self.slots.clone_from(&r.slots);
        Ok(())
    }

    /// Puts every component and the connection values back as saved; `what` names the
    /// rollback in a failure (`rollback`, `event location: rollback`).
    fn restore(&self, r: &mut Runner<'a>, t: f64, what: &str) -> Result<(), StepFailure> {
        for (i, (c, s)) in r.sys.components.iter().zip(&self.states).enumerate() {
            c.instance
                .set_state(s)
                .map_err(|e| r.fail(t, i, format!("{what}: {e}")))?;
        }
        r.slots.clone_from(&self.slots);
        Ok(())
    }
}

/// Refuses a system one of whose components cannot roll back or vary its step, which `needs`
/// (adaptive stepping, event location) does; `instead` says what to do.
fn require_rollback(sys: &System, t: f64, needs: &str, instead: &str) -> Result<(), StepFailure> {
    let refuse = |c: &crate::system::Component, message: String| {
        Err(StepFailure {
            time: t,
            component: c.name.clone(),
            message,
        })
    };
    if let Some(c) = sys.components.iter().find(|c| !c.can_get_set_state) {
        return refuse(
            c,
            format!(
                "cannot roll back: the FMU does not support fmi2GetFMUstate/fmi2SetFMUstate (canGetAndSetFMUstate), which {needs} needs; {instead}"
            ),
        );
    }
    if let Some(c) = sys.components.iter().find(|c| !c.can_vary_step) {
        return refuse(
            c,
            format!(
                "the FMU cannot handle a variable communication step (canHandleVariableCommunicationStepSize), which {needs} needs; {instead}"
            ),
        );
    }
    Ok(())
}

/// The value of `v` now, or a failure naming its component.
fn read_f64(sys: &System, v: &VarRef, t: f64) -> Result<f64, StepFailure> {
    sys.get_f64(v).map_err(|e| StepFailure {
        time: t,
        component: sys.components[v.component].name.clone(),
        message: e.to_string(),
    })
}

/// Appends one row of `cols` (read now) to `rows`.
fn read_row(
    sys: &System,
    cols: &Columns,
    buf: &mut Vec<f64>,
    rows: &mut Vec<f64>,
    t: f64,
) -> Result<(), StepFailure> {
    let fail = |c: usize, e: String| StepFailure {
        time: t,
        component: sys.components[c].name.clone(),
        message: e,
    };
    let base = rows.len();
    rows.resize(base + cols.width, f64::NAN);
    for (c, vrs) in cols.vr.iter().enumerate() {
        if vrs.is_empty() {
            continue;
        }
        buf.resize(vrs.len(), 0.0);
        sys.components[c]
            .instance
            .get_real_into(vrs, buf)
            .map_err(|e| fail(c, e.to_string()))?;
        for (k, &col) in cols.col[c].iter().enumerate() {
            rows[base + col] = buf[k];
        }
    }
    for (c, vrs) in cols.int_vr.iter().enumerate() {
        for (vrs, at) in vrs.chunks(CHUNK).zip(cols.int_col[c].chunks(CHUNK)) {
            let mut x = [0i32; CHUNK];
            sys.components[c]
                .instance
                .get_integer_into(vrs, &mut x[..vrs.len()])
                .map_err(|e| fail(c, e.to_string()))?;
            for (k, &col) in at.iter().enumerate() {
                rows[base + col] = f64::from(x[k]);
            }
        }
    }
    for (c, vrs) in cols.bool_vr.iter().enumerate() {
        for (vrs, at) in vrs.chunks(CHUNK).zip(cols.bool_col[c].chunks(CHUNK)) {
            let mut x = [false; CHUNK];
            sys.components[c]
                .instance
                .get_boolean_into(vrs, &mut x[..vrs.len()])
                .map_err(|e| fail(c, e.to_string()))?;
            for (k, &col) in at.iter().enumerate() {
                rows[base + col] = if x[k] { 1.0 } else { 0.0 };
            }
        }
    }
    for (col, v) in &cols.other {
        rows[base + *col] = sys
            .get_f64(v)
            .map_err(|e| fail(v.component, e.to_string()))?;
    }
    Ok(())
}

/// Runs an initialised system from `settings.start` to the stop time or the end condition.
/// On a failure the record up to the failure is kept and `end` says what failed.
pub fn run(sys: &System, settings: &Settings, progress: impl FnMut(f64)) -> Record {
    run_watched(sys, settings, progress)
}

/// [`run`], with `watch` told of every accepted step and able to stop the run.
pub fn run_watched(sys: &System, settings: &Settings, progress: impl Watch) -> Record {
    let rec = Record::empty(
        settings.record.iter().map(|v| v.name.clone()).collect(),
        settings.record.iter().map(|v| v.unit.clone()).collect(),
        settings.start,
    );
    run_into(sys, settings, rec, false, progress)
}

/// [`run_watched`] going on from where `earlier` ended (`settings.start` is its end time; the
/// components may have been changed since, such as parameters set when a condition became
/// true): the new steps, rows and sampled rows are appended to `earlier`'s and its counts
/// added up, so that the record reads as one run. `earlier`'s last row stands for the start
/// (it is not recorded twice); the step grid and the stepping's history start afresh there,
/// as in a run started from a saved state at that time.
pub fn run_on(sys: &System, settings: &Settings, earlier: Record, progress: impl Watch) -> Record {
    let same = earlier.names.len() == settings.record.len()
        && earlier
            .names
            .iter()
            .zip(&settings.record)
            .all(|(n, v)| *n == v.name);
    if !same {
        let mut rec = earlier;
        rec.end = End::Failed(StepFailure {
            time: settings.start,
            component: sys.name.clone(),
            message: "a run going on from another records other variables".into(),
        });
        return rec;
    }
    run_into(sys, settings, earlier, true, progress)
}

fn run_into(
    sys: &System,
    settings: &Settings,
    mut rec: Record,
    going_on: bool,
    mut progress: impl Watch,
) -> Record {
    let wall = Instant::now();
    let order = settings
        .order
        .clone()
        .unwrap_or_else(|| sys.derived_order());
    let mut r = Runner {
        sys,
        p: plan(sys, &settings.record),
        step_timeout: settings.step_timeout,
        slots: Vec::new(),
        inbuf: Vec::new(),
        outbuf: Vec::new(),
        clock: Clock {
            on: sys.components.iter().any(|c| c.timing.enabled()),
            ..Clock::default()
        },
        sampler: settings.sample.as_ref().map(|s| Sampler {
            cols: Columns::new(sys.components.len(), &s.vars),
            interval: s.interval,
            dense_when: s.dense_when.clone(),
            next: settings.start,
            was_dense: false,
            held: None,
            held_row: Vec::with_capacity(s.vars.len()),
            row: Vec::with_capacity(s.vars.len()),
            out: Sampled {
                names: s.vars.iter().map(|v| v.name.clone()).collect(),
                ..Sampled::default()
            },
        }),
    };
    r.slots = vec![0.0; r.p.n_slots];
    let earlier_sampled = rec.sampled.take();
    let result = (|| -> Result<End, StepFailure> {
        for c in 0..sys.components.len() {
            r.read_outputs(c, settings.start)?;
        }
        if !(going_on && rec.times.last() == Some(&settings.start)) {
            r.record_row(&mut rec, settings.start)?;
        }
        match (settings.stepping, &settings.events) {
            (Stepping::Fixed { step }, None) => {
                run_fixed(&mut r, &mut rec, settings, &order, step, &mut progress)
            }
            (Stepping::Fixed { step }, Some(ev)) => {
                run_events(&mut r, &mut rec, settings, &order, ev, step, &mut progress)
            }
            (Stepping::Adaptive(control), None) => {
                run_adaptive(&mut r, &mut rec, settings, &order, control, &mut progress)
            }
            (Stepping::Adaptive(_), Some(_)) => Err(StepFailure {
                time: settings.start,
                component: sys.name.clone(),
                message: "event location works with a fixed step (step.mode = \"fixed\"); the adaptive step has its own refinement".into(),
            }),
        }
    })();
    rec.end = match result {
        Ok(e) => e,
        Err(f) => End::Failed(f),
    };
    rec.end_time = rec.times.last().copied().unwrap_or(settings.start);
    rec.wall_s += wall.elapsed().as_secs_f64();
    rec.exchange_s += r.clock.exchange.seconds();
    rec.record_s += r.clock.record.seconds();
    rec.sampled = match (earlier_sampled, r.finish_sample()) {
        (Some(mut a), Some(b)) if a.names == b.names => {
            a.extend(&b);
            Some(a)
        }
        (a, b) => b.or(a),
    };
    rec
}

/// Fixed stepping: `t_k = start + k h` (no accumulated rounding), the last step cut to the
/// stop time; a discard fails the run (there is no smaller step to retry with).
fn run_fixed(
    r: &mut Runner<'_>,
    rec: &mut Record,
    settings: &Settings,
    order: &[usize],
    h: f64,
    progress: &mut impl Watch,
) -> Result<End, StepFailure> {
    let eps = 1e-12 * settings.stop.abs().max(1.0);
    let mut t = settings.start;
    let mut k: u64 = 0;
    while t < settings.stop - eps {
        let t_next = (settings.start + (k + 1) as f64 * h).min(settings.stop);
        let hk = t_next - t;
        r.step_or_fail(settings.coupling, order, t, hk)?;
        k += 1;
        t = t_next;
        if let Some(end) = accept(r, rec, settings, t, hk, progress)? {
            return Ok(end);
        }
    }
    Ok(End::StopTime)
}

/// Adaptive stepping: each step is tried from a checkpoint and the connected signals' change
/// over it is the error estimate (`|b - a| / (atol + rtol max(|a|, |b|))`); a step whose
/// error is above 1, whose discrete signals changed (an event: retried down to `min`), or
/// that an FMU discarded (fmi2Discard) is rolled back and retried smaller. The step grows by
/// at most 2 and shrinks by at most 10 per step; after a discard it stays below 0.9 times the
/// discarded step for the rest of the run (an FMU's longest step, such as the product FMUs'
/// `MAX_INTERNAL_STEPS`, is found in a few tries instead of every other step); a discard at
/// `min` fails the run.
fn run_adaptive(
    r: &mut Runner<'_>,
    rec: &mut Record,
    settings: &Settings,
    order: &[usize],
    control: AdaptiveStep,
    progress: &mut impl Watch,
) -> Result<End, StepFailure> {
    let AdaptiveStep {
        initial,
        min: hmin,
        max: hmax,
        rtol,
        atol,
    } = control;
    let eps = 1e-12 * settings.stop.abs().max(1.0);
    let mut t = settings.start;
    require_rollback(r.sys, t, "adaptive stepping", "use a fixed step")?;
    let at_min = |hk: f64| hk <= hmin * (1.0 + 1e-9);
    let mut h = initial;
    // the largest step to try: `max`, lowered by each discard
    let mut h_cap = hmax;
    // buffers reused from step to step
    let mut before = Checkpoint::new(r);
    let (mut other_before, mut other_after) = (Vec::new(), Vec::new());
    while t < settings.stop - eps {
        let hk = h.min(settings.stop - t);
        before.save(r, t)?;
        r.other_values(&mut other_before);
        let err = match r.step(settings.coupling, order, t, hk)? {
            Stepped::Discarded { component, message } => {
                if at_min(hk) {
                    return Err(r.fail(
                        t,
                        component,
                        format!("{message} (at the smallest step, {hmin} s)"),
                    ));
                }
                rec.discarded += 1;
                h_cap = (0.9 * hk).max(hmin);
                f64::INFINITY
            }
            Stepped::Done => {
                let mut err = 0.0f64;
                for (a, b) in before.slots.iter().zip(&r.slots) {
                    err = err.max((b - a).abs() / (atol + rtol * a.abs().max(b.abs())));
                }
                r.other_values(&mut other_after);
                if other_before != other_after && !at_min(hk) {
                    err = f64::INFINITY;
                }
                err
            }
        };
        if err <= 1.0 || at_min(hk) {
            t += hk;
            let grow = if err > 0.0 {
                (0.9 / err).clamp(0.25, 2.0)
            } else {
                2.0
            };
            h = (hk * grow).clamp(hmin, h_cap);
            if let Some(end) = accept(r, rec, settings, t, hk, progress)? {
                return Ok(end);
            }
        } else {
            rec.rejected += 1;
            before.restore(r, t, "rollback")?;
            let shrink = if err.is_finite() {
                (0.9 / err).clamp(0.1, 0.5)
            } else {
                0.25
            };
            h = (hk * shrink).max(hmin);
        }
    }
    Ok(End::StopTime)
}

/// The indicators' values now, into `out`.
fn indicators(r: &Runner<'_>, ev: &Events, t: f64, out: &mut Vec<f64>) -> Result<(), StepFailure> {
    out.clear();
    for v in &ev.indicators {
        out.push(read_f64(r.sys, v, t).map_err(|f| StepFailure {
            message: format!("event indicator `{}`: {}", v.name, f.message),
            ..f
        })?);
    }
    Ok(())
}

/// Whether an indicator is on: a Real above 0, a Boolean or Integer not 0.
fn on(x: f64) -> bool {
    x > 0.0
}

/// Whether indicator `k` changed between `a` and `b` (a Real: its sign; others: its value).
fn changed(ev: &Events, k: usize, a: f64, b: f64) -> bool {
    if ev.indicators[k].ty == VarType::Real {
        on(a) != on(b)
    } else {
        a != b
    }
}

/// Which connection slots a step holds constant while their value moves: those read by a
/// component that steps before the slot's source in a Gauss-Seidel round (every slot with
/// Jacobi coupling). Their change over a step is the error of holding them.
///
/// Only the outputs of `sources` count (the components whose indicators say where the action
/// is: their outputs are what changes fast during an event).
fn held_slots(r: &Runner<'_>, coupling: Coupling, order: &[usize], sources: &[usize]) -> Vec<bool> {
    let mut held = vec![false; r.slots.len()];
    let position = |c: usize| order.iter().position(|&o| o == c).unwrap_or(usize::MAX);
    for (to, inputs) in r.p.in_src.iter().enumerate() {
        for &(slot, _, _) in inputs {
            let from = (0..r.p.out_slot.len())
                .find(|&c| r.p.out_slot[c].contains(&slot))
                .unwrap_or(to);
            held[slot] |= sources.contains(&from)
                && (coupling == Coupling::Jacobi || position(to) <= position(from));
        }
    }
    held
}

/// Fixed steps with event location ([`Events`]).
fn run_events(
    r: &mut Runner<'_>,
    rec: &mut Record,
    settings: &Settings,
    order: &[usize],
    ev: &Events,
    step: f64,
    progress: &mut impl Watch,
) -> Result<End, StepFailure> {
    let sys = r.sys;
    let t0 = settings.start;
    require_rollback(sys, t0, "event location", "remove step.events")?;
    let eps = 1e-12 * settings.stop.abs().max(1.0);
    let n = ev.indicators.len();
    let discrete = ev.indicators.iter().any(|v| v.ty != VarType::Real);
    let (mut g, mut g_new, mut g_trial) = (Vec::new(), Vec::new(), Vec::new());
    indicators(r, ev, t0, &mut g)?;
    // each Real indicator's rate over the last step (NaN: not known yet)
    let mut rate = vec![f64::NAN; n];
    let mut before = Checkpoint::new(r);
    let mut t = t0;
    // the step while on, as the signal-change control sets it
    let mut h_on = ev.active_step;
    // each connected signal's largest size so far: a change is measured against it (a
    // signal passing through 0 would otherwise look like a large relative change)
    let mut sizes = vec![0.0f64; r.slots.len()];
    let sources: Vec<usize> = ev.indicators.iter().map(|v| v.component).collect();
    let held = held_slots(r, settings.coupling, order, &sources);
    // away from events the steps are those of the fixed stepping, t = anchor + k step
    // computed the same way (bit for bit: a run sees no difference until its first event)
    let (mut anchor, mut k_steps) = (t0, 0u64);
    while t < settings.stop - eps {
        let active = g.iter().any(|&x| on(x));
        let h = if active {
            h_on.min(settings.stop - t)
        } else {
            (anchor + (k_steps + 1) as f64 * step).min(settings.stop) - t
        };
        // save the states when this step may hold an event
        let near = (0..n).any(|k| {
            ev.indicators[k].ty == VarType::Real
                && !on(g[k])
                && (rate[k].is_nan() || g[k] + 2.0 * h * rate[k] > 0.0)
        });
        // (always while on: the signal-change control reads the slots saved with them)
        let saved = active || discrete || near;
        if saved {
            before.save(r, t)?;
        }
        r.step_or_fail(settings.coupling, order, t, h)?;
        indicators(r, ev, t + h, &mut g_new)?;
        let mut h_acc = h;
        let first_change = |gn: &[f64]| (0..n).any(|k| changed(ev, k, g[k], gn[k]));
        if first_change(&g_new) {
            if saved {
                let (hi, trials) = locate(
                    r,
                    &before,
                    settings,
                    order,
                    ev,
                    (t, h),
                    (&g, &g_new),
                    &mut g_trial,
                )?;
                indicators(r, ev, t + hi, &mut g_new)?;
                rec.events += 1;
                rec.event_trials += trials;
                h_acc = hi;
            } else {
                rec.events_unlocated += 1;
            }
        }
        for k in 0..n {
            rate[k] = (g_new[k] - g[k]) / h_acc;
        }
        if let Some(rtol) = ev.active_rtol {
            h_on = if active {
                signal_step(
                    r,
                    &before,
                    &held,
                    &mut sizes,
                    rtol,
                    h_acc,
                    ev.active_step,
                    step,
                )
            } else {
                // entering: start from the shortest
                ev.active_step
            };
        }
        std::mem::swap(&mut g, &mut g_new);
        if active || h_acc != h {
            t += h_acc;
            anchor = t;
            k_steps = 0;
        } else {
            k_steps += 1;
            t = (anchor + k_steps as f64 * step).min(settings.stop);
        }
        // land on the stop time rather than a hair before it
        if settings.stop - t <= eps {
            t = settings.stop;
        }
        if let Some(end) = accept(r, rec, settings, t, h_acc, progress)? {
            return Ok(end);
        }
    }
    Ok(End::StopTime)
}

/// Locates the first change of an indicator within the step `[t, t + h]` that changed one,
/// the FMUs now at `t + h` and their states at `t` in `before`: the bracket `[lo, hi]` (no
/// change at `lo`, a change at `hi`) narrowed by rollback to `ev.tolerance`, Illinois
/// secant guesses on the Real indicator that changed (bisection for a discrete one), the
/// trials' indicators read into `g_trial` (the run's buffer: no allocation). Leaves the FMUs
/// at `t + hi`; returns `hi` and the trial steps taken.
#[allow(clippy::too_many_arguments)]
fn locate<'a>(
    r: &mut Runner<'a>,
    before: &Checkpoint<'a>,
    settings: &Settings,
    order: &[usize],
    ev: &Events,
    (t, h): (f64, f64),
    (g, g_new): (&[f64], &[f64]),
    g_trial: &mut Vec<f64>,
) -> Result<(f64, usize), StepFailure> {
    let n = ev.indicators.len();
    let first_change = |gn: &[f64]| (0..n).any(|k| changed(ev, k, g[k], gn[k]));
    let (mut lo, mut hi) = (0.0, h);
    let k = (0..n)
        .find(|&k| changed(ev, k, g[k], g_new[k]))
        .unwrap_or(0);
    let real = ev.indicators[k].ty == VarType::Real;
    let (mut g_lo, mut g_hi) = (g[k], g_new[k]);
    let mut side = 0i8; // Illinois: which end was kept last
    let mut at_hi = true;
    let mut trials = 0;
    while hi - lo > ev.tolerance && trials < MAX_EVENT_TRIALS {
        let mut s = 0.5 * (lo + hi);
        if real && g_hi != g_lo {
            let secant = lo - g_lo * (hi - lo) / (g_hi - g_lo);
            // keep the trial inside the bracket, off its ends
            let margin = 0.05 * (hi - lo);
            s = secant.clamp(lo + margin, hi - margin);
        }
        before.restore(r, t, "event location: rollback")?;
        r.step_or_fail(settings.coupling, order, t, s)?;
        trials += 1;
        indicators(r, ev, t + s, g_trial)?;
        if first_change(g_trial) {
            hi = s;
            g_hi = g_trial[k];
            at_hi = true;
            if side == 1 {
                g_lo *= 0.5;
            }
            side = 1;
        } else {
            lo = s;
            g_lo = g_trial[k];
            at_hi = false;
            if side == -1 {
                g_hi *= 0.5;
            }
            side = -1;
        }
    }
    if !at_hi {
        before.restore(r, t, "event location: rollback")?;
        r.step_or_fail(settings.coupling, order, t, hi)?;
        trials += 1;
    }
    Ok((hi, trials))
}

/// The next step while an indicator is on, from how much the held signals changed over the
/// accepted step `h_acc` (the slots saved in `before` against the FMUs' now): each against
/// `ACTIVE_ATOL + rtol` times its largest size so far (`sizes`), the step scaled by
/// `0.9 / change` within [0.2, 2] and kept within [`active_step`, `step`].
#[allow(clippy::too_many_arguments)]
fn signal_step(
    r: &Runner<'_>,
    before: &Checkpoint<'_>,
    held: &[bool],
    sizes: &mut [f64],
    rtol: f64,
    h_acc: f64,
    active_step: f64,
    step: f64,
) -> f64 {
    let mut change = 0.0f64;
    for (k, size) in sizes.iter_mut().enumerate() {
        if !held[k] {
            continue;
        }
        let (a, b) = (before.slots[k], r.slots[k]);
        *size = size.max(a.abs()).max(b.abs());
        change = change.max((b - a).abs() / (ACTIVE_ATOL + rtol * *size));
    }
    let factor = if change > 0.0 {
        (0.9 / change).clamp(0.2, 2.0)
    } else {
        2.0
    };
    (h_acc * factor).clamp(active_step, step)
}

/// The one accept step of every stepping: books an accepted step of `h` ending at `t`,
/// records the row, reports progress, and says whether an end condition holds now.
fn accept(
    r: &mut Runner<'_>,
    rec: &mut Record,
    settings: &Settings,
    t: f64,
    h: f64,
    progress: &mut impl Watch,
) -> Result<Option<End>, StepFailure> {
    rec.steps += 1;
    rec.smallest_step = rec.smallest_step.min(h);
    rec.largest_step = rec.largest_step.max(h);
    r.record_row(rec, t)?;
    if progress.accepted(t, rec).is_break() {
        return Ok(Some(End::Interrupted));
    }
    end_condition(r.sys, settings, t)
}

fn end_condition(sys: &System, s: &Settings, t: f64) -> Result<Option<End>, StepFailure> {
    for v in &s.end_when {
        if read_f64(sys, v, t)? > 0.5 {
            return Ok(Some(End::Condition(format!("{} became true", v.name))));
        }
    }
    Ok(None)
}

/// Every connected output (the default recording), in connection order without repeats.
pub fn connected_outputs(sys: &System) -> Vec<VarRef> {
    let mut out: Vec<VarRef> = Vec::new();
    for c in &sys.connections {
        if !out
            .iter()
            .any(|v| v.component == c.from.component && v.vr == c.from.vr && v.ty == c.from.ty)
        {
            out.push(c.from.clone());
        }
    }
    out
}
