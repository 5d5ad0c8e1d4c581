//! Perception: recorded camera frames in (depth images, MCAP recordings), objects out. A frame
//! becomes an ordinary [`Scene`] whose masks, 2D boxes and oriented 3D boxes come from
//! [`segment`], so everything downstream works on it unchanged.

pub mod bag;
pub mod cloud;
pub mod cluster;
mod colour;
pub mod depth;
pub mod evaluate;
mod flush;
pub mod obb;
mod occlusion;
pub mod plane;
pub mod segment;

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde_json::json;

use crate::scene::{Camera, DepthImage, Object, Problem, RgbImage, Scene, Shelf, mask_boxes};
pub use segment::{Method, SegmentParams, Segmentation};

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{0}")]
    Invalid(Problem),
    #[error("cannot read {}: {source}", .path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// One camera frame, before segmentation.
#[derive(Debug, Clone)]
pub struct Frame {
    pub depth: DepthImage,
    pub camera: Camera,
    pub shelf: Shelf,
    /// Colour registered to the depth (same size, same pixels).
    pub rgb: Option<RgbImage>,
    /// Where the frame came from, kept in the scene's metadata.
    pub source: BTreeMap<String, serde_json::Value>,
}

/// Segments a frame and makes a scene of it. Objects are labelled `object-N`; support relations
/// are left for an annotator or a predictor.
pub fn scene_from_frame(frame: Frame, params: &SegmentParams) -> (Scene, Segmentation) {
    let seg = segment::segment(
        &frame.depth,
        frame.rgb.as_ref(),
        &frame.camera,
        &frame.shelf,
        params,
    );
    let boxes2d = mask_boxes(&seg.masks);
    let objects = boxes2d
        .iter()
        .map(|(&id, &bbox)| Object {
            id,
            label: format!("object-{id}"),
            bbox,
            box3d: seg.boxes.get(&id).copied(),
        })
        .collect();
    let mut metadata = frame.source;
    metadata.insert("segmentation".into(), json!(params.method.name()));
    metadata.insert(
        "shelf_planes".into(),
        json!(seg.planes.iter().map(|p| p.name).collect::<Vec<_>>()),
    );
    let rgb = frame
        .rgb
        .filter(|c| c.dimensions() == frame.depth.dimensions());
    let scene = Scene {
        camera: frame.camera,
        shelf: frame.shelf,
        depth: frame.depth,
        masks: seg.masks.clone(),
        rgb,
        objects,
        support: Vec::new(),
        metadata,
    };
    (scene, seg)
}
