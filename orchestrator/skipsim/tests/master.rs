//! The master algorithm on test FMUs with closed-form solutions (needs the packaged FMUs:
//! `scripts/build-fmus.sh`): a single FMU against its closed form, two masses split across two
//! FMUs against the monolithic solution (first-order convergence, fixed vs adaptive), and the
//! refusals of bad systems, FMUs and scenarios.

use std::path::{Path, PathBuf};

use cosim::master::End;
use nalgebra::{Matrix4, Vector4};
use skipsim::run::{self, Outcome};

fn target() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"))
}

fn test_fmu(name: &str) -> PathBuf {
    let p = target().join("test-fmu").join(format!("{name}.fmu"));
    assert!(
        p.is_file(),
        "{} missing: run scripts/build-fmus.sh",
        p.display()
    );
    p
}

fn run_file(
    file: &Path,
    sets: &[&str],
    stop: Option<f64>,
    step: Option<f64>,
) -> Result<Outcome, skipsim::Error> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let job = run::job(file, &sets)?;
    run::execute(&job, stop, step, &[], |_| {}).map(|(_, o)| o)
}

fn column(o: &Outcome, name: &str) -> Vec<f64> {
    let i = o
        .record
        .names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("no column {name} in {:?}", o.record.names));
    o.record.rows().map(|r| r[i]).collect()
}

#[test]
fn a_single_fmu_matches_its_closed_form() {
    let o = run_file(
        &test_fmu("dahlquist"),
        &["dahlquist.k=2", "dahlquist.x0=3"],
        Some(2.0),
        Some(0.01),
    )
    .unwrap();
    assert_eq!(o.record.end, End::StopTime);
    let x = column(&o, "x");
    let mut worst = 0.0f64;
    for (t, x) in o.record.times.iter().zip(&x) {
        worst = worst.max((x - 3.0 * (-2.0 * t).exp()).abs());
    }
    println!("dahlquist through skipsim run, 200 steps: largest error {worst:.1e}");
    assert!(worst < 1e-12, "{worst}");
    assert_eq!(o.record.times.len(), 201);
    assert_eq!(*o.record.times.last().unwrap(), 2.0);
}

/// Two masses: A (m1, k1, d1) and B (m2, k2, d2) coupled by (kc, dc) inside B.
#[derive(Clone, Copy)]
struct TwoMasses {
    m1: f64,
    k1: f64,
    d1: f64,
    m2: f64,
    k2: f64,
    d2: f64,
    kc: f64,
    dc: f64,
    x1: f64,
    x2: f64,
}

impl TwoMasses {
    fn ssd(&self, dir: &Path) -> PathBuf {
        let mass = test_fmu("mass");
        let p = |c: &str, name: &str, v: f64| {
            let _ = c;
            format!(r#"<ssv:Parameter name="{name}"><ssv:Real value="{v:e}"/></ssv:Parameter>"#)
        };
        let a = [
            p("a", "m", self.m1),
            p("a", "k", self.k1),
            p("a", "d", self.d1),
            p("a", "x0", self.x1),
        ]
        .join("");
        let b = [
            p("b", "m", self.m2),
            p("b", "k", self.k2),
            p("b", "d", self.d2),
            p("b", "kc", self.kc),
            p("b", "dc", self.dc),
            p("b", "x0", self.x2),
        ]
        .join("");
        let comp = |name: &str, params: &str| {
            format!(
                r#"<ssd:Component name="{name}" source="{}"><ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>{params}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>"#,
                mass.display()
            )
        };
        let text = format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="two-masses"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="two-masses">
    <ssd:Elements>{}{}</ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="x" endElement="b" endConnector="x_in"/>
      <ssd:Connection startElement="a" startConnector="v" endElement="b" endConnector="v_in"/>
      <ssd:Connection startElement="b" startConnector="f_c" endElement="a" endConnector="f_in"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"#,
            comp("a", &a),
            comp("b", &b)
        );
        let path = dir.join("SystemStructure.ssd");
        std::fs::write(&path, text).unwrap();
        path
    }

    /// The monolithic solution (x1, x2) at `t`: e^(A t) y0.
    fn exact(&self, t: f64) -> (f64, f64) {
        let s = self;
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            -(s.k1 + s.kc) / s.m1, -(s.d1 + s.dc) / s.m1, s.kc / s.m1, s.dc / s.m1,
            0.0, 0.0, 0.0, 1.0,
            s.kc / s.m2, s.dc / s.m2, -(s.k2 + s.kc) / s.m2, -(s.d2 + s.dc) / s.m2,
        );
        let y = (a * t).exp() * Vector4::new(s.x1, 0.0, s.x2, 0.0);
        (y[0], y[2])
    }

    fn error(&self, o: &Outcome) -> f64 {
        let (x1, x2) = (column(o, "a.x"), column(o, "b.x"));
        let mut worst = 0.0f64;
        for (i, t) in o.record.times.iter().enumerate() {
            let (e1, e2) = self.exact(*t);
            worst = worst.max((x1[i] - e1).abs()).max((x2[i] - e2).abs());
        }
        worst
    }
}

const OSCILLATOR: TwoMasses = TwoMasses {
    m1: 1.0,
    k1: 10.0,
    d1: 0.1,
    m2: 2.0,
    k2: 5.0,
    d2: 0.0,
    kc: 20.0,
    dc: 0.5,
    x1: 0.1,
    x2: -0.05,
};

fn scenario(dir: &Path, ssd: &Path, stop: f64, step: &str) -> PathBuf {
    let p = dir.join("scenario.toml");
    std::fs::write(
        &p,
        format!(
            "system = {:?}\nstop_time = {stop}\noutputs = [\"a.x\", \"b.x\", \"b.f_c\"]\n[step]\n{step}\n",
            ssd.display().to_string()
        ),
    )
    .unwrap();
    p
}

#[test]
fn two_coupled_fmus_converge_to_the_monolithic_solution_at_first_order() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = OSCILLATOR.ssd(dir.path());
    for coupling in ["gauss-seidel", "jacobi"] {
        let mut errors = Vec::new();
        for h in [0.02, 0.01, 0.005, 0.0025] {
            let sc = scenario(
                dir.path(),
                &ssd,
                2.0,
                &format!("size = {h}\ncoupling = \"{coupling}\""),
            );
            let o = run_file(&sc, &[], None, None).unwrap();
            assert_eq!(o.record.end, End::StopTime);
            errors.push((h, OSCILLATOR.error(&o)));
        }
        let ratios: Vec<f64> = errors.windows(2).map(|w| w[0].1 / w[1].1).collect();
        println!(
            "{coupling}: error against the monolithic solution over 2 s {errors:?}, ratios per halving {ratios:?}"
        );
        for r in ratios {
            assert!(
                (1.7..2.4).contains(&r),
                "{coupling}: ratio {r} is not first order"
            );
        }
    }
}

/// A fast, damped oscillation of A at the start (its own stiff spring), weakly coupled to a
/// slow B: the coupling signals change fast only while A's transient lives, then slowly.
const TRANSIENT: TwoMasses = TwoMasses {
    m1: 1.0,
    k1: 100.0,
    d1: 2.0,
    m2: 1.0,
    k2: 1.0,
    d2: 0.0,
    kc: 1.0,
    dc: 0.0,
    x1: 0.1,
    x2: 0.0,
};

#[test]
fn adaptive_steps_reach_the_accuracy_with_fewer_steps_than_fixed() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = TRANSIENT.ssd(dir.path());
    let target = 1e-4;
    let mut fixed = None;
    for k in 0..28 {
        let h = 0.05 / 2f64.powf(0.5 * k as f64);
        let sc = scenario(dir.path(), &ssd, 20.0, &format!("size = {h}"));
        let o = run_file(&sc, &[], None, None).unwrap();
        let e = TRANSIENT.error(&o);
        println!("fixed {h:.2e}: error {e:.2e} ({:?})", o.record.end);
        if e <= target {
            fixed = Some((h, o.record.steps, e));
            break;
        }
    }
    let (hf, nf, ef) = fixed.expect("a fixed step reaches 1e-4");
    let mut adaptive = None;
    for k in 0..28 {
        let rtol = 0.2 / 2f64.powf(0.5 * k as f64);
        let sc = scenario(
            dir.path(),
            &ssd,
            5.0,
            &format!(
                "mode = \"adaptive\"\nsize = 1e-3\nmin = 1e-6\nmax = 0.05\nrtol = {rtol}\natol = {}",
                rtol * 1e-2
            ),
        );
        let o = run_file(&sc, &[], None, None).unwrap();
        assert_eq!(o.record.end, End::StopTime);
        let e = TRANSIENT.error(&o);
        println!(
            "adaptive rtol {rtol:.1e}: error {e:.2e}, {} + {} steps",
            o.record.steps, o.record.rejected
        );
        if e <= target {
            adaptive = Some((
                rtol,
                o.record.steps,
                o.record.rejected,
                e,
                o.record.smallest_step,
                o.record.largest_step,
            ));
            break;
        }
    }
    let (rtol, na, rej, ea, hmin, hmax) = adaptive.expect("an adaptive tolerance reaches 1e-4");
    println!(
        "error <= 1e-4 over 20 s: fixed step {hf:.2e} s, {nf} steps (error {ef:.1e}); adaptive rtol {rtol:.1e}: {na} accepted + {rej} rejected steps (error {ea:.1e}, steps {hmin:.1e} to {hmax:.1e} s)"
    );
    assert!(na + rej < nf, "adaptive {} steps vs fixed {nf}", na + rej);
}

fn two_masses_with(dir: &Path, replace: &[(&str, &str)]) -> PathBuf {
    let ssd = OSCILLATOR.ssd(dir);
    let mut text = std::fs::read_to_string(&ssd).unwrap();
    for (a, b) in replace {
        assert!(text.contains(a), "{a}");
        text = text.replace(a, b);
    }
    std::fs::write(&ssd, text).unwrap();
    ssd
}

fn refusal(file: &Path, sets: &[&str]) -> String {
    match run_file(file, sets, Some(1.0), Some(0.01)) {
        Ok(o) => match o.record.end {
            End::Failed(f) => f.to_string(),
            e => panic!("accepted: {e:?}"),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_systems_are_refused_with_the_component_and_variable_named() {
    let dir = tempfile::tempdir().unwrap();
    let mass = test_fmu("mass").display().to_string();
    type Case<'a> = (&'a str, Vec<(String, String)>, &'a str);
    let cases: Vec<Case> = vec![
        (
            "unknown variable",
            vec![(
                r#"endConnector="x_in""#.into(),
                r#"endConnector="nope""#.into(),
            )],
            "component `b` (mass) has no variable `nope`",
        ),
        (
            "output to output",
            vec![(
                r#"endConnector="x_in""#.into(),
                r#"endConnector="x""#.into(),
            )],
            "`b.x` is an `output`, not an input",
        ),
        (
            "unknown component",
            vec![(
                r#"endElement="b" endConnector="x_in""#.into(),
                r#"endElement="c" endConnector="x_in""#.into(),
            )],
            "no component `c`",
        ),
        (
            "incompatible units",
            vec![(
                r#"startConnector="v" endElement="b" endConnector="v_in""#.into(),
                r#"startConnector="v" endElement="b" endConnector="f_in""#.into(),
            )],
            "incompatible units `m/s` and `N`",
        ),
        (
            "missing FMU",
            vec![(
                format!(r#"<ssd:Component name="b" source="{mass}""#),
                r#"<ssd:Component name="b" source="missing.fmu""#.into(),
            )],
            "missing.fmu",
        ),
    ];
    for (what, replace, expected) in cases {
        let sub = dir.path().join(what.replace(' ', "_"));
        std::fs::create_dir_all(&sub).unwrap();
        let r: Vec<(&str, &str)> = replace
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        let ssd = two_masses_with(&sub, &r);
        let e = refusal(&ssd, &[]);
        println!("{what}: {e}");
        assert!(e.contains(expected), "{what}: {e}");
    }
    // a type mismatch: an Integer output into a Real input
    let sub = dir.path().join("types");
    std::fs::create_dir_all(&sub).unwrap();
    let dq = test_fmu("dahlquist").display().to_string();
    let ssd = two_masses_with(
        &sub,
        &[
            (
                &format!(r#"<ssd:Component name="a" source="{mass}""#),
                &format!(r#"<ssd:Component name="a" source="{dq}""#),
            ),
            (
                r#"startElement="a" startConnector="x" endElement="b" endConnector="x_in""#,
                r#"startElement="a" startConnector="steps" endElement="b" endConnector="x_in""#,
            ),
            (
                r#"<ssd:Connection startElement="a" startConnector="v" endElement="b" endConnector="v_in"/>"#,
                "",
            ),
            (
                r#"startElement="b" startConnector="f_c" endElement="a" endConnector="f_in""#,
                r#"startElement="b" startConnector="f_c" endElement="a" endConnector="u""#,
            ),
        ],
    );
    // the dahlquist has no m, k, d, x0 = ... bindings of a mass: drop them
    let text = std::fs::read_to_string(&ssd).unwrap();
    let start = text.find("<ssd:ParameterBindings>").unwrap();
    let end = text.find("</ssd:ParameterBindings>").unwrap() + "</ssd:ParameterBindings>".len();
    std::fs::write(&ssd, format!("{}{}", &text[..start], &text[end..])).unwrap();
    let e = refusal(&ssd, &[]);
    println!("type mismatch: {e}");
    assert!(
        e.contains("type mismatch, `a.steps` is Integer and `b.x_in` is Real"),
        "{e}"
    );
}

#[test]
fn broken_fmus_and_wrong_guids_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // not a zip
    let bad = dir.path().join("bad.fmu");
    std::fs::write(&bad, b"this is not an FMU").unwrap();
    let e = refusal(&bad, &[]);
    println!("corrupt FMU: {e}");
    assert!(e.contains("bad.fmu"), "{e}");
    // a GUID in the description that the library does not have
    let src = std::fs::File::open(test_fmu("dahlquist")).unwrap();
    let mut zin = zip::ZipArchive::new(src).unwrap();
    let out = dir.path().join("guid.fmu");
    let mut zout = zip::ZipWriter::new(std::fs::File::create(&out).unwrap());
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().map(|n| n.to_string()).unwrap_or_default();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut f, &mut bytes).unwrap();
        if name == "modelDescription.xml" {
            let text = String::from_utf8(bytes).unwrap();
            let i = text.find("guid=\"{").unwrap() + 7;
            bytes = format!("{}00000000{}", &text[..i], &text[i + 8..]).into_bytes();
        }
        zout.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        std::io::Write::write_all(&mut zout, &bytes).unwrap();
    }
    zout.finish().unwrap();
    let e = refusal(&out, &[]);
    println!("wrong GUID: {e}");
    assert!(e.contains("GUID"), "{e}");
    assert!(e.contains("dahlquist"), "{e}");
    // a description that is not XML: the error names the user's file, not the temporary
    // folder it was unpacked into
    let broken = dir.path().join("broken.fmu");
    let mut zout = zip::ZipWriter::new(std::fs::File::create(&broken).unwrap());
    zout.start_file(
        "modelDescription.xml",
        zip::write::SimpleFileOptions::default(),
    )
    .unwrap();
    std::io::Write::write_all(&mut zout, b"<fmiModelDescription fmiVersion=\"2.0\"").unwrap();
    zout.finish().unwrap();
    let e = refusal(&broken, &[]);
    println!("broken XML: {e}");
    assert!(e.contains("broken.fmu/modelDescription.xml"), "{e}");
    assert!(!e.contains("skipsim-fmu-"), "{e}");
}

#[test]
fn an_fmu_failing_mid_run_keeps_the_record_and_says_who_when_and_what() {
    let dir = tempfile::tempdir().unwrap();
    let o = run_file(
        &test_fmu("dahlquist"),
        &["dahlquist.fail_at=0.5"],
        Some(1.0),
        Some(0.1),
    )
    .unwrap();
    let End::Failed(f) = &o.record.end else {
        panic!("{:?}", o.record.end);
    };
    // typed: the component and the time, as well as the sentence
    assert_eq!(f.component, "dahlquist");
    assert_eq!(f.time, 0.5);
    let f = f.to_string();
    println!("{f}");
    assert!(f.contains("t = 0.5"), "{f}");
    assert!(f.contains("`dahlquist`"), "{f}");
    assert!(f.contains("fmi2DoStep"), "{f}");
    assert!(f.contains("fail_at"), "{f}");
    // recorded up to the failure: t = 0 .. 0.5
    assert_eq!(o.record.times.len(), 6);
    run::write_to(dir.path(), &o).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "failed");
}

/// fmi2Discard in an adaptive run rolls the system back and retries with a smaller step: the
/// Dahlquist FMU discards every step longer than 10 ms from t = 0.49 s on (`failure = 5`), and
/// the run still reaches the stop time with x(t) = x0 e^(-k t) (its steps are exact for any
/// step, u = 0), every step from then on at most 10 ms, and the step kept under the one
/// discarded (a handful of discards, not one every other step). With the smallest step above 10 ms, or
/// with a fixed step, the discard fails the run naming the FMU and the step.
#[test]
fn a_discarded_step_is_rolled_back_and_retried_smaller_in_an_adaptive_run() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = test_fmu("dahlquist");
    let sc = |min: f64| {
        let p = dir.path().join("discard.toml");
        std::fs::write(
            &p,
            format!(
                "system = {:?}\nstop_time = 1.0\noutputs = [\"dahlquist.x\"]\n\
                 [parameters]\n\"dahlquist.fail_at\" = 0.49\n\"dahlquist.failure\" = 5\n\
                 \"dahlquist.k\" = 2.0\n\
                 [step]\nmode = \"adaptive\"\nsize = 0.05\nmin = {min}\nmax = 0.05\n\
                 rtol = 1.0\natol = 1.0\n",
                fmu.display().to_string()
            ),
        )
        .unwrap();
        p
    };
    let o = run_file(&sc(1e-4), &[], None, None).unwrap();
    assert_eq!(o.record.end, End::StopTime);
    let (t, x) = (&o.record.times, column(&o, "x"));
    assert!((t[t.len() - 1] - 1.0).abs() < 1e-12);
    for (t, x) in t.iter().zip(&x) {
        assert!((x - (-2.0 * t).exp()).abs() < 1e-12, "x({t}) = {x}");
    }
    let late = t.windows(2).filter(|w| w[0] >= 0.49);
    assert!(late.clone().all(|w| w[1] - w[0] <= 0.01 + 1e-12));
    let discarded = o.record.discarded;
    println!(
        "{} steps, {} rejected ({discarded} discarded), largest after 0.5 s {:.4} s",
        o.record.steps,
        o.record.rejected,
        late.map(|w| w[1] - w[0]).fold(0.0, f64::max)
    );
    // each discard caps the step at 0.9 times the discarded one: from 50 ms down to 10 ms in
    // at most ln(0.2) / ln(0.9) + 1 = 17 discards (fewer as growth rarely lands on the cap)
    assert!((1..=17).contains(&discarded), "{discarded}");
    assert!(o.record.rejected >= discarded);
    // the smallest step cannot go below 10 ms: the run fails at 0.5 s naming the FMU
    let o = run_file(&sc(0.02), &[], None, None).unwrap();
    let End::Failed(f) = &o.record.end else {
        panic!("{:?}", o.record.end);
    };
    let f = f.to_string();
    assert!(
        f.contains("`dahlquist`") && f.contains("discarded the step"),
        "{f}"
    );
    assert!(f.contains("at the smallest step"), "{f}");
    assert!(
        (o.record.end_time - 0.5).abs() < 1e-9,
        "{}",
        o.record.end_time
    );
    // a fixed step has no smaller step to retry with
    let o = run_file(
        &fmu,
        &["dahlquist.fail_at=0.49", "dahlquist.failure=5"],
        Some(1.0),
        Some(0.05),
    )
    .unwrap();
    let End::Failed(f) = &o.record.end else {
        panic!("{:?}", o.record.end);
    };
    let f = f.to_string();
    assert!(
        f.contains("discarded the step") && f.contains("t = 0.5"),
        "{f}"
    );
}

/// The Dahlquist FMU misbehaving from t = 0.5 s as `failure` says, stepped at 0.1 ms to 1 s
/// with a step timeout of 1 s: the run's end message and the number of recorded rows.
fn misbehaving(failure: i32, system: &Path) -> (String, usize, f64) {
    let sets = vec![
        "dahlquist.fail_at=0.5".to_string(),
        format!("dahlquist.failure={failure}"),
    ];
    let mut job = run::job(system, &sets).unwrap();
    job.step_timeout = Some(std::time::Duration::from_secs(1));
    let start = std::time::Instant::now();
    let (_, o) = run::execute(&job, Some(1.0), Some(0.1), &[], |_| {}).unwrap();
    let wall = start.elapsed().as_secs_f64();
    let End::Failed(f) = &o.record.end else {
        panic!("failure {failure}: {:?}", o.record.end);
    };
    let f = f.to_string();
    println!("failure {failure}: {f} ({wall:.2} s)");
    (f.clone(), o.record.times.len(), wall)
}

#[test]
fn a_hanging_a_panicking_and_a_nan_fmu_stop_the_run_naming_it_and_keep_the_record() {
    let single = test_fmu("dahlquist");
    // a hang in fmi2DoStep: given up after the step timeout, the instance abandoned
    let (f, rows, wall) = misbehaving(2, &single);
    assert!(
        f.contains("`dahlquist`") && f.contains("did not return within 1 s"),
        "{f}"
    );
    assert!(f.contains("t = 0.5"), "{f}");
    assert!(wall < 10.0, "gave up after {wall} s");
    assert_eq!(rows, 6, "recorded up to the hang: t = 0 .. 0.5");
    // a panic in the model: fmi2Fatal from the glue
    let (f, rows, _) = misbehaving(3, &single);
    assert!(f.contains("`dahlquist`") && f.contains("fmi2Fatal"), "{f}");
    assert!(f.contains("panic"), "{f}");
    assert_eq!(rows, 6);
    // a NaN output connected to another FMU: stopped at the step that produced it, the
    // output named (before the other FMU refuses the NaN input)
    let dir = tempfile::tempdir().unwrap();
    let ssd = dir.path().join("chain.ssd");
    let comp = |name: &str| {
        format!(
            r#"<ssd:Component name="{name}" source="{}"/>"#,
            single.display()
        )
    };
    std::fs::write(
        &ssd,
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="chain"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription">
  <ssd:System name="chain">
    <ssd:Elements>{}{}</ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="dahlquist" startConnector="dxdt" endElement="follower" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>"#,
            comp("dahlquist"),
            comp("follower")
        ),
    )
    .unwrap();
    let (f, rows, _) = misbehaving(4, &ssd);
    assert!(
        f.contains("`dahlquist`") && f.contains("output `dxdt` is NaN"),
        "{f}"
    );
    assert!(f.contains("t = 0.6"), "{f}");
    assert_eq!(rows, 6);
}

#[test]
fn bad_scenarios_and_overrides_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = OSCILLATOR.ssd(dir.path());
    let sc = dir.path().join("s.toml");
    std::fs::write(
        &sc,
        format!(
            "system = {:?}\nstop_time = 1.0\n[parameters]\n\"b.stiffness\" = 3.0\n",
            ssd.display().to_string()
        ),
    )
    .unwrap();
    let e = refusal(&sc, &[]);
    assert!(
        e.contains("component `b` (mass) has no variable `stiffness`"),
        "{e}"
    );
    std::fs::write(
        &sc,
        format!(
            "system = {:?}\nstop_time = 1.0\nstep_size = 2\n",
            ssd.display().to_string()
        ),
    )
    .unwrap();
    let e = refusal(&sc, &[]);
    assert!(e.contains("unknown field `step_size`"), "{e}");
    let e = refusal(&ssd, &["b.m=-1"]);
    assert!(e.contains("b.m"), "{e}");
    let e = refusal(&ssd, &["b.m"]);
    assert!(e.contains("component.variable=value"), "{e}");
    let e = refusal(&ssd, &["b.m=true"]);
    assert!(e.contains("cannot take the Boolean value"), "{e}");
}

#[test]
fn a_packed_ssp_archive_runs_like_its_ssd() {
    let dir = tempfile::tempdir().unwrap();
    // an .ssp with the FMU inside, referenced relatively
    let ssd = OSCILLATOR.ssd(dir.path());
    let text = std::fs::read_to_string(&ssd).unwrap().replace(
        &test_fmu("mass").display().to_string(),
        "resources/mass.fmu",
    );
    let ssp = dir.path().join("two.ssp");
    let mut z = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    z.start_file("SystemStructure.ssd", opts).unwrap();
    std::io::Write::write_all(&mut z, text.as_bytes()).unwrap();
    z.start_file("resources/mass.fmu", opts).unwrap();
    std::io::Write::write_all(&mut z, &std::fs::read(test_fmu("mass")).unwrap()).unwrap();
    z.finish().unwrap();
    let a = run_file(&ssp, &[], Some(1.0), Some(0.01)).unwrap();
    let b = run_file(&ssd, &[], Some(1.0), Some(0.01)).unwrap();
    assert_eq!(a.record.values, b.record.values);
}

#[test]
fn skipsim_check_and_run_take_a_system() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = OSCILLATOR.ssd(dir.path());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .arg("check")
        .arg(&ssd)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("2 components (a, b), 3 connections validated"),
        "{text}"
    );
    let res = dir.path().join("res");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args([
            "run",
            "--stop-time",
            "1",
            "--step",
            "0.01",
            "--quiet",
            "--out",
        ])
        .arg(&res)
        .arg(&ssd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(res.join("results.csv")).unwrap();
    assert_eq!(csv.lines().next().unwrap(), "time,a.x,a.v,b.f_c");
    assert_eq!(csv.lines().count(), 102);
}

/// `--timing`: each component's time inside its FMI calls, the master's share the rest of the
/// run, all of it adding up to the total; the table printed, the numbers in summary.json.
#[test]
fn timing_splits_the_wall_time_by_component() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = OSCILLATOR.ssd(dir.path());
    let res = dir.path().join("res");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args([
            "run",
            "--stop-time",
            "2",
            "--step",
            "0.001",
            "--timing",
            "--out",
        ])
        .arg(&res)
        .arg(&ssd)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for head in [
        "component",
        "init (s)",
        "steps (s)",
        "share",
        "master",
        "total",
    ] {
        assert!(text.contains(head), "{head} missing: {text}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    let t = &summary["timing"];
    let comps = t["components"].as_array().unwrap();
    assert_eq!(
        comps
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect::<Vec<_>>(),
        ["a", "b"]
    );
    let total = t["total_s"].as_f64().unwrap();
    let mut shares = t["master_share"].as_f64().unwrap();
    let mut seconds = t["master_s"].as_f64().unwrap();
    for c in comps {
        let (init, step) = (c["init_s"].as_f64().unwrap(), c["step_s"].as_f64().unwrap());
        // 2000 steps each: the time inside fmi2DoStep is measured, not zero
        assert!(step > 0.0 && init >= 0.0, "{c}");
        assert!((c["share"].as_f64().unwrap() - (init + step) / total).abs() < 1e-12);
        shares += c["share"].as_f64().unwrap();
        seconds += init + step;
    }
    assert!((shares - 1.0).abs() < 1e-9, "shares add up to {shares}");
    assert!((seconds - total).abs() < 1e-9 * total.max(1.0));
    assert!(total >= summary["wall_s"].as_f64().unwrap());
    // the master's exchange and recording: measured, inside its share
    let (exchange, record) = (
        t["exchange_s"].as_f64().unwrap(),
        t["record_s"].as_f64().unwrap(),
    );
    assert!(exchange > 0.0 && record > 0.0, "{t}");
    assert!(
        exchange + record <= t["master_s"].as_f64().unwrap() * (1.0 + 1e-9),
        "{t}"
    );
    assert!(text.contains("of which exchanging values"), "{text}");
    // without --timing nothing is timed
    let res = dir.path().join("plain");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_skipsim"))
        .args(["run", "--stop-time", "0.1", "--quiet", "--out"])
        .arg(&res)
        .arg(&ssd)
        .output()
        .unwrap();
    assert!(out.status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert!(summary["timing"].is_null(), "{}", summary["timing"]);
}
