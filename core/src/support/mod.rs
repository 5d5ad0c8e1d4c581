//! Support relations: who holds up whom. Ground truth by removal simulation (`truth`), inference
//! from collapse heatmaps (`infer`), the support graph (`graph`), the collapse prediction graph
//! (`cpg`) and evaluation against ground truth (`eval`).

pub mod cpg;
pub mod eval;
pub mod graph;
pub mod infer;
pub mod truth;

pub use cpg::{Cpg, scene_order};
pub use graph::SupportGraph;
pub use infer::{CandidateRule, Inference, InferredRelation, SupportConfig, infer};
pub use truth::{GroundTruthParams, ground_truth};

use crate::collapse::{CollapsePredictor, PredictError, Prediction};
use crate::scene::{ObjectId, Scene};

/// Everything the support stage derives from a scene with one predictor.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// One heatmap per object as target, in id order.
    pub predictions: Vec<Prediction>,
    pub inference: Inference,
    /// The relations planning uses (mutual pairs resolved), as a graph.
    pub graph: SupportGraph,
    /// A safe extraction order of every object.
    pub order: Vec<ObjectId>,
    /// Relations dropped to break support cycles for the order.
    pub cycles_broken: Vec<graph::Edge>,
}

/// Predicts every target's heatmap, infers the relations, builds the graph and the order.
pub fn analyse(
    scene: &Scene,
    predictor: &dyn CollapsePredictor,
    config: &SupportConfig,
) -> Result<Analysis, PredictError> {
    let predictions = predictor.predict_all(scene)?;
    let want = (scene.camera.width, scene.camera.height);
    if let Some(bad) = predictions.iter().find(|p| p.heatmap.dimensions() != want) {
        return Err(PredictError::HeatmapSize {
            predictor: predictor.name(),
            got: bad.heatmap.dimensions(),
            want,
        });
    }
    let inference = infer(scene, &predictions, config);
    let graph = SupportGraph::new(
        scene.objects.iter().map(|o| o.id),
        inference
            .relations
            .iter()
            .map(|r| (r.supporter, r.supported, r.score)),
    );
    let (order, cycles_broken) = scene_order(&graph);
    Ok(Analysis {
        predictions,
        inference,
        graph,
        order,
        cycles_broken,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::geometric::GeometricPredictor;
    use crate::collapse::physics::PhysicsPredictor;

    fn built(boxes: &[(ObjectId, [f64; 3], [f64; 3])]) -> Scene {
        crate::testing::built(boxes, 320, 240)
    }

    fn pairs(a: &Analysis) -> Vec<(ObjectId, ObjectId)> {
        a.inference
            .relations
            .iter()
            .map(|r| (r.supporter, r.supported))
            .collect()
    }

    #[test]
    fn a_column_gives_two_relations_and_comes_apart_from_the_top() {
        let scene = built(&[
            (1, [0.165, 0.12, 0.03], [0.12, 0.08, 0.06]),
            (2, [0.165, 0.12, 0.0905], [0.12, 0.08, 0.06]),
            (3, [0.165, 0.12, 0.151], [0.12, 0.08, 0.06]),
        ]);
        let predictors: [&dyn CollapsePredictor; 2] =
            [&PhysicsPredictor::default(), &GeometricPredictor::default()];
        for p in predictors {
            let a = analyse(&scene, p, &SupportConfig::default()).unwrap();
            assert_eq!(pairs(&a), vec![(1, 2), (2, 3)], "{}", p.name());
            assert_eq!(a.order, vec![3, 2, 1], "{}", p.name());
        }
    }

    #[test]
    fn two_boxes_on_a_target_come_off_first() {
        let scene = built(&[
            (1, [0.15, 0.1, 0.02], [0.18, 0.12, 0.04]),
            (2, [0.15, 0.1, 0.0705], [0.12, 0.07, 0.06]),
            (3, [0.15, 0.1, 0.1185], [0.09, 0.06, 0.035]),
            (4, [0.285, 0.1, 0.035], [0.07, 0.07, 0.07]),
        ]);
        let a = analyse(
            &scene,
            &PhysicsPredictor::default(),
            &SupportConfig::default(),
        )
        .unwrap();
        let pos = |id| a.order.iter().position(|x| *x == id).unwrap();
        assert!(pos(3) < pos(1) && pos(2) < pos(1), "{:?}", a.order);
        let cpg = Cpg::new(&a.graph, 1);
        assert_eq!(cpg.extraction_order(), vec![3, 2, 1]);
    }

    /// A predictor whose heatmaps have the wrong size.
    struct Misfit;

    impl CollapsePredictor for Misfit {
        fn name(&self) -> &'static str {
            "misfit"
        }

        fn predict(
            &self,
            _scene: &Scene,
            _target: ObjectId,
        ) -> Result<crate::collapse::Heatmap, PredictError> {
            Ok(crate::collapse::Heatmap::new(7, 5))
        }
    }

    #[test]
    fn heatmaps_of_the_wrong_size_are_an_error_not_a_panic() {
        let scene = built(&[(1, [0.1, 0.1, 0.03], [0.06, 0.06, 0.06])]);
        let err = analyse(&scene, &Misfit, &SupportConfig::default()).unwrap_err();
        assert_eq!(
            err,
            PredictError::HeatmapSize {
                predictor: "misfit",
                got: (7, 5),
                want: (320, 240)
            }
        );
        let p = Prediction {
            target: 1,
            heatmap: crate::collapse::Heatmap::new(7, 5),
        };
        assert!(
            infer(&scene, &[p], &SupportConfig::default())
                .relations
                .is_empty()
        );
    }

    #[test]
    fn indirect_falls_are_not_relations() {
        // Pulling the bottom of the column drops the top box too, but the bottom and top boxes'
        // enlarged 2D boxes do not meet: no SUPP(1, 3).
        let scene = built(&[
            (1, [0.165, 0.12, 0.03], [0.12, 0.08, 0.06]),
            (2, [0.165, 0.12, 0.0905], [0.12, 0.08, 0.06]),
            (3, [0.165, 0.12, 0.151], [0.12, 0.08, 0.06]),
        ]);
        let predictions = PhysicsPredictor::default().predict_all(&scene).unwrap();
        let cp = crate::collapse::collapse_scores(&predictions[0].heatmap, &scene.masks, 0.5);
        assert_eq!(cp[&3], 1.0, "the top box does fall");
        assert!(!infer::adjacent(&scene, 1, 3, &SupportConfig::default()));
    }
}
