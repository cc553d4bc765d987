//! `skipsim plan`: the throw planner as a command, without simulating.

use crate::error::Error;
use std::time::Instant;

use clap::{Args, ValueEnum};
use models::{Arm, ArmModel, Hand, Scene};
use planner::bspline::Spline;
use planner::kinematics::Kinematics;
use planner::machine::{for_hand, plan_throw, throw_grasp};
use planner::task::Geometry;
use planner::throw::{self, Request};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Robot {
    Iiwa7,
    Iiwa14,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum HandArg {
    Wsg50,
    Thrower,
}

#[derive(Debug, Clone, Args)]
// a negative number is a value, not an option: `--heading -10` (checked like any other)
#[command(allow_negative_numbers = true)]
pub struct PlanArgs {
    /// Arm model.
    #[arg(long, value_enum, default_value = "iiwa7")]
    pub robot: Robot,
    /// End effector (the FMUs' `hand`): the thrower throws the stone seated on its back stop,
    /// 57 mm nearer the wrist than the WSG 50's face grasp, and a --spin request is its
    /// spinner's to give (the swing is planned without it).
    #[arg(long, value_enum, default_value = "wsg50")]
    pub hand: HandArg,
    /// Release speed (m/s; the planner FMU's release.speed range).
    #[arg(long)]
    pub speed: f64,
    /// Release height of the rock's centre (m).
    #[arg(long, default_value_t = 0.5)]
    pub height: f64,
    /// Attack angle: pitch of the rock's face along the heading, leading edge up (deg).
    #[arg(long, default_value_t = 20.0)]
    pub attack: f64,
    /// Heading of the throw from +x towards +y (deg).
    #[arg(long, default_value_t = 0.0)]
    pub heading: f64,
    /// Launch elevation above the horizontal (deg).
    #[arg(long, default_value_t = 0.0)]
    pub elevation: f64,
    /// Plan with the load at release pushing the stone into the hand, within this angle of
    /// the grasp frame's -y (deg; the planner FMU's release.limit_roll and release.max_roll:
    /// the thrower's back stop holds such a load, 25 deg); default: the roll is free.
    #[arg(long)]
    pub max_roll: Option<f64>,
    /// Spin at release (rev/s, counter-clockwise seen from above; the planner FMU's
    /// release.limit_spin and release.spin): the hand's angular velocity about the rock's face
    /// normal, which the rock keeps; default: the spin is what the throw gives.
    #[arg(long)]
    pub spin: Option<f64>,
    /// Enforce the published joint limits.
    #[arg(long, value_enum, default_value = "on")]
    pub limits: OnOff,
    /// Skip the search for the largest feasible speed (it costs several solves).
    #[arg(long)]
    pub no_max_speed: bool,
    /// Let the optimiser choose the load-up posture too (reported as `load_up`); by default
    /// the throw starts from the planner's fixed load-up posture.
    #[arg(long)]
    pub free_load_up: bool,
}

/// Checks `--option x` (in the unit people type, `to_si` converting it) as the planner FMU
/// checks its parameter `var`: refused in the FMU's own words, so that `skipsim plan` accepts
/// exactly what the FMU would be set.
fn planner_value(
    info: &fmi2::model::ModelInfo,
    option: &str,
    var: &str,
    x: f64,
    to_si: f64,
) -> Result<f64, Error> {
    let v = info
        .by_name(var)
        .ok_or_else(|| Error::scenario(format!("the planner FMU has no `{var}`")))?;
    let si = x * to_si;
    info.check_value(v, &fmi2::model::Value::Real(si))
        .map_err(|e| Error::scenario(format!("--{option} {}: {e}", fmi2::model::number(x))))?;
    Ok(si)
}

/// Plans the throw and returns the JSON text.
pub fn run(args: &PlanArgs) -> Result<String, Error> {
    let info = planner::fmu::info();
    let deg = 1f64.to_radians();
    let check =
        |option: &str, var: &str, x: f64, to_si: f64| planner_value(&info, option, var, x, to_si);
    let speed = check("speed", "release.speed", args.speed, 1.0)?;
    let height = check("height", "release.height", args.height, 1.0)?;
    let attack = check("attack", "release.attack", args.attack, deg)?;
    let heading = check("heading", "release.heading", args.heading, deg)?;
    let elevation = check("elevation", "release.elevation", args.elevation, deg)?;
    let max_roll = match args.max_roll {
        Some(r) => Some(check("max-roll", "release.max_roll", r, deg)?),
        None => None,
    };
    let spin = match args.spin {
        Some(w) => Some(check("spin", "release.spin", w, std::f64::consts::TAU)?),
        None => None,
    };
    let mut scene = Scene::load(models::data_dir()).map_err(Error::output)?;
    scene.gripper.hand = match args.hand {
        HandArg::Wsg50 => Hand::Wsg50,
        HandArg::Thrower => Hand::Thrower,
    };
    let model = match args.robot {
        Robot::Iiwa7 => ArmModel::Iiwa7,
        Robot::Iiwa14 => ArmModel::Iiwa14,
    };
    let kin = Kinematics::new(Arm::load(&scene, Some(model)).map_err(Error::output)?);
    let req = Request {
        heading,
        elevation,
        limits: args.limits == OnOff::On,
        free_load: args.free_load_up,
        max_roll,
        spin,
        // away from the table, as the planner FMU throws
        keep_out: Some(Geometry::new(&scene).keep_out(&scene)),
        ..Request::new(height, speed, attack)
    };
    // the rock held as the planner FMU holds it through the throw (after the pick, or seated
    // on the thrower's back stop): its centre is the point thrown; with a spinner the swing is
    // planned without the spin request, as the FMU plans it
    let (rock, _) = throw_grasp(&kin, &scene, &req.q_load);
    let req = for_hand(&kin, &req);
    let kt = kin.with_tool(&rock.tool);
    let start = Instant::now();
    let plan = plan_throw(&kin, &req, &rock, None, !args.no_max_speed);
    let solve_ms = start.elapsed().as_secs_f64() * 1e3;
    let start = Instant::now();
    let max_speed = if args.no_max_speed {
        None
    } else if plan.ok {
        // from the throw just found: the largest speed is one more SCP
        let upper = 30.0;
        let near = [throw::Start::from(&plan.solution)];
        Some(throw::fastest_from(&kt, &req, throw::LONGEST_THROW, upper, &near).0)
    } else {
        Some(plan.max_speed)
    };
    let max_speed_ms = start.elapsed().as_secs_f64() * 1e3;
    let sol = &plan.solution;
    let spline = Spline::new(req.control_points);
    let ratio = throw::max_limit_ratio_velocity(&kt, &spline, &sol.control_points, sol.duration);
    // the face normal, signed upwards, and its pitch along the heading
    let n = if sol.release_axis.z >= 0.0 {
        sol.release_axis
    } else {
        -sol.release_axis
    };
    let pitch = (-(n.x * heading.cos() + n.y * heading.sin()))
        .clamp(-1.0, 1.0)
        .asin();
    let mut json = serde_json::json!({
        "ok": plan.ok,
        "robot": model.name(),
        "hand": scene.gripper.hand.name(),
        "tool": rock.tool.as_slice(),
        "limits_enforced": req.limits,
        "duration_s": sol.duration,
        "release": {
            "p": sol.release_p.as_slice(),
            "v": sol.release_v.as_slice(),
            "speed_mps": sol.release_v.norm(),
            "pitch_deg": pitch.to_degrees(),
            "load_angle_deg": sol.release_roll.to_degrees(),
            "spin_rev_s": sol.release_spin / std::f64::consts::TAU,
        },
        "max_joint_speed_ratio": ratio,
        "max_torque_ratio": plan.max_torque_ratio,
        "load_up": sol.control_points[0],
        "solve_ms": solve_ms,
        "scp_iterations": sol.iterations,
    });
    if let Some(v) = max_speed {
        json["max_feasible_speed"] = serde_json::json!(v);
        json["max_speed_ms"] = serde_json::json!(max_speed_ms);
    }
    if let Some(reason) = &plan.reason {
        json["reason"] = serde_json::json!(format!(
            "{reason}; the reported release is the closest attempt"
        ));
    }
    Ok(serde_json::to_string_pretty(&json)?)
}
