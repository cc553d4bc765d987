//! The planner's state machine: approach, drag the rock to the table corner, pre-grasp, grasp
//! on the flat faces, lift, load-up, throw, release (follow-through), idle.
//!
//! It runs at the control period `dt`. Every tick it reads the measured arm and rock state
//! (perfect perception, as in the paper) and writes joint set-points for the arm's servo:
//!
//! - Cartesian moves (approach, drag, pre-grasp, grasp, lift) follow a straight line and a
//!   constant-axis rotation with a quintic time scaling, through differential IK
//!   ([`crate::diffik`]): the commanded spatial velocity is the path's plus a correction of the
//!   commanded pose's drift; the joint set-point integrates the QP's joint velocities (Drake's
//!   DifferentialInverseKinematicsIntegrator does the same). The IK of the move's target is the
//!   nominal posture of the null-space term.
//! - Joint moves (to the pre-grasp and the load-up postures) are quintic in joint space, at
//!   most half the velocity and acceleration limits: a large reorientation of the hand is
//!   safer in joint space than through a Cartesian line near the table.
//! - The throw plays the optimised B-spline ([`crate::throw`]); the gripper opens at the
//!   release parameter.
//!
//! Transitions wait for measured conditions: the hand within 3 mm and 0.03 rad of its target
//! (or a timeout), the finger width and force of a grasp, the rock at the corner after the drag,
//! the rock lifted with the hand, the arm at rest at the load-up posture. A failed grasp (the
//! fingers close on nothing or the rock does not come along) is retried once from the
//! pre-grasp (or the drag from the approach), then reported: the machine goes idle with the
//! reason and `failed` set.

#![allow(clippy::needless_range_loop)] // joint j indexes parallel arrays

use models::{Arm, ArmModel, Limits, N_JOINTS, Scene};
use nalgebra::{Isometry3, Matrix6x1, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::bspline::Spline;
use crate::diffik;
use crate::dynamics::Payload;
use crate::ik::{self, Target};
use crate::kinematics::{Kinematics, pose_error};
use crate::task::Geometry;
use crate::throw::{self, Release, Request, Solution};

/// The phases (the `phase` output).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Phase {
    Approach = 0,
    Drag = 1,
    PreGrasp = 2,
    Grasp = 3,
    Lift = 4,
    LoadUp = 5,
    Throw = 6,
    Released = 7,
    Idle = 8,
}

impl Phase {
    /// Every phase in the order a successful run goes through them.
    pub const SEQUENCE: [Phase; 9] = [
        Phase::Approach,
        Phase::Drag,
        Phase::PreGrasp,
        Phase::Grasp,
        Phase::Lift,
        Phase::LoadUp,
        Phase::Throw,
        Phase::Released,
        Phase::Idle,
    ];

    /// The phase's item in the FMU's `Phase` enumeration (items are numbered from 1, in the
    /// order of [`Phase::SEQUENCE`]).
    pub fn item(self) -> i32 {
        self as i32 + 1
    }

    /// What the phase does, as the FMU's enumeration item describes it.
    pub fn description(self) -> &'static str {
        match self {
            Phase::Approach => "Above the rock and down around its rim",
            Phase::Drag => "Drag the rock to the table's corner",
            Phase::PreGrasp => {
                "To the pre-grasp posture above the corner and down to the pre-grasp"
            }
            Phase::Grasp => "Along the bisector and close the fingers on the rock's faces",
            Phase::Lift => "Lift the rock off the table",
            Phase::LoadUp => "To the load-up posture, held there while hold_at_load_up is set",
            Phase::Throw => "The optimised throw, up to the release",
            Phase::Released => "The fingers open: follow-through",
            Phase::Idle => "At rest: after the throw, or having given up",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::Approach => "approach",
            Phase::Drag => "drag",
            Phase::PreGrasp => "pre-grasp",
            Phase::Grasp => "grasp",
            Phase::Lift => "lift",
            Phase::LoadUp => "load-up",
            Phase::Throw => "throw",
            Phase::Released => "released",
            Phase::Idle => "idle",
        }
    }
}

/// What the planner is asked to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub model: ArmModel,
    /// The throw (its `q_load` is the load-up posture).
    pub throw: Request,
    /// Control period (s).
    pub dt: f64,
    /// Cartesian speed of the pick moves (m/s) and their rotation speed (rad/s).
    pub move_speed: f64,
    pub turn_speed: f64,
    /// Grip force of the grasps (N).
    pub grip_force: f64,
    /// Clearance of the pre-grasp poses and the lift height (m).
    pub clearance: f64,
    /// Send the inverse-dynamics torques of the commanded motion (gravity excluded) as the
    /// servo's feed-forward.
    pub feedforward: bool,
    /// Wait at rest at the load-up posture instead of throwing (a sweep saves the state
    /// there and branches every throw from it); clearing it lets the throw start.
    pub hold_at_load_up: bool,
}

impl Config {
    pub fn new(model: ArmModel, throw: Request) -> Config {
        Config {
            model,
            throw,
            dt: 1e-3,
            move_speed: 0.15,
            turn_speed: 1.0,
            grip_force: 40.0,
            clearance: 0.1,
            feedforward: true,
            hold_at_load_up: false,
        }
    }
}

/// Measured state the planner reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    pub q: [f64; N_JOINTS],
    pub qd: [f64; N_JOINTS],
    pub width: f64,
    pub force: f64,
    pub rock_p: Vector3<f64>,
    pub rock_quat: UnitQuaternion<f64>,
    pub rock_v: Vector3<f64>,
}

/// Set-points the planner writes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Commands {
    pub q: [f64; N_JOINTS],
    pub qd: [f64; N_JOINTS],
    pub tau_ff: [f64; N_JOINTS],
    pub width: f64,
    pub force_limit: f64,
    /// The spinner's disc speed relative to its finger (rad/s; a hand without one: 0).
    pub spin: f64,
}

/// A logged event (phase change, failure, re-plan).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub time: f64,
    pub phase: Phase,
    pub message: String,
}

/// The throw the machine will play.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThrowPlan {
    pub ok: bool,
    pub solution: Solution,
    /// Largest feasible release speed for this release point (the requested speed when ok).
    pub max_speed: f64,
    /// Why not ok.
    pub reason: Option<String>,
    /// Rock offset from the grasp point the plan was made for (grasp frame).
    pub tool: Vector3<f64>,
    /// Largest |tau| / effort along the throw (inverse dynamics with gravity and the rock).
    pub max_torque_ratio: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Motion {
    Hold,
    Cartesian {
        from: Isometry3<f64>,
        to: Isometry3<f64>,
        t0: f64,
        duration: f64,
        nominal: [f64; N_JOINTS],
    },
    Joint {
        from: [f64; N_JOINTS],
        to: [f64; N_JOINTS],
        t0: f64,
        duration: f64,
    },
    Throw {
        t0: f64,
    },
}

/// Quintic time scaling: s, ds/dtau, d2s/dtau2, for tau in [0, 1].
fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    (
        t * t * t * (10.0 - 15.0 * t + 6.0 * t * t),
        30.0 * t * t * (1.0 - t) * (1.0 - t),
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    )
}

/// Peak of ds/dtau and of d2s/dtau2 of the quintic.
const QUINTIC_PEAK_VELOCITY: f64 = 1.875;
const QUINTIC_PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;

/// The thresholds the phase transitions test, with their units. Finger widths are measured
/// against the rock: its diameter in the rim grip of the drag, its thickness in the face grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// A Cartesian target is reached within this hand position (m) and orientation (rad).
    pub reach_position: f64,
    pub reach_angle: f64,
    /// A joint target is reached within this joint position (rad), at rest below this joint
    /// speed (rad/s).
    pub reach_joint: f64,
    pub rest_joint_speed: f64,
    /// Time a move may take beyond its plan before it counts as failed (s).
    pub settle_timeout: f64,
    /// Time a grip (the drag's rim, the grasp's faces) may take to hold (s).
    pub grip_timeout: f64,
    /// Time the fingers may take to open off the rim at the corner (s).
    pub open_timeout: f64,
    /// The rock is at the corner within this horizontal distance (m) and height (m) of its
    /// target.
    pub corner: f64,
    pub corner_height: f64,
    /// Finger opening over the rim for the approach, above the diameter (m).
    pub rim_clearance: f64,
    /// The drag's squeeze: the fingers commanded this far inside the diameter (m).
    pub rim_squeeze: f64,
    /// Finger opening over the faces for the pre-grasp, above the thickness (m).
    pub face_clearance: f64,
    /// A grip closed on nothing: the width this far below the diameter (drag) or the
    /// thickness (grasp) (m).
    pub rim_missed: f64,
    pub face_missed: f64,
    /// A grip holds: the fingers still, the width at most this above the diameter or the
    /// thickness (m), and the force at least `grip_force_share` of the commanded limit (1).
    pub rim_held: f64,
    pub face_held: f64,
    pub grip_force_share: f64,
    /// The fingers are off the rim at the corner: the width this far above the diameter (m).
    pub rim_opened: f64,
    /// After the lift the rock is lifted when this share of the clearance above the table
    /// (1), held when within `in_hand` of the grasp frame (m), and left on the table when still
    /// within `left_on_table` of its corner target (m).
    pub lifted_share: f64,
    pub in_hand: f64,
    pub left_on_table: f64,
    /// The fingers count as still once their width has stayed within this band (m) for
    /// `fingers_still_time` (s). Not a per-step rate: squeezing the 0.25 kg puck at 40 N, the
    /// contacts chatter by +-5 um at the 1 ms step (3 um per step on average, for seconds),
    /// which a rate test of 2 um per step took for motion until the grasp timed out and was
    /// retried (seen in libcosim's run of rockskip.ssp). Since the fingers close at their
    /// speed limit the squeezed puck's width also wanders by +-30 um over 0.1-0.2 s (the
    /// stone rocking on the table corner under the squeeze, seen through fmpy: a 20 um band
    /// timed the first grasp out), hence 0.1 mm; a closing finger (0.42 mm per control
    /// period at the speed limit) still leaves the band within a period.
    pub fingers_still_band: f64,
    pub fingers_still_time: f64,
    /// Seating (a hand with a back stop): the fingers opened to a cage this much wider than
    /// the stone (m; between the spinner's discs where the hand has them), in which it slides onto the back stop without squeeze and without room
    /// to tumble (a grip merely relaxed below the stone's weight lets a light stone knock the
    /// fingers open: the default 55 g stone at 0.13 N fell out); the stone counts as seated once
    /// within `seated` of the seat (m) for `seated_time` (s), and must be within `seat_timeout`
    /// (s) of opening.
    pub seat_gap: f64,
    pub seated: f64,
    pub seated_time: f64,
    pub seat_timeout: f64,
}

/// The planner's tolerances.
pub const TOLERANCES: Tolerances = Tolerances {
    reach_position: 3e-3,
    reach_angle: 0.03,
    reach_joint: 0.01,
    rest_joint_speed: 0.05,
    settle_timeout: 2.0,
    grip_timeout: 2.0,
    open_timeout: 1.0,
    corner: 5e-3,
    corner_height: 3e-3,
    rim_clearance: 0.02,
    rim_squeeze: 0.01,
    face_clearance: 0.035,
    rim_missed: 0.005,
    face_missed: 0.004,
    rim_held: 0.004,
    face_held: 0.003,
    grip_force_share: 0.5,
    rim_opened: 0.015,
    lifted_share: 0.5,
    in_hand: 0.05,
    left_on_table: 0.03,
    fingers_still_band: 1e-4,
    fingers_still_time: 0.05,
    seat_gap: 1e-3,
    seated: 2e-3,
    seated_time: 0.05,
    seat_timeout: 1.5,
};

/// Where a phase is: the move it is making or the condition it waits for, one enumeration
/// per phase (a step of one phase cannot stand for another's). Every phase begins at its
/// `Start` ([`Step::start`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum Step {
    Approach(ApproachStep),
    Drag(DragStep),
    PreGrasp(PreGraspStep),
    Grasp(GraspStep),
    Lift(LiftStep),
    LoadUp(LoadUpStep),
    /// Throw, Released and Idle have no steps.
    None,
}

impl Step {
    /// The first step of `phase`.
    fn start(phase: Phase) -> Step {
        match phase {
            Phase::Approach => Step::Approach(ApproachStep::Start),
            Phase::Drag => Step::Drag(DragStep::Start),
            Phase::PreGrasp => Step::PreGrasp(PreGraspStep::Start),
            Phase::Grasp => Step::Grasp(GraspStep::Start),
            Phase::Lift => Step::Lift(LiftStep::Start),
            Phase::LoadUp => Step::LoadUp(LoadUpStep::Start),
            Phase::Throw | Phase::Released | Phase::Idle => Step::None,
        }
    }
}

/// Approach: the phase entered, moving above the rock's rim, moving down around it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum ApproachStep {
    Start,
    AboveRim,
    DownToRim,
}

/// Drag: the phase entered, squeezing the rim (waiting for the grip), sliding the rock to
/// the corner, opening the fingers off the rim, lifting the hand off the rock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum DragStep {
    Start,
    Gripping,
    Sliding,
    Opening,
    Clearing,
}

/// Pre-grasp: the phase entered, the joint move above the pre-grasp pose, down to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum PreGraspStep {
    Start,
    High,
    Down,
}

/// Grasp: the phase entered, in along the bisector, closing on the faces (waiting for the
/// grip).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum GraspStep {
    Start,
    In,
    Closing,
}

/// Lift: the phase entered, its one move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum LiftStep {
    Start,
    Moving,
}

/// Load-up: the phase entered, seating the stone on a hand's back stop ([`SeatStep`]), the
/// move to the throw's start posture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum LoadUpStep {
    Start,
    Seat(SeatStep),
    Moving,
}

/// Seating the stone on the back stop, a machine of its own inside the load-up: to the
/// seating posture (the approach pointing up), the fingers opened to a cage while the stone
/// slides onto the back stop (`since`: when it came within `seated` of the seat), squeezing
/// the seated stone again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum SeatStep {
    ToPosture,
    Caged { since: Option<f64> },
    Squeezing,
}

/// Each phase's step is a [`Step`] of that phase.
macro_rules! steps_of_phases {
    ($($phase:ident: $step:ty),*) => {
        $(impl From<$step> for Step {
            fn from(s: $step) -> Step {
                Step::$phase(s)
            }
        })*
    };
}
steps_of_phases!(
    Approach: ApproachStep,
    Drag: DragStep,
    PreGrasp: PreGraspStep,
    Grasp: GraspStep,
    Lift: LiftStep,
    LoadUp: LoadUpStep
);

/// The refusal of a step that is not of the phase handling it (a fault of the machine, not
/// of the run: reported and the machine goes idle, never taken for another step).
fn wrong_step(phase: Phase, step: Step) -> String {
    format!("internal: step {step:?} in phase {}", phase.name())
}

/// Gain of the drift correction of the Cartesian moves (1/s).
const POSE_GAIN: f64 = 10.0;

/// The state machine.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Machine {
    pub cfg: Config,
    kin: Kinematics,
    limits: [Limits; N_JOINTS],
    pub geometry: Geometry,
    pub plan: ThrowPlan,
    phase: Phase,
    step: Step,
    motion: Motion,
    cmd: Commands,
    /// When the current step began (s).
    step_t0: f64,
    started: bool,
    /// Failed grasp attempts (a grasp is retried once).
    pub attempts: u32,
    pub events: Vec<Event>,
    pub failure: Option<String>,
    /// Time of the release (the gripper opened), once it happened.
    pub release_time: Option<f64>,
    /// Where the drag goes (horizontal unit vector), fixed at the approach.
    drag_dir: Vector3<f64>,
    width_open: f64,
    /// The width the fingers have stayed near since `width_still_since`.
    width_still_at: f64,
    width_still_since: f64,
    rock_mass: f64,
    /// The rock held in the grasp (for the feed-forward), from the grasp to the release.
    payload: Option<Payload>,
    /// The rock as the current plan holds it (nominal until the lift measures it).
    held: HeldRock,
    /// At rest at the load-up posture, waiting (`hold_at_load_up`).
    loaded: bool,
    /// The stone is seated and the spinner follows the plan (`cmd.spin`).
    spinning: bool,
    /// The posture the stone is seated in, for a hand with a back stop (`None`: no seating).
    seat_posture: Option<[f64; N_JOINTS]>,
}

/// Where a hand with a back stop seats the stone: the load-up posture with the wrist's
/// pitch (joint 6, which at the load-up turns the approach in the vertical plane of the
/// throw) turned, within its limits, to point the approach as nearly straight up as it goes
/// (sampled every 0.01 rad, then the best refined by a golden-section search); `None` when the
/// approach cannot come within 18 deg of vertical there.
pub fn seat_posture(kin: &Kinematics, q_load: &[f64; N_JOINTS]) -> Option<[f64; N_JOINTS]> {
    let up = |q6: f64| {
        let mut q = *q_load;
        q[WRIST_PITCH] = q6;
        kin.grasp_pose(&q).rotation * Vector3::y()
    };
    let limits = kin.arm.arm_limits()[WRIST_PITCH];
    let (lo, hi) = (limits.lower + 0.05, limits.upper - 0.05);
    let n = ((hi - lo) / 0.01).ceil() as usize;
    let best = (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .max_by(|a, b| up(*a).z.total_cmp(&up(*b).z))?;
    let (mut a, mut b) = ((best - 0.01).max(lo), (best + 0.01).min(hi));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..40 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if up(c).z > up(d).z {
            b = d;
        } else {
            a = c;
        }
    }
    let q6 = 0.5 * (a + b);
    (up(q6).z >= 0.95).then(|| {
        let mut q = *q_load;
        q[WRIST_PITCH] = q6;
        q
    })
}

/// Joint 6, the wrist's pitch (index into the arm's joints).
const WRIST_PITCH: usize = 5;

impl Machine {
    /// Loads the arm, checks the task's poses, plans the throw (and, when it is infeasible,
    /// finds the largest feasible speed for the release point).
    pub fn new(scene: &Scene, cfg: Config, q0: [f64; N_JOINTS]) -> Result<Machine, String> {
        if !(cfg.dt > 0.0 && cfg.dt <= 0.01) {
            return Err(format!("control period {} s outside (0, 0.01] s", cfg.dt));
        }
        let mut cfg = cfg;
        if cfg.throw.keep_out.is_none() {
            // keep the swing away from the table
            cfg.throw.keep_out = Some(Geometry::new(scene).keep_out(scene));
        }
        let arm = Arm::load(scene, Some(cfg.model)).map_err(|e| e.to_string())?;
        let kin = Kinematics::new(arm);
        let limits = kin.arm.arm_limits();
        let geometry = Geometry::new(scene);
        let (held, seat) = throw_grasp(&kin, scene, &cfg.throw.q_load);
        let plan = plan_throw(&kin, &for_hand(&kin, &cfg.throw), &held, None, true);
        let held_now = held;
        let width_open = kin.arm.robot.joints[kin.arm.finger_joints[0]].limits.upper
            + kin.arm.robot.joints[kin.arm.finger_joints[1]].limits.upper;
        let mut m = Machine {
            cmd: Commands {
                q: q0,
                qd: [0.0; N_JOINTS],
                tau_ff: [0.0; N_JOINTS],
                width: width_open,
                force_limit: cfg.grip_force,
                spin: 0.0,
            },
            cfg,
            kin,
            limits,
            geometry,
            plan,
            phase: Phase::Approach,
            step: Step::start(Phase::Approach),
            motion: Motion::Hold,
            step_t0: 0.0,
            started: false,
            attempts: 0,
            events: Vec::new(),
            failure: None,
            release_time: None,
            drag_dir: Vector3::x(),
            width_open,
            width_still_at: 0.0,
            width_still_since: 0.0,
            rock_mass: scene.rock.mass,
            seat_posture: seat,
            payload: None,
            held: held_now,
            loaded: false,
            spinning: false,
        };
        let msg = if m.plan.ok {
            format!(
                "throw planned: {:.3} s, release at {:.3} m/s, torques up to {:.0} % of the efforts",
                m.plan.solution.duration,
                m.plan.solution.release_v.norm(),
                100.0 * m.plan.max_torque_ratio
            )
        } else {
            format!(
                "throw infeasible: {}; the arm will pick the rock and stop at the load-up",
                m.plan.reason.clone().unwrap_or_default()
            )
        };
        m.log(0.0, msg);
        Ok(m)
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn commands(&self) -> &Commands {
        &self.cmd
    }

    /// The held rock the servo's feed-forward carries (grasp frame), from the grasp to the
    /// release.
    pub fn payload(&self) -> Option<&Payload> {
        self.payload.as_ref()
    }

    /// The arm's kinematics the machine plans with (the grasp frame of its hand).
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The planned release time (absolute), once the throw started.
    pub fn planned_release_time(&self) -> Option<f64> {
        match self.motion {
            Motion::Throw { t0 } => {
                Some(t0 + self.cfg.throw.release_s * self.plan.solution.duration)
            }
            _ => self.release_time,
        }
    }

    fn log(&mut self, time: f64, message: String) {
        self.events.push(Event {
            time,
            phase: self.phase,
            message,
        });
    }

    fn enter(&mut self, time: f64, phase: Phase) {
        self.phase = phase;
        self.step = Step::start(phase);
        self.step_t0 = time;
        self.log(time, format!("enter {}", phase.name()));
    }

    /// Goes on to `step` of the current phase.
    fn go(&mut self, time: f64, step: impl Into<Step>) {
        self.step = step.into();
        self.step_t0 = time;
    }

    /// A failed grasp or drag: retry once from `retry`, then report and go idle.
    fn fail(&mut self, time: f64, reason: String, retry: Option<Phase>) {
        self.attempts += 1;
        match retry {
            Some(phase) if self.attempts <= 1 => {
                self.log(time, format!("{reason}; retrying from {}", phase.name()));
                self.cmd.width = self.width_open;
                self.enter(time, phase);
            }
            _ => self.give_up(time, reason),
        }
    }

    fn give_up(&mut self, time: f64, reason: String) {
        self.payload = None;
        self.log(time, format!("failed: {reason}"));
        self.failure = Some(reason);
        self.motion = Motion::Hold;
        self.cmd.qd = [0.0; N_JOINTS];
        self.enter(time, Phase::Idle);
    }

    /// Starts a Cartesian move of the grasp frame from the commanded pose to `to`.
    fn move_to(&mut self, time: f64, to: Isometry3<f64>) -> Result<(), String> {
        let from = self.kin.grasp_pose(&self.cmd.q);
        // the IK of the target is the null-space posture of the move
        let nominal = self.ik(to)?;
        let dist = (to.translation.vector - from.translation.vector).norm();
        let angle = (to.rotation * from.rotation.inverse()).angle();
        let duration = (QUINTIC_PEAK_VELOCITY
            * (dist / self.cfg.move_speed).max(angle / self.cfg.turn_speed))
        .max(0.2);
        self.motion = Motion::Cartesian {
            from,
            to,
            t0: time,
            duration,
            nominal,
        };
        Ok(())
    }

    /// Starts a joint-space move to `to` at no more than half the limits.
    fn joint_to(&mut self, time: f64, to: [f64; N_JOINTS]) {
        let from = self.cmd.q;
        let mut duration: f64 = 0.3;
        for j in 0..N_JOINTS {
            let d = (to[j] - from[j]).abs();
            let l = &self.limits[j];
            duration = duration.max(QUINTIC_PEAK_VELOCITY * d / (0.5 * l.velocity));
            if let Some(a) = l.acceleration {
                duration = duration.max((QUINTIC_PEAK_ACCELERATION * d / (0.5 * a)).sqrt());
            }
        }
        self.motion = Motion::Joint {
            from,
            to,
            t0: time,
            duration,
        };
    }

    /// IK of a pose near the commanded posture.
    fn ik(&self, pose: Isometry3<f64>) -> Result<[f64; N_JOINTS], String> {
        let sol = ik::solve_seeded(
            &self.kin,
            &Target {
                pose,
                rotation_weight: 0.3,
                free_roll: false,
            },
            &self.cmd.q,
        );
        if sol.converged() {
            Ok(sol.q)
        } else {
            Err(format!(
                "pose {:?} unreachable (IK error {:.1} mm, {:.3} rad)",
                pose.translation.vector.as_slice(),
                sol.position_error * 1e3,
                sol.rotation_error
            ))
        }
    }

    /// Whether the current move is over and the measured hand (or arm) is at its target.
    fn arrived(&self, time: f64, inp: &Inputs) -> Arrival {
        let (end, target_q, target_pose) = match &self.motion {
            Motion::Hold => return Arrival::Yes,
            Motion::Cartesian {
                t0, duration, to, ..
            } => (t0 + duration, None, Some(*to)),
            Motion::Joint {
                t0, duration, to, ..
            } => (t0 + duration, Some(*to), None),
            Motion::Throw { .. } => return Arrival::NotYet,
        };
        if time < end {
            return Arrival::NotYet;
        }
        let ok = if let Some(pose) = target_pose {
            let e = pose_error(&self.kin.grasp_pose(&inp.q), &pose);
            e.fixed_rows::<3>(3).norm() < TOLERANCES.reach_position
                && e.fixed_rows::<3>(0).norm() < TOLERANCES.reach_angle
        } else {
            let q = target_q.expect("joint target");
            (0..N_JOINTS).all(|j| {
                (inp.q[j] - q[j]).abs() < TOLERANCES.reach_joint
                    && inp.qd[j].abs() < TOLERANCES.rest_joint_speed
            })
        };
        if ok {
            Arrival::Yes
        } else if time > end + TOLERANCES.settle_timeout {
            Arrival::TimedOut
        } else {
            Arrival::NotYet
        }
    }

    /// Advances the set-points by one control period from the measured state at `time`.
    pub fn tick(&mut self, time: f64, inp: &Inputs) -> &Commands {
        if !self.started {
            self.started = true;
            self.cmd.q = inp.q;
            self.width_still_at = inp.width;
            self.enter(time, Phase::Approach);
        }
        if let Err(reason) = self.logic(time, inp) {
            self.give_up(time, reason);
        }
        self.follow(time, inp);
        &self.cmd
    }

    /// Starts timing the fingers' stillness from `width` at `time` (the fingers were just
    /// commanded to close, or left the band of [`Tolerances::fingers_still_band`]).
    fn watch_fingers(&mut self, time: f64, width: f64) {
        self.width_still_at = width;
        self.width_still_since = time;
    }

    /// The measured rock's centre in the grasp frame (m).
    fn rock_in_hand(&self, inp: &Inputs) -> Vector3<f64> {
        self.kin
            .grasp_pose(&inp.q)
            .inverse_transform_point(&inp.rock_p.into())
            .coords
    }

    /// Whether the measured finger width has stayed within the band for the time of
    /// [`Tolerances::fingers_still_band`].
    fn fingers_still(&mut self, time: f64, inp: &Inputs) -> bool {
        if (inp.width - self.width_still_at).abs() > TOLERANCES.fingers_still_band {
            self.watch_fingers(time, inp.width);
        }
        time - self.width_still_since >= TOLERANCES.fingers_still_time
    }

    /// The phase logic: starts moves, checks conditions, changes phases; one handler per
    /// phase, each a match on its [`Step`].
    fn logic(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        match self.phase {
            Phase::Approach => self.approach(t, inp),
            Phase::Drag => self.drag(t, inp),
            Phase::PreGrasp => self.pre_grasp(t, inp),
            Phase::Grasp => self.grasp(t, inp),
            Phase::Lift => self.lift(t, inp),
            Phase::LoadUp => self.load_up(t, inp),
            Phase::Throw => {
                self.throw(t, inp);
                Ok(())
            }
            Phase::Released => {
                self.released(t);
                Ok(())
            }
            Phase::Idle => Ok(()),
        }
    }

    /// A move straight up by the clearance from the commanded hand pose.
    fn move_up(&mut self, t: f64) -> Result<(), String> {
        let hand = self.kin.grasp_pose(&self.cmd.q);
        let up = Vector3::z() * self.cfg.clearance;
        self.move_to(
            t,
            Isometry3::from_parts((hand.translation.vector + up).into(), hand.rotation),
        )
    }

    /// Approach: above the rock, then down around its rim.
    fn approach(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        let tol = &TOLERANCES;
        let Step::Approach(step) = self.step else {
            return Err(wrong_step(self.phase, self.step));
        };
        match step {
            ApproachStep::Start => {
                if self.arrived(t, inp) == Arrival::NotYet {
                    return Ok(()); // a retry waits for the hand to back off
                }
                let g = &self.geometry;
                let rock = inp.rock_p;
                let d = (g.rock_target - rock).xy();
                if d.norm() < tol.corner {
                    // already at the corner
                    self.enter(t, Phase::PreGrasp);
                    return Ok(());
                }
                let d = d.normalize();
                self.drag_dir = Vector3::new(d.x, d.y, 0.0);
                self.cmd.width = 2.0 * g.rock_radius + tol.rim_clearance;
                let rim = g.rim_grasp(&rock, &self.drag_dir);
                let up = Vector3::z() * self.cfg.clearance;
                self.move_to(
                    t,
                    Isometry3::from_parts((rim.translation.vector + up).into(), rim.rotation),
                )?;
                self.go(t, ApproachStep::AboveRim);
            }
            ApproachStep::AboveRim => match self.arrived(t, inp) {
                Arrival::Yes => {
                    let rim = self.geometry.rim_grasp(&inp.rock_p, &self.drag_dir);
                    self.move_to(t, rim)?;
                    self.go(t, ApproachStep::DownToRim);
                }
                Arrival::TimedOut => {
                    return Err("approach: hand did not reach above the rock".into());
                }
                Arrival::NotYet => {}
            },
            ApproachStep::DownToRim => match self.arrived(t, inp) {
                Arrival::Yes => self.enter(t, Phase::Drag),
                Arrival::TimedOut => {
                    return Err("approach: hand did not reach the rock's rim".into());
                }
                Arrival::NotYet => {}
            },
        }
        Ok(())
    }

    /// Drag: squeeze the rim, slide to the corner, let go, lift the hand.
    fn drag(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        let tol = &TOLERANCES;
        let diameter = 2.0 * self.geometry.rock_radius;
        let Step::Drag(step) = self.step else {
            return Err(wrong_step(self.phase, self.step));
        };
        match step {
            DragStep::Start => {
                self.cmd.width = diameter - tol.rim_squeeze;
                self.cmd.force_limit = self.cfg.grip_force;
                self.watch_fingers(t, inp.width);
                self.go(t, DragStep::Gripping);
            }
            DragStep::Gripping => {
                let still = self.fingers_still(t, inp);
                if inp.width < diameter - tol.rim_missed {
                    self.fail(
                        t,
                        format!(
                            "drag: fingers closed on nothing (width {:.1} mm)",
                            inp.width * 1e3
                        ),
                        Some(Phase::Approach),
                    );
                } else if still
                    && inp.width < diameter + tol.rim_held
                    && inp.force > tol.grip_force_share * self.cmd.force_limit
                {
                    let g = &self.geometry;
                    let target = g.rim_grasp(&g.rock_target, &self.drag_dir);
                    self.move_to(t, target)?;
                    self.go(t, DragStep::Sliding);
                } else if t - self.step_t0 > tol.grip_timeout {
                    self.fail(
                        t,
                        format!(
                            "drag: no grip on the rim (width {:.1} mm, force {:.1} N)",
                            inp.width * 1e3,
                            inp.force
                        ),
                        Some(Phase::Approach),
                    );
                }
            }
            DragStep::Sliding => match self.arrived(t, inp) {
                Arrival::Yes => {
                    self.cmd.width = diameter + tol.rim_clearance;
                    self.go(t, DragStep::Opening);
                }
                Arrival::TimedOut => return Err("drag: hand did not reach the corner".into()),
                Arrival::NotYet => {}
            },
            DragStep::Opening => {
                if inp.width >= diameter + tol.rim_opened || t - self.step_t0 > tol.open_timeout {
                    self.move_up(t)?;
                    self.go(t, DragStep::Clearing);
                }
            }
            DragStep::Clearing => match self.arrived(t, inp) {
                Arrival::Yes => {
                    let target = self.geometry.rock_target;
                    let off = (inp.rock_p - target).xy().norm();
                    let dz = (inp.rock_p.z - target.z).abs();
                    if off < tol.corner && dz < tol.corner_height {
                        self.log(t, format!("rock at the corner ({:.1} mm off)", off * 1e3));
                        self.enter(t, Phase::PreGrasp);
                    } else if dz < tol.corner_height {
                        self.fail(
                            t,
                            format!("drag: rock {:.1} mm from the corner", off * 1e3),
                            Some(Phase::Approach),
                        );
                    } else {
                        return Err(format!(
                            "drag: rock left the table (z {:.3} m)",
                            inp.rock_p.z
                        ));
                    }
                }
                Arrival::TimedOut => return Err("drag: hand did not lift".into()),
                Arrival::NotYet => {}
            },
        }
        Ok(())
    }

    /// Pre-grasp: outside the corner, above, then down to the rock's height.
    fn pre_grasp(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        let tol = &TOLERANCES;
        let g = self.geometry.clone();
        let Step::PreGrasp(step) = self.step else {
            return Err(wrong_step(self.phase, self.step));
        };
        match step {
            PreGraspStep::Start => {
                if self.arrived(t, inp) == Arrival::NotYet {
                    return Ok(()); // a retry waits for the hand to back off
                }
                if (inp.rock_p - g.rock_target).xy().norm() > tol.corner {
                    // the rock is not (or no longer) at the corner: drag it there first
                    self.log(t, "rock not at the corner".into());
                    self.enter(t, Phase::Approach);
                    return Ok(());
                }
                let grasp = g.face_grasp(&inp.rock_p);
                let pre = grasp.translation.vector + self.cfg.clearance * g.outward;
                self.cmd.width = g.rock_thickness + tol.face_clearance;
                let up = Vector3::z() * self.cfg.clearance;
                let high = self.ik(Isometry3::from_parts((pre + up).into(), grasp.rotation))?;
                self.joint_to(t, high);
                self.go(t, PreGraspStep::High);
            }
            PreGraspStep::High => match self.arrived(t, inp) {
                Arrival::Yes => {
                    let grasp = g.face_grasp(&inp.rock_p);
                    let pre = grasp.translation.vector + self.cfg.clearance * g.outward;
                    self.move_to(t, Isometry3::from_parts(pre.into(), grasp.rotation))?;
                    self.go(t, PreGraspStep::Down);
                }
                Arrival::TimedOut => {
                    return Err("pre-grasp: arm did not reach the pre-grasp posture".into());
                }
                Arrival::NotYet => {}
            },
            PreGraspStep::Down => match self.arrived(t, inp) {
                Arrival::Yes => self.enter(t, Phase::Grasp),
                Arrival::TimedOut => {
                    return Err("pre-grasp: hand did not reach the pre-grasp pose".into());
                }
                Arrival::NotYet => {}
            },
        }
        Ok(())
    }

    /// Grasp: in along the bisector, close on the flat faces.
    fn grasp(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        let tol = &TOLERANCES;
        let Step::Grasp(step) = self.step else {
            return Err(wrong_step(self.phase, self.step));
        };
        match step {
            GraspStep::Start => {
                let grasp = self.geometry.face_grasp(&inp.rock_p);
                self.move_to(t, grasp)?;
                self.go(t, GraspStep::In);
            }
            GraspStep::In => match self.arrived(t, inp) {
                Arrival::Yes => {
                    self.cmd.width = 0.0;
                    self.cmd.force_limit = self.cfg.grip_force;
                    self.watch_fingers(t, inp.width);
                    self.go(t, GraspStep::Closing);
                }
                Arrival::TimedOut => return Err("grasp: hand did not reach the grasp pose".into()),
                Arrival::NotYet => {}
            },
            GraspStep::Closing => {
                let still = self.fingers_still(t, inp);
                let th = self.geometry.rock_thickness;
                if inp.width < th - tol.face_missed {
                    self.back_off_and_retry(
                        t,
                        format!(
                            "grasp: fingers closed on nothing (width {:.1} mm)",
                            inp.width * 1e3
                        ),
                    )?;
                } else if still
                    && inp.width < th + tol.face_held
                    && inp.force > tol.grip_force_share * self.cmd.force_limit
                {
                    self.log(
                        t,
                        format!(
                            "grasped: width {:.1} mm, force {:.1} N",
                            inp.width * 1e3,
                            inp.force
                        ),
                    );
                    let com = self.rock_in_hand(inp);
                    let g = &self.geometry;
                    self.payload = Some(Payload::disc(
                        self.rock_mass,
                        g.rock_radius,
                        g.rock_thickness,
                        com,
                    ));
                    self.enter(t, Phase::Lift);
                } else if t - self.step_t0 > tol.grip_timeout {
                    self.back_off_and_retry(
                        t,
                        format!(
                            "grasp: fingers did not close on the rock (width {:.1} mm, force {:.1} N)",
                            inp.width * 1e3,
                            inp.force
                        ),
                    )?;
                }
            }
        }
        Ok(())
    }

    /// Lift: straight up; the rock must come along.
    fn lift(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        let tol = &TOLERANCES;
        let Step::Lift(step) = self.step else {
            return Err(wrong_step(self.phase, self.step));
        };
        match step {
            LiftStep::Start => {
                self.move_up(t)?;
                self.go(t, LiftStep::Moving);
            }
            LiftStep::Moving => match self.arrived(t, inp) {
                Arrival::Yes => {
                    let g = &self.geometry;
                    let offset = self.rock_in_hand(inp);
                    let lifted = inp.rock_p.z > g.table_top + tol.lifted_share * self.cfg.clearance;
                    if lifted && offset.norm() < tol.in_hand {
                        self.log(
                            t,
                            format!(
                                "lifted; rock at {:?} mm in the grasp frame",
                                (offset * 1e3).map(|v| v.round()).as_slice()
                            ),
                        );
                        // re-plan for the measured rock offset (warm start from the first plan),
                        // unless the stone is seated on a back stop first (re-planned there)
                        if self.seat_posture.is_none() {
                            self.replan(t, offset);
                        }
                        self.enter(t, Phase::LoadUp);
                    } else if (inp.rock_p - g.rock_target).norm() < tol.left_on_table {
                        self.back_off_and_retry(t, "lift: the rock stayed on the table".into())?;
                    } else {
                        return Err(format!("lift: rock lost (at {:?})", inp.rock_p.as_slice()));
                    }
                }
                Arrival::TimedOut => return Err("lift: hand did not reach the lift pose".into()),
                Arrival::NotYet => {}
            },
        }
        Ok(())
    }

    /// Load-up: to the throw's start posture, at rest, seating the stone on the way for a
    /// hand with a back stop; then the throw (or a hold, or idle when no throw is feasible).
    fn load_up(&mut self, t: f64, inp: &Inputs) -> Result<(), String> {
        let Step::LoadUp(step) = self.step else {
            return Err(wrong_step(self.phase, self.step));
        };
        match step {
            LoadUpStep::Start => match self.seat_posture {
                Some(q) => {
                    self.joint_to(t, q);
                    self.go(t, LoadUpStep::Seat(SeatStep::ToPosture));
                }
                None => {
                    self.joint_to(t, self.cfg.throw.q_load);
                    self.go(t, LoadUpStep::Moving);
                }
            },
            LoadUpStep::Seat(seat) => self.seat(t, inp, seat)?,
            LoadUpStep::Moving => match self.arrived(t, inp) {
                Arrival::Yes if self.cfg.hold_at_load_up => {
                    if !self.loaded {
                        self.loaded = true;
                        self.motion = Motion::Hold;
                        self.log(t, "at the load-up posture; holding".into());
                    }
                }
                Arrival::Yes => {
                    self.loaded = false;
                    if self.plan.ok {
                        self.motion = Motion::Throw { t0: t };
                        self.enter(t, Phase::Throw);
                    } else {
                        let reason = format!(
                            "no throw: {} (largest feasible speed {:.2} m/s)",
                            self.plan.reason.clone().unwrap_or_default(),
                            self.plan.max_speed
                        );
                        self.log(t, reason);
                        self.motion = Motion::Hold;
                        self.enter(t, Phase::Idle);
                    }
                }
                Arrival::TimedOut => {
                    return Err("load-up: arm did not come to rest at the load-up posture".into());
                }
                Arrival::NotYet => {}
            },
        }
        Ok(())
    }

    /// Seating, the load-up's sub-machine for a hand with a back stop: to the seating
    /// posture, the fingers opened to a cage until the stone has rested on the back stop for
    /// `seated_time`, then squeezed again, re-planned for where it sits and spun up on the way
    /// to the load-up posture.
    fn seat(&mut self, t: f64, inp: &Inputs, step: SeatStep) -> Result<(), String> {
        let tol = &TOLERANCES;
        match step {
            SeatStep::ToPosture => match self.arrived(t, inp) {
                Arrival::Yes => {
                    // the gap between the spinner's discs, where the hand has them
                    let proud = self.kin.arm.hand.spinner().map_or(0.0, |s| s.proud);
                    let cage = self.geometry.rock_thickness + tol.seat_gap + 2.0 * proud;
                    self.cmd.width = cage;
                    self.log(
                        t,
                        format!("seating: approach up, fingers open to {:.1} mm", cage * 1e3),
                    );
                    self.go(t, LoadUpStep::Seat(SeatStep::Caged { since: None }));
                }
                Arrival::TimedOut => {
                    return Err("load-up: arm did not reach the seating posture".into());
                }
                Arrival::NotYet => {}
            },
            SeatStep::Caged { since } => {
                let seat = self.held.tool.y;
                let offset = self.rock_in_hand(inp);
                if (offset.y - seat).abs() <= tol.seated {
                    let since = since.unwrap_or(t);
                    if t - since >= tol.seated_time {
                        self.cmd.width = 0.0;
                        self.go(t, LoadUpStep::Seat(SeatStep::Squeezing));
                    } else {
                        // the same step, its clock (the step's start) kept
                        self.step = LoadUpStep::Seat(SeatStep::Caged { since: Some(since) }).into();
                    }
                } else {
                    self.step = LoadUpStep::Seat(SeatStep::Caged { since: None }).into();
                    if t - self.step_t0 > tol.seat_timeout {
                        self.cmd.width = 0.0;
                        return Err(format!(
                            "seating: the stone did not reach the back stop ({:.1} mm along the approach, the seat at {:.1} mm)",
                            offset.y * 1e3,
                            seat * 1e3
                        ));
                    }
                }
            }
            SeatStep::Squeezing => {
                if t - self.step_t0 >= tol.fingers_still_time * 4.0 {
                    let offset = self.rock_in_hand(inp);
                    self.log(
                        t,
                        format!(
                            "seated; rock at {:?} mm in the grasp frame",
                            (offset * 1e3).map(|v| v.round()).as_slice()
                        ),
                    );
                    self.seat_posture = None;
                    // the feed-forward's payload moved with the stone (the grasp set it where
                    // the pick held it, 57 mm further out)
                    let g = &self.geometry;
                    self.payload = Some(Payload::disc(
                        self.rock_mass,
                        g.rock_radius,
                        g.rock_thickness,
                        offset,
                    ));
                    self.replan(t, offset);
                    // spin the stone up on the way to the load-up posture
                    self.spinning = true;
                    self.cmd.spin = self.spinner_speed();
                    if self.cmd.spin != 0.0 {
                        self.log(
                            t,
                            format!(
                                "spinner to {:.2} rev/s for {:.2} rev/s at release",
                                self.cmd.spin / std::f64::consts::TAU,
                                self.planned_spin() / std::f64::consts::TAU
                            ),
                        );
                    }
                    self.joint_to(t, self.cfg.throw.q_load);
                    self.go(t, LoadUpStep::Moving);
                }
            }
        }
        Ok(())
    }

    /// Throw: open at the release parameter.
    fn throw(&mut self, t: f64, inp: &Inputs) {
        let t0 = match self.motion {
            Motion::Throw { t0 } => t0,
            _ => t,
        };
        let t_r = t0 + self.cfg.throw.release_s * self.plan.solution.duration;
        // the set-point is for the end of this period: open when it passes the release
        if t + self.cfg.dt >= t_r - 1e-12 {
            self.cmd.width = self.width_open;
            self.payload = None;
            self.release_time = Some(t + self.cfg.dt);
            self.log(t, format!("release: rock at {:.3} m/s", inp.rock_v.norm()));
            self.enter(t, Phase::Released);
        }
    }

    /// Released: follow the throw's trajectory to its end, then idle.
    fn released(&mut self, t: f64) {
        if let Motion::Throw { t0 } = self.motion
            && t + self.cfg.dt >= t0 + self.plan.solution.duration
        {
            self.motion = Motion::Hold;
            self.enter(t, Phase::Idle);
        }
    }

    /// A failed face grasp: open, back out along the bisector, and retry from the pre-grasp.
    fn back_off_and_retry(&mut self, t: f64, reason: String) -> Result<(), String> {
        self.cmd.width = self.width_open;
        let hand = self.kin.grasp_pose(&self.cmd.q);
        let out = hand.translation.vector + self.cfg.clearance * self.geometry.outward;
        self.move_to(t, Isometry3::from_parts(out.into(), hand.rotation))?;
        self.fail(t, reason, Some(Phase::PreGrasp));
        Ok(())
    }

    /// Whether the arm waits at rest at the load-up posture (`hold_at_load_up`).
    pub fn loaded(&self) -> bool {
        self.loaded
    }

    /// The spinner's disc speed for the plan (rad/s): what it must add to the hand's own
    /// angular velocity about the rock's upward face normal at release for the requested
    /// spin (the disc turns about the rock's axis, the grasp x, which is the normal or its
    /// reverse), within the drive's speed limit; 0 without a spinner or a request.
    pub fn spinner_speed(&self) -> f64 {
        let (Some(target), Some(limit)) = (self.spin_target(), self.spin_limit()) else {
            return 0.0;
        };
        let sol = &self.plan.solution;
        (self.axis_up() * (target - sol.release_spin)).clamp(-limit, limit)
    }

    /// The spin the rock leaves with in the plan (rad/s about its upward face normal): the
    /// hand's, plus the spinner's disc where there is one.
    pub fn planned_spin(&self) -> f64 {
        self.plan.solution.release_spin + self.axis_up() * self.spinner_speed()
    }

    /// +1 where the rock's axis at release (the grasp x, the disc's axis) is its upward face
    /// normal, -1 where it is the reverse.
    fn axis_up(&self) -> f64 {
        let sol = &self.plan.solution;
        sol.release_axis.dot(&self.cfg.throw.normal()).signum()
    }

    /// The spin requested of the hand's spinner (rad/s; `None`: none, or no spinner).
    pub fn spin_target(&self) -> Option<f64> {
        self.spin_limit().and(self.cfg.throw.spin)
    }

    /// The hand's spinner drive's speed limit (rad/s, its joint's), if it has one: the
    /// request's spin is then the disc's to give, not the swing's ([`for_hand`]).
    fn spin_limit(&self) -> Option<f64> {
        let arm = &self.kin.arm;
        arm.spinner
            .map(|s| arm.robot.joints[s.driven].limits.velocity)
    }

    /// Changes the requested release (height, speed, attack, heading, elevation, tumble, roll,
    /// spin) and
    /// re-plans the throw for the rock as held. Only before the throw starts: afterwards the
    /// request is kept and an error returned. The largest feasible speed of an infeasible
    /// request is not searched (NaN): a sweep asks for many.
    pub fn retarget(&mut self, t: f64, new: &Release) -> Result<(), String> {
        if self.phase > Phase::LoadUp {
            return Err(format!(
                "the release request cannot change in phase {}: the throw has started",
                self.phase.name()
            ));
        }
        self.cfg.throw.take_release(new);
        let warm = self.plan.ok.then(|| self.plan.solution.clone());
        let req = for_hand(&self.kin, &self.cfg.throw);
        self.plan = plan_throw(&self.kin, &req, &self.held, warm, false);
        if self.spinning {
            self.cmd.spin = self.spinner_speed();
        }
        let msg = if self.plan.ok {
            format!(
                "re-planned for {:.3} m/s at {:.3} m, attack {:.1} deg: {:.3} s",
                new.speed,
                new.height,
                new.attack.to_degrees(),
                self.plan.solution.duration
            )
        } else {
            format!(
                "re-planned: {}",
                self.plan.reason.clone().unwrap_or_default()
            )
        };
        self.log(t, msg);
        Ok(())
    }

    fn replan(&mut self, t: f64, tool: Vector3<f64>) {
        let warm = Some(self.plan.solution.clone());
        let held = HeldRock {
            tool,
            payload: Payload::disc(
                self.rock_mass,
                self.geometry.rock_radius,
                self.geometry.rock_thickness,
                Vector3::zeros(),
            ),
            grip_width: self.geometry.rock_thickness,
        };
        let req = for_hand(&self.kin, &self.cfg.throw);
        let plan = plan_throw(&self.kin, &req, &held, warm, true);
        self.held = held;
        let msg = format!(
            "re-planned for the measured rock offset: ok {}, {:.3} s, release {:.3} m/s",
            plan.ok,
            plan.solution.duration,
            plan.solution.release_v.norm()
        );
        if plan.ok || !self.plan.ok {
            self.plan = plan;
        }
        self.log(t, msg);
    }

    /// Writes the set-points of the current motion for the end of this control period, and
    /// the feed-forward torques of that motion.
    fn follow(&mut self, time: f64, inp: &Inputs) {
        let dt = self.cfg.dt;
        let t1 = time + dt;
        let qd_before = self.cmd.qd;
        let mut qdd = [0.0; N_JOINTS];
        match self.motion.clone() {
            Motion::Hold => {
                self.cmd.qd = [0.0; N_JOINTS];
            }
            Motion::Joint {
                from,
                to,
                t0,
                duration,
            } => {
                let (s, ds, dds) = quintic((t1 - t0) / duration);
                for j in 0..N_JOINTS {
                    self.cmd.q[j] = from[j] + s * (to[j] - from[j]);
                    self.cmd.qd[j] = ds / duration * (to[j] - from[j]);
                    qdd[j] = dds / (duration * duration) * (to[j] - from[j]);
                }
            }
            Motion::Cartesian {
                from,
                to,
                t0,
                duration,
                nominal,
            } => {
                let (s, ds, _) = quintic((t1 - t0) / duration);
                let dp = to.translation.vector - from.translation.vector;
                let rot = (to.rotation * from.rotation.inverse()).scaled_axis();
                let desired = Isometry3::from_parts(
                    (from.translation.vector + s * dp).into(),
                    UnitQuaternion::from_scaled_axis(s * rot) * from.rotation,
                );
                let rate = ds / duration;
                let (pose, jac) = self.kin.jacobian(&self.cmd.q);
                let ff = Matrix6x1::new(
                    rot.x * rate,
                    rot.y * rate,
                    rot.z * rate,
                    dp.x * rate,
                    dp.y * rate,
                    dp.z * rate,
                );
                let v = ff + pose_error(&pose, &desired) * POSE_GAIN;
                let params = diffik::Params {
                    dt,
                    acceleration_scale: 0.5,
                    ..Default::default()
                };
                match diffik::solve(
                    &params,
                    &self.limits,
                    &self.cmd.q,
                    &self.cmd.qd,
                    &nominal,
                    &jac,
                    &v,
                ) {
                    Ok(step) => {
                        for j in 0..N_JOINTS {
                            self.cmd.q[j] += step.qd[j] * dt;
                            qdd[j] = (step.qd[j] - qd_before[j]) / dt;
                        }
                        self.cmd.qd = step.qd;
                    }
                    Err(e) => {
                        self.cmd.qd = [0.0; N_JOINTS];
                        self.give_up(time, format!("differential IK: {e}"));
                    }
                }
            }
            Motion::Throw { t0 } => {
                let sol = &self.plan.solution;
                let spline = Spline::new(sol.control_points.len());
                let s = ((t1 - t0) / sol.duration).clamp(0.0, 1.0);
                let [q, dq, ddq] = spline.eval(&sol.control_points, s);
                self.cmd.q = q;
                for j in 0..N_JOINTS {
                    if s < 1.0 {
                        self.cmd.qd[j] = dq[j] / sol.duration;
                        qdd[j] = ddq[j] / (sol.duration * sol.duration);
                    } else {
                        self.cmd.qd[j] = 0.0;
                    }
                }
            }
        }
        self.cmd.tau_ff = if self.cfg.feedforward {
            let half = 0.5 * inp.width.clamp(0.0, self.width_open);
            self.kin.inverse_dynamics(
                &self.cmd.q,
                &self.cmd.qd,
                &qdd,
                [half, half],
                self.payload.as_ref(),
                false,
            )
        } else {
            [0.0; N_JOINTS]
        };
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arrival {
    Yes,
    NotYet,
    TimedOut,
}

/// The request the throw is planned for with this hand: a hand with a spinner leaves the spin
/// out, the disc gives it (the difference the swing's own rate leaves, `spinner_speed`).
pub fn for_hand(kin: &Kinematics, req: &Request) -> Request {
    let mut req = req.clone();
    if kin.arm.spinner.is_some() {
        req.spin = None;
    }
    req
}

/// How this hand holds the stone through the throw: a hand with a back stop that can point
/// its approach up at the load-up `q_load` throws the stone seated on the stop (and the
/// posture it seats it in is returned); any other hand, or a back stop that cannot seat, from
/// the pick's face grasp.
pub fn throw_grasp(
    kin: &Kinematics,
    scene: &Scene,
    q_load: &[f64; N_JOINTS],
) -> (HeldRock, Option<[f64; N_JOINTS]>) {
    let seat = kin
        .arm
        .hand
        .back_stop()
        .and_then(|v| seat_posture(kin, q_load).map(|q| (q, v.seat - v.clearance)));
    let tool = match seat {
        Some((_, y)) => Vector3::new(0.0, y, 0.0),
        None => Geometry::new(scene).nominal_tool(),
    };
    (HeldRock::new(scene, tool), seat.map(|(q, _)| q))
}

/// The rock as the throw planner sees it: held at `tool` (grasp frame), its mass
/// properties, and the finger opening that holds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeldRock {
    pub tool: Vector3<f64>,
    pub payload: Payload,
    pub grip_width: f64,
}

impl HeldRock {
    /// The scene's rock held on its faces at `tool`.
    pub fn new(scene: &Scene, tool: Vector3<f64>) -> HeldRock {
        let r = &scene.rock;
        HeldRock {
            tool,
            payload: Payload::disc(r.mass, r.radius, r.thickness, Vector3::zeros()),
            grip_width: r.thickness,
        }
    }
}

/// Plans the throw of `rock` from `req.q_load`: the shortest feasible duration (one SCP with
/// the duration free, warm-started from `warm` when given); when there is none, why, and
/// (with `search_max`) the largest feasible speed for the release point (one SCP with the
/// speed free, from the failed attempt). With the limits enforced, a throw whose
/// inverse-dynamics torques exceed the efforts is infeasible too: a shortest throw that needs
/// too much torque is stretched (the same path, longer) before it is refused.
pub fn plan_throw(
    kin: &Kinematics,
    req: &Request,
    rock: &HeldRock,
    warm: Option<Solution>,
    search_max: bool,
) -> ThrowPlan {
    let kt = kin.with_tool(&rock.tool);
    let fingers = [0.5 * rock.grip_width; 2];
    let torque_ratio = |s: &Solution| {
        let spline = Spline::new(s.control_points.len());
        throw::max_torque_ratio(
            &kt,
            &spline,
            &s.control_points,
            s.duration,
            req.release_s,
            fingers,
            Some(&rock.payload),
        )
    };
    let accept = |s: Solution| -> Result<ThrowPlan, Box<Solution>> {
        let ratio = torque_ratio(&s);
        if req.limits && ratio > 1.0 {
            return Err(Box::new(s));
        }
        Ok(ThrowPlan {
            ok: true,
            max_speed: req.speed,
            max_torque_ratio: ratio,
            solution: s,
            reason: None,
            tool: rock.tool,
        })
    };
    let warm = warm
        .filter(|w| w.duration >= req.min_duration && w.control_points.len() == req.control_points);
    if let Some(w) = &warm {
        // the same duration from the previous solution: a small correction
        let s = throw::solve_fixed(&kt, req, w.duration, Some(w.control_points.clone()));
        if s.ok
            && let Ok(plan) = accept(s)
        {
            return plan;
        }
    }
    let (solution, torque_limited, largest) = match throw::plan_from(&kt, req, warm.as_ref()) {
        Ok(s) => match accept(s) {
            Ok(plan) => return plan,
            Err(s) => {
                // torque grows with the accelerations, as 1/T^2: a longer throw needs less
                for stretch in [1.2, 1.5] {
                    let t = (s.duration * stretch).min(throw::LONGEST_THROW);
                    let longer = throw::solve_fixed(&kt, req, t, Some(s.control_points.clone()));
                    if longer.ok
                        && let Ok(plan) = accept(longer)
                    {
                        return plan;
                    }
                }
                (*s, true, None)
            }
        },
        // the refusal carries the largest speed the search found
        Err(r) => (r.closest, false, Some(r.max_speed)),
    };
    let max_speed = match (search_max, largest) {
        (false, _) => f64::NAN,
        (true, Some(v)) => v,
        (true, None) => {
            throw::max_feasible_from(&kt, req, throw::LONGEST_THROW, req.speed, Some(&solution)).0
        }
    };
    let durations = format!("{:.1} to {:.1} s", req.min_duration, throw::LONGEST_THROW);
    let why = match (torque_limited, req.limits) {
        (true, _) => "needs more torque than the arm's efforts".to_string(),
        (false, true) => format!(
            "has no throw of {durations} that meets the release conditions (height within {} m, speed within {} %, face within {} rad) inside the published joint limits",
            throw::HEIGHT_TOL,
            throw::SPEED_TOL * 100.0,
            throw::ANGLE_TOL
        ),
        (false, false) => format!("has no throw of {durations} that meets the release conditions"),
    };
    let largest = if search_max {
        format!(" (largest feasible {max_speed:.2} m/s)")
    } else {
        String::new()
    };
    ThrowPlan {
        ok: false,
        reason: Some(format!(
            "{:.2} m/s at {:.2} m {why}{largest}",
            req.speed, req.height
        )),
        max_speed,
        max_torque_ratio: torque_ratio(&solution),
        solution,
        tool: rock.tool,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::data_dir;

    /// The finger-stillness test: a squeezed width that chatters by +-5 um every control
    /// period (what the contacts do at 1 ms, squeezing the 0.25 kg puck) is still after
    /// `fingers_still_time`, and so is one that wanders by +-30 um over 160 ms (the squeezed
    /// puck rocking on the table corner); a width creeping at 4 mm/s (0.2 mm per 50 ms) never
    /// is.
    #[test]
    fn fingers_are_still_through_contact_chatter_but_not_while_creeping() {
        let scene = Scene::load(data_dir()).unwrap();
        let q0 = scene.robot.q0;
        let cfg = Config::new(ArmModel::Iiwa7, Request::new(0.5, 3.0, 0.35));
        let mut inp = Inputs {
            q: q0,
            qd: [0.0; N_JOINTS],
            width: 0.0146,
            force: 40.0,
            rock_p: Vector3::zeros(),
            rock_quat: UnitQuaternion::identity(),
            rock_v: Vector3::zeros(),
        };
        let first_still = |width: &dyn Fn(usize) -> f64, inp: &mut Inputs| {
            let mut m = Machine::new(&scene, cfg.clone(), q0).unwrap();
            m.watch_fingers(0.0, width(0));
            (0..500).find_map(|k| {
                let t = k as f64 * 1e-3;
                inp.width = width(k);
                m.fingers_still(t, inp).then_some(t)
            })
        };
        let chatter = |k: usize| 0.0146 + if k.is_multiple_of(2) { 5e-6 } else { -5e-6 };
        let t = first_still(&chatter, &mut inp).expect("still despite the chatter");
        assert!(
            (t - TOLERANCES.fingers_still_time).abs() < 1e-9,
            "still at {t} s"
        );
        let wander =
            |k: usize| 0.0146 + 30e-6 * (std::f64::consts::TAU * k as f64 * 1e-3 / 0.16).sin();
        let t = first_still(&wander, &mut inp).expect("still despite the wander");
        assert!(
            (t - TOLERANCES.fingers_still_time).abs() < 1e-9,
            "still at {t} s"
        );
        let creep = |k: usize| 0.0146 - 4e-3 * (k as f64 * 1e-3);
        assert_eq!(
            first_still(&creep, &mut inp),
            None,
            "a creeping finger counted as still"
        );
    }
}
