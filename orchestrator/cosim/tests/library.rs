//! The co-simulation library on its own, as a user of FMI who is not skipping stones would
//! use it (needs the packaged test FMUs: `scripts/build-fmus.sh`): a system built in code from
//! two Dahlquist FMUs, the first feeding the second's input, checked, initialised, stepped and
//! recorded against the closed form of the cascade, with no skipsim code.

use std::path::{Path, PathBuf};

use cosim::master::{self, End, Settings, Stepping};
use cosim::record;
use cosim::ssp::{ComponentSpec, ConnectionSpec, SystemSpec, Value};
use cosim::system::System;

fn dahlquist() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"));
    let p = target.join("test-fmu/dahlquist.fmu");
    assert!(
        p.is_file(),
        "{} missing: run scripts/build-fmus.sh",
        p.display()
    );
    p
}

/// `a' = -a`, `a(0) = 1`, its rate `a'` (`dxdt`, 1/s) feeding `b' = -2 b + a'`, `b(0) = 0`:
/// `b(t) = e^-2t - e^-t`. (`a.x -> b.u` is refused: units `1` and `1/s`.)
fn cascade() -> SystemSpec {
    let component = |name: &str, k: f64, x0: f64| ComponentSpec {
        name: name.into(),
        source: dahlquist(),
        parameters: vec![("k".into(), Value::Real(k)), ("x0".into(), Value::Real(x0))],
    };
    SystemSpec {
        name: "cascade".into(),
        components: vec![component("a", 1.0, 1.0), component("b", 2.0, 0.0)],
        connections: vec![ConnectionSpec {
            from: ("a".into(), "dxdt".into()),
            to: ("b".into(), "u".into()),
        }],
        start_time: None,
        stop_time: None,
    }
}

/// The largest error of `b` against the closed form over 2 s at a fixed step `h`.
fn error(spec: &SystemSpec, h: f64) -> f64 {
    let sys = System::load(spec).unwrap();
    let mut settings = Settings::new(0.0, 2.0, Stepping::Fixed { step: h });
    settings.record = vec![sys.variable_path("b.x").unwrap()];
    sys.enter_initialization(spec, &[], 0.0, Some(2.0)).unwrap();
    sys.exit_initialization(&sys.derived_order()).unwrap();
    let rec = master::run(&sys, &settings, |_| {});
    assert_eq!(rec.end, End::StopTime);
    assert!((rec.end_time - 2.0).abs() < 1e-12);
    rec.times
        .iter()
        .zip(rec.rows())
        .map(|(t, r)| (r[0] - ((-2.0 * t).exp() - (-t).exp())).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_system_built_in_code_converges_to_the_cascades_closed_form() {
    let spec = cascade();
    let errors: Vec<f64> = [0.02, 0.01, 0.005]
        .iter()
        .map(|&h| error(&spec, h))
        .collect();
    println!("cascade errors at 20, 10, 5 ms: {errors:.3?}");
    // a held input: first order in the step (the error halves with the step)
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((1.8..2.2).contains(&ratio), "ratio {ratio}");
    }
    // and small: below 0.3 h times the largest of |b'| ~ 1
    assert!(errors[2] < 0.3 * 0.005, "{}", errors[2]);
}

#[test]
fn a_bad_connection_is_refused_and_the_csv_reads_back() {
    let mut spec = cascade();
    spec.connections[0].to.1 = "nope".into();
    let e = System::load(&spec).err().unwrap().to_string();
    assert!(e.contains("nope") && e.contains("`b`"), "{e}");
    spec.connections[0] = ConnectionSpec {
        from: ("a".into(), "x".into()),
        to: ("b".into(), "u".into()),
    };
    let e = System::load(&spec).err().unwrap().to_string();
    assert!(e.contains("incompatible units `1` and `1/s`"), "{e}");
    // one FMU as a system of one component, recorded and written as results.csv
    let spec = SystemSpec::of_fmu(&dahlquist()).unwrap();
    let sys = System::load(&spec).unwrap();
    let mut settings = Settings::new(0.0, 1.0, Stepping::Fixed { step: 0.1 });
    settings.record = vec![sys.variable_path("dahlquist.x").unwrap()];
    let k = [("dahlquist.k".to_string(), Value::Real(0.5))];
    sys.enter_initialization(&spec, &k, 0.0, Some(1.0)).unwrap();
    sys.exit_initialization(&[0]).unwrap();
    let rec = master::run(&sys, &settings, |_| {});
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    record::write_csv(&path, &rec).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    assert_eq!(text.lines().next(), Some("time,dahlquist.x"));
    assert_eq!(rows.len(), 11);
    for (r, (t, v)) in rows.iter().zip(rec.times.iter().zip(rec.rows())) {
        assert_eq!((r[0], r[1]), (*t, v[0]));
        assert!((v[0] - (-0.5 * t).exp()).abs() < 1e-14, "x({t}) = {}", v[0]);
    }
}
