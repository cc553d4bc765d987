//! Test FMU: a time table read from the FMU's `resources/table.csv` (`t,y` rows, increasing
//! `t`), output `y(t)` by linear interpolation, held constant outside the table, plus an
//! `offset` parameter. It exists to exercise resource loading: it refuses to instantiate, with
//! a logged reason, when the resource folder or the table is missing or malformed.

use fmi2::model::{Causality::*, ModelInfo};
use fmi2::{Context, EventLog, Model, ModelError, Values};
use serde::{Deserialize, Serialize};

pub const VR_Y: u32 = 0;
pub const VR_OFFSET: u32 = 1;
pub const VR_ROWS: u32 = 2;

fmi2::export_fmu!(crate::Table);
fmi2::export_fmu3!(crate::Table);

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Table {
    t: Vec<f64>,
    y: Vec<f64>,
}

impl Table {
    /// Parses `t,y` rows; `#` starts a comment, a first non-numeric row is a header.
    pub fn parse(text: &str) -> Result<Table, String> {
        let (mut t, mut y) = (Vec::new(), Vec::new());
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let cols: Vec<&str> = line.split(',').map(str::trim).collect();
            let nums: Result<Vec<f64>, _> = cols.iter().map(|c| c.parse::<f64>()).collect();
            match nums {
                Ok(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => {
                    if t.last().is_some_and(|last| v[0] <= *last) {
                        return Err(format!("line {}: time {} does not increase", i + 1, v[0]));
                    }
                    t.push(v[0]);
                    y.push(v[1]);
                }
                _ if t.is_empty() && i == 0 => {} // header
                _ => return Err(format!("line {}: expected `t,y`, got `{line}`", i + 1)),
            }
        }
        if t.is_empty() {
            return Err("the table has no rows".into());
        }
        Ok(Table { t, y })
    }

    pub fn at(&self, time: f64) -> f64 {
        let i = self.t.partition_point(|x| *x <= time);
        if i == 0 {
            return self.y[0];
        }
        if i == self.t.len() {
            return self.y[i - 1];
        }
        let (t0, t1, y0, y1) = (self.t[i - 1], self.t[i], self.y[i - 1], self.y[i]);
        y0 + (y1 - y0) * (time - t0) / (t1 - t0)
    }
}

impl Model for Table {
    fn info() -> ModelInfo {
        let mut m = ModelInfo::new(
            "table",
            "Test FMU: y(t) interpolated from resources/table.csv",
        );
        m.default_stop = 2.0;
        m.default_step = 0.1;
        m.real(VR_Y, "y", Output, "1")
            .doc("Table value at the current time plus offset")
            .depends_on(&[]);
        m.real(VR_OFFSET, "offset", Parameter, "1")
            .start(0.0)
            .range(-1e9, 1e9)
            .tunable()
            .doc("Added to the table value");
        m.integer(VR_ROWS, "rows", Output)
            .doc("Rows read from the table")
            .depends_on(&[]);
        m.finish()
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let dir = ctx.require_resources()?;
        let path = dir.join("table.csv");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Table::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    fn exit_initialization(
        &mut self,
        _v: &Values,
        _t: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), String> {
        Ok(())
    }

    fn update_outputs(&self, v: &mut Values, t: f64) -> Result<(), String> {
        v.set_real(VR_Y, self.at(t) + v.real(VR_OFFSET));
        v.set_integer(VR_ROWS, self.t.len() as i32);
        Ok(())
    }

    fn do_step(
        &mut self,
        _v: &mut Values,
        _t: f64,
        _h: f64,
        _log: &mut dyn EventLog,
    ) -> Result<(), ModelError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_holds() {
        let t = Table::parse("t,y\n0,0\n1,2 # ramp\n\n2,2\n").unwrap();
        assert_eq!(t.at(-1.0), 0.0);
        assert_eq!(t.at(0.25), 0.5);
        assert_eq!(t.at(1.5), 2.0);
        assert_eq!(t.at(9.0), 2.0);
        let _ = Table::info();
    }

    #[test]
    fn refuses_bad_tables() {
        assert!(Table::parse("").is_err());
        assert!(
            Table::parse("0,1\n0,2")
                .unwrap_err()
                .contains("does not increase")
        );
        assert!(Table::parse("0,1\nx,2").unwrap_err().contains("line 2"));
    }
}
