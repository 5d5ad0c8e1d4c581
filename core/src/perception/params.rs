//! The segmentation's parameters: every knob of every stage, its default, its range and its
//! name on the command line (`--set NAME=VALUE`, lengths in millimetres, angles in degrees).

use super::obb::DecompositionParams;
use super::plane::ShelfPlaneParams;

/// Which way clusters are found once the shelf is gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Pixel-grid region growing under a smoothness constraint, then surface patches that meet
    /// at a convex edge joined into one object (paper 000 IV-B). Separates touching objects.
    RegionGrowing,
    /// Euclidean clustering of the voxel cloud with a k-d tree, clusters split by bounding-box
    /// decomposition (paper 003).
    Euclidean,
    /// A class-agnostic network trained on rendered depth marks goods and the boundaries
    /// between objects; connected cores between boundaries are the objects (UOIS-Net's idea).
    Learned,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::RegionGrowing => "region-growing",
            Method::Euclidean => "euclidean",
            Method::Learned => "learned",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "region-growing" => Ok(Method::RegionGrowing),
            "euclidean" => Ok(Method::Euclidean),
            "learned" => Ok(Method::Learned),
            other => Err(format!(
                "unknown segmentation method '{other}' (expected region-growing, euclidean or learned)"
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
    /// Two coplanar objects with nothing between them but holes and returns in their plane are
    /// one face the sensor barely sees (dark print, shine) when those returns are at least this
    /// share of what lies between them; the two other tests are `occluded_distance`,
    /// `occluded_angle` and `occluded_stray`. 0 turns the join off.
    pub hole_returns: f32,
    /// ...and when the two reach alike along the band between them: the stretch both cover is
    /// at least this share of the longer one's.
    pub hole_span: f32,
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
    /// a shallow crease between two boxes' fronts turned a few degrees against each other.
    /// Off (0) by default: under the active-stereo and structured-light profiles it mostly
    /// cuts a box's face from the rim of the next (docs/import.md).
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
    /// The learned method: the fewest network pixels (half the working resolution) a core of
    /// goods on no boundary must have to seed an object; smaller cores join their neighbours.
    pub learned_core: usize,
    /// Region growing: an object the segmentation network sees as two or more, each part at
    /// least this share of it (and `min_object` pixels), is cut where the network cuts it. 0
    /// (the default: what it gains on the real set, it loses on generated scenes) leaves region
    /// growing's objects as they are and does not run the network.
    pub learned_split: f64,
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
    /// A fitted compartment's backdrop (a tote's floor from above, a bin's back wall from the
    /// front; perception/backdrop.rs) is a face of at least this share of the goods' pixels
    /// (0 turns the search off)...
    pub backdrop_share: f64,
    /// ...holding at least this share of the object region growing made of it (a box's face
    /// is joined to its other faces)...
    pub backdrop_alone: f64,
    /// ...whose outline ends by itself (the nearer surface, or open space beyond it) on at
    /// most this share of the outline that tells: a floor or wall is hidden by what stands on
    /// it and ends nowhere else.
    pub backdrop_ending: f64,
    /// An object with less than this share of its pixels within a backdrop's outline in the
    /// image (a container's wall or rim, the cell around it) is not goods.
    pub backdrop_inside: f64,
    /// ...where the backdrop is a floor (its normal within `top_up` of world up) seen from
    /// above: the cosine between its normal and the line of sight to it is at least this. A
    /// floor seen at a grazing angle has the goods rising out of its outline in the image.
    pub backdrop_steep: f64,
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
    /// at its edge, which a projector or second imager 50 to 75 mm off makes 5 to 25 working
    /// pixels wide between goods and what stands 100 to 200 mm behind them)...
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
            hole_returns: 0.01,
            hole_span: 0.8,
            notch_share: 0.03,
            notch_depth: 0.01,
            step_depth: 0.003,
            crease_angle: 0.0,
            waist_width: 0.032,
            cluster_tolerance: 0.009,
            min_cluster_voxels: 15,
            decomposition: DecompositionParams::default(),
            min_object: 300,
            sliver_width: 5,
            learned_core: 6,
            learned_split: 0.0,
            fill_passes: 2,
            second_face_share: 0.1,
            min_thickness: 0.02,
            min_brightness: 60.0,
            dominant_pixels: 100,
            dominant_share: 0.8,
            wall_span: 0.5,
            wall_gaps: 0.25,
            backdrop_share: 0.15,
            backdrop_alone: 0.8,
            backdrop_ending: 0.25,
            backdrop_inside: 0.5,
            backdrop_steep: 0.7,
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
            occluder_reach: 10,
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

    pub(super) fn describe(&self) -> String {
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
pub(super) enum Slot<'a> {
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
        "hole_returns",
        "hole_span",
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
        "learned_core",
        "learned_split",
        "fill_passes",
        "second_face_share",
        "min_thickness",
        "min_brightness",
        "dominant_pixels",
        "dominant_share",
        "wall_span",
        "wall_gaps",
        "backdrop_share",
        "backdrop_alone",
        "backdrop_ending",
        "backdrop_inside",
        "backdrop_steep",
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

    pub(super) fn slot(&mut self, name: &str) -> Option<(Slot<'_>, ParamRange)> {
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
            "hole_returns" => (F32(&mut self.hole_returns), r(Number, 0.0, 1.0)),
            "hole_span" => (F32(&mut self.hole_span), r(Number, 0.0, 1.0)),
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
            "learned_core" => (Usize(&mut self.learned_core), r(Count, 1.0, PIXELS)),
            "learned_split" => (F64(&mut self.learned_split), r(Number, 0.0, 1.0)),
            "fill_passes" => (Usize(&mut self.fill_passes), r(Count, 0.0, 100.0)),
            "second_face_share" => (F64(&mut self.second_face_share), r(Number, 0.0, 1.0)),
            "min_thickness" => (F32(&mut self.min_thickness), r(Mm, 0.0, 1000.0)),
            // r + g + b of an 8-bit pixel: 0 to 765.
            "min_brightness" => (F32(&mut self.min_brightness), r(Number, 0.0, 765.0)),
            "dominant_pixels" => (U32(&mut self.dominant_pixels), r(Count, 0.0, PIXELS)),
            "dominant_share" => (F32(&mut self.dominant_share), r(Number, 0.0, 1.0)),
            "wall_span" => (F32(&mut self.wall_span), r(Number, 0.0, 1.0)),
            "wall_gaps" => (F32(&mut self.wall_gaps), r(Number, 0.0, 1.0)),
            "backdrop_share" => (F64(&mut self.backdrop_share), r(Number, 0.0, 1.0)),
            "backdrop_alone" => (F64(&mut self.backdrop_alone), r(Number, 0.0, 1.0)),
            "backdrop_ending" => (F64(&mut self.backdrop_ending), r(Number, 0.0, 1.0)),
            "backdrop_inside" => (F64(&mut self.backdrop_inside), r(Number, 0.0, 1.0)),
            "backdrop_steep" => (F64(&mut self.backdrop_steep), r(Number, 0.0, 1.0)),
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

/// Default of `SegmentParams::colour_join`.
pub(super) const COLOUR_JOIN: f32 = 0.04;

/// Default of `SegmentParams::colour_split`: the least value of the plateau that seeds 1 to 5
/// of the evaluation give (0.3 to 0.5 put the same scenes right), well short of 1, where print
/// stops counting as print.
pub(super) const COLOUR_SPLIT: f32 = 0.3;

/// Default of `SegmentParams::colour_jump`.
/// Off: printed packaging has colour edges inside its faces, and a face split by colour never
/// joins again (its pieces are parallel). Cells whose goods are plain-coloured turn it on
/// (0.04 measured best on plain generated goods).
pub(super) const COLOUR_JUMP: f32 = 0.0;

/// The rules flush faces are judged by (`SegmentParams::flush`, `flush.*` on the command line).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlushParams {
    /// Side of the grid cells a face is judged on, metres: a few pixels at shelf distance.
    pub cell: f64,
    /// The fewest pixels a face needs to be judged.
    pub min_face_pixels: usize,
    /// Smaller patches are edge bands and noise, too few points for a plane; they stay with
    /// whatever part they border.
    pub min_patch_pixels: usize,
    /// Each part of a cut face is at least this long and wide, metres.
    pub min_part_side: f64,
    /// The open area a cut must explain, square metres. Goods in front often hide part of a
    /// notch, so the open part of a true one can be small; much less lets wrong cuts through.
    pub min_notch_area: f64,
    /// Faces further from flat than this (RMS, metres) are not judged for notches.
    pub max_face_rms: f64,
    /// Each part of a step cut is flatter than this (RMS, metres).
    pub max_step_part_rms: f64,
    /// Faces further from flat than this are not judged at all: two fronts a step apart are
    /// less flat than one, but a face bent further is no pair of planes.
    pub max_step_face_rms: f64,
    /// A step cut must take away at least this share of the squared distances from one plane.
    pub min_step_gain: f64,
    /// Width in cells of the strips either side of a step cut whose heights must differ.
    pub step_strip: usize,
    /// Sides of a face's outline this close to square with each other run along one box's
    /// axes, radians (see `grid_axis`).
    pub outline_aligned: f64,
    /// How much more of a face's outline must run along other axes than along its smallest
    /// rectangle's for the grid to follow them.
    pub outline_gain: f64,
    /// How deep cuts go: a face is cut, and each of its parts may be cut once more.
    pub max_cuts: usize,
}

impl Default for FlushParams {
    fn default() -> Self {
        Self {
            cell: 0.004,
            min_face_pixels: 4000,
            min_patch_pixels: 100,
            min_part_side: 0.03,
            min_notch_area: 4e-4,
            max_face_rms: 0.004,
            max_step_part_rms: 0.003,
            max_step_face_rms: 0.008,
            min_step_gain: 0.3,
            step_strip: 3,
            outline_aligned: 5f64.to_radians(),
            outline_gain: 1.3,
            max_cuts: 2,
        }
    }
}
