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

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use clap::Args;
use rand::{Rng, SeedableRng};
use serde::Deserialize;

use crate::run::{self, Job, OneOrMany};
use cosim::master::{self, End, Settings};
use cosim::record::Columns;
use cosim::ssp::Value;
use cosim::system::{System, fan_out};

#[derive(Debug, Clone, Args)]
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
}

#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// Shard tables (sweep.csv of each shard).
    pub tables: Vec<PathBuf>,
    /// Output directory of the merged table and its plots.
    #[arg(long, default_value = "results/sweep")]
    pub out: PathBuf,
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

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Design {
    #[default]
    Grid,
    Random,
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

/// A launch as a person writes it (a `[launch]` table of a scenario or a sweep): speed (m/s),
/// `angle_deg` below the horizontal, `attack_deg` (the face pitched back, leading edge up),
/// `spin` about the face normal (rad/s), `tumble` (rad/s, the face pitching leading edge up
/// about the horizontal axis across the heading), `height` of the centre above the water (m)
/// and `heading_deg` from +x towards +y. Unset fields keep [`Launch::default`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchSpec {
    pub speed: Option<f64>,
    pub angle_deg: Option<f64>,
    pub attack_deg: Option<f64>,
    pub spin: Option<f64>,
    pub tumble: Option<f64>,
    pub height: Option<f64>,
    pub heading_deg: Option<f64>,
}

impl LaunchSpec {
    /// `self` with `over`'s fields where it sets them.
    pub fn merged(&self, over: &LaunchSpec) -> LaunchSpec {
        LaunchSpec {
            speed: over.speed.or(self.speed),
            angle_deg: over.angle_deg.or(self.angle_deg),
            attack_deg: over.attack_deg.or(self.attack_deg),
            spin: over.spin.or(self.spin),
            tumble: over.tumble.or(self.tumble),
            height: over.height.or(self.height),
            heading_deg: over.heading_deg.or(self.heading_deg),
        }
    }

    /// The launch, in SI units.
    pub fn launch(&self) -> Launch {
        let d = Launch::default();
        Launch {
            speed: self.speed.unwrap_or(d.speed),
            angle: self.angle_deg.map_or(d.angle, f64::to_radians),
            attack: self.attack_deg.map_or(d.attack, f64::to_radians),
            spin: self.spin.unwrap_or(d.spin),
            tumble: self.tumble.unwrap_or(d.tumble),
            height: self.height.unwrap_or(d.height),
            heading: self.heading_deg.map_or(d.heading, f64::to_radians),
        }
    }
}

/// The launcher's factors, as sweep files name them (angles in degrees).
pub const LAUNCH_FACTORS: [&str; 7] = [
    "launch.speed",
    "launch.angle_deg",
    "launch.attack_deg",
    "launch.spin",
    "launch.tumble",
    "launch.height",
    "launch.heading_deg",
];

/// A launcher throw (the arm FMU's `rock_only` scene): the rock's centre at `height` above
/// the water, moving at `speed` along `heading` and `angle` below the horizontal, its face
/// pitched `attack` (leading edge up), spinning at `spin` about its axis and tumbling at
/// `tumble` (pitching leading edge up, about the horizontal axis across the heading). SI
/// units (m, m/s, rad, rad/s); files write it as a [`LaunchSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Launch {
    pub speed: f64,
    pub angle: f64,
    pub attack: f64,
    pub spin: f64,
    pub tumble: f64,
    pub height: f64,
    pub heading: f64,
}

impl Default for Launch {
    fn default() -> Self {
        Launch {
            speed: 3.0,
            angle: 20f64.to_radians(),
            attack: 20f64.to_radians(),
            spin: 0.0,
            tumble: 0.0,
            height: 0.1,
            heading: 0.0,
        }
    }
}

impl Launch {
    /// Sets the field of a `launch.*` factor (angles in degrees, as the files write them).
    fn set(&mut self, name: &str, x: f64) -> Result<(), String> {
        match name {
            "launch.speed" => self.speed = x,
            "launch.angle_deg" => self.angle = x.to_radians(),
            "launch.attack_deg" => self.attack = x.to_radians(),
            "launch.spin" => self.spin = x,
            "launch.tumble" => self.tumble = x,
            "launch.height" => self.height = x,
            "launch.heading_deg" => self.heading = x.to_radians(),
            "launch.angle" | "launch.attack" | "launch.heading" => {
                return Err(format!(
                    "`{name}`: angles are written in degrees, as `{name}_deg`"
                ));
            }
            _ => {
                return Err(format!(
                    "`{name}`: the launcher's factors are {}",
                    LAUNCH_FACTORS.join(", ")
                ));
            }
        }
        Ok(())
    }

    /// The rock's initial state: position, quaternion (w, x, y, z), velocity, angular
    /// velocity.
    pub fn state(&self) -> ([f64; 3], [f64; 4], [f64; 3], [f64; 3]) {
        let (sh, ch) = self.heading.sin_cos();
        let (sa, ca) = self.angle.sin_cos();
        let v = [self.speed * ca * ch, self.speed * ca * sh, -self.speed * sa];
        // face normal pitched back by the attack angle (leading edge up): Rz(heading) Ry(-attack)
        let half_h = 0.5 * self.heading;
        let half_a = -0.5 * self.attack;
        let (qz, qy) = (
            [half_h.cos(), 0.0, 0.0, half_h.sin()],
            [half_a.cos(), 0.0, half_a.sin(), 0.0],
        );
        let q = quat_mul(qz, qy);
        let n = [
            -self.attack.sin() * ch,
            -self.attack.sin() * sh,
            self.attack.cos(),
        ];
        // leading edge up about the horizontal axis across the heading: -(-sin h, cos h, 0)
        let across = [sh, -ch, 0.0];
        let w = std::array::from_fn(|k| self.spin * n[k] + self.tumble * across[k]);
        ([0.0, 0.0, self.height], q, v, w)
    }

    /// The arm FMU's parameter values of this throw.
    pub fn parameters(&self) -> Vec<(String, Value)> {
        let (p, q, v, w) = self.state();
        let mut out = Vec::new();
        for (name, vals) in [
            ("arm.rock.p0", &p[..]),
            ("arm.rock.quat0", &q[..]),
            ("arm.rock.v0", &v[..]),
            ("arm.rock.w0", &w[..]),
        ] {
            for (i, x) in vals.iter().enumerate() {
                out.push((format!("{name}[{}]", i + 1), Value::Real(*x)));
            }
        }
        out
    }
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// A factor with its levels in the variable's own unit: a range's `unit`, and levels written
/// as quantities (`"15 deg"`) of a Real variable, converted through the FMU's unit
/// definitions (so the table, its plots and the sweep's hash see SI numbers). The launcher's
/// factors carry their unit in their names (`launch.attack_deg`).
fn in_own_unit(sys: &System, name: &str, f: Factor) -> Result<Factor, String> {
    if name.starts_with("launch.") {
        if let Factor::Range { unit: Some(u), .. } = &f {
            return Err(format!(
                "factor `{name}`: the launcher's factors are in the units their names say, not `{u}`"
            ));
        }
        return Ok(f);
    }
    // the variable: `component.variable`, or a shared quantity's first holder
    let Some(var) = sys.holders(name).ok().and_then(|h| h.into_iter().next()) else {
        return Ok(f); // named in the check below
    };
    let md = sys.components[var.component].description();
    let unit = var.unit.as_deref();
    let at = |e: String| format!("factor `{name}`: {e}");
    Ok(match f {
        Factor::Range {
            min,
            max,
            levels,
            unit: Some(u),
        } => Factor::Range {
            min: cosim::system::from_display(md, unit, min, &u).map_err(at)?,
            max: cosim::system::from_display(md, unit, max, &u).map_err(at)?,
            levels,
            unit: None,
        },
        Factor::Levels(l) if var.ty == cosim::system::VarType::Real => Factor::Levels(
            l.into_iter()
                .map(|v| match v {
                    Value::String(s) => cosim::system::quantity(md, unit, &s)
                        .map(Value::Real)
                        .map_err(|e| at(format!("\"{s}\": {e}"))),
                    other => Ok(other),
                })
                .collect::<Result<_, _>>()?,
        ),
        other => other,
    })
}

/// One factor's levels or range.
#[derive(Debug, Clone)]
pub enum Factor {
    Levels(Vec<Value>),
    Range {
        min: f64,
        max: f64,
        levels: Option<usize>,
        /// The unit `min` and `max` are written in (`unit = "deg"`), converted to the
        /// variable's own when the sweep is loaded.
        unit: Option<String>,
    },
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn factor(name: &str, v: &toml::Value) -> Result<Factor, String> {
    match v {
        toml::Value::Array(a) if !a.is_empty() => Ok(Factor::Levels(
            a.iter()
                .map(|x| run::toml_value(name, x))
                .collect::<Result<_, _>>()?,
        )),
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["min", "max", "levels", "unit"].contains(&k.as_str()) {
                    return Err(format!(
                        "factor `{name}`: unknown key `{k}` (expected min, max, levels, unit)"
                    ));
                }
            }
            let get = |k: &str| {
                t.get(k)
                    .and_then(number)
                    .ok_or_else(|| format!("factor `{name}`: `{k}` must be a number"))
            };
            let (min, max) = (get("min")?, get("max")?);
            if !(min.is_finite() && max.is_finite() && min <= max) {
                return Err(format!("factor `{name}`: min {min} > max {max}"));
            }
            let levels = match t.get("levels") {
                Some(toml::Value::Integer(n)) if *n >= 1 => Some(*n as usize),
                Some(other) => {
                    return Err(format!(
                        "factor `{name}`: levels must be a positive integer, not {other}"
                    ));
                }
                None => None,
            };
            let unit = match t.get("unit") {
                Some(toml::Value::String(u)) => Some(u.clone()),
                Some(other) => {
                    return Err(format!(
                        "factor `{name}`: unit must be a string (\"deg\"), not {other}"
                    ));
                }
                None => None,
            };
            Ok(Factor::Range {
                min,
                max,
                levels,
                unit,
            })
        }
        other => Err(format!(
            "factor `{name}`: expected a non-empty list of levels or {{ min, max, levels }}, got {other}"
        )),
    }
}

fn grid_levels(name: &str, f: &Factor) -> Result<Vec<Value>, String> {
    match f {
        Factor::Levels(l) => Ok(l.clone()),
        Factor::Range {
            min, max, levels, ..
        } => {
            let n = levels.ok_or_else(|| {
                format!("factor `{name}`: a grid needs `levels` for a range (or a list)")
            })?;
            Ok((0..n)
                .map(|i| {
                    let s = if n == 1 {
                        0.5
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    Value::Real(min + s * (max - min))
                })
                .collect())
        }
    }
}

/// The points of a design: one value per factor (in `names` order).
pub fn design_points(
    names: &[String],
    factors: &[Factor],
    design: Design,
    samples: usize,
    seed: u64,
) -> Result<Vec<Vec<Value>>, String> {
    match design {
        Design::Grid => {
            let levels: Vec<Vec<Value>> = names
                .iter()
                .zip(factors)
                .map(|(n, f)| grid_levels(n, f))
                .collect::<Result<_, _>>()?;
            let mut points = vec![Vec::new()];
            for l in &levels {
                let mut next = Vec::with_capacity(points.len() * l.len());
                for p in &points {
                    for x in l {
                        let mut q = p.clone();
                        q.push(x.clone());
                        next.push(q);
                    }
                }
                points = next;
            }
            Ok(points)
        }
        Design::Random => {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            Ok((0..samples)
                .map(|_| {
                    factors
                        .iter()
                        .map(|f| match f {
                            Factor::Levels(l) => l[rng.random_range(0..l.len())].clone(),
                            Factor::Range { min, max, .. } => {
                                Value::Real(min + (max - min) * rng.random::<f64>())
                            }
                        })
                        .collect()
                })
                .collect())
        }
    }
}

/// Parses `i/n` (1-based).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard `{s}`: expected i/n with 1 <= i <= n");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if i == 0 || n == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The columns every sweep table has after the index and the factors.
pub const RESULT_COLUMNS: [&str; 14] = [
    "status",
    "end",
    "skips",
    "distance_m",
    "release_planned_mps",
    "release_achieved_mps",
    "release_height_m",
    "throw_slip_m",
    "first_impact_angle_deg",
    "first_attack_angle_deg",
    "contacts",
    "plan_ok",
    "sim_s",
    "wall_s",
];

/// One throw's result row (values as written).
fn result_row(
    summary_end: &End,
    report: Option<&crate::report::Rockskip>,
    plan_ok: Option<bool>,
    sim_s: f64,
    wall_s: f64,
) -> Vec<String> {
    let (status, end) = match summary_end {
        End::StopTime => ("ok", "stop time".to_string()),
        End::Condition(c) => ("ok", c.clone()),
        End::Failed(f) => ("failed", f.clone()),
    };
    let status = if plan_ok == Some(false) && status == "ok" {
        "no-throw"
    } else {
        status
    };
    // numbers as JSON wrote them (a NaN, which JSON has not, as an empty cell)
    let cell = |x: Option<f64>| {
        x.filter(|x| x.is_finite())
            .map_or(String::new(), |x| format!("{x}"))
    };
    let f = |k: fn(&crate::report::Rockskip) -> Option<f64>| cell(report.and_then(k));
    let contacts = report.and_then(|r| r.contacts.as_deref());
    let first = contacts.and_then(<[_]>::first);
    let fc = |k: fn(&crate::report::Contact) -> f64| cell(first.map(k));
    let contacts = contacts.map_or(String::new(), |c| c.len().to_string());
    vec![
        status.to_string(),
        end.replace([',', '\n'], ";"),
        report
            .and_then(|r| r.skips)
            .map_or(String::new(), |s| s.to_string()),
        f(|r| r.distance_m),
        f(|r| r.release_planned_mps),
        f(|r| r.release_achieved_mps),
        f(|r| r.release_height_m),
        f(|r| r.throw_slip_m),
        fc(|c| c.impact_angle_deg),
        fc(|c| c.attack_angle_deg),
        contacts,
        plan_ok.map_or(String::new(), |b| b.to_string()),
        format!("{sim_s}"),
        format!("{wall_s}"),
    ]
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

fn table_values(t: &toml::Table) -> Result<Vec<(String, Value)>, String> {
    t.iter()
        .map(|(k, v)| Ok((k.clone(), run::toml_value(k, v)?)))
        .collect()
}

impl Sweep {
    /// Reads the sweep file and its scenario and lays out the design.
    pub fn load(file: &Path, samples: Option<usize>) -> Result<Sweep, String> {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let spec: SweepSpec =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))?;
        let at = |e: String| format!("{}: {e}", file.display());
        let scenario = file.parent().unwrap_or(Path::new(".")).join(&spec.scenario);
        let mut job = run::job(&scenario, &[])?;
        job.overrides
            .extend(table_values(&spec.parameters).map_err(at)?);
        let names: Vec<String> = spec.factors.keys().cloned().collect();
        if names.is_empty() {
            return Err(at("no factors".into()));
        }
        let factors: Vec<Factor> = spec
            .factors
            .iter()
            .map(|(k, v)| factor(k, v))
            .collect::<Result<_, _>>()
            .map_err(at)?;
        // the system, to check every name once and to put the factors in SI units
        let sys = System::load(&job.spec).map_err(|e| e.to_string())?;
        let factors: Vec<Factor> = names
            .iter()
            .zip(factors)
            .map(|(n, f)| in_own_unit(&sys, n, f))
            .collect::<Result<_, _>>()
            .map_err(at)?;
        let samples = samples.or(spec.samples);
        if spec.design == Design::Random && samples.is_none() {
            return Err(at("a random design needs `samples`".into()));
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
                Launch::default().set(n, 0.0).map_err(at)?;
                continue;
            }
            // `component.variable`, or a shared quantity in every component that has it
            let held = sys.holders(n).map_err(|e| at(format!("factor: {e}")))?;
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
                .map_err(|e| at(format!("branch.when: {e}")))?;
        }
        for n in &sweep.extra_end {
            sys.variable_path(n)
                .map_err(|e| at(format!("end_when: {e}")))?;
        }
        Ok(sweep)
    }

    /// The values of point `k`: the launcher's initial state or the factor values.
    fn point_values(&self, k: usize) -> Result<Vec<(String, Value)>, String> {
        // the sweep's [launch] over the scenario's, over the defaults
        let base = self.job.scenario.as_ref().and_then(|s| s.launch);
        let mut spec = base.unwrap_or_default();
        if let Some(l) = &self.spec.launch {
            spec = spec.merged(l);
        }
        let mut launch = spec.launch();
        let mut uses_launch = self.spec.launch.is_some();
        let mut out = Vec::new();
        for (n, v) in self.names.iter().zip(&self.points[k]) {
            if n.starts_with("launch.") {
                let x = match v {
                    Value::Real(x) => *x,
                    Value::Integer(i) => *i as f64,
                    other => return Err(format!("`{n}` = {other}: not a number")),
                };
                launch.set(n, x)?;
                uses_launch = true;
            } else {
                out.push((n.clone(), v.clone()));
            }
        }
        if uses_launch {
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

fn with_extra_end(sys: &System, settings: &mut Settings, extra: &[String]) -> Result<(), String> {
    for n in extra {
        settings.end_when.push(sys.variable_path(n)?);
    }
    Ok(())
}

impl Worker {
    fn new(sweep: &Sweep) -> Result<Worker, String> {
        let sys = System::load(&sweep.job.spec).map_err(|e| e.to_string())?;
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
    fn initialise(&mut self, job: &Job, extra: &[(String, Value)]) -> Result<(), String> {
        if !self.fresh {
            for c in &self.sys.components {
                c.instance.reset().map_err(|e| format!("{}: {e}", c.name))?;
            }
        }
        self.fresh = false;
        run::initialise(job, &self.sys, &self.settings, &self.init_order, extra)?;
        Ok(())
    }

    fn restore(&self, states: &[Vec<u8>]) -> Result<(), String> {
        for (c, bytes) in self.sys.components.iter().zip(states) {
            let s = c
                .instance
                .deserialize_state(bytes)
                .map_err(|e| format!("{}: {e}", c.name))?;
            c.instance
                .set_state(&s)
                .map_err(|e| format!("{}: {e}", c.name))?;
        }
        Ok(())
    }

    fn result(&self, rec: &master::Record, wall: f64) -> Vec<String> {
        let report = crate::report::rockskip(&self.sys, rec);
        let plan_ok = self
            .sys
            .variable_path("planner.plan.ok")
            .ok()
            .and_then(|v| self.sys.get_f64(&v).ok())
            .map(|x| x > 0.5);
        result_row(
            &rec.end,
            report.as_ref(),
            plan_ok,
            rec.end_time - rec.times.first().copied().unwrap_or(0.0),
            wall,
        )
    }
}

/// The base run up to the branch point: the time and every component's serialised state.
pub struct BranchPoint {
    pub time: f64,
    pub states: Vec<Vec<u8>>,
    pub wall_s: f64,
}

/// The base run: `w` from the start, held at the load-up (`hold`), until the branch
/// condition holds, with `settings` as to what it records.
fn run_to_branch(
    sweep: &Sweep,
    w: &mut Worker,
    mut settings: Settings,
) -> Result<master::Record, String> {
    let b = sweep.spec.branch.as_ref().expect("branch");
    w.initialise(&sweep.job, &sweep.hold)?;
    settings.end_when = vec![w.sys.variable_path(&b.when)?];
    let rec = master::run(&w.sys, &settings, |_| {});
    match &rec.end {
        End::Condition(_) => Ok(rec),
        End::StopTime => Err(format!(
            "the base run reached its stop time {} s without `{}` becoming true",
            settings.stop, b.when
        )),
        End::Failed(f) => Err(format!("the base run failed before the branch point: {f}")),
    }
}

fn branch_point(sweep: &Sweep) -> Result<BranchPoint, String> {
    let mut w = Worker::new(sweep)?;
    let mut settings = w.settings.clone();
    settings.record = Vec::new();
    let rec = run_to_branch(sweep, &mut w, settings)?;
    let mut states = Vec::new();
    for c in &w.sys.components {
        let s = c
            .instance
            .get_state()
            .map_err(|e| format!("{}: {e}", c.name))?;
        states.push(
            c.instance
                .serialize_state(&s)
                .map_err(|e| format!("{}: {e}", c.name))?,
        );
    }
    Ok(BranchPoint {
        time: rec.end_time,
        states,
        wall_s: rec.wall_s,
    })
}

/// A finished sweep (or shard).
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Columns for Table {
    fn names(&self) -> &[String] {
        &self.header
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
) -> Result<Outcome, String> {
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
) -> Result<Outcome, String> {
    let wall = Instant::now();
    let failed = AtomicUsize::new(0);
    let status_column = 1 + sweep.names.len();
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
    let first_error: Mutex<Option<String>> = Mutex::new(None);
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
                    let row = throw(sweep, &mut w, branch.as_ref(), k);
                    let wall_s = t0.elapsed().as_secs_f64();
                    let cells = match row {
                        Ok(rec) => w.result(&rec, wall_s),
                        Err(e) => result_row(&End::Failed(e), None, None, 0.0, wall_s),
                    };
                    let mut line = vec![k.to_string()];
                    line.extend(sweep.points[k].iter().map(value_cell));
                    line.extend(cells);
                    if let Some(j) = journal
                        && let Err(e) = j.append(&line)
                    {
                        first_error
                            .lock()
                            .expect("lock")
                            .get_or_insert(format!("the sweep's journal: {e}"));
                        stop.store(true, Ordering::Relaxed);
                    }
                    let failures = if line.get(status_column).is_some_and(|s| s == "failed") {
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

fn value_cell(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// One throw: from the saved state, or the whole scenario.
fn throw(
    sweep: &Sweep,
    w: &mut Worker,
    branch: Option<&BranchPoint>,
    k: usize,
) -> Result<master::Record, String> {
    match branch {
        Some(b) => {
            w.restore(&b.states)?;
            throw_at(sweep, w, Some(b.time), k)
        }
        None => throw_at(sweep, w, None, k),
    }
}

/// Throw `k` in `w`: from the branch point at `branched` (the FMUs already there), or the
/// whole scenario.
fn throw_at(
    sweep: &Sweep,
    w: &mut Worker,
    branched: Option<f64>,
    k: usize,
) -> Result<master::Record, String> {
    let values = sweep.point_values(k)?;
    let mut settings = w.settings.clone();
    match branched {
        Some(time) => {
            // a shared quantity in every FMU that has it, as at initialisation
            w.sys
                .apply(&fan_out(&w.sys, &values)?)
                .map_err(|e| e.to_string())?;
            w.sys.apply(&sweep.go).map_err(|e| e.to_string())?;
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
pub fn replay_point(sweep: &Sweep, k: usize, dir: &Path) -> Result<PathBuf, String> {
    if k >= sweep.points.len() {
        return Err(format!(
            "--replay {k}: the design has points 0 to {}",
            sweep.points.len().saturating_sub(1)
        ));
    }
    let mut w = Worker::new(sweep)?;
    let sample = crate::replay::sampling(&w.sys)
        .ok_or("--replay: the sweep's system has no stone (arm.rock.p) to show")?;
    w.settings.sample = Some(sample);
    let mut base_track = None;
    let mut rec = if sweep.no_branch.is_none() {
        let settings = w.settings.clone();
        let base =
            run_to_branch(sweep, &mut w, settings).map_err(|e| format!("--replay {k}: {e}"))?;
        base_track = base.sampled;
        throw_at(sweep, &mut w, Some(base.end_time), k)?
    } else {
        throw_at(sweep, &mut w, None, k)?
    };
    if let (Some(base), Some(point)) = (base_track, rec.sampled.take()) {
        // the point's first row is the base run's last (the branch point)
        let mut joined = base;
        let skip = usize::from(joined.times.last() == point.times.first());
        joined.times.extend_from_slice(&point.times[skip..]);
        joined
            .values
            .extend_from_slice(&point.values[skip * point.names.len()..]);
        rec.sampled = Some(joined);
    }
    let settings = w.settings.clone();
    let mut summary = run::outcome_summary(&w.sys, &sweep.job, &settings, &mut rec, 0);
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
    run::write(dir, &out)?.ok_or_else(|| format!("--replay {k}: nothing was recorded"))
}

/// What a sweep's results depend on, hashed: its design (factor names and every point), its
/// scenario and settings (the sweep file, the scenario, the parameter overrides and bindings)
/// and each component's FMU file. A journal started under one fingerprint is resumed only
/// under the same.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fingerprint {
    /// The shard run (`i/n`): a folder's journal belongs to one shard.
    pub shard: String,
    pub design: String,
    pub scenario: String,
    /// (component, hash of its FMU file)
    pub fmus: Vec<(String, String)>,
}

impl Fingerprint {
    pub fn of(sweep: &Sweep, shard: (usize, usize)) -> Result<Fingerprint, String> {
        let hex = |h: u64| format!("{h:016x}");
        let design = fmi2::fnv1a(
            fmi2::FNV_OFFSET,
            format!("{:?}{:?}", sweep.names, sweep.points).as_bytes(),
        );
        let scenario = fmi2::fnv1a(
            fmi2::FNV_OFFSET,
            format!(
                "{:?}{:?}{:?}{:?}{:?}",
                sweep.spec,
                sweep.job.scenario,
                sweep.job.overrides,
                sweep
                    .job
                    .spec
                    .components
                    .iter()
                    .map(|c| &c.parameters)
                    .collect::<Vec<_>>(),
                sweep.job.spec.connections,
            )
            .as_bytes(),
        );
        let fmus = sweep
            .job
            .spec
            .components
            .iter()
            .map(|c| {
                std::fs::read(&c.source)
                    .map(|b| (c.name.clone(), hex(fmi2::fnv1a(fmi2::FNV_OFFSET, &b))))
                    .map_err(|e| format!("{}: {e}", c.source.display()))
            })
            .collect::<Result<_, _>>()?;
        Ok(Fingerprint {
            shard: format!("{}/{}", shard.0, shard.1),
            design: hex(design),
            scenario: hex(scenario),
            fmus,
        })
    }

    /// What differs from `other` (the journal's), in words; None if nothing.
    pub fn difference(&self, journal: &Fingerprint) -> Option<String> {
        let mut what = Vec::new();
        if self.shard != journal.shard {
            what.push(format!("shard ({}, now {})", journal.shard, self.shard));
        }
        if self.design != journal.design {
            what.push("design (its factors, levels or samples)".to_string());
        }
        if self.scenario != journal.scenario {
            what.push("scenario or sweep settings".to_string());
        }
        for (name, h) in &self.fmus {
            match journal.fmus.iter().find(|(n, _)| n == name) {
                Some((_, old)) if old == h => {}
                Some(_) => what.push(format!("FMU for component `{name}`")),
                None => what.push(format!("set of components (`{name}` is new)")),
            }
        }
        for (name, _) in &journal.fmus {
            if !self.fmus.iter().any(|(n, _)| n == name) {
                what.push(format!("set of components (`{name}` is gone)"));
            }
        }
        (!what.is_empty()).then(|| what.join(", "))
    }
}

/// A sweep's journal in its output folder: `sweep.journal.csv`, every finished throw's row
/// appended and flushed as it completes (a crash loses at most the throws in flight), and
/// `sweep.journal.json`, the fingerprint it was started under. Removed once sweep.csv is
/// written.
pub struct Journal {
    writer: Mutex<csv::Writer<std::fs::File>>,
}

pub const JOURNAL_CSV: &str = "sweep.journal.csv";
pub const JOURNAL_JSON: &str = "sweep.journal.json";

impl Journal {
    /// The rows a journal in `dir` already holds, if it was started under `fingerprint`;
    /// an error naming what changed if it was not. Empty when there is no journal.
    pub fn done(dir: &Path, fingerprint: &Fingerprint) -> Result<Vec<Vec<String>>, String> {
        let (csv_path, json_path) = (dir.join(JOURNAL_CSV), dir.join(JOURNAL_JSON));
        if !csv_path.is_file() {
            return Ok(Vec::new());
        }
        let old: Fingerprint = std::fs::read_to_string(&json_path)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
            .map_err(|e| format!("{}: {e}", json_path.display()))?;
        if let Some(what) = fingerprint.difference(&old) {
            return Err(format!(
                "{}: the unfinished sweep in this folder was started with a different {what}; \
                 resume it with what it was started with, or remove {} to start over",
                dir.display(),
                csv_path.display()
            ));
        }
        let mut r = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(&csv_path)
            .map_err(|e| format!("{}: {e}", csv_path.display()))?;
        let width = r.headers().map_err(|e| e.to_string())?.len();
        let mut rows = Vec::new();
        for rec in r.records() {
            // a process killed mid-write leaves at most a partial last line: not a throw
            let Ok(rec) = rec else { break };
            if rec.len() != width {
                break;
            }
            rows.push(rec.iter().map(str::to_string).collect());
        }
        Ok(rows)
    }

    /// Starts (or continues, keeping `done`) the journal in `dir`.
    pub fn open(
        dir: &Path,
        header: &[String],
        fingerprint: &Fingerprint,
        done: &[Vec<String>],
    ) -> Result<Journal, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let json_path = dir.join(JOURNAL_JSON);
        std::fs::write(
            &json_path,
            serde_json::to_string_pretty(fingerprint).expect("serialisable"),
        )
        .map_err(|e| format!("{}: {e}", json_path.display()))?;
        // rewritten from the rows kept, so a partial last line does not stay in the middle
        let csv_path = dir.join(JOURNAL_CSV);
        let mut w = csv::Writer::from_path(&csv_path)
            .map_err(|e| format!("{}: {e}", csv_path.display()))?;
        w.write_record(header).map_err(|e| e.to_string())?;
        for r in done {
            w.write_record(r).map_err(|e| e.to_string())?;
        }
        w.flush()
            .map_err(|e| format!("{}: {e}", csv_path.display()))?;
        Ok(Journal {
            writer: Mutex::new(w),
        })
    }

    fn append(&self, row: &[String]) -> Result<(), String> {
        let mut w = self.writer.lock().expect("lock");
        w.write_record(row).map_err(|e| e.to_string())?;
        w.flush().map_err(|e| e.to_string())
    }

    /// Removes the journal once the sweep's results are written.
    pub fn finish(dir: &Path) {
        let _ = std::fs::remove_file(dir.join(JOURNAL_CSV));
        let _ = std::fs::remove_file(dir.join(JOURNAL_JSON));
    }
}

/// The table's header for a sweep.
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut header = vec!["index".to_string()];
    header.extend(sweep.names.iter().cloned());
    header.extend(RESULT_COLUMNS.iter().map(|s| s.to_string()));
    header
}

/// Writes `sweep.csv`.
pub fn write_table(path: &Path, t: &Table) -> Result<(), String> {
    let mut w = csv::Writer::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    w.write_record(&t.header).map_err(|e| e.to_string())?;
    for r in &t.rows {
        w.write_record(r).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| format!("{}: {e}", path.display()))
}

/// Reads a sweep table.
pub fn read_table(path: &Path) -> Result<Table, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let header: Vec<String> = r
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.first().map(String::as_str) != Some("index") {
        return Err(format!(
            "{}: not a sweep table (no index column)",
            path.display()
        ));
    }
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    Ok(Table { header, rows })
}

/// Joins shard tables: the same columns, no index twice; sorted by index. Missing indices
/// (a shard not run) are reported, not invented.
pub fn merge(tables: &[Table]) -> Result<(Table, Vec<usize>), String> {
    let first = tables.first().ok_or("no tables to merge")?;
    let mut rows: Vec<(usize, Vec<String>)> = Vec::new();
    for (i, t) in tables.iter().enumerate() {
        if t.header != first.header {
            return Err(format!(
                "table {} has other columns than table 1: {:?} vs {:?}",
                i + 1,
                t.header,
                first.header
            ));
        }
        for r in &t.rows {
            let k: usize = r[0]
                .parse()
                .map_err(|_| format!("table {}: bad index `{}`", i + 1, r[0]))?;
            rows.push((k, r.clone()));
        }
    }
    rows.sort_by_key(|r| r.0);
    for w in rows.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(format!(
                "index {} appears twice (overlapping shards)",
                w[0].0
            ));
        }
    }
    let max = rows.last().map_or(0, |r| r.0);
    let present: std::collections::HashSet<usize> = rows.iter().map(|r| r.0).collect();
    let missing = (0..=max).filter(|k| !present.contains(k)).collect();
    Ok((
        Table {
            header: first.header.clone(),
            rows: rows.into_iter().map(|r| r.1).collect(),
        },
        missing,
    ))
}

/// A numeric column of a table (None where empty or not a number).
pub fn column(t: &Table, name: &str) -> Option<Vec<Option<f64>>> {
    let c = t.column(name)?;
    Some(t.rows.iter().map(|r| r[c].parse::<f64>().ok()).collect())
}

/// The best throw: most skips, then the longest distance.
pub fn best(t: &Table) -> Option<usize> {
    let skips = column(t, "skips")?;
    let dist = column(t, "distance_m")?;
    (0..t.rows.len())
        .filter(|&i| skips[i].is_some())
        .max_by(|&a, &b| {
            let ka = (skips[a].unwrap_or(0.0), dist[a].unwrap_or(0.0));
            let kb = (skips[b].unwrap_or(0.0), dist[b].unwrap_or(0.0));
            ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
        })
}

/// Writes the table, its JSON summary and plots into `dir`. `info` gets the best throw and
/// the counts per status added, as written to `sweep.json`.
pub fn write(dir: &Path, t: &Table, info: &mut serde_json::Value) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    write_table(&dir.join("sweep.csv"), t)?;
    if let Some(b) = best(t) {
        let obj: serde_json::Map<String, serde_json::Value> = t
            .header
            .iter()
            .zip(&t.rows[b])
            .map(|(h, v)| (h.clone(), serde_json::json!(v)))
            .collect();
        info["best"] = serde_json::Value::Object(obj);
    }
    let status = t.column("status");
    if let Some(s) = status {
        let count = |x: &str| t.rows.iter().filter(|r| r[s] == x).count();
        info["ok"] = serde_json::json!(count("ok"));
        info["no_throw"] = serde_json::json!(count("no-throw"));
        info["failed"] = serde_json::json!(count("failed"));
    }
    let json = serde_json::to_string_pretty(info).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("sweep.json"), json + "\n")
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    crate::plots::sweep(dir, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fingerprint_names_what_changed() {
        let a = Fingerprint {
            shard: "1/1".into(),
            design: "1".into(),
            scenario: "2".into(),
            fmus: vec![("arm".into(), "3".into()), ("water".into(), "4".into())],
        };
        assert_eq!(a.difference(&a.clone()), None);
        let other_shard = Fingerprint {
            shard: "2/3".into(),
            ..a.clone()
        };
        assert_eq!(
            a.difference(&other_shard).as_deref(),
            Some("shard (2/3, now 1/1)")
        );
        let mut b = a.clone();
        b.fmus[0].1 = "5".into();
        assert_eq!(a.difference(&b).as_deref(), Some("FMU for component `arm`"));
        b.design = "6".into();
        b.fmus.pop();
        assert_eq!(
            a.difference(&b).as_deref(),
            Some(
                "design (its factors, levels or samples), FMU for component `arm`, set of \
                 components (`water` is new)"
            )
        );
    }

    fn factors(t: &str) -> (Vec<String>, Vec<Factor>) {
        let table: toml::Table = toml::from_str(t).unwrap();
        let names = table.keys().cloned().collect();
        let f = table.iter().map(|(k, v)| factor(k, v).unwrap()).collect();
        (names, f)
    }

    #[test]
    fn a_grid_is_every_combination() {
        let (n, f) =
            factors("a = [1.0, 2.0]\nb = { min = 0.0, max = 1.0, levels = 3 }\nc = [\"x\"]");
        let p = design_points(&n, &f, Design::Grid, 0, 0).unwrap();
        assert_eq!(p.len(), 6);
        assert_eq!(
            p[0],
            vec![
                Value::Real(1.0),
                Value::Real(0.0),
                Value::String("x".into())
            ]
        );
        assert_eq!(
            p[5],
            vec![
                Value::Real(2.0),
                Value::Real(1.0),
                Value::String("x".into())
            ]
        );
        assert_eq!(p[1][1], Value::Real(0.5));
        // a range without levels has no grid
        let (n, f) = factors("b = { min = 0.0, max = 1.0 }");
        assert!(design_points(&n, &f, Design::Grid, 0, 0).is_err());
    }

    #[test]
    fn a_random_design_is_reproducible_and_inside_its_ranges() {
        let (n, f) = factors("a = { min = 2.0, max = 3.0 }\nb = [1, 2, 3]");
        let p = design_points(&n, &f, Design::Random, 500, 7).unwrap();
        assert_eq!(p, design_points(&n, &f, Design::Random, 500, 7).unwrap());
        assert_ne!(p, design_points(&n, &f, Design::Random, 500, 8).unwrap());
        let mut seen = [false; 3];
        for q in &p {
            let Value::Real(a) = q[0] else { panic!() };
            assert!((2.0..=3.0).contains(&a));
            let Value::Integer(b) = q[1] else { panic!() };
            seen[(b - 1) as usize] = true;
        }
        assert!(seen.iter().all(|s| *s));
    }

    #[test]
    fn bad_factors_and_shards_are_refused() {
        let t: toml::Table =
            toml::from_str("a = { min = 3.0, max = 1.0 }\nb = []\nc = { lo = 1 }").unwrap();
        for (k, v) in &t {
            assert!(factor(k, v).is_err(), "{k}");
        }
        assert_eq!(parse_shard("2/3").unwrap(), (2, 3));
        for bad in ["0/2", "3/2", "x", "1/0", "1-2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }

    fn table(indices: &[usize]) -> Table {
        Table {
            header: vec!["index".into(), "a".into()],
            rows: indices
                .iter()
                .map(|k| vec![k.to_string(), "1".into()])
                .collect(),
        }
    }

    #[test]
    fn shards_merge_in_index_order_and_report_gaps() {
        let (t, missing) = merge(&[table(&[1, 3]), table(&[0, 2])]).unwrap();
        let idx: Vec<&str> = t.rows.iter().map(|r| r[0].as_str()).collect();
        assert_eq!(idx, ["0", "1", "2", "3"]);
        assert!(missing.is_empty());
        let (_, missing) = merge(&[table(&[0, 3])]).unwrap();
        assert_eq!(missing, [1, 2]);
        assert!(merge(&[table(&[0, 1]), table(&[1])]).is_err());
        let mut other = table(&[5]);
        other.header[1] = "b".into();
        assert!(merge(&[table(&[0]), other]).is_err());
    }

    /// The launch state: speed and angle below the horizontal, the face normal pitched back
    /// by the attack angle (its leading edge up), the spin about the normal.
    #[test]
    fn a_launch_points_where_it_says() {
        let l = Launch {
            speed: 5.0,
            angle: 0.2,
            attack: 0.3,
            spin: 10.0,
            tumble: 0.0,
            height: 0.5,
            heading: 0.4,
        };
        let (p, q, v, w) = l.state();
        assert_eq!(p, [0.0, 0.0, 0.5]);
        let vn = nalgebra::Vector3::from(v);
        assert!((vn.norm() - 5.0).abs() < 1e-12);
        assert!((v[2] / 5.0 + 0.2f64.sin()).abs() < 1e-12);
        assert!((v[1].atan2(v[0]) - 0.4).abs() < 1e-12);
        let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        let n = rot * nalgebra::Vector3::z();
        // tilted back against the heading by the attack angle
        let heading = nalgebra::Vector3::new(0.4f64.cos(), 0.4f64.sin(), 0.0);
        assert!((n.dot(&heading) + 0.3f64.sin()).abs() < 1e-12);
        assert!((n.z - 0.3f64.cos()).abs() < 1e-12);
        assert!((nalgebra::Vector3::from(w) - 10.0 * n).norm() < 1e-12);
        // a tumble pitches the leading edge up: the attack angle grows at the tumble rate
        let tumbling = Launch {
            spin: 0.0,
            tumble: 2.0,
            ..l
        };
        let (_, _, _, w) = tumbling.state();
        let w = nalgebra::Vector3::from(w);
        assert!(w.dot(&n).abs() < 1e-12 && w.z.abs() < 1e-12);
        let dt = 1e-7;
        let later = nalgebra::UnitQuaternion::from_scaled_axis(w * dt) * n;
        let attack = |n: &nalgebra::Vector3<f64>| (-n.dot(&heading)).atan2(n.z);
        let rate = (attack(&later) - attack(&n)) / dt;
        assert!((rate - 2.0).abs() < 1e-6, "{rate}");
    }
}
