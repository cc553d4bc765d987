//! The throw optimiser's side of `scripts/bench-planner-vs-drake.py` (not a test).
//!
//! `cargo run --release -p planner --example peer -- describe` prints, per arm, what the peer
//! needs to build the same problem: the base pose, the grasp frame in `iiwa_link_7`, the joint
//! limits and the load-up posture. `... -- solve` reads requests from stdin (one JSON object
//! per line: `robot`, `height`, `speed`, `attack_deg`, `limits`, `repeats`) and prints, per
//! request, `ok`, the best solve time of `repeats` runs (ms), the duration, the release speed and the
//! SCP iterations of [`planner::throw::plan`] (the grasp point's release, no keep-out).

use std::io::BufRead;
use std::time::Instant;

use models::{Arm, ArmModel, Scene, data_dir};
use nalgebra::Isometry3;
use planner::kinematics::Kinematics;
use planner::throw::{self, Request};
use serde_json::json;

fn pose(p: &Isometry3<f64>) -> serde_json::Value {
    let q = p.rotation.quaternion();
    json!({
        "xyz": p.translation.vector.as_slice(),
        "wxyz": [q.w, q.i, q.j, q.k],
    })
}

fn arm(scene: &Scene, name: &str) -> Result<Kinematics, String> {
    let model = match name {
        "iiwa7" => ArmModel::Iiwa7,
        "iiwa14" => ArmModel::Iiwa14,
        other => return Err(format!("unknown robot {other}")),
    };
    Ok(Kinematics::new(
        Arm::load(scene, Some(model)).map_err(|e| e.to_string())?,
    ))
}

fn main() -> Result<(), String> {
    let scene = Scene::load(data_dir()).map_err(|e| e.to_string())?;
    let mode = std::env::args().nth(1).unwrap_or_default();
    match mode.as_str() {
        "describe" => {
            let mut out = serde_json::Map::new();
            for name in ["iiwa7", "iiwa14"] {
                let kin = arm(&scene, name)?;
                let a = &kin.arm;
                let q = throw::LOAD_UP;
                let poses = kin.link_poses(&q);
                let link7 = a
                    .robot
                    .links
                    .iter()
                    .position(|l| l.name == "iiwa_link_7")
                    .ok_or("no iiwa_link_7")?;
                let in_link7 = poses[link7].inverse() * kin.grasp_pose(&q);
                let limits: Vec<_> = a
                    .arm_limits()
                    .iter()
                    .map(|l| {
                        json!({"lower": l.lower, "upper": l.upper, "velocity": l.velocity,
                               "acceleration": l.acceleration})
                    })
                    .collect();
                out.insert(
                    name.into(),
                    json!({
                        "urdf": scene.dir.join(a.model.urdf()).display().to_string(),
                        "base": pose(&a.base),
                        "grasp_in_link7": pose(&in_link7),
                        "limits": limits,
                        "q_load": q,
                        "release_s": Request::new(0.5, 1.0, 0.0).release_s,
                        "control_points": Request::new(0.5, 1.0, 0.0).control_points,
                        "tolerances": {"height": throw::HEIGHT_TOL, "speed": throw::SPEED_TOL,
                                       "angle": throw::ANGLE_TOL},
                        "durations": [Request::new(0.5, 1.0, 0.0).min_duration, throw::LONGEST_THROW],
                        // a check of the frames: the grasp point at the load-up
                        "grasp_at_load_up": pose(&kin.grasp_pose(&q)),
                    }),
                );
            }
            println!("{}", serde_json::Value::Object(out));
        }
        "solve" => {
            for line in std::io::stdin().lock().lines() {
                let line = line.map_err(|e| e.to_string())?;
                if line.trim().is_empty() {
                    continue;
                }
                let r: serde_json::Value =
                    serde_json::from_str(&line).map_err(|e| e.to_string())?;
                let kin = arm(&scene, r["robot"].as_str().unwrap_or("iiwa7"))?;
                let req = Request {
                    limits: r["limits"].as_bool().unwrap_or(true),
                    ..Request::new(
                        r["height"].as_f64().ok_or("height")?,
                        r["speed"].as_f64().ok_or("speed")?,
                        r["attack_deg"].as_f64().ok_or("attack_deg")?.to_radians(),
                    )
                };
                let repeats = r["repeats"].as_u64().unwrap_or(3).max(1);
                let mut best = f64::INFINITY;
                let mut result = None;
                for _ in 0..repeats {
                    let start = Instant::now();
                    let s = throw::plan(&kin, &req);
                    best = best.min(start.elapsed().as_secs_f64() * 1e3);
                    result = Some(s);
                }
                let (ok, sol) = match result.expect("one run") {
                    Ok(s) => (true, s),
                    Err(r) => (false, r.closest),
                };
                println!(
                    "{}",
                    json!({
                        "ok": ok,
                        "solve_ms": best,
                        "duration_s": sol.duration,
                        "release_speed": sol.release_v.norm(),
                        "release_height": sol.release_p.z,
                        "axis": sol.release_axis.as_slice(),
                        "iterations": sol.iterations,
                    })
                );
            }
        }
        _ => return Err("usage: peer describe | peer solve < requests.jsonl".into()),
    }
    Ok(())
}
