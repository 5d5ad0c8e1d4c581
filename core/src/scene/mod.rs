//! The scene: what the cell's camera saw, and what Cairn knows about the objects in it.
//!
//! Everything in memory is SI: lengths in metres, angles in radians, in the shelf's world frame
//! (origin at the front-left corner of the shelf floor, x right, y into the shelf, z up). The scene
//! folder on disk speaks millimetres and degrees; [`format`] converts at that one boundary.

mod arrangement;
mod camera;
pub mod format;
mod geometry;

use std::collections::BTreeMap;

use chrono::{DateTime, Utc};
use image::{ImageBuffer, Luma};

pub use arrangement::{ArrangementClass, classify};
pub use camera::{Camera, Intrinsics};
pub use format::{Problem, SceneError, load, save};
pub use geometry::{
    ON_EDGE, OrientedBox, axes_square_to, convex_hull, euler_xyz_degrees, in_convex,
    rotation_from_euler_xyz_degrees,
};

/// Object ids are the values of the 16-bit instance mask; 0 is the background.
pub type ObjectId = u16;

/// Depth along the camera's optical axis, in metres; 0.0 means "no return".
pub type DepthImage = ImageBuffer<Luma<f32>, Vec<f32>>;
/// Instance masks: each pixel holds the id of the object seen there, 0 for background.
pub type LabelImage = ImageBuffer<Luma<u16>, Vec<u16>>;
pub use image::RgbImage;

/// The interior of the shelf compartment, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shelf {
    pub width: f64,
    pub depth: f64,
    pub height: f64,
}

impl Default for Shelf {
    /// W330 x D280 x H330 mm, the working space of paper 001 section 2.3.
    fn default() -> Self {
        Self {
            width: 0.330,
            depth: 0.280,
            height: 0.330,
        }
    }
}

impl Shelf {
    /// Whether a point lies inside the compartment, with `slack` metres of tolerance.
    pub fn contains(&self, p: &nalgebra::Point3<f64>, slack: f64) -> bool {
        (-slack..=self.width + slack).contains(&p.x)
            && (-slack..=self.depth + slack).contains(&p.y)
            && (-slack..=self.height + slack).contains(&p.z)
    }
}

/// An axis-aligned box in pixels: top-left corner and size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl PixelBox {
    pub fn right(&self) -> u32 {
        self.x + self.width
    }

    pub fn bottom(&self) -> u32 {
        self.y + self.height
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub id: ObjectId,
    pub label: String,
    /// Tight box around the object's visible pixels in the instance mask. Derived from the
    /// mask, never stored on its own, so the two cannot disagree.
    pub bbox: PixelBox,
    /// The object's oriented 3D box, when known (synthetic scenes, or perception that fits one).
    pub box3d: Option<OrientedBox>,
}

/// Where a ground-truth support relation came from.
#[derive(Debug, Clone, PartialEq)]
pub enum Provenance {
    /// Computed by removal simulation in the physics twin.
    Physics {
        /// Centre displacement above which an object counts as moved, metres.
        displacement_threshold: f64,
        /// Gap below which two boxes count as touching, metres.
        contact_tolerance: f64,
    },
    /// Labelled by a person.
    Annotated { by: String, at: DateTime<Utc> },
}

/// SUPP(supporter, supported): removing `supporter` makes `supported` fall or move.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportRelation {
    pub supporter: ObjectId,
    pub supported: ObjectId,
    pub provenance: Provenance,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub camera: Camera,
    pub shelf: Shelf,
    pub depth: DepthImage,
    pub masks: LabelImage,
    pub rgb: Option<RgbImage>,
    /// Sorted by id.
    pub objects: Vec<Object>,
    pub support: Vec<SupportRelation>,
    /// Free-form facts about the scene, e.g. `arrangement` and `seed` for generated ones.
    pub metadata: BTreeMap<String, serde_json::Value>,
}

impl Scene {
    pub fn object(&self, id: ObjectId) -> Option<&Object> {
        self.objects
            .binary_search_by_key(&id, |o| o.id)
            .ok()
            .map(|i| &self.objects[i])
    }

    /// The objects whose 3D box is not known, in id order.
    pub fn objects_without_boxes(&self) -> Vec<ObjectId> {
        self.objects
            .iter()
            .filter(|o| o.box3d.is_none())
            .map(|o| o.id)
            .collect()
    }

    /// The objects whose 3D boxes are known, in id order.
    pub fn boxes(&self) -> Vec<(ObjectId, OrientedBox)> {
        self.objects
            .iter()
            .filter_map(|o| o.box3d.map(|b| (o.id, b)))
            .collect()
    }
}

/// The tight pixel box of every id in a label image, indexed by id.
pub fn mask_boxes(masks: &LabelImage) -> BTreeMap<ObjectId, PixelBox> {
    let mut extents: BTreeMap<ObjectId, (u32, u32, u32, u32)> = BTreeMap::new();
    let width = masks.width() as usize;
    // A run of one id along a row widens its box once: a mask is mostly long runs.
    for (y, row) in masks.as_raw().chunks_exact(width.max(1)).enumerate() {
        let y = y as u32;
        let mut x = 0;
        while x < row.len() {
            let id = row[x];
            let start = x;
            while x < row.len() && row[x] == id {
                x += 1;
            }
            if id == 0 {
                continue;
            }
            let (first, last) = (start as u32, x as u32 - 1);
            let e = extents.entry(id).or_insert((first, y, last, y));
            e.0 = e.0.min(first);
            e.1 = e.1.min(y);
            e.2 = e.2.max(last);
            e.3 = e.3.max(y);
        }
    }
    extents
        .into_iter()
        .map(|(id, (x0, y0, x1, y1))| {
            (
                id,
                PixelBox {
                    x: x0,
                    y: y0,
                    width: x1 - x0 + 1,
                    height: y1 - y0 + 1,
                },
            )
        })
        .collect()
}

/// The centroid (mean pixel position) of every id in a label image, indexed by id.
pub fn mask_centroids(masks: &LabelImage) -> BTreeMap<ObjectId, (f64, f64)> {
    let mut sums: BTreeMap<ObjectId, (f64, f64, f64)> = BTreeMap::new();
    for (x, y, px) in masks.enumerate_pixels() {
        if px.0[0] != 0 {
            let e = sums.entry(px.0[0]).or_insert((0.0, 0.0, 0.0));
            e.0 += f64::from(x);
            e.1 += f64::from(y);
            e.2 += 1.0;
        }
    }
    sums.into_iter()
        .map(|(id, (x, y, n))| (id, (x / n, y / n)))
        .collect()
}

/// How many pixels of each id a label image holds.
pub fn mask_areas(masks: &LabelImage) -> BTreeMap<ObjectId, usize> {
    // A dense count by id, grown to the largest id seen: a map lookup per pixel would dominate.
    let mut counts: Vec<usize> = Vec::new();
    for px in masks.as_raw() {
        let id = usize::from(*px);
        if id >= counts.len() {
            counts.resize(id + 1, 0);
        }
        counts[id] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .skip(1)
        .filter(|(_, n)| *n > 0)
        .map(|(id, n)| (id as ObjectId, n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_boxes_are_tight_and_inclusive() {
        let mut masks = LabelImage::new(10, 8);
        masks.put_pixel(2, 3, Luma([5]));
        masks.put_pixel(6, 4, Luma([5]));
        masks.put_pixel(9, 7, Luma([2]));
        // A run to the row's end, and one on the next row that starts further left.
        for x in 4..10 {
            masks.put_pixel(x, 0, Luma([7]));
        }
        for x in 1..3 {
            masks.put_pixel(x, 1, Luma([7]));
        }
        let boxes = mask_boxes(&masks);
        assert_eq!(
            boxes[&7],
            PixelBox {
                x: 1,
                y: 0,
                width: 9,
                height: 2
            }
        );
        assert_eq!(
            boxes[&5],
            PixelBox {
                x: 2,
                y: 3,
                width: 5,
                height: 2
            }
        );
        assert_eq!(
            boxes[&2],
            PixelBox {
                x: 9,
                y: 7,
                width: 1,
                height: 1
            }
        );
        assert_eq!(mask_areas(&masks)[&5], 2);
    }
}
