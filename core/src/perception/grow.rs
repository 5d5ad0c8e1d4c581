//! Region growing (paper 000 IV-B): pixels grow into regions over continuous surfaces with
//! normals within the smoothness limit; small regions, threads and bands join their neighbours;
//! patches meeting at convex edges become objects.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use rustc_hash::FxHashMap;

use super::colour::same_part;
use super::organize::{NONE, Organized, forward_neighbours, four_neighbours, same_chroma};
use super::params::SegmentParams;
use super::patch::{
    BorderLine, Face, SurfaceSums, UnionFind, convexity, core_pixels, deep_pixels, edge_score,
    faces_of_two_boxes, solid_labels,
};

/// Region growing: seeds in order of flatness, each region growing over continuous neighbours
/// whose normal stays within `smoothness` of the region's mean normal (comparing with the mean,
/// not the neighbour, keeps a rounded edge from chaining two faces together). Then small regions
/// join a neighbour, and patches meeting at convex edges join into objects.
/// Returns each pixel's object, its face (the patch it grew in, after small regions joined) and
/// each face's dominant colour (see [`Organized::dominant_colours`]), indexed by face.
pub(super) fn region_growing(
    frame: &Organized,
    foreground: &[bool],
    params: &SegmentParams,
) -> (Vec<u32>, Vec<u32>, Vec<Option<[f32; 2]>>) {
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    // Flatness: how far a pixel's normal is from its neighbours'. Bucketed, so seeds sort in
    // linear time.
    const BUCKETS: usize = 64;
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); BUCKETS];
    for i in 0..n {
        if !foreground[i] || frame.normals[i] == Vector3::zeros() {
            continue;
        }
        let (mut spread, mut k) = (0.0f32, 0);
        for j in four_neighbours(i, w, h) {
            if foreground[j] && frame.normals[j] != Vector3::zeros() {
                spread += 1.0 - frame.normals[i].dot(&frame.normals[j]);
                k += 1;
            }
        }
        let score = if k == 0 { 1.0 } else { spread / k as f32 };
        let b = ((score * 50.0).sqrt() * BUCKETS as f32) as usize;
        buckets[b.min(BUCKETS - 1)].push(i as u32);
    }
    let cos_smooth = params.smoothness.cos();
    let mut region = vec![NONE; n];
    let mut regions: Vec<usize> = Vec::new(); // pixel count per region
    let mut queue: Vec<usize> = Vec::new();
    for seed in buckets.iter().flatten().map(|&s| s as usize) {
        if region[seed] != NONE {
            continue;
        }
        let id = regions.len() as u32;
        region[seed] = id;
        let mut sum = frame.normals[seed];
        queue.clear();
        queue.push(seed);
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            let mean = sum.normalize();
            for j in four_neighbours(i, w, h) {
                if region[j] != NONE || !foreground[j] || frame.normals[j] == Vector3::zeros() {
                    continue;
                }
                if frame.continuous(i, j, params)
                    && frame.same_colour(i, j, params)
                    && frame.parts.as_ref().is_none_or(|p| same_part(p[i], p[j]))
                    && frame.normals[j].dot(&mean) >= cos_smooth
                {
                    region[j] = id;
                    sum += frame.normals[j];
                    queue.push(j);
                }
            }
        }
        regions.push(queue.len());
    }
    // Foreground pixels without a normal take a continuous neighbour's region.
    for _ in 0..2 {
        for i in 0..n {
            if foreground[i]
                && region[i] == NONE
                && let Some(j) = four_neighbours(i, w, h)
                    .find(|&j| region[j] != NONE && frame.continuous(i, j, params))
            {
                region[i] = region[j];
                regions[region[j] as usize] += 1;
            }
        }
    }

    // Borders between regions over continuous pixel pairs.
    let mut borders: FxHashMap<(u32, u32), BorderLine> = FxHashMap::default();
    for i in 0..n {
        let a = region[i];
        if a == NONE {
            continue;
        }
        for j in forward_neighbours(i, w, h) {
            let b = region[j];
            if b != NONE && b != a && frame.continuous(i, j, params) {
                let key = (a.min(b), a.max(b));
                let middle = (frame.points[i].coords + frame.points[j].coords) / 2.0;
                borders.entry(key).or_default().add(&middle);
            }
        }
    }
    let count = regions.len();
    let mut uf = UnionFind::new(count);
    // Small regions (rounded edges, noise) join the neighbour they share the longest border
    // with, smallest first, so that a run of small pieces ends up in the large patch beside it.
    let mut adjacent: Vec<Vec<(u32, usize)>> = vec![Vec::new(); count];
    for (&(a, b), line) in &borders {
        let len = line.count;
        adjacent[a as usize].push((b, len));
        adjacent[b as usize].push((a, len));
    }
    for list in &mut adjacent {
        list.sort_unstable_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
    }
    // So do bands nowhere `sliver_width` wide, however long: the strip of in-between normals
    // that smoothing leaves along a box's edge would otherwise stand between the box's faces,
    // meeting each of them flat, and keep them apart.
    let wide_enough = solid_labels(&region, w, h, params.sliver_width);
    let mut solid: Vec<bool> = (0..count as u32)
        .map(|r| params.sliver_width <= 1 || wide_enough.get(&r).copied().unwrap_or(false))
        .collect();
    let mut size = regions.clone();
    let mut small: Vec<u32> = (0..count as u32)
        .filter(|&r| regions[r as usize] < params.min_patch || !solid[r as usize])
        .collect();
    small.sort_unstable_by_key(|&r| (regions[r as usize], r));
    // With colour, a small region joins only a neighbour of its colour: a sliver of another
    // box's face showing beside this one is not noise on it.
    let colours = frame.region_colours(&region, count);
    let alike = |a: u32, b: u32| same_chroma(colours[a as usize], colours[b as usize], params);
    let mut surfaces = vec![SurfaceSums::default(); count];
    for (i, &r) in region.iter().enumerate() {
        if r != NONE {
            surfaces[r as usize].add(frame, i);
        }
    }
    // Nor does it join the neighbour when it meets it in a hollow at a sharp turn, both with
    // normals enough to tell: that is another surface, a face of a small box behind or on the
    // neighbour, not noise on it. It then joins only another small piece beside it (more of
    // that small box), never the next patch, which it meets no better. Pieces of a few pixels
    // have normals too noisy to judge.
    let meets_in_hollow = |a: &SurfaceSums, b: &SurfaceSums| match (a.plane(), b.plane()) {
        (Some((ca, na)), Some((cb, nb))) => {
            a.with_normal.min(b.with_normal) >= params.hollow_pixels
                && na.dot(&nb) < params.hollow_turn.cos()
                && convexity(&ca, &na, &cb, &nb, params.parallel) < -params.small_hollow
        }
        _ => false,
    };
    for r in small {
        let root = uf.find(r);
        if size[root as usize] >= params.min_patch && solid[root as usize] {
            continue;
        }
        let mut neighbours = adjacent[r as usize]
            .iter()
            .filter(|&&(n, _)| alike(r, n))
            .map(|&(n, _)| uf.find(n))
            .filter(|&n| n != root);
        let apart = |n: u32| meets_in_hollow(&surfaces[root as usize], &surfaces[n as usize]);
        let target = match neighbours.next() {
            Some(n) if apart(n) => {
                neighbours.find(|&m| size[m as usize] < params.min_patch && !apart(m))
            }
            other => other,
        };
        if let Some(other) = target {
            let total = size[root as usize] + size[other as usize];
            let any_solid = solid[root as usize] || solid[other as usize];
            let sums = surfaces[root as usize].merged(&surfaces[other as usize]);
            uf.union(root, other);
            let joined = uf.find(root) as usize;
            size[joined] = total;
            solid[joined] = any_solid;
            surfaces[joined] = sums;
        }
    }
    // Patches are the regions after absorption: a face that noise broke into small pieces is
    // one patch now, and is judged by its whole centroid, normal and border.
    let patch: Vec<u32> = (0..count as u32).map(|r| uf.find(r)).collect();
    // A thread's pixels take the root region of the patch they go to, so the patches stand as
    // they are and only their borders change.
    let moved = give_threads_away(&mut region, &patch, &size, w, h, params);
    recount_borders(&mut borders, &moved, &region, frame, params);
    let mut stats = vec![(Vector3::<f32>::zeros(), Vector3::<f32>::zeros(), 0usize); count];
    for i in 0..n {
        if region[i] != NONE && frame.normals[i] != Vector3::zeros() {
            let s = &mut stats[patch[region[i] as usize] as usize];
            s.0 += frame.points[i].coords;
            s.1 += frame.normals[i];
            s.2 += 1;
        }
    }
    let patch_image: Vec<u32> = region
        .iter()
        .map(|&r| if r == NONE { NONE } else { patch[r as usize] })
        .collect();
    let deep = deep_pixels(&patch_image, count, w, h, params.deep_width);
    let dominant = frame.dominant_colours(&patch_image, count);
    let mut patch_borders: BTreeMap<(u32, u32), BorderLine> = BTreeMap::new();
    for (&(a, b), line) in &borders {
        let (pa, pb) = (patch[a as usize], patch[b as usize]);
        if pa != pb {
            patch_borders
                .entry((pa.min(pb), pa.max(pb)))
                .or_default()
                .merge(line);
        }
    }
    let mut convex: Vec<(f32, u32, u32)> = Vec::new();
    for ((a, b), line) in &patch_borders {
        let (a, b) = (*a, *b);
        let len = line.count;
        let (sa, sb) = (stats[a as usize], stats[b as usize]);
        if size[a as usize] < params.min_patch
            || size[b as usize] < params.min_patch
            || len < params.min_border
            || sa.2 == 0
            || sb.2 == 0
        {
            continue;
        }
        let (ca, na) = (sa.0 / sa.2 as f32, sa.1.normalize());
        let (cb, nb) = (sb.0 / sb.2 as f32, sb.1.normalize());
        let score = edge_score(&ca, &na, &cb, &nb, line, params);
        if score >= params.convexity {
            convex.push((score, a, b));
        }
    }
    // Most convex edges first. A box shows each of its faces' directions once, so two objects
    // do not join when that would put two parallel faces into one: the top that two boxes of
    // one height share in depth joins one of their fronts, not both. Parallel faces within
    // `occluded_distance` of one plane are the exception: they are one face that something in
    // front cut in two. Nor do they join when two faces would meet at an oblique angle, as
    // the fronts of two such boxes turned differently do.
    convex.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut faces: FxHashMap<u32, Vec<Face>> = FxHashMap::default();
    let plane_of = |p: u32| {
        let s = stats[p as usize];
        Face {
            centre: s.0 / s.2 as f32,
            normal: s.1.normalize(),
            deep: deep[p as usize],
            colour: dominant[p as usize],
        }
    };
    for (_, a, b) in convex {
        let (ra, rb) = (uf.find(a), uf.find(b));
        if ra == rb {
            continue;
        }
        let face = |r: u32, p: u32| faces.get(&r).cloned().unwrap_or_else(|| vec![plane_of(p)]);
        let (fa, fb) = (face(ra, a), face(rb, b));
        let clash = faces_of_two_boxes(&fa, &fb, params);
        if clash {
            continue;
        }
        uf.union(ra, rb);
        let mut joined = fa;
        joined.extend(fb);
        faces.remove(&ra);
        faces.remove(&rb);
        faces.insert(uf.find(ra), joined);
    }
    let patches = Patches {
        of: &patch,
        size: &size,
        deep: &deep,
    };
    let surface_of = |p: u32| (stats[p as usize].2 > 0).then(|| plane_of(p));
    join_across_bands(
        &mut uf,
        &mut faces,
        &patches,
        &patch_borders,
        &surface_of,
        &alike,
        params,
    );
    let face_of = |r: u32| faces.get(&r).cloned().unwrap_or_else(|| vec![plane_of(r)]);
    join_bands(&mut uf, &patches, &borders, &face_of, &alike, params);
    let objects = region
        .iter()
        .map(|&r| if r == NONE { NONE } else { uf.find(r) })
        .collect();
    (objects, patch_image, dominant)
}

/// Region growing's patches, indexed by region: the patch (root region) each region is in,
/// and for each patch's root its pixels and its pixels deep inside it.
pub(super) struct Patches<'a> {
    pub(super) of: &'a [u32],
    pub(super) size: &'a [usize],
    pub(super) deep: &'a [usize],
}

/// Bands join the object they border most. A band is an object smaller than `band_pixels`
/// with no pixel deep inside any of its faces: a top seen at a grazing angle, or the edge of a
/// face where smoothing mixed its normals with the next face's. Its normal and centroid are too
/// unsure for the convex-edge test, which then leaves it apart: a box's front strip below its
/// top, a top strip under a box resting on it. It joins along its length, across a border of
/// at least one pixel per `band_width` of its pixels, an object that has pixels deep inside
/// its faces, and only when their faces could be one box's, their edge is no hollow (see
/// `band_hollow`) and, with colour, they show one colour. A sliver of a box behind, seen
/// past another, has no such border: depth jumps between it and what hides the rest.
pub(super) fn join_bands(
    uf: &mut UnionFind,
    patches: &Patches,
    borders: &FxHashMap<(u32, u32), BorderLine>,
    faces_of: &dyn Fn(u32) -> Vec<Face>,
    alike: &dyn Fn(u32, u32) -> bool,
    params: &SegmentParams,
) {
    // Objects as they stand before any band joins: their pixels, their deep pixels, and the
    // border each pair shares.
    let mut pixels: FxHashMap<u32, usize> = FxHashMap::default();
    let mut deep_pixels: FxHashMap<u32, usize> = FxHashMap::default();
    for (p, &root) in patches.of.iter().enumerate() {
        if root as usize == p {
            let object = uf.find(root);
            *pixels.entry(object).or_default() += patches.size[p];
            *deep_pixels.entry(object).or_default() += patches.deep[p];
        }
    }
    let mut shared: FxHashMap<u32, BTreeMap<u32, usize>> = FxHashMap::default();
    for (&(a, b), line) in borders {
        let (oa, ob) = (
            uf.find(patches.of[a as usize]),
            uf.find(patches.of[b as usize]),
        );
        if oa != ob {
            *shared.entry(oa).or_default().entry(ob).or_default() += line.count;
            *shared.entry(ob).or_default().entry(oa).or_default() += line.count;
        }
    }
    let mut bands: Vec<u32> = pixels
        .iter()
        .filter(|&(object, &n)| n < params.band_pixels && deep_pixels[object] == 0)
        .map(|(&object, _)| object)
        .collect();
    bands.sort_unstable();
    for band in bands {
        let Some(neighbours) = shared.get(&band) else {
            continue;
        };
        // The longest border wins; between borders of one length, the lower object.
        let along = neighbours
            .iter()
            .filter(|&(other, &len)| {
                len >= params.min_border
                    && len * params.band_width >= pixels[&band]
                    && deep_pixels.get(other).is_some_and(|&d| d > 0)
            })
            .max_by_key(|&(&other, &len)| (len, std::cmp::Reverse(other)));
        let Some((&other, _)) = along else {
            continue;
        };
        let (band_faces, other_faces) = (faces_of(band), faces_of(other));
        // Mildly concave at worst, as noise makes an edge band's centroid, against a face of
        // the object whose normal is sure: the side of a box leaning on another box meets that
        // box's front in a hollow.
        let bends_with = band_faces.iter().all(|b| {
            other_faces.iter().filter(|f| f.deep > 0).any(|f| {
                convexity(&b.centre, &b.normal, &f.centre, &f.normal, params.parallel)
                    >= -params.band_hollow
            })
        });
        if bends_with
            && alike(band, other)
            && !faces_of_two_boxes(&band_faces, &other_faces, params)
        {
            uf.union(band, other);
        }
    }
}

/// Joins two objects that meet across an edge band. Where a box's top meets its front, the
/// rounded edge gives a band of its own whose normal lies between theirs; the band joins the
/// front across a convex edge, and the top, which borders only the band, meets it at an edge
/// too flat for the convex-edge test and stays apart. A band here is a patch smaller than
/// `band_pixels` with no pixel deep inside it, already in an object with other faces. It
/// brings in a neighbouring patch that has deep pixels when it bends with that patch (an edge
/// no hollow, see `band_hollow`), a deep face of its object meets the patch across a convex
/// edge along the band's border with it, the two objects' faces could be one box's and, with
/// colour, the band and the patch show one colour.
pub(super) fn join_across_bands(
    uf: &mut UnionFind,
    faces: &mut FxHashMap<u32, Vec<Face>>,
    patches: &Patches,
    borders: &BTreeMap<(u32, u32), BorderLine>,
    surface_of: &dyn Fn(u32) -> Option<Face>,
    alike: &dyn Fn(u32, u32) -> bool,
    params: &SegmentParams,
) {
    let (size, deep) = (patches.size, patches.deep);
    let big_enough = |p: u32| size[p as usize] >= params.min_patch;
    for (&(a, b), line) in borders {
        if line.count < params.min_border {
            continue;
        }
        for (band, other) in [(a, b), (b, a)] {
            let is_band = deep[band as usize] == 0 && size[band as usize] < params.band_pixels;
            if !is_band || deep[other as usize] == 0 || !big_enough(band) || !big_enough(other) {
                continue;
            }
            let (Some(band_face), Some(other_face)) = (surface_of(band), surface_of(other)) else {
                continue;
            };
            let (x, y) = (uf.find(band), uf.find(other));
            let bends_with = convexity(
                &band_face.centre,
                &band_face.normal,
                &other_face.centre,
                &other_face.normal,
                params.parallel,
            ) >= -params.band_hollow;
            if x == y || !bends_with || !alike(band, other) {
                continue;
            }
            let Some(band_object) = faces.get(&x).filter(|f| f.len() >= 2).cloned() else {
                continue;
            };
            let across = band_object.iter().filter(|f| f.deep > 0).any(|f| {
                edge_score(
                    &f.centre,
                    &f.normal,
                    &other_face.centre,
                    &other_face.normal,
                    line,
                    params,
                ) >= params.convexity
            });
            let other_object = faces.get(&y).cloned().unwrap_or_else(|| vec![other_face]);
            if !across || faces_of_two_boxes(&band_object, &other_object, params) {
                continue;
            }
            uf.union(x, y);
            let mut joined = band_object;
            joined.extend(other_object);
            faces.remove(&x);
            faces.remove(&y);
            faces.insert(uf.find(x), joined);
        }
    }
}

/// Gives each thread of a patch to the patch beside it: a connected piece nowhere `width`
/// pixels wide that runs between two other patches, bordering them more than it borders its
/// own patch's body or empty space. Region growing follows the band of in-between normals along
/// a box's edge, so a front can reach up the crease between two faces of a box standing on it.
/// The border that thread gives the lower front with each upper face runs along their crease,
/// as the border between two faces of one box does, and the two boxes would join. Returns
/// the pixels given away, each with the region it had.
pub(super) fn give_threads_away(
    region: &mut [u32],
    patch: &[u32],
    size: &[usize],
    w: usize,
    h: usize,
    params: &SegmentParams,
) -> Vec<(usize, u32)> {
    let (width, min_patch) = (params.sliver_width, params.min_patch);
    let mut moved = Vec::new();
    if width <= 1 {
        return moved;
    }
    let labels: Vec<u32> = region
        .iter()
        .map(|&r| if r == NONE { NONE } else { patch[r as usize] })
        .collect();
    let reach = (width / 2) as isize;
    let core = core_pixels(&labels, w, h, width);
    // A pixel is part of its patch's body when a core pixel of the patch lies within `reach`
    // across or down: the patch opened by that cross.
    let body = |i: usize| {
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        (-reach..=reach).any(|d| {
            [(x + d, y), (x, y + d)].iter().any(|&(a, b)| {
                a >= 0 && b >= 0 && (a as usize) < w && (b as usize) < h && {
                    let j = b as usize * w + a as usize;
                    core[j] && labels[j] == labels[i]
                }
            })
        })
    };
    let thin: Vec<bool> = (0..w * h)
        .map(|i| labels[i] != NONE && !core[i] && !body(i))
        .collect();
    let mut seen = vec![false; w * h];
    let mut queue = Vec::new();
    for start in 0..w * h {
        if !thin[start] || seen[start] {
            continue;
        }
        let old = labels[start];
        queue.clear();
        queue.push(start);
        seen[start] = true;
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            for j in four_neighbours(i, w, h) {
                if thin[j] && !seen[j] && labels[j] == old {
                    seen[j] = true;
                    queue.push(j);
                }
            }
        }
        if queue.len() < params.min_thread_pixels
            || queue.len() * params.patch_per_thread > size[old as usize]
        {
            continue;
        }
        // Border pairs with the patch's body, with empty space, and with each patch large
        // enough to be a face.
        let (mut own, mut nothing) = (0usize, 0usize);
        let mut by_patch: FxHashMap<u32, usize> = FxHashMap::default();
        for &i in &queue {
            for j in four_neighbours(i, w, h) {
                if labels[j] == NONE {
                    nothing += 1;
                } else if labels[j] == old {
                    own += usize::from(!thin[j]);
                } else if size[labels[j] as usize] >= min_patch {
                    *by_patch.entry(labels[j]).or_default() += 1;
                }
            }
        }
        let mut sides: Vec<(usize, u32)> = by_patch.into_iter().map(|(p, n)| (n, p)).collect();
        sides.sort_unstable_by(|a, b| b.cmp(a));
        // Between two faces: each borders it along much of its length, together twice as much
        // as the rest; a strip along one face is a rim of its own patch.
        let [(first, target), (second, _), ..] = sides[..] else {
            continue;
        };
        if first + second < 2 * (own + nothing) || 3 * second < first {
            continue;
        }
        for &i in &queue {
            moved.push((i, region[i]));
            region[i] = target;
        }
    }
    moved
}

/// Counts the region borders along `moved` pixels (each with the region it had) again: the
/// pairs they are in leave the border they were on and join the one they are on now.
pub(super) fn recount_borders(
    borders: &mut FxHashMap<(u32, u32), BorderLine>,
    moved: &[(usize, u32)],
    region: &[u32],
    frame: &Organized,
    params: &SegmentParams,
) {
    let had: FxHashMap<usize, u32> = moved.iter().copied().collect();
    let before = |k: usize| had.get(&k).copied().unwrap_or(region[k]);
    let key = |a: u32, b: u32| (a != NONE && b != NONE && a != b).then(|| (a.min(b), a.max(b)));
    // In the order the pixels moved, so that the sums come out the same from run to run.
    for &(i, _) in moved {
        for j in four_neighbours(i, frame.width, frame.height) {
            // A pair of two moved pixels is counted from its first.
            if had.contains_key(&j) && j < i {
                continue;
            }
            // Borders were counted with the earlier pixel of each pair first.
            let (lo, hi) = (i.min(j), i.max(j));
            if !frame.continuous(lo, hi, params) {
                continue;
            }
            let middle = (frame.points[lo].coords + frame.points[hi].coords) / 2.0;
            if let Some(old) = key(before(lo), before(hi))
                && let Some(line) = borders.get_mut(&old)
            {
                line.remove(&middle);
                if line.count == 0 {
                    borders.remove(&old);
                }
            }
            if let Some(new) = key(region[lo], region[hi]) {
                borders.entry(new).or_default().add(&middle);
            }
        }
    }
}
