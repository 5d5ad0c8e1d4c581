//! Depth and colour images as cells record them, and the camera description that goes with
//! them (the intrinsics JSON documented in docs/import.md).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use image::{DynamicImage, ImageReader};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::ImportError;
use super::lens::Distortion;
use crate::scene::format::{MAX_IMAGE_SIDE, ShelfJson};
use crate::scene::{
    Camera, DepthImage, Intrinsics, Problem, RgbImage, Shelf, rotation_from_euler_xyz_degrees,
};

/// How the values of a depth image map to distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthScale {
    /// 16-bit images: millimetres per unit (1.0 for the common millimetre PNG).
    pub mm_per_unit: f64,
    /// 8-bit images: the distances (mm) that 255 and 1 stand for; 0 is always "no return".
    pub near_mm: Option<f64>,
    pub far_mm: Option<f64>,
    /// 8-bit images: 255 is far and 1 is near instead.
    pub invert: bool,
}

impl Default for DepthScale {
    fn default() -> Self {
        Self {
            mm_per_unit: 1.0,
            near_mm: None,
            far_mm: None,
            invert: false,
        }
    }
}

fn problem(file: &Path, field: &str, message: impl Into<String>) -> ImportError {
    ImportError::Invalid(Problem {
        file: file.to_path_buf(),
        field: field.to_string(),
        message: message.into(),
    })
}

fn check_size(file: &Path, width: u32, height: u32) -> Result<(), ImportError> {
    if width == 0 || height == 0 || width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(problem(
            file,
            "size",
            format!("image is {width} x {height}; sides must be 1..={MAX_IMAGE_SIDE}"),
        ));
    }
    Ok(())
}

/// Reads a depth image: 16-bit grey PNG (units of `scale.mm_per_unit`), 8-bit grey PNG or JPEG
/// (mapped between `near_mm` and `far_mm`), or 32-bit float TIFF in metres.
pub fn read_depth(path: &Path, scale: &DepthScale) -> Result<DepthImage, ImportError> {
    read_depth_and_range(path, scale).map(|(depth, _)| depth)
}

/// [`read_depth`], with the farthest depth (metres) the image's encoding can hold where it
/// has one: an 8-bit image over a range holds nothing beyond its far end.
pub fn read_depth_and_range(
    path: &Path,
    scale: &DepthScale,
) -> Result<(DepthImage, Option<f32>), ImportError> {
    let mut range_limit = None;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let depth = if matches!(ext.as_deref(), Some("tif" | "tiff")) {
        read_float_tiff(path)?
    } else {
        let image = open_image(path)?;
        check_size(path, image.width(), image.height())?;
        let lossy = matches!(ext.as_deref(), Some("jpg" | "jpeg"));
        let image = as_grey(image).map_err(|message| problem(path, "pixels", message))?;
        match image {
            DynamicImage::ImageLuma16(img) => {
                let k = (scale.mm_per_unit / 1000.0) as f32;
                if k <= 0.0 || !k.is_finite() {
                    return Err(problem(path, "scale", "the depth scale must be positive"));
                }
                DepthImage::from_fn(img.width(), img.height(), |x, y| {
                    image::Luma([f32::from(img.get_pixel(x, y).0[0]) * k])
                })
            }
            DynamicImage::ImageLuma8(img) => {
                let (Some(near), Some(far)) = (scale.near_mm, scale.far_mm) else {
                    return Err(problem(
                        path,
                        "pixels",
                        "an 8-bit depth image needs the distances its values stand for \
                         (--near and --far, in mm)",
                    ));
                };
                if !(near > 0.0 && far > near) {
                    return Err(problem(
                        path,
                        "range",
                        format!("need 0 < near < far, got near {near} mm, far {far} mm"),
                    ));
                }
                range_limit = Some((far / 1000.0) as f32);
                let (v_near, v_far) = if scale.invert {
                    (1.0, 255.0)
                } else {
                    (255.0, 1.0)
                };
                // JPEG's ringing spreads "no return" (0) into the lowest levels beside every
                // object's outline; on a lossy image those levels are holes, not far points.
                let floor = if lossy { JPEG_NO_RETURN_LEVELS } else { 0.0 };
                DepthImage::from_fn(img.width(), img.height(), |x, y| {
                    let v = f64::from(img.get_pixel(x, y).0[0]);
                    let z = if v <= floor {
                        0.0
                    } else {
                        far + (v - v_far) / (v_near - v_far) * (near - far)
                    };
                    image::Luma([(z / 1000.0) as f32])
                })
            }
            other => {
                return Err(problem(
                    path,
                    "pixels",
                    format!(
                        "a depth image must be one grey channel of 8 or 16 bits (or a 32-bit \
                         float TIFF); this one is {:?}",
                        other.color()
                    ),
                ));
            }
        }
    };
    if !depth.as_raw().iter().any(|&z| z > 0.0) {
        return Err(problem(
            path,
            "pixels",
            "no pixel has a depth (the image is empty)",
        ));
    }
    Ok((depth, range_limit))
}

/// Levels of an 8-bit JPEG depth image read as no return: ringing at an object's outline
/// reaches about 8 levels up from 0 (the cost is the last 3 % of the range).
const JPEG_NO_RETURN_LEVELS: f64 = 8.0;

/// Channel spread (8-bit levels) within which an RGB pixel still counts as grey: JPEG's
/// chroma rounding moves grey pixels by a level or two.
const GREY_SPREAD: u16 = 6;

/// Depth stored as grey in three or four channels (many tools write grey JPEGs and PNGs as
/// RGB) is read as one grey channel; an image whose channels really differ is colour, refused.
fn as_grey(image: DynamicImage) -> Result<DynamicImage, String> {
    use DynamicImage::{
        ImageLuma8, ImageLuma16, ImageLumaA8, ImageLumaA16, ImageRgb8, ImageRgb16, ImageRgba8,
        ImageRgba16,
    };
    Ok(match image {
        ImageRgb8(img) => ImageLuma8(channel_median(check_grey(&img, 8)?)),
        ImageRgba8(img) => ImageLuma8(channel_median(check_grey(&img, 8)?)),
        ImageRgb16(img) => ImageLuma16(channel_zero(check_grey(&img, 16)?)),
        ImageRgba16(img) => ImageLuma16(channel_zero(check_grey(&img, 16)?)),
        ImageLumaA8(img) => ImageLuma8(ImageLumaA8(img).to_luma8()),
        ImageLumaA16(img) => ImageLuma16(channel_zero(&img)),
        other => other,
    })
}

/// The image back when its colour channels agree to within [`GREY_SPREAD`] (8-bit levels,
/// scaled for 16 bits) on nearly every pixel; a colour image is refused with how far they
/// differ.
fn check_grey<P>(
    img: &image::ImageBuffer<P, Vec<P::Subpixel>>,
    bits: u32,
) -> Result<&image::ImageBuffer<P, Vec<P::Subpixel>>, String>
where
    P: image::Pixel,
    P::Subpixel: Into<u32>,
{
    // A grey image keeps nearly every pixel within the spread; a colour one has far more off.
    const MAX_OFF_SHARE: f64 = 0.001;
    let tolerance = u32::from(GREY_SPREAD) * if bits == 16 { 257 } else { 1 };
    let (mut off, mut widest) = (0usize, 0u32);
    for p in img.pixels() {
        let (lo, hi) = p.channels()[..3]
            .iter()
            .map(|&c| c.into())
            .fold((u32::MAX, 0), |(lo, hi), c| (lo.min(c), hi.max(c)));
        widest = widest.max(hi - lo);
        off += usize::from(hi - lo > tolerance);
    }
    let share = off as f64 / (img.width() as f64 * img.height() as f64).max(1.0);
    if share > MAX_OFF_SHARE {
        return Err(format!(
            "a depth image must be one grey channel of 8 or 16 bits (or a 32-bit float TIFF); \
             this one is colour: its channels differ by up to {widest} of {} levels on {:.1} % \
             of the pixels (give a colour image with --colour)",
            (1u32 << bits) - 1,
            share * 100.0
        ));
    }
    Ok(img)
}

/// The middle of each pixel's three colour channels: a level of noise on one channel moves
/// neither "no return" (0) nor any other level.
fn channel_median<P: image::Pixel<Subpixel = u8>>(
    img: &image::ImageBuffer<P, Vec<u8>>,
) -> image::GrayImage {
    image::ImageBuffer::from_fn(img.width(), img.height(), |x, y| {
        let c = img.get_pixel(x, y).channels();
        let (a, b, d) = (c[0], c[1], c[2]);
        image::Luma([a.max(b).min(a.min(b).max(d))])
    })
}

/// The first channel of a 16-bit image, exactly: a weighted grey of 16-bit depth units would
/// round distances.
fn channel_zero<P: image::Pixel<Subpixel = u16>>(
    img: &image::ImageBuffer<P, Vec<u16>>,
) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
    image::ImageBuffer::from_fn(img.width(), img.height(), |x, y| {
        image::Luma([img.get_pixel(x, y).channels()[0]])
    })
}

fn open_image(path: &Path) -> Result<DynamicImage, ImportError> {
    let reader = ImageReader::open(path)
        .map_err(|e| ImportError::Read {
            path: path.to_path_buf(),
            source: e,
        })?
        .with_guessed_format()
        .map_err(|e| ImportError::Read {
            path: path.to_path_buf(),
            source: e,
        })?;
    reader
        .decode()
        .map_err(|e| problem(path, "", format!("not a readable image: {e}")))
}

fn read_float_tiff(path: &Path) -> Result<DepthImage, ImportError> {
    use tiff::decoder::{Decoder, DecodingResult};
    let file = File::open(path).map_err(|e| ImportError::Read {
        path: path.to_path_buf(),
        source: e,
    })?;
    let bad = |e: tiff::TiffError| problem(path, "", format!("not a readable TIFF: {e}"));
    let mut decoder = Decoder::new(BufReader::new(file)).map_err(bad)?;
    let (w, h) = decoder.dimensions().map_err(bad)?;
    check_size(path, w, h)?;
    let colour = decoder.colortype().map_err(bad)?;
    if colour != tiff::ColorType::Gray(32) {
        return Err(problem(
            path,
            "pixels",
            format!(
                "a TIFF depth image must be one 32-bit float channel in metres, not {colour:?}"
            ),
        ));
    }
    let values = match decoder.read_image().map_err(bad)? {
        DecodingResult::F32(v) => v,
        _ => {
            return Err(problem(
                path,
                "pixels",
                "a TIFF depth image must hold 32-bit floats (metres), not integers",
            ));
        }
    };
    if values.len() != (w * h) as usize {
        return Err(problem(
            path,
            "pixels",
            "the TIFF holds fewer pixels than its size says",
        ));
    }
    let cleaned = values
        .into_iter()
        .map(|z| if z.is_finite() && z > 0.0 { z } else { 0.0 })
        .collect();
    Ok(DepthImage::from_raw(w, h, cleaned).expect("length checked"))
}

/// Reads a colour image (PNG or JPEG) as 8-bit RGB.
pub fn read_colour(path: &Path) -> Result<RgbImage, ImportError> {
    let image = open_image(path)?;
    check_size(path, image.width(), image.height())?;
    Ok(image.to_rgb8())
}

/// The intrinsics JSON: the depth camera, optionally where it stands in the shelf's frame, the
/// shelf, and a colour camera beside it. Lengths in millimetres, angles in degrees. Its first
/// eight fields are those of a scene.json's `camera`, which can be copied in as it is.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Camera position in the shelf's world frame, mm. With `rotation`; both absent, the
    /// default set-up: 400 mm in front of the opening at mid-height, looking in.
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// XYZ Euler angles (degrees) of the camera's OpenCV axes (x right, y down, z forward) in
    /// the world frame; the default set-up is [-90, 0, 0].
    #[serde(default)]
    pub rotation: Option<[f64; 3]>,
    #[serde(default)]
    pub shelf: Option<ShelfJson>,
    #[serde(default)]
    pub colour: Option<ColourCameraJson>,
    /// The depth camera's lens distortion as ROS's CameraInfo gives it; taken out of the depth
    /// (and of a colour image of the depth's size) on import.
    #[serde(default)]
    pub distortion: Option<DistortionJson>,
}

/// `{"model": "plumb_bob", "coefficients": [k1, k2, p1, p2, k3]}`, or `rational_polynomial`
/// with eight coefficients.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistortionJson {
    pub model: String,
    pub coefficients: Vec<f64>,
}

/// A colour camera beside the depth camera: its intrinsics and the depth-to-colour transform
/// (T_o^d of paper 004 eq. 2, inverted: where a depth-frame point lands in the colour frame).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColourCameraJson {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// XYZ Euler degrees of the depth-to-colour rotation.
    #[serde(default)]
    pub rotation: [f64; 3],
    /// Depth-to-colour translation, mm.
    #[serde(default)]
    pub translation: [f64; 3],
}

/// A colour camera and how depth-frame points reach it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourCamera {
    pub intrinsics: Intrinsics,
    pub depth_to_colour: Isometry3<f64>,
}

/// Everything the intrinsics JSON gives, in Cairn's units.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSetup {
    pub camera: Camera,
    pub shelf: Shelf,
    pub colour: Option<ColourCamera>,
}

pub fn default_rotation() -> UnitQuaternion<f64> {
    // Columns: camera x -> world +x, camera y (down) -> world -z, camera z -> world +y.
    let axes = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes))
}

impl CameraFile {
    pub fn load(path: &Path) -> Result<Self, ImportError> {
        let text = std::fs::read_to_string(path).map_err(|e| ImportError::Read {
            path: path.to_path_buf(),
            source: e,
        })?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let file: CameraFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            problem(
                path,
                if field == "." { "" } else { &field },
                e.inner().to_string(),
            )
        })?;
        file.check(path)?;
        Ok(file)
    }

    /// The lens distortion to take out; `None` for none (or all coefficients zero).
    pub fn lens(&self, path: &Path) -> Result<Option<Distortion>, ImportError> {
        match &self.distortion {
            None => Ok(None),
            Some(d) => Distortion::new(&d.model, &d.coefficients)
                .map_err(|e| problem(path, "distortion", e.to_string())),
        }
    }

    fn check(&self, path: &Path) -> Result<(), ImportError> {
        check_size(path, self.width, self.height)?;
        self.lens(path)?;
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(problem(
                    path,
                    name,
                    format!("must be a positive focal length, got {v}"),
                ));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(problem(path, name, "must be a finite number"));
            }
        }
        match (self.position, self.rotation) {
            (Some(_), None) => {
                return Err(problem(path, "rotation", "a position needs a rotation"));
            }
            (None, Some(_)) => {
                return Err(problem(path, "position", "a rotation needs a position"));
            }
            _ => {}
        }
        if let Some(shelf) = &self.shelf {
            let mut problems = Vec::new();
            shelf.check(path, "shelf", &mut problems);
            if let Some(p) = problems.into_iter().next() {
                return Err(ImportError::Invalid(p));
            }
        }
        if let Some(c) = &self.colour {
            for (name, v) in [("colour.fx", c.fx), ("colour.fy", c.fy)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(problem(
                        path,
                        name,
                        format!("must be a positive focal length, got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }

    pub fn setup(&self) -> CameraSetup {
        let shelf = self
            .shelf
            .as_ref()
            .map_or_else(Shelf::default, ShelfJson::to_shelf);
        let pose = match (self.position, self.rotation) {
            (Some(position), Some(rotation)) => Isometry3::from_parts(
                Translation3::from(Vector3::from(position) / 1000.0),
                rotation_from_euler_xyz_degrees(rotation),
            ),
            _ => Camera::default_for(&shelf, self.width, self.height).pose,
        };
        CameraSetup {
            camera: Camera {
                width: self.width,
                height: self.height,
                intrinsics: Intrinsics {
                    fx: self.fx,
                    fy: self.fy,
                    cx: self.cx,
                    cy: self.cy,
                },
                pose,
            },
            shelf,
            colour: self.colour.map(|c| ColourCamera {
                intrinsics: Intrinsics {
                    fx: c.fx,
                    fy: c.fy,
                    cx: c.cx,
                    cy: c.cy,
                },
                depth_to_colour: Isometry3::from_parts(
                    Translation3::from(Vector3::from(c.translation) / 1000.0),
                    rotation_from_euler_xyz_degrees(c.rotation),
                ),
            }),
        }
    }
}

/// Moves a colour image into the depth camera's frame (paper 004 eq. 2): every depth pixel's
/// point is carried into the colour camera and takes the colour it projects onto; pixels with
/// no depth, or landing outside the colour image, stay black.
pub fn register_colour(
    depth: &DepthImage,
    camera: &Camera,
    colour: &RgbImage,
    colour_camera: &ColourCamera,
) -> RgbImage {
    let k = camera.intrinsics;
    let c = colour_camera.intrinsics;
    RgbImage::from_fn(depth.width(), depth.height(), |x, y| {
        let z = f64::from(depth.get_pixel(x, y).0[0]);
        if z <= 0.0 {
            return image::Rgb([0, 0, 0]);
        }
        let p = Point3::new(
            (f64::from(x) - k.cx) / k.fx * z,
            (f64::from(y) - k.cy) / k.fy * z,
            z,
        );
        let q = colour_camera.depth_to_colour * p;
        if q.z <= 0.0 {
            return image::Rgb([0, 0, 0]);
        }
        let u = (c.fx * q.x / q.z + c.cx).round();
        let v = (c.fy * q.y / q.z + c.cy).round();
        if u < 0.0 || v < 0.0 || u >= f64::from(colour.width()) || v >= f64::from(colour.height()) {
            return image::Rgb([0, 0, 0]);
        }
        *colour.get_pixel(u as u32, v as u32)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, ImageBuffer, Luma};

    fn tmp() -> tempfile::TempDir {
        tempfile::tempdir().unwrap()
    }

    #[test]
    fn sixteen_bit_png_is_millimetres_times_scale() {
        let dir = tmp();
        let path = dir.path().join("d.png");
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(4, 2, |x, _| Luma([if x == 0 { 0 } else { 500 }]));
        img.save(&path).unwrap();
        let d = read_depth(&path, &DepthScale::default()).unwrap();
        assert_eq!(d.get_pixel(0, 0).0[0], 0.0);
        assert!((d.get_pixel(1, 0).0[0] - 0.5).abs() < 1e-6);
        let quarter = DepthScale {
            mm_per_unit: 0.25,
            ..DepthScale::default()
        };
        assert!((read_depth(&path, &quarter).unwrap().get_pixel(1, 0).0[0] - 0.125).abs() < 1e-6);
    }

    #[test]
    fn eight_bit_maps_between_near_and_far() {
        let dir = tmp();
        let path = dir.path().join("d.png");
        let img = GrayImage::from_fn(3, 1, |x, _| Luma([[0u8, 255, 1][x as usize]]));
        img.save(&path).unwrap();
        let err = read_depth(&path, &DepthScale::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("d.png") && err.contains("--near"), "{err}");
        let scale = DepthScale {
            near_mm: Some(400.0),
            far_mm: Some(900.0),
            ..DepthScale::default()
        };
        let d = read_depth(&path, &scale).unwrap();
        assert_eq!(d.get_pixel(0, 0).0[0], 0.0);
        assert!((d.get_pixel(1, 0).0[0] - 0.4).abs() < 1e-6);
        assert!((d.get_pixel(2, 0).0[0] - 0.9).abs() < 1e-6);
        let inverted = read_depth(
            &path,
            &DepthScale {
                invert: true,
                ..scale
            },
        )
        .unwrap();
        assert!((inverted.get_pixel(1, 0).0[0] - 0.9).abs() < 1e-6);
    }

    #[test]
    fn colour_images_and_empty_depth_are_refused_by_name() {
        let dir = tmp();
        let rgb = dir.path().join("c.png");
        RgbImage::from_fn(8, 8, |x, y| {
            image::Rgb([(x * 30) as u8, (y * 30) as u8, 90])
        })
        .save(&rgb)
        .unwrap();
        let err = read_depth(&rgb, &DepthScale::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("c.png: pixels:") && err.contains("grey") && err.contains("colour"),
            "{err}"
        );
        let empty = dir.path().join("e.png");
        ImageBuffer::<Luma<u16>, Vec<u16>>::new(4, 4)
            .save(&empty)
            .unwrap();
        let err = read_depth(&empty, &DepthScale::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("e.png: pixels:") && err.contains("empty"),
            "{err}"
        );
        let junk = dir.path().join("j.png");
        std::fs::write(&junk, b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
        let err = read_depth(&junk, &DepthScale::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("j.png"), "{err}");
    }

    #[test]
    fn grey_stored_in_colour_channels_reads_as_grey() {
        let dir = tmp();
        let scale = DepthScale {
            near_mm: Some(600.0),
            far_mm: Some(800.0),
            ..DepthScale::default()
        };
        let level = |x: u32, y: u32| if x < 2 { 0 } else { (100 + x * 10 + y) as u8 };
        let grey = dir.path().join("grey.png");
        ImageBuffer::<Luma<u8>, Vec<u8>>::from_fn(8, 8, |x, y| Luma([level(x, y)]))
            .save(&grey)
            .unwrap();
        let expected = read_depth(&grey, &scale).unwrap();
        // A level or two apart on some pixels, as JPEG leaves them.
        let rgb = dir.path().join("rgb.png");
        RgbImage::from_fn(8, 8, |x, y| {
            let v = level(x, y);
            image::Rgb([v, v.saturating_add(((x + y) % 2) as u8), v])
        })
        .save(&rgb)
        .unwrap();
        let rgba = dir.path().join("rgba.png");
        image::RgbaImage::from_fn(8, 8, |x, y| {
            let v = level(x, y);
            image::Rgba([v, v, v, 255])
        })
        .save(&rgba)
        .unwrap();
        for path in [&rgb, &rgba] {
            let got = read_depth(path, &scale).unwrap();
            for (a, b) in got.as_raw().iter().zip(expected.as_raw()) {
                assert!(
                    (a - b).abs() < 0.001,
                    "{}: {a} m against {b} m",
                    path.display()
                );
            }
        }
        // 16-bit grey in three channels keeps its exact units.
        let rgb16 = dir.path().join("rgb16.png");
        image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_fn(4, 4, |x, _| {
            image::Rgb([700 + x as u16; 3])
        })
        .save(&rgb16)
        .unwrap();
        let d = read_depth(&rgb16, &DepthScale::default()).unwrap();
        assert_eq!(d.get_pixel(3, 0).0[0], 0.703);
    }

    #[test]
    fn only_an_eight_bit_image_over_a_range_has_a_range_limit() {
        let dir = tmp();
        let scale = DepthScale {
            near_mm: Some(600.0),
            far_mm: Some(800.0),
            ..DepthScale::default()
        };
        let grey = dir.path().join("g.png");
        ImageBuffer::<Luma<u8>, Vec<u8>>::from_pixel(4, 4, Luma([100]))
            .save(&grey)
            .unwrap();
        assert_eq!(read_depth_and_range(&grey, &scale).unwrap().1, Some(0.8));
        // The same range given with 16-bit millimetres, where it means nothing.
        let mm = dir.path().join("mm.png");
        ImageBuffer::<Luma<u16>, Vec<u16>>::from_pixel(4, 4, Luma([700]))
            .save(&mm)
            .unwrap();
        assert_eq!(read_depth_and_range(&mm, &scale).unwrap().1, None);
    }

    #[test]
    fn jpeg_ringing_beside_no_return_is_a_hole_not_a_far_point() {
        let dir = tmp();
        let path = dir.path().join("d.jpg");
        // A grey square on no return: JPEG leaves low levels around its outline.
        let img = ImageBuffer::<Luma<u8>, Vec<u8>>::from_fn(64, 64, |x, y| {
            Luma([if (13..45).contains(&x) && (13..45).contains(&y) {
                150
            } else {
                0
            }])
        });
        let rgb = DynamicImage::ImageLuma8(img).to_rgb8();
        let mut file = File::create(&path).unwrap();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut file, 95)
            .encode_image(&rgb)
            .unwrap();
        drop(file);
        let scale = DepthScale {
            near_mm: Some(600.0),
            far_mm: Some(800.0),
            ..DepthScale::default()
        };
        let d = read_depth(&path, &scale).unwrap();
        let far_points = d.as_raw().iter().filter(|&&z| z > 0.78).count();
        assert_eq!(
            far_points, 0,
            "JPEG ringing read as depth near the far limit"
        );
        let square = d
            .as_raw()
            .iter()
            .filter(|&&z| (0.65..0.75).contains(&z))
            .count();
        assert!(square > 900, "{square} pixels of the 1024 of the square");
    }

    #[test]
    fn float_tiff_is_metres() {
        let dir = tmp();
        let path = dir.path().join("d.tiff");
        {
            let file = File::create(&path).unwrap();
            let mut enc = tiff::encoder::TiffEncoder::new(file).unwrap();
            enc.write_image::<tiff::encoder::colortype::Gray32Float>(2, 1, &[0.75, f32::NAN])
                .unwrap();
        }
        let d = read_depth(&path, &DepthScale::default()).unwrap();
        assert_eq!(d.get_pixel(0, 0).0[0], 0.75);
        assert_eq!(d.get_pixel(1, 0).0[0], 0.0);
    }

    #[test]
    fn camera_file_names_the_bad_field() {
        let dir = tmp();
        let path = dir.path().join("cam.json");
        std::fs::write(
            &path,
            r#"{"width": 640, "height": 480, "fx": -1, "fy": 500, "cx": 320, "cy": 240}"#,
        )
        .unwrap();
        let err = CameraFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("cam.json: fx:"), "{err}");
        std::fs::write(&path, r#"{"width": 640, "height": 480, "fx": 500}"#).unwrap();
        let err = CameraFile::load(&path).unwrap_err().to_string();
        assert!(err.contains("cam.json") && err.contains("fy"), "{err}");
    }

    #[test]
    fn a_camera_file_names_its_lens_and_a_lens_cairn_cannot_correct_is_refused_by_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("camera.json");
        let with = |distortion: &str| {
            std::fs::write(
                &path,
                format!(
                    r#"{{"width": 64, "height": 48, "fx": 50, "fy": 50, "cx": 31.5, "cy": 23.5,
                        "distortion": {distortion}}}"#
                ),
            )
            .unwrap();
            CameraFile::load(&path)
        };
        let file =
            with(r#"{"model": "plumb_bob", "coefficients": [-0.1, 0.01, 0, 0, 0]}"#).unwrap();
        assert_eq!(
            file.lens(&path).unwrap().map(|l| l.name()),
            Some("plumb_bob")
        );
        let err = with(r#"{"model": "fisheye", "coefficients": [0.1, 0, 0, 0]}"#)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("camera.json") && err.contains("distortion"),
            "{err}"
        );
        assert!(err.contains("fisheye"), "{err}");
    }

    #[test]
    fn default_pose_is_the_default_set_up() {
        let file = CameraFile {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: 319.5,
            cy: 239.5,
            position: None,
            rotation: None,
            shelf: None,
            colour: None,
            distortion: None,
        };
        let setup = file.setup();
        let reference = Camera::default_for(&Shelf::default(), 640, 480);
        assert_eq!(setup.camera.pose, reference.pose);
        assert!(
            (default_rotation().angle_to(&rotation_from_euler_xyz_degrees([-90.0, 0.0, 0.0])))
                < 1e-9
        );
    }

    #[test]
    fn colour_is_moved_into_the_depth_frame() {
        let shelf = Shelf::default();
        let camera = Camera::default_for(&shelf, 8, 8);
        let depth = DepthImage::from_pixel(8, 8, Luma([0.5]));
        // A colour camera 0 mm away with the same intrinsics sees the same pixels...
        let mut colour = RgbImage::new(8, 8);
        colour.put_pixel(3, 4, image::Rgb([255, 0, 0]));
        let same = ColourCamera {
            intrinsics: camera.intrinsics,
            depth_to_colour: Isometry3::identity(),
        };
        assert_eq!(
            register_colour(&depth, &camera, &colour, &same)
                .get_pixel(3, 4)
                .0,
            [255, 0, 0]
        );
        // ...one shifted along x sees them shifted by fx * t / z pixels.
        let shift = camera.intrinsics.fx * 0.5 / 0.5; // pixels for a shift of 0.5 m at 0.5 m
        let dx = 1.0 / shift;
        let moved = ColourCamera {
            depth_to_colour: Isometry3::translation(dx * 0.5, 0.0, 0.0),
            ..same
        };
        let registered = register_colour(&depth, &camera, &colour, &moved);
        assert_eq!(registered.get_pixel(3 - 1, 4).0, [255, 0, 0]);
    }
}
