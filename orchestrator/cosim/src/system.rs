//! A system of FMI 2.0 Co-Simulation FMUs: loaded, connections validated, instantiated,
//! parameterised and initialised. Stepping lives in [`crate::master`].

use std::collections::HashMap;

use fmi2::description::{ModelDescription, ScalarVariable, VariableKind};
use fmi2::import::{Fmu, ImportError, Instance, InstantiateOptions};

use crate::ssp::{SystemSpec, Value};

/// The FMI type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

impl VarType {
    fn of(v: &ScalarVariable) -> VarType {
        match v.kind {
            VariableKind::Real(_) => VarType::Real,
            VariableKind::Integer(_) | VariableKind::Enumeration(_) => VarType::Integer,
            VariableKind::Boolean(_) => VarType::Boolean,
            VariableKind::String(_) => VarType::String,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

/// A variable of a component.
#[derive(Debug, Clone, PartialEq)]
pub struct VarRef {
    pub component: usize,
    pub vr: u32,
    pub ty: VarType,
    /// `component.variable`.
    pub name: String,
    /// The variable's unit (Real only).
    pub unit: Option<String>,
}

/// A validated connection; Real values are converted `to = scale * from + offset` between
/// compatible units.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    pub from: VarRef,
    pub to: VarRef,
    pub scale: f64,
    pub offset: f64,
}

/// One FMU instance of the system.
pub struct Component {
    pub name: String,
    /// The instance (declared before `fmu`: it is freed before the library is unloaded).
    pub instance: Instance,
    pub fmu: Fmu,
    /// Whether fmi2Get/SetFMUstate are available (rollback).
    pub can_get_set_state: bool,
    pub can_vary_step: bool,
    /// Input value references some output depends on directly (feedthrough).
    pub feedthrough_inputs: Vec<u32>,
    /// Wall time spent inside this FMU's calls ([`Timing`]).
    pub timing: Timing,
}

/// Wall time added up from many timed spans: the one stopwatch of `skipsim run --timing`,
/// for the FMUs' calls ([`Timing`]) and the master's own work (exchanging and recording).
/// Whoever owns it says whether timing is on, so that a span costs nothing when it is off (two
/// clock reads per call cost 40-50 ns, a quarter of the master's own cost per step on a
/// trivial FMU). An atomic, so that the calls that add to it may take `&self`.
#[derive(Debug, Default)]
pub struct Stopwatch(std::sync::atomic::AtomicU64);

impl Stopwatch {
    /// A span's start: now if timing is `on`, else none.
    pub fn start(on: bool) -> Option<std::time::Instant> {
        on.then(std::time::Instant::now)
    }

    /// Adds the time since `start` (nothing for none).
    pub fn stop(&self, start: Option<std::time::Instant>) {
        if let Some(s) = start {
            self.0.fetch_add(
                s.elapsed().as_nanos() as u64,
                std::sync::atomic::Ordering::Relaxed,
            );
        }
    }

    /// Runs `f`, adding its wall time if timing is `on`.
    pub fn time<T>(&self, on: bool, f: impl FnOnce() -> T) -> T {
        let start = Stopwatch::start(on);
        let out = f();
        self.stop(start);
        out
    }

    /// The time added up (s).
    pub fn seconds(&self) -> f64 {
        self.0.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }

    /// Back to zero.
    pub fn reset(&self) {
        self.0.store(0, std::sync::atomic::Ordering::Relaxed);
    }
}

/// Wall time spent inside one FMU's calls, split by phase, for `skipsim run --timing`: the
/// initialisation (fmi2SetupExperiment, fmi2EnterInitializationMode,
/// fmi2ExitInitializationMode) and fmi2DoStep. Off unless enabled ([`System::enable_timing`]).
#[derive(Debug, Default)]
pub struct Timing {
    enabled: std::sync::atomic::AtomicBool,
    init: Stopwatch,
    step: Stopwatch,
}

impl Timing {
    /// Whether the calls are timed.
    pub fn enabled(&self) -> bool {
        self.enabled.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Runs `f`, adding its wall time to the initialisation's.
    pub fn init<T>(&self, f: impl FnOnce() -> T) -> T {
        self.init.time(self.enabled(), f)
    }

    /// Runs `f`, adding its wall time to the stepping's.
    pub fn step<T>(&self, f: impl FnOnce() -> T) -> T {
        self.step.time(self.enabled(), f)
    }

    /// Seconds spent initialising and stepping.
    pub fn seconds(&self) -> (f64, f64) {
        (self.init.seconds(), self.step.seconds())
    }

    /// Back to zero (a sweep's next throw).
    pub fn reset(&self) {
        self.init.reset();
        self.step.reset();
    }
}

impl Component {
    pub fn description(&self) -> &ModelDescription {
        &self.fmu.description
    }
}

/// Why a system cannot be built, set or run. Every message names the component and variable.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    /// The system's description (SSP, connections, parameter bindings) is wrong.
    #[error("{0}")]
    Spec(String),
    #[error("component `{component}`: {source}")]
    Fmu {
        component: String,
        #[source]
        source: ImportError,
    },
    #[error("no component `{name}` (the system has {})", .known.join(", "))]
    UnknownComponent { name: String, known: Vec<String> },
    #[error("component `{component}` ({model}) has no variable `{variable}`")]
    UnknownVariable {
        component: String,
        model: String,
        variable: String,
    },
    /// A name without a component (a shared quantity) that no component has.
    #[error(
        "`{name}`: no component has a variable of that name (a value for one component is \
         named `component.variable`; the components are {})",
        .components.join(", ")
    )]
    NotHeld {
        name: String,
        components: Vec<String>,
    },
    #[error("`{0}` is not `component.variable`")]
    NotAPath(String),
    #[error("`{0}` is not an enumeration")]
    NotAnEnumeration(String),
    /// An enumeration set to a name its type does not have.
    #[error("`{name}` has no item `{item}` (its items: {})", .items.join(", "))]
    UnknownItem {
        name: String,
        item: String,
        items: Vec<String>,
    },
    /// A value the variable cannot take (its type, unit or range), or the FMU refused it.
    #[error("{0}")]
    Value(String),
    /// A component's own setting of a shared quantity that disagrees with the shared one.
    #[error(
        "`{own}` = {own_value} disagrees with the shared `{shared}` = {shared_value}: a \
         quantity of the whole system is set once, as `{shared}`"
    )]
    Disagrees {
        own: String,
        own_value: Value,
        shared: String,
        shared_value: Value,
    },
}

fn fmu_err(component: &str) -> impl Fn(ImportError) -> SystemError + '_ {
    move |source| SystemError::Fmu {
        component: component.to_string(),
        source,
    }
}

/// The system: components in declaration order, connections.
pub struct System {
    pub name: String,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    by_name: HashMap<String, usize>,
}

/// Factor and offset to SI of a unit (`si = factor * value + offset`) and its base-unit
/// exponents; `None` for a unit the description does not define.
fn si(md: &ModelDescription, unit: &str) -> Option<([i32; 8], f64, f64)> {
    let u = md.unit(unit)?;
    let b = u.base_unit.as_ref()?;
    Some((
        b.exponents(),
        b.factor.unwrap_or(1.0),
        b.offset.unwrap_or(0.0),
    ))
}

impl System {
    /// Times every component's FMI calls from now on ([`Timing`]).
    pub fn enable_timing(&self) {
        for c in &self.components {
            c.timing
                .enabled
                .store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }

    /// Opens every FMU of `spec` and validates the connections (nothing is instantiated yet).
    pub fn load(spec: &SystemSpec) -> Result<System, SystemError> {
        System::load_with(spec, &InstantiateOptions::default())
    }

    /// [`System::load`] with every component instantiated with `options` (e.g. logging on
    /// and its messages echoed to stderr as they arrive).
    pub fn load_with(
        spec: &SystemSpec,
        options: &InstantiateOptions,
    ) -> Result<System, SystemError> {
        let mut by_name = HashMap::new();
        let mut components = Vec::new();
        for (i, c) in spec.components.iter().enumerate() {
            if by_name.insert(c.name.clone(), i).is_some() {
                return Err(SystemError::Spec(format!(
                    "two components are named `{}`",
                    c.name
                )));
            }
            let fmu = Fmu::open(&c.source).map_err(fmu_err(&c.name))?;
            let Some(cs) = fmu.description.co_simulation.clone() else {
                return Err(SystemError::Spec(format!(
                    "component `{}` ({}): not a Co-Simulation FMU",
                    c.name,
                    c.source.display()
                )));
            };
            let instance = fmu
                .instantiate_with(&c.name, options)
                .map_err(fmu_err(&c.name))?;
            let md = &fmu.description;
            let mut feedthrough_inputs = Vec::new();
            let vars = &md.model_variables.variables;
            if let Some(outs) = md.model_structure.outputs.as_ref() {
                for u in &outs.unknowns {
                    match &u.dependencies {
                        // absent: depends on every input
                        None => feedthrough_inputs.extend(
                            vars.iter()
                                .filter(|v| v.causality() == "input")
                                .map(|v| v.value_reference),
                        ),
                        Some(list) => {
                            for &idx in &list.0 {
                                if let Some(v) = vars.get(idx as usize - 1)
                                    && v.causality() == "input"
                                {
                                    feedthrough_inputs.push(v.value_reference);
                                }
                            }
                        }
                    }
                }
            }
            feedthrough_inputs.sort_unstable();
            feedthrough_inputs.dedup();
            components.push(Component {
                name: c.name.clone(),
                instance,
                fmu,
                can_get_set_state: cs.can_get_and_set_fmu_state == Some(true),
                can_vary_step: cs.can_handle_variable_communication_step_size == Some(true),
                feedthrough_inputs,
                timing: Timing::default(),
            });
        }
        let mut sys = System {
            name: spec.name.clone(),
            components,
            connections: Vec::new(),
            by_name,
        };
        let descriptions: Vec<(&str, &ModelDescription)> = sys
            .components
            .iter()
            .map(|c| (c.name.as_str(), c.description()))
            .collect();
        let connections = check_connections(spec, &descriptions)?;
        sys.connections = connections;
        Ok(sys)
    }

    /// Index of the component with this name.
    pub fn component(&self, name: &str) -> Result<usize, SystemError> {
        self.by_name
            .get(name)
            .copied()
            .ok_or_else(|| no_component(name, self.by_name.keys().map(String::as_str).collect()))
    }

    /// A variable by component and variable name.
    pub fn variable(&self, component: &str, variable: &str) -> Result<VarRef, SystemError> {
        let ci = self.component(component)?;
        var_ref(ci, component, self.components[ci].description(), variable)
    }

    /// The variables a name sets: `component.variable` names one; a name without a component
    /// (`rock.mass`) is a quantity of the whole system, held by every component that has a
    /// variable of that name ([`fan_out`]). Refused when no component has it.
    pub fn holders(&self, name: &str) -> Result<Vec<VarRef>, SystemError> {
        if let Some((c, v)) = name.split_once('.')
            && self.by_name.contains_key(c)
        {
            return Ok(vec![self.variable(c, v)?]);
        }
        let held: Vec<VarRef> = self
            .components
            .iter()
            .filter_map(|c| self.variable(&c.name, name).ok())
            .collect();
        if held.is_empty() {
            let names: Vec<&str> = self.components.iter().map(|c| c.name.as_str()).collect();
            return Err(SystemError::NotHeld {
                name: name.to_string(),
                components: names.iter().map(|n| n.to_string()).collect(),
            });
        }
        Ok(held)
    }

    /// A variable from `component.variable` (the component name is the part before the
    /// first dot that names a component).
    pub fn variable_path(&self, path: &str) -> Result<VarRef, SystemError> {
        let (c, v) = path
            .split_once('.')
            .ok_or_else(|| SystemError::NotAPath(path.to_string()))?;
        self.variable(c, v)
    }

    /// The item name of an enumeration variable's current value.
    pub fn get_enumeration(&self, var: &VarRef) -> Result<String, SystemError> {
        let md = self.components[var.component].description();
        let items = enumeration_items(md, var.vr)
            .ok_or_else(|| SystemError::NotAnEnumeration(var.name.clone()))?;
        let x = self.components[var.component]
            .instance
            .get_integer(&[var.vr])
            .map_err(fmu_err(&self.components[var.component].name))?[0];
        items
            .iter()
            .find(|i| i.value == x)
            .map(|i| i.name.clone())
            .ok_or_else(|| {
                SystemError::Value(format!(
                    "`{}` = {x} is not an item of its enumeration",
                    var.name
                ))
            })
    }

    /// The items `(value, name)` of the enumeration variable `var`'s type: how a recorded
    /// value of it is read by name.
    pub fn enumeration_items(&self, var: &VarRef) -> Result<Vec<(i32, String)>, SystemError> {
        let md = self.components[var.component].description();
        let items = enumeration_items(md, var.vr)
            .ok_or_else(|| SystemError::NotAnEnumeration(var.name.clone()))?;
        Ok(items.iter().map(|i| (i.value, i.name.clone())).collect())
    }

    /// Sets one value (a parameter or a start value), converting integers to reals and
    /// checking the type.
    pub fn set_value(&self, var: &VarRef, value: &Value) -> Result<(), SystemError> {
        let inst = &self.components[var.component].instance;
        let bad = |got: &str| {
            SystemError::Value(format!(
                "`{}` is {} and cannot take the {got} value {value}",
                var.name,
                var.ty.name()
            ))
        };
        let r = match (var.ty, value) {
            (VarType::Real, Value::Real(x)) => inst.set_real(&[var.vr], &[*x]),
            (VarType::Real, Value::Integer(x)) => inst.set_real(&[var.vr], &[*x as f64]),
            (VarType::Integer, Value::Integer(x)) => {
                let x = i32::try_from(*x).map_err(|_| bad("out-of-range integer"))?;
                inst.set_integer(&[var.vr], &[x])
            }
            (VarType::Boolean, Value::Boolean(b)) => inst.set_boolean(&[var.vr], &[*b]),
            (VarType::Real, Value::String(s)) => {
                // a quantity with its unit, `"15 deg"`
                let md = self.components[var.component].description();
                let x = quantity(md, var.unit.as_deref(), s)
                    .map_err(|e| SystemError::Value(format!("`{}` = \"{s}\": {e}", var.name)))?;
                inst.set_real(&[var.vr], &[x])
            }
            (VarType::String, Value::String(s)) => inst.set_string(&[var.vr], &[s.as_str()]),
            (VarType::Integer, Value::String(s)) => {
                // an enumeration item by name
                let md = self.components[var.component].description();
                let item = match enumeration_items(md, var.vr) {
                    None => return Err(bad("string")),
                    Some(items) => items.iter().find(|i| i.name == *s).ok_or_else(|| {
                        SystemError::UnknownItem {
                            name: var.name.clone(),
                            item: s.clone(),
                            items: items.iter().map(|i| i.name.clone()).collect(),
                        }
                    })?,
                };
                inst.set_integer(&[var.vr], &[item.value])
            }
            (_, Value::Real(_)) => return Err(bad("Real")),
            (_, Value::Integer(_)) => return Err(bad("Integer")),
            (_, Value::Boolean(_)) => return Err(bad("Boolean")),
            (_, Value::String(_)) => return Err(bad("String")),
        };
        r.map_err(|e| SystemError::Value(format!("`{}` = {value}: {e}", var.name)))
    }

    /// Reads one variable as f64 (Booleans as 0/1), for recording and end conditions.
    pub fn get_f64(&self, var: &VarRef) -> Result<f64, ImportError> {
        let inst = &self.components[var.component].instance;
        // one value through a stack slot: this runs every step for end conditions and
        // recorded integers and booleans
        let vr = [var.vr];
        Ok(match var.ty {
            VarType::Real => {
                let mut x = [0.0];
                inst.get_real_into(&vr, &mut x)?;
                x[0]
            }
            VarType::Integer => {
                let mut x = [0];
                inst.get_integer_into(&vr, &mut x)?;
                x[0] as f64
            }
            VarType::Boolean => {
                let mut x = [false];
                inst.get_boolean_into(&vr, &mut x)?;
                x[0] as i32 as f64
            }
            VarType::String => f64::NAN,
        })
    }

    /// Gauss-Seidel order: components whose outputs feed another's direct-feedthrough inputs
    /// come first (a topological order of those edges, ties and cycles in declaration order).
    pub fn derived_order(&self) -> Vec<usize> {
        let n = self.components.len();
        let mut edges = vec![Vec::new(); n];
        let mut indegree = vec![0usize; n];
        for c in &self.connections {
            let (a, b) = (c.from.component, c.to.component);
            if a != b
                && self.components[b]
                    .feedthrough_inputs
                    .binary_search(&c.to.vr)
                    .is_ok()
                && !edges[a].contains(&b)
            {
                edges[a].push(b);
                indegree[b] += 1;
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut done = vec![false; n];
        while order.len() < n {
            // the first (in declaration order) with no pending feedthrough source; on a cycle
            // of feedthrough, the first not yet placed
            let next = (0..n)
                .find(|&i| !done[i] && indegree[i] == 0)
                .or_else(|| (0..n).find(|&i| !done[i]))
                .expect("a component is left");
            done[next] = true;
            order.push(next);
            for &b in &edges[next] {
                indegree[b] = indegree[b].saturating_sub(1);
            }
        }
        order
    }

    /// Checks that every parameter that components of different models (FMUs) both declare
    /// has one value in all of them: such a name is one quantity of the system, as in the
    /// project's systems (the stone's size and mass, the robot, the hand, the limits;
    /// `tests/contract.rs` checks they start equal), and a system whose arm and planner were
    /// given different robots is refused, naming both settings, instead of simulating an arm
    /// the planner does not plan for. Instances of one model (two masses of a split
    /// oscillator) are separate bodies and may differ. Call it once the parameters are set
    /// (initialisation mode).
    pub fn shared_parameters_agree(&self) -> Result<(), SystemError> {
        let mut by_name: std::collections::BTreeMap<&str, Vec<VarRef>> = Default::default();
        let mut models = std::collections::BTreeMap::<&str, Vec<&str>>::new();
        for c in &self.components {
            models
                .entry(c.description().model_name.as_str())
                .or_default()
                .push(c.name.as_str());
        }
        for c in &self.components {
            // one instance per model takes part
            if models[c.description().model_name.as_str()][0] != c.name {
                continue;
            }
            for v in &c.description().model_variables.variables {
                if v.causality() == "parameter" {
                    by_name
                        .entry(v.name.as_str())
                        .or_default()
                        .push(self.variable(&c.name, &v.name)?);
                }
            }
        }
        for (name, vars) in by_name.iter().filter(|(_, v)| v.len() > 1) {
            let shown = |var: &VarRef| -> Result<(String, String), SystemError> {
                let value = match self.get_enumeration(var) {
                    Ok(item) => item,
                    Err(_) => {
                        let c = &self.components[var.component];
                        format!("{:?}", self.get_f64(var).map_err(fmu_err(&c.name))?)
                    }
                };
                Ok((var.name.clone(), value))
            };
            let first = shown(&vars[0])?;
            for var in &vars[1..] {
                let other = shown(var)?;
                if other.1 != first.1 {
                    return Err(SystemError::Value(format!(
                        "`{}` = {} but `{}` = {}: `{name}` is one quantity of the system; set it \
                         once, as `{name}`",
                        first.0, first.1, other.0, other.1
                    )));
                }
            }
        }
        Ok(())
    }

    /// Sets parameters (`component.variable` = value) and start values, refusing unknown
    /// names with the component's variables in the message. A name without a component
    /// (`rock.mass`) is a shared quantity, set in every component that has it ([`fan_out`]):
    /// wherever values are applied, at initialisation or to a restored state.
    pub fn apply(&self, values: &[(String, Value)]) -> Result<(), SystemError> {
        for (path, value) in &fan_out(self, values)? {
            let var = self.variable_path(path)?;
            self.set_value(&var, value)?;
        }
        Ok(())
    }

    /// fmi2SetupExperiment and fmi2EnterInitializationMode on every component, the bound
    /// parameter values of `spec` and then `overrides`.
    pub fn enter_initialization(
        &self,
        spec: &SystemSpec,
        overrides: &[(String, Value)],
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), SystemError> {
        for c in &self.components {
            c.timing.init(|| {
                c.instance
                    .setup_experiment(None, start, stop)
                    .map_err(fmu_err(&c.name))?;
                c.instance
                    .enter_initialization_mode()
                    .map_err(fmu_err(&c.name))
            })?;
        }
        for c in &spec.components {
            let prefixed: Vec<(String, Value)> = c
                .parameters
                .iter()
                .map(|(n, v)| (format!("{}.{n}", c.name), v.clone()))
                .collect();
            self.apply(&prefixed)?;
        }
        self.apply(overrides)
    }

    /// Copies every connection's source value to its target once; the largest relative change
    /// of a Real target (for the fixed-point iterations).
    pub fn propagate(&self, only_from: Option<&[bool]>) -> Result<f64, SystemError> {
        let mut change = 0.0f64;
        for c in &self.connections {
            if let Some(mask) = only_from
                && !mask[c.from.component]
            {
                continue;
            }
            let src = &self.components[c.from.component];
            let dst = &self.components[c.to.component];
            // one value at a time into arrays on the stack, as the stepping copies: no
            // allocation per connection (strings, which no connection here carries, are copied)
            let (from, to) = ([c.from.vr], [c.to.vr]);
            match c.from.ty {
                VarType::Real => {
                    let (mut x, mut old) = ([0.0], [0.0]);
                    src.instance
                        .get_real_into(&from, &mut x)
                        .map_err(fmu_err(&src.name))?;
                    let y = c.scale * x[0] + c.offset;
                    dst.instance
                        .get_real_into(&to, &mut old)
                        .map_err(fmu_err(&dst.name))?;
                    let old = old[0];
                    change = change.max((y - old).abs() / (1e-12 + y.abs().max(old.abs())));
                    dst.instance
                        .set_real(&to, &[y])
                        .map_err(fmu_err(&dst.name))?;
                }
                VarType::Integer => {
                    let mut x = [0];
                    src.instance
                        .get_integer_into(&from, &mut x)
                        .map_err(fmu_err(&src.name))?;
                    dst.instance
                        .set_integer(&to, &x)
                        .map_err(fmu_err(&dst.name))?;
                }
                VarType::Boolean => {
                    let mut x = [false];
                    src.instance
                        .get_boolean_into(&from, &mut x)
                        .map_err(fmu_err(&src.name))?;
                    dst.instance
                        .set_boolean(&to, &x)
                        .map_err(fmu_err(&dst.name))?;
                }
                VarType::String => {
                    let x = src
                        .instance
                        .get_string(&[c.from.vr])
                        .map_err(fmu_err(&src.name))?;
                    let refs: Vec<&str> = x.iter().map(String::as_str).collect();
                    dst.instance
                        .set_string(&[c.to.vr], &refs)
                        .map_err(fmu_err(&dst.name))?;
                }
            }
        }
        Ok(change)
    }

    /// Initialisation: each component leaves initialisation mode in `order` with its inputs
    /// taken from the components already out (whose outputs are then final; the others keep
    /// their start values), then the direct-feedthrough values are iterated to a fixed point.
    /// Returns the iterations of that fixed point.
    pub fn exit_initialization(&self, order: &[usize]) -> Result<usize, SystemError> {
        let mut out = vec![false; self.components.len()];
        for &i in order {
            self.propagate(Some(&out))?;
            let c = &self.components[i];
            c.timing.init(|| {
                c.instance
                    .exit_initialization_mode()
                    .map_err(fmu_err(&c.name))
            })?;
            out[i] = true;
        }
        for k in 1..=50 {
            if self.propagate(None)? < 1e-12 {
                return Ok(k);
            }
        }
        Err(SystemError::Spec(
            "the initial values of the direct-feedthrough loop did not converge in 50 iterations"
                .into(),
        ))
    }
}

/// The system's connections checked against its components' model descriptions: the signal
/// contract between FMUs. Every connection must join an existing output to an existing input
/// of the same type, in compatible units (their scale and offset are returned), and no input
/// may be driven twice. `components` are (name, description) in the order the returned
/// [`VarRef`]s index. [`System::load`] runs this on the loaded FMUs; it needs no binary, so a
/// system description can also be checked against the FMUs' variable tables alone
/// (`orchestrator/skipsim/tests/contract.rs` does, for the project's SSDs).
pub fn check_connections(
    spec: &SystemSpec,
    components: &[(&str, &ModelDescription)],
) -> Result<Vec<Connection>, SystemError> {
    let mut connections = Vec::new();
    let mut connected_inputs: HashMap<(usize, u32), String> = HashMap::new();
    for c in &spec.connections {
        let what = format!(
            "connection {}.{} -> {}.{}",
            c.from.0, c.from.1, c.to.0, c.to.1
        );
        let from = variable_of(components, &c.from.0, &c.from.1)
            .map_err(|e| SystemError::Spec(format!("{what}: {e}")))?;
        let to = variable_of(components, &c.to.0, &c.to.1)
            .map_err(|e| SystemError::Spec(format!("{what}: {e}")))?;
        let causality = |r: &VarRef| {
            let md = components[r.component].1;
            md.model_variables
                .variables
                .iter()
                .find(|v| v.value_reference == r.vr && VarType::of(v) == r.ty)
                .map(|v| v.causality().to_string())
                .unwrap_or_default()
        };
        let (cf, ct) = (causality(&from), causality(&to));
        if cf != "output" {
            return Err(SystemError::Spec(format!(
                "{what}: `{}` is {} `{cf}`, not an output (connections go from an output to an input)",
                from.name,
                article(&cf)
            )));
        }
        if ct != "input" {
            return Err(SystemError::Spec(format!(
                "{what}: `{}` is {} `{ct}`, not an input (connections go from an output to an input)",
                to.name,
                article(&ct)
            )));
        }
        if from.ty != to.ty {
            return Err(SystemError::Spec(format!(
                "{what}: type mismatch, `{}` is {} and `{}` is {}",
                from.name,
                from.ty.name(),
                to.name,
                to.ty.name()
            )));
        }
        let (mut scale, mut offset) = (1.0, 0.0);
        if let (Some(uf), Some(ut)) = (&from.unit, &to.unit)
            && uf != ut
        {
            let mf = components[from.component].1;
            let mt = components[to.component].1;
            match (si(mf, uf), si(mt, ut)) {
                (Some((ef, ff, of)), Some((et, ft, ot))) if ef == et => {
                    // si = ff * x + of = ft * y + ot
                    scale = ff / ft;
                    offset = (of - ot) / ft;
                }
                (Some(_), Some(_)) => {
                    return Err(SystemError::Spec(format!(
                        "{what}: incompatible units `{uf}` and `{ut}`"
                    )));
                }
                _ => {
                    return Err(SystemError::Spec(format!(
                        "{what}: units `{uf}` and `{ut}` differ and one is not defined in its model description"
                    )));
                }
            }
        }
        if let Some(prev) = connected_inputs.insert((to.component, to.vr), what.clone()) {
            return Err(SystemError::Spec(format!(
                "{what}: `{}` is already driven by the {prev}",
                to.name
            )));
        }
        connections.push(Connection {
            from,
            to,
            scale,
            offset,
        });
    }
    Ok(connections)
}

/// "an" before a word that starts with a vowel, else "a" (for messages naming a causality).
pub fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// A variable of one of `components` by component and variable name.
fn variable_of(
    components: &[(&str, &ModelDescription)],
    component: &str,
    variable: &str,
) -> Result<VarRef, SystemError> {
    let Some(ci) = components.iter().position(|(n, _)| *n == component) else {
        return Err(no_component(
            component,
            components.iter().map(|(n, _)| *n).collect(),
        ));
    };
    var_ref(ci, component, components[ci].1, variable)
}

/// The refusal of a component name the system does not have, naming those it has.
fn no_component(name: &str, mut names: Vec<&str>) -> SystemError {
    names.sort_unstable();
    SystemError::UnknownComponent {
        name: name.to_string(),
        known: names.into_iter().map(str::to_string).collect(),
    }
}

/// `variable` of component `ci` (named `component`, described by `md`).
fn var_ref(
    ci: usize,
    component: &str,
    md: &ModelDescription,
    variable: &str,
) -> Result<VarRef, SystemError> {
    let v = md
        .variable(variable)
        .ok_or_else(|| SystemError::UnknownVariable {
            component: component.to_string(),
            model: md.model_name.clone(),
            variable: variable.to_string(),
        })?;
    Ok(VarRef {
        component: ci,
        vr: v.value_reference,
        ty: VarType::of(v),
        name: format!("{component}.{variable}"),
        unit: v.unit(md).map(str::to_string),
    })
}

/// Why a number with a unit cannot be read in a variable's unit.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum QuantityError {
    #[error("a value in `{display}` for a variable without a unit")]
    NoUnit { display: String },
    #[error("unknown unit `{display}` (the variable is in {unit}; write it in {})", .known.join(" or "))]
    UnknownUnit {
        display: String,
        unit: String,
        /// The variable's unit and its display units.
        known: Vec<String>,
    },
    #[error("expected a number and its unit, as \"15 deg\"")]
    NoNumberAndUnit,
    #[error("`{0}` is not a number")]
    NotANumber(String),
}

/// A number given in `display` (the variable's own unit `unit` or one of its display units
/// in the model description's UnitDefinitions, e.g. `deg` of `rad`) in the variable's unit:
/// FMI's `value(display) = factor * value(unit) + offset`, inverted.
pub fn from_display(
    md: &ModelDescription,
    unit: Option<&str>,
    x: f64,
    display: &str,
) -> Result<f64, QuantityError> {
    let Some(unit) = unit else {
        return Err(QuantityError::NoUnit {
            display: display.to_string(),
        });
    };
    if display == unit {
        return Ok(x);
    }
    let displays: Vec<&fmi2::description::DisplayUnit> = md
        .unit_definitions
        .iter()
        .flat_map(|d| &d.units)
        .filter(|u| u.name == unit)
        .flat_map(|u| &u.display_units)
        .collect();
    match displays.iter().find(|d| d.name == display) {
        Some(d) => Ok((x - d.offset.unwrap_or(0.0)) / d.factor.unwrap_or(1.0)),
        None => Err(QuantityError::UnknownUnit {
            display: display.to_string(),
            unit: unit.to_string(),
            known: std::iter::once(unit)
                .chain(displays.iter().map(|d| d.name.as_str()))
                .map(str::to_string)
                .collect(),
        }),
    }
}

/// `"<number> <unit>"` (`"15 deg"`, `"0.26 rad"`) in the variable's unit ([`from_display`]).
pub fn quantity(
    md: &ModelDescription,
    unit: Option<&str>,
    text: &str,
) -> Result<f64, QuantityError> {
    let t = text.trim();
    let (number, display) = t
        .split_once(char::is_whitespace)
        .ok_or(QuantityError::NoNumberAndUnit)?;
    let x: f64 = number
        .parse()
        .map_err(|_| QuantityError::NotANumber(number.to_string()))?;
    from_display(md, unit, x, display.trim())
}

/// The items of the enumeration type of variable `vr` (`None`: not an enumeration).
fn enumeration_items(
    md: &ModelDescription,
    vr: u32,
) -> Option<&[fmi2::description::EnumerationItem]> {
    let v = md
        .model_variables
        .variables
        .iter()
        .find(|v| v.value_reference == vr && matches!(v.kind, VariableKind::Enumeration(_)))?;
    let VariableKind::Enumeration(e) = &v.kind else {
        return None;
    };
    let ty = md
        .type_definitions
        .as_ref()?
        .simple_types
        .iter()
        .find(|t| t.name == e.declared_type)?;
    let fmi2::description::SimpleTypeKind::Enumeration(en) = &ty.kind else {
        return None;
    };
    Some(&en.items)
}

/// The values for `sys` with the shared ones fanned out. A value whose name does not start
/// with a component's name (`rock.mass`, not `arm.rock.mass`) is one quantity of the whole
/// system: it is set in every component that has a variable of that name (the stone's mass
/// in the arm and the planner, its radius in all three FMUs), the last such setting winning
/// (a scenario's, then `--set`'s, then a sweep point's); none having it is an error. A
/// component's own setting of a shared quantity must agree with it: `arm.rock.mass = 0.06`
/// beside `rock.mass = 0.055` is refused, naming both, instead of simulating a stone of two
/// masses.
pub fn fan_out(
    sys: &System,
    values: &[(String, Value)],
) -> Result<Vec<(String, Value)>, SystemError> {
    let mut shared: Vec<(&str, &Value)> = Vec::new();
    let mut own: Vec<(&str, &str, &Value)> = Vec::new();
    for (name, value) in values {
        match name.split_once('.') {
            Some((c, var)) if sys.by_name.contains_key(c) => own.push((c, var, value)),
            _ => match shared.iter_mut().find(|(n, _)| *n == name.as_str()) {
                Some(s) => s.1 = value,
                None => shared.push((name, value)),
            },
        }
    }
    let mut out = Vec::with_capacity(values.len() + 2 * shared.len());
    for (name, value) in &shared {
        for v in sys.holders(name)? {
            out.push((v.name, (*value).clone()));
        }
    }
    for (c, var, value) in own {
        if let Some((_, v)) = shared.iter().find(|(n, _)| *n == var)
            && !same_value(v, value)
        {
            return Err(SystemError::Disagrees {
                own: format!("{c}.{var}"),
                own_value: value.clone(),
                shared: var.to_string(),
                shared_value: (*v).clone(),
            });
        }
        out.push((format!("{c}.{var}"), value.clone()));
    }
    Ok(out)
}

/// Equal as values (an integer and a real of the same number are).
fn same_value(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Real(x), Value::Integer(i)) | (Value::Integer(i), Value::Real(x)) => {
            *x == *i as f64
        }
        _ => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNITS: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="units" guid="{11111111-2222-3333-4444-555555555555}">
  <CoSimulation modelIdentifier="units"/>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit>
    <Unit name="K"><BaseUnit K="1"/><DisplayUnit name="degF" factor="1.8" offset="-459.67"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="a" valueReference="0" causality="parameter" variability="tunable"><Real unit="rad" start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    /// Quantities with a unit: a display unit's factor and offset inverted (degrees to
    /// radians as `to_radians` gives them, Fahrenheit to kelvin), the variable's own unit
    /// as it is, and a wrong unit or form refused saying what to write.
    #[test]
    fn quantities_are_converted_through_the_unit_definitions() {
        let md = ModelDescription::from_xml(UNITS).unwrap();
        for d in [0.0, 5.0, 15.0, 20.0, 45.0, -30.0] {
            let x = quantity(&md, Some("rad"), &format!("{d} deg")).unwrap();
            assert_eq!(x, f64::to_radians(d), "{d} deg");
        }
        assert_eq!(quantity(&md, Some("rad"), " 0.25 rad ").unwrap(), 0.25);
        let k = from_display(&md, Some("K"), 32.0, "degF").unwrap();
        assert!((k - 273.15).abs() < 1e-12, "{k}");
        let e = quantity(&md, Some("rad"), "15 degs")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown unit `degs`") && e.contains("rad or deg"),
            "{e}"
        );
        assert!(
            quantity(&md, Some("rad"), "15")
                .unwrap_err()
                .to_string()
                .contains("\"15 deg\"")
        );
        assert!(
            quantity(&md, Some("rad"), "x deg")
                .unwrap_err()
                .to_string()
                .contains("`x`")
        );
        assert!(
            quantity(&md, None, "1 deg")
                .unwrap_err()
                .to_string()
                .contains("without a unit")
        );
    }
}
