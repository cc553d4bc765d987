//! A sweep's design: its factors (levels, ranges, units), the grid or random points they
//! span, and the shards that split them.

use crate::error::Error;
use cosim::ssp::Value;
use cosim::system::System;
use rand::{Rng, SeedableRng};
use serde::Deserialize;

use crate::run;

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Design {
    #[default]
    Grid,
    Random,
}

/// A factor with its levels in the variable's own unit: a range's `unit`, and levels written
/// as quantities (`"15 deg"`) of a Real variable, converted through the FMU's unit
/// definitions (so the table, its plots and the sweep's hash see SI numbers). The launcher's
/// factors carry their unit in their names (`launch.attack_deg`).
pub(super) fn in_own_unit(sys: &System, name: &str, f: Factor) -> Result<Factor, Error> {
    if name.starts_with("launch.") {
        if let Factor::Range { unit: Some(u), .. } = &f {
            return Err(Error::scenario(format!(
                "factor `{name}`: the launcher's factors are in the units their names say, not `{u}`"
            )));
        }
        return Ok(f);
    }
    // the variable: `component.variable`, or a shared quantity's first holder
    let Some(var) = sys.holders(name).ok().and_then(|h| h.into_iter().next()) else {
        return Ok(f); // named in the check below
    };
    let md = sys.components[var.component].description();
    let unit = var.unit.as_deref();
    let at = |e: &dyn std::fmt::Display| Error::scenario(format!("factor `{name}`: {e}"));
    Ok(match f {
        Factor::Range {
            min,
            max,
            levels,
            unit: Some(u),
        } => Factor::Range {
            min: cosim::system::from_display(md, unit, min, &u).map_err(|e| at(&e))?,
            max: cosim::system::from_display(md, unit, max, &u).map_err(|e| at(&e))?,
            levels,
            unit: None,
        },
        Factor::Levels(l) if var.ty == cosim::system::VarType::Real => Factor::Levels(
            l.into_iter()
                .map(|v| match v {
                    Value::String(s) => cosim::system::quantity(md, unit, &s)
                        .map(Value::Real)
                        .map_err(|e| at(&format!("\"{s}\": {e}"))),
                    other => Ok(other),
                })
                .collect::<Result<_, _>>()?,
        ),
        other => other,
    })
}

/// One factor's levels or range.
#[derive(Debug, Clone)]
pub enum Factor {
    Levels(Vec<Value>),
    Range {
        min: f64,
        max: f64,
        levels: Option<usize>,
        /// The unit `min` and `max` are written in (`unit = "deg"`), converted to the
        /// variable's own when the sweep is loaded.
        unit: Option<String>,
    },
}

pub(super) fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

pub(super) fn factor(name: &str, v: &toml::Value) -> Result<Factor, Error> {
    match v {
        toml::Value::Array(a) if !a.is_empty() => {
            let levels: Vec<Value> = a
                .iter()
                .map(|x| run::toml_value(name, x))
                .collect::<Result<_, _>>()
                .map_err(Error::scenario)?;
            if let Some(x) = levels
                .iter()
                .find(|v| matches!(v, Value::Real(x) if !x.is_finite()))
            {
                return Err(Error::scenario(format!(
                    "factor `{name}`: level {x} is not a finite number"
                )));
            }
            Ok(Factor::Levels(levels))
        }
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["min", "max", "levels", "unit"].contains(&k.as_str()) {
                    return Err(Error::scenario(format!(
                        "factor `{name}`: unknown key `{k}` (expected min, max, levels, unit)"
                    )));
                }
            }
            let get = |k: &str| {
                t.get(k).and_then(number).ok_or_else(|| {
                    Error::scenario(format!("factor `{name}`: `{k}` must be a number"))
                })
            };
            let (min, max) = (get("min")?, get("max")?);
            if !(min.is_finite() && max.is_finite() && min <= max) {
                return Err(Error::scenario(format!(
                    "factor `{name}`: min {}, max {}: expected finite numbers with min <= max",
                    fmi2::model::number(min),
                    fmi2::model::number(max)
                )));
            }
            let levels = match t.get("levels") {
                Some(toml::Value::Integer(n)) if *n >= 1 => Some(*n as usize),
                Some(other) => {
                    return Err(Error::scenario(format!(
                        "factor `{name}`: levels must be a positive integer, not {other}"
                    )));
                }
                None => None,
            };
            let unit = match t.get("unit") {
                Some(toml::Value::String(u)) => Some(u.clone()),
                Some(other) => {
                    return Err(Error::scenario(format!(
                        "factor `{name}`: unit must be a string (\"deg\"), not {other}"
                    )));
                }
                None => None,
            };
            Ok(Factor::Range {
                min,
                max,
                levels,
                unit,
            })
        }
        other => Err(Error::scenario(format!(
            "factor `{name}`: expected a non-empty list of levels or {{ min, max, levels }}, got {other}"
        ))),
    }
}

pub(super) fn grid_levels(name: &str, f: &Factor) -> Result<Vec<Value>, Error> {
    match f {
        Factor::Levels(l) => Ok(l.clone()),
        Factor::Range {
            min, max, levels, ..
        } => {
            let n = levels
                .ok_or_else(|| {
                    format!("factor `{name}`: a grid needs `levels` for a range (or a list)")
                })
                .map_err(Error::scenario)?;
            Ok((0..n)
                .map(|i| {
                    let s = if n == 1 {
                        0.5
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    Value::Real(min + s * (max - min))
                })
                .collect())
        }
    }
}

/// The points of a design: one value per factor (in `names` order).
/// The most points a design may have (one shard's table and journal hold them in memory;
/// split a larger study into sweeps).
pub const MAX_POINTS: usize = 10_000_000;

fn too_many(count: f64) -> Error {
    Error::scenario(format!(
        "the design has {count:.3e} points: at most {MAX_POINTS} per sweep (a larger study is \
         several sweeps, each sharded as it needs)"
    ))
}

pub fn design_points(
    names: &[String],
    factors: &[Factor],
    design: Design,
    samples: usize,
    seed: u64,
) -> Result<Vec<Vec<Value>>, Error> {
    match design {
        Design::Grid => {
            // counted before anything is allocated
            let count: f64 = names
                .iter()
                .zip(factors)
                .map(|(_, f)| match f {
                    Factor::Levels(l) => l.len() as f64,
                    Factor::Range { levels, .. } => levels.unwrap_or(1) as f64,
                })
                .product();
            if count > MAX_POINTS as f64 {
                return Err(too_many(count));
            }
            let levels: Vec<Vec<Value>> = names
                .iter()
                .zip(factors)
                .map(|(n, f)| grid_levels(n, f))
                .collect::<Result<_, _>>()?;
            let mut points = vec![Vec::new()];
            for l in &levels {
                let mut next = Vec::with_capacity(points.len() * l.len());
                for p in &points {
                    for x in l {
                        let mut q = p.clone();
                        q.push(x.clone());
                        next.push(q);
                    }
                }
                points = next;
            }
            Ok(points)
        }
        Design::Random => {
            if samples > MAX_POINTS {
                return Err(too_many(samples as f64));
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            Ok((0..samples)
                .map(|_| {
                    factors
                        .iter()
                        .map(|f| match f {
                            Factor::Levels(l) => l[rng.random_range(0..l.len())].clone(),
                            Factor::Range { min, max, .. } => {
                                Value::Real(min + (max - min) * rng.random::<f64>())
                            }
                        })
                        .collect()
                })
                .collect())
        }
    }
}

/// Parses `i/n` (1-based).
pub fn parse_shard(s: &str) -> Result<(usize, usize), Error> {
    let bad = || Error::scenario(format!("--shard `{s}`: expected i/n with 1 <= i <= n"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if i == 0 || n == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factors(t: &str) -> (Vec<String>, Vec<Factor>) {
        let table: toml::Table = toml::from_str(t).unwrap();
        let names = table.keys().cloned().collect();
        let f = table.iter().map(|(k, v)| factor(k, v).unwrap()).collect();
        (names, f)
    }

    #[test]
    fn a_grid_is_every_combination() {
        let (n, f) =
            factors("a = [1.0, 2.0]\nb = { min = 0.0, max = 1.0, levels = 3 }\nc = [\"x\"]");
        let p = design_points(&n, &f, Design::Grid, 0, 0).unwrap();
        assert_eq!(p.len(), 6);
        assert_eq!(
            p[0],
            vec![
                Value::Real(1.0),
                Value::Real(0.0),
                Value::String("x".into())
            ]
        );
        assert_eq!(
            p[5],
            vec![
                Value::Real(2.0),
                Value::Real(1.0),
                Value::String("x".into())
            ]
        );
        assert_eq!(p[1][1], Value::Real(0.5));
        // a range without levels has no grid
        let (n, f) = factors("b = { min = 0.0, max = 1.0 }");
        assert!(design_points(&n, &f, Design::Grid, 0, 0).is_err());
    }

    #[test]
    fn a_random_design_is_reproducible_and_inside_its_ranges() {
        let (n, f) = factors("a = { min = 2.0, max = 3.0 }\nb = [1, 2, 3]");
        let p = design_points(&n, &f, Design::Random, 500, 7).unwrap();
        assert_eq!(p, design_points(&n, &f, Design::Random, 500, 7).unwrap());
        assert_ne!(p, design_points(&n, &f, Design::Random, 500, 8).unwrap());
        let mut seen = [false; 3];
        for q in &p {
            let Value::Real(a) = q[0] else { panic!() };
            assert!((2.0..=3.0).contains(&a));
            let Value::Integer(b) = q[1] else { panic!() };
            seen[(b - 1) as usize] = true;
        }
        assert!(seen.iter().all(|s| *s));
    }

    #[test]
    fn bad_factors_and_shards_are_refused() {
        let t: toml::Table =
            toml::from_str("a = { min = 3.0, max = 1.0 }\nb = []\nc = { lo = 1 }").unwrap();
        for (k, v) in &t {
            assert!(factor(k, v).is_err(), "{k}");
        }
        assert_eq!(parse_shard("2/3").unwrap(), (2, 3));
        for bad in ["0/2", "3/2", "x", "1/0", "1-2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
