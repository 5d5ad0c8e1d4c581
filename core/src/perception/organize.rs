//! The organized cloud: each pixel's world point, smoothed normal, footprint and chromaticity,
//! on the image grid the per-pixel stages walk.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::cloud;
use super::params::SegmentParams;
use crate::scene::{Camera, DepthImage, RgbImage};

pub(super) const NONE: u32 = u32::MAX;

/// The organized view of a frame: a smoothed point and a normal for every pixel with a return.
pub(super) struct Organized {
    pub(super) width: usize,
    pub(super) height: usize,
    /// World point per pixel; NaN where there is no return.
    pub(super) points: Vec<Point3<f32>>,
    /// Unit normal facing the camera; zero where unknown.
    pub(super) normals: Vec<Vector3<f32>>,
    /// Metres per pixel at each pixel's depth.
    pub(super) footprint: Vec<f32>,
    /// The camera's position, world frame.
    pub(super) eye: Point3<f32>,
    /// Chromaticity (red and green shares of r + g + b) per pixel, from a colour image
    /// registered to the depth; None without one, NaN where a pixel is too dark to tell.
    pub(super) chroma: Option<Vec<[f32; 2]>>,
    /// Whether neighbouring pixels and regions are compared by colour (`colour_jump` above 0);
    /// `chroma` may be there for dominant colours alone.
    pub(super) pixel_colour: bool,
    /// `SegmentParams::dominant_pixels` and `dominant_share`.
    pub(super) dominant_pixels: u32,
    pub(super) dominant_share: f32,
    /// The part of a patch of several goods each pixel is on (see [`goods_parts`]), when
    /// region growing runs again to keep such patches' parts apart.
    pub(super) parts: Option<Vec<u32>>,
    /// Each pixel's line of sight, for pixels with no return too.
    pub(super) unproject: cloud::Unprojection,
    /// The farthest depth the frame's encoding holds (an 8-bit image over a known range), when
    /// there is one: a pixel with no return then saw nothing nearer, or a surface too dark.
    pub(super) range_limit: Option<f32>,
}

impl Organized {
    pub(super) fn valid(&self, i: usize) -> bool {
        !self.points[i].x.is_nan()
    }

    /// Whether neighbouring pixels lie on one surface. Each point must lie near the other's
    /// tangent plane: a face seen at a grazing angle spreads its pixels' points far apart but
    /// keeps them in its plane, while across a depth jump the nearer surface's plane is missed
    /// by the whole jump. Without a normal, plain distance decides.
    pub(super) fn continuous(&self, i: usize, j: usize, params: &SegmentParams) -> bool {
        let limit = params.continuity + params.continuity_per_pixel * self.footprint[i];
        let d = self.points[j] - self.points[i];
        let (ni, nj) = (self.normals[i], self.normals[j]);
        if ni == Vector3::zeros() || nj == Vector3::zeros() {
            return d.norm_squared() <= limit * limit;
        }
        d.norm() <= params.max_gap && ni.dot(&d).abs() <= limit && nj.dot(&d).abs() <= limit
    }

    /// Mean chromaticity of each of `count` regions, None where colour is off or the region
    /// is too dark throughout to tell.
    pub(super) fn region_colours(&self, region: &[u32], count: usize) -> Vec<Option<[f32; 2]>> {
        let Some(chroma) = self.chroma.as_ref().filter(|_| self.pixel_colour) else {
            return vec![None; count];
        };
        let mut sums = vec![([0.0f32; 2], 0usize); count];
        for (&r, c) in region.iter().zip(chroma) {
            if r != NONE && !c[0].is_nan() {
                let s = &mut sums[r as usize];
                s.0[0] += c[0];
                s.0[1] += c[1];
                s.1 += 1;
            }
        }
        sums.into_iter()
            .map(|(sum, n)| (n > 0).then(|| [sum[0] / n as f32, sum[1] / n as f32]))
            .collect()
    }

    /// The dominant chromaticity of each of `count` labels: the colour most of its pixels
    /// show, from the fullest cell of a coarse histogram and the cells around it. None where
    /// colour is off, where fewer than `dominant_pixels` pixels are bright enough, or where no
    /// colour holds `dominant_share` of them (a patch mostly print, or the band along the seam
    /// of two boxes, half one colour and half the other).
    pub(super) fn dominant_colours(&self, labels: &[u32], count: usize) -> Vec<Option<[f32; 2]>> {
        let Some(chroma) = &self.chroma else {
            return vec![None; count];
        };
        let cell = |v: f32| (v / DOMINANT_CELL).floor().clamp(0.0, 255.0) as u64;
        // Each pixel as its label and histogram cell in one sortable key: sorted, a label's
        // cells lie together in cell order, counted as runs.
        let key = |l: u64, r: u64, g: u64| (l << 16) | (r << 8) | g;
        let keys: Vec<u64> = labels
            .iter()
            .zip(chroma)
            .filter(|&(&l, c)| l != NONE && !c[0].is_nan())
            .map(|(&l, c)| key(u64::from(l), cell(c[0]), cell(c[1])))
            .collect();
        let cells = counted(keys);
        let mut bright = vec![0u32; count];
        // The fullest cell of each label; ties go to the lower cell, which comes first.
        let mut fullest: Vec<Option<(u32, u64)>> = vec![None; count];
        for &(k, n) in &cells {
            let l = (k >> 16) as usize;
            bright[l] += n;
            if fullest[l].is_none_or(|(m, _)| n > m) {
                fullest[l] = Some((n, k));
            }
        }
        fullest
            .iter()
            .enumerate()
            .map(|(l, best)| {
                let (_, k) = (*best)?;
                let (colour, n) = colour_around((k >> 8) & 0xff, k & 0xff, |r, g| {
                    cells
                        .binary_search_by_key(&key(l as u64, r, g), |c| c.0)
                        .map_or(0, |at| cells[at].1)
                });
                (bright[l] >= self.dominant_pixels
                    && n as f32 >= self.dominant_share * bright[l] as f32)
                    .then_some(colour)
            })
            .collect()
    }

    /// Whether neighbouring pixels show one colour, as far as the colour image tells.
    pub(super) fn same_colour(&self, i: usize, j: usize, params: &SegmentParams) -> bool {
        // No chromaticities without a colour image or with `colour_jump` 0.
        let Some(chroma) = self.chroma.as_ref().filter(|_| self.pixel_colour) else {
            return true;
        };
        let (a, b) = (chroma[i], chroma[j]);
        let d = (a[0] - b[0]).hypot(a[1] - b[1]);
        // NaN (too dark) compares false, and says nothing against joining.
        d.is_nan() || d < params.colour_jump
    }
}

/// Whether two mean chromaticities are one colour; unknown ones (no colour, too dark) say
/// nothing against it.
pub(super) fn same_chroma(
    a: Option<[f32; 2]>,
    b: Option<[f32; 2]>,
    params: &SegmentParams,
) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => (x[0] - y[0]).hypot(x[1] - y[1]) < params.colour_jump,
        _ => true,
    }
}

/// Each distinct key once, in order, with how often it occurs.
pub(super) fn counted<K: Ord + Copy>(mut keys: Vec<K>) -> Vec<(K, u32)> {
    keys.sort_unstable();
    let mut runs: Vec<(K, u32)> = Vec::new();
    for k in keys {
        match runs.last_mut() {
            Some((last, n)) if *last == k => *n += 1,
            _ => runs.push((k, 1)),
        }
    }
    runs
}

/// The mean chromaticity of the histogram cell (`r`, `g`) and its eight neighbours, weighted by
/// the pixels `count` gives each cell, and how many pixels that is.
pub(super) fn colour_around(r: u64, g: u64, count: impl Fn(u64, u64) -> u32) -> ([f32; 2], u32) {
    let (mut sum, mut n) = ([0.0f32; 2], 0u32);
    for cr in r.saturating_sub(1)..=(r + 1).min(255) {
        for cg in g.saturating_sub(1)..=(g + 1).min(255) {
            let k = count(cr, cg);
            sum[0] += k as f32 * (cr as f32 + 0.5) * DOMINANT_CELL;
            sum[1] += k as f32 * (cg as f32 + 0.5) * DOMINANT_CELL;
            n += k;
        }
    }
    ([sum[0] / n as f32, sum[1] / n as f32], n)
}

/// The side of a cell of the chromaticity histogram that finds a patch's dominant colour.
pub(super) const DOMINANT_CELL: f32 = 0.01;

/// Whether two dominant colours (see [`Organized::dominant_colours`]) belong to two objects;
/// unknown ones say nothing.
pub(super) fn distinct_colours(
    a: Option<[f32; 2]>,
    b: Option<[f32; 2]>,
    params: &SegmentParams,
) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => {
            params.colour_join > 0.0 && (x[0] - y[0]).hypot(x[1] - y[1]) >= params.colour_join
        }
        _ => false,
    }
}

pub(super) fn chromaticity(colour: &RgbImage, min_brightness: f32) -> Vec<[f32; 2]> {
    colour
        .pixels()
        .map(|p| {
            let [r, g, b] = p.0.map(f32::from);
            let sum = r + g + b;
            if sum < min_brightness {
                [f32::NAN; 2]
            } else {
                [r / sum, g / sum]
            }
        })
        .collect()
}

pub(super) fn smooth_depth(depth: &DepthImage, radius: u32, jump: f32) -> Vec<f32> {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    let raw = depth.as_raw();
    let r = radius as usize;
    let mut out = vec![0.0f32; raw.len()];
    // Rows are independent: each reads the raw depth only.
    out.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            let rows = y.saturating_sub(r)..=(y + r).min(h - 1);
            for (x, smoothed) in row.iter_mut().enumerate() {
                let d0 = raw[y * w + x];
                if d0 <= 0.0 {
                    continue;
                }
                let (mut sum, mut n) = (0.0f32, 0u32);
                for yy in rows.clone() {
                    for &d in &raw[yy * w + x.saturating_sub(r)..=yy * w + (x + r).min(w - 1)] {
                        if d > 0.0 && (d - d0).abs() < jump {
                            sum += d;
                            n += 1;
                        }
                    }
                }
                *smoothed = sum / n as f32;
            }
        });
    out
}

pub(super) fn organize(
    depth: &DepthImage,
    colour: Option<&RgbImage>,
    camera: &Camera,
    params: &SegmentParams,
) -> Organized {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    let smoothed = smooth_depth(depth, params.smoothing_radius, params.smoothing_jump);
    let unproject = cloud::Unprojection::new(camera);
    let nan = Point3::new(f32::NAN, f32::NAN, f32::NAN);
    let (points, footprint): (Vec<_>, Vec<_>) = smoothed
        .par_iter()
        .enumerate()
        .map(|(i, &z)| {
            if z > 0.0 && z.is_finite() {
                let point = unproject.point((i % w) as f32, (i / w) as f32, z);
                (point, unproject.footprint(z))
            } else {
                (nan, 0.0)
            }
        })
        .unzip();
    let eye = unproject.eye();
    let r = params.normal_radius as usize;
    let normals: Vec<Vector3<f32>> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if points[i].x.is_nan() {
                return Vector3::zeros();
            }
            // Central differences where both sides have a return, one-sided otherwise.
            let pick = |a: Option<usize>, b: Option<usize>| -> Option<Vector3<f32>> {
                let ok = |j: &usize| !points[*j].x.is_nan();
                match (a.filter(ok), b.filter(ok)) {
                    (Some(a), Some(b)) => Some(points[b] - points[a]),
                    (Some(a), None) => Some(points[i] - points[a]),
                    (None, Some(b)) => Some(points[b] - points[i]),
                    (None, None) => None,
                }
            };
            let du = pick(
                x.checked_sub(r).map(|xx| y * w + xx),
                (x + r < w).then(|| y * w + x + r),
            );
            let dv = pick(
                y.checked_sub(r).map(|yy| yy * w + x),
                (y + r < h).then(|| (y + r) * w + x),
            );
            let (Some(du), Some(dv)) = (du, dv) else {
                return Vector3::zeros();
            };
            let n = du.cross(&dv);
            let len = n.norm();
            if len <= 0.0 {
                return Vector3::zeros();
            }
            let n = n / len;
            if n.dot(&(eye - points[i])) < 0.0 {
                -n
            } else {
                n
            }
        })
        .collect();
    Organized {
        width: w,
        height: h,
        points,
        normals,
        footprint,
        eye,
        chroma: colour
            .filter(|c| {
                (params.colour_jump > 0.0 || params.colour_join > 0.0)
                    && c.dimensions() == depth.dimensions()
            })
            .map(|c| chromaticity(c, params.min_brightness)),
        dominant_pixels: params.dominant_pixels,
        dominant_share: params.dominant_share,
        pixel_colour: params.colour_jump > 0.0,
        parts: None,
        unproject,
        range_limit: None,
    }
}

/// Neighbours right and below, so that every 4-neighbour pair is visited once.
pub(super) fn forward_neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % w, i / w);
    [(x + 1 < w).then_some(i + 1), (y + 1 < h).then_some(i + w)]
        .into_iter()
        .flatten()
}

pub(super) fn four_neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % w, i / w);
    [
        (x > 0).then(|| i - 1),
        (x + 1 < w).then_some(i + 1),
        (y > 0).then(|| i - w),
        (y + 1 < h).then_some(i + w),
    ]
    .into_iter()
    .flatten()
}
