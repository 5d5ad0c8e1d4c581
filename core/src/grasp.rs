//! Grasps after paper 003 section 3: a parallel gripper taking an object by two opposite faces of
//! its oriented box, from the front (the side grasp of the paper, which is how an object is pulled
//! out of a shelf) or from the top; candidates checked for collisions with the other objects and
//! the shelf (parry), and rated by the grasp quality in wrench space (eqs. 4-9).
//!
//! Quality is the Ferrari-Canny measure of eq. 9: the distance from the origin of wrench space to
//! the boundary of the convex hull of the primitive contact wrenches, positive only when the hull
//! contains the origin (force closure). Each finger pad touches the face at the four
//! corners of a square, each with a friction cone of `cone_edges` edges; torques are divided by
//! the object's half-diagonal so that forces and torques weigh alike. With unit normal forces,
//! Q ranges up to about 0.3 for good grasps; paper 003 counts Q > 0.01 as stable.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d::query;
use serde::{Deserialize, Serialize};

use crate::scene::{ObjectId, OrientedBox, Scene, Shelf};

/// How the gripper takes the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GraspKind {
    /// Fingers on the side faces, approaching from the front.
    Front,
    /// From above.
    Top,
    /// Fingers on the front and back faces, approaching from the side.
    Side,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Gripper {
    /// Finger thickness g, metres (paper 001's finger margin).
    pub finger_thickness: f64,
    /// Widest opening between the pads, metres.
    pub max_opening: f64,
    /// Side of the square finger pad, metres.
    pub pad: f64,
    /// How far the fingers reach along the approach, metres.
    pub finger_length: f64,
    /// Gap left on each side of the object as the fingers close in, metres.
    pub clearance: f64,
    /// Pad-object friction coefficient.
    pub friction: f64,
    pub cone_edges: usize,
}

impl Default for Gripper {
    fn default() -> Self {
        Self {
            finger_thickness: 0.01,
            max_opening: 0.14,
            pad: 0.02,
            finger_length: 0.05,
            clearance: 0.002,
            friction: 0.5,
            cone_edges: 8,
        }
    }
}

/// Quality above which a grasp counts as stable (paper 003).
pub const STABLE_QUALITY: f64 = 0.01;

/// One way to take an object.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    pub object: ObjectId,
    pub kind: GraspKind,
    /// Direction the hand moves in to reach the object (world, unit).
    pub approach: Vector3<f64>,
    /// Direction the fingers close along (world, unit).
    pub closing: Vector3<f64>,
    /// Centre between the pads, world.
    pub centre: Point3<f64>,
    /// Width of the object between the pads, metres.
    pub width: f64,
    /// Room to open the gripper that far.
    pub fits: bool,
    /// No finger touches another object or the shelf.
    pub collision_free: bool,
    /// Ferrari-Canny quality (eq. 9), negative without force closure; None where it was not
    /// worth computing because the grasp does not fit or collides.
    pub quality: Option<f64>,
}

impl Grasp {
    /// Fits, is collision-free and is stable.
    pub fn feasible(&self) -> bool {
        self.fits && self.collision_free && self.quality.is_some_and(|q| q > STABLE_QUALITY)
    }
}

/// The box axis (with sign) most nearly along a world direction.
fn axis_along(b: &OrientedBox, dir: &Vector3<f64>) -> (usize, Vector3<f64>) {
    (0..3)
        .map(|k| {
            let a = b.rotation * Vector3::ith(k, 1.0);
            if a.dot(dir) < 0.0 { (k, -a) } else { (k, a) }
        })
        .max_by(|x, y| x.1.dot(dir).total_cmp(&y.1.dot(dir)))
        .expect("three axes")
}

/// Candidate grasps of one object: from the front, closing across the box's axis nearest the
/// world x; from the top, closing across each horizontal box axis.
pub fn candidates(scene: &Scene, id: ObjectId, gripper: &Gripper) -> Vec<Grasp> {
    let Some(b) = scene.object(id).and_then(|o| o.box3d) else {
        return Vec::new();
    };
    let others: Vec<OrientedBox> = scene
        .objects
        .iter()
        .filter(|o| o.id != id)
        .filter_map(|o| o.box3d)
        .collect();
    let (ax, across_x) = axis_along(&b, &Vector3::x());
    let (ay, across_y) = axis_along(&b, &Vector3::y());
    let front = Vector3::y();
    let down = -Vector3::z();
    let plans = [
        (GraspKind::Front, front, ax, across_x),
        (GraspKind::Top, down, ax, across_x),
        (GraspKind::Top, down, ay, across_y),
    ];
    plans
        .into_iter()
        .map(|(kind, approach, axis, closing)| {
            let width = b.size[axis];
            let fits = width + 2.0 * gripper.clearance <= gripper.max_opening;
            let centre = grasp_centre(&b, &approach, gripper);
            let fingers = finger_boxes(&centre, &approach, &closing, width, gripper);
            let collision_free = fingers
                .iter()
                .all(|f| !others.iter().any(|o| intersects(f, o)) && !hits_shelf(f, &scene.shelf));
            let quality = (fits && collision_free)
                .then(|| quality(&b, &centre, &approach, &closing, width, gripper));
            Grasp {
                object: id,
                kind,
                approach,
                closing,
                centre,
                width,
                fits,
                collision_free,
                quality,
            }
        })
        .collect()
}

/// The best feasible grasp, preferring the front grasp a pull needs when the box is tall enough
/// to leave the fingers room (paper 003: side grasps for objects of adequate height), else the
/// highest quality.
pub fn best(scene: &Scene, id: ObjectId, gripper: &Gripper) -> Option<Grasp> {
    let all = candidates(scene, id, gripper);
    let feasible: Vec<&Grasp> = all.iter().filter(|g| g.feasible()).collect();
    feasible
        .iter()
        .find(|g| g.kind == GraspKind::Front)
        .or_else(|| {
            feasible.iter().max_by(|a, b| {
                a.quality
                    .unwrap_or(-1.0)
                    .total_cmp(&b.quality.unwrap_or(-1.0))
            })
        })
        .map(|g| (*g).clone())
}

/// Where the pads close: centred on the box, reaching `finger_length` into it along the approach
/// (or the whole box, if it is shorter).
fn grasp_centre(b: &OrientedBox, approach: &Vector3<f64>, g: &Gripper) -> Point3<f64> {
    let (k, along) = axis_along(b, approach);
    let depth = b.size[k];
    let reach = (g.finger_length.min(depth)) / 2.0;
    // The face the hand comes from lies at -along * depth/2 from the centre.
    b.center - along * (depth / 2.0) + along * reach
}

fn frame(approach: &Vector3<f64>, closing: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = approach.normalize();
    let x = (closing - z * closing.dot(&z)).normalize();
    let y = z.cross(&x);
    UnitQuaternion::from_basis_unchecked(&[x, y, z])
}

/// The two fingers as boxes beside the object's faces, in the world.
fn finger_boxes(
    centre: &Point3<f64>,
    approach: &Vector3<f64>,
    closing: &Vector3<f64>,
    width: f64,
    g: &Gripper,
) -> [OrientedBox; 2] {
    let rotation = frame(approach, closing);
    let x = rotation * Vector3::x();
    let offset = width / 2.0 + g.clearance + g.finger_thickness / 2.0;
    let size = Vector3::new(g.finger_thickness, g.pad, g.finger_length);
    [1.0, -1.0].map(|s| OrientedBox::new(centre + x * (s * offset), size, rotation))
}

fn intersects(a: &OrientedBox, b: &OrientedBox) -> bool {
    let world = Isometry3::identity();
    query::intersection_test(
        &a.pose_f32(&world),
        &a.cuboid(),
        &b.pose_f32(&world),
        &b.cuboid(),
    )
    .unwrap_or(true)
}

/// Whether a finger pokes through the floor, a wall or the top of the shelf.
fn hits_shelf(f: &OrientedBox, shelf: &Shelf) -> bool {
    let (lo, hi) = f.aabb();
    lo.x < 0.0 || hi.x > shelf.width || hi.y > shelf.depth || lo.z < 0.0 || hi.z > shelf.height
}

/// Eq. 9 for the two pads closing on the box.
fn quality(
    b: &OrientedBox,
    centre: &Point3<f64>,
    approach: &Vector3<f64>,
    closing: &Vector3<f64>,
    width: f64,
    g: &Gripper,
) -> f64 {
    let rotation = frame(approach, closing);
    let (x, y, z) = (
        rotation * Vector3::x(),
        rotation * Vector3::y(),
        rotation * Vector3::z(),
    );
    let rho = b.half_extents().norm();
    let half_pad = g.pad / 2.0;
    let mut wrenches: Vec<[f64; 6]> = Vec::new();
    for side in [1.0, -1.0] {
        // The pad on this side pushes towards the box, along -side * x.
        let normal = -x * side;
        for (u, v) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = centre + x * (side * width / 2.0) + y * (u * half_pad) + z * (v * half_pad);
            let r = p - b.center;
            for e in 0..g.cone_edges {
                let t = std::f64::consts::TAU * e as f64 / g.cone_edges as f64;
                let f = normal + (y * t.cos() + z * t.sin()) * g.friction;
                let tau = r.cross(&f) / rho;
                wrenches.push([f.x, f.y, f.z, tau.x, tau.y, tau.z]);
            }
        }
    }
    ferrari_canny(&wrenches)
}

/// Distance from the origin to the boundary of the convex hull of the wrenches (eq. 9), negative
/// when the origin lies outside.
///
/// For a hull containing the origin this distance is the least value over unit directions u of
/// the support function h(u) = max_i u . w_i, attained at a facet normal. Cairn finds that
/// minimum by sampling 1024 fixed directions on the 5-sphere and refining the best 8 by pattern
/// search, rather than building the six-dimensional hull (a hull library would bring a C build
/// and libclang to every machine). The result can only overestimate the true value; on the
/// six-dimensional cross-polytope it is exact to 1e-6.
pub fn ferrari_canny(wrenches: &[[f64; 6]]) -> f64 {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    if wrenches.is_empty() {
        return -1.0;
    }
    let support = |u: &[f64; 6]| {
        wrenches
            .iter()
            .map(|w| w.iter().zip(u).map(|(a, b)| a * b).sum::<f64>())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let normalise = |mut u: [f64; 6]| {
        let n = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.0 {
            u.iter_mut().for_each(|x| *x /= n);
        }
        u
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    let mut samples: Vec<(f64, [f64; 6])> = (0..DIRECTIONS)
        .map(|_| {
            let u = normalise(std::array::from_fn(|_| StandardNormal.sample(&mut rng)));
            (support(&u), u)
        })
        .collect();
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = f64::INFINITY;
    for &(mut value, mut u) in samples.iter().take(REFINED) {
        let mut step = 0.25;
        // Bounded: a move must gain a little, and there are at most so many of them.
        for _ in 0..MAX_MOVES {
            if step < 1e-7 {
                break;
            }
            let mut improved = false;
            for k in 0..12 {
                let mut v = u;
                v[k / 2] += if k % 2 == 0 { step } else { -step };
                let v = normalise(v);
                let h = support(&v);
                if h < value - 1e-12 {
                    (value, u, improved) = (h, v, true);
                }
            }
            if !improved {
                step /= 2.0;
            }
        }
        best = best.min(value);
    }
    best
}

/// Directions sampled, and how many of the best are refined, by [`ferrari_canny`].
const DIRECTIONS: usize = 1024;
const REFINED: usize = 8;
const MAX_MOVES: usize = 4000;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_opposed_pair_of_pads_has_force_closure() {
        let scene = crate::testing::built(&[(1, [0.165, 0.14, 0.05], [0.06, 0.08, 0.1])], 160, 120);
        let all = candidates(&scene, 1, &Gripper::default());
        assert_eq!(all.len(), 3);
        let front = &all[0];
        assert_eq!(front.kind, GraspKind::Front);
        assert!((front.width - 0.06).abs() < 1e-6);
        assert!(front.fits && front.collision_free, "{front:?}");
        let q = front.quality.unwrap();
        assert!(q > STABLE_QUALITY && q < 1.0, "{q}");
        assert_eq!(
            best(&scene, 1, &Gripper::default()).unwrap().kind,
            GraspKind::Front
        );
    }

    #[test]
    fn fingers_need_room_beside_the_object() {
        // Two books pressed together: no finger fits between them from the front, and the top
        // grasp across the row fails too; the top grasp across the book's depth still works.
        let scene = crate::testing::built(
            &[
                (1, [0.1, 0.1, 0.075], [0.04, 0.1, 0.15]),
                (2, [0.1405, 0.1, 0.075], [0.04, 0.1, 0.15]),
            ],
            160,
            120,
        );
        let all = candidates(&scene, 1, &Gripper::default());
        assert!(!all[0].collision_free, "front: {:?}", all[0]);
        assert!(!all[1].collision_free, "top across x: {:?}", all[1]);
        assert!(
            all[2].collision_free && all[2].feasible(),
            "top across y: {:?}",
            all[2]
        );
        assert_eq!(
            best(&scene, 1, &Gripper::default()).unwrap().kind,
            GraspKind::Top
        );
    }

    #[test]
    fn too_wide_to_open_around() {
        let scene = crate::testing::built(&[(1, [0.165, 0.14, 0.02], [0.2, 0.16, 0.04])], 160, 120);
        let all = candidates(&scene, 1, &Gripper::default());
        assert!(!all[0].fits && !all[2].fits);
        assert!(best(&scene, 1, &Gripper::default()).is_none());
    }

    #[test]
    fn one_sided_pushes_have_no_force_closure() {
        // All wrenches on one side of a hyperplane through the origin: negative quality.
        let mut w = Vec::new();
        for k in 0..7 {
            let mut v = [0.1; 6];
            v[0] = 1.0 + k as f64;
            v[k % 6] += 0.5;
            w.push(v);
        }
        assert!(ferrari_canny(&w) < 0.0);
        // A cross-polytope around the origin: distance 1/sqrt(6) to its facets.
        let mut cross = Vec::new();
        for k in 0..6 {
            for s in [1.0, -1.0] {
                let mut v = [0.0; 6];
                v[k] = s;
                cross.push(v);
            }
        }
        assert!((ferrari_canny(&cross) - 1.0 / 6f64.sqrt()).abs() < 1e-6);
    }
}
