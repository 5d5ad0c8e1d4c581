//! The scene folder on disk (`docs/scene-format.md`): `scene.json`, `depth.png`, `masks.png` and
//! an optional `rgb.png`. This module is the only place where millimetres and degrees become
//! metres and quaternions, and back.
//!
//! Saving quantises lengths to 1 µm and angles to 1e-6 degrees, so that a scene loaded and saved
//! again is byte-identical, and loading a saved scene gives back exactly what was loaded.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use chrono::{DateTime, Utc};
use image::{DynamicImage, ImageFormat, Luma};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::{
    Camera, DepthImage, Intrinsics, LabelImage, Object, ObjectId, OrientedBox, Provenance,
    RgbImage, Scene, Shelf, SupportRelation, euler_xyz_degrees, mask_boxes,
    rotation_from_euler_xyz_degrees,
};

pub const FORMAT_NAME: &str = "cairn-scene";
pub const FORMAT_VERSION: u32 = 1;
pub const SCENE_FILE: &str = "scene.json";
pub const DEPTH_FILE: &str = "depth.png";
pub const MASKS_FILE: &str = "masks.png";
pub const RGB_FILE: &str = "rgb.png";

/// Largest depth a 16-bit millimetre PNG can hold, metres.
const MAX_DEPTH: f32 = 65.535;
/// Largest image side Cairn accepts; guards against absurd sizes in a corrupt file.
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// One thing wrong with a scene: the file, the field within it, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    pub file: PathBuf,
    /// A JSON path such as `objects[2].box3d.size` for scene.json, or a short name of the part
    /// of an image (`size`, `pixels`) for the PNGs; empty when the whole file is at fault.
    pub field: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file.display(), self.message)
        } else {
            write!(
                f,
                "{}: {}: {}",
                self.file.display(),
                self.field,
                self.message
            )
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// Every problem found, not just the first, so one fix-up round is enough.
    #[error("{}", join_problems(.0))]
    Invalid(Vec<Problem>),
    #[error("cannot write {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl SceneError {
    pub fn problems(&self) -> &[Problem] {
        match self {
            SceneError::Invalid(p) => p,
            SceneError::Write { .. } => &[],
        }
    }
}

pub(crate) fn join_problems(problems: &[Problem]) -> String {
    match problems {
        [one] => one.to_string(),
        many => {
            let all: Vec<String> = many.iter().map(ToString::to_string).collect();
            format!("{} problems: {}", many.len(), all.join("; "))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The JSON shapes, in file units.

/// An oriented box as files write it: millimetres and XYZ Euler degrees (BOXES.json, scene.json,
/// `cairn inspect`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxJson {
    pub size: [f64; 3],
    pub center: [f64; 3],
    #[serde(default)]
    pub rotation: [f64; 3],
}

impl BoxJson {
    pub fn from_box(b: &OrientedBox) -> Self {
        Self {
            size: mm3(&b.size),
            center: mm3(&b.center.coords),
            rotation: euler_xyz_degrees(&b.rotation).map(quantise_degrees),
        }
    }

    pub fn to_box(&self) -> OrientedBox {
        OrientedBox::new(
            Point3::from(metres3(self.center)),
            metres3(self.size),
            rotation_from_euler_xyz_degrees(self.rotation),
        )
    }

    /// Problems with the numbers themselves, reported under `field`.
    pub fn check(&self, file: &Path, field: &str, problems: &mut Vec<Problem>) {
        for (name, v) in [
            ("size", self.size),
            ("center", self.center),
            ("rotation", self.rotation),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                problems.push(problem(file, format!("{field}.{name}"), "must be finite"));
            }
        }
        if self.size.iter().any(|&s| s <= 0.0) {
            problems.push(problem(
                file,
                format!("{field}.size"),
                format!("every extent must be positive, got {:?}", self.size),
            ));
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShelfJson {
    pub width: f64,
    pub depth: f64,
    pub height: f64,
}

impl ShelfJson {
    pub fn from_shelf(s: &Shelf) -> Self {
        Self {
            width: mm(s.width),
            depth: mm(s.depth),
            height: mm(s.height),
        }
    }

    pub fn to_shelf(&self) -> Shelf {
        Shelf {
            width: self.width / 1000.0,
            depth: self.depth / 1000.0,
            height: self.height / 1000.0,
        }
    }

    pub fn check(&self, file: &Path, field: &str, problems: &mut Vec<Problem>) {
        for (name, v) in [
            ("width", self.width),
            ("depth", self.depth),
            ("height", self.height),
        ] {
            if !(v.is_finite() && v > 0.0) {
                problems.push(problem(
                    file,
                    format!("{field}.{name}"),
                    format!("must be a positive number of millimetres, got {v}"),
                ));
            }
        }
    }
}

impl Default for ShelfJson {
    fn default() -> Self {
        Self::from_shelf(&Shelf::default())
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraJson {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    /// Camera position in the world frame, mm.
    position: [f64; 3],
    /// Camera-to-world rotation, XYZ Euler degrees.
    rotation: [f64; 3],
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectJson {
    id: ObjectId,
    #[serde(default)]
    label: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    box3d: Option<BoxJson>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
enum ProvenanceJson {
    Physics {
        displacement_threshold_mm: f64,
        contact_tolerance_mm: f64,
    },
    Annotated {
        by: String,
        at: DateTime<Utc>,
    },
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RelationJson {
    supporter: ObjectId,
    supported: ObjectId,
    provenance: ProvenanceJson,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneJson {
    format: String,
    version: u32,
    camera: CameraJson,
    shelf: ShelfJson,
    /// Whether `rgb.png` belongs to the scene.
    #[serde(default)]
    rgb: bool,
    objects: Vec<ObjectJson>,
    #[serde(default)]
    support: Vec<RelationJson>,
    #[serde(default)]
    metadata: BTreeMap<String, Value>,
}

// ---------------------------------------------------------------------------------------------
// Units and quantisation.

/// Metres to millimetres, quantised to 1 µm.
fn mm(metres: f64) -> f64 {
    (metres * 1e6).round() / 1e3
}

fn mm3(v: &Vector3<f64>) -> [f64; 3] {
    [mm(v.x), mm(v.y), mm(v.z)]
}

fn metres3(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0] / 1000.0, v[1] / 1000.0, v[2] / 1000.0)
}

fn quantise_degrees(d: f64) -> f64 {
    let q = (d * 1e6).round() / 1e6;
    // -0.0 and 0.0 print differently; keep files stable.
    if q == 0.0 { 0.0 } else { q }
}

fn problem(file: &Path, field: impl Into<String>, message: impl Into<String>) -> Problem {
    Problem {
        file: file.to_path_buf(),
        field: field.into(),
        message: message.into(),
    }
}

// ---------------------------------------------------------------------------------------------
// Loading.

/// Loads and validates a scene folder, reporting every problem found with its file and field.
pub fn load(dir: &Path) -> Result<Scene, SceneError> {
    let json_path = dir.join(SCENE_FILE);
    let file = parse_scene_json(&json_path).map_err(|p| SceneError::Invalid(vec![p]))?;

    let mut problems = Vec::new();
    check_scene_json(&file, &json_path, &mut problems);

    let (w, h) = (file.camera.width, file.camera.height);
    let depth = read_png(&dir.join(DEPTH_FILE), &mut problems).and_then(|img| {
        let path = dir.join(DEPTH_FILE);
        let depth = decode_depth(img, &path, &mut problems)?;
        check_size(&path, depth.dimensions(), (w, h), &mut problems).then_some(depth)
    });
    let masks = read_png(&dir.join(MASKS_FILE), &mut problems).and_then(|img| {
        let path = dir.join(MASKS_FILE);
        let masks = decode_masks(img, &path, &mut problems)?;
        check_size(&path, masks.dimensions(), (w, h), &mut problems).then_some(masks)
    });
    let rgb = if file.rgb {
        let path = dir.join(RGB_FILE);
        read_png(&path, &mut problems).and_then(|img| {
            let rgb = img.to_rgb8();
            check_size(&path, rgb.dimensions(), (w, h), &mut problems).then_some(rgb)
        })
    } else {
        None
    };

    let mut bboxes = BTreeMap::new();
    if let Some(masks) = &masks {
        bboxes = mask_boxes(masks);
        let declared: BTreeSet<ObjectId> = file.objects.iter().map(|o| o.id).collect();
        let masks_path = dir.join(MASKS_FILE);
        for id in bboxes.keys().filter(|id| !declared.contains(id)) {
            problems.push(problem(
                &masks_path,
                "pixels",
                format!("mask id {id} has no object in {SCENE_FILE}"),
            ));
        }
        for (i, o) in file.objects.iter().enumerate() {
            if o.id != 0 && !bboxes.contains_key(&o.id) {
                problems.push(problem(
                    &json_path,
                    format!("objects[{i}].id"),
                    format!("object {} has no pixels in {MASKS_FILE}", o.id),
                ));
            }
        }
    }

    if !problems.is_empty() {
        return Err(SceneError::Invalid(problems));
    }
    let (Some(depth), Some(masks)) = (depth, masks) else {
        unreachable!("a missing image is always reported as a problem");
    };
    Ok(scene_from_json(file, depth, masks, rgb, &bboxes))
}

fn parse_scene_json(path: &Path) -> Result<SceneJson, Problem> {
    let bytes = std::fs::read(path).map_err(|e| problem(path, "", read_error_message(&e)))?;
    let value: Value = match serde_json::from_slice(&bytes) {
        Ok(v) => v,
        // Not even a JSON value (syntax, or a number out of range such as 1e999): parse again
        // against the schema to find the field at fault.
        Err(e) => {
            let mut de = serde_json::Deserializer::from_slice(&bytes);
            let field = match serde_path_to_error::deserialize::<_, SceneJson>(&mut de) {
                Err(e) => e.path().to_string(),
                Ok(_) => String::new(),
            };
            let field = if field == "." { String::new() } else { field };
            let what = if field.is_empty() {
                "not valid JSON: "
            } else {
                ""
            };
            return Err(problem(path, field, format!("{what}{e}")));
        }
    };
    match value.get("format").and_then(Value::as_str) {
        Some(FORMAT_NAME) => {}
        Some(other) => {
            return Err(problem(
                path,
                "format",
                format!("expected \"{FORMAT_NAME}\", found \"{other}\""),
            ));
        }
        None => {
            return Err(problem(
                path,
                "format",
                format!("missing; a scene file says \"format\": \"{FORMAT_NAME}\""),
            ));
        }
    }
    match value.get("version").and_then(Value::as_u64) {
        Some(v) if v == u64::from(FORMAT_VERSION) => {}
        Some(v) => {
            return Err(problem(
                path,
                "version",
                format!("unknown format version {v}; this Cairn reads version {FORMAT_VERSION}"),
            ));
        }
        None => {
            return Err(problem(path, "version", "missing or not a whole number"));
        }
    }
    serde_path_to_error::deserialize(value).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { String::new() } else { field };
        problem(path, field, e.into_inner().to_string())
    })
}

fn read_error_message(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "missing".to_string(),
        _ => format!("unreadable: {e}"),
    }
}

fn check_scene_json(file: &SceneJson, path: &Path, problems: &mut Vec<Problem>) {
    let cam = &file.camera;
    for (name, side) in [("camera.width", cam.width), ("camera.height", cam.height)] {
        if side == 0 || side > MAX_IMAGE_SIDE {
            problems.push(problem(
                path,
                name,
                format!("must be between 1 and {MAX_IMAGE_SIDE} pixels, got {side}"),
            ));
        }
    }
    for (name, v) in [("camera.fx", cam.fx), ("camera.fy", cam.fy)] {
        if !(v.is_finite() && v > 0.0) {
            problems.push(problem(
                path,
                name,
                format!("must be a positive focal length in pixels, got {v}"),
            ));
        }
    }
    for (name, v) in [("camera.cx", cam.cx), ("camera.cy", cam.cy)] {
        if !v.is_finite() {
            problems.push(problem(path, name, "must be finite"));
        }
    }
    for (name, v) in [
        ("camera.position", cam.position),
        ("camera.rotation", cam.rotation),
    ] {
        if v.iter().any(|x| !x.is_finite()) {
            problems.push(problem(path, name, "must be finite"));
        }
    }
    file.shelf.check(path, "shelf", problems);

    let mut seen = BTreeMap::new();
    for (i, o) in file.objects.iter().enumerate() {
        if o.id == 0 {
            problems.push(problem(
                path,
                format!("objects[{i}].id"),
                "ids start at 1; 0 is the background",
            ));
        } else if let Some(first) = seen.insert(o.id, i) {
            problems.push(problem(
                path,
                format!("objects[{i}].id"),
                format!("duplicate id {} (also objects[{first}])", o.id),
            ));
        }
        if let Some(b) = &o.box3d {
            b.check(path, &format!("objects[{i}].box3d"), problems);
        }
    }

    let mut pairs = BTreeSet::new();
    for (i, r) in file.support.iter().enumerate() {
        for (name, id) in [("supporter", r.supporter), ("supported", r.supported)] {
            if !seen.contains_key(&id) {
                problems.push(problem(
                    path,
                    format!("support[{i}].{name}"),
                    format!("names unknown object {id}"),
                ));
            }
        }
        if r.supporter == r.supported {
            problems.push(problem(
                path,
                format!("support[{i}]"),
                format!("object {} cannot support itself", r.supporter),
            ));
        }
        if !pairs.insert((r.supporter, r.supported)) {
            problems.push(problem(
                path,
                format!("support[{i}]"),
                format!(
                    "relation {} -> {} is listed twice",
                    r.supporter, r.supported
                ),
            ));
        }
        match &r.provenance {
            ProvenanceJson::Physics {
                displacement_threshold_mm,
                contact_tolerance_mm,
            } => {
                for (name, v) in [
                    ("displacement_threshold_mm", displacement_threshold_mm),
                    ("contact_tolerance_mm", contact_tolerance_mm),
                ] {
                    if !(v.is_finite() && *v >= 0.0) {
                        problems.push(problem(
                            path,
                            format!("support[{i}].provenance.{name}"),
                            format!("must be a non-negative number, got {v}"),
                        ));
                    }
                }
            }
            ProvenanceJson::Annotated { by, .. } => {
                if by.trim().is_empty() {
                    problems.push(problem(
                        path,
                        format!("support[{i}].provenance.by"),
                        "must name the annotator",
                    ));
                }
            }
        }
    }
}

fn read_png(path: &Path, problems: &mut Vec<Problem>) -> Option<DynamicImage> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => {
            problems.push(problem(path, "", read_error_message(&e)));
            return None;
        }
    };
    match image::load_from_memory_with_format(&bytes, ImageFormat::Png) {
        Ok(img) => Some(img),
        Err(e) => {
            problems.push(problem(path, "", format!("not a readable PNG: {e}")));
            None
        }
    }
}

fn decode_depth(img: DynamicImage, path: &Path, problems: &mut Vec<Problem>) -> Option<DepthImage> {
    match img {
        DynamicImage::ImageLuma16(mm) => {
            let (w, h) = mm.dimensions();
            let metres = mm
                .into_raw()
                .into_iter()
                .map(|v| f32::from(v) / 1000.0)
                .collect();
            DepthImage::from_raw(w, h, metres)
        }
        other => {
            problems.push(problem(
                path,
                "pixels",
                format!(
                    "must be a 16-bit greyscale PNG in millimetres, found {:?}",
                    other.color()
                ),
            ));
            None
        }
    }
}

fn decode_masks(img: DynamicImage, path: &Path, problems: &mut Vec<Problem>) -> Option<LabelImage> {
    match img {
        DynamicImage::ImageLuma16(m) => Some(m),
        other => {
            problems.push(problem(
                path,
                "pixels",
                format!(
                    "must be a 16-bit greyscale label image, found {:?}",
                    other.color()
                ),
            ));
            None
        }
    }
}

fn check_size(path: &Path, got: (u32, u32), want: (u32, u32), problems: &mut Vec<Problem>) -> bool {
    let ok = got == want;
    if !ok {
        problems.push(problem(
            path,
            "size",
            format!(
                "is {}x{} but {SCENE_FILE} camera says {}x{}",
                got.0, got.1, want.0, want.1
            ),
        ));
    }
    ok
}

fn scene_from_json(
    file: SceneJson,
    depth: DepthImage,
    masks: LabelImage,
    rgb: Option<RgbImage>,
    bboxes: &BTreeMap<ObjectId, super::PixelBox>,
) -> Scene {
    let cam = &file.camera;
    let camera = Camera {
        width: cam.width,
        height: cam.height,
        intrinsics: Intrinsics {
            fx: cam.fx,
            fy: cam.fy,
            cx: cam.cx,
            cy: cam.cy,
        },
        pose: Isometry3::from_parts(
            Translation3::from(metres3(cam.position)),
            rotation_from_euler_xyz_degrees(cam.rotation),
        ),
    };
    let mut objects: Vec<Object> = file
        .objects
        .into_iter()
        .map(|o| Object {
            id: o.id,
            label: o.label,
            bbox: bboxes[&o.id],
            box3d: o.box3d.map(|b| b.to_box()),
        })
        .collect();
    objects.sort_by_key(|o| o.id);
    let support = file
        .support
        .into_iter()
        .map(|r| SupportRelation {
            supporter: r.supporter,
            supported: r.supported,
            provenance: match r.provenance {
                ProvenanceJson::Physics {
                    displacement_threshold_mm,
                    contact_tolerance_mm,
                } => Provenance::Physics {
                    displacement_threshold: displacement_threshold_mm / 1000.0,
                    contact_tolerance: contact_tolerance_mm / 1000.0,
                },
                ProvenanceJson::Annotated { by, at } => Provenance::Annotated { by, at },
            },
        })
        .collect();
    Scene {
        camera,
        shelf: file.shelf.to_shelf(),
        depth,
        masks,
        rgb,
        objects,
        support,
        metadata: file.metadata,
    }
}

// ---------------------------------------------------------------------------------------------
// Saving.

/// Validates a scene and writes it to `dir` (created if needed). Each file is written atomically;
/// the images go first and `scene.json` last, so an interrupted save of a new scene leaves no
/// `scene.json` (and so no scene that loads) rather than a scene with missing parts.
pub fn save(scene: &Scene, dir: &Path) -> Result<(), SceneError> {
    let json_path = dir.join(SCENE_FILE);
    let mut problems = Vec::new();
    let file = scene_to_json(scene);
    check_scene_json(&file, &json_path, &mut problems);
    check_images(scene, dir, &mut problems);
    if !problems.is_empty() {
        return Err(SceneError::Invalid(problems));
    }

    std::fs::create_dir_all(dir).map_err(|source| SceneError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mm: Vec<u16> = scene
        .depth
        .as_raw()
        .iter()
        .map(|&m| (m * 1000.0).round() as u16)
        .collect();
    let depth_mm =
        image::ImageBuffer::<Luma<u16>, _>::from_raw(scene.depth.width(), scene.depth.height(), mm)
            .expect("buffer matches its own dimensions");
    let mut images = vec![
        (DEPTH_FILE, DynamicImage::ImageLuma16(depth_mm)),
        (MASKS_FILE, DynamicImage::ImageLuma16(scene.masks.clone())),
    ];
    if let Some(rgb) = &scene.rgb {
        images.push((RGB_FILE, DynamicImage::ImageRgb8(rgb.clone())));
    }
    // Compressing the images is most of a save: they go at once.
    images
        .into_par_iter()
        .try_for_each(|(name, image)| write_png(&dir.join(name), image))?;
    let mut text = serde_json::to_string_pretty(&file).expect("scene JSON always serialises");
    text.push('\n');
    crate::io::write_atomic(&json_path, text.as_bytes()).map_err(|source| SceneError::Write {
        path: json_path,
        source,
    })
}

fn check_images(scene: &Scene, dir: &Path, problems: &mut Vec<Problem>) {
    let want = (scene.camera.width, scene.camera.height);
    check_size(
        &dir.join(DEPTH_FILE),
        scene.depth.dimensions(),
        want,
        problems,
    );
    check_size(
        &dir.join(MASKS_FILE),
        scene.masks.dimensions(),
        want,
        problems,
    );
    if let Some(rgb) = &scene.rgb {
        check_size(&dir.join(RGB_FILE), rgb.dimensions(), want, problems);
    }
    if let Some(bad) = scene
        .depth
        .as_raw()
        .iter()
        .find(|d| !(d.is_finite() && (0.0..=MAX_DEPTH).contains(*d)))
    {
        problems.push(problem(
            &dir.join(DEPTH_FILE),
            "pixels",
            format!("depth {bad} m cannot be stored (0 to {MAX_DEPTH} m, 0 = no return)"),
        ));
    }
    let in_masks = mask_boxes(&scene.masks);
    let json_path = dir.join(SCENE_FILE);
    for (i, o) in scene.objects.iter().enumerate() {
        if !in_masks.contains_key(&o.id) {
            problems.push(problem(
                &json_path,
                format!("objects[{i}].id"),
                format!("object {} has no pixels in {MASKS_FILE}", o.id),
            ));
        }
    }
    for id in in_masks.keys().filter(|id| scene.object(**id).is_none()) {
        problems.push(problem(
            &dir.join(MASKS_FILE),
            "pixels",
            format!("mask id {id} has no object in {SCENE_FILE}"),
        ));
    }
}

fn write_png(path: &Path, img: DynamicImage) -> Result<(), SceneError> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
        .map_err(|e| SceneError::Write {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
    crate::io::write_atomic(path, &bytes).map_err(|source| SceneError::Write {
        path: path.to_path_buf(),
        source,
    })
}

fn scene_to_json(scene: &Scene) -> SceneJson {
    let cam = &scene.camera;
    let mut objects: Vec<&Object> = scene.objects.iter().collect();
    objects.sort_by_key(|o| o.id);
    SceneJson {
        format: FORMAT_NAME.to_string(),
        version: FORMAT_VERSION,
        camera: CameraJson {
            width: cam.width,
            height: cam.height,
            fx: cam.intrinsics.fx,
            fy: cam.intrinsics.fy,
            cx: cam.intrinsics.cx,
            cy: cam.intrinsics.cy,
            position: mm3(&cam.pose.translation.vector),
            rotation: euler_xyz_degrees(&cam.pose.rotation).map(quantise_degrees),
        },
        shelf: ShelfJson::from_shelf(&scene.shelf),
        rgb: scene.rgb.is_some(),
        objects: objects
            .into_iter()
            .map(|o| ObjectJson {
                id: o.id,
                label: o.label.clone(),
                box3d: o.box3d.as_ref().map(BoxJson::from_box),
            })
            .collect(),
        support: scene
            .support
            .iter()
            .map(|r| RelationJson {
                supporter: r.supporter,
                supported: r.supported,
                provenance: match &r.provenance {
                    Provenance::Physics {
                        displacement_threshold,
                        contact_tolerance,
                    } => ProvenanceJson::Physics {
                        displacement_threshold_mm: mm(*displacement_threshold),
                        contact_tolerance_mm: mm(*contact_tolerance),
                    },
                    Provenance::Annotated { by, at } => ProvenanceJson::Annotated {
                        by: by.clone(),
                        at: *at,
                    },
                },
            })
            .collect(),
        metadata: scene.metadata.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::PixelBox;
    use image::Luma;
    use proptest::prelude::*;

    /// A 32x24 scene with two objects and one relation.
    fn small_scene() -> Scene {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 32, 24);
        let mut masks = LabelImage::new(32, 24);
        let mut depth = DepthImage::from_pixel(32, 24, Luma([0.68]));
        for y in 4..10 {
            for x in 4..12 {
                masks.put_pixel(x, y, Luma([1]));
                depth.put_pixel(x, y, Luma([0.45]));
            }
        }
        for y in 12..20 {
            for x in 10..20 {
                masks.put_pixel(x, y, Luma([2]));
                depth.put_pixel(x, y, Luma([0.5]));
            }
        }
        let bboxes = mask_boxes(&masks);
        let b = |z| {
            OrientedBox::new(
                Point3::new(0.1234567, 0.1, z),
                Vector3::new(0.1, 0.08, 0.06),
                rotation_from_euler_xyz_degrees([1.5, -20.25, 33.0]),
            )
        };
        Scene {
            camera,
            shelf,
            depth,
            masks,
            rgb: Some(RgbImage::from_pixel(32, 24, image::Rgb([10, 20, 30]))),
            objects: vec![
                Object {
                    id: 1,
                    label: "top".into(),
                    bbox: bboxes[&1],
                    box3d: Some(b(0.09)),
                },
                Object {
                    id: 2,
                    label: "bottom".into(),
                    bbox: bboxes[&2],
                    box3d: None,
                },
            ],
            support: vec![
                SupportRelation {
                    supporter: 2,
                    supported: 1,
                    provenance: Provenance::Physics {
                        displacement_threshold: 0.005,
                        contact_tolerance: 0.002,
                    },
                },
                SupportRelation {
                    supporter: 1,
                    supported: 2,
                    provenance: Provenance::Annotated {
                        by: "ana".into(),
                        at: "2026-12-01T10:00:00Z".parse().unwrap(),
                    },
                },
            ],
            metadata: [("arrangement".to_string(), Value::from("stacked"))].into(),
        }
    }

    fn saved() -> (tempfile::TempDir, Scene) {
        let dir = tempfile::tempdir().unwrap();
        let scene = small_scene();
        save(&scene, dir.path()).unwrap();
        (dir, scene)
    }

    fn edit_json(dir: &Path, f: impl FnOnce(&mut Value)) {
        let path = dir.join(SCENE_FILE);
        let mut v: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        f(&mut v);
        std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    }

    /// The problems of loading `dir`, each as "file-name: field: message".
    fn problems_of(dir: &Path) -> Vec<String> {
        let err = load(dir).expect_err("scene should not load");
        let text = err.to_string();
        assert!(!text.contains('\n'), "one line: {text}");
        err.problems()
            .iter()
            .map(|p| {
                let name = p.file.file_name().unwrap().to_string_lossy();
                if p.field.is_empty() {
                    format!("{name}: {}", p.message)
                } else {
                    format!("{name}: {}: {}", p.field, p.message)
                }
            })
            .collect()
    }

    fn assert_problem(problems: &[String], needle: &str) {
        assert!(
            problems.iter().any(|p| p.contains(needle)),
            "no problem mentions {needle:?}: {problems:#?}"
        );
    }

    #[test]
    fn round_trip_is_exact() {
        let (dir, original) = saved();
        let loaded = load(dir.path()).unwrap();
        assert_eq!(loaded.masks, original.masks);
        assert_eq!(loaded.rgb, original.rgb);
        assert_eq!(loaded.support, original.support);
        assert_eq!(loaded.objects.len(), 2);
        let b0 = original.objects[0].box3d.unwrap();
        let b1 = loaded.objects[0].box3d.unwrap();
        assert!((b0.center - b1.center).norm() < 1e-6);
        assert!(b0.rotation.angle_to(&b1.rotation) < 1e-7);

        // Saving what was loaded gives the same bytes, and loading that gives the same scene.
        let again = tempfile::tempdir().unwrap();
        save(&loaded, again.path()).unwrap();
        for name in [SCENE_FILE, DEPTH_FILE, MASKS_FILE, RGB_FILE] {
            assert_eq!(
                std::fs::read(dir.path().join(name)).unwrap(),
                std::fs::read(again.path().join(name)).unwrap(),
                "{name}"
            );
        }
        assert_eq!(load(again.path()).unwrap(), loaded);
    }

    #[test]
    fn missing_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(problems_of(dir.path()), vec!["scene.json: missing"]);
        let (dir, _) = saved();
        std::fs::remove_file(dir.path().join(DEPTH_FILE)).unwrap();
        std::fs::remove_file(dir.path().join(RGB_FILE)).unwrap();
        let p = problems_of(dir.path());
        assert_problem(&p, "depth.png: missing");
        assert_problem(&p, "rgb.png: missing");
    }

    #[test]
    fn unreadable_png_is_named() {
        let (dir, _) = saved();
        std::fs::write(dir.path().join(MASKS_FILE), b"\x89PNG\r\n\x1a\nnot really").unwrap();
        assert_problem(&problems_of(dir.path()), "masks.png: not a readable PNG");
    }

    #[test]
    fn eight_bit_depth_is_rejected() {
        let (dir, _) = saved();
        image::GrayImage::new(32, 24)
            .save(dir.path().join(DEPTH_FILE))
            .unwrap();
        assert_problem(
            &problems_of(dir.path()),
            "depth.png: pixels: must be a 16-bit",
        );
    }

    #[test]
    fn image_sizes_must_agree() {
        let (dir, _) = saved();
        DynamicImage::ImageLuma16(LabelImage::new(16, 12))
            .save(dir.path().join(MASKS_FILE))
            .unwrap();
        assert_problem(
            &problems_of(dir.path()),
            "masks.png: size: is 16x12 but scene.json camera says 32x24",
        );
    }

    #[test]
    fn mask_ids_need_objects_and_objects_need_pixels() {
        let (dir, scene) = saved();
        let mut masks = scene.masks.clone();
        masks.put_pixel(0, 0, Luma([9]));
        DynamicImage::ImageLuma16(masks)
            .save(dir.path().join(MASKS_FILE))
            .unwrap();
        edit_json(dir.path(), |v| {
            v["objects"]
                .as_array_mut()
                .unwrap()
                .push(serde_json::json!({"id": 3, "label": "ghost"}))
        });
        let p = problems_of(dir.path());
        assert_problem(&p, "masks.png: pixels: mask id 9 has no object");
        assert_problem(&p, "scene.json: objects[2].id: object 3 has no pixels");
    }

    #[test]
    fn non_finite_numbers_are_rejected() {
        let (dir, _) = saved();
        let path = dir.path().join(SCENE_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        let text = text.replacen("\"fx\": ", "\"fx\": 1e999, \"was\": ", 1);
        std::fs::write(&path, text).unwrap();
        assert_problem(&problems_of(dir.path()), "scene.json: camera.fx");
        // Negative and zero sizes are caught by validation rather than by the parser.
        let (dir, _) = saved();
        edit_json(dir.path(), |v| {
            v["objects"][0]["box3d"]["size"][1] = (-1.0).into()
        });
        assert_problem(
            &problems_of(dir.path()),
            "scene.json: objects[0].box3d.size: every extent must be positive",
        );
    }

    #[test]
    fn unknown_version_is_rejected_first() {
        let (dir, _) = saved();
        edit_json(dir.path(), |v| v["version"] = 7.into());
        assert_eq!(
            problems_of(dir.path()),
            vec!["scene.json: version: unknown format version 7; this Cairn reads version 1"]
        );
    }

    #[test]
    fn duplicate_ids_are_rejected() {
        let (dir, _) = saved();
        edit_json(dir.path(), |v| v["objects"][1]["id"] = 1.into());
        assert_problem(
            &problems_of(dir.path()),
            "scene.json: objects[1].id: duplicate id 1 (also objects[0])",
        );
    }

    #[test]
    fn relations_must_name_known_objects() {
        let (dir, _) = saved();
        edit_json(dir.path(), |v| v["support"][0]["supported"] = 5.into());
        assert_problem(
            &problems_of(dir.path()),
            "scene.json: support[0].supported: names unknown object 5",
        );
    }

    #[test]
    fn type_errors_name_the_field() {
        let (dir, _) = saved();
        edit_json(dir.path(), |v| v["camera"]["width"] = "wide".into());
        let p = problems_of(dir.path());
        assert_eq!(p.len(), 1);
        assert!(
            p[0].starts_with("scene.json: camera.width: invalid type"),
            "{p:?}"
        );
    }

    #[test]
    fn all_problems_are_reported_together() {
        let (dir, _) = saved();
        edit_json(dir.path(), |v| {
            v["objects"][1]["id"] = 1.into();
            v["support"][0]["supporter"] = 8.into();
            v["shelf"]["depth"] = 0.into();
        });
        std::fs::remove_file(dir.path().join(RGB_FILE)).unwrap();
        let p = problems_of(dir.path());
        assert!(p.len() >= 4, "{p:#?}");
    }

    #[test]
    fn save_refuses_what_it_could_not_load() {
        let mut scene = small_scene();
        scene.depth.put_pixel(0, 0, Luma([f32::NAN]));
        scene.objects[0].box3d.as_mut().unwrap().center.x = f64::INFINITY;
        let dir = tempfile::tempdir().unwrap();
        let err = save(&scene, dir.path()).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("depth.png: pixels"), "{text}");
        assert!(
            text.contains("objects[0].box3d.center: must be finite"),
            "{text}"
        );
        assert!(!dir.path().join(SCENE_FILE).exists(), "nothing written");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn random_bytes_never_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..2048),
            which in 0usize..4,
            png_header in any::<bool>(),
        ) {
            let (dir, _) = saved();
            let name = [SCENE_FILE, DEPTH_FILE, MASKS_FILE, RGB_FILE][which];
            let mut content = Vec::new();
            if png_header && which > 0 {
                // Start like a PNG so the decoder gets past the signature.
                content.extend_from_slice(b"\x89PNG\r\n\x1a\n");
            }
            content.extend_from_slice(&bytes);
            std::fs::write(dir.path().join(name), &content).unwrap();
            let result = load(dir.path());
            prop_assert!(result.is_err(), "random {name} loaded");
            let problems = result.unwrap_err().problems().to_vec();
            prop_assert!(problems.iter().any(|p| p.file.ends_with(name)), "{problems:?}");
        }

        #[test]
        fn truncated_pngs_never_panic(cut in 0usize..400, which in 1usize..4) {
            let (dir, _) = saved();
            let name = [SCENE_FILE, DEPTH_FILE, MASKS_FILE, RGB_FILE][which];
            let path = dir.path().join(name);
            let full = std::fs::read(&path).unwrap();
            // Cut into the image data: losing only the 12-byte end chunk leaves a whole image.
            std::fs::write(&path, &full[..cut.min(full.len().saturating_sub(13))]).unwrap();
            prop_assert!(load(dir.path()).is_err());
        }
    }

    #[test]
    fn pixel_boxes_come_from_the_masks() {
        let (dir, _) = saved();
        let loaded = load(dir.path()).unwrap();
        assert_eq!(
            loaded.object(2).unwrap().bbox,
            PixelBox {
                x: 10,
                y: 12,
                width: 10,
                height: 8
            }
        );
    }
}
