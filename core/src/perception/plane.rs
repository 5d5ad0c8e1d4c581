//! RANSAC plane fitting (paper 003 section 2.1.3), and finding the shelf's own planes with it.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A plane `normal . p + offset = 0` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: Vector3<f32>,
    pub offset: f32,
}

impl Plane {
    fn through(a: &Point3<f32>, b: &Point3<f32>, c: &Point3<f32>) -> Option<Self> {
        let n = (b - a).cross(&(c - a));
        let len = n.norm();
        (len > 1e-12).then(|| {
            let normal = n / len;
            Plane {
                normal,
                offset: -normal.dot(&a.coords),
            }
        })
    }

    pub fn signed_distance(&self, p: &Point3<f32>) -> f32 {
        self.normal.dot(&p.coords) + self.offset
    }

    /// The least-squares plane through points (smallest principal axis of their scatter).
    pub fn fit(points: impl Iterator<Item = Point3<f32>> + Clone) -> Option<Self> {
        let fit = least_squares(points)?;
        Some(Plane {
            normal: fit.normal.cast::<f32>(),
            offset: -fit.normal.dot(&fit.mean.coords) as f32,
        })
    }
}

/// A least-squares plane in double precision: where the points' mean lies, the unit normal
/// (either way round) and the RMS distance of the points from the plane.
pub(super) struct PlaneFit {
    pub(super) mean: Point3<f64>,
    pub(super) normal: Vector3<f64>,
    pub(super) rms: f64,
}

/// The smallest principal axis of the points' spread; None for fewer than three points.
pub(super) fn least_squares(points: impl Iterator<Item = Point3<f32>> + Clone) -> Option<PlaneFit> {
    let spread = Spread::of(points)?;
    let (normal, rms) = spread.normal();
    Some(PlaneFit {
        mean: Point3::from(spread.mean),
        normal,
        rms,
    })
}

/// Where points lie and how they spread: their mean and covariance, in double precision. Every
/// plane fit, box fit and line direction of perception is a principal axis of one of these.
#[derive(Debug, Clone, Copy)]
pub(super) struct Spread {
    pub(super) mean: Vector3<f64>,
    pub(super) covariance: Matrix3<f64>,
}

impl Spread {
    /// The spread of points, in two passes (the mean, then the deviations from it), which
    /// keeps it accurate far from the origin. None for fewer than three points.
    pub(super) fn of(points: impl Iterator<Item = Point3<f32>> + Clone) -> Option<Self> {
        let (sum, n) = points
            .clone()
            .fold((Vector3::<f64>::zeros(), 0usize), |(s, n), p| {
                (s + p.coords.cast::<f64>(), n + 1)
            });
        if n < 3 {
            return None;
        }
        let mean = sum / n as f64;
        let scatter = points.fold(Matrix3::<f64>::zeros(), |m, p| {
            let d = p.coords.cast::<f64>() - mean;
            m + d * d.transpose()
        });
        Some(Spread {
            mean,
            covariance: scatter / n as f64,
        })
    }

    /// The spread of `count` points from running sums: of the points, and of their outer
    /// products. None for fewer than three points.
    pub(super) fn from_sums(
        count: usize,
        sum: Vector3<f64>,
        sum_squares: Matrix3<f64>,
    ) -> Option<Self> {
        if count < 3 {
            return None;
        }
        let n = count as f64;
        let mean = sum / n;
        Some(Spread {
            mean,
            covariance: sum_squares / n - mean * mean.transpose(),
        })
    }

    /// The principal axes by decreasing variance: each variance (not below zero) and its unit
    /// axis.
    pub(super) fn axes(&self) -> [(f64, Vector3<f64>); 3] {
        let eigen = SymmetricEigen::new(self.covariance);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        order.map(|k| {
            (
                eigen.eigenvalues[k].max(0.0),
                eigen.eigenvectors.column(k).into_owned().normalize(),
            )
        })
    }

    /// The least-squares normal of a plane through the mean (the axis of least variance,
    /// either way round) and the RMS distance of the points from that plane.
    pub(super) fn normal(&self) -> (Vector3<f64>, f64) {
        let (variance, axis) = self.axes()[2];
        (axis, variance.sqrt())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacParams {
    /// Largest distance of an inlier from the plane, metres.
    pub distance: f32,
    /// Most hypotheses drawn.
    pub iterations: usize,
    /// Confidence at which the search stops early: the chance that a plane with more inliers
    /// would have been drawn by now.
    pub probability: f64,
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        Self {
            distance: 0.004,
            iterations: 1000,
            probability: 0.999_999_99,
            seed: 1,
        }
    }
}

/// Hypotheses drawn and scored together; the stopping rule is checked between batches, so the
/// result does not depend on the thread schedule.
const BATCH: usize = 64;

/// The plane with the most inliers among random three-point hypotheses that `admissible`
/// accepts, refitted by least squares to its inliers; None when no admissible plane was drawn.
/// Stops early once `probability` says a better plane is unlikely to be drawn (the usual
/// adaptive rule, as Open3D and PCL do), after at most `iterations` hypotheses. Deterministic
/// for a seed.
pub fn ransac_plane(
    points: &[Point3<f32>],
    params: &RansacParams,
    admissible: impl Fn(&Plane) -> bool + Sync,
) -> Option<(Plane, Vec<usize>)> {
    if points.len() < 3 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let d = params.distance;
    let mut best: Option<(usize, Plane)> = None;
    let mut needed = params.iterations;
    let mut drawn = 0;
    while drawn < needed.min(params.iterations) {
        let batch: Vec<Plane> = (0..BATCH.min(params.iterations - drawn))
            .filter_map(|_| {
                let i = rng.random_range(0..points.len());
                let j = rng.random_range(0..points.len());
                let k = rng.random_range(0..points.len());
                Plane::through(&points[i], &points[j], &points[k])
            })
            .collect();
        drawn += BATCH;
        let scored: Vec<(usize, Plane)> = batch
            .par_iter()
            .filter(|p| admissible(p))
            .map(|plane| {
                let count = points
                    .iter()
                    .filter(|p| plane.signed_distance(p).abs() <= d)
                    .count();
                (count, *plane)
            })
            .collect();
        for (count, plane) in scored {
            // Ties go to the earlier hypothesis.
            if best.is_none_or(|(c, _)| count > c) {
                best = Some((count, plane));
            }
        }
        if let Some((count, _)) = best {
            let w = count as f64 / points.len() as f64;
            let miss = 1.0 - w.powi(3);
            if miss <= 0.0 {
                break;
            }
            let n = (1.0 - params.probability).ln() / miss.ln();
            needed = if n.is_finite() {
                n.ceil() as usize
            } else {
                params.iterations
            };
        }
    }
    let best = best?;
    let inliers_of = |plane: &Plane| -> Vec<usize> {
        points
            .iter()
            .enumerate()
            .filter(|(_, p)| plane.signed_distance(p).abs() <= d)
            .map(|(i, _)| i)
            .collect()
    };
    let coarse = best.1;
    let inliers = inliers_of(&coarse);
    let refined = Plane::fit(inliers.iter().map(|&i| points[i]))
        .map(|p| {
            // Keep the hypothesis's orientation so callers can compare normals by sign.
            if p.normal.dot(&coarse.normal) < 0.0 {
                Plane {
                    normal: -p.normal,
                    offset: -p.offset,
                }
            } else {
                p
            }
        })
        .filter(|p| admissible(p))
        .unwrap_or(coarse);
    let inliers = inliers_of(&refined);
    Some((refined, inliers))
}

/// One of the shelf compartment's inner surfaces, as the planes' search expects it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectedPlane {
    pub name: &'static str,
    /// Unit normal pointing into the compartment.
    pub normal: Vector3<f32>,
    /// A point on the surface.
    pub point: Point3<f32>,
}

/// The five inner surfaces of a compartment of the given size (the open front has none).
pub fn shelf_planes(width: f32, depth: f32, height: f32) -> [ExpectedPlane; 5] {
    [
        ExpectedPlane {
            name: "floor",
            normal: Vector3::z(),
            point: Point3::origin(),
        },
        ExpectedPlane {
            name: "back",
            normal: -Vector3::y(),
            point: Point3::new(0.0, depth, 0.0),
        },
        ExpectedPlane {
            name: "left",
            normal: Vector3::x(),
            point: Point3::origin(),
        },
        ExpectedPlane {
            name: "right",
            normal: -Vector3::x(),
            point: Point3::new(width, 0.0, 0.0),
        },
        ExpectedPlane {
            name: "top",
            normal: -Vector3::z(),
            point: Point3::new(0.0, 0.0, height),
        },
    ]
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShelfPlaneParams {
    pub ransac: RansacParams,
    /// How far from where the shelf says it is a surface may be found, metres: the slack for a
    /// camera pose known only roughly.
    pub search: f32,
    /// Largest angle between a found plane's normal and the expected one, radians.
    pub max_tilt: f32,
    /// Fewest inliers a surface needs to count as seen.
    pub min_inliers: usize,
}

impl Default for ShelfPlaneParams {
    fn default() -> Self {
        Self {
            ransac: RansacParams {
                iterations: 200,
                ..RansacParams::default()
            },
            search: 0.025,
            max_tilt: 10f32.to_radians(),
            min_inliers: 200,
        }
    }
}

/// A shelf surface found in the cloud, its normal pointing into the compartment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoundPlane {
    pub name: &'static str,
    pub plane: Plane,
    pub inliers: usize,
}

/// Finds each of the shelf's surfaces by RANSAC among the points near where it should be, so
/// that a large flat face of an object is never taken for a wall.
pub fn find_shelf_planes(
    points: &[Point3<f32>],
    expected: &[ExpectedPlane],
    params: &ShelfPlaneParams,
) -> Vec<FoundPlane> {
    let cos_tilt = params.max_tilt.cos();
    expected
        .iter()
        .enumerate()
        .filter_map(|(k, e)| {
            let near: Vec<Point3<f32>> = points
                .iter()
                .filter(|p| (e.normal.dot(&(*p - e.point))).abs() <= params.search)
                .copied()
                .collect();
            let ransac = RansacParams {
                seed: params.ransac.seed.wrapping_add(k as u64),
                ..params.ransac
            };
            let (plane, inliers) = ransac_plane(&near, &ransac, |p| {
                p.normal.dot(&e.normal).abs() >= cos_tilt
            })?;
            let plane = if plane.normal.dot(&e.normal) < 0.0 {
                Plane {
                    normal: -plane.normal,
                    offset: -plane.offset,
                }
            } else {
                plane
            };
            (inliers.len() >= params.min_inliers).then_some(FoundPlane {
                name: e.name,
                plane,
                inliers: inliers.len(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_on_floor_with_clutter() -> Vec<Point3<f32>> {
        let mut points = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let z = if (i + j) % 2 == 0 { 0.001 } else { -0.001 };
                points.push(Point3::new(i as f32 * 0.005, j as f32 * 0.005, z));
            }
        }
        // A box's front face standing on the floor.
        for i in 0..20 {
            for k in 1..20 {
                points.push(Point3::new(0.05 + i as f32 * 0.005, 0.1, k as f32 * 0.005));
            }
        }
        points
    }

    #[test]
    fn ransac_finds_the_dominant_plane() {
        let points = grid_on_floor_with_clutter();
        let (plane, inliers) = ransac_plane(&points, &RansacParams::default(), |_| true).unwrap();
        assert!(plane.normal.z.abs() > 0.999, "{plane:?}");
        assert_eq!(inliers.len(), 1600);
    }

    #[test]
    fn shelf_planes_ignore_object_faces() {
        let points = grid_on_floor_with_clutter();
        let expected = shelf_planes(0.33, 0.28, 0.33);
        let params = ShelfPlaneParams {
            min_inliers: 100,
            ..ShelfPlaneParams::default()
        };
        let found = find_shelf_planes(&points, &expected, &params);
        // The floor is found; the box face at y = 0.1 is nowhere near the back wall (y = 0.28).
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].name, "floor");
        assert!(found[0].plane.normal.z > 0.999);
        assert!(found[0].plane.offset.abs() < 0.001);
    }
}
