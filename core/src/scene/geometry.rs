//! Oriented boxes, the one Euler convention Cairn speaks in files, and the one place where Cairn's
//! f64 geometry meets the f32 of parry and rapier (same nalgebra, other scalar).

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::shape::Cuboid;

/// A rectangular object: centre and full size in metres, orientation in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    pub center: Point3<f64>,
    /// Full extents along the box's own x, y, z axes.
    pub size: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
}

impl OrientedBox {
    pub fn new(center: Point3<f64>, size: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self {
            center,
            size,
            rotation,
        }
    }

    pub fn axis_aligned(center: Point3<f64>, size: Vector3<f64>) -> Self {
        Self::new(center, size, UnitQuaternion::identity())
    }

    pub fn half_extents(&self) -> Vector3<f64> {
        self.size * 0.5
    }

    /// Box-to-world transform.
    pub fn pose(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.center.coords), self.rotation)
    }

    /// The eight corners in the world frame.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let h = self.half_extents();
        let pose = self.pose();
        let mut out = [Point3::origin(); 8];
        for (i, corner) in out.iter_mut().enumerate() {
            let sx = if i & 1 == 0 { -1.0 } else { 1.0 };
            let sy = if i & 2 == 0 { -1.0 } else { 1.0 };
            let sz = if i & 4 == 0 { -1.0 } else { 1.0 };
            *corner = pose * Point3::new(sx * h.x, sy * h.y, sz * h.z);
        }
        out
    }

    /// World-frame axis-aligned bounds: (min, max).
    pub fn aabb(&self) -> (Point3<f64>, Point3<f64>) {
        let corners = self.corners();
        let mut lo = corners[0];
        let mut hi = corners[0];
        for c in &corners[1..] {
            lo = lo.inf(c);
            hi = hi.sup(c);
        }
        (lo, hi)
    }

    /// The box as a parry shape, centred on its own origin.
    pub fn cuboid(&self) -> Cuboid {
        Cuboid::new(self.half_extents().cast())
    }

    /// Box-to-`frame` transform in parry's and rapier's f32, where `frame` maps world to the
    /// wanted frame (identity for the world itself).
    pub fn pose_f32(&self, frame: &Isometry3<f64>) -> Isometry3<f32> {
        (frame * self.pose()).cast()
    }

    /// A box of this size at an f32 pose from parry or rapier.
    pub fn with_pose_f32(&self, pose: &Isometry3<f32>) -> Self {
        let p = pose.cast::<f64>();
        // Renormalise: an f32 quaternion widened to f64 is unit only to f32 precision.
        Self::new(
            Point3::from(p.translation.vector),
            self.size,
            UnitQuaternion::new_normalize(p.rotation.into_inner()),
        )
    }
}

/// Rotation from XYZ Euler angles in degrees: about world x first, then world y, then world z
/// (R = Rz * Ry * Rx). The convention of BOXES.json, scene.json and `cairn inspect`.
pub fn rotation_from_euler_xyz_degrees(angles: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(
        angles[0].to_radians(),
        angles[1].to_radians(),
        angles[2].to_radians(),
    )
}

/// The inverse of [`rotation_from_euler_xyz_degrees`], with y in [-90, 90].
pub fn euler_xyz_degrees(rotation: &UnitQuaternion<f64>) -> [f64; 3] {
    let (x, y, z) = rotation.euler_angles();
    [x.to_degrees(), y.to_degrees(), z.to_degrees()]
}

/// Two unit axes square to each other and to the unit vector `normal`: a frame for the plane
/// square to it.
pub fn axes_square_to(normal: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    // Any axis not near `normal` does; x unless `normal` lies almost along it.
    let helper = if normal.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = normal.cross(&helper).normalize();
    (u, normal.cross(&u))
}

/// Whether a point lies inside a counter-clockwise convex polygon, or outside it by no more
/// than `slack` (in the polygon's units). A polygon of fewer than three points has no inside.
pub fn in_convex(hull: &[Point2<f64>], p: &Point2<f64>, slack: f64) -> bool {
    hull.len() >= 3
        && (0..hull.len()).all(|k| {
            let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
            let edge = b - a;
            // Signed distance of p to the left of the edge a -> b.
            (edge.x * (p.y - a.y) - edge.y * (p.x - a.x)) / edge.norm() >= -slack
        })
}

/// The slack for points that should count as on a polygon's edge despite rounding.
pub const ON_EDGE: f64 = 1e-9;

/// Convex hull in counter-clockwise order (Andrew's monotone chain); collinear points dropped.
pub fn convex_hull(mut pts: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup_by(|a, b| (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12);
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(pts.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_convention_rotates_about_x_then_z() {
        // 90 degrees about x takes +y to +z; then 90 about z takes +z to +z and +x to +y.
        let r = rotation_from_euler_xyz_degrees([90.0, 0.0, 90.0]);
        let y = r * Vector3::y();
        assert!((y - Vector3::z()).norm() < 1e-12, "{y}");
        let x = r * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-12, "{x}");
        let back = euler_xyz_degrees(&r);
        for (a, b) in back.iter().zip([90.0, 0.0, 90.0]) {
            assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn aabb_of_rotated_box_grows() {
        let b = OrientedBox::new(
            Point3::new(0.0, 0.0, 0.0),
            Vector3::new(0.1, 0.1, 0.1),
            rotation_from_euler_xyz_degrees([0.0, 0.0, 45.0]),
        );
        let (lo, hi) = b.aabb();
        let diag = 0.1 * std::f64::consts::SQRT_2;
        assert!((hi.x - lo.x - diag).abs() < 1e-12);
        assert!((hi.z - lo.z - 0.1).abs() < 1e-12);
    }
}
