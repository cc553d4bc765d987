//! `skipsim`: the command-line program of skipsim.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use skipsim::{Error, Kind};

#[derive(Parser)]
#[command(
    name = "skipsim",
    version,
    about = "Co-simulation of a robot arm skipping stones (FMI 2.0 and 3.0)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Show what an FMU contains: capabilities, default experiment, variables with units.
    Info {
        /// An .fmu file or an extracted FMU folder.
        fmu: PathBuf,
    },
    /// Load an FMU (or every FMU of an SSP system, validating its connections), instantiate,
    /// initialise and step once.
    Check {
        /// An .fmu file, an extracted FMU folder, or an .ssp/.ssd system.
        fmu: PathBuf,
    },
    /// Plan a throw without simulating; prints one JSON object.
    Plan(skipsim::plan::PlanArgs),
    /// Run an FMU, an SSP system or a scenario; writes DIR/results.csv and DIR/summary.json.
    Run(skipsim::run::RunArgs),
    /// Run many throws of a scenario over a design (grid or random) in parallel, branching
    /// from a saved state at the load-up where the factors allow; writes sweep.csv, sweep.json
    /// and plots.
    Sweep(skipsim::sweep::SweepArgs),
    /// Join the sweep.csv tables of shards into one table with its plots.
    Merge(skipsim::sweep::MergeArgs),
    /// Search the co-simulation for the throw that scores best (most skips, longest distance
    /// or least effort), each candidate scored over perturbed throws near it: Bayesian
    /// optimisation (or CMA-ES, or random search) within a budget of throws, branched from the
    /// load-up state, resumable;
    /// writes evaluations.csv, candidates.csv, optimize.json, best.toml and the convergence plot.
    Optimize(skipsim::optimize::OptimizeArgs),
    /// (Re)build a run's 3-D replay, DIR/replay.html, from its DIR/replay.csv and
    /// DIR/summary.json (`skipsim run` writes all three).
    Replay {
        /// A results folder of `skipsim run`.
        dir: PathBuf,
    },
    /// Launcher throws: the co-simulation against the monolithic RK4 reference over a grid
    /// of speeds and angles, and the convergence with the communication step (fixed and
    /// adaptive); writes CSV and plots.
    Accuracy(skipsim::accuracy::AccuracyArgs),
    /// Clanet et al.'s disc: the least speed that skips against the attack angle, per water
    /// model; writes CSV and a plot.
    Clanet(skipsim::accuracy::ClanetArgs),
    /// The default water model against every published skipping experiment (Clanet et al.
    /// 2004, Rosellini et al. 2005, Bocquet 2003): each fact computed with the monolithic
    /// reference and the co-simulation; writes table.csv, table.json and the least-speed plot.
    Experiments(skipsim::experiments::ExperimentsArgs),
    /// What spin buys the default throw: its stone released as the default scenario
    /// releases it, tumbling at the planner's limit, spun 0-20 rev/s (the reference
    /// integration); writes CSV and plots.
    Spin(skipsim::accuracy::SpinArgs),
}

fn main() -> ExitCode {
    // a panic is a bug: say so, where, and how to report it (no input should get one)
    std::panic::set_hook(Box::new(|info| {
        let at = info
            .location()
            .map_or(String::new(), |l| format!(" at {}:{}", l.file(), l.line()));
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        eprintln!(
            "skipsim: internal error (a bug, not your input's fault){at}: {what}\n  please report \
             it with the command line and the files it read at {}/issues",
            env!("CARGO_PKG_REPOSITORY")
        );
    }));
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { fmu } => fmi2::import::Fmu::open(&fmu)
            .map(|f| {
                print!("{}", cosim::describe(&f.description));
                // an FMI 3.0 FMU's variables the scalarised view leaves out
                let left_out = f.layout.as_ref().map(|l| l.left_out.as_slice());
                if let Some(l) = left_out.filter(|l| !l.is_empty()) {
                    println!("  left out ({}): {}", l.len(), l.join("; "));
                }
            })
            .map_err(Error::from),
        Command::Check { fmu } => {
            let system = fmu
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("ssp") || e.eq_ignore_ascii_case("ssd"));
            if system {
                return match skipsim::check_system(&fmu, 1e-3) {
                    Ok(r) => {
                        println!("{r}");
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!("skipsim: {e}");
                        ExitCode::FAILURE
                    }
                };
            }
            cosim::check(&fmu)
                .map(|r| println!("{r}"))
                .map_err(Error::from)
        }
        Command::Run(args) => return run(&args),
        Command::Sweep(args) => return report(sweep(&args)),
        Command::Merge(args) => return report(merge(&args)),
        Command::Optimize(args) => return optimize(&args),
        Command::Replay { dir } => {
            let built = if !dir.is_dir() {
                Err(Error::scenario(format!(
                    "{}: not a folder (expected the results folder of a `skipsim run`)",
                    dir.display()
                )))
            } else if !dir.join(skipsim::output::SUMMARY).is_file() {
                Err(Error::scenario(format!(
                    "{}: no summary.json: not the folder of a finished `skipsim run`",
                    dir.display()
                )))
            } else {
                skipsim::output::Folder::claim(&dir, "skipsim replay")
                    .and_then(|_folder| skipsim::replay::build(&dir))
            };
            return report(built.map(|p| println!("{}", p.display())));
        }
        Command::Accuracy(args) => {
            return report(study(|p| skipsim::accuracy::accuracy(&args, p)));
        }
        Command::Clanet(args) => {
            return report(study(|p| skipsim::accuracy::clanet(&args, p)));
        }
        Command::Experiments(args) => {
            return report(study(|p| skipsim::experiments::experiments(&args, p)));
        }
        Command::Spin(args) => {
            return report(study(|p| skipsim::accuracy::spin(&args, p)));
        }
        Command::Plan(args) => {
            return match skipsim::plan::run(&args) {
                Ok(json) => {
                    println!("{json}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("skipsim: {e}");
                    ExitCode::FAILURE
                }
            };
        }
    };
    report(result)
}

fn run(args: &skipsim::run::RunArgs) -> ExitCode {
    use skipsim::run;
    let prepared = match run::request::prepare(&run::request::Request::of_args(args)) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("skipsim: {e}");
            return ExitCode::FAILURE;
        }
    };
    let show = !(args.quiet || args.json);
    let bar = indicatif::ProgressBar::hidden();
    if show && let Some(stop) = prepared.stop_hint() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        bar.set_length((stop * 1000.0).ceil() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {msg} [{bar:40}] {percent}% {elapsed} (ETA {eta})",
            )
            .expect("template")
            .progress_chars("=> "),
        );
        bar.set_message(prepared.job.spec.name.clone());
    }
    // Ctrl-C or a termination signal: the run stops at the next step and writes what it has
    // (a second one ends the process at once)
    static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, std::sync::atomic::Ordering::Relaxed) {
            std::process::exit(130);
        }
    });
    let mut last_ms = 0;
    let done = prepared.perform(|t| {
        let ms = (t * 1000.0) as u64;
        if ms > last_ms + 9 {
            last_ms = ms;
            bar.set_position(ms);
        }
        if STOP.load(std::sync::atomic::Ordering::Relaxed) {
            std::ops::ControlFlow::Break(())
        } else {
            std::ops::ControlFlow::Continue(())
        }
    });
    bar.finish_and_clear();
    let done = match done {
        Ok(d) => d,
        Err(e) => {
            eprintln!("skipsim: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Some(why) = &done.plots_skipped {
        eprintln!("skipsim: plots skipped: {why}");
    } else if !done.plots.is_empty() && show {
        eprintln!(
            "skipsim: {} plots written to {}",
            done.plots.len(),
            args.out.display()
        );
    }
    let s = &done.outcome.summary;
    let failed = s.status == skipsim::run::Status::Failed;
    if args.json {
        println!("{}", serde_json::to_string_pretty(s).unwrap_or_default());
    } else if !args.quiet || failed {
        let line = format!(
            "skipsim: {}: {} at t = {:?} s after {} steps ({} rejected), wall {:.3} s (real-time factor {:.1}); results in {}",
            s.system,
            s.end,
            s.end_s,
            s.steps,
            s.rejected_steps,
            s.wall_s,
            s.real_time_factor.unwrap_or(0.0),
            args.out.display()
        );
        if failed {
            eprintln!("{line}")
        } else {
            println!("{line}")
        }
        if !args.quiet
            && let Some(r) = &s.rockskip
        {
            for l in r.lines() {
                println!("  {l}");
            }
        }
        if !args.quiet
            && let Some(p) = &done.replay
        {
            println!(
                "  3-D replay: {} (opens in a browser from disk)",
                p.display()
            );
        }
        if args.timing
            && let Some(t) = &s.timing
        {
            for l in t.lines() {
                println!("  {l}");
            }
        }
    }
    if s.status == skipsim::run::Status::Interrupted {
        eprintln!(
            "skipsim: interrupted at t = {:?} s; the results up to then are in {} (summary.json says `interrupted`)",
            s.end_s,
            args.out.display()
        );
        return ExitCode::from(130);
    }
    if failed {
        // a step no FMU takes (`--step 20` where the arm and planner take at most 10 s): say
        // which option chose it
        if s.steps == 0
            && let Some(h) = args.step
        {
            eprintln!(
                "skipsim: --step {}: refused at the first step (above); choose a smaller step",
                fmi2::model::number(h)
            );
        }
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn sweep(args: &skipsim::sweep::SweepArgs) -> Result<(), Error> {
    static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    // Ctrl-C: no new throws; what finished is in the journal (a second Ctrl-C kills)
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, std::sync::atomic::Ordering::Relaxed) {
            std::process::exit(130);
        }
    });
    let bar = indicatif::ProgressBar::hidden();
    let started = std::time::Instant::now();
    let last_line = std::sync::Mutex::new(None::<std::time::Instant>);
    let say = |l: &str| {
        if !args.quiet {
            eprintln!("skipsim: {l}");
        }
    };
    let progress = |p: skipsim::sweep::CommandProgress| {
        if !(args.quiet || args.progress_json) && bar.is_hidden() {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            bar.set_length(p.total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} throws [{bar:40}] {pos}/{len}, {msg} {elapsed} ({per_sec}, {eta} left)",
                )
                .expect("template")
                .progress_chars("=> "),
            );
        }
        bar.set_position(p.done as u64);
        bar.set_message(format!("{} failed,", p.failed));
        if args.progress_json {
            let mut last = last_line.lock().expect("lock");
            let due = last.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0) || p.done == p.total;
            if due {
                *last = Some(std::time::Instant::now());
                let elapsed = started.elapsed().as_secs_f64();
                let rate = p.done as f64 / elapsed.max(1e-9);
                let line = serde_json::json!({
                    "done": p.done,
                    "failed": p.failed,
                    "total": p.total,
                    "throws_per_s": rate,
                    "eta_s": (p.total - p.done.min(p.total)) as f64 / rate.max(1e-9),
                    "elapsed_s": elapsed,
                });
                eprintln!("{line}");
            }
        }
    };
    let done = skipsim::sweep::command(args, &STOP, progress, say);
    bar.finish_and_clear();
    for l in done?.lines {
        println!("{l}");
    }
    Ok(())
}

fn merge(args: &skipsim::sweep::MergeArgs) -> Result<(), Error> {
    use skipsim::sweep;
    let tables = args
        .tables
        .iter()
        .map(|p| sweep::read_table(p))
        .collect::<Result<Vec<_>, _>>()?;
    let origin = sweep::Origin::agree(&args.tables)?;
    let _folder = skipsim::output::Folder::claim(&args.out, "skipsim merge")?;
    let (table, missing) = sweep::merge(&tables)?;
    let made = sweep::Made::Merge(sweep::Merged {
        merged: args
            .tables
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        throws: table.rows.len(),
        missing_indices: missing.clone(),
        origin,
    });
    let files = sweep::write(
        &args.out,
        &table,
        &sweep::Summary::of(&table, made),
        args.format,
    )?;
    println!(
        "skipsim: merged {} tables: {} throws{}; results in {} ({} plots)",
        tables.len(),
        table.rows.len(),
        if missing.is_empty() {
            String::new()
        } else {
            format!(", {} indices missing (shards not run?)", missing.len())
        },
        args.out.display(),
        files.len()
    );
    Ok(())
}

fn optimize(args: &skipsim::optimize::OptimizeArgs) -> ExitCode {
    static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    // Ctrl-C: no new candidates; what was thrown is in the journal (a second Ctrl-C kills)
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, std::sync::atomic::Ordering::Relaxed) {
            std::process::exit(130);
        }
    });
    match skipsim::optimize::optimize(args, &STOP) {
        Ok(out) => {
            for l in &out.lines {
                println!("skipsim: {l}");
            }
            if out.interrupted {
                eprintln!(
                    "skipsim: interrupted: what was found so far is written, and every throw is \
                     kept in {}; run the same command again to resume",
                    args.out.join("optimize.journal.csv").display()
                );
                return ExitCode::from(130);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("skipsim: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Prints an error; the exit code says its kind to a script: 130 for an interruption (as a
/// shell reports SIGINT), 1 for everything else.
fn report(r: Result<(), Error>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skipsim: {e}");
            if e.kind == Kind::Interrupted {
                ExitCode::from(130)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Runs a study with a spinner showing what it does, and prints its result lines.
fn study(f: impl FnOnce(&dyn Fn(&str)) -> Result<Vec<String>, Error>) -> Result<(), Error> {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let lines = f(&|m: &str| bar.set_message(m.to_string()));
    bar.finish_and_clear();
    for l in lines? {
        println!("{l}");
    }
    Ok(())
}
