//! The default water model against the published experiments (`skipsim experiments`): a
//! fast subset, with the monolithic reference, against the measured numbers (docs/water.md
//! lists the sources and what is not matched).

use skipsim::experiments::{self, Engine, Shot};
use water::Params;

fn model() -> water::WaterModel {
    Params::default().model
}

/// Clanet et al. 2004 / Rosellini et al. 2005: the least speed of their disc at 20 deg
/// (65 rev/s, impact 20 deg) is 2.5-2.6 m/s and lowest near 20 deg: the model's (2.38 m/s)
/// within 10 % of that range (the target), the attack angles either side needing
/// more speed.
#[test]
fn the_least_speed_is_lowest_near_the_magic_angle() {
    let curve = experiments::least_speed_curve(
        Engine::Reference,
        model(),
        &[10.0, 20.0, 30.0],
        5e-3,
        &|_| {},
    )
    .unwrap();
    let v: Vec<f64> = curve.iter().map(|c| c.1.unwrap()).collect();
    println!("least speeds at 10/20/30 deg: {v:?} m/s");
    assert!(v[1] > 0.9 * 2.5 && v[1] < 1.1 * 2.6, "{}", v[1]);
    assert!(v[0] > v[1] && v[2] > v[1], "{v:?}");
}

/// Rosellini et al. 2005: the first contact lasts about 32 ms at 3.5 m/s, 20/20 deg (within
/// 20 %), and about 1/U (at 5 m/s, 0.70 times as long, within 15 %).
#[test]
fn the_first_contact_lasts_as_measured() {
    let tau = |speed| {
        experiments::fly(
            Engine::Reference,
            &Shot::clanet(speed, 20.0, 20.0, 65.0),
            model(),
            0.8,
            1,
        )
        .unwrap()
        .first_contact_s
        .unwrap()
    };
    let (t35, t5) = (tau(3.5), tau(5.0));
    println!(
        "first contact {:.1} ms at 3.5 m/s, {:.1} ms at 5 m/s",
        1e3 * t35,
        1e3 * t5
    );
    assert!((t35 / 0.032 - 1.0).abs() < 0.2, "{t35}");
    assert!((t5 / t35 / 0.7 - 1.0).abs() < 0.15, "{}", t5 / t35);
}

/// Rosellini et al. 2005, Figs. 5 and 7: without spin (35/20 deg, 3.5 m/s) the disc tumbles
/// and does not skip; at 10 rev/s (20/20 deg) it still bounces; and at 65 rev/s its attitude
/// barely moves through the contact (the high-spin limit of Clanet et al.).
#[test]
fn spin_holds_the_attitude() {
    let fly = |alpha, spin| {
        experiments::fly(
            Engine::Reference,
            &Shot::clanet(3.5, 20.0, alpha, spin),
            model(),
            0.8,
            1,
        )
        .unwrap()
    };
    let (still, slow, fast) = (fly(35.0, 0.0), fly(20.0, 10.0), fly(20.0, 65.0));
    let deg = |b: &experiments::Bounce| b.first_swing.unwrap().to_degrees();
    println!(
        "attack swing in the first contact: {:.1} deg unspun ({} skips), {:.1} at 10 rev/s ({}), {:.1} at 65 rev/s ({})",
        deg(&still),
        still.skips,
        deg(&slow),
        slow.skips,
        deg(&fast),
        fast.skips
    );
    assert_eq!(still.skips, 0);
    assert!(deg(&still) > 10.0);
    assert!(slow.skips >= 1);
    assert!(fast.skips >= 1 && deg(&fast) < 5.0);
}

/// Clanet et al. 2004 at 3.5 m/s, attack 20 deg: an impact of 30 deg skips; 45 deg does not
/// (the measured domain ends at about 45 deg; the model's at 43.9 deg, docs/water.md).
#[test]
fn steep_impacts_do_not_skip() {
    let skips = |beta| {
        experiments::skips(
            Engine::Reference,
            &Shot::clanet(3.5, beta, 20.0, 65.0),
            model(),
        )
        .unwrap()
    };
    assert!(skips(30.0));
    assert!(!skips(45.0));
}

/// The reference's step is converged for these facts: halving it moves the least speed at
/// 20 deg by less than 5 mm/s.
#[test]
fn the_least_speed_is_converged_in_the_step() {
    let shot = Shot::clanet(3.5, 20.0, 20.0, 65.0);
    let a = experiments::least_speed(Engine::Reference, &shot, model(), (1.5, 4.0), 1e-3)
        .unwrap()
        .unwrap();
    // the same bisection on the reference at half the step
    let throw_at = |v: f64| Shot { speed: v, ..shot }.throw(model());
    let skips_half = |v: f64| {
        skipsim::reference::integrate_until(&throw_at(v), 0.5 * experiments::STEP, 0.8, 1)
            .unwrap()
            .skips
            >= 1
    };
    let (mut lo, mut hi) = (1.5, 4.0);
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if skips_half(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    assert!((a - hi).abs() < 5e-3, "{a} vs {hi}");
}

/// The co-simulation of the launcher system (the FMUs through the master, the launcher
/// scenario's event location) gives the reference's first contact to 2 % and its skips.
#[test]
fn the_cosimulation_agrees_with_the_reference() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let job = skipsim::run::job(&root.join("scenarios/launcher.toml"), &[]).unwrap();
    let shot = Shot::clanet(3.5, 20.0, 20.0, 65.0);
    let r = experiments::fly(Engine::Reference, &shot, model(), 0.8, 1).unwrap();
    let c = experiments::fly(Engine::CoSim(&job), &shot, model(), 0.8, 1).unwrap();
    let (tr, tc) = (r.first_contact_s.unwrap(), c.first_contact_s.unwrap());
    println!(
        "first contact: reference {:.2} ms, co-simulation {:.2} ms",
        1e3 * tr,
        1e3 * tc
    );
    assert!((tc / tr - 1.0).abs() < 0.02, "{tc} vs {tr}");
    assert_eq!(r.skips.min(1), c.skips.min(1));
}

/// Every fact of the table gets the reference's cell, matched by its id, and every id is
/// one fact's.
#[test]
fn every_fact_is_computed_once() {
    let c = experiments::compute(Engine::Reference, model(), &|_| {}).unwrap();
    let rows = experiments::table(&[&c]).unwrap();
    let mut ids: Vec<&str> = rows.iter().map(|r| r.id).collect();
    assert!(rows.iter().all(|r| r.model.len() == 1));
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), rows.len());
    assert_eq!(c.cells.len(), rows.len());
}
