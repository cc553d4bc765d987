//! Lever study (not a test): the grasp swing of `arm::swing` under rapier settings, each
//! row its slip along the pads, the rock's release velocity against the hand's and the cost
//! per simulated second. docs/arm.md records the figures that chose the defaults.
//!
//! `cargo run --release -p arm --example levers`

use arm::swing::swing;
use arm::world::Physics;
use models::{Arm, Scene, data_dir};

fn main() {
    let scene = Scene::load(data_dir()).expect("scene");
    let arm = Arm::load(&scene, None).expect("arm");
    let base = Physics::default();
    if let Some(step) = std::env::args().nth(1) {
        // one setting, many times (for a profiler)
        let p = Physics::with_step(step.parse().expect("a physics step in seconds"));
        for _ in 0..10 {
            println!("{}", swing(&arm, &scene, &p, 0));
        }
        return;
    }
    let mut rows = vec![("default".to_string(), base)];
    // at the default step (1 ms)
    for iters in [1, 2] {
        for pgs in [1, 2] {
            rows.push((
                format!("{iters} it, {pgs} pgs"),
                Physics {
                    solver_iterations: iters,
                    pgs_iterations: pgs,
                    ..base
                },
            ));
        }
    }
    for hz in [100.0, 400.0, 1000.0] {
        rows.push((
            format!("contacts {hz} Hz"),
            Physics {
                contact_frequency: hz,
                ..base
            },
        ));
    }
    for step in [5e-4, 2.5e-4] {
        rows.push((
            format!("step {:.2} ms", step * 1e3),
            Physics::with_step(step),
        ));
    }
    for (name, p) in rows {
        let s = swing(&arm, &scene, &p, 0);
        println!("{name:<32} {s}");
    }
}
