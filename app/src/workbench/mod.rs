//! The workbench: an eframe/egui desktop app in immediate mode. Everything on screen is derived
//! each frame from the state below (the document, the plan under edit, the settings); slow work
//! (prediction, planning, edit reviews, simulation) runs on worker threads and lands back here.
//!
//! Panels are small modules with their own state and one `ui` function: `scene_view` (the image
//! with its overlays), `view3d`, `graph_panel` (the collapse prediction graph), `plan_panel`
//! (plan, step through, edit), `annotate` and `approve`.

pub mod annotate;
pub mod approve;
pub mod autosave;
pub mod colours;
pub mod correct;
pub mod document;
pub mod graph_panel;
pub mod jobs;
pub mod plan_panel;
pub mod robot;
pub mod scene_view;
pub mod view3d;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use cairn_core::plan::edit::{Editor, Review};
use cairn_core::plan::simulate::SimulationReport;
use cairn_core::scene::ObjectId;
use cairn_core::support::{Analysis, SupportConfig, analyse};
use eframe::egui;
use serde::{Deserialize, Serialize};

use document::{Document, PredictorKind, State};

/// Which overlays are drawn over the scene view; toggled from one place.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Overlays {
    pub masks: bool,
    pub boxes: bool,
    pub heatmap: bool,
    pub support: bool,
    pub candidates: bool,
    pub grasp_order: bool,
    /// Heatmap value from which a pixel belongs to the collapse area.
    pub threshold: f32,
}

impl Default for Overlays {
    fn default() -> Self {
        Self {
            masks: false,
            boxes: true,
            heatmap: true,
            support: true,
            candidates: false,
            grasp_order: true,
            threshold: SupportConfig::default().collapse_threshold,
        }
    }
}

/// What persists between runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    pub overlays: Overlays,
    pub predictor: PredictorKind,
    pub show_colour: bool,
    pub show_3d: bool,
    pub show_graph: bool,
    pub last_scene: Option<PathBuf>,
    /// Scene folders opened lately, the latest first.
    pub recent: Vec<PathBuf>,
    pub annotator: String,
    pub operator: String,
    /// The new object's size for placement candidates and replenishment, mm.
    pub new_object: [f64; 3],
    pub margin: f64,
    pub bin: String,
    /// The robot cell's API (docs/robot-api.yaml).
    pub robot_url: String,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            overlays: Overlays::default(),
            predictor: PredictorKind::Geometric,
            show_colour: false,
            show_3d: true,
            show_graph: true,
            last_scene: None,
            recent: Vec::new(),
            annotator: String::new(),
            operator: String::new(),
            new_object: [40.0, 120.0, 80.0],
            margin: 10.0,
            bin: String::new(),
            robot_url: "http://127.0.0.1:8750".into(),
        }
    }
}

const SETTINGS_KEY: &str = "cairn-settings";

/// How many scene folders the Recent menu keeps.
const RECENT: usize = 8;

/// A plan and what rehearsing it in the physics twin showed: the scene after every step.
pub struct Rehearsal {
    pub report: SimulationReport,
    /// `states[i]` is the scene after step `i`.
    pub states: Vec<State>,
}

/// What a worker thread hands back.
pub enum Output {
    Analysis {
        state: u64,
        predictor: PredictorKind,
        result: Result<Arc<Analysis>, String>,
    },
    Planned(Box<Result<Planned, String>>),
    Edited(Box<Edited>),
    /// Something to tell the user, such as how sending to the Rerun viewer went.
    Note(String),
    Robot(robot::RobotOutput),
}

pub struct Planned {
    pub editor: Editor,
    pub review: Review,
    pub rehearsal: Option<Rehearsal>,
    /// The plan is what its file holds (loaded, not made or recovered): nothing to save.
    pub saved: bool,
}

pub struct Edited {
    pub editor: Editor,
    pub result: Result<(Review, Option<Rehearsal>), String>,
}

/// The analysis of one scene state with one predictor, as far as it has got.
pub enum Slot {
    Pending,
    Ready(Arc<Analysis>),
    Failed(String),
}

/// A way of leaving the scene on screen that waits for the user's word on unsaved work.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Leaving {
    Quit,
    /// Open this scene folder instead.
    Open(PathBuf),
}

pub struct Workbench {
    pub settings: Settings,
    pub doc: Option<Document>,
    /// Why the last scene could not be opened, shown in the UI.
    pub error: Option<String>,
    pub selection: Option<ObjectId>,
    pub scene_view: scene_view::SceneView,
    pub orbit: view3d::Orbit,
    pub plan: plan_panel::PlanPanel,
    pub annotate: annotate::Annotator,
    pub correct: correct::Corrector,
    pub approve: approve::Approval,
    pub robot: robot::RobotLink,
    pub open_text: String,
    analyses: HashMap<(u64, PredictorKind), Slot>,
    jobs: jobs::Jobs<Output>,
    /// Asking whether to save before leaving the scene (quitting, or opening another).
    pub leaving: Option<Leaving>,
    /// The user chose to quit: the window may close.
    quit_confirmed: bool,
    /// Where work in progress is kept as it changes; none in tests that do not ask for it.
    pub autosave: Option<autosave::Autosave>,
    /// Work a previous run left unsaved, offered back until the user answers.
    pub recovery: Option<autosave::Snapshot>,
}

impl Workbench {
    /// A workbench on the built-in scene (no scene given) or on `scene`, with `plan` loaded.
    pub fn new(settings: Settings, scene: Option<&Path>, plan: Option<&Path>) -> Self {
        let mut wb = Workbench {
            settings,
            doc: None,
            error: None,
            selection: None,
            scene_view: Default::default(),
            orbit: Default::default(),
            plan: Default::default(),
            annotate: Default::default(),
            correct: Default::default(),
            approve: Default::default(),
            robot: Default::default(),
            open_text: String::new(),
            analyses: HashMap::new(),
            jobs: Default::default(),
            leaving: None,
            quit_confirmed: false,
            autosave: None,
            recovery: None,
        };
        match scene {
            Some(dir) => wb.replace_document(dir),
            None => match Document::built_in() {
                Ok(doc) => wb.set_document(doc),
                Err(e) => wb.error = Some(e),
            },
        }
        if let Some(path) = plan {
            wb.plan.path_text = path.display().to_string();
            wb.plan.pending_load = true;
        }
        wb
    }

    /// Keeps work in progress in `autosave` from now on, and offers back what a previous run
    /// left there.
    pub fn with_autosave(mut self, autosave: autosave::Autosave) -> Self {
        match autosave.left_over() {
            Ok(found) => self.recovery = found,
            Err(e) => self.error = Some(e),
        }
        self.autosave = Some(autosave);
        self
    }

    /// Opens a scene folder in place of the one on screen. With unsaved work the user is
    /// asked first (save, discard or stay), as on quitting.
    pub fn open(&mut self, dir: &Path) {
        if self.has_unsaved_work() {
            self.leaving = Some(Leaving::Open(dir.to_path_buf()));
        } else {
            self.replace_document(dir);
        }
    }

    /// Opens a scene folder now, dropping whatever was unsaved; on failure the current scene
    /// stays and the error shows.
    fn replace_document(&mut self, dir: &Path) {
        match Document::open(dir) {
            Ok(doc) => {
                self.settings.last_scene = Some(dir.to_path_buf());
                self.settings.recent.retain(|p| p != dir);
                self.settings.recent.insert(0, dir.to_path_buf());
                self.settings.recent.truncate(RECENT);
                self.set_document(doc);
            }
            Err(e) => self.error = Some(e),
        }
    }

    fn set_document(&mut self, doc: Document) {
        // The built-in scene offers the folder last worked in, one click away.
        self.open_text = if doc.built_in {
            self.settings
                .last_scene
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        } else {
            doc.dir.display().to_string()
        };
        self.error = None;
        self.selection = None;
        self.analyses.clear();
        self.scene_view.forget();
        let path_text = std::mem::take(&mut self.plan.path_text);
        self.plan = plan_panel::PlanPanel::default();
        self.plan.path_text = path_text;
        self.annotate.start(&doc.state.scene);
        self.correct.start();
        self.doc = Some(doc);
    }

    /// Whether anything the user made is not saved yet.
    pub fn has_unsaved_work(&self) -> bool {
        self.plan.dirty || self.annotate.dirty || self.correct.dirty()
    }

    /// The scene state on screen: after the plan step being looked at, or as loaded (always so
    /// while annotating: labels belong to the scene as recorded).
    pub fn shown_state(&self) -> Option<State> {
        let doc = self.doc.as_ref()?;
        let stepped = self
            .plan
            .shown_state()
            .filter(|_| !self.annotate.active && !self.correct.active);
        Some(stepped.cloned().unwrap_or_else(|| doc.state.clone()))
    }

    /// The analysis of a state with the chosen predictor; starts it on a worker if it is not
    /// there yet.
    pub fn analysis(&mut self, state: &State, ctx: &egui::Context) -> &Slot {
        let key = (state.id, self.settings.predictor);
        if !self.analyses.contains_key(&key) {
            let predictor = self.settings.predictor;
            let scene = state.scene.clone();
            let id = state.id;
            // The predictor is built on the worker too: the learned one may still be loading.
            self.jobs.spawn(
                format!("predicting ({})", predictor.name()),
                ctx,
                move || Output::Analysis {
                    state: id,
                    predictor,
                    result: predictor
                        .build()
                        .map_err(|why| format!("{}: {why}", predictor.name()))
                        .and_then(|p| {
                            analyse(&scene, p.as_ref(), &SupportConfig::default())
                                .map(Arc::new)
                                .map_err(|e| e.to_string())
                        }),
                },
            );
            self.analyses.insert(key, Slot::Pending);
        }
        &self.analyses[&key]
    }

    /// Analyses a state on this thread (for tests and the frame benchmark).
    pub fn analyse_now(&mut self, state: &State) {
        let key = (state.id, self.settings.predictor);
        let slot = match self.settings.predictor.build() {
            Ok(p) => match analyse(&state.scene, p.as_ref(), &SupportConfig::default()) {
                Ok(a) => Slot::Ready(Arc::new(a)),
                Err(e) => Slot::Failed(e.to_string()),
            },
            Err(why) => Slot::Failed(why.to_string()),
        };
        self.analyses.insert(key, slot);
    }

    /// The ready analysis of a state with the chosen predictor, if any.
    pub fn ready_analysis(&self, state: &State) -> Option<Arc<Analysis>> {
        match self.analyses.get(&(state.id, self.settings.predictor)) {
            Some(Slot::Ready(a)) => Some(a.clone()),
            _ => None,
        }
    }

    /// Whether any background work is running.
    pub fn is_busy(&self) -> bool {
        self.jobs.is_busy()
    }

    /// Starts background work whose result comes back through [`Output`].
    pub fn spawn(
        &mut self,
        label: impl Into<String>,
        ctx: &egui::Context,
        work: impl FnOnce() -> Output + Send + 'static,
    ) {
        self.jobs.spawn(label, ctx, work);
    }

    fn collect_jobs(&mut self) {
        for done in self.jobs.finished() {
            match done.output {
                Output::Analysis {
                    state,
                    predictor,
                    result,
                } => {
                    let slot = match result {
                        Ok(a) => Slot::Ready(a),
                        Err(e) => Slot::Failed(e),
                    };
                    self.analyses.insert((state, predictor), slot);
                }
                Output::Planned(result) => self.plan.planned(*result),
                Output::Edited(edited) => self.plan.edited(*edited),
                Output::Note(text) => self.plan.message = Some(text),
                Output::Robot(output) => robot::finished(self, output),
            }
        }
    }

    /// One frame of the whole workbench.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.collect_jobs();
        robot::poll(self, &ctx);
        self.keyboard(&ctx);
        self.dropped(&ctx);
        if self.plan.pending_load {
            self.plan.pending_load = false;
            plan_panel::load(self, &ctx);
        }
        self.top_bar(ui);
        self.status_bar(ui);
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui, &ctx));
            });
        if self.settings.show_3d || self.settings.show_graph {
            egui::Panel::right("side views")
                .resizable(true)
                .default_size(300.0)
                .show(ui, |ui| self.side_views(ui));
        }
        egui::CentralPanel::default().show(ui, |ui| self.central(ui, &ctx));
        self.approve_dialog(&ctx);
        self.closing(&ctx);
        self.leaving_dialog(&ctx);
        self.recovery_dialog(&ctx);
        self.keep_autosave();
        if self.plan.playing || self.jobs.is_busy() {
            ctx.request_repaint_after(std::time::Duration::from_millis(50));
        }
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        egui::Panel::top("top bar").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.strong("Cairn");
                ui.separator();
                let name = self.doc.as_ref().map_or("no scene".into(), |d| d.title());
                ui.label(format!("Scene: {name}"));
                ui.separator();
                ui.add(
                    egui::TextEdit::singleline(&mut self.open_text)
                        .hint_text("scene folder")
                        .desired_width(220.0),
                );
                if ui.button("Open").clicked() {
                    let dir = PathBuf::from(self.open_text.trim());
                    self.open(&dir);
                }
                let recent = self.settings.recent.clone();
                ui.add_enabled_ui(!recent.is_empty(), |ui| {
                    ui.menu_button("Recent", |ui| {
                        for dir in recent {
                            if ui.button(dir.display().to_string()).clicked() {
                                self.open(&dir);
                                ui.close();
                            }
                        }
                    })
                    .response
                    .on_hover_text(
                        "scene folders opened lately; drop a folder on the window to open it",
                    )
                });
                let (before, after) = self.doc.as_ref().map_or((None, None), |d| {
                    (d.sibling(-1).cloned(), d.sibling(1).cloned())
                });
                if ui
                    .add_enabled(before.is_some(), egui::Button::new("< Previous scene"))
                    .on_hover_text("Page Up")
                    .clicked()
                {
                    self.go_to_sibling(-1);
                }
                if ui
                    .add_enabled(after.is_some(), egui::Button::new("Next scene >"))
                    .on_hover_text("Page Down")
                    .clicked()
                {
                    self.go_to_sibling(1);
                }
                ui.separator();
                if ui
                    .button("Open in Rerun")
                    .on_hover_text("stream this scene and its plan to a running Rerun viewer")
                    .clicked()
                {
                    self.open_in_rerun(ui.ctx());
                }
                ui.separator();
                ui.checkbox(&mut self.settings.show_3d, "3D view");
                ui.checkbox(&mut self.settings.show_graph, "Graph");
            });
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        egui::Panel::bottom("status bar").show(ui, |ui| {
            ui.horizontal(|ui| {
                let running: Vec<(String, f32)> = self
                    .jobs
                    .running()
                    .map(|(l, t)| (l.to_string(), t))
                    .collect();
                if running.is_empty() {
                    ui.label("Ready");
                } else {
                    ui.spinner();
                    let text: Vec<String> = running
                        .iter()
                        .map(|(l, t)| format!("{l} {t:.1} s"))
                        .collect();
                    ui.label(text.join(", "));
                }
                if let Some(m) = &self.plan.message {
                    ui.separator();
                    ui.label(m);
                }
                if let Some(r) = self.robot.summary() {
                    ui.separator();
                    ui.label(r);
                }
                if let Some(e) = self.autosave.as_ref().and_then(|a| a.error.as_ref()) {
                    ui.separator();
                    ui.colored_label(ui.visuals().warn_fg_color, e);
                }
            });
        });
    }

    fn controls(&mut self, ui: &mut egui::Ui, ctx: &egui::Context) {
        ui.heading("Overlays");
        self.overlay_controls(ui);
        ui.separator();
        // The annotator works through a folder and needs no plan: their controls come first.
        correct::ui(self, ui);
        ui.separator();
        annotate::ui(self, ui, ctx);
        ui.separator();
        ui.heading("Plan");
        plan_panel::ui(self, ui, ctx);
    }

    fn overlay_controls(&mut self, ui: &mut egui::Ui) {
        let s = &mut self.settings;
        ui.horizontal(|ui| {
            ui.label("Image:");
            ui.selectable_value(&mut s.show_colour, false, "Depth");
            ui.selectable_value(&mut s.show_colour, true, "Colour");
        });
        ui.horizontal(|ui| {
            ui.label("Predictor:");
            for kind in PredictorKind::ALL {
                let availability = kind.availability();
                let r = ui.add_enabled(
                    availability.is_ok(),
                    egui::Button::selectable(s.predictor == kind, kind.name()),
                );
                let r = match availability {
                    Err(why) => {
                        // Ask again soon: a model that is loading becomes available by itself.
                        ui.ctx()
                            .request_repaint_after(std::time::Duration::from_millis(250));
                        r.on_disabled_hover_text(why)
                    }
                    Ok(()) => r,
                };
                if r.clicked() {
                    s.predictor = kind;
                }
            }
        });
        let o = &mut s.overlays;
        ui.horizontal_wrapped(|ui| {
            ui.checkbox(&mut o.masks, "Masks");
            ui.checkbox(&mut o.boxes, "Boxes");
            ui.checkbox(&mut o.heatmap, "Heatmap");
            ui.checkbox(&mut o.support, "Support graph");
            ui.checkbox(&mut o.candidates, "Candidates");
            ui.checkbox(&mut o.grasp_order, "Grasp order");
        });
        ui.add(egui::Slider::new(&mut o.threshold, 0.05..=0.95).text("collapse threshold"));
        if o.candidates {
            new_object_fields(ui, &mut s.new_object);
            ui.horizontal(|ui| {
                let l = ui.label("Finger margin g (mm)");
                ui.add(egui::DragValue::new(&mut s.margin).range(0.0..=50.0))
                    .labelled_by(l.id);
            });
        }
    }

    fn side_views(&mut self, ui: &mut egui::Ui) {
        let Some(state) = self.shown_state() else {
            return;
        };
        let analysis = self.ready_analysis(&state);
        if self.settings.show_3d {
            ui.strong("3D");
            let h = if self.settings.show_graph {
                ui.available_height() * 0.5
            } else {
                ui.available_height()
            };
            view3d::ui(&mut self.orbit, ui, &state.scene, self.selection, h);
        }
        if self.settings.show_graph {
            ui.separator();
            ui.strong("Collapse prediction graph");
            match (&analysis, self.selection) {
                (Some(a), Some(target)) => {
                    if let Some(clicked) = graph_panel::ui(ui, a, target) {
                        self.select(clicked);
                    }
                }
                (None, _) => {
                    ui.label("waiting for the prediction...");
                }
                (_, None) => {
                    ui.label("Click an object to see what it holds up, level by level.");
                }
            }
        }
    }

    fn central(&mut self, ui: &mut egui::Ui, ctx: &egui::Context) {
        if let Some(e) = self.error.clone() {
            ui.horizontal(|ui| {
                ui.colored_label(egui::Color32::from_rgb(200, 40, 40), "Cannot open scene:");
                if ui.small_button("Dismiss").clicked() {
                    self.error = None;
                }
            });
            ui.label(e);
            ui.separator();
        }
        let Some(state) = self.shown_state() else {
            ui.label("Open a scene folder above.");
            return;
        };
        let slot_text = match self.analysis(&state, ctx) {
            Slot::Pending => Some("predicting...".to_string()),
            Slot::Failed(e) => Some(format!("no prediction: {e}")),
            Slot::Ready(_) => None,
        };
        if let Some(t) = slot_text {
            ui.label(t);
        }
        let analysis = self.ready_analysis(&state);
        let input = scene_view::Input {
            state: &state,
            analysis: analysis.as_deref(),
            settings: &self.settings,
            selection: self.selection,
            plan: self.plan.editor.as_ref().map(|e| e.plan()),
            annotations: self.annotate.active.then_some(&self.annotate.relations[..]),
            pending_supporter: self.annotate.pending,
            sketch: self.correct.sketch(),
        };
        let out = self.scene_view.ui(ui, &input);
        if self.correct.active {
            if let Some((x, y)) = out.clicked_pixel {
                ctx.request_repaint();
                if let Some(c) = self
                    .correct
                    .click([f64::from(x), f64::from(y)], out.clicked)
                {
                    correct::apply(self, c);
                }
            }
        } else if let Some(clicked) = out.clicked {
            // The panels drawn before this one show the click on the next frame.
            ctx.request_repaint();
            if self.annotate.active {
                self.annotate.click(clicked);
            } else {
                self.select(clicked);
            }
        }
    }

    /// Streams the scene as loaded and the plan to a Rerun viewer listening at its default
    /// address, on a worker.
    pub fn open_in_rerun(&mut self, ctx: &egui::Context) {
        let Some(doc) = &self.doc else { return };
        let predictor = match self.settings.predictor.build_now() {
            Ok(p) => p,
            Err(why) => {
                self.plan.message = Some(format!("cannot record: {why}"));
                return;
            }
        };
        let input = crate::record::Input {
            name: if doc.built_in {
                "default".to_string()
            } else {
                crate::record::entity_name(&doc.dir)
            },
            scene: doc.state.scene.clone(),
            plan: self.plan.editor.as_ref().map(|e| e.plan().clone()),
        };
        let [w, h, _] = self.settings.new_object;
        let opts = crate::record::Options {
            predictor,
            candidate: (w, h, self.settings.margin),
            cloud_stride: 4,
        };
        self.spawn("sending to Rerun", ctx, move || {
            Output::Note(
                match crate::record::connect(None, std::slice::from_ref(&input), &opts, &|| {}) {
                    Ok(s) => format!(
                        "sent {} objects and {} plan steps to Rerun",
                        s.objects, s.steps
                    ),
                    Err(e) => format!("cannot send to Rerun: {e:#}"),
                },
            )
        });
    }

    /// Selects an object; it becomes the plan's target.
    pub fn select(&mut self, id: ObjectId) {
        self.selection = Some(id);
        self.plan.target = Some(id);
    }

    fn keyboard(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        use egui::{Key, KeyboardShortcut, Modifiers};
        let redo = KeyboardShortcut::new(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z);
        let undo = KeyboardShortcut::new(Modifiers::COMMAND, Key::Z);
        // Redo first: its shortcut contains undo's.
        // While correcting, undo and redo are the masks'.
        if ctx.input_mut(|i| i.consume_shortcut(&redo)) {
            if self.correct.active {
                correct::redo(self);
            } else {
                plan_panel::redo(self, ctx);
            }
        }
        if ctx.input_mut(|i| i.consume_shortcut(&undo)) {
            if self.correct.active {
                correct::undo(self);
            } else {
                plan_panel::undo(self, ctx);
            }
        }
        let (left, right, space, page_up, page_down) = ctx.input(|i| {
            (
                i.key_pressed(Key::ArrowLeft),
                i.key_pressed(Key::ArrowRight),
                i.key_pressed(Key::Space),
                i.key_pressed(Key::PageUp),
                i.key_pressed(Key::PageDown),
            )
        });
        if left {
            self.plan.step_by(-1);
        }
        if right {
            self.plan.step_by(1);
        }
        if space {
            self.plan.toggle_play(ctx);
        }
        if page_up {
            self.go_to_sibling(-1);
        }
        if page_down {
            self.go_to_sibling(1);
        }
        self.plan.advance_playback(ctx);
    }

    /// The next or previous scene in the folder. Annotations made on this one are saved first,
    /// so that a folder can be labelled scene after scene without a dialog each time; unsaved
    /// plan edits are asked about, as on any way of leaving the scene.
    pub fn go_to_sibling(&mut self, step: isize) {
        let Some(next) = self.doc.as_ref().and_then(|d| d.sibling(step)).cloned() else {
            return;
        };
        if self.annotate.dirty {
            annotate::save(self);
            if self.annotate.dirty {
                return;
            }
        }
        if self.correct.dirty() {
            correct::save(self);
            if self.correct.dirty() {
                return;
            }
        }
        self.open(&next);
    }

    /// A scene folder dropped on the window opens (a file dropped from one opens its folder).
    fn dropped(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input(|i| i.raw.dropped_files.first().map(|f| f.path().to_path_buf()));
        if let Some(path) = dropped {
            let dir = if path.is_dir() {
                path
            } else {
                path.parent().map(Path::to_path_buf).unwrap_or(path)
            };
            self.open(&dir);
        }
    }

    /// What is unsaved now, for the autosave.
    fn work_in_progress(&self) -> Option<autosave::Snapshot> {
        let doc = self.doc.as_ref()?;
        let plan = self
            .plan
            .dirty
            .then(|| self.plan.editor.as_ref().map(|e| e.plan().to_json()))
            .flatten();
        let annotations = self.annotate.dirty.then(|| self.annotate.relations.clone());
        let corrections = self.correct.dirty().then(|| self.correct.applied.clone());
        (plan.is_some() || annotations.is_some() || corrections.is_some()).then(|| {
            let mut snapshot = autosave::Snapshot::new(
                (!doc.built_in).then(|| doc.dir.clone()),
                plan,
                self.plan.path_text.clone(),
                annotations,
            );
            snapshot.corrections = corrections;
            snapshot
        })
    }

    fn keep_autosave(&mut self) {
        // While the previous run's work is offered, its file stays as it is; while a worker
        // has the plan, the last snapshot of it stands.
        if self.recovery.is_some() || (self.plan.dirty && self.plan.editor.is_none()) {
            return;
        }
        let now = self.work_in_progress();
        if let Some(a) = &mut self.autosave {
            a.keep(now);
        }
    }

    /// Takes the previous run's unsaved work back: its scene, its plan and its annotations.
    pub fn restore(&mut self, ctx: &egui::Context) {
        let Some(snapshot) = self.recovery.take() else {
            return;
        };
        match &snapshot.scene {
            Some(dir) => self.replace_document(dir),
            None => match Document::built_in() {
                Ok(doc) => self.set_document(doc),
                Err(e) => self.error = Some(e),
            },
        }
        // Corrections first: annotations and the plan name the corrected objects.
        for correction in snapshot.corrections.into_iter().flatten() {
            correct::apply(self, correction);
        }
        if let Some(relations) = snapshot.annotations {
            self.annotate.relations = relations;
            self.annotate.dirty = true;
        }
        self.plan.path_text = snapshot.plan_path;
        if let Some(text) = snapshot.plan {
            let origin = autosave_origin(self);
            plan_panel::load_text(self, ctx, &text, &origin, false);
            // Unsaved from here on: while the worker reviews it, the autosave keeps its file.
            self.plan.dirty = self.plan.working;
        }
    }

    fn recovery_dialog(&mut self, ctx: &egui::Context) {
        let Some(snapshot) = &self.recovery else {
            return;
        };
        let text = snapshot.describe();
        egui::Modal::new(egui::Id::unique("recover unsaved work")).show(ctx, |ui| {
            ui.heading("Unsaved work from last time");
            ui.label(format!("Cairn was closed with {text}."));
            ui.horizontal(|ui| {
                if ui.button("Restore").clicked() {
                    self.restore(ctx);
                }
                if ui.button("Discard").clicked() {
                    self.recovery = None;
                }
            });
        });
    }

    /// Asks what to do with unsaved work before opening another scene.
    fn leaving_dialog(&mut self, ctx: &egui::Context) {
        let Some(Leaving::Open(dir)) = self.leaving.clone() else {
            return;
        };
        let modal =
            egui::Modal::new(egui::Id::unique("unsaved work before opening")).show(ctx, |ui| {
                ui.heading("Unsaved work");
                self.unsaved_lines(ui);
                ui.label(format!("Open {} anyway?", dir.display()));
                ui.horizontal(|ui| {
                    if ui.button("Save and open").clicked() {
                        self.save_all();
                        if !self.has_unsaved_work() {
                            self.leaving = None;
                            self.replace_document(&dir);
                        }
                    }
                    if ui.button("Open without saving").clicked() {
                        self.leaving = None;
                        self.replace_document(&dir);
                    }
                    if ui.button("Cancel").clicked() {
                        self.leaving = None;
                    }
                });
            });
        if modal.should_close() {
            self.leaving = None;
        }
    }

    fn unsaved_lines(&self, ui: &mut egui::Ui) {
        if self.plan.dirty {
            ui.label("The plan has edits that are not saved.");
        }
        if self.annotate.dirty {
            ui.label("The scene has annotations that are not saved.");
        }
        if self.correct.dirty() {
            ui.label("The scene has corrected masks that are not saved.");
        }
    }

    /// Saves the plan and the annotations, each where its panel says; a failure shows in the
    /// panel and leaves that work unsaved.
    fn save_all(&mut self) {
        if self.plan.dirty {
            plan_panel::save(self);
        }
        if self.annotate.dirty {
            annotate::save(self);
        }
        if self.correct.dirty() {
            correct::save(self);
        }
    }

    fn approve_dialog(&mut self, ctx: &egui::Context) {
        approve::ui(self, ctx);
    }

    /// Unsaved work is never lost on quit: closing asks first.
    fn closing(&mut self, ctx: &egui::Context) {
        let requested = ctx.input(|i| i.viewport().close_requested());
        if requested && !self.quit_confirmed && self.has_unsaved_work() {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.leaving = Some(Leaving::Quit);
        }
        if self.leaving != Some(Leaving::Quit) {
            return;
        }
        let modal = egui::Modal::new(egui::Id::unique("unsaved work")).show(ctx, |ui| {
            ui.heading("Unsaved work");
            self.unsaved_lines(ui);
            ui.horizontal(|ui| {
                if ui.button("Save and quit").clicked() {
                    self.save_all();
                    if !self.has_unsaved_work() {
                        self.quit(ctx);
                    }
                }
                if ui.button("Quit without saving").clicked() {
                    // Left on purpose: the autosave goes too.
                    self.plan.dirty = false;
                    self.annotate.dirty = false;
                    self.correct.abandon();
                    self.quit(ctx);
                }
                if ui.button("Cancel").clicked() {
                    self.leaving = None;
                }
            });
        });
        if modal.should_close() && self.leaving == Some(Leaving::Quit) {
            self.leaving = None;
        }
    }

    fn quit(&mut self, ctx: &egui::Context) {
        self.leaving = None;
        self.quit_confirmed = true;
        self.keep_autosave();
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }
}

/// The name a recovered plan's problems are reported under.
fn autosave_origin(wb: &Workbench) -> PathBuf {
    wb.autosave.as_ref().map_or_else(
        || PathBuf::from("autosave.json"),
        |a| a.path().to_path_buf(),
    )
}

/// The new object's width, height and depth (mm), each field named for screen readers and tests.
pub fn new_object_fields(ui: &mut egui::Ui, size: &mut [f64; 3]) {
    ui.horizontal(|ui| {
        ui.label("New object (mm):");
        for (name, v) in ["W", "H", "D"].into_iter().zip(size.iter_mut()) {
            let l = ui.label(name);
            ui.add(egui::DragValue::new(v).range(1.0..=330.0).speed(1.0))
                .labelled_by(l.id);
        }
    });
}

struct App {
    workbench: Workbench,
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.workbench.ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.workbench.settings);
    }
}

/// Opens the workbench window: on the built-in scene, or on `scene` with `plan` loaded.
pub fn run(scene: Option<PathBuf>, plan: Option<PathBuf>) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("Cairn")
            .with_inner_size([1400.0, 860.0]),
        ..Default::default()
    };
    eframe::run_native(
        "Cairn",
        options,
        Box::new(move |cc| {
            let settings = cc
                .storage
                .and_then(|s| eframe::get_value::<Settings>(s, SETTINGS_KEY))
                .unwrap_or_default();
            let mut workbench = Workbench::new(settings, scene.as_deref(), plan.as_deref());
            match autosave::Autosave::default_path() {
                Some(path) => workbench = workbench.with_autosave(autosave::Autosave::at(path)),
                None => tracing::warn!(
                    "no folder for the autosave: work in progress is kept in memory only"
                ),
            }
            Ok(Box::new(App { workbench }))
        }),
    )
    .map_err(|e| anyhow::anyhow!("cannot open the workbench window: {e}"))
}
