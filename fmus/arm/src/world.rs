//! The rapier3d-f64 world of the full scene: the arm as a reduced-coordinate multibody with
//! the gripper's fingers as prismatic joints of the same multibody, the table fixed, the rock a
//! dynamic cylinder with CCD. The water is not a collider: its force comes in as an input.
//!
//! The joint servo runs at every physics sub-step, as the iiwa's own controller does: PD on
//! the set-points plus gravity compensation (computed from the same link data on the
//! `models` kinematic tree at the measured posture) plus the feed-forward torque, clipped to the
//! published effort limits when limits are enforced, applied as joint torques (equal and
//! opposite body torques on child and parent). Touching rapier's motor targets every step would
//! make it rebuild its joint set-up (about 30 % of an arm step, measured), hence computed torques.

use std::f64::consts::FRAC_PI_2;

use models::{Arm, JointKind, N_JOINTS, Scene};
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};

/// The multibody's coordinates: the arm's joints, then the two fingers (`F1`, `F2`).
pub const N_COORDS: usize = N_JOINTS + 2;
const F1: usize = N_JOINTS;
const F2: usize = N_JOINTS + 1;

pub fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

pub fn from_vec(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

pub fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation;
    Pose::from_parts(
        to_vec(&iso.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

pub fn from_pose(p: &Pose) -> Isometry3<f64> {
    let r = p.rotation;
    Isometry3::from_parts(
        from_vec(p.translation).into(),
        UnitQuaternion::new_normalize(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

fn to_mat(m: &Matrix3<f64>) -> rapier3d_f64::math::Matrix {
    rapier3d_f64::math::Matrix::from_cols(
        Vector::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        Vector::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        Vector::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

/// Servo gains and limits of the nine joints (seven arm joints, two fingers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Servo {
    pub kp: [f64; N_JOINTS],
    pub kd: [f64; N_JOINTS],
    /// Finger PD (per finger, on its opening) and the grip force limit (N).
    pub finger_kp: f64,
    pub finger_kd: f64,
    pub force_limit: f64,
    /// Clip arm torques to the published efforts.
    pub limits: bool,
    /// Add the gravity-compensation torques.
    pub gravity_compensation: bool,
}

impl Default for Servo {
    fn default() -> Self {
        Servo {
            // natural frequency about 60 rad/s, critically damped, for the joint inertias
            // including the reflected rotor inertia (about 1.4-3.5 kg m^2)
            kp: [15000.0, 15000.0, 8000.0, 8000.0, 5000.0, 3000.0, 3000.0],
            kd: [460.0, 460.0, 280.0, 265.0, 190.0, 130.0, 130.0],
            finger_kp: 20000.0,
            finger_kd: 30.0,
            force_limit: 40.0,
            limits: true,
            gravity_compensation: true,
        }
    }
}

/// Set-points and feed-forward the servo follows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Commands {
    pub q: [f64; N_JOINTS],
    pub qd: [f64; N_JOINTS],
    pub tau_ff: [f64; N_JOINTS],
    /// Commanded distance between the finger pads (m).
    pub width: f64,
    /// Commanded speed of the spinner's driven disc relative to its finger (rad/s, about
    /// the finger's closing axis; a hand without a spinner ignores it).
    pub spin: f64,
}

impl Commands {
    /// Hold posture `q` at rest with the fingers commanded to `width`: no velocity set-point,
    /// no feed-forward, the spinner at rest.
    pub fn hold(q: [f64; N_JOINTS], width: f64) -> Commands {
        Commands {
            q,
            qd: [0.0; N_JOINTS],
            tau_ff: [0.0; N_JOINTS],
            width,
            spin: 0.0,
        }
    }
}

/// Measured state of the arm after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmState {
    pub q: [f64; N_JOINTS],
    pub qd: [f64; N_JOINTS],
    /// Joint torques the servo applied in the last sub-step (N m).
    pub tau: [f64; N_JOINTS],
    pub width: f64,
    /// Grip force of the last sub-step (N, positive closing).
    pub grip_force: f64,
    /// The spinner's driven disc: speed relative to its finger (rad/s) and the drive's
    /// torque in the last sub-step (N m); zero for a hand without one.
    pub spin: f64,
    pub spin_torque: f64,
}

/// The spinner's two disc joints in the multibody ([`models::Spinner`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpinnerJoints {
    driven: MultibodyJointHandle,
    idler: MultibodyJointHandle,
    /// The driven disc's `models` joint.
    driven_joint: usize,
    /// Proportional (N m s/rad) and integral (N m/rad) gains of the drive's speed loop.
    gain: f64,
    integral_gain: f64,
    /// Torque (N m) and speed (rad/s) limits of the drive.
    effort: f64,
    speed: f64,
}

/// The physics of the full scene.
#[derive(Serialize, Deserialize)]
pub struct World {
    pub params: IntegrationParameters,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    #[serde(skip)]
    ccd: CCDSolver,
    #[serde(skip, default = "PhysicsPipeline::new")]
    pipeline: PhysicsPipeline,
    /// Body of each `models` link (a welded link shares its parent's) and the link's frame
    /// in that body.
    link_body: Vec<RigidBodyHandle>,
    frame_in_body: Vec<Isometry3<f64>>,
    /// Multibody joint of the seven arm joints and two fingers.
    joints: [MultibodyJointHandle; N_COORDS],
    pub rock: RigidBodyHandle,
    pub rock_collider: ColliderHandle,
    /// The colliders of each finger that touch the rock: its pad, and its spinner disc.
    pub finger_colliders: [Vec<ColliderHandle>; 2],
    pub gravity: Vector3<f64>,
    /// Last applied torques and forces.
    applied: [f64; N_COORDS],
    /// The spinner (a hand with one), its drive's last torque and its speed loop's integral
    /// of the speed error (rad).
    spinner: Option<SpinnerJoints>,
    spin_torque: f64,
    spin_integral: f64,
    /// The fingers' set-point (half the width between the pads, m) after the last step
    /// (`None` before the first: it starts where the fingers are; see
    /// [`World::finger_setpoint`]).
    finger_setpoint: Option<f64>,
    /// Static friction between each finger pad and the rock (see [`GraspFriction`]).
    pub grasp_friction: GraspFriction,
    /// Links moved by each of the nine joints (for gravity compensation).
    subtrees: [Vec<usize>; N_COORDS],
}

impl Clone for World {
    fn clone(&self) -> Self {
        World {
            params: self.params,
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            ccd: self.ccd.clone(),
            pipeline: PhysicsPipeline::new(),
            link_body: self.link_body.clone(),
            frame_in_body: self.frame_in_body.clone(),
            joints: self.joints,
            rock: self.rock,
            rock_collider: self.rock_collider,
            finger_colliders: self.finger_colliders.clone(),
            gravity: self.gravity,
            applied: self.applied,
            spinner: self.spinner,
            spin_torque: self.spin_torque,
            spin_integral: self.spin_integral,
            finger_setpoint: self.finger_setpoint,
            grasp_friction: self.grasp_friction.clone(),
            subtrees: self.subtrees.clone(),
        }
    }
}

/// Robots with up to this many links have their gravity compensation computed from poses
/// cached on the stack (the iiwa with the WSG 50 has 11).
const MAX_CACHED_LINKS: usize = 16;

/// Collision groups: the arm does not collide with itself (one multibody; self-contacts are
/// off) and nothing collides with the water (there is no water collider).
const ARM: Group = Group::GROUP_1;
const FINGERS: Group = Group::GROUP_2;
const TABLE: Group = Group::GROUP_3;
const ROCK: Group = Group::GROUP_4;

/// Default physics step: one step per millisecond, the master's communication step. With
/// the pads' anchored static friction a held rock slips under 0.3 mm in 4 m/s swings at this
/// step (docs/arm.md); without them it would drift 13 mm in 4 s.
pub const DEFAULT_PHYSICS_STEP: f64 = 1e-3;

/// rapier's settings for the scene, chosen by measurement (docs/arm.md, `examples/levers.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Physics {
    /// Physics step (s).
    pub step: f64,
    /// rapier's solver iterations per step (each one a substep with its own integration).
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel sweeps per solver iteration.
    pub pgs_iterations: usize,
    /// Natural frequency of the contacts' softness (Hz).
    pub contact_frequency: f64,
    /// Static friction between the finger pads and the rock holds position, not only
    /// velocity ([`GraspFriction`]).
    pub anchored_friction: bool,
}

impl Physics {
    /// The default settings at another physics step.
    pub fn with_step(step: f64) -> Self {
        Physics {
            step,
            ..Physics::default()
        }
    }
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            step: DEFAULT_PHYSICS_STEP,
            // four cost 3.6x as much and hold the rock no better (measured with the swing)
            solver_iterations: 1,
            pgs_iterations: 1,
            contact_frequency: 200.0,
            anchored_friction: true,
        }
    }
}

/// Builds the scene. `q0` and `width0` are the initial posture and finger-pad distance.
pub fn build(
    arm: &Arm,
    scene: &Scene,
    q0: &[f64; N_JOINTS],
    width0: f64,
    physics: &Physics,
) -> World {
    let mut bodies = RigidBodySet::new();
    let mut colliders = ColliderSet::new();
    let robot = &arm.robot;
    let fingers: Vec<usize> = arm
        .finger_joints
        .iter()
        .map(|j| robot.joints[*j].child)
        .collect();
    // the spinner's disc joints and discs (left, right): the discs are part of their
    // fingers' pads
    let disc_joints: Vec<usize> = arm.spinner.iter().flat_map(|s| s.joints()).collect();
    let discs: Vec<usize> = disc_joints.iter().map(|j| robot.joints[*j].child).collect();
    let links = link_bodies(arm, &mut bodies);
    let stops = link_colliders(arm, &links, &fingers, &discs, &mut bodies, &mut colliders);
    let (multibody_joints, handles) = robot_joints(arm, &links);
    let mut multibody_joints = multibody_joints;
    let joint_handle = |k: usize| handles.iter().find(|(i, _)| *i == k).expect("inserted").1;
    let joints: [MultibodyJointHandle; N_COORDS] =
        std::array::from_fn(|i| joint_handle(joint_index(arm, i)));
    let spinner = arm
        .spinner
        .map(|s| spinner_joints(arm, &s, physics, &joint_handle));
    let all_joints: Vec<(usize, MultibodyJointHandle)> = (0..N_COORDS)
        .map(|i| (joint_index(arm, i), joints[i]))
        .chain(disc_joints.iter().map(|&j| (j, joint_handle(j))))
        .collect();
    // armature and damping per degree of freedom
    for (j, h) in all_joints {
        let jd = &robot.joints[j];
        let (mb, link_id) = multibody_joints.get_mut(h).expect("inserted");
        let dof = mb.link(link_id).expect("link").assembly_id();
        mb.armature_mut()[dof] = jd.armature;
        mb.damping_mut()[dof] = jd.damping;
    }
    let (rock, rock_collider) = table_and_rock(scene, &mut bodies, &mut colliders);
    let link_body = links.body;
    let finger_colliders: [Vec<ColliderHandle>; 2] = std::array::from_fn(|i| {
        let mut c = vec![bodies[link_body[fingers[i]]].colliders()[0]];
        if let Some(d) = discs.get(i) {
            c.extend_from_slice(bodies[link_body[*d]].colliders());
        }
        c
    });
    let grasp_friction = GraspFriction::new(
        &colliders,
        rock_collider,
        &finger_colliders,
        stops,
        physics.anchored_friction,
    );
    let mut world = World {
        params: integration_parameters(physics),
        islands: IslandManager::new(),
        broad_phase: BroadPhaseBvh::new(),
        narrow_phase: NarrowPhase::new(),
        bodies,
        colliders,
        impulse_joints: ImpulseJointSet::new(),
        multibody_joints,
        ccd: CCDSolver::new(),
        pipeline: PhysicsPipeline::new(),
        link_body,
        frame_in_body: links.frame_in_owner,
        joints,
        rock,
        rock_collider,
        grasp_friction,
        finger_colliders,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        applied: [0.0; N_COORDS],
        spinner,
        spin_torque: 0.0,
        spin_integral: 0.0,
        finger_setpoint: None,
        subtrees: std::array::from_fn(|i| subtree(robot, robot.joints[joint_index(arm, i)].child)),
    };
    let mut all = [0.0; N_COORDS];
    all[..N_JOINTS].copy_from_slice(q0);
    all[F1] = width0 / 2.0;
    all[F2] = width0 / 2.0;
    world.set_coordinates(&all);
    world
}

/// The robot's rigid bodies: one per link that is not welded to its parent.
struct LinkBodies {
    /// Each link's body (a welded link's is its parent's).
    body: Vec<RigidBodyHandle>,
    /// Each link's frame in its body's.
    frame_in_owner: Vec<Isometry3<f64>>,
}

/// Inserts the robot's bodies at the zero posture. A link welded to its parent (the gripper
/// body on link 7) is part of its parent's rigid body, not a link of its own: every
/// multibody link costs a term of the mass matrix and of its Jacobians each step
/// (docs/arm.md), and a fixed joint of a reduced-coordinate multibody is exactly such a merge.
fn link_bodies(arm: &Arm, bodies: &mut RigidBodySet) -> LinkBodies {
    let robot = &arm.robot;
    let poses = arm.link_poses(&[0.0; N_JOINTS], [0.0, 0.0]);
    let mut owner: Vec<usize> = (0..robot.links.len()).collect();
    let mut frame_in_owner = vec![Isometry3::identity(); robot.links.len()];
    for j in &robot.joints {
        if j.kind == JointKind::Fixed {
            owner[j.child] = owner[j.parent];
            frame_in_owner[j.child] = frame_in_owner[j.parent] * j.origin;
        }
    }
    let mass_of = |l: usize| {
        let m = &robot.links[l].mass;
        MassProperties::with_inertia_matrix(to_vec(&m.com), m.mass, to_mat(&m.inertia))
            .transform_by(&to_pose(&frame_in_owner[l]))
    };
    let mut link_body: Vec<Option<RigidBodyHandle>> = vec![None; robot.links.len()];
    for i in (0..robot.links.len()).filter(|i| owner[*i] == *i) {
        let builder = if i == robot.root {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
        };
        let mut mp = mass_of(i);
        for l in (0..robot.links.len()).filter(|l| *l != i && owner[*l] == i) {
            mp += mass_of(l);
        }
        let body = bodies.insert(
            builder
                .pose(to_pose(&poses[i]))
                .additional_mass_properties(mp)
                .can_sleep(false),
        );
        link_body[i] = Some(body);
    }
    LinkBodies {
        body: (0..robot.links.len())
            .map(|l| link_body[owner[l]].expect("every owner has a body"))
            .collect(),
        frame_in_owner,
    }
}

/// Inserts every link's collision shapes on its body; returns the back stop's faces
/// ([`models::Hand::is_back_stop_face`]).
fn link_colliders(
    arm: &Arm,
    links: &LinkBodies,
    fingers: &[usize],
    discs: &[usize],
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> Vec<ColliderHandle> {
    let mut stops = Vec::new();
    for (i, link) in arm.robot.links.iter().enumerate() {
        let body = links.body[i];
        let is_finger = fingers.contains(&i) || discs.contains(&i);
        let (member, filter) = if is_finger {
            (FINGERS, ROCK | TABLE)
        } else {
            (ARM, TABLE | ROCK)
        };
        for c in &link.collisions {
            // parry's cylinder axis is its y, a URDF cylinder's its z: turned into place in
            // the collision's own frame (a builder's `rotation` would be overwritten by its
            // `position`)
            let y_to_z = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2);
            let (shape, local) = match c.shape {
                models::Shape::Box { half_extents: h } => (
                    ColliderBuilder::cuboid(h.x, h.y, h.z),
                    UnitQuaternion::identity(),
                ),
                models::Shape::Capsule {
                    radius,
                    half_length,
                } => (
                    ColliderBuilder::capsule_z(half_length, radius),
                    UnitQuaternion::identity(),
                ),
                models::Shape::Cylinder {
                    radius,
                    half_length,
                } => (ColliderBuilder::cylinder(half_length, radius), y_to_z),
                models::Shape::Sphere { radius } => {
                    (ColliderBuilder::ball(radius), UnitQuaternion::identity())
                }
            };
            let handle = colliders.insert_with_parent(
                shape
                    .position(to_pose(&(links.frame_in_owner[i] * c.origin * local)))
                    .density(0.0)
                    // the URDF's own (the thrower's roller faces), the pair's coefficient
                    // unless the other surface's is lower; else the pads' 1.0 and the arm's
                    // 0.5, averaged with the other's (rapier's default)
                    .friction(c.friction.unwrap_or(if is_finger { 1.0 } else { 0.5 }))
                    .friction_combine_rule(if c.friction.is_some() {
                        CoefficientCombineRule::Min
                    } else {
                        CoefficientCombineRule::Average
                    })
                    .collision_groups(InteractionGroups::new(
                        member,
                        filter,
                        InteractionTestMode::And,
                    )),
                body,
                bodies,
            );
            if !is_finger && arm.hand.is_back_stop_face(c) {
                stops.push(handle);
            }
        }
    }
    stops
}

/// The robot's joints as one reduced-coordinate multibody (welded links merged into their
/// parents' bodies), with the published position limits and the finger stroke as joint stops
/// and self-contacts off; returns the set and each model joint's handle by its index.
fn robot_joints(
    arm: &Arm,
    links: &LinkBodies,
) -> (MultibodyJointSet, Vec<(usize, MultibodyJointHandle)>) {
    let robot = &arm.robot;
    let mut multibody_joints = MultibodyJointSet::new();
    let mut handles = Vec::new();
    for (k, j) in robot.joints.iter().enumerate() {
        if j.kind == JointKind::Fixed {
            continue; // merged into the parent's body
        }
        // joint frame: X along the URDF axis (child coordinates)
        let r_axis =
            UnitQuaternion::rotation_between(&Vector3::x(), &j.axis).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
            });
        let frame2 = Isometry3::from_parts(nalgebra::Translation3::identity(), r_axis);
        let frame1 = links.frame_in_owner[j.parent] * j.origin * frame2;
        let locked = match j.kind {
            JointKind::Revolute => JointAxesMask::LOCKED_REVOLUTE_AXES,
            JointKind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
            JointKind::Fixed => JointAxesMask::LOCKED_FIXED_AXES,
        };
        let mut builder = GenericJointBuilder::new(locked)
            .local_frame1(to_pose(&frame1))
            .local_frame2(to_pose(&frame2))
            .contacts_enabled(false);
        builder = match j.kind {
            // a continuous joint (the spinner's discs) has none
            JointKind::Revolute if j.limits.lower.is_finite() && j.limits.upper.is_finite() => {
                builder.limits(JointAxis::AngX, [j.limits.lower, j.limits.upper])
            }
            JointKind::Revolute => builder,
            JointKind::Prismatic => {
                builder.limits(JointAxis::LinX, [j.limits.lower, j.limits.upper])
            }
            JointKind::Fixed => builder,
        };
        let joint = builder.build();
        let h = multibody_joints
            .insert(links.body[j.parent], links.body[j.child], joint, true)
            .expect("the models tree is a tree");
        handles.push((k, h));
    }
    let mb_index = multibody_joints
        .rigid_body_link(links.body[robot.root])
        .expect("the root is part of the multibody")
        .multibody;
    multibody_joints
        .get_multibody_mut(mb_index)
        .expect("multibody")
        .set_self_contacts_enabled(false);
    (multibody_joints, handles)
}

/// The spinner's joints and its drive's speed loop, a PI as a motor controller's (explicit, as
/// the servo): the stiffest proportional gain the explicit loop allows, the one at which a
/// step brings the disc turning alone exactly to its target (gain dt / rotor inertia = 1; 2 is
/// unstable). Holding the stone (3.4e-5 kg m^2 for the default one) its time constant is then
/// 12 ms at a 1 ms physics step and 3 ms at 0.25 ms. Stiffness is what holds a seated stone's
/// turn against the swing's angular acceleration: with the gain capped at 100 rad/s for disc
/// and stone (3.7e-3 N m s, as before) the seed throw's disc lagged the hand by 18 rad/s and
/// the stone left at +18.7 rad/s about its axis instead of the hand's -28, having rolled 13 mm
/// along the V (docs/arm.md, "The spinner"). The integral, overdamped, takes out the speed
/// lost to the V's rollers.
fn spinner_joints(
    arm: &Arm,
    s: &models::Spinner,
    physics: &Physics,
    joint_handle: &impl Fn(usize) -> MultibodyJointHandle,
) -> SpinnerJoints {
    let driven = &arm.robot.joints[s.driven];
    let rotor = driven.armature + arm.robot.links[driven.child].mass.inertia[(0, 0)];
    let gain = rotor / physics.step;
    SpinnerJoints {
        driven: joint_handle(s.driven),
        idler: joint_handle(s.idler),
        driven_joint: s.driven,
        gain,
        integral_gain: gain * 2.0,
        effort: driven.limits.effort,
        speed: driven.limits.velocity,
    }
}

/// Inserts the table (fixed) and the rock (a dynamic cylinder with continuous collision
/// detection); returns the rock's body and collider.
fn table_and_rock(
    scene: &Scene,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> (RigidBodyHandle, ColliderHandle) {
    let t = &scene.table;
    let table_body = bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
        t.center[0],
        t.center[1],
        t.center[2],
    )));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(t.size[0] / 2.0, t.size[1] / 2.0, t.size[2] / 2.0)
            .friction(t.friction)
            .collision_groups(InteractionGroups::new(
                TABLE,
                ARM | FINGERS | ROCK,
                InteractionTestMode::And,
            )),
        table_body,
        bodies,
    );
    let r = &scene.rock;
    let rock = bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(Vector::new(r.position[0], r.position[1], r.position[2]))
            .additional_mass_properties(rock_mass(r.mass, r.radius, r.thickness))
            .ccd_enabled(true)
            .can_sleep(false),
    );
    // parry's cylinder axis is y; the rock's axis is its body z
    let rock_collider = colliders.insert_with_parent(
        ColliderBuilder::cylinder(r.thickness / 2.0, r.radius)
            .rotation(Vector::X * FRAC_PI_2)
            .density(0.0)
            .friction(r.friction)
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            .collision_groups(InteractionGroups::new(
                ROCK,
                ARM | FINGERS | TABLE,
                InteractionTestMode::And,
            )),
        rock,
        bodies,
    );
    (rock, rock_collider)
}

/// rapier's integration parameters for `physics`.
fn integration_parameters(physics: &Physics) -> IntegrationParameters {
    let mut params = IntegrationParameters {
        dt: physics.step,
        num_solver_iterations: physics.solver_iterations,
        num_internal_pgs_iterations: physics.pgs_iterations,
        ..IntegrationParameters::default()
    };
    params.contact_softness.natural_frequency = physics.contact_frequency;
    // Contact recycling (rapier 0.36, on by default) keeps a pair's contact points, with the
    // solver's anchors and normal frozen, while the pair's relative pose drifts less than
    // 5 cm: at the scale of a gripper that made fingers push on a rock 10-20 mm away and
    // stall the fingers there. Every pair is updated every step instead.
    params.contact_recycling = false;
    params
}

fn colliders_parent(colliders: &ColliderSet, c: ColliderHandle) -> RigidBodyHandle {
    colliders[c]
        .parent()
        .expect("the fingers' colliders are attached")
}

/// Mass properties of a solid disc of axis body z.
pub fn rock_mass(mass: f64, radius: f64, thickness: f64) -> MassProperties {
    let (transverse, axial) = models::disc_inertia(mass, radius, thickness);
    MassProperties::new(
        Vector::ZERO,
        mass,
        Vector::new(transverse, transverse, axial),
    )
}

impl World {
    fn dof(&self, i: usize) -> (MultibodyIndex, usize) {
        let link = self
            .multibody_joints
            .rigid_body_link(self.joint_child_body(i))
            .expect("joint body");
        let mb = self
            .multibody_joints
            .get_multibody(link.multibody)
            .expect("mb");
        (
            link.multibody,
            mb.link(link.id).expect("link").assembly_id(),
        )
    }

    fn joint_child_body(&self, i: usize) -> RigidBodyHandle {
        let (mb, id) = self.multibody_joints.get(self.joints[i]).expect("joint");
        mb.link(id).expect("link").rigid_body_handle()
    }

    fn multibody(&self) -> &Multibody {
        let (mb, _) = self.multibody_joints.get(self.joints[0]).expect("joint");
        mb
    }

    /// The nine joint coordinates (seven arm angles, two finger openings) and velocities.
    pub fn coordinates(&self) -> ([f64; N_COORDS], [f64; N_COORDS]) {
        let mb = self.multibody();
        let mut q = [0.0; N_COORDS];
        let mut qd = [0.0; N_COORDS];
        for i in 0..N_COORDS {
            let (_, id) = self.multibody_joints.get(self.joints[i]).expect("joint");
            let link = mb.link(id).expect("link");
            let coords = link.joint().coords();
            q[i] = if i < N_JOINTS { coords[3] } else { coords[0] };
            qd[i] = mb.joint_velocity(link)[0];
        }
        (q, qd)
    }

    /// rapier's joint-space inertia matrix at the current configuration, armature included,
    /// in joint order (seven arm joints, two fingers): the matrix the multibody's dynamics
    /// and its contact constraints are solved with (reassembled by rapier at `dt = 0`, so
    /// without the implicit damping term, and recovered from its LU factors). For tests
    /// against an independent inverse dynamics.
    pub fn joint_space_inertia(&mut self) -> nalgebra::SMatrix<f64, N_COORDS, N_COORDS> {
        let (dofs, mb) = self.factored_multibody();
        let lu = mb.inv_augmented_mass();
        let mut m = lu.l() * lu.u();
        lu.p().inv_permute_rows(&mut m);
        nalgebra::SMatrix::from_fn(|r, c| m[(dofs[r], dofs[c])])
    }

    /// The inverse of [`Self::joint_space_inertia`] as rapier multiplies constraint rows by
    /// it (its explicit inverse, formed once per step), in the same joint order. For tests.
    pub fn joint_space_inverse_inertia(&mut self) -> nalgebra::SMatrix<f64, N_COORDS, N_COORDS> {
        let (dofs, mb) = self.factored_multibody();
        let inv = mb.inv_augmented_mass_dense();
        nalgebra::SMatrix::from_fn(|r, c| inv[(dofs[r], dofs[c])])
    }

    /// The multibody with its mass matrix assembled and factored at the current
    /// configuration, and each coordinate's degree of freedom in it (joint order).
    fn factored_multibody(&mut self) -> ([usize; N_COORDS], &mut Multibody) {
        let dofs: [usize; N_COORDS] = std::array::from_fn(|i| self.dof(i).1);
        let (index, _) = self.dof(0);
        let mb = self
            .multibody_joints
            .get_multibody_mut(index)
            .expect("multibody");
        mb.dof_inverse_inertia(&self.bodies);
        (dofs, mb)
    }

    /// Turns the arm's joint stops at the published position limits on or off (the fingers
    /// keep their stroke limits). Off means stops at +-100 rad, i.e. none in practice.
    pub fn set_arm_position_limits(&mut self, arm: &Arm, on: bool) {
        for i in 0..N_JOINTS {
            let l = arm.robot.joints[arm.arm_joints[i]].limits;
            let range = if on {
                [l.lower, l.upper]
            } else {
                [-100.0, 100.0]
            };
            let (mb, id) = self
                .multibody_joints
                .get_mut(self.joints[i])
                .expect("joint");
            mb.link_mut(id)
                .expect("link")
                .joint
                .data
                .set_limits(JointAxis::AngX, range);
        }
    }

    /// Moves the joints to `q` at rest (initialisation).
    pub fn set_coordinates(&mut self, target: &[f64; N_COORDS]) {
        let (q, _) = self.coordinates();
        let (index, _) = self.dof(0);
        let ndofs = self.multibody().ndofs();
        let mut disp = vec![0.0; ndofs];
        for i in 0..N_COORDS {
            let (_, dof) = self.dof(i);
            disp[dof] = target[i] - q[i];
        }
        let mb = self.multibody_joints.get_multibody_mut(index).expect("mb");
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.bodies, false);
        mb.update_rigid_bodies(&mut self.bodies, true);
        // the fingers' set-point starts again where they now are
        self.finger_setpoint = None;
    }

    /// World poses of the links of the arm model (for the grasp frame and gravity
    /// compensation), as rapier has them.
    pub fn link_pose(&self, link: usize) -> Isometry3<f64> {
        from_pose(self.bodies[self.link_body[link]].position()) * self.frame_in_body[link]
    }

    pub fn link_velocity(&self, link: usize, point: &Vector3<f64>) -> Vector3<f64> {
        from_vec(self.bodies[self.link_body[link]].velocity_at_point(to_vec(point)))
    }

    /// The joint torques the servo applies at the current state for `cmd`: the arm's PD plus
    /// gravity compensation plus feed-forward (clipped to the efforts with limits on), and
    /// the fingers' force-limited opening and centring drives.
    pub fn servo_torques(&self, arm: &Arm, servo: &Servo, cmd: &Commands) -> [f64; N_COORDS] {
        self.servo_torques_and_setpoint(arm, servo, cmd).0
    }

    /// The fingers' set-point for this step (half the width between the pads, m). Closing,
    /// the commanded half-width is approached at the fingers' speed limit (their joints' URDF
    /// velocity, 0.21 m/s each for the WSG 50: its published 420 mm/s, the rate Drake's
    /// `SchunkWsgTrajectoryGenerator` ramps the commanded width at); without it the
    /// force-limited PD, its set-point at once at the far side of the stone, closed the
    /// fingers at 4.6 m/s and the pads passed 3.7 mm into the default stone's 6 mm before its
    /// contacts stopped them (docs/arm.md). Squeezing, the set-point goes on to the command (0
    /// for a grasp) and the PD saturates at the force limit: a constant grip force, as the
    /// gripper's force control holds it. Opening, the set-point is the command at once and the
    /// force limit drives the fingers open, as Drake's `SchunkWsgPositionController` does:
    /// the release ends the squeeze within a step. (Opening at the speed limit too, the pads
    /// unloaded over 2-3 ms and kicked the default throw's stone: -0.6 % of its speed and 5.4
    /// rad/s of tumble, its skip lost; docs/arm.md.)
    /// `mean` is the fingers' present mean opening (half the width between the pads).
    fn finger_setpoint(&self, arm: &Arm, cmd: &Commands, mean: f64) -> f64 {
        let target = 0.5 * cmd.width.clamp(0.0, 0.11);
        let speed = arm.robot.joints[arm.finger_joints[0]].limits.velocity;
        let from = self.finger_setpoint.unwrap_or(mean);
        if target >= from || !(speed > 0.0 && speed.is_finite()) {
            return target;
        }
        (from - speed * self.params.dt).max(target)
    }

    /// [`World::servo_torques`] and the fingers' set-point they follow this step (which
    /// [`World::step`] keeps for the next).
    fn servo_torques_and_setpoint(
        &self,
        arm: &Arm,
        servo: &Servo,
        cmd: &Commands,
    ) -> ([f64; N_COORDS], f64) {
        let (q, qd) = self.coordinates();
        let gravity = if servo.gravity_compensation {
            self.gravity_torques_now(arm)
        } else {
            [0.0; N_COORDS]
        };
        let limits = arm.arm_limits();
        let mut tau = [0.0; N_COORDS];
        for i in 0..N_JOINTS {
            let t = servo.kp[i] * (cmd.q[i] - q[i])
                + servo.kd[i] * (cmd.qd[i] - qd[i])
                + cmd.tau_ff[i]
                + gravity[i];
            tau[i] = if servo.limits {
                t.clamp(-limits[i].effort, limits[i].effort)
            } else {
                t
            };
        }
        // Fingers, as Drake's WSG controller: a force-limited PD on the opening (each finger
        // towards its set-point `half`; positive force opens) and an unlimited PD, same
        // gains, that keeps the two fingers symmetric, as the real gripper's single drive
        // does. Without it the squeezed rock and both saturated fingers float together
        // between the pads under the swing's loads (5 mm for the 0.25 kg puck, docs/arm.md).
        let mean = 0.5 * (q[F1] + q[F2]);
        let half = self.finger_setpoint(arm, cmd, mean);
        let mean_rate = 0.5 * (qd[F1] + qd[F2]);
        let opening = (servo.finger_kp * (half - mean) - servo.finger_kd * mean_rate
            + 0.5 * (gravity[F1] + gravity[F2]))
            .clamp(-servo.force_limit, servo.force_limit);
        let asymmetry = 0.5 * (q[F1] - q[F2]);
        let asymmetry_rate = 0.5 * (qd[F1] - qd[F2]);
        let centring = -servo.finger_kp * asymmetry - servo.finger_kd * asymmetry_rate
            + 0.5 * (gravity[F1] - gravity[F2]);
        tau[F1] = opening + centring;
        tau[F2] = opening - centring;
        (tau, half)
    }

    /// Reports `tau` as the torques applied (before the first step: the torques the first
    /// step will apply, so that the output is true from the start).
    pub fn set_applied(&mut self, tau: [f64; N_COORDS]) {
        self.applied = tau;
    }

    /// One physics step with the servo: commands in, external force and torque on the rock
    /// (world frame, about its centre of mass).
    pub fn step(
        &mut self,
        arm: &Arm,
        servo: &Servo,
        cmd: &Commands,
        rock_force: &Vector3<f64>,
        rock_torque: &Vector3<f64>,
    ) {
        let (tau, half) = self.servo_torques_and_setpoint(arm, servo, cmd);
        self.finger_setpoint = Some(half);
        for b in self.link_body.iter() {
            let body = &mut self.bodies[*b];
            body.reset_forces(false);
            body.reset_torques(false);
        }
        for (i, t) in tau.iter().enumerate() {
            self.apply_joint_effort(arm, joint_index(arm, i), *t);
        }
        self.applied = tau;
        if let Some(sp) = self.spinner {
            let target = cmd.spin.clamp(-sp.speed, sp.speed);
            let error = target - self.spin_rate();
            let wanted = sp.gain * error + sp.integral_gain * self.spin_integral;
            let t = wanted.clamp(-sp.effort, sp.effort);
            // anti-windup: the integral grows only while the drive is not saturated (or
            // while the error would bring it out of saturation)
            if t == wanted || error.signum() != wanted.signum() {
                self.spin_integral += error * self.params.dt;
            }
            self.apply_joint_effort(arm, sp.driven_joint, t);
            self.spin_torque = t;
        }
        let rock = &mut self.bodies[self.rock];
        rock.reset_forces(false);
        rock.reset_torques(false);
        rock.add_force(to_vec(rock_force), true);
        rock.add_torque(to_vec(rock_torque), true);
        self.grasp_friction.rate = self.params.contact_softness.erp_inv_dt(self.params.dt);
        self.pipeline.step(
            to_vec(&self.gravity),
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut SoftBodySet::new(),
            &mut self.ccd,
            &self.grasp_friction,
            &(),
        );
        self.grasp_friction
            .update(&self.narrow_phase, &self.colliders, &self.bodies);
    }

    /// Effort of `models` joint `joint` as equal and opposite wrenches on child and parent.
    fn apply_joint_effort(&mut self, arm: &Arm, joint: usize, effort: f64) {
        let j = &arm.robot.joints[joint];
        let child = self.link_body[j.child];
        let parent = self.link_body[j.parent];
        let child_pose = *self.bodies[child].position();
        let axis_world = child_pose.rotation * to_vec(&j.axis.into_inner());
        match j.kind {
            JointKind::Revolute => {
                self.bodies[child].add_torque(axis_world * effort, true);
                self.bodies[parent].add_torque(-axis_world * effort, true);
            }
            JointKind::Prismatic => {
                let point = self.bodies[child].center_of_mass();
                self.bodies[child].add_force(axis_world * effort, true);
                self.bodies[parent].add_force_at_point(-axis_world * effort, point, true);
            }
            JointKind::Fixed => {}
        }
    }

    /// Torques (and finger forces) that hold the arm and gripper against gravity at this
    /// posture: tau_j = -sum over links after j of m g . d(com)/dq_j.
    pub fn gravity_torques(
        &self,
        arm: &Arm,
        q: &[f64; N_JOINTS],
        fingers: [f64; 2],
    ) -> [f64; N_COORDS] {
        let poses = arm.link_poses(q, fingers);
        self.gravity_torques_at(arm, |l| poses[l])
    }

    /// [`World::gravity_torques`] at the world's posture, from rapier's own link poses (no
    /// forward kinematics, no allocation: it runs every physics step; rapier's world centres
    /// of mass are only refreshed inside its step, so they are not used).
    pub(crate) fn gravity_torques_now(&self, arm: &Arm) -> [f64; N_COORDS] {
        self.gravity_torques_at(arm, |l| self.link_pose(l))
    }

    /// The gravity torques with the links at `pose(link)`: for joint j,
    /// `-g . d(sum of m c over the links it moves)/dq_j`. Each link's pose and mass moment
    /// `m c` is computed once (on the stack for up to [`MAX_CACHED_LINKS`] links; the
    /// subtrees visit every link several times).
    fn gravity_torques_at(
        &self,
        arm: &Arm,
        pose: impl Fn(usize) -> Isometry3<f64>,
    ) -> [f64; N_COORDS] {
        let links = &arm.robot.links;
        let moment_of = |l: usize, pose: &Isometry3<f64>| {
            let m = &links[l].mass;
            m.mass * (pose * nalgebra::Point3::from(m.com)).coords
        };
        if links.len() > MAX_CACHED_LINKS {
            return self.gravity_torques_from(arm, &pose, |l| moment_of(l, &pose(l)));
        }
        let mut poses = [Isometry3::identity(); MAX_CACHED_LINKS];
        let mut moments = [Vector3::zeros(); MAX_CACHED_LINKS];
        for l in 0..links.len() {
            poses[l] = pose(l);
            moments[l] = moment_of(l, &poses[l]);
        }
        self.gravity_torques_from(arm, |l| poses[l], |l| moments[l])
    }

    fn gravity_torques_from(
        &self,
        arm: &Arm,
        pose: impl Fn(usize) -> Isometry3<f64>,
        moment: impl Fn(usize) -> Vector3<f64>,
    ) -> [f64; N_COORDS] {
        let robot = &arm.robot;
        let mut out = [0.0; N_COORDS];
        for (i, out_i) in out.iter_mut().enumerate() {
            let j = &robot.joints[joint_index(arm, i)];
            let frame = pose(j.child);
            let axis = frame.rotation * j.axis.into_inner();
            let (mut mass, mut moments) = (0.0, Vector3::zeros());
            for &l in &self.subtrees[i] {
                mass += robot.links[l].mass.mass;
                moments += moment(l);
            }
            let dcom = match j.kind {
                JointKind::Revolute => axis.cross(&(moments - mass * frame.translation.vector)),
                _ => mass * axis,
            };
            *out_i = -self.gravity.dot(&dcom);
        }
        out
    }

    /// Measured arm state.
    pub fn arm_state(&self) -> ArmState {
        let (q, qd) = self.coordinates();
        let mut s = ArmState::default();
        s.q.copy_from_slice(&q[..N_JOINTS]);
        s.qd.copy_from_slice(&qd[..N_JOINTS]);
        s.tau.copy_from_slice(&self.applied[..N_JOINTS]);
        s.width = q[F1] + q[F2];
        s.grip_force = -0.5 * (self.applied[F1] + self.applied[F2]);
        s.spin = self.spin_rate();
        s.spin_torque = self.spin_torque;
        s
    }

    /// Speed of the spinner's driven disc relative to its finger (rad/s; 0 without one).
    pub fn spin_rate(&self) -> f64 {
        self.disc_rate(|s| s.driven)
    }

    /// Speed of the spinner's idling disc relative to its finger (rad/s; 0 without one).
    pub fn idler_rate(&self) -> f64 {
        self.disc_rate(|s| s.idler)
    }

    fn disc_rate(&self, which: impl Fn(&SpinnerJoints) -> MultibodyJointHandle) -> f64 {
        let Some(sp) = &self.spinner else {
            return 0.0;
        };
        let (mb, id) = self.multibody_joints.get(which(sp)).expect("joint");
        mb.joint_velocity(mb.link(id).expect("link"))[0]
    }

    /// Rock position, orientation, velocity and angular velocity (world frame).
    pub fn rock_state(
        &self,
    ) -> (
        Vector3<f64>,
        UnitQuaternion<f64>,
        Vector3<f64>,
        Vector3<f64>,
    ) {
        let b = &self.bodies[self.rock];
        let pose = from_pose(b.position());
        (
            pose.translation.vector,
            pose.rotation,
            from_vec(b.linvel()),
            from_vec(b.angvel()),
        )
    }

    /// Places the rock (initialisation).
    pub fn set_rock_state(
        &mut self,
        p: &Vector3<f64>,
        q: &UnitQuaternion<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
    ) {
        let b = &mut self.bodies[self.rock];
        b.set_position(to_pose(&Isometry3::from_parts((*p).into(), *q)), true);
        b.set_linvel(to_vec(v), true);
        b.set_angvel(to_vec(w), true);
    }

    /// Puts the rock, at rest, between the finger pads: centre at the grasp point, flat faces
    /// towards the pads (the rock's axis along the finger motion, grasp x).
    pub fn place_rock_in_grasp(&mut self, arm: &Arm) {
        self.place_rock_ahead(arm, 0.0);
    }

    /// [`World::place_rock_in_grasp`] with the rock's centre `ahead` (m) beyond the grasp
    /// point along the approach, as the corner pick holds it (27 mm: the thrower's seat).
    pub fn place_rock_ahead(&mut self, arm: &Arm, ahead: f64) {
        let grasp = self.link_pose(arm.grasp_link) * arm.grasp_offset;
        let rot = grasp.rotation * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2);
        self.set_rock_state(
            &(grasp * nalgebra::Point3::new(0.0, ahead, 0.0)).coords,
            &rot,
            &Vector3::zeros(),
            &Vector3::zeros(),
        );
    }

    /// Active contacts: the two colliders and the total normal impulse of their last step
    /// (for diagnostics and tests).
    pub fn contacts(&self) -> Vec<(ColliderHandle, ColliderHandle, f64)> {
        self.narrow_phase
            .contact_pairs()
            .filter(|p| p.has_any_active_contact())
            .map(|p| {
                let impulse = p.total_impulse_magnitude();
                (p.collider1, p.collider2, impulse)
            })
            .collect()
    }

    /// Whether both fingers touch the rock: a finger's pad (or its spinner disc) and the rock are within 0.1 mm
    /// of each other (a geometric distance query). The narrow phase is not asked: it keeps
    /// contacts, and their last impulses, while the fingers open within its prediction
    /// distance, which would report a released rock as held for several milliseconds.
    pub fn rock_grasped(&self) -> bool {
        let rock = &self.colliders[self.rock_collider];
        // bounding spheres first: a pad farther than their radii from the rock cannot touch
        // it (the distance query was a twentieth of the arm's step)
        let sphere = |c: &Collider| {
            let s = c.shape().compute_local_bounding_sphere();
            (c.position().transform_point(s.center()), s.radius())
        };
        let (rock_centre, rock_radius) = sphere(rock);
        let touches = |f: &ColliderHandle| {
            let finger = &self.colliders[*f];
            let (centre, radius) = sphere(finger);
            if (centre - rock_centre).length() > radius + rock_radius + TOUCHING {
                return false;
            }
            rapier3d_f64::parry::query::distance(
                finger.position(),
                finger.shape(),
                rock.position(),
                rock.shape(),
            )
            .is_ok_and(|d| d.distance <= TOUCHING)
        };
        // each finger by its pad or its spinner disc
        self.finger_colliders
            .iter()
            .all(|side| side.iter().any(touches))
    }
}

/// Static friction that holds position between each finger pad and the rock.
///
/// rapier (like MuJoCo) solves friction on velocities: a sticking contact gets zero relative
/// tangential velocity at the start of the step, but the positions are then integrated
/// differently on the two sides (the fingers in joint space, along arcs; the free rock along
/// a straight line), so a rock held in a swinging hand drifts along the pads by about
/// `a dt^2` every step, towards the fingertips: 13 mm in a 4 s swing at 1 ms, in both
/// engines (docs/arm.md). Real static friction has no such drift. As in PhysX's friction
/// anchors, each pad keeps the rock's pose in the finger's frame from when the contact
/// began, and the friction constraint's target relative velocity (rapier's
/// `tangent_velocity`) pulls the rock's contact points back towards where that pose puts
/// them, at the rate of the contacts' own penetration correction. The friction impulse stays
/// inside the Coulomb cone: a rock that needs more than the cone allows still slides, and
/// after a step at the cone's edge the anchor moves to where the rock is (kinetic friction
/// has no memory of where sliding began).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GraspFriction {
    rock: ColliderHandle,
    /// The colliders that grip the rock: the pads and the spinner's discs.
    fingers: Vec<ColliderHandle>,
    /// The body each one's anchor is kept in: a pad's own; for a disc its finger's, and the
    /// anchor then holds only where the rock's centre is, not how far it has turned (a disc
    /// anchored in its own turning frame would drag a rock whose centre is a hair off its
    /// axis round in a circle, against the V: 20-40 N in the spin-up test, measured; the
    /// turning is left to the velocity-level friction, which carries the rock round with the
    /// disc as long as it sticks).
    frames: Vec<RigidBodyHandle>,
    centre_only: Vec<bool>,
    /// The rock's pose in each one's frame while it sticks.
    anchors: Vec<Option<Isometry3<f64>>>,
    /// Off: plain velocity-level friction.
    anchored: bool,
    /// The hand's back stop (the thrower's V faces), and the normals (world, from the face
    /// towards the rock) of those the rock touched after the last step: an anchor never pulls
    /// the rock into a face it rests on. Anchored in the fingers' frames a hair inside where
    /// the V's soft contact puts the stone, the anchors pressed it into the V with up to 45 N
    /// through a swing, which the V gave back as a kick when the hand opened (2.99 to 3.12
    /// m/s for a spinning stone in the planner's physical loop), and with 8 N beyond the
    /// stone's weight in the spin-up test (the rollers' drag then 3.4 times their share under
    /// the weight alone).
    stops: Vec<ColliderHandle>,
    stop_normals: Vec<Vector3<f64>>,
    /// Correction rate (1/s), the contacts' error reduction over the step.
    rate: f64,
}

/// How far off a spinner disc's axis the stone's centre may be with the disc's rubber face
/// taking up the offset in shear instead of dragging the stone round (m).
const ECCENTRICITY_TAKEN_UP: f64 = 5e-4;
/// A contact at this fraction of the Coulomb cone or more is sliding.
const SLIDING: f64 = 0.999;
/// A pad touches the rock when a contact point is this close or closer (m; the same
/// threshold as [`World::rock_grasped`]).
const TOUCHING: f64 = 1e-4;

impl GraspFriction {
    /// The grasp's friction between the rock and `fingers` (each side's colliders, its pad
    /// first, then its spinner disc's), with the back stop's faces `stops`; `anchored` off
    /// leaves plain velocity-level friction.
    fn new(
        colliders: &ColliderSet,
        rock: ColliderHandle,
        fingers: &[Vec<ColliderHandle>; 2],
        stops: Vec<ColliderHandle>,
        anchored: bool,
    ) -> GraspFriction {
        // each side's first collider is its pad, on the finger's body
        let frames: Vec<RigidBodyHandle> = fingers
            .iter()
            .flat_map(|side| {
                let pad = colliders_parent(colliders, side[0]);
                side.iter().map(move |_| pad)
            })
            .collect();
        GraspFriction {
            rock,
            anchors: vec![None; fingers.iter().map(Vec::len).sum()],
            fingers: fingers.iter().flatten().copied().collect(),
            frames,
            centre_only: fingers
                .iter()
                .flat_map(|side| side.iter().enumerate().map(|(k, _)| k > 0))
                .collect(),
            anchored,
            stops,
            stop_normals: Vec::new(),
            rate: 0.0,
        }
    }

    /// Which pad a collider pair is and whether the rock is the pair's second collider.
    fn pad(&self, c1: ColliderHandle, c2: ColliderHandle) -> Option<(usize, bool)> {
        let (finger, rock_second) = if c2 == self.rock {
            (c1, true)
        } else if c1 == self.rock {
            (c2, false)
        } else {
            return None;
        };
        self.fingers
            .iter()
            .position(|f| *f == finger)
            .map(|k| (k, rock_second))
    }

    /// After a step: a pad that touches the rock and did not slide keeps its anchor (or gets
    /// one where the rock is now); one that slid is re-anchored where the rock is; one that
    /// no longer touches has none.
    fn update(&mut self, narrow: &NarrowPhase, colliders: &ColliderSet, bodies: &RigidBodySet) {
        if !self.anchored {
            return;
        }
        self.stop_normals.clear();
        for &stop in &self.stops {
            let Some(pair) = narrow.contact_pair(stop, self.rock) else {
                continue;
            };
            for m in pair.manifolds() {
                if m.points.iter().any(|pt| pt.dist <= TOUCHING) {
                    // the manifold's normal points from collider1 to collider2
                    let n = from_vec(m.data.normal);
                    self.stop_normals
                        .push(if pair.collider2 == self.rock { n } else { -n });
                }
            }
        }
        let rock_pose = || {
            colliders[self.rock]
                .parent()
                .map(|b| from_pose(bodies[b].position()))
        };
        for k in 0..self.fingers.len() {
            let finger = self.fingers[k];
            let pair = narrow.contact_pair(finger, self.rock);
            // touching, not merely within the narrow phase's prediction distance (2 cm: a
            // finger that approaches or passes the rock has speculative contacts with it)
            let touching = pair.is_some_and(|p| {
                p.manifolds()
                    .iter()
                    .any(|m| m.points.iter().any(|pt| pt.dist <= TOUCHING))
            });
            if !touching {
                self.anchors[k] = None;
                continue;
            }
            // the pad's resultant friction against the cone of its resultant normal force
            // (single points at a face's edge carry little normal force and reach their own
            // cone while the pad as a whole sticks)
            let sliding = pair.is_some_and(|p| {
                p.manifolds().iter().any(|m| {
                    let normal: f64 = m.points.iter().map(|pt| pt.data.impulse).sum();
                    let tangent = m.points.iter().fold(nalgebra::Vector2::zeros(), |t, pt| {
                        t + pt.data.tangent_impulse
                    });
                    normal > 0.0 && tangent.norm() >= SLIDING * m.data.friction * normal
                })
            });
            if self.anchors[k].is_none() || sliding {
                let Some(rock) = rock_pose() else {
                    continue;
                };
                let frame = from_pose(bodies[self.frames[k]].position());
                self.anchors[k] = Some(frame.inverse() * rock);
            }
        }
    }
}

impl PhysicsHooks for GraspFriction {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        if !self.anchored {
            return;
        }
        let Some((k, rock_second)) = self.pad(context.collider1, context.collider2) else {
            return;
        };
        let Some(anchor) = self.anchors[k] else {
            return;
        };
        let Some(rb) = context.colliders[self.rock].parent() else {
            return;
        };
        let finger = from_pose(context.bodies[self.frames[k]].position());
        let rock = from_pose(context.bodies[rb].position());
        let target = finger * anchor;
        let centre_only = self.centre_only[k];
        // a disc's centre and angular velocity (world), for the offset it takes up below
        let disc = if centre_only {
            let collider = if rock_second {
                context.collider1
            } else {
                context.collider2
            };
            context.colliders[collider].parent().map(|b| {
                let body = &context.bodies[b];
                (
                    from_pose(body.position()).translation.vector,
                    from_vec(body.angvel()),
                )
            })
        } else {
            None
        };
        let rate = self.rate;
        let stop_normals = &self.stop_normals;
        let Some(m) = context.rigid_mut() else {
            return;
        };
        let n = from_vec(*m.normal);
        for c in m.solver_contacts.iter_mut().filter(|c| c.dist <= TOUCHING) {
            // the rock's material point at the contact, and where the anchored pose puts it
            let p =
                nalgebra::Point3::from(from_vec(if rock_second { c.anchor2 } else { c.anchor1 }));
            let e = if centre_only {
                rock.translation.vector - target.translation.vector
            } else {
                p - target * rock.inverse_transform_point(&p)
            };
            let e_t = e - n * n.dot(&e);
            // the solver drives (v1 - v2) . t to -tangent_velocity . t: the rock should move
            // by -e_t relative to the finger, but not into a back-stop face it rests on
            let mut v_rock = -e_t * rate;
            if let Some((disc_centre, disc_spin)) = disc {
                // a disc turning about an axis a hair off the stone's centre (the V's soft
                // contact holds it 0.1 mm off) would drag it round at spin x offset, against
                // the V: velocity-level friction then pressed the stone into one V face with
                // 21 N, which the face gave back as a kick at the release (2.99 to 3.18 m/s
                // for the 10 rev/s spinner test). The disc's rubber face takes up such an
                // offset in shear, up to ECCENTRICITY_TAKEN_UP; the rock is let slip by it
                let off = rock.translation.vector - disc_centre;
                let off = off - n * n.dot(&off);
                let off = off * (ECCENTRICITY_TAKEN_UP / off.norm()).min(1.0);
                v_rock -= disc_spin.cross(&off);
            }
            for s in stop_normals {
                let into = v_rock.dot(s);
                if into < 0.0 {
                    v_rock -= s * into;
                }
            }
            c.tangent_velocity = to_vec(&if rock_second { v_rock } else { -v_rock });
        }
    }
}

/// The `models` joint of the world's joint `i` (seven arm joints, then the two fingers).
fn joint_index(arm: &Arm, i: usize) -> usize {
    if i < N_JOINTS {
        arm.arm_joints[i]
    } else {
        arm.finger_joints[i - N_JOINTS]
    }
}

/// Links in the subtree rooted at `link` (itself included).
fn subtree(robot: &models::Robot, link: usize) -> Vec<usize> {
    let mut out = vec![link];
    let mut i = 0;
    while i < out.len() {
        let l = out[i];
        for j in &robot.joints {
            if j.parent == l {
                out.push(j.child);
            }
        }
        i += 1;
    }
    out
}

#[cfg(test)]
mod kinematics_skip_tests {
    //! The vendored rapier skips a step's first forward kinematics when nothing has changed
    //! the multibody since the last step ended with one (vendor/rapier3d-f64/PATCHES.md, 5).
    //! Both tests compare against a run that cannot skip, bit for bit.
    use super::*;
    use models::data_dir;

    fn moving_world() -> (Arm, World, Servo, impl Fn(usize) -> Commands) {
        let scene = Scene::load(data_dir()).unwrap();
        let arm = Arm::load(&scene, None).unwrap();
        let q0 = scene.robot.q0;
        let w = build(&arm, &scene, &q0, 0.08, &Physics::with_step(1e-3));
        // every joint moving: a 1 Hz sine of 0.2 rad about q0
        let cmd = move |k: usize| {
            let t = k as f64 * 1e-3;
            let s = (std::f64::consts::TAU * t).sin();
            Commands::hold(std::array::from_fn(|i| q0[i] + 0.2 * s), 0.06)
        };
        (arm, w, Servo::default(), cmd)
    }

    fn forget(w: &mut World) {
        let (index, _) = w.dof(0);
        w.multibody_joints
            .get_multibody_mut(index)
            .expect("multibody");
    }

    #[test]
    fn skipping_the_first_forward_kinematics_changes_no_bit() {
        let (arm, mut skips, servo, cmd) = moving_world();
        let mut always = skips.clone();
        let zero = Vector3::zeros();
        for k in 0..300 {
            forget(&mut always); // upstream: the pass runs every step
            always.step(&arm, &servo, &cmd(k), &zero, &zero);
            skips.step(&arm, &servo, &cmd(k), &zero, &zero);
        }
        let (a, b) = (always.arm_state(), skips.arm_state());
        assert!(a.q.iter().any(|q| *q != 0.0));
        assert_eq!(a, b);
    }

    #[test]
    fn coordinates_changed_between_steps_are_seen_by_the_next() {
        let (arm, mut w, servo, cmd) = moving_world();
        let zero = Vector3::zeros();
        for k in 0..100 {
            w.step(&arm, &servo, &cmd(k), &zero, &zero);
        }
        let (index, _) = w.dof(0);
        let ndofs = w.multibody().ndofs();
        let mut disp = vec![0.0; ndofs];
        disp[w.dof(1).1] = 0.1;
        // the same displacement, with (reference) and without the multibody's own forward
        // kinematics after it (the rigid bodies are left where they were in both, so this
        // crate's servo, which reads their poses, applies the same torques): if the step
        // skipped its first pass in `w`, its mass matrix and Jacobians would be those of the
        // posture before the displacement
        let mut reference = w.clone();
        let mb = w.multibody_joints.get_multibody_mut(index).unwrap();
        mb.apply_displacements(&disp);
        let mb = reference.multibody_joints.get_multibody_mut(index).unwrap();
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&reference.bodies, false);
        let q_displaced = reference.coordinates().0[1];
        w.step(&arm, &servo, &cmd(100), &zero, &zero);
        reference.step(&arm, &servo, &cmd(100), &zero, &zero);
        assert_eq!(w.arm_state(), reference.arm_state());
        // and the step started from the displaced posture (one step moves it a millimetre
        // of a radian at most)
        assert!((w.arm_state().q[1] - q_displaced).abs() < 5e-3);
    }
}
