//! `modelDescription.xml` of FMI 3.0 as serde types (quick-xml), used both ways as the FMI
//! 2.0 one is ([`crate::description`]): the FMU build writes it from a model's variable table
//! ([`of`]), an importer reads an FMI 3.0 model description with it.
//!
//! Field order is the element order of the FMI 3.0 schema. The unit definitions, log
//! categories and default experiment are the same elements as in FMI 2.0 and reuse its types.
//! Values that FMI 3.0 writes as lists (an array's start values, a dependency list) are the
//! attribute's text; [`Variable::starts`] and [`Unknown::dependency_list`] read them.

use serde::{Deserialize, Serialize};

use super::export::{Ty3, groups, time_vr};
use crate::description::{
    self as md, DefaultExperiment, DescriptionError, LogCategories, UnitDefinitions,
};
use crate::model::{Causality, Dependencies, Initial, Kind, LOG_CATEGORIES, ModelInfo, number};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@instantiationToken")]
    pub instantiation_token: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "@author", default, skip_serializing_if = "Option::is_none")]
    pub author: Option<String>,
    #[serde(rename = "@version", default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    pub license: Option<String>,
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<String>,

    /// Only read (an ME-only FMU is told apart); never written here.
    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<Interface>,
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation>,
    #[serde(
        rename = "UnitDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unit_definitions: Option<UnitDefinitions>,
    #[serde(
        rename = "TypeDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub type_definitions: Option<TypeDefinitions>,
    #[serde(
        rename = "LogCategories",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub log_categories: Option<LogCategories>,
    #[serde(
        rename = "DefaultExperiment",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<DefaultExperiment>,
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Interface {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(
        rename = "@needsExecutionTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub needs_execution_tool: Option<bool>,
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    #[serde(
        rename = "@canGetAndSetFMUState",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    #[serde(
        rename = "@canSerializeFMUState",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    #[serde(
        rename = "@providesDirectionalDerivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivatives: Option<bool>,
    #[serde(
        rename = "@providesAdjointDerivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_adjoint_derivatives: Option<bool>,
    #[serde(
        rename = "@providesPerElementDependencies",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_per_element_dependencies: Option<bool>,
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_variable_communication_step_size: Option<bool>,
    #[serde(
        rename = "@fixedInternalStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub fixed_internal_step_size: Option<f64>,
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub max_output_derivative_order: Option<u32>,
    #[serde(
        rename = "@providesIntermediateUpdate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_intermediate_update: Option<bool>,
    #[serde(
        rename = "@mightReturnEarlyFromDoStep",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub might_return_early_from_do_step: Option<bool>,
    #[serde(
        rename = "@hasEventMode",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub has_event_mode: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TypeDefinitions {
    #[serde(rename = "EnumerationType", default)]
    pub enumeration_types: Vec<EnumerationType>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnumerationType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "Item", default)]
    pub items: Vec<md::EnumerationItem>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ModelVariables {
    #[serde(rename = "$value", default)]
    pub variables: Vec<ModelVariable>,
}

/// A variable, by its element name (its type).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ModelVariable {
    Float32(Variable),
    Float64(Variable),
    Int8(Variable),
    UInt8(Variable),
    Int16(Variable),
    UInt16(Variable),
    Int32(Variable),
    UInt32(Variable),
    Int64(Variable),
    UInt64(Variable),
    Boolean(Variable),
    String(Variable),
    Binary(Variable),
    Clock(Variable),
    Enumeration(Variable),
}

impl ModelVariable {
    /// The element name (the type) and the variable.
    pub fn parts(&self) -> (&'static str, &Variable) {
        use ModelVariable::*;
        match self {
            Float32(v) => ("Float32", v),
            Float64(v) => ("Float64", v),
            Int8(v) => ("Int8", v),
            UInt8(v) => ("UInt8", v),
            Int16(v) => ("Int16", v),
            UInt16(v) => ("UInt16", v),
            Int32(v) => ("Int32", v),
            UInt32(v) => ("UInt32", v),
            Int64(v) => ("Int64", v),
            UInt64(v) => ("UInt64", v),
            Boolean(v) => ("Boolean", v),
            String(v) => ("String", v),
            Binary(v) => ("Binary", v),
            Clock(v) => ("Clock", v),
            Enumeration(v) => ("Enumeration", v),
        }
    }
}

/// The attributes and children of a variable element that this project writes or reads
/// (others are ignored on reading). Numbers are kept as their text: their type is the
/// element's, and an array's start is a list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Variable {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename = "@causality",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub causality: Option<String>,
    #[serde(
        rename = "@variability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variability: Option<String>,
    #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<String>,
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<String>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<String>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    #[serde(rename = "Dimension", default, skip_serializing_if = "Vec::is_empty")]
    pub dimensions: Vec<Dimension>,
    /// String variables' start values (one element each).
    #[serde(rename = "Start", default, skip_serializing_if = "Vec::is_empty")]
    pub string_starts: Vec<StringStart>,
}

impl Variable {
    /// The number of values: the product of the fixed dimensions (1 for a scalar); `None`
    /// when a dimension is set by a structural parameter.
    pub fn len(&self) -> Option<usize> {
        self.dimensions
            .iter()
            .try_fold(1usize, |n, d| d.start.map(|s| n.saturating_mul(s as usize)))
    }

    /// Whether the variable holds no values (a dimension of 0).
    pub fn is_empty(&self) -> bool {
        self.len() == Some(0)
    }

    /// The start values' texts, one per element.
    pub fn starts(&self) -> Vec<String> {
        if !self.string_starts.is_empty() {
            return self.string_starts.iter().map(|s| s.value.clone()).collect();
        }
        self.start
            .as_deref()
            .map(|s| s.split_whitespace().map(str::to_string).collect())
            .unwrap_or_default()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Dimension {
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<u64>,
    #[serde(
        rename = "@valueReference",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub value_reference: Option<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StringStart {
    #[serde(rename = "@value")]
    pub value: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ModelStructure {
    #[serde(rename = "Output", default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<Unknown>,
    #[serde(
        rename = "ContinuousStateDerivative",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub continuous_state_derivatives: Vec<Unknown>,
    #[serde(
        rename = "InitialUnknown",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub initial_unknowns: Vec<Unknown>,
}

/// One unknown: `dependencies` absent means "on every known", present and empty "on none".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies: Option<String>,
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies_kind: Option<String>,
}

impl Unknown {
    /// The value references it depends on (`None`: every known).
    pub fn dependency_list(&self) -> Option<Vec<u32>> {
        self.dependencies.as_deref().map(|s| {
            s.split_whitespace()
                .filter_map(|t| t.parse().ok())
                .collect()
        })
    }
}

impl ModelDescription {
    /// Reads an FMI 3.0 model description (another version is refused with its number).
    pub fn from_xml(xml: &str) -> Result<Self, DescriptionError> {
        #[derive(Deserialize)]
        struct VersionOnly {
            #[serde(rename = "@fmiVersion")]
            fmi_version: String,
        }
        let v: VersionOnly = quick_xml::de::from_str(xml)
            .map_err(|e| DescriptionError::Parse("3.0", e.to_string()))?;
        if !v.fmi_version.starts_with("3.") {
            return Err(DescriptionError::Version(v.fmi_version));
        }
        quick_xml::de::from_str(xml).map_err(|e| DescriptionError::Parse("3.0", e.to_string()))
    }

    /// Writes the XML document, with declaration, indented by two spaces.
    pub fn to_xml(&self) -> Result<String, DescriptionError> {
        let mut body = String::new();
        let mut ser = quick_xml::se::Serializer::new(&mut body);
        ser.indent(' ', 2);
        self.serialize(ser)
            .map_err(|e| DescriptionError::Write(e.to_string()))?;
        Ok(format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n"
        ))
    }

    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<(&'static str, &Variable)> {
        self.model_variables
            .variables
            .iter()
            .map(ModelVariable::parts)
            .find(|(_, v)| v.name == name)
    }
}

/// A list of numbers as FMI 3.0 writes an array's attribute (space-separated).
fn list<T>(xs: impl IntoIterator<Item = T>, f: impl Fn(T) -> String) -> String {
    xs.into_iter().map(f).collect::<Vec<_>>().join(" ")
}

/// The FMI 3.0 model description of a model's table: the FMI 2.0 one's variables with the
/// table's `x[1]`..`x[n]` as arrays `x` ([`groups`]), the same units, display units, types,
/// capabilities and dependencies (by value reference, as FMI 3.0 writes them).
///
/// An array's `min` and `max` are one value for all its elements in FMI 3.0: where the
/// table gives its elements different ranges (the arm's joint limits), the array declares
/// the widest and the glue still refuses a value outside its own element's range (the FMI
/// 2.0 description declares each).
pub fn of(info: &ModelInfo) -> ModelDescription {
    let fmi2 = info.description();
    let groups = groups(info);
    // every table value reference -> its FMI 3.0 variable's
    let owner: std::collections::HashMap<u32, u32> = groups
        .iter()
        .flat_map(|g| g.elements.iter().map(move |v| (v.vr, g.vr())))
        .collect();
    let inputs: Vec<u32> = groups
        .iter()
        .filter(|g| g.elements[0].causality == Causality::Input)
        .map(|g| g.vr())
        .collect();
    let refs = |vrs: &mut dyn Iterator<Item = u32>| -> Vec<u32> {
        let mut out: Vec<u32> = vrs.filter_map(|vr| owner.get(&vr).copied()).collect();
        out.sort_unstable();
        out.dedup();
        out
    };
    // the independent variable FMI 3.0 asks for, first
    let mut variables = vec![ModelVariable::Float64(Variable {
        name: "time".to_string(),
        value_reference: time_vr(info),
        description: Some("Simulation time".to_string()),
        causality: Some("independent".to_string()),
        variability: Some("continuous".to_string()),
        unit: Some("s".to_string()),
        ..Default::default()
    })];
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for g in &groups {
        let v0 = g.elements[0];
        let mut var = Variable {
            name: g.name.clone(),
            value_reference: g.vr(),
            description: (!v0.description.is_empty()).then(|| v0.description.clone()),
            causality: Some(v0.causality.as_str().to_string()),
            variability: Some(v0.variability.as_str().to_string()),
            initial: v0.initial.map(|i| i.as_str().to_string()),
            dimensions: if g.array {
                vec![Dimension {
                    start: Some(g.elements.len() as u64),
                    value_reference: None,
                }]
            } else {
                Vec::new()
            },
            ..Default::default()
        };
        // every element's start, or none (a start is all or nothing)
        let all = |f: &dyn Fn(&Kind) -> Option<String>| -> Option<Vec<String>> {
            g.elements.iter().map(|v| f(&v.kind)).collect()
        };
        let element: fn(Variable) -> ModelVariable = match &v0.kind {
            Kind::Real { unit, .. } => {
                var.unit = Some(unit.clone());
                var.start = all(&|k| match k {
                    Kind::Real { start, .. } => start.map(number),
                    _ => None,
                })
                .map(|s| s.join(" "));
                let mins: Option<Vec<f64>> = g
                    .elements
                    .iter()
                    .map(|v| match v.kind {
                        Kind::Real { min, .. } => min,
                        _ => None,
                    })
                    .collect();
                let maxs: Option<Vec<f64>> = g
                    .elements
                    .iter()
                    .map(|v| match v.kind {
                        Kind::Real { max, .. } => max,
                        _ => None,
                    })
                    .collect();
                var.min = mins.map(|m| number(m.into_iter().fold(f64::INFINITY, f64::min)));
                var.max = maxs.map(|m| number(m.into_iter().fold(f64::NEG_INFINITY, f64::max)));
                ModelVariable::Float64
            }
            Kind::Integer { min, max, .. } => {
                var.min = min.map(|x| x.to_string());
                var.max = max.map(|x| x.to_string());
                var.start = all(&|k| match k {
                    Kind::Integer { start, .. } => start.map(|x| x.to_string()),
                    _ => None,
                })
                .map(|s| s.join(" "));
                ModelVariable::Int32
            }
            Kind::Enumeration { type_name, .. } => {
                var.declared_type = Some(type_name.clone());
                var.start = all(&|k| match k {
                    Kind::Enumeration { start, .. } => start.map(|x| x.to_string()),
                    _ => None,
                })
                .map(|s| s.join(" "));
                ModelVariable::Enumeration
            }
            Kind::Boolean { .. } => {
                var.start = all(&|k| match k {
                    Kind::Boolean { start } => start.map(|b| b.to_string()),
                    _ => None,
                })
                .map(|s| s.join(" "));
                ModelVariable::Boolean
            }
            Kind::String { .. } => {
                var.string_starts = all(&|k| match k {
                    Kind::String { start } => start.clone(),
                    _ => None,
                })
                .unwrap_or_default()
                .into_iter()
                .map(|value| StringStart { value })
                .collect();
                ModelVariable::String
            }
        };
        debug_assert_eq!(
            Ty3::of(&v0.kind),
            Ty3::of(&g.elements[g.elements.len() - 1].kind)
        );
        variables.push(element(var));
        if v0.causality == Causality::Output {
            let deps = refs(&mut g.elements.iter().flat_map(|v| match &v.dependencies {
                Dependencies::AllInputs => inputs.clone(),
                Dependencies::On(vrs) => vrs.clone(),
            }));
            outputs.push(Unknown {
                value_reference: g.vr(),
                dependencies_kind: Some(list(deps.iter(), |_| "dependent".to_string())),
                dependencies: Some(list(deps.iter(), |d| d.to_string())),
            });
        }
        let initial_unknown = (v0.causality == Causality::Output
            && matches!(v0.initial, Some(Initial::Approx | Initial::Calculated)))
            || v0.causality == Causality::CalculatedParameter;
        if initial_unknown {
            let known: Option<Vec<Vec<u32>>> = g
                .elements
                .iter()
                .map(|v| v.initial_dependencies.clone())
                .collect();
            let deps = known.map(|k| refs(&mut k.into_iter().flatten()));
            initial_unknowns.push(Unknown {
                value_reference: g.vr(),
                dependencies_kind: deps
                    .as_ref()
                    .map(|d| list(d.iter(), |_| "dependent".to_string())),
                dependencies: deps.map(|d| list(d.iter(), |x| x.to_string())),
            });
        }
    }
    let type_definitions = (!info.enum_types.is_empty()).then(|| TypeDefinitions {
        enumeration_types: info
            .enum_types
            .iter()
            .map(|t| EnumerationType {
                name: t.name.clone(),
                description: Some(t.description.clone()),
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
            })
            .collect(),
    });
    // `time`'s unit, declared even where no variable of the table uses seconds
    let mut unit_definitions = fmi2.unit_definitions.unwrap_or_default();
    if !unit_definitions.units.iter().any(|u| u.name == "s") {
        unit_definitions.units.push(md::Unit {
            name: "s".to_string(),
            base_unit: Some(md::BaseUnit {
                s: 1,
                ..Default::default()
            }),
            display_units: Vec::new(),
        });
    }
    ModelDescription {
        fmi_version: "3.0".to_string(),
        model_name: fmi2.model_name,
        instantiation_token: fmi2.guid,
        description: fmi2.description,
        author: fmi2.author,
        version: fmi2.version,
        license: fmi2.license,
        generation_tool: Some(format!("skipsim fmi3 {}", env!("CARGO_PKG_VERSION"))),
        variable_naming_convention: Some("structured".to_string()),
        model_exchange: None,
        co_simulation: Some(CoSimulation {
            model_identifier: info.model_identifier.clone(),
            needs_execution_tool: Some(false),
            can_be_instantiated_only_once_per_process: Some(false),
            can_get_and_set_fmu_state: Some(true),
            can_serialize_fmu_state: Some(true),
            provides_directional_derivatives: Some(false),
            provides_adjoint_derivatives: Some(false),
            provides_per_element_dependencies: Some(false),
            can_handle_variable_communication_step_size: Some(true),
            fixed_internal_step_size: None,
            max_output_derivative_order: Some(0),
            provides_intermediate_update: Some(false),
            might_return_early_from_do_step: Some(false),
            has_event_mode: Some(false),
        }),
        unit_definitions: Some(unit_definitions),
        type_definitions,
        log_categories: Some(LogCategories {
            categories: LOG_CATEGORIES
                .iter()
                .map(|(n, d)| md::Category {
                    name: n.to_string(),
                    description: Some(d.replace("fmi2", "fmi3")),
                })
                .collect(),
        }),
        default_experiment: fmi2.default_experiment,
        model_variables: ModelVariables { variables },
        model_structure: ModelStructure {
            outputs,
            continuous_state_derivatives: Vec::new(),
            initial_unknowns,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Causality::*;

    /// A table with an array of three (different ranges), a scalar, a lone `x[1]`, and an
    /// output depending on one array.
    fn table() -> ModelInfo {
        let mut m = ModelInfo::new("t", "test");
        m.real_array(0, "u", 3, Input, "m", |i, v| {
            v.start(i as f64 * 0.5).range(-1.0 - i as f64, 1.0).doc("u");
        });
        m.real(3, "k", Parameter, "1").start(2.0).doc("k");
        m.real(4, "y[1]", Output, "m").doc("y").depends_on(&[1]);
        m.integer(5, "n", Output).doc("n").depends_on(&[]);
        m.finish()
    }

    #[test]
    fn consecutive_elements_become_one_array_and_the_rest_stay_scalars() {
        let info = table();
        let g = groups(&info);
        let shape: Vec<(String, usize, bool, u32)> = g
            .iter()
            .map(|g| (g.name.clone(), g.elements.len(), g.array, g.vr()))
            .collect();
        assert_eq!(
            shape,
            vec![
                ("u".to_string(), 3, true, 0),
                ("k".to_string(), 1, false, 3),
                ("y".to_string(), 1, true, 4),
                ("n".to_string(), 1, false, 5),
            ]
        );
        assert_eq!(time_vr(&info), 6);
    }

    #[test]
    fn the_description_declares_arrays_ranges_starts_and_dependencies_and_reads_back() {
        let info = table();
        let md = of(&info);
        let (ty, u) = md.variable("u").expect("u");
        assert_eq!(ty, "Float64");
        assert_eq!(u.len(), Some(3));
        // the widest of the elements' ranges; every element's start, in order
        assert_eq!(
            (u.min.as_deref(), u.max.as_deref()),
            (Some("-3"), Some("1"))
        );
        assert_eq!(u.starts(), vec!["0", "0.5", "1"]);
        let (_, time) = md.variable("time").expect("time");
        assert_eq!(time.causality.as_deref(), Some("independent"));
        assert_eq!(time.value_reference, 6);
        // y[1] depends on u[2]: on `u`, by its value reference 0
        let y = &md.model_structure.outputs[0];
        assert_eq!((y.value_reference, y.dependency_list()), (4, Some(vec![0])));
        assert_eq!(
            md.model_structure.outputs[1].dependency_list(),
            Some(vec![])
        );
        let xml = md.to_xml().expect("xml");
        let back = ModelDescription::from_xml(&xml).expect("reads back");
        assert_eq!(back, md);
        // an FMI 2.0 description is refused by version
        let two = info.description().to_xml().expect("xml");
        assert!(matches!(
            ModelDescription::from_xml(&two),
            Err(DescriptionError::Version(v)) if v == "2.0"
        ));
    }
}
