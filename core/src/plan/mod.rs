//! Plans: what the robot is to do, step by step, and the checks a plan must pass before it runs.
//!
//! The file format is `docs/plan-format.md`. A plan is checked against the scene it was made for:
//! every step names known objects and arms, and the steps make sense in order (nothing is handled
//! after it is out of the shelf, an arm holds one thing at a time, a release follows a hold).

pub mod benchmark;
pub mod edit;
pub mod grasp_order;
pub mod pack;
pub mod planners;
pub mod replenish;
pub mod simulate;

/// A step names its grasp by the grasp module's kind.
pub use crate::grasp::GraspKind;

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::scene::format::BoxJson;
use crate::scene::{ObjectId, OrientedBox, Problem, Scene};

pub const PLAN_VERSION: u32 = 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arm {
    Left,
    Right,
}

impl fmt::Display for Arm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Arm::Left => "left",
            Arm::Right => "right",
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    /// Pull the object out of the shelf.
    Extract,
    /// Grip the object and keep it where it is.
    Hold,
    /// Let go of a held object.
    Release,
    /// Carry the object to `pose` inside the shelf; the arm keeps it there until a `release`.
    Move,
    /// Put a new object at `pose`.
    Place,
    /// Push the object towards `pose`.
    Push,
    /// Tip the object over.
    Topple,
}

impl Action {
    pub fn name(self) -> &'static str {
        match self {
            Action::Extract => "extract",
            Action::Hold => "hold",
            Action::Release => "release",
            Action::Move => "move",
            Action::Place => "place",
            Action::Push => "push",
            Action::Topple => "topple",
        }
    }
}

/// The predicted collapse score (paper 000 eq. 3) of one other object for a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Risk {
    pub object: ObjectId,
    pub score: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub action: Action,
    pub object: ObjectId,
    pub arm: Arm,
    pub grasp: Option<GraspKind>,
    /// Where `move`, `place` and `push` take the object.
    pub pose: Option<OrientedBox>,
    /// Predicted collapse score of every other object, highest first.
    pub risk: Vec<Risk>,
}

impl Step {
    pub fn new(action: Action, object: ObjectId, arm: Arm) -> Self {
        Self {
            action,
            object,
            arm,
            grasp: None,
            pose: None,
            risk: Vec::new(),
        }
    }

    /// The highest predicted collapse score of the step, 0 when none was predicted.
    pub fn max_risk(&self) -> f64 {
        self.risk.iter().map(|r| r.score).fold(0.0, f64::max)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Take one target out.
    Extract { target: ObjectId },
    /// Take everything out.
    Clear,
    /// Put a new object on the shelf.
    Replenish,
    /// Move every object into a goal bin.
    Pack { bin: pack::Bin },
}

impl Task {
    pub fn name(&self) -> &'static str {
        match self {
            Task::Extract { .. } => "extract",
            Task::Clear => "clear",
            Task::Replenish => "replenish",
            Task::Pack { .. } => "pack",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The scene the plan was made for, as the user named it.
    pub scene: String,
    pub task: Task,
    /// The planner that made it (`multi-step`, `bimanual`, ...), or `edited`.
    pub planner: String,
    pub steps: Vec<Step>,
}

// ---------------------------------------------------------------------------------------------
// The file.

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StepJson {
    action: Action,
    object: ObjectId,
    arm: Arm,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    grasp: Option<GraspKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pose: Option<BoxJson>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    risk: Vec<Risk>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanJson {
    version: u32,
    scene: String,
    task: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    target: Option<ObjectId>,
    /// The goal bin of a pack plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    bin: Option<pack::BinJson>,
    #[serde(default)]
    planner: String,
    steps: Vec<StepJson>,
}

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{}", crate::scene::format::join_problems(.0))]
    Invalid(Vec<Problem>),
    #[error("cannot write {}: {source}", .path.display())]
    Write {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl PlanError {
    pub fn problems(&self) -> &[Problem] {
        match self {
            PlanError::Invalid(p) => p,
            PlanError::Write { .. } => &[],
        }
    }
}

fn problem(file: &Path, field: impl Into<String>, message: impl Into<String>) -> Problem {
    Problem {
        file: file.to_path_buf(),
        field: field.into(),
        message: message.into(),
    }
}

impl Plan {
    pub fn to_json(&self) -> String {
        let file = PlanJson {
            version: PLAN_VERSION,
            scene: self.scene.clone(),
            task: self.task.name().to_string(),
            target: match self.task {
                Task::Extract { target } => Some(target),
                _ => None,
            },
            bin: match &self.task {
                Task::Pack { bin } => Some(bin.to_json()),
                _ => None,
            },
            planner: self.planner.clone(),
            steps: self
                .steps
                .iter()
                .map(|s| StepJson {
                    action: s.action,
                    object: s.object,
                    arm: s.arm,
                    grasp: s.grasp,
                    pose: s.pose.as_ref().map(BoxJson::from_box),
                    risk: s
                        .risk
                        .iter()
                        .map(|r| Risk {
                            object: r.object,
                            score: (r.score * 1e4).round() / 1e4,
                        })
                        .collect(),
                })
                .collect(),
        };
        let mut text = serde_json::to_string_pretty(&file).expect("plan JSON always serialises");
        text.push('\n');
        text
    }

    /// Parses plan text; `origin` names it in problems. The plan is not yet checked against a
    /// scene: see [`check`].
    pub fn from_json(text: &str, origin: &Path) -> Result<Plan, PlanError> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            PlanError::Invalid(vec![problem(origin, "", format!("not valid JSON: {e}"))])
        })?;
        match value.get("version").and_then(serde_json::Value::as_u64) {
            Some(v) if v == u64::from(PLAN_VERSION) => {}
            Some(v) => {
                return Err(PlanError::Invalid(vec![problem(
                    origin,
                    "version",
                    format!("unknown plan version {v}; this Cairn reads version {PLAN_VERSION}"),
                )]));
            }
            None => {
                return Err(PlanError::Invalid(vec![problem(
                    origin,
                    "version",
                    "missing or not a whole number",
                )]));
            }
        }
        let file: PlanJson = serde_path_to_error::deserialize(value).map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { String::new() } else { field };
            PlanError::Invalid(vec![problem(origin, field, e.into_inner().to_string())])
        })?;
        let mut problems = Vec::new();
        let task = match (file.task.as_str(), file.target) {
            ("pack", _) => match &file.bin {
                Some(j) => match pack::Bin::from_json(j, origin, "bin") {
                    Ok(bin) => Task::Pack { bin },
                    Err(found) => {
                        problems.extend(found);
                        Task::Clear
                    }
                },
                None => {
                    problems.push(problem(origin, "bin", "a pack plan names its goal bin"));
                    Task::Clear
                }
            },
            ("extract", Some(target)) => Task::Extract { target },
            ("extract", None) => {
                problems.push(problem(
                    origin,
                    "target",
                    "an extract plan names its target",
                ));
                Task::Clear
            }
            ("clear", _) => Task::Clear,
            ("replenish", _) => Task::Replenish,
            (other, _) => {
                problems.push(problem(
                    origin,
                    "task",
                    format!(
                        "unknown task '{other}' (this Cairn runs extract, clear, replenish and pack)"
                    ),
                ));
                Task::Clear
            }
        };
        let mut steps = Vec::with_capacity(file.steps.len());
        for (i, s) in file.steps.into_iter().enumerate() {
            if let Some(p) = &s.pose {
                p.check(origin, &format!("steps[{i}].pose"), &mut problems);
            }
            for (k, r) in s.risk.iter().enumerate() {
                if !(0.0..=1.0).contains(&r.score) {
                    problems.push(problem(
                        origin,
                        format!("steps[{i}].risk[{k}].score"),
                        format!("must be in [0, 1], got {}", r.score),
                    ));
                }
            }
            steps.push(Step {
                action: s.action,
                object: s.object,
                arm: s.arm,
                grasp: s.grasp,
                pose: s.pose.map(|p| p.to_box()),
                risk: s.risk,
            });
        }
        if !problems.is_empty() {
            return Err(PlanError::Invalid(problems));
        }
        Ok(Plan {
            scene: file.scene,
            task,
            planner: file.planner,
            steps,
        })
    }
}

/// Reads a plan file and checks it against the scene it is for.
pub fn load(path: &Path, scene: &Scene) -> Result<Plan, PlanError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        let message = match e.kind() {
            std::io::ErrorKind::NotFound => "missing".to_string(),
            _ => format!("unreadable: {e}"),
        };
        PlanError::Invalid(vec![problem(path, "", message)])
    })?;
    let plan = Plan::from_json(&text, path)?;
    let problems = check(&plan, scene, path);
    if problems.is_empty() {
        Ok(plan)
    } else {
        Err(PlanError::Invalid(problems))
    }
}

/// Writes a plan atomically.
pub fn save(plan: &Plan, path: &Path) -> Result<(), PlanError> {
    crate::io::write_atomic(path, plan.to_json().as_bytes()).map_err(|source| PlanError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Everything wrong with a plan for a scene: unknown objects, steps that need a pose and have
/// none, and orders that cannot be carried out. Empty when the plan can run.
pub fn check(plan: &Plan, scene: &Scene, origin: &Path) -> Vec<Problem> {
    let known: BTreeSet<ObjectId> = scene.objects.iter().map(|o| o.id).collect();
    let mut problems = Vec::new();
    let mut out: BTreeSet<ObjectId> = BTreeSet::new();
    let mut holding: BTreeMap<Arm, ObjectId> = BTreeMap::new();
    let mut placed: BTreeSet<ObjectId> = BTreeSet::new();
    if let Task::Extract { target } = plan.task
        && !known.contains(&target)
    {
        problems.push(problem(
            origin,
            "target",
            format!("names unknown object {target}"),
        ));
    }
    for (i, s) in plan.steps.iter().enumerate() {
        let at = |field: &str| format!("steps[{i}].{field}");
        let o = s.object;
        let exists = known.contains(&o) || placed.contains(&o);
        match s.action {
            Action::Place => {
                if exists && !out.contains(&o) {
                    problems.push(problem(
                        origin,
                        at("object"),
                        format!("object {o} is already in the shelf; place puts a new one"),
                    ));
                }
                placed.insert(o);
                out.remove(&o);
            }
            _ if !exists => {
                problems.push(problem(
                    origin,
                    at("object"),
                    format!("names unknown object {o}"),
                ));
                continue;
            }
            _ if out.contains(&o) => {
                problems.push(problem(
                    origin,
                    at("object"),
                    format!("object {o} was already taken out"),
                ));
                continue;
            }
            _ => {}
        }
        if matches!(s.action, Action::Move | Action::Place | Action::Push) && s.pose.is_none() {
            problems.push(problem(
                origin,
                at("pose"),
                format!(
                    "a {} step needs the pose to take the object to",
                    s.action.name()
                ),
            ));
        }
        let busy_with = holding.get(&s.arm).copied();
        match s.action {
            Action::Hold => {
                if let Some((arm, _)) = holding.iter().find(|(_, h)| **h == o) {
                    problems.push(problem(
                        origin,
                        at("object"),
                        format!("object {o} is already held by the {arm} arm"),
                    ));
                } else if let Some(other) = busy_with {
                    problems.push(problem(
                        origin,
                        at("arm"),
                        format!("the {} arm still holds object {other}", s.arm),
                    ));
                } else {
                    holding.insert(s.arm, o);
                }
            }
            Action::Release => {
                if busy_with == Some(o) {
                    holding.remove(&s.arm);
                } else {
                    problems.push(problem(
                        origin,
                        at("object"),
                        format!("the {} arm does not hold object {o}", s.arm),
                    ));
                }
            }
            _ => {
                if let Some(other) = busy_with.filter(|h| *h != o) {
                    problems.push(problem(
                        origin,
                        at("arm"),
                        format!("the {} arm still holds object {other}", s.arm),
                    ));
                }
                if let Some((arm, _)) = holding.iter().find(|(a, h)| **h == o && **a != s.arm) {
                    problems.push(problem(
                        origin,
                        at("object"),
                        format!("object {o} is held by the {arm} arm"),
                    ));
                }
                match s.action {
                    Action::Extract => {
                        out.insert(o);
                        holding.retain(|_, h| *h != o);
                    }
                    // The arm that carried an object keeps it where it put it until a release.
                    Action::Move if busy_with.is_none() => {
                        holding.insert(s.arm, o);
                    }
                    _ => {}
                }
            }
        }
    }
    match plan.task {
        Task::Extract { target } if known.contains(&target) && !out.contains(&target) => {
            problems.push(problem(
                origin,
                "steps",
                format!("the plan never extracts the target {target}"),
            ));
        }
        Task::Clear => {
            let left: Vec<String> = known.difference(&out).map(ToString::to_string).collect();
            if !left.is_empty() {
                problems.push(problem(
                    origin,
                    "steps",
                    format!(
                        "a clear plan leaves objects {} in the shelf",
                        left.join(", ")
                    ),
                ));
            }
        }
        Task::Pack { bin } => {
            problems.extend(bin.shelf_problem(scene, origin, "bin"));
            let left: Vec<String> = known
                .iter()
                .filter(|o| !out.contains(o) && !placed.contains(o))
                .map(ToString::to_string)
                .collect();
            if !left.is_empty() {
                problems.push(problem(
                    origin,
                    "steps",
                    format!(
                        "a pack plan leaves objects {} in the shelf",
                        left.join(", ")
                    ),
                ));
            }
            if !out.is_empty() {
                let lost: Vec<String> = out.iter().map(ToString::to_string).collect();
                problems.push(problem(
                    origin,
                    "steps",
                    format!(
                        "objects {} are taken out but never placed in the bin",
                        lost.join(", ")
                    ),
                ));
            }
            for (i, s) in plan.steps.iter().enumerate() {
                if matches!(s.action, Action::Place | Action::Push)
                    && let Some(p) = s.pose
                    && !bin.contains(&p.center, 0.005)
                {
                    problems.push(problem(
                        origin,
                        format!("steps[{i}].pose"),
                        format!("takes object {} outside the goal bin", s.object),
                    ));
                }
            }
        }
        Task::Replenish if !plan.steps.iter().any(|s| s.action == Action::Place) => {
            problems.push(problem(
                origin,
                "steps",
                "a replenish plan places no new object",
            ));
        }
        _ => {}
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column() -> Scene {
        crate::testing::column(160, 120)
    }

    fn plan(steps: Vec<Step>) -> Plan {
        Plan {
            scene: "column".into(),
            task: Task::Extract { target: 1 },
            planner: "test".into(),
            steps,
        }
    }

    fn messages(p: &Plan) -> Vec<String> {
        check(p, &column(), Path::new("PLAN.json"))
            .iter()
            .map(ToString::to_string)
            .collect()
    }

    #[test]
    fn a_good_plan_passes_and_round_trips() {
        let mut first = Step::new(Action::Extract, 3, Arm::Right);
        first.risk = vec![Risk {
            object: 2,
            score: 0.01,
        }];
        let p = plan(vec![
            first,
            Step::new(Action::Extract, 2, Arm::Right),
            Step::new(Action::Extract, 1, Arm::Left),
        ]);
        assert!(messages(&p).is_empty());
        let again = Plan::from_json(&p.to_json(), Path::new("PLAN.json")).unwrap();
        assert_eq!(again, p);
        assert!(p.to_json().contains("\"action\": \"extract\""));
    }

    #[test]
    fn impossible_orders_are_named() {
        let p = plan(vec![
            Step::new(Action::Hold, 2, Arm::Left),
            Step::new(Action::Hold, 3, Arm::Left),
            Step::new(Action::Extract, 2, Arm::Right),
            Step::new(Action::Extract, 9, Arm::Right),
            Step::new(Action::Extract, 3, Arm::Right),
            Step::new(Action::Release, 3, Arm::Right),
            Step::new(Action::Move, 3, Arm::Right),
            Step::new(Action::Release, 1, Arm::Left),
        ]);
        let m = messages(&p);
        let has = |s: &str| m.iter().any(|x| x.contains(s));
        assert!(
            has("steps[1].arm: the left arm still holds object 2"),
            "{m:#?}"
        );
        assert!(
            has("steps[2].object: object 2 is held by the left arm"),
            "{m:#?}"
        );
        assert!(has("steps[3].object: names unknown object 9"), "{m:#?}");
        assert!(
            has("steps[5].object: object 3 was already taken out"),
            "{m:#?}"
        );
        assert!(
            has("steps[6].object: object 3 was already taken out"),
            "{m:#?}"
        );
        assert!(
            has("steps[7].object: the left arm does not hold object 1"),
            "{m:#?}"
        );
        assert!(has("steps: the plan never extracts the target 1"), "{m:#?}");
        let mut moving = Step::new(Action::Move, 1, Arm::Right);
        moving.pose = None;
        let m = messages(&plan(vec![
            moving,
            Step::new(Action::Extract, 1, Arm::Right),
        ]));
        assert!(
            m.iter()
                .any(|x| x.contains("steps[0].pose: a move step needs the pose")),
            "{m:#?}"
        );
    }

    #[test]
    fn file_errors_name_the_field() {
        let origin = Path::new("PLAN.json");
        let bad_arm = r#"{"version": 1, "scene": "s", "task": "clear",
            "steps": [{"action": "extract", "object": 1, "arm": "middle"}]}"#;
        let e = Plan::from_json(bad_arm, origin).unwrap_err().to_string();
        assert!(e.contains("steps[0].arm"), "{e}");
        let bad_version = r#"{"version": 3, "scene": "s", "task": "clear", "steps": []}"#;
        let e = Plan::from_json(bad_version, origin)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown plan version 3"), "{e}");
        let bad_action = r#"{"version": 1, "scene": "s", "task": "clear",
            "steps": [{"action": "juggle", "object": 1, "arm": "left"}]}"#;
        let e = Plan::from_json(bad_action, origin).unwrap_err().to_string();
        assert!(e.contains("steps[0].action"), "{e}");
        let no_target = r#"{"version": 1, "scene": "s", "task": "extract", "steps": []}"#;
        let e = Plan::from_json(no_target, origin).unwrap_err().to_string();
        assert!(
            e.contains("target: an extract plan names its target"),
            "{e}"
        );
    }
}
