//! The importer: open any FMI 2.0 Co-Simulation FMU and drive it through a safe API.
//!
//! [`Fmu::open`] unzips the archive (or takes an extracted folder), reads and checks
//! `modelDescription.xml` (fmiVersion 2.0, a CoSimulation element), loads
//! `binaries/linux64/<modelIdentifier>.so` with `dlopen(RTLD_NOW | RTLD_LOCAL)` and resolves
//! all 34 Co-Simulation functions (a missing one is an error naming it). [`Instance`] wraps one
//! `fmi2Component`: every call checks the returned status and, on failure, returns an error
//! carrying what the FMU logged about it. Instances are freed on drop, FMU states too.
//!
//! The logger handed to the FMU is a C shim (`logger_shim.c`) that formats the variadic
//! message and passes the text to [`skipsim_fmi2_log_sink`], which stores it per instance.

#![allow(non_upper_case_globals, non_snake_case)] // FMI names are the standard's

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};

use crate::description::{DescriptionError, ModelDescription};
use crate::ffi::*;
use crate::fmi3::ffi::*;
use crate::import3::{Layout, Ty as Ty3};
use crate::uri::path_to_file_uri;

/// Errors opening an FMU or calling it.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{path}: {message}")]
    Open { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Description {
        path: PathBuf,
        source: DescriptionError,
    },
    #[error("{path}: cannot load the shared library: {message}")]
    Load { path: PathBuf, message: String },
    #[error("{path}: the library does not export {symbol}")]
    Symbol { path: PathBuf, symbol: String },
    #[error("{instance}: {function} returned {status}{}", log_suffix(.log))]
    Call {
        instance: String,
        function: &'static str,
        status: &'static str,
        log: Vec<String>,
    },
    #[error("{instance}: {function} refused before calling the FMU: {message}")]
    Argument {
        instance: String,
        function: &'static str,
        message: String,
    },
    #[error(
        "{instance}: {function} did not return within {timeout_s} s; the instance is abandoned \
         (the call may still be running: the instance is never called again nor freed)"
    )]
    Timeout {
        instance: String,
        function: &'static str,
        timeout_s: f64,
    },
    #[error("{instance}: {function} refused: the instance was abandoned after a call timed out")]
    Abandoned {
        instance: String,
        function: &'static str,
    },
}

/// What an archive (an FMU, an SSP) may unpack to: beyond it the unpacking stops with an
/// error before the disk fills. The defaults are generous for FMUs (this project's largest is
/// about 10 MB unpacked); `SKIPSIM_UNPACK_MAX_MB`, `SKIPSIM_UNPACK_MAX_ENTRIES` and
/// `SKIPSIM_UNPACK_MAX_RATIO` override them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnpackLimits {
    /// Total bytes written.
    pub max_bytes: u64,
    /// Entries (files and folders).
    pub max_entries: usize,
    /// Unpacked bytes per compressed byte of an entry, once it exceeds `RATIO_FLOOR`.
    pub max_ratio: u64,
}

/// Entries smaller than this are never refused for their compression ratio (small files of
/// zeros compress very well legitimately).
const RATIO_FLOOR: u64 = 16 << 20;

impl Default for UnpackLimits {
    fn default() -> Self {
        UnpackLimits {
            max_bytes: 1 << 30,
            max_entries: 10_000,
            max_ratio: 200,
        }
    }
}

impl UnpackLimits {
    /// The defaults with the environment's overrides; a value that is not a whole number
    /// above 0 (`abc`, `-1`, `nan`, `0`) or too large is refused naming the variable.
    pub fn from_env() -> Result<Self, String> {
        let get = |k: &str| -> Result<Option<u64>, String> {
            match std::env::var(k) {
                Err(std::env::VarError::NotPresent) => Ok(None),
                Err(std::env::VarError::NotUnicode(v)) => {
                    Err(format!("{k} = {v:?}: expected a whole number above 0"))
                }
                Ok(v) => match v.trim().parse::<u64>() {
                    Ok(n) if n > 0 => Ok(Some(n)),
                    _ => Err(format!("{k} = `{v}`: expected a whole number above 0")),
                },
            }
        };
        let d = UnpackLimits::default();
        let max_bytes = match get("SKIPSIM_UNPACK_MAX_MB")? {
            None => d.max_bytes,
            Some(mb) => mb.checked_mul(1 << 20).ok_or_else(|| {
                format!(
                    "SKIPSIM_UNPACK_MAX_MB = {mb}: expected at most {} (MB)",
                    u64::MAX >> 20
                )
            })?,
        };
        let max_entries = match get("SKIPSIM_UNPACK_MAX_ENTRIES")? {
            None => d.max_entries,
            Some(n) => usize::try_from(n)
                .map_err(|_| format!("SKIPSIM_UNPACK_MAX_ENTRIES = {n}: too large"))?,
        };
        Ok(UnpackLimits {
            max_bytes,
            max_entries,
            max_ratio: get("SKIPSIM_UNPACK_MAX_RATIO")?.unwrap_or(d.max_ratio),
        })
    }
}

/// Unpacks `zip` into `dir` within `limits`. Refused: entries whose path leaves `dir`
/// (absolute, `..`), symbolic links, more entries or bytes than allowed, an entry that
/// expands more than `max_ratio` times (a zip bomb). Sizes are counted as bytes are written,
/// not taken from the archive's headers (which can lie).
pub fn unpack<R: std::io::Read + std::io::Seek>(
    zip: &mut zip::ZipArchive<R>,
    dir: &Path,
    limits: &UnpackLimits,
) -> Result<(), String> {
    use std::io::Read;
    if zip.len() > limits.max_entries {
        return Err(format!(
            "{} entries, more than the {} allowed (SKIPSIM_UNPACK_MAX_ENTRIES)",
            zip.len(),
            limits.max_entries
        ));
    }
    let mut written = 0u64;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| format!("entry {i}: {e}"))?;
        let name = entry
            .name()
            .map_err(|e| format!("entry {i}: {e}"))?
            .to_string();
        let Some(rel) = entry.enclosed_name() else {
            return Err(format!("entry `{name}` leaves the archive's folder"));
        };
        if entry.is_symlink() {
            return Err(format!("entry `{name}` is a symbolic link"));
        }
        let out = dir.join(rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
            continue;
        }
        if let Some(parent) = out.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        }
        let room = limits.max_bytes - written;
        let by_ratio = entry
            .compressed_size()
            .saturating_mul(limits.max_ratio)
            .max(RATIO_FLOOR);
        let cap = room.min(by_ratio);
        let mut file =
            std::fs::File::create(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let n = std::io::copy(&mut (&mut entry).take(cap + 1), &mut file)
            .map_err(|e| format!("entry `{name}`: {e}"))?;
        if n > cap {
            drop(file);
            let _ = std::fs::remove_file(&out);
            return Err(if cap == room {
                format!(
                    "entry `{name}` takes the archive past {} MB unpacked (SKIPSIM_UNPACK_MAX_MB)",
                    limits.max_bytes >> 20
                )
            } else {
                format!(
                    "entry `{name}` expands more than {} times its {} compressed bytes \
                     (a zip bomb? SKIPSIM_UNPACK_MAX_RATIO)",
                    limits.max_ratio,
                    entry.compressed_size()
                )
            });
        }
        written += n;
    }
    Ok(())
}

/// Booleans converted to and from the C type per call of fmi2Get/SetBoolean, on the stack.
pub const BOOLEAN_CHUNK: usize = 32;

fn log_suffix(log: &[String]) -> String {
    if log.is_empty() {
        String::new()
    } else {
        format!(": {}", log.join("; "))
    }
}

/// Name of an fmi2Status value.
pub fn status_name(s: fmi2Status) -> &'static str {
    match s {
        fmi2OK => "fmi2OK",
        fmi2Warning => "fmi2Warning",
        fmi2Discard => "fmi2Discard",
        fmi2Error => "fmi2Error",
        fmi2Fatal => "fmi2Fatal",
        fmi2Pending => "fmi2Pending",
        _ => "an invalid fmi2Status",
    }
}

/// A loader error with its cause: libloading's own text is only "dlopen failed", the
/// reason (`dlerror`: a missing file, an undefined symbol, a wrong architecture) is its
/// source.
fn dl_error(e: &libloading::Error) -> String {
    match std::error::Error::source(e) {
        Some(cause) => format!("{e}: {cause}"),
        None => e.to_string(),
    }
}

/// Name of an fmi3Status value.
pub fn status_name3(s: fmi3Status) -> &'static str {
    match s {
        fmi3OK => "fmi3OK",
        fmi3Warning => "fmi3Warning",
        fmi3Discard => "fmi3Discard",
        fmi3Error => "fmi3Error",
        fmi3Fatal => "fmi3Fatal",
        _ => "an invalid fmi3Status",
    }
}

/// One message the FMU logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    pub message: String,
}

impl std::fmt::Display for LogRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{}] {} ({}): {}",
            status_name(self.status),
            self.instance,
            self.category,
            self.message
        )
    }
}

/// Where an instance's log messages go: kept in order, optionally echoed to stderr.
#[derive(Debug, Default)]
pub struct LogSink {
    /// All records, and how many of them an error has already quoted.
    records: Mutex<(Vec<LogRecord>, usize)>,
    echo: bool,
}

/// # Safety
/// Called by the C shim with `env` = a live `LogSink` and valid C strings (or null).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn skipsim_fmi2_log_sink(
    env: fmi2ComponentEnvironment,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: the FMU passes NUL-terminated strings.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        // SAFETY: env is the LogSink this importer registered for the instance.
        let sink = unsafe { &*(env as *const LogSink) };
        let rec = LogRecord {
            instance: text(instance),
            status,
            category: text(category),
            message: text(message),
        };
        if sink.echo {
            eprintln!("{rec}");
        }
        if let Ok(mut r) = sink.records.lock() {
            r.0.push(rec);
        }
    });
}

unsafe extern "C" {
    fn skipsim_fmi2_logger(
        env: fmi2ComponentEnvironment,
        instance: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

unsafe extern "C" fn alloc_cb(n: usize, size: usize) -> *mut c_void {
    // SAFETY: plain libc calloc.
    unsafe { calloc(n, size) }
}

unsafe extern "C" fn free_cb(p: *mut c_void) {
    // SAFETY: pointers from alloc_cb (or null, which free accepts).
    unsafe { free(p) }
}

macro_rules! api {
    ($api:ident { $($name:ident : $ty:ty),* $(,)? }) => {
        /// The resolved functions of one loaded FMU library.
        #[allow(non_snake_case)]
        pub struct $api {
            $(pub $name: $ty,)*
            _lib: Library,
        }

        impl $api {
            fn load(path: &Path) -> Result<$api, ImportError> {
                // SAFETY: loading a library runs its initialisers; that is what importing an
                // FMU means. RTLD_LOCAL keeps its symbols apart from other FMUs'.
                let lib = unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }.map_err(|e| {
                    ImportError::Load { path: path.to_path_buf(), message: dl_error(&e) }
                })?;
                $(
                    // SAFETY: the symbol is declared with its fmi2FunctionTypes.h signature.
                    let $name: $ty = unsafe {
                        *lib.get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                            .map_err(|_| ImportError::Symbol {
                                path: path.to_path_buf(),
                                symbol: stringify!($name).to_string(),
                            })?
                    };
                )*
                Ok($api { $($name,)* _lib: lib })
            }
        }
    };
}

api! { Api {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
} }

api! { Api3 {
    fmi3GetVersion: fmi3GetVersionTYPE,
    fmi3SetDebugLogging: fmi3SetDebugLoggingTYPE,
    fmi3InstantiateCoSimulation: fmi3InstantiateCoSimulationTYPE,
    fmi3FreeInstance: fmi3FreeInstanceTYPE,
    fmi3EnterInitializationMode: fmi3EnterInitializationModeTYPE,
    fmi3ExitInitializationMode: fmi3InstanceTYPE,
    fmi3Terminate: fmi3InstanceTYPE,
    fmi3Reset: fmi3InstanceTYPE,
    fmi3GetFloat64: fmi3GetFloat64TYPE,
    fmi3GetInt32: fmi3GetInt32TYPE,
    fmi3GetInt64: fmi3GetInt64TYPE,
    fmi3GetBoolean: fmi3GetBooleanTYPE,
    fmi3GetString: fmi3GetStringTYPE,
    fmi3SetFloat64: fmi3SetFloat64TYPE,
    fmi3SetInt32: fmi3SetInt32TYPE,
    fmi3SetInt64: fmi3SetInt64TYPE,
    fmi3SetBoolean: fmi3SetBooleanTYPE,
    fmi3SetString: fmi3SetStringTYPE,
    fmi3GetFMUState: fmi3GetFMUStateTYPE,
    fmi3SetFMUState: fmi3SetFMUStateTYPE,
    fmi3FreeFMUState: fmi3FreeFMUStateTYPE,
    fmi3SerializedFMUStateSize: fmi3SerializedFMUStateSizeTYPE,
    fmi3SerializeFMUState: fmi3SerializeFMUStateTYPE,
    fmi3DeserializeFMUState: fmi3DeserializeFMUStateTYPE,
    fmi3DoStep: fmi3DoStepTYPE,
} }

/// The loaded library of either standard.
#[derive(Clone)]
pub enum Backend {
    V2(Arc<Api>),
    V3(Arc<Api3>),
}

/// FMI 3.0's logger: not variadic, so no C shim; into the same sink as FMI 2.0's.
///
/// # Safety
/// Called by the FMU with `env` = a live `LogSink` and valid C strings (or null).
unsafe extern "C" fn skipsim_fmi3_log(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    // SAFETY: the same contract, with no instance name (FMI 3.0 does not pass one).
    unsafe { skipsim_fmi2_log_sink(env, std::ptr::null(), status, category, message) }
}

/// An opened FMU: its unpacked files, description and loaded library.
pub struct Fmu {
    root: PathBuf,
    _unpacked: Option<tempfile::TempDir>,
    /// The model description; of an FMI 3.0 FMU, its scalarised view
    /// ([`crate::import3::scalarise`]: arrays as `name[i]` scalars), `fmi_version` "3.0".
    pub description: ModelDescription,
    api: Backend,
    library: PathBuf,
    /// FMI 3.0 FMUs: how the scalarised description maps onto the FMU's own variables.
    pub layout: Option<Arc<Layout>>,
}

/// Options for [`Fmu::instantiate_with`]; the defaults are what an importer should pass.
#[derive(Debug, Clone, Default)]
pub struct InstantiateOptions {
    /// Call with fmi2Instantiate's loggingOn set (debug messages as well as errors).
    pub logging_on: bool,
    /// Echo log messages to stderr as they arrive.
    pub echo_log: bool,
    /// Pass this GUID instead of the description's (to test the FMU's check).
    pub guid: Option<String>,
    /// Pass this resource URI instead of the unpacked `resources/` folder's.
    pub resource_uri: Option<String>,
}

impl Fmu {
    /// Opens a `.fmu` archive (unpacked into a temporary folder removed on drop) or an
    /// already extracted FMU folder.
    pub fn open(path: impl AsRef<Path>) -> Result<Fmu, ImportError> {
        let path = path.as_ref();
        let open_err = |message: String| ImportError::Open {
            path: path.to_path_buf(),
            message,
        };
        let (root, unpacked) = if path.is_dir() {
            (path.to_path_buf(), None)
        } else {
            let file = std::fs::File::open(path).map_err(|e| open_err(e.to_string()))?;
            let mut zip = zip::ZipArchive::new(file)
                .map_err(|e| open_err(format!("not a valid FMU (zip) archive: {e}")))?;
            let dir = tempfile::Builder::new()
                .prefix("skipsim-fmu-")
                .tempdir()
                .map_err(|e| open_err(format!("cannot create a temporary folder: {e}")))?;
            let limits = UnpackLimits::from_env().map_err(open_err)?;
            unpack(&mut zip, dir.path(), &limits)
                .map_err(|e| open_err(format!("cannot unpack: {e}")))?;
            (dir.path().to_path_buf(), Some(dir))
        };
        let md_path = root.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&md_path)
            .map_err(|e| open_err(format!("no readable modelDescription.xml: {e}")))?;
        // the user's file, not the temporary folder it was unpacked into
        let shown = if unpacked.is_some() {
            path.join("modelDescription.xml")
        } else {
            md_path.clone()
        };
        let (description, layout) = match ModelDescription::from_xml(&xml) {
            Ok(d) => (d, None),
            Err(DescriptionError::Version(v)) if v.starts_with("3.") => {
                let m3 = crate::fmi3::description::ModelDescription::from_xml(&xml).map_err(
                    |source| ImportError::Description {
                        path: shown.clone(),
                        source,
                    },
                )?;
                let (view, layout) = crate::import3::scalarise(&m3);
                (view, Some(Arc::new(layout)))
            }
            Err(source) => {
                return Err(ImportError::Description {
                    path: shown,
                    source,
                });
            }
        };
        // FMI 2.0's platform folder and FMI 3.0's platform tuple
        let platform = if layout.is_some() {
            "x86_64-linux"
        } else {
            "linux64"
        };
        let Some(cs) = &description.co_simulation else {
            return Err(open_err(
                "not a Co-Simulation FMU (no CoSimulation element in modelDescription.xml)".into(),
            ));
        };
        let library = root
            .join("binaries")
            .join(platform)
            .join(format!("{}.so", cs.model_identifier));
        if !library.is_file() {
            let found: Vec<String> = std::fs::read_dir(root.join("binaries"))
                .map(|d| {
                    d.filter_map(|e| e.ok())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            return Err(open_err(format!(
                "no binaries/{platform}/{}.so in the FMU (platforms found: {})",
                cs.model_identifier,
                if found.is_empty() {
                    "none".to_string()
                } else {
                    found.join(", ")
                }
            )));
        }
        let text = |p: *const c_char| {
            // SAFETY: a null check, then a C string the library returns (static by the standard).
            (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        };
        if layout.is_some() {
            let api = Api3::load(&library)?;
            // SAFETY: resolved with its declared signature.
            let version = text(unsafe { (api.fmi3GetVersion)() });
            if !version.as_deref().is_some_and(|v| v.starts_with("3.")) {
                return Err(open_err(format!(
                    "the library reports fmiVersion {version:?}, the description 3.0"
                )));
            }
            return Ok(Fmu {
                root,
                _unpacked: unpacked,
                description,
                api: Backend::V3(Arc::new(api)),
                library,
                layout,
            });
        }
        let api = Api::load(&library)?;
        // SAFETY: resolved with their declared signatures.
        let (version, platform) = unsafe {
            (
                text((api.fmi2GetVersion)()),
                text((api.fmi2GetTypesPlatform)()),
            )
        };
        if !version.as_deref().is_some_and(|v| v.starts_with("2.")) {
            return Err(open_err(format!(
                "the library reports fmiVersion {version:?}, the description 2.0"
            )));
        }
        if platform.as_deref() != Some("default") {
            return Err(open_err(format!(
                "the library was built for types platform {platform:?}, not \"default\""
            )));
        }
        Ok(Fmu {
            root,
            _unpacked: unpacked,
            description,
            api: Backend::V2(Arc::new(api)),
            library,
            layout: None,
        })
    }

    /// The folder the FMU is unpacked in.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The shared library that was loaded.
    pub fn library(&self) -> &Path {
        &self.library
    }

    /// The model identifier (name of the shared library).
    pub fn model_identifier(&self) -> &str {
        &self
            .description
            .co_simulation
            .as_ref()
            .expect("checked in open")
            .model_identifier
    }

    /// The value reference of a variable by name, or an error naming the variable.
    pub fn value_reference(&self, name: &str) -> Result<u32, ImportError> {
        self.description
            .variable(name)
            .map(|v| v.value_reference)
            .ok_or_else(|| ImportError::Open {
                path: self.root.clone(),
                message: format!("no variable `{name}` in {}", self.description.model_name),
            })
    }

    pub fn instantiate(&self, name: &str) -> Result<Instance, ImportError> {
        self.instantiate_with(name, &InstantiateOptions::default())
    }

    pub fn instantiate_with(
        &self,
        name: &str,
        opts: &InstantiateOptions,
    ) -> Result<Instance, ImportError> {
        let sink = Box::new(LogSink {
            records: Mutex::new((Vec::new(), 0)),
            echo: opts.echo_log,
        });
        let api = match &self.api {
            Backend::V3(api) => return self.instantiate3(name, opts, api, sink),
            Backend::V2(api) => api,
        };
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(skipsim_fmi2_logger),
            allocateMemory: Some(alloc_cb),
            freeMemory: Some(free_cb),
            stepFinished: None,
            componentEnvironment: &*sink as *const LogSink as *mut c_void,
        });
        let arg_err = |message: String| ImportError::Argument {
            instance: name.to_string(),
            function: "fmi2Instantiate",
            message,
        };
        let c_name = CString::new(name).map_err(|_| arg_err("name contains NUL".into()))?;
        let guid = opts
            .guid
            .clone()
            .unwrap_or_else(|| self.description.guid.clone());
        let c_guid = CString::new(guid).map_err(|_| arg_err("GUID contains NUL".into()))?;
        let uri = opts
            .resource_uri
            .clone()
            .unwrap_or_else(|| path_to_file_uri(&self.root.join("resources")));
        let c_uri = CString::new(uri).map_err(|_| arg_err("URI contains NUL".into()))?;
        // SAFETY: valid strings and callbacks that outlive the instance (owned by it).
        let c = unsafe {
            (api.fmi2Instantiate)(
                c_name.as_ptr(),
                fmi2CoSimulation,
                c_guid.as_ptr(),
                c_uri.as_ptr(),
                &*callbacks,
                fmi2False,
                if opts.logging_on { fmi2True } else { fmi2False },
            )
        };
        if c.is_null() {
            return Err(ImportError::Call {
                instance: name.to_string(),
                function: "fmi2Instantiate",
                status: "NULL",
                log: take_messages(&sink),
            });
        }
        Ok(Instance::new(
            self.api.clone(),
            c,
            name,
            sink,
            Some(callbacks),
            None,
        ))
    }

    /// fmi3InstantiateCoSimulation, without event mode or early return (the master has
    /// neither), the resources folder as a native path with its trailing separator.
    fn instantiate3(
        &self,
        name: &str,
        opts: &InstantiateOptions,
        api: &Api3,
        sink: Box<LogSink>,
    ) -> Result<Instance, ImportError> {
        let arg_err = |message: String| ImportError::Argument {
            instance: name.to_string(),
            function: "fmi3InstantiateCoSimulation",
            message,
        };
        let c_name = CString::new(name).map_err(|_| arg_err("name contains NUL".into()))?;
        let token = opts
            .guid
            .clone()
            .unwrap_or_else(|| self.description.guid.clone());
        let c_token =
            CString::new(token).map_err(|_| arg_err("instantiationToken contains NUL".into()))?;
        let resources = match &opts.resource_uri {
            Some(uri) => crate::uri::file_uri_to_path(uri)
                .map(|p| p.display().to_string())
                .unwrap_or_else(|_| uri.clone()),
            None => format!("{}/", self.root.join("resources").display()),
        };
        let c_res = CString::new(resources).map_err(|_| arg_err("path contains NUL".into()))?;
        // SAFETY: valid strings; the sink outlives the instance (owned by it).
        let c = unsafe {
            (api.fmi3InstantiateCoSimulation)(
                c_name.as_ptr(),
                c_token.as_ptr(),
                c_res.as_ptr(),
                fmi3False,
                if opts.logging_on { fmi3True } else { fmi3False },
                fmi3False,
                fmi3False,
                std::ptr::null(),
                0,
                &*sink as *const LogSink as *mut c_void,
                Some(skipsim_fmi3_log),
                None,
            )
        };
        if c.is_null() {
            return Err(ImportError::Call {
                instance: name.to_string(),
                function: "fmi3InstantiateCoSimulation",
                status: "NULL",
                log: take_messages(&sink),
            });
        }
        let v3 = Some(Box::new(V3 {
            layout: self.layout.clone().unwrap_or_default(),
            experiment: std::cell::Cell::new((None, 0.0, None)),
            initialized: std::cell::Cell::new(false),
            shadow: std::cell::RefCell::new(std::collections::HashMap::new()),
            plans: std::cell::RefCell::new(std::collections::HashMap::new()),
        }));
        Ok(Instance::new(self.api.clone(), c, name, sink, None, v3))
    }
}

/// The messages logged since the last error quoted them (they stay in the log).
fn take_messages(sink: &LogSink) -> Vec<String> {
    sink.records
        .lock()
        .map(|mut r| {
            let (records, quoted) = &mut *r;
            let new = records[*quoted..]
                .iter()
                .map(|m| m.message.clone())
                .collect();
            *quoted = records.len();
            new
        })
        .unwrap_or_default()
}

/// Reads the FMI 2.0 model description a skipsim FMU library carries
/// (`skipsim_fmi2_model_description`), for the packager.
pub fn embedded_description(library: &Path) -> Result<String, ImportError> {
    embedded(library, "skipsim_fmi2_model_description")
}

/// Reads the FMI 3.0 model description a skipsim FMU library carries
/// (`skipsim_fmi3_model_description`, from [`crate::export_fmu3!`]), for the packager.
pub fn embedded_description3(library: &Path) -> Result<String, ImportError> {
    embedded(library, "skipsim_fmi3_model_description")
}

fn embedded(library: &Path, symbol: &str) -> Result<String, ImportError> {
    // SAFETY: as in Api::load.
    let lib = unsafe { Library::open(Some(library), RTLD_NOW | RTLD_LOCAL) }.map_err(|e| {
        ImportError::Load {
            path: library.to_path_buf(),
            message: dl_error(&e),
        }
    })?;
    type Describe = unsafe extern "C" fn(*mut c_char, usize) -> usize;
    // SAFETY: the signature the export macro gives this symbol.
    let f: Describe = unsafe {
        *lib.get::<Describe>(symbol.as_bytes())
            .map_err(|_| ImportError::Symbol {
                path: library.to_path_buf(),
                symbol: symbol.into(),
            })?
    };
    // SAFETY: null buffer asks for the length; then a buffer of length + 1.
    let n = unsafe { f(std::ptr::null_mut(), 0) };
    if n == 0 {
        return Err(ImportError::Load {
            path: library.to_path_buf(),
            message: "the library could not produce its model description".into(),
        });
    }
    let mut buf = vec![0u8; n + 1];
    // SAFETY: buffer of n + 1 bytes.
    unsafe { f(buf.as_mut_ptr() as *mut c_char, buf.len()) };
    buf.truncate(n);
    String::from_utf8(buf).map_err(|_| ImportError::Load {
        path: library.to_path_buf(),
        message: "model description is not UTF-8".into(),
    })
}

/// How a step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOutcome {
    Ok,
    /// fmi2Discard: the FMU did not complete the step (it may be restored from a saved state).
    Discard,
}

/// One instance of an FMU. Not thread-safe; may be moved to another thread.
pub struct Instance {
    api: Backend,
    c: fmi2Component,
    name: String,
    sink: Box<LogSink>,
    /// FMI 2.0's callback struct (FMI 3.0 passes the logger alone).
    _callbacks: Option<Box<fmi2CallbackFunctions>>,
    /// A call did not return within its timeout ([`Instance::do_step_timeout`]): it may still
    /// be running on its thread, so the instance is never called again nor freed, and its
    /// library never unloaded.
    hung: std::cell::Cell<bool>,
    /// The thread [`Instance::do_step_timeout`] calls fmi2DoStep on (started on first use).
    worker: std::cell::OnceCell<Worker>,
    /// An FMI 3.0 instance's side ([`crate::import3`]).
    v3: Option<Box<V3>>,
}

/// How a get or set of scalars reads or writes an FMI 3.0 FMU's variables: the variables'
/// value references, each once; where each scalar's value is in their values laid end to
/// end; how many values they hold.
struct Plan {
    vars: Vec<u32>,
    at: Vec<usize>,
    total: usize,
    /// Every value of the variables is one of the scalars' (a set needs none read first).
    complete: bool,
}

/// [`Plan`]s by function and list of value references.
type Plans =
    std::collections::HashMap<&'static str, std::collections::HashMap<Vec<u32>, Arc<Plan>>>;

/// The plans kept per function (a master uses a handful of lists of value references).
const PLANS: usize = 64;

/// What an FMI 3.0 instance keeps beside the FMU: how its scalars map onto the FMU's
/// variables, the experiment fmi3EnterInitializationMode is given (FMI 3.0 has no
/// fmi3SetupExperiment), and, before initialisation (when FMI 3.0 forbids reading values),
/// the Float64 arrays as set so far, so that setting some of an array's elements sets the
/// rest to what they were.
struct V3 {
    layout: Arc<Layout>,
    /// [`Instance::gather3`]'s plans, per function and list of value references.
    plans: std::cell::RefCell<Plans>,
    experiment: std::cell::Cell<(Option<f64>, f64, Option<f64>)>,
    initialized: std::cell::Cell<bool>,
    shadow: std::cell::RefCell<std::collections::HashMap<u32, Vec<f64>>>,
}

/// A thread that makes an instance's fmi2DoStep calls, one at a time, so that the caller can
/// stop waiting. It ends when its [`Worker::calls`] sender is dropped (with the instance).
struct Worker {
    calls: std::sync::mpsc::SyncSender<(f64, f64)>,
    statuses: std::sync::mpsc::Receiver<fmi2Status>,
}

impl Worker {
    fn start(name: &str, api: Backend, c: fmi2Component) -> std::io::Result<Worker> {
        /// The instance, movable to the worker.
        struct Target(Backend, fmi2Component);
        // SAFETY: an FMI instance may be called from any thread, one call at a time: the
        // owner waits for each call's answer or abandons the instance.
        unsafe impl Send for Target {}
        impl Target {
            fn step(&self, t: f64, h: f64) -> fmi2Status {
                match &self.0 {
                    // SAFETY: a live instance (see above).
                    Backend::V2(api) => unsafe { (api.fmi2DoStep)(self.1, t, h, fmi2True) },
                    Backend::V3(api) => step3(api, self.1, t, h),
                }
            }
        }
        let target = Target(api, c);
        let (calls, requests) = std::sync::mpsc::sync_channel::<(f64, f64)>(1);
        let (answers, statuses) = std::sync::mpsc::sync_channel(1);
        std::thread::Builder::new()
            .name(format!("{name} DoStep"))
            .spawn(move || {
                let target = target;
                while let Ok((t, h)) = requests.recv() {
                    if answers.send(target.step(t, h)).is_err() {
                        return;
                    }
                }
            })?;
        Ok(Worker { calls, statuses })
    }
}

/// fmi3DoStep, its out-arguments read back and dropped: the master has no event mode, and
/// an FMU that asks to terminate says so in its log; the next step tells.
fn step3(api: &Api3, c: fmi3Instance, t: f64, h: f64) -> fmi3Status {
    let (mut event, mut terminate, mut early, mut last) = (fmi3False, fmi3False, fmi3False, t);
    // SAFETY: a live instance and four writable out-arguments.
    unsafe {
        (api.fmi3DoStep)(
            c,
            t,
            h,
            fmi3True,
            &mut event,
            &mut terminate,
            &mut early,
            &mut last,
        )
    }
}

// SAFETY: an FMI 2.0 instance may be used from any thread as long as calls are not concurrent.
// `Instance` is not `Sync` (raw pointers), so its `&self` methods never run concurrently.
unsafe impl Send for Instance {}

/// A saved FMU state, freed when dropped.
pub struct FmuState<'a> {
    inst: &'a Instance,
    ptr: fmi2FMUstate,
}

impl Drop for FmuState<'_> {
    fn drop(&mut self) {
        if self.inst.hung.get() {
            return; // an abandoned instance is not called again: the state is leaked
        }
        // SAFETY: a state this instance created, freed once.
        unsafe {
            match &self.inst.api {
                Backend::V2(api) => (api.fmi2FreeFMUstate)(self.inst.c, &mut self.ptr),
                Backend::V3(api) => (api.fmi3FreeFMUState)(self.inst.c, &mut self.ptr),
            }
        };
    }
}

/// Which standard's function an operation calls: `(FMI 2.0 name, FMI 3.0 name)`.
type Names = (&'static str, &'static str);

impl Instance {
    fn new(
        api: Backend,
        c: fmi2Component,
        name: &str,
        sink: Box<LogSink>,
        callbacks: Option<Box<fmi2CallbackFunctions>>,
        v3: Option<Box<V3>>,
    ) -> Instance {
        Instance {
            api,
            c,
            name: name.to_string(),
            sink,
            _callbacks: callbacks,
            hung: std::cell::Cell::new(false),
            worker: std::cell::OnceCell::new(),
            v3,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The raw component pointer (for tests of the FMU's own checks).
    pub fn raw(&self) -> fmi2Component {
        self.c
    }

    /// The resolved FMI 2.0 library functions (for tests that call the C API directly);
    /// `None` for an FMI 3.0 instance.
    pub fn api(&self) -> Option<&Api> {
        match &self.api {
            Backend::V2(api) => Some(api),
            Backend::V3(_) => None,
        }
    }

    /// The standard the instance speaks: "2.0" or "3.0".
    pub fn fmi_version(&self) -> &'static str {
        match &self.api {
            Backend::V2(_) => "2.0",
            Backend::V3(_) => "3.0",
        }
    }

    /// Takes the messages logged so far.
    pub fn take_log(&self) -> Vec<LogRecord> {
        self.sink
            .records
            .lock()
            .map(|mut r| std::mem::take(&mut *r).0)
            .unwrap_or_default()
    }

    /// The name of an operation's function in this instance's standard.
    fn named(&self, names: Names) -> &'static str {
        match &self.api {
            Backend::V2(_) => names.0,
            Backend::V3(_) => names.1,
        }
    }

    /// Calls the FMU's `function` through `f` unless the instance was abandoned (a step
    /// that did not return in time), and turns an error status into an [`ImportError`] with
    /// the FMU's logged messages.
    fn call(
        &self,
        function: &'static str,
        f: impl FnOnce() -> fmi2Status,
    ) -> Result<fmi2Status, ImportError> {
        self.alive(function)?;
        self.check(function, f())
    }

    fn check(&self, function: &'static str, status: fmi2Status) -> Result<fmi2Status, ImportError> {
        if status == fmi2OK || status == fmi2Warning {
            return Ok(status);
        }
        let status = match &self.api {
            Backend::V2(_) => status_name(status),
            Backend::V3(_) => status_name3(status),
        };
        Err(ImportError::Call {
            instance: self.name.clone(),
            function,
            status,
            log: take_messages(&self.sink),
        })
    }

    fn arg(&self, function: &'static str, message: String) -> ImportError {
        ImportError::Argument {
            instance: self.name.clone(),
            function,
            message,
        }
    }

    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Result<(), ImportError> {
        let f = self.named(("fmi2SetDebugLogging", "fmi3SetDebugLogging"));
        let cats: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).map_err(|_| self.arg(f, "NUL".into())))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<fmi2String> = cats.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: valid instance and array.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2SetDebugLogging)(
                    self.c,
                    if on { fmi2True } else { fmi2False },
                    ptrs.len(),
                    ptrs.as_ptr(),
                ),
                Backend::V3(api) => (api.fmi3SetDebugLogging)(
                    self.c,
                    if on { fmi3True } else { fmi3False },
                    ptrs.len(),
                    ptrs.as_ptr(),
                ),
            }
        })
        .map(drop)
    }

    /// fmi2SetupExperiment; for FMI 3.0 (which has none) kept for
    /// [`Instance::enter_initialization_mode`].
    pub fn setup_experiment(
        &self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(_) => {
                self.alive("fmi3EnterInitializationMode")?;
                if let Some(v3) = &self.v3 {
                    v3.experiment.set((tolerance, start, stop));
                }
                return Ok(());
            }
        };
        // SAFETY: valid instance.
        self.call("fmi2SetupExperiment", || unsafe {
            (api.fmi2SetupExperiment)(
                self.c,
                tolerance.is_some() as fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start,
                stop.is_some() as fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        })
        .map(drop)
    }

    pub fn enter_initialization_mode(&self) -> Result<(), ImportError> {
        match &self.api {
            // SAFETY: valid instance.
            Backend::V2(api) => self.call("fmi2EnterInitializationMode", || unsafe {
                (api.fmi2EnterInitializationMode)(self.c)
            }),
            Backend::V3(api) => {
                let (tolerance, start, stop) = self
                    .v3
                    .as_ref()
                    .map_or((None, 0.0, None), |v| v.experiment.get());
                // SAFETY: valid instance.
                let r = self.call("fmi3EnterInitializationMode", || unsafe {
                    (api.fmi3EnterInitializationMode)(
                        self.c,
                        u8::from(tolerance.is_some()),
                        tolerance.unwrap_or(0.0),
                        start,
                        u8::from(stop.is_some()),
                        stop.unwrap_or(0.0),
                    )
                });
                if r.is_ok()
                    && let Some(v3) = &self.v3
                {
                    v3.initialized.set(true);
                }
                r
            }
        }
        .map(drop)
    }

    pub fn exit_initialization_mode(&self) -> Result<(), ImportError> {
        let f = self.named(("fmi2ExitInitializationMode", "fmi3ExitInitializationMode"));
        // SAFETY: valid instance.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2ExitInitializationMode)(self.c),
                Backend::V3(api) => (api.fmi3ExitInitializationMode)(self.c),
            }
        })
        .map(drop)
    }

    pub fn terminate(&self) -> Result<(), ImportError> {
        let f = self.named(("fmi2Terminate", "fmi3Terminate"));
        // SAFETY: valid instance.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2Terminate)(self.c),
                Backend::V3(api) => (api.fmi3Terminate)(self.c),
            }
        })
        .map(drop)
    }

    pub fn reset(&self) -> Result<(), ImportError> {
        let f = self.named(("fmi2Reset", "fmi3Reset"));
        // SAFETY: valid instance.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2Reset)(self.c),
                Backend::V3(api) => (api.fmi3Reset)(self.c),
            }
        })?;
        if let Some(v3) = &self.v3 {
            v3.initialized.set(false);
            v3.shadow.borrow_mut().clear();
        }
        Ok(())
    }

    /// FMI 3.0: the FMU's variables behind the scalars `vrs`, each once, and where each
    /// scalar's value is in their values laid end to end; every scalar of type `ty`.
    ///
    /// A master asks for the same value references every step: the plan is kept per
    /// function and list of value references (measured: gathering anew each call was 13 % of
    /// the default run on the FMI 3.0 system), at most [`PLANS`] of them per function.
    fn gather3(
        &self,
        v3: &V3,
        function: &'static str,
        vrs: &[u32],
        ty: &[Ty3],
    ) -> Result<Arc<Plan>, ImportError> {
        if let Some(plan) = v3.plans.borrow().get(function).and_then(|m| m.get(vrs)) {
            return Ok(plan.clone());
        }
        for vr in vrs {
            match v3.layout.scalars.get(*vr as usize) {
                None => return Err(self.arg(function, format!("unknown value reference {vr}"))),
                Some(s) if !ty.contains(&s.ty) => {
                    let name = v3.layout.vars.get(&s.vr3).map_or("?", |v| v.name.as_str());
                    return Err(self.arg(
                        function,
                        format!(
                            "value reference {vr} (of `{name}`) is an FMI 3.0 {:?}",
                            s.ty
                        ),
                    ));
                }
                Some(_) => {}
            }
        }
        let (vars, at) = crate::import3::gather(&v3.layout, vrs)
            .map_err(|vr| self.arg(function, format!("unknown value reference {vr}")))?;
        let total = vars
            .iter()
            .map(|vr| v3.layout.vars.get(vr).map_or(1, |v| v.len))
            .sum();
        let mut covered = vec![false; total];
        for &a in &at {
            covered[a] = true;
        }
        let complete = covered.iter().all(|c| *c);
        let plan = Arc::new(Plan {
            vars,
            at,
            total,
            complete,
        });
        let mut plans = v3.plans.borrow_mut();
        let of = plans.entry(function).or_default();
        if of.len() >= PLANS {
            of.clear();
        }
        of.insert(vrs.to_vec(), plan.clone());
        Ok(plan)
    }

    /// FMI 3.0: reads the variables behind `vrs` whole with `get` (value references, their
    /// count, the buffer, its length) and picks each scalar's value.
    fn get3<T: Copy + Default>(
        &self,
        function: &'static str,
        ty: &[Ty3],
        vrs: &[u32],
        out: &mut [T],
        get: impl FnOnce(&[u32], &mut [T]) -> fmi3Status,
    ) -> Result<(), ImportError> {
        let Some(v3) = &self.v3 else {
            return Err(self.arg(function, "not an FMI 3.0 instance".into()));
        };
        self.same_len(function, vrs.len(), out.len())?;
        let plan = self.gather3(v3, function, vrs, ty)?;
        let (vars, at, total) = (&plan.vars, &plan.at, plan.total);
        let mut buf = vec![T::default(); total];
        self.call(function, || get(vars, &mut buf))?;
        for (o, a) in out.iter_mut().zip(at) {
            *o = buf[*a];
        }
        Ok(())
    }

    pub fn get_real(&self, vrs: &[u32]) -> Result<Vec<f64>, ImportError> {
        let mut out = vec![0.0; vrs.len()];
        self.get_real_into(vrs, &mut out).map(|_| out)
    }

    /// fmi2GetReal into `out` (no allocation; for masters that read every step); FMI 3.0:
    /// fmi3GetFloat64 of the arrays the scalars belong to.
    pub fn get_real_into(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(api) => {
                return self.get3("fmi3GetFloat64", &[Ty3::Float64], vrs, out, |v, b| {
                    // SAFETY: arrays of the lengths passed.
                    unsafe {
                        (api.fmi3GetFloat64)(self.c, v.as_ptr(), v.len(), b.as_mut_ptr(), b.len())
                    }
                });
            }
        };
        self.same_len("fmi2GetReal", vrs.len(), out.len())?;
        // SAFETY: arrays of len vrs.len().
        self.call("fmi2GetReal", || unsafe {
            (api.fmi2GetReal)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        })
        .map(drop)
    }

    pub fn get_integer(&self, vrs: &[u32]) -> Result<Vec<i32>, ImportError> {
        let mut out = vec![0; vrs.len()];
        self.get_integer_into(vrs, &mut out).map(|_| out)
    }

    /// fmi2GetInteger into `out` (no allocation); FMI 3.0: fmi3GetInt32 for Int32
    /// variables, fmi3GetInt64 for enumerations.
    pub fn get_integer_into(&self, vrs: &[u32], out: &mut [i32]) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(api) => return self.get_integer3(api, vrs, out),
        };
        self.same_len("fmi2GetInteger", vrs.len(), out.len())?;
        // SAFETY: arrays of len vrs.len().
        self.call("fmi2GetInteger", || unsafe {
            (api.fmi2GetInteger)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        })
        .map(drop)
    }

    fn get_integer3(&self, api: &Api3, vrs: &[u32], out: &mut [i32]) -> Result<(), ImportError> {
        self.same_len("fmi3GetInt32", vrs.len(), out.len())?;
        let Some(v3) = &self.v3 else {
            return Err(self.arg("fmi3GetInt32", "not an FMI 3.0 instance".into()));
        };
        let (enums, ints) = v3.layout.split_enumerations(vrs);
        if !ints.is_empty() {
            let v: Vec<u32> = ints.iter().map(|i| vrs[*i]).collect();
            let mut o = vec![0i32; v.len()];
            self.get3("fmi3GetInt32", &[Ty3::Int32], &v, &mut o, |v, b| {
                // SAFETY: arrays of the lengths passed.
                unsafe { (api.fmi3GetInt32)(self.c, v.as_ptr(), v.len(), b.as_mut_ptr(), b.len()) }
            })?;
            for (i, x) in ints.iter().zip(o) {
                out[*i] = x;
            }
        }
        if !enums.is_empty() {
            let v: Vec<u32> = enums.iter().map(|i| vrs[*i]).collect();
            let mut o = vec![0i64; v.len()];
            self.get3("fmi3GetInt64", &[Ty3::Enumeration], &v, &mut o, |v, b| {
                // SAFETY: arrays of the lengths passed.
                unsafe { (api.fmi3GetInt64)(self.c, v.as_ptr(), v.len(), b.as_mut_ptr(), b.len()) }
            })?;
            for (i, x) in enums.iter().zip(o) {
                out[*i] = i32::try_from(x).map_err(|_| {
                    self.arg(
                        "fmi3GetInt64",
                        format!("enumeration value {x} is beyond an Integer"),
                    )
                })?;
            }
        }
        Ok(())
    }

    pub fn get_boolean(&self, vrs: &[u32]) -> Result<Vec<bool>, ImportError> {
        let mut out = vec![false; vrs.len()];
        self.get_boolean_into(vrs, &mut out).map(|_| out)
    }

    /// fmi2GetBoolean into `out` (no allocation: the C booleans go through a buffer on the
    /// stack, [`BOOLEAN_CHUNK`] at a time); FMI 3.0: fmi3GetBoolean (one-byte booleans).
    pub fn get_boolean_into(&self, vrs: &[u32], out: &mut [bool]) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(api) => {
                let mut bytes = vec![0u8; vrs.len()];
                self.get3(
                    "fmi3GetBoolean",
                    &[Ty3::Boolean],
                    vrs,
                    &mut bytes,
                    |v, b| {
                        // SAFETY: arrays of the lengths passed.
                        unsafe {
                            (api.fmi3GetBoolean)(
                                self.c,
                                v.as_ptr(),
                                v.len(),
                                b.as_mut_ptr(),
                                b.len(),
                            )
                        }
                    },
                )?;
                for (o, b) in out.iter_mut().zip(bytes) {
                    *o = b != 0;
                }
                return Ok(());
            }
        };
        self.same_len("fmi2GetBoolean", vrs.len(), out.len())?;
        let mut buf = [fmi2False; BOOLEAN_CHUNK];
        for (vrs, out) in vrs.chunks(BOOLEAN_CHUNK).zip(out.chunks_mut(BOOLEAN_CHUNK)) {
            // SAFETY: vrs.len() <= BOOLEAN_CHUNK values into buf.
            self.call("fmi2GetBoolean", || unsafe {
                (api.fmi2GetBoolean)(self.c, vrs.as_ptr(), vrs.len(), buf.as_mut_ptr())
            })?;
            for (o, b) in out.iter_mut().zip(&buf) {
                *o = *b != fmi2False;
            }
        }
        Ok(())
    }

    pub fn get_string(&self, vrs: &[u32]) -> Result<Vec<String>, ImportError> {
        let mut out: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        match &self.api {
            Backend::V2(api) => {
                // SAFETY: arrays of len vrs.len(); strings are copied before the next call.
                self.call("fmi2GetString", || unsafe {
                    (api.fmi2GetString)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                })?;
            }
            Backend::V3(api) => {
                let Some(v3) = &self.v3 else {
                    return Err(self.arg("fmi3GetString", "not an FMI 3.0 instance".into()));
                };
                let plan = self.gather3(v3, "fmi3GetString", vrs, &[Ty3::String])?;
                let (vars, at, total) = (&plan.vars, &plan.at, plan.total);
                let mut buf: Vec<fmi3String> = vec![std::ptr::null(); total];
                // SAFETY: arrays of the lengths passed; copied before the next call.
                self.call("fmi3GetString", || unsafe {
                    (api.fmi3GetString)(self.c, vars.as_ptr(), vars.len(), buf.as_mut_ptr(), total)
                })?;
                for (o, a) in out.iter_mut().zip(at) {
                    *o = buf[*a];
                }
            }
        }
        Ok(out
            .into_iter()
            .map(|p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: valid until the next call on this instance.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    /// Value references and values must pair up (checked before any call into the FMU).
    fn same_len(&self, f: &'static str, a: usize, b: usize) -> Result<(), ImportError> {
        if a == b {
            Ok(())
        } else {
            Err(self.arg(f, format!("{a} value references but {b} values")))
        }
    }

    /// FMI 3.0: writes the scalars `vrs` by setting the variables they belong to whole. An
    /// array given in part gets its other elements' current values: read from the FMU once
    /// it is initialised, else (FMI 3.0 forbids reading before) the values set since
    /// instantiation or its start values (Float64 arrays; for other types the whole array
    /// must be given).
    fn set3<T: Copy + Default>(
        &self,
        (function, ty): (&'static str, &[Ty3]),
        vrs: &[u32],
        values: &[T],
        current: impl Fn(&[u32], &mut [T]) -> Result<(), ImportError>,
        remembered: impl Fn(&V3, u32, &mut [T]) -> bool,
        set: impl FnOnce(&[u32], &[T]) -> fmi3Status,
    ) -> Result<Vec<(u32, Vec<T>)>, ImportError> {
        let Some(v3) = &self.v3 else {
            return Err(self.arg(function, "not an FMI 3.0 instance".into()));
        };
        self.same_len(function, vrs.len(), values.len())?;
        let plan = self.gather3(v3, function, vrs, ty)?;
        let (vars, at, total) = (&plan.vars, &plan.at, plan.total);
        let mut buf = vec![T::default(); total];
        if !plan.complete {
            if v3.initialized.get() {
                let all: Vec<u32> = vars
                    .iter()
                    .flat_map(|vr3| {
                        let v = &v3.layout.vars[vr3];
                        v.first..v.first + v.len as u32
                    })
                    .collect();
                current(&all, &mut buf)?;
            } else {
                let mut o = 0;
                for vr3 in vars {
                    let v = &v3.layout.vars[vr3];
                    if !remembered(v3, *vr3, &mut buf[o..o + v.len]) {
                        return Err(self.arg(
                            function,
                            format!(
                                "`{}` is an FMI 3.0 array of {}: before initialisation it is \
                                 set whole (give all its elements)",
                                v.name, v.len
                            ),
                        ));
                    }
                    o += v.len;
                }
            }
        }
        for (a, x) in at.iter().zip(values) {
            buf[*a] = *x;
        }
        self.call(function, || set(vars, &buf))?;
        // the arrays as set, for a later partial set before initialisation (only then)
        let mut whole = Vec::new();
        if v3.initialized.get() {
            return Ok(whole);
        }
        let mut o = 0;
        for vr3 in vars {
            let n = v3.layout.vars[vr3].len;
            whole.push((*vr3, buf[o..o + n].to_vec()));
            o += n;
        }
        Ok(whole)
    }

    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(api) => {
                let whole = self.set3(
                    ("fmi3SetFloat64", &[Ty3::Float64]),
                    vrs,
                    values,
                    |all, buf| self.get_real_into(all, buf),
                    |v3, vr3, buf| {
                        let var = &v3.layout.vars[&vr3];
                        if let Some(x) = v3.shadow.borrow().get(&vr3) {
                            buf.copy_from_slice(x);
                            return true;
                        }
                        let starts: Option<Vec<f64>> =
                            var.starts.iter().map(|s| s.parse().ok()).collect();
                        match starts {
                            Some(x) if x.len() == buf.len() => {
                                buf.copy_from_slice(&x);
                                true
                            }
                            _ => false,
                        }
                    },
                    |v, b| {
                        // SAFETY: arrays of the lengths passed.
                        unsafe {
                            (api.fmi3SetFloat64)(self.c, v.as_ptr(), v.len(), b.as_ptr(), b.len())
                        }
                    },
                )?;
                if let Some(v3) = &self.v3
                    && !v3.initialized.get()
                {
                    v3.shadow.borrow_mut().extend(whole);
                }
                return Ok(());
            }
        };
        self.same_len("fmi2SetReal", vrs.len(), values.len())?;
        // SAFETY: arrays of equal length.
        self.call("fmi2SetReal", || unsafe {
            (api.fmi2SetReal)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
        .map(drop)
    }

    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(api) => return self.set_integer3(api, vrs, values),
        };
        self.same_len("fmi2SetInteger", vrs.len(), values.len())?;
        // SAFETY: arrays of equal length.
        self.call("fmi2SetInteger", || unsafe {
            (api.fmi2SetInteger)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
        .map(drop)
    }

    fn set_integer3(&self, api: &Api3, vrs: &[u32], values: &[i32]) -> Result<(), ImportError> {
        self.same_len("fmi3SetInt32", vrs.len(), values.len())?;
        let Some(v3) = &self.v3 else {
            return Err(self.arg("fmi3SetInt32", "not an FMI 3.0 instance".into()));
        };
        let (enums, ints) = v3.layout.split_enumerations(vrs);
        if !ints.is_empty() {
            let v: Vec<u32> = ints.iter().map(|i| vrs[*i]).collect();
            let x: Vec<i32> = ints.iter().map(|i| values[*i]).collect();
            self.set3(
                ("fmi3SetInt32", &[Ty3::Int32]),
                &v,
                &x,
                |all, buf| self.get_integer_into(all, buf),
                |_, _, _| false,
                |v, b| {
                    // SAFETY: arrays of the lengths passed.
                    unsafe { (api.fmi3SetInt32)(self.c, v.as_ptr(), v.len(), b.as_ptr(), b.len()) }
                },
            )?;
        }
        if !enums.is_empty() {
            let v: Vec<u32> = enums.iter().map(|i| vrs[*i]).collect();
            let x: Vec<i64> = enums.iter().map(|i| i64::from(values[*i])).collect();
            self.set3(
                ("fmi3SetInt64", &[Ty3::Enumeration]),
                &v,
                &x,
                |all, buf| {
                    let mut o = vec![0i32; all.len()];
                    self.get_integer_into(all, &mut o)?;
                    for (b, x) in buf.iter_mut().zip(o) {
                        *b = i64::from(x);
                    }
                    Ok(())
                },
                |_, _, _| false,
                |v, b| {
                    // SAFETY: arrays of the lengths passed.
                    unsafe { (api.fmi3SetInt64)(self.c, v.as_ptr(), v.len(), b.as_ptr(), b.len()) }
                },
            )?;
        }
        Ok(())
    }

    /// fmi2SetBoolean (no allocation: [`BOOLEAN_CHUNK`] values at a time through the stack);
    /// FMI 3.0: fmi3SetBoolean (one-byte booleans).
    pub fn set_boolean(&self, vrs: &[u32], values: &[bool]) -> Result<(), ImportError> {
        let api = match &self.api {
            Backend::V2(api) => api,
            Backend::V3(api) => {
                let bytes: Vec<u8> = values.iter().map(|b| u8::from(*b)).collect();
                return self
                    .set3(
                        ("fmi3SetBoolean", &[Ty3::Boolean]),
                        vrs,
                        &bytes,
                        |all, buf| {
                            let mut o = vec![false; all.len()];
                            self.get_boolean_into(all, &mut o)?;
                            for (b, x) in buf.iter_mut().zip(o) {
                                *b = u8::from(x);
                            }
                            Ok(())
                        },
                        |_, _, _| false,
                        |v, b| {
                            // SAFETY: arrays of the lengths passed.
                            unsafe {
                                (api.fmi3SetBoolean)(
                                    self.c,
                                    v.as_ptr(),
                                    v.len(),
                                    b.as_ptr(),
                                    b.len(),
                                )
                            }
                        },
                    )
                    .map(drop);
            }
        };
        self.same_len("fmi2SetBoolean", vrs.len(), values.len())?;
        let mut buf = [fmi2False; BOOLEAN_CHUNK];
        for (vrs, values) in vrs.chunks(BOOLEAN_CHUNK).zip(values.chunks(BOOLEAN_CHUNK)) {
            for (b, v) in buf.iter_mut().zip(values) {
                *b = *v as fmi2Boolean;
            }
            // SAFETY: vrs.len() <= BOOLEAN_CHUNK values from buf.
            self.call("fmi2SetBoolean", || unsafe {
                (api.fmi2SetBoolean)(self.c, vrs.as_ptr(), vrs.len(), buf.as_ptr())
            })?;
        }
        Ok(())
    }

    pub fn set_string(&self, vrs: &[u32], values: &[&str]) -> Result<(), ImportError> {
        let f = self.named(("fmi2SetString", "fmi3SetString"));
        self.same_len(f, vrs.len(), values.len())?;
        let owned: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s).map_err(|_| self.arg(f, "NUL in string".into())))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
        match &self.api {
            // SAFETY: arrays of equal length; strings live across the call.
            Backend::V2(api) => self
                .call(f, || unsafe {
                    (api.fmi2SetString)(self.c, vrs.as_ptr(), vrs.len(), ptrs.as_ptr())
                })
                .map(drop),
            Backend::V3(api) => self
                .set3(
                    (f, &[Ty3::String]),
                    vrs,
                    &ptrs,
                    |_, _| Err(self.arg(f, "an FMI 3.0 String array is set whole".into())),
                    |_, _, _| false,
                    |v, b| {
                        // SAFETY: arrays of the lengths passed; the strings outlive the call.
                        unsafe {
                            (api.fmi3SetString)(self.c, v.as_ptr(), v.len(), b.as_ptr(), b.len())
                        }
                    },
                )
                .map(drop),
        }
    }

    /// fmi2DoStep (fmi3DoStep). `Ok(StepOutcome::Discard)` when the FMU discarded the step.
    pub fn do_step(&self, t: f64, h: f64) -> Result<StepOutcome, ImportError> {
        let f = self.named(("fmi2DoStep", "fmi3DoStep"));
        self.alive(f)?;
        let s = match &self.api {
            // SAFETY: valid instance.
            Backend::V2(api) => unsafe { (api.fmi2DoStep)(self.c, t, h, fmi2True) },
            Backend::V3(api) => step3(api, self.c, t, h),
        };
        self.step_outcome(s)
    }

    fn step_outcome(&self, s: fmi2Status) -> Result<StepOutcome, ImportError> {
        if s == fmi2Discard {
            return Ok(StepOutcome::Discard);
        }
        self.check(self.named(("fmi2DoStep", "fmi3DoStep")), s)
            .map(|_| StepOutcome::Ok)
    }

    /// fmi2DoStep (fmi3DoStep) on the instance's own worker thread, given up after
    /// `timeout`: then the instance is abandoned ([`ImportError::Timeout`]; every later call
    /// is refused, it is never freed). The hand-over to the worker costs some microseconds
    /// per call, so masters use it only when asked.
    pub fn do_step_timeout(
        &self,
        t: f64,
        h: f64,
        timeout: std::time::Duration,
    ) -> Result<StepOutcome, ImportError> {
        let f = self.named(("fmi2DoStep", "fmi3DoStep"));
        self.alive(f)?;
        if self.worker.get().is_none() {
            let w = Worker::start(&self.name, self.api.clone(), self.c)
                .map_err(|e| self.arg(f, format!("cannot start its thread: {e}")))?;
            let _ = self.worker.set(w);
        }
        let w = self.worker.get().expect("started above");
        if w.calls.send((t, h)).is_err() {
            return Err(self.arg(f, "its worker thread is gone".into()));
        }
        match w.statuses.recv_timeout(timeout) {
            Ok(s) => self.step_outcome(s),
            Err(_) => {
                self.hung.set(true);
                Err(ImportError::Timeout {
                    instance: self.name.clone(),
                    function: f,
                    timeout_s: timeout.as_secs_f64(),
                })
            }
        }
    }

    /// Refuses every call on an abandoned instance (before touching it).
    fn alive(&self, function: &'static str) -> Result<(), ImportError> {
        if self.hung.get() {
            return Err(ImportError::Abandoned {
                instance: self.name.clone(),
                function,
            });
        }
        Ok(())
    }

    /// After a state is restored the values remembered before initialisation may no longer
    /// be the FMU's: forgotten (a partly given array is then read from the FMU).
    fn restored(&self) {
        if let Some(v3) = &self.v3 {
            v3.shadow.borrow_mut().clear();
            v3.initialized.set(true);
        }
    }

    pub fn get_state(&self) -> Result<FmuState<'_>, ImportError> {
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        let f = self.named(("fmi2GetFMUstate", "fmi3GetFMUState"));
        // SAFETY: valid instance; ptr starts null so the FMU allocates.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2GetFMUstate)(self.c, &mut ptr),
                Backend::V3(api) => (api.fmi3GetFMUState)(self.c, &mut ptr),
            }
        })?;
        Ok(FmuState { inst: self, ptr })
    }

    /// Overwrites an existing saved state with the current one.
    pub fn update_state(&self, state: &mut FmuState<'_>) -> Result<(), ImportError> {
        let f = self.named(("fmi2GetFMUstate", "fmi3GetFMUState"));
        // SAFETY: a state of this instance.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2GetFMUstate)(self.c, &mut state.ptr),
                Backend::V3(api) => (api.fmi3GetFMUState)(self.c, &mut state.ptr),
            }
        })
        .map(drop)
    }

    pub fn set_state(&self, state: &FmuState<'_>) -> Result<(), ImportError> {
        let f = self.named(("fmi2SetFMUstate", "fmi3SetFMUState"));
        // SAFETY: a state of this instance.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2SetFMUstate)(self.c, state.ptr),
                Backend::V3(api) => (api.fmi3SetFMUState)(self.c, state.ptr),
            }
        })?;
        self.restored();
        Ok(())
    }

    pub fn serialize_state(&self, state: &FmuState<'_>) -> Result<Vec<u8>, ImportError> {
        let mut size = 0usize;
        let f = self.named(("fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"));
        // SAFETY: a state of this instance.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2SerializedFMUstateSize)(self.c, state.ptr, &mut size),
                Backend::V3(api) => (api.fmi3SerializedFMUStateSize)(self.c, state.ptr, &mut size),
            }
        })?;
        let mut buf = vec![0u8; size];
        let f = self.named(("fmi2SerializeFMUstate", "fmi3SerializeFMUState"));
        // SAFETY: buffer of `size` bytes.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2SerializeFMUstate)(
                    self.c,
                    state.ptr,
                    buf.as_mut_ptr() as *mut fmi2Byte,
                    size,
                ),
                Backend::V3(api) => {
                    (api.fmi3SerializeFMUState)(self.c, state.ptr, buf.as_mut_ptr(), size)
                }
            }
        })?;
        Ok(buf)
    }

    pub fn deserialize_state(&self, bytes: &[u8]) -> Result<FmuState<'_>, ImportError> {
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        let f = self.named(("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"));
        // SAFETY: buffer of bytes.len() bytes.
        self.call(f, || unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2DeSerializeFMUstate)(
                    self.c,
                    bytes.as_ptr() as *const fmi2Byte,
                    bytes.len(),
                    &mut ptr,
                ),
                Backend::V3(api) => {
                    (api.fmi3DeserializeFMUState)(self.c, bytes.as_ptr(), bytes.len(), &mut ptr)
                }
            }
        })?;
        Ok(FmuState { inst: self, ptr })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.hung.get() {
            // the timed-out call may still be running and logging: leak what it can touch
            // (the library, the log sink, the callbacks) instead of freeing it under it
            std::mem::forget(self.api.clone());
            Box::leak(std::mem::take(&mut self.sink));
            if let Some(cb) = self._callbacks.take() {
                Box::leak(cb);
            }
            if let Some(w) = self.worker.take() {
                std::mem::forget(w);
            }
            return;
        }
        // the worker (if any) is idle between calls: dropping it ends its loop
        drop(self.worker.take());
        // SAFETY: the instance is freed exactly once; the sink and callbacks outlive the call.
        unsafe {
            match &self.api {
                Backend::V2(api) => (api.fmi2FreeInstance)(self.c),
                Backend::V3(api) => (api.fmi3FreeInstance)(self.c),
            }
        };
    }
}
