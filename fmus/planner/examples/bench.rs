//! Benchmark (not a test): solve time per throw (median over the grid of issue 4, limits on)
//! and the largest release speed found for each arm at 0.5 m, with the attack angle of the
//! default scenario (20 deg) and with the gripper flat (0 deg), printed next to the numbers
//! measured with Drake's KinematicTrajectoryOptimization + SNOPT (DESIGN.md).
//!
//! `cargo run --release -p planner --example bench`

use std::time::Instant;

use models::{Arm, ArmModel, Scene, data_dir};
use planner::kinematics::Kinematics;
use planner::throw::{Request, max_feasible_speed, plan};

fn request(height: f64, speed: f64, attack_deg: f64) -> Request {
    Request::new(height, speed, attack_deg.to_radians())
}

fn main() {
    let scene = Scene::load(data_dir()).expect("scene");
    let mut times = Vec::new();
    let mut solved = 0;
    for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
        let kin = Kinematics::new(Arm::load(&scene, Some(model)).expect("arm"));
        for h in 1..=8 {
            for speed in [1.0, 2.0, 3.0] {
                let start = Instant::now();
                let ok = plan(&kin, &request(h as f64 * 0.1, speed, 20.0)).is_ok();
                times.push(start.elapsed().as_secs_f64() * 1e3);
                solved += ok as usize;
            }
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "planner benchmark: grid of {} throws (0.1-0.8 m x 1, 2, 3 m/s x 2 arms, limits on): {solved} solved, median {:.0} ms per throw (min {:.0}, max {:.0})",
        times.len(),
        times[times.len() / 2],
        times[0],
        times[times.len() - 1]
    );
    for (model, attack) in [
        (ArmModel::Iiwa7, 20.0),
        (ArmModel::Iiwa14, 20.0),
        (ArmModel::Iiwa14, 0.0),
    ] {
        let kin = Kinematics::new(Arm::load(&scene, Some(model)).expect("arm"));
        let start = Instant::now();
        let v = max_feasible_speed(&kin, &request(0.5, 1.0, attack), 2.0, 10.0);
        println!(
            "  largest feasible speed, {} at 0.5 m, attack {attack} deg, limits on: {v:.2} m/s ({:.1} s to find)",
            model.name(),
            start.elapsed().as_secs_f64()
        );
    }
    let keep_out = planner::task::Geometry::new(&scene).keep_out(&scene);
    for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
        let kin = Kinematics::new(Arm::load(&scene, Some(model)).expect("arm"));
        for h in [0.1, 0.5] {
            let req = Request {
                keep_out: Some(keep_out),
                ..request(h, 1.0, 20.0)
            };
            let v = max_feasible_speed(&kin, &req, 2.0, 10.0);
            println!(
                "  kept 0.1 m off the table (as the planner FMU throws), {} at {h} m: {v:.2} m/s",
                model.name()
            );
        }
    }
    for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
        let kin = Kinematics::new(Arm::load(&scene, Some(model)).expect("arm"));
        let req = Request {
            free_load: true,
            ..request(0.5, 1.0, 20.0)
        };
        let v = max_feasible_speed(&kin, &req, 2.0, 10.0);
        println!(
            "  the same with the load-up posture chosen by the optimiser, {}: {v:.2} m/s",
            model.name()
        );
    }
    println!(
        "  for comparison (DESIGN.md): Drake KinematicTrajectoryOptimization + SNOPT, iiwa14, 0.5 m, gripper within 0.05 rad of flat: 2.36 m/s; joint-speed bounds without an orientation constraint: about 4 m/s (iiwa14), 5 m/s (iiwa7)"
    );
}
