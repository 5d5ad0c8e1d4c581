//! Approving a plan: a dialog with the plan's summary, its risks and the scene it was made for,
//! which needs the operator's name and an explicit confirmation. Approving writes the
//! approved-plan envelope (docs/robot-api.md) beside the plan; sending sends that file.

use std::path::PathBuf;

use cairn_core::plan::planners::PlannerConfig;
use cairn_core::robot::envelope::{Envelope, SceneIdentity, scene_sha256};
use eframe::egui;

use super::Workbench;

#[derive(Default)]
pub struct Approval {
    pub open: bool,
    pub checked: bool,
    /// The operator accepts the hazards the review lists.
    pub accept_hazards: bool,
    pub written: Option<PathBuf>,
    pub error: Option<String>,
}

/// Where the approved plan goes: beside the plan file, or in the scene folder.
fn approved_path(wb: &Workbench) -> PathBuf {
    let plan = wb.plan.path_text.trim();
    if !plan.is_empty() {
        let p = PathBuf::from(plan);
        let stem = p
            .file_stem()
            .map_or("PLAN".into(), |s| s.to_string_lossy().to_string());
        return p.with_file_name(format!("{stem}.approved.json"));
    }
    let dir = wb
        .doc
        .as_ref()
        .filter(|d| !d.built_in)
        .map_or_else(|| PathBuf::from("."), |d| d.dir.clone());
    dir.join("PLAN.approved.json")
}

/// Writes the approved-plan envelope atomically.
pub fn write(wb: &mut Workbench) -> Result<PathBuf, String> {
    let (Some(editor), Some(doc)) = (&wb.plan.editor, &wb.doc) else {
        return Err("there is no plan to approve".into());
    };
    let operator = wb.settings.operator.trim();
    if operator.is_empty() {
        return Err("type the operator's name".into());
    }
    let sha256 = scene_sha256(&doc.dir).map_err(|e| format!("cannot hash the scene: {e}"))?;
    let plan = editor.plan();
    let identity = SceneIdentity {
        name: plan.scene.clone(),
        sha256,
    };
    let envelope = Envelope::new(plan, identity, operator, &chrono::Utc::now().to_rfc3339());
    let path = approved_path(wb);
    cairn_core::io::write_atomic(&path, envelope.to_json().as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

pub fn ui(wb: &mut Workbench, ctx: &egui::Context) {
    if !wb.approve.open {
        return;
    }
    let cp_max = PlannerConfig::default().cp_max;
    let modal = egui::Modal::new(egui::Id::unique("approve plan")).show(ctx, |ui| {
        ui.heading("Approve plan");
        let Some(editor) = &wb.plan.editor else {
            ui.label("There is no plan to approve.");
            if ui.button("Close").clicked() {
                wb.approve.open = false;
            }
            return;
        };
        let plan = editor.plan();
        let scene_name = wb.doc.as_ref().map_or("?", |d| d.name.as_str());
        ui.label(format!("Scene: {scene_name}"));
        ui.label(format!(
            "Task: {}, planner: {}, {} steps",
            plan.task.name(),
            plan.planner,
            plan.steps.len()
        ));
        for (i, s) in plan.steps.iter().enumerate() {
            let risk = wb
                .plan
                .review
                .as_ref()
                .and_then(|r| r.risks.get(i))
                .map_or(s.max_risk(), |v| {
                    v.iter().map(|x| x.score).fold(0.0, f64::max)
                });
            let text = format!(
                "{}. {} {} ({} arm), risk {:.2}",
                i + 1,
                s.action.name(),
                s.object,
                s.arm,
                risk
            );
            if risk > cp_max {
                ui.colored_label(egui::Color32::from_rgb(220, 140, 20), text);
            } else {
                ui.label(text);
            }
        }
        let (problems, hazards) = wb
            .plan
            .review
            .as_ref()
            .map_or((0, 0), |r| (r.problems.len(), r.hazards.len()));
        if let Some(r) = &wb.plan.rehearsal {
            ui.label(if r.report.success {
                "Physics twin: nothing else moves."
            } else {
                "Physics twin: other objects move during this plan."
            });
        }
        if problems > 0 {
            ui.colored_label(
                egui::Color32::from_rgb(200, 40, 40),
                format!("{problems} problems: this plan cannot run and cannot be approved."),
            );
        }
        ui.horizontal(|ui| {
            ui.label("Operator:");
            ui.text_edit_singleline(&mut wb.settings.operator);
        });
        ui.checkbox(
            &mut wb.approve.checked,
            "I have checked this plan against this scene",
        );
        if hazards > 0 {
            ui.checkbox(
                &mut wb.approve.accept_hazards,
                format!("I accept the {hazards} hazards the review lists"),
            );
        }
        let ready = problems == 0
            && wb.approve.checked
            && (hazards == 0 || wb.approve.accept_hazards)
            && !wb.settings.operator.trim().is_empty();
        ui.horizontal(|ui| {
            if ui
                .add_enabled(ready, egui::Button::new("Approve and write"))
                .clicked()
            {
                match write(wb) {
                    Ok(p) => {
                        wb.approve.written = Some(p);
                        wb.approve.error = None;
                    }
                    Err(e) => wb.approve.error = Some(e),
                }
            }
            if ui.button("Cancel").clicked() {
                wb.approve.open = false;
            }
        });
        if let Some(p) = wb.approve.written.clone() {
            ui.label(format!("Approved plan written to {}", p.display()));
            super::robot::settings_ui(wb, ui);
            let sending = wb.robot.busy();
            if ui
                .add_enabled(!sending, egui::Button::new("Send to robot"))
                .clicked()
            {
                super::robot::send(wb, ui.ctx(), &p);
            }
            if let Some(r) = wb.robot.summary() {
                ui.label(r);
            }
        }
        if let Some(e) = &wb.approve.error {
            ui.colored_label(egui::Color32::from_rgb(200, 40, 40), e);
        }
    });
    if modal.should_close() {
        wb.approve.open = false;
    }
}
