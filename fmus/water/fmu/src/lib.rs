//! The shared library inside `water.fmu`, in both standards: the 34 FMI 2.0 Co-Simulation
//! functions (`target/fmu/water.fmu`) and the FMI 3.0 ones (`target/fmu3/water.fmu`) over
//! [`water::fmu::WaterFmu`]. A separate crate so that the model crate stays a plain Rust library: two FMU
//! crates linked into one program (a test, the skipsim program) would otherwise both export
//! the same `fmi2*` and `fmi3*` symbols.

fmi2::export_fmu!(water::fmu::WaterFmu);
fmi2::export_fmu3!(water::fmu::WaterFmu);
