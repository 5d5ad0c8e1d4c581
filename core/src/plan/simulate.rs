//! Validation in the physics twin: carry out a plan's steps one by one and see what moves.

use super::{Action, Plan, Task};
use crate::scene::{ObjectId, Scene};
use crate::sim::{PhysicsTwin, SimParams, motions};

/// What one step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub index: usize,
    /// Nothing other than the handled object moved more than the threshold.
    pub ok: bool,
    /// The other objects that moved more than the threshold, with their displacement (metres).
    pub moved: Vec<(ObjectId, f64)>,
    /// Every object's pose once the step has settled (taken-out objects are gone).
    pub after: Vec<(ObjectId, crate::scene::OrientedBox)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SimulationReport {
    /// Every step was ok and the task is done (the target, or everything, is out).
    pub success: bool,
    pub steps: Vec<StepReport>,
    /// Objects still in the shelf at the end.
    pub remaining: Vec<ObjectId>,
    /// For a pack plan: how the bin turned out.
    pub pack: Option<super::pack::PackReport>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOptions {
    pub sim: SimParams,
    /// Displacement above which an object counts as moved, metres (5 mm, as the ground truth).
    pub moved_threshold: f64,
    /// Arm speed, m/s.
    pub speed: f64,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        Self {
            sim: SimParams::default(),
            moved_threshold: 0.005,
            speed: 0.2,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimulateError {
    #[error("the scene has objects without 3D boxes ({0:?}); the physics twin needs them")]
    NeedsBoxes(Vec<ObjectId>),
    #[error("step {index}: a {action} step needs a pose")]
    NoPose { index: usize, action: &'static str },
}

/// Runs a (checked) plan in the physics twin.
pub fn simulate(
    scene: &Scene,
    plan: &Plan,
    opts: &SimulateOptions,
) -> Result<SimulationReport, SimulateError> {
    let mut run = Rehearsal::new(scene, plan, opts)?;
    while run.step().transpose()?.is_some() {}
    Ok(run.finish())
}

/// A plan carried out in the twin one step at a time, so that an executor can report each step
/// as it happens and stop between steps.
pub struct Rehearsal<'a> {
    scene: &'a Scene,
    plan: &'a Plan,
    opts: &'a SimulateOptions,
    twin: PhysicsTwin,
    reports: Vec<StepReport>,
}

impl<'a> Rehearsal<'a> {
    pub fn new(
        scene: &'a Scene,
        plan: &'a Plan,
        opts: &'a SimulateOptions,
    ) -> Result<Self, SimulateError> {
        let missing = scene.objects_without_boxes();
        if !missing.is_empty() {
            return Err(SimulateError::NeedsBoxes(missing));
        }
        let mut twin = PhysicsTwin::new(&scene.shelf, &scene.boxes(), &opts.sim);
        if let Task::Pack { bin } = &plan.task {
            for w in bin.walls() {
                twin.add_fixture(&w);
            }
        }
        Ok(Self {
            scene,
            plan,
            opts,
            twin,
            reports: Vec::with_capacity(plan.steps.len()),
        })
    }

    /// Steps carried out so far.
    pub fn done(&self) -> usize {
        self.reports.len()
    }

    /// Carries out the next step; `None` once every step is done.
    pub fn step(&mut self) -> Option<Result<&StepReport, SimulateError>> {
        let index = self.reports.len();
        let step = self.plan.steps.get(index)?;
        let (twin, opts) = (&mut self.twin, self.opts);
        let before = twin.boxes();
        let o = step.object;
        let goal = || {
            step.pose.ok_or(SimulateError::NoPose {
                index,
                action: step.action.name(),
            })
        };
        let acted = (|| {
            match step.action {
                Action::Extract => {
                    twin.pull_out(o, opts.speed);
                }
                Action::Hold => {
                    twin.hold(o);
                }
                Action::Release => {
                    twin.release(o);
                }
                Action::Move => {
                    twin.carry(o, &goal()?, opts.speed);
                }
                Action::Place => twin.add_box(o, &goal()?),
                Action::Push => {
                    twin.push(o, &goal()?.center, super::pack::PUSH_SPEED);
                }
                Action::Topple => {
                    let now = twin.box_of(o).map_or(goal()?.center, |b| b.center);
                    twin.topple(o, &(goal()?.center - now), super::pack::PUSH_SPEED);
                }
            }
            Ok(())
        })();
        if let Err(e) = acted {
            return Some(Err(e));
        }
        twin.settle();
        let after = twin.boxes();
        let moved: Vec<(ObjectId, f64)> = motions(&before, &after)
            .into_iter()
            .filter(|m| m.id != o && m.displacement > opts.moved_threshold)
            .map(|m| (m.id, m.displacement))
            .collect();
        self.reports.push(StepReport {
            index,
            ok: moved.is_empty(),
            moved,
            after,
        });
        self.reports.last().map(Ok)
    }

    /// The report over the steps carried out (all of them, unless the caller stopped early).
    pub fn finish(self) -> SimulationReport {
        let Self {
            scene,
            plan,
            twin,
            reports,
            ..
        } = self;
        let shelf = &scene.shelf;
        let remaining: Vec<ObjectId> = twin
            .boxes()
            .iter()
            .filter(|(_, b)| shelf.contains(&b.center, 0.005))
            .map(|(id, _)| *id)
            .collect();
        let mut pack = None;
        let done = match plan.task {
            Task::Extract { target } => !remaining.contains(&target),
            Task::Clear => remaining.is_empty(),
            // Every placed object is still in the shelf.
            Task::Replenish => plan
                .steps
                .iter()
                .filter(|s| s.action == Action::Place)
                .all(|s| {
                    twin.box_of(s.object)
                        .is_some_and(|b| shelf.contains(&b.center, 0.005))
                }),
            // Every goal pose (the last pose each object was sent to) is filled (eq. 1).
            Task::Pack { .. } => {
                let mut goals: Vec<(ObjectId, crate::scene::OrientedBox)> = Vec::new();
                for s in &plan.steps {
                    if let (Action::Place | Action::Push, Some(p)) = (s.action, s.pose) {
                        goals.retain(|(o, _)| *o != s.object);
                        goals.push((s.object, p));
                    }
                }
                let goals: Vec<_> = goals.into_iter().map(|(_, g)| g).collect();
                let report = super::pack::judge(&goals, &twin.boxes());
                let full = report.filled == report.goals && remaining.is_empty();
                pack = Some(report);
                full
            }
        };
        SimulationReport {
            success: done && reports.len() == plan.steps.len() && reports.iter().all(|r| r.ok),
            steps: reports,
            remaining,
            pack,
        }
    }
}
