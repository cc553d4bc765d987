#![allow(clippy::needless_range_loop)] // joint i of parallel arrays
use crate::world::*;
use models::{Arm, Scene, data_dir};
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
    let w = build(&arm, &scene, &q0, 0.04, 1e-3);
    let (q, _) = w.coordinates();
    for i in 0..7 {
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
    let mut w = build(&arm, &scene, &q0, 0.08, dt);
    let servo = Servo::default();
    let cmd = Commands {
        q: q0,
        qd: [0.0; 7],
        tau_ff: [0.0; 7],
        width: 0.08,
    };
    let mut worst = 0.0f64;
    for _ in 0..5000 {
        w.step(&arm, &servo, &cmd, &Vector3::zeros(), &Vector3::zeros());
        let s = w.arm_state();
        for i in 0..7 {
            worst = worst.max((s.q[i] - q0[i]).abs());
        }
    }
    println!("worst joint error holding q0 for 5 s: {worst:.3e} rad");
    assert!(worst < 1e-3, "worst {worst}");
}

#[test]
fn without_servo_the_arm_falls_and_gravity_compensation_alone_holds_it() {
    let (arm, scene) = setup();
    let q0 = scene.robot.q0;
    let cmd = Commands {
        q: q0,
        qd: [0.0; 7],
        tau_ff: [0.0; 7],
        width: 0.08,
    };
    let limp = Servo {
        kp: [0.0; 7],
        kd: [0.0; 7],
        gravity_compensation: false,
        ..Servo::default()
    };
    let mut w = build(&arm, &scene, &q0, 0.08, 1e-3);
    for _ in 0..300 {
        w.step(&arm, &limp, &cmd, &Vector3::zeros(), &Vector3::zeros());
    }
    let fallen = w.arm_state();
    let sag = (0..7)
        .map(|i| (fallen.q[i] - q0[i]).abs())
        .fold(0.0, f64::max);
    println!("limp arm after 0.3 s: largest joint motion {sag:.3} rad");
    assert!(
        sag > 0.05,
        "the arm must fall without a servo (moved {sag})"
    );
    // gravity compensation alone (no PD) holds it still
    let comp = Servo {
        kp: [0.0; 7],
        kd: [0.0; 7],
        ..Servo::default()
    };
    let mut w = build(&arm, &scene, &q0, 0.08, 1e-3);
    for _ in 0..300 {
        w.step(&arm, &comp, &cmd, &Vector3::zeros(), &Vector3::zeros());
    }
    let held = w.arm_state();
    let drift = (0..7)
        .map(|i| (held.q[i] - q0[i]).abs())
        .fold(0.0, f64::max);
    println!("gravity compensation only after 0.3 s: drift {drift:.3e} rad");
    assert!(drift < 1e-3, "drift {drift}");
}
