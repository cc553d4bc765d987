//! The signal contract: every connection of the project's system descriptions
//! (`systems/*/SystemStructure.ssd`, written by `scripts/gen-rockskip-ssd.py`) joins an output
//! to an input of the same type in compatible units, checked against the FMUs' own variable
//! tables (the code that also generates their model descriptions), without building a binary.
//! A table that drifts from the system descriptions (a renamed, retyped or re-directed
//! variable) fails here, naming the connection and the variable.

use std::path::{Path, PathBuf};

use cosim::ssp;
use cosim::system::check_connections;
use fmi2::model::{Causality, ModelInfo};

fn ssd(system: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../systems")
        .join(system)
        .join("SystemStructure.ssd")
}

/// The variable table of the FMU a component of the project's systems is.
fn table(component: &str) -> ModelInfo {
    match component {
        "arm" => arm::fmu::info(),
        "planner" => planner::fmu::info(),
        "water" => water::fmu::info(),
        other => panic!("no FMU of this project is called `{other}`"),
    }
}

/// Checks `system`'s connections against the tables (with `edit` applied to them first):
/// the number of connections, or the check's message.
fn check(system: &str, edit: impl Fn(&str, &mut ModelInfo)) -> Result<usize, String> {
    let spec = ssp::read_ssd(&ssd(system)).map_err(|e| e.to_string())?;
    let descriptions: Vec<(String, _)> = spec
        .components
        .iter()
        .map(|c| {
            let mut t = table(&c.name);
            edit(&c.name, &mut t);
            (c.name.clone(), t.description())
        })
        .collect();
    let refs: Vec<(&str, _)> = descriptions.iter().map(|(n, d)| (n.as_str(), d)).collect();
    check_connections(&spec, &refs)
        .map(|c| c.len())
        .map_err(|e| e.to_string())
}

#[test]
fn the_systems_connect_what_the_fmus_tables_declare() {
    for (system, components) in [("rockskip", 3), ("launcher", 2)] {
        let spec = ssp::read_ssd(&ssd(system)).unwrap();
        assert_eq!(spec.components.len(), components, "{system}");
        let n = check(system, |_, _| {}).unwrap_or_else(|e| panic!("{system}: {e}"));
        assert_eq!(n, spec.connections.len(), "{system}");
        println!("{system}: {n} connections match the FMUs' tables");
    }
    // the rock-skipping system: the planner's joint states and commands (7 each way, three
    // signals each), the gripper (width and force each way, the spinner's command), the
    // rock's state to the planner and the water, the water's force and torque back
    assert_eq!(
        check("rockskip", |_, _| {}).unwrap(),
        models::N_JOINTS * 5 + 5 + 10 + 13 + 6
    );
}

#[test]
fn a_renamed_variable_is_named_by_the_check() {
    let err = check("rockskip", |c, t| {
        if c == "arm" {
            let v = t.by_name("rock.p[1]").expect("the arm has rock.p[1]").vr;
            t.variable_mut(v).name = "rock.position[1]".into();
        }
    })
    .unwrap_err();
    assert!(
        err.contains("arm.rock.p[1]") && err.contains("has no variable `rock.p[1]`"),
        "{err}"
    );
    println!("renamed: {err}");
}

#[test]
fn an_input_turned_output_is_named_by_the_check() {
    let err = check("rockskip", |c, t| {
        if c == "water" {
            let v = t.by_name("rock.v[2]").expect("the water has rock.v[2]").vr;
            t.variable_mut(v).causality = Causality::Output;
        }
    })
    .unwrap_err();
    assert!(
        err.contains("water.rock.v[2]") && err.contains("not an input"),
        "{err}"
    );
    println!("re-directed: {err}");
}

/// A quantity several FMUs of a system share by name (a parameter of each: the stone's size
/// and mass, the limits switch, the robot) starts at the same value in every one of them, so
/// a system that does not set it still simulates one stone (the scenarios set it once, as
/// `rock.mass`, and the loader fans it out).
#[test]
fn shared_parameters_start_equal_in_every_fmu() {
    use fmi2::description::VariableKind;
    let start = |k: &VariableKind| match k {
        VariableKind::Real(r) => format!("{:?}", r.start),
        VariableKind::Integer(i) => format!("{:?}", i.start),
        VariableKind::Boolean(b) => format!("{:?}", b.start),
        VariableKind::String(s) => format!("{:?}", s.start),
        VariableKind::Enumeration(e) => format!("{:?}", e.start),
    };
    for system in ["rockskip", "launcher"] {
        let spec = ssp::read_ssd(&ssd(system)).unwrap();
        let mds: Vec<_> = spec
            .components
            .iter()
            .map(|c| (c.name.clone(), table(&c.name).description()))
            .collect();
        let mut shared = Vec::new();
        for (i, (a, ma)) in mds.iter().enumerate() {
            for (b, mb) in &mds[i + 1..] {
                for va in &ma.model_variables.variables {
                    if va.causality() != "parameter" {
                        continue;
                    }
                    let Some(vb) = mb.variable(&va.name) else {
                        continue;
                    };
                    assert_eq!(
                        start(&va.kind),
                        start(&vb.kind),
                        "{system}: `{}` starts differently in `{a}` and `{b}`",
                        va.name
                    );
                    shared.push(format!("{a}/{b}: {}", va.name));
                }
            }
        }
        println!("{system}: {shared:?}");
        assert!(shared.iter().any(|s| s.ends_with("rock.mass")) || system == "launcher");
        assert!(shared.iter().any(|s| s.ends_with("rock.radius")));
    }
}
