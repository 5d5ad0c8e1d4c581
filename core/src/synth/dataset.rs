//! Training data for the learned collapse predictor (paper 000 III-A-2): generated scenes in the
//! paper's proportions (shelved : stacked : random = 1 : 1 : 3), rendered through a depth
//! sensor's profile (Kinect-class by default), and for every object of a scene the collapse label of pulling it out in the physics
//! twin.
//!
//! The whole dataset is a function of its options: scene k always gets the same seed, the same
//! arrangement, the same number of objects and the same split, so shards made by separate
//! processes add up to the dataset one process would make. The format is documented in
//! docs/dataset.md; Python reads it with nothing but an image library and `json`.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use image::ImageEncoder;
use image::codecs::png::PngEncoder;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Arrangement, BuildOptions, GenerateError, GenerateOptions, generate};
use crate::collapse::learned::input::{Crop, depth_input, resample_nearest};
use crate::collapse::mask_of_objects;
use crate::collapse::physics::PhysicsPredictor;
use crate::io::write_atomic;
use crate::render::Sensor;
use crate::scene::{ObjectId, Scene};
use crate::sim::{ids, removals};

/// The format name written into `dataset.json`; readers refuse others.
pub const FORMAT: &str = "cairn-collapse-dataset/1";
/// Objects per scene, paper 000's "5-10 objects".
pub const OBJECTS: (usize, usize) = (5, 10);
/// Share of scenes in each split, in percent: train, validation, test.
pub const SPLIT_PERCENT: (u64, u64, u64) = (90, 5, 5);
/// Centre displacement above which an object counts as collapsed, metres (paper 000: 5 mm).
pub const COLLAPSE_THRESHOLD: f64 = 0.005;
/// Generation seeds tried for one scene before the dataset gives up; each is a fresh draw, still
/// a function of the scene's index only.
const SCENE_RETRIES: u64 = 4;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "train" => Ok(Split::Train),
            "val" => Ok(Split::Val),
            "test" => Ok(Split::Test),
            other => Err(format!(
                "unknown split '{other}' (expected train, val or test)"
            )),
        }
    }
}

/// One of `of` processes' part of a dataset: the scenes whose index is `index` modulo `of`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub of: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, of: 1 };

    fn index_file(self) -> String {
        format!("index-{:03}-of-{:03}.jsonl", self.index, self.of)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `I/N`, with I counted from 0.
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}' is not of the form I/N"))?;
        let index: usize = i
            .parse()
            .map_err(|_| format!("shard index '{i}' is not a number"))?;
        let of: usize = n
            .parse()
            .map_err(|_| format!("shard count '{n}' is not a number"))?;
        if of == 0 || index >= of {
            return Err(format!(
                "shard {index}/{of}: the index must be below the count"
            ));
        }
        Ok(Shard { index, of })
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DatasetOptions {
    /// Samples in the whole dataset (all splits, all shards).
    pub count: usize,
    pub seed: u64,
    /// Side of the square images written, pixels.
    pub size: u32,
    /// Size of the rendered frame the samples are resampled from.
    pub width: u32,
    pub height: u32,
    /// The depth camera the scenes are rendered through.
    pub sensor: Sensor,
}

impl Default for DatasetOptions {
    fn default() -> Self {
        Self {
            count: 1000,
            seed: 0,
            size: 256,
            width: 640,
            height: 480,
            sensor: Sensor::Kinect,
        }
    }
}

/// What the dataset holds of one scene, known before anything is simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenePlan {
    pub index: usize,
    pub seed: u64,
    pub arrangement: Arrangement,
    pub objects: usize,
    pub split: Split,
    /// Targets taken from this scene: all its objects, except in the last scene, which stops at
    /// the dataset's count.
    pub targets: usize,
}

/// One line of a shard's index: a sample, with its files relative to the dataset folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub split: Split,
    pub scene: usize,
    pub scene_seed: u64,
    pub arrangement: String,
    pub objects: usize,
    pub target: ObjectId,
    /// The objects that moved more than the threshold when the target was pulled out.
    pub collapsed: Vec<ObjectId>,
    /// The part of the 640 x 480 frame the images show: x, y, width, height in pixels.
    pub crop: [u32; 4],
    pub depth: String,
    /// The scene's instance masks at the same size (16-bit, value = object id, 0 = background).
    pub masks: String,
    pub target_mask: String,
    pub label: String,
}

/// `dataset.json`: how the dataset was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub count: usize,
    pub seed: u64,
    pub size: u32,
    pub shards: usize,
    pub frame: [u32; 2],
    /// The sensor profile the depth was rendered through; datasets written before profiles
    /// existed were all Kinect-class.
    #[serde(default = "kinect_name")]
    pub sensor: String,
    pub objects: [usize; 2],
    pub arrangements: BTreeMap<String, u32>,
    pub split_percent: BTreeMap<String, u64>,
    pub collapse_threshold_mm: f64,
    pub depth: String,
    pub masks: String,
    pub instances: String,
    pub generator: String,
}

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("--count must be at least 1")]
    EmptyCount,
    #[error("--size must be between 8 and 1024 pixels, got {0}")]
    Size(u32),
    #[error("scene {index} (seed {seed}) could not be generated: {source}")]
    Generate {
        index: usize,
        seed: u64,
        source: GenerateError,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// SplitMix64: decorrelates neighbouring indices into independent-looking seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn scene_seed(dataset_seed: u64, index: usize, retry: u64) -> u64 {
    mix(mix(dataset_seed) ^ mix(index as u64 ^ (retry << 48)))
}

/// The dataset's scenes, in order, until their objects reach `count` samples.
pub fn plan(opts: &DatasetOptions) -> Vec<ScenePlan> {
    let mut scenes = Vec::new();
    let mut samples = 0;
    let (lo, hi) = OBJECTS;
    while samples < opts.count {
        let index = scenes.len();
        let seed = scene_seed(opts.seed, index, 0);
        let draw = mix(seed ^ 0x5EED);
        // 1 : 1 : 3 exactly, interleaved so that every prefix keeps the proportions.
        let arrangement = match index % 5 {
            0 => Arrangement::Shelved,
            1 => Arrangement::Stacked,
            _ => Arrangement::Random,
        };
        let objects = lo + (draw % (hi - lo + 1) as u64) as usize;
        let bucket = mix(draw) % 100;
        let split = if bucket < SPLIT_PERCENT.0 {
            Split::Train
        } else if bucket < SPLIT_PERCENT.0 + SPLIT_PERCENT.1 {
            Split::Val
        } else {
            Split::Test
        };
        let targets = objects.min(opts.count - samples);
        samples += targets;
        scenes.push(ScenePlan {
            index,
            seed,
            arrangement,
            objects,
            split,
            targets,
        });
    }
    scenes
}

fn kinect_name() -> String {
    Sensor::Kinect.name().into()
}

pub fn manifest(opts: &DatasetOptions, shards: usize) -> Manifest {
    Manifest {
        format: FORMAT.into(),
        count: opts.count,
        seed: opts.seed,
        size: opts.size,
        shards,
        frame: [opts.width, opts.height],
        sensor: opts.sensor.name().into(),
        objects: [OBJECTS.0, OBJECTS.1],
        arrangements: [("shelved", 1), ("stacked", 1), ("random", 3)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        split_percent: [
            ("train", SPLIT_PERCENT.0),
            ("val", SPLIT_PERCENT.1),
            ("test", SPLIT_PERCENT.2),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
        collapse_threshold_mm: COLLAPSE_THRESHOLD * 1000.0,
        depth: "16-bit grey PNG, millimetres along the optical axis, 0 = no return; one per scene"
            .into(),
        masks:
            "8-bit grey PNG, 255 = target (target mask) or collapsed object (label), 0 elsewhere"
                .into(),
        instances: "16-bit grey PNG, value = object id, 0 = background; one per scene".into(),
        generator: concat!("cairn ", env!("CARGO_PKG_VERSION")).into(),
    }
}

/// What one shard wrote.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ShardSummary {
    pub scenes: usize,
    pub samples: BTreeMap<Split, usize>,
    /// Samples whose label has at least one collapsed object.
    pub collapsing: usize,
}

/// Writes one shard of the dataset into `dir`: its scenes' images, then its index file, last and
/// atomically, so that an index that exists lists only files that are complete. `on_scene` is
/// called after each scene (from worker threads).
pub fn write_shard(
    opts: &DatasetOptions,
    shard: Shard,
    dir: &Path,
    on_scene: &(dyn Fn() + Sync),
) -> Result<ShardSummary, DatasetError> {
    if opts.count == 0 {
        return Err(DatasetError::EmptyCount);
    }
    if !(8..=1024).contains(&opts.size) {
        return Err(DatasetError::Size(opts.size));
    }
    for split in [Split::Train, Split::Val, Split::Test] {
        let sub = dir.join(split.name());
        std::fs::create_dir_all(&sub).map_err(io_error(&sub))?;
    }
    let manifest_path = dir.join("dataset.json");
    let text = serde_json::to_string_pretty(&manifest(opts, shard.of)).expect("serialisable");
    write_atomic(&manifest_path, text.as_bytes()).map_err(io_error(&manifest_path))?;

    let mine: Vec<ScenePlan> = plan(opts)
        .into_iter()
        .filter(|s| s.index % shard.of == shard.index)
        .collect();
    let per_scene: Vec<Vec<Sample>> = mine
        .par_iter()
        .map(|s| {
            let samples = write_scene(opts, s, dir);
            on_scene();
            samples
        })
        .collect::<Result<_, _>>()?;

    let mut summary = ShardSummary {
        scenes: mine.len(),
        ..ShardSummary::default()
    };
    let mut lines = String::new();
    for sample in per_scene.iter().flatten() {
        *summary.samples.entry(sample.split).or_default() += 1;
        summary.collapsing += usize::from(!sample.collapsed.is_empty());
        lines.push_str(&serde_json::to_string(sample).expect("serialisable"));
        lines.push('\n');
    }
    let index = dir.join(shard.index_file());
    write_atomic(&index, lines.as_bytes()).map_err(io_error(&index))?;
    Ok(summary)
}

/// The scene a plan stands for, as the dataset renders it, and the seed it was drawn with (a
/// redraw's when the first seeds could not be generated).
pub fn generate_scene(
    opts: &DatasetOptions,
    plan: &ScenePlan,
) -> Result<(Scene, u64), DatasetError> {
    let mut seed = plan.seed;
    let mut retry = 0;
    loop {
        let generated = generate(&GenerateOptions {
            arrangement: plan.arrangement,
            objects: plan.objects,
            seed,
            disorganized: false,
            build: BuildOptions {
                width: opts.width,
                height: opts.height,
                sensor: opts.sensor.model(seed),
                ..BuildOptions::default()
            },
        });
        match generated {
            Ok(scene) => return Ok((scene, seed)),
            Err(e) if retry + 1 >= SCENE_RETRIES => {
                return Err(DatasetError::Generate {
                    index: plan.index,
                    seed,
                    source: e,
                });
            }
            Err(e) => {
                tracing::debug!(
                    scene = plan.index,
                    seed,
                    "generation failed, redrawing: {e}"
                );
                retry += 1;
                seed = scene_seed(opts.seed, plan.index, retry);
            }
        }
    }
}

fn write_scene(
    opts: &DatasetOptions,
    plan: &ScenePlan,
    dir: &Path,
) -> Result<Vec<Sample>, DatasetError> {
    let (scene, seed) = generate_scene(opts, plan)?;

    let split = plan.split.name();
    let stem = format!("{split}/{:06}", plan.index);
    let depth_file = format!("{stem}-depth.png");
    let crop = Crop::of_shelf(&scene.camera, &scene.shelf);
    let depth = depth_input(&scene.depth, crop, opts.size);
    write_png(dir, &depth_file, &le_bytes(depth.as_raw()), opts.size, true)?;

    let masks_file = format!("{stem}-masks.png");
    let small_masks = resample_nearest(&scene.masks, crop, opts.size);
    write_png(
        dir,
        &masks_file,
        &le_bytes(small_masks.as_raw()),
        opts.size,
        true,
    )?;

    let boxes = scene.boxes();
    let targets: Vec<ObjectId> = ids(&boxes).into_iter().take(plan.targets).collect();
    let sim = PhysicsPredictor::default().sim;
    let mut samples = Vec::with_capacity(targets.len());
    for removal in removals(&scene.shelf, &boxes, &targets, &sim) {
        let collapsed = removal.moved(COLLAPSE_THRESHOLD);
        let target_file = format!("{stem}-{:02}-target.png", removal.target);
        let label_file = format!("{stem}-{:02}-label.png", removal.target);
        // Both from the masks resampled once for the scene (what `target_input` would redo).
        let target = mask_of_objects(&small_masks, &[removal.target]);
        let label = mask_of_objects(&small_masks, &collapsed);
        write_png(dir, &target_file, target.as_raw(), opts.size, false)?;
        write_png(dir, &label_file, label.as_raw(), opts.size, false)?;
        samples.push(Sample {
            split: plan.split,
            scene: plan.index,
            scene_seed: seed,
            arrangement: plan.arrangement.name().into(),
            objects: plan.objects,
            target: removal.target,
            collapsed,
            crop: [crop.x, crop.y, crop.width, crop.height],
            depth: depth_file.clone(),
            masks: masks_file.clone(),
            target_mask: target_file,
            label: label_file,
        });
    }
    Ok(samples)
}

/// Little-endian bytes of 16-bit pixels, the order the image crate's PNG encoder expects.
fn le_bytes(pixels: &[u16]) -> Vec<u8> {
    pixels.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn write_png(
    dir: &Path,
    name: &str,
    bytes: &[u8],
    side: u32,
    sixteen_bit: bool,
) -> Result<(), DatasetError> {
    let path = dir.join(name);
    let colour = if sixteen_bit {
        image::ExtendedColorType::L16
    } else {
        image::ExtendedColorType::L8
    };
    let mut png = Vec::new();
    PngEncoder::new(&mut png)
        .write_image(bytes, side, side, colour)
        .map_err(|e| DatasetError::Format {
            path: path.clone(),
            message: e.to_string(),
        })?;
    write_atomic(&path, &png).map_err(io_error(&path))
}

/// Reads a dataset's manifest and every shard's index; refuses a dataset with a shard missing.
pub fn read(dir: &Path) -> Result<(Manifest, Vec<Sample>), DatasetError> {
    let manifest_path = dir.join("dataset.json");
    let text = std::fs::read_to_string(&manifest_path).map_err(io_error(&manifest_path))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| DatasetError::Format {
        path: manifest_path.clone(),
        message: e.to_string(),
    })?;
    if manifest.format != FORMAT {
        return Err(DatasetError::Format {
            path: manifest_path,
            message: format!("format is '{}', expected '{FORMAT}'", manifest.format),
        });
    }
    let mut samples = Vec::new();
    for index in 0..manifest.shards {
        let shard = Shard {
            index,
            of: manifest.shards,
        };
        let path = dir.join(shard.index_file());
        let text = std::fs::read_to_string(&path).map_err(|e| DatasetError::Io {
            path: path.clone(),
            source: std::io::Error::new(
                e.kind(),
                format!(
                    "{e} (shard {index} of {} not written yet?)",
                    manifest.shards
                ),
            ),
        })?;
        for (line_no, line) in text.lines().enumerate() {
            let sample: Sample = serde_json::from_str(line).map_err(|e| DatasetError::Format {
                path: path.clone(),
                message: format!("line {}: {e}", line_no + 1),
            })?;
            samples.push(sample);
        }
    }
    samples.sort_by_key(|s| (s.scene, s.target));
    Ok((manifest, samples))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_keeps_the_papers_proportions_and_the_count() {
        let opts = DatasetOptions {
            count: 5000,
            ..DatasetOptions::default()
        };
        let scenes = plan(&opts);
        assert_eq!(scenes.iter().map(|s| s.targets).sum::<usize>(), 5000);
        let count = |a: Arrangement| scenes.iter().filter(|s| s.arrangement == a).count();
        let shelved = count(Arrangement::Shelved);
        assert!(count(Arrangement::Stacked).abs_diff(shelved) <= 1);
        assert!(count(Arrangement::Random).abs_diff(3 * shelved) <= 3);
        assert!(scenes.iter().all(|s| (5..=10).contains(&s.objects)));
        let test = scenes.iter().filter(|s| s.split == Split::Test).count() as f64;
        let share = test / scenes.len() as f64;
        assert!((0.03..0.07).contains(&share), "test share {share}");
        // A longer dataset starts with the same scenes.
        let longer = plan(&DatasetOptions {
            count: 6000,
            ..opts.clone()
        });
        assert_eq!(&longer[..scenes.len() - 1], &scenes[..scenes.len() - 1]);
        // Another seed, other scenes.
        let other = plan(&DatasetOptions { seed: 1, ..opts });
        assert_ne!(other[0].seed, scenes[0].seed);
    }

    #[test]
    fn shards_parse_and_refuse_nonsense() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, of: 4 }));
        assert!("4/4".parse::<Shard>().is_err());
        assert!("1/0".parse::<Shard>().is_err());
        assert!("x".parse::<Shard>().is_err());
    }

    #[test]
    fn two_shards_make_the_dataset_one_process_makes() {
        let opts = DatasetOptions {
            count: 14,
            seed: 3,
            size: 32,
            width: 160,
            height: 120,
            sensor: Sensor::Kinect,
        };
        let whole = tempfile::tempdir().unwrap();
        let split = tempfile::tempdir().unwrap();
        write_shard(&opts, Shard::WHOLE, whole.path(), &|| {}).unwrap();
        for index in 0..2 {
            write_shard(&opts, Shard { index, of: 2 }, split.path(), &|| {}).unwrap();
        }
        let (m1, a) = read(whole.path()).unwrap();
        let (m2, b) = read(split.path()).unwrap();
        assert_eq!(a.len(), 14);
        assert_eq!(a, b);
        assert_eq!((m1.shards, m2.shards), (1, 2));
        for s in &a {
            for f in [&s.depth, &s.masks, &s.target_mask, &s.label] {
                let x = std::fs::read(whole.path().join(f)).unwrap();
                let y = std::fs::read(split.path().join(f)).unwrap();
                assert_eq!(x, y, "{f}");
            }
            let target = image::open(whole.path().join(&s.target_mask))
                .unwrap()
                .to_luma8();
            assert_eq!(target.dimensions(), (32, 32));
            // The target mask is the target's pixels of the instance masks.
            let ids = image::open(whole.path().join(&s.masks))
                .unwrap()
                .to_luma16();
            for (t, id) in target.pixels().zip(ids.pixels()) {
                assert_eq!(t.0[0] == 255, id.0[0] == s.target, "{}", s.target_mask);
            }
            let label = image::open(whole.path().join(&s.label)).unwrap().to_luma8();
            if label.pixels().any(|p| p.0[0] == 255) {
                assert!(
                    !s.collapsed.is_empty(),
                    "{} drawn with nothing collapsed",
                    s.label
                );
            }
        }
        assert!(
            a.iter().any(|s| !s.collapsed.is_empty()),
            "some pull collapses something"
        );
        // A missing shard is named.
        std::fs::remove_file(split.path().join("index-001-of-002.jsonl")).unwrap();
        let err = read(split.path()).unwrap_err().to_string();
        assert!(err.contains("index-001-of-002.jsonl"), "{err}");
    }
}
