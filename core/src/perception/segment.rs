//! Objects out of a depth image: the pipeline of paper 003 section 2.1 (pass-through, voxel grid,
//! RANSAC removal of the shelf's planes, Euclidean clustering, bounding-box decomposition), and
//! the alternative of paper 000 IV-B, depth region growing under a smoothness constraint.
//!
//! The depth image is organized, so the per-pixel passes (smoothing, normals, region growing,
//! painting labels back) walk the pixel grid; the unorganized steps (voxels, RANSAC, k-d tree
//! clustering, PCA) run on the cloud.

use std::collections::BTreeMap;

use image::Luma;
use nalgebra::Vector3;
use rustc_hash::FxHashMap;

use super::backdrop;
pub use super::boxes::boxes_of_masks;
use super::boxes::object_boxes;
use super::cloud::{self, Bounds};
use super::cluster::euclidean;
use super::colour::goods_parts;
use super::flush::split_flush_faces;
use super::grow::region_growing;
use super::join::{absorb_slivers, join_cut_parts, join_small_box_faces};
use super::learned::{learned_labels, regroup};
use super::occlusion::{join_across_holes, join_occluded};
pub(super) use super::organize::{NONE, Organized, organize};
pub use super::params::{FlushParams, Method, ParamRange, ParamUnit, SegmentParams};
use super::plane::{FoundPlane, Plane, find_shelf_planes, shelf_planes};
use crate::scene::{Camera, DepthImage, LabelImage, ObjectId, OrientedBox, RgbImage, Shelf};

/// What segmentation found.
#[derive(Debug, Clone)]
pub struct Segmentation {
    /// Instance masks, ids 1..=n, numbered left to right by mask centroid.
    pub masks: LabelImage,
    /// The oriented box of each object, world frame.
    pub boxes: BTreeMap<ObjectId, OrientedBox>,
    /// The shelf surfaces that were found and removed.
    pub planes: Vec<FoundPlane>,
}

/// Where a shelf's walls come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Walls {
    /// The set-up gives the shelf: a plane found where one of its walls should be is that wall.
    Given,
    /// The shelf was fitted around the frame: a plane found where the points end is a wall only
    /// when the frame shows it as one ([`seen_as_wall`]), never because it is the farthest or the
    /// largest surface (box fronts at the far end of a cut-off depth range are not a back wall).
    Seen,
}

/// Segments a depth frame seen by `camera` into objects in `shelf`, a shelf the set-up gives.
pub fn segment(
    depth: &DepthImage,
    colour: Option<&RgbImage>,
    camera: &Camera,
    shelf: &Shelf,
    params: &SegmentParams,
) -> Segmentation {
    segment_with_walls(depth, colour, camera, shelf, Walls::Given, None, params)
}

/// Whether the frame shows `plane` as a wall of the compartment `shelf`: its surface spans the
/// compartment, and within the image region it covers every pixel is on it or in front of it.
fn seen_as_wall(plane: &Plane, frame: &Organized, shelf: &Shelf, params: &SegmentParams) -> bool {
    let w = frame.width;
    let on: Vec<usize> = (0..frame.points.len())
        .filter(|&i| {
            frame.valid(i) && plane.signed_distance(&frame.points[i]).abs() <= params.plane_distance
        })
        .collect();
    if on.len() < params.planes.min_inliers {
        return false;
    }
    let spread = |mut v: Vec<f32>| -> (f32, f32) {
        let n = v.len();
        let (a, b) = (n / 50, n - 1 - n / 50);
        v.select_nth_unstable_by(a, f32::total_cmp);
        let lo = v[a];
        v.select_nth_unstable_by(b, f32::total_cmp);
        (lo, v[b])
    };
    let extent = [shelf.width as f32, shelf.depth as f32, shelf.height as f32];
    for (k, &span) in extent.iter().enumerate() {
        if plane.normal[k].abs() >= 0.5 {
            continue;
        }
        let (lo, hi) = spread(on.iter().map(|&i| frame.points[i][k]).collect());
        if hi - lo < params.wall_span * span {
            return false;
        }
    }
    let (x0, x1) = spread(on.iter().map(|&i| (i % w) as f32).collect());
    let (y0, y1) = spread(on.iter().map(|&i| (i / w) as f32).collect());
    let (mut gaps, mut area) = (0usize, 0usize);
    for y in y0 as usize..=y1 as usize {
        for x in x0 as usize..=x1 as usize {
            let i = y * w + x;
            area += 1;
            let behind =
                frame.valid(i) && plane.signed_distance(&frame.points[i]) < -params.plane_distance;
            gaps += usize::from(!frame.valid(i) || behind);
        }
    }
    (gaps as f32) <= params.wall_gaps * area as f32
}

/// Segments a depth frame seen by `camera` into objects in `shelf`, its walls trusted as
/// `walls` says; `range_limit` is the farthest depth (metres) the frame's encoding holds, where
/// there is one.
pub fn segment_with_walls(
    depth: &DepthImage,
    colour: Option<&RgbImage>,
    camera: &Camera,
    shelf: &Shelf,
    walls: Walls,
    range_limit: Option<f32>,
    params: &SegmentParams,
) -> Segmentation {
    let mut frame = organize(depth, colour, camera, params);
    frame.range_limit = range_limit;
    let bounds = Bounds::around(shelf, params.margin, params.front_reach);
    // The shelf's planes, found by RANSAC on the down-sampled cloud inside the pass-through box.
    let raw_cloud = cloud::pass_through(&cloud::from_depth(depth, camera), &bounds);
    let voxels = cloud::voxel_down_sample(&raw_cloud.points, params.voxel);
    let expected = shelf_planes(shelf.width as f32, shelf.depth as f32, shelf.height as f32);
    let mut planes = find_shelf_planes(&voxels.centroids, &expected, &params.planes);
    if walls == Walls::Seen {
        planes.retain(|found| seen_as_wall(&found.plane, &frame, shelf, params));
    }

    let cos_plane = params.plane_normal_angle.cos();
    let mut foreground: Vec<bool> = (0..frame.points.len())
        .map(|i| {
            let p = &frame.points[i];
            if !frame.valid(i) || !bounds.contains(p) {
                return false;
            }
            let n = frame.normals[i];
            let mut on_walls = 0;
            let shelf = planes.iter().any(|f| {
                let d = f.plane.signed_distance(p);
                let on_wall = d.abs() <= params.plane_distance;
                on_walls += usize::from(on_wall);
                // Behind a wall is outside the compartment; on it is the wall itself unless the
                // surface there faces another way.
                let wall = d < -params.plane_distance
                    || (on_wall && (n == Vector3::zeros() || n.dot(&f.plane.normal) >= cos_plane));
                // Where two walls meet, a normal is half the one's and half the other's and
                // passes neither wall's test; lying on both, it is the shelf's corner.
                wall || on_walls >= 2
            });
            !shelf
        })
        .collect();

    // A fitted compartment's walls are where the points end; the surface the goods stand in
    // front of may lie nearer, with the cell around the container beyond it.
    let mut first_growth = None;
    if walls == Walls::Seen {
        let grown = region_growing(&frame, &foreground, params);
        let backdrops = backdrop::find(&frame, &grown.0, &grown.1, params);
        if backdrops.is_empty() {
            first_growth = Some(grown);
        } else {
            backdrop::clear(
                &backdrops,
                &frame,
                &grown.0,
                &grown.1,
                &mut foreground,
                params,
            );
            planes.extend(backdrops.iter().map(|b| FoundPlane {
                name: "backdrop",
                plane: b.plane,
                inliers: b.pixels,
            }));
        }
    }

    let (mut labels, faces, face_colours) = match params.method {
        Method::RegionGrowing => {
            let grown = first_growth
                .take()
                .unwrap_or_else(|| region_growing(&frame, &foreground, params));
            match goods_parts(&frame, &grown.1, &grown.2, params) {
                Some(parts) => {
                    frame.parts = Some(parts);
                    region_growing(&frame, &foreground, params)
                }
                None => grown,
            }
        }
        Method::Learned => {
            let focal = camera.intrinsics.fx as f32;
            match learned_labels(depth, focal, &foreground, params.learned_core) {
                Ok(labels) => whole_objects(&frame, labels),
                Err(e) => {
                    tracing::error!("{e}; the frame is segmented by region growing instead");
                    // The whole of region growing, its joins and cuts too, not its first stage.
                    let growing = SegmentParams {
                        method: Method::RegionGrowing,
                        ..*params
                    };
                    return segment_with_walls(
                        depth,
                        colour,
                        camera,
                        shelf,
                        walls,
                        range_limit,
                        &growing,
                    );
                }
            }
        }
        Method::Euclidean => whole_objects(&frame, euclidean(&frame, &foreground, params)),
    };
    absorb_slivers(&mut labels, frame.width, frame.height, params.sliver_width);
    // The network sees a face cut in two by something in front as one object already.
    if params.method != Method::Learned {
        join_occluded(&mut labels, &faces, &face_colours, &frame, params);
    }
    if params.method == Method::RegionGrowing {
        let cut_parts = split_flush_faces(&mut labels, &faces, &frame, params);
        join_cut_parts(&mut labels, &faces, &frame, params, &cut_parts);
        join_small_box_faces(&mut labels, &faces, &frame, params);
    }
    if params.method != Method::Learned {
        join_across_holes(&mut labels, &faces, &face_colours, &frame, params);
    }
    if params.method == Method::RegionGrowing && params.learned_split > 0.0 {
        let focal = camera.intrinsics.fx as f32;
        match learned_labels(depth, focal, &foreground, params.learned_core) {
            Ok(learned) => regroup(
                &mut labels,
                &learned,
                params.min_object,
                params.learned_split,
            ),
            Err(e) => tracing::error!("{e}; region growing's objects are kept as they are"),
        }
    }
    let (w, h) = (frame.width as u32, frame.height as u32);
    let mut masks = relabel(&labels, w, h, params.min_object);
    fill_holes(&mut masks, depth, params.fill_passes);
    let boxes = object_boxes(&masks, &frame, camera, shelf, params);
    Segmentation {
        masks,
        boxes,
        planes,
    }
}

/// Labels of a method that finds whole objects rather than faces: each object is its own one
/// face, with its dominant colour.
fn whole_objects(
    frame: &Organized,
    labels: Vec<u32>,
) -> (Vec<u32>, Vec<u32>, Vec<Option<[f32; 2]>>) {
    let count = labels
        .iter()
        .filter(|&&l| l != NONE)
        .max()
        .map_or(0, |&l| l as usize + 1);
    let colours = frame.dominant_colours(&labels, count);
    (labels.clone(), labels, colours)
}

/// Final ids 1..=n for the labels that cover at least `min_pixels`, left to right by centroid.
fn relabel(labels: &[u32], width: u32, height: u32, min_pixels: usize) -> LabelImage {
    let mut stats: FxHashMap<u32, (usize, f64)> = FxHashMap::default();
    for (i, &l) in labels.iter().enumerate() {
        if l != NONE {
            let e = stats.entry(l).or_default();
            e.0 += 1;
            e.1 += (i % width as usize) as f64;
        }
    }
    let mut kept: Vec<(f64, u32)> = stats
        .into_iter()
        .filter(|(_, (n, _))| *n >= min_pixels)
        .map(|(l, (n, sx))| (sx / n as f64, l))
        .collect();
    kept.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    kept.truncate(usize::from(ObjectId::MAX));
    let ids: FxHashMap<u32, ObjectId> = kept
        .iter()
        .enumerate()
        .map(|(k, &(_, l))| (l, (k + 1) as ObjectId))
        .collect();
    LabelImage::from_fn(width, height, |x, y| {
        let l = labels[(y * width + x) as usize];
        Luma([ids.get(&l).copied().unwrap_or(0)])
    })
}

/// Pixels with no return (a sensor's holes at depth edges) take the label that most of their
/// eight neighbours carry, when at least three agree.
fn fill_holes(masks: &mut LabelImage, depth: &DepthImage, passes: usize) {
    let (w, h) = masks.dimensions();
    for _ in 0..passes {
        let before = masks.clone();
        for y in 0..h {
            for x in 0..w {
                if depth.get_pixel(x, y).0[0] > 0.0 || before.get_pixel(x, y).0[0] != 0 {
                    continue;
                }
                let mut votes: [(ObjectId, u8); 8] = [(0, 0); 8];
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (xx, yy) = (i64::from(x) + dx, i64::from(y) + dy);
                        if (dx, dy) == (0, 0)
                            || xx < 0
                            || yy < 0
                            || xx >= i64::from(w)
                            || yy >= i64::from(h)
                        {
                            continue;
                        }
                        let id = before.get_pixel(xx as u32, yy as u32).0[0];
                        if id == 0 {
                            continue;
                        }
                        if let Some(v) = votes.iter_mut().find(|v| v.0 == id || v.1 == 0) {
                            v.0 = id;
                            v.1 += 1;
                        }
                    }
                }
                if let Some(&(id, n)) = votes.iter().max_by_key(|v| (v.1, std::cmp::Reverse(v.0)))
                    && n >= 3
                {
                    masks.put_pixel(x, y, Luma([id]));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Packaging, SensorModel, render_noisy, render_sensor};
    use crate::scene::rotation_from_euler_xyz_degrees;
    use nalgebra::Point3;

    fn scene_of(
        boxes: &[(ObjectId, [f64; 3], [f64; 3])],
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let turned: Vec<_> = boxes.iter().map(|&(id, c, s)| (id, c, s, 0.0)).collect();
        turned_scene_of(&turned, 320, 240)
    }

    /// Boxes (id, centre, size, turn about the vertical in degrees), seen by the default camera
    /// at `width` x `height` with Kinect-class noise.
    fn turned_scene_of(
        boxes: &[(ObjectId, [f64; 3], [f64; 3], f64)],
        width: u32,
        height: u32,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let posed: Vec<_> = boxes
            .iter()
            .map(|&(id, c, s, turn)| (id, c, s, [0.0, 0.0, turn]))
            .collect();
        posed_scene_of(&posed, width, height)
    }

    /// The same with each box's rotation in full, unsettled.
    fn posed_scene_of(
        boxes: &[crate::testing::TurnedBox],
        width: u32,
        height: u32,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        posed_scene_with_noise(boxes, width, height, 3)
    }

    /// The same under the sensor noise drawn from `noise_seed`.
    fn posed_scene_with_noise(
        boxes: &[crate::testing::TurnedBox],
        width: u32,
        height: u32,
        noise_seed: u64,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let (camera, shelf, view) =
            posed_rendering(boxes, width, height, noise_seed, Packaging::Plain);
        (camera, shelf, view.depth, view.masks)
    }

    /// Boxes (centres, sizes, Euler angles) in the default shelf and camera, rendered with
    /// the Kinect-class noise drawn from `noise_seed`, the goods packaged as `packaging`.
    fn posed_rendering(
        boxes: &[crate::testing::TurnedBox],
        width: u32,
        height: u32,
        noise_seed: u64,
        packaging: Packaging,
    ) -> (Camera, Shelf, crate::render::Rendering) {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, width, height);
        let boxes: Vec<(ObjectId, OrientedBox)> = boxes
            .iter()
            .map(|&(id, c, s, angles)| {
                (
                    id,
                    OrientedBox::new(
                        Point3::from(c),
                        Vector3::from(s),
                        rotation_from_euler_xyz_degrees(angles),
                    ),
                )
            })
            .collect();
        let noise = SensorModel::kinect(noise_seed);
        let view = render_sensor(&camera, &shelf, &boxes, Some(&noise), packaging);
        (camera, shelf, view)
    }

    /// Scene `scene` of seed `seed` of `cairn eval-segmentation`, as it scores it: its boxes
    /// at 640 x 480, the noise drawn from the scene's seed, depth in whole millimetres, and
    /// only the objects it counts.
    fn evaluation_scene_of(
        boxes: &[crate::testing::TurnedBox],
        seed: u64,
        scene: u64,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        evaluation_scene_in_colour_of(boxes, seed, scene, Packaging::Plain).0
    }

    fn found(
        scene: &(Camera, Shelf, DepthImage, LabelImage),
        params: &SegmentParams,
    ) -> super::super::evaluate::MaskScores {
        let (camera, shelf, depth, truth) = scene;
        let seg = segment(depth, None, camera, shelf, params);
        super::super::evaluate::match_masks(truth, &seg.masks)
    }

    /// [`evaluation_scene_of`] with the colour image the evaluation renders for it, the goods
    /// packaged as `packaging`.
    fn evaluation_scene_in_colour_of(
        boxes: &[crate::testing::TurnedBox],
        seed: u64,
        scene: u64,
        packaging: Packaging,
    ) -> ((Camera, Shelf, DepthImage, LabelImage), RgbImage) {
        use super::super::evaluate::{as_imported, evaluation_scene_seed, visible_truth};
        let noise_seed = evaluation_scene_seed(seed, scene);
        let (camera, shelf, view) = posed_rendering(boxes, 640, 480, noise_seed, packaging);
        let depth = as_imported(&view.depth);
        // As the evaluation does, objects hidden all but a few pixels are not counted.
        let truth = visible_truth(&view.masks, &depth, SegmentParams::default().min_object);
        ((camera, shelf, depth, truth), view.rgb)
    }

    fn found_in_colour(
        (scene, colour): &((Camera, Shelf, DepthImage, LabelImage), RgbImage),
        params: &SegmentParams,
    ) -> super::super::evaluate::MaskScores {
        let (camera, shelf, depth, truth) = scene;
        let seg = segment(depth, Some(colour), camera, shelf, params);
        super::super::evaluate::match_masks(truth, &seg.masks)
    }

    #[test]
    fn a_box_resting_on_a_turned_box_stays_apart() {
        // Their fronts turn different ways, so the centroid test alone calls the edge between
        // them convex; their border runs along the lower box's top edge, not along the
        // vertical line where the two front planes cross.
        let scene = turned_scene_of(
            &[
                (1, [0.16, 0.12, 0.04], [0.10, 0.10, 0.08], 30.0),
                (2, [0.16, 0.12, 0.11], [0.14, 0.07, 0.06], -30.0),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
        // The fronts also meet at 60 degrees, which the oblique test refuses on its own.
        let blind = SegmentParams {
            edge_alignment: 0.0,
            oblique: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &blind).predicted,
            1,
            "the case the test is about"
        );
    }

    #[test]
    fn a_long_box_seen_from_above_is_one_object_however_its_edge_is_rounded() {
        // Normals taken over wider differences (or smoother depth) round the edge between its
        // top and its front into a band of in-between normals, long enough to be a patch of its
        // own; the band must not keep the faces apart.
        let scene = turned_scene_of(
            &[(1, [0.165, 0.08, 0.02], [0.28, 0.12, 0.04], 0.0)],
            640,
            480,
        );
        for normal_radius in [1, 2] {
            let params = SegmentParams {
                normal_radius,
                ..SegmentParams::default()
            };
            let scores = found(&scene, &params);
            assert_eq!(
                scores.predicted, 1,
                "normal_radius {normal_radius}: {scores:?}"
            );
            assert!(
                scores.mean_iou() > 0.9,
                "normal_radius {normal_radius}: {scores:?}"
            );
        }
    }

    /// A box whose face the other box cuts in two, seen from the camera: found as two objects,
    /// and as three with the occlusion step off.
    fn assert_cut_face_joins(cut: ([f64; 3], [f64; 3]), cutter: ([f64; 3], [f64; 3])) {
        assert_cut_box_joins((cut.0, cut.1, 0.0), cutter);
    }

    /// The same for a box turned by some degrees about the vertical.
    fn assert_cut_box_joins(cut: ([f64; 3], [f64; 3], f64), cutter: ([f64; 3], [f64; 3])) {
        let scene = turned_scene_of(
            &[(1, cut.0, cut.1, cut.2), (2, cutter.0, cutter.1, 0.0)],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
        let off = SegmentParams {
            occluded_distance: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &off).predicted,
            3,
            "the case the test is about"
        );
    }

    #[test]
    fn a_face_cut_in_two_by_a_box_in_front_is_one_object() {
        // The box in front is taller than the one behind, which shows left and right of it.
        assert_cut_face_joins(
            ([0.165, 0.20, 0.04], [0.26, 0.06, 0.08]),
            ([0.165, 0.06, 0.07], [0.06, 0.06, 0.14]),
        );
    }

    #[test]
    fn a_front_cut_in_two_below_a_top_seen_whole_is_one_object() {
        // The box in front hides the middle of the back box's front but not its top, which
        // borders both pieces of the front. Region growing joins both to the top, as they lie
        // in one plane; with the occlusion step off, that exception is off too.
        assert_cut_face_joins(
            ([0.165, 0.20, 0.04], [0.26, 0.10, 0.08]),
            ([0.165, 0.06, 0.045], [0.06, 0.06, 0.09]),
        );
    }

    #[test]
    fn region_growing_takes_both_pieces_of_a_front_below_one_top() {
        // As above, with the occlusion step unable to join anything: the top's convex edges
        // with both pieces join them, as the pieces lie in one plane.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.20, 0.04], [0.26, 0.10, 0.08], 0.0),
                (2, [0.165, 0.06, 0.045], [0.06, 0.06, 0.09], 0.0),
            ],
            640,
            480,
        );
        let no_occlusion_joins = SegmentParams {
            occluded_stray: -1.0,
            ..SegmentParams::default()
        };
        let scores = found(&scene, &no_occlusion_joins);
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn a_top_cut_in_two_by_a_box_standing_on_it_is_one_object() {
        // The box standing on the long one's top hides the top's middle; the top's two pieces
        // are parallel, so region growing gives the second its own object. The standing box
        // rises from the top's own plane: only along the line of sight does it stand in front
        // of the top.
        assert_cut_face_joins(
            ([0.165, 0.15, 0.025], [0.26, 0.10, 0.05]),
            ([0.165, 0.12, 0.11], [0.06, 0.05, 0.12]),
        );
    }

    #[test]
    fn a_box_whose_edge_is_hidden_by_a_post_in_front_is_one_object() {
        // Turned by 45 degrees, the box shows two fronts square to each other; the post hides
        // where they meet, and both rise above the camera, which sees no top to join them.
        assert_cut_box_joins(
            ([0.165, 0.18, 0.10], [0.10, 0.10, 0.20], 45.0),
            ([0.165, 0.05, 0.11], [0.04, 0.04, 0.22]),
        );
    }

    #[test]
    fn a_box_whose_top_shows_left_of_a_leaning_box_and_its_front_right_of_it_is_one_object() {
        // The box leaning across the low box's front hides its top on the right and its front
        // on the left, so what shows of the two faces reaches along no common stretch of their
        // shared edge; each still comes up to the other's plane. A cube at the right end.
        let scene = posed_scene_of(
            &[
                (1, [0.157, 0.156, 0.0225], [0.15, 0.10, 0.045], [0.0; 3]),
                (2, [0.195, 0.0625, 0.035], [0.07, 0.07, 0.07], [0.0; 3]),
                (
                    3,
                    [0.115, 0.0655, 0.043],
                    [0.09, 0.06, 0.035],
                    [0.0, -42.5, 0.0],
                ),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 3, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
        let unmet = SegmentParams {
            occluded_reach: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &unmet).predicted,
            4,
            "the case the test is about"
        );
    }

    #[test]
    fn boxes_of_one_height_under_a_third_stay_apart() {
        // The tall box standing across both hides where their tops meet, and their tops lie
        // in one plane; but the right one stands 30 mm further back, and one box has one front.
        let scene = turned_scene_of(
            &[
                (1, [0.11, 0.13, 0.03], [0.10, 0.10, 0.06], 0.0),
                (2, [0.215, 0.16, 0.03], [0.10, 0.10, 0.06], 0.0),
                (3, [0.165, 0.10, 0.12], [0.06, 0.05, 0.12], 0.0),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 3, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
    }

    #[test]
    fn boxes_of_two_heights_behind_one_box_stay_apart() {
        // Flush side by side at the back, their fronts in one plane; the box in front hides
        // where they meet. The taller one's top stands above the other's, with the wall behind.
        let scene = turned_scene_of(
            &[
                (1, [0.105, 0.20, 0.04], [0.12, 0.06, 0.08], 0.0),
                (2, [0.225, 0.20, 0.055], [0.12, 0.06, 0.11], 0.0),
                (3, [0.165, 0.06, 0.07], [0.06, 0.06, 0.14], 0.0),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 3, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
    }

    #[test]
    fn goods_overhanging_the_front_edge_are_kept() {
        // 40 mm of the box stands out of the compartment's open front.
        let scene = turned_scene_of(
            &[(1, [0.165, 0.01, 0.05], [0.12, 0.10, 0.10], 0.0)],
            320,
            240,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 1, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
        let shut = SegmentParams {
            front_reach: 0.0,
            ..SegmentParams::default()
        };
        assert!(
            found(&scene, &shut).mean_iou() < 0.5,
            "the front face is what overhangs"
        );
    }

    #[test]
    fn parameters_are_set_by_name_in_millimetres_and_degrees() {
        let mut p = SegmentParams::default();
        p.set("continuity", "3").unwrap();
        p.set("smoothness", "15").unwrap();
        p.set("planes.min_inliers", "150").unwrap();
        p.set("method", "euclidean").unwrap();
        assert!((p.continuity - 0.003).abs() < 1e-7);
        assert!((p.smoothness - 15f32.to_radians()).abs() < 1e-7);
        assert_eq!(p.planes.min_inliers, 150);
        assert_eq!(p.method, Method::Euclidean);
        let err = p.set("smoothnes", "15").unwrap_err();
        assert!(
            err.contains("no segmentation parameter 'smoothnes'"),
            "{err}"
        );
        let err = p.set("min_patch", "2.5").unwrap_err();
        assert!(
            err.contains("min_patch") && err.contains("whole number"),
            "{err}"
        );
        assert!(p.set("voxel", "-4").unwrap_err().contains("voxel"));
        assert!(p.set("voxel", "NaN").is_err());
    }

    mod parameters_at_their_limits {
        use super::*;
        use proptest::prelude::*;

        /// A small frame in colour with printed goods, so that every step (colour included)
        /// runs on it, fast enough for hundreds of segmentations.
        fn frame() -> &'static (Camera, Shelf, DepthImage, RgbImage) {
            static FRAME: std::sync::OnceLock<(Camera, Shelf, DepthImage, RgbImage)> =
                std::sync::OnceLock::new();
            FRAME.get_or_init(|| {
                let boxes = [
                    (1, [0.11, 0.13, 0.03], [0.10, 0.10, 0.06], [0.0, 0.0, 0.0]),
                    (2, [0.22, 0.16, 0.05], [0.10, 0.08, 0.10], [0.0, 0.0, 12.0]),
                    (3, [0.16, 0.12, 0.09], [0.06, 0.05, 0.05], [0.0, 0.0, 0.0]),
                ];
                let (camera, shelf, view) =
                    posed_rendering(&boxes, 160, 120, 5, Packaging::Printed);
                (camera, shelf, view.depth, view.rgb)
            })
        }

        /// Segments the frame with `params` in both methods; checks what any run must give.
        fn runs_with(params: &SegmentParams) {
            let (camera, shelf, depth, rgb) = frame();
            for method in [Method::RegionGrowing, Method::Euclidean] {
                let p = SegmentParams { method, ..*params };
                let seg = segment(depth, Some(rgb), camera, shelf, &p);
                assert_eq!(seg.masks.dimensions(), depth.dimensions());
                assert_eq!(
                    seg.boxes.len(),
                    seg.masks
                        .pixels()
                        .map(|l| l.0[0])
                        .filter(|&l| l != 0)
                        .collect::<std::collections::BTreeSet<_>>()
                        .len(),
                    "one box per mask"
                );
            }
        }

        #[test]
        fn every_parameter_at_both_ends_of_its_range_segments_and_past_them_is_refused() {
            for name in SegmentParams::NAMES {
                let range = SegmentParams::range(name).unwrap();
                for v in [range.min, range.max] {
                    let mut p = SegmentParams::default();
                    p.set(name, &v.to_string())
                        .unwrap_or_else(|e| panic!("{e}"));
                    runs_with(&p);
                }
                let below = if range.unit == ParamUnit::Count {
                    range.min - 1.0
                } else {
                    range.min - 1e-3
                };
                for v in [below, range.max * 1.01 + 1.0] {
                    let mut p = SegmentParams::default();
                    let err = p.set(name, &v.to_string()).unwrap_err();
                    assert!(err.starts_with(&format!("{name}: ")), "{err}");
                    assert_eq!(
                        p,
                        SegmentParams::default(),
                        "a refused value changes nothing"
                    );
                }
            }
        }

        fn any_value() -> impl Strategy<Value = String> {
            prop_oneof![
                Just("0".to_string()),
                Just("-1".to_string()),
                Just("NaN".to_string()),
                Just("inf".to_string()),
                Just("-inf".to_string()),
                Just("1e30".to_string()),
                Just("18446744073709551616".to_string()),
                Just(String::new()),
                any::<f64>().prop_map(|v| v.to_string()),
                (-10.0f64..2000.0).prop_map(|v| v.to_string()),
                (0u64..5000).prop_map(|v| v.to_string()),
                "\\PC{0,6}",
            ]
        }

        proptest! {
            #![proptest_config(ProptestConfig { cases: 160, failure_persistence: None, ..ProptestConfig::default() })]

            #[test]
            fn any_value_of_any_parameter_is_refused_by_name_or_segments(
                which in 0..SegmentParams::NAMES.len(),
                value in any_value(),
            ) {
                let name = SegmentParams::NAMES[which];
                let mut p = SegmentParams::default();
                match p.set(name, &value) {
                    Err(err) => {
                        prop_assert!(err.starts_with(&format!("{name}: ")), "{}", err);
                        prop_assert_eq!(p, SegmentParams::default());
                    }
                    Ok(()) => runs_with(&p),
                }
            }
        }
    }

    #[test]
    fn a_box_on_another_is_two_objects_by_both_methods() {
        let (camera, shelf, depth, truth) = scene_of(&[
            (1, [0.16, 0.12, 0.04], [0.16, 0.10, 0.08]),
            (2, [0.15, 0.15, 0.115], [0.10, 0.07, 0.07]),
        ]);
        for method in [Method::RegionGrowing, Method::Euclidean] {
            let params = SegmentParams {
                method,
                ..SegmentParams::default()
            };
            let seg = segment(&depth, None, &camera, &shelf, &params);
            let scores = super::super::evaluate::match_masks(&truth, &seg.masks);
            assert_eq!(scores.predicted, 2, "{method:?}");
            assert!(scores.mean_iou() > 0.85, "{method:?}: {scores:?}");
            assert!(seg.planes.iter().any(|p| p.name == "floor"));
            assert!(seg.planes.iter().any(|p| p.name == "back"));
        }
    }

    #[test]
    fn slivers_join_the_object_they_border_and_objects_stay() {
        // A 20 x 20 face (label 1), a 3 px strip beside it (label 2), and apart from both a
        // second 10 x 10 object (label 3), which is small but solid.
        let (w, h) = (40, 20);
        let mut labels = vec![NONE; w * h];
        for y in 0..20 {
            for x in 0..20 {
                labels[y * w + x] = 1;
            }
            for x in 20..23 {
                labels[y * w + x] = 2;
            }
        }
        for y in 5..15 {
            for x in 28..38 {
                labels[y * w + x] = 3;
            }
        }
        absorb_slivers(&mut labels, w, h, 7);
        assert!(labels[5 * w + 21] == 1, "the strip joins the face");
        assert!(
            labels[10 * w + 30] == 3,
            "a small solid object keeps its label"
        );
        assert!(!labels.contains(&2));
    }

    #[test]
    fn colour_parts_boxes_stacked_flush_that_depth_cannot() {
        // One box on another, fronts and sides flush: one block in depth, two colours.
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let block = |id, z| {
            (
                id,
                OrientedBox::new(
                    Point3::new(0.165, 0.12, z),
                    Vector3::new(0.12, 0.10, 0.06),
                    rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]),
                ),
            )
        };
        let boxes = [block(1, 0.03), block(2, 0.09)];
        let view = render_noisy(&camera, &shelf, &boxes, Some(&SensorModel::kinect(3)));
        let count = |colour: Option<&RgbImage>, colour_jump: f32, colour_split: f32| {
            let params = SegmentParams {
                colour_jump,
                colour_split,
                ..SegmentParams::default()
            };
            let seg = segment(&view.depth, colour, &camera, &shelf, &params);
            super::super::evaluate::match_masks(&view.masks, &seg.masks)
        };
        let split = SegmentParams::default().colour_split;
        let with_colour_jump = count(Some(&view.rgb), 0.04, split);
        assert_eq!(with_colour_jump.predicted, 2, "{with_colour_jump:?}");
        assert!(with_colour_jump.mean_iou() > 0.9, "{with_colour_jump:?}");
        // By default the block is one patch of two colours, each over a rectangle of its own,
        // and region growing runs again with the two kept apart.
        let by_default = count(Some(&view.rgb), 0.0, split);
        assert_eq!(by_default.predicted, 2, "{by_default:?}");
        assert!(by_default.mean_iou() > 0.9, "{by_default:?}");
        assert_eq!(
            count(None, 0.0, split).predicted,
            1,
            "depth alone sees one block"
        );
        assert_eq!(
            count(Some(&view.rgb), 0.0, 0.0).predicted,
            1,
            "judging joins by dominant colour alone never cuts a face"
        );
    }

    #[test]
    fn boxes_side_by_side_with_fronts_a_few_millimetres_apart_are_two_objects() {
        // Two boxes of one size touching side by side, the right one 5 mm further back: under
        // the sensor's noise region growing takes both fronts for one face, and no notch
        // shows beside them.
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let block = |id, x, y| {
            (
                id,
                OrientedBox::new(
                    Point3::new(x, y, 0.05),
                    Vector3::new(0.12, 0.10, 0.10),
                    rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]),
                ),
            )
        };
        let boxes = [block(1, 0.105, 0.12), block(2, 0.225, 0.125)];
        let view = render_noisy(&camera, &shelf, &boxes, Some(&SensorModel::kinect(3)));
        let count = |step_depth: f32| {
            let params = SegmentParams {
                step_depth,
                ..SegmentParams::default()
            };
            let seg = segment(&view.depth, None, &camera, &shelf, &params);
            super::super::evaluate::match_masks(&view.masks, &seg.masks)
        };
        let stepped = count(SegmentParams::default().step_depth);
        assert_eq!(stepped.predicted, 2, "{stepped:?}");
        assert!(stepped.mean_iou() > 0.8, "{stepped:?}");
        assert_eq!(count(0.0).predicted, 1, "one face without the step test");
    }

    #[test]
    fn a_narrow_box_standing_flush_on_a_wide_one_is_two_objects_in_depth_alone() {
        // Fronts in one plane: one smooth face to region growing, shaped like a T upside
        // down. Beside the upper box the camera sees past the plane onto the lower box's top.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.12, 0.04], [0.16, 0.10, 0.08], 0.0),
                (2, [0.165, 0.12, 0.11], [0.07, 0.10, 0.06], 0.0),
            ],
            640,
            480,
        );
        let cut = found(&scene, &SegmentParams::default());
        assert_eq!(cut.predicted, 2, "{cut:?}");
        assert!(cut.mean_iou() > 0.9, "{cut:?}");
        let uncut = SegmentParams {
            notch_share: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &uncut).predicted,
            1,
            "one face without the notch test"
        );
    }

    /// `scene` with the pixels of object `id` whose columns (as a share of the object's width,
    /// left to right) lie in `band` and whose rows lie in `rows` (shares of its height, top
    /// to bottom) left without a return, but for one pixel in every `keep` x `keep` block: a
    /// dark print the sensor barely sees. The truth keeps only the pixels with a return, as
    /// the real frames' masks do.
    fn with_dark_band(
        scene: &(Camera, Shelf, DepthImage, LabelImage),
        id: ObjectId,
        band: (f64, f64),
        rows: (f64, f64),
        keep: u32,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let (camera, shelf, mut depth, mut truth) = scene.clone();
        let pixels: Vec<(u32, u32)> = truth
            .enumerate_pixels()
            .filter(|p| p.2.0[0] == id)
            .map(|(x, y, _)| (x, y))
            .collect();
        let (x0, x1) = pixels
            .iter()
            .fold((u32::MAX, 0), |(lo, hi), p| (lo.min(p.0), hi.max(p.0)));
        let (y0, y1) = pixels
            .iter()
            .fold((u32::MAX, 0), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        let share = |v: u32, lo: u32, hi: u32| f64::from(v - lo) / f64::from((hi - lo).max(1));
        for (x, y) in pixels {
            let across = share(x, x0, x1);
            if (band.0..band.1).contains(&across)
                && (rows.0..rows.1).contains(&share(y, y0, y1))
                && (x % keep != 0 || y % keep != 0)
            {
                depth.put_pixel(x, y, image::Luma([0.0]));
                truth.put_pixel(x, y, image::Luma([0]));
            }
        }
        (camera, shelf, depth, truth)
    }

    /// `scene` with every return more than `reach` metres farther than the nearest cut away,
    /// as an 8-bit encoding over a range does to the shelf behind the goods.
    fn beyond_range(
        scene: &(Camera, Shelf, DepthImage, LabelImage),
        reach: f32,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let mut cut = scene.clone();
        let nearest = cut
            .2
            .pixels()
            .map(|p| p.0[0])
            .filter(|&z| z > 0.0)
            .fold(f32::MAX, f32::min);
        for p in cut.2.pixels_mut() {
            if p.0[0] > nearest + reach {
                p.0[0] = 0.0;
            }
        }
        cut
    }

    #[test]
    fn a_face_whose_dark_print_the_sensor_barely_sees_is_one_object() {
        // A band of dark print down the middle of a box's front leaves two strips with a
        // return in every 6 x 6 pixels between them.
        let scene = turned_scene_of(
            &[(1, [0.165, 0.12, 0.05], [0.24, 0.10, 0.10], 0.0)],
            640,
            480,
        );
        let dark = with_dark_band(&scene, 1, (0.3, 0.75), (0.0, 1.01), 6);
        let joined = found(&dark, &SegmentParams::default());
        assert_eq!(joined.predicted, 1, "{joined:?}");
        assert!(joined.mean_iou() > 0.9, "{joined:?}");
        let off = SegmentParams {
            hole_returns: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&dark, &off).predicted,
            2,
            "the case the test is about"
        );
    }

    #[test]
    fn two_boxes_with_no_return_between_them_stay_apart() {
        // Fronts in one plane, a hand's width apart: the camera sees the shelf's back between
        // them, or, with it cut away, nothing at all.
        let scene = turned_scene_of(
            &[
                (1, [0.09, 0.12, 0.05], [0.10, 0.10, 0.10], 0.0),
                (2, [0.24, 0.12, 0.05], [0.10, 0.10, 0.10], 0.0),
            ],
            640,
            480,
        );
        let cut_away = beyond_range(&scene, 0.12);
        for scene in [&scene, &cut_away] {
            let scores = found(scene, &SegmentParams::default());
            assert_eq!(scores.predicted, 2, "{scores:?}");
        }
    }

    #[test]
    fn a_box_standing_flush_on_another_over_its_own_dark_print_is_two_objects() {
        // The upper box's lower half is dark print: between its light top and the lower box's
        // front, in their one plane, the sensor sees a few returns. The two reach unalike
        // along that band, as a box on a wider one does. The shelf lies beyond the depth's
        // range and the lower box's top is dark too, as a camera level with the boxes would
        // not see it: nothing else between them tells the two apart.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.12, 0.04], [0.22, 0.10, 0.08], 0.0),
                (2, [0.165, 0.12, 0.13], [0.07, 0.10, 0.10], 0.0),
            ],
            640,
            480,
        );
        let dark = with_dark_band(&beyond_range(&scene, 0.12), 2, (0.0, 1.01), (0.45, 1.01), 6);
        let dark = with_dark_band(&dark, 1, (0.0, 1.01), (0.0, 0.3), 6);
        let scores = found(&dark, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.7, "{scores:?}");
        let any_span = SegmentParams {
            hole_span: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&dark, &any_span).predicted,
            1,
            "the case the test is about"
        );
    }

    #[test]
    fn a_box_leaning_on_one_whose_front_is_in_its_plane_is_two_objects() {
        // Fronts in one plane, the right box leaning 19 degrees so that its top corner rests
        // on the left one's side: one smooth face to region growing, with open space either
        // side of the corner where they touch. No cut along one grid parts an upright front
        // from a turned one.
        let scene = posed_scene_of(
            &[
                (1, [0.139, 0.071, 0.075], [0.045, 0.10, 0.15], [0.0; 3]),
                (
                    2,
                    [0.207, 0.071, 0.078],
                    [0.045, 0.10, 0.15],
                    [0.0, -18.9, 0.0],
                ),
            ],
            640,
            480,
        );
        let cut = found(&scene, &SegmentParams::default());
        assert_eq!(cut.predicted, 2, "{cut:?}");
        assert!(cut.mean_iou() > 0.9, "{cut:?}");
        let no_waist = SegmentParams {
            waist_width: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &no_waist).predicted,
            1,
            "one face without the waist test"
        );
    }

    #[test]
    fn two_cubes_of_one_height_turned_differently_whose_tops_touch_are_two_objects() {
        // The back cube stands turned 55 degrees from the front one, its corner against the
        // front one's top: region growing makes one face of both tops, and each cube's front
        // meets it at a convex edge. Together the fronts would meet at 49 degrees.
        let scene = posed_scene_of(
            &[
                (1, [0.0765, 0.1653, 0.0349], [0.07; 3], [90.0, 0.0, 61.0]),
                (2, [0.0415, 0.0848, 0.0349], [0.07; 3], [-90.0, 0.0, -174.4]),
            ],
            640,
            480,
        );
        let apart = found(&scene, &SegmentParams::default());
        assert_eq!(apart.predicted, 2, "{apart:?}");
        let any_angle = SegmentParams {
            oblique: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &any_angle).predicted,
            1,
            "one object when faces may meet at any angle"
        );
    }

    #[test]
    fn a_leaning_box_whose_side_a_box_in_front_cuts_in_two_is_one_object() {
        // Seed 5, scene 34. A flat box lying across the pile hides the middle of a leaning
        // box's side: the piece above it is small, its normal some 8 degrees off, and by that
        // normal the large piece's centroid lies more than `occluded_distance` from its plane.
        // By the large piece's plane the two are one face, and both join the leaning front.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.23525, 0.22064, 0.022361],
                    [0.15, 0.1, 0.045],
                    [180.0, 0.0, 6.532085],
                ),
                (
                    2,
                    [0.260812, 0.131874, 0.034768],
                    [0.07, 0.07, 0.07],
                    [0.126192, 0.016287, -163.716222],
                ),
                (
                    3,
                    [0.238561, 0.168352, 0.089323],
                    [0.18, 0.12, 0.04],
                    [-179.702968, -0.167947, -113.810057],
                ),
                (
                    4,
                    [0.13157, 0.20244, 0.074736],
                    [0.15, 0.1, 0.045],
                    [-179.991816, 56.258392, 158.093299],
                ),
                (
                    5,
                    [0.163111, 0.021086, 0.017376],
                    [0.09, 0.06, 0.035],
                    [179.9909, -0.00106, -20.529893],
                ),
                (
                    6,
                    [0.274063, 0.139512, 0.139439],
                    [0.12, 0.07, 0.06],
                    [0.218904, -0.220988, -102.343703],
                ),
            ],
            5,
            34,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 6, "{scores:?}");
        let leaning = scores.matches.iter().find(|m| m.truth == 4).expect("box 4");
        assert!(leaning.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_leaning_box_seen_on_both_sides_of_one_in_front_is_one_object() {
        // Seed 5, scene 92. A box leaning across the front of the pile hides the middle of one
        // leaning behind it; the faces above and below it touch only through the holes that
        // the depth has along its edge, which once counted as a gap between two boxes.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.091967, 0.114483, 0.029868],
                    [0.12, 0.07, 0.06],
                    [0.0, 0.0, 132.557453],
                ),
                (
                    2,
                    [0.12276, 0.213704, 0.029809],
                    [0.09, 0.06, 0.035],
                    [-90.147308, 0.046158, -54.467633],
                ),
                (
                    3,
                    [0.18312, 0.17097, 0.066704],
                    [0.15, 0.1, 0.045],
                    [0.051811, 41.865766, -44.979377],
                ),
                (
                    4,
                    [0.236358, 0.077663, 0.055829],
                    [0.15, 0.1, 0.045],
                    [-179.971184, -28.930176, 134.868951],
                ),
            ],
            5,
            92,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 4, "{scores:?}");
        let hidden = scores.matches.iter().find(|m| m.truth == 3).expect("box 3");
        assert!(hidden.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_leaning_box_whose_front_shows_beside_its_own_edge_band_is_one_object() {
        // Seed 3, scene 118. A box leaning 42 degrees hides the middle of a long box leaning
        // behind it. Along the long box's upper edge, smoothing gives a band of its front's
        // pixels to its top, and that band lay inside the outline of the front's two pieces as
        // something that was neither them nor in front of them.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.093964, 0.199197, 0.029868],
                    [0.12, 0.07, 0.06],
                    [179.99642, -0.001308, 127.913244],
                ),
                (
                    2,
                    [0.163418, 0.232517, 0.106191],
                    [0.18, 0.12, 0.04],
                    [-59.631205, -42.270248, 179.984784],
                ),
                (
                    3,
                    [0.114623, 0.06133, 0.029876],
                    [0.09, 0.06, 0.035],
                    [-89.999916, 0.000011, -62.698253],
                ),
                (
                    4,
                    [0.242315, 0.204453, 0.088782],
                    [0.15, 0.1, 0.045],
                    [-120.946046, -37.618384, 43.898175],
                ),
            ],
            3,
            118,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let hidden = scores.matches.iter().find(|m| m.truth == 2).expect("box 2");
        assert!(hidden.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_front_seen_as_a_strip_below_its_top_is_one_object_with_it() {
        // Seed 1, scene 163. A box behind a lower one shows its top and, above the lower box,
        // a strip of its front 1 cm tall. The strip has no pixel deep inside it, and its
        // centroid lies a little above the top's plane as that plane is fitted, so the
        // convex-edge test kept it apart as an object of its own.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.121472, 0.172896, 0.034875],
                    [0.07, 0.07, 0.07],
                    [0.000007, 0.00001, 111.895707],
                ),
                (
                    2,
                    [0.052495, 0.139669, 0.074887],
                    [0.15, 0.1, 0.045],
                    [40.653611, 89.999992, -117.973228],
                ),
                (
                    3,
                    [0.121424, 0.253802, 0.029876],
                    [0.09, 0.06, 0.035],
                    [-89.99984, 0.0, 11.497953],
                ),
                (
                    4,
                    [0.237415, 0.11078, 0.029868],
                    [0.12, 0.07, 0.06],
                    [0.000078, -0.000035, 149.583121],
                ),
                (
                    5,
                    [0.231404, 0.224659, 0.029868],
                    [0.12, 0.07, 0.06],
                    [179.999979, -0.000045, -176.897658],
                ),
            ],
            1,
            163,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let behind = scores.matches.iter().find(|m| m.truth == 5).expect("box 5");
        assert!(behind.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_box_behind_a_cube_whose_front_turns_a_dozen_degrees_from_the_cubes_is_apart() {
        // Seed 2, scene 153. A small box lies behind a cube, its front 12 to 13 degrees from
        // the cube's and bordering it. Their convexity came out just above 0, a sign that noise
        // sets for faces so near parallel, and the box joined the cube.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.139446, 0.145916, 0.019807],
                    [0.180000, 0.120000, 0.040000],
                    [-179.993570, 0.008566, 32.589778],
                ),
                (
                    2,
                    [0.223548, 0.081179, 0.017364],
                    [0.090000, 0.060000, 0.035000],
                    [179.999997, 0.000010, 23.594444],
                ),
                (
                    3,
                    [0.195724, 0.212956, 0.057143],
                    [0.090000, 0.060000, 0.035000],
                    [179.891713, 0.019060, 177.227637],
                ),
                (
                    4,
                    [0.086727, 0.236462, 0.059892],
                    [0.120000, 0.070000, 0.060000],
                    [-137.656189, -89.960474, 147.763891],
                ),
                (
                    5,
                    [0.052152, 0.034138, 0.034882],
                    [0.070000, 0.070000, 0.070000],
                    [-36.858068, 89.991019, -89.984270],
                ),
                (
                    6,
                    [0.091629, 0.126684, 0.074691],
                    [0.070000, 0.070000, 0.070000],
                    [-89.988749, -0.012666, 147.583292],
                ),
                (
                    7,
                    [0.212121, 0.131160, 0.074664],
                    [0.070000, 0.070000, 0.070000],
                    [179.991733, -0.038346, 150.712875],
                ),
                (
                    8,
                    [0.138984, 0.198954, 0.103682],
                    [0.090000, 0.060000, 0.035000],
                    [93.510884, 1.285722, -108.374502],
                ),
            ],
            2,
            153,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let behind = scores.matches.iter().find(|m| m.truth == 8).expect("box 8");
        assert!(behind.iou > 0.8, "{scores:?}");
    }

    #[test]
    fn with_the_crease_test_a_tilted_cube_meeting_a_box_at_a_shallow_crease_is_apart_from_it() {
        // Seed 4, scene 43. A tilted cube stands in front of a box tilted a little otherwise,
        // their fronts touching along a crease too shallow for region growing to stop at. Each
        // front is flat, and no step or notch tells them apart: only the bend between them,
        // which `crease_angle` (off by default) judges.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.097674, 0.157048, 0.019795],
                    [0.180000, 0.120000, 0.040000],
                    [-179.972261, -0.020251, -173.933199],
                ),
                (
                    2,
                    [0.172031, 0.218885, 0.057059],
                    [0.090000, 0.060000, 0.035000],
                    [-179.840754, -0.410379, -118.813068],
                ),
                (
                    3,
                    [0.156632, 0.223726, 0.091892],
                    [0.090000, 0.060000, 0.035000],
                    [0.442891, -0.089920, -174.406246],
                ),
                (
                    4,
                    [0.234060, 0.089064, 0.034871],
                    [0.070000, 0.070000, 0.070000],
                    [-89.996309, 0.001163, 130.689743],
                ),
                (
                    5,
                    [0.284352, 0.170085, 0.034875],
                    [0.070000, 0.070000, 0.070000],
                    [0.000002, -0.000001, -9.982176],
                ),
                (
                    6,
                    [0.191029, 0.137990, 0.092660],
                    [0.070000, 0.070000, 0.070000],
                    [-39.547288, -6.831006, 27.240389],
                ),
                (
                    7,
                    [0.054949, 0.220980, 0.074408],
                    [0.070000, 0.070000, 0.070000],
                    [-108.346656, -16.746992, -34.956839],
                ),
                (
                    8,
                    [0.157189, 0.174512, 0.142471],
                    [0.070000, 0.070000, 0.070000],
                    [-23.661049, -49.835927, 125.519961],
                ),
            ],
            4,
            43,
        );
        let creased = SegmentParams {
            crease_angle: 8f32.to_radians(),
            ..SegmentParams::default()
        };
        let scores = found(&scene, &creased);
        assert!(scores.every_object_apart(), "{scores:?}");
        for id in [6, 8] {
            let found = scores
                .matches
                .iter()
                .find(|m| m.truth == id)
                .expect("both boxes");
            assert!(found.iou > 0.85, "{scores:?}");
        }
    }

    #[test]
    fn a_small_box_whose_faces_meet_across_a_depth_jump_is_found() {
        // Seed 3, scene 137. A bar of soap lies turned on the floor, half behind a tilted box.
        // Its top and front meet at an edge along which depth jumps as at an occluder's, so
        // region growing keeps them apart, and each falls short of `min_object` alone. Joined,
        // they hold more than half of what shows of the soap.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.107119, 0.191626, 0.034861],
                    [0.120000, 0.070000, 0.060000],
                    [89.993266, 0.011994, 72.401514],
                ),
                (
                    2,
                    [0.223160, 0.201907, 0.034864],
                    [0.120000, 0.070000, 0.060000],
                    [-90.001137, -0.003284, 10.216691],
                ),
                (
                    3,
                    [0.154671, 0.234549, 0.104728],
                    [0.070000, 0.070000, 0.070000],
                    [90.050028, -0.005813, -169.991259],
                ),
                (
                    4,
                    [0.271169, 0.062806, 0.017215],
                    [0.090000, 0.060000, 0.035000],
                    [0.052281, 0.183615, -148.291880],
                ),
                (
                    5,
                    [0.220665, 0.043226, 0.052501],
                    [0.180000, 0.120000, 0.040000],
                    [17.446432, -10.335939, -28.887557],
                ),
            ],
            3,
            137,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let soap = scores.matches.iter().find(|m| m.truth == 4).expect("soap");
        assert!(soap.iou > 0.5, "{scores:?}");
    }

    #[test]
    fn a_small_box_whose_faces_meet_the_top_it_stands_on_in_a_hollow_is_found() {
        // Seed 2, scene 114. A cube stands on a tea box's top behind a leaning cereal box that
        // hides all of it but one corner. Each of the corner's faces is too small to be a patch
        // of its own; the tea box's top, which they meet in a hollow, took them in as noise.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.233951, 0.185398, 0.029826],
                    [0.120000, 0.070000, 0.060000],
                    [179.950864, -0.012067, 88.640498],
                ),
                (
                    2,
                    [0.118328, 0.196113, 0.017268],
                    [0.090000, 0.060000, 0.035000],
                    [0.160363, -0.176492, -100.519693],
                ),
                (
                    3,
                    [0.216026, 0.225730, 0.094678],
                    [0.070000, 0.070000, 0.070000],
                    [176.859340, -89.929615, 165.586223],
                ),
                (
                    4,
                    [0.067412, 0.219540, 0.089535],
                    [0.120000, 0.070000, 0.060000],
                    [-79.045159, 60.639313, -11.220960],
                ),
                (
                    5,
                    [0.156830, 0.124022, 0.104724],
                    [0.180000, 0.120000, 0.040000],
                    [89.983484, -42.053838, 17.009225],
                ),
            ],
            2,
            114,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let cube = scores.matches.iter().find(|m| m.truth == 3).expect("cube");
        assert!(cube.iou > 0.5, "{scores:?}");
    }

    #[test]
    fn a_bar_of_soap_seen_in_a_narrow_gap_between_two_boxes_is_found() {
        // Seed 1, scene 118. A bar of soap at the back shows only down a gap 20 px wide between
        // two boxes in front. The pieces its face breaks into meet the box beside the gap in a
        // hollow; kept off it, they must still join one another to make an object.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.263548, 0.223709, 0.034867],
                    [0.070000, 0.070000, 0.070000],
                    [0.052499, 0.065386, 116.170369],
                ),
                (
                    2,
                    [0.191598, 0.169622, 0.049868],
                    [0.150000, 0.100000, 0.045000],
                    [90.022981, -0.002784, -60.935970],
                ),
                (
                    3,
                    [0.211587, 0.215730, 0.124533],
                    [0.120000, 0.070000, 0.060000],
                    [-2.836257, 26.885380, 22.828633],
                ),
                (
                    4,
                    [0.289595, 0.104755, 0.059877],
                    [0.120000, 0.070000, 0.060000],
                    [29.910120, 89.993501, -139.270321],
                ),
                (
                    5,
                    [0.143536, 0.249499, 0.044886],
                    [0.090000, 0.060000, 0.035000],
                    [-172.365766, -89.998445, 113.538565],
                ),
                (
                    6,
                    [0.146916, 0.055608, 0.029874],
                    [0.120000, 0.070000, 0.060000],
                    [-179.991955, 0.004761, 146.452199],
                ),
                (
                    7,
                    [0.280713, 0.151989, 0.153269],
                    [0.070000, 0.070000, 0.070000],
                    [14.113237, 55.122065, -79.194750],
                ),
                (
                    8,
                    [0.072066, 0.176449, 0.061710],
                    [0.120000, 0.070000, 0.060000],
                    [-89.978009, -32.657972, 173.946982],
                ),
            ],
            1,
            118,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let soap = scores.matches.iter().find(|m| m.truth == 5).expect("soap");
        assert!(soap.iou > 0.5, "{scores:?}");
    }

    #[test]
    fn a_strip_of_a_face_seen_down_a_narrow_gap_joins_the_rest_of_the_face() {
        // Seed 2, scene 103. A wide box at the back shows its front above a box in front and
        // down a gap 13 px wide beside that box. The strip in the gap is too narrow for a
        // plane of its own (the normal fitted to it is near square to the face), but its
        // points lie in the plane of the front's larger piece: one face, one object.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.053339, 0.182321, 0.075268],
                    [0.150000, 0.100000, 0.045000],
                    [-36.288041, -89.495443, -90.790468],
                ),
                (
                    2,
                    [0.224820, 0.092779, 0.034854],
                    [0.070000, 0.070000, 0.070000],
                    [90.017076, 0.022588, 64.607818],
                ),
                (
                    3,
                    [0.214856, 0.219465, 0.062424],
                    [0.180000, 0.120000, 0.040000],
                    [63.444588, -0.007743, -10.723308],
                ),
                (
                    4,
                    [0.129849, 0.084820, 0.074884],
                    [0.150000, 0.100000, 0.045000],
                    [-30.888811, -89.994328, -167.960905],
                ),
                (
                    5,
                    [0.145507, 0.197662, 0.099471],
                    [0.180000, 0.120000, 0.040000],
                    [-117.267310, 19.656480, -36.906806],
                ),
                (
                    6,
                    [0.296257, 0.146543, 0.129680],
                    [0.120000, 0.070000, 0.060000],
                    [91.761422, 28.258578, -85.876076],
                ),
            ],
            2,
            103,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let back = scores
            .matches
            .iter()
            .find(|m| m.truth == 3)
            .expect("back box");
        assert!(back.iou > 0.85, "{scores:?}");
    }

    #[test]
    fn the_top_of_a_box_seen_as_a_strip_stays_off_another_top_of_its_height() {
        // Seed 1, scene 13. Two boxes of one height stand apart behind a box in front; the far
        // one's top shows as a strip too narrow for a plane of its own, lying in the near
        // one's top plane. Tops of one height are that common, so a strip is not joined to a
        // top by its points alone.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.218871, 0.160977, 0.029863],
                    [0.120000, 0.070000, 0.060000],
                    [-179.997277, 0.001651, 171.262578],
                ),
                (
                    2,
                    [0.076281, 0.205577, 0.034875],
                    [0.070000, 0.070000, 0.070000],
                    [-0.000004, -0.000029, 58.559222],
                ),
                (
                    3,
                    [0.080367, 0.102976, 0.029862],
                    [0.120000, 0.070000, 0.060000],
                    [0.003304, -0.000727, -179.490438],
                ),
                (
                    4,
                    [0.238453, 0.044434, 0.029881],
                    [0.090000, 0.060000, 0.035000],
                    [89.990816, 0.005180, 60.577222],
                ),
                (
                    5,
                    [0.140497, 0.142018, 0.077239],
                    [0.090000, 0.060000, 0.035000],
                    [0.000429, 0.026155, 130.302025],
                ),
            ],
            1,
            13,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_top_that_meets_its_front_only_across_the_rounded_edge_joins_it() {
        // Seed 2, scene 51. A wide low box at the front: the rounded edge between its top and
        // front is a band of its own that joins the front; the top borders only the band, at
        // an edge too flat to count as convex, and was found as a second box.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.138862, 0.119568, 0.019779],
                    [0.180000, 0.120000, 0.040000],
                    [0.020572, 0.026114, 0.006053],
                ),
                (
                    2,
                    [0.234872, 0.137648, 0.061758],
                    [0.150000, 0.100000, 0.045000],
                    [14.519461, 24.116101, 32.227244],
                ),
                (
                    3,
                    [0.106319, 0.208150, 0.029820],
                    [0.090000, 0.060000, 0.035000],
                    [-90.007786, -0.046043, -9.879474],
                ),
                (
                    4,
                    [0.236488, 0.094098, 0.111573],
                    [0.150000, 0.100000, 0.045000],
                    [-10.108816, 26.232200, -22.375013],
                ),
                (
                    5,
                    [0.255449, 0.234445, 0.091278],
                    [0.120000, 0.070000, 0.060000],
                    [-147.084612, -31.187759, -0.009338],
                ),
                (
                    6,
                    [0.060044, 0.100787, 0.074664],
                    [0.070000, 0.070000, 0.070000],
                    [0.047220, -0.013763, -4.490220],
                ),
                (
                    7,
                    [0.073519, 0.179651, 0.091001],
                    [0.120000, 0.070000, 0.060000],
                    [-54.114449, -4.040626, -4.517787],
                ),
                (
                    8,
                    [0.281550, 0.045648, 0.132592],
                    [0.090000, 0.060000, 0.035000],
                    [0.596942, 27.995680, 0.823708],
                ),
            ],
            2,
            51,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let low_box = scores
            .matches
            .iter()
            .find(|m| m.truth == 1)
            .expect("low box");
        assert!(low_box.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn pieces_of_a_face_seen_in_a_gap_do_not_become_a_box_of_their_own() {
        // Seed 4, scene 35. The lower end of a tall box's front shows in a narrow gap between
        // two boxes in front, in two pieces too small to keep that meet at an angle as a small
        // box's faces do. They lie in the plane of the tall box's face, so they are pieces of
        // it, and joining them would count one box twice.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.270737, 0.045507, 0.045561],
                    [0.070000, 0.070000, 0.070000],
                    [0.003960, 22.391483, 0.015205],
                ),
                (
                    2,
                    [0.207503, 0.040485, 0.045051],
                    [0.035000, 0.060000, 0.090000],
                    [-0.008673, -0.612385, 0.005702],
                ),
                (
                    3,
                    [0.162629, 0.040499, 0.044883],
                    [0.035000, 0.060000, 0.090000],
                    [-0.001076, 0.004827, 0.000290],
                ),
                (
                    4,
                    [0.096059, 0.045498, 0.066728],
                    [0.060000, 0.070000, 0.120000],
                    [0.000146, 31.314101, -0.000403],
                ),
                (
                    5,
                    [0.289306, 0.147646, 0.074885],
                    [0.045000, 0.100000, 0.150000],
                    [-0.000206, 0.008402, -0.000035],
                ),
                (
                    6,
                    [0.226913, 0.157646, 0.091643],
                    [0.040000, 0.120000, 0.180000],
                    [-0.000052, 18.051032, 0.000130],
                ),
            ],
            4,
            35,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn two_faces_of_a_box_that_share_little_of_their_hidden_edge_are_one_object() {
        // Seed 2, scene 99. A box stands turned behind a narrower one, which hides the edge
        // between its two faces: one face shows along most of that edge, the other only at one
        // end of it. They are one box's faces, and the box is one object.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.154877, 0.115814, 0.022355],
                    [0.150000, 0.100000, 0.045000],
                    [-179.994217, 0.000230, 124.591249],
                ),
                (
                    2,
                    [0.083989, 0.223550, 0.029845],
                    [0.120000, 0.070000, 0.060000],
                    [0.148867, 0.060313, 20.927130],
                ),
                (
                    3,
                    [0.075627, 0.086236, 0.074036],
                    [0.120000, 0.070000, 0.060000],
                    [-134.480926, 41.429913, -178.618290],
                ),
                (
                    4,
                    [0.095698, 0.211353, 0.125364],
                    [0.150000, 0.100000, 0.045000],
                    [69.601163, 19.400705, -48.236283],
                ),
                (
                    5,
                    [0.268629, 0.089972, 0.049872],
                    [0.150000, 0.100000, 0.045000],
                    [-90.092057, 0.014356, -85.401697],
                ),
                (
                    6,
                    [0.191961, 0.092316, 0.133199],
                    [0.150000, 0.100000, 0.045000],
                    [-0.051411, -8.610221, -175.463870],
                ),
                (
                    7,
                    [0.264515, 0.220986, 0.074887],
                    [0.150000, 0.100000, 0.045000],
                    [-13.036844, 89.999821, -162.320095],
                ),
                (
                    8,
                    [0.045601, 0.145523, 0.106708],
                    [0.070000, 0.070000, 0.070000],
                    [112.270486, -43.954235, -89.852175],
                ),
            ],
            2,
            99,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_low_box_showing_its_front_beside_goods_in_front_and_its_top_past_them_is_one_object() {
        // Seed 3, scene 174. A lying cracker box stands behind two boxes that hide the left
        // of its front and the near half of its top: its front shows on the right, a strip of
        // its top on the left, and what shows of each ends 2 cm short of the other along their
        // edge. The front comes up to the top's plane; the top, its near edge hidden, stays
        // 5 cm behind the front's.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.088712, 0.200922, 0.022303],
                    [0.150000, 0.100000, 0.045000],
                    [-0.002654, 0.027069, -21.616510],
                ),
                (
                    2,
                    [0.172230, 0.141662, 0.052459],
                    [0.150000, 0.100000, 0.045000],
                    [137.098857, 1.650625, -109.701620],
                ),
                (
                    3,
                    [0.230949, 0.095893, 0.095998],
                    [0.180000, 0.120000, 0.040000],
                    [-173.104955, -10.917388, -123.405225],
                ),
                (
                    4,
                    [0.202554, 0.231810, 0.127748],
                    [0.070000, 0.070000, 0.070000],
                    [47.924793, -48.203470, 49.746028],
                ),
                (
                    5,
                    [0.050311, 0.081742, 0.029868],
                    [0.120000, 0.070000, 0.060000],
                    [179.999987, 0.000006, 82.218426],
                ),
                (
                    6,
                    [0.305168, 0.205575, 0.029876],
                    [0.090000, 0.060000, 0.035000],
                    [-89.999871, 0.000029, -91.549926],
                ),
            ],
            3,
            174,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn square_faces_whose_boxes_other_faces_do_not_fit_them_stay_apart() {
        // Seed 1, scene 99. Two boxes stand behind others, each seen in pieces. A face of the
        // one and a face of the other are square and pass the hidden-edge test, but the first
        // box's other face turns 21 degrees from the second face, neither parallel nor square
        // to it, so the two are no faces of one box and the boxes stay apart.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.215212, 0.105151, 0.034869],
                    [0.070000, 0.070000, 0.070000],
                    [89.890637, -0.100041, -154.813121],
                ),
                (
                    2,
                    [0.167161, 0.219739, 0.031469],
                    [0.090000, 0.060000, 0.035000],
                    [89.976787, 2.083061, 132.820876],
                ),
                (
                    3,
                    [0.100490, 0.116318, 0.059881],
                    [0.120000, 0.070000, 0.060000],
                    [141.019516, -89.983820, -107.005718],
                ),
                (
                    4,
                    [0.138820, 0.170520, 0.059883],
                    [0.120000, 0.070000, 0.060000],
                    [-32.342137, 89.989685, 177.902952],
                ),
                (
                    5,
                    [0.240267, 0.210773, 0.096796],
                    [0.120000, 0.070000, 0.060000],
                    [-87.481633, 48.148496, -95.167799],
                ),
                (
                    6,
                    [0.086283, 0.220446, 0.091608],
                    [0.150000, 0.100000, 0.045000],
                    [-50.432330, -56.344648, -4.095700],
                ),
                (
                    7,
                    [0.144005, 0.126748, 0.137264],
                    [0.090000, 0.060000, 0.035000],
                    [179.966016, -0.016418, -143.911723],
                ),
            ],
            1,
            99,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_band_along_a_box_resting_on_another_goes_to_the_lower_box() {
        // Seed 4, scene 136. A box rests on a lower one, its front 2 mm behind the lower box's
        // front. Along the seam, smoothing bends the lower front's top rows into a band of
        // their own, which once came out as an object of 301 pixels.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.21898, 0.150707, 0.022255],
                    [0.15, 0.1, 0.045],
                    [-0.016368, -0.04822, -0.006961],
                ),
                (
                    2,
                    [0.135645, 0.13847, 0.074483],
                    [0.12, 0.07, 0.06],
                    [-0.129658, 0.02763, 0.000249],
                ),
                (
                    3,
                    [0.175183, 0.155975, 0.126629],
                    [0.15, 0.1, 0.045],
                    [-0.345832, 0.206609, 0.175589],
                ),
                (
                    4,
                    [0.194401, 0.060446, 0.034875],
                    [0.07, 0.07, 0.07],
                    [89.99999, -0.000005, -1.950688],
                ),
                (
                    5,
                    [0.20265, 0.172514, 0.171267],
                    [0.15, 0.1, 0.045],
                    [-0.361589, 0.218912, 0.18235],
                ),
            ],
            4,
            136,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_tipped_box_behind_a_tall_one_is_one_object_around_its_corner() {
        // Seed 5, scene 197. A tall box hides part of a box standing on its corner behind it;
        // the front shows above the tall box and right of it, and the two pieces touch round
        // its top corner only through the holes and mixed points along its edge.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.253791, 0.12849, 0.089886],
                    [0.18, 0.12, 0.04],
                    [171.094636, 89.963404, 156.10004],
                ),
                (
                    2,
                    [0.114668, 0.134533, 0.017123],
                    [0.09, 0.06, 0.035],
                    [-0.170652, -0.069954, -131.52426],
                ),
                (
                    3,
                    [0.14128, 0.040113, 0.046424],
                    [0.07, 0.07, 0.07],
                    [-90.017713, -25.150424, -159.126888],
                ),
                (
                    4,
                    [0.051488, 0.14829, 0.057582],
                    [0.12, 0.07, 0.06],
                    [136.199757, 12.418289, 84.312839],
                ),
                (
                    5,
                    [0.051485, 0.041007, 0.034871],
                    [0.07, 0.07, 0.07],
                    [-179.996134, -0.004276, -85.68372],
                ),
                (
                    6,
                    [0.169636, 0.220627, 0.103083],
                    [0.15, 0.1, 0.045],
                    [134.619721, -77.267219, 17.433916],
                ),
                (
                    7,
                    [0.260972, 0.224801, 0.169942],
                    [0.12, 0.07, 0.06],
                    [-111.918973, -43.235012, -168.401228],
                ),
            ],
            5,
            197,
        );
        let scores = found(&scene, &SegmentParams::default());
        // Box 2 shows fewer than `min_object` pixels: six objects to find.
        assert_eq!(scores.predicted, 6, "{scores:?}");
        let hidden = scores.matches.iter().find(|m| m.truth == 7).expect("box 7");
        assert!(hidden.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_pile_whose_fronts_region_growing_joins_into_a_bent_t_is_five_objects() {
        // A flat box lies across the top of a tipped one; region growing grows the lower front
        // into the upper one's, and their rounded edge leaves the T 3 mm from flat, which the
        // notch test still judges.
        let scene = posed_scene_of(
            &[
                (
                    1,
                    [0.1167, 0.1679, 0.0348],
                    [0.12, 0.07, 0.06],
                    [89.9, 0.0, -123.7],
                ),
                (
                    2,
                    [0.2904, 0.1448, 0.0299],
                    [0.09, 0.06, 0.035],
                    [90.0, 0.0, 116.7],
                ),
                (
                    3,
                    [0.1208, 0.1494, 0.0949],
                    [0.15, 0.10, 0.045],
                    [-174.2, 7.9, 2.5],
                ),
                (
                    4,
                    [0.1764, 0.1485, 0.1704],
                    [0.12, 0.07, 0.06],
                    [-65.7, -80.2, -34.6],
                ),
                (
                    5,
                    [0.2231, 0.1575, 0.2457],
                    [0.18, 0.12, 0.04],
                    [-177.5, 9.5, -19.6],
                ),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 5, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn a_wide_box_keeps_its_top_when_a_box_stands_flush_on_its_end() {
        // Both boxes tipped back so that their tops face the camera. Their fronts are one
        // L-shaped face, which the upper box's top joins first; the lower box's top cannot join
        // it too (an object with two tops), so it waits until the L is cut.
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let tilt = rotation_from_euler_xyz_degrees([25.0, 0.0, 0.0]);
        let lower_centre = Point3::new(0.165, 0.14, 0.06);
        let lower = OrientedBox::new(lower_centre, Vector3::new(0.18, 0.12, 0.04), tilt);
        // Standing on the lower box's top at its right end, its front flush with the lower
        // box's.
        let upper = OrientedBox::new(
            lower_centre + tilt * Vector3::new(0.055, -0.02, 0.045),
            Vector3::new(0.07, 0.08, 0.05),
            tilt,
        );
        let view = render_noisy(
            &camera,
            &shelf,
            &[(1, lower), (2, upper)],
            Some(&SensorModel::kinect(3)),
        );
        let seg = segment(
            &view.depth,
            None,
            &camera,
            &shelf,
            &SegmentParams::default(),
        );
        let found = super::super::evaluate::match_masks(&view.masks, &seg.masks);
        assert_eq!(found.predicted, 2, "{found:?}");
        assert!(found.mean_iou() > 0.9, "{found:?}");
    }

    #[test]
    fn a_face_hidden_in_part_by_a_box_in_front_is_not_cut() {
        // The far box's front shows as an L, like two flush boxes, but where its rectangle is
        // missing the camera sees the nearer box, not past the plane.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.17, 0.06], [0.18, 0.10, 0.12], 0.0),
                (2, [0.215, 0.05, 0.03], [0.08, 0.06, 0.06], 0.0),
            ],
            640,
            480,
        );
        let seen = found(&scene, &SegmentParams::default());
        assert_eq!(seen.predicted, 2, "{seen:?}");
        assert!(seen.mean_iou() > 0.9, "{seen:?}");
    }

    #[test]
    fn flush_boxes_are_cut_where_goods_in_front_hide_half_the_notch() {
        // A wide box lies on a narrower one, their fronts flush; the wide one reaches 3 cm
        // past the other's right end. Low boxes in front hide the lower box's foot and the
        // lower half of the notch, so the open space the cut explains is a small share of the
        // face (a generated scene that the cut once missed).
        let scene = turned_scene_of(
            &[
                (1, [0.101, 0.1415, 0.030], [0.12, 0.07, 0.06], 0.0),
                (2, [0.116, 0.048, 0.0175], [0.09, 0.06, 0.035], 0.0),
                (3, [0.115, 0.155, 0.0825], [0.15, 0.10, 0.045], 0.0),
                (4, [0.2157, 0.0629, 0.0175], [0.09, 0.06, 0.035], 28.6),
            ],
            640,
            480,
        );
        let seen = found(&scene, &SegmentParams::default());
        assert_eq!(seen.predicted, 4, "{seen:?}");
        assert!(seen.mean_iou() > 0.9, "{seen:?}");
    }

    #[test]
    fn a_cube_on_a_cube_turned_against_it_stays_apart() {
        // The upper cube is turned 26 degrees against the lower one. Region growing takes the
        // lower front up the crease between the upper cube's two faces, and that thread's
        // borders with them run along their crease as if all three were faces of one box (a
        // generated scene that was once found as one object).
        let scene = turned_scene_of(
            &[
                (1, [0.0483, 0.1658, 0.0349], [0.07, 0.07, 0.07], 109.17),
                (2, [0.0495, 0.1772, 0.1047], [0.07, 0.07, 0.07], -44.71),
            ],
            640,
            480,
        );
        let seen = found(&scene, &SegmentParams::default());
        assert_eq!(seen.predicted, 2, "{seen:?}");
        assert!(seen.mean_iou() > 0.9, "{seen:?}");
    }

    #[test]
    fn boxes_leaning_alike_with_fronts_in_one_plane_are_cut_along_their_seam() {
        // Seed 5, scene 97. Two boxes lean 37 and 32 degrees, their fronts nearly in one
        // plane and together no rectangle. A box lying in front hides their lower corners
        // along a line square to neither; the smallest rectangle around what shows lies
        // along that line, so a grid laid along it had no line on their seam.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.23575, 0.150767, 0.062011],
                    [0.18, 0.12, 0.04],
                    [-82.046534, -0.023706, -6.136445],
                ),
                (
                    2,
                    [0.159249, 0.227252, 0.083076],
                    [0.15, 0.1, 0.045],
                    [171.028746, -36.921421, -179.980585],
                ),
                (
                    3,
                    [0.192279, 0.21368, 0.128241],
                    [0.12, 0.07, 0.06],
                    [-111.923995, -31.723411, -157.319592],
                ),
            ],
            5,
            97,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn a_turned_box_beside_open_space_that_no_cut_explains_is_one_object() {
        // Seed 2, scene 86. A long box lies turned 57 degrees about its length; the camera
        // sees past it on one side, along its whole front. Cut anywhere, one part's rectangle
        // stops a cell short of the other's, and the open strip beside it once counted as a
        // notch, though it lies outside the rectangle around both parts.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.166741, 0.050285, 0.02984],
                    [0.12, 0.07, 0.06],
                    [-0.013931, -0.030639, -0.179208],
                ),
                (
                    2,
                    [0.102257, 0.108427, 0.060959],
                    [0.18, 0.12, 0.04],
                    [-56.568961, 0.002493, 0.547542],
                ),
                (
                    3,
                    [0.274135, 0.124519, 0.034875],
                    [0.07, 0.07, 0.07],
                    [0.0; 3],
                ),
                (
                    4,
                    [0.17087, 0.17605, 0.033285],
                    [0.09, 0.06, 0.035],
                    [-74.470761, -0.166962, -0.237236],
                ),
                (
                    5,
                    [0.143493, 0.166577, 0.097267],
                    [0.18, 0.12, 0.04],
                    [-25.384924, -0.107507, 0.237349],
                ),
                (
                    6,
                    [0.180633, 0.250005, 0.034854],
                    [0.12, 0.07, 0.06],
                    [-90.139609, -0.066159, 0.104247],
                ),
                (
                    7,
                    [0.103966, 0.249925, 0.127276],
                    [0.18, 0.12, 0.04],
                    [-90.167106, -17.67223, -0.257881],
                ),
            ],
            2,
            86,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    /// Objects found in `boxes` rendered with noise, with colour (`colour_jump` 0.04) and
    /// without it.
    fn counted_with_and_without_colour(
        boxes: &[(ObjectId, [f64; 3], [f64; 3])],
    ) -> (
        super::super::evaluate::MaskScores,
        super::super::evaluate::MaskScores,
    ) {
        let boxes: Vec<(ObjectId, OrientedBox)> = boxes
            .iter()
            .map(|&(id, c, s)| {
                let upright = rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]);
                (
                    id,
                    OrientedBox::new(Point3::from(c), Vector3::from(s), upright),
                )
            })
            .collect();
        counted_with_and_without_colour_of(&boxes)
    }

    /// The same for boxes turned any way.
    fn counted_with_and_without_colour_of(
        boxes: &[(ObjectId, OrientedBox)],
    ) -> (
        super::super::evaluate::MaskScores,
        super::super::evaluate::MaskScores,
    ) {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let view = render_noisy(&camera, &shelf, boxes, Some(&SensorModel::kinect(3)));
        let count = |colour: Option<&RgbImage>| {
            let params = SegmentParams {
                colour_jump: 0.04,
                ..SegmentParams::default()
            };
            let seg = segment(&view.depth, colour, &camera, &shelf, &params);
            super::super::evaluate::match_masks(&view.masks, &seg.masks)
        };
        (count(Some(&view.rgb)), count(None))
    }

    #[test]
    fn colour_keeps_apart_boxes_flush_behind_one_box() {
        // Two boxes of one size side by side, fronts flush, a taller box in front hiding where
        // they meet: one face cut in two for depth, two colours for the camera.
        let (with_colour, depth_only) = counted_with_and_without_colour(&[
            (1, [0.115, 0.20, 0.04], [0.10, 0.10, 0.08]),
            (2, [0.215, 0.20, 0.04], [0.10, 0.10, 0.08]),
            (3, [0.165, 0.06, 0.07], [0.06, 0.06, 0.14]),
        ]);
        assert_eq!(with_colour.predicted, 3, "{with_colour:?}");
        assert!(with_colour.mean_iou() > 0.9, "{with_colour:?}");
        assert_eq!(depth_only.predicted, 2, "the case the test is about");
    }

    #[test]
    fn a_band_printed_along_a_face_edge_is_not_cut_off_as_goods_of_its_own() {
        // Seed 1, scene 39, printed: a face whose print has a band along one edge shows two
        // colours, each over a convex part of it, as two boxes standing flush would. The band
        // is narrower than any part of a face cut by depth, so the face stays whole.
        let scene = evaluation_scene_in_colour_of(
            &[
                (
                    1,
                    [0.160247, 0.147836, 0.022257],
                    [0.150000, 0.100000, 0.045000],
                    [-179.979613, 0.002462, -139.073992],
                ),
                (
                    2,
                    [0.254815, 0.079684, 0.053470],
                    [0.180000, 0.120000, 0.040000],
                    [37.786800, -0.809110, 79.368655],
                ),
                (
                    3,
                    [0.122532, 0.215257, 0.061209],
                    [0.120000, 0.070000, 0.060000],
                    [42.110920, 17.083404, -157.147755],
                ),
                (
                    4,
                    [0.059441, 0.066428, 0.029876],
                    [0.090000, 0.060000, 0.035000],
                    [89.999865, -0.000009, -6.679652],
                ),
                (
                    5,
                    [0.262817, 0.227509, 0.074940],
                    [0.150000, 0.100000, 0.045000],
                    [2.047638, 89.807413, -132.672175],
                ),
                (
                    6,
                    [0.069624, 0.220096, 0.171281],
                    [0.150000, 0.100000, 0.045000],
                    [102.390971, 72.671005, 11.997884],
                ),
                (
                    7,
                    [0.149902, 0.164645, 0.127817],
                    [0.180000, 0.120000, 0.040000],
                    [115.815026, 14.519235, -139.530024],
                ),
            ],
            1,
            39,
            Packaging::Printed,
        );
        let scores = found_in_colour(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 7, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn goods_of_two_colours_that_depth_would_join_stay_apart_by_their_dominant_colours() {
        // Seed 4, scene 22: two boxes of one size lean alike, one on the other, their fronts
        // flush and turned alike; depth joins them into one object. Their faces' dominant
        // colours differ, so no step may join them.
        let scene = evaluation_scene_in_colour_of(
            &[
                (
                    1,
                    [0.190056, 0.094563, 0.019831],
                    [0.180000, 0.120000, 0.040000],
                    [0.007853, -0.015118, -53.210328],
                ),
                (
                    2,
                    [0.210867, 0.122506, 0.069714],
                    [0.090000, 0.060000, 0.035000],
                    [-89.996709, -0.018083, -15.147886],
                ),
                (
                    3,
                    [0.063379, 0.162717, 0.059907],
                    [0.120000, 0.070000, 0.060000],
                    [18.640936, -23.362998, -128.745201],
                ),
                (
                    4,
                    [0.064018, 0.196525, 0.115307],
                    [0.120000, 0.070000, 0.060000],
                    [107.667509, -24.132074, -126.235080],
                ),
                (
                    5,
                    [0.156079, 0.057180, 0.074693],
                    [0.120000, 0.070000, 0.060000],
                    [-89.980827, -0.025573, -20.892348],
                ),
            ],
            4,
            22,
            Packaging::Plain,
        );
        let with_colour = found_in_colour(&scene, &SegmentParams::default());
        assert!(with_colour.every_object_apart(), "{with_colour:?}");
        let without = SegmentParams {
            colour_join: 0.0,
            ..SegmentParams::default()
        };
        let depth_only = found_in_colour(&scene, &without);
        assert!(!depth_only.joined.is_empty(), "the case the test is about");
    }

    #[test]
    fn printed_goods_keep_their_faces_together_when_colours_judge_joins() {
        // Seed 1, scene 46, in printed packaging: each face carries its own band, logo and
        // text. Where a face shows mostly its print, its colour is no box's: it says nothing,
        // and the faces of one box still join (judging a face by a colour that held 60 % of
        // its pixels lost this scene).
        let scene = evaluation_scene_in_colour_of(
            &[
                (
                    1,
                    [0.253788, 0.098196, 0.034875],
                    [0.070000, 0.070000, 0.070000],
                    [0.000000, -0.000003, -0.000004],
                ),
                (
                    2,
                    [0.066327, 0.057372, 0.029815],
                    [0.120000, 0.070000, 0.060000],
                    [-0.003477, 0.018304, 0.000279],
                ),
                (
                    3,
                    [0.071669, 0.138499, 0.029846],
                    [0.120000, 0.070000, 0.060000],
                    [-0.013098, 0.000387, -0.000241],
                ),
                (
                    4,
                    [0.267999, 0.185795, 0.029856],
                    [0.120000, 0.070000, 0.060000],
                    [0.005835, -0.000888, 0.000136],
                ),
                (
                    5,
                    [0.097700, 0.061456, 0.089617],
                    [0.120000, 0.070000, 0.060000],
                    [-0.000595, 0.032469, 0.003824],
                ),
                (
                    6,
                    [0.073294, 0.054807, 0.154492],
                    [0.070000, 0.070000, 0.070000],
                    [0.005991, 0.024618, -0.012285],
                ),
                (
                    7,
                    [0.072867, 0.151424, 0.094707],
                    [0.070000, 0.070000, 0.070000],
                    [-0.027734, 0.000810, -0.003313],
                ),
                (
                    8,
                    [0.263368, 0.175361, 0.077213],
                    [0.090000, 0.060000, 0.035000],
                    [0.012761, -0.001707, 0.006428],
                ),
            ],
            1,
            46,
            Packaging::Printed,
        );
        let scores = found_in_colour(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_narrow_piece_of_a_face_keeps_its_plane_beside_the_top_strip_it_took_in() {
        // A long low box lying on a cube, its front cut by a cube in front of it (which stands
        // on a flat box): left of that cube only a narrow strip of the front shows, and region
        // growing gives it the sliver of top above it. Fitted with those points, the strip's
        // plane turns sideways and the two pieces of the front never meet as one plane.
        let (with_colour, depth_only) = counted_with_and_without_colour(&[
            (1, [0.0792, 0.0795, 0.0223], [0.15, 0.10, 0.045]),
            (2, [0.1467, 0.1750, 0.0348], [0.07, 0.07, 0.07]),
            (3, [0.1616, 0.1631, 0.0896], [0.18, 0.12, 0.04]),
            (4, [0.1368, 0.0582, 0.0797], [0.07, 0.07, 0.07]),
        ]);
        for scores in [with_colour, depth_only] {
            assert_eq!(scores.predicted, 4, "{scores:?}");
            let long_box = scores.matches.iter().find(|m| m.truth == 3);
            assert!(long_box.is_some_and(|m| m.iou > 0.75), "{scores:?}");
        }
    }

    #[test]
    fn a_small_far_piece_of_a_face_joins_in_the_plane_of_the_large_one() {
        // A cereal box standing on its long edge, turned 33 degrees, with a cracker box standing
        // on end in front of it: most of its front shows on one side, a few hundred pixels on
        // the other, 15 cm away. The small piece's own plane is a few degrees off, enough to
        // put the far centroid beyond `occluded_distance` of it; the large piece's plane holds
        // both.
        let boxes = [
            (
                1,
                OrientedBox::new(
                    Point3::new(0.2426, 0.1344, 0.0599),
                    Vector3::new(0.18, 0.12, 0.04),
                    rotation_from_euler_xyz_degrees([89.99, 0.0, -33.15]),
                ),
            ),
            (
                2,
                OrientedBox::new(
                    Point3::new(0.2131, 0.0700, 0.0750),
                    Vector3::new(0.15, 0.10, 0.045),
                    rotation_from_euler_xyz_degrees([-174.66, -89.72, 30.35]),
                ),
            ),
        ];
        let (with_colour, depth_only) = counted_with_and_without_colour_of(&boxes);
        for scores in [with_colour, depth_only] {
            assert_eq!(scores.predicted, 2, "{scores:?}");
            assert!(scores.mean_iou() > 0.9, "{scores:?}");
        }
    }

    #[test]
    fn colour_joins_a_top_and_front_whose_whole_edge_a_leaning_bar_hides() {
        // A low box behind a bar leaning across it: its top shows at one end, its front at the
        // other, and the bar hides all of the edge between them and the top's front part, so
        // the top ends 4 cm short of the front's plane. Depth alone cannot tell them from two
        // boxes' faces; one colour on both says they are one box's.
        let upright = rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]);
        let boxes = [
            (
                1,
                OrientedBox::new(
                    Point3::new(0.165, 0.20, 0.015),
                    Vector3::new(0.18, 0.14, 0.03),
                    upright,
                ),
            ),
            (
                2,
                OrientedBox::new(
                    Point3::new(0.165, 0.07, 0.045),
                    Vector3::new(0.26, 0.02, 0.04),
                    rotation_from_euler_xyz_degrees([0.0, -10.5, 0.0]),
                ),
            ),
        ];
        let (with_colour, depth_only) = counted_with_and_without_colour_of(&boxes);
        assert_eq!(with_colour.predicted, 2, "{with_colour:?}");
        assert!(with_colour.mean_iou() > 0.9, "{with_colour:?}");
        assert_eq!(
            depth_only.predicted, 3,
            "the case the test is about: {depth_only:?}"
        );
    }

    #[test]
    fn colour_keeps_a_thin_panel_beside_a_box_apart() {
        // A panel 4 mm thick stands flush beside a box: its front is a strip a few pixels
        // wide, which depth takes for the box's rim.
        let (with_colour, depth_only) = counted_with_and_without_colour(&[
            (1, [0.14, 0.15, 0.05], [0.10, 0.10, 0.10]),
            (2, [0.192, 0.15, 0.06], [0.004, 0.10, 0.12]),
        ]);
        assert_eq!(with_colour.predicted, 2, "{with_colour:?}");
        assert_eq!(depth_only.predicted, 1, "the case the test is about");
    }

    #[test]
    fn boxes_of_one_height_side_by_side_stay_two() {
        // Touching along x, fronts 3 cm apart, tops level: the tops meet in one plane in depth
        // and the fronts are parallel; neither may join the two boxes into one object.
        let scene = scene_of(&[
            (1, [0.11, 0.10, 0.05], [0.10, 0.10, 0.10]),
            (2, [0.21, 0.13, 0.05], [0.10, 0.10, 0.10]),
        ]);
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
    }
}
