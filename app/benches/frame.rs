//! One full workbench frame without a window: a 30-object scene with every overlay on (heatmap
//! of a selected target, support graph, candidates, grasp order, masks, boxes, the 3D view and
//! the collapse prediction graph), layout and tessellation included. Peer in the same run: the
//! same frame with every overlay off.

use cairn_app::workbench::{Overlays, Settings, Workbench};
use cairn_core::scene::{OrientedBox, Shelf};
use cairn_core::synth::{BoxesSpec, BuildOptions, SpecBox, build_scene};
use criterion::{Criterion, criterion_group, criterion_main};
use eframe::egui;
use nalgebra::{Point3, Vector3};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// A 6 x 5 wall of 5 cm boxes, settled and rendered at 640 x 480.
fn thirty_boxes() -> tempfile::TempDir {
    let mut boxes = Vec::new();
    for row in 0..5 {
        for col in 0..6 {
            let id = (row * 6 + col + 1) as u16;
            boxes.push(SpecBox {
                id,
                label: format!("box-{id}"),
                geometry: OrientedBox::axis_aligned(
                    Point3::new(
                        0.04 + 0.051 * f64::from(col),
                        0.1,
                        0.0251 + 0.0502 * f64::from(row),
                    ),
                    Vector3::new(0.05, 0.05, 0.05),
                ),
            });
        }
    }
    let spec = BoxesSpec {
        shelf: Shelf::default(),
        boxes,
    };
    let scene = build_scene(&spec, &BuildOptions::default()).expect("the wall builds");
    let dir = tempfile::tempdir().unwrap();
    cairn_core::scene::save(&scene, dir.path()).unwrap();
    dir
}

fn frame(c: &mut Criterion) {
    let dir = thirty_boxes();
    let mut group = c.benchmark_group("frame");
    for (name, overlays) in [
        (
            "all overlays",
            Overlays {
                masks: true,
                boxes: true,
                heatmap: true,
                support: true,
                candidates: true,
                grasp_order: true,
                ..Overlays::default()
            },
        ),
        (
            "no overlays",
            Overlays {
                masks: false,
                boxes: false,
                heatmap: false,
                support: false,
                candidates: false,
                grasp_order: false,
                ..Overlays::default()
            },
        ),
    ] {
        let settings = Settings {
            overlays,
            ..Settings::default()
        };
        let mut wb = Workbench::new(settings, Some(dir.path()), None);
        let state = wb.shown_state().unwrap();
        wb.analyse_now(&state);
        assert!(wb.ready_analysis(&state).is_some(), "the scene is analysed");
        assert_eq!(state.scene.objects.len(), 30);
        wb.select(8);
        let ctx = egui::Context::default();
        let input = || egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(1400.0, 860.0),
            )),
            ..Default::default()
        };
        // Warm the texture caches, as the second frame on screen would be.
        let mut shapes = 0;
        for _ in 0..3 {
            shapes = ctx.run_ui(input(), |ui| wb.ui(ui)).shapes.len();
        }
        eprintln!("{name}: {shapes} shapes per frame");
        group.bench_function(name, |b| {
            b.iter(|| {
                let out = ctx.run_ui(input(), |ui| wb.ui(ui));
                ctx.tessellate(out.shapes, out.pixels_per_point)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
