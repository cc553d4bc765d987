//! Instantiates, initialises, steps and frees an FMU many times, for a leak checker
//! (`scripts/leak-check.sh` runs it under valgrind). Also saves, serialises and restores the
//! state and provokes a refused call each cycle, so that those paths are checked too.
//!
//! `cargo run --release --features import --example cycle -- target/fmu/water.fmu 1000`

// loading the FMU's library a second time is `unsafe` (this crate's examples may; nothing
// else may)
#![allow(unsafe_code)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::sync::OnceLock;

use fmi2::import::Fmu;

static KEEP: OnceLock<libloading::Library> = OnceLock::new();

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: cycle FMU [CYCLES]")?;
    let cycles: usize = args.next().map(|n| n.parse()).transpose()?.unwrap_or(1000);
    let fmu = Fmu::open(&path)?;
    // A second reference to the library, held to the end of the process as hosts do: when the
    // FMU is dropped its dlclose then does not unmap the library, whose static data would
    // otherwise turn its one-time allocations into "definitely lost" blocks for valgrind
    // (std's 1 KiB stdout buffer, which clarabel initialises inside planner.fmu, is one),
    // although no instance leaked them. What an instance leaks is still reported.
    // SAFETY: the library was loaded and initialised by `Fmu::open` already.
    let keep = unsafe { libloading::Library::new(fmu.library()) }?;
    KEEP.set(keep).map_err(|_| "loaded twice")?;
    let inputs = fmu.description.real_refs("input");
    let outputs = fmu.description.real_refs("output");
    let mut checksum = 0.0;
    for i in 0..cycles {
        let inst = fmu.instantiate(&format!("cycle{i}"))?;
        inst.setup_experiment(None, 0.0, None)?;
        inst.enter_initialization_mode()?;
        inst.exit_initialization_mode()?;
        let state = inst.get_state()?;
        let bytes = inst.serialize_state(&state)?;
        for k in 0..10 {
            let t = k as f64 * 1e-3;
            let values: Vec<f64> = inputs.iter().map(|_| 0.3 + 0.05 * k as f64).collect();
            let _ = values.first().map(|_| inst.set_real(&inputs, &values));
            inst.do_step(t, 1e-3)?;
            checksum += inst.get_real(&outputs)?.iter().sum::<f64>();
        }
        let _refused = inst.get_real(&[u32::MAX]).is_err();
        let restored = inst.deserialize_state(&bytes)?;
        inst.set_state(&restored)?;
        inst.terminate()?;
    }
    println!("{cycles} cycles of {path}: checksum {checksum:.6e}");
    Ok(())
}
