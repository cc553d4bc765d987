//! The FMI 2.0 Co-Simulation layer of skipsim: every FMU and the master use it.
//!
//! - [`ffi`]: the C types of `fmi2TypesPlatform.h` / `fmi2FunctionTypes.h`, by hand.
//! - [`model`]: what a model crate writes: its variable table ([`model::ModelInfo`]) and the
//!   safe [`model::Model`] trait.
//! - [`export`] and [`export_fmu!`]: the glue that serves a `Model` as the 34 `fmi2*`
//!   functions of a Co-Simulation FMU, enforcing the FMI 2.0 call sequence.
//! - [`description`]: `modelDescription.xml` as serde types, written and read.
//! - [`uri`]: `fmuResourceLocation` parsing.
//! - `import` (feature `import`): open an `.fmu`, load its library, and drive it through a
//!   safe [`import::Instance`].
//!
//! All `unsafe` code and all C types of the project live in this crate.

pub mod description;
pub mod export;
pub mod ffi;
#[cfg(feature = "import")]
pub mod import;
pub mod model;
pub mod uri;

pub use description::ModelDescription;
pub use model::{Causality, Context, EventLog, Model, ModelError, ModelInfo, Values};
