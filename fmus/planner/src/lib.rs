//! The planner/controller of skipsim:
//!
//! - [`kinematics`]: forward kinematics and the grasp frame's Jacobian on the `models` tree;
//! - [`dynamics`]: inverse dynamics (recursive Newton-Euler) for the feed-forward torques;
//! - [`ik`]: inverse kinematics of a pose (projected Levenberg-Marquardt);
//! - [`diffik`]: Drake's DifferentialInverseKinematics as a clarabel QP;
//! - [`bspline`], [`throw`]: the throw as a joint-space B-spline, optimised by sequential
//!   convex programming;
//! - [`sparse`]: the triplet-to-CSC helper of both QPs (a pattern built once, values updated);
//! - [`task`]: the pick's poses derived from the scene;
//! - [`machine`]: the state machine that drives the arm through the pick and the throw;
//! - [`fmu`]: `planner.fmu` (the signal contract of docs/design.md);
//! - [`double`]: a perfect kinematic arm to test the machine without physics.

pub mod bspline;
pub mod diffik;
pub mod double;
pub mod dynamics;
pub mod fmu;
pub mod ik;
pub mod kinematics;
pub mod machine;
pub mod sparse;
pub mod task;
pub mod throw;
