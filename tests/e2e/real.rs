//! Real camera frames: correcting a segmentation into ground truth, and scoring perception on
//! the annotated real set kept in `tests/real/`.

use crate::{cairn_err, cairn_ok, inspect, root};

fn copy_scene(name: &str, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(root().join("scenes").join(name)).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
    }
}

#[test]
fn corrections_change_the_objects_and_keep_who_made_them() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    copy_scene("column-of-three", &scene);
    let before = inspect(&scene);
    let ids: Vec<u64> = before["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, [1, 2, 3]);
    let bbox = |doc: &serde_json::Value, id: u64| -> Vec<u64> {
        doc["objects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["id"] == id)
            .unwrap()["bbox"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect()
    };
    let (b1, b2) = (bbox(&before, 1), bbox(&before, 2));
    // The column's lower two boxes become one, then the top one is named.
    let edits = tmp.path().join("edits.json");
    std::fs::write(
        &edits,
        r#"[{"op": "merge", "into": 1, "from": 2},
            {"op": "label", "object": 3, "label": "top box"}]"#,
    )
    .unwrap();
    let out = cairn_ok(&[
        "correct",
        scene.to_str().unwrap(),
        "--edits",
        edits.to_str().unwrap(),
        "--by",
        "ana",
        "--json",
    ]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(doc["corrections"], 2);
    let after = inspect(&scene);
    let objects = after["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 2);
    let merged = bbox(&after, 1);
    let union_left = b1[0].min(b2[0]);
    let union_bottom = (b1[1] + b1[3]).max(b2[1] + b2[3]);
    assert_eq!(merged[0], union_left);
    assert_eq!(merged[1] + merged[3], union_bottom);
    assert_eq!(
        objects.iter().find(|o| o["id"] == 3).unwrap()["label"],
        "top box"
    );
    // Relations that named the merged-away object are gone; none names a missing object.
    for r in after["support"].as_array().unwrap() {
        assert_ne!(r["supporter"], 2);
        assert_ne!(r["supported"], 2);
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scene.join("scene.json")).unwrap()).unwrap();
    let masks = &meta["metadata"]["masks"];
    assert_eq!(masks["source"], "corrected", "{meta}");
    let log = masks["corrections"].as_array().unwrap();
    assert_eq!(log.len(), 2);
    assert_eq!(log[0]["op"], "merge");
    assert_eq!(log[0]["by"], "ana");
    assert!(log[0]["at"].as_str().unwrap().starts_with("20"));

    // A correction naming an object that is not there is refused by its place in the file, and
    // nothing of the folder changes, the corrections before it included.
    let masks_before = std::fs::read(scene.join("masks.png")).unwrap();
    std::fs::write(
        &edits,
        r#"[{"op": "delete", "object": 3}, {"op": "split", "object": 9, "from": [0, 0], "to": [1, 1]}]"#,
    )
    .unwrap();
    let err = cairn_err(&[
        "correct",
        scene.to_str().unwrap(),
        "--edits",
        edits.to_str().unwrap(),
    ]);
    assert!(
        err.contains("edits.json") && err.contains("[1]") && err.contains("object 9"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(scene.join("masks.png")).unwrap(),
        masks_before
    );
    std::fs::write(&edits, r#"[{"op": "merge", "into": 1}]"#).unwrap();
    let err = cairn_err(&[
        "correct",
        scene.to_str().unwrap(),
        "--edits",
        edits.to_str().unwrap(),
    ]);
    assert!(err.contains("edits.json") && err.contains("from"), "{err}");
}

/// Scores the annotated real set with `extra` arguments, checking the document's shape.
fn real_scores(extra: &[&str]) -> serde_json::Value {
    let real = root().join("tests/real");
    let mut args = vec![
        "eval-segmentation",
        "--real",
        real.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(extra);
    let doc: serde_json::Value = serde_json::from_str(&cairn_ok(&args)).unwrap();
    assert_eq!(doc["frames"], 16, "{doc}");
    let frames = doc["per_frame"].as_array().unwrap();
    for f in frames {
        assert!(
            f["true"].as_u64().unwrap() >= 4,
            "every frame holds 4 or more objects: {f}"
        );
    }
    let right = frames.iter().filter(|f| f["found"] == f["true"]).count() as f64;
    assert_eq!(doc["count_right"].as_f64().unwrap(), right / 16.0);
    let sources: Vec<&str> = doc["per_source"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["source"].as_str().unwrap())
        .collect();
    assert_eq!(sources, ["collapse-net"]);
    doc
}

fn assert_floors(doc: &serde_json::Value, count_right: f64, mean_iou: f64) {
    assert!(
        doc["count_right"].as_f64().unwrap() >= count_right,
        "count right in {} of the frames",
        doc["count_right"]
    );
    assert!(
        doc["mean_mask_iou"].as_f64().unwrap() >= mean_iou,
        "mean mask IoU {}",
        doc["mean_mask_iou"]
    );
}

/// Floors a little under what the annotated real set scores today (region growing: count
/// right in 9 of 16 frames, mean mask IoU 0.824): a change that loses real-frame accuracy
/// fails here. Without the join across a dark print's holes it scores 5 of 16 at 0.813.
#[test]
fn the_annotated_real_frames_score_above_their_floors() {
    let doc = real_scores(&[]);
    assert_eq!(doc["method"], "region-growing");
    assert_floors(&doc, 0.5, 0.8);
    let unjoined = real_scores(&["--set", "hole_returns=0"]);
    assert!(
        unjoined["count_right"].as_f64() < doc["count_right"].as_f64(),
        "the join across holes is what lifts the count: {} without it",
        unjoined["count_right"]
    );
}

/// The segmentation network alone scores 5 of 16 frames right at mean mask IoU 0.708.
#[test]
fn the_learned_method_scores_above_its_floors_on_the_real_frames() {
    let doc = real_scores(&["--method", "learned"]);
    assert_eq!(doc["method"], "learned");
    assert_floors(&doc, 0.25, 0.65);
}

#[test]
fn a_real_set_without_frames_is_an_error_naming_the_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let err = cairn_err(&["eval-segmentation", "--real", tmp.path().to_str().unwrap()]);
    assert!(err.contains("no scene folder with a frame.json"), "{err}");
    let frame = tmp.path().join("one");
    copy_scene("single-box", &frame);
    std::fs::write(
        frame.join("frame.json"),
        r#"{"depth": "depth.png", "sacle": 2}"#,
    )
    .unwrap();
    let err = cairn_err(&["eval-segmentation", "--real", tmp.path().to_str().unwrap()]);
    assert!(err.contains("frame.json") && err.contains("sacle"), "{err}");
}
