//! The learned collapse predictor's commands: `cairn dataset` (training data from the physics
//! twin), `cairn eval-model` (its accuracy on a dataset split) and `cairn bench predict`.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use cairn_core::collapse::learned::input::{per_object_mean, target_input};
use cairn_core::collapse::learned::{self, LearnedPredictor};
use cairn_core::collapse::{CollapsePredictor, Counts, Heatmap};
use cairn_core::io::write_atomic;
use cairn_core::render::{Sensor, SensorModel};
use cairn_core::scene;
use cairn_core::synth::agreement::{AgreementOptions, LabelCounts, label_agreement};
use cairn_core::synth::dataset::{self, DatasetOptions, Shard, Split};
use cairn_core::synth::{self, Arrangement, BuildOptions, GenerateOptions};
use clap::Args;
use rayon::prelude::*;
use serde_json::json;

use crate::import::median_ms;
use crate::progress;

#[derive(Args)]
pub struct DatasetArgs {
    /// Folder to write the dataset into (created; shards of one dataset share it).
    #[arg(long)]
    out: PathBuf,
    /// Samples in the whole dataset, over all shards and splits.
    #[arg(long, value_parser = crate::args::count())]
    count: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Side of the square images, pixels.
    #[arg(long, default_value_t = 256, value_parser = crate::args::image_side())]
    size: u32,
    /// Write only part I of N (counted from 0), so that N processes make one dataset.
    #[arg(long, value_name = "I/N", default_value = "0/1")]
    shard: Shard,
    /// Depth camera profile the scenes are rendered through: ideal, kinect, structured-light
    /// or active-stereo.
    #[arg(long, default_value = "kinect")]
    sensor: Sensor,
    /// Print a summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn dataset(args: &DatasetArgs) -> Result<()> {
    let opts = DatasetOptions {
        count: args.count,
        seed: args.seed,
        size: args.size,
        sensor: args.sensor,
        ..DatasetOptions::default()
    };
    let scenes = dataset::plan(&opts)
        .iter()
        .filter(|s| s.index % args.shard.of == args.shard.index)
        .count();
    let bar = progress::bar(scenes as u64, "scenes");
    let started = Instant::now();
    let summary = dataset::write_shard(&opts, args.shard, &args.out, &|| bar.inc(1))
        .with_context(|| format!("writing the dataset into {}", args.out.display()))?;
    bar.finish_and_clear();
    let count = |s: Split| summary.samples.get(&s).copied().unwrap_or(0);
    let total: usize = summary.samples.values().sum();
    let report = json!({
        "out": args.out,
        "shard": format!("{}/{}", args.shard.index, args.shard.of),
        "scenes": summary.scenes,
        "samples": total,
        "train": count(Split::Train),
        "val": count(Split::Val),
        "test": count(Split::Test),
        "collapsing": summary.collapsing,
        "seconds": started.elapsed().as_secs_f64(),
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{} samples from {} scenes in {} (train {}, val {}, test {}; {} with a collapse), {:.1} s",
            total,
            summary.scenes,
            args.out.display(),
            count(Split::Train),
            count(Split::Val),
            count(Split::Test),
            summary.collapsing,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct EvalModelArgs {
    /// A dataset folder written by `cairn dataset`, at the model's input size.
    dataset: PathBuf,
    /// Which split to score: train, val or test.
    #[arg(long, default_value = "test")]
    split: Split,
    /// A model file (its card beside it, same name .json) instead of the bundled one.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Score only the first N samples of the split.
    #[arg(long, value_parser = crate::args::count())]
    limit: Option<usize>,
    /// Also write each sample's raw network output (before the per-object step) here, as a
    /// float32 .npy of the model's size.
    #[arg(long, value_name = "DIR")]
    save_maps: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

/// The bundled model, or the one a `--model` flag names.
pub fn learned_model(path: Option<&Path>) -> Result<Cow<'static, LearnedPredictor>> {
    Ok(match path {
        Some(p) => Cow::Owned(LearnedPredictor::load(p)?),
        None => Cow::Borrowed(LearnedPredictor::bundled()?),
    })
}

pub fn eval_model(args: &EvalModelArgs) -> Result<()> {
    let model = learned_model(args.model.as_deref())?;
    let (manifest, samples) = dataset::read(&args.dataset)?;
    if manifest.size != model.size() {
        bail!(
            "{}: size: the dataset's images are {} px, the model takes {} px",
            args.dataset.join("dataset.json").display(),
            manifest.size,
            model.size()
        );
    }
    let mut samples: Vec<_> = samples
        .into_iter()
        .filter(|s| s.split == args.split)
        .collect();
    if let Some(n) = args.limit {
        samples.truncate(n);
    }
    if samples.is_empty() {
        bail!(
            "{}: no samples in the {} split",
            args.dataset.display(),
            args.split
        );
    }
    if let Some(dir) = &args.save_maps {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let threshold = model.card().threshold;
    let bar = progress::bar(samples.len() as u64, "samples");
    let scored: Vec<(String, Counts)> = samples
        .par_iter()
        .map(|s| {
            let read = |name: &str| {
                let path = args.dataset.join(name);
                image::open(&path).with_context(|| format!("reading {}", path.display()))
            };
            let depth = read(&s.depth)?.to_luma16();
            let masks = read(&s.masks)?.to_luma16();
            let target = read(&s.target_mask)?.to_luma8();
            let label = read(&s.label)?.to_luma8();
            let raw = model.run(&depth, &target)?;
            if let Some(dir) = &args.save_maps {
                let name = format!("{:06}-{:02}.npy", s.scene, s.target);
                save_npy(&dir.join(name), &raw, model.size())?;
            }
            // Scored as the predictor answers: one probability per object.
            let map = per_object_mean(&raw, &masks, s.target);
            // The target's own pixels are 0 in `map`, so they never count as predicted.
            let map =
                Heatmap::from_raw(model.size(), model.size(), map).expect("sized like the inputs");
            let counts = Counts::of(&map, &label, threshold);
            bar.inc(1);
            Ok((s.arrangement.clone(), counts))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut total = Counts::default();
    let mut by_arrangement: BTreeMap<String, (usize, Counts)> = BTreeMap::new();
    for (arrangement, c) in &scored {
        total.add(c);
        let entry = by_arrangement.entry(arrangement.clone()).or_default();
        entry.0 += 1;
        entry.1.add(c);
    }
    let all = Ratios::of(&total);
    let by_arrangement: BTreeMap<String, (usize, Ratios)> = by_arrangement
        .into_iter()
        .map(|(k, (n, c))| (k, (n, Ratios::of(&c))))
        .collect();
    let report = json!({
        "dataset": args.dataset,
        "split": args.split.name(),
        "samples": scored.len(),
        "threshold": threshold,
        "pixel_accuracy": all.pixel_accuracy,
        "iou": all.iou,
        "precision": all.precision,
        "recall": all.recall,
        "by_arrangement": by_arrangement.iter().map(|(k, (n, r))| {
            let mut entry = json!(r);
            entry["samples"] = json!(n);
            (k.clone(), entry)
        }).collect::<serde_json::Map<_, _>>(),
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{} samples of {}: pixel accuracy {:.4}, IoU {:.3}, precision {:.3}, recall {:.3}",
            scored.len(),
            args.split,
            all.pixel_accuracy,
            all.iou,
            all.precision,
            all.recall
        );
        for (k, (n, r)) in &by_arrangement {
            println!(
                "  {k:<8} {n:>5} samples: pixel accuracy {:.4}, IoU {:.3}, precision {:.3}",
                r.pixel_accuracy, r.iou, r.precision
            );
        }
    }
    Ok(())
}

#[derive(Args)]
pub struct EvalLabelsArgs {
    /// Samples in the dataset whose scenes are measured (as `cairn dataset --count`).
    #[arg(long, default_value_t = 25000, value_parser = crate::args::count())]
    count: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Side of the square images the labels are scored at, pixels (the model's input size).
    #[arg(long, default_value_t = 128, value_parser = crate::args::image_side())]
    size: u32,
    /// Which split's scenes to measure: train, val or test.
    #[arg(long, default_value = "test")]
    split: Split,
    /// Measure only the first N scenes of the split.
    #[arg(long, value_parser = crate::args::count())]
    limit: Option<usize>,
    /// Perturbed runs of the twin per scene (odd).
    #[arg(long, default_value_t = 5, value_parser = crate::args::odd_count)]
    runs: usize,
    /// Largest shift of a box's centre along each axis, millimetres.
    #[arg(long, default_value_t = 1.0, value_parser = crate::args::millimetres_or_zero)]
    shift: f64,
    /// Largest turn of a box about a random axis, degrees.
    #[arg(long, default_value_t = 0.5, value_parser = crate::args::degrees)]
    turn: f64,
    #[arg(long)]
    json: bool,
}

pub fn eval_labels(args: &EvalLabelsArgs) -> Result<()> {
    let opts = DatasetOptions {
        count: args.count,
        seed: args.seed,
        size: args.size,
        ..DatasetOptions::default()
    };
    let mut scenes: Vec<_> = dataset::plan(&opts)
        .into_iter()
        .filter(|s| s.split == args.split)
        .collect();
    if let Some(n) = args.limit {
        scenes.truncate(n);
    }
    if scenes.is_empty() {
        bail!(
            "no scenes in the {} split of {} samples",
            args.split,
            args.count
        );
    }
    let perturbation = AgreementOptions {
        runs: args.runs,
        shift: args.shift / 1000.0,
        turn: args.turn.to_radians(),
        seed: args.seed,
    };
    let bar = progress::bar(scenes.len() as u64, "scenes");
    let agreement = label_agreement(&opts, &scenes, &perturbation, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let entry = |c: &LabelCounts| {
        json!({
            "samples": c.samples,
            "unanimous": c.unanimous as f64 / c.samples.max(1) as f64,
            "one_run": Ratios::of(&c.one_run),
            "majority": Ratios::of(&c.majority),
        })
    };
    let mut report = entry(&agreement.all);
    report["scenes"] = json!(agreement.scenes);
    report["split"] = json!(args.split.name());
    report["runs"] = json!(args.runs);
    report["shift_mm"] = json!(args.shift);
    report["turn_deg"] = json!(args.turn);
    report["by_arrangement"] = agreement
        .by_arrangement
        .iter()
        .map(|(k, c)| (k.clone(), entry(c)))
        .collect::<serde_json::Map<_, _>>()
        .into();
    if args.json {
        println!("{report}");
        return Ok(());
    }
    println!(
        "{} samples from {} {} scenes, each box moved up to {} mm and turned up to {} deg, {} runs:",
        agreement.all.samples, agreement.scenes, args.split, args.shift, args.turn, args.runs
    );
    let line = |name: &str, c: &LabelCounts| {
        let unanimous = 100.0 * c.unanimous as f64 / c.samples.max(1) as f64;
        let c1 = &c.one_run;
        if c1.true_positive + c1.false_positive + c1.false_negative == 0 {
            println!(
                "  {name:<8} {:>5} samples: nothing moved in any label or run",
                c.samples
            );
            return;
        }
        let (one, most) = (Ratios::of(&c.one_run), Ratios::of(&c.majority));
        println!(
            "  {name:<8} {:>5} samples: unchanged in all runs {unanimous:.1} %; one run IoU {:.3} \
             (pixel accuracy {:.4}); majority IoU {:.3} (pixel accuracy {:.4})",
            c.samples, one.iou, one.pixel_accuracy, most.iou, most.pixel_accuracy
        );
    };
    line("all", &agreement.all);
    for (k, c) in &agreement.by_arrangement {
        line(k, c);
    }
    Ok(())
}

/// The ratios of pooled pixel counts, as `cairn eval-model` has reported them since it was
/// written: with recall, and a ratio with nothing under it is 0 (`Counts::metrics` says 1).
#[derive(serde::Serialize)]
struct Ratios {
    pixel_accuracy: f64,
    iou: f64,
    precision: f64,
    recall: f64,
}

impl Ratios {
    fn of(c: &Counts) -> Self {
        let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let (tp, tn, fp, fn_) = (
            c.true_positive,
            c.true_negative,
            c.false_positive,
            c.false_negative,
        );
        Ratios {
            pixel_accuracy: ratio(tp + tn, tp + tn + fp + fn_),
            iou: ratio(tp, tp + fp + fn_),
            precision: ratio(tp, tp + fp),
            recall: ratio(tp, tp + fn_),
        }
    }
}

fn export_split(dir: &Path, path: Option<&Path>, model: &LearnedPredictor) -> Result<()> {
    let bytes: Cow<[u8]> = match path {
        Some(p) => {
            Cow::Owned(std::fs::read(p).with_context(|| format!("reading {}", p.display()))?)
        }
        None => Cow::Borrowed(learned::BUNDLED_MODEL),
    };
    let card = &model.card().input;
    let parts = learned::split::split_files(&bytes, &card.depth.name, &card.target.name)
        .context("decoding the model")?
        .context("the model cannot be cut in two: it runs whole")?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, part) in ["scene.onnx", "target.onnx"].iter().zip(parts) {
        let path = dir.join(name);
        write_atomic(&path, &part).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn save_npy(path: &Path, map: &[f32], side: u32) -> Result<()> {
    let bytes = learned::npy(map, side)?;
    write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

#[derive(Args)]
pub struct BenchPredictArgs {
    /// A scene folder to predict on (default: a generated 10-object random scene).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// A model file instead of the bundled one.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Timed repetitions; the median is reported.
    #[arg(long, default_value_t = 20, value_parser = crate::args::count())]
    runs: usize,
    /// Also write the model's two parts, as Cairn cuts it, to DIR/scene.onnx and
    /// DIR/target.onnx, for a second runtime to run the same work.
    #[arg(long, value_name = "DIR")]
    export_split: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn bench_predict(args: &BenchPredictArgs) -> Result<()> {
    let model = learned_model(args.model.as_deref())?;
    let scene = match &args.scene {
        Some(dir) => scene::load(dir)?,
        None => synth::generate(&GenerateOptions {
            arrangement: Arrangement::Random,
            objects: 10,
            seed: 11,
            disorganized: false,
            build: BuildOptions {
                sensor: Some(SensorModel::kinect(11)),
                ..BuildOptions::default()
            },
        })?,
    };
    let objects = scene.objects.len();
    if objects == 0 {
        bail!("the scene has no objects to predict for");
    }
    if let Some(dir) = &args.export_split {
        export_split(dir, args.model.as_deref(), &model)?;
    }
    let runs = args.runs.max(1);
    let target = scene.objects[0].id;
    let view = model.view(&scene)?;
    let mask = target_input(&scene.masks, view.crop, target, model.size());
    // Each call once untimed: it reports any error, and pays for page faults and lazy kernel
    // selection; the timed repetitions cannot fail after that.
    model.predict_all(&scene)?;
    model.predict(&scene, target)?;
    model.run(&view.depth, &mask)?;
    model.scene_features(&view.depth)?;
    model.run_target(&view.features, &mask)?;
    const RAN: &str = "the same call succeeded just before";
    let scene_ms = median_ms(runs, || drop(model.predict_all(&scene).expect(RAN)));
    let single_ms = median_ms(runs, || drop(model.predict(&scene, target).expect(RAN)));
    let network_ms = median_ms(runs, || drop(model.run(&view.depth, &mask).expect(RAN)));
    let scene_part_ms = median_ms(runs, || {
        drop(model.scene_features(&view.depth).expect(RAN));
    });
    let target_part_ms = median_ms(runs, || {
        drop(model.run_target(&view.features, &mask).expect(RAN));
    });
    let report = json!({
        "ms_per_map": scene_ms / objects as f64,
        "ms_per_scene": scene_ms,
        "objects": objects,
        "ms_single_map": single_ms,
        "ms_network": network_ms,
        "ms_network_scene_part": scene_part_ms,
        "ms_network_target_part": target_part_ms,
        "threads": rayon::current_num_threads(),
        "input": model.size(),
        "runs": runs,
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{objects} objects: {scene_ms:.2} ms per scene, {:.2} ms per map ({} threads); \
             one map alone {single_ms:.2} ms, the network alone {network_ms:.2} ms \
             ({scene_part_ms:.2} ms once per scene, {target_part_ms:.2} ms per target)",
            scene_ms / objects as f64,
            rayon::current_num_threads()
        );
    }
    Ok(())
}
