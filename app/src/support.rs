//! `cairn support`, `cairn eval` and `cairn predict`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use cairn_core::collapse::geometric::GeometricPredictor;
use cairn_core::collapse::learned::LearnedPredictor;
use cairn_core::collapse::physics::{PhysicsPredictor, collapse_masks};
use cairn_core::collapse::{CollapsePredictor, Counts, HeatmapMetrics};
use cairn_core::scene::{self, ObjectId, Scene};
use cairn_core::support::eval::precision_recall;
use cairn_core::support::infer::{Adjacency, DEFAULT_COVERAGE_THRESHOLD, DEFAULT_IOU_THRESHOLD};
use cairn_core::support::{
    Analysis, CandidateRule, GroundTruthParams, InferredRelation, SupportConfig, analyse,
};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PredictorName {
    /// Removal simulation in the physics twin.
    Physics,
    /// Contacts and support polygons of the 3D boxes; no simulation.
    Geometric,
    /// The trained collapse network.
    Learned,
}

impl PredictorName {
    pub fn build(self) -> Result<Box<dyn CollapsePredictor>> {
        match self {
            PredictorName::Physics => Ok(Box::new(PhysicsPredictor::default())),
            PredictorName::Geometric => Ok(Box::new(GeometricPredictor::default())),
            PredictorName::Learned => Ok(Box::new(LearnedPredictor::bundled()?)),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RuleName {
    /// IoU(R_O, R_C), paper 000 eq. 2.
    Iou,
    /// area(R_O ∩ R_C) / area(R_O), the collapse score of eq. 3.
    Coverage,
}

/// The thresholds of support inference.
#[derive(Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Heatmap value from which a pixel counts as collapsing.
    #[arg(long, default_value_t = SupportConfig::default().collapse_threshold, value_parser = crate::args::fraction_f32)]
    collapse_threshold: f32,
    /// How an object's overlap with the collapse area is measured.
    #[arg(long, value_enum, default_value_t = default_rule())]
    rule: RuleName,
    /// Overlap above which an object is a candidate (default: the rule's own).
    #[arg(long, value_parser = crate::args::fraction)]
    candidate_threshold: Option<f64>,
    /// Growth of each 2D box for the adjacency test, as a share of the image width.
    #[arg(long, default_value_t = SupportConfig::default().box_margin, value_parser = crate::args::fraction)]
    box_margin: f64,
    /// Also require depth continuity (within this many mm) across the objects' border for
    /// pseudo-direct contact, instead of box overlap alone.
    #[arg(long, value_name = "MM", value_parser = crate::args::millimetres_or_zero_f32)]
    depth_gap: Option<f32>,
}

fn default_rule() -> RuleName {
    match SupportConfig::default().candidate {
        CandidateRule::Iou(_) => RuleName::Iou,
        CandidateRule::Coverage(_) => RuleName::Coverage,
    }
}

impl ConfigArgs {
    pub fn config(&self) -> Result<SupportConfig> {
        let t = self.candidate_threshold.unwrap_or(match self.rule {
            RuleName::Iou => DEFAULT_IOU_THRESHOLD,
            RuleName::Coverage => DEFAULT_COVERAGE_THRESHOLD,
        });
        if !(0.0..1.0).contains(&t) {
            bail!("--candidate-threshold must be in [0, 1), got {t}");
        }
        if !(0.0..=1.0).contains(&self.collapse_threshold) {
            bail!(
                "--collapse-threshold must be in [0, 1], got {}",
                self.collapse_threshold
            );
        }
        if !(0.0..0.5).contains(&self.box_margin) {
            bail!("--box-margin must be in [0, 0.5), got {}", self.box_margin);
        }
        Ok(SupportConfig {
            collapse_threshold: self.collapse_threshold,
            candidate: match self.rule {
                RuleName::Iou => CandidateRule::Iou(t),
                RuleName::Coverage => CandidateRule::Coverage(t),
            },
            box_margin: self.box_margin,
            adjacency: match self.depth_gap {
                None => Adjacency::Boxes,
                Some(mm) if mm.is_finite() && mm >= 0.0 => Adjacency::BoxesAndDepth {
                    max_gap: mm / 1000.0,
                },
                Some(mm) => bail!("--depth-gap must be a non-negative number of mm, got {mm}"),
            },
            ..SupportConfig::default()
        })
    }
}

#[derive(Args)]
pub struct SupportArgs {
    /// Scene folder.
    scene: PathBuf,
    #[arg(long, value_enum)]
    predictor: PredictorName,
    #[command(flatten)]
    config: ConfigArgs,
    /// Print one JSON document instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct EvalArgs {
    /// Scene folders; plain files among them (a shell glob's stray README) are skipped.
    #[arg(required = true)]
    scenes: Vec<PathBuf>,
    #[arg(long, value_enum)]
    predictor: PredictorName,
    #[command(flatten)]
    config: ConfigArgs,
    /// Print one JSON document instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct PredictArgs {
    /// Scene folder.
    scene: PathBuf,
    /// The object to pull out.
    #[arg(long)]
    target: ObjectId,
    #[arg(long, value_enum)]
    predictor: PredictorName,
    /// Where to write the heatmap: 16-bit grey PNG, value = probability x 65535.
    #[arg(long)]
    out: PathBuf,
}

fn relation_json(r: &InferredRelation) -> Value {
    json!({
        "supporter": r.supporter,
        "supported": r.supported,
        "score": round4(r.score),
        "iou": round4(r.iou),
        "heat": round4(r.heat),
        "mutual": r.mutual,
    })
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

pub fn support(args: &SupportArgs) -> Result<()> {
    let predictor = args.predictor.build()?;
    let config = args.config.config()?;
    let scene = scene::load(&args.scene)?;
    let bar = crate::progress::spinner(format!(
        "predicting {} collapses ({})",
        scene.objects.len(),
        predictor.name()
    ));
    let analysis = analyse(&scene, predictor.as_ref(), &config)
        .with_context(|| format!("cannot analyse {}", args.scene.display()))?;
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&support_json(predictor.name(), &analysis))?
        );
    } else {
        print!(
            "{}",
            support_table(&args.scene, predictor.name(), &analysis)
        );
    }
    Ok(())
}

fn support_json(predictor: &str, a: &Analysis) -> Value {
    json!({
        "predictor": predictor,
        "relations": a.inference.relations.iter().map(relation_json).collect::<Vec<_>>(),
        "mutual_dropped": a.inference.mutual_dropped.iter().map(relation_json).collect::<Vec<_>>(),
        "order": a.order,
        "free": a.graph.free(),
        "cycles": a.graph.cycles(),
        "cycles_broken": a.cycles_broken.iter()
            .map(|(s, t, score)| json!({"supporter": s, "supported": t, "score": round4(*score)}))
            .collect::<Vec<_>>(),
    })
}

fn support_table(dir: &Path, predictor: &str, a: &Analysis) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} ({predictor}): {} support relations",
        dir.display(),
        a.inference.relations.len()
    );
    for r in &a.inference.relations {
        let _ = writeln!(
            out,
            "  {} supports {}  score {:.3}{}",
            r.supporter,
            r.supported,
            r.score,
            if r.mutual { "  (mutual)" } else { "" }
        );
    }
    for r in &a.inference.mutual_dropped {
        let _ = writeln!(
            out,
            "  ({} supports {}, score {:.3}: the weaker side of a mutual pair, set aside)",
            r.supporter, r.supported, r.score
        );
    }
    for (s, t, score) in &a.cycles_broken {
        let _ = writeln!(out, "  cycle broken at {s} supports {t} (score {score:.3})");
    }
    let order: Vec<String> = a.order.iter().map(ToString::to_string).collect();
    let _ = writeln!(out, "safe extraction order: {}", order.join(", "));
    let free: Vec<String> = a.graph.free().iter().map(ToString::to_string).collect();
    let _ = writeln!(out, "free to pull now: {}", free.join(", "));
    out
}

/// One scene's evaluation.
struct SceneEval {
    path: PathBuf,
    relations: cairn_core::support::eval::PrecisionRecall,
    /// Heatmap metrics against the physics ground truth, mean over targets; None without boxes.
    heatmap: Option<HeatmapMetrics>,
}

fn evaluate(
    path: &Path,
    scene: &Scene,
    predictor: &dyn CollapsePredictor,
    config: &SupportConfig,
) -> Result<SceneEval> {
    let analysis = analyse(scene, predictor, config)
        .with_context(|| format!("cannot analyse {}", path.display()))?;
    let hypothesis = analysis
        .inference
        .detected()
        .into_iter()
        .map(|r| (r.supporter, r.supported));
    let truth = scene.support.iter().map(|r| (r.supporter, r.supported));
    let relations = precision_recall(hypothesis, truth);
    let heatmap = if scene.objects_without_boxes().is_empty() {
        // The same definition of "moved" as the scenes' ground truth.
        let truth = GroundTruthParams::default();
        let masks = collapse_masks(scene, &truth.sim, truth.displacement_threshold)?;
        let per_target: Vec<HeatmapMetrics> = analysis
            .predictions
            .iter()
            .zip(&masks)
            .map(|(p, (_, truth))| {
                Counts::of(&p.heatmap, truth, config.collapse_threshold).metrics()
            })
            .collect();
        HeatmapMetrics::mean(&per_target)
    } else {
        None
    };
    Ok(SceneEval {
        path: path.to_path_buf(),
        relations,
        heatmap,
    })
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let predictor = args.predictor.build()?;
    let config = args.config.config()?;
    let dirs: Vec<&PathBuf> = args
        .scenes
        .iter()
        .filter(|p| {
            let keep = !p.is_file();
            if !keep {
                tracing::warn!("skipping {}: a file, not a scene folder", p.display());
            }
            keep
        })
        .collect();
    if dirs.is_empty() {
        bail!("no scene folders among the arguments");
    }
    let bar = ProgressBar::new(dirs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} scenes {msg}")
            .expect("static template is valid"),
    );
    let mut results = Vec::with_capacity(dirs.len());
    for dir in dirs {
        bar.set_message(dir.display().to_string());
        let scene = scene::load(dir)?;
        results.push(evaluate(dir, &scene, predictor.as_ref(), &config)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&eval_json(predictor.name(), &results))?
        );
    } else {
        print!("{}", eval_table(predictor.name(), &results));
    }
    Ok(())
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

fn metrics_json(m: &HeatmapMetrics) -> Value {
    json!({
        "pixel_accuracy": round4(m.pixel_accuracy),
        "iou": round4(m.iou),
        "precision": round4(m.precision),
    })
}

fn eval_json(predictor: &str, results: &[SceneEval]) -> Value {
    let scenes: Vec<Value> = results
        .iter()
        .map(|r| {
            json!({
                "scene": r.path.display().to_string(),
                "precision": round4(r.relations.precision),
                "recall": round4(r.relations.recall),
                "matched": r.relations.matched,
                "inferred": r.relations.hypothesised,
                "ground_truth": r.relations.truth,
                "heatmap": r.heatmap.as_ref().map(metrics_json),
            })
        })
        .collect();
    let heat: Vec<HeatmapMetrics> = results.iter().filter_map(|r| r.heatmap).collect();
    json!({
        "predictor": predictor,
        "scenes": scenes,
        "mean_precision": round4(mean(results.iter().map(|r| r.relations.precision))),
        "mean_recall": round4(mean(results.iter().map(|r| r.relations.recall))),
        "heatmap": HeatmapMetrics::mean(&heat).as_ref().map(metrics_json),
    })
}

/// Paper 000 Table 2's layout: one column per scene, rows for precision and recall, then the
/// mean; ten scenes to a block. Heatmap metrics follow.
fn eval_table(predictor: &str, results: &[SceneEval]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Support relations ({predictor}) against each scene's ground truth\n"
    );
    for (block, chunk) in results.chunks(10).enumerate() {
        let mut head = format!("{:<8}", "Scene");
        let mut prec = format!("{:<8}", "Prec");
        let mut rec = format!("{:<8}", "Rec");
        for (i, r) in chunk.iter().enumerate() {
            let _ = write!(head, "{:>7}", format!("S{}", block * 10 + i + 1));
            let _ = write!(prec, "{:>7.3}", r.relations.precision);
            let _ = write!(rec, "{:>7.3}", r.relations.recall);
        }
        if (block + 1) * 10 >= results.len() {
            let _ = write!(head, "{:>7}", "Mean");
            let _ = write!(
                prec,
                "{:>7.3}",
                mean(results.iter().map(|r| r.relations.precision))
            );
            let _ = write!(
                rec,
                "{:>7.3}",
                mean(results.iter().map(|r| r.relations.recall))
            );
        }
        let _ = writeln!(out, "{head}\n{prec}\n{rec}\n");
    }
    let heat: Vec<HeatmapMetrics> = results.iter().filter_map(|r| r.heatmap).collect();
    if let Some(m) = HeatmapMetrics::mean(&heat) {
        let _ = writeln!(
            out,
            "Heatmaps against physics ground truth (mean over {} scenes, every object as target):\n  pixel accuracy {:.3}  IoU {:.3}  precision {:.3}\n",
            heat.len(),
            m.pixel_accuracy,
            m.iou,
            m.precision
        );
    }
    for (i, r) in results.iter().enumerate() {
        let _ = writeln!(
            out,
            "S{:<3} {}  ({} of {} inferred relations true, {} in ground truth)",
            i + 1,
            r.path.display(),
            r.relations.matched,
            r.relations.hypothesised,
            r.relations.truth
        );
    }
    out
}

pub fn predict(args: &PredictArgs) -> Result<()> {
    let predictor = args.predictor.build()?;
    let scene = scene::load(&args.scene)?;
    let heat = predictor
        .predict(&scene, args.target)
        .with_context(|| format!("cannot predict for {}", args.scene.display()))?;
    let raw: Vec<u16> = heat
        .as_raw()
        .iter()
        .map(|p| (p.clamp(0.0, 1.0) * 65535.0).round() as u16)
        .collect();
    let img = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(heat.width(), heat.height(), raw)
        .expect("sized like the heatmap");
    let mut bytes = Vec::new();
    image::DynamicImage::ImageLuma16(img)
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .context("cannot encode the heatmap")?;
    cairn_core::io::write_atomic(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    Ok(())
}
