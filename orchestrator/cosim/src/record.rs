//! What a run leaves behind: `results.csv` with every value the shortest text that reads back
//! as itself, and where the wall time went (`--timing`), as a typed [`Timing`] that
//! summaries serialise.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::master::{Record, Sampled};
use crate::system::System;

/// A table whose columns are named: a run's [`Record`], its [`Sampled`] track, a table read
/// back. The one way to find a column: by its name, and a vector variable (`base[1]` ..
/// `base[N]`, as the FMUs name their elements) element by element, so that no reader assumes
/// the order in which the columns were recorded.
pub trait Columns {
    /// The column names, in column order.
    fn names(&self) -> &[String];

    /// The index of the column `name`, if recorded.
    fn column(&self, name: &str) -> Option<usize> {
        self.names().iter().position(|n| n == name)
    }

    /// The indices of the columns `base[1]` .. `base[N]`: all of them, or `None` if one is
    /// not recorded.
    fn vector<const N: usize>(&self, base: &str) -> Option<[usize; N]> {
        let mut cols = [0; N];
        for (i, c) in cols.iter_mut().enumerate() {
            *c = self.column(&format!("{base}[{}]", i + 1))?;
        }
        Some(cols)
    }
}

impl Columns for Record {
    fn names(&self) -> &[String] {
        &self.names
    }
}

impl Columns for Sampled {
    fn names(&self) -> &[String] {
        &self.names
    }
}

/// A table that could not be written: the file and why.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", .path.display())]
pub struct WriteError {
    pub path: std::path::PathBuf,
    #[source]
    pub source: std::io::Error,
}

/// Writes `path` whole or not at all: `write` fills a temporary file beside it (named after
/// it and the process, so that two writers never share one), which is made durable (fsync)
/// and renamed over `path`; on an error the temporary is removed and `path` left as it was.
/// The project's outputs are written through this (skipsim's files, the Parquet tables).
pub fn atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let r = write(&tmp)
        .and_then(|()| std::fs::File::open(&tmp)?.sync_all())
        .and_then(|()| std::fs::rename(&tmp, path));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r.map_err(|source| WriteError {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `results.csv` (header `time` then the recorded names, as fmpy's `write_csv`
/// and `read_csv` use) with every value at full precision.
pub fn write_csv(path: &Path, rec: &Record) -> Result<(), WriteError> {
    write_table(path, &rec.names, &rec.times, &rec.values)
}

/// Writes a table of rows at `times` (row-major `values`, `names.len()` per row) as CSV:
/// header `time` then `names`, every value the shortest text that reads back as itself.
pub fn write_table(
    path: &Path,
    names: &[String],
    times: &[f64],
    values: &[f64],
) -> Result<(), WriteError> {
    let mut s = String::with_capacity(times.len() * (names.len() + 1) * 12);
    csv_header(&mut s, names);
    csv_rows(&mut s, names.len(), times, values);
    std::fs::write(path, s).map_err(|source| WriteError {
        path: path.to_path_buf(),
        source,
    })
}

fn csv_header(s: &mut String, names: &[String]) {
    s.push_str("time");
    for n in names {
        s.push(',');
        s.push_str(n);
    }
    s.push('\n');
}

/// Appends the rows at `times` (`w` values each in `values`) to `s`.
fn csv_rows(s: &mut String, w: usize, times: &[f64], values: &[f64]) {
    let mut buf = ryu::Buffer::new();
    for (i, t) in times.iter().enumerate() {
        s.push_str(csv_number(&mut buf, *t));
        for &v in &values[i * w..(i + 1) * w] {
            s.push(',');
            s.push_str(csv_number(&mut buf, v));
        }
        s.push('\n');
    }
}

/// `results.csv` written while the run produces it: [`CsvStream::append`] writes the rows
/// recorded since the last call, so that a run that is killed leaves every row up to then
/// on disk; the file is byte for byte what [`write_csv`] writes for the same record.
pub struct CsvStream {
    path: std::path::PathBuf,
    file: std::fs::File,
    width: usize,
    rows: usize,
    text: String,
}

impl CsvStream {
    /// Creates (or truncates) `path` and writes the header for `names`.
    pub fn create(path: &Path, names: &[String]) -> Result<CsvStream, WriteError> {
        let err = |source| WriteError {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(err)?;
        let mut s = CsvStream {
            path: path.to_path_buf(),
            file,
            width: names.len(),
            rows: 0,
            text: String::new(),
        };
        csv_header(&mut s.text, names);
        s.flush_text()?;
        Ok(s)
    }

    /// Writes the rows of `rec` not yet written. `rec` must be the record whose names made
    /// the stream, grown since (rows are only ever appended to a record).
    pub fn append(&mut self, rec: &Record) -> Result<(), WriteError> {
        let n = rec.times.len();
        if n > self.rows {
            let w = self.width;
            csv_rows(
                &mut self.text,
                w,
                &rec.times[self.rows..n],
                &rec.values[self.rows * w..n * w],
            );
            self.rows = n;
            self.flush_text()?;
        }
        Ok(())
    }

    /// Writes the remaining rows and makes them durable (fsync); returns the path.
    pub fn finish(mut self, rec: &Record) -> Result<std::path::PathBuf, WriteError> {
        self.append(rec)?;
        self.file.sync_all().map_err(|source| WriteError {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.path)
    }

    /// The rows written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    fn flush_text(&mut self) -> Result<(), WriteError> {
        use std::io::Write;
        let r = self.file.write_all(self.text.as_bytes());
        self.text.clear();
        r.map_err(|source| WriteError {
            path: self.path.clone(),
            source,
        })
    }
}

/// The values of the columns `cols` in `row`, in that order.
pub fn pick<const N: usize>(row: &[f64], cols: &[usize; N]) -> [f64; N] {
    cols.map(|c| row[c])
}

/// The shortest text that reads back as exactly `v` (ryu; `NaN`, `inf`, `-inf` as Rust and
/// numpy write and read them).
fn csv_number(buf: &mut ryu::Buffer, v: f64) -> &str {
    if v.is_finite() {
        buf.format_finite(v)
    } else if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// One component's wall time inside its FMI calls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentTime {
    pub name: String,
    /// During instantiation and initialisation.
    pub init_s: f64,
    /// In fmi2DoStep.
    pub step_s: f64,
    /// Of the initialisation plus the run.
    pub share: f64,
}

/// Where the wall time went: per component, the time inside its FMI calls during the
/// initialisation and in fmi2DoStep, and its share of the initialisation plus the run; the
/// master's own share is the rest of the run: exchanging values between the FMUs
/// (fmi2Get/fmi2Set, the FMUs' side of those calls included), recording, and the rest (the
/// loop, end conditions, progress).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub total_s: f64,
    pub components: Vec<ComponentTime>,
    pub master_s: f64,
    pub master_share: f64,
    pub exchange_s: f64,
    pub record_s: f64,
}

impl Timing {
    /// The timing of a finished run of a timed system ([`System::enable_timing`]).
    pub fn of(sys: &System, rec: &Record) -> Timing {
        let per: Vec<(String, f64, f64)> = sys
            .components
            .iter()
            .map(|c| {
                let (init, step) = c.timing.seconds();
                (c.name.clone(), init, step)
            })
            .collect();
        let init: f64 = per.iter().map(|p| p.1).sum();
        let total = init + rec.wall_s;
        let stepping: f64 = per.iter().map(|p| p.2).sum();
        let share = |x: f64| if total > 0.0 { x / total } else { 0.0 };
        let master = (rec.wall_s - stepping).max(0.0);
        Timing {
            total_s: total,
            components: per
                .into_iter()
                .map(|(name, init_s, step_s)| ComponentTime {
                    share: share(init_s + step_s),
                    name,
                    init_s,
                    step_s,
                })
                .collect(),
            master_s: master,
            master_share: share(master),
            exchange_s: rec.exchange_s,
            record_s: rec.record_s,
        }
    }

    /// The `--timing` table.
    pub fn lines(&self) -> Vec<String> {
        let mut lines = vec![format!(
            "{:<12} {:>10} {:>10} {:>7}",
            "component", "init (s)", "steps (s)", "share"
        )];
        for c in &self.components {
            lines.push(format!(
                "{:<12} {:>10.3} {:>10.3} {:>6.1}%",
                c.name,
                c.init_s,
                c.step_s,
                100.0 * c.share
            ));
        }
        lines.push(format!(
            "{:<12} {:>10} {:>10.3} {:>6.1}%",
            "master",
            "",
            self.master_s,
            100.0 * self.master_share
        ));
        lines.push(format!(
            "{:<12} of which exchanging values {:.3} s, recording {:.3} s, the rest {:.3} s",
            "",
            self.exchange_s,
            self.record_s,
            (self.master_s - self.exchange_s - self.record_s).max(0.0)
        ));
        lines.push(format!("{:<12} {:>21.3} s", "total", self.total_s));
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Columns are found by name, vectors element by element in any recorded order, and a
    /// vector with an element missing is not found.
    #[test]
    fn columns_by_name() {
        let names = ["b[2]", "a", "b[1]", "c[1]"].map(String::from).to_vec();
        let rec = Record::empty(names, vec![None; 4], 0.0);
        assert_eq!(rec.column("a"), Some(1));
        assert_eq!(rec.column("b"), None);
        assert_eq!(rec.vector::<2>("b"), Some([2, 0]));
        assert_eq!(rec.vector::<2>("c"), None);
        assert_eq!(rec.vector::<1>("c"), Some([3]));
        assert_eq!(pick(&[10.0, 11.0, 12.0, 13.0], &[2, 0]), [12.0, 10.0]);
    }

    /// Every value written to results.csv reads back as exactly itself: the shortest
    /// round-trip text (ryu) of ordinary, tiny, huge, subnormal, negative-zero and
    /// non-finite values and of a million pseudo-random bit patterns.
    #[test]
    fn the_csv_reads_back_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            -2.5e-7,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.30000000000000004,
        ];
        let mut x = 0x9e3779b97f4a7c15u64;
        while values.len() < 1_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            values.push(f64::from_bits(x));
        }
        let width = 4;
        let rows = values.len() / width;
        let values = values[..rows * width].to_vec();
        let rec = Record {
            times: (0..rows).map(|i| i as f64 * 1e-3).collect(),
            values: values.clone(),
            ..Record::empty(
                (0..width).map(|i| format!("v{i}")).collect(),
                vec![None; width],
                0.0,
            )
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("results.csv");
        write_csv(&path, &rec).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("time,v0,v1,v2,v3"));
        let mut back = Vec::with_capacity(values.len());
        for (i, line) in lines.enumerate() {
            let mut fields = line.split(',');
            let t: f64 = fields.next().unwrap().parse().unwrap();
            assert_eq!(t.to_bits(), rec.times[i].to_bits());
            back.extend(fields.map(|f| f.parse::<f64>().unwrap()));
        }
        assert_eq!(back.len(), values.len());
        for (a, b) in values.iter().zip(&back) {
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{a:e} -> {b:e}"
            );
        }
    }

    /// Rows streamed as they are recorded (in uneven batches, some empty) give the same bytes
    /// as the record written whole, and what was streamed before a kill is on disk.
    #[test]
    fn a_streamed_csv_is_the_whole_csv() {
        let names: Vec<String> = vec!["a".into(), "b[1]".into()];
        let mut rec = Record::empty(names.clone(), vec![None; 2], 0.0);
        let dir = tempfile::tempdir().unwrap();
        let streamed = dir.path().join("streamed.csv");
        let mut stream = CsvStream::create(&streamed, &names).unwrap();
        let mut x = 0.1f64;
        for batch in [0usize, 1, 7, 0, 30, 2] {
            for _ in 0..batch {
                rec.times.push(rec.times.len() as f64 * 1e-3);
                x = 3.7 * x * (1.0 - x);
                rec.values.extend([x, -x / 3.0]);
            }
            stream.append(&rec).unwrap();
            let on_disk = std::fs::read_to_string(&streamed).unwrap();
            assert_eq!(on_disk.lines().count(), 1 + rec.times.len());
        }
        rec.times.push(1.0);
        rec.values.extend([f64::NAN, f64::INFINITY]);
        assert_eq!(stream.finish(&rec).unwrap(), streamed);
        let whole = dir.path().join("whole.csv");
        write_csv(&whole, &rec).unwrap();
        assert_eq!(
            std::fs::read(&streamed).unwrap(),
            std::fs::read(&whole).unwrap()
        );
    }
}
