//! Benchmark (not a test): the cost of one simulated second of the full scene with the arm
//! holding the rock, at the FMU's default physics step (1 ms) and at 0.25 ms, and the cost per physics
//! step; the rock-only scene for comparison.
//!
//! `cargo run --release -p arm --example bench`

use std::time::Instant;

use arm::fmu::DEFAULT_PHYSICS_STEP;
use arm::swing::grasped_world;
use arm::world::{self, Commands, Servo};
use models::{Arm, Scene, data_dir};
use nalgebra::Vector3;

fn held_second(arm: &Arm, scene: &Scene, dt: f64) -> (f64, usize, bool) {
    let q = scene.robot.q0;
    let servo = Servo::default();
    // squeezed and settled as the swing experiment does, then held for a simulated second
    let mut w = grasped_world(arm, scene, &q, &world::Physics::with_step(dt), &servo);
    let cmd = Commands::hold(q, 0.0);
    let n = (1.0 / dt).round() as usize;
    let start = Instant::now();
    for _ in 0..n {
        w.step(arm, &servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
    }
    (start.elapsed().as_secs_f64(), n, w.rock_grasped())
}

fn main() {
    let scene = Scene::load(data_dir()).expect("scene");
    let arm = Arm::load(&scene, None).expect("arm");
    let iterations = world::build(
        &arm,
        &scene,
        &scene.robot.q0,
        0.08,
        &world::Physics::default(),
    )
    .params
    .num_solver_iterations;
    println!(
        "arm FMU physics benchmark (iiwa7 + WSG 50 holding the rock, {iterations} solver iteration(s))"
    );
    for dt in [DEFAULT_PHYSICS_STEP, 2.5e-4] {
        let (wall, n, held) = held_second(&arm, &scene, dt);
        println!(
            "  physics step {:>7.2} ms: {:.3} s wall per simulated second (real-time factor {:.1}), {:.1} us per step, rock held: {held}",
            dt * 1e3,
            wall,
            1.0 / wall,
            wall / n as f64 * 1e6
        );
    }
    let mut rock = arm::rock::FreeRock::disc(0.25, 0.035, 0.015);
    let start = Instant::now();
    for _ in 0..100_000 {
        rock.step(
            1e-4,
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, -9.81),
        );
    }
    println!(
        "  rock_only: {:.3} us per step",
        start.elapsed().as_secs_f64() / 1e5 * 1e6
    );
}
