//! Rerun recordings of scenes and plans, for CI and reviewers: headless to an .rrd file, or
//! streamed to a running viewer. Each scene is its own entity subtree under `scenes/NAME`:
//!
//! - `camera` (pose) and `camera/image` (pinhole) with `depth` (16-bit, mm), `colour`, `masks`
//!   (segmentation with an annotation context of ids, labels and colours), `boxes` (2D), one
//!   `heatmap/ID` per target (RGBA, transparent where nothing falls, over the depth), `support`
//!   (arrows) and `candidates` (placement candidates, 2D);
//! - in 3D: `boxes` (the oriented boxes, on the `step` timeline), `shelf`, `points` (the cloud
//!   from the depth), `support` (arrows), `candidates`;
//! - `support_graph`: the support graph as graph nodes and edges;
//! - with a plan, on the `step` timeline: the boxes after each step, `plan/step` (what the step
//!   does), `plan/handled`, `plan/grasp` and `plan/risk` (the step's highest collapse score).
//!
//! Images are logged raw, not as PNG: the Rerun 0.33.0 web viewer stops responding when it
//! decodes an encoded image (PNG or JPEG, from any SDK), and the recording's LZ4 chunk
//! compression keeps raw depth and mostly transparent heatmaps small anyway.
//!
//! A blueprint opens the viewer on the image with its overlays, the 3D view, the graph and the
//! risk plot, one tab per scene.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use cairn_core::collapse::CollapsePredictor;
use cairn_core::grasp::{self, Gripper};
use cairn_core::plan::replenish::candidates;
use cairn_core::plan::simulate::{SimulateOptions, simulate};
use cairn_core::plan::{Action, Plan};
use cairn_core::render::object_colour;
use cairn_core::scene::{ObjectId, OrientedBox, Scene};
use cairn_core::support::{Analysis, SupportConfig, analyse};
use image::{Rgba, RgbaImage};
use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, GraphView, Horizontal, Spatial2DView, Spatial3DView, Tabs, TimeSeriesView, Vertical,
};

/// One scene to record, with the plan made for it, if any.
pub struct Input {
    /// Entity-path-safe name of the scene's subtree.
    pub name: String,
    pub scene: Arc<Scene>,
    pub plan: Option<Plan>,
}

#[derive(Clone)]
pub struct Options {
    pub predictor: Arc<dyn CollapsePredictor>,
    /// New object for the placement candidates: front-view width and height, finger margin (mm).
    pub candidate: (f64, f64, f64),
    /// Every n-th pixel in each direction goes into the point cloud.
    pub cloud_stride: u32,
}

/// What went into a recording, for the summary line.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Summary {
    pub scenes: usize,
    pub objects: usize,
    pub steps: usize,
}

const APP_ID: &str = "cairn";

/// An entity-path-safe name for a scene folder: its last component, with anything but letters,
/// digits, `-` and `_` replaced.
pub fn entity_name(dir: &Path) -> String {
    let raw = dir
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "scene".to_string());
    raw.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes a recording of `inputs` to `path`: into a temporary file beside it, renamed over
/// `path` once complete, so that a failure leaves no partial file.
pub fn save(path: &Path, inputs: &[Input], opts: &Options, progress: &dyn Fn()) -> Result<Summary> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = tempfile::Builder::new()
        .prefix(".cairn-record-")
        .suffix(".rrd")
        .tempfile_in(dir)
        .with_context(|| format!("cannot write in {}", dir.display()))?;
    let summary = {
        let rec = rerun::RecordingStreamBuilder::new(APP_ID)
            .save(tmp.path())
            .with_context(|| format!("cannot start a recording at {}", tmp.path().display()))?;
        let summary = record(&rec, inputs, opts, progress)?;
        rec.flush_blocking()
            .with_context(|| format!("cannot finish {}", tmp.path().display()))?;
        summary
    };
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(summary)
}

/// Streams a recording of `inputs` to a running viewer (the default address when `url` is
/// `None`).
pub fn connect(
    url: Option<&str>,
    inputs: &[Input],
    opts: &Options,
    progress: &dyn Fn(),
) -> Result<Summary> {
    let builder = rerun::RecordingStreamBuilder::new(APP_ID);
    let rec = match url {
        Some(u) => builder.connect_grpc_opts(u.to_string()),
        None => builder.connect_grpc(),
    }
    .context("cannot connect to the Rerun viewer")?;
    let summary = record(&rec, inputs, opts, progress)?;
    rec.flush_blocking()
        .context("cannot send to the Rerun viewer")?;
    Ok(summary)
}

/// Logs the blueprint, then every scene.
pub fn record(
    rec: &RecordingStream,
    inputs: &[Input],
    opts: &Options,
    progress: &dyn Fn(),
) -> Result<Summary> {
    if inputs.is_empty() {
        bail!("nothing to record");
    }
    // The blueprint goes first: the web viewer applies one that arrives after the data only
    // once the whole file has loaded.
    blueprint(inputs.iter().map(|i| i.name.as_str()))
        .send(rec, rerun::blueprint::BlueprintActivation::default())?;
    let mut summary = Summary::default();
    for input in inputs {
        let steps = log_scene(rec, input, opts)
            .with_context(|| format!("cannot record scene {}", input.name))?;
        summary.scenes += 1;
        summary.objects += input.scene.objects.len();
        summary.steps += steps;
        progress();
    }
    Ok(summary)
}

/// The layout the viewer opens on: per scene a tab with the image and its overlays, the 3D view
/// over the graph, and the plan's risk plot.
pub fn blueprint<'a>(names: impl IntoIterator<Item = &'a str>) -> Blueprint {
    let tabs: Vec<rerun::blueprint::ContainerLike> = names
        .into_iter()
        .map(|name| {
            let r = format!("scenes/{name}");
            Horizontal::new([
                Spatial2DView::new("image")
                    .with_origin(format!("{r}/camera/image"))
                    .with_contents(["+ $origin/**", "- $origin/colour"])
                    .into(),
                Vertical::new([
                    Spatial3DView::new("3D")
                        .with_origin(r.clone())
                        .with_contents(["+ $origin/**", "- $origin/camera/image/**"])
                        .into(),
                    GraphView::new("support graph")
                        .with_origin(format!("{r}/support_graph"))
                        .into(),
                    TimeSeriesView::new("plan risk")
                        .with_origin(format!("{r}/plan/risk"))
                        .into(),
                ])
                .into(),
            ])
            .with_name(name.to_string())
            .into()
        })
        .collect();
    Blueprint::new(Tabs::new(tabs))
}

fn rgba(c: [f64; 3], alpha: u8) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(
        (c[0] * 255.0) as u8,
        (c[1] * 255.0) as u8,
        (c[2] * 255.0) as u8,
        alpha,
    )
}

/// Little-endian bytes of 16-bit pixels, the layout Rerun's image buffers expect.
fn le_bytes(pixels: &[u16]) -> Vec<u8> {
    pixels.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn f32x3(p: &nalgebra::Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn quaternion(b: &OrientedBox) -> rerun::Quaternion {
    let q = b.rotation.quaternion();
    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn boxes3d(
    boxes: &[(ObjectId, OrientedBox)],
    labels: &dyn Fn(ObjectId) -> String,
) -> rerun::Boxes3D {
    rerun::Boxes3D::from_centers_and_half_sizes(
        boxes.iter().map(|(_, b)| f32x3(&b.center)),
        boxes.iter().map(|(_, b)| {
            let h = b.half_extents();
            [h.x as f32, h.y as f32, h.z as f32]
        }),
    )
    .with_quaternions(boxes.iter().map(|(_, b)| quaternion(b)))
    .with_class_ids(boxes.iter().map(|(id, _)| *id))
    .with_labels(boxes.iter().map(|(id, _)| labels(*id)))
}

/// Logs one scene; returns the number of plan steps logged.
fn log_scene(rec: &RecordingStream, input: &Input, opts: &Options) -> Result<usize> {
    let scene = &input.scene;
    let r = format!("scenes/{}", input.name);
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let label = |id: ObjectId| {
        scene
            .object(id)
            .map_or(id.to_string(), |o| format!("{id} {}", o.label))
    };
    rec.log_static(r.as_str(), &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    rec.log_static(
        r.as_str(),
        // Class 0 is the background: transparent, or the viewer would tint it.
        &rerun::AnnotationContext::new(
            std::iter::once((0, "background", rerun::datatypes::Rgba32::TRANSPARENT)).chain(
                scene.objects.iter().map(|o| {
                    let c = object_colour(o.id);
                    (
                        o.id,
                        o.label.as_str(),
                        rerun::datatypes::Rgba32::from_rgb(
                            (c[0] * 255.0) as u8,
                            (c[1] * 255.0) as u8,
                            (c[2] * 255.0) as u8,
                        ),
                    )
                }),
            ),
        ),
    )?;
    // The camera: pose in the world, pinhole in OpenCV axes.
    let t = cam.pose.translation.vector;
    let q = cam.pose.rotation.quaternion();
    rec.log_static(
        format!("{r}/camera"),
        &rerun::Transform3D::from_translation_rotation(
            [t.x as f32, t.y as f32, t.z as f32],
            rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
        ),
    )?;
    let k = &cam.intrinsics;
    let image = format!("{r}/camera/image");
    rec.log_static(
        image.as_str(),
        // Column-major intrinsics; Rerun puts pixel centres at +0.5, Cairn at whole numbers.
        &rerun::Pinhole::new([
            [k.fx as f32, 0.0, 0.0],
            [0.0, k.fy as f32, 0.0],
            [k.cx as f32 + 0.5, k.cy as f32 + 0.5, 1.0],
        ])
        .with_resolution([w as f32, h as f32])
        .with_camera_xyz(rerun::components::ViewCoordinates::RDF)
        .with_image_plane_distance(0.15),
    )?;
    // Depth in whole millimetres, 16 bits: half the floats' size, and it compresses well.
    let depth_mm: Vec<u16> = scene
        .depth
        .as_raw()
        .iter()
        .map(|&d| {
            if d > 0.0 && d.is_finite() {
                (d * 1000.0).round().min(65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    rec.log_static(
        format!("{image}/depth"),
        &rerun::DepthImage::from_gray16(le_bytes(&depth_mm), [w, h])
            .with_meter(1000.0)
            // Grey, so that the red and yellow heatmaps stand out on it.
            .with_colormap(rerun::components::Colormap::Grayscale)
            .with_draw_order(-10.0),
    )?;
    if let Some(rgb) = &scene.rgb {
        rec.log_static(
            format!("{image}/colour"),
            &rerun::Image::from_rgb24(rgb.as_raw().clone(), [rgb.width(), rgb.height()])
                .with_draw_order(-11.0),
        )?;
    }
    let masks = le_bytes(scene.masks.as_raw());
    rec.log_static(
        format!("{image}/masks"),
        &rerun::SegmentationImage::new(
            masks,
            rerun::components::ImageFormat::segmentation(
                [w, h],
                rerun::datatypes::ChannelDatatype::U16,
            ),
        )
        .with_opacity(0.35)
        .with_draw_order(-5.0),
    )?;
    rec.log_static(
        format!("{image}/boxes"),
        &rerun::Boxes2D::from_mins_and_sizes(
            scene
                .objects
                .iter()
                .map(|o| [o.bbox.x as f32, o.bbox.y as f32]),
            scene
                .objects
                .iter()
                .map(|o| [o.bbox.width as f32, o.bbox.height as f32]),
        )
        .with_class_ids(scene.objects.iter().map(|o| o.id))
        .with_labels(scene.objects.iter().map(|o| label(o.id))),
    )?;
    // The 3D scene: the shelf and the cloud from the depth.
    let s = &scene.shelf;
    let (sw, sd, sh) = (s.width as f32, s.depth as f32, s.height as f32);
    rec.log_static(
        format!("{r}/shelf"),
        &rerun::LineStrips3D::new([
            vec![
                [0.0, 0.0, 0.0],
                [0.0, sd, 0.0],
                [sw, sd, 0.0],
                [sw, 0.0, 0.0],
                [0.0, 0.0, 0.0],
            ],
            vec![
                [0.0, 0.0, sh],
                [0.0, sd, sh],
                [sw, sd, sh],
                [sw, 0.0, sh],
                [0.0, 0.0, sh],
            ],
            vec![[0.0, 0.0, 0.0], [0.0, 0.0, sh]],
            vec![[0.0, sd, 0.0], [0.0, sd, sh]],
            vec![[sw, sd, 0.0], [sw, sd, sh]],
            vec![[sw, 0.0, 0.0], [sw, 0.0, sh]],
        ])
        .with_colors([rerun::Color::from_rgb(150, 150, 150)]),
    )?;
    let stride = opts.cloud_stride.max(1);
    let mut points = Vec::new();
    let mut colours = Vec::new();
    for v in (0..h).step_by(stride as usize) {
        for u in (0..w).step_by(stride as usize) {
            let d = f64::from(scene.depth.get_pixel(u, v).0[0]);
            if d <= 0.0 || !d.is_finite() {
                continue;
            }
            points.push(f32x3(&cam.unproject(f64::from(u), f64::from(v), d)));
            colours.push(match &scene.rgb {
                Some(rgb) => {
                    let p = rgb.get_pixel(u, v).0;
                    rerun::Color::from_rgb(p[0], p[1], p[2])
                }
                None => rerun::Color::from_rgb(200, 200, 200),
            });
        }
    }
    rec.log_static(
        format!("{r}/points"),
        &rerun::Points3D::new(points)
            .with_colors(colours)
            .with_radii([0.0015]),
    )?;
    // Prediction: one heatmap per target, the support graph in 2D, 3D and as a graph.
    let analysis = analyse(scene, opts.predictor.as_ref(), &SupportConfig::default())
        .with_context(|| format!("cannot predict with {}", opts.predictor.name()))?;
    log_prediction(rec, &r, scene, &analysis)?;
    log_candidates(rec, &r, scene, opts)?;
    // The plan on the `step` timeline, or just the boxes as they stand.
    let boxes = scene.boxes();
    rec.set_time_sequence("step", 0);
    rec.log(format!("{r}/boxes"), &boxes3d(&boxes, &label))?;
    let Some(plan) = &input.plan else {
        return Ok(0);
    };
    let report = simulate(scene, plan, &SimulateOptions::default())
        .with_context(|| format!("cannot simulate the plan for {}", input.name))?;
    let gripper = Gripper::default();
    let mut before = boxes;
    for (i, (step, outcome)) in plan.steps.iter().zip(&report.steps).enumerate() {
        rec.set_time_sequence("step", i as i64 + 1);
        let verdict = if outcome.ok {
            String::new()
        } else {
            format!(
                "; moved {}",
                outcome
                    .moved
                    .iter()
                    .map(|(id, d)| format!("{id} ({:.0} mm)", d * 1000.0))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        rec.log(
            format!("{r}/plan/step"),
            &rerun::TextLog::new(format!(
                "{}. {} {} with the {} arm{verdict}",
                i + 1,
                step.action.name(),
                step.object,
                step.arm
            ))
            .with_level(if outcome.ok { "INFO" } else { "WARN" }),
        )?;
        if let Some((_, b)) = before.iter().find(|(id, _)| *id == step.object) {
            rec.log(
                format!("{r}/plan/handled"),
                &boxes3d(&[(step.object, *b)], &|id| {
                    format!("{} ({} arm)", label(id), step.arm)
                })
                .with_colors([rerun::Color::from_rgb(255, 220, 0)])
                .with_radii([0.002]),
            )?;
        }
        let pads = (step.action == Action::Extract)
            .then(|| {
                let state = cairn_core::render::render_state(scene, &before);
                step.grasp.and_then(|kind| {
                    grasp::candidates(&state, step.object, &gripper)
                        .into_iter()
                        .find(|g| g.kind == kind)
                })
            })
            .flatten();
        match pads {
            Some(g) => {
                let off = g.closing * (g.width / 2.0 + gripper.finger_thickness / 2.0);
                rec.log(
                    format!("{r}/plan/grasp"),
                    &rerun::Points3D::new([f32x3(&(g.centre + off)), f32x3(&(g.centre - off))])
                        .with_radii([0.006])
                        .with_colors([rerun::Color::from_rgb(255, 220, 0)]),
                )?;
            }
            None => rec.log(format!("{r}/plan/grasp"), &rerun::Clear::flat())?,
        }
        rec.log(
            format!("{r}/plan/risk"),
            &rerun::Scalars::single(step.max_risk()),
        )?;
        rec.log(format!("{r}/boxes"), &boxes3d(&outcome.after, &label))?;
        before = outcome.after.clone();
    }
    Ok(plan.steps.len())
}

fn log_prediction(
    rec: &RecordingStream,
    r: &str,
    scene: &Scene,
    analysis: &Analysis,
) -> Result<()> {
    let image = format!("{r}/camera/image");
    for p in &analysis.predictions {
        let heat = RgbaImage::from_fn(scene.camera.width, scene.camera.height, |u, v| {
            let x = p.heatmap.get_pixel(u, v).0[0];
            if x <= 0.0 {
                Rgba([0, 0, 0, 0])
            } else {
                // Yellow to red, more opaque with the probability.
                Rgba([255, (230.0 * (1.0 - x)) as u8, 0, (60.0 + 160.0 * x) as u8])
            }
        });
        rec.log_static(
            format!("{image}/heatmap/{}", p.target),
            &rerun::Image::from_rgba32(heat.into_raw(), [scene.camera.width, scene.camera.height])
                .with_draw_order(5.0),
        )?;
    }
    // Mask centroids anchor the 2D arrows; box centres the 3D ones.
    let centroids = cairn_core::scene::mask_centroids(&scene.masks);
    let centroid = |id: ObjectId| centroids.get(&id).map(|(x, y)| [*x as f32, *y as f32]);
    let edges = analysis.graph.edges();
    let flat: Vec<([f32; 2], [f32; 2], String)> = edges
        .iter()
        .filter_map(|(s, t, score)| {
            let (a, b) = (centroid(*s)?, centroid(*t)?);
            Some((
                a,
                [b[0] - a[0], b[1] - a[1]],
                format!("{s} supports {t} ({score:.2})"),
            ))
        })
        .collect();
    rec.log_static(
        format!("{image}/support"),
        &rerun::Arrows2D::from_vectors(flat.iter().map(|(_, v, _)| *v))
            .with_origins(flat.iter().map(|(o, _, _)| *o))
            .with_labels(flat.iter().map(|(_, _, l)| l.clone()))
            .with_colors([rerun::Color::from_rgb(40, 200, 240)])
            .with_draw_order(10.0),
    )?;
    let centre = |id: ObjectId| scene.object(id).and_then(|o| o.box3d).map(|b| b.center);
    let solid: Vec<([f32; 3], [f32; 3])> = edges
        .iter()
        .filter_map(|(s, t, _)| {
            let (a, b) = (centre(*s)?, centre(*t)?);
            Some((f32x3(&a), f32x3(&nalgebra::Point3::from(b - a))))
        })
        .collect();
    rec.log_static(
        format!("{r}/support"),
        &rerun::Arrows3D::from_vectors(solid.iter().map(|(_, v)| *v))
            .with_origins(solid.iter().map(|(o, _)| *o))
            .with_colors([rerun::Color::from_rgb(40, 200, 240)]),
    )?;
    rec.log_static(
        format!("{r}/support_graph"),
        &rerun::GraphNodes::new(scene.objects.iter().map(|o| o.id.to_string()))
            .with_labels(
                scene
                    .objects
                    .iter()
                    .map(|o| format!("{} {}", o.id, o.label)),
            )
            .with_colors(scene.objects.iter().map(|o| rgba(object_colour(o.id), 255))),
    )?;
    rec.log_static(
        format!("{r}/support_graph"),
        &rerun::GraphEdges::new(edges.iter().map(|(s, t, _)| (s.to_string(), t.to_string())))
            .with_directed_edges(),
    )?;
    Ok(())
}

/// Placement candidates (paper 001 eqs. 2-4) in the image and in 3D, green free, orange
/// occupied, grey outside the shelf.
fn log_candidates(rec: &RecordingStream, r: &str, scene: &Scene, opts: &Options) -> Result<()> {
    if !scene.objects_without_boxes().is_empty() {
        return Ok(());
    }
    let (cw, ch, g) = opts.candidate;
    let found = candidates(scene, cw, ch, g);
    let colour = |free: bool, inside: bool| match (free, inside) {
        (_, false) => rerun::Color::from_rgb(150, 150, 150),
        (true, true) => rerun::Color::from_rgb(60, 220, 90),
        (false, true) => rerun::Color::from_rgb(240, 150, 30),
    };
    let mut flat = Vec::new();
    let mut solid = Vec::new();
    for c in &found {
        let Some(owner) = scene.object(c.object).and_then(|o| o.box3d) else {
            continue;
        };
        let y = owner.aabb().0.y;
        let a = &c.area;
        let world = |x_mm: f64, y_mm: f64| {
            nalgebra::Point3::new(x_mm / 1000.0, y, scene.shelf.height - y_mm / 1000.0)
        };
        let (lo, hi) = (
            world(a.x - a.w / 2.0, a.y + a.h / 2.0),
            world(a.x + a.w / 2.0, a.y - a.h / 2.0),
        );
        let project = |p: &nalgebra::Point3<f64>| {
            scene
                .camera
                .project_camera(&scene.camera.to_camera(p))
                .map(|(u, v)| [u as f32, v as f32])
        };
        let label = format!("{} of {}", c.side.name(), c.object);
        if let (Some(p), Some(q)) = (project(&lo), project(&hi)) {
            flat.push((
                [p[0].min(q[0]), p[1].min(q[1])],
                [(p[0] - q[0]).abs(), (p[1] - q[1]).abs()],
                colour(c.free, c.inside),
                label.clone(),
            ));
        }
        solid.push((
            f32x3(&nalgebra::center(&lo, &hi)),
            [(a.w / 2000.0) as f32, 0.0005, (a.h / 2000.0) as f32],
            colour(c.free, c.inside),
            label,
        ));
    }
    rec.log_static(
        format!("{r}/camera/image/candidates"),
        &rerun::Boxes2D::from_mins_and_sizes(flat.iter().map(|f| f.0), flat.iter().map(|f| f.1))
            .with_colors(flat.iter().map(|f| f.2))
            .with_labels(flat.iter().map(|f| f.3.clone()))
            .with_draw_order(8.0),
    )?;
    rec.log_static(
        format!("{r}/candidates"),
        &rerun::Boxes3D::from_centers_and_half_sizes(
            solid.iter().map(|s| s.0),
            solid.iter().map(|s| s.1),
        )
        .with_colors(solid.iter().map(|s| s.2))
        .with_labels(solid.iter().map(|s| s.3.clone())),
    )?;
    Ok(())
}
