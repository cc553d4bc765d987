//! The planner/controller of skipsim (work in progress, see issue 4): kinematics of the arm on
//! the `models` tree ([`kinematics`]) and the differential inverse kinematics of Drake's
//! DifferentialInverseKinematics as a clarabel QP ([`diffik`]). The state machine, the throw
//! optimisation and the FMU follow.
#![deny(unsafe_code)]

pub mod bspline;
pub mod diffik;
pub mod kinematics;
pub mod throw;
