//! Perception: recorded camera frames in (depth images, MCAP recordings), objects out. A frame
//! becomes an ordinary [`Scene`] whose masks, 2D boxes and oriented 3D boxes come from
//! [`segment`], so everything downstream works on it unchanged.

mod backdrop;
pub mod bag;
mod boxes;
pub mod cloud;
pub mod cluster;
mod colour;
pub mod correct;
pub mod depth;
pub mod evaluate;
mod flush;
mod grow;
mod join;
mod learned;
pub mod lens;
pub mod obb;
mod occlusion;
mod organize;
pub mod params;
mod patch;
pub mod plane;
pub mod resolution;
pub mod segment;
pub mod shelf;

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
    /// The compartment the camera looks into, when the set-up says; without it one is fitted
    /// around what the frame shows ([`shelf::fit_around`]).
    pub shelf: Option<Shelf>,
    /// The farthest depth (metres) the frame's encoding can hold, where it has one (an 8-bit
    /// image over a known range): nothing beyond it was returned.
    pub range_limit: Option<f32>,
    /// Colour registered to the depth (same size, same pixels).
    pub rgb: Option<RgbImage>,
    /// Where the frame came from, kept in the scene's metadata.
    pub source: BTreeMap<String, serde_json::Value>,
}

impl Frame {
    /// The compartment the frame is segmented in, the camera in its frame, and how far its
    /// walls are to be trusted: the set-up's shelf, or one fitted around what the frame shows.
    pub fn compartment(&self, params: &SegmentParams) -> (Shelf, Camera, segment::Walls) {
        match self.shelf {
            Some(shelf) => (shelf, self.camera, segment::Walls::Given),
            None => match shelf::fit_around(
                &self.depth,
                &self.camera,
                params.fit_stray_share,
                resolution::factor(
                    self.depth.width(),
                    self.depth.height(),
                    params.working_pixels,
                ),
            ) {
                Some((shelf, camera)) => (shelf, camera, segment::Walls::Seen),
                None => (Shelf::default(), self.camera, segment::Walls::Seen),
            },
        }
    }
}

/// Segments a frame and makes a scene of it. Objects are labelled `object-N`; support relations
/// are left for an annotator or a predictor.
pub fn scene_from_frame(frame: Frame, params: &SegmentParams) -> (Scene, Segmentation) {
    let (shelf, camera, walls) = frame.compartment(params);
    let k = resolution::factor(
        frame.depth.width(),
        frame.depth.height(),
        params.working_pixels,
    );
    let seg = if k == 1 {
        segment::segment_with_walls(
            &frame.depth,
            frame.rgb.as_ref(),
            &camera,
            &shelf,
            walls,
            frame.range_limit,
            params,
        )
    } else {
        let colour = frame
            .rgb
            .as_ref()
            .filter(|c| c.dimensions() == frame.depth.dimensions())
            .map(|c| resolution::reduce_colour(c, k));
        let small = resolution::reduce_depth(&frame.depth, k);
        let mut seg = segment::segment_with_walls(
            &small,
            colour.as_ref(),
            &resolution::reduce_camera(&camera, k),
            &shelf,
            walls,
            frame.range_limit,
            params,
        );
        seg.masks =
            resolution::expand_masks(&seg.masks, &small, &frame.depth, k, params.smoothing_jump);
        seg
    };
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
    metadata.insert("masks".into(), json!({"source": "found"}));
    metadata.insert(
        "shelf_planes".into(),
        json!(seg.planes.iter().map(|p| p.name).collect::<Vec<_>>()),
    );
    let rgb = frame
        .rgb
        .filter(|c| c.dimensions() == frame.depth.dimensions());
    metadata.insert(
        "shelf".into(),
        json!(match walls {
            segment::Walls::Given => "given",
            segment::Walls::Seen => "fitted around the frame",
        }),
    );
    let scene = Scene {
        camera,
        shelf,
        depth: frame.depth,
        masks: seg.masks.clone(),
        rgb,
        objects,
        support: Vec::new(),
        metadata,
    };
    (scene, seg)
}
