//! The 3-D replay of a run: `replay.html`, one self-contained page (three.js, the robot's
//! meshes and the run's track inlined) that opens from disk with no server and no network.
//!
//! A run records a second, sampled track for it ([`sampling`]: the joint angles, the finger
//! opening, the stone's pose, the water's contact flags and the planner's phase and release, at
//! [`FRAME_RATE`] and at every step while the stone touches the water), written as
//! `replay.csv` beside `results.csv`; the page is built from that track and `summary.json`
//! ([`build`]), so `skipsim replay DIR` rebuilds it at any time. The link poses are computed
//! here from the joint angles with the same kinematic tree the arm FMU is built from
//! (`models::Arm::link_poses`), so the page does no kinematics of its own.

use crate::error::Error;
use std::path::{Path, PathBuf};

use base64::Engine;
use models::N_JOINTS;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use serde_json::{Value as Json, json};

use cosim::master::{Sampled, Sampling};
use cosim::record::Columns;
use cosim::system::System;

/// The track's file name in a results folder.
pub const TRACK: &str = "replay.csv";
/// The page's file name in a results folder.
pub const PAGE: &str = "replay.html";
/// Frames per second of the sampled track away from the water (the page interpolates between
/// them; 60 Hz is a browser's display rate).
pub const FRAME_RATE: f64 = 60.0;

const THREE: &str = include_str!("../assets/three/three-replay.min.js");
const THREE_VERSION: &str = include_str!("../assets/three/VERSION");
const APP: &str = include_str!("../assets/replay/replay.js");
const STYLE: &str = include_str!("../assets/replay/replay.css");
const TEMPLATE: &str = include_str!("../assets/replay/replay.html");

/// The visual meshes (binary glTF, y-up as glTF is), by name; `models/data/CREDITS.md` says
/// where they come from.
const MESHES: [(&str, &[u8]); 10] = [
    (
        "iiwa7/link_0",
        include_bytes!("../../../models/data/meshes/iiwa7/link_0.glb"),
    ),
    (
        "iiwa7/link_1",
        include_bytes!("../../../models/data/meshes/iiwa7/link_1.glb"),
    ),
    (
        "iiwa7/link_2",
        include_bytes!("../../../models/data/meshes/iiwa7/link_2.glb"),
    ),
    (
        "iiwa7/link_3",
        include_bytes!("../../../models/data/meshes/iiwa7/link_3.glb"),
    ),
    (
        "iiwa7/link_4",
        include_bytes!("../../../models/data/meshes/iiwa7/link_4.glb"),
    ),
    (
        "iiwa7/link_5",
        include_bytes!("../../../models/data/meshes/iiwa7/link_5.glb"),
    ),
    (
        "iiwa7/link_6",
        include_bytes!("../../../models/data/meshes/iiwa7/link_6.glb"),
    ),
    (
        "iiwa7/link_7",
        include_bytes!("../../../models/data/meshes/iiwa7/link_7.glb"),
    ),
    (
        "wsg_50/wsg_body",
        include_bytes!("../../../models/data/meshes/wsg_50/wsg_body.glb"),
    ),
    (
        "wsg_50/finger_with_tip",
        include_bytes!("../../../models/data/meshes/wsg_50/finger_with_tip.glb"),
    ),
];

/// The scene's colours (sRGB), shared with the page and read by the browser test's pixel
/// checks: each is far from the others in chromaticity.
pub const COLOURS: [(&str, u32); 8] = [
    ("sky", 0xc9d8e6),
    ("ground", 0x7d8a5c),
    ("water", 0x1d4e78),
    ("table", 0x6d7f95),
    ("stone", 0xd8b47a),
    ("arm_orange", 0xff6a00),
    ("arm_grey", 0x7a7a7a),
    ("trail", 0xffffff),
];

/// Every signal the replay uses (those the system has are recorded).
const SIGNALS: [&str; 30] = [
    "arm.q[1]",
    "arm.q[2]",
    "arm.q[3]",
    "arm.q[4]",
    "arm.q[5]",
    "arm.q[6]",
    "arm.q[7]",
    "arm.gripper.width",
    "arm.rock.p[1]",
    "arm.rock.p[2]",
    "arm.rock.p[3]",
    "arm.rock.quat[1]",
    "arm.rock.quat[2]",
    "arm.rock.quat[3]",
    "arm.rock.quat[4]",
    "arm.rock.v[1]",
    "arm.rock.v[2]",
    "arm.rock.v[3]",
    "arm.rock.grasped",
    "water.contact",
    "water.skips",
    "water.sunk",
    "planner.phase",
    "planner.release.time",
    "planner.release.planned_p[1]",
    "planner.release.planned_p[2]",
    "planner.release.planned_p[3]",
    "planner.release.planned_v[1]",
    "planner.release.planned_v[2]",
    "planner.release.planned_v[3]",
];

/// The sampled recording a replay needs from `sys`, or `None` for a system without the arm
/// FMU's stone (nothing to show).
pub fn sampling(sys: &System) -> Option<Sampling> {
    sys.variable_path("arm.rock.p[1]").ok()?;
    let vars = SIGNALS
        .iter()
        .filter_map(|s| sys.variable_path(s).ok())
        .collect();
    Some(Sampling {
        vars,
        interval: 1.0 / FRAME_RATE,
        dense_when: sys
            .variable_path("water.contact")
            .ok()
            .into_iter()
            .collect(),
    })
}

/// What the page needs to know of the scene beyond the track: the robot, whether the scene
/// has the arm and table, the stone's and the table's size and the water's height, read from
/// the system's parameters after initialisation (`summary.json`'s `scene`).
pub fn scene(sys: &System) -> Scene {
    let param = |name: &str| {
        sys.variable_path(name)
            .ok()
            .and_then(|v| sys.get_f64(&v).ok())
    };
    let item = |name: &str| {
        sys.variable_path(name)
            .ok()
            .and_then(|v| sys.get_enumeration(&v).ok())
    };
    let phases = sys
        .variable_path("planner.phase")
        .ok()
        .and_then(|v| sys.enumeration_items(&v).ok())
        .unwrap_or_default()
        .into_iter()
        .map(|(value, name)| PhaseItem { value, name })
        .collect();
    Scene {
        robot: item("arm.robot"),
        hand: item("arm.hand"),
        full: item("arm.scene").is_none_or(|s| s == "full"),
        rock_radius_m: param("arm.rock.radius"),
        rock_thickness_m: param("arm.rock.thickness"),
        table_height_m: param("arm.table.height"),
        water_surface_m: param("water.surface_z").unwrap_or(0.0),
        phases,
    }
}

/// An item of the planner's `phase` enumeration: how its recorded value is named.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseItem {
    pub value: i32,
    pub name: String,
}

/// The scene as the replay draws it (summary.json's `scene`): the robot, the full scene or
/// the launcher's (no arm, no table), the stone's size, the table's height, the water level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Scene {
    pub robot: Option<String>,
    /// The hand (`wsg50`, `thrower`; none: the scene's default, the WSG 50).
    pub hand: Option<String>,
    pub full: bool,
    pub rock_radius_m: Option<f64>,
    pub rock_thickness_m: Option<f64>,
    pub table_height_m: Option<f64>,
    pub water_surface_m: f64,
    /// The items of the planner's `phase` enumeration (none without a planner).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PhaseItem>,
}

impl Default for Scene {
    /// The full scene with the shipped robot, stone and table, the water at z = 0.
    fn default() -> Scene {
        Scene {
            robot: None,
            hand: None,
            full: true,
            rock_radius_m: None,
            rock_thickness_m: None,
            table_height_m: None,
            water_surface_m: 0.0,
            phases: Vec::new(),
        }
    }
}

/// What the page reads of a run's summary.json (the rest is ignored).
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
pub struct PageSummary {
    #[serde(default)]
    pub system: String,
    #[serde(default)]
    pub scene: Option<Scene>,
    #[serde(default)]
    pub rockskip: Option<crate::report::Rockskip>,
}

/// Writes the sampled track as `dir/replay.csv` (header `time` then the signal names; every
/// value at full precision).
pub fn write_track(dir: &Path, track: &Sampled) -> Result<PathBuf, Error> {
    let path = dir.join(TRACK);
    cosim::record::write_table(&path, &track.names, &track.times, &track.values)?;
    Ok(path)
}

/// Reads a track written by [`write_track`].
pub fn read_track(path: &Path) -> Result<Sampled, Error> {
    let err = |e: String| Error::output(format!("{}: {e}", path.display()));
    let mut r = csv::Reader::from_path(path).map_err(|e| err(e.to_string()))?;
    let header = r.headers().map_err(|e| err(e.to_string()))?.clone();
    if header.get(0) != Some("time") {
        return Err(err("expected a `time` column first".into()));
    }
    let mut track = Sampled {
        names: header.iter().skip(1).map(str::to_string).collect(),
        ..Sampled::default()
    };
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| err(e.to_string()))?;
        if rec.len() != header.len() {
            return Err(err(format!(
                "row {}: {} values for {} columns",
                line + 2,
                rec.len(),
                header.len()
            )));
        }
        let mut values = rec.iter().map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| err(format!("row {}: `{x}` is not a number", line + 2)))
        });
        let t = values.next().expect("time column")?;
        if track.times.last().is_some_and(|&last| t < last) || !t.is_finite() {
            return Err(err(format!("row {}: time {t} goes backwards", line + 2)));
        }
        track.times.push(t);
        for v in values {
            track.values.push(v?);
        }
    }
    if track.times.is_empty() {
        return Err(err("no rows".into()));
    }
    Ok(track)
}

/// (Re)builds `dir/replay.html` from `dir/replay.csv` and `dir/summary.json`.
pub fn build(dir: &Path) -> Result<PathBuf, Error> {
    let track = read_track(&dir.join(TRACK))?;
    let summary_path = dir.join("summary.json");
    let summary: Json = serde_json::from_str(
        &std::fs::read_to_string(&summary_path)
            .map_err(|e| Error::output(format!("{}: {e}", summary_path.display())))?,
    )
    .map_err(|e| Error::output(format!("{}: {e}", summary_path.display())))?;
    let title = dir
        .canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "run".into());
    write_page(dir, &track, &summary, &title).map_err(|e| Error {
        message: e
            .message
            .replace("the summary", &summary_path.display().to_string()),
        ..e
    })
}

/// Writes `dir/replay.html` (atomically) for `track` and the run's summary (summary.json's
/// content), titled `title`.
pub fn write_page(
    dir: &Path,
    track: &Sampled,
    summary: &Json,
    title: &str,
) -> Result<PathBuf, Error> {
    let summary: PageSummary = serde_json::from_value(summary.clone())
        .map_err(|e| Error::output(format!("the summary: {e}")))?;
    let html = page(track, &summary, title)?;
    let path = dir.join(PAGE);
    crate::output::write_atomic(&path, html.as_bytes())?;
    Ok(path)
}

/// Rounds to `decimals` places: the shortest text of the result is at most that long, which
/// keeps the page small (0.01 mm and 1e-5 in a quaternion are far below a pixel).
fn round(x: f64, decimals: i32) -> Json {
    if !x.is_finite() {
        return Json::Null;
    }
    let k = 10f64.powi(decimals);
    json!((x * k).round() / k)
}

/// A pose as `[x, y, z, qx, qy, qz, qw]` (three.js's quaternion order), rounded.
fn pose_json(p: &Isometry3<f64>, out: &mut Vec<Json>) {
    let t = p.translation.vector;
    let q = p.rotation.into_inner().coords; // (i, j, k, w)
    out.extend([t.x, t.y, t.z].map(|x| round(x, 5)));
    out.extend([q.x, q.y, q.z, q.w].map(|x| round(x, 5)));
}

fn column(track: &Sampled, name: &str) -> Option<Vec<f64>> {
    let c = track.column(name)?;
    Some((0..track.times.len()).map(|i| track.row(i)[c]).collect())
}

/// The elements `base[1]` .. `base[N]` of a vector variable, one series each.
fn vec_column<const N: usize>(track: &Sampled, base: &str) -> Option<Vec<Vec<f64>>> {
    let cols = track.vector::<N>(base)?;
    Some(
        cols.iter()
            .map(|&c| (0..track.times.len()).map(|i| track.row(i)[c]).collect())
            .collect(),
    )
}

/// glTF is y-up, the robot's link frames z-up: a mesh is turned +90 degrees about x (Drake
/// does the same when it loads a glTF).
fn y_up() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

/// The visuals of each link: the meshes of Drake's model package where this project has them
/// (the iiwa7 and the WSG 50, whose body and fingers the thrower shares; poses from Drake's
/// SDFs), else the link's collision shapes; the thrower's stem and V, which the WSG 50's mesh
/// does not have, as their collision shapes beside its body mesh.
fn visuals(arm: &models::Arm) -> Vec<Json> {
    let mesh = |name: &str, pose: Isometry3<f64>| {
        let mut p = Vec::new();
        pose_json(&pose, &mut p);
        json!({"mesh": name, "pose": p})
    };
    let at = |x: f64, y: f64, z: f64, r: UnitQuaternion<f64>| {
        Isometry3::from_parts(Translation3::new(x, y, z), r)
    };
    let flip = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
    arm.robot
        .links
        .iter()
        .map(|link| {
            let name = link.name.as_str();
            let meshes: Vec<Json> = match (arm.model, name) {
                (models::ArmModel::Iiwa7, n) if n.starts_with("iiwa_link_") => {
                    let k = &n["iiwa_link_".len()..];
                    // link 6's mesh sits 60.7 mm below its frame (Drake's iiwa7 SDF)
                    let z = if k == "6" { -0.0607 } else { 0.0 };
                    vec![mesh(&format!("iiwa7/link_{k}"), at(0.0, 0.0, z, y_up()))]
                }
                (_, "wsg_body") => vec![mesh("wsg_50/wsg_body", at(0.0, 0.0, 0.0, y_up()))],
                (_, "thrower_body") => {
                    let mut v = vec![mesh("wsg_50/wsg_body", at(0.0, 0.0, 0.0, y_up()))];
                    // the collisions after the body's box: the stem and the V's rollers
                    v.extend(
                        link.collisions
                            .iter()
                            .skip(1)
                            .map(|c| shape_json(c, "arm_grey")),
                    );
                    v
                }
                // each finger frame has its pad's inner face at x = 0 (wsg_50.urdf); the
                // mesh's inner face is 9 mm from its origin, and the left finger is the right
                // one turned half a turn about y (Drake's WSG SDF)
                (_, "wsg_left_finger" | "thrower_left_finger") => vec![mesh(
                    "wsg_50/finger_with_tip",
                    at(-0.009, 0.0, 0.0, flip * y_up()),
                )],
                (_, "wsg_right_finger" | "thrower_right_finger") => {
                    vec![mesh("wsg_50/finger_with_tip", at(0.009, 0.0, 0.0, y_up()))]
                }
                _ => Vec::new(),
            };
            if !meshes.is_empty() {
                return json!({"name": name, "visuals": meshes});
            }
            // the collision shapes, coloured as KUKA paints the arm (even links orange)
            let colour = if name.ends_with(['2', '4', '6']) && name.starts_with("iiwa") {
                "arm_orange"
            } else {
                "arm_grey"
            };
            let shapes: Vec<Json> = link
                .collisions
                .iter()
                .map(|c| shape_json(c, colour))
                .collect();
            json!({"name": name, "visuals": shapes})
        })
        .collect()
}

/// A collision shape as the page draws it, in `colour`.
fn shape_json(c: &models::Collision, colour: &str) -> Json {
    let mut p = Vec::new();
    pose_json(&c.origin, &mut p);
    let shape = match c.shape {
        models::robot::Shape::Box { half_extents: h } => {
            json!({"box": [2.0 * h.x, 2.0 * h.y, 2.0 * h.z]})
        }
        models::robot::Shape::Capsule {
            radius,
            half_length,
        } => json!({"capsule": [radius, 2.0 * half_length]}),
        models::robot::Shape::Cylinder {
            radius,
            half_length,
        } => json!({"cylinder": [radius, 2.0 * half_length]}),
        models::robot::Shape::Sphere { radius } => json!({"sphere": radius}),
    };
    json!({"shape": shape, "pose": p, "colour": colour})
}

/// The page of `track` with `summary` (the run's summary.json).
pub fn page(track: &Sampled, summary: &PageSummary, title: &str) -> Result<String, Error> {
    let n = track.times.len();
    let sc = summary.scene.as_ref();
    let report = summary.rockskip.as_ref();
    let p = vec_column::<3>(track, "arm.rock.p")
        .ok_or_else(|| Error::output("the track has no arm.rock.p"))?;
    let quat = vec_column::<4>(track, "arm.rock.quat")
        .ok_or_else(|| Error::output("the track has no arm.rock.quat"))?;
    let mut rock_p = Vec::with_capacity(3 * n);
    let mut rock_q = Vec::with_capacity(4 * n);
    for i in 0..n {
        rock_p.extend((0..3).map(|k| round(p[k][i], 5)));
        // (w, x, y, z) -> three.js's (x, y, z, w)
        rock_q.extend([1, 2, 3, 0].map(|k| round(quat[k][i], 5)));
    }
    let ints =
        |name: &str| column(track, name).map(|c| c.iter().map(|x| *x as i64).collect::<Vec<_>>());
    let contact = ints("water.contact");
    let skips = ints("water.skips");
    let sunk = ints("water.sunk");
    let phase = ints("planner.phase");
    let scene_full = sc.is_none_or(|s| s.full);
    let world = if scene_full {
        Some(world(track, sc)?)
    } else {
        None
    };
    // the release: the planner's, else the stone's start
    let release_t = report
        .and_then(|r| r.release_time_s)
        .or(if phase.is_none() {
            Some(track.times[0])
        } else {
            None
        });
    let release = release(track, &p, release_t);
    let events = events(track, release_t, contact.as_deref(), sunk.as_deref());
    let (arm, meshes, table, water_shore) = match world {
        Some(w) => (w.arm, w.meshes, w.table, json!(w.water_shore)),
        None => (Json::Null, serde_json::Map::new(), Json::Null, Json::Null),
    };
    let data = json!({
        "title": title,
        "system": summary.system,
        "three": THREE_VERSION.trim(),
        "colours": COLOURS.iter().map(|(k, c)| (k.to_string(), json!(format!("#{c:06x}")))).collect::<serde_json::Map<_, _>>(),
        "t": track.times.iter().map(|t| round(*t, 6)).collect::<Vec<_>>(),
        "rock": {
            "radius": sc.and_then(|s| s.rock_radius_m).unwrap_or(models::DEFAULT_ROCK.radius),
            "thickness": sc.and_then(|s| s.rock_thickness_m).unwrap_or(models::DEFAULT_ROCK.thickness),
            "p": rock_p,
            "q": rock_q,
        },
        "contact": contact,
        "skips": skips,
        "sunk": sunk,
        "phase": phase,
        "phase_names": sc.map(|s| s.phases.iter().map(|p| (p.value.to_string(), json!(p.name))).collect::<serde_json::Map<_, _>>()),
        "total_skips": report.and_then(|r| r.skips).or_else(|| skips.as_ref().and_then(|s| s.last().copied())),
        "distance_m": report.and_then(|r| r.distance_m),
        "release": release,
        "events": events,
        "table": table,
        "water": {"z": sc.map_or(0.0, |s| s.water_surface_m), "shore_x": water_shore},
        "arm": arm,
        "meshes": meshes,
    });
    fill_template(title, &data)
}

/// The robot, table and shore of a full scene, for the page.
struct World {
    /// The arm: its model, its links' visuals and every link's pose at every row (or null
    /// without the joint angles).
    arm: Json,
    /// The meshes the links use, base64.
    meshes: serde_json::Map<String, Json>,
    table: Json,
    water_shore: f64,
}

/// The scene of the run (its hand, robot and table height) posed at every row of `track`.
fn world(track: &Sampled, sc: Option<&Scene>) -> Result<World, Error> {
    let n = track.times.len();
    let mut scene = models::Scene::load(models::data_dir()).map_err(Error::output)?;
    if let Some(hand) = sc.and_then(|s| s.hand.as_deref()) {
        scene.gripper.hand = models::Hand::from_name(hand);
    }
    if let Some(h) = sc.and_then(|s| s.table_height_m) {
        scene.table.center[2] = h / 2.0;
        scene.table.size[2] = h;
    }
    let mut w = World {
        arm: Json::Null,
        meshes: serde_json::Map::new(),
        table: json!({"center": scene.table.center, "size": scene.table.size}),
        water_shore: scene.water.shore_x,
    };
    let Some(q) = vec_column::<N_JOINTS>(track, "arm.q") else {
        return Ok(w);
    };
    let model =
        models::ArmModel::from_name(sc.and_then(|s| s.robot.as_deref()).unwrap_or_default());
    let a = models::Arm::load(&scene, Some(model)).map_err(Error::output)?;
    let width = column(track, "arm.gripper.width").unwrap_or_else(|| vec![0.0; n]);
    let mut poses = Vec::with_capacity(n * a.robot.links.len() * 7);
    for i in 0..n {
        let qi: [f64; N_JOINTS] = std::array::from_fn(|k| q[k][i]);
        let f = width[i] / 2.0;
        for pose in a.link_poses(&qi, [f, f]) {
            pose_json(&pose, &mut poses);
        }
    }
    let links = visuals(&a);
    for l in &links {
        for v in l["visuals"].as_array().into_iter().flatten() {
            if let Some(m) = v["mesh"].as_str()
                && !w.meshes.contains_key(m)
            {
                let bytes = MESHES
                    .iter()
                    .find(|(k, _)| *k == m)
                    .ok_or_else(|| Error::output(format!("no mesh `{m}`")))?
                    .1;
                w.meshes.insert(
                    m.to_string(),
                    json!(base64::engine::general_purpose::STANDARD.encode(bytes)),
                );
            }
        }
    }
    w.arm = json!({"model": model.name(), "links": links, "poses": poses});
    Ok(w)
}

/// The release the page marks: the planned point and velocity (the planner's last), else
/// the stone's start (`p` its position columns).
fn release(track: &Sampled, p: &[Vec<f64>], release_t: Option<f64>) -> Json {
    let last = track.times.len() - 1;
    let planned_p = vec_column::<3>(track, "planner.release.planned_p");
    let planned_v = vec_column::<3>(track, "planner.release.planned_v");
    let v0 = vec_column::<3>(track, "arm.rock.v");
    match (&planned_p, &planned_v, &v0) {
        (Some(pp), Some(pv), _) => json!({
            "t": release_t,
            "p": [pp[0][last], pp[1][last], pp[2][last]],
            "v": [pv[0][last], pv[1][last], pv[2][last]],
        }),
        (_, _, Some(v)) => json!({
            "t": release_t,
            "p": [p[0][0], p[1][0], p[2][0]],
            "v": [v[0][0], v[1][0], v[2][0]],
        }),
        _ => Json::Null,
    }
}

/// The events a user seeks to: the release, each entry into the water, the sinking.
fn events(
    track: &Sampled,
    release_t: Option<f64>,
    contact: Option<&[i64]>,
    sunk: Option<&[i64]>,
) -> Vec<Json> {
    let mut events = Vec::new();
    if let Some(t) = release_t {
        events.push(json!({"name": "release", "t": t}));
    }
    if let Some(c) = contact {
        let mut k = 0;
        for i in 0..c.len() {
            if c[i] != 0 && (i == 0 || c[i - 1] == 0) {
                k += 1;
                events.push(
                    json!({"name": format!("contact {k}"), "t": track.times[i], "contact": k}),
                );
            }
        }
    }
    if let Some(s) = sunk
        && let Some(i) = s.iter().position(|x| *x != 0)
    {
        events.push(json!({"name": "sunk", "t": track.times[i]}));
    }
    events
}

/// The page: the template with the title, the style, three.js, the data and the app.
fn fill_template(title: &str, data: &Json) -> Result<String, Error> {
    // inside a <script> element, `</` would end it
    let data = serde_json::to_string(data)?.replace("</", "<\\/");
    let title_html = title
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    let mut html = String::with_capacity(THREE.len() + data.len() + APP.len() + 4096);
    let mut rest = TEMPLATE;
    while let Some(start) = rest.find("{{") {
        html.push_str(&rest[..start]);
        let end = rest[start..]
            .find("}}")
            .map(|e| start + e)
            .ok_or_else(|| Error::output("replay.html template: unclosed {{"))?;
        html.push_str(match &rest[start + 2..end] {
            "TITLE" => &title_html,
            "STYLE" => STYLE,
            "THREE" => THREE,
            "DATA" => &data,
            "APP" => APP,
            other => {
                return Err(Error::output(format!(
                    "replay.html template: unknown {{{{{other}}}}}"
                )));
            }
        });
        rest = &rest[end + 2..];
    }
    html.push_str(rest);
    Ok(html)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A track of `n` rows of the arm at its initial posture, the stone flying along x.
    fn track(n: usize) -> Sampled {
        let names: Vec<String> = SIGNALS
            .iter()
            .filter(|s| !s.starts_with("planner."))
            .map(|s| s.to_string())
            .collect();
        let mut values = Vec::new();
        for i in 0..n {
            for name in &names {
                values.push(match name.as_str() {
                    "arm.rock.p[1]" => i as f64 * 0.1,
                    "arm.rock.quat[1]" => 1.0,
                    "water.contact" => f64::from(i == 3 || i == 4),
                    n if n.starts_with("arm.q[") => {
                        let k: usize = n[6..7].parse().unwrap();
                        models::DEFAULT_Q0[k - 1]
                    }
                    _ => 0.0,
                });
            }
        }
        Sampled {
            names,
            times: (0..n).map(|i| i as f64 * 0.01).collect(),
            values,
        }
    }

    fn data(html: &str) -> Json {
        let start = html.find("id=\"replay-data\">").unwrap() + "id=\"replay-data\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        serde_json::from_str(&html[start..end]).unwrap()
    }

    #[test]
    fn the_iiwa7_gets_its_meshes_and_the_iiwa14_its_collision_shapes() {
        for (robot, meshes) in [("iiwa7", 10), ("iiwa14", 2)] {
            let summary = json!({"system": "rockskip", "scene": {"robot": robot, "full": true,
                "rock_radius_m": 0.035, "rock_thickness_m": 0.006, "table_height_m": 0.25}});
            let d = data(&page(&track(8), &serde_json::from_value(summary).unwrap(), "t").unwrap());
            let links = d["arm"]["links"].as_array().unwrap();
            assert_eq!(
                links.len(),
                11,
                "{robot}: 8 arm links, the WSG body and two fingers"
            );
            // one pose of 7 numbers per link per row
            assert_eq!(d["arm"]["poses"].as_array().unwrap().len(), 8 * 11 * 7);
            assert_eq!(d["meshes"].as_object().unwrap().len(), meshes, "{robot}");
            if robot == "iiwa14" {
                assert!(links[1]["visuals"][0]["shape"]["capsule"].is_array());
            }
            // the contact at rows 3-4 is an event, after the release at the start
            let events: Vec<&str> = d["events"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| e["name"].as_str().unwrap())
                .collect();
            assert_eq!(events, ["release", "contact 1"]);
            assert_eq!(d["rock"]["p"].as_array().unwrap().len(), 8 * 3);
        }
    }

    #[test]
    fn the_thrower_is_drawn_as_the_wsg_50_with_its_stem_and_v() {
        let summary = json!({"system": "rockskip", "scene": {"robot": "iiwa7", "hand": "thrower",
            "full": true, "rock_radius_m": 0.035, "rock_thickness_m": 0.006}});
        let d = data(&page(&track(4), &serde_json::from_value(summary).unwrap(), "t").unwrap());
        let links = d["arm"]["links"].as_array().unwrap();
        let body = links
            .iter()
            .find(|l| l["name"] == "thrower_body")
            .expect("the thrower's body");
        let visuals = body["visuals"].as_array().unwrap();
        assert_eq!(visuals[0]["mesh"], "wsg_50/wsg_body");
        // the stem and the two rollers of the V
        assert_eq!(visuals.len(), 4);
        assert!(visuals[1..].iter().all(|v| v["shape"]["box"].is_array()));
        for finger in ["thrower_left_finger", "thrower_right_finger"] {
            let l = links.iter().find(|l| l["name"] == finger).unwrap();
            assert_eq!(l["visuals"][0]["mesh"], "wsg_50/finger_with_tip");
        }
    }

    #[test]
    fn a_launcher_scene_has_no_arm_and_no_table() {
        let summary = json!({"system": "launcher", "scene": {"robot": "iiwa7", "full": false}});
        let d = data(&page(&track(4), &serde_json::from_value(summary).unwrap(), "t").unwrap());
        assert!(d["arm"].is_null() && d["table"].is_null() && d["water"]["shore_x"].is_null());
    }

    #[test]
    fn a_broken_track_is_refused_naming_the_row() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(TRACK);
        for (text, says) in [
            ("time,a\n0,1\n1,x\n", "row 3: `x` is not a number"),
            ("time,a\n0,1\n1\n", "line: 3"),
            ("time,a\n1,1\n0,1\n", "goes backwards"),
            ("a,time\n0,1\n", "`time` column first"),
            ("time,a\n", "no rows"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = read_track(&p).unwrap_err();
            assert!(e.message.contains(says), "{text:?}: {e}");
        }
        let e = build(dir.path()).unwrap_err();
        assert!(e.message.contains("replay.csv"), "{e}");
    }
}
