//! The workbench driven through its UI with egui_kittest: labels are found in the accessibility
//! tree and clicked, keys are pressed, and the tests check the state and files that result.

use std::path::Path;
use std::time::{Duration, Instant};

use cairn_app::workbench::{Settings, Workbench};
use cairn_core::scene::ObjectId;
use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};

fn harness(wb: Workbench) -> Harness<'static, Workbench> {
    Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, wb: &mut Workbench| wb.ui(ui), wb)
}

fn default_workbench() -> Harness<'static, Workbench> {
    harness(Workbench::new(Settings::default(), None, None))
}

/// Steps frames until background work is done (prediction, planning, reviews).
fn settle(h: &mut Harness<'_, Workbench>) {
    let start = Instant::now();
    loop {
        h.run_steps(2);
        if !h.state().is_busy() {
            h.run_steps(2);
            if !h.state().is_busy() {
                return;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "background work did not finish"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Clicks the scene view where object `id` is seen (its mask's centroid), as a user would.
fn click_object(h: &mut Harness<'_, Workbench>, id: ObjectId) {
    let scene = h.state().shown_state().unwrap().scene;
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (u, v, p) in scene.masks.enumerate_pixels() {
        if p.0[0] == id {
            sx += u as f32;
            sy += v as f32;
            n += 1.0;
        }
    }
    assert!(n > 0.0, "object {id} is not visible");
    click_pixel(h, sx / n, sy / n);
}

fn order(h: &Harness<'_, Workbench>) -> Vec<ObjectId> {
    h.state()
        .plan
        .editor
        .as_ref()
        .unwrap()
        .plan()
        .steps
        .iter()
        .map(|s| s.object)
        .collect()
}

#[test]
fn plan_step_through_reorder_and_undo() {
    let mut h = default_workbench();
    settle(&mut h);
    assert_eq!(
        h.state().doc.as_ref().unwrap().title(),
        "default (built in)"
    );
    // Object 1 (the bottom cereal box) holds up most of the pile.
    click_object(&mut h, 1);
    assert_eq!(h.state().selection, Some(1));
    assert_eq!(h.state().plan.target, Some(1));
    h.get_by_role_and_label(egui::Role::Button, "Plan").click();
    settle(&mut h);
    let steps = h.state().plan.steps();
    assert!(
        steps >= 2,
        "a multi-step plan for the bottom box: {:?}",
        h.state().plan.message
    );
    assert_eq!(*order(&h).last().unwrap(), 1, "the target comes out last");
    // Step through to the end and back.
    let n = h.state().plan.rehearsal.as_ref().unwrap().states.len();
    for k in 1..=n {
        h.get_by_label("Next step").click();
        h.run_steps(1);
        assert_eq!(h.state().plan.step, k);
    }
    assert!(
        h.state().shown_state().unwrap().scene.object(1).is_none(),
        "target is out"
    );
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(1);
    assert_eq!(h.state().plan.step, n - 1);
    for _ in 0..n {
        if h.state().plan.step == 0 {
            break;
        }
        h.get_by_label("Previous step").click();
        h.run_steps(1);
    }
    assert_eq!(h.state().plan.step, 0);
    // Reorder: the target's pull one step earlier, before the object resting on it; the review
    // says the result is unsafe; undo restores it.
    let before = order(&h);
    h.get_by_label(&format!("Move step {steps} up")).click();
    settle(&mut h);
    let mut swapped = before.clone();
    swapped.swap(steps - 2, steps - 1);
    assert_eq!(order(&h), swapped);
    assert!(h.state().plan.dirty);
    assert!(!h.state().plan.review.as_ref().unwrap().is_safe());
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut h);
    assert_eq!(order(&h), before);
    // Save the plan; the file is a plan the core reads back.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("PLAN.json");
    h.state_mut().plan.path_text = path.display().to_string();
    h.get_by_label("Save plan").click();
    h.run_steps(2);
    assert!(!h.state().plan.dirty);
    let saved = std::fs::read_to_string(&path).unwrap();
    assert!(saved.contains("\"task\": \"extract\""), "{saved}");
    // Approval needs the operator's name and an explicit confirmation.
    h.get_by_label("Approve…").click();
    h.run_steps(2);
    h.get_by_label("Approve and write").click();
    h.run_steps(1);
    let approved = dir.path().join("PLAN.approved.json");
    assert!(
        !approved.exists(),
        "approved without a name or a confirmation"
    );
    h.state_mut().settings.operator = "grace".into();
    h.get_by_label("I have checked this plan against this scene")
        .click();
    h.run_steps(1);
    h.get_by_label("Approve and write").click();
    h.run_steps(2);
    let text = std::fs::read_to_string(&approved).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["operator"], "grace");
    assert_eq!(v["plan"]["target"], 1);
    assert!(cairn_core::robot::envelope::Envelope::parse(text.as_bytes()).is_ok());
    // Send it to a robot on loopback and follow it there until it has run.
    let robot = Robot::start();
    h.state_mut().settings.robot_url = robot.url.clone();
    h.state_mut().robot.token = robot.token.clone();
    h.state_mut().robot.outbox = dir.path().join("outbox");
    h.get_by_label("Send to robot").click();
    let start = Instant::now();
    loop {
        h.run_steps(2);
        let summary = h.state().robot.summary().unwrap_or_default();
        if summary.contains("succeeded") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the robot never finished: {summary}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let plans = robot.executor.list();
    assert_eq!(plans.len(), 1);
    assert_eq!(plans[0].envelope.operator, "grace");
}

/// The robot API with the reference executor, in this process, on a free loopback port.
struct Robot {
    url: String,
    token: String,
    executor: cairn_core::robot::executor::Executor,
    _state: tempfile::TempDir,
}

impl Robot {
    fn start() -> Robot {
        use cairn_core::robot::executor::{Executor, KnownScene, Timing};
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/default");
        let state = tempfile::tempdir().unwrap();
        let executor = Executor::open(
            state.path(),
            vec![KnownScene {
                name: "default".into(),
                sha256: cairn_core::robot::envelope::scene_sha256(&dir).unwrap(),
                scene: std::sync::Arc::new(cairn_core::scene::format::load(&dir).unwrap()),
            }],
            Timing {
                time_scale: 0.0,
                ..Timing::default()
            },
            Default::default(),
        )
        .unwrap();
        executor.start();
        let token = "kittest".to_string();
        let (tx, rx) = std::sync::mpsc::channel();
        let (serving, t) = (executor.clone(), token.clone());
        std::thread::spawn(move || {
            let runtime = tokio::runtime::Runtime::new().unwrap();
            runtime.block_on(async move {
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
                tx.send(listener.local_addr().unwrap()).unwrap();
                cairn_app::robot::server::serve(listener, serving, &t, std::future::pending())
                    .await
                    .unwrap();
            });
        });
        let addr = rx.recv().unwrap();
        Robot {
            url: format!("http://{addr}"),
            token,
            executor,
            _state: state,
        }
    }
}

#[test]
fn annotate_add_delete_and_save() {
    let mut h = default_workbench();
    settle(&mut h);
    h.get_by_label("Annotation mode").click();
    h.run_steps(2);
    h.get_by_label("Clear all").click();
    h.run_steps(1);
    assert!(h.state().annotate.relations.is_empty());
    // Supporter first, then what it holds up.
    click_object(&mut h, 1);
    click_object(&mut h, 5);
    assert_eq!(h.state().annotate.relations, vec![(1, 5)]);
    click_object(&mut h, 2);
    click_object(&mut h, 3);
    assert_eq!(h.state().annotate.relations, vec![(1, 5), (2, 3)]);
    assert!(
        h.state().selection.is_none(),
        "clicks annotate, they do not select"
    );
    h.get_by_label("2 supports 3").click();
    h.run_steps(1);
    h.get_by_label("Delete relation").click();
    h.run_steps(1);
    assert_eq!(h.state().annotate.relations, vec![(1, 5)]);
    // The built-in scene is read-only: saving needs a name and a folder for the copy.
    h.get_by_label("Save annotations").click();
    h.run_steps(1);
    assert!(h.state().annotate.dirty);
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("labelled");
    h.state_mut().settings.annotator = "ada".into();
    h.state_mut().annotate.save_to = copy.display().to_string();
    h.get_by_label("Save annotations").click();
    h.run_steps(1);
    assert!(
        !h.state().annotate.dirty,
        "{:?}",
        h.state().annotate.message
    );
    let saved = cairn_core::scene::load(&copy).unwrap();
    assert_eq!(saved.support.len(), 1);
    assert_eq!(
        (saved.support[0].supporter, saved.support[0].supported),
        (1, 5)
    );
    let json = std::fs::read_to_string(copy.join("scene.json")).unwrap();
    assert!(json.contains("ada"), "{json}");
}

#[test]
fn a_broken_scene_shows_its_error_and_the_workbench_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.json"), "{ not json").unwrap();
    let mut h = harness(Workbench::new(Settings::default(), Some(dir.path()), None));
    h.run_steps(3);
    h.get_by_label("Cannot open scene:");
    assert!(h.state().error.as_ref().unwrap().contains("scene.json"));
    // Opening a good one from the UI clears it.
    let good = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/column-of-three");
    h.state_mut().open_text = good.display().to_string();
    h.get_by_label("Open").click();
    settle(&mut h);
    assert!(h.state().error.is_none());
    assert_eq!(h.state().doc.as_ref().unwrap().state.scene.objects.len(), 3);
}

#[test]
fn the_learned_predictor_loads_off_the_ui_thread_and_paints_heatmaps() {
    let mut h = default_workbench();
    settle(&mut h);
    // The button is enabled once the model has loaded on its own thread.
    let start = Instant::now();
    while h.get_by_label("learned").accesskit_node().is_disabled() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the model never loaded"
        );
        std::thread::sleep(Duration::from_millis(50));
        h.run_steps(1);
    }
    h.get_by_label("learned").click();
    h.run_steps(1);
    settle(&mut h);
    assert_eq!(h.state().settings.predictor.name(), "learned");
    let state = h.state().shown_state().unwrap();
    let analysis = h
        .state()
        .ready_analysis(&state)
        .expect("the learned predictor's analysis is ready");
    assert_eq!(analysis.predictions.len(), state.scene.objects.len());
}

fn scene_dir(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn scene_name(h: &Harness<'_, Workbench>) -> String {
    h.state().doc.as_ref().unwrap().title()
}

/// A workbench on `scene` with a plan made and not saved.
fn with_unsaved_plan(scene: &str) -> Harness<'static, Workbench> {
    let dir = scene_dir(scene);
    let mut h = harness(Workbench::new(Settings::default(), Some(&dir), None));
    settle(&mut h);
    h.state_mut().plan.task = cairn_app::workbench::plan_panel::TaskChoice::Clear;
    // The Plan button is enabled once a frame has drawn the task.
    h.run_steps(1);
    h.get_by_role_and_label(egui::Role::Button, "Plan").click();
    settle(&mut h);
    assert!(h.state().plan.steps() > 0, "{:?}", h.state().plan.message);
    assert!(h.state().plan.dirty, "a new plan is unsaved");
    h
}

/// Asserts that leaving was stopped by the unsaved-work question, with the plan still there,
/// and answers it with `answer`.
fn asked_then(h: &mut Harness<'_, Workbench>, stayed_on: &str, answer: &str) {
    h.run_steps(2);
    h.get_by_label("The plan has edits that are not saved.");
    assert_eq!(
        scene_name(h),
        stayed_on,
        "nothing is left before the answer"
    );
    assert!(h.state().plan.editor.is_some() && h.state().plan.dirty);
    h.get_by_role_and_label(egui::Role::Button, answer).click();
    h.run_steps(2);
}

#[test]
fn every_way_of_leaving_a_scene_asks_before_dropping_unsaved_plan_edits() {
    let here = scene_dir("column-of-three").display().to_string();
    let there = scene_dir("default");
    // The Open field.
    let mut h = with_unsaved_plan("column-of-three");
    h.state_mut().open_text = there.display().to_string();
    h.get_by_label("Open").click();
    asked_then(&mut h, &here, "Cancel");
    assert_eq!(scene_name(&h), here, "Cancel stays");
    assert!(h.state().plan.dirty && h.state().plan.editor.is_some());
    // Page Down (column-of-three's next folder by name is default).
    h.key_press(egui::Key::PageDown);
    asked_then(&mut h, &here, "Cancel");
    // A pick from the Recent menu.
    h.state_mut().settings.recent = vec![there.clone()];
    h.run_steps(1);
    h.get_by_label("Recent").click();
    h.run_steps(2);
    h.get_by_label(&there.display().to_string()).click();
    asked_then(&mut h, &here, "Cancel");
    // A folder dropped on the window.
    h.input_mut()
        .dropped_files
        .push(std::sync::Arc::new(DroppedFolder(there.clone())));
    asked_then(&mut h, &here, "Open without saving");
    assert_eq!(
        scene_name(&h),
        there.display().to_string(),
        "the user chose to go"
    );
    assert!(!h.state().plan.dirty && h.state().plan.editor.is_none());
}

/// A folder dropped on the window, as the windowing layer hands it to egui.
#[derive(Debug)]
struct DroppedFolder(std::path::PathBuf);

impl egui::DroppedFile for DroppedFolder {
    fn path(&self) -> &std::path::Path {
        &self.0
    }

    fn bytes(&self) -> Result<Vec<u8>, String> {
        Err("a folder has no bytes".into())
    }
}

#[test]
fn save_and_open_saves_the_plan_where_the_panel_says_then_opens() {
    let mut h = with_unsaved_plan("column-of-three");
    let out = tempfile::tempdir().unwrap();
    let path = out.path().join("clear.json");
    h.state_mut().plan.path_text = path.display().to_string();
    let steps: Vec<ObjectId> = order(&h);
    h.key_press(egui::Key::PageDown);
    asked_then(
        &mut h,
        &scene_dir("column-of-three").display().to_string(),
        "Save and open",
    );
    assert_eq!(scene_name(&h), scene_dir("default").display().to_string());
    let scene = cairn_core::scene::load(&scene_dir("column-of-three")).unwrap();
    let saved = cairn_core::plan::load(&path, &scene).unwrap();
    assert_eq!(
        saved.steps.iter().map(|s| s.object).collect::<Vec<_>>(),
        steps
    );
}

#[test]
fn unsaved_annotations_are_asked_about_on_open_and_saved_on_page_down() {
    // A copy of two sample scenes, so that saving annotations writes nowhere shared.
    let tmp = tempfile::tempdir().unwrap();
    for name in ["column-of-three", "default"] {
        let to = tmp.path().join(name);
        std::fs::create_dir(&to).unwrap();
        for f in std::fs::read_dir(scene_dir(name)).unwrap() {
            let f = f.unwrap().path();
            std::fs::copy(&f, to.join(f.file_name().unwrap())).unwrap();
        }
    }
    let first = tmp.path().join("column-of-three");
    let second = tmp.path().join("default");
    let settings = Settings {
        annotator: "ada".into(),
        ..Settings::default()
    };
    let mut h = harness(Workbench::new(settings, Some(&first), None));
    settle(&mut h);
    h.get_by_label("Annotation mode").click();
    h.run_steps(2);
    h.get_by_label("Clear all").click();
    h.run_steps(1);
    click_object(&mut h, 3);
    click_object(&mut h, 1);
    assert!(h.state().annotate.dirty);
    h.state_mut().open_text = second.display().to_string();
    h.get_by_label("Open").click();
    h.run_steps(2);
    h.get_by_label("The scene has annotations that are not saved.");
    h.get_by_role_and_label(egui::Role::Button, "Cancel")
        .click();
    h.run_steps(1);
    assert_eq!(h.state().annotate.relations, vec![(3, 1)]);
    // Page Down saves annotations first (a folder is labelled scene after scene), then goes.
    h.key_press(egui::Key::PageDown);
    settle(&mut h);
    assert_eq!(scene_name(&h), second.display().to_string());
    let saved = cairn_core::scene::load(&first).unwrap();
    let pairs: Vec<_> = saved
        .support
        .iter()
        .map(|r| (r.supporter, r.supported))
        .collect();
    assert_eq!(pairs, vec![(3, 1)]);
    // Page Up goes back, and at the first folder it stays.
    h.key_press(egui::Key::PageUp);
    settle(&mut h);
    assert_eq!(scene_name(&h), first.display().to_string());
    h.key_press(egui::Key::PageUp);
    settle(&mut h);
    assert_eq!(scene_name(&h), first.display().to_string());
}

#[test]
fn work_a_crash_left_unsaved_is_offered_back_on_the_next_start() {
    use cairn_app::workbench::autosave::Autosave;
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("autosave.json");
    let dir = scene_dir("column-of-three");
    let start = |file: &Path| {
        harness(
            Workbench::new(Settings::default(), Some(&dir), None)
                .with_autosave(Autosave::at(file.to_path_buf())),
        )
    };
    let mut h = start(&file);
    settle(&mut h);
    h.state_mut().plan.task = cairn_app::workbench::plan_panel::TaskChoice::Clear;
    // The Plan button is enabled once a frame has drawn the task.
    h.run_steps(1);
    h.get_by_role_and_label(egui::Role::Button, "Plan").click();
    settle(&mut h);
    let steps = order(&h);
    assert!(
        file.exists(),
        "the unsaved plan is on disk as soon as it is made"
    );
    // The process dies: no dialog, no save.
    drop(h);
    let mut h = start(&file);
    h.run_steps(2);
    h.get_by_label("Unsaved work from last time");
    h.get_by_role_and_label(egui::Role::Button, "Restore")
        .click();
    settle(&mut h);
    assert_eq!(order(&h), steps);
    assert!(h.state().plan.dirty, "the restored plan is still unsaved");
    assert!(file.exists());
    // Saving it ends the autosave.
    let out = tmp.path().join("plan.json");
    h.state_mut().plan.path_text = out.display().to_string();
    h.get_by_label("Save plan").click();
    h.run_steps(2);
    assert!(!h.state().plan.dirty && out.exists());
    assert!(!file.exists(), "nothing unsaved, nothing kept");
    // Discarding what is offered removes it too.
    std::fs::write(
        &file,
        serde_json::to_vec(&cairn_app::workbench::autosave::Snapshot::new(
            Some(dir.clone()),
            None,
            String::new(),
            Some(vec![(1, 2)]),
        ))
        .unwrap(),
    )
    .unwrap();
    let mut h = start(&file);
    h.run_steps(2);
    h.get_by_role_and_label(egui::Role::Button, "Discard")
        .click();
    h.run_steps(2);
    assert!(!file.exists());
    assert!(!h.state().annotate.dirty);
}

/// The main view rendered by wgpu on the CPU: the default scene with the heatmap of the bottom
/// box, the support graph, the grasp order and the placement candidates on. It needs a wgpu
/// adapter (Mesa's lavapipe, Debian's mesa-vulkan-drivers), which a machine with only the Rust
/// toolchain lacks; `.ci/run` installs it and runs the ignored tests.
#[test]
#[ignore = "needs a wgpu adapter: apt-get install mesa-vulkan-drivers, then run with --ignored"]
fn main_view_snapshot() {
    use cairn_app::workbench::Overlays;
    let settings = Settings {
        overlays: Overlays {
            candidates: true,
            ..Overlays::default()
        },
        ..Settings::default()
    };
    // The learned model loads on a thread of its own and its button is greyed until then: load
    // it first, so that the picture does not depend on how fast that thread was.
    cairn_core::collapse::learned::LearnedPredictor::bundled().expect("the bundled model loads");
    let mut wb = Workbench::new(settings, None, None);
    let state = wb.shown_state().unwrap();
    wb.analyse_now(&state);
    wb.select(1);
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 860.0))
        .wgpu()
        .build_ui_state(|ui, wb: &mut Workbench| wb.ui(ui), wb);
    h.run_steps(4);
    let options = egui_kittest::SnapshotOptions::new().output_path(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/workbench/snapshots"),
    );
    h.snapshot_options("main_view", &options);
}

/// Clicks the scene view at image pixel (`x`, `y`).
fn click_pixel(h: &mut Harness<'_, Workbench>, x: f32, y: f32) {
    let view = h.get_by_label("Scene view").rect();
    let scene = h.state().shown_state().unwrap().scene;
    let (w, hgt) = (scene.camera.width as f32, scene.camera.height as f32);
    let scale = (view.width() / w).min(view.height() / hgt);
    let origin = view.center() - egui::vec2(w * scale, hgt * scale) / 2.0;
    let pos = origin + egui::vec2((x + 0.5) * scale, (y + 0.5) * scale);
    h.hover_at(pos);
    h.run_steps(1);
    for pressed in [true, false] {
        h.event(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: egui::Modifiers::NONE,
        });
        h.run_steps(1);
    }
    // Panels drawn before the scene view show the click's effect on the next frame.
    h.run_steps(1);
}

fn object_ids(h: &Harness<'_, Workbench>) -> Vec<ObjectId> {
    let scene = h.state().shown_state().unwrap().scene;
    scene.objects.iter().map(|o| o.id).collect()
}

/// A real frame (test_001 of the annotated set: three boxes stacked on the left, one lying on
/// them, one leaning on the right), copied so that saving writes nowhere shared.
fn real_frame_copy(tmp: &Path) -> std::path::PathBuf {
    let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/real/collapse-net/test_001");
    let to = tmp.join("test_001");
    std::fs::create_dir(&to).unwrap();
    for name in ["scene.json", "depth.png", "masks.png"] {
        std::fs::copy(from.join(name), to.join(name)).unwrap();
    }
    to
}

#[test]
fn segmentation_is_corrected_on_the_scene_view_undone_and_saved() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = real_frame_copy(tmp.path());
    let settings = Settings {
        annotator: "ada".into(),
        ..Settings::default()
    };
    let mut h = harness(Workbench::new(settings, Some(&dir), None));
    settle(&mut h);
    assert_eq!(object_ids(&h), [1, 2, 3, 4, 5]);
    let first_state = h.state().shown_state().unwrap().id;
    h.get_by_label("Correct segmentation").click();
    h.run_steps(2);

    // Merge: the two thin boxes on top of the stack become one.
    h.get_by_label("Merge").click();
    h.run_steps(1);
    click_object(&mut h, 1);
    click_object(&mut h, 2);
    assert_eq!(object_ids(&h), [1, 3, 4, 5]);
    let merged = h.state().shown_state().unwrap();
    assert_ne!(merged.id, first_state, "a correction is a new scene state");
    // Heatmaps and support are derived again for the corrected masks.
    settle(&mut h);
    let analysis = h.state().ready_analysis(&merged).expect("analysed again");
    assert_eq!(analysis.predictions.len(), 4);

    // Undo and redo, by button and by key.
    h.get_by_label("Undo correction").click();
    h.run_steps(1);
    assert_eq!(object_ids(&h), [1, 2, 3, 4, 5]);
    h.get_by_label("Redo correction").click();
    h.run_steps(1);
    assert_eq!(object_ids(&h), [1, 3, 4, 5]);

    // Split it again along the seam between the two (y = 297 in the image, across the stack).
    h.get_by_label("Split").click();
    h.run_steps(1);
    click_pixel(&mut h, 180.0, 297.5);
    click_pixel(&mut h, 240.0, 297.5);
    // The cut-off part takes the next free id.
    assert_eq!(object_ids(&h), [1, 3, 4, 5, 6]);
    let scene = h.state().shown_state().unwrap().scene;
    let above = scene.masks.get_pixel(180, 285).0[0];
    let below = scene.masks.get_pixel(180, 310).0[0];
    assert!(
        above != 0 && below != 0 && above != below,
        "{above} {below}"
    );

    // Delete the box on the right, then paint it back from an outline around it.
    h.get_by_label("Delete").click();
    h.run_steps(1);
    click_object(&mut h, 5);
    assert_eq!(object_ids(&h), [1, 3, 4, 6]);
    h.get_by_label("Paint").click();
    h.run_steps(1);
    // Right of the stack's bottom box, which ends at x = 317.
    for (x, y) in [
        (320.0, 200.0),
        (480.0, 200.0),
        (480.0, 365.0),
        (320.0, 365.0),
    ] {
        click_pixel(&mut h, x, y);
    }
    h.get_by_label("Apply outline").click();
    h.run_steps(1);
    assert_eq!(object_ids(&h), [1, 3, 4, 6, 7]);
    let scene = h.state().shown_state().unwrap().scene;
    let painted = scene.object(7).unwrap().bbox;
    assert!(painted.x >= 320 && painted.width > 140, "{painted:?}");
    assert!(h.state().correct.dirty());

    // Saving writes the masks and the provenance of every correction still applied.
    h.get_by_label("Save masks").click();
    h.run_steps(1);
    assert!(
        !h.state().correct.dirty(),
        "{:?}",
        h.state().correct.message
    );
    let saved = cairn_core::scene::load(&dir).unwrap();
    assert_eq!(saved.objects.len(), 5);
    let masks = &saved.metadata["masks"];
    assert_eq!(masks["source"], "corrected");
    let ops: Vec<&str> = masks["corrections"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["op"].as_str().unwrap())
        .collect();
    assert_eq!(ops, ["merge", "split", "delete", "paint"]);
    assert_eq!(masks["corrections"][0]["by"], "ada");
}

#[test]
fn corrected_masks_are_asked_about_before_leaving() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = real_frame_copy(tmp.path());
    let mut h = harness(Workbench::new(Settings::default(), Some(&dir), None));
    settle(&mut h);
    h.get_by_label("Correct segmentation").click();
    h.run_steps(2);
    h.get_by_label("Delete").click();
    h.run_steps(1);
    click_object(&mut h, 3);
    assert!(h.state().has_unsaved_work());
    h.state_mut().open_text = scene_dir("default").display().to_string();
    h.get_by_label("Open").click();
    h.run_steps(2);
    h.get_by_label("The scene has corrected masks that are not saved.");
    h.get_by_role_and_label(egui::Role::Button, "Cancel")
        .click();
    h.run_steps(1);
    assert_eq!(object_ids(&h), [1, 2, 4, 5]);
}

/// Writes docs/correcting-a-real-frame.png, the picture docs/import.md shows: a real frame's
/// corrected masks with an outline being drawn. Run on purpose, with
/// `cargo test --workspace --test workbench -- --ignored docs_picture`.
#[test]
#[ignore = "writes the docs picture"]
fn docs_picture_of_correcting_a_real_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = real_frame_copy(tmp.path());
    let wb = Workbench::new(Settings::default(), Some(&dir), None);
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 860.0))
        .wgpu()
        .build_ui_state(|ui, wb: &mut Workbench| wb.ui(ui), wb);
    settle(&mut h);
    h.get_by_label("Correct segmentation").click();
    h.run_steps(2);
    h.get_by_label("Merge").click();
    h.run_steps(1);
    click_object(&mut h, 1);
    click_object(&mut h, 2);
    h.get_by_label("Paint").click();
    h.run_steps(1);
    for (x, y) in [(330.0, 215.0), (470.0, 235.0), (440.0, 360.0)] {
        click_pixel(&mut h, x, y);
    }
    settle(&mut h);
    h.run_steps(4);
    let image = h.render().expect("rendered");
    image
        .save(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/correcting-a-real-frame.png"))
        .unwrap();
}

#[test]
fn mask_corrections_a_crash_left_unsaved_are_made_again_on_restore() {
    use cairn_app::workbench::autosave::Autosave;
    let tmp = tempfile::tempdir().unwrap();
    let dir = real_frame_copy(tmp.path());
    let file = tmp.path().join("autosave.json");
    let start = |file: &Path| {
        harness(
            Workbench::new(Settings::default(), Some(&dir), None)
                .with_autosave(Autosave::at(file.to_path_buf())),
        )
    };
    let mut h = start(&file);
    settle(&mut h);
    h.get_by_label("Correct segmentation").click();
    h.run_steps(2);
    h.get_by_label("Merge").click();
    h.run_steps(1);
    click_object(&mut h, 1);
    click_object(&mut h, 2);
    h.run_steps(2);
    assert!(
        file.exists(),
        "the correction is on disk as soon as it is made"
    );
    let masks_on_disk = std::fs::read(dir.join("masks.png")).unwrap();
    drop(h);
    let mut h = start(&file);
    h.run_steps(2);
    h.get_by_label("Unsaved work from last time");
    h.get_by_role_and_label(egui::Role::Button, "Restore")
        .click();
    settle(&mut h);
    assert_eq!(object_ids(&h), [1, 3, 4, 5]);
    assert!(h.state().correct.dirty(), "made again, still unsaved");
    assert_eq!(std::fs::read(dir.join("masks.png")).unwrap(), masks_on_disk);
}
