//! `cairn build` and `cairn generate`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use cairn_core::render::Sensor;
use cairn_core::scene;
use cairn_core::synth::{
    self, Arrangement, BuildOptions, GenerateOptions, build_scene, load_boxes,
};
use clap::Args;

use crate::progress::spinner;

#[derive(Args)]
pub struct ImageArgs {
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, value_parser = crate::args::image_side())]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480, value_parser = crate::args::image_side())]
    height: u32,
    /// Seed of the depth sensor's noise; alone, it picks the Kinect-class profile.
    #[arg(long, value_name = "SEED")]
    noise: Option<u64>,
    /// The depth camera to imitate: ideal, kinect, structured-light or active-stereo. Without
    /// it (and without --noise) depth is exact.
    #[arg(long)]
    sensor: Option<Sensor>,
}

impl ImageArgs {
    /// The build's options; `scene_seed` seeds the sensor when --noise does not.
    fn options(&self, settle: bool, scene_seed: u64) -> BuildOptions {
        let sensor = match (self.sensor, self.noise) {
            (None, None) => Sensor::Ideal,
            (None, Some(_)) => Sensor::Kinect,
            (Some(s), _) => s,
        };
        BuildOptions {
            settle,
            width: self.width,
            height: self.height,
            sensor: sensor.model(self.noise.unwrap_or(scene_seed)),
            ..BuildOptions::default()
        }
    }
}

#[derive(Args)]
pub struct BuildArgs {
    /// BOXES.json: the shelf and the boxes in it (mm, XYZ Euler degrees).
    #[arg(long)]
    boxes: PathBuf,
    /// Scene folder to write.
    #[arg(long)]
    out: PathBuf,
    /// Render the boxes where they are given, without letting physics settle them.
    #[arg(long)]
    no_settle: bool,
    #[command(flatten)]
    image: ImageArgs,
}

#[derive(Args)]
pub struct GenerateArgs {
    /// shelved, stacked or random.
    #[arg(long)]
    arrangement: Arrangement,
    /// Number of objects (the papers use 5 to 10).
    #[arg(long, value_parser = crate::args::objects())]
    objects: usize,
    #[arg(long)]
    seed: u64,
    /// Give half of the objects random poses (paper 001's disorganized scenes).
    #[arg(long)]
    disorganized: bool,
    /// Scene folder to write.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    image: ImageArgs,
}

pub fn build(args: &BuildArgs) -> Result<()> {
    let spec = load_boxes(&args.boxes).map_err(scene::SceneError::Invalid)?;
    let bar = spinner(format!("building {} boxes", spec.boxes.len()));
    let scene = build_scene(&spec, &args.image.options(!args.no_settle, 0))
        .with_context(|| format!("cannot build a scene from {}", args.boxes.display()))?;
    bar.finish_and_clear();
    save(&scene, &args.out)
}

pub fn generate(args: &GenerateArgs) -> Result<()> {
    let opts = GenerateOptions {
        arrangement: args.arrangement,
        objects: args.objects,
        seed: args.seed,
        disorganized: args.disorganized,
        build: args.image.options(true, args.seed),
    };
    let bar = spinner(format!(
        "generating a {} scene of {} objects",
        args.arrangement, args.objects
    ));
    let scene = synth::generate(&opts)?;
    bar.finish_and_clear();
    save(&scene, &args.out)
}

fn save(scene: &scene::Scene, out: &std::path::Path) -> Result<()> {
    scene::save(scene, out)?;
    tracing::info!(
        "wrote {} ({} objects, {} support relations)",
        out.display(),
        scene.objects.len(),
        scene.support.len()
    );
    Ok(())
}
