//! Cairn's domain logic, with no UI: scenes and their files, rendering, the physics twin,
//! support relations, synthetic scene generation.
//!
//! Data flows one way: scene -> perception -> collapse prediction -> support graph -> planner ->
//! plan -> validation in the physics twin. See ARCHITECTURE.md for the map.

pub mod collapse;
pub mod grasp;
pub mod io;
#[cfg(test)]
mod layers;
pub mod perception;
pub mod plan;
pub mod render;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod support;
pub mod synth;
#[cfg(test)]
mod testing;
#[cfg(test)]
mod untrusted_input;
