//! Every kind of file Cairn reads, fed random bytes, cut short, and with bytes changed: the
//! reader answers with an error that names the file (or, for bytes without a file, the field),
//! and never panics. Scene folders have their own such tests in `scene::format`, MCAP
//! recordings in `perception::bag`.

use std::path::{Path, PathBuf};

use proptest::prelude::*;

use crate::perception::depth::{CameraFile, DepthScale, read_colour, read_depth};
use crate::plan::pack::Bin;
use crate::plan::{Action, Arm, Plan, Step, Task};
use crate::robot::envelope::{Envelope, SceneIdentity};
use crate::scene::Scene;

fn repository(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn column() -> &'static Scene {
    static SCENE: std::sync::OnceLock<Scene> = std::sync::OnceLock::new();
    SCENE.get_or_init(|| crate::testing::column(64, 48))
}

fn plan() -> Plan {
    Plan {
        scene: "column".into(),
        task: Task::Extract { target: 1 },
        planner: "test".into(),
        steps: [3, 2, 1]
            .into_iter()
            .map(|id| Step::new(Action::Extract, id, Arm::Right))
            .collect(),
    }
}

/// One kind of input file: a valid example and its reader, whose error (as text) is returned.
struct Kind {
    file: &'static str,
    valid: fn() -> Vec<u8>,
    read: fn(&Path) -> Result<(), String>,
}

const KINDS: &[Kind] = &[
    Kind {
        file: "plan.json",
        valid: || {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("plan.json");
            crate::plan::save(&plan(), &path).unwrap();
            std::fs::read(path).unwrap()
        },
        read: |p| {
            crate::plan::load(p, column())
                .map(drop)
                .map_err(|e| e.to_string())
        },
    },
    Kind {
        file: "plan.approved.json",
        valid: || {
            let id = SceneIdentity {
                name: "column".into(),
                sha256: "c0ffee".into(),
            };
            Envelope::new(&plan(), id, "Ada", "2026-12-24T10:00:00Z")
                .to_json()
                .into_bytes()
        },
        // An envelope comes as bytes over HTTP, so its errors name the field, not a file.
        read: |p| {
            let bytes = std::fs::read(p).unwrap();
            match Envelope::parse(&bytes) {
                Ok(e) => e
                    .check_against(column(), "c0ffee")
                    .map(drop)
                    .map_err(|e| format!("plan.approved.json: {} {e}", e.code())),
                Err(e) => Err(format!("plan.approved.json: {} {e}", e.code())),
            }
        },
    },
    Kind {
        file: "depth.png",
        valid: || std::fs::read(repository("scenes/two-on-target/depth.png")).unwrap(),
        read: |p| {
            read_depth(p, &DepthScale::default())
                .map(drop)
                .map_err(|e| e.to_string())
        },
    },
    Kind {
        file: "rgb.png",
        valid: || std::fs::read(repository("scenes/two-on-target/rgb.png")).unwrap(),
        read: |p| read_colour(p).map(drop).map_err(|e| e.to_string()),
    },
    Kind {
        file: "intrinsics.json",
        valid: || {
            br#"{"width": 320, "height": 240, "fx": 300, "fy": 300, "cx": 160, "cy": 120,
                "position": [165, -400, 100], "rotation": [-90, 0, 0]}"#
                .to_vec()
        },
        read: |p| CameraFile::load(p).map(drop).map_err(|e| e.to_string()),
    },
    Kind {
        file: "boxes.json",
        valid: || std::fs::read(repository("scenes/two-on-target/boxes.json")).unwrap(),
        read: |p| {
            crate::synth::load_boxes(p).map(drop).map_err(|problems| {
                problems
                    .iter()
                    .map(|p| p.to_string())
                    .collect::<Vec<_>>()
                    .join("; ")
            })
        },
    },
    Kind {
        file: "bin.json",
        valid: || std::fs::read(repository("assets/bin-beside-shelf.json")).unwrap(),
        read: |p| Bin::load(p, column()).map(drop).map_err(|e| e.to_string()),
    },
];

/// Writes `bytes` as the kind's file in a fresh folder and reads it back.
fn read(kind: &Kind, bytes: &[u8]) -> Result<(), String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(kind.file);
    std::fs::write(&path, bytes).unwrap();
    (kind.read)(&path)
}

#[test]
fn the_valid_examples_read() {
    for kind in KINDS {
        if let Err(e) = read(kind, &(kind.valid)()) {
            panic!("{}: {e}", kind.file);
        }
    }
}

/// Strips a valid JSON file's last closing bracket onward, so that what is left cannot parse.
fn cut_point(bytes: &[u8], share: f64) -> usize {
    let last = bytes
        .iter()
        .rposition(|b| matches!(b, b'}' | b']'))
        .unwrap_or(bytes.len().saturating_sub(1));
    ((share * bytes.len() as f64) as usize).min(last)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_are_an_error_naming_the_file(
        which in 0..KINDS.len(),
        bytes in proptest::collection::vec(any::<u8>(), 0..2048),
        png_signature in any::<bool>(),
    ) {
        let kind = &KINDS[which];
        let mut content = Vec::new();
        if png_signature {
            // Past the signature, the decoder reads chunks.
            content.extend_from_slice(b"\x89PNG\r\n\x1a\n");
        }
        content.extend_from_slice(&bytes);
        let err = read(kind, &content).expect_err("random bytes read as a valid file");
        prop_assert!(err.contains(kind.file), "{}: {}", kind.file, err);
    }

    #[test]
    fn a_file_cut_short_is_an_error_naming_the_file(which in 0..KINDS.len(), share in 0.0f64..1.0) {
        let kind = &KINDS[which];
        let full = (kind.valid)();
        // A PNG loses at least its end chunk and the last of its image data.
        let end = if kind.file.ends_with(".png") {
            ((share * full.len() as f64) as usize).min(full.len() - 13)
        } else {
            cut_point(&full, share)
        };
        let err = read(kind, &full[..end]).expect_err("a cut file read as whole");
        prop_assert!(err.contains(kind.file), "{}: {}", kind.file, err);
    }

    #[test]
    fn a_file_with_bytes_changed_reads_or_is_an_error_naming_it(
        which in 0..KINDS.len(),
        changes in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..6),
    ) {
        let kind = &KINDS[which];
        let mut bytes = (kind.valid)();
        let n = bytes.len();
        for (at, value) in changes {
            bytes[((at * n as f64) as usize).min(n - 1)] = value;
        }
        if let Err(err) = read(kind, &bytes) {
            prop_assert!(err.contains(kind.file), "{}: {}", kind.file, err);
        }
    }

    #[test]
    fn json_numbers_out_of_any_range_are_an_error_naming_the_file(
        which in 0..KINDS.len(),
        number in prop_oneof![
            Just("0".to_string()), Just("-1".to_string()), Just("1e308".to_string()),
            Just("-1e308".to_string()), Just("1e400".to_string()), Just("18446744073709551616".to_string()),
            Just("0.0000001".to_string()), any::<f64>().prop_map(|v| format!("{v:e}")),
            any::<i64>().prop_map(|v| v.to_string()),
        ],
        pick in any::<prop::sample::Index>(),
    ) {
        let kind = &KINDS[which];
        prop_assume!(!kind.file.ends_with(".png"));
        let text = String::from_utf8((kind.valid)()).unwrap();
        // Every number in the file, by byte range; one of them is replaced.
        let numbers: Vec<(usize, usize)> = {
            let b = text.as_bytes();
            let mut found = Vec::new();
            let mut i = 0;
            while i < b.len() {
                let starts = b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
                let inside_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
                if starts && !inside_word {
                    let start = i;
                    i += 1;
                    while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'+' | b'-')) {
                        i += 1;
                    }
                    found.push((start, i));
                } else {
                    i += 1;
                }
            }
            found
        };
        prop_assume!(!numbers.is_empty());
        let (start, end) = numbers[pick.index(numbers.len())];
        let changed = format!("{}{}{}", &text[..start], number, &text[end..]);
        if let Err(err) = read(kind, changed.as_bytes()) {
            prop_assert!(err.contains(kind.file), "{}: {}", kind.file, err);
        }
    }
}
