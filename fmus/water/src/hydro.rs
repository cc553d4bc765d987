//! The hydrodynamic force models. All act on the wetted segment of the lower face only (zero
//! force when nothing is wetted). `V` is the velocity of the rock's centre of mass, `n` the
//! wetted face's normal pointing out of the water, `S` the wetted area.
//!
//! - [`WaterModel::Rosellini`], the default (docs/water.md, validated by `skipsim
//!   experiments`): the pressure force Rosellini, Hersen, Clanet & Bocquet measured on a
//!   plate in a channel (JFM 543, 137, 2005), `F_n = 1/2 C_p rho S U^2 sin(alpha + beta)` along
//!   `n`, written in 3-D as `1/2 C_p rho S |V| max(0, -v_cp . n)`, with `v_cp = V + w x (c - p)`
//!   the velocity of the centre of pressure `c` (the face's rotation, not the spin about its
//!   axis, changes the rate at which it pushes into the water); a skin friction `1/2 C_f rho S
//!   |V_t|^2` against the travel within the face, `C_f` from the ITTC-1957 correlation line at
//!   the disc's Reynolds number; both applied at the wetted area's centroid, so the water
//!   pitches the stone.
//! - [`WaterModel::Seed`], the paper's model with the corrections of docs/design.md:
//!   `F = rho C_D S |V|^2 max(0, -V_hat . n) n - D V`. The paper writes `sin(beta + alpha)` with
//!   formulas for alpha and beta that hold only for motion along +x with no bank; in 3-D that
//!   sine is exactly `-(V_hat . n)`. Its sign flips on exit and would suck the rock down, so
//!   the lift is clipped at zero (a ventilated cavity cannot pull). The damping `D` is a linear
//!   drag, applied only while wetted.
//! - [`WaterModel::Nagahiro`] (Nagahiro & Hayakawa, PRL 94, 174501, 2005): the normal
//!   pressure force `F = 1/2 C_D rho S (V . n)^2 n`, only while `V . n < 0` (the face moves
//!   into the water).
//! - [`WaterModel::Bocquet`] (Bocquet, Am. J. Phys. 71, 150, 2003):
//!   `F = 1/2 rho |V|^2 S (C_L n - C_f t)`, `t` the unit direction of travel within the face
//!   plane; a constant lift coefficient for the whole contact, friction scaled by the wetted
//!   area.

use nalgebra::Vector3;

use crate::geometry::Wetted;

/// Which formula gives the force, with its coefficients.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WaterModel {
    /// The default: Rosellini et al.'s pressure law with skin friction (module docs).
    /// `c_p` scales the pressure force (1: the law as measured); `nu` is the water's kinematic
    /// viscosity (m^2/s), which sets the skin friction's Reynolds number; `pile_up` is how many
    /// times the undisturbed surface's wetted length the risen water wets ([`Wetted::grown`]).
    Rosellini {
        c_p: f64,
        nu: f64,
        pile_up: f64,
    },
    Seed {
        c_d: f64,
        damping: f64,
    },
    Nagahiro {
        c_d: f64,
    },
    Bocquet {
        c_l: f64,
        c_f: f64,
    },
}

/// The Rosellini model's coefficients as docs/water.md sources them: the pressure law as
/// Rosellini et al. measured it (C_p = 1), water at 20 deg C (nu = 1.0e-6 m^2/s) and
/// Wagner's rise of the water ahead of the face in three dimensions ([`WAGNER_3D`]).
pub const ROSELLINI: WaterModel = WaterModel::Rosellini {
    c_p: 1.0,
    nu: 1.0e-6,
    pile_up: WAGNER_3D,
};

/// Wagner's rise of the water for a flat-sided body whose wetted region is three-dimensional:
/// a cone entering the water is wetted out to `4/pi` times the radius where it cuts the
/// undisturbed surface (the axisymmetric Wagner condition, `h = c tan(deadrise) * pi/4`),
/// against `pi/2` for the two-dimensional wedge. A tilted disc's wetted segment lies between a
/// wide strip (2-D) and a region as long as it is wide (3-D); docs/water.md says why the 3-D
/// value is taken and what each gives.
pub const WAGNER_3D: f64 = 4.0 * std::f64::consts::FRAC_1_PI;

/// The skin-friction coefficient of a flat plate at Reynolds number `re`: the ITTC-1957
/// model-ship correlation line `0.075 / (log10 Re - 2)^2`, the line naval architects use for
/// planing hulls (Savitsky 1964). Below Re = 1e4 (a stone barely moving) it is held at its
/// value there, 0.019: the line diverges at Re = 100 and is not meant for creeping flow.
pub fn ittc_friction(re: f64) -> f64 {
    let lg = re.max(1e4).log10();
    0.075 / ((lg - 2.0) * (lg - 2.0))
}

/// Where the force acts: at the centre of mass (no torque, as the paper) or at the centroid of
/// the wetted segment (a pitching torque about the centre of mass).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ForcePoint {
    Com,
    Centroid,
}

/// The rock's motion as the force models see it: centre of mass, its velocity and the
/// angular velocity (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub com: Vector3<f64>,
    pub v: Vector3<f64>,
    pub w: Vector3<f64>,
}

/// Force (N) and torque about the centre of mass (N m), world frame.
pub fn force(
    model: &WaterModel,
    rho: f64,
    point: ForcePoint,
    wet: &Wetted,
    motion: &Motion,
) -> (Vector3<f64>, Vector3<f64>) {
    if wet.area <= 0.0 {
        return (Vector3::zeros(), Vector3::zeros());
    }
    let (com, v) = (&motion.com, &motion.v);
    let n = wet.normal;
    let s = wet.area;
    let vn = v.dot(&n);
    let speed = v.norm();
    let mut at = wet.centroid;
    let f = match *model {
        WaterModel::Rosellini { c_p, nu, pile_up } => {
            let (s, centroid) = wet.grown(pile_up);
            at = centroid;
            // the centre of pressure's velocity into the face: the translation and the
            // face's pitch and roll (the spin about n moves it within the face, not into it)
            let v_cp = v + motion.w.cross(&(centroid - com));
            let push = (-v_cp.dot(&n)).max(0.0);
            let in_plane = v - vn * n;
            let u_t = in_plane.norm();
            let c_f = ittc_friction(speed * 2.0 * wet.radius / nu);
            let friction = if u_t > 1e-12 {
                -0.5 * c_f * rho * s * u_t * in_plane
            } else {
                Vector3::zeros()
            };
            0.5 * c_p * rho * s * speed * push * n + friction
        }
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
        WaterModel::Bocquet { c_l, c_f } => {
            let in_plane = v - vn * n;
            let t = in_plane.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
            0.5 * rho * speed * speed * s * (c_l * n - c_f * t)
        }
    };
    let tau = match point {
        ForcePoint::Com => Vector3::zeros(),
        ForcePoint::Centroid => (at - com).cross(&f),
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

    /// The rock at `com` moving at `v` without turning.
    fn still(com: Vector3<f64>, v: Vector3<f64>) -> Motion {
        Motion {
            com,
            v,
            w: Vector3::zeros(),
        }
    }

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
        let (f, tau) = force(
            &model,
            RHO,
            ForcePoint::Com,
            &w,
            &still(Vector3::zeros(), v),
        );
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
            WaterModel::Bocquet {
                c_l: 1.0,
                c_f: 0.03,
            },
            ROSELLINI,
        ];
        let (alpha, beta, speed, bank): (f64, f64, f64, f64) = (0.3, 0.25, 4.0, 0.2);
        for model in models {
            let q0 = attitude(alpha, 0.0, bank);
            let v0 = speed * Vector3::new(beta.cos(), 0.0, -beta.sin());
            let p0 = Vector3::new(0.0, 0.0, 0.004);
            let (f0, t0) = force(
                &model,
                RHO,
                ForcePoint::Centroid,
                &wetted(&DISK, &p0, &q0, 0.0),
                &still(p0, v0),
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
                    &still(p, v),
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
        let (f, _) = force(
            &model,
            RHO,
            ForcePoint::Com,
            &w,
            &still(Vector3::zeros(), v),
        );
        assert!((f + 0.15 * v).norm() < 1e-15);
    }

    /// Rosellini's law with no rise of the water (pile_up 1) and no rotation: in the plane of
    /// travel the normal force is exactly 1/2 rho U^2 S sin(alpha + beta), and the friction
    /// is the ITTC-1957 line's at Re = U 2R / nu (computed here by hand: Re = 4e5,
    /// log10 = 5.60206, 0.075 / 3.60206^2 = 0.0057804), against the travel within the face.
    #[test]
    fn rosellini_is_the_measured_pressure_law_in_its_own_plane() {
        let (alpha, beta, speed): (f64, f64, f64) = (0.35, 0.3, 5.0);
        let q = attitude(alpha, 0.0, 0.0);
        let p = Vector3::new(0.0, 0.0, 0.5 * DISK.thickness * alpha.cos() + 0.005);
        let w = wetted(&DISK, &p, &q, 0.0);
        assert!(w.area > 0.0 && w.area < PI * DISK.radius.powi(2));
        let v = speed * Vector3::new(beta.cos(), 0.0, -beta.sin());
        let model = WaterModel::Rosellini {
            c_p: 1.0,
            nu: 1e-6,
            pile_up: 1.0,
        };
        let (f, tau) = force(&model, RHO, ForcePoint::Centroid, &w, &still(p, v));
        let n = Vector3::new(-alpha.sin(), 0.0, alpha.cos());
        let normal = 0.5 * RHO * speed * speed * w.area * (alpha + beta).sin();
        assert!((f.dot(&n) - normal).abs() < 1e-12 * normal, "{f}");
        let c_f = 0.075 / (4e5f64.log10() - 2.0).powi(2);
        assert!((c_f - 0.0057804).abs() < 1e-7);
        let t = Vector3::new(alpha.cos(), 0.0, alpha.sin()); // the travel within the face
        let u_t = v.dot(&t);
        let friction = 0.5 * c_f * RHO * w.area * u_t * u_t;
        assert!(
            (f.dot(&t) + friction).abs() < 1e-12 * normal,
            "{}",
            f.dot(&t)
        );
        assert!(f.y.abs() < 1e-12 * normal);
        assert!((tau - (w.centroid - p).cross(&f)).norm() < 1e-15);
    }

    /// The water rising ahead of the face wets `pile_up` times the sagitta: a half-wetted
    /// face (sagitta R) at pile_up 2 is wetted whole, with the force at its centre, and at
    /// pile_up 1.5 on the segment of sagitta 1.5 R.
    #[test]
    fn the_risen_water_wets_a_longer_segment() {
        let alpha: f64 = 0.3;
        let q = attitude(alpha, 0.0, 0.0);
        let p = Vector3::new(0.0, 0.0, 0.5 * DISK.thickness * alpha.cos());
        let w = wetted(&DISK, &p, &q, 0.0);
        let r = DISK.radius;
        assert!((w.sagitta - r).abs() < 1e-14);
        let (a, c) = w.grown(2.0);
        assert!((a - PI * r * r).abs() < 1e-15);
        assert!((c - w.face).norm() < 1e-15);
        let (a, c) = w.grown(1.5);
        let expect = crate::geometry::segment_area(r, 1.5 * r);
        assert!((a - expect).abs() < 1e-15);
        let off = crate::geometry::segment_centroid_offset(r, 1.5 * r);
        assert!(((w.face - c).norm() - off).abs() < 1e-15);
        assert_eq!(w.grown(1.0), (w.area, w.centroid));
    }

    /// The face's rotation changes how fast the centre of pressure pushes into the water:
    /// pitching the wetted (trailing) side down at `q` rad/s adds exactly `q` times its
    /// lever within the face to the normal speed; spinning about the axis changes nothing.
    #[test]
    fn rotation_enters_through_the_centre_of_pressure() {
        let alpha: f64 = 0.3;
        let q = attitude(alpha, 0.0, 0.0);
        let p = Vector3::new(0.0, 0.0, 0.5 * DISK.thickness * alpha.cos() + 0.004);
        let w = wetted(&DISK, &p, &q, 0.0);
        let model = ROSELLINI;
        let v = Vector3::new(4.0, 0.0, -0.8);
        let at = |omega: Vector3<f64>| {
            let m = Motion {
                com: p,
                v,
                w: omega,
            };
            force(&model, RHO, ForcePoint::Centroid, &w, &m).0
        };
        let n = w.normal;
        let base = at(Vector3::zeros());
        let spun = at(60.0 * n);
        assert!((spun - base).norm() < 1e-12 * base.norm());
        // rotation about +y lowers the +x edge and raises the trailing (-x) side: less push
        let pitch = 2.0;
        let (s, c) = w.grown(WAGNER_3D);
        let extra = (Vector3::new(0.0, pitch, 0.0).cross(&(c - p))).dot(&n);
        assert!(extra > 0.0, "the trailing side rises");
        let pitched = at(Vector3::new(0.0, pitch, 0.0));
        let dn = (pitched - base).dot(&n);
        let expect = -0.5 * RHO * s * v.norm() * extra;
        assert!(
            (dn - expect).abs() < 1e-12 * base.norm(),
            "{dn} vs {expect}"
        );
    }

    #[test]
    fn nagahiro_only_while_entering() {
        let q = attitude(0.2, 0.0, 0.0);
        let w = wet_at(&q);
        let model = WaterModel::Nagahiro { c_d: 1.4 };
        let down = Vector3::new(3.0, 0.0, -1.0);
        let (f, _) = force(
            &model,
            RHO,
            ForcePoint::Com,
            &w,
            &still(Vector3::zeros(), down),
        );
        let vn = down.dot(&w.normal);
        let expect = 0.5 * 1.4 * RHO * w.area * vn * vn * w.normal;
        assert!((f - expect).norm() < 1e-12 * expect.norm());
        let up = Vector3::new(3.0, 0.0, 1.0);
        let (f, _) = force(
            &model,
            RHO,
            ForcePoint::Com,
            &w,
            &still(Vector3::zeros(), up),
        );
        assert_eq!(f, Vector3::zeros());
    }

    #[test]
    fn bocquet_friction_opposes_in_plane_travel() {
        let q = attitude(0.2, 0.0, 0.0);
        let w = wet_at(&q);
        let v = Vector3::new(3.0, 0.5, -1.0);
        let model = WaterModel::Bocquet {
            c_l: 0.0,
            c_f: 0.05,
        };
        let (f, _) = force(
            &model,
            RHO,
            ForcePoint::Com,
            &w,
            &still(Vector3::zeros(), v),
        );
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
        let (f, tau) = force(&model, RHO, ForcePoint::Centroid, &w, &still(p, v));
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
            &still(Vector3::zeros(), Vector3::new(1.0, 0.0, -1.0)),
        );
        assert_eq!((f, tau), (Vector3::zeros(), Vector3::zeros()));
    }
}
