//! Annotation mode: label ground-truth support relations by clicking a supporter and then the
//! object it holds up; select and delete relations; see the predictor's precision and recall
//! against the labels live; save them into the scene with the annotator's name and time.

use std::sync::Arc;

use cairn_core::scene::{self, ObjectId, Provenance, Scene, SupportRelation};
use cairn_core::support::eval::precision_recall;
use eframe::egui;

use super::Workbench;
use super::scene_view::ANNOTATION;

#[derive(Default)]
pub struct Annotator {
    pub active: bool,
    /// (supporter, supported), as the annotator has them now.
    pub relations: Vec<(ObjectId, ObjectId)>,
    /// The supporter clicked first, waiting for the object it holds up.
    pub pending: Option<ObjectId>,
    pub selected: Option<usize>,
    pub dirty: bool,
    /// Where to save a copy of the built-in scene, which is read-only.
    pub save_to: String,
    pub message: Option<String>,
}

impl Annotator {
    /// Starts from the relations the scene already has.
    pub fn start(&mut self, scene: &Scene) {
        self.relations = scene
            .support
            .iter()
            .map(|r| (r.supporter, r.supported))
            .collect();
        self.pending = None;
        self.selected = None;
        self.dirty = false;
        self.message = None;
    }

    /// A click on an object in annotation mode.
    pub fn click(&mut self, id: ObjectId) {
        match self.pending.take() {
            None => self.pending = Some(id),
            Some(supporter) if supporter == id => {}
            Some(supporter) => {
                let pair = (supporter, id);
                if !self.relations.contains(&pair) {
                    self.relations.push(pair);
                    self.selected = Some(self.relations.len() - 1);
                    self.dirty = true;
                }
            }
        }
    }

    pub fn delete_selected(&mut self) {
        if let Some(k) = self.selected.take()
            && k < self.relations.len()
        {
            self.relations.remove(k);
            self.dirty = true;
        }
    }
}

/// Saves the relations into the scene folder (atomically): every relation carries the
/// annotator's name and the time of saving.
pub fn save(wb: &mut Workbench) {
    let Some(doc) = &mut wb.doc else { return };
    let a = &mut wb.annotate;
    let (by, dir) = match doc.save_target(&wb.settings.annotator, &a.save_to) {
        Ok(target) => target,
        Err(why) => {
            a.message = Some(why);
            return;
        }
    };
    let at = chrono::Utc::now();
    let mut scene = (*doc.state.scene).clone();
    scene.support = a
        .relations
        .iter()
        .map(|(supporter, supported)| SupportRelation {
            supporter: *supporter,
            supported: *supported,
            provenance: Provenance::Annotated { by: by.clone(), at },
        })
        .collect();
    match scene::save(&scene, &dir) {
        Ok(()) => {
            // The images are unchanged, so the state keeps its id and its predictions.
            doc.state.scene = Arc::new(scene);
            a.dirty = false;
            a.message = Some(format!(
                "saved {} relations to {}",
                a.relations.len(),
                dir.display()
            ));
        }
        Err(e) => a.message = Some(e.to_string()),
    }
}

pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui, _ctx: &egui::Context) {
    ui.checkbox(&mut wb.annotate.active, "Annotation mode")
        .on_hover_text("click a supporter, then the object it holds up");
    if !wb.annotate.active {
        return;
    }
    ui.horizontal(|ui| {
        ui.label("Annotator:");
        ui.text_edit_singleline(&mut wb.settings.annotator);
    });
    let a = &mut wb.annotate;
    ui.label(match a.pending {
        None => "Click the supporter.".to_string(),
        Some(s) => format!("{s} supports ... click the object it holds up"),
    });
    let mut select = None;
    for (k, (s, t)) in a.relations.iter().enumerate() {
        let text = egui::RichText::new(format!("{s} supports {t}")).color(ANNOTATION);
        if ui.selectable_label(a.selected == Some(k), text).clicked() {
            select = Some(k);
        }
    }
    if let Some(k) = select {
        a.selected = Some(k);
    }
    ui.horizontal(|ui| {
        if ui
            .add_enabled(a.selected.is_some(), egui::Button::new("Delete relation"))
            .clicked()
        {
            a.delete_selected();
        }
        if ui.button("Clear all").clicked() && !a.relations.is_empty() {
            a.relations.clear();
            a.selected = None;
            a.dirty = true;
        }
    });
    // Live precision and recall of the chosen predictor against the labels.
    if let Some(state) = wb.doc.as_ref().map(|d| d.state.clone())
        && let Some(analysis) = wb.ready_analysis(&state)
    {
        let predicted: Vec<(ObjectId, ObjectId)> = analysis
            .inference
            .relations
            .iter()
            .map(|r| (r.supporter, r.supported))
            .collect();
        let pr = precision_recall(predicted, wb.annotate.relations.iter().copied());
        ui.label(format!(
            "{} against these labels: precision {:.2}, recall {:.2}",
            wb.settings.predictor.name(),
            pr.precision,
            pr.recall
        ));
    }
    if wb.doc.as_ref().is_some_and(|d| d.built_in) {
        ui.horizontal(|ui| {
            ui.label("Save a copy to:");
            ui.text_edit_singleline(&mut wb.annotate.save_to);
        });
    }
    ui.horizontal(|ui| {
        if ui.button("Save annotations").clicked() {
            save(wb);
        }
        if wb.annotate.dirty {
            ui.label("(unsaved)").on_hover_text("unsaved annotations");
        }
    });
    if let Some(m) = &wb.annotate.message {
        ui.label(m);
    }
    ui.label("Page Down / Page Up: next / previous scene (saves first).");
}
