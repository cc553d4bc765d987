//! `modelDescription.xml` of FMI 2.0 as serde types (quick-xml), used both ways: the FMU build
//! writes it from a model's variable table ([`crate::model::ModelInfo::description`]), the
//! importer reads any FMI 2.0 model description with it.
//!
//! Field order is the element order of the FMI 2.0 schema (serde writes fields in declaration
//! order, and fmpy validates against the XSD). Attributes are `@name` fields; unknown elements
//! and attributes (vendor annotations, FMI 2.0 extras this project does not use) are ignored on
//! reading.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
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
    #[serde(
        rename = "@copyright",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub copyright: Option<String>,
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    pub license: Option<String>,
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    #[serde(
        rename = "@generationDateAndTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_date_and_time: Option<String>,
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<String>,
    #[serde(
        rename = "@numberOfEventIndicators",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub number_of_event_indicators: Option<u32>,

    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<ModelExchange>,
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

/// Only read (so that an importer can tell an ME-only FMU apart); never written here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelExchange {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_variable_communication_step_size: Option<bool>,
    #[serde(
        rename = "@canInterpolateInputs",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_interpolate_inputs: Option<bool>,
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub max_output_derivative_order: Option<u32>,
    #[serde(
        rename = "@canRunAsynchronuously",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_run_asynchronuously: Option<bool>,
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    #[serde(
        rename = "@canNotUseMemoryManagementFunctions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_not_use_memory_management_functions: Option<bool>,
    #[serde(
        rename = "@canGetAndSetFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    #[serde(
        rename = "@canSerializeFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    #[serde(
        rename = "@providesDirectionalDerivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivative: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct UnitDefinitions {
    #[serde(rename = "Unit", default)]
    pub units: Vec<Unit>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnit>,
    #[serde(rename = "DisplayUnit", default, skip_serializing_if = "Vec::is_empty")]
    pub display_units: Vec<DisplayUnit>,
}

/// SI exponents of a unit plus `factor` and `offset` (value_SI = factor * value + offset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct BaseUnit {
    #[serde(rename = "@kg", default, skip_serializing_if = "is_zero")]
    pub kg: i32,
    #[serde(rename = "@m", default, skip_serializing_if = "is_zero")]
    pub m: i32,
    #[serde(rename = "@s", default, skip_serializing_if = "is_zero")]
    pub s: i32,
    #[serde(rename = "@A", default, skip_serializing_if = "is_zero")]
    pub a: i32,
    #[serde(rename = "@K", default, skip_serializing_if = "is_zero")]
    pub k: i32,
    #[serde(rename = "@mol", default, skip_serializing_if = "is_zero")]
    pub mol: i32,
    #[serde(rename = "@cd", default, skip_serializing_if = "is_zero")]
    pub cd: i32,
    #[serde(rename = "@rad", default, skip_serializing_if = "is_zero")]
    pub rad: i32,
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

impl BaseUnit {
    /// The SI exponents `[kg, m, s, A, K, mol, cd, rad]`, for unit compatibility checks.
    pub fn exponents(&self) -> [i32; 8] {
        [
            self.kg, self.m, self.s, self.a, self.k, self.mol, self.cd, self.rad,
        ]
    }
}

fn is_zero(x: &i32) -> bool {
    *x == 0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisplayUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TypeDefinitions {
    #[serde(rename = "SimpleType", default)]
    pub simple_types: Vec<SimpleType>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimpleType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "$value")]
    pub kind: SimpleTypeKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimpleTypeKind {
    Real(RealType),
    Integer(IntegerType),
    Boolean(Empty),
    String(Empty),
    Enumeration(EnumerationType),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Empty {}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RealType {
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct IntegerType {
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct EnumerationType {
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "Item", default)]
    pub items: Vec<EnumerationItem>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnumerationItem {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@value")]
    pub value: i32,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct LogCategories {
    #[serde(rename = "Category", default)]
    pub categories: Vec<Category>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Category {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct DefaultExperiment {
    #[serde(
        rename = "@startTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_time: Option<f64>,
    #[serde(rename = "@stopTime", default, skip_serializing_if = "Option::is_none")]
    pub stop_time: Option<f64>,
    #[serde(
        rename = "@tolerance",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub tolerance: Option<f64>,
    #[serde(rename = "@stepSize", default, skip_serializing_if = "Option::is_none")]
    pub step_size: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalarVariable {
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
    #[serde(rename = "$value")]
    pub kind: VariableKind,
    /// Tool-specific `<Annotations>` of the variable: accepted on reading, never written.
    #[serde(rename = "Annotations", default, skip_serializing)]
    pub annotations: Option<Empty>,
}

impl ScalarVariable {
    /// The causality with the FMI 2.0 default ("local") applied.
    pub fn causality(&self) -> &str {
        self.causality.as_deref().unwrap_or("local")
    }
    /// The variability with the FMI 2.0 default ("continuous") applied.
    pub fn variability(&self) -> &str {
        self.variability.as_deref().unwrap_or("continuous")
    }
    /// Name of the type element: Real, Integer, Boolean, String or Enumeration.
    pub fn type_name(&self) -> &'static str {
        match self.kind {
            VariableKind::Real(_) => "Real",
            VariableKind::Integer(_) => "Integer",
            VariableKind::Boolean(_) => "Boolean",
            VariableKind::String(_) => "String",
            VariableKind::Enumeration(_) => "Enumeration",
        }
    }
    /// The unit of a Real variable (its own, else that of its declared type).
    pub fn unit<'a>(&'a self, md: &'a ModelDescription) -> Option<&'a str> {
        let VariableKind::Real(r) = &self.kind else {
            return None;
        };
        if let Some(u) = &r.unit {
            return Some(u);
        }
        let declared = r.declared_type.as_deref()?;
        md.type_definitions
            .as_ref()?
            .simple_types
            .iter()
            .find(|t| t.name == declared)
            .and_then(|t| match &t.kind {
                SimpleTypeKind::Real(rt) => rt.unit.as_deref(),
                _ => None,
            })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VariableKind {
    Real(RealVar),
    Integer(IntegerVar),
    Boolean(BooleanVar),
    String(StringVar),
    Enumeration(EnumerationVar),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RealVar {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    #[serde(rename = "@nominal", default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<f64>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    #[serde(
        rename = "@derivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivative: Option<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct IntegerVar {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct BooleanVar {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StringVar {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct EnumerationVar {
    #[serde(rename = "@declaredType")]
    pub declared_type: String,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ModelStructure {
    #[serde(rename = "Outputs", default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Unknowns>,
    #[serde(
        rename = "Derivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivatives: Option<Unknowns>,
    #[serde(
        rename = "InitialUnknowns",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub initial_unknowns: Option<Unknowns>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Unknowns {
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

/// One `<Unknown>`: `index` is 1-based into ModelVariables. `dependencies` absent means
/// "depends on all knowns"; present and empty means "depends on none" (FMI 2.0, 2.2.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    #[serde(rename = "@index")]
    pub index: u32,
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies: Option<IndexList>,
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies_kind: Option<String>,
}

/// A whitespace-separated list of 1-based variable indices, as in `dependencies="1 2 5"`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct IndexList(pub Vec<u32>);

impl Serialize for IndexList {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let text: Vec<String> = self.0.iter().map(u32::to_string).collect();
        s.serialize_str(&text.join(" "))
    }
}

impl<'de> Deserialize<'de> for IndexList {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.split_whitespace()
            .map(|t| {
                t.parse::<u32>()
                    .map_err(|_| serde::de::Error::custom(format!("bad index `{t}` in list")))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(IndexList)
    }
}

/// Errors reading or writing a model description.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    /// The standard it was read as ("2.0", "3.0") and what is wrong.
    #[error("modelDescription.xml is not valid FMI {0} XML: {1}")]
    Parse(&'static str, String),
    #[error("modelDescription.xml could not be written: {0}")]
    Write(String),
    #[error("unsupported fmiVersion \"{0}\" (this importer reads FMI 2.0 and 3.0)")]
    Version(String),
}

impl ModelDescription {
    /// Parses a model description and checks that it is FMI 2.0.
    pub fn from_xml(xml: &str) -> Result<Self, DescriptionError> {
        // The version first, so that an FMI 1.0 or 3.0 file gets a clear answer rather than
        // the first structural difference.
        #[derive(Deserialize)]
        struct VersionOnly {
            #[serde(rename = "@fmiVersion")]
            fmi_version: String,
        }
        let v: VersionOnly = quick_xml::de::from_str(xml)
            .map_err(|e| DescriptionError::Parse("2.0", e.to_string()))?;
        if !v.fmi_version.starts_with("2.") {
            return Err(DescriptionError::Version(v.fmi_version));
        }
        quick_xml::de::from_str(xml).map_err(|e| DescriptionError::Parse("2.0", e.to_string()))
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
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables
            .variables
            .iter()
            .find(|v| v.name == name)
    }

    /// Value references of the Real variables with this causality ("input", "output", ...).
    pub fn real_refs(&self, causality: &str) -> Vec<u32> {
        self.model_variables
            .variables
            .iter()
            .filter(|v| v.causality() == causality && matches!(v.kind, VariableKind::Real(_)))
            .map(|v| v.value_reference)
            .collect()
    }

    /// The unit definition with this name.
    pub fn unit(&self, name: &str) -> Option<&Unit> {
        self.unit_definitions
            .as_ref()?
            .units
            .iter()
            .find(|u| u.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A description written the way other tools write them: both interfaces with source
    /// files, declared types carrying the unit, vendor annotations, per-variable annotations,
    /// default causality/variability, `derivative`/`reinit`, Boolean `1`/`0` starts.
    const FOREIGN: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Pendulum" guid="{11111111-2222-3333-4444-555555555555}"
    generationTool="SomeTool 4.2" numberOfEventIndicators="1" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="Pendulum"><SourceFiles><File name="all.c"/></SourceFiles></ModelExchange>
  <CoSimulation modelIdentifier="Pendulum" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="false"><SourceFiles><File name="all.c"/></SourceFiles></CoSimulation>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.2957795130823"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Angle"><Real quantity="Angle" unit="rad"/></SimpleType>
    <SimpleType name="Mode"><Enumeration><Item name="off" value="1"/><Item name="on" value="2" description="running"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-6"/>
  <VendorAnnotations><Tool name="SomeTool"><anything goes="here"/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="phi" valueReference="0" causality="output" initial="exact">
      <Real declaredType="Angle" start="0.5"/>
      <Annotations><Tool name="SomeTool"><x/></Tool></Annotations>
    </ScalarVariable>
    <ScalarVariable name="der(phi)" valueReference="1"><Real derivative="1" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="damped" valueReference="0" causality="parameter" variability="fixed"><Boolean start="1"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="tunable"><Enumeration declaredType="Mode" start="2"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed"><String start="a &amp; b"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="5" variability="constant"><Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies="" /></Outputs>
    <Derivatives><Unknown index="2" dependencies="1" dependenciesKind="dependent"/></Derivatives>
    <InitialUnknowns><Unknown index="2"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_descriptions_written_by_other_tools() {
        let md = ModelDescription::from_xml(FOREIGN).unwrap();
        assert_eq!(md.model_name, "Pendulum");
        assert_eq!(
            md.model_exchange.as_ref().unwrap().model_identifier,
            "Pendulum"
        );
        let cs = md.co_simulation.as_ref().unwrap();
        assert_eq!(cs.can_get_and_set_fmu_state, Some(false));
        let phi = md.variable("phi").unwrap();
        assert_eq!(phi.unit(&md), Some("rad"), "unit through the declared type");
        assert_eq!(phi.variability(), "continuous");
        let der = md.variable("der(phi)").unwrap();
        assert_eq!(der.causality(), "local");
        assert!(matches!(&der.kind, VariableKind::Real(r) if r.derivative == Some(1)));
        assert!(matches!(
            &md.variable("damped").unwrap().kind,
            VariableKind::Boolean(b) if b.start == Some(true)
        ));
        assert!(matches!(
            &md.variable("mode").unwrap().kind,
            VariableKind::Enumeration(e) if e.start == Some(2) && e.declared_type == "Mode"
        ));
        assert!(matches!(
            &md.variable("label").unwrap().kind,
            VariableKind::String(s) if s.start.as_deref() == Some("a & b")
        ));
        let out = &md.model_structure.outputs.as_ref().unwrap().unknowns[0];
        assert_eq!(
            out.dependencies,
            Some(IndexList(vec![])),
            "empty, not absent"
        );
        let deriv = &md.model_structure.derivatives.as_ref().unwrap().unknowns[0];
        assert_eq!(deriv.dependencies, Some(IndexList(vec![1])));
        let init = &md
            .model_structure
            .initial_unknowns
            .as_ref()
            .unwrap()
            .unknowns[0];
        assert_eq!(init.dependencies, None, "absent: depends on all knowns");
        let degc = md.unit("degC").unwrap().base_unit.as_ref().unwrap();
        assert_eq!((degc.k, degc.offset), (1, Some(273.15)));
        assert!(phi.annotations.is_some());
        // what we read, we write back and read again unchanged (but for annotations)
        let again = ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap();
        let mut without = md.clone();
        for v in &mut without.model_variables.variables {
            v.annotations = None;
        }
        assert_eq!(without, again);
    }

    #[test]
    fn refuses_other_versions_and_broken_xml() {
        let v3 = FOREIGN.replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\"");
        assert!(matches!(
            ModelDescription::from_xml(&v3),
            Err(DescriptionError::Version(v)) if v == "3.0"
        ));
        let truncated = &FOREIGN[..FOREIGN.len() / 2];
        assert!(matches!(
            ModelDescription::from_xml(truncated),
            Err(DescriptionError::Parse("2.0", _))
        ));
        let no_vars = FOREIGN.replace("ModelVariables", "ModelVariablesX");
        assert!(ModelDescription::from_xml(&no_vars).is_err());
    }
}
