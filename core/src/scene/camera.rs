//! The cell's depth camera: a pinhole with the OpenCV axis convention.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::Shelf;

/// Pinhole intrinsics in pixels. Pixel (u, v) has its centre at integer coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// A camera: image size, intrinsics and the camera-to-world pose. The camera frame is OpenCV's:
/// x right, y down, z along the optical axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    pub pose: Isometry3<f64>,
}

/// Distance from the camera to the shelf's front plane in the default set-up, metres.
const DEFAULT_STANDOFF: f64 = 0.40;
/// Share of the shorter image side the shelf opening covers in the default set-up.
const DEFAULT_FILL: f64 = 0.9;

impl Camera {
    /// The default camera for a shelf: centred in front of the opening at mid-height, looking
    /// along +y, with a focal length that makes the opening fill most of the image.
    pub fn default_for(shelf: &Shelf, width: u32, height: u32) -> Self {
        let half_opening = 0.5 * shelf.width.max(shelf.height);
        let f = DEFAULT_FILL * 0.5 * f64::from(width.min(height)) * DEFAULT_STANDOFF / half_opening;
        let intrinsics = Intrinsics {
            fx: f,
            fy: f,
            cx: (f64::from(width) - 1.0) * 0.5,
            cy: (f64::from(height) - 1.0) * 0.5,
        };
        // Columns are the camera axes in world coordinates: x -> +x, y (down) -> -z, z -> +y.
        let axes = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
        let rotation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
        let position = Vector3::new(0.5 * shelf.width, -DEFAULT_STANDOFF, 0.5 * shelf.height);
        Self {
            width,
            height,
            intrinsics,
            pose: Isometry3::from_parts(Translation3::from(position), rotation),
        }
    }

    /// Camera position in the world frame.
    pub fn position(&self) -> Point3<f64> {
        Point3::from(self.pose.translation.vector)
    }

    /// A world point in the camera frame.
    pub fn to_camera(&self, world: &Point3<f64>) -> Point3<f64> {
        self.pose.inverse_transform_point(world)
    }

    /// Pixel coordinates of a camera-frame point in front of the camera.
    pub fn project_camera(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 0.0).then(|| {
            let k = &self.intrinsics;
            (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy)
        })
    }

    /// The world point seen at pixel (u, v) at optical-axis depth `depth`.
    pub fn unproject(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        let k = &self.intrinsics;
        let p = Point3::new((u - k.cx) / k.fx * depth, (v - k.cy) / k.fy * depth, depth);
        self.pose * p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_looks_into_the_shelf() {
        let shelf = Shelf::default();
        let cam = Camera::default_for(&shelf, 640, 480);
        let centre_back = Point3::new(shelf.width / 2.0, shelf.depth, shelf.height / 2.0);
        let p = cam.to_camera(&centre_back);
        assert!((p.z - (0.40 + shelf.depth)).abs() < 1e-12);
        let (u, v) = cam.project_camera(&p).unwrap();
        assert!((u - 319.5).abs() < 1e-9 && (v - 239.5).abs() < 1e-9);
        // A point higher in the world appears higher in the image (smaller v).
        let up = cam.to_camera(&(centre_back + Vector3::new(0.0, 0.0, 0.05)));
        assert!(cam.project_camera(&up).unwrap().1 < v);
        // Unprojection inverts projection.
        let back = cam.unproject(u, v, p.z);
        assert!((back - centre_back).norm() < 1e-12);
    }

    #[test]
    fn shelf_opening_fits_in_the_image() {
        let shelf = Shelf::default();
        for (w, h) in [(640, 480), (256, 256)] {
            let cam = Camera::default_for(&shelf, w, h);
            for corner in [
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(shelf.width, 0.0, shelf.height),
            ] {
                let (u, v) = cam.project_camera(&cam.to_camera(&corner)).unwrap();
                assert!(u >= 0.0 && u < f64::from(w) && v >= 0.0 && v < f64::from(h));
            }
        }
    }
}
