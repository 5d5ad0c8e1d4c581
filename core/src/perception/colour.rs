//! Patches that are goods of several colours. Region growing follows depth, so the fronts of
//! boxes standing flush, or meeting across an edge that smoothing rounds, can grow into one
//! patch, and that patch then has no dominant colour for `colour_join` to veto with. Such a
//! patch shows one colour per box, each over a convex part of it, since a box's face projects
//! to a convex shape; print on a face (a band, a logo) lies inside the face and so inside the
//! convex hull of the colour around it. [`goods_parts`] finds the patches whose colours keep
//! out of each other's hulls and gives each of their pixels the part it belongs to, for
//! region growing to keep apart when it runs again.

use std::collections::BTreeMap;

use nalgebra::{Point2, Vector3};

use super::organize::{
    DOMINANT_CELL, NONE, Organized, colour_around, counted, distinct_colours, four_neighbours,
};
use super::params::SegmentParams;
use crate::scene::{ON_EDGE, axes_square_to, convex_hull, in_convex};

/// The most colours, and so goods, one patch is cut into.
const MAX_COLOURS: usize = 4;

/// Whether two pixels' parts (from [`goods_parts`]) let them be one surface: they are not
/// two parts of one patch.
pub(super) fn same_part(a: u32, b: u32) -> bool {
    a == b || a == NONE || b == NONE || a / MAX_COLOURS as u32 != b / MAX_COLOURS as u32
}

/// Per pixel, the part of a patch of several goods it is on (`MAX_COLOURS * patch + part`,
/// see [`same_part`]), `NONE` elsewhere; `None` when no patch is several goods. `patches` is
/// region growing's patch of each pixel and `dominant` each patch's dominant colour (a patch
/// with one is one colour).
pub(super) fn goods_parts(
    frame: &Organized,
    patches: &[u32],
    dominant: &[Option<[f32; 2]>],
    params: &SegmentParams,
) -> Option<Vec<u32>> {
    let chroma = frame.chroma.as_ref()?;
    if params.colour_split <= 0.0 || params.colour_join <= 0.0 {
        return None;
    }
    let count = dominant.len();
    // Each patch's pixels, grouped by a counting sort on the label.
    let mut start = vec![0usize; count + 1];
    for &p in patches.iter().filter(|&&p| p != NONE) {
        start[p as usize + 1] += 1;
    }
    for k in 0..count {
        start[k + 1] += start[k];
    }
    let mut next = start.clone();
    let mut pixels = vec![0usize; start[count]];
    for (i, &p) in patches.iter().enumerate().filter(|&(_, &p)| p != NONE) {
        pixels[next[p as usize]] = i;
        next[p as usize] += 1;
    }
    let mut parts = vec![NONE; patches.len()];
    let mut any = false;
    for p in 0..count {
        let own = &pixels[start[p]..start[p + 1]];
        if dominant[p].is_some() || own.len() < 2 * params.min_patch {
            continue;
        }
        let Some(part_of) = colour_parts(frame, chroma, own, params) else {
            continue;
        };
        // Every pixel of the patch takes the part of the nearest pixel that shows a part's
        // colour, through the patch: the blur along a seam goes to one or the other.
        let mut queue: Vec<usize> = Vec::new();
        for (&i, part) in own.iter().zip(&part_of) {
            if let Some(k) = part {
                parts[i] = p as u32 * MAX_COLOURS as u32 + u32::from(*k);
                queue.push(i);
            }
        }
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            for j in four_neighbours(i, frame.width, frame.height) {
                if patches[j] == p as u32 && parts[j] == NONE {
                    parts[j] = parts[i];
                    queue.push(j);
                }
            }
        }
        any = true;
    }
    any.then_some(parts)
}

/// Of a patch's pixels (`own`), which of its colours each shows (an index into them), when
/// the patch is goods of different colours: up to `MAX_COLOURS` colours each `colour_join`
/// from the others and each on at least `min_patch` pixels, together on most of the bright
/// ones, each colour's pixels as wide as a part of a cut face, and none lying inside the
/// convex hull of another's but for `colour_split` of the fewer.
fn colour_parts(
    frame: &Organized,
    chroma: &[[f32; 2]],
    own: &[usize],
    params: &SegmentParams,
) -> Option<Vec<Option<u8>>> {
    let cell = |v: f32| (v / DOMINANT_CELL).floor().clamp(0.0, 255.0) as u16;
    let keys: Vec<u16> = own
        .iter()
        .map(|&i| chroma[i])
        .filter(|c| !c[0].is_nan())
        .map(|c| (cell(c[0]) << 8) | cell(c[1]))
        .collect();
    let bright = keys.len();
    if bright < 2 * params.min_patch {
        return None;
    }
    let cells = counted(keys);
    let around = |k: u16| {
        let count = |r: u64, g: u64| {
            cells
                .binary_search_by_key(&(((r as u16) << 8) | g as u16), |c| c.0)
                .map_or(0, |at| cells[at].1)
        };
        colour_around(u64::from(k >> 8), u64::from(k & 0xff), count).0
    };
    let centre = |k: u16| {
        [
            (f32::from(k >> 8) + 0.5) * DOMINANT_CELL,
            (f32::from(k & 0xff) + 0.5) * DOMINANT_CELL,
        ]
    };
    // The colours, fullest cell first, each from a cell `colour_join` from those before it;
    // a stable sort leaves ties to the lower cell, so nothing hangs on the pixels' order.
    let mut by_count = cells.clone();
    by_count.sort_by_key(|c| std::cmp::Reverse(c.1));
    let mut colours: Vec<[f32; 2]> = Vec::new();
    // A colour gathers the pixels of the cells within `radius` of it, at most the cells of the
    // square around that disc (25 at the default `colour_join`): where even that many cells of
    // a count fall short of `min_patch`, no colour left is a part's.
    let radius = params.colour_side_share * params.colour_join;
    let across = 2 * (radius / DOMINANT_CELL).ceil() as usize + 1;
    let cells_in_reach = across * across;
    for &(k, n) in &by_count {
        if colours.len() == MAX_COLOURS || cells_in_reach * (n as usize) < params.min_patch {
            break;
        }
        let c = centre(k);
        if colours
            .iter()
            .all(|&known| distinct_colours(Some(c), Some(known), params))
        {
            let colour = around(k);
            if colours
                .iter()
                .all(|&known| distinct_colours(Some(colour), Some(known), params))
            {
                colours.push(colour);
            }
        }
    }
    let part_of: Vec<Option<u8>> = own
        .iter()
        .map(|&i| {
            let c = chroma[i];
            if c[0].is_nan() {
                return None;
            }
            colours
                .iter()
                .position(|to| (c[0] - to[0]).hypot(c[1] - to[1]) < radius)
                .map(|k| k as u8)
        })
        .collect();
    let mut shown = vec![0usize; colours.len()];
    for k in part_of.iter().flatten() {
        shown[usize::from(*k)] += 1;
    }
    // Colours on too few pixels to be a face are print or noise: they are no part.
    let parts: Vec<u8> = (0..colours.len() as u8)
        .filter(|&k| shown[usize::from(k)] >= params.min_patch)
        .collect();
    let held: usize = parts.iter().map(|&k| shown[usize::from(k)]).sum();
    if parts.len() < 2 || (held as f32) < params.colour_parts_share * bright as f32 {
        return None;
    }
    let pixels_of = |k: u8| {
        own.iter()
            .zip(&part_of)
            .filter(move |&(_, x)| *x == Some(k))
            .map(|(&i, _)| i)
    };
    // Each part must be as large as a part of a face cut by depth: a band printed along a
    // face's edge is a convex part of its own colour too, but most often a narrow one.
    if parts
        .iter()
        .any(|&k| narrowest_width(frame, pixels_of(k)) < params.flush.min_part_side)
    {
        return None;
    }
    // Each part's hull from the two ends of each row it covers.
    let hull_of = |k: u8| {
        let mut rows: BTreeMap<usize, (usize, usize)> = BTreeMap::new();
        for i in pixels_of(k) {
            let (x, y) = (i % frame.width, i / frame.width);
            let e = rows.entry(y).or_insert((x, x));
            e.0 = e.0.min(x);
            e.1 = e.1.max(x);
        }
        convex_hull(
            rows.iter()
                .flat_map(|(&y, &(lo, hi))| {
                    [
                        Point2::new(lo as f64, y as f64),
                        Point2::new(hi as f64, y as f64),
                    ]
                })
                .collect(),
        )
    };
    let hulls: Vec<Vec<Point2<f64>>> = parts.iter().map(|&k| hull_of(k)).collect();
    for (x, &a) in parts.iter().enumerate() {
        for (y, &b) in parts.iter().enumerate().skip(x + 1) {
            let within = |k: u8, hull: &[Point2<f64>]| {
                pixels_of(k)
                    .filter(|&i| {
                        let p = Point2::new((i % frame.width) as f64, (i / frame.width) as f64);
                        in_convex(hull, &p, ON_EDGE)
                    })
                    .count()
            };
            let overlap = within(a, &hulls[y]) + within(b, &hulls[x]);
            let fewer = shown[usize::from(a)].min(shown[usize::from(b)]);
            if overlap as f32 > params.colour_split * fewer as f32 {
                return None;
            }
        }
    }
    Some(
        part_of
            .into_iter()
            .map(|k| k.filter(|k| parts.contains(k)))
            .collect(),
    )
}

/// The narrowest width (metres) of some pixels' points, in the plane through them square to
/// their mean normal: the least distance between two parallel lines that hold them all.
fn narrowest_width(frame: &Organized, pixels: impl Iterator<Item = usize>) -> f64 {
    let (mut points, mut normal) = (Vec::new(), Vector3::<f64>::zeros());
    for i in pixels.filter(|&i| frame.valid(i)) {
        points.push(frame.points[i].coords.cast::<f64>());
        normal += frame.normals[i].cast::<f64>();
    }
    let Some(normal) = normal.try_normalize(1e-12) else {
        return 0.0;
    };
    let (e1, e2) = axes_square_to(&normal);
    let hull = convex_hull(
        points
            .iter()
            .map(|p| Point2::new(p.dot(&e1), p.dot(&e2)))
            .collect(),
    );
    if hull.len() < 3 {
        return 0.0;
    }
    (0..hull.len())
        .filter_map(|k| {
            let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
            let u = (b - a).try_normalize(1e-12)?;
            Some(
                hull.iter()
                    .map(|p| (u.x * (p.y - a.y) - u.y * (p.x - a.x)).abs())
                    .fold(0.0, f64::max),
            )
        })
        .fold(f64::INFINITY, f64::min)
}
