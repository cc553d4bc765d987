//! Where the task happens: the poses of the pick, derived from the scene.
//!
//! The rock starts lying flat at the table centre. A two-finger gripper can only grasp it on
//! its flat faces where it overhangs the table, so the arm first drags it (held by its rim,
//! gripper pointing down) to the table corner nearest both the robot and the water, where it
//! overhangs both edges; it keeps its centre of mass `ROCK_INSET` inside the corner along the
//! corner's bisector (12 mm from each edge), so it cannot tip. The face grasp comes from
//! outside the corner along the bisector with the fingers closing vertically: the lower finger
//! passes below the table top without touching the table, which is why a corner and not an edge
//! is used. (From the middle of an edge the wrist would have to sit 0.35 m behind the rock,
//! which for the iiwa on the ground at this table height is either inside its base or beyond
//! its reach; `tests::every_pose_of_the_task_is_reachable` checks the corner with the IK for
//! both arms.)

use models::Scene;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// How far the rock's centre stays inside the table corner, along the bisector (m).
pub const ROCK_INSET: f64 = 0.017;
/// Gap between the finger tips and the table corner in the face grasp (m).
pub const TIP_CLEARANCE: f64 = 0.002;
/// Height of the finger tips above the table top in the rim grasp (m).
pub const RIM_TIP_HEIGHT: f64 = 0.004;
/// Distance from the grasp frame to the finger tips (the scene's grasp frame: 8 mm inside).
pub const GRASP_TO_TIP: f64 = 0.008;

/// A frame from its x axis (finger motion) and y axis (approach); z completes it.
pub fn frame(x: Vector3<f64>, y: Vector3<f64>, p: Vector3<f64>) -> Isometry3<f64> {
    let z = x.cross(&y);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The pick's geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    pub table_top: f64,
    /// The table corner the rock goes to (at table-top height).
    pub corner: Vector3<f64>,
    /// Horizontal unit vector pointing out of the table along the corner's bisector.
    pub outward: Vector3<f64>,
    /// Where the rock's centre is dragged to.
    pub rock_target: Vector3<f64>,
    pub rock_radius: f64,
    pub rock_thickness: f64,
}

impl Geometry {
    pub fn new(scene: &Scene) -> Geometry {
        let t = &scene.table;
        let c = Vector3::from(t.center);
        let half = Vector3::from(t.size) / 2.0;
        // towards the water (+x beyond the shore) and towards the robot base
        let sx = if scene.water.shore_x >= c.x {
            1.0
        } else {
            -1.0
        };
        let sy = if scene.robot.base_xyz[1] >= c.y {
            1.0
        } else {
            -1.0
        };
        let top = t.top();
        let corner = Vector3::new(c.x + sx * half.x, c.y + sy * half.y, top);
        let outward = Vector3::new(sx, sy, 0.0).normalize();
        let z_rock = top + scene.rock.thickness / 2.0;
        let mut rock_target = corner - ROCK_INSET * outward;
        rock_target.z = z_rock;
        Geometry {
            table_top: top,
            corner,
            outward,
            rock_target,
            rock_radius: scene.rock.radius,
            rock_thickness: scene.rock.thickness,
        }
    }

    /// Rim grasp of a rock lying at `rock` (its centre): gripper pointing down, fingers
    /// closing along the horizontal `across`.
    pub fn rim_grasp(&self, rock: &Vector3<f64>, across: &Vector3<f64>) -> Isometry3<f64> {
        let p = Vector3::new(
            rock.x,
            rock.y,
            self.table_top + RIM_TIP_HEIGHT + GRASP_TO_TIP,
        );
        frame(*across, -Vector3::z(), p)
    }

    /// The face grasp of the rock at the corner: approach along `-outward`, fingers closing
    /// vertically (grasp x pointing down), the tips `TIP_CLEARANCE` outside the corner, at the
    /// height of the rock `rock` (its measured centre).
    pub fn face_grasp(&self, rock: &Vector3<f64>) -> Isometry3<f64> {
        let mut p = self.corner + (TIP_CLEARANCE + GRASP_TO_TIP) * self.outward;
        p.z = rock.z;
        frame(-Vector3::z(), -self.outward, p)
    }

    /// The half-space the throw keeps the grasp point in: the robot's side of the table's near
    /// edge, 0.1 m before it (so the swing cannot touch the table).
    pub fn keep_out(&self, scene: &Scene) -> crate::throw::KeepOut {
        let t = &scene.table;
        let sy = if scene.robot.base_xyz[1] >= t.center[1] {
            1.0
        } else {
            -1.0
        };
        let edge = t.center[1] + sy * t.size[1] / 2.0;
        crate::throw::KeepOut {
            normal: Vector3::new(0.0, sy, 0.0),
            offset: sy * edge + 0.1,
        }
    }

    /// The rock centre's offset from the grasp point in the face grasp (grasp frame).
    pub fn nominal_tool(&self) -> Vector3<f64> {
        // the rock centre lies ahead of the grasp point along the approach (grasp y)
        let g = self.corner + (TIP_CLEARANCE + GRASP_TO_TIP) * self.outward;
        let d = (g - self.rock_target).xy().norm();
        Vector3::new(0.0, d, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::{Target, solve_seeded};
    use crate::kinematics::Kinematics;
    use models::{Arm, ArmModel, Scene, data_dir};

    #[test]
    fn the_rock_at_the_corner_is_stable_and_overhangs_both_edges() {
        let scene = Scene::load(data_dir()).unwrap();
        let g = Geometry::new(&scene);
        let t = &scene.table;
        // centre of mass inside the table footprint, 12 mm from each edge
        let inside_x = (t.center[0] + t.size[0] / 2.0) - g.rock_target.x;
        let inside_y = (t.center[1] + t.size[1] / 2.0) - g.rock_target.y;
        assert!((inside_x - 0.012).abs() < 1e-3, "{inside_x}");
        assert!((inside_y - 0.012).abs() < 1e-3, "{inside_y}");
        // the part beyond the corner along the bisector is longer than the pads need (15 mm)
        let overhang = scene.rock.radius - ROCK_INSET;
        assert!(overhang - TIP_CLEARANCE > 0.015, "{overhang}");
        // the tool offset matches the distance from grasp point to rock centre
        let tool = g.nominal_tool();
        assert!((tool.y - (ROCK_INSET + TIP_CLEARANCE + GRASP_TO_TIP)).abs() < 1e-12);
    }

    #[test]
    fn every_pose_of_the_task_is_reachable() {
        let scene = Scene::load(data_dir()).unwrap();
        let g = Geometry::new(&scene);
        let start = Vector3::from(scene.rock.position);
        let across = (g.rock_target - start).xy().normalize();
        let across = Vector3::new(across.x, across.y, 0.0);
        for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
            let kin = Kinematics::new(Arm::load(&scene, Some(model)).unwrap());
            for (name, pose) in [
                ("rim grasp at the start", g.rim_grasp(&start, &across)),
                (
                    "rim grasp at the corner",
                    g.rim_grasp(&g.rock_target, &across),
                ),
                ("face grasp", g.face_grasp(&g.rock_target)),
            ] {
                let sol = solve_seeded(
                    &kin,
                    &Target {
                        pose,
                        rotation_weight: 0.3,
                        free_roll: false,
                    },
                    &scene.robot.q0,
                );
                assert!(sol.converged(), "{model:?} {name}: {sol:?}");
            }
        }
    }
}
