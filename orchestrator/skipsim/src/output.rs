//! Output folders that lose nothing: one writer at a time, files that appear whole or not at
//! all, and a folder that never mixes two runs.
//!
//! - [`Folder::claim`] checks the folder before any work (a file of that name, a folder that
//!   cannot be written), creates it and locks it (`.skipsim.lock`, an advisory lock the
//!   operating system releases when the process ends, however it ends): a second `skipsim`
//!   writing into a folder in use is refused at once, naming the holder.
//! - A run streams `results.partial.csv` as it records (so a killed run leaves every row up
//!   to the last half second) and writes its other files into the staging folder
//!   `.incoming/`. [`Folder::commit`] then moves them in, each by one `rename` (atomic on one
//!   file system): the previous run's `summary.json` is removed first and the new one moved
//!   in last, so a folder with a `summary.json` holds one run's files and nothing else of
//!   another's (the previous run's files that this one does not write, a replay or plots,
//!   are removed: `summary.json` lists the files of its run).
//! - [`write_atomic`] writes a single file the same way (a temporary beside it, renamed).

use std::fs::{File, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::Error;

/// The lock file of an output folder.
pub const LOCK: &str = ".skipsim.lock";
/// Where a run's files wait until they are committed.
pub const STAGING: &str = ".incoming";
/// `results.csv` while the run is producing it.
pub const PARTIAL_RESULTS: &str = "results.partial.csv";
/// The summary of a run, moved in last (another command's summary, optimize.json, is named
/// with [`Folder::summary`]).
pub const SUMMARY: &str = "summary.json";
/// What a run folder may hold from before summaries listed their files (removed when the
/// new run does not write them).
const RUN_FILES: [&str; 4] = ["results.csv", "summary.json", "replay.csv", "replay.html"];

/// An output folder this process holds (until it is dropped).
#[derive(Debug)]
pub struct Folder {
    dir: PathBuf,
    staging: PathBuf,
    /// The file moved in last, which lists the others ([`SUMMARY`] unless named otherwise).
    summary: &'static str,
    /// Whether [`Folder::commit`] keeps the partial results as `results.csv` (not when a
    /// run asked for Parquet alone: then they are removed once the rest is in).
    keep_partial: bool,
    _lock: File,
}

impl Folder {
    /// Checks that `dir` can take the results (creating it if missing), before any work, and
    /// locks it. `what` names the command for the lock holder's message (`skipsim run`).
    pub fn claim(dir: &Path, what: &str) -> Result<Folder, Error> {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::output(format!(
                "--out {}: is a file; expected a folder (created if missing)",
                dir.display()
            )));
        }
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::output(format!("--out {}: {e}", dir.display())))?;
        let path = dir.join(LOCK);
        let mut lock = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| {
                Error::output(format!("--out {}: cannot be written: {e}", dir.display()))
            })?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = lock.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(Error::output(format!(
                    "--out {}: in use by another skipsim ({}); wait for it to finish or choose \
                     another folder",
                    dir.display(),
                    if holder.is_empty() {
                        "process unknown"
                    } else {
                        holder
                    }
                )));
            }
            Err(TryLockError::Error(e)) => {
                return Err(Error::output(format!(
                    "--out {}: cannot be locked: {e}",
                    dir.display()
                )));
            }
        }
        let note = format!("{what}, process {}", std::process::id());
        let _ = lock
            .set_len(0)
            .and_then(|()| lock.rewind())
            .and_then(|()| lock.write_all(note.as_bytes()));
        // a staging folder left by a killed run holds nothing committed: start clean
        let staging = dir.join(STAGING);
        if staging.exists() {
            std::fs::remove_dir_all(&staging)
                .map_err(|e| Error::output(format!("{}: {e}", staging.display())))?;
        }
        std::fs::create_dir(&staging).map_err(|e| {
            Error::output(format!("--out {}: cannot be written: {e}", dir.display()))
        })?;
        Ok(Folder {
            dir: dir.to_path_buf(),
            staging,
            summary: SUMMARY,
            keep_partial: true,
            _lock: lock,
        })
    }

    /// The folder with `name` as its summary, the file [`Folder::commit`] moves in last and
    /// whose `files` list says what the folder holds.
    pub fn summary(mut self, name: &'static str) -> Folder {
        self.summary = name;
        self
    }

    /// The partial results a run streamed are removed at [`Folder::commit`], after the
    /// other files are in, instead of becoming `results.csv` (a run that writes its table
    /// only as Parquet still streams them, so that a killed run leaves its rows).
    pub fn without_partial(mut self) -> Folder {
        self.keep_partial = false;
        self
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where files wait for [`Folder::commit`].
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// `results.csv` while it is being written ([`Folder::commit`] renames it).
    pub fn partial_results(&self) -> PathBuf {
        self.dir.join(PARTIAL_RESULTS)
    }

    /// The names of the files staged so far and, if present, `results.csv` (from the
    /// partial results): the files the run will leave, in a stable order.
    pub fn files(&self) -> Result<Vec<String>, Error> {
        let mut names = Vec::new();
        for e in std::fs::read_dir(&self.staging)
            .map_err(|e| Error::output(format!("{}: {e}", self.staging.display())))?
        {
            let e = e.map_err(|e| Error::output(format!("{}: {e}", self.staging.display())))?;
            names.push(e.file_name().to_string_lossy().into_owned());
        }
        if (self.keep_partial && self.partial_results().exists())
            || names.iter().any(|n| n == "results.csv")
        {
            names.push("results.csv".into());
        }
        names.push(self.summary.into());
        names.sort();
        names.dedup();
        Ok(names)
    }

    /// Moves the staged files (and the partial results, as `results.csv`) into the folder:
    /// the previous run's summary removed first, the new summary moved in last, and the
    /// previous run's files that this run did not write removed. Returns the files moved in.
    pub fn commit(&self) -> Result<Vec<String>, Error> {
        let io = |p: &Path, e: std::io::Error| Error::output(format!("{}: {e}", p.display()));
        let new = self.files()?;
        let summary = self.dir.join(self.summary);
        let previous = previous_files(&summary);
        if summary.exists() {
            std::fs::remove_file(&summary).map_err(|e| io(&summary, e))?;
        }
        let partial = self.partial_results();
        if self.keep_partial && partial.exists() {
            let to = self.dir.join("results.csv");
            std::fs::rename(&partial, &to).map_err(|e| io(&to, e))?;
        }
        for name in new.iter().filter(|n| *n != self.summary) {
            let from = self.staging.join(name);
            if from.exists() {
                let to = self.dir.join(name);
                std::fs::rename(&from, &to).map_err(|e| io(&to, e))?;
            }
        }
        for old in previous.iter().filter(|n| !new.contains(n)) {
            let path = self.dir.join(old);
            if path.is_file() {
                std::fs::remove_file(&path).map_err(|e| io(&path, e))?;
            }
        }
        let staged = self.staging.join(self.summary);
        if staged.exists() {
            std::fs::rename(&staged, &summary).map_err(|e| io(&summary, e))?;
        }
        if !self.keep_partial && partial.exists() {
            std::fs::remove_file(&partial).map_err(|e| io(&partial, e))?;
        }
        Ok(new)
    }
}

impl Drop for Folder {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.staging);
    }
}

/// The files the run whose summary is at `summary` wrote: its `files` list (plain names only),
/// for a summary from before the list the files every run writes, and nothing without a
/// summary (a folder that holds no run, or another command's results).
fn previous_files(summary: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(summary) else {
        return Vec::new();
    };
    let listed = serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| v.get("files").cloned())
        .and_then(|f| serde_json::from_value::<Vec<String>>(f).ok());
    match listed {
        Some(names) => names.into_iter().filter(|n| plain_name(n)).collect(),
        None => RUN_FILES.iter().map(|s| s.to_string()).collect(),
    }
}

/// A file name inside the folder: no separator, not hidden, not `..`.
fn plain_name(n: &str) -> bool {
    !n.is_empty() && !n.starts_with('.') && !n.contains(['/', '\\'])
}

/// Writes `bytes` to `path` whole or not at all: into a temporary file beside it, made
/// durable, then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    cosim::record::atomically(path, |tmp| File::create(tmp)?.write_all(bytes)).map_err(Error::from)
}

/// A journal (CSV) rewritten from `header` and the `rows` kept, atomically (so that a kill
/// while rewriting loses no finished row and a partial last line does not stay in the
/// middle), then opened to append to.
pub fn rewrite_journal<'r>(
    path: &Path,
    header: &[String],
    rows: impl IntoIterator<Item = &'r [String]>,
) -> Result<csv::Writer<File>, Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        w.write_record(r)?;
    }
    let text = w.into_inner()?;
    write_atomic(path, &text)?;
    let file = File::options()
        .append(true)
        .open(path)
        .map_err(|e| Error::output(format!("{}: {e}", path.display())))?;
    Ok(csv::Writer::from_writer(file))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_in_use_is_refused_naming_the_holder() {
        let dir = tempfile::tempdir().unwrap();
        let first = Folder::claim(dir.path(), "skipsim sweep").unwrap();
        let err = Folder::claim(dir.path(), "skipsim run")
            .unwrap_err()
            .to_string();
        assert!(err.contains("in use by another skipsim"), "{err}");
        assert!(err.contains("skipsim sweep, process"), "{err}");
        drop(first);
        Folder::claim(dir.path(), "skipsim run").unwrap();
    }

    #[test]
    fn a_file_is_not_a_folder() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, "x").unwrap();
        let err = Folder::claim(&file, "skipsim run").unwrap_err().to_string();
        assert!(err.contains("is a file; expected a folder"), "{err}");
    }

    /// A second run into a folder replaces the first whole: its summary, its results, and
    /// none of the first run's files it did not write itself (the replay), while files that
    /// are not a run's (a user's notes) stay.
    #[test]
    fn a_commit_replaces_the_previous_run_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let stage = |f: &Folder, files: &[(&str, &str)]| {
            for (n, t) in files {
                std::fs::write(f.staging().join(n), t).unwrap();
            }
        };
        let one = Folder::claim(d, "test").unwrap();
        std::fs::write(one.partial_results(), "1").unwrap();
        stage(&one, &[("replay.html", "1"), ("speed.png", "1")]);
        let files = one.files().unwrap();
        let listed = serde_json::json!({ "files": files }).to_string();
        stage(&one, &[("summary.json", &listed)]);
        assert_eq!(
            one.commit().unwrap(),
            ["replay.html", "results.csv", "speed.png", "summary.json"]
        );
        drop(one);
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let two = Folder::claim(d, "test").unwrap();
        std::fs::write(two.partial_results(), "2").unwrap();
        stage(&two, &[("speed.png", "2")]);
        let listed = serde_json::json!({ "files": two.files().unwrap() }).to_string();
        stage(&two, &[("summary.json", &listed)]);
        two.commit().unwrap();
        drop(two);
        let mut left: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                ".skipsim.lock",
                "notes.txt",
                "results.csv",
                "speed.png",
                "summary.json"
            ]
        );
        assert_eq!(std::fs::read_to_string(d.join("results.csv")).unwrap(), "2");
        assert_eq!(std::fs::read_to_string(d.join("speed.png")).unwrap(), "2");
    }

    #[test]
    fn an_atomic_write_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"{}").unwrap();
        write_atomic(&p, b"[]").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"[]");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let err = write_atomic(&dir.path().join("missing/a.json"), b"")
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing/a.json"), "{err}");
    }
}
