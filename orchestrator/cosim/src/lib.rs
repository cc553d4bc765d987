//! A co-simulation master for FMI 2.0 and FMI 3.0 Co-Simulation FMUs (an FMI 3.0 FMU seen
//! scalarised: `fmi2::import3`, docs/fmi3.md), knowing FMI, SSP, systems, stepping
//! and recording and nothing of any one application (skipsim's rock skipping is built on it):
//!
//! - [`ssp`]: SSP 1.0 system structures (`.ssp` archives, `.ssd` files), or one FMU as a
//!   system of one component;
//! - [`system`]: a system of FMUs, its connections validated against the model descriptions,
//!   instantiated, parameterised (shared quantities fanned out) and initialised;
//! - [`master`]: fixed-step (Gauss-Seidel, Jacobi), adaptive stepping with rollback (and
//!   retries of discarded steps), event location, sampled recording;
//! - [`record`]: results.csv (round-trip exact) and the per-component timing;
//! - [`parquet`]: the same tables as Parquet (zstd), typed by column;
//! - [`describe`], [`check`]: one FMU's description and a smoke run.
//!
//! All FMI calls go through `fmi2::import` (the only crate with `unsafe`).

pub mod master;
pub mod parquet;
pub mod record;
pub mod ssp;
pub mod system;

use std::fmt::Write as _;
use std::path::Path;

use fmi2::description::{ModelDescription, VariableKind};
use fmi2::import::{Fmu, ImportError};

/// A one-screen description of an FMU: identity, capabilities, default experiment, variables
/// grouped by causality with units, start values and ranges.
pub fn describe(md: &ModelDescription) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{} (FMI {}) {}", md.model_name, md.fmi_version, md.guid);
    if let Some(d) = &md.description {
        let _ = writeln!(s, "  {d}");
    }
    if let Some(cs) = &md.co_simulation {
        let flag = |b: Option<bool>| if b == Some(true) { "yes" } else { "no" };
        let _ = writeln!(
            s,
            "  Co-Simulation `{}`: variable step {}, get/set state {}, serialize state {}, \
             directional derivatives {}, one instance per process only {}",
            cs.model_identifier,
            flag(cs.can_handle_variable_communication_step_size),
            flag(cs.can_get_and_set_fmu_state),
            flag(cs.can_serialize_fmu_state),
            flag(cs.provides_directional_derivative),
            flag(cs.can_be_instantiated_only_once_per_process),
        );
    }
    if let Some(de) = &md.default_experiment {
        let _ = writeln!(
            s,
            "  default experiment: start {} s, stop {} s, step {} s",
            de.start_time.unwrap_or(0.0),
            de.stop_time.map_or("-".into(), |x| x.to_string()),
            de.step_size.map_or("-".into(), |x| x.to_string())
        );
    }
    for causality in [
        "parameter",
        "calculatedParameter",
        "input",
        "output",
        "local",
    ] {
        let vars: Vec<_> = md
            .model_variables
            .variables
            .iter()
            .filter(|v| v.causality() == causality)
            .collect();
        if vars.is_empty() {
            continue;
        }
        let _ = writeln!(s, "  {causality}s ({}):", vars.len());
        for v in vars {
            let (start, range) = match &v.kind {
                VariableKind::Real(r) => (
                    r.start.map(|x| x.to_string()),
                    r.min.zip(r.max).map(|(a, b)| format!("[{a}, {b}]")),
                ),
                VariableKind::Integer(i) => (
                    i.start.map(|x| x.to_string()),
                    i.min.zip(i.max).map(|(a, b)| format!("[{a}, {b}]")),
                ),
                VariableKind::Boolean(b) => (b.start.map(|x| x.to_string()), None),
                VariableKind::String(t) => (t.start.clone(), None),
                VariableKind::Enumeration(e) => (
                    e.start.map(|x| x.to_string()),
                    Some(e.declared_type.clone()),
                ),
            };
            let _ = writeln!(
                s,
                "    {:<18} {:<11} {:<7} {:>10} {:<16} {}",
                v.name,
                v.type_name(),
                v.unit(md).unwrap_or(""),
                start.unwrap_or_default(),
                range.unwrap_or_default(),
                v.description.as_deref().unwrap_or("")
            );
        }
    }
    s
}

/// Loads an FMU, instantiates it, initialises it with its start values and takes one step of
/// its default size. Returns a short report.
pub fn check(path: &Path) -> Result<String, ImportError> {
    let fmu = Fmu::open(path)?;
    let md = &fmu.description;
    let step = md
        .default_experiment
        .as_ref()
        .and_then(|d| d.step_size)
        .unwrap_or(1e-3);
    let inst = fmu.instantiate("check")?;
    inst.setup_experiment(None, 0.0, None)?;
    inst.enter_initialization_mode()?;
    inst.exit_initialization_mode()?;
    inst.do_step(0.0, step)?;
    let outputs = md.real_refs("output");
    let values = inst.get_real(&outputs)?;
    inst.terminate()?;
    Ok(format!(
        "{}: loaded {}, instantiated, initialised, stepped {step} s; {} Real outputs, all finite: {}",
        path.display(),
        fmu.library()
            .strip_prefix(fmu.root())
            .unwrap_or(fmu.library())
            .display(),
        values.len(),
        values.iter().all(|v| v.is_finite())
    ))
}
