//! End-to-end tests: run the built `cairn` binary as a user or CI script would.

mod import;
mod model;
mod plan;
mod real;
mod record;
mod robot;
mod scenes;
mod support;

use std::path::Path;
use std::process::{Command, Output};

pub fn cairn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
        .args(args)
        .output()
        .expect("cairn runs")
}

/// Runs cairn, asserts success, returns stdout.
pub fn cairn_ok(args: &[&str]) -> String {
    succeeded(cairn(args))
}

/// Runs cairn, asserts failure with a one-line `error:` message, returns it.
pub fn cairn_err(args: &[&str]) -> String {
    failed(cairn(args))
}

/// Asserts that a run succeeded; returns its stdout.
pub fn succeeded(out: Output) -> String {
    assert!(
        out.status.success(),
        "cairn failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// Asserts that a run failed with one `error:` line on stderr and no panic; returns the line.
pub fn failed(out: Output) -> String {
    assert!(!out.status.success(), "cairn should have failed");
    let stderr = String::from_utf8(out.stderr).expect("utf-8 output");
    let line = stderr.trim_end();
    assert!(line.starts_with("error: "), "{line}");
    assert!(!line.contains('\n'), "one line: {line}");
    assert!(!line.contains("panicked"), "{line}");
    line.to_string()
}

pub fn inspect(dir: &Path) -> serde_json::Value {
    let text = cairn_ok(&["inspect", dir.to_str().unwrap(), "--json"]);
    serde_json::from_str(&text).expect("inspect --json prints JSON")
}

/// The workspace root, where `scenes/` lives.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

/// The (supporter, supported) pairs of a JSON list of relations.
pub fn pairs(relations: &serde_json::Value) -> Vec<(u64, u64)> {
    relations
        .as_array()
        .expect("a list of relations")
        .iter()
        .map(|r| {
            (
                r["supporter"].as_u64().unwrap(),
                r["supported"].as_u64().unwrap(),
            )
        })
        .collect()
}
