//! The grasp's acceptance experiment, shared by the tests and the benchmarks: the arm squeezes
//! the rock, swings it to about 4 m/s and opens the fingers at peak speed. It reports how far
//! the rock slipped along the pads, how its velocity once free compares with the hand's, and
//! what the physics cost.

use std::time::Instant;

use models::{Arm, N_JOINTS, Scene};
use nalgebra::Vector3;

use crate::world::{Commands, Physics, Servo, World, build};

/// What [`swing`] measured.
#[derive(Debug, Clone, Copy)]
pub struct Swing {
    /// Peak speed of the grasp point before release (m/s).
    pub peak_speed: f64,
    /// Largest displacement of the rock's centre in the grasp frame before release, along
    /// the pads (the grasp frame's y-z plane; m).
    pub slip: f64,
    /// Largest displacement of the rock's centre along the finger motion (grasp x) before
    /// release: the two force-limited fingers and the rock moving together between the pads,
    /// not slip (m).
    pub shift: f64,
    /// The displacement at the largest slip, in the grasp frame (x along the finger motion, y
    /// along the fingers).
    pub slip_vector: Vector3<f64>,
    /// Relative difference between the rock's velocity once free and the hand's velocity at
    /// the step the rock left the pads.
    pub release_error: f64,
    /// Relative difference between the rock's velocity once free and the hand's velocity at
    /// the step the fingers were told to open.
    pub release_error_at_command: f64,
    /// Wall time of the physics while the rock is held, per simulated second (s/s).
    pub wall_per_second: f64,
    /// Wall time per call of [`World::step`] while the rock is held (s).
    pub wall_per_step: f64,
}

/// The arm at `q` with the rock placed between the finger pads (flat faces towards the pads)
/// and the gripper squeezing it (width command 0, force-limited) for [`SETTLE_TIME`].
pub fn grasped_world(
    arm: &Arm,
    scene: &Scene,
    q: &[f64; N_JOINTS],
    physics: &Physics,
    servo: &Servo,
) -> World {
    let thickness = scene.rock.thickness;
    let mut w = build(arm, scene, q, thickness + GRASP_CLEARANCE, physics);
    w.place_rock_in_grasp(arm);
    let hold = Commands::hold(*q, 0.0);
    for _ in 0..(SETTLE_TIME / physics.step).round() as usize {
        w.step(arm, servo, &hold, &Vector3::zeros(), &Vector3::zeros());
    }
    w
}

/// Rock centre in the grasp frame.
pub fn rock_in_grasp(w: &World, arm: &Arm) -> Vector3<f64> {
    let grasp = w.link_pose(arm.grasp_link) * arm.grasp_offset;
    let (p, ..) = w.rock_state();
    grasp.inverse_transform_point(&p.into()).coords
}

/// Joint-space command of the swing at time `t` after the grasp settled: `cycles` swings
/// forward and back, then one forward swing whose peak is the release. Each swing is a
/// raised-cosine velocity bump (sin^2) of `SWING_TIME` peaking at 92 % of each joint's
/// velocity limit on shoulder, elbow and wrist pitch (about 4.1 m/s at the iiwa7's grasp
/// point). Returns (q, qd, whether the fingers are told to open). The MuJoCo benchmark
/// (scripts/bench-arm-vs-mujoco.py) follows the same profile.
pub fn swing_command(arm: &Arm, cycles: usize, t: f64) -> ([f64; N_JOINTS], [f64; N_JOINTS], bool) {
    let limits = arm.arm_limits();
    let peak: [f64; N_JOINTS] =
        std::array::from_fn(|i| SWING_PEAK_FRACTION * limits[i].velocity * SWING_DIRECTION[i]);
    let d = SWING_TIME;
    // (integral of the normalised bump over one swing, bump) for bump = sin^2(pi t / d)
    let bump = |t: f64| -> (f64, f64) {
        let s = (t / d).clamp(0.0, 1.0);
        let x = std::f64::consts::PI * s;
        (
            d * (s / 2.0 - (2.0 * x).sin() / (4.0 * std::f64::consts::PI)),
            x.sin().powi(2),
        )
    };
    let swings = 2 * cycles;
    let k = ((t / d).floor() as usize).min(swings);
    let local = t - k as f64 * d;
    // completed swings alternate +d/2 and -d/2: the position returns after each cycle
    let done = if k % 2 == 1 { d / 2.0 } else { 0.0 };
    let sign = if k % 2 == 1 { -1.0 } else { 1.0 };
    let (integral, speed) = bump(local);
    let q = std::array::from_fn(|i| SWING_START[i] + peak[i] * (done + sign * integral));
    let qd = std::array::from_fn(|i| sign * peak[i] * speed);
    let open = t >= swings as f64 * d + d / 2.0;
    (q, qd, open)
}

/// Posture the swing starts from and the joints' directions (shoulder, elbow, wrist pitch).
pub const SWING_START: [f64; N_JOINTS] = [0.0, -0.6, 0.0, 0.6, 0.0, -0.8, 0.0];
pub const SWING_DIRECTION: [f64; N_JOINTS] = [0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0];
/// Duration of one swing (s).
pub const SWING_TIME: f64 = 0.8;
/// Peak joint speed of a swing as a fraction of each joint's velocity limit.
pub const SWING_PEAK_FRACTION: f64 = 0.92;
/// Time the gripper squeezes the rock before the swing starts (s).
pub const SETTLE_TIME: f64 = 0.3;
/// Finger-pad distance beyond the rock's thickness at the start (m).
pub const GRASP_CLEARANCE: f64 = 0.002;

/// Grasps the rock of `scene` at [`SWING_START`], then swings as [`swing_command`] says and
/// opens the fingers at the last swing's peak speed; the run ends with that swing
/// (`cycles = 2`: 0.3 s of grasping and 4 s of swinging, the rock held for 3.6 s of it).
///
/// Panics if the gripper did not close on the rock's faces or the rock never left the fingers
/// (an experiment that cannot measure what it is for).
pub fn swing(arm: &Arm, scene: &Scene, physics: &Physics, cycles: usize) -> Swing {
    let servo = Servo::default();
    let dt = physics.step;
    let mut w = grasped_world(arm, scene, &SWING_START, physics, &servo);
    assert!(w.rock_grasped(), "both fingers touch the rock");
    let width = w.arm_state().width;
    assert!(
        (width - scene.rock.thickness).abs() < 1e-3,
        "closed on the flat faces: width {width}"
    );
    let before = rock_in_grasp(&w, arm);

    let mut max_slip = 0.0f64;
    let mut max_shift = 0.0f64;
    let mut slip_vector = Vector3::zeros();
    let mut peak_speed = 0.0f64;
    let mut ee_at_leave = None;
    let mut rock_after = None;
    let mut released = false;
    let mut ee_at_command = None;
    let mut held_wall = 0.0;
    let mut held_steps = 0usize;
    let n = ((2 * cycles + 1) as f64 * SWING_TIME / dt).round() as usize;
    for k in 0..n {
        let t = (k + 1) as f64 * dt;
        let (q, qd, open) = swing_command(arm, cycles, t);
        let cmd = Commands {
            q,
            qd,
            tau_ff: [0.0; N_JOINTS],
            width: if open { 0.11 } else { 0.0 },
            spin: 0.0,
        };
        let grasp = w.link_pose(arm.grasp_link) * arm.grasp_offset;
        let ee_v = w.link_velocity(arm.grasp_link, &grasp.translation.vector);
        let was_grasped = w.rock_grasped();
        let start = Instant::now();
        w.step(arm, &servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
        if !open {
            held_wall += start.elapsed().as_secs_f64();
            held_steps += 1;
        }
        if open && ee_at_command.is_none() {
            ee_at_command = Some(ee_v);
        }
        if !open {
            let d = rock_in_grasp(&w, arm) - before;
            let along = d.y.hypot(d.z);
            if along > max_slip {
                max_slip = along;
                slip_vector = d;
            }
            max_shift = max_shift.max(d.x.abs());
            peak_speed = peak_speed.max(ee_v.norm());
        } else if !released && was_grasped && !w.rock_grasped() {
            released = true;
            ee_at_leave = Some(ee_v);
        } else if released && rock_after.is_none() {
            rock_after = Some(w.rock_state().2);
        }
    }
    let ee_leave: Vector3<f64> = ee_at_leave.expect("the rock left the fingers");
    let rock_v = rock_after.expect("rock velocity after release");
    let ee_cmd = ee_at_command.expect("release commanded");
    Swing {
        peak_speed,
        slip: max_slip,
        shift: max_shift,
        slip_vector,
        release_error: (rock_v - ee_leave).norm() / ee_leave.norm(),
        release_error_at_command: (rock_v - ee_cmd).norm() / ee_cmd.norm(),
        wall_per_second: held_wall / (held_steps as f64 * dt),
        wall_per_step: held_wall / held_steps as f64,
    }
}

impl std::fmt::Display for Swing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "grasp speed {:.2} m/s at release, slip along the pads {:.2} mm, between them {:.2} mm, rock vs hand {:.2} % (at the open \
             command {:.2} %), {:.1} us per step, {:.3} s per simulated second",
            self.peak_speed,
            self.slip * 1e3,
            self.shift * 1e3,
            self.release_error * 100.0,
            self.release_error_at_command * 100.0,
            self.wall_per_step * 1e6,
            self.wall_per_second
        )
    }
}
