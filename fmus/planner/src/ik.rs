//! Inverse kinematics of the grasp frame: damped least squares (Levenberg-Marquardt) on the
//! pose error, with joint limits kept by projection, from several seeds.
//!
//! The planner uses it to check that the poses of its task (the rock's start, the table edge,
//! the load-up) are reachable before it moves, and to pick the load-up posture. Drake does the
//! same with a nonlinear program (`InverseKinematics` + SNOPT); for a 7-joint arm and one pose
//! a projected Levenberg-Marquardt iteration converges in tens of iterations, which is all
//! this needs (no general nonlinear solver among the project's dependencies does it better).

use models::N_JOINTS;
use nalgebra::{Isometry3, SMatrix, SVector};

use crate::kinematics::{Kinematics, pose_error};

/// What the IK is asked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub pose: Isometry3<f64>,
    /// Weight of the orientation error against the position error (m per rad).
    pub rotation_weight: f64,
    /// Rotation about the grasp frame's approach axis (y) left free.
    pub free_roll: bool,
}

/// An IK answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    pub q: [f64; N_JOINTS],
    /// Position error (m) and orientation error (rad) left.
    pub position_error: f64,
    pub rotation_error: f64,
}

impl Solution {
    pub fn converged(&self) -> bool {
        self.position_error < 1e-6 && self.rotation_error < 1e-5
    }
}

/// Margin kept from the position limits (rad).
pub const LIMIT_MARGIN: f64 = 0.02;

/// Projected Levenberg-Marquardt from `seed`. Keeps every joint `LIMIT_MARGIN` inside its
/// limits. With `free_roll` the orientation error about the target's approach axis is ignored.
pub fn solve(kin: &Kinematics, target: &Target, seed: &[f64; N_JOINTS]) -> Solution {
    let limits = kin.arm.arm_limits();
    let clamp = |q: &mut [f64; N_JOINTS]| {
        for (qj, l) in q.iter_mut().zip(&limits) {
            *qj = qj.clamp(l.lower + LIMIT_MARGIN, l.upper - LIMIT_MARGIN);
        }
    };
    let mut q = *seed;
    clamp(&mut q);
    let residual = |q: &[f64; N_JOINTS]| -> (SVector<f64, 6>, SMatrix<f64, 6, N_JOINTS>) {
        let (pose, j) = kin.jacobian(q);
        let mut e = pose_error(&pose, &target.pose);
        let mut j = j;
        if target.free_roll {
            // remove the rotation about the approach axis from error and Jacobian
            let a = target.pose.rotation * nalgebra::Vector3::y();
            let p = nalgebra::Matrix3::identity() - a * a.transpose();
            let rot = p * e.fixed_rows::<3>(0);
            e.fixed_rows_mut::<3>(0).copy_from(&rot);
            let jr = p * j.fixed_rows::<3>(0);
            j.fixed_rows_mut::<3>(0).copy_from(&jr);
        }
        let w = target.rotation_weight;
        for r in 0..3 {
            e[r] *= w;
            for c in 0..N_JOINTS {
                j[(r, c)] *= w;
            }
        }
        (e, j)
    };
    let mut lambda = 1e-2;
    let (mut e, mut j) = residual(&q);
    for _ in 0..200 {
        let cost = e.norm_squared();
        if cost < 1e-14 {
            break;
        }
        let jt = j.transpose();
        let h = jt * j + SMatrix::<f64, N_JOINTS, N_JOINTS>::identity() * lambda;
        let Some(step) = h.cholesky().map(|c| c.solve(&(jt * e))) else {
            lambda *= 10.0;
            continue;
        };
        let mut trial = q;
        for (t, s) in trial.iter_mut().zip(step.iter()) {
            *t += s;
        }
        clamp(&mut trial);
        let (e2, j2) = residual(&trial);
        if e2.norm_squared() < cost {
            q = trial;
            e = e2;
            j = j2;
            lambda = (lambda * 0.3).max(1e-9);
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    let w = target.rotation_weight;
    Solution {
        q,
        position_error: e.fixed_rows::<3>(3).norm(),
        rotation_error: e.fixed_rows::<3>(0).norm() / w,
    }
}

/// The best of [`solve`] from `seed` and from a few fixed postures: the first converged
/// answer closest to `seed` (joint-space distance), else the one with the least error.
pub fn solve_seeded(kin: &Kinematics, target: &Target, seed: &[f64; N_JOINTS]) -> Solution {
    let mut seeds = vec![*seed];
    for s1 in [-1.0, 1.0] {
        for s4 in [-1.0, 1.0] {
            let mut s = *seed;
            s[1] += 0.4 * s1;
            s[3] += 0.6 * s4;
            seeds.push(s);
        }
    }
    let dist =
        |q: &[f64; N_JOINTS]| -> f64 { q.iter().zip(seed).map(|(a, b)| (a - b).powi(2)).sum() };
    let answers: Vec<Solution> = seeds.iter().map(|s| solve(kin, target, s)).collect();
    let best_converged = answers
        .iter()
        .filter(|a| a.converged())
        .min_by(|a, b| dist(&a.q).total_cmp(&dist(&b.q)));
    *best_converged.unwrap_or_else(|| {
        answers
            .iter()
            .min_by(|a, b| {
                (a.position_error + 0.1 * a.rotation_error)
                    .total_cmp(&(b.position_error + 0.1 * b.rotation_error))
            })
            .expect("seeds")
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::{Arm, ArmModel, Scene, data_dir};

    #[test]
    fn recovers_poses_of_known_postures() {
        let scene = Scene::load(data_dir()).unwrap();
        for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
            let kin = Kinematics::new(Arm::load(&scene, Some(model)).unwrap());
            for q_true in [
                [0.3, 0.5, -0.2, -1.2, 0.4, 0.9, -0.5],
                [-1.2, -0.3, 0.6, 1.0, -0.8, -0.6, 1.5],
            ] {
                let target = Target {
                    pose: kin.grasp_pose(&q_true),
                    rotation_weight: 0.3,
                    free_roll: false,
                };
                let seed = scene.robot.q0;
                let sol = solve_seeded(&kin, &target, &seed);
                let reached = kin.grasp_pose(&sol.q);
                let err = pose_error(&reached, &target.pose);
                assert!(sol.converged(), "{model:?} {sol:?}");
                assert!(err.norm() < 1e-5, "{err}");
            }
        }
    }

    #[test]
    fn an_unreachable_pose_is_reported_not_converged() {
        let scene = Scene::load(data_dir()).unwrap();
        let kin = Kinematics::new(Arm::load(&scene, None).unwrap());
        let mut pose = kin.grasp_pose(&scene.robot.q0);
        pose.translation.vector.x += 2.0;
        let sol = solve_seeded(
            &kin,
            &Target {
                pose,
                rotation_weight: 0.3,
                free_roll: false,
            },
            &scene.robot.q0,
        );
        assert!(!sol.converged());
        assert!(sol.position_error > 0.5);
    }
}
