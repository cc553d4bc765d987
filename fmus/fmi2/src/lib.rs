//! The FMI 2.0 Co-Simulation layer of skipsim: every FMU and the master use it.
//!
//! - [`ffi`]: the C types of `fmi2TypesPlatform.h` / `fmi2FunctionTypes.h`, by hand.
//! - [`model`]: what a model crate writes: its variable table ([`model::ModelInfo`]) and the
//!   safe [`model::Model`] trait.
//! - [`export`] and [`export_fmu!`]: the glue that serves a `Model` as the 34 `fmi2*`
//!   functions of a Co-Simulation FMU, enforcing the FMI 2.0 call sequence.
//! - [`description`]: `modelDescription.xml` as serde types, written and read.
//! - [`uri`]: `fmuResourceLocation` parsing.
//! - [`fmi3`]: the same models as FMI 3.0 Co-Simulation FMUs ([`export_fmu3!`]) and FMI
//!   3.0's model description; this crate is the C boundary for both standards.
//! - [`counting`]: a counting global allocator for allocation tests.
//! - `import` (feature `import`): open an `.fmu`, load its library, and drive it through a
//!   safe [`import::Instance`].
//!
//! All `unsafe` code and all C types of the project live in this crate: the workspace denies
//! `unsafe_code` everywhere else, and here every `unsafe` block states why it is sound (a
//! `SAFETY:` comment, which clippy's `undocumented_unsafe_blocks` checks).
#![allow(unsafe_code)]
#![deny(clippy::undocumented_unsafe_blocks)]

pub mod counting;
pub mod description;
pub mod export;
pub mod ffi;
pub mod fmi3;
#[cfg(feature = "import")]
pub mod import;
#[cfg(feature = "import")]
pub mod import3;
pub mod model;
pub mod uri;

pub use counting::CountingAllocator;
pub use description::ModelDescription;

/// The FNV-1a offset basis (64 bits): where [`fnv1a`] starts.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a, 64 bits, continuing from `hash` (start from [`FNV_OFFSET`]): stable across Rust
/// versions and platforms, unlike the standard hasher. It tags instances and checksums saved
/// states here, and fingerprints sweeps in the master. Against corruption, not forgery.
pub fn fnv1a(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}
pub use model::{Causality, Context, EventLog, Model, ModelError, ModelInfo, Values};
