//! Support relations: who holds up whom.

pub mod truth;

pub use truth::{GroundTruthParams, ground_truth};
