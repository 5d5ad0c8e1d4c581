//! Data flows one way (ARCHITECTURE.md): each module uses only the modules listed before it
//! here. Read off the source, so that an import against the flow fails a test, not a review.

use std::collections::BTreeSet;
use std::path::Path;

/// The modules from the bottom up. `plan::benchmark` generates its scenes with `synth`, which
/// is why synth comes before plan.
const LAYERS: &[&str] = &[
    "io",
    "scene",
    "render",
    "sim",
    "grasp",
    "collapse",
    "support",
    "perception",
    "synth",
    "plan",
    "robot",
];

/// The source files of a module (`name.rs`, or every file under `name/`).
fn sources(src: &Path, name: &str) -> Vec<std::path::PathBuf> {
    let file = src.join(format!("{name}.rs"));
    if file.is_file() {
        return vec![file];
    }
    let mut found = Vec::new();
    let mut stack = vec![src.join(name)];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                found.push(path);
            }
        }
    }
    found
}

/// The crate modules a file's code (before its tests) names as `crate::module`.
fn uses(text: &str) -> BTreeSet<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut used = BTreeSet::new();
    for (at, _) in code.match_indices("crate::") {
        let name: String = code[at + 7..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        used.insert(name);
    }
    // `use crate::{a, b::{c, d}}` names several at once: the first name of each item at the
    // group's top level.
    for (at, _) in code.match_indices("crate::{") {
        let mut top = String::new();
        let mut depth = 0usize;
        for c in code[at + 8..].chars() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => break,
                '}' => depth -= 1,
                c if depth == 0 => top.push(c),
                _ => {}
            }
        }
        for item in top.split(',') {
            let name: String = item
                .trim()
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            used.insert(name);
        }
    }
    used.retain(|n| !n.is_empty());
    used
}

#[test]
fn every_module_uses_only_the_modules_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut against = Vec::new();
    for (rank, module) in LAYERS.iter().enumerate() {
        for file in sources(&src, module) {
            let text = std::fs::read_to_string(&file).unwrap();
            for used in uses(&text) {
                match LAYERS.iter().position(|m| *m == used) {
                    Some(r) if r > rank => against.push(format!(
                        "{} uses crate::{used}",
                        file.strip_prefix(&src).unwrap().display()
                    )),
                    // Itself, a module below, or an item of the crate's root.
                    _ => {}
                }
            }
        }
    }
    assert!(
        against.is_empty(),
        "imports against the flow:\n{}",
        against.join("\n")
    );
}

#[test]
fn every_module_of_the_crate_has_a_layer() {
    let lib = include_str!("lib.rs");
    for line in lib.lines() {
        if let Some(name) = line.strip_prefix("pub mod ") {
            let name = name.trim_end_matches(';');
            assert!(LAYERS.contains(&name), "{name} is not in LAYERS");
        }
    }
}

#[test]
fn an_import_against_the_flow_is_seen() {
    let used = uses(
        "use crate::{scene::{Scene, Camera}, plan::Plan, io};\nfn f() { crate::robot::x(); }\n#[cfg(test)]\nuse crate::synth;",
    );
    assert_eq!(
        used.into_iter().collect::<Vec<_>>(),
        ["io", "plan", "robot", "scene"]
    );
}

/// Perception's stages from the bottom up (ARCHITECTURE.md): each file uses only the stages
/// before it, so the pipeline reads in one direction and no two stages import each other.
const PERCEPTION_STAGES: &[&str] = &[
    "lens",
    "depth",
    "bag",
    "resolution",
    "cloud",
    "shelf",
    "plane",
    "obb",
    "params",
    "organize",
    "backdrop",
    "cluster",
    "learned",
    "patch",
    "colour",
    "flush",
    "occlusion",
    "grow",
    "join",
    "boxes",
    "segment",
    "evaluate",
    "correct",
];

/// The sibling modules a perception file's code (before its tests) names as `super::stage`.
fn stage_uses(text: &str) -> BTreeSet<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    code.match_indices("super::")
        .map(|(at, _)| {
            code[at + 7..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect::<String>()
        })
        .filter(|n| !n.is_empty())
        .collect()
}

#[test]
fn every_perception_stage_uses_only_the_stages_before_it() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/perception");
    let mut against = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let stage = path.file_stem().unwrap().to_string_lossy().into_owned();
        if stage == "mod" {
            continue;
        }
        let rank = PERCEPTION_STAGES
            .iter()
            .position(|s| *s == stage)
            .unwrap_or_else(|| panic!("perception/{stage}.rs is not in PERCEPTION_STAGES"));
        let text = std::fs::read_to_string(&path).unwrap();
        for used in stage_uses(&text) {
            if let Some(r) = PERCEPTION_STAGES.iter().position(|s| *s == used)
                && r >= rank
                && used != stage
            {
                against.push(format!("perception/{stage}.rs uses super::{used}"));
            }
        }
    }
    assert!(
        against.is_empty(),
        "stages used against the flow:\n{}",
        against.join("\n")
    );
}
