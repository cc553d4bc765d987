#![allow(clippy::needless_range_loop)] // joint i of parallel arrays
use crate::swing::{rock_in_grasp, swing};
use crate::world::*;
use models::{Arm, N_JOINTS, Scene, data_dir};
use nalgebra::Vector3;

fn setup() -> (Arm, Scene) {
    let scene = Scene::load(data_dir()).unwrap();
    let arm = Arm::load(&scene, None).unwrap();
    (arm, scene)
}

#[test]
fn rapier_links_match_the_models_kinematics() {
    let (arm, scene) = setup();
    let q0 = scene.robot.q0;
    let w = build(&arm, &scene, &q0, 0.04, &Physics::with_step(1e-3));
    let (q, _) = w.coordinates();
    for i in 0..N_JOINTS {
        assert!(
            (q[i] - q0[i]).abs() < 1e-12,
            "joint {i}: {} vs {}",
            q[i],
            q0[i]
        );
    }
    assert!((q[7] - 0.02).abs() < 1e-12 && (q[8] - 0.02).abs() < 1e-12);
    let expect = arm.link_poses(&q0, [0.02, 0.02]);
    for (l, pose) in expect.iter().enumerate() {
        let got = w.link_pose(l);
        assert!(
            (got.translation.vector - pose.translation.vector).norm() < 1e-9
                && got.rotation.angle_to(&pose.rotation) < 1e-9,
            "link {}",
            arm.robot.links[l].name
        );
    }
}

#[test]
fn holds_q0_for_five_seconds_within_a_milliradian() {
    let (arm, scene) = setup();
    let q0 = scene.robot.q0;
    let dt = 1e-3;
    let mut w = build(&arm, &scene, &q0, 0.08, &Physics::with_step(dt));
    let servo = Servo::default();
    let cmd = Commands::hold(q0, 0.08);
    let mut worst = 0.0f64;
    for _ in 0..5000 {
        w.step(&arm, &servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
        let s = w.arm_state();
        for i in 0..N_JOINTS {
            worst = worst.max((s.q[i] - q0[i]).abs());
        }
    }
    println!("worst joint error holding q0 for 5 s: {worst:.3e} rad");
    assert!(worst < 1e-3, "worst {worst}");
}

#[test]
fn gravity_torques_from_rapiers_poses_equal_the_models_trees() {
    // the servo's per-step version against the forward-kinematics one, at postures away
    // from q0 and with the fingers apart
    let (arm, scene) = setup();
    for q in [
        scene.robot.q0,
        [0.3, -0.7, 0.5, 1.2, -0.4, 0.9, 0.2],
        [-1.0, 0.4, -0.8, -1.6, 1.1, -0.5, 2.0],
    ] {
        let width = 0.05;
        let w = build(&arm, &scene, &q, width, &Physics::default());
        let fk = w.gravity_torques(&arm, &q, [width / 2.0; 2]);
        let now = w.gravity_torques_now(&arm);
        for i in 0..9 {
            assert!(
                (fk[i] - now[i]).abs() < 1e-9 * fk[i].abs().max(1.0),
                "joint {i}: {} vs {}",
                fk[i],
                now[i]
            );
        }
    }
}

#[test]
fn without_servo_the_arm_falls_and_gravity_compensation_alone_holds_it() {
    let (arm, scene) = setup();
    let q0 = scene.robot.q0;
    let cmd = Commands::hold(q0, 0.08);
    // largest joint motion away from q0 after 0.3 s with this servo
    let motion = |servo: &Servo| {
        let mut w = build(&arm, &scene, &q0, 0.08, &Physics::with_step(1e-3));
        for _ in 0..300 {
            w.step(&arm, servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
        }
        let s = w.arm_state();
        (0..N_JOINTS)
            .map(|i| (s.q[i] - q0[i]).abs())
            .fold(0.0, f64::max)
    };
    let limp = Servo {
        kp: [0.0; N_JOINTS],
        kd: [0.0; N_JOINTS],
        gravity_compensation: false,
        ..Servo::default()
    };
    let sag = motion(&limp);
    println!("limp arm after 0.3 s: largest joint motion {sag:.3} rad");
    assert!(
        sag > 0.05,
        "the arm must fall without a servo (moved {sag})"
    );
    // gravity compensation alone (no PD) holds it still
    let comp = Servo {
        kp: [0.0; N_JOINTS],
        kd: [0.0; N_JOINTS],
        ..Servo::default()
    };
    let drift = motion(&comp);
    println!("gravity compensation only after 0.3 s: drift {drift:.3e} rad");
    assert!(drift < 1e-3, "drift {drift}");
}

/// All seven joints follow 0.5 Hz sines at 80 % of their velocity limits (amplitudes capped
/// to stay inside the position limits), PD + gravity compensation only, no feed-forward. The
/// RMS error is taken over the last two periods (the first seconds include the start, where the
/// commanded velocity jumps from rest to its peak).
fn track_sines(arm: &Arm, scene: &Scene, servo: &Servo) -> ([f64; N_JOINTS], [f64; N_JOINTS], f64) {
    let q0 = scene.robot.q0;
    let dt = 1e-3;
    let mut w = build(arm, scene, &q0, 0.08, &Physics::with_step(dt));
    let limits = arm.arm_limits();
    let omega = std::f64::consts::PI; // 0.5 Hz
    let amp: [f64; N_JOINTS] = std::array::from_fn(|i| {
        let room = (limits[i].upper - q0[i]).min(q0[i] - limits[i].lower) - 0.05;
        (0.8 * limits[i].velocity / omega).min(room)
    });
    let mut sq = [0.0; N_JOINTS];
    let mut worst_tau_ratio = 0.0f64;
    let n = 8000;
    let mut samples = 0;
    for k in 0..n {
        let t = k as f64 * dt;
        let cmd = Commands {
            q: std::array::from_fn(|i| q0[i] + amp[i] * (omega * t).sin()),
            qd: std::array::from_fn(|i| amp[i] * omega * (omega * t).cos()),
            tau_ff: [0.0; N_JOINTS],
            width: 0.08,
            spin: 0.0,
        };
        w.step(arm, servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
        let s = w.arm_state();
        let t1 = t + dt;
        for i in 0..N_JOINTS {
            worst_tau_ratio = worst_tau_ratio.max(s.tau[i].abs() / limits[i].effort);
        }
        if k >= n / 2 {
            samples += 1;
            for i in 0..N_JOINTS {
                let e = s.q[i] - (q0[i] + amp[i] * (omega * t1).sin());
                sq[i] += e * e;
            }
        }
    }
    (
        std::array::from_fn(|i| (sq[i] / samples as f64).sqrt()),
        amp,
        worst_tau_ratio,
    )
}

#[test]
fn tracks_half_hertz_sines_within_five_milliradians_rms() {
    let (arm, scene) = setup();
    let (rms, amp, tau_ratio) = track_sines(&arm, &scene, &Servo::default());
    println!(
        "0.5 Hz sine tracking, amplitudes {amp:.3?} rad: RMS error per joint {:?} rad; largest |tau|/effort {tau_ratio:.3}",
        rms.map(|e| format!("{e:.2e}"))
    );
    for i in 0..N_JOINTS {
        assert!(rms[i] < 5e-3, "joint {}: RMS {}", i + 1, rms[i]);
    }
    assert!(
        tau_ratio <= 1.0 + 1e-12,
        "torques stay within the published efforts"
    );
}

#[test]
fn with_limits_enforced_torques_never_exceed_the_efforts() {
    // Stiff gains that ask for far more torque than the motors have: the applied torques
    // saturate at the published efforts, never beyond.
    let (arm, scene) = setup();
    let stiff = Servo {
        kp: [1e6; N_JOINTS],
        kd: [1e4; N_JOINTS],
        ..Servo::default()
    };
    let (_, _, ratio) = track_sines(&arm, &scene, &stiff);
    println!("stiff gains: largest |tau|/effort {ratio:.6}");
    assert!(ratio > 0.999 && ratio <= 1.0 + 1e-12, "{ratio}");
}

#[test]
fn the_rock_rests_on_the_table() {
    let (arm, scene) = setup();
    let q0 = scene.robot.q0;
    let mut w = build(&arm, &scene, &q0, 0.08, &Physics::with_step(1e-3));
    let cmd = Commands::hold(q0, 0.08);
    let start = w.bodies[w.rock].translation();
    for _ in 0..2000 {
        w.step(
            &arm,
            &Servo::default(),
            &cmd,
            &Vector3::zeros(),
            &Vector3::zeros(),
        );
    }
    let end = w.bodies[w.rock].translation();
    let drop = start.z - end.z;
    println!(
        "rock on the table after 2 s: moved {:.3e} m (sank {drop:.3e} m)",
        (end - start).length()
    );
    assert!((end - start).length() < 1e-3, "{start:?} -> {end:?}");
    assert!(!w.rock_grasped());
    // the table alone carries it: one contact pair, whose impulse per step is the weight's
    let pairs: Vec<_> = w
        .contacts()
        .into_iter()
        .filter(|(a, b, _)| *a == w.rock_collider || *b == w.rock_collider)
        .collect();
    assert_eq!(pairs.len(), 1, "{pairs:?}");
    let weight = scene.rock.mass * 9.81;
    let force = pairs[0].2 / 1e-3;
    println!("contact force {force:.4} N for a weight of {weight:.4} N");
    assert!(
        (force - weight).abs() < 0.02 * weight,
        "{force} vs {weight}"
    );
}

#[test]
fn grasp_survives_four_metre_per_second_swings_and_releases_at_the_hand_speed() {
    // at the FMU's default physics: two swings forward and back holding the rock (3.6 s),
    // then the release at the peak of a third
    let (arm, scene) = setup();
    let s = swing(&arm, &scene, &Physics::default(), 2);
    println!("swing at the default physics: {s}");
    assert!(
        s.peak_speed >= 4.0,
        "the swing reaches 4 m/s ({})",
        s.peak_speed
    );
    assert!(s.slip < 1e-3, "slip along the pads {}", s.slip);
    assert!(s.shift < 0.5e-3, "shift between the pads {}", s.shift);
    assert!(
        s.release_error < 0.01,
        "release velocity off by {}",
        s.release_error
    );
}

#[test]
fn velocity_level_friction_drifts_along_the_pads_in_proportion_to_the_step() {
    // The drift the pads' anchors remove (GraspFriction): without them the rock creeps
    // towards the fingertips by about a dt^2 per step, so the swing's total is first order
    // in the step. MuJoCo gives the same figures (scripts/bench-arm-vs-mujoco.py).
    let (arm, scene) = setup();
    let slip = |step: f64| {
        let physics = Physics {
            step,
            anchored_friction: false,
            ..Physics::default()
        };
        let s = swing(&arm, &scene, &physics, 1);
        println!("velocity-level friction, step {step:e} s: {s}");
        s
    };
    let (coarse, fine) = (slip(1e-3), slip(5e-4));
    assert!(coarse.slip > 4e-3, "drift at 1 ms {}", coarse.slip);
    let ratio = coarse.slip / fine.slip;
    assert!(
        (ratio - 2.0).abs() < 0.3,
        "first order in the step: ratio {ratio}"
    );
    // the anchors hold the rock at the coarse step
    let anchored = swing(&arm, &scene, &Physics::with_step(1e-3), 1);
    assert!(
        anchored.slip < 0.1 * coarse.slip,
        "anchored {}",
        anchored.slip
    );
}

/// The rock squeezed at q0 (gripper pointing down: gravity along the pads, towards the
/// fingertips), then the grip force set to `force`: the rock's displacement along the pads,
/// sampled every step for `duration`.
fn slide_under_gravity(physics: &Physics, force: f64, duration: f64) -> Vec<(f64, f64)> {
    let (arm, scene) = setup();
    let q = scene.robot.q0;
    let mut servo = Servo::default();
    let mut w = crate::swing::grasped_world(&arm, &scene, &q, physics, &servo);
    let hold = Commands::hold(q, 0.0);
    let grasp = w.link_pose(arm.grasp_link) * arm.grasp_offset;
    let down = grasp.inverse_transform_vector(&Vector3::new(0.0, 0.0, -1.0));
    assert!(down.y > 0.999, "gravity along the pads ({down:?})");
    let start = rock_in_grasp(&w, &arm).y;
    servo.force_limit = force;
    let mut out = Vec::new();
    for k in 0..(duration / physics.step).round() as usize {
        w.step(&arm, &servo, &hold, &Vector3::zeros(), &Vector3::zeros());
        out.push((
            (k + 1) as f64 * physics.step,
            rock_in_grasp(&w, &arm).y - start,
        ));
    }
    out
}

/// Least-squares acceleration of y(t) = c0 + c1 t + a t^2 / 2.
fn fitted_acceleration(samples: &[(f64, f64)]) -> f64 {
    let mut m = nalgebra::Matrix3::zeros();
    let mut r = Vector3::zeros();
    for (t, y) in samples {
        let phi = Vector3::new(1.0, *t, 0.5 * t * t);
        m += phi * phi.transpose();
        r += phi * *y;
    }
    m.lu().solve(&r).expect("well posed").z
}

#[test]
fn a_weak_grip_slides_at_the_rate_coulomb_friction_gives_and_a_firm_one_holds() {
    // Two pads at friction mu (rock and finger 1.0, averaged) squeezing with force F hold
    // at most 2 mu F along the pads: below m g the rock slides down with a = g - 2 mu F / m.
    // The anchors of the static friction must not change that (they are not a weld).
    let (_, scene) = setup();
    let m = scene.rock.mass;
    let mu = 1.0;
    let g = 9.81;
    for anchored in [true, false] {
        let physics = Physics {
            anchored_friction: anchored,
            ..Physics::default()
        };
        let weak = 0.5;
        let samples = slide_under_gravity(&physics, weak, 0.08);
        // after the fingers have eased to the new force
        let a = fitted_acceleration(&samples[samples.len() / 4..]);
        let expected = g - 2.0 * mu * weak / m;
        println!(
            "anchored {anchored}: grip {weak} N: {a:.3} m/s^2 along the pads vs {expected:.3}"
        );
        assert!(
            (a - expected).abs() < 0.05 * expected,
            "sliding at {a} m/s^2, Coulomb says {expected}"
        );
        // twice the force that holds the weight: at rest in the pads
        let firm = m * g / (2.0 * mu) * 2.0;
        let held = slide_under_gravity(&physics, firm, 0.5);
        let creep = held.last().expect("samples").1.abs();
        println!(
            "anchored {anchored}: grip {firm:.2} N: {:.4} mm in 0.5 s",
            creep * 1e3
        );
        assert!(creep < 0.05e-3, "a held rock moved {creep} m");
    }
}

#[test]
fn joint_stops_hold_the_published_position_limits_unless_turned_off() {
    // command joint 4 far past its limit (2.09 rad) with gravity compensation only
    let (arm, scene) = setup();
    let q0 = scene.robot.q0;
    let upper = arm.arm_limits()[3].upper;
    let run = |on: bool| {
        let mut w = build(&arm, &scene, &q0, 0.08, &Physics::with_step(1e-3));
        w.set_arm_position_limits(&arm, on);
        let mut q = q0;
        q[3] = upper + 1.0;
        let cmd = Commands::hold(q, 0.08);
        let mut max_q = f64::MIN;
        for _ in 0..2000 {
            w.step(
                &arm,
                &Servo::default(),
                &cmd,
                &Vector3::zeros(),
                &Vector3::zeros(),
            );
            max_q = max_q.max(w.arm_state().q[3]);
        }
        max_q
    };
    let limited = run(true);
    let free = run(false);
    println!(
        "joint 4 commanded to {:.3}: with stops {limited:.4}, without {free:.4} (limit {upper:.4})",
        upper + 1.0
    );
    // rapier's joint stops are stiff constraints, not exact: 110 N m pushing gives ~13 mrad
    assert!(limited < upper + 0.02, "{limited}");
    assert!(free > upper + 0.5, "{free}");
}

/// The arm at the swing's start posture holding the default rock seated on the thrower's V
/// (its centre `BackStop::seat` from the grasp point), squeezed with `grip` N,
/// then pushed for 0.3 s by `load` N in the rock's plane at `angle` from the approach axis
/// back into the hand (towards grasp -y, turned towards grasp -z). Returns the rock centre's
/// largest displacement in the grasp frame (m).
fn pushed_back(hand: models::Hand, grip: f64, load: f64, angle: f64) -> f64 {
    let mut scene = Scene::load(data_dir()).unwrap();
    scene.gripper.hand = hand;
    let arm = Arm::load(&scene, None).unwrap();
    let seat = models::Hand::Thrower.back_stop().unwrap().seat;
    let q = crate::swing::SWING_START;
    let physics = Physics::default();
    let servo = Servo {
        force_limit: grip,
        ..Servo::default()
    };
    let mut w = build(&arm, &scene, &q, scene.rock.thickness + 0.002, &physics);
    w.place_rock_ahead(&arm, seat);
    let mut cmd = Commands::hold(q, 0.0);
    let zero = Vector3::zeros();
    for _ in 0..300 {
        w.step(&arm, &servo, &cmd, &zero, &zero);
    }
    assert!(w.rock_grasped());
    let start = rock_in_grasp(&w, &arm);
    let grasp = w.link_pose(arm.grasp_link) * arm.grasp_offset;
    let push = grasp.rotation * Vector3::new(0.0, -angle.cos(), -angle.sin()) * load;
    // the arm holds its posture against the load through the rock
    cmd.q = w.arm_state().q;
    let mut worst = 0.0f64;
    for _ in 0..300 {
        w.step(&arm, &servo, &cmd, &push, &zero);
        worst = worst.max((rock_in_grasp(&w, &arm) - start).norm());
    }
    worst
}

#[test]
fn the_throwers_back_stop_holds_loads_inside_its_half_angle_that_the_pads_cannot() {
    // The stone seated where the thrower's V holds it (its centre 30 mm behind the grasp
    // point), pushed back into the hand by 60 N against a 5 N grip (the pads hold 2 x 1.0 x
    // 5 = 10 N). Straight back, the WSG 50 lets it slide onto its flat palm, the gap in closed
    // form (the stone's near rim at 110 - 30 - 35 = 45 mm from the body's origin, the palm at
    // 36.25 mm, half the body box's 72.5 mm): 8.75 mm; the thrower's V holds it within its 0.5 mm clearance and the
    // contacts' softness. At 20 deg the stone rolls off the WSG's flat palm; the V holds it,
    // as it holds any load through the centre between its faces' normals (+-25 deg, closed
    // form: no friction needed). At 40 deg it rolls out along one face of the V too (the
    // faces' friction cannot stop a disc rolling; only the pads' grip torque resists it,
    // little at 5 N).
    let deg = |d: f64| d.to_radians();
    let slid = |hand, angle| pushed_back(hand, 5.0, 60.0, deg(angle));
    let both = |angle: f64| {
        let (wsg, thrower) = (
            slid(models::Hand::Wsg50, angle),
            slid(models::Hand::Thrower, angle),
        );
        println!(
            "pushed back at {angle} deg: WSG 50 {:.2} mm, thrower {:.2} mm",
            wsg * 1e3,
            thrower * 1e3
        );
        assert!(thrower < 1.5e-3, "the V holds it: {thrower}");
        wsg
    };
    let wsg = both(0.0);
    let scene = Scene::load(data_dir()).unwrap();
    let v = models::Hand::Thrower.back_stop().unwrap();
    let gap = scene.gripper.grasp_xyz[1] + v.seat - v.radius - 0.03625;
    assert!(
        (wsg - gap).abs() < 0.5e-3,
        "onto the WSG 50's palm: {wsg} vs {gap}"
    );
    let wsg = both(20.0);
    assert!(wsg > 0.02, "it rolls off the flat palm: {wsg}");
    let outside = slid(models::Hand::Thrower, 40.0);
    println!("thrower at 40 deg {:.1} mm", outside * 1e3);
    assert!(
        outside > 0.02,
        "outside the V's half-angle it rolls out: {outside}"
    );
}

/// How the grip lets go of the stone to seat it.
#[derive(Clone, Copy)]
enum Letting {
    /// The grip force limit relaxed to this (N), the fingers still commanded shut.
    Relaxed(f64),
    /// The spinner's discs opened to the stone's thickness plus this (m), as the planner's
    /// seating.
    Cage(f64),
}

/// The arm straight up (q = 0: the approach points up) holding the default rock as the corner
/// pick holds it, its centre 27 mm ahead of the grasp point, squeezed with 40 N; then let go
/// of for 0.6 s and squeezed again: the rock's centre in the grasp frame before and after (m).
fn seated_by_gravity(letting: Letting) -> (Vector3<f64>, Vector3<f64>) {
    let (w, arm, before, _) = seat(letting);
    (before, rock_in_grasp(&w, &arm))
}

/// [`seated_by_gravity`]'s world after the squeeze, its arm, the rock in the grasp frame
/// before the letting go and the commands that hold the arm.
fn seat(letting: Letting) -> (World, Arm, Vector3<f64>, Commands) {
    let mut scene = Scene::load(data_dir()).unwrap();
    scene.gripper.hand = models::Hand::Thrower;
    let arm = Arm::load(&scene, None).unwrap();
    let q = [0.0; N_JOINTS];
    assert!(
        (arm.approach(&q) - Vector3::z()).norm() < 1e-9,
        "pointing up"
    );
    let physics = Physics::default();
    let mut servo = Servo {
        force_limit: 40.0,
        ..Servo::default()
    };
    let mut w = build(&arm, &scene, &q, scene.rock.thickness + 0.002, &physics);
    w.place_rock_ahead(&arm, 0.027);
    let mut cmd = Commands::hold(q, 0.0);
    let zero = Vector3::zeros();
    let run = |w: &mut World, servo: &Servo, cmd: &Commands, steps: usize| {
        for _ in 0..steps {
            w.step(&arm, servo, cmd, &zero, &zero);
        }
    };
    run(&mut w, &servo, &cmd, 300);
    let before = rock_in_grasp(&w, &arm);
    let mut letting_go = cmd;
    match letting {
        Letting::Relaxed(grip) => servo.force_limit = grip,
        Letting::Cage(gap) => {
            let proud = models::Hand::Thrower.spinner().unwrap().proud;
            letting_go.width = scene.rock.thickness + 2.0 * proud + gap;
        }
    }
    run(&mut w, &servo, &letting_go, 600);
    servo.force_limit = 40.0;
    cmd.width = 0.0;
    for k in 0..40 {
        run(&mut w, &servo, &cmd, 5);
        let g = w.link_pose(arm.grasp_link) * arm.grasp_offset;
        let (_, rq, _, _) = w.rock_state();
        eprintln!(
            "{k} {:?} width {:.2}mm axis.x {:.4} spin {:.2} idler {:.2}",
            rock_in_grasp(&w, &arm) * 1e3,
            w.arm_state().width * 1e3,
            (g.rotation.inverse() * rq * Vector3::z()).x,
            w.spin_rate(),
            w.idler_rate()
        );
    }
    assert!(
        w.rock_grasped(),
        "not grasped: {:?}, width {:.2} mm",
        rock_in_grasp(&w, &arm) * 1e3,
        w.arm_state().width * 1e3
    );
    (w, arm, before, cmd)
}

#[test]
fn the_spinner_spins_the_seated_stone_up_at_its_torque_limit_and_holds_the_speed() {
    // The scene's puck (0.25 kg, 35 mm: axial inertia m r^2 / 2) seated on the V, pointing
    // up, squeezed between the spinner's discs, and the disc commanded to 100 rad/s: the
    // drive runs at its torque limit until near the speed, so the disc, its rotor, the stone
    // and the idler with its hub accelerate together (the discs' static friction carries the
    // stone) at (tau_max - drag) / I_total, the drag being the V's rollers' friction under the
    // part of the stone's weight the V carries: between all of it (each face's normal force
    // m g / (2 cos 25 deg), friction 0.05, at the rim) and none (the discs' static friction,
    // 80 N of it under the 40 N squeeze, may carry the 2.5 N weight alone: which share is the
    // V's is statically indeterminate); then the PI holds the speed. Both bounds computed
    // here; tolerance 2 % beyond them on the acceleration while the drive is at its limit
    // (measured from 10 to 60 rad/s, 84 ms, so that the 1 ms steps count for 1 %), 1 % on the
    // speed held after 2 s (the PI's integral, wound up against the drag while it spun up,
    // overshoots by up to 2 % and settles within about 1.5 s).
    let (mut w, arm, _, mut cmd) = seat(Letting::Cage(1e-3));
    let scene = Scene::load(data_dir()).unwrap();
    let r = &scene.rock;
    let v = models::Hand::Thrower.back_stop().unwrap();
    let sp = arm.spinner.unwrap();
    let (driven, idler) = (&arm.robot.joints[sp.driven], &arm.robot.joints[sp.idler]);
    let disc = |j: &models::Joint| j.armature + arm.robot.links[j.child].mass.inertia[(0, 0)];
    let inertia = 0.5 * r.mass * r.radius * r.radius + disc(driven) + disc(idler);
    let drag = v.friction * r.mass * 9.81 / v.half_angle.cos() * r.radius;
    let tau_max = driven.limits.effort;
    let (accel, free) = ((tau_max - drag) / inertia, tau_max / inertia);
    let servo = Servo {
        force_limit: 40.0,
        ..Servo::default()
    };
    cmd.spin = 100.0;
    let zero = Vector3::zeros();
    let dt = Physics::default().step;
    let (mut at10, mut at60, mut peak) = (None, None, 0.0f64);
    for k in 0..2000 {
        w.step(&arm, &servo, &cmd, &zero, &zero);
        let s = w.arm_state();
        peak = peak.max(s.spin_torque.abs());
        let t = (k + 1) as f64 * dt;
        if at10.is_none() && s.spin >= 10.0 {
            at10 = Some(t);
        }
        if at60.is_none() && s.spin >= 60.0 {
            assert_eq!(s.spin_torque, tau_max, "at its limit up to 60 rad/s");
            at60 = Some(t);
        }
    }
    let measured = 50.0 / (at60.expect("60 rad/s") - at10.expect("10 rad/s"));
    let g = w.link_pose(arm.grasp_link) * arm.grasp_offset;
    let (_, rq, _, rw) = w.rock_state();
    let axis = rq * Vector3::z();
    let stone_spin =
        rw.dot(&(g.rotation * Vector3::x())) * axis.dot(&(g.rotation * Vector3::x())).signum();
    let s = w.arm_state();
    let seated = rock_in_grasp(&w, &arm);
    println!(
        "spin-up {:.0} rad/s^2 (closed form {:.0} to {:.0}); after 2 s: disc {:.2}, stone {:.2}, idler {:.2} rad/s, torque {:.4} N m (peak {:.4}), stone at {:.1} mm",
        measured,
        accel,
        free,
        s.spin,
        stone_spin,
        w.idler_rate(),
        s.spin_torque,
        peak,
        seated.y * 1e3
    );
    assert!(
        measured > 0.98 * accel && measured < 1.02 * free,
        "{measured} vs {accel} to {free}"
    );
    assert!(peak <= tau_max + 1e-12, "{peak}");
    assert!((s.spin - 100.0).abs() < 1.0, "{}", s.spin);
    assert!((stone_spin - 100.0).abs() < 1.0, "{stone_spin}");
    assert!((w.idler_rate() - 100.0).abs() < 1.0, "{}", w.idler_rate());
    // still seated and held, turning on the V
    assert!(w.rock_grasped());
    assert!((seated.y - (v.seat - v.clearance)).abs() < 1e-3, "{seated}");
    // the speed loop's steady torque: no more than the rollers' drag (the stone, held by the
    // discs, bears on the V with less than its weight)
    assert!(
        s.spin_torque.abs() < 1.2 * drag,
        "{} vs {drag}",
        s.spin_torque
    );
}

#[test]
fn the_thrower_seats_the_stone_by_gravity_in_a_cage_not_in_a_relaxed_grip() {
    // Pointing up, the stone slides down the pads when their friction 2 mu F falls below its
    // weight m g (closed form: F < 0.25 x 9.81 / 2 = 1.23 N with friction 1); above it it
    // stays where the pick put it. Below it, it slides until its rim meets the spinner's
    // discs, 1 mm proud of the pads, and stops there: hence the cage the planner seats it in
    // (the discs 1 mm further apart than the stone is thick), in which it slides 57 mm onto the
    // V, where it rests 0.5 mm (the V's clearance) nearer the palm than the seat the V is
    // posed for.
    let scene = Scene::load(data_dir()).unwrap();
    let v = models::Hand::Thrower.back_stop().unwrap();
    let threshold = scene.rock.mass * 9.81 / 2.0;
    let (before, stopped) = seated_by_gravity(Letting::Relaxed(0.8 * threshold));
    println!(
        "grip {:.2} N: from {:.1} to {:.1} mm along the approach",
        0.8 * threshold,
        before.y * 1e3,
        stopped.y * 1e3
    );
    assert!((before.y - 0.027).abs() < 0.5e-3, "{before}");
    // slid, and stopped with its rim (35 mm from its centre) on the discs' far edge, their
    // radius beyond the seat
    let disc_edge = v.seat + models::Hand::Thrower.spinner().unwrap().radius;
    assert!((stopped.y - v.radius - disc_edge).abs() < 1e-3, "{stopped}");
    let (before, seated) = seated_by_gravity(Letting::Cage(1e-3));
    println!(
        "cage 1 mm: from {:.1} to {:.1} mm along the approach",
        before.y * 1e3,
        seated.y * 1e3
    );
    assert!((before.y - 0.027).abs() < 0.5e-3, "{before}");
    let want = v.seat - v.clearance;
    assert!((seated.y - want).abs() < 0.5e-3, "{seated} vs {want}");
    assert!(
        seated.x.abs() < 0.5e-3 && seated.z.abs() < 0.5e-3,
        "{seated}"
    );
    // (at 1.25 times the threshold it stays too, but as an inverted pendulum on a 16 mm lens
    // of pad, held up only by the pads' torsional friction, which a gram's change in the hand
    // was enough to tip over sideways: 1.5 times)
    let (_, kept) = seated_by_gravity(Letting::Relaxed(1.5 * threshold));
    println!(
        "grip {:.2} N: stays at {:.1} mm",
        1.5 * threshold,
        kept.y * 1e3
    );
    assert!((kept.y - 0.027).abs() < 1e-3, "{kept}");
}

/// The full scene's stone in free flight for 0.3 s at physics step `dt`, released 2 m from
/// the arm and 3 m up, spinning at 20 rev/s about its axis and tumbling at 3 rad/s: the largest
/// relative change of its angular momentum R I R^T w (world frame) and of its spin about its
/// axis, both constant in closed form (only gravity acts, no torque about the centre of mass;
/// a symmetric top keeps its axial spin).
fn free_flight_drift(dt: f64) -> (f64, f64) {
    let (arm, scene) = setup();
    let mut w = build(&arm, &scene, &scene.robot.q0, 0.08, &Physics::with_step(dt));
    let r = &scene.rock;
    let axial = 0.5 * r.mass * r.radius * r.radius;
    let transverse = r.mass * (3.0 * r.radius * r.radius + r.thickness * r.thickness) / 12.0;
    let inertia = nalgebra::Matrix3::from_diagonal(&Vector3::new(transverse, transverse, axial));
    let tilt = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1);
    let omega = tilt * Vector3::new(3.0, 0.0, 20.0 * std::f64::consts::TAU);
    w.set_rock_state(
        &Vector3::new(2.0, 0.0, 3.0),
        &tilt,
        &Vector3::zeros(),
        &omega,
    );
    let momentum = |w: &World| {
        let (_, q, _, omega) = w.rock_state();
        let rot = q.to_rotation_matrix();
        let l = rot.matrix() * inertia * rot.matrix().transpose() * omega;
        (l, omega.dot(&(q * Vector3::z())))
    };
    let (l0, spin0) = momentum(&w);
    let servo = Servo::default();
    let hold = Commands::hold(scene.robot.q0, 0.08);
    let zero = Vector3::zeros();
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..(0.3 / dt).round() as usize {
        w.step(&arm, &servo, &hold, &zero, &zero);
        let (l, spin) = momentum(&w);
        worst.0 = worst.0.max((l - l0).norm() / l0.norm());
        worst.1 = worst.1.max((spin - spin0).abs() / spin0);
    }
    assert!(w.contacts().is_empty(), "it touched nothing");
    worst
}

#[test]
fn a_spinning_tumbling_stone_keeps_its_angular_momentum_in_free_flight() {
    // rapier's gyroscopic forces (on, as by default): the drift is second order in the step
    // (measured: 0.67 % of L over 0.3 s at 1 ms, a quarter of it at 0.5 ms); what reaches the
    // water is the rock state the arm FMU hands over at its first contact, at most about
    // 0.6 s of flight at the arm's physics step
    let coarse = free_flight_drift(1e-3);
    let fine = free_flight_drift(5e-4);
    println!(
        "free flight, 0.3 s: |dL|/|L| up to {:.2e} at 1 ms, {:.2e} at 0.5 ms; axial spin {:.2e}, {:.2e}",
        coarse.0, fine.0, coarse.1, fine.1
    );
    assert!(coarse.0 < 0.01 && coarse.1 < 0.01, "{coarse:?}");
    let ratio = coarse.0 / fine.0;
    assert!((ratio - 4.0).abs() < 0.6, "second order: {ratio}");
}

#[test]
fn the_fingers_close_at_their_speed_limit_and_stop_on_the_stone_without_passing_into_it() {
    // The default scenario's stone (55 g, 6 mm thick) held in the air (gravity off) between
    // the open fingers (110 mm) and the grasp commanded (width 0, 40 N): the set-point
    // closes at the fingers' URDF speed (0.21 m/s each, the WSG 50's published 420 mm/s),
    // so the pads reach the stone after (110 - 6) mm / 0.42 m/s = 0.248 s, computed here
    // (tolerance 10 ms: the PD's lag and its start), arriving at that speed (5 %), and
    // stop there: the width at least the stone less 1.5 mm of the contacts' softness for both
    // pads at 40 N. Without the limit the saturated PD closed them at 4.6 m/s and the pads
    // passed 3.7 mm into the stone (docs/arm.md).
    let (arm, mut scene) = setup();
    scene.rock.mass = 0.055;
    scene.rock.thickness = 0.006;
    let q = scene.robot.q0;
    let open = 0.11;
    let mut w = build(&arm, &scene, &q, open, &Physics::default());
    w.gravity = Vector3::zeros();
    w.place_rock_in_grasp(&arm);
    let servo = Servo {
        force_limit: 40.0,
        ..Servo::default()
    };
    let speed = arm.robot.joints[arm.finger_joints[0]].limits.velocity
        + arm.robot.joints[arm.finger_joints[1]].limits.velocity;
    let thickness = scene.rock.thickness;
    let expected = (open - thickness) / speed;
    let dt = Physics::default().step;
    let cmd = Commands::hold(q, 0.0);
    let zero = Vector3::zeros();
    let (mut touched, mut fastest, mut narrowest) = (None, 0.0f64, f64::INFINITY);
    let mut last = w.arm_state().width;
    for k in 0..500 {
        w.step(&arm, &servo, &cmd, &zero, &zero);
        let width = w.arm_state().width;
        // the speed it arrives at: over the 20 ms before the touch (starting, the PD
        // overshoots the ramp's speed by 12 % while it catches up with it)
        if touched.is_none() && (k + 1) as f64 * dt > expected - 0.02 {
            fastest = fastest.max((last - width) / dt);
        }
        narrowest = narrowest.min(width);
        last = width;
        if touched.is_none() && w.rock_grasped() {
            touched = Some((k + 1) as f64 * dt);
        }
    }
    let touched = touched.expect("the pads reach the stone");
    let s = w.arm_state();
    println!(
        "pads on the stone at {touched:.3} s (computed {expected:.3}); arriving at {fastest:.3} m/s (limit {speed}); narrowest {:.2} mm, at rest {:.2} mm with {:.1} N",
        narrowest * 1e3,
        s.width * 1e3,
        s.grip_force
    );
    assert!((touched - expected).abs() < 0.01, "{touched} vs {expected}");
    assert!((fastest - speed).abs() < 0.05 * speed, "{fastest}");
    assert!(narrowest > thickness - 1.5e-3, "{narrowest}");
    assert!((s.grip_force - 40.0).abs() < 1.0, "{}", s.grip_force);
    assert!(w.rock_grasped());
}
