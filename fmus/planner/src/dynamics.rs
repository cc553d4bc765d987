//! Inverse dynamics of the arm (recursive Newton-Euler on the `models` tree, world frame): the
//! joint torques that produce the accelerations `qdd` at `(q, qd)`, including the reflected
//! rotor inertia (armature) and the joint damping the arm FMU simulates, the fingers held at
//! their opening and, optionally, the rock held in the grasp as a payload.
//!
//! The planner uses it for the servo's feed-forward (`tau_ff`, gravity excluded: the arm's
//! servo compensates gravity itself) and to check a throw's torques against the efforts.
//! Written here rather than taken from a crate: no maintained Rust dynamics library reads
//! this tree (rapier's multibody is the simulator the feed-forward must be independent of).

use models::{JointKind, N_JOINTS};
use nalgebra::{Matrix3, Vector3};

use crate::kinematics::Kinematics;

/// A rigid body held rigidly in the grasp: mass, centre of mass in the grasp frame, inertia
/// about the centre of mass in the grasp frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Payload {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl Payload {
    /// A solid disc (the rock) of `mass`, `radius` and `thickness` centred at `com` (grasp
    /// frame) with its axis along the grasp frame's x (the finger motion).
    pub fn disc(mass: f64, radius: f64, thickness: f64, com: Vector3<f64>) -> Payload {
        let (transverse, axial) = models::disc_inertia(mass, radius, thickness);
        Payload {
            mass,
            com,
            inertia: Matrix3::from_diagonal(&Vector3::new(axial, transverse, transverse)),
        }
    }
}

/// Standard gravity (m/s^2), as the arm FMU's world.
pub const GRAVITY: f64 = 9.81;

impl Kinematics {
    /// Joint torques of the seven arm joints for `q`, `qd`, `qdd`; the fingers at openings
    /// `fingers` (at rest); `payload` held in the grasp; with `gravity` the torques also hold
    /// the arm against gravity.
    pub fn inverse_dynamics(
        &self,
        q: &[f64; N_JOINTS],
        qd: &[f64; N_JOINTS],
        qdd: &[f64; N_JOINTS],
        fingers: [f64; 2],
        payload: Option<&Payload>,
        gravity: bool,
    ) -> [f64; N_JOINTS] {
        let robot = &self.arm.robot;
        let poses = self.arm.link_poses(q, fingers);
        let n = robot.links.len();
        // joint coordinates by joint index
        let mut qd_j = vec![0.0; robot.joints.len()];
        let mut qdd_j = vec![0.0; robot.joints.len()];
        for (i, &j) in self.arm.arm_joints.iter().enumerate() {
            qd_j[j] = qd[i];
            qdd_j[j] = qdd[i];
        }
        // forward pass: angular velocity and acceleration, linear acceleration of each link
        // frame's origin (gravity as an upward acceleration of the base)
        let mut w = vec![Vector3::zeros(); n];
        let mut dw = vec![Vector3::zeros(); n];
        let mut a = vec![Vector3::zeros(); n];
        a[robot.root] = if gravity {
            Vector3::new(0.0, 0.0, GRAVITY)
        } else {
            Vector3::zeros()
        };
        let mut axes = vec![Vector3::zeros(); robot.joints.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            let (p, c) = (j.parent, j.child);
            let r = poses[c].translation.vector - poses[p].translation.vector;
            let axis = poses[c].rotation * j.axis.into_inner();
            axes[ji] = axis;
            let (wp, dwp) = (w[p], dw[p]);
            let mut ac = a[p] + dwp.cross(&r) + wp.cross(&wp.cross(&r));
            let (mut wc, mut dwc) = (wp, dwp);
            match j.kind {
                JointKind::Revolute => {
                    wc += axis * qd_j[ji];
                    dwc += axis * qdd_j[ji] + wp.cross(&(axis * qd_j[ji]));
                }
                JointKind::Prismatic => {
                    // the fingers are at rest relative to the gripper
                    ac += axis * qdd_j[ji] + 2.0 * wp.cross(&(axis * qd_j[ji]));
                }
                JointKind::Fixed => {}
            }
            w[c] = wc;
            dw[c] = dwc;
            a[c] = ac;
        }
        // Newton-Euler of every link: force and moment about its frame's origin
        let mut f = vec![Vector3::zeros(); n];
        let mut m = vec![Vector3::zeros(); n];
        let mut body =
            |i: usize, mass: f64, com_world: Vector3<f64>, inertia_world: Matrix3<f64>| {
                let rc = com_world - poses[i].translation.vector;
                let acc = a[i] + dw[i].cross(&rc) + w[i].cross(&w[i].cross(&rc));
                let force = mass * acc;
                let moment = inertia_world * dw[i] + w[i].cross(&(inertia_world * w[i]));
                f[i] += force;
                m[i] += moment + rc.cross(&force);
            };
        for (i, link) in robot.links.iter().enumerate() {
            let rot = poses[i].rotation.to_rotation_matrix();
            let com = poses[i] * nalgebra::Point3::from(link.mass.com);
            let inertia = rot.matrix() * link.mass.inertia * rot.matrix().transpose();
            body(i, link.mass.mass, com.coords, inertia);
        }
        if let Some(pl) = payload {
            let g = self.arm.grasp_link;
            let grasp = poses[g] * self.arm.grasp_offset;
            let rot = grasp.rotation.to_rotation_matrix();
            let com = grasp * nalgebra::Point3::from(pl.com);
            body(
                g,
                pl.mass,
                com.coords,
                rot.matrix() * pl.inertia * rot.matrix().transpose(),
            );
        }
        // backward pass: accumulate children into parents, read the joint torques
        let mut tau_j = vec![0.0; robot.joints.len()];
        for (ji, j) in robot.joints.iter().enumerate().rev() {
            let (p, c) = (j.parent, j.child);
            if j.kind == JointKind::Revolute {
                tau_j[ji] = axes[ji].dot(&m[c]);
            }
            let r = poses[c].translation.vector - poses[p].translation.vector;
            let (fc, mc) = (f[c], m[c]);
            f[p] += fc;
            m[p] += mc + r.cross(&fc);
        }
        let mut tau = [0.0; N_JOINTS];
        for (i, &j) in self.arm.arm_joints.iter().enumerate() {
            let joint = &robot.joints[j];
            tau[i] = tau_j[j] + joint.armature * qdd[i] + joint.damping * qd[i];
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::{Arm, ArmModel, Scene, data_dir};

    fn kin(model: ArmModel) -> Kinematics {
        let scene = Scene::load(data_dir()).unwrap();
        Kinematics::new(Arm::load(&scene, Some(model)).unwrap())
    }

    /// The mass matrix from unit accelerations is symmetric and positive definite, and the
    /// torques are linear in qdd.
    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
            let k = kin(model);
            let q = [0.3, -0.7, 0.5, 1.1, -0.4, 0.9, 0.2];
            let qd = [0.5, -0.3, 0.8, 0.1, -0.6, 0.4, 1.0];
            let bias = k.inverse_dynamics(&q, &qd, &[0.0; N_JOINTS], [0.01, 0.01], None, false);
            let mut mm = nalgebra::SMatrix::<f64, N_JOINTS, N_JOINTS>::zeros();
            for c in 0..N_JOINTS {
                let mut e = [0.0; N_JOINTS];
                e[c] = 1.0;
                let t = k.inverse_dynamics(&q, &qd, &e, [0.01, 0.01], None, false);
                for r in 0..N_JOINTS {
                    mm[(r, c)] = t[r] - bias[r];
                }
            }
            let asym = (mm - mm.transpose()).abs().max();
            assert!(asym < 1e-10 * mm.abs().max(), "{model:?} asymmetry {asym}");
            assert!(mm.cholesky().is_some(), "{model:?} not positive definite");
        }
    }

    /// Power balance without gravity and damping: d/dt (1/2 qd' M qd) = qd' tau along a
    /// trajectory, checked by integrating both sides.
    #[test]
    fn torques_balance_the_kinetic_energy() {
        let k = kin(ArmModel::Iiwa7);
        let mut undamped = k.clone();
        for j in undamped.arm.arm_joints {
            undamped.arm.robot.joints[j].damping = 0.0;
        }
        let traj = |t: f64| -> ([f64; N_JOINTS], [f64; N_JOINTS], [f64; N_JOINTS]) {
            let mut q = [0.0; N_JOINTS];
            let mut qd = [0.0; N_JOINTS];
            let mut qdd = [0.0; N_JOINTS];
            for j in 0..N_JOINTS {
                let (a, w) = (0.5 + 0.1 * j as f64, 1.0 + 0.3 * j as f64);
                q[j] = a * (w * t).sin();
                qd[j] = a * w * (w * t).cos();
                qdd[j] = -a * w * w * (w * t).sin();
            }
            (q, qd, qdd)
        };
        let energy = |t: f64| -> f64 {
            let (q, qd, _) = traj(t);
            let bias = undamped.inverse_dynamics(
                &q,
                &[0.0; N_JOINTS],
                &[0.0; N_JOINTS],
                [0.0; 2],
                None,
                false,
            );
            let mqd = undamped.inverse_dynamics(&q, &[0.0; N_JOINTS], &qd, [0.0; 2], None, false);
            0.5 * (0..N_JOINTS)
                .map(|j| qd[j] * (mqd[j] - bias[j]))
                .sum::<f64>()
        };
        let (t_end, steps) = (1.0, 4000);
        let h = t_end / steps as f64;
        let power = |t: f64| -> f64 {
            let (q, qd, qdd) = traj(t);
            let tau = undamped.inverse_dynamics(&q, &qd, &qdd, [0.0; 2], None, false);
            (0..N_JOINTS).map(|j| qd[j] * tau[j]).sum()
        };
        // Simpson's rule
        let mut work = power(0.0) + power(t_end);
        for i in 1..steps {
            work += power(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        work *= h / 3.0;
        let de = energy(t_end) - energy(0.0);
        println!("kinetic energy change {de:.9} J, work {work:.9} J");
        assert!(
            (de - work).abs() < 1e-8 * de.abs().max(1.0),
            "{de} vs {work}"
        );
    }
}
