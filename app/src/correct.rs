//! `cairn correct`: an operator's corrections to a scene's segmentation, from a file, applied
//! to the scene folder with their provenance. The workbench applies the same corrections.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use cairn_core::perception::SegmentParams;
use cairn_core::perception::correct::{Correction, correct, record};
use cairn_core::scene;
use clap::Args;
use serde_json::json;

#[derive(Args)]
pub struct CorrectArgs {
    /// Scene folder whose masks are corrected.
    scene: PathBuf,
    /// The corrections, a JSON list applied in order (docs/import.md): merge, split, erase,
    /// paint, delete, label.
    #[arg(long)]
    edits: PathBuf,
    /// Who made them, kept with each correction in the scene.
    #[arg(long, env = "USER", default_value = "operator")]
    by: String,
    /// Write the corrected scene here instead of over the one read.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &CorrectArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.edits)
        .with_context(|| format!("cannot read {}", args.edits.display()))?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let edits: Vec<Correction> = serde_path_to_error::deserialize(de)
        .map_err(|e| anyhow::anyhow!("{}: {}: {}", args.edits.display(), e.path(), e.inner()))?;
    let mut scene = scene::load(&args.scene)?;
    let params = SegmentParams::default();
    let at = chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true);
    let mut made = Vec::new();
    for (k, edit) in edits.iter().enumerate() {
        // All or nothing: a refused correction leaves the folder as it was.
        match correct(&mut scene, edit, &params) {
            Ok(id) => made.extend(id),
            Err(e) => bail!("{}: [{k}]: {e}; nothing was written", args.edits.display()),
        }
    }
    record(&mut scene, &edits, &args.by, &at);
    let out = args.out.as_ref().unwrap_or(&args.scene);
    scene::save(&scene, out).with_context(|| format!("cannot write {}", out.display()))?;
    if args.json {
        let doc = json!({
            "scene": out.display().to_string(),
            "corrections": edits.len(),
            "made": made,
            "objects": scene.objects.iter().map(|o| json!({
                "id": o.id,
                "label": o.label,
                "bbox": [o.bbox.x, o.bbox.y, o.bbox.width, o.bbox.height],
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{}: {} corrections, {} objects",
            out.display(),
            edits.len(),
            scene.objects.len()
        );
    }
    Ok(())
}
