//! A robot as a typed kinematic tree: links with inertias and collision shapes, joints with
//! frames, axes, limits, damping and armature. Read from URDF with urdf-rs; the Drake
//! extensions this project uses (`drake:acceleration` limits, `<transmission>` gear ratio and
//! rotor inertia, a collision's `drake:proximity_properties` `drake:mu_dynamic` friction) are
//! read in a second pass, since urdf-rs ignores them.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::ModelError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum JointKind {
    Revolute,
    Prismatic,
    Fixed,
}

/// Joint limits (rad or m, rad/s or m/s, N m or N, rad/s^2 or m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
    /// Drake's `drake:acceleration` attribute, when given.
    pub acceleration: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Parent link frame to joint (= child link) frame at q = 0.
    pub origin: Isometry3<f64>,
    /// Joint axis in the child frame.
    pub axis: Unit<Vector3<f64>>,
    pub limits: Limits,
    /// Viscous damping (N m s/rad or N s/m).
    pub damping: f64,
    /// Reflected rotor inertia `gear_ratio^2 * rotor_inertia` (kg m^2), 0 without a motor.
    pub armature: f64,
}

impl Joint {
    /// Transform from the parent link frame to the child link frame at coordinate `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        let motion = match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed => Isometry3::identity(),
        };
        self.origin * motion
    }
}

/// Mass properties of a link: mass, centre of mass and rotational inertia about the centre of
/// mass, both in the link frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MassProperties {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    Box {
        half_extents: Vector3<f64>,
    },
    /// Axis along the shape frame's z.
    Capsule {
        radius: f64,
        half_length: f64,
    },
    /// Axis along the shape frame's z.
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    Sphere {
        radius: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// Link frame to shape frame.
    pub origin: Isometry3<f64>,
    pub shape: Shape,
    /// The surface's friction coefficient when the URDF gives one (Drake's
    /// `<drake:proximity_properties><drake:mu_dynamic value=".."/>`); `None`: the simulator's
    /// default for the link.
    pub friction: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Link {
    pub name: String,
    pub mass: MassProperties,
    pub collisions: Vec<Collision>,
}

/// A robot: links and the joints between them, a tree rooted at `root`. Joints are stored in
/// topological order (a joint's parent link is the root or the child of an earlier joint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    pub root: usize,
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

/// The Drake extensions of a URDF's joints and collisions, read from the raw XML. quick-xml's
/// deserializer matches local names, so `drake:acceleration` is the field `@acceleration`;
/// its `overlapped-lists` feature collects links and joints that a file interleaves.
#[derive(Debug, Default, Deserialize)]
struct RawRobot {
    #[serde(rename = "link", default)]
    links: Vec<RawLink>,
    #[serde(rename = "joint", default)]
    joints: Vec<RawJoint>,
    #[serde(rename = "transmission", default)]
    transmissions: Vec<RawTransmission>,
}

#[derive(Debug, Deserialize)]
struct RawLink {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "collision", default)]
    collisions: Vec<RawCollision>,
}

#[derive(Debug, Deserialize)]
struct RawCollision {
    proximity_properties: Option<RawProximity>,
}

#[derive(Debug, Deserialize)]
struct RawProximity {
    mu_dynamic: Option<RawValue>,
}

#[derive(Debug, Deserialize)]
struct RawJoint {
    #[serde(rename = "@name")]
    name: String,
    limit: Option<RawLimit>,
}

#[derive(Debug, Deserialize)]
struct RawLimit {
    #[serde(rename = "@acceleration")]
    acceleration: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct RawTransmission {
    joint: RawName,
    actuator: Option<RawActuator>,
}

#[derive(Debug, Deserialize)]
struct RawName {
    #[serde(rename = "@name")]
    name: String,
}

#[derive(Debug, Deserialize)]
struct RawActuator {
    #[serde(rename = "gear_ratio")]
    gear_ratio: Option<RawValue>,
    #[serde(rename = "rotor_inertia")]
    rotor_inertia: Option<RawValue>,
}

#[derive(Debug, Deserialize)]
struct RawValue {
    #[serde(rename = "@value")]
    value: f64,
}

impl Robot {
    /// Reads a URDF file. Errors name the file and, where it applies, the element.
    pub fn load(path: impl AsRef<Path>) -> Result<Robot, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::file(path, e))?;
        Robot::from_urdf(&text, path)
    }

    /// Parses URDF text; `path` is only used in error messages.
    pub fn from_urdf(text: &str, path: &Path) -> Result<Robot, ModelError> {
        let urdf = urdf_rs::read_from_string(text)
            .map_err(|e| ModelError::file(path, format!("not a valid URDF: {e}")))?;
        let raw: RawRobot = quick_xml::de::from_str(text)
            .map_err(|e| ModelError::file(path, format!("not valid XML: {e}")))?;
        let el = |element: String, message: String| ModelError::Element {
            file: path.to_path_buf(),
            element,
            message,
        };
        let mut links = Vec::new();
        for l in &urdf.links {
            let i = &l.inertial;
            let t = &i.inertia;
            let inertia = Matrix3::new(
                t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
            );
            let rot = pose(&i.origin).rotation.to_rotation_matrix();
            let mass = MassProperties {
                mass: i.mass.value,
                com: pose(&i.origin).translation.vector,
                inertia: rot.matrix() * inertia * rot.matrix().transpose(),
            };
            if !(mass.mass >= 0.0 && mass.mass.is_finite()) {
                return Err(el(
                    format!("link `{}`", l.name),
                    format!("mass {} is not valid", mass.mass),
                ));
            }
            let eig = mass.inertia.symmetric_eigenvalues();
            if mass.mass > 0.0 && eig.iter().any(|e| *e < -1e-12) {
                return Err(el(
                    format!("link `{}`", l.name),
                    "inertia is not positive semi-definite".into(),
                ));
            }
            let mut collisions = Vec::new();
            let raw_l = raw.links.iter().find(|r| r.name == l.name);
            for (k, c) in l.collision.iter().enumerate() {
                let friction = raw_l
                    .and_then(|r| r.collisions.get(k))
                    .and_then(|c| c.proximity_properties.as_ref())
                    .and_then(|p| p.mu_dynamic.as_ref())
                    .map(|v| v.value);
                if friction.is_some_and(|mu| !(mu >= 0.0 && mu.is_finite())) {
                    return Err(el(
                        format!("link `{}`", l.name),
                        format!(
                            "collision {}: drake:mu_dynamic {friction:?} is not a friction coefficient",
                            k + 1
                        ),
                    ));
                }
                let shape = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => Shape::Box {
                        half_extents: Vector3::from(size.0) / 2.0,
                    },
                    urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                        radius: *radius,
                        half_length: length / 2.0,
                    },
                    urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                        radius: *radius,
                        half_length: length / 2.0,
                    },
                    urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                    other => {
                        return Err(el(
                            format!("link `{}`", l.name),
                            format!(
                                "collision geometry {other:?} is not supported (box, capsule, cylinder, sphere)"
                            ),
                        ));
                    }
                };
                collisions.push(Collision {
                    origin: pose(&c.origin),
                    shape,
                    friction,
                });
            }
            links.push(Link {
                name: l.name.clone(),
                mass,
                collisions,
            });
        }
        let index = |name: &str| links.iter().position(|l| l.name == name);
        let mut joints = Vec::new();
        for j in &urdf.joints {
            let what = format!("joint `{}`", j.name);
            let parent = index(&j.parent.link).ok_or_else(|| {
                el(
                    what.clone(),
                    format!("parent link `{}` does not exist", j.parent.link),
                )
            })?;
            let child = index(&j.child.link).ok_or_else(|| {
                el(
                    what.clone(),
                    format!("child link `{}` does not exist", j.child.link),
                )
            })?;
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    JointKind::Revolute
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(el(what, format!("joint type {other:?} is not supported")));
                }
            };
            let axis = Unit::try_new(Vector3::from(j.axis.xyz.0), 1e-9)
                .ok_or_else(|| el(what.clone(), "axis has zero length".into()))?;
            let l = &j.limit;
            let raw_j = raw.joints.iter().find(|r| r.name == j.name);
            // a continuous joint turns without end: no position limits (its <limit> still
            // gives the effort and speed)
            let continuous = j.joint_type == urdf_rs::JointType::Continuous;
            let limits = Limits {
                lower: if continuous {
                    f64::NEG_INFINITY
                } else {
                    l.lower
                },
                upper: if continuous { f64::INFINITY } else { l.upper },
                velocity: l.velocity,
                effort: l.effort,
                acceleration: raw_j
                    .and_then(|r| r.limit.as_ref())
                    .and_then(|l| l.acceleration),
            };
            if kind != JointKind::Fixed
                && !(limits.lower <= limits.upper && limits.velocity > 0.0 && limits.effort > 0.0)
            {
                return Err(el(
                    what,
                    format!(
                        "needs <limit> with lower <= upper and positive velocity and effort (got {limits:?})"
                    ),
                ));
            }
            let armature = raw
                .transmissions
                .iter()
                .find(|t| t.joint.name == j.name)
                .and_then(|t| t.actuator.as_ref())
                .map(|a| {
                    let g = a.gear_ratio.as_ref().map_or(1.0, |v| v.value);
                    let r = a.rotor_inertia.as_ref().map_or(0.0, |v| v.value);
                    g * g * r
                })
                .unwrap_or(0.0);
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin: pose(&j.origin),
                axis,
                limits,
                damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
                armature,
            });
        }
        let mut robot = Robot {
            name: urdf.name.clone(),
            links,
            joints,
            root: 0,
        };
        robot.sort_joints(path)?;
        Ok(robot)
    }

    /// Finds the root and puts joints in topological order; refuses loops, links with two
    /// parents and disconnected links.
    fn sort_joints(&mut self, path: &Path) -> Result<(), ModelError> {
        let n = self.links.len();
        let mut parents = vec![0usize; n];
        for j in &self.joints {
            parents[j.child] += 1;
        }
        if let Some(i) = parents.iter().position(|p| *p > 1) {
            return Err(ModelError::Element {
                file: path.to_path_buf(),
                element: format!("link `{}`", self.links[i].name),
                message: "is the child of more than one joint".into(),
            });
        }
        let roots: Vec<usize> = (0..n).filter(|i| parents[*i] == 0).collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|i| self.links[*i].name.as_str()).collect();
            return Err(ModelError::file(
                path,
                format!(
                    "needs exactly one root link, found {}: {}",
                    names.len(),
                    names.join(", ")
                ),
            ));
        }
        self.root = roots[0];
        let mut order = Vec::new();
        let mut reached = vec![false; n];
        reached[self.root] = true;
        let mut remaining: Vec<Joint> = std::mem::take(&mut self.joints);
        while !remaining.is_empty() {
            let before = remaining.len();
            remaining.retain(|j| {
                if reached[j.parent] {
                    reached[j.child] = true;
                    order.push(j.clone());
                    false
                } else {
                    true
                }
            });
            if remaining.len() == before {
                return Err(ModelError::file(path, "the joints form a loop".to_string()));
            }
        }
        self.joints = order;
        Ok(())
    }

    pub fn link(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Indices (into `joints`) of the movable joints, in tree order: the order of `q`.
    pub fn movable(&self) -> Vec<usize> {
        (0..self.joints.len())
            .filter(|i| self.joints[*i].kind != JointKind::Fixed)
            .collect()
    }

    /// Mounts `other` on `parent_link` with a fixed joint at `origin` (parent link frame to
    /// `other`'s root frame). Link and joint names must stay unique.
    pub fn attach(
        &mut self,
        other: &Robot,
        parent_link: &str,
        origin: Isometry3<f64>,
    ) -> Result<(), ModelError> {
        let parent = self.link(parent_link).ok_or_else(|| {
            ModelError::file(
                PathBuf::from(&self.name),
                format!("cannot mount `{}`: no link `{parent_link}`", other.name),
            )
        })?;
        for l in &other.links {
            if self.link(&l.name).is_some() {
                return Err(ModelError::file(
                    PathBuf::from(&other.name),
                    format!("link name `{}` is already used by `{}`", l.name, self.name),
                ));
            }
        }
        let offset = self.links.len();
        self.links.extend(other.links.iter().cloned());
        self.joints.push(Joint {
            name: format!("{}_mount", other.name),
            kind: JointKind::Fixed,
            parent,
            child: offset + other.root,
            origin,
            axis: Vector3::z_axis(),
            limits: Limits {
                lower: 0.0,
                upper: 0.0,
                velocity: 0.0,
                effort: 0.0,
                acceleration: None,
            },
            damping: 0.0,
            armature: 0.0,
        });
        for j in &other.joints {
            let mut j = j.clone();
            j.parent += offset;
            j.child += offset;
            self.joints.push(j);
        }
        Ok(())
    }

    /// World pose of every link for the movable-joint coordinates `q` (order of
    /// [`Robot::movable`]), with the root at `base`.
    pub fn forward_kinematics(&self, base: &Isometry3<f64>, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        poses[self.root] = *base;
        let mut k = 0;
        for j in &self.joints {
            let qj = if j.kind == JointKind::Fixed {
                0.0
            } else {
                k += 1;
                q.get(k - 1).copied().unwrap_or(0.0)
            };
            poses[j.child] = poses[j.parent] * j.transform(qj);
        }
        poses
    }

    /// Total mass of all links.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass.mass).sum()
    }
}
