//! Accuracy and physics checks of launcher throws (the rock-only system):
//!
//! - [`compare`]: the co-simulation (arm FMU `rock_only` + water FMU through the master)
//!   against the monolithic RK4 reference ([`crate::reference`]) for one throw;
//! - `skipsim accuracy`: a grid of speeds and angles at the launcher scenario's step, and a
//!   convergence study (distance error against the communication step, fixed and adaptive);
//! - `skipsim clanet`: for Clanet, Hersen & Bocquet's disc (Nature 427, 29, 2004: radius
//!   2.5 cm, 2.75 mm aluminium, spin 65 rev/s, impact angle 20 deg), the least speed that
//!   skips at each attack angle, per water model (bisection on the reference integration);
//! - `skipsim spin`: what spin buys the default throw: the default stone released as the
//!   default scenario releases it, tumbling at the planner's limit, spun 0-20 rev/s about
//!   its axis (the reference integration, force at the centre of mass and at the wetted
//!   centroid): the attack angle at the first contact and the skips.

use crate::error::Error;
use std::path::PathBuf;

use clap::Args;
use water::{Disk, ForcePoint, Params, WaterModel};

use crate::experiments::{self, Engine, Shot};
use crate::launch::Launch;
use crate::reference::{self, Throw};
use crate::run::{self, Job};
use cosim::master::{self, AdaptiveStep, End, Stepping};
use cosim::ssp::Value;
use cosim::system::System;

/// Step of the converged reference (s): halving it changes distances by < 1e-5 (test).
pub const REFERENCE_STEP: f64 = 1e-5;

#[derive(Debug, Clone, Args)]
pub struct AccuracyArgs {
    /// The launcher scenario.
    #[arg(long, default_value = "scenarios/launcher.toml")]
    pub scenario: PathBuf,
    #[arg(long, default_value = "results/accuracy")]
    pub out: PathBuf,
}

#[derive(Debug, Clone, Args)]
pub struct SpinArgs {
    #[arg(long, default_value = "results/spin")]
    pub out: PathBuf,
}

#[derive(Debug, Clone, Args)]
pub struct ClanetArgs {
    #[arg(long, default_value = "results/clanet")]
    pub out: PathBuf,
}

/// The water FMU's parameter values of `p`, but for the disc (a quantity of the whole
/// system: [`launcher_values`] sets it), as the water crate writes them
/// ([`water::fmu::parameter_values`], the inverse of what the FMU reads).
pub fn water_values(p: &Params) -> Vec<(String, Value)> {
    water::fmu::parameter_values(p)
        .into_iter()
        .map(|(name, setting)| {
            let value = match setting {
                water::fmu::Setting::Real(x) => Value::Real(x),
                water::fmu::Setting::Item(item) => Value::String(item),
            };
            (format!("water.{name}"), value)
        })
        .collect()
}

/// Every value the launcher system needs for `throw` (rock, launch, water). The stone is a
/// quantity of the whole system, set once as the shared `rock.*` (over the scenario's own,
/// docs/master.md), so that any disc can be thrown.
pub fn launcher_values(throw: &Throw) -> Vec<(String, Value)> {
    let mut v = vec![
        ("arm.scene".to_string(), Value::String("rock_only".into())),
        ("rock.mass".into(), Value::Real(throw.mass)),
        ("rock.radius".into(), Value::Real(throw.water.disk.radius)),
        (
            "rock.thickness".into(),
            Value::Real(throw.water.disk.thickness),
        ),
    ];
    v.extend(throw.launch.parameters());
    v.extend(water_values(&throw.water));
    v
}

/// A co-simulated launcher throw.
#[derive(Debug, Clone)]
pub struct CoSim {
    pub skips: i32,
    pub distance_m: f64,
    /// Accepted communication steps.
    pub steps: usize,
    /// Trial steps spent locating events (every component stepped again after a rollback).
    pub event_trials: usize,
    pub end_s: f64,
}

impl CoSim {
    /// Every round of fmi2DoStep calls: the accepted steps and the event-location trials.
    pub fn rounds(&self) -> usize {
        self.steps + self.event_trials
    }
}

/// Runs `throw` through the launcher system of `job` with `stepping` and no event location.
pub fn cosim(job: &Job, throw: &Throw, stepping: Stepping, stop: f64) -> Result<CoSim, Error> {
    cosim_with(job, throw, stop, |s| {
        s.stepping = stepping;
        s.events = None;
    })
}

/// Runs `throw` with the scenario's step and event location (`[step] events`), the signal
/// control's tolerance replaced by `active_rtol` when given.
pub fn cosim_events(
    job: &Job,
    throw: &Throw,
    stop: f64,
    active_rtol: Option<f64>,
) -> Result<CoSim, Error> {
    let events = job.scenario.as_ref().and_then(|s| s.step.events.as_ref());
    if events.is_none_or(|e| e.is_empty()) {
        return Err(Error::scenario(
            "the launcher scenario has no [step] events",
        ));
    }
    cosim_with(job, throw, stop, |s| {
        if let (Some(ev), Some(rtol)) = (s.events.as_mut(), active_rtol) {
            ev.active_rtol = Some(rtol);
        }
    })
}

/// One stepping mode's record over the grid's throws against the reference.
#[derive(Default)]
struct Tally {
    /// Largest relative distance error, skip counts equal, communication steps (trials
    /// included).
    worst: f64,
    same: usize,
    steps: usize,
}

impl Tally {
    /// Books `c` against the reference `r`; returns its relative distance error.
    fn add(&mut self, c: &CoSim, r: &reference::Outcome) -> f64 {
        let err = (c.distance_m - r.distance_m) / r.distance_m;
        self.worst = self.worst.max(err.abs());
        self.same += usize::from(c.skips == r.skips);
        self.steps += c.rounds();
        err
    }
}

/// Runs `throw` through the launcher system of `job` until `stop` (s), with the scenario's
/// settings as `adjust` leaves them: the system and its record.
pub fn launcher_run(
    job: &Job,
    throw: &Throw,
    stop: f64,
    adjust: impl FnOnce(&mut master::Settings),
) -> Result<(System, master::Record), Error> {
    let sys = System::load(&job.spec)?;
    let (mut settings, init_order) = run::settings(job, &sys, Some(stop), None, &[])?;
    adjust(&mut settings);
    run::initialise(job, &sys, &settings, &init_order, &launcher_values(throw))?;
    let rec = master::run(&sys, &settings, |_| {});
    if let End::Failed(f) = &rec.end {
        return Err(Error::run(f));
    }
    Ok((sys, rec))
}

/// Runs `throw` with the scenario's settings as `adjust` leaves them.
pub fn cosim_with(
    job: &Job,
    throw: &Throw,
    stop: f64,
    adjust: impl FnOnce(&mut master::Settings),
) -> Result<CoSim, Error> {
    let (sys, rec) = launcher_run(job, throw, stop, adjust)?;
    let r = crate::report::rockskip(&sys, &rec)
        .ok_or_else(|| Error::scenario("the record has no rock and water columns"))?;
    Ok(CoSim {
        skips: r.skips.map_or(-1, |s| s as i32),
        distance_m: r.distance_m.unwrap_or(f64::NAN),
        steps: rec.steps,
        event_trials: rec.event_trials,
        end_s: rec.end_time,
    })
}

/// The launch `scenarios/launcher.toml` holds: 4 m/s, 10 deg down, attack 20 deg, spin 60
/// rad/s, from 0.1 m.
pub fn launcher_launch() -> Launch {
    Launch {
        speed: 4.0,
        angle: 10f64.to_radians(),
        attack: 20f64.to_radians(),
        spin: 60.0,
        tumble: 0.0,
        height: 0.1,
        heading: 0.0,
    }
}

/// The default stone of the launcher scenario with the given launch and water model.
pub fn stone(launch: Launch, model: WaterModel) -> Throw {
    Throw {
        launch,
        mass: 0.055,
        water: Params {
            model,
            point: force_point(&model),
            disk: Disk {
                radius: 0.035,
                thickness: 0.006,
            },
            ..Params::default()
        },
    }
}

/// Where `model`'s force acts in these studies: the default model at the wetted centroid (as
/// it is defined), the others at the centre of mass (as their papers apply them).
pub fn force_point(model: &WaterModel) -> ForcePoint {
    match model {
        WaterModel::Rosellini { .. } => ForcePoint::Centroid,
        _ => ForcePoint::Com,
    }
}

/// The four water models with their default coefficients (the seed model first).
pub fn models() -> [(&'static str, WaterModel); 4] {
    [
        (
            "seed",
            WaterModel::Seed {
                c_d: 0.5,
                damping: 0.15,
            },
        ),
        ("nagahiro", WaterModel::Nagahiro { c_d: 1.4 }),
        (
            "bocquet",
            WaterModel::Bocquet {
                c_l: 1.0,
                c_f: 0.02,
            },
        ),
        ("rosellini", water::hydro::ROSELLINI),
    ]
}

/// The fixed step the launcher throws are compared at (the launcher scenario's step before
/// event location): 0.1 ms.
pub const FIXED_STEP: f64 = 1e-4;

/// `skipsim accuracy`: the grid and the convergence study into `args.out`.
pub fn accuracy(args: &AccuracyArgs, progress: impl Fn(&str)) -> Result<Vec<String>, Error> {
    let job = run::job(&args.scenario, &[])?;
    job.without_on("skipsim accuracy")
        .map_err(|e| e.context(args.scenario.display()))?;
    let _folder = crate::output::Folder::claim(&args.out, "skipsim accuracy")?;
    let mut lines = Vec::new();
    // the grid: speeds x angles x water models, at the fixed 0.1 ms step and with the
    // scenario's event location
    let mut csv = String::from(
        "model,speed_mps,angle_deg,attack_deg,ref_skips,fixed_skips,events_skips,ref_distance_m,fixed_distance_m,events_distance_m,fixed_error,events_error,fixed_steps,events_steps\n",
    );
    let (mut fixed, mut events, mut n) = (Tally::default(), Tally::default(), 0);
    for (name, model) in models() {
        for speed in [3.0, 4.0, 5.0, 6.0] {
            for angle in [5.0f64, 10.0, 15.0] {
                progress(&format!("grid: {name} {speed} m/s {angle} deg"));
                let launch = Launch {
                    speed,
                    angle: angle.to_radians(),
                    ..launcher_launch()
                };
                let t = stone(launch, model);
                let r = reference::integrate(&t, REFERENCE_STEP, 10.0).map_err(Error::run)?;
                let f = cosim(&job, &t, Stepping::Fixed { step: FIXED_STEP }, 10.0)?;
                let e = cosim_events(&job, &t, 10.0, None)?;
                let (err_f, err_e) = (fixed.add(&f, &r), events.add(&e, &r));
                n += 1;
                csv.push_str(&format!(
                    "{name},{speed},{angle},20,{},{},{},{},{},{},{},{},{},{}\n",
                    r.skips,
                    f.skips,
                    e.skips,
                    r.distance_m,
                    f.distance_m,
                    e.distance_m,
                    err_f,
                    err_e,
                    f.rounds(),
                    e.rounds()
                ));
            }
        }
    }
    crate::output::write_atomic(&args.out.join("grid.csv"), csv.as_bytes())?;
    lines.push(format!(
        "grid ({} water models x 4 speeds x 3 angles against RK4 at {} ms): fixed {} ms: skip count equal in {} of {n}, largest distance error {:.3} %, {} steps; event location: equal in {} of {n}, largest error {:.3} %, {} steps ({:.1} % of the fixed step's)",
        models().len(),
        REFERENCE_STEP * 1e3,
        FIXED_STEP * 1e3,
        fixed.same,
        100.0 * fixed.worst,
        fixed.steps,
        events.same,
        100.0 * events.worst,
        events.steps,
        100.0 * events.steps as f64 / fixed.steps as f64
    ));
    // convergence: one throw with several skips
    let launch = Launch {
        speed: 6.0,
        ..launcher_launch()
    };
    let t = stone(launch, models()[0].1);
    let r = reference::integrate(&t, REFERENCE_STEP, 10.0).map_err(Error::run)?;
    let mut conv = String::from("mode,setting,steps,mean_step_s,skips,distance_m,distance_error\n");
    let (mut fixed_pts, mut adaptive_pts, mut event_pts) = (Vec::new(), Vec::new(), Vec::new());
    let mut row = |mode: &str, setting: f64, c: &CoSim| {
        let err = ((c.distance_m - r.distance_m) / r.distance_m).abs();
        conv.push_str(&format!(
            "{mode},{setting},{},{},{},{},{err}\n",
            c.rounds(),
            c.end_s / c.steps as f64,
            c.skips,
            c.distance_m
        ));
        (c.rounds() as f64, err.max(1e-9))
    };
    for step in [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5, 2.5e-5] {
        progress(&format!("convergence: fixed {step} s"));
        let c = cosim(&job, &t, Stepping::Fixed { step }, 10.0)?;
        fixed_pts.push(row("fixed", step, &c));
    }
    for rtol in [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4] {
        progress(&format!("convergence: adaptive rtol {rtol}"));
        let stepping = Stepping::Adaptive(AdaptiveStep {
            initial: 1e-3,
            min: 1e-6,
            max: 1e-2,
            rtol,
            atol: 1e-6,
        });
        let c = cosim(&job, &t, stepping, 10.0)?;
        adaptive_pts.push(row("adaptive", rtol, &c));
    }
    for rtol in [1e-1, 3e-2, 1e-2, 3e-3, 1e-3] {
        progress(&format!("convergence: event location, active_rtol {rtol}"));
        let c = cosim_events(&job, &t, 10.0, Some(rtol))?;
        event_pts.push(row("events", rtol, &c));
    }
    crate::output::write_atomic(&args.out.join("convergence.csv"), conv.as_bytes())?;
    lines.push(format!(
        "convergence (seed model, 6 m/s, {} skips, {:.3} m in the reference): fixed steps 4 ms .. 25 us, adaptive rtol 0.1 .. 3e-4 and event location active_rtol 0.1 .. 1e-3 in convergence.csv",
        r.skips, r.distance_m
    ));
    let files = crate::plots::convergence(&args.out, &fixed_pts, &adaptive_pts, &event_pts)
        .map_err(Error::output)?;
    lines.push(format!("{} plots in {}", files.len(), args.out.display()));
    Ok(lines)
}

/// Clanet's disc: radius 2.5 cm, 2.75 mm thick, aluminium (2700 kg/m^3).
pub fn clanet_disc() -> (Disk, f64) {
    let disk = Disk {
        radius: 0.025,
        thickness: 0.00275,
    };
    let mass = 2700.0 * std::f64::consts::PI * disk.radius * disk.radius * disk.thickness;
    (disk, mass)
}

/// The least speed that skips for Clanet's disc at `attack` (rad), impact angle 20 deg,
/// 65 rev/s, released with its lowest point 1 mm above the water (bisection to 1 mm/s in
/// [0.2, 30] m/s on the reference, as `skipsim experiments` does); None if even 30 m/s does
/// not.
pub fn least_speed(model: WaterModel, attack: f64) -> Result<Option<f64>, Error> {
    let shot = Shot {
        alpha: attack,
        ..Shot::clanet(30.0, 20.0, 0.0, 65.0)
    };
    experiments::least_speed(Engine::Reference, &shot, model, (0.2, 30.0), 1e-3)
}

/// `skipsim clanet`: the least skipping speed against the attack angle per water model.
pub fn clanet(args: &ClanetArgs, progress: impl Fn(&str)) -> Result<Vec<String>, Error> {
    let _folder = crate::output::Folder::claim(&args.out, "skipsim clanet")?;
    let attacks: Vec<f64> = (1..=12).map(|k| 5.0 * k as f64).collect();
    let mut csv = String::from("model,attack_deg,least_speed_mps\n");
    let mut lines = Vec::new();
    let mut series = Vec::new();
    for (name, model) in models() {
        let mut pts = Vec::new();
        for &a in &attacks {
            progress(&format!("{name}: attack {a} deg"));
            let v = least_speed(model, a.to_radians())?;
            csv.push_str(&format!(
                "{name},{a},{}\n",
                v.map_or(String::new(), |v| format!("{v:.4}"))
            ));
            if let Some(v) = v {
                pts.push((a, v));
            }
        }
        let best = pts.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1));
        lines.push(match best {
            Some((a, v)) => format!(
                "{name}: least speed {v:.2} m/s at attack {a:.0} deg (Clanet et al.: about 2.5 m/s at about 20 deg)"
            ),
            None => format!("{name}: no skip up to 30 m/s at any attack angle"),
        });
        series.push((name.to_string(), pts));
    }
    crate::output::write_atomic(&args.out.join("clanet.csv"), csv.as_bytes())?;
    let files = crate::plots::clanet(&args.out, &series).map_err(Error::output)?;
    lines.push(format!("{} plots in {}", files.len(), args.out.display()));
    Ok(lines)
}

/// The spin levels of `skipsim spin` (rev/s).
pub const SPIN_LEVELS: [f64; 9] = [0.0, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0];

/// The default throw as a launch (`scenarios/default.toml` with the arm's limits on): its
/// 55 g stone, 35 mm radius, 6 mm thick, released at 4.25 m/s horizontally from 0.55 m with
/// a 15 deg attack angle, tumbling (leading edge up) at the planner's limit
/// `release.max_tumble` = 0.3 rad/s, spinning at `spin_rev` rev/s; the default water model
/// with the force at `point`.
pub fn default_throw(spin_rev: f64, point: ForcePoint) -> Throw {
    let mut t = Throw {
        launch: Launch {
            speed: 4.25,
            angle: 0.0,
            attack: 15f64.to_radians(),
            spin: spin_rev * std::f64::consts::TAU,
            tumble: 0.3,
            height: 0.55,
            heading: 0.0,
        },
        mass: 0.055,
        water: Params {
            model: Params::default().model,
            disk: Disk {
                radius: 0.035,
                thickness: 0.006,
            },
            ..Params::default()
        },
    };
    t.water.point = point;
    t
}

/// One row of `skipsim spin`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpinRow {
    pub spin_rev: f64,
    pub point: &'static str,
    /// The attack angle at the first entry into the water (deg) and its error against the
    /// release's 15 deg.
    pub first_attack_deg: f64,
    pub attack_error_deg: f64,
    /// The largest change of the attack angle in the first contact (deg).
    pub first_swing_deg: f64,
    pub skips: i32,
    pub distance_m: f64,
}

/// The rows of `skipsim spin`, every spin level for both force points.
pub fn spin_rows(progress: impl Fn(&str)) -> Result<Vec<SpinRow>, Error> {
    let mut rows = Vec::new();
    for (point, name) in [(ForcePoint::Com, "com"), (ForcePoint::Centroid, "centroid")] {
        for spin in SPIN_LEVELS {
            progress(&format!("force at {name}: {spin} rev/s"));
            let t = default_throw(spin, point);
            let r = reference::integrate(&t, REFERENCE_STEP, 10.0).map_err(Error::run)?;
            let first = r
                .attack_in
                .first()
                .copied()
                .unwrap_or(f64::NAN)
                .to_degrees();
            rows.push(SpinRow {
                spin_rev: spin,
                point: name,
                first_attack_deg: first,
                attack_error_deg: first - t.launch.attack.to_degrees(),
                first_swing_deg: r
                    .attack_swing
                    .first()
                    .copied()
                    .unwrap_or(f64::NAN)
                    .to_degrees(),
                skips: r.skips,
                distance_m: r.distance_m,
            });
        }
    }
    Ok(rows)
}

/// `skipsim spin`: writes spin.csv and the plots of the attack angle error at the first
/// contact and of the skips against the spin.
pub fn spin(args: &SpinArgs, progress: impl Fn(&str)) -> Result<Vec<String>, Error> {
    let _folder = crate::output::Folder::claim(&args.out, "skipsim spin")?;
    let rows = spin_rows(progress)?;
    let mut csv = String::from(
        "spin_rev_s,force_point,first_attack_deg,attack_error_deg,first_swing_deg,skips,distance_m\n",
    );
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{:.4},{:.4},{:.4},{},{:.4}\n",
            r.spin_rev,
            r.point,
            r.first_attack_deg,
            r.attack_error_deg,
            r.first_swing_deg,
            r.skips,
            r.distance_m
        ));
    }
    crate::output::write_atomic(&args.out.join("spin.csv"), csv.as_bytes())?;
    let files = crate::plots::spin(&args.out, &rows).map_err(Error::output)?;
    let mut lines = Vec::new();
    for point in ["com", "centroid"] {
        let of = |spin: f64| rows.iter().find(|r| r.point == point && r.spin_rev == spin);
        if let (Some(a), Some(b)) = (of(0.0), of(20.0)) {
            lines.push(format!(
                "force at {point}: attack error at the first contact {:+.2} deg without spin, {:+.2} deg at 20 rev/s; skips {} -> {}",
                a.attack_error_deg, b.attack_error_deg, a.skips, b.skips
            ));
        }
    }
    lines.push(format!("{} plots in {}", files.len(), args.out.display()));
    Ok(lines)
}
