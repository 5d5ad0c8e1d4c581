//! Synthetic scenes: from a box list or a random arrangement, through the physics twin and the
//! renderer, to a scene with ground-truth support relations.

pub mod agreement;
pub mod boxes;
pub mod build;
pub mod dataset;
pub mod generate;

pub use boxes::{BoxesSpec, SpecBox, load_boxes, parse_boxes, to_boxes_json};
pub use build::{BuildError, BuildOptions, build_scene};
pub use generate::{Arrangement, BOX_TYPES, GenerateError, GenerateOptions, generate};
