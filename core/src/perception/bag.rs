//! Frames out of MCAP recordings of ROS 2 camera topics: `sensor_msgs/msg/Image` (16UC1, 32FC1,
//! rgb8, bgr8), `sensor_msgs/msg/CompressedImage` (JPEG or PNG colour, `compressedDepth` depth)
//! and `sensor_msgs/msg/CameraInfo`, CDR-encoded.

use std::collections::BTreeMap;
use std::path::Path;

use byteorder::{BigEndian, LittleEndian};
use nalgebra::Isometry3;
use serde::Deserialize;

use super::ImportError;
use super::depth::default_rotation;
use super::lens::{Distortion, LensError};
use crate::scene::{Camera, DepthImage, Intrinsics, Problem, RgbImage, Shelf};

pub const IMAGE_SCHEMA: &str = "sensor_msgs/msg/Image";
/// What ROS image transports record by default: JPEG or PNG colour, and `compressedDepth`
/// (a PNG with a small header) for depth.
pub const COMPRESSED_IMAGE_SCHEMA: &str = "sensor_msgs/msg/CompressedImage";
pub const CAMERA_INFO_SCHEMA: &str = "sensor_msgs/msg/CameraInfo";

#[derive(Debug, Deserialize)]
struct Time {
    #[allow(dead_code)]
    sec: i32,
    #[allow(dead_code)]
    nanosec: u32,
}

#[derive(Debug, Deserialize)]
struct Header {
    #[allow(dead_code)]
    stamp: Time,
    frame_id: String,
}

/// sensor_msgs/msg/Image, field for field.
#[derive(Debug, Deserialize)]
struct ImageMsg {
    header: Header,
    height: u32,
    width: u32,
    encoding: String,
    is_bigendian: u8,
    step: u32,
    #[serde(with = "serde_bytes")]
    data: Vec<u8>,
}

/// sensor_msgs/msg/CompressedImage, field for field.
#[derive(Debug, Deserialize)]
struct CompressedImageMsg {
    header: Header,
    /// e.g. "bgr8; jpeg compressed bgr8", "png", "16UC1; compressedDepth png".
    format: String,
    #[serde(with = "serde_bytes")]
    data: Vec<u8>,
}

fn is_image_schema(schema: &str) -> bool {
    schema == IMAGE_SCHEMA || schema == COMPRESSED_IMAGE_SCHEMA
}

#[derive(Debug, Deserialize)]
struct RegionOfInterest {
    #[allow(dead_code)]
    x_offset: u32,
    #[allow(dead_code)]
    y_offset: u32,
    #[allow(dead_code)]
    height: u32,
    #[allow(dead_code)]
    width: u32,
    #[allow(dead_code)]
    do_rectify: bool,
}

/// sensor_msgs/msg/CameraInfo, field for field.
#[derive(Debug, Deserialize)]
struct CameraInfoMsg {
    #[allow(dead_code)]
    header: Header,
    height: u32,
    width: u32,
    distortion_model: String,
    d: Vec<f64>,
    k: [f64; 9],
    #[allow(dead_code)]
    r: [f64; 9],
    #[allow(dead_code)]
    p: [f64; 12],
    #[allow(dead_code)]
    binning_x: u32,
    #[allow(dead_code)]
    binning_y: u32,
    #[allow(dead_code)]
    roi: RegionOfInterest,
}

/// Decodes a CDR message after its four-byte encapsulation header, in the byte order it names.
fn decode_cdr<T: for<'de> Deserialize<'de>>(data: &[u8]) -> Result<T, String> {
    if data.len() < 4 {
        return Err("message shorter than its CDR header".into());
    }
    let body = &data[4..];
    let result = match (data[0], data[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, BigEndian>(body),
        (a, b) => return Err(format!("unsupported CDR encapsulation {a:#04x} {b:#04x}")),
    };
    result.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// A topic of the recording that Cairn can read.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    pub name: String,
    pub schema: String,
    pub messages: usize,
    /// For image topics, the pixel encoding of the first message.
    pub encoding: Option<String>,
}

/// Which frame of which topics to take.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BagSelection {
    /// The depth topic; found automatically (the image topic in 16UC1 or 32FC1) when None.
    pub depth_topic: Option<String>,
    /// The colour topic; found automatically (rgb8 or bgr8) when None.
    pub colour_topic: Option<String>,
    /// The index of the depth message to take...
    pub frame: Option<usize>,
    /// ...or the log time (ns) it should be nearest to.
    pub time_ns: Option<u64>,
}

/// One frame read from a recording, with what was chosen and why.
#[derive(Debug, Clone)]
pub struct BagFrame {
    pub depth: DepthImage,
    pub camera: Camera,
    /// False when no CameraInfo was found and the default field of view stands in.
    pub intrinsics_found: bool,
    pub colour: Option<RgbImage>,
    pub depth_topic: String,
    pub colour_topic: Option<String>,
    pub info_topic: Option<String>,
    pub frame_index: usize,
    pub log_time_ns: u64,
    pub frame_id: String,
    /// The camera info's lens distortion, already taken out of the depth (and of a colour
    /// image of the depth's size, registered to it).
    pub undistorted: Option<Distortion>,
    /// Why the camera info's distortion could not be taken out (a model Cairn does not know),
    /// for the importer to warn about.
    pub distortion_left: Option<String>,
}

fn bad(file: &Path, field: &str, message: impl Into<String>) -> ImportError {
    ImportError::Invalid(Problem {
        file: file.to_path_buf(),
        field: field.to_string(),
        message: message.into(),
    })
}

fn map(path: &Path) -> Result<memmap2::Mmap, ImportError> {
    let file = std::fs::File::open(path).map_err(|e| ImportError::Read {
        path: path.to_path_buf(),
        source: e,
    })?;
    // SAFETY: the map is read-only and lives only while this import reads it; a recording
    // changed underneath would give wrong bytes, which the decoders reject, not undefined reads
    // through Rust references kept past the import.
    unsafe { memmap2::Mmap::map(&file) }.map_err(|e| ImportError::Read {
        path: path.to_path_buf(),
        source: e,
    })
}

fn mcap_error(path: &Path, e: mcap::McapError) -> ImportError {
    bad(path, "", format!("not a readable MCAP file: {e}"))
}

/// The longest record read from a recording: eight times a 4K float depth image. A record
/// length beyond it comes from a damaged file, and is an error instead of an allocation the
/// machine cannot make (a changed length byte inside a compressed chunk once asked for 144 PB).
const RECORD_LIMIT: usize = 256 << 20;

/// The messages of a recording in file order, each record's length checked against
/// [`RECORD_LIMIT`] before anything is allocated for it.
fn messages(
    bytes: &[u8],
) -> impl Iterator<Item = Result<mcap::Message<'static>, mcap::McapError>> + '_ {
    use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
    let mut reader = MessageReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT),
    );
    let mut offset = 0usize;
    std::iter::from_fn(move || {
        loop {
            match reader.next_event()? {
                Err(e) => return Some(Err(e)),
                Ok(MessageReadEvent::Message(message)) => return Some(Ok(message)),
                Ok(MessageReadEvent::ReadRequest(wanted)) => {
                    let n = wanted.min(bytes.len() - offset);
                    reader.insert(n).copy_from_slice(&bytes[offset..offset + n]);
                    reader.notify_read(n);
                    offset += n;
                }
            }
        }
    })
}

/// The topics of a recording, with message counts.
pub fn topics(path: &Path) -> Result<Vec<Topic>, ImportError> {
    let mapped = map(path)?;
    let mut found: BTreeMap<String, Topic> = BTreeMap::new();
    for message in messages(&mapped) {
        let message = message.map_err(|e| mcap_error(path, e))?;
        let schema = message
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let entry = found
            .entry(message.channel.topic.clone())
            .or_insert_with(|| Topic {
                name: message.channel.topic.clone(),
                schema: schema.clone(),
                messages: 0,
                encoding: None,
            });
        if entry.messages == 0 && schema == IMAGE_SCHEMA {
            entry.encoding = decode_cdr::<ImageMsg>(&message.data)
                .ok()
                .map(|m| m.encoding);
        }
        if entry.messages == 0 && schema == COMPRESSED_IMAGE_SCHEMA {
            entry.encoding = decode_cdr::<CompressedImageMsg>(&message.data)
                .ok()
                .map(|m| m.format);
        }
        entry.messages += 1;
    }
    Ok(found.into_values().collect())
}

fn is_depth(encoding: &str) -> bool {
    matches!(encoding, "16UC1" | "32FC1" | "mono16") || encoding.contains("compressedDepth")
}

fn is_colour(encoding: &str) -> bool {
    let compressed = !encoding.contains("compressedDepth")
        && (encoding.contains("jpeg") || encoding.contains("png"));
    matches!(encoding, "rgb8" | "bgr8") || compressed
}

/// Reads one frame: the chosen depth message, the colour message and camera info nearest to it
/// in time.
pub fn read_frame(path: &Path, selection: &BagSelection) -> Result<BagFrame, ImportError> {
    let all = topics(path)?;
    let listing = || {
        if all.is_empty() {
            "the file holds no messages".to_string()
        } else {
            let names: Vec<String> = all
                .iter()
                .map(|t| match &t.encoding {
                    Some(e) => format!("{} ({}, {e})", t.name, t.schema),
                    None => format!("{} ({})", t.name, t.schema),
                })
                .collect();
            format!("topics: {}", names.join(", "))
        }
    };
    let pick = |wanted: &Option<String>, kind: &str, accept: fn(&str) -> bool| {
        if let Some(name) = wanted {
            let topic = all
                .iter()
                .find(|t| &t.name == name)
                .ok_or_else(|| bad(path, "topic", format!("no topic '{name}' ({})", listing())))?;
            if !is_image_schema(&topic.schema) {
                return Err(bad(
                    path,
                    "topic",
                    format!(
                        "'{name}' carries {}, not {IMAGE_SCHEMA} or {COMPRESSED_IMAGE_SCHEMA}",
                        topic.schema
                    ),
                ));
            }
            return Ok(Some(topic.name.clone()));
        }
        let candidates: Vec<&Topic> = all
            .iter()
            .filter(|t| is_image_schema(&t.schema) && t.encoding.as_deref().is_some_and(accept))
            .collect();
        match candidates.as_slice() {
            [] => Ok(None),
            [one] => Ok(Some(one.name.clone())),
            many => {
                // Prefer a topic that says what it is.
                let named: Vec<&&Topic> = many.iter().filter(|t| t.name.contains(kind)).collect();
                match named.as_slice() {
                    [one] => Ok(Some(one.name.clone())),
                    _ => Err(bad(
                        path,
                        "topic",
                        format!(
                            "several {kind} topics; choose one with {} ({})",
                            if kind == "depth" {
                                "--topic"
                            } else {
                                "--colour-topic"
                            },
                            listing()
                        ),
                    )),
                }
            }
        }
    };
    let depth_topic = pick(&selection.depth_topic, "depth", is_depth)?.ok_or_else(|| {
        bad(
            path,
            "topic",
            format!(
                "no depth images (sensor_msgs/msg/Image in 16UC1 or 32FC1, or CompressedImage in compressedDepth); {}",
                listing()
            ),
        )
    })?;
    // A colour topic asked for by name must be there; without one, colour is optional and a
    // recording with several colour topics is read in depth alone.
    let colour_topic = match &selection.colour_topic {
        Some(_) => pick(&selection.colour_topic, "color", is_colour)?,
        None => pick(&None, "color", is_colour).ok().flatten(),
    };
    // Camera info beside the depth topic: the one sharing the longest topic prefix.
    let info_topic = all
        .iter()
        .filter(|t| t.schema == CAMERA_INFO_SCHEMA)
        .max_by_key(|t| {
            let common = t
                .name
                .chars()
                .zip(depth_topic.chars())
                .take_while(|(a, b)| a == b)
                .count();
            (common, std::cmp::Reverse(t.name.clone()))
        })
        .map(|t| t.name.clone());

    // Second pass: the depth messages' times, then the chosen messages themselves.
    let mapped = map(path)?;
    let mut depth_times = Vec::new();
    for message in messages(&mapped) {
        let message = message.map_err(|e| mcap_error(path, e))?;
        if message.channel.topic == depth_topic {
            depth_times.push(message.log_time);
        }
    }
    let frame_index = match (selection.frame, selection.time_ns) {
        (Some(k), _) => {
            if k >= depth_times.len() {
                return Err(bad(
                    path,
                    "frame",
                    format!(
                        "frame {k} asked for, but '{depth_topic}' has {} messages",
                        depth_times.len()
                    ),
                ));
            }
            k
        }
        (None, Some(t)) => depth_times
            .iter()
            .enumerate()
            .min_by_key(|(_, lt)| lt.abs_diff(t))
            .map(|(k, _)| k)
            .unwrap_or(0),
        (None, None) => 0,
    };
    let log_time_ns = depth_times[frame_index];
    let (mut depth_msg, mut colour_msg, mut info_msg) = (None, None, None);
    let mut seen = 0usize;
    for message in messages(&mapped) {
        let message = message.map_err(|e| mcap_error(path, e))?;
        let topic = &message.channel.topic;
        let gap = message.log_time.abs_diff(log_time_ns);
        if *topic == depth_topic {
            if seen == frame_index {
                depth_msg = Some(message.data.into_owned());
            }
            seen += 1;
        } else if Some(topic) == colour_topic.as_ref() {
            if colour_msg.as_ref().is_none_or(|(g, _)| gap < *g) {
                colour_msg = Some((gap, message.data.into_owned()));
            }
        } else if Some(topic) == info_topic.as_ref()
            && info_msg.as_ref().is_none_or(|(g, _)| gap < *g)
        {
            info_msg = Some((gap, message.data.into_owned()));
        }
    }
    let depth_data = depth_msg.expect("the frame index was counted on the same file");
    let field = format!("{depth_topic}[{frame_index}]");
    let schema_of = |topic: &str| {
        all.iter()
            .find(|t| t.name == topic)
            .map_or(IMAGE_SCHEMA, |t| t.schema.as_str())
    };
    let (depth, frame_id) =
        decode_depth(schema_of(&depth_topic), &depth_data).map_err(|e| bad(path, &field, e))?;
    let (width, height) = depth.dimensions();

    let (mut undistorted, mut distortion_left) = (None, None);
    let (camera, intrinsics_found) = match &info_msg {
        Some((_, data)) => {
            let info_field = info_topic.clone().unwrap_or_default();
            let info: CameraInfoMsg = decode_cdr(data)
                .map_err(|e| bad(path, &info_field, format!("bad CameraInfo message: {e}")))?;
            if info.width != width || info.height != height {
                return Err(bad(
                    path,
                    &info_field,
                    format!(
                        "camera info is for {} x {} images, the depth is {width} x {height}",
                        info.width, info.height
                    ),
                ));
            }
            match Distortion::new(&info.distortion_model, &info.d) {
                Ok(lens) => undistorted = lens,
                Err(e @ LensError::UnknownModel(_)) => distortion_left = Some(e.to_string()),
                Err(e) => return Err(bad(path, &format!("{info_field}.d"), e.to_string())),
            }
            let (fx, fy) = (info.k[0], info.k[4]);
            if !(fx > 0.0 && fy > 0.0) {
                return Err(bad(
                    path,
                    &info_field,
                    "camera info has no focal length (k)",
                ));
            }
            (
                camera_with(
                    width,
                    height,
                    Intrinsics {
                        fx,
                        fy,
                        cx: info.k[2],
                        cy: info.k[5],
                    },
                ),
                true,
            )
        }
        None => (Camera::default_for(&Shelf::default(), width, height), false),
    };
    let colour = match &colour_msg {
        Some((_, data)) => {
            let cfield = colour_topic.clone().unwrap_or_default();
            Some(decode_colour(schema_of(&cfield), data).map_err(|e| bad(path, &cfield, e))?)
        }
        None => None,
    };
    let (depth, colour) = match &undistorted {
        Some(lens) => lens.undistort_frame(&depth, colour, &camera.intrinsics),
        None => (depth, colour),
    };
    Ok(BagFrame {
        depth,
        camera,
        intrinsics_found,
        colour,
        depth_topic,
        colour_topic: colour_topic.filter(|_| colour_msg.is_some()),
        info_topic: info_topic.filter(|_| info_msg.is_some()),
        frame_index,
        log_time_ns,
        frame_id,
        undistorted,
        distortion_left,
    })
}

/// A depth message of either schema: the depth and the frame it was taken in.
fn decode_depth(schema: &str, data: &[u8]) -> Result<(DepthImage, String), String> {
    if schema == COMPRESSED_IMAGE_SCHEMA {
        let msg: CompressedImageMsg =
            decode_cdr(data).map_err(|e| format!("bad CompressedImage message: {e}"))?;
        return Ok((depth_from_compressed(&msg)?, msg.header.frame_id));
    }
    let image: ImageMsg = decode_cdr(data).map_err(|e| format!("bad Image message: {e}"))?;
    Ok((depth_from_message(&image)?, image.header.frame_id))
}

fn decode_colour(schema: &str, data: &[u8]) -> Result<RgbImage, String> {
    if schema == COMPRESSED_IMAGE_SCHEMA {
        let msg: CompressedImageMsg =
            decode_cdr(data).map_err(|e| format!("bad CompressedImage message: {e}"))?;
        let image = image::load_from_memory(&msg.data)
            .map_err(|e| format!("'{}' image does not decode: {e}", msg.format))?;
        return Ok(image.to_rgb8());
    }
    let msg: ImageMsg = decode_cdr(data).map_err(|e| format!("bad Image message: {e}"))?;
    colour_from_message(&msg)
}

/// The `compressedDepth` transport's header before the PNG: the compression (0 inverse depth,
/// 1 PNG, 2 RVL) and the two quantisation parameters of inverse depth.
const COMPRESSED_DEPTH_HEADER: usize = 12;

/// A `compressedDepth` message: 16UC1 depth as a 16-bit PNG in millimetres, or 32FC1 depth
/// quantised as inverse depth into one (z = a / (v - b), 0 = no return).
fn depth_from_compressed(msg: &CompressedImageMsg) -> Result<DepthImage, String> {
    if !msg.format.contains("compressedDepth") {
        return Err(format!(
            "a compressed depth image must be in the compressedDepth transport, this one is '{}'",
            msg.format
        ));
    }
    let encoding = msg.format.split(';').next().unwrap_or("").trim();
    if msg.data.len() < COMPRESSED_DEPTH_HEADER {
        return Err("compressedDepth message shorter than its header".into());
    }
    let (header, png) = msg.data.split_at(COMPRESSED_DEPTH_HEADER);
    let word = |k: usize| [header[k], header[k + 1], header[k + 2], header[k + 3]];
    let compression = i32::from_le_bytes(word(0));
    let (a, b) = (f32::from_le_bytes(word(4)), f32::from_le_bytes(word(8)));
    if compression == 2 {
        return Err("compressedDepth in RVL is not read; record it as PNG".into());
    }
    let image = image::load_from_memory_with_format(png, image::ImageFormat::Png)
        .map_err(|e| format!("compressedDepth PNG does not decode: {e}"))?;
    let image::DynamicImage::ImageLuma16(values) = image else {
        return Err("compressedDepth PNG is not one 16-bit grey channel".into());
    };
    let (w, h) = values.dimensions();
    let depth: Vec<f32> = match encoding {
        "16UC1" | "mono16" => values.iter().map(|&v| f32::from(v) / 1000.0).collect(),
        "32FC1" => values
            .iter()
            .map(|&v| {
                let z = a / (f32::from(v) - b);
                if v != 0 && z.is_finite() && z > 0.0 {
                    z
                } else {
                    0.0
                }
            })
            .collect(),
        other => {
            return Err(format!(
                "compressedDepth images must be 16UC1 (mm) or 32FC1 (m), this one is '{other}'"
            ));
        }
    };
    depth_image(w, h, depth)
}

/// A depth image of decoded values, refused when no pixel has a return.
fn depth_image(width: u32, height: u32, values: Vec<f32>) -> Result<DepthImage, String> {
    if !values.iter().any(|&z| z > 0.0) {
        return Err("no pixel has a depth (the image is empty)".into());
    }
    Ok(DepthImage::from_raw(width, height, values).expect("one value a pixel"))
}

/// A camera with the given intrinsics in the default set-up's pose.
fn camera_with(width: u32, height: u32, intrinsics: Intrinsics) -> Camera {
    let reference = Camera::default_for(&Shelf::default(), width, height);
    Camera {
        width,
        height,
        intrinsics,
        pose: Isometry3::from_parts(reference.pose.translation, default_rotation()),
    }
}

fn rows(msg: &ImageMsg, bytes_per_pixel: usize) -> Result<Vec<&[u8]>, String> {
    let (w, h) = (msg.width as usize, msg.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("image is {w} x {h}"));
    }
    let step = msg.step as usize;
    if step < w * bytes_per_pixel {
        return Err(format!(
            "row step {step} is shorter than {w} pixels of {bytes_per_pixel} bytes"
        ));
    }
    if msg.data.len() < step * (h - 1) + w * bytes_per_pixel {
        return Err(format!(
            "data holds {} bytes, {h} rows of step {step} need {}",
            msg.data.len(),
            step * h
        ));
    }
    Ok((0..h)
        .map(|r| &msg.data[r * step..r * step + w * bytes_per_pixel])
        .collect())
}

fn depth_from_message(msg: &ImageMsg) -> Result<DepthImage, String> {
    let big = msg.is_bigendian != 0;
    let values: Vec<f32> = match msg.encoding.as_str() {
        "16UC1" | "mono16" => rows(msg, 2)?
            .into_iter()
            .flat_map(|row| row.chunks_exact(2))
            .map(|b| {
                let v = if big {
                    u16::from_be_bytes([b[0], b[1]])
                } else {
                    u16::from_le_bytes([b[0], b[1]])
                };
                f32::from(v) / 1000.0
            })
            .collect(),
        "32FC1" => rows(msg, 4)?
            .into_iter()
            .flat_map(|row| row.chunks_exact(4))
            .map(|b| {
                let b = [b[0], b[1], b[2], b[3]];
                let v = if big {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                };
                if v.is_finite() && v > 0.0 { v } else { 0.0 }
            })
            .collect(),
        other => {
            return Err(format!(
                "depth images must be 16UC1 (mm) or 32FC1 (m), this one is {other}"
            ));
        }
    };
    depth_image(msg.width, msg.height, values)
}

fn colour_from_message(msg: &ImageMsg) -> Result<RgbImage, String> {
    let swap = match msg.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        other => {
            return Err(format!(
                "colour images must be rgb8 or bgr8, this one is {other}"
            ));
        }
    };
    let data: Vec<u8> = rows(msg, 3)?
        .into_iter()
        .flat_map(|row| row.chunks_exact(3))
        .flat_map(|p| {
            if swap {
                [p[2], p[1], p[0]]
            } else {
                [p[0], p[1], p[2]]
            }
        })
        .collect();
    Ok(RgbImage::from_raw(msg.width, msg.height, data).expect("sizes checked"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;
    use std::sync::Arc;

    /// A CDR writer just big enough for the two messages, so the reader is tested against bytes
    /// laid out by hand rather than by the decoder's own serializer.
    struct Cdr(Vec<u8>);

    impl Cdr {
        fn new() -> Self {
            Cdr(vec![0x00, 0x01, 0x00, 0x00])
        }
        fn align(&mut self, n: usize) {
            while !(self.0.len() - 4).is_multiple_of(n) {
                self.0.push(0);
            }
        }
        fn u32(&mut self, v: u32) -> &mut Self {
            self.align(4);
            self.0.extend_from_slice(&v.to_le_bytes());
            self
        }
        fn i32(&mut self, v: i32) -> &mut Self {
            self.align(4);
            self.0.extend_from_slice(&v.to_le_bytes());
            self
        }
        fn f64(&mut self, v: f64) -> &mut Self {
            self.align(8);
            self.0.extend_from_slice(&v.to_le_bytes());
            self
        }
        fn string(&mut self, s: &str) -> &mut Self {
            self.u32(s.len() as u32 + 1);
            self.0.extend_from_slice(s.as_bytes());
            self.0.push(0);
            self
        }
        fn bytes(&mut self, b: &[u8]) -> &mut Self {
            self.u32(b.len() as u32);
            self.0.extend_from_slice(b);
            self
        }
        fn u8(&mut self, v: u8) -> &mut Self {
            self.0.push(v);
            self
        }
    }

    fn image_msg(w: u32, h: u32, encoding: &str, data: &[u8], bpp: u32) -> Vec<u8> {
        let mut c = Cdr::new();
        c.i32(1)
            .u32(2)
            .string("camera")
            .u32(h)
            .u32(w)
            .string(encoding)
            .u8(0)
            .u32(w * bpp);
        c.bytes(data);
        c.0
    }

    fn info_msg(w: u32, h: u32, k: [f64; 9]) -> Vec<u8> {
        info_msg_with(w, h, k, &[])
    }

    fn info_msg_with(w: u32, h: u32, k: [f64; 9], d: &[f64]) -> Vec<u8> {
        let mut c = Cdr::new();
        c.i32(1)
            .u32(2)
            .string("camera")
            .u32(h)
            .u32(w)
            .string("plumb_bob");
        c.u32(d.len() as u32);
        for &v in d {
            c.f64(v);
        }
        for v in k {
            c.f64(v);
        }
        for _ in 0..21 {
            c.f64(0.0);
        }
        c.u32(1).u32(1);
        c.u32(0).u32(0).u32(0).u32(0).u8(0);
        c.0
    }

    fn write_bag(path: &Path, messages: &[(&str, &str, u64, Vec<u8>)]) {
        let mut writer = mcap::Writer::new(std::fs::File::create(path).unwrap()).unwrap();
        let mut schemas: BTreeMap<String, Arc<mcap::Schema>> = BTreeMap::new();
        let mut channels: BTreeMap<String, Arc<mcap::Channel>> = BTreeMap::new();
        for (seq, (topic, schema, time, data)) in messages.iter().enumerate() {
            let next_schema = schemas.len() as u16 + 1;
            let schema = schemas
                .entry(schema.to_string())
                .or_insert_with(|| {
                    Arc::new(mcap::Schema {
                        id: next_schema,
                        name: schema.to_string(),
                        encoding: "ros2msg".into(),
                        data: Cow::Borrowed(b""),
                    })
                })
                .clone();
            let next_channel = channels.len() as u16 + 1;
            let channel = channels
                .entry(topic.to_string())
                .or_insert_with(|| {
                    Arc::new(mcap::Channel {
                        id: next_channel,
                        topic: topic.to_string(),
                        message_encoding: "cdr".into(),
                        metadata: Default::default(),
                        schema: Some(schema),
                    })
                })
                .clone();
            writer
                .write(&mcap::Message {
                    channel,
                    sequence: seq as u32,
                    log_time: *time,
                    publish_time: *time,
                    data: Cow::Owned(data.clone()),
                })
                .unwrap();
        }
        writer.finish().unwrap();
    }

    #[test]
    fn depth_colour_and_intrinsics_come_out_of_a_recording() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cell.mcap");
        let depth0: Vec<u8> = [500u16, 0, 700, 800]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let depth1: Vec<u8> = [600u16; 4].iter().flat_map(|v| v.to_le_bytes()).collect();
        let bgr = [1u8, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12];
        let k = [300.0, 0.0, 1.0, 0.0, 310.0, 0.5, 0.0, 0.0, 1.0];
        write_bag(
            &path,
            &[
                (
                    "/cam/depth/camera_info",
                    CAMERA_INFO_SCHEMA,
                    10,
                    info_msg(2, 2, k),
                ),
                (
                    "/cam/depth/image_raw",
                    IMAGE_SCHEMA,
                    10,
                    image_msg(2, 2, "16UC1", &depth0, 2),
                ),
                (
                    "/cam/color/image_raw",
                    IMAGE_SCHEMA,
                    11,
                    image_msg(2, 2, "bgr8", &bgr, 3),
                ),
                (
                    "/cam/depth/image_raw",
                    IMAGE_SCHEMA,
                    20,
                    image_msg(2, 2, "16UC1", &depth1, 2),
                ),
            ],
        );
        let frame = read_frame(&path, &BagSelection::default()).unwrap();
        assert_eq!(frame.depth_topic, "/cam/depth/image_raw");
        assert_eq!(frame.colour_topic.as_deref(), Some("/cam/color/image_raw"));
        assert!(frame.intrinsics_found);
        assert_eq!(frame.camera.intrinsics.fx, 300.0);
        assert_eq!(frame.camera.intrinsics.cy, 0.5);
        assert_eq!(frame.depth.as_raw(), &vec![0.5, 0.0, 0.7, 0.8]);
        assert_eq!(frame.colour.unwrap().get_pixel(0, 0).0, [3, 2, 1]);
        let second = read_frame(
            &path,
            &BagSelection {
                time_ns: Some(19),
                ..BagSelection::default()
            },
        )
        .unwrap();
        assert_eq!(second.frame_index, 1);
        assert_eq!(second.depth.get_pixel(0, 0).0[0], 0.6);
        let err = read_frame(
            &path,
            &BagSelection {
                frame: Some(5),
                ..BagSelection::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("cell.mcap: frame:") && err.contains("2 messages"),
            "{err}"
        );
    }

    #[test]
    fn recordings_without_depth_or_truncated_say_so() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("colour-only.mcap");
        let rgb = [0u8; 12];
        write_bag(
            &path,
            &[(
                "/cam/color/image_raw",
                IMAGE_SCHEMA,
                1,
                image_msg(2, 2, "rgb8", &rgb, 3),
            )],
        );
        let err = read_frame(&path, &BagSelection::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("colour-only.mcap: topic: no depth images"),
            "{err}"
        );
        assert!(
            err.contains("/cam/color/image_raw (sensor_msgs/msg/Image, rgb8)"),
            "{err}"
        );

        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_frame(&cut, &BagSelection::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("cut.mcap"), "{err}");

        let short = dir.path().join("short-data.mcap");
        write_bag(
            &short,
            &[(
                "/d",
                IMAGE_SCHEMA,
                1,
                image_msg(4, 4, "16UC1", &[1, 2, 3], 2),
            )],
        );
        let err = read_frame(&short, &BagSelection::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("short-data.mcap"), "{err}");
    }

    /// Two cameras in one recording, each with depth, colour and camera info.
    fn two_camera_bag(path: &Path) {
        let depth = |v: u16| -> Vec<u8> { [v; 4].iter().flat_map(|d| d.to_le_bytes()).collect() };
        let k = [300.0, 0.0, 1.0, 0.0, 300.0, 1.0, 0.0, 0.0, 1.0];
        write_bag(
            path,
            &[
                (
                    "/a/depth/camera_info",
                    CAMERA_INFO_SCHEMA,
                    1,
                    info_msg(2, 2, k),
                ),
                (
                    "/b/depth/camera_info",
                    CAMERA_INFO_SCHEMA,
                    1,
                    info_msg(2, 2, k),
                ),
                (
                    "/a/depth/image_raw",
                    IMAGE_SCHEMA,
                    1,
                    image_msg(2, 2, "16UC1", &depth(500), 2),
                ),
                (
                    "/b/depth/image_raw",
                    IMAGE_SCHEMA,
                    1,
                    image_msg(2, 2, "16UC1", &depth(900), 2),
                ),
                (
                    "/a/color/image_raw",
                    IMAGE_SCHEMA,
                    1,
                    image_msg(2, 2, "rgb8", &[10; 12], 3),
                ),
                (
                    "/b/color/image_raw",
                    IMAGE_SCHEMA,
                    1,
                    image_msg(2, 2, "rgb8", &[200; 12], 3),
                ),
            ],
        );
    }

    #[test]
    fn topics_chosen_by_name_are_the_ones_read_and_a_missing_one_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.mcap");
        two_camera_bag(&path);
        let err = read_frame(&path, &BagSelection::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("two.mcap: topic: several depth topics; choose one with --topic"),
            "{err}"
        );
        let chosen = |depth: &str, colour: Option<&str>| {
            read_frame(
                &path,
                &BagSelection {
                    depth_topic: Some(depth.into()),
                    colour_topic: colour.map(String::from),
                    ..BagSelection::default()
                },
            )
        };
        let b = chosen("/b/depth/image_raw", Some("/b/color/image_raw")).unwrap();
        assert_eq!(b.depth.get_pixel(0, 0).0[0], 0.9);
        assert_eq!(b.colour.unwrap().get_pixel(0, 0).0, [200, 200, 200]);
        let a = chosen("/a/depth/image_raw", Some("/a/color/image_raw")).unwrap();
        assert_eq!(a.depth.get_pixel(0, 0).0[0], 0.5);
        assert_eq!(a.colour.unwrap().get_pixel(0, 0).0, [10, 10, 10]);
        // Without a colour topic named, two colour topics leave the frame in depth alone.
        let depth_only = chosen("/a/depth/image_raw", None).unwrap();
        assert!(depth_only.colour.is_none() && depth_only.colour_topic.is_none());
        let err = chosen("/a/depth/image_raw", Some("/nope"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("two.mcap: topic: no topic '/nope'"), "{err}");
        let err = chosen("/nope", None).unwrap_err().to_string();
        assert!(err.contains("no topic '/nope'"), "{err}");
        let err = chosen("/a/depth/camera_info", None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("carries sensor_msgs/msg/CameraInfo"), "{err}");
    }

    fn compressed_msg(format: &str, data: &[u8]) -> Vec<u8> {
        let mut c = Cdr::new();
        c.i32(1).u32(2).string("camera").string(format);
        c.bytes(data);
        c.0
    }

    fn png16(w: u32, h: u32, values: &[u16]) -> Vec<u8> {
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, values.to_vec())
            .unwrap();
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png).unwrap();
        out.into_inner()
    }

    /// The `compressedDepth` header: compression (1 = PNG) and inverse-depth quantisation.
    fn depth_header(compression: i32, a: f32, b: f32) -> Vec<u8> {
        [compression.to_le_bytes(), a.to_le_bytes(), b.to_le_bytes()].concat()
    }

    #[test]
    fn compressed_colour_and_depth_transports_are_read_as_recorders_write_them() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cell.mcap");
        let mm = [500u16, 0, 700, 800, 650, 655];
        let depth = [depth_header(1, 0.0, 0.0), png16(3, 2, &mm)].concat();
        let mut jpeg = std::io::Cursor::new(Vec::new());
        RgbImage::from_pixel(3, 2, image::Rgb([200, 40, 40]))
            .write_to(&mut jpeg, image::ImageFormat::Jpeg)
            .unwrap();
        let k = [300.0, 0.0, 1.0, 0.0, 310.0, 0.5, 0.0, 0.0, 1.0];
        write_bag(
            &path,
            &[
                (
                    "/cam/depth/camera_info",
                    CAMERA_INFO_SCHEMA,
                    10,
                    info_msg_with(3, 2, k, &[0.1, -0.02, 0.0, 0.0, 0.001]),
                ),
                (
                    "/cam/depth/image_raw/compressedDepth",
                    COMPRESSED_IMAGE_SCHEMA,
                    10,
                    compressed_msg("16UC1; compressedDepth png", &depth),
                ),
                (
                    "/cam/color/image_raw/compressed",
                    COMPRESSED_IMAGE_SCHEMA,
                    11,
                    compressed_msg("bgr8; jpeg compressed bgr8", &jpeg.into_inner()),
                ),
            ],
        );
        let frame = read_frame(&path, &BagSelection::default()).unwrap();
        assert_eq!(frame.depth_topic, "/cam/depth/image_raw/compressedDepth");
        let got: Vec<f32> = frame.depth.as_raw().clone();
        assert_eq!(got, [0.5, 0.0, 0.7, 0.8, 0.65, 0.655]);
        assert!(frame.intrinsics_found);
        // The lens's distortion is taken out (too little to move a pixel of this tiny image).
        assert_eq!(
            frame.undistorted.map(|d| d.name()),
            Some("plumb_bob"),
            "the distortion is corrected"
        );
        assert_eq!(frame.distortion_left, None);
        let colour = frame.colour.expect("the JPEG colour topic is read");
        assert_eq!(colour.dimensions(), (3, 2));
        let p = colour.get_pixel(1, 1).0;
        assert!(p[0] > 150 && p[1] < 90, "{p:?}");

        // 32FC1 depth travels as quantised inverse depth: z = a / (v - b), 0 for no return.
        let (a, b) = (1000.0f32, -10.0f32);
        let inverse: Vec<u16> = [0.5f32, 0.0, 0.8]
            .iter()
            .map(|&z| {
                if z > 0.0 {
                    (a / z + b).round() as u16
                } else {
                    0
                }
            })
            .collect();
        let data = [depth_header(0, a, b), png16(3, 1, &inverse)].concat();
        write_bag(
            &path,
            &[(
                "/cam/depth/compressedDepth",
                COMPRESSED_IMAGE_SCHEMA,
                10,
                compressed_msg("32FC1; compressedDepth png", &data),
            )],
        );
        let frame = read_frame(&path, &BagSelection::default()).unwrap();
        let z = frame.depth.as_raw();
        assert!(
            (z[0] - 0.5).abs() < 0.001 && z[1] == 0.0 && (z[2] - 0.8).abs() < 0.001,
            "{z:?}"
        );

        // RVL is refused by name, on the topic and frame it was asked for.
        write_bag(
            &path,
            &[(
                "/cam/depth/compressedDepth",
                COMPRESSED_IMAGE_SCHEMA,
                10,
                compressed_msg("16UC1; compressedDepth rvl", &depth_header(2, 0.0, 0.0)),
            )],
        );
        let err = read_frame(&path, &BagSelection::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("cell.mcap") && err.contains("compressedDepth[0]") && err.contains("RVL"),
            "{err}"
        );
    }

    mod hostile {
        use super::*;
        use proptest::prelude::*;

        fn valid(dir: &Path) -> Vec<u8> {
            let path = dir.join("valid.mcap");
            two_camera_bag(&path);
            std::fs::read(path).unwrap()
        }

        fn read(dir: &Path, bytes: &[u8]) -> Result<BagFrame, ImportError> {
            let path = dir.join("cell.mcap");
            std::fs::write(&path, bytes).unwrap();
            read_frame(
                &path,
                &BagSelection {
                    depth_topic: Some("/a/depth/image_raw".into()),
                    ..BagSelection::default()
                },
            )
        }

        /// One record in MCAP's framing: opcode, little-endian length, body.
        fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
            let mut out = vec![opcode];
            out.extend_from_slice(&(body.len() as u64).to_le_bytes());
            out.extend_from_slice(body);
            out
        }

        fn string(s: &str) -> Vec<u8> {
            let mut out = (s.len() as u32).to_le_bytes().to_vec();
            out.extend_from_slice(s.as_bytes());
            out
        }

        #[test]
        fn a_compressed_record_claiming_petabytes_is_an_error_not_an_abort() {
            // Inside the chunk a message record says it is 2^57 bytes long; reading that length
            // without a limit reserved the whole of it and aborted the process.
            let mut inner = vec![0x05];
            inner.extend_from_slice(&(1u64 << 57).to_le_bytes());
            inner.extend_from_slice(&[0; 16]);
            let compressed = zstd::bulk::compress(&inner, 3).unwrap();
            let mut chunk = Vec::new();
            chunk.extend_from_slice(&0u64.to_le_bytes());
            chunk.extend_from_slice(&1u64.to_le_bytes());
            chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
            chunk.extend_from_slice(&0u32.to_le_bytes());
            chunk.extend_from_slice(&string("zstd"));
            chunk.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
            chunk.extend_from_slice(&compressed);
            let mut bytes = mcap::MAGIC.to_vec();
            bytes.extend(record(
                0x01,
                &[string("ros2"), string("cairn test")].concat(),
            ));
            bytes.extend(record(0x06, &chunk));
            bytes.extend(record(0x0F, &0u32.to_le_bytes()));
            bytes.extend(record(0x02, &[0u8; 20]));
            bytes.extend_from_slice(mcap::MAGIC);

            let dir = tempfile::tempdir().unwrap();
            let err = read(dir.path(), &bytes).unwrap_err().to_string();
            assert!(err.contains("cell.mcap"), "{err}");
        }

        proptest! {
            #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

            #[test]
            fn random_bytes_are_an_error_naming_the_file(
                bytes in proptest::collection::vec(any::<u8>(), 0..4096),
                magic in any::<bool>(),
            ) {
                let dir = tempfile::tempdir().unwrap();
                let mut content = if magic { mcap::MAGIC.to_vec() } else { Vec::new() };
                content.extend_from_slice(&bytes);
                let err = read(dir.path(), &content).unwrap_err().to_string();
                prop_assert!(err.contains("cell.mcap"), "{}", err);
            }

            #[test]
            fn a_cut_recording_is_an_error_naming_the_file(cut in 0.0f64..1.0) {
                let dir = tempfile::tempdir().unwrap();
                let full = valid(dir.path());
                let end = (cut * full.len() as f64) as usize;
                // The footer's magic is the last 8 bytes: a cut anywhere before loses it.
                let err = read(dir.path(), &full[..end.min(full.len() - 1)]).unwrap_err().to_string();
                prop_assert!(err.contains("cell.mcap"), "{}", err);
            }

            #[test]
            fn a_recording_with_bytes_changed_never_panics(
                at in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..8),
            ) {
                let dir = tempfile::tempdir().unwrap();
                let mut bytes = valid(dir.path());
                let n = bytes.len();
                for (where_, value) in at {
                    bytes[((where_ * n as f64) as usize).min(n - 1)] = value;
                }
                if let Err(e) = read(dir.path(), &bytes) {
                    prop_assert!(e.to_string().contains("cell.mcap"), "{}", e);
                }
            }
        }
    }
}
