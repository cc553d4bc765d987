//! What a model crate writes: its variable table ([`ModelInfo`]), the value store the glue keeps
//! for it ([`Values`]) and the safe [`Model`] trait the export glue drives.
//!
//! The variable table is the one source of truth: the glue checks every get/set against it
//! (type, causality, variability, range), the packager writes `modelDescription.xml` from it,
//! and the GUID is a hash of it, so a changed table cannot keep an old GUID.

use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;

use serde::{Deserialize, Serialize, de::DeserializeOwned};

use crate::description as md;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// The type of a variable with its type-specific attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    Real {
        unit: String,
        start: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
    },
    Integer {
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
    String {
        start: Option<String>,
    },
    /// Set and read with fmi2Set/GetInteger; `type_name` names an [`EnumType`].
    Enumeration {
        type_name: String,
        start: Option<i32>,
    },
}

impl Kind {
    pub fn type_name(&self) -> &'static str {
        match self {
            Kind::Real { .. } => "Real",
            Kind::Integer { .. } => "Integer",
            Kind::Boolean { .. } => "Boolean",
            Kind::String { .. } => "String",
            Kind::Enumeration { .. } => "Enumeration",
        }
    }
    fn has_start(&self) -> bool {
        match self {
            Kind::Real { start, .. } => start.is_some(),
            Kind::Integer { start, .. } => start.is_some(),
            Kind::Boolean { start } => start.is_some(),
            Kind::String { start } => start.is_some(),
            Kind::Enumeration { start, .. } => start.is_some(),
        }
    }
}

/// How an output depends on the inputs at the same time instant (ModelStructure/Outputs).
#[derive(Debug, Clone, PartialEq)]
pub enum Dependencies {
    /// Depends on every input (also written out explicitly).
    AllInputs,
    /// Depends on these inputs (value references) only; empty means no direct feedthrough.
    On(Vec<u32>),
}

/// One scalar variable of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub vr: u32,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub kind: Kind,
    pub dependencies: Dependencies,
    /// As an initial unknown (ModelStructure/InitialUnknowns): the knowns its value at the
    /// end of initialisation depends on (inputs and parameters, value references); `None`:
    /// every known.
    pub initial_dependencies: Option<Vec<u32>>,
}

impl Variable {
    /// Sets the start value (`f64` for Real, `i32` for Integer/Enumeration, `bool`, `&str`).
    pub fn start(&mut self, v: impl Into<StartValue>) -> &mut Self {
        let v = v.into();
        match (&mut self.kind, v) {
            (Kind::Real { start, .. }, StartValue::Real(x)) => *start = Some(x),
            (Kind::Real { start, .. }, StartValue::Integer(x)) => *start = Some(f64::from(x)),
            (Kind::Integer { start, .. }, StartValue::Integer(x)) => *start = Some(x),
            (Kind::Enumeration { start, .. }, StartValue::Integer(x)) => *start = Some(x),
            (Kind::Boolean { start }, StartValue::Boolean(x)) => *start = Some(x),
            (Kind::String { start }, StartValue::String(x)) => *start = Some(x),
            (k, v) => panic!(
                "variable `{}`: start value {v:?} does not fit type {}",
                self.name,
                k.type_name()
            ),
        }
        if self.initial.is_none() || self.initial == Some(Initial::Calculated) {
            self.initial = match self.causality {
                Causality::Input => None,
                _ => Some(Initial::Exact),
            };
        }
        self
    }

    /// Sets the accepted range of a Real variable; the glue refuses values outside it.
    pub fn range(&mut self, lo: f64, hi: f64) -> &mut Self {
        match &mut self.kind {
            Kind::Real { min, max, .. } => {
                *min = Some(lo);
                *max = Some(hi);
            }
            k => panic!("variable `{}`: range() on a {}", self.name, k.type_name()),
        }
        self
    }

    /// Sets the accepted range of an Integer variable.
    pub fn int_range(&mut self, lo: i32, hi: i32) -> &mut Self {
        match &mut self.kind {
            Kind::Integer { min, max, .. } => {
                *min = Some(lo);
                *max = Some(hi);
            }
            k => panic!(
                "variable `{}`: int_range() on a {}",
                self.name,
                k.type_name()
            ),
        }
        self
    }

    /// Documents the variable (the `description` attribute).
    pub fn doc(&mut self, text: &str) -> &mut Self {
        self.description = text.to_string();
        self
    }

    /// A parameter that may also be changed between communication steps.
    pub fn tunable(&mut self) -> &mut Self {
        assert!(
            matches!(
                self.causality,
                Causality::Parameter | Causality::CalculatedParameter
            ),
            "variable `{}`: only parameters are tunable",
            self.name
        );
        self.variability = Variability::Tunable;
        self
    }

    /// Outputs only: the inputs (value references) this output depends on directly.
    pub fn depends_on(&mut self, inputs: &[u32]) -> &mut Self {
        assert_eq!(self.causality, Causality::Output, "`{}`", self.name);
        self.dependencies = Dependencies::On(inputs.to_vec());
        self
    }

    /// Outputs only: the inputs and parameters (value references) the value at the end of
    /// initialisation depends on (ModelStructure/InitialUnknowns; without it, every known).
    pub fn initially_depends_on(&mut self, knowns: &[u32]) -> &mut Self {
        assert_eq!(self.causality, Causality::Output, "`{}`", self.name);
        self.initial_dependencies = Some(knowns.to_vec());
        self
    }

    /// Whether fmi2Set* may change this variable in the given glue mode.
    pub(crate) fn settable_in(&self, mode: crate::export::Mode) -> Result<(), String> {
        use crate::export::Mode;
        let ok = match (self.causality, self.variability) {
            (_, Variability::Constant) => false,
            (Causality::Parameter, Variability::Fixed) => {
                matches!(mode, Mode::Instantiated | Mode::InitializationMode)
            }
            (Causality::Parameter, Variability::Tunable) => matches!(
                mode,
                Mode::Instantiated | Mode::InitializationMode | Mode::StepComplete
            ),
            (Causality::Input, _) => matches!(
                mode,
                Mode::Instantiated | Mode::InitializationMode | Mode::StepComplete
            ),
            (Causality::Output | Causality::Local, _) => {
                matches!(self.initial, Some(Initial::Exact | Initial::Approx))
                    && mode == Mode::Instantiated
            }
            (Causality::CalculatedParameter, _) | (Causality::Parameter, _) => false,
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "`{}` ({} {}) cannot be set in state {}",
                self.name,
                self.variability.as_str(),
                self.causality.as_str(),
                mode.name()
            ))
        }
    }
}

/// A start value as given to [`Variable::start`].
#[derive(Debug, Clone, PartialEq)]
pub enum StartValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}
impl From<f64> for StartValue {
    fn from(x: f64) -> Self {
        StartValue::Real(x)
    }
}
impl From<i32> for StartValue {
    fn from(x: i32) -> Self {
        StartValue::Integer(x)
    }
}
impl From<bool> for StartValue {
    fn from(x: bool) -> Self {
        StartValue::Boolean(x)
    }
}
impl From<&str> for StartValue {
    fn from(x: &str) -> Self {
        StartValue::String(x.to_string())
    }
}

/// An enumeration type (TypeDefinitions/SimpleType/Enumeration); items are numbered from 1.
#[derive(Debug, Clone, PartialEq)]
pub struct EnumType {
    pub name: String,
    pub description: String,
    /// (name, description); item i has value i + 1.
    pub items: Vec<(String, String)>,
}

impl EnumType {
    pub fn value_of(&self, item: &str) -> Option<i32> {
        self.items
            .iter()
            .position(|(n, _)| n == item)
            .map(|i| i as i32 + 1)
    }
    pub fn name_of(&self, value: i32) -> Option<&str> {
        usize::try_from(value - 1)
            .ok()
            .and_then(|i| self.items.get(i))
            .map(|(n, _)| n.as_str())
    }
}

/// SI base-unit exponents `[kg, m, s, A, K, mol, cd, rad]` of the units this project uses.
/// An FMU may only use units listed here; a unit test of every model checks its table.
pub fn si_unit(name: &str) -> Option<[i32; 8]> {
    Some(match name {
        "1" => [0, 0, 0, 0, 0, 0, 0, 0],
        "m" => [0, 1, 0, 0, 0, 0, 0, 0],
        "m2" => [0, 2, 0, 0, 0, 0, 0, 0],
        "m2/s" => [0, 2, -1, 0, 0, 0, 0, 0],
        "s" => [0, 0, 1, 0, 0, 0, 0, 0],
        "1/s" => [0, 0, -1, 0, 0, 0, 0, 0],
        "kg" => [1, 0, 0, 0, 0, 0, 0, 0],
        "rad" => [0, 0, 0, 0, 0, 0, 0, 1],
        "m/s" => [0, 1, -1, 0, 0, 0, 0, 0],
        "m/s2" => [0, 1, -2, 0, 0, 0, 0, 0],
        "rad/s" => [0, 0, -1, 0, 0, 0, 0, 1],
        "rad/s2" => [0, 0, -2, 0, 0, 0, 0, 1],
        "N" => [1, 1, -2, 0, 0, 0, 0, 0],
        "N.m" => [1, 2, -2, 0, 0, 0, 0, 0],
        "N.s/m" => [1, 0, -1, 0, 0, 0, 0, 0],
        "N/m" => [1, 0, -2, 0, 0, 0, 0, 0],
        "N.m/rad" => [1, 2, -2, 0, 0, 0, 0, -1],
        "N.m.s/rad" => [1, 2, -1, 0, 0, 0, 0, -1],
        "kg/m3" => [1, -3, 0, 0, 0, 0, 0, 0],
        "kg.m2" => [1, 2, 0, 0, 0, 0, 0, 0],
        _ => return None,
    })
}

/// Capabilities and identity of a model, plus its variable table.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    pub model_name: String,
    /// Also the name of the shared library inside the FMU.
    pub model_identifier: String,
    pub description: String,
    pub version: String,
    pub author: String,
    pub license: String,
    pub variables: Vec<Variable>,
    pub enum_types: Vec<EnumType>,
    pub default_step: f64,
    pub default_stop: f64,
    /// vr -> position in `variables` (filled by [`ModelInfo::finish`]).
    index: Vec<Option<usize>>,
}

/// The log categories every FMU of this project declares.
pub const LOG_CATEGORIES: [(&str, &str); 6] = [
    ("logEvents", "Model events: contacts, skips, phase changes"),
    ("logStatusWarning", "Calls that returned fmi2Warning"),
    ("logStatusDiscard", "Calls that returned fmi2Discard"),
    ("logStatusError", "Refused calls and failures (fmi2Error)"),
    ("logStatusFatal", "Internal errors (fmi2Fatal)"),
    ("logAll", "Everything"),
];

impl ModelInfo {
    pub fn new(model_identifier: &str, description: &str) -> Self {
        ModelInfo {
            model_name: model_identifier.to_string(),
            model_identifier: model_identifier.to_string(),
            description: description.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            author: "skipsim developers".to_string(),
            license: "MIT OR Apache-2.0".to_string(),
            variables: Vec::new(),
            enum_types: Vec::new(),
            default_step: 1e-3,
            default_stop: 1.0,
            index: Vec::new(),
        }
    }

    fn push(&mut self, vr: u32, name: &str, causality: Causality, kind: Kind) -> &mut Variable {
        let discrete = !matches!(kind, Kind::Real { .. });
        let (variability, initial) = match causality {
            Causality::Parameter => (Variability::Fixed, Some(Initial::Exact)),
            Causality::CalculatedParameter => (Variability::Fixed, Some(Initial::Calculated)),
            Causality::Input if discrete => (Variability::Discrete, None),
            Causality::Input => (Variability::Continuous, None),
            _ if discrete => (Variability::Discrete, Some(Initial::Calculated)),
            _ => (Variability::Continuous, Some(Initial::Calculated)),
        };
        self.variables.push(Variable {
            name: name.to_string(),
            vr,
            description: String::new(),
            causality,
            variability,
            initial,
            kind,
            dependencies: Dependencies::AllInputs,
            initial_dependencies: None,
        });
        self.variables.last_mut().expect("just pushed")
    }

    /// Adds a Real variable with its unit (one of [`si_unit`]'s names).
    pub fn real(&mut self, vr: u32, name: &str, causality: Causality, unit: &str) -> &mut Variable {
        let kind = Kind::Real {
            unit: unit.to_string(),
            start: None,
            min: None,
            max: None,
        };
        self.push(vr, name, causality, kind)
    }

    /// Adds `name[1]..name[n]` with value references `vr..vr+n`, each configured by `f(i, var)`
    /// (i 0-based).
    pub fn real_array(
        &mut self,
        vr: u32,
        name: &str,
        n: usize,
        causality: Causality,
        unit: &str,
        mut f: impl FnMut(usize, &mut Variable),
    ) {
        for i in 0..n {
            let v = self.real(
                vr + i as u32,
                &format!("{name}[{}]", i + 1),
                causality,
                unit,
            );
            f(i, v);
        }
    }

    pub fn integer(&mut self, vr: u32, name: &str, causality: Causality) -> &mut Variable {
        let kind = Kind::Integer {
            start: None,
            min: None,
            max: None,
        };
        self.push(vr, name, causality, kind)
    }

    pub fn boolean(&mut self, vr: u32, name: &str, causality: Causality) -> &mut Variable {
        self.push(vr, name, causality, Kind::Boolean { start: None })
    }

    pub fn string(&mut self, vr: u32, name: &str, causality: Causality) -> &mut Variable {
        self.push(vr, name, causality, Kind::String { start: None })
    }

    /// Declares an enumeration type; items get the values 1, 2, ...
    pub fn enum_type(&mut self, name: &str, description: &str, items: &[(&str, &str)]) {
        self.enum_types.push(EnumType {
            name: name.to_string(),
            description: description.to_string(),
            items: items
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect(),
        });
    }

    pub fn enumeration(
        &mut self,
        vr: u32,
        name: &str,
        causality: Causality,
        type_name: &str,
    ) -> &mut Variable {
        let kind = Kind::Enumeration {
            type_name: type_name.to_string(),
            start: None,
        };
        self.push(vr, name, causality, kind)
    }

    /// Checks the table (unique names and value references, units known, enumerations
    /// declared, start values present and inside their ranges, dependencies naming inputs) and
    /// builds the vr index. Panics on a malformed table: that is a bug in the model crate, and
    /// each model's unit tests call `info()`.
    pub fn finish(mut self) -> Self {
        let mut names = BTreeSet::new();
        let max_vr = self.variables.iter().map(|v| v.vr).max().unwrap_or(0) as usize;
        let mut index = vec![None; max_vr + 1];
        for (i, v) in self.variables.iter().enumerate() {
            assert!(names.insert(v.name.clone()), "duplicate name `{}`", v.name);
            assert!(
                index[v.vr as usize].is_none(),
                "duplicate value reference {} (`{}`)",
                v.vr,
                v.name
            );
            index[v.vr as usize] = Some(i);
            assert!(
                !v.description.is_empty(),
                "variable `{}` is undocumented",
                v.name
            );
            let needs_start = v.causality == Causality::Input
                || matches!(v.initial, Some(Initial::Exact | Initial::Approx));
            assert!(
                !needs_start || v.kind.has_start(),
                "`{}` needs a start value",
                v.name
            );
            match &v.kind {
                Kind::Real {
                    unit,
                    start,
                    min,
                    max,
                } => {
                    assert!(
                        si_unit(unit).is_some(),
                        "`{}`: unknown unit `{unit}`",
                        v.name
                    );
                    if let (Some(s), Some(lo), Some(hi)) = (start, min, max) {
                        assert!(lo <= s && s <= hi, "`{}`: start outside range", v.name);
                    }
                }
                Kind::Integer {
                    start: Some(s),
                    min: Some(lo),
                    max: Some(hi),
                } => assert!(lo <= s && s <= hi, "`{}`: start outside range", v.name),
                Kind::Enumeration { type_name, start } => {
                    let t = self
                        .enum_types
                        .iter()
                        .find(|t| &t.name == type_name)
                        .unwrap_or_else(|| panic!("`{}`: undeclared enum {type_name}", v.name));
                    if let Some(s) = start {
                        assert!(t.name_of(*s).is_some(), "`{}`: bad enum start", v.name);
                    }
                }
                _ => {}
            }
        }
        self.index = index;
        // every dependency names a known of its kind: an input for an output at a step, an
        // input or a parameter for an initial unknown
        for v in &self.variables {
            let at_step = match &v.dependencies {
                Dependencies::On(deps) => deps.as_slice(),
                Dependencies::AllInputs => &[],
            };
            for (deps, knowns, what) in [
                (at_step, &[Causality::Input][..], "an input"),
                (
                    v.initial_dependencies.as_deref().unwrap_or_default(),
                    &[Causality::Input, Causality::Parameter][..],
                    "an input or a parameter",
                ),
            ] {
                for d in deps {
                    let dv = self
                        .by_vr(*d)
                        .unwrap_or_else(|| panic!("`{}`: no variable {d} to depend on", v.name));
                    assert!(
                        knowns.contains(&dv.causality),
                        "`{}` depends on `{}`, which is not {what}",
                        v.name,
                        dv.name
                    );
                }
            }
        }
        self
    }

    /// The variable with this value reference.
    pub fn by_vr(&self, vr: u32) -> Option<&Variable> {
        let i = (*self.index.get(vr as usize)?)?;
        Some(&self.variables[i])
    }

    /// The variable with this name.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// A value against its variable's declared range (finite reals, integer bounds,
    /// enumeration items), as the FMUs check what they are set and restore, in the words
    /// they log; the CLI checks its options with it too.
    pub fn check_value(&self, v: &Variable, value: &Value) -> Result<(), String> {
        match (&v.kind, value) {
            (Kind::Real { min, max, unit, .. }, Value::Real(x)) => {
                if !x.is_finite() {
                    return Err(format!(
                        "`{}` = {} refused: not a finite number",
                        v.name,
                        number(*x)
                    ));
                }
                if min.is_some_and(|lo| *x < lo) || max.is_some_and(|hi| *x > hi) {
                    return Err(format!(
                        "`{}` = {} {unit} refused: outside its range [{}, {}] {unit}",
                        v.name,
                        number(*x),
                        min.map_or("-inf".into(), number),
                        max.map_or("inf".into(), number),
                    ));
                }
            }
            (Kind::Integer { min, max, .. }, Value::Integer(x))
                if min.is_some_and(|lo| *x < lo) || max.is_some_and(|hi| *x > hi) =>
            {
                return Err(format!(
                    "`{}` = {x} refused: outside its range [{}, {}]",
                    v.name,
                    min.map_or("-inf".into(), |m| m.to_string()),
                    max.map_or("inf".into(), |m| m.to_string()),
                ));
            }
            (Kind::Enumeration { type_name, .. }, Value::Integer(x)) => {
                let t = self.enum_type_of(v).expect("checked by finish()");
                if t.name_of(*x).is_none() {
                    let items: Vec<String> = t
                        .items
                        .iter()
                        .enumerate()
                        .map(|(i, (n, _))| format!("{} = {n}", i + 1))
                        .collect();
                    return Err(format!(
                        "`{}` = {x} refused: not an item of {type_name} ({})",
                        v.name,
                        items.join(", ")
                    ));
                }
            }
            _ => {}
        }
        Ok(())
    }

    pub fn enum_type_of(&self, v: &Variable) -> Option<&EnumType> {
        match &v.kind {
            Kind::Enumeration { type_name, .. } => {
                self.enum_types.iter().find(|t| &t.name == type_name)
            }
            _ => None,
        }
    }

    /// The GUID: a name-based UUID (v5) of everything in the table that an importer relies on
    /// (names, value references, types, causality, variability, initial, start values, units,
    /// ranges, enumeration items). Same table, same GUID; any change, a new one.
    /// Value references of the parameters, in declaration order.
    pub fn parameters(&self) -> Vec<u32> {
        self.variables
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .map(|v| v.vr)
            .collect()
    }

    /// The variable of value reference `vr` (panics if there is none: the table is code).
    pub fn variable_mut(&mut self, vr: u32) -> &mut Variable {
        self.variables
            .iter_mut()
            .find(|v| v.vr == vr)
            .unwrap_or_else(|| panic!("no variable with value reference {vr}"))
    }

    pub fn guid(&self) -> String {
        let mut text = format!("{}|{}|", self.model_identifier, self.model_name);
        for v in &self.variables {
            text.push_str(&format!(
                "{}|{}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?};",
                v.name,
                v.vr,
                v.causality,
                v.variability,
                v.initial,
                v.kind,
                v.dependencies,
                v.initial_dependencies
            ));
        }
        for t in &self.enum_types {
            text.push_str(&format!("{}|{:?};", t.name, t.items));
        }
        const NAMESPACE: uuid::Uuid = uuid::uuid!("6c0d7d6e-6b3a-4f0e-9a51-5b1f3e2c9d10");
        format!(
            "{{{}}}",
            uuid::Uuid::new_v5(&NAMESPACE, text.as_bytes()).hyphenated()
        )
    }

    /// The start values of every variable, as the glue's initial value store.
    pub fn start_values(&self) -> Values {
        let mut data = vec![Value::Unused; self.index.len()];
        for v in &self.variables {
            data[v.vr as usize] = match &v.kind {
                Kind::Real { start, .. } => Value::Real(start.unwrap_or(0.0)),
                Kind::Integer { start, .. } => Value::Integer(start.unwrap_or(0)),
                Kind::Enumeration { start, .. } => Value::Integer(start.unwrap_or(1)),
                Kind::Boolean { start } => Value::Boolean(start.unwrap_or(false)),
                Kind::String { start } => Value::String(start.clone().unwrap_or_default()),
            };
        }
        Values { data }
    }

    /// The `modelDescription.xml` content for this table.
    pub fn description(&self) -> md::ModelDescription {
        let position: HashMap<u32, u32> = self
            .variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.vr, i as u32 + 1))
            .collect();
        let inputs: Vec<u32> = self
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| position[&v.vr])
            .collect();
        let mut units: Vec<String> = Vec::new();
        let variables = self
            .variables
            .iter()
            .map(|v| {
                let kind = match &v.kind {
                    Kind::Real {
                        unit,
                        start,
                        min,
                        max,
                    } => {
                        if !units.contains(unit) {
                            units.push(unit.clone());
                        }
                        md::VariableKind::Real(md::RealVar {
                            unit: Some(unit.clone()),
                            min: *min,
                            max: *max,
                            start: *start,
                            ..Default::default()
                        })
                    }
                    Kind::Integer { start, min, max } => {
                        md::VariableKind::Integer(md::IntegerVar {
                            min: *min,
                            max: *max,
                            start: *start,
                            ..Default::default()
                        })
                    }
                    Kind::Boolean { start } => md::VariableKind::Boolean(md::BooleanVar {
                        start: *start,
                        ..Default::default()
                    }),
                    Kind::String { start } => md::VariableKind::String(md::StringVar {
                        start: start.clone(),
                        ..Default::default()
                    }),
                    Kind::Enumeration { type_name, start } => {
                        md::VariableKind::Enumeration(md::EnumerationVar {
                            declared_type: type_name.clone(),
                            start: *start,
                            ..Default::default()
                        })
                    }
                };
                md::ScalarVariable {
                    name: v.name.clone(),
                    value_reference: v.vr,
                    description: Some(v.description.clone()),
                    causality: Some(v.causality.as_str().to_string()),
                    variability: Some(v.variability.as_str().to_string()),
                    initial: v.initial.map(|i| i.as_str().to_string()),
                    kind,
                    annotations: None,
                }
            })
            .collect();
        let indices = |vrs: &[u32]| {
            let mut idx: Vec<u32> = vrs.iter().map(|vr| position[vr]).collect();
            idx.sort_unstable();
            idx.dedup();
            idx
        };
        let dependencies = |v: &Variable| match &v.dependencies {
            Dependencies::AllInputs => inputs.clone(),
            Dependencies::On(vrs) => indices(vrs),
        };
        // every dependency is a general one ("dependent": FMI 2.0, 2.2.8)
        let kinds = |idx: &[u32]| vec!["dependent"; idx.len()].join(" ");
        let outputs: Vec<md::Unknown> = self
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| {
                let idx = dependencies(v);
                md::Unknown {
                    index: position[&v.vr],
                    dependencies_kind: Some(kinds(&idx)),
                    dependencies: Some(md::IndexList(idx)),
                }
            })
            .collect();
        // Initial unknowns: outputs with initial approx/calculated and calculated parameters,
        // with the knowns they depend on where declared (absent: on every known).
        let initial_unknowns: Vec<md::Unknown> = self
            .variables
            .iter()
            .filter(|v| {
                (v.causality == Causality::Output
                    && matches!(v.initial, Some(Initial::Approx | Initial::Calculated)))
                    || v.causality == Causality::CalculatedParameter
            })
            .map(|v| {
                let idx = v.initial_dependencies.as_deref().map(indices);
                md::Unknown {
                    index: position[&v.vr],
                    dependencies_kind: idx.as_deref().map(kinds),
                    dependencies: idx.map(md::IndexList),
                }
            })
            .collect();
        let unit_definitions = md::UnitDefinitions {
            units: units
                .iter()
                .map(|u| {
                    let e = si_unit(u).expect("checked in finish()");
                    md::Unit {
                        name: u.clone(),
                        base_unit: Some(md::BaseUnit {
                            kg: e[0],
                            m: e[1],
                            s: e[2],
                            a: e[3],
                            k: e[4],
                            mol: e[5],
                            cd: e[6],
                            rad: e[7],
                            factor: None,
                            offset: None,
                        }),
                        // what a person types or reads: degrees, and spin in revolutions
                        display_units: match u.as_str() {
                            "rad" => vec![md::DisplayUnit {
                                name: "deg".to_string(),
                                factor: Some(180.0 / std::f64::consts::PI),
                                offset: None,
                            }],
                            "rad/s" => vec![md::DisplayUnit {
                                name: "rev/s".to_string(),
                                factor: Some(1.0 / std::f64::consts::TAU),
                                offset: None,
                            }],
                            _ => Vec::new(),
                        },
                    }
                })
                .collect(),
        };
        let type_definitions = md::TypeDefinitions {
            simple_types: self
                .enum_types
                .iter()
                .map(|t| md::SimpleType {
                    name: t.name.clone(),
                    description: Some(t.description.clone()),
                    kind: md::SimpleTypeKind::Enumeration(md::EnumerationType {
                        quantity: None,
                        items: t
                            .items
                            .iter()
                            .enumerate()
                            .map(|(i, (n, d))| md::EnumerationItem {
                                name: n.clone(),
                                value: i as i32 + 1,
                                description: Some(d.clone()),
                            })
                            .collect(),
                    }),
                })
                .collect(),
        };
        md::ModelDescription {
            fmi_version: "2.0".to_string(),
            model_name: self.model_name.clone(),
            guid: self.guid(),
            description: Some(self.description.clone()),
            author: Some(self.author.clone()),
            version: Some(self.version.clone()),
            copyright: None,
            license: Some(self.license.clone()),
            generation_tool: Some(format!("skipsim fmi2 {}", env!("CARGO_PKG_VERSION"))),
            generation_date_and_time: None,
            variable_naming_convention: Some("structured".to_string()),
            number_of_event_indicators: Some(0),
            model_exchange: None,
            co_simulation: Some(md::CoSimulation {
                model_identifier: self.model_identifier.clone(),
                needs_execution_tool: Some(false),
                can_handle_variable_communication_step_size: Some(true),
                can_interpolate_inputs: Some(false),
                max_output_derivative_order: Some(0),
                can_run_asynchronuously: Some(false),
                can_be_instantiated_only_once_per_process: Some(false),
                can_not_use_memory_management_functions: Some(true),
                can_get_and_set_fmu_state: Some(true),
                can_serialize_fmu_state: Some(true),
                provides_directional_derivative: Some(false),
            }),
            unit_definitions: (!units.is_empty()).then_some(unit_definitions),
            type_definitions: (!self.enum_types.is_empty()).then_some(type_definitions),
            log_categories: Some(md::LogCategories {
                categories: LOG_CATEGORIES
                    .iter()
                    .map(|(n, d)| md::Category {
                        name: n.to_string(),
                        description: Some(d.to_string()),
                    })
                    .collect(),
            }),
            default_experiment: Some(md::DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(self.default_stop),
                tolerance: None,
                step_size: Some(self.default_step),
            }),
            model_variables: md::ModelVariables { variables },
            model_structure: md::ModelStructure {
                outputs: (!outputs.is_empty()).then_some(md::Unknowns { unknowns: outputs }),
                derivatives: None,
                initial_unknowns: (!initial_unknowns.is_empty()).then_some(md::Unknowns {
                    unknowns: initial_unknowns,
                }),
            },
        }
    }
}

/// A number as people read it in a message: as Rust prints it (the shortest text that reads
/// back as itself) between 1e-5 and 1e16, and in exponent form outside (`1e300`, not 301
/// digits).
pub fn number(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// One stored value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Value {
    Unused,
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// The value of every variable, indexed by value reference. The glue writes inputs and
/// parameters into it (after checking them); the model reads those and writes its outputs.
/// Accessors panic on a wrong type: that is a bug in the model crate, not bad user input (the
/// glue checks user input against the table before it gets here).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Values {
    data: Vec<Value>,
}

impl Values {
    pub fn get(&self, vr: u32) -> &Value {
        self.data.get(vr as usize).unwrap_or(&Value::Unused)
    }
    pub(crate) fn put(&mut self, vr: u32, value: Value) {
        self.data[vr as usize] = value;
    }
    pub fn real(&self, vr: u32) -> f64 {
        match self.get(vr) {
            Value::Real(x) => *x,
            v => panic!("vr {vr} is not Real: {v:?}"),
        }
    }
    /// `N` consecutive Reals starting at `vr` (an array variable).
    pub fn reals<const N: usize>(&self, vr: u32) -> [f64; N] {
        std::array::from_fn(|i| self.real(vr + i as u32))
    }
    pub fn integer(&self, vr: u32) -> i32 {
        match self.get(vr) {
            Value::Integer(x) => *x,
            v => panic!("vr {vr} is not Integer: {v:?}"),
        }
    }
    pub fn boolean(&self, vr: u32) -> bool {
        match self.get(vr) {
            Value::Boolean(x) => *x,
            v => panic!("vr {vr} is not Boolean: {v:?}"),
        }
    }
    pub fn string(&self, vr: u32) -> &str {
        match self.get(vr) {
            Value::String(x) => x,
            v => panic!("vr {vr} is not String: {v:?}"),
        }
    }
    pub fn set_real(&mut self, vr: u32, x: f64) {
        assert!(
            matches!(self.get(vr), Value::Real(_)),
            "vr {vr} is not Real"
        );
        self.put(vr, Value::Real(x));
    }
    pub fn set_reals(&mut self, vr: u32, xs: &[f64]) {
        for (i, x) in xs.iter().enumerate() {
            self.set_real(vr + i as u32, *x);
        }
    }
    pub fn set_integer(&mut self, vr: u32, x: i32) {
        assert!(
            matches!(self.get(vr), Value::Integer(_)),
            "vr {vr} is not Integer"
        );
        self.put(vr, Value::Integer(x));
    }
    pub fn set_boolean(&mut self, vr: u32, x: bool) {
        assert!(
            matches!(self.get(vr), Value::Boolean(_)),
            "vr {vr} is not Boolean"
        );
        self.put(vr, Value::Boolean(x));
    }
}

/// What a model's `instantiate` learns about its instance.
#[derive(Debug, Clone)]
pub struct Context {
    pub instance_name: String,
    /// The FMU's `resources/` folder, when the host gave a usable `file:` URI to a folder that
    /// exists; `None` otherwise (see [`Context::resource_error`]).
    pub resources: Option<PathBuf>,
    /// Why `resources` is `None` (missing URI, not a file URI, folder missing).
    pub resource_error: Option<String>,
}

impl Context {
    /// The resource folder, or an error saying why there is none. Models that need their
    /// resources call this from `instantiate`.
    pub fn require_resources(&self) -> Result<&std::path::Path, String> {
        self.resources.as_deref().ok_or_else(|| {
            self.resource_error
                .clone()
                .unwrap_or_else(|| "no resource location given".to_string())
        })
    }
}

/// How a model call failed. `Discard` (do_step only): the step was not taken and the instance
/// may be restored or freed; `Error`: the instance is unusable until fmi2Reset.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    Discard(String),
    Error(String),
}

/// Most internal steps (physics steps, control ticks) one fmi2DoStep may take: a host that
/// asks for a communication step longer than that many of the FMU's internal steps gets
/// fmi2Discard with the longest step it may take, so no call does unbounded work (at the arm's
/// 30 us per 1 ms physics step, 10,000 steps are 10 s simulated in about 0.3 s).
pub const MAX_INTERNAL_STEPS: usize = 10_000;

/// The number of internal steps of at most `dt` that cover a communication step `h`, or a
/// discard that says why not (more than [`MAX_INTERNAL_STEPS`]; a step that is not a
/// positive finite number of internal steps).
pub fn internal_steps(h: f64, dt: f64, what: &str) -> Result<usize, ModelError> {
    let n = (h / dt - 1e-9).ceil().max(1.0);
    if !n.is_finite() || n > MAX_INTERNAL_STEPS as f64 {
        return Err(ModelError::Discard(format!(
            "a step of {h:e} s needs {n:e} {what} of {dt} s; at most {MAX_INTERNAL_STEPS} per \
             fmi2DoStep (a step of at most {} s)",
            MAX_INTERNAL_STEPS as f64 * dt
        )));
    }
    Ok(n as usize)
}

impl From<String> for ModelError {
    fn from(s: String) -> Self {
        ModelError::Error(s)
    }
}

/// Log sink handed to model calls, for `logEvents` messages.
pub trait EventLog {
    fn event(&mut self, message: &str);
}

/// A model the export glue can serve as an FMI 2.0 Co-Simulation FMU.
///
/// Lifecycle the glue implements: `instantiate` (fmi2Instantiate, fmi2Reset) → parameters and
/// start values set into [`Values`] → `exit_initialization` (fmi2ExitInitializationMode: check
/// combinations of parameters, set up state) → repeated `do_step` (fmi2DoStep). Outputs are
/// computed by `update_outputs` whenever an output is read after inputs changed, and after
/// initialisation and each step. The whole model value is the FMU state (fmi2GetFMUstate
/// clones it, fmi2SerializeFMUstate encodes it with serde).
pub trait Model: Clone + Send + Serialize + DeserializeOwned + 'static {
    /// The variable table (called once per instance; must be deterministic).
    fn info() -> ModelInfo;

    /// Builds a fresh model. Reading resources happens here.
    fn instantiate(ctx: &Context) -> Result<Self, String>;

    /// Called at fmi2ExitInitializationMode with all parameters and initial inputs set.
    /// Ranges of single variables were already checked by the glue.
    /// Messages for the host (e.g. what was planned) go to `log` (category logEvents).
    fn exit_initialization(
        &mut self,
        values: &Values,
        time: f64,
        log: &mut dyn EventLog,
    ) -> Result<(), String>;

    /// Writes the outputs for the current state and inputs. Must not change the model state:
    /// getters may be called any number of times.
    fn update_outputs(&self, values: &mut Values, time: f64) -> Result<(), String>;

    /// The model's own invariants, checked on a state restored from bytes
    /// (fmi2DeSerializeFMUstate) before it is accepted; the glue has already checked every
    /// parameter and input against its declared range.
    fn check_state(&self) -> Result<(), String> {
        Ok(())
    }

    /// Advances from `time` to `time + h` with the inputs in `values`.
    fn do_step(
        &mut self,
        values: &mut Values,
        time: f64,
        h: f64,
        log: &mut dyn EventLog,
    ) -> Result<(), ModelError>;
}
