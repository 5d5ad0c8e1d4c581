//! The physics predictor: pull the target out in the physics twin, let the rest settle, and paint
//! each object with a probability that grows with how far its centre moved.

use std::collections::BTreeMap;

use image::GrayImage;

use super::{
    CollapsePredictor, Heatmap, ObjectPixels, PredictError, Prediction, mask_of_objects,
    require_boxes, require_target,
};
use crate::scene::{ObjectId, Scene};
use crate::sim::{Removal, SimParams, ids, removals};

/// Maps a displacement d (metres) to a probability with the Hill curve
/// p = d^2 / (d^2 + d_half^2): 0 for objects that stay put, 0.5 at `half_displacement`, and
/// approaching 1 for objects that fall. With d_half at the ground truth's 5 mm, the heatmap
/// thresholded at 0.5 is exactly the set of objects the ground truth counts as moved.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicsPredictor {
    pub sim: SimParams,
    /// Displacement with probability 0.5, metres.
    pub half_displacement: f64,
}

impl Default for PhysicsPredictor {
    fn default() -> Self {
        Self {
            sim: SimParams::default(),
            half_displacement: 0.005,
        }
    }
}

impl PhysicsPredictor {
    pub fn probability(&self, displacement: f64) -> f32 {
        let d2 = displacement * displacement;
        let h2 = self.half_displacement * self.half_displacement;
        (d2 / (d2 + h2)) as f32
    }

    fn heatmap(&self, pixels: &ObjectPixels, removal: &Removal) -> Heatmap {
        let p: BTreeMap<ObjectId, f32> = removal
            .motions
            .iter()
            .map(|m| (m.id, self.probability(m.displacement)))
            .collect();
        pixels.paint(&p)
    }
}

impl CollapsePredictor for PhysicsPredictor {
    fn name(&self) -> &'static str {
        "physics"
    }

    fn predict(&self, scene: &Scene, target: ObjectId) -> Result<Heatmap, PredictError> {
        require_target(scene, target)?;
        let boxes = require_boxes(scene, self.name())?;
        let removal = &removals(&scene.shelf, &boxes, &[target], &self.sim)[0];
        Ok(self.heatmap(&ObjectPixels::new(&scene.masks), removal))
    }

    fn predict_all(&self, scene: &Scene) -> Result<Vec<Prediction>, PredictError> {
        let boxes = require_boxes(scene, self.name())?;
        let pixels = ObjectPixels::new(&scene.masks);
        Ok(removals(&scene.shelf, &boxes, &ids(&boxes), &self.sim)
            .iter()
            .map(|r| Prediction {
                target: r.target,
                heatmap: self.heatmap(&pixels, r),
            })
            .collect())
    }
}

/// Ground-truth collapse masks by removal simulation: for each target, the pixels of the objects
/// whose centre moved more than `threshold` metres (5 mm in paper 000, 6.4 mm in paper 001).
pub fn collapse_masks(
    scene: &Scene,
    sim: &SimParams,
    threshold: f64,
) -> Result<Vec<(ObjectId, GrayImage)>, PredictError> {
    let boxes = require_boxes(scene, "physics")?;
    Ok(removals(&scene.shelf, &boxes, &ids(&boxes), sim)
        .iter()
        .map(|r| (r.target, mask_of_objects(&scene.masks, &r.moved(threshold))))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::collapse_scores;

    fn column_scene() -> Scene {
        crate::testing::column(160, 120)
    }

    #[test]
    fn probability_is_half_at_the_threshold() {
        let p = PhysicsPredictor::default();
        assert_eq!(p.probability(0.0), 0.0);
        assert!((p.probability(0.005) - 0.5).abs() < 1e-6);
        assert!(p.probability(0.05) > 0.99);
        assert!(p.probability(0.002) < 0.2);
    }

    #[test]
    fn pulling_the_bottom_of_a_column_lights_up_the_rest() {
        let scene = column_scene();
        let all = PhysicsPredictor::default().predict_all(&scene).unwrap();
        let bottom = &all[0];
        assert_eq!(bottom.target, 1);
        let cp = collapse_scores(&bottom.heatmap, &scene.masks, 0.5);
        assert_eq!(cp[&1], 0.0, "the target itself is not painted");
        assert_eq!(cp[&2], 1.0);
        assert_eq!(cp[&3], 1.0);
        let top = collapse_scores(&all[2].heatmap, &scene.masks, 0.5);
        assert!(top.values().all(|&c| c == 0.0), "{top:?}");
        // One target alone gives the same map as the batch.
        let single = PhysicsPredictor::default().predict(&scene, 1).unwrap();
        assert_eq!(single, bottom.heatmap);
    }

    #[test]
    fn scenes_without_boxes_are_refused() {
        let mut scene = column_scene();
        scene.objects[1].box3d = None;
        assert_eq!(
            PhysicsPredictor::default().predict(&scene, 1),
            Err(PredictError::NeedsBoxes {
                predictor: "physics",
                ids: vec![2]
            })
        );
        assert_eq!(
            PhysicsPredictor::default().predict(&column_scene(), 9),
            Err(PredictError::UnknownTarget(9))
        );
    }
}
