use super::*;
use std::f64::consts::{FRAC_PI_2, PI};

fn scene() -> Scene {
    Scene::load(data_dir()).unwrap()
}

fn close(a: &Isometry3<f64>, b: &Isometry3<f64>, tol: f64) -> bool {
    (a.translation.vector - b.translation.vector).norm() < tol
        && a.rotation.angle_to(&b.rotation) < tol
}

#[test]
fn iiwa7_forward_kinematics_reproduces_the_sdf_link_poses() {
    // The SDF poses each link in the model frame at q = 0 (angles 1.5708/3.14159 meaning
    // pi/2 and pi); the URDF was derived parent-to-child, so FK at q = 0 must give them back.
    let r = Robot::load(data_dir().join("iiwa7.urdf")).unwrap();
    let sdf = [
        ("iiwa_link_1", [0.0, 0.0, 0.1575], [0.0, 0.0, 0.0]),
        ("iiwa_link_2", [0.0, 0.0, 0.3405], [FRAC_PI_2, 0.0, -PI]),
        ("iiwa_link_3", [0.0, 0.0, 0.5245], [0.0, 0.0, 0.0]),
        ("iiwa_link_4", [0.0, 0.0, 0.74], [FRAC_PI_2, 0.0, 0.0]),
        ("iiwa_link_5", [0.0, 0.0, 0.924], [0.0, 0.0, -PI]),
        ("iiwa_link_6", [0.0, 0.0, 1.1395], [FRAC_PI_2, 0.0, -PI]),
        ("iiwa_link_7", [0.0, 0.0, 1.22], [0.0, 0.0, 0.0]),
    ];
    let poses = r.forward_kinematics(&Isometry3::identity(), &[0.0; N_JOINTS]);
    for (name, xyz, rpy) in sdf {
        let got = poses[r.link(name).unwrap()];
        assert!(close(&got, &iso(xyz, rpy), 1e-9), "{name}: {got:?}");
    }
    // joint axes in the model frame, as the SDF states them
    let model_axes = [
        [0., 0., 1.],
        [0., 1., 0.],
        [0., 0., 1.],
        [0., -1., 0.],
        [0., 0., 1.],
        [0., 1., 0.],
        [0., 0., 1.],
    ];
    for (j, axis) in r.joints.iter().zip(model_axes) {
        let world = poses[j.child].rotation * j.axis.into_inner();
        assert!(
            (world - Vector3::from(axis)).norm() < 1e-9,
            "{}: {world}",
            j.name
        );
    }
}

#[test]
fn bending_the_shoulder_swings_the_flange_on_a_circle() {
    let r = Robot::load(data_dir().join("iiwa7.urdf")).unwrap();
    let mut q = [0.0; N_JOINTS];
    q[1] = FRAC_PI_2; // joint 2 about model +y: +z turns towards +x
    let p = r.forward_kinematics(&Isometry3::identity(), &q)[r.link("iiwa_link_7").unwrap()];
    assert!((p.translation.vector - Vector3::new(1.22 - 0.3405, 0.0, 0.3405)).norm() < 1e-12);
    // joint 1 then only turns that about z
    q[0] = 0.3;
    let p = r.forward_kinematics(&Isometry3::identity(), &q)[r.link("iiwa_link_7").unwrap()];
    let expect = Vector3::new(0.8795 * 0.3f64.cos(), 0.8795 * 0.3f64.sin(), 0.3405);
    assert!((p.translation.vector - expect).norm() < 1e-12);
}

#[test]
fn published_limits_and_armature() {
    let cases = [
        (
            "iiwa14.urdf",
            [1.484, 1.484, 1.745, 1.309, 2.269, 2.356, 2.356],
            [320., 320., 176., 176., 110., 40., 40.],
            160.0f64.powi(2) * 1.321e-4,
        ),
        (
            "iiwa7.urdf",
            [1.71, 1.71, 1.745, 2.269, 2.443, PI, PI], // docs/design.md: ... 3.142, 3.142
            [176., 176., 110., 110., 110., 40., 40.],
            160.0f64.powi(2) * 7.171875e-5,
        ),
    ];
    for (file, vel, eff, armature_1) in cases {
        let r = Robot::load(data_dir().join(file)).unwrap();
        let joints: Vec<&Joint> = r.movable().into_iter().map(|i| &r.joints[i]).collect();
        assert_eq!(joints.len(), crate::N_JOINTS, "{file}");
        for (i, j) in joints.iter().enumerate() {
            assert_eq!(j.kind, JointKind::Revolute);
            assert!(
                (j.limits.velocity - vel[i]).abs() < 1e-3,
                "{file} {} velocity",
                j.name
            );
            assert_eq!(j.limits.effort, eff[i], "{file} {} effort", j.name);
            assert!(j.limits.acceleration.is_some_and(|a| a > 5.0));
            assert!(j.limits.lower < -2.0 && j.limits.upper > 2.0);
            assert!(
                j.armature > 0.5,
                "{file} {}: armature {}",
                j.name,
                j.armature
            );
        }
        assert!(
            (joints[0].armature - armature_1).abs() < 1e-9,
            "{file}: {}",
            joints[0].armature
        );
        assert!(r.links.iter().all(|l| l.mass.mass > 0.0));
    }
}

#[test]
fn gripper_is_mounted_and_the_grasp_frame_sits_between_the_fingers() {
    let s = scene();
    let arm = Arm::load(&s, None).unwrap();
    assert_eq!(arm.model, ArmModel::Iiwa7);
    assert_eq!(arm.robot.movable().len(), 9);
    let q = [0.0; N_JOINTS];
    let poses = arm.link_poses(&q, [0.02, 0.02]);
    let flange = poses[arm.robot.link("iiwa_link_7").unwrap()];
    let grasp = arm.grasp_pose(&q);
    // at q = 0 the arm points up: the gripper approaches along +z, 0.114 + 0.11 above link 7
    assert!(
        (grasp.translation.vector - flange.translation.vector - Vector3::new(0.0, 0.0, 0.224))
            .norm()
            < 1e-12
    );
    assert!((arm.approach(&q) - Vector3::z()).norm() < 1e-12);
    // fingers open symmetrically about the grasp point
    let l = poses[arm.robot.link("wsg_left_finger").unwrap()]
        .translation
        .vector;
    let r = poses[arm.robot.link("wsg_right_finger").unwrap()]
        .translation
        .vector;
    assert!(((l - r).norm() - 0.04).abs() < 1e-12);
    let mid = (l + r) / 2.0;
    assert!(
        (mid - grasp.translation.vector).norm() < 0.04,
        "finger centres near the grasp point"
    );
    // both arm models mount
    assert_eq!(
        Arm::load(&s, Some(ArmModel::Iiwa14)).unwrap().model,
        ArmModel::Iiwa14
    );
}

#[test]
fn scene_matches_the_paper() {
    let s = scene();
    // the FMUs' start values for the rock and the posture come from these constants
    assert_eq!(s.rock, crate::DEFAULT_ROCK);
    assert_eq!(s.robot.q0, crate::DEFAULT_Q0);
    assert_eq!(
        (s.rock.radius, s.rock.thickness, s.rock.mass),
        (0.035, 0.015, 0.25)
    );
    assert!((s.table.top() - 0.25).abs() < 1e-12);
    assert!(
        (s.rock.position[2] - s.rock.thickness / 2.0 - s.table.top()).abs() < 1e-12,
        "rock lies on the table"
    );
    assert_eq!(s.water.surface_z, 0.0);
    // q0 holds the gripper above the table, pointing down
    let arm = Arm::load(&s, None).unwrap();
    let g = arm.grasp_pose(&s.robot.q0).translation.vector;
    assert!((g.z - s.table.top() - 0.15).abs() < 0.01, "{g}");
    assert!((g.y - (-0.45)).abs() < 0.01 && g.x.abs() < 1e-9, "{g}");
    assert!(arm.approach(&s.robot.q0).z < -0.999);
}

fn from(text: &str) -> Result<Robot, ModelError> {
    Robot::from_urdf(text, Path::new("test.urdf"))
}

const TWO_LINKS: &str = r#"<robot name="r">
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"#;

#[test]
fn bad_files_name_the_file_and_the_element() {
    assert!(from(TWO_LINKS).is_ok());
    let e = from(&TWO_LINKS.replace(r#"<child link="b"/>"#, r#"<child link="c"/>"#))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("test.urdf")
            && e.contains("joint `j`")
            && e.contains("child link `c` does not exist"),
        "{e}"
    );
    let e = from(&TWO_LINKS.replace(r#"effort="10""#, r#"effort="0""#))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint `j`") && e.contains("positive velocity and effort"),
        "{e}"
    );
    let e = from(&TWO_LINKS.replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#))
        .unwrap_err()
        .to_string();
    assert!(e.contains("axis has zero length"), "{e}");
    let e = from(
        &TWO_LINKS
            .replace(r#"ixx="1" ixy="0""#, r#"ixx="-5" ixy="0""#)
            .replacen("-5", "1", 0),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("link `a`") && e.contains("positive semi-definite"),
        "{e}"
    );
    let e = from("<robot name=\"r\"><link name=\"a\"")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("test.urdf: not a valid URDF"), "{e}");
    let e = Robot::load("/nonexistent/arm.urdf")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/arm.urdf:"), "{e}");
    let two_roots = TWO_LINKS.replace(r#"<joint name="j""#, r#"<joint name="j" "#).replace(
        "</robot>",
        r#"<link name="c"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
    );
    let e = from(&two_roots).unwrap_err().to_string();
    assert!(e.contains("exactly one root link, found 2"), "{e}");
}

#[test]
fn bad_scene_files_are_refused_with_the_reason() {
    let dir = std::env::temp_dir().join(format!("skipsim-scene-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string(data_dir().join("scene.toml")).unwrap();
    std::fs::write(
        dir.join("scene.toml"),
        good.replace("mass = 0.25", "mass = -1"),
    )
    .unwrap();
    let e = Scene::load(&dir).unwrap_err().to_string();
    assert!(e.contains("scene.toml") && e.contains("[rock]"), "{e}");
    std::fs::write(
        dir.join("scene.toml"),
        good.replace("[water]", "[water]\ncolour = \"blue\""),
    )
    .unwrap();
    let e = Scene::load(&dir).unwrap_err().to_string();
    assert!(e.contains("colour"), "{e}");
    std::fs::write(
        dir.join("scene.toml"),
        good.replace("model = \"iiwa7\"", "model = \"ur5\""),
    )
    .unwrap();
    let e = Scene::load(&dir).unwrap_err().to_string();
    assert!(e.contains("ur5"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_thrower_is_the_wsg_50_with_its_back_stop() {
    let mut s = scene();
    let wsg = Arm::load(&s, None).unwrap();
    s.gripper.hand = Hand::Thrower;
    let thrower = Arm::load(&s, None).unwrap();
    assert_eq!(thrower.hand, Hand::Thrower);
    // the same fingers: stroke, drive, and where they are at every opening
    for (a, b) in wsg.finger_joints.iter().zip(&thrower.finger_joints) {
        let (a, b) = (&wsg.robot.joints[*a], &thrower.robot.joints[*b]);
        assert_eq!(a.limits, b.limits);
        assert_eq!(a.origin, b.origin);
        assert_eq!(a.axis, b.axis);
    }
    let q = s.robot.q0;
    for f in [0.0, 0.0075, 0.03] {
        let (pw, pt) = (wsg.link_poses(&q, [f, f]), thrower.link_poses(&q, [f, f]));
        for (jw, jt) in wsg.finger_joints.iter().zip(&thrower.finger_joints) {
            let (cw, ct) = (wsg.robot.joints[*jw].child, thrower.robot.joints[*jt].child);
            assert!(close(&pw[cw], &pt[ct], 1e-12));
        }
    }
    assert!(close(&wsg.grasp_pose(&q), &thrower.grasp_pose(&q), 1e-12));
    // 25.9 g more: the stem and the V's rollers (1.9 g), the spinner's motor (20 g) and
    // its two discs (2 g each)
    let extra = thrower.robot.total_mass() - wsg.robot.total_mass();
    assert!((extra - 0.0259).abs() < 2e-4, "{extra}");
    assert_eq!(wsg.spinner, None);
}

#[test]
fn the_spinners_discs_are_coaxial_with_the_seated_stone_and_proud_of_the_pads() {
    // computed here from the design (docs/arm.md "The spinner"): with the fingers at any
    // opening, both discs turn about the fingers' closing axis through the seated stone's
    // centre (`seat` less `clearance` behind the grasp point), their faces `proud` nearer the stone than their
    // pads', of the radius `Hand::spinner` says, and the drive's limits are its joint's
    let mut s = scene();
    s.gripper.hand = Hand::Thrower;
    let arm = Arm::load(&s, None).unwrap();
    let spinner = arm.spinner.expect("the thrower has a spinner");
    let v = Hand::Thrower.back_stop().unwrap();
    let spin = Hand::Thrower.spinner().unwrap();
    assert_eq!(Hand::Wsg50.spinner(), None);
    let driven = &arm.robot.joints[spinner.driven];
    assert_eq!((driven.limits.effort, driven.limits.velocity), (0.1, 150.0));
    assert!(driven.limits.lower.is_infinite() && driven.limits.upper.is_infinite());
    assert!((driven.armature - 3e-6).abs() < 1e-15);
    let q = s.robot.q0;
    for f in [0.003, 0.01] {
        let poses = arm.link_poses(&q, [f, f]);
        let grasp = poses[arm.grasp_link] * arm.grasp_offset;
        // where the stone rests on the V: its seat less the clearance
        let centre = grasp * nalgebra::Point3::new(0.0, v.seat - v.clearance, 0.0);
        let closing = grasp.rotation * Vector3::x();
        for (k, joint) in [spinner.driven, spinner.idler].into_iter().enumerate() {
            let j = &arm.robot.joints[joint];
            let disc = poses[j.child];
            // the disc's axis is the closing axis and passes through the stone's centre
            let axis = disc.rotation * j.axis.into_inner();
            assert!(axis.cross(&closing).norm() < 1e-12, "{axis}");
            let off = centre.coords - disc.translation.vector;
            assert!((off - closing * closing.dot(&off)).norm() < 1e-9, "{off}");
            // the pad's and the disc's faces towards the stone, along the closing axis
            let towards = if k == 0 { 1.0 } else { -1.0 };
            let face = |link: usize, c: &Collision| {
                let extent = match c.shape {
                    Shape::Box { half_extents: h } => h.x,
                    Shape::Cylinder { half_length, .. } => half_length,
                    _ => panic!("a box or a cylinder"),
                };
                let centre = poses[link] * c.origin;
                closing.dot(&centre.translation.vector) * towards + extent
            };
            let finger = arm.robot.joints[arm.finger_joints[k]].child;
            let pad = face(finger, &arm.robot.links[finger].collisions[0]);
            let disc = &arm.robot.links[j.child].collisions[0];
            let disc_face = face(j.child, disc);
            assert!(matches!(disc.shape, Shape::Cylinder { radius, .. } if radius == spin.radius));
            assert!(
                (disc_face - pad - spin.proud).abs() < 1e-9,
                "{}",
                disc_face - pad
            );
        }
    }
}

#[test]
fn the_back_stop_faces_touch_the_seated_stone_where_the_design_says() {
    // the thrower's V faces from the URDF against models::BackStop, computed here: in the
    // gripper body frame the grasp point is `grasp_xyz` and the seated stone's centre `seat`
    // from it along the approach (+y); each roller face's plane must be `radius + clearance`
    // from that centre, with the foot of the perpendicular on the face at +-half_angle from
    // the approach axis, and every other collision shape of the hand must be clear of the
    // stone's disc
    let s = scene();
    let hand = Robot::load(data_dir().join(Hand::Thrower.urdf())).unwrap();
    let v = Hand::Thrower.back_stop().unwrap();
    let centre = Vector3::new(0.0, s.gripper.grasp_xyz[1] + v.seat, 0.0);
    let body = &hand.links[hand.root];
    let faces: Vec<_> = body
        .collisions
        .iter()
        .filter(|c| Hand::Thrower.is_back_stop_face(c))
        .collect();
    assert_eq!(faces.len(), 2);
    let mut angles = Vec::new();
    for c in faces {
        assert_eq!(c.friction, Some(v.friction));
        let Shape::Box { half_extents: h } = c.shape else {
            panic!("a box")
        };
        // the face towards the stone: local +y
        let normal = c.origin.rotation * Vector3::y();
        let on_face = c.origin * nalgebra::Point3::new(0.0, h.y, 0.0);
        let d = normal.dot(&(centre - on_face.coords));
        assert!((d - (v.radius + v.clearance)).abs() < 1e-8, "{d}");
        let foot = centre - d * normal;
        // the foot lies on the face (within its rectangle, in the face's own frame)
        let local = c
            .origin
            .inverse_transform_point(&nalgebra::Point3::from(foot));
        assert!(local.x.abs() <= h.x && local.z.abs() <= h.z, "{local}");
        let r = foot - centre;
        angles.push(r.z.atan2(-r.y));
    }
    angles.sort_by(f64::total_cmp);
    for (a, want) in angles.iter().zip([-v.half_angle, v.half_angle]) {
        assert!((a - want).abs() < 1e-8, "{a} vs {want}");
    }
    // the palm and the stem (axis-aligned boxes) end behind the stone's near rim
    for c in body
        .collisions
        .iter()
        .filter(|c| !Hand::Thrower.is_back_stop_face(c))
    {
        let Shape::Box { half_extents: h } = c.shape else {
            panic!("a box")
        };
        assert_eq!(c.origin.rotation, nalgebra::UnitQuaternion::identity());
        let front = c.origin.translation.y + h.y;
        assert!(front < centre.y - v.radius - v.clearance, "{front}");
    }
    // the largest stone whose rim meets the faces: the tangent point of a disc in a V of
    // half-opening 90 - 25 deg is R / tan(65 deg) from the apex, and the faces reach 1 mm
    // beyond the design stone's
    let reach = v.radius / (FRAC_PI_2 - v.half_angle).tan() + 1e-3;
    assert!(
        (v.max_radius - reach * (FRAC_PI_2 - v.half_angle).tan()).abs() < 2e-4,
        "{reach}"
    );
    assert!(Hand::Thrower.fits(0.035).is_ok());
    assert!(Hand::Thrower.fits(0.038).is_err());
    assert!(Hand::Wsg50.fits(0.05).is_ok());
}

#[test]
fn a_collision_friction_is_read_and_a_bad_one_refused() {
    let urdf = |mu: &str| {
        format!(
            r#"<robot name="r" xmlns:drake="http://drake.mit.edu"><link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
            <collision><geometry><box size="1 1 1"/></geometry></collision>
            <collision><geometry><box size="1 1 1"/></geometry><drake:proximity_properties><drake:mu_dynamic value="{mu}"/></drake:proximity_properties></collision></link></robot>"#
        )
    };
    let r = from(&urdf("0.3")).unwrap();
    let f: Vec<_> = r.links[0].collisions.iter().map(|c| c.friction).collect();
    assert_eq!(f, [None, Some(0.3)]);
    let e = from(&urdf("-1")).unwrap_err().to_string();
    assert!(e.contains("link `a`") && e.contains("mu_dynamic"), "{e}");
}

#[test]
fn enumeration_values_and_names_name_their_items_and_default_to_the_first() {
    assert_eq!(ArmModel::from_enumeration(1), ArmModel::Iiwa7);
    assert_eq!(ArmModel::from_enumeration(2), ArmModel::Iiwa14);
    assert_eq!(Hand::from_enumeration(2), Hand::Thrower);
    for bad in [0, -1, 3, i32::MIN, i32::MAX] {
        assert_eq!(ArmModel::from_enumeration(bad), ArmModel::Iiwa7);
        assert_eq!(Hand::from_enumeration(bad), Hand::Wsg50);
    }
    for m in ArmModel::ALL {
        assert_eq!(ArmModel::from_name(m.name()), m);
    }
    for h in Hand::ALL {
        assert_eq!(Hand::from_name(h.name()), h);
    }
    assert_eq!(ArmModel::from_name("ur5"), ArmModel::Iiwa7);
    assert_eq!(Hand::from_name(""), Hand::Wsg50);
}
