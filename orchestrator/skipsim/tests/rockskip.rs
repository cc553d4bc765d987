//! The default rock-skipping scenario end to end (needs `scripts/build-fmus.sh`: the FMUs and
//! target/ssp/rockskip.ssp): the iiwa7 with its limits enforced picks the stone, throws it at
//! the planned velocity (within 5 %), and it skips at least once.

use std::path::Path;

use skipsim::run;

#[test]
fn the_default_throw_skips_with_the_limits_enforced() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scenario = root.join("scenarios/default.toml");
    let ssp = root.join("target/ssp/rockskip.ssp");
    assert!(
        ssp.is_file(),
        "{} missing: run scripts/build-fmus.sh",
        ssp.display()
    );
    let job = run::job(&scenario, &[]).unwrap();
    let (_, out) = run::execute(&job, None, None, &[], |_| {}).unwrap();
    let s = &out.summary;
    let r = s.rockskip.as_ref().expect("the rock-skipping report");
    for l in r.lines() {
        println!("{l}");
    }
    assert_eq!(s.status, run::Status::Ok);
    assert_eq!(r.limits_enforced, Some(true));
    // enumerations read back by item name (`System::get_enumeration`)
    assert_eq!(r.robot.as_deref(), Some("iiwa7"));
    let scene = s.scene.as_ref().unwrap();
    assert_eq!(scene.robot.as_deref(), Some("iiwa7"));
    assert!(scene.full);
    // the headline at the top of summary.json is the report's
    assert_eq!(s.headline, Some(r.headline()));
    let phases: Vec<&str> = r.phase_timeline.iter().map(|p| p.phase.as_str()).collect();
    assert_eq!(
        phases,
        [
            "approach",
            "drag",
            "pre-grasp",
            "grasp",
            "lift",
            "load-up",
            "throw",
            "released",
            "idle"
        ]
    );
    let planned = r.release_planned_mps.unwrap();
    let achieved = r.release_achieved_mps.unwrap();
    assert!(
        ((achieved - planned) / planned).abs() < 0.05,
        "{achieved} vs {planned}"
    );
    assert!(r.skips.unwrap() >= 1, "{:?}", r.skips);
    assert!(r.distance_m.unwrap() > 0.5);
    // the grasp holds by friction through the 4.2 m/s throw: under the arm's 1 mm criterion
    let slip = r.throw_slip_m.unwrap();
    assert!(slip > 0.0 && slip < 1e-3, "{slip} m");
    // summary.json reads back as the same summary
    let dir = tempfile::tempdir().unwrap();
    run::write_to(dir.path(), &out).unwrap();
    let text = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    let back: run::Summary = serde_json::from_str(&text).unwrap();
    assert_eq!(back.rockskip, s.rockskip);
    assert_eq!(back.headline, s.headline);
    assert_eq!((back.steps, &back.components), (s.steps, &s.components));
    // the plots
    let dir = tempfile::tempdir().unwrap();
    let files = run::plots(dir.path(), &out).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    for stem in [
        "rock_path",
        "release",
        "phases",
        "joint_positions",
        "joint_velocities",
    ] {
        for ext in ["png", "svg"] {
            let n = format!("{stem}.{ext}");
            assert!(names.contains(&n), "{n} missing from {names:?}");
            assert!(std::fs::metadata(dir.path().join(&n)).unwrap().len() > 1000);
        }
    }
}

/// Enumerations set and read by item name: the launcher system's arm in its rock-only scene,
/// the water's model; a Real is not an enumeration.
#[test]
fn enumerations_are_set_and_read_by_item_name() {
    use cosim::ssp::{self, Value};
    use cosim::system::System;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let loaded = ssp::load(&root.join("target/ssp/launcher.ssp")).unwrap();
    let sys = System::load(loaded.spec()).unwrap();
    sys.enter_initialization(loaded.spec(), &[], 0.0, Some(1.0))
        .unwrap();
    let scene = sys.variable_path("arm.scene").unwrap();
    let model = sys.variable_path("water.model").unwrap();
    assert_eq!(sys.get_enumeration(&scene).unwrap(), "full");
    assert_eq!(sys.get_enumeration(&model).unwrap(), "rosellini");
    sys.set_value(&scene, &Value::String("rock_only".into()))
        .unwrap();
    sys.set_value(&model, &Value::String("bocquet".into()))
        .unwrap();
    assert_eq!(sys.get_enumeration(&scene).unwrap(), "rock_only");
    assert_eq!(sys.get_enumeration(&model).unwrap(), "bocquet");
    let err = sys
        .set_value(&model, &Value::String("bogus".into()))
        .unwrap_err();
    // typed, and the message lists the items a user can write
    let cosim::system::SystemError::UnknownItem { name, items, .. } = &err else {
        panic!("{err:?}");
    };
    assert_eq!(name, "water.model");
    assert_eq!(items, &["seed", "nagahiro", "bocquet", "rosellini"]);
    assert!(
        err.to_string().contains(
            "`water.model` has no item `bogus` (its items: seed, nagahiro, bocquet, rosellini)"
        ),
        "{err}"
    );
    let real = sys.variable_path("water.rho").unwrap();
    let err = sys.get_enumeration(&real).unwrap_err();
    assert!(err.to_string().contains("not an enumeration"), "{err}");
}

/// A quantity of the whole system, named without a component, is set in every FMU that has
/// it; a component's own disagreeing setting and a name no FMU has are refused.
#[test]
fn shared_quantities_fan_out_to_every_fmu_that_has_them() {
    use cosim::ssp::{self, Value};
    use cosim::system::System;
    use cosim::system::fan_out;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let loaded = ssp::load(&root.join("target/ssp/launcher.ssp")).unwrap();
    let sys = System::load(loaded.spec()).unwrap();
    let v = |pairs: &[(&str, f64)]| -> Vec<(String, Value)> {
        pairs
            .iter()
            .map(|(n, x)| (n.to_string(), Value::Real(*x)))
            .collect()
    };
    let mut got = fan_out(
        &sys,
        &v(&[
            ("rock.radius", 0.03),
            ("arm.rock.p0[3]", 0.2),
            ("rock.mass", 0.05),
            ("rock.radius", 0.035), // the last shared setting wins
            ("water.rock.radius", 0.035),
        ]),
    )
    .unwrap();
    got.sort_by(|a, b| a.0.cmp(&b.0));
    let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
    // the mass only in the arm (the water has none), the radius in both
    assert_eq!(
        names,
        [
            "arm.rock.mass",
            "arm.rock.p0[3]",
            "arm.rock.radius",
            "water.rock.radius",
            "water.rock.radius"
        ]
    );
    assert!(
        got.iter()
            .filter(|(n, _)| n.ends_with("rock.radius"))
            .all(|(_, x)| *x == Value::Real(0.035))
    );
    let err = fan_out(
        &sys,
        &v(&[("rock.radius", 0.035), ("water.rock.radius", 0.04)]),
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("`water.rock.radius` = 0.04 disagrees with the shared `rock.radius` = 0.035"),
        "{err}"
    );
    let err = fan_out(&sys, &v(&[("rock.colour", 1.0)])).unwrap_err();
    assert!(
        err.to_string().contains("`rock.colour`: no component has"),
        "{err}"
    );
    // an integer and a real of the same number agree
    let ok = fan_out(
        &sys,
        &[
            ("rock.radius".into(), Value::Real(2.0)),
            ("arm.rock.radius".into(), Value::Integer(2)),
        ],
    );
    assert!(ok.is_ok(), "{ok:?}");
    // System::apply fans out as well: a sweep's branched throw and its `[branch] go` values
    // go through it without a separate fan_out
    sys.enter_initialization(loaded.spec(), &[], 0.0, None)
        .unwrap();
    sys.apply(&v(&[("rock.radius", 0.031)])).unwrap();
    for name in ["arm.rock.radius", "water.rock.radius"] {
        let var = sys.variable_path(name).unwrap();
        assert_eq!(sys.get_f64(&var).unwrap(), 0.031, "{name}");
    }
    let err = sys.apply(&v(&[("rock.colour", 1.0)])).unwrap_err();
    assert!(
        err.to_string().contains("`rock.colour`: no component has"),
        "{err}"
    );
}

/// The thrower (issue 17) in the default scenario: it picks the stone as the WSG 50 does (its
/// V, on the palm, is clear of the pick), seats it on the V at the load-up and throws it; the
/// stone, 57 mm nearer the wrist, cannot leave as fast within the limits (the default 4.25 m/s
/// request is infeasible: about 3.95 m/s at most), so it is asked for 3.9 m/s. The summary
/// names the hand; a stone too large for the V is refused at initialisation, naming why.
#[test]
fn the_thrower_seats_and_throws_the_default_stone_and_refuses_one_it_cannot_seat() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scenario = root.join("scenarios/default.toml");
    let sets = |extra: &str| {
        ["hand=thrower", "planner.release.speed=3.9", extra]
            .iter()
            .filter(|s| !s.is_empty())
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
    };
    let job = run::job(&scenario, &sets("")).unwrap();
    let (_, out) = run::execute(&job, None, None, &[], |_| {}).unwrap();
    let s = &out.summary;
    let r = s.rockskip.as_ref().expect("the rock-skipping report");
    assert_eq!(s.status, run::Status::Ok);
    assert_eq!(s.scene.as_ref().unwrap().hand.as_deref(), Some("thrower"));
    let (planned, achieved) = (
        r.release_planned_mps.unwrap(),
        r.release_achieved_mps.unwrap(),
    );
    assert!((planned - 3.9).abs() < 0.05, "{planned}");
    assert!(
        ((achieved - planned) / planned).abs() < 0.02,
        "{achieved} vs {planned}"
    );
    assert!(r.throw_slip_m.unwrap() < 1e-3, "{:?}", r.throw_slip_m);

    let job = run::job(&scenario, &sets("rock.radius=0.04")).unwrap();
    let err = match run::execute(&job, None, None, &[], |_| {}) {
        Err(e) => {
            // the arm FMU refuses the radius at initialisation: the scenario's fault
            assert_eq!(e.kind, skipsim::Kind::Scenario, "{e}");
            e.to_string()
        }
        Ok((_, out)) => format!("{:?}", out.summary.status),
    };
    assert!(
        err.contains("back stop") && err.contains("rock.radius is 40.0 mm"),
        "{err}"
    );
}

#[test]
fn fmu_log_prints_the_fmus_messages_and_is_quiet_without_it() {
    // the planner logs its phases: with --fmu-log they come on stderr as they happen (the
    // drag starts at 2.5 s in the default scenario), without it nothing does
    let exe = env!("CARGO_BIN_EXE_skipsim");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = tempfile::tempdir().unwrap();
    let run = |log: bool| {
        let mut c = std::process::Command::new(exe);
        c.args(["run", "--stop-time", "3", "--quiet", "--no-replay", "--out"])
            .arg(out.path())
            .arg(root.join("scenarios/default.toml"));
        if log {
            c.arg("--fmu-log");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let logged = run(true);
    assert!(logged.contains("planner"), "{logged}");
    assert!(logged.contains("[approach] enter approach"), "{logged}");
    assert!(logged.contains("[drag] enter drag"), "{logged}");
    assert!(run(false).is_empty());
}

/// The report and the plots find every column by its name: the default scenario's outputs in
/// another order, or only some elements of a vector, give the same numbers or none, never a
/// panic nor a wrong speed (once `planned_v[1]` alone read `planned_v[2..3]` from the next
/// columns). Checked against the run that records the scenario's own outputs.
#[test]
fn the_report_reads_columns_by_name_in_any_order() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let job = run::job(&root.join("scenarios/default.toml"), &[]).unwrap();
    let stop = Some(19.0);
    let vector = |base: &'static str, n: usize| (1..=n).map(move |i| format!("{base}[{i}]"));
    let mut ordered: Vec<String> = vector("arm.rock.p", 3)
        .chain(vector("arm.rock.v", 3))
        .chain(["water.skips".to_string(), "planner.phase".to_string()])
        .chain(vector("planner.release.planned_v", 3))
        .collect();
    let (_, a) = run::execute(&job, stop, None, &ordered, |_| {}).unwrap();
    ordered.reverse();
    let (_, b) = run::execute(&job, stop, None, &ordered, |_| {}).unwrap();
    let (ra, rb) = (
        a.summary.rockskip.as_ref().unwrap(),
        b.summary.rockskip.as_ref().unwrap(),
    );
    let planned = ra.release_planned_v.expect("the planned release velocity");
    assert!(planned.iter().all(|x| x.is_finite()) && planned[0].abs() > 0.1);
    assert_eq!(ra.release_planned_v, rb.release_planned_v);
    assert_eq!(ra.phase_timeline, rb.phase_timeline);
    assert_eq!(ra.phase_timeline.len(), 6, "approach .. load-up by 19 s");
    // one element of a vector is not the vector: no planned velocity, no panic
    let partial: Vec<String> = vector("arm.rock.p", 3)
        .chain(vector("arm.rock.v", 3))
        .chain([
            "water.skips".to_string(),
            "planner.release.planned_v[1]".to_string(),
        ])
        .collect();
    let (_, c) = run::execute(&job, Some(0.05), None, &partial, |_| {}).unwrap();
    let rc = c.summary.rockskip.as_ref().unwrap();
    assert_eq!(rc.release_planned_v, None);
    // without the planner's phase the release cannot be told: none reported
    assert_eq!(rc.release_achieved_mps, None);
    let dir = tempfile::tempdir().unwrap();
    run::plots(dir.path(), &c).unwrap();
}
