//! The water FMU: variable table (the signal contract of docs/design.md) and the adapter that maps
//! FMI values onto [`Water`].

use fmi2::model::{Causality::*, ModelInfo};
use fmi2::{Context, EventLog, Model, ModelError, Values};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::{Disk, ForcePoint, Params, RockState, Water, WaterModel};

/// Value references (unique across types). Arrays take consecutive references.
pub mod vr {
    // inputs
    pub const ROCK_P: u32 = 0; // ..=2
    pub const ROCK_QUAT: u32 = 3; // ..=6
    pub const ROCK_V: u32 = 7; // ..=9
    pub const ROCK_W: u32 = 10; // ..=12
    // outputs
    pub const ROCK_F: u32 = 13; // ..=15
    pub const ROCK_TAU: u32 = 16; // ..=18
    pub const CONTACT: u32 = 19;
    pub const WETTED_AREA: u32 = 20;
    pub const SKIPS: u32 = 21;
    pub const SUNK: u32 = 22;
    pub const IMPACT_ANGLE: u32 = 23;
    pub const ATTACK_ANGLE: u32 = 24;
    pub const DEPTH: u32 = 25;
    // parameters
    pub const MODEL: u32 = 30;
    pub const FORCE_POINT: u32 = 31;
    pub const RHO: u32 = 32;
    pub const C_D: u32 = 33;
    pub const D: u32 = 34;
    pub const NAGAHIRO_C_D: u32 = 35;
    pub const BOCQUET_C_L: u32 = 36;
    pub const BOCQUET_C_F: u32 = 37;
    pub const ROCK_RADIUS: u32 = 38;
    pub const ROCK_THICKNESS: u32 = 39;
    pub const SURFACE_Z: u32 = 40;
    pub const SKIP_APEX: u32 = 41;
    pub const SINK_CONTACT_TIME: u32 = 42;
    pub const ROSELLINI_C_P: u32 = 43;
    pub const ROSELLINI_NU: u32 = 44;
    pub const ROSELLINI_PILE_UP: u32 = 45;
}

/// The variable table of `water.fmu`.
pub fn info() -> ModelInfo {
    use vr::*;
    let mut m = ModelInfo::new(
        "water",
        "Hydrodynamic force on a skipping stone crossing a flat water surface (skipsim)",
    );
    m.default_step = 1e-4;
    m.default_stop = 1.0;
    m.enum_type(
        "WaterModel",
        "Water-impact force model",
        &[
            (
                "seed",
                "The paper's drag model, 3-D corrected: rho C_D S |V|^2 max(0, -V^.n) n - D V",
            ),
            (
                "nagahiro",
                "Nagahiro & Hayakawa (PRL 2005): 1/2 C_D rho S (V.n)^2 n while V.n < 0",
            ),
            (
                "bocquet",
                "Bocquet (AJP 2003): 1/2 rho |V|^2 S (C_L n - C_f t), a constant lift coefficient",
            ),
            (
                "rosellini",
                "The default, validated (docs/water.md): Rosellini et al. (JFM 2005) 1/2 C_p rho S |V| max(0, -v_cp.n) n, skin friction (ITTC-1957) within the face, at the wetted centroid",
            ),
        ],
    );
    m.enum_type(
        "ForcePoint",
        "Where the water force acts",
        &[
            (
                "com",
                "At the rock's centre of mass (no torque; as the paper)",
            ),
            (
                "centroid",
                "At the centroid of the wetted area (gives a pitching torque)",
            ),
        ],
    );

    let inputs: Vec<u32> = (ROCK_P..=ROCK_W + 2).collect();
    // the water surface is flat and unbounded: nothing depends on where the stone is over
    // it (rock.p[1], rock.p[2]), only on its height, orientation and velocity (tested by
    // perturbation: tests/test_dependencies.py)
    let pose: Vec<u32> = (ROCK_P + 2..ROCK_V).collect();
    // the force and torque: also the rotation about a horizontal axis (the rosellini model's
    // centre of pressure moves with it). Not rock.w[3]: the centre of pressure lies on the
    // face's steepest line through its centre, and a turn about the vertical moves it along
    // the horizontal waterline, never into the water (exactly: w_z e_z . (r x n) = 0).
    let pose_vel_rot: Vec<u32> = (ROCK_P + 2..=ROCK_W + 1).collect();
    let start_p = [0.0, 0.0, 1.0];
    m.real_array(ROCK_P, "rock.p", 3, Input, "m", |i, v| {
        v.start(start_p[i])
            .doc("Rock centre of mass position, world frame (z up)");
    });
    m.real_array(ROCK_QUAT, "rock.quat", 4, Input, "1", |i, v| {
        v.start(if i == 0 { 1.0 } else { 0.0 })
            .doc("Rock orientation quaternion (w, x, y, z), body z = disc axis; normalised on use");
    });
    m.real_array(ROCK_V, "rock.v", 3, Input, "m/s", |_, v| {
        v.start(0.0)
            .doc("Rock centre of mass velocity, world frame");
    });
    m.real_array(ROCK_W, "rock.w", 3, Input, "rad/s", |_, v| {
        v.start(0.0)
            .doc("Rock angular velocity, world frame (the rosellini model: the face's pitch and roll rates)");
    });

    m.real_array(ROCK_F, "rock.f", 3, Output, "N", |_, v| {
        v.doc("Water force on the rock, world frame")
            .depends_on(&pose_vel_rot);
    });
    // the rotation only scales the pressure along n, and (c - p) x n is horizontal: the
    // vertical torque does not move with it
    let pose_vel: Vec<u32> = (ROCK_P + 2..ROCK_W).collect();
    m.real_array(ROCK_TAU, "rock.tau", 3, Output, "N.m", |i, v| {
        v.doc("Water torque on the rock about its centre of mass, world frame (zero with force_point = com)")
            .depends_on(if i == 2 { &pose_vel } else { &pose_vel_rot });
    });
    m.boolean(CONTACT, "contact", Output)
        .doc("The rock's lower face touches the water")
        .depends_on(&pose);
    m.real(WETTED_AREA, "wetted_area", Output, "m2")
        .doc("Immersed area of the rock's lower face (exact circular segment)")
        .depends_on(&pose);
    m.integer(SKIPS, "skips", Output)
        .doc("Skips so far: exits from the water whose lowest point rose at least skip_apex")
        .depends_on(&pose);
    m.boolean(SUNK, "sunk", Output)
        .doc("Fully submerged, or in contact for longer than sink_contact_time")
        .depends_on(&pose);
    m.real(IMPACT_ANGLE, "impact_angle", Output, "rad")
        .doc("Angle of the velocity below the horizontal, atan2(-v_z, |v_xy|)")
        .depends_on(&(ROCK_V..ROCK_W).collect::<Vec<_>>());
    m.real(ATTACK_ANGLE, "attack_angle", Output, "rad")
        .doc("Pitch of the wetted face along the horizontal direction of travel, leading edge up positive")
        // the horizontal direction of travel: not v_z
        .depends_on(&(ROCK_QUAT..ROCK_V + 2).collect::<Vec<_>>());
    m.real(DEPTH, "depth", Output, "m")
        .doc("Immersion depth of the rock's lowest point (negative: clearance above the water)")
        .depends_on(&pose);
    debug_assert_eq!(inputs.len(), 13);

    m.enumeration(MODEL, "model", Parameter, "WaterModel")
        .start(4)
        .tunable()
        .doc("Force model: 1 seed, 2 nagahiro, 3 bocquet, 4 rosellini (the default)");
    m.enumeration(FORCE_POINT, "force_point", Parameter, "ForcePoint")
        .start(2)
        .tunable()
        .doc("Point of application: 1 com (as the paper), 2 centroid of the wetted area (the default)");
    m.real(RHO, "rho", Parameter, "kg/m3")
        .start(1000.0)
        .range(500.0, 2000.0)
        .tunable()
        .doc("Water density");
    m.real(C_D, "C_D", Parameter, "1")
        .start(0.5)
        .range(0.0, 10.0)
        .tunable()
        .doc("Drag coefficient of the seed model (the paper: 0.5)");
    m.real(D, "D", Parameter, "N.s/m")
        .start(0.15)
        .range(0.0, 100.0)
        .tunable()
        .doc("Linear damping of the seed model while wetted (the paper's cited value does not transfer; about 0.15 N s/m is defensible)");
    m.real(NAGAHIRO_C_D, "nagahiro.C_D", Parameter, "1")
        .start(1.4)
        .range(0.0, 10.0)
        .tunable()
        .doc("Normal-force coefficient of the Nagahiro-Hayakawa model (about 1.4)");
    m.real(BOCQUET_C_L, "bocquet.C_L", Parameter, "1")
        .start(1.0)
        .range(0.0, 10.0)
        .tunable()
        .doc("Lift coefficient of the Bocquet model (Bocquet: about 1)");
    m.real(BOCQUET_C_F, "bocquet.C_f", Parameter, "1")
        .start(0.02)
        .range(0.0, 1.0)
        .tunable()
        .doc("Skin-friction coefficient of the Bocquet model (0.01-0.05)");
    m.real(ROSELLINI_C_P, "rosellini.C_p", Parameter, "1")
        .start(1.0)
        .range(0.0, 10.0)
        .tunable()
        .doc("Pressure coefficient of the rosellini model (Rosellini et al. 2005 measured 1)");
    m.real(ROSELLINI_NU, "rosellini.nu", Parameter, "m2/s")
        .start(1.0e-6)
        .range(1e-7, 1e-3)
        .tunable()
        .doc("Kinematic viscosity of the water, for the skin friction's Reynolds number (20 deg C: 1.0e-6)");
    m.real(ROSELLINI_PILE_UP, "rosellini.pile_up", Parameter, "1")
        .start(crate::hydro::WAGNER_3D)
        .range(1.0, 3.0)
        .tunable()
        .doc("How far up the face the water rises ahead of it, in the undisturbed surface's wetted length (Wagner in 3-D: 4/pi; in 2-D: pi/2; 1: no rise)");
    m.real(ROCK_RADIUS, "rock.radius", Parameter, "m")
        .start(0.035)
        .range(0.001, 1.0)
        .tunable()
        .doc("Rock (disc) radius (the paper: 0.035 m)");
    m.real(ROCK_THICKNESS, "rock.thickness", Parameter, "m")
        .start(0.015)
        .range(0.0002, 0.5)
        .tunable()
        .doc("Rock (disc) thickness (the paper: 0.015 m)");
    m.real(SURFACE_Z, "surface_z", Parameter, "m")
        .start(0.0)
        .range(-1000.0, 1000.0)
        .tunable()
        .doc("Height of the water surface, world frame");
    m.real(SKIP_APEX, "skip_apex", Parameter, "m")
        .start(0.001)
        .range(0.0, 0.1)
        .tunable()
        .doc("A skip counts once the rock's lowest point rises this high after a contact");
    m.real(SINK_CONTACT_TIME, "sink_contact_time", Parameter, "s")
        .start(0.5)
        .range(0.001, 1000.0)
        .tunable()
        .doc(
            "Continuous contact longer than this counts as sunk (a skip contact lasts tens of ms)",
        );
    // at the end of initialisation: the same inputs as at every step, and the parameters
    let params = m.parameters();
    for v in m.variables.iter_mut().filter(|v| v.causality == Output) {
        let mut knowns = match &v.dependencies {
            fmi2::model::Dependencies::On(d) => d.clone(),
            fmi2::model::Dependencies::AllInputs => inputs.clone(),
        };
        knowns.extend_from_slice(&params);
        v.initially_depends_on(&knowns);
    }
    m.finish()
}

/// A parameter's value as a host sets it: a Real, or an enumeration by its item's name.
#[derive(Debug, Clone, PartialEq)]
pub enum Setting {
    Real(f64),
    Item(String),
}

/// The parameter values (the FMU's variable names) that give the FMU the model `p`, but for
/// the disc (`rock.radius`, `rock.thickness`: a quantity of the whole system, which hosts set
/// once for every FMU). The inverse of what the FMU reads ([`WaterFmu`]'s `params`), written
/// beside it so that the two change together (tested as a round trip for every model).
pub fn parameter_values(p: &Params) -> Vec<(String, Setting)> {
    use vr::*;
    let (model, mut reals) = match p.model {
        WaterModel::Seed { c_d, damping } => (1, vec![(C_D, c_d), (D, damping)]),
        WaterModel::Nagahiro { c_d } => (2, vec![(NAGAHIRO_C_D, c_d)]),
        WaterModel::Bocquet { c_l, c_f } => (3, vec![(BOCQUET_C_L, c_l), (BOCQUET_C_F, c_f)]),
        WaterModel::Rosellini { c_p, nu, pile_up } => (
            4,
            vec![
                (ROSELLINI_C_P, c_p),
                (ROSELLINI_NU, nu),
                (ROSELLINI_PILE_UP, pile_up),
            ],
        ),
    };
    let point = match p.point {
        ForcePoint::Com => 1,
        ForcePoint::Centroid => 2,
    };
    reals.extend([
        (RHO, p.rho),
        (SURFACE_Z, p.surface_z),
        (SKIP_APEX, p.skip_apex),
        (SINK_CONTACT_TIME, p.sink_contact_time),
    ]);
    let m = info();
    let var = |vr: u32| {
        m.variables
            .iter()
            .find(|v| v.vr == vr)
            .expect("the parameter is in the table")
    };
    let item = |vr: u32, value: i32| {
        let v = var(vr);
        let name = m
            .enum_type_of(v)
            .and_then(|t| t.name_of(value))
            .expect("an item of the variable's enumeration");
        (v.name.clone(), Setting::Item(name.to_string()))
    };
    let mut out = vec![item(MODEL, model), item(FORCE_POINT, point)];
    out.extend(
        reals
            .into_iter()
            .map(|(vr, x)| (var(vr).name.clone(), Setting::Real(x))),
    );
    out
}

/// The [`fmi2::Model`] adapter: parameters and inputs are read from the value store before
/// each computation, so tunable parameters take effect at once.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WaterFmu {
    water: Water,
}

impl WaterFmu {
    fn params(v: &Values) -> Params {
        use vr::*;
        let model = match v.integer(MODEL) {
            2 => WaterModel::Nagahiro {
                c_d: v.real(NAGAHIRO_C_D),
            },
            1 => WaterModel::Seed {
                c_d: v.real(C_D),
                damping: v.real(D),
            },
            3 => WaterModel::Bocquet {
                c_l: v.real(BOCQUET_C_L),
                c_f: v.real(BOCQUET_C_F),
            },
            _ => WaterModel::Rosellini {
                c_p: v.real(ROSELLINI_C_P),
                nu: v.real(ROSELLINI_NU),
                pile_up: v.real(ROSELLINI_PILE_UP),
            },
        };
        Params {
            model,
            point: if v.integer(FORCE_POINT) == 1 {
                ForcePoint::Com
            } else {
                ForcePoint::Centroid
            },
            rho: v.real(RHO),
            disk: Disk {
                radius: v.real(ROCK_RADIUS),
                thickness: v.real(ROCK_THICKNESS),
            },
            surface_z: v.real(SURFACE_Z),
            skip_apex: v.real(SKIP_APEX),
            sink_contact_time: v.real(SINK_CONTACT_TIME),
        }
    }

    fn rock(v: &Values) -> RockState {
        use vr::*;
        RockState {
            p: Vector3::from(v.reals::<3>(ROCK_P)),
            quat: v.reals::<4>(ROCK_QUAT),
            v: Vector3::from(v.reals::<3>(ROCK_V)),
            w: Vector3::from(v.reals::<3>(ROCK_W)),
        }
    }

    /// A copy of the model with the parameters and inputs currently in the value store.
    fn with_values(&self, v: &Values) -> Water {
        let mut w = self.water.clone();
        w.params = Self::params(v);
        w.set_inputs(Self::rock(v));
        w
    }
}

impl Model for WaterFmu {
    fn info() -> ModelInfo {
        info()
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(WaterFmu {
            water: Water::new(Params::default()),
        })
    }

    fn exit_initialization(
        &mut self,
        values: &Values,
        _time: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), String> {
        let w = self.with_values(values);
        if w.params.disk.thickness > 2.0 * w.params.disk.radius {
            return Err(format!(
                "rock.thickness {} m is larger than the rock's diameter {} m: not a disc",
                w.params.disk.thickness,
                2.0 * w.params.disk.radius
            ));
        }
        w.outputs()?;
        self.water = w;
        Ok(())
    }

    fn update_outputs(&self, values: &mut Values, _time: f64) -> Result<(), String> {
        use vr::*;
        let out = self.with_values(values).outputs()?;
        values.set_reals(ROCK_F, out.force.as_slice());
        values.set_reals(ROCK_TAU, out.torque.as_slice());
        values.set_boolean(CONTACT, out.contact);
        values.set_real(WETTED_AREA, out.wetted.area);
        values.set_integer(SKIPS, out.skips);
        values.set_boolean(SUNK, out.sunk);
        values.set_real(IMPACT_ANGLE, out.impact_angle);
        values.set_real(ATTACK_ANGLE, out.attack_angle);
        values.set_real(DEPTH, out.wetted.depth);
        Ok(())
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        time: f64,
        h: f64,
        log: &mut dyn EventLog,
    ) -> Result<(), ModelError> {
        let mut w = self.with_values(values);
        let before = w.tracker;
        w.step(time, h)?;
        let after = w.tracker;
        if after.skips > before.skips {
            log.event(&format!("skip {} at t = {time:.6} s", after.skips));
        }
        if after.sunk && !before.sunk {
            log.event(&format!(
                "rock sunk at t = {time:.6} s after {} skips",
                after.skips
            ));
        }
        self.water = w;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `parameter_values` is the inverse of what the FMU reads: set into the FMU's start
    /// values, every model and force point reads back as itself.
    #[test]
    fn parameter_values_read_back_as_the_model() {
        let m = info();
        let models = [
            WaterModel::Seed {
                c_d: 0.8,
                damping: 0.1,
            },
            WaterModel::Nagahiro { c_d: 1.1 },
            WaterModel::Bocquet { c_l: 0.7, c_f: 0.2 },
            WaterModel::Rosellini {
                c_p: 1.2,
                nu: 2e-6,
                pile_up: 1.3,
            },
        ];
        for model in models {
            for point in [ForcePoint::Com, ForcePoint::Centroid] {
                let mut v = m.start_values();
                let disk = WaterFmu::params(&v).disk;
                let p = Params {
                    model,
                    point,
                    rho: 998.0,
                    disk,
                    surface_z: 0.01,
                    skip_apex: 0.002,
                    sink_contact_time: 0.7,
                };
                for (name, setting) in parameter_values(&p) {
                    let var = m.by_name(&name).expect(&name);
                    match setting {
                        Setting::Real(x) => v.set_real(var.vr, x),
                        Setting::Item(item) => {
                            let t = m.enum_type_of(var).expect("an enumeration");
                            v.set_integer(var.vr, t.value_of(&item).expect("an item"));
                        }
                    }
                }
                assert_eq!(WaterFmu::params(&v), p, "{model:?} {point:?}");
            }
        }
    }

    #[test]
    fn table_is_well_formed_and_matches_the_contract() {
        let m = info();
        for name in [
            "rock.p[1]",
            "rock.quat[4]",
            "rock.v[3]",
            "rock.w[3]",
            "rock.f[1]",
            "rock.tau[3]",
            "contact",
            "wetted_area",
            "skips",
            "sunk",
            "impact_angle",
            "attack_angle",
            "model",
            "rho",
            "C_D",
            "D",
            "rock.radius",
            "rock.thickness",
            "surface_z",
        ] {
            assert!(m.by_name(name).is_some(), "missing {name}");
        }
        // the defaults of the table are the defaults of the plain model
        let fmu = WaterFmu::instantiate(&Context {
            instance_name: "t".into(),
            resources: None,
            resource_error: None,
        })
        .unwrap();
        assert_eq!(WaterFmu::params(&m.start_values()), fmu.water.params);
        assert_eq!(WaterFmu::rock(&m.start_values()), RockState::default());
    }

    #[test]
    fn guid_is_stable_and_tracks_the_table() {
        let a = info();
        assert_eq!(a.guid(), info().guid());
        let mut b = info();
        b.variables[0].name = "rock.position[1]".into();
        assert_ne!(a.guid(), b.guid());
    }

    #[test]
    fn description_round_trips_through_xml() {
        let md = info().description();
        let xml = md.to_xml().unwrap();
        let back = fmi2::ModelDescription::from_xml(&xml).unwrap();
        assert_eq!(md, back);
    }
}
