//! The shelf of a frame whose set-up names none: the compartment around what the camera sees.
//! Its walls are searched where the points end, and a surface found there is taken for a wall
//! only when the frame shows it as one (see `segment::seen_as_wall`).

use nalgebra::{Point3, Translation3, Vector3};

use super::cloud;
use crate::scene::{Camera, DepthImage, Shelf};

/// Fewest points a frame needs for a compartment to be fitted around them.
const MIN_POINTS: usize = 16;

/// The compartment spanned by the frame's points in the camera's world frame (z up), and the
/// camera moved into that compartment's frame (origin at the front-left corner of its floor).
/// `None` when the frame has too few points to span anything. `stray_share` of the points at
/// each end of an axis are taken for stray returns (flying pixels, ringing), not for the extent
/// of what is seen. Every `stride`-th pixel along each side is enough to place the ends of a
/// frame of a million pixels: they are quantiles, not single points.
pub fn fit_around(
    depth: &DepthImage,
    camera: &Camera,
    stray_share: f64,
    stride: u32,
) -> Option<(Shelf, Camera)> {
    let unproject = cloud::Unprojection::new(camera);
    let stride = stride.max(1) as usize;
    let points: Vec<Point3<f32>> = (0..depth.height())
        .step_by(stride)
        .flat_map(|y| (0..depth.width()).step_by(stride).map(move |x| (x, y)))
        .filter_map(|(x, y)| {
            let z = depth.get_pixel(x, y).0[0];
            (z > 0.0 && z.is_finite()).then(|| unproject.point(x as f32, y as f32, z))
        })
        .collect();
    let n = points.len();
    if n < MIN_POINTS {
        return None;
    }
    let cut = ((n as f64 * stray_share) as usize).min(n / 4);
    let mut lo = [0.0f64; 3];
    let mut hi = [0.0f64; 3];
    let mut values: Vec<f32> = Vec::with_capacity(n);
    for k in 0..3 {
        values.clear();
        values.extend(points.iter().map(|p| p[k]));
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
        let (fitted, moved) = fit_around(&depth, &camera, 0.002, 1).unwrap();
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
        assert!(fit_around(&DepthImage::new(64, 48), &camera, 0.002, 1).is_none());
    }

    #[test]
    fn every_third_pixel_places_the_compartment_as_all_of_them_do() {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 300, 240);
        // A surface sloping away from the camera, so that every axis has a spread to trim.
        let depth = DepthImage::from_fn(300, 240, |x, y| {
            image::Luma([0.5 + 0.001 * x as f32 + 0.0005 * y as f32])
        });
        let (all, moved_all) = fit_around(&depth, &camera, 0.002, 1).unwrap();
        let (some, moved_some) = fit_around(&depth, &camera, 0.002, 3).unwrap();
        // The samples end within one stride of the frame's edge: three pixels' footprint.
        let tolerance = 3.0 * (all.width / 300.0).max(all.height / 240.0);
        for (a, b) in [
            (all.width, some.width),
            (all.depth, some.depth),
            (all.height, some.height),
        ] {
            assert!((a - b).abs() <= tolerance, "{all:?} against {some:?}");
        }
        let shift = moved_all.pose.translation.vector - moved_some.pose.translation.vector;
        assert!(
            shift.norm() <= tolerance,
            "the camera moved {shift:?} apart"
        );
    }
}
