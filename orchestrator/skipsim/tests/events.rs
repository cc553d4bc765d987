//! Event location in the master (`[step] events`; needs `scripts/build-fmus.sh`): the zero
//! crossings of an undamped oscillator, stepped exactly by the `mass` test FMU, are landed on
//! within the stated tolerance after their closed-form times; a Boolean indicator (the water's
//! `contact`) is located by bisection at the same times as the Real one it follows
//! (`depth`); systems that cannot roll back or vary their step, and adaptive stepping, are
//! refused with the reason.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use skipsim::run;

fn target() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A scenario of the `mass` FMU alone at `fmu`: m = 1 kg, k = 4 pi^2 N/m (a 1 s period),
/// x0 = 1 m, at rest, undamped; x(t) = cos(2 pi t) crosses 0 at 0.25 + 0.5 n s.
fn oscillator(dir: &Path, fmu: &Path, step: &str) -> PathBuf {
    let path = dir.join("oscillator.toml");
    let k = 4.0 * std::f64::consts::PI * std::f64::consts::PI;
    std::fs::write(
        &path,
        format!(
            r#"system = "{}"
stop_time = 2.0
outputs = ["mass.x"]
[step]
{step}
[parameters]
"mass.m" = 1.0
"mass.k" = {k}
"mass.d" = 0.0
"mass.x0" = 1.0
"mass.v0" = 0.0
"#,
            fmu.display()
        ),
    )
    .unwrap();
    path
}

fn execute(file: &Path) -> Result<run::Outcome, skipsim::Error> {
    let job = run::job(file, &[])?;
    let (_, o) = run::execute(&job, None, None, &[], |_| {})?;
    if let cosim::master::End::Failed(f) = &o.record.end {
        return Err(skipsim::Error::run(f));
    }
    Ok(o)
}

#[test]
fn zero_crossings_are_landed_on_within_the_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = target().join("test-fmu/mass.fmu");
    let tol = 1e-7;
    let file = oscillator(
        dir.path(),
        &fmu,
        // crossings between the steps' ends
        &format!("size = 0.07\nevents = [\"mass.x\"]\nevent_tolerance = {tol}"),
    );
    let o = execute(&file).unwrap();
    let times = &o.record.times;
    assert_eq!(o.record.events, 4, "four crossings in 2 s");
    assert_eq!(o.record.events_unlocated, 0);
    for n in 0..4 {
        let exact = 0.25 + 0.5 * n as f64;
        let landed = times.iter().copied().find(|&t| t >= exact - 1e-12).unwrap();
        println!(
            "crossing {n}: exact {exact} s, landed {landed:.9} s (+{:.2e} s), after {} trial steps in all",
            landed - exact,
            o.record.event_trials
        );
        assert!(
            landed - exact <= tol && landed >= exact,
            "crossing {n} at {exact} s landed at {landed} s"
        );
    }
    // between the events the fixed step goes on: 29 steps of 0.07 s in 2 s, each event
    // splitting one
    assert!((29..=33).contains(&o.record.steps), "{times:?}");
    // a secant on a cosine brackets fast: a handful of trials per event, not a bisection's 20
    assert!(o.record.event_trials <= 4 * 10, "{}", o.record.event_trials);
    // without events no step lands there
    let plain = oscillator(dir.path(), &fmu, "size = 0.1");
    let o = execute(&plain).unwrap();
    assert!(
        o.record
            .times
            .iter()
            .all(|t| ((t - 0.25) / 0.5).fract().abs() > 1e-3 || *t == 0.0)
    );
}

#[test]
fn a_boolean_indicator_is_located_where_the_real_one_it_follows_is() {
    // the launcher: `water.contact` is `depth > 0`
    let mut entries = Vec::new();
    for events in ["[\"water.depth\"]", "[\"water.contact\"]"] {
        let text = std::fs::read_to_string(root().join("scenarios/launcher.toml"))
            .unwrap()
            .replace("../target/", &format!("{}/", target().display()))
            .replace("events = [\"water.depth\"]", &format!("events = {events}"));
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("launcher.toml");
        std::fs::write(&file, text).unwrap();
        let job = run::job(&file, &[]).unwrap();
        let (_, o) = run::execute(&job, None, None, &["water.contact".into()], |_| {}).unwrap();
        let c: Vec<f64> = o.record.rows().map(|r| r[0]).collect();
        let t: Vec<f64> = (1..c.len())
            .filter(|&i| c[i] > 0.5 && c[i - 1] < 0.5)
            .map(|i| o.record.times[i])
            .collect();
        println!(
            "{events}: entries at {t:?}, {} events located",
            o.record.events
        );
        assert!(o.record.events >= 2 * t.len() - 1);
        entries.push(t);
    }
    assert_eq!(entries[0].len(), entries[1].len());
    for (a, b) in entries[0].iter().zip(&entries[1]) {
        assert!((a - b).abs() <= 2e-6, "{a} vs {b}");
    }
}

/// A scenario's `[[on]]` table acts after the first accepted step where its condition holds
/// and the run goes on from there as one run. The launcher's stone at its first water
/// contact: the water is lowered by a metre there (`water.surface_z`, tunable), so the stone
/// flies on freely: no water force after the next step, its vertical speed falling at g
/// exactly (the rigid body's velocity integration is exact under a constant force), and the
/// run ends `stop_after` later. Up to the contact the run is the plain run's, row for row.
#[test]
fn an_on_table_sets_its_values_at_its_condition_and_the_run_goes_on() {
    let launcher = std::fs::read_to_string(root().join("scenarios/launcher.toml"))
        .unwrap()
        .replace("../target/", &format!("{}/", target().display()));
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.toml");
    std::fs::write(&plain, &launcher).unwrap();
    let on = dir.path().join("on.toml");
    std::fs::write(
        &on,
        format!(
            "{launcher}\n[[on]]\nwhen = \"water.contact\"\nset = {{ \"water.surface_z\" = -1.0 }}\n\
             stop_after = 0.05\n"
        ),
    )
    .unwrap();
    let a = execute(&plain).unwrap();
    let b = execute(&on).unwrap();
    let col = |o: &run::Outcome, name: &str| -> Vec<f64> {
        let i = o.record.names.iter().position(|n| n == name).unwrap();
        o.record.rows().map(|r| r[i]).collect()
    };
    let contact = col(&a, "water.contact");
    let k = contact.iter().position(|&c| c > 0.5).expect("a contact");
    let t_c = a.record.times[k];
    println!(
        "contact at {t_c} s; the run with [[on]] ends at {} s",
        b.record.end_time
    );
    // the same run up to the contact, bit for bit
    assert_eq!(a.record.times[..=k], b.record.times[..=k]);
    let w = a.record.names.len();
    assert_eq!(
        a.record.values[..(k + 1) * w],
        b.record.values[..(k + 1) * w]
    );
    // one record: every time once, in order, ending stop_after later
    assert!(b.record.times.windows(2).all(|p| p[0] < p[1]));
    assert!((b.record.end_time - (t_c + 0.05)).abs() < 1e-12);
    assert_eq!(b.summary.end_s, b.record.end_time);
    assert!(matches!(b.record.end, cosim::master::End::StopTime));
    // free flight after the next step
    let (t, vz, fz, wet) = (
        &b.record.times,
        col(&b, "arm.rock.v[3]"),
        col(&b, "water.rock.f[3]"),
        col(&b, "water.contact"),
    );
    assert!(t.len() > k + 10);
    for i in k + 2..t.len() {
        assert_eq!(fz[i], 0.0, "water force at {} s", t[i]);
        assert_eq!(wet[i], 0.0);
        let expected = vz[k + 1] - 9.81 * (t[i] - t[k + 1]);
        assert!(
            (vz[i] - expected).abs() < 1e-9,
            "v_z {} against {expected} m/s at {} s",
            vz[i],
            t[i]
        );
    }
}

/// `fmu` with its model description's capability `attr` set to false.
fn without(fmu: &Path, attr: &str, out: &Path) {
    let mut zin = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let mut zout = zip::ZipWriter::new(std::fs::File::create(out).unwrap());
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        let name = f.name().unwrap().to_string();
        if name == "modelDescription.xml" {
            let text = String::from_utf8(bytes).unwrap();
            let patched = text.replace(&format!("{attr}=\"true\""), &format!("{attr}=\"false\""));
            assert_ne!(patched, text, "{attr} not found");
            bytes = patched.into_bytes();
        }
        zout.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        zout.write_all(&bytes).unwrap();
    }
    zout.finish().unwrap();
}

#[test]
fn systems_that_cannot_locate_events_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = target().join("test-fmu/mass.fmu");
    for (attr, says) in [
        ("canGetAndSetFMUstate", "cannot roll back"),
        (
            "canHandleVariableCommunicationStepSize",
            "variable communication step",
        ),
    ] {
        let patched = dir.path().join(format!("no-{attr}.fmu"));
        without(&fmu, attr, &patched);
        let file = oscillator(dir.path(), &patched, "size = 0.1\nevents = [\"mass.x\"]");
        let e = execute(&file).err().expect("refused");
        println!("{attr}: {e}");
        assert!(
            e.message.contains(says) && e.message.contains("`mass`"),
            "{e}"
        );
    }
    let file = oscillator(
        dir.path(),
        &fmu,
        "mode = \"adaptive\"\nsize = 0.1\nevents = [\"mass.x\"]",
    );
    let e = execute(&file).err().expect("refused");
    assert!(e.message.contains("fixed step"), "{e}");
    for (step, says) in [
        ("size = 0.1\nevents = [\"mass.nope\"]", "nope"),
        (
            "size = 0.1\nevents = [\"mass.x\"]\nevent_tolerance = 0",
            "event_tolerance",
        ),
        (
            "size = 0.1\nevents = [\"mass.x\"]\nactive_step = -1",
            "active_step",
        ),
        (
            "size = 0.1\nevents = [\"mass.x\"]\nactive_rtol = 0",
            "active_rtol",
        ),
    ] {
        let file = oscillator(dir.path(), &fmu, step);
        let e = execute(&file).err().expect("refused");
        assert!(e.message.contains(says), "{step}: {e}");
    }
}
