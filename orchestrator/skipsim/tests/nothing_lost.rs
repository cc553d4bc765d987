//! Nothing is lost (issue 31): a run stopped by Ctrl-C keeps its results and says so; a run
//! killed outright leaves its rows in results.partial.csv and the previous run's files
//! untouched; a folder in use is locked (a second run, a `sweep --fresh` that would wipe a
//! live journal); a second run replaces the first whole; shards of different sweeps are not
//! merged.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn skipsim(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_skipsim"));
    c.args(args)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Waits (at most 60 s) until `path` exists with at least `lines` lines.
fn wait_for_lines(child: &mut Child, path: &Path, lines: usize) {
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(path).map_or(0, |t| t.lines().count());
        if n >= lines {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the run ended ({status}) before {} had {lines} lines",
                path.display()
            );
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no rows streamed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The rows of a results table and the last time, checking every line is whole.
fn rows(path: &Path) -> (usize, f64) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let width = lines.next().unwrap().split(',').count();
    let mut n = 0;
    let mut last = f64::NAN;
    for l in lines {
        let fields: Vec<&str> = l.split(',').collect();
        assert_eq!(fields.len(), width, "a cut row: {l}");
        last = fields[0].parse().unwrap();
        n += 1;
    }
    (n, last)
}

#[test]
fn an_interrupted_run_keeps_its_results_and_a_killed_one_its_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // Ctrl-C: the run stops at the next step, writes everything it has and says so
    let mut child = skipsim(&["run", "scenarios/default.toml", "--out", s(&out)])
        .spawn()
        .unwrap();
    wait_for_lines(&mut child, &out.join("results.partial.csv"), 2000);
    signal(&child, "-INT");
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted at t = "), "{err}");
    let sm = summary(&out);
    assert_eq!(sm["status"], "interrupted");
    let (n, last) = rows(&out.join("results.csv"));
    assert!(n >= 2000, "{n} rows");
    assert_eq!(last, sm["end_s"].as_f64().unwrap());
    assert!(!out.join("results.partial.csv").exists());
    assert!(!out.join(".incoming").exists());
    let listed: Vec<String> = serde_json::from_value(sm["files"].clone()).unwrap();
    for f in &listed {
        assert!(out.join(f).is_file(), "{f} listed but missing");
    }
    assert!(listed.contains(&"replay.html".to_string()));

    // kill -9: nothing can be said, but the rows streamed until then are on disk, whole, and
    // the previous run's files are untouched
    let before = std::fs::read(out.join("results.csv")).unwrap();
    let mut child = skipsim(&["run", "scenarios/default.toml", "--out", s(&out)])
        .spawn()
        .unwrap();
    wait_for_lines(&mut child, &out.join("results.partial.csv"), 2000);
    signal(&child, "-KILL");
    child.wait().unwrap();
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), before);
    assert_eq!(summary(&out)["status"], "interrupted");
    let (n, _) = rows(&out.join("results.partial.csv"));
    assert!(n >= 1999, "{n} rows kept");

    // a run into the folder again replaces both: no partial rows, and no replay of the
    // earlier run beside a run that wrote none
    let o = skipsim(&[
        "run",
        "scenarios/launcher.toml",
        "--out",
        s(&out),
        "--no-replay",
        "--quiet",
    ])
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    left.sort();
    let sm = summary(&out);
    let listed: Vec<String> = serde_json::from_value(sm["files"].clone()).unwrap();
    assert_eq!(left, listed, "only the last run's files");
    assert!(
        !listed
            .iter()
            .any(|f| f.starts_with("replay") || f.starts_with("joint"))
    );
    assert_eq!(sm["status"], "ok");
}

#[test]
fn a_folder_in_use_is_locked() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("busy");
    // a finished run in the folder (for `replay`), then one long enough to be found running
    // (a 10 us step: about ten times the default's)
    let o = skipsim(&[
        "run",
        "scenarios/launcher.toml",
        "--out",
        s(&out),
        "--quiet",
    ])
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut child = skipsim(&[
        "run",
        "scenarios/default.toml",
        "--out",
        s(&out),
        "--step",
        "1e-5",
    ])
    .spawn()
    .unwrap();
    wait_for_lines(&mut child, &out.join("results.partial.csv"), 2);
    for args in [
        vec!["run", "scenarios/launcher.toml", "--out", s(&out)],
        vec!["sweep", "sweeps/quick.toml", "--fresh", "--out", s(&out)],
        vec!["replay", s(&out)],
    ] {
        let o = skipsim(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(
            err.contains("in use by another skipsim (skipsim run, process"),
            "{args:?}: {err}"
        );
    }
    signal(&child, "-KILL");
    child.wait().unwrap();
    // the lock goes with the process, however it ended
    let o = skipsim(&[
        "run",
        "scenarios/launcher.toml",
        "--out",
        s(&out),
        "--quiet",
    ])
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn shards_of_different_sweeps_are_not_merged() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let launcher = root().join("scenarios/launcher.toml");
    for (name, speeds) in [("a", "[3.0, 4.0]"), ("b", "[3.0, 5.0]")] {
        std::fs::write(
            d.join(format!("{name}.toml")),
            format!(
                "scenario = \"{}\"\ndesign = \"grid\"\n[factors]\n\"launch.speed\" = {speeds}\n",
                launcher.display()
            ),
        )
        .unwrap();
    }
    let shard = |file: &str, k: &str| {
        let out = d.join(format!("{file}-{}", &k[..1]));
        let o = skipsim(&[
            "sweep",
            s(&d.join(format!("{file}.toml"))),
            "--shard",
            k,
            "--out",
            s(&out),
            "--quiet",
        ])
        .output()
        .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out.join("sweep.csv")
    };
    let (a1, a2, b2) = (shard("a", "1/2"), shard("a", "2/2"), shard("b", "2/2"));
    let merged = d.join("merged");
    let o = skipsim(&["merge", s(&a1), s(&b2), "--out", s(&merged)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("are shards of different sweeps (their design (factors or points) differ"),
        "{err}"
    );
    assert!(!merged.join("sweep.csv").exists());
    let o = skipsim(&["merge", s(&a1), s(&a2), "--out", s(&merged)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["throws"], 2);
    assert!(json["origin"]["design"].is_string());
}
