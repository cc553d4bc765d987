//! Launcher throws (needs `scripts/build-fmus.sh`): the co-simulation of the rock-only system
//! (arm FMU + water FMU through the master at a fixed 0.1 ms step, and with the launcher
//! scenario's event location) against the monolithic RK4 reference of the same rock and water
//! model: the same skip count and the distance within 1 % (0.75 % with event location) over a
//! grid of speeds, angles and water models; the fixed-step error is first order in the
//! communication step.

use std::path::Path;

use cosim::master::Stepping;
use skipsim::accuracy::{self, REFERENCE_STEP};
use skipsim::launch::Launch;
use skipsim::reference;
use skipsim::run;

fn launch(speed: f64, angle_deg: f64) -> Launch {
    Launch {
        speed,
        angle: angle_deg.to_radians(),
        ..accuracy::launcher_launch()
    }
}

fn job() -> run::Job {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    run::job(&root.join("scenarios/launcher.toml"), &[]).unwrap()
}

/// The skip counts the reference gives `t` to the skip rule's resolution: `skips` (at the
/// water's 1 mm apex), widened to the counts at half and twice that apex when a hop's apex
/// lies between them (such a hop is a skip or not by a fraction of a millimetre, and any
/// integration may tip it either way).
fn skip_counts(t: &reference::Throw, skips: i32) -> std::ops::RangeInclusive<i32> {
    let at = |apex: f64| {
        let mut t = *t;
        t.water.skip_apex = apex;
        reference::integrate(&t, REFERENCE_STEP, 10.0)
            .unwrap()
            .skips
    };
    let apex = t.water.skip_apex;
    at(2.0 * apex).min(skips)..=at(0.5 * apex).max(skips)
}

/// Over a grid of 18 throws: at a fixed 0.1 ms step the reference's skip counts and the
/// distance within 1 %; with the launcher scenario's event location (1 ms steps, contacts
/// located and stepped by the force's change) the same skip counts (to the rule's resolution) and the distance within
/// 0.75 % for under a quarter of the fixed step's communication steps (docs/results.md has
/// the whole grid).
#[test]
fn the_cosimulation_matches_the_reference_fixed_and_with_event_location() {
    let job = job();
    let (mut skipping, mut fixed, mut events) = (0, 0, 0);
    for (name, model) in accuracy::models() {
        for speed in [3.0, 5.0, 7.0] {
            for angle in [5.0, 15.0] {
                let t = accuracy::stone(launch(speed, angle), model);
                let r = reference::integrate(&t, REFERENCE_STEP, 10.0).unwrap();
                let f = accuracy::cosim(&job, &t, Stepping::Fixed { step: 1e-4 }, 10.0).unwrap();
                let e = accuracy::cosim_events(&job, &t, 10.0, None).unwrap();
                let err = |c: &accuracy::CoSim| (c.distance_m - r.distance_m) / r.distance_m;
                println!(
                    "{name} {speed} m/s {angle} deg: skips {} / {} / {}, distance {:.4} / {:.4} m ({:+.3} %) / {:.4} m ({:+.3} %), steps {} / {}",
                    r.skips,
                    f.skips,
                    e.skips,
                    r.distance_m,
                    f.distance_m,
                    100.0 * err(&f),
                    e.distance_m,
                    100.0 * err(&e),
                    f.rounds(),
                    e.rounds()
                );
                assert!(r.sunk);
                let counts = if f.skips == r.skips && e.skips == r.skips {
                    r.skips..=r.skips
                } else {
                    skip_counts(&t, r.skips)
                };
                assert!(
                    counts.contains(&f.skips),
                    "{name} {speed} {angle}: {} skips, reference {counts:?}",
                    f.skips
                );
                assert!(err(&f).abs() < 0.01, "{name} {speed} {angle}: {}", err(&f));
                assert!(
                    counts.contains(&e.skips),
                    "{name} {speed} {angle}: {} skips, reference {counts:?}",
                    e.skips
                );
                assert!(
                    err(&e).abs() < 0.0075,
                    "{name} {speed} {angle}: {}",
                    err(&e)
                );
                skipping += usize::from(r.skips > 0);
                fixed += f.rounds();
                events += e.rounds();
            }
        }
    }
    // the grid is not trivial: most throws skip
    assert!(skipping >= 10, "{skipping}");
    println!("steps: event location {events}, fixed 0.1 ms {fixed}");
    assert!(events * 4 < fixed, "{events} vs {fixed}");
}

#[test]
fn the_fixed_step_error_is_first_order() {
    let job = job();
    let t = accuracy::stone(launch(6.0, 10.0), accuracy::models()[0].1);
    let r = reference::integrate(&t, REFERENCE_STEP, 10.0).unwrap();
    let err = |h: f64| {
        let c = accuracy::cosim(&job, &t, Stepping::Fixed { step: h }, 10.0).unwrap();
        assert_eq!(c.skips, r.skips);
        (c.distance_m - r.distance_m).abs() / r.distance_m
    };
    let (e1, e2, e4) = (err(1e-3), err(5e-4), err(2.5e-4));
    println!("errors {e1:.3e} {e2:.3e} {e4:.3e}");
    for ratio in [e1 / e2, e2 / e4] {
        assert!((1.7..2.4).contains(&ratio), "ratio {ratio}");
    }
}

/// The launcher scenario's `[launch]` table (speed 4 m/s, 10 deg down, attack 20 deg, spin
/// 60 rad/s, 0.1 m up) becomes the rock's initial state written out here in closed form: the
/// face pitched by a rotation of 20 deg about -y, the velocity 10 deg below +x, the spin about
/// the tilted face normal; and it is the launch the accuracy study uses.
#[test]
fn the_launcher_scenario_holds_its_launch() {
    let job = job();
    let (a, d) = (20f64.to_radians(), 10f64.to_radians());
    let want = [
        ("arm.rock.p0[1]", 0.0),
        ("arm.rock.p0[2]", 0.0),
        ("arm.rock.p0[3]", 0.1),
        ("arm.rock.quat0[1]", (a / 2.0).cos()),
        ("arm.rock.quat0[2]", 0.0),
        ("arm.rock.quat0[3]", -(a / 2.0).sin()),
        ("arm.rock.quat0[4]", 0.0),
        ("arm.rock.v0[1]", 4.0 * d.cos()),
        ("arm.rock.v0[2]", 0.0),
        ("arm.rock.v0[3]", -4.0 * d.sin()),
        ("arm.rock.w0[1]", -60.0 * a.sin()),
        ("arm.rock.w0[2]", 0.0),
        ("arm.rock.w0[3]", 60.0 * a.cos()),
    ];
    let real = |set: &[(String, cosim::ssp::Value)], name: &str| match set
        .iter()
        .rev()
        .find(|(n, _)| n == name)
        .map(|p| &p.1)
    {
        Some(cosim::ssp::Value::Real(x)) => *x,
        other => panic!("{name}: {other:?}"),
    };
    for (name, value) in want {
        let got = real(&job.overrides, name);
        assert!((got - value).abs() < 1e-12, "{name}: {got} vs {value}");
    }
    let study = accuracy::launcher_launch().parameters();
    for (name, _) in want {
        assert!(
            (real(&study, name) - real(&job.overrides, name)).abs() < 1e-12,
            "{name}"
        );
    }
}

/// A scenario that sets the rock's initial state both ways, or writes a launch angle in
/// radians, is refused by name.
#[test]
fn a_launch_set_twice_or_in_radians_is_refused() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenarios/launcher.toml"))
        .unwrap()
        .replace(
            "../target/ssp",
            &root.join("target/ssp").display().to_string(),
        );
    let dir = tempfile::tempdir().unwrap();
    let refused = |text: String| {
        let p = dir.path().join("s.toml");
        std::fs::write(&p, text).unwrap();
        let e = run::job(&p, &[]).err().unwrap();
        assert_eq!(e.kind, skipsim::Kind::Scenario, "{e}");
        e.to_string()
    };
    let twice = text.replace("[launch]", "\"arm.rock.v0[1]\" = 3.0\n[launch]");
    let e = refused(twice);
    assert!(e.contains("`arm.rock.v0[1]` and [launch]"), "{e}");
    let e = refused(text.replace("angle_deg = 10.0", "angle = 0.17"));
    assert!(e.contains("angle"), "{e}");
}

/// What spin buys the default throw (`skipsim spin`): without spin the 0.3 rad/s tumble turns
/// the face through the fall, by the tumble rate times the time of fall to the first contact
/// (closed form: the lowest point of the face at `r sin a + t/2 cos a` above the water);
/// spun, the tumble becomes a nutation within the cone of a symmetric top, `atan(I_t tumble /
/// (I_a spin))`, so the attack error stays within twice that cone.
#[test]
fn spin_holds_the_attack_angle_of_a_tumbling_throw() {
    let rows = accuracy::spin_rows(|_| {}).unwrap();
    let at = |point: &str, spin: f64| {
        rows.iter()
            .find(|r| r.point == point && r.spin_rev == spin)
            .unwrap()
    };
    let still = at("com", 0.0);
    let (r, th) = (0.035f64, 0.006f64);
    let a = still.first_attack_deg.to_radians();
    let fall = 0.55 - (r * a.sin() + 0.5 * th * a.cos());
    let expect = (0.3 * (2.0 * fall / 9.81).sqrt()).to_degrees();
    println!(
        "no spin: error {:.3} deg, closed form {expect:.3} deg",
        still.attack_error_deg
    );
    assert!((still.attack_error_deg - expect).abs() < 0.05, "{expect}");
    let ratio = (3.0 * r * r + th * th) / 12.0 / (0.5 * r * r);
    for spin in [5.0, 10.0, 15.0, 20.0] {
        let cone = (ratio * 0.3 / (spin * std::f64::consts::TAU))
            .atan()
            .to_degrees();
        for point in ["com", "centroid"] {
            let e = at(point, spin).attack_error_deg;
            assert!(
                e.abs() <= 2.0 * cone + 1e-3,
                "{point} {spin} rev/s: {e} deg, cone {cone}"
            );
        }
    }
}
