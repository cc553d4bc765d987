//! Benchmark (not a test) of the throw optimiser, on grids of requests: both arms, release
//! heights 0.1-0.8 m, speeds 1-4.5 m/s, attack 20 deg, heading +x, limits on.
//!
//! For each arm and height it first finds the largest feasible speed (one SCP with the speed
//! free, timed); a grid point at or below it is feasible, and the solve rate is over those
//! points. Points above it are refused requests, timed as `plan` refuses them: with the
//! largest feasible speed for the release. Prints the median and 95th percentile solve times of the feasible points, the
//! solve rate, the refusal times and the largest feasible speeds with their solve times.
//!
//! Three grids: as the FMU throws, without the keep-out (the grid of issue 4), and with the
//! tumble limit of the default scenario; then the reach at 0.5 m.
//!
//! `cargo run --release -p planner --example bench [-- --quick]` (`--quick`: heights 0.1, 0.5
//! and 0.8 m only)

use std::time::Instant;

use models::{Arm, ArmModel, Scene, data_dir};
use planner::kinematics::Kinematics;
use planner::throw::{LONGEST_THROW, Request, max_feasible, plan};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn ms(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let scene = Scene::load(data_dir()).expect("scene");
    for (kept, tumble, what) in [
        (
            true,
            false,
            "as the planner FMU throws: kept 0.1 m off the table",
        ),
        (false, false, "no keep-out (issue 4's grid)"),
        (
            true,
            true,
            "kept off the table, tumble at release limited to 0.3 rad/s",
        ),
    ] {
        println!("== {what}");
        grid(&scene, quick, kept, tumble);
    }
    reach(&scene);
}

/// The grid's solve rate and times, and the refusals.
fn grid(scene: &Scene, quick: bool, kept: bool, tumble: bool) {
    let keep_out = planner::task::Geometry::new(scene).keep_out(scene);
    let heights: Vec<f64> = if quick {
        vec![0.1, 0.5, 0.8]
    } else {
        (1..=8).map(|h| h as f64 * 0.1).collect()
    };
    let speeds = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5];
    let request = |height: f64, speed: f64| Request {
        keep_out: kept.then_some(keep_out),
        max_tumble: tumble.then_some(planner::throw::DEFAULT_MAX_TUMBLE),
        ..Request::new(height, speed, 20f64.to_radians())
    };
    let mut solve_ms = Vec::new();
    let mut refuse_ms = Vec::new();
    let mut max_ms = Vec::new();
    let (mut feasible, mut solved, mut refused_ok) = (0, 0, 0);
    let mut unsolved = Vec::new();
    let mut iterations = Vec::new();
    for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
        let kin = Kinematics::new(Arm::load(scene, Some(model)).expect("arm"));
        let mut row = Vec::new();
        for &height in &heights {
            let start = Instant::now();
            let (vmax, _) = max_feasible(&kin, &request(height, 1.0), LONGEST_THROW, 10.0);
            max_ms.push(ms(start));
            row.push(format!("{height:.1} m: {vmax:.2}"));
            for &speed in &speeds {
                let req = request(height, speed);
                let start = Instant::now();
                let result = plan(&kin, &req);
                let plan_ms = ms(start);
                match result {
                    Ok(sol) => {
                        iterations.push(sol.iterations as f64);
                        solve_ms.push(plan_ms);
                        feasible += 1;
                        solved += 1;
                    }
                    Err(_) if speed <= vmax => {
                        solve_ms.push(plan_ms);
                        feasible += 1;
                        unsolved.push(format!("{} {height:.1} m {speed} m/s", model.name()));
                    }
                    Err(refusal) => {
                        // refused as the planner FMU refuses: with the largest feasible speed
                        refuse_ms.push(plan_ms);
                        refused_ok +=
                            (refusal.max_speed > 0.0 && refusal.max_speed < speed) as usize;
                    }
                }
            }
        }
        println!(
            "{}: largest feasible speed (m/s) per release height: {}",
            model.name(),
            row.join(", ")
        );
    }
    for v in [&mut solve_ms, &mut refuse_ms, &mut max_ms, &mut iterations] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "grid ({} arms x {} heights x {} speeds, limits on): {solved} of {feasible} feasible points solved ({:.1} %); unsolved: {unsolved:?}",
        2,
        heights.len(),
        speeds.len(),
        100.0 * solved as f64 / feasible.max(1) as f64
    );
    println!(
        "  solve time of a feasible point: median {:.1} ms, 95th percentile {:.1} ms, max {:.1} ms; SCP iterations median {:.0}",
        percentile(&solve_ms, 0.5),
        percentile(&solve_ms, 0.95),
        solve_ms.last().copied().unwrap_or(f64::NAN),
        percentile(&iterations, 0.5)
    );
    println!(
        "  refused requests (above the largest feasible speed): {}, refused with a largest speed: {refused_ok}; median {:.1} ms, 95th percentile {:.1} ms, max {:.1} ms",
        refuse_ms.len(),
        percentile(&refuse_ms, 0.5),
        percentile(&refuse_ms, 0.95),
        refuse_ms.last().copied().unwrap_or(f64::NAN)
    );
    println!(
        "  largest-feasible-speed search: median {:.1} ms, max {:.1} ms",
        percentile(&max_ms, 0.5),
        max_ms.last().copied().unwrap_or(f64::NAN)
    );
}

/// The reach at 0.5 m: the largest feasible speed and the release speed its throw achieves.
fn reach(scene: &Scene) {
    println!("== the reach at 0.5 m");
    let keep_out = planner::task::Geometry::new(scene).keep_out(scene);
    for (model, attack, kept) in [
        (ArmModel::Iiwa7, 20.0, true),
        (ArmModel::Iiwa14, 20.0, true),
        (ArmModel::Iiwa7, 20.0, false),
        (ArmModel::Iiwa14, 20.0, false),
        (ArmModel::Iiwa14, 0.0, false),
    ] {
        let kin = Kinematics::new(Arm::load(scene, Some(model)).expect("arm"));
        let req = Request {
            keep_out: kept.then_some(keep_out),
            ..Request::new(0.5, 1.0, f64::to_radians(attack))
        };
        let start = Instant::now();
        let (v, sol) = max_feasible(&kin, &req, LONGEST_THROW, 10.0);
        let t = ms(start);
        let (release, duration) =
            sol.map_or((f64::NAN, f64::NAN), |s| (s.release_v.norm(), s.duration));
        println!(
            "largest feasible speed, {} at 0.5 m, attack {attack} deg, {}: {v:.3} m/s (its throw releases at {release:.3} m/s, lasts {duration:.2} s; {t:.0} ms to find)",
            model.name(),
            if kept {
                "kept off the table"
            } else {
                "no keep-out"
            }
        );
    }
}
