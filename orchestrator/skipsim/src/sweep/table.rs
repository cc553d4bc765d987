//! A sweep's table: one row per throw (`RESULT_COLUMNS` after the factors), written and
//! read as CSV, merged from shards, its best throw, and the files a sweep writes.

use crate::error::Error;
use std::path::{Path, PathBuf};

use cosim::master::End;
use cosim::record::Columns;
use cosim::ssp::Value;

use super::Sweep;
use crate::run::Status;

/// The columns every sweep table has after the index and the factors.
pub const RESULT_COLUMNS: [&str; 14] = [
    "status",
    "end",
    "skips",
    "distance_m",
    "release_planned_mps",
    "release_achieved_mps",
    "release_height_m",
    "throw_slip_m",
    "first_impact_angle_deg",
    "first_attack_angle_deg",
    "contacts",
    "plan_ok",
    "sim_s",
    "wall_s",
];

/// The result columns of one throw's row, typed: what [`RESULT_COLUMNS`] holds after the
/// index and the factors. [`Row::cell`] and [`Row::parse`] pair each column's name with its
/// field, so no reader or writer depends on the columns' order.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub status: Status,
    /// How the run ended, in summary.json's words (commas and line breaks as `;`, for CSV).
    pub end: String,
    pub skips: Option<i64>,
    pub distance_m: Option<f64>,
    pub release_planned_mps: Option<f64>,
    pub release_achieved_mps: Option<f64>,
    pub release_height_m: Option<f64>,
    pub throw_slip_m: Option<f64>,
    pub first_impact_angle_deg: Option<f64>,
    pub first_attack_angle_deg: Option<f64>,
    pub contacts: Option<usize>,
    pub plan_ok: Option<bool>,
    /// Simulated time of the throw (s).
    pub sim_s: f64,
    /// Wall time of the throw (s).
    pub wall_s: f64,
}

impl Row {
    /// One throw's row: from how its run ended, or why it could not run (`Err`).
    pub fn of(
        summary_end: Result<&End, &str>,
        report: Option<&crate::report::Rockskip>,
        plan_ok: Option<bool>,
        sim_s: f64,
        wall_s: f64,
    ) -> Row {
        let (status, end) = match summary_end {
            Ok(end) => Status::of(end, plan_ok),
            Err(e) => (Status::Failed, e.to_string()),
        };
        let f = |k: fn(&crate::report::Rockskip) -> Option<f64>| report.and_then(k);
        let contacts = report.and_then(|r| r.contacts.as_deref());
        let first = contacts.and_then(<[_]>::first);
        Row {
            status,
            end: end.replace([',', '\n'], ";"),
            skips: report.and_then(|r| r.skips),
            distance_m: f(|r| r.distance_m),
            release_planned_mps: f(|r| r.release_planned_mps),
            release_achieved_mps: f(|r| r.release_achieved_mps),
            release_height_m: f(|r| r.release_height_m),
            throw_slip_m: f(|r| r.throw_slip_m),
            first_impact_angle_deg: first.map(|c| c.impact_angle_deg),
            first_attack_angle_deg: first.map(|c| c.attack_angle_deg),
            contacts: contacts.map(<[_]>::len),
            plan_ok,
            sim_s,
            wall_s,
        }
    }

    /// The cell of result column `column` as the table writes it (a number as JSON writes
    /// it; a missing or non-finite one, which JSON has not, as an empty cell); `None` for a
    /// name that is not a result column.
    pub fn cell(&self, column: &str) -> Option<String> {
        let num = |x: Option<f64>| {
            x.filter(|x| x.is_finite())
                .map_or(String::new(), |x| format!("{x}"))
        };
        let opt = |x: Option<String>| x.unwrap_or_default();
        Some(match column {
            "status" => self.status.name().to_string(),
            "end" => self.end.clone(),
            "skips" => opt(self.skips.map(|s| s.to_string())),
            "distance_m" => num(self.distance_m),
            "release_planned_mps" => num(self.release_planned_mps),
            "release_achieved_mps" => num(self.release_achieved_mps),
            "release_height_m" => num(self.release_height_m),
            "throw_slip_m" => num(self.throw_slip_m),
            "first_impact_angle_deg" => num(self.first_impact_angle_deg),
            "first_attack_angle_deg" => num(self.first_attack_angle_deg),
            "contacts" => opt(self.contacts.map(|c| c.to_string())),
            "plan_ok" => opt(self.plan_ok.map(|b| b.to_string())),
            "sim_s" => format!("{}", self.sim_s),
            "wall_s" => format!("{}", self.wall_s),
            _ => return None,
        })
    }

    /// The result cells in [`RESULT_COLUMNS`]' order.
    pub fn cells(&self) -> Vec<String> {
        RESULT_COLUMNS
            .iter()
            .map(|c| self.cell(c).expect("every result column has a cell"))
            .collect()
    }

    /// The row a table wrote: `get` gives the cell of a result column by name. An unknown
    /// status, or a cell that is not a number where one belongs, is an error naming the column.
    pub fn parse<'a>(get: impl Fn(&str) -> Option<&'a str>) -> Result<Row, Error> {
        let cell = |c: &str| get(c).ok_or_else(|| Error::scenario(format!("no `{c}` column")));
        fn opt<T: std::str::FromStr>(c: &str, s: &str) -> Result<Option<T>, Error> {
            if s.is_empty() {
                return Ok(None);
            }
            s.parse()
                .map(Some)
                .map_err(|_| Error::scenario(format!("`{c}` = `{s}` is not a valid value")))
        }
        let o = |c: &str| opt::<f64>(c, cell(c)?);
        let status = cell("status")?;
        Ok(Row {
            status: Status::from_name(status).ok_or_else(|| {
                Error::scenario(format!(
                    "`status` = `{status}`: expected ok, no-throw, failed or interrupted"
                ))
            })?,
            end: cell("end")?.to_string(),
            skips: opt("skips", cell("skips")?)?,
            distance_m: o("distance_m")?,
            release_planned_mps: o("release_planned_mps")?,
            release_achieved_mps: o("release_achieved_mps")?,
            release_height_m: o("release_height_m")?,
            throw_slip_m: o("throw_slip_m")?,
            first_impact_angle_deg: o("first_impact_angle_deg")?,
            first_attack_angle_deg: o("first_attack_angle_deg")?,
            contacts: opt("contacts", cell("contacts")?)?,
            plan_ok: opt("plan_ok", cell("plan_ok")?)?,
            sim_s: o("sim_s")?.unwrap_or(f64::NAN),
            wall_s: o("wall_s")?.unwrap_or(f64::NAN),
        })
    }

    /// The row of result cells in [`RESULT_COLUMNS`]' order (as [`Row::cells`] writes them).
    pub fn from_cells(cells: &[String]) -> Result<Row, Error> {
        if cells.len() != RESULT_COLUMNS.len() {
            return Err(Error::scenario(format!(
                "{} result cells, expected {}",
                cells.len(),
                RESULT_COLUMNS.len()
            )));
        }
        Row::parse(|c| {
            RESULT_COLUMNS
                .iter()
                .position(|&k| k == c)
                .map(|i| cells[i].as_str())
        })
    }

    /// The run ended as asked and the planner, if any, threw.
    pub fn thrown(&self) -> bool {
        self.status == Status::Ok
    }
}

/// A finished sweep (or shard).
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// The result columns of row `i`, read by name.
    pub fn result(&self, i: usize) -> Result<Row, Error> {
        let r = &self.rows[i];
        Row::parse(|c| self.column(c).map(|k| r[k].as_str()))
            .map_err(|e| e.context(format!("row {}", i + 1)))
    }

    /// Row `i` as a JSON object, column name to cell (as sweep.json's `best` writes it).
    pub fn object(&self, i: usize) -> serde_json::Value {
        serde_json::Value::Object(
            self.header
                .iter()
                .zip(&self.rows[i])
                .map(|(h, v)| (h.clone(), serde_json::json!(v)))
                .collect(),
        )
    }
}

impl Columns for Table {
    fn names(&self) -> &[String] {
        &self.header
    }
}

pub fn value_cell(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The table's header for a sweep.
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut header = vec!["index".to_string()];
    header.extend(sweep.names.iter().cloned());
    header.extend(RESULT_COLUMNS.iter().map(|s| s.to_string()));
    header
}

/// Writes `sweep.csv` (atomically: whole or not at all).
pub fn write_table(path: &Path, t: &Table) -> Result<(), Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&t.header)?;
    for r in &t.rows {
        w.write_record(r)?;
    }
    let text = w.into_inner()?;
    crate::output::write_atomic(path, &text)
}

/// Reads a sweep table.
pub fn read_table(path: &Path) -> Result<Table, Error> {
    let mut r = csv::Reader::from_path(path)
        .map_err(|e| Error::scenario(format!("{}: {e}", path.display())))?;
    let header: Vec<String> = r
        .headers()
        .map_err(|e| Error::scenario(format!("{}: {e}", path.display())))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.first().map(String::as_str) != Some("index") {
        return Err(Error::scenario(format!(
            "{}: not a sweep table (no index column)",
            path.display()
        )));
    }
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| Error::scenario(format!("{}: {e}", path.display())))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    Ok(Table { header, rows })
}

/// Joins shard tables: the same columns, no index twice; sorted by index. Missing indices
/// (a shard not run) are reported, not invented.
pub fn merge(tables: &[Table]) -> Result<(Table, Vec<usize>), Error> {
    let first = tables
        .first()
        .ok_or_else(|| Error::scenario("no tables to merge"))?;
    let mut rows: Vec<(usize, Vec<String>)> = Vec::new();
    for (i, t) in tables.iter().enumerate() {
        if t.header != first.header {
            return Err(Error::scenario(format!(
                "table {} has other columns than table 1: {:?} vs {:?}",
                i + 1,
                t.header,
                first.header
            )));
        }
        for r in &t.rows {
            let k: usize = r[0]
                .parse()
                .map_err(|_| Error::scenario(format!("table {}: bad index `{}`", i + 1, r[0])))?;
            if k >= super::MAX_POINTS {
                return Err(Error::scenario(format!(
                    "table {}: index {k} is beyond any sweep's (at most {} points)",
                    i + 1,
                    super::MAX_POINTS
                )));
            }
            rows.push((k, r.clone()));
        }
    }
    if rows.is_empty() {
        return Err(Error::scenario(
            "the tables have no throws (a header only): nothing to merge",
        ));
    }
    rows.sort_by_key(|r| r.0);
    for w in rows.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(Error::scenario(format!(
                "index {} appears twice (overlapping shards)",
                w[0].0
            )));
        }
    }
    // the gaps of the sorted indices
    let mut missing = Vec::new();
    let mut next = 0;
    for &(k, _) in &rows {
        missing.extend(next..k);
        next = k + 1;
    }
    Ok((
        Table {
            header: first.header.clone(),
            rows: rows.into_iter().map(|r| r.1).collect(),
        },
        missing,
    ))
}

/// A numeric column of a table (None where empty or not a number).
pub fn column(t: &Table, name: &str) -> Option<Vec<Option<f64>>> {
    let c = t.column(name)?;
    Some(t.rows.iter().map(|r| r[c].parse::<f64>().ok()).collect())
}

/// The best throw: most skips, then the longest distance.
pub fn best(t: &Table) -> Option<usize> {
    let skips = column(t, "skips")?;
    let dist = column(t, "distance_m")?;
    (0..t.rows.len())
        .filter(|&i| skips[i].is_some())
        .max_by(|&a, &b| {
            let ka = (skips[a].unwrap_or(0.0), dist[a].unwrap_or(0.0));
            let kb = (skips[b].unwrap_or(0.0), dist[b].unwrap_or(0.0));
            ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
        })
}

/// What `sweep.json` holds: how the table was made, its best throw (the row as written) and
/// its throws per status.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    #[serde(flatten)]
    pub made: Made,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best: Option<serde_json::Value>,
    pub ok: usize,
    pub no_throw: usize,
    pub failed: usize,
}

/// How a sweep table was made: a sweep's run (or a shard's), or a merge of shards.
#[derive(Debug, Clone, serde::Serialize)]
#[serde(untagged)]
pub enum Made {
    Sweep(SweepRun),
    Merge(Merged),
}

/// A sweep's run, as `sweep.json` says it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepRun {
    /// The sweep file.
    pub sweep: String,
    pub description: Option<String>,
    pub design: String,
    pub points: usize,
    /// `k/n`.
    pub shard: String,
    /// Throws run now (not counting the resumed ones).
    pub throws: usize,
    pub workers: usize,
    pub branching: bool,
    pub no_branch_reason: Option<String>,
    pub branch_time_s: Option<f64>,
    pub base_run_wall_s: Option<f64>,
    pub wall_s: f64,
    pub wall_per_throw_s: f64,
    /// What `merge` checks the shards against: the same design, scenario and FMUs.
    pub origin: super::Origin,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_throws: Option<usize>,
}

impl SweepRun {
    /// The run `out` of `sweep` (its file `file`, shard `shard`, fingerprint `fp`).
    pub fn of(
        file: &Path,
        sweep: &Sweep,
        shard: (usize, usize),
        out: &super::Outcome,
        fp: &super::Fingerprint,
    ) -> SweepRun {
        SweepRun {
            sweep: file.display().to_string(),
            description: sweep.spec.description.clone(),
            design: format!("{:?}", sweep.spec.design).to_lowercase(),
            points: sweep.points.len(),
            shard: format!("{}/{}", shard.0, shard.1),
            throws: out.throws,
            workers: out.workers,
            branching: sweep.no_branch.is_none(),
            no_branch_reason: sweep.no_branch.clone(),
            branch_time_s: out.branch.as_ref().map(|b| b.time),
            base_run_wall_s: out.branch.as_ref().map(|b| b.wall_s),
            wall_s: out.wall_s,
            wall_per_throw_s: out.wall_s / out.throws.max(1) as f64,
            origin: super::Origin::of(fp),
            resumed_throws: (out.resumed > 0).then_some(out.resumed),
        }
    }
}

/// A merge of shard tables, as `sweep.json` says it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Merged {
    pub merged: Vec<String>,
    pub throws: usize,
    /// Indices no shard had (a shard not run).
    pub missing_indices: Vec<usize>,
    /// The shards' common origin (none for tables from before sweeps recorded it).
    pub origin: Option<super::Origin>,
}

impl Summary {
    /// The summary of table `t`, made as `made` says.
    pub fn of(t: &Table, made: Made) -> Summary {
        let count = |x: Status| {
            t.column("status").map_or(0, |s| {
                t.rows
                    .iter()
                    .filter(|r| Status::from_name(&r[s]) == Some(x))
                    .count()
            })
        };
        Summary {
            made,
            best: best(t).map(|b| t.object(b)),
            ok: count(Status::Ok),
            no_throw: count(Status::NoThrow),
            failed: count(Status::Failed),
        }
    }
}

/// Writes the table (`sweep.csv`, always: merging, resuming and `optimize --grid` read it;
/// with `format` Parquet or both, `sweep.parquet` beside it), its summary (`sweep.json`) and
/// plots into `dir`; returns the plots.
pub fn write(
    dir: &Path,
    t: &Table,
    summary: &Summary,
    format: crate::run::Format,
) -> Result<Vec<PathBuf>, Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::output(format!("{}: {e}", dir.display())))?;
    write_table(&dir.join("sweep.csv"), t)?;
    if format.parquet() {
        cosim::parquet::write_cells(&dir.join("sweep.parquet"), &t.header, &t.rows)?;
    }
    let json = serde_json::to_string_pretty(summary)?;
    crate::output::write_atomic(&dir.join("sweep.json"), (json + "\n").as_bytes())?;
    crate::plots::sweep(dir, t).map_err(Error::output)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A throw's status and end in a sweep's row are the run's (`Status::of`), in the words
    /// summary.json writes; every result column has a cell, and a row reads back as written.
    #[test]
    fn a_rows_status_is_the_runs() {
        let row = |end: Result<&End, &str>, ok| Row::of(end, None, ok, 1.0, 2.0).cells();
        assert_eq!(
            row(Ok(&End::StopTime), Some(true))[..2],
            ["ok", "stop time reached"]
        );
        assert_eq!(row(Ok(&End::StopTime), Some(false))[0], "no-throw");
        let sunk = End::Condition("water.sunk became true".into());
        assert_eq!(row(Ok(&sunk), None)[..2], ["ok", "water.sunk became true"]);
        assert_eq!(
            row(Err("no FMU, here"), Some(true))[..2],
            ["failed", "no FMU; here"]
        );
        assert_eq!(row(Ok(&End::StopTime), None).len(), RESULT_COLUMNS.len());
        for s in [Status::Ok, Status::NoThrow, Status::Failed] {
            assert_eq!(Status::from_name(s.name()), Some(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
    }

    /// Every field goes out and comes back by its column's name, in whatever order the
    /// table holds the columns; a cell that is not a number where one belongs is refused.
    #[test]
    fn a_row_reads_back_by_name() {
        let r = Row {
            status: Status::NoThrow,
            end: "stop time reached".into(),
            skips: Some(3),
            distance_m: Some(2.5127585000684802),
            release_planned_mps: Some(3.9),
            release_achieved_mps: None,
            release_height_m: Some(0.549),
            throw_slip_m: Some(1.7e-4),
            first_impact_angle_deg: Some(39.8),
            first_attack_angle_deg: Some(-16.1),
            contacts: Some(4),
            plan_ok: Some(false),
            sim_s: 22.75,
            wall_s: 0.21,
        };
        assert_eq!(Row::from_cells(&r.cells()).unwrap(), r);
        // the columns reversed, with a factor among them
        let mut header: Vec<String> = RESULT_COLUMNS.iter().rev().map(|s| s.to_string()).collect();
        header.insert(3, "planner.release.speed".into());
        let mut cells: Vec<String> = header
            .iter()
            .map(|c| r.cell(c).unwrap_or("4".into()))
            .collect();
        let t = Table {
            header: header.clone(),
            rows: vec![cells.clone()],
        };
        assert_eq!(t.result(0).unwrap(), r);
        let k = header.iter().position(|c| c == "distance_m").unwrap();
        cells[k] = "far".into();
        let t = Table {
            header,
            rows: vec![cells],
        };
        let e = t.result(0).unwrap_err();
        assert!(e.message.contains("`distance_m` = `far`"), "{e}");
        assert!(r.cell("planner.release.speed").is_none());
    }

    fn table(indices: &[usize]) -> Table {
        Table {
            header: vec!["index".into(), "a".into()],
            rows: indices
                .iter()
                .map(|k| vec![k.to_string(), "1".into()])
                .collect(),
        }
    }

    #[test]
    fn shards_merge_in_index_order_and_report_gaps() {
        let (t, missing) = merge(&[table(&[1, 3]), table(&[0, 2])]).unwrap();
        let idx: Vec<&str> = t.rows.iter().map(|r| r[0].as_str()).collect();
        assert_eq!(idx, ["0", "1", "2", "3"]);
        assert!(missing.is_empty());
        let (_, missing) = merge(&[table(&[0, 3])]).unwrap();
        assert_eq!(missing, [1, 2]);
        assert!(merge(&[table(&[0, 1]), table(&[1])]).is_err());
        let mut other = table(&[5]);
        other.header[1] = "b".into();
        assert!(merge(&[table(&[0]), other]).is_err());
    }
}
