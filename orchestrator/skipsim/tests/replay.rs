//! The replay's recording and data (needs the packaged FMUs: `scripts/build-fmus.sh`): the
//! sampled track keeps every step around each water contact and a row at least every frame
//! elsewhere, with the values the full record has at those times; and the link poses the page
//! draws (the models tree's forward kinematics of the recorded joint angles) put the grasp
//! frame where the arm FMU reports it.

use std::path::{Path, PathBuf};

use cosim::record::Columns;
use models::N_JOINTS;
use skipsim::run;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn column(o: &run::Outcome, name: &str) -> Vec<f64> {
    let i = o
        .record
        .names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    o.record.rows().map(|r| r[i]).collect()
}

fn sampled_column(o: &run::Outcome, name: &str) -> Vec<f64> {
    let s = o.record.sampled.as_ref().expect("sampled");
    let i = s.column(name).expect(name);
    (0..s.times.len()).map(|k| s.row(k)[i]).collect()
}

#[test]
fn the_track_keeps_every_step_around_each_contact_and_a_frame_elsewhere() {
    let mut job = run::job(&root().join("scenarios/launcher.toml"), &[]).unwrap();
    job.replay = true;
    let outputs = ["water.contact", "arm.rock.p[1]", "arm.rock.p[3]"].map(String::from);
    let (_, o) = run::execute(&job, None, None, &outputs, |_| {}).unwrap();
    let times = &o.record.times;
    let contact = column(&o, "water.contact");
    let s = o.record.sampled.as_ref().expect("a sampled track");
    let kept = |t: f64| s.times.binary_search_by(|x| x.total_cmp(&t)).is_ok();
    let mut entries = 0;
    for i in 0..times.len() {
        let wet = contact[i] > 0.5;
        let was = i > 0 && contact[i - 1] > 0.5;
        if wet {
            assert!(kept(times[i]), "contact step at {} s not kept", times[i]);
        }
        if wet && !was && i > 0 {
            entries += 1;
            assert!(
                kept(times[i - 1]),
                "the step before the contact at {} s",
                times[i]
            );
        }
        if !wet && was {
            assert!(
                kept(times[i]),
                "the step ending the contact at {} s",
                times[i]
            );
        }
    }
    assert!(entries >= 2, "the launcher throw skips: {entries} contacts");
    assert_eq!(s.times.first(), times.first());
    assert_eq!(s.times.last(), times.last());
    let h = o.record.largest_step; // the launcher's step in the air
    let widest = s.times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(
        widest <= 1.0 / skipsim::replay::FRAME_RATE + h + 1e-12,
        "{widest}"
    );
    // the same values as the full record at the same times
    let (p1, p3) = (column(&o, "arm.rock.p[1]"), column(&o, "arm.rock.p[3]"));
    let (s1, s3) = (
        sampled_column(&o, "arm.rock.p[1]"),
        sampled_column(&o, "arm.rock.p[3]"),
    );
    for (k, t) in s.times.iter().enumerate() {
        let i = times.binary_search_by(|x| x.total_cmp(t)).unwrap();
        assert_eq!((s1[k], s3[k]), (p1[i], p3[i]), "at {t} s");
    }
    println!(
        "launcher: {} steps, {} rows in the track ({entries} contacts), widest gap {widest:.5} s",
        times.len(),
        s.times.len()
    );
    // beyond the contact steps and the two around each, at most one row per frame
    let wet_steps = contact.iter().filter(|c| **c > 0.5).count();
    let frames =
        ((times[times.len() - 1] - times[0]) * skipsim::replay::FRAME_RATE).ceil() as usize + 1;
    assert!(
        s.times.len() <= wet_steps + 2 * entries + frames + 1,
        "{} rows for {wet_steps} contact steps and {frames} frames",
        s.times.len()
    );
}

#[test]
fn the_poses_the_page_draws_put_the_grasp_frame_where_the_arm_reports_it() {
    let job = run::job(&root().join("scenarios/default.toml"), &[]).unwrap();
    let mut outputs: Vec<String> = (1..=7).map(|i| format!("arm.q[{i}]")).collect();
    outputs.extend((1..=3).map(|i| format!("arm.ee.p[{i}]")));
    let (_, o) = run::execute(&job, Some(3.0), None, &outputs, |_| {}).unwrap();
    let scene = models::Scene::load(models::data_dir()).unwrap();
    let arm = models::Arm::load(&scene, None).unwrap();
    let q: Vec<Vec<f64>> = (1..=7)
        .map(|i| column(&o, &format!("arm.q[{i}]")))
        .collect();
    let ee: Vec<Vec<f64>> = (1..=3)
        .map(|i| column(&o, &format!("arm.ee.p[{i}]")))
        .collect();
    let mut worst = 0.0f64;
    for i in (0..o.record.times.len()).step_by(50) {
        let qi: [f64; N_JOINTS] = std::array::from_fn(|k| q[k][i]);
        let poses = arm.link_poses(&qi, [0.0, 0.0]);
        let g = (poses[arm.grasp_link] * arm.grasp_offset)
            .translation
            .vector;
        for k in 0..3 {
            worst = worst.max((g[k] - ee[k][i]).abs());
        }
    }
    println!("grasp frame from the link poses vs the arm FMU's ee.p: {worst:.2e} m");
    assert!(worst < 1e-9, "{worst}");
}
