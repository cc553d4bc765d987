//! Launcher throws (needs `scripts/build-fmus.sh`): the co-simulation of the rock-only system
//! (arm FMU + water FMU through the master at a fixed 0.1 ms step, and with the launcher
//! scenario's event location) against the monolithic RK4 reference of the same rock and water
//! model: the same skip count and the distance within 1 % (0.75 % with event location) over a
//! grid of speeds, angles and water models; the fixed-step error is first order in the
//! communication step.

use std::path::Path;

use orchestrator::accuracy::{self, REFERENCE_STEP};
use orchestrator::master::Stepping;
use orchestrator::reference;
use orchestrator::run;
use orchestrator::sweep::Launch;

fn launch(speed: f64, angle_deg: f64) -> Launch {
    Launch {
        speed,
        angle: angle_deg.to_radians(),
        ..accuracy::launcher_launch()
    }
}

fn job() -> run::Job {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    run::job(&root.join("scenarios/launcher.toml"), &[]).unwrap()
}

/// Over a grid of 18 throws: at a fixed 0.1 ms step the reference's skip counts and the
/// distance within 1 %; with the launcher scenario's event location (1 ms steps, contacts
/// located and stepped by the force's change) the same skip counts and the distance within
/// 0.75 % for under a quarter of the fixed step's communication steps (docs/results.md has
/// the 36-throw grid: 0.47 % and 18.5 %).
#[test]
fn the_cosimulation_matches_the_reference_fixed_and_with_event_location() {
    let job = job();
    let (mut skipping, mut fixed, mut events) = (0, 0, 0);
    for (name, model) in accuracy::models() {
        for speed in [3.0, 5.0, 7.0] {
            for angle in [5.0, 15.0] {
                let t = accuracy::stone(launch(speed, angle), model);
                let r = reference::integrate(&t, REFERENCE_STEP, 10.0).unwrap();
                let f = accuracy::cosim(&job, &t, Stepping::Fixed { step: 1e-4 }, 10.0).unwrap();
                let e = accuracy::cosim_events(&job, &t, 10.0, None).unwrap();
                let err = |c: &accuracy::CoSim| (c.distance_m - r.distance_m) / r.distance_m;
                println!(
                    "{name} {speed} m/s {angle} deg: skips {} / {} / {}, distance {:.4} / {:.4} m ({:+.3} %) / {:.4} m ({:+.3} %), steps {} / {}",
                    r.skips,
                    f.skips,
                    e.skips,
                    r.distance_m,
                    f.distance_m,
                    100.0 * err(&f),
                    e.distance_m,
                    100.0 * err(&e),
                    f.rounds(),
                    e.rounds()
                );
                assert!(r.sunk);
                assert_eq!(f.skips, r.skips, "{name} {speed} {angle}");
                assert!(err(&f).abs() < 0.01, "{name} {speed} {angle}: {}", err(&f));
                assert_eq!(e.skips, r.skips, "{name} {speed} {angle}");
                assert!(
                    err(&e).abs() < 0.0075,
                    "{name} {speed} {angle}: {}",
                    err(&e)
                );
                skipping += usize::from(r.skips > 0);
                fixed += f.rounds();
                events += e.rounds();
            }
        }
    }
    // the grid is not trivial: most throws skip
    assert!(skipping >= 10, "{skipping}");
    println!("steps: event location {events}, fixed 0.1 ms {fixed}");
    assert!(events * 4 < fixed, "{events} vs {fixed}");
}

#[test]
fn the_fixed_step_error_is_first_order() {
    let job = job();
    let t = accuracy::stone(launch(6.0, 10.0), accuracy::models()[0].1);
    let r = reference::integrate(&t, REFERENCE_STEP, 10.0).unwrap();
    let err = |h: f64| {
        let c = accuracy::cosim(&job, &t, Stepping::Fixed { step: h }, 10.0).unwrap();
        assert_eq!(c.skips, r.skips);
        (c.distance_m - r.distance_m).abs() / r.distance_m
    };
    let (e1, e2, e4) = (err(1e-3), err(5e-4), err(2.5e-4));
    println!("errors {e1:.3e} {e2:.3e} {e4:.3e}");
    for ratio in [e1 / e2, e2 / e4] {
        assert!((1.7..2.4).contains(&ratio), "ratio {ratio}");
    }
}

/// The launcher scenario's stored launch is the one its comment names.
#[test]
fn the_launcher_scenario_holds_its_launch() {
    let job = job();
    let want = accuracy::launcher_launch();
    for (name, value) in want.parameters() {
        let got = job.overrides.iter().find(|(n, _)| *n == name).expect(&name);
        let (orchestrator::ssp::Value::Real(a), orchestrator::ssp::Value::Real(b)) =
            (&got.1, &value)
        else {
            panic!("{name}")
        };
        assert!((a - b).abs() < 1e-12, "{name}: {a} vs {b}");
    }
}
