//! The monolithic reference of a launcher throw: the same rock and water model as the
//! co-simulation (the `water` crate's geometry, force models and skip/sink bookkeeping), but
//! integrated in one loop with classical RK4, the water force evaluated at every stage (no
//! zero-order hold between two programs). At a small enough step it converges; the
//! co-simulation of the launcher system is checked against it (`skipsim accuracy`,
//! tests/accuracy.rs).
//!
//! State: position, velocity, orientation (unit quaternion) and body-frame angular velocity
//! of a uniform disc; Euler's equations with the disc's principal inertia; gravity 9.81 m/s^2
//! as in the arm FMU.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use water::{Params, RockState, Water};

use crate::launch::Launch;

/// Gravity of the arm FMU's worlds (m/s^2).
pub const G: f64 = 9.81;

/// A launcher throw: the launch, the rock's mass and the water model (its disc is the rock).
#[derive(Debug, Clone, Copy)]
pub struct Throw {
    pub launch: Launch,
    pub mass: f64,
    pub water: Params,
}

/// What the reference integration found.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub skips: i32,
    pub sunk: bool,
    /// Time the rock counted as sunk (or the stop time).
    pub end_s: f64,
    /// Horizontal distance from the launch point to the rock at the end (m).
    pub distance_m: f64,
    /// Times and x positions of the entries into the water.
    pub contacts: Vec<(f64, f64)>,
    /// Times of the exits from the water.
    pub exits: Vec<f64>,
    /// The attack angle (rad, the water model's: the face's pitch along the direction of
    /// travel, leading edge up) at each entry and at each exit from the water.
    pub attack_in: Vec<f64>,
    pub attack_out: Vec<f64>,
    /// The largest change of the attack angle from its entry value while in the water, per
    /// contact (rad; the last one up to the end when the rock sinks in it).
    pub attack_swing: Vec<f64>,
    /// The rock's orientation (w, x, y, z) and angular velocity (world frame) at the end.
    pub end_quat: [f64; 4],
    pub end_w: [f64; 3],
    pub steps: usize,
}

#[derive(Clone, Copy)]
struct State {
    p: Vector3<f64>,
    v: Vector3<f64>,
    q: Quaternion<f64>,
    /// Angular velocity in the body frame.
    w: Vector3<f64>,
}

impl State {
    fn rock(&self) -> RockState {
        let q = UnitQuaternion::from_quaternion(self.q);
        RockState {
            p: self.p,
            quat: [q.w, q.i, q.j, q.k],
            v: self.v,
            w: q * self.w,
        }
    }

    fn add(&self, d: &State, s: f64) -> State {
        State {
            p: self.p + d.p * s,
            v: self.v + d.v * s,
            q: self.q + d.q * s,
            w: self.w + d.w * s,
        }
    }
}

/// The principal inertia of a uniform disc (about the body x, y, z axes; z is the axis).
pub fn disc_inertia(mass: f64, radius: f64, thickness: f64) -> Vector3<f64> {
    let (transverse, axial) = models::disc_inertia(mass, radius, thickness);
    Vector3::new(transverse, transverse, axial)
}

/// Integrates the throw with RK4 at step `h` until the rock sinks or `stop` (s).
pub fn integrate(throw: &Throw, h: f64, stop: f64) -> Result<Outcome, String> {
    integrate_until(throw, h, stop, i32::MAX)
}

/// [`integrate`], ending early once the rock has made `skips` skips.
pub fn integrate_until(throw: &Throw, h: f64, stop: f64, skips: i32) -> Result<Outcome, String> {
    if !(h > 0.0 && h.is_finite() && stop > 0.0) {
        return Err(format!("step {h} s and stop {stop} s must be positive"));
    }
    let (p, q, v, w) = throw.launch.state();
    let q0 = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let inertia = disc_inertia(
        throw.mass,
        throw.water.disk.radius,
        throw.water.disk.thickness,
    );
    let mut x = State {
        p: Vector3::from(p),
        v: Vector3::from(v),
        q: *q0.quaternion(),
        w: q0.inverse() * Vector3::from(w),
    };
    let mut water = Water::new(throw.water);
    let mass = throw.mass;
    let deriv = |s: &State, water: &mut Water| -> Result<State, String> {
        water.set_inputs(s.rock());
        let out = water.outputs()?;
        let rot = UnitQuaternion::from_quaternion(s.q);
        let tau_b = rot.inverse() * out.torque;
        let iw = inertia.component_mul(&s.w);
        let wdot = (tau_b - s.w.cross(&iw)).component_div(&inertia);
        let qdot = s.q * Quaternion::from_parts(0.0, s.w) * 0.5;
        Ok(State {
            p: s.v,
            v: out.force / mass - Vector3::new(0.0, 0.0, G),
            q: qdot,
            w: wdot,
        })
    };
    let start = x.p;
    let mut t = 0.0;
    let mut k = 0usize;
    let mut contacts = Vec::new();
    let mut exits = Vec::new();
    let (mut attack_in, mut attack_out, mut attack_swing) = (Vec::new(), Vec::new(), Vec::new());
    let mut wet = false;
    loop {
        // the bookkeeping of the state at t, as the water FMU does at each step
        water.set_inputs(x.rock());
        let out = water.outputs()?;
        if out.contact && !wet {
            contacts.push((t, x.p.x));
            attack_in.push(out.attack_angle);
            attack_swing.push(0.0);
        } else if wet && !out.contact {
            attack_out.push(out.attack_angle);
            exits.push(t);
        }
        if out.contact
            && let (Some(a0), Some(swing)) = (attack_in.last(), attack_swing.last_mut())
        {
            *swing = f64::max(*swing, (out.attack_angle - a0).abs());
        }
        wet = out.contact;
        if out.sunk || out.skips >= skips || t >= stop - 1e-12 {
            break;
        }
        let hk = h.min(stop - t);
        water.step(t, hk)?;
        let k1 = deriv(&x, &mut water)?;
        let k2 = deriv(&x.add(&k1, 0.5 * hk), &mut water)?;
        let k3 = deriv(&x.add(&k2, 0.5 * hk), &mut water)?;
        let k4 = deriv(&x.add(&k3, hk), &mut water)?;
        x = State {
            p: x.p + (k1.p + 2.0 * k2.p + 2.0 * k3.p + k4.p) * (hk / 6.0),
            v: x.v + (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v) * (hk / 6.0),
            q: (x.q + (k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q) * (hk / 6.0)).normalize(),
            w: x.w + (k1.w + 2.0 * k2.w + 2.0 * k3.w + k4.w) * (hk / 6.0),
        };
        k += 1;
        t = k as f64 * h;
        if !x.p.iter().chain(x.v.iter()).all(|c| c.is_finite()) {
            return Err(format!("the reference diverged at t = {t} s"));
        }
    }
    water.set_inputs(x.rock());
    let out = water.outputs()?;
    let d = x.p - start;
    Ok(Outcome {
        skips: out.skips,
        sunk: out.sunk,
        end_s: t,
        distance_m: (d.x * d.x + d.y * d.y).sqrt(),
        contacts,
        exits,
        attack_in,
        attack_out,
        attack_swing,
        end_quat: {
            let q = UnitQuaternion::from_quaternion(x.q);
            [q.w, q.i, q.j, q.k]
        },
        end_w: (UnitQuaternion::from_quaternion(x.q) * x.w).into(),
        steps: k,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn throw() -> Throw {
        let (_, seed) = crate::accuracy::models()[0];
        crate::accuracy::stone(crate::accuracy::launcher_launch(), seed)
    }

    /// Above the water the reference is a parabola (RK4 is exact for it up to rounding), and
    /// a torque-free spinning disc keeps its angular momentum.
    #[test]
    fn free_flight_is_a_parabola() {
        let mut t = throw();
        t.launch.height = 10.0;
        let stop = 0.5;
        let r = integrate(&t, 1e-3, stop).unwrap();
        assert_eq!(r.skips, 0);
        assert!(r.contacts.is_empty());
        let (_, _, v, _) = t.launch.state();
        let expect = (v[0] * stop).hypot(v[1] * stop);
        assert!(
            (r.distance_m - expect).abs() < 1e-12,
            "{} vs {expect}",
            r.distance_m
        );
    }

    /// Torque-free, a spinning and tumbling disc keeps its angular momentum and energy, and
    /// its axis cones about the angular momentum at the closed-form angle
    /// `atan(I_t tumble / (I_a spin))` (a symmetric top) instead of tumbling over.
    #[test]
    fn a_spinning_tumbling_disc_keeps_its_angular_momentum_in_free_flight() {
        let mut t = throw();
        t.launch.height = 10.0;
        t.launch.spin = 2.0 * std::f64::consts::TAU;
        t.launch.tumble = 3.0;
        let inertia = disc_inertia(t.mass, t.water.disk.radius, t.water.disk.thickness);
        let state = |q: [f64; 4], w: [f64; 3]| {
            let rot = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
            let wb = rot.inverse() * Vector3::from(w);
            let l = rot * inertia.component_mul(&wb);
            (
                l,
                0.5 * wb.dot(&inertia.component_mul(&wb)),
                rot * Vector3::z(),
            )
        };
        let (_, q0, _, w0) = t.launch.state();
        let (l0, e0, _) = state(q0, w0);
        let cone = (inertia.x * 3.0).atan2(inertia.z * t.launch.spin);
        let mut worst = 0.0f64;
        for stop in [0.05, 0.1, 0.2, 0.5] {
            let r = integrate(&t, 1e-4, stop).unwrap();
            assert!(r.contacts.is_empty());
            let (l, e, axis) = state(r.end_quat, r.end_w);
            assert!((l - l0).norm() < 1e-9 * l0.norm(), "L {l} vs {l0}");
            assert!((e - e0).abs() < 1e-9 * e0, "E {e} vs {e0}");
            let angle = axis.angle(&l);
            worst = worst.max((angle - cone).abs());
        }
        println!(
            "cone {:.4} deg, largest deviation {worst:.2e} rad",
            cone.to_degrees()
        );
        assert!(worst < 1e-9, "{worst}");
    }

    /// Spin keeps the face's attitude through a contact whose force acts at the wetted
    /// centroid (a pitching torque): the attack angle swings less in the first contact for
    /// the disc spun at 20 rev/s than for the same disc not spinning (which the torque flips
    /// so that it sinks).
    #[test]
    fn spin_keeps_the_attitude_through_a_contact() {
        let change = |spin_rev: f64| {
            let mut t = throw();
            t.water.point = water::ForcePoint::Centroid;
            t.launch.spin = spin_rev * std::f64::consts::TAU;
            let r = integrate(&t, 1e-5, 2.0).unwrap();
            (r.attack_swing[0], r.skips)
        };
        let ((still, still_skips), (spun, spun_skips)) = (change(0.0), change(20.0));
        println!(
            "attack swing in the first contact: {:.2} deg still ({still_skips} skips), {:.2} deg at 20 rev/s ({spun_skips} skips)",
            still.to_degrees(),
            spun.to_degrees()
        );
        assert!(spun < 0.5 * still, "{spun} vs {still}");
    }

    /// The reference converges: halving a small step changes the distance by much less
    /// than 1 %, and the skip count not at all.
    #[test]
    fn converges_with_the_step() {
        let t = throw();
        let a = integrate(&t, 2e-5, 5.0).unwrap();
        let b = integrate(&t, 1e-5, 5.0).unwrap();
        assert!(a.skips >= 1, "skips {}", a.skips);
        assert_eq!(a.skips, b.skips);
        assert!(
            (a.distance_m - b.distance_m).abs() < 1e-3 * b.distance_m,
            "{} vs {}",
            a.distance_m,
            b.distance_m
        );
    }
}
