//! Oriented bounding boxes by PCA and bounding-box decomposition (paper 003 section 2.2,
//! eqs. 1-2).

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};

use super::plane::Spread;
use crate::scene::{OrientedBox, axes_square_to};

/// The PCA box of a set of points: axes are the eigenvectors of their covariance, extents the
/// points' spread along them. None for fewer than three points.
pub fn pca_box(points: &[Point3<f32>]) -> Option<OrientedBox> {
    // Axes by decreasing spread; `box_along` makes them right-handed so they form a rotation.
    let [(_, a0), (_, a1), _] = Spread::of(points.iter().copied())?.axes();
    Some(box_along(points, a0, a1))
}

/// The tightest box around `points` with its first two axes along `a0` and `a1` (unit and
/// orthogonal) and the third their cross product.
fn box_along(points: &[Point3<f32>], a0: Vector3<f64>, a1: Vector3<f64>) -> OrientedBox {
    let a2 = a0.cross(&a1).normalize();
    let axes = Matrix3::from_columns(&[a0, a1, a2]);
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    for p in points {
        let local = axes.transpose() * p.coords.cast::<f64>();
        lo = lo.inf(&local);
        hi = hi.sup(&local);
    }
    let centre = axes * ((lo + hi) * 0.5);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
    OrientedBox::new(Point3::from(centre), hi - lo, rotation)
}

/// The direction most of `normals` agree with (within `cos_within`), refined to their mean,
/// with the share of normals that agree. Candidates are a stride of the normals, which keeps
/// this linear in their number.
fn dominant_normal(normals: &[Vector3<f64>], cos_within: f64) -> Option<(Vector3<f64>, f64)> {
    if normals.is_empty() {
        return None;
    }
    let stride = normals.len().div_ceil(64);
    let votes = normals.len().div_ceil(2048);
    let (best, _) = normals
        .iter()
        .step_by(stride)
        .map(|c| {
            let n = normals
                .iter()
                .step_by(votes)
                .filter(|m| m.dot(c) >= cos_within)
                .count();
            (c, n)
        })
        .max_by_key(|&(_, n)| n)?;
    let agreeing: Vec<&Vector3<f64>> = normals
        .iter()
        .filter(|m| m.dot(best) >= cos_within)
        .collect();
    let mean = agreeing.iter().fold(Vector3::zeros(), |s, m| s + **m);
    Some((
        mean.normalize(),
        agreeing.len() as f64 / normals.len() as f64,
    ))
}

/// The box of a box-shaped object seen as surfaces with normals: its axes are the normals of
/// its faces, not the spread of its points. The most common normal is one axis; the most
/// common among those well away from it (projected square to the first) is the second, when
/// at least `min_share` of the normals show it; otherwise the second axis is the points' main
/// spread across the first. One face direction fixes a box far better than PCA of that face.
pub fn face_box(
    points: &[Point3<f32>],
    normals: &[Vector3<f32>],
    min_share: f64,
) -> Option<OrientedBox> {
    let normals: Vec<Vector3<f64>> = normals
        .iter()
        .filter(|n| **n != Vector3::zeros())
        .map(|n| n.cast::<f64>())
        .collect();
    if points.len() < 3 {
        return None;
    }
    let Some((a0, _)) = dominant_normal(&normals, 15f64.to_radians().cos()) else {
        return pca_box(points);
    };
    let across: Vec<Vector3<f64>> = normals
        .iter()
        .filter(|n| n.dot(&a0).abs() < 60f64.to_radians().cos())
        .map(|n| (n - a0 * n.dot(&a0)).normalize())
        .collect();
    let second = dominant_normal(&across, 15f64.to_radians().cos())
        .filter(|&(_, share)| share * across.len() as f64 >= min_share * normals.len() as f64)
        .map(|(a1, _)| a1);
    let a1 = second.unwrap_or_else(|| {
        // Main spread of the points in the plane square to a0.
        let (u, v) = axes_square_to(&a0);
        let n = points.len() as f64;
        let mean = points
            .iter()
            .fold(Vector3::zeros(), |s, p| s + p.coords.cast::<f64>())
            / n;
        let (mut uu, mut uv, mut vv) = (0.0, 0.0, 0.0);
        for p in points {
            let d = p.coords.cast::<f64>() - mean;
            let (pu, pv) = (d.dot(&u), d.dot(&v));
            uu += pu * pu;
            uv += pu * pv;
            vv += pv * pv;
        }
        let angle = 0.5 * (2.0 * uv).atan2(uu - vv);
        u * angle.cos() + v * angle.sin()
    });
    Some(box_along(points, a0, a1))
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecompositionParams {
    /// theta of eq. 2: a split is kept only when the children's volume is below this share of the
    /// parent's.
    pub threshold: f64,
    /// Split positions tried along each axis.
    pub positions: usize,
    /// Children with fewer points are noise, and the split that makes one is not taken.
    pub min_points: usize,
    /// Extents are floored at this many metres when volumes are compared, so that a flat patch
    /// (a depth camera sees one face of most boxes) does not make every ratio meaningless.
    pub min_extent: f64,
    /// Splits deep.
    pub max_depth: usize,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        Self {
            threshold: 0.75,
            positions: 15,
            min_points: 30,
            min_extent: 0.04,
            max_depth: 3,
        }
    }
}

fn volume(b: &OrientedBox, min_extent: f64) -> f64 {
    b.size.iter().map(|e| e.max(min_extent)).product()
}

/// The best split of eq. 1: over the PCA box's three axes and evenly spaced positions along each,
/// the one whose two child boxes have the least total volume, with alpha = (V(C1) + V(C2)) / V(P).
/// Returns alpha and the two halves as index lists.
pub fn best_split(
    points: &[Point3<f32>],
    params: &DecompositionParams,
) -> Option<(f64, Vec<usize>, Vec<usize>)> {
    let parent = pca_box(points)?;
    let parent_volume = volume(&parent, params.min_extent);
    let axes = parent.rotation.to_rotation_matrix();
    let local: Vec<Vector3<f64>> = points
        .iter()
        .map(|p| axes.inverse() * (p.coords.cast::<f64>() - parent.center.coords))
        .collect();
    let mut best: Option<(f64, usize, f64)> = None;
    let mut side: Vec<Point3<f32>> = Vec::with_capacity(points.len());
    let mut other: Vec<Point3<f32>> = Vec::with_capacity(points.len());
    for axis in 0..3 {
        let half = parent.size[axis] * 0.5;
        for k in 1..=params.positions {
            let cut = -half + parent.size[axis] * k as f64 / (params.positions + 1) as f64;
            side.clear();
            other.clear();
            for (p, l) in points.iter().zip(&local) {
                if l[axis] < cut {
                    side.push(*p);
                } else {
                    other.push(*p);
                }
            }
            if side.len() < params.min_points || other.len() < params.min_points {
                continue;
            }
            let (Some(a), Some(b)) = (pca_box(&side), pca_box(&other)) else {
                continue;
            };
            let alpha =
                (volume(&a, params.min_extent) + volume(&b, params.min_extent)) / parent_volume;
            if best.is_none_or(|(s, _, _)| alpha < s) {
                best = Some((alpha, axis, cut));
            }
        }
    }
    let (alpha, axis, cut) = best?;
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (i, l) in local.iter().enumerate() {
        if l[axis] < cut {
            left.push(i);
        } else {
            right.push(i);
        }
    }
    Some((alpha, left, right))
}

/// Splits a cluster into parts while a split passes eq. 2's test (alpha below the threshold),
/// returning index lists into `points`.
pub fn decompose(points: &[Point3<f32>], params: &DecompositionParams) -> Vec<Vec<usize>> {
    let mut done = Vec::new();
    let mut todo = vec![((0..points.len()).collect::<Vec<_>>(), 0usize)];
    while let Some((members, depth)) = todo.pop() {
        if depth >= params.max_depth {
            done.push(members);
            continue;
        }
        let subset: Vec<Point3<f32>> = members.iter().map(|&i| points[i]).collect();
        match best_split(&subset, params) {
            Some((alpha, a, b)) if alpha < params.threshold => {
                todo.push((a.into_iter().map(|i| members[i]).collect(), depth + 1));
                todo.push((b.into_iter().map(|i| members[i]).collect(), depth + 1));
            }
            _ => done.push(members),
        }
    }
    done.sort_by_key(|m| m[0]);
    done
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solid(lo: [f32; 3], hi: [f32; 3], step: f32) -> Vec<Point3<f32>> {
        let mut out = Vec::new();
        let n = |k: usize| ((hi[k] - lo[k]) / step).round() as usize + 1;
        for i in 0..n(0) {
            for j in 0..n(1) {
                for k in 0..n(2) {
                    out.push(Point3::new(
                        lo[0] + i as f32 * step,
                        lo[1] + j as f32 * step,
                        lo[2] + k as f32 * step,
                    ));
                }
            }
        }
        out
    }

    #[test]
    fn pca_box_fits_a_rotated_slab() {
        let rot = Rotation3::from_euler_angles(0.0, 0.0, 0.5f32);
        let points: Vec<_> = solid([-0.05, -0.02, -0.01], [0.05, 0.02, 0.01], 0.005)
            .into_iter()
            .map(|p| rot * p + Vector3::new(0.1, 0.2, 0.3))
            .collect();
        let b = pca_box(&points).unwrap();
        assert!((b.center - Point3::new(0.1, 0.2, 0.3)).norm() < 1e-5);
        assert!(
            (b.size - Vector3::new(0.1, 0.04, 0.02)).norm() < 1e-5,
            "{:?}",
            b.size
        );
        let long = b.rotation * Vector3::x();
        assert!(
            long.dot(&Vector3::new(0.5f64.cos(), 0.5f64.sin(), 0.0))
                .abs()
                > 0.9999
        );
    }

    #[test]
    fn face_box_takes_its_axes_from_the_faces_seen() {
        // The front (10 x 4 cm, normal -y) and the top (10 x 3 cm, normal +z) of a box turned
        // 0.3 rad about z: what a camera in front and above sees. PCA of these points tilts with
        // the mix of the two faces; their normals do not.
        let rot = Rotation3::from_euler_angles(0.0, 0.0, 0.3f32);
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        for i in 0..=20 {
            for j in 0..=8 {
                let x = -0.05 + 0.005 * i as f32;
                points.push(rot * Point3::new(x, -0.015, -0.02 + 0.005 * j as f32));
                normals.push(rot * -Vector3::y());
            }
            for j in 0..=6 {
                let x = -0.05 + 0.005 * i as f32;
                points.push(rot * Point3::new(x, -0.015 + 0.005 * j as f32, 0.02));
                normals.push(Vector3::z());
            }
        }
        let b = face_box(&points, &normals, 0.1).unwrap();
        let axes = b.rotation.to_rotation_matrix();
        let long = (0..3)
            .map(|k| axes.matrix().column(k).into_owned())
            .max_by(|a, c| a.x.abs().total_cmp(&c.x.abs()))
            .unwrap();
        let truth = Vector3::new(0.3f64.cos(), 0.3f64.sin(), 0.0);
        assert!(long.dot(&truth).abs() > 0.9995, "{long:?}");
        let mut size: Vec<f64> = b.size.iter().copied().collect();
        size.sort_by(f64::total_cmp);
        assert!(
            (size[2] - 0.1).abs() < 1e-4 && (size[1] - 0.04).abs() < 1e-4,
            "{size:?}"
        );
    }

    #[test]
    fn an_l_shape_splits_in_two_and_a_box_does_not() {
        let mut l = solid([0.0, 0.0, 0.0], [0.2, 0.04, 0.04], 0.005);
        l.extend(solid([0.0, 0.0, 0.045], [0.04, 0.04, 0.2], 0.005));
        let parts = decompose(&l, &DecompositionParams::default());
        assert_eq!(
            parts.len(),
            2,
            "{:?}",
            parts.iter().map(Vec::len).collect::<Vec<_>>()
        );
        let single = solid([0.0, 0.0, 0.0], [0.1, 0.06, 0.04], 0.005);
        assert_eq!(decompose(&single, &DecompositionParams::default()).len(), 1);
    }
}
