//! Extraction planners of paper 000: single-step (the baseline of Table 3), multi-step
//! (Algorithm 1) and bimanual (Algorithm 2), and shelf clearing by the multi-step rule, by the
//! height order of paper 002 and by the grasp order of paper 004.
//!
//! Planners look ahead in the physics twin: each pull is rehearsed there before it goes into the
//! plan, and the next decision is made on the scene as the rehearsal left it, re-rendered, just as
//! the papers' robot takes a new depth image after every extraction.

use std::collections::BTreeSet;

use super::{Action, Arm, Plan, Risk, Step, Task};
use crate::collapse::{CollapsePredictor, PredictError, collapse_scores};
use crate::render::render_state;
use crate::scene::{ObjectId, OrientedBox, Scene};
use crate::sim::{PhysicsTwin, SimParams, motions, pull_path};
use crate::support::{Cpg, SupportConfig, SupportGraph, analyse};

/// Tuning shared by the planners.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// Highest collapse score any other object may have before or during a pull (paper 000:
    /// cp_max = 0.05).
    pub cp_max: f64,
    /// Length of one pull increment between collapse checks, metres.
    pub increment: f64,
    /// Pulling speed in the rehearsal, m/s.
    pub pull_speed: f64,
    pub support: SupportConfig,
    pub sim: SimParams,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            cp_max: 0.05,
            increment: 0.02,
            pull_speed: 0.2,
            support: SupportConfig::default(),
            sim: SimParams::default(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtractPlanner {
    SingleStep,
    MultiStep,
    Bimanual,
}

impl ExtractPlanner {
    pub fn name(self) -> &'static str {
        match self {
            ExtractPlanner::SingleStep => "single-step",
            ExtractPlanner::MultiStep => "multi-step",
            ExtractPlanner::Bimanual => "bimanual",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClearPlanner {
    /// The multi-step rule applied to the whole scene.
    MultiStep,
    /// Highest object first (paper 002's pick order).
    HeightOrder,
    /// Paper 004's Algorithm 1 on the point cloud, recomputed after every grasp.
    GraspOrder,
}

impl ClearPlanner {
    pub fn name(self) -> &'static str {
        match self {
            ClearPlanner::MultiStep => "multi-step",
            ClearPlanner::HeightOrder => "height-order",
            ClearPlanner::GraspOrder => "grasp-order",
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanningError {
    #[error("object {0} is not in the scene")]
    UnknownTarget(ObjectId),
    #[error(transparent)]
    Predict(#[from] PredictError),
    #[error(
        "no object is visible in the depth image, yet objects {0:?} remain (fallen out of the \
         camera's view during earlier pulls)"
    )]
    NothingVisible(Vec<ObjectId>),
    #[error(
        "no object can be pulled safely: every candidate ({candidates:?}) would drop another \
         object (collapse score above {cp_max})"
    )]
    NoSafeMove {
        candidates: Vec<ObjectId>,
        cp_max: f64,
    },
}

/// Displacement above which the rehearsal sees an object as moving, metres (the ground truth's).
const MOVED: f64 = 0.005;

/// Side clearance a pulled object's sweep is given, metres: neighbours merely touching its sides
/// slide past and do not block it.
const SWEEP_SHRINK: f64 = 0.001;

/// The objects in the way of pulling `id` out of the front: what its box would run into when
/// lifted and swept towards the camera (parry shape casts). An object resting on it is in the way
/// too, since the lift presses into it.
pub fn blockers(scene: &Scene, id: ObjectId) -> Vec<ObjectId> {
    use nalgebra::{Isometry3, Vector3};
    use parry3d::query::{self, ShapeCastOptions};
    let Some(b) = scene.object(id).and_then(|o| o.box3d) else {
        return Vec::new();
    };
    let mut sweep = b;
    sweep.center.z += crate::sim::PULL_LIFT;
    let local = b.rotation.inverse();
    // Shrink across the pull (the box's own axes most nearly along world x and z).
    let mut size = b.size;
    for k in 0..3 {
        let axis = b.rotation * Vector3::ith(k, 1.0);
        if axis.y.abs() < 0.9 {
            size[k] = (size[k] - 2.0 * SWEEP_SHRINK).max(SWEEP_SHRINK);
        }
    }
    let _ = local;
    sweep.size = size;
    let (_, hi) = b.aabb();
    let distance = hi.y.max(0.0) + crate::sim::PULL_CLEARANCE;
    let world = Isometry3::identity();
    let options = ShapeCastOptions::with_max_time_of_impact(distance as f32);
    let (pose, shape) = (sweep.pose_f32(&world), sweep.cuboid());
    let towards_camera = Vector3::new(0.0f32, -1.0, 0.0);
    scene
        .objects
        .iter()
        .filter(|o| o.id != id)
        .filter_map(|o| o.box3d.map(|ob| (o.id, ob)))
        .filter(|(_, ob)| {
            matches!(
                query::cast_shapes(
                    &pose,
                    &towards_camera,
                    &shape,
                    &ob.pose_f32(&world),
                    &Vector3::zeros(),
                    &ob.cuboid(),
                    options,
                ),
                Ok(Some(_))
            )
        })
        .map(|(o, _)| o)
        .collect()
}

/// Where a plan stands while it is being made: the rehearsed scene and the steps so far.
struct Rehearsal<'a> {
    scene: Scene,
    template: &'a Scene,
    steps: Vec<Step>,
    config: &'a PlannerConfig,
    predictor: &'a dyn CollapsePredictor,
    /// "Must come out before" relations learned from refused pulls: (pulled, at risk, score).
    learned: Vec<crate::support::graph::Edge>,
}

impl<'a> Rehearsal<'a> {
    fn new(
        scene: &'a Scene,
        predictor: &'a dyn CollapsePredictor,
        config: &'a PlannerConfig,
    ) -> Self {
        Self {
            scene: scene.clone(),
            template: scene,
            steps: Vec::new(),
            config,
            predictor,
            learned: Vec::new(),
        }
    }

    fn contains(&self, id: ObjectId) -> bool {
        self.scene.object(id).is_some()
    }

    /// Predicted collapse scores of every other object if `id` were pulled now, highest first,
    /// leaving out `ignore` (a held object).
    fn risk(
        &self,
        scene: &Scene,
        id: ObjectId,
        ignore: &[ObjectId],
    ) -> Result<Vec<Risk>, PredictError> {
        let heat = self.predictor.predict(scene, id)?;
        let mut risk: Vec<Risk> =
            collapse_scores(&heat, &scene.masks, self.config.support.collapse_threshold)
                .into_iter()
                .filter(|(o, _)| *o != id && !ignore.contains(o))
                .map(|(object, score)| Risk { object, score })
                .collect();
        risk.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.object.cmp(&b.object)));
        Ok(risk)
    }

    /// Rehearses pulling `id` out in increments, checking the collapse score of every other
    /// object before each (Algorithm 1, lines 7-18). On success the scene moves on to the state
    /// after the pull and the step is recorded; on a check that fails, nothing changes.
    fn try_pull(
        &mut self,
        id: ObjectId,
        arm: Arm,
        held: &[ObjectId],
        checked: bool,
    ) -> Result<bool, PredictError> {
        let risk = self.risk(&self.scene, id, held)?;
        if checked && self.refuse(id, &risk) {
            return Ok(false);
        }
        let boxes = self.scene.boxes();
        let mut twin = PhysicsTwin::new(&self.scene.shelf, &boxes, &self.config.sim);
        for h in held {
            twin.hold(*h);
        }
        if checked {
            let Some(start) = twin.box_of(id) else {
                return Ok(false);
            };
            let others: Vec<(ObjectId, OrientedBox)> =
                boxes.iter().copied().filter(|(o, _)| *o != id).collect();
            let (lifted, out) = pull_path(&start);
            twin.drive(id, &lifted, self.config.pull_speed);
            let distance = lifted.center.y - out.center.y;
            let increments = (distance / self.config.increment).ceil().max(1.0) as usize;
            for k in 1..=increments {
                let mut goal = lifted;
                goal.center.y -= (self.config.increment * k as f64).min(distance);
                twin.drive(id, &goal, self.config.pull_speed);
                // Before the next increment: what the camera would see now (Algorithm 1, line
                // 8-10), and whether anything has in fact started to move.
                let state = render_state(self.template, &twin.boxes());
                let now = self.risk(&state, id, held)?;
                let moved: Vec<Risk> = motions(&others, &twin.boxes())
                    .into_iter()
                    .filter(|m| m.displacement > MOVED)
                    .map(|m| Risk {
                        object: m.id,
                        score: 1.0,
                    })
                    .collect();
                if self.refuse(id, &now) || self.refuse(id, &moved) {
                    return Ok(false);
                }
            }
        }
        twin.pull_out(id, self.config.pull_speed);
        for h in held {
            twin.release(*h);
        }
        if held.is_empty() {
            twin.settle();
        }
        let mut step = Step::new(Action::Extract, id, arm);
        // The grasp is chosen on the scene before the pull; an object no grasp fits is still
        // pulled, and the plan says so by naming no grasp.
        step.grasp =
            crate::grasp::best(&self.scene, id, &crate::grasp::Gripper::default()).map(|g| g.kind);
        step.risk = risk;
        self.steps.push(step);
        let mut after = twin.boxes();
        for h in held {
            // A held object stays where the arm keeps it.
            if let Some(b) = self.scene.object(*h).and_then(|o| o.box3d) {
                after.retain(|(o, _)| o != h);
                after.push((*h, b));
            }
        }
        after.sort_by_key(|(o, _)| *o);
        self.scene = render_state(self.template, &after);
        Ok(true)
    }

    /// Whether a pull with this risk must stop; if so, the objects at risk are remembered as
    /// having to come out before `id`, and the next choice of what to pull accounts for them.
    fn refuse(&mut self, id: ObjectId, risk: &[Risk]) -> bool {
        let at_risk: Vec<&Risk> = risk
            .iter()
            .filter(|r| r.score > self.config.cp_max)
            .collect();
        for r in &at_risk {
            if !self
                .learned
                .iter()
                .any(|(s, t, _)| *s == id && *t == r.object)
            {
                self.learned.push((id, r.object, r.score));
            }
        }
        !at_risk.is_empty()
    }

    /// The support graph with the pull paths and what rehearsals taught: an object in the way of
    /// another, or put at risk by pulling it, counts as held up by it, so that every order built
    /// on the graph takes it out first.
    fn precedence(&self, graph: &SupportGraph) -> SupportGraph {
        let mut edges = graph.edges();
        let present = |id: &ObjectId| self.scene.object(*id).is_some();
        let mut add = |e: (ObjectId, ObjectId, f64)| {
            if !edges.iter().any(|(s, t, _)| *s == e.0 && *t == e.1) {
                edges.push(e);
            }
        };
        for o in &self.scene.objects {
            for b in blockers(&self.scene, o.id) {
                add((o.id, b, 1.0));
            }
        }
        for e in &self.learned {
            if present(&e.0) && present(&e.1) {
                add(*e);
            }
        }
        SupportGraph::new(graph.objects(), edges)
    }

    fn finish(self, task: Task, planner: &str, scene_name: &str) -> Plan {
        Plan {
            scene: scene_name.to_string(),
            task,
            planner: planner.to_string(),
            steps: self.steps,
        }
    }
}

/// Plans taking `target` out of `scene`.
pub fn plan_extract(
    scene: &Scene,
    scene_name: &str,
    target: ObjectId,
    planner: ExtractPlanner,
    predictor: &dyn CollapsePredictor,
    config: &PlannerConfig,
) -> Result<Plan, PlanningError> {
    if scene.object(target).is_none() {
        return Err(PlanningError::UnknownTarget(target));
    }
    let mut r = Rehearsal::new(scene, predictor, config);
    match planner {
        ExtractPlanner::SingleStep => {
            r.try_pull(target, Arm::Right, &[], false)?;
        }
        ExtractPlanner::MultiStep => multi_step(&mut r, Some(target))?,
        ExtractPlanner::Bimanual => bimanual(&mut r, target)?,
    }
    Ok(r.finish(Task::Extract { target }, planner.name(), scene_name))
}

/// Plans taking every object out of `scene`.
pub fn plan_clear(
    scene: &Scene,
    scene_name: &str,
    planner: ClearPlanner,
    predictor: &dyn CollapsePredictor,
    config: &PlannerConfig,
) -> Result<Plan, PlanningError> {
    let mut r = Rehearsal::new(scene, predictor, config);
    match planner {
        ClearPlanner::MultiStep => multi_step(&mut r, None)?,
        ClearPlanner::HeightOrder => {
            let mut order: Vec<(f64, ObjectId)> = scene
                .boxes()
                .iter()
                .map(|(id, b)| (b.aabb().1.z, *id))
                .collect();
            order.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            for (_, id) in order {
                if r.contains(id) {
                    r.try_pull(id, Arm::Right, &[], false)?;
                }
            }
        }
        ClearPlanner::GraspOrder => {
            // Like the paper's robot: grasp the first of the sequence, look again.
            while !r.scene.objects.is_empty() {
                let Some(first) = super::grasp_order::first(&r.scene) else {
                    return Err(PlanningError::NothingVisible(
                        r.scene.objects.iter().map(|o| o.id).collect(),
                    ));
                };
                r.try_pull(first, Arm::Right, &[], false)?;
            }
        }
    }
    Ok(r.finish(Task::Clear, planner.name(), scene_name))
}

/// Algorithm 1: while the target (or, for clearing, anything) remains, pick the first object in
/// reverse level order of the CPG that passes the collapse checks, and pull it.
fn multi_step(r: &mut Rehearsal, target: Option<ObjectId>) -> Result<(), PlanningError> {
    let budget = 2 * r.scene.objects.len() + 2;
    for _ in 0..budget {
        let done = match target {
            Some(t) => !r.contains(t),
            None => r.scene.objects.is_empty(),
        };
        if done {
            return Ok(());
        }
        let analysis = analyse(&r.scene, r.predictor, &r.config.support)?;
        let graph = r.precedence(&analysis.graph);
        let candidates = match target {
            Some(t) => Cpg::new(&graph, t).extraction_order(),
            None => crate::support::scene_order(&graph).0,
        };
        let known = r.learned.len();
        let mut pulled = false;
        for &o in &candidates {
            if r.try_pull(o, Arm::Right, &[], true)? {
                pulled = true;
                break;
            }
        }
        // A refused pull that taught which objects must come out first is worth another look.
        if !pulled && r.learned.len() == known {
            tracing::debug!(?candidates, edges = ?graph.edges(), learned = ?r.learned, "multi-step gives up");
            return Err(PlanningError::NoSafeMove {
                candidates,
                cp_max: r.config.cp_max,
            });
        }
    }
    Err(PlanningError::NoSafeMove {
        candidates: r.scene.objects.iter().map(|o| o.id).collect(),
        cp_max: r.config.cp_max,
    })
}

/// Algorithm 2: when the target holds up exactly one object, one arm holds it while the other
/// pulls the target. Otherwise take out, from the collapse prediction graphs of the objects the
/// target holds up, the first object of the smallest graph (the fewest removals towards that
/// condition; "lowest leaf" in the paper), and look again.
fn bimanual(r: &mut Rehearsal, target: ObjectId) -> Result<(), PlanningError> {
    let budget = 2 * r.scene.objects.len() + 2;
    for _ in 0..budget {
        let analysis = analyse(&r.scene, r.predictor, &r.config.support)?;
        let supported: Vec<ObjectId> = analysis
            .graph
            .supported(target)
            .into_iter()
            .map(|(id, _)| id)
            .collect();
        // What stands in the target's way cannot be held while the target passes through it:
        // it comes out first, by the multi-step rule.
        let in_the_way: Vec<ObjectId> = blockers(&r.scene, target)
            .into_iter()
            .filter(|b| !supported.contains(b))
            .collect();
        if !in_the_way.is_empty() {
            let graph = r.precedence(&analysis.graph);
            let order: Vec<ObjectId> = Cpg::new(&graph, target)
                .extraction_order()
                .into_iter()
                .filter(|o| *o != target && !supported.contains(o))
                .collect();
            let known = r.learned.len();
            let mut pulled = false;
            for &o in &order {
                if r.try_pull(o, Arm::Right, &[], true)? {
                    pulled = true;
                    break;
                }
            }
            if !pulled && r.learned.len() == known {
                return Err(PlanningError::NoSafeMove {
                    candidates: order,
                    cp_max: r.config.cp_max,
                });
            }
            continue;
        }
        match supported.as_slice() {
            [] => {
                r.try_pull(target, Arm::Right, &[], false)?;
                return Ok(());
            }
            [held] => {
                r.steps.push(Step::new(Action::Hold, *held, Arm::Left));
                r.try_pull(target, Arm::Right, &[*held], false)?;
                return Ok(());
            }
            many => {
                let smallest = many
                    .iter()
                    .map(|s| Cpg::new(&analysis.graph, *s))
                    .min_by_key(|cpg| (cpg.levels.len(), cpg.root))
                    .expect("several supported objects");
                let known = r.learned.len();
                let mut tried = BTreeSet::new();
                let mut pulled = false;
                for o in smallest.extraction_order() {
                    if tried.insert(o) && r.try_pull(o, Arm::Right, &[], true)? {
                        pulled = true;
                        break;
                    }
                }
                if !pulled && r.learned.len() == known {
                    return Err(PlanningError::NoSafeMove {
                        candidates: smallest.extraction_order(),
                        cp_max: r.config.cp_max,
                    });
                }
            }
        }
    }
    Err(PlanningError::NoSafeMove {
        candidates: vec![target],
        cp_max: r.config.cp_max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::geometric::GeometricPredictor;
    use crate::collapse::physics::PhysicsPredictor;
    use crate::plan::simulate::{SimulateOptions, simulate};

    fn built(boxes: &[(ObjectId, [f64; 3], [f64; 3])]) -> Scene {
        crate::testing::built(boxes, 320, 240)
    }

    /// Paper 000 Fig. 1: a target with two boxes stacked on it, and a neighbour.
    fn two_on_target() -> Scene {
        built(&[
            (1, [0.15, 0.1, 0.02], [0.18, 0.12, 0.04]),
            (2, [0.15, 0.1, 0.0705], [0.12, 0.07, 0.06]),
            (3, [0.15, 0.1, 0.1185], [0.09, 0.06, 0.035]),
            (4, [0.285, 0.1, 0.035], [0.07, 0.07, 0.07]),
        ])
    }

    /// Paper 000 Fig. 7(d): the target holds up exactly one box.
    fn supports_one() -> Scene {
        built(&[
            (1, [0.08, 0.1, 0.03], [0.12, 0.07, 0.06]),
            (2, [0.08, 0.1, 0.078], [0.09, 0.06, 0.035]),
            (3, [0.24, 0.11, 0.0225], [0.15, 0.1, 0.045]),
            (4, [0.24, 0.11, 0.0805], [0.07, 0.07, 0.07]),
        ])
    }

    /// Plans extracting object 1, the target of every test scene here.
    fn extract_1(
        scene: &Scene,
        planner: ExtractPlanner,
        predictor: &dyn CollapsePredictor,
    ) -> Plan {
        plan_extract(
            scene,
            "test",
            1,
            planner,
            predictor,
            &PlannerConfig::default(),
        )
        .unwrap()
    }

    /// Whether the plan runs in the twin with nothing else moving.
    fn runs(scene: &Scene, plan: &Plan) -> bool {
        simulate(scene, plan, &SimulateOptions::default())
            .unwrap()
            .success
    }

    fn actions(plan: &Plan) -> Vec<(Action, ObjectId, Arm)> {
        plan.steps
            .iter()
            .map(|s| (s.action, s.object, s.arm))
            .collect()
    }

    #[test]
    fn multi_step_takes_the_pile_apart_from_the_top() {
        let scene = two_on_target();
        for predictor in [
            &PhysicsPredictor::default() as &dyn CollapsePredictor,
            &GeometricPredictor::default(),
        ] {
            let plan = extract_1(&scene, ExtractPlanner::MultiStep, predictor);
            let order: Vec<ObjectId> = plan.steps.iter().map(|s| s.object).collect();
            assert_eq!(order, vec![3, 2, 1], "{}", predictor.name());
            assert!(plan.steps.iter().all(|s| s.action == Action::Extract));
            assert!(runs(&scene, &plan));
        }
    }

    #[test]
    fn single_step_pulls_the_target_and_drops_the_pile() {
        let scene = two_on_target();
        let plan = extract_1(
            &scene,
            ExtractPlanner::SingleStep,
            &GeometricPredictor::default(),
        );
        assert_eq!(actions(&plan), vec![(Action::Extract, 1, Arm::Right)]);
        assert!(
            plan.steps[0].max_risk() > 0.5,
            "the risk is predicted: {:?}",
            plan.steps[0].risk
        );
        let report = simulate(&scene, &plan, &SimulateOptions::default()).unwrap();
        assert!(!report.success);
        let moved: Vec<ObjectId> = report.steps[0].moved.iter().map(|(id, _)| *id).collect();
        assert!(moved.contains(&2) && moved.contains(&3), "{report:?}");
    }

    #[test]
    fn bimanual_holds_the_one_supported_box_and_pulls_the_target() {
        let scene = supports_one();
        let plan = extract_1(
            &scene,
            ExtractPlanner::Bimanual,
            &PhysicsPredictor::default(),
        );
        assert_eq!(
            actions(&plan),
            vec![
                (Action::Hold, 2, Arm::Left),
                (Action::Extract, 1, Arm::Right)
            ]
        );
        assert!(runs(&scene, &plan));
    }

    #[test]
    fn bimanual_first_clears_down_to_one_supported_box() {
        // The target holds up two boxes side by side: one comes out, the other is held.
        let scene = built(&[
            (1, [0.15, 0.1, 0.02], [0.2, 0.1, 0.04]),
            (2, [0.1, 0.1, 0.0605], [0.08, 0.06, 0.04]),
            (3, [0.2, 0.1, 0.0605], [0.08, 0.06, 0.04]),
        ]);
        let plan = extract_1(
            &scene,
            ExtractPlanner::Bimanual,
            &PhysicsPredictor::default(),
        );
        assert_eq!(
            actions(&plan),
            vec![
                (Action::Extract, 2, Arm::Right),
                (Action::Hold, 3, Arm::Left),
                (Action::Extract, 1, Arm::Right)
            ]
        );
        assert!(runs(&scene, &plan));
    }

    #[test]
    fn what_stands_in_the_way_of_a_pull() {
        let scene = built(&[
            (1, [0.1, 0.2, 0.03], [0.08, 0.08, 0.06]),
            (2, [0.1, 0.08, 0.03], [0.08, 0.08, 0.06]),
            (3, [0.1, 0.2, 0.0805], [0.06, 0.06, 0.04]),
            (4, [0.1805, 0.2, 0.03], [0.08, 0.08, 0.06]),
        ]);
        // 2 stands in front of 1, 3 rests on it; 4 only touches its side.
        assert_eq!(blockers(&scene, 1), vec![2, 3]);
        assert!(blockers(&scene, 2).is_empty());
        assert!(blockers(&scene, 4).is_empty());
    }

    #[test]
    fn a_blocked_target_comes_out_after_what_blocks_it() {
        let scene = built(&[
            (1, [0.1, 0.2, 0.03], [0.08, 0.08, 0.06]),
            (2, [0.1, 0.08, 0.03], [0.08, 0.08, 0.06]),
        ]);
        let plan = extract_1(
            &scene,
            ExtractPlanner::MultiStep,
            &GeometricPredictor::default(),
        );
        let order: Vec<ObjectId> = plan.steps.iter().map(|s| s.object).collect();
        assert_eq!(order, vec![2, 1]);
        assert!(runs(&scene, &plan));
    }

    #[test]
    fn clearing_takes_everything_out_safely() {
        let scene = two_on_target();
        for planner in [
            ClearPlanner::MultiStep,
            ClearPlanner::HeightOrder,
            ClearPlanner::GraspOrder,
        ] {
            let plan = plan_clear(
                &scene,
                "fig1",
                planner,
                &GeometricPredictor::default(),
                &PlannerConfig::default(),
            )
            .unwrap();
            assert_eq!(plan.steps.len(), 4, "{}", planner.name());
            assert!(
                crate::plan::check(&plan, &scene, std::path::Path::new("PLAN.json")).is_empty()
            );
            let report = simulate(&scene, &plan, &SimulateOptions::default()).unwrap();
            assert!(report.success, "{}: {report:?}", planner.name());
        }
    }
}
