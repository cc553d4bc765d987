//! The whole phase sequence on a perfect kinematic arm (issue 4's acceptance): approach, drag,
//! pre-grasp, grasp, lift, load-up, throw, release, idle; the release state meets the plan's
//! tolerances.

use models::{Arm, ArmModel, Scene, data_dir};
use nalgebra::Vector3;
use planner::double::KinematicArm;
use planner::kinematics::Kinematics;
use planner::machine::{Config, Machine, Phase};
use planner::throw::{ANGLE_TOL, HEIGHT_TOL, Request, SPEED_TOL};

struct Run {
    phases: Vec<(f64, Phase)>,
    machine: Machine,
    release: Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)>,
}

fn run(scene: &Scene, cfg: Config, stop: f64, perturb: impl Fn(f64, &mut KinematicArm)) -> Run {
    let q0 = scene.robot.q0;
    let mut m = Machine::new(scene, cfg.clone(), q0).expect("machine");
    let kin = Kinematics::new(Arm::load(scene, Some(cfg.model)).unwrap());
    let mut arm = KinematicArm::new(kin, scene, q0, m.commands().width);
    let mut phases = vec![];
    let mut release = None;
    let dt = cfg.dt;
    let mut t = 0.0;
    while t < stop {
        perturb(t, &mut arm);
        let cmd = *m.tick(t, &arm.inputs());
        if phases.last().map(|p: &(f64, Phase)| p.1) != Some(m.phase()) {
            phases.push((t, m.phase()));
        }
        let was_held = arm.held.is_some();
        arm.step(&cmd, dt);
        if was_held && arm.held.is_none() && release.is_none() && m.release_time.is_some() {
            release = Some((
                arm.rock.translation.vector,
                arm.rock_v,
                arm.rock.rotation * Vector3::z(),
            ));
        }
        if m.phase() == Phase::Idle {
            break;
        }
        t += dt;
    }
    Run {
        phases,
        machine: m,
        release,
    }
}

fn check_throw(model: ArmModel, speed: f64) {
    let scene = Scene::load(data_dir()).unwrap();
    let req = Request::new(0.5, speed, 20f64.to_radians());
    let cfg = Config::new(model, req.clone());
    let start = std::time::Instant::now();
    let r = run(&scene, cfg, 60.0, |_, _| {});
    for e in &r.machine.events {
        println!("  {:7.3} s  [{}] {}", e.time, e.phase.name(), e.message);
    }
    let order: Vec<Phase> = r.phases.iter().map(|p| p.1).collect();
    assert_eq!(order, Phase::SEQUENCE.to_vec(), "{model:?}");
    assert!(r.machine.failure.is_none());
    let (p, v, axis) = r.release.expect("released");
    let n = req.normal();
    let angle = axis.angle(&n).min(axis.angle(&-n));
    println!(
        "{model:?} {speed} m/s: release at {:.3} s, rock at z {:.4} m, v {:?} ({:.3} m/s), face {:.4} rad off; \
         {:.1} s simulated in {:.2} s",
        r.machine.release_time.unwrap(),
        p.z,
        v.as_slice(),
        v.norm(),
        angle,
        r.phases.last().unwrap().0,
        start.elapsed().as_secs_f64()
    );
    assert!((p.z - req.height).abs() <= HEIGHT_TOL, "height {}", p.z);
    assert!(
        (v - req.velocity()).norm() <= SPEED_TOL * req.speed,
        "velocity {v:?}"
    );
    assert!(angle <= ANGLE_TOL, "face angle {angle}");
}

#[test]
fn iiwa7_goes_through_every_phase_and_releases_as_planned() {
    check_throw(ArmModel::Iiwa7, 3.0);
}

#[test]
fn iiwa14_goes_through_every_phase_and_releases_as_planned() {
    check_throw(ArmModel::Iiwa14, 2.5);
}

/// The rock is knocked back to the table centre while the fingers close on it the first
/// time (or every time): the grasp is seen to fail, retried once (the rock is dragged to the
/// corner again), and after a second failure reported.
fn knock_away(times: usize) -> Run {
    let scene = Scene::load(data_dir()).unwrap();
    let cfg = Config::new(ArmModel::Iiwa7, Request::new(0.5, 2.0, 20f64.to_radians()));
    let corner = planner::task::Geometry::new(&scene).rock_target;
    let centre = scene.rock.position;
    let knocked = std::cell::Cell::new(0);
    run(&scene, cfg, 80.0, |_, arm| {
        let p = arm.rock.translation.vector;
        // fingers closing around the rock at the corner
        if knocked.get() < times
            && arm.held.is_none()
            && arm.width < 0.03
            && (p - corner).norm() < 1e-3
        {
            arm.rock.translation.vector = Vector3::from(centre);
            knocked.set(knocked.get() + 1);
        }
    })
}

#[test]
fn a_failed_grasp_is_retried_once() {
    let r = knock_away(1);
    for e in &r.machine.events {
        println!("  {:7.3} s  [{}] {}", e.time, e.phase.name(), e.message);
    }
    assert_eq!(r.machine.attempts, 1);
    assert!(r.machine.failure.is_none());
    assert!(
        r.machine
            .events
            .iter()
            .any(|e| e.message.contains("retrying"))
    );
    assert!(r.phases.iter().any(|p| p.1 == Phase::Released));
    assert_eq!(r.machine.phase(), Phase::Idle);
}

#[test]
fn a_second_failed_grasp_is_reported() {
    let r = knock_away(2);
    for e in &r.machine.events {
        println!("  {:7.3} s  [{}] {}", e.time, e.phase.name(), e.message);
    }
    assert_eq!(r.machine.attempts, 2);
    let reason = r.machine.failure.clone().expect("reported");
    assert!(reason.contains("closed on nothing"), "{reason}");
    assert!(!r.phases.iter().any(|p| p.1 == Phase::Throw));
    assert_eq!(r.machine.phase(), Phase::Idle);
}

/// An infeasible throw is planned as such: the largest feasible speed is reported, the rock is
/// picked and the arm stops at the load-up without throwing.
#[test]
fn an_infeasible_throw_is_refused_with_the_largest_feasible_speed() {
    let scene = Scene::load(data_dir()).unwrap();
    let cfg = Config::new(ArmModel::Iiwa7, Request::new(0.5, 8.0, 20f64.to_radians()));
    let r = run(&scene, cfg, 60.0, |_, _| {});
    let plan = &r.machine.plan;
    println!(
        "8 m/s requested: ok {}, largest feasible {:.2} m/s, reason {:?}",
        plan.ok, plan.max_speed, plan.reason
    );
    assert!(!plan.ok);
    assert!(plan.max_speed > 2.0 && plan.max_speed < 8.0);
    assert!(plan.reason.as_deref().unwrap().contains("largest feasible"));
    assert!(!r.phases.iter().any(|p| p.1 == Phase::Throw));
    assert!(r.release.is_none());
    assert_eq!(r.machine.phase(), Phase::Idle);
    assert!(r.machine.failure.is_none());
}

/// With `hold_at_load_up` the arm waits at the load-up posture; a new request re-plans the
/// throw there, and clearing the hold throws it: the sweep's branch point.
#[test]
fn a_held_load_up_takes_a_new_request_and_throws_it() {
    let scene = Scene::load(data_dir()).unwrap();
    let mut cfg = Config::new(ArmModel::Iiwa7, Request::new(0.5, 3.0, 20f64.to_radians()));
    cfg.hold_at_load_up = true;
    let q0 = scene.robot.q0;
    let mut m = Machine::new(&scene, cfg.clone(), q0).expect("machine");
    let kin = Kinematics::new(Arm::load(&scene, Some(cfg.model)).unwrap());
    let mut arm = KinematicArm::new(kin, &scene, q0, m.commands().width);
    let dt = cfg.dt;
    let mut t = 0.0;
    let mut held_since = None;
    let mut release = None;
    while t < 60.0 {
        let cmd = *m.tick(t, &arm.inputs());
        let was_held = arm.held.is_some();
        arm.step(&cmd, dt);
        if was_held && arm.held.is_none() && release.is_none() && m.release_time.is_some() {
            release = Some((arm.rock.translation.vector, arm.rock_v));
        }
        if m.loaded() && held_since.is_none() {
            held_since = Some(t);
        }
        if let Some(t0) = held_since
            && m.cfg.hold_at_load_up
            && t >= t0 + 1.0
        {
            // held for a second without throwing: still at the load-up
            assert_eq!(m.phase(), Phase::LoadUp);
            let mut new = m.cfg.throw.clone();
            new.speed = 4.0;
            new.height = 0.3;
            new.attack = 10f64.to_radians();
            m.retarget(t, &new.release()).expect("retarget");
            assert!(m.plan.ok, "{:?}", m.plan.reason);
            m.cfg.hold_at_load_up = false;
        }
        if m.phase() == Phase::Idle {
            break;
        }
        t += dt;
    }
    assert!(held_since.is_some(), "never held at the load-up");
    let (p, v) = release.expect("released");
    assert!(
        (v.norm() - 4.0).abs() < 4.0 * SPEED_TOL + 0.01,
        "speed {}",
        v.norm()
    );
    assert!((p.z - 0.3).abs() < HEIGHT_TOL + 0.002, "height {}", p.z);
    // after the throw started the request is refused
    let mut late = m.cfg.throw.clone();
    late.speed = 2.0;
    assert!(m.retarget(t, &late.release()).is_err());
}
