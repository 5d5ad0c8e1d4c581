//! Joins after region growing: the parts of one face that a cut left apart, slivers too thin to
//! be objects, and the faces of a small box seen as separate pieces.

use std::collections::BTreeMap;

use rustc_hash::FxHashMap;

use super::organize::{NONE, Organized, forward_neighbours, four_neighbours};
use super::params::SegmentParams;
use super::patch::{
    BorderLine, Face, SurfaceSums, UnionFind, convexity, deep_pixels, edge_score,
    faces_of_two_boxes, solid_labels,
};

/// The parts of a face cut by [`split_flush_faces`] meet their neighbours afresh, by region
/// growing's convex-edge test on the pieces each object has of each patch. A box's top could
/// not join its front while that front was one face with the front of a box standing flush on
/// it (the object would have had two tops); once the cut separates the fronts, it joins its
/// own. The parts of one cut never join again, directly or through a third object.
pub(super) fn join_cut_parts(
    labels: &mut [u32],
    faces: &[u32],
    frame: &Organized,
    params: &SegmentParams,
    cuts: &[Vec<u32>],
) {
    if cuts.is_empty() {
        return;
    }
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    // Pieces: the pixels of one patch within one object.
    struct Piece {
        object: u32,
        surface: SurfaceSums,
    }
    let mut index: FxHashMap<(u32, u32), usize> = FxHashMap::default();
    let mut pieces: Vec<Piece> = Vec::new();
    let mut piece_of = vec![usize::MAX; n];
    for i in 0..n {
        if labels[i] == NONE || faces[i] == NONE {
            continue;
        }
        let k = *index.entry((labels[i], faces[i])).or_insert_with(|| {
            pieces.push(Piece {
                object: labels[i],
                surface: SurfaceSums::default(),
            });
            pieces.len() - 1
        });
        piece_of[i] = k;
        pieces[k].surface.add(frame, i);
    }
    let cut_of: FxHashMap<u32, usize> = cuts
        .iter()
        .enumerate()
        .flat_map(|(k, parts)| parts.iter().map(move |&part| (part, k)))
        .collect();
    let is_part = |object: u32| cut_of.contains_key(&object);
    let mut borders: BTreeMap<(usize, usize), BorderLine> = BTreeMap::new();
    for i in 0..n {
        let a = piece_of[i];
        if a == usize::MAX {
            continue;
        }
        for j in forward_neighbours(i, w, h) {
            let b = piece_of[j];
            if b == usize::MAX || pieces[a].object == pieces[b].object {
                continue;
            }
            if (is_part(pieces[a].object) || is_part(pieces[b].object))
                && frame.continuous(i, j, params)
            {
                let middle = (frame.points[i].coords + frame.points[j].coords) / 2.0;
                borders
                    .entry((a.min(b), a.max(b)))
                    .or_default()
                    .add(&middle);
            }
        }
    }
    let piece_image: Vec<u32> = piece_of
        .iter()
        .map(|&k| if k == usize::MAX { NONE } else { k as u32 })
        .collect();
    let deep = deep_pixels(&piece_image, pieces.len(), w, h, params.deep_width);
    let dominant = frame.dominant_colours(&piece_image, pieces.len());
    let face_of = |k: usize| -> Option<Face> {
        let surface = &pieces[k].surface;
        if surface.pixels < params.min_patch {
            return None;
        }
        let (centre, normal) = surface.plane()?;
        Some(Face {
            centre,
            normal,
            deep: deep[k],
            colour: dominant[k],
        })
    };
    let mut convex: Vec<(f32, usize, usize)> = borders
        .iter()
        .filter(|(_, line)| line.count >= params.min_border)
        .filter_map(|(&(a, b), line)| {
            let (fa, fb) = (face_of(a)?, face_of(b)?);
            let score = edge_score(&fa.centre, &fa.normal, &fb.centre, &fb.normal, line, params);
            (score >= params.convexity).then_some((score, a, b))
        })
        .collect();
    if convex.is_empty() {
        return;
    }
    convex.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    // Objects by dense index, each with its faces and the cuts its parts came from.
    let mut objects: Vec<u32> = pieces.iter().map(|p| p.object).collect();
    objects.sort_unstable();
    objects.dedup();
    let dense = |object: u32| objects.binary_search(&object).expect("a piece's object") as u32;
    let mut object_faces: Vec<Vec<Face>> = vec![Vec::new(); objects.len()];
    let mut object_cuts: Vec<Vec<usize>> = objects
        .iter()
        .map(|o| cut_of.get(o).copied().into_iter().collect())
        .collect();
    for (k, p) in pieces.iter().enumerate() {
        if let Some(face) = face_of(k) {
            object_faces[dense(p.object) as usize].push(face);
        }
    }
    let mut uf = UnionFind::new(objects.len());
    for (_, a, b) in convex {
        let (ra, rb) = (
            uf.find(dense(pieces[a].object)),
            uf.find(dense(pieces[b].object)),
        );
        let (ia, ib) = (ra as usize, rb as usize);
        if ra == rb
            || object_cuts[ia].iter().any(|k| object_cuts[ib].contains(k))
            || faces_of_two_boxes(&object_faces[ia], &object_faces[ib], params)
        {
            continue;
        }
        uf.union(ra, rb);
        let mut joined = std::mem::take(&mut object_faces[ia]);
        joined.append(&mut object_faces[ib]);
        let mut joined_cuts = std::mem::take(&mut object_cuts[ia]);
        joined_cuts.append(&mut object_cuts[ib]);
        let root = uf.find(ra) as usize;
        object_faces[root] = joined;
        object_cuts[root] = joined_cuts;
    }
    for l in labels.iter_mut().filter(|l| **l != NONE) {
        if let Ok(k) = objects.binary_search(l) {
            *l = objects[uf.find(k as u32) as usize];
        }
    }
}

/// Labels nowhere `width` pixels wide, across and down at once, join the label they share the
/// longest border with, or are dropped when they border none: the side of a box seen edge-on
/// and the rim of its top, whose normals are too mixed for region growing to attach them, are
/// slivers; an object is not.
pub(super) fn absorb_slivers(labels: &mut [u32], w: usize, h: usize, width: usize) {
    if width <= 1 {
        return;
    }
    let solid = solid_labels(labels, w, h, width);
    let mut borders: FxHashMap<u32, FxHashMap<u32, usize>> = FxHashMap::default();
    for i in 0..w * h {
        let a = labels[i];
        if a == NONE || solid[&a] {
            continue;
        }
        for j in four_neighbours(i, w, h) {
            let b = labels[j];
            if b != NONE && b != a && solid[&b] {
                *borders.entry(a).or_default().entry(b).or_default() += 1;
            }
        }
    }
    let target: FxHashMap<u32, u32> = borders
        .into_iter()
        .filter_map(|(a, counts)| {
            let best = counts
                .into_iter()
                .max_by_key(|&(b, len)| (len, std::cmp::Reverse(b)))?;
            Some((a, best.0))
        })
        .collect();
    for l in labels.iter_mut() {
        if let Some(&t) = target.get(l) {
            *l = t;
        } else if *l != NONE && !solid[l] {
            // A sliver with no object beside it is no object: a wall's edge seen end-on.
            *l = NONE;
        }
    }
}

/// Joins objects too small to keep (fewer than `min_object` pixels) that are the faces of one
/// small box. Region growing joins faces across a border of continuous pixels, and a small box
/// turned so that one face is seen at a grazing angle has none: the depth along its edge jumps
/// as it does where one surface hides another. Its faces then each fall short of `min_object`
/// and the box is lost. Two such objects are one box's faces when they touch (across at most
/// `hole_reach` pixels without a return) along at least `min_border` pixel pairs whose points
/// lie within `max_gap` of each other, their normals are near square, they meet convexly, and
/// neither lies in the plane of a face of an object that is kept (within `occluded_angle` and
/// `occluded_distance`): that is a piece of the kept object cut off by something in front,
/// such as the end of a box's front seen in a gap between two boxes. Only objects too small to
/// keep are joined, so nothing that is kept changes.
pub(super) fn join_small_box_faces(
    labels: &mut [u32],
    faces: &[u32],
    frame: &Organized,
    params: &SegmentParams,
) {
    let (w, h) = (frame.width, frame.height);
    // Labels are region ids, fewer than the pixels: arrays indexed by them stay small and
    // keep this pass, which runs on every frame, off hash lookups per pixel.
    let sums_by = |ids: &[u32], keep: &dyn Fn(usize) -> bool| {
        let len = ids
            .iter()
            .filter(|&&l| l != NONE)
            .max()
            .map_or(0, |&l| l as usize + 1);
        let mut sums = vec![SurfaceSums::default(); len];
        for (i, &l) in ids.iter().enumerate() {
            if l != NONE && keep(i) {
                sums[l as usize].add(frame, i);
            }
        }
        sums
    };
    let objects = sums_by(labels, &|_| true);
    let small_flags: Vec<bool> = objects
        .iter()
        .map(|o| o.pixels > 0 && o.pixels < params.min_object)
        .collect();
    if small_flags.iter().filter(|&&f| f).count() < 2 {
        return;
    }
    let small = |l: u32| l != NONE && small_flags[l as usize];
    let mut contacts: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for i in 0..w * h {
        let a = labels[i];
        if !small(a) || !frame.valid(i) {
            continue;
        }
        // The next pixel with a return along the row and down the column, across the holes
        // a sensor leaves along an edge seen at a grazing angle.
        let (x, y) = (i % w, i / w);
        for (step, room) in [(1, w - 1 - x), (w, h - 1 - y)] {
            let Some(j) = (1..=params.hole_reach.min(room))
                .map(|k| i + k * step)
                .find(|&j| frame.valid(j) || labels[j] != NONE)
            else {
                continue;
            };
            let b = labels[j];
            if b != a
                && small(b)
                && frame.valid(j)
                && (frame.points[j] - frame.points[i]).norm() <= params.max_gap
            {
                *contacts.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
    }
    let plane = |l: u32| objects[l as usize].plane();
    let candidates: Vec<(u32, u32)> = contacts
        .into_iter()
        .filter(|&((a, b), n)| {
            n >= params.min_border
                && objects[a as usize].pixels + objects[b as usize].pixels >= params.min_object
        })
        .filter(|&((a, b), _)| {
            let (Some(pa), Some(pb)) = (plane(a), plane(b)) else {
                return false;
            };
            pa.1.dot(&pb.1) <= params.small_box_turn.cos()
                && convexity(&pa.0, &pa.1, &pb.0, &pb.1, params.parallel) > 0.0
        })
        .map(|(pair, _)| pair)
        .collect();
    if candidates.is_empty() {
        return;
    }
    // The faces of the objects that are kept, looked at only once a pair is in question.
    let kept_planes: Vec<_> = sums_by(faces, &|i| !small(labels[i]) && labels[i] != NONE)
        .iter()
        .filter(|f| f.pixels >= params.min_patch)
        .filter_map(SurfaceSums::plane)
        .collect();
    let cos_coplanar = params.occluded_angle.cos();
    let in_kept_plane = |l: u32| {
        plane(l).is_some_and(|(centre, normal)| {
            kept_planes.iter().any(|(face_centre, face_normal)| {
                normal.dot(face_normal) >= cos_coplanar
                    && face_normal.dot(&(centre - face_centre)).abs() <= params.occluded_distance
            })
        })
    };
    let pairs: Vec<(u32, u32)> = candidates
        .into_iter()
        .filter(|&(a, b)| !in_kept_plane(a) && !in_kept_plane(b))
        .collect();
    if pairs.is_empty() {
        return;
    }
    // The labels in any pair, numbered for the union-find.
    let mut names: Vec<u32> = pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
    names.sort_unstable();
    names.dedup();
    let index: FxHashMap<u32, u32> = names
        .iter()
        .enumerate()
        .map(|(k, &l)| (l, k as u32))
        .collect();
    let mut uf = UnionFind::new(names.len());
    for &(a, b) in &pairs {
        uf.union(index[&a], index[&b]);
    }
    // The union-find's root is the smallest index, which names the smallest label.
    for l in labels.iter_mut() {
        if small(*l)
            && let Some(&k) = index.get(l)
        {
            *l = names[uf.find(k) as usize];
        }
    }
}
