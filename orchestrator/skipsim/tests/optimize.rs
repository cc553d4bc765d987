//! `skipsim optimize` end to end on launcher throws (issue 32): the least speed at which
//! Clanet's disc skips, searched over the speed and the attack angle, checked against a grid
//! of throws this test runs itself; and a killed run that resumes to the same answer.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Clanet, Hersen & Bocquet's disc (aluminium, R 2.5 cm, e 2.75 mm, 14.6 g) on the launcher,
/// launched at an impact angle of 20 deg, spun at 65 rev/s, its centre 20 mm above the water:
/// the lines a problem and a sweep share (`extra_launch` more [launch] lines).
fn clanet_disc(extra_launch: &str) -> String {
    let mass = 2700.0 * std::f64::consts::PI * 0.025f64.powi(2) * 0.00275;
    format!(
        "scenario = \"{}\"\n[parameters]\n\"rock.mass\" = {mass}\n\"rock.radius\" = 0.025\n\
         \"rock.thickness\" = 0.00275\n[launch]\nangle_deg = 20.0\nspin = {}\nheight = 0.02\n{extra_launch}",
        root().join("scenarios/launcher.toml").display(),
        65.0 * std::f64::consts::TAU,
    )
}

/// The problem: the least launch speed of Clanet's disc with one skip, over the speed and the
/// attack angle (`extra`: more tables, as `[search]`).
fn clanet_problem(dir: &Path, extra: &str) -> PathBuf {
    let text = format!(
        "description = \"Clanet's disc: the least speed that skips\"\n{}\n[variables]\n\
         \"launch.speed\" = {{ min = 1.5, max = 4.0 }}\n\"launch.attack_deg\" = {{ min = 5.0, max = 40.0 }}\n\
         [objective]\ngoal = \"effort\"\nskips = 1\n{extra}",
        clanet_disc("")
    );
    let p = dir.join("clanet.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn skipsim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

/// `skipsim optimize problem --out out --quiet extra...`, which must succeed; its stdout and
/// optimize.json.
fn optimized(problem: &Path, out: &Path, extra: &[&str]) -> (String, serde_json::Value) {
    let mut args = vec![
        "optimize",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let o = skipsim(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        json(&out.join("optimize.json")),
    )
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_str().unwrap().parse().unwrap()
}

#[test]
fn the_least_skipping_speed_of_clanets_disc_is_found() {
    least_skipping_speed_found_by("cmaes");
}

#[test]
fn bayesian_optimisation_finds_the_least_skipping_speed_too() {
    least_skipping_speed_found_by("bayes");
}

/// The search `method` finds the least speed at which Clanet's disc skips within 2 % (a grid
/// of throws the test runs itself says so).
fn least_skipping_speed_found_by(method: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let problem = clanet_problem(
        d,
        &format!("[search]\nbudget = 240\nseed = 3\nperturbations = 0\nmethod = \"{method}\"\n"),
    );
    let out = d.join("out");
    let (said, summary) = optimized(&problem, &out, &[]);
    println!("{said}");
    let best = &summary["best"];
    assert_eq!(best["feasible"], true, "{best}");
    assert!(best["skips_min"].as_i64().unwrap() >= 1);
    let speed = num(&best["values"]["launch.speed"]);
    let attack = num(&best["values"]["launch.attack_deg"]);
    // Clanet et al.'s magic angle: the least speed is lowest near 20 deg (docs/water.md: 17.5
    // to 20 deg in this model, and flat there)
    assert!((10.0..=30.0).contains(&attack), "attack {attack} deg");
    // the least speed at that attack, from a grid of throws at 5 mm/s below the answer: the
    // optimiser's speed is within 2 % of the slowest that skips
    let levels: Vec<String> = (0..=24)
        .map(|i| format!("{}", speed * (1.0 - 0.005 * f64::from(i))))
        .collect();
    let grid = d.join("grid.toml");
    std::fs::write(
        &grid,
        format!(
            "design = \"grid\"\n{}[factors]\n\"launch.speed\" = [{}]\n",
            clanet_disc(&format!("attack_deg = {attack}\n")),
            levels.join(", ")
        ),
    )
    .unwrap();
    let g = d.join("grid");
    let o = skipsim(&[
        "sweep",
        grid.to_str().unwrap(),
        "--out",
        g.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut r = csv::Reader::from_path(g.join("sweep.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let (vs, sk) = (
        h.iter().position(|c| c == "launch.speed").unwrap(),
        h.iter().position(|c| c == "skips").unwrap(),
    );
    let least = r
        .records()
        .map(|x| x.unwrap())
        .filter(|x| x[sk].parse::<i32>().unwrap() >= 1)
        .map(|x| x[vs].parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    println!(
        "{method}: {speed:.4} m/s at {attack:.2} deg; the grid's least that skips {least:.4} m/s"
    );
    assert!(least <= speed + 1e-12);
    assert!(
        speed - least <= 0.02 * speed,
        "{speed} m/s is more than 2 % above the least speed {least} m/s"
    );
    // the files a user looks at
    for f in [
        "evaluations.csv",
        "candidates.csv",
        "best.toml",
        "convergence.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(!out.join("optimize.journal.csv").exists());
    // best.toml throws the best throw: a whole throw here (launch.* values), the same one
    the_best_toml_throws_the_best(&out, best);
}

/// `skipsim run OUT/best.toml` is the search's best throw itself: the same skips and, to the
/// last bit, the same distance as its own (unperturbed) throw in evaluations.csv.
fn the_best_toml_throws_the_best(out: &Path, best: &serde_json::Value) {
    let run = out.join("best-run");
    let o = skipsim(&[
        "run",
        out.join("best.toml").to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = json(&run.join("summary.json"));
    // the best candidate (its method's, of the best score) and its own throw
    let table = |name: &str| {
        let mut r = csv::Reader::from_path(out.join(name)).unwrap();
        let h = r.headers().unwrap().clone();
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        (h, rows)
    };
    let (ch, candidates) = table("candidates.csv");
    let cat = |name: &str| ch.iter().position(|c| c == name).unwrap();
    let method = best["method"].as_str().unwrap();
    let score = best["score"].as_f64().unwrap();
    let c = candidates
        .iter()
        .find(|x| &x[cat("method")] == method && x[cat("score")].parse::<f64>().unwrap() == score)
        .expect("the best candidate in candidates.csv");
    let (h, evaluations) = table("evaluations.csv");
    let at = |name: &str| h.iter().position(|c| c == name).unwrap();
    let own = evaluations
        .iter()
        .find(|x| {
            x[at("method")] == c[cat("method")]
                && x[at("combo")] == c[cat("combo")]
                && x[at("candidate")] == c[cat("candidate")]
                && &x[at("perturbation")] == "0"
        })
        .expect("the best candidate's own throw");
    println!(
        "best.toml: {} skips, {} m; the search's throw: {} skips, {} m",
        s["skips"],
        s["distance_m"],
        &own[at("skips")],
        &own[at("distance_m")]
    );
    assert_eq!(s["skips"].as_i64().unwrap().to_string(), own[at("skips")]);
    assert_eq!(
        s["distance_m"].as_f64().unwrap(),
        own[at("distance_m")].parse::<f64>().unwrap()
    );
}

/// The default problem's throws branch from the load-up; its best.toml holds the whole
/// mission at the load-up and sets the best request there (`[[on]]`), which is the search's
/// throw to the last bit (planned at the start instead, the same values are another swing:
/// docs/optimize.md).
#[test]
fn a_branched_searchs_best_toml_throws_its_best() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let text = std::fs::read_to_string(root().join("optimize/default.toml"))
        .unwrap()
        .replace(
            "scenario = \"../scenarios/default.toml\"",
            &format!(
                "scenario = \"{}\"",
                root().join("scenarios/default.toml").display()
            ),
        )
        .replace("perturbations = 2", "perturbations = 0")
        .replace("budget = 200", "budget = 6");
    assert!(text.contains("budget = 6") && text.contains("perturbations = 0"));
    let problem = d.join("default.toml");
    std::fs::write(&problem, text).unwrap();
    let out = d.join("out");
    let (_, summary) = optimized(&problem, &out, &[]);
    assert!(summary["branch_time_s"].as_f64().unwrap() > 10.0);
    let best = &summary["best"];
    assert_eq!(best["feasible"], true, "{best}");
    let toml = std::fs::read_to_string(out.join("best.toml")).unwrap();
    assert!(toml.contains("[[on]]") && toml.contains("\"planner.hold_at_load_up\" = true"));
    the_best_toml_throws_the_best(&out, best);
}

/// A run killed midway and run again replays its journal and ends with the same candidates,
/// value for value, as a run never stopped.
#[test]
fn a_killed_optimisation_resumes_to_the_same_answer() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let problem = clanet_problem(d, "[search]\nbudget = 90\nseed = 5\n");
    let p = problem.to_str().unwrap();
    let whole = d.join("whole");
    optimized(&problem, &whole, &["--jobs", "2"]);
    let cut = d.join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args([
            "optimize",
            p,
            "--out",
            cut.to_str().unwrap(),
            "--quiet",
            "--jobs",
            "2",
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let journal = cut.join("optimize.journal.csv");
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count());
        if n > 30 {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before it could be killed"
        );
        assert!(start.elapsed() < Duration::from_secs(120), "no journal");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let (said, resumed) = optimized(&problem, &cut, &["--jobs", "2"]);
    assert!(said.contains("the rest from the journal"), "{said}");
    assert!(
        resumed["throws_from_journal"].as_u64().unwrap() >= 30,
        "{resumed}"
    );
    assert_eq!(
        std::fs::read_to_string(whole.join("candidates.csv")).unwrap(),
        std::fs::read_to_string(cut.join("candidates.csv")).unwrap()
    );
    assert_eq!(json(&whole.join("optimize.json"))["best"], resumed["best"]);
}

/// However small the budget, no more throws are spent than it allows (a CMA-ES generation
/// that would not fit is made smaller, or not thrown).
#[test]
fn the_budget_is_never_exceeded() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let problem = clanet_problem(d, "[search]\nperturbations = 1\n");
    for budget in ["2", "3", "7", "20"] {
        let out = d.join(format!("b{budget}"));
        let o = skipsim(&[
            "optimize",
            problem.to_str().unwrap(),
            "--budget",
            budget,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = json(&out.join("optimize.json"));
        let b: u64 = budget.parse().unwrap();
        assert!(
            s["throws_spent"].as_u64().unwrap() <= b,
            "budget {budget}: {s}"
        );
        assert!(
            s["throws_run"].as_u64().unwrap() <= b,
            "budget {budget}: {s}"
        );
        assert!(
            s["throws_spent"].as_u64().unwrap() >= 2,
            "budget {budget}: {s}"
        );
    }
    // a budget below one candidate's throws is refused
    let o = skipsim(&[
        "optimize",
        problem.to_str().unwrap(),
        "--budget",
        "1",
        "--out",
        d.join("b1").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--budget 1: expected at least 2 throws"));
}

/// Screening is exact: a candidate thrown once, without its perturbations, is one whose own
/// throw was refused or failed, or skipped less than a fully thrown candidate before it; the
/// best is always fully thrown; and the throws the tables list are the ones spent.
#[test]
fn screened_candidates_are_the_ones_that_could_not_win() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let text = format!(
        "{}\n[variables]\n\"launch.speed\" = {{ min = 1.5, max = 6.0 }}\n\
         \"launch.attack_deg\" = {{ min = 0.0, max = 45.0 }}\n[objective]\ngoal = \"skips\"\n\
         [search]\nbudget = 60\nseed = 2\nperturbations = 2\n",
        clanet_disc("")
    );
    let problem = d.join("skips.toml");
    std::fs::write(&problem, text).unwrap();
    let out = d.join("out");
    let (_, s) = optimized(&problem, &out, &["--compare-random"]);
    let mut c = csv::Reader::from_path(out.join("candidates.csv")).unwrap();
    let h = c.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (method, cand, feasible, screened, smin, smax) = (
        col("method"),
        col("candidate"),
        col("feasible"),
        col("screened"),
        col("skips_min"),
        col("skips_max"),
    );
    let rows: Vec<csv::StringRecord> = c.records().map(|r| r.unwrap()).collect();
    let mut e = csv::Reader::from_path(out.join("evaluations.csv")).unwrap();
    let eh = e.headers().unwrap().clone();
    let (em, ec) = (
        eh.iter().position(|x| x == "method").unwrap(),
        eh.iter().position(|x| x == "candidate").unwrap(),
    );
    let throws: Vec<(String, String)> = e
        .records()
        .map(|r| r.unwrap())
        .map(|r| (r[em].to_string(), r[ec].to_string()))
        .collect();
    let mut n_screened = 0;
    for m in ["bayes", "cmaes", "random"] {
        // the best fully thrown candidate's fewest skips so far, in the order they were thrown
        // (a batch is screened against the bar before it, so a screened candidate skips less
        // than the best of all fully thrown candidates listed before it, or is infeasible)
        let mut best_before = i64::MIN;
        for r in rows.iter().filter(|r| &r[method] == m) {
            let n = throws.iter().filter(|t| t.0 == m && t.1 == r[cand]).count();
            if &r[screened] == "true" {
                n_screened += 1;
                assert_eq!(n, 1, "{r:?}");
                let skips: i64 = r[smax].parse().unwrap();
                assert!(&r[feasible] == "false" || skips < best_before, "{r:?}");
            } else {
                assert_eq!(n, 3, "{r:?}");
                if &r[feasible] == "true" {
                    best_before = best_before.max(r[smin].parse().unwrap());
                }
            }
        }
    }
    assert!(n_screened > 0, "nothing screened: {s}");
    assert_eq!(s["best"]["screened"], false, "{}", s["best"]);
    assert_eq!(s["candidates_screened"].as_u64().unwrap(), n_screened);
    assert_eq!(
        s["throws_spent"].as_u64().unwrap() as usize,
        throws.len(),
        "{s}"
    );
    assert!(
        throws.len() <= 120,
        "two searches of 60 throws: {}",
        throws.len()
    );
}

#[test]
fn a_cma_es_step_outside_zero_to_one_is_refused_before_any_throw() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for bad in ["0.0", "-0.1", "nan", "inf", "1.5", "1e300"] {
        let problem = clanet_problem(
            d,
            &format!("[search]\nbudget = 10\nmethod = \"cmaes\"\nstep = {bad}\n"),
        );
        let out = d.join("out");
        let o = skipsim(&[
            "optimize",
            problem.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "step = {bad} was accepted");
        assert!(
            err.contains("search.step = ") && err.contains("in (0, 1]"),
            "step = {bad}: {err}"
        );
        assert!(
            !out.join("evaluations.csv").exists(),
            "step = {bad}: thrown anyway"
        );
    }
    // a string is refused by the file's parser, naming the field
    let problem = clanet_problem(d, "[search]\nstep = \"small\"\n");
    let o = skipsim(&["optimize", problem.to_str().unwrap(), "--quiet"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("step"));
    // CMA-ES's settings with another search would do nothing: refused, naming them and the
    // search, whether the method comes from the file or the command line
    let problem = clanet_problem(d, "[search]\nbudget = 10\nstep = 0.1\npopulation = 6\n");
    for method in [None, Some("random"), Some("bayes")] {
        let mut args = vec!["optimize", problem.to_str().unwrap(), "--quiet"];
        if let Some(m) = method {
            args.extend(["--method", m]);
        }
        let o = skipsim(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{method:?}: accepted");
        assert!(
            err.contains("search.step and search.population set")
                && err.contains(&format!("`{}`", method.unwrap_or("bayes"))),
            "{method:?}: {err}"
        );
    }
}
