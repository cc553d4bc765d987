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
