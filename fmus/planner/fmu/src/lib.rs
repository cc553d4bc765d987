//! The shared library inside `planner.fmu`: the 34 FMI 2.0 Co-Simulation functions over
//! [`planner::fmu::PlannerFmu`]. A separate crate so that the model crate stays a plain Rust library:
//! two FMU crates linked into one program (a test, the skipsim program) would otherwise both
//! export the same `fmi2*` symbols.

fmi2::export_fmu!(planner::fmu::PlannerFmu);
