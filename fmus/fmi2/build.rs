//! Compiles the tiny C shim that receives the FMU logger's variadic call (Rust cannot define a
//! C-variadic function on stable). Only the importer needs it.
fn main() {
    println!("cargo::rerun-if-changed=src/logger_shim.c");
    #[cfg(feature = "import")]
    cc::Build::new()
        .file("src/logger_shim.c")
        .warnings(true)
        .compile("skipsim_fmi2_logger_shim");
}
