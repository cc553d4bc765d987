//! The shared library inside `arm.fmu`, in both standards: the 34 FMI 2.0 Co-Simulation
//! functions (`target/fmu/arm.fmu`) and the FMI 3.0 ones (`target/fmu3/arm.fmu`) over
//! [`arm::fmu::ArmFmu`]. A separate crate so that the model crate stays a plain Rust library: two FMU
//! crates linked into one program (a test, the skipsim program) would otherwise both export
//! the same `fmi2*` and `fmi3*` symbols.

fmi2::export_fmu!(arm::fmu::ArmFmu);
fmi2::export_fmu3!(arm::fmu::ArmFmu);
