//! Colour maps and the images the scene view shows, made from a scene's buffers.

use cairn_core::collapse::Heatmap;
use cairn_core::render::object_colour;
use cairn_core::scene::{ObjectId, Scene};
use eframe::egui::{Color32, ColorImage};

/// A perceptual ramp from near (dark blue) to far (yellow), sampled at five stops.
const DEPTH_STOPS: [[f32; 3]; 5] = [
    [0.05, 0.03, 0.35],
    [0.20, 0.35, 0.75],
    [0.15, 0.65, 0.60],
    [0.55, 0.85, 0.30],
    [0.98, 0.90, 0.20],
];

/// From transparent-ish yellow (unlikely to fall) to opaque red (will fall).
const HEAT_STOPS: [[f32; 3]; 3] = [[1.0, 0.95, 0.3], [1.0, 0.55, 0.1], [0.85, 0.05, 0.05]];

fn ramp(stops: &[[f32; 3]], t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0) * (stops.len() - 1) as f32;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f32;
    let (a, b) = (stops[i], stops[i + 1]);
    [
        a[0] + (b[0] - a[0]) * f,
        a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f,
    ]
}

fn rgb(c: [f32; 3]) -> Color32 {
    Color32::from_rgb(
        (c[0] * 255.0) as u8,
        (c[1] * 255.0) as u8,
        (c[2] * 255.0) as u8,
    )
}

/// The depth colour for a value `t` in [0, 1] between the legend's near and far ends.
pub fn depth_colour(t: f32) -> Color32 {
    rgb(ramp(&DEPTH_STOPS, t))
}

/// The heatmap colour of a collapse probability, opaque.
pub fn heat_colour(p: f32) -> Color32 {
    rgb(ramp(&HEAT_STOPS, p))
}

/// An object's colour, as the renderer shades it.
pub fn object(id: ObjectId) -> Color32 {
    let c = object_colour(id);
    Color32::from_rgb(
        (c[0] * 255.0) as u8,
        (c[1] * 255.0) as u8,
        (c[2] * 255.0) as u8,
    )
}

/// The valid depth range of a scene, metres, for the colour map's legend.
pub fn depth_range(scene: &Scene) -> (f32, f32) {
    let (lo, hi) = scene
        .depth
        .pixels()
        .map(|p| p.0[0])
        .filter(|d| *d > 0.0 && d.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), d| {
            (lo.min(d), hi.max(d))
        });
    if lo < hi { (lo, hi) } else { (0.0, 1.0) }
}

/// The depth image in the colour map; pixels without depth are black.
pub fn depth_image(scene: &Scene) -> ColorImage {
    let (w, h) = scene.depth.dimensions();
    let (lo, hi) = depth_range(scene);
    let pixels = scene
        .depth
        .pixels()
        .map(|p| {
            let d = p.0[0];
            if d > 0.0 && d.is_finite() {
                depth_colour((d - lo) / (hi - lo))
            } else {
                Color32::BLACK
            }
        })
        .collect();
    ColorImage::new([w as usize, h as usize], pixels)
}

/// The colour image, or the depth one where the scene has none.
pub fn colour_image(scene: &Scene) -> ColorImage {
    match &scene.rgb {
        Some(rgb) => {
            let (w, h) = rgb.dimensions();
            ColorImage::from_rgb([w as usize, h as usize], rgb.as_raw())
        }
        None => depth_image(scene),
    }
}

/// The instance masks as translucent object colours.
pub fn mask_image(scene: &Scene) -> ColorImage {
    let (w, h) = scene.masks.dimensions();
    let pixels = scene
        .masks
        .pixels()
        .map(|p| match p.0[0] {
            0 => Color32::TRANSPARENT,
            id => object(id).gamma_multiply(0.45),
        })
        .collect();
    ColorImage::new([w as usize, h as usize], pixels)
}

/// A heatmap over the scene: faint below the threshold, strong at or above it (the collapse
/// area), clear where the probability is zero.
pub fn heat_image(heatmap: &Heatmap, threshold: f32) -> ColorImage {
    let (w, h) = heatmap.dimensions();
    let pixels = heatmap
        .pixels()
        .map(|p| {
            let v = p.0[0];
            if v <= 0.0 {
                Color32::TRANSPARENT
            } else if v >= threshold {
                heat_colour(v).gamma_multiply(0.75)
            } else {
                heat_colour(v).gamma_multiply(0.25)
            }
        })
        .collect();
    ColorImage::new([w as usize, h as usize], pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramps_run_from_first_to_last_stop() {
        assert_eq!(depth_colour(0.0), rgb(DEPTH_STOPS[0]));
        assert_eq!(depth_colour(1.0), rgb(DEPTH_STOPS[4]));
        assert_eq!(depth_colour(7.0), depth_colour(1.0));
        assert_eq!(heat_colour(1.0), rgb(HEAT_STOPS[2]));
    }
}
