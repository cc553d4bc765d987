//! A sweep's table: one row per throw (`RESULT_COLUMNS` after the factors), written and
//! read as CSV, merged from shards, its best throw, and the files a sweep writes.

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

/// One throw's result row (values as written): from how its run ended, or why it could not
/// run (`Err`).
pub(super) fn result_row(
    summary_end: Result<&End, &str>,
    report: Option<&crate::report::Rockskip>,
    plan_ok: Option<bool>,
    sim_s: f64,
    wall_s: f64,
) -> Vec<String> {
    let (status, end) = match summary_end {
        Ok(end) => Status::of(end, plan_ok),
        Err(e) => (Status::Failed, e.to_string()),
    };
    // numbers as JSON wrote them (a NaN, which JSON has not, as an empty cell)
    let cell = |x: Option<f64>| {
        x.filter(|x| x.is_finite())
            .map_or(String::new(), |x| format!("{x}"))
    };
    let f = |k: fn(&crate::report::Rockskip) -> Option<f64>| cell(report.and_then(k));
    let contacts = report.and_then(|r| r.contacts.as_deref());
    let first = contacts.and_then(<[_]>::first);
    let fc = |k: fn(&crate::report::Contact) -> f64| cell(first.map(k));
    let contacts = contacts.map_or(String::new(), |c| c.len().to_string());
    vec![
        status.name().to_string(),
        end.replace([',', '\n'], ";"),
        report
            .and_then(|r| r.skips)
            .map_or(String::new(), |s| s.to_string()),
        f(|r| r.distance_m),
        f(|r| r.release_planned_mps),
        f(|r| r.release_achieved_mps),
        f(|r| r.release_height_m),
        f(|r| r.throw_slip_m),
        fc(|c| c.impact_angle_deg),
        fc(|c| c.attack_angle_deg),
        contacts,
        plan_ok.map_or(String::new(), |b| b.to_string()),
        format!("{sim_s}"),
        format!("{wall_s}"),
    ]
}

/// A finished sweep (or shard).
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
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
pub fn write_table(path: &Path, t: &Table) -> Result<(), String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&t.header).map_err(|e| e.to_string())?;
    for r in &t.rows {
        w.write_record(r).map_err(|e| e.to_string())?;
    }
    let text = w.into_inner().map_err(|e| e.to_string())?;
    crate::output::write_atomic(path, &text)
}

/// Reads a sweep table.
pub fn read_table(path: &Path) -> Result<Table, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let header: Vec<String> = r
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.first().map(String::as_str) != Some("index") {
        return Err(format!(
            "{}: not a sweep table (no index column)",
            path.display()
        ));
    }
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    Ok(Table { header, rows })
}

/// Joins shard tables: the same columns, no index twice; sorted by index. Missing indices
/// (a shard not run) are reported, not invented.
pub fn merge(tables: &[Table]) -> Result<(Table, Vec<usize>), String> {
    let first = tables.first().ok_or("no tables to merge")?;
    let mut rows: Vec<(usize, Vec<String>)> = Vec::new();
    for (i, t) in tables.iter().enumerate() {
        if t.header != first.header {
            return Err(format!(
                "table {} has other columns than table 1: {:?} vs {:?}",
                i + 1,
                t.header,
                first.header
            ));
        }
        for r in &t.rows {
            let k: usize = r[0]
                .parse()
                .map_err(|_| format!("table {}: bad index `{}`", i + 1, r[0]))?;
            if k >= super::MAX_POINTS {
                return Err(format!(
                    "table {}: index {k} is beyond any sweep's (at most {} points)",
                    i + 1,
                    super::MAX_POINTS
                ));
            }
            rows.push((k, r.clone()));
        }
    }
    if rows.is_empty() {
        return Err("the tables have no throws (a header only): nothing to merge".into());
    }
    rows.sort_by_key(|r| r.0);
    for w in rows.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(format!(
                "index {} appears twice (overlapping shards)",
                w[0].0
            ));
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

/// Writes the table, its JSON summary and plots into `dir`. `info` gets the best throw and
/// the counts per status added, as written to `sweep.json`.
pub fn write(dir: &Path, t: &Table, info: &mut serde_json::Value) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    write_table(&dir.join("sweep.csv"), t)?;
    if let Some(b) = best(t) {
        let obj: serde_json::Map<String, serde_json::Value> = t
            .header
            .iter()
            .zip(&t.rows[b])
            .map(|(h, v)| (h.clone(), serde_json::json!(v)))
            .collect();
        info["best"] = serde_json::Value::Object(obj);
    }
    let status = t.column("status");
    if let Some(s) = status {
        let count = |x: Status| {
            t.rows
                .iter()
                .filter(|r| Status::from_name(&r[s]) == Some(x))
                .count()
        };
        info["ok"] = serde_json::json!(count(Status::Ok));
        info["no_throw"] = serde_json::json!(count(Status::NoThrow));
        info["failed"] = serde_json::json!(count(Status::Failed));
    }
    let json = serde_json::to_string_pretty(info).map_err(|e| e.to_string())?;
    crate::output::write_atomic(&dir.join("sweep.json"), (json + "\n").as_bytes())?;
    crate::plots::sweep(dir, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A throw's status and end in a sweep's row are the run's (`Status::of`), in the words
    /// summary.json writes; every row has the result columns.
    #[test]
    fn a_rows_status_is_the_runs() {
        let row = |end: Result<&End, &str>, ok| result_row(end, None, ok, 1.0, 2.0);
        assert_eq!(
            row(Ok(&End::StopTime), Some(true))[..2],
            ["ok", "stop time reached"]
        );
        assert_eq!(row(Ok(&End::StopTime), Some(false))[0], "no-throw");
        let sunk = End::Condition("water.sunk became true".into());
        assert_eq!(row(Ok(&sunk), None)[..2], ["ok", "water.sunk became true"]);
        assert_eq!(row(Err("no FMU"), Some(true))[..2], ["failed", "no FMU"]);
        assert_eq!(row(Ok(&End::StopTime), None).len(), RESULT_COLUMNS.len());
        for s in [Status::Ok, Status::NoThrow, Status::Failed] {
            assert_eq!(Status::from_name(s.name()), Some(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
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
