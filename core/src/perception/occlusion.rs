//! Faces cut in two by an object in front of them. Region growing only joins pixels that touch,
//! so the visible parts of a box face on either side of a nearer box come out as separate
//! objects. Two pieces are one face again when they lie in one plane (a strip too narrow for a
//! plane of its own when its points lie in the other's, unless that is a top) and the convex
//! outline of both in the image (a plane rectangle projects to a convex quadrilateral) holds
//! nothing but the two pieces and surfaces nearer than that plane, those surfaces cut the
//! pieces apart, and one object among them borders both: whatever hides the gap stands in
//! front. Two boxes flush side by side behind one box pass the same test only when they are
//! also of one height and the box hides where they meet, which depth alone cannot tell apart.
//! Two faces of one box whose shared edge is hidden join the same way: square to each other,
//! each behind the other's plane, reaching along one stretch of the line where their planes
//! cross (or each coming up to the other's plane, or a front coming up to a top that ends near
//! it along that line, or, with colour, of one colour), with the hull judged against the
//! surface the two planes make. Square faces join only when every face of the one box fits
//! every face of the other. A face can also be cut in two by what the sensor fails to see on
//! it, a dark print or a shine: then holes lie between the pieces, with a few returns in their
//! plane ([`join_across_holes`]).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Point2, Point3, Vector2, Vector3};
use rustc_hash::{FxHashMap, FxHashSet};

use crate::scene::convex_hull;

use super::organize::{NONE, Organized, distinct_colours, four_neighbours, same_chroma};
use super::params::SegmentParams;
use super::plane::Spread;

/// A face's pixels as a plane and an outline.
#[derive(Debug, Clone)]
struct Piece {
    /// The object the face belongs to, as first labelled.
    object: u32,
    /// The faces it is made of.
    faces: Vec<u32>,
    /// Pixels with a return, and the sum of their points: where the face is.
    count: usize,
    point_sum: Vector3<f64>,
    /// The points the plane's direction is fitted to, their sum and the sum of their outer
    /// products: those whose normal agrees with the face's. Region growing gives a face the
    /// thin strips beside it (a top seen edge-on, the rounded edge), and their points would
    /// tilt the plane of a narrow piece off the face it is. They still say where the face
    /// lies: on a small face seen at a grazing angle, whose normals are noisy, the points that
    /// agree may bunch at one end.
    fit_count: usize,
    sum: Vector3<f64>,
    sum_squares: Matrix3<f64>,
    /// Leftmost and rightmost pixel per row (`None` where the piece has none), enough for the
    /// convex hull.
    rows: Vec<Option<(u32, u32)>>,
}

impl Piece {
    fn new(height: usize, object: u32, face: u32) -> Self {
        Self {
            object,
            faces: vec![face],
            count: 0,
            point_sum: Vector3::zeros(),
            fit_count: 0,
            sum: Vector3::zeros(),
            sum_squares: Matrix3::zeros(),
            rows: vec![None; height],
        }
    }

    /// Adds a pixel: `point` when it has a return, and whether that point lies on the face
    /// (its normal agrees with the face's) and so counts for the plane.
    fn add(&mut self, x: u32, y: usize, point: Option<(&Point3<f32>, bool)>) {
        let row = &mut self.rows[y];
        *row = Some(match *row {
            None => (x, x),
            Some((lo, hi)) => (lo.min(x), hi.max(x)),
        });
        if let Some((p, on_face)) = point {
            let v = p.coords.cast::<f64>();
            self.count += 1;
            self.point_sum += v;
            if on_face {
                self.fit_count += 1;
                self.sum += v;
                self.sum_squares += v * v.transpose();
            }
        }
    }

    fn merge(&self, other: &Piece) -> Piece {
        let rows = self
            .rows
            .iter()
            .zip(&other.rows)
            .map(|(a, b)| match (a, b) {
                (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
                (a, b) => a.or(*b),
            })
            .collect();
        Piece {
            object: self.object,
            faces: [self.faces.as_slice(), other.faces.as_slice()].concat(),
            count: self.count + other.count,
            point_sum: self.point_sum + other.point_sum,
            fit_count: self.fit_count + other.fit_count,
            sum: self.sum + other.sum,
            sum_squares: self.sum_squares + other.sum_squares,
            rows,
        }
    }

    /// The spread of the points on the face, when there are enough for a plane.
    fn fit_spread(&self) -> Option<Spread> {
        Spread::from_sums(self.fit_count, self.sum, self.sum_squares)
    }

    /// The plane (the centroid of all points, the unit normal of the least-squares fit to the
    /// points on the face, facing `eye`) and the RMS distance of those points from their fit.
    fn plane(&self, eye: &Point3<f32>) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
        let (mut normal, rms) = self.fit_spread()?.normal();
        let centroid = self.point_sum / self.count as f64;
        if normal.dot(&(eye.coords.cast::<f64>() - centroid)) < 0.0 {
            normal = -normal;
        }
        Some((centroid, normal, rms))
    }

    /// Whether the piece is too narrow to have a plane of its own and lies in the plane
    /// through `centroid` with unit `normal`: its points on the face spread across their
    /// narrower direction by no more than `tolerance` (the square root of their covariance's
    /// middle eigenvalue), and their RMS distance from that plane is no more than `tolerance`
    /// either. The fitted normal of a strip a few pixels wide is mostly noise.
    fn thin_in_plane(
        &self,
        centroid: &Vector3<f64>,
        normal: &Vector3<f64>,
        tolerance: f64,
    ) -> bool {
        let Some(spread) = self.fit_spread() else {
            return false;
        };
        let middle = spread.axes()[1].0;
        let offset = normal.dot(&(spread.mean - centroid));
        let off_plane = normal.dot(&(spread.covariance * normal)).max(0.0) + offset * offset;
        middle.sqrt() <= tolerance && off_plane.sqrt() <= tolerance
    }

    /// The smallest and largest column and row the piece covers.
    fn extent(&self) -> Option<[u32; 4]> {
        let rows = || {
            self.rows
                .iter()
                .enumerate()
                .filter_map(|(y, r)| r.map(|r| (y as u32, r)))
        };
        Some([
            rows().map(|(_, r)| r.0).min()?,
            rows().map(|(y, _)| y).min()?,
            rows().map(|(_, r)| r.1).max()?,
            rows().map(|(y, _)| y).max()?,
        ])
    }

    /// The centre of the piece's outline in the image: each row's span weighted by its width.
    fn image_centre(&self) -> Option<Point2<f64>> {
        let (mut sum, mut weight) = (Vector2::zeros(), 0.0);
        for (y, row) in self.rows.iter().enumerate() {
            if let Some((lo, hi)) = row {
                let width = f64::from(hi - lo + 1);
                sum += Vector2::new(f64::from(lo + hi) / 2.0, y as f64) * width;
                weight += width;
            }
        }
        (weight > 0.0).then(|| Point2::from(sum / weight))
    }

    /// Convex hull of the pixel centres, counter-clockwise in image coordinates: the hull of
    /// each row's end pixels, which is the hull of all of them.
    fn hull(&self) -> Vec<Point2<f64>> {
        let mut points = Vec::new();
        for (y, row) in self.rows.iter().enumerate() {
            if let Some((lo, hi)) = row {
                points.push(Point2::new(f64::from(*lo), y as f64));
                if hi != lo {
                    points.push(Point2::new(f64::from(*hi), y as f64));
                }
            }
        }
        convex_hull(points)
    }
}

/// The cells of a `width`-wide grid of `height` rows within `band` cells, across and down, of
/// a cell that `picked` chooses.
fn within(picked: impl Fn(usize) -> bool, width: usize, height: usize, band: usize) -> Vec<bool> {
    let mut near = vec![false; width * height];
    for k in (0..width * height).filter(|&k| picked(k)) {
        let (x, y) = (k % width, k / width);
        for ny in y.saturating_sub(band)..=(y + band).min(height - 1) {
            for nx in x.saturating_sub(band)..=(x + band).min(width - 1) {
                near[ny * width + nx] = true;
            }
        }
    }
    near
}

/// What the pixels inside a hull show, relative to one plane.
#[derive(Debug, Default, Clone)]
struct Inside {
    /// The two faces' own pixels.
    own: usize,
    /// Surfaces nearer to the camera than the plane: what hides the gap.
    nearer: usize,
    /// Anything else with a return: the background behind the plane, another object in it,
    /// the shelf. Not the band of the two faces' edges that their objects' other faces took
    /// (see `SegmentParams::own_band`).
    stray: usize,
    /// Whether the nearer surfaces, with the band of `SegmentParams::occluder_band` px along their outline, cut
    /// the two faces apart inside the hull. Two boxes flush side by side are joined by the
    /// narrow gap between them, which shows the wall behind or nothing; a face seen on both
    /// sides of an occluder is not.
    separated: bool,
    /// The objects whose pixels are the nearer surfaces.
    nearer_objects: FxHashSet<u32>,
    /// Of two square faces: their pixels in front of the other face's plane, which no box's
    /// faces have.
    beyond_crease: usize,
    /// Of two square faces: how near each comes to the other face's plane, the largest
    /// signed distance of its points from it (negative behind it).
    reach: [f64; 2],
    /// Of two square faces: how far each reaches along the line where their planes cross.
    along_crease: [Option<(f64, f64)>; 2],
}

/// Which of the two faces a pixel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    First,
    Second,
    Neither,
}

/// The columns a convex polygon covers in row `y`, or `None` if it misses the row.
fn span(hull: &[Point2<f64>], y: f64) -> Option<(f64, f64)> {
    let mut range: Option<(f64, f64)> = None;
    let mut widen = |x: f64| {
        range = Some(match range {
            None => (x, x),
            Some((lo, hi)) => (lo.min(x), hi.max(x)),
        });
    };
    for (k, a) in hull.iter().enumerate() {
        let b = hull[(k + 1) % hull.len()];
        if (a.y - y) * (b.y - y) <= 0.0 {
            if a.y == b.y {
                widen(a.x);
                widen(b.x);
            } else {
                widen(a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x));
            }
        }
    }
    range
}

/// Tallies the pixels inside the convex hull of `piece` (the two faces, told apart by `side`)
/// against the surface of `planes` (centroid, unit normal facing the camera): one plane, or
/// two square ones meeting convexly.
fn inside(
    frame: &Organized,
    labels: &[u32],
    side: impl Fn(usize) -> Side,
    piece: &Piece,
    planes: &[(Vector3<f64>, Vector3<f64>)],
    nearer_by: f64,
    params: &SegmentParams,
) -> Inside {
    let own_band = params.own_band;
    let hull = piece.hull();
    let mut tally = Inside {
        reach: [f64::MIN; 2],
        ..Inside::default()
    };
    // How far in front of the surface a pixel's point stands along the line of sight, which
    // is how depth and its noise are measured: a box resting on a top seen at a grazing angle
    // rises millimetres off the plane, but stands centimetres in front of it as the camera
    // looks. A convex surface of two planes is entered through the later of them, so a point
    // is in front of it when it is in front of either.
    let eye = frame.eye.coords.cast::<f64>();
    let crease = match planes {
        [a, b] => a.1.cross(&b.1).try_normalize(1e-9),
        _ => None,
    };
    let in_front = |i: usize, planes: &[(Vector3<f64>, Vector3<f64>)]| {
        let point = frame.points[i].coords.cast::<f64>();
        let sight = (point - eye).normalize();
        planes
            .iter()
            .map(|(centroid, normal)| {
                normal.dot(&(point - centroid)) / normal.dot(&sight).abs().max(1e-3)
            })
            .fold(f64::MIN, f64::max)
    };
    if hull.len() < 3 {
        return tally;
    }
    let (mut top, mut bottom, mut left, mut right) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &hull {
        (top, bottom) = (top.min(p.y), bottom.max(p.y));
        (left, right) = (left.min(p.x), right.max(p.x));
    }
    let w = frame.width;
    let (x0, y0) = (left.max(0.0) as usize, top.max(0.0) as usize);
    let (x1, y1) = (
        (right as usize).min(w - 1),
        (bottom as usize).min(frame.height - 1),
    );
    let gw = x1 + 1 - x0;
    // The hull's pixels: which object they show, or whether they let a path through.
    #[derive(Clone, Copy, PartialEq)]
    enum Cell {
        Outside,
        Object(Side),
        Nearer,
        Stray,
        Open,
    }
    let mut grid = vec![Cell::Outside; gw * (y1 + 1 - y0)];
    for y in y0..=y1 {
        let Some((lo, hi)) = span(&hull, y as f64) else {
            continue;
        };
        let (from, to) = ((lo - 1e-6).ceil().max(0.0), (hi + 1e-6).floor());
        if to < from {
            continue;
        }
        for x in from as usize..=(to as usize).min(x1) {
            let i = y * w + x;
            let cell = match side(i) {
                Side::Neither if frame.valid(i) => {
                    if in_front(i, planes) > nearer_by {
                        tally.nearer += 1;
                        if labels[i] != NONE {
                            tally.nearer_objects.insert(labels[i]);
                        }
                        Cell::Nearer
                    } else {
                        Cell::Stray
                    }
                }
                // No return: a sensor's hole or shadow says nothing about the plane, but a
                // path may run through it.
                Side::Neither => Cell::Open,
                s => {
                    tally.own += 1;
                    // A face of a box lies behind the plane of its other face.
                    let other = match (planes, s) {
                        ([first, second], side) => {
                            Some(if side == Side::First { second } else { first })
                        }
                        _ => None,
                    };
                    if let (Some(other), true) = (other, frame.valid(i)) {
                        if in_front(i, std::slice::from_ref(other)) > nearer_by {
                            tally.beyond_crease += 1;
                        }
                        let off = other
                            .1
                            .dot(&(frame.points[i].coords.cast::<f64>() - other.0));
                        let reach = &mut tally.reach[usize::from(s == Side::Second)];
                        *reach = reach.max(off);
                    }
                    if let (Some(crease), true) = (crease, frame.valid(i)) {
                        let t = crease.dot(&frame.points[i].coords.cast::<f64>());
                        let span = &mut tally.along_crease[usize::from(s == Side::Second)];
                        *span = Some(span.map_or((t, t), |(lo, hi)| (lo.min(t), hi.max(t))));
                    }
                    Cell::Object(s)
                }
            };
            grid[(y - y0) * gw + x - x0] = cell;
        }
    }
    let gh = grid.len() / gw;
    let pixel = |k: usize| (y0 + k / gw) * w + x0 + k % gw;
    // What stands in front stands on something: the foot of a box resting on the plane is
    // within noise of it, yet it is the occluder's, not a gap in it.
    let own_objects: FxHashSet<u32> = (0..grid.len())
        .filter(|&k| matches!(grid[k], Cell::Object(_)))
        .map(|k| labels[pixel(k)])
        .collect();
    let mut foot: Vec<usize> = (0..grid.len())
        .filter(|&k| grid[k] == Cell::Nearer)
        .collect();
    while let Some(k) = foot.pop() {
        let label = labels[pixel(k)];
        if label == NONE || own_objects.contains(&label) {
            continue;
        }
        for j in four_neighbours(k, gw, gh) {
            if grid[j] == Cell::Stray && labels[pixel(j)] == label {
                grid[j] = Cell::Nearer;
                tally.nearer += 1;
                foot.push(j);
            }
        }
    }
    // Where a face meets its box's next face, smoothing mixes their normals and region
    // growing gives a band of the face's edge to the next face. Along the hull's outline, the
    // two objects' own pixels near the faces are that band, not something else in the plane.
    // Deeper inside, they are another face the outline reaches past: the side of a box whose
    // front ends where the other piece goes on.
    // Only stray cells are asked, so their neighbourhoods are looked at directly.
    let own_edge = |k: usize| {
        let (x, y) = (k % gw, k / gw);
        let mut outline = x.min(y) < own_band || x + own_band >= gw || y + own_band >= gh;
        let mut face = false;
        for ny in y.saturating_sub(own_band)..=(y + own_band).min(gh - 1) {
            for nx in x.saturating_sub(own_band)..=(x + own_band).min(gw - 1) {
                match grid[ny * gw + nx] {
                    Cell::Object(_) => face = true,
                    Cell::Outside => outline = true,
                    _ => {}
                }
            }
        }
        face && outline && own_objects.contains(&labels[pixel(k)])
    };
    tally.stray = (0..grid.len())
        .filter(|&k| grid[k] == Cell::Stray && !own_edge(k))
        .count();
    // Flood from the first object through everything but nearer surfaces.
    let mut seen = vec![false; grid.len()];
    let mut queue: Vec<usize> = (0..grid.len())
        .filter(|&k| grid[k] == Cell::Object(Side::First))
        .collect();
    for &k in &queue {
        seen[k] = true;
    }
    tally.separated = true;
    // The band along a nearer surface's outline is its edge, where depth mixes near and far
    // into holes and stray points: no path runs along it.
    let edge = within(|k| grid[k] == Cell::Nearer, gw, gh, params.occluder_band);
    while let Some(k) = queue.pop() {
        for j in four_neighbours(k, gw, gh) {
            if seen[j] {
                continue;
            }
            match grid[j] {
                Cell::Object(Side::Second) => {
                    tally.separated = false;
                    return tally;
                }
                Cell::Open | Cell::Stray if edge[j] => {}
                Cell::Outside | Cell::Nearer => {}
                _ => {
                    seen[j] = true;
                    queue.push(j);
                }
            }
        }
    }
    tally
}

/// Whether two faces (centroid, unit normal, RMS) can be faces of one box: square to each
/// other, or parallel and in one plane.
fn faces_of_one_box(
    p: &(Vector3<f64>, Vector3<f64>, f64),
    q: &(Vector3<f64>, Vector3<f64>, f64),
    cos_parallel: f64,
    square_tolerance: f64,
    distance: f64,
) -> bool {
    let cos = p.1.dot(&q.1);
    if cos >= cos_parallel {
        (p.1 + q.1).normalize().dot(&(p.0 - q.0)).abs() <= distance
    } else {
        cos.abs() <= square_tolerance
    }
}

/// One piece per face of an object, and the number of faces: each face's pixels, with the
/// points whose normal agrees with the face's mean normal (within region growing's smoothness)
/// counting for its plane.
fn face_pieces(
    labels: &[u32],
    faces: &[u32],
    frame: &Organized,
    params: &SegmentParams,
) -> (BTreeMap<u32, Piece>, usize) {
    let (w, h) = (frame.width, frame.height);
    let face_count = faces
        .iter()
        .filter(|&&f| f != NONE)
        .max()
        .map_or(0, |&f| f as usize + 1);
    // Each face's mean normal, which its own points share within region growing's smoothness.
    let mut normal_sums = vec![Vector3::<f32>::zeros(); face_count];
    for (&face, normal) in faces.iter().zip(&frame.normals) {
        if face != NONE {
            normal_sums[face as usize] += normal;
        }
    }
    let face_normals: Vec<Option<Vector3<f32>>> = normal_sums
        .iter()
        .map(|sum| sum.try_normalize(f32::EPSILON))
        .collect();
    let cos_smooth = params.smoothness.cos();
    let mut by_face: BTreeMap<u32, Piece> = BTreeMap::new();
    for (i, (&object, &face)) in labels.iter().zip(faces).enumerate() {
        if object == NONE || face == NONE {
            continue;
        }
        let piece = by_face
            .entry(face)
            .or_insert_with(|| Piece::new(h, object, face));
        let on_face = face_normals[face as usize]
            .is_some_and(|mean| frame.normals[i].dot(&mean) >= cos_smooth);
        piece.add(
            (i % w) as u32,
            i / w,
            frame.valid(i).then(|| (&frame.points[i], on_face)),
        );
    }
    (by_face, face_count)
}

/// Objects as groups of the labels they started as; of two groups joined, the smaller label
/// names both.
#[derive(Debug, Default)]
struct LabelGroups(FxHashMap<u32, u32>);

impl LabelGroups {
    fn root(&self, mut label: u32) -> u32 {
        while let Some(&up) = self.0.get(&label) {
            label = up;
        }
        label
    }

    fn join(&mut self, a: u32, b: u32) {
        let (a, b) = (self.root(a), self.root(b));
        if a != b {
            self.0.insert(a.max(b), a.min(b));
        }
    }

    /// Each labelled pixel takes its group's label.
    fn relabel(&self, labels: &mut [u32]) {
        for l in labels.iter_mut().filter(|l| **l != NONE) {
            *l = self.root(*l);
        }
    }
}

/// Whether two pieces stay apart whatever their geometry: the colour of their first faces
/// differs, or a pair of their faces shows different `dominant` colours or is one that
/// `faces_apart` names.
fn kept_apart(
    a: &Piece,
    b: &Piece,
    colours: &[Option<[f32; 2]>],
    dominant: &[Option<[f32; 2]>],
    params: &SegmentParams,
    faces_apart: impl Fn(u32, u32) -> bool,
) -> bool {
    !same_chroma(
        colours[a.faces[0] as usize],
        colours[b.faces[0] as usize],
        params,
    ) || a.faces.iter().any(|&x| {
        b.faces.iter().any(|&y| {
            faces_apart(x, y)
                || distinct_colours(dominant[x as usize], dominant[y as usize], params)
        })
    })
}

/// Joins objects whose faces are pieces of one plane, or two faces of one box, separated by
/// something nearer (see the module's comment). `labels` holds each pixel's object and `faces`
/// its face, [`NONE`] for none; objects join by relabelling. Two pieces never join where a face
/// of one and a face of the other show different `dominant` colours (indexed by face).
pub(super) fn join_occluded(
    labels: &mut [u32],
    faces: &[u32],
    dominant: &[Option<[f32; 2]>],
    frame: &Organized,
    params: &SegmentParams,
) {
    if params.occluded_distance <= 0.0 {
        return;
    }
    let (w, h) = (frame.width, frame.height);
    let (by_face, face_count) = face_pieces(labels, faces, frame, params);
    // Faces that touch are already judged by region growing: two coplanar faces sharing a
    // border belong to two flush boxes, not to one face. (Their objects may touch elsewhere:
    // a box's top borders both pieces of its front, and region growing leaves the second
    // piece apart when its edge with the top fails a test.) Objects a few pixels apart along a
    // row or column are neighbours: an occluder borders what it hides across the sensor's
    // shadow at its edge (`occluder_reach`).
    let mut touching: FxHashSet<(u32, u32)> = FxHashSet::default();
    let mut neighbours: FxHashSet<(u32, u32)> = FxHashSet::default();
    for i in 0..w * h {
        let a = labels[i];
        if a == NONE {
            continue;
        }
        let (x, y) = (i % w, i / w);
        for k in 1..=params.occluder_reach {
            for j in [
                (x + k < w).then_some(i + k),
                (y + k < h).then_some(i + k * w),
            ]
            .into_iter()
            .flatten()
            {
                let b = labels[j];
                if b != NONE && b != a {
                    neighbours.insert((a.min(b), a.max(b)));
                }
                let (fa, fb) = (faces[i], faces[j]);
                if k == 1 && b != NONE && fa != NONE && fb != NONE && fa != fb {
                    touching.insert((fa.min(fb), fa.max(fb)));
                }
            }
        }
    }
    let distance = f64::from(params.occluded_distance);
    let cos_angle = f64::from(params.occluded_angle).cos();
    // Normals this close to square count as square: twice the angle allowed between parallel
    // ones, the faces' own noise on both sides.
    let square_tolerance = (2.0 * f64::from(params.occluded_angle)).sin();
    let eye = frame.eye;
    // With colour, the two pieces must show one colour: boxes of one height flush behind one
    // box, which depth cannot tell from one face cut in two, mostly differ in it.
    let colours = frame.region_colours(faces, face_count);
    let mut pieces: Vec<Piece> = by_face
        .into_values()
        .filter(|p| p.count >= params.min_patch)
        .collect();
    let mut group = LabelGroups::default();
    // Each piece's plane, when its points lie in one.
    let flat = |p: &Piece| p.plane(&eye).filter(|plane| plane.2 <= distance / 2.0);
    let mut planes: Vec<_> = pieces.iter().map(flat).collect();
    // Join the best pair, then look again: a face cut in three comes together piece by piece.
    loop {
        let mut best: Option<(f64, usize, usize, bool)> = None;
        // The groups each group borders, for the occluder test below: a pair with no third
        // group bordering both cannot pass it, so its hull is never tallied.
        let mut bordering: FxHashMap<u32, FxHashSet<u32>> = FxHashMap::default();
        for &(x, y) in &neighbours {
            let (rx, ry) = (group.root(x), group.root(y));
            if rx != ry {
                bordering.entry(rx).or_default().insert(ry);
                bordering.entry(ry).or_default().insert(rx);
            }
        }
        let borders = |a: u32, c: u32| bordering.get(&a).is_some_and(|n| n.contains(&c));
        let share_a_neighbour = |a: u32, b: u32| {
            bordering
                .get(&a)
                .is_some_and(|n| n.iter().any(|&c| c != b && borders(b, c)))
        };
        for a in 0..pieces.len() {
            let Some((ca, na, _)) = planes[a] else {
                continue;
            };
            let ga = group.root(pieces[a].object);
            for b in a + 1..pieces.len() {
                let Some((cb, nb, _)) = planes[b] else {
                    continue;
                };
                let gb = group.root(pieces[b].object);
                // The larger piece's plane is the surer one: a small piece's normal, a few
                // degrees off, puts the far centroid centimetres from its plane.
                let ((larger_centroid, larger_normal), (smaller_centroid, smaller)) =
                    if pieces[a].fit_count >= pieces[b].fit_count {
                        ((ca, na), (cb, &pieces[b]))
                    } else {
                        ((cb, nb), (ca, &pieces[a]))
                    };
                // A strip of a front seen down a narrow gap between goods in front is judged
                // by its points alone. Not so beside a top: the tops of boxes of one height
                // lie in one plane, and the camera, looking down on them at a low angle, sees
                // the top of one behind another as such a strip.
                let coplanar = (na.dot(&nb) >= cos_angle
                    && larger_normal
                        .dot(&(smaller_centroid - larger_centroid))
                        .abs()
                        <= distance)
                    || (larger_normal.z < params.top_up
                        && smaller.thin_in_plane(&larger_centroid, &larger_normal, distance / 2.0));
                // Two faces of one box whose shared edge is hidden: square to each other, each
                // behind the other's plane.
                let square = na.dot(&nb).abs() <= square_tolerance
                    && na.dot(&(cb - ca)) < -distance
                    && nb.dot(&(ca - cb)) < -distance;
                if ga == gb
                    || !(coplanar || square)
                    || !share_a_neighbour(ga, gb)
                    || kept_apart(
                        &pieces[a],
                        &pieces[b],
                        &colours,
                        dominant,
                        params,
                        |x, y| touching.contains(&(x.min(y), x.max(y))),
                    )
                {
                    continue;
                }
                // One box's faces are parallel or square to each other, and parallel ones
                // of one box lie in one plane: two objects whose other faces break that are
                // two boxes, such as two of one height that a third rests on.
                let groups = &group;
                let others = |g: u32| {
                    pieces
                        .iter()
                        .zip(&planes)
                        .enumerate()
                        .filter(move |&(k, (piece, _))| {
                            k != a && k != b && groups.root(piece.object) == g
                        })
                        .filter_map(|(_, (_, plane))| plane.as_ref())
                };
                let fits = |p: &(Vector3<f64>, Vector3<f64>, f64),
                            q: &(Vector3<f64>, Vector3<f64>, f64)| {
                    faces_of_one_box(p, q, cos_angle, square_tolerance, distance)
                };
                let (plane_a, plane_b) = ((ca, na, 0.0), (cb, nb, 0.0));
                // Two square faces bring along the rest of their boxes, which must fit each
                // of them too: a top that one front has joined takes no second front out of
                // that front's plane. (Pieces of one plane are one face whatever else their
                // objects hold, and the thin bands along a face's edge have normals too loose
                // to be held to this.)
                let box_like = others(ga).all(|p| others(gb).all(|q| fits(p, q)))
                    && (coplanar
                        || (others(ga).all(|p| fits(p, &plane_b))
                            && others(gb).all(|q| fits(&plane_a, q))));
                if !box_like {
                    continue;
                }
                let joined = pieces[a].merge(&pieces[b]);
                let surface = if coplanar {
                    let Some((c, n, _)) = flat(&joined) else {
                        continue;
                    };
                    vec![(c, n)]
                } else {
                    vec![(ca, na), (cb, nb)]
                };
                // Only the two faces are the pieces: the rest of their objects (a top face
                // above its front) is judged against the surface like anything else.
                let (fa, fb) = (&pieces[a].faces, &pieces[b].faces);
                let side = |i: usize| match faces[i] {
                    f if fa.contains(&f) => Side::First,
                    f if fb.contains(&f) => Side::Second,
                    _ => Side::Neither,
                };
                let tally = inside(frame, labels, side, &joined, &surface, distance, params);
                let hull = (tally.own + tally.nearer + tally.stray).max(1) as f64;
                let stray = tally.stray as f64 / hull;
                let beyond = tally.beyond_crease as f64 / tally.own.max(1) as f64;
                // Two faces of a box share the edge along their crease: what shows of each
                // covers much of one stretch of it, unless something in front hides all of
                // it. Then one colour on both (known colours, alike as tested above) is the
                // evidence that they are one box's, or, in depth, that each face comes up to
                // the other's plane: a face of one box meets another box's plane only where
                // the two boxes stand flush and are of one height.
                let one_colour = colours[pieces[a].faces[0] as usize].is_some()
                    && colours[pieces[b].faces[0] as usize].is_some();
                // The share of the shorter stretch that the two stretches along the crease have
                // in common, and the gap between them where they have none.
                let (overlap, gap) = match tally.along_crease {
                    [Some(x), Some(y)] => {
                        let shared = x.1.min(y.1) - x.0.max(y.0);
                        (
                            shared.max(0.0) / (x.1 - x.0).min(y.1 - y.0).max(1e-6),
                            (-shared).max(0.0),
                        )
                    }
                    _ => (1.0, f64::INFINITY),
                };
                let reaches = |k: usize| {
                    params.occluded_reach > 0.0
                        && tally.reach[k].abs() <= f64::from(params.occluded_reach)
                };
                let meet = reaches(0) && reaches(1);
                // A low box behind goods in front shows its front beside them and its top past
                // them, the top's near edge hidden: the camera looks down on the top, so what
                // hides the front's lower part hides the near part of the top as well. The
                // front still comes up to the top's plane, and the two end near each other
                // along their edge. (A box of the same height beside it meets the plane too;
                // the hidden stretch of edge is what keeps most of those apart.)
                let top_up = params.top_up;
                let front_meets_top = gap <= params.hidden_edge
                    && ((reaches(0) && nb.z >= top_up) || (reaches(1) && na.z >= top_up));
                let occluder_borders_both = tally.nearer_objects.iter().any(|&c| {
                    let gc = group.root(c);
                    gc != ga && gc != gb && borders(ga, gc) && borders(gb, gc)
                });
                if stray <= f64::from(params.occluded_stray)
                    && beyond <= f64::from(params.occluded_stray)
                    && (one_colour || overlap >= params.crease_overlap || meet || front_meets_top)
                    && tally.separated
                    && occluder_borders_both
                    && best.is_none_or(|b| stray < b.0)
                {
                    best = Some((stray, a, b, coplanar));
                }
            }
        }
        let Some((_, a, b, coplanar)) = best else {
            break;
        };
        group.join(pieces[a].object, pieces[b].object);
        // Pieces of one plane become one piece; square faces stay two, each with its plane.
        if coplanar {
            pieces[a] = pieces[a].merge(&pieces[b]);
            pieces.remove(b);
            planes[a] = flat(&pieces[a]);
            planes.remove(b);
        }
    }
    group.relabel(labels);
}

/// What the pixels inside the hull of two coplanar faces show, for [`join_across_holes`].
#[derive(Debug, Default, Clone, Copy)]
struct Gap {
    /// Pixels of the two faces' objects.
    own: usize,
    /// Returns in the faces' plane, away from the two objects' edges, that no object of
    /// `min_object` pixels holds: what a sensor still sees of a dark or shiny face.
    in_plane: usize,
    /// Other returns: the background, the shelf, something in front, another object.
    stray: usize,
    /// All pixels inside the hull.
    hull: usize,
}

/// Tallies the hull of `piece` against the plane (`centroid`, unit `normal` facing the camera),
/// row by row until more than `occluded_stray` of the hull is stray. `own(i)` says whether
/// pixel i is one of the two objects', `object_of(i)` which object of `min_object` pixels or
/// more holds it.
fn gap_between(
    frame: &Organized,
    piece: &Piece,
    plane: (&Vector3<f64>, &Vector3<f64>),
    own: impl Fn(usize) -> bool,
    object_of: impl Fn(usize) -> Option<u32>,
    params: &SegmentParams,
) -> Gap {
    let mut gap = Gap::default();
    let hull = piece.hull();
    if hull.len() < 3 {
        return gap;
    }
    let (w, h) = (frame.width, frame.height);
    let eye = frame.eye.coords.cast::<f64>();
    let cos_smooth = f64::from(params.smoothness.cos());
    let (top, bottom) = hull
        .iter()
        .fold((f64::MAX, f64::MIN), |(t, b), p| (t.min(p.y), b.max(p.y)));
    let (y0, y1) = (top.max(0.0) as usize, (bottom.max(0.0) as usize).min(h - 1));
    // The band along the two objects' outlines, where depth mixes a face with what lies
    // behind it: a flying pixel there can land in the plane without being the face.
    let band = params.own_band;
    let near_own = |x: usize, y: usize| {
        (y.saturating_sub(band)..=(y + band).min(h - 1))
            .any(|ny| (x.saturating_sub(band)..=(x + band).min(w - 1)).any(|nx| own(ny * w + nx)))
    };
    let rows: Vec<(usize, usize, usize)> = (y0..=y1)
        .filter_map(|y| {
            let (lo, hi) = span(&hull, y as f64)?;
            let (from, to) = ((lo - 1e-6).ceil().max(0.0), (hi + 1e-6).floor());
            let (from, to) = (from as usize, (to.max(0.0) as usize).min(w - 1));
            (to >= from).then_some((y, from, to))
        })
        .collect();
    gap.hull = rows.iter().map(|&(_, from, to)| to + 1 - from).sum();
    // Past this much else in the outline the pieces are not one face: no need to look on.
    let stray_limit = f64::from(params.occluded_stray) * gap.hull as f64;
    for &(y, from, to) in &rows {
        if gap.stray as f64 > stray_limit {
            break;
        }
        for x in from..=to {
            let i = y * w + x;
            if own(i) {
                gap.own += 1;
                continue;
            }
            if !frame.valid(i) {
                continue;
            }
            // Off the plane along the line of sight, as depth and its noise are measured.
            let point = frame.points[i].coords.cast::<f64>();
            let sight = (point - eye).normalize();
            let off = plane.1.dot(&(point - plane.0)) / plane.1.dot(&sight).abs().max(1e-3);
            // A surface crossing the plane (the floor at the foot of a gap between two boxes)
            // has points in it too, but faces another way: only a return with no normal of its
            // own (a speck) or one that agrees with the plane's is the face.
            let normal = frame.normals[i].cast::<f64>();
            let facing = normal == Vector3::zeros() || normal.dot(plane.1) >= cos_smooth;
            if off.abs() <= f64::from(params.occluded_distance)
                && facing
                && object_of(i).is_none()
                && !near_own(x, y)
            {
                gap.in_plane += 1;
            } else {
                gap.stray += 1;
            }
        }
    }
    gap
}

/// How alike two pieces reach along the band between them, the line square to the one from
/// one's centre to the other's in the image: the stretch both cover as a share of the longer
/// one's. The two sides of one face that a dark band crosses end where the face does; a box
/// standing on another, its front flush with the other's, is mostly narrower or wider.
fn alike_along_band(a: &Piece, b: &Piece) -> f64 {
    let (Some(ca), Some(cb)) = (a.image_centre(), b.image_centre()) else {
        return 0.0;
    };
    let Some(across) = (cb - ca).try_normalize(1e-9) else {
        return 0.0;
    };
    let along = Vector2::new(-across.y, across.x);
    let stretch = |p: &Piece| {
        p.hull().iter().fold((f64::MAX, f64::MIN), |(lo, hi), q| {
            let t = along.dot(&q.coords);
            (lo.min(t), hi.max(t))
        })
    };
    let ((a0, a1), (b0, b1)) = (stretch(a), stretch(b));
    let longer = (a1 - a0).max(b1 - b0);
    if longer <= 0.0 {
        return 0.0;
    }
    (a1.min(b1) - a0.max(b0)).max(0.0) / longer
}

/// Joins objects whose faces are pieces of one plane with nothing between them but holes and
/// scattered returns in that plane: one face whose dark print or shine the sensor barely sees.
/// The pieces' convex outline in the image holds the two objects, pixels with no return, and
/// returns that lie in the plane away from the pieces' edges, at least `hole_returns` of what
/// is not the two objects' pixels; at most `occluded_stray` of the outline shows anything else;
/// and the two reach alike along the band between them (`hole_span`).
/// Two boxes apart show what lies behind them in the gap (or, with the background beyond the
/// sensor's range, nothing at all); two boxes flush have no gap to see into. Faces that touch,
/// or show different colours, never join here.
pub(super) fn join_across_holes(
    labels: &mut [u32],
    faces: &[u32],
    dominant: &[Option<[f32; 2]>],
    frame: &Organized,
    params: &SegmentParams,
) {
    if params.hole_returns <= 0.0 || params.occluded_distance <= 0.0 {
        return;
    }
    let w = frame.width;
    let (by_face, face_count) = face_pieces(labels, faces, frame, params);
    // Border pixels per pair of faces: region growing judged the edge of faces sharing
    // `min_border` of them and kept the faces apart; fewer, it never judged.
    let mut borders: FxHashMap<(u32, u32), usize> = FxHashMap::default();
    let mut sizes: FxHashMap<u32, usize> = FxHashMap::default();
    for i in 0..labels.len() {
        if labels[i] == NONE {
            continue;
        }
        *sizes.entry(labels[i]).or_default() += 1;
        let (x, y) = (i % w, i / w);
        for j in [
            (x + 1 < w).then_some(i + 1),
            (y + 1 < frame.height).then_some(i + w),
        ]
        .into_iter()
        .flatten()
        {
            let (fa, fb) = (faces[i], faces[j]);
            if labels[j] != NONE && fa != NONE && fb != NONE && fa != fb {
                *borders.entry((fa.min(fb), fa.max(fb))).or_default() += 1;
            }
        }
    }
    let colours = frame.region_colours(faces, face_count);
    let distance = f64::from(params.occluded_distance);
    let cos_angle = f64::from(params.occluded_angle).cos();
    let eye = frame.eye;
    let flat = |p: &Piece| p.plane(&eye).filter(|plane| plane.2 <= distance / 2.0);
    let mut pieces: Vec<Piece> = by_face
        .into_values()
        .filter(|p| p.count >= params.min_patch)
        .collect();
    let mut planes: Vec<_> = pieces.iter().map(flat).collect();
    let mut group = LabelGroups::default();
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for a in 0..pieces.len() {
            let ga = group.root(pieces[a].object);
            for b in a + 1..pieces.len() {
                let gb = group.root(pieces[b].object);
                if ga == gb {
                    continue;
                }
                let (larger, smaller) = if pieces[a].fit_count >= pieces[b].fit_count {
                    (a, b)
                } else {
                    (b, a)
                };
                let Some((cl, nl, _)) = planes[larger] else {
                    continue;
                };
                // A strip too narrow for a plane of its own is judged by its points alone: the
                // side of a face left beside a dark band may be a few pixels wide.
                let coplanar = match planes[smaller] {
                    Some((cs, ns, _)) => {
                        nl.dot(&ns) >= cos_angle && nl.dot(&(cs - cl)).abs() <= distance
                    }
                    None => false,
                } || pieces[smaller].thin_in_plane(&cl, &nl, distance / 2.0);
                if !coplanar
                    || kept_apart(
                        &pieces[a],
                        &pieces[b],
                        &colours,
                        dominant,
                        params,
                        |x, y| {
                            borders
                                .get(&(x.min(y), x.max(y)))
                                .is_some_and(|&n| n >= params.min_border)
                        },
                    )
                {
                    continue;
                }
                let alike = alike_along_band(&pieces[a], &pieces[b]);
                if alike < f64::from(params.hole_span) {
                    continue;
                }
                let joined = pieces[a].merge(&pieces[b]);
                let Some((c, n, _)) = flat(&joined) else {
                    continue;
                };
                let labels = &*labels;
                let groups = &group;
                let own = |i: usize| {
                    labels[i] != NONE && {
                        let g = groups.root(labels[i]);
                        g == ga || g == gb
                    }
                };
                let object_of = |i: usize| {
                    (labels[i] != NONE && sizes[&labels[i]] >= params.min_object)
                        .then_some(labels[i])
                };
                let gap = gap_between(frame, &joined, (&c, &n), own, object_of, params);
                let between = gap.hull.saturating_sub(gap.own).max(1) as f64;
                let returns = gap.in_plane as f64 / between;
                tracing::trace!(
                    ?gap,
                    returns,
                    alike,
                    a = ?pieces[a].extent(),
                    b = ?pieces[b].extent(),
                    "two coplanar objects apart across holes"
                );
                if gap.stray as f64 <= f64::from(params.occluded_stray) * gap.hull as f64
                    && returns >= f64::from(params.hole_returns)
                    && best.is_none_or(|b| returns > b.0)
                {
                    best = Some((returns, a, b));
                }
            }
        }
        let Some((_, a, b)) = best else {
            break;
        };
        group.join(pieces[a].object, pieces[b].object);
        pieces[a] = pieces[a].merge(&pieces[b]);
        pieces.remove(b);
        planes[a] = flat(&pieces[a]);
        planes.remove(b);
    }
    group.relabel(labels);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn piece_of(pixels: &[(u32, usize)], height: usize) -> Piece {
        let mut p = Piece::new(height, 0, 0);
        for &(x, y) in pixels {
            p.add(x, y, None);
        }
        p
    }

    #[test]
    fn the_hull_of_a_filled_rectangle_is_its_corners() {
        let pixels: Vec<(u32, usize)> = (2..6).flat_map(|y| (3..9).map(move |x| (x, y))).collect();
        let mut hull: Vec<(f64, f64)> = piece_of(&pixels, 8)
            .hull()
            .iter()
            .map(|p| (p.x, p.y))
            .collect();
        hull.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        assert_eq!(hull, vec![(3.0, 2.0), (3.0, 5.0), (8.0, 2.0), (8.0, 5.0)]);
    }

    #[test]
    fn two_pieces_hull_covers_the_gap_between_them() {
        // Two 2 x 3 blocks with three empty columns between them: the hull spans all of it.
        let block = |x0: u32| (0..3).flat_map(move |y| (x0..x0 + 2).map(move |x| (x, y)));
        let a = piece_of(&block(0).collect::<Vec<_>>(), 3);
        let b = piece_of(&block(5).collect::<Vec<_>>(), 3);
        let hull = a.merge(&b).hull();
        assert_eq!(hull.len(), 4, "{hull:?}");
        for y in 0..3 {
            assert_eq!(span(&hull, f64::from(y)), Some((0.0, 6.0)));
        }
        assert_eq!(span(&hull, 3.5), None);
    }

    fn block(x: (u32, u32), y: (usize, usize), height: usize) -> Piece {
        let pixels: Vec<(u32, usize)> = (y.0..y.1)
            .flat_map(|y| (x.0..x.1).map(move |x| (x, y)))
            .collect();
        piece_of(&pixels, height)
    }

    #[test]
    fn the_two_sides_of_a_band_across_a_face_reach_alike_along_it() {
        // Strips left and right of a dark band, of one height: they cover the same rows.
        let left = block((0, 10), (5, 45), 50);
        let right = block((30, 45), (5, 45), 50);
        assert!(alike_along_band(&left, &right) > 0.95);
        // A narrow box standing on a wide one covers a third of its columns.
        let wide = block((0, 60), (30, 45), 50);
        let narrow = block((20, 40), (0, 20), 50);
        let alike = alike_along_band(&wide, &narrow);
        assert!(alike < 0.4, "{alike}");
    }

    #[test]
    fn a_slanted_edge_narrows_the_span() {
        let hull = [(0.0, 0.0), (4.0, 0.0), (0.0, 4.0)].map(|(x, y)| Point2::new(x, y));
        let (lo, hi) = span(&hull, 2.0).unwrap();
        assert!(
            (lo - 0.0).abs() < 1e-9 && (hi - 2.0).abs() < 1e-9,
            "{lo} {hi}"
        );
    }
}
