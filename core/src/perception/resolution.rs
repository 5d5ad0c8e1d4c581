//! Segmentation works at one resolution, about 640 x 480 pixels, whatever the camera gives: its
//! pixel counts and widths (`min_object`, `sliver_width`, ...) then mean the same share of the
//! view on every sensor, and a 1280 x 1024 frame costs what a 640 x 512 one does. The masks go
//! back to the frame's own size.

use rayon::prelude::*;

use crate::scene::{Camera, DepthImage, Intrinsics, LabelImage, RgbImage};

/// The whole number of camera pixels per working pixel along each side for a working area of
/// `working_pixels` (`SegmentParams::working_pixels`; 1: the frame is used as it is).
pub fn factor(width: u32, height: u32, working_pixels: f64) -> u32 {
    let ratio = (f64::from(width) * f64::from(height) / working_pixels).sqrt();
    (ratio.round() as u32).clamp(1, width.min(height).max(1))
}

/// A frame reduced by `k` on each side: each block of k x k pixels keeps the median of its
/// returns (a mean would invent points between a box and what lies behind it).
pub fn reduce_depth(depth: &DepthImage, k: u32) -> DepthImage {
    let (w, h) = (depth.width() / k, depth.height() / k);
    let mut reduced = DepthImage::new(w, h);
    reduced
        .par_chunks_mut(w.max(1) as usize)
        .enumerate()
        .for_each_init(
            || Vec::with_capacity((k * k) as usize),
            |block, (y, row)| {
                let y = y as u32;
                for (x, out) in row.iter_mut().enumerate() {
                    let x = x as u32;
                    block.clear();
                    for yy in y * k..(y + 1) * k {
                        for xx in x * k..(x + 1) * k {
                            let z = depth.get_pixel(xx, yy).0[0];
                            if z > 0.0 && z.is_finite() {
                                block.push(z);
                            }
                        }
                    }
                    // Half the block or more must return, or the reduced pixel is a hole as
                    // most of it is.
                    if block.len() * 2 >= (k * k) as usize {
                        let mid = block.len() / 2;
                        block.select_nth_unstable_by(mid, f32::total_cmp);
                        *out = block[mid];
                    }
                }
            },
        );
    reduced
}

/// The colour of each block, averaged.
pub fn reduce_colour(colour: &RgbImage, k: u32) -> RgbImage {
    let (w, h) = (colour.width() / k, colour.height() / k);
    let (k, stride) = (k as usize, colour.width() as usize * 3);
    let raw = colour.as_raw();
    let mut reduced = RgbImage::new(w, h);
    reduced
        .par_chunks_mut((w as usize * 3).max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.chunks_exact_mut(3).enumerate() {
                let mut sum = [0u32; 3];
                for yy in y * k..(y + 1) * k {
                    let start = yy * stride + x * k * 3;
                    for pixel in raw[start..start + k * 3].chunks_exact(3) {
                        for (s, &c) in sum.iter_mut().zip(pixel) {
                            *s += u32::from(c);
                        }
                    }
                }
                for (o, s) in out.iter_mut().zip(sum) {
                    *o = (s / (k * k) as u32) as u8;
                }
            }
        });
    reduced
}

/// The same camera seeing the reduced image: pixel centres move with the blocks.
pub fn reduce_camera(camera: &Camera, k: u32) -> Camera {
    let s = f64::from(k);
    let i = camera.intrinsics;
    Camera {
        width: camera.width / k,
        height: camera.height / k,
        intrinsics: Intrinsics {
            fx: i.fx / s,
            fy: i.fy / s,
            cx: (i.cx + 0.5) / s - 0.5,
            cy: (i.cy + 0.5) / s - 0.5,
        },
        pose: camera.pose,
    }
}

/// Masks found on the reduced frame (`small`, from [`reduce_depth`]), at the full frame's size:
/// each pixel takes its block's label, unless its own return lies farther than `jump` from the
/// block's (it is then the background, or another object, seen past the edge).
pub fn expand_masks(
    reduced: &LabelImage,
    small: &DepthImage,
    depth: &DepthImage,
    k: u32,
    jump: f32,
) -> LabelImage {
    let (rw, rh) = reduced.dimensions();
    let mut expanded = LabelImage::new(depth.width(), depth.height());
    expanded
        .par_chunks_mut(depth.width().max(1) as usize)
        .enumerate()
        .for_each(|(y, row)| {
            let y = y as u32;
            for (x, out) in row.iter_mut().enumerate() {
                let x = x as u32;
                let (bx, by) = ((x / k).min(rw - 1), (y / k).min(rh - 1));
                let label = reduced.get_pixel(bx, by).0[0];
                let z = depth.get_pixel(x, y).0[0];
                let zb = small.get_pixel(bx, by).0[0];
                // A pixel off its block's depth is the edge of something else, not the label's.
                if !(label != 0 && z > 0.0 && zb > 0.0 && (z - zb).abs() > jump) {
                    *out = label;
                }
            }
        });
    expanded
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Shelf;

    const W: f64 = 640.0 * 480.0;

    #[test]
    fn frames_about_the_working_size_are_used_as_they_are() {
        assert_eq!(factor(640, 480, W), 1);
        assert_eq!(factor(608, 486, W), 1);
        assert_eq!(factor(1280, 1024, W), 2);
        assert_eq!(factor(1920, 1080, W), 3);
        assert_eq!(factor(160, 120, W), 1);
    }

    #[test]
    fn a_reduced_camera_sees_each_point_in_its_block() {
        let camera = Camera::default_for(&Shelf::default(), 1280, 1024);
        let small = reduce_camera(&camera, 2);
        let p = nalgebra::Point3::new(0.1, 0.2, 0.15);
        let (u, v) = camera.project_camera(&camera.to_camera(&p)).unwrap();
        let (us, vs) = small.project_camera(&small.to_camera(&p)).unwrap();
        assert!((us - (u + 0.5) / 2.0 + 0.5).abs() < 1e-9, "{u} -> {us}");
        assert!((vs - (v + 0.5) / 2.0 + 0.5).abs() < 1e-9, "{v} -> {vs}");
    }

    #[test]
    fn reduction_keeps_edges_sharp_and_masks_come_back_at_full_size() {
        // A box at 0.6 m on the left half, the wall at 0.9 m on the right, holes in one block.
        let depth = DepthImage::from_fn(8, 4, |x, y| {
            image::Luma([match (x, y) {
                (0..=1, 0..=1) if x + y > 0 => 0.0,
                (0..=3, _) => 0.6,
                (4, _) => 0.9,
                _ => 0.9,
            }])
        });
        let small = reduce_depth(&depth, 2);
        assert_eq!(small.dimensions(), (4, 2));
        assert_eq!(small.get_pixel(0, 0).0[0], 0.0, "three holes of four");
        assert_eq!(small.get_pixel(1, 0).0[0], 0.6);
        assert_eq!(small.get_pixel(2, 1).0[0], 0.9);
        let labels = LabelImage::from_fn(4, 2, |x, _| image::Luma([u16::from(x < 2)]));
        let full = expand_masks(&labels, &small, &depth, 2, 0.01);
        assert_eq!(full.dimensions(), (8, 4));
        assert_eq!(full.get_pixel(3, 3).0[0], 1);
        assert_eq!(full.get_pixel(4, 3).0[0], 0);
    }

    #[test]
    fn a_reduced_colour_image_averages_each_block_and_drops_the_odd_edge() {
        // 5 x 3: the last column and row fall outside every whole 2 x 2 block.
        let colour = RgbImage::from_fn(5, 3, |x, y| match (x, y) {
            (4, _) | (_, 2) => image::Rgb([255, 255, 255]),
            (0..=1, _) => image::Rgb([10 * (x + 2 * y) as u8, 100, 0]),
            _ => image::Rgb([0, 0, 200]),
        });
        let small = reduce_colour(&colour, 2);
        assert_eq!(small.dimensions(), (2, 1));
        assert_eq!(
            small.get_pixel(0, 0).0,
            [15, 100, 0],
            "(0 + 10 + 20 + 30) / 4"
        );
        assert_eq!(small.get_pixel(1, 0).0, [0, 0, 200]);
    }
}
