//! Tables as Parquet (zstd-compressed, one row group), which pandas, polars and pyarrow read
//! as typed columns: a run's record (`time` then every recorded variable, Float64, NaN kept)
//! and a table of text cells (a sweep's), each column Int64 where every cell is an integer
//! or empty (null), Float64 where every cell is a number or empty, Boolean where every cell
//! is `true`, `false` or empty, Utf8 otherwise.
//!
//! Written with the `parquet` crate's column writers, not through its Arrow layer: the
//! columns here are plain `f64` and text, and the Arrow layer (arrow-array, -select, -cast,
//! -ipc) more than doubles the build (2 min 9 s against 58 s for a release build on this
//! project's 2-core machine), which the 20-minute CI budget pays for on every run. Files are
//! written whole or not at all: into a temporary beside the target, then renamed.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical, ZstdLevel};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::record::WriteError;

/// zstd's level for the tables: 3, zstd's own default.
const ZSTD_LEVEL: i32 = 3;

fn properties() -> Arc<WriterProperties> {
    let level = ZstdLevel::try_new(ZSTD_LEVEL).expect("zstd level 3 is valid");
    Arc::new(
        WriterProperties::builder()
            .set_compression(Compression::ZSTD(level))
            .set_created_by(format!("skipsim {}", env!("CARGO_PKG_VERSION")))
            .build(),
    )
}

fn column_type(
    name: &str,
    physical: Physical,
    optional: bool,
) -> parquet::errors::Result<Arc<Type>> {
    let text = physical == Physical::BYTE_ARRAY;
    let mut b = Type::primitive_type_builder(name, physical).with_repetition(if optional {
        Repetition::OPTIONAL
    } else {
        Repetition::REQUIRED
    });
    if text {
        b = b.with_logical_type(Some(LogicalType::String));
    }
    Ok(Arc::new(b.build()?))
}

/// A column of a table being written.
enum Column<'a> {
    /// Every row's value (NaN as it is).
    Numbers(Vec<f64>),
    /// Numbers with nulls (an empty cell).
    Optional(Vec<Option<f64>>),
    /// Integers with nulls (an index, a count).
    Integers(Vec<Option<i64>>),
    /// Booleans with nulls.
    Flags(Vec<Option<bool>>),
    Text(Vec<&'a str>),
}

fn write(path: &Path, names: &[String], columns: Vec<Column<'_>>) -> Result<(), WriteError> {
    crate::record::atomically(path, |tmp| {
        write_file(tmp, names, columns).map_err(|e| std::io::Error::other(e.to_string()))
    })
}

fn write_file(
    path: &Path,
    names: &[String],
    columns: Vec<Column<'_>>,
) -> parquet::errors::Result<()> {
    let fields = names
        .iter()
        .zip(&columns)
        .map(|(n, c)| match c {
            Column::Numbers(_) => column_type(n, Physical::DOUBLE, false),
            Column::Optional(_) => column_type(n, Physical::DOUBLE, true),
            Column::Integers(_) => column_type(n, Physical::INT64, true),
            Column::Flags(_) => column_type(n, Physical::BOOLEAN, true),
            Column::Text(_) => column_type(n, Physical::BYTE_ARRAY, false),
        })
        .collect::<parquet::errors::Result<Vec<_>>>()?;
    let schema = Arc::new(
        Type::group_type_builder("schema")
            .with_fields(fields)
            .build()?,
    );
    let file = File::create(path)?;
    let mut w = SerializedFileWriter::new(file, schema, properties())?;
    let mut group = w.next_row_group()?;
    for c in columns {
        let mut col = group
            .next_column()?
            .ok_or_else(|| parquet::errors::ParquetError::General("a column too many".into()))?;
        match c {
            Column::Numbers(v) => {
                col.typed::<DoubleType>().write_batch(&v, None, None)?;
            }
            Column::Optional(v) => {
                let levels: Vec<i16> = v.iter().map(|x| i16::from(x.is_some())).collect();
                let values: Vec<f64> = v.into_iter().flatten().collect();
                col.typed::<DoubleType>()
                    .write_batch(&values, Some(&levels), None)?;
            }
            Column::Integers(v) => {
                let levels: Vec<i16> = v.iter().map(|x| i16::from(x.is_some())).collect();
                let values: Vec<i64> = v.into_iter().flatten().collect();
                col.typed::<Int64Type>()
                    .write_batch(&values, Some(&levels), None)?;
            }
            Column::Flags(v) => {
                let levels: Vec<i16> = v.iter().map(|x| i16::from(x.is_some())).collect();
                let values: Vec<bool> = v.into_iter().flatten().collect();
                col.typed::<BoolType>()
                    .write_batch(&values, Some(&levels), None)?;
            }
            Column::Text(v) => {
                let values: Vec<ByteArray> = v.iter().map(|s| ByteArray::from(*s)).collect();
                col.typed::<ByteArrayType>()
                    .write_batch(&values, None, None)?;
            }
        }
        col.close()?;
    }
    group.close()?;
    let file = w.into_inner()?;
    file.sync_all()?;
    Ok(())
}

/// Writes a run's table as Parquet: `time`, then `names`, each a Float64 column of every row
/// (row-major `values`, `names.len()` per row), NaN as NaN.
pub fn write_record(
    path: &Path,
    names: &[String],
    times: &[f64],
    values: &[f64],
) -> Result<(), WriteError> {
    let m = names.len();
    let mut all = Vec::with_capacity(m + 1);
    all.push("time".to_string());
    all.extend(names.iter().cloned());
    let mut columns = Vec::with_capacity(m + 1);
    columns.push(Column::Numbers(times.to_vec()));
    for j in 0..m {
        columns.push(Column::Numbers(
            values.iter().skip(j).step_by(m.max(1)).copied().collect(),
        ));
    }
    write(path, &all, columns)
}

/// Writes a table of text cells as Parquet: a column whose every cell reads as an integer
/// (or is empty: null) is Int64, as a number Float64, one of `true`/`false` Boolean, any
/// other Utf8, with the cells as they are.
pub fn write_cells(path: &Path, header: &[String], rows: &[Vec<String>]) -> Result<(), WriteError> {
    let columns = (0..header.len())
        .map(|j| {
            // column j's cells read by `parse` (an empty cell: null), if every one reads
            fn typed<T>(
                rows: &[Vec<String>],
                j: usize,
                parse: impl Fn(&str) -> Option<T>,
            ) -> Option<Vec<Option<T>>> {
                rows.iter()
                    .map(|r| match r.get(j).map_or("", String::as_str) {
                        "" => Some(None),
                        s => parse(s).map(Some),
                    })
                    .collect()
            }
            if let Some(i) = typed(rows, j, |s| s.parse::<i64>().ok()) {
                Column::Integers(i)
            } else if let Some(v) = typed(rows, j, |s| s.parse::<f64>().ok()) {
                if v.iter().all(Option::is_some) {
                    Column::Numbers(v.into_iter().flatten().collect())
                } else {
                    Column::Optional(v)
                }
            } else if let Some(f) = typed(rows, j, |s| match s {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            }) {
                Column::Flags(f)
            } else {
                Column::Text(
                    rows.iter()
                        .map(|r| r.get(j).map_or("", String::as_str))
                        .collect(),
                )
            }
        })
        .collect();
    write(path, header, columns)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    fn read(path: &Path) -> (Vec<String>, Vec<Vec<Field>>) {
        let r = SerializedFileReader::new(File::open(path).unwrap()).unwrap();
        let names = r
            .metadata()
            .file_metadata()
            .schema()
            .get_fields()
            .iter()
            .map(|f| f.name().to_string())
            .collect();
        let rows = r
            .get_row_iter(None)
            .unwrap()
            .map(|row| {
                row.unwrap()
                    .get_column_iter()
                    .map(|(_, f)| f.clone())
                    .collect()
            })
            .collect();
        (names, rows)
    }

    #[test]
    fn a_record_reads_back_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.parquet");
        let names = vec!["a".to_string(), "b[1]".to_string()];
        let times = [0.0, 0.1, 0.30000000000000004];
        let values = [1.0, f64::NAN, -2.5e-300, 7.0, f64::MIN_POSITIVE, -0.0];
        write_record(&p, &names, &times, &values).unwrap();
        let (n, rows) = read(&p);
        assert_eq!(n, ["time", "a", "b[1]"]);
        assert_eq!(rows.len(), 3);
        for (i, row) in rows.iter().enumerate() {
            let got: Vec<u64> = row
                .iter()
                .map(|f| match f {
                    Field::Double(x) => x.to_bits(),
                    other => panic!("{other:?}"),
                })
                .collect();
            let want = [times[i], values[2 * i], values[2 * i + 1]].map(f64::to_bits);
            assert_eq!(got, want, "row {i}");
        }
        assert!(
            !dir.path().read_dir().unwrap().any(|e| e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".tmp"))
        );
    }

    #[test]
    fn cells_are_typed_by_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        let header = ["index", "status", "skips", "plan_ok"]
            .map(String::from)
            .to_vec();
        let rows = vec![
            ["0", "ok", "3", "true"].map(String::from).to_vec(),
            ["1", "no-throw", "", ""].map(String::from).to_vec(),
        ];
        write_cells(&p, &header, &rows).unwrap();
        let (n, got) = read(&p);
        assert_eq!(n, header);
        assert_eq!(
            got[0],
            [
                Field::Long(0),
                Field::Str("ok".into()),
                Field::Long(3),
                Field::Bool(true)
            ]
        );
        assert_eq!(
            got[1],
            [
                Field::Long(1),
                Field::Str("no-throw".into()),
                Field::Null,
                Field::Null
            ]
        );
    }

    #[test]
    fn an_unwritable_path_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("missing/r.parquet");
        let e = write_record(&p, &[], &[0.0], &[]).unwrap_err().to_string();
        assert!(e.contains("missing/r.parquet"), "{e}");
    }
}
