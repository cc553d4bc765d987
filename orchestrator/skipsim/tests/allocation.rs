//! The master's hot path does not allocate: the default scenario (three FMUs; reals,
//! integers and booleans exchanged, integers and booleans recorded, two end conditions read
//! every step) counted by a global allocator between two points of one run. The FMUs'
//! own allocations do not pass through it (each cdylib has its own allocator), only the
//! master's and the importer's. Needs `scripts/build-fmus.sh`.

use std::path::Path;

use skipsim::run;

#[global_allocator]
static GLOBAL: fmi2::CountingAllocator = fmi2::CountingAllocator::new();

/// Allocations by the host between simulated times 0.5 s and 2 s of the default scenario
/// (the approach phase), and the steps taken in between: with the scenario's stepping (fixed
/// steps with event location) or adaptive steps.
fn allocations_in_the_approach(adaptive: bool) -> (u64, u64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let ssp = root.join("target/ssp/rockskip.ssp");
    assert!(
        ssp.is_file(),
        "{} missing: run scripts/build-fmus.sh",
        ssp.display()
    );
    let mut job = run::job(&root.join("scenarios/default.toml"), &[]).unwrap();
    if adaptive {
        let step = &mut job.scenario.as_mut().expect("a scenario").step;
        step.mode = Some("adaptive".into());
        step.min = Some(1e-4);
        step.max = Some(1e-3);
        // event location is for fixed steps (the scenario's own stepping, tested as `false`)
        step.events = None;
    }
    let (from, to) = (0.5, 2.0);
    let (mut at_from, mut at_to) = (None, None);
    let mut steps = 0u64;
    run::execute(&job, Some(2.5), None, &[], |t| {
        if t >= from && at_from.is_none() {
            at_from = Some(GLOBAL.allocations());
        }
        if at_from.is_some() && at_to.is_none() {
            steps += 1;
        }
        if t >= to && at_to.is_none() {
            at_to = Some(GLOBAL.allocations());
        }
    })
    .unwrap();
    (at_to.unwrap() - at_from.unwrap(), steps)
}

#[test]
fn neither_fixed_nor_adaptive_stepping_allocates_per_step() {
    for adaptive in [false, true] {
        let (n, steps) = allocations_in_the_approach(adaptive);
        println!(
            "adaptive {adaptive}: {n} allocations in {steps} steps ({:.4} per step)",
            n as f64 / steps as f64
        );
        // the record's columns grow by doubling: a handful of reallocations over the stretch
        assert!(
            n <= 16,
            "adaptive {adaptive}: {n} allocations in {steps} steps"
        );
    }
}
