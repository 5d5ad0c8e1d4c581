//! The physics twin: the scene's boxes in a rapier world with the shelf (floor, back wall, side
//! walls, top) as fixed colliders, open at the front.
//!
//! Poses cross between Cairn's f64 and rapier's f32 through `OrientedBox` only.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3};
use rapier3d::prelude::*;

use crate::scene::{ObjectId, OrientedBox, Shelf};

/// Simulation parameters. Friction, restitution and density follow papers 000 (III-A-2) and 001
/// (2.2.2).
#[derive(Debug, Clone, PartialEq)]
pub struct SimParams {
    /// Coulomb friction coefficient. The papers give static 0.9 and dynamic 0.8; rapier's solver
    /// has a single coefficient, and we use the static one because whether a pile starts to slide
    /// is what decides a collapse.
    pub friction: f32,
    pub restitution: f32,
    /// kg/m^3. The papers' 1.0 is kept as the default: under gravity alone motion does not depend
    /// on mass, only on mass ratios, which a uniform density keeps.
    pub density: f32,
    /// Seconds per step.
    pub dt: f32,
    /// Natural frequency of the contact constraints, Hz: higher is stiffer.
    pub contact_frequency: f32,
    /// Upper bound on simulated time when settling, seconds.
    pub max_settle_time: f32,
    /// The world is at rest when, over each of `rest_windows` consecutive windows of
    /// `rest_window` seconds, no object's centre moved more than `rest_displacement` metres nor
    /// turned more than `rest_rotation` radians. Net motion over a window, not speed, because a
    /// resting stack in an iterative solver buzzes at a few mm/s without going anywhere.
    pub rest_window: f32,
    pub rest_windows: usize,
    pub rest_displacement: f64,
    pub rest_rotation: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            friction: 0.9,
            restitution: 0.1,
            density: 1.0,
            dt: 1.0 / 200.0,
            contact_frequency: 100.0,
            max_settle_time: 6.0,
            rest_window: 0.25,
            rest_windows: 2,
            rest_displacement: 0.0003,
            rest_rotation: 0.003,
        }
    }
}

impl SimParams {
    fn max_settle_steps(&self) -> usize {
        (self.max_settle_time / self.dt).ceil() as usize
    }

    fn window_steps(&self) -> usize {
        (self.rest_window / self.dt).ceil().max(1.0) as usize
    }
}

/// How far a pulled object is lifted before it slides out, metres: enough to clear the friction
/// of what it rests on without lifting what rests on it noticeably.
pub const PULL_LIFT: f64 = 0.003;
/// How far past the shelf's front edge a pulled object's back face goes before it counts as out.
pub const PULL_CLEARANCE: f64 = 0.02;
/// Solver iterations per step; rapier's default of 4 leaves tall stacks wobbling.
const SOLVER_ITERATIONS: usize = 8;
/// Typical object size, metres.
const LENGTH_UNIT: f32 = 0.1;
/// Thickness of the shelf's fixed walls, metres; thick enough that nothing tunnels through.
pub const SHELF_WALL: f64 = 0.1;
const WALL: f32 = SHELF_WALL as f32;
/// Half the side of the pushing fingertip, metres.
const FINGER: f64 = 0.005;
/// A catch floor under the shelf, so that an object pushed off the front comes to rest.
const GROUND_BELOW_SHELF: f32 = 0.25;

/// How a settle ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settle {
    pub steps: usize,
    /// Whether everything came to rest before the step bound.
    pub at_rest: bool,
}

pub struct PhysicsTwin {
    params: SimParams,
    gravity: Vector<Real>,
    integration: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    ccd: CCDSolver,
    /// Each object's body and the box it was made from (for its size).
    objects: BTreeMap<ObjectId, (RigidBodyHandle, OrientedBox)>,
}

impl PhysicsTwin {
    /// A world with the shelf and the given boxes, inserted in id order so that the same input
    /// always gives the same simulation.
    pub fn new(shelf: &Shelf, boxes: &[(ObjectId, OrientedBox)], params: &SimParams) -> Self {
        let integration = IntegrationParameters {
            dt: params.dt,
            // Rapier scales its tolerances (allowed penetration, prediction distance) by a
            // typical object size; the default of 1 m lets 10 cm boxes sink a millimetre.
            length_unit: LENGTH_UNIT,
            // Stiffer contacts than rapier's default (30 Hz): soft contacts sink under the weight
            // of a stack, and a box that rises by a millimetre when the load above it goes would
            // count as moved.
            contact_natural_frequency: params.contact_frequency,
            // One friction constraint per contact point; the simplified model lets stacks buzz.
            friction_model: FrictionModel::Coulomb,
            num_solver_iterations: SOLVER_ITERATIONS,
            ..IntegrationParameters::default()
        };
        let mut twin = Self {
            params: params.clone(),
            gravity: vector![0.0, 0.0, -9.81],
            integration,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            ccd: CCDSolver::new(),
            objects: BTreeMap::new(),
        };
        twin.add_shelf(shelf);
        let mut sorted: Vec<_> = boxes.to_vec();
        sorted.sort_by_key(|(id, _)| *id);
        for (id, b) in &sorted {
            twin.add_box(*id, b);
        }
        twin
    }

    fn add_shelf(&mut self, shelf: &Shelf) {
        let (w, d, h) = (shelf.width as f32, shelf.depth as f32, shelf.height as f32);
        let t = WALL;
        // (half extents, centre) of each fixed slab; the interior is [0, w] x [0, d] x [0, h].
        let slabs = [
            // floor, reaching under the side walls and the back wall
            (
                vector![w / 2.0 + t, d / 2.0 + t / 2.0, t / 2.0],
                vector![w / 2.0, d / 2.0 + t / 2.0, -t / 2.0],
            ),
            // back wall
            (
                vector![w / 2.0 + t, t / 2.0, h / 2.0],
                vector![w / 2.0, d + t / 2.0, h / 2.0],
            ),
            // left and right walls
            (
                vector![t / 2.0, d / 2.0, h / 2.0],
                vector![-t / 2.0, d / 2.0, h / 2.0],
            ),
            (
                vector![t / 2.0, d / 2.0, h / 2.0],
                vector![w + t / 2.0, d / 2.0, h / 2.0],
            ),
            // the shelf's top
            (
                vector![w / 2.0 + t, d / 2.0 + t / 2.0, t / 2.0],
                vector![w / 2.0, d / 2.0 + t / 2.0, h + t / 2.0],
            ),
            // the room's floor under the shelf
            (
                vector![5.0, 5.0, t / 2.0],
                vector![w / 2.0, d / 2.0, -GROUND_BELOW_SHELF - t / 2.0],
            ),
        ];
        for (half, centre) in slabs {
            let collider = ColliderBuilder::cuboid(half.x, half.y, half.z)
                .translation(centre)
                .friction(self.params.friction)
                .restitution(self.params.restitution)
                .build();
            self.colliders.insert(collider);
        }
    }

    /// Adds a dynamic box, or replaces the one with the same id.
    pub fn add_box(&mut self, id: ObjectId, b: &OrientedBox) {
        self.remove(id);
        // No sleeping: rapier's sleep threshold would freeze a box that is still slowly tipping,
        // and a dozen bodies cost little to keep awake.
        let body = RigidBodyBuilder::dynamic()
            .pose(b.pose_f32(&Isometry3::identity()))
            .can_sleep(false)
            .build();
        let handle = self.bodies.insert(body);
        let collider = ColliderBuilder::new(SharedShape::new(b.cuboid()))
            .friction(self.params.friction)
            .restitution(self.params.restitution)
            .density(self.params.density)
            .build();
        self.colliders
            .insert_with_parent(collider, handle, &mut self.bodies);
        self.objects.insert(id, (handle, *b));
    }

    /// Takes an object out of the world; false when there was none with that id.
    pub fn remove(&mut self, id: ObjectId) -> bool {
        let Some((handle, _)) = self.objects.remove(&id) else {
            return false;
        };
        self.remove_body(handle);
        true
    }

    /// Takes a body and its colliders out of the world.
    fn remove_body(&mut self, handle: RigidBodyHandle) {
        self.bodies.remove(
            handle,
            &mut self.islands,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            true,
        );
    }

    /// Holds an object still, as a gripper would: it stops responding to gravity and contacts.
    pub fn hold(&mut self, id: ObjectId) -> bool {
        self.set_type(id, RigidBodyType::KinematicPositionBased)
    }

    /// Lets go of a held object.
    pub fn release(&mut self, id: ObjectId) -> bool {
        self.set_type(id, RigidBodyType::Dynamic)
    }

    fn set_type(&mut self, id: ObjectId, kind: RigidBodyType) -> bool {
        let Some((h, _)) = self.objects.get(&id) else {
            return false;
        };
        let body = &mut self.bodies[*h];
        body.set_body_type(kind, true);
        body.set_linvel(vector![0.0, 0.0, 0.0], true);
        body.set_angvel(vector![0.0, 0.0, 0.0], true);
        true
    }

    /// Drives a held object along a straight line to `goal` at `speed` (m/s), stepping the world
    /// as it goes, so that what it touches is dragged or pushed. The object stays held.
    pub fn drive(&mut self, id: ObjectId, goal: &OrientedBox, speed: f64) -> bool {
        let Some(start) = self.box_of(id) else {
            return false;
        };
        self.hold(id);
        let distance = (goal.center - start.center).norm();
        let steps = ((distance / (speed * f64::from(self.params.dt))).ceil() as usize).max(1);
        let handle = self.objects[&id].0;
        for k in 1..=steps {
            let t = k as f64 / steps as f64;
            let pose = OrientedBox::new(
                start.center + (goal.center - start.center) * t,
                start.size,
                start.rotation.slerp(&goal.rotation, t),
            );
            self.bodies[handle].set_next_kinematic_position(pose.pose_f32(&Isometry3::identity()));
            self.step();
        }
        true
    }

    /// Carries a held object to `goal` as a gripper does inside the shelf: lifted off what it
    /// rests on, across (turning on the way), and lowered onto the goal, so that it does not
    /// drag its support along by friction. The object stays held.
    pub fn carry(&mut self, id: ObjectId, goal: &OrientedBox, speed: f64) -> bool {
        let Some(start) = self.box_of(id) else {
            return false;
        };
        let mut lifted = start;
        lifted.center.z += PULL_LIFT;
        let mut above_goal = *goal;
        above_goal.center.z = above_goal.center.z.max(lifted.center.z) + PULL_LIFT;
        self.drive(id, &lifted, speed);
        self.drive(id, &above_goal, speed);
        self.drive(id, goal, speed)
    }

    /// Adds a fixed box to the world, such as a wall of a goal bin.
    pub fn add_fixture(&mut self, b: &OrientedBox) {
        let collider = ColliderBuilder::new(SharedShape::new(b.cuboid()))
            .position(b.pose_f32(&Isometry3::identity()))
            .friction(self.params.friction)
            .restitution(self.params.restitution)
            .build();
        self.colliders.insert(collider);
    }

    /// Pushes an object horizontally with a fingertip until its centre has travelled to `goal`'s
    /// x and y, as a non-prehensile push does: the finger meets the face opposite the direction
    /// of travel a third of the way up, so that the object slides rather than tips, and whatever
    /// is in the way is shoved too. The push watches the object and stops when it has arrived,
    /// as a robot pushing under visual feedback does, or after twice the distance. False when
    /// there is no such object or nothing to push.
    pub fn push(&mut self, id: ObjectId, goal: &Point3<f64>, speed: f64) -> bool {
        let Some(b) = self.box_of(id) else {
            return false;
        };
        let mut travel = goal - b.center;
        travel.z = 0.0;
        let (lo, hi) = b.aabb();
        self.finger_sweep(
            &b,
            travel * 2.0,
            lo.z + (hi.z - lo.z) / 3.0,
            speed,
            Some((id, travel)),
        )
    }

    /// Tips an object over by pushing near its top edge along `direction` (horizontal) until it
    /// has turned past its edge, then lets it fall and settle where it lands.
    pub fn topple(&mut self, id: ObjectId, direction: &nalgebra::Vector3<f64>, speed: f64) -> bool {
        let Some(b) = self.box_of(id) else {
            return false;
        };
        let mut d = nalgebra::Vector3::new(direction.x, direction.y, 0.0);
        if d.norm() < 1e-9 {
            return false;
        }
        d.normalize_mut();
        let (lo, hi) = b.aabb();
        let height = hi.z - lo.z;
        // Far enough to carry the top edge past the far bottom edge.
        let reach = height + (hi - lo).xy().norm();
        self.finger_sweep(&b, d * reach, hi.z - 0.1 * height, speed, None)
    }

    /// A fingertip starts just behind the box's face opposite `travel`, at height `z`, and moves
    /// by `travel` plus its start-up gap, or until object `until.0` has moved by `until.1`; then
    /// it is taken away.
    fn finger_sweep(
        &mut self,
        b: &OrientedBox,
        travel: nalgebra::Vector3<f64>,
        z: f64,
        speed: f64,
        until: Option<(ObjectId, nalgebra::Vector3<f64>)>,
    ) -> bool {
        let distance = travel.norm();
        if distance < 1e-6 {
            return false;
        }
        let d = travel / distance;
        // How far the box reaches from its centre along d.
        let reach: f64 = (0..3)
            .map(|k| {
                let axis = b.rotation * nalgebra::Vector3::ith(k, 1.0);
                axis.dot(&d).abs() * b.size[k] / 2.0
            })
            .sum();
        let gap = 0.003;
        let start = Point3::new(b.center.x, b.center.y, z) - d * (reach + FINGER + gap);
        let body = RigidBodyBuilder::kinematic_position_based()
            .translation(vector![start.x as f32, start.y as f32, start.z as f32])
            .build();
        let handle = self.bodies.insert(body);
        let collider = ColliderBuilder::cuboid(FINGER as f32, FINGER as f32, FINGER as f32)
            .friction(self.params.friction)
            .build();
        self.colliders
            .insert_with_parent(collider, handle, &mut self.bodies);
        let total = distance + gap;
        let steps = ((total / (speed * f64::from(self.params.dt))).ceil() as usize).max(1);
        for k in 1..=steps {
            let p = start + d * (total * k as f64 / steps as f64);
            self.bodies[handle]
                .set_next_kinematic_translation(vector![p.x as f32, p.y as f32, p.z as f32]);
            self.step();
            if let Some((id, wanted)) = until {
                let arrived = self.box_of(id).is_none_or(|now| {
                    (now.center - b.center).dot(&wanted) >= wanted.norm_squared()
                });
                if arrived {
                    break;
                }
            }
        }
        self.remove_body(handle);
        true
    }

    /// Pulls an object out of the shelf's open front, as the papers' robot does: a small lift,
    /// then straight towards the camera until its back face has cleared the front edge, then it is
    /// taken out of the world.
    pub fn pull_out(&mut self, id: ObjectId, speed: f64) -> bool {
        let Some(start) = self.box_of(id) else {
            return false;
        };
        let (lifted, out) = pull_path(&start);
        self.drive(id, &lifted, speed);
        self.drive(id, &out, speed);
        self.remove(id)
    }

    pub fn step(&mut self) {
        self.pipeline.step(
            &self.gravity,
            &self.integration,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// Steps for a simulated duration.
    pub fn run_for(&mut self, seconds: f32) {
        let n = (seconds / self.params.dt).round() as usize;
        for _ in 0..n {
            self.step();
        }
    }

    /// Steps until the world is at rest (see [`SimParams::rest_window`]), or the step bound is hit.
    pub fn settle(&mut self) -> Settle {
        let max = self.params.max_settle_steps();
        let window = self.params.window_steps();
        let mut start = self.boxes();
        let mut quiet_windows = 0;
        let mut n = 0;
        while n + window <= max {
            for _ in 0..window {
                self.step();
            }
            n += window;
            let now = self.boxes();
            let quiet = motions(&start, &now).iter().all(|m| {
                m.displacement <= self.params.rest_displacement
                    && m.rotation <= self.params.rest_rotation
            });
            quiet_windows = if quiet { quiet_windows + 1 } else { 0 };
            if quiet_windows >= self.params.rest_windows {
                return Settle {
                    steps: n,
                    at_rest: true,
                };
            }
            start = now;
        }
        Settle {
            steps: n,
            at_rest: false,
        }
    }

    /// Current pose of one object.
    pub fn box_of(&self, id: ObjectId) -> Option<OrientedBox> {
        self.objects
            .get(&id)
            .map(|(h, b)| b.with_pose_f32(self.bodies[*h].position()))
    }

    /// Current poses of all objects, in id order.
    pub fn boxes(&self) -> Vec<(ObjectId, OrientedBox)> {
        self.objects
            .keys()
            .filter_map(|id| self.box_of(*id).map(|b| (*id, b)))
            .collect()
    }
}

/// The two waypoints of pulling a box out of the front: lifted in place, then clear of the
/// shelf's front edge.
pub fn pull_path(start: &OrientedBox) -> (OrientedBox, OrientedBox) {
    let mut lifted = *start;
    lifted.center.z += PULL_LIFT;
    let (_, hi) = start.aabb();
    let mut out = lifted;
    out.center.y -= hi.y.max(0.0) + PULL_CLEARANCE;
    (lifted, out)
}

/// How far one object moved between two states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub id: ObjectId,
    /// Displacement of the box centre, metres.
    pub displacement: f64,
    /// Rotation angle between the two orientations, radians.
    pub rotation: f64,
}

/// Motions of the objects present in both `before` and `after`.
pub fn motions(
    before: &[(ObjectId, OrientedBox)],
    after: &[(ObjectId, OrientedBox)],
) -> Vec<Motion> {
    let after: BTreeMap<_, _> = after.iter().copied().collect();
    before
        .iter()
        .filter_map(|(id, b0)| {
            after.get(id).map(|b1| Motion {
                id: *id,
                displacement: (b1.center - b0.center).norm(),
                rotation: b0.rotation.angle_to(&b1.rotation),
            })
        })
        .collect()
}

/// What happened when one object was pulled out.
#[derive(Debug, Clone, PartialEq)]
pub struct Removal {
    pub target: ObjectId,
    /// Every other object's motion once the rest settled, in id order.
    pub motions: Vec<Motion>,
    pub settle: Settle,
    /// Poses after settling, without the target.
    pub after: Vec<(ObjectId, OrientedBox)>,
}

impl Removal {
    /// The objects whose centre moved more than `threshold` metres, in id order.
    pub fn moved(&self, threshold: f64) -> Vec<ObjectId> {
        self.motions
            .iter()
            .filter(|m| m.displacement > threshold)
            .map(|m| m.id)
            .collect()
    }
}

/// Removes `target` from a (settled) arrangement and lets the rest settle.
pub fn simulate_removal(
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
    target: ObjectId,
    params: &SimParams,
) -> Removal {
    let mut twin = PhysicsTwin::new(shelf, boxes, params);
    twin.remove(target);
    let settle = twin.settle();
    let after = twin.boxes();
    let before: Vec<_> = boxes
        .iter()
        .copied()
        .filter(|(id, _)| *id != target)
        .collect();
    Removal {
        target,
        motions: motions(&before, &after),
        settle,
        after,
    }
}

/// The removal of each of `targets` from one arrangement, in the order given, run in parallel.
///
/// Motion is measured against a baseline run in which nothing is removed, so that an input that
/// is not quite at rest does not count its own settling as the removal's doing. The result does
/// not depend on the number of threads.
pub fn removals(
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
    targets: &[ObjectId],
    params: &SimParams,
) -> Vec<Removal> {
    use rayon::prelude::*;
    let mut baseline = PhysicsTwin::new(shelf, boxes, params);
    baseline.settle();
    let baseline = baseline.boxes();
    targets
        .par_iter()
        .map(|target| {
            let mut removal = simulate_removal(shelf, boxes, *target, params);
            removal.motions = motions(&baseline, &removal.after);
            removal
        })
        .collect()
}

/// The ids of an arrangement, for [`removals`] of every object.
pub fn ids(boxes: &[(ObjectId, OrientedBox)]) -> Vec<ObjectId> {
    boxes.iter().map(|(id, _)| *id).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, UnitQuaternion, Vector3};

    fn column(n: usize) -> Vec<(ObjectId, OrientedBox)> {
        (0..n)
            .map(|i| {
                let z = 0.03 + 0.06 * i as f64;
                (
                    i as ObjectId + 1,
                    OrientedBox::axis_aligned(
                        Point3::new(0.165, 0.1, z),
                        Vector3::new(0.1, 0.08, 0.06),
                    ),
                )
            })
            .collect()
    }

    #[test]
    fn a_settled_column_stays_put() {
        let shelf = Shelf::default();
        let params = SimParams::default();
        let mut twin = PhysicsTwin::new(&shelf, &column(3), &params);
        assert!(twin.settle().at_rest);
        let settled = twin.boxes();
        let mut again = PhysicsTwin::new(&shelf, &settled, &params);
        again.run_for(2.0);
        for m in motions(&settled, &again.boxes()) {
            assert!(m.displacement < 0.001, "{m:?}");
        }
    }

    #[test]
    fn pulling_the_bottom_drops_the_rest() {
        let shelf = Shelf::default();
        let params = SimParams::default();
        let mut twin = PhysicsTwin::new(&shelf, &column(3), &params);
        twin.settle();
        let settled = twin.boxes();
        let r = simulate_removal(&shelf, &settled, 1, &params);
        assert!(r.settle.at_rest);
        assert_eq!(r.motions.len(), 2);
        for m in &r.motions {
            assert!((m.displacement - 0.06).abs() < 0.005, "{m:?}");
        }
        let top = simulate_removal(&shelf, &settled, 3, &params);
        assert!(
            top.motions.iter().all(|m| m.displacement < 0.001),
            "{top:?}"
        );
    }

    #[test]
    fn same_input_same_result() {
        let shelf = Shelf::default();
        let params = SimParams::default();
        let tilted: Vec<_> = column(4)
            .into_iter()
            .map(|(id, mut b)| {
                b.rotation = UnitQuaternion::from_euler_angles(0.0, 0.2 * f64::from(id), 0.1);
                b.center.z += 0.02 * f64::from(id);
                (id, b)
            })
            .collect();
        let run = || {
            let mut t = PhysicsTwin::new(&shelf, &tilted, &params);
            t.settle();
            t.boxes()
        };
        assert_eq!(run(), run());
    }
}
