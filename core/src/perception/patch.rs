//! Patches and the edges between them: the sums a surface is fitted from, the line two patches
//! share, and the tests that say whether two faces can be one box's.

use nalgebra::Vector3;
use rustc_hash::FxHashMap;

use super::organize::{NONE, Organized, distinct_colours};
use super::params::SegmentParams;

pub(super) struct UnionFind {
    pub(super) parent: Vec<u32>,
}

impl UnionFind {
    pub(super) fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
        }
    }

    pub(super) fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let up = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = up;
            a = up;
        }
        a
    }

    pub(super) fn union(&mut self, a: u32, b: u32) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            // The smaller root wins, which keeps the result independent of the merge order.
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            self.parent[hi as usize] = lo;
        }
    }
}

/// Pixels, and the points and normals of those with a normal, summed: where a surface lies.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SurfaceSums {
    pub(super) pixels: usize,
    pub(super) with_normal: usize,
    pub(super) point_sum: Vector3<f32>,
    pub(super) normal_sum: Vector3<f32>,
}

impl SurfaceSums {
    pub(super) fn add(&mut self, frame: &Organized, i: usize) {
        self.pixels += 1;
        // Pixels without a return have no normal either.
        if frame.normals[i] != Vector3::zeros() {
            self.with_normal += 1;
            self.point_sum += frame.points[i].coords;
            self.normal_sum += frame.normals[i];
        }
    }

    /// Both surfaces as one.
    pub(super) fn merged(&self, other: &SurfaceSums) -> SurfaceSums {
        SurfaceSums {
            pixels: self.pixels + other.pixels,
            with_normal: self.with_normal + other.with_normal,
            point_sum: self.point_sum + other.point_sum,
            normal_sum: self.normal_sum + other.normal_sum,
        }
    }

    /// The centroid and unit mean normal, when any pixel has a normal.
    pub(super) fn plane(&self) -> Option<(Vector3<f32>, Vector3<f32>)> {
        let normal = self.normal_sum.try_normalize(f32::EPSILON)?;
        Some((self.point_sum / self.with_normal as f32, normal))
    }
}

/// A face of an object: the patch's centroid and unit normal, and how many of its pixels lie
/// deep inside it (see [`deep_pixels`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Face {
    pub(super) centre: Vector3<f32>,
    pub(super) normal: Vector3<f32>,
    pub(super) deep: usize,
    /// The face's dominant colour, where `colour_join` is on and the colour image tells.
    pub(super) colour: Option<[f32; 2]>,
}

/// Pixels that lie `width / 2` pixels inside their label across and down, per label
/// (labels are dense, below `count`). A patch's normal is sure where it has many: a thin band
/// along a box's edge, where smoothing mixed two faces' depths, has none.
pub(super) fn deep_pixels(
    labels: &[u32],
    count: usize,
    w: usize,
    h: usize,
    width: usize,
) -> Vec<usize> {
    let core = core_pixels(labels, w, h, width);
    let mut deep = vec![0; count];
    for (&l, _) in labels.iter().zip(&core).filter(|&(&l, &c)| c && l != NONE) {
        deep[l as usize] += 1;
    }
    deep
}

/// How convex the edge between two patches is, for joining them into one object: the convexity
/// of their centroids and normals, or -1 when their border does not run along the line where
/// their planes cross. Two faces of one box meet along that line; a box resting on or standing
/// beside another borders it along a line that has nothing to do with how their faces turn. A
/// border that runs no way at all (two patches touching at a corner) is no crease.
pub(super) fn edge_score(
    ca: &Vector3<f32>,
    na: &Vector3<f32>,
    cb: &Vector3<f32>,
    nb: &Vector3<f32>,
    border: &BorderLine,
    params: &SegmentParams,
) -> f32 {
    let score = convexity(ca, na, cb, nb, params.parallel);
    let crease = na.cross(nb);
    let along_crease = border.direction().is_some_and(|direction| {
        crease.norm() > 0.0 && direction.dot(&crease.normalize()).abs() >= params.edge_alignment
    });
    if params.edge_alignment > 0.0 && !along_crease {
        score.min(-1.0)
    } else {
        score
    }
}

/// Whether joining two objects would give the result faces no one box has: two parallel faces
/// in different planes (a box shows each of its faces' directions once; parallel faces within
/// `occluded_distance` of one plane, the plane of the one with more pixels deep inside it, are
/// one face that something in front cut in two), or two faces meeting at an oblique angle.
pub(super) fn faces_of_two_boxes(a: &[Face], b: &[Face], params: &SegmentParams) -> bool {
    // The sine of the angle between two normals: both bounds fold angles past 90 degrees back.
    let (oblique_from, oblique_to) = (
        params.oblique.sin(),
        (std::f32::consts::FRAC_PI_2 - params.oblique).sin(),
    );
    let sure = |f: &Face| f.deep >= params.oblique_pixels;
    // Judged by the plane of the face with more pixels deep inside it: a small piece's normal
    // a few degrees off puts a far centroid centimetres from its plane.
    let one_plane = |x: &Face, y: &Face| {
        let off = |from: &Face, to: &Face| from.normal.dot(&(to.centre - from.centre)).abs();
        match x.deep.cmp(&y.deep) {
            std::cmp::Ordering::Greater => off(x, y) <= params.occluded_distance,
            std::cmp::Ordering::Less => off(y, x) <= params.occluded_distance,
            std::cmp::Ordering::Equal => {
                off(x, y) <= params.occluded_distance && off(y, x) <= params.occluded_distance
            }
        }
    };
    a.iter().any(|x| {
        b.iter().any(|y| {
            if distinct_colours(x.colour, y.colour, params) {
                return true;
            }
            let apart = x.normal.cross(&y.normal).norm();
            let oblique = params.oblique > 0.0
                && sure(x)
                && sure(y)
                && apart > oblique_from
                && apart < oblique_to;
            oblique || (x.normal - y.normal).norm() < params.parallel && !one_plane(x, y)
        })
    })
}

/// The points along a border between two patches, summed so that borders merge as their
/// patches do: enough for the border's main direction.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct BorderLine {
    pub(super) count: usize,
    pub(super) sum: Vector3<f64>,
    pub(super) sum_squares: nalgebra::Matrix3<f64>,
}

impl BorderLine {
    pub(super) fn add(&mut self, p: &Vector3<f32>) {
        let p = p.cast::<f64>();
        self.count += 1;
        self.sum += p;
        self.sum_squares += p * p.transpose();
    }

    pub(super) fn remove(&mut self, p: &Vector3<f32>) {
        let p = p.cast::<f64>();
        self.count -= 1;
        self.sum -= p;
        self.sum_squares -= p * p.transpose();
    }

    pub(super) fn merge(&mut self, other: &BorderLine) {
        self.count += other.count;
        self.sum += other.sum;
        self.sum_squares += other.sum_squares;
    }

    /// The direction the border's points spread along most (unit), when they spread along a
    /// line at all: about 1.4 times as far along it as across. The bar is low because a border
    /// is L-shaped where a top seen at a grazing angle meets its front.
    pub(super) fn direction(&self) -> Option<Vector3<f32>> {
        let [(first, along), (second, _), _] =
            super::plane::Spread::from_sums(self.count, self.sum, self.sum_squares)?.axes();
        // Variances: twice the variance is 1.4 times the spread.
        (first > 0.0 && first >= 2.0 * second).then(|| along.cast::<f32>())
    }
}

/// How convex the edge between two surface patches is, from their centroids and outward
/// normals (the test of locally convex connected patches, Stein et al. 2014): positive for the
/// faces of one box, negative where one object rests on or stands in front of another, -1 for
/// parallel patches.
pub(super) fn convexity(
    ca: &Vector3<f32>,
    na: &Vector3<f32>,
    cb: &Vector3<f32>,
    nb: &Vector3<f32>,
    parallel: f32,
) -> f32 {
    if (na - nb).norm() < parallel {
        // Nearly parallel: the score's sign is noise here. Region growing does not split one
        // plane in two, so two parallel patches are a step between two objects, or two boxes
        // flush side by side.
        return -1.0;
    }
    let dc = ca - cb;
    let gap = dc.norm();
    if gap <= 0.0 {
        return 0.0;
    }
    // Two planar faces meeting convexly each lie behind the other's plane; requiring it of both
    // (not of their sum) keeps an object that only touches another's face from passing.
    (na.dot(&dc)).min(-nb.dot(&dc)) / gap
}

/// Whether each label is somewhere `width` pixels wide, across and down at once (at some pixel
/// the label runs `width / 2` pixels on to every side).
pub(super) fn solid_labels(
    labels: &[u32],
    w: usize,
    h: usize,
    width: usize,
) -> FxHashMap<u32, bool> {
    let core = core_pixels(labels, w, h, width);
    let mut solid: FxHashMap<u32, bool> = FxHashMap::default();
    for (i, &l) in labels.iter().enumerate() {
        if l != NONE {
            *solid.entry(l).or_default() |= core[i];
        }
    }
    solid
}

/// Whether each pixel has `width / 2` pixels of its own label on each side, across and down.
pub(super) fn core_pixels(labels: &[u32], w: usize, h: usize, width: usize) -> Vec<bool> {
    let reach = (width / 2) as u16;
    // Runs of equal labels towards each side, not counting the pixel itself, counted up to
    // `reach`: across each row, then down the columns with one row of runs kept.
    let mut core = vec![false; w * h];
    let mut left = vec![0u16; w];
    for y in 0..h {
        let row = &labels[y * w..(y + 1) * w];
        for x in 1..w {
            left[x] = if row[x - 1] == row[x] {
                (left[x - 1] + 1).min(reach)
            } else {
                0
            };
        }
        let mut right = 0u16;
        for x in (0..w).rev() {
            if x + 1 < w {
                right = if row[x + 1] == row[x] {
                    (right + 1).min(reach)
                } else {
                    0
                };
            }
            core[y * w + x] = row[x] != NONE && left[x] >= reach && right >= reach;
        }
    }
    let mut run = vec![0u16; w];
    for y in 0..h {
        for (x, up) in run.iter_mut().enumerate() {
            let i = y * w + x;
            *up = if y > 0 && labels[i - w] == labels[i] {
                (*up + 1).min(reach)
            } else {
                0
            };
            core[i] &= *up >= reach;
        }
    }
    for y in (0..h).rev() {
        for (x, down) in run.iter_mut().enumerate() {
            let i = y * w + x;
            *down = if y + 1 < h && labels[i + w] == labels[i] {
                (*down + 1).min(reach)
            } else {
                0
            };
            core[i] &= *down >= reach;
        }
    }
    core
}
