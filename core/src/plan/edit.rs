//! Editing a plan, for the workbench and any other front end: every edit re-checks the plan and
//! reviews its safety before the user goes on, and every edit can be undone and redone.

use std::path::Path;
use std::sync::Arc;

use super::{Action, Arm, GraspKind, Plan, Risk, Step, Task, check};
use crate::collapse::{CollapsePredictor, PredictError, collapse_scores};
use crate::render::render_state;
use crate::scene::{ObjectId, Problem, Scene};
use crate::support::{SupportConfig, analyse};

/// One change to a plan.
#[derive(Debug, Clone, PartialEq)]
pub enum Edit {
    /// Move the step at `from` so that it ends up at `to`.
    Reorder {
        from: usize,
        to: usize,
    },
    Insert {
        index: usize,
        step: Step,
    },
    Delete {
        index: usize,
    },
    SetArm {
        index: usize,
        arm: Arm,
    },
    SetGrasp {
        index: usize,
        grasp: Option<GraspKind>,
    },
    /// Make the plan extract another target (the steps stay; the review says what that breaks).
    SetTarget {
        target: ObjectId,
    },
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EditError {
    #[error("there is no step {index}; the plan has {len} steps")]
    NoStep { index: usize, len: usize },
    #[error("object {0} is not in the scene")]
    UnknownTarget(ObjectId),
    #[error("only an extract plan has a target to change")]
    NoTarget,
    #[error(transparent)]
    Predict(#[from] PredictError),
}

/// Something about a plan that can run but is not safe.
#[derive(Debug, Clone, PartialEq)]
pub enum Hazard {
    /// The step pulls out an object that still holds up others.
    StillSupports {
        step: usize,
        object: ObjectId,
        supported: Vec<ObjectId>,
    },
    /// The step's predicted collapse score for another object is above cp_max.
    Risky {
        step: usize,
        object: ObjectId,
        at_risk: ObjectId,
        score: f64,
    },
}

/// What the plan looks like after an edit.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Review {
    /// Reasons the plan cannot run at all (order problems), as `check` reports them.
    pub problems: Vec<Problem>,
    pub hazards: Vec<Hazard>,
    /// The recomputed risk of every step, in step order.
    pub risks: Vec<Vec<Risk>>,
}

impl Review {
    pub fn is_safe(&self) -> bool {
        self.problems.is_empty() && self.hazards.is_empty()
    }
}

/// A plan under edit, with its history. It owns (shares) its scene and predictor, so that a
/// front end can hand it to a worker thread while an edit is reviewed.
pub struct Editor {
    scene: Arc<Scene>,
    predictor: Arc<dyn CollapsePredictor>,
    config: SupportConfig,
    cp_max: f64,
    plan: Plan,
    undo: Vec<Plan>,
    redo: Vec<Plan>,
}

impl Editor {
    pub fn new(scene: Arc<Scene>, plan: Plan, predictor: Arc<dyn CollapsePredictor>) -> Self {
        Self {
            scene,
            predictor,
            config: SupportConfig::default(),
            cp_max: super::planners::PlannerConfig::default().cp_max,
            plan,
            undo: Vec::new(),
            redo: Vec::new(),
        }
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Applies an edit and reviews the result. An edit that cannot apply (a step that does not
    /// exist) changes nothing.
    pub fn apply(&mut self, edit: Edit) -> Result<Review, EditError> {
        let mut next = self.plan.clone();
        let len = next.steps.len();
        let need = |index: usize, len: usize| {
            if index < len {
                Ok(())
            } else {
                Err(EditError::NoStep { index, len })
            }
        };
        match edit {
            Edit::Reorder { from, to } => {
                need(from, len)?;
                need(to, len)?;
                let step = next.steps.remove(from);
                next.steps.insert(to, step);
            }
            Edit::Insert { index, step } => {
                need(index, len + 1)?;
                next.steps.insert(index, step);
            }
            Edit::Delete { index } => {
                need(index, len)?;
                next.steps.remove(index);
            }
            Edit::SetArm { index, arm } => {
                need(index, len)?;
                next.steps[index].arm = arm;
            }
            Edit::SetGrasp { index, grasp } => {
                need(index, len)?;
                next.steps[index].grasp = grasp;
            }
            Edit::SetTarget { target } => {
                if self.scene.object(target).is_none() {
                    return Err(EditError::UnknownTarget(target));
                }
                match &mut next.task {
                    Task::Extract { target: t } => *t = target,
                    Task::Clear | Task::Replenish | Task::Pack { .. } => {
                        return Err(EditError::NoTarget);
                    }
                }
            }
        }
        next.planner = "edited".to_string();
        let review = self.review_plan(&mut next)?;
        self.undo.push(std::mem::replace(&mut self.plan, next));
        self.redo.clear();
        Ok(review)
    }

    /// Goes back one edit; None when there is nothing to undo.
    pub fn undo(&mut self) -> Option<Result<Review, EditError>> {
        let previous = self.undo.pop()?;
        self.redo.push(std::mem::replace(&mut self.plan, previous));
        Some(self.review())
    }

    /// Goes forward one undone edit; None when there is nothing to redo.
    pub fn redo(&mut self) -> Option<Result<Review, EditError>> {
        let next = self.redo.pop()?;
        self.undo.push(std::mem::replace(&mut self.plan, next));
        Some(self.review())
    }

    /// Reviews the current plan (and refreshes the risks stored in its steps).
    pub fn review(&mut self) -> Result<Review, EditError> {
        let mut plan = self.plan.clone();
        let review = self.review_plan(&mut plan)?;
        self.plan = plan;
        Ok(review)
    }

    /// Checks the order, then walks the steps on the predicted scene: before each extract, what
    /// the object still holds up and what pulling it would put at risk.
    fn review_plan(&self, plan: &mut Plan) -> Result<Review, EditError> {
        let problems = check(plan, &self.scene, Path::new(&plan.scene));
        let mut hazards = Vec::new();
        let mut risks = Vec::with_capacity(plan.steps.len());
        let mut boxes = self.scene.boxes();
        let mut held: Vec<ObjectId> = Vec::new();
        for (index, step) in plan.steps.iter_mut().enumerate() {
            let present = boxes.iter().any(|(id, _)| *id == step.object);
            let mut risk = Vec::new();
            if present {
                match step.action {
                    Action::Extract => {
                        let state = render_state(&self.scene, &boxes);
                        let analysis = analyse(&state, self.predictor.as_ref(), &self.config)?;
                        let supported: Vec<ObjectId> = analysis
                            .graph
                            .supported(step.object)
                            .into_iter()
                            .map(|(id, _)| id)
                            .filter(|id| !held.contains(id))
                            .collect();
                        if !supported.is_empty() {
                            hazards.push(Hazard::StillSupports {
                                step: index,
                                object: step.object,
                                supported,
                            });
                        }
                        if let Some(p) = analysis
                            .predictions
                            .iter()
                            .find(|p| p.target == step.object)
                        {
                            risk = collapse_scores(
                                &p.heatmap,
                                &state.masks,
                                self.config.collapse_threshold,
                            )
                            .into_iter()
                            .filter(|(o, _)| *o != step.object && !held.contains(o))
                            .map(|(object, score)| Risk { object, score })
                            .collect();
                            risk.sort_by(|a, b| {
                                b.score.total_cmp(&a.score).then(a.object.cmp(&b.object))
                            });
                        }
                        for r in risk.iter().filter(|r| r.score > self.cp_max) {
                            hazards.push(Hazard::Risky {
                                step: index,
                                object: step.object,
                                at_risk: r.object,
                                score: r.score,
                            });
                        }
                        boxes.retain(|(id, _)| *id != step.object);
                        held.retain(|h| *h != step.object);
                    }
                    Action::Hold => held.push(step.object),
                    Action::Release => held.retain(|h| *h != step.object),
                    Action::Move | Action::Place | Action::Push | Action::Topple => {
                        if step.action == Action::Move {
                            held.push(step.object);
                        }
                        if let (Some(pose), Some(slot)) = (
                            step.pose,
                            boxes.iter_mut().find(|(id, _)| *id == step.object),
                        ) {
                            slot.1 = pose;
                        }
                    }
                }
            } else if step.action == Action::Place
                && let Some(pose) = step.pose
            {
                boxes.push((step.object, pose));
                boxes.sort_by_key(|(id, _)| *id);
            }
            step.risk = risk.clone();
            risks.push(risk);
        }
        Ok(Review {
            problems,
            hazards,
            risks,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::geometric::GeometricPredictor;

    fn column() -> Scene {
        crate::testing::column(160, 120)
    }

    fn safe_plan() -> Plan {
        Plan {
            scene: "column".into(),
            task: Task::Extract { target: 1 },
            planner: "multi-step".into(),
            steps: [3, 2, 1]
                .into_iter()
                .map(|o| Step::new(Action::Extract, o, Arm::Right))
                .collect(),
        }
    }

    fn order(e: &Editor) -> Vec<ObjectId> {
        e.plan().steps.iter().map(|s| s.object).collect()
    }

    #[test]
    fn the_planned_order_is_safe() {
        let scene = column();
        let predictor = GeometricPredictor::default();
        let mut e = Editor::new(Arc::new(scene), safe_plan(), Arc::new(predictor));
        let review = e.review().unwrap();
        assert!(review.is_safe(), "{review:?}");
        assert_eq!(review.risks.len(), 3);
    }

    #[test]
    fn reordering_into_danger_is_reported_and_undone() {
        let scene = column();
        let predictor = GeometricPredictor::default();
        let mut e = Editor::new(Arc::new(scene), safe_plan(), Arc::new(predictor));
        // Pull the bottom box first.
        let review = e.apply(Edit::Reorder { from: 2, to: 0 }).unwrap();
        assert_eq!(order(&e), vec![1, 3, 2]);
        assert_eq!(e.plan().planner, "edited");
        assert!(
            review.hazards.contains(&Hazard::StillSupports {
                step: 0,
                object: 1,
                supported: vec![2]
            }),
            "{review:?}"
        );
        assert!(review.hazards.iter().any(|h| matches!(
            h,
            Hazard::Risky {
                step: 0,
                at_risk: 2,
                ..
            }
        )));
        assert!(
            review.problems.is_empty(),
            "the order can run, it is just unsafe"
        );
        // Undo brings the safe plan back; redo the unsafe one.
        assert!(e.undo().unwrap().unwrap().is_safe());
        assert_eq!(order(&e), vec![3, 2, 1]);
        assert!(!e.redo().unwrap().unwrap().is_safe());
        assert_eq!(order(&e), vec![1, 3, 2]);
        assert!(e.redo().is_none());
    }

    #[test]
    fn delete_insert_arm_grasp_and_target() {
        let scene = column();
        let predictor = GeometricPredictor::default();
        let mut e = Editor::new(Arc::new(scene), safe_plan(), Arc::new(predictor));
        // Deleting the first step leaves the middle box pulled from under the top one.
        let review = e.apply(Edit::Delete { index: 0 }).unwrap();
        assert_eq!(order(&e), vec![2, 1]);
        assert!(
            review
                .hazards
                .iter()
                .any(|h| matches!(h, Hazard::StillSupports { object: 2, .. }))
        );
        // Inserting a hold of the top box with the left arm makes the middle pull safe to the
        // held box; the review no longer counts it.
        let hold = Step::new(Action::Hold, 3, Arm::Left);
        let review = e
            .apply(Edit::Insert {
                index: 0,
                step: hold,
            })
            .unwrap();
        assert_eq!(order(&e), vec![3, 2, 1]);
        assert!(
            !review
                .hazards
                .iter()
                .any(|h| matches!(h, Hazard::StillSupports { object: 2, .. })),
            "{review:?}"
        );
        // Changing the arm of the middle pull to the busy left arm is an order problem.
        let review = e
            .apply(Edit::SetArm {
                index: 1,
                arm: Arm::Left,
            })
            .unwrap();
        assert!(
            review
                .problems
                .iter()
                .any(|p| p.message.contains("left arm still holds object 3")),
            "{review:?}"
        );
        e.undo();
        let review = e
            .apply(Edit::SetGrasp {
                index: 1,
                grasp: Some(GraspKind::Top),
            })
            .unwrap();
        assert_eq!(e.plan().steps[1].grasp, Some(GraspKind::Top));
        assert!(review.problems.is_empty());
        // Retargeting to the top box, which the plan holds and never extracts, is reported.
        let review = e.apply(Edit::SetTarget { target: 3 }).unwrap();
        assert!(
            review
                .problems
                .iter()
                .any(|p| p.message.contains("never extracts the target 3"))
        );
        assert_eq!(
            e.apply(Edit::SetTarget { target: 9 }),
            Err(EditError::UnknownTarget(9))
        );
        assert_eq!(
            e.apply(Edit::Delete { index: 7 }),
            Err(EditError::NoStep { index: 7, len: 3 })
        );
        // Five edits applied and one of them undone on the way: four are left to undo.
        let mut undone = 0;
        while e.undo().is_some() {
            undone += 1;
        }
        assert_eq!(undone, 4, "the undone SetArm left four");
        assert_eq!(order(&e), vec![3, 2, 1]);
        assert_eq!(e.plan().planner, "multi-step");
    }
}
