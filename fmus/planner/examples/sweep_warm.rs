//! Benchmark (not a test): what a sweep's re-plans at the held load-up cost, warm-started from
//! the base request's throw (as the planner FMU does: every branched throw restores the same
//! state) against warm-started from the neighbouring grid point's throw (a cache that would
//! make a point's answer depend on what its worker solved before). The requests are a
//! 5 x 5 x 4 subgrid of `sweeps/default.toml` (speed 2.5-4.5 m/s x attack 0-45 deg x height
//! 0.1-0.55 m), the iiwa7 with the tumble limit and the table keep-out, the rock held at its
//! nominal place, planned with `machine::plan_throw` as the FMU re-plans (no largest-speed
//! search).
//!
//! `cargo run --release -p planner --example sweep_warm`

use std::time::Instant;

use models::{Arm, Scene, data_dir};
use planner::kinematics::Kinematics;
use planner::machine::{HeldRock, plan_throw};
use planner::task::Geometry;
use planner::throw::{DEFAULT_MAX_TUMBLE, Request};

fn main() {
    let scene = Scene::load(data_dir()).expect("scene");
    let kin = Kinematics::new(Arm::load(&scene, None).expect("arm"));
    let geometry = Geometry::new(&scene);
    let rock = HeldRock::new(&scene, geometry.nominal_tool());
    let request = |speed: f64, attack_deg: f64, height: f64| Request {
        keep_out: Some(geometry.keep_out(&scene)),
        max_tumble: Some(DEFAULT_MAX_TUMBLE),
        ..Request::new(height, speed, attack_deg.to_radians())
    };
    // the default scenario's request is the base the sweep branches from
    let base = plan_throw(&kin, &request(4.25, 15.0, 0.55), &rock, None, false);
    assert!(base.ok, "the base request is feasible");
    let mut points = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..4 {
                points.push(request(
                    2.5 + 0.5 * i as f64,
                    11.25 * j as f64,
                    0.1 + 0.15 * k as f64,
                ));
            }
        }
    }
    for (name, neighbour) in [("from the base throw", false), ("from the neighbour", true)] {
        let mut times = Vec::new();
        let mut ok = 0;
        let mut last = base.clone();
        let start = Instant::now();
        for req in &points {
            let warm = if neighbour && last.ok {
                last.solution.clone()
            } else {
                base.solution.clone()
            };
            let t = Instant::now();
            let p = plan_throw(&kin, req, &rock, Some(warm), false);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            ok += p.ok as usize;
            last = p;
        }
        times.sort_by(f64::total_cmp);
        println!(
            "re-plans {name}: {ok} of {} feasible, {:.2} s in all, median {:.1} ms, 95th percentile {:.1} ms",
            points.len(),
            start.elapsed().as_secs_f64(),
            times[times.len() / 2],
            times[times.len() * 95 / 100]
        );
    }
}
