//! The support stage end to end: every target's heatmap, relation inference, graph and order.
//! Run with `cargo bench -p cairn-core --bench support`.

use cairn_core::collapse::CollapsePredictor;
use cairn_core::collapse::geometric::GeometricPredictor;
use cairn_core::collapse::learned::input::target_input;
use cairn_core::collapse::learned::{BUNDLED_CARD, BUNDLED_MODEL, Cut, LearnedPredictor};
use cairn_core::collapse::physics::PhysicsPredictor;
use cairn_core::scene::{OrientedBox, Scene, Shelf};
use cairn_core::support::{SupportConfig, analyse};
use cairn_core::synth::generate::{Arrangement, GenerateOptions};
use cairn_core::synth::{BoxesSpec, BuildOptions, SpecBox, build_scene, generate};
use criterion::{Criterion, criterion_group, criterion_main};

// The allocator the `cairn` binary uses, so that these figures are the ones users see.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
use nalgebra::{Point3, Vector3};

/// A generated stacked scene of ten objects.
fn ten() -> Scene {
    generate(&GenerateOptions {
        arrangement: Arrangement::Stacked,
        objects: 10,
        seed: 2,
        disorganized: false,
        build: BuildOptions::default(),
    })
    .expect("a 10-box stacked scene generates")
}

/// Thirty boxes: six columns of five, so that both wide and tall support chains occur.
fn thirty() -> Scene {
    let boxes = (0..30u16)
        .map(|i| {
            let (col, layer) = (f64::from(i % 6), f64::from(i / 6));
            SpecBox {
                id: i + 1,
                label: format!("box-{}", i + 1),
                geometry: OrientedBox::axis_aligned(
                    Point3::new(0.03 + 0.054 * col, 0.1, 0.0201 + 0.0402 * layer),
                    Vector3::new(0.05, 0.06, 0.04),
                ),
            }
        })
        .collect();
    let spec = BoxesSpec {
        shelf: Shelf::default(),
        boxes,
    };
    build_scene(&spec, &BuildOptions::default()).expect("the 30-box grid builds")
}

fn support(c: &mut Criterion) {
    let config = SupportConfig::default();
    let scenes = [("10 objects", ten()), ("30 objects", thirty())];
    let predictors: [Box<dyn CollapsePredictor>; 3] = [
        Box::new(GeometricPredictor::default()),
        Box::new(PhysicsPredictor::default()),
        Box::new(LearnedPredictor::bundled().expect("the bundled model loads")),
    ];
    for (name, scene) in &scenes {
        for p in &predictors {
            c.bench_function(&format!("support graph, {name}, {}", p.name()), |b| {
                b.iter(|| analyse(scene, p.as_ref(), &config).expect("boxes are known"))
            });
        }
    }
}

/// The learned predictor's parts: one network pass (the graph whole, and cut in its scene and
/// target parts), one heatmap with its pre- and post-processing, and every heatmap of a
/// ten-object scene (spread over the cores).
fn learned(c: &mut Criterion) {
    let model = LearnedPredictor::bundled().expect("the bundled model loads");
    let whole = LearnedPredictor::from_bytes_cut(BUNDLED_MODEL, BUNDLED_CARD, Cut::Never)
        .expect("the bundled model loads whole");
    let scene = ten();
    let view = model.view(&scene).expect("the scene predicts");
    let mask = target_input(&scene.masks, view.crop, 1, model.size());
    c.bench_function("learned, network pass, whole graph", |b| {
        b.iter(|| whole.run(&view.depth, &mask).expect("the inputs fit"))
    });
    c.bench_function("learned, network pass, cut", |b| {
        b.iter(|| model.run(&view.depth, &mask).expect("the inputs fit"))
    });
    c.bench_function("learned, network, scene part", |b| {
        b.iter(|| model.scene_features(&view.depth).expect("the inputs fit"))
    });
    c.bench_function("learned, network, target part", |b| {
        b.iter(|| {
            model
                .run_target(&view.features, &mask)
                .expect("the inputs fit")
        })
    });
    c.bench_function("learned, one heatmap", |b| {
        b.iter(|| model.predict(&scene, 1).expect("object 1 exists"))
    });
    c.bench_function("learned, every heatmap of 10 objects", |b| {
        b.iter(|| model.predict_all(&scene).expect("the scene predicts"))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = support, learned
}
criterion_main!(benches);
