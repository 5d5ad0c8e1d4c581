//! `cairn import`: a recorded depth image in, an ordinary scene folder out.

use std::path::Path;

use crate::{cairn, cairn_err, cairn_ok, failed, inspect, root, succeeded};

fn copy_depth(scene: &str, to: &Path) -> String {
    let from = root().join("scenes").join(scene);
    std::fs::copy(from.join("depth.png"), to.join("depth.png")).unwrap();
    std::fs::copy(from.join("rgb.png"), to.join("rgb.png")).unwrap();
    to.join("depth.png").to_str().unwrap().to_string()
}

#[test]
fn an_imported_depth_image_is_a_scene_the_rest_of_cairn_works_on() {
    let tmp = tempfile::tempdir().unwrap();
    let depth = copy_depth("shelved-2", tmp.path());
    let rgb = tmp.path().join("rgb.png");
    let out = tmp.path().join("imported");
    let text = cairn_ok(&[
        "import",
        &depth,
        "--colour",
        rgb.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    // No intrinsics were given: the default set-up is assumed, and the user is told.
    assert!(
        doc["warnings"][0]
            .as_str()
            .unwrap()
            .contains("no --intrinsics"),
        "{doc}"
    );
    let planes: Vec<&str> = doc["shelf_planes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert!(
        planes.contains(&"floor") && planes.contains(&"back"),
        "{planes:?}"
    );
    // Nor a shelf: one is fitted around the frame, and its walls are the ones the frame shows.
    assert_eq!(doc["shelf"], "fitted around the frame");

    let truth = inspect(&root().join("scenes/shelved-2"));
    let found = inspect(&out);
    assert_eq!(
        found["objects"].as_array().unwrap().len(),
        truth["objects"].as_array().unwrap().len(),
        "{found}"
    );
    assert!(found["objects"][0]["box3d"].is_object());
    assert!(out.join("rgb.png").exists());

    // Downstream commands take it as they take any scene.
    let o = out.to_str().unwrap();
    for predictor in ["geometric", "learned"] {
        let support = cairn_ok(&["support", o, "--predictor", predictor, "--json"]);
        let support: serde_json::Value = serde_json::from_str(&support).unwrap();
        assert_eq!(
            support["order"].as_array().unwrap().len(),
            truth["objects"].as_array().unwrap().len(),
            "{predictor}"
        );
    }
    let plan = tmp.path().join("plan.json");
    cairn_ok(&[
        "plan",
        o,
        "--task",
        "clear",
        "--planner",
        "height-order",
        "--out",
        plan.to_str().unwrap(),
    ]);
    cairn_ok(&[
        "candidates",
        o,
        "--size",
        "60x80",
        "--margin",
        "10",
        "--json",
    ]);
}

/// `leaning-row`'s depth copied into `to`, and its camera with its shelf as an intrinsics JSON.
fn leaning_row(to: &Path) -> (String, serde_json::Value) {
    let depth = copy_depth("leaning-row", to);
    let scene: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("scenes/leaning-row/scene.json")).unwrap(),
    )
    .unwrap();
    let mut camera = scene["camera"].clone();
    camera["shelf"] = scene["shelf"].clone();
    (depth, camera)
}

#[test]
fn a_leaning_book_imported_from_depth_keeps_its_thin_side() {
    // In `leaning-row` the fourth book leans on the third, and the camera sees its left side as
    // a band 10 px wide along the third book's edge. Bands with no pixel deep inside them join
    // the object they border most, but this one meets the third book's front in a hollow and
    // stays with its own book.
    let tmp = tempfile::tempdir().unwrap();
    let (depth, camera) = leaning_row(tmp.path());
    let intrinsics = tmp.path().join("camera.json");
    std::fs::write(&intrinsics, camera.to_string()).unwrap();
    let out = tmp.path().join("imported");
    cairn_ok(&[
        "import",
        &depth,
        "--intrinsics",
        intrinsics.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let found = inspect(&out);
    assert_eq!(found["objects"].as_array().unwrap().len(), 4, "{found}");
}

#[test]
fn bad_depth_images_get_errors_that_name_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();

    let rgb = root().join("scenes/single-box/rgb.png");
    let err = cairn_err(&["import", rgb.to_str().unwrap(), "--out", o]);
    assert!(
        err.contains("rgb.png: pixels:") && err.contains("grey"),
        "{err}"
    );

    let grey = tmp.path().join("grey.png");
    image::GrayImage::from_pixel(8, 8, image::Luma([128]))
        .save(&grey)
        .unwrap();
    let err = cairn_err(&["import", grey.to_str().unwrap(), "--out", o]);
    assert!(err.contains("grey.png") && err.contains("--near"), "{err}");

    let truncated = tmp.path().join("cut.png");
    let bytes = std::fs::read(root().join("scenes/single-box/depth.png")).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let err = cairn_err(&["import", truncated.to_str().unwrap(), "--out", o]);
    assert!(err.contains("cut.png"), "{err}");

    let depth = copy_depth("single-box", tmp.path());
    let cam = tmp.path().join("cam.json");
    std::fs::write(
        &cam,
        r#"{"width": 320, "height": 240, "fx": 300, "fy": 300, "cx": 160, "cy": 120}"#,
    )
    .unwrap();
    let err = cairn_err(&[
        "import",
        &depth,
        "--intrinsics",
        cam.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(
        err.contains("cam.json: width:") && err.contains("640 x 480"),
        "{err}"
    );

    let bag = tmp.path().join("empty.mcap");
    std::fs::write(&bag, b"not an mcap file at all").unwrap();
    let err = cairn_err(&["import", bag.to_str().unwrap(), "--out", o]);
    assert!(err.contains("empty.mcap") && err.contains("MCAP"), "{err}");
    assert!(!out.exists(), "nothing is written for a failed import");
}

#[test]
fn eight_bit_depth_with_a_range_imports() {
    let tmp = tempfile::tempdir().unwrap();
    // The form shelf datasets publish: 255 near, 1 far, 0 for no return.
    let depth = image::open(root().join("scenes/stacked-1/depth.png"))
        .unwrap()
        .into_luma16();
    let (near, far) = (400.0f64, 800.0f64);
    let grey = image::GrayImage::from_fn(depth.width(), depth.height(), |x, y| {
        let mm = f64::from(depth.get_pixel(x, y).0[0]);
        if mm == 0.0 {
            return image::Luma([0]);
        }
        let v = 1.0 + (far - mm.clamp(near, far)) / (far - near) * 254.0;
        image::Luma([v.round() as u8])
    });
    let path = tmp.path().join("shelf.png");
    grey.save(&path).unwrap();
    let out = tmp.path().join("out");
    cairn_ok(&[
        "import",
        path.to_str().unwrap(),
        "--near",
        "400",
        "--far",
        "800",
        "--out",
        out.to_str().unwrap(),
    ]);
    // The 16-bit frame gives all seven boxes; 255 levels over 400 mm (1.6 mm a step) may join
    // two that step apart by less.
    let found = inspect(&out);
    let n = found["objects"].as_array().unwrap().len();
    assert!((6..=7).contains(&n), "{n} objects: {found}");
}

#[test]
fn segmentation_parameters_are_set_on_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let depth = copy_depth("shelved-2", tmp.path());
    let out = tmp.path().join("imported");
    let o = out.to_str().unwrap();
    let objects = |extra: &[&str]| {
        let mut args = vec!["import", &depth, "--out", o, "--json"];
        args.extend_from_slice(extra);
        let doc: serde_json::Value = serde_json::from_str(&cairn_ok(&args)).unwrap();
        doc["objects"].as_array().unwrap().len()
    };
    // Every box of the scene, from depth alone.
    assert_eq!(objects(&[]), 7);
    // Objects smaller than the whole frame are dropped: nothing is left.
    assert_eq!(objects(&["--set", "min_object=400000"]), 0);
    let err = cairn_err(&["import", &depth, "--out", o, "--set", "smoothnes=15"]);
    assert!(
        err.contains("--set smoothnes=15: no segmentation parameter"),
        "{err}"
    );
    let err = cairn_err(&["import", &depth, "--out", o, "--set", "min_patch"]);
    assert!(err.contains("expected NAME=VALUE"), "{err}");
}

#[test]
fn segmentation_scores_say_which_way_counts_go_wrong_and_keep_the_worst() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("worst");
    let text = cairn_ok(&[
        "eval-segmentation",
        "--scenes",
        "4",
        "--seed",
        "1",
        "--json",
        "--worst",
        "2",
        "--save-worst",
        dir.to_str().unwrap(),
    ]);
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let wrong = doc["scenes_too_few"].as_u64().unwrap() + doc["scenes_too_many"].as_u64().unwrap();
    let right = doc["count_accuracy"].as_f64().unwrap() * 4.0;
    assert_eq!(wrong as f64 + right, 4.0, "{doc}");
    // A scene counts as every object apart only where its count is right too.
    assert!(
        doc["every_object_apart"].as_f64().unwrap() * 4.0 <= right,
        "{doc}"
    );
    // Scenes with goods standing flush are counted apart, and the rest scored on their own.
    let flush = doc["scenes_with_flush_goods"].as_u64().unwrap() as f64;
    let flush_right = doc["flush_scenes_right"].as_u64().unwrap() as f64;
    assert!(flush_right <= flush && flush <= 4.0, "{doc}");
    let others = doc["count_accuracy_without_flush"].as_f64().unwrap();
    if flush < 4.0 {
        assert!(
            (others - (right - flush_right) / (4.0 - flush)).abs() < 1e-9,
            "{doc}"
        );
    }
    let worst = doc["worst"].as_array().unwrap();
    assert_eq!(worst.len(), 2, "{doc}");
    for w in worst {
        for pair in w["flush_pairs"].as_array().unwrap() {
            let ids = pair.as_array().unwrap();
            assert!(ids[0].as_u64() < ids[1].as_u64(), "{doc}");
        }
        let k = w["scene"].as_u64().unwrap();
        for side in ["scene", "found"] {
            let folder = dir.join(format!("{side}-{k}"));
            assert!(folder.join("scene.json").is_file(), "{}", folder.display());
        }
    }
    // With no edge convex enough to join, boxes fall apart into their faces: too many.
    let split: serde_json::Value = serde_json::from_str(&cairn_ok(&[
        "eval-segmentation",
        "--scenes",
        "4",
        "--json",
        "--set",
        "convexity=1",
    ]))
    .unwrap();
    assert_eq!(split["scenes_too_few"], 0, "{split}");
    assert!(split["scenes_too_many"].as_u64().unwrap() >= 1, "{split}");
    // The worst scenes say which true objects came apart.
    let worst = split["worst"].as_array().unwrap();
    assert!(
        worst
            .iter()
            .any(|w| !w["split"].as_array().unwrap().is_empty()),
        "{split}"
    );
    for w in worst {
        assert!(w["joined"].as_array().unwrap().is_empty(), "{split}");
    }
    assert_eq!(split["scenes_joined"], 0, "{split}");
    assert_eq!(split["every_object_apart"], 0.0, "{split}");
}

#[test]
fn box_fronts_at_the_far_end_of_a_cut_off_range_are_not_a_shelf_wall() {
    // A real frame of the Collapse-Net authors' shelf: 8-bit JPEG, grey in three channels,
    // 600 to 800 mm, the shelf's back beyond the range. The farthest surfaces are box fronts.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let text = cairn_ok(&[
        "import",
        root()
            .join("tests/real/collapse-net/depth2/source.jpg")
            .to_str()
            .unwrap(),
        "--near",
        "600",
        "--far",
        "800",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(doc["shelf_planes"], serde_json::json!([]), "{doc}");
    assert_eq!(
        (doc["width"].as_u64(), doc["height"].as_u64()),
        (Some(1280), Some(1024))
    );
    // Five boxes: two lying, two leaning, one dark-printed standing behind.
    assert_eq!(doc["objects"].as_array().unwrap().len(), 5, "{doc}");
}

#[test]
fn a_lens_named_in_the_intrinsics_is_taken_out_and_one_cairn_does_not_know_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (depth, mut camera) = leaning_row(tmp.path());
    let intrinsics = tmp.path().join("camera.json");
    let out = tmp.path().join("imported");
    let mut import = |distortion: serde_json::Value| {
        camera["distortion"] = distortion;
        std::fs::write(&intrinsics, camera.to_string()).unwrap();
        cairn(&[
            "import",
            &depth,
            "--intrinsics",
            intrinsics.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    // A slight barrel lens: the books are still four, and the scene says it was corrected.
    succeeded(import(serde_json::json!({
        "model": "plumb_bob", "coefficients": [-0.02, 0.0, 0.0, 0.0, 0.0]
    })));
    let found: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scene.json")).unwrap()).unwrap();
    assert_eq!(found["objects"].as_array().unwrap().len(), 4, "{found}");
    assert_eq!(found["metadata"]["undistorted"], "plumb_bob", "{found}");
    let err = failed(import(serde_json::json!({
        "model": "kannala_brandt", "coefficients": [0.1, 0.0, 0.0, 0.0]
    })));
    assert!(
        err.contains("camera.json") && err.contains("distortion") && err.contains("kannala_brandt"),
        "{err}"
    );
}

#[test]
fn generated_scores_name_the_sensor_they_were_rendered_through() {
    let doc: serde_json::Value = serde_json::from_str(&cairn_ok(&[
        "eval-segmentation",
        "--scenes",
        "2",
        "--sensor",
        "structured-light",
        "--json",
    ]))
    .unwrap();
    assert_eq!(doc["sensor"], "structured-light", "{doc}");
    assert!(doc["mean_iou"].as_f64().unwrap() > 0.5, "{doc}");
}
