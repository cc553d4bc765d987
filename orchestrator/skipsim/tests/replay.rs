//! The replay's recording and data (needs the packaged FMUs: `scripts/build-fmus.sh`): the
//! sampled track keeps every step around each water contact and a row at least every frame
//! elsewhere, with the values the full record has at those times; and the link poses a
//! written page holds, decoded from its HTML, put the grasp frame where the arm FMU reports
//! it.

use std::path::{Path, PathBuf};

use cosim::record::Columns;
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

/// The data a written replay.html holds (the JSON of its `replay-data` script element).
fn page_data(html: &str) -> serde_json::Value {
    let start = html
        .find(r#"<script type="application/json" id="replay-data">"#)
        .expect("the page's data element");
    let body = &html[start..];
    let body = &body[body.find('>').unwrap() + 1..];
    let end = body.find("</script>").expect("its end");
    serde_json::from_str(&body[..end].replace("<\\/", "</")).expect("JSON")
}

/// What the page draws, decoded from the written replay.html: every link's pose at every
/// sampled row ([x, y, z, qx, qy, qz, qw], three.js's order, rounded to 1e-5), composed with
/// the grasp frame's offset, is where the arm FMU reported its grasp frame (`arm.ee.p` of the
/// full record at the same time); the page draws the default scenario's hand (the thrower)
/// and the table at the scenario's height.
#[test]
fn the_poses_the_page_draws_put_the_grasp_frame_where_the_arm_reports_it() {
    let mut job = run::job(&root().join("scenarios/default.toml"), &[]).unwrap();
    job.replay = true;
    let mut outputs: Vec<String> = (1..=7).map(|i| format!("arm.q[{i}]")).collect();
    outputs.extend((1..=3).map(|i| format!("arm.ee.p[{i}]")));
    let (_, o) = run::execute(&job, Some(3.0), None, &outputs, |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let page = run::write_to(dir.path(), &o)
        .unwrap()
        .expect("a replay page");
    let data = page_data(&std::fs::read_to_string(page).unwrap());
    let scene = o.summary.scene.as_ref().expect("the scene");
    let mut models_scene = models::Scene::load(models::data_dir()).unwrap();
    models_scene.gripper.hand = models::Hand::from_name(scene.hand.as_deref().unwrap());
    let arm = models::Arm::load(&models_scene, None).unwrap();
    let links: Vec<&str> = data["arm"]["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert!(links.contains(&"thrower_body"), "{links:?}");
    let grasp_link = &arm.robot.links[arm.grasp_link].name;
    let g = links
        .iter()
        .position(|n| n == grasp_link)
        .expect("the grasp link");
    let table_height = scene.table_height_m.unwrap();
    assert_eq!(data["table"]["size"][2].as_f64(), Some(table_height));
    let poses: Vec<f64> = data["arm"]["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let times: Vec<f64> = data["t"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    let stride = 7 * links.len();
    assert_eq!(poses.len(), stride * times.len());
    let ee: Vec<Vec<f64>> = (1..=3)
        .map(|i| column(&o, &format!("arm.ee.p[{i}]")))
        .collect();
    let mut worst = 0.0f64;
    for (i, t) in times.iter().enumerate() {
        let p = &poses[i * stride + 7 * g..i * stride + 7 * g + 7];
        let pose = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(p[0], p[1], p[2]),
            // three.js's (x, y, z, w) back to nalgebra's (w, i, j, k)
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                p[6], p[3], p[4], p[5],
            )),
        );
        let grasp = (pose * arm.grasp_offset).translation.vector;
        // the full record's row at the page's (rounded to 1 us) time
        let r = o
            .record
            .times
            .iter()
            .position(|x| (x - t).abs() < 1e-6)
            .expect("a recorded row at the page's time");
        for k in 0..3 {
            worst = worst.max((grasp[k] - ee[k][r]).abs());
        }
    }
    println!(
        "grasp frame from the page's poses ({} rows) vs the arm FMU's ee.p: {worst:.2e} m",
        times.len()
    );
    // the page rounds positions and quaternions to 1e-5: a few 1e-5 m at the grasp point
    assert!(worst < 5e-5, "{worst}");
}
