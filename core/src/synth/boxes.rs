//! BOXES.json: a hand-written list of boxes in a shelf, the input of `cairn build`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::scene::format::{BoxJson, ShelfJson};
use crate::scene::{ObjectId, OrientedBox, Problem, Shelf};

/// A box to place: id, label and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecBox {
    pub id: ObjectId,
    pub label: String,
    pub geometry: OrientedBox,
}

/// A shelf and the boxes in it, in memory units (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxesSpec {
    pub shelf: Shelf,
    pub boxes: Vec<SpecBox>,
}

impl BoxesSpec {
    pub fn geometry(&self) -> Vec<(ObjectId, OrientedBox)> {
        self.boxes.iter().map(|b| (b.id, b.geometry)).collect()
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxesFile {
    #[serde(default)]
    shelf: ShelfJson,
    boxes: Vec<BoxEntry>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxEntry {
    id: ObjectId,
    size: [f64; 3],
    center: [f64; 3],
    #[serde(default)]
    rotation: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    label: Option<String>,
}

/// Reads and validates a BOXES.json file, reporting every problem with its field.
pub fn load_boxes(path: &Path) -> Result<BoxesSpec, Vec<Problem>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        let message = match e.kind() {
            std::io::ErrorKind::NotFound => "missing".to_string(),
            _ => format!("unreadable: {e}"),
        };
        vec![Problem {
            file: path.to_path_buf(),
            field: String::new(),
            message,
        }]
    })?;
    parse_boxes(&text, path)
}

/// Parses BOXES.json text; `origin` names it in problems.
pub fn parse_boxes(text: &str, origin: &Path) -> Result<BoxesSpec, Vec<Problem>> {
    let mut de = serde_json::Deserializer::from_str(text);
    let file: BoxesFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        vec![Problem {
            file: origin.to_path_buf(),
            field: if field == "." { String::new() } else { field },
            message: e.into_inner().to_string(),
        }]
    })?;
    parse(file, origin)
}

fn parse(file: BoxesFile, path: &Path) -> Result<BoxesSpec, Vec<Problem>> {
    let mut problems = Vec::new();
    let mut push = |field: String, message: String| {
        problems.push(Problem {
            file: path.to_path_buf(),
            field,
            message,
        })
    };
    let mut shelf_problems = Vec::new();
    file.shelf.check(path, "shelf", &mut shelf_problems);
    let shelf = file.shelf.to_shelf();
    if file.boxes.is_empty() {
        push("boxes".into(), "lists no boxes".into());
    }
    let mut seen = BTreeMap::new();
    let mut boxes = Vec::new();
    let mut box_problems = Vec::new();
    for (i, b) in file.boxes.iter().enumerate() {
        if b.id == 0 {
            push(
                format!("boxes[{i}].id"),
                "ids start at 1; 0 is the background".into(),
            );
        } else if let Some(first) = seen.insert(b.id, i) {
            push(
                format!("boxes[{i}].id"),
                format!("duplicate id {} (also boxes[{first}])", b.id),
            );
        }
        let json = BoxJson {
            size: b.size,
            center: b.center,
            rotation: b.rotation,
        };
        let before = box_problems.len();
        json.check(path, &format!("boxes[{i}]"), &mut box_problems);
        if box_problems.len() == before && shelf_problems.is_empty() {
            let geometry = json.to_box();
            if !shelf.contains(&geometry.center, 0.0) {
                push(
                    format!("boxes[{i}].center"),
                    format!(
                        "{:?} mm lies outside the {} x {} x {} mm shelf",
                        b.center, file.shelf.width, file.shelf.depth, file.shelf.height
                    ),
                );
            }
            boxes.push(SpecBox {
                id: b.id,
                label: b.label.clone().unwrap_or_else(|| format!("box-{}", b.id)),
                geometry,
            });
        }
    }
    problems.extend(shelf_problems);
    problems.extend(box_problems);
    if problems.is_empty() {
        boxes.sort_by_key(|b| b.id);
        Ok(BoxesSpec { shelf, boxes })
    } else {
        Err(problems)
    }
}

/// BOXES.json text for a spec, in the file's units.
pub fn to_boxes_json(spec: &BoxesSpec) -> String {
    let file = BoxesFile {
        shelf: ShelfJson::from_shelf(&spec.shelf),
        boxes: spec
            .boxes
            .iter()
            .map(|b| {
                let g = BoxJson::from_box(&b.geometry);
                BoxEntry {
                    id: b.id,
                    size: g.size,
                    center: g.center,
                    rotation: g.rotation,
                    label: Some(b.label.clone()),
                }
            })
            .collect(),
    };
    let mut text = serde_json::to_string_pretty(&file).expect("boxes JSON always serialises");
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin() -> &'static Path {
        Path::new("BOXES.json")
    }

    #[test]
    fn reads_the_documented_example() {
        let spec = parse_boxes(
            r#"{"shelf": {"width": 330, "depth": 280, "height": 330},
                "boxes": [{"id": 1, "size": [100, 80, 60], "center": [120, 140, 30],
                           "rotation": [0, 0, 0], "label": "box-a"}]}"#,
            origin(),
        )
        .unwrap();
        assert_eq!(spec.boxes.len(), 1);
        let b = &spec.boxes[0];
        assert_eq!(b.label, "box-a");
        assert!((b.geometry.center.x - 0.12).abs() < 1e-12);
        assert!((b.geometry.size.z - 0.06).abs() < 1e-12);
    }

    #[test]
    fn shelf_and_label_are_optional() {
        let spec = parse_boxes(
            r#"{"boxes": [{"id": 4, "size": [50, 50, 50], "center": [100, 100, 25]}]}"#,
            origin(),
        )
        .unwrap();
        assert_eq!(spec.shelf, Shelf::default());
        assert_eq!(spec.boxes[0].label, "box-4");
    }

    #[test]
    fn reports_every_bad_field() {
        let problems = parse_boxes(
            r#"{"boxes": [{"id": 1, "size": [0, 50, 50], "center": [100, 100, 25]},
                          {"id": 1, "size": [50, 50, 50], "center": [900, 100, 25]}]}"#,
            origin(),
        )
        .unwrap_err();
        let text: Vec<String> = problems.iter().map(ToString::to_string).collect();
        assert_eq!(problems.len(), 3, "{text:?}");
        assert!(
            text.iter()
                .any(|t| t.contains("boxes[1].id") && t.contains("duplicate"))
        );
        assert!(text.iter().any(|t| t.contains("boxes[0].size")));
        assert!(
            text.iter()
                .any(|t| t.contains("boxes[1].center") && t.contains("outside"))
        );
    }

    #[test]
    fn names_the_field_of_a_type_error() {
        let problems = parse_boxes(
            r#"{"boxes": [{"id": 1, "size": [50, "x", 50], "center": [1, 1, 1]}]}"#,
            origin(),
        )
        .unwrap_err();
        assert!(
            problems[0].field.starts_with("boxes[0].size"),
            "{:?}",
            problems[0]
        );
    }

    #[test]
    fn round_trips_through_text() {
        let text = r#"{"boxes": [{"id": 2, "size": [50, 60, 70], "center": [100, 100, 35],
                       "rotation": [0, 10, 20], "label": "x"}]}"#;
        let spec = parse_boxes(text, origin()).unwrap();
        let again = parse_boxes(&to_boxes_json(&spec), origin()).unwrap();
        assert_eq!(to_boxes_json(&spec), to_boxes_json(&again));
    }
}
