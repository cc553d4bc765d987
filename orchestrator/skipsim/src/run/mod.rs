//! `skipsim run`: a single FMU, an SSP system or a scenario file, run to its stop time or end
//! condition, recorded to `results.csv` and summarised in `summary.json`.

pub mod on;
pub mod request;

use std::path::{Path, PathBuf};

use clap::Args;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use cosim::master::{self, AdaptiveStep, Coupling, End, Record, Settings, Stepping};
use cosim::record::{Timing, write_csv};
use cosim::ssp::{SystemSpec, Value};
use cosim::system::{System, VarRef};

#[derive(Debug, Clone, Args)]
// a negative number is a value, not an option: `--heading -10` (checked like any other)
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// An .fmu, an .ssp/.ssd, or a scenario .toml (default: the rock-skipping scenario,
    /// scenarios/default.toml).
    pub file: Option<PathBuf>,
    /// Override a parameter or start value: `component.variable=value` (repeatable).
    #[arg(long = "set", value_name = "COMP.VAR=VALUE")]
    pub set: Vec<String>,
    /// Stop time (s).
    #[arg(long)]
    pub stop_time: Option<f64>,
    /// Fixed communication step (s).
    #[arg(long)]
    pub step: Option<f64>,
    /// Folder for results.csv and summary.json.
    #[arg(long, default_value = "results/run")]
    pub out: PathBuf,
    /// No progress bar, no status line.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON on stdout (implies no progress bar).
    #[arg(long)]
    pub json: bool,
    /// Time each component's FMI calls and print where the wall time went: each component's
    /// initialisation and fmi2DoStep time and share, and the master's (also in summary.json's
    /// `timing`; off by default: the clock reads cost a little on every call).
    #[arg(long)]
    pub timing: bool,
    /// Give up on a component whose fmi2DoStep has not returned after this many seconds: the
    /// run stops naming it, the results so far are written, and the instance is abandoned
    /// (never called again nor freed). Each step then runs on a thread of its own (some tens
    /// of microseconds per call).
    #[arg(long, value_name = "SECONDS")]
    pub step_timeout: Option<f64>,
    /// Record this variable (`component.variable`, or the variable's name for a single FMU;
    /// repeatable). Default: the scenario's outputs, else every connected output (every
    /// output of a single FMU).
    #[arg(long = "output", value_name = "VAR")]
    pub outputs: Vec<String>,
    /// Do not record the sampled track nor write replay.csv and replay.html (the 3-D replay
    /// written for every run of a system with the arm FMU's stone).
    #[arg(long)]
    pub no_replay: bool,
    /// Ignore the scenario's event indicators (`[step] events`): plain fixed steps.
    #[arg(long)]
    pub no_events: bool,
    /// Instantiate the FMUs with logging on and print their messages on stderr as they
    /// arrive (the planner's phases, re-plans and retries with their reasons; every refused
    /// call's reason).
    #[arg(long)]
    pub fmu_log: bool,
    /// How the results table is written: results.csv, results.parquet (zstd; pandas, polars
    /// and pyarrow read it with its columns typed), or both. A Parquet-only run still
    /// streams results.partial.csv while it runs, so that a killed run leaves its rows.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
}

/// How a table is written: `results.csv` (or `sweep.csv`), Parquet (`results.parquet`,
/// zstd; [`cosim::parquet`]), or both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    #[default]
    Csv,
    Parquet,
    Both,
}

impl Format {
    pub fn csv(self) -> bool {
        matches!(self, Format::Csv | Format::Both)
    }
    pub fn parquet(self) -> bool {
        matches!(self, Format::Parquet | Format::Both)
    }
}

/// The default scenario: `scenarios/default.toml` under the current folder, else in the
/// repository the binary was built in (`target/release/skipsim` -> `scenarios/`).
pub fn default_scenario() -> PathBuf {
    let here = PathBuf::from("scenarios/default.toml");
    if here.is_file() {
        return here;
    }
    std::env::current_exe()
        .ok()
        .and_then(|exe| {
            exe.ancestors()
                .map(|a| a.join("scenarios/default.toml"))
                .find(|p| p.is_file())
        })
        .unwrap_or(here)
}

/// Step settings of a scenario.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StepSpec {
    /// "fixed" (default) or "adaptive".
    pub mode: Option<String>,
    pub size: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    /// "gauss-seidel" (default) or "jacobi".
    pub coupling: Option<String>,
    /// Gauss-Seidel order by component name (default: derived from the feedthrough).
    pub order: Option<Vec<String>>,
    /// Order in which the components leave initialisation mode, each taking its inputs from
    /// those already out (default: declaration order).
    pub init_order: Option<Vec<String>>,
    /// Event indicators (`component.variable`, connected or not) whose changes inside a step
    /// are located and landed on (`master::Events`; fixed steps only).
    pub events: Option<Vec<String>>,
    /// Time to which events are located (s; default 1e-6).
    pub event_tolerance: Option<f64>,
    /// The step while an event indicator is on (s; default: the step); with `active_rtol`
    /// the shortest such step.
    pub active_step: Option<f64>,
    /// While an indicator is on, let the step follow the connected signals' change per step
    /// relative to their size (`master::Events::active_rtol`).
    pub active_rtol: Option<f64>,
}

/// A scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The system: an .ssp, .ssd or .fmu, relative to the scenario file.
    pub system: PathBuf,
    pub description: Option<String>,
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    #[serde(default)]
    pub step: StepSpec,
    /// Boolean outputs that end the run when one becomes true (`component.variable`, one
    /// name or a list).
    pub end_when: Option<OneOrMany>,
    /// Recorded variables (default: every connected output; a single FMU: its outputs).
    pub outputs: Option<Vec<String>>,
    /// Parameter and start values, `"component.variable" = value`.
    #[serde(default)]
    pub parameters: toml::Table,
    /// A launcher throw in physical terms (speed, angles in degrees, spin, height), turned into
    /// the arm FMU's rock initial state (`arm.rock.p0`, `quat0`, `v0`, `w0`) by the loader.
    pub launch: Option<crate::launch::LaunchSpec>,
    /// Values set when a Boolean output first becomes true, the run going on after
    /// ([`on`]): how a scenario throws a sweep's or a search's branched throw.
    #[serde(default)]
    pub on: Vec<on::OnSpec>,
}

/// One name or a list of names.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

impl OneOrMany {
    pub fn names(&self) -> Vec<String> {
        match self {
            OneOrMany::One(s) => vec![s.clone()],
            OneOrMany::Many(v) => v.clone(),
        }
    }
}

pub(crate) fn toml_value(key: &str, v: &toml::Value) -> Result<Value, String> {
    Ok(match v {
        toml::Value::Float(x) => Value::Real(*x),
        toml::Value::Integer(x) => Value::Integer(*x),
        toml::Value::Boolean(b) => Value::Boolean(*b),
        toml::Value::String(s) => Value::String(s.clone()),
        other => return Err(format!("parameter `{key}`: unsupported value {other}")),
    })
}

/// Parses `--set` values: true/false, integers, reals, otherwise a string.
pub fn parse_value(s: &str) -> Value {
    let t = s.trim();
    match t {
        "true" => Value::Boolean(true),
        "false" => Value::Boolean(false),
        _ => {
            if let Ok(i) = t.parse::<i64>() {
                Value::Integer(i)
            } else if let Ok(x) = t.parse::<f64>() {
                Value::Real(x)
            } else {
                Value::String(t.trim_matches('"').to_string())
            }
        }
    }
}

fn parse_set(s: &str) -> Result<(String, Value), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("--set `{s}`: expected component.variable=value"))?;
    Ok((k.trim().to_string(), parse_value(v)))
}

/// What a run needs, resolved from the file and the command line.
pub struct Job {
    pub spec: SystemSpec,
    pub scenario: Option<Scenario>,
    pub overrides: Vec<(String, Value)>,
    /// Time each component's FMI calls (`--timing`; the summary's `timing`).
    pub timing: bool,
    /// Give up on an fmi2DoStep after this long (`--step-timeout`).
    pub step_timeout: Option<std::time::Duration>,
    /// Record the sampled track for the 3-D replay (when the system has the stone).
    pub replay: bool,
    /// Ignore the scenario's event indicators (`--no-events`).
    pub no_events: bool,
    /// Log on in every FMU, its messages echoed to stderr (`--fmu-log`).
    pub fmu_log: bool,
    _keep: Option<cosim::ssp::Loaded>,
}

fn is_ext(p: &Path, ext: &str) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

impl Job {
    /// Refuses a scenario with `[[on]]` tables for `what` (a sweep, a study), whose runs set
    /// their own values and would not apply them: its throws would silently be other throws.
    pub fn without_on(&self, what: &str) -> Result<(), Error> {
        match &self.scenario {
            Some(sc) if !sc.on.is_empty() => Err(Error::scenario(format!(
                "the scenario has [[on]] tables, which {what} does not apply (its runs set \
                 their own values; a sweep or a search sets values at a condition with \
                 [branch]): give it a scenario without them"
            ))),
            _ => Ok(()),
        }
    }

    /// A file of the job's system as the user knows it (inside an `.ssp`: the archive's path
    /// and the entry, not the temporary folder it was unpacked into).
    pub fn user_path(&self, p: &Path) -> PathBuf {
        match &self._keep {
            Some(l) => l.user_path(p),
            None => p.to_path_buf(),
        }
    }
}

/// Reads FILE: an FMU (a system of one component named after its model identifier), an SSP,
/// or a scenario naming one of those.
pub fn job(file: &Path, sets: &[String]) -> Result<Job, Error> {
    let mut scenario = None;
    let mut overrides = Vec::new();
    let system_path = if is_ext(file, "toml") {
        let text = std::fs::read_to_string(file)
            .map_err(|e| Error::scenario(format!("{}: {e}", file.display())))?;
        let sc: Scenario = toml::from_str(&text)
            .map_err(|e| Error::scenario(format!("{}: {e}", file.display())))?;
        for (k, v) in &sc.parameters {
            overrides.push((
                k.clone(),
                toml_value(k, v)
                    .map_err(|e| Error::scenario(format!("{}: {e}", file.display())))?,
            ));
        }
        if let Some(l) = &sc.launch {
            l.launch()
                .check()
                .map_err(|e| Error::scenario(format!("{}: [launch] {e}", file.display())))?;
            let state = l.launch().parameters();
            if let Some(k) = sc
                .parameters
                .keys()
                .find(|k| state.iter().any(|(n, _)| n == *k))
            {
                return Err(Error::scenario(format!(
                    "{}: `{k}` and [launch] both set the rock's initial state: keep one",
                    file.display()
                )));
            }
            overrides.extend(state);
        }
        let p = file.parent().unwrap_or(Path::new(".")).join(&sc.system);
        scenario = Some(sc);
        p
    } else {
        file.to_path_buf()
    };
    // a --set overrides the scenario's value; the same key set twice on the command line is
    // a mistake, not an order to rely on
    let mut given: Vec<(String, &str)> = Vec::new();
    for s in sets {
        let (k, v) = parse_set(s).map_err(Error::scenario)?;
        if let Some((_, earlier)) = given.iter().find(|(g, _)| *g == k) {
            return Err(Error::scenario(format!(
                "--set `{k}` is given twice (`{earlier}` and `{s}`): give it once"
            )));
        }
        given.push((k.clone(), s.as_str()));
        overrides.push((k, v));
    }
    let (spec, keep) = if is_ext(&system_path, "fmu") {
        (SystemSpec::of_fmu(&system_path)?, None)
    } else if is_ext(&system_path, "ssp") || is_ext(&system_path, "ssd") {
        let loaded = cosim::ssp::load(&system_path)?;
        (loaded.spec().clone(), Some(loaded))
    } else {
        return Err(Error::scenario(format!(
            "{}: expected an .fmu, .ssp, .ssd or scenario .toml",
            system_path.display()
        )));
    };
    Ok(Job {
        spec,
        scenario,
        overrides,
        timing: false,
        step_timeout: None,
        replay: false,
        no_events: false,
        fmu_log: false,
        _keep: keep,
    })
}

/// The outcome of a run, with what is written.
pub struct Outcome {
    pub record: Record,
    pub summary: Summary,
}

/// How a run ended: summary.json's `status` and a sweep table's `status` column, in the
/// same words (`ok`, `no-throw`, `failed`, `interrupted`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// The stop time or an end condition was reached.
    Ok,
    /// The run ended as planned, but the planner refused the throw (`planner.plan.ok` false:
    /// infeasible within the limits); the arm never threw.
    NoThrow,
    /// A component failed (the record is kept up to the failure).
    Failed,
    /// Stopped by Ctrl-C or a termination signal (the record is kept up to then).
    Interrupted,
}

impl Status {
    /// The status and the sentence of why a run ended, from its end and the planner's
    /// `plan.ok` (none without a planner).
    pub fn of(end: &End, plan_ok: Option<bool>) -> (Status, String) {
        let (status, why) = match end {
            End::StopTime => (Status::Ok, "stop time reached".to_string()),
            End::Condition(c) => (Status::Ok, c.clone()),
            End::Failed(f) => (Status::Failed, f.to_string()),
            End::Interrupted => (Status::Interrupted, "interrupted".to_string()),
        };
        match (status, plan_ok) {
            (Status::Ok, Some(false)) => (Status::NoThrow, why),
            _ => (status, why),
        }
    }

    /// The word the files write.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NoThrow => "no-throw",
            Status::Failed => "failed",
            Status::Interrupted => "interrupted",
        }
    }

    /// The status a file wrote (`None` for another word).
    pub fn from_name(s: &str) -> Option<Status> {
        [
            Status::Ok,
            Status::NoThrow,
            Status::Failed,
            Status::Interrupted,
        ]
        .into_iter()
        .find(|x| x.name() == s)
    }
}

/// The planner's `plan.ok` now, if the system has a planner.
pub fn plan_ok(sys: &System) -> Option<bool> {
    sys.variable_path("planner.plan.ok")
        .ok()
        .and_then(|v| sys.get_f64(&v).ok())
        .map(|x| x > 0.5)
}

/// One component of the system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentSummary {
    pub name: String,
    pub fmu: String,
    pub model: String,
    pub guid: String,
}

/// The stepping the run used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "lowercase")]
pub enum SteppingSummary {
    Fixed {
        step_s: f64,
    },
    Adaptive {
        initial_s: f64,
        min_s: f64,
        max_s: f64,
        rtol: f64,
        atol: f64,
    },
}

/// Event location's counts (`[step] events`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EventCounts {
    pub located: usize,
    pub trial_steps: usize,
    pub unlocated: usize,
}

/// The sweep point a run is (`skipsim sweep` writes its runs' summaries with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    pub index: usize,
    pub values: std::collections::BTreeMap<String, serde_json::Value>,
}

/// `summary.json`: what ran, how it stepped, how it ended, and for the rock-skipping system
/// what the throw achieved (its headline at the top, the whole report in `rockskip`) and the
/// scene the replay draws. Numbers that are not finite are written as `null`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub system: String,
    pub status: Status,
    /// Why the run ended (the stop time, the end condition that became true, the failure).
    pub end: String,
    pub components: Vec<ComponentSummary>,
    /// `gauss-seidel` or `jacobi`.
    pub coupling: String,
    pub order: Option<Vec<String>>,
    pub stepping: SteppingSummary,
    pub start_s: f64,
    pub stop_s: f64,
    pub end_s: f64,
    pub sim_s: f64,
    pub steps: usize,
    pub rejected_steps: usize,
    pub discarded_steps: usize,
    pub events: Option<EventCounts>,
    pub smallest_step_s: Option<f64>,
    pub largest_step_s: Option<f64>,
    pub init_iterations: usize,
    pub timing: Option<Timing>,
    pub wall_s: f64,
    pub real_time_factor: Option<f64>,
    /// Every recorded variable's last value (`null`: NaN).
    #[serde(rename = "final")]
    pub last: std::collections::BTreeMap<String, Option<f64>>,
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub headline: Option<crate::report::Headline>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rockskip: Option<crate::report::Rockskip>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<crate::replay::Scene>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_point: Option<SweepPoint>,
}

/// Builds, initialises and runs a job. Build and initialisation failures are errors; a
/// failure while stepping keeps the record and is reported in it.
pub fn execute(
    job: &Job,
    stop_override: Option<f64>,
    step_override: Option<f64>,
    outputs: &[String],
    watch: impl master::Watch,
) -> Result<(System, Outcome), Error> {
    let log = fmi2::import::InstantiateOptions {
        logging_on: job.fmu_log,
        echo_log: job.fmu_log,
        ..Default::default()
    };
    let sys = System::load_with(&job.spec, &log)?;
    if job.timing {
        sys.enable_timing();
    }
    let (mut settings, init_order) = settings(job, &sys, stop_override, step_override, outputs)?;
    if job.replay {
        settings.sample = crate::replay::sampling(&sys);
    }
    let ons = on::checked(job.scenario.as_ref().map_or(&[], |s| &s.on), &sys)?;
    let iterations = initialise(job, &sys, &settings, &init_order, &[])?;
    on::try_values(&sys, &ons)?;
    let (settings, mut rec) = if ons.is_empty() {
        let rec = master::run_watched(&sys, &settings, watch);
        (settings, rec)
    } else {
        on::run(&sys, settings, &ons, watch)
    };
    fmu_names(job, &mut rec);
    let summary = outcome_summary(&sys, job, &settings, &rec, iterations);
    Ok((
        sys,
        Outcome {
            record: rec,
            summary,
        },
    ))
}

/// Puts every component through initialisation: the system's and the job's parameter
/// values, then `extra` (a sweep point, a launch), then the initial fixed point in
/// `init_order`. Returns the fixed-point iterations.
pub fn initialise(
    job: &Job,
    sys: &System,
    settings: &Settings,
    init_order: &[usize],
    extra: &[(String, Value)],
) -> Result<usize, Error> {
    let mut values = job.overrides.clone();
    values.extend_from_slice(extra);
    // shared quantities are fanned out (and a component's disagreeing setting refused) by
    // System::apply inside enter_initialization
    sys.enter_initialization(&job.spec, &values, settings.start, Some(settings.stop))
        .map_err(Error::refused_values)?;
    sys.shared_parameters_agree()?;
    sys.exit_initialization(init_order)
        .map_err(Error::refused_values)
}

/// A single FMU's record with its variables' own names, as fmpy records them (the
/// component's prefix removed); a system's record is left as it is.
pub fn fmu_names(job: &Job, rec: &mut Record) {
    rec.names = own_names(job, &rec.names);
}

/// The names `results.csv` gives the recorded `names`: for a single FMU its variables' own
/// (the component's prefix removed), else as they are.
pub fn own_names(job: &Job, names: &[String]) -> Vec<String> {
    match job.spec.components.as_slice() {
        [only] => {
            let prefix = format!("{}.", only.name);
            names
                .iter()
                .map(|n| n.strip_prefix(&prefix).unwrap_or(n).to_string())
                .collect()
        }
        _ => names.to_vec(),
    }
}

/// The summary of a finished run, with the rock-skipping report's keys at the top level
/// when the record has them.
pub fn outcome_summary(
    sys: &System,
    job: &Job,
    settings: &Settings,
    rec: &Record,
    iterations: usize,
) -> Summary {
    let mut summary = summary(sys, job, settings, rec, iterations);
    if let Some(r) = crate::report::rockskip(sys, rec) {
        summary.headline = Some(r.headline());
        summary.rockskip = Some(r);
    }
    if sys.variable_path("arm.rock.p[1]").is_ok() {
        summary.scene = Some(crate::replay::scene(sys));
    }
    summary
}

/// The most steps a run may take (its finest step over its length): 1e8 steps of the default
/// system's 61 recorded columns would be about 70 GB of results.csv.
pub const MAX_STEPS: f64 = 1e8;

/// The distance from `x` to the next double.
fn ulp(x: f64) -> f64 {
    f64::from_bits(x.to_bits() + 1) - x
}

/// Refuses, for `field`, a variable the model never changes during a run (a constant or a
/// parameter): an end condition or an event on it would never fire.
fn can_change(sys: &System, v: &VarRef, field: &str) -> Result<(), Error> {
    let c = &sys.components[v.component];
    let name = v
        .name
        .strip_prefix(&format!("{}.", c.name))
        .unwrap_or(&v.name);
    let Some(var) = c
        .description()
        .model_variables
        .variables
        .iter()
        .find(|x| x.name == name)
    else {
        return Ok(());
    };
    match (var.causality(), var.variability()) {
        (_, "constant") => Err(Error::scenario(format!(
            "{field} `{}` is a constant, which never changes: expected an output or a local \
             variable",
            v.name
        ))),
        (c @ ("parameter" | "calculatedParameter"), variability) => Err(Error::scenario(format!(
            "{field} `{}` is a {variability} {c}, which changes only when it is set, never by \
             the model during a run: expected an output or a local variable",
            v.name
        ))),
        _ => Ok(()),
    }
}

/// The run settings of a job on a loaded system, and the initialisation order: the times,
/// the stepping and coupling, the orders, the end conditions, what is recorded and the events,
/// each checked where it is read ([`times`], [`stepping`], ...), and the run's size as a whole.
pub fn settings(
    job: &Job,
    sys: &System,
    stop_override: Option<f64>,
    step_override: Option<f64>,
    outputs: &[String],
) -> Result<(Settings, Vec<usize>), Error> {
    let sc = job.scenario.as_ref();
    let st = sc.map(|s| s.step.clone()).unwrap_or_default();
    let (start, stop) = times(job, stop_override)?;
    let default_step = if job.spec.components.len() == 1 {
        sys.components[0]
            .description()
            .default_experiment
            .as_ref()
            .and_then(|d| d.step_size)
    } else {
        None
    };
    let size = step_override.or(st.size).or(default_step).unwrap_or(1e-3);
    if !(size.is_finite() && size > 0.0) {
        return Err(Error::scenario(format!("step {size:?} s must be positive")));
    }
    let stepping = stepping(&st, size, step_override)?;
    let coupling = match st.coupling.as_deref().unwrap_or("gauss-seidel") {
        "gauss-seidel" => Coupling::GaussSeidel,
        "jacobi" => Coupling::Jacobi,
        other => {
            return Err(Error::scenario(format!(
                "step.coupling `{other}`: expected gauss-seidel or jacobi"
            )));
        }
    };
    let order = component_order(sys, &st.order).map_err(|e| e.context("step.order"))?;
    let init_order = component_order(sys, &st.init_order)
        .map_err(|e| e.context("step.init_order"))?
        .unwrap_or_else(|| (0..sys.components.len()).collect());
    let end_when = end_conditions(sc, sys)?;
    let record = recorded(job, sys, outputs)?;
    let events = match &st.events {
        Some(list) if !list.is_empty() && !job.no_events => Some(events(sys, &st, list, size)?),
        _ => None,
    };
    check_size(start, stop, &stepping, events.as_ref(), record.len())?;
    let order_used = order.unwrap_or_else(|| sys.derived_order());
    Ok((
        Settings {
            start,
            stop,
            coupling,
            stepping,
            order: Some(order_used),
            end_when,
            record,
            step_timeout: job.step_timeout,
            sample: None,
            events,
        },
        init_order,
    ))
}

/// The run's start and stop times (s): `--stop-time`, the scenario's, the system's default
/// experiment; a finite start before the stop.
fn times(job: &Job, stop_override: Option<f64>) -> Result<(f64, f64), Error> {
    let sc = job.scenario.as_ref();
    let start = sc
        .and_then(|s| s.start_time)
        .or(job.spec.start_time)
        .unwrap_or(0.0);
    let stop = stop_override
        .or(sc.and_then(|s| s.stop_time))
        .or(job.spec.stop_time)
        .ok_or_else(|| {
            Error::scenario("no stop time: give --stop-time (the system has no default experiment)")
        })?;
    if !start.is_finite() {
        return Err(Error::scenario(format!(
            "start_time {start:?} s: expected a finite time"
        )));
    }
    if !(stop.is_finite() && stop > start) {
        return Err(Error::scenario(format!(
            "stop time {stop:?} s is not after the start {start:?} s"
        )));
    }
    Ok((start, stop))
}

/// The scenario's `[step] mode` at the base step `size`: fixed, or adaptive within its bounds
/// (a `--step` turns an adaptive scenario into fixed steps of that size).
fn stepping(st: &StepSpec, size: f64, step_override: Option<f64>) -> Result<Stepping, Error> {
    Ok(match st.mode.as_deref().unwrap_or("fixed") {
        "fixed" => Stepping::Fixed { step: size },
        "adaptive" if step_override.is_some() => Stepping::Fixed { step: size },
        "adaptive" => {
            let a = AdaptiveStep {
                initial: size,
                min: st.min.unwrap_or(size * 1e-3),
                max: st.max.unwrap_or(size * 100.0),
                rtol: st.rtol.unwrap_or(1e-3),
                atol: st.atol.unwrap_or(1e-6),
            };
            for (name, x) in [
                ("step.min", a.min),
                ("step.max", a.max),
                ("step.rtol", a.rtol),
                ("step.atol", a.atol),
            ] {
                if !(x.is_finite() && x > 0.0) {
                    return Err(Error::scenario(format!(
                        "{name} = {x:?}: expected a positive number"
                    )));
                }
            }
            if !(a.min <= a.initial && a.initial <= a.max) {
                return Err(Error::scenario(format!(
                    "step.min {:?} s <= step.size {:?} s <= step.max {:?} s does not hold",
                    a.min, a.initial, a.max
                )));
            }
            Stepping::Adaptive(a)
        }
        other => {
            return Err(Error::scenario(format!(
                "step.mode `{other}`: expected fixed or adaptive"
            )));
        }
    })
}

/// The components of an order (`step.order`, `step.init_order`) by index; every component
/// exactly once.
fn component_order(sys: &System, list: &Option<Vec<String>>) -> Result<Option<Vec<usize>>, Error> {
    let Some(names) = list else { return Ok(None) };
    let idx = names
        .iter()
        .map(|n| sys.component(n))
        .collect::<Result<Vec<_>, _>>()?;
    let mut sorted = idx.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != sys.components.len() || idx.len() != sorted.len() {
        return Err(Error::scenario(format!(
            "order {names:?} must name every component exactly once"
        )));
    }
    Ok(Some(idx))
}

/// The scenario's `end_when`: Booleans that can change during the run.
fn end_conditions(sc: Option<&Scenario>, sys: &System) -> Result<Vec<VarRef>, Error> {
    sc.and_then(|s| s.end_when.as_ref())
        .map(OneOrMany::names)
        .unwrap_or_default()
        .iter()
        .map(|p| on::condition(sys, p, "end_when"))
        .collect()
}

/// What is recorded: the `--output`s (a single FMU's by its own names), else the scenario's
/// `outputs`, else every output of an unconnected system's components, else the connected
/// outputs.
fn recorded(job: &Job, sys: &System, outputs: &[String]) -> Result<Vec<VarRef>, Error> {
    let sc = job.scenario.as_ref();
    let single = (job.spec.components.len() == 1).then(|| job.spec.components[0].name.clone());
    let qualified: Vec<String> = outputs
        .iter()
        .map(|o| match &single {
            Some(c) if !o.starts_with(&format!("{c}.")) => format!("{c}.{o}"),
            _ => o.clone(),
        })
        .collect();
    let chosen = if qualified.is_empty() {
        sc.and_then(|s| s.outputs.clone())
    } else {
        Some(qualified)
    };
    // a variable asked for twice would be two identical columns of one name: a mistake, as a
    // `--set` given twice is
    if let Some(list) = &chosen
        && let Some((i, p)) = list
            .iter()
            .enumerate()
            .find(|(i, p)| list[..*i].contains(p))
    {
        let first = list.iter().position(|q| q == p).unwrap_or(i);
        return Err(Error::scenario(format!(
            "outputs: `{p}` is asked for twice (entries {} and {}): give it once",
            first + 1,
            i + 1
        )));
    }
    Ok(match chosen.as_ref() {
        Some(list) => list
            .iter()
            .map(|p| {
                sys.variable_path(p)
                    .map_err(|e| Error::scenario(format!("outputs: {e}")))
            })
            .collect::<Result<Vec<_>, _>>()?,
        None if job.spec.connections.is_empty() => {
            // every output of every component
            let mut v = Vec::new();
            for c in &sys.components {
                for var in &c.description().model_variables.variables {
                    if var.causality() == "output" {
                        v.push(sys.variable(&c.name, &var.name)?);
                    }
                }
            }
            v
        }
        None => master::connected_outputs(sys),
    })
}

/// Event location on the indicators `list` (`step.events`), with the scenario's tolerance
/// and active step (never coarser than the base step `size`: a finer `--step` refines the
/// contacts too).
fn events(
    sys: &System,
    st: &StepSpec,
    list: &[String],
    size: f64,
) -> Result<master::Events, Error> {
    let indicators = list
        .iter()
        .map(|p| {
            let v = sys
                .variable_path(p)
                .map_err(|e| Error::scenario(format!("step.events: {e}")))?;
            can_change(sys, &v, "step.events")?;
            Ok(v)
        })
        .collect::<Result<Vec<_>, Error>>()?;
    let tolerance = st.event_tolerance.unwrap_or(1e-6);
    let declared = st.active_step.unwrap_or(size);
    let active_step = declared.min(size);
    for (name, x) in [
        ("step.event_tolerance", tolerance),
        ("step.active_step", active_step),
    ] {
        if !(x.is_finite() && x > 0.0) {
            return Err(Error::scenario(format!(
                "{name} = {x} s: expected a positive time"
            )));
        }
    }
    if tolerance >= declared {
        return Err(Error::scenario(format!(
            "step.event_tolerance = {tolerance:?} s: an event is located to within less \
             than the step near it (step.active_step = {declared:?} s)"
        )));
    }
    if let Some(x) = st.active_rtol
        && !(x.is_finite() && x > 0.0)
    {
        return Err(Error::scenario(format!(
            "step.active_rtol = {x}: expected a positive number"
        )));
    }
    Ok(master::Events {
        indicators,
        tolerance,
        active_step,
        active_rtol: st.active_rtol,
    })
}

/// The run is bounded: at most [`MAX_STEPS`] of its finest step (what that means in
/// results.csv is said), and a step that can advance the time where the run is.
fn check_size(
    start: f64,
    stop: f64,
    stepping: &Stepping,
    events: Option<&master::Events>,
    recorded: usize,
) -> Result<(), Error> {
    let finest = match stepping {
        Stepping::Fixed { step } => *step,
        Stepping::Adaptive(a) => a.min,
    };
    let finest = events.map_or(finest, |e| finest.min(e.active_step));
    let steps = (stop - start) / finest;
    if steps > MAX_STEPS {
        let cells = steps * (recorded + 1) as f64;
        return Err(Error::scenario(format!(
            "{steps:.3e} steps of {finest:?} s from {start:?} to {stop:?} s (about {:.1e} bytes \
             of results.csv): at most {MAX_STEPS:e} steps; a shorter run or a coarser step",
            12.0 * cells
        )));
    }
    let far = start.abs().max(stop.abs());
    if (start + finest) - start < 0.5 * finest || (stop - finest) == stop {
        return Err(Error::scenario(format!(
            "a step of {finest:?} s cannot advance the time near {far:?} s (a double's \
             resolution there is {:?} s): start the run nearer t = 0",
            ulp(far)
        )));
    }
    Ok(())
}

fn summary(sys: &System, job: &Job, s: &Settings, rec: &Record, init_iterations: usize) -> Summary {
    let (status, end) = Status::of(&rec.end, plan_ok(sys));
    let finite = |x: f64| x.is_finite().then_some(x);
    let last = rec
        .names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let v = rec.times.len().checked_sub(1).map(|r| rec.row(r)[i]);
            (n.clone(), v.and_then(finite))
        })
        .collect();
    let stepping = match s.stepping {
        Stepping::Fixed { step } => SteppingSummary::Fixed { step_s: step },
        Stepping::Adaptive(AdaptiveStep {
            initial,
            min,
            max,
            rtol,
            atol,
        }) => SteppingSummary::Adaptive {
            initial_s: initial,
            min_s: min,
            max_s: max,
            rtol,
            atol,
        },
    };
    let sim = rec.end_time - s.start;
    let stepped = rec.steps > 0;
    Summary {
        system: sys.name.clone(),
        status,
        end,
        components: sys
            .components
            .iter()
            .zip(&job.spec.components)
            .map(|(c, spec)| ComponentSummary {
                name: c.name.clone(),
                fmu: job.user_path(&spec.source).display().to_string(),
                model: c.description().model_name.clone(),
                guid: c.description().guid.clone(),
            })
            .collect(),
        coupling: match s.coupling {
            Coupling::GaussSeidel => "gauss-seidel",
            Coupling::Jacobi => "jacobi",
        }
        .to_string(),
        order: s
            .order
            .as_ref()
            .map(|o| o.iter().map(|&i| sys.components[i].name.clone()).collect()),
        stepping,
        start_s: s.start,
        stop_s: s.stop,
        end_s: rec.end_time,
        sim_s: sim,
        steps: rec.steps,
        rejected_steps: rec.rejected,
        discarded_steps: rec.discarded,
        events: s.events.as_ref().map(|_| EventCounts {
            located: rec.events,
            trial_steps: rec.event_trials,
            unlocated: rec.events_unlocated,
        }),
        smallest_step_s: stepped.then_some(rec.smallest_step),
        largest_step_s: stepped.then_some(rec.largest_step),
        init_iterations,
        timing: job.timing.then(|| Timing::of(sys, rec)),
        wall_s: rec.wall_s,
        real_time_factor: (rec.wall_s > 0.0)
            .then(|| sim / rec.wall_s)
            .and_then(finite),
        last,
        headline: None,
        rockskip: None,
        scene: None,
        sweep_point: None,
    }
}

/// Writes the outcome into `folder`: results.csv (the partial results the run streamed, if
/// `streamed`, or written now), and with a sampled track replay.csv and replay.html, beside
/// whatever is already staged (the plots); then summary.json, listing the files, and the
/// commit that moves them in ([`crate::output::Folder::commit`]). Returns the replay page.
pub fn write(
    folder: &crate::output::Folder,
    out: &Outcome,
    streamed: bool,
    format: Format,
) -> Result<Option<PathBuf>, Error> {
    let stage = folder.staging();
    if !streamed && format.csv() {
        write_csv(&stage.join("results.csv"), &out.record)?;
    }
    if format.parquet() {
        let r = &out.record;
        cosim::parquet::write_record(
            &stage.join("results.parquet"),
            &r.names,
            &r.times,
            &r.values,
        )?;
    }
    let mut summary = serde_json::to_value(&out.summary).map_err(Error::output)?;
    let page = match &out.record.sampled {
        Some(track) if !track.times.is_empty() => {
            crate::replay::write_track(stage, track).map_err(Error::output)?;
            let title = folder
                .dir()
                .canonicalize()
                .ok()
                .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "run".into());
            crate::replay::write_page(stage, track, &summary, &title).map_err(Error::output)?;
            Some(folder.dir().join(crate::replay::PAGE))
        }
        _ => None,
    };
    summary["files"] = serde_json::json!(folder.files()?);
    let json = serde_json::to_string_pretty(&summary).map_err(Error::output)?;
    crate::output::write_atomic(
        &stage.join(crate::output::SUMMARY),
        (json + "\n").as_bytes(),
    )?;
    folder.commit()?;
    Ok(page)
}

/// [`write`] into `dir`, claimed for the time of the writing.
pub fn write_to(dir: &Path, out: &Outcome) -> Result<Option<PathBuf>, Error> {
    let folder = crate::output::Folder::claim(dir, "skipsim")?;
    write(&folder, out, false, Format::Csv)
}

/// The plots of a rock-skipping run into `dir` (PNG and SVG; a run's folder's staging, for
/// [`write`] to commit); nothing for other systems.
pub fn plots(dir: &Path, out: &Outcome) -> Result<Vec<PathBuf>, Error> {
    let Some(r) = &out.summary.rockskip else {
        return Ok(Vec::new());
    };
    let model = models::ArmModel::from_name(r.robot.as_deref().unwrap_or_default());
    let scene = models::Scene::load(models::data_dir()).map_err(Error::output)?;
    let arm = models::Arm::load(&scene, Some(model)).map_err(Error::output)?;
    let phase_names: Vec<(f64, String)> = out
        .summary
        .scene
        .iter()
        .flat_map(|s| &s.phases)
        .map(|p| (f64::from(p.value), p.name.clone()))
        .collect();
    crate::plots::rockskip(dir, &out.record, r, &phase_names, &arm.arm_limits())
        .map_err(Error::output)
}
