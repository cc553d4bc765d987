//! The rock-skipping report: what a run of the rock-skipping system achieved, read from its
//! record (the columns the default scenario records) and the planner's parameters: the phase
//! timeline, planned and achieved release, skips, distance.

use std::sync::OnceLock;

use cosim::master::Record;
use cosim::record::{Columns, pick};
use cosim::system::System;
use models::N_JOINTS;
use serde::{Deserialize, Deserializer, Serialize};

fn vec3(rec: &Record, row: usize, base: &str) -> Option<[f64; 3]> {
    Some(pick(rec.row(row), &rec.vector::<3>(base)?))
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A number that may be NaN: written as `null` in JSON (which has no NaN) and read back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// When a phase began.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseStart {
    pub phase: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub start_s: f64,
}

/// One entry of the stone into the water.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    #[serde(deserialize_with = "nan_if_null")]
    pub t_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub x_m: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub y_m: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub impact_angle_deg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub attack_angle_deg: f64,
}

/// What a run of the rock-skipping system achieved (summary.json's `rockskip`). The release
/// fields exist once the stone left the fingers; `skips` and `contacts` when the record has
/// the water's columns.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Rockskip {
    pub phase_timeline: Vec<PhaseStart>,
    pub robot: Option<String>,
    pub limits_enforced: Option<bool>,
    /// The requested attack angle (the planner's `release.attack`).
    pub attack_angle_deg: Option<f64>,
    pub release_planned_mps: Option<f64>,
    pub release_planned_v: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_time_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_achieved_mps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_achieved_v: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_height_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_p: Option<[f64; 3]>,
    /// (achieved - planned) / planned speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_speed_error: Option<f64>,
    /// How far the stone moved in the hand's grasp frame during the throw (m): from the
    /// throw's first recorded row to its last before the gripper opens (needs `arm.q`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throw_slip_m: Option<f64>,
    /// Horizontal distance from the release to the end of the record (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skips: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contacts: Option<Vec<Contact>>,
}

/// The report's headline, repeated at the top of summary.json (`skips`, `distance_m`, ...)
/// for scripts that read a few numbers.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Headline {
    pub skips: Option<i64>,
    pub distance_m: Option<f64>,
    pub release_planned_mps: Option<f64>,
    pub release_achieved_mps: Option<f64>,
    pub release_height_m: Option<f64>,
    pub attack_angle_deg: Option<f64>,
    pub limits_enforced: Option<bool>,
    pub robot: Option<String>,
}

impl Rockskip {
    /// The headline numbers.
    pub fn headline(&self) -> Headline {
        Headline {
            skips: self.skips,
            distance_m: self.distance_m,
            release_planned_mps: self.release_planned_mps,
            release_achieved_mps: self.release_achieved_mps,
            release_height_m: self.release_height_m,
            attack_angle_deg: self.attack_angle_deg,
            limits_enforced: self.limits_enforced,
            robot: self.robot.clone(),
        }
    }

    /// The report as lines for the terminal.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        let parts: Vec<String> = self
            .phase_timeline
            .iter()
            .map(|p| format!("{} {:.2} s", p.phase, p.start_s))
            .collect();
        if !parts.is_empty() {
            out.push(format!("phases: {}", parts.join(", ")));
        }
        out.push(format!(
            "robot {}, limits {}; release planned {} m/s, achieved {} m/s ({}) at {} m height; attack angle {:.1} deg",
            self.robot.as_deref().unwrap_or("?"),
            if self.limits_enforced == Some(true) { "enforced" } else { "off" },
            self.release_planned_mps.map_or("-".into(), |v| format!("{v:.3}")),
            self.release_achieved_mps.map_or("-".into(), |v| format!("{v:.3}")),
            self.release_speed_error.map_or("-".into(), |e| format!("{:+.2} %", 100.0 * e)),
            self.release_height_m.map_or("-".into(), |v| format!("{v:.3}")),
            self.attack_angle_deg.unwrap_or(f64::NAN),
        ));
        if let Some(s) = self.throw_slip_m {
            out.push(format!(
                "stone moved {:.2} mm in the hand during the throw",
                1e3 * s
            ));
        }
        out.push(format!(
            "skips {}, water contacts {}, distance {} m",
            self.skips.map_or("-".into(), |s| s.to_string()),
            self.contacts.as_ref().map_or(0, Vec::len),
            self.distance_m.map_or("-".into(), |d| format!("{d:.3}"))
        ));
        out
    }
}

/// The kinematics of each arm, loaded once per process (a sweep reports every throw).
fn kinematics(model: models::ArmModel) -> Option<&'static planner::kinematics::Kinematics> {
    static IIWA7: OnceLock<Option<planner::kinematics::Kinematics>> = OnceLock::new();
    static IIWA14: OnceLock<Option<planner::kinematics::Kinematics>> = OnceLock::new();
    let cell = match model {
        models::ArmModel::Iiwa7 => &IIWA7,
        models::ArmModel::Iiwa14 => &IIWA14,
    };
    cell.get_or_init(|| {
        let scene = models::Scene::load(models::data_dir()).ok()?;
        let arm = models::Arm::load(&scene, Some(model)).ok()?;
        Some(planner::kinematics::Kinematics::new(arm))
    })
    .as_ref()
}

/// The planner's phase as recorded: its column and the items of its enumeration, so that a
/// recorded value is read by its item's name (no number of an item is written here).
struct Phases {
    col: usize,
    items: Vec<(i32, String)>,
}

impl Phases {
    /// `None` when the record has no `planner.phase` or the system's is not an enumeration.
    fn of(sys: &System, rec: &Record) -> Option<Phases> {
        let col = rec.column("planner.phase")?;
        let var = sys.variable_path("planner.phase").ok()?;
        let items = sys.enumeration_items(&var).ok()?;
        Some(Phases { col, items })
    }

    /// The item's name of row `i`'s phase.
    fn name<'a>(&'a self, rec: &Record, i: usize) -> Option<&'a str> {
        let v = rec.row(i)[self.col];
        self.items
            .iter()
            .find(|(x, _)| f64::from(*x) == v)
            .map(|(_, n)| n.as_str())
    }

    /// The rows whose phase is the item `name`.
    fn rows<'a>(&'a self, rec: &'a Record, name: &'a str) -> impl Iterator<Item = usize> + 'a {
        (0..rec.times.len()).filter(move |&i| self.name(rec, i) == Some(name))
    }
}

/// The stone's displacement in the grasp frame over the throw phase (the planner's `throw`,
/// before the gripper opens), from the recorded joint angles through the arm's kinematics.
fn throw_slip(rec: &Record, phases: &Phases, robot: &str) -> Option<f64> {
    let rows: Vec<usize> = phases.rows(rec, "throw").collect();
    let (&first, &last) = (rows.first()?, rows.last()?);
    let qcols = rec.vector::<N_JOINTS>("arm.q")?;
    let kin = kinematics(models::ArmModel::from_name(robot))?;
    let in_hand = |i: usize| {
        let q = pick(rec.row(i), &qcols);
        let p = vec3(rec, i, "arm.rock.p")?;
        Some(
            kin.grasp_pose(&q)
                .inverse_transform_point(&nalgebra::Point3::from(p))
                .coords,
        )
    };
    Some((in_hand(last)? - in_hand(first)?).norm())
}

/// The report, or `None` when the record is not of a rock-skipping system (no
/// `arm.rock.p[..]`, `arm.rock.v[..]` and `water.skips` columns). Without a planner (the
/// launcher system) the release is the start of the record.
pub fn rockskip(sys: &System, rec: &Record) -> Option<Rockskip> {
    rec.column("water.skips")?;
    let phases = Phases::of(sys, rec);
    rec.vector::<3>("arm.rock.p")?;
    rec.vector::<3>("arm.rock.v")?;
    let n = rec.times.len();
    if n == 0 {
        return None;
    }
    // phase timeline
    let mut timeline = Vec::new();
    if let Some(ph) = &phases {
        let mut last = f64::NAN;
        for i in 0..n {
            let p = rec.row(i)[ph.col];
            if p != last {
                timeline.push(PhaseStart {
                    phase: ph.name(rec, i).unwrap_or("?").to_string(),
                    start_s: rec.times[i],
                });
                last = p;
            }
        }
    }
    // the release: the first record after the planner opened the gripper in which the rock is
    // free of the fingers
    let released = match &phases {
        Some(ph) => ph.rows(rec, "released").next(),
        // a planner whose phase was not recorded: the release cannot be told
        None if sys.variable_path("planner.phase").is_ok() => None,
        None => Some(0),
    };
    let grasped = rec.column("arm.rock.grasped");
    let free = released.and_then(|r| (r..n).find(|&i| grasped.is_none_or(|g| rec.row(i)[g] < 0.5)));
    let planned = vec3(rec, n - 1, "planner.release.planned_v");
    let param = |name: &str| {
        sys.variable_path(name)
            .ok()
            .and_then(|v| sys.get_f64(&v).ok())
    };
    let robot = sys
        .variable_path("planner.robot")
        .ok()
        .and_then(|v| sys.get_enumeration(&v).ok());
    let limits = param("planner.limits").map(|x| x > 0.5);
    let attack_deg = param("planner.release.attack").map(f64::to_degrees);
    let mut j = Rockskip {
        phase_timeline: timeline,
        robot,
        limits_enforced: limits,
        attack_angle_deg: attack_deg,
        release_planned_mps: planned.map(norm),
        release_planned_v: planned,
        ..Rockskip::default()
    };
    if let Some(i) = free {
        let v = vec3(rec, i, "arm.rock.v")?;
        let p = vec3(rec, i, "arm.rock.p")?;
        let end = vec3(rec, n - 1, "arm.rock.p")?;
        j.release_time_s = Some(rec.times[i]);
        j.release_achieved_mps = Some(norm(v));
        j.release_achieved_v = Some(v);
        j.release_height_m = Some(p[2]);
        j.release_p = Some(p);
        j.release_speed_error = planned.map(|pv| (norm(v) - norm(pv)) / norm(pv));
        let (dx, dy) = (end[0] - p[0], end[1] - p[1]);
        j.distance_m = Some((dx * dx + dy * dy).sqrt());
    }
    if let (Some(ph), Some(robot)) = (&phases, &j.robot) {
        j.throw_slip_m = throw_slip(rec, ph, robot);
    }
    if let Some(s) = rec.column("water.skips") {
        j.skips = Some(rec.row(n - 1)[s] as i64);
    }
    if let (Some(c), Some(a), Some(ia)) = (
        rec.column("water.contact"),
        rec.column("water.attack_angle"),
        rec.column("water.impact_angle"),
    ) {
        // each entry into the water: time, position, impact and attack angles
        let mut contacts = Vec::new();
        let mut wet = false;
        for i in 0..n {
            let now = rec.row(i)[c] > 0.5;
            if now && !wet {
                let p = vec3(rec, i, "arm.rock.p").unwrap_or([f64::NAN; 3]);
                contacts.push(Contact {
                    t_s: rec.times[i],
                    x_m: p[0],
                    y_m: p[1],
                    impact_angle_deg: rec.row(i)[ia].to_degrees(),
                    attack_angle_deg: rec.row(i)[a].to_degrees(),
                });
            }
            wet = now;
        }
        j.contacts = Some(contacts);
    }
    Some(j)
}
