//! `skipsim experiments`: the water model against the published stone-skipping experiments.
//!
//! Every fact below is a measurement (or, for Bocquet's counts, a published estimate) with its
//! source and how reliable the number is (docs/water.md lists them with the full references).
//! Each is computed twice with the same water model and coefficients: with the monolithic RK4
//! reference ([`crate::reference`], converged) and with the co-simulation of the launcher
//! system (the arm FMU's `rock_only` scene and the water FMU through the master, the launcher
//! scenario's stepping with event location). Nothing here is fitted: the model is the water
//! FMU's default with its default coefficients.
//!
//! The experiments launched a disc with its lowest point just above the water; here it starts
//! 1 mm above it, so the impact angle is the launch angle to within a few hundredths of a
//! degree.

use crate::error::Error;
use std::path::PathBuf;

use clap::Args;
use cosim::record::Columns;
use water::{Disk, Params, WaterModel};

use crate::accuracy::{self, clanet_disc};
use crate::launch::Launch;
use crate::reference::{self, Throw};
use crate::run::{self, Job};

/// The reference's step (s): at 20 us the least speeds move by less than 1 mm/s when it is
/// halved (test).
pub const STEP: f64 = 2e-5;

#[derive(Debug, Clone, Args)]
pub struct ExperimentsArgs {
    /// The launcher scenario (the co-simulation's system and stepping).
    #[arg(long, default_value = "scenarios/launcher.toml")]
    pub scenario: PathBuf,
    #[arg(long, default_value = "results/experiments")]
    pub out: PathBuf,
    /// Only the reference integration (no co-simulation): a few seconds instead of a minute.
    #[arg(long)]
    pub reference_only: bool,
}

/// A free disc launched as the experiments launched theirs: speed, impact angle `beta` (of
/// the velocity below the horizontal), attack angle `alpha` (the face pitched back, leading
/// edge up), spin about its axis; its lowest point 1 mm above the water.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    pub disk: Disk,
    pub mass: f64,
    pub speed: f64,
    pub beta: f64,
    pub alpha: f64,
    pub spin: f64,
}

impl Shot {
    /// Clanet, Hersen & Bocquet's disc (aluminium, R 2.5 cm, e 2.75 mm) at `speed` (m/s),
    /// impact and attack angles in degrees, spin in rev/s.
    pub fn clanet(speed: f64, beta_deg: f64, alpha_deg: f64, spin_rev: f64) -> Shot {
        let (disk, mass) = clanet_disc();
        Shot {
            disk,
            mass,
            speed,
            beta: beta_deg.to_radians(),
            alpha: alpha_deg.to_radians(),
            spin: spin_rev * std::f64::consts::TAU,
        }
    }

    /// The throw with `model` (its force where [`accuracy::force_point`] puts it).
    pub fn throw(&self, model: WaterModel) -> Throw {
        let height = self.disk.radius * self.alpha.sin()
            + 0.5 * self.disk.thickness * self.alpha.cos()
            + 1e-3;
        Throw {
            launch: Launch {
                speed: self.speed,
                angle: self.beta,
                attack: self.alpha,
                spin: self.spin,
                tumble: 0.0,
                height,
                heading: 0.0,
            },
            mass: self.mass,
            water: Params {
                model,
                point: accuracy::force_point(&model),
                disk: self.disk,
                ..Params::default()
            },
        }
    }
}

/// What a shot did, as either integration reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounce {
    pub skips: i32,
    /// Length of the first contact (s), if the stone left the water again.
    pub first_contact_s: Option<f64>,
    /// The largest change of the attack angle during the first contact (rad).
    pub first_swing: Option<f64>,
}

/// Which integration computes a shot.
#[derive(Clone, Copy)]
pub enum Engine<'a> {
    Reference,
    CoSim(&'a Job),
}

impl Engine<'_> {
    pub fn name(&self) -> &'static str {
        match self {
            Engine::Reference => "reference",
            Engine::CoSim(_) => "co-simulation",
        }
    }
}

/// Flies `shot` with `model` until `stop` (s) or `skips` skips, whichever comes first (the
/// co-simulation runs to `stop` or the sinking).
pub fn fly(
    engine: Engine,
    shot: &Shot,
    model: WaterModel,
    stop: f64,
    skips: i32,
) -> Result<Bounce, Error> {
    let throw = shot.throw(model);
    match engine {
        Engine::Reference => {
            let r = reference::integrate_until(&throw, STEP, stop, skips).map_err(Error::run)?;
            Ok(Bounce {
                skips: r.skips,
                first_contact_s: match (r.contacts.first(), r.exits.first()) {
                    (Some(&(t_in, _)), Some(&t_out)) => Some(t_out - t_in),
                    _ => None,
                },
                first_swing: r.attack_swing.first().copied(),
            })
        }
        Engine::CoSim(job) => cosim(job, &throw, stop),
    }
}

/// What the experiments read from the co-simulation's record.
const RECORDED: [&str; 3] = ["water.contact", "water.attack_angle", "water.skips"];

/// The launcher system's throw, read from its record: skips, the first contact's length and
/// the attack angle's swing in it.
fn cosim(job: &Job, throw: &Throw, stop: f64) -> Result<Bounce, Error> {
    let (_, rec) = accuracy::launcher_run(job, throw, stop, |_| {})?;
    let col = |name: &str| {
        rec.column(name).ok_or_else(|| {
            Error::scenario(format!("the launcher scenario does not record `{name}`"))
        })
    };
    let [c_contact, c_attack, c_skips] = [col(RECORDED[0])?, col(RECORDED[1])?, col(RECORDED[2])?];
    let n = rec.times.len();
    if n == 0 {
        return Err(Error::run("the co-simulation recorded nothing"));
    }
    let (mut entry, mut exit, mut a0, mut swing) = (None, None, 0.0, None::<f64>);
    for i in 0..n {
        let row = rec.row(i);
        let wet = row[c_contact] > 0.5;
        match (entry, exit, wet) {
            (None, _, true) => {
                entry = Some(rec.times[i]);
                a0 = row[c_attack];
                swing = Some(0.0);
            }
            (Some(_), None, true) => {
                swing = swing.map(|s| s.max((row[c_attack] - a0).abs()));
            }
            (Some(_), None, false) => exit = Some(rec.times[i]),
            _ => {}
        }
    }
    Ok(Bounce {
        skips: rec.row(n - 1)[c_skips] as i32,
        first_contact_s: entry.zip(exit).map(|(a, b)| b - a),
        first_swing: swing,
    })
}

/// Stop time of a single-bounce shot (s): the first contact ends (or the stone sinks, after
/// 0.5 s of contact at most) and the stone rises 1 mm well within it.
const BOUNCE_STOP: f64 = 0.8;

/// Whether `shot` skips at least once.
pub fn skips(engine: Engine, shot: &Shot, model: WaterModel) -> Result<bool, Error> {
    Ok(fly(engine, shot, model, BOUNCE_STOP, 1)?.skips >= 1)
}

/// The edge between `lo` and `hi` where `at` changes, by bisection to `tol`: the end of the
/// last bracket at which `at` holds. The caller has found it to hold at `hi` only
/// (`holds_high`) or at `lo` only.
fn edge(
    (mut lo, mut hi): (f64, f64),
    tol: f64,
    holds_high: bool,
    at: impl Fn(f64) -> Result<bool, Error>,
) -> Result<f64, Error> {
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if at(mid)? == holds_high {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(if holds_high { hi } else { lo })
}

/// The least speed (m/s) at which `shot` skips, by bisection to `tol` within [lo, hi]; None
/// if it does not skip at `hi`, `lo` if it skips there.
pub fn least_speed(
    engine: Engine,
    shot: &Shot,
    model: WaterModel,
    (lo, hi): (f64, f64),
    tol: f64,
) -> Result<Option<f64>, Error> {
    let at = |v: f64| skips(engine, &Shot { speed: v, ..*shot }, model);
    if !at(hi)? {
        return Ok(None);
    }
    if at(lo)? {
        return Ok(Some(lo));
    }
    edge((lo, hi), tol, true, at).map(Some)
}

/// The steepest impact angle (deg) at which `shot` still skips, by bisection to 0.1 deg in
/// [lo, hi] degrees; None if it does not skip at `lo`.
pub fn steepest_impact(
    engine: Engine,
    shot: &Shot,
    model: WaterModel,
    (lo, hi): (f64, f64),
) -> Result<Option<f64>, Error> {
    let at = |b: f64| {
        let beta = f64::to_radians(b);
        skips(engine, &Shot { beta, ..*shot }, model)
    };
    if !at(lo)? {
        return Ok(None);
    }
    if at(hi)? {
        return Ok(Some(hi));
    }
    edge((lo, hi), 0.1, false, at).map(Some)
}

/// How well a source backs a number (the tiers of docs/water.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Read in the paper's own text (abstract, caption, first page).
    Paper,
    /// Read off one of the paper's figures, as quoted by others.
    Figure,
    /// A press report of the authors' results.
    Press,
    /// A published model estimate, not a measurement: reported, never a target.
    Model,
}

impl Reliability {
    pub fn name(self) -> &'static str {
        match self {
            Reliability::Paper => "paper text",
            Reliability::Figure => "figure, quoted",
            Reliability::Press => "press report",
            Reliability::Model => "model estimate",
        }
    }
}

/// One row of the table: a published fact and what the model gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub id: &'static str,
    pub fact: &'static str,
    pub source: &'static str,
    pub reliability: Reliability,
    pub conditions: String,
    pub measured: String,
    /// The model's value, one per engine (reference first), as text, and the verdict of
    /// each: Some(true) matched, Some(false) not matched, None reported only.
    pub model: Vec<(String, Option<bool>)>,
}

/// The attack angles of the least-speed curve (deg).
pub const ATTACKS: [f64; 12] = [
    5.0, 10.0, 12.5, 15.0, 17.5, 20.0, 22.5, 25.0, 30.0, 35.0, 40.0, 45.0,
];

/// The least-speed curve of Clanet's disc (65 rev/s, impact 20 deg): (attack deg, least speed
/// m/s or None when even `hi` does not skip).
pub fn least_speed_curve(
    engine: Engine,
    model: WaterModel,
    attacks: &[f64],
    tol: f64,
    progress: &dyn Fn(&str),
) -> Result<Vec<(f64, Option<f64>)>, Error> {
    attacks
        .iter()
        .map(|&a| {
            progress(&format!("{}: least speed at attack {a} deg", engine.name()));
            let shot = Shot::clanet(3.5, 20.0, a, 65.0);
            Ok((a, least_speed(engine, &shot, model, (0.5, 10.0), tol)?))
        })
        .collect()
}

fn fmt_speed(v: Option<f64>) -> String {
    v.map_or("no skip up to 10 m/s".into(), |v| format!("{v:.2} m/s"))
}

fn within(x: f64, lo: f64, hi: f64) -> bool {
    x >= lo && x <= hi
}

/// Bocquet's standard stone (Am. J. Phys. 71, 150, 2003): 0.1 kg, 10 cm across (radius 5 cm),
/// granite (2650 kg/m^3, so 4.8 mm thick), attack and impact 10 deg, spun at 20 rev/s (so
/// that spin, by his estimate N = R Omega^2 / g = 80, is not what limits the count).
pub fn bocquet_stone(speed: f64) -> Shot {
    let (mass, radius) = (0.1, 0.05);
    let thickness = mass / (2650.0 * std::f64::consts::PI * radius * radius);
    Shot {
        disk: Disk { radius, thickness },
        mass,
        speed,
        beta: 10f64.to_radians(),
        alpha: 10f64.to_radians(),
        spin: 20.0 * std::f64::consts::TAU,
    }
}

/// What the model gives for one fact: its row's id ([`facts`]), the value as text and the
/// verdict (Some(true) matched, Some(false) not matched, None reported only).
pub type Cell = (&'static str, String, Option<bool>);

fn keyed(id: &'static str, (value, verdict): (String, Option<bool>)) -> Cell {
    (id, value, verdict)
}

/// Every fact of the table for `engine`, computed with `model`, and the least-speed curve.
pub struct Computed {
    pub cells: Vec<Cell>,
    pub curve: Vec<(f64, Option<f64>)>,
}

/// Computes every fact with `engine`.
pub fn compute(
    engine: Engine,
    model: WaterModel,
    progress: &dyn Fn(&str),
) -> Result<Computed, Error> {
    let tol = match engine {
        Engine::Reference => 2e-3,
        Engine::CoSim(_) => 1e-2,
    };
    let curve =
        least_speed_curve(engine, model, &ATTACKS, tol, progress).map_err(Error::scenario)?;
    let mut cells = Vec::new();
    // 1. least speed at 20 deg
    let at20 = curve.iter().find(|c| c.0 == 20.0).and_then(|c| c.1);
    cells.push(keyed(
        "least_speed_20",
        (
            fmt_speed(at20),
            Some(at20.is_some_and(|v| within(v, 0.9 * 2.5, 1.1 * 2.6))),
        ),
    ));
    // 2. the magic angle
    let best = curve
        .iter()
        .filter_map(|&(a, v)| v.map(|v| (a, v)))
        .min_by(|x, y| x.1.total_cmp(&y.1));
    cells.push(keyed(
        "magic_angle",
        match best {
            Some((a, v)) => (format!("{a} deg ({v:.2} m/s)"), Some(within(a, 15.0, 25.0))),
            None => ("no skip at any attack".into(), Some(false)),
        },
    ));
    // 3. no skip at 45 deg and more, up to the fastest throw of the experiments (5 m/s)
    progress(&format!("{}: attack 45-60 deg", engine.name()));
    let mut steep = Vec::new();
    for a in [45.0, 50.0, 60.0] {
        steep.push((a, skips(engine, &Shot::clanet(5.0, 20.0, a, 65.0), model)?));
    }
    let none = steep.iter().all(|s| !s.1);
    cells.push(keyed(
        "no_skip_steep_attack",
        (
            steep
                .iter()
                .map(|(a, s)| format!("{a} deg: {}", if *s { "skips" } else { "no skip" }))
                .collect::<Vec<_>>()
                .join(", "),
            Some(none),
        ),
    ));
    // 4. the impact-angle window at 3.5 m/s, attack 20 deg
    progress(&format!("{}: impact-angle window", engine.name()));
    let s30 = skips(engine, &Shot::clanet(3.5, 30.0, 20.0, 65.0), model)?;
    let s45 = skips(engine, &Shot::clanet(3.5, 45.0, 20.0, 65.0), model)?;
    let steepest = steepest_impact(
        engine,
        &Shot::clanet(3.5, 20.0, 20.0, 65.0),
        model,
        (20.0, 60.0),
    )?;
    cells.push(keyed(
        "impact_window",
        (
            format!(
                "30 deg: {}; 45 deg: {}; steepest that skips {}",
                if s30 { "skips" } else { "no skip" },
                if s45 { "skips" } else { "no skip" },
                steepest.map_or("none".into(), |b| format!("{b:.1} deg"))
            ),
            Some(s30 && !s45),
        ),
    ));
    // 5. the first contact's length at 3.5 m/s, 20/20 deg
    progress(&format!("{}: contact times", engine.name()));
    let tau = |speed: f64, alpha: f64| -> Result<Option<f64>, Error> {
        Ok(fly(
            engine,
            &Shot::clanet(speed, 20.0, alpha, 65.0),
            model,
            BOUNCE_STOP,
            1,
        )?
        .first_contact_s)
    };
    let t20 = tau(3.5, 20.0)?;
    cells.push(keyed(
        "contact_time",
        (
            t20.map_or("did not leave the water".into(), |t| {
                format!("{:.1} ms", 1e3 * t)
            }),
            Some(t20.is_some_and(|t| within(t, 0.8 * 0.032, 1.2 * 0.032))),
        ),
    ));
    // 6. the contact is shortest near the magic angle
    let mut taus = Vec::new();
    for a in [10.0, 15.0, 20.0, 25.0, 30.0, 35.0] {
        if let Some(t) = tau(3.5, a)? {
            taus.push((a, t));
        }
    }
    let shortest = taus.iter().copied().min_by(|x, y| x.1.total_cmp(&y.1));
    cells.push(keyed(
        "contact_time_shortest",
        (
            format!(
                "{}; shortest at {}",
                taus.iter()
                    .map(|(a, t)| format!("{a}: {:.1}", 1e3 * t))
                    .collect::<Vec<_>>()
                    .join(", ")
                    + " ms",
                shortest.map_or("-".into(), |s| format!("{} deg", s.0))
            ),
            Some(shortest.is_some_and(|s| within(s.0, 15.0, 25.0))),
        ),
    ));
    // 7. tau ~ 1/U: the contact at 5 m/s against 3.5 m/s
    let t5 = tau(5.0, 20.0)?;
    let ratio = t20.zip(t5).map(|(a, b)| b / a);
    cells.push(keyed(
        "contact_time_speed",
        (
            ratio.map_or("-".into(), |r| {
                format!("tau(5)/tau(3.5) = {r:.2} (1/U: 0.70)")
            }),
            Some(ratio.is_some_and(|r| (r / 0.7 - 1.0).abs() <= 0.15)),
        ),
    ));
    // 8. without spin, 35/20 deg: it tumbles and does not skip; 9. at 10 rev/s, 20/20 deg:
    // it still bounces
    progress(&format!("{}: spin", engine.name()));
    let attitude = |alpha: f64, spin_rev: f64| -> Result<(String, Bounce, f64), Error> {
        let shot = Shot::clanet(3.5, 20.0, alpha, spin_rev);
        let b = fly(engine, &shot, model, BOUNCE_STOP, 1)?;
        let swing = b.first_swing.unwrap_or(0.0).to_degrees();
        let text = format!(
            "{}; the attack angle swings {swing:.1} deg in the contact",
            if b.skips > 0 { "skips" } else { "no skip" }
        );
        Ok((text, b, swing))
    };
    let (text, still, swing) = attitude(35.0, 0.0)?;
    cells.push(keyed(
        "no_spin_tumbles",
        (text, Some(still.skips == 0 && swing > 10.0)),
    ));
    let (text, slow, _) = attitude(20.0, 10.0)?;
    cells.push(keyed("low_spin_bounces", (text, Some(slow.skips > 0))));
    // 10. Bocquet's standard stone: many skips (his estimate, not a measurement)
    progress(&format!("{}: Bocquet's stone", engine.name()));
    let mut counts = Vec::new();
    for v in [5.0, 8.0, 12.0] {
        counts.push(fly(engine, &bocquet_stone(v), model, 30.0, i32::MAX)?.skips);
    }
    cells.push(keyed(
        "bocquet_counts",
        (
            format!("{}, {} and {} skips", counts[0], counts[1], counts[2]),
            None,
        ),
    ));
    Ok(Computed { cells, curve })
}

/// The facts: everything but the model's cells.
pub fn facts() -> Vec<Row> {
    let row = |id, fact, source, reliability, conditions: &str, measured: &str| Row {
        id,
        fact,
        source,
        reliability,
        conditions: conditions.into(),
        measured: measured.into(),
        model: Vec::new(),
    };
    use Reliability::*;
    const DISC: &str = "Clanet's disc (Al, R 2.5 cm, e 2.75 mm, 14.6 g)";
    vec![
        row(
            "least_speed_20",
            "least skipping speed at the magic angle",
            "Clanet, Hersen & Bocquet, Nature 427, 29 (2004); Rosellini et al., JFM 543, 137 (2005) Fig. 6b",
            Figure,
            &format!("{DISC}, 65 rev/s, impact 20 deg, attack 20 deg"),
            "2.5-2.6 m/s (target within 10 %: 2.25-2.86)",
        ),
        row(
            "magic_angle",
            "attack angle of the lowest least speed",
            "Clanet et al. 2004 (text: 20 deg gives the lowest speed for a rebound)",
            Paper,
            &format!("{DISC}, 65 rev/s, impact 20 deg"),
            "about 20 deg (target 15-25 deg)",
        ),
        row(
            "no_skip_steep_attack",
            "no skip at steep attack",
            "Clanet et al. 2004, as reported (LA Times, 3 Jan 2004); Rosellini et al. 2005",
            Press,
            &format!("{DISC}, 65 rev/s, impact 20 deg, 5 m/s (the fastest launched)"),
            "no bounce above about 45 deg",
        ),
        row(
            "impact_window",
            "impact angles that skip",
            "Clanet et al. 2004 ({alpha, beta} domain at 3.5 m/s); Rosellini et al. 2005 Fig. 6c",
            Figure,
            &format!("{DISC}, 65 rev/s, 3.5 m/s, attack 20 deg"),
            "skips at 30 deg; none steeper than about 45 deg",
        ),
        row(
            "contact_time",
            "length of the first contact",
            "Rosellini et al. 2005 (their model: about 36 ms)",
            Figure,
            &format!("{DISC}, 65 rev/s, 3.5 m/s, impact and attack 20 deg"),
            "about 32 ms (target within 20 %: 25.6-38.4 ms)",
        ),
        row(
            "contact_time_shortest",
            "the contact is shortest near the magic angle",
            "Clanet et al. 2004, as reported (LA Times, 3 Jan 2004)",
            Press,
            &format!("{DISC}, 65 rev/s, 3.5 m/s, impact 20 deg"),
            "minimum near 20 deg",
        ),
        row(
            "contact_time_speed",
            "contact time against speed",
            "Rosellini et al. 2005 (tau ~ 1/U), as quoted",
            Figure,
            &format!("{DISC}, 65 rev/s, impact and attack 20 deg, 3.5 and 5 m/s"),
            "tau ~ 1/U (ratio 0.70; target within 15 %)",
        ),
        row(
            "no_spin_tumbles",
            "without spin the disc tumbles and dives",
            "Rosellini et al. 2005 Fig. 5",
            Figure,
            &format!("{DISC}, no spin, 3.5 m/s, impact 20 deg, attack 35 deg"),
            "tumbles (attitude not held: swing > 10 deg) and does not skip",
        ),
        row(
            "low_spin_bounces",
            "a little spin is enough for one bounce",
            "Rosellini et al. 2005 Fig. 7",
            Figure,
            &format!("{DISC}, 10 rev/s, 3.5 m/s, impact and attack 20 deg"),
            "the tilt dips and recovers; it bounces",
        ),
        row(
            "bocquet_counts",
            "number of skips of a hand-sized stone",
            "Bocquet, Am. J. Phys. 71, 150 (2003): N = V^2 / (2 g mu eps), his estimate",
            Model,
            "0.1 kg, 10 cm across (4.8 mm granite), attack and impact 10 deg, 20 rev/s; 5, 8, 12 m/s",
            "6, 17 and 38 (an estimate, not a target)",
        ),
    ]
}

/// The table with the model's cells of each engine filled in.
/// The table with the model's cells of each engine filled in, matched by the facts' ids; an
/// error if a fact has no cell or a cell no fact.
pub fn table(computed: &[&Computed]) -> Result<Vec<Row>, Error> {
    let mut rows = facts();
    for c in computed {
        if let Some(stray) = c
            .cells
            .iter()
            .find(|cell| !rows.iter().any(|r| r.id == cell.0))
        {
            return Err(Error::scenario(format!(
                "a computed cell `{}` has no fact",
                stray.0
            )));
        }
    }
    for r in &mut rows {
        for c in computed {
            let (_, value, verdict) =
                c.cells.iter().find(|cell| cell.0 == r.id).ok_or_else(|| {
                    Error::scenario(format!("the fact `{}` was not computed", r.id))
                })?;
            r.model.push((value.clone(), *verdict));
        }
    }
    Ok(rows)
}

fn verdict(v: Option<bool>) -> &'static str {
    match v {
        Some(true) => "matched",
        Some(false) => "NOT matched",
        None => "reported",
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `skipsim experiments`: table.csv, table.json, least_speed.csv and the plot in `args.out`.
pub fn experiments(args: &ExperimentsArgs, progress: impl Fn(&str)) -> Result<Vec<String>, Error> {
    let model = Params::default().model;
    // every input checked before any work: the scenario loads, the folder can be made
    let job = if args.reference_only {
        None
    } else {
        let job = run::job(&args.scenario, &[]).map_err(|e| e.context("--scenario"))?;
        job.without_on("skipsim experiments")
            .map_err(|e| e.context("--scenario"))?;
        let names: Vec<&str> = job
            .spec
            .components
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        if names.len() != 2 || !names.contains(&"arm") || !names.contains(&"water") {
            return Err(Error::scenario(format!(
                "--scenario {}: a launcher system is needed (the components `arm` and `water`, as scenarios/launcher.toml); this one has {}",
                args.scenario.display(),
                names.join(", ")
            )));
        }
        let recorded = job.scenario.as_ref().and_then(|s| s.outputs.as_ref());
        if let Some(missing) = RECORDED
            .iter()
            .find(|n| recorded.is_some_and(|r| !r.iter().any(|o| o == *n)))
        {
            return Err(Error::scenario(format!(
                "--scenario {}: its outputs do not record `{missing}`, which the experiments read (they need {})",
                args.scenario.display(),
                RECORDED.join(", ")
            )));
        }
        Some(job)
    };
    if args.out.exists() && !args.out.is_dir() {
        return Err(Error::scenario(format!(
            "--out {}: a file, not a folder (give a folder to write the tables and the plot into)",
            args.out.display()
        )));
    }
    let _folder = crate::output::Folder::claim(&args.out, "skipsim experiments")?;
    let reference = compute(Engine::Reference, model, &progress)?;
    let cosim = match &job {
        Some(job) => Some(compute(Engine::CoSim(job), model, &progress)?),
        None => None,
    };
    let mut engines = vec![("reference", &reference)];
    if let Some(c) = &cosim {
        engines.push(("cosim", c));
    }
    let rows = table(&engines.iter().map(|e| e.1).collect::<Vec<_>>())?;
    // the table
    let mut csv = String::from("id,fact,source,reliability,conditions,measured");
    for (name, _) in &engines {
        csv.push_str(&format!(",{name},{name}_verdict"));
    }
    csv.push('\n');
    let mut json = Vec::new();
    for r in &rows {
        let mut fields = vec![
            r.id.to_string(),
            r.fact.to_string(),
            r.source.to_string(),
            r.reliability.name().to_string(),
            r.conditions.clone(),
            r.measured.clone(),
        ];
        let mut cells = serde_json::Map::new();
        for ((name, _), (value, v)) in engines.iter().zip(&r.model) {
            fields.push(value.clone());
            fields.push(verdict(*v).to_string());
            cells.insert(
                name.to_string(),
                serde_json::json!({"value": value, "verdict": verdict(*v)}),
            );
        }
        csv.push_str(
            &fields
                .iter()
                .map(|f| csv_field(f))
                .collect::<Vec<_>>()
                .join(","),
        );
        csv.push('\n');
        json.push(serde_json::json!({
            "id": r.id, "fact": r.fact, "source": r.source,
            "reliability": r.reliability.name(), "conditions": r.conditions,
            "measured": r.measured, "model": cells,
        }));
    }
    let mut curve = String::from("engine,attack_deg,least_speed_mps\n");
    for (name, c) in &engines {
        for (a, v) in &c.curve {
            curve.push_str(&format!(
                "{name},{a},{}\n",
                v.map_or(String::new(), |v| format!("{v:.4}"))
            ));
        }
    }
    let summary = serde_json::json!({
        "model": format!("{model:?}"),
        "facts": json,
    });
    crate::output::write_atomic(&args.out.join("table.csv"), csv.as_bytes())?;
    crate::output::write_atomic(
        &args.out.join("table.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    crate::output::write_atomic(&args.out.join("least_speed.csv"), curve.as_bytes())?;
    let series: Vec<(String, Vec<(f64, f64)>)> = engines
        .iter()
        .map(|(name, c)| {
            (
                format!("default model, {name}"),
                c.curve
                    .iter()
                    .filter_map(|&(a, v)| v.map(|v| (a, v)))
                    .collect(),
            )
        })
        .collect();
    let files = crate::plots::experiments(&args.out, &series).map_err(Error::output)?;
    let mut lines = Vec::new();
    for r in &rows {
        let cells: Vec<String> = engines
            .iter()
            .zip(&r.model)
            .map(|((name, _), (value, v))| format!("{name}: {value} [{}]", verdict(*v)))
            .collect();
        lines.push(format!(
            "{}: measured {}; {}",
            r.fact,
            r.measured,
            cells.join("; ")
        ));
    }
    lines.push(format!(
        "table.csv, table.json, least_speed.csv and {} plots in {}",
        files.len(),
        args.out.display()
    ));
    Ok(lines)
}
