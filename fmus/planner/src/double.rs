//! A perfect kinematic arm, for testing the planner without physics: the joints are where
//! the planner commands them, the fingers move at the gripper's speed and stop on the rock,
//! a squeezed rock moves rigidly with the hand, a free rock rests on the table or flies
//! ballistically.

use models::{N_JOINTS, Scene};
use nalgebra::{Isometry3, Vector3};

use crate::kinematics::Kinematics;
use crate::machine::{Commands, Inputs};

/// Width rate of the fingers (m/s): the real WSG 50's 420 mm/s.
const WIDTH_RATE: f64 = 0.42;
/// Finger pads in the grasp frame: from 8 mm beyond the grasp point (the tips) 82 mm back
/// along the approach (y), 20 mm wide (z).
const PAD_TIP: f64 = 0.008;
const PAD_LENGTH: f64 = 0.082;
const PAD_HALF_WIDTH: f64 = 0.01;

#[derive(Debug, Clone)]
pub struct KinematicArm {
    pub kin: Kinematics,
    pub q: [f64; N_JOINTS],
    pub qd: [f64; N_JOINTS],
    pub width: f64,
    pub force: f64,
    /// Rock pose and velocity.
    pub rock: Isometry3<f64>,
    pub rock_v: Vector3<f64>,
    /// The rock's pose in the grasp frame while it is held.
    pub held: Option<Isometry3<f64>>,
    radius: f64,
    thickness: f64,
    table_top: f64,
    table_min: Vector3<f64>,
    table_max: Vector3<f64>,
}

impl KinematicArm {
    pub fn new(kin: Kinematics, scene: &Scene, q0: [f64; N_JOINTS], width: f64) -> KinematicArm {
        let c = Vector3::from(scene.table.center);
        let h = Vector3::from(scene.table.size) / 2.0;
        KinematicArm {
            kin,
            q: q0,
            qd: [0.0; N_JOINTS],
            width,
            force: 0.0,
            rock: Isometry3::translation(
                scene.rock.position[0],
                scene.rock.position[1],
                scene.rock.position[2],
            ),
            rock_v: Vector3::zeros(),
            held: None,
            radius: scene.rock.radius,
            thickness: scene.rock.thickness,
            table_top: scene.table.top(),
            table_min: c - h,
            table_max: c + h,
        }
    }

    pub fn inputs(&self) -> Inputs {
        Inputs {
            q: self.q,
            qd: self.qd,
            width: self.width,
            force: self.force,
            rock_p: self.rock.translation.vector,
            rock_quat: self.rock.rotation,
            rock_v: self.rock_v,
        }
    }

    /// Half the rock's extent along the finger motion, when the rock is between the pads.
    fn rock_between(&self, grasp: &Isometry3<f64>) -> Option<f64> {
        let r = grasp.inverse() * self.rock;
        let c = r.translation.vector;
        let axis = r.rotation * Vector3::z(); // the rock's axis in the grasp frame
        let ax = axis.x.abs().min(1.0);
        let half = self.radius * (1.0 - ax * ax).sqrt() + 0.5 * self.thickness * ax;
        let along = c.y <= PAD_TIP + self.radius && c.y >= PAD_TIP - PAD_LENGTH - self.radius;
        let across = c.z.abs() <= PAD_HALF_WIDTH + self.radius;
        (along && across && c.x.abs() <= 0.5 * self.width).then_some(half)
    }

    /// Applies the commands for one period `dt`.
    pub fn step(&mut self, cmd: &Commands, dt: f64) {
        self.q = cmd.q;
        self.qd = cmd.qd;
        let grasp = self.kin.grasp_pose(&self.q);
        let target = cmd.width.max(0.0);
        let stop = self.rock_between(&grasp).map(|h| 2.0 * h);
        let mut w = if target > self.width {
            (self.width + WIDTH_RATE * dt).min(target)
        } else {
            (self.width - WIDTH_RATE * dt).max(target)
        };
        let opening = target > self.width;
        if let Some(s) = stop
            && !opening
            && w <= s
        {
            w = s;
            if self.held.is_none() {
                // squeezed: the rock centres between the pads and moves with the hand
                let mut rel = grasp.inverse() * self.rock;
                rel.translation.vector.x = 0.0;
                self.held = Some(rel);
            }
        }
        if opening {
            self.held = None;
        }
        self.width = w;
        self.force = if self.held.is_some() {
            cmd.force_limit
        } else {
            0.0
        };
        let before = self.rock.translation.vector;
        if let Some(rel) = self.held {
            self.rock = grasp * rel;
            self.rock_v = (self.rock.translation.vector - before) / dt;
        } else {
            let p = self.rock.translation.vector;
            let on_table = (p.z - 0.5 * self.thickness - self.table_top).abs() < 1e-3
                && p.x > self.table_min.x
                && p.x < self.table_max.x
                && p.y > self.table_min.y
                && p.y < self.table_max.y;
            if on_table || p.z <= 0.0 {
                self.rock_v = Vector3::zeros();
            } else {
                self.rock_v.z -= 9.81 * dt;
                self.rock.translation.vector += self.rock_v * dt;
            }
        }
    }
}
