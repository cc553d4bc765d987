//! The hydrodynamic force models. All act on the wetted segment of the lower face only (zero
//! force when nothing is wetted). `V` is the velocity of the rock's centre of mass, `n` the
//! wetted face's normal pointing out of the water, `S` the wetted area.
//!
//! - [`WaterModel::Seed`], the paper's model with the corrections of docs/design.md:
//!   `F = rho C_D S |V|^2 max(0, -V_hat . n) n - D V`. The paper writes `sin(beta + alpha)` with
//!   formulas for alpha and beta that hold only for motion along +x with no bank; in 3-D that
//!   sine is exactly `-(V_hat . n)`. Its sign flips on exit and would suck the rock down, so
//!   the lift is clipped at zero (a ventilated cavity cannot pull). The damping `D` is a linear
//!   drag, applied only while wetted.
//! - [`WaterModel::Nagahiro`] (Nagahiro & Hayakawa, PRL 94, 174501, 2005): the normal
//!   pressure force `F = 1/2 C_D rho S (V . n)^2 n`, only while `V . n < 0` (the face moves
//!   into the water).
//! - [`WaterModel::Rosellini`] (Bocquet, Am. J. Phys. 71, 150, 2003; Rosellini et al., JFM 543,
//!   137, 2005): `F = 1/2 rho |V|^2 S (C_L n - C_f t)`, `t` the unit direction of travel within
//!   the face plane; lift for the whole contact, friction scaled by the wetted area.

use nalgebra::Vector3;

use crate::geometry::Wetted;

/// Which formula gives the force, with its coefficients.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WaterModel {
    Seed { c_d: f64, damping: f64 },
    Nagahiro { c_d: f64 },
    Rosellini { c_l: f64, c_f: f64 },
}

/// Where the force acts: at the centre of mass (no torque, as the paper) or at the centroid of
/// the wetted segment (a pitching torque about the centre of mass).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ForcePoint {
    Com,
    Centroid,
}

/// Force (N) and torque about the centre of mass (N m), world frame.
pub fn force(
    model: &WaterModel,
    rho: f64,
    point: ForcePoint,
    wet: &Wetted,
    com: &Vector3<f64>,
    v: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    if wet.area <= 0.0 {
        return (Vector3::zeros(), Vector3::zeros());
    }
    let n = wet.normal;
    let s = wet.area;
    let vn = v.dot(&n);
    let speed = v.norm();
    let f = match *model {
        WaterModel::Seed { c_d, damping } => {
            // rho C_D S |V|^2 max(0, -V_hat.n) n, written without dividing by |V|
            rho * c_d * s * speed * (-vn).max(0.0) * n - damping * v
        }
        WaterModel::Nagahiro { c_d } => {
            if vn < 0.0 {
                0.5 * c_d * rho * s * vn * vn * n
            } else {
                Vector3::zeros()
            }
        }
        WaterModel::Rosellini { c_l, c_f } => {
            let in_plane = v - vn * n;
            let t = in_plane.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
            0.5 * rho * speed * speed * s * (c_l * n - c_f * t)
        }
    };
    let tau = match point {
        ForcePoint::Com => Vector3::zeros(),
        ForcePoint::Centroid => (wet.centroid - com).cross(&f),
    };
    (f, tau)
}

/// Impact angle (rad): how steeply the centre of mass moves down, `atan2(-v_z, |v_xy|)`.
pub fn impact_angle(v: &Vector3<f64>) -> f64 {
    (-v.z).atan2(v.xy().norm())
}

/// Attack angle (rad): the pitch of the wetted face along the horizontal direction of travel,
/// positive with the leading edge up: `asin(-(n . d))`, `d` the unit horizontal velocity. For
/// motion along +x without bank, `impact + attack` is the paper's `beta + alpha`. With no
/// horizontal motion it is the face's tilt.
pub fn attack_angle(n: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    match Vector3::new(v.x, v.y, 0.0).try_normalize(1e-12) {
        Some(d) => (-n.dot(&d)).clamp(-1.0, 1.0).asin(),
        None => n.z.clamp(-1.0, 1.0).acos(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Disk, wetted};
    use nalgebra::UnitQuaternion;
    use std::f64::consts::PI;

    const RHO: f64 = 1000.0;
    const DISK: Disk = Disk {
        radius: 0.04,
        thickness: 0.01,
    };

    fn wet_at(q: &UnitQuaternion<f64>) -> Wetted {
        // centre low enough that the whole lower face is under water
        wetted(&DISK, &Vector3::new(0.0, 0.0, -0.02), q, 0.0)
    }

    /// A nose-up attack angle `alpha` for travel along `heading` (rad from +x), banked by
    /// `bank` about the travel direction.
    fn attitude(alpha: f64, heading: f64, bank: f64) -> UnitQuaternion<f64> {
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading);
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -alpha);
        let roll = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), bank);
        yaw * pitch * roll
    }

    #[test]
    fn seed_matches_the_paper_in_its_own_plane() {
        // motion along +x, no bank: F = rho C_D S |V|^2 sin(alpha + beta) n - D V
        let (alpha, beta, speed): (f64, f64, f64) = (0.35, 0.2, 5.0);
        let q = attitude(alpha, 0.0, 0.0);
        let w = wet_at(&q);
        let v = speed * Vector3::new(beta.cos(), 0.0, -beta.sin());
        let model = WaterModel::Seed {
            c_d: 0.5,
            damping: 0.15,
        };
        let (f, tau) = force(&model, RHO, ForcePoint::Com, &w, &Vector3::zeros(), &v);
        let n = Vector3::new(-alpha.sin(), 0.0, alpha.cos());
        let expect =
            RHO * 0.5 * PI * 0.04 * 0.04 * speed * speed * (alpha + beta).sin() * n - 0.15 * v;
        assert!(
            (f - expect).norm() < 1e-12 * expect.norm(),
            "{f} vs {expect}"
        );
        assert_eq!(tau, Vector3::zeros());
        assert!((impact_angle(&v) - beta).abs() < 1e-14);
        assert!((attack_angle(&w.normal, &v) - alpha).abs() < 1e-14);
    }

    #[test]
    fn force_direction_is_the_same_for_any_heading() {
        // Rotating the whole scene about the vertical rotates the force with it, for every
        // model: no formula may assume travel along +x.
        let models = [
            WaterModel::Seed {
                c_d: 0.5,
                damping: 0.15,
            },
            WaterModel::Nagahiro { c_d: 1.4 },
            WaterModel::Rosellini {
                c_l: 1.0,
                c_f: 0.03,
            },
        ];
        let (alpha, beta, speed, bank): (f64, f64, f64, f64) = (0.3, 0.25, 4.0, 0.2);
        for model in models {
            let q0 = attitude(alpha, 0.0, bank);
            let v0 = speed * Vector3::new(beta.cos(), 0.0, -beta.sin());
            let (f0, t0) = force(
                &model,
                RHO,
                ForcePoint::Centroid,
                &wetted(&DISK, &Vector3::new(0.0, 0.0, 0.004), &q0, 0.0),
                &Vector3::new(0.0, 0.0, 0.004),
                &v0,
            );
            assert!(f0.z > 0.0, "{model:?} pushes up");
            for k in 1..8 {
                let heading = k as f64 * PI / 4.0;
                let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading);
                let q = attitude(alpha, heading, bank);
                let v = yaw * v0;
                let p = Vector3::new(0.0, 0.0, 0.004);
                let (f, t) = force(
                    &model,
                    RHO,
                    ForcePoint::Centroid,
                    &wetted(&DISK, &p, &q, 0.0),
                    &p,
                    &v,
                );
                assert!(
                    (f - yaw * f0).norm() < 1e-11 * f0.norm(),
                    "{model:?} {heading}"
                );
                assert!((t - yaw * t0).norm() < 1e-11 * t0.norm().max(1e-9));
            }
        }
    }

    #[test]
    fn seed_lift_is_clipped_on_exit_and_leaves_only_damping() {
        let q = attitude(0.1, 0.0, 0.0);
        let w = wet_at(&q);
        let v = Vector3::new(3.0, 0.0, 1.0); // rising faster than the face is pitched
        let model = WaterModel::Seed {
            c_d: 0.5,
            damping: 0.15,
        };
        let (f, _) = force(&model, RHO, ForcePoint::Com, &w, &Vector3::zeros(), &v);
        assert!((f + 0.15 * v).norm() < 1e-15);
    }

    #[test]
    fn nagahiro_only_while_entering() {
        let q = attitude(0.2, 0.0, 0.0);
        let w = wet_at(&q);
        let model = WaterModel::Nagahiro { c_d: 1.4 };
        let down = Vector3::new(3.0, 0.0, -1.0);
        let (f, _) = force(&model, RHO, ForcePoint::Com, &w, &Vector3::zeros(), &down);
        let vn = down.dot(&w.normal);
        let expect = 0.5 * 1.4 * RHO * w.area * vn * vn * w.normal;
        assert!((f - expect).norm() < 1e-12 * expect.norm());
        let up = Vector3::new(3.0, 0.0, 1.0);
        let (f, _) = force(&model, RHO, ForcePoint::Com, &w, &Vector3::zeros(), &up);
        assert_eq!(f, Vector3::zeros());
    }

    #[test]
    fn rosellini_friction_opposes_in_plane_travel() {
        let q = attitude(0.2, 0.0, 0.0);
        let w = wet_at(&q);
        let v = Vector3::new(3.0, 0.5, -1.0);
        let model = WaterModel::Rosellini {
            c_l: 0.0,
            c_f: 0.05,
        };
        let (f, _) = force(&model, RHO, ForcePoint::Com, &w, &Vector3::zeros(), &v);
        assert!(f.dot(&w.normal).abs() < 1e-12 * f.norm());
        assert!(f.dot(&v) < 0.0);
        let expect = 0.5 * RHO * v.norm_squared() * w.area * 0.05;
        assert!((f.norm() - expect).abs() < 1e-12 * expect);
    }

    #[test]
    fn centroid_force_pitches_the_nose_down_on_entry() {
        // Entering nose up, only the trailing edge is wet. An upward force behind the centre
        // of mass (x < 0) gives tau_y = -x F_z > 0, a positive rotation about +y, which lowers
        // the +x (leading) edge: nose down.
        let alpha: f64 = 0.35;
        let q = attitude(alpha, 0.0, 0.0);
        let p = Vector3::new(0.0, 0.0, 0.5 * DISK.thickness * alpha.cos() + 0.01);
        let w = wetted(&DISK, &p, &q, 0.0);
        assert!(w.area > 0.0 && w.area < PI * DISK.radius.powi(2));
        let v = Vector3::new(5.0, 0.0, -0.5);
        let model = WaterModel::Nagahiro { c_d: 1.4 };
        let (f, tau) = force(&model, RHO, ForcePoint::Centroid, &w, &p, &v);
        assert!(w.centroid.x < p.x);
        assert!(tau.y > 0.0, "nose-down torque, got {tau}");
        assert!((tau - (w.centroid - p).cross(&f)).norm() < 1e-15);
    }

    #[test]
    fn dry_rock_feels_nothing() {
        let q = attitude(0.2, 0.0, 0.0);
        let w = wetted(&DISK, &Vector3::new(0.0, 0.0, 0.1), &q, 0.0);
        let model = WaterModel::Seed {
            c_d: 0.5,
            damping: 0.15,
        };
        let (f, tau) = force(
            &model,
            RHO,
            ForcePoint::Centroid,
            &w,
            &Vector3::zeros(),
            &Vector3::new(1.0, 0.0, -1.0),
        );
        assert_eq!((f, tau), (Vector3::zeros(), Vector3::zeros()));
    }
}
