//! Collapse prediction: for a target object, the per-pixel probability that what is seen there
//! falls or moves when the target is pulled out (paper 000 III-A, paper 001 2.2).
//!
//! Every predictor implements [`CollapsePredictor`]; the support-relation inference downstream
//! only sees heatmaps, so a learned predictor drops in beside the physics and geometric ones.

pub mod geometric;
mod heatmap;
pub mod learned;
pub mod physics;

use rayon::prelude::*;

pub use heatmap::{
    Counts, Heatmap, HeatmapMetrics, ObjectPixels, collapse_scores, mask_of_objects, metrics, paint,
};

use crate::scene::{ObjectId, Scene};

/// The heatmap for pulling out one target.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub target: ObjectId,
    pub heatmap: Heatmap,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PredictError {
    #[error("object {0} is not in the scene")]
    UnknownTarget(ObjectId),
    #[error("the {predictor} predictor returned a {got:?} heatmap for a {want:?} scene")]
    HeatmapSize {
        predictor: &'static str,
        got: (u32, u32),
        want: (u32, u32),
    },
    #[error("the learned collapse model failed: {0}")]
    Model(String),
    #[error("the {predictor} predictor needs every object's 3D box; objects {ids:?} have none")]
    NeedsBoxes {
        predictor: &'static str,
        ids: Vec<ObjectId>,
    },
}

/// Predicts what collapses when a target is pulled out of the scene as it stands.
pub trait CollapsePredictor: Send + Sync {
    /// The name users pick it by (`physics`, `geometric`, `learned`).
    fn name(&self) -> &'static str;

    /// The heatmap for one target: scene-sized, values in [0, 1], 0 on the target itself.
    fn predict(&self, scene: &Scene, target: ObjectId) -> Result<Heatmap, PredictError>;

    /// Heatmaps for every object of the scene as target, in id order. Computed in parallel;
    /// predictors that share work between targets override this.
    fn predict_all(&self, scene: &Scene) -> Result<Vec<Prediction>, PredictError> {
        scene
            .objects
            .par_iter()
            .map(|o| {
                self.predict(scene, o.id).map(|heatmap| Prediction {
                    target: o.id,
                    heatmap,
                })
            })
            .collect()
    }
}

/// The scene's boxes, or the error a box-based predictor reports when some are missing.
pub(crate) fn require_boxes(
    scene: &Scene,
    predictor: &'static str,
) -> Result<Vec<(ObjectId, crate::scene::OrientedBox)>, PredictError> {
    let missing = scene.objects_without_boxes();
    if missing.is_empty() {
        Ok(scene.boxes())
    } else {
        Err(PredictError::NeedsBoxes {
            predictor,
            ids: missing,
        })
    }
}

pub(crate) fn require_target(scene: &Scene, target: ObjectId) -> Result<(), PredictError> {
    scene
        .object(target)
        .map(|_| ())
        .ok_or(PredictError::UnknownTarget(target))
}
