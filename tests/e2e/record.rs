use crate::{cairn_err, cairn_ok, root};

#[test]
fn a_recording_is_written_whole_or_not_at_all() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("scenes.rrd");
    let scene = root().join("scenes").join("two-on-target");
    let plan = tmp.path().join("plan.json");
    cairn_ok(&[
        "plan",
        scene.to_str().unwrap(),
        "--task",
        "extract",
        "--target",
        "1",
        "--out",
        plan.to_str().unwrap(),
    ]);
    cairn_ok(&[
        "record",
        scene.to_str().unwrap(),
        "--plan",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    assert_eq!(
        &bytes[..4],
        b"RRF2",
        "an .rrd file starts with Rerun's magic"
    );
    // A missing scene fails before anything is written.
    let missing = tmp.path().join("missing.rrd");
    let msg = cairn_err(&[
        "record",
        scene.to_str().unwrap(),
        tmp.path().join("nope").to_str().unwrap(),
        "--out",
        missing.to_str().unwrap(),
    ]);
    assert!(msg.contains("nope/scene.json: missing"), "{msg}");
    assert!(!missing.exists());
    // A plan for another scene is refused by name.
    let msg = cairn_err(&[
        "record",
        root().join("scenes/single-box").to_str().unwrap(),
        root().join("scenes/column-of-three").to_str().unwrap(),
        "--plan",
        plan.to_str().unwrap(),
        "--out",
        missing.to_str().unwrap(),
    ]);
    assert!(msg.contains("not among the scenes recorded"), "{msg}");
    assert!(!missing.exists());
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".cairn-record-")
        })
        .collect();
    assert!(leftovers.is_empty(), "temporary files left behind");
}
