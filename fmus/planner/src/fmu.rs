//! The planner FMU (`planner.fmu`): the signal contract of docs/design.md around [`Machine`].
//!
//! The machine ticks at `control_period` inside each communication step, with the inputs held
//! over the step (zero-order hold); the outputs are the set-points of the last tick. The throw
//! is planned at fmi2ExitInitializationMode (tens of ms of solving; an infeasible request also
//! searches the largest feasible speed), so `plan.ok`, `plan.max_speed` and
//! `release.planned_v` are known from the start.

use std::path::PathBuf;

use fmi2::model::{Causality::*, ModelInfo};
use fmi2::{Context, EventLog, Model, ModelError, Values};
use models::{ArmModel, DEFAULT_Q0, DEFAULT_ROCK, N_JOINTS, Scene};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::machine::{Config, Inputs, Machine, Phase};
use crate::throw::{Release, Request};

/// Value references (unique across types; arrays consecutive).
pub mod vr {
    // inputs
    pub const Q: u32 = 0;
    pub const QD: u32 = 7;
    pub const WIDTH: u32 = 14;
    pub const FORCE: u32 = 15;
    pub const ROCK_P: u32 = 16;
    pub const ROCK_QUAT: u32 = 19;
    pub const ROCK_V: u32 = 23;
    // outputs
    pub const Q_CMD: u32 = 30;
    pub const QD_CMD: u32 = 37;
    pub const TAU_FF: u32 = 44;
    pub const WIDTH_CMD: u32 = 51;
    pub const FORCE_LIMIT: u32 = 52;
    pub const PHASE: u32 = 53;
    pub const PLANNED_V: u32 = 54;
    pub const RELEASE_TIME: u32 = 57;
    pub const PLAN_OK: u32 = 58;
    pub const MAX_SPEED: u32 = 59;
    pub const DURATION: u32 = 60;
    pub const FAILED: u32 = 61;
    pub const ATTEMPTS: u32 = 62;
    pub const LOADED: u32 = 63;
    pub const GAVE_UP: u32 = 64;
    // parameters
    pub const ROBOT: u32 = 70;
    pub const SPEED: u32 = 71;
    pub const HEIGHT: u32 = 72;
    pub const ATTACK: u32 = 73;
    pub const HEADING: u32 = 74;
    pub const ELEVATION: u32 = 75;
    pub const LIMITS: u32 = 76;
    pub const CONTROL_PERIOD: u32 = 77;
    pub const MOVE_SPEED: u32 = 78;
    pub const GRIP_FORCE: u32 = 79;
    pub const ROCK_RADIUS: u32 = 80;
    pub const ROCK_THICKNESS: u32 = 81;
    pub const ROCK_MASS: u32 = 82;
    pub const HOLD: u32 = 83;
    pub const LIMIT_TUMBLE: u32 = 84;
    pub const MAX_TUMBLE: u32 = 85;
    pub const MIN_DURATION: u32 = 86;
    pub const PLANNED_P: u32 = 87;
    pub const HAND: u32 = 90;
    pub const ROLL: u32 = 65;
    pub const LIMIT_ROLL: u32 = 91;
    pub const MAX_ROLL: u32 = 92;
    pub const LIMIT_SPIN: u32 = 93;
    pub const SPIN: u32 = 94;
    pub const PLANNED_SPIN: u32 = 66;
    pub const SPIN_CMD: u32 = 67;
}

/// The variable table of `planner.fmu`.
pub fn info() -> ModelInfo {
    use vr::*;
    let mut m = ModelInfo::new(
        "planner",
        "Planner/controller of the rock-skipping robot: pick (drag, grasp, lift), load-up and an optimised throw (skipsim)",
    );
    m.default_step = 1e-3;
    m.default_stop = 30.0;
    let robots: Vec<(&str, &str)> = ArmModel::ALL
        .iter()
        .map(|a| (a.name(), a.description()))
        .collect();
    m.enum_type("Robot", "Arm model", &robots);
    let hands: Vec<(&str, &str)> = models::Hand::ALL
        .iter()
        .map(|h| (h.name(), h.description()))
        .collect();
    m.enum_type("Hand", "End effector", &hands);
    let phases: Vec<(&str, &str)> = Phase::SEQUENCE
        .iter()
        .map(|p| (p.name(), p.description()))
        .collect();
    m.enum_type("Phase", "Planner phase", &phases);
    m.real_array(Q, "q", N_JOINTS, Input, "rad", |i, v| {
        v.start(DEFAULT_Q0[i]).doc("Measured joint positions");
    });
    m.real_array(QD, "qd", N_JOINTS, Input, "rad/s", |_, v| {
        v.start(0.0).doc("Measured joint velocities");
    });
    m.real(WIDTH, "gripper.width", Input, "m")
        .start(0.08)
        .doc("Measured distance between the finger pads");
    m.real(FORCE, "gripper.force", Input, "N")
        .start(0.0)
        .doc("Measured grip force (positive closing)");
    m.real_array(ROCK_P, "rock.p", 3, Input, "m", |i, v| {
        v.start(DEFAULT_ROCK.position[i])
            .doc("Rock position, world frame (perfect perception)");
    });
    m.real_array(ROCK_QUAT, "rock.quat", 4, Input, "1", |i, v| {
        v.start(if i == 0 { 1.0 } else { 0.0 })
            .doc("Rock orientation (w, x, y, z)");
    });
    m.real_array(ROCK_V, "rock.v", 3, Input, "m/s", |_, v| {
        v.start(0.0).doc("Rock velocity, world frame");
    });

    // outputs come from the last control tick: none depends directly on an input
    let none: [u32; 0] = [];
    m.real_array(Q_CMD, "q_cmd", N_JOINTS, Output, "rad", |i, v| {
        v.start(DEFAULT_Q0[i])
            .doc("Joint position set-point")
            .depends_on(&none);
    });
    m.real_array(QD_CMD, "qd_cmd", N_JOINTS, Output, "rad/s", |_, v| {
        v.doc("Joint velocity set-point").depends_on(&none);
    });
    m.real_array(TAU_FF, "tau_ff", N_JOINTS, Output, "N.m", |_, v| {
        v.doc("Feed-forward joint torque (gravity excluded: the arm's servo compensates it)")
            .depends_on(&none);
    });
    m.real(WIDTH_CMD, "gripper.width_cmd", Output, "m")
        .doc("Commanded distance between the finger pads")
        .depends_on(&none);
    m.real(FORCE_LIMIT, "gripper.force_limit", Output, "N")
        .doc("Grip force limit")
        .depends_on(&none);
    m.real(SPIN_CMD, "gripper.spin_cmd", Output, "rad/s")
        .doc("Speed of the thrower's spinner disc relative to its finger: from the seating on, what release.spin needs beyond the hand's own rate at release (0 for the WSG 50, or without release.limit_spin)")
        .depends_on(&none);
    m.enumeration(PHASE, "phase", Output, "Phase")
        .doc("The planner's phase: the Phase type's items, in the order a throw goes through them")
        .depends_on(&none);
    m.real_array(PLANNED_V, "release.planned_v", 3, Output, "m/s", |_, v| {
        v.doc("Planned velocity of the rock at release, world frame")
            .depends_on(&none);
    });
    m.real_array(PLANNED_P, "release.planned_p", 3, Output, "m", |_, v| {
        v.doc("Planned position of the grasp point (the rock's centre) at release, world frame")
            .depends_on(&none);
    });
    m.real(RELEASE_TIME, "release.time", Output, "s")
        .doc("Time of the release: planned once the throw started, -1 before")
        .depends_on(&none);
    m.real(ROLL, "release.roll", Output, "rad")
        .doc("Where the planned throw's load at release (gravity minus the rock's acceleration) pushes the rock in the hand: its angle in the rock's plane from the grasp frame's -y, into the hand (0: into the palm and the thrower's back stop; +-pi: out past the finger tips)")
        .depends_on(&none);
    m.real(PLANNED_SPIN, "release.planned_spin", Output, "rad/s")
        .doc("The planned throw's spin at release, which the rock leaves with: the hand's angular velocity about the rock's upward face normal, plus the thrower's spinner disc's")
        .depends_on(&none);
    m.boolean(PLAN_OK, "plan.ok", Output)
        .doc("The requested throw is feasible (with the limits when enforced)")
        .depends_on(&none);
    m.real(MAX_SPEED, "plan.max_speed", Output, "m/s")
        .doc("Largest feasible release speed for the release point (the requested speed when plan.ok)")
        .depends_on(&none);
    m.real(DURATION, "plan.duration", Output, "s")
        .doc("Duration of the planned throw, load-up to rest")
        .depends_on(&none);
    m.boolean(FAILED, "failed", Output)
        .doc("The pick failed twice (the reason is logged); the arm holds still")
        .depends_on(&none);
    m.integer(ATTEMPTS, "grasp.failures", Output)
        .doc("Failed grasp or drag attempts so far (one is retried)")
        .depends_on(&none);
    m.boolean(GAVE_UP, "gave_up", Output)
        .doc("The arm stopped without throwing: the pick failed or the throw is infeasible (the reason is logged)")
        .depends_on(&none);
    m.boolean(LOADED, "loaded", Output)
        .doc("At rest at the load-up posture, holding the rock, waiting for hold_at_load_up to clear")
        .depends_on(&none);

    m.enumeration(ROBOT, "robot", Parameter, "Robot")
        .start(1)
        .doc("Arm model: 1 iiwa7, 2 iiwa14 (must match the arm FMU's)");
    m.enumeration(HAND, "hand", Parameter, "Hand")
        .start(1)
        .doc("End effector: 1 wsg50, 2 thrower (must match the arm FMU's)");
    m.real(SPEED, "release.speed", Parameter, "m/s")
        .start(3.0)
        .range(0.1, 50.0)
        .tunable()
        .doc("Requested release speed of the rock (tunable until the throw starts: the throw is re-planned)");
    m.real(HEIGHT, "release.height", Parameter, "m")
        .start(0.5)
        .range(0.05, 1.5)
        .tunable()
        .doc("Release height of the rock's centre above z = 0 (within 5 mm)");
    m.real(ATTACK, "release.attack", Parameter, "rad")
        .start(20f64.to_radians())
        .range(-1.2, 1.2)
        .tunable()
        .doc("Attack angle: pitch of the rock's face along the heading, leading edge up (within 0.02 rad)");
    m.real(HEADING, "release.heading", Parameter, "rad")
        .start(0.0)
        .range(-1.0, 1.0)
        .tunable()
        .doc("Heading of the throw from +x towards +y");
    m.real(ELEVATION, "release.elevation", Parameter, "rad")
        .start(0.0)
        .range(-0.8, 0.8)
        .tunable()
        .doc("Elevation of the release velocity above the horizontal");
    m.boolean(LIMIT_TUMBLE, "release.limit_tumble", Parameter)
        .start(false)
        .tunable()
        .doc("Limit the hand's tumble rate at release (release.max_tumble): the rock keeps the hand's angular velocity, and tumble turns its attack angle in flight");
    m.real(MAX_TUMBLE, "release.max_tumble", Parameter, "rad/s")
        .start(crate::throw::DEFAULT_MAX_TUMBLE)
        .range(0.01, 100.0)
        .tunable()
        .doc("Largest tumble rate at release with release.limit_tumble: each component of the hand's angular velocity perpendicular to the rock's axis");
    m.boolean(LIMIT_SPIN, "release.limit_spin", Parameter)
        .start(false)
        .tunable()
        .doc("Throw with the spin release.spin at release: with the WSG 50 the swing is planned for it (the hand's angular velocity about the rock's face normal, which the rock keeps); with the thrower its spinner disc gives what the swing's own rate lacks, up to the drive's 150 rad/s; off: the spin is what the throw gives");
    m.real(SPIN, "release.spin", Parameter, "rad/s")
        .start(0.0)
        .range(-200.0, 200.0)
        .tunable()
        .doc("Spin at release with release.limit_spin, counter-clockwise seen from above (display unit rev/s), met within 2 % or 0.3 rad/s");
    m.boolean(LIMIT_ROLL, "release.limit_roll", Parameter)
        .start(false)
        .tunable()
        .doc("Plan the throw with the load at release pushing the rock into the hand, within release.max_roll of the grasp frame's -y (the thrower's back stop; docs/arm.md measures what it does)");
    m.real(MAX_ROLL, "release.max_roll", Parameter, "rad")
        .start(25f64.to_radians())
        .range(0.0, std::f64::consts::PI)
        .tunable()
        .doc("Largest angle of the load at release from into the hand when release.limit_roll is set (default: the thrower's V half-angle, 25 deg)");
    m.real(MIN_DURATION, "throw.min_duration", Parameter, "s")
        .start(0.2)
        .range(0.2, 2.0)
        .tunable()
        .doc("Shortest throw (load-up to rest) the planner may choose; with the limits off nothing else bounds the accelerations");
    m.boolean(HOLD, "hold_at_load_up", Parameter)
        .start(false)
        .tunable()
        .doc("Wait at rest at the load-up posture (output loaded) instead of throwing; clear it to throw. A sweep saves the state there and branches every throw from it");
    m.boolean(LIMITS, "limits", Parameter)
        .start(true)
        .doc("Plan within the arm's published position, velocity and acceleration limits");
    m.real(CONTROL_PERIOD, "control_period", Parameter, "s")
        .start(1e-3)
        .range(1e-4, 0.01)
        .doc("Period of the control loop (differential IK, set-points)");
    m.real(MOVE_SPEED, "move_speed", Parameter, "m/s")
        .start(0.15)
        .range(0.01, 1.0)
        .doc("Peak Cartesian speed of the pick moves");
    m.real(GRIP_FORCE, "grip_force", Parameter, "N")
        .start(40.0)
        .range(1.0, 80.0)
        .doc("Grip force limit of the grasps (Drake's WSG default 40 N)");
    m.real(ROCK_RADIUS, "rock.radius", Parameter, "m")
        .start(DEFAULT_ROCK.radius)
        .range(0.01, 0.05)
        .doc("Rock radius (as the arm FMU's: the grasp and the drag are laid out for it)");
    m.real(ROCK_THICKNESS, "rock.thickness", Parameter, "m")
        .start(DEFAULT_ROCK.thickness)
        .range(0.002, 0.05)
        .doc("Rock thickness (as the arm FMU's; the face grasp closes on it)");
    m.real(ROCK_MASS, "rock.mass", Parameter, "kg")
        .start(DEFAULT_ROCK.mass)
        .range(0.001, 2.0)
        .doc("Rock mass (as the arm FMU's; the feed-forward and the torque check carry it)");
    // at the end of initialisation every output follows from the measured posture (the
    // machine starts from it) and the parameters, none from the other inputs
    let knowns: Vec<u32> = (Q..Q + N_JOINTS as u32).chain(m.parameters()).collect();
    for v in m.variables.iter_mut().filter(|v| v.causality == Output) {
        v.initially_depends_on(&knowns);
    }
    m.finish()
}

/// The [`fmi2::Model`] adapter.
#[derive(Clone, Serialize, Deserialize)]
pub struct PlannerFmu {
    resources: PathBuf,
    machine: Option<Box<Machine>>,
    /// Start time and number of control ticks so far (tick k runs at t0 + k dt), and how many
    /// of the machine's events were logged.
    t0: f64,
    ticks: u64,
    logged: usize,
}

/// The release the (tunable) release parameters ask for. [`write_release`] is its inverse:
/// the two side by side, so that a release parameter is read and written in one place.
fn release(v: &Values) -> Release {
    use vr::*;
    Release {
        height: v.real(HEIGHT),
        speed: v.real(SPEED),
        attack: v.real(ATTACK),
        heading: v.real(HEADING),
        elevation: v.real(ELEVATION),
        max_tumble: v.boolean(LIMIT_TUMBLE).then(|| v.real(MAX_TUMBLE)),
        max_roll: v.boolean(LIMIT_ROLL).then(|| v.real(MAX_ROLL)),
        spin: v.boolean(LIMIT_SPIN).then(|| v.real(SPIN)),
        min_duration: v.real(MIN_DURATION),
    }
}

/// Sets the release parameters to `r` (a limit that is off keeps its last value).
fn write_release(v: &mut Values, r: &Release) {
    use vr::*;
    v.set_real(HEIGHT, r.height);
    v.set_real(SPEED, r.speed);
    v.set_real(ATTACK, r.attack);
    v.set_real(HEADING, r.heading);
    v.set_real(ELEVATION, r.elevation);
    for (on, value, limit) in [
        (LIMIT_TUMBLE, MAX_TUMBLE, r.max_tumble),
        (LIMIT_ROLL, MAX_ROLL, r.max_roll),
        (LIMIT_SPIN, SPIN, r.spin),
    ] {
        v.set_boolean(on, limit.is_some());
        if let Some(x) = limit {
            v.set_real(value, x);
        }
    }
    v.set_real(MIN_DURATION, r.min_duration);
}

/// The request of the release parameters, from the planner's load-up.
fn request(v: &Values) -> Request {
    let r = release(v);
    let mut req = Request::new(r.height, r.speed, r.attack);
    req.take_release(&r);
    req
}

fn inputs(v: &Values) -> Result<Inputs, String> {
    use vr::*;
    let [w, x, y, z] = v.reals::<4>(ROCK_QUAT);
    let quat = Quaternion::new(w, x, y, z);
    if quat.norm() < 1e-9 {
        return Err("rock.quat is not a rotation (zero norm)".into());
    }
    Ok(Inputs {
        q: v.reals::<N_JOINTS>(Q),
        qd: v.reals::<N_JOINTS>(QD),
        width: v.real(WIDTH),
        force: v.real(FORCE),
        rock_p: Vector3::from(v.reals::<3>(ROCK_P)),
        rock_quat: UnitQuaternion::new_normalize(quat),
        rock_v: Vector3::from(v.reals::<3>(ROCK_V)),
    })
}

impl Model for PlannerFmu {
    fn info() -> ModelInfo {
        info()
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let dir = ctx.require_resources()?;
        Scene::load(dir).map_err(|e| e.to_string())?;
        Ok(PlannerFmu {
            resources: dir.to_path_buf(),
            machine: None,
            t0: 0.0,
            ticks: 0,
            logged: 0,
        })
    }

    fn exit_initialization(
        &mut self,
        v: &Values,
        time: f64,
        log: &mut dyn EventLog,
    ) -> Result<(), String> {
        use vr::*;
        let mut scene = Scene::load(&self.resources).map_err(|e| e.to_string())?;
        scene.gripper.hand = models::Hand::from_enumeration(v.integer(HAND));
        scene.gripper.hand.fits(v.real(ROCK_RADIUS))?;
        scene.rock.radius = v.real(ROCK_RADIUS);
        scene.rock.thickness = v.real(ROCK_THICKNESS);
        scene.rock.mass = v.real(ROCK_MASS);
        // the rock lies on the table
        scene.rock.position[2] = scene.table.top() + scene.rock.thickness / 2.0;
        let model = ArmModel::from_enumeration(v.integer(ROBOT));
        let mut req = request(v);
        req.limits = v.boolean(LIMITS);
        let mut cfg = Config::new(model, req);
        cfg.hold_at_load_up = v.boolean(HOLD);
        cfg.dt = v.real(CONTROL_PERIOD);
        cfg.move_speed = v.real(MOVE_SPEED);
        cfg.grip_force = v.real(GRIP_FORCE);
        // the set-points start at the measured posture the master passed in
        let q0 = v.reals::<N_JOINTS>(Q);
        let machine = Machine::new(&scene, cfg, q0)?;
        for e in &machine.events {
            log.event(&e.message);
        }
        self.logged = machine.events.len();
        self.machine = Some(Box::new(machine));
        self.t0 = time;
        self.ticks = 0;
        Ok(())
    }

    fn update_outputs(&self, out: &mut Values, _time: f64) -> Result<(), String> {
        use vr::*;
        let Some(m) = &self.machine else {
            // initialisation mode: hold the measured posture, fingers open
            out.set_reals(Q_CMD, &out.reals::<N_JOINTS>(Q));
            out.set_reals(QD_CMD, &[0.0; N_JOINTS]);
            out.set_reals(TAU_FF, &[0.0; N_JOINTS]);
            out.set_real(WIDTH_CMD, 0.11);
            out.set_real(FORCE_LIMIT, out.real(GRIP_FORCE));
            out.set_real(SPIN_CMD, 0.0);
            out.set_real(RELEASE_TIME, -1.0);
            return Ok(());
        };
        let c = m.commands();
        out.set_reals(Q_CMD, &c.q);
        out.set_reals(QD_CMD, &c.qd);
        out.set_reals(TAU_FF, &c.tau_ff);
        out.set_real(WIDTH_CMD, c.width);
        out.set_real(FORCE_LIMIT, c.force_limit);
        out.set_real(SPIN_CMD, c.spin);
        out.set_integer(PHASE, m.phase().item());
        out.set_reals(PLANNED_V, m.plan.solution.release_v.as_slice());
        out.set_reals(PLANNED_P, m.plan.solution.release_p.as_slice());
        out.set_real(RELEASE_TIME, m.planned_release_time().unwrap_or(-1.0));
        out.set_boolean(PLAN_OK, m.plan.ok);
        out.set_real(ROLL, m.plan.solution.release_roll);
        out.set_real(PLANNED_SPIN, m.planned_spin());
        out.set_real(MAX_SPEED, m.plan.max_speed);
        out.set_real(DURATION, m.plan.solution.duration);
        out.set_boolean(FAILED, m.failure.is_some());
        out.set_integer(ATTEMPTS, m.attempts as i32);
        out.set_boolean(LOADED, m.loaded());
        out.set_boolean(
            GAVE_UP,
            m.phase() == Phase::Idle && m.release_time.is_none(),
        );
        Ok(())
    }

    fn do_step(
        &mut self,
        v: &mut Values,
        time: f64,
        h: f64,
        log: &mut dyn EventLog,
    ) -> Result<(), ModelError> {
        use vr::*;
        let inp = inputs(v)?;
        let m = self
            .machine
            .as_mut()
            .ok_or_else(|| ModelError::Error("not initialised".into()))?;
        // at most MAX_INTERNAL_STEPS ticks, checked before anything changes
        fmi2::model::internal_steps(h, m.cfg.dt, "control ticks")?;
        // tunable parameters: a changed release request is re-planned before the throw starts
        m.cfg.hold_at_load_up = v.boolean(HOLD);
        let asked = release(v);
        if !m.cfg.throw.same_release(&asked)
            && let Err(e) = m.retarget(time, &asked)
        {
            // keep the FMU's parameters equal to the request in force
            write_release(v, &m.cfg.throw.release());
            log.event(&format!("t = {time:.3} s: release parameters ignored: {e}"));
        }
        let end = time + h;
        // a tick at every multiple of the control period inside [time, time + h), at most
        // MAX_INTERNAL_STEPS of them
        let dt = m.cfg.dt;
        let eps = 1e-9 * dt;
        loop {
            let t = self.t0 + self.ticks as f64 * dt;
            if t >= end - eps {
                break;
            }
            m.tick(t.max(time), &inp);
            self.ticks += 1;
        }
        for e in &m.events[self.logged..] {
            log.event(&format!(
                "t = {:.3} s [{}] {}",
                e.time,
                e.phase.name(),
                e.message
            ));
        }
        self.logged = m.events.len();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The release parameters are read and written as one: what `write_release` sets,
    /// `release` reads back, with each limit on and off.
    #[test]
    fn the_release_parameters_read_back_as_written() {
        let mut v = info().start_values();
        for (tumble, roll, spin) in [(None, None, None), (Some(1.5), Some(0.3), Some(125.0))] {
            let r = Release {
                height: 0.55,
                speed: 3.9,
                attack: 0.26,
                heading: 0.1,
                elevation: -0.05,
                max_tumble: tumble,
                max_roll: roll,
                spin,
                min_duration: 0.3,
            };
            write_release(&mut v, &r);
            assert_eq!(release(&v), r);
            assert!(request(&v).same_release(&r));
        }
    }

    #[test]
    fn defaults_match_the_shipped_scene() {
        let scene = Scene::load(models::data_dir()).unwrap();
        assert_eq!(DEFAULT_Q0, scene.robot.q0);
        let m = info();
        assert!(m.variables.iter().any(|v| v.name == "release.planned_v[3]"));
    }
}
