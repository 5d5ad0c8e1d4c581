//! Oriented boxes of the objects found: from each object's faces, grown away from the camera,
//! since a camera sees the front of a box and not its depth.

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};

use super::obb::face_box;
use super::organize::{Organized, organize};
use super::params::SegmentParams;
use crate::scene::{Camera, DepthImage, LabelImage, ObjectId, OrientedBox, Shelf};

/// The PCA box of each object's points, thickened away from the camera when the camera saw
/// only its front.
/// The oriented box of every object of `masks` (a frame's own size), fitted as segmentation
/// fits them: for masks an operator corrected.
pub fn boxes_of_masks(
    depth: &DepthImage,
    camera: &Camera,
    shelf: &Shelf,
    masks: &LabelImage,
    params: &SegmentParams,
) -> BTreeMap<ObjectId, OrientedBox> {
    let frame = organize(depth, None, camera, params);
    object_boxes(masks, &frame, camera, shelf, params)
}

pub(super) fn object_boxes(
    masks: &LabelImage,
    frame: &Organized,
    camera: &Camera,
    shelf: &Shelf,
    params: &SegmentParams,
) -> BTreeMap<ObjectId, OrientedBox> {
    // Each object's points and their normals.
    type Surface = (Vec<Point3<f32>>, Vec<Vector3<f32>>);
    let mut surfaces: BTreeMap<ObjectId, Surface> = BTreeMap::new();
    for (i, px) in masks.as_raw().iter().enumerate() {
        if *px != 0 && frame.valid(i) {
            let s = surfaces.entry(*px).or_default();
            s.0.push(frame.points[i]);
            s.1.push(frame.normals[i]);
        }
    }
    let eye = camera.position();
    surfaces
        .into_iter()
        .filter_map(|(id, (pts, normals))| {
            let b = face_box(&pts, &normals, params.second_face_share)?;
            let b = thicken(b, &eye, shelf, params.min_thickness as f64);
            // A mask along one pixel row or column has a flat PCA box; a box needs volume.
            let floor = f64::from(params.voxel);
            let size = b.size.map(|e| e.max(floor));
            Some((id, OrientedBox::new(b.center, size, b.rotation)))
        })
        .collect()
}

/// A depth camera sees a box's front; its extent along the viewing direction is unknown. A box
/// thinner than `min` along the axis nearest the view is grown away from the camera to the
/// smaller of its other two extents (the guess that it is about as deep as it is narrow), but
/// not through the shelf's back wall.
pub(super) fn thicken(b: OrientedBox, eye: &Point3<f64>, shelf: &Shelf, min: f64) -> OrientedBox {
    let view = (b.center - eye).normalize();
    let axes = b.rotation.to_rotation_matrix();
    let k = (0..3)
        .max_by(|&a, &c| {
            let da = axes.matrix().column(a).dot(&view).abs();
            let dc = axes.matrix().column(c).dot(&view).abs();
            da.total_cmp(&dc)
        })
        .expect("three axes");
    if b.size[k] >= min {
        return b;
    }
    let others: Vec<f64> = (0..3).filter(|&a| a != k).map(|a| b.size[a]).collect();
    let axis: Vector3<f64> = axes.matrix().column(k).into_owned();
    let away = if axis.dot(&view) < 0.0 { -axis } else { axis };
    let front = b.center - away * (b.size[k] * 0.5);
    let room = if away.y > 1e-6 {
        (shelf.depth - front.y) / away.y
    } else {
        f64::INFINITY
    };
    let depth = others[0].min(others[1]).min(room).max(b.size[k]);
    let mut size = b.size;
    size[k] = depth;
    OrientedBox::new(front + away * (depth * 0.5), size, b.rotation)
}
