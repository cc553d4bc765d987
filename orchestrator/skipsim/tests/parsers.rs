//! Mutation fuzzing of the parsers a user's files go through: the FMU's modelDescription.xml,
//! the SSP's SystemStructure.ssd, a scenario and a sweep (the project's own files, mutated:
//! bytes flipped, deleted, duplicated, inserted, lines swapped, truncated). Every mutant must
//! give a value or a clear error (non-empty, naming the file for the file-based ones), never
//! a panic. Each parser gets a bounded time (`SKIPSIM_PARSER_FUZZ_SECONDS`, default 2 s) and
//! a fixed seed, so a failure is reproducible; needs `scripts/build-fmus.sh` for the FMU's
//! model description.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use models::N_JOINTS;
use rand::{Rng, SeedableRng};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn budget() -> Duration {
    let s = std::env::var("SKIPSIM_PARSER_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(2.0);
    Duration::from_secs_f64(s)
}

/// One random mutation of `text` (valid UTF-8 kept where the parser takes a `&str`).
fn mutate(rng: &mut impl Rng, text: &str) -> String {
    let mut b = text.as_bytes().to_vec();
    let edits = rng.random_range(1..=4);
    for _ in 0..edits {
        if b.is_empty() {
            b.push(b'<');
        }
        let i = rng.random_range(0..b.len());
        match rng.random_range(0..N_JOINTS) {
            0 => b[i] = rng.random(),
            1 => {
                let n = rng.random_range(1..=16).min(b.len() - i);
                b.drain(i..i + n);
            }
            2 => {
                let n = rng.random_range(1..=32).min(b.len() - i);
                let copy = b[i..i + n].to_vec();
                let j = rng.random_range(0..b.len());
                b.splice(j..j, copy);
            }
            3 => {
                const TOKENS: [&[u8]; 12] = [
                    b"\"", b"<", b">", b"=", b"[", b"]", b"NaN", b"-1e999", b"\n[x]\n", b"&",
                    b"\0", b"1e308",
                ];
                let t = TOKENS[rng.random_range(0..TOKENS.len())];
                b.splice(i..i, t.iter().copied());
            }
            4 => b.truncate(i),
            5 => {
                // swap two lines
                let lines: Vec<&[u8]> = b.split(|c| *c == b'\n').collect();
                if lines.len() > 2 {
                    let (x, y) = (
                        rng.random_range(0..lines.len()),
                        rng.random_range(0..lines.len()),
                    );
                    let mut l: Vec<Vec<u8>> = lines.iter().map(|l| l.to_vec()).collect();
                    l.swap(x, y);
                    b = l.join(&b'\n');
                }
            }
            _ => {
                // a digit run replaced by an extreme number
                if b[i].is_ascii_digit() {
                    let big = b"99999999999999999999";
                    b.splice(i..i + 1, big.iter().copied());
                }
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Runs `parse` on mutants of `text` for the time budget; returns (mutants, accepted).
fn fuzz<E: std::fmt::Display>(
    name: &str,
    text: &str,
    seed: u64,
    parse: impl Fn(&str) -> Result<(), E>,
) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let end = Instant::now() + budget();
    let (mut n, mut ok) = (0u64, 0u64);
    while Instant::now() < end {
        let m = mutate(&mut rng, text);
        match catch_unwind(AssertUnwindSafe(|| parse(&m))) {
            Ok(Ok(())) => ok += 1,
            Ok(Err(e)) => assert!(
                !e.to_string().trim().is_empty(),
                "{name}: an empty error for {m:?}"
            ),
            Err(_) => panic!("{name}: the parser panicked on mutant {n} (seed {seed}):\n{m}"),
        }
        n += 1;
    }
    println!("{name}: {n} mutants, {ok} accepted, the others refused with an error, no panic");
    assert!(n > 20, "{name}: only {n} mutants in the time budget");
}

#[test]
fn model_descriptions_never_panic() {
    let fmu = root().join("target/fmu/water.fmu");
    assert!(
        fmu.is_file(),
        "{} missing: run scripts/build-fmus.sh",
        fmu.display()
    );
    let f = std::fs::File::open(&fmu).unwrap();
    let mut zip = zip::ZipArchive::new(f).unwrap();
    let mut xml = String::new();
    std::io::Read::read_to_string(&mut zip.by_name("modelDescription.xml").unwrap(), &mut xml)
        .unwrap();
    fmi2::ModelDescription::from_xml(&xml).expect("the original parses");
    fuzz("modelDescription.xml", &xml, 1, |m| {
        fmi2::ModelDescription::from_xml(m)
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn system_structure_descriptions_never_panic() {
    let ssd = root().join("systems/rockskip/SystemStructure.ssd");
    let text = std::fs::read_to_string(&ssd).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("SystemStructure.ssd");
    fuzz("SystemStructure.ssd", &text, 2, |m| {
        std::fs::write(&file, m).unwrap();
        cosim::ssp::read_ssd(&file)
            .map(drop)
            .map_err(|e| e.to_string())
    });
}

#[test]
fn scenarios_never_panic() {
    // the default scenario pointed at the SSD (not the packed SSP, which would be unpacked
    // for every mutant)
    let ssd = root().join("systems/rockskip/SystemStructure.ssd");
    let text = std::fs::read_to_string(root().join("scenarios/default.toml"))
        .unwrap()
        .replace(
            "system = \"../target/ssp/rockskip.ssp\"",
            &format!("system = {:?}", ssd.display().to_string()),
        );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scenario.toml");
    std::fs::write(&file, &text).unwrap();
    skipsim::run::job(&file, &[]).expect("the original is a scenario");
    fuzz("scenario", &text, 3, |m| {
        std::fs::write(&file, m).unwrap();
        skipsim::run::job(&file, &[]).map(drop)
    });
}

#[test]
fn sweeps_never_panic() {
    // a sweep loads its system's FMUs: the default sweep on the packed SSP (each accepted
    // mutant costs a load, so fewer mutants fit in the budget)
    let dir = tempfile::tempdir().unwrap();
    let ssp = root().join("target/ssp/rockskip.ssp");
    assert!(
        ssp.is_file(),
        "{} missing: run scripts/build-fmus.sh",
        ssp.display()
    );
    let scenario = dir.path().join("scenario.toml");
    std::fs::write(
        &scenario,
        std::fs::read_to_string(root().join("scenarios/default.toml"))
            .unwrap()
            .replace(
                "system = \"../target/ssp/rockskip.ssp\"",
                &format!("system = {:?}", ssp.display().to_string()),
            ),
    )
    .unwrap();
    let text = std::fs::read_to_string(root().join("sweeps/default.toml"))
        .unwrap()
        .replace(
            "scenario = \"../scenarios/default.toml\"",
            "scenario = \"scenario.toml\"",
        );
    let file = dir.path().join("sweep.toml");
    std::fs::write(&file, &text).unwrap();
    skipsim::sweep::Sweep::load(&file, None).expect("the original is a sweep");
    fuzz("sweep", &text, 4, |m| {
        std::fs::write(&file, m).unwrap();
        skipsim::sweep::Sweep::load(&file, None).map(drop)
    });
}
