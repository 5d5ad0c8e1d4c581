use serde_json::Value;

use crate::{cairn_err, cairn_ok, root};

fn scene(name: &str) -> String {
    root().join("scenes").join(name).display().to_string()
}

fn plan(name: &str, target: &str, planner: &str, out: &std::path::Path) -> Value {
    cairn_ok(&[
        "plan",
        &scene(name),
        "--task",
        "extract",
        "--target",
        target,
        "--planner",
        planner,
        "--out",
        out.to_str().unwrap(),
    ]);
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn simulate(name: &str, plan: &std::path::Path) -> Value {
    let out = cairn_ok(&["simulate", &scene(name), plan.to_str().unwrap(), "--json"]);
    serde_json::from_str(&out).unwrap()
}

fn steps(p: &Value) -> Vec<(String, u64, String)> {
    p["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["action"].as_str().unwrap().to_string(),
                s["object"].as_u64().unwrap(),
                s["arm"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn multi_step_on_fig_1_takes_top_middle_then_target() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("plan.json");
    let p = plan("two-on-target", "1", "multi-step", &out);
    assert_eq!(p["version"], 1);
    assert_eq!(p["task"], "extract");
    let objects: Vec<u64> = steps(&p).iter().map(|s| s.1).collect();
    assert_eq!(objects, vec![3, 2, 1]);
    let report = simulate("two-on-target", &out);
    assert_eq!(report["success"], true, "{report}");
    assert_eq!(report["steps"].as_array().unwrap().len(), 3);
}

#[test]
fn bimanual_holds_with_one_arm_and_pulls_with_the_other() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("plan.json");
    let p = plan("target-supports-one", "1", "bimanual", &out);
    let s = steps(&p);
    assert_eq!(s.len(), 2, "{s:?}");
    assert_eq!((s[0].0.as_str(), s[0].1), ("hold", 2));
    assert_eq!((s[1].0.as_str(), s[1].1), ("extract", 1));
    assert_ne!(s[0].2, s[1].2, "different arms");
    assert_eq!(simulate("target-supports-one", &out)["success"], true);
}

#[test]
fn single_step_on_fig_1_drops_the_pile() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("plan.json");
    plan("two-on-target", "1", "single-step", &out);
    let report = simulate("two-on-target", &out);
    assert_eq!(report["success"], false);
    let moved = report["steps"][0]["moved"].as_array().unwrap();
    assert!(moved.len() >= 2, "{report}");
}

#[test]
fn a_bad_plan_file_names_its_field() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("plan.json");
    std::fs::write(
        &out,
        r#"{"version": 1, "scene": "x", "task": "extract", "target": 1,
            "steps": [{"action": "extract", "object": 42, "arm": "right"}]}"#,
    )
    .unwrap();
    let msg = cairn_err(&[
        "simulate",
        &scene("two-on-target"),
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        msg.contains("steps[0].object: names unknown object 42"),
        "{msg}"
    );
    assert!(msg.contains("never extracts the target 1"), "{msg}");
}

#[test]
fn bench_planners_counts_every_scene_once_and_solves_the_easy_one() {
    let out = cairn_ok(&[
        "bench", "planners", "--scenes", "3", "--seed", "7", "--json",
    ]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["scenes"].as_u64().unwrap() + v["skipped"].as_u64().unwrap(),
        3
    );
    let names: Vec<&str> = v["planners"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        vec![
            "multi-step",
            "bimanual",
            "single-step",
            "clear multi-step",
            "clear grasp-order",
            "clear height-order",
            "replenish",
            "replenish unchecked",
        ]
    );
    let planner = |name: &str| {
        v["planners"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()
            .clone()
    };
    let count = |p: &Value, key: &str| p[key].as_u64().unwrap();
    for p in v["planners"].as_array().unwrap() {
        // Every scene is counted once, under its arrangement, and every plan made under one
        // variant of the planner.
        let by_arrangement = p["by_arrangement"].as_array().unwrap();
        let sum = |key: &str| by_arrangement.iter().map(|a| count(a, key)).sum::<u64>();
        assert_eq!(sum("scenes"), 3, "{p}");
        assert_eq!(sum("successes"), count(p, "successes"), "{p}");
        let planned: u64 = p["variants"]
            .as_object()
            .unwrap()
            .values()
            .map(|n| n.as_u64().unwrap())
            .sum();
        assert_eq!(planned + count(p, "no_plan"), 3, "{p}");
        let rate = p["success_rate"].as_f64().unwrap();
        assert!(
            (rate - count(p, "successes") as f64 / 3.0).abs() < 1e-3,
            "{p}"
        );
    }
    // Single-step always plans, one pull; height order always plans, every object.
    let single = planner("single-step");
    assert_eq!(
        (count(&single, "no_plan"), single["mean_steps"].as_f64()),
        (0, Some(1.0)),
        "{single}"
    );
    let height = planner("clear height-order");
    assert_eq!(count(&height, "no_plan"), 0, "{height}");
    assert!(height["mean_steps"].as_f64().unwrap() >= 3.0, "{height}");
    // Seed 7's shelved scene has nothing resting on anything: pulling the target straight
    // out, clearing top down and placing beside it all succeed there.
    for name in [
        "single-step",
        "multi-step",
        "clear height-order",
        "replenish",
    ] {
        let p = planner(name);
        let shelved = p["by_arrangement"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["arrangement"] == "shelved")
            .unwrap();
        assert_eq!(shelved["successes"], 1, "{p}");
    }
}

#[test]
fn candidates_follow_the_contract() {
    let out = cairn_ok(&[
        "candidates",
        &scene("leaning-row"),
        "--size",
        "40x100",
        "--margin",
        "5",
        "--json",
    ]);
    let v: Value = serde_json::from_str(&out).unwrap();
    let objects = v["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 4);
    let class_of = |id: u64| {
        objects.iter().find(|o| o["id"] == id).unwrap()["class"]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert_eq!(class_of(1), "shelved");
    assert_eq!(
        class_of(4),
        "disorganized-left",
        "book 4 leans left onto book 3"
    );
    for c in v["candidates"].as_array().unwrap() {
        assert!(["top", "left", "right"].contains(&c["side"].as_str().unwrap()));
        assert_eq!(c["box"].as_array().unwrap().len(), 4);
        assert!(c["free"].is_boolean() && c["inside"].is_boolean());
    }
    let msg = cairn_err(&[
        "candidates",
        &scene("leaning-row"),
        "--size",
        "40 by 100",
        "--json",
    ]);
    assert!(msg.contains("expected WxH"), "{msg}");
}

#[test]
fn simple_replenishment_places_a_new_object_that_stays() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("plan.json");
    cairn_ok(&[
        "plan",
        &scene("single-box"),
        "--task",
        "replenish",
        "--size",
        "40x120",
        "--margin",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    let p: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(p["task"], "replenish");
    assert_eq!(
        steps(&p),
        vec![("place".to_string(), 2, "right".to_string())]
    );
    assert_eq!(
        p["steps"][0]["pose"]["size"],
        serde_json::json!([40.0, 80.0, 120.0])
    );
    assert_eq!(simulate("single-box", &out)["success"], true);
    // In the leaning row every candidate is taken; the one right of book 3 only by the leaning
    // book, which one arm stands up out of the way and holds while the other places.
    cairn_ok(&[
        "plan",
        &scene("leaning-row"),
        "--task",
        "replenish",
        "--size",
        "40x120",
        "--out",
        out.to_str().unwrap(),
    ]);
    let p: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(p["planner"], "bimanual");
    assert_eq!(
        steps(&p),
        vec![
            ("move".to_string(), 4, "left".to_string()),
            ("place".to_string(), 5, "right".to_string()),
            ("release".to_string(), 4, "left".to_string()),
        ]
    );
    assert_eq!(simulate("leaning-row", &out)["success"], true);
    let msg = cairn_err(&[
        "plan",
        &scene("leaning-row"),
        "--task",
        "replenish",
        "--size",
        "300x300",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(msg.contains("no way to place the new object"), "{msg}");
}

#[test]
fn packing_fills_every_goal_of_the_bin() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("pack.json");
    let bin = root().join("assets").join("bin-beside-shelf.json");
    cairn_ok(&[
        "plan",
        &scene("two-on-target"),
        "--task",
        "pack",
        "--bin",
        bin.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let p: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(p["task"], "pack");
    assert_eq!(p["bin"]["size"], serde_json::json!([330.0, 280.0, 150.0]));
    let actions: Vec<String> = steps(&p).into_iter().map(|(a, _, _)| a).collect();
    assert_eq!(actions.len(), 12);
    assert!(actions.chunks(3).all(|c| c == ["extract", "place", "push"]));
    let report = simulate("two-on-target", &out);
    assert_eq!(report["success"], true, "{report}");
    assert_eq!(report["pack"]["filled"], 4);
    let bad = tmp.path().join("bin.json");
    std::fs::write(&bad, r#"{"origin": [460, 0, 0], "size": [330, -1, 150]}"#).unwrap();
    let msg = cairn_err(&[
        "plan",
        &scene("two-on-target"),
        "--task",
        "pack",
        "--bin",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        msg.contains("bin.json: size: must be three positive"),
        "{msg}"
    );
}
