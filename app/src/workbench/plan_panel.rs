//! The plan panel: choose the task, planner and target, plan, see the steps with their risks,
//! step through the rehearsed states, edit (every edit is reviewed by core before the user goes
//! on), undo and redo, save and load.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cairn_core::collapse::CollapsePredictor;
use cairn_core::plan::edit::{Edit, Editor, Hazard, Review};
use cairn_core::plan::pack::{Bin, PackConfig, plan_pack};
use cairn_core::plan::planners::{
    ClearPlanner, ExtractPlanner, PlannerConfig, plan_clear, plan_extract,
};
use cairn_core::plan::replenish::{ReplenishRequest, plan_replenish};
use cairn_core::plan::simulate::{SimulateOptions, simulate};
use cairn_core::plan::{self, Action, Arm, Plan, Step};
use cairn_core::render::render_state;
use cairn_core::scene::{ObjectId, Scene};
use eframe::egui;

use super::document::{State, next_state_id};
use super::{Edited, Output, Planned, Rehearsal, Workbench};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskChoice {
    Extract,
    Clear,
    Replenish,
    Pack,
}

impl TaskChoice {
    const ALL: [TaskChoice; 4] = [
        TaskChoice::Extract,
        TaskChoice::Clear,
        TaskChoice::Replenish,
        TaskChoice::Pack,
    ];

    fn name(self) -> &'static str {
        match self {
            TaskChoice::Extract => "Extract",
            TaskChoice::Clear => "Clear",
            TaskChoice::Replenish => "Replenish",
            TaskChoice::Pack => "Pack",
        }
    }

    /// The planners that serve this task, by name.
    fn planners(self) -> &'static [&'static str] {
        match self {
            TaskChoice::Extract => &["multi-step", "bimanual", "single-step"],
            TaskChoice::Clear | TaskChoice::Pack => &["multi-step", "grasp-order", "height-order"],
            TaskChoice::Replenish => &["with prediction", "unchecked"],
        }
    }
}

/// Seconds between steps while playing.
const PLAY_INTERVAL: f64 = 0.8;

pub struct PlanPanel {
    pub task: TaskChoice,
    pub planner: &'static str,
    pub target: Option<ObjectId>,
    /// The plan under edit. `None` while nothing is planned, or while a worker has it.
    pub editor: Option<Editor>,
    pub review: Option<Review>,
    pub rehearsal: Option<Rehearsal>,
    /// The state on screen: 0 before any step, k after step k.
    pub step: usize,
    pub playing: bool,
    last_advance: f64,
    /// Edits (or a new plan) not yet saved.
    pub dirty: bool,
    pub path_text: String,
    pub pending_load: bool,
    pub message: Option<String>,
    /// A worker is planning or reviewing an edit.
    pub working: bool,
    insert_action: Action,
    insert_object: ObjectId,
    insert_arm: Arm,
}

impl Default for PlanPanel {
    fn default() -> Self {
        Self {
            task: TaskChoice::Extract,
            planner: "multi-step",
            target: None,
            editor: None,
            review: None,
            rehearsal: None,
            step: 0,
            playing: false,
            last_advance: 0.0,
            dirty: false,
            path_text: String::new(),
            pending_load: false,
            message: None,
            working: false,
            insert_action: Action::Extract,
            insert_object: 1,
            insert_arm: Arm::Right,
        }
    }
}

impl PlanPanel {
    pub fn steps(&self) -> usize {
        self.editor.as_ref().map_or(0, |e| e.plan().steps.len())
    }

    /// The rehearsed state after the step being looked at; `None` before the first step.
    pub fn shown_state(&self) -> Option<&State> {
        let r = self.rehearsal.as_ref()?;
        self.step.checked_sub(1).and_then(|k| r.states.get(k))
    }

    pub fn step_by(&mut self, delta: isize) {
        let n = self.rehearsal.as_ref().map_or(0, |r| r.states.len()) as isize;
        self.step = (self.step as isize + delta).clamp(0, n) as usize;
    }

    pub fn toggle_play(&mut self, ctx: &egui::Context) {
        self.playing = !self.playing;
        if self.playing {
            let n = self.rehearsal.as_ref().map_or(0, |r| r.states.len());
            if self.step >= n {
                self.step = 0;
            }
            self.last_advance = ctx.input(|i| i.time);
        }
    }

    pub fn advance_playback(&mut self, ctx: &egui::Context) {
        if !self.playing {
            return;
        }
        let now = ctx.input(|i| i.time);
        if now - self.last_advance >= PLAY_INTERVAL {
            self.last_advance = now;
            let n = self.rehearsal.as_ref().map_or(0, |r| r.states.len());
            if self.step < n {
                self.step += 1;
            }
            if self.step >= n {
                self.playing = false;
            }
        }
    }

    pub fn planned(&mut self, result: Result<Planned, String>) {
        self.working = false;
        match result {
            Ok(p) => {
                self.message = Some(format!(
                    "planned {} steps ({})",
                    p.editor.plan().steps.len(),
                    p.editor.plan().planner
                ));
                self.editor = Some(p.editor);
                self.review = Some(p.review);
                self.rehearsal = p.rehearsal;
                self.step = 0;
                self.dirty = !p.saved;
            }
            Err(e) => self.message = Some(format!("no plan: {e}")),
        }
    }

    pub fn edited(&mut self, edited: Edited) {
        self.working = false;
        self.editor = Some(edited.editor);
        match edited.result {
            Ok((review, rehearsal)) => {
                self.review = Some(review);
                self.rehearsal = rehearsal;
                let n = self.rehearsal.as_ref().map_or(0, |r| r.states.len());
                self.step = self.step.min(n);
                self.dirty = true;
            }
            Err(e) => self.message = Some(e),
        }
    }
}

/// Runs a checked plan in the physics twin and renders the scene after every step. `None` when
/// the plan cannot run (its problems say why).
pub fn rehearse(scene: &Scene, plan: &Plan, review: &Review) -> Option<Rehearsal> {
    if !review.problems.is_empty() {
        return None;
    }
    let report = simulate(scene, plan, &SimulateOptions::default()).ok()?;
    let states = report
        .steps
        .iter()
        .map(|s| State {
            id: next_state_id(),
            scene: Arc::new(render_state(scene, &s.after)),
        })
        .collect();
    Some(Rehearsal { report, states })
}

/// Reviews a plan and rehearses it in the twin: what a new or loaded plan needs before it shows.
fn prepare(
    scene: Arc<Scene>,
    plan: Plan,
    predictor: Arc<dyn CollapsePredictor>,
    saved: bool,
) -> Result<Planned, String> {
    let mut editor = Editor::new(scene.clone(), plan, predictor);
    let review = editor.review().map_err(|e| e.to_string())?;
    let rehearsal = rehearse(&scene, editor.plan(), &review);
    Ok(Planned {
        editor,
        review,
        rehearsal,
        saved,
    })
}

/// What the user asked for, for the planning worker.
struct Request {
    task: TaskChoice,
    planner: &'static str,
    target: Option<ObjectId>,
    new_object: [f64; 3],
    margin: f64,
    bin: String,
}

fn make_plan(
    scene: &Scene,
    name: &str,
    r: &Request,
    predictor: &dyn CollapsePredictor,
) -> Result<Plan, String> {
    let config = PlannerConfig::default();
    let clear_order = |p: &str| match p {
        "grasp-order" => ClearPlanner::GraspOrder,
        "height-order" => ClearPlanner::HeightOrder,
        _ => ClearPlanner::MultiStep,
    };
    match r.task {
        TaskChoice::Extract => {
            let target = r.target.ok_or("click the object to extract first")?;
            let planner = match r.planner {
                "bimanual" => ExtractPlanner::Bimanual,
                "single-step" => ExtractPlanner::SingleStep,
                _ => ExtractPlanner::MultiStep,
            };
            plan_extract(scene, name, target, planner, predictor, &config)
                .map_err(|e| e.to_string())
        }
        TaskChoice::Clear => plan_clear(scene, name, clear_order(r.planner), predictor, &config)
            .map_err(|e| e.to_string()),
        TaskChoice::Replenish => {
            let [width, height, depth] = r.new_object;
            let request = ReplenishRequest {
                width,
                height,
                depth,
                margin: r.margin,
            };
            let consulted = (r.planner != "unchecked").then_some(predictor);
            plan_replenish(scene, name, &request, consulted, &config).map_err(|e| e.to_string())
        }
        TaskChoice::Pack => {
            let bin =
                Bin::load(std::path::Path::new(r.bin.trim()), scene).map_err(|e| e.to_string())?;
            plan_pack(
                scene,
                name,
                &bin,
                clear_order(r.planner),
                predictor,
                &config,
                &PackConfig::default(),
            )
            .map_err(|e| e.to_string())
        }
    }
}

/// Starts planning on a worker.
pub fn start_planning(wb: &mut Workbench, ctx: &egui::Context) {
    let Some(doc) = &wb.doc else { return };
    let predictor = match wb.settings.predictor.build_now() {
        Ok(p) => p,
        Err(why) => {
            wb.plan.message = Some(format!("cannot plan: {why}"));
            return;
        }
    };
    let scene = doc.state.scene.clone();
    let name = doc.name.clone();
    let request = Request {
        task: wb.plan.task,
        planner: wb.plan.planner,
        target: wb.plan.target,
        new_object: wb.settings.new_object,
        margin: wb.settings.margin,
        bin: wb.settings.bin.clone(),
    };
    wb.plan.working = true;
    wb.plan.playing = false;
    wb.plan.message = None;
    wb.spawn(format!("planning ({})", request.planner), ctx, move || {
        let made = make_plan(&scene, &name, &request, predictor.as_ref());
        Output::Planned(Box::new(
            made.and_then(|plan| prepare(scene, plan, predictor, false)),
        ))
    });
}

/// What to do to the editor on a worker.
enum Change {
    Apply(Edit),
    Undo,
    Redo,
}

fn change(wb: &mut Workbench, ctx: &egui::Context, what: Change) {
    if wb.plan.working {
        return;
    }
    let Some(mut editor) = wb.plan.editor.take() else {
        return;
    };
    wb.plan.working = true;
    let label = match &what {
        Change::Apply(_) => "reviewing the edit",
        Change::Undo => "undoing",
        Change::Redo => "redoing",
    };
    wb.spawn(label, ctx, move || {
        let reviewed = match what {
            Change::Apply(edit) => Some(editor.apply(edit)),
            Change::Undo => editor.undo(),
            Change::Redo => editor.redo(),
        };
        let result = match reviewed {
            None => Err("nothing to undo or redo".to_string()),
            Some(Err(e)) => Err(e.to_string()),
            Some(Ok(review)) => {
                let scene = editor.scene().clone();
                let rehearsal = rehearse(&scene, editor.plan(), &review);
                Ok((review, rehearsal))
            }
        };
        Output::Edited(Box::new(Edited { editor, result }))
    });
}

pub fn undo(wb: &mut Workbench, ctx: &egui::Context) {
    change(wb, ctx, Change::Undo);
}

pub fn redo(wb: &mut Workbench, ctx: &egui::Context) {
    change(wb, ctx, Change::Redo);
}

pub fn apply(wb: &mut Workbench, ctx: &egui::Context, edit: Edit) {
    change(wb, ctx, Change::Apply(edit));
}

/// Saves the plan to the path in the panel, atomically.
pub fn save(wb: &mut Workbench) {
    let Some(editor) = &wb.plan.editor else {
        return;
    };
    let path = PathBuf::from(wb.plan.path_text.trim());
    if path.as_os_str().is_empty() {
        wb.plan.message = Some("type where to save the plan (PLAN.json)".into());
        return;
    }
    match plan::save(editor.plan(), &path) {
        Ok(()) => {
            wb.plan.dirty = false;
            wb.plan.message = Some(format!("saved {}", path.display()));
        }
        Err(e) => wb.plan.message = Some(e.to_string()),
    }
}

/// Loads the plan at the path in the panel, checked against the scene; reviewing and
/// rehearsing it happen on a worker.
pub fn load(wb: &mut Workbench, ctx: &egui::Context) {
    let path = PathBuf::from(wb.plan.path_text.trim());
    match std::fs::read_to_string(&path) {
        Ok(text) => load_text(wb, ctx, &text, &path, true),
        Err(e) => wb.plan.message = Some(format!("{}: {e}", path.display())),
    }
}

/// Takes a plan's JSON (from `origin`) into the panel. `saved`: the text is what `origin`
/// holds, so the plan has no unsaved edits; a plan recovered from the autosave has.
pub fn load_text(wb: &mut Workbench, ctx: &egui::Context, text: &str, origin: &Path, saved: bool) {
    let Some(doc) = &wb.doc else { return };
    let scene = doc.state.scene.clone();
    let plan = match plan::Plan::from_json(text, origin) {
        Ok(p) => p,
        Err(e) => {
            wb.plan.message = Some(e.to_string());
            return;
        }
    };
    let predictor = match wb.settings.predictor.build_now() {
        Ok(p) => p,
        Err(why) => {
            wb.plan.message = Some(why.to_string());
            return;
        }
    };
    wb.plan.working = true;
    wb.plan.message = Some(if saved {
        format!("loaded {}", origin.display())
    } else {
        "restored the unsaved plan".to_string()
    });
    // A plan with problems still loads, so that the user sees and fixes them.
    wb.spawn("reviewing the loaded plan", ctx, move || {
        Output::Planned(Box::new(prepare(scene, plan, predictor, saved)))
    });
}

fn risk_badge(ui: &mut egui::Ui, risk: f64) {
    let cp_max = PlannerConfig::default().cp_max;
    let colour = if risk > 0.5 {
        egui::Color32::from_rgb(200, 40, 40)
    } else if risk > cp_max {
        egui::Color32::from_rgb(220, 140, 20)
    } else {
        egui::Color32::from_rgb(40, 150, 60)
    };
    ui.label(
        egui::RichText::new(format!("risk {:.2}", risk))
            .color(egui::Color32::WHITE)
            .background_color(colour)
            .small(),
    );
}

fn hazard_text(h: &Hazard) -> String {
    match h {
        Hazard::StillSupports {
            step,
            object,
            supported,
        } => format!(
            "step {}: {object} still holds up {}",
            step + 1,
            supported
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Hazard::Risky {
            step,
            object,
            at_risk,
            score,
        } => format!(
            "step {}: pulling {object} puts {at_risk} at risk ({score:.2})",
            step + 1
        ),
    }
}

pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui, ctx: &egui::Context) {
    let p = &mut wb.plan;
    ui.horizontal(|ui| {
        ui.label("Task:");
        for t in TaskChoice::ALL {
            if ui.selectable_label(p.task == t, t.name()).clicked() && p.task != t {
                p.task = t;
                p.planner = t.planners()[0];
            }
        }
    });
    ui.horizontal_wrapped(|ui| {
        ui.label("Planner:");
        for name in p.task.planners() {
            if ui.selectable_label(p.planner == *name, *name).clicked() {
                p.planner = name;
            }
        }
    });
    match p.task {
        TaskChoice::Extract => {
            ui.label(match p.target {
                Some(t) => format!("Target: object {t} (click another to change)"),
                None => "Target: click an object".to_string(),
            });
        }
        TaskChoice::Replenish => super::new_object_fields(ui, &mut wb.settings.new_object),
        TaskChoice::Pack => {
            ui.horizontal(|ui| {
                ui.label("Bin:");
                ui.add(
                    egui::TextEdit::singleline(&mut wb.settings.bin)
                        .hint_text("BIN.json")
                        .desired_width(200.0),
                );
            });
        }
        TaskChoice::Clear => {}
    }
    let p = &mut wb.plan;
    let can_plan = !p.working && (p.task != TaskChoice::Extract || p.target.is_some());
    ui.horizontal(|ui| {
        if ui
            .add_enabled(can_plan, egui::Button::new("Plan"))
            .clicked()
        {
            start_planning(wb, ctx);
        }
        if wb.plan.working {
            ui.spinner();
        }
    });
    plan_file_row(wb, ui);
    if wb.plan.editor.is_none() {
        if wb.plan.working {
            ui.label("working...");
        }
        return;
    }
    ui.separator();
    review_ui(wb, ui);
    step_through(wb, ui, ctx);
    steps_list(wb, ui, ctx);
    insert_row(wb, ui, ctx);
    ui.horizontal(|ui| {
        let (can_undo, can_redo) = wb
            .plan
            .editor
            .as_ref()
            .map_or((false, false), |e| (e.can_undo(), e.can_redo()));
        if ui
            .add_enabled(can_undo && !wb.plan.working, egui::Button::new("Undo"))
            .on_hover_text("Ctrl+Z")
            .clicked()
        {
            undo(wb, ctx);
        }
        if ui
            .add_enabled(can_redo && !wb.plan.working, egui::Button::new("Redo"))
            .on_hover_text("Ctrl+Shift+Z")
            .clicked()
        {
            redo(wb, ctx);
        }
        let retarget = wb.selection.filter(|_| wb.plan.task == TaskChoice::Extract);
        if ui
            .add_enabled(
                retarget.is_some() && !wb.plan.working,
                egui::Button::new("Set target to selection"),
            )
            .clicked()
            && let Some(target) = retarget
        {
            apply(wb, ctx, Edit::SetTarget { target });
        }
    });
    ui.horizontal(|ui| {
        if ui.button("Approve…").clicked() {
            wb.approve.open = true;
        }
    });
}

fn plan_file_row(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.add(
            egui::TextEdit::singleline(&mut wb.plan.path_text)
                .hint_text("PLAN.json")
                .desired_width(170.0),
        );
        if ui
            .add_enabled(wb.plan.editor.is_some(), egui::Button::new("Save plan"))
            .clicked()
        {
            save(wb);
        }
        if ui.button("Load plan").clicked() {
            load(wb, ui.ctx());
        }
        if wb.plan.dirty {
            ui.label("(unsaved)").on_hover_text("unsaved changes");
        }
    });
}

fn review_ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    let Some(review) = &wb.plan.review else {
        return;
    };
    if review.is_safe() {
        ui.colored_label(egui::Color32::from_rgb(40, 150, 60), "Plan is safe");
    }
    for p in &review.problems {
        ui.colored_label(
            egui::Color32::from_rgb(200, 40, 40),
            format!("cannot run: {}: {}", p.field, p.message),
        );
    }
    for h in &review.hazards {
        ui.colored_label(egui::Color32::from_rgb(220, 140, 20), hazard_text(h));
    }
    if let Some(r) = &wb.plan.rehearsal {
        let verdict = if r.report.success {
            "In the physics twin: success".to_string()
        } else {
            "In the physics twin: something else moved".to_string()
        };
        ui.label(verdict);
    }
}

fn step_through(wb: &mut Workbench, ui: &mut egui::Ui, ctx: &egui::Context) {
    let n = wb.plan.rehearsal.as_ref().map_or(0, |r| r.states.len());
    let p = &mut wb.plan;
    ui.horizontal(|ui| {
        if ui
            .add_enabled(p.step > 0, egui::Button::new("Previous step"))
            .clicked()
        {
            p.step_by(-1);
        }
        let play = if p.playing { "Pause" } else { "Play" };
        if ui.add_enabled(n > 0, egui::Button::new(play)).clicked() {
            p.toggle_play(ctx);
        }
        if ui
            .add_enabled(p.step < n, egui::Button::new("Next step"))
            .clicked()
        {
            p.step_by(1);
        }
    });
    if n > 0 {
        ui.add(egui::Slider::new(&mut p.step, 0..=n).text("step"));
        ui.label(if p.step == 0 {
            "Showing the scene before the plan".to_string()
        } else {
            format!("Showing the scene after step {} of {n}", p.step)
        });
    } else if p.review.as_ref().is_some_and(|r| !r.problems.is_empty()) {
        ui.label("The plan cannot run, so there is nothing to step through.");
    }
}

fn steps_list(wb: &mut Workbench, ui: &mut egui::Ui, ctx: &egui::Context) {
    let Some(editor) = &wb.plan.editor else {
        return;
    };
    let steps: Vec<Step> = editor.plan().steps.clone();
    let moved: Vec<Vec<ObjectId>> = wb.plan.rehearsal.as_ref().map_or(Vec::new(), |r| {
        r.report
            .steps
            .iter()
            .map(|s| s.moved.iter().map(|(id, _)| *id).collect())
            .collect()
    });
    let risks: Vec<f64> = wb.plan.review.as_ref().map_or_else(
        || steps.iter().map(Step::max_risk).collect(),
        |r| {
            r.risks
                .iter()
                .map(|v| v.iter().map(|x| x.score).fold(0.0, f64::max))
                .collect()
        },
    );
    let working = wb.plan.working;
    let mut edit: Option<Edit> = None;
    let mut show: Option<usize> = None;
    let n = steps.len();
    for (i, s) in steps.iter().enumerate() {
        let row = ui.horizontal(|ui| {
            let handle = ui
                .dnd_drag_source(egui::Id::unique(("plan step", i)), i, |ui| {
                    ui.label("::");
                })
                .response
                .on_hover_text("drag to reorder");
            let _ = handle;
            let current = wb.plan.step == i + 1;
            let text = format!(
                "{}. {} {} - {} arm",
                i + 1,
                s.action.name(),
                s.object,
                s.arm
            );
            if ui.selectable_label(current, text).clicked() {
                show = Some(i + 1);
            }
            risk_badge(ui, risks.get(i).copied().unwrap_or(0.0));
            if let Some(m) = moved.get(i).filter(|m| !m.is_empty()) {
                ui.colored_label(
                    egui::Color32::from_rgb(200, 40, 40),
                    format!(
                        "moved {}",
                        m.iter()
                            .map(ToString::to_string)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                );
            }
            let labelled = |ui: &mut egui::Ui, enabled: bool, text: &str, label: String| {
                let r = ui.add_enabled(enabled, egui::Button::new(text).small());
                r.widget_info(|| {
                    egui::WidgetInfo::labeled(egui::Role::Button, enabled, label.clone())
                });
                r.on_hover_text(label.clone()).clicked()
            };
            if labelled(
                ui,
                !working && i > 0,
                "up",
                format!("Move step {} up", i + 1),
            ) {
                edit = Some(Edit::Reorder { from: i, to: i - 1 });
            }
            if labelled(
                ui,
                !working && i + 1 < n,
                "down",
                format!("Move step {} down", i + 1),
            ) {
                edit = Some(Edit::Reorder { from: i, to: i + 1 });
            }
            let other = match s.arm {
                Arm::Left => Arm::Right,
                Arm::Right => Arm::Left,
            };
            if labelled(
                ui,
                !working,
                "arm",
                format!("Use the {other} arm for step {}", i + 1),
            ) {
                edit = Some(Edit::SetArm {
                    index: i,
                    arm: other,
                });
            }
            if labelled(ui, !working, "delete", format!("Delete step {}", i + 1)) {
                edit = Some(Edit::Delete { index: i });
            }
        });
        if let Some(from) = row.response.dnd_release_payload::<usize>()
            && *from != i
            && !working
        {
            edit = Some(Edit::Reorder { from: *from, to: i });
        }
    }
    if let Some(k) = show {
        wb.plan.step = k.min(wb.plan.rehearsal.as_ref().map_or(0, |r| r.states.len()));
    }
    if let Some(e) = edit {
        apply(wb, ctx, e);
    }
}

fn insert_row(wb: &mut Workbench, ui: &mut egui::Ui, ctx: &egui::Context) {
    let p = &mut wb.plan;
    let mut insert = false;
    ui.horizontal(|ui| {
        egui::ComboBox::from_id_salt("insert action")
            .selected_text(p.insert_action.name())
            .show_ui(ui, |ui| {
                for a in [Action::Extract, Action::Hold, Action::Release] {
                    ui.selectable_value(&mut p.insert_action, a, a.name());
                }
            });
        let l = ui.label("object");
        ui.add(egui::DragValue::new(&mut p.insert_object).range(1..=u16::MAX))
            .labelled_by(l.id);
        ui.selectable_value(&mut p.insert_arm, Arm::Left, "left");
        ui.selectable_value(&mut p.insert_arm, Arm::Right, "right");
        insert = ui
            .add_enabled(!p.working, egui::Button::new("Insert step"))
            .on_hover_text("after the step shown")
            .clicked();
    });
    if insert {
        let step = Step::new(p.insert_action, p.insert_object, p.insert_arm);
        let index = p.step.min(p.steps());
        apply(wb, ctx, Edit::Insert { index, step });
    }
}
