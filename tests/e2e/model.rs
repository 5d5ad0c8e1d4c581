//! The learned collapse predictor's commands: dataset, eval-model, bench predict, and the
//! predictor itself through support and eval.

use std::path::Path;

use serde_json::Value;

use crate::{cairn_err, cairn_ok, root};

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("--json prints JSON")
}

fn dataset(dir: &Path, extra: &[&str]) -> Value {
    let mut args = vec![
        "dataset",
        "--out",
        dir.to_str().unwrap(),
        "--count",
        "24",
        "--seed",
        "5",
        "--size",
        "128",
        "--json",
    ];
    args.extend_from_slice(extra);
    json(&cairn_ok(&args))
}

/// The least IoU and precision of the collapsing pixels the bundled model may score on the
/// test's dataset (it scores 0.79 and 0.83); a network that paints nothing scores 0.
const IOU_FLOOR: f64 = 0.5;

#[test]
fn a_dataset_made_in_shards_is_the_dataset_made_at_once_and_scores() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let sharded = tmp.path().join("sharded");
    let report = dataset(&whole, &[]);
    assert_eq!(report["samples"], 24);
    let parts: u64 = (0..3)
        .map(|i| {
            let shard = format!("{i}/3");
            dataset(&sharded, &["--shard", &shard])["samples"]
                .as_u64()
                .unwrap()
        })
        .sum();
    assert_eq!(parts, 24);
    let lines = |dir: &Path| {
        let mut all: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "jsonl"))
            .flat_map(|p| {
                std::fs::read_to_string(p)
                    .unwrap()
                    .lines()
                    .map(str::to_string)
                    .collect::<Vec<_>>()
            })
            .collect();
        all.sort();
        all
    };
    assert_eq!(lines(&whole), lines(&sharded));

    // The bundled model scores the dataset; each split it has.
    let eval = json(&cairn_ok(&[
        "eval-model",
        whole.to_str().unwrap(),
        "--split",
        "train",
        "--json",
    ]));
    assert!(eval["samples"].as_u64().unwrap() > 0);
    for key in ["pixel_accuracy", "iou", "precision"] {
        let v = eval[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    // Pixel accuracy alone would pass a network that never predicts collapse (a pull rarely
    // moves most of the image); IoU and precision of the collapsing pixels would not.
    assert!(eval["pixel_accuracy"].as_f64().unwrap() > 0.9, "{eval}");
    assert!(eval["iou"].as_f64().unwrap() > IOU_FLOOR, "{eval}");
    assert!(eval["precision"].as_f64().unwrap() > IOU_FLOOR, "{eval}");
}

#[test]
fn eval_model_refuses_what_it_cannot_score() {
    let tmp = tempfile::tempdir().unwrap();
    let msg = cairn_err(&["eval-model", tmp.path().to_str().unwrap()]);
    assert!(msg.contains("dataset.json"), "{msg}");
    let other_size = tmp.path().join("64");
    cairn_ok(&[
        "dataset",
        "--out",
        other_size.to_str().unwrap(),
        "--count",
        "6",
        "--size",
        "64",
    ]);
    let msg = cairn_err(&["eval-model", other_size.to_str().unwrap()]);
    assert!(
        msg.contains("dataset.json") && msg.contains("size"),
        "{msg}"
    );
    let msg = cairn_err(&["dataset", "--out", "x", "--count", "5", "--shard", "3/3"]);
    assert!(msg.contains("shard"), "{msg}");
}

#[test]
fn the_learned_predictor_infers_support_on_the_sample_scenes() {
    let scenes: Vec<String> = std::fs::read_dir(root().join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        .collect();
    let mut args = vec!["eval", "--predictor", "learned", "--json"];
    args.extend(scenes.iter().map(String::as_str));
    let v = json(&cairn_ok(&args));
    assert_eq!(v["scenes"].as_array().unwrap().len(), scenes.len());
    let recall = v["mean_recall"].as_f64().unwrap();
    let precision = v["mean_precision"].as_f64().unwrap();
    assert!(recall > 0.5 && precision > 0.5, "{v}");

    let out = cairn_ok(&[
        "support",
        &root().join("scenes/default").display().to_string(),
        "--predictor",
        "learned",
        "--json",
    ]);
    let v = json(&out);
    let objects = crate::inspect(&root().join("scenes/default"))["objects"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(v["order"].as_array().unwrap().len(), objects);
}

#[test]
fn bench_predict_times_the_scene_and_model_it_is_given() {
    let column = root().join("scenes/column-of-three");
    let v = json(&cairn_ok(&[
        "bench",
        "predict",
        "--scene",
        column.to_str().unwrap(),
        "--runs",
        "3",
        "--json",
    ]));
    assert_eq!(v["objects"], 3, "{v}");
    assert_eq!(v["runs"], 3, "{v}");
    // The shipped model's input side, which its card states.
    assert_eq!(v["input"], 128, "{v}");
    for key in [
        "ms_per_map",
        "ms_per_scene",
        "ms_single_map",
        "ms_network",
        "ms_network_scene_part",
        "ms_network_target_part",
    ] {
        assert!(v[key].as_f64().is_some_and(|ms| ms > 0.0), "{key}: {v}");
    }
    // Without --scene, the generated ten-object scene of the contract.
    let v = json(&cairn_ok(&["bench", "predict", "--runs", "1", "--json"]));
    assert_eq!(v["objects"], 10, "{v}");

    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("broken.onnx");
    std::fs::write(&bad, b"not a network").unwrap();
    let msg = cairn_err(&["bench", "predict", "--model", bad.to_str().unwrap()]);
    assert!(msg.contains("broken"), "{msg}");
}

#[test]
fn eval_labels_scores_perturbed_reruns_against_the_labels() {
    let run = |extra: &[&str]| {
        let mut args = vec![
            "eval-labels",
            "--count",
            "200",
            "--seed",
            "5",
            "--split",
            "train",
            "--limit",
            "2",
            "--runs",
            "3",
            "--json",
        ];
        args.extend_from_slice(extra);
        json(&cairn_ok(&args))
    };
    // Unperturbed, the twin repeats itself exactly.
    let same = run(&["--shift", "0", "--turn", "0"]);
    assert_eq!(same["scenes"], 2);
    assert_eq!(same["unanimous"], 1.0, "{same}");
    assert_eq!(same["one_run"]["pixel_accuracy"], 1.0, "{same}");
    assert_eq!(same["majority"]["pixel_accuracy"], 1.0, "{same}");

    let moved = run(&[]);
    assert_eq!(moved["samples"], same["samples"]);
    for key in ["one_run", "majority"] {
        let v = moved[key]["pixel_accuracy"].as_f64().unwrap();
        assert!((0.9..=1.0).contains(&v), "{key}: {moved}");
    }
    let arrangements: u64 = moved["by_arrangement"]
        .as_object()
        .unwrap()
        .values()
        .map(|a| a["samples"].as_u64().unwrap())
        .sum();
    assert_eq!(arrangements, moved["samples"].as_u64().unwrap());

    let msg = cairn_err(&["eval-labels", "--runs", "4"]);
    assert!(msg.contains("--runs"), "{msg}");
}
