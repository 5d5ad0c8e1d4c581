//! `cairn record`: scenes and their plans into a Rerun recording, or live to a viewer.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use cairn_app::record::{self, Input, Options};
use cairn_core::plan;
use cairn_core::scene;
use clap::Args;

use crate::support::PredictorName;

#[derive(Args)]
pub struct RecordArgs {
    /// Scene folders.
    #[arg(required = true)]
    scenes: Vec<PathBuf>,
    /// The .rrd file to write.
    #[arg(long, required_unless_present = "connect")]
    out: Option<PathBuf>,
    /// Stream to a running Rerun viewer instead (its gRPC address; the viewer's default if
    /// none is given).
    #[arg(long, num_args = 0..=1, default_missing_value = "", conflicts_with = "out")]
    connect: Option<String>,
    /// A plan to record on the `step` timeline, for the scene it names (its `scene` field, or
    /// the only scene). Give it once per scene.
    #[arg(long)]
    plan: Vec<PathBuf>,
    /// The collapse predictor for the heatmaps and the support graph.
    #[arg(long, value_enum, default_value = "geometric")]
    predictor: PredictorName,
    /// The new object for the placement candidates, W x H in mm.
    #[arg(long, default_value = "40x120", value_parser = crate::plan::parse_size)]
    size: (f64, f64),
    /// The finger margin g for the candidates, mm.
    #[arg(long, default_value_t = 10.0, value_parser = crate::args::millimetres_or_zero)]
    margin: f64,
}

/// The scene a plan belongs to: the one it names, by path or by folder name.
fn owner(plan_scene: &str, scenes: &[PathBuf]) -> Option<usize> {
    let named = Path::new(plan_scene);
    scenes.iter().position(|s| s == named).or_else(|| {
        scenes
            .iter()
            .position(|s| s.file_name() == named.file_name())
    })
}

pub fn run(args: &RecordArgs) -> Result<()> {
    let start = std::time::Instant::now();
    // Everything is read and checked before anything is written.
    let mut inputs = Vec::with_capacity(args.scenes.len());
    for dir in &args.scenes {
        let scene = scene::load(dir)?;
        inputs.push(Input {
            name: record::entity_name(dir),
            scene: Arc::new(scene),
            plan: None,
        });
    }
    let mut names: Vec<&str> = inputs.iter().map(|i| i.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        bail!(
            "two scenes are both named '{}'; record them separately",
            w[0]
        );
    }
    for path in &args.plan {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let parsed = plan::Plan::from_json(&text, path)?;
        let k = if args.scenes.len() == 1 {
            0
        } else {
            owner(&parsed.scene, &args.scenes).with_context(|| {
                format!(
                    "{}: scene: names '{}', which is not among the scenes recorded",
                    path.display(),
                    parsed.scene
                )
            })?
        };
        let checked = plan::load(path, &inputs[k].scene)?;
        if inputs[k].plan.replace(checked).is_some() {
            bail!(
                "{}: a second plan for scene {}",
                path.display(),
                args.scenes[k].display()
            );
        }
    }
    let opts = Options {
        predictor: Arc::from(args.predictor.build()?),
        candidate: (args.size.0, args.size.1, args.margin),
        cloud_stride: 4,
    };
    let bar = indicatif::ProgressBar::new(inputs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} scenes ({elapsed})")
            .expect("static template is valid"),
    );
    let tick = || bar.inc(1);
    let summary = match (&args.out, &args.connect) {
        (Some(out), _) => record::save(out, &inputs, &opts, &tick)?,
        (None, Some(url)) => record::connect(
            (!url.is_empty()).then_some(url.as_str()),
            &inputs,
            &opts,
            &tick,
        )?,
        (None, None) => bail!("give --out FILE.rrd or --connect"),
    };
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    match &args.out {
        Some(out) => {
            let mb = std::fs::metadata(out).map_or(0.0, |m| m.len() as f64 / 1e6);
            eprintln!(
                "recorded {} ({} objects, {} plan steps) to {} in {seconds:.1} s: {mb:.2} MB, {:.2} MB per scene",
                count(summary.scenes, "scene"),
                summary.objects,
                summary.steps,
                out.display(),
                mb / summary.scenes as f64
            );
        }
        None => eprintln!(
            "streamed {} ({} plan steps) to the viewer in {seconds:.1} s",
            count(summary.scenes, "scene"),
            summary.steps
        ),
    }
    Ok(())
}

fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}
