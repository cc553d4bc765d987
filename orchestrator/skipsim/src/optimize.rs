//! `skipsim optimize`: the search for the throw that scores best, over real co-simulated
//! throws.
//!
//! A problem file (TOML) is a sweep's (the scenario, `[branch]`, `throw_time`, `[launch]`,
//! `[parameters]`) with decision `[variables]` instead of factors, an `[objective]` and a
//! `[search]`:
//!
//! - a variable is a range `{ min, max, unit }` (continuous; any release factor the planner
//!   takes, a shared parameter such as the stone's `rock.radius`, a `launch.*` value) or a
//!   list of levels (discrete: the hand, the robot): the search runs once per combination of
//!   the discrete levels, the budget split evenly between them;
//! - the objective: `skips` (the most skips that every perturbed throw makes, then the
//!   longest mean distance), `distance` (the longest mean distance) or `effort` with `skips =
//!   N` (the least planned release speed whose perturbed throws all make N skips);
//! - a candidate is scored over itself and `perturbations` throws near it (each continuous
//!   variable moved uniformly within `perturb` of its range, 1 % by default: about the
//!   planner's own tolerance on the release's height and attack; seeded by the point itself,
//!   so a candidate always gets the same neighbours): throws are chaotic at the few-per-cent
//!   level, and a throw that skips only when it is lucky is not an answer;
//! - the search, in coordinates scaled to [0, 1] per variable, after a uniform start (a
//!   third of the budget's throws): Bayesian optimisation (the default; a Gaussian process
//!   and its expected improvement, [`crate::surrogate`]), CMA-ES (the `cmaes` crate, from the
//!   start's best points, out-of-bounds candidates thrown at the nearest bound and penalised
//!   by their distance to it), or uniform random search, with a budget of throws and a seed.
//!
//! Every throw branches from the load-up state where the variables allow (as sweeps do, by
//! [`sweep::Thrower`]), a refused request costs one planning step (the planner reports it at
//! once) and is an infeasible candidate. Every throw is appended to a journal keyed by its
//! exact values: a killed run, rerun, replays the same search from the journal and ends with
//! the same result.

use crate::error::Error;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use clap::{Args, ValueEnum};
use cosim::record::Columns;
use cosim::ssp::Value;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::launch::LaunchSpec;
use crate::run::OneOrMany;
use crate::sweep::{self, Branch, Sweep, SweepSpec, Thrower};

#[derive(Debug, Clone, Args)]
// a negative number is a value, not an option
#[command(allow_negative_numbers = true)]
pub struct OptimizeArgs {
    /// The problem file (TOML).
    pub file: PathBuf,
    /// Output folder (evaluations.csv, candidates.csv, optimize.json, best.toml, plots).
    #[arg(long, default_value = "results/optimize")]
    pub out: PathBuf,
    /// Throws to spend (over the problem's `search.budget`).
    #[arg(long)]
    pub budget: Option<usize>,
    /// Seed of the search (over the problem's `search.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The search method (over the problem's `search.method`).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Also run random search with the same budget and seed, for comparison (the
    /// convergence plot and optimize.json).
    #[arg(long)]
    pub compare_random: bool,
    /// A grid sweep's table (sweep.csv) over the same variables: its best throw, scored by
    /// the same objective on its single throws, is drawn as a line and reported.
    #[arg(long)]
    pub grid: Option<PathBuf>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Start over even if the folder holds the journal of an earlier run of this problem.
    #[arg(long)]
    pub fresh: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Cmaes,
    Random,
    /// Bayesian optimisation (the default: measured best on the default problem,
    /// docs/optimize.md): a Gaussian process over the candidates so far, the next batch
    /// where its expected improvement is highest (`surrogate`).
    #[default]
    Bayes,
}

/// What a throw is worth.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "goal", rename_all = "lowercase", deny_unknown_fields)]
pub enum Objective {
    /// The most skips every perturbed throw makes, then the longest mean distance.
    Skips,
    /// The longest mean distance to the last contact.
    Distance,
    /// The least planned release speed whose perturbed throws all make `skips` skips.
    Effort { skips: i32 },
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Search {
    /// Throws to spend in all (each candidate costs 1 + `perturbations`).
    pub budget: usize,
    pub seed: u64,
    pub method: Method,
    /// Perturbed throws per candidate, beside the candidate itself.
    pub perturbations: usize,
    /// How far each perturbation moves a continuous variable, as a fraction of its range.
    pub perturb: f64,
    /// CMA-ES population (default: its own, 4 + 3 ln n).
    pub population: Option<usize>,
    /// CMA-ES's first step (its sigma) in the box's [0, 1] coordinates, around its start
    /// (default [`START_STEP`]).
    pub step: Option<f64>,
    /// Throw a candidate's perturbations only when its own throw could still make it the
    /// best ([`Evaluator::scored`]): a refused or failed throw, or (most skips) fewer skips
    /// than the best candidate so far makes on every throw, cannot, so the candidate costs
    /// one throw instead of 1 + `perturbations`. Exact: it never drops a candidate that
    /// could have won; only the spread of hopeless ones goes unmeasured.
    pub screen: bool,
}

impl Default for Search {
    fn default() -> Self {
        Search {
            budget: 200,
            seed: 1,
            method: Method::Bayes,
            perturbations: 2,
            perturb: 0.01,
            population: None,
            step: None,
            screen: true,
        }
    }
}

/// The problem file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemSpec {
    pub description: Option<String>,
    /// The base scenario, relative to the problem file.
    pub scenario: PathBuf,
    pub branch: Option<Branch>,
    pub throw_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub end_when: Option<OneOrMany>,
    pub launch: Option<LaunchSpec>,
    #[serde(default)]
    pub parameters: toml::Table,
    /// Variable name -> `{ min, max, unit }` or a list of levels.
    pub variables: toml::Table,
    pub objective: Objective,
    #[serde(default)]
    pub search: Search,
}

/// A decision variable, in SI (the variable's own unit).
#[derive(Debug, Clone, PartialEq)]
pub enum Var {
    Continuous { min: f64, max: f64 },
    Discrete(Vec<Value>),
}

/// A loaded problem: its variables and the sweep that throws for it.
pub struct Problem {
    pub file: PathBuf,
    pub spec: ProblemSpec,
    pub sweep: Sweep,
    /// Per name of `sweep.names`.
    pub vars: Vec<Var>,
    /// Every combination of the discrete variables' levels (one empty one without any).
    pub combos: Vec<Vec<Value>>,
    /// Per variable, the unit its range was written in and how to get there from SI
    /// (`display = (si - offset) / scale`), for what is printed.
    pub display: Vec<Option<(String, f64, f64)>>,
    /// The scenario's own throw in the box's [0, 1] coordinates (its values of the continuous
    /// variables, clamped into the bounds; the middle for one it does not set): where a
    /// search may start, since it is a throw someone chose.
    pub incumbent: Vec<f64>,
}

impl Problem {
    pub fn load(file: &Path) -> Result<Problem, Error> {
        let at = |e: String| Error::scenario(format!("{}: {e}", file.display()));
        let text = std::fs::read_to_string(file).map_err(|e| at(e.to_string()))?;
        let spec: ProblemSpec = toml::from_str(&text).map_err(|e| at(e.to_string()))?;
        if spec.variables.is_empty() {
            return Err(at("no [variables]".into()));
        }
        let mut factors = toml::Table::new();
        for (name, v) in &spec.variables {
            let f = match v {
                toml::Value::Table(t) => {
                    if let Some(k) = t
                        .keys()
                        .find(|k| !["min", "max", "unit"].contains(&k.as_str()))
                    {
                        return Err(at(format!(
                            "variable `{name}`: unknown key `{k}` (a range is {{ min, max, unit }}; \
                             the search chooses the values)"
                        )));
                    }
                    let mut t = t.clone();
                    t.insert("levels".into(), toml::Value::Integer(2));
                    toml::Value::Table(t)
                }
                other => other.clone(),
            };
            factors.insert(name.clone(), f);
        }
        let s = &spec.search;
        if s.budget == 0 || s.budget > 1_000_000 {
            return Err(at(format!(
                "search.budget = {}: expected 1 to 1000000 throws",
                s.budget
            )));
        }
        if s.perturbations > 50 {
            return Err(at(format!(
                "search.perturbations = {}: expected 0 to 50",
                s.perturbations
            )));
        }
        if !(0.0..=0.5).contains(&s.perturb) {
            return Err(at(format!(
                "search.perturb = {}: expected a fraction of each range in [0, 0.5]",
                fmi2::model::number(s.perturb)
            )));
        }
        if let Some(step) = s.step
            && !(step > 0.0 && step <= 1.0)
        {
            return Err(at(format!(
                "search.step = {}: expected CMA-ES's first step as a fraction of each range, in (0, 1]",
                fmi2::model::number(step)
            )));
        }
        if let Some(p) = s.population
            && !(2..=1000).contains(&p)
        {
            return Err(at(format!("search.population = {p}: expected 2 to 1000")));
        }
        if let Objective::Effort { skips } = spec.objective
            && !(0..=1000).contains(&skips)
        {
            return Err(at(format!("objective.skips = {skips}: expected 0 to 1000")));
        }
        let sweep_spec = SweepSpec {
            description: spec.description.clone(),
            scenario: spec.scenario.clone(),
            design: sweep::Design::Grid,
            samples: None,
            seed: 0,
            branch: spec.branch.clone(),
            throw_time: spec.throw_time,
            stop_time: spec.stop_time,
            end_when: spec.end_when.clone(),
            launch: spec.launch,
            factors,
            parameters: spec.parameters.clone(),
        };
        // the sweep of the bounds' corners: every name, unit and bound checked as a sweep's
        // (whose messages name a sweep's factors: here they are the problem's variables)
        let sweep = Sweep::build(sweep_spec, file, None).map_err(|e| Error {
            message: e
                .message
                .replace("factor `", "variable `")
                .replace("factor:", "variable:"),
            ..e
        })?;
        let vars: Vec<Var> = sweep
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let column = sweep.points.iter().map(|p| &p[i]);
                if matches!(spec.variables.get(name), Some(toml::Value::Array(_))) {
                    let mut levels: Vec<Value> = Vec::new();
                    for v in column {
                        if !levels.contains(v) {
                            levels.push(v.clone());
                        }
                    }
                    Var::Discrete(levels)
                } else {
                    let xs: Vec<f64> = column
                        .filter_map(|v| match v {
                            Value::Real(x) => Some(*x),
                            _ => None,
                        })
                        .collect();
                    Var::Continuous {
                        min: xs.iter().copied().fold(f64::INFINITY, f64::min),
                        max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    }
                }
            })
            .collect();
        let mut combos = vec![Vec::new()];
        for v in &vars {
            if let Var::Discrete(levels) = v {
                combos = combos
                    .iter()
                    .flat_map(|c| {
                        levels.iter().map(move |l| {
                            let mut c = c.clone();
                            c.push(l.clone());
                            c
                        })
                    })
                    .collect();
            }
        }
        let cost = 1 + s.perturbations;
        if s.budget < cost * combos.len() {
            return Err(at(format!(
                "search.budget = {}: too few for one candidate of each of the {} combinations of \
                 the discrete variables ({cost} throws each)",
                s.budget,
                combos.len()
            )));
        }
        let sys = cosim::system::System::load(&sweep.job.spec)?;
        let display = sweep
            .names
            .iter()
            .map(|n| {
                let unit = spec.variables.get(n)?.get("unit")?.as_str()?.to_string();
                let var = sys.holders(n).ok()?.into_iter().next()?;
                let md = sys.components[var.component].description();
                let si = |x| cosim::system::from_display(md, var.unit.as_deref(), x, &unit).ok();
                let (zero, one) = (si(0.0)?, si(1.0)?);
                Some((unit, one - zero, zero))
            })
            .collect();
        let launch = {
            let base = sweep.job.scenario.as_ref().and_then(|s| s.launch);
            let base = base.unwrap_or_default();
            match &spec.launch {
                Some(l) => base.merged(l),
                None => base,
            }
            .launch()
        };
        let incumbent = sweep
            .names
            .iter()
            .zip(&vars)
            .filter_map(|(n, v)| match v {
                Var::Continuous { min, max } => Some((n, *min, *max)),
                Var::Discrete(_) => None,
            })
            .map(|(n, min, max)| {
                let x = if n.starts_with("launch.") {
                    launch.get(n)
                } else {
                    scenario_value(&sys, &sweep.job.overrides, n)
                };
                match x {
                    Some(x) if max > min => ((x - min) / (max - min)).clamp(0.0, 1.0),
                    _ => 0.5,
                }
            })
            .collect();
        Ok(Problem {
            file: file.to_path_buf(),
            spec,
            sweep,
            vars,
            combos,
            display,
            incumbent,
        })
    }

    /// `name = value` as a person reads it: in the unit the range was written in.
    pub fn show(&self, i: usize, v: &Value) -> String {
        match (v, &self.display[i]) {
            (Value::Real(x), Some((unit, scale, offset))) => {
                format!(
                    "{} = {:.4} {unit}",
                    self.sweep.names[i],
                    (x - offset) / scale
                )
            }
            (Value::Real(x), None) => format!("{} = {x:.6}", self.sweep.names[i]),
            (other, _) => format!("{} = {}", self.sweep.names[i], sweep::value_cell(other)),
        }
    }

    /// The number of continuous variables (the search's dimension).
    pub fn dim(&self) -> usize {
        self.vars
            .iter()
            .filter(|v| matches!(v, Var::Continuous { .. }))
            .count()
    }

    /// The point (one value per variable) of scaled coordinates `u` (clamped to [0, 1]) and
    /// the discrete combination `combo`.
    pub fn point(&self, u: &[f64], combo: usize) -> Vec<Value> {
        let (mut j, mut d) = (0, 0);
        self.vars
            .iter()
            .map(|v| match v {
                Var::Continuous { min, max } => {
                    let x = min + (max - min) * u[j].clamp(0.0, 1.0);
                    j += 1;
                    Value::Real(x)
                }
                Var::Discrete(_) => {
                    d += 1;
                    self.combos[combo][d - 1].clone()
                }
            })
            .collect()
    }

    /// The scaled coordinates of `point`'s continuous variables (the inverse of
    /// [`Problem::point`]).
    pub fn coords(&self, point: &[Value]) -> Vec<f64> {
        point
            .iter()
            .zip(&self.vars)
            .filter_map(|(v, var)| match (v, var) {
                (Value::Real(x), Var::Continuous { min, max }) if max > min => {
                    Some((x - min) / (max - min))
                }
                (_, Var::Continuous { .. }) => Some(0.5),
                _ => None,
            })
            .collect()
    }

    /// The `k`-th perturbation of `point` (0: the point itself): each continuous variable
    /// moved uniformly within `perturb` of its range, clamped to its bounds, by a generator
    /// seeded with the point's values and `k`.
    pub fn perturbed(&self, point: &[Value], k: usize) -> Vec<Value> {
        if k == 0 {
            return point.to_vec();
        }
        let key = format!("{}#{k}", key(point));
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(fmi2::fnv1a(fmi2::FNV_OFFSET, key.as_bytes()));
        let f = self.spec.search.perturb;
        point
            .iter()
            .zip(&self.vars)
            .map(|(v, var)| match (v, var) {
                (Value::Real(x), Var::Continuous { min, max }) => {
                    let r: f64 = rng.random::<f64>() * 2.0 - 1.0;
                    Value::Real((x + r * f * (max - min)).clamp(*min, *max))
                }
                (other, _) => other.clone(),
            })
            .collect()
    }
}

/// The value the scenario gives `name` (in SI): its (or the problem's) parameter value, the
/// last one set, or the FMU's start value.
fn scenario_value(
    sys: &cosim::system::System,
    overrides: &[(String, Value)],
    name: &str,
) -> Option<f64> {
    let var = sys.holders(name).ok()?.into_iter().next()?;
    let c = &sys.components[var.component];
    let md = c.description();
    match overrides
        .iter()
        .rev()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v)
    {
        Some(Value::Real(x)) => Some(*x),
        Some(Value::Integer(i)) => Some(*i as f64),
        Some(Value::String(q)) => cosim::system::quantity(md, var.unit.as_deref(), q).ok(),
        Some(Value::Boolean(_)) => None,
        None => match &md.variable(&var.name[c.name.len() + 1..])?.kind {
            fmi2::description::VariableKind::Real(r) => r.start,
            _ => None,
        },
    }
}

/// A point's cells as the tables write them, joined: the journal's key.
fn key(point: &[Value]) -> String {
    point
        .iter()
        .map(sweep::value_cell)
        .collect::<Vec<_>>()
        .join(",")
}

/// A candidate's throws and what they score.
#[derive(Debug, Clone, Serialize)]
pub struct Scored {
    /// `bayes`, `cmaes`, `random`, or `grid` (a grid sweep's best, thrown again with
    /// perturbations).
    pub method: String,
    /// The discrete combination and the generation (CMA-ES) or batch (Bayes, random) it came
    /// from.
    pub combo: usize,
    pub generation: usize,
    #[serde(skip)]
    pub point: Vec<Value>,
    pub values: serde_json::Map<String, serde_json::Value>,
    /// Every throw planned and thrown.
    pub feasible: bool,
    /// Only the candidate's own throw was thrown: it could not beat the best so far (its
    /// score is that one throw's, an upper bound of what its perturbations would give).
    pub screened: bool,
    pub score: f64,
    pub skips_min: i32,
    pub skips_mean: f64,
    pub skips_max: i32,
    pub distance_mean_m: f64,
    pub distance_sd_m: f64,
    pub release_planned_mps: f64,
    /// The result of each throw (the candidate, then its perturbations).
    #[serde(skip)]
    pub throws: Vec<(Vec<Value>, sweep::Row)>,
}

/// What the throws of one candidate score under `objective` (higher is better): for
/// `skips`, the fewest skips of its throws plus their mean distance / 100 m (distances are
/// far below 100 m, so skips come first); for `distance`, the mean distance; for `effort`,
/// minus the mean release speed (the planner's, or a launcher's launch) when every throw makes
/// the skips asked for (worse than
/// -100 when one does not). A candidate the planner refuses, or whose throw fails, scores
/// -1000.
pub fn score(objective: Objective, throws: &[&sweep::Row]) -> (bool, f64, [f64; 6]) {
    let num = |x: Option<f64>| x.unwrap_or(f64::NAN);
    // the release speed asked of the planner; a launcher's throw has no planner: its launch
    let speed_of = |r: &&sweep::Row| num(r.release_planned_mps.or(r.release_achieved_mps));
    let skips_of = |r: &&sweep::Row| r.skips.map_or(f64::NAN, |s| s as f64);
    let feasible = throws.iter().all(|r| {
        r.thrown()
            && skips_of(r).is_finite()
            && num(r.distance_m).is_finite()
            && speed_of(r).is_finite()
    });
    let n = throws.len().max(1) as f64;
    let skips: Vec<f64> = throws.iter().map(skips_of).collect();
    let dist: Vec<f64> = throws.iter().map(|r| num(r.distance_m)).collect();
    let smin = skips.iter().copied().fold(f64::INFINITY, f64::min);
    let smax = skips.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let smean = skips.iter().sum::<f64>() / n;
    let dmean = dist.iter().sum::<f64>() / n;
    let dsd = (dist.iter().map(|d| (d - dmean).powi(2)).sum::<f64>() / n).sqrt();
    let speed = throws.iter().map(speed_of).sum::<f64>() / n;
    let stats = [smin, smean, smax, dmean, dsd, speed];
    if !feasible {
        return (false, -1000.0, stats);
    }
    let s = match objective {
        Objective::Skips => smin + dmean / 100.0,
        Objective::Distance => dmean,
        Objective::Effort { skips } if smin >= f64::from(skips) => -speed,
        Objective::Effort { skips } => -100.0 - (f64::from(skips) - smin),
    };
    (true, s, stats)
}

/// The journal of every throw (`optimize.journal.csv`, keyed by the point's values) and the
/// fingerprint of what makes a throw's result (`optimize.journal.json`).
struct Journal {
    cache: HashMap<String, sweep::Row>,
    file: Option<Mutex<csv::Writer<std::fs::File>>>,
}

const JOURNAL_CSV: &str = "optimize.journal.csv";
const JOURNAL_JSON: &str = "optimize.journal.json";

impl Journal {
    fn open(dir: &Path, problem: &Problem, fresh: bool) -> Result<Journal, Error> {
        let fp = sweep::Fingerprint::of(&problem.sweep, (1, 1))?;
        // a throw's result depends on the scenario and the FMUs, not on the bounds
        let origin = serde_json::to_string_pretty(&serde_json::json!({
            "scenario": fp.scenario,
            "fmus": fp.fmus,
            "variables": problem.sweep.names,
        }))?;
        let csv_path = dir.join(JOURNAL_CSV);
        let json_path = dir.join(JOURNAL_JSON);
        let width = problem.sweep.names.len();
        let mut cache = HashMap::new();
        if !fresh && csv_path.exists() {
            let earlier = std::fs::read_to_string(&json_path).unwrap_or_default();
            if earlier != origin {
                return Err(Error::scenario(format!(
                    "{}: the journal there is of another problem (scenario, FMUs or variables \
                     differ): --fresh starts over",
                    dir.display()
                )));
            }
            let mut r = csv::ReaderBuilder::new()
                .flexible(true)
                .from_path(&csv_path)
                .map_err(|e| Error::scenario(format!("{}: {e}", csv_path.display())))?;
            for row in r.records() {
                // a line cut by a kill is dropped
                let Ok(row) = row else { continue };
                let cells: Vec<String> = row.iter().map(str::to_string).collect();
                if cells.len() != width + sweep::RESULT_COLUMNS.len() {
                    continue;
                }
                // as is one cut inside a cell (it is thrown again)
                let Ok(result) = sweep::Row::from_cells(&cells[width..]) else {
                    continue;
                };
                cache.insert(cells[..width].join(","), result);
            }
        }
        let mut header: Vec<String> = problem.sweep.names.clone();
        header.extend(sweep::RESULT_COLUMNS.iter().map(|s| s.to_string()));
        let kept: Vec<Vec<String>> = cache
            .iter()
            .map(|(k, result)| {
                let mut row = split_key(k, width);
                row.extend(result.cells());
                row
            })
            .collect();
        crate::output::write_atomic(&json_path, origin.as_bytes())?;
        let w = crate::output::rewrite_journal(&csv_path, &header, kept.iter().map(Vec::as_slice))?;
        Ok(Journal {
            cache,
            file: Some(Mutex::new(w)),
        })
    }

    fn append(&self, point: &[Value], result: &sweep::Row) -> Result<(), Error> {
        let Some(f) = &self.file else { return Ok(()) };
        let mut row: Vec<String> = point.iter().map(sweep::value_cell).collect();
        row.extend(result.cells());
        let mut w = f.lock().expect("lock");
        w.write_record(&row)?;
        Ok(w.flush()?)
    }

    fn finish(dir: &Path) {
        let _ = std::fs::remove_file(dir.join(JOURNAL_CSV));
        let _ = std::fs::remove_file(dir.join(JOURNAL_JSON));
    }
}

/// The journal's key back into cells (values never contain a comma: numbers, booleans and
/// enumeration items).
fn split_key(k: &str, width: usize) -> Vec<String> {
    let cells: Vec<String> = k.split(',').map(str::to_string).collect();
    debug_assert_eq!(cells.len(), width);
    cells
}

/// Evaluates candidates: throws (or finds in the journal) each one's perturbed throws.
struct Evaluator<'p> {
    problem: &'p Problem,
    thrower: Thrower<'p>,
    journal: Journal,
    /// Throws spent (found in the journal or thrown now) and thrown now.
    spent: AtomicUsize,
    thrown: AtomicUsize,
    stop: &'p AtomicBool,
    error: Mutex<Option<Error>>,
    progress: Box<dyn Fn(usize) + Sync + 'p>,
    /// The fewest skips of the best fully thrown candidate before the current batch or
    /// generation (`i32::MIN`: none yet): a candidate whose own throw skips less cannot
    /// beat it. Set between batches only, so that a batch's candidates, thrown in
    /// parallel, are screened against the same bar whatever order they finish in.
    bar: std::sync::atomic::AtomicI32,
}

impl Evaluator<'_> {
    fn candidate(&self, method: Method, combo: usize, generation: usize, u: &[f64]) -> Scored {
        let point = self.problem.point(u, combo);
        let name = format!("{method:?}").to_lowercase();
        self.scored(
            name,
            combo,
            generation,
            point,
            self.problem.spec.search.screen,
        )
    }

    /// Whether a candidate whose own throw gave `first` can still be the best: not when the
    /// throw was refused or failed (the candidate is infeasible whatever its perturbations
    /// do), nor, for the most skips, when it skipped less than the bar (its fewest skips can
    /// only be lower, and the distance term is below one skip).
    fn worth_perturbing(&self, first: &sweep::Row) -> bool {
        let (feasible, _, _) = score(self.problem.spec.objective, &[first]);
        if !feasible {
            return false;
        }
        match self.problem.spec.objective {
            Objective::Skips => {
                first.skips.unwrap_or(i64::MIN) >= i64::from(self.bar.load(Ordering::Relaxed))
            }
            Objective::Distance | Objective::Effort { .. } => true,
        }
    }

    /// Raises the bar to the best fully thrown candidate of `scored` (between batches).
    fn raise_bar(&self, scored: &[Scored]) {
        if let Some(m) = scored
            .iter()
            .filter(|s| s.feasible && !s.screened)
            .map(|s| s.skips_min)
            .max()
        {
            self.bar.fetch_max(m, Ordering::Relaxed);
        }
    }

    /// Throws `point` and its perturbations and scores them; with `screen`, the
    /// perturbations only if the point's own throw is [worth perturbing](Self::worth_perturbing).
    fn scored(
        &self,
        method: String,
        combo: usize,
        generation: usize,
        point: Vec<Value>,
        screen: bool,
    ) -> Scored {
        let p = self.problem;
        let k_all = 1 + p.spec.search.perturbations;
        let mut throws: Vec<(Vec<Value>, sweep::Row)> = Vec::with_capacity(k_all);
        let mut screened = false;
        for k in 0..k_all {
            if k == 1 && screen && !self.worth_perturbing(&throws[0].1) {
                screened = true;
                break;
            }
            let q = p.perturbed(&point, k);
            let key = key(&q);
            let result = match self.journal.cache.get(&key) {
                Some(r) => r.clone(),
                None => {
                    let r = self.thrower.throw(&q);
                    if let Err(e) = self.journal.append(&q, &r) {
                        self.error.lock().expect("lock").get_or_insert(e);
                        self.stop.store(true, Ordering::Relaxed);
                    }
                    self.thrown.fetch_add(1, Ordering::Relaxed);
                    r
                }
            };
            (self.progress)(self.spent.fetch_add(1, Ordering::Relaxed) + 1);
            throws.push((q, result));
        }
        let results: Vec<&sweep::Row> = throws.iter().map(|t| &t.1).collect();
        let (feasible, score, s) = score(p.spec.objective, &results);
        Scored {
            method,
            combo,
            generation,
            values: p
                .sweep
                .names
                .iter()
                .zip(&point)
                .map(|(n, v)| (n.clone(), serde_json::json!(sweep::value_cell(v))))
                .collect(),
            point,
            feasible,
            screened,
            score,
            skips_min: s[0] as i32,
            skips_mean: s[1],
            skips_max: s[2] as i32,
            distance_mean_m: s[3],
            distance_sd_m: s[4],
            release_planned_mps: s[5],
            throws,
        }
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// One search: Bayesian optimisation, CMA-ES or random over each discrete combination with its share of `budget`
/// throws. A batch or generation starts only if the share still holds it at the full price
/// of every candidate (1 + perturbations), so the budget is never overspent; screened
/// candidates cost one throw, which leaves more for the search.
fn search(
    ev: &Evaluator<'_>,
    method: Method,
    budget: usize,
    seed: u64,
    pool: &rayon::ThreadPool,
) -> Result<Vec<Scored>, Error> {
    let p = ev.problem;
    let cost = 1 + p.spec.search.perturbations;
    let share = budget / p.combos.len();
    let n = p.dim();
    let mut all = Vec::new();
    for combo in 0..p.combos.len() {
        let seed = seed.wrapping_add(combo as u64);
        let start = ev.spent.load(Ordering::Relaxed);
        let spent = || ev.spent.load(Ordering::Relaxed) - start;
        if n == 0 {
            all.push(ev.candidate(method, combo, 0, &[]));
            continue;
        }
        match method {
            Method::Random => {
                let mut points = uniform(seed, n);
                all.extend(in_batches(
                    ev,
                    pool,
                    method,
                    combo,
                    &mut points,
                    share,
                    &spent,
                ));
            }
            Method::Bayes => {
                // the same uniform start as CMA-ES's (the scenario's throw first), then
                // batches of the workers' count where the surrogate expects most
                let mut found = uniform_start(ev, pool, method, combo, seed, share, &spent);
                let workers = pool.current_num_threads().max(1);
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x000b_a5e5);
                for generation in 1.. {
                    let fits = share.saturating_sub(spent()) / cost;
                    if fits == 0 || ev.stopped() {
                        break;
                    }
                    let batch = propose(p, &found, workers.min(fits), &mut rng);
                    found.extend(scored_batch(ev, pool, method, combo, generation, &batch));
                }
                all.extend(found);
            }
            Method::Cmaes => {
                // a third of the share's throws on candidates spread uniformly over the box
                // first (screened ones cost one throw, so most of this third goes on new
                // points): the score is a step function of the variables (skips), with
                // narrow regions of many skips, and CMA-ES started from the middle finds the
                // nearest plateau, not the best; each CMA-ES run then starts from one of the
                // best of them, in turn (a stream of its own: not random search's points with
                // the same seed) and the scenario's own throw first; the uniform start is
                // generation 0, CMA-ES's generations count from 1
                let mut spread = uniform_start(ev, pool, method, combo, seed, share, &spent);
                let mut starts: Vec<Vec<f64>> = {
                    let mut ranked: Vec<&Scored> = spread.iter().collect();
                    ranked.sort_by(|a, b| b.score.total_cmp(&a.score));
                    ranked.iter().map(|s| p.coords(&s.point)).collect()
                };
                if starts.is_empty() {
                    starts.push(vec![0.5; n]);
                }
                let generation = AtomicUsize::new(1);
                let uniform_start = spread.len();
                let found: Mutex<Vec<Scored>> = Mutex::new(std::mem::take(&mut spread));
                let objective = |x: &cmaes::DVector<f64>| -> f64 {
                    let u: Vec<f64> = x.iter().copied().collect();
                    let outside: f64 = u
                        .iter()
                        .map(|v| (v - v.clamp(0.0, 1.0)).powi(2))
                        .sum::<f64>();
                    let s = ev.candidate(method, combo, generation.load(Ordering::Relaxed), &u);
                    let f = -s.score + 10.0 * outside;
                    found.lock().expect("lock").push(s);
                    f
                };
                // restarts (each with a seed of its own) until the budget is spent: CMA-ES
                // stops itself once its distribution has shrunk (a few dozen throws in two
                // dimensions), and a fresh start from the middle may find another optimum
                for restart in 0u64.. {
                    if spent() >= share || ev.stopped() {
                        break;
                    }
                    // CMA-ES's own population (4 + 3 ln n), or the problem's, or what the
                    // budget left allows at full price (at least 2)
                    let default = 4 + (3.0 * (n as f64).ln()).floor() as usize;
                    let lambda = p.spec.search.population.unwrap_or(default);
                    let lambda = lambda.min(share.saturating_sub(spent()) / cost);
                    if lambda < 2 {
                        break;
                    }
                    let start = starts[restart as usize % starts.len()].clone();
                    let options =
                        cmaes::CMAESOptions::new(start, p.spec.search.step.unwrap_or(START_STEP))
                            .seed(seed.wrapping_add(restart.wrapping_mul(7919)))
                            .population_size(lambda);
                    let mut cma = options
                        .build(&objective)
                        .map_err(|e| Error::scenario(format!("CMA-ES: {e:?}")))?;
                    let per_generation = cma.parameters().lambda() * cost;
                    let mut converged = false;
                    while spent() + per_generation <= share && !ev.stopped() {
                        let done = pool.install(|| cma.next_parallel());
                        generation.fetch_add(1, Ordering::Relaxed);
                        ev.raise_bar(&found.lock().expect("lock"));
                        if done.is_some() {
                            converged = true; // one of the algorithm's termination criteria
                            break;
                        }
                    }
                    if !converged && spent() + per_generation > share {
                        break;
                    }
                }
                let mut found = found.into_inner().expect("lock");
                // the order the parallel evaluations finished in is not the search's: sort
                // each generation by its points, so that the record is the same every run
                // (the uniform start is in its batches' order already)
                found[uniform_start..].sort_by(|a, b| {
                    (a.generation, key(&a.point)).cmp(&(b.generation, key(&b.point)))
                });
                all.extend(found);
            }
        }
    }
    Ok(all)
}

/// CMA-ES's first step, in the box's [0, 1] coordinates, around one of the best points of the
/// uniform start.
const START_STEP: f64 = 0.15;

/// The surrogate's length scale in the box's [0, 1] coordinates: about the width of the
/// default problem's regions of many skips (a tenth of each range: docs/optimize.md).
const LENGTH: f64 = 0.1;

/// The next `q` points for [`Method::Bayes`]: each where the Gaussian process over the
/// candidates so far (`found`; a refused or failed one, or one short of the skips asked for,
/// at one below the worst of the others, so that the process learns where not to go without
/// the -1000 or -100 dwarfing the rest)
/// predicts the highest expected improvement over the best, among 2000 uniform points and
/// 1000 near the five best (uniform within 0.05 per coordinate); the batch's later points after the
/// earlier ones are added at their predicted score (Ginsbourger's kriging believer).
fn propose(
    p: &Problem,
    found: &[Scored],
    q: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let n = p.dim();
    // a candidate that answers the question: thrown, and (least effort) with the skips asked
    // for; the others' scores (-1000, below -100) are cliffs the process cannot model
    let answers = |s: &Scored| s.feasible && s.score > -100.0;
    let worst = found
        .iter()
        .filter(|s| answers(s))
        .map(|s| s.score)
        .fold(f64::INFINITY, f64::min);
    let floor = if worst.is_finite() { worst - 1.0 } else { -1.0 };
    let mut points: Vec<Vec<f64>> = found.iter().map(|s| p.coords(&s.point)).collect();
    let mut scores: Vec<f64> = found
        .iter()
        .map(|s| if answers(s) { s.score } else { floor })
        .collect();
    let mut ranked: Vec<usize> = (0..scores.len()).collect();
    ranked.sort_by(|a, b| scores[*b].total_cmp(&scores[*a]));
    let mut pool: Vec<Vec<f64>> = (0..2000)
        .map(|_| (0..n).map(|_| rng.random::<f64>()).collect())
        .collect();
    for k in 0..1000 {
        if let Some(&i) = ranked.get(k % 5) {
            pool.push(
                points[i]
                    .iter()
                    .map(|x| (x + 0.05 * (2.0 * rng.random::<f64>() - 1.0)).clamp(0.0, 1.0))
                    .collect(),
            );
        }
    }
    let mut out = Vec::with_capacity(q);
    for _ in 0..q {
        let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let Some(gp) = crate::surrogate::Process::fit(&points, &scores, LENGTH, 1e-4) else {
            out.push((0..n).map(|_| rng.random::<f64>()).collect());
            continue;
        };
        let pick = pool
            .iter()
            .map(|x| gp.expected_improvement(x, best))
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |(i, _)| i);
        let x = pool.swap_remove(pick);
        let (mu, _) = gp.predict(&x);
        points.push(x.clone());
        scores.push(mu);
        out.push(x);
    }
    out
}

/// Points uniform in the [0, 1]^n box, without end (ChaCha8 from `seed`).
fn uniform(seed: u64, n: usize) -> impl Iterator<Item = Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    std::iter::repeat_with(move || (0..n).map(|_| rng.random::<f64>()).collect())
}

/// Scores the candidates of `points` in batches of the workers' count (so that Ctrl-C stops
/// soon), each batch's index its generation, while `share` throws still pay for a batch at
/// full price ([`search`]); the screening bar is raised after each batch.
fn in_batches(
    ev: &Evaluator<'_>,
    pool: &rayon::ThreadPool,
    method: Method,
    combo: usize,
    points: &mut dyn Iterator<Item = Vec<f64>>,
    share: usize,
    spent: &dyn Fn() -> usize,
) -> Vec<Scored> {
    let cost = 1 + ev.problem.spec.search.perturbations;
    let workers = pool.current_num_threads().max(1);
    let mut all = Vec::new();
    for b in 0.. {
        let fits = share.saturating_sub(spent()) / cost;
        let batch: Vec<Vec<f64>> = points.take(workers.min(fits)).collect();
        if batch.is_empty() || ev.stopped() {
            break;
        }
        all.extend(scored_batch(ev, pool, method, combo, b, &batch));
    }
    all
}

/// Scores the candidates of `batch` in parallel on `pool` (each candidate's throws on one
/// worker), then raises the screening bar: between batches, never during one.
fn scored_batch(
    ev: &Evaluator<'_>,
    pool: &rayon::ThreadPool,
    method: Method,
    combo: usize,
    generation: usize,
    batch: &[Vec<f64>],
) -> Vec<Scored> {
    let scored: Vec<Scored> = pool.install(|| {
        use rayon::prelude::*;
        batch
            .par_iter()
            .map(|u| ev.candidate(method, combo, generation, u))
            .collect()
    });
    ev.raise_bar(&scored);
    scored
}

/// The start Bayesian optimisation and CMA-ES share: the scenario's own throw, then points
/// uniform over the box (a stream of their own, not random search's with the same seed),
/// until a third of the `share` of throws is spent; every candidate generation 0.
fn uniform_start(
    ev: &Evaluator<'_>,
    pool: &rayon::ThreadPool,
    method: Method,
    combo: usize,
    seed: u64,
    share: usize,
    spent: &dyn Fn() -> usize,
) -> Vec<Scored> {
    let p = ev.problem;
    let cost = 1 + p.spec.search.perturbations;
    let mut explore =
        std::iter::once(p.incumbent.clone()).chain(uniform(seed ^ 0x00c0_ffee, p.dim()));
    let third = (share / 3).max(cost);
    let mut found = in_batches(ev, pool, method, combo, &mut explore, third, spent);
    for s in &mut found {
        s.generation = 0;
    }
    found
}

/// The best of `scored` (highest score; ties: the first).
fn best(scored: &[Scored]) -> Option<&Scored> {
    scored.iter().fold(None, |b: Option<&Scored>, s| match b {
        Some(b) if b.score >= s.score => Some(b),
        _ => Some(s),
    })
}

/// The best-so-far score against the throws spent (a screened candidate costs its one
/// throw), from the first feasible candidate on.
fn convergence(scored: &[Scored]) -> Vec<(f64, f64)> {
    let mut best: Option<f64> = None;
    let mut points = Vec::new();
    let mut spent = 0;
    for s in scored {
        spent += s.throws.len();
        if s.feasible {
            best = Some(best.map_or(s.score, |b| b.max(s.score)));
        }
        if let Some(b) = best {
            points.push((spent as f64, b));
        }
    }
    points
}

/// The throws `scored` spent.
fn throws_of(scored: &[Scored]) -> usize {
    scored.iter().map(|s| s.throws.len()).sum()
}

/// The best throw of a sweep table over the problem's variables, scored by the objective on
/// its single throws.
fn grid_best(
    problem: &Problem,
    table: &Path,
) -> Result<(f64, serde_json::Value, Vec<Value>), Error> {
    let t = sweep::read_table(table)?;
    // a sweep over exactly the problem's variables (its factors: the columns but the index
    // and the results)
    let mut factors: Vec<&String> = t.header[1..]
        .iter()
        .filter(|h| !sweep::RESULT_COLUMNS.contains(&h.as_str()))
        .collect();
    let mut names: Vec<&String> = problem.sweep.names.iter().collect();
    factors.sort();
    names.sort();
    if factors != names {
        return Err(Error::scenario(format!(
            "--grid {}: a sweep over {factors:?}, not over the problem's variables {names:?}",
            table.display()
        )));
    }
    let mut best: Option<(f64, usize)> = None;
    for i in 0..t.rows.len() {
        let r = t
            .result(i)
            .map_err(|e| e.context(format!("--grid {}", table.display())))?;
        let (_, s, _) = score(problem.spec.objective, &[&r]);
        if best.is_none_or(|(b, _)| s > b) {
            best = Some((s, i));
        }
    }
    let (s, i) =
        best.ok_or_else(|| Error::scenario(format!("--grid {}: no throws", table.display())))?;
    let row = t.object(i);
    // its point, to throw it again with the perturbations the candidates get
    let point = problem
        .sweep
        .names
        .iter()
        .zip(&problem.vars)
        .map(|(n, var)| {
            let cell = &t.rows[i][t.column(n).expect("checked")];
            match var {
                Var::Continuous { .. } => cell.parse::<f64>().map(Value::Real).map_err(|_| {
                    format!(
                        "--grid {}: `{n}` = `{cell}` is not a number",
                        table.display()
                    )
                }),
                Var::Discrete(levels) => levels
                    .iter()
                    .find(|l| sweep::value_cell(l) == *cell)
                    .cloned()
                    .ok_or_else(|| {
                        format!(
                            "--grid {}: `{n}` = `{cell}` is not one of the problem's levels",
                            table.display()
                        )
                    }),
            }
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(Error::scenario)?;
    Ok((
        s,
        serde_json::json!({ "table": table.display().to_string(), "throws": t.rows.len(), "score": s, "row": row }),
        point,
    ))
}

/// What `skipsim optimize` found.
pub struct Outcome {
    pub best: Option<Scored>,
    pub lines: Vec<String>,
    pub interrupted: bool,
}

/// Runs `skipsim optimize`.
pub fn optimize(args: &OptimizeArgs, stop: &AtomicBool) -> Result<Outcome, Error> {
    let mut problem = Problem::load(&args.file)?;
    if let Some(b) = args.budget {
        problem.spec.search.budget = b;
    }
    if let Some(s) = args.seed {
        problem.spec.search.seed = s;
    }
    if let Some(m) = args.method {
        problem.spec.search.method = m;
    }
    let search_spec = problem.spec.search.clone();
    // CMA-ES's own settings with another search would be silently ignored: refused
    if search_spec.method != Method::Cmaes {
        let set: Vec<&str> = [
            ("search.step", search_spec.step.is_some()),
            ("search.population", search_spec.population.is_some()),
        ]
        .iter()
        .filter(|(_, on)| *on)
        .map(|(n, _)| *n)
        .collect();
        if !set.is_empty() {
            return Err(Error::scenario(format!(
                "{}: {} set, but {} CMA-ES's only and the search is `{}` (method = \"cmaes\" \
                 or --method cmaes to use it)",
                args.file.display(),
                set.join(" and "),
                if set.len() == 1 { "it is" } else { "they are" },
                format!("{:?}", search_spec.method).to_lowercase()
            )));
        }
    }
    let cost = 1 + search_spec.perturbations;
    if search_spec.budget == 0 || search_spec.budget < cost * problem.combos.len() {
        let combos = match problem.combos.len() {
            1 => String::new(),
            n => format!(", one for each of {n} combinations of the discrete variables"),
        };
        return Err(Error::scenario(format!(
            "--budget {}: expected at least {} throws ({cost} per candidate{combos})",
            search_spec.budget,
            cost * problem.combos.len(),
        )));
    }
    let jobs = sweep::workers(args.jobs)?;
    let grid = match &args.grid {
        Some(t) => Some(grid_best(&problem, t)?),
        None => None,
    };
    let folder =
        crate::output::Folder::claim(&args.out, "skipsim optimize")?.summary("optimize.json");
    let journal = Journal::open(&args.out, &problem, args.fresh)?;
    let resumed = journal.cache.len();
    let runs = if args.compare_random && search_spec.method != Method::Random {
        vec![search_spec.method, Method::Random]
    } else {
        vec![search_spec.method]
    };
    let total = search_spec.budget * runs.len();
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} throws [{bar:40}] {pos}/{len} {msg} {elapsed} ({eta} left)",
            )
            .expect("template")
            .progress_chars("=> "),
        );
        b
    };
    let wall = Instant::now();
    let thrower = Thrower::new(&problem.sweep, jobs)?;
    let branch = thrower.branch().map(|b| b.time);
    let offset = AtomicUsize::new(0);
    let ev = Evaluator {
        problem: &problem,
        thrower,
        journal,
        spent: AtomicUsize::new(0),
        thrown: AtomicUsize::new(0),
        stop,
        error: Mutex::new(None),
        progress: Box::new(|n| bar.set_position((offset.load(Ordering::Relaxed) + n) as u64)),
        bar: std::sync::atomic::AtomicI32::new(i32::MIN),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| Error::run(format!("the worker threads: {e}")))?;
    let mut results: Vec<(Method, Vec<Scored>)> = Vec::new();
    for (i, &m) in runs.iter().enumerate() {
        bar.set_message(format!("({m:?})").to_lowercase());
        offset.store(i * search_spec.budget, Ordering::Relaxed);
        ev.spent.store(0, Ordering::Relaxed);
        ev.bar.store(i32::MIN, Ordering::Relaxed); // each method on its own findings
        let scored = search(&ev, m, search_spec.budget, search_spec.seed, &pool)?;
        results.push((m, scored));
        if ev.stopped() {
            break;
        }
    }
    // the grid sweep's best, thrown again with the perturbations a candidate gets: is it a
    // throw that skips reliably, or a lucky one?
    let grid_again = match &grid {
        Some((_, _, point)) if !ev.stopped() => {
            let combo = problem
                .combos
                .iter()
                .position(|c| {
                    let mut d = 0;
                    problem.vars.iter().zip(point).all(|(v, x)| match v {
                        Var::Discrete(_) => {
                            d += 1;
                            c[d - 1] == *x
                        }
                        _ => true,
                    })
                })
                .unwrap_or(0);
            Some(ev.scored("grid".into(), combo, 0, point.clone(), false))
        }
        _ => None,
    };
    bar.finish_and_clear();
    if let Some(e) = ev.error.lock().expect("lock").take() {
        return Err(e);
    }
    let interrupted = stop.load(Ordering::Relaxed);
    let wall_s = wall.elapsed().as_secs_f64();
    let thrown = ev.thrown.load(Ordering::Relaxed);
    drop(ev);
    let stage = folder.staging();
    write_tables(stage, &problem, &results)?;
    let main = &results[0].1;
    let best_main = best(main).cloned();
    // the convergence plot: best-so-far against throws spent
    let mut series: Vec<crate::plots::Series> = results
        .iter()
        .map(|(m, s)| crate::plots::Series {
            name: match m {
                Method::Cmaes => "CMA-ES".into(),
                Method::Random => "random search".into(),
                Method::Bayes => "Bayesian optimisation".into(),
            },
            points: convergence(s),
        })
        .collect();
    series.retain(|s| !s.points.is_empty());
    // the grid's best as a candidate is scored (with its perturbations), else on its one throw
    let hlines = grid
        .as_ref()
        .map(|(s, g, _)| {
            let throws = g["throws"].as_u64().unwrap_or(0);
            match &grid_again {
                Some(a) => vec![(
                    a.score,
                    format!("grid sweep's best ({throws} throws), perturbed"),
                )],
                None => vec![(*s, format!("grid sweep's best ({throws} throws)"))],
            }
        })
        .unwrap_or_default();
    let y_label = match problem.spec.objective {
        Objective::Skips => "score: fewest skips + mean distance / 100 m",
        Objective::Distance => "score: mean distance (m)",
        Objective::Effort { .. } => "score: - planned release speed (m/s)",
    };
    let title = format!(
        "Best so far: {}",
        problem
            .spec
            .description
            .clone()
            .unwrap_or_else(|| args.file.display().to_string())
    );
    if let Err(e) = crate::plots::write(
        stage,
        "convergence",
        &crate::plots::Chart {
            title: &title,
            x_label: "throws spent",
            y_label,
            series,
            hlines,
            marks: Vec::new(),
            equal_aspect: false,
            y_names: vec![],
        },
    ) {
        eprintln!("skipsim: plots skipped: {e}");
    }
    let mut lines = Vec::new();
    if let Some(b) = &best_main {
        write_best_toml(&stage.join("best.toml"), &problem, &args.out, b)?;
        lines.push(describe(&problem, "best", b));
    }
    let spent: usize = results.iter().map(|(_, s)| throws_of(s)).sum();
    let mut summary = serde_json::json!({
        "problem": args.file.display().to_string(),
        "description": problem.spec.description,
        "objective": problem.spec.objective,
        "search": search_spec,
        "variables": problem.sweep.names.iter().zip(&problem.vars).map(|(n, v)| match v {
            Var::Continuous { min, max } => serde_json::json!({ "name": n, "min": min, "max": max }),
            Var::Discrete(l) => serde_json::json!({ "name": n, "levels": l.iter().map(sweep::value_cell).collect::<Vec<_>>() }),
        }).collect::<Vec<_>>(),
        "branch_time_s": branch,
        "workers": jobs,
        "throws_spent": spent,
        "candidates_screened": results.iter().map(|(_, s)| s.iter().filter(|c| c.screened).count()).sum::<usize>(),
        "throws_on_the_grid_best": grid_again.as_ref().map(|_| cost),
        "throws_run": thrown,
        "throws_from_journal": resumed,
        "wall_s": wall_s,
        "interrupted": interrupted,
        "best": best_main,
    });
    for (m, s) in results.iter().skip(1) {
        if let Some(b) = best(s) {
            summary[format!("{m:?}_best").to_lowercase()] = serde_json::json!(b);
            lines.push(describe(
                &problem,
                &format!("{m:?} search's best").to_lowercase(),
                b,
            ));
        }
    }
    if let Some((s, g, _)) = &grid {
        summary["grid_best"] = g.clone();
        lines.push(format!(
            "grid sweep's best ({} throws): score {} on its one throw",
            g["throws"],
            fmi2::model::number(*s)
        ));
    }
    if let Some(again) = &grid_again {
        summary["grid_best_perturbed"] = serde_json::json!(again);
        lines.push(describe(
            &problem,
            "grid sweep's best thrown again with the perturbations",
            again,
        ));
    }
    summary["files"] = serde_json::json!(folder.files()?);
    crate::output::write_atomic(
        &stage.join("optimize.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    folder.commit()?;
    if !interrupted {
        Journal::finish(&args.out);
    }
    let extra = if grid_again.is_some() {
        format!(" and {cost} on the grid's best")
    } else {
        String::new()
    };
    lines.push(format!(
        "{spent} throws on the search{extra} ({thrown} run now, the rest from the journal) in \
         {wall_s:.1} s on {jobs} workers; results in {}",
        args.out.display()
    ));
    Ok(Outcome {
        best: best_main,
        lines,
        interrupted,
    })
}

fn describe(p: &Problem, what: &str, b: &Scored) -> String {
    let values: Vec<String> = b
        .point
        .iter()
        .enumerate()
        .map(|(i, v)| p.show(i, v))
        .collect();
    format!(
        "{what}: {}; skips {}-{} (mean {:.2}) over {} throws, distance {:.3} +- {:.3} m, release {:.3} m/s{}",
        values.join(", "),
        b.skips_min,
        b.skips_max,
        b.skips_mean,
        b.throws.len(),
        b.distance_mean_m,
        b.distance_sd_m,
        b.release_planned_mps,
        if b.feasible { "" } else { " (infeasible)" }
    )
}

/// evaluations.csv (every throw) and candidates.csv (every candidate with its score).
fn write_tables(dir: &Path, p: &Problem, results: &[(Method, Vec<Scored>)]) -> Result<(), Error> {
    let mut ev = csv::Writer::from_writer(Vec::new());
    let mut cand = csv::Writer::from_writer(Vec::new());
    let mut h = vec!["method", "combo", "generation", "candidate", "perturbation"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    h.extend(p.sweep.names.iter().cloned());
    h.extend(sweep::RESULT_COLUMNS.iter().map(|s| s.to_string()));
    ev.write_record(&h)?;
    let mut h = vec!["method", "combo", "generation", "candidate"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    h.extend(p.sweep.names.iter().cloned());
    h.extend(
        [
            "feasible",
            "screened",
            "score",
            "skips_min",
            "skips_mean",
            "skips_max",
            "distance_mean_m",
            "distance_sd_m",
            "release_planned_mps",
        ]
        .map(String::from),
    );
    cand.write_record(&h)?;
    for (m, scored) in results {
        let m = format!("{m:?}").to_lowercase();
        for (i, s) in scored.iter().enumerate() {
            let lead = [
                m.clone(),
                s.combo.to_string(),
                s.generation.to_string(),
                i.to_string(),
            ];
            for (k, (q, result)) in s.throws.iter().enumerate() {
                let mut row: Vec<String> = lead.to_vec();
                row.push(k.to_string());
                row.extend(q.iter().map(sweep::value_cell));
                row.extend(result.cells());
                ev.write_record(&row)?;
            }
            let mut row: Vec<String> = lead.to_vec();
            row.extend(s.point.iter().map(sweep::value_cell));
            row.extend([
                s.feasible.to_string(),
                s.screened.to_string(),
                s.score.to_string(),
                s.skips_min.to_string(),
                s.skips_mean.to_string(),
                s.skips_max.to_string(),
                s.distance_mean_m.to_string(),
                s.distance_sd_m.to_string(),
                s.release_planned_mps.to_string(),
            ]);
            cand.write_record(&row)?;
        }
    }
    crate::output::write_atomic(&dir.join("evaluations.csv"), &ev.into_inner()?)?;
    crate::output::write_atomic(&dir.join("candidates.csv"), &cand.into_inner()?)
}

/// `best.toml`: the problem's scenario with its parameters and launch, and the best
/// candidate's values, so that `skipsim run OUT/best.toml` throws it with its replay and
/// plots: the same throw the search made. Where the search's throws branched from the
/// load-up, the scenario runs to it with the `hold` values and its own request, and an
/// `[[on]]` table sets the best values and the `go` values there (`run::on`), the throw
/// ending `throw_time` later: the search's throw bit for bit (tested). Otherwise the best
/// values are the scenario's parameters, the whole mission thrown as the search threw it.
fn write_best_toml(path: &Path, p: &Problem, out: &Path, b: &Scored) -> Result<(), Error> {
    let base = p
        .file
        .parent()
        .unwrap_or(Path::new("."))
        .join(&p.spec.scenario);
    let text = std::fs::read_to_string(&base)
        .map_err(|e| Error::scenario(format!("{}: {e}", base.display())))?;
    let mut t: toml::Table =
        toml::from_str(&text).map_err(|e| Error::scenario(format!("{}: {e}", base.display())))?;
    // the system, as the scenario names it, from where best.toml lives
    if let Some(toml::Value::String(sys)) = t.get("system") {
        let abs = base.parent().unwrap_or(Path::new(".")).join(sys);
        t.insert(
            "system".into(),
            toml::Value::String(relative(&abs, out).display().to_string()),
        );
    }
    t.insert(
        "description".into(),
        toml::Value::String(format!(
            "the best throw skipsim optimize found for {} ({})",
            p.file.display(),
            describe(p, "best", b)
        )),
    );
    // the problem's own stop time and end conditions, as its throws had them
    if let Some(stop) = p.spec.stop_time {
        t.insert("stop_time".into(), toml::Value::Float(stop));
    }
    if let Some(extra) = &p.spec.end_when {
        let mut names = match t.get("end_when") {
            Some(toml::Value::String(s)) => vec![s.clone()],
            Some(toml::Value::Array(a)) => a
                .iter()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect(),
            _ => Vec::new(),
        };
        names.extend(extra.names());
        t.insert(
            "end_when".into(),
            toml::Value::Array(names.into_iter().map(toml::Value::String).collect()),
        );
    }
    let mut params = match t.remove("parameters") {
        Some(toml::Value::Table(params)) => params,
        None => toml::Table::new(),
        Some(_) => {
            return Err(Error::scenario(format!(
                "{}: `parameters` is not a table",
                base.display()
            )));
        }
    };
    for (k, v) in &p.spec.parameters {
        params.insert(k.clone(), v.clone());
    }
    let mut launch = toml::Table::new();
    if let Some(toml::Value::Table(l)) = t.get("launch") {
        launch = l.clone();
    }
    if let Some(l) = &p.spec.launch {
        let extra = toml::Value::try_from(l)?;
        if let toml::Value::Table(e) = extra {
            launch.extend(e);
        }
    }
    let mut best = toml::Table::new();
    for (n, v) in p.sweep.names.iter().zip(&b.point) {
        let value = match v {
            Value::Real(x) => toml::Value::Float(*x),
            Value::Integer(i) => toml::Value::Integer(*i),
            Value::Boolean(x) => toml::Value::Boolean(*x),
            Value::String(s) => toml::Value::String(s.clone()),
        };
        match n.strip_prefix("launch.") {
            Some(field) => {
                launch.insert(field.to_string(), value);
            }
            None => {
                best.insert(n.clone(), value);
            }
        }
    }
    match (&p.sweep.no_branch, &p.spec.branch) {
        (None, Some(branch)) => {
            // the base run as the search's: held at the load-up with the scenario's request
            params.extend(branch.hold.clone());
            let mut set = branch.go.clone();
            set.extend(best);
            let mut on = toml::Table::new();
            on.insert("when".into(), toml::Value::String(branch.when.clone()));
            on.insert("set".into(), toml::Value::Table(set));
            if let Some(d) = p.spec.throw_time {
                on.insert("stop_after".into(), toml::Value::Float(d));
            }
            t.insert(
                "on".into(),
                toml::Value::Array(vec![toml::Value::Table(on)]),
            );
        }
        _ => {
            params.extend(best);
            if let Some(d) = p.spec.throw_time {
                // a whole throw ends `throw_time` after the start (sweep::throw_at)
                let start = p.sweep.job.scenario.as_ref().and_then(|s| s.start_time);
                let start = start.or(p.sweep.job.spec.start_time).unwrap_or(0.0);
                let stop = p
                    .spec
                    .stop_time
                    .or(p.sweep.job.scenario.as_ref().and_then(|s| s.stop_time))
                    .or(p.sweep.job.spec.stop_time)
                    .map_or(start + d, |s| s.min(start + d));
                t.insert("stop_time".into(), toml::Value::Float(stop));
            }
        }
    }
    t.insert("parameters".into(), toml::Value::Table(params));
    if !launch.is_empty() {
        t.insert("launch".into(), toml::Value::Table(launch));
    }
    let text = toml::to_string(&t)?;
    crate::output::write_atomic(path, text.as_bytes())
}

/// `path` relative to the folder `from` (both made absolute): how a file written into `from`
/// names it. Written here because it is four lines on canonical paths.
fn relative(path: &Path, from: &Path) -> PathBuf {
    let (Ok(p), Ok(f)) = (path.canonicalize(), from.canonicalize()) else {
        return path.to_path_buf();
    };
    let common = p
        .components()
        .zip(f.components())
        .take_while(|(a, b)| a == b)
        .count();
    let mut r = PathBuf::new();
    for _ in f.components().skip(common) {
        r.push("..");
    }
    r.extend(p.components().skip(common));
    r
}
