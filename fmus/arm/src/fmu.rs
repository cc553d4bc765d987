//! The arm FMU: variable table (the signal contract of docs/design.md) and the adapter between FMI
//! values and the physics ([`World`] for the full scene, [`FreeRock`] for `rock_only`).

use std::path::PathBuf;

use fmi2::model::{Causality::*, ModelInfo};
use fmi2::{Context, EventLog, Model, ModelError, Values};
use models::{Arm, ArmModel, DEFAULT_Q0, DEFAULT_ROCK, Hand, N_JOINTS, Scene};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::rock::FreeRock;
use crate::world::{self, Commands, Physics, Servo, World};

/// Value references (unique across types; arrays consecutive).
pub mod vr {
    pub const Q_CMD: u32 = 0;
    pub const QD_CMD: u32 = 7;
    pub const TAU_FF: u32 = 14;
    pub const WIDTH_CMD: u32 = 21;
    pub const FORCE_LIMIT: u32 = 22;
    pub const F_EXT: u32 = 23;
    pub const TAU_EXT: u32 = 26;
    pub const SPIN_CMD: u32 = 29;

    pub const Q: u32 = 30;
    pub const QD: u32 = 37;
    pub const TAU: u32 = 44;
    pub const WIDTH: u32 = 51;
    pub const FORCE: u32 = 52;
    pub const ROCK_P: u32 = 53;
    pub const ROCK_QUAT: u32 = 56;
    pub const ROCK_V: u32 = 60;
    pub const ROCK_W: u32 = 63;
    pub const EE_P: u32 = 66;
    pub const EE_QUAT: u32 = 69;
    pub const EE_V: u32 = 73;
    pub const GRASPED: u32 = 76;
    pub const SPIN: u32 = 77;
    pub const SPIN_TORQUE: u32 = 78;

    pub const ROBOT: u32 = 80;
    pub const SCENE: u32 = 81;
    pub const PHYSICS_STEP: u32 = 82;
    pub const SOLVER_ITERATIONS: u32 = 83;
    pub const LIMITS: u32 = 84;
    pub const ROCK_RADIUS: u32 = 85;
    pub const ROCK_THICKNESS: u32 = 86;
    pub const ROCK_MASS: u32 = 87;
    pub const ROCK_FRICTION: u32 = 88;
    pub const TABLE_FRICTION: u32 = 89;
    pub const TABLE_HEIGHT: u32 = 90;
    pub const Q0: u32 = 93;
    pub const ROCK_P0: u32 = 100;
    pub const ROCK_QUAT0: u32 = 103;
    pub const ROCK_V0: u32 = 107;
    pub const ROCK_W0: u32 = 110;
    pub const KP: u32 = 113;
    pub const KD: u32 = 120;
    pub const GRIPPER_KP: u32 = 127;
    pub const GRIPPER_KD: u32 = 128;
    pub const WIDTH0: u32 = 129;
    pub const HAND: u32 = 130;
}

/// Declared range of `q0[i]` (rad): the narrower of the iiwa7's and the iiwa14's joint ranges
/// (they differ in the sixth digit; a test checks this against both URDFs), so that a host
/// sampling inside the declared range is not refused at initialisation. With `limits` off
/// the joints have no stops, but q0 stays in the published range.
pub const Q0_RANGE: [f64; N_JOINTS] = [
    2.96705972839,
    2.09439510239,
    2.96705972839,
    2.09439510239,
    2.96705972839,
    2.09439510239,
    3.05432619099,
];

pub const DEFAULT_WIDTH0: f64 = 0.08;
/// Declared range of `gripper.spin_cmd` (rad/s): the thrower's spinner drive's speed limit
/// (`thrower.urdf`; a test checks it against the file).
pub const SPIN_SPEED: f64 = 150.0;
pub use crate::world::DEFAULT_PHYSICS_STEP;
/// Declared range of `physics_step` (s), also checked on a restored state.
const PHYSICS_STEP_RANGE: (f64, f64) = (1e-5, 0.01);

/// The variable table of `arm.fmu`.
pub fn info() -> ModelInfo {
    use vr::*;
    let mut m = ModelInfo::new(
        "arm",
        "KUKA iiwa with a Schunk WSG 50 gripper or skipsim's throwing hand, a table and a rock on rapier3d-f64 (skipsim)",
    );
    m.default_step = 1e-3;
    m.default_stop = 5.0;
    let robots: Vec<(&str, &str)> = ArmModel::ALL
        .iter()
        .map(|a| (a.name(), a.description()))
        .collect();
    m.enum_type("Robot", "Arm model", &robots);
    let hands: Vec<(&str, &str)> = Hand::ALL
        .iter()
        .map(|h| (h.name(), h.description()))
        .collect();
    m.enum_type("Hand", "End effector", &hands);
    m.enum_type(
        "SceneKind",
        "What is simulated",
        &[
            ("full", "arm, gripper, table and rock"),
            (
                "rock_only",
                "the rock alone from rock.p0/quat0/v0/w0 (launcher-style experiments)",
            ),
        ],
    );
    let servo = Servo::default();
    m.real_array(Q_CMD, "q_cmd", N_JOINTS, Input, "rad", |i, v| {
        v.start(DEFAULT_Q0[i])
            .doc("Joint position set-point (start: q0, so the arm holds its posture)");
    });
    m.real_array(QD_CMD, "qd_cmd", N_JOINTS, Input, "rad/s", |_, v| {
        v.start(0.0).doc("Joint velocity set-point");
    });
    m.real_array(TAU_FF, "tau_ff", N_JOINTS, Input, "N.m", |_, v| {
        v.start(0.0)
            .doc("Feed-forward joint torque added to the servo's");
    });
    m.real(WIDTH_CMD, "gripper.width_cmd", Input, "m")
        .start(DEFAULT_WIDTH0)
        .range(0.0, 0.11)
        .doc("Commanded distance between the finger pads (0..110 mm)");
    m.real(FORCE_LIMIT, "gripper.force_limit", Input, "N")
        .start(40.0)
        .range(0.0, 80.0)
        .doc("Grip force limit per finger (Drake's default 40 N; the real WSG 50: 80 N)");
    m.real_array(F_EXT, "rock.f_ext", 3, Input, "N", |_, v| {
        v.start(0.0)
            .doc("External force on the rock (the water's), world frame");
    });
    m.real_array(TAU_EXT, "rock.tau_ext", 3, Input, "N.m", |_, v| {
        v.start(0.0)
            .doc("External torque on the rock about its centre of mass, world frame");
    });
    m.real(SPIN_CMD, "gripper.spin_cmd", Input, "rad/s")
        .start(0.0)
        .range(-SPIN_SPEED, SPIN_SPEED)
        .doc("Commanded speed of the thrower's spinner disc relative to its finger, about the finger motion (x of the grasp frame); its drive's limits: 0.1 N m, 150 rad/s (docs/arm.md); the WSG 50 has no spinner and ignores it");

    // Outputs are states of the physics: none depends directly on an input.
    let none: [u32; 0] = [];
    m.real_array(Q, "q", N_JOINTS, Output, "rad", |_, v| {
        v.doc("Joint positions").depends_on(&none);
    });
    m.real_array(QD, "qd", N_JOINTS, Output, "rad/s", |_, v| {
        v.doc("Joint velocities").depends_on(&none);
    });
    m.real_array(TAU, "tau", N_JOINTS, Output, "N.m", |_, v| {
        v.doc("Joint torques the servo applied in the last physics step (clipped to the efforts with limits on); after initialisation those the first step applies")
            .depends_on(&none);
    });
    m.real(WIDTH, "gripper.width", Output, "m")
        .doc("Distance between the finger pads")
        .depends_on(&none);
    m.real(FORCE, "gripper.force", Output, "N")
        .doc("Grip force of the last physics step (positive closing)")
        .depends_on(&none);
    m.real_array(ROCK_P, "rock.p", 3, Output, "m", |_, v| {
        v.doc("Rock centre of mass position, world frame")
            .depends_on(&none);
    });
    m.real_array(ROCK_QUAT, "rock.quat", 4, Output, "1", |_, v| {
        v.doc("Rock orientation (w, x, y, z); body z is the disc axis")
            .depends_on(&none);
    });
    m.real_array(ROCK_V, "rock.v", 3, Output, "m/s", |_, v| {
        v.doc("Rock centre of mass velocity, world frame")
            .depends_on(&none);
    });
    m.real_array(ROCK_W, "rock.w", 3, Output, "rad/s", |_, v| {
        v.doc("Rock angular velocity, world frame")
            .depends_on(&none);
    });
    m.real_array(EE_P, "ee.p", 3, Output, "m", |_, v| {
        v.doc("Grasp frame position (between the finger pads), world frame")
            .depends_on(&none);
    });
    m.real_array(EE_QUAT, "ee.quat", 4, Output, "1", |_, v| {
        v.doc("Grasp frame orientation (w, x, y, z); +y approach, x the finger motion")
            .depends_on(&none);
    });
    m.real_array(EE_V, "ee.v", 3, Output, "m/s", |_, v| {
        v.doc("Velocity of the grasp point, world frame")
            .depends_on(&none);
    });
    m.boolean(GRASPED, "rock.grasped", Output)
        .doc("Both fingers touch the rock")
        .depends_on(&none);
    m.real(SPIN, "gripper.spin", Output, "rad/s")
        .doc("Speed of the thrower's spinner disc relative to its finger (0 for the WSG 50)")
        .depends_on(&none);
    m.real(SPIN_TORQUE, "gripper.spin_torque", Output, "N.m")
        .doc("Torque of the spinner's drive in the last physics step (0 before the first, and for the WSG 50)")
        .depends_on(&none);

    m.enumeration(ROBOT, "robot", Parameter, "Robot")
        .start(1)
        .doc("Arm model: 1 iiwa7, 2 iiwa14");
    m.enumeration(HAND, "hand", Parameter, "Hand")
        .start(1)
        .doc("End effector: 1 wsg50 (the WSG 50), 2 thrower (the WSG 50 with a V back stop behind the stone, docs/arm.md)");
    m.enumeration(SCENE, "scene", Parameter, "SceneKind")
        .start(1)
        .doc("1 full, 2 rock_only");
    m.real(PHYSICS_STEP, "physics_step", Parameter, "s")
        .start(DEFAULT_PHYSICS_STEP)
        .range(PHYSICS_STEP_RANGE.0, PHYSICS_STEP_RANGE.1)
        .doc("Internal physics step; a communication step is split into equal sub-steps no longer than this");
    m.integer(SOLVER_ITERATIONS, "solver_iterations", Parameter)
        .start(1)
        .int_range(1, 50)
        .doc("rapier's solver iterations (substeps) per physics step");
    m.boolean(LIMITS, "limits", Parameter)
        .start(true)
        .doc("Enforce the arm's published joint limits (torques clipped to the efforts)");
    m.real(ROCK_RADIUS, "rock.radius", Parameter, "m")
        .start(DEFAULT_ROCK.radius)
        .range(0.005, 0.2)
        .doc("Rock radius (the paper: 0.035 m)");
    m.real(ROCK_THICKNESS, "rock.thickness", Parameter, "m")
        .start(DEFAULT_ROCK.thickness)
        .range(0.001, 0.1)
        .doc("Rock thickness (the paper: 0.015 m)");
    m.real(ROCK_MASS, "rock.mass", Parameter, "kg")
        .start(DEFAULT_ROCK.mass)
        .range(0.001, 10.0)
        .doc("Rock mass (the paper: 0.25 kg)");
    m.real(ROCK_FRICTION, "friction.rock", Parameter, "1")
        .start(1.0)
        .range(0.0, 5.0)
        .doc("Friction coefficient of the rock (combined with the other body's by averaging)");
    m.real(TABLE_FRICTION, "friction.table", Parameter, "1")
        .start(0.5)
        .range(0.0, 5.0)
        .doc("Friction coefficient of the table");
    m.real(TABLE_HEIGHT, "table.height", Parameter, "m")
        .start(0.25)
        .range(0.05, 1.5)
        .doc("Table height (the paper: 0.25 m)");
    m.real_array(Q0, "q0", N_JOINTS, Parameter, "rad", |i, v| {
        v.start(DEFAULT_Q0[i])
            .range(-Q0_RANGE[i], Q0_RANGE[i])
            .doc("Initial joint positions (set q_cmd to the same values to hold them)");
    });
    m.real_array(ROCK_P0, "rock.p0", 3, Parameter, "m", |i, v| {
        v.start(DEFAULT_ROCK.position[i])
            .range(-100.0, 100.0)
            .doc("Initial rock position (default: on the table centre)");
    });
    m.real_array(ROCK_QUAT0, "rock.quat0", 4, Parameter, "1", |i, v| {
        v.start(if i == 0 { 1.0 } else { 0.0 })
            .range(-1.0, 1.0)
            .doc("Initial rock orientation (w, x, y, z)");
    });
    m.real_array(ROCK_V0, "rock.v0", 3, Parameter, "m/s", |_, v| {
        v.start(0.0)
            .range(-100.0, 100.0)
            .doc("Initial rock velocity");
    });
    m.real_array(ROCK_W0, "rock.w0", 3, Parameter, "rad/s", |_, v| {
        v.start(0.0)
            .range(-2000.0, 2000.0)
            .doc("Initial rock angular velocity (world frame)");
    });
    m.real_array(KP, "servo.kp", N_JOINTS, Parameter, "N.m/rad", |i, v| {
        v.start(servo.kp[i])
            .range(0.0, 1e6)
            .doc("Joint servo stiffness");
    });
    m.real_array(KD, "servo.kd", N_JOINTS, Parameter, "N.m.s/rad", |i, v| {
        v.start(servo.kd[i])
            .range(0.0, 1e5)
            .doc("Joint servo damping");
    });
    m.real(GRIPPER_KP, "gripper.kp", Parameter, "N/m")
        .start(servo.finger_kp)
        .range(0.0, 1e6)
        .doc("Finger position gain");
    m.real(GRIPPER_KD, "gripper.kd", Parameter, "N.s/m")
        .start(servo.finger_kd)
        .range(0.0, 1e4)
        .doc("Finger damping gain");
    m.real(WIDTH0, "gripper.width0", Parameter, "m")
        .start(DEFAULT_WIDTH0)
        .range(0.0, 0.11)
        .doc("Initial distance between the finger pads");
    // At the end of initialisation the outputs are the initial state the parameters give
    // (q0, the rock's p0, quat0, v0, w0, the opening width0): no input reaches them, so a
    // tool sees no algebraic loop through the arm. Only the torques, those the first physics
    // step applies, read the servo's commands.
    let posture: Vec<u32> = (Q0..Q0 + N_JOINTS as u32)
        .chain([ROBOT, HAND, SCENE])
        .collect();
    for i in 0..N_JOINTS as u32 {
        m.variable_mut(Q + i).initially_depends_on(&[Q0 + i, SCENE]);
        m.variable_mut(QD + i).initially_depends_on(&[]);
        let mut servo = posture.clone();
        servo.extend([LIMITS, KP + i, KD + i, Q_CMD + i, QD_CMD + i, TAU_FF + i]);
        m.variable_mut(TAU + i).initially_depends_on(&servo);
    }
    m.variable_mut(WIDTH).initially_depends_on(&[WIDTH0, SCENE]);
    let mut fingers = posture.clone();
    fingers.extend([WIDTH0, GRIPPER_KP, GRIPPER_KD, WIDTH_CMD, FORCE_LIMIT]);
    m.variable_mut(FORCE).initially_depends_on(&fingers);
    for (out, init, n) in [
        (ROCK_P, ROCK_P0, 3),
        (ROCK_V, ROCK_V0, 3),
        (ROCK_W, ROCK_W0, 3),
    ] {
        for i in 0..n {
            m.variable_mut(out + i).initially_depends_on(&[init + i]);
        }
    }
    let quat0: Vec<u32> = (ROCK_QUAT0..ROCK_QUAT0 + 4).collect();
    for i in 0..4 {
        m.variable_mut(ROCK_QUAT + i).initially_depends_on(&quat0);
        m.variable_mut(EE_QUAT + i).initially_depends_on(&posture);
    }
    for i in 0..3 {
        m.variable_mut(EE_P + i).initially_depends_on(&posture);
        m.variable_mut(EE_V + i).initially_depends_on(&[]);
    }
    m.variable_mut(GRASPED).initially_depends_on(&[]);
    // the discs start at rest, and no step has driven them yet
    m.variable_mut(SPIN).initially_depends_on(&[]);
    m.variable_mut(SPIN_TORQUE).initially_depends_on(&[]);
    m.finish()
}

#[derive(Clone, Serialize, Deserialize)]
enum Sim {
    /// Not initialised yet.
    None,
    Full {
        world: Box<World>,
        arm: Box<Arm>,
    },
    RockOnly {
        rock: FreeRock,
        arm: Box<Arm>,
    },
}

/// The [`fmi2::Model`] adapter.
#[derive(Clone, Serialize, Deserialize)]
pub struct ArmFmu {
    resources: PathBuf,
    sim: Sim,
    servo: Servo,
    physics_step: f64,
    q0: [f64; N_JOINTS],
    width0: f64,
}

fn commands(v: &Values) -> Commands {
    use vr::*;
    Commands {
        q: v.reals::<N_JOINTS>(Q_CMD),
        qd: v.reals::<N_JOINTS>(QD_CMD),
        tau_ff: v.reals::<N_JOINTS>(TAU_FF),
        width: v.real(WIDTH_CMD),
        spin: v.real(SPIN_CMD),
    }
}

impl Model for ArmFmu {
    fn info() -> ModelInfo {
        info()
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let dir = ctx.require_resources()?;
        // read now so that a broken resource folder fails at instantiation
        Scene::load(dir).map_err(|e| e.to_string())?;
        Ok(ArmFmu {
            resources: dir.to_path_buf(),
            sim: Sim::None,
            servo: Servo::default(),
            physics_step: DEFAULT_PHYSICS_STEP,
            q0: DEFAULT_Q0,
            width0: DEFAULT_WIDTH0,
        })
    }

    fn exit_initialization(
        &mut self,
        v: &Values,
        _time: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), String> {
        use vr::*;
        let mut scene = Scene::load(&self.resources).map_err(|e| e.to_string())?;
        let model = ArmModel::from_enumeration(v.integer(ROBOT));
        scene.gripper.hand = Hand::from_enumeration(v.integer(HAND));
        if v.integer(SCENE) != 2 {
            scene.gripper.hand.fits(v.real(ROCK_RADIUS))?;
        }
        scene.rock.radius = v.real(ROCK_RADIUS);
        scene.rock.thickness = v.real(ROCK_THICKNESS);
        scene.rock.mass = v.real(ROCK_MASS);
        scene.rock.friction = v.real(ROCK_FRICTION);
        scene.table.friction = v.real(TABLE_FRICTION);
        let h = v.real(TABLE_HEIGHT);
        scene.table.center[2] = h / 2.0;
        scene.table.size[2] = h;
        scene.rock.position = v.reals::<3>(ROCK_P0);
        let arm = Arm::load(&scene, Some(model)).map_err(|e| e.to_string())?;
        let q0 = v.reals::<N_JOINTS>(Q0);
        for (i, l) in arm.arm_limits().iter().enumerate() {
            if v.boolean(LIMITS) && !(l.lower..=l.upper).contains(&q0[i]) {
                return Err(format!(
                    "q0[{}] = {} rad is outside the joint range [{}, {}] of the {}",
                    i + 1,
                    q0[i],
                    l.lower,
                    l.upper,
                    model.name()
                ));
            }
        }
        let [w, x, y, z] = v.reals::<4>(ROCK_QUAT0);
        let quat = nalgebra::Quaternion::new(w, x, y, z);
        if quat.norm() < 1e-9 {
            return Err("rock.quat0 is not a rotation (zero norm)".into());
        }
        self.servo = Servo {
            kp: v.reals::<N_JOINTS>(KP),
            kd: v.reals::<N_JOINTS>(KD),
            finger_kp: v.real(GRIPPER_KP),
            finger_kd: v.real(GRIPPER_KD),
            force_limit: v.real(FORCE_LIMIT),
            limits: v.boolean(LIMITS),
            gravity_compensation: true,
        };
        self.physics_step = v.real(PHYSICS_STEP);
        self.q0 = q0;
        self.width0 = v.real(WIDTH0);
        let q_rock = UnitQuaternion::new_normalize(quat);
        let p0 = Vector3::from(v.reals::<3>(ROCK_P0));
        let v0 = Vector3::from(v.reals::<3>(ROCK_V0));
        let w0 = Vector3::from(v.reals::<3>(ROCK_W0));
        self.sim = if v.integer(SCENE) == 2 {
            let mut rock = FreeRock::disc(scene.rock.mass, scene.rock.radius, scene.rock.thickness);
            rock.p = p0;
            rock.q = q_rock;
            rock.v = v0;
            rock.w = w0;
            Sim::RockOnly {
                rock,
                arm: Box::new(arm),
            }
        } else {
            let physics = Physics {
                step: self.physics_step,
                solver_iterations: v.integer(SOLVER_ITERATIONS) as usize,
                ..Physics::default()
            };
            let mut world = world::build(&arm, &scene, &q0, self.width0, &physics);
            world.set_arm_position_limits(&arm, v.boolean(LIMITS));
            world.set_rock_state(&p0, &q_rock, &v0, &w0);
            // `tau` is true from the start: what the first step applies with these inputs
            let tau = world.servo_torques(&arm, &self.servo, &commands(v));
            world.set_applied(tau);
            Sim::Full {
                world: Box::new(world),
                arm: Box::new(arm),
            }
        };
        Ok(())
    }

    fn update_outputs(&self, out: &mut Values, _time: f64) -> Result<(), String> {
        use vr::*;
        let (state, rock, ee, ee_v, grasped) = match &self.sim {
            Sim::None => {
                // initialisation mode: the initial state the parameters describe, so that a
                // master reading outputs before fmi2ExitInitializationMode sees the arm at q0
                // and the rock at rock.p0 (not zeros)
                let mut scene = Scene::load(&self.resources).map_err(|e| e.to_string())?;
                scene.gripper.hand = Hand::from_enumeration(out.integer(HAND));
                let model = ArmModel::from_enumeration(out.integer(ROBOT));
                let arm = Arm::load(&scene, Some(model)).map_err(|e| e.to_string())?;
                let q0 = out.reals::<N_JOINTS>(Q0);
                let [w, x, y, z] = out.reals::<4>(ROCK_QUAT0);
                let quat = nalgebra::Quaternion::new(w, x, y, z);
                let q_rock = if quat.norm() > 1e-9 {
                    UnitQuaternion::new_normalize(quat)
                } else {
                    UnitQuaternion::identity()
                };
                let s = world::ArmState {
                    q: q0,
                    width: out.real(WIDTH0),
                    ..Default::default()
                };
                (
                    s,
                    (
                        Vector3::from(out.reals::<3>(ROCK_P0)),
                        q_rock,
                        Vector3::from(out.reals::<3>(ROCK_V0)),
                        Vector3::from(out.reals::<3>(ROCK_W0)),
                    ),
                    arm.grasp_pose(&q0),
                    Vector3::zeros(),
                    false,
                )
            }
            Sim::Full { world, arm } => {
                let s = world.arm_state();
                let grasp_link = arm.grasp_link;
                let ee = world.link_pose(grasp_link) * arm.grasp_offset;
                let ee_v = world.link_velocity(grasp_link, &ee.translation.vector);
                (s, world.rock_state(), ee, ee_v, world.rock_grasped())
            }
            Sim::RockOnly { rock, arm } => {
                let s = world::ArmState {
                    q: self.q0,
                    width: self.width0,
                    ..Default::default()
                };
                (
                    s,
                    (rock.p, rock.q, rock.v, rock.w),
                    arm.grasp_pose(&self.q0),
                    Vector3::zeros(),
                    false,
                )
            }
        };
        out.set_reals(Q, &state.q);
        out.set_reals(QD, &state.qd);
        out.set_reals(TAU, &state.tau);
        out.set_real(WIDTH, state.width);
        out.set_real(FORCE, state.grip_force);
        let (p, q, v, w) = rock;
        out.set_reals(ROCK_P, p.as_slice());
        out.set_reals(ROCK_QUAT, &[q.w, q.i, q.j, q.k]);
        out.set_reals(ROCK_V, v.as_slice());
        out.set_reals(ROCK_W, w.as_slice());
        out.set_reals(EE_P, ee.translation.vector.as_slice());
        let r = ee.rotation;
        out.set_reals(EE_QUAT, &[r.w, r.i, r.j, r.k]);
        out.set_reals(EE_V, ee_v.as_slice());
        out.set_boolean(GRASPED, grasped);
        out.set_real(SPIN, state.spin);
        out.set_real(SPIN_TORQUE, state.spin_torque);
        Ok(())
    }

    fn check_state(&self) -> Result<(), String> {
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        let (lo, hi) = PHYSICS_STEP_RANGE;
        if !(lo..=hi).contains(&self.physics_step) {
            return Err(format!(
                "physics step {} s outside [{lo}, {hi}] s",
                self.physics_step
            ));
        }
        let ok = match &self.sim {
            Sim::None => true,
            Sim::Full { world, .. } => {
                let (p, q, v, w) = world.rock_state();
                let (q9, qd9) = world.coordinates();
                finite(p.as_slice())
                    && finite(q.coords.as_slice())
                    && finite(v.as_slice())
                    && finite(w.as_slice())
                    && finite(&q9)
                    && finite(&qd9)
            }
            Sim::RockOnly { rock, .. } => {
                finite(rock.p.as_slice())
                    && finite(rock.q.coords.as_slice())
                    && finite(rock.v.as_slice())
                    && finite(rock.w.as_slice())
            }
        };
        if ok {
            Ok(())
        } else {
            Err("the arm's or the rock's state is not finite".into())
        }
    }

    fn do_step(
        &mut self,
        v: &mut Values,
        _time: f64,
        h: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), ModelError> {
        use vr::*;
        let n = fmi2::model::internal_steps(h, self.physics_step, "physics steps")?;
        let dt = h / n as f64;
        let f = Vector3::from(v.reals::<3>(F_EXT));
        let tau = Vector3::from(v.reals::<3>(TAU_EXT));
        let mut servo = self.servo;
        servo.force_limit = v.real(FORCE_LIMIT);
        match &mut self.sim {
            Sim::None => return Err(ModelError::Error("not initialised".into())),
            Sim::Full { world, arm } => {
                let cmd = commands(v);
                world.params.dt = dt;
                for _ in 0..n {
                    world.step(arm, &servo, &cmd, &f, &tau);
                }
                let (p, ..) = world.rock_state();
                if !p.iter().all(|x| x.is_finite()) {
                    return Err(ModelError::Error(
                        "the physics diverged (non-finite rock state)".into(),
                    ));
                }
            }
            Sim::RockOnly { rock, .. } => {
                let g = Vector3::new(0.0, 0.0, -9.81);
                for _ in 0..n {
                    rock.step(dt, &f, &tau, &g);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_declared_q0_range_is_inside_both_arms_joint_ranges() {
        let scene = Scene::load(models::data_dir()).unwrap();
        for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
            let arm = Arm::load(&scene, Some(model)).unwrap();
            for (i, l) in arm.arm_limits().iter().enumerate() {
                assert!(
                    -Q0_RANGE[i] >= l.lower && Q0_RANGE[i] <= l.upper,
                    "{model:?} joint {}: [{}, {}] vs +-{}",
                    i + 1,
                    l.lower,
                    l.upper,
                    Q0_RANGE[i]
                );
                assert!(
                    l.upper - Q0_RANGE[i] < 1e-5,
                    "as wide as the narrower arm's"
                );
            }
        }
    }

    #[test]
    fn table_defaults_match_the_shipped_scene() {
        let m = info();
        let scene = Scene::load(models::data_dir()).unwrap();
        assert_eq!(DEFAULT_Q0, scene.robot.q0);
        let start = m.start_values();
        assert_eq!(
            start.reals::<N_JOINTS>(vr::Q_CMD),
            scene.robot.q0,
            "q_cmd starts at q0"
        );
        assert_eq!(start.real(vr::ROCK_MASS), scene.rock.mass);
        assert_eq!(start.real(vr::TABLE_HEIGHT), scene.table.top());
        assert_eq!(start.real(vr::FORCE_LIMIT), scene.gripper.force_limit);
    }
}
