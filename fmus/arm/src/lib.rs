//! The arm-plus-gripper multibody of skipsim (work in progress, see issue 3): the rapier3d-f64
//! world of iiwa + WSG 50 + rock + table with the joint servo ([`world`]). The FMU export
//! follows when the model is complete.
#![deny(unsafe_code)]

pub mod rock;
pub mod world;

#[cfg(test)]
mod tests;
