//! Forward kinematics of the arm and the 6x7 geometric Jacobian of the grasp frame, on the
//! `models` tree (the same data the arm FMU simulates).
//!
//! Spatial velocities are `[omega; v]` (angular first, as Drake), world frame, `v` the velocity
//! of the grasp frame's origin.

use models::{Arm, JointKind, N_JOINTS};
use nalgebra::{Isometry3, Matrix6x1, SMatrix, Vector3};

/// 6x7 Jacobian: rows `[omega; v]`, columns the seven arm joints.
pub type Jacobian = SMatrix<f64, 6, N_JOINTS>;

/// Kinematics of one arm (iiwa7 or iiwa14 with the gripper and grasp frame).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Kinematics {
    pub arm: Arm,
}

impl Kinematics {
    pub fn new(arm: Arm) -> Self {
        Kinematics { arm }
    }

    /// World poses of every link at arm joints `q` (fingers closed).
    pub fn link_poses(&self, q: &[f64; N_JOINTS]) -> Vec<Isometry3<f64>> {
        self.arm.link_poses(q, [0.0, 0.0])
    }

    /// World pose of the grasp frame.
    pub fn grasp_pose(&self, q: &[f64; N_JOINTS]) -> Isometry3<f64> {
        self.arm.grasp_pose(q)
    }

    /// Grasp-frame pose and its geometric Jacobian at `q`.
    pub fn jacobian(&self, q: &[f64; N_JOINTS]) -> (Isometry3<f64>, Jacobian) {
        let poses = self.link_poses(q);
        let grasp = poses[self.arm.grasp_link] * self.arm.grasp_offset;
        let p = grasp.translation.vector;
        let mut j = Jacobian::zeros();
        for (col, &ji) in self.arm.arm_joints.iter().enumerate() {
            let joint = &self.arm.robot.joints[ji];
            debug_assert_eq!(joint.kind, JointKind::Revolute);
            let frame = poses[joint.child];
            let axis: Vector3<f64> = frame.rotation * joint.axis.into_inner();
            let lin = axis.cross(&(p - frame.translation.vector));
            j.set_column(
                col,
                &Matrix6x1::new(axis.x, axis.y, axis.z, lin.x, lin.y, lin.z),
            );
        }
        (grasp, j)
    }

    /// The grasp frame's pose, its Jacobian `J(q)` and the derivative with respect to `q` of
    /// its spatial velocity `V = J(q) qd` at fixed `qd` (6x7, rows `[omega; v]`), in closed
    /// form from the Jacobian's own columns. With `z_k` the axis of joint `k` and `J_v,k` its
    /// linear column, for a serial chain of revolute joints:
    ///
    /// ```text
    /// d omega / d q_k = z_k x sum_{i>k} z_i qd_i
    /// d v / d q_k     = z_k x sum_{i>k} J_v,i qd_i + (sum_{i<=k} z_i qd_i) x J_v,k
    /// ```
    ///
    /// (joint `k` turns every joint beyond it and the grasp point; joints up to `k` see the
    /// grasp point moved by `J_v,k`). Tested against central differences of `J(q) qd`.
    pub fn velocity_derivative(
        &self,
        q: &[f64; N_JOINTS],
        qd: &[f64; N_JOINTS],
    ) -> (Isometry3<f64>, Jacobian, Jacobian) {
        let (pose, j) = self.jacobian(q);
        let z = |k: usize| Vector3::new(j[(0, k)], j[(1, k)], j[(2, k)]);
        let jv = |k: usize| Vector3::new(j[(3, k)], j[(4, k)], j[(5, k)]);
        // suffix sums of z_i qd_i and J_v,i qd_i beyond joint k, prefix sums up to it
        let mut w_beyond = [Vector3::zeros(); 8];
        let mut v_beyond = [Vector3::zeros(); 8];
        for k in (0..N_JOINTS).rev() {
            w_beyond[k] = w_beyond[k + 1] + z(k) * qd[k];
            v_beyond[k] = v_beyond[k + 1] + jv(k) * qd[k];
        }
        let mut dv = Jacobian::zeros();
        let mut w_upto = Vector3::zeros();
        for k in 0..N_JOINTS {
            w_upto += z(k) * qd[k];
            let dw = z(k).cross(&w_beyond[k + 1]);
            let dl = z(k).cross(&v_beyond[k + 1]) + w_upto.cross(&jv(k));
            dv.set_column(k, &Matrix6x1::new(dw.x, dw.y, dw.z, dl.x, dl.y, dl.z));
        }
        (pose, j, dv)
    }
}

/// The spatial displacement `[rotation vector; translation]` taking `from` to `to` (world frame).
pub fn pose_error(from: &Isometry3<f64>, to: &Isometry3<f64>) -> Matrix6x1<f64> {
    let rot = (to.rotation * from.rotation.inverse()).scaled_axis();
    let lin = to.translation.vector - from.translation.vector;
    Matrix6x1::new(rot.x, rot.y, rot.z, lin.x, lin.y, lin.z)
}

impl Kinematics {
    /// The same arm with the tracked point moved by `tool` (grasp frame) from the grasp point,
    /// orientation unchanged: e.g. the centre of the rock held in the fingers.
    pub fn with_tool(&self, tool: &Vector3<f64>) -> Kinematics {
        let mut arm = self.arm.clone();
        arm.grasp_offset *= nalgebra::Translation3::from(*tool);
        Kinematics { arm }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::{Scene, data_dir};

    fn kin(model: models::ArmModel) -> Kinematics {
        let scene = Scene::load(data_dir()).unwrap();
        Kinematics::new(Arm::load(&scene, Some(model)).unwrap())
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for model in [models::ArmModel::Iiwa7, models::ArmModel::Iiwa14] {
            let k = kin(model);
            let q0 = Scene::load(data_dir()).unwrap().robot.q0;
            for q in [[0.0; N_JOINTS], [0.3, -0.5, 0.8, -1.2, 0.4, 1.1, -0.7], q0] {
                let (x0, j) = k.jacobian(&q);
                let h = 1e-6;
                for c in 0..N_JOINTS {
                    let mut qp = q;
                    let mut qm = q;
                    qp[c] += h;
                    qm[c] -= h;
                    let fd = (pose_error(&x0, &k.grasp_pose(&qp))
                        - pose_error(&x0, &k.grasp_pose(&qm)))
                        / (2.0 * h);
                    let err = (fd - j.column(c)).norm();
                    assert!(err < 1e-7, "{model:?} q {q:?} column {c}: {err}");
                }
            }
        }
    }

    #[test]
    fn velocity_derivative_matches_central_differences() {
        for model in [models::ArmModel::Iiwa7, models::ArmModel::Iiwa14] {
            let k = kin(model).with_tool(&Vector3::new(0.01, -0.02, 0.03));
            for (q, qd) in [
                ([0.0; N_JOINTS], [1.0, -0.5, 0.3, 0.7, -1.2, 0.4, 2.0]),
                (
                    [0.3, -0.5, 0.8, -1.2, 0.4, 1.1, -0.7],
                    [-0.4, 1.1, 0.2, -0.9, 0.6, -1.5, 0.8],
                ),
            ] {
                let (_, _, dv) = k.velocity_derivative(&q, &qd);
                let qdv = nalgebra::SVector::<f64, N_JOINTS>::from_column_slice(&qd);
                let h = 1e-6;
                for c in 0..N_JOINTS {
                    let (mut qp, mut qm) = (q, q);
                    qp[c] += h;
                    qm[c] -= h;
                    let fd = (k.jacobian(&qp).1 * qdv - k.jacobian(&qm).1 * qdv) / (2.0 * h);
                    let err = (fd - dv.column(c)).norm();
                    assert!(err < 1e-7, "{model:?} column {c}: {err}");
                }
            }
        }
    }

    #[test]
    fn forward_kinematics_of_known_poses() {
        let k = kin(models::ArmModel::Iiwa7);
        // straight up: the grasp point is 1.22 (link 7) + 0.114 (mount) + 0.11 (grasp) high
        let g = k.grasp_pose(&[0.0; N_JOINTS]);
        assert!((g.translation.vector - Vector3::new(0.0, 0.0, 1.444)).norm() < 1e-12);
        // elbow bent 90 deg forward (joint 4 about -y): the forearm and hand point along +x
        let mut q = [0.0; N_JOINTS];
        q[3] = -std::f64::consts::FRAC_PI_2;
        let g = k.grasp_pose(&q);
        let expect = Vector3::new(1.22 - 0.74 + 0.224, 0.0, 0.74);
        assert!(
            (g.translation.vector - expect).norm() < 1e-12,
            "{}",
            g.translation.vector
        );
    }
}
