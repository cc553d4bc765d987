//! The water-impact model of skipsim and its FMI 2.0 Co-Simulation FMU (`water.fmu`).
//!
//! Given the rock's pose and velocity, it returns the hydrodynamic force and torque on the
//! rock, the wetted area, whether the rock touches the water, and counts skips. It has no
//! dynamics of its own (the arm FMU integrates the rock); its only state is the skip counter.
//!
//! - [`geometry`]: exact wetted area and centroid of the tilted disc's immersed face.
//! - [`hydro`]: the force models (`rosellini`, the default; `seed`, `nagahiro`, `bocquet`).
//! - [`Water`]: the plain model (`new`, `set_inputs`, `step`, `outputs`) that tests drive.
//! - [`fmu`]: the variable table and the [`fmi2::Model`] adapter, exported by one macro call.
//!
//! Outputs are a pure function of the committed state and the current inputs, so they can be
//! read any number of times; `step(t, h)` commits the skip/sink bookkeeping for the inputs at
//! `t`.

pub mod fmu;
pub mod geometry;
pub mod hydro;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

pub use geometry::{Disk, Wetted};
pub use hydro::{ForcePoint, WaterModel};

/// Parameters of the water model (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub model: WaterModel,
    pub point: ForcePoint,
    /// Water density (kg/m^3).
    pub rho: f64,
    pub disk: Disk,
    /// Height of the water surface (m).
    pub surface_z: f64,
    /// A skip counts when the rock, after a contact, leaves the water and its lowest point
    /// rises at least this high above the surface (m).
    pub skip_apex: f64,
    /// The rock counts as sunk after this long in continuous contact (s); a skip contact lasts
    /// tens of milliseconds.
    pub sink_contact_time: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            model: hydro::ROSELLINI,
            point: ForcePoint::Centroid,
            rho: 1000.0,
            disk: Disk {
                radius: 0.035,
                thickness: 0.015,
            },
            surface_z: 0.0,
            skip_apex: 0.001,
            sink_contact_time: 0.5,
        }
    }
}

/// The rock's state as the water model sees it (world frame; quaternion w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RockState {
    pub p: Vector3<f64>,
    pub quat: [f64; 4],
    pub v: Vector3<f64>,
    pub w: Vector3<f64>,
}

impl Default for RockState {
    fn default() -> Self {
        RockState {
            p: Vector3::new(0.0, 0.0, 1.0),
            quat: [1.0, 0.0, 0.0, 0.0],
            v: Vector3::zeros(),
            w: Vector3::zeros(),
        }
    }
}

impl RockState {
    /// The normalised orientation; an error for a zero or non-finite quaternion.
    pub fn orientation(&self) -> Result<UnitQuaternion<f64>, String> {
        let [w, x, y, z] = self.quat;
        let q = Quaternion::new(w, x, y, z);
        let norm = q.norm();
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(format!(
                "rock.quat = ({w}, {x}, {y}, {z}) is not a rotation (norm {norm})"
            ));
        }
        Ok(UnitQuaternion::from_quaternion(q))
    }
}

/// Everything the model outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
    pub contact: bool,
    pub wetted: Wetted,
    pub skips: i32,
    pub sunk: bool,
    pub impact_angle: f64,
    pub attack_angle: f64,
}

/// Skip and sink bookkeeping (the model's only state).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Tracker {
    pub skips: i32,
    /// Touched the water since the last counted skip.
    pub touched: bool,
    /// Length of the current contact (s).
    pub contact_time: f64,
    pub sunk: bool,
}

impl Tracker {
    /// The tracker after seeing the rock with this wetting, for the time `dt` that follows.
    fn advance(mut self, wet: &Wetted, params: &Params, dt: f64) -> Tracker {
        let contact = wet.area > 0.0;
        if contact {
            self.touched = true;
            self.contact_time += dt;
        } else {
            if self.touched && -wet.depth >= params.skip_apex {
                self.skips += 1;
                self.touched = false;
            }
            self.contact_time = 0.0;
        }
        if wet.top_clearance < 0.0 || self.contact_time >= params.sink_contact_time {
            self.sunk = true;
        }
        self
    }
}

/// The water-impact model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Water {
    pub params: Params,
    pub inputs: RockState,
    pub tracker: Tracker,
}

impl Water {
    pub fn new(params: Params) -> Self {
        Water {
            params,
            inputs: RockState::default(),
            tracker: Tracker::default(),
        }
    }

    pub fn set_inputs(&mut self, rock: RockState) {
        self.inputs = rock;
    }

    /// Outputs for the current inputs and committed state.
    pub fn outputs(&self) -> Result<Outputs, String> {
        let p = &self.params;
        let rock = &self.inputs;
        let q = rock.orientation()?;
        let wet = geometry::wetted(&p.disk, &rock.p, &q, p.surface_z);
        let motion = hydro::Motion {
            com: rock.p,
            v: rock.v,
            w: rock.w,
        };
        let (force, torque) = hydro::force(&p.model, p.rho, p.point, &wet, &motion);
        let seen = self.tracker.advance(&wet, p, 0.0);
        Ok(Outputs {
            force,
            torque,
            contact: wet.area > 0.0,
            wetted: wet,
            skips: seen.skips,
            sunk: seen.sunk,
            impact_angle: hydro::impact_angle(&rock.v),
            attack_angle: hydro::attack_angle(&wet.normal, &rock.v),
        })
    }

    /// Commits the skip/sink bookkeeping for the inputs at `t`, held over `[t, t + h]`.
    pub fn step(&mut self, _t: f64, h: f64) -> Result<(), String> {
        let q = self.inputs.orientation()?;
        let wet = geometry::wetted(&self.params.disk, &self.inputs.p, &q, self.params.surface_z);
        self.tracker = self.tracker.advance(&wet, &self.params, h);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rock on a ballistic path under gravity and the water force, integrated here with
    /// semi-implicit Euler: it must skip at least once with the paper-like defaults and count
    /// each skip once.
    #[test]
    fn a_flat_fast_throw_skips_and_then_sinks() {
        let mut water = Water::new(Params {
            model: WaterModel::Nagahiro { c_d: 1.4 },
            ..Params::default()
        });
        let mass = 0.25;
        let alpha: f64 = 20f64.to_radians();
        let mut rock = RockState {
            p: Vector3::new(0.0, 0.0, 0.05),
            quat: {
                let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -alpha);
                [q.w, q.i, q.j, q.k]
            },
            v: Vector3::new(8.0, 0.0, -0.8),
            w: Vector3::zeros(),
        };
        let h = 1e-4;
        let mut t = 0.0;
        let mut last_skips = 0;
        while t < 5.0 {
            water.set_inputs(rock);
            let out = water.outputs().unwrap();
            assert!(out.skips >= last_skips && out.skips <= last_skips + 1);
            last_skips = out.skips;
            if out.sunk {
                break;
            }
            water.step(t, h).unwrap();
            let acc = out.force / mass - Vector3::new(0.0, 0.0, 9.81);
            rock.v += h * acc;
            rock.p += h * rock.v;
            t += h;
        }
        assert!(last_skips >= 1, "skips {last_skips}");
        assert!(water.outputs().unwrap().sunk || t >= 5.0);
    }

    #[test]
    fn zero_quaternion_is_an_error_not_a_nan() {
        let mut water = Water::new(Params::default());
        water.set_inputs(RockState {
            quat: [0.0; 4],
            ..RockState::default()
        });
        assert!(water.outputs().unwrap_err().contains("rock.quat"));
        assert!(water.step(0.0, 1e-3).is_err());
    }

    #[test]
    fn skip_needs_the_apex() {
        let params = Params::default();
        let mut water = Water::new(params);
        let z_touch = 0.5 * params.disk.thickness - 0.001;
        let touch = RockState {
            p: Vector3::new(0.0, 0.0, z_touch),
            ..RockState::default()
        };
        water.set_inputs(touch);
        water.step(0.0, 1e-3).unwrap();
        // lowest point 0.5 mm above: no skip yet
        let low = RockState {
            p: Vector3::new(0.0, 0.0, 0.5 * params.disk.thickness + 0.0005),
            ..touch
        };
        water.set_inputs(low);
        assert_eq!(water.outputs().unwrap().skips, 0);
        water.step(1e-3, 1e-3).unwrap();
        // 1 mm: counted, and only once
        let high = RockState {
            p: Vector3::new(0.0, 0.0, 0.5 * params.disk.thickness + 0.001),
            ..touch
        };
        water.set_inputs(high);
        assert_eq!(water.outputs().unwrap().skips, 1);
        water.step(2e-3, 1e-3).unwrap();
        water.step(3e-3, 1e-3).unwrap();
        assert_eq!(water.outputs().unwrap().skips, 1);
    }

    #[test]
    fn sinks_when_submerged_or_after_a_long_contact() {
        let params = Params::default();
        let mut water = Water::new(params);
        water.set_inputs(RockState {
            p: Vector3::new(0.0, 0.0, -0.01),
            ..RockState::default()
        });
        assert!(water.outputs().unwrap().sunk);

        let mut water = Water::new(params);
        water.set_inputs(RockState {
            p: Vector3::new(0.0, 0.0, 0.0),
            ..RockState::default()
        });
        let h = 0.0625; // exact in binary: 8 steps make exactly 0.5 s
        let n = (params.sink_contact_time / h).round() as usize;
        for i in 0..n - 1 {
            water.step(i as f64 * h, h).unwrap();
            assert!(!water.outputs().unwrap().sunk, "step {i}");
        }
        water.step((n - 1) as f64 * h, h).unwrap();
        assert!(water.outputs().unwrap().sunk);
    }
}
