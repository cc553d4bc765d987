//! `skipsim`: the command-line program of skipsim.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "skipsim",
    version,
    about = "Co-simulation of a robot arm skipping stones (FMI 2.0)"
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
    Plan(orchestrator::plan::PlanArgs),
    /// Run an FMU, an SSP system or a scenario; writes DIR/results.csv and DIR/summary.json.
    Run(orchestrator::run::RunArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { fmu } => fmi2::import::Fmu::open(&fmu)
            .map(|f| print!("{}", orchestrator::describe(&f.description))),
        Command::Check { fmu } => {
            let system = fmu
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("ssp") || e.eq_ignore_ascii_case("ssd"));
            if system {
                return match orchestrator::check_system(&fmu, 1e-3) {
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
            orchestrator::check(&fmu).map(|r| println!("{r}"))
        }
        Command::Run(args) => return run(&args),
        Command::Plan(args) => {
            return match orchestrator::plan::run(&args) {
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
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skipsim: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &orchestrator::run::RunArgs) -> ExitCode {
    use orchestrator::run;
    let file = args.file.clone().unwrap_or_else(run::default_scenario);
    let job = match run::job(&file, &args.set) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("skipsim: {e}");
            return ExitCode::FAILURE;
        }
    };
    let show = !(args.quiet || args.json);
    let bar = indicatif::ProgressBar::hidden();
    let stop_hint = args
        .stop_time
        .or(job.scenario.as_ref().and_then(|s| s.stop_time))
        .or(job.spec.stop_time);
    if show && let Some(stop) = stop_hint {
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        bar.set_length((stop * 1000.0).ceil() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {msg} [{bar:40}] {percent}% {elapsed} (ETA {eta})",
            )
            .expect("template")
            .progress_chars("=> "),
        );
        bar.set_message(job.spec.name.clone());
    }
    let mut last = 0u64;
    let result = run::execute(&job, args.stop_time, args.step, &args.outputs, |t| {
        let ms = (t * 1000.0) as u64;
        if ms > last + 9 {
            last = ms;
            bar.set_position(ms);
        }
    });
    bar.finish_and_clear();
    let (_sys, outcome) = match result {
        Ok(x) => x,
        Err(e) => {
            eprintln!("skipsim: {}: {e}", file.display());
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = run::write(&args.out, &outcome) {
        eprintln!("skipsim: {e}");
        return ExitCode::FAILURE;
    }
    match run::plots(&args.out, &outcome) {
        Ok(files) if !files.is_empty() && show => {
            eprintln!(
                "skipsim: {} plots written to {}",
                files.len(),
                args.out.display()
            )
        }
        Ok(_) => {}
        Err(e) => eprintln!("skipsim: plots skipped: {e}"),
    }
    let s = &outcome.summary;
    let failed = s["status"] != "ok";
    if args.json {
        println!("{}", serde_json::to_string_pretty(s).unwrap_or_default());
    } else if !args.quiet || failed {
        let line = format!(
            "skipsim: {}: {} at t = {} s after {} steps ({} rejected), wall {:.3} s (real-time factor {:.1}); results in {}",
            s["system"].as_str().unwrap_or(""),
            s["end"].as_str().unwrap_or(""),
            s["end_s"],
            s["steps"],
            s["rejected_steps"],
            s["wall_s"].as_f64().unwrap_or(0.0),
            s["real_time_factor"].as_f64().unwrap_or(0.0),
            args.out.display()
        );
        if failed {
            eprintln!("{line}")
        } else {
            println!("{line}")
        }
        if !args.quiet && s["rockskip"].is_object() {
            for l in orchestrator::report::lines(&s["rockskip"]) {
                println!("  {l}");
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
