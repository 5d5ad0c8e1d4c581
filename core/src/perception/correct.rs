//! Corrections an operator makes to a segmentation: merge two objects, cut one in two, erase
//! pixels, outline an object the segmentation missed, delete a false one, name one. Each works
//! on the instance masks alone; [`refresh`] then derives the objects' 2D and 3D boxes from the
//! corrected masks, so nothing downstream can disagree with them. The workbench and
//! `cairn correct` both apply them here, and the scene records each one (`masks_provenance`).

use serde::{Deserialize, Serialize};

use super::SegmentParams;
use super::segment::boxes_of_masks;
use crate::scene::{DepthImage, LabelImage, Object, ObjectId, Scene, mask_boxes};

/// A point in image pixels (x right, y down).
pub type Pixel = [f64; 2];

/// One correction, as a scene's provenance records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Correction {
    /// `from`'s pixels become `into`'s.
    Merge { into: ObjectId, from: ObjectId },
    /// The line through `from` and `to` cuts `object`: its pixels right of the line (seen from
    /// `from` towards `to`, image y down) become a new object.
    Split {
        object: ObjectId,
        from: Pixel,
        to: Pixel,
    },
    /// Pixels inside `outline` become background: all of them, or `object`'s only.
    Erase {
        outline: Vec<Pixel>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        object: Option<ObjectId>,
    },
    /// Pixels with a return inside `outline` become `object`'s (a new object without one),
    /// whatever they were.
    Paint {
        outline: Vec<Pixel>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        object: Option<ObjectId>,
    },
    /// `object` is no object.
    Delete { object: ObjectId },
    /// `object`'s label.
    Label { object: ObjectId, label: String },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    #[error("object {0}: no such object in the masks")]
    NoSuchObject(ObjectId),
    #[error("merge: an object cannot be merged into itself ({0})")]
    MergeIntoItself(ObjectId),
    #[error("split: the cut's two ends are the same point")]
    ZeroCut,
    #[error("split: the cut leaves all of object {0} on one side")]
    CutMissesObject(ObjectId),
    #[error("outline: needs at least 3 points, got {0}")]
    ShortOutline(usize),
    #[error("outline: a point is not a finite pixel position")]
    BadPoint,
    #[error("{0}: the outline holds no pixel that it could change")]
    EmptyOutline(&'static str),
    #[error("no object id is left (all {} are taken)", ObjectId::MAX)]
    NoIdLeft,
}

fn has(masks: &LabelImage, id: ObjectId) -> bool {
    id != 0 && masks.as_raw().contains(&id)
}

fn fresh_id(masks: &LabelImage) -> Result<ObjectId, CorrectionError> {
    let max = masks.as_raw().iter().copied().max().unwrap_or(0);
    max.checked_add(1).ok_or(CorrectionError::NoIdLeft)
}

fn check_outline(outline: &[Pixel]) -> Result<(), CorrectionError> {
    if outline.len() < 3 {
        return Err(CorrectionError::ShortOutline(outline.len()));
    }
    if outline.iter().flatten().any(|v| !v.is_finite()) {
        return Err(CorrectionError::BadPoint);
    }
    Ok(())
}

/// Whether pixel centre `p` lies inside `outline` (even-odd rule).
fn inside(outline: &[Pixel], p: Pixel) -> bool {
    let mut odd = false;
    let mut j = outline.len() - 1;
    for i in 0..outline.len() {
        let (a, b) = (outline[i], outline[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                odd = !odd;
            }
        }
        j = i;
    }
    odd
}

/// The pixels inside `outline`, as indices into the image.
fn pixels_inside(outline: &[Pixel], width: u32, height: u32) -> Vec<usize> {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in outline {
        (x0, y0, x1, y1) = (x0.min(p[0]), y0.min(p[1]), x1.max(p[0]), y1.max(p[1]));
    }
    let clamp = |v: f64, n: u32| v.clamp(0.0, f64::from(n.saturating_sub(1))) as u32;
    let mut out = Vec::new();
    if x1 < 0.0 || y1 < 0.0 || x0 > f64::from(width) || y0 > f64::from(height) {
        return out;
    }
    for y in clamp(y0.floor(), height)..=clamp(y1.ceil(), height) {
        for x in clamp(x0.floor(), width)..=clamp(x1.ceil(), width) {
            if inside(outline, [f64::from(x), f64::from(y)]) {
                out.push((y * width + x) as usize);
            }
        }
    }
    out
}

/// Applies one correction to the masks; returns the id of the object it made, if it made one.
/// On an error the masks are unchanged.
pub fn apply(
    masks: &mut LabelImage,
    depth: &DepthImage,
    correction: &Correction,
) -> Result<Option<ObjectId>, CorrectionError> {
    let (w, h) = masks.dimensions();
    match correction {
        Correction::Merge { into, from } => {
            for id in [*into, *from] {
                if !has(masks, id) {
                    return Err(CorrectionError::NoSuchObject(id));
                }
            }
            if into == from {
                return Err(CorrectionError::MergeIntoItself(*into));
            }
            for px in masks.iter_mut().filter(|px| **px == *from) {
                *px = *into;
            }
            Ok(None)
        }
        Correction::Split { object, from, to } => {
            if !has(masks, *object) {
                return Err(CorrectionError::NoSuchObject(*object));
            }
            if from.iter().chain(to).any(|v| !v.is_finite()) {
                return Err(CorrectionError::BadPoint);
            }
            let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
            if dx == 0.0 && dy == 0.0 {
                return Err(CorrectionError::ZeroCut);
            }
            let id = fresh_id(masks)?;
            let right: Vec<usize> = (0..masks.as_raw().len())
                .filter(|&i| masks.as_raw()[i] == *object)
                .filter(|&i| {
                    let (x, y) = ((i as u32 % w) as f64, (i as u32 / w) as f64);
                    // Image y points down, so a positive cross product is to the right.
                    dx * (y - from[1]) - dy * (x - from[0]) > 0.0
                })
                .collect();
            let total = masks.as_raw().iter().filter(|&&l| l == *object).count();
            if right.is_empty() || right.len() == total {
                return Err(CorrectionError::CutMissesObject(*object));
            }
            let raw: &mut [u16] = masks;
            for i in right {
                raw[i] = id;
            }
            Ok(Some(id))
        }
        Correction::Erase { outline, object } => {
            check_outline(outline)?;
            if let Some(id) = object
                && !has(masks, *id)
            {
                return Err(CorrectionError::NoSuchObject(*id));
            }
            let raw: &mut [u16] = masks;
            let hit: Vec<usize> = pixels_inside(outline, w, h)
                .into_iter()
                .filter(|&i| raw[i] != 0 && object.is_none_or(|id| raw[i] == id))
                .collect();
            if hit.is_empty() {
                return Err(CorrectionError::EmptyOutline("erase"));
            }
            for i in hit {
                raw[i] = 0;
            }
            Ok(None)
        }
        Correction::Paint { outline, object } => {
            check_outline(outline)?;
            let id = match object {
                Some(id) if !has(masks, *id) => return Err(CorrectionError::NoSuchObject(*id)),
                Some(id) => *id,
                None => fresh_id(masks)?,
            };
            let hit: Vec<usize> = pixels_inside(outline, w, h)
                .into_iter()
                .filter(|&i| depth.as_raw()[i] > 0.0)
                .collect();
            if hit.is_empty() {
                return Err(CorrectionError::EmptyOutline("paint"));
            }
            let raw: &mut [u16] = masks;
            for i in hit {
                raw[i] = id;
            }
            Ok(object.is_none().then_some(id))
        }
        Correction::Delete { object } => {
            if !has(masks, *object) {
                return Err(CorrectionError::NoSuchObject(*object));
            }
            for px in masks.iter_mut().filter(|px| **px == *object) {
                *px = 0;
            }
            Ok(None)
        }
        Correction::Label { object, .. } => {
            if !has(masks, *object) {
                return Err(CorrectionError::NoSuchObject(*object));
            }
            Ok(None)
        }
    }
}

/// Applies one correction to a scene: its masks, then its objects ([`refresh`]). Support
/// relations naming an object the correction removed or made are dropped, since they were
/// read off objects that are no longer there.
pub fn correct(
    scene: &mut Scene,
    correction: &Correction,
    params: &SegmentParams,
) -> Result<Option<ObjectId>, CorrectionError> {
    let before: Vec<ObjectId> = scene.objects.iter().map(|o| o.id).collect();
    let made = apply(&mut scene.masks, &scene.depth, correction)?;
    let now = mask_boxes(&scene.masks);
    let stale = |id: ObjectId| !now.contains_key(&id) || Some(id) == made;
    scene
        .support
        .retain(|r| !stale(r.supporter) && !stale(r.supported));
    let mut labels = Vec::new();
    if let Correction::Label { object, label } = correction {
        labels.push((*object, label.clone()));
    }
    // An id freed earlier and taken again names a new object, not the old one's label.
    if let Some(id) = made.filter(|id| before.contains(id)) {
        labels.push((id, format!("object-{id}")));
    }
    refresh(scene, params, &labels);
    Ok(made)
}

/// Notes in the scene's metadata (`masks`) that its masks were corrected, appending each
/// correction with who made it and when (RFC 3339), after those already recorded.
pub fn record(scene: &mut Scene, corrections: &[Correction], by: &str, at: &str) {
    let entry = scene
        .metadata
        .entry("masks".to_string())
        .or_insert_with(|| serde_json::json!({}));
    if !entry.is_object() {
        *entry = serde_json::json!({});
    }
    let masks = entry.as_object_mut().expect("made an object above");
    masks.insert("source".into(), "corrected".into());
    let list = masks
        .entry("corrections")
        .or_insert_with(|| serde_json::json!([]));
    if !list.is_array() {
        *list = serde_json::json!([]);
    }
    let list = list.as_array_mut().expect("made an array above");
    for c in corrections {
        let mut value = serde_json::to_value(c).expect("a correction is plain data");
        value["by"] = by.into();
        value["at"] = at.into();
        list.push(value);
    }
}

/// The scene's objects made anew from its masks: 2D boxes from the pixels, 3D boxes fitted to
/// the points, labels kept (and set where `labels` names one).
pub fn refresh(scene: &mut Scene, params: &SegmentParams, labels: &[(ObjectId, String)]) {
    let boxes = boxes_of_masks(
        &scene.depth,
        &scene.camera,
        &scene.shelf,
        &scene.masks,
        params,
    );
    let objects = mask_boxes(&scene.masks)
        .into_iter()
        .map(|(id, bbox)| {
            let label = labels
                .iter()
                .rev()
                .find(|(l, _)| *l == id)
                .map(|(_, s)| s.clone())
                .or_else(|| scene.object(id).map(|o| o.label.clone()))
                .unwrap_or_else(|| format!("object-{id}"));
            Object {
                id,
                label,
                bbox,
                box3d: boxes.get(&id).copied(),
            }
        })
        .collect();
    scene.objects = objects;
    // A relation to an object that is gone would name nothing.
    let alive: Vec<ObjectId> = scene.objects.iter().map(|o| o.id).collect();
    scene
        .support
        .retain(|r| alive.contains(&r.supporter) && alive.contains(&r.supported));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 4 x 4 objects side by side on an 8 x 4 frame that returns depth everywhere.
    fn two() -> (LabelImage, DepthImage) {
        let masks = LabelImage::from_fn(8, 4, |x, _| image::Luma([if x < 4 { 1 } else { 2 }]));
        (masks, DepthImage::from_pixel(8, 4, image::Luma([0.5])))
    }

    fn count(masks: &LabelImage, id: ObjectId) -> usize {
        masks.as_raw().iter().filter(|&&l| l == id).count()
    }

    #[test]
    fn merge_split_delete_and_their_refusals() {
        let (mut m, d) = two();
        apply(&mut m, &d, &Correction::Merge { into: 1, from: 2 }).unwrap();
        assert_eq!(count(&m, 1), 32);
        // A vertical cut at x = 2.5, drawn downwards: x > 2.5 is on its left, so x < 2.5 goes.
        let cut = Correction::Split {
            object: 1,
            from: [2.5, 0.0],
            to: [2.5, 4.0],
        };
        // Ids are the masks' own: after the merge, 2 is free again.
        assert_eq!(apply(&mut m, &d, &cut).unwrap(), Some(2));
        assert_eq!((count(&m, 1), count(&m, 2)), (20, 12));
        assert_eq!(m.get_pixel(0, 0).0[0], 2);
        let before = m.clone();
        let miss = Correction::Split {
            object: 1,
            from: [0.5, 0.0],
            to: [0.5, 4.0],
        };
        assert_eq!(
            apply(&mut m, &d, &miss),
            Err(CorrectionError::CutMissesObject(1))
        );
        assert_eq!(
            apply(&mut m, &d, &Correction::Merge { into: 1, from: 9 }),
            Err(CorrectionError::NoSuchObject(9))
        );
        assert_eq!(m, before, "a refused correction changes nothing");
        apply(&mut m, &d, &Correction::Delete { object: 2 }).unwrap();
        assert_eq!(count(&m, 2), 0);
        assert_eq!(count(&m, 0), 12);
    }

    #[test]
    fn paint_takes_returns_only_and_erase_only_the_object_named() {
        let (mut m, mut d) = two();
        d.put_pixel(1, 1, image::Luma([0.0]));
        let square = vec![[0.5, 0.5], [2.5, 0.5], [2.5, 2.5], [0.5, 2.5]];
        let made = apply(
            &mut m,
            &d,
            &Correction::Paint {
                outline: square.clone(),
                object: None,
            },
        )
        .unwrap();
        // Pixel centres (1,1), (2,1), (1,2), (2,2) are inside; (1,1) has no return.
        assert_eq!(made, Some(3));
        assert_eq!(count(&m, 3), 3);
        assert_eq!(m.get_pixel(1, 1).0[0], 1);
        let erase = Correction::Erase {
            outline: vec![[-1.0, -1.0], [9.0, -1.0], [9.0, 9.0], [-1.0, 9.0]],
            object: Some(2),
        };
        apply(&mut m, &d, &erase).unwrap();
        assert_eq!((count(&m, 2), count(&m, 1), count(&m, 3)), (0, 13, 3));
        assert_eq!(
            apply(
                &mut m,
                &d,
                &Correction::Paint {
                    outline: vec![[0.0, 0.0], [1.0, 0.0]],
                    object: None
                }
            ),
            Err(CorrectionError::ShortOutline(2))
        );
    }

    #[test]
    fn corrections_read_back_from_their_json() {
        let text = r#"[{"op": "merge", "into": 1, "from": 2},
                       {"op": "split", "object": 1, "from": [0, 0], "to": [3, 3]},
                       {"op": "paint", "outline": [[0, 0], [4, 0], [4, 4]]},
                       {"op": "label", "object": 1, "label": "tissues"}]"#;
        let parsed: Vec<Correction> = serde_json::from_str(text).unwrap();
        assert_eq!(parsed[0], Correction::Merge { into: 1, from: 2 });
        let again: Vec<Correction> =
            serde_json::from_str(&serde_json::to_string(&parsed).unwrap()).unwrap();
        assert_eq!(again, parsed);
    }
}
