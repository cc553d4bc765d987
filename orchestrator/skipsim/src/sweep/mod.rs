//! `skipsim sweep`: many throws of one scenario over a design of parameter values, in
//! parallel, into one table.
//!
//! A sweep file (TOML) names a base scenario, the factors (FMU variables, or the launcher's
//! `launch.*` pseudo-factors) with their levels or ranges, and the design:
//!
//! - `grid`: every combination of the levels (a range `{ min, max, levels }` gives evenly
//!   spaced levels);
//! - `random`: `samples` points, each factor drawn uniformly from its range or levels
//!   (ChaCha8 seeded with `seed`: the same design on every machine and in every shard).
//!
//! Branching: with `[branch]`, the base scenario runs once with the `hold` values (e.g. the
//! planner's `hold_at_load_up`) until the Boolean output `when` becomes true (the arm at rest
//! at the load-up posture); every component's state is then saved (fmi2GetFMUstate) and
//! serialised, and every throw starts from it: the state is restored, the point's values and
//! the `go` values set, and the throw runs for `throw_time`. That is only valid when every
//! factor is a tunable parameter (FMI variability `tunable`); otherwise each point runs the
//! whole scenario and the sweep says why.
//!
//! Workers: one thread per core (`--jobs`), each with its own instances of every FMU (the
//! FMUs keep no global state), taking the next point from a shared counter. `--shard i/n`
//! runs the points with index `k % n == i - 1`; `skipsim merge` joins shard tables.
//!
//! The parts: [`design`](design_points) (factors, levels, grid and random points, shards),
//! `branch` (the base run to the branch point and its saved states), `journal` (resuming a
//! killed sweep) and `table` (the rows, merging shards, the best throw, the files written);
//! this module runs the throws on the workers.

mod branch;
mod command;
mod design;
mod journal;
mod table;

pub use branch::*;
pub use command::{CommandProgress, Done as CommandDone, command};
pub use design::*;
pub use journal::*;
pub use table::*;

use crate::error::Error;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use clap::Args;
use serde::Deserialize;

use crate::launch::{Launch, LaunchSpec};
use crate::run::{self, Job, OneOrMany};
use cosim::master::{self, Settings};
use cosim::ssp::Value;
use cosim::system::System;

#[derive(Debug, Clone, Args)]
// a negative number is a value, not an option: `--heading -10` (checked like any other)
#[command(allow_negative_numbers = true)]
pub struct SweepArgs {
    /// The sweep file (TOML).
    pub file: PathBuf,
    /// Output directory (sweep.csv, sweep.json, plots).
    #[arg(long, default_value = "results/sweep")]
    pub out: PathBuf,
    /// Run only shard i of n (1-based): the points with index k % n == i - 1.
    #[arg(long)]
    pub shard: Option<String>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override the design's number of random samples.
    #[arg(long)]
    pub samples: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Progress as JSON lines on stderr (for a scheduler's log): at most one a second and one
    /// at the end, each with throws done, failed, the total, throws per second and the
    /// seconds left.
    #[arg(long)]
    pub progress_json: bool,
    /// Start over even if the output folder holds an unfinished run of this sweep (by default
    /// it is resumed: the throws in its journal are kept, the others run).
    #[arg(long)]
    pub fresh: bool,
    /// Also write the 3-D replay of these points (0-based indices into the design, as
    /// sweep.csv's `index`): each throw is run again with the replay's track recorded (the
    /// base run too, when the throws branch) into OUT/replay-INDEX/ (replay.html, replay.csv,
    /// results.csv, summary.json).
    #[arg(long, value_name = "INDEX,...", value_delimiter = ',')]
    pub replay: Vec<usize>,
    /// The table's formats: sweep.csv is always written (merging, resuming and `optimize
    /// --grid` read it); `parquet` or `both` add sweep.parquet (zstd; numeric columns typed
    /// Float64, empty cells null).
    #[arg(long, value_enum, default_value_t = run::Format::Csv)]
    pub format: run::Format,
}

#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// Shard tables (sweep.csv of each shard).
    pub tables: Vec<PathBuf>,
    /// Output directory of the merged table and its plots.
    #[arg(long, default_value = "results/sweep")]
    pub out: PathBuf,
    /// The table's formats: sweep.csv is always written (merging, resuming and `optimize
    /// --grid` read it); `parquet` or `both` add sweep.parquet (zstd; numeric columns typed
    /// Float64, empty cells null).
    #[arg(long, value_enum, default_value_t = run::Format::Csv)]
    pub format: run::Format,
}

/// The sweep file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    pub description: Option<String>,
    /// The base scenario, relative to the sweep file.
    pub scenario: PathBuf,
    #[serde(default)]
    pub design: Design,
    /// Points of a random design.
    pub samples: Option<usize>,
    #[serde(default)]
    pub seed: u64,
    pub branch: Option<Branch>,
    /// Simulated time per throw after the branch point (s); default: to the stop time.
    pub throw_time: Option<f64>,
    /// Stop time of every throw (s), instead of the scenario's: for a change that makes the
    /// throw come later than the scenario allows (the thrower seats the stone first).
    pub stop_time: Option<f64>,
    /// More end conditions, on top of the scenario's.
    pub end_when: Option<OneOrMany>,
    /// Base values of the launcher pseudo-factors (`launch.*`), over the scenario's launch.
    pub launch: Option<LaunchSpec>,
    /// Factor name -> a list of levels, or `{ min, max, levels }`.
    pub factors: toml::Table,
    /// More fixed values on top of the scenario's.
    #[serde(default)]
    pub parameters: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Branch {
    /// Boolean output at which the state is saved.
    pub when: String,
    /// Values set on the base run (e.g. `"planner.hold_at_load_up" = true`).
    #[serde(default)]
    pub hold: toml::Table,
    /// Values set at every branch before stepping (e.g. `"planner.hold_at_load_up" = false`).
    #[serde(default)]
    pub go: toml::Table,
}

/// A loaded sweep: the base job, the factors and the points.
pub struct Sweep {
    pub spec: SweepSpec,
    pub job: Job,
    pub names: Vec<String>,
    pub points: Vec<Vec<Value>>,
    /// Why the throws do not branch from a saved state (None: they do).
    pub no_branch: Option<String>,
    extra_end: Vec<String>,
    hold: Vec<(String, Value)>,
    go: Vec<(String, Value)>,
}

fn table_values(t: &toml::Table) -> Result<Vec<(String, Value)>, Error> {
    t.iter()
        .map(|(k, v)| Ok((k.clone(), run::toml_value(k, v).map_err(Error::scenario)?)))
        .collect()
}

impl Sweep {
    /// Reads the sweep file and its scenario and lays out the design.
    pub fn load(file: &Path, samples: Option<usize>) -> Result<Sweep, Error> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| Error::scenario(format!("{}: {e}", file.display())))?;
        let spec: SweepSpec = toml::from_str(&text)
            .map_err(|e| Error::scenario(format!("{}: {e}", file.display())))?;
        Sweep::build(spec, file, samples)
    }

    /// The sweep of `spec`, read from `file` (its paths are relative to it; errors name it).
    pub fn build(spec: SweepSpec, file: &Path, samples: Option<usize>) -> Result<Sweep, Error> {
        let at = |e: Error| e.context(file.display());
        let scenario = file.parent().unwrap_or(Path::new(".")).join(&spec.scenario);
        let mut job = run::job(&scenario, &[])?;
        job.without_on("a sweep or a search (skipsim optimize)")
            .map_err(|e| {
                e.context(format!(
                    "{} (scenario {})",
                    file.display(),
                    scenario.display()
                ))
            })?;
        job.overrides
            .extend(table_values(&spec.parameters).map_err(at)?);
        let names: Vec<String> = spec.factors.keys().cloned().collect();
        if names.is_empty() {
            return Err(at(Error::scenario("no factors")));
        }
        let factors: Vec<Factor> = spec
            .factors
            .iter()
            .map(|(k, v)| factor(k, v))
            .collect::<Result<_, _>>()
            .map_err(at)?;
        // the system, to check every name once and to put the factors in SI units
        let sys = System::load(&job.spec)?;
        let factors: Vec<Factor> = names
            .iter()
            .zip(factors)
            .map(|(n, f)| in_own_unit(&sys, n, f))
            .collect::<Result<_, _>>()
            .map_err(at)?;
        if spec.design != Design::Random {
            if let Some(n) = samples {
                return Err(Error::scenario(format!(
                    "--samples {n}: only a random design has samples ({} is a {:?} design)",
                    file.display(),
                    spec.design
                )));
            }
            if spec.samples.is_some() {
                return Err(at(Error::scenario(format!(
                    "`samples` is for a random design; this one is {:?}",
                    spec.design
                ))));
            }
        }
        let samples = samples.or(spec.samples);
        match samples {
            None if spec.design == Design::Random => {
                return Err(at(Error::scenario("a random design needs `samples`")));
            }
            Some(0) => return Err(at(Error::scenario("samples = 0: expected at least 1"))),
            _ => {}
        }
        let points = design_points(
            &names,
            &factors,
            spec.design,
            samples.unwrap_or(0),
            spec.seed,
        )
        .map_err(at)?;
        let (hold, go) = match &spec.branch {
            Some(b) => (
                table_values(&b.hold).map_err(at)?,
                table_values(&b.go).map_err(at)?,
            ),
            None => (Vec::new(), Vec::new()),
        };
        let launch = names.iter().any(|n| n.starts_with("launch.")) || spec.launch.is_some();
        let no_branch = if spec.branch.is_none() {
            Some("the sweep has no [branch]".to_string())
        } else if launch {
            Some("the launch.* factors set the rock's initial state".to_string())
        } else {
            None
        };
        let extra_end = spec
            .end_when
            .as_ref()
            .map(OneOrMany::names)
            .unwrap_or_default();
        let mut sweep = Sweep {
            spec,
            job,
            names,
            points,
            no_branch,
            extra_end,
            hold,
            go,
        };
        // check every name against the system once, and whether branching is valid
        for n in &sweep.names {
            if n.starts_with("launch.") {
                Launch::default()
                    .set(n, 0.0)
                    .map_err(|e| at(Error::scenario(e)))?;
                continue;
            }
            // `component.variable`, or a shared quantity in every component that has it
            let held = sys
                .holders(n)
                .map_err(|e| at(Error::scenario(format!("factor: {e}"))))
                .map_err(Error::scenario)?;
            for var in &held {
                let c = &sys.components[var.component];
                let causality = c
                    .description()
                    .variable(&var.name[c.name.len() + 1..])
                    .map(|v| v.causality().to_string())
                    .unwrap_or_default();
                if !matches!(causality.as_str(), "parameter" | "input") {
                    return Err(at(Error::scenario(format!(
                        "factor `{n}`: `{}` is {} {causality}, which a throw cannot set (a factor is \
                         a parameter or an input)",
                        var.name,
                        cosim::system::article(&causality)
                    ))));
                }
            }
            for var in &held {
                if sweep.no_branch.is_some() {
                    break;
                }
                let c = &sys.components[var.component];
                let local = &var.name[c.name.len() + 1..];
                let variability = c
                    .description()
                    .variable(local)
                    .map(|v| v.variability().to_string())
                    .unwrap_or_default();
                if variability != "tunable" {
                    sweep.no_branch = Some(format!(
                        "`{n}` is not a tunable parameter (variability {variability}): every throw runs the whole scenario"
                    ));
                }
            }
        }
        if let Some(b) = &sweep.spec.branch {
            sys.variable_path(&b.when)
                .map_err(|e| at(Error::scenario(format!("branch.when: {e}"))))
                .map_err(Error::scenario)?;
        }
        // every point's launch, before any throw
        if sweep.names.iter().any(|n| n.starts_with("launch.")) || sweep.spec.launch.is_some() {
            for k in 0..sweep.points.len() {
                sweep
                    .values_of(&sweep.points[k])
                    .map_err(|e| at(Error::scenario(format!("point {k}: {e}"))))
                    .map_err(Error::scenario)?;
            }
        }
        for n in &sweep.extra_end {
            sys.variable_path(n)
                .map_err(|e| at(Error::scenario(format!("end_when: {e}"))))
                .map_err(Error::scenario)?;
        }
        Ok(sweep)
    }

    /// The values of point `k`: the launcher's initial state or the factor values.
    /// The values a throw of `point` (one value per factor, in `names` order) sets: the
    /// factors, with the `launch.*` ones turned into the launch's initial state.
    pub fn values_of(&self, point: &[Value]) -> Result<Vec<(String, Value)>, Error> {
        // the sweep's [launch] over the scenario's, over the defaults
        let base = self.job.scenario.as_ref().and_then(|s| s.launch);
        let mut spec = base.unwrap_or_default();
        if let Some(l) = &self.spec.launch {
            spec = spec.merged(l);
        }
        let mut launch = spec.launch();
        let mut uses_launch = self.spec.launch.is_some();
        let mut out = Vec::new();
        for (n, v) in self.names.iter().zip(point) {
            if n.starts_with("launch.") {
                let x = match v {
                    Value::Real(x) => *x,
                    Value::Integer(i) => *i as f64,
                    other => return Err(Error::scenario(format!("`{n}` = {other}: not a number"))),
                };
                launch.set(n, x).map_err(Error::scenario)?;
                uses_launch = true;
            } else {
                out.push((n.clone(), v.clone()));
            }
        }
        if uses_launch {
            launch
                .check()
                .map_err(|e| Error::scenario(format!("the launch: {e}")))?;
            out.extend(launch.parameters());
        }
        Ok(out)
    }
}

/// A worker's system, ready to run throws.
struct Worker {
    sys: System,
    settings: Settings,
    init_order: Vec<usize>,
    fresh: bool,
}

fn with_extra_end(sys: &System, settings: &mut Settings, extra: &[String]) -> Result<(), Error> {
    for n in extra {
        settings.end_when.push(sys.variable_path(n)?);
    }
    Ok(())
}

impl Worker {
    fn new(sweep: &Sweep) -> Result<Worker, Error> {
        let sys = System::load(&sweep.job.spec)?;
        let (mut settings, init_order) =
            run::settings(&sweep.job, &sys, sweep.spec.stop_time, None, &[])?;
        with_extra_end(&sys, &mut settings, &sweep.extra_end)?;
        Ok(Worker {
            sys,
            settings,
            init_order,
            fresh: true,
        })
    }

    /// Initialises every component with the job's values and `extra`.
    fn initialise(&mut self, job: &Job, extra: &[(String, Value)]) -> Result<(), Error> {
        if !self.fresh {
            for c in &self.sys.components {
                c.instance
                    .reset()
                    .map_err(|e| Error::from(e).context(&c.name))?;
            }
        }
        self.fresh = false;
        run::initialise(job, &self.sys, &self.settings, &self.init_order, extra)?;
        Ok(())
    }

    fn restore(&self, states: &[Vec<u8>]) -> Result<(), Error> {
        for (c, bytes) in self.sys.components.iter().zip(states) {
            let s = c
                .instance
                .deserialize_state(bytes)
                .map_err(|e| Error::from(e).context(&c.name))?;
            c.instance
                .set_state(&s)
                .map_err(|e| Error::from(e).context(&c.name))?;
        }
        Ok(())
    }

    fn result(&self, rec: &master::Record, wall: f64) -> Row {
        let report = crate::report::rockskip(&self.sys, rec);
        let plan_ok = run::plan_ok(&self.sys);
        Row::of(
            Ok(&rec.end),
            report.as_ref(),
            plan_ok,
            rec.end_time - rec.times.first().copied().unwrap_or(0.0),
            wall,
        )
    }
}

/// The workers `--jobs` asks for (default: one per core), checked: each holds its own
/// instances of every FMU, so far more workers than cores only costs memory.
pub fn workers(jobs: Option<usize>) -> Result<usize, Error> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max = (4 * cores).max(256);
    match jobs {
        Some(j) if j == 0 || j > max => Err(Error::scenario(format!(
            "--jobs {j}: expected 1 to {max} workers (this machine has {cores} cores)"
        ))),
        Some(j) => Ok(j),
        None => Ok(cores),
    }
}

/// What a sweep did.
pub struct Outcome {
    pub table: Table,
    pub wall_s: f64,
    /// Throws run now (not counting the resumed ones).
    pub throws: usize,
    /// Rows taken from the journal of an earlier, unfinished run.
    pub resumed: usize,
    /// Stopped early (Ctrl-C): the table holds what finished.
    pub interrupted: bool,
    pub branch: Option<BranchPoint>,
    pub workers: usize,
}

/// Runs the points of `shard` (i, n) on `jobs` workers; `progress` is called after each
/// throw with the number done.
pub fn execute(
    sweep: &Sweep,
    shard: (usize, usize),
    jobs: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<Outcome, Error> {
    execute_with(
        sweep,
        shard,
        jobs,
        &[],
        None,
        &AtomicBool::new(false),
        |p| progress(p.done),
    )
}

/// How far a sweep is, after each throw (this run's throws, not the resumed ones).
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    pub done: usize,
    /// Of those, throws whose status is `failed`.
    pub failed: usize,
}

/// [`execute`], skipping the points whose rows are in `done` (a resumed journal's, in the
/// table's layout), appending each new row to `journal`, and taking no new point once
/// `stop` is set (Ctrl-C): the outcome then holds what finished.
pub fn execute_with(
    sweep: &Sweep,
    shard: (usize, usize),
    jobs: usize,
    done_rows: &[Vec<String>],
    journal: Option<&Journal>,
    stop: &AtomicBool,
    progress: impl Fn(Progress) + Sync,
) -> Result<Outcome, Error> {
    let wall = Instant::now();
    let failed = AtomicUsize::new(0);
    let already: std::collections::HashSet<usize> = done_rows
        .iter()
        .filter_map(|r| r.first().and_then(|k| k.parse().ok()))
        .collect();
    let indices: Vec<usize> = (0..sweep.points.len())
        .filter(|k| k % shard.1 == shard.0 - 1 && !already.contains(k))
        .collect();
    let branch = match sweep.no_branch {
        None => Some(branch_point(sweep)?),
        Some(_) => None,
    };
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let rows: Mutex<Vec<(usize, Vec<String>)>> = Mutex::new(
        done_rows
            .iter()
            .filter_map(|r| Some((r.first()?.parse().ok()?, r.clone())))
            .collect(),
    );
    let first_error: Mutex<Option<Error>> = Mutex::new(None);
    let workers = jobs.max(1).min(indices.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let mut w = match Worker::new(sweep) {
                    Ok(w) => w,
                    Err(e) => {
                        first_error.lock().expect("lock").get_or_insert(e);
                        return;
                    }
                };
                if branch.is_some()
                    && let Err(e) = w.initialise(&sweep.job, &sweep.hold)
                {
                    first_error.lock().expect("lock").get_or_insert(e);
                    return;
                }
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&k) = indices.get(i) else { break };
                    let t0 = Instant::now();
                    let row = throw(sweep, &mut w, branch.as_ref(), &sweep.points[k]);
                    let wall_s = t0.elapsed().as_secs_f64();
                    let result = match row {
                        Ok(rec) => w.result(&rec, wall_s),
                        Err(e) => Row::of(Err(&e.message), None, None, 0.0, wall_s),
                    };
                    let mut line = vec![k.to_string()];
                    line.extend(sweep.points[k].iter().map(value_cell));
                    line.extend(result.cells());
                    if let Some(j) = journal
                        && let Err(e) = j.append(&line)
                    {
                        first_error
                            .lock()
                            .expect("lock")
                            .get_or_insert(e.context("the sweep's journal"));
                        stop.store(true, Ordering::Relaxed);
                    }
                    let failures = if result.status == run::Status::Failed {
                        failed.fetch_add(1, Ordering::Relaxed) + 1
                    } else {
                        failed.load(Ordering::Relaxed)
                    };
                    rows.lock().expect("lock").push((k, line));
                    progress(Progress {
                        done: done.fetch_add(1, Ordering::Relaxed) + 1,
                        failed: failures,
                    });
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().expect("lock") {
        return Err(e);
    }
    let mut rows = rows.into_inner().expect("lock");
    rows.sort_by_key(|r| r.0);
    let header = header(sweep);
    Ok(Outcome {
        throws: rows.len() - already.len().min(rows.len()),
        resumed: already.len(),
        interrupted: stop.load(Ordering::Relaxed),
        table: Table {
            header,
            rows: rows.into_iter().map(|r| r.1).collect(),
        },
        wall_s: wall.elapsed().as_secs_f64(),
        branch,
        workers,
    })
}

/// Throws on demand, for a search that chooses its points as it goes (`skipsim optimize`):
/// the branch point computed once and `workers` systems kept ready, each call taking a free
/// one (callers on as many threads as there are workers never wait).
pub struct Thrower<'s> {
    sweep: &'s Sweep,
    branch: Option<BranchPoint>,
    free: Mutex<Vec<Worker>>,
    returned: std::sync::Condvar,
}

impl<'s> Thrower<'s> {
    /// Runs the base run to the branch point (if the sweep branches) and makes `workers`
    /// systems, in parallel.
    pub fn new(sweep: &'s Sweep, workers: usize) -> Result<Thrower<'s>, Error> {
        let branch = match sweep.no_branch {
            None => Some(branch_point(sweep)?),
            Some(_) => None,
        };
        let made: Vec<Result<Worker, Error>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..workers.max(1))
                .map(|_| {
                    s.spawn(|| {
                        let mut w = Worker::new(sweep)?;
                        if branch.is_some() {
                            w.initialise(&sweep.job, &sweep.hold)?;
                        }
                        Ok(w)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err(Error::run("a worker panicked")))
                })
                .collect()
        });
        Ok(Thrower {
            sweep,
            branch,
            free: Mutex::new(made.into_iter().collect::<Result<_, _>>()?),
            returned: std::sync::Condvar::new(),
        })
    }

    /// The branch point the throws start from (none: each runs the whole scenario).
    pub fn branch(&self) -> Option<&BranchPoint> {
        self.branch.as_ref()
    }

    /// Throws `point` (one value per factor) and returns its result, a sweep table's
    /// [`Row`]; a throw that fails is a `failed` row, not an error.
    pub fn throw(&self, point: &[Value]) -> Row {
        let mut w = {
            let mut free = self.free.lock().expect("lock");
            loop {
                if let Some(w) = free.pop() {
                    break w;
                }
                free = self.returned.wait(free).expect("lock");
            }
        };
        let t0 = Instant::now();
        let row = throw(self.sweep, &mut w, self.branch.as_ref(), point);
        let wall_s = t0.elapsed().as_secs_f64();
        let result = match row {
            Ok(rec) => w.result(&rec, wall_s),
            Err(e) => Row::of(Err(&e.message), None, None, 0.0, wall_s),
        };
        self.free.lock().expect("lock").push(w);
        self.returned.notify_one();
        result
    }
}

/// One throw of `point`: from the saved state, or the whole scenario.
fn throw(
    sweep: &Sweep,
    w: &mut Worker,
    branch: Option<&BranchPoint>,
    point: &[Value],
) -> Result<master::Record, Error> {
    match branch {
        Some(b) => {
            w.restore(&b.states)?;
            throw_at(sweep, w, Some(b.time), point)
        }
        None => throw_at(sweep, w, None, point),
    }
}

/// A throw of `point` in `w`: from the branch point at `branched` (the FMUs already there),
/// or the whole scenario.
fn throw_at(
    sweep: &Sweep,
    w: &mut Worker,
    branched: Option<f64>,
    point: &[Value],
) -> Result<master::Record, Error> {
    let values = sweep.values_of(point)?;
    let mut settings = w.settings.clone();
    match branched {
        Some(time) => {
            // a shared quantity goes to every FMU that has it (System::apply fans it out)
            w.sys.apply(&values)?;
            w.sys.apply(&sweep.go)?;
            settings.start = time;
            if let Some(t) = sweep.spec.throw_time {
                settings.stop = settings.stop.min(time + t);
            }
        }
        None => {
            w.initialise(&sweep.job, &values)?;
            if let Some(t) = sweep.spec.throw_time {
                settings.stop = settings.stop.min(settings.start + t);
            }
        }
    }
    Ok(master::run(&w.sys, &settings, |_| {}))
}

/// Runs point `k` of the sweep again with the replay's track recorded and writes its replay
/// into `dir` (results.csv, summary.json, replay.csv, replay.html). With a branch point the
/// base run is recorded too and the two tracks joined, so the replay shows the whole pick and
/// throw. Returns the page.
pub fn replay_point(sweep: &Sweep, k: usize, dir: &Path) -> Result<PathBuf, Error> {
    if k >= sweep.points.len() {
        return Err(Error::scenario(format!(
            "--replay {k}: the design has points 0 to {}",
            sweep.points.len().saturating_sub(1)
        )));
    }
    let mut w = Worker::new(sweep)?;
    let sample = crate::replay::sampling(&w.sys).ok_or_else(|| {
        Error::scenario("--replay: the sweep's system has no stone (arm.rock.p) to show")
    })?;
    w.settings.sample = Some(sample);
    let mut base_track = None;
    let mut rec = if sweep.no_branch.is_none() {
        let settings = w.settings.clone();
        let base = run_to_branch(sweep, &mut w, settings)
            .map_err(|e| e.context(format!("--replay {k}")))?;
        base_track = base.sampled;
        throw_at(sweep, &mut w, Some(base.end_time), &sweep.points[k])?
    } else {
        throw_at(sweep, &mut w, None, &sweep.points[k])?
    };
    if let (Some(mut joined), Some(point)) = (base_track, rec.sampled.take()) {
        // the point's first row is the base run's last (the branch point)
        joined.extend(&point);
        rec.sampled = Some(joined);
    }
    let settings = w.settings.clone();
    run::fmu_names(&sweep.job, &mut rec);
    let mut summary = run::outcome_summary(&w.sys, &sweep.job, &settings, &rec, 0);
    summary.sweep_point = Some(run::SweepPoint {
        index: k,
        values: sweep
            .names
            .iter()
            .zip(&sweep.points[k])
            .map(|(n, v)| (n.clone(), serde_json::json!(value_cell(v))))
            .collect(),
    });
    let out = run::Outcome {
        record: rec,
        summary,
    };
    run::write_to(dir, &out)?
        .ok_or_else(|| Error::scenario(format!("--replay {k}: nothing was recorded")))
}
