//! The grasping order of paper 004 (section III-C, Algorithm 1), computed from the point cloud of
//! the depth image and the instance masks alone, as the paper does from its detections: no 3D
//! boxes are needed.
//!
//! Each visible object becomes a structure of its points' extremes (up, down, left, right) and
//! centre, in the world frame (x right, y into the shelf, z up). The first object to grasp is then
//! found in four passes:
//!
//! 1. left/right: sort by left boundary; keep the leftmost object and those that overlap it
//!    horizontally (the paper deletes the ones whose left boundary lies right of the first one's
//!    right boundary: they cannot rest on or under it);
//! 2. front/back: sort what is left by the centre's depth, nearest first;
//! 3. lowest front: move the object with the lowest bottom to the first place (the nearest one
//!    when several stand on the same level, within the epsilon);
//! 4. up/down: walking from the second place, an object resting on the current first one
//!    (its bottom, measured over the first one's width, at or above the first one's top less a
//!    small epsilon) takes the first place.
//!
//! The paper's robot grasps the first object and looks again; so does this planner, on the
//! re-rendered scene.

use crate::scene::{ObjectId, Scene};

/// An object's structure in the paper's sense: extremes and centre of its visible points, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    pub id: ObjectId,
    pub up: f64,
    pub down: f64,
    pub left: f64,
    pub right: f64,
    pub centre: [f64; 3],
    /// The visible points as (x, z), for the up/down pass's boundary between two objects.
    points: Vec<(f64, f64)>,
}

/// Fewest visible pixels for an object to count as seen; fewer are sensor noise or slivers.
const MIN_POINTS: usize = 5;

/// Tolerance of the up/down test, metres: far smaller than any object's height, large enough to
/// absorb depth noise on a contact line.
const EPSILON: f64 = 0.004;

/// The structure sequence S of the visible objects, in id order.
pub fn structures(scene: &Scene) -> Vec<Structure> {
    let mut points: std::collections::BTreeMap<ObjectId, Vec<[f64; 3]>> = Default::default();
    for (u, v, id) in scene.masks.enumerate_pixels() {
        let id = id.0[0];
        let depth = f64::from(scene.depth.get_pixel(u, v).0[0]);
        if id == 0 || depth <= 0.0 || !depth.is_finite() {
            continue;
        }
        let p = scene.camera.unproject(f64::from(u), f64::from(v), depth);
        points.entry(id).or_default().push([p.x, p.y, p.z]);
    }
    points
        .into_iter()
        .filter(|(_, ps)| ps.len() >= MIN_POINTS)
        .map(|(id, ps)| {
            let n = ps.len() as f64;
            let mut centre = [0.0; 3];
            for p in &ps {
                for k in 0..3 {
                    centre[k] += p[k] / n;
                }
            }
            let fold = |k: usize, f: fn(f64, f64) -> f64, start: f64| {
                ps.iter().map(|p| p[k]).fold(start, f)
            };
            Structure {
                id,
                up: fold(2, f64::max, f64::NEG_INFINITY),
                down: fold(2, f64::min, f64::INFINITY),
                left: fold(0, f64::min, f64::INFINITY),
                right: fold(0, f64::max, f64::NEG_INFINITY),
                centre,
                points: ps.iter().map(|p| (p[0], p[2])).collect(),
            }
        })
        .collect()
}

/// Whether `upper` rests on `lower`: the lowest of its points over `lower`'s width is at or above
/// `lower`'s top, give or take the epsilon. An object with no points over `lower` is not on it.
fn rests_on(upper: &Structure, lower: &Structure) -> bool {
    let boundary = upper
        .points
        .iter()
        .filter(|(x, _)| *x >= lower.left && *x <= lower.right)
        .map(|(_, z)| *z)
        .fold(f64::INFINITY, f64::min);
    boundary.is_finite() && upper.centre[2] > lower.centre[2] && boundary >= lower.up - EPSILON
}

/// The sequence S_3 of Algorithm 1 for the objects visible now: its first element is the one to
/// grasp first. Empty when nothing is visible.
pub fn sequence(scene: &Scene) -> Vec<ObjectId> {
    let mut s = structures(scene);
    if s.is_empty() {
        return Vec::new();
    }
    // S_1: left/right.
    s.sort_by(|a, b| a.left.total_cmp(&b.left).then(a.id.cmp(&b.id)));
    let first_right = s[0].right;
    s.retain(|o| o.left < first_right);
    // S_2: front/back.
    s.sort_by(|a, b| a.centre[1].total_cmp(&b.centre[1]).then(a.id.cmp(&b.id)));
    // The lowest front object goes first: the nearest of those whose bottom is level with the
    // lowest, so that two objects on the same board keep their front/back order.
    let bottom = s.iter().map(|o| o.down).fold(f64::INFINITY, f64::min);
    let lowest = s
        .iter()
        .position(|o| o.down <= bottom + EPSILON)
        .expect("not empty");
    let o = s.remove(lowest);
    s.insert(0, o);
    // S_3: up/down. Each object found resting on the current first one takes its place, so a
    // stack is climbed to its top.
    for k in 1..s.len() {
        if rests_on(&s[k], &s[0]) {
            let o = s.remove(k);
            s.insert(0, o);
        }
    }
    s.into_iter().map(|o| o.id).collect()
}

/// The object Algorithm 1 grasps first in this scene, if any is visible.
pub fn first(scene: &Scene) -> Option<ObjectId> {
    sequence(scene).first().copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_is_taken_from_the_top() {
        // Ids 1 (bottom), 2, 3 (top).
        let scene = crate::testing::column(320, 240);
        assert_eq!(first(&scene), Some(3));
        let s = structures(&scene);
        let by_id = |id| s.iter().find(|o| o.id == id).unwrap();
        assert!(by_id(3).down >= by_id(2).up - EPSILON);
        assert!(rests_on(by_id(2), by_id(1)) && !rests_on(by_id(1), by_id(2)));
    }

    #[test]
    fn the_left_column_goes_before_the_right_one() {
        // Two free boxes side by side; one stacked on the right one.
        let scene = crate::testing::built(
            &[
                (1, [0.06, 0.1, 0.03], [0.08, 0.08, 0.06]),
                (2, [0.22, 0.1, 0.03], [0.08, 0.08, 0.06]),
                (3, [0.22, 0.1, 0.091], [0.08, 0.08, 0.06]),
            ],
            320,
            240,
        );
        assert_eq!(first(&scene), Some(1));
        let rest = crate::render::render_state(
            &scene,
            &scene
                .boxes()
                .into_iter()
                .filter(|(id, _)| *id != 1)
                .collect::<Vec<_>>(),
        );
        assert_eq!(first(&rest), Some(3));
    }

    #[test]
    fn the_front_object_goes_before_the_one_behind_it() {
        // A short box in front of a taller one, both on the floor at the left wall.
        let scene = crate::testing::built(
            &[
                (1, [0.06, 0.2, 0.06], [0.1, 0.1, 0.12]),
                (2, [0.06, 0.06, 0.03], [0.1, 0.08, 0.06]),
            ],
            320,
            240,
        );
        assert_eq!(sequence(&scene), vec![2, 1]);
    }

    #[test]
    fn nothing_visible_gives_no_order() {
        let mut scene = crate::testing::column(80, 60);
        for p in scene.masks.pixels_mut() {
            p.0[0] = 0;
        }
        assert!(sequence(&scene).is_empty());
    }
}
