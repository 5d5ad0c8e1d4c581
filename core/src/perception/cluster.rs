//! Euclidean clustering (paper 003 section 2.1.4): points closer than a tolerance belong to one
//! cluster, found by breadth-first search over a k-d tree's radius queries.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

use super::cloud;
use super::obb::decompose;
use super::organize::{NONE, Organized};
use super::params::SegmentParams;

/// Clusters of point indices, largest first; clusters with fewer than `min_points` points are
/// dropped. Deterministic: seeds are taken in index order, members listed in index order.
pub fn euclidean_clusters(
    points: &[Point3<f32>],
    tolerance: f32,
    min_points: usize,
) -> Vec<Vec<usize>> {
    // The immutable tree is built balanced in one go, and unlike the mutable one it takes any
    // number of points on one coordinate (a flat face seen square-on puts hundreds there).
    let coords: Vec<[f32; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&coords);
    let r2 = tolerance * tolerance;
    let mut visited = vec![false; points.len()];
    let mut clusters = Vec::new();
    let mut queue = Vec::new();
    for seed in 0..points.len() {
        if visited[seed] {
            continue;
        }
        visited[seed] = true;
        queue.clear();
        queue.push(seed);
        let mut head = 0;
        while head < queue.len() {
            let p = points[queue[head]];
            head += 1;
            for n in tree.within_unsorted::<SquaredEuclidean>(&[p.x, p.y, p.z], r2) {
                let j = n.item as usize;
                if !visited[j] {
                    visited[j] = true;
                    queue.push(j);
                }
            }
        }
        if queue.len() >= min_points {
            let mut members = queue.clone();
            members.sort_unstable();
            clusters.push(members);
        }
    }
    clusters.sort_by_key(|c| std::cmp::Reverse(c.len()));
    clusters
}

/// Euclidean clustering of the foreground's voxels, each cluster split by bounding-box
/// decomposition; labels painted back onto the pixels through their voxels.
pub(super) fn euclidean(
    frame: &Organized,
    foreground: &[bool],
    params: &SegmentParams,
) -> Vec<u32> {
    let pixels: Vec<usize> = (0..foreground.len()).filter(|&i| foreground[i]).collect();
    let points: Vec<Point3<f32>> = pixels.iter().map(|&i| frame.points[i]).collect();
    let voxels = cloud::voxel_down_sample(&points, params.voxel);
    let clusters = euclidean_clusters(
        &voxels.centroids,
        params.cluster_tolerance,
        params.min_cluster_voxels,
    );
    let mut voxel_label = vec![NONE; voxels.centroids.len()];
    let mut next = 0u32;
    for cluster in clusters {
        let members: Vec<Point3<f32>> = cluster.iter().map(|&v| voxels.centroids[v]).collect();
        for part in decompose(&members, &params.decomposition) {
            for k in part {
                voxel_label[cluster[k]] = next;
            }
            next += 1;
        }
    }
    let mut labels = vec![NONE; foreground.len()];
    for (k, &i) in pixels.iter().enumerate() {
        labels[i] = voxel_label[voxels.of_point[k] as usize];
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separate_groups_become_separate_clusters() {
        let mut points = Vec::new();
        for i in 0..30 {
            points.push(Point3::new(i as f32 * 0.002, 0.0, 0.0));
        }
        for i in 0..10 {
            points.push(Point3::new(0.2 + i as f32 * 0.002, 0.0, 0.0));
        }
        points.push(Point3::new(0.5, 0.5, 0.5)); // a lone speck, below min_points
        let clusters = euclidean_clusters(&points, 0.003, 3);
        assert_eq!(clusters.len(), 2);
        assert_eq!(clusters[0], (0..30).collect::<Vec<_>>());
        assert_eq!(clusters[1], (30..40).collect::<Vec<_>>());
    }

    #[test]
    fn a_flat_face_seen_square_on_is_one_cluster() {
        // 900 points on one depth: more than a k-d tree bucket holds on one coordinate.
        let points: Vec<_> = (0..900)
            .map(|i| Point3::new((i % 30) as f32 * 0.004, 0.3, (i / 30) as f32 * 0.004))
            .collect();
        let clusters = euclidean_clusters(&points, 0.005, 1);
        assert_eq!(clusters.len(), 1);
        assert_eq!(clusters[0].len(), 900);
    }
}
