//! Point clouds from depth images, the pass-through filter and voxel down-sampling
//! (paper 003, sections 2.1.1-2.1.2).
//!
//! Points are f32: a depth camera resolves a millimetre at best, and half the memory traffic is
//! what makes these passes fast.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::scene::{Camera, DepthImage, Shelf};

/// An unorganized cloud in the shelf's world frame, each point remembering the pixel it came
/// from so that labels found on points can be painted back into the image.
#[derive(Debug, Clone, Default)]
pub struct Cloud {
    pub points: Vec<Point3<f32>>,
    /// Row-major pixel index (`y * width + x`) of each point.
    pub pixels: Vec<u32>,
}

impl Cloud {
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// [`Camera::unproject`] in f32 with the pose cast once: the per-pixel passes call it for every
/// pixel of every frame.
#[derive(Debug, Clone, Copy)]
pub struct Unprojection {
    rotation: nalgebra::Matrix3<f32>,
    eye: Vector3<f32>,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
}

impl Unprojection {
    pub fn new(camera: &Camera) -> Self {
        let k = camera.intrinsics;
        Self {
            rotation: camera
                .pose
                .rotation
                .to_rotation_matrix()
                .into_inner()
                .cast::<f32>(),
            eye: camera.pose.translation.vector.cast::<f32>(),
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
        }
    }

    /// The world point seen at pixel (`x`, `y`) at depth `z` (metres along the optical axis).
    pub fn point(&self, x: f32, y: f32, z: f32) -> Point3<f32> {
        let p = Vector3::new((x - self.cx) / self.fx * z, (y - self.cy) / self.fy * z, z);
        Point3::from(self.rotation * p + self.eye)
    }

    /// The camera's centre in the world frame.
    pub fn eye(&self) -> Point3<f32> {
        Point3::from(self.eye)
    }

    /// Metres per pixel at depth `z`.
    pub fn footprint(&self, z: f32) -> f32 {
        z / self.fx
    }
}

/// Every pixel with a return, unprojected through the camera into the world frame.
pub fn from_depth(depth: &DepthImage, camera: &Camera) -> Cloud {
    let w = depth.width();
    let unproject = Unprojection::new(camera);
    // In pixel order, as the per-pixel passes expect.
    let (points, pixels) = depth
        .as_raw()
        .par_iter()
        .enumerate()
        .filter(|(_, z)| **z > 0.0 && z.is_finite())
        .map(|(i, &z)| {
            let (x, y) = ((i as u32 % w) as f32, (i as u32 / w) as f32);
            (unproject.point(x, y, z), i as u32)
        })
        .unzip();
    Cloud { points, pixels }
}

/// Axis-aligned bounds in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Point3<f32>,
    pub max: Point3<f32>,
}

impl Bounds {
    /// The shelf's compartment grown by `margin` on every side, and by `front_reach` out of its
    /// open front (y < 0), since goods overhang the front edge: what the pass-through keeps.
    pub fn around(shelf: &Shelf, margin: f32, front_reach: f32) -> Self {
        Self {
            min: Point3::new(-margin, -margin.max(front_reach), -margin),
            max: Point3::new(
                shelf.width as f32 + margin,
                shelf.depth as f32 + margin,
                shelf.height as f32 + margin,
            ),
        }
    }

    pub fn contains(&self, p: &Point3<f32>) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// Keeps the points inside `bounds` (the pass-through filter).
pub fn pass_through(cloud: &Cloud, bounds: &Bounds) -> Cloud {
    let mut out = Cloud::default();
    for (p, &px) in cloud.points.iter().zip(&cloud.pixels) {
        if bounds.contains(p) {
            out.points.push(*p);
            out.pixels.push(px);
        }
    }
    out
}

/// The result of voxel down-sampling: one point per occupied voxel (the centroid of the points
/// in it), and for every input point the voxel it fell into.
#[derive(Debug, Clone, Default)]
pub struct Voxels {
    pub centroids: Vec<Point3<f32>>,
    /// Index into `centroids` for each input point.
    pub of_point: Vec<u32>,
}

/// Grids up to this many cells are indexed densely; larger extents fall back to sorting keys.
const DENSE_GRID_CELLS: usize = 1 << 25;

/// Voxel-grid down-sampling with cubic voxels of side `size` metres. Voxels are numbered in the
/// order their first point appears, so the result is deterministic.
pub fn voxel_down_sample(points: &[Point3<f32>], size: f32) -> Voxels {
    let Some(first) = points.first() else {
        return Voxels::default();
    };
    let (mut lo, mut hi) = (*first, *first);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let inv = 1.0 / size;
    let dims = (hi - lo).map(|e| (e * inv) as usize + 1);
    let cell_of = |p: &Point3<f32>| {
        let c = (p - lo) * inv;
        (c.x as usize, c.y as usize, c.z as usize)
    };
    let mut of_point = Vec::with_capacity(points.len());
    let mut sums: Vec<(Vector3<f32>, u32)> = Vec::new();
    let cells = dims.x.saturating_mul(dims.y).saturating_mul(dims.z);
    if cells <= DENSE_GRID_CELLS {
        let mut slot = vec![u32::MAX; cells];
        for p in points {
            let (x, y, z) = cell_of(p);
            let cell = (z * dims.y + y) * dims.x + x;
            if slot[cell] == u32::MAX {
                slot[cell] = sums.len() as u32;
                sums.push((Vector3::zeros(), 0));
            }
            let v = slot[cell];
            of_point.push(v);
            sums[v as usize].0 += p.coords;
            sums[v as usize].1 += 1;
        }
    } else {
        let mut map =
            rustc_hash::FxHashMap::with_capacity_and_hasher(points.len() / 4, Default::default());
        for p in points {
            let next = sums.len() as u32;
            let v = *map.entry(cell_of(p)).or_insert(next);
            if v == next {
                sums.push((Vector3::zeros(), 0));
            }
            of_point.push(v);
            sums[v as usize].0 += p.coords;
            sums[v as usize].1 += 1;
        }
    }
    Voxels {
        centroids: sums
            .into_iter()
            .map(|(s, n)| Point3::from(s / n as f32))
            .collect(),
        of_point,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Shelf;
    use image::Luma;

    #[test]
    fn cloud_points_lie_where_the_camera_looked() {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 64, 48);
        let mut depth = DepthImage::new(64, 48);
        depth.put_pixel(10, 20, Luma([0.5]));
        depth.put_pixel(11, 20, Luma([0.0]));
        let cloud = from_depth(&depth, &camera);
        assert_eq!(cloud.len(), 1);
        assert_eq!(cloud.pixels[0], 20 * 64 + 10);
        let expected = camera.unproject(10.0, 20.0, 0.5);
        assert!((cloud.points[0].cast::<f64>() - expected).norm() < 1e-6);
    }

    #[test]
    fn voxels_merge_points_of_one_cell_only() {
        let points = [
            Point3::new(0.001, 0.001, 0.001),
            Point3::new(0.003, 0.001, 0.001),
            Point3::new(0.011, 0.001, 0.001),
        ];
        let v = voxel_down_sample(&points, 0.005);
        assert_eq!(v.centroids.len(), 2);
        assert_eq!(v.of_point, vec![0, 0, 1]);
        assert!((v.centroids[0].x - 0.002).abs() < 1e-6);
    }

    #[test]
    fn pass_through_keeps_the_inside() {
        let cloud = Cloud {
            points: vec![Point3::new(0.1, 0.1, 0.1), Point3::new(0.5, 0.1, 0.1)],
            pixels: vec![3, 4],
        };
        let bounds = Bounds {
            min: Point3::new(0.0, 0.0, 0.0),
            max: Point3::new(0.3, 0.3, 0.3),
        };
        assert_eq!(pass_through(&cloud, &bounds).pixels, vec![3]);
    }
}
