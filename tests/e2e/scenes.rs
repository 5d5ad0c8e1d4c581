use std::path::Path;

use crate::{cairn, cairn_err, cairn_ok, failed, inspect, root, succeeded};

/// Writes BOXES.json text into `dir` and runs `cairn build` on it with extra flags; returns the
/// scene folder and the command's output.
fn build(
    dir: &Path,
    boxes_json: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::process::Output) {
    let boxes = dir.join("boxes.json");
    std::fs::write(&boxes, boxes_json).unwrap();
    let out = dir.join("scene");
    let mut args = vec![
        "build",
        "--boxes",
        boxes.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let output = cairn(&args);
    (out, output)
}

fn support_pairs(scene: &serde_json::Value) -> Vec<(u64, u64)> {
    crate::pairs(&scene["support"])
}

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn generate_each_arrangement_twice_gives_identical_files() {
    let tmp = tempfile::tempdir().unwrap();
    for arrangement in ["shelved", "stacked", "random"] {
        let mut runs = Vec::new();
        for run in 0..2 {
            let out = tmp.path().join(format!("{arrangement}-{run}"));
            cairn_ok(&[
                "generate",
                "--arrangement",
                arrangement,
                "--objects",
                "7",
                "--seed",
                "42",
                "--out",
                out.to_str().unwrap(),
            ]);
            runs.push(out);
        }
        assert_eq!(files_of(&runs[0]), files_of(&runs[1]), "{arrangement}");
        let v = inspect(&runs[0]);
        assert_eq!(v["width"], 640);
        assert_eq!(v["height"], 480);
        let objects = v["objects"].as_array().unwrap();
        assert_eq!(objects.len(), 7);
        for o in objects {
            assert!(o["id"].as_u64().unwrap() >= 1);
            assert_eq!(o["bbox"].as_array().unwrap().len(), 4);
            assert_eq!(o["box3d"]["size"].as_array().unwrap().len(), 3);
        }
        assert_eq!(v["metadata"]["arrangement"], arrangement);
    }
}

#[test]
fn build_from_boxes_computes_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, run) = build(
        tmp.path(),
        r#"{"shelf": {"width": 330, "depth": 280, "height": 330},
            "boxes": [
              {"id": 1, "size": [120, 80, 60], "center": [165, 120, 30], "label": "bottom"},
              {"id": 2, "size": [120, 80, 60], "center": [165, 120, 90.5], "label": "middle"},
              {"id": 3, "size": [120, 80, 60], "center": [165, 120, 151], "label": "top"}]}"#,
        &["--width", "320", "--height", "240"],
    );
    succeeded(run);
    let v = inspect(&out);
    assert_eq!(v["width"], 320);
    let support = support_pairs(&v);
    assert_eq!(support, vec![(1, 2), (2, 3)]);
    assert_eq!(v["objects"][2]["label"], "top");
    let z = v["objects"][0]["box3d"]["center"][2].as_f64().unwrap();
    assert!((z - 30.0).abs() < 1.5, "settled on the floor: {z}");

    // The human-readable form names the same relations.
    let table = cairn_ok(&["inspect", out.to_str().unwrap()]);
    assert!(table.contains("1 supports 2"), "{table}");
}

#[test]
fn bad_boxes_file_names_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, run) = build(
        tmp.path(),
        r#"{"boxes": [{"id": 1, "size": [100, -5, 60], "center": [165, 120, 30]}]}"#,
        &[],
    );
    let msg = failed(run);
    assert!(msg.contains("boxes.json: boxes[0].size"), "{msg}");
    assert!(!out.exists(), "nothing written for bad input");
}

#[test]
fn inspect_of_a_missing_scene_fails_cleanly() {
    let msg = cairn_err(&["inspect", "/nonexistent/scene", "--json"]);
    assert!(
        msg.contains("/nonexistent/scene/scene.json: missing"),
        "{msg}"
    );
}

#[test]
fn every_sample_scene_loads_with_every_object_it_was_built_from() {
    let dir = root().join("scenes");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if !path.join("scene.json").exists() {
            continue;
        }
        let v = inspect(&path);
        let objects = v["objects"].as_array().unwrap();
        assert!(!objects.is_empty(), "{}", path.display());
        // The hand-built scenes keep their BOXES.json: every box is an object in view, with a
        // box of pixels inside the image.
        if let Ok(text) = std::fs::read_to_string(path.join("boxes.json")) {
            let boxes: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(
                objects.len(),
                boxes["boxes"].as_array().unwrap().len(),
                "{}",
                path.display()
            );
        }
        for o in objects {
            let b: Vec<f64> = o["bbox"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert!(b[2] > 0.0 && b[3] > 0.0, "{}: {o}", path.display());
            assert!(
                b[0] + b[2] <= v["width"].as_f64().unwrap(),
                "{}: {o}",
                path.display()
            );
            assert!(
                b[1] + b[3] <= v["height"].as_f64().unwrap(),
                "{}: {o}",
                path.display()
            );
        }
        count += 1;
    }
    assert_eq!(count, 18, "the sample scenes the README lists");
}

#[test]
fn noise_changes_depth_but_not_masks() {
    let tmp = tempfile::tempdir().unwrap();
    let boxes = root().join("scenes/two-on-target/boxes.json");
    let clean = tmp.path().join("clean");
    let noisy = tmp.path().join("noisy");
    for (out, extra) in [(&clean, None), (&noisy, Some("5"))] {
        let mut args = vec![
            "build",
            "--boxes",
            boxes.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(seed) = extra {
            args.extend(["--noise", seed]);
        }
        cairn_ok(&args);
    }
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(
        read(&clean.join("masks.png")),
        read(&noisy.join("masks.png"))
    );
    assert_ne!(
        read(&clean.join("depth.png")),
        read(&noisy.join("depth.png"))
    );
    assert_eq!(inspect(&noisy)["metadata"]["noise_seed"], 5);
}

#[test]
fn no_settle_keeps_the_given_poses() {
    let tmp = tempfile::tempdir().unwrap();
    // Floating in mid-air: settling would drop it to the floor.
    let (out, run) = build(
        tmp.path(),
        r#"{"boxes": [{"id": 1, "size": [80, 80, 80], "center": [165, 140, 150], "rotation": [0, 0, 30]}]}"#,
        &["--no-settle"],
    );
    succeeded(run);
    let b = &inspect(&out)["objects"][0]["box3d"];
    assert_eq!(b["center"], serde_json::json!([165.0, 140.0, 150.0]));
    assert_eq!(b["rotation"], serde_json::json!([0.0, 0.0, 30.0]));
}

#[test]
fn bad_arguments_get_one_error_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("scene");
    let msg = cairn_err(&[
        "generate",
        "--arrangement",
        "heap",
        "--objects",
        "5",
        "--seed",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(msg.contains("unknown arrangement 'heap'"), "{msg}");
    let msg = cairn_err(&[
        "generate",
        "--arrangement",
        "stacked",
        "--objects",
        "0",
        "--seed",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        msg.contains("'--objects <OBJECTS>': 0 is not in 1..=12"),
        "{msg}"
    );
}

#[test]
fn a_reader_that_stops_reading_ends_cairn_quietly() {
    use std::process::{Command, Stdio};
    let dir = root().join("scenes/column-of-three");
    let mut child = Command::new(env!("CARGO_BIN_EXE_cairn"))
        .args(["inspect", dir.to_str().unwrap(), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cairn runs");
    // As `cairn ... | head -c 0` would: the reader is gone before cairn prints.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("cairn ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.status.success());
}

#[test]
fn a_sensor_profile_changes_the_depth_a_scene_is_rendered_with_and_nothing_else() {
    let tmp = tempfile::tempdir().unwrap();
    let generate = |sensor: &str| {
        let out = tmp.path().join(sensor);
        let run = cairn(&[
            "generate",
            "--arrangement",
            "stacked",
            "--objects",
            "4",
            "--seed",
            "5",
            "--sensor",
            sensor,
            "--out",
            out.to_str().unwrap(),
        ]);
        (out, run)
    };
    let render = |sensor: &str| {
        let (out, run) = generate(sensor);
        succeeded(run);
        out
    };
    let holes = |dir: &Path| {
        let depth = image::open(dir.join("depth.png")).unwrap().into_luma16();
        depth.pixels().filter(|p| p.0[0] == 0).count()
    };
    let (ideal, kinect, stereo) = (render("ideal"), render("kinect"), render("active-stereo"));
    // The truth is the scene's, whatever the camera: same masks, same support.
    for dir in [&kinect, &stereo] {
        assert_eq!(
            std::fs::read(dir.join("masks.png")).unwrap(),
            std::fs::read(ideal.join("masks.png")).unwrap()
        );
        assert_eq!(inspect(dir)["support"], inspect(&ideal)["support"]);
    }
    // Shadows, glossy wrap and the metal shelf leave holes the i.i.d. model does not.
    assert!(
        holes(&stereo) > holes(&kinect) + 1000,
        "active stereo {} holes, kinect {}",
        holes(&stereo),
        holes(&kinect)
    );
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stereo.join("scene.json")).unwrap()).unwrap();
    assert_eq!(scene["metadata"]["sensor"], "active-stereo", "{scene}");
    let msg = failed(generate("lidar").1);
    assert!(msg.contains("unknown sensor 'lidar'"), "{msg}");
}
