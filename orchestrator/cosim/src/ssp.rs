//! SSP 1.0 system structure: `SystemStructure.ssd` read with quick-xml + serde (components,
//! their connectors, parameter bindings given inline or as `.ssv` files, connections), from a
//! `.ssd` file or an `.ssp` archive (unpacked into a temporary folder).
//!
//! What this master needs of SSP 1.0 is read; anything it cannot honour is refused by name
//! instead of ignored: connections to the system's own connectors, nested systems, signal
//! dictionaries, parameter mappings.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// A value given to a parameter (or a start value).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Real(x) => f.write_str(&fmi2::model::number(*x)),
            Value::Integer(x) => write!(f, "{x}"),
            Value::Boolean(x) => write!(f, "{x}"),
            Value::String(x) => write!(f, "\"{x}\""),
        }
    }
}

/// One component: an FMU and the parameter values bound to it.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentSpec {
    pub name: String,
    /// The FMU file (resolved against the `.ssd`'s folder).
    pub source: PathBuf,
    pub parameters: Vec<(String, Value)>,
}

/// One connection from an output to an input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionSpec {
    pub from: (String, String),
    pub to: (String, String),
}

/// A system read from SSP.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemSpec {
    pub name: String,
    pub components: Vec<ComponentSpec>,
    pub connections: Vec<ConnectionSpec>,
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
}

impl SystemSpec {
    /// One FMU as a system of one component named after its model identifier, with the
    /// FMU's default experiment's start and stop times.
    pub fn of_fmu(path: &Path) -> Result<SystemSpec, fmi2::import::ImportError> {
        let fmu = fmi2::import::Fmu::open(path)?;
        let name = fmu.model_identifier().to_string();
        let de = fmu.description.default_experiment.as_ref();
        Ok(SystemSpec {
            name: name.clone(),
            components: vec![ComponentSpec {
                name,
                source: path.to_path_buf(),
                parameters: Vec::new(),
            }],
            connections: Vec::new(),
            start_time: de.and_then(|d| d.start_time),
            stop_time: de.and_then(|d| d.stop_time),
        })
    }
}

/// Why a system description cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

fn err(path: &Path, message: impl Into<String>) -> SspError {
    SspError::File {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

// ---- the XML, by local names (quick-xml's deserializer drops the `ssd:`/`ssv:` prefixes)

#[derive(Deserialize)]
struct Ssd {
    #[serde(rename = "@name", default)]
    name: Option<String>,
    #[serde(rename = "@version", default)]
    version: Option<String>,
    #[serde(rename = "System")]
    system: XSystem,
    #[serde(rename = "DefaultExperiment", default)]
    default_experiment: Option<XExperiment>,
}

#[derive(Deserialize)]
struct XExperiment {
    #[serde(rename = "@startTime", default)]
    start_time: Option<f64>,
    #[serde(rename = "@stopTime", default)]
    stop_time: Option<f64>,
}

#[derive(Deserialize)]
struct XSystem {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "Connectors", default)]
    connectors: Option<XConnectors>,
    #[serde(rename = "Elements", default)]
    elements: Option<XElements>,
    #[serde(rename = "Connections", default)]
    connections: Option<XConnections>,
}

#[derive(Deserialize)]
struct XElements {
    #[serde(rename = "$value", default)]
    items: Vec<XElement>,
}

#[derive(Deserialize)]
enum XElement {
    Component(XComponent),
    System(serde::de::IgnoredAny),
    SignalDictionaryReference(serde::de::IgnoredAny),
}

#[derive(Deserialize)]
struct XComponent {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@source")]
    source: String,
    #[serde(rename = "@type", default)]
    kind: Option<String>,
    #[serde(rename = "ParameterBindings", default)]
    bindings: Option<XBindings>,
}

#[derive(Deserialize, Default)]
struct XConnectors {
    #[serde(rename = "Connector", default)]
    connectors: Vec<serde::de::IgnoredAny>,
}

#[derive(Deserialize)]
struct XBindings {
    #[serde(rename = "ParameterBinding", default)]
    bindings: Vec<XBinding>,
}

#[derive(Deserialize)]
struct XBinding {
    #[serde(rename = "@source", default)]
    source: Option<String>,
    #[serde(rename = "@prefix", default)]
    prefix: Option<String>,
    #[serde(rename = "ParameterValues", default)]
    values: Option<XParameterValues>,
    #[serde(rename = "ParameterMapping", default)]
    mapping: Option<serde::de::IgnoredAny>,
}

#[derive(Deserialize)]
struct XParameterValues {
    #[serde(rename = "ParameterSet")]
    set: XParameterSet,
}

#[derive(Deserialize)]
struct XParameterSet {
    #[serde(rename = "Parameters", default)]
    parameters: Option<XParameters>,
}

#[derive(Deserialize)]
struct XParameters {
    #[serde(rename = "Parameter", default)]
    parameters: Vec<XParameter>,
}

#[derive(Deserialize)]
struct XParameter {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "$value")]
    value: XValue,
}

#[derive(Deserialize)]
enum XValue {
    Real(XAttr<f64>),
    Integer(XAttr<i64>),
    Boolean(XAttr<bool>),
    String(XAttr<String>),
    Enumeration(XAttr<String>),
}

#[derive(Deserialize)]
struct XAttr<T> {
    #[serde(rename = "@value")]
    value: T,
}

#[derive(Deserialize)]
struct XConnections {
    #[serde(rename = "Connection", default)]
    connections: Vec<XConnection>,
}

#[derive(Deserialize)]
struct XConnection {
    #[serde(rename = "@startElement", default)]
    start_element: Option<String>,
    #[serde(rename = "@startConnector")]
    start_connector: String,
    #[serde(rename = "@endElement", default)]
    end_element: Option<String>,
    #[serde(rename = "@endConnector")]
    end_connector: String,
}

fn parameters(set: XParameterSet, prefix: &str) -> Vec<(String, Value)> {
    set.parameters
        .map(|p| p.parameters)
        .unwrap_or_default()
        .into_iter()
        .map(|p| {
            let v = match p.value {
                XValue::Real(a) => Value::Real(a.value),
                XValue::Integer(a) => Value::Integer(a.value),
                XValue::Boolean(a) => Value::Boolean(a.value),
                XValue::String(a) | XValue::Enumeration(a) => Value::String(a.value),
            };
            (format!("{prefix}{}", p.name), v)
        })
        .collect()
}

/// Reads `SystemStructure.ssd` (or any `.ssd`) at `path`.
pub fn read_ssd(path: &Path) -> Result<SystemSpec, SspError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, e.to_string()))?;
    let ssd: Ssd = quick_xml::de::from_str(&text).map_err(|e| err(path, e.to_string()))?;
    if let Some(v) = &ssd.version
        && !v.starts_with("1.")
    {
        return Err(err(path, format!("SSP version {v} (this reads 1.0)")));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let sys = ssd.system;
    if sys.connectors.is_some_and(|c| !c.connectors.is_empty()) {
        return Err(err(
            path,
            format!(
                "system `{}` has connectors of its own: only connections between components are supported",
                sys.name
            ),
        ));
    }
    let mut components = Vec::new();
    for item in sys.elements.map(|e| e.items).unwrap_or_default() {
        let c = match item {
            XElement::Component(c) => c,
            XElement::System(_) => return Err(err(path, "nested systems are not supported")),
            XElement::SignalDictionaryReference(_) => {
                return Err(err(path, "signal dictionaries are not supported"));
            }
        };
        if let Some(k) = &c.kind
            && k != "application/x-fmu-sharedlibrary"
        {
            return Err(err(
                path,
                format!(
                    "component `{}` has type `{k}`: only FMUs (application/x-fmu-sharedlibrary)",
                    c.name
                ),
            ));
        }
        let mut params = Vec::new();
        for b in c.bindings.map(|b| b.bindings).unwrap_or_default() {
            if b.mapping.is_some() {
                return Err(err(
                    path,
                    format!(
                        "component `{}`: parameter mappings are not supported",
                        c.name
                    ),
                ));
            }
            let prefix = b.prefix.unwrap_or_default();
            match (b.source, b.values) {
                (Some(src), _) => {
                    let ssv = dir.join(&src);
                    let text =
                        std::fs::read_to_string(&ssv).map_err(|e| err(&ssv, e.to_string()))?;
                    let set: XParameterSet =
                        quick_xml::de::from_str(&text).map_err(|e| err(&ssv, e.to_string()))?;
                    params.extend(parameters(set, &prefix));
                }
                (None, Some(values)) => params.extend(parameters(values.set, &prefix)),
                (None, None) => {}
            }
        }
        components.push(ComponentSpec {
            name: c.name,
            source: dir.join(&c.source),
            parameters: params,
        });
    }
    let mut connections = Vec::new();
    for c in sys.connections.map(|c| c.connections).unwrap_or_default() {
        let (Some(from), Some(to)) = (c.start_element, c.end_element) else {
            return Err(err(
                path,
                format!(
                    "connection {} -> {}: connections to the system's own connectors are not supported",
                    c.start_connector, c.end_connector
                ),
            ));
        };
        connections.push(ConnectionSpec {
            from: (from, c.start_connector),
            to: (to, c.end_connector),
        });
    }
    Ok(SystemSpec {
        name: ssd.name.unwrap_or(sys.name),
        components,
        connections,
        start_time: ssd.default_experiment.as_ref().and_then(|d| d.start_time),
        stop_time: ssd.default_experiment.as_ref().and_then(|d| d.stop_time),
    })
}

/// An `.ssp` archive unpacked, or an `.ssd` read in place; the folder lives as long as this.
/// The spec is only lent ([`Loaded::spec`]): its FMU paths point into the unpacked folder, so
/// a spec kept (cloned) must keep its `Loaded` beside it.
pub struct Loaded {
    spec: SystemSpec,
    /// The archive and the temporary folder it was unpacked into.
    unpacked: Option<(PathBuf, tempfile::TempDir)>,
}

impl Loaded {
    /// The system's description, valid while this lives.
    pub fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// A file of the system as its user knows it: inside an `.ssp` archive, the archive's
    /// path and the entry (`target/ssp/rockskip.ssp/resources/arm.fmu`), not the temporary
    /// folder it was unpacked into.
    pub fn user_path(&self, p: &Path) -> PathBuf {
        match &self.unpacked {
            Some((archive, dir)) => match p.strip_prefix(dir.path()) {
                Ok(inside) => archive.join(inside),
                Err(_) => p.to_path_buf(),
            },
            None => p.to_path_buf(),
        }
    }
}

/// Reads an `.ssp` archive (its `SystemStructure.ssd`) or an `.ssd` file.
pub fn load(path: &Path) -> Result<Loaded, SspError> {
    let is_ssp = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"));
    if !is_ssp {
        return Ok(Loaded {
            spec: read_ssd(path)?,
            unpacked: None,
        });
    }
    let file = std::fs::File::open(path).map_err(|e| err(path, e.to_string()))?;
    let mut zip =
        zip::ZipArchive::new(file).map_err(|e| err(path, format!("not an SSP archive: {e}")))?;
    let dir = tempfile::tempdir().map_err(|e| err(path, e.to_string()))?;
    let limits = fmi2::import::UnpackLimits::from_env().map_err(|e| err(path, e))?;
    fmi2::import::unpack(&mut zip, dir.path(), &limits)
        .map_err(|e| err(path, format!("cannot unpack: {e}")))?;
    let ssd = dir.path().join("SystemStructure.ssd");
    if !ssd.is_file() {
        return Err(err(path, "no SystemStructure.ssd in the archive"));
    }
    Ok(Loaded {
        spec: read_ssd(&ssd)?,
        unpacked: Some((path.to_path_buf(), dir)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SSD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="two-masses"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="sys">
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="mass.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="f_in" kind="input"><ssc:Real unit="N"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="a">
                <ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="4"/></ssv:Parameter>
                  <ssv:Parameter name="n"><ssv:Integer value="3"/></ssv:Parameter>
                  <ssv:Parameter name="on"><ssv:Boolean value="true"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" source="sub/mass.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="x" endElement="b" endConnector="x_in"/>
      <ssd:Connection startElement="b" startConnector="f_c" endElement="a" endConnector="f_in"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="5"/>
</ssd:SystemStructureDescription>
"#;

    #[test]
    fn reads_components_parameters_and_connections() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("SystemStructure.ssd");
        std::fs::write(&p, SSD).unwrap();
        let s = read_ssd(&p).unwrap();
        assert_eq!(s.name, "two-masses");
        assert_eq!(s.components.len(), 2);
        assert_eq!(s.components[0].source, dir.path().join("mass.fmu"));
        assert_eq!(s.components[1].source, dir.path().join("sub/mass.fmu"));
        assert_eq!(
            s.components[0].parameters,
            vec![
                ("k".to_string(), Value::Real(4.0)),
                ("n".to_string(), Value::Integer(3)),
                ("on".to_string(), Value::Boolean(true)),
            ]
        );
        assert_eq!(s.connections[1].from, ("b".into(), "f_c".into()));
        assert_eq!(s.stop_time, Some(5.0));
    }

    #[test]
    fn unsupported_or_broken_structures_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.ssd");
        let outer = SSD.replace(
            r#"startElement="a" startConnector="x""#,
            r#"startConnector="x""#,
        );
        std::fs::write(&p, outer).unwrap();
        let e = read_ssd(&p).unwrap_err().to_string();
        assert!(e.contains("system's own connectors"), "{e}");
        std::fs::write(&p, "<ssd:SystemStructureDescription").unwrap();
        let e = read_ssd(&p).unwrap_err().to_string();
        assert!(e.contains("x.ssd"), "{e}");
        let e = load(&dir.path().join("missing.ssp"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("missing.ssp"), "{e}");
    }
}
