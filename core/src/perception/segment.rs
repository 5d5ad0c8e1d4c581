//! Objects out of a depth image: the pipeline of paper 003 section 2.1 (pass-through, voxel grid,
//! RANSAC removal of the shelf's planes, Euclidean clustering, bounding-box decomposition), and
//! the alternative of paper 000 IV-B, depth region growing under a smoothness constraint.
//!
//! The depth image is organized, so the per-pixel passes (smoothing, normals, region growing,
//! painting labels back) walk the pixel grid; the unorganized steps (voxels, RANSAC, k-d tree
//! clustering, PCA) run on the cloud.

use std::collections::{BTreeMap, HashMap};

use image::Luma;
use nalgebra::{Point3, Vector3};

use super::cloud::{self, Bounds};
use super::cluster::euclidean_clusters;
use super::colour::{goods_parts, same_part};
pub use super::flush::FlushParams;
use super::flush::split_flush_faces;
use super::obb::{DecompositionParams, decompose, face_box};
use super::occlusion::join_occluded;
use super::plane::{FoundPlane, Plane, ShelfPlaneParams, find_shelf_planes, shelf_planes};
use crate::scene::{Camera, DepthImage, LabelImage, ObjectId, OrientedBox, RgbImage, Shelf};

/// Which way clusters are found once the shelf is gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Pixel-grid region growing under a smoothness constraint, then surface patches that meet
    /// at a convex edge joined into one object (paper 000 IV-B). Separates touching objects.
    RegionGrowing,
    /// Euclidean clustering of the voxel cloud with a k-d tree, clusters split by bounding-box
    /// decomposition (paper 003).
    Euclidean,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::RegionGrowing => "region-growing",
            Method::Euclidean => "euclidean",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "region-growing" => Ok(Method::RegionGrowing),
            "euclidean" => Ok(Method::Euclidean),
            other => Err(format!(
                "unknown segmentation method '{other}' (expected region-growing or euclidean)"
            )),
        }
    }
}

/// Every knob of the segmentation, in metres and radians. The defaults were tuned on generated
/// scenes under the Kinect-class noise model; docs/import.md gives their accuracy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    pub method: Method,
    /// Pass-through: points farther than this outside the shelf compartment are dropped.
    pub margin: f32,
    /// Pass-through: how far in front of the compartment's open face points are kept. Goods
    /// overhang the front edge, half a box and more when they lie tilted.
    pub front_reach: f32,
    /// Side of a voxel for down-sampling.
    pub voxel: f32,
    /// The RANSAC search for the shelf's floor, walls and top.
    pub planes: ShelfPlaneParams,
    /// A pixel within this distance of a shelf plane belongs to the shelf...
    pub plane_distance: f32,
    /// ...unless its surface normal is more than this far from the plane's: the bottom rows of a
    /// box's front face are as close to the floor as the floor in front of it.
    pub plane_normal_angle: f32,
    /// Half-width (pixels) of the window the depth is smoothed over before normals are taken.
    pub smoothing_radius: u32,
    /// Depths further apart than this are not averaged together by the smoothing.
    pub smoothing_jump: f32,
    /// Half the baseline (pixels) of the central differences that give normals.
    pub normal_radius: u32,
    /// Neighbouring pixels are on one surface when their points are closer than
    /// `continuity + continuity_per_pixel * footprint`, the footprint being one pixel's width
    /// at that depth: steep surfaces spread their points apart.
    pub continuity: f32,
    pub continuity_per_pixel: f32,
    /// Neighbouring pixels farther apart than this are never one surface, however well their
    /// planes agree.
    pub max_gap: f32,
    /// Region growing: a pixel joins a region when its normal is within this angle of the
    /// region's mean normal.
    pub smoothness: f32,
    /// Region growing, with a colour image registered to the depth: neighbouring pixels are one
    /// surface only when their chromaticities (each channel's share of the pixel's brightness,
    /// which shading leaves alone) differ by less than this. Separates goods of different
    /// colours whose fronts stand flush, which depth cannot. 0 leaves colour out.
    pub colour_jump: f32,
    /// With a colour image registered to the depth: two patches whose dominant colours (the
    /// chromaticity most of each patch's pixels show, which a print over part of a face leaves
    /// alone) differ by this much or more are never joined into one object, by any step.
    /// Region growing itself does not read it, so unlike `colour_jump` it never cuts a face.
    /// 0 leaves it out.
    pub colour_join: f32,
    /// With a colour image and `colour_join`: a patch region growing grew over goods of
    /// different colours (no dominant colour; up to four colours, each on a convex part of it
    /// at least 30 mm wide) is grown again with those parts kept apart, when of each two of
    /// its colours at most this share of the fewer's pixels lies inside the convex hull of
    /// the other's. Print on a face lies inside the hull of the face's own colour. 0 turns
    /// it off.
    pub colour_split: f32,
    /// Regions smaller than this (pixels) join the neighbour they share most border with.
    pub min_patch: usize,
    /// Two patches meeting at an edge are one object when the edge is convex by at least this
    /// much (cosine-like score in [-1, 1]).
    pub convexity: f32,
    /// Patches whose mean normals differ by less than this (length of their difference) are
    /// parallel and never join: their edge has no convexity to judge, and region growing does
    /// not split one plane in two, so parallel neighbours are a step between two objects. The
    /// default, about 17 degrees, is wide: two faces of one box are square, and the convexity
    /// of two patches a dozen degrees apart is a sign that noise sets.
    pub parallel: f32,
    /// Border pixels two patches need to share before their edge is judged.
    pub min_border: usize,
    /// Two patches are faces of one box only when their border runs along the line where their
    /// planes cross: the cosine between the two directions must reach this. A box resting on
    /// another borders it along its bottom edge, whatever way their faces turn. 0 turns the
    /// test off.
    pub edge_alignment: f32,
    /// A box's faces are parallel or square to each other: two objects do not join when a face
    /// of one is more than this angle from both parallel and square to a face of the other,
    /// such as the fronts of two boxes of one height, turned differently, that share a top in
    /// depth. 0 turns the test off...
    pub oblique: f32,
    /// ...and only faces with at least this many pixels 6 pixels deep inside them take part:
    /// the thin band that smoothing leaves along a step between two faces has a normal
    /// halfway between them.
    pub oblique_pixels: usize,
    /// Two objects are one face cut in two by something in front of it when a face of each
    /// (faces that do not touch) lies within this distance of one plane, their points within
    /// half of it... 0 turns the test off, and region growing's exception for parallel faces
    /// within this distance of one plane, which it otherwise lets share an object.
    pub occluded_distance: f32,
    /// ...their planes' normals are within this angle...
    pub occluded_angle: f32,
    /// ...and at most this share of their convex outline in the image shows anything but the
    /// two faces and surfaces nearer than their plane (docs/import.md gives the other tests).
    pub occluded_stray: f32,
    /// Two square faces whose stretches along the line where their planes cross do not
    /// overlap (something in front hides their shared edge) are one box's when each comes
    /// within this distance of the other's plane. 0 turns this off.
    pub occluded_reach: f32,
    /// A face that is the fronts of boxes standing flush is cut in two when the cut explains
    /// open space (rectangle in which the camera sees past the face's plane) of at least this
    /// share of the face's area. 0 turns the test off (docs/import.md).
    pub notch_share: f32,
    /// What the camera sees counts as past a face's plane when it is this far behind it.
    pub notch_depth: f32,
    /// A face is also cut in two where its two parts are each flat and their planes lie at
    /// least this far apart along the seam: fronts of goods standing a few millimetres apart,
    /// which region growing takes for one surface under the sensor's noise. 0 turns the test
    /// off (docs/import.md).
    pub step_depth: f32,
    /// A face is also cut in two where its two parts are each flat and their planes meet at
    /// at least this angle along the seam: one box's face is flat, and region growing follows
    /// a shallow crease between two boxes' fronts turned a few degrees against each other. 0
    /// turns the test off (docs/import.md).
    pub crease_angle: f32,
    /// A face is also cut at a waist at most this wide where it is two convex parts and its
    /// hull holds open space theirs do not: fronts in one plane, one leaning, that touch at a
    /// corner. 0 turns the test off (docs/import.md).
    pub waist_width: f32,
    /// Euclidean clustering: the distance below which voxels are neighbours.
    pub cluster_tolerance: f32,
    /// Euclidean clustering: the fewest voxels a cluster keeps.
    pub min_cluster_voxels: usize,
    pub decomposition: DecompositionParams,
    /// Objects with fewer pixels are dropped.
    pub min_object: usize,
    /// Pieces nowhere this many pixels wide (across and down) join the object they border most.
    pub sliver_width: usize,
    /// Passes that give a pixel with no return the label most of its neighbours have.
    pub fill_passes: usize,
    /// Boxes take their axes from their faces' normals; a second face direction counts when at
    /// least this share of the object's normals show it.
    pub second_face_share: f64,
    /// Imported boxes thinner than this along the viewing direction are extended away from the
    /// camera: a camera sees the front of a box, not its depth.
    pub min_thickness: f32,

    // The finer rules of the stages, each documented where it acts.
    /// Colour: a pixel's chromaticity is unknown where r + g + b is under this, noise swamping
    /// the shares.
    pub min_brightness: f32,
    /// Colour: the fewest bright pixels a patch must have for a dominant colour...
    pub dominant_pixels: u32,
    /// ...and the share of them its dominant colour must hold. A plain face shows its colour
    /// over 97 % and more; on printed packaging a band, a logo and text can be most of what
    /// shows of a face partly hidden, and a colour held by only 60 % split such boxes.
    pub dominant_share: f32,
    /// A fitted compartment's plane is a wall only when its surface spans at least this share
    /// of the compartment along each of its own axes...
    pub wall_span: f32,
    /// ...and at most this share of its image region shows no return or something behind it:
    /// a real wall is seen wherever nothing stands in front of it.
    pub wall_gaps: f32,
    /// Region growing: a small region and the neighbour it would join, each with at least
    /// this many pixels with a normal...
    pub hollow_pixels: usize,
    /// ...whose normals turn by at least this angle...
    pub hollow_turn: f32,
    /// ...and whose edge is concave by at least this much (convexity score, negated), are two
    /// surfaces: a face of a small box behind or on the neighbour, not noise on it.
    pub small_hollow: f32,
    /// Bands (a top seen at a grazing angle, the mixed edge of a face) are objects of fewer
    /// than this many pixels with no pixel deep inside...
    pub band_pixels: usize,
    /// ...at most this many pixels wide (pixels per pixel of the border they join along)...
    pub band_width: usize,
    /// ...that join an object across an edge no more concave than this.
    pub band_hollow: f32,
    /// A pixel lies deep inside its patch when it is the middle of a square this many pixels
    /// wide all in the patch: a patch's normal is sure where it has many.
    pub deep_width: usize,
    /// A thread of a patch (a piece nowhere `sliver_width` wide running between two other
    /// patches) has at least this many pixels...
    pub min_thread_pixels: usize,
    /// ...and its patch is at least this many times its size.
    pub patch_per_thread: usize,
    /// Two faces of one small box are at least this angle apart (small faces' normals are
    /// noisy)...
    pub small_box_turn: f32,
    /// ...and touch across at most this many pixels without a return.
    pub hole_reach: usize,
    /// Faces cut in two by something in front: objects this many pixels apart along a row or
    /// column border each other (an occluder borders what it hides across the sensor's shadow
    /// at its edge)...
    pub occluder_reach: usize,
    /// ...the band (pixels) along a nearer surface's outline where depth mixes near and far,
    /// through which no path between the two pieces runs...
    pub occluder_band: usize,
    /// ...the band (pixels) of a face's edge that its box's next face takes, which is no
    /// stray surface inside the pieces' outline...
    pub own_band: usize,
    /// ...of two square faces, the share of the shorter one's reach along their crease the
    /// other's must cover (small: a box seen past a narrower one may show one face along most
    /// of their edge and the other only at one end)...
    pub crease_overlap: f64,
    /// ...how far apart what shows of a top and of a front beside it may end along their edge
    /// when only the front comes up to the top's plane: the stretch goods in front hide...
    pub hidden_edge: f64,
    /// ...and the cosine with world up from which a face counts as a top.
    pub top_up: f64,
    /// Colour: a pixel counts for one of a patch's colours when it lies within this share of
    /// `colour_join` of it (at a half no pixel counts for two; pixels of the blur along a seam
    /// count for none)...
    pub colour_side_share: f32,
    /// ...and a patch is goods of several colours only when its parts' colours hold this
    /// share of its bright pixels together (a printed face shows its print's colours too).
    pub colour_parts_share: f32,
    /// A fitted compartment leaves out this share of the points at each end of each axis:
    /// stray returns (flying pixels, ringing), not the extent of what is seen.
    pub fit_stray_share: f64,
    /// The image area (pixels) the pixel counts and widths above are set for: a larger frame
    /// is reduced by a whole factor to about this size first (docs/import.md).
    pub working_pixels: f64,
    /// How the fronts of goods standing flush are told apart (`notch_share`, `step_depth`,
    /// `crease_angle` and `waist_width` say when; these say on what).
    pub flush: FlushParams,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            method: Method::RegionGrowing,
            margin: 0.02,
            front_reach: 0.15,
            voxel: 0.004,
            planes: ShelfPlaneParams::default(),
            plane_distance: 0.006,
            plane_normal_angle: 40f32.to_radians(),
            smoothing_radius: 2,
            smoothing_jump: 0.01,
            normal_radius: 1,
            continuity: 0.004,
            continuity_per_pixel: 5.0,
            max_gap: 0.03,
            smoothness: 20f32.to_radians(),
            colour_jump: COLOUR_JUMP,
            colour_join: COLOUR_JOIN,
            colour_split: COLOUR_SPLIT,
            min_patch: 250,
            convexity: 0.0,
            parallel: 0.3,
            min_border: 6,
            edge_alignment: 0.75,
            oblique: 25f32.to_radians(),
            oblique_pixels: 200,
            occluded_distance: 0.01,
            occluded_angle: 10f32.to_radians(),
            occluded_stray: 0.035,
            occluded_reach: 0.005,
            notch_share: 0.03,
            notch_depth: 0.01,
            step_depth: 0.003,
            crease_angle: 8f32.to_radians(),
            waist_width: 0.032,
            cluster_tolerance: 0.009,
            min_cluster_voxels: 15,
            decomposition: DecompositionParams::default(),
            min_object: 300,
            sliver_width: 5,
            fill_passes: 2,
            second_face_share: 0.1,
            min_thickness: 0.02,
            min_brightness: 60.0,
            dominant_pixels: 100,
            dominant_share: 0.8,
            wall_span: 0.5,
            wall_gaps: 0.25,
            hollow_pixels: 50,
            hollow_turn: 45f32.to_radians(),
            small_hollow: 0.1,
            band_pixels: 1000,
            band_width: 8,
            band_hollow: 0.1,
            deep_width: 12,
            min_thread_pixels: 40,
            patch_per_thread: 5,
            small_box_turn: 60f32.to_radians(),
            hole_reach: 3,
            occluder_reach: 3,
            occluder_band: 2,
            own_band: 3,
            crease_overlap: 0.15,
            hidden_edge: 0.05,
            top_up: 0.9,
            colour_side_share: 0.5,
            colour_parts_share: 0.8,
            fit_stray_share: 0.002,
            working_pixels: 640.0 * 480.0,
            flush: FlushParams::default(),
        }
    }
}

/// How a parameter is written on the command line: lengths in millimetres, angles in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamUnit {
    Millimetres,
    /// An area, in square millimetres.
    SquareMillimetres,
    Degrees,
    /// A plain number (a share, a cosine, a chromaticity distance).
    Number,
    /// A whole number (pixels, voxels, passes, iterations).
    Count,
}

/// The values one parameter takes, in the command line's units. The bounds keep every value
/// one the segmentation can run with: a voxel of 0 divides by zero, a smoothing radius of a
/// million pixels never ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamRange {
    pub unit: ParamUnit,
    pub min: f64,
    pub max: f64,
}

impl ParamRange {
    const fn new(unit: ParamUnit, min: f64, max: f64) -> Self {
        Self { unit, min, max }
    }

    fn describe(&self) -> String {
        let what = match self.unit {
            ParamUnit::Millimetres => "a length in millimetres",
            ParamUnit::SquareMillimetres => "an area in square millimetres",
            ParamUnit::Degrees => "an angle in degrees",
            ParamUnit::Number => "a number",
            ParamUnit::Count => "a whole number",
        };
        format!("{what} from {} to {}", self.min, self.max)
    }
}

/// Where a parameter's value lives in `SegmentParams`.
enum Slot<'a> {
    F32(&'a mut f32),
    F64(&'a mut f64),
    Usize(&'a mut usize),
    U32(&'a mut u32),
}

impl SegmentParams {
    /// Every numeric parameter by its documented name (docs/import.md); `method` is the one
    /// more.
    pub const NAMES: &'static [&'static str] = &[
        "margin",
        "front_reach",
        "voxel",
        "planes.search",
        "planes.max_tilt",
        "planes.min_inliers",
        "planes.ransac.distance",
        "planes.ransac.iterations",
        "plane_distance",
        "plane_normal_angle",
        "smoothing_radius",
        "smoothing_jump",
        "normal_radius",
        "continuity",
        "continuity_per_pixel",
        "max_gap",
        "smoothness",
        "colour_jump",
        "colour_join",
        "colour_split",
        "min_patch",
        "convexity",
        "parallel",
        "min_border",
        "oblique",
        "oblique_pixels",
        "edge_alignment",
        "occluded_distance",
        "occluded_angle",
        "occluded_stray",
        "occluded_reach",
        "notch_share",
        "notch_depth",
        "step_depth",
        "crease_angle",
        "waist_width",
        "cluster_tolerance",
        "min_cluster_voxels",
        "decomposition.threshold",
        "decomposition.positions",
        "decomposition.min_points",
        "decomposition.min_extent",
        "decomposition.max_depth",
        "min_object",
        "sliver_width",
        "fill_passes",
        "second_face_share",
        "min_thickness",
        "min_brightness",
        "dominant_pixels",
        "dominant_share",
        "wall_span",
        "wall_gaps",
        "hollow_pixels",
        "hollow_turn",
        "small_hollow",
        "band_pixels",
        "band_width",
        "band_hollow",
        "deep_width",
        "min_thread_pixels",
        "patch_per_thread",
        "small_box_turn",
        "hole_reach",
        "occluder_reach",
        "occluder_band",
        "own_band",
        "crease_overlap",
        "hidden_edge",
        "top_up",
        "colour_side_share",
        "colour_parts_share",
        "fit_stray_share",
        "working_pixels",
        "flush.cell",
        "flush.min_face_pixels",
        "flush.min_patch_pixels",
        "flush.min_part_side",
        "flush.min_notch_area",
        "flush.max_face_rms",
        "flush.max_step_part_rms",
        "flush.max_step_face_rms",
        "flush.min_step_gain",
        "flush.step_strip",
        "flush.outline_aligned",
        "flush.outline_gain",
        "flush.max_cuts",
    ];

    /// The values `name` takes; `None` for no such numeric parameter.
    pub fn range(name: &str) -> Option<ParamRange> {
        Self::default().slot(name).map(|(_, r)| r)
    }

    fn slot(&mut self, name: &str) -> Option<(Slot<'_>, ParamRange)> {
        use ParamUnit::{Count, Degrees, Millimetres as Mm, Number, SquareMillimetres as SquareMm};
        use Slot::{F32, F64, U32, Usize};
        const PIXELS: f64 = 1e8;
        let r = ParamRange::new;
        Some(match name {
            "margin" => (F32(&mut self.margin), r(Mm, 0.0, 1000.0)),
            "front_reach" => (F32(&mut self.front_reach), r(Mm, 0.0, 2000.0)),
            "voxel" => (F32(&mut self.voxel), r(Mm, 0.1, 100.0)),
            "planes.search" => (F32(&mut self.planes.search), r(Mm, 0.0, 1000.0)),
            "planes.max_tilt" => (F32(&mut self.planes.max_tilt), r(Degrees, 0.0, 90.0)),
            "planes.min_inliers" => (Usize(&mut self.planes.min_inliers), r(Count, 3.0, PIXELS)),
            "planes.ransac.distance" => (F32(&mut self.planes.ransac.distance), r(Mm, 0.01, 100.0)),
            "planes.ransac.iterations" => (
                Usize(&mut self.planes.ransac.iterations),
                r(Count, 1.0, 100_000.0),
            ),
            "plane_distance" => (F32(&mut self.plane_distance), r(Mm, 0.0, 100.0)),
            "plane_normal_angle" => (F32(&mut self.plane_normal_angle), r(Degrees, 0.0, 180.0)),
            "smoothing_radius" => (U32(&mut self.smoothing_radius), r(Count, 0.0, 20.0)),
            "smoothing_jump" => (F32(&mut self.smoothing_jump), r(Mm, 0.0, 1000.0)),
            "normal_radius" => (U32(&mut self.normal_radius), r(Count, 1.0, 20.0)),
            "continuity" => (F32(&mut self.continuity), r(Mm, 0.0, 1000.0)),
            "continuity_per_pixel" => (F32(&mut self.continuity_per_pixel), r(Number, 0.0, 1000.0)),
            "max_gap" => (F32(&mut self.max_gap), r(Mm, 0.0, 1000.0)),
            "smoothness" => (F32(&mut self.smoothness), r(Degrees, 0.0, 180.0)),
            // Chromaticities lie in the unit square: no two are more than 1.5 apart.
            "colour_jump" => (F32(&mut self.colour_jump), r(Number, 0.0, 1.5)),
            "colour_join" => (F32(&mut self.colour_join), r(Number, 0.0, 1.5)),
            "colour_split" => (F32(&mut self.colour_split), r(Number, 0.0, 1.0)),
            "min_patch" => (Usize(&mut self.min_patch), r(Count, 0.0, PIXELS)),
            // The one signed parameter: a small negative value tolerates slightly concave edges
            // (LCCP's concavity tolerance).
            "convexity" => (F32(&mut self.convexity), r(Number, -1.0, 1.0)),
            "parallel" => (F32(&mut self.parallel), r(Number, 0.0, 2.0)),
            "min_border" => (Usize(&mut self.min_border), r(Count, 0.0, PIXELS)),
            "oblique" => (F32(&mut self.oblique), r(Degrees, 0.0, 90.0)),
            "oblique_pixels" => (Usize(&mut self.oblique_pixels), r(Count, 0.0, PIXELS)),
            "edge_alignment" => (F32(&mut self.edge_alignment), r(Number, 0.0, 1.0)),
            "occluded_distance" => (F32(&mut self.occluded_distance), r(Mm, 0.0, 1000.0)),
            "occluded_angle" => (F32(&mut self.occluded_angle), r(Degrees, 0.0, 90.0)),
            "occluded_stray" => (F32(&mut self.occluded_stray), r(Number, 0.0, 1.0)),
            "occluded_reach" => (F32(&mut self.occluded_reach), r(Mm, 0.0, 1000.0)),
            "notch_share" => (F32(&mut self.notch_share), r(Number, 0.0, 1.0)),
            "notch_depth" => (F32(&mut self.notch_depth), r(Mm, 0.0, 1000.0)),
            "step_depth" => (F32(&mut self.step_depth), r(Mm, 0.0, 1000.0)),
            "crease_angle" => (F32(&mut self.crease_angle), r(Degrees, 0.0, 90.0)),
            "waist_width" => (F32(&mut self.waist_width), r(Mm, 0.0, 1000.0)),
            "cluster_tolerance" => (F32(&mut self.cluster_tolerance), r(Mm, 0.1, 1000.0)),
            "min_cluster_voxels" => (Usize(&mut self.min_cluster_voxels), r(Count, 1.0, PIXELS)),
            "decomposition.threshold" => {
                (F64(&mut self.decomposition.threshold), r(Number, 0.0, 1.0))
            }
            "decomposition.positions" => (
                Usize(&mut self.decomposition.positions),
                r(Count, 1.0, 1000.0),
            ),
            "decomposition.min_points" => (
                Usize(&mut self.decomposition.min_points),
                r(Count, 1.0, PIXELS),
            ),
            "decomposition.min_extent" => {
                (F64(&mut self.decomposition.min_extent), r(Mm, 0.0, 1000.0))
            }
            "decomposition.max_depth" => (
                Usize(&mut self.decomposition.max_depth),
                r(Count, 0.0, 16.0),
            ),
            "min_object" => (Usize(&mut self.min_object), r(Count, 0.0, PIXELS)),
            "sliver_width" => (Usize(&mut self.sliver_width), r(Count, 0.0, 1000.0)),
            "fill_passes" => (Usize(&mut self.fill_passes), r(Count, 0.0, 100.0)),
            "second_face_share" => (F64(&mut self.second_face_share), r(Number, 0.0, 1.0)),
            "min_thickness" => (F32(&mut self.min_thickness), r(Mm, 0.0, 1000.0)),
            // r + g + b of an 8-bit pixel: 0 to 765.
            "min_brightness" => (F32(&mut self.min_brightness), r(Number, 0.0, 765.0)),
            "dominant_pixels" => (U32(&mut self.dominant_pixels), r(Count, 0.0, PIXELS)),
            "dominant_share" => (F32(&mut self.dominant_share), r(Number, 0.0, 1.0)),
            "wall_span" => (F32(&mut self.wall_span), r(Number, 0.0, 1.0)),
            "wall_gaps" => (F32(&mut self.wall_gaps), r(Number, 0.0, 1.0)),
            "hollow_pixels" => (Usize(&mut self.hollow_pixels), r(Count, 0.0, PIXELS)),
            "hollow_turn" => (F32(&mut self.hollow_turn), r(Degrees, 0.0, 180.0)),
            "small_hollow" => (F32(&mut self.small_hollow), r(Number, 0.0, 2.0)),
            "band_pixels" => (Usize(&mut self.band_pixels), r(Count, 0.0, PIXELS)),
            "band_width" => (Usize(&mut self.band_width), r(Count, 0.0, 1000.0)),
            "band_hollow" => (F32(&mut self.band_hollow), r(Number, 0.0, 2.0)),
            "deep_width" => (Usize(&mut self.deep_width), r(Count, 0.0, 200.0)),
            "min_thread_pixels" => (Usize(&mut self.min_thread_pixels), r(Count, 0.0, PIXELS)),
            "patch_per_thread" => (Usize(&mut self.patch_per_thread), r(Count, 0.0, 1000.0)),
            "small_box_turn" => (F32(&mut self.small_box_turn), r(Degrees, 0.0, 180.0)),
            "hole_reach" => (Usize(&mut self.hole_reach), r(Count, 0.0, 100.0)),
            "occluder_reach" => (Usize(&mut self.occluder_reach), r(Count, 0.0, 100.0)),
            "occluder_band" => (Usize(&mut self.occluder_band), r(Count, 0.0, 100.0)),
            "own_band" => (Usize(&mut self.own_band), r(Count, 0.0, 100.0)),
            "crease_overlap" => (F64(&mut self.crease_overlap), r(Number, 0.0, 1.0)),
            "hidden_edge" => (F64(&mut self.hidden_edge), r(Mm, 0.0, 1000.0)),
            "top_up" => (F64(&mut self.top_up), r(Number, 0.0, 1.0)),
            "colour_side_share" => (F32(&mut self.colour_side_share), r(Number, 0.0, 1.0)),
            "colour_parts_share" => (F32(&mut self.colour_parts_share), r(Number, 0.0, 1.0)),
            "fit_stray_share" => (F64(&mut self.fit_stray_share), r(Number, 0.0, 0.25)),
            // From a 16 x 16 frame to the largest image a scene may hold.
            "working_pixels" => (F64(&mut self.working_pixels), r(Count, 256.0, PIXELS)),
            "flush.cell" => (F64(&mut self.flush.cell), r(Mm, 0.5, 100.0)),
            "flush.min_face_pixels" => (
                Usize(&mut self.flush.min_face_pixels),
                r(Count, 0.0, PIXELS),
            ),
            "flush.min_patch_pixels" => (
                Usize(&mut self.flush.min_patch_pixels),
                r(Count, 0.0, PIXELS),
            ),
            "flush.min_part_side" => (F64(&mut self.flush.min_part_side), r(Mm, 0.0, 1000.0)),
            "flush.min_notch_area" => (F64(&mut self.flush.min_notch_area), r(SquareMm, 0.0, 1e6)),
            "flush.max_face_rms" => (F64(&mut self.flush.max_face_rms), r(Mm, 0.0, 100.0)),
            "flush.max_step_part_rms" => {
                (F64(&mut self.flush.max_step_part_rms), r(Mm, 0.0, 100.0))
            }
            "flush.max_step_face_rms" => {
                (F64(&mut self.flush.max_step_face_rms), r(Mm, 0.0, 100.0))
            }
            "flush.min_step_gain" => (F64(&mut self.flush.min_step_gain), r(Number, 0.0, 1.0)),
            "flush.step_strip" => (Usize(&mut self.flush.step_strip), r(Count, 1.0, 100.0)),
            // Compared four times over: past 22.5 degrees every side aligns with every other.
            "flush.outline_aligned" => {
                (F64(&mut self.flush.outline_aligned), r(Degrees, 0.0, 22.5))
            }
            "flush.outline_gain" => (F64(&mut self.flush.outline_gain), r(Number, 0.0, 100.0)),
            "flush.max_cuts" => (Usize(&mut self.flush.max_cuts), r(Count, 0.0, 8.0)),
            _ => return None,
        })
    }

    /// Sets one parameter by its documented name (docs/import.md), with lengths in millimetres
    /// and angles in degrees as the command line speaks them: `set("smoothness", "15")`. A
    /// value outside the parameter's range is refused with the range, and changes nothing.
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        if name == "method" {
            self.method = value.parse()?;
            return Ok(());
        }
        let Some((slot, range)) = self.slot(name) else {
            return Err(format!("no segmentation parameter '{name}'"));
        };
        let refused = || format!("{name}: '{value}' is not {}", range.describe());
        let v = match range.unit {
            ParamUnit::Count => value.trim().parse::<u64>().map_err(|_| refused())? as f64,
            _ => value.trim().parse::<f64>().map_err(|_| refused())?,
        };
        // NaN fails both comparisons, and so is refused too.
        if !(v >= range.min && v <= range.max) {
            return Err(refused());
        }
        let si = match range.unit {
            ParamUnit::Millimetres => v / 1000.0,
            ParamUnit::SquareMillimetres => v / 1e6,
            ParamUnit::Degrees => v.to_radians(),
            ParamUnit::Number | ParamUnit::Count => v,
        };
        match slot {
            Slot::F32(x) => *x = si as f32,
            Slot::F64(x) => *x = si,
            Slot::Usize(x) => *x = v as usize,
            Slot::U32(x) => *x = v as u32,
        }
        Ok(())
    }
}

/// What segmentation found.
#[derive(Debug, Clone)]
pub struct Segmentation {
    /// Instance masks, ids 1..=n, numbered left to right by mask centroid.
    pub masks: LabelImage,
    /// The oriented box of each object, world frame.
    pub boxes: BTreeMap<ObjectId, OrientedBox>,
    /// The shelf surfaces that were found and removed.
    pub planes: Vec<FoundPlane>,
}

pub(super) const NONE: u32 = u32::MAX;

/// The organized view of a frame: a smoothed point and a normal for every pixel with a return.
pub(super) struct Organized {
    pub(super) width: usize,
    pub(super) height: usize,
    /// World point per pixel; NaN where there is no return.
    pub(super) points: Vec<Point3<f32>>,
    /// Unit normal facing the camera; zero where unknown.
    pub(super) normals: Vec<Vector3<f32>>,
    /// Metres per pixel at each pixel's depth.
    footprint: Vec<f32>,
    /// The camera's position, world frame.
    pub(super) eye: Point3<f32>,
    /// Chromaticity (red and green shares of r + g + b) per pixel, from a colour image
    /// registered to the depth; None without one, NaN where a pixel is too dark to tell.
    pub(super) chroma: Option<Vec<[f32; 2]>>,
    /// Whether neighbouring pixels and regions are compared by colour (`colour_jump` above 0);
    /// `chroma` may be there for dominant colours alone.
    pixel_colour: bool,
    /// `SegmentParams::dominant_pixels` and `dominant_share`.
    dominant_pixels: u32,
    dominant_share: f32,
    /// The part of a patch of several goods each pixel is on (see [`goods_parts`]), when
    /// region growing runs again to keep such patches' parts apart.
    parts: Option<Vec<u32>>,
    /// Each pixel's line of sight, for pixels with no return too.
    pub(super) unproject: cloud::Unprojection,
    /// The farthest depth the frame's encoding holds (an 8-bit image over a known range), when
    /// there is one: a pixel with no return then saw nothing nearer, or a surface too dark.
    pub(super) range_limit: Option<f32>,
}

impl Organized {
    pub(super) fn valid(&self, i: usize) -> bool {
        !self.points[i].x.is_nan()
    }

    /// Whether neighbouring pixels lie on one surface. Each point must lie near the other's
    /// tangent plane: a face seen at a grazing angle spreads its pixels' points far apart but
    /// keeps them in its plane, while across a depth jump the nearer surface's plane is missed
    /// by the whole jump. Without a normal, plain distance decides.
    fn continuous(&self, i: usize, j: usize, params: &SegmentParams) -> bool {
        let limit = params.continuity + params.continuity_per_pixel * self.footprint[i];
        let d = self.points[j] - self.points[i];
        let (ni, nj) = (self.normals[i], self.normals[j]);
        if ni == Vector3::zeros() || nj == Vector3::zeros() {
            return d.norm_squared() <= limit * limit;
        }
        d.norm() <= params.max_gap && ni.dot(&d).abs() <= limit && nj.dot(&d).abs() <= limit
    }

    /// Mean chromaticity of each of `count` regions, None where colour is off or the region
    /// is too dark throughout to tell.
    pub(super) fn region_colours(&self, region: &[u32], count: usize) -> Vec<Option<[f32; 2]>> {
        let Some(chroma) = self.chroma.as_ref().filter(|_| self.pixel_colour) else {
            return vec![None; count];
        };
        let mut sums = vec![([0.0f32; 2], 0usize); count];
        for (&r, c) in region.iter().zip(chroma) {
            if r != NONE && !c[0].is_nan() {
                let s = &mut sums[r as usize];
                s.0[0] += c[0];
                s.0[1] += c[1];
                s.1 += 1;
            }
        }
        sums.into_iter()
            .map(|(sum, n)| (n > 0).then(|| [sum[0] / n as f32, sum[1] / n as f32]))
            .collect()
    }

    /// The dominant chromaticity of each of `count` labels: the colour most of its pixels
    /// show, from the fullest cell of a coarse histogram and the cells around it. None where
    /// colour is off, where fewer than `dominant_pixels` pixels are bright enough, or where no
    /// colour holds `dominant_share` of them (a patch mostly print, or the band along the seam
    /// of two boxes, half one colour and half the other).
    pub(super) fn dominant_colours(&self, labels: &[u32], count: usize) -> Vec<Option<[f32; 2]>> {
        let Some(chroma) = &self.chroma else {
            return vec![None; count];
        };
        let cell = |v: f32| (v / DOMINANT_CELL).floor().clamp(0.0, 255.0) as u64;
        // Each pixel as its label and histogram cell in one sortable key: sorted, a label's
        // cells lie together in cell order, counted as runs.
        let key = |l: u64, r: u64, g: u64| (l << 16) | (r << 8) | g;
        let keys: Vec<u64> = labels
            .iter()
            .zip(chroma)
            .filter(|&(&l, c)| l != NONE && !c[0].is_nan())
            .map(|(&l, c)| key(u64::from(l), cell(c[0]), cell(c[1])))
            .collect();
        let cells = counted(keys);
        let mut bright = vec![0u32; count];
        // The fullest cell of each label; ties go to the lower cell, which comes first.
        let mut fullest: Vec<Option<(u32, u64)>> = vec![None; count];
        for &(k, n) in &cells {
            let l = (k >> 16) as usize;
            bright[l] += n;
            if fullest[l].is_none_or(|(m, _)| n > m) {
                fullest[l] = Some((n, k));
            }
        }
        fullest
            .iter()
            .enumerate()
            .map(|(l, best)| {
                let (_, k) = (*best)?;
                let (colour, n) = colour_around((k >> 8) & 0xff, k & 0xff, |r, g| {
                    cells
                        .binary_search_by_key(&key(l as u64, r, g), |c| c.0)
                        .map_or(0, |at| cells[at].1)
                });
                (bright[l] >= self.dominant_pixels
                    && n as f32 >= self.dominant_share * bright[l] as f32)
                    .then_some(colour)
            })
            .collect()
    }

    /// Whether neighbouring pixels show one colour, as far as the colour image tells.
    fn same_colour(&self, i: usize, j: usize, params: &SegmentParams) -> bool {
        // No chromaticities without a colour image or with `colour_jump` 0.
        let Some(chroma) = self.chroma.as_ref().filter(|_| self.pixel_colour) else {
            return true;
        };
        let (a, b) = (chroma[i], chroma[j]);
        let d = (a[0] - b[0]).hypot(a[1] - b[1]);
        // NaN (too dark) compares false, and says nothing against joining.
        d.is_nan() || d < params.colour_jump
    }
}

/// Whether two mean chromaticities are one colour; unknown ones (no colour, too dark) say
/// nothing against it.
pub(super) fn same_chroma(
    a: Option<[f32; 2]>,
    b: Option<[f32; 2]>,
    params: &SegmentParams,
) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => (x[0] - y[0]).hypot(x[1] - y[1]) < params.colour_jump,
        _ => true,
    }
}

/// Each distinct key once, in order, with how often it occurs.
pub(super) fn counted<K: Ord + Copy>(mut keys: Vec<K>) -> Vec<(K, u32)> {
    keys.sort_unstable();
    let mut runs: Vec<(K, u32)> = Vec::new();
    for k in keys {
        match runs.last_mut() {
            Some((last, n)) if *last == k => *n += 1,
            _ => runs.push((k, 1)),
        }
    }
    runs
}

/// The mean chromaticity of the histogram cell (`r`, `g`) and its eight neighbours, weighted by
/// the pixels `count` gives each cell, and how many pixels that is.
pub(super) fn colour_around(r: u64, g: u64, count: impl Fn(u64, u64) -> u32) -> ([f32; 2], u32) {
    let (mut sum, mut n) = ([0.0f32; 2], 0u32);
    for cr in r.saturating_sub(1)..=(r + 1).min(255) {
        for cg in g.saturating_sub(1)..=(g + 1).min(255) {
            let k = count(cr, cg);
            sum[0] += k as f32 * (cr as f32 + 0.5) * DOMINANT_CELL;
            sum[1] += k as f32 * (cg as f32 + 0.5) * DOMINANT_CELL;
            n += k;
        }
    }
    ([sum[0] / n as f32, sum[1] / n as f32], n)
}

/// The side of a cell of the chromaticity histogram that finds a patch's dominant colour.
pub(super) const DOMINANT_CELL: f32 = 0.01;

/// Default of `SegmentParams::colour_join`.
const COLOUR_JOIN: f32 = 0.04;

/// Default of `SegmentParams::colour_split`: the least value of the plateau that seeds 1 to 5
/// of the evaluation give (0.3 to 0.5 put the same scenes right), well short of 1, where print
/// stops counting as print.
const COLOUR_SPLIT: f32 = 0.3;

/// Whether two dominant colours (see [`Organized::dominant_colours`]) belong to two objects;
/// unknown ones say nothing.
pub(super) fn distinct_colours(
    a: Option<[f32; 2]>,
    b: Option<[f32; 2]>,
    params: &SegmentParams,
) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => {
            params.colour_join > 0.0 && (x[0] - y[0]).hypot(x[1] - y[1]) >= params.colour_join
        }
        _ => false,
    }
}

/// Default of `SegmentParams::colour_jump`.
/// Off: printed packaging has colour edges inside its faces, and a face split by colour never
/// joins again (its pieces are parallel). Cells whose goods are plain-coloured turn it on
/// (0.04 measured best on plain generated goods).
const COLOUR_JUMP: f32 = 0.0;

fn chromaticity(colour: &RgbImage, min_brightness: f32) -> Vec<[f32; 2]> {
    colour
        .pixels()
        .map(|p| {
            let [r, g, b] = p.0.map(f32::from);
            let sum = r + g + b;
            if sum < min_brightness {
                [f32::NAN; 2]
            } else {
                [r / sum, g / sum]
            }
        })
        .collect()
}

fn smooth_depth(depth: &DepthImage, radius: u32, jump: f32) -> Vec<f32> {
    let (w, h) = (depth.width() as i64, depth.height() as i64);
    let raw = depth.as_raw();
    let r = i64::from(radius);
    let mut out = vec![0.0f32; raw.len()];
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let d0 = raw[i];
            if d0 <= 0.0 {
                continue;
            }
            let (mut sum, mut n) = (0.0f32, 0u32);
            for yy in (y - r).max(0)..=(y + r).min(h - 1) {
                for xx in (x - r).max(0)..=(x + r).min(w - 1) {
                    let d = raw[(yy * w + xx) as usize];
                    if d > 0.0 && (d - d0).abs() < jump {
                        sum += d;
                        n += 1;
                    }
                }
            }
            out[i] = sum / n as f32;
        }
    }
    out
}

fn organize(
    depth: &DepthImage,
    colour: Option<&RgbImage>,
    camera: &Camera,
    params: &SegmentParams,
) -> Organized {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    let smoothed = smooth_depth(depth, params.smoothing_radius, params.smoothing_jump);
    let unproject = cloud::Unprojection::new(camera);
    let nan = Point3::new(f32::NAN, f32::NAN, f32::NAN);
    let mut points = vec![nan; w * h];
    let mut footprint = vec![0.0; w * h];
    for (i, &z) in smoothed.iter().enumerate() {
        if z > 0.0 && z.is_finite() {
            points[i] = unproject.point((i % w) as f32, (i / w) as f32, z);
            footprint[i] = unproject.footprint(z);
        }
    }
    let eye = unproject.eye();
    let r = params.normal_radius as usize;
    let mut normals = vec![Vector3::zeros(); w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if points[i].x.is_nan() {
                continue;
            }
            // Central differences where both sides have a return, one-sided otherwise.
            let pick = |a: Option<usize>, b: Option<usize>| -> Option<Vector3<f32>> {
                let ok = |j: &usize| !points[*j].x.is_nan();
                match (a.filter(ok), b.filter(ok)) {
                    (Some(a), Some(b)) => Some(points[b] - points[a]),
                    (Some(a), None) => Some(points[i] - points[a]),
                    (None, Some(b)) => Some(points[b] - points[i]),
                    (None, None) => None,
                }
            };
            let du = pick(
                x.checked_sub(r).map(|xx| y * w + xx),
                (x + r < w).then(|| y * w + x + r),
            );
            let dv = pick(
                y.checked_sub(r).map(|yy| yy * w + x),
                (y + r < h).then(|| (y + r) * w + x),
            );
            if let (Some(du), Some(dv)) = (du, dv) {
                let n = du.cross(&dv);
                let len = n.norm();
                if len > 0.0 {
                    let n = n / len;
                    normals[i] = if n.dot(&(eye - points[i])) < 0.0 {
                        -n
                    } else {
                        n
                    };
                }
            }
        }
    }
    Organized {
        width: w,
        height: h,
        points,
        normals,
        footprint,
        eye,
        chroma: colour
            .filter(|c| {
                (params.colour_jump > 0.0 || params.colour_join > 0.0)
                    && c.dimensions() == depth.dimensions()
            })
            .map(|c| chromaticity(c, params.min_brightness)),
        dominant_pixels: params.dominant_pixels,
        dominant_share: params.dominant_share,
        pixel_colour: params.colour_jump > 0.0,
        parts: None,
        unproject,
        range_limit: None,
    }
}

/// Where a shelf's walls come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Walls {
    /// The set-up gives the shelf: a plane found where one of its walls should be is that wall.
    Given,
    /// The shelf was fitted around the frame: a plane found where the points end is a wall only
    /// when the frame shows it as one ([`seen_as_wall`]), never because it is the farthest or the
    /// largest surface (box fronts at the far end of a cut-off depth range are not a back wall).
    Seen,
}

/// Segments a depth frame seen by `camera` into objects in `shelf`, a shelf the set-up gives.
pub fn segment(
    depth: &DepthImage,
    colour: Option<&RgbImage>,
    camera: &Camera,
    shelf: &Shelf,
    params: &SegmentParams,
) -> Segmentation {
    segment_with_walls(depth, colour, camera, shelf, Walls::Given, None, params)
}

/// Whether the frame shows `plane` as a wall of the compartment `shelf`: its surface spans the
/// compartment, and within the image region it covers every pixel is on it or in front of it.
fn seen_as_wall(plane: &Plane, frame: &Organized, shelf: &Shelf, params: &SegmentParams) -> bool {
    let w = frame.width;
    let on: Vec<usize> = (0..frame.points.len())
        .filter(|&i| {
            frame.valid(i) && plane.signed_distance(&frame.points[i]).abs() <= params.plane_distance
        })
        .collect();
    if on.len() < params.planes.min_inliers {
        return false;
    }
    let spread = |mut v: Vec<f32>| -> (f32, f32) {
        let n = v.len();
        let (a, b) = (n / 50, n - 1 - n / 50);
        v.select_nth_unstable_by(a, f32::total_cmp);
        let lo = v[a];
        v.select_nth_unstable_by(b, f32::total_cmp);
        (lo, v[b])
    };
    let extent = [shelf.width as f32, shelf.depth as f32, shelf.height as f32];
    for (k, &span) in extent.iter().enumerate() {
        if plane.normal[k].abs() >= 0.5 {
            continue;
        }
        let (lo, hi) = spread(on.iter().map(|&i| frame.points[i][k]).collect());
        if hi - lo < params.wall_span * span {
            return false;
        }
    }
    let (x0, x1) = spread(on.iter().map(|&i| (i % w) as f32).collect());
    let (y0, y1) = spread(on.iter().map(|&i| (i / w) as f32).collect());
    let (mut gaps, mut area) = (0usize, 0usize);
    for y in y0 as usize..=y1 as usize {
        for x in x0 as usize..=x1 as usize {
            let i = y * w + x;
            area += 1;
            let behind =
                frame.valid(i) && plane.signed_distance(&frame.points[i]) < -params.plane_distance;
            gaps += usize::from(!frame.valid(i) || behind);
        }
    }
    (gaps as f32) <= params.wall_gaps * area as f32
}

/// Segments a depth frame seen by `camera` into objects in `shelf`, its walls trusted as
/// `walls` says; `range_limit` is the farthest depth (metres) the frame's encoding holds, where
/// there is one.
pub fn segment_with_walls(
    depth: &DepthImage,
    colour: Option<&RgbImage>,
    camera: &Camera,
    shelf: &Shelf,
    walls: Walls,
    range_limit: Option<f32>,
    params: &SegmentParams,
) -> Segmentation {
    let mut frame = organize(depth, colour, camera, params);
    frame.range_limit = range_limit;
    let bounds = Bounds::around(shelf, params.margin, params.front_reach);
    // The shelf's planes, found by RANSAC on the down-sampled cloud inside the pass-through box.
    let raw_cloud = cloud::pass_through(&cloud::from_depth(depth, camera), &bounds);
    let voxels = cloud::voxel_down_sample(&raw_cloud.points, params.voxel);
    let expected = shelf_planes(shelf.width as f32, shelf.depth as f32, shelf.height as f32);
    let mut planes = find_shelf_planes(&voxels.centroids, &expected, &params.planes);
    if walls == Walls::Seen {
        planes.retain(|found| seen_as_wall(&found.plane, &frame, shelf, params));
    }

    let cos_plane = params.plane_normal_angle.cos();
    let foreground: Vec<bool> = (0..frame.points.len())
        .map(|i| {
            let p = &frame.points[i];
            if !frame.valid(i) || !bounds.contains(p) {
                return false;
            }
            let n = frame.normals[i];
            let mut on_walls = 0;
            let shelf = planes.iter().any(|f| {
                let d = f.plane.signed_distance(p);
                let on_wall = d.abs() <= params.plane_distance;
                on_walls += usize::from(on_wall);
                // Behind a wall is outside the compartment; on it is the wall itself unless the
                // surface there faces another way.
                let wall = d < -params.plane_distance
                    || (on_wall && (n == Vector3::zeros() || n.dot(&f.plane.normal) >= cos_plane));
                // Where two walls meet, a normal is half the one's and half the other's and
                // passes neither wall's test; lying on both, it is the shelf's corner.
                wall || on_walls >= 2
            });
            !shelf
        })
        .collect();

    let (mut labels, faces, face_colours) = match params.method {
        Method::RegionGrowing => {
            let grown = region_growing(&frame, &foreground, params);
            match goods_parts(&frame, &grown.1, &grown.2, params) {
                Some(parts) => {
                    frame.parts = Some(parts);
                    region_growing(&frame, &foreground, params)
                }
                None => grown,
            }
        }
        Method::Euclidean => {
            let labels = euclidean(&frame, &foreground, params);
            let count = labels
                .iter()
                .filter(|&&l| l != NONE)
                .max()
                .map_or(0, |&l| l as usize + 1);
            let colours = frame.dominant_colours(&labels, count);
            (labels.clone(), labels, colours)
        }
    };
    absorb_slivers(&mut labels, frame.width, frame.height, params.sliver_width);
    join_occluded(&mut labels, &faces, &face_colours, &frame, params);
    if params.method == Method::RegionGrowing {
        let cut_parts = split_flush_faces(&mut labels, &faces, &frame, params);
        join_cut_parts(&mut labels, &faces, &frame, params, &cut_parts);
        join_small_box_faces(&mut labels, &faces, &frame, params);
    }
    let (w, h) = (frame.width as u32, frame.height as u32);
    let mut masks = relabel(&labels, w, h, params.min_object);
    fill_holes(&mut masks, depth, params.fill_passes);
    let boxes = object_boxes(&masks, &frame, camera, shelf, params);
    Segmentation {
        masks,
        boxes,
        planes,
    }
}

struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
        }
    }

    fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let up = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = up;
            a = up;
        }
        a
    }

    fn union(&mut self, a: u32, b: u32) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            // The smaller root wins, which keeps the result independent of the merge order.
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            self.parent[hi as usize] = lo;
        }
    }
}

/// Neighbours right and below, so that every 4-neighbour pair is visited once.
fn forward_neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % w, i / w);
    [(x + 1 < w).then_some(i + 1), (y + 1 < h).then_some(i + w)]
        .into_iter()
        .flatten()
}

pub(super) fn four_neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % w, i / w);
    [
        (x > 0).then(|| i - 1),
        (x + 1 < w).then_some(i + 1),
        (y > 0).then(|| i - w),
        (y + 1 < h).then_some(i + w),
    ]
    .into_iter()
    .flatten()
}

/// Region growing: seeds in order of flatness, each region growing over continuous neighbours
/// whose normal stays within `smoothness` of the region's mean normal (comparing with the mean,
/// not the neighbour, keeps a rounded edge from chaining two faces together). Then small regions
/// join a neighbour, and patches meeting at convex edges join into objects.
/// Returns each pixel's object, its face (the patch it grew in, after small regions joined) and
/// each face's dominant colour (see [`Organized::dominant_colours`]), indexed by face.
fn region_growing(
    frame: &Organized,
    foreground: &[bool],
    params: &SegmentParams,
) -> (Vec<u32>, Vec<u32>, Vec<Option<[f32; 2]>>) {
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    // Flatness: how far a pixel's normal is from its neighbours'. Bucketed, so seeds sort in
    // linear time.
    const BUCKETS: usize = 64;
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); BUCKETS];
    for i in 0..n {
        if !foreground[i] || frame.normals[i] == Vector3::zeros() {
            continue;
        }
        let (mut spread, mut k) = (0.0f32, 0);
        for j in four_neighbours(i, w, h) {
            if foreground[j] && frame.normals[j] != Vector3::zeros() {
                spread += 1.0 - frame.normals[i].dot(&frame.normals[j]);
                k += 1;
            }
        }
        let score = if k == 0 { 1.0 } else { spread / k as f32 };
        let b = ((score * 50.0).sqrt() * BUCKETS as f32) as usize;
        buckets[b.min(BUCKETS - 1)].push(i as u32);
    }
    let cos_smooth = params.smoothness.cos();
    let mut region = vec![NONE; n];
    let mut regions: Vec<usize> = Vec::new(); // pixel count per region
    let mut queue: Vec<usize> = Vec::new();
    for seed in buckets.iter().flatten().map(|&s| s as usize) {
        if region[seed] != NONE {
            continue;
        }
        let id = regions.len() as u32;
        region[seed] = id;
        let mut sum = frame.normals[seed];
        queue.clear();
        queue.push(seed);
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            let mean = sum.normalize();
            for j in four_neighbours(i, w, h) {
                if region[j] != NONE || !foreground[j] || frame.normals[j] == Vector3::zeros() {
                    continue;
                }
                if frame.continuous(i, j, params)
                    && frame.same_colour(i, j, params)
                    && frame.parts.as_ref().is_none_or(|p| same_part(p[i], p[j]))
                    && frame.normals[j].dot(&mean) >= cos_smooth
                {
                    region[j] = id;
                    sum += frame.normals[j];
                    queue.push(j);
                }
            }
        }
        regions.push(queue.len());
    }
    // Foreground pixels without a normal take a continuous neighbour's region.
    for _ in 0..2 {
        for i in 0..n {
            if foreground[i]
                && region[i] == NONE
                && let Some(j) = four_neighbours(i, w, h)
                    .find(|&j| region[j] != NONE && frame.continuous(i, j, params))
            {
                region[i] = region[j];
                regions[region[j] as usize] += 1;
            }
        }
    }

    // Borders between regions over continuous pixel pairs.
    let mut borders: HashMap<(u32, u32), BorderLine> = HashMap::new();
    for i in 0..n {
        let a = region[i];
        if a == NONE {
            continue;
        }
        for j in forward_neighbours(i, w, h) {
            let b = region[j];
            if b != NONE && b != a && frame.continuous(i, j, params) {
                let key = (a.min(b), a.max(b));
                let middle = (frame.points[i].coords + frame.points[j].coords) / 2.0;
                borders.entry(key).or_default().add(&middle);
            }
        }
    }
    let count = regions.len();
    let mut uf = UnionFind::new(count);
    // Small regions (rounded edges, noise) join the neighbour they share the longest border
    // with, smallest first, so that a run of small pieces ends up in the large patch beside it.
    let mut adjacent: Vec<Vec<(u32, usize)>> = vec![Vec::new(); count];
    for (&(a, b), line) in &borders {
        let len = line.count;
        adjacent[a as usize].push((b, len));
        adjacent[b as usize].push((a, len));
    }
    for list in &mut adjacent {
        list.sort_unstable_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
    }
    // So do bands nowhere `sliver_width` wide, however long: the strip of in-between normals
    // that smoothing leaves along a box's edge would otherwise stand between the box's faces,
    // meeting each of them flat, and keep them apart.
    let wide_enough = solid_labels(&region, w, h, params.sliver_width);
    let mut solid: Vec<bool> = (0..count as u32)
        .map(|r| params.sliver_width <= 1 || wide_enough.get(&r).copied().unwrap_or(false))
        .collect();
    let mut size = regions.clone();
    let mut small: Vec<u32> = (0..count as u32)
        .filter(|&r| regions[r as usize] < params.min_patch || !solid[r as usize])
        .collect();
    small.sort_unstable_by_key(|&r| (regions[r as usize], r));
    // With colour, a small region joins only a neighbour of its colour: a sliver of another
    // box's face showing beside this one is not noise on it.
    let colours = frame.region_colours(&region, count);
    let alike = |a: u32, b: u32| same_chroma(colours[a as usize], colours[b as usize], params);
    let mut surfaces = vec![SurfaceSums::default(); count];
    for (i, &r) in region.iter().enumerate() {
        if r != NONE {
            surfaces[r as usize].add(frame, i);
        }
    }
    // Nor does it join the neighbour when it meets it in a hollow at a sharp turn, both with
    // normals enough to tell: that is another surface, a face of a small box behind or on the
    // neighbour, not noise on it. It then joins only another small piece beside it (more of
    // that small box), never the next patch, which it meets no better. Pieces of a few pixels
    // have normals too noisy to judge.
    let meets_in_hollow = |a: &SurfaceSums, b: &SurfaceSums| match (a.plane(), b.plane()) {
        (Some((ca, na)), Some((cb, nb))) => {
            a.with_normal.min(b.with_normal) >= params.hollow_pixels
                && na.dot(&nb) < params.hollow_turn.cos()
                && convexity(&ca, &na, &cb, &nb, params.parallel) < -params.small_hollow
        }
        _ => false,
    };
    for r in small {
        let root = uf.find(r);
        if size[root as usize] >= params.min_patch && solid[root as usize] {
            continue;
        }
        let mut neighbours = adjacent[r as usize]
            .iter()
            .filter(|&&(n, _)| alike(r, n))
            .map(|&(n, _)| uf.find(n))
            .filter(|&n| n != root);
        let apart = |n: u32| meets_in_hollow(&surfaces[root as usize], &surfaces[n as usize]);
        let target = match neighbours.next() {
            Some(n) if apart(n) => {
                neighbours.find(|&m| size[m as usize] < params.min_patch && !apart(m))
            }
            other => other,
        };
        if let Some(other) = target {
            let total = size[root as usize] + size[other as usize];
            let any_solid = solid[root as usize] || solid[other as usize];
            let sums = surfaces[root as usize].merged(&surfaces[other as usize]);
            uf.union(root, other);
            let joined = uf.find(root) as usize;
            size[joined] = total;
            solid[joined] = any_solid;
            surfaces[joined] = sums;
        }
    }
    // Patches are the regions after absorption: a face that noise broke into small pieces is
    // one patch now, and is judged by its whole centroid, normal and border.
    let patch: Vec<u32> = (0..count as u32).map(|r| uf.find(r)).collect();
    // A thread's pixels take the root region of the patch they go to, so the patches stand as
    // they are and only their borders change.
    let moved = give_threads_away(&mut region, &patch, &size, w, h, params);
    recount_borders(&mut borders, &moved, &region, frame, params);
    let mut stats = vec![(Vector3::<f32>::zeros(), Vector3::<f32>::zeros(), 0usize); count];
    for i in 0..n {
        if region[i] != NONE && frame.normals[i] != Vector3::zeros() {
            let s = &mut stats[patch[region[i] as usize] as usize];
            s.0 += frame.points[i].coords;
            s.1 += frame.normals[i];
            s.2 += 1;
        }
    }
    let patch_image: Vec<u32> = region
        .iter()
        .map(|&r| if r == NONE { NONE } else { patch[r as usize] })
        .collect();
    let deep = deep_pixels(&patch_image, count, w, h, params.deep_width);
    let dominant = frame.dominant_colours(&patch_image, count);
    let mut patch_borders: BTreeMap<(u32, u32), BorderLine> = BTreeMap::new();
    for (&(a, b), line) in &borders {
        let (pa, pb) = (patch[a as usize], patch[b as usize]);
        if pa != pb {
            patch_borders
                .entry((pa.min(pb), pa.max(pb)))
                .or_default()
                .merge(line);
        }
    }
    let mut convex: Vec<(f32, u32, u32)> = Vec::new();
    for ((a, b), line) in &patch_borders {
        let (a, b) = (*a, *b);
        let len = line.count;
        let (sa, sb) = (stats[a as usize], stats[b as usize]);
        if size[a as usize] < params.min_patch
            || size[b as usize] < params.min_patch
            || len < params.min_border
            || sa.2 == 0
            || sb.2 == 0
        {
            continue;
        }
        let (ca, na) = (sa.0 / sa.2 as f32, sa.1.normalize());
        let (cb, nb) = (sb.0 / sb.2 as f32, sb.1.normalize());
        let score = edge_score(&ca, &na, &cb, &nb, line, params);
        if score >= params.convexity {
            convex.push((score, a, b));
        }
    }
    // Most convex edges first. A box shows each of its faces' directions once, so two objects
    // do not join when that would put two parallel faces into one: the top that two boxes of
    // one height share in depth joins one of their fronts, not both. Parallel faces within
    // `occluded_distance` of one plane are the exception: they are one face that something in
    // front cut in two. Nor do they join when two faces would meet at an oblique angle, as
    // the fronts of two such boxes turned differently do.
    convex.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut faces: HashMap<u32, Vec<Face>> = HashMap::new();
    let plane_of = |p: u32| {
        let s = stats[p as usize];
        Face {
            centre: s.0 / s.2 as f32,
            normal: s.1.normalize(),
            deep: deep[p as usize],
            colour: dominant[p as usize],
        }
    };
    for (_, a, b) in convex {
        let (ra, rb) = (uf.find(a), uf.find(b));
        if ra == rb {
            continue;
        }
        let face = |r: u32, p: u32| faces.get(&r).cloned().unwrap_or_else(|| vec![plane_of(p)]);
        let (fa, fb) = (face(ra, a), face(rb, b));
        let clash = faces_of_two_boxes(&fa, &fb, params);
        if clash {
            continue;
        }
        uf.union(ra, rb);
        let mut joined = fa;
        joined.extend(fb);
        faces.remove(&ra);
        faces.remove(&rb);
        faces.insert(uf.find(ra), joined);
    }
    let patches = Patches {
        of: &patch,
        size: &size,
        deep: &deep,
    };
    let surface_of = |p: u32| (stats[p as usize].2 > 0).then(|| plane_of(p));
    join_across_bands(
        &mut uf,
        &mut faces,
        &patches,
        &patch_borders,
        &surface_of,
        &alike,
        params,
    );
    let face_of = |r: u32| faces.get(&r).cloned().unwrap_or_else(|| vec![plane_of(r)]);
    join_bands(&mut uf, &patches, &borders, &face_of, &alike, params);
    let objects = region
        .iter()
        .map(|&r| if r == NONE { NONE } else { uf.find(r) })
        .collect();
    (objects, patch_image, dominant)
}

/// Region growing's patches, indexed by region: the patch (root region) each region is in,
/// and for each patch's root its pixels and its pixels deep inside it.
struct Patches<'a> {
    of: &'a [u32],
    size: &'a [usize],
    deep: &'a [usize],
}

/// Bands join the object they border most. A band is an object smaller than `band_pixels`
/// with no pixel deep inside any of its faces: a top seen at a grazing angle, or the edge of a
/// face where smoothing mixed its normals with the next face's. Its normal and centroid are too
/// unsure for the convex-edge test, which then leaves it apart: a box's front strip below its
/// top, a top strip under a box resting on it. It joins along its length, across a border of
/// at least one pixel per `band_width` of its pixels, an object that has pixels deep inside
/// its faces, and only when their faces could be one box's, their edge is no hollow (see
/// `band_hollow`) and, with colour, they show one colour. A sliver of a box behind, seen
/// past another, has no such border: depth jumps between it and what hides the rest.
fn join_bands(
    uf: &mut UnionFind,
    patches: &Patches,
    borders: &HashMap<(u32, u32), BorderLine>,
    faces_of: &dyn Fn(u32) -> Vec<Face>,
    alike: &dyn Fn(u32, u32) -> bool,
    params: &SegmentParams,
) {
    // Objects as they stand before any band joins: their pixels, their deep pixels, and the
    // border each pair shares.
    let mut pixels: HashMap<u32, usize> = HashMap::new();
    let mut deep_pixels: HashMap<u32, usize> = HashMap::new();
    for (p, &root) in patches.of.iter().enumerate() {
        if root as usize == p {
            let object = uf.find(root);
            *pixels.entry(object).or_default() += patches.size[p];
            *deep_pixels.entry(object).or_default() += patches.deep[p];
        }
    }
    let mut shared: HashMap<u32, BTreeMap<u32, usize>> = HashMap::new();
    for (&(a, b), line) in borders {
        let (oa, ob) = (
            uf.find(patches.of[a as usize]),
            uf.find(patches.of[b as usize]),
        );
        if oa != ob {
            *shared.entry(oa).or_default().entry(ob).or_default() += line.count;
            *shared.entry(ob).or_default().entry(oa).or_default() += line.count;
        }
    }
    let mut bands: Vec<u32> = pixels
        .iter()
        .filter(|&(object, &n)| n < params.band_pixels && deep_pixels[object] == 0)
        .map(|(&object, _)| object)
        .collect();
    bands.sort_unstable();
    for band in bands {
        let Some(neighbours) = shared.get(&band) else {
            continue;
        };
        // The longest border wins; between borders of one length, the lower object.
        let along = neighbours
            .iter()
            .filter(|&(other, &len)| {
                len >= params.min_border
                    && len * params.band_width >= pixels[&band]
                    && deep_pixels.get(other).is_some_and(|&d| d > 0)
            })
            .max_by_key(|&(&other, &len)| (len, std::cmp::Reverse(other)));
        let Some((&other, _)) = along else {
            continue;
        };
        let (band_faces, other_faces) = (faces_of(band), faces_of(other));
        // Mildly concave at worst, as noise makes an edge band's centroid, against a face of
        // the object whose normal is sure: the side of a box leaning on another box meets that
        // box's front in a hollow.
        let bends_with = band_faces.iter().all(|b| {
            other_faces.iter().filter(|f| f.deep > 0).any(|f| {
                convexity(&b.centre, &b.normal, &f.centre, &f.normal, params.parallel)
                    >= -params.band_hollow
            })
        });
        if bends_with
            && alike(band, other)
            && !faces_of_two_boxes(&band_faces, &other_faces, params)
        {
            uf.union(band, other);
        }
    }
}

/// Joins two objects that meet across an edge band. Where a box's top meets its front, the
/// rounded edge gives a band of its own whose normal lies between theirs; the band joins the
/// front across a convex edge, and the top, which borders only the band, meets it at an edge
/// too flat for the convex-edge test and stays apart. A band here is a patch smaller than
/// `band_pixels` with no pixel deep inside it, already in an object with other faces. It
/// brings in a neighbouring patch that has deep pixels when it bends with that patch (an edge
/// no hollow, see `band_hollow`), a deep face of its object meets the patch across a convex
/// edge along the band's border with it, the two objects' faces could be one box's and, with
/// colour, the band and the patch show one colour.
fn join_across_bands(
    uf: &mut UnionFind,
    faces: &mut HashMap<u32, Vec<Face>>,
    patches: &Patches,
    borders: &BTreeMap<(u32, u32), BorderLine>,
    surface_of: &dyn Fn(u32) -> Option<Face>,
    alike: &dyn Fn(u32, u32) -> bool,
    params: &SegmentParams,
) {
    let (size, deep) = (patches.size, patches.deep);
    let big_enough = |p: u32| size[p as usize] >= params.min_patch;
    for (&(a, b), line) in borders {
        if line.count < params.min_border {
            continue;
        }
        for (band, other) in [(a, b), (b, a)] {
            let is_band = deep[band as usize] == 0 && size[band as usize] < params.band_pixels;
            if !is_band || deep[other as usize] == 0 || !big_enough(band) || !big_enough(other) {
                continue;
            }
            let (Some(band_face), Some(other_face)) = (surface_of(band), surface_of(other)) else {
                continue;
            };
            let (x, y) = (uf.find(band), uf.find(other));
            let bends_with = convexity(
                &band_face.centre,
                &band_face.normal,
                &other_face.centre,
                &other_face.normal,
                params.parallel,
            ) >= -params.band_hollow;
            if x == y || !bends_with || !alike(band, other) {
                continue;
            }
            let Some(band_object) = faces.get(&x).filter(|f| f.len() >= 2).cloned() else {
                continue;
            };
            let across = band_object.iter().filter(|f| f.deep > 0).any(|f| {
                edge_score(
                    &f.centre,
                    &f.normal,
                    &other_face.centre,
                    &other_face.normal,
                    line,
                    params,
                ) >= params.convexity
            });
            let other_object = faces.get(&y).cloned().unwrap_or_else(|| vec![other_face]);
            if !across || faces_of_two_boxes(&band_object, &other_object, params) {
                continue;
            }
            uf.union(x, y);
            let mut joined = band_object;
            joined.extend(other_object);
            faces.remove(&x);
            faces.remove(&y);
            faces.insert(uf.find(x), joined);
        }
    }
}

/// Pixels, and the points and normals of those with a normal, summed: where a surface lies.
#[derive(Debug, Clone, Copy, Default)]
struct SurfaceSums {
    pixels: usize,
    with_normal: usize,
    point_sum: Vector3<f32>,
    normal_sum: Vector3<f32>,
}

impl SurfaceSums {
    fn add(&mut self, frame: &Organized, i: usize) {
        self.pixels += 1;
        // Pixels without a return have no normal either.
        if frame.normals[i] != Vector3::zeros() {
            self.with_normal += 1;
            self.point_sum += frame.points[i].coords;
            self.normal_sum += frame.normals[i];
        }
    }

    /// Both surfaces as one.
    fn merged(&self, other: &SurfaceSums) -> SurfaceSums {
        SurfaceSums {
            pixels: self.pixels + other.pixels,
            with_normal: self.with_normal + other.with_normal,
            point_sum: self.point_sum + other.point_sum,
            normal_sum: self.normal_sum + other.normal_sum,
        }
    }

    /// The centroid and unit mean normal, when any pixel has a normal.
    fn plane(&self) -> Option<(Vector3<f32>, Vector3<f32>)> {
        let normal = self.normal_sum.try_normalize(f32::EPSILON)?;
        Some((self.point_sum / self.with_normal as f32, normal))
    }
}

/// The parts of a face cut by [`split_flush_faces`] meet their neighbours afresh, by region
/// growing's convex-edge test on the pieces each object has of each patch. A box's top could
/// not join its front while that front was one face with the front of a box standing flush on
/// it (the object would have had two tops); once the cut separates the fronts, it joins its
/// own. The parts of one cut never join again, directly or through a third object.
fn join_cut_parts(
    labels: &mut [u32],
    faces: &[u32],
    frame: &Organized,
    params: &SegmentParams,
    cuts: &[Vec<u32>],
) {
    if cuts.is_empty() {
        return;
    }
    let (w, h) = (frame.width, frame.height);
    let n = w * h;
    // Pieces: the pixels of one patch within one object.
    struct Piece {
        object: u32,
        surface: SurfaceSums,
    }
    let mut index: HashMap<(u32, u32), usize> = HashMap::new();
    let mut pieces: Vec<Piece> = Vec::new();
    let mut piece_of = vec![usize::MAX; n];
    for i in 0..n {
        if labels[i] == NONE || faces[i] == NONE {
            continue;
        }
        let k = *index.entry((labels[i], faces[i])).or_insert_with(|| {
            pieces.push(Piece {
                object: labels[i],
                surface: SurfaceSums::default(),
            });
            pieces.len() - 1
        });
        piece_of[i] = k;
        pieces[k].surface.add(frame, i);
    }
    let cut_of: HashMap<u32, usize> = cuts
        .iter()
        .enumerate()
        .flat_map(|(k, parts)| parts.iter().map(move |&part| (part, k)))
        .collect();
    let is_part = |object: u32| cut_of.contains_key(&object);
    let mut borders: BTreeMap<(usize, usize), BorderLine> = BTreeMap::new();
    for i in 0..n {
        let a = piece_of[i];
        if a == usize::MAX {
            continue;
        }
        for j in forward_neighbours(i, w, h) {
            let b = piece_of[j];
            if b == usize::MAX || pieces[a].object == pieces[b].object {
                continue;
            }
            if (is_part(pieces[a].object) || is_part(pieces[b].object))
                && frame.continuous(i, j, params)
            {
                let middle = (frame.points[i].coords + frame.points[j].coords) / 2.0;
                borders
                    .entry((a.min(b), a.max(b)))
                    .or_default()
                    .add(&middle);
            }
        }
    }
    let piece_image: Vec<u32> = piece_of
        .iter()
        .map(|&k| if k == usize::MAX { NONE } else { k as u32 })
        .collect();
    let deep = deep_pixels(&piece_image, pieces.len(), w, h, params.deep_width);
    let dominant = frame.dominant_colours(&piece_image, pieces.len());
    let face_of = |k: usize| -> Option<Face> {
        let surface = &pieces[k].surface;
        if surface.pixels < params.min_patch {
            return None;
        }
        let (centre, normal) = surface.plane()?;
        Some(Face {
            centre,
            normal,
            deep: deep[k],
            colour: dominant[k],
        })
    };
    let mut convex: Vec<(f32, usize, usize)> = borders
        .iter()
        .filter(|(_, line)| line.count >= params.min_border)
        .filter_map(|(&(a, b), line)| {
            let (fa, fb) = (face_of(a)?, face_of(b)?);
            let score = edge_score(&fa.centre, &fa.normal, &fb.centre, &fb.normal, line, params);
            (score >= params.convexity).then_some((score, a, b))
        })
        .collect();
    if convex.is_empty() {
        return;
    }
    convex.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    // Objects by dense index, each with its faces and the cuts its parts came from.
    let mut objects: Vec<u32> = pieces.iter().map(|p| p.object).collect();
    objects.sort_unstable();
    objects.dedup();
    let dense = |object: u32| objects.binary_search(&object).expect("a piece's object") as u32;
    let mut object_faces: Vec<Vec<Face>> = vec![Vec::new(); objects.len()];
    let mut object_cuts: Vec<Vec<usize>> = objects
        .iter()
        .map(|o| cut_of.get(o).copied().into_iter().collect())
        .collect();
    for (k, p) in pieces.iter().enumerate() {
        if let Some(face) = face_of(k) {
            object_faces[dense(p.object) as usize].push(face);
        }
    }
    let mut uf = UnionFind::new(objects.len());
    for (_, a, b) in convex {
        let (ra, rb) = (
            uf.find(dense(pieces[a].object)),
            uf.find(dense(pieces[b].object)),
        );
        let (ia, ib) = (ra as usize, rb as usize);
        if ra == rb
            || object_cuts[ia].iter().any(|k| object_cuts[ib].contains(k))
            || faces_of_two_boxes(&object_faces[ia], &object_faces[ib], params)
        {
            continue;
        }
        uf.union(ra, rb);
        let mut joined = std::mem::take(&mut object_faces[ia]);
        joined.append(&mut object_faces[ib]);
        let mut joined_cuts = std::mem::take(&mut object_cuts[ia]);
        joined_cuts.append(&mut object_cuts[ib]);
        let root = uf.find(ra) as usize;
        object_faces[root] = joined;
        object_cuts[root] = joined_cuts;
    }
    for l in labels.iter_mut().filter(|l| **l != NONE) {
        if let Ok(k) = objects.binary_search(l) {
            *l = objects[uf.find(k as u32) as usize];
        }
    }
}

/// A face of an object: the patch's centroid and unit normal, and how many of its pixels lie
/// deep inside it (see [`deep_pixels`]).
#[derive(Debug, Clone, Copy)]
struct Face {
    centre: Vector3<f32>,
    normal: Vector3<f32>,
    deep: usize,
    /// The face's dominant colour, where `colour_join` is on and the colour image tells.
    colour: Option<[f32; 2]>,
}

/// Pixels that lie `width / 2` pixels inside their label across and down, per label
/// (labels are dense, below `count`). A patch's normal is sure where it has many: a thin band
/// along a box's edge, where smoothing mixed two faces' depths, has none.
fn deep_pixels(labels: &[u32], count: usize, w: usize, h: usize, width: usize) -> Vec<usize> {
    let core = core_pixels(labels, w, h, width);
    let mut deep = vec![0; count];
    for (&l, _) in labels.iter().zip(&core).filter(|&(&l, &c)| c && l != NONE) {
        deep[l as usize] += 1;
    }
    deep
}

/// How convex the edge between two patches is, for joining them into one object: the convexity
/// of their centroids and normals, or -1 when their border does not run along the line where
/// their planes cross. Two faces of one box meet along that line; a box resting on or standing
/// beside another borders it along a line that has nothing to do with how their faces turn. A
/// border that runs no way at all (two patches touching at a corner) is no crease.
fn edge_score(
    ca: &Vector3<f32>,
    na: &Vector3<f32>,
    cb: &Vector3<f32>,
    nb: &Vector3<f32>,
    border: &BorderLine,
    params: &SegmentParams,
) -> f32 {
    let score = convexity(ca, na, cb, nb, params.parallel);
    let crease = na.cross(nb);
    let along_crease = border.direction().is_some_and(|direction| {
        crease.norm() > 0.0 && direction.dot(&crease.normalize()).abs() >= params.edge_alignment
    });
    if params.edge_alignment > 0.0 && !along_crease {
        score.min(-1.0)
    } else {
        score
    }
}

/// Whether joining two objects would give the result faces no one box has: two parallel faces
/// in different planes (a box shows each of its faces' directions once; parallel faces within
/// `occluded_distance` of one plane, the plane of the one with more pixels deep inside it, are
/// one face that something in front cut in two), or two faces meeting at an oblique angle.
fn faces_of_two_boxes(a: &[Face], b: &[Face], params: &SegmentParams) -> bool {
    // The sine of the angle between two normals: both bounds fold angles past 90 degrees back.
    let (oblique_from, oblique_to) = (
        params.oblique.sin(),
        (std::f32::consts::FRAC_PI_2 - params.oblique).sin(),
    );
    let sure = |f: &Face| f.deep >= params.oblique_pixels;
    // Judged by the plane of the face with more pixels deep inside it: a small piece's normal
    // a few degrees off puts a far centroid centimetres from its plane.
    let one_plane = |x: &Face, y: &Face| {
        let off = |from: &Face, to: &Face| from.normal.dot(&(to.centre - from.centre)).abs();
        match x.deep.cmp(&y.deep) {
            std::cmp::Ordering::Greater => off(x, y) <= params.occluded_distance,
            std::cmp::Ordering::Less => off(y, x) <= params.occluded_distance,
            std::cmp::Ordering::Equal => {
                off(x, y) <= params.occluded_distance && off(y, x) <= params.occluded_distance
            }
        }
    };
    a.iter().any(|x| {
        b.iter().any(|y| {
            if distinct_colours(x.colour, y.colour, params) {
                return true;
            }
            let apart = x.normal.cross(&y.normal).norm();
            let oblique = params.oblique > 0.0
                && sure(x)
                && sure(y)
                && apart > oblique_from
                && apart < oblique_to;
            oblique || (x.normal - y.normal).norm() < params.parallel && !one_plane(x, y)
        })
    })
}

/// The points along a border between two patches, summed so that borders merge as their
/// patches do: enough for the border's main direction.
#[derive(Debug, Clone, Copy, Default)]
struct BorderLine {
    count: usize,
    sum: Vector3<f64>,
    sum_squares: nalgebra::Matrix3<f64>,
}

impl BorderLine {
    fn add(&mut self, p: &Vector3<f32>) {
        let p = p.cast::<f64>();
        self.count += 1;
        self.sum += p;
        self.sum_squares += p * p.transpose();
    }

    fn remove(&mut self, p: &Vector3<f32>) {
        let p = p.cast::<f64>();
        self.count -= 1;
        self.sum -= p;
        self.sum_squares -= p * p.transpose();
    }

    fn merge(&mut self, other: &BorderLine) {
        self.count += other.count;
        self.sum += other.sum;
        self.sum_squares += other.sum_squares;
    }

    /// The direction the border's points spread along most (unit), when they spread along a
    /// line at all: about 1.4 times as far along it as across. The bar is low because a border
    /// is L-shaped where a top seen at a grazing angle meets its front.
    fn direction(&self) -> Option<Vector3<f32>> {
        let [(first, along), (second, _), _] =
            super::plane::Spread::from_sums(self.count, self.sum, self.sum_squares)?.axes();
        // Variances: twice the variance is 1.4 times the spread.
        (first > 0.0 && first >= 2.0 * second).then(|| along.cast::<f32>())
    }
}

/// How convex the edge between two surface patches is, from their centroids and outward
/// normals (the test of locally convex connected patches, Stein et al. 2014): positive for the
/// faces of one box, negative where one object rests on or stands in front of another, -1 for
/// parallel patches.
fn convexity(
    ca: &Vector3<f32>,
    na: &Vector3<f32>,
    cb: &Vector3<f32>,
    nb: &Vector3<f32>,
    parallel: f32,
) -> f32 {
    if (na - nb).norm() < parallel {
        // Nearly parallel: the score's sign is noise here. Region growing does not split one
        // plane in two, so two parallel patches are a step between two objects, or two boxes
        // flush side by side.
        return -1.0;
    }
    let dc = ca - cb;
    let gap = dc.norm();
    if gap <= 0.0 {
        return 0.0;
    }
    // Two planar faces meeting convexly each lie behind the other's plane; requiring it of both
    // (not of their sum) keeps an object that only touches another's face from passing.
    (na.dot(&dc)).min(-nb.dot(&dc)) / gap
}

/// Euclidean clustering of the foreground's voxels, each cluster split by bounding-box
/// decomposition; labels painted back onto the pixels through their voxels.
fn euclidean(frame: &Organized, foreground: &[bool], params: &SegmentParams) -> Vec<u32> {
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

/// Whether each label is somewhere `width` pixels wide, across and down at once (at some pixel
/// the label runs `width / 2` pixels on to every side).
fn solid_labels(labels: &[u32], w: usize, h: usize, width: usize) -> HashMap<u32, bool> {
    let core = core_pixels(labels, w, h, width);
    let mut solid: HashMap<u32, bool> = HashMap::new();
    for (i, &l) in labels.iter().enumerate() {
        if l != NONE {
            *solid.entry(l).or_default() |= core[i];
        }
    }
    solid
}

/// Whether each pixel has `width / 2` pixels of its own label on each side, across and down.
fn core_pixels(labels: &[u32], w: usize, h: usize, width: usize) -> Vec<bool> {
    let reach = (width / 2) as u16;
    // Runs of equal labels towards each side, not counting the pixel itself, counted up to
    // `reach`: across each row, then down the columns with one row of runs kept.
    let mut core = vec![false; w * h];
    let mut left = vec![0u16; w];
    for y in 0..h {
        let row = &labels[y * w..(y + 1) * w];
        for x in 1..w {
            left[x] = if row[x - 1] == row[x] {
                (left[x - 1] + 1).min(reach)
            } else {
                0
            };
        }
        let mut right = 0u16;
        for x in (0..w).rev() {
            if x + 1 < w {
                right = if row[x + 1] == row[x] {
                    (right + 1).min(reach)
                } else {
                    0
                };
            }
            core[y * w + x] = row[x] != NONE && left[x] >= reach && right >= reach;
        }
    }
    let mut run = vec![0u16; w];
    for y in 0..h {
        for (x, up) in run.iter_mut().enumerate() {
            let i = y * w + x;
            *up = if y > 0 && labels[i - w] == labels[i] {
                (*up + 1).min(reach)
            } else {
                0
            };
            core[i] &= *up >= reach;
        }
    }
    for y in (0..h).rev() {
        for (x, down) in run.iter_mut().enumerate() {
            let i = y * w + x;
            *down = if y + 1 < h && labels[i + w] == labels[i] {
                (*down + 1).min(reach)
            } else {
                0
            };
            core[i] &= *down >= reach;
        }
    }
    core
}

/// Gives each thread of a patch to the patch beside it: a connected piece nowhere `width`
/// pixels wide that runs between two other patches, bordering them more than it borders its
/// own patch's body or empty space. Region growing follows the band of in-between normals along
/// a box's edge, so a front can reach up the crease between two faces of a box standing on it.
/// The border that thread gives the lower front with each upper face runs along their crease,
/// as the border between two faces of one box does, and the two boxes would join. Returns
/// the pixels given away, each with the region it had.
fn give_threads_away(
    region: &mut [u32],
    patch: &[u32],
    size: &[usize],
    w: usize,
    h: usize,
    params: &SegmentParams,
) -> Vec<(usize, u32)> {
    let (width, min_patch) = (params.sliver_width, params.min_patch);
    let mut moved = Vec::new();
    if width <= 1 {
        return moved;
    }
    let labels: Vec<u32> = region
        .iter()
        .map(|&r| if r == NONE { NONE } else { patch[r as usize] })
        .collect();
    let reach = (width / 2) as isize;
    let core = core_pixels(&labels, w, h, width);
    // A pixel is part of its patch's body when a core pixel of the patch lies within `reach`
    // across or down: the patch opened by that cross.
    let body = |i: usize| {
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        (-reach..=reach).any(|d| {
            [(x + d, y), (x, y + d)].iter().any(|&(a, b)| {
                a >= 0 && b >= 0 && (a as usize) < w && (b as usize) < h && {
                    let j = b as usize * w + a as usize;
                    core[j] && labels[j] == labels[i]
                }
            })
        })
    };
    let thin: Vec<bool> = (0..w * h)
        .map(|i| labels[i] != NONE && !core[i] && !body(i))
        .collect();
    let mut seen = vec![false; w * h];
    let mut queue = Vec::new();
    for start in 0..w * h {
        if !thin[start] || seen[start] {
            continue;
        }
        let old = labels[start];
        queue.clear();
        queue.push(start);
        seen[start] = true;
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head];
            head += 1;
            for j in four_neighbours(i, w, h) {
                if thin[j] && !seen[j] && labels[j] == old {
                    seen[j] = true;
                    queue.push(j);
                }
            }
        }
        if queue.len() < params.min_thread_pixels
            || queue.len() * params.patch_per_thread > size[old as usize]
        {
            continue;
        }
        // Border pairs with the patch's body, with empty space, and with each patch large
        // enough to be a face.
        let (mut own, mut nothing) = (0usize, 0usize);
        let mut by_patch: HashMap<u32, usize> = HashMap::new();
        for &i in &queue {
            for j in four_neighbours(i, w, h) {
                if labels[j] == NONE {
                    nothing += 1;
                } else if labels[j] == old {
                    own += usize::from(!thin[j]);
                } else if size[labels[j] as usize] >= min_patch {
                    *by_patch.entry(labels[j]).or_default() += 1;
                }
            }
        }
        let mut sides: Vec<(usize, u32)> = by_patch.into_iter().map(|(p, n)| (n, p)).collect();
        sides.sort_unstable_by(|a, b| b.cmp(a));
        // Between two faces: each borders it along much of its length, together twice as much
        // as the rest; a strip along one face is a rim of its own patch.
        let [(first, target), (second, _), ..] = sides[..] else {
            continue;
        };
        if first + second < 2 * (own + nothing) || 3 * second < first {
            continue;
        }
        for &i in &queue {
            moved.push((i, region[i]));
            region[i] = target;
        }
    }
    moved
}

/// Counts the region borders along `moved` pixels (each with the region it had) again: the
/// pairs they are in leave the border they were on and join the one they are on now.
fn recount_borders(
    borders: &mut HashMap<(u32, u32), BorderLine>,
    moved: &[(usize, u32)],
    region: &[u32],
    frame: &Organized,
    params: &SegmentParams,
) {
    let had: HashMap<usize, u32> = moved.iter().copied().collect();
    let before = |k: usize| had.get(&k).copied().unwrap_or(region[k]);
    let key = |a: u32, b: u32| (a != NONE && b != NONE && a != b).then(|| (a.min(b), a.max(b)));
    // In the order the pixels moved, so that the sums come out the same from run to run.
    for &(i, _) in moved {
        for j in four_neighbours(i, frame.width, frame.height) {
            // A pair of two moved pixels is counted from its first.
            if had.contains_key(&j) && j < i {
                continue;
            }
            // Borders were counted with the earlier pixel of each pair first.
            let (lo, hi) = (i.min(j), i.max(j));
            if !frame.continuous(lo, hi, params) {
                continue;
            }
            let middle = (frame.points[lo].coords + frame.points[hi].coords) / 2.0;
            if let Some(old) = key(before(lo), before(hi))
                && let Some(line) = borders.get_mut(&old)
            {
                line.remove(&middle);
                if line.count == 0 {
                    borders.remove(&old);
                }
            }
            if let Some(new) = key(region[lo], region[hi]) {
                borders.entry(new).or_default().add(&middle);
            }
        }
    }
}

/// Labels nowhere `width` pixels wide, across and down at once, join the label they share the
/// longest border with, or are dropped when they border none: the side of a box seen edge-on
/// and the rim of its top, whose normals are too mixed for region growing to attach them, are
/// slivers; an object is not.
fn absorb_slivers(labels: &mut [u32], w: usize, h: usize, width: usize) {
    if width <= 1 {
        return;
    }
    let solid = solid_labels(labels, w, h, width);
    let mut borders: HashMap<u32, HashMap<u32, usize>> = HashMap::new();
    for i in 0..w * h {
        let a = labels[i];
        if a == NONE || solid[&a] {
            continue;
        }
        for j in four_neighbours(i, w, h) {
            let b = labels[j];
            if b != NONE && b != a && solid[&b] {
                *borders.entry(a).or_default().entry(b).or_default() += 1;
            }
        }
    }
    let target: HashMap<u32, u32> = borders
        .into_iter()
        .filter_map(|(a, counts)| {
            let best = counts
                .into_iter()
                .max_by_key(|&(b, len)| (len, std::cmp::Reverse(b)))?;
            Some((a, best.0))
        })
        .collect();
    for l in labels.iter_mut() {
        if let Some(&t) = target.get(l) {
            *l = t;
        } else if *l != NONE && !solid[l] {
            // A sliver with no object beside it is no object: a wall's edge seen end-on.
            *l = NONE;
        }
    }
}

/// Joins objects too small to keep (fewer than `min_object` pixels) that are the faces of one
/// small box. Region growing joins faces across a border of continuous pixels, and a small box
/// turned so that one face is seen at a grazing angle has none: the depth along its edge jumps
/// as it does where one surface hides another. Its faces then each fall short of `min_object`
/// and the box is lost. Two such objects are one box's faces when they touch (across at most
/// `hole_reach` pixels without a return) along at least `min_border` pixel pairs whose points
/// lie within `max_gap` of each other, their normals are near square, they meet convexly, and
/// neither lies in the plane of a face of an object that is kept (within `occluded_angle` and
/// `occluded_distance`): that is a piece of the kept object cut off by something in front,
/// such as the end of a box's front seen in a gap between two boxes. Only objects too small to
/// keep are joined, so nothing that is kept changes.
fn join_small_box_faces(
    labels: &mut [u32],
    faces: &[u32],
    frame: &Organized,
    params: &SegmentParams,
) {
    let (w, h) = (frame.width, frame.height);
    // Labels are region ids, fewer than the pixels: arrays indexed by them stay small and
    // keep this pass, which runs on every frame, off hash lookups per pixel.
    let sums_by = |ids: &[u32], keep: &dyn Fn(usize) -> bool| {
        let len = ids
            .iter()
            .filter(|&&l| l != NONE)
            .max()
            .map_or(0, |&l| l as usize + 1);
        let mut sums = vec![SurfaceSums::default(); len];
        for (i, &l) in ids.iter().enumerate() {
            if l != NONE && keep(i) {
                sums[l as usize].add(frame, i);
            }
        }
        sums
    };
    let objects = sums_by(labels, &|_| true);
    let small_flags: Vec<bool> = objects
        .iter()
        .map(|o| o.pixels > 0 && o.pixels < params.min_object)
        .collect();
    if small_flags.iter().filter(|&&f| f).count() < 2 {
        return;
    }
    let small = |l: u32| l != NONE && small_flags[l as usize];
    let mut contacts: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for i in 0..w * h {
        let a = labels[i];
        if !small(a) || !frame.valid(i) {
            continue;
        }
        // The next pixel with a return along the row and down the column, across the holes
        // a sensor leaves along an edge seen at a grazing angle.
        let (x, y) = (i % w, i / w);
        for (step, room) in [(1, w - 1 - x), (w, h - 1 - y)] {
            let Some(j) = (1..=params.hole_reach.min(room))
                .map(|k| i + k * step)
                .find(|&j| frame.valid(j) || labels[j] != NONE)
            else {
                continue;
            };
            let b = labels[j];
            if b != a
                && small(b)
                && frame.valid(j)
                && (frame.points[j] - frame.points[i]).norm() <= params.max_gap
            {
                *contacts.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
    }
    let plane = |l: u32| objects[l as usize].plane();
    let candidates: Vec<(u32, u32)> = contacts
        .into_iter()
        .filter(|&((a, b), n)| {
            n >= params.min_border
                && objects[a as usize].pixels + objects[b as usize].pixels >= params.min_object
        })
        .filter(|&((a, b), _)| {
            let (Some(pa), Some(pb)) = (plane(a), plane(b)) else {
                return false;
            };
            pa.1.dot(&pb.1) <= params.small_box_turn.cos()
                && convexity(&pa.0, &pa.1, &pb.0, &pb.1, params.parallel) > 0.0
        })
        .map(|(pair, _)| pair)
        .collect();
    if candidates.is_empty() {
        return;
    }
    // The faces of the objects that are kept, looked at only once a pair is in question.
    let kept_planes: Vec<_> = sums_by(faces, &|i| !small(labels[i]) && labels[i] != NONE)
        .iter()
        .filter(|f| f.pixels >= params.min_patch)
        .filter_map(SurfaceSums::plane)
        .collect();
    let cos_coplanar = params.occluded_angle.cos();
    let in_kept_plane = |l: u32| {
        plane(l).is_some_and(|(centre, normal)| {
            kept_planes.iter().any(|(face_centre, face_normal)| {
                normal.dot(face_normal) >= cos_coplanar
                    && face_normal.dot(&(centre - face_centre)).abs() <= params.occluded_distance
            })
        })
    };
    let pairs: Vec<(u32, u32)> = candidates
        .into_iter()
        .filter(|&(a, b)| !in_kept_plane(a) && !in_kept_plane(b))
        .collect();
    if pairs.is_empty() {
        return;
    }
    // The labels in any pair, numbered for the union-find.
    let mut names: Vec<u32> = pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
    names.sort_unstable();
    names.dedup();
    let index: HashMap<u32, u32> = names
        .iter()
        .enumerate()
        .map(|(k, &l)| (l, k as u32))
        .collect();
    let mut uf = UnionFind::new(names.len());
    for &(a, b) in &pairs {
        uf.union(index[&a], index[&b]);
    }
    // The union-find's root is the smallest index, which names the smallest label.
    for l in labels.iter_mut() {
        if small(*l)
            && let Some(&k) = index.get(l)
        {
            *l = names[uf.find(k) as usize];
        }
    }
}

/// Final ids 1..=n for the labels that cover at least `min_pixels`, left to right by centroid.
fn relabel(labels: &[u32], width: u32, height: u32, min_pixels: usize) -> LabelImage {
    let mut stats: HashMap<u32, (usize, f64)> = HashMap::new();
    for (i, &l) in labels.iter().enumerate() {
        if l != NONE {
            let e = stats.entry(l).or_default();
            e.0 += 1;
            e.1 += (i % width as usize) as f64;
        }
    }
    let mut kept: Vec<(f64, u32)> = stats
        .into_iter()
        .filter(|(_, (n, _))| *n >= min_pixels)
        .map(|(l, (n, sx))| (sx / n as f64, l))
        .collect();
    kept.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    kept.truncate(usize::from(ObjectId::MAX));
    let ids: HashMap<u32, ObjectId> = kept
        .iter()
        .enumerate()
        .map(|(k, &(_, l))| (l, (k + 1) as ObjectId))
        .collect();
    LabelImage::from_fn(width, height, |x, y| {
        let l = labels[(y * width + x) as usize];
        Luma([ids.get(&l).copied().unwrap_or(0)])
    })
}

/// Pixels with no return (a sensor's holes at depth edges) take the label that most of their
/// eight neighbours carry, when at least three agree.
fn fill_holes(masks: &mut LabelImage, depth: &DepthImage, passes: usize) {
    let (w, h) = masks.dimensions();
    for _ in 0..passes {
        let before = masks.clone();
        for y in 0..h {
            for x in 0..w {
                if depth.get_pixel(x, y).0[0] > 0.0 || before.get_pixel(x, y).0[0] != 0 {
                    continue;
                }
                let mut votes: [(ObjectId, u8); 8] = [(0, 0); 8];
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (xx, yy) = (i64::from(x) + dx, i64::from(y) + dy);
                        if (dx, dy) == (0, 0)
                            || xx < 0
                            || yy < 0
                            || xx >= i64::from(w)
                            || yy >= i64::from(h)
                        {
                            continue;
                        }
                        let id = before.get_pixel(xx as u32, yy as u32).0[0];
                        if id == 0 {
                            continue;
                        }
                        if let Some(v) = votes.iter_mut().find(|v| v.0 == id || v.1 == 0) {
                            v.0 = id;
                            v.1 += 1;
                        }
                    }
                }
                if let Some(&(id, n)) = votes.iter().max_by_key(|v| (v.1, std::cmp::Reverse(v.0)))
                    && n >= 3
                {
                    masks.put_pixel(x, y, Luma([id]));
                }
            }
        }
    }
}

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

fn object_boxes(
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
fn thicken(b: OrientedBox, eye: &Point3<f64>, shelf: &Shelf, min: f64) -> OrientedBox {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Packaging, SensorModel, render_noisy, render_sensor};
    use crate::scene::rotation_from_euler_xyz_degrees;

    fn scene_of(
        boxes: &[(ObjectId, [f64; 3], [f64; 3])],
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let turned: Vec<_> = boxes.iter().map(|&(id, c, s)| (id, c, s, 0.0)).collect();
        turned_scene_of(&turned, 320, 240)
    }

    /// Boxes (id, centre, size, turn about the vertical in degrees), seen by the default camera
    /// at `width` x `height` with Kinect-class noise.
    fn turned_scene_of(
        boxes: &[(ObjectId, [f64; 3], [f64; 3], f64)],
        width: u32,
        height: u32,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let posed: Vec<_> = boxes
            .iter()
            .map(|&(id, c, s, turn)| (id, c, s, [0.0, 0.0, turn]))
            .collect();
        posed_scene_of(&posed, width, height)
    }

    /// The same with each box's rotation in full, unsettled.
    fn posed_scene_of(
        boxes: &[crate::testing::TurnedBox],
        width: u32,
        height: u32,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        posed_scene_with_noise(boxes, width, height, 3)
    }

    /// The same under the sensor noise drawn from `noise_seed`.
    fn posed_scene_with_noise(
        boxes: &[crate::testing::TurnedBox],
        width: u32,
        height: u32,
        noise_seed: u64,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        let (camera, shelf, view) =
            posed_rendering(boxes, width, height, noise_seed, Packaging::Plain);
        (camera, shelf, view.depth, view.masks)
    }

    /// Boxes (centres, sizes, Euler angles) in the default shelf and camera, rendered with
    /// the Kinect-class noise drawn from `noise_seed`, the goods packaged as `packaging`.
    fn posed_rendering(
        boxes: &[crate::testing::TurnedBox],
        width: u32,
        height: u32,
        noise_seed: u64,
        packaging: Packaging,
    ) -> (Camera, Shelf, crate::render::Rendering) {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, width, height);
        let boxes: Vec<(ObjectId, OrientedBox)> = boxes
            .iter()
            .map(|&(id, c, s, angles)| {
                (
                    id,
                    OrientedBox::new(
                        Point3::from(c),
                        Vector3::from(s),
                        rotation_from_euler_xyz_degrees(angles),
                    ),
                )
            })
            .collect();
        let noise = SensorModel::kinect(noise_seed);
        let view = render_sensor(&camera, &shelf, &boxes, Some(&noise), packaging);
        (camera, shelf, view)
    }

    /// Scene `scene` of seed `seed` of `cairn eval-segmentation`, as it scores it: its boxes
    /// at 640 x 480, the noise drawn from the scene's seed, depth in whole millimetres, and
    /// only the objects it counts.
    fn evaluation_scene_of(
        boxes: &[crate::testing::TurnedBox],
        seed: u64,
        scene: u64,
    ) -> (Camera, Shelf, DepthImage, LabelImage) {
        evaluation_scene_in_colour_of(boxes, seed, scene, Packaging::Plain).0
    }

    fn found(
        scene: &(Camera, Shelf, DepthImage, LabelImage),
        params: &SegmentParams,
    ) -> super::super::evaluate::MaskScores {
        let (camera, shelf, depth, truth) = scene;
        let seg = segment(depth, None, camera, shelf, params);
        super::super::evaluate::match_masks(truth, &seg.masks)
    }

    /// [`evaluation_scene_of`] with the colour image the evaluation renders for it, the goods
    /// packaged as `packaging`.
    fn evaluation_scene_in_colour_of(
        boxes: &[crate::testing::TurnedBox],
        seed: u64,
        scene: u64,
        packaging: Packaging,
    ) -> ((Camera, Shelf, DepthImage, LabelImage), RgbImage) {
        use super::super::evaluate::{as_imported, evaluation_scene_seed, visible_truth};
        let noise_seed = evaluation_scene_seed(seed, scene);
        let (camera, shelf, view) = posed_rendering(boxes, 640, 480, noise_seed, packaging);
        let depth = as_imported(&view.depth);
        // As the evaluation does, objects hidden all but a few pixels are not counted.
        let truth = visible_truth(&view.masks, &depth, SegmentParams::default().min_object);
        ((camera, shelf, depth, truth), view.rgb)
    }

    fn found_in_colour(
        (scene, colour): &((Camera, Shelf, DepthImage, LabelImage), RgbImage),
        params: &SegmentParams,
    ) -> super::super::evaluate::MaskScores {
        let (camera, shelf, depth, truth) = scene;
        let seg = segment(depth, Some(colour), camera, shelf, params);
        super::super::evaluate::match_masks(truth, &seg.masks)
    }

    #[test]
    fn a_box_resting_on_a_turned_box_stays_apart() {
        // Their fronts turn different ways, so the centroid test alone calls the edge between
        // them convex; their border runs along the lower box's top edge, not along the
        // vertical line where the two front planes cross.
        let scene = turned_scene_of(
            &[
                (1, [0.16, 0.12, 0.04], [0.10, 0.10, 0.08], 30.0),
                (2, [0.16, 0.12, 0.11], [0.14, 0.07, 0.06], -30.0),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
        // The fronts also meet at 60 degrees, which the oblique test refuses on its own.
        let blind = SegmentParams {
            edge_alignment: 0.0,
            oblique: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &blind).predicted,
            1,
            "the case the test is about"
        );
    }

    #[test]
    fn a_long_box_seen_from_above_is_one_object_however_its_edge_is_rounded() {
        // Normals taken over wider differences (or smoother depth) round the edge between its
        // top and its front into a band of in-between normals, long enough to be a patch of its
        // own; the band must not keep the faces apart.
        let scene = turned_scene_of(
            &[(1, [0.165, 0.08, 0.02], [0.28, 0.12, 0.04], 0.0)],
            640,
            480,
        );
        for normal_radius in [1, 2] {
            let params = SegmentParams {
                normal_radius,
                ..SegmentParams::default()
            };
            let scores = found(&scene, &params);
            assert_eq!(
                scores.predicted, 1,
                "normal_radius {normal_radius}: {scores:?}"
            );
            assert!(
                scores.mean_iou() > 0.9,
                "normal_radius {normal_radius}: {scores:?}"
            );
        }
    }

    /// A box whose face the other box cuts in two, seen from the camera: found as two objects,
    /// and as three with the occlusion step off.
    fn assert_cut_face_joins(cut: ([f64; 3], [f64; 3]), cutter: ([f64; 3], [f64; 3])) {
        assert_cut_box_joins((cut.0, cut.1, 0.0), cutter);
    }

    /// The same for a box turned by some degrees about the vertical.
    fn assert_cut_box_joins(cut: ([f64; 3], [f64; 3], f64), cutter: ([f64; 3], [f64; 3])) {
        let scene = turned_scene_of(
            &[(1, cut.0, cut.1, cut.2), (2, cutter.0, cutter.1, 0.0)],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
        let off = SegmentParams {
            occluded_distance: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &off).predicted,
            3,
            "the case the test is about"
        );
    }

    #[test]
    fn a_face_cut_in_two_by_a_box_in_front_is_one_object() {
        // The box in front is taller than the one behind, which shows left and right of it.
        assert_cut_face_joins(
            ([0.165, 0.20, 0.04], [0.26, 0.06, 0.08]),
            ([0.165, 0.06, 0.07], [0.06, 0.06, 0.14]),
        );
    }

    #[test]
    fn a_front_cut_in_two_below_a_top_seen_whole_is_one_object() {
        // The box in front hides the middle of the back box's front but not its top, which
        // borders both pieces of the front. Region growing joins both to the top, as they lie
        // in one plane; with the occlusion step off, that exception is off too.
        assert_cut_face_joins(
            ([0.165, 0.20, 0.04], [0.26, 0.10, 0.08]),
            ([0.165, 0.06, 0.045], [0.06, 0.06, 0.09]),
        );
    }

    #[test]
    fn region_growing_takes_both_pieces_of_a_front_below_one_top() {
        // As above, with the occlusion step unable to join anything: the top's convex edges
        // with both pieces join them, as the pieces lie in one plane.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.20, 0.04], [0.26, 0.10, 0.08], 0.0),
                (2, [0.165, 0.06, 0.045], [0.06, 0.06, 0.09], 0.0),
            ],
            640,
            480,
        );
        let no_occlusion_joins = SegmentParams {
            occluded_stray: -1.0,
            ..SegmentParams::default()
        };
        let scores = found(&scene, &no_occlusion_joins);
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn a_top_cut_in_two_by_a_box_standing_on_it_is_one_object() {
        // The box standing on the long one's top hides the top's middle; the top's two pieces
        // are parallel, so region growing gives the second its own object. The standing box
        // rises from the top's own plane: only along the line of sight does it stand in front
        // of the top.
        assert_cut_face_joins(
            ([0.165, 0.15, 0.025], [0.26, 0.10, 0.05]),
            ([0.165, 0.12, 0.11], [0.06, 0.05, 0.12]),
        );
    }

    #[test]
    fn a_box_whose_edge_is_hidden_by_a_post_in_front_is_one_object() {
        // Turned by 45 degrees, the box shows two fronts square to each other; the post hides
        // where they meet, and both rise above the camera, which sees no top to join them.
        assert_cut_box_joins(
            ([0.165, 0.18, 0.10], [0.10, 0.10, 0.20], 45.0),
            ([0.165, 0.05, 0.11], [0.04, 0.04, 0.22]),
        );
    }

    #[test]
    fn a_box_whose_top_shows_left_of_a_leaning_box_and_its_front_right_of_it_is_one_object() {
        // The box leaning across the low box's front hides its top on the right and its front
        // on the left, so what shows of the two faces reaches along no common stretch of their
        // shared edge; each still comes up to the other's plane. A cube at the right end.
        let scene = posed_scene_of(
            &[
                (1, [0.157, 0.156, 0.0225], [0.15, 0.10, 0.045], [0.0; 3]),
                (2, [0.195, 0.0625, 0.035], [0.07, 0.07, 0.07], [0.0; 3]),
                (
                    3,
                    [0.115, 0.0655, 0.043],
                    [0.09, 0.06, 0.035],
                    [0.0, -42.5, 0.0],
                ),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 3, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
        let unmet = SegmentParams {
            occluded_reach: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &unmet).predicted,
            4,
            "the case the test is about"
        );
    }

    #[test]
    fn boxes_of_one_height_under_a_third_stay_apart() {
        // The tall box standing across both hides where their tops meet, and their tops lie
        // in one plane; but the right one stands 30 mm further back, and one box has one front.
        let scene = turned_scene_of(
            &[
                (1, [0.11, 0.13, 0.03], [0.10, 0.10, 0.06], 0.0),
                (2, [0.215, 0.16, 0.03], [0.10, 0.10, 0.06], 0.0),
                (3, [0.165, 0.10, 0.12], [0.06, 0.05, 0.12], 0.0),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 3, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
    }

    #[test]
    fn boxes_of_two_heights_behind_one_box_stay_apart() {
        // Flush side by side at the back, their fronts in one plane; the box in front hides
        // where they meet. The taller one's top stands above the other's, with the wall behind.
        let scene = turned_scene_of(
            &[
                (1, [0.105, 0.20, 0.04], [0.12, 0.06, 0.08], 0.0),
                (2, [0.225, 0.20, 0.055], [0.12, 0.06, 0.11], 0.0),
                (3, [0.165, 0.06, 0.07], [0.06, 0.06, 0.14], 0.0),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 3, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
    }

    #[test]
    fn goods_overhanging_the_front_edge_are_kept() {
        // 40 mm of the box stands out of the compartment's open front.
        let scene = turned_scene_of(
            &[(1, [0.165, 0.01, 0.05], [0.12, 0.10, 0.10], 0.0)],
            320,
            240,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 1, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
        let shut = SegmentParams {
            front_reach: 0.0,
            ..SegmentParams::default()
        };
        assert!(
            found(&scene, &shut).mean_iou() < 0.5,
            "the front face is what overhangs"
        );
    }

    #[test]
    fn parameters_are_set_by_name_in_millimetres_and_degrees() {
        let mut p = SegmentParams::default();
        p.set("continuity", "3").unwrap();
        p.set("smoothness", "15").unwrap();
        p.set("planes.min_inliers", "150").unwrap();
        p.set("method", "euclidean").unwrap();
        assert!((p.continuity - 0.003).abs() < 1e-7);
        assert!((p.smoothness - 15f32.to_radians()).abs() < 1e-7);
        assert_eq!(p.planes.min_inliers, 150);
        assert_eq!(p.method, Method::Euclidean);
        let err = p.set("smoothnes", "15").unwrap_err();
        assert!(
            err.contains("no segmentation parameter 'smoothnes'"),
            "{err}"
        );
        let err = p.set("min_patch", "2.5").unwrap_err();
        assert!(
            err.contains("min_patch") && err.contains("whole number"),
            "{err}"
        );
        assert!(p.set("voxel", "-4").unwrap_err().contains("voxel"));
        assert!(p.set("voxel", "NaN").is_err());
    }

    mod parameters_at_their_limits {
        use super::*;
        use proptest::prelude::*;

        /// A small frame in colour with printed goods, so that every step (colour included)
        /// runs on it, fast enough for hundreds of segmentations.
        fn frame() -> &'static (Camera, Shelf, DepthImage, RgbImage) {
            static FRAME: std::sync::OnceLock<(Camera, Shelf, DepthImage, RgbImage)> =
                std::sync::OnceLock::new();
            FRAME.get_or_init(|| {
                let boxes = [
                    (1, [0.11, 0.13, 0.03], [0.10, 0.10, 0.06], [0.0, 0.0, 0.0]),
                    (2, [0.22, 0.16, 0.05], [0.10, 0.08, 0.10], [0.0, 0.0, 12.0]),
                    (3, [0.16, 0.12, 0.09], [0.06, 0.05, 0.05], [0.0, 0.0, 0.0]),
                ];
                let (camera, shelf, view) =
                    posed_rendering(&boxes, 160, 120, 5, Packaging::Printed);
                (camera, shelf, view.depth, view.rgb)
            })
        }

        /// Segments the frame with `params` in both methods; checks what any run must give.
        fn runs_with(params: &SegmentParams) {
            let (camera, shelf, depth, rgb) = frame();
            for method in [Method::RegionGrowing, Method::Euclidean] {
                let p = SegmentParams { method, ..*params };
                let seg = segment(depth, Some(rgb), camera, shelf, &p);
                assert_eq!(seg.masks.dimensions(), depth.dimensions());
                assert_eq!(
                    seg.boxes.len(),
                    seg.masks
                        .pixels()
                        .map(|l| l.0[0])
                        .filter(|&l| l != 0)
                        .collect::<std::collections::BTreeSet<_>>()
                        .len(),
                    "one box per mask"
                );
            }
        }

        #[test]
        fn every_parameter_at_both_ends_of_its_range_segments_and_past_them_is_refused() {
            for name in SegmentParams::NAMES {
                let range = SegmentParams::range(name).unwrap();
                for v in [range.min, range.max] {
                    let mut p = SegmentParams::default();
                    p.set(name, &v.to_string())
                        .unwrap_or_else(|e| panic!("{e}"));
                    runs_with(&p);
                }
                let below = if range.unit == ParamUnit::Count {
                    range.min - 1.0
                } else {
                    range.min - 1e-3
                };
                for v in [below, range.max * 1.01 + 1.0] {
                    let mut p = SegmentParams::default();
                    let err = p.set(name, &v.to_string()).unwrap_err();
                    assert!(err.starts_with(&format!("{name}: ")), "{err}");
                    assert_eq!(
                        p,
                        SegmentParams::default(),
                        "a refused value changes nothing"
                    );
                }
            }
        }

        fn any_value() -> impl Strategy<Value = String> {
            prop_oneof![
                Just("0".to_string()),
                Just("-1".to_string()),
                Just("NaN".to_string()),
                Just("inf".to_string()),
                Just("-inf".to_string()),
                Just("1e30".to_string()),
                Just("18446744073709551616".to_string()),
                Just(String::new()),
                any::<f64>().prop_map(|v| v.to_string()),
                (-10.0f64..2000.0).prop_map(|v| v.to_string()),
                (0u64..5000).prop_map(|v| v.to_string()),
                "\\PC{0,6}",
            ]
        }

        proptest! {
            #![proptest_config(ProptestConfig { cases: 160, failure_persistence: None, ..ProptestConfig::default() })]

            #[test]
            fn any_value_of_any_parameter_is_refused_by_name_or_segments(
                which in 0..SegmentParams::NAMES.len(),
                value in any_value(),
            ) {
                let name = SegmentParams::NAMES[which];
                let mut p = SegmentParams::default();
                match p.set(name, &value) {
                    Err(err) => {
                        prop_assert!(err.starts_with(&format!("{name}: ")), "{}", err);
                        prop_assert_eq!(p, SegmentParams::default());
                    }
                    Ok(()) => runs_with(&p),
                }
            }
        }
    }

    #[test]
    fn a_box_on_another_is_two_objects_by_both_methods() {
        let (camera, shelf, depth, truth) = scene_of(&[
            (1, [0.16, 0.12, 0.04], [0.16, 0.10, 0.08]),
            (2, [0.15, 0.15, 0.115], [0.10, 0.07, 0.07]),
        ]);
        for method in [Method::RegionGrowing, Method::Euclidean] {
            let params = SegmentParams {
                method,
                ..SegmentParams::default()
            };
            let seg = segment(&depth, None, &camera, &shelf, &params);
            let scores = super::super::evaluate::match_masks(&truth, &seg.masks);
            assert_eq!(scores.predicted, 2, "{method:?}");
            assert!(scores.mean_iou() > 0.85, "{method:?}: {scores:?}");
            assert!(seg.planes.iter().any(|p| p.name == "floor"));
            assert!(seg.planes.iter().any(|p| p.name == "back"));
        }
    }

    #[test]
    fn slivers_join_the_object_they_border_and_objects_stay() {
        // A 20 x 20 face (label 1), a 3 px strip beside it (label 2), and apart from both a
        // second 10 x 10 object (label 3), which is small but solid.
        let (w, h) = (40, 20);
        let mut labels = vec![NONE; w * h];
        for y in 0..20 {
            for x in 0..20 {
                labels[y * w + x] = 1;
            }
            for x in 20..23 {
                labels[y * w + x] = 2;
            }
        }
        for y in 5..15 {
            for x in 28..38 {
                labels[y * w + x] = 3;
            }
        }
        absorb_slivers(&mut labels, w, h, 7);
        assert!(labels[5 * w + 21] == 1, "the strip joins the face");
        assert!(
            labels[10 * w + 30] == 3,
            "a small solid object keeps its label"
        );
        assert!(!labels.contains(&2));
    }

    #[test]
    fn colour_parts_boxes_stacked_flush_that_depth_cannot() {
        // One box on another, fronts and sides flush: one block in depth, two colours.
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let block = |id, z| {
            (
                id,
                OrientedBox::new(
                    Point3::new(0.165, 0.12, z),
                    Vector3::new(0.12, 0.10, 0.06),
                    rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]),
                ),
            )
        };
        let boxes = [block(1, 0.03), block(2, 0.09)];
        let view = render_noisy(&camera, &shelf, &boxes, Some(&SensorModel::kinect(3)));
        let count = |colour: Option<&RgbImage>, colour_jump: f32, colour_split: f32| {
            let params = SegmentParams {
                colour_jump,
                colour_split,
                ..SegmentParams::default()
            };
            let seg = segment(&view.depth, colour, &camera, &shelf, &params);
            super::super::evaluate::match_masks(&view.masks, &seg.masks)
        };
        let split = SegmentParams::default().colour_split;
        let with_colour_jump = count(Some(&view.rgb), 0.04, split);
        assert_eq!(with_colour_jump.predicted, 2, "{with_colour_jump:?}");
        assert!(with_colour_jump.mean_iou() > 0.9, "{with_colour_jump:?}");
        // By default the block is one patch of two colours, each over a rectangle of its own,
        // and region growing runs again with the two kept apart.
        let by_default = count(Some(&view.rgb), 0.0, split);
        assert_eq!(by_default.predicted, 2, "{by_default:?}");
        assert!(by_default.mean_iou() > 0.9, "{by_default:?}");
        assert_eq!(
            count(None, 0.0, split).predicted,
            1,
            "depth alone sees one block"
        );
        assert_eq!(
            count(Some(&view.rgb), 0.0, 0.0).predicted,
            1,
            "judging joins by dominant colour alone never cuts a face"
        );
    }

    #[test]
    fn boxes_side_by_side_with_fronts_a_few_millimetres_apart_are_two_objects() {
        // Two boxes of one size touching side by side, the right one 5 mm further back: under
        // the sensor's noise region growing takes both fronts for one face, and no notch
        // shows beside them.
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let block = |id, x, y| {
            (
                id,
                OrientedBox::new(
                    Point3::new(x, y, 0.05),
                    Vector3::new(0.12, 0.10, 0.10),
                    rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]),
                ),
            )
        };
        let boxes = [block(1, 0.105, 0.12), block(2, 0.225, 0.125)];
        let view = render_noisy(&camera, &shelf, &boxes, Some(&SensorModel::kinect(3)));
        let count = |step_depth: f32| {
            let params = SegmentParams {
                step_depth,
                ..SegmentParams::default()
            };
            let seg = segment(&view.depth, None, &camera, &shelf, &params);
            super::super::evaluate::match_masks(&view.masks, &seg.masks)
        };
        let stepped = count(SegmentParams::default().step_depth);
        assert_eq!(stepped.predicted, 2, "{stepped:?}");
        assert!(stepped.mean_iou() > 0.8, "{stepped:?}");
        assert_eq!(count(0.0).predicted, 1, "one face without the step test");
    }

    #[test]
    fn a_narrow_box_standing_flush_on_a_wide_one_is_two_objects_in_depth_alone() {
        // Fronts in one plane: one smooth face to region growing, shaped like a T upside
        // down. Beside the upper box the camera sees past the plane onto the lower box's top.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.12, 0.04], [0.16, 0.10, 0.08], 0.0),
                (2, [0.165, 0.12, 0.11], [0.07, 0.10, 0.06], 0.0),
            ],
            640,
            480,
        );
        let cut = found(&scene, &SegmentParams::default());
        assert_eq!(cut.predicted, 2, "{cut:?}");
        assert!(cut.mean_iou() > 0.9, "{cut:?}");
        let uncut = SegmentParams {
            notch_share: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &uncut).predicted,
            1,
            "one face without the notch test"
        );
    }

    #[test]
    fn a_box_leaning_on_one_whose_front_is_in_its_plane_is_two_objects() {
        // Fronts in one plane, the right box leaning 19 degrees so that its top corner rests
        // on the left one's side: one smooth face to region growing, with open space either
        // side of the corner where they touch. No cut along one grid parts an upright front
        // from a turned one.
        let scene = posed_scene_of(
            &[
                (1, [0.139, 0.071, 0.075], [0.045, 0.10, 0.15], [0.0; 3]),
                (
                    2,
                    [0.207, 0.071, 0.078],
                    [0.045, 0.10, 0.15],
                    [0.0, -18.9, 0.0],
                ),
            ],
            640,
            480,
        );
        let cut = found(&scene, &SegmentParams::default());
        assert_eq!(cut.predicted, 2, "{cut:?}");
        assert!(cut.mean_iou() > 0.9, "{cut:?}");
        let no_waist = SegmentParams {
            waist_width: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &no_waist).predicted,
            1,
            "one face without the waist test"
        );
    }

    #[test]
    fn two_cubes_of_one_height_turned_differently_whose_tops_touch_are_two_objects() {
        // The back cube stands turned 55 degrees from the front one, its corner against the
        // front one's top: region growing makes one face of both tops, and each cube's front
        // meets it at a convex edge. Together the fronts would meet at 49 degrees.
        let scene = posed_scene_of(
            &[
                (1, [0.0765, 0.1653, 0.0349], [0.07; 3], [90.0, 0.0, 61.0]),
                (2, [0.0415, 0.0848, 0.0349], [0.07; 3], [-90.0, 0.0, -174.4]),
            ],
            640,
            480,
        );
        let apart = found(&scene, &SegmentParams::default());
        assert_eq!(apart.predicted, 2, "{apart:?}");
        let any_angle = SegmentParams {
            oblique: 0.0,
            ..SegmentParams::default()
        };
        assert_eq!(
            found(&scene, &any_angle).predicted,
            1,
            "one object when faces may meet at any angle"
        );
    }

    #[test]
    fn a_leaning_box_whose_side_a_box_in_front_cuts_in_two_is_one_object() {
        // Seed 5, scene 34. A flat box lying across the pile hides the middle of a leaning
        // box's side: the piece above it is small, its normal some 8 degrees off, and by that
        // normal the large piece's centroid lies more than `occluded_distance` from its plane.
        // By the large piece's plane the two are one face, and both join the leaning front.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.23525, 0.22064, 0.022361],
                    [0.15, 0.1, 0.045],
                    [180.0, 0.0, 6.532085],
                ),
                (
                    2,
                    [0.260812, 0.131874, 0.034768],
                    [0.07, 0.07, 0.07],
                    [0.126192, 0.016287, -163.716222],
                ),
                (
                    3,
                    [0.238561, 0.168352, 0.089323],
                    [0.18, 0.12, 0.04],
                    [-179.702968, -0.167947, -113.810057],
                ),
                (
                    4,
                    [0.13157, 0.20244, 0.074736],
                    [0.15, 0.1, 0.045],
                    [-179.991816, 56.258392, 158.093299],
                ),
                (
                    5,
                    [0.163111, 0.021086, 0.017376],
                    [0.09, 0.06, 0.035],
                    [179.9909, -0.00106, -20.529893],
                ),
                (
                    6,
                    [0.274063, 0.139512, 0.139439],
                    [0.12, 0.07, 0.06],
                    [0.218904, -0.220988, -102.343703],
                ),
            ],
            5,
            34,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 6, "{scores:?}");
        let leaning = scores.matches.iter().find(|m| m.truth == 4).expect("box 4");
        assert!(leaning.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_leaning_box_seen_on_both_sides_of_one_in_front_is_one_object() {
        // Seed 5, scene 92. A box leaning across the front of the pile hides the middle of one
        // leaning behind it; the faces above and below it touch only through the holes that
        // the depth has along its edge, which once counted as a gap between two boxes.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.091967, 0.114483, 0.029868],
                    [0.12, 0.07, 0.06],
                    [0.0, 0.0, 132.557453],
                ),
                (
                    2,
                    [0.12276, 0.213704, 0.029809],
                    [0.09, 0.06, 0.035],
                    [-90.147308, 0.046158, -54.467633],
                ),
                (
                    3,
                    [0.18312, 0.17097, 0.066704],
                    [0.15, 0.1, 0.045],
                    [0.051811, 41.865766, -44.979377],
                ),
                (
                    4,
                    [0.236358, 0.077663, 0.055829],
                    [0.15, 0.1, 0.045],
                    [-179.971184, -28.930176, 134.868951],
                ),
            ],
            5,
            92,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 4, "{scores:?}");
        let hidden = scores.matches.iter().find(|m| m.truth == 3).expect("box 3");
        assert!(hidden.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_leaning_box_whose_front_shows_beside_its_own_edge_band_is_one_object() {
        // Seed 3, scene 118. A box leaning 42 degrees hides the middle of a long box leaning
        // behind it. Along the long box's upper edge, smoothing gives a band of its front's
        // pixels to its top, and that band lay inside the outline of the front's two pieces as
        // something that was neither them nor in front of them.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.093964, 0.199197, 0.029868],
                    [0.12, 0.07, 0.06],
                    [179.99642, -0.001308, 127.913244],
                ),
                (
                    2,
                    [0.163418, 0.232517, 0.106191],
                    [0.18, 0.12, 0.04],
                    [-59.631205, -42.270248, 179.984784],
                ),
                (
                    3,
                    [0.114623, 0.06133, 0.029876],
                    [0.09, 0.06, 0.035],
                    [-89.999916, 0.000011, -62.698253],
                ),
                (
                    4,
                    [0.242315, 0.204453, 0.088782],
                    [0.15, 0.1, 0.045],
                    [-120.946046, -37.618384, 43.898175],
                ),
            ],
            3,
            118,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let hidden = scores.matches.iter().find(|m| m.truth == 2).expect("box 2");
        assert!(hidden.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_front_seen_as_a_strip_below_its_top_is_one_object_with_it() {
        // Seed 1, scene 163. A box behind a lower one shows its top and, above the lower box,
        // a strip of its front 1 cm tall. The strip has no pixel deep inside it, and its
        // centroid lies a little above the top's plane as that plane is fitted, so the
        // convex-edge test kept it apart as an object of its own.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.121472, 0.172896, 0.034875],
                    [0.07, 0.07, 0.07],
                    [0.000007, 0.00001, 111.895707],
                ),
                (
                    2,
                    [0.052495, 0.139669, 0.074887],
                    [0.15, 0.1, 0.045],
                    [40.653611, 89.999992, -117.973228],
                ),
                (
                    3,
                    [0.121424, 0.253802, 0.029876],
                    [0.09, 0.06, 0.035],
                    [-89.99984, 0.0, 11.497953],
                ),
                (
                    4,
                    [0.237415, 0.11078, 0.029868],
                    [0.12, 0.07, 0.06],
                    [0.000078, -0.000035, 149.583121],
                ),
                (
                    5,
                    [0.231404, 0.224659, 0.029868],
                    [0.12, 0.07, 0.06],
                    [179.999979, -0.000045, -176.897658],
                ),
            ],
            1,
            163,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let behind = scores.matches.iter().find(|m| m.truth == 5).expect("box 5");
        assert!(behind.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_box_behind_a_cube_whose_front_turns_a_dozen_degrees_from_the_cubes_is_apart() {
        // Seed 2, scene 153. A small box lies behind a cube, its front 12 to 13 degrees from
        // the cube's and bordering it. Their convexity came out just above 0, a sign that noise
        // sets for faces so near parallel, and the box joined the cube.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.139446, 0.145916, 0.019807],
                    [0.180000, 0.120000, 0.040000],
                    [-179.993570, 0.008566, 32.589778],
                ),
                (
                    2,
                    [0.223548, 0.081179, 0.017364],
                    [0.090000, 0.060000, 0.035000],
                    [179.999997, 0.000010, 23.594444],
                ),
                (
                    3,
                    [0.195724, 0.212956, 0.057143],
                    [0.090000, 0.060000, 0.035000],
                    [179.891713, 0.019060, 177.227637],
                ),
                (
                    4,
                    [0.086727, 0.236462, 0.059892],
                    [0.120000, 0.070000, 0.060000],
                    [-137.656189, -89.960474, 147.763891],
                ),
                (
                    5,
                    [0.052152, 0.034138, 0.034882],
                    [0.070000, 0.070000, 0.070000],
                    [-36.858068, 89.991019, -89.984270],
                ),
                (
                    6,
                    [0.091629, 0.126684, 0.074691],
                    [0.070000, 0.070000, 0.070000],
                    [-89.988749, -0.012666, 147.583292],
                ),
                (
                    7,
                    [0.212121, 0.131160, 0.074664],
                    [0.070000, 0.070000, 0.070000],
                    [179.991733, -0.038346, 150.712875],
                ),
                (
                    8,
                    [0.138984, 0.198954, 0.103682],
                    [0.090000, 0.060000, 0.035000],
                    [93.510884, 1.285722, -108.374502],
                ),
            ],
            2,
            153,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let behind = scores.matches.iter().find(|m| m.truth == 8).expect("box 8");
        assert!(behind.iou > 0.8, "{scores:?}");
    }

    #[test]
    fn a_tilted_cube_whose_front_meets_a_box_behind_at_a_shallow_crease_is_apart_from_it() {
        // Seed 4, scene 43. A tilted cube stands in front of a box tilted a little otherwise,
        // their fronts touching along a crease too shallow for region growing to stop at. Each
        // front is flat, and no step or notch tells them apart: only the bend between them.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.097674, 0.157048, 0.019795],
                    [0.180000, 0.120000, 0.040000],
                    [-179.972261, -0.020251, -173.933199],
                ),
                (
                    2,
                    [0.172031, 0.218885, 0.057059],
                    [0.090000, 0.060000, 0.035000],
                    [-179.840754, -0.410379, -118.813068],
                ),
                (
                    3,
                    [0.156632, 0.223726, 0.091892],
                    [0.090000, 0.060000, 0.035000],
                    [0.442891, -0.089920, -174.406246],
                ),
                (
                    4,
                    [0.234060, 0.089064, 0.034871],
                    [0.070000, 0.070000, 0.070000],
                    [-89.996309, 0.001163, 130.689743],
                ),
                (
                    5,
                    [0.284352, 0.170085, 0.034875],
                    [0.070000, 0.070000, 0.070000],
                    [0.000002, -0.000001, -9.982176],
                ),
                (
                    6,
                    [0.191029, 0.137990, 0.092660],
                    [0.070000, 0.070000, 0.070000],
                    [-39.547288, -6.831006, 27.240389],
                ),
                (
                    7,
                    [0.054949, 0.220980, 0.074408],
                    [0.070000, 0.070000, 0.070000],
                    [-108.346656, -16.746992, -34.956839],
                ),
                (
                    8,
                    [0.157189, 0.174512, 0.142471],
                    [0.070000, 0.070000, 0.070000],
                    [-23.661049, -49.835927, 125.519961],
                ),
            ],
            4,
            43,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        for id in [6, 8] {
            let found = scores
                .matches
                .iter()
                .find(|m| m.truth == id)
                .expect("both boxes");
            assert!(found.iou > 0.85, "{scores:?}");
        }
    }

    #[test]
    fn a_small_box_whose_faces_meet_across_a_depth_jump_is_found() {
        // Seed 3, scene 137. A bar of soap lies turned on the floor, half behind a tilted box.
        // Its top and front meet at an edge along which depth jumps as at an occluder's, so
        // region growing keeps them apart, and each falls short of `min_object` alone. Joined,
        // they hold more than half of what shows of the soap.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.107119, 0.191626, 0.034861],
                    [0.120000, 0.070000, 0.060000],
                    [89.993266, 0.011994, 72.401514],
                ),
                (
                    2,
                    [0.223160, 0.201907, 0.034864],
                    [0.120000, 0.070000, 0.060000],
                    [-90.001137, -0.003284, 10.216691],
                ),
                (
                    3,
                    [0.154671, 0.234549, 0.104728],
                    [0.070000, 0.070000, 0.070000],
                    [90.050028, -0.005813, -169.991259],
                ),
                (
                    4,
                    [0.271169, 0.062806, 0.017215],
                    [0.090000, 0.060000, 0.035000],
                    [0.052281, 0.183615, -148.291880],
                ),
                (
                    5,
                    [0.220665, 0.043226, 0.052501],
                    [0.180000, 0.120000, 0.040000],
                    [17.446432, -10.335939, -28.887557],
                ),
            ],
            3,
            137,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let soap = scores.matches.iter().find(|m| m.truth == 4).expect("soap");
        assert!(soap.iou > 0.5, "{scores:?}");
    }

    #[test]
    fn a_small_box_whose_faces_meet_the_top_it_stands_on_in_a_hollow_is_found() {
        // Seed 2, scene 114. A cube stands on a tea box's top behind a leaning cereal box that
        // hides all of it but one corner. Each of the corner's faces is too small to be a patch
        // of its own; the tea box's top, which they meet in a hollow, took them in as noise.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.233951, 0.185398, 0.029826],
                    [0.120000, 0.070000, 0.060000],
                    [179.950864, -0.012067, 88.640498],
                ),
                (
                    2,
                    [0.118328, 0.196113, 0.017268],
                    [0.090000, 0.060000, 0.035000],
                    [0.160363, -0.176492, -100.519693],
                ),
                (
                    3,
                    [0.216026, 0.225730, 0.094678],
                    [0.070000, 0.070000, 0.070000],
                    [176.859340, -89.929615, 165.586223],
                ),
                (
                    4,
                    [0.067412, 0.219540, 0.089535],
                    [0.120000, 0.070000, 0.060000],
                    [-79.045159, 60.639313, -11.220960],
                ),
                (
                    5,
                    [0.156830, 0.124022, 0.104724],
                    [0.180000, 0.120000, 0.040000],
                    [89.983484, -42.053838, 17.009225],
                ),
            ],
            2,
            114,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let cube = scores.matches.iter().find(|m| m.truth == 3).expect("cube");
        assert!(cube.iou > 0.5, "{scores:?}");
    }

    #[test]
    fn a_bar_of_soap_seen_in_a_narrow_gap_between_two_boxes_is_found() {
        // Seed 1, scene 118. A bar of soap at the back shows only down a gap 20 px wide between
        // two boxes in front. The pieces its face breaks into meet the box beside the gap in a
        // hollow; kept off it, they must still join one another to make an object.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.263548, 0.223709, 0.034867],
                    [0.070000, 0.070000, 0.070000],
                    [0.052499, 0.065386, 116.170369],
                ),
                (
                    2,
                    [0.191598, 0.169622, 0.049868],
                    [0.150000, 0.100000, 0.045000],
                    [90.022981, -0.002784, -60.935970],
                ),
                (
                    3,
                    [0.211587, 0.215730, 0.124533],
                    [0.120000, 0.070000, 0.060000],
                    [-2.836257, 26.885380, 22.828633],
                ),
                (
                    4,
                    [0.289595, 0.104755, 0.059877],
                    [0.120000, 0.070000, 0.060000],
                    [29.910120, 89.993501, -139.270321],
                ),
                (
                    5,
                    [0.143536, 0.249499, 0.044886],
                    [0.090000, 0.060000, 0.035000],
                    [-172.365766, -89.998445, 113.538565],
                ),
                (
                    6,
                    [0.146916, 0.055608, 0.029874],
                    [0.120000, 0.070000, 0.060000],
                    [-179.991955, 0.004761, 146.452199],
                ),
                (
                    7,
                    [0.280713, 0.151989, 0.153269],
                    [0.070000, 0.070000, 0.070000],
                    [14.113237, 55.122065, -79.194750],
                ),
                (
                    8,
                    [0.072066, 0.176449, 0.061710],
                    [0.120000, 0.070000, 0.060000],
                    [-89.978009, -32.657972, 173.946982],
                ),
            ],
            1,
            118,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let soap = scores.matches.iter().find(|m| m.truth == 5).expect("soap");
        assert!(soap.iou > 0.5, "{scores:?}");
    }

    #[test]
    fn a_strip_of_a_face_seen_down_a_narrow_gap_joins_the_rest_of_the_face() {
        // Seed 2, scene 103. A wide box at the back shows its front above a box in front and
        // down a gap 13 px wide beside that box. The strip in the gap is too narrow for a
        // plane of its own (the normal fitted to it is near square to the face), but its
        // points lie in the plane of the front's larger piece: one face, one object.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.053339, 0.182321, 0.075268],
                    [0.150000, 0.100000, 0.045000],
                    [-36.288041, -89.495443, -90.790468],
                ),
                (
                    2,
                    [0.224820, 0.092779, 0.034854],
                    [0.070000, 0.070000, 0.070000],
                    [90.017076, 0.022588, 64.607818],
                ),
                (
                    3,
                    [0.214856, 0.219465, 0.062424],
                    [0.180000, 0.120000, 0.040000],
                    [63.444588, -0.007743, -10.723308],
                ),
                (
                    4,
                    [0.129849, 0.084820, 0.074884],
                    [0.150000, 0.100000, 0.045000],
                    [-30.888811, -89.994328, -167.960905],
                ),
                (
                    5,
                    [0.145507, 0.197662, 0.099471],
                    [0.180000, 0.120000, 0.040000],
                    [-117.267310, 19.656480, -36.906806],
                ),
                (
                    6,
                    [0.296257, 0.146543, 0.129680],
                    [0.120000, 0.070000, 0.060000],
                    [91.761422, 28.258578, -85.876076],
                ),
            ],
            2,
            103,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let back = scores
            .matches
            .iter()
            .find(|m| m.truth == 3)
            .expect("back box");
        assert!(back.iou > 0.85, "{scores:?}");
    }

    #[test]
    fn the_top_of_a_box_seen_as_a_strip_stays_off_another_top_of_its_height() {
        // Seed 1, scene 13. Two boxes of one height stand apart behind a box in front; the far
        // one's top shows as a strip too narrow for a plane of its own, lying in the near
        // one's top plane. Tops of one height are that common, so a strip is not joined to a
        // top by its points alone.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.218871, 0.160977, 0.029863],
                    [0.120000, 0.070000, 0.060000],
                    [-179.997277, 0.001651, 171.262578],
                ),
                (
                    2,
                    [0.076281, 0.205577, 0.034875],
                    [0.070000, 0.070000, 0.070000],
                    [-0.000004, -0.000029, 58.559222],
                ),
                (
                    3,
                    [0.080367, 0.102976, 0.029862],
                    [0.120000, 0.070000, 0.060000],
                    [0.003304, -0.000727, -179.490438],
                ),
                (
                    4,
                    [0.238453, 0.044434, 0.029881],
                    [0.090000, 0.060000, 0.035000],
                    [89.990816, 0.005180, 60.577222],
                ),
                (
                    5,
                    [0.140497, 0.142018, 0.077239],
                    [0.090000, 0.060000, 0.035000],
                    [0.000429, 0.026155, 130.302025],
                ),
            ],
            1,
            13,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_top_that_meets_its_front_only_across_the_rounded_edge_joins_it() {
        // Seed 2, scene 51. A wide low box at the front: the rounded edge between its top and
        // front is a band of its own that joins the front; the top borders only the band, at
        // an edge too flat to count as convex, and was found as a second box.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.138862, 0.119568, 0.019779],
                    [0.180000, 0.120000, 0.040000],
                    [0.020572, 0.026114, 0.006053],
                ),
                (
                    2,
                    [0.234872, 0.137648, 0.061758],
                    [0.150000, 0.100000, 0.045000],
                    [14.519461, 24.116101, 32.227244],
                ),
                (
                    3,
                    [0.106319, 0.208150, 0.029820],
                    [0.090000, 0.060000, 0.035000],
                    [-90.007786, -0.046043, -9.879474],
                ),
                (
                    4,
                    [0.236488, 0.094098, 0.111573],
                    [0.150000, 0.100000, 0.045000],
                    [-10.108816, 26.232200, -22.375013],
                ),
                (
                    5,
                    [0.255449, 0.234445, 0.091278],
                    [0.120000, 0.070000, 0.060000],
                    [-147.084612, -31.187759, -0.009338],
                ),
                (
                    6,
                    [0.060044, 0.100787, 0.074664],
                    [0.070000, 0.070000, 0.070000],
                    [0.047220, -0.013763, -4.490220],
                ),
                (
                    7,
                    [0.073519, 0.179651, 0.091001],
                    [0.120000, 0.070000, 0.060000],
                    [-54.114449, -4.040626, -4.517787],
                ),
                (
                    8,
                    [0.281550, 0.045648, 0.132592],
                    [0.090000, 0.060000, 0.035000],
                    [0.596942, 27.995680, 0.823708],
                ),
            ],
            2,
            51,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        let low_box = scores
            .matches
            .iter()
            .find(|m| m.truth == 1)
            .expect("low box");
        assert!(low_box.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn pieces_of_a_face_seen_in_a_gap_do_not_become_a_box_of_their_own() {
        // Seed 4, scene 35. The lower end of a tall box's front shows in a narrow gap between
        // two boxes in front, in two pieces too small to keep that meet at an angle as a small
        // box's faces do. They lie in the plane of the tall box's face, so they are pieces of
        // it, and joining them would count one box twice.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.270737, 0.045507, 0.045561],
                    [0.070000, 0.070000, 0.070000],
                    [0.003960, 22.391483, 0.015205],
                ),
                (
                    2,
                    [0.207503, 0.040485, 0.045051],
                    [0.035000, 0.060000, 0.090000],
                    [-0.008673, -0.612385, 0.005702],
                ),
                (
                    3,
                    [0.162629, 0.040499, 0.044883],
                    [0.035000, 0.060000, 0.090000],
                    [-0.001076, 0.004827, 0.000290],
                ),
                (
                    4,
                    [0.096059, 0.045498, 0.066728],
                    [0.060000, 0.070000, 0.120000],
                    [0.000146, 31.314101, -0.000403],
                ),
                (
                    5,
                    [0.289306, 0.147646, 0.074885],
                    [0.045000, 0.100000, 0.150000],
                    [-0.000206, 0.008402, -0.000035],
                ),
                (
                    6,
                    [0.226913, 0.157646, 0.091643],
                    [0.040000, 0.120000, 0.180000],
                    [-0.000052, 18.051032, 0.000130],
                ),
            ],
            4,
            35,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn two_faces_of_a_box_that_share_little_of_their_hidden_edge_are_one_object() {
        // Seed 2, scene 99. A box stands turned behind a narrower one, which hides the edge
        // between its two faces: one face shows along most of that edge, the other only at one
        // end of it. They are one box's faces, and the box is one object.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.154877, 0.115814, 0.022355],
                    [0.150000, 0.100000, 0.045000],
                    [-179.994217, 0.000230, 124.591249],
                ),
                (
                    2,
                    [0.083989, 0.223550, 0.029845],
                    [0.120000, 0.070000, 0.060000],
                    [0.148867, 0.060313, 20.927130],
                ),
                (
                    3,
                    [0.075627, 0.086236, 0.074036],
                    [0.120000, 0.070000, 0.060000],
                    [-134.480926, 41.429913, -178.618290],
                ),
                (
                    4,
                    [0.095698, 0.211353, 0.125364],
                    [0.150000, 0.100000, 0.045000],
                    [69.601163, 19.400705, -48.236283],
                ),
                (
                    5,
                    [0.268629, 0.089972, 0.049872],
                    [0.150000, 0.100000, 0.045000],
                    [-90.092057, 0.014356, -85.401697],
                ),
                (
                    6,
                    [0.191961, 0.092316, 0.133199],
                    [0.150000, 0.100000, 0.045000],
                    [-0.051411, -8.610221, -175.463870],
                ),
                (
                    7,
                    [0.264515, 0.220986, 0.074887],
                    [0.150000, 0.100000, 0.045000],
                    [-13.036844, 89.999821, -162.320095],
                ),
                (
                    8,
                    [0.045601, 0.145523, 0.106708],
                    [0.070000, 0.070000, 0.070000],
                    [112.270486, -43.954235, -89.852175],
                ),
            ],
            2,
            99,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_low_box_showing_its_front_beside_goods_in_front_and_its_top_past_them_is_one_object() {
        // Seed 3, scene 174. A lying cracker box stands behind two boxes that hide the left
        // of its front and the near half of its top: its front shows on the right, a strip of
        // its top on the left, and what shows of each ends 2 cm short of the other along their
        // edge. The front comes up to the top's plane; the top, its near edge hidden, stays
        // 5 cm behind the front's.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.088712, 0.200922, 0.022303],
                    [0.150000, 0.100000, 0.045000],
                    [-0.002654, 0.027069, -21.616510],
                ),
                (
                    2,
                    [0.172230, 0.141662, 0.052459],
                    [0.150000, 0.100000, 0.045000],
                    [137.098857, 1.650625, -109.701620],
                ),
                (
                    3,
                    [0.230949, 0.095893, 0.095998],
                    [0.180000, 0.120000, 0.040000],
                    [-173.104955, -10.917388, -123.405225],
                ),
                (
                    4,
                    [0.202554, 0.231810, 0.127748],
                    [0.070000, 0.070000, 0.070000],
                    [47.924793, -48.203470, 49.746028],
                ),
                (
                    5,
                    [0.050311, 0.081742, 0.029868],
                    [0.120000, 0.070000, 0.060000],
                    [179.999987, 0.000006, 82.218426],
                ),
                (
                    6,
                    [0.305168, 0.205575, 0.029876],
                    [0.090000, 0.060000, 0.035000],
                    [-89.999871, 0.000029, -91.549926],
                ),
            ],
            3,
            174,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn square_faces_whose_boxes_other_faces_do_not_fit_them_stay_apart() {
        // Seed 1, scene 99. Two boxes stand behind others, each seen in pieces. A face of the
        // one and a face of the other are square and pass the hidden-edge test, but the first
        // box's other face turns 21 degrees from the second face, neither parallel nor square
        // to it, so the two are no faces of one box and the boxes stay apart.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.215212, 0.105151, 0.034869],
                    [0.070000, 0.070000, 0.070000],
                    [89.890637, -0.100041, -154.813121],
                ),
                (
                    2,
                    [0.167161, 0.219739, 0.031469],
                    [0.090000, 0.060000, 0.035000],
                    [89.976787, 2.083061, 132.820876],
                ),
                (
                    3,
                    [0.100490, 0.116318, 0.059881],
                    [0.120000, 0.070000, 0.060000],
                    [141.019516, -89.983820, -107.005718],
                ),
                (
                    4,
                    [0.138820, 0.170520, 0.059883],
                    [0.120000, 0.070000, 0.060000],
                    [-32.342137, 89.989685, 177.902952],
                ),
                (
                    5,
                    [0.240267, 0.210773, 0.096796],
                    [0.120000, 0.070000, 0.060000],
                    [-87.481633, 48.148496, -95.167799],
                ),
                (
                    6,
                    [0.086283, 0.220446, 0.091608],
                    [0.150000, 0.100000, 0.045000],
                    [-50.432330, -56.344648, -4.095700],
                ),
                (
                    7,
                    [0.144005, 0.126748, 0.137264],
                    [0.090000, 0.060000, 0.035000],
                    [179.966016, -0.016418, -143.911723],
                ),
            ],
            1,
            99,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_band_along_a_box_resting_on_another_goes_to_the_lower_box() {
        // Seed 4, scene 136. A box rests on a lower one, its front 2 mm behind the lower box's
        // front. Along the seam, smoothing bends the lower front's top rows into a band of
        // their own, which once came out as an object of 301 pixels.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.21898, 0.150707, 0.022255],
                    [0.15, 0.1, 0.045],
                    [-0.016368, -0.04822, -0.006961],
                ),
                (
                    2,
                    [0.135645, 0.13847, 0.074483],
                    [0.12, 0.07, 0.06],
                    [-0.129658, 0.02763, 0.000249],
                ),
                (
                    3,
                    [0.175183, 0.155975, 0.126629],
                    [0.15, 0.1, 0.045],
                    [-0.345832, 0.206609, 0.175589],
                ),
                (
                    4,
                    [0.194401, 0.060446, 0.034875],
                    [0.07, 0.07, 0.07],
                    [89.99999, -0.000005, -1.950688],
                ),
                (
                    5,
                    [0.20265, 0.172514, 0.171267],
                    [0.15, 0.1, 0.045],
                    [-0.361589, 0.218912, 0.18235],
                ),
            ],
            4,
            136,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_tipped_box_behind_a_tall_one_is_one_object_around_its_corner() {
        // Seed 5, scene 197. A tall box hides part of a box standing on its corner behind it;
        // the front shows above the tall box and right of it, and the two pieces touch round
        // its top corner only through the holes and mixed points along its edge.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.253791, 0.12849, 0.089886],
                    [0.18, 0.12, 0.04],
                    [171.094636, 89.963404, 156.10004],
                ),
                (
                    2,
                    [0.114668, 0.134533, 0.017123],
                    [0.09, 0.06, 0.035],
                    [-0.170652, -0.069954, -131.52426],
                ),
                (
                    3,
                    [0.14128, 0.040113, 0.046424],
                    [0.07, 0.07, 0.07],
                    [-90.017713, -25.150424, -159.126888],
                ),
                (
                    4,
                    [0.051488, 0.14829, 0.057582],
                    [0.12, 0.07, 0.06],
                    [136.199757, 12.418289, 84.312839],
                ),
                (
                    5,
                    [0.051485, 0.041007, 0.034871],
                    [0.07, 0.07, 0.07],
                    [-179.996134, -0.004276, -85.68372],
                ),
                (
                    6,
                    [0.169636, 0.220627, 0.103083],
                    [0.15, 0.1, 0.045],
                    [134.619721, -77.267219, 17.433916],
                ),
                (
                    7,
                    [0.260972, 0.224801, 0.169942],
                    [0.12, 0.07, 0.06],
                    [-111.918973, -43.235012, -168.401228],
                ),
            ],
            5,
            197,
        );
        let scores = found(&scene, &SegmentParams::default());
        // Box 2 shows fewer than `min_object` pixels: six objects to find.
        assert_eq!(scores.predicted, 6, "{scores:?}");
        let hidden = scores.matches.iter().find(|m| m.truth == 7).expect("box 7");
        assert!(hidden.iou > 0.9, "{scores:?}");
    }

    #[test]
    fn a_pile_whose_fronts_region_growing_joins_into_a_bent_t_is_five_objects() {
        // A flat box lies across the top of a tipped one; region growing grows the lower front
        // into the upper one's, and their rounded edge leaves the T 3 mm from flat, which the
        // notch test still judges.
        let scene = posed_scene_of(
            &[
                (
                    1,
                    [0.1167, 0.1679, 0.0348],
                    [0.12, 0.07, 0.06],
                    [89.9, 0.0, -123.7],
                ),
                (
                    2,
                    [0.2904, 0.1448, 0.0299],
                    [0.09, 0.06, 0.035],
                    [90.0, 0.0, 116.7],
                ),
                (
                    3,
                    [0.1208, 0.1494, 0.0949],
                    [0.15, 0.10, 0.045],
                    [-174.2, 7.9, 2.5],
                ),
                (
                    4,
                    [0.1764, 0.1485, 0.1704],
                    [0.12, 0.07, 0.06],
                    [-65.7, -80.2, -34.6],
                ),
                (
                    5,
                    [0.2231, 0.1575, 0.2457],
                    [0.18, 0.12, 0.04],
                    [-177.5, 9.5, -19.6],
                ),
            ],
            640,
            480,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 5, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn a_wide_box_keeps_its_top_when_a_box_stands_flush_on_its_end() {
        // Both boxes tipped back so that their tops face the camera. Their fronts are one
        // L-shaped face, which the upper box's top joins first; the lower box's top cannot join
        // it too (an object with two tops), so it waits until the L is cut.
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let tilt = rotation_from_euler_xyz_degrees([25.0, 0.0, 0.0]);
        let lower_centre = Point3::new(0.165, 0.14, 0.06);
        let lower = OrientedBox::new(lower_centre, Vector3::new(0.18, 0.12, 0.04), tilt);
        // Standing on the lower box's top at its right end, its front flush with the lower
        // box's.
        let upper = OrientedBox::new(
            lower_centre + tilt * Vector3::new(0.055, -0.02, 0.045),
            Vector3::new(0.07, 0.08, 0.05),
            tilt,
        );
        let view = render_noisy(
            &camera,
            &shelf,
            &[(1, lower), (2, upper)],
            Some(&SensorModel::kinect(3)),
        );
        let seg = segment(
            &view.depth,
            None,
            &camera,
            &shelf,
            &SegmentParams::default(),
        );
        let found = super::super::evaluate::match_masks(&view.masks, &seg.masks);
        assert_eq!(found.predicted, 2, "{found:?}");
        assert!(found.mean_iou() > 0.9, "{found:?}");
    }

    #[test]
    fn a_face_hidden_in_part_by_a_box_in_front_is_not_cut() {
        // The far box's front shows as an L, like two flush boxes, but where its rectangle is
        // missing the camera sees the nearer box, not past the plane.
        let scene = turned_scene_of(
            &[
                (1, [0.165, 0.17, 0.06], [0.18, 0.10, 0.12], 0.0),
                (2, [0.215, 0.05, 0.03], [0.08, 0.06, 0.06], 0.0),
            ],
            640,
            480,
        );
        let seen = found(&scene, &SegmentParams::default());
        assert_eq!(seen.predicted, 2, "{seen:?}");
        assert!(seen.mean_iou() > 0.9, "{seen:?}");
    }

    #[test]
    fn flush_boxes_are_cut_where_goods_in_front_hide_half_the_notch() {
        // A wide box lies on a narrower one, their fronts flush; the wide one reaches 3 cm
        // past the other's right end. Low boxes in front hide the lower box's foot and the
        // lower half of the notch, so the open space the cut explains is a small share of the
        // face (a generated scene that the cut once missed).
        let scene = turned_scene_of(
            &[
                (1, [0.101, 0.1415, 0.030], [0.12, 0.07, 0.06], 0.0),
                (2, [0.116, 0.048, 0.0175], [0.09, 0.06, 0.035], 0.0),
                (3, [0.115, 0.155, 0.0825], [0.15, 0.10, 0.045], 0.0),
                (4, [0.2157, 0.0629, 0.0175], [0.09, 0.06, 0.035], 28.6),
            ],
            640,
            480,
        );
        let seen = found(&scene, &SegmentParams::default());
        assert_eq!(seen.predicted, 4, "{seen:?}");
        assert!(seen.mean_iou() > 0.9, "{seen:?}");
    }

    #[test]
    fn a_cube_on_a_cube_turned_against_it_stays_apart() {
        // The upper cube is turned 26 degrees against the lower one. Region growing takes the
        // lower front up the crease between the upper cube's two faces, and that thread's
        // borders with them run along their crease as if all three were faces of one box (a
        // generated scene that was once found as one object).
        let scene = turned_scene_of(
            &[
                (1, [0.0483, 0.1658, 0.0349], [0.07, 0.07, 0.07], 109.17),
                (2, [0.0495, 0.1772, 0.1047], [0.07, 0.07, 0.07], -44.71),
            ],
            640,
            480,
        );
        let seen = found(&scene, &SegmentParams::default());
        assert_eq!(seen.predicted, 2, "{seen:?}");
        assert!(seen.mean_iou() > 0.9, "{seen:?}");
    }

    #[test]
    fn boxes_leaning_alike_with_fronts_in_one_plane_are_cut_along_their_seam() {
        // Seed 5, scene 97. Two boxes lean 37 and 32 degrees, their fronts nearly in one
        // plane and together no rectangle. A box lying in front hides their lower corners
        // along a line square to neither; the smallest rectangle around what shows lies
        // along that line, so a grid laid along it had no line on their seam.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.23575, 0.150767, 0.062011],
                    [0.18, 0.12, 0.04],
                    [-82.046534, -0.023706, -6.136445],
                ),
                (
                    2,
                    [0.159249, 0.227252, 0.083076],
                    [0.15, 0.1, 0.045],
                    [171.028746, -36.921421, -179.980585],
                ),
                (
                    3,
                    [0.192279, 0.21368, 0.128241],
                    [0.12, 0.07, 0.06],
                    [-111.923995, -31.723411, -157.319592],
                ),
            ],
            5,
            97,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn a_turned_box_beside_open_space_that_no_cut_explains_is_one_object() {
        // Seed 2, scene 86. A long box lies turned 57 degrees about its length; the camera
        // sees past it on one side, along its whole front. Cut anywhere, one part's rectangle
        // stops a cell short of the other's, and the open strip beside it once counted as a
        // notch, though it lies outside the rectangle around both parts.
        let scene = evaluation_scene_of(
            &[
                (
                    1,
                    [0.166741, 0.050285, 0.02984],
                    [0.12, 0.07, 0.06],
                    [-0.013931, -0.030639, -0.179208],
                ),
                (
                    2,
                    [0.102257, 0.108427, 0.060959],
                    [0.18, 0.12, 0.04],
                    [-56.568961, 0.002493, 0.547542],
                ),
                (
                    3,
                    [0.274135, 0.124519, 0.034875],
                    [0.07, 0.07, 0.07],
                    [0.0; 3],
                ),
                (
                    4,
                    [0.17087, 0.17605, 0.033285],
                    [0.09, 0.06, 0.035],
                    [-74.470761, -0.166962, -0.237236],
                ),
                (
                    5,
                    [0.143493, 0.166577, 0.097267],
                    [0.18, 0.12, 0.04],
                    [-25.384924, -0.107507, 0.237349],
                ),
                (
                    6,
                    [0.180633, 0.250005, 0.034854],
                    [0.12, 0.07, 0.06],
                    [-90.139609, -0.066159, 0.104247],
                ),
                (
                    7,
                    [0.103966, 0.249925, 0.127276],
                    [0.18, 0.12, 0.04],
                    [-90.167106, -17.67223, -0.257881],
                ),
            ],
            2,
            86,
        );
        let scores = found(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    /// Objects found in `boxes` rendered with noise, with colour (`colour_jump` 0.04) and
    /// without it.
    fn counted_with_and_without_colour(
        boxes: &[(ObjectId, [f64; 3], [f64; 3])],
    ) -> (
        super::super::evaluate::MaskScores,
        super::super::evaluate::MaskScores,
    ) {
        let boxes: Vec<(ObjectId, OrientedBox)> = boxes
            .iter()
            .map(|&(id, c, s)| {
                let upright = rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]);
                (
                    id,
                    OrientedBox::new(Point3::from(c), Vector3::from(s), upright),
                )
            })
            .collect();
        counted_with_and_without_colour_of(&boxes)
    }

    /// The same for boxes turned any way.
    fn counted_with_and_without_colour_of(
        boxes: &[(ObjectId, OrientedBox)],
    ) -> (
        super::super::evaluate::MaskScores,
        super::super::evaluate::MaskScores,
    ) {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 640, 480);
        let view = render_noisy(&camera, &shelf, boxes, Some(&SensorModel::kinect(3)));
        let count = |colour: Option<&RgbImage>| {
            let params = SegmentParams {
                colour_jump: 0.04,
                ..SegmentParams::default()
            };
            let seg = segment(&view.depth, colour, &camera, &shelf, &params);
            super::super::evaluate::match_masks(&view.masks, &seg.masks)
        };
        (count(Some(&view.rgb)), count(None))
    }

    #[test]
    fn colour_keeps_apart_boxes_flush_behind_one_box() {
        // Two boxes of one size side by side, fronts flush, a taller box in front hiding where
        // they meet: one face cut in two for depth, two colours for the camera.
        let (with_colour, depth_only) = counted_with_and_without_colour(&[
            (1, [0.115, 0.20, 0.04], [0.10, 0.10, 0.08]),
            (2, [0.215, 0.20, 0.04], [0.10, 0.10, 0.08]),
            (3, [0.165, 0.06, 0.07], [0.06, 0.06, 0.14]),
        ]);
        assert_eq!(with_colour.predicted, 3, "{with_colour:?}");
        assert!(with_colour.mean_iou() > 0.9, "{with_colour:?}");
        assert_eq!(depth_only.predicted, 2, "the case the test is about");
    }

    #[test]
    fn a_band_printed_along_a_face_edge_is_not_cut_off_as_goods_of_its_own() {
        // Seed 1, scene 39, printed: a face whose print has a band along one edge shows two
        // colours, each over a convex part of it, as two boxes standing flush would. The band
        // is narrower than any part of a face cut by depth, so the face stays whole.
        let scene = evaluation_scene_in_colour_of(
            &[
                (
                    1,
                    [0.160247, 0.147836, 0.022257],
                    [0.150000, 0.100000, 0.045000],
                    [-179.979613, 0.002462, -139.073992],
                ),
                (
                    2,
                    [0.254815, 0.079684, 0.053470],
                    [0.180000, 0.120000, 0.040000],
                    [37.786800, -0.809110, 79.368655],
                ),
                (
                    3,
                    [0.122532, 0.215257, 0.061209],
                    [0.120000, 0.070000, 0.060000],
                    [42.110920, 17.083404, -157.147755],
                ),
                (
                    4,
                    [0.059441, 0.066428, 0.029876],
                    [0.090000, 0.060000, 0.035000],
                    [89.999865, -0.000009, -6.679652],
                ),
                (
                    5,
                    [0.262817, 0.227509, 0.074940],
                    [0.150000, 0.100000, 0.045000],
                    [2.047638, 89.807413, -132.672175],
                ),
                (
                    6,
                    [0.069624, 0.220096, 0.171281],
                    [0.150000, 0.100000, 0.045000],
                    [102.390971, 72.671005, 11.997884],
                ),
                (
                    7,
                    [0.149902, 0.164645, 0.127817],
                    [0.180000, 0.120000, 0.040000],
                    [115.815026, 14.519235, -139.530024],
                ),
            ],
            1,
            39,
            Packaging::Printed,
        );
        let scores = found_in_colour(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 7, "{scores:?}");
        assert!(scores.mean_iou() > 0.9, "{scores:?}");
    }

    #[test]
    fn goods_of_two_colours_that_depth_would_join_stay_apart_by_their_dominant_colours() {
        // Seed 4, scene 22: two boxes of one size lean alike, one on the other, their fronts
        // flush and turned alike; depth joins them into one object. Their faces' dominant
        // colours differ, so no step may join them.
        let scene = evaluation_scene_in_colour_of(
            &[
                (
                    1,
                    [0.190056, 0.094563, 0.019831],
                    [0.180000, 0.120000, 0.040000],
                    [0.007853, -0.015118, -53.210328],
                ),
                (
                    2,
                    [0.210867, 0.122506, 0.069714],
                    [0.090000, 0.060000, 0.035000],
                    [-89.996709, -0.018083, -15.147886],
                ),
                (
                    3,
                    [0.063379, 0.162717, 0.059907],
                    [0.120000, 0.070000, 0.060000],
                    [18.640936, -23.362998, -128.745201],
                ),
                (
                    4,
                    [0.064018, 0.196525, 0.115307],
                    [0.120000, 0.070000, 0.060000],
                    [107.667509, -24.132074, -126.235080],
                ),
                (
                    5,
                    [0.156079, 0.057180, 0.074693],
                    [0.120000, 0.070000, 0.060000],
                    [-89.980827, -0.025573, -20.892348],
                ),
            ],
            4,
            22,
            Packaging::Plain,
        );
        let with_colour = found_in_colour(&scene, &SegmentParams::default());
        assert!(with_colour.every_object_apart(), "{with_colour:?}");
        let without = SegmentParams {
            colour_join: 0.0,
            ..SegmentParams::default()
        };
        let depth_only = found_in_colour(&scene, &without);
        assert!(!depth_only.joined.is_empty(), "the case the test is about");
    }

    #[test]
    fn printed_goods_keep_their_faces_together_when_colours_judge_joins() {
        // Seed 1, scene 46, in printed packaging: each face carries its own band, logo and
        // text. Where a face shows mostly its print, its colour is no box's: it says nothing,
        // and the faces of one box still join (judging a face by a colour that held 60 % of
        // its pixels lost this scene).
        let scene = evaluation_scene_in_colour_of(
            &[
                (
                    1,
                    [0.253788, 0.098196, 0.034875],
                    [0.070000, 0.070000, 0.070000],
                    [0.000000, -0.000003, -0.000004],
                ),
                (
                    2,
                    [0.066327, 0.057372, 0.029815],
                    [0.120000, 0.070000, 0.060000],
                    [-0.003477, 0.018304, 0.000279],
                ),
                (
                    3,
                    [0.071669, 0.138499, 0.029846],
                    [0.120000, 0.070000, 0.060000],
                    [-0.013098, 0.000387, -0.000241],
                ),
                (
                    4,
                    [0.267999, 0.185795, 0.029856],
                    [0.120000, 0.070000, 0.060000],
                    [0.005835, -0.000888, 0.000136],
                ),
                (
                    5,
                    [0.097700, 0.061456, 0.089617],
                    [0.120000, 0.070000, 0.060000],
                    [-0.000595, 0.032469, 0.003824],
                ),
                (
                    6,
                    [0.073294, 0.054807, 0.154492],
                    [0.070000, 0.070000, 0.070000],
                    [0.005991, 0.024618, -0.012285],
                ),
                (
                    7,
                    [0.072867, 0.151424, 0.094707],
                    [0.070000, 0.070000, 0.070000],
                    [-0.027734, 0.000810, -0.003313],
                ),
                (
                    8,
                    [0.263368, 0.175361, 0.077213],
                    [0.090000, 0.060000, 0.035000],
                    [0.012761, -0.001707, 0.006428],
                ),
            ],
            1,
            46,
            Packaging::Printed,
        );
        let scores = found_in_colour(&scene, &SegmentParams::default());
        assert!(scores.every_object_apart(), "{scores:?}");
    }

    #[test]
    fn a_narrow_piece_of_a_face_keeps_its_plane_beside_the_top_strip_it_took_in() {
        // A long low box lying on a cube, its front cut by a cube in front of it (which stands
        // on a flat box): left of that cube only a narrow strip of the front shows, and region
        // growing gives it the sliver of top above it. Fitted with those points, the strip's
        // plane turns sideways and the two pieces of the front never meet as one plane.
        let (with_colour, depth_only) = counted_with_and_without_colour(&[
            (1, [0.0792, 0.0795, 0.0223], [0.15, 0.10, 0.045]),
            (2, [0.1467, 0.1750, 0.0348], [0.07, 0.07, 0.07]),
            (3, [0.1616, 0.1631, 0.0896], [0.18, 0.12, 0.04]),
            (4, [0.1368, 0.0582, 0.0797], [0.07, 0.07, 0.07]),
        ]);
        for scores in [with_colour, depth_only] {
            assert_eq!(scores.predicted, 4, "{scores:?}");
            let long_box = scores.matches.iter().find(|m| m.truth == 3);
            assert!(long_box.is_some_and(|m| m.iou > 0.75), "{scores:?}");
        }
    }

    #[test]
    fn a_small_far_piece_of_a_face_joins_in_the_plane_of_the_large_one() {
        // A cereal box standing on its long edge, turned 33 degrees, with a cracker box standing
        // on end in front of it: most of its front shows on one side, a few hundred pixels on
        // the other, 15 cm away. The small piece's own plane is a few degrees off, enough to
        // put the far centroid beyond `occluded_distance` of it; the large piece's plane holds
        // both.
        let boxes = [
            (
                1,
                OrientedBox::new(
                    Point3::new(0.2426, 0.1344, 0.0599),
                    Vector3::new(0.18, 0.12, 0.04),
                    rotation_from_euler_xyz_degrees([89.99, 0.0, -33.15]),
                ),
            ),
            (
                2,
                OrientedBox::new(
                    Point3::new(0.2131, 0.0700, 0.0750),
                    Vector3::new(0.15, 0.10, 0.045),
                    rotation_from_euler_xyz_degrees([-174.66, -89.72, 30.35]),
                ),
            ),
        ];
        let (with_colour, depth_only) = counted_with_and_without_colour_of(&boxes);
        for scores in [with_colour, depth_only] {
            assert_eq!(scores.predicted, 2, "{scores:?}");
            assert!(scores.mean_iou() > 0.9, "{scores:?}");
        }
    }

    #[test]
    fn colour_joins_a_top_and_front_whose_whole_edge_a_leaning_bar_hides() {
        // A low box behind a bar leaning across it: its top shows at one end, its front at the
        // other, and the bar hides all of the edge between them and the top's front part, so
        // the top ends 4 cm short of the front's plane. Depth alone cannot tell them from two
        // boxes' faces; one colour on both says they are one box's.
        let upright = rotation_from_euler_xyz_degrees([0.0, 0.0, 0.0]);
        let boxes = [
            (
                1,
                OrientedBox::new(
                    Point3::new(0.165, 0.20, 0.015),
                    Vector3::new(0.18, 0.14, 0.03),
                    upright,
                ),
            ),
            (
                2,
                OrientedBox::new(
                    Point3::new(0.165, 0.07, 0.045),
                    Vector3::new(0.26, 0.02, 0.04),
                    rotation_from_euler_xyz_degrees([0.0, -10.5, 0.0]),
                ),
            ),
        ];
        let (with_colour, depth_only) = counted_with_and_without_colour_of(&boxes);
        assert_eq!(with_colour.predicted, 2, "{with_colour:?}");
        assert!(with_colour.mean_iou() > 0.9, "{with_colour:?}");
        assert_eq!(
            depth_only.predicted, 3,
            "the case the test is about: {depth_only:?}"
        );
    }

    #[test]
    fn colour_keeps_a_thin_panel_beside_a_box_apart() {
        // A panel 4 mm thick stands flush beside a box: its front is a strip a few pixels
        // wide, which depth takes for the box's rim.
        let (with_colour, depth_only) = counted_with_and_without_colour(&[
            (1, [0.14, 0.15, 0.05], [0.10, 0.10, 0.10]),
            (2, [0.192, 0.15, 0.06], [0.004, 0.10, 0.12]),
        ]);
        assert_eq!(with_colour.predicted, 2, "{with_colour:?}");
        assert_eq!(depth_only.predicted, 1, "the case the test is about");
    }

    #[test]
    fn boxes_of_one_height_side_by_side_stay_two() {
        // Touching along x, fronts 3 cm apart, tops level: the tops meet in one plane in depth
        // and the fronts are parallel; neither may join the two boxes into one object.
        let scene = scene_of(&[
            (1, [0.11, 0.10, 0.05], [0.10, 0.10, 0.10]),
            (2, [0.21, 0.13, 0.05], [0.10, 0.10, 0.10]),
        ]);
        let scores = found(&scene, &SegmentParams::default());
        assert_eq!(scores.predicted, 2, "{scores:?}");
        assert!(scores.mean_iou() > 0.85, "{scores:?}");
    }
}
