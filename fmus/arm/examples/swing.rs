//! The grasp swing of `arm::swing` at chosen rapier settings and stone, as one JSON object on
//! stdout (for scripts/bench-arm-vs-mujoco.py, which runs MuJoCo on the same scene).
//!
//! `cargo run --release -p arm --example swing -- --step 1e-3 --stone 0.055,0.035,0.006`

use arm::swing::{
    GRASP_CLEARANCE, SETTLE_TIME, SWING_DIRECTION, SWING_PEAK_FRACTION, SWING_START, SWING_TIME,
    swing,
};
use arm::world::{Physics, Servo};
use clap::Parser;
use models::{Arm, Scene, data_dir};

#[derive(Parser)]
struct Args {
    /// Physics step (s).
    #[arg(long, default_value_t = Physics::default().step)]
    step: f64,
    /// rapier's solver iterations per step.
    #[arg(long, default_value_t = Physics::default().solver_iterations)]
    iterations: usize,
    /// PGS sweeps per solver iteration.
    #[arg(long, default_value_t = Physics::default().pgs_iterations)]
    pgs: usize,
    /// Swings forward and back before the release swing.
    #[arg(long, default_value_t = 2)]
    cycles: usize,
    /// Stone as mass (kg), radius (m), thickness (m); the scene's puck if absent.
    #[arg(long, value_delimiter = ',')]
    stone: Option<Vec<f64>>,
    /// Natural frequency of the contacts' softness (Hz).
    #[arg(long, default_value_t = Physics::default().contact_frequency)]
    contact_frequency: f64,
    /// Plain velocity-level friction (no anchors on the pads).
    #[arg(long)]
    velocity_friction: bool,
    /// Print what the experiment is made of (servo, limits, swing, grasp) instead of running
    /// it, for a peer that rebuilds the scene.
    #[arg(long)]
    describe: bool,
    /// Repetitions (the fastest run's cost is reported: the machine's noise only adds).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
}

fn main() {
    let args = Args::parse();
    let mut scene = Scene::load(data_dir()).expect("scene");
    if let Some(s) = &args.stone {
        assert_eq!(s.len(), 3, "--stone mass,radius,thickness");
        scene.rock.mass = s[0];
        scene.rock.radius = s[1];
        scene.rock.thickness = s[2];
    }
    let arm = Arm::load(&scene, None).expect("arm");
    let physics = Physics {
        step: args.step,
        solver_iterations: args.iterations,
        pgs_iterations: args.pgs,
        contact_frequency: args.contact_frequency,
        anchored_friction: !args.velocity_friction,
    };
    if args.describe {
        let servo = Servo::default();
        let limits = arm.arm_limits();
        let json = serde_json::json!({
            "kp": servo.kp,
            "kd": servo.kd,
            "finger_kp": servo.finger_kp,
            "finger_kd": servo.finger_kd,
            "force_limit": servo.force_limit,
            "velocity_limits": limits.iter().map(|l| l.velocity).collect::<Vec<_>>(),
            "effort_limits": limits.iter().map(|l| l.effort).collect::<Vec<_>>(),
            "swing_start": SWING_START,
            "swing_direction": SWING_DIRECTION,
            "swing_time": SWING_TIME,
            "swing_peak_fraction": SWING_PEAK_FRACTION,
            "settle_time": SETTLE_TIME,
            "width0": scene.rock.thickness + GRASP_CLEARANCE,
            "grasp_xyz": arm.grasp_offset.translation.vector.as_slice(),
            "contact_frequency": physics.contact_frequency,
        });
        println!("{json}");
        return;
    }
    let runs: Vec<_> = (0..args.repeat.max(1))
        .map(|_| swing(&arm, &scene, &physics, args.cycles))
        .collect();
    let best = runs
        .iter()
        .min_by(|a, b| a.wall_per_step.total_cmp(&b.wall_per_step))
        .expect("one run");
    let s = &runs[0];
    let json = serde_json::json!({
        "engine": "skipsim arm world (rapier3d-f64)",
        "step_s": physics.step,
        "solver_iterations": physics.solver_iterations,
        "pgs_iterations": physics.pgs_iterations,
        "contact_frequency": physics.contact_frequency,
        "stone": [scene.rock.mass, scene.rock.radius, scene.rock.thickness],
        "peak_speed": s.peak_speed,
        "slip_m": s.slip,
        "shift_m": s.shift,
        "slip_vector_m": [s.slip_vector.x, s.slip_vector.y, s.slip_vector.z],
        "release_error": s.release_error,
        "release_error_at_command": s.release_error_at_command,
        "us_per_step": best.wall_per_step * 1e6,
        "s_per_simulated_s": best.wall_per_second,
        "us_per_step_runs": runs.iter().map(|r| r.wall_per_step * 1e6).collect::<Vec<_>>(),
    });
    println!("{json}");
}
