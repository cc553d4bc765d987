//! Test FMU: a mass `m` on a spring `k` to a wall with damping `d`, pushed by the input force
//! `f_in`, and coupled by a spring-damper (`kc`, `dc`) to a partner whose position and velocity
//! arrive as inputs `x_in`, `v_in`:
//!
//! ```text
//! m x'' = f_in - k x - d v - kc (x - x_in) - dc (v - v_in)
//! f_c   = kc (x - x_in) + dc (v - v_in)        (the force the coupling exerts on the partner)
//! ```
//!
//! Two instances make the classic two-mass oscillator split across two FMUs: A (kc = 0)
//! takes `f_in` from B's `f_c`; B takes `x_in`, `v_in` from A. `f_c` depends directly on
//! `x_in` and `v_in` (direct feedthrough, declared in ModelStructure), so the master must
//! order B after A and iterate the initial values. Each step is exact for inputs held over
//! the step (the matrix exponential of the augmented linear system), so a co-simulation's
//! error is the coupling error alone, against the monolithic closed form.

use fmi2::model::{Causality::*, ModelInfo};
use fmi2::{Context, EventLog, Model, ModelError, Values};
use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

pub const VR_X: u32 = 0;
pub const VR_V: u32 = 1;
pub const VR_FC: u32 = 2;
pub const VR_F_IN: u32 = 3;
pub const VR_X_IN: u32 = 4;
pub const VR_V_IN: u32 = 5;
pub const VR_M: u32 = 6;
pub const VR_K: u32 = 7;
pub const VR_D: u32 = 8;
pub const VR_KC: u32 = 9;
pub const VR_DC: u32 = 10;
pub const VR_X0: u32 = 11;
pub const VR_V0: u32 = 12;

fmi2::export_fmu!(crate::Mass);
fmi2::export_fmu3!(crate::Mass);

/// Parameters of one mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub m: f64,
    pub k: f64,
    pub d: f64,
    pub kc: f64,
    pub dc: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Mass {
    p: Params,
    x: f64,
    v: f64,
}

/// One exact step of the mass with the inputs held: state (x, v) and the augmented constant
/// input 1 in e^(A h).
pub fn exact_step(
    p: &Params,
    x: f64,
    v: f64,
    f_in: f64,
    x_in: f64,
    v_in: f64,
    h: f64,
) -> (f64, f64) {
    let force = f_in + p.kc * x_in + p.dc * v_in;
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -(p.k + p.kc) / p.m, -(p.d + p.dc) / p.m, force / p.m, 0.0,
        0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0,
    );
    let y = (a * h).exp() * Vector4::new(x, v, 1.0, 0.0);
    (y[0], y[1])
}

impl Model for Mass {
    fn info() -> ModelInfo {
        let mut m = ModelInfo::new(
            "mass",
            "Test FMU: a mass on a spring, coupled to a partner by a spring-damper, stepped exactly",
        );
        m.default_stop = 10.0;
        m.default_step = 0.01;
        m.real(VR_X, "x", Output, "m")
            .doc("Position")
            .depends_on(&[]);
        m.real(VR_V, "v", Output, "m/s")
            .doc("Velocity")
            .depends_on(&[]);
        m.real(VR_FC, "f_c", Output, "N")
            .doc("Force of the coupling on the partner: kc (x - x_in) + dc (v - v_in)")
            .depends_on(&[VR_X_IN, VR_V_IN]);
        m.real(VR_F_IN, "f_in", Input, "N")
            .start(0.0)
            .doc("External force on the mass");
        m.real(VR_X_IN, "x_in", Input, "m")
            .start(0.0)
            .doc("Partner's position");
        m.real(VR_V_IN, "v_in", Input, "m/s")
            .start(0.0)
            .doc("Partner's velocity");
        m.real(VR_M, "m", Parameter, "kg")
            .start(1.0)
            .range(1e-6, 1e6)
            .doc("Mass");
        m.real(VR_K, "k", Parameter, "N/m")
            .start(1.0)
            .range(0.0, 1e9)
            .doc("Spring to the wall");
        m.real(VR_D, "d", Parameter, "N.s/m")
            .start(0.0)
            .range(0.0, 1e9)
            .doc("Damper to the wall");
        m.real(VR_KC, "kc", Parameter, "N/m")
            .start(0.0)
            .range(0.0, 1e9)
            .doc("Coupling spring to the partner");
        m.real(VR_DC, "dc", Parameter, "N.s/m")
            .start(0.0)
            .range(0.0, 1e9)
            .doc("Coupling damper to the partner");
        m.real(VR_X0, "x0", Parameter, "m")
            .start(0.0)
            .range(-1e6, 1e6)
            .doc("Initial position");
        m.real(VR_V0, "v0", Parameter, "m/s")
            .start(0.0)
            .range(-1e6, 1e6)
            .doc("Initial velocity");
        m.finish()
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Mass {
            p: Params {
                m: 1.0,
                k: 1.0,
                d: 0.0,
                kc: 0.0,
                dc: 0.0,
            },
            x: 0.0,
            v: 0.0,
        })
    }

    fn exit_initialization(
        &mut self,
        v: &Values,
        _t: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), String> {
        self.p = Params {
            m: v.real(VR_M),
            k: v.real(VR_K),
            d: v.real(VR_D),
            kc: v.real(VR_KC),
            dc: v.real(VR_DC),
        };
        self.x = v.real(VR_X0);
        self.v = v.real(VR_V0);
        Ok(())
    }

    fn update_outputs(&self, v: &mut Values, _t: f64) -> Result<(), String> {
        v.set_real(VR_X, self.x);
        v.set_real(VR_V, self.v);
        let fc = self.p.kc * (self.x - v.real(VR_X_IN)) + self.p.dc * (self.v - v.real(VR_V_IN));
        v.set_real(VR_FC, fc);
        Ok(())
    }

    fn do_step(
        &mut self,
        v: &mut Values,
        _t: f64,
        h: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), ModelError> {
        let (x, vel) = exact_step(
            &self.p,
            self.x,
            self.v,
            v.real(VR_F_IN),
            v.real(VR_X_IN),
            v.real(VR_V_IN),
            h,
        );
        if !(x.is_finite() && vel.is_finite()) {
            return Err(ModelError::Discard(format!("state overflows ({x}, {vel})")));
        }
        self.x = x;
        self.v = vel;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_undamped_mass_oscillates_in_closed_form() {
        let p = Params {
            m: 2.0,
            k: 8.0,
            d: 0.0,
            kc: 0.0,
            dc: 0.0,
        };
        let (mut x, mut v) = (0.3, 0.0);
        for _ in 0..1000 {
            (x, v) = exact_step(&p, x, v, 0.0, 0.0, 0.0, 1e-3);
        }
        // omega = 2 rad/s
        assert!((x - 0.3 * 2.0f64.cos()).abs() < 1e-12, "{x}");
        assert!((v + 0.6 * 2.0f64.sin()).abs() < 1e-12, "{v}");
        // a constant force settles at f / k with damping
        let p = Params { d: 3.0, ..p };
        let (mut x, mut v) = (0.0, 0.0);
        for _ in 0..200 {
            (x, v) = exact_step(&p, x, v, 4.0, 0.0, 0.0, 0.5);
        }
        assert!((x - 0.5).abs() < 1e-12 && v.abs() < 1e-12, "{x} {v}");
    }
}
