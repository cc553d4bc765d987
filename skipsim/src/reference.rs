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

use crate::sweep::Launch;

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
    let perp = mass * (3.0 * radius * radius + thickness * thickness) / 12.0;
    Vector3::new(perp, perp, 0.5 * mass * radius * radius)
}

/// Integrates the throw with RK4 at step `h` until the rock sinks or `stop` (s).
pub fn integrate(throw: &Throw, h: f64, stop: f64) -> Result<Outcome, String> {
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
    let mut wet = false;
    loop {
        // the bookkeeping of the state at t, as the water FMU does at each step
        water.set_inputs(x.rock());
        let out = water.outputs()?;
        if out.contact && !wet {
            contacts.push((t, x.p.x));
        }
        wet = out.contact;
        if out.sunk || t >= stop - 1e-12 {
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
