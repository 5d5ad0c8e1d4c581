//! From boxes to a scene: settle, render, compute ground truth.

use std::collections::BTreeMap;

use serde_json::json;

use super::boxes::BoxesSpec;
use crate::render::{Packaging, SensorModel, render_sensor};
use crate::scene::format::MAX_IMAGE_SIDE;
use crate::scene::{Camera, Object, ObjectId, OrientedBox, Scene, mask_boxes};
use crate::sim::PhysicsTwin;
use crate::support::{GroundTruthParams, ground_truth};

#[derive(Debug, Clone, PartialEq)]
pub struct BuildOptions {
    /// Let physics settle the boxes before rendering (off: render them where they were given).
    pub settle: bool,
    pub width: u32,
    pub height: u32,
    /// The depth camera's profile; `None` renders exact depth.
    pub sensor: Option<SensorModel>,
    /// How the goods look in the colour image.
    pub packaging: Packaging,
    pub truth: GroundTruthParams,
}

impl BuildOptions {
    /// Checks what can be checked before any work is done.
    pub fn check(&self) -> Result<(), BuildError> {
        let side = 1..=MAX_IMAGE_SIDE;
        if side.contains(&self.width) && side.contains(&self.height) {
            Ok(())
        } else {
            Err(BuildError::ImageSize {
                width: self.width,
                height: self.height,
            })
        }
    }
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            settle: true,
            width: 640,
            height: 480,
            sensor: None,
            packaging: Packaging::Plain,
            truth: GroundTruthParams::default(),
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BuildError {
    #[error("the boxes did not come to rest within {seconds} simulated seconds")]
    NotAtRest { seconds: f32 },
    #[error("objects {ids:?} left the shelf while settling")]
    LeftShelf { ids: Vec<ObjectId> },
    #[error("objects {ids:?} are hidden from the camera (no visible pixels)")]
    Hidden { ids: Vec<ObjectId> },
    #[error("image size {width}x{height} is out of range (1 to 16384 pixels a side)")]
    ImageSize { width: u32, height: u32 },
}

/// Tolerance for "still inside the shelf" after settling, metres.
const SHELF_SLACK: f64 = 0.005;

/// Builds a scene from a box list.
pub fn build_scene(spec: &BoxesSpec, opts: &BuildOptions) -> Result<Scene, BuildError> {
    opts.check()?;
    let mut boxes = spec.geometry();
    if opts.settle {
        let mut twin = PhysicsTwin::new(&spec.shelf, &boxes, &opts.truth.sim);
        let settle = twin.settle();
        if !settle.at_rest {
            return Err(BuildError::NotAtRest {
                seconds: opts.truth.sim.max_settle_time,
            });
        }
        boxes = twin.boxes();
        let out: Vec<ObjectId> = boxes
            .iter()
            .filter(|(_, b)| !spec.shelf.contains(&b.center, SHELF_SLACK))
            .map(|(id, _)| *id)
            .collect();
        if !out.is_empty() {
            return Err(BuildError::LeftShelf { ids: out });
        }
    }
    let camera = Camera::default_for(&spec.shelf, opts.width, opts.height);
    let view = render_sensor(
        &camera,
        &spec.shelf,
        &boxes,
        opts.sensor.as_ref(),
        opts.packaging,
    );
    let bboxes = mask_boxes(&view.masks);
    let hidden: Vec<ObjectId> = boxes
        .iter()
        .map(|(id, _)| *id)
        .filter(|id| !bboxes.contains_key(id))
        .collect();
    if !hidden.is_empty() {
        return Err(BuildError::Hidden { ids: hidden });
    }
    let support = ground_truth(&spec.shelf, &boxes, &opts.truth);
    let settled: BTreeMap<ObjectId, OrientedBox> = boxes.into_iter().collect();
    let objects = spec
        .boxes
        .iter()
        .map(|b| Object {
            id: b.id,
            label: b.label.clone(),
            bbox: bboxes[&b.id],
            box3d: Some(settled[&b.id]),
        })
        .collect();
    let mut metadata = BTreeMap::new();
    metadata.insert("settled".to_string(), json!(opts.settle));
    if let Some(n) = &opts.sensor {
        metadata.insert("sensor".to_string(), json!(n.sensor.name()));
        metadata.insert("noise_seed".to_string(), json!(n.seed()));
    }
    Ok(Scene {
        camera,
        shelf: spec.shelf,
        depth: view.depth,
        masks: view.masks,
        rgb: Some(view.rgb),
        objects,
        support,
        metadata,
    })
}
