//! Scenes the unit tests build, in one place.

use nalgebra::{Point3, Vector3};

use crate::scene::{ObjectId, OrientedBox, Scene, Shelf};
use crate::synth::{BoxesSpec, BuildOptions, SpecBox, build_scene};

/// A settled, rendered scene of axis-aligned boxes given as (id, centre, size) in metres.
pub fn built(boxes: &[(ObjectId, [f64; 3], [f64; 3])], width: u32, height: u32) -> Scene {
    let turned: Vec<_> = boxes
        .iter()
        .map(|(id, c, s)| (*id, *c, *s, [0.0; 3]))
        .collect();
    built_turned(Shelf::default(), &turned, width, height)
}

/// A box as (id, centre, size, XYZ Euler angles in degrees), metres.
pub type TurnedBox = (ObjectId, [f64; 3], [f64; 3], [f64; 3]);

/// Like [`built`] in the given shelf, each box also turned.
pub fn built_turned(shelf: Shelf, boxes: &[TurnedBox], width: u32, height: u32) -> Scene {
    let spec = BoxesSpec {
        shelf,
        boxes: boxes
            .iter()
            .map(|(id, c, s, r)| SpecBox {
                id: *id,
                label: format!("box-{id}"),
                geometry: OrientedBox::new(
                    Point3::new(c[0], c[1], c[2]),
                    Vector3::new(s[0], s[1], s[2]),
                    crate::scene::rotation_from_euler_xyz_degrees(*r),
                ),
            })
            .collect(),
    };
    let opts = BuildOptions {
        width,
        height,
        ..BuildOptions::default()
    };
    build_scene(&spec, &opts).expect("test scenes build")
}

/// The boxes of [`column`] as (id, centre, size): 1 at the bottom, 3 on top, fronts flush.
pub const COLUMN: [(ObjectId, [f64; 3], [f64; 3]); 3] = [
    (1, [0.165, 0.12, 0.0301], [0.12, 0.08, 0.06]),
    (2, [0.165, 0.12, 0.0903], [0.12, 0.08, 0.06]),
    (3, [0.165, 0.12, 0.1505], [0.12, 0.08, 0.06]),
];

/// Three boxes stacked in a column: 1 at the bottom, 3 on top.
pub fn column(width: u32, height: u32) -> Scene {
    built(&COLUMN, width, height)
}
