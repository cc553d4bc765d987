//! `fmu-package`: turns the release-built FMU libraries into `.fmu` archives.
//!
//! For each FMU it reads the model description from the built library itself (the
//! `skipsim_fmi2_model_description` symbol the export macro adds), so the shipped XML is always
//! the one the binary checks its GUID against, and writes
//!
//! ```text
//! <out>/<name>.fmu
//!   modelDescription.xml
//!   binaries/linux64/<modelIdentifier>.so
//!   resources/...            (the FMU's data folder, when it has one)
//!   documentation/index.html (variables, units, ranges, capabilities)
//! ```
//!
//! and the same library as an FMI 3.0 FMU (`skipsim_fmi3_model_description`, from
//! `fmi2::export_fmu3!`) in `<out>3/<name>.fmu` (`target/fmu3`, `target/test-fmu3`), with
//! the library in `binaries/x86_64-linux/` as FMI 3.0 names the platform.
//!
//! `scripts/build-fmus.sh` builds the libraries with cargo and then calls this program.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Parser;
use fmi2::description::{ModelDescription, VariableKind};
use zip::write::SimpleFileOptions;

/// The FMUs of the project: FMU name, library (crate lib) name, the folder shipped as
/// `resources/` (if any), output folder.
const FMUS: &[(&str, &str, Option<&str>, &str)] = &[
    ("water", "water_fmu", None, "fmu"),
    ("arm", "arm_fmu", Some("models/data"), "fmu"),
    ("planner", "planner_fmu", Some("models/data"), "fmu"),
    ("dahlquist", "dahlquist", None, "test-fmu"),
    ("mass", "mass", None, "test-fmu"),
    (
        "table",
        "table",
        Some("fmus/testfmus/table/resources"),
        "test-fmu",
    ),
];

#[derive(Parser)]
#[command(about = "Package the built FMU libraries into .fmu archives")]
struct Args {
    /// Cargo's target folder (the libraries are read from <target>/release).
    #[arg(long, default_value = "target")]
    target: PathBuf,
    /// Package only these FMUs (default: all).
    names: Vec<String>,
}

fn main() {
    let args = Args::parse();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut failed = false;
    for (name, lib, resources, out) in FMUS {
        if !args.names.is_empty() && !args.names.iter().any(|n| n == name) {
            continue;
        }
        let so = args.target.join("release").join(format!("lib{lib}.so"));
        let dest = args.target.join(out).join(format!("{name}.fmu"));
        let res = resources.map(|r| root.join(r));
        match package(&so, res.as_deref(), &dest) {
            Ok(md) => println!(
                "{}: {} variables, GUID {}",
                dest.display(),
                md.model_variables.variables.len(),
                md.guid
            ),
            Err(e) => {
                eprintln!("error: packaging {name}: {e}");
                failed = true;
            }
        }
        let dest3 = args
            .target
            .join(format!("{out}3"))
            .join(format!("{name}.fmu"));
        match package3(&so, res.as_deref(), &dest3) {
            Ok(md) => println!(
                "{}: {} variables (FMI 3.0), instantiation token {}",
                dest3.display(),
                md.model_variables.variables.len(),
                md.instantiation_token
            ),
            Err(e) => {
                eprintln!("error: packaging {name} as FMI 3.0: {e}");
                failed = true;
            }
        }
    }
    if args.names.is_empty() {
        match package_systems(&root.join("systems"), &args.target, "fmu", "ssp").and_then(
            |mut a| {
                // the same systems of the FMI 3.0 FMUs
                a.extend(package_systems(
                    &root.join("systems"),
                    &args.target,
                    "fmu3",
                    "ssp3",
                )?);
                Ok(a)
            },
        ) {
            Ok(list) => {
                for l in list {
                    println!("{l}");
                }
            }
            Err(e) => {
                eprintln!("error: packaging the systems: {e}");
                failed = true;
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}

/// Packs every `systems/<name>/SystemStructure.ssd` with the product FMUs it names
/// (`source="resources/<fmu>.fmu"`, taken from `<target>/<fmus>`: `fmu` or, for FMI 3.0,
/// `fmu3`) into `<target>/<out>/<name>.ssp`.
fn package_systems(
    systems: &Path,
    target: &Path,
    fmus: &str,
    out: &str,
) -> Result<Vec<String>, String> {
    let mut done = Vec::new();
    let Ok(entries) = std::fs::read_dir(systems) else {
        return Ok(done);
    };
    let mut dirs: Vec<PathBuf> = entries.filter_map(Result::ok).map(|e| e.path()).collect();
    dirs.sort();
    for dir in dirs {
        let ssd = dir.join("SystemStructure.ssd");
        if !ssd.is_file() {
            continue;
        }
        let text = std::fs::read_to_string(&ssd).map_err(|e| format!("{}: {e}", ssd.display()))?;
        let mut sources: Vec<String> = text
            .split("source=\"")
            .skip(1)
            .filter_map(|rest| rest.split('"').next())
            .map(str::to_string)
            .collect();
        sources.sort();
        sources.dedup();
        let name = dir
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        let dest = target.join(out).join(format!("{name}.ssp"));
        std::fs::create_dir_all(dest.parent().expect("parent"))
            .map_err(|e| format!("{}: {e}", dest.display()))?;
        let file = std::fs::File::create(&dest).map_err(|e| format!("{}: {e}", dest.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
        zip.start_file("SystemStructure.ssd", opts)
            .map_err(|e| e.to_string())?;
        zip.write_all(text.as_bytes()).map_err(|e| e.to_string())?;
        for src in &sources {
            let Some(fmu) = src.strip_prefix("resources/") else {
                return Err(format!(
                    "{}: source `{src}` is not under resources/",
                    ssd.display()
                ));
            };
            let from = target.join(fmus).join(fmu);
            let bytes = std::fs::read(&from).map_err(|e| format!("{}: {e}", from.display()))?;
            zip.start_file(src.as_str(), opts)
                .map_err(|e| e.to_string())?;
            zip.write_all(&bytes).map_err(|e| e.to_string())?;
        }
        zip.finish().map_err(|e| e.to_string())?;
        done.push(format!("{}: {} FMUs", dest.display(), sources.len()));
    }
    Ok(done)
}

fn package(so: &Path, resources: Option<&Path>, dest: &Path) -> Result<ModelDescription, String> {
    let xml = fmi2::import::embedded_description(so).map_err(|e| e.to_string())?;
    let md = ModelDescription::from_xml(&xml).map_err(|e| e.to_string())?;
    let id = md
        .co_simulation
        .as_ref()
        .ok_or("no CoSimulation element")?
        .model_identifier
        .clone();
    if let Some(parent) = dest.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    let tmp = dest.with_extension("fmu.part");
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let err = |e: zip::result::ZipError| e.to_string();
    let io = |e: std::io::Error| e.to_string();
    zip.start_file("modelDescription.xml", opts).map_err(err)?;
    zip.write_all(xml.as_bytes()).map_err(io)?;
    let binary = std::fs::read(so).map_err(|e| format!("{}: {e}", so.display()))?;
    zip.start_file(
        format!("binaries/linux64/{id}.so"),
        opts.unix_permissions(0o755),
    )
    .map_err(err)?;
    zip.write_all(&binary).map_err(io)?;
    if let Some(dir) = resources {
        add_tree(&mut zip, dir, "resources", opts)?;
    }
    zip.start_file("documentation/index.html", opts)
        .map_err(err)?;
    zip.write_all(documentation(&md).as_bytes()).map_err(io)?;
    zip.finish().map_err(err)?;
    std::fs::rename(&tmp, dest).map_err(|e| format!("{}: {e}", dest.display()))?;
    Ok(md)
}

/// The same library as an FMI 3.0 Co-Simulation FMU.
fn package3(
    so: &Path,
    resources: Option<&Path>,
    dest: &Path,
) -> Result<fmi2::fmi3::description::ModelDescription, String> {
    let xml = fmi2::import::embedded_description3(so).map_err(|e| e.to_string())?;
    let md =
        fmi2::fmi3::description::ModelDescription::from_xml(&xml).map_err(|e| e.to_string())?;
    let id = md
        .co_simulation
        .as_ref()
        .ok_or("no CoSimulation element")?
        .model_identifier
        .clone();
    let binary = std::fs::read(so).map_err(|e| format!("{}: {e}", so.display()))?;
    let mut files = vec![
        ("modelDescription.xml".to_string(), xml.into_bytes(), 0o644),
        (format!("binaries/x86_64-linux/{id}.so"), binary, 0o755),
    ];
    files.push((
        "documentation/index.html".to_string(),
        documentation3(&md).into_bytes(),
        0o644,
    ));
    write_zip(dest, &files, resources)?;
    Ok(md)
}

/// Writes `files` (and `resources` as `resources/`) into the archive `dest`, whole or not at
/// all (a temporary file renamed over it).
fn write_zip(
    dest: &Path,
    files: &[(String, Vec<u8>, u32)],
    resources: Option<&Path>,
) -> Result<(), String> {
    if let Some(parent) = dest.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    let tmp = dest.with_extension("fmu.part");
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes, mode) in files {
        zip.start_file(name.as_str(), opts.unix_permissions(*mode))
            .map_err(|e| e.to_string())?;
        zip.write_all(bytes).map_err(|e| e.to_string())?;
    }
    if let Some(dir) = resources {
        add_tree(&mut zip, dir, "resources", opts.unix_permissions(0o644))?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, dest).map_err(|e| format!("{}: {e}", dest.display()))
}

/// The FMI 3.0 FMU's documentation page: its variables with their dimensions.
fn documentation3(md: &fmi2::fmi3::description::ModelDescription) -> String {
    let mut rows = String::new();
    for v in &md.model_variables.variables {
        let (ty, v) = v.parts();
        let dims = v
            .dimensions
            .iter()
            .map(|d| d.start.map(|s| s.to_string()).unwrap_or_default())
            .collect::<Vec<_>>()
            .join(" x ");
        let range = match (&v.min, &v.max) {
            (Some(a), Some(b)) => format!("[{a}, {b}]"),
            _ => String::new(),
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&v.name),
            v.value_reference,
            v.causality.as_deref().unwrap_or("local"),
            v.variability.as_deref().unwrap_or(""),
            ty,
            esc(&dims),
            esc(v.unit.as_deref().unwrap_or("")),
            esc(&format!("{} {range}", v.starts().join(" "))),
            esc(v.description.as_deref().unwrap_or("")),
        ));
    }
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title>\n\
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #ccc;padding:.2em .5em;text-align:left}}</style></head><body>\n\
<h1>{name}</h1><p>{desc}</p>\n<p>FMI 3.0 Co-Simulation (the same library as the FMI 2.0 FMU); \
instantiation token <code>{token}</code>; generated by {tool}. No event mode, no clocks: skips and \
the release are outputs, handled inside fmi3DoStep. An array is one variable: get or set it by its \
value reference with all its values.</p>\n\
<h2>Variables</h2><table><tr><th>name</th><th>vr</th><th>causality</th><th>variability</th>\
<th>type</th><th>dimensions</th><th>unit</th><th>start [range]</th><th>description</th></tr>\n{rows}</table>\n\
<p>Part of skipsim. Out-of-range, non-finite or unknown values are refused with a logged reason.</p>\n</body></html>\n",
        name = esc(&md.model_name),
        desc = esc(md.description.as_deref().unwrap_or("")),
        token = esc(&md.instantiation_token),
        tool = esc(md.generation_tool.as_deref().unwrap_or("")),
    )
}

fn add_tree(
    zip: &mut zip::ZipWriter<std::fs::File>,
    dir: &Path,
    prefix: &str,
    opts: SimpleFileOptions,
) -> Result<(), String> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(Result::ok)
        .collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = format!("{prefix}/{}", e.file_name().to_string_lossy());
        let path = e.path();
        if path.is_dir() {
            add_tree(zip, &path, &name, opts)?;
        } else {
            zip.start_file(name, opts).map_err(|e| e.to_string())?;
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            zip.write_all(&bytes).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A self-contained HTML page describing the FMU's interface.
fn documentation(md: &ModelDescription) -> String {
    let mut rows = String::new();
    for v in &md.model_variables.variables {
        let (start, range) = match &v.kind {
            VariableKind::Real(r) => (
                r.start.map(|s| s.to_string()).unwrap_or_default(),
                match (r.min, r.max) {
                    (Some(a), Some(b)) => format!("[{a}, {b}]"),
                    _ => String::new(),
                },
            ),
            VariableKind::Integer(i) => (
                i.start.map(|s| s.to_string()).unwrap_or_default(),
                match (i.min, i.max) {
                    (Some(a), Some(b)) => format!("[{a}, {b}]"),
                    _ => String::new(),
                },
            ),
            VariableKind::Boolean(b) => (
                b.start.map(|s| s.to_string()).unwrap_or_default(),
                String::new(),
            ),
            VariableKind::String(s) => (s.start.clone().unwrap_or_default(), String::new()),
            VariableKind::Enumeration(e) => (
                e.start.map(|s| s.to_string()).unwrap_or_default(),
                e.declared_type.clone(),
            ),
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&v.name),
            v.value_reference,
            v.causality(),
            v.variability(),
            v.type_name(),
            esc(v.unit(md).unwrap_or("")),
            esc(&format!("{start} {range}")),
            esc(v.description.as_deref().unwrap_or("")),
        ));
    }
    let mut enums = String::new();
    for t in md.type_definitions.iter().flat_map(|t| &t.simple_types) {
        if let fmi2::description::SimpleTypeKind::Enumeration(e) = &t.kind {
            enums.push_str(&format!("<h3>{}</h3><ul>", esc(&t.name)));
            for i in &e.items {
                enums.push_str(&format!(
                    "<li>{} = <code>{}</code>: {}</li>",
                    i.value,
                    esc(&i.name),
                    esc(i.description.as_deref().unwrap_or(""))
                ));
            }
            enums.push_str("</ul>");
        }
    }
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title>\n\
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}table{{border-collapse:collapse}}\
td,th{{border:1px solid #ccc;padding:.2em .5em;text-align:left}}</style></head><body>\n\
<h1>{name}</h1><p>{desc}</p>\n<p>FMI 2.0 Co-Simulation; GUID <code>{guid}</code>; generated by {tool}.\
 Capabilities: variable step size, get/set and serialise FMU state, no directional derivatives,\
 no input interpolation. Several instances per process are supported (no global state).</p>\n\
<h2>Variables</h2><table><tr><th>name</th><th>vr</th><th>causality</th><th>variability</th>\
<th>type</th><th>unit</th><th>start [range]</th><th>description</th></tr>\n{rows}</table>\n\
<h2>Enumerations</h2>{enums}\n<p>Part of skipsim. Out-of-range, non-finite or unknown values are refused with a logged reason.</p>\n</body></html>\n",
        name = esc(&md.model_name),
        desc = esc(md.description.as_deref().unwrap_or("")),
        guid = esc(&md.guid),
        tool = esc(md.generation_tool.as_deref().unwrap_or("")),
    )
}
