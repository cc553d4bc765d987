//! The arm-plus-gripper multibody of skipsim and its FMU (`arm.fmu`): the rapier3d-f64 world
//! of iiwa + hand (the WSG 50 or the thrower) + rock + table with the joint servo ([`world`]),
//! the free rock of the `rock_only` scene ([`rock`]) and the FMI adapter ([`fmu`]). The URDFs
//! and `scene.toml` come from the FMU's `resources/` folder (a copy of `models/data`).

pub mod fmu;
pub mod rock;
pub mod swing;
pub mod world;

#[cfg(test)]
mod tests;
