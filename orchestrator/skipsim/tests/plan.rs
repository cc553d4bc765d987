//! `skipsim plan` as a user runs it: one JSON object on stdout.

use std::process::Command;

fn plan(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .arg("plan")
        .args(args)
        .output()
        .expect("run skipsim");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn a_feasible_throw_reports_its_release_and_the_largest_feasible_speed() {
    let j = plan(&[
        "--robot", "iiwa7", "--speed", "2", "--height", "0.5", "--attack", "20",
    ]);
    assert_eq!(j["ok"], true);
    let p = j["release"]["p"].as_array().unwrap();
    assert!((p[2].as_f64().unwrap() - 0.5).abs() <= 0.005);
    assert!((j["release"]["speed_mps"].as_f64().unwrap() - 2.0).abs() <= 0.04);
    assert!((j["release"]["pitch_deg"].as_f64().unwrap() - 20.0).abs() <= 0.02f64.to_degrees());
    assert!(j["max_joint_speed_ratio"].as_f64().unwrap() <= 1.0 + 1e-6);
    let vmax = j["max_feasible_speed"].as_f64().unwrap();
    assert!(vmax >= 2.0, "{vmax}");
    for key in ["duration_s", "solve_ms"] {
        assert!(j[key].as_f64().unwrap() > 0.0, "{key}");
    }
}

#[test]
fn an_infeasible_throw_says_why_instead_of_throwing_something_else() {
    let j = plan(&["--speed", "9", "--no-max-speed"]);
    assert_eq!(j["ok"], false);
    assert!(j["reason"].as_str().unwrap().contains("joint limits"));
}

#[test]
fn bad_arguments_are_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args(["plan", "--speed", "-3"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--speed"));
}

#[test]
fn the_load_up_can_be_left_to_the_optimiser() {
    let fixed = plan(&["--speed", "3", "--no-max-speed"]);
    let free = plan(&["--speed", "3", "--no-max-speed", "--free-load-up"]);
    assert_eq!(free["ok"], true);
    let a: Vec<f64> = fixed["load_up"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let b: Vec<f64> = free["load_up"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(a, planner::throw::LOAD_UP.to_vec());
    assert!(a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-3), "{b:?}");
}

/// `--hand thrower` plans as the planner FMU plans for the thrower: the stone seated on the
/// back stop (the tool on the approach axis, behind the grasp point by the V's seat less its
/// clearance, from models), which is nearer the wrist than the WSG 50's face grasp and so
/// slower within the limits; and a spin request left to the spinner, the swing the same.
#[test]
fn the_thrower_is_planned_with_the_stone_seated_and_its_spin_left_to_the_spinner() {
    let args = ["--speed", "3", "--height", "0.55", "--attack", "15"];
    let wsg = plan(&args);
    let thrower = plan(&[&args[..], &["--hand", "thrower"]].concat());
    assert_eq!(wsg["hand"], "wsg50");
    assert_eq!(thrower["hand"], "thrower");
    let v = models::Hand::Thrower.back_stop().unwrap();
    let tool = |j: &serde_json::Value| -> Vec<f64> {
        j["tool"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let t = tool(&thrower);
    assert!(t[0].abs() < 1e-12 && t[2].abs() < 1e-12, "{t:?}");
    assert!((t[1] - (v.seat - v.clearance)).abs() < 1e-12, "{t:?}");
    assert!(tool(&wsg)[1] > t[1] + 0.05, "{:?}", tool(&wsg));
    assert_eq!(thrower["ok"], true);
    let fastest = |j: &serde_json::Value| j["max_feasible_speed"].as_f64().unwrap();
    assert!(
        fastest(&thrower) < fastest(&wsg),
        "{} vs {}",
        fastest(&thrower),
        fastest(&wsg)
    );
    // 10 rev/s asked: the thrower's swing is the one planned without the request
    let spun = plan(
        &[
            &args[..],
            &["--hand", "thrower", "--spin", "10", "--no-max-speed"],
        ]
        .concat(),
    );
    assert_eq!(spun["ok"], true);
    assert_eq!(
        spun["release"]["spin_rev_s"],
        thrower["release"]["spin_rev_s"]
    );
    assert!(spun["release"]["spin_rev_s"].as_f64().unwrap().abs() < 2.0);
}
