//! Bad command lines and files (issue 31), each refused before any simulation: a non-zero
//! exit, a message on stderr that names what was wrong, and never a panic (the panic hook
//! would say "internal error"), a hang (each is given 30 s, and none needs more than a
//! fraction of one) or a result.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `skipsim args` in `dir` and returns its stderr, checking that it was refused.
fn refused(dir: &Path, args: &[&str], says: &str) -> String {
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            panic!("{args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} was accepted: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("internal error"),
        "{args:?} panicked: {err}"
    );
    assert!(err.contains(says), "{args:?}: expected {says:?} in: {err}");
    err
}

#[test]
fn bad_command_lines_are_refused_at_once_naming_what_is_wrong() {
    let root = root();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let default = root.join("scenarios/default.toml");
    let default = default.to_str().unwrap();
    let launcher = root.join("scenarios/launcher.toml");
    let launcher = launcher.to_str().unwrap();
    let ssp = root.join("target/ssp/launcher.ssp");
    let ssp = ssp.to_str().unwrap();
    std::fs::write(dir.join("a-file"), "").unwrap();
    let write = |name: &str, text: String| std::fs::write(dir.join(name), text).unwrap();
    write(
        "late.toml",
        format!("system = \"{ssp}\"\nstart_time = 1e15\nstop_time = 1.0000000000001e15\n"),
    );
    write(
        "neg.toml",
        format!("system = \"{ssp}\"\nstop_time = 1.0\n[launch]\nspeed = -4\n"),
    );
    write(
        "adaptive.toml",
        format!(
            "system = \"{ssp}\"\nstop_time = 0.1\n[step]\nmode = \"adaptive\"\nsize = 1e-3\nmin = 1e-2\nmax = 1e-4\n"
        ),
    );
    let sweep = |name: &str, factors: &str| {
        write(
            name,
            format!("scenario = \"{launcher}\"\ndesign = \"grid\"\n[factors]\n{factors}\n"),
        )
    };
    sweep("nan.toml", "\"launch.speed\" = [3.0, nan]");
    sweep("one.toml", "\"launch.speed\" = [3.0]");
    sweep("output.toml", "\"water.skips\" = [1, 2]");
    sweep("huge.toml", "\"launch.speed\" = [3.0, 1e308]");
    sweep(
        "grid.toml",
        &["speed", "attack_deg", "height", "spin"]
            .map(|f| format!("\"launch.{f}\" = {{ min = 0.1, max = 0.2, levels = 1000000 }}"))
            .join("\n"),
    );
    write(
        "ends-never.toml",
        format!("system = \"{ssp}\"\nstop_time = 1.0\nend_when = \"water.rho\"\n"),
    );
    write(
        "event-fixed.toml",
        format!(
            "system = \"{ssp}\"\nstop_time = 1.0\n[step]\nsize = 1e-3\nevents = [\"water.model\"]\n"
        ),
    );
    // a scenario's [[on]] tables (run::on): the condition, the values, the time after
    let on = |name: &str, table: &str| {
        write(
            name,
            format!("system = \"{ssp}\"\nstop_time = 1.0\n[[on]]\n{table}\n"),
        )
    };
    on("on-real.toml", "when = \"water.depth\"");
    on("on-none.toml", "when = \"water.nothing\"");
    on("on-param.toml", "when = \"water.rho\"");
    on(
        "on-range.toml",
        "when = \"water.contact\"\nset = { \"water.rho\" = 1e300 }",
    );
    on(
        "on-nan.toml",
        "when = \"water.contact\"\nset = { \"water.rho\" = nan }",
    );
    on(
        "on-fixed.toml",
        "when = \"water.contact\"\nset = { \"rock.mass\" = 0.1 }",
    );
    on(
        "on-output.toml",
        "when = \"water.contact\"\nset = { \"water.skips\" = 3 }",
    );
    on(
        "on-word.toml",
        "when = \"water.contact\"\nset = { \"water.rho\" = \"heavy\" }",
    );
    for (name, t) in [("0", "0"), ("neg", "-1"), ("inf", "inf"), ("huge", "1e300")] {
        on(
            &format!("on-after-{name}.toml"),
            &format!("when = \"water.contact\"\nstop_after = {t}"),
        );
    }
    on("on-key.toml", "when = \"water.contact\"\nstop = 1");
    // a sweep's and a search's throws set their own values: a scenario's [[on]] is refused
    write(
        "on-launcher.toml",
        format!(
            "{}\n[[on]]\nwhen = \"water.contact\"\nset = {{ \"water.surface_z\" = -1.0 }}\n",
            std::fs::read_to_string(launcher)
                .unwrap()
                .replace("../target/", &format!("{}/", root.join("target").display()))
        ),
    );
    write(
        "on-sweep.toml",
        "scenario = \"on-launcher.toml\"\n[factors]\n\"launch.speed\" = [3.0, 4.0]\n".into(),
    );
    write(
        "on-problem.toml",
        "scenario = \"on-launcher.toml\"\n[variables]\n\"launch.speed\" = { min = 2.0, max = 4.0 }\n\
         [objective]\ngoal = \"skips\"\n"
            .into(),
    );
    write(
        "backwards.toml",
        format!(
            "scenario = \"{launcher}\"\n[variables]\n\"launch.speed\" = {{ min = 4.0, max = 2.0 }}\n[objective]\ngoal = \"skips\"\n"
        ),
    );
    write("header.csv", "index,launch.speed,status\n".into());
    write(
        "index.csv",
        "index,launch.speed,status\n100000000000,3,ok\n".into(),
    );
    let cases: &[(&[&str], &str)] = &[
        // a problem's variables are named as variables, not as the sweep's factors they become
        (
            &["optimize", "backwards.toml"],
            "variable `launch.speed`: min 4, max 2: expected finite numbers with min <= max",
        ),
        (
            &["run", default, "--step-timeout", "1e300"],
            "--step-timeout 1e300",
        ),
        (
            &["run", default, "--step-timeout", "nan"],
            "--step-timeout NaN",
        ),
        (&["run", default, "--step", "1e-300"], "at most 1e8 steps"),
        (
            &["run", default, "--stop-time", "1e300"],
            "at most 1e8 steps",
        ),
        (&["run", default, "--step", "0"], "must be positive"),
        (
            &["run", default, "--step", "20"],
            "--step 20: refused at the first step (above); choose a smaller step",
        ),
        (
            &["run", default, "--stop-time", "inf"],
            "is not after the start",
        ),
        (&["run", default, "--step", "abc"], "invalid value 'abc'"),
        (
            &[
                "run",
                default,
                "--output",
                "water.skips",
                "--output",
                "water.skips",
            ],
            "outputs: `water.skips` is asked for twice (entries 1 and 2): give it once",
        ),
        (
            &["run", default, "--format", "xml"],
            "invalid value 'xml' for '--format <FORMAT>'",
        ),
        (
            &["run", default, "--format", "csv", "--format", "parquet"],
            "'--format <FORMAT>' cannot be used multiple times",
        ),
        (
            &["run", default, "--out", "a-file"],
            "is a file; expected a folder",
        ),
        (&["run", "late.toml"], "cannot advance the time"),
        (&["run", "neg.toml"], "[launch] speed = -4.0 m/s"),
        (&["run", "adaptive.toml"], "step.min"),
        (
            &["run", default, "--set", "water.model=bogus"],
            "has no item `bogus` (its items: seed, nagahiro, bocquet, rosellini)",
        ),
        (
            &["sweep", "nan.toml", "--out", "o"],
            "is not a finite number",
        ),
        (&["sweep", "huge.toml", "--out", "o"], "speed = 1e308 m/s"),
        (&["sweep", "grid.toml", "--out", "o"], "1.000e24 points"),
        (
            &["sweep", "one.toml", "--jobs", "0", "--out", "o"],
            "--jobs 0",
        ),
        (
            &["sweep", "output.toml", "--out", "o"],
            "`water.skips` is an output",
        ),
        (
            &["run", default, "--set", "planner.robot=iiwa14"],
            "`arm.robot` = iiwa7 but `planner.robot` = iiwa14",
        ),
        (
            &[
                "run",
                default,
                "--set",
                "water.rho=1100",
                "--set",
                "water.rho=1200",
            ],
            "--set `water.rho` is given twice",
        ),
        (
            &["run", default, "--set", "water.rho=1e300"],
            "`water.rho` = 1e300: water: fmi2SetReal returned fmi2Error: fmi2SetReal: `rho` = 1e300 kg/m3 refused: outside its range [500, 2000] kg/m3",
        ),
        (
            &["run", "on-real.toml"],
            "[[on]] 1 when `water.depth` is Real: expected a Boolean",
        ),
        (
            &["run", "on-none.toml"],
            "[[on]] 1 when: component `water` (water) has no variable `nothing`",
        ),
        (
            &["run", "on-param.toml"],
            "[[on]] 1 when `water.rho` is Real: expected a Boolean",
        ),
        (
            &["run", "on-range.toml"],
            "[[on]] 1 (when = \"water.contact\") set: `water.rho` = 1e300: water: fmi2SetReal returned fmi2Error: fmi2SetReal: `rho` = 1e300 kg/m3 refused: outside its range [500, 2000] kg/m3",
        ),
        (
            &["run", "on-nan.toml"],
            "`rho` = NaN refused: not a finite number",
        ),
        (
            &["run", "on-fixed.toml"],
            "set: `arm.rock.mass` is a fixed parameter, which cannot change after initialisation: set it in [parameters]",
        ),
        (
            &["run", "on-output.toml"],
            "set: `water.skips` is an output: expected a tunable parameter or an input",
        ),
        (
            &["run", "on-word.toml"],
            "set: `water.rho` = \"heavy\": expected a number and its unit",
        ),
        (
            &["run", "on-after-0.toml"],
            "stop_after = 0.0: expected a time in seconds above 0 and at most 3.2e7",
        ),
        (&["run", "on-after-neg.toml"], "stop_after = -1.0: expected"),
        (&["run", "on-after-inf.toml"], "stop_after = inf: expected"),
        (
            &["run", "on-after-huge.toml"],
            "stop_after = 1e300: expected",
        ),
        (
            &["sweep", "on-sweep.toml", "--out", "on-sweep"],
            "the scenario has [[on]] tables, which a sweep or a search (skipsim optimize) does not apply",
        ),
        (
            &["optimize", "on-problem.toml", "--out", "on-problem"],
            "the scenario has [[on]] tables, which a sweep or a search (skipsim optimize) does not apply",
        ),
        (
            &[
                "accuracy",
                "--scenario",
                "on-launcher.toml",
                "--out",
                "on-accuracy",
            ],
            "the scenario has [[on]] tables, which skipsim accuracy does not apply",
        ),
        (
            &["run", "on-key.toml"],
            "unknown field `stop`, expected one of `when`, `set`, `stop_after`",
        ),
        (
            &["run", "ends-never.toml"],
            "end_when `water.rho` is Real: expected a Boolean",
        ),
        (
            &["run", "event-fixed.toml"],
            "step.events `water.model` is a tunable parameter, which changes only when it is set, never by the model during a run",
        ),
        (
            &["plan", "--speed", "3", "--height", "1e300"],
            "--height 1e300: `release.height` = 1e300 m refused: outside its range [0.05, 1.5] m",
        ),
        (
            &["plan", "--speed", "3", "--attack", "100"],
            "--attack 100: `release.attack` = 1.7453292519943295 rad refused: outside its range [-1.2, 1.2] rad",
        ),
        (
            &["plan", "--speed", "0"],
            "--speed 0: `release.speed` = 0 m/s refused: outside its range [0.1, 50] m/s",
        ),
        (
            &["run", default, "--stop-time", "-1"],
            "stop time -1.0 s is not after the start 0.0 s",
        ),
        (
            &["run", default, "--step", "-1"],
            "step -1.0 s must be positive",
        ),
        (
            &["plan", "--speed", "3", "--heading", "-100"],
            "--heading -100: `release.heading` = -1.7453292519943295 rad refused",
        ),
        (
            &["sweep", "one.toml", "--jobs", "100000", "--out", "o"],
            "--jobs 100000: expected 1 to",
        ),
        (
            &["sweep", "one.toml", "--samples", "3", "--out", "o"],
            "--samples 3: only a random design has samples",
        ),
        (
            &["sweep", "one.toml", "--replay", "7", "--out", "o"],
            "--replay 7: the design has 1 point (indices 0 to 0)",
        ),
        (&["replay", "a-file"], "a-file: not a folder"),
        (
            &["replay", "."],
            "no summary.json: not the folder of a finished `skipsim run`",
        ),
        (&["merge", "header.csv", "--out", "m"], "no throws"),
        (&["merge", "index.csv", "--out", "m"], "beyond any sweep"),
    ];
    for (args, says) in cases {
        let err = refused(dir, args, says);
        println!("{args:?}\n  -> {}", err.trim());
    }
    // the unpacking limits from the environment: refused, naming the variable
    let fmu = root.join("target/fmu/water.fmu");
    for bad in ["abc", "-1", "nan", "0", "1e3", "99999999999999999999"] {
        let start = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_skipsim"))
            .args(["info", fmu.to_str().unwrap()])
            .env("SKIPSIM_UNPACK_MAX_MB", bad)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "SKIPSIM_UNPACK_MAX_MB={bad} accepted"
        );
        assert!(
            err.contains(&format!(
                "SKIPSIM_UNPACK_MAX_MB = `{bad}`: expected a whole number above 0"
            )),
            "{bad}: {err}"
        );
        assert!(start.elapsed() < Duration::from_secs(30));
    }
    // nothing was written for any of them
    for out in ["o", "m"] {
        assert!(
            !dir.join(out).join("sweep.csv").exists(),
            "{out}/sweep.csv written"
        );
    }
}
