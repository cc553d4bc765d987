//! The importer against FMUs built by `scripts/build-fmus.sh` (the test script builds them
//! first): loading, the C boundary, independence of instances, state round trips, refusals.
#![cfg(feature = "import")]
// the raw C API is called directly in places (this crate's tests may; nothing else may)
#![allow(unsafe_code)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::path::PathBuf;

use fmi2::import::{Fmu, ImportError, InstantiateOptions, StepOutcome};

fn fmu_path(rel: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target"));
    let p = target.join(rel);
    assert!(
        p.is_file(),
        "{} is missing: run scripts/build-fmus.sh first",
        p.display()
    );
    p
}

fn dahlquist() -> Fmu {
    Fmu::open(fmu_path("test-fmu/dahlquist.fmu")).unwrap()
}

fn init(fmu: &Fmu, name: &str, k: f64) -> fmi2::import::Instance {
    let inst = fmu.instantiate(name).unwrap();
    inst.set_real(&[fmu.value_reference("k").unwrap()], &[k])
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

#[test]
fn two_instances_are_independent() {
    let fmu = dahlquist();
    let x = fmu.value_reference("x").unwrap();
    let a = init(&fmu, "a", 1.0);
    let b = init(&fmu, "b", 3.0);
    let h = 0.01;
    for i in 0..100 {
        let t = i as f64 * h;
        a.do_step(t, h).unwrap();
        // b steps at half the rate: interleaving must not matter
        if i % 2 == 0 {
            b.do_step(t, 2.0 * h).unwrap();
        }
    }
    let xa = a.get_real(&[x]).unwrap()[0];
    let xb = b.get_real(&[x]).unwrap()[0];
    assert!((xa - (-1.0f64).exp()).abs() < 1e-14, "{xa}");
    assert!((xb - (-3.0f64).exp()).abs() < 1e-14, "{xb}");
    // and in parallel threads
    let results: Vec<f64> = std::thread::scope(|s| {
        let handles: Vec<_> = (1..=4)
            .map(|k| {
                let fmu = &fmu;
                s.spawn(move || {
                    let inst = init(fmu, &format!("t{k}"), k as f64);
                    for i in 0..1000 {
                        inst.do_step(i as f64 * 1e-3, 1e-3).unwrap();
                    }
                    inst.get_real(&[x]).unwrap()[0]
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, r) in results.iter().enumerate() {
        let k = (i + 1) as f64;
        assert!((r - (-k).exp()).abs() < 1e-13, "k {k}: {r}");
    }
}

#[test]
fn state_save_restore_and_serialize() {
    let fmu = dahlquist();
    let x = fmu.value_reference("x").unwrap();
    let inst = init(&fmu, "s", 0.5);
    for i in 0..10 {
        inst.do_step(i as f64 * 0.1, 0.1).unwrap();
    }
    let saved = inst.get_state().unwrap();
    let bytes = inst.serialize_state(&saved).unwrap();
    let run = |inst: &fmi2::import::Instance| {
        for i in 10..20 {
            inst.do_step(i as f64 * 0.1, 0.1).unwrap();
        }
        inst.get_real(&[x]).unwrap()[0]
    };
    let first = run(&inst);
    inst.set_state(&saved).unwrap();
    assert_eq!(run(&inst), first);
    // a serialized state restores into another instance of the same FMU
    let other = init(&fmu, "other", 0.5);
    let restored = other.deserialize_state(&bytes).unwrap();
    other.set_state(&restored).unwrap();
    assert_eq!(run(&other), first);
    // but not into a different FMU
    let water = Fmu::open(fmu_path("fmu/water.fmu")).unwrap();
    let w = water.instantiate("w").unwrap();
    let err = w
        .deserialize_state(&bytes)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("GUID"), "{err}");
}

#[test]
fn call_sequence_violations_are_refused_with_a_reason() {
    let fmu = dahlquist();
    let inst = fmu.instantiate("seq").unwrap();
    let err = inst.do_step(0.0, 0.1).unwrap_err().to_string();
    assert!(
        err.contains("fmi2DoStep") && err.contains("not allowed in state instantiated"),
        "{err}"
    );
    let err = inst.get_real(&[0]).unwrap_err().to_string();
    assert!(err.contains("not allowed"), "{err}");
    // the instance is still usable afterwards
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(inst.do_step(0.0, 0.1).unwrap(), StepOutcome::Ok);
}

#[test]
fn bad_values_and_references_are_refused_and_lose_nothing() {
    let fmu = Fmu::open(fmu_path("fmu/water.fmu")).unwrap();
    let rho = fmu.value_reference("rho").unwrap();
    let pz = fmu.value_reference("rock.p[3]").unwrap();
    let fz = fmu.value_reference("rock.f[3]").unwrap();
    let inst = fmu.instantiate("bad").unwrap();
    let e = inst.set_real(&[rho], &[-5.0]).unwrap_err().to_string();
    assert!(e.contains("rho") && e.contains("range"), "{e}");
    let e = inst.set_real(&[9999], &[1.0]).unwrap_err().to_string();
    assert!(e.contains("unknown value reference 9999"), "{e}");
    inst.enter_initialization_mode().unwrap();
    assert_eq!(inst.get_real(&[rho]).unwrap(), vec![1000.0]);
    inst.exit_initialization_mode().unwrap();
    inst.set_real(&[pz], &[0.0]).unwrap();
    let before = inst.get_real(&[fz]).unwrap();
    let e = inst.set_real(&[pz], &[f64::NAN]).unwrap_err().to_string();
    assert!(e.contains("not a finite number"), "{e}");
    assert_eq!(inst.get_real(&[fz]).unwrap(), before);
    inst.do_step(0.0, 1e-3).unwrap();
}

#[test]
fn wrong_guid_and_missing_resources_fail_instantiation_with_a_reason() {
    let fmu = dahlquist();
    let opts = InstantiateOptions {
        guid: Some("{00000000-0000-0000-0000-000000000000}".into()),
        ..Default::default()
    };
    let e = fmu
        .instantiate_with("g", &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("GUID mismatch"), "{e}");
    let table = Fmu::open(fmu_path("test-fmu/table.fmu")).unwrap();
    assert!(table.instantiate("ok").is_ok());
    let opts = InstantiateOptions {
        resource_uri: Some("file:///nonexistent/skipsim/resources/".into()),
        ..Default::default()
    };
    let e = table
        .instantiate_with("r", &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("does not exist"), "{e}");
}

#[test]
fn free_instance_of_null_is_harmless() {
    let fmu = dahlquist();
    let inst = fmu.instantiate("n").unwrap();
    // SAFETY: the standard requires fmi2FreeInstance(NULL) to be a no-op.
    unsafe { (inst.api().expect("an FMI 2.0 instance").fmi2FreeInstance)(std::ptr::null_mut()) };
    inst.enter_initialization_mode().unwrap();
}

#[test]
fn broken_fmus_are_refused_with_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.fmu");
    std::fs::write(&junk, b"not a zip").unwrap();
    let e = Fmu::open(&junk).err().unwrap();
    assert!(e.to_string().contains("not a valid FMU"), "{e}");
    assert!(matches!(
        Fmu::open(dir.path().join("missing.fmu")),
        Err(ImportError::Open { .. })
    ));
    // an extracted FMU without its binary
    let fmu = dahlquist();
    let copy = dir.path().join("nobin");
    std::fs::create_dir(&copy).unwrap();
    std::fs::copy(
        fmu.root().join("modelDescription.xml"),
        copy.join("modelDescription.xml"),
    )
    .unwrap();
    let e = Fmu::open(&copy).err().unwrap().to_string();
    assert!(e.contains("binaries/linux64/dahlquist.so"), "{e}");
    // a description that is not XML
    std::fs::write(copy.join("modelDescription.xml"), "<fmiModelDescription").unwrap();
    let e = Fmu::open(&copy).err().unwrap().to_string();
    assert!(e.contains("not valid FMI 2.0 XML"), "{e}");
}

#[test]
fn log_messages_arrive_formatted() {
    let fmu = dahlquist();
    let inst = fmu.instantiate("log").unwrap();
    let _ = inst.set_real(&[fmu.value_reference("k").unwrap()], &[1e9]);
    let log = inst.take_log();
    assert_eq!(log.len(), 1, "{log:?}");
    assert_eq!(log[0].instance, "log");
    assert_eq!(log[0].category, "logStatusError");
    assert!(
        log[0].message.starts_with("fmi2SetReal: `k` = 1000000000"),
        "{}",
        log[0].message
    );
}

#[test]
fn percent_signs_in_messages_are_not_format_directives() {
    // The FMU passes its message as the printf format with `%` doubled: a host that formats
    // it (this importer's C shim) gets the text back exactly, and `%s` reads no argument.
    let fmu = dahlquist();
    let inst = fmu.instantiate("pct").unwrap();
    let e = inst
        .set_debug_logging(true, &["log%s%n%dCategory"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown log category `log%s%n%dCategory`"),
        "{e}"
    );
}
