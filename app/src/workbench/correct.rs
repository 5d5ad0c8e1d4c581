//! Segmentation correction: when perception got the objects wrong, the operator fixes the masks
//! on the scene view (merge two objects, cut one along a line, erase or paint inside an outline,
//! delete one, name one). Each correction makes a new scene state, so heatmaps, support and
//! plans are derived again from the corrected masks; undo and redo step through those states;
//! saving writes the masks with every correction's provenance.

use std::sync::Arc;

use cairn_core::perception::SegmentParams;
use cairn_core::perception::correct::{Correction, Pixel, correct, record};
use cairn_core::scene::{self, ObjectId, Scene};
use eframe::egui;

use super::Workbench;
use super::document::{State, next_state_id};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Tool {
    /// Click an object, then the one to merge into it.
    #[default]
    Merge,
    /// Click two points: the line through them cuts the object under the first.
    Split,
    /// Click the corners of an outline, then Apply: pixels inside become background.
    Erase,
    /// Click the corners of an outline, then Apply: pixels inside become the selected object,
    /// or a new one.
    Paint,
    /// Click an object: it is no object.
    Delete,
}

impl Tool {
    const ALL: [Tool; 5] = [
        Tool::Merge,
        Tool::Split,
        Tool::Erase,
        Tool::Paint,
        Tool::Delete,
    ];

    fn name(self) -> &'static str {
        match self {
            Tool::Merge => "Merge",
            Tool::Split => "Split",
            Tool::Erase => "Erase",
            Tool::Paint => "Paint",
            Tool::Delete => "Delete",
        }
    }

    fn hint(self) -> &'static str {
        match self {
            Tool::Merge => "click an object, then the object to merge into it",
            Tool::Split => "click two points on a line through the object to cut",
            Tool::Erase => "click the corners of an outline, then Apply outline",
            Tool::Paint => "click the corners of an outline, then Apply outline",
            Tool::Delete => "click the object that is no object",
        }
    }
}

#[derive(Default)]
pub struct Corrector {
    pub active: bool,
    pub tool: Tool,
    /// Merge: the object clicked first.
    pub first: Option<ObjectId>,
    /// Split: the first point and the object under it; outlines: the corners so far.
    pub points: Vec<Pixel>,
    split_object: Option<ObjectId>,
    /// Paint into the selected object instead of a new one.
    pub into_selected: bool,
    pub label: String,
    /// The scene before each correction applied since the scene was opened or saved.
    undo: Vec<(Arc<Scene>, Correction)>,
    redo: Vec<(Arc<Scene>, Correction)>,
    /// Corrections made and not yet saved, in order: the unsaved work.
    pub applied: Vec<Correction>,
    /// Where to save a copy of the built-in scene, which is read-only.
    pub save_to: String,
    pub message: Option<String>,
}

impl Corrector {
    /// Forgets everything of the scene left.
    pub fn start(&mut self) {
        let (active, tool, into_selected) = (self.active, self.tool, self.into_selected);
        *self = Corrector {
            active,
            tool,
            into_selected,
            ..Corrector::default()
        };
    }

    fn reset_gesture(&mut self) {
        self.first = None;
        self.points.clear();
        self.split_object = None;
    }

    /// Whether corrections are made and not saved.
    pub fn dirty(&self) -> bool {
        !self.applied.is_empty()
    }

    /// Leaves the unsaved corrections on purpose (quitting without saving): the masks on
    /// screen stay, but nothing is asked about or kept any more.
    pub fn abandon(&mut self) {
        self.applied.clear();
        self.undo.clear();
        self.redo.clear();
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The outline or line being drawn, for the scene view to show.
    pub fn sketch(&self) -> Option<&[Pixel]> {
        (self.active && !self.points.is_empty()).then_some(&self.points[..])
    }

    /// A click on the scene view at image pixel `at`, on object `object` (if any). Returns
    /// the correction the click completes.
    pub fn click(&mut self, at: Pixel, object: Option<ObjectId>) -> Option<Correction> {
        self.message = None;
        match self.tool {
            Tool::Merge => {
                let id = object?;
                match self.first.take() {
                    None => {
                        self.first = Some(id);
                        None
                    }
                    Some(into) if into == id => None,
                    Some(into) => Some(Correction::Merge { into, from: id }),
                }
            }
            Tool::Split => {
                if self.points.is_empty() {
                    let Some(id) = object else {
                        self.message = Some("start the cut on the object to cut".into());
                        return None;
                    };
                    self.points.push(at);
                    self.split_object = Some(id);
                    return None;
                }
                let from = self.points[0];
                let object = self.split_object.take()?;
                self.points.clear();
                Some(Correction::Split {
                    object,
                    from,
                    to: at,
                })
            }
            Tool::Erase | Tool::Paint => {
                self.points.push(at);
                None
            }
            Tool::Delete => object.map(|object| Correction::Delete { object }),
        }
    }

    /// The outline drawn so far, closed, as the chosen tool's correction.
    pub fn outline(&mut self, selection: Option<ObjectId>) -> Option<Correction> {
        let outline = std::mem::take(&mut self.points);
        match self.tool {
            Tool::Erase => Some(Correction::Erase {
                outline,
                object: None,
            }),
            Tool::Paint => Some(Correction::Paint {
                outline,
                object: selection.filter(|_| self.into_selected),
            }),
            _ => None,
        }
    }
}

/// Applies a correction to the scene on screen: a new state, derived anew downstream.
pub fn apply(wb: &mut Workbench, correction: Correction) {
    let Some(doc) = &mut wb.doc else { return };
    let before = doc.state.scene.clone();
    let mut scene = (*before).clone();
    match correct(&mut scene, &correction, &SegmentParams::default()) {
        Ok(made) => {
            let c = &mut wb.correct;
            c.undo.push((before, correction.clone()));
            c.redo.clear();
            c.applied.push(correction);
            c.message = made.map(|id| format!("made object {id}"));
            set_scene(wb, Arc::new(scene));
            if let Some(id) = made {
                wb.selection = Some(id);
            }
        }
        Err(e) => wb.correct.message = Some(e.to_string()),
    }
    wb.correct.reset_gesture();
}

/// The scene on screen becomes `scene`: a new state id, so every cache keyed on the old one
/// (predictions, textures) is derived again; the plan's rehearsal and the annotations of
/// objects that are gone no longer apply.
fn set_scene(wb: &mut Workbench, scene: Arc<Scene>) {
    let Some(doc) = &mut wb.doc else { return };
    doc.state = State {
        id: next_state_id(),
        scene,
    };
    let scene = &doc.state.scene;
    if wb.selection.is_some_and(|id| scene.object(id).is_none()) {
        wb.selection = None;
    }
    wb.plan.rehearsal = None;
    wb.plan.review = None;
    wb.plan.step = 0;
    wb.plan.playing = false;
    let alive = |id: ObjectId| scene.object(id).is_some();
    wb.annotate.relations.retain(|&(s, t)| alive(s) && alive(t));
}

pub fn undo(wb: &mut Workbench) {
    let Some((before, correction)) = wb.correct.undo.pop() else {
        return;
    };
    let Some(now) = wb.doc.as_ref().map(|d| d.state.scene.clone()) else {
        return;
    };
    wb.correct.redo.push((now, correction));
    wb.correct.applied.pop();
    set_scene(wb, before);
}

pub fn redo(wb: &mut Workbench) {
    let Some((after, correction)) = wb.correct.redo.pop() else {
        return;
    };
    let Some(now) = wb.doc.as_ref().map(|d| d.state.scene.clone()) else {
        return;
    };
    wb.correct.undo.push((now, correction.clone()));
    wb.correct.applied.push(correction);
    set_scene(wb, after);
}

/// Saves the corrected masks into the scene folder (atomically), with every correction, the
/// operator's name and the time in the scene's provenance.
pub fn save(wb: &mut Workbench) {
    let Some(doc) = &mut wb.doc else { return };
    let c = &mut wb.correct;
    let (by, dir) = match doc.save_target(&wb.settings.annotator, &c.save_to) {
        Ok(target) => target,
        Err(why) => {
            c.message = Some(why);
            return;
        }
    };
    let at = chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true);
    let mut scene = (*doc.state.scene).clone();
    record(&mut scene, &c.applied, &by, &at);
    match scene::save(&scene, &dir) {
        Ok(()) => {
            c.message = Some(format!(
                "saved {} corrections to {}",
                c.applied.len(),
                dir.display()
            ));
            c.applied.clear();
            c.undo.clear();
            c.redo.clear();
            // The images on screen are those saved: the state keeps its id.
            doc.state.scene = Arc::new(scene);
        }
        Err(e) => c.message = Some(e.to_string()),
    }
}

pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    let toggled = ui
        .checkbox(&mut wb.correct.active, "Correct segmentation")
        .on_hover_text("merge, split, erase, paint or delete objects on the scene view")
        .changed();
    if !wb.correct.active {
        return;
    }
    if toggled {
        // What is corrected is the masks: show them.
        wb.settings.overlays.masks = true;
    }
    ui.horizontal(|ui| {
        ui.label("Annotator:");
        ui.text_edit_singleline(&mut wb.settings.annotator);
    });
    let c = &mut wb.correct;
    ui.horizontal_wrapped(|ui| {
        for tool in Tool::ALL {
            if ui.selectable_label(c.tool == tool, tool.name()).clicked() && c.tool != tool {
                c.tool = tool;
                c.reset_gesture();
            }
        }
    });
    ui.label(match (c.tool, c.first, c.points.len()) {
        (Tool::Merge, Some(first), _) => format!("merge into {first}: click the other object"),
        (Tool::Split, _, 1) => "click the cut's second point".to_string(),
        (Tool::Erase | Tool::Paint, _, n) if n > 0 => format!("{n} corners; Apply outline"),
        (tool, _, _) => tool.hint().to_string(),
    });
    let mut outline = None;
    if matches!(c.tool, Tool::Erase | Tool::Paint) {
        if c.tool == Tool::Paint {
            ui.checkbox(&mut c.into_selected, "Paint into the selected object");
        }
        ui.horizontal(|ui| {
            if ui
                .add_enabled(c.points.len() >= 3, egui::Button::new("Apply outline"))
                .clicked()
            {
                outline = c.outline(wb.selection);
            }
            if ui
                .add_enabled(!c.points.is_empty(), egui::Button::new("Clear outline"))
                .clicked()
            {
                c.points.clear();
            }
        });
    }
    if let Some(correction) = outline {
        apply(wb, correction);
    }
    let c = &mut wb.correct;
    let mut labelled = None;
    ui.horizontal(|ui| {
        ui.label("Label:");
        ui.text_edit_singleline(&mut c.label);
        if ui
            .add_enabled(
                wb.selection.is_some() && !c.label.trim().is_empty(),
                egui::Button::new("Set label"),
            )
            .clicked()
        {
            labelled = wb.selection.map(|object| Correction::Label {
                object,
                label: c.label.trim().to_string(),
            });
        }
    });
    if let Some(correction) = labelled {
        apply(wb, correction);
    }
    let (can_undo, can_redo) = (wb.correct.can_undo(), wb.correct.can_redo());
    ui.horizontal(|ui| {
        if ui
            .add_enabled(can_undo, egui::Button::new("Undo correction"))
            .clicked()
        {
            undo(wb);
        }
        if ui
            .add_enabled(can_redo, egui::Button::new("Redo correction"))
            .clicked()
        {
            redo(wb);
        }
    });
    if wb.doc.as_ref().is_some_and(|d| d.built_in) {
        ui.horizontal(|ui| {
            ui.label("Save a copy to:");
            ui.text_edit_singleline(&mut wb.correct.save_to);
        });
    }
    ui.horizontal(|ui| {
        if ui.button("Save masks").clicked() {
            save(wb);
        }
        if wb.correct.dirty() {
            ui.label(format!(
                "({} unsaved corrections)",
                wb.correct.applied.len()
            ));
        }
    });
    if let Some(m) = &wb.correct.message {
        ui.label(m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gestures_make_the_corrections_they_are_drawn_as() {
        let mut c = Corrector {
            active: true,
            ..Corrector::default()
        };
        assert_eq!(c.click([1.0, 1.0], Some(2)), None);
        assert_eq!(
            c.click([9.0, 1.0], Some(3)),
            Some(Correction::Merge { into: 2, from: 3 })
        );
        c.tool = Tool::Split;
        assert_eq!(c.click([0.0, 0.0], None), None, "a cut starts on an object");
        assert!(c.message.is_some());
        assert_eq!(c.click([1.0, 2.0], Some(4)), None);
        assert_eq!(
            c.click([5.0, 6.0], None),
            Some(Correction::Split {
                object: 4,
                from: [1.0, 2.0],
                to: [5.0, 6.0]
            })
        );
        c.tool = Tool::Paint;
        c.into_selected = true;
        for p in [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]] {
            assert_eq!(c.click(p, None), None);
        }
        assert_eq!(c.sketch().map(<[Pixel]>::len), Some(3));
        assert_eq!(
            c.outline(Some(7)),
            Some(Correction::Paint {
                outline: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]],
                object: Some(7)
            })
        );
        assert!(c.sketch().is_none());
    }
}
