//! The learned predictor's view of a scene: the shelf's part of the frame, depth and masks
//! resampled to the network's square input, and its output turned back into a scene heatmap,
//! one probability per object. The dataset writer uses the same functions, so what the network
//! was trained on and what it is given are the same by construction.

use image::{GrayImage, ImageBuffer, Luma, Pixel};
use nalgebra::Point3;

use crate::collapse::mask_of_objects;
use crate::scene::{Camera, DepthImage, LabelImage, ObjectId, Shelf};

/// Depth in whole millimetres, 0 for no return: the form depth takes in the dataset's PNG files
/// and the form the normalisation reads.
pub type DepthMm = ImageBuffer<Luma<u16>, Vec<u16>>;

/// The rectangle of the frame the network sees, in pixels. Objects lie inside the shelf, and in a
/// default 640 x 480 frame the shelf spans 459 x 459 pixels: the crop gives it the whole 128 x
/// 128 input instead of 92 x 122 of it, for the same cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crop {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// Margin around the shelf's projection, as a share of its size: room for objects standing
/// proud of the front edge.
const CROP_MARGIN: f64 = 0.03;

impl Crop {
    pub fn whole(width: u32, height: u32) -> Self {
        Self {
            x: 0,
            y: 0,
            width,
            height,
        }
    }

    /// The bounding rectangle of the shelf's eight corners as the camera sees them, with a
    /// margin, clipped to the frame; the whole frame when a corner is behind the camera.
    pub fn of_shelf(camera: &Camera, shelf: &Shelf) -> Self {
        let whole = Self::whole(camera.width, camera.height);
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for i in 0..8 {
            let corner = Point3::new(
                if i & 1 == 0 { 0.0 } else { shelf.width },
                if i & 2 == 0 { 0.0 } else { shelf.depth },
                if i & 4 == 0 { 0.0 } else { shelf.height },
            );
            let Some((u, v)) = camera.project_camera(&camera.to_camera(&corner)) else {
                return whole;
            };
            lo = (lo.0.min(u), lo.1.min(v));
            hi = (hi.0.max(u), hi.1.max(v));
        }
        let (mx, my) = ((hi.0 - lo.0) * CROP_MARGIN, (hi.1 - lo.1) * CROP_MARGIN);
        let x0 = (lo.0 - mx).floor().clamp(0.0, f64::from(camera.width - 1)) as u32;
        let y0 = (lo.1 - my).floor().clamp(0.0, f64::from(camera.height - 1)) as u32;
        let x1 = (hi.0 + mx)
            .ceil()
            .clamp(f64::from(x0 + 1), f64::from(camera.width)) as u32;
        let y1 = (hi.1 + my)
            .ceil()
            .clamp(f64::from(y0 + 1), f64::from(camera.height)) as u32;
        Self {
            x: x0,
            y: y0,
            width: x1 - x0,
            height: y1 - y0,
        }
    }
}

/// Nearest-neighbour resampling of `crop` to `side` x `side`: output pixel (u, v) takes the source
/// pixel under its centre, (x + floor((u + 0.5) w / side), y + floor((v + 0.5) h / side)).
/// Nearest, because averaging would invent depths between an object and what lies behind it,
/// and ids between objects.
pub fn resample_nearest<P: Pixel>(
    image: &ImageBuffer<P, Vec<P::Subpixel>>,
    crop: Crop,
    side: u32,
) -> ImageBuffer<P, Vec<P::Subpixel>> {
    let (w, h) = image.dimensions();
    let source = |i: u32, start: u32, n: u32, limit: u32| {
        let offset = ((u64::from(i) * 2 + 1) * u64::from(n)) / (2 * u64::from(side));
        (u64::from(start) + offset).min(u64::from(limit) - 1) as u32
    };
    let xs: Vec<u32> = (0..side)
        .map(|u| source(u, crop.x, crop.width, w))
        .collect();
    let ys: Vec<u32> = (0..side)
        .map(|v| source(v, crop.y, crop.height, h))
        .collect();
    ImageBuffer::from_fn(side, side, |u, v| {
        *image.get_pixel(xs[u as usize], ys[v as usize])
    })
}

/// Depth in metres to whole millimetres (rounded; no return and anything not finite is 0).
pub fn depth_to_mm(depth: &DepthImage) -> DepthMm {
    let data = depth
        .as_raw()
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (f64::from(d) * 1000.0)
                    .round()
                    .clamp(0.0, f64::from(u16::MAX)) as u16
            } else {
                0
            }
        })
        .collect();
    DepthMm::from_raw(depth.width(), depth.height(), data).expect("same size")
}

/// The scene's depth as the network's input: `crop` resampled to `side`, in millimetres.
pub fn depth_input(depth: &DepthImage, crop: Crop, side: u32) -> DepthMm {
    // Resample first, then round: the same as rounding first, and cheaper.
    depth_to_mm(&resample_nearest(depth, crop, side))
}

/// A binary mask (255 on `target`, 0 elsewhere) of `crop` resampled to `side`.
pub fn target_input(masks: &LabelImage, crop: Crop, target: ObjectId, side: u32) -> GrayImage {
    mask_of_objects(&resample_nearest(masks, crop, side), &[target])
}

/// How depth in millimetres becomes the network's depth channel: near objects bright, far ones
/// dark, linear between `near_mm` and `far_mm` and clamped outside; no return is 0, as far as
/// the farthest surface. The values come from the model card, which training wrote.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNormalisation {
    pub near_mm: f32,
    pub far_mm: f32,
}

impl DepthNormalisation {
    pub fn value(&self, mm: u16) -> f32 {
        if mm == 0 {
            return 0.0;
        }
        ((self.far_mm - f32::from(mm)) / (self.far_mm - self.near_mm)).clamp(0.0, 1.0)
    }

    /// The depth channel, row-major.
    pub fn apply(&self, depth: &DepthMm) -> Vec<f32> {
        depth.as_raw().iter().map(|&mm| self.value(mm)).collect()
    }
}

/// A target mask as the network's mask channel: 1 on the target, 0 elsewhere, row-major.
pub fn mask_channel(mask: &GrayImage) -> Vec<f32> {
    mask.as_raw()
        .iter()
        .map(|&v| if v >= 128 { 1.0 } else { 0.0 })
        .collect()
}

/// The network's output at scene pixel (x, y): bilinear over `crop`, with pixel centres aligned
/// (the convention of `align_corners = false`), 0 outside the crop.
pub fn bilinear_at(probabilities: &[f32], side: u32, crop: Crop, x: u32, y: u32) -> f32 {
    let n = side as usize;
    debug_assert_eq!(probabilities.len(), n * n);
    let inside = |i: u32, start: u32, extent: u32| (start..start + extent).contains(&i);
    if !inside(x, crop.x, crop.width) || !inside(y, crop.y, crop.height) {
        return 0.0;
    }
    let axis = |i: u32, start: u32, extent: u32| {
        let s = ((f64::from(i - start) + 0.5) * f64::from(side) / f64::from(extent) - 0.5)
            .clamp(0.0, (n - 1) as f64);
        let lo = s.floor() as usize;
        (lo, (lo + 1).min(n - 1), (s - lo as f64) as f32)
    };
    let (x0, x1, fx) = axis(x, crop.x, crop.width);
    let (y0, y1, fy) = axis(y, crop.y, crop.height);
    let at = |xx: usize, yy: usize| probabilities[yy * n + xx];
    let top = at(x0, y0) + (at(x1, y0) - at(x0, y0)) * fx;
    let bottom = at(x0, y1) + (at(x1, y1) - at(x0, y1)) * fx;
    (top + (bottom - top) * fy).clamp(0.0, 1.0)
}

/// Each object's mean of `map` over its pixels in `masks` (same size as the map), indexed by
/// id; None for ids with no pixels there, the background and the target.
pub fn object_means(map: &[f32], masks: &LabelImage, target: ObjectId) -> Vec<Option<f32>> {
    let ids = masks.as_raw();
    debug_assert_eq!(map.len(), ids.len());
    let top = ids.iter().copied().max().unwrap_or(0) as usize;
    let mut sum = vec![0.0f64; top + 1];
    let mut count = vec![0u32; top + 1];
    for (&p, &id) in map.iter().zip(ids) {
        sum[id as usize] += f64::from(p);
        count[id as usize] += 1;
    }
    sum.iter()
        .zip(&count)
        .enumerate()
        .map(|(id, (&s, &n))| {
            (id != 0 && id != usize::from(target) && n > 0).then(|| (s / f64::from(n)) as f32)
        })
        .collect()
}

/// The map with each object's pixels set to the mean of the map over them, and the background
/// and the target at 0. A label is a set of whole objects, and so is this: the network's
/// pixels become one answer per object, drawn with the object's exact outline.
pub fn per_object_mean(map: &[f32], masks: &LabelImage, target: ObjectId) -> Vec<f32> {
    let means = object_means(map, masks, target);
    masks
        .as_raw()
        .iter()
        .map(|&id| means[id as usize].unwrap_or(0.0))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_resampling_takes_the_pixel_under_each_centre() {
        // 8 x 4 source, 4 x 4 output: columns 1, 3, 5, 7 and rows 0..4.
        let src = LabelImage::from_fn(8, 4, |x, y| Luma([(y * 10 + x) as u16]));
        let out = resample_nearest(&src, Crop::whole(8, 4), 4);
        let row: Vec<u16> = (0..4).map(|u| out.get_pixel(u, 2).0[0]).collect();
        assert_eq!(row, vec![21, 23, 25, 27]);
        let col: Vec<u16> = (0..4).map(|v| out.get_pixel(0, v).0[0]).collect();
        assert_eq!(col, vec![1, 11, 21, 31]);
        // Upsampling repeats pixels.
        let up = resample_nearest(
            &LabelImage::from_fn(2, 2, |x, y| Luma([(y * 2 + x) as u16])),
            Crop::whole(2, 2),
            4,
        );
        assert_eq!(
            up.as_raw(),
            &[0, 0, 1, 1, 0, 0, 1, 1, 2, 2, 3, 3, 2, 2, 3, 3]
        );
        // A crop: columns 4..8 and rows 2..4 to 2 x 2.
        let crop = Crop {
            x: 4,
            y: 2,
            width: 4,
            height: 2,
        };
        assert_eq!(resample_nearest(&src, crop, 2).as_raw(), &[25, 27, 35, 37]);
    }

    #[test]
    fn depth_rounds_to_millimetres_and_keeps_no_return() {
        let d = DepthImage::from_raw(4, 1, vec![0.4004, 0.0, f32::NAN, 0.6996]).unwrap();
        assert_eq!(depth_to_mm(&d).as_raw(), &[400, 0, 0, 700]);
        let n = DepthNormalisation {
            near_mm: 350.0,
            far_mm: 750.0,
        };
        assert_eq!(n.value(0), 0.0);
        assert_eq!(n.value(350), 1.0);
        assert_eq!(n.value(300), 1.0, "nearer than near clamps");
        assert_eq!(n.value(800), 0.0, "farther than far clamps");
        assert!((n.value(550) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn target_mask_is_the_target_alone() {
        let masks = LabelImage::from_fn(4, 4, |x, _| Luma([x as u16]));
        let m = target_input(&masks, Crop::whole(4, 4), 2, 4);
        assert_eq!(m.get_pixel(2, 1).0[0], 255);
        assert_eq!(m.get_pixel(1, 1).0[0], 0);
        assert_eq!(m.get_pixel(0, 1).0[0], 0, "background is never a target");
        assert_eq!(mask_channel(&m).iter().sum::<f32>(), 4.0);
    }

    #[test]
    fn upsampling_is_bilinear_inside_the_crop_and_zero_outside() {
        // A 2 x 2 map: left column 0, right column 1; seen over a 4 x 2 crop.
        let map = [0.0, 1.0, 0.0, 1.0];
        let row: Vec<f32> = (0..4)
            .map(|x| bilinear_at(&map, 2, Crop::whole(4, 2), x, 0))
            .collect();
        // Centres at source x = -0.25 (clamped to 0), 0.25, 0.75, 1.25 (clamped to 1).
        assert_eq!(row, vec![0.0, 0.25, 0.75, 1.0]);
        let crop = Crop {
            x: 2,
            y: 0,
            width: 2,
            height: 2,
        };
        assert_eq!(bilinear_at(&[1.0; 4], 2, crop, 1, 0), 0.0);
        assert_eq!(bilinear_at(&[1.0; 4], 2, crop, 2, 0), 1.0);
        assert_eq!(bilinear_at(&[1.0; 4], 2, crop, 2, 2), 0.0, "below the crop");
    }

    #[test]
    fn objects_take_the_mean_of_their_pixels() {
        // Object 1 on the left half, object 2 (the target) top right, background bottom right.
        let masks = LabelImage::from_raw(2, 2, vec![1, 2, 1, 0]).unwrap();
        let out = per_object_mean(&[0.2, 0.9, 0.6, 0.7], &masks, 2);
        assert!(
            (out[0] - 0.4).abs() < 1e-6 && (out[2] - 0.4).abs() < 1e-6,
            "{out:?}"
        );
        assert_eq!(out[1], 0.0, "the target");
        assert_eq!(out[3], 0.0, "the background");
    }

    #[test]
    fn the_crop_holds_the_whole_shelf_of_a_default_frame() {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let crop = Crop::of_shelf(&camera, &shelf);
        // The shelf is inside the frame and covers well under its whole area.
        assert!(crop.x > 0 && crop.y > 0, "{crop:?}");
        assert!(
            crop.x + crop.width < 640 && crop.y + crop.height <= 480,
            "{crop:?}"
        );
        assert!(crop.width * crop.height < 640 * 480 * 3 / 4, "{crop:?}");
        // Every pixel with a return from a box of a generated scene lies inside it.
        let scene = crate::testing::column(640, 480);
        for (x, y, px) in scene.masks.enumerate_pixels() {
            if px.0[0] != 0 {
                assert!(
                    (crop.x..crop.x + crop.width).contains(&x)
                        && (crop.y..crop.y + crop.height).contains(&y),
                    "object pixel ({x}, {y}) outside {crop:?}"
                );
            }
        }
    }
}
