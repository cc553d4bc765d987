//! The `skipsim` Python module's native part, `skipsim._native`: each function takes the
//! command line the `skipsim` program would (built by the Python wrapper from keyword
//! arguments), parses it with the program's own parser and runs the same library code, so
//! that a value the program refuses is refused here with the same message. The Python side
//! (`python/skipsim/__init__.py`) turns the results into dicts, DataFrames and Arrow tables.
//!
//! While a run, sweep or optimisation steps, the GIL is released (`Python::detach`): other
//! Python threads run. Every tenth of a second the calling thread takes the GIL back for a
//! moment to let Python handle signals (Ctrl-C raises KeyboardInterrupt in the caller once
//! the work has stopped and written what it has) and to call the caller's progress function.
//! Python runs signal handlers on its main thread only, so the checks are made on the
//! calling thread: a run's steps call back on it; a sweep's or an optimisation's work runs on
//! a thread of its own while the calling thread watches ([`Bridge::watch`]).

use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::Parser;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

create_exception!(
    _native,
    Error,
    PyException,
    "A skipsim failure; its subclass says which kind."
);
create_exception!(
    _native,
    ScenarioError,
    Error,
    "What was given is wrong: a scenario, sweep or problem file, an SSP, a parameter or option value. Nothing was run."
);
create_exception!(
    _native,
    FmuError,
    Error,
    "An FMU cannot be opened, loaded or instantiated, or failed or hung in a call."
);
create_exception!(
    _native,
    RunError,
    Error,
    "The simulation failed (a step was refused, a base run did not reach its branch point)."
);
create_exception!(
    _native,
    OutputError,
    Error,
    "A file could not be written (an output folder in use, a full disk)."
);

/// The Python exception of an application error.
fn raise(e: skipsim::Error) -> PyErr {
    let m = e.message;
    match e.kind {
        skipsim::Kind::Scenario => ScenarioError::new_err(m),
        skipsim::Kind::Fmu => FmuError::new_err(m),
        skipsim::Kind::Run => RunError::new_err(m),
        skipsim::Kind::Output => OutputError::new_err(m),
        skipsim::Kind::Interrupted => PyKeyboardInterrupt::new_err(m),
    }
}

/// A command's arguments as the program's parser reads them.
#[derive(Parser)]
struct Command<T: clap::Args> {
    #[command(flatten)]
    args: T,
}

/// The program's parser on `argv` (the command's arguments, without the program's name): a
/// refusal is a ScenarioError with clap's message.
fn parse<T: clap::Args>(command: &str, argv: Vec<String>) -> PyResult<T> {
    Command::<T>::try_parse_from(std::iter::once(format!("skipsim {command}")).chain(argv))
        .map(|c| c.args)
        .map_err(|e| ScenarioError::new_err(e.to_string().trim_end().to_string()))
}

/// Between the work and Python: every `EVERY` the GIL is taken to handle signals and report
/// progress; a signal's exception (KeyboardInterrupt) stops the work and is kept to raise.
struct Bridge {
    stop: AtomicBool,
    pending: Mutex<Option<PyErr>>,
    last: Mutex<Instant>,
    progress: Option<Py<PyAny>>,
}

const EVERY: Duration = Duration::from_millis(100);

impl Bridge {
    fn new(progress: Option<Py<PyAny>>) -> Bridge {
        Bridge {
            stop: AtomicBool::new(false),
            pending: Mutex::new(None),
            last: Mutex::new(Instant::now()),
            progress,
        }
    }

    /// Called on the calling thread: every `EVERY`, signals and progress.
    fn poll(&self, args: impl FnOnce(Python<'_>) -> PyResult<Py<PyAny>>) {
        if self.stopped() {
            return; // an exception is pending: the work is stopping
        }
        {
            let mut last = self.last.lock().expect("lock");
            if last.elapsed() < EVERY {
                return;
            }
            *last = Instant::now();
        }
        Python::attach(|py| {
            let r = py.check_signals().and_then(|()| match &self.progress {
                Some(f) => args(py).and_then(|a| f.call1(py, (a,)).map(drop)),
                None => Ok(()),
            });
            if let Err(e) = r {
                self.stop.store(true, Ordering::Relaxed);
                self.pending.lock().expect("lock").get_or_insert(e);
            }
        });
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Runs `work` on a thread of its own while this (the calling, GIL-released) thread
    /// checks signals and reports `latest()` progress every [`EVERY`], until it ends.
    fn watch<R: Send>(
        &self,
        work: impl FnOnce() -> R + Send,
        latest: impl Fn(Python<'_>) -> PyResult<Py<PyAny>>,
    ) -> R {
        std::thread::scope(|s| {
            let handle = s.spawn(work);
            while !handle.is_finished() {
                std::thread::sleep(Duration::from_millis(10));
                self.poll(&latest);
            }
            match handle.join() {
                Ok(r) => r,
                Err(panic) => std::panic::resume_unwind(panic),
            }
        })
    }

    /// The exception the work was stopped by (a KeyboardInterrupt, or the progress
    /// function's own), if any.
    fn take(&self) -> Option<PyErr> {
        self.pending.lock().expect("lock").take()
    }
}

/// A finished run: its summary as JSON, its table's names, times and row-major values (as
/// little-endian float64 bytes, which the wrapper reads with numpy without a copy per
/// value), its folder and its replay page.
#[pyclass(module = "skipsim._native", frozen)]
struct RunResult {
    #[pyo3(get)]
    summary_json: String,
    #[pyo3(get)]
    names: Vec<String>,
    times: Vec<u8>,
    values: Vec<u8>,
    #[pyo3(get)]
    out: Option<String>,
    #[pyo3(get)]
    replay: Option<String>,
    #[pyo3(get)]
    plots: Vec<String>,
}

#[pymethods]
impl RunResult {
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.times)
    }
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.values)
    }
}

fn bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// `skipsim run ARGV...` with the results kept in memory; `out` false: nothing written.
#[pyfunction]
#[pyo3(signature = (argv, write, progress=None))]
fn run(
    py: Python<'_>,
    argv: Vec<String>,
    write: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<RunResult> {
    let args: skipsim::run::RunArgs = parse("run", argv)?;
    let mut request = skipsim::run::request::Request::of_args(&args);
    if !write {
        request.out = None;
    }
    let prepared = skipsim::run::request::prepare(&request).map_err(raise)?;
    let stop_hint = prepared.stop_hint();
    let bridge = Bridge::new(progress);
    let done = py.detach(|| {
        prepared.perform(|t| {
            bridge.poll(|py| {
                (t, stop_hint)
                    .into_pyobject(py)
                    .map(|o| o.unbind().into_any())
            });
            if bridge.stopped() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
    });
    if let Some(e) = bridge.take() {
        return Err(e);
    }
    let done = done.map_err(raise)?;
    let summary_json = serde_json::to_string(&done.outcome.summary)
        .map_err(|e| OutputError::new_err(e.to_string()))?;
    let r = &done.outcome.record;
    let path = |p: &std::path::Path| p.display().to_string();
    Ok(RunResult {
        summary_json,
        names: r.names.clone(),
        times: bytes(&r.times),
        values: bytes(&r.values),
        out: done.out.as_deref().map(path),
        replay: done.replay.as_deref().map(path),
        plots: done.plots.iter().map(|p| path(p)).collect(),
    })
}

/// `skipsim sweep ARGV...`; returns the table's path and the lines the program prints.
#[pyfunction]
#[pyo3(signature = (argv, progress=None))]
fn sweep(
    py: Python<'_>,
    argv: Vec<String>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(String, Vec<String>)> {
    let args: skipsim::sweep::SweepArgs = parse("sweep", argv)?;
    let bridge = Bridge::new(progress);
    let stop = &bridge.stop;
    // the throws' workers leave their progress here; the calling thread reports it
    let latest = Mutex::new((0usize, 0usize, 0usize));
    let done = py.detach(|| {
        bridge.watch(
            || {
                skipsim::sweep::command(
                    &args,
                    stop,
                    |p| *latest.lock().expect("lock") = (p.done, p.total, p.failed),
                    |_| {},
                )
            },
            |py| {
                let p = *latest.lock().expect("lock");
                p.into_pyobject(py).map(|o| o.unbind().into_any())
            },
        )
    });
    if let Some(e) = bridge.take() {
        return Err(e);
    }
    let done = done.map_err(raise)?;
    Ok((done.table.display().to_string(), done.lines))
}

/// `skipsim plan ARGV...`: the plan as JSON.
#[pyfunction]
fn plan(py: Python<'_>, argv: Vec<String>) -> PyResult<String> {
    let args: skipsim::plan::PlanArgs = parse("plan", argv)?;
    py.detach(|| skipsim::plan::run(&args)).map_err(raise)
}

/// `skipsim optimize ARGV...`: the folder's optimize.json as JSON and the printed lines.
#[pyfunction]
fn optimize(py: Python<'_>, argv: Vec<String>) -> PyResult<(String, Vec<String>)> {
    let args: skipsim::optimize::OptimizeArgs = parse("optimize", argv)?;
    let bridge = Bridge::new(None);
    let stop = &bridge.stop;
    let out = py.detach(|| {
        bridge.watch(
            || skipsim::optimize::optimize(&args, stop),
            |py| Ok(py.None()),
        )
    });
    if let Some(e) = bridge.take() {
        return Err(e);
    }
    let out = out.map_err(raise)?;
    if out.interrupted {
        return Err(PyKeyboardInterrupt::new_err(
            "interrupted: what was found so far is written; run the same call again to resume",
        ));
    }
    let summary = std::fs::read_to_string(args.out.join("optimize.json"))
        .map_err(|e| OutputError::new_err(format!("{}: {e}", args.out.display())))?;
    Ok((summary, out.lines))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("FmuError", py.get_type::<FmuError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add_class::<RunResult>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
