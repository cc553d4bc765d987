//! `skipsim sweep` end to end (needs `scripts/build-fmus.sh`): launcher sweeps split into
//! shards merge into the whole table; the launch factors put the rock where they say; a throw
//! branched from the state saved at the load-up matches the same throw simulated from the
//! start; bad factors are refused by name.

use std::path::{Path, PathBuf};

use cosim::record::Columns;
use skipsim::run;
use skipsim::sweep::{self, Sweep};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn sweep_file(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

fn launcher_sweep() -> String {
    format!(
        r#"
scenario = "{}"
design = "grid"
[launch]
angle_deg = 10.0
spin = 60.0
height = 0.1
[parameters]
"water.force_point" = "com"
[factors]
"launch.speed" = [3.0, 5.0]
"launch.attack_deg" = [10.0, 20.0]
"water.model" = ["seed", "rosellini"]
"#,
        root().join("scenarios/launcher.toml").display()
    )
}

fn without_wall(t: &sweep::Table) -> Vec<Vec<String>> {
    let w = t.column("wall_s").unwrap();
    t.rows
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.remove(w);
            r
        })
        .collect()
}

#[test]
fn launcher_shards_merge_into_the_whole_sweep() {
    let (_d, file) = sweep_file("launcher.toml", &launcher_sweep());
    let sw = Sweep::load(&file, None).unwrap();
    assert_eq!(sw.points.len(), 8);
    assert!(sw.no_branch.is_some());
    let whole = sweep::execute(&sw, (1, 1), 2, |_| {}).unwrap();
    assert_eq!(whole.throws, 8);
    let a = sweep::execute(&sw, (1, 2), 1, |_| {}).unwrap();
    let b = sweep::execute(&sw, (2, 2), 1, |_| {}).unwrap();
    assert_eq!(a.throws + b.throws, 8);
    let (merged, missing) = sweep::merge(&[b.table, a.table]).unwrap();
    assert!(missing.is_empty());
    assert_eq!(without_wall(&merged), without_wall(&whole.table));
    let col = |name: &str| sweep::column(&whole.table, name).unwrap();
    let (attack, skips) = (col("launch.attack_deg"), col("skips"));
    let (first_attack, speed) = (col("first_attack_angle_deg"), col("launch.speed"));
    for i in 0..8 {
        // no torque (force at the centre of mass): the face keeps its launch attitude
        let a = attack[i].unwrap();
        assert!((first_attack[i].unwrap() - a).abs() < 0.5, "row {i}");
        assert!(skips[i].is_some());
    }
    // faster throws skip at least as often
    for i in 0..8 {
        for j in 0..8 {
            let same_rest = (0..whole.table.header.len())
                .filter(|&c| {
                    ["launch.attack_deg", "water.model"].contains(&whole.table.header[c].as_str())
                })
                .all(|c| whole.table.rows[i][c] == whole.table.rows[j][c]);
            if same_rest && speed[i] < speed[j] {
                assert!(skips[i] <= skips[j], "rows {i} {j}");
            }
        }
    }
    // the table and plots are written
    let out = tempfile::tempdir().unwrap();
    let fp = sweep::Fingerprint::of(&sw, (1, 1)).unwrap();
    let run = sweep::SweepRun::of(&file, &sw, (1, 1), &whole, &fp);
    let summary = sweep::Summary::of(&whole.table, sweep::Made::Sweep(run));
    let files = sweep::write(
        out.path(),
        &whole.table,
        &summary,
        skipsim::run::Format::Both,
    )
    .unwrap();
    assert!(out.path().join("sweep.csv").is_file());
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("sweep.json")).unwrap())
            .unwrap();
    assert_eq!(info["ok"], 8);
    assert_eq!(
        (&info["points"], &info["shard"]),
        (&8.into(), &"1/1".into())
    );
    assert_eq!(info["branching"], false);
    assert!(info["origin"]["scenario"].is_string(), "{info}");
    assert!(info["best"]["skips"].is_string(), "{info}");
    if !files.is_empty() {
        assert!(out.path().join("skips_heatmap.png").is_file());
    }
}

/// The message of a sweep file's refusal, which is the scenario's kind of error.
fn refused(file: &std::path::Path) -> String {
    let e = Sweep::load(file, None).err().unwrap();
    assert_eq!(e.kind, skipsim::Kind::Scenario, "{e}");
    e.message
}

#[test]
fn bad_sweeps_are_refused_by_name() {
    let text = launcher_sweep().replace("\"water.model\"", "\"water.no_such\"");
    let (_d, file) = sweep_file("bad.toml", &text);
    let e = refused(&file);
    assert!(e.contains("no_such"), "{e}");
    let text = launcher_sweep().replace("\"launch.attack_deg\"", "\"launch.pitch\"");
    let (_d, file) = sweep_file("bad.toml", &text);
    let e = refused(&file);
    assert!(e.contains("launch.pitch"), "{e}");
    // the radian names of earlier sweep files are refused with the degree name to use
    let text = launcher_sweep().replace("\"launch.attack_deg\"", "\"launch.attack\"");
    let (_d, file) = sweep_file("bad.toml", &text);
    let e = refused(&file);
    assert!(e.contains("as `launch.attack_deg`"), "{e}");
    let text = launcher_sweep().replace("angle_deg = 10.0", "angle = 0.17");
    let (_d, file) = sweep_file("bad.toml", &text);
    let e = refused(&file);
    assert!(e.contains("angle"), "{e}");
    let text = launcher_sweep().replace("design = \"grid\"", "design = \"random\"");
    let (_d, file) = sweep_file("bad.toml", &text);
    let e = refused(&file);
    assert!(e.contains("samples"), "{e}");
}

/// A fixed parameter (the rock's mass shapes the pick) cannot branch: the sweep says so and
/// runs every throw from the start.
#[test]
fn a_fixed_factor_turns_branching_off() {
    let text = format!(
        r#"
scenario = "{}"
[branch]
when = "planner.loaded"
hold = {{ "planner.hold_at_load_up" = true }}
go = {{ "planner.hold_at_load_up" = false }}
[factors]
"arm.rock.mass" = [0.05, 0.06]
"#,
        root().join("scenarios/default.toml").display()
    );
    let (_d, file) = sweep_file("fixed.toml", &text);
    let sw = Sweep::load(&file, None).unwrap();
    let why = sw.no_branch.unwrap();
    assert!(
        why.contains("arm.rock.mass") && why.contains("fixed"),
        "{why}"
    );
}

/// The sweep's branch point: one base run held at the load-up, its state saved and
/// serialised; a throw restored from it with another release speed matches the same throw
/// simulated from t = 0: skips within one, release speed within 0.5 %, the stone's impact
/// angle at its first contact within 0.5 deg and its attack angle within 1 deg (0.03 and
/// 0.62 deg measured: the spun stone's attitude at the water carries the hand's tumble at
/// release, which the planner limits but does not zero). (Not the distance: after a few
/// hops it is chaotic in the release; the branched release 0.07 % slower than the whole
/// run's lands 2.19 m against 2.51 m with the default water model.) A scenario held at the
/// load-up whose `[[on]]` table sets the same request there (as `skipsim optimize` writes
/// `best.toml`) is the branched throw itself, to the last bit: the same skips, distance and
/// release, although it steps on from the base run where the sweep restored a serialised
/// state into another instance.
#[test]
fn a_branched_throw_matches_the_whole_run() {
    let text = format!(
        r#"
scenario = "{}"
throw_time = 10.0
[branch]
when = "planner.loaded"
hold = {{ "planner.hold_at_load_up" = true }}
go = {{ "planner.hold_at_load_up" = false }}
[factors]
"planner.release.speed" = [3.9]
"#,
        root().join("scenarios/default.toml").display()
    );
    let (_d, file) = sweep_file("branch.toml", &text);
    let sw = Sweep::load(&file, None).unwrap();
    assert!(sw.no_branch.is_none(), "{:?}", sw.no_branch);
    let out = sweep::execute(&sw, (1, 1), 1, |_| {}).unwrap();
    let b = out.branch.as_ref().expect("branched");
    assert!(b.time > 10.0, "branch at {} s", b.time);
    let col = |name: &str| sweep::column(&out.table, name).unwrap()[0];
    let job = run::job(
        &root().join("scenarios/default.toml"),
        &["planner.release.speed=3.9".to_string()],
    )
    .unwrap();
    let (_, whole) = run::execute(&job, None, None, &[], |_| {}).unwrap();
    let s = whole.summary.rockskip.as_ref().unwrap();
    println!(
        "branched: {:?} skips, {:?} m/s, {:?} m; whole: {:?} skips, {:?} m/s, {:?} m",
        col("skips"),
        col("release_achieved_mps"),
        col("distance_m"),
        s.skips,
        s.release_achieved_mps,
        s.distance_m
    );
    // the spun stone's last skip can be marginal (with the water model before issue 29's
    // 3-D rise the branched release made 2 skips to the whole run's 3); more than one apart
    // is a fault
    let skips = s.skips.unwrap() as f64;
    assert!((col("skips").unwrap() - skips).abs() <= 1.0);
    let v = s.release_achieved_mps.unwrap();
    assert!((col("release_achieved_mps").unwrap() - v).abs() < 0.005 * v);
    assert!((col("release_planned_mps").unwrap() - 3.9).abs() < 0.05);
    let first = &s.contacts.as_ref().unwrap()[0];
    println!(
        "first contact: impact {:?} / {} deg, attack {:?} / {} deg",
        col("first_impact_angle_deg"),
        first.impact_angle_deg,
        col("first_attack_angle_deg"),
        first.attack_angle_deg
    );
    assert!((col("first_impact_angle_deg").unwrap() - first.impact_angle_deg).abs() < 0.5);
    assert!((col("first_attack_angle_deg").unwrap() - first.attack_angle_deg).abs() < 1.0);

    // the branched throw as a scenario: held at the load-up, the request set there
    let default = std::fs::read_to_string(root().join("scenarios/default.toml")).unwrap();
    let system = root().join("target/ssp/rockskip.ssp");
    let held = default
        .replace(
            "system = \"../target/ssp/rockskip.ssp\"",
            &format!("system = \"{}\"", system.display()),
        )
        .replacen(
            "[parameters]\n",
            "[parameters]\n\"planner.hold_at_load_up\" = true\n",
            1,
        );
    assert_ne!(held, default);
    let text = format!(
        "{held}\n[[on]]\nwhen = \"planner.loaded\"\nset = {{ \"planner.hold_at_load_up\" = false, \
         \"planner.release.speed\" = 3.9 }}\nstop_after = 10.0\n"
    );
    let scenario = _d.path().join("on.toml");
    std::fs::write(&scenario, text).unwrap();
    let job = run::job(&scenario, &[]).unwrap();
    let (_, on) = run::execute(&job, None, None, &[], |_| {}).unwrap();
    let s = on.summary.rockskip.as_ref().unwrap();
    println!(
        "[[on]]: {:?} skips, {:?} m/s, {:?} m, ended at {} s (branch at {} s)",
        s.skips, s.release_achieved_mps, s.distance_m, on.summary.end_s, b.time
    );
    assert_eq!(s.skips.map(|k| k as f64), col("skips"));
    assert_eq!(s.distance_m, col("distance_m"));
    assert_eq!(s.release_planned_mps, col("release_planned_mps"));
    assert_eq!(s.release_achieved_mps, col("release_achieved_mps"));
    assert_eq!(
        on.summary.end_s - b.time,
        col("sim_s").unwrap(),
        "the throw's part of the run"
    );
    // one run's record: every time once, in order
    let t = &on.record.times;
    assert!(t.windows(2).all(|w| w[0] < w[1]));
}

/// The paper's trend from its water model, without the robot (sweeps/seed-launch.toml: the
/// paper's puck launched at its measured release speeds and faster, from three heights): at a
/// 20 deg attack angle more speed gives more skips and a higher release no more; a flat face
/// (the paper's request) never skips, since its corrected lift only brakes the fall.
#[test]
fn the_papers_trend_holds_for_its_puck_and_water_model() {
    let sw = Sweep::load(&root().join("sweeps/seed-launch.toml"), None).unwrap();
    let out = sweep::execute(&sw, (1, 1), 2, |_| {}).unwrap();
    let t = &out.table;
    let (speed, height, attack, skips) = (
        sweep::column(t, "launch.speed").unwrap(),
        sweep::column(t, "launch.height").unwrap(),
        sweep::column(t, "launch.attack_deg").unwrap(),
        sweep::column(t, "skips").unwrap(),
    );
    let at = |v: f64, h: f64, a: f64| {
        (0..t.rows.len())
            .find(|&i| speed[i] == Some(v) && height[i] == Some(h) && attack[i] == Some(a))
            .and_then(|i| skips[i])
            .unwrap()
    };
    let tilted = 20.0;
    let speeds = [9.9, 12.6, 14.4, 20.0, 25.0];
    let heights = [0.3, 0.5, 0.8];
    for h in heights {
        for w in speeds.windows(2) {
            assert!(at(w[0], h, tilted) <= at(w[1], h, tilted), "{w:?} at {h} m");
        }
        assert!(at(25.0, h, tilted) > at(9.9, h, tilted) + 5.0);
        for v in speeds {
            assert_eq!(at(v, h, 0.0), 0.0, "flat at {v} m/s from {h} m");
        }
    }
    for v in speeds {
        for w in heights.windows(2) {
            assert!(at(v, w[0], tilted) >= at(v, w[1], tilted), "{v} m/s: {w:?}");
        }
    }
    assert!(at(25.0, 0.3, tilted) > at(25.0, 0.8, tilted));
}

/// The command line as a batch system would use it: two shards in two processes, then
/// `skipsim merge`; the merged table has every throw once, and a missing shard is reported.
#[test]
fn the_command_line_runs_shards_and_merges_them() {
    let exe = env!("CARGO_BIN_EXE_skipsim");
    let (dir, file) = sweep_file("launcher.toml", &launcher_sweep());
    let out = |name: &str| dir.path().join(name);
    for (i, name) in [(1, "a"), (2, "b")] {
        let o = std::process::Command::new(exe)
            .args(["sweep", file.to_str().unwrap(), "--quiet", "--shard"])
            .arg(format!("{i}/2"))
            .arg("--out")
            .arg(out(name))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{stdout} {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            stdout.contains("4 throws") && stdout.contains("per throw"),
            "{stdout}"
        );
    }
    let o = std::process::Command::new(exe)
        .arg("merge")
        .arg(out("a/sweep.csv"))
        .arg(out("b/sweep.csv"))
        .arg("--out")
        .arg(out("all"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let merged = sweep::read_table(&out("all/sweep.csv")).unwrap();
    let idx: Vec<usize> = merged.rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(idx, (0..8).collect::<Vec<_>>());
    // shard 2 alone: every other index missing, said so
    let o = std::process::Command::new(exe)
        .arg("merge")
        .arg(out("b/sweep.csv"))
        .arg("--out")
        .arg(out("half"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("missing"), "{stdout}");
    // a bad shard is refused
    let o = std::process::Command::new(exe)
        .args(["sweep", file.to_str().unwrap(), "--shard", "3/2"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shard"));
}

/// Factors of FMU variables written in a display unit: the default sweep's attack angle
/// `{ min = 0, max = 45, levels = 10, unit = "deg" }` and the seed sweep's `["0 deg",
/// "20 deg"]` are radians in the design (k 5 deg, as `to_radians` gives them); an unknown
/// unit is refused naming the factor and the units the variable takes.
#[test]
fn factors_in_degrees_are_radians_in_the_design() {
    use cosim::ssp::Value;
    let column = |s: &Sweep, name: &str| -> Vec<f64> {
        let i = s.names.iter().position(|n| n == name).unwrap();
        let mut v: Vec<f64> = s
            .points
            .iter()
            .map(|p| match p[i] {
                Value::Real(x) => x,
                ref other => panic!("{other:?}"),
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let s = Sweep::load(&root().join("sweeps/default.toml"), None).unwrap();
    let want: Vec<f64> = (0..10).map(|k| f64::to_radians(5.0 * k as f64)).collect();
    let got = column(&s, "planner.release.attack");
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() <= 1e-16, "{g} vs {w}");
    }
    assert_eq!(got.len(), 10);
    let s = Sweep::load(&root().join("sweeps/seed.toml"), None).unwrap();
    assert_eq!(
        column(&s, "planner.release.attack"),
        [0.0, 20f64.to_radians()]
    );
    let text = std::fs::read_to_string(root().join("sweeps/default.toml"))
        .unwrap()
        .replace("unit = \"deg\"", "unit = \"grad\"")
        .replace(
            "../scenarios",
            &root().join("scenarios").display().to_string(),
        );
    let (_d, file) = sweep_file("bad.toml", &text);
    let e = refused(&file);
    assert!(
        e.contains("planner.release.attack") && e.contains("unknown unit `grad`"),
        "{e}"
    );
    assert!(e.contains("rad or deg"), "{e}");
}

/// A factor named without a component (`rock.thickness`) is the quantity of the whole system
/// it is in a scenario: every FMU that has it gets each level. The sweep's throws equal runs
/// of a copy of the scenario that sets `arm.rock.thickness` and `water.rock.thickness`
/// explicitly, distance for distance.
#[test]
fn a_shared_factor_is_set_in_every_fmu_that_has_it() {
    let text = format!(
        "scenario = \"{}\"\ndesign = \"grid\"\n[factors]\n\"rock.thickness\" = [0.004, 0.008]\n",
        root().join("scenarios/launcher.toml").display()
    );
    let (_d, file) = sweep_file("shared.toml", &text);
    let sw = Sweep::load(&file, None).unwrap();
    let out = sweep::execute(&sw, (1, 1), 2, |_| {}).unwrap();
    let distance = sweep::column(&out.table, "distance_m").unwrap();
    let scenario = std::fs::read_to_string(root().join("scenarios/launcher.toml"))
        .unwrap()
        .replace(
            "../target/ssp",
            &root().join("target/ssp").display().to_string(),
        )
        .replace("\"rock.thickness\" = 0.006\n", "");
    let (_d2, own) = sweep_file("own.toml", &scenario);
    for (i, t) in [0.004, 0.008].iter().enumerate() {
        let sets = [
            format!("arm.rock.thickness={t}"),
            format!("water.rock.thickness={t}"),
        ];
        let job = run::job(&own, &sets).unwrap();
        let (_, o) = run::execute(&job, None, None, &[], |_| {}).unwrap();
        let d = o.summary.rockskip.unwrap().distance_m.unwrap();
        assert_eq!(distance[i], Some(d), "thickness {t}");
    }
    assert_ne!(distance[0], distance[1]);
}

#[test]
fn a_sweeps_stop_time_replaces_the_scenarios() {
    // the launcher's scenario runs 10 s; the sweep's stop time 0.05 s ends every throw there
    // (in the air: 0 skips), and the table says so
    let text = launcher_sweep().replace("design = \"grid\"", "design = \"grid\"\nstop_time = 0.05");
    let (_d, file) = sweep_file("short.toml", &text);
    let sw = Sweep::load(&file, None).unwrap();
    let out = sweep::execute(&sw, (1, 1), 2, |_| {}).unwrap();
    let t = &out.table;
    let sim = t.column("sim_s").unwrap();
    let skips = t.column("skips").unwrap();
    for r in &t.rows {
        let s: f64 = r[sim].parse().unwrap();
        assert!((s - 0.05).abs() < 1e-9, "{r:?}");
        assert_eq!(r[skips], "0");
    }
}

/// Every sweep the project ships (sweeps/*.toml, which scripts/results.sh runs) loads: its
/// scenario, its factors' names and units against the system, its design.
#[test]
fn every_shipped_sweep_loads() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("sweeps"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let s = Sweep::load(f, None).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(!s.points.is_empty(), "{}", f.display());
    }
}
