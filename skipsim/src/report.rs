//! The rock-skipping report: what a run of the rock-skipping system achieved, read from its
//! record (the columns the default scenario records) and the planner's parameters: the phase
//! timeline, planned and achieved release, skips, distance.

use cosim::master::Record;
use cosim::system::System;

fn col(rec: &Record, name: &str) -> Option<usize> {
    rec.names.iter().position(|n| n == name)
}

fn vec3(rec: &Record, row: usize, base: &str) -> Option<[f64; 3]> {
    let mut v = [0.0; 3];
    for (i, x) in v.iter_mut().enumerate() {
        *x = rec.row(row)[col(rec, &format!("{base}[{}]", i + 1))?];
    }
    Some(v)
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The report, or `None` when the record is not of a rock-skipping system (no
/// `arm.rock.p[..]`, `arm.rock.v[..]` and `water.skips` columns). Without a planner (the
/// launcher system) the release is the start of the record.
pub fn rockskip(sys: &System, rec: &Record) -> Option<serde_json::Value> {
    col(rec, "water.skips")?;
    let phase = col(rec, "planner.phase");
    vec3(rec, 0, "arm.rock.p")?;
    vec3(rec, 0, "arm.rock.v")?;
    let n = rec.times.len();
    if n == 0 {
        return None;
    }
    // phase timeline
    let mut timeline = Vec::new();
    let mut last = f64::NAN;
    for i in (0..n).filter(|_| phase.is_some()) {
        let p = rec.row(i)[phase?];
        if p != last {
            let name = planner::machine::Phase::SEQUENCE
                .get(p as usize)
                .map_or("?", |ph| ph.name());
            timeline.push(serde_json::json!({"phase": name, "start_s": rec.times[i]}));
            last = p;
        }
    }
    // the release: the first record after the planner opened the gripper in which the rock is
    // free of the fingers
    let released = match phase {
        Some(ph) => (0..n).find(|&i| rec.row(i)[ph] >= 7.0),
        None => Some(0),
    };
    let grasped = col(rec, "arm.rock.grasped");
    let free = released.and_then(|r| (r..n).find(|&i| grasped.is_none_or(|g| rec.row(i)[g] < 0.5)));
    let planned = if let Some(c) = col(rec, "planner.release.planned_v[1]") {
        let r = rec.row(n - 1);
        Some([r[c], r[c + 1], r[c + 2]])
    } else {
        None
    };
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
    let mut j = serde_json::json!({
        "phase_timeline": timeline,
        "robot": robot,
        "limits_enforced": limits,
        "attack_angle_deg": attack_deg,
        "release_planned_mps": planned.map(norm),
        "release_planned_v": planned,
    });
    if let Some(i) = free {
        let v = vec3(rec, i, "arm.rock.v")?;
        let p = vec3(rec, i, "arm.rock.p")?;
        let end = vec3(rec, n - 1, "arm.rock.p")?;
        j["release_time_s"] = serde_json::json!(rec.times[i]);
        j["release_achieved_mps"] = serde_json::json!(norm(v));
        j["release_achieved_v"] = serde_json::json!(v);
        j["release_height_m"] = serde_json::json!(p[2]);
        j["release_p"] = serde_json::json!(p);
        if let Some(pv) = planned {
            j["release_speed_error"] = serde_json::json!((norm(v) - norm(pv)) / norm(pv));
        }
        let (dx, dy) = (end[0] - p[0], end[1] - p[1]);
        j["distance_m"] = serde_json::json!((dx * dx + dy * dy).sqrt());
    }
    if let Some(s) = col(rec, "water.skips") {
        j["skips"] = serde_json::json!(rec.row(n - 1)[s] as i64);
    }
    if let (Some(c), Some(a), Some(ia)) = (
        col(rec, "water.contact"),
        col(rec, "water.attack_angle"),
        col(rec, "water.impact_angle"),
    ) {
        // each entry into the water: time, position, impact and attack angles
        let mut contacts = Vec::new();
        let mut wet = false;
        for i in 0..n {
            let now = rec.row(i)[c] > 0.5;
            if now && !wet {
                let p = vec3(rec, i, "arm.rock.p").unwrap_or([f64::NAN; 3]);
                contacts.push(serde_json::json!({
                    "t_s": rec.times[i],
                    "x_m": p[0],
                    "y_m": p[1],
                    "impact_angle_deg": rec.row(i)[ia].to_degrees(),
                    "attack_angle_deg": rec.row(i)[a].to_degrees(),
                }));
            }
            wet = now;
        }
        j["contacts"] = serde_json::json!(contacts);
    }
    Some(j)
}

/// The report as lines for the terminal.
pub fn lines(r: &serde_json::Value) -> Vec<String> {
    let f = |k: &str| r[k].as_f64();
    let mut out = Vec::new();
    if let Some(t) = r["phase_timeline"].as_array() {
        let parts: Vec<String> = t
            .iter()
            .map(|p| {
                format!(
                    "{} {:.2} s",
                    p["phase"].as_str().unwrap_or("?"),
                    p["start_s"].as_f64().unwrap_or(f64::NAN)
                )
            })
            .collect();
        out.push(format!("phases: {}", parts.join(", ")));
    }
    out.push(format!(
        "robot {}, limits {}; release planned {:.3} m/s, achieved {} m/s ({}) at {} m height; attack angle {:.1} deg",
        r["robot"].as_str().unwrap_or("?"),
        if r["limits_enforced"].as_bool() == Some(true) { "enforced" } else { "off" },
        f("release_planned_mps").unwrap_or(f64::NAN),
        f("release_achieved_mps").map_or("-".into(), |v| format!("{v:.3}")),
        f("release_speed_error").map_or("-".into(), |e| format!("{:+.2} %", 100.0 * e)),
        f("release_height_m").map_or("-".into(), |v| format!("{v:.3}")),
        f("attack_angle_deg").unwrap_or(f64::NAN),
    ));
    let contacts = r["contacts"].as_array().map_or(0, Vec::len);
    out.push(format!(
        "skips {}, water contacts {contacts}, distance {} m",
        r["skips"].as_i64().map_or("-".into(), |s| s.to_string()),
        f("distance_m").map_or("-".into(), |d| format!("{d:.3}"))
    ));
    out
}
