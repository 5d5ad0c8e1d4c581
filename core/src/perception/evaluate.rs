//! How well segmentation did against true masks and boxes: one-to-one matching of masks by
//! IoU, and the centre and angle errors of the matched objects' boxes.

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

use super::segment::{SegmentParams, segment};
use crate::render::render;
use crate::scene::{
    ArrangementClass, DepthImage, LabelImage, ObjectId, OrientedBox, Scene, classify,
};

/// A true object and the predicted one it was matched with (None when unmatched).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaskMatch {
    pub truth: ObjectId,
    pub predicted: Option<ObjectId>,
    pub iou: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct MaskScores {
    pub matches: Vec<MaskMatch>,
    /// Objects the segmentation found.
    pub predicted: usize,
    /// True objects found as one: each list (ascending) holds the true objects most of whose
    /// pixels lie in one found object, where there are two or more.
    pub joined: Vec<Vec<ObjectId>>,
    /// True objects found as two or more: those holding most of the pixels of at least two
    /// found objects (ascending).
    pub split: Vec<ObjectId>,
}

impl MaskScores {
    /// Mean IoU over the true objects, an unmatched one counting 0.
    pub fn mean_iou(&self) -> f64 {
        if self.matches.is_empty() {
            return if self.predicted == 0 { 1.0 } else { 0.0 };
        }
        self.matches.iter().map(|m| m.iou).sum::<f64>() / self.matches.len() as f64
    }

    pub fn count_right(&self) -> bool {
        self.predicted == self.matches.len()
    }

    /// Whether every true object came out as an object of its own: the count is right and
    /// nothing was joined or split (a right count alone can be a join and a split cancelling).
    pub fn every_object_apart(&self) -> bool {
        self.count_right() && self.joined.is_empty() && self.split.is_empty()
    }
}

/// Matches true and predicted instances one to one, greedily by IoU (highest first); pairs that
/// do not overlap are never matched.
pub fn match_masks(truth: &LabelImage, predicted: &LabelImage) -> MaskScores {
    let mut area_t: HashMap<ObjectId, usize> = HashMap::new();
    let mut area_p: HashMap<ObjectId, usize> = HashMap::new();
    let mut overlap: HashMap<(ObjectId, ObjectId), usize> = HashMap::new();
    for (t, p) in truth.as_raw().iter().zip(predicted.as_raw()) {
        if *t != 0 {
            *area_t.entry(*t).or_default() += 1;
        }
        if *p != 0 {
            *area_p.entry(*p).or_default() += 1;
        }
        if *t != 0 && *p != 0 {
            *overlap.entry((*t, *p)).or_default() += 1;
        }
    }
    let mut pairs: Vec<(f64, ObjectId, ObjectId)> = overlap
        .iter()
        .map(|(&(t, p), &n)| {
            let union = area_t[&t] + area_p[&p] - n;
            (n as f64 / union as f64, t, p)
        })
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut taken_t: HashMap<ObjectId, (ObjectId, f64)> = HashMap::new();
    let mut taken_p: std::collections::HashSet<ObjectId> = Default::default();
    for (iou, t, p) in pairs {
        if !taken_t.contains_key(&t) && !taken_p.contains(&p) {
            taken_t.insert(t, (p, iou));
            taken_p.insert(p);
        }
    }
    let mut ids: Vec<ObjectId> = area_t.keys().copied().collect();
    ids.sort_unstable();
    // Which way a wrong count went, object by object: a found object holding most of two true
    // ones joined them, and a true object holding most of two found ones was split.
    let mut holds: BTreeMap<ObjectId, Vec<ObjectId>> = BTreeMap::new();
    let mut pieces: BTreeMap<ObjectId, usize> = BTreeMap::new();
    for (&(t, p), &n) in &overlap {
        if 2 * n > area_t[&t] {
            holds.entry(p).or_default().push(t);
        }
        if 2 * n > area_p[&p] {
            *pieces.entry(t).or_default() += 1;
        }
    }
    let mut joined: Vec<Vec<ObjectId>> = holds
        .into_values()
        .filter(|truths| truths.len() >= 2)
        .map(|mut truths| {
            truths.sort_unstable();
            truths
        })
        .collect();
    joined.sort_unstable();
    MaskScores {
        joined,
        split: pieces
            .into_iter()
            .filter(|&(_, n)| n >= 2)
            .map(|(t, _)| t)
            .collect(),
        matches: ids
            .into_iter()
            .map(|t| {
                let m = taken_t.get(&t);
                MaskMatch {
                    truth: t,
                    predicted: m.map(|m| m.0),
                    iou: m.map_or(0.0, |m| m.1),
                }
            })
            .collect(),
        predicted: area_p.len(),
    }
}

/// Distance between box centres, metres.
pub fn centre_error(truth: &OrientedBox, found: &OrientedBox) -> f64 {
    (truth.center - found.center).norm()
}

/// The smallest rotation angle (radians) between two boxes' frames, over the 24 ways a box's
/// axes can be relabelled: a box's frame is only defined up to those.
pub fn angle_error(truth: &OrientedBox, found: &OrientedBox) -> f64 {
    let relative =
        truth.rotation.to_rotation_matrix().inverse() * found.rotation.to_rotation_matrix();
    let mut best = f64::MAX;
    for perm in [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ] {
        for signs in 0..8u8 {
            let mut m = Matrix3::zeros();
            for (row, &col) in perm.iter().enumerate() {
                m[(row, col)] = if signs & (1 << row) == 0 { 1.0 } else { -1.0 };
            }
            if m.determinant() < 0.0 {
                continue;
            }
            let symmetry = Rotation3::from_matrix_unchecked(m);
            best = best.min((relative * symmetry).angle());
        }
    }
    best
}

/// Segmentation of one scene whose truth is known, scored.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneScores {
    pub masks: MaskScores,
    /// For each matched object whose true box is known: centre error (m), angle error (rad),
    /// and the arrangement class of the true box and of the found one.
    pub boxes: Vec<BoxScore>,
    /// Pairs of counted objects that stand flush, fronts or tops in one plane ([`flush_pairs`]).
    pub flush_pairs: Vec<(ObjectId, ObjectId)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxScore {
    pub truth: ObjectId,
    pub centre_error: f64,
    pub angle_error: f64,
    pub true_class: ArrangementClass,
    pub found_class: ArrangementClass,
}

/// The true masks without the objects that show fewer than `min_pixels` pixels with a depth
/// return: an object hidden all but a sliver is not one the camera can be asked to find. A
/// pixel with no return shows nothing to segmentation, which keeps an object by the same
/// count of the pixels it labels; counting the sensor's holes too would ask for objects whose
/// every returned pixel is found and still falls short.
/// Masks scored where the camera returned depth only: an annotator's outline and a
/// segmentation's filled holes may both cover pixels with no return, and neither is evidence.
pub fn match_returned(truth: &LabelImage, found: &LabelImage, depth: &DepthImage) -> MaskScores {
    let seen = |masks: &LabelImage| {
        let mut out = masks.clone();
        for (px, &z) in out.iter_mut().zip(depth.as_raw()) {
            // NaN counts as no return too.
            if z.is_nan() || z <= 0.0 {
                *px = 0;
            }
        }
        out
    };
    match_masks(&seen(truth), &seen(found))
}

pub fn visible_truth(masks: &LabelImage, depth: &DepthImage, min_pixels: usize) -> LabelImage {
    let mut area: HashMap<ObjectId, usize> = HashMap::new();
    for (&t, &d) in masks.as_raw().iter().zip(depth.as_raw()) {
        if d > 0.0 {
            *area.entry(t).or_default() += 1;
        }
    }
    let mut visible = masks.clone();
    for px in visible.pixels_mut() {
        if area.get(&px.0[0]).copied().unwrap_or(0) < min_pixels {
            px.0[0] = 0;
        }
    }
    visible
}

/// The seed that scene `scene` of an evaluation run with `seed` is generated and its sensor
/// noise drawn from: each scene is its own, and none repeats another run's.
pub fn evaluation_scene_seed(seed: u64, scene: u64) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(scene)
}

/// The depth an import reads of a generated scene: as a scene folder or a 16-bit camera image
/// holds it, whole millimetres, scaled to metres the way reading one does (times 0.001, which
/// is not always the same float as over 1000), so that a saved scene imports bit for bit as
/// it was scored.
pub fn as_imported(depth: &DepthImage) -> DepthImage {
    let mut depth = depth.clone();
    for d in depth.iter_mut() {
        *d = (*d * 1000.0).round() * 0.001;
    }
    depth
}

/// Segments a scene's depth image as an import would and scores it against the scene's own
/// masks and boxes, counting the objects that show at least `params.min_object` pixels with a
/// depth return.
pub fn score_scene(scene: &Scene, params: &SegmentParams) -> SceneScores {
    let depth = as_imported(&scene.depth);
    let seg = segment(
        &depth,
        scene.rgb.as_ref(),
        &scene.camera,
        &scene.shelf,
        params,
    );
    let truth = visible_truth(&scene.masks, &depth, params.min_object);
    let masks = match_masks(&truth, &seg.masks);
    let boxes = masks
        .matches
        .iter()
        .filter_map(|m| {
            let truth = scene.object(m.truth)?.box3d?;
            let found = seg.boxes.get(&m.predicted?)?;
            Some(BoxScore {
                truth: m.truth,
                centre_error: centre_error(&truth, found),
                angle_error: angle_error(&truth, found),
                true_class: classify(&truth),
                found_class: classify(found),
            })
        })
        .collect();
    SceneScores {
        masks,
        boxes,
        flush_pairs: flush_pairs(scene, &truth),
    }
}

/// What a pixel shows of an object: its id, the point, and the plane (normal, offset) of the
/// face the point lies on.
type SeenFace = (ObjectId, Point3<f64>, Vector3<f64>, f64);

/// Two faces count as one plane when their normals are this close (radians)...
const FLUSH_ANGLE: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// ...and each one's points along the border lie this close to the other's plane (metres):
/// the generator's flush goods stand within a millimetre of each other's plane.
const FLUSH_DISTANCE: f64 = 0.001;
/// The fewest pixel pairs along which two objects must meet in one plane to stand flush: about
/// the border region growing needs to join two patches, with room for a corner's few pixels.
pub const FLUSH_SEAM: usize = 15;

/// Pairs of objects (lower id first) of `counted`, the objects an evaluation counts, whose
/// masks meet along at least [`FLUSH_SEAM`] neighbouring pixel pairs where the faces seen on
/// either side lie in one plane: goods standing flush, fronts or tops. Depth shows no seam
/// there, to this camera or any other, so depth alone tells such goods apart only where the
/// outline of their joint face has a notch (docs/import.md), and colour where they differ. Judged
/// on the scene's true boxes, the face under each border pixel found in a noise-free rendering.
pub fn flush_pairs(scene: &Scene, counted: &LabelImage) -> Vec<(ObjectId, ObjectId)> {
    let boxes = scene.boxes();
    let by_id: HashMap<ObjectId, OrientedBox> = boxes.iter().copied().collect();
    let depth = render(&scene.camera, &scene.shelf, &boxes).depth;
    let (w, h) = counted.dimensions();
    if depth.dimensions() != (w, h) {
        return Vec::new();
    }
    // Each pixel's object, point and face plane, once: every pixel is judged against its right
    // and lower neighbours.
    let faces: Vec<Option<SeenFace>> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let id = counted.get_pixel(x, y).0[0];
            let z = f64::from(depth.get_pixel(x, y).0[0]);
            let b = by_id.get(&id)?;
            (z > 0.0).then(|| {
                let p = scene.camera.unproject(f64::from(x), f64::from(y), z);
                let (normal, offset) = face_plane(b, &p);
                (id, p, normal, offset)
            })
        })
        .collect();
    let (w, h) = (w as usize, h as usize);
    let cos_angle = FLUSH_ANGLE.cos();
    let mut seams: BTreeMap<(ObjectId, ObjectId), usize> = BTreeMap::new();
    for (i, here) in faces.iter().enumerate() {
        let Some((a, pa, na, oa)) = here else {
            continue;
        };
        let (x, y) = (i % w, i / w);
        let right = (x + 1 < w).then(|| faces[i + 1]).flatten();
        let below = (y + 1 < h).then(|| faces[i + w]).flatten();
        for (b, pb, nb, ob) in [right, below].into_iter().flatten() {
            if *a != b
                && na.dot(&nb) >= cos_angle
                && (na.dot(&pb.coords) - oa).abs() <= FLUSH_DISTANCE
                && (nb.dot(&pa.coords) - ob).abs() <= FLUSH_DISTANCE
            {
                *seams.entry((*a.min(&b), *a.max(&b))).or_default() += 1;
            }
        }
    }
    seams
        .into_iter()
        .filter(|&(_, n)| n >= FLUSH_SEAM)
        .map(|(pair, _)| pair)
        .collect()
}

/// The outward normal and offset (`normal . x = offset`) of the face of `b` that `p`, a point
/// on its surface, lies on: the axis along which `p` reaches furthest towards the box's side.
fn face_plane(b: &OrientedBox, p: &Point3<f64>) -> (Vector3<f64>, f64) {
    let rotation = b.rotation.to_rotation_matrix();
    let local = rotation.inverse() * (p - b.center);
    let reach = |k: usize| local[k].abs() - b.size[k] / 2.0;
    let axis = (0..3)
        .max_by(|&i, &j| reach(i).total_cmp(&reach(j)))
        .unwrap_or(0);
    let normal = rotation * (Vector3::ith(axis, 1.0) * local[axis].signum());
    (normal, normal.dot(&b.center.coords) + b.size[axis] / 2.0)
}

/// One scored scene, as the list of the worst ones gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoredScene {
    /// The scene's index in the evaluation.
    pub scene: usize,
    pub mean_iou: f64,
    pub objects: usize,
    pub found: usize,
    pub flush_pairs: Vec<(ObjectId, ObjectId)>,
    pub joined: Vec<Vec<ObjectId>>,
    pub split: Vec<ObjectId>,
}

/// Per arrangement: scenes, the sum of their mean IoUs, and how many were counted right.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ArrangementTally {
    pub scenes: usize,
    pub iou_sum: f64,
    pub right: usize,
}

/// The figures of a segmentation evaluation, added up one scored scene at a time.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    pub scenes: usize,
    pub objects: usize,
    iou_sum: f64,
    /// Scenes whose object count came out right.
    pub right: usize,
    /// Scenes where objects were joined (too few found) or split (too many): which way the
    /// count goes wrong says which parameters to turn.
    pub too_few: usize,
    pub too_many: usize,
    /// A right count can hide a join cancelled by a split or by a stray piece: scenes where a
    /// found object holds most of two true ones, where a true one holds most of two found
    /// ones, and where every true object came out alone.
    pub joined: usize,
    pub split: usize,
    pub apart: usize,
    /// Scenes holding goods that stand flush, and how many of those came out right: depth has
    /// no seam between such goods, so they bound what depth alone can count.
    pub flush: usize,
    pub flush_right: usize,
    pub by_arrangement: BTreeMap<String, ArrangementTally>,
    /// Box errors of every matched object: centre (mm) and angle (degrees).
    centre_mm: Vec<f64>,
    angle_deg: Vec<f64>,
    /// (true class, found class) of every matched object.
    pub classes: BTreeMap<(ArrangementClass, ArrangementClass), usize>,
    scored: Vec<ScoredScene>,
}

impl Tally {
    /// Adds scene `index`, generated in `arrangement`, as `score` scored it.
    pub fn add(&mut self, index: usize, arrangement: &str, score: &SceneScores) {
        let masks = &score.masks;
        let iou = masks.mean_iou();
        let right = masks.count_right();
        self.scenes += 1;
        self.iou_sum += iou;
        self.right += usize::from(right);
        self.objects += masks.matches.len();
        self.too_few += usize::from(masks.predicted < masks.matches.len());
        self.too_many += usize::from(masks.predicted > masks.matches.len());
        self.joined += usize::from(!masks.joined.is_empty());
        self.split += usize::from(!masks.split.is_empty());
        self.apart += usize::from(masks.every_object_apart());
        if !score.flush_pairs.is_empty() {
            self.flush += 1;
            self.flush_right += usize::from(right);
        }
        let a = self
            .by_arrangement
            .entry(arrangement.to_owned())
            .or_default();
        a.scenes += 1;
        a.iou_sum += iou;
        a.right += usize::from(right);
        self.scored.push(ScoredScene {
            scene: index,
            mean_iou: iou,
            objects: masks.matches.len(),
            found: masks.predicted,
            flush_pairs: score.flush_pairs.clone(),
            joined: masks.joined.clone(),
            split: masks.split.clone(),
        });
        for b in &score.boxes {
            self.centre_mm.push(b.centre_error * 1000.0);
            self.angle_deg.push(b.angle_error.to_degrees());
            *self
                .classes
                .entry((b.true_class, b.found_class))
                .or_default() += 1;
        }
    }

    pub fn mean_iou(&self) -> f64 {
        self.iou_sum / self.scenes.max(1) as f64
    }

    /// The share of scenes counted right.
    pub fn count_accuracy(&self) -> f64 {
        self.right as f64 / self.scenes.max(1) as f64
    }

    /// The share counted right among the scenes without goods standing flush.
    pub fn count_accuracy_without_flush(&self) -> f64 {
        (self.right - self.flush_right) as f64 / (self.scenes - self.flush).max(1) as f64
    }

    /// The share of scenes where every object came out alone.
    pub fn every_object_apart(&self) -> f64 {
        self.apart as f64 / self.scenes.max(1) as f64
    }

    /// Mean and median box centre error, mm.
    pub fn centre_error_mm(&self) -> (f64, f64) {
        mean_and_median(&self.centre_mm)
    }

    /// Mean and median box angle error, degrees.
    pub fn angle_error_deg(&self) -> (f64, f64) {
        mean_and_median(&self.angle_deg)
    }

    /// The share of matched objects whose arrangement class came out right.
    pub fn arrangement_accuracy(&self) -> f64 {
        let total: usize = self.classes.values().sum();
        let right: usize = self
            .classes
            .iter()
            .filter(|((t, f), _)| t == f)
            .map(|(_, n)| n)
            .sum();
        right as f64 / total.max(1) as f64
    }

    /// The `n` scenes of lowest mean IoU, lowest first (ties in the order they were added).
    pub fn worst(&self, n: usize) -> Vec<&ScoredScene> {
        let mut all: Vec<&ScoredScene> = self.scored.iter().collect();
        all.sort_by(|a, b| {
            a.mean_iou
                .total_cmp(&b.mean_iou)
                .then(a.scene.cmp(&b.scene))
        });
        all.truncate(n);
        all
    }
}

/// The mean and the median (the upper one of an even count); zeros for no values.
fn mean_and_median(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    (mean, sorted[sorted.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;
    use nalgebra::{Point3, UnitQuaternion, Vector3};

    fn scored(
        found: usize,
        ious: &[f64],
        flush: bool,
        boxes: &[(f64, ArrangementClass, ArrangementClass)],
    ) -> SceneScores {
        SceneScores {
            masks: MaskScores {
                matches: ious
                    .iter()
                    .enumerate()
                    .map(|(k, &iou)| MaskMatch {
                        truth: k as ObjectId + 1,
                        predicted: Some(k as ObjectId + 1),
                        iou,
                    })
                    .collect(),
                predicted: found,
                joined: if found < ious.len() {
                    vec![vec![1, 2]]
                } else {
                    Vec::new()
                },
                split: Vec::new(),
            },
            boxes: boxes
                .iter()
                .map(|&(centre, t, f)| BoxScore {
                    truth: 1,
                    centre_error: centre,
                    angle_error: 0.0,
                    true_class: t,
                    found_class: f,
                })
                .collect(),
            flush_pairs: if flush { vec![(1, 2)] } else { Vec::new() },
        }
    }

    #[test]
    fn a_tally_adds_scenes_into_the_evaluations_figures() {
        use ArrangementClass::{Shelved, Stacked};
        let mut tally = Tally::default();
        tally.add(
            0,
            "stacked",
            &scored(2, &[1.0, 0.5], false, &[(0.001, Stacked, Stacked)]),
        );
        tally.add(
            1,
            "stacked",
            &scored(1, &[0.6, 0.0], true, &[(0.003, Stacked, Shelved)]),
        );
        tally.add(
            2,
            "shelved",
            &scored(3, &[0.9, 0.9], true, &[(0.002, Shelved, Shelved)]),
        );
        assert_eq!((tally.scenes, tally.objects, tally.right), (3, 6, 1));
        assert_eq!(
            (tally.too_few, tally.too_many, tally.joined, tally.apart),
            (1, 1, 1, 1)
        );
        assert_eq!((tally.flush, tally.flush_right), (2, 0));
        assert!((tally.mean_iou() - (0.75 + 0.3 + 0.9) / 3.0).abs() < 1e-12);
        assert!((tally.count_accuracy_without_flush() - 1.0).abs() < 1e-12);
        assert_eq!(tally.by_arrangement["stacked"].scenes, 2);
        assert_eq!(tally.by_arrangement["stacked"].right, 1);
        let (mean, median) = tally.centre_error_mm();
        assert!((mean - 2.0).abs() < 1e-9 && (median - 2.0).abs() < 1e-9);
        assert!((tally.arrangement_accuracy() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(tally.classes[&(Stacked, Shelved)], 1);
        let worst: Vec<usize> = tally.worst(2).iter().map(|w| w.scene).collect();
        assert_eq!(worst, [1, 0], "lowest mean IoU first");
        assert_eq!(tally.worst(9).len(), 3);
    }

    #[test]
    fn masks_match_one_to_one_by_iou() {
        let mut truth = LabelImage::new(10, 1);
        let mut pred = LabelImage::new(10, 1);
        for x in 0..5 {
            truth.put_pixel(x, 0, Luma([1]));
        }
        for x in 5..10 {
            truth.put_pixel(x, 0, Luma([2]));
        }
        // One prediction covers all of object 1 and one pixel of object 2.
        for x in 0..6 {
            pred.put_pixel(x, 0, Luma([7]));
        }
        let scores = match_masks(&truth, &pred);
        assert_eq!(scores.predicted, 1);
        assert!(!scores.count_right());
        assert_eq!(scores.matches[0].predicted, Some(7));
        assert!((scores.matches[0].iou - 5.0 / 6.0).abs() < 1e-12);
        assert_eq!(scores.matches[1].predicted, None);
        assert!((scores.mean_iou() - 5.0 / 12.0).abs() < 1e-12);
    }

    #[test]
    fn a_join_and_a_split_that_cancel_are_both_reported() {
        // Objects 1 and 2 come out as one, object 3 as two: the count is right, the scene is
        // not.
        let mut truth = LabelImage::new(12, 1);
        let mut pred = LabelImage::new(12, 1);
        for x in 0..12 {
            truth.put_pixel(x, 0, Luma([1 + x as u16 / 4]));
            let found = match x {
                0..8 => 7,
                8..10 => 8,
                _ => 9,
            };
            pred.put_pixel(x, 0, Luma([found]));
        }
        let scores = match_masks(&truth, &pred);
        assert!(scores.count_right());
        assert_eq!(scores.joined, vec![vec![1, 2]]);
        assert_eq!(scores.split, vec![3]);
        // Found as they are, nothing is joined or split.
        let same = match_masks(&truth, &truth);
        assert!(same.joined.is_empty() && same.split.is_empty(), "{same:?}");
    }

    #[test]
    fn an_object_counts_by_the_pixels_the_camera_returns_depth_for() {
        // Object 1 shows 6 pixels, 3 of them sensor holes; object 2 shows 4 with depth.
        let mut masks = LabelImage::new(10, 1);
        let mut depth = DepthImage::from_pixel(10, 1, Luma([0.5]));
        for x in 0..6 {
            masks.put_pixel(x, 0, Luma([1]));
        }
        for x in 0..3 {
            depth.put_pixel(x, 0, Luma([0.0]));
        }
        for x in 6..10 {
            masks.put_pixel(x, 0, Luma([2]));
        }
        let visible = visible_truth(&masks, &depth, 4);
        let ids: Vec<ObjectId> = visible.as_raw().to_vec();
        assert_eq!(ids, vec![0, 0, 0, 0, 0, 0, 2, 2, 2, 2]);
        assert_eq!(visible_truth(&masks, &depth, 3).get_pixel(0, 0).0[0], 1);
    }

    #[test]
    fn stacked_boxes_with_flush_fronts_stand_flush_and_a_step_back_does_not() {
        let column = crate::testing::column(320, 240);
        let counted = visible_truth(&column.masks, &column.depth, 50);
        assert_eq!(flush_pairs(&column, &counted), vec![(1, 2), (2, 3)]);
        // The middle box stands 5 mm back: depth shows both its seams.
        let mut boxes = crate::testing::COLUMN;
        boxes[1].1[1] += 0.005;
        let stepped = crate::testing::built(&boxes, 320, 240);
        let counted = visible_truth(&stepped.masks, &stepped.depth, 50);
        assert_eq!(flush_pairs(&stepped, &counted), vec![]);
    }

    #[test]
    fn box_angle_ignores_axis_relabelling() {
        let a = OrientedBox::new(
            Point3::origin(),
            Vector3::new(0.1, 0.2, 0.3),
            UnitQuaternion::identity(),
        );
        let quarter = OrientedBox {
            rotation: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            ..a
        };
        assert!(angle_error(&a, &quarter) < 1e-9);
        let tilted = OrientedBox {
            rotation: UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0),
            ..a
        };
        assert!((angle_error(&a, &tilted) - 0.1).abs() < 1e-9);
    }
}
