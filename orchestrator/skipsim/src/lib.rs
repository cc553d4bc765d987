//! skipsim, the rock-skipping application on the [`cosim`] co-simulation library: what a
//! scenario is, what a throw achieved, and the `skipsim` program's commands.
//!
//! - [`error`]: the application's [`Error`], a message with its [`Kind`];
//! - [`run`]: `skipsim run` (an FMU, an SSP or a scenario): scenarios, settings, results.csv
//!   and summary.json;
//! - [`launch`]: the launcher's throw (a rock set free above the water);
//! - [`optimize`]: `skipsim optimize`: Bayesian optimisation (or CMA-ES, or random search)
//!   over co-simulated throws for the one that scores best, robustly over perturbations;
//! - [`sweep`]: `skipsim sweep` and `merge` (its [`design`](sweep::design_points), branching,
//!   shards, the journal, the table);
//! - [`accuracy`], [`reference`]: the launcher studies against the monolithic RK4 reference;
//! - [`experiments`]: the water model against the published skipping experiments;
//! - [`output`]: output folders: locked, committed whole, never two runs mixed;
//! - [`report`]: what a rock-skipping run achieved (phases, release, skips, distance);
//! - [`plots`]: PNG/SVG plots of runs and sweeps;
//! - [`replay`]: the 3-D replay page;
//! - [`plan`]: `skipsim plan`;
//! - [`check_system`]: `skipsim check` on a system.
//!
//! FMI, SSP, systems, stepping and recording are [`cosim`]'s; nothing here calls FMI itself.

pub mod accuracy;
pub mod error;
pub mod experiments;
pub mod launch;
pub mod optimize;
pub mod output;
pub mod plan;
pub mod plots;
pub mod reference;
pub mod replay;
pub mod report;
pub mod run;
pub mod surrogate;
pub mod sweep;

use std::path::Path;

pub use error::{Error, Kind};

/// Checks an SSP system (`.ssp` or `.ssd`): loads every FMU, validates every connection,
/// instantiates, initialises and takes one communication step of `step` seconds.
pub fn check_system(path: &Path, step: f64) -> Result<String, Error> {
    let job = run::job(path, &[])?;
    let start = job.spec.start_time.unwrap_or(0.0);
    let (sys, out) = run::execute(&job, Some(start + step), Some(step), &[], |_| {})?;
    if let cosim::master::End::Failed(f) = &out.record.end {
        return Err(Error::run(f));
    }
    Ok(format!(
        "{}: system `{}`: {} components ({}), {} connections validated, instantiated, initialised, stepped {step} s",
        path.display(),
        sys.name,
        sys.components.len(),
        sys.components
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        sys.connections.len()
    ))
}
