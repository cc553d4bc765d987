//! Throw optimisation: a clamped cubic B-spline in joint space from the load-up posture (at
//! rest) to rest after the follow-through, with the release at the spline parameter `s_r`:
//!
//! - the grasp point at the release height (within 5 mm; x and y free),
//! - the rock's face pitched by the attack angle along the heading (within 0.02 rad): the rock's
//!   axis, which is the grasp frame's x (the finger motion), along `n = (-sin a cos h,
//!   -sin a sin h, cos a)` up to sign,
//! - the grasp point moving at the requested velocity (within 2 %),
//! - optionally the hand's tumble rate at release and a half-space the grasp point keeps to,
//! - joint position, velocity and acceleration limits (when enforced) on the whole spline,
//!   through the convex hull of the control points and of their differences.
//!
//! The decision variables are the control points `P`, the duration `T` and the release speed
//! `S`; each of `T` and `S` is either fixed or free in a range. Velocity limits are linear in
//! `(P, T)` (`|c_k (P_k+1 - P_k)| <= v_max T`); acceleration limits `|w P| <= a_max T^2` are
//! replaced by their inner linearisation `a_max (2 T0 T - T0^2) <= a_max T^2`, so a point the
//! QP accepts meets the true limit. The release conditions are nonlinear and are met by
//! sequential convex programming in the manner of TrajOpt: linearise them around the iterate
//! with their closed-form derivatives (`Kinematics::velocity_derivative`), solve a QP
//! (clarabel) with an L1 penalty on the linearised violations and a box trust region, accept
//! the step if the true merit falls by at least a fraction of the predicted fall (then grow
//! the region), else retry it once with a second-order correction, else shrink the region;
//! raise the penalty while violations remain ([`ScpSettings`]). The QP carries the curvature
//! of the release conditions (the Lagrangian's Hessian, made convex): without it the SCP only
//! follows their tangents and crawls along the curved boundary of the feasible set.
//!
//! Three goals use the same SCP: [`solve_fixed`] (given `T` and `S`, the shortest path),
//! [`plan`] (the shortest `T` for the requested speed, one SCP with `T` free) and
//! [`max_feasible`] (the largest `S`, one SCP with `S` free). The problem is not convex:
//! [`seeds`] are the starts, and [`plan_from`] says what is tried when a start fails before a
//! request is refused with its largest feasible speed. The QP's sparsity pattern is built once
//! per SCP and each iteration updates its values in place, so clarabel keeps its symbolic
//! factorisation. `docs/planner.md` has the measurements.

#![allow(clippy::needless_range_loop)] // joint j and control point k index parallel arrays

use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use models::N_JOINTS;
use nalgebra::{DMatrix, SVector, Vector3};

use crate::bspline::Spline;
use crate::kinematics::Kinematics;
use crate::sparse::{Pattern, Triplets};

/// What to throw.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Request {
    /// Load-up posture (the throw starts here at rest).
    pub q_load: [f64; N_JOINTS],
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
    /// Largest angle at release between the load on the rock in the rock's plane (gravity
    /// minus its acceleration: mostly the swing's centrifugal pull at speed) and the grasp
    /// frame's -y, the direction into the hand (rad): within the thrower's back stop's
    /// half-angle the load presses the stone into the V instead of pulling it out along the
    /// pads (docs/arm.md). The hand's roll about the rock's axis sets it. `None`: free.
    #[serde(default)]
    pub max_roll: Option<f64>,
    /// The hand's angular velocity about the rock's upward face normal at release (rad/s,
    /// counter-clockwise seen from above): the rock leaves the fingers with the hand's angular
    /// velocity, so this is the spin it leaves with (within [`spin_tolerance`]); `None`: free.
    #[serde(default)]
    pub spin: Option<f64>,
}

/// How close a requested spin must be met (rad/s): 2 % of it or 0.3 rad/s (the default
/// tumble limit), whichever is larger.
pub fn spin_tolerance(spin: f64) -> f64 {
    (0.02 * spin.abs()).max(DEFAULT_MAX_TUMBLE)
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
pub const LOAD_UP: [f64; N_JOINTS] = [0.0, -0.6, 0.0, 0.6, 0.0, -0.8, 0.0];

/// The release a [`Request`] asks for: what the planner FMU's tunable release parameters
/// set (the FMU reads and writes them as one, `fmu::release` and `fmu::write_release`), and
/// what a re-plan at the load-up changes; the rest of a request (the load-up, the limits,
/// the spline, the keep-out) stays. Fields as [`Request`]'s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Release {
    pub height: f64,
    pub speed: f64,
    pub attack: f64,
    pub heading: f64,
    pub elevation: f64,
    pub max_tumble: Option<f64>,
    pub max_roll: Option<f64>,
    pub spin: Option<f64>,
    pub min_duration: f64,
}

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
            max_roll: None,
            spin: None,
        }
    }

    /// This request's release ([`Release`]).
    pub fn release(&self) -> Release {
        Release {
            height: self.height,
            speed: self.speed,
            attack: self.attack,
            heading: self.heading,
            elevation: self.elevation,
            max_tumble: self.max_tumble,
            max_roll: self.max_roll,
            spin: self.spin,
            min_duration: self.min_duration,
        }
    }

    /// Takes the release `r`, keeping this request's load-up, limits, spline and keep-out.
    pub fn take_release(&mut self, r: &Release) {
        self.height = r.height;
        self.speed = r.speed;
        self.attack = r.attack;
        self.heading = r.heading;
        self.elevation = r.elevation;
        self.max_tumble = r.max_tumble;
        self.max_roll = r.max_roll;
        self.spin = r.spin;
        self.min_duration = r.min_duration;
    }

    /// Whether this request asks for the release `r`.
    pub fn same_release(&self, r: &Release) -> bool {
        self.release() == *r
    }

    pub fn velocity(&self) -> Vector3<f64> {
        self.speed * self.direction()
    }

    /// The unit vector of the release velocity (heading and elevation).
    pub fn direction(&self) -> Vector3<f64> {
        let (h, e) = (self.heading, self.elevation);
        Vector3::new(h.cos() * e.cos(), h.sin() * e.cos(), e.sin())
    }

    pub fn normal(&self) -> Vector3<f64> {
        let (h, a) = (self.heading, self.attack);
        Vector3::new(-a.sin() * h.cos(), -a.sin() * h.sin(), a.cos())
    }
}

/// A tumble limit at release that keeps the attack angle within 2 deg over a 0.1 s flight
/// (rad/s); the planner FMU's default `release.max_tumble`.
pub const DEFAULT_MAX_TUMBLE: f64 = 0.3;

/// Number of release residuals: height, velocity (3), axis (3), tumble (2), where the load
/// pushes the rock in the hand (the roll, 1), the spin (1). The last two enter the QP only
/// when requested ([`Scp::active`]).
const NR: usize = 11;
/// Index of the roll and spin residuals.
const ROLL: usize = 9;
const SPIN: usize = 10;

/// Release tolerances of the plan.
pub const HEIGHT_TOL: f64 = 5e-3;
pub const SPEED_TOL: f64 = 0.02;
pub const ANGLE_TOL: f64 = 0.02;

/// A solved (or failed) throw at one duration.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Solution {
    pub duration: f64,
    pub control_points: Vec<[f64; N_JOINTS]>,
    /// Grasp point, its velocity and the rock axis at release.
    pub release_p: Vector3<f64>,
    pub release_v: Vector3<f64>,
    pub release_axis: Vector3<f64>,
    /// The hand's roll about the rock's axis at release away from pointing along the throw
    /// (rad; see [`Request::max_roll`]).
    #[serde(default)]
    pub release_roll: f64,
    /// The hand's angular velocity about the rock's upward face normal at release: the spin
    /// the rock leaves with (rad/s; see [`Request::spin`]).
    #[serde(default)]
    pub release_spin: f64,
    /// Within all tolerances.
    pub ok: bool,
    pub iterations: usize,
}

/// The longest throw the planner considers (s): the upper end of the duration in [`plan`]
/// and in the largest-speed search. At 2.0 s the iiwa7's fastest throw at 0.5 m is held back
/// by it (4.43 m/s at 2.0 s, 4.53 m/s at 2.11 s); beyond 2.5 s nothing more is gained.
pub const LONGEST_THROW: f64 = 2.5;

/// The literals of the sequential convex programme, each with what it does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScpSettings {
    /// L1 penalty weight of the violations at the start (merit = objective + penalty x
    /// violation, violation in m, m/s, rad and rad/s beyond the inner bands).
    pub penalty: f64,
    /// The penalty is multiplied by this when the model sees no more progress while
    /// violations remain.
    pub penalty_growth: f64,
    /// Largest penalty: at it, a remaining violation means no feasible point from this start.
    pub max_penalty: f64,
    /// From a penalty of `stall_penalty` on, a raise of the penalty must cut the violation by
    /// at least this fraction by the next raise; otherwise the SCP stops there, infeasible
    /// (the violation is at a local minimum).
    pub infeasible_progress: f64,
    pub stall_penalty: f64,
    /// Half-width of the box trust region on the control points at the start (rad).
    pub trust_region: f64,
    /// Largest half-width of the trust region (rad).
    pub max_trust_region: f64,
    /// The SCP stops when the trust region shrinks below this (rad).
    pub min_trust_region: f64,
    /// A free duration may change by this fraction of itself per radian of trust region.
    pub duration_region: f64,
    /// A step is accepted when the true merit falls by at least this fraction of the fall the
    /// QP predicted.
    pub accept_ratio: f64,
    /// The trust region grows by this factor after an accepted step whose true fall is at
    /// least `good_ratio` of the predicted one...
    pub grow: f64,
    pub good_ratio: f64,
    /// ... and shrinks by this factor after a rejected one.
    pub shrink: f64,
    /// Cap on the QPs solved by one SCP.
    pub max_iterations: usize,
    /// How many of the [`seeds`] [`max_feasible`] starts from (it keeps the fastest);
    /// [`plan_from`] says which starts [`plan`] tries.
    pub starts: usize,
    /// Converged when the predicted fall of the merit (or, once feasible, of the objective) is
    /// below this fraction of `1 + |merit|`.
    pub tolerance: f64,
    /// Violations (beyond the inner bands, a quarter of the tolerances and less) up to this
    /// sum count as feasible: the penalty stops growing and the SCP stops on the objective.
    pub feasibility: f64,
    /// Weight of the path term (sum of squared control-point steps, rad^2) against the
    /// duration (s) in [`plan`]: it only shapes the throw among those as short;
    /// [`solve_fixed`] minimises the path alone.
    pub path_weight: f64,
    /// The same against the speed (m/s) in [`max_feasible`]. Small: at 0.01 the SCP traded
    /// 0.01 m/s of speed for a shorter path and crept along that trade for 100 iterations.
    pub speed_path_weight: f64,
    /// Give the QP the curvature of the release conditions ([`Scp::curvature`]).
    pub curvature: bool,
    /// Clarabel's duality gap and feasibility tolerance for each QP.
    pub qp_tolerance: f64,
    /// Diagonal regularisation of the QP's Hessian (keeps it positive definite in the
    /// duration, speed and slack columns).
    pub regularisation: f64,
}

impl Default for ScpSettings {
    fn default() -> Self {
        ScpSettings {
            penalty: 10.0,
            penalty_growth: 10.0,
            max_penalty: 1e6,
            infeasible_progress: 0.01,
            stall_penalty: 1e2,
            trust_region: 0.5,
            max_trust_region: 1.0,
            min_trust_region: 1e-5,
            duration_region: 0.5,
            accept_ratio: 0.1,
            grow: 1.5,
            good_ratio: 0.5,
            shrink: 0.5,
            max_iterations: 100,
            starts: 3,
            tolerance: 1e-4,
            feasibility: 1e-5,
            path_weight: 0.01,
            speed_path_weight: 1e-3,
            curvature: true,
            qp_tolerance: 1e-7,
            regularisation: 1e-8,
        }
    }
}

/// What one SCP optimises.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Goal {
    /// Duration and speed given: the shortest path that meets the conditions.
    Fixed { duration: f64 },
    /// The shortest duration in `[req.min_duration, longest]` at the requested speed.
    Shortest { longest: f64 },
    /// The largest speed in `[0, upper]` with a duration in `[req.min_duration, longest]`.
    Fastest { longest: f64, upper: f64 },
}

/// A point of the SCP.
#[derive(Debug, Clone, PartialEq)]
struct Iterate {
    cp: Vec<[f64; N_JOINTS]>,
    /// Duration (s).
    t: f64,
    /// Release speed (m/s).
    s: f64,
}

/// The state at release.
struct ReleaseState {
    /// Grasp point and its velocity.
    p: Vector3<f64>,
    v: Vector3<f64>,
    /// The rock's axis (grasp x).
    axis: Vector3<f64>,
    /// Angular velocity of the hand.
    w: Vector3<f64>,
}

fn release(
    kin: &Kinematics,
    spline: &Spline,
    cp: &[[f64; N_JOINTS]],
    s_r: f64,
    t: f64,
) -> ReleaseState {
    let [q, dq, _] = spline.eval(cp, s_r);
    let (pose, j) = kin.jacobian(&q);
    let v6 = j * SVector::<f64, N_JOINTS>::from_column_slice(&dq) / t;
    ReleaseState {
        p: pose.translation.vector,
        v: Vector3::new(v6[3], v6[4], v6[5]),
        axis: pose.rotation * Vector3::x(),
        w: Vector3::new(v6[0], v6[1], v6[2]),
    }
}

/// Where the throw's load at release pushes the rock in the hand ([`roll_off`]): the load on
/// the held rock per unit mass is gravity minus its acceleration `J q'' + (dJ/dq q') q'`
/// (with `q' = dq / T`, `q'' = ddq / T^2`). Only a roll limit and the reported
/// [`Solution::release_roll`] need it (it costs the kinematics' velocity derivative, which
/// [`release`] does not).
fn release_roll(
    kin: &Kinematics,
    spline: &Spline,
    cp: &[[f64; N_JOINTS]],
    s_r: f64,
    t: f64,
) -> f64 {
    let [q, dq, ddq] = spline.eval(cp, s_r);
    let (pose, j, dv) = kin.velocity_derivative(&q, &dq);
    let dq_v = SVector::<f64, N_JOINTS>::from_column_slice(&dq);
    let a6 = (j * SVector::<f64, N_JOINTS>::from_column_slice(&ddq) + dv * dq_v) / (t * t);
    let load = GRAVITY - Vector3::new(a6[3], a6[4], a6[5]);
    roll_off(
        &(pose.rotation * Vector3::y()),
        &(pose.rotation * Vector3::z()),
        &load,
    )
}

/// Step of the roll's central differences (rad in the control points, s in the duration).
const ROLL_STEP: f64 = 1e-6;

/// Gravity (m/s^2), for the load on the held rock.
const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Where the throw's load at release pushes the rock in the hand: the angle of the load's part
/// in the rock's plane (grasp y-z) from the grasp frame's -y, towards +z (rad; zero when it
/// pushes the rock straight back into the hand, towards the palm and the thrower's back stop).
fn roll_off(y: &Vector3<f64>, z: &Vector3<f64>, load: &Vector3<f64>) -> f64 {
    z.dot(load).atan2(-y.dot(load))
}

fn path_length(cp: &[[f64; N_JOINTS]]) -> f64 {
    cp.windows(2)
        .map(|w| {
            (0..N_JOINTS)
                .map(|j| (w[1][j] - w[0][j]).powi(2))
                .sum::<f64>()
        })
        .sum()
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

/// An iterate's objective, release residuals and violations.
struct Eval {
    objective: f64,
    violation: f64,
    residuals: [f64; NR],
    /// `normal . p - offset` at the keep-out samples (negative: inside the kept-out side).
    keep: Vec<f64>,
}

/// A residual's (or keep-out sample's) linearisation: its value and its gradient as
/// `(column, value)` entries, the same columns at every iterate.
struct Row {
    value: f64,
    grad: Vec<(usize, f64)>,
}

/// One sequential convex programme: the request, the goal, and what stays fixed across its
/// iterations (spline bases at the release and keep-out samples, the QP's layout).
struct Scp<'a> {
    kin: &'a Kinematics,
    req: &'a Request,
    /// The release residuals in the QP, in row order: all but the roll and the spin, which
    /// only a request that limits them adds (so that a throw without them solves exactly as
    /// before they existed).
    active: Vec<usize>,
    settings: ScpSettings,
    spline: Spline,
    n: usize,
    /// Which way the rock's axis points at release (+1 or -1 times `req.normal()`).
    sign: f64,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    /// Control points with a weight in `q(s_r)` or `q'(s_r)`, and those weights.
    release_span: Vec<(usize, f64, f64)>,
    /// Keep-out samples: their parameter and the control points with a weight there.
    samples: Vec<(f64, Vec<(usize, f64)>)>,
    /// Bounds of the duration and the speed (equal: fixed).
    t_range: (f64, f64),
    s_range: (f64, f64),
    /// Objective weights: `w_t T - w_s S + w_path path`.
    w_t: f64,
    w_s: f64,
    w_path: f64,
}

impl<'a> Scp<'a> {
    fn new(
        kin: &'a Kinematics,
        req: &'a Request,
        goal: Goal,
        settings: ScpSettings,
        init: &Iterate,
    ) -> Scp<'a> {
        let n = req.control_points;
        let spline = Spline::new(n);
        // which way the rock's axis should point: the sign that is closer at the start
        let axis0 = release(kin, &spline, &init.cp, req.release_s, init.t).axis;
        let sign = if axis0.dot(&req.normal()) >= 0.0 {
            1.0
        } else {
            -1.0
        };
        let (e1, e2) = tumble_axes(req, &(sign * req.normal()));
        let [b0, b1, _] = spline.basis(req.release_s);
        let release_span = (0..n)
            .filter(|&k| b0[k] != 0.0 || b1[k] != 0.0)
            .map(|k| (k, b0[k], b1[k]))
            .collect();
        let samples = keep_out_samples(req)
            .into_iter()
            .map(|s| {
                let b = spline.basis(s)[0].clone();
                let w = (0..n).filter(|&k| b[k] != 0.0).map(|k| (k, b[k])).collect();
                (s, w)
            })
            .collect();
        let shortest = req.min_duration.max(1e-3);
        let (t_range, s_range, w_t, w_s, w_path) = match goal {
            Goal::Fixed { duration } => {
                ((duration, duration), (req.speed, req.speed), 0.0, 0.0, 1.0)
            }
            Goal::Shortest { longest } => (
                (shortest.min(longest), longest),
                (req.speed, req.speed),
                1.0,
                0.0,
                settings.path_weight,
            ),
            Goal::Fastest { longest, upper } => (
                (shortest.min(longest), longest),
                (0.0, upper),
                0.0,
                1.0,
                settings.speed_path_weight,
            ),
        };
        let active = (0..NR)
            .filter(|&i| match i {
                ROLL => req.max_roll.is_some(),
                SPIN => req.spin.is_some(),
                _ => true,
            })
            .collect();
        Scp {
            kin,
            req,
            active,
            settings,
            spline,
            n,
            sign,
            e1,
            e2,
            release_span,
            samples,
            t_range,
            s_range,
            w_t,
            w_s,
            w_path,
        }
    }

    fn t_free(&self) -> bool {
        self.t_range.0 < self.t_range.1
    }

    fn s_free(&self) -> bool {
        self.s_range.0 < self.s_range.1
    }

    // Columns of the QP: the independent control points, the duration, the speed, one slack
    // per release residual and one per keep-out sample. The spline starts and ends at rest
    // (P0 = P1, P_{n-1} = P_{n-2}) and, unless the load-up is free, at the load-up: those
    // points are not variables but constants or copies, which keeps the QP small.

    /// The first control point with columns of its own (P0 and P1 are the load-up, or with a
    /// free load-up P0 is a copy of P1).
    fn first_free(&self) -> usize {
        if self.req.free_load { 1 } else { 2 }
    }
    /// The number of independent control points (the last, `n - 2`, stands for `n - 1` too).
    fn free_points(&self) -> usize {
        self.n - 1 - self.first_free()
    }
    /// The column of joint `j` of control point `k`, `None` for the load-up's constants.
    fn col_p(&self, k: usize, j: usize) -> Option<usize> {
        let k = if k == self.n - 1 {
            self.n - 2
        } else if self.req.free_load && k == 0 {
            1
        } else {
            k
        };
        let lo = self.first_free();
        (k >= lo).then(|| N_JOINTS * (k - lo) + j)
    }
    /// The control point and joint a control point column stands for.
    fn point_of(&self, col: usize) -> (usize, usize) {
        (col / N_JOINTS + self.first_free(), col % N_JOINTS)
    }
    fn col_t(&self) -> usize {
        N_JOINTS * self.free_points()
    }
    fn col_s(&self) -> usize {
        self.col_t() + 1
    }
    fn col_slack(&self, i: usize) -> usize {
        self.col_t() + 2 + i
    }
    fn columns(&self) -> usize {
        self.col_slack(self.active.len() + self.samples.len())
    }

    /// Inner bands of the release residuals: a quarter (height) or an eighth (per component)
    /// of the tolerances, so that the solution meets them with room; without a tumble limit
    /// its residuals get a band no throw reaches (1000 rad/s: a larger one spoils
    /// the interior-point solver's infeasibility detection, which scales with the data).
    fn bands(&self, speed: f64) -> [f64; NR] {
        let v = SPEED_TOL * speed.max(1e-3) / 8.0;
        let tumble = self.req.max_tumble.map_or(1e3, |m| m / 4.0);
        // an angle in (-pi, pi]: a band of 4 rad leaves it free; a limit gets an inner band
        // (a small one: an eighth of the face's tolerance)
        let roll = self
            .req
            .max_roll
            .map_or(4.0, |m| (m - ANGLE_TOL / 2.0).max(ANGLE_TOL / 8.0));
        [
            HEIGHT_TOL / 4.0,
            v,
            v,
            v,
            ANGLE_TOL / 8.0,
            ANGLE_TOL / 8.0,
            ANGLE_TOL / 8.0,
            tumble,
            tumble,
            roll,
            self.req.spin.map_or(1e3, |w| spin_tolerance(w) / 4.0),
        ]
    }

    fn residuals(&self, it: &Iterate) -> [f64; NR] {
        let ReleaseState { p, v, axis, w } =
            release(self.kin, &self.spline, &it.cp, self.req.release_s, it.t);
        let vd = it.s * self.req.direction();
        let nd = self.sign * self.req.normal();
        // outside the QP (no limit) the roll's band leaves any value free
        let roll = if self.req.max_roll.is_some() {
            self.roll_at(it)
        } else {
            0.0
        };
        [
            p.z - self.req.height,
            v.x - vd.x,
            v.y - vd.y,
            v.z - vd.z,
            axis.x - nd.x,
            axis.y - nd.y,
            axis.z - nd.z,
            w.dot(&self.e1),
            w.dot(&self.e2),
            roll,
            w.dot(&self.req.normal()) - self.req.spin.unwrap_or(0.0),
        ]
    }

    fn keep(&self, cp: &[[f64; N_JOINTS]]) -> Vec<f64> {
        let Some(ko) = self.req.keep_out else {
            return Vec::new();
        };
        self.samples
            .iter()
            .map(|(s, _)| {
                let q = self.spline.eval(cp, *s)[0];
                ko.normal.dot(&self.kin.grasp_pose(&q).translation.vector) - ko.offset
            })
            .collect()
    }

    fn evaluate(&self, it: &Iterate) -> Eval {
        let residuals = self.residuals(it);
        let keep = self.keep(&it.cp);
        let violation = residuals
            .iter()
            .zip(self.bands(it.s))
            .map(|(r, b)| (r.abs() - b).max(0.0))
            .sum::<f64>()
            + keep.iter().map(|g| (-g).max(0.0)).sum::<f64>();
        Eval {
            objective: self.objective(it),
            violation,
            residuals,
            keep,
        }
    }

    /// The objective `w_t T - w_s S + w_path path` (exact in the QP too: linear and quadratic).
    fn objective(&self, it: &Iterate) -> f64 {
        self.w_t * it.t - self.w_s * it.s + self.w_path * path_length(&it.cp)
    }

    /// The release residuals and keep-out values at `it` with their gradients in closed
    /// form: `d p / dq = J_v`, `d axis / dq_c = z_c x axis`, `d (J dq) / dq` from
    /// [`Kinematics::velocity_derivative`], chained through the spline's basis weights
    /// (`q(s_r) = sum b0_k P_k`, `q'(s_r) = sum b1_k P_k`, velocities `q' / T`).
    fn linearise(&self, it: &Iterate, eval: &Eval) -> (Vec<Row>, Vec<Row>) {
        (
            self.release_rows(it, &eval.residuals),
            self.keep_rows(it, &eval.keep),
        )
    }

    /// The release residuals `res` at `it` with their gradients: in the control points of the
    /// release span, then the duration, then the speed.
    fn release_rows(&self, it: &Iterate, res: &[f64; NR]) -> Vec<Row> {
        self.release_rows_with(it, res, true)
    }

    /// Where the load at release pushes the rock in the hand ([`roll_off`]) at `it`.
    fn roll_at(&self, it: &Iterate) -> f64 {
        release_roll(self.kin, &self.spline, &it.cp, self.req.release_s, it.t)
    }

    /// [`Scp::release_rows`]; `roll_gradient` false leaves the roll's row without a gradient
    /// (the curvature's differences of gradients skip it). The roll's gradient is by central
    /// differences: it goes through the acceleration, whose derivative in the joint angles
    /// would need the kinematics' second derivatives, and costs two release evaluations
    /// per column of the release span (about 30), only when the roll is limited.
    fn release_rows_with(&self, it: &Iterate, res: &[f64; NR], roll_gradient: bool) -> Vec<Row> {
        let [q, dq, _] = self.spline.eval(&it.cp, self.req.release_s);
        let (pose, j, dv) = self.kin.velocity_derivative(&q, &dq);
        let axis = pose.rotation * Vector3::x();
        let t = it.t;
        let u = self.req.direction();
        // gradients of each residual with respect to q(s_r) and q'(s_r)
        let mut g_q = [[0.0; N_JOINTS]; NR];
        let mut g_dq = [[0.0; N_JOINTS]; NR];
        for c in 0..N_JOINTS {
            g_q[0][c] = j[(5, c)];
            let z = Vector3::new(j[(0, c)], j[(1, c)], j[(2, c)]);
            let dn = z.cross(&axis);
            for r in 0..3 {
                g_q[1 + r][c] = dv[(3 + r, c)] / t;
                g_dq[1 + r][c] = j[(3 + r, c)] / t;
                g_q[4 + r][c] = dn[r];
            }
            for (i, e) in [(7, self.e1), (8, self.e2), (SPIN, self.req.normal())] {
                g_q[i][c] = (0..3).map(|r| e[r] * dv[(r, c)]).sum::<f64>() / t;
                g_dq[i][c] = (0..3).map(|r| e[r] * j[(r, c)]).sum::<f64>() / t;
            }
        }
        self.active
            .iter()
            .map(|&i| {
                let mut grad = Vec::with_capacity(N_JOINTS * self.release_span.len() + 2);
                for &(k, b0, b1) in &self.release_span {
                    for c in 0..N_JOINTS {
                        if let Some(col) = self.col_p(k, c) {
                            grad.push((col, g_q[i][c] * b0 + g_dq[i][c] * b1));
                        }
                    }
                }
                // velocities scale as 1/T; the velocity residual is v - S u
                let (d_t, d_s) = match i {
                    1..=3 => (-(res[i] + it.s * u[i - 1]) / t, -u[i - 1]),
                    7 | 8 => (-res[i] / t, 0.0),
                    SPIN => (-(res[i] + self.req.spin.unwrap_or(0.0)) / t, 0.0),
                    _ => (0.0, 0.0),
                };
                grad.push((self.col_t(), d_t));
                grad.push((self.col_s(), d_s));
                if i == ROLL {
                    for (col, g) in grad.iter_mut() {
                        *g = if roll_gradient && *col != self.col_s() {
                            let h = ROLL_STEP;
                            (self.roll_at(&it.moved(self, *col, h))
                                - self.roll_at(&it.moved(self, *col, -h)))
                                / (2.0 * h)
                        } else {
                            0.0
                        };
                    }
                }
                Row {
                    value: res[i],
                    grad,
                }
            })
            .collect()
    }

    /// The keep-out values `values` at `it` with their gradients in the control points.
    fn keep_rows(&self, it: &Iterate, values: &[f64]) -> Vec<Row> {
        match self.req.keep_out {
            Some(ko) => self
                .samples
                .iter()
                .zip(values)
                .map(|((s, weights), &g)| {
                    let q = self.spline.eval(&it.cp, *s)[0];
                    let (_, jk) = self.kin.jacobian(&q);
                    let dg: [f64; N_JOINTS] = std::array::from_fn(|c| {
                        ko.normal.x * jk[(3, c)]
                            + ko.normal.y * jk[(4, c)]
                            + ko.normal.z * jk[(5, c)]
                    });
                    let mut grad = Vec::with_capacity(N_JOINTS * weights.len());
                    for &(k, w) in weights {
                        for c in 0..N_JOINTS {
                            let Some(col) = self.col_p(k, c) else {
                                continue;
                            };
                            // the last point is a copy of the one before: one entry for both
                            match grad.iter_mut().find(|e: &&mut (usize, f64)| e.0 == col) {
                                Some(e) => e.1 += w * dg[c],
                                None => grad.push((col, w * dg[c])),
                            }
                        }
                    }
                    Row { value: g, grad }
                })
                .collect(),
            None => Vec::new(),
        }
    }

    /// The columns the release conditions curve in: the control points of the release span
    /// and the duration (the speed enters linearly).
    fn curved_columns(&self) -> Vec<usize> {
        let mut cols: Vec<usize> = self
            .release_span
            .iter()
            .flat_map(|&(k, _, _)| (0..N_JOINTS).filter_map(move |c| self.col_p(k, c)))
            .collect();
        cols.dedup();
        cols.push(self.col_t());
        cols
    }

    /// The Hessian of the Lagrangian's release part, `sum_i lambda_i d2 r_i`, over
    /// [`Scp::curved_columns`], by central differences of the closed-form gradients, made
    /// positive semidefinite (negative eigenvalues set to zero) so that the QP stays convex.
    /// It gives the QP the curvature of the release conditions: without it, each step only
    /// follows their tangents and the SCP crawls along the curved boundary of the feasible
    /// set.
    fn curvature(&self, it: &Iterate, lambda: &[f64; NR]) -> DMatrix<f64> {
        let cols = self.curved_columns();
        let m = cols.len();
        let mut h = DMatrix::zeros(m, m);
        let step = 1e-6;
        let grads = |x: &Iterate| -> Vec<Vec<f64>> {
            self.release_rows_with(x, &self.residuals(x), false)
                .into_iter()
                .map(|r| r.grad[..m].iter().map(|g| g.1).collect())
                .collect()
        };
        for (c, &col) in cols.iter().enumerate() {
            let (plus, minus) = (it.moved(self, col, step), it.moved(self, col, -step));
            let (gp, gm) = (grads(&plus), grads(&minus));
            for (row, &i) in self.active.iter().enumerate() {
                if lambda[i] == 0.0 {
                    continue;
                }
                for r in 0..m {
                    h[(r, c)] += lambda[i] * (gp[row][r] - gm[row][r]) / (2.0 * step);
                }
            }
        }
        let sym = (&h + h.transpose()) * 0.5;
        let eig = sym.symmetric_eigen();
        let clamped = eig.eigenvalues.map(|v| v.max(0.0));
        &eig.eigenvectors * DMatrix::from_diagonal(&clamped) * eig.eigenvectors.transpose()
    }

    /// The QP's objective: the path term's Hessian (constant) and the linear term.
    fn hessian(&self) -> Triplets {
        let mut h = Triplets::default();
        let w = 2.0 * self.w_path;
        for k in 0..self.n - 1 {
            for c in 0..N_JOINTS {
                // (x_b - x_a)^2, either end possibly a constant; nothing between copies
                match (self.col_p(k, c), self.col_p(k + 1, c)) {
                    (Some(a), Some(b)) if a != b => {
                        h.push(a, a, w);
                        h.push(b, b, w);
                        h.push(a.min(b), a.max(b), -w);
                    }
                    (None, Some(b)) => h.push(b, b, w),
                    _ => {}
                }
            }
        }
        for i in 0..self.columns() {
            h.push(i, i, self.settings.regularisation);
        }
        h
    }

    fn linear_cost(&self, mu: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.columns()];
        // the path term's steps from the load-up's constants: (x_b - c)^2 = x_b^2 - 2 c x_b + ..
        for k in 0..self.n - 1 {
            for c in 0..N_JOINTS {
                if let (None, Some(b)) = (self.col_p(k, c), self.col_p(k + 1, c)) {
                    q[b] -= 2.0 * self.w_path * self.req.q_load[c];
                }
            }
        }
        q[self.col_t()] = self.w_t;
        q[self.col_s()] = -self.w_s;
        for v in q.iter_mut().skip(self.col_slack(0)) {
            *v = mu;
        }
        q
    }

    /// The QP's constraints `A x (+ s) = b`, equalities first (zero cone), then `A x <= b`
    /// (nonnegative cone), in the same order at every iteration: returns the rows,
    /// the right-hand side and the number of equalities.
    ///
    /// The trust region is centred on `it`; each row's value was taken at `anchor` (`it`
    /// itself, or a trial point for a second-order correction: the same gradients with the
    /// trial's values, so that the step also cancels the linearisation's error there).
    fn constraints(
        &self,
        it: &Iterate,
        anchor: &Iterate,
        rows: &[Row],
        keep: &[Row],
        delta: f64,
    ) -> (Triplets, Vec<f64>, usize) {
        let mut a = Triplets::default();
        let mut b = Vec::new();
        let mut row = 0;
        let mut push_row = |a: &mut Triplets, b: &mut Vec<f64>, entries: &[(usize, f64)], rhs| {
            for &(c, v) in entries {
                a.push(row, c, v);
            }
            b.push(rhs);
            row += 1;
        };
        // equalities: the duration and the speed when they are fixed
        if !self.t_free() {
            push_row(&mut a, &mut b, &[(self.col_t(), 1.0)], self.t_range.0);
        }
        if !self.s_free() {
            push_row(&mut a, &mut b, &[(self.col_s(), 1.0)], self.s_range.0);
        }
        let n_eq = b.len();
        let x0 = |col: usize| anchor.value(self, col);
        // linearised residuals with slacks: |r + G (x - x0)| <= band + slack
        let bands = self.bands(it.s);
        for (i, r) in rows.iter().enumerate() {
            let offset = r.value - r.grad.iter().map(|&(c, g)| g * x0(c)).sum::<f64>();
            let sl = self.col_slack(i);
            // G x - slack <= band - offset; -G x - slack <= band + offset; -slack <= 0
            let mut plus: Vec<(usize, f64)> = r.grad.clone();
            plus.push((sl, -1.0));
            let band = bands[self.active[i]];
            push_row(&mut a, &mut b, &plus, band - offset);
            let minus: Vec<(usize, f64)> = r
                .grad
                .iter()
                .map(|&(c, g)| (c, -g))
                .chain([(sl, -1.0)])
                .collect();
            push_row(&mut a, &mut b, &minus, band + offset);
            push_row(&mut a, &mut b, &[(sl, -1.0)], 0.0);
        }
        // keep-out: g + G (x - x0) + slack >= 0
        for (k, r) in keep.iter().enumerate() {
            let sl = self.col_slack(self.active.len() + k);
            let lin = r.grad.iter().map(|&(c, g)| g * x0(c)).sum::<f64>();
            let entries: Vec<(usize, f64)> = r
                .grad
                .iter()
                .map(|&(c, g)| (c, -g))
                .chain([(sl, -1.0)])
                .collect();
            push_row(&mut a, &mut b, &entries, r.value - lin);
            push_row(&mut a, &mut b, &[(sl, -1.0)], 0.0);
        }
        // trust region and position limits on the control points
        let limits = self.kin.arm.arm_limits();
        for col in 0..self.col_t() {
            let (k, c) = self.point_of(col);
            let (mut hi, mut lo) = (it.cp[k][c] + delta, it.cp[k][c] - delta);
            if self.req.limits {
                hi = hi.min(limits[c].upper);
                lo = lo.max(limits[c].lower);
            }
            push_row(&mut a, &mut b, &[(col, 1.0)], hi);
            push_row(&mut a, &mut b, &[(col, -1.0)], -lo);
        }
        // a weighted sum of control points as entries and the load-up's constant part
        let combine = |weights: &[(usize, f64)], c: usize| -> (Vec<(usize, f64)>, f64) {
            let mut entries = Vec::with_capacity(weights.len() + 1);
            let mut constant = 0.0;
            for &(k, w) in weights {
                match self.col_p(k, c) {
                    Some(col) => entries.push((col, w)),
                    None => constant += w * self.req.q_load[c],
                }
            }
            (entries, constant)
        };
        if self.t_free() {
            let dt = self.settings.duration_region * delta * it.t;
            let hi = (it.t + dt).min(self.t_range.1);
            let lo = (it.t - dt).max(self.t_range.0);
            push_row(&mut a, &mut b, &[(self.col_t(), 1.0)], hi);
            push_row(&mut a, &mut b, &[(self.col_t(), -1.0)], -lo);
        }
        if self.s_free() {
            // the speed enters the residuals linearly: no trust region, only its range
            push_row(&mut a, &mut b, &[(self.col_s(), 1.0)], self.s_range.1);
            push_row(&mut a, &mut b, &[(self.col_s(), -1.0)], -self.s_range.0);
        }
        if self.req.limits {
            // |c_k (P_{k+1} - P_k)| <= v_max T (none between a point and its copy)
            for (k, ck) in self.spline.velocity_rows() {
                for c in 0..N_JOINTS {
                    if self.col_p(k, c) == self.col_p(k + 1, c) {
                        continue;
                    }
                    let v = limits[c].velocity;
                    for sgn in [1.0, -1.0] {
                        let (mut e, constant) = combine(&[(k + 1, sgn * ck), (k, -sgn * ck)], c);
                        e.push((self.col_t(), -v));
                        push_row(&mut a, &mut b, &e, -constant);
                    }
                }
            }
            // |w P| <= a_max (2 T0 T - T0^2), the tangent of a_max T^2 at T0 from below
            for w in self.spline.acceleration_rows() {
                for c in 0..N_JOINTS {
                    let Some(acc) = limits[c].acceleration.filter(|a| a.is_finite()) else {
                        continue;
                    };
                    for sgn in [1.0, -1.0] {
                        let weights: Vec<(usize, f64)> =
                            w.iter().map(|&(k, wk)| (k, sgn * wk)).collect();
                        let (mut e, constant) = combine(&weights, c);
                        e.push((self.col_t(), -2.0 * acc * it.t));
                        push_row(&mut a, &mut b, &e, -acc * it.t * it.t - constant);
                    }
                }
            }
        }
        (a, b, n_eq)
    }

    /// The iterate of the QP's solution `x`, its equalities made exact (the interior-point
    /// solution meets them to its tolerance) and the duration and speed kept in range.
    fn candidate(&self, x: &[f64]) -> Iterate {
        let cp: Vec<[f64; N_JOINTS]> = (0..self.n)
            .map(|k| {
                std::array::from_fn(|c| match self.col_p(k, c) {
                    Some(col) => x[col],
                    None => self.req.q_load[c],
                })
            })
            .collect();
        Iterate {
            cp,
            t: x[self.col_t()].clamp(self.t_range.0, self.t_range.1),
            s: x[self.col_s()].clamp(self.s_range.0, self.s_range.1),
        }
    }

    /// Runs the SCP from `init`: the last accepted iterate and the number of QPs solved.
    fn run(&self, init: Iterate) -> (Iterate, usize) {
        let st = self.settings;
        let mut it = Iterate {
            t: init.t.clamp(self.t_range.0, self.t_range.1),
            s: init.s.clamp(self.s_range.0, self.s_range.1),
            ..init
        };
        let mut current = self.evaluate(&it);
        let mut mu = st.penalty;
        let mut delta = st.trust_region;
        let mut qp = Qp::new(self);
        let m = self.curved_columns().len();
        let mut lambda = [0.0; NR];
        let mut curv = DMatrix::zeros(m, m);
        // the iterate's linearisation, and whether the curvature is out of date (a new
        // iterate or new multipliers); a rejected step or a raised penalty keeps both
        let mut lin = self.linearise(&it, &current);
        let mut curv_stale = true;
        let mut violation_at_raise = None;
        while qp.solves < st.max_iterations && delta >= st.min_trust_region {
            let (rows, keep) = &lin;
            if st.curvature && curv_stale {
                curv = self.curvature(&it, &lambda);
                curv_stale = false;
            }
            let Some(step) = qp.solve(self, &it, &it, rows, keep, &curv, delta, mu) else {
                delta *= st.shrink;
                continue;
            };
            let merit = |e: &Eval| e.objective + mu * e.violation;
            let old = merit(&current);
            let expected = old - step.predicted;
            let feasible = current.violation <= st.feasibility;
            if expected <= st.tolerance * (1.0 + old.abs())
                || (feasible
                    && step.objective_gain(self, &it)
                        <= st.tolerance * (1.0 + current.objective.abs()))
            {
                // the model sees no progress: converged at this penalty; while violations
                // remain, raise it, unless the last raise did not reduce them (a local minimum
                // of the violation: no feasible point near this one)
                let stalled = mu >= st.stall_penalty
                    && violation_at_raise.is_some_and(|v: f64| {
                        current.violation > (1.0 - st.infeasible_progress) * v
                    });
                if !feasible && mu < st.max_penalty && !stalled {
                    violation_at_raise = Some(current.violation);
                    mu *= st.penalty_growth;
                    continue;
                }
                break;
            }
            let mut trial = self.evaluate(&step.x);
            let mut candidate = step.x;
            let mut improvement = old - merit(&trial);
            if improvement < st.accept_ratio * expected
                && trial.violation > 0.0
                && qp.solves < st.max_iterations
            {
                // second-order correction: the same step's gradients, the trial's values
                let shifted = |rows: &[Row], values: &[f64]| -> Vec<Row> {
                    rows.iter()
                        .zip(values)
                        .map(|(r, &v)| Row {
                            value: v,
                            grad: r.grad.clone(),
                        })
                        .collect()
                };
                let soc_rows = shifted(rows, &trial.residuals);
                let soc_keep = shifted(keep, &trial.keep);
                if let Some(soc) = qp.solve(
                    self, &it, &candidate, &soc_rows, &soc_keep, &curv, delta, mu,
                ) {
                    let soc_trial = self.evaluate(&soc.x);
                    let soc_improvement = old - merit(&soc_trial);
                    if soc_improvement > improvement {
                        improvement = soc_improvement;
                        trial = soc_trial;
                        candidate = soc.x;
                    }
                }
            }
            if lambda != step.lambda {
                lambda = step.lambda;
                curv_stale = true;
            }
            if improvement >= st.accept_ratio * expected {
                it = candidate;
                current = trial;
                lin = self.linearise(&it, &current);
                curv_stale = true;
                if improvement >= st.good_ratio * expected {
                    delta = (delta * st.grow).min(st.max_trust_region);
                }
            } else {
                delta *= st.shrink;
            }
        }
        (it, qp.solves)
    }

    /// The iterate as a [`Solution`], checked against the full tolerances, the limits sampled
    /// at 1 ms and the keep-out.
    fn solution(&self, it: &Iterate, iterations: usize) -> Solution {
        let ReleaseState { p, v, axis, w } =
            release(self.kin, &self.spline, &it.cp, self.req.release_s, it.t);
        let roll = self.roll_at(it);
        let nd = self.sign * self.req.normal();
        let vd = it.s * self.req.direction();
        let ok = (p.z - self.req.height).abs() <= HEIGHT_TOL
            && (v - vd).norm() <= SPEED_TOL * it.s.max(1e-3)
            && axis.angle(&nd) <= ANGLE_TOL
            && self
                .req
                .max_tumble
                .is_none_or(|m| w.dot(&self.e1).abs() <= m && w.dot(&self.e2).abs() <= m)
            && self
                .req
                .max_roll
                .is_none_or(|m| roll.abs() <= m.max(ANGLE_TOL))
            && self
                .req
                .spin
                .is_none_or(|s| (w.dot(&self.req.normal()) - s).abs() <= spin_tolerance(s))
            && (!self.req.limits || within_limits(self.kin, &self.spline, &it.cp, it.t))
            && self.keep(&it.cp).iter().all(|g| *g >= -KEEP_OUT_TOL);
        Solution {
            duration: it.t,
            control_points: it.cp.clone(),
            release_p: p,
            release_v: v,
            release_axis: axis,
            release_roll: roll,
            release_spin: w.dot(&self.req.normal()),
            ok,
            iterations,
        }
    }
}

/// The QP of one SCP: its constraint pattern built at the first solve, then updated in
/// place (clarabel keeps the symbolic factorisation of the KKT system).
struct Qp {
    /// The Hessian's coordinates: the path term and the regularisation (values fixed), then
    /// the upper triangle of the curvature block over `curved` (values per iteration).
    hessian: Triplets,
    hessian_pattern: Pattern,
    curved: Vec<usize>,
    solver: Option<(Pattern, DefaultSolver<f64>)>,
    /// QPs solved so far.
    solves: usize,
}

/// A QP's solution as an iterate, the merit the QP predicts for it, and the multipliers of
/// the release conditions.
struct Step {
    x: Iterate,
    predicted: f64,
    lambda: [f64; NR],
}

impl Step {
    /// The fall of the objective alone (without the penalty) that the step predicts.
    fn objective_gain(&self, scp: &Scp, from: &Iterate) -> f64 {
        scp.objective(from) - scp.objective(&self.x)
    }
}

impl Qp {
    fn new(scp: &Scp) -> Qp {
        let mut hessian = scp.hessian();
        let curved = scp.curved_columns();
        for (a, &ca) in curved.iter().enumerate() {
            for &cb in &curved[a..] {
                hessian.push(ca.min(cb), ca.max(cb), 0.0);
            }
        }
        let hessian_pattern = Pattern::new(scp.columns(), scp.columns(), &hessian.coords, true);
        Qp {
            hessian,
            hessian_pattern,
            curved,
            solver: None,
            solves: 0,
        }
    }

    /// Solves the QP around `it` (rows anchored at `anchor`) with the curvature `curv` over
    /// the curved columns; `None` when clarabel does not report a solution.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        scp: &Scp,
        it: &Iterate,
        anchor: &Iterate,
        rows: &[Row],
        keep: &[Row],
        curv: &DMatrix<f64>,
        delta: f64,
        mu: f64,
    ) -> Option<Step> {
        self.solves += 1;
        let (a, b, n_eq) = scp.constraints(it, anchor, rows, keep, delta);
        // objective: the base terms plus 1/2 (x - x0)' H (x - x0) over the curved columns
        let mut q = scp.linear_cost(mu);
        let x0: Vec<f64> = self.curved.iter().map(|&c| it.value(scp, c)).collect();
        let hx0 = curv * nalgebra::DVector::from_column_slice(&x0);
        for (r, &c) in self.curved.iter().enumerate() {
            q[c] -= hx0[r];
        }
        let m = self.curved.len();
        let base = self.hessian.values.len() - m * (m + 1) / 2;
        let mut hv = self.hessian.values.clone();
        let mut k = base;
        for a in 0..m {
            for bb in a..m {
                hv[k] = curv[(a, bb)];
                k += 1;
            }
        }
        let p_values = self.hessian_pattern.values(&hv);
        let reused = match &mut self.solver {
            Some((pattern, solver)) if pattern.coords_match(&a.coords) => {
                solver.update_P(&p_values).is_ok()
                    && solver.update_A(&pattern.values(&a.values)).is_ok()
                    && solver.update_b(&b).is_ok()
                    && solver.update_q(&q).is_ok()
            }
            _ => false,
        };
        if !reused {
            let pattern = Pattern::new(b.len(), scp.columns(), &a.coords, false);
            let cones: Vec<SupportedConeT<f64>> =
                vec![ZeroConeT(n_eq), NonnegativeConeT(b.len() - n_eq)];
            let settings = DefaultSettings {
                verbose: false,
                // in-place updates need the problem as given
                presolve_enable: false,
                // an SCP step needs neither clarabel's default 1e-8 gap nor its 1e-13
                // refinement: measured, these cut the time per QP by about 30 % (2.6 to
                // 1.9 ms) with the same solutions (the equalities are made exact afterwards,
                // the limits are re-checked at 1 ms)
                tol_gap_abs: scp.settings.qp_tolerance,
                tol_gap_rel: scp.settings.qp_tolerance,
                tol_feas: scp.settings.qp_tolerance,
                iterative_refinement_reltol: 1e-8,
                iterative_refinement_abstol: 1e-9,
                iterative_refinement_max_iter: 3,
                ..DefaultSettings::default()
            };
            let solver = DefaultSolver::new(
                &self.hessian_pattern.matrix(&hv),
                &q,
                &pattern.matrix(&a.values),
                &b,
                &cones,
                settings,
            )
            .ok()?;
            self.solver = Some((pattern, solver));
        }
        let (_, solver) = self.solver.as_mut()?;
        solver.solve();
        if !matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            return None;
        }
        let x = &solver.solution.x;
        let z = &solver.solution.z;
        // residual i's rows: +r <= band + slack, -r <= band + slack, slack >= 0
        let mut lambda = [0.0; NR];
        for (row, &i) in scp.active.iter().enumerate() {
            lambda[i] = z[n_eq + 3 * row] - z[n_eq + 3 * row + 1];
        }
        let candidate = scp.candidate(x);
        let slack: f64 = x[scp.col_slack(0)..].iter().map(|s| s.max(0.0)).sum();
        let d: Vec<f64> = self
            .curved
            .iter()
            .zip(&x0)
            .map(|(&c, x0)| candidate.value(scp, c) - x0)
            .collect();
        let d = nalgebra::DVector::from_column_slice(&d);
        let predicted = scp.objective(&candidate) + 0.5 * d.dot(&(curv * &d)) + mu * slack;
        Some(Step {
            x: candidate,
            predicted,
            lambda,
        })
    }
}

impl Iterate {
    /// The value of the QP column `col` (control point, duration or speed).
    fn value(&self, scp: &Scp, col: usize) -> f64 {
        if col == scp.col_t() {
            self.t
        } else if col == scp.col_s() {
            self.s
        } else {
            let (k, c) = scp.point_of(col);
            self.cp[k][c]
        }
    }

    /// The iterate with column `col` moved by `h` (a control point with its copies).
    fn moved(&self, scp: &Scp, col: usize, h: f64) -> Iterate {
        let mut x = self.clone();
        if col == scp.col_t() {
            x.t += h;
        } else if col == scp.col_s() {
            x.s += h;
        } else {
            for k in 0..scp.n {
                for c in 0..N_JOINTS {
                    if scp.col_p(k, c) == Some(col) {
                        x.cp[k][c] += h;
                    }
                }
            }
        }
        x
    }
}

/// Where an SCP starts: control points and a duration.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub control_points: Vec<[f64; N_JOINTS]>,
    pub duration: f64,
}

impl From<&Solution> for Start {
    fn from(s: &Solution) -> Start {
        Start {
            control_points: s.control_points.clone(),
            duration: s.duration,
        }
    }
}

/// One SCP for `goal` from `start` (its control points, or the first of the [`seeds`] when
/// they do not fit the request): the final iterate's speed and its [`Solution`]. The speed
/// starts at the request's, or for the largest-speed goal at the speed the start has.
fn solve_goal(kin: &Kinematics, req: &Request, goal: Goal, start: &Start) -> (f64, Solution) {
    let cp = if start.control_points.len() == req.control_points {
        start.control_points.clone()
    } else {
        seeds(kin, req).swap_remove(0)
    };
    let t = start.duration;
    let s = match goal {
        Goal::Fastest { .. } => {
            release(kin, &Spline::new(req.control_points), &cp, req.release_s, t)
                .v
                .norm()
        }
        _ => req.speed,
    };
    let it = Iterate { cp, t, s };
    let scp = Scp::new(kin, req, goal, ScpSettings::default(), &it);
    let (it, iterations) = scp.run(it);
    (it.s, scp.solution(&it, iterations))
}

/// The request without its tumble limit: a wider feasible set to continue from.
fn without_tumble_limit(req: &Request) -> Request {
    Request {
        max_tumble: None,
        ..req.clone()
    }
}

/// Solves the throw for a fixed duration `t` and the requested speed, from `init` control
/// points (default: the [`seeds`]): the shortest path that meets the release conditions.
pub fn solve_fixed(
    kin: &Kinematics,
    req: &Request,
    t: f64,
    init: Option<Vec<[f64; N_JOINTS]>>,
) -> Solution {
    let start = Start {
        control_points: init.unwrap_or_default(),
        duration: t,
    };
    solve_goal(kin, req, Goal::Fixed { duration: t }, &start).1
}

/// Why [`plan`] found no throw: the closest attempt and the largest speed the search found for
/// the same release (with its throw, when one was found).
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub closest: Solution,
    pub max_speed: f64,
    pub fastest: Option<Solution>,
}

/// The shortest feasible throw of at most [`LONGEST_THROW`] and at least `req.min_duration`:
/// one SCP with the duration free (minimised), from the [`seeds`]. When there is none, the
/// largest feasible speed with the closest attempt ([`plan_from`]).
pub fn plan(kin: &Kinematics, req: &Request) -> Result<Solution, Box<Refusal>> {
    plan_from(kin, req, None)
}

/// [`plan`] from a previous solution (e.g. of a neighbouring request). The problem is not
/// convex and a start can lead to a local minimum of the violation, so a failed start is
/// not yet a refusal:
///
/// 1. the shortest throw from `warm`, when given, else from the first of the [`seeds`]; with a
///    tumble limit, when that fails, also from the throw without the limit (the limit
///    narrows the feasible set: from rest a 3 m/s throw at 0.3 m stalls 5 % short of its
///    speed, and solves in 12 ms from the unlimited throw);
/// 2. when no start succeeded, the largest feasible speed up to the request from the closest
///    attempt ([`fastest_from`]): if it reaches the request, its throw meets every condition
///    at the requested speed, and the shortest throw from it is the answer (or that throw
///    itself);
/// 3. without a keep-out and a `warm` start, the second seed (from rest the SCP finds the
///    shorter throws, 0.95 s against 1.30 s for 2 m/s at 0.5 m, but fails on 5 % of the
///    grid; the sweep's start saves most of those);
///
/// otherwise the request is beyond what this solver reaches, and the refusal carries the
/// largest speed of step 2.
pub fn plan_from(
    kin: &Kinematics,
    req: &Request,
    warm: Option<&Solution>,
) -> Result<Solution, Box<Refusal>> {
    let goal = Goal::Shortest {
        longest: LONGEST_THROW,
    };
    let attempt = |req: &Request, start: &Start| {
        let start = Start {
            duration: start.duration.min(LONGEST_THROW),
            ..start.clone()
        };
        solve_goal(kin, req, goal, &start).1
    };
    let seeds = seeds(kin, req);
    let from_seed = |k: usize| Start {
        control_points: seeds[k].clone(),
        duration: LONGEST_THROW,
    };
    let init = warm.map_or_else(|| from_seed(0), Start::from);
    let mut closest = attempt(req, &init);
    if closest.ok {
        return Ok(closest);
    }
    if req.max_tumble.is_some() {
        let free = attempt(&without_tumble_limit(req), &init);
        if free.ok {
            let s = attempt(req, &Start::from(&free));
            if s.ok {
                return Ok(s);
            }
            closest = s;
        }
    }
    let (max_speed, fastest) =
        fastest_from(kin, req, LONGEST_THROW, req.speed, &[Start::from(&closest)]);
    if let Some(f) = &fastest
        && max_speed >= req.speed * (1.0 - 1e-9)
    {
        let s = attempt(req, &Start::from(f));
        return Ok(if s.ok { s } else { f.clone() });
    }
    if warm.is_none() && req.keep_out.is_none() {
        // no side is kept out: from rest the SCP can settle on a side where the throw
        // stalls; the sidearm sweep is the second start
        let s = attempt(req, &from_seed(1));
        if s.ok {
            return Ok(s);
        }
    }
    Err(Box::new(Refusal {
        closest,
        max_speed,
        fastest,
    }))
}

/// The largest release speed (up to `upper`) of a throw with the other conditions of `req`
/// and a duration of at most `duration`: one SCP with the speed free (maximised), from `warm`
/// (e.g. the throw found for a slower request) or the [`seeds`]. Returns that speed and its
/// throw (`None` when no feasible throw was found). The problem is not convex, so this is
/// the largest speed this solver reaches, a lower bound on the arm's.
pub fn max_feasible_from(
    kin: &Kinematics,
    req: &Request,
    duration: f64,
    upper: f64,
    warm: Option<&Solution>,
) -> (f64, Option<Solution>) {
    let mut starts: Vec<Start> = warm.into_iter().map(Start::from).collect();
    starts.extend(
        seeds(kin, req)
            .into_iter()
            .take(ScpSettings::default().starts)
            .map(|cp| Start {
                control_points: cp,
                duration,
            }),
    );
    fastest_from(kin, req, duration, upper, &starts)
}

/// The largest speed of [`max_feasible_from`] from each of `starts` (e.g. only the throw just
/// planned: one SCP, or two with a tumble limit), the fastest of them (stopping once one
/// reaches `upper`).
pub fn fastest_from(
    kin: &Kinematics,
    req: &Request,
    duration: f64,
    upper: f64,
    starts: &[Start],
) -> (f64, Option<Solution>) {
    let goal = Goal::Fastest {
        longest: duration,
        upper,
    };
    let attempt = |req: &Request, start: &Start| {
        let start = Start {
            duration: start.duration.min(duration),
            ..start.clone()
        };
        let (speed, sol) = solve_goal(kin, req, goal, &start);
        if sol.ok {
            (speed, Some(sol))
        } else {
            (0.0, None)
        }
    };
    // from one start: directly, and with a tumble limit also from the fastest throw without
    // it (see [`plan_from`])
    let from = |start: &Start| {
        let direct = attempt(req, start);
        if req.max_tumble.is_none() {
            return direct;
        }
        let continued = match attempt(&without_tumble_limit(req), start) {
            (_, Some(free)) => attempt(req, &Start::from(&free)),
            _ => (0.0, None),
        };
        if continued.0 > direct.0 {
            continued
        } else {
            direct
        }
    };
    let mut best = (0.0, None);
    for start in starts {
        let r = from(start);
        if r.0 > best.0 {
            best = r;
        }
        if best.0 >= upper * (1.0 - 1e-9) {
            break;
        }
    }
    best
}

/// [`max_feasible_from`] from the [`seeds`].
pub fn max_feasible(
    kin: &Kinematics,
    req: &Request,
    duration: f64,
    upper: f64,
) -> (f64, Option<Solution>) {
    max_feasible_from(kin, req, duration, upper, None)
}

/// [`max_feasible`]'s speed.
pub fn max_feasible_speed(kin: &Kinematics, req: &Request, duration: f64, upper: f64) -> f64 {
    max_feasible(kin, req, duration, upper).0
}

/// The initial guesses of the SCP, best first. The problem is not convex: from the load-up
/// posture alone the SCP settles on the side it starts closer to, and for low releases that
/// can be the table's side, or a side where the throw stalls short of its speed. The guesses
/// are sweeps of joint 1 (a sidearm swing) by a quarter turn either way, and every control
/// point at the load-up posture. With a keep-out half-space the sweep whose release point lies
/// deeper inside it comes first and the posture at rest last; without one the posture at rest
/// comes first.
pub fn seeds(kin: &Kinematics, req: &Request) -> Vec<Vec<[f64; N_JOINTS]>> {
    let n = req.control_points;
    let limits = kin.arm.arm_limits();
    let rest = vec![req.q_load; n];
    let sweep = |sgn: f64| -> Vec<[f64; N_JOINTS]> {
        (0..n)
            .map(|k| {
                let mut q = req.q_load;
                let f = k as f64 / (n - 1) as f64;
                q[0] = (q[0] + sgn * std::f64::consts::FRAC_PI_2 * f)
                    .clamp(limits[0].lower + 0.05, limits[0].upper - 0.05);
                q
            })
            .collect()
    };
    let (minus, plus) = (sweep(-1.0), sweep(1.0));
    match req.keep_out {
        Some(ko) => {
            let spline = Spline::new(n);
            let score = |cp: &Vec<[f64; N_JOINTS]>| {
                let q = spline.eval(cp, req.release_s)[0];
                ko.normal.dot(&kin.grasp_pose(&q).translation.vector) - ko.offset
            };
            if score(&minus) >= score(&plus) {
                vec![minus, plus, rest]
            } else {
                vec![plus, minus, rest]
            }
        }
        None => vec![rest, minus, plus],
    }
}

/// Samples the spline every millisecond and checks position, velocity and acceleration
/// against the published limits (independent of the convex-hull constraints used to plan).
pub fn within_limits(kin: &Kinematics, spline: &Spline, cp: &[[f64; N_JOINTS]], t: f64) -> bool {
    max_limit_ratio(kin, spline, cp, t) <= 1.0 + 1e-6
}

/// Largest |qd| / v_max along the spline sampled at 1 ms (the joint-speed ratio of a plan).
pub fn max_limit_ratio_velocity(
    kin: &Kinematics,
    spline: &Spline,
    cp: &[[f64; N_JOINTS]],
    t: f64,
) -> f64 {
    let limits = kin.arm.arm_limits();
    let samples = (t / 1e-3).ceil().max(1.0) as usize;
    (0..=samples)
        .map(|i| {
            let d1 = spline.eval(cp, i as f64 / samples as f64)[1];
            (0..N_JOINTS)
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
    cp: &[[f64; N_JOINTS]],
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
        for j in 0..N_JOINTS {
            worst = worst.max(tau[j].abs() / limits[j].effort);
        }
    }
    worst
}

/// Largest of |q - mid| / half-range, |qd| / v_max and |qdd| / a_max along the spline sampled
/// at 1 ms.
pub fn max_limit_ratio(kin: &Kinematics, spline: &Spline, cp: &[[f64; N_JOINTS]], t: f64) -> f64 {
    let limits = kin.arm.arm_limits();
    let samples = (t / 1e-3).ceil().max(1.0) as usize;
    let mut worst = 0.0f64;
    for i in 0..=samples {
        let [q, d1, d2] = spline.eval(cp, i as f64 / samples as f64);
        for j in 0..N_JOINTS {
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
    fn a_release_is_the_tunable_part_of_a_request() {
        let held = Request {
            q_load: [0.1; N_JOINTS],
            limits: false,
            ..request(3.0)
        };
        let mut asked = Request {
            spin: Some(6.0),
            max_roll: Some(0.4),
            ..request(4.0)
        };
        assert!(!held.same_release(&asked.release()));
        // what is not the release (the load-up, the limits) does not count
        asked.q_load = LOAD_UP;
        let mut taken = held.clone();
        taken.take_release(&asked.release());
        assert!(taken.same_release(&asked.release()));
        assert_eq!((taken.q_load, taken.limits), (held.q_load, held.limits));
        assert_eq!(
            (taken.speed, taken.spin, taken.max_roll),
            (4.0, Some(6.0), Some(0.4))
        );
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
mod derivative_tests {
    use super::*;
    use models::{Arm, Scene, data_dir};

    /// Every linearised condition (height, velocity, axis, tumble, keep-out) against central
    /// differences of the true conditions, in the control points, the duration and the speed.
    #[test]
    fn linearisation_matches_central_differences() {
        let scene = Scene::load(data_dir()).unwrap();
        let kin = Kinematics::new(Arm::load(&scene, None).unwrap())
            .with_tool(&Vector3::new(0.0, 0.01, 0.02));
        let req = Request {
            keep_out: Some(KeepOut {
                normal: Vector3::new(0.3, 1.0, 0.0).normalize(),
                offset: -0.25,
            }),
            max_tumble: Some(0.3),
            max_roll: Some(0.4),
            spin: Some(2.0),
            heading: 0.3,
            ..Request::new(0.4, 3.0, 20f64.to_radians())
        };
        let n = req.control_points;
        // a curved throw: every joint moving, not at rest at the release
        let cp: Vec<[f64; N_JOINTS]> = (0..n)
            .map(|k| {
                let f = k as f64 / (n - 1) as f64;
                std::array::from_fn(|j| LOAD_UP[j] + 0.8 * (f * (1.0 + j as f64 * 0.3)).sin())
            })
            .collect();
        let it = Iterate { cp, t: 0.9, s: 3.0 };
        let scp = Scp::new(
            &kin,
            &req,
            Goal::Fixed { duration: 0.9 },
            ScpSettings::default(),
            &it,
        );
        let eval = scp.evaluate(&it);
        let (rows, keep) = scp.linearise(&it, &eval);
        let values = |x: &Iterate| {
            let mut v = scp.residuals(x).to_vec();
            v.extend(scp.keep(&x.cp));
            v
        };
        let perturb = |col: usize, h: f64| it.moved(&scp, col, h);
        let h = 1e-6;
        let mut checked = 0;
        for (i, row) in rows.iter().chain(&keep).enumerate() {
            for &(col, g) in &row.grad {
                let fd = (values(&perturb(col, h))[i] - values(&perturb(col, -h))[i]) / (2.0 * h);
                assert!(
                    (fd - g).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "condition {i}, column {col}: closed form {g}, central differences {fd}"
                );
                checked += 1;
            }
        }
        // and no condition depends on a column its gradient leaves out
        for col in 0..scp.col_slack(0) {
            let fd: Vec<f64> = values(&perturb(col, h))
                .iter()
                .zip(values(&perturb(col, -h)))
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            for (i, row) in rows.iter().chain(&keep).enumerate() {
                if !row.grad.iter().any(|&(c, _)| c == col) {
                    assert!(
                        fd[i].abs() < 1e-9,
                        "condition {i} depends on column {col}: {}",
                        fd[i]
                    );
                }
            }
        }
        assert!(checked > 500, "{checked}");
    }
}

#[cfg(test)]
mod grid {
    use super::*;
    use models::{Arm, ArmModel, Scene, data_dir};

    /// The solve-rate grid (issues 4 and 11): release heights 0.1-0.8 m x speeds 1-4.5 m/s,
    /// attack 20 deg, limits enforced, the grasp point kept off the table as the planner FMU
    /// throws, both arms. A point is feasible when its speed is at most the largest feasible
    /// speed found at its height, or when it is solved; at least 98 % of the feasible points
    /// are solved, every solution within the limits sampled at 1 ms, every refusal with a
    /// largest speed below its request. The reach at 0.5 m stays what it was before the
    /// rewrite: iiwa7 at least 4.5 m/s, iiwa14 at least 3.3 m/s.
    #[test]
    fn solve_rate_on_the_grid_with_limits() {
        let scene = Scene::load(data_dir()).unwrap();
        let keep_out = crate::task::Geometry::new(&scene).keep_out(&scene);
        let request = |height: f64, speed: f64| Request {
            keep_out: Some(keep_out),
            ..Request::new(height, speed, 20f64.to_radians())
        };
        let (mut feasible, mut solved) = (0, 0);
        let mut failures = Vec::new();
        let start = std::time::Instant::now();
        for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
            let kin = Kinematics::new(Arm::load(&scene, Some(model)).unwrap());
            let mut vmax_row = Vec::new();
            for h in 1..=8 {
                let height = h as f64 * 0.1;
                let (vmax, fastest) = max_feasible(&kin, &request(height, 1.0), LONGEST_THROW, 8.0);
                // the largest feasible speed's throw, re-checked like the others
                let sol = fastest.expect("a throw at some speed");
                let spline = Spline::new(sol.control_points.len());
                let ratio = max_limit_ratio(&kin, &spline, &sol.control_points, sol.duration);
                assert!(ratio <= 1.0 + 1e-6, "{model:?} h {h} vmax: ratio {ratio}");
                assert!(((sol.release_v.norm() - vmax) / vmax).abs() <= SPEED_TOL);
                if h == 5 {
                    let floor = if model == ArmModel::Iiwa7 { 4.5 } else { 3.3 };
                    assert!(vmax >= floor, "{model:?} at 0.5 m: {vmax} m/s");
                }
                vmax_row.push(format!("{height:.1} m: {vmax:.2}"));
                for speed in [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5] {
                    match plan(&kin, &request(height, speed)) {
                        Ok(sol) => {
                            let spline = Spline::new(sol.control_points.len());
                            let ratio =
                                max_limit_ratio(&kin, &spline, &sol.control_points, sol.duration);
                            assert!(
                                ratio <= 1.0 + 1e-6,
                                "{model:?} h {h} v {speed}: limit ratio {ratio}"
                            );
                            feasible += 1;
                            solved += 1;
                        }
                        Err(r) => {
                            assert!(r.max_speed < speed, "{model:?} h {h} v {speed}: {r:?}");
                            if speed <= vmax {
                                feasible += 1;
                                failures.push(format!("{} h {height:.1} v {speed}", model.name()));
                            }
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
            "grid: {solved} of {feasible} feasible points solved ({:.1} %) in {:.1} s; unsolved: {failures:?}",
            100.0 * solved as f64 / feasible as f64,
            start.elapsed().as_secs_f64()
        );
        assert!(solved as f64 >= 0.98 * feasible as f64);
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

    /// The paper's throw as the seed scenario asks for it (25 m/s from 0.5 m at 20 deg, limits
    /// off, at least 0.6 s, tumble limited), for the stone held as the corner pick holds it
    /// (27 mm ahead of the grasp point).
    fn seed_throw() -> (Kinematics, Request) {
        let scene = Scene::load(data_dir()).unwrap();
        let kin = Kinematics::new(Arm::load(&scene, None).unwrap())
            .with_tool(&Vector3::new(0.0, 0.027, 0.0));
        let req = Request {
            limits: false,
            min_duration: 0.6,
            max_tumble: Some(0.3),
            ..Request::new(0.5, 25.0, 20f64.to_radians())
        };
        (kin, req)
    }

    /// The roll limit of a thrower's throw (issue 17): at the paper's 25 m/s without limits the
    /// load on the stone at release (gravity minus its acceleration, here from second
    /// differences of the stone's position along the planned spline, independent of the
    /// Jacobians the SCP used) pushes it into the hand within the back stop's 25 deg of the
    /// approach's reverse; the same throw with the roll free (the WSG 50's) pulls it out
    /// along the pads, towards the finger tips.
    #[test]
    fn a_roll_limit_turns_the_load_at_release_into_the_hand() {
        let (kin, free) = seed_throw();
        let limit = 25f64.to_radians();
        let limited = Request {
            max_roll: Some(limit),
            ..free.clone()
        };
        let load_angle = |req: &Request, sol: &Solution| {
            let spline = Spline::new(req.control_points);
            let ds = 1e-4;
            let p = |s: f64| {
                kin.grasp_pose(&spline.eval(&sol.control_points, s)[0])
                    .translation
                    .vector
            };
            let s = req.release_s;
            let dt = ds * sol.duration;
            let a = (p(s + ds) - 2.0 * p(s) + p(s - ds)) / (dt * dt);
            let load = Vector3::new(0.0, 0.0, -9.81) - a;
            let r = kin
                .grasp_pose(&spline.eval(&sol.control_points, s)[0])
                .rotation;
            let (y, z) = (r * Vector3::y(), r * Vector3::z());
            (z.dot(&load).atan2(-y.dot(&load)), load.norm())
        };
        let a = plan(&kin, &free).expect("feasible with the roll free");
        let b = plan(&kin, &limited).expect("feasible with the roll limited");
        let ((fa, la), (fb, lb)) = (load_angle(&free, &a), load_angle(&limited, &b));
        println!(
            "25 m/s, limits off: load at release {la:.0} m/s^2 at {:.1} deg from into the hand with the roll free, {lb:.0} m/s^2 at {:.1} deg limited to 25",
            fa.to_degrees(),
            fb.to_degrees()
        );
        assert!(fb.abs() <= limit + 2e-3, "{fb}");
        assert!(
            (fb - b.release_roll).abs() < 2e-3,
            "{fb} vs {}",
            b.release_roll
        );
        assert!(fa.abs() > std::f64::consts::FRAC_PI_2, "{fa}");
        assert!((b.release_v - limited.velocity()).norm() <= SPEED_TOL * 25.0);
    }

    /// A requested spin (issue 17) is the hand's angular velocity about the rock's face normal
    /// at release, measured here from the change of the grasp frame's orientation along the
    /// spline (independent of the Jacobian the SCP used): 5 rev/s at the paper's 25 m/s with
    /// the limits off is met within its tolerance, and the throw without the request spins
    /// otherwise.
    #[test]
    fn a_requested_spin_is_the_hands_rate_about_the_face_normal_at_release() {
        let (kin, free) = seed_throw();
        let target = 5.0 * std::f64::consts::TAU;
        let spun = Request {
            spin: Some(target),
            ..free.clone()
        };
        let spin = |req: &Request, sol: &Solution| {
            let spline = Spline::new(req.control_points);
            let ds = 1e-6;
            let r = |s: f64| {
                kin.grasp_pose(&spline.eval(&sol.control_points, s)[0])
                    .rotation
            };
            let w = (r(req.release_s + ds) * r(req.release_s).inverse()).scaled_axis()
                / (ds * sol.duration);
            w.dot(&req.normal())
        };
        let a = plan(&kin, &free).expect("feasible without a spin request");
        let b = plan(&kin, &spun).expect("feasible with 5 rev/s");
        let (wa, wb) = (spin(&free, &a), spin(&spun, &b));
        println!(
            "25 m/s, limits off: spin at release {:.2} rev/s free, {:.2} rev/s for 5 requested",
            wa / std::f64::consts::TAU,
            wb / std::f64::consts::TAU
        );
        assert!((wb - target).abs() <= spin_tolerance(target) + 1e-3, "{wb}");
        assert!(
            (wb - b.release_spin).abs() < 1e-3,
            "{wb} vs {}",
            b.release_spin
        );
        assert!((wa - target).abs() > 2.0 * spin_tolerance(target), "{wa}");
    }
}
