use serde_json::Value;

use crate::{cairn_err, cairn_ok, root};

fn scene(name: &str) -> String {
    root().join("scenes").join(name).display().to_string()
}

fn support(name: &str, predictor: &str) -> Value {
    let out = cairn_ok(&["support", &scene(name), "--predictor", predictor, "--json"]);
    serde_json::from_str(&out).expect("support --json prints JSON")
}

fn pairs(v: &Value) -> Vec<(u64, u64)> {
    crate::pairs(&v["relations"])
}

fn order(v: &Value) -> Vec<u64> {
    v["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

#[test]
fn a_column_has_two_relations_and_comes_apart_top_first() {
    for predictor in ["physics", "geometric"] {
        let v = support("column-of-three", predictor);
        assert_eq!(pairs(&v), vec![(1, 2), (2, 3)], "{predictor}");
        assert_eq!(order(&v), vec![3, 2, 1], "{predictor}");
        for r in v["relations"].as_array().unwrap() {
            let score = r["score"].as_f64().unwrap();
            assert!(score > 0.0 && score <= 1.0);
        }
    }
}

#[test]
fn both_boxes_on_a_target_come_off_before_it() {
    for predictor in ["physics", "geometric"] {
        let order = order(&support("two-on-target", predictor));
        let pos = |id| order.iter().position(|x| *x == id).unwrap();
        assert!(pos(2) < pos(1) && pos(3) < pos(1), "{predictor}: {order:?}");
        assert_eq!(order.len(), 4);
    }
}

#[test]
fn the_leaning_pair_is_mutual() {
    let v = support("leaning-pair", "physics");
    assert_eq!(v["relations"].as_array().unwrap().len(), 1);
    assert_eq!(v["relations"][0]["mutual"], true);
    assert_eq!(v["mutual_dropped"].as_array().unwrap().len(), 1);
}

/// Who rests on whom in the hand-built scenes, as a person reads it off their BOXES.json.
const READ_OFF_THE_LAYOUT: &[(&str, &[(u64, u64)])] = &[
    ("column-of-three", &[(1, 2), (2, 3)]),
    ("two-on-target", &[(1, 2), (2, 3)]),
    ("target-supports-one", &[(1, 2), (3, 4)]),
    ("leaning-pair", &[(1, 2), (2, 1)]),
    ("leaning-row", &[(3, 4)]),
    ("single-box", &[]),
];

#[test]
fn physics_finds_the_support_a_person_reads_off_the_hand_built_scenes() {
    for (name, expected) in READ_OFF_THE_LAYOUT {
        let sorted = |mut p: Vec<(u64, u64)>| {
            p.sort();
            p
        };
        // The ground truth stored with the scene, which `eval` scores every predictor against.
        let stored = sorted(crate::pairs(
            &crate::inspect(&root().join("scenes").join(name))["support"],
        ));
        assert_eq!(stored, *expected, "{name}: stored ground truth");
        // The twin run again now: a mutual pair reports its weaker side as set aside.
        let v = support(name, "physics");
        let mut found = pairs(&v);
        found.extend(crate::pairs(&v["mutual_dropped"]));
        assert_eq!(sorted(found), *expected, "{name}: physics predictor");
    }
    // `eval` scores against the same ground truth, so the hand-built scenes score 1 there.
    let mut args = vec!["eval".to_string()];
    for e in std::fs::read_dir(root().join("scenes")).unwrap() {
        args.push(e.unwrap().path().display().to_string());
    }
    args.extend(["--predictor", "physics", "--json"].map(String::from));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let v: Value = serde_json::from_str(&cairn_ok(&args)).unwrap();
    let scenes = v["scenes"].as_array().unwrap();
    assert_eq!(scenes.len(), 18);
    for s in scenes {
        let name = s["scene"].as_str().unwrap();
        if READ_OFF_THE_LAYOUT.iter().any(|(n, _)| name.ends_with(n)) {
            assert_eq!(s["precision"], 1.0, "{s}");
            assert_eq!(s["recall"], 1.0, "{s}");
        }
    }
}

#[test]
fn predict_writes_a_heatmap_png() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("heat.png");
    cairn_ok(&[
        "predict",
        &scene("column-of-three"),
        "--target",
        "1",
        "--predictor",
        "physics",
        "--out",
        out.to_str().unwrap(),
    ]);
    let heat = image::open(&out).unwrap().into_luma16();
    assert_eq!(heat.dimensions(), (640, 480));
    let hot = heat.pixels().filter(|p| p.0[0] > 32768).count();
    assert!(hot > 1000, "the two boxes above light up: {hot} pixels");
    assert!(heat.pixels().all(|p| p.0[0] == 0 || p.0[0] > 32768));
}

#[test]
fn predictor_errors_are_clear() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("heat.png");
    let msg = cairn_err(&[
        "predict",
        &scene("default"),
        "--target",
        "99",
        "--predictor",
        "geometric",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(msg.contains("object 99 is not in the scene"), "{msg}");
}
