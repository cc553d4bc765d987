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
    /// Load an FMU, instantiate, initialise and step it once.
    Check {
        /// An .fmu file or an extracted FMU folder.
        fmu: PathBuf,
    },
    /// Plan a throw without simulating; prints one JSON object.
    Plan(orchestrator::plan::PlanArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { fmu } => fmi2::import::Fmu::open(&fmu)
            .map(|f| print!("{}", orchestrator::describe(&f.description))),
        Command::Check { fmu } => orchestrator::check(&fmu).map(|r| println!("{r}")),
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
