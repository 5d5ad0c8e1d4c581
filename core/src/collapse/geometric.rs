//! The geometric predictor: no learning and no simulation, only the objects' 3D boxes and where
//! they touch. The baseline the others are measured against.
//!
//! Each object's contacts are found once: with the floor, the shelf's walls and every other box,
//! as the sampled edge points of either box that lie within `contact_tolerance` of the other. A
//! contact whose normal is steep enough carries weight (the other box is below); the rest are
//! lateral and can only keep a box from tipping. An object stands when something carries its
//! weight and its centre of mass, seen from above, lies within the convex hull of its contact
//! points. Pulling a target out removes its contacts; whatever touched it and no longer stands
//! falls, and so, in turn, does whatever stood on that.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point2, Point3, Vector3};
use parry3d::query::{self, PointQuery};
use parry3d::shape::Cuboid;
use rayon::prelude::*;

use super::{
    CollapsePredictor, Heatmap, ObjectPixels, PredictError, Prediction, require_boxes,
    require_target,
};
use crate::scene::{ObjectId, OrientedBox, Scene, Shelf, convex_hull, in_convex};

#[derive(Debug, Clone, PartialEq)]
pub struct GeometricPredictor {
    /// Largest gap that still counts as contact, metres.
    pub contact_tolerance: f64,
    /// Points sampled along each of a box's twelve edges, corners included.
    pub edge_samples: usize,
    /// A contact carries weight when the vertical component of its normal exceeds this
    /// (0.5: surfaces steeper than 60 degrees from horizontal do not hold a box up).
    pub weight_normal: f64,
    /// Probability painted on objects that fall.
    pub fall_probability: f32,
}

impl Default for GeometricPredictor {
    fn default() -> Self {
        Self {
            contact_tolerance: 0.002,
            edge_samples: 8,
            weight_normal: 0.5,
            fall_probability: 1.0,
        }
    }
}

/// What a contact is with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Other {
    /// The box at this index.
    Object(usize),
    /// The floor, walls or top of the shelf: never removed.
    Shelf,
}

#[derive(Debug, Clone)]
struct Contact {
    other: Other,
    /// Contact points seen from above (x, y).
    points: Vec<Point2<f64>>,
    carries_weight: bool,
}

/// Every object's contacts, computed once per scene.
#[derive(Debug, Clone)]
pub struct ContactModel {
    ids: Vec<ObjectId>,
    centres: Vec<Point2<f64>>,
    contacts: Vec<Vec<Contact>>,
}

impl ContactModel {
    pub fn new(shelf: &Shelf, boxes: &[(ObjectId, OrientedBox)], p: &GeometricPredictor) -> Self {
        let samples: Vec<Vec<Point3<f64>>> = boxes
            .iter()
            .map(|(_, b)| edge_points(b, p.edge_samples))
            .collect();
        let world = Isometry3::identity();
        let shapes: Vec<_> = boxes
            .iter()
            .map(|(_, b)| (b.pose_f32(&world), b.cuboid()))
            .collect();
        let tol = p.contact_tolerance;
        let mut contacts: Vec<Vec<Contact>> = vec![Vec::new(); boxes.len()];
        for (i, own) in samples.iter().enumerate() {
            if let Some(c) = shelf_contact(shelf, own, tol) {
                contacts[i].push(c);
            }
        }
        for i in 0..boxes.len() {
            for j in (i + 1)..boxes.len() {
                let (pi, si) = &shapes[i];
                let (pj, sj) = &shapes[j];
                if !query::distance(pi, si, pj, sj).is_ok_and(|d| f64::from(d) <= tol) {
                    continue;
                }
                let near = |pts: &[Point3<f64>], pose, shape: &Cuboid| {
                    pts.iter()
                        .filter(|q| {
                            let q32: Point3<f32> = q.cast();
                            f64::from(shape.distance_to_point(pose, &q32, true)) <= tol
                        })
                        .map(|q| Point2::new(q.x, q.y))
                        .collect::<Vec<_>>()
                };
                let mut points = near(&samples[i], pj, sj);
                points.extend(near(&samples[j], pi, si));
                if points.is_empty() {
                    continue;
                }
                // The contact normal, from box i towards box j.
                let nz = contact_normal(&boxes[i].1, &boxes[j].1).z;
                let (j_holds_i, i_holds_j) = (nz < -p.weight_normal, nz > p.weight_normal);
                contacts[i].push(Contact {
                    other: Other::Object(j),
                    points: points.clone(),
                    carries_weight: j_holds_i,
                });
                contacts[j].push(Contact {
                    other: Other::Object(i),
                    points,
                    carries_weight: i_holds_j,
                });
            }
        }
        Self {
            ids: boxes.iter().map(|(id, _)| *id).collect(),
            centres: boxes
                .iter()
                .map(|(_, b)| Point2::new(b.center.x, b.center.y))
                .collect(),
            contacts,
        }
    }

    /// Whether object `i` stands with the objects marked in `gone` taken away.
    fn stands(&self, i: usize, gone: &[bool]) -> bool {
        let present = |c: &&Contact| match c.other {
            Other::Object(j) => !gone[j],
            Other::Shelf => true,
        };
        let available: Vec<&Contact> = self.contacts[i].iter().filter(present).collect();
        if !available.iter().any(|c| c.carries_weight) {
            return false;
        }
        let points: Vec<Point2<f64>> = available
            .iter()
            .flat_map(|c| c.points.iter().copied())
            .collect();
        in_convex(&convex_hull(points), &self.centres[i], HULL_SLACK)
    }

    /// The objects that fall when `target` is pulled out, by index.
    fn falls(&self, target: usize) -> Vec<usize> {
        let mut gone = vec![false; self.ids.len()];
        gone[target] = true;
        let mut fallen = Vec::new();
        loop {
            let newly: Vec<usize> = (0..self.ids.len())
                .filter(|&i| !gone[i])
                .filter(|&i| {
                    self.contacts[i]
                        .iter()
                        .any(|c| matches!(c.other, Other::Object(j) if gone[j]))
                })
                .filter(|&i| !self.stands(i, &gone))
                .collect();
            if newly.is_empty() {
                return fallen;
            }
            for i in newly {
                gone[i] = true;
                fallen.push(i);
            }
        }
    }

    /// The ids that fall when the object `target` is pulled out, sorted.
    pub fn fallen_ids(&self, target: ObjectId) -> Vec<ObjectId> {
        let Some(t) = self.ids.iter().position(|id| *id == target) else {
            return Vec::new();
        };
        let mut ids: Vec<ObjectId> = self.falls(t).into_iter().map(|i| self.ids[i]).collect();
        ids.sort_unstable();
        ids
    }
}

impl GeometricPredictor {
    fn heatmap(&self, pixels: &ObjectPixels, model: &ContactModel, target: ObjectId) -> Heatmap {
        let p: BTreeMap<ObjectId, f32> = model
            .fallen_ids(target)
            .into_iter()
            .map(|id| (id, self.fall_probability))
            .collect();
        pixels.paint(&p)
    }

    pub fn contact_model(&self, scene: &Scene) -> Result<ContactModel, PredictError> {
        let boxes = require_boxes(scene, self.name())?;
        Ok(ContactModel::new(&scene.shelf, &boxes, self))
    }
}

impl CollapsePredictor for GeometricPredictor {
    fn name(&self) -> &'static str {
        "geometric"
    }

    fn predict(&self, scene: &Scene, target: ObjectId) -> Result<Heatmap, PredictError> {
        require_target(scene, target)?;
        let model = self.contact_model(scene)?;
        Ok(self.heatmap(&ObjectPixels::new(&scene.masks), &model, target))
    }

    fn predict_all(&self, scene: &Scene) -> Result<Vec<Prediction>, PredictError> {
        let model = self.contact_model(scene)?;
        let pixels = ObjectPixels::new(&scene.masks);
        Ok(scene
            .objects
            .par_iter()
            .map(|o| Prediction {
                target: o.id,
                heatmap: self.heatmap(&pixels, &model, o.id),
            })
            .collect())
    }
}

/// Points along the twelve edges of a box, `n` per edge (at least the two corners).
fn edge_points(b: &OrientedBox, n: usize) -> Vec<Point3<f64>> {
    let corners = b.corners();
    let n = n.max(2);
    let mut out = Vec::with_capacity(12 * n);
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            if a & bit == 0 {
                let (p, q) = (corners[a], corners[a | bit]);
                for k in 0..n {
                    let t = k as f64 / (n - 1) as f64;
                    out.push(p + (q - p) * t);
                }
            }
        }
    }
    out
}

/// The contact normal between two touching boxes, pointing from `a` towards `b`: the separating
/// axis along which they overlap least (the 15 axes of the separating axis test). Face axes win
/// ties, so that boxes resting face on face get the face's normal.
fn contact_normal(a: &OrientedBox, b: &OrientedBox) -> Vector3<f64> {
    let ra = a.rotation.to_rotation_matrix();
    let rb = b.rotation.to_rotation_matrix();
    let (ha, hb) = (a.half_extents(), b.half_extents());
    let centre = b.center - a.center;
    let axes_a: [Vector3<f64>; 3] = [0, 1, 2].map(|k| ra.matrix().column(k).into_owned());
    let axes_b: [Vector3<f64>; 3] = [0, 1, 2].map(|k| rb.matrix().column(k).into_owned());
    let overlap = |n: &Vector3<f64>| {
        let reach = |axes: &[Vector3<f64>; 3], h: &Vector3<f64>| {
            (0..3).map(|k| h[k] * axes[k].dot(n).abs()).sum::<f64>()
        };
        reach(&axes_a, &ha) + reach(&axes_b, &hb) - centre.dot(n).abs()
    };
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let faces = axes_a.iter().chain(&axes_b).copied();
    let edges = axes_a
        .iter()
        .flat_map(|ea| axes_b.iter().map(move |eb| ea.cross(eb)))
        .filter_map(|n| n.try_normalize(1e-9));
    for (k, n) in faces.chain(edges).enumerate() {
        // Edge axes must beat face axes by a margin to count.
        let o = overlap(&n) + if k < 6 { 0.0 } else { 1e-6 };
        if best.is_none_or(|(bo, _)| o < bo) {
            best = Some((o, n));
        }
    }
    let n = best.map(|(_, n)| n).unwrap_or_else(Vector3::z);
    if centre.dot(&n) < 0.0 { -n } else { n }
}

/// Contact of a box's edge points with the shelf: the floor carries weight; the side walls, the
/// back wall and the top only steady it.
fn shelf_contact(shelf: &Shelf, points: &[Point3<f64>], tol: f64) -> Option<Contact> {
    let on_floor: Vec<Point2<f64>> = points
        .iter()
        .filter(|q| q.z <= tol)
        .map(|q| Point2::new(q.x, q.y))
        .collect();
    let on_wall: Vec<Point2<f64>> = points
        .iter()
        .filter(|q| {
            q.x <= tol
                || q.x >= shelf.width - tol
                || q.y >= shelf.depth - tol
                || q.z >= shelf.height - tol
        })
        .map(|q| Point2::new(q.x, q.y))
        .collect();
    let carries_weight = !on_floor.is_empty();
    let mut all = on_floor;
    all.extend(on_wall);
    (!all.is_empty()).then_some(Contact {
        other: Other::Shelf,
        points: all,
        carries_weight,
    })
}

/// How far outside a contact's hull (metres) a centre of mass still counts as over it.
const HULL_SLACK: f64 = 1e-4;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::rotation_from_euler_xyz_degrees;

    fn boxed(id: ObjectId, c: [f64; 3], s: [f64; 3], r: [f64; 3]) -> (ObjectId, OrientedBox) {
        (
            id,
            OrientedBox::new(
                Point3::new(c[0], c[1], c[2]),
                Vector3::new(s[0], s[1], s[2]),
                rotation_from_euler_xyz_degrees(r),
            ),
        )
    }

    fn falls(boxes: &[(ObjectId, OrientedBox)], target: ObjectId) -> Vec<ObjectId> {
        ContactModel::new(&Shelf::default(), boxes, &GeometricPredictor::default())
            .fallen_ids(target)
    }

    #[test]
    fn hull_and_inside() {
        let pts = vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
            Point2::new(0.5, 0.5),
            Point2::new(0.5, 0.0),
        ];
        let hull = convex_hull(pts);
        assert_eq!(hull.len(), 4);
        assert!(in_convex(&hull, &Point2::new(0.5, 0.5), HULL_SLACK));
        assert!(
            in_convex(&hull, &Point2::new(1.0, 0.5), HULL_SLACK),
            "on the edge"
        );
        assert!(!in_convex(&hull, &Point2::new(1.1, 0.5), HULL_SLACK));
        assert!(!in_convex(
            &convex_hull(vec![Point2::new(0.0, 0.0), Point2::new(1.0, 0.0)]),
            &Point2::new(0.5, 0.0),
            HULL_SLACK
        ));
    }

    #[test]
    fn a_column_falls_from_the_pulled_box_up() {
        let column: Vec<_> = (0..3)
            .map(|i| {
                boxed(
                    i + 1,
                    [0.165, 0.12, 0.03 + 0.06 * f64::from(i)],
                    [0.12, 0.08, 0.06],
                    [0.0; 3],
                )
            })
            .collect();
        assert_eq!(falls(&column, 1), vec![2, 3]);
        assert_eq!(falls(&column, 2), vec![3]);
        assert!(falls(&column, 3).is_empty(), "{:?}", falls(&column, 3));
    }

    #[test]
    fn a_box_over_another_that_remains_stays() {
        // A bridge over two supports, its centre over the left one: pulling the right one
        // leaves it standing; pulling the left one drops it.
        let boxes = [
            boxed(1, [0.08, 0.1, 0.03], [0.1, 0.08, 0.06], [0.0; 3]),
            boxed(2, [0.22, 0.1, 0.03], [0.1, 0.08, 0.06], [0.0; 3]),
            boxed(3, [0.12, 0.1, 0.08], [0.2, 0.08, 0.04], [0.0; 3]),
        ];
        assert!(falls(&boxes, 2).is_empty());
        assert_eq!(falls(&boxes, 1), vec![3]);
    }

    #[test]
    fn a_leaning_box_falls_without_its_neighbour() {
        // The leaning-row sample: book 4 leans left on book 3 (tilted -20 degrees about y).
        let boxes = [
            boxed(3, [0.18, 0.08, 0.075], [0.04, 0.1, 0.15], [0.0; 3]),
            boxed(
                4,
                [0.24495, 0.08, 0.0783],
                [0.04, 0.1, 0.15],
                [0.0, -20.0, 0.0],
            ),
        ];
        // Settle-free geometry has a gap of up to half a millimetre; the tolerance covers it.
        assert_eq!(falls(&boxes, 3), vec![4]);
        assert!(
            falls(&boxes, 4).is_empty(),
            "an upright book does not need its neighbour"
        );
    }

    #[test]
    fn contact_normals_follow_the_touching_faces() {
        let below = boxed(1, [0.1, 0.1, 0.03], [0.1, 0.08, 0.06], [0.0; 3]).1;
        let above = boxed(2, [0.1, 0.1, 0.09], [0.1, 0.08, 0.06], [0.0; 3]).1;
        assert!((contact_normal(&below, &above) - Vector3::z()).norm() < 1e-9);
        assert!((contact_normal(&above, &below) + Vector3::z()).norm() < 1e-9);
        // A book leaning 20 degrees on an upright one's top corner pushes mostly sideways.
        let upright = boxed(3, [0.18, 0.08, 0.075], [0.04, 0.1, 0.15], [0.0; 3]).1;
        let leaning = boxed(
            4,
            [0.24495, 0.08, 0.0783],
            [0.04, 0.1, 0.15],
            [0.0, -20.0, 0.0],
        )
        .1;
        let n = contact_normal(&upright, &leaning);
        assert!(n.z.abs() < 0.5 && n.x > 0.5, "{n}");
    }

    #[test]
    fn neighbours_side_by_side_do_not_fall() {
        let boxes = [
            boxed(1, [0.05, 0.1, 0.05], [0.04, 0.1, 0.1], [0.0; 3]),
            boxed(2, [0.09, 0.1, 0.05], [0.04, 0.1, 0.1], [0.0; 3]),
        ];
        assert!(falls(&boxes, 1).is_empty());
        assert!(falls(&boxes, 2).is_empty());
    }
}
