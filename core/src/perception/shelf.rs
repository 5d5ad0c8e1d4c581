//! The shelf of a frame whose set-up names none: the compartment around what the camera sees.
//! Its walls are searched where the points end, and a surface found there is taken for a wall
//! only when the frame shows it as one (see `segment::seen_as_wall`).

use nalgebra::{Translation3, Vector3};

use super::cloud;
use crate::scene::{Camera, DepthImage, Shelf};

/// Fewest points a frame needs for a compartment to be fitted around them.
const MIN_POINTS: usize = 16;

/// The compartment spanned by the frame's points in the camera's world frame (z up), and the
/// camera moved into that compartment's frame (origin at the front-left corner of its floor).
/// `None` when the frame has too few points to span anything. `stray_share` of the points at
/// each end of an axis are taken for stray returns (flying pixels, ringing), not for the extent
/// of what is seen.
pub fn fit_around(
    depth: &DepthImage,
    camera: &Camera,
    stray_share: f64,
) -> Option<(Shelf, Camera)> {
    let cloud = cloud::from_depth(depth, camera);
    let n = cloud.points.len();
    if n < MIN_POINTS {
        return None;
    }
    let cut = ((n as f64 * stray_share) as usize).min(n / 4);
    let mut lo = [0.0f64; 3];
    let mut hi = [0.0f64; 3];
    let mut values: Vec<f32> = Vec::with_capacity(n);
    for k in 0..3 {
        values.clear();
        values.extend(cloud.points.iter().map(|p| p[k]));
        values.select_nth_unstable_by(cut, f32::total_cmp);
        lo[k] = f64::from(values[cut]);
        values.select_nth_unstable_by(n - 1 - cut, f32::total_cmp);
        hi[k] = f64::from(values[n - 1 - cut]);
    }
    // A frame of one flat surface still gets a compartment a few millimetres deep.
    let span = |k: usize| (hi[k] - lo[k]).max(0.005);
    let shelf = Shelf {
        width: span(0),
        depth: span(1),
        height: span(2),
    };
    let mut moved = *camera;
    moved.pose = Translation3::from(-Vector3::new(lo[0], lo[1], lo[2])) * camera.pose;
    Some((shelf, moved))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::DepthImage;

    #[test]
    fn the_compartment_spans_what_is_seen_and_the_camera_moves_with_it() {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 64, 48);
        // A flat wall 0.6 m in front of the camera, with a few stray returns far behind it.
        let depth = DepthImage::from_fn(64, 48, |x, y| {
            image::Luma([if x == 5 && y < 2 { 3.0 } else { 0.6 }])
        });
        let (fitted, moved) = fit_around(&depth, &camera, 0.002).unwrap();
        assert!(fitted.depth < 0.01, "strays set the depth: {fitted:?}");
        assert!(fitted.width > 0.3 && fitted.height > 0.2, "{fitted:?}");
        // Every point now lies inside the compartment, to within the trimmed strays.
        let cloud = cloud::from_depth(&depth, &moved);
        let inside = cloud
            .points
            .iter()
            .filter(|p| {
                (-0.001..=fitted.width as f32 + 0.001).contains(&p.x)
                    && (-0.001..=fitted.depth as f32 + 0.001).contains(&p.y)
                    && (-0.001..=fitted.height as f32 + 0.001).contains(&p.z)
            })
            .count();
        assert!(
            inside >= cloud.points.len() - 4,
            "{inside} of {}",
            cloud.points.len()
        );
        assert!(fit_around(&DepthImage::new(64, 48), &camera, 0.002).is_none());
    }
}
