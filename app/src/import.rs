//! `cairn import`, `cairn eval-segmentation` and `cairn bench import`: recorded frames in,
//! scene folders out, and how well and how fast that goes.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use cairn_core::perception::bag::{self, BagSelection};
use cairn_core::perception::cloud::{self, Bounds};
use cairn_core::perception::cluster::euclidean_clusters;
use cairn_core::perception::depth::{self, CameraFile, DepthScale};
use cairn_core::perception::evaluate::{
    Tally, as_imported, evaluation_scene_seed, match_returned, score_scene,
};
use cairn_core::perception::plane::{RansacParams, ransac_plane};
use cairn_core::perception::{Frame, Method, SegmentParams, scene_from_frame};
use cairn_core::render::{Packaging, Sensor};
use cairn_core::scene::{self, ArrangementClass, Camera, Shelf};
use cairn_core::synth::{self, Arrangement, BuildOptions, GenerateOptions};
use clap::Args;
use nalgebra::Point3;
use rayon::prelude::*;
use serde_json::json;

use crate::progress;

#[derive(Args, Clone)]
pub struct FrameArgs {
    /// A depth image (16-bit PNG, 8-bit grey PNG/JPEG, 32-bit float TIFF) or an MCAP recording.
    file: PathBuf,
    /// Camera intrinsics JSON (see docs/import.md); without it the default set-up's field of
    /// view is assumed, with a warning. With a recording it gives the pose and the shelf.
    #[arg(long)]
    intrinsics: Option<PathBuf>,
    /// Millimetres per unit of a 16-bit depth image.
    #[arg(long, default_value_t = 1.0, value_parser = crate::args::depth_scale)]
    scale: f64,
    /// 8-bit depth: the distance (mm) that 255 stands for.
    #[arg(long, value_parser = crate::args::millimetres)]
    near: Option<f64>,
    /// 8-bit depth: the distance (mm) that 1 stands for.
    #[arg(long, value_parser = crate::args::millimetres)]
    far: Option<f64>,
    /// 8-bit depth: 255 is far and 1 near.
    #[arg(long)]
    invert: bool,
    /// A colour image to go with a depth image: registered to it, or moved into its frame with
    /// the extrinsics of the intrinsics JSON's `colour` entry.
    #[arg(long)]
    colour: Option<PathBuf>,
    /// MCAP: the depth topic (found automatically when there is one 16UC1/32FC1 image topic).
    #[arg(long)]
    topic: Option<String>,
    /// MCAP: the colour topic (found automatically when there is one rgb8/bgr8 image topic).
    #[arg(long)]
    colour_topic: Option<String>,
    /// MCAP: the index of the depth message to import.
    #[arg(long, conflicts_with = "time")]
    frame: Option<usize>,
    /// MCAP: import the depth message logged nearest this time (ns).
    #[arg(long)]
    time: Option<u64>,
    /// How objects are found: region-growing (paper 000 IV-B), euclidean (paper 003) or learned
    /// (the segmentation network, docs/import.md).
    #[arg(long, default_value = "region-growing")]
    method: Method,
    /// A segmentation parameter, NAME=VALUE (docs/import.md; lengths in mm, angles in
    /// degrees), repeatable: --set smoothness=15 --set min_patch=200.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

#[derive(Args)]
pub struct ImportArgs {
    #[command(flatten)]
    frame: FrameArgs,
    /// Scene folder to write.
    #[arg(long)]
    out: PathBuf,
    /// Print one JSON document describing what was found.
    #[arg(long)]
    json: bool,
}

fn is_mcap(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Reads the frame a command line names, with the warnings worth telling the user.
pub fn read_frame(args: &FrameArgs) -> Result<(Frame, Vec<String>)> {
    let mut warnings = Vec::new();
    let setup = args
        .intrinsics
        .as_deref()
        .map(CameraFile::load)
        .transpose()?
        .map(|f| (f.setup(), f));
    let mut source = BTreeMap::new();
    source.insert("source".to_string(), json!(args.file.display().to_string()));
    if is_mcap(&args.file) {
        let selection = BagSelection {
            depth_topic: args.topic.clone(),
            colour_topic: args.colour_topic.clone(),
            frame: args.frame,
            time_ns: args.time,
        };
        let found = bag::read_frame(&args.file, &selection)?;
        let mut camera = found.camera;
        let mut shelf = None;
        if let Some((setup, file)) = &setup {
            // The recording's intrinsics win; the JSON places the camera and sizes the shelf.
            camera.pose = setup.camera.pose;
            shelf = file.shelf.is_some().then_some(setup.shelf);
        }
        if !found.intrinsics_found {
            match &setup {
                Some((s, _)) if (s.camera.width, s.camera.height) == (camera.width, camera.height) => {
                    camera.intrinsics = s.camera.intrinsics;
                }
                _ => warnings.push(format!(
                    "{}: no sensor_msgs/msg/CameraInfo beside {}; assuming the default field of view",
                    args.file.display(),
                    found.depth_topic
                )),
            }
        }
        if let Some(why) = &found.distortion_left {
            warnings.push(format!(
                "{}: {why}; the lens distortion is not corrected",
                args.file.display()
            ));
        }
        if let Some(lens) = &found.undistorted {
            source.insert("undistorted".into(), json!(lens.name()));
        }
        source.insert("depth_topic".into(), json!(found.depth_topic));
        source.insert("frame".into(), json!(found.frame_index));
        source.insert("log_time_ns".into(), json!(found.log_time_ns));
        if let Some(t) = &found.colour_topic {
            source.insert("colour_topic".into(), json!(t));
        }
        if let Some(t) = &found.info_topic {
            source.insert("camera_info_topic".into(), json!(t));
        }
        let frame = Frame {
            depth: found.depth,
            camera,
            shelf,
            range_limit: None,
            rgb: found.colour.filter(|c| {
                let same = c.width() == camera.width && c.height() == camera.height;
                if !same {
                    warnings.push(format!(
                        "{}: the colour image is {} x {}, the depth {} x {}; colour left out",
                        args.file.display(),
                        c.width(),
                        c.height(),
                        camera.width,
                        camera.height
                    ));
                }
                same
            }),
            source,
        };
        return Ok((frame, warnings));
    }
    if args.topic.is_some() || args.frame.is_some() || args.time.is_some() {
        bail!(
            "{}: --topic, --frame and --time apply to MCAP recordings only",
            args.file.display()
        );
    }
    let scale = DepthScale {
        mm_per_unit: args.scale,
        near_mm: args.near,
        far_mm: args.far,
        invert: args.invert,
    };
    let (depth, range_limit) = depth::read_depth_and_range(&args.file, &scale)?;
    let (camera, shelf, colour_camera) = match &setup {
        Some((s, file)) => {
            if (file.width, file.height) != depth.dimensions() {
                bail!(
                    "{}: width: the intrinsics are for {} x {} images, {} is {} x {}",
                    args.intrinsics.as_ref().expect("loaded").display(),
                    file.width,
                    file.height,
                    args.file.display(),
                    depth.width(),
                    depth.height()
                );
            }
            (s.camera, file.shelf.is_some().then_some(s.shelf), s.colour)
        }
        None => {
            warnings.push(format!(
                "{}: no --intrinsics; assuming the default camera set-up and field of view",
                args.file.display()
            ));
            (
                Camera::default_for(&Shelf::default(), depth.width(), depth.height()),
                None,
                None,
            )
        }
    };
    let lens = match (&setup, &args.intrinsics) {
        (Some((_, file)), Some(path)) => file.lens(path)?,
        _ => None,
    };
    let colour = match &args.colour {
        None => None,
        Some(path) => Some((path, depth::read_colour(path)?)),
    };
    let (depth, colour) = match &lens {
        None => (depth, colour),
        Some(lens) => {
            source.insert("undistorted".into(), json!(lens.name()));
            let k = &camera.intrinsics;
            match colour {
                // A colour image taken by its own camera (`colour` in the intrinsics) is not
                // seen through the depth camera's lens.
                Some((path, c)) if colour_camera.is_none() => {
                    let (depth, c) = lens.undistort_frame(&depth, Some(c), k);
                    (depth, c.map(|c| (path, c)))
                }
                other => (lens.undistort_frame(&depth, None, k).0, other),
            }
        }
    };
    let rgb = match colour {
        None => None,
        Some((path, colour)) => match colour_camera {
            Some(cc) => Some(depth::register_colour(&depth, &camera, &colour, &cc)),
            None if colour.dimensions() == depth.dimensions() => Some(colour),
            None => bail!(
                "{}: size: the colour image is {} x {} and the depth {} x {}; give the colour \
                     camera in the intrinsics JSON to register it",
                path.display(),
                colour.width(),
                colour.height(),
                depth.width(),
                depth.height()
            ),
        },
    };
    Ok((
        Frame {
            depth,
            camera,
            shelf,
            range_limit,
            rgb,
            source,
        },
        warnings,
    ))
}

fn params_for(method: Method, settings: &[String]) -> Result<SegmentParams> {
    let mut params = SegmentParams {
        method,
        ..SegmentParams::default()
    };
    for setting in settings {
        let (name, value) = setting
            .split_once('=')
            .with_context(|| format!("--set {setting}: expected NAME=VALUE"))?;
        params
            .set(name.trim(), value)
            .map_err(|e| anyhow::anyhow!("--set {setting}: {e}"))?;
    }
    Ok(params)
}

pub fn import(args: &ImportArgs) -> Result<()> {
    let started = Instant::now();
    // A mistyped parameter is reported before any work, and before any warning about the input.
    let params = params_for(args.frame.method, &args.frame.set)?;
    let (frame, warnings) = read_frame(&args.frame)?;
    for w in &warnings {
        tracing::warn!("{w}");
        if !args.json {
            eprintln!("warning: {w}");
        }
    }
    let (scene, seg) = scene_from_frame(frame, &params);
    if scene.objects.is_empty() {
        tracing::warn!("no objects found in {}", args.frame.file.display());
    }
    scene::save(&scene, &args.out)
        .with_context(|| format!("cannot write the scene to {}", args.out.display()))?;
    let elapsed = started.elapsed();
    if args.json {
        let doc = json!({
            "scene": args.out.display().to_string(),
            "width": scene.depth.width(),
            "height": scene.depth.height(),
            "method": params.method.name(),
            "objects": scene.objects.iter().map(|o| json!({
                "id": o.id,
                "bbox": [o.bbox.x, o.bbox.y, o.bbox.width, o.bbox.height],
                "class": o.box3d.map(|b| cairn_core::plan::replenish::classify(&b).name()),
            })).collect::<Vec<_>>(),
            "shelf_planes": seg.planes.iter().map(|p| p.name).collect::<Vec<_>>(),
            "shelf": scene.metadata.get("shelf"),
            "warnings": warnings,
            "ms": elapsed.as_secs_f64() * 1000.0,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{}: {} objects ({} ms)",
            args.out.display(),
            scene.objects.len(),
            elapsed.as_millis()
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct EvalSegmentationArgs {
    /// Generated scenes to score.
    #[arg(long, default_value_t = 100, value_parser = crate::args::count())]
    scenes: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value = "region-growing")]
    method: Method,
    /// A segmentation parameter, NAME=VALUE (as for `cairn import`), repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// How the goods look in the colour image: plain (one flat colour each) or printed (bands,
    /// logos and text on every face). Depth is the same either way; this matters only where
    /// segmentation reads colour (`--set colour_jump=...`).
    #[arg(long, default_value = "plain")]
    packaging: Packaging,
    /// The depth camera the scenes are rendered through: ideal, kinect, structured-light or
    /// active-stereo.
    #[arg(long, default_value = "kinect")]
    sensor: Sensor,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
    /// Write the worst scenes here, each as the generated scene (`scene-K`) and as the
    /// segmentation found it (`found-K`), to open side by side in the workbench.
    #[arg(long)]
    save_worst: Option<PathBuf>,
    /// How many of the worst scenes `--save-worst` writes (and the JSON lists).
    #[arg(long, default_value_t = 5)]
    worst: usize,
    /// Score real frames instead: every scene folder under DIR that holds a `frame.json` (how
    /// to import its frame) is imported again and compared with its masks, taken as ground truth.
    #[arg(long, value_name = "DIR")]
    real: Option<PathBuf>,
}

/// How a real evaluation frame is imported: `frame.json` beside the annotated scene, its paths
/// relative to that folder.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameFile {
    depth: PathBuf,
    #[serde(default)]
    colour: Option<PathBuf>,
    #[serde(default)]
    intrinsics: Option<PathBuf>,
    #[serde(default = "one")]
    scale: f64,
    #[serde(default)]
    near: Option<f64>,
    #[serde(default)]
    far: Option<f64>,
    #[serde(default)]
    invert: bool,
}

fn one() -> f64 {
    1.0
}

/// The scene folders under `dir` (itself included) that hold a `frame.json`, sorted.
fn real_frames(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join("frame.json").is_file() {
            found.push(d.clone());
        }
        let entries =
            std::fs::read_dir(&d).with_context(|| format!("cannot read {}", d.display()))?;
        for entry in entries {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
            }
        }
    }
    found.sort();
    Ok(found)
}

fn eval_real(dir: &Path, args: &EvalSegmentationArgs) -> Result<()> {
    let params = params_for(args.method, &args.set)?;
    let folders = real_frames(dir)?;
    if folders.is_empty() {
        bail!(
            "{}: no scene folder with a frame.json under it",
            dir.display()
        );
    }
    let bar = progress::bar(folders.len() as u64, "frames");
    let scored: Vec<Result<serde_json::Value>> = folders
        .par_iter()
        .map(|folder| {
            let frame_path = folder.join("frame.json");
            let text = std::fs::read_to_string(&frame_path)
                .with_context(|| format!("cannot read {}", frame_path.display()))?;
            let de = &mut serde_json::Deserializer::from_str(&text);
            let file: FrameFile = serde_path_to_error::deserialize(de).map_err(|e| {
                anyhow::anyhow!("{}: {}: {}", frame_path.display(), e.path(), e.inner())
            })?;
            let args = FrameArgs {
                file: folder.join(&file.depth),
                intrinsics: file.intrinsics.map(|p| folder.join(p)),
                scale: file.scale,
                near: file.near,
                far: file.far,
                invert: file.invert,
                colour: file.colour.map(|p| folder.join(p)),
                topic: None,
                colour_topic: None,
                frame: None,
                time: None,
                method: params.method,
                set: Vec::new(),
            };
            let (frame, _) = read_frame(&args)?;
            let truth = scene::load(folder)?;
            let (found, _) = scene_from_frame(frame, &params);
            if truth.masks.dimensions() != found.masks.dimensions() {
                bail!(
                    "{}: masks: the annotation is {:?}, the frame {:?}",
                    folder.display(),
                    truth.masks.dimensions(),
                    found.masks.dimensions()
                );
            }
            let scores = match_returned(&truth.masks, &found.masks, &found.depth);
            bar.inc(1);
            let source = folder
                .strip_prefix(dir)
                .ok()
                .and_then(|p| p.parent())
                .map(|p| p.display().to_string())
                .unwrap_or_default();
            Ok(json!({
                "scene": folder.display().to_string(),
                "source": source,
                "found": scores.predicted,
                "true": scores.matches.len(),
                "mean_iou": scores.mean_iou(),
                "ious": scores.matches.iter().map(|m| m.iou).collect::<Vec<_>>(),
                "joined": scores.joined,
                "split": scores.split,
            }))
        })
        .collect();
    bar.finish_and_clear();
    let per_frame = scored.into_iter().collect::<Result<Vec<_>>>()?;
    let summary = |frames: &[&serde_json::Value]| {
        let right = frames.iter().filter(|f| f["found"] == f["true"]).count();
        let ious: Vec<f64> = frames
            .iter()
            .flat_map(|f| f["ious"].as_array().cloned().unwrap_or_default())
            .filter_map(|v| v.as_f64())
            .collect();
        json!({
            "frames": frames.len(),
            "count_right": right as f64 / frames.len().max(1) as f64,
            "mean_mask_iou": ious.iter().sum::<f64>() / ious.len().max(1) as f64,
            "objects": ious.len(),
        })
    };
    let all: Vec<&serde_json::Value> = per_frame.iter().collect();
    let mut doc = summary(&all);
    let mut sources: BTreeMap<String, Vec<&serde_json::Value>> = BTreeMap::new();
    for f in &per_frame {
        sources
            .entry(f["source"].as_str().unwrap_or("").to_string())
            .or_default()
            .push(f);
    }
    doc["per_source"] = sources
        .iter()
        .map(|(name, frames)| {
            let mut s = summary(frames);
            s["source"] = json!(name);
            s
        })
        .collect();
    doc["method"] = json!(params.method.name());
    doc["per_frame"] = json!(per_frame);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        for f in &per_frame {
            println!(
                "{}: {} found, {} true, mean IoU {:.3}",
                f["scene"].as_str().unwrap_or(""),
                f["found"],
                f["true"],
                f["mean_iou"].as_f64().unwrap_or(0.0)
            );
        }
        println!(
            "{} frames: count right in {:.1} %, mean mask IoU {:.3}",
            doc["frames"],
            doc["count_right"].as_f64().unwrap_or(0.0) * 100.0,
            doc["mean_mask_iou"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}

/// The generated scene `k` of an evaluation: arrangements in the papers' proportions
/// (shelved : stacked : random = 1 : 1 : 3), every fourth one disorganized, 3 to 8 objects,
/// rendered through `sensor`.
fn evaluation_scene(
    seed: u64,
    k: usize,
    packaging: Packaging,
    sensor: Sensor,
) -> Result<scene::Scene> {
    let arrangement = match k % 5 {
        0 => Arrangement::Shelved,
        1 => Arrangement::Stacked,
        _ => Arrangement::Random,
    };
    let scene_seed = evaluation_scene_seed(seed, k as u64);
    let opts = GenerateOptions {
        arrangement,
        objects: 3 + (k * 7 + seed as usize) % 6,
        seed: scene_seed,
        disorganized: arrangement != Arrangement::Random && k % 4 == 3,
        build: BuildOptions {
            sensor: sensor.model(scene_seed),
            packaging,
            ..BuildOptions::default()
        },
    };
    Ok(synth::generate(&opts)?)
}

pub fn eval_segmentation(args: &EvalSegmentationArgs) -> Result<()> {
    if let Some(dir) = &args.real {
        return eval_real(dir, args);
    }
    let params = params_for(args.method, &args.set)?;
    let bar = progress::bar(args.scenes as u64, "scenes");
    let results: Vec<_> = (0..args.scenes)
        .into_par_iter()
        .map(|k| {
            let scene = evaluation_scene(args.seed, k, args.packaging, args.sensor);
            bar.inc(1);
            scene.map(|s| {
                let arrangement = s
                    .metadata
                    .get("arrangement")
                    .and_then(|v| v.as_str())
                    .unwrap_or("")
                    .to_string();
                (arrangement, score_scene(&s, &params))
            })
        })
        .collect();
    bar.finish_and_clear();
    let mut tally = Tally::default();
    for (k, r) in results.into_iter().enumerate() {
        let (arrangement, score) = r?;
        tally.add(k, &arrangement, &score);
    }
    let worst = tally.worst(args.worst);
    if let Some(dir) = &args.save_worst {
        for k in worst.iter().map(|w| w.scene) {
            let scene = evaluation_scene(args.seed, k, args.packaging, args.sensor)?;
            let truth_dir = dir.join(format!("scene-{k}"));
            scene::save(&scene, &truth_dir)
                .with_context(|| format!("cannot write {}", truth_dir.display()))?;
            // The frame that was scored, so that what is saved is what was counted.
            let frame = Frame {
                depth: as_imported(&scene.depth),
                camera: scene.camera,
                shelf: Some(scene.shelf),
                range_limit: None,
                rgb: scene.rgb.clone(),
                source: BTreeMap::from([(
                    "source".to_string(),
                    json!(truth_dir.display().to_string()),
                )]),
            };
            let (found, _) = scene_from_frame(frame, &params);
            let found_dir = dir.join(format!("found-{k}"));
            scene::save(&found, &found_dir)
                .with_context(|| format!("cannot write {}", found_dir.display()))?;
        }
    }
    let all_classes = [
        ArrangementClass::Stacked,
        ArrangementClass::Shelved,
        ArrangementClass::DisorganizedLeft,
        ArrangementClass::DisorganizedRight,
    ];
    let (centre_mean, centre_median) = tally.centre_error_mm();
    let (angle_mean, angle_median) = tally.angle_error_deg();
    let doc = json!({
        "scenes": tally.scenes,
        "objects": tally.objects,
        "method": params.method.name(),
        "packaging": args.packaging.name(),
        "sensor": args.sensor.name(),
        "mean_iou": tally.mean_iou(),
        "count_accuracy": tally.count_accuracy(),
        "scenes_too_few": tally.too_few,
        "scenes_too_many": tally.too_many,
        "scenes_joined": tally.joined,
        "scenes_split": tally.split,
        "every_object_apart": tally.every_object_apart(),
        "scenes_with_flush_goods": tally.flush,
        "flush_scenes_right": tally.flush_right,
        "count_accuracy_without_flush": tally.count_accuracy_without_flush(),
        "by_arrangement": tally.by_arrangement.iter().map(|(a, t)| json!({
            "arrangement": a, "scenes": t.scenes, "mean_iou": t.iou_sum / t.scenes as f64,
            "count_accuracy": t.right as f64 / t.scenes as f64,
        })).collect::<Vec<_>>(),
        "box_centre_error_mm": {"mean": centre_mean, "median": centre_median},
        "box_angle_error_deg": {"mean": angle_mean, "median": angle_median},
        "arrangement_accuracy": tally.arrangement_accuracy(),
        "arrangement_confusion": all_classes.iter().map(|t| json!({
            "true": t.name(),
            "found": all_classes.iter().map(|f| (f.name(), tally.classes.get(&(*t, *f)).copied().unwrap_or(0))).collect::<BTreeMap<_, _>>(),
        })).collect::<Vec<_>>(),
        "worst": worst.iter().map(|w| json!({
            "scene": w.scene, "mean_iou": w.mean_iou, "objects": w.objects, "found": w.found,
            "flush_pairs": w.flush_pairs, "joined": w.joined, "split": w.split,
        })).collect::<Vec<_>>(),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} scenes, {} objects ({}): mean mask IoU {:.3}, right count in {:.1} % of scenes, \
             every object found alone in {:.1} %; box centre error median {:.1} mm, angle \
             error median {:.1} deg; arrangement classes right for {:.1} % of objects; {} \
             scenes hold goods standing flush \
             ({} of them counted right), {:.1} % right among the others",
            tally.scenes,
            tally.objects,
            params.method.name(),
            tally.mean_iou(),
            100.0 * tally.count_accuracy(),
            100.0 * tally.every_object_apart(),
            centre_median,
            angle_median,
            100.0 * tally.arrangement_accuracy(),
            tally.flush,
            tally.flush_right,
            100.0 * tally.count_accuracy_without_flush(),
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct BenchImportArgs {
    /// A depth image or scene folder to import (default: a generated 640 x 480 scene).
    #[arg(long)]
    input: Option<PathBuf>,
    /// Repetitions of each measurement; the median is reported.
    #[arg(long, default_value_t = 20, value_parser = crate::args::count())]
    runs: usize,
    /// Write the pass-through cloud (N x 3 float32, metres) as .npy here, for peers such as
    /// Open3D to run on the same points.
    #[arg(long)]
    export_cloud: Option<PathBuf>,
    /// Write the voxel cloud of the objects (what clustering sees) as .npy here.
    #[arg(long)]
    export_objects: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub(crate) fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1000.0
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Writes points as a NumPy .npy file (float32, shape N x 3), atomically.
fn write_npy(path: &Path, points: &[Point3<f32>]) -> Result<()> {
    let header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}",
        points.len()
    );
    // Magic, version 1.0, header length; the header is padded so the data starts 64-aligned.
    let unpadded = 10 + header.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let mut bytes = Vec::with_capacity(unpadded + pad + points.len() * 12);
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&((header.len() + pad + 1) as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend(std::iter::repeat_n(b' ', pad));
    bytes.push(b'\n');
    for p in points {
        for v in [p.x, p.y, p.z] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.write_all(&bytes)?;
    tmp.persist(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

pub fn bench_import(args: &BenchImportArgs) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let depth_path = match &args.input {
        Some(p) if p.is_dir() => p.join(scene::format::DEPTH_FILE),
        Some(p) => p.clone(),
        None => {
            let scene = evaluation_scene(7, 2, Packaging::Plain, Sensor::Kinect)?;
            scene::save(&scene, dir.path())?;
            dir.path().join(scene::format::DEPTH_FILE)
        }
    };
    let frame_args = FrameArgs {
        file: depth_path.clone(),
        intrinsics: None,
        scale: 1.0,
        near: None,
        far: None,
        invert: false,
        colour: None,
        topic: None,
        colour_topic: None,
        frame: None,
        time: None,
        method: Method::RegionGrowing,
        set: Vec::new(),
    };
    let out = dir.path().join("imported");
    let params = SegmentParams::default();
    let mut objects = 0;
    let import_ms = median_ms(args.runs, || {
        let (frame, _) = read_frame(&frame_args).expect("the input was read once already");
        let (scene, _) = scene_from_frame(frame, &params);
        objects = scene.objects.len();
        scene::save(&scene, &out).expect("a temporary folder is writable");
    });
    // With the colour image registered to the depth, where the input has one: segmentation
    // then also reads each face's dominant colour (`colour_join`).
    let colour_path = depth_path.with_file_name(scene::format::RGB_FILE);
    let import_colour_ms =
        if colour_path.is_file() && depth_path.ends_with(scene::format::DEPTH_FILE) {
            let with_colour = FrameArgs {
                colour: Some(colour_path),
                ..frame_args.clone()
            };
            read_frame(&with_colour)?;
            Some(median_ms(args.runs, || {
                let (frame, _) = read_frame(&with_colour).expect("the input was read once already");
                let (scene, _) = scene_from_frame(frame, &params);
                scene::save(&scene, &out).expect("a temporary folder is writable");
            }))
        } else {
            None
        };
    let (frame, _) = read_frame(&frame_args)?;
    let segment_ms = median_ms(args.runs, || {
        let _ = scene_from_frame(frame.clone(), &params);
    });
    let euclid = params_for(Method::Euclidean, &[])?;
    let euclidean_ms = median_ms(args.runs, || {
        let _ = scene_from_frame(frame.clone(), &euclid);
    });
    // The stages on one cloud, the same one a peer gets through --export-cloud.
    let (shelf, camera, _) = frame.compartment(&params);
    let bounds = Bounds::around(&shelf, params.margin, params.front_reach);
    let cloud = cloud::pass_through(&cloud::from_depth(&frame.depth, &camera), &bounds);
    let voxel_ms = median_ms(args.runs, || {
        let _ = cloud::voxel_down_sample(&cloud.points, params.voxel);
    });
    let ransac = RansacParams::default();
    let ransac_ms = median_ms(args.runs, || {
        let _ = ransac_plane(&cloud.points, &ransac, |_| true);
    });
    // Clustering sees the objects' voxels: what is left of the voxel cloud without the shelf.
    let (scene, _) = scene_from_frame(frame.clone(), &params);
    let object_points: Vec<Point3<f32>> = cloud
        .points
        .iter()
        .zip(&cloud.pixels)
        .filter(|(_, px)| scene.masks.as_raw()[**px as usize] != 0)
        .map(|(p, _)| *p)
        .collect();
    let object_voxels = cloud::voxel_down_sample(&object_points, params.voxel).centroids;
    let cluster_ms = median_ms(args.runs, || {
        let _ = euclidean_clusters(&object_voxels, params.cluster_tolerance, 1);
    });
    if let Some(path) = &args.export_cloud {
        write_npy(path, &cloud.points)?;
    }
    if let Some(path) = &args.export_objects {
        write_npy(path, &object_voxels)?;
    }
    let doc = json!({
        "input": depth_path.display().to_string(),
        "width": frame.depth.width(),
        "height": frame.depth.height(),
        "objects": objects,
        "runs": args.runs,
        "threads": rayon::current_num_threads(),
        "import_ms": import_ms,
        "import_with_colour_ms": import_colour_ms,
        "segment_ms": segment_ms,
        "segment_euclidean_ms": euclidean_ms,
        "cloud_points": cloud.len(),
        "voxel": {"size_m": params.voxel, "ms": voxel_ms},
        "ransac": {"distance_m": ransac.distance, "iterations": ransac.iterations, "ms": ransac_ms},
        "cluster": {"points": object_voxels.len(), "tolerance_m": params.cluster_tolerance, "ms": cluster_ms},
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "import of a {} x {} frame: {import_ms:.1} ms{} (segmentation {segment_ms:.1} ms, \
             euclidean {euclidean_ms:.1} ms); on {} points: voxel grid {voxel_ms:.2} ms, RANSAC \
             plane {ransac_ms:.2} ms, clustering {} voxels {cluster_ms:.2} ms",
            frame.depth.width(),
            frame.depth.height(),
            import_colour_ms.map_or(String::new(), |ms| format!(", {ms:.1} ms with colour")),
            cloud.len(),
            object_voxels.len()
        );
    }
    Ok(())
}
