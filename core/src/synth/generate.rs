//! Random scenes in the recipe of papers 000 (III-A-2) and 001 (2.2.2): five box types, 5 to 10
//! objects, arranged shelved, stacked or at random, optionally disorganized.

use std::fmt;

use nalgebra::{Isometry3, Point3, Quaternion, UnitQuaternion, Vector3};
use parry3d::query::{self, ShapeCastOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use super::boxes::{BoxesSpec, SpecBox};
use super::build::{BuildError, BuildOptions, build_scene};
use crate::scene::{ObjectId, OrientedBox, Scene, Shelf, mask_areas};
use crate::sim::{PhysicsTwin, SimParams};

/// A box type: name and its three extents in metres, longest first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxType {
    pub name: &'static str,
    pub extents: [f64; 3],
}

/// The five rectangular box types of the generator (documented in docs/scene-format.md).
pub const BOX_TYPES: [BoxType; 5] = [
    BoxType {
        name: "cereal",
        extents: [0.180, 0.120, 0.040],
    },
    BoxType {
        name: "cracker",
        extents: [0.150, 0.100, 0.045],
    },
    BoxType {
        name: "tea",
        extents: [0.120, 0.070, 0.060],
    },
    BoxType {
        name: "soap",
        extents: [0.090, 0.060, 0.035],
    },
    BoxType {
        name: "cube",
        extents: [0.070, 0.070, 0.070],
    },
];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrangement {
    /// Standing side by side at random intervals, like books.
    Shelved,
    /// Lying on each other.
    Stacked,
    /// Dropped at random poses and heights.
    Random,
}

impl Arrangement {
    pub fn name(self) -> &'static str {
        match self {
            Arrangement::Shelved => "shelved",
            Arrangement::Stacked => "stacked",
            Arrangement::Random => "random",
        }
    }
}

impl fmt::Display for Arrangement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Arrangement {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "shelved" => Ok(Arrangement::Shelved),
            "stacked" => Ok(Arrangement::Stacked),
            "random" => Ok(Arrangement::Random),
            other => Err(format!(
                "unknown arrangement '{other}' (expected shelved, stacked or random)"
            )),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct GenerateOptions {
    pub arrangement: Arrangement,
    pub objects: usize,
    pub seed: u64,
    /// Give half of the objects random poses (paper 001's disorganized scenes).
    pub disorganized: bool,
    pub build: BuildOptions,
}

/// The most objects one scene may have; past this a 330 mm shelf cannot hold them visibly.
pub const MAX_OBJECTS: usize = 12;
/// Layouts tried before giving up; each failed try (an object hidden, fallen out or not at rest)
/// draws a fresh layout from the same random stream, so the result still depends on the seed only.
const MAX_ATTEMPTS: usize = 40;
/// Smallest visible share of the image an object needs, so every object can be seen and picked.
const MIN_VISIBLE_FRACTION: f64 = 0.0004;
/// Spots tried for each box of a stacked layout.
const STACK_CANDIDATES: usize = 32;
/// Gap left between a placed box and what is under it, metres.
const DROP_GAP: f64 = 0.001;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GenerateError {
    #[error("--objects must be between 1 and {MAX_OBJECTS}, got {0}")]
    ObjectCount(usize),
    #[error(
        "no valid {arrangement} layout of {objects} objects in {MAX_ATTEMPTS} attempts (last: {last})"
    )]
    NoLayout {
        arrangement: Arrangement,
        objects: usize,
        last: String,
    },
    #[error(transparent)]
    Build(BuildError),
}

/// Generates a scene; the same options always give the same scene.
pub fn generate(opts: &GenerateOptions) -> Result<Scene, GenerateError> {
    if !(1..=MAX_OBJECTS).contains(&opts.objects) {
        return Err(GenerateError::ObjectCount(opts.objects));
    }
    opts.build.check().map_err(GenerateError::Build)?;
    let shelf = Shelf::default();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let min_pixels = ((f64::from(opts.build.width) * f64::from(opts.build.height))
        * MIN_VISIBLE_FRACTION)
        .max(16.0) as usize;
    let mut last = String::from("no layout fitted");
    for attempt in 0..MAX_ATTEMPTS {
        let Some(spec) = layout(&shelf, opts, &mut rng) else {
            last = "the boxes did not fit in the shelf".into();
            tracing::debug!(attempt, "{last}");
            continue;
        };
        match build_scene(&spec, &opts.build) {
            Ok(mut scene) => {
                let areas = mask_areas(&scene.masks);
                if let Some((id, px)) = areas.iter().find(|(_, px)| **px < min_pixels) {
                    last = format!("object {id} shows only {px} pixels");
                    tracing::debug!(attempt, "{last}");
                    continue;
                }
                let m = &mut scene.metadata;
                m.insert("arrangement".into(), json!(opts.arrangement.name()));
                m.insert("disorganized".into(), json!(opts.disorganized));
                m.insert("seed".into(), json!(opts.seed));
                m.insert("attempt".into(), json!(attempt));
                m.insert("generator".into(), json!("cairn-generate/1"));
                return Ok(scene);
            }
            Err(e) => {
                last = e.to_string();
                tracing::debug!(attempt, "{last}");
            }
        }
    }
    Err(GenerateError::NoLayout {
        arrangement: opts.arrangement,
        objects: opts.objects,
        last,
    })
}

/// One random layout (before settling), or None when the drawn boxes do not fit.
pub fn layout(shelf: &Shelf, opts: &GenerateOptions, rng: &mut ChaCha8Rng) -> Option<BoxesSpec> {
    let types: Vec<BoxType> = (0..opts.objects)
        .map(|_| BOX_TYPES[rng.random_range(0..BOX_TYPES.len())])
        .collect();
    // Which objects get a random pose in a disorganized scene: exactly half, rounded down.
    let mut messy = vec![false; types.len()];
    if opts.disorganized {
        let mut order: Vec<usize> = (0..types.len()).collect();
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        for &i in &order[..types.len() / 2] {
            messy[i] = true;
        }
    }
    let geometry = match opts.arrangement {
        Arrangement::Shelved => shelved(shelf, &types, &messy, rng)?,
        Arrangement::Stacked => stacked(shelf, &types, &messy, rng)?,
        Arrangement::Random => random(shelf, &types, &opts.build.truth.sim, rng)?,
    };
    let boxes = geometry
        .into_iter()
        .enumerate()
        .map(|(i, (ty, geometry))| SpecBox {
            id: (i + 1) as ObjectId,
            label: ty.name.to_string(),
            geometry,
        })
        .collect();
    Some(BoxesSpec {
        shelf: *shelf,
        boxes,
    })
}

/// A box of a type with its extents along world x, y, z, rotated, with its lowest point at
/// `bottom` and its AABB centred at (x, y).
fn placed(
    extents: [f64; 3],
    rotation: UnitQuaternion<f64>,
    x: f64,
    y: f64,
    bottom: f64,
) -> OrientedBox {
    let size = Vector3::new(extents[0], extents[1], extents[2]);
    let mut b = OrientedBox::new(Point3::origin(), size, rotation);
    let (lo, hi) = b.aabb();
    let centre_offset = (lo.coords + hi.coords) * 0.5;
    b.center = Point3::new(x, y, bottom + (hi.z - lo.z) * 0.5) - centre_offset;
    b
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    if hi <= lo {
        lo
    } else {
        rng.random_range(lo..hi)
    }
}

/// Where a leaning book would rest on what stands to its left: the top-right corner of that
/// neighbour (the shelf's left wall for the first in a row) and the slope of its right face
/// (dx/dz, 0 for an upright one).
#[derive(Debug, Clone, Copy)]
struct LeftNeighbour {
    x: f64,
    z: f64,
    slope: f64,
}

/// Clearance left between a leaning box and what it will lean on, metres.
const LEAN_CLEARANCE: f64 = 0.0005;

fn shelved(
    shelf: &Shelf,
    types: &[BoxType],
    messy: &[bool],
    rng: &mut ChaCha8Rng,
) -> Option<Vec<(BoxType, OrientedBox)>> {
    // Standing like books: thinnest extent (t) along x, longest (h) up. Shorter boxes go in front
    // so the row behind shows over them. The row is laid out from the left with every leaning
    // box leaning left onto its neighbour; a scene that leans right is the mirror image.
    let mut order: Vec<usize> = (0..types.len()).collect();
    order.sort_by(|a, b| types[*a].extents[0].total_cmp(&types[*b].extents[0]));
    let lean_right = rng.random_bool(0.5);
    let wall = LeftNeighbour {
        x: 0.0,
        z: shelf.height,
        slope: 0.0,
    };
    let mut out = Vec::with_capacity(types.len());
    let mut cursor_x = uniform(rng, 0.002, 0.02);
    let mut left = wall;
    let mut row_front = uniform(rng, 0.005, 0.03);
    let mut row_back: f64 = row_front;
    let mut row_started = false;
    for i in order {
        let e = types[i].extents;
        let (h, depth, t) = (e[0], e[1], e[2]);
        // Leaning past the angle at which the box would stand back up, so that it comes to rest
        // on its neighbour (paper 001's C^l / C^r).
        let lean = messy[i].then(|| ((t / h).atan() + uniform(rng, 0.03, 0.15)).min(0.6));
        for new_row in [false, true] {
            if new_row {
                if !row_started {
                    return None;
                }
                cursor_x = uniform(rng, 0.002, 0.02);
                left = wall;
                row_front = row_back + uniform(rng, 0.005, 0.02);
                row_started = false;
            }
            let (centre_x, rotation, right_edge, top) = match lean {
                None => {
                    let top = LeftNeighbour {
                        x: cursor_x + t,
                        z: h,
                        slope: 0.0,
                    };
                    (
                        cursor_x + t / 2.0,
                        UnitQuaternion::identity(),
                        cursor_x + t,
                        top,
                    )
                }
                Some(theta) => {
                    let (sin, cos) = theta.sin_cos();
                    // The pivot is the bottom-left edge; the left face rises at slope tan(theta).
                    let pivot = if h * cos >= left.z {
                        left.x + left.z * theta.tan()
                    } else {
                        left.x + (left.z - h * cos) * left.slope + h * sin
                    } + LEAN_CLEARANCE;
                    let pivot = pivot.max(cursor_x);
                    // Box axes in the x-z plane: across = (cos, sin), up = (-sin, cos).
                    let centre = pivot + t / 2.0 * cos - h / 2.0 * sin;
                    let top = LeftNeighbour {
                        x: pivot + t * cos - h * sin,
                        z: t * sin + h * cos,
                        slope: theta.tan(),
                    };
                    let rotation = UnitQuaternion::from_euler_angles(0.0, -theta, 0.0);
                    (centre, rotation, pivot + t * cos, top)
                }
            };
            if right_edge > shelf.width - 0.002 {
                continue;
            }
            if row_front + depth > shelf.depth - 0.002 {
                return None;
            }
            let mut b = placed(
                [t, depth, h],
                rotation,
                0.0,
                row_front + depth / 2.0,
                DROP_GAP,
            );
            b.center.x = centre_x;
            out.push((types[i], b));
            row_back = row_back.max(row_front + depth);
            cursor_x = right_edge + uniform(rng, 0.002, 0.025);
            left = top;
            row_started = true;
            break;
        }
        if !row_started {
            return None;
        }
    }
    if lean_right {
        for (_, b) in &mut out {
            b.center.x = shelf.width - b.center.x;
            b.rotation = b.rotation.inverse();
        }
    }
    Some(out)
}

/// How low a box can be dropped straight down onto the floor or the boxes already placed: the
/// height of its lowest point after a shape cast from above the shelf. Exact for any pose, where
/// a height map of bounding boxes would leave tilted boxes hovering.
fn drop_bottom(shelf: &Shelf, placed: &[(BoxType, OrientedBox)], b: &OrientedBox) -> f64 {
    let start_height = shelf.height + 0.01;
    let mut start = *b;
    start.center.z += start_height - b.aabb().0.z;
    let world = Isometry3::identity();
    let down = Vector3::new(0.0, 0.0, -1.0);
    let options = ShapeCastOptions::with_max_time_of_impact(start_height as f32);
    let (pose, shape) = (start.pose_f32(&world), start.cuboid());
    let fall = placed
        .iter()
        .filter_map(|(_, other)| {
            query::cast_shapes(
                &pose,
                &down,
                &shape,
                &other.pose_f32(&world),
                &Vector3::zeros(),
                &other.cuboid(),
                options,
            )
            .ok()
            .flatten()
            .map(|hit| f64::from(hit.time_of_impact))
        })
        .fold(start_height, f64::min);
    start_height - fall
}

fn stacked(
    shelf: &Shelf,
    types: &[BoxType],
    messy: &[bool],
    rng: &mut ChaCha8Rng,
) -> Option<Vec<(BoxType, OrientedBox)>> {
    let mut out: Vec<(BoxType, OrientedBox)> = Vec::with_capacity(types.len());
    for (i, ty) in types.iter().enumerate() {
        // Lying flat: longest along x, thinnest up.
        let e = ty.extents;
        let rotation = if messy[i] {
            UnitQuaternion::from_euler_angles(
                uniform(rng, -0.15, 0.15),
                uniform(rng, -0.15, 0.15),
                uniform(rng, -0.6, 0.6),
            )
        } else {
            UnitQuaternion::identity()
        };
        let probe = placed(e, rotation, 0.0, 0.0, 0.0);
        let (lo, hi) = probe.aabb();
        let (hx, hy, height) = ((hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0, hi.z - lo.z);
        if 2.0 * hx > shelf.width - 0.004 {
            return None;
        }
        // Draw candidate spots, half of them over an existing box so that stacks grow, and keep
        // those that fit under the shelf's top. Taking the lowest half the time keeps the piles
        // compact enough for ten boxes; the rest of the time any spot that fits will do.
        let mut fitting: Vec<(f64, f64, f64)> = Vec::new();
        for _ in 0..STACK_CANDIDATES {
            let x = if !out.is_empty() && rng.random_bool(0.5) {
                let (_, under) = out[rng.random_range(0..out.len())];
                under.center.x + uniform(rng, -0.25, 0.25) * under.size.x
            } else {
                uniform(rng, hx, shelf.width - hx)
            };
            let x = x.clamp(hx + 0.002, shelf.width - hx - 0.002);
            let y = uniform(
                rng,
                hy + 0.005,
                (shelf.depth * 0.8).max(2.0 * hy + 0.01) - hy,
            );
            let bottom = drop_bottom(shelf, &out, &placed(e, rotation, x, y, 0.0)) + DROP_GAP;
            if bottom + height <= shelf.height - 0.005 {
                fitting.push((x, y, bottom));
            }
        }
        if fitting.is_empty() {
            return None;
        }
        let pick = if rng.random_bool(0.5) {
            fitting
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.2.total_cmp(&b.1.2))
                .map(|(k, _)| k)
                .unwrap_or(0)
        } else {
            rng.random_range(0..fitting.len())
        };
        let (x, y, bottom) = fitting[pick];
        out.push((*ty, placed(e, rotation, x, y, bottom)));
    }
    Some(out)
}

fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    // A normalised 4D Gaussian is uniform on the rotation group.
    loop {
        let q = Quaternion::new(gaussian(rng), gaussian(rng), gaussian(rng), gaussian(rng));
        if q.norm() > 1e-6 {
            return UnitQuaternion::from_quaternion(q);
        }
    }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller; keeps the generator on one random stream without another distribution type.
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Drops the boxes one by one at random poses from random heights above the pile, letting each
/// come to rest in the physics twin before the next falls.
fn random(
    shelf: &Shelf,
    types: &[BoxType],
    params: &SimParams,
    rng: &mut ChaCha8Rng,
) -> Option<Vec<(BoxType, OrientedBox)>> {
    let mut twin = PhysicsTwin::new(shelf, &[], params);
    let mut dropped: Vec<(BoxType, OrientedBox)> = Vec::with_capacity(types.len());
    for (i, ty) in types.iter().enumerate() {
        let id = (i + 1) as ObjectId;
        let mut done = false;
        for _ in 0..20 {
            let rotation = random_rotation(rng);
            let probe = placed(ty.extents, rotation, 0.0, 0.0, 0.0);
            let (lo, hi) = probe.aabb();
            let (hx, hy, height) = ((hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0, hi.z - lo.z);
            if 2.0 * hx > shelf.width - 0.004 || 2.0 * hy > shelf.depth - 0.004 {
                continue;
            }
            let x = uniform(rng, hx + 0.002, shelf.width - hx - 0.002);
            // Keep drops back from the open front, so that few bounce out.
            let y = uniform(rng, hy + 0.05, shelf.depth - hy - 0.002);
            let bottom = drop_bottom(shelf, &dropped, &placed(ty.extents, rotation, x, y, 0.0))
                + uniform(rng, 0.005, 0.06);
            if bottom + height > shelf.height - 0.005 {
                continue;
            }
            twin.add_box(id, &placed(ty.extents, rotation, x, y, bottom));
            twin.settle();
            dropped = twin
                .boxes()
                .into_iter()
                .zip(types)
                .map(|((_, b), t)| (*t, b))
                .collect();
            done = true;
            break;
        }
        if !done {
            return None;
        }
    }
    // A box that bounced out of the open front spoils the layout.
    dropped
        .iter()
        .all(|(_, b)| shelf.contains(&b.center, 0.005))
        .then_some(dropped)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(arrangement: Arrangement, objects: usize, seed: u64) -> GenerateOptions {
        GenerateOptions {
            arrangement,
            objects,
            seed,
            disorganized: false,
            build: BuildOptions {
                width: 160,
                height: 120,
                ..BuildOptions::default()
            },
        }
    }

    #[test]
    fn layouts_fit_the_shelf_without_overlap() {
        let shelf = Shelf::default();
        for arrangement in [
            Arrangement::Shelved,
            Arrangement::Stacked,
            Arrangement::Random,
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let mut fitted = 0;
            for _ in 0..20 {
                let Some(spec) = layout(&shelf, &opts(arrangement, 8, 0), &mut rng) else {
                    continue;
                };
                fitted += 1;
                for b in &spec.boxes {
                    if arrangement == Arrangement::Random {
                        // Random layouts come settled: boxes may overhang the open front.
                        assert!(shelf.contains(&b.geometry.center, 0.005), "{b:?}");
                        continue;
                    }
                    let (lo, hi) = b.geometry.aabb();
                    assert!(lo.x >= 0.0 && hi.x <= shelf.width, "{arrangement}: {b:?}");
                    assert!(lo.y >= 0.0 && hi.y <= shelf.depth, "{arrangement}: {b:?}");
                    assert!(lo.z > 0.0 && hi.z <= shelf.height, "{arrangement}: {b:?}");
                }
            }
            // Random drops sometimes bounce a box out of the open front; generate() retries.
            let need = if arrangement == Arrangement::Random {
                5
            } else {
                10
            };
            assert!(
                fitted >= need,
                "{arrangement}: only {fitted} of 20 layouts fitted"
            );
        }
    }

    #[test]
    fn every_arrangement_generates() {
        for arrangement in [
            Arrangement::Shelved,
            Arrangement::Stacked,
            Arrangement::Random,
        ] {
            let scene = generate(&opts(arrangement, 6, 5)).unwrap();
            assert_eq!(scene.objects.len(), 6);
            assert_eq!(scene.metadata["arrangement"], json!(arrangement.name()));
        }
    }

    #[test]
    fn settled_stacked_scenes_stay_at_rest() {
        for seed in [2, 3, 4] {
            let scene = generate(&opts(Arrangement::Stacked, 8, seed)).unwrap();
            let boxes = scene.boxes();
            let mut twin =
                crate::sim::PhysicsTwin::new(&scene.shelf, &boxes, &SimParams::default());
            twin.run_for(2.0);
            for m in crate::sim::motions(&boxes, &twin.boxes()) {
                assert!(m.displacement < 0.001, "seed {seed}: {m:?}");
            }
        }
    }

    #[test]
    fn same_seed_same_scene_other_seed_other_scene() {
        let a = generate(&opts(Arrangement::Random, 7, 9)).unwrap();
        assert_eq!(a, generate(&opts(Arrangement::Random, 7, 9)).unwrap());
        assert_ne!(
            a.objects,
            generate(&opts(Arrangement::Random, 7, 10)).unwrap().objects
        );
    }

    #[test]
    fn disorganized_scenes_tilt_half_the_objects() {
        let mut o = opts(Arrangement::Shelved, 6, 4);
        o.disorganized = true;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let spec = layout(&Shelf::default(), &o, &mut rng).unwrap();
        let tilted = spec
            .boxes
            .iter()
            .filter(|b| b.geometry.rotation.angle() > 0.1)
            .count();
        assert_eq!(tilted, 3);
    }

    #[test]
    fn stacked_scenes_have_support() {
        let scene = generate(&opts(Arrangement::Stacked, 8, 2)).unwrap();
        assert!(!scene.support.is_empty());
    }

    #[test]
    fn drops_land_on_what_is_below() {
        let shelf = Shelf::default();
        let cube = BOX_TYPES[4];
        let under = placed(cube.extents, UnitQuaternion::identity(), 0.1, 0.1, 0.0);
        let pile = [(cube, under)];
        let over = placed(cube.extents, UnitQuaternion::identity(), 0.12, 0.1, 0.0);
        assert!((drop_bottom(&shelf, &pile, &over) - 0.07).abs() < 1e-5);
        let beside = placed(cube.extents, UnitQuaternion::identity(), 0.2, 0.1, 0.0);
        assert!(drop_bottom(&shelf, &pile, &beside).abs() < 1e-5);
        // A box turned 45 degrees about x over the cube's edge lands on the edge, lower than its
        // bounding box would suggest.
        let tilted = placed(
            cube.extents,
            UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_4, 0.0, 0.0),
            0.1,
            0.1,
            0.0,
        );
        let bottom = drop_bottom(&shelf, &pile, &tilted);
        assert!((bottom - 0.07).abs() < 1e-5, "{bottom}");
    }

    #[test]
    fn object_count_is_checked() {
        assert_eq!(
            generate(&opts(Arrangement::Random, 0, 1)),
            Err(GenerateError::ObjectCount(0))
        );
    }
}
