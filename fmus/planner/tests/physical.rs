//! The planner driving the physical arm of `fmus/arm` (rapier multibody, PD servo, contacts)
//! directly, without FMI: the pick (drag by the rim, face grasp at the corner) and the throw
//! must work with real contacts, and the rock must leave at the planned velocity.

mod common;

use arm::world::{self, Commands as ArmCommands, Servo};
use models::{Arm, ArmModel, N_JOINTS, Scene, data_dir};
use nalgebra::Vector3;
use planner::machine::{Machine, Phase};

struct Outcome {
    phases: Vec<Phase>,
    machine: Machine,
    /// Rock velocity once it is free of the fingers, and when.
    free: Option<(f64, Vector3<f64>)>,
    /// Largest |q - q_cmd| over the run (rad).
    tracking: f64,
}

fn pick_and_throw(model: ArmModel, speed: f64) -> Outcome {
    let mut phases: Vec<Phase> = vec![];
    let mut free = None;
    let mut tracking = 0.0f64;
    let machine = common::drive::pick_and_throw(model, speed, |tick| {
        let m = tick.machine;
        if phases.last() != Some(&m.phase()) {
            phases.push(m.phase());
        }
        if m.phase() != Phase::Idle {
            for j in 0..N_JOINTS {
                tracking = tracking.max((tick.inputs.q[j] - tick.commands.q[j]).abs());
            }
        }
        if m.release_time.is_some() && free.is_none() && !tick.world.rock_grasped() {
            free = Some((tick.t, tick.world.rock_state().2));
        }
    });
    Outcome {
        phases,
        machine,
        free,
        tracking,
    }
}

fn check(model: ArmModel, speed: f64) {
    let start = std::time::Instant::now();
    let o = pick_and_throw(model, speed);
    for e in &o.machine.events {
        println!("  {:7.3} s  [{}] {}", e.time, e.phase.name(), e.message);
    }
    assert!(o.machine.failure.is_none(), "{:?}", o.machine.failure);
    assert_eq!(o.phases, Phase::SEQUENCE.to_vec());
    let planned = o.machine.plan.solution.release_v;
    let (t_free, v) = o.free.expect("the rock left the gripper");
    let err = (v - planned).norm() / planned.norm();
    println!(
        "{model:?}: planned {:.3} m/s, rock free at {t_free:.3} s with {:?} ({:.3} m/s, {:.2} % off); \
         largest tracking error {:.4} rad; {:.1} s wall",
        planned.norm(),
        v.as_slice(),
        v.norm(),
        100.0 * err,
        o.tracking,
        start.elapsed().as_secs_f64()
    );
    assert!(
        err < 0.05,
        "release velocity {:.2} % off the plan",
        100.0 * err
    );
}

#[test]
fn iiwa7_picks_the_rock_and_throws_it_at_the_planned_velocity() {
    check(ArmModel::Iiwa7, 3.0);
}

#[test]
fn iiwa14_picks_the_rock_and_throws_it_at_the_planned_velocity() {
    check(ArmModel::Iiwa14, 2.5);
}

/// rapier's joint-space inertia matrix (the vendored multibody's, built over the Jacobians'
/// non-zero columns: vendor/rapier3d-f64/PATCHES.md) against the planner's independent
/// recursive Newton-Euler: column k of M(q) is the torque that accelerates joint k alone at
/// unit rate from rest without gravity, the fingers held. Over postures across the joint
/// ranges and finger openings, for both arms; the finger block is checked against the
/// fingers' own masses and armature, and M must be symmetric.
#[test]
fn simulator_mass_matrix_equals_inverse_dynamics() {
    use planner::kinematics::Kinematics;
    let scene = Scene::load(data_dir()).unwrap();
    for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
        let arm = Arm::load(&scene, Some(model)).unwrap();
        let kin = Kinematics::new(arm.clone());
        let mut worst = 0.0f64;
        let mut worst_inverse = 0.0f64;
        for k in 0..6 {
            // deterministic postures spread over the ranges (a fixed sequence, no RNG)
            let s = k as f64;
            let q: [f64; N_JOINTS] =
                std::array::from_fn(|j| 1.1 * ((1.7 * s + 0.9 * j as f64 + 0.3).sin()));
            let width = 0.01 + 0.018 * s;
            let mut w = world::build(&arm, &scene, &q, width, &world::Physics::default());
            // one step holding the posture, so that rapier has its bodies' world inertias
            let hold = ArmCommands::hold(q, width);
            w.step(
                &arm,
                &Servo::default(),
                &hold,
                &Vector3::zeros(),
                &Vector3::zeros(),
            );
            let m_sim = w.joint_space_inertia();
            // the explicit inverse the constraint rows use (a Cholesky inverse, the LU's
            // as fallback) is M's inverse: M M^-1 = I to 1e-12
            let identity = m_sim * w.joint_space_inverse_inertia();
            let off = (identity - nalgebra::SMatrix::<f64, 9, 9>::identity()).amax();
            assert!(
                off < 1e-12,
                "{model:?} posture {k}: |M M^-1 - I| = {off:.1e}"
            );
            worst_inverse = worst_inverse.max(off);
            // the posture rapier has now (the step moved it by a hair)
            let (q9, _) = w.coordinates();
            let q: [f64; N_JOINTS] = std::array::from_fn(|j| q9[j]);
            let fingers = [q9[7], q9[8]];
            let mut scale = 0.0f64;
            for r in 0..9 {
                for c in 0..9 {
                    scale = scale.max(m_sim[(r, c)].abs());
                }
            }
            for c in 0..N_JOINTS {
                let mut e = [0.0; N_JOINTS];
                e[c] = 1.0;
                let col = kin.inverse_dynamics(&q, &[0.0; N_JOINTS], &e, fingers, None, false);
                for r in 0..N_JOINTS {
                    let err = (m_sim[(r, c)] - col[r]).abs() / scale;
                    worst = worst.max(err);
                    assert!(
                        err < 1e-9,
                        "{model:?} posture {k}: M[{r}][{c}] = {} (rapier) vs {} (RNEA)",
                        m_sim[(r, c)],
                        col[r]
                    );
                }
            }
            // a finger along its own axis: its mass and armature; the two fingers, siblings
            // on the gripper, do not couple
            for (f, &j) in arm.finger_joints.iter().enumerate() {
                let joint = &arm.robot.joints[j];
                let own = arm.robot.links[joint.child].mass.mass + joint.armature;
                let err = (m_sim[(7 + f, 7 + f)] - own).abs() / own;
                assert!(
                    err < 1e-12,
                    "{model:?} finger {f}: {} vs {own}",
                    m_sim[(7 + f, 7 + f)]
                );
            }
            // (zero up to the rounding of recovering M from its LU factors)
            let coupling = m_sim[(7, 8)].abs() / scale;
            assert!(
                coupling < 1e-14,
                "{model:?}: the fingers couple ({coupling:e})"
            );
            for r in 0..9 {
                for c in 0..9 {
                    let err = (m_sim[(r, c)] - m_sim[(c, r)]).abs() / scale;
                    assert!(
                        err < 1e-12,
                        "{model:?} posture {k}: M not symmetric at ({r},{c})"
                    );
                }
            }
        }
        println!(
            "{model:?}: rapier's M(q) vs RNEA over 6 postures: largest difference {worst:.1e} of the largest entry; |M M^-1 - I| up to {worst_inverse:.1e}"
        );
    }
}

/// The planner's inverse dynamics against the simulator: the gravity torques equal the arm's
/// exact gravity compensation, and with the servo's gains at zero the feed-forward alone
/// (inverse dynamics without gravity, plus the servo's gravity compensation) drives rapier's
/// multibody along a commanded trajectory.
#[test]
fn inverse_dynamics_drives_the_simulated_arm_open_loop() {
    use planner::kinematics::Kinematics;
    let scene = Scene::load(data_dir()).unwrap();
    for model in [ArmModel::Iiwa7, ArmModel::Iiwa14] {
        let arm = Arm::load(&scene, Some(model)).unwrap();
        let kin = Kinematics::new(arm.clone());
        // lifted away from the table so that nothing touches
        let q0 = [0.0, -0.3, 0.2, 0.9, -0.3, 0.5, 0.1];
        let width = 0.06;
        let mut w = world::build(&arm, &scene, &q0, width, &world::Physics::with_step(2.5e-4));
        let g_sim = w.gravity_torques(&arm, &q0, [width / 2.0; 2]);
        let g_id = kin.inverse_dynamics(
            &q0,
            &[0.0; N_JOINTS],
            &[0.0; N_JOINTS],
            [width / 2.0; 2],
            None,
            true,
        );
        for j in 0..N_JOINTS {
            assert!(
                (g_sim[j] - g_id[j]).abs() < 1e-9 * g_sim[j].abs().max(1.0),
                "{model:?} joint {j}: {} vs {}",
                g_sim[j],
                g_id[j]
            );
        }
        // q(t) = q0 + A (1 - cos(w t)) for 0.3 s, open loop
        let amp = [0.3, 0.25, -0.3, 0.35, 0.4, -0.4, 0.5];
        let om = 6.0;
        let traj = |t: f64| {
            let mut q = [0.0; N_JOINTS];
            let mut qd = [0.0; N_JOINTS];
            let mut qdd = [0.0; N_JOINTS];
            for j in 0..N_JOINTS {
                q[j] = q0[j] + amp[j] * (1.0 - (om * t).cos());
                qd[j] = amp[j] * om * (om * t).sin();
                qdd[j] = amp[j] * om * om * (om * t).cos();
            }
            (q, qd, qdd)
        };
        let servo = Servo {
            kp: [0.0; N_JOINTS],
            kd: [0.0; N_JOINTS],
            limits: false,
            ..Servo::default()
        };
        let dt = 2.5e-4;
        let steps = 1200;
        let mut worst = 0.0f64;
        for i in 0..steps {
            let t = i as f64 * dt;
            // the torque for the middle of the step
            let (q, qd, qdd) = traj(t + 0.5 * dt);
            let tau = kin.inverse_dynamics(&q, &qd, &qdd, [width / 2.0; 2], None, false);
            let cmd = ArmCommands {
                q,
                qd,
                tau_ff: tau,
                width,
                spin: 0.0,
            };
            w.step(&arm, &servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
            let (q_sim, _) = w.coordinates();
            let (q_ref, ..) = traj(t + dt);
            for j in 0..N_JOINTS {
                worst = worst.max((q_sim[j] - q_ref[j]).abs());
            }
        }
        println!(
            "{model:?}: open loop on inverse dynamics for 0.3 s (joint speeds up to {:.1} rad/s): largest joint error {:.2e} rad",
            amp.iter().fold(0.0f64, |m, a| m.max(a.abs())) * om,
            worst
        );
        assert!(worst < 2e-3, "{model:?}: {worst}");
    }
}

/// The thrower (issue 17) in the physical loop: after the lift the planner turns the approach
/// up and opens the fingers to a cage 1 mm wider than the stone, the stone slides onto the V
/// (57 mm, the seat 30 mm behind the grasp point less the V's 0.5 mm clearance), is squeezed
/// again and thrown from there, released at the planned speed (within 2 %); the servo's
/// feed-forward carries the stone where it is seated, not where the pick held it.
#[test]
fn the_thrower_seats_the_stone_on_its_back_stop_and_throws_it() {
    let mut scene = models::Scene::load(models::data_dir()).unwrap();
    scene.gripper.hand = models::Hand::Thrower;
    let v = models::Hand::Thrower.back_stop().unwrap();
    let mut at_release = None;
    let mut carried = None;
    let m = common::drive::pick_and_throw_in(&scene, ArmModel::Iiwa7, 3.0, |tick| {
        if carried.is_none() && tick.machine.phase() == planner::machine::Phase::Throw {
            carried = tick.machine.payload().map(|p| p.com);
        }
        if at_release.is_none() && tick.machine.phase() == planner::machine::Phase::Released {
            let hand = tick.machine.kinematics().grasp_pose(&tick.inputs.q);
            at_release = Some((
                hand.inverse_transform_point(&tick.inputs.rock_p.into())
                    .coords,
                tick.inputs.rock_v.norm(),
            ));
        }
    });
    for e in &m.events {
        println!("{:.3} [{}] {}", e.time, e.phase.name(), e.message);
    }
    let seated = m
        .events
        .iter()
        .find(|e| e.message.starts_with("seated"))
        .expect("seated");
    println!("{}", seated.message);
    let (offset, speed) = at_release.expect("released");
    // the stone stayed seated through the throw (within 1 mm of where the V holds it)
    assert!((offset.y - (v.seat - v.clearance)).abs() < 1e-3, "{offset}");
    let planned = m.plan.solution.release_v.norm();
    assert!(
        ((speed - planned) / planned).abs() < 0.02,
        "{speed} vs {planned}"
    );
    let carried = carried.expect("a payload through the throw");
    assert!(
        (carried.y - (v.seat - v.clearance)).abs() < 1e-3,
        "the feed-forward's stone at {carried}"
    );
}

/// The thrower's spinner in the physical loop: a 10 rev/s request is the disc's to give (the
/// swing is planned without it); the planner spins the seated stone up after the squeeze and
/// the stone leaves the open hand with the planned spin about its upward face normal (within
/// 5 %, measured once it is free of the fingers), at the planned speed (within 2 %).
#[test]
fn the_throwers_spinner_gives_the_stone_the_requested_spin() {
    let mut scene = models::Scene::load(models::data_dir()).unwrap();
    scene.gripper.hand = models::Hand::Thrower;
    // the default scenario's stone (scenarios/default.toml): 55 g, 6 mm thick
    scene.rock.mass = 0.055;
    scene.rock.thickness = 0.006;
    let mut request = planner::throw::Request::new(0.5, 3.0, 20f64.to_radians());
    let want = 10.0 * std::f64::consts::TAU;
    request.spin = Some(want);
    let mut free = None;
    let mut disc = 0.0f64;
    let m = common::drive::pick_and_throw_for(&scene, ArmModel::Iiwa7, request, |tick| {
        disc = disc.max(tick.world.spin_rate().abs());
        if tick.machine.release_time.is_some() && free.is_none() && !tick.world.rock_grasped() {
            let (_, q, v, w) = tick.world.rock_state();
            free = Some((tick.t, q * Vector3::z(), v, w));
        }
    });
    for e in &m.events {
        println!("{:.3} [{}] {}", e.time, e.phase.name(), e.message);
    }
    assert!(m.failure.is_none(), "{:?}", m.failure);
    let (t, axis, v, w) = free.expect("the stone left the hand");
    let up = if axis.z >= 0.0 { axis } else { -axis };
    let spin = w.dot(&up);
    let planned_spin = m.planned_spin();
    let planned = m.plan.solution.release_v.norm();
    println!(
        "free at {t:.3} s: {:.3} m/s (planned {planned:.3}), spin {:.2} rev/s (planned {:.2}, asked {:.2}); disc up to {:.1} rad/s, the hand's own {:.2} rad/s",
        v.norm(),
        spin / std::f64::consts::TAU,
        planned_spin / std::f64::consts::TAU,
        want / std::f64::consts::TAU,
        disc,
        m.plan.solution.release_spin
    );
    assert!((planned_spin - want).abs() < 1e-9, "{planned_spin}");
    assert!((spin - want).abs() < 0.05 * want, "{spin} vs {want}");
    assert!(
        ((v.norm() - planned) / planned).abs() < 0.02,
        "{} vs {planned}",
        v.norm()
    );
}
