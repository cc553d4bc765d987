//! The planner driving the physical arm of `fmus/arm` directly, without FMI: one control
//! period of the machine, then one 1 ms physics step of the world, until the machine is idle
//! (at most 60 s). Shared by `tests/physical.rs` and `examples/phase_cost.rs`.

use std::time::Instant;

use arm::world::{self, Commands as ArmCommands, Servo, World};
use models::{Arm, ArmModel, Scene, data_dir};
use nalgebra::Vector3;
use planner::machine::{Commands, Config, Inputs, Machine, Phase};
use planner::throw::Request;

/// What each control period saw and cost.
#[allow(dead_code)] // the test and the example each read some of the fields
pub struct Tick<'a> {
    pub t: f64,
    pub machine: &'a Machine,
    pub world: &'a World,
    pub inputs: &'a Inputs,
    pub commands: &'a Commands,
    /// Wall time of the machine's tick and of the world's physics step (s).
    pub planner_s: f64,
    pub arm_s: f64,
}

/// Picks the scene's rock with `model` and throws it at `speed` (m/s) from 0.5 m at
/// 20 deg, calling `on_tick` after every control period; returns the machine at the end.
pub fn pick_and_throw(model: ArmModel, speed: f64, on_tick: impl FnMut(&Tick)) -> Machine {
    pick_and_throw_in(&Scene::load(data_dir()).unwrap(), model, speed, on_tick)
}

/// [`pick_and_throw`] in `scene` (its hand, its rock).
pub fn pick_and_throw_in(
    scene: &Scene,
    model: ArmModel,
    speed: f64,
    on_tick: impl FnMut(&Tick),
) -> Machine {
    let request = Request::new(0.5, speed, 20f64.to_radians());
    pick_and_throw_for(scene, model, request, on_tick)
}

/// [`pick_and_throw_in`] for a release `request` of its own.
pub fn pick_and_throw_for(
    scene: &Scene,
    model: ArmModel,
    request: Request,
    mut on_tick: impl FnMut(&Tick),
) -> Machine {
    let scene = scene.clone();
    let arm = Arm::load(&scene, Some(model)).unwrap();
    let cfg = Config::new(model, request);
    let q0 = scene.robot.q0;
    let mut m = Machine::new(&scene, cfg.clone(), q0).unwrap();
    let physics = arm::fmu::DEFAULT_PHYSICS_STEP;
    let mut w = world::build(
        &arm,
        &scene,
        &q0,
        m.commands().width,
        &world::Physics::with_step(physics),
    );
    w.set_arm_position_limits(&arm, true);
    let n = (cfg.dt / physics).round() as usize;
    let mut t = 0.0;
    while t < 60.0 {
        let s = w.arm_state();
        let (p, q, v, _) = w.rock_state();
        let inp = Inputs {
            q: s.q,
            qd: s.qd,
            width: s.width,
            force: s.grip_force,
            rock_p: p,
            rock_quat: q,
            rock_v: v,
        };
        let started = Instant::now();
        let cmd = *m.tick(t, &inp);
        let planner_s = started.elapsed().as_secs_f64();
        let servo = Servo {
            force_limit: cmd.force_limit,
            ..Servo::default()
        };
        let ac = ArmCommands {
            q: cmd.q,
            qd: cmd.qd,
            tau_ff: cmd.tau_ff,
            width: cmd.width,
            spin: cmd.spin,
        };
        let started = Instant::now();
        for _ in 0..n {
            w.step(&arm, &servo, &ac, &Vector3::zeros(), &Vector3::zeros());
        }
        let arm_s = started.elapsed().as_secs_f64();
        t += cfg.dt;
        on_tick(&Tick {
            t,
            machine: &m,
            world: &w,
            inputs: &inp,
            commands: &cmd,
            planner_s,
            arm_s,
        });
        if m.phase() == Phase::Idle {
            break;
        }
    }
    m
}
