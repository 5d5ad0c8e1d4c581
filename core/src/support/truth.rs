//! Ground-truth support relations by removal simulation.
//!
//! SUPP(X, Y) holds when pulling X out of the settled scene makes Y's centre move more than
//! `displacement_threshold` (5 mm, paper 000 III-A-2) once the rest settles, *and* X and Y touch
//! in the initial scene (their boxes are closer than `contact_tolerance`). The contact condition
//! keeps only direct support: in a column of three, pulling the bottom box moves the top one too,
//! but only the middle box holds the top one up.

use nalgebra::Isometry3;
use parry3d::query;

use crate::scene::{ObjectId, OrientedBox, Provenance, Shelf, SupportRelation};
use crate::sim::{Removal, SimParams, ids, removals};

#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthParams {
    /// Centre displacement above which an object counts as moved, metres.
    pub displacement_threshold: f64,
    /// Largest gap between two boxes that still counts as touching, metres. Settled resting
    /// contacts sit within a fraction of a millimetre; 2 mm absorbs the solver's slop without
    /// letting a neighbour across a visible gap count.
    pub contact_tolerance: f64,
    pub sim: SimParams,
}

impl Default for GroundTruthParams {
    fn default() -> Self {
        Self {
            displacement_threshold: 0.005,
            contact_tolerance: 0.002,
            sim: SimParams::default(),
        }
    }
}

/// Whether two boxes are within `tolerance` metres of each other (or overlap).
pub fn touching(a: &OrientedBox, b: &OrientedBox, tolerance: f64) -> bool {
    let world = Isometry3::identity();
    // Cuboid-cuboid distance is always supported; a failure would be a parry bug, and treating
    // it as "not touching" errs on the side of fewer relations.
    query::distance(
        &a.pose_f32(&world),
        &a.cuboid(),
        &b.pose_f32(&world),
        &b.cuboid(),
    )
    .is_ok_and(|d| f64::from(d) <= tolerance)
}

/// The ground-truth relations of an arrangement, sorted by (supporter, supported): one removal
/// simulation per object ([`removals`]), motion measured against a run with nothing removed.
pub fn ground_truth(
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
    params: &GroundTruthParams,
) -> Vec<SupportRelation> {
    let mut all: Vec<SupportRelation> = removals(shelf, boxes, &ids(boxes), &params.sim)
        .iter()
        .flat_map(|removal| relations_of(removal, boxes, params))
        .collect();
    all.sort_by_key(|r| (r.supporter, r.supported));
    all
}

/// The relations one removal shows: the moved objects that touched the removed one.
fn relations_of(
    removal: &Removal,
    boxes: &[(ObjectId, OrientedBox)],
    params: &GroundTruthParams,
) -> Vec<SupportRelation> {
    let Some((_, target_box)) = boxes.iter().find(|(id, _)| *id == removal.target) else {
        return Vec::new();
    };
    removal
        .motions
        .iter()
        .filter(|m| m.displacement > params.displacement_threshold)
        .filter(|m| {
            boxes
                .iter()
                .any(|(id, b)| *id == m.id && touching(target_box, b, params.contact_tolerance))
        })
        .map(|m| SupportRelation {
            supporter: removal.target,
            supported: m.id,
            provenance: Provenance::Physics {
                displacement_threshold: params.displacement_threshold,
                contact_tolerance: params.contact_tolerance,
            },
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    use crate::sim::PhysicsTwin;

    fn settled(boxes: &[(ObjectId, OrientedBox)]) -> Vec<(ObjectId, OrientedBox)> {
        let mut twin = PhysicsTwin::new(&Shelf::default(), boxes, &SimParams::default());
        assert!(twin.settle().at_rest);
        twin.boxes()
    }

    fn pairs(relations: &[SupportRelation]) -> Vec<(ObjectId, ObjectId)> {
        relations
            .iter()
            .map(|r| (r.supporter, r.supported))
            .collect()
    }

    #[test]
    fn a_column_of_three_has_exactly_two_direct_relations() {
        let column: Vec<_> = (0..3)
            .map(|i| {
                let b = OrientedBox::axis_aligned(
                    Point3::new(0.165, 0.12, 0.0301 + 0.0602 * f64::from(i)),
                    Vector3::new(0.12, 0.08, 0.06),
                );
                (i as ObjectId + 1, b)
            })
            .collect();
        let boxes = settled(&column);
        let truth = ground_truth(&Shelf::default(), &boxes, &GroundTruthParams::default());
        assert_eq!(pairs(&truth), vec![(1, 2), (2, 3)]);
        assert!(
            truth
                .iter()
                .all(|r| matches!(r.provenance, Provenance::Physics { .. }))
        );
    }

    #[test]
    fn a_free_standing_box_supports_nothing() {
        let one = [(
            1,
            OrientedBox::axis_aligned(Point3::new(0.1, 0.1, 0.04), Vector3::new(0.07, 0.07, 0.08)),
        )];
        let truth = ground_truth(
            &Shelf::default(),
            &settled(&one),
            &GroundTruthParams::default(),
        );
        assert!(truth.is_empty());
    }

    #[test]
    fn neighbours_that_do_not_touch_are_independent() {
        let two = [
            (
                1,
                OrientedBox::axis_aligned(
                    Point3::new(0.06, 0.1, 0.04),
                    Vector3::new(0.07, 0.07, 0.08),
                ),
            ),
            (
                2,
                OrientedBox::axis_aligned(
                    Point3::new(0.2, 0.1, 0.04),
                    Vector3::new(0.07, 0.07, 0.08),
                ),
            ),
        ];
        let truth = ground_truth(
            &Shelf::default(),
            &settled(&two),
            &GroundTruthParams::default(),
        );
        assert!(truth.is_empty());
    }

    #[test]
    fn touching_uses_the_gap_between_faces() {
        let a = OrientedBox::axis_aligned(Point3::new(0.0, 0.0, 0.0), Vector3::new(0.1, 0.1, 0.1));
        let mut b = a;
        b.center.x = 0.1015;
        assert!(touching(&a, &b, 0.002));
        b.center.x = 0.104;
        assert!(!touching(&a, &b, 0.002));
    }
}
