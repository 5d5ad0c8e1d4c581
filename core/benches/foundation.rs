//! The foundation's hot paths: settling a scene, one removal simulation, rendering (with the
//! ray-casting reference renderer as its peer).
//! Run with `cargo bench -p cairn-core --bench foundation`.

use cairn_core::render::{raycast, render};
use cairn_core::scene::{Camera, Shelf};
use cairn_core::sim::{PhysicsTwin, SimParams, simulate_removal};
use cairn_core::support::{GroundTruthParams, ground_truth};
use cairn_core::synth::generate::{Arrangement, GenerateOptions, layout};
use cairn_core::synth::{BuildOptions, generate};
use criterion::{Criterion, criterion_group, criterion_main};

// The allocator the `cairn` binary uses, so that these figures are the ones users see.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
use rand::SeedableRng;

fn options() -> GenerateOptions {
    GenerateOptions {
        arrangement: Arrangement::Stacked,
        objects: 10,
        seed: 2,
        disorganized: false,
        build: BuildOptions::default(),
    }
}

fn foundation(c: &mut Criterion) {
    let shelf = Shelf::default();
    let params = SimParams::default();
    let opts = options();
    // An unsettled 10-box stacked layout, and a settled 10-box scene.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let unsettled = std::iter::repeat_with(|| layout(&shelf, &opts, &mut rng))
        .flatten()
        .next()
        .expect("a layout fits")
        .geometry();
    let scene = generate(&opts).expect("a 10-box stacked scene generates");
    let settled = scene.boxes();
    let target = settled[0].0;

    c.bench_function("settle 10 boxes", |b| {
        b.iter(|| {
            let mut twin = PhysicsTwin::new(&shelf, &unsettled, &params);
            twin.settle()
        })
    });
    c.bench_function("removal simulation, 10 boxes", |b| {
        b.iter(|| simulate_removal(&shelf, &settled, target, &params))
    });
    // Every removal of the scene (one per object, on all cores), as `cairn build` runs it.
    let truth = GroundTruthParams::default();
    c.bench_function("ground truth, 10 boxes", |b| {
        b.iter(|| ground_truth(&shelf, &settled, &truth))
    });
    for (w, h) in [(640, 480), (256, 256)] {
        let camera = Camera::default_for(&shelf, w, h);
        c.bench_function(&format!("render {w}x{h}, 10 boxes"), |b| {
            b.iter(|| render(&camera, &shelf, &settled))
        });
        // The peer: one parry ray cast per pixel.
        c.bench_function(&format!("raycast {w}x{h}, 10 boxes"), |b| {
            b.iter(|| raycast(&camera, &shelf, &settled))
        });
    }
}

criterion_group!(benches, foundation);
criterion_main!(benches);
