//! Throw optimisation: a clamped cubic B-spline in joint space from the load-up posture (at
//! rest) to rest after the follow-through, with the release at the spline parameter `s_r`:
//!
//! - the grasp point at the release height (within 5 mm; x and y free),
//! - the rock's face pitched by the attack angle along the heading (within 0.02 rad): the rock's
//!   axis, which is the grasp frame's x (the finger motion), along `n = (-sin a cos h,
//!   -sin a sin h, cos a)` up to sign,
//! - the grasp point moving at the requested velocity (within 2 %),
//! - joint position, velocity and acceleration limits (when enforced) on the whole spline,
//!   through the convex hull of the control points and of their differences.
//!
//! With the duration `T` fixed, the limits are linear in the control points; the release
//! conditions are not. They are met by sequential convex programming in the manner of TrajOpt:
//! linearise the kinematics around the iterate, solve a QP (clarabel) with an L1 penalty on the
//! linearised violations and a box trust region, accept the step if the true merit improves by
//! at least a tenth of the predicted improvement (then grow the region), else shrink it; raise
//! the penalty while violations remain. An outer bisection finds the shortest feasible `T`.

#![allow(clippy::needless_range_loop)] // joint j and control point k index parallel arrays

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use nalgebra::Vector3;

use crate::bspline::Spline;
use crate::kinematics::Kinematics;

/// What to throw.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Request {
    /// Load-up posture (the throw starts here at rest).
    pub q_load: [f64; 7],
    /// Release height of the grasp point (m).
    pub height: f64,
    /// Release speed (m/s).
    pub speed: f64,
    /// Heading of the throw, from +x towards +y (rad).
    pub heading: f64,
    /// Launch elevation of the velocity above the horizontal (rad).
    pub elevation: f64,
    /// Attack angle: pitch of the rock's face along the heading, leading edge up (rad).
    pub attack: f64,
    /// Enforce the published position, velocity and acceleration limits.
    pub limits: bool,
    /// Spline parameter of the release.
    pub release_s: f64,
    /// Number of control points.
    pub control_points: usize,
    /// Let the optimiser choose the load-up posture (the spline's start, at rest, within the
    /// position limits) instead of starting at `q_load` (then only the initial guess).
    pub free_load: bool,
    /// A half-space the grasp point must stay in along the whole throw (e.g. away from the
    /// table), checked at `KEEP_OUT_SAMPLES` points of the spline.
    pub keep_out: Option<KeepOut>,
    /// Largest tumble rate at release (rad/s): each component of the hand's angular
    /// velocity perpendicular to the rock's axis. The rock keeps the hand's angular velocity
    /// when it leaves the fingers; spin about its axis keeps the attack angle, tumble turns
    /// it in flight (1.5 rad/s turned 20 deg into 27 deg in 0.1 s). `None`: unconstrained.
    pub max_tumble: Option<f64>,
    /// Shortest throw duration the search may return (s; default 0.2). With the limits off
    /// nothing else bounds the accelerations: the shortest throw to 25 m/s lasts about 0.2 s
    /// and flings the rock out of the fingers.
    pub min_duration: f64,
}

/// The half-space `normal . p >= offset` (world frame, m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KeepOut {
    pub normal: Vector3<f64>,
    pub offset: f64,
}

/// Spline points at which a [`KeepOut`] is enforced (evenly spaced, ends included).
pub const KEEP_OUT_SAMPLES: usize = 24;
/// How far the grasp point may stray into the kept-out half-space at those points (m).
pub const KEEP_OUT_TOL: f64 = 1e-3;

/// The load-up posture the planner throws from for now: leaning back, elbow and wrist cocked
/// (not yet "as far back as the arm allows").
pub const LOAD_UP: [f64; 7] = [0.0, -0.6, 0.0, 0.6, 0.0, -0.8, 0.0];

impl Request {
    /// A throw from [`LOAD_UP`] along +x, released horizontally at `height` (m) and `speed`
    /// (m/s) with the attack angle `attack` (rad), limits enforced, release at s = 0.6, ten
    /// control points.
    pub fn new(height: f64, speed: f64, attack: f64) -> Request {
        Request {
            q_load: LOAD_UP,
            height,
            speed,
            heading: 0.0,
            elevation: 0.0,
            attack,
            limits: true,
            release_s: 0.6,
            control_points: 10,
            free_load: false,
            keep_out: None,
            max_tumble: None,
            min_duration: 0.2,
        }
    }

    pub fn velocity(&self) -> Vector3<f64> {
        let (h, e) = (self.heading, self.elevation);
        self.speed * Vector3::new(h.cos() * e.cos(), h.sin() * e.cos(), e.sin())
    }

    pub fn normal(&self) -> Vector3<f64> {
        let (h, a) = (self.heading, self.attack);
        Vector3::new(-a.sin() * h.cos(), -a.sin() * h.sin(), a.cos())
    }
}

/// A tumble limit at release that keeps the attack angle within 2 deg over a 0.1 s flight
/// (rad/s); the planner FMU's default `release.max_tumble`.
pub const DEFAULT_MAX_TUMBLE: f64 = 0.3;

/// Number of release residuals: height, velocity (3), axis (3), tumble (2).
const NR: usize = 9;

/// Release tolerances of the plan.
pub const HEIGHT_TOL: f64 = 5e-3;
pub const SPEED_TOL: f64 = 0.02;
pub const ANGLE_TOL: f64 = 0.02;

/// A solved (or failed) throw at one duration.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Solution {
    pub duration: f64,
    pub control_points: Vec<[f64; 7]>,
    /// Grasp point, its velocity and the rock axis at release.
    pub release_p: Vector3<f64>,
    pub release_v: Vector3<f64>,
    pub release_axis: Vector3<f64>,
    /// Within all tolerances.
    pub ok: bool,
    pub iterations: usize,
}

fn csc(rows: usize, cols: usize, entries: &[(usize, usize, f64)], triu: bool) -> CscMatrix<f64> {
    let mut by_col: Vec<Vec<(usize, f64)>> = vec![Vec::new(); cols];
    for &(r, c, v) in entries {
        if v != 0.0 && (!triu || r <= c) {
            by_col[c].push((r, v));
        }
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for col in &mut by_col {
        col.sort_by_key(|e| e.0);
        // merge duplicates
        let mut merged: Vec<(usize, f64)> = Vec::new();
        for &(r, v) in col.iter() {
            match merged.last_mut() {
                Some(last) if last.0 == r => last.1 += v,
                _ => merged.push((r, v)),
            }
        }
        for (r, v) in merged {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// The state at release.
struct Release {
    /// Grasp point and its velocity.
    p: Vector3<f64>,
    v: Vector3<f64>,
    /// The rock's axis (grasp x).
    axis: Vector3<f64>,
    /// Angular velocity of the hand.
    w: Vector3<f64>,
    /// Joint positions and spline derivative `q'(s_r)` (not divided by T).
    q: [f64; 7],
    dq: [f64; 7],
}

fn release(kin: &Kinematics, spline: &Spline, cp: &[[f64; 7]], s_r: f64, t: f64) -> Release {
    let [q, dq, _] = spline.eval(cp, s_r);
    let (pose, j) = kin.jacobian(&q);
    let qd = nalgebra::SVector::<f64, 7>::from_column_slice(&dq) / t;
    let v6 = j * qd;
    Release {
        p: pose.translation.vector,
        v: Vector3::new(v6[3], v6[4], v6[5]),
        axis: pose.rotation * Vector3::x(),
        w: Vector3::new(v6[0], v6[1], v6[2]),
        q,
        dq,
    }
}

struct Eval {
    path: f64,
    violation: f64,
    residuals: [f64; NR],
    /// `normal . p - offset` at the keep-out samples (negative: inside the kept-out side).
    keep: Vec<f64>,
}

/// Two unit vectors perpendicular to the desired rock axis `nd`: along the heading and across.
fn tumble_axes(req: &Request, nd: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let h = Vector3::new(req.heading.cos(), req.heading.sin(), 0.0);
    let e1 = (h - h.dot(nd) * nd).normalize();
    (e1, nd.cross(&e1))
}

fn keep_out_samples(req: &Request) -> Vec<f64> {
    match req.keep_out {
        Some(_) => (0..KEEP_OUT_SAMPLES)
            .map(|k| k as f64 / (KEEP_OUT_SAMPLES - 1) as f64)
            .collect(),
        None => Vec::new(),
    }
}

/// Path term (sum of squared control-point steps) and the release violations beyond the
/// inner tolerance bands.
fn evaluate(
    kin: &Kinematics,
    spline: &Spline,
    req: &Request,
    sign: f64,
    bands: &[f64; NR],
    cp: &[[f64; 7]],
    t: f64,
) -> Eval {
    let path = cp
        .windows(2)
        .map(|w| (0..7).map(|j| (w[1][j] - w[0][j]).powi(2)).sum::<f64>())
        .sum();
    let Release { p, v, axis, w, .. } = release(kin, spline, cp, req.release_s, t);
    let vd = req.velocity();
    let nd = sign * req.normal();
    let (e1, e2) = tumble_axes(req, &nd);
    let residuals = [
        p.z - req.height,
        v.x - vd.x,
        v.y - vd.y,
        v.z - vd.z,
        axis.x - nd.x,
        axis.y - nd.y,
        axis.z - nd.z,
        w.dot(&e1),
        w.dot(&e2),
    ];
    let keep: Vec<f64> = match req.keep_out {
        Some(ko) => keep_out_samples(req)
            .iter()
            .map(|&s| {
                let q = spline.eval(cp, s)[0];
                ko.normal.dot(&kin.grasp_pose(&q).translation.vector) - ko.offset
            })
            .collect(),
        None => Vec::new(),
    };
    let violation = residuals
        .iter()
        .zip(bands)
        .map(|(r, b)| (r.abs() - b).max(0.0))
        .sum::<f64>()
        + keep.iter().map(|g| (-g).max(0.0)).sum::<f64>();
    Eval {
        path,
        violation,
        residuals,
        keep,
    }
}

/// Solves the throw for a fixed duration `t`, from `init` control points (default: all at
/// `q_load`).
pub fn solve_fixed(
    kin: &Kinematics,
    req: &Request,
    t: f64,
    init: Option<Vec<[f64; 7]>>,
) -> Solution {
    let n = req.control_points;
    let spline = Spline::new(n);
    let limits = kin.arm.arm_limits();
    let mut cp = init.unwrap_or_else(|| vec![req.q_load; n]);
    // which way the rock's axis should point: the sign that is closer now
    let axis0 = release(kin, &spline, &cp, req.release_s, t).axis;
    let sign = if axis0.dot(&req.normal()) >= 0.0 {
        1.0
    } else {
        -1.0
    };
    let speed = req.speed.max(1e-3);
    // inner bands: a quarter of the tolerances, in residual units
    // without a tumble limit its residuals get a band no throw reaches
    let tumble_band = req.max_tumble.map_or(1e9, |m| m / 4.0);
    let bands = [
        HEIGHT_TOL / 4.0,
        SPEED_TOL * speed / 8.0,
        SPEED_TOL * speed / 8.0,
        SPEED_TOL * speed / 8.0,
        ANGLE_TOL / 8.0,
        ANGLE_TOL / 8.0,
        ANGLE_TOL / 8.0,
        tumble_band,
        tumble_band,
    ];
    let (e1, e2) = tumble_axes(req, &(sign * req.normal()));
    let [b0, b1, _] = spline.basis(req.release_s);
    let samples = keep_out_samples(req);
    let sample_basis: Vec<Vec<f64>> = samples
        .iter()
        .map(|&s| spline.basis(s)[0].clone())
        .collect();
    let nk = samples.len();
    // control points, one slack per release residual, one per keep-out sample
    let nx = 7 * n + NR + nk;
    let var = |k: usize, j: usize| 7 * k + j;
    let mut mu = 10.0;
    let mut delta = 0.5;
    let mut iterations = 0;
    let mut current = evaluate(kin, &spline, req, sign, &bands, &cp, t);
    while iterations < 200 && delta > 1e-6 {
        iterations += 1;
        // linearise the release residuals around cp
        let Release {
            axis,
            q: q_r,
            dq: dq_r,
            ..
        } = release(kin, &spline, &cp, req.release_s, t);
        let (_, j) = kin.jacobian(&q_r);
        let dq = nalgebra::SVector::<f64, 7>::from_column_slice(&dq_r);
        // d(J dq)/dq by central differences (angular rows 0-2, linear 3-5)
        let h = 1e-6;
        let mut hw = nalgebra::SMatrix::<f64, 3, 7>::zeros();
        let mut hv = nalgebra::SMatrix::<f64, 3, 7>::zeros();
        for c in 0..7 {
            let mut qp = q_r;
            let mut qm = q_r;
            qp[c] += h;
            qm[c] -= h;
            let vp = kin.jacobian(&qp).1 * dq;
            let vm = kin.jacobian(&qm).1 * dq;
            for r in 0..3 {
                hw[(r, c)] = (vp[r] - vm[r]) / (2.0 * h);
                hv[(r, c)] = (vp[3 + r] - vm[3 + r]) / (2.0 * h);
            }
        }
        // gradient rows of the residuals with respect to q_r and dq_r
        let mut g_q = [[0.0; 7]; NR];
        let mut g_dq = [[0.0; 7]; NR];
        for c in 0..7 {
            g_q[0][c] = j[(5, c)];
            let w = Vector3::new(j[(0, c)], j[(1, c)], j[(2, c)]);
            let dn = w.cross(&axis);
            for r in 0..3 {
                g_q[1 + r][c] = hv[(r, c)] / t;
                g_dq[1 + r][c] = j[(3 + r, c)] / t;
                g_q[4 + r][c] = dn[r];
            }
            for (i, e) in [(7, e1), (8, e2)] {
                g_q[i][c] = (0..3).map(|r| e[r] * hw[(r, c)]).sum::<f64>() / t;
                g_dq[i][c] = (0..3).map(|r| e[r] * j[(r, c)]).sum::<f64>() / t;
            }
        }
        let res = current.residuals;

        // QP: min sum |P_{k+1}-P_k|^2 + mu sum s_i (+ tiny regularisation)
        let mut hess = Vec::new();
        for k in 0..n - 1 {
            for jj in 0..7 {
                let (a, b) = (var(k, jj), var(k + 1, jj));
                hess.push((a, a, 2.0));
                hess.push((b, b, 2.0));
                hess.push((a, b, -2.0));
                hess.push((b, a, -2.0));
            }
        }
        for i in 0..nx {
            hess.push((i, i, 1e-8));
        }
        let mut c = vec![0.0; nx];
        for ci in c.iter_mut().skip(7 * n) {
            *ci = mu;
        }
        // keep-out: g_k + G_k (x - cp) + s_k >= 0, i.e. -G_k x - s_k <= g_k - G_k cp; s_k >= 0
        let mut keep_rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        if let Some(ko) = req.keep_out {
            for (k, &sk) in samples.iter().enumerate() {
                let q = spline.eval(&cp, sk)[0];
                let (_, jk) = kin.jacobian(&q);
                let mut lin = Vec::new();
                let mut rhs = current.keep[k];
                for (i, &w) in sample_basis[k].iter().enumerate() {
                    if w == 0.0 {
                        continue;
                    }
                    for jj in 0..7 {
                        let g = w
                            * (ko.normal.x * jk[(3, jj)]
                                + ko.normal.y * jk[(4, jj)]
                                + ko.normal.z * jk[(5, jj)]);
                        if g != 0.0 {
                            lin.push((var(i, jj), -g));
                            rhs -= g * cp[i][jj];
                        }
                    }
                }
                keep_rows.push((lin, rhs));
            }
        }
        // linear term of the path around 0 is zero; the QP is in absolute variables
        let mut a = Vec::new();
        let mut b = Vec::new();
        let mut row = 0;
        // equalities: P0 = P1 = q_load (or P0 = P1 with a free load-up), P_{n-1} = P_{n-2}
        for jj in 0..7 {
            if req.free_load {
                a.push((row, var(0, jj), 1.0));
                a.push((row, var(1, jj), -1.0));
                b.push(0.0);
                row += 1;
            } else {
                a.push((row, var(0, jj), 1.0));
                b.push(req.q_load[jj]);
                row += 1;
                a.push((row, var(1, jj), 1.0));
                b.push(req.q_load[jj]);
                row += 1;
            }
            a.push((row, var(n - 1, jj), 1.0));
            a.push((row, var(n - 2, jj), -1.0));
            b.push(0.0);
            row += 1;
        }
        let n_eq = row;
        // linearised residuals with slacks: |res + G (x - x0)| <= band + s
        for i in 0..NR {
            let mut lin = Vec::new();
            let mut offset = res[i];
            for k in 0..n {
                for jj in 0..7 {
                    let g = g_q[i][jj] * b0[k] + g_dq[i][jj] * b1[k];
                    if g != 0.0 {
                        lin.push((var(k, jj), g));
                        offset -= g * cp[k][jj];
                    }
                }
            }
            // G x - s <= band - offset ; -G x - s <= band + offset
            for (sgn, rhs) in [(1.0, bands[i] - offset), (-1.0, bands[i] + offset)] {
                for &(col, g) in &lin {
                    a.push((row, col, sgn * g));
                }
                a.push((row, 7 * n + i, -1.0));
                b.push(rhs);
                row += 1;
            }
            a.push((row, 7 * n + i, -1.0));
            b.push(0.0);
            row += 1;
        }
        for (k, (lin, rhs)) in keep_rows.iter().enumerate() {
            for &(col, g) in lin {
                a.push((row, col, g));
            }
            a.push((row, 7 * n + NR + k, -1.0));
            b.push(*rhs);
            row += 1;
            a.push((row, 7 * n + NR + k, -1.0));
            b.push(0.0);
            row += 1;
        }
        // trust region and limits on the control points
        for k in 0..n {
            for jj in 0..7 {
                let mut hi = cp[k][jj] + delta;
                let mut lo = cp[k][jj] - delta;
                if req.limits {
                    hi = hi.min(limits[jj].upper);
                    lo = lo.max(limits[jj].lower);
                }
                a.push((row, var(k, jj), 1.0));
                b.push(hi);
                row += 1;
                a.push((row, var(k, jj), -1.0));
                b.push(-lo);
                row += 1;
            }
        }
        if req.limits {
            for (k, ck) in spline.velocity_rows() {
                for jj in 0..7 {
                    let bound = t * limits[jj].velocity;
                    for sgn in [1.0, -1.0] {
                        a.push((row, var(k + 1, jj), sgn * ck));
                        a.push((row, var(k, jj), -sgn * ck));
                        b.push(bound);
                        row += 1;
                    }
                }
            }
            for w in spline.acceleration_rows() {
                for jj in 0..7 {
                    let bound = t * t * limits[jj].acceleration.unwrap_or(f64::INFINITY);
                    if !bound.is_finite() {
                        continue;
                    }
                    for sgn in [1.0, -1.0] {
                        for &(k, wk) in &w {
                            a.push((row, var(k, jj), sgn * wk));
                        }
                        b.push(bound);
                        row += 1;
                    }
                }
            }
        }
        let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(n_eq), NonnegativeConeT(row - n_eq)];
        let settings = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let Ok(mut solver) = DefaultSolver::new(
            &csc(nx, nx, &hess, true),
            &c,
            &csc(row, nx, &a, false),
            &b,
            &cones,
            settings,
        ) else {
            break;
        };
        solver.solve();
        if !matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            delta *= 0.5;
            continue;
        }
        let x = &solver.solution.x;
        let mut candidate: Vec<[f64; 7]> = (0..n)
            .map(|k| std::array::from_fn(|jj| x[var(k, jj)]))
            .collect();
        // the interior-point solution meets the equalities to its tolerance: make them exact
        if req.free_load {
            candidate[1] = candidate[0];
        } else {
            candidate[0] = req.q_load;
            candidate[1] = req.q_load;
        }
        candidate[n - 1] = candidate[n - 2];
        let predicted_violation: f64 = (0..NR + nk).map(|i| x[7 * n + i]).sum();
        let predicted_path: f64 = candidate
            .windows(2)
            .map(|w| (0..7).map(|jj| (w[1][jj] - w[0][jj]).powi(2)).sum::<f64>())
            .sum();
        let merit = |e: &Eval| e.path + mu * e.violation;
        let old = merit(&current);
        let predicted = predicted_path + mu * predicted_violation;
        let trial = evaluate(kin, &spline, req, sign, &bands, &candidate, t);
        let actual = merit(&trial);
        let improvement = old - actual;
        let expected = old - predicted;
        if expected <= 1e-12 * old.max(1.0) {
            // the model sees no progress: converged at this penalty
            if current.violation > 0.0 && mu < 1e6 {
                mu *= 10.0;
                continue;
            }
            break;
        }
        if improvement >= 0.1 * expected {
            cp = candidate;
            current = trial;
            delta = (delta * 1.5).min(1.0);
        } else {
            delta *= 0.5;
        }
    }
    let Release { p, v, axis, w, .. } = release(kin, &spline, &cp, req.release_s, t);
    let nd = sign * req.normal();
    let ok = (p.z - req.height).abs() <= HEIGHT_TOL
        && (v - req.velocity()).norm() <= SPEED_TOL * speed
        && axis.angle(&nd) <= ANGLE_TOL
        && req
            .max_tumble
            .is_none_or(|m| w.dot(&e1).abs() <= m && w.dot(&e2).abs() <= m)
        && (!req.limits || within_limits(kin, &spline, &cp, t))
        && evaluate(kin, &spline, req, sign, &bands, &cp, t)
            .keep
            .iter()
            .all(|g| *g >= -KEEP_OUT_TOL);
    Solution {
        duration: t,
        control_points: cp,
        release_p: p,
        release_v: v,
        release_axis: axis,
        ok,
        iterations,
    }
}

/// The shortest feasible throw. The problem is not convex, so feasibility is not monotone in
/// the duration: the durations 2, 1.5, 1, 0.7 and 0.5 s (those not below `min_duration`) are
/// tried (each warm-started from the last feasible solution), then the gap below the shortest
/// feasible one, down to `min_duration`, is bisected four times. `Err` with the 2 s attempt when none is feasible.
pub fn plan(kin: &Kinematics, req: &Request) -> Result<Solution, Solution> {
    let mut best: Option<Solution> = None;
    let mut last = None;
    let mut infeasible_below = req.min_duration;
    let mut durations: Vec<f64> = [2.0, 1.5, 1.0, 0.7, 0.5]
        .into_iter()
        .filter(|&t| t >= req.min_duration)
        .collect();
    if durations.is_empty() {
        durations.push(req.min_duration);
    }
    for t in durations {
        let warm = match &best {
            Some(b) => Some(b.control_points.clone()),
            None => seed(kin, req),
        };
        let s = solve_fixed(kin, req, t, warm);
        if s.ok {
            best = Some(s);
        } else {
            if best.is_some() {
                infeasible_below = t;
                break;
            }
            // keep the most relaxed (longest) attempt to report
            last.get_or_insert(s);
        }
    }
    let Some(mut best) = best else {
        return Err(last.expect("at least one attempt"));
    };
    let (mut lo, mut hi) = (infeasible_below, best.duration);
    for _ in 0..4 {
        if hi - lo < 1e-3 {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let s = solve_fixed(kin, req, mid, Some(best.control_points.clone()));
        if s.ok {
            hi = mid;
            best = s;
        } else {
            lo = mid;
        }
    }
    Ok(best)
}

/// The initial guess of the SCP: every control point at the load-up posture, or, with a
/// keep-out half-space, a sweep of joint 1 (a sidearm swing) towards the side the half-space
/// allows: the one whose release point lies deeper inside it. The problem is not convex: from
/// the load-up posture alone the SCP settles on the side it starts closer to, and for low
/// releases that is the table's side.
pub fn seed(kin: &Kinematics, req: &Request) -> Option<Vec<[f64; 7]>> {
    let ko = req.keep_out?;
    let n = req.control_points;
    let limits = kin.arm.arm_limits();
    let candidates: Vec<Vec<[f64; 7]>> = [-1.0, 1.0]
        .iter()
        .map(|sgn| {
            (0..n)
                .map(|k| {
                    let mut q = req.q_load;
                    let f = k as f64 / (n - 1) as f64;
                    q[0] = (q[0] + sgn * std::f64::consts::FRAC_PI_2 * f)
                        .clamp(limits[0].lower + 0.05, limits[0].upper - 0.05);
                    q
                })
                .collect()
        })
        .collect();
    // the sweep whose release point is deeper inside the allowed half-space
    let spline = Spline::new(n);
    let score = |cp: &Vec<[f64; 7]>| {
        let q = spline.eval(cp, req.release_s)[0];
        ko.normal.dot(&kin.grasp_pose(&q).translation.vector) - ko.offset
    };
    let best = candidates
        .into_iter()
        .max_by(|a, b| score(a).total_cmp(&score(b)))?;
    Some(best)
}

/// The largest release speed for which [`solve_fixed`] finds a feasible throw of duration
/// `duration` with the other conditions of `req`: bisection to 1 % between 0 and `upper`, each
/// trial warm-started from the fastest feasible throw so far. Returns that speed and its
/// throw (`None` when not even the slowest trial is feasible). The problem is not convex, so
/// this is the largest speed this solver reaches, a lower bound on the arm's.
pub fn max_feasible(
    kin: &Kinematics,
    req: &Request,
    duration: f64,
    upper: f64,
) -> (f64, Option<Solution>) {
    let (mut lo, mut hi) = (0.0, upper);
    let mut best: Option<Solution> = None;
    while hi - lo > 0.01 * hi.max(0.1) {
        let mid = 0.5 * (lo + hi);
        let trial = Request {
            speed: mid,
            ..req.clone()
        };
        let warm = match &best {
            Some(b) => Some(b.control_points.clone()),
            None => seed(kin, &trial),
        };
        let s = solve_fixed(kin, &trial, duration, warm);
        if s.ok {
            lo = mid;
            best = Some(s);
        } else {
            hi = mid;
        }
    }
    (lo, best)
}

/// [`max_feasible`]'s speed.
pub fn max_feasible_speed(kin: &Kinematics, req: &Request, duration: f64, upper: f64) -> f64 {
    max_feasible(kin, req, duration, upper).0
}

/// Samples the spline every millisecond and checks position, velocity and acceleration
/// against the published limits (independent of the convex-hull constraints used to plan).
pub fn within_limits(kin: &Kinematics, spline: &Spline, cp: &[[f64; 7]], t: f64) -> bool {
    max_limit_ratio(kin, spline, cp, t) <= 1.0 + 1e-6
}

/// Largest |qd| / v_max along the spline sampled at 1 ms (the joint-speed ratio of a plan).
pub fn max_limit_ratio_velocity(kin: &Kinematics, spline: &Spline, cp: &[[f64; 7]], t: f64) -> f64 {
    let limits = kin.arm.arm_limits();
    let samples = (t / 1e-3).ceil().max(1.0) as usize;
    (0..=samples)
        .map(|i| {
            let d1 = spline.eval(cp, i as f64 / samples as f64)[1];
            (0..7)
                .map(|j| (d1[j] / t).abs() / limits[j].velocity)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

/// Largest |tau| / effort along the spline sampled at 1 ms, with the torques of inverse
/// dynamics including gravity, the fingers at `fingers`, and `payload` (the rock) held up to
/// the release parameter `release_s`.
#[allow(clippy::too_many_arguments)]
pub fn max_torque_ratio(
    kin: &Kinematics,
    spline: &Spline,
    cp: &[[f64; 7]],
    t: f64,
    release_s: f64,
    fingers: [f64; 2],
    payload: Option<&crate::dynamics::Payload>,
) -> f64 {
    let limits = kin.arm.arm_limits();
    let samples = (t / 1e-3).ceil().max(1.0) as usize;
    let mut worst = 0.0f64;
    for i in 0..=samples {
        let s = i as f64 / samples as f64;
        let [q, d1, d2] = spline.eval(cp, s);
        let qd = d1.map(|x| x / t);
        let qdd = d2.map(|x| x / (t * t));
        let held = if s <= release_s { payload } else { None };
        let tau = kin.inverse_dynamics(&q, &qd, &qdd, fingers, held, true);
        for j in 0..7 {
            worst = worst.max(tau[j].abs() / limits[j].effort);
        }
    }
    worst
}

/// Largest of |q - mid| / half-range, |qd| / v_max and |qdd| / a_max along the spline sampled
/// at 1 ms.
pub fn max_limit_ratio(kin: &Kinematics, spline: &Spline, cp: &[[f64; 7]], t: f64) -> f64 {
    let limits = kin.arm.arm_limits();
    let samples = (t / 1e-3).ceil().max(1.0) as usize;
    let mut worst = 0.0f64;
    for i in 0..=samples {
        let [q, d1, d2] = spline.eval(cp, i as f64 / samples as f64);
        for j in 0..7 {
            let l = &limits[j];
            let mid = 0.5 * (l.upper + l.lower);
            let half = 0.5 * (l.upper - l.lower);
            worst = worst
                .max((q[j] - mid).abs() / half)
                .max((d1[j] / t).abs() / l.velocity)
                .max((d2[j] / (t * t)).abs() / l.acceleration.unwrap_or(f64::INFINITY));
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::{Arm, Scene, data_dir};

    fn kin() -> Kinematics {
        let scene = Scene::load(data_dir()).unwrap();
        Kinematics::new(Arm::load(&scene, None).unwrap())
    }

    fn request(speed: f64) -> Request {
        Request::new(0.5, speed, 20f64.to_radians())
    }

    #[test]
    fn a_slow_throw_meets_every_release_condition_within_the_limits() {
        let k = kin();
        let req = request(2.0);
        let start = std::time::Instant::now();
        let sol = solve_fixed(&k, &req, 1.5, None);
        let spline = Spline::new(req.control_points);
        println!(
            "2 m/s throw, T = 1.5 s: ok {} after {} iterations ({:.0} ms); release z {:.4} m, v {:?}, \
             axis angle {:.4} rad, max limit ratio {:.3}",
            sol.ok,
            sol.iterations,
            start.elapsed().as_secs_f64() * 1e3,
            sol.release_p.z,
            sol.release_v.as_slice(),
            sol.release_axis
                .angle(&req.normal())
                .min(sol.release_axis.angle(&-req.normal())),
            max_limit_ratio(&k, &spline, &sol.control_points, sol.duration)
        );
        assert!(sol.ok);
        assert!((sol.release_p.z - 0.5).abs() <= HEIGHT_TOL);
        assert!((sol.release_v - req.velocity()).norm() <= SPEED_TOL * 2.0);
        assert!(max_limit_ratio(&k, &spline, &sol.control_points, sol.duration) <= 1.0 + 1e-6);
        assert_eq!(sol.control_points[0], req.q_load);
    }

    #[test]
    fn shortest_duration_and_largest_feasible_speed_with_limits() {
        let k = kin();
        let start = std::time::Instant::now();
        let sol = plan(&k, &request(2.0)).expect("2 m/s is feasible");
        let plan_ms = start.elapsed().as_secs_f64() * 1e3;
        let start = std::time::Instant::now();
        let vmax = max_feasible_speed(&k, &request(2.0), 2.0, 8.0);
        println!(
            "iiwa7, release 0.5 m, attack 20 deg: shortest 2 m/s throw {:.3} s ({plan_ms:.0} ms); \
             largest feasible speed with limits {vmax:.2} m/s ({:.0} ms)",
            sol.duration,
            start.elapsed().as_secs_f64() * 1e3
        );
        assert!(sol.duration < 2.0);
        assert!((2.0..8.0).contains(&vmax), "{vmax}");
        // just above the largest feasible speed the answer is a refusal, not another throw
        let above = solve_fixed(&k, &request(vmax * 1.05), 2.0, None);
        assert!(!above.ok);
    }

    #[test]
    fn without_limits_the_papers_speeds_solve() {
        let k = kin();
        for speed in [15.0, 20.0, 25.0] {
            let req = Request {
                limits: false,
                ..request(speed)
            };
            let sol = solve_fixed(&k, &req, 1.0, None);
            let spline = Spline::new(req.control_points);
            println!(
                "limits off, {speed} m/s: ok {} ({} iterations), joint speeds up to {:.1} x the limits",
                sol.ok,
                sol.iterations,
                max_limit_ratio(&k, &spline, &sol.control_points, sol.duration)
            );
            assert!(sol.ok, "{speed} m/s");
        }
    }
}

#[cfg(test)]
mod grid {
    use super::*;
    use models::{Arm, ArmModel, Scene, data_dir};

    /// Issue 4's solve-rate grid: release heights 0.1..0.8 m x speeds 1, 2, 3 m/s and the
    /// largest feasible speed at that height, limits enforced, both arms; every solution
    /// re-checked by sampling the spline at 1 ms.
    #[test]
    fn solve_rate_on_the_grid_with_limits() {
        let scene = Scene::load(data_dir()).unwrap();
        let mut total = 0;
        let mut solved = 0;
        let mut failures = Vec::new();
        let start = std::time::Instant::now();
        for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
            let kin = Kinematics::new(Arm::load(&scene, Some(model)).unwrap());
            let mut vmax_row = Vec::new();
            for h in 1..=8 {
                let height = h as f64 * 0.1;
                let (vmax, fastest) = max_feasible(
                    &kin,
                    &Request::new(height, 1.0, 20f64.to_radians()),
                    2.0,
                    8.0,
                );
                // the largest feasible speed's throw, re-checked like the others
                total += 1;
                match fastest {
                    Some(sol) => {
                        let spline = Spline::new(sol.control_points.len());
                        let ratio =
                            max_limit_ratio(&kin, &spline, &sol.control_points, sol.duration);
                        assert!(ratio <= 1.0 + 1e-6, "{model:?} h {h} vmax: ratio {ratio}");
                        assert!(((sol.release_v.norm() - vmax) / vmax).abs() <= SPEED_TOL);
                        solved += 1;
                    }
                    None => failures.push(format!("{} h {height:.1} vmax", model.name())),
                }
                vmax_row.push(format!("{height:.1} m: {vmax:.2}"));
                for speed in [1.0, 2.0, 3.0] {
                    let req = Request::new(height, speed, 20f64.to_radians());
                    total += 1;
                    match plan(&kin, &req) {
                        Ok(sol) => {
                            let spline = Spline::new(req.control_points);
                            let ratio =
                                max_limit_ratio(&kin, &spline, &sol.control_points, sol.duration);
                            assert!(
                                ratio <= 1.0 + 1e-6,
                                "{model:?} h {h} v {speed}: limit ratio {ratio}"
                            );
                            solved += 1;
                        }
                        Err(_) => {
                            failures.push(format!("{} h {height:.1} v {speed:.2}", model.name()))
                        }
                    }
                }
            }
            println!(
                "{}: largest feasible speed (m/s) per height: {vmax_row:?}",
                model.name()
            );
        }
        println!(
            "grid: {solved} of {total} solved ({:.0} %) in {:.1} s; unsolved: {failures:?}",
            100.0 * solved as f64 / total as f64,
            start.elapsed().as_secs_f64()
        );
        assert!(solved as f64 >= 0.95 * total as f64);
    }
}

#[cfg(test)]
mod keep_out_tests {
    use super::*;
    use models::{Arm, Scene, data_dir};

    /// A low, fast throw kept on the robot's side of a plane (the table's near edge): the
    /// grasp point stays there along the whole spline (sampled at 1 ms, a few mm between the
    /// constrained points), where unconstrained the optimiser releases beside the table.
    #[test]
    fn a_keep_out_plane_holds_along_the_whole_throw() {
        let scene = Scene::load(data_dir()).unwrap();
        let kin = Kinematics::new(Arm::load(&scene, None).unwrap());
        let free = Request::new(0.15, 4.0, 20f64.to_radians());
        let kept = Request {
            keep_out: Some(KeepOut {
                normal: Vector3::y(),
                offset: -0.25,
            }),
            ..free.clone()
        };
        let lowest_y = |req: &Request, sol: &Solution| {
            let spline = Spline::new(req.control_points);
            (0..=2000)
                .map(|i| {
                    let q = spline.eval(&sol.control_points, i as f64 / 2000.0)[0];
                    kin.grasp_pose(&q).translation.vector.y
                })
                .fold(f64::INFINITY, f64::min)
        };
        let a = plan(&kin, &free).expect("feasible without the plane");
        let b = plan(&kin, &kept).expect("feasible with the plane");
        println!(
            "4 m/s at 0.15 m: lowest grasp y without the plane {:.3} m (release at y {:.3}), with y >= -0.25: {:.3} m (release at y {:.3}, {:.3} s)",
            lowest_y(&free, &a),
            a.release_p.y,
            lowest_y(&kept, &b),
            b.release_p.y,
            b.duration
        );
        assert!(lowest_y(&kept, &b) >= -0.25 - 5e-3);
        assert!(b.ok);
    }
}

#[cfg(test)]
mod tumble_tests {
    use super::*;
    use models::{Arm, Scene, data_dir};

    /// With a tumble limit the hand's angular velocity at release lies along the rock's axis
    /// (spin) up to the limit, checked on the solution by forward differences of the hand's
    /// orientation, independent of the Jacobian the SCP used; unconstrained, the same throw
    /// tumbles faster than the limit.
    #[test]
    fn a_tumble_limit_leaves_only_spin_at_release() {
        let scene = Scene::load(data_dir()).unwrap();
        let kin = Kinematics::new(Arm::load(&scene, None).unwrap());
        let free = Request::new(0.3, 3.0, 20f64.to_radians());
        let limited = Request {
            max_tumble: Some(0.3),
            ..free.clone()
        };
        let tumble = |req: &Request, sol: &Solution| {
            let spline = Spline::new(req.control_points);
            let ds = 1e-6;
            let r0 = kin
                .grasp_pose(&spline.eval(&sol.control_points, req.release_s)[0])
                .rotation;
            let r1 = kin
                .grasp_pose(&spline.eval(&sol.control_points, req.release_s + ds)[0])
                .rotation;
            // angular velocity from the orientation change over ds * T seconds
            let w = (r1 * r0.inverse()).scaled_axis() / (ds * sol.duration);
            let axis = r0 * Vector3::x();
            (w - w.dot(&axis) * axis).norm()
        };
        let a = plan(&kin, &free).expect("feasible without a tumble limit");
        let b = plan(&kin, &limited).expect("feasible with a tumble limit");
        let (ta, tb) = (tumble(&free, &a), tumble(&limited, &b));
        println!(
            "3 m/s at 0.3 m: tumble {ta:.3} rad/s unconstrained, {tb:.3} rad/s limited to 0.3 ({:.3} s)",
            b.duration
        );
        assert!(tb <= 0.3 * std::f64::consts::SQRT_2 + 1e-3, "{tb}");
        assert!(ta > 0.3 * std::f64::consts::SQRT_2, "{ta}");
        assert!((b.release_v - limited.velocity()).norm() <= SPEED_TOL * 3.0);
    }
}
