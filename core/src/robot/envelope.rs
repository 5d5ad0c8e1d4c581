//! The approved-plan envelope: what leaves the workbench for the robot. It binds a plan to the
//! scene it was made for (by name and content hash) and to the operator who approved it, and
//! carries the plan's SHA-256 so that a changed plan is caught before it runs.
//!
//! Hashes are lowercase hex SHA-256. The plan's is taken over its canonical JSON (object keys
//! sorted, no whitespace), so that it does not depend on how a client formats the document. The
//! scene's is taken over its files in a fixed order (see [`scene_sha256`]).

use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::plan::{self, Plan};
use crate::scene::Scene;

pub const ENVELOPE_FORMAT: &str = "cairn-approved-plan";
pub const ENVELOPE_VERSION: u64 = 1;

/// The scene files that make up its content, in hashing order; `rgb.png` only when present.
pub const SCENE_FILES: [&str; 4] = ["scene.json", "depth.png", "masks.png", "rgb.png"];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneIdentity {
    /// The scene's name, as the plan names it.
    pub name: String,
    /// [`scene_sha256`] of its folder.
    pub sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    pub format: String,
    pub version: u64,
    pub scene: SceneIdentity,
    pub operator: String,
    /// RFC 3339 time of the approval.
    pub approved_at: String,
    /// SHA-256 of the plan's canonical JSON.
    pub plan_sha256: String,
    /// The plan document (docs/plan-format.md).
    pub plan: serde_json::Value,
}

/// Why an envelope is refused. Each has a stable code that the robot API returns.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EnvelopeError {
    #[error("not valid JSON: {0}")]
    MalformedJson(String),
    #[error("field `{field}`: {message}")]
    Invalid { field: String, message: String },
    #[error("unknown envelope version {0}; this Cairn reads version {ENVELOPE_VERSION}")]
    UnsupportedVersion(u64),
    #[error("plan_sha256 is {claimed} but the plan hashes to {actual}: the plan was changed")]
    PlanHashMismatch { claimed: String, actual: String },
    #[error("the plan is for scene `{plan}` but the envelope names scene `{envelope}`")]
    SceneNameMismatch { plan: String, envelope: String },
    #[error("no scene with content hash {sha256} here (the envelope names `{name}`)")]
    UnknownScene { name: String, sha256: String },
    #[error(
        "scene `{name}` here hashes to {here}, the envelope says {claimed}: the plan was made for another version of the scene"
    )]
    SceneHashMismatch {
        name: String,
        here: String,
        claimed: String,
    },
    #[error("the plan does not fit the scene: {0}")]
    InvalidPlan(String),
}

impl EnvelopeError {
    /// The machine-readable code (docs/robot-api.yaml).
    pub fn code(&self) -> &'static str {
        match self {
            EnvelopeError::MalformedJson(_) => "malformed_json",
            EnvelopeError::Invalid { .. } => "invalid_envelope",
            EnvelopeError::UnsupportedVersion(_) => "unsupported_version",
            EnvelopeError::PlanHashMismatch { .. } => "plan_hash_mismatch",
            EnvelopeError::SceneNameMismatch { .. } => "scene_mismatch",
            EnvelopeError::UnknownScene { .. } => "unknown_scene",
            EnvelopeError::SceneHashMismatch { .. } => "scene_hash_mismatch",
            EnvelopeError::InvalidPlan(_) => "invalid_plan",
        }
    }

    /// The field at fault, when there is one.
    pub fn field(&self) -> Option<String> {
        match self {
            EnvelopeError::MalformedJson(_) => None,
            EnvelopeError::Invalid { field, .. } => Some(field.clone()),
            EnvelopeError::UnsupportedVersion(_) => Some("version".into()),
            EnvelopeError::PlanHashMismatch { .. } => Some("plan_sha256".into()),
            EnvelopeError::SceneNameMismatch { .. } => Some("scene.name".into()),
            EnvelopeError::UnknownScene { .. } | EnvelopeError::SceneHashMismatch { .. } => {
                Some("scene.sha256".into())
            }
            EnvelopeError::InvalidPlan(_) => Some("plan".into()),
        }
    }
}

fn hex(digest: impl AsRef<[u8]>) -> String {
    digest.as_ref().iter().map(|b| format!("{b:02x}")).collect()
}

/// Lowercase hex SHA-256 of bytes.
pub fn sha256(bytes: &[u8]) -> String {
    hex(Sha256::digest(bytes))
}

/// JSON with object keys sorted at every level and no whitespace.
pub fn canonical_json(value: &serde_json::Value) -> String {
    fn write(v: &serde_json::Value, out: &mut String) {
        match v {
            serde_json::Value::Object(map) => {
                let mut keys: Vec<&String> = map.keys().collect();
                keys.sort();
                out.push('{');
                for (i, k) in keys.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    out.push_str(&serde_json::Value::String((*k).clone()).to_string());
                    out.push(':');
                    write(&map[*k], out);
                }
                out.push('}');
            }
            serde_json::Value::Array(items) => {
                out.push('[');
                for (i, item) in items.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    write(item, out);
                }
                out.push(']');
            }
            other => out.push_str(&other.to_string()),
        }
    }
    let mut out = String::new();
    write(value, &mut out);
    out
}

/// SHA-256 of a plan document's canonical JSON.
pub fn plan_sha256(plan: &serde_json::Value) -> String {
    sha256(canonical_json(plan).as_bytes())
}

/// SHA-256 over a scene's files: for each of [`SCENE_FILES`] that is present, its name, a zero
/// byte, its length as 8 little-endian bytes, and its content.
pub fn scene_sha256_of(files: &[(&str, &[u8])]) -> String {
    let mut h = Sha256::new();
    for name in SCENE_FILES {
        if let Some((_, bytes)) = files.iter().find(|(n, _)| *n == name) {
            h.update(name.as_bytes());
            h.update([0]);
            h.update((bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        }
    }
    hex(h.finalize())
}

/// [`scene_sha256_of`] the files in a scene folder.
pub fn scene_sha256(dir: &Path) -> std::io::Result<String> {
    let mut files = Vec::new();
    for name in SCENE_FILES {
        match std::fs::read(dir.join(name)) {
            Ok(bytes) => files.push((name, bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && name == "rgb.png" => {}
            Err(e) => {
                return Err(std::io::Error::new(
                    e.kind(),
                    format!("{}: {e}", dir.join(name).display()),
                ));
            }
        }
    }
    let borrowed: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, b.as_slice())).collect();
    Ok(scene_sha256_of(&borrowed))
}

impl Envelope {
    /// Wraps a plan approved by `operator` at `approved_at` for the scene with this identity.
    pub fn new(plan: &Plan, scene: SceneIdentity, operator: &str, approved_at: &str) -> Self {
        let plan: serde_json::Value =
            serde_json::from_str(&plan.to_json()).expect("a plan's JSON parses");
        Self {
            format: ENVELOPE_FORMAT.into(),
            version: ENVELOPE_VERSION,
            scene,
            operator: operator.into(),
            approved_at: approved_at.into(),
            plan_sha256: plan_sha256(&plan),
            plan,
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("an envelope serialises") + "\n"
    }

    /// Parses an envelope and checks its form: format, version, fields, non-empty operator, an
    /// RFC 3339 approval time and the plan's hash. The scene and the plan's fit come later, in
    /// [`Envelope::check_against`].
    pub fn parse(bytes: &[u8]) -> Result<Envelope, EnvelopeError> {
        let value: serde_json::Value = serde_json::from_slice(bytes)
            .map_err(|e| EnvelopeError::MalformedJson(e.to_string()))?;
        let invalid = |field: &str, message: &str| EnvelopeError::Invalid {
            field: field.into(),
            message: message.into(),
        };
        if !value.is_object() {
            return Err(invalid("", "an envelope is a JSON object"));
        }
        match value.get("format").and_then(|f| f.as_str()) {
            Some(ENVELOPE_FORMAT) => {}
            Some(other) => {
                return Err(invalid(
                    "format",
                    &format!("is `{other}`, expected `{ENVELOPE_FORMAT}`"),
                ));
            }
            None => return Err(invalid("format", "missing or not a string")),
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(ENVELOPE_VERSION) => {}
            Some(v) => return Err(EnvelopeError::UnsupportedVersion(v)),
            None => return Err(invalid("version", "missing or not a whole number")),
        }
        let envelope: Envelope = serde_path_to_error::deserialize(value).map_err(|e| {
            let field = e.path().to_string();
            EnvelopeError::Invalid {
                field: if field == "." { String::new() } else { field },
                message: e.into_inner().to_string(),
            }
        })?;
        if envelope.operator.trim().is_empty() {
            return Err(invalid("operator", "must name the approving operator"));
        }
        if chrono::DateTime::parse_from_rfc3339(&envelope.approved_at).is_err() {
            return Err(invalid("approved_at", "not an RFC 3339 time"));
        }
        if envelope.scene.name.is_empty() {
            return Err(invalid("scene.name", "must not be empty"));
        }
        let actual = plan_sha256(&envelope.plan);
        if envelope.plan_sha256 != actual {
            return Err(EnvelopeError::PlanHashMismatch {
                claimed: envelope.plan_sha256.clone(),
                actual,
            });
        }
        Ok(envelope)
    }

    /// Checks the envelope against the scene it names, found here with content hash `here`,
    /// and returns the plan, checked against the scene (object ids, poses, order).
    pub fn check_against(&self, scene: &Scene, here: &str) -> Result<Plan, EnvelopeError> {
        if self.scene.sha256 != here {
            return Err(EnvelopeError::SceneHashMismatch {
                name: self.scene.name.clone(),
                here: here.into(),
                claimed: self.scene.sha256.clone(),
            });
        }
        let origin = Path::new("plan");
        let plan = Plan::from_json(&self.plan.to_string(), origin)
            .map_err(|e| EnvelopeError::InvalidPlan(e.to_string()))?;
        if plan.scene != self.scene.name {
            return Err(EnvelopeError::SceneNameMismatch {
                plan: plan.scene.clone(),
                envelope: self.scene.name.clone(),
            });
        }
        let problems = plan::check(&plan, scene, origin);
        if !problems.is_empty() {
            return Err(EnvelopeError::InvalidPlan(
                crate::scene::format::join_problems(&problems),
            ));
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{Action, Arm, Step, Task};

    fn plan_for(scene: &str, object: u16) -> Plan {
        Plan {
            scene: scene.into(),
            task: Task::Extract { target: object },
            planner: "multi-step".into(),
            steps: vec![Step::new(Action::Extract, object, Arm::Right)],
        }
    }

    fn identity(sha: &str) -> SceneIdentity {
        SceneIdentity {
            name: "s".into(),
            sha256: sha.into(),
        }
    }

    #[test]
    fn canonical_json_ignores_key_order_and_whitespace() {
        let a: serde_json::Value =
            serde_json::from_str(r#"{"b": [1, {"y": 2, "x": 1}], "a": "q"}"#).unwrap();
        let b: serde_json::Value =
            serde_json::from_str(r#"{"a":"q","b":[1,{"x":1,"y":2}]}"#).unwrap();
        assert_eq!(canonical_json(&a), r#"{"a":"q","b":[1,{"x":1,"y":2}]}"#);
        assert_eq!(plan_sha256(&a), plan_sha256(&b));
    }

    #[test]
    fn an_envelope_round_trips_and_a_changed_plan_is_caught() {
        let env = Envelope::new(
            &plan_for("s", 1),
            identity("abc"),
            "Ada",
            "2026-12-12T10:00:00Z",
        );
        let parsed = Envelope::parse(env.to_json().as_bytes()).unwrap();
        assert_eq!(parsed, env);
        let mut tampered = env.clone();
        tampered.plan["steps"][0]["object"] = 2.into();
        let err = Envelope::parse(tampered.to_json().as_bytes()).unwrap_err();
        assert_eq!(err.code(), "plan_hash_mismatch");
    }

    #[test]
    fn bad_envelopes_name_the_field() {
        let env = Envelope::new(
            &plan_for("s", 1),
            identity("abc"),
            "Ada",
            "2026-12-12T10:00:00Z",
        );
        let cases: Vec<(serde_json::Value, &str, &str)> = vec![
            (
                serde_json::json!({"version": 2}),
                "version",
                "unsupported_version",
            ),
            (
                serde_json::json!({"operator": " "}),
                "operator",
                "invalid_envelope",
            ),
            (
                serde_json::json!({"approved_at": "yesterday"}),
                "approved_at",
                "invalid_envelope",
            ),
            (
                serde_json::json!({"format": "other"}),
                "format",
                "invalid_envelope",
            ),
            (
                serde_json::json!({"scene": {"name": "s"}}),
                "scene",
                "invalid_envelope",
            ),
        ];
        for (patch, field, code) in cases {
            let mut v = serde_json::to_value(&env).unwrap();
            for (k, x) in patch.as_object().unwrap() {
                v[k] = x.clone();
            }
            let err = Envelope::parse(v.to_string().as_bytes()).unwrap_err();
            assert_eq!(err.code(), code, "{patch}: {err}");
            assert!(err.field().unwrap().starts_with(field), "{patch}: {err:?}");
        }
        assert_eq!(
            Envelope::parse(b"{not json").unwrap_err().code(),
            "malformed_json"
        );
    }

    #[test]
    fn the_scene_hash_covers_every_file_and_its_name() {
        let a = scene_sha256_of(&[
            ("scene.json", b"{}"),
            ("depth.png", b"d"),
            ("masks.png", b"m"),
        ]);
        let b = scene_sha256_of(&[
            ("scene.json", b"{}"),
            ("depth.png", b"e"),
            ("masks.png", b"m"),
        ]);
        let c = scene_sha256_of(&[
            ("scene.json", b"{}"),
            ("depth.png", b"d"),
            ("masks.png", b"m"),
            ("rgb.png", b""),
        ]);
        assert_ne!(a, b);
        assert_ne!(a, c, "an empty colour image still counts");
        assert_eq!(a.len(), 64);
    }

    #[test]
    fn a_plan_is_checked_against_the_scene_it_names() {
        let scene = crate::testing::column(64, 48);
        let env = Envelope::new(
            &plan_for("s", 1),
            identity("abc"),
            "Ada",
            "2026-12-12T10:00:00Z",
        );
        assert!(env.check_against(&scene, "abc").is_ok());
        assert_eq!(
            env.check_against(&scene, "def").unwrap_err().code(),
            "scene_hash_mismatch"
        );
        let unknown = Envelope::new(
            &plan_for("s", 9),
            identity("abc"),
            "Ada",
            "2026-12-12T10:00:00Z",
        );
        let err = unknown.check_against(&scene, "abc").unwrap_err();
        assert_eq!(err.code(), "invalid_plan");
        assert!(err.to_string().contains("unknown object 9"), "{err}");
        let other = Envelope::new(
            &plan_for("t", 1),
            identity("abc"),
            "Ada",
            "2026-12-12T10:00:00Z",
        );
        assert_eq!(
            other.check_against(&scene, "abc").unwrap_err().code(),
            "scene_mismatch"
        );
    }
}
