//! The surface the goods stand on or in front of, in a frame whose set-up names no shelf: a
//! tote's floor seen from above, a bin's back wall seen from the front. It is told by how the
//! frame shows it, not by where the points end or by its size alone: a large face, one object
//! by itself, that other surfaces hide in places but that hides nothing itself. A box's front
//! ends at its own edges, with something farther or open space beyond them; a floor or a wall
//! ends only where something nearer stands on it, where another wall rises from it, or where
//! the sensor returned nothing.
//!
//! Once found, the backdrop and everything behind its plane are not goods; where it is a floor
//! seen from above, neither is an object lying mostly outside its outline in the image (a
//! container's walls and rim, the cell around the container).

use nalgebra::{Point2, Point3};
use rustc_hash::FxHashMap;

use super::organize::{NONE, Organized, four_neighbours};
use super::params::SegmentParams;
use super::plane::{Plane, least_squares};
use crate::scene::{convex_hull, in_convex};

/// A surface the frame shows as the one the goods stand in front of.
pub(super) struct Backdrop {
    /// Its plane, the normal facing the camera.
    pub(super) plane: Plane,
    /// The faces it is, as region growing labelled them: the large one, and the faces that
    /// continue it where it curves (a tote's floor rising into its walls).
    faces: Vec<u32>,
    /// The pixels of those faces.
    pub(super) pixels: usize,
    /// Its outline in the image, counter-clockwise: the convex hull of the large face where
    /// it is a floor (facing up) seen from above; empty for a wall, or a floor seen at a
    /// grazing angle, above which the goods standing on it rise out of its outline.
    hull: Vec<Point2<f64>>,
}

/// How a face's outline meets one neighbour (another face, or `NONE` for pixels off the goods).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
struct Tally {
    /// Outline pixels where the neighbour is nearer: it stands in front of the face.
    hidden: usize,
    /// Outline pixels where the face is the nearer surface, or ends in open space.
    ending: usize,
    /// Outline pixels where the face runs on into the neighbour with no jump.
    touching: usize,
}

/// Every face's outline, by neighbour: for each face, the neighbours it borders and how.
struct Outlines(FxHashMap<u32, FxHashMap<u32, Tally>>);

impl Outlines {
    fn of(frame: &Organized, faces: &[u32], params: &SegmentParams) -> Self {
        let (w, h) = (frame.width, frame.height);
        let mut tallies: FxHashMap<u32, FxHashMap<u32, Tally>> = FxHashMap::default();
        for (i, &f) in faces.iter().enumerate() {
            if f == NONE {
                continue;
            }
            for j in four_neighbours(i, w, h) {
                let g = faces[j];
                if g == f {
                    continue;
                }
                let t = tallies.entry(f).or_default().entry(g).or_default();
                if !frame.valid(j) {
                    t.ending += usize::from(ends_in_the_open(frame, i, j));
                } else if frame.continuous(i, j, params) {
                    t.touching += 1;
                } else if (frame.points[j] - frame.eye).norm()
                    < (frame.points[i] - frame.eye).norm()
                {
                    t.hidden += 1;
                } else {
                    t.ending += 1;
                }
            }
        }
        Outlines(tallies)
    }

    /// The neighbours `face` borders, and how.
    fn of_face(&self, face: u32) -> impl Iterator<Item = (u32, &Tally)> {
        self.0
            .get(&face)
            .into_iter()
            .flat_map(|by| by.iter().map(|(&g, t)| (g, t)))
    }

    /// How `face` borders `neighbour`, where it does.
    fn between(&self, face: u32, neighbour: u32) -> Option<&Tally> {
        self.0.get(&face)?.get(&neighbour)
    }

    /// The share of the outline of `face` that tells (hidden or ending) where it ends by
    /// itself; 1 where nothing tells.
    fn ending_share(&self, face: u32) -> f64 {
        let (hidden, ending) = self
            .of_face(face)
            .fold((0, 0), |(h, e), (_, t)| (h + t.hidden, e + t.ending));
        if hidden + ending == 0 {
            return 1.0;
        }
        ending as f64 / (hidden + ending) as f64
    }

    /// Whether `face` continues the surface of the faces `own`: it runs on from them with no
    /// jump along at least half of its outline, and ends by itself on at most `ending` of the
    /// outline that tells. (A box's front standing on a floor meets it along one edge only.)
    fn continues(&self, face: u32, own: &[u32], ending: f64) -> bool {
        let (mut with_own, mut all) = (0, 0);
        for (g, t) in self.of_face(face) {
            all += t.hidden + t.ending + t.touching;
            if own.contains(&g) {
                with_own += t.touching;
            }
        }
        2 * with_own >= all && self.ending_share(face) <= ending
    }
}

/// The backdrops of a frame, largest first, from region growing's first pass: `objects` and
/// `faces` per pixel (`NONE` off the goods). Empty with `backdrop_share` 0.
pub(super) fn find(
    frame: &Organized,
    objects: &[u32],
    faces: &[u32],
    params: &SegmentParams,
) -> Vec<Backdrop> {
    if params.backdrop_share <= 0.0 {
        return Vec::new();
    }
    let count = faces
        .iter()
        .filter(|&&f| f != NONE)
        .max()
        .map_or(0, |&f| f as usize + 1);
    let mut face_pixels = vec![0usize; count];
    let mut object_of = vec![NONE; count];
    let mut object_pixels: Vec<usize> = Vec::new();
    let mut labelled = 0usize;
    for (&f, &o) in faces.iter().zip(objects) {
        if f == NONE {
            continue;
        }
        labelled += 1;
        face_pixels[f as usize] += 1;
        object_of[f as usize] = o;
        if o != NONE {
            let o = o as usize;
            if object_pixels.len() <= o {
                object_pixels.resize(o + 1, 0);
            }
            object_pixels[o] += 1;
        }
    }
    let least = (params.backdrop_share * labelled as f64).ceil() as usize;
    let mut candidates: Vec<u32> = (0..count as u32)
        .filter(|&f| face_pixels[f as usize] >= least.max(params.min_object))
        .collect();
    if candidates.is_empty() {
        return Vec::new();
    }
    candidates.sort_by_key(|&f| std::cmp::Reverse(face_pixels[f as usize]));
    // The cell's floor seen past a tote's rim is as much a backdrop as the tote's floor, but
    // far smaller: a backdrop is one of the frame's largest surfaces.
    let largest = face_pixels[candidates[0] as usize];
    candidates.retain(|&f| 2 * face_pixels[f as usize] >= largest);
    let outlines = Outlines::of(frame, faces, params);
    let mut taken = vec![false; count];
    let mut found = Vec::new();
    for face in candidates {
        let f = face as usize;
        if taken[f] {
            continue;
        }
        // A face joined to others at convex edges is a box's face, not a backdrop.
        let object = object_of[f];
        let alone = object == NONE
            || face_pixels[f] as f64
                >= params.backdrop_alone * object_pixels[object as usize] as f64;
        let share = outlines.ending_share(face);
        tracing::debug!(
            face,
            pixels = face_pixels[f],
            alone,
            share,
            "backdrop candidate"
        );
        if !alone || share > params.backdrop_ending {
            continue;
        }
        let Some((plane, centre)) = plane_facing_camera(frame, faces, face) else {
            continue;
        };
        // The faces that run on from it with no jump along half their outline and hardly end
        // by themselves: where the surface curves, it is still the surface.
        let mut own = vec![face];
        taken[f] = true;
        loop {
            let mut grown: Vec<u32> = own
                .iter()
                .flat_map(|&b| outlines.of_face(b).map(move |(g, _)| (g, b)))
                .filter(|&(g, b)| {
                    g != NONE
                        && !taken[g as usize]
                        && outlines.between(g, b).is_some_and(|t| t.touching > 0)
                })
                .map(|(g, _)| g)
                .filter(|&g| outlines.continues(g, &own, params.backdrop_ending))
                .collect();
            grown.sort_unstable();
            grown.dedup();
            if grown.is_empty() {
                break;
            }
            for g in grown {
                taken[g as usize] = true;
                own.push(g);
            }
        }
        let hull = convex_hull(
            faces
                .iter()
                .enumerate()
                .filter(|&(_, &l)| l == face)
                .map(|(i, _)| Point2::new((i % frame.width) as f64, (i / frame.width) as f64))
                .collect(),
        );
        // A floor shows around the goods standing on it, and what lies outside its outline
        // is the container's walls and the cell beyond; a wall seen behind the goods may show
        // only above them, and its outline says nothing of where they stand.
        let sight = (frame.eye - centre).normalize();
        let floor = f64::from(plane.normal.z) >= params.top_up
            && f64::from(plane.normal.dot(&sight)) >= params.backdrop_steep;
        tracing::debug!(face, faces = own.len(), floor, "backdrop");
        own.sort_unstable();
        found.push(Backdrop {
            plane,
            pixels: own.iter().map(|&g| face_pixels[g as usize]).sum(),
            faces: own,
            hull: if floor { hull } else { Vec::new() },
        });
    }
    found
}

/// Whether pixel `j`, with no return, beside `i` on a face, saw open space: under a range
/// limit, a surface there short of the limit would have returned. Without one, no return may
/// be a dark or shiny surface and tells nothing.
fn ends_in_the_open(frame: &Organized, i: usize, j: usize) -> bool {
    let Some(limit) = frame.range_limit else {
        return false;
    };
    let w = frame.width;
    // The depth `j` would have on `i`'s surface, near enough: `i`'s own, along `j`'s ray.
    let at = frame
        .unproject
        .point((j % w) as f32, (j / w) as f32, 1.0)
        .coords
        - frame.eye.coords;
    let along = (frame.points[i] - frame.eye).norm() / at.norm().max(f32::EPSILON);
    along < limit
}

/// The least-squares plane of a face's points, its normal turned toward the camera, and the
/// points' centroid.
fn plane_facing_camera(
    frame: &Organized,
    faces: &[u32],
    face: u32,
) -> Option<(Plane, Point3<f32>)> {
    let fit = least_squares(
        faces
            .iter()
            .enumerate()
            .filter(move |&(_, &l)| l == face)
            .map(|(i, _)| frame.points[i]),
    )?;
    let centre = fit.mean.cast::<f32>();
    let mut normal = fit.normal.cast::<f32>();
    if normal.dot(&(frame.eye - centre)) < 0.0 {
        normal = -normal;
    }
    let offset = -normal.dot(&centre.coords);
    Some((Plane { normal, offset }, centre))
}

impl Backdrop {
    /// Whether pixel `i`'s point is the backdrop or behind it.
    fn covers(&self, frame: &Organized, faces: &[u32], i: usize, params: &SegmentParams) -> bool {
        self.faces.binary_search(&faces[i]).is_ok()
            || (frame.valid(i)
                && self.plane.signed_distance(&frame.points[i]) < -params.plane_distance)
    }

    fn inside(&self, i: usize, width: usize) -> bool {
        in_convex(
            &self.hull,
            &Point2::new((i % width) as f64, (i / width) as f64),
            1.0,
        )
    }
}

/// Takes off `foreground` the backdrops, what lies behind them, and, where some backdrop is a
/// floor seen from above, each of region growing's first-pass `objects` of which less than
/// `backdrop_inside` lies within such a floor's outline.
pub(super) fn clear(
    backdrops: &[Backdrop],
    frame: &Organized,
    objects: &[u32],
    faces: &[u32],
    foreground: &mut [bool],
    params: &SegmentParams,
) {
    if backdrops.is_empty() {
        return;
    }
    let w = frame.width;
    let count = objects
        .iter()
        .filter(|&&o| o != NONE)
        .max()
        .map_or(0, |&o| o as usize + 1);
    // Pixels of each object, and how many of them lie within an outline.
    let enclosing: Vec<&Backdrop> = backdrops.iter().filter(|b| !b.hull.is_empty()).collect();
    let mut tally = vec![(0usize, 0usize); count];
    for (i, &o) in objects.iter().enumerate() {
        if o == NONE
            || backdrops
                .iter()
                .any(|b| b.faces.binary_search(&faces[i]).is_ok())
        {
            continue;
        }
        let t = &mut tally[o as usize];
        t.0 += 1;
        t.1 += usize::from(enclosing.iter().any(|b| b.inside(i, w)));
    }
    for (i, fg) in foreground.iter_mut().enumerate() {
        if !*fg {
            continue;
        }
        if backdrops.iter().any(|b| b.covers(frame, faces, i, params)) {
            *fg = false;
            continue;
        }
        let o = objects[i];
        if o != NONE && !enclosing.is_empty() {
            let (all, within) = tally[o as usize];
            if (within as f64) < params.backdrop_inside * all as f64 {
                *fg = false;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

    use super::super::evaluate::match_masks;
    use super::super::segment::{Walls, segment_with_walls};
    use super::super::shelf;
    use super::*;
    use crate::render::{Packaging, SensorModel, render_sensor};
    use crate::scene::{Camera, ObjectId, OrientedBox, Shelf};

    /// A bin seen from above, the camera looking straight down at its floor, with goods on the
    /// floor and, past its low front wall, the cell's floor far below (the lowest points of the
    /// frame, where a fitted compartment puts its floor).
    fn bin_from_above() -> (Camera, crate::render::Rendering) {
        let shelf = Shelf::default();
        let mut camera = Camera::default_for(&shelf, 320, 240);
        // Columns are the camera axes in world coordinates: x -> +x, y (down) -> -y, z -> -z.
        let axes = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let rotation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
        let eye = Vector3::new(0.5 * shelf.width, 0.06, 0.2);
        camera.pose = Isometry3::from_parts(Translation3::from(eye), rotation);
        let goods = [
            (1, [0.10, 0.09, 0.02], [0.05, 0.06, 0.04]),
            (2, [0.21, 0.11, 0.025], [0.06, 0.05, 0.05]),
            (3, [0.15, 0.03, 0.015], [0.04, 0.04, 0.03]),
            // The bin's low front wall, and the cell's floor in front of it well below.
            (8, [0.165, -0.005, 0.02], [0.33, 0.01, 0.04]),
            (9, [0.165, -0.25, -0.3], [0.8, 0.4, 0.02]),
        ];
        let boxes: Vec<(ObjectId, OrientedBox)> = goods
            .iter()
            .map(|&(id, c, s)| {
                let b = OrientedBox::new(
                    Point3::from(c),
                    Vector3::from(s),
                    Rotation3::identity().into(),
                );
                (id, b)
            })
            .collect();
        let view = render_sensor(
            &camera,
            &shelf,
            &boxes,
            Some(&SensorModel::kinect(5)),
            Packaging::Plain,
        );
        (camera, view)
    }

    fn found_in_bin(params: &SegmentParams) -> (usize, usize) {
        let (camera, view) = bin_from_above();
        let (fitted, moved) = shelf::fit_around(&view.depth, &camera, params.fit_stray_share, 1)
            .expect("the frame has points");
        let seg = segment_with_walls(
            &view.depth,
            None,
            &moved,
            &fitted,
            Walls::Seen,
            None,
            params,
        );
        let mut goods = view.masks.clone();
        for p in goods.pixels_mut() {
            if p.0[0] >= 8 {
                p.0[0] = 0;
            }
        }
        let scores = match_masks(&goods, &seg.masks);
        let right = scores.matches.iter().filter(|m| m.iou >= 0.8).count();
        (scores.predicted, right)
    }

    #[test]
    fn a_bin_floor_seen_from_above_is_no_object_and_the_goods_on_it_are() {
        let (found, right) = found_in_bin(&SegmentParams::default());
        assert_eq!((found, right), (3, 3));
        // Without the backdrop, the floor and what lies beyond it are taken for goods.
        let off = SegmentParams {
            backdrop_share: 0.0,
            ..SegmentParams::default()
        };
        let (found, _) = found_in_bin(&off);
        assert!(found > 3, "found {found}");
    }
}
