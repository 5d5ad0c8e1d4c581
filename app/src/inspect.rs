//! `cairn inspect`: a scene's objects and ground truth, as a table or as JSON.

use std::path::Path;

use anyhow::Result;
use cairn_core::scene::format::BoxJson;
use cairn_core::scene::{self, Provenance, Scene};
use serde_json::{Value, json};

pub fn run(dir: &Path, as_json: bool) -> Result<()> {
    let scene = scene::load(dir)?;
    if as_json {
        println!("{}", serde_json::to_string_pretty(&to_json(&scene))?);
    } else {
        print!("{}", table(dir, &scene));
    }
    Ok(())
}

pub fn to_json(scene: &Scene) -> Value {
    let objects: Vec<Value> = scene
        .objects
        .iter()
        .map(|o| {
            let mut v = json!({
                "id": o.id,
                "label": o.label,
                "bbox": [o.bbox.x, o.bbox.y, o.bbox.width, o.bbox.height],
            });
            if let Some(b) = &o.box3d {
                v["box3d"] = serde_json::to_value(BoxJson::from_box(b)).expect("plain numbers");
            }
            v
        })
        .collect();
    let support: Vec<Value> = scene
        .support
        .iter()
        .map(|r| {
            json!({
                "supporter": r.supporter,
                "supported": r.supported,
                "provenance": provenance_name(&r.provenance),
            })
        })
        .collect();
    json!({
        "width": scene.camera.width,
        "height": scene.camera.height,
        "shelf": {
            "width": scene.shelf.width * 1000.0,
            "depth": scene.shelf.depth * 1000.0,
            "height": scene.shelf.height * 1000.0,
        },
        "objects": objects,
        "support": support,
        "metadata": scene.metadata,
    })
}

fn provenance_name(p: &Provenance) -> String {
    match p {
        Provenance::Physics { .. } => "physics".to_string(),
        Provenance::Annotated { by, at } => format!("annotated by {by} at {}", at.to_rfc3339()),
    }
}

fn table(dir: &Path, scene: &Scene) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let s = &scene.shelf;
    let _ = writeln!(
        out,
        "{}: {}x{} px, shelf {:.0} x {:.0} x {:.0} mm{}",
        dir.display(),
        scene.camera.width,
        scene.camera.height,
        s.width * 1000.0,
        s.depth * 1000.0,
        s.height * 1000.0,
        if scene.rgb.is_some() {
            ", with colour"
        } else {
            ""
        }
    );
    if !scene.metadata.is_empty() {
        let facts: Vec<String> = scene
            .metadata
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        let _ = writeln!(out, "metadata: {}", facts.join(" "));
    }
    let _ = writeln!(out, "\n{} objects:", scene.objects.len());
    let _ = writeln!(
        out,
        "  {:>3}  {:<12} {:<22} {:<26} {:<22}",
        "id", "label", "bbox x,y,w,h (px)", "centre x,y,z (mm)", "size (mm)"
    );
    for o in &scene.objects {
        let b = &o.bbox;
        let bbox = format!("{},{},{},{}", b.x, b.y, b.width, b.height);
        let (centre, size) = match &o.box3d {
            Some(g) => {
                let j = BoxJson::from_box(g);
                (
                    format!("{:.1},{:.1},{:.1}", j.center[0], j.center[1], j.center[2]),
                    format!("{:.0}x{:.0}x{:.0}", j.size[0], j.size[1], j.size[2]),
                )
            }
            None => ("-".to_string(), "-".to_string()),
        };
        let _ = writeln!(
            out,
            "  {:>3}  {:<12} {:<22} {:<26} {:<22}",
            o.id, o.label, bbox, centre, size
        );
    }
    let _ = writeln!(
        out,
        "\n{} support relations (ground truth):",
        scene.support.len()
    );
    for r in &scene.support {
        let _ = writeln!(
            out,
            "  {} supports {}  ({})",
            r.supporter,
            r.supported,
            provenance_name(&r.provenance)
        );
    }
    out
}
