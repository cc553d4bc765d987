//! The shared library inside `water.fmu`: the 34 FMI 2.0 Co-Simulation functions over
//! [`water::fmu::WaterFmu`]. A separate crate so that the model crate stays a plain Rust library:
//! two FMU crates linked into one program (a test, the skipsim program) would otherwise both
//! export the same `fmi2*` symbols.

fmi2::export_fmu!(water::fmu::WaterFmu);
