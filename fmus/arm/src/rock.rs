//! The rock on its own (scene `rock_only`): a free rigid disc under gravity and the external
//! (water) force and torque, for launcher-style skip experiments without the arm.
//!
//! Written by hand rather than stepped in rapier: rapier's semi-implicit Euler is first order
//! (a free fall after 0.5 s at 1 ms is off by g h t / 2, about 2.5 mm), while here the
//! translation is integrated exactly for a force held over the step
//! (`p += v h + a h^2 / 2`, `v += a h`) and the rotation by RK4 on Euler's equations in the body
//! frame (gyroscopic coupling included), with the quaternion renormalised.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FreeRock {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub q: UnitQuaternion<f64>,
    /// Angular velocity, world frame.
    pub w: Vector3<f64>,
    pub mass: f64,
    /// Principal moments of inertia about the body axes (disc axis = body z).
    pub inertia: Vector3<f64>,
}

impl FreeRock {
    /// A solid disc.
    pub fn disc(mass: f64, radius: f64, thickness: f64) -> FreeRock {
        let (transverse, axial) = models::disc_inertia(mass, radius, thickness);
        FreeRock {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            q: UnitQuaternion::identity(),
            w: Vector3::zeros(),
            mass,
            inertia: Vector3::new(transverse, transverse, axial),
        }
    }

    /// Angular momentum about the centre of mass, world frame.
    pub fn angular_momentum(&self) -> Vector3<f64> {
        let wb = self.q.inverse() * self.w;
        self.q * self.inertia.component_mul(&wb)
    }

    /// Advances by `h` with force `f` and torque `tau` (world frame, about the centre of mass)
    /// held over the step, under `gravity`.
    pub fn step(&mut self, h: f64, f: &Vector3<f64>, tau: &Vector3<f64>, gravity: &Vector3<f64>) {
        let a = f / self.mass + gravity;
        self.p += self.v * h + 0.5 * a * h * h;
        self.v += a * h;
        // RK4 on (q, w_body) with the torque held in the world frame
        let inertia = self.inertia;
        let deriv = |q: &Quaternion<f64>, wb: &Vector3<f64>| {
            let qn = UnitQuaternion::new_normalize(*q);
            let tb = qn.inverse() * tau;
            let iw = inertia.component_mul(wb);
            let dw = (tb - wb.cross(&iw)).component_div(&inertia);
            let dq = 0.5 * q * Quaternion::from_imag(*wb);
            (dq, dw)
        };
        let q0 = *self.q.quaternion();
        let w0 = self.q.inverse() * self.w;
        let (k1q, k1w) = deriv(&q0, &w0);
        let (k2q, k2w) = deriv(&(q0 + k1q * (h / 2.0)), &(w0 + k1w * (h / 2.0)));
        let (k3q, k3w) = deriv(&(q0 + k2q * (h / 2.0)), &(w0 + k2w * (h / 2.0)));
        let (k4q, k4w) = deriv(&(q0 + k3q * h), &(w0 + k3w * h));
        let q1 = q0 + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        let w1 = w0 + (k1w + k2w * 2.0 + k3w * 2.0 + k4w) * (h / 6.0);
        self.q = UnitQuaternion::new_normalize(q1);
        self.w = self.q * w1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    fn rock() -> FreeRock {
        FreeRock::disc(0.25, 0.035, 0.015)
    }

    #[test]
    fn free_flight_is_the_closed_form_parabola() {
        let mut r = rock();
        r.p = Vector3::new(0.1, -0.2, 0.5);
        r.v = Vector3::new(5.0, 0.5, 2.0);
        let (p0, v0) = (r.p, r.v);
        let h = 1e-3;
        for _ in 0..500 {
            r.step(h, &Vector3::zeros(), &Vector3::zeros(), &G);
        }
        let t = 0.5;
        let exact = p0 + v0 * t + 0.5 * G * t * t;
        assert!((r.p - exact).norm() < 1e-12, "{}", (r.p - exact).norm());
        assert!((r.v - (v0 + G * t)).norm() < 1e-12);
    }

    #[test]
    fn constant_force_gives_its_acceleration() {
        let mut r = rock();
        let f = Vector3::new(1.0, -2.0, 4.0);
        for _ in 0..1000 {
            r.step(1e-3, &f, &Vector3::zeros(), &Vector3::zeros());
        }
        let a = f / r.mass;
        assert!((r.v - a).norm() < 1e-12, "after 1 s the velocity is a t");
        assert!((r.p - 0.5 * a).norm() < 1e-12);
    }

    #[test]
    fn spin_is_preserved_in_flight() {
        // pure spin about the symmetry axis: constant; a tumbling spin: angular momentum and
        // kinetic energy conserved
        let mut r = rock();
        r.q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -0.3);
        r.w = r.q * Vector3::new(0.0, 0.0, 2.0 * std::f64::consts::PI * 10.0);
        let w0 = r.w;
        for _ in 0..1000 {
            r.step(1e-3, &Vector3::zeros(), &Vector3::zeros(), &G);
        }
        assert!(
            (r.w - w0).norm() < 1e-9 * w0.norm(),
            "{}",
            (r.w - w0).norm()
        );
        let mut t = rock();
        t.w = Vector3::new(3.0, 1.0, 40.0);
        let l0 = t.angular_momentum();
        let e = |r: &FreeRock| {
            let wb = r.q.inverse() * r.w;
            0.5 * wb.dot(&r.inertia.component_mul(&wb))
        };
        let e0 = e(&t);
        for _ in 0..1000 {
            t.step(1e-3, &Vector3::zeros(), &Vector3::zeros(), &G);
        }
        assert!((t.angular_momentum() - l0).norm() < 1e-9 * l0.norm());
        assert!((e(&t) - e0).abs() < 1e-9 * e0);
    }

    #[test]
    fn a_torque_changes_angular_momentum_by_its_impulse() {
        let mut r = rock();
        let tau = Vector3::new(0.0, 1e-3, 0.0);
        for _ in 0..100 {
            r.step(1e-3, &Vector3::zeros(), &tau, &Vector3::zeros());
        }
        assert!((r.angular_momentum() - tau * 0.1).norm() < 1e-12);
    }
}
