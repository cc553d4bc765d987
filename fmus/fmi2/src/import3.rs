//! The importer's FMI 3.0 side: an FMI 3.0 Co-Simulation FMU opened by [`crate::import::Fmu`]
//! and driven through the same safe [`crate::import::Instance`] as an FMI 2.0 one, so that the
//! master, SSPs and every command work on either standard and may mix them.
//!
//! **Scalarised.** The master exchanges scalars by name. An FMI 3.0 FMU is therefore shown
//! to it as an FMI 2.0-shaped description ([`scalarise`]): a scalar variable keeps its name,
//! an array `q` of 7 becomes `q[1]`..`q[7]` (`a[i,j]` for more dimensions, in row-major
//! order), which are the names the FMI 2.0 FMUs of this project use, so a system's
//! connections and recorded columns are the same in both standards. Each such scalar gets a
//! value reference of its own (its position in [`Layout::scalars`]); the instance translates
//! a get or set of scalars into calls of the FMI 3.0 variables they belong to, an array read
//! or written whole as FMI 3.0 asks.
//!
//! Types: Float64 is Real, Int32 Integer, an Enumeration (Int64 in FMI 3.0) an Enumeration,
//! Boolean and String as they are. Variables of other types (Float32, the other integers,
//! Binary, Clock), arrays whose size a structural parameter sets and the independent variable
//! are left out of the scalarised view and listed in [`Layout::left_out`] (`skipsim info`
//! prints them). Instances are made with `eventModeUsed = false` and `earlyReturnAllowed =
//! false`: the master has no event mode.

use std::collections::HashMap;

use crate::description::{self as md, ModelDescription};
use crate::fmi3::description as d3;

/// An FMI 3.0 variable's type, as far as the master exchanges it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    Float64,
    Int32,
    /// An Enumeration (read and written as Int64).
    Enumeration,
    Boolean,
    String,
}

/// One scalar of the scalarised view: element `element` of the FMI 3.0 variable `vr3`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scalar {
    pub vr3: u32,
    pub element: usize,
    pub ty: Ty,
}

/// An FMI 3.0 variable the view exchanges: its type, how many values it holds and the
/// scalarised value reference of its first.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    pub name: String,
    pub ty: Ty,
    pub len: usize,
    pub first: u32,
    /// Each element's start value as the description writes it (empty: none given).
    pub starts: Vec<String>,
}

/// How an FMI 3.0 FMU's variables map onto the scalarised view.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// By scalarised value reference.
    pub scalars: Vec<Scalar>,
    /// By FMI 3.0 value reference.
    pub vars: HashMap<u32, Var>,
    /// The variables left out, each with why.
    pub left_out: Vec<String>,
}

impl Layout {
    /// The positions in `vrs` of the enumerations' scalars and of the others: FMI 3.0 reads
    /// and writes the one as Int64 and the Int32 ones as Int32, the master both as Integer.
    pub fn split_enumerations(&self, vrs: &[u32]) -> (Vec<usize>, Vec<usize>) {
        (0..vrs.len()).partition(|i| {
            self.scalars
                .get(vrs[*i] as usize)
                .is_some_and(|s| s.ty == Ty::Enumeration)
        })
    }
}

/// The element names of an array of dimensions `dims`: `name[1]`.. for one dimension,
/// `name[i,j,..]` in row-major order for more.
fn element_names(name: &str, dims: &[usize]) -> Vec<String> {
    let total: usize = dims.iter().product();
    (0..total)
        .map(|mut k| {
            let mut idx = vec![0; dims.len()];
            for (i, d) in dims.iter().enumerate().rev() {
                idx[i] = k % d + 1;
                k /= d;
            }
            let idx: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
            format!("{name}[{}]", idx.join(","))
        })
        .collect()
}

fn parse<T: std::str::FromStr>(s: &Option<String>) -> Option<T> {
    s.as_deref().and_then(|s| s.trim().parse().ok())
}

/// The FMI 2.0-shaped view of an FMI 3.0 description, and how its scalars map back.
pub fn scalarise(m3: &d3::ModelDescription) -> (ModelDescription, Layout) {
    let mut layout = Layout::default();
    let mut variables = Vec::new();
    // FMI 3.0 value reference -> the 1-based indices of its scalars in ModelVariables
    let mut indices: HashMap<u32, Vec<u32>> = HashMap::new();
    let mut outputs = Vec::new();
    for mv in &m3.model_variables.variables {
        let (type_name, v) = mv.parts();
        let ty = match type_name {
            "Float64" => Ty::Float64,
            "Int32" => Ty::Int32,
            "Enumeration" => Ty::Enumeration,
            "Boolean" => Ty::Boolean,
            "String" => Ty::String,
            other => {
                layout.left_out.push(format!(
                    "{} ({other}: a type the master does not exchange)",
                    v.name
                ));
                continue;
            }
        };
        let causality = v.causality.as_deref().unwrap_or("local");
        if causality == "independent" {
            continue; // the master's own time
        }
        if causality == "structuralParameter" {
            layout
                .left_out
                .push(format!("{} (a structural parameter)", v.name));
            continue;
        }
        let dims: Option<Vec<usize>> = v
            .dimensions
            .iter()
            .map(|d| d.start.map(|s| s as usize))
            .collect();
        let Some(dims) = dims else {
            layout.left_out.push(format!(
                "{} (an array sized by a structural parameter)",
                v.name
            ));
            continue;
        };
        let names = if v.dimensions.is_empty() {
            vec![v.name.clone()]
        } else {
            element_names(&v.name, &dims)
        };
        let starts = v.starts();
        let first = layout.scalars.len() as u32;
        let mut idx = Vec::with_capacity(names.len());
        for (element, name) in names.into_iter().enumerate() {
            let vr = layout.scalars.len() as u32;
            layout.scalars.push(Scalar {
                vr3: v.value_reference,
                element,
                ty,
            });
            let start = starts.get(element).cloned();
            let kind = match ty {
                Ty::Float64 => md::VariableKind::Real(md::RealVar {
                    declared_type: None,
                    unit: v.unit.clone(),
                    min: parse(&v.min),
                    max: parse(&v.max),
                    start: parse(&start),
                    ..Default::default()
                }),
                Ty::Int32 => md::VariableKind::Integer(md::IntegerVar {
                    min: parse(&v.min),
                    max: parse(&v.max),
                    start: parse(&start),
                    ..Default::default()
                }),
                Ty::Enumeration => md::VariableKind::Enumeration(md::EnumerationVar {
                    declared_type: v.declared_type.clone().unwrap_or_default(),
                    min: parse(&v.min),
                    max: parse(&v.max),
                    start: parse(&start),
                    ..Default::default()
                }),
                Ty::Boolean => md::VariableKind::Boolean(md::BooleanVar {
                    start: start.as_deref().map(|s| s == "true" || s == "1"),
                    ..Default::default()
                }),
                Ty::String => md::VariableKind::String(md::StringVar {
                    start: start.clone(),
                    ..Default::default()
                }),
            };
            variables.push(md::ScalarVariable {
                name,
                value_reference: vr,
                description: v.description.clone(),
                causality: Some(causality.to_string()),
                variability: v.variability.clone(),
                initial: v.initial.clone(),
                kind,
                annotations: None,
            });
            idx.push(variables.len() as u32);
        }
        indices.insert(v.value_reference, idx);
        layout.vars.insert(
            v.value_reference,
            Var {
                name: v.name.clone(),
                ty,
                len: layout.scalars.len() - first as usize,
                first,
                starts,
            },
        );
    }
    // the dependencies, by index of the scalars of the variables named
    let deps = |u: &d3::Unknown| -> Option<Vec<u32>> {
        u.dependency_list().map(|vrs| {
            let mut out: Vec<u32> = vrs
                .iter()
                .flat_map(|vr| indices.get(vr).cloned().unwrap_or_default())
                .collect();
            out.sort_unstable();
            out.dedup();
            out
        })
    };
    let unknowns = |list: &[d3::Unknown], out: &mut Vec<md::Unknown>| {
        for u in list {
            let Some(own) = indices.get(&u.value_reference) else {
                continue;
            };
            let dep = deps(u);
            for &index in own {
                out.push(md::Unknown {
                    index,
                    dependencies_kind: dep.as_ref().map(|d| vec!["dependent"; d.len()].join(" ")),
                    dependencies: dep.clone().map(md::IndexList),
                });
            }
        }
    };
    unknowns(&m3.model_structure.outputs, &mut outputs);
    let mut initial_unknowns = Vec::new();
    unknowns(&m3.model_structure.initial_unknowns, &mut initial_unknowns);
    let cs = m3.co_simulation.as_ref().map(|cs| md::CoSimulation {
        model_identifier: cs.model_identifier.clone(),
        needs_execution_tool: cs.needs_execution_tool,
        can_handle_variable_communication_step_size: cs.can_handle_variable_communication_step_size,
        can_interpolate_inputs: Some(false),
        max_output_derivative_order: cs.max_output_derivative_order,
        can_run_asynchronuously: Some(false),
        can_be_instantiated_only_once_per_process: cs.can_be_instantiated_only_once_per_process,
        can_not_use_memory_management_functions: Some(true),
        can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
        can_serialize_fmu_state: cs.can_serialize_fmu_state,
        provides_directional_derivative: cs.provides_directional_derivatives,
    });
    let type_definitions = m3.type_definitions.as_ref().map(|t| md::TypeDefinitions {
        simple_types: t
            .enumeration_types
            .iter()
            .map(|e| md::SimpleType {
                name: e.name.clone(),
                description: e.description.clone(),
                kind: md::SimpleTypeKind::Enumeration(md::EnumerationType {
                    quantity: None,
                    items: e.items.clone(),
                }),
            })
            .collect(),
    });
    let view = ModelDescription {
        fmi_version: m3.fmi_version.clone(),
        model_name: m3.model_name.clone(),
        guid: m3.instantiation_token.clone(),
        description: m3.description.clone(),
        author: m3.author.clone(),
        version: m3.version.clone(),
        copyright: None,
        license: m3.license.clone(),
        generation_tool: m3.generation_tool.clone(),
        generation_date_and_time: None,
        variable_naming_convention: m3.variable_naming_convention.clone(),
        number_of_event_indicators: None,
        model_exchange: m3.model_exchange.as_ref().map(|me| md::ModelExchange {
            model_identifier: me.model_identifier.clone(),
        }),
        co_simulation: cs,
        unit_definitions: m3.unit_definitions.clone(),
        type_definitions,
        log_categories: m3.log_categories.clone(),
        default_experiment: m3.default_experiment.clone(),
        model_variables: md::ModelVariables { variables },
        model_structure: md::ModelStructure {
            outputs: (!outputs.is_empty()).then_some(md::Unknowns { unknowns: outputs }),
            derivatives: None,
            initial_unknowns: (!initial_unknowns.is_empty()).then_some(md::Unknowns {
                unknowns: initial_unknowns,
            }),
        },
    };
    (view, layout)
}

/// The FMI 3.0 variables the scalars `vrs` (scalarised value references) belong to, each
/// once, in the order they first appear, with for each scalar where its value is in the
/// variables' values laid end to end. `Err`: the first unknown value reference.
pub fn gather(layout: &Layout, vrs: &[u32]) -> Result<(Vec<u32>, Vec<usize>), u32> {
    let mut vars: Vec<u32> = Vec::new();
    let mut offset: HashMap<u32, usize> = HashMap::new();
    let mut total = 0usize;
    let mut at = Vec::with_capacity(vrs.len());
    for &vr in vrs {
        let s = layout.scalars.get(vr as usize).ok_or(vr)?;
        let o = match offset.get(&s.vr3) {
            Some(o) => *o,
            None => {
                let len = layout.vars.get(&s.vr3).map_or(1, |v| v.len);
                offset.insert(s.vr3, total);
                vars.push(s.vr3);
                total += len;
                total - len
            }
        };
        at.push(o + s.element);
    }
    Ok((vars, at))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_become_indexed_scalars_row_major() {
        assert_eq!(element_names("q", &[3]), vec!["q[1]", "q[2]", "q[3]"]);
        assert_eq!(
            element_names("m", &[2, 2]),
            vec!["m[1,1]", "m[1,2]", "m[2,1]", "m[2,2]"]
        );
    }
}
