//! Replenishment planning after paper 001 section 2.3: simple replenishment into a free
//! candidate (2.3.1), bimanual replenishment that moves the one object in a candidate's way and
//! holds it there while the other arm places (2.3.2, eqs. 5-6), and bimanual rearrangement that
//! first moves the object which would fall if that one moved (2.3.3, eqs. 7-9).
//!
//! Choices where the paper is silent or contradicts itself, each tested below:
//! - Overlap with a collapse region is measured as the share of an object's pixels inside it
//!   (paper 000's collapse score), not as the IoU the paper writes: an IoU shrinks when the region
//!   also covers other objects, so it would call a move safe exactly when it drops several. The
//!   threshold th is the planners' cp_max (0.05).
//! - The paper leaves the candidate's own object B_i out of the movability test; Cairn keeps it
//!   in, since a B_i that falls ruins the placement beside it.
//! - Eq. 6 moves B_s by (w' + w_s)/2 + g, which clears the candidate only when B_s sits centred
//!   on it. Cairn moves it at least that far, and further when needed to clear the candidate,
//!   in the direction of the candidate's side (away from B_i: the printed signs only agree with
//!   the geometry when eqs. 3-4 are read with their names swapped, see the module above).
//! - Eq. 7 says argmin where the text says "the highest overlapping rate"; Cairn takes the
//!   highest: the object most endangered by moving B_s is the one to move first.
//! - A disorganized B_s or B_k is set upright as it is moved (2.3.2: "rotated, aligned with the
//!   organized arrangement"), standing where its lowest point stood.
//! - Only one rearrangement, as in the paper: an arm that holds B_k cannot also place.

use super::{Candidate, FrontBox, Side, candidates};
use crate::collapse::{CollapsePredictor, PredictError, collapse_scores};
use crate::plan::planners::PlannerConfig;
use crate::plan::{Action, Arm, Plan, Risk, Step, Task};
use crate::render::render_state;
use crate::scene::{ObjectId, OrientedBox, Scene};

/// The new object and the gripper, in the front-view millimetres of the candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplenishRequest {
    /// Front-view width w' and height h'.
    pub width: f64,
    pub height: f64,
    /// Extent into the shelf.
    pub depth: f64,
    /// Finger thickness g.
    pub margin: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplenishError {
    #[error("the new object's size and margin must be positive millimetres")]
    BadSize,
    #[error("the scene has objects without 3D boxes ({0:?}); placement candidates need them")]
    NeedsBoxes(Vec<ObjectId>),
    #[error(
        "no way to place the new object: of {candidates} placement candidates none is free, and \
         none can be freed by moving one object (moves that would drop another object are not \
         taken)"
    )]
    NoPlace { candidates: usize },
    #[error(transparent)]
    Predict(#[from] PredictError),
}

/// Which paper 001 strategy a plan uses, in the order they are tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    Simple,
    Bimanual,
    Rearrangement,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Simple => "simple",
            Strategy::Bimanual => "bimanual",
            Strategy::Rearrangement => "rearrangement",
        }
    }
}

/// The arm that makes room and holds; the other one places.
const HOLDING_ARM: Arm = Arm::Left;
const PLACING_ARM: Arm = Arm::Right;

/// Plans putting a new object on the shelf. With a predictor, moves are checked against its
/// collapse maps and an endangered neighbour is rearranged first (the paper's method); without
/// one, the object in a candidate's way is moved unchecked (the paper's comparison without
/// collapse prediction). The plan's `planner` names the strategy, with `-unchecked` appended when
/// no predictor was consulted.
pub fn plan_replenish(
    scene: &Scene,
    scene_name: &str,
    request: &ReplenishRequest,
    predictor: Option<&dyn CollapsePredictor>,
    config: &PlannerConfig,
) -> Result<Plan, ReplenishError> {
    let r = request;
    if !([r.width, r.height, r.depth]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
        && r.margin.is_finite()
        && r.margin >= 0.0)
    {
        return Err(ReplenishError::BadSize);
    }
    let missing = scene.objects_without_boxes();
    if !missing.is_empty() {
        return Err(ReplenishError::NeedsBoxes(missing));
    }
    let new_id = scene.objects.iter().map(|o| o.id).max().unwrap_or(0) + 1;
    let all = candidates(scene, r.width, r.height, r.margin);
    let mut inside: Vec<&Candidate> = all.iter().filter(|c| c.inside).collect();
    // A resting place low on the shelf before one on a stack, then from the left.
    inside.sort_by(|a, b| {
        b.area
            .y
            .total_cmp(&a.area.y)
            .then(a.area.x.total_cmp(&b.area.x))
    });
    let finish = |strategy: Strategy, steps: Vec<Step>| Plan {
        scene: scene_name.to_string(),
        task: Task::Replenish,
        planner: if predictor.is_some() {
            strategy.name().to_string()
        } else {
            format!("{}-unchecked", strategy.name())
        },
        steps,
    };
    if let Some(free) = inside.iter().find(|c| c.free) {
        return Ok(finish(
            Strategy::Simple,
            vec![place_step(scene, free, r, new_id)],
        ));
    }
    let mut room = RoomMaker {
        template: scene,
        request: r,
        predictor,
        threshold: config.cp_max,
        collapse_threshold: config.support.collapse_threshold,
    };
    for c in &inside {
        if let Some((strategy, steps)) = room.make_room(scene, c, new_id)? {
            return Ok(finish(strategy, steps));
        }
    }
    Err(ReplenishError::NoPlace {
        candidates: all.len(),
    })
}

/// The pose of the new object at the centre of a candidate: at the depth of the object it goes
/// beside, its bottom a millimetre above the candidate's bottom edge so that it settles onto it.
fn place_step(scene: &Scene, c: &Candidate, r: &ReplenishRequest, id: ObjectId) -> Step {
    let beside = scene.object(c.object).and_then(|o| o.box3d);
    let y = beside.map_or(r.depth / 2000.0 + 0.01, |b| b.center.y);
    let bottom = (scene.shelf.height * 1000.0 - (c.area.y + c.area.h / 2.0)) / 1000.0;
    let pose = OrientedBox::axis_aligned(
        nalgebra::Point3::new(
            c.area.x / 1000.0,
            y,
            bottom.max(0.0) + r.height / 2000.0 + 0.001,
        ),
        nalgebra::Vector3::new(r.width / 1000.0, r.depth / 1000.0, r.height / 1000.0),
    );
    let mut step = Step::new(Action::Place, id, PLACING_ARM);
    step.pose = Some(pose);
    step
}

/// The box turned so that the axis nearest vertical is vertical, keeping its heading, standing
/// where its lowest point was.
pub fn upright(b: &OrientedBox) -> OrientedBox {
    use nalgebra::{UnitQuaternion, Vector3};
    let up = (0..3)
        .map(|k| {
            let axis = b.rotation * Vector3::ith(k, 1.0);
            if axis.z < 0.0 { -axis } else { axis }
        })
        .max_by(|a, c| a.z.total_cmp(&c.z))
        .expect("three axes");
    let align = UnitQuaternion::rotation_between(&up, &Vector3::z()).unwrap_or_default();
    let (lo, _) = b.aabb();
    let mut out = OrientedBox::new(b.center, b.size, align * b.rotation);
    let (new_lo, _) = out.aabb();
    out.center.z += lo.z - new_lo.z;
    out
}

/// Eq. 6, extended to clear the candidate: where B_s goes so that the candidate is free.
pub fn room_goal(s: &FrontBox, c: &Candidate, w: f64, h: f64, g: f64) -> (f64, f64) {
    let a = &c.area;
    match c.side {
        Side::Right => {
            let d = (w / 2.0 + s.w / 2.0 + g).max((a.x + a.w / 2.0) - (s.x - s.w / 2.0));
            (s.x + d, s.y)
        }
        Side::Left => {
            let d = (w / 2.0 + s.w / 2.0 + g).max((s.x + s.w / 2.0) - (a.x - a.w / 2.0));
            (s.x - d, s.y)
        }
        Side::Top => {
            let d = (h / 2.0 + s.h / 2.0 + g).max((s.y + s.h / 2.0) - (a.y - a.h / 2.0));
            (s.x, s.y - d)
        }
    }
}

/// Eq. 9: where B_k goes, beside B_s on its own side with a finger's gap.
pub fn rearrangement_goal(k: &FrontBox, s: &FrontBox, g: f64) -> (f64, f64) {
    if k.x < s.x {
        (s.x - s.w / 2.0 - k.w / 2.0 - g, k.y)
    } else {
        (s.x + s.w / 2.0 + k.w / 2.0 + g, k.y)
    }
}

struct RoomMaker<'a> {
    template: &'a Scene,
    request: &'a ReplenishRequest,
    predictor: Option<&'a dyn CollapsePredictor>,
    threshold: f64,
    collapse_threshold: f32,
}

impl RoomMaker<'_> {
    /// Every other object's share inside the collapse region of moving `id`, highest first.
    fn risk(&self, scene: &Scene, id: ObjectId) -> Result<Vec<Risk>, PredictError> {
        let Some(p) = self.predictor else {
            return Ok(Vec::new());
        };
        let heat = p.predict(scene, id)?;
        let mut risk: Vec<Risk> = collapse_scores(&heat, &scene.masks, self.collapse_threshold)
            .into_iter()
            .filter(|(o, _)| *o != id)
            .map(|(object, score)| Risk { object, score })
            .collect();
        risk.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.object.cmp(&b.object)));
        Ok(risk)
    }

    /// `id` set upright and moved so that its front view's centre is at (x, y), if that pose
    /// lies inside the shelf and in nobody else's way.
    fn goal_pose(&self, scene: &Scene, id: ObjectId, x: f64, y: f64) -> Option<OrientedBox> {
        let mut pose = upright(&scene.object(id)?.box3d?);
        let now = FrontBox::of(&pose, &scene.shelf);
        pose.center.x += (x - now.x) / 1000.0;
        pose.center.z -= (y - now.y) / 1000.0;
        let front = FrontBox::of(&pose, &scene.shelf);
        let clear = scene
            .boxes()
            .iter()
            .filter(|(o, _)| *o != id)
            .all(|(_, other)| !FrontBox::of(other, &scene.shelf).overlaps(&front));
        (clear && front.inside(&scene.shelf)).then_some(pose)
    }

    /// Steps that free candidate `c` and place the new object there, if one move (or one
    /// rearrangement and one move) can.
    fn make_room(
        &mut self,
        scene: &Scene,
        c: &Candidate,
        new_id: ObjectId,
    ) -> Result<Option<(Strategy, Vec<Step>)>, PredictError> {
        let in_way: Vec<ObjectId> = scene
            .boxes()
            .iter()
            .filter(|(_, b)| FrontBox::of(b, &scene.shelf).overlaps(&c.area))
            .map(|(id, _)| *id)
            .collect();
        // One arm moves one object.
        let [s] = in_way.as_slice() else {
            return Ok(None);
        };
        let s = *s;
        if s == c.object {
            return Ok(None);
        }
        let risk = self.risk(scene, s)?;
        let endangered: Vec<&Risk> = risk.iter().filter(|r| r.score >= self.threshold).collect();
        if endangered.is_empty() {
            return Ok(self
                .bimanual(scene, c, s, risk, new_id)
                .map(|steps| (Strategy::Bimanual, steps)));
        }
        // Rearrangement: the most endangered object other than B_i moves first, if moving it
        // endangers nothing.
        let Some(k) = endangered
            .iter()
            .find(|r| r.object != c.object)
            .map(|r| r.object)
        else {
            return Ok(None);
        };
        let k_risk = self.risk(scene, k)?;
        if k_risk.iter().any(|r| r.score >= self.threshold) {
            return Ok(None);
        }
        let (Some(kb), Some(sb)) = (
            scene.object(k).and_then(|o| o.box3d),
            scene.object(s).and_then(|o| o.box3d),
        ) else {
            return Ok(None);
        };
        let (x, y) = rearrangement_goal(
            &FrontBox::of(&upright(&kb), &scene.shelf),
            &FrontBox::of(&sb, &scene.shelf),
            self.request.margin,
        );
        let Some(k_goal) = self.goal_pose(scene, k, x, y) else {
            return Ok(None);
        };
        let mut moved = scene.boxes();
        for (id, b) in &mut moved {
            if *id == k {
                *b = k_goal;
            }
        }
        let after = render_state(self.template, &moved);
        let s_risk = self.risk(&after, s)?;
        if s_risk.iter().any(|r| r.score >= self.threshold) {
            return Ok(None);
        }
        let Some(rest) = self.bimanual(&after, c, s, s_risk, new_id) else {
            return Ok(None);
        };
        let mut first = Step::new(Action::Move, k, HOLDING_ARM);
        first.pose = Some(k_goal);
        first.risk = k_risk;
        let mut steps = vec![first, Step::new(Action::Release, k, HOLDING_ARM)];
        steps.extend(rest);
        Ok(Some((Strategy::Rearrangement, steps)))
    }

    /// Move B_s to its goal with the holding arm, place with the other, let go of B_s.
    fn bimanual(
        &self,
        scene: &Scene,
        c: &Candidate,
        s: ObjectId,
        risk: Vec<Risk>,
        new_id: ObjectId,
    ) -> Option<Vec<Step>> {
        // The goal is worked out for B_s as it will stand, set upright.
        let front = FrontBox::of(&upright(&scene.object(s)?.box3d?), &scene.shelf);
        let r = self.request;
        let (x, y) = room_goal(&front, c, r.width, r.height, r.margin);
        let goal = self.goal_pose(scene, s, x, y)?;
        let mut moving = Step::new(Action::Move, s, HOLDING_ARM);
        moving.pose = Some(goal);
        moving.risk = risk;
        Some(vec![
            moving,
            place_step(scene, c, r, new_id),
            Step::new(Action::Release, s, HOLDING_ARM),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::geometric::GeometricPredictor;
    use crate::plan::simulate::{SimulateOptions, simulate};
    use crate::scene::rotation_from_euler_xyz_degrees;
    use nalgebra::{Point3, Vector3};

    fn request(width: f64, height: f64) -> ReplenishRequest {
        ReplenishRequest {
            width,
            height,
            depth: 100.0,
            margin: 5.0,
        }
    }

    fn make(scene: &Scene, req: &ReplenishRequest, checked: bool) -> Result<Plan, ReplenishError> {
        let predictor = GeometricPredictor::default();
        plan_replenish(
            scene,
            "test",
            req,
            checked.then_some(&predictor as &dyn CollapsePredictor),
            &PlannerConfig::default(),
        )
    }

    fn succeeds(scene: &Scene, plan: &Plan) -> bool {
        assert!(crate::plan::check(plan, scene, std::path::Path::new("PLAN.json")).is_empty());
        simulate(scene, plan, &SimulateOptions::default())
            .unwrap()
            .success
    }

    #[test]
    fn a_new_book_goes_into_the_gap_and_stays() {
        let scene = crate::testing::built(
            &[
                (1, [0.05, 0.1, 0.075], [0.04, 0.1, 0.15]),
                (2, [0.094, 0.1, 0.075], [0.04, 0.1, 0.15]),
            ],
            160,
            120,
        );
        let plan = make(&scene, &request(40.0, 120.0), true).unwrap();
        assert_eq!(plan.planner, "simple");
        assert_eq!(plan.steps.len(), 1);
        let pose = plan.steps[0].pose.unwrap();
        assert_eq!(plan.steps[0].object, 3);
        // Beside book 2, on the floor, inside the shelf.
        assert!(pose.center.x > 0.114 && pose.center.x < 0.33);
        assert!((pose.center.z - 0.061).abs() < 0.002, "{pose:?}");
        assert!(succeeds(&scene, &plan));
    }

    #[test]
    fn a_full_shelf_has_no_place_and_bad_sizes_are_refused() {
        let scene = crate::testing::built(&[(1, [0.165, 0.14, 0.16], [0.33, 0.2, 0.32])], 160, 120);
        assert!(matches!(
            make(&scene, &request(40.0, 120.0), true),
            Err(ReplenishError::NoPlace { .. })
        ));
        assert_eq!(
            make(&scene, &request(-1.0, 1.0), true),
            Err(ReplenishError::BadSize)
        );
    }

    #[test]
    fn equation_6_moves_the_blocker_clear_of_the_candidate() {
        let s = FrontBox {
            x: 200.0,
            y: 250.0,
            w: 40.0,
            h: 160.0,
        };
        // A right candidate centred on B_s: eq. 6 exactly, (w' + w_s)/2 + g = 50.
        let on = Candidate {
            object: 1,
            side: Side::Right,
            area: FrontBox {
                x: 200.0,
                y: 250.0,
                w: 60.0,
                h: 160.0,
            },
            free: false,
            inside: true,
        };
        assert_eq!(room_goal(&s, &on, 50.0, 160.0, 5.0), (250.0, 250.0));
        // Off centre, further: B_s's left edge must reach the candidate's right edge (245).
        let off = Candidate {
            area: FrontBox {
                x: 215.0,
                ..on.area
            },
            ..on
        };
        assert_eq!(room_goal(&s, &off, 50.0, 160.0, 5.0), (265.0, 250.0));
        let left = Candidate {
            side: Side::Left,
            ..on
        };
        assert_eq!(room_goal(&s, &left, 50.0, 160.0, 5.0), (150.0, 250.0));
        // On top: lifted by (h' + h_s)/2 + g = 100 (y runs down).
        let top = Candidate {
            side: Side::Top,
            area: FrontBox {
                x: 200.0,
                y: 250.0,
                w: 60.0,
                h: 30.0,
            },
            ..on
        };
        assert_eq!(room_goal(&s, &top, 50.0, 30.0, 5.0), (200.0, 150.0));
        // Eq. 9: beside B_s on B_k's side, a finger apart.
        let k = FrontBox { x: 150.0, ..s };
        assert_eq!(rearrangement_goal(&k, &s, 5.0), (155.0, 250.0));
        let k = FrontBox { x: 260.0, ..s };
        assert_eq!(rearrangement_goal(&k, &s, 5.0), (245.0, 250.0));
    }

    #[test]
    fn upright_stands_a_leaning_box_where_it_touched_down() {
        let leaning = OrientedBox::new(
            Point3::new(0.2, 0.1, 0.07),
            Vector3::new(0.04, 0.1, 0.15),
            rotation_from_euler_xyz_degrees([0.0, 25.0, 0.0]),
        );
        let (lo, _) = leaning.aabb();
        let up = upright(&leaning);
        assert_eq!(
            super::super::classify(&up),
            super::super::ArrangementClass::Shelved
        );
        let (new_lo, new_hi) = up.aabb();
        assert!((new_lo.z - lo.z).abs() < 1e-9);
        assert!((new_hi.z - new_lo.z - 0.15).abs() < 1e-9);
    }

    /// Paper 001 Fig. 6 (a): a shelved row with a book leaning on its last one. Every
    /// candidate is taken; the one right of book 3 only by the leaning book 4.
    fn leaning_row() -> Scene {
        crate::testing::built_turned(
            crate::scene::Shelf::default(),
            &[
                (1, [0.04, 0.08, 0.075], [0.04, 0.1, 0.15], [0.0; 3]),
                (2, [0.1, 0.08, 0.075], [0.04, 0.1, 0.15], [0.0; 3]),
                (3, [0.18, 0.08, 0.075], [0.04, 0.1, 0.15], [0.0; 3]),
                (
                    4,
                    [0.24495, 0.08, 0.0783],
                    [0.04, 0.1, 0.15],
                    [0.0, -20.0, 0.0],
                ),
            ],
            160,
            120,
        )
    }

    #[test]
    fn bimanual_replenishment_moves_holds_places_and_lets_go() {
        let scene = leaning_row();
        let req = request(40.0, 140.0);
        let cands = candidates(&scene, req.width, req.height, req.margin);
        assert!(cands.iter().all(|c| !(c.free && c.inside)), "{cands:#?}");
        let plan = make(&scene, &req, true).unwrap();
        assert_eq!(plan.planner, "bimanual", "{plan:#?}");
        let actions: Vec<(Action, ObjectId, Arm)> = plan
            .steps
            .iter()
            .map(|s| (s.action, s.object, s.arm))
            .collect();
        assert_eq!(
            actions,
            vec![
                (Action::Move, 4, Arm::Left),
                (Action::Place, 5, Arm::Right),
                (Action::Release, 4, Arm::Left),
            ]
        );
        // The leaning book is stood up, out of the candidate.
        let goal = plan.steps[0].pose.unwrap();
        assert_eq!(
            super::super::classify(&goal),
            super::super::ArrangementClass::Shelved
        );
        assert!(succeeds(&scene, &plan));
    }

    /// Paper 001 Fig. 7, in a shelf 125 mm wide: a box standing on a wide one takes the wide
    /// one's top candidate, and a book stands beside it, leaning on it, so that lifting the box
    /// would drop the book. (The book is also in the way of the candidate right of the box, but
    /// the narrow shelf leaves no room to move it aside.)
    fn leaning_on_the_blocker() -> Scene {
        let shelf = crate::scene::Shelf {
            width: 0.125,
            ..crate::scene::Shelf::default()
        };
        crate::testing::built_turned(
            shelf,
            &[
                (1, [0.065, 0.1, 0.02], [0.12, 0.1, 0.04], [0.0; 3]),
                (2, [0.035, 0.1, 0.0701], [0.05, 0.1, 0.06], [0.0; 3]),
                (
                    3,
                    [0.0792, 0.1, 0.0867],
                    [0.025, 0.1, 0.09],
                    [0.0, -22.0, 0.0],
                ),
            ],
            160,
            120,
        )
    }

    #[test]
    fn rearrangement_stands_up_what_leans_on_the_blocker_first() {
        let scene = leaning_on_the_blocker();
        let req = request(35.0, 40.0);
        let plan = make(&scene, &req, true).unwrap();
        assert_eq!(plan.planner, "rearrangement", "{plan:#?}");
        let actions: Vec<(Action, ObjectId)> =
            plan.steps.iter().map(|s| (s.action, s.object)).collect();
        assert_eq!(
            actions,
            vec![
                (Action::Move, 3),
                (Action::Release, 3),
                (Action::Move, 2),
                (Action::Place, 4),
                (Action::Release, 2),
            ]
        );
        assert!(succeeds(&scene, &plan));
        // Without collapse prediction nothing tells the planner to move the book first, and
        // the box cannot be lifted past it: no plan.
        assert!(matches!(
            make(&scene, &req, false),
            Err(ReplenishError::NoPlace { .. })
        ));
    }
}
