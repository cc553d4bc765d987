//! Robot and scene data of skipsim, read into typed kinematic trees that the arm FMU and the
//! planner share.
//!
//! The data files live in `models/data/` (credits in `data/CREDITS.md`): `iiwa7.urdf`,
//! `iiwa14.urdf`, the two hands `wsg_50.urdf` and `thrower.urdf` ([`Hand`]) and `scene.toml`. FMUs ship them in their `resources/`
//! folder and read them from there; [`data_dir`] is the copy in this repository.
//!
//! - [`Robot`]: a URDF as links (mass properties, collision shapes) and joints (frames, axes,
//!   limits, damping, armature from the motor's gear ratio and rotor inertia).
//! - [`Scene`]: `scene.toml`: robot model and base, gripper mount and grasp frame, table,
//!   rock, water.
//! - [`Arm`]: the arm with the gripper mounted and the grasp frame, ready for kinematics.
//!
//! Every error names the file and, where it applies, the element.

pub mod robot;

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

pub use robot::{Collision, Joint, JointKind, Limits, Link, MassProperties, Robot, Shape};

/// An error reading model data.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{file}: {message}")]
    File { file: PathBuf, message: String },
    #[error("{file}: {element}: {message}")]
    Element {
        file: PathBuf,
        element: String,
        message: String,
    },
}

impl ModelError {
    pub(crate) fn file(file: impl Into<PathBuf>, message: impl ToString) -> Self {
        ModelError::File {
            file: file.into(),
            message: message.to_string(),
        }
    }
}

/// The `models/data` folder of this repository (for tests, tools and the command line; FMUs
/// read the copy in their resources).
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data")
}

/// The arm's joint count: the iiwa7 and the iiwa14 both have seven revolute joints (the
/// gripper's finger joints come after them). Arrays of joint values are `[f64; N_JOINTS]`;
/// `Arm::load` refuses a robot with another count.
pub const N_JOINTS: usize = 7;

/// The initial posture of the shipped `scene.toml` (`robot.q0`), for the FMUs' start values (a
/// test keeps them equal).
pub const DEFAULT_Q0: [f64; N_JOINTS] = [
    -std::f64::consts::FRAC_PI_2,
    0.14,
    0.0,
    -1.51,
    0.0,
    1.49,
    0.0,
];

/// The principal moments of inertia (kg m^2) of a solid disc of `mass`, `radius` and
/// `thickness` (a uniform cylinder): `(transverse, axial)`, the transverse one about any
/// diameter through the centre, `m (3 r^2 + h^2) / 12`, the axial one `m r^2 / 2`. The one
/// formula every crate's rock uses (the arm's bodies, the planner's payload, the RK4 reference).
pub fn disc_inertia(mass: f64, radius: f64, thickness: f64) -> (f64, f64) {
    let transverse = mass * (3.0 * radius * radius + thickness * thickness) / 12.0;
    let axial = 0.5 * mass * radius * radius;
    (transverse, axial)
}

/// The rock of the shipped `scene.toml` (the paper's puck: 0.035 m radius, 0.015 m thick,
/// 0.25 kg, lying flat at the table's centre), the one source of the arm and planner FMUs'
/// start values for it (a test keeps `scene.toml` equal).
pub const DEFAULT_ROCK: RockSpec = RockSpec {
    radius: 0.035,
    thickness: 0.015,
    mass: 0.25,
    position: [0.0, -0.55, 0.2575],
    friction: 1.0,
};

/// The item of `all` (an FMU enumeration's items, in order) that the enumeration's value
/// names (1 the first), else the first: the default.
fn of_enumeration<T: Copy>(all: &[T], value: i32) -> T {
    usize::try_from(value)
        .ok()
        .and_then(|v| v.checked_sub(1))
        .and_then(|i| all.get(i))
        .copied()
        .unwrap_or(all[0])
}

/// The item of `all` whose `name_of` is `name`, else the first: the default.
fn of_name<T: Copy>(all: &[T], name: &str, name_of: impl Fn(T) -> &'static str) -> T {
    all.iter()
        .copied()
        .find(|t| name_of(*t) == name)
        .unwrap_or(all[0])
}

/// The two arms the project models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArmModel {
    Iiwa7,
    Iiwa14,
}

impl ArmModel {
    /// Both, in the order of the FMUs' `robot` enumeration (1 iiwa7, 2 iiwa14).
    pub const ALL: [ArmModel; 2] = [ArmModel::Iiwa7, ArmModel::Iiwa14];

    /// The model of the FMUs' `robot` enumeration value (1 iiwa7, 2 iiwa14).
    pub fn from_enumeration(value: i32) -> ArmModel {
        of_enumeration(&ArmModel::ALL, value)
    }

    /// The model of its [`name`](ArmModel::name) as a summary or scenario writes it
    /// (`iiwa14`; anything else the iiwa7, the default).
    pub fn from_name(name: &str) -> ArmModel {
        of_name(&ArmModel::ALL, name, ArmModel::name)
    }

    /// What the FMUs' `robot` enumeration says of this model.
    pub fn description(self) -> &'static str {
        match self {
            ArmModel::Iiwa7 => "KUKA LBR iiwa 7 R800 (Drake's manipulation station)",
            ArmModel::Iiwa14 => "KUKA LBR iiwa 14 R820",
        }
    }

    pub fn urdf(self) -> &'static str {
        match self {
            ArmModel::Iiwa7 => "iiwa7.urdf",
            ArmModel::Iiwa14 => "iiwa14.urdf",
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            ArmModel::Iiwa7 => "iiwa7",
            ArmModel::Iiwa14 => "iiwa14",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    pub model: ArmModel,
    pub base_xyz: [f64; 3],
    pub base_rpy: [f64; 3],
    pub q0: [f64; N_JOINTS],
}

/// The two end effectors: the Schunk WSG 50 of Drake's manipulation station (the paper's) and
/// this project's throwing hand (`thrower.urdf`, docs/arm.md): the WSG 50 with a [`BackStop`]
/// on its palm that the stone's near rim bears against when the throw's load pushes it back
/// into the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hand {
    Wsg50,
    Thrower,
}

/// The thrower's back stop: a V of two idler rollers on the palm, touching the near rim of
/// the stone seated on it at +-`half_angle` from the approach axis (the planner seats the
/// stone by gravity after the lift: docs/planner.md). A load through the stone's centre that
/// pushes it into the hand between the two faces' normals (within `half_angle` of the
/// approach's reverse) is held by geometry alone; beyond it the disc rolls out along one face,
/// whatever the faces' friction (only the pads' grip torque resists the rolling), so the faces
/// may as well roll.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BackStop {
    /// Angle of each face's contact point on the rim from the approach axis (rad).
    pub half_angle: f64,
    /// Friction coefficient of the roller faces (their rolling resistance, as a low-friction
    /// surface).
    pub friction: f64,
    /// The stone the V is posed for: radius (m) and where its centre sits when seated, along
    /// the approach from the grasp point (m; negative: behind it, between the pads).
    pub radius: f64,
    pub seat: f64,
    /// Gap between each face and the rim of that stone, centred on the approach axis at the
    /// seat (m): the stone comes to rest this much closer to the palm.
    pub clearance: f64,
    /// Largest stone radius whose rim still meets the faces (m): a larger one rests on the
    /// faces' ends.
    pub max_radius: f64,
}

/// The thrower's spinner discs, one in each pad, coaxial with the seated stone (the joints
/// are [`Spinner`]'s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpinnerDiscs {
    /// Radius of each disc (m).
    pub radius: f64,
    /// How far each disc's face stands out of its pad towards the stone (m): a stone passing
    /// between them needs the fingers this much wider on each side.
    pub proud: f64,
}

impl Hand {
    /// Both, in the order of the FMUs' `hand` enumeration (1 wsg50, 2 thrower).
    pub const ALL: [Hand; 2] = [Hand::Wsg50, Hand::Thrower];

    /// The hand of the FMUs' `hand` enumeration value (1 wsg50, 2 thrower).
    pub fn from_enumeration(value: i32) -> Hand {
        of_enumeration(&Hand::ALL, value)
    }

    /// The hand of its [`name`](Hand::name) (anything else: the WSG 50, the default).
    pub fn from_name(name: &str) -> Hand {
        of_name(&Hand::ALL, name, Hand::name)
    }

    pub fn name(self) -> &'static str {
        match self {
            Hand::Wsg50 => "wsg50",
            Hand::Thrower => "thrower",
        }
    }

    /// What the FMUs' `hand` enumeration says of this hand.
    pub fn description(self) -> &'static str {
        match self {
            Hand::Wsg50 => "Schunk WSG 50 two-finger gripper (Drake's manipulation station)",
            Hand::Thrower => "throwing hand: the WSG 50 with a V of rollers behind the stone",
        }
    }

    pub fn urdf(self) -> &'static str {
        match self {
            Hand::Wsg50 => "wsg_50.urdf",
            Hand::Thrower => "thrower.urdf",
        }
    }

    /// The hand's back stop (`thrower.urdf`'s V; a test checks the file against it).
    pub fn back_stop(self) -> Option<BackStop> {
        match self {
            Hand::Wsg50 => None,
            Hand::Thrower => Some(BackStop {
                half_angle: 25f64.to_radians(),
                friction: 0.05,
                radius: 0.035,
                seat: -0.030,
                clearance: 5e-4,
                max_radius: 0.037,
            }),
        }
    }

    /// Whether `c`, a collision of the hand's body (not of a finger), is one of its back
    /// stop's faces: the thrower's collisions with a friction of their own (its rollers; the
    /// URDF gives no other collision of the hand one). The arm FMU and the check of the file
    /// against [`BackStop`] both pick the faces out by this rule.
    pub fn is_back_stop_face(self, c: &Collision) -> bool {
        self.back_stop().is_some() && c.friction.is_some()
    }

    /// The hand's spinner discs (`thrower.urdf`'s; a test checks the file against it).
    pub fn spinner(self) -> Option<SpinnerDiscs> {
        match self {
            Hand::Wsg50 => None,
            Hand::Thrower => Some(SpinnerDiscs {
                radius: 0.009,
                proud: 1e-3,
            }),
        }
    }

    /// Whether a stone of this radius (m) seats in the hand: the thrower's V meets the rims of
    /// stones up to its `max_radius` (a larger one would rest on the faces' ends).
    pub fn fits(self, radius: f64) -> Result<(), String> {
        match self.back_stop() {
            Some(v) if radius > v.max_radius => Err(format!(
                "the thrower's back stop seats stones of radius {:.1} mm or less (a larger one rests on the ends of its V); rock.radius is {:.1} mm: use hand = wsg50",
                v.max_radius * 1e3,
                radius * 1e3
            )),
            _ => Ok(()),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperSpec {
    /// The hand mounted (its URDF is [`Hand::urdf`]); FMUs override it with their `hand`.
    pub hand: Hand,
    pub parent: String,
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
    pub grasp_xyz: [f64; 3],
    pub force_limit: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    pub center: [f64; 3],
    pub size: [f64; 3],
    pub friction: f64,
}

impl TableSpec {
    /// Height of the table top (m).
    pub fn top(&self) -> f64 {
        self.center[2] + self.size[2] / 2.0
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RockSpec {
    pub radius: f64,
    pub thickness: f64,
    pub mass: f64,
    pub position: [f64; 3],
    pub friction: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaterSpec {
    pub surface_z: f64,
    pub shore_x: f64,
}

/// `scene.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub robot: RobotSpec,
    pub gripper: GripperSpec,
    pub table: TableSpec,
    pub rock: RockSpec,
    pub water: WaterSpec,
    /// The folder the scene was read from (its URDFs are looked up there).
    #[serde(skip)]
    pub dir: PathBuf,
}

fn iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

impl Scene {
    /// Reads `dir/scene.toml` and checks it (positive sizes and masses, the rock on the table).
    pub fn load(dir: impl AsRef<Path>) -> Result<Scene, ModelError> {
        let dir = dir.as_ref();
        let path = dir.join("scene.toml");
        let text = std::fs::read_to_string(&path).map_err(|e| ModelError::file(&path, e))?;
        let mut scene: Scene = toml::from_str(&text).map_err(|e| ModelError::file(&path, e))?;
        scene.dir = dir.to_path_buf();
        scene.check(&path)?;
        Ok(scene)
    }

    fn check(&self, path: &Path) -> Result<(), ModelError> {
        let bad = |element: &str, message: String| ModelError::Element {
            file: path.to_path_buf(),
            element: element.to_string(),
            message,
        };
        let r = &self.rock;
        if !(r.radius > 0.0 && r.thickness > 0.0 && r.mass > 0.0) {
            return Err(bad(
                "[rock]",
                "radius, thickness and mass must be positive".into(),
            ));
        }
        if self.table.size.iter().any(|s| *s <= 0.0) {
            return Err(bad("[table]", "size must be positive".into()));
        }
        if !(self.gripper.force_limit > 0.0 && self.gripper.force_limit.is_finite()) {
            return Err(bad("[gripper]", "force_limit must be positive".into()));
        }
        if r.friction < 0.0 || self.table.friction < 0.0 {
            return Err(bad(
                "[rock] / [table]",
                "friction must not be negative".into(),
            ));
        }
        Ok(())
    }

    pub fn base(&self) -> Isometry3<f64> {
        iso(self.robot.base_xyz, self.robot.base_rpy)
    }

    /// Rock volume density (kg/m^3) for its mass and size.
    pub fn rock_density(&self) -> f64 {
        let r = &self.rock;
        r.mass / (std::f64::consts::PI * r.radius * r.radius * r.thickness)
    }
}

/// The arm with the gripper mounted, and where the grasp frame is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arm {
    pub model: ArmModel,
    pub hand: Hand,
    pub robot: Robot,
    pub base: Isometry3<f64>,
    /// Movable joints of the arm (indices into `robot.joints`), base to tip: `q[0..N_JOINTS]`.
    pub arm_joints: [usize; N_JOINTS],
    /// The finger joints (left, right).
    pub finger_joints: [usize; 2],
    /// The hand's spinner, if it has one (the thrower's).
    pub spinner: Option<Spinner>,
    /// The link the grasp frame is attached to (the gripper body) and its offset.
    pub grasp_link: usize,
    pub grasp_offset: Isometry3<f64>,
}

/// A spinner: two discs coaxial with the seated stone, one in each finger's pad, turning
/// about the fingers' closing axis (the thrower's: `thrower.urdf`). Indices into
/// `robot.joints`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Spinner {
    /// The driven disc's joint (left finger): its `<limit>` effort and velocity are the
    /// drive's torque (N m) and speed (rad/s) limits.
    pub driven: usize,
    /// The idling disc's joint (right finger).
    pub idler: usize,
}

impl Spinner {
    /// Both discs' joints: the driven (left) one, then the idler (right).
    pub fn joints(&self) -> [usize; 2] {
        [self.driven, self.idler]
    }
}

impl Arm {
    /// The arm of `scene` (its model unless `model` overrides it) with the scene's hand
    /// (`scene.gripper.hand`) mounted.
    pub fn load(scene: &Scene, model: Option<ArmModel>) -> Result<Arm, ModelError> {
        let model = model.unwrap_or(scene.robot.model);
        let arm_path = scene.dir.join(model.urdf());
        let mut robot = Robot::load(&arm_path)?;
        let gripper_path = scene.dir.join(scene.gripper.hand.urdf());
        let gripper = Robot::load(&gripper_path)?;
        let g = &scene.gripper;
        robot.attach(&gripper, &g.parent, iso(g.xyz, g.rpy))?;
        let names = |prefix: &str| -> Vec<usize> {
            robot
                .movable()
                .into_iter()
                .filter(|i| robot.joints[*i].name.starts_with(prefix))
                .collect()
        };
        let arm: Vec<usize> = names("iiwa_joint_");
        // the hand's own movable joints, in its file's order: the prismatic ones are the
        // fingers (left, right), the revolute ones the spinner's discs
        let hand_joints = |kind: JointKind| -> Vec<usize> {
            gripper
                .movable()
                .into_iter()
                .filter(|j| gripper.joints[*j].kind == kind)
                .filter_map(|j| robot.joint(&gripper.joints[j].name))
                .collect()
        };
        let fingers = hand_joints(JointKind::Prismatic);
        let spinner = match hand_joints(JointKind::Revolute)[..] {
            [] => None,
            [driven, idler] => Some(Spinner { driven, idler }),
            ref other => {
                return Err(ModelError::file(
                    &gripper_path,
                    format!(
                        "expected no revolute joints or two (a spinner's driven disc and its idler), found {}",
                        other.len()
                    ),
                ));
            }
        };
        let arm_joints: [usize; N_JOINTS] = arm.try_into().map_err(|v: Vec<usize>| {
            ModelError::file(
                &arm_path,
                format!(
                    "expected {N_JOINTS} arm joints `iiwa_joint_*`, found {}",
                    v.len()
                ),
            )
        })?;
        let finger_joints: [usize; 2] = fingers.try_into().map_err(|v: Vec<usize>| {
            ModelError::file(
                &gripper_path,
                format!("expected 2 finger joints, found {}", v.len()),
            )
        })?;
        let grasp_link = offset_root(&robot, &gripper);
        Ok(Arm {
            model,
            hand: scene.gripper.hand,
            robot,
            base: scene.base(),
            arm_joints,
            finger_joints,
            spinner,
            grasp_link,
            grasp_offset: iso(g.grasp_xyz, [0.0; 3]),
        })
    }

    /// Limits of the seven arm joints.
    pub fn arm_limits(&self) -> [Limits; N_JOINTS] {
        self.arm_joints.map(|j| self.robot.joints[j].limits)
    }

    /// World pose of every link for arm joints `q` and finger openings `fingers`.
    pub fn link_poses(&self, q: &[f64; N_JOINTS], fingers: [f64; 2]) -> Vec<Isometry3<f64>> {
        let movable = self.robot.movable();
        let mut all = vec![0.0; movable.len()];
        for (k, j) in movable.iter().enumerate() {
            if let Some(i) = self.arm_joints.iter().position(|a| a == j) {
                all[k] = q[i];
            } else if let Some(i) = self.finger_joints.iter().position(|a| a == j) {
                all[k] = fingers[i];
            }
        }
        self.robot.forward_kinematics(&self.base, &all)
    }

    /// World pose of the grasp frame for arm joints `q`.
    pub fn grasp_pose(&self, q: &[f64; N_JOINTS]) -> Isometry3<f64> {
        self.link_poses(q, [0.0, 0.0])[self.grasp_link] * self.grasp_offset
    }

    /// The direction the gripper approaches along (body +y) at `q`, world frame.
    pub fn approach(&self, q: &[f64; N_JOINTS]) -> Vector3<f64> {
        self.grasp_pose(q).rotation * Vector3::y()
    }
}

/// Index of `gripper`'s root link after it was attached to `robot` (its links come last).
fn offset_root(robot: &Robot, gripper: &Robot) -> usize {
    robot.links.len() - gripper.links.len() + gripper.root
}

#[cfg(test)]
mod tests;
