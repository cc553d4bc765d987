//! Differential inverse kinematics, the formulation of Drake's
//! `DifferentialInverseKinematics`, solved as a QP with clarabel.
//!
//! Given the commanded grasp-frame spatial velocity `V` (`[omega; v]`, world frame), find the
//! joint velocities `qd` and a scale `alpha` in `[0, 1]`:
//!
//! ```text
//! minimise   -w_alpha alpha + 1/2 w_null |P (qd - qd_nominal)|^2 + 1/2 eps |qd|^2
//! subject to J qd = alpha V                      (follow V's direction exactly, scaled)
//!            0 <= alpha <= 1
//!            qd_lo <= qd <= qd_hi,  qd_lo = max(-v_max, (q_min - q)/dt, qd_prev - a_max dt)
//!                                   qd_hi = min( v_max, (q_max - q)/dt, qd_prev + a_max dt)
//! ```
//!
//! `P = I - J^+ J` projects onto the null space, `qd_nominal = k (q_nominal - q)` pulls the
//! posture towards a nominal one without disturbing the hand. When the limits leave no room
//! to move along `V`, `alpha` goes to zero and the result says `stuck` instead of moving the
//! hand somewhere else.

use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use models::{Limits, N_JOINTS};
#[cfg(test)]
use nalgebra::SMatrix;
use nalgebra::{DMatrix, Matrix6x1};

use crate::kinematics::Jacobian;
use crate::sparse::from_dense;

/// Tuning of the QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Control period (s).
    pub dt: f64,
    /// Weight of `alpha` (tracking) against the posture term.
    pub alpha_weight: f64,
    /// Weight of the null-space posture term.
    pub null_weight: f64,
    /// Gain of the nominal-posture velocity (1/s).
    pub nominal_gain: f64,
    /// Fraction of the published velocity limits to use.
    pub velocity_scale: f64,
    /// Fraction of the acceleration limits to use.
    pub acceleration_scale: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            dt: 1e-3,
            alpha_weight: 100.0,
            null_weight: 1.0,
            nominal_gain: 1.0,
            velocity_scale: 1.0,
            acceleration_scale: 1.0,
        }
    }
}

/// The answer of one differential IK step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub qd: [f64; N_JOINTS],
    /// How much of the commanded velocity is achieved (1: all of it).
    pub alpha: f64,
    /// `alpha` below 1e-3, or no joint velocity inside the limits moves the hand along the
    /// command: the limits leave no room to follow it.
    pub stuck: bool,
    /// The hand moves exactly along the command (`J qd = alpha V`). False when the limits
    /// (typically a joint that cannot decelerate in one step) admit no such velocity; then the
    /// hand velocity is the closest to `alpha V` in the least-squares sense, and `stuck` is set.
    pub exact: bool,
}

/// Why a differential IK step has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiffIkError {
    /// The solver failed (status); the limits may be inconsistent (e.g. q outside its range).
    #[error("differential IK QP not solved: {0}")]
    Solver(String),
}

/// One step: joint velocities that move the grasp frame at `alpha * v_cmd`.
#[allow(clippy::too_many_arguments)]
pub fn solve(
    params: &Params,
    limits: &[Limits; N_JOINTS],
    q: &[f64; N_JOINTS],
    qd_prev: &[f64; N_JOINTS],
    q_nominal: &[f64; N_JOINTS],
    jacobian: &Jacobian,
    v_cmd: &Matrix6x1<f64>,
) -> Result<Step, DiffIkError> {
    solve_with(params, limits, q, qd_prev, q_nominal, jacobian, v_cmd, true)
}

/// [`solve`], with the exact two-dimensional solution ([`reduced`]) or only the general QP.
#[allow(clippy::too_many_arguments)]
fn solve_with(
    params: &Params,
    limits: &[Limits; N_JOINTS],
    q: &[f64; N_JOINTS],
    qd_prev: &[f64; N_JOINTS],
    q_nominal: &[f64; N_JOINTS],
    jacobian: &Jacobian,
    v_cmd: &Matrix6x1<f64>,
    use_reduced: bool,
) -> Result<Step, DiffIkError> {
    // the variables: the joint velocities, then alpha (the share of the command achieved)
    const ALPHA: usize = N_JOINTS;
    const N: usize = N_JOINTS + 1;
    // the inequality rows: two velocity bounds per joint, then alpha in [0, 1]
    const BOUNDS: usize = 2 * N_JOINTS + 2;
    let j = jacobian;
    let qd_nom: [f64; N_JOINTS] =
        std::array::from_fn(|i| params.nominal_gain * (q_nominal[i] - q[i]));
    let mut bounds = [(0.0, 0.0); N_JOINTS];
    for i in 0..N_JOINTS {
        let l = &limits[i];
        let vmax = params.velocity_scale * l.velocity;
        let amax = params.acceleration_scale * l.acceleration.unwrap_or(f64::INFINITY);
        // position limits as velocity bounds that leave room to brake: moving towards a
        // limit at most as fast as the acceleration limit can stop before it
        let room_up = (l.upper - q[i]).max(0.0);
        let room_down = (q[i] - l.lower).max(0.0);
        let brake = |room: f64| {
            if amax.is_finite() {
                brake_bound(room, amax, params.dt)
            } else {
                room / params.dt
            }
        };
        let mut hi = vmax.min(brake(room_up)).min(qd_prev[i] + amax * params.dt);
        let mut lo = (-vmax)
            .max(-brake(room_down))
            .max(qd_prev[i] - amax * params.dt);
        if lo > hi {
            // only when the previous velocity already broke the bounds (e.g. a first call at
            // speed): the position limit wins over the acceleration limit
            if qd_prev[i] > hi {
                lo = hi;
            } else {
                hi = lo;
            }
        }
        bounds[i] = (lo, hi);
    }
    // the interior-point solution meets the bounds to the solver's tolerance; clip it so that
    // the limits hold exactly
    let clip = |x: &[f64]| -> [f64; N_JOINTS] {
        std::array::from_fn(|i| x[i].clamp(bounds[i].0, bounds[i].1))
    };
    let exact_step = |(qd, alpha): ([f64; N_JOINTS], f64)| Step {
        qd: clip(&qd),
        alpha,
        stuck: alpha < 1e-3,
        exact: true,
    };
    // the exact solution's particular solution and null vector: from the normal equations
    // when the Jacobian is well conditioned (fixed-size, no allocation), else from the SVD
    let split = if use_reduced {
        NullSplit::from_gram(j, v_cmd)
    } else {
        None
    };
    if let Some(split) = &split
        && let Some(solution) = reduced(params, split, &qd_nom, &bounds)
    {
        return Ok(exact_step(solution));
    }
    // null-space projector P = I - J^+ J
    let jdyn = DMatrix::from_fn(6, N_JOINTS, |r, c| j[(r, c)]);
    let pinv = jdyn
        .clone()
        .pseudo_inverse(1e-9)
        .map_err(|e| DiffIkError::Solver(format!("pseudo-inverse: {e}")))?;
    let p = DMatrix::identity(N_JOINTS, N_JOINTS) - &pinv * &jdyn;
    if use_reduced
        && split.is_none()
        && let Some(split) = NullSplit::from_pseudo_inverse(&pinv, &p, &jdyn, v_cmd)
        && let Some(solution) = reduced(params, &split, &qd_nom, &bounds)
    {
        return Ok(exact_step(solution));
    }

    // The general QP, built only when the exact solution above does not apply (a rank-
    // deficient Jacobian or an empty polygon): the matrices cost more than that solution.
    let ptp = p.transpose() * &p;
    let eps = 1e-6;
    let mut h = DMatrix::zeros(N, N);
    let mut c = vec![0.0; N];
    for r in 0..N_JOINTS {
        for k in 0..N_JOINTS {
            h[(r, k)] = params.null_weight * ptp[(r, k)];
        }
        h[(r, r)] += eps;
        c[r] = -params.null_weight * (0..N_JOINTS).map(|k| ptp[(r, k)] * qd_nom[k]).sum::<f64>();
    }
    h[(ALPHA, ALPHA)] = eps;
    c[ALPHA] = -params.alpha_weight;
    // rows: 6 equalities, then the velocity bounds, then the 2 alpha bounds
    let mut a = DMatrix::zeros(6 + BOUNDS, N);
    let mut b = vec![0.0; 6 + BOUNDS];
    for r in 0..6 {
        for k in 0..N_JOINTS {
            a[(r, k)] = j[(r, k)];
        }
        a[(r, ALPHA)] = -v_cmd[r];
    }
    for (i, &(lo, hi)) in bounds.iter().enumerate() {
        // qd_i <= hi  and  -qd_i <= -lo
        a[(6 + 2 * i, i)] = 1.0;
        b[6 + 2 * i] = hi;
        a[(6 + 2 * i + 1, i)] = -1.0;
        b[6 + 2 * i + 1] = -lo;
    }
    let row = 6 + 2 * N_JOINTS;
    a[(row, ALPHA)] = 1.0;
    b[row] = 1.0;
    a[(row + 1, ALPHA)] = -1.0;
    b[row + 1] = 0.0;
    let exact = qp(&h, &c, &a, &b, 6)?;
    if let Some(x) = exact {
        let alpha = x[ALPHA].clamp(0.0, 1.0);
        return Ok(Step {
            qd: clip(&x),
            alpha,
            stuck: alpha < 1e-3,
            exact: true,
        });
    }
    // No velocity inside the limits moves the hand along the command: the equality becomes a
    // heavily weighted least-squares term, so the answer stays inside the limits.
    const SOFT: f64 = 1e4;
    let aeq = a.rows(0, 6).into_owned();
    let h_soft = &h + aeq.transpose() * &aeq * SOFT;
    let a_ineq = a.rows(6, BOUNDS).into_owned();
    let x = qp(&h_soft, &c, &a_ineq, &b[6..], 0)?
        .ok_or_else(|| DiffIkError::Solver("the joint limits are inconsistent".into()))?;
    Ok(Step {
        qd: clip(&x),
        alpha: x[ALPHA].clamp(0.0, 1.0),
        stuck: true,
        exact: false,
    })
}

/// The QP above solved exactly in the two dimensions its equality leaves, when the Jacobian
/// has full rank. Then `J qd = alpha V` holds exactly for `qd = alpha J^+ V + z n`, with `n`
/// the unit vector spanning the null space of `J` (a 7-joint arm has one redundant
/// direction), and the objective separates:
///
/// ```text
/// -w_alpha alpha + 1/2 w_null (z - n . qd_nominal)^2 + 1/2 eps (alpha^2 |J^+ V|^2 + z^2)
/// ```
///
/// subject to 16 half-planes (the joint velocity bounds and `0 <= alpha <= 1`). The optimum of
/// a convex quadratic over a polygon is its unconstrained minimum when that is inside,
/// otherwise the minimum over one of the edges: each line of a constraint, restricted to the
/// segment the others leave, is a one-dimensional quadratic. Enumerating them costs about a
/// microsecond where clarabel takes 80 us per step of the 1 kHz controller (most of the
/// planner FMU's time). `None` when the Jacobian is rank deficient or the polygon is empty
/// (the caller falls back to the general QP).
fn reduced(
    params: &Params,
    split: &NullSplit,
    qd_nom: &[f64; N_JOINTS],
    bounds: &[(f64, f64); N_JOINTS],
) -> Option<([f64; N_JOINTS], f64)> {
    let (vp, n) = (split.particular, split.null);
    let eps = 1e-6;
    // separable objective 1/2 (h_a a^2 + h_z z^2) + g_a a + g_z z
    let h_a = eps * vp.iter().map(|x| x * x).sum::<f64>();
    let h_z = params.null_weight + eps;
    let g_a = -params.alpha_weight;
    let g_z = -params.null_weight * (0..N_JOINTS).map(|i| n[i] * qd_nom[i]).sum::<f64>();
    let f = |a: f64, z: f64| 0.5 * (h_a * a * a + h_z * z * z) + g_a * a + g_z * z;
    // half-planes r_a a + r_z z <= r_b
    let mut planes = [(1.0, 0.0, 1.0); 16];
    for i in 0..N_JOINTS {
        planes[2 * i] = (vp[i], n[i], bounds[i].1);
        planes[2 * i + 1] = (-vp[i], -n[i], -bounds[i].0);
    }
    planes[15] = (-1.0, 0.0, 0.0);
    let tol = |b: f64| 1e-12 * (1.0 + b.abs());
    let inside = |a: f64, z: f64| {
        planes
            .iter()
            .all(|&(pa, pz, b)| pa * a + pz * z <= b + tol(b))
    };
    let mut best: Option<(f64, f64, f64)> = None;
    let consider = |a: f64, z: f64, best: &mut Option<(f64, f64, f64)>| {
        if inside(a, z) && best.is_none_or(|(fb, _, _)| f(a, z) < fb) {
            *best = Some((f(a, z), a, z));
        }
    };
    // the unconstrained minimum (alpha's curvature is tiny: usually far outside)
    if h_a > 0.0 {
        consider(-g_a / h_a, -g_z / h_z, &mut best);
    }
    for (i, &(pa, pz, b)) in planes.iter().enumerate() {
        let len2 = pa * pa + pz * pz;
        if len2 < 1e-24 {
            continue;
        }
        // the line: x0 + t d, with x0 the point of the line closest to the origin
        let (x0a, x0z) = (pa * b / len2, pz * b / len2);
        let (da, dz) = (-pz, pa);
        // the segment of the line inside the other half-planes
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut empty = false;
        for (k, &(qa, qz, c)) in planes.iter().enumerate() {
            if k == i {
                continue;
            }
            let slope = qa * da + qz * dz;
            let room = c - (qa * x0a + qz * x0z);
            if slope.abs() < 1e-14 {
                if room < -tol(c) {
                    empty = true;
                    break;
                }
            } else if slope > 0.0 {
                hi = hi.min(room / slope);
            } else {
                lo = lo.max(room / slope);
            }
        }
        if empty || lo > hi + 1e-12 || !lo.is_finite() || !hi.is_finite() {
            // every line here is bounded by the alpha and velocity limits; an unbounded
            // segment means a degenerate plane: leave it to the general QP
            if !empty && lo <= hi && (!lo.is_finite() || !hi.is_finite()) {
                return None;
            }
            continue;
        }
        let hi = hi.max(lo);
        // the one-dimensional quadratic along the line
        let ht = h_a * da * da + h_z * dz * dz;
        let gt = h_a * x0a * da + h_z * x0z * dz + g_a * da + g_z * dz;
        consider(x0a + lo * da, x0z + lo * dz, &mut best);
        consider(x0a + hi * da, x0z + hi * dz, &mut best);
        if ht > 0.0 {
            let t = (-gt / ht).clamp(lo, hi);
            consider(x0a + t * da, x0z + t * dz, &mut best);
        }
    }
    let (_, a, z) = best?;
    Some((std::array::from_fn(|i| a * vp[i] + z * n[i]), a))
}

/// `J qd = V` split as `qd = J^+ V + z n` for a full-rank 6 x 7 Jacobian: the minimum-norm
/// solution and the unit vector spanning the null space (its sign is arbitrary).
struct NullSplit {
    particular: [f64; N_JOINTS],
    null: [f64; N_JOINTS],
}

impl NullSplit {
    /// From the null-space projector `P = I - J^+ J` (`= n n'` at full rank: its largest
    /// column is along `n`) and `J^+ V`; `None` unless the null space is one-dimensional and
    /// `J^+ V` solves `J qd = V` to 1e-9 (V in the range of J).
    fn from_projector(
        projector: &nalgebra::SMatrix<f64, N_JOINTS, N_JOINTS>,
        particular: [f64; N_JOINTS],
        residual: f64,
        v_cmd: &Matrix6x1<f64>,
    ) -> Option<NullSplit> {
        let col = (0..N_JOINTS).max_by(|&a, &b| {
            projector
                .column(a)
                .norm()
                .total_cmp(&projector.column(b).norm())
        })?;
        let norm = projector.column(col).norm();
        let trace = projector.trace();
        if norm < 1e-6 || (trace - 1.0).abs() > 1e-6 || residual > 1e-9 * (1.0 + v_cmd.norm()) {
            return None; // not a one-dimensional null space (rank deficient), or inexact
        }
        Some(NullSplit {
            particular,
            null: std::array::from_fn(|i| projector[(i, col)] / norm),
        })
    }

    /// Through the normal equations: `J^+ = J' (J J')^-1` with a Cholesky factorisation of
    /// the 6 x 6 Gram matrix, in fixed-size arithmetic (an SVD of the dynamic 6 x 7 matrix
    /// was most of a control period's cost). The Gram matrix squares the condition number,
    /// so this declines while the Cholesky pivots span more than three decades (their ratio
    /// is a lower bound on J's condition number) and whenever the split does not check out:
    /// `|J n|` and `|J J^+ V - V|` within 1e-9 (the latter's error grows as the condition
    /// number squared). The caller then takes the SVD, whose threshold of 1e-9 on the
    /// singular values admits far worse conditioning.
    fn from_gram(j: &Jacobian, v_cmd: &Matrix6x1<f64>) -> Option<NullSplit> {
        let gram = j * j.transpose();
        let chol = gram.cholesky()?;
        let l = chol.l_dirty();
        let (lo, hi) = (0..6).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
            (lo.min(l[(i, i)].abs()), hi.max(l[(i, i)].abs()))
        });
        // L's pivots lie within J's singular values' range
        if lo.is_nan() || lo <= 0.0 || hi / lo > 1e3 {
            return None;
        }
        let m = chol.solve(j); // (J J')^-1 J
        let projector =
            nalgebra::SMatrix::<f64, N_JOINTS, N_JOINTS>::identity() - j.transpose() * m;
        let particular = j.transpose() * chol.solve(v_cmd);
        let residual = (j * particular - v_cmd).norm();
        let split = Self::from_projector(
            &projector,
            std::array::from_fn(|i| particular[i]),
            residual,
            v_cmd,
        )?;
        let jn = j * nalgebra::SVector::<f64, N_JOINTS>::from(split.null);
        (jn.norm() <= 1e-9).then_some(split)
    }

    /// From the SVD's pseudo-inverse and projector (dynamic matrices).
    fn from_pseudo_inverse(
        pinv: &DMatrix<f64>,
        projector: &DMatrix<f64>,
        j: &DMatrix<f64>,
        v_cmd: &Matrix6x1<f64>,
    ) -> Option<NullSplit> {
        let v = nalgebra::DVector::from_column_slice(v_cmd.as_slice());
        let vp = pinv * &v;
        let residual = (j * &vp - v).norm();
        let projector =
            nalgebra::SMatrix::<f64, N_JOINTS, N_JOINTS>::from_fn(|r, c| projector[(r, c)]);
        Self::from_projector(&projector, std::array::from_fn(|i| vp[i]), residual, v_cmd)
    }
}

/// The largest speed from which braking at `a` one control step at a time (speeds v,
/// v - a dt, v - 2 a dt, ... each held for dt) stops within `room`. With `v = (n + f) a dt`
/// the distance is `a dt^2 (n + 1) (n/2 + f)`; inverting it gives the bound. Using it as the
/// velocity limit towards a joint limit keeps every later step feasible: the braking sequence
/// from `v` fits in `room`, so the one from `v - a dt` fits in what is left.
pub fn brake_bound(room: f64, a: f64, dt: f64) -> f64 {
    let room = room.max(0.0);
    let u = a * dt * dt;
    let n = ((-1.0 + (1.0 + 8.0 * room / u).sqrt()) / 2.0)
        .floor()
        .max(0.0);
    let f = (room / (u * (n + 1.0)) - n / 2.0).clamp(0.0, 1.0);
    (n + f) * a * dt
}

/// Solves `min 1/2 x'Hx + c'x` s.t. the first `n_eq` rows of `A x = b` and the rest `A x <= b`.
/// `Ok(None)` when infeasible.
fn qp(
    h: &DMatrix<f64>,
    c: &[f64],
    a: &DMatrix<f64>,
    b: &[f64],
    n_eq: usize,
) -> Result<Option<Vec<f64>>, DiffIkError> {
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if n_eq > 0 {
        cones.push(ZeroConeT(n_eq));
    }
    cones.push(NonnegativeConeT(a.nrows() - n_eq));
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(
        &from_dense(h, true),
        c,
        &from_dense(a, false),
        b,
        &cones,
        settings,
    )
    .map_err(|e| DiffIkError::Solver(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(Some(solver.solution.x.clone())),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Ok(None),
        s => Err(DiffIkError::Solver(format!("{s:?}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{Kinematics, pose_error};
    use models::{Arm, Scene, data_dir};
    use nalgebra::Vector3;

    /// Reproducible numbers uniform in [-1, 1) (a 64-bit LCG, the top 53 bits).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    fn kin() -> (Kinematics, [f64; N_JOINTS]) {
        let scene = Scene::load(data_dir()).unwrap();
        (
            Kinematics::new(Arm::load(&scene, None).unwrap()),
            scene.robot.q0,
        )
    }

    /// Drives a perfect kinematic arm (q += qd dt) with a pose-tracking command towards the
    /// points of `path(t)` (orientation held), returning the largest distance from the line
    /// and the final error.
    fn follow(
        k: &Kinematics,
        q0: [f64; N_JOINTS],
        path: impl Fn(f64) -> Vector3<f64>,
        velocity: impl Fn(f64) -> Vector3<f64>,
        duration: f64,
    ) -> (f64, f64, [f64; N_JOINTS], Vec<Step>) {
        let params = Params::default();
        let limits = k.arm.arm_limits();
        let start = k.grasp_pose(&q0);
        let mut q = q0;
        let mut qd = [0.0; N_JOINTS];
        let mut worst = 0.0f64;
        let mut steps = Vec::new();
        let n = (duration / params.dt) as usize;
        for i in 0..n {
            let t = i as f64 * params.dt;
            let (pose, j) = k.jacobian(&q);
            let mut target = start;
            target.translation.vector = path(t + params.dt);
            // feed-forward velocity plus a proportional correction of the pose error
            let err = pose_error(&pose, &target);
            let ff = velocity(t);
            let v = Matrix6x1::new(0.0, 0.0, 0.0, ff.x, ff.y, ff.z) + err * 0.5 / params.dt;
            let step = solve(&params, &limits, &q, &qd, &q0, &j, &v).unwrap();
            qd = step.qd;
            for (qi, vi) in q.iter_mut().zip(qd) {
                *qi += vi * params.dt;
            }
            worst = worst.max((k.grasp_pose(&q).translation.vector - path(t + params.dt)).norm());
            steps.push(step);
        }
        let end = (k.grasp_pose(&q).translation.vector - path(duration)).norm();
        (worst, end, q, steps)
    }

    #[test]
    fn brake_bound_stops_exactly_within_the_room() {
        let (a, dt) = (13.76, 1e-3);
        for room in [0.0, 1e-7, 1e-5, 1e-3, 0.05, 0.5, 2.0] {
            let v0 = brake_bound(room, a, dt);
            let (mut v, mut travelled) = (v0, 0.0);
            while v > 0.0 {
                travelled += v * dt;
                v -= a * dt;
            }
            assert!(
                travelled <= room + 1e-12,
                "room {room}: travelled {travelled}"
            );
            assert!(
                travelled >= room - a * dt * dt - 1e-12,
                "room {room}: bound too tight"
            );
        }
    }

    #[test]
    fn tracks_a_straight_cartesian_line_within_a_millimetre() {
        let (k, q0) = kin();
        let p0 = k.grasp_pose(&q0).translation.vector;
        let d = Vector3::new(0.15, 0.1, -0.08);
        let duration = 2.0;
        // smooth start and stop: s(t) = 3 t^2 - 2 t^3 over the duration
        let s = |t: f64| {
            let u = (t / duration).clamp(0.0, 1.0);
            3.0 * u * u - 2.0 * u * u * u
        };
        let ds = |t: f64| {
            let u = (t / duration).clamp(0.0, 1.0);
            (6.0 * u - 6.0 * u * u) / duration
        };
        let (worst, end, _, steps) = follow(&k, q0, |t| p0 + d * s(t), |t| d * ds(t), duration);
        println!(
            "straight line of {:.3} m: largest deviation {worst:.2e} m, end error {end:.2e} m",
            d.norm()
        );
        assert!(worst < 1e-3 && end < 1e-3);
        assert!(steps.iter().all(|s| !s.stuck));
    }

    #[test]
    fn never_violates_a_limit_and_reports_stuck_instead_of_wandering() {
        // ask for 1 m/s outwards for 3 s: the arm stretches until the limits stop it
        let (k, q0) = kin();
        let params = Params::default();
        let limits = k.arm.arm_limits();
        let mut q = q0;
        let mut qd = [0.0; N_JOINTS];
        let dir = Vector3::new(0.0, -1.0, 0.0);
        let mut stuck_at = None;
        let mut inexact = 0;
        for i in 0..3000 {
            let (pose, j) = k.jacobian(&q);
            let v = Matrix6x1::new(0.0, 0.0, 0.0, dir.x, dir.y, dir.z);
            let step = solve(&params, &limits, &q, &qd, &q0, &j, &v).unwrap();
            for (m, l) in limits.iter().enumerate() {
                assert!(
                    step.qd[m].abs() <= l.velocity * (1.0 + 1e-6),
                    "velocity limit {m}"
                );
                let a = (step.qd[m] - qd[m]) / params.dt;
                assert!(
                    a.abs() <= l.acceleration.unwrap() * (1.0 + 1e-6) + 1e-6,
                    "acceleration limit {m}: {a}"
                );
            }
            // the hand moves along the command or not at all
            let moved = j * SMatrix::<f64, N_JOINTS, 1>::from_column_slice(&step.qd);
            let lin = Vector3::new(moved[3], moved[4], moved[5]);
            if step.exact {
                assert!(
                    (lin - dir * step.alpha).norm() < 1e-6,
                    "hand velocity off the commanded direction"
                );
            } else {
                inexact += 1;
                assert!(step.stuck);
            }
            qd = step.qd;
            for (m, qi) in q.iter_mut().enumerate() {
                *qi += qd[m] * params.dt;
                assert!(
                    *qi >= limits[m].lower - 1e-9 && *qi <= limits[m].upper + 1e-9,
                    "position limit {m}: q {} qd {} step {i} exact {} limits {:?}",
                    *qi,
                    qd[m],
                    step.exact,
                    limits[m]
                );
            }
            if step.stuck && stuck_at.is_none() {
                stuck_at = Some((i, pose.translation.vector));
            }
        }
        let (i, p) = stuck_at.expect("reports stuck at the edge of the workspace");
        println!(
            "stuck after {:.3} s at {:?}; {inexact} of 3000 steps had no exact answer",
            i as f64 * params.dt,
            p.as_slice()
        );
    }

    fn projector(j: &Jacobian) -> DMatrix<f64> {
        let jd = DMatrix::from_fn(6, N_JOINTS, |r, c| j[(r, c)]);
        let pinv = jd.clone().pseudo_inverse(1e-9).unwrap();
        DMatrix::identity(N_JOINTS, N_JOINTS) - &pinv * &jd
    }

    /// The normal-equations split against the SVD's at random postures: the same minimum-norm
    /// solution and null vector (up to its sign) to 1e-12, and near the elbow's singularity
    /// (the arm stretched, q4 -> 0) the normal equations decline before the split degrades.
    #[test]
    fn the_gram_split_equals_the_svds_and_declines_near_a_singularity() {
        let (k, q0) = kin();
        let mut rnd = uniform(777);
        let svd_split = |j: &Jacobian, v: &Matrix6x1<f64>| {
            let jd = DMatrix::from_fn(6, N_JOINTS, |r, c| j[(r, c)]);
            let pinv = jd.clone().pseudo_inverse(1e-9).unwrap();
            let p = DMatrix::identity(N_JOINTS, N_JOINTS) - &pinv * &jd;
            NullSplit::from_pseudo_inverse(&pinv, &p, &jd, v)
        };
        let mut compared = 0;
        for _ in 0..200 {
            let q: [f64; N_JOINTS] = std::array::from_fn(|i| q0[i] + 0.8 * rnd());
            let v = Matrix6x1::from_fn(|_, _| rnd());
            let (_, j) = k.jacobian(&q);
            let (Some(a), Some(b)) = (NullSplit::from_gram(&j, &v), svd_split(&j, &v)) else {
                continue;
            };
            compared += 1;
            let sign = a
                .null
                .iter()
                .zip(&b.null)
                .map(|(x, y)| x * y)
                .sum::<f64>()
                .signum();
            for i in 0..N_JOINTS {
                assert!((a.particular[i] - b.particular[i]).abs() < 1e-12 * (1.0 + v.norm()));
                assert!((a.null[i] - sign * b.null[i]).abs() < 1e-12);
            }
        }
        assert!(compared > 190, "{compared} of 200 compared");
        // towards the stretched elbow the Gram path stops first; the SVD still splits
        let mut declined_while_svd_splits = false;
        for e in [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6] {
            let mut q = q0;
            q[3] = e;
            let (_, j) = k.jacobian(&q);
            let v = Matrix6x1::from_fn(|r, _| [0.0, 0.0, 0.0, 0.1, 0.0, 0.0][r]);
            match (NullSplit::from_gram(&j, &v), svd_split(&j, &v)) {
                (Some(a), Some(b)) => {
                    for i in 0..N_JOINTS {
                        let tol = 1e-9 * (1.0 + b.particular[i].abs());
                        assert!((a.particular[i] - b.particular[i]).abs() < tol, "q4 = {e}");
                    }
                }
                (None, Some(_)) => declined_while_svd_splits = true,
                (Some(_), None) => panic!("q4 = {e}: the Gram path split what the SVD could not"),
                (None, None) => {}
            }
        }
        assert!(declined_while_svd_splits);
    }

    /// The exact two-dimensional solution against the general QP (clarabel) at random
    /// postures, commands and previous velocities, with bounds active and not: an objective
    /// no worse, the same alpha to 1e-6, `J qd = alpha V` to 1e-9, and joint velocities to
    /// 1e-3 rad/s (the posture term is weak beside alpha's: a null-space error of 1e-4 rad/s
    /// costs 1e-8, within the interior-point solver's gap).
    #[test]
    fn the_reduced_solution_is_the_qp_solution() {
        let (k, q0) = kin();
        let limits = k.arm.arm_limits();
        let mut rnd = uniform(12345);
        let (mut active, mut exact, mut full) = (0, 0, 0);
        for trial in 0..300 {
            let q: [f64; N_JOINTS] = std::array::from_fn(|i| q0[i] + 0.5 * rnd());
            // at rest, or moving as the previous step commanded (then consistent with J)
            let qd_prev: [f64; N_JOINTS] = if trial % 2 == 0 {
                [0.0; N_JOINTS]
            } else {
                std::array::from_fn(|_| 0.02 * rnd())
            };
            let nominal: [f64; N_JOINTS] = std::array::from_fn(|i| q0[i] + 0.3 * rnd());
            let scale = [5.0, 0.2, 0.002][trial % 3];
            let v = Matrix6x1::from_fn(|_, _| scale * rnd());
            let (_, j) = k.jacobian(&q);
            let params = Params::default();
            let a = solve_with(&params, &limits, &q, &qd_prev, &nominal, &j, &v, true).unwrap();
            let b = solve_with(&params, &limits, &q, &qd_prev, &nominal, &j, &v, false).unwrap();
            assert_eq!(a.exact, b.exact, "trial {trial}");
            if !b.exact {
                continue;
            }
            exact += 1;
            active += (a.alpha < 1.0 - 1e-6) as usize;
            full += (a.alpha > 1.0 - 1e-9) as usize;
            // no worse than the interior-point solution, to its accuracy (its bounds and
            // equalities hold to about 1e-8, its alpha is worth 100 per unit)
            let objective = |st: &Step| {
                let d = nalgebra::DVector::from_fn(N_JOINTS, |i, _| {
                    st.qd[i] - params.nominal_gain * (nominal[i] - q[i])
                });
                let qd = nalgebra::DVector::from_column_slice(&st.qd);
                -params.alpha_weight * st.alpha
                    + 0.5 * params.null_weight * (&projector(&j) * d).norm_squared()
                    + 0.5e-6 * qd.norm_squared()
            };
            assert!(
                objective(&a) <= objective(&b) + 1e-6 * (1.0 + objective(&b).abs()),
                "trial {trial}: {} vs {}",
                objective(&a),
                objective(&b)
            );
            assert!(
                (a.alpha - b.alpha).abs() < 1e-6,
                "trial {trial}: {} vs {}",
                a.alpha,
                b.alpha
            );
            for i in 0..N_JOINTS {
                assert!(
                    (a.qd[i] - b.qd[i]).abs() < 1e-3,
                    "trial {trial} joint {i}: {} vs {}",
                    a.qd[i],
                    b.qd[i]
                );
            }
            // the hand moves exactly along the command
            let qd = nalgebra::SVector::<f64, N_JOINTS>::from_column_slice(&a.qd);
            assert!(
                (j * qd - v * a.alpha).norm() < 1e-9 * (1.0 + v.norm()),
                "trial {trial}"
            );
        }
        assert!(
            exact > 100 && active > 50 && full > 20,
            "{exact} exact, {active} with a bound active, {full} followed in full"
        );
    }
}
