//! The sweep's journal: every finished throw appended as it ends, with the fingerprint of
//! what produced it, so that a killed sweep resumes with the same result.

use crate::error::Error;
use std::path::Path;
use std::sync::Mutex;

use super::Sweep;

/// What a sweep's results depend on, hashed: its design (factor names and every point), its
/// scenario and settings (the sweep file, the scenario, the parameter overrides and bindings)
/// and each component's FMU file. A journal started under one fingerprint is resumed only
/// under the same.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fingerprint {
    /// The shard run (`i/n`): a folder's journal belongs to one shard.
    pub shard: String,
    pub design: String,
    pub scenario: String,
    /// (component, hash of its FMU file)
    pub fmus: Vec<(String, String)>,
}

/// Which sweep a table is from: its fingerprint without the shard, written to each shard's
/// sweep.json (`origin`), so that `merge` joins only shards of one sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Origin {
    pub design: String,
    pub scenario: String,
    pub fmus: Vec<(String, String)>,
}

impl Origin {
    pub fn of(f: &Fingerprint) -> Origin {
        Origin {
            design: f.design.clone(),
            scenario: f.scenario.clone(),
            fmus: f.fmus.clone(),
        }
    }

    /// The origin recorded in the sweep.json beside `table` (`None`: no sweep.json, or one
    /// written before origins were recorded).
    pub fn beside(table: &Path) -> Result<Option<Origin>, Error> {
        let json = table.with_file_name("sweep.json");
        let Ok(text) = std::fs::read_to_string(&json) else {
            return Ok(None);
        };
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Error::output(format!("{}: {e}", json.display())))?;
        match v.get("origin") {
            None => Ok(None),
            Some(o) => serde_json::from_value(o.clone())
                .map(Some)
                .map_err(|e| Error::output(format!("{}: `origin`: {e}", json.display()))),
        }
    }

    /// Refuses tables whose sweep.json files say they come from different sweeps, naming
    /// what differs (a table without an origin is taken as it is); returns their origin.
    pub fn agree(tables: &[std::path::PathBuf]) -> Result<Option<Origin>, Error> {
        let mut first: Option<(&Path, Origin)> = None;
        for t in tables {
            let Some(o) = Origin::beside(t)? else {
                continue;
            };
            match &first {
                None => first = Some((t, o)),
                Some((p, f)) => {
                    let what = if f.design != o.design {
                        Some("design (factors or points)")
                    } else if f.scenario != o.scenario {
                        Some("scenario or sweep settings")
                    } else if f.fmus != o.fmus {
                        Some("FMUs")
                    } else {
                        None
                    };
                    if let Some(what) = what {
                        return Err(Error::output(format!(
                            "{} and {} are shards of different sweeps (their {what} differ, as                              their sweep.json files record it): merge shards of one sweep",
                            p.display(),
                            t.display()
                        )));
                    }
                }
            }
        }
        Ok(first.map(|(_, o)| o))
    }
}

impl Fingerprint {
    pub fn of(sweep: &Sweep, shard: (usize, usize)) -> Result<Fingerprint, Error> {
        let hex = |h: u64| format!("{h:016x}");
        let design = fmi2::fnv1a(
            fmi2::FNV_OFFSET,
            format!("{:?}{:?}", sweep.names, sweep.points).as_bytes(),
        );
        let scenario = fmi2::fnv1a(
            fmi2::FNV_OFFSET,
            format!(
                "{:?}{:?}{:?}{:?}{:?}",
                sweep.spec,
                sweep.job.scenario,
                sweep.job.overrides,
                sweep
                    .job
                    .spec
                    .components
                    .iter()
                    .map(|c| &c.parameters)
                    .collect::<Vec<_>>(),
                sweep.job.spec.connections,
            )
            .as_bytes(),
        );
        let fmus = sweep
            .job
            .spec
            .components
            .iter()
            .map(|c| {
                std::fs::read(&c.source)
                    .map(|b| (c.name.clone(), hex(fmi2::fnv1a(fmi2::FNV_OFFSET, &b))))
                    .map_err(|e| Error::output(format!("{}: {e}", c.source.display())))
            })
            .collect::<Result<_, _>>()?;
        Ok(Fingerprint {
            shard: format!("{}/{}", shard.0, shard.1),
            design: hex(design),
            scenario: hex(scenario),
            fmus,
        })
    }

    /// What differs from `other` (the journal's), in words; None if nothing.
    pub fn difference(&self, journal: &Fingerprint) -> Option<String> {
        let mut what = Vec::new();
        if self.shard != journal.shard {
            what.push(format!("shard ({}, now {})", journal.shard, self.shard));
        }
        if self.design != journal.design {
            what.push("design (its factors, levels or samples)".to_string());
        }
        if self.scenario != journal.scenario {
            what.push("scenario or sweep settings".to_string());
        }
        for (name, h) in &self.fmus {
            match journal.fmus.iter().find(|(n, _)| n == name) {
                Some((_, old)) if old == h => {}
                Some(_) => what.push(format!("FMU for component `{name}`")),
                None => what.push(format!("set of components (`{name}` is new)")),
            }
        }
        for (name, _) in &journal.fmus {
            if !self.fmus.iter().any(|(n, _)| n == name) {
                what.push(format!("set of components (`{name}` is gone)"));
            }
        }
        (!what.is_empty()).then(|| what.join(", "))
    }
}

/// A sweep's journal in its output folder: `sweep.journal.csv`, every finished throw's row
/// appended and flushed as it completes (a crash loses at most the throws in flight), and
/// `sweep.journal.json`, the fingerprint it was started under. Removed once sweep.csv is
/// written.
pub struct Journal {
    writer: Mutex<csv::Writer<std::fs::File>>,
}

pub const JOURNAL_CSV: &str = "sweep.journal.csv";
pub const JOURNAL_JSON: &str = "sweep.journal.json";

impl Journal {
    /// The rows a journal in `dir` already holds, if it was started under `fingerprint`;
    /// an error naming what changed if it was not. Empty when there is no journal.
    pub fn done(dir: &Path, fingerprint: &Fingerprint) -> Result<Vec<Vec<String>>, Error> {
        let (csv_path, json_path) = (dir.join(JOURNAL_CSV), dir.join(JOURNAL_JSON));
        if !csv_path.is_file() {
            return Ok(Vec::new());
        }
        let at = |e: &dyn std::fmt::Display| Error::output(format!("{}: {e}", json_path.display()));
        let text = std::fs::read_to_string(&json_path).map_err(|e| at(&e))?;
        let old: Fingerprint = serde_json::from_str(&text).map_err(|e| at(&e))?;
        if let Some(what) = fingerprint.difference(&old) {
            return Err(Error::scenario(format!(
                "{}: the unfinished sweep in this folder was started with a different {what}; \
                 resume it with what it was started with, or remove {} to start over",
                dir.display(),
                csv_path.display()
            )));
        }
        let mut r = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(&csv_path)
            .map_err(|e| Error::output(format!("{}: {e}", csv_path.display())))?;
        let width = r.headers()?.len();
        let mut rows = Vec::new();
        for rec in r.records() {
            // a process killed mid-write leaves at most a partial last line: not a throw
            let Ok(rec) = rec else { break };
            if rec.len() != width {
                break;
            }
            rows.push(rec.iter().map(str::to_string).collect());
        }
        Ok(rows)
    }

    /// Starts (or continues, keeping `done`) the journal in `dir`.
    pub fn open(
        dir: &Path,
        header: &[String],
        fingerprint: &Fingerprint,
        done: &[Vec<String>],
    ) -> Result<Journal, Error> {
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::output(format!("{}: {e}", dir.display())))?;
        let json_path = dir.join(JOURNAL_JSON);
        crate::output::write_atomic(
            &json_path,
            serde_json::to_string_pretty(fingerprint)
                .expect("serialisable")
                .as_bytes(),
        )?;
        let w = crate::output::rewrite_journal(
            &dir.join(JOURNAL_CSV),
            header,
            done.iter().map(Vec::as_slice),
        )?;
        Ok(Journal {
            writer: Mutex::new(w),
        })
    }

    pub(super) fn append(&self, row: &[String]) -> Result<(), Error> {
        let mut w = self.writer.lock().expect("lock");
        w.write_record(row)?;
        Ok(w.flush()?)
    }

    /// Removes the journal once the sweep's results are written.
    pub fn finish(dir: &Path) {
        let _ = std::fs::remove_file(dir.join(JOURNAL_CSV));
        let _ = std::fs::remove_file(dir.join(JOURNAL_JSON));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fingerprint_names_what_changed() {
        let a = Fingerprint {
            shard: "1/1".into(),
            design: "1".into(),
            scenario: "2".into(),
            fmus: vec![("arm".into(), "3".into()), ("water".into(), "4".into())],
        };
        assert_eq!(a.difference(&a.clone()), None);
        let other_shard = Fingerprint {
            shard: "2/3".into(),
            ..a.clone()
        };
        assert_eq!(
            a.difference(&other_shard).as_deref(),
            Some("shard (2/3, now 1/1)")
        );
        let mut b = a.clone();
        b.fmus[0].1 = "5".into();
        assert_eq!(a.difference(&b).as_deref(), Some("FMU for component `arm`"));
        b.design = "6".into();
        b.fmus.pop();
        assert_eq!(
            a.difference(&b).as_deref(),
            Some(
                "design (its factors, levels or samples), FMU for component `arm`, set of \
                 components (`water` is new)"
            )
        );
    }
}
