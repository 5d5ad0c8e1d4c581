//! The robot link end to end on loopback: `cairn robot-sim` as a separate process, driven by
//! `cairn send`, `cairn status`, `cairn abort` and raw HTTP.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::{cairn, cairn_ok, failed, root};

const TOKEN: &str = "e2e-token";

type Case = (
    Option<&'static str>,
    Option<&'static str>,
    String,
    u16,
    &'static str,
);

/// A running `cairn robot-sim`; killed (as by a crash) when dropped.
struct RobotSim {
    child: Child,
    url: String,
}

impl RobotSim {
    fn start(state: &Path, time_scale: f64) -> RobotSim {
        Self::start_on("127.0.0.1:0", state, time_scale)
    }

    fn start_on(listen: &str, state: &Path, time_scale: f64) -> RobotSim {
        Self::start_with(listen, state, time_scale, &root().join("scenes"))
    }

    fn start_with(listen: &str, state: &Path, time_scale: f64, scenes: &Path) -> RobotSim {
        let mut child = Command::new(env!("CARGO_BIN_EXE_cairn"))
            .args(["robot-sim", "--listen", listen, "--token", TOKEN])
            .arg("--state")
            .arg(state)
            .arg("--scenes")
            .arg(scenes)
            .args(["--time-scale", &time_scale.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("robot-sim starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("robot-sim said {line:?}"))
            .to_string();
        RobotSim { child, url }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for RobotSim {
    fn drop(&mut self) {
        self.kill();
    }
}

fn scene(name: &str) -> String {
    root().join("scenes").join(name).display().to_string()
}

/// A plan made by `cairn plan` for a sample scene.
fn make_plan(dir: &Path, scene_name: &str, task: &[&str]) -> String {
    let out = dir
        .join(format!("{scene_name}.plan.json"))
        .display()
        .to_string();
    let mut args = vec!["plan".to_string(), scene(scene_name)];
    args.extend(task.iter().map(|t| t.to_string()));
    args.extend(["--out".to_string(), out.clone()]);
    crate::succeeded(run(&args));
    out
}

fn envelope(dir: &Path, scene_name: &str, plan: &str) -> Value {
    let out = dir.join(format!("{scene_name}.approved.json"));
    cairn_ok(&[
        "approve",
        &scene(scene_name),
        plan,
        "--operator",
        "Ada",
        "--out",
        out.to_str().unwrap(),
    ]);
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(30)))
        .build()
        .into()
}

/// POSTs a body to /v1/plans; (status, JSON answer).
fn post(url: &str, token: Option<&str>, key: Option<&str>, body: &str) -> (u16, Value) {
    let mut req = agent().post(format!("{url}/v1/plans"));
    if let Some(t) = token {
        req = req.header("Authorization", format!("Bearer {t}"));
    }
    if let Some(k) = key {
        req = req.header("Idempotency-Key", k);
    }
    let mut res = req.content_type("application/json").send(body).unwrap();
    let status = res.status().as_u16();
    let text = res.body_mut().read_to_string().unwrap();
    (
        status,
        serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}")),
    )
}

fn get(url: &str, path: &str) -> Value {
    let mut res = agent()
        .get(format!("{url}{path}"))
        .header("Authorization", format!("Bearer {TOKEN}"))
        .call()
        .unwrap();
    serde_json::from_str(&res.body_mut().read_to_string().unwrap()).unwrap()
}

fn wait_until(url: &str, id: &str, done: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let s = get(url, &format!("/v1/plans/{id}"));
        if done(&s) {
            return s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "plan {id} stuck: {s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn link_args(url: &str) -> Vec<String> {
    vec!["--to".into(), url.into(), "--token".into(), TOKEN.into()]
}

fn run(args: &[String]) -> std::process::Output {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    cairn(&refs)
}

#[test]
fn a_sent_plan_runs_to_completion_and_a_slow_one_can_be_aborted() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = make_plan(tmp.path(), "column-of-three", &["--task", "clear"]);
    let outbox = tmp.path().join("outbox");
    let fast = RobotSim::start(&tmp.path().join("fast"), 0.0);
    let mut send = vec!["send".to_string(), scene("column-of-three"), plan.clone()];
    send.extend(link_args(&fast.url));
    send.extend(["--operator", "Ada", "--json", "--outbox"].map(String::from));
    send.push(outbox.display().to_string());
    let sent: Value = serde_json::from_str(&crate::succeeded(run(&send))).unwrap();
    let id = sent["id"].as_str().unwrap().to_string();
    let mut status = vec![
        "status".to_string(),
        id.clone(),
        "--wait".into(),
        "--json".into(),
    ];
    status.extend(link_args(&fast.url));
    let done: Value = serde_json::from_str(&crate::succeeded(run(&status))).unwrap();
    assert_eq!(done["status"], "succeeded", "{done}");
    assert_eq!(done["steps_done"], done["steps"]);
    assert_eq!(done["progress"].as_array().unwrap().len(), 3);
    assert_eq!(
        std::fs::read_dir(&outbox)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().path().is_file())
            .count(),
        0,
        "a sent plan leaves the outbox"
    );

    // At a real arm's pace (4 s per extraction) the abort lands while the plan runs.
    let slow = RobotSim::start(&tmp.path().join("slow"), 1.0);
    let env = envelope(tmp.path(), "column-of-three", &plan);
    let (code, answer) = post(&slow.url, Some(TOKEN), Some("slow-1"), &env.to_string());
    assert_eq!(code, 201, "{answer}");
    let id = answer["id"].as_str().unwrap();
    wait_until(&slow.url, id, |s| s["status"] == "running");
    let mut abort = vec!["abort".to_string(), id.to_string(), "--json".into()];
    abort.extend(link_args(&slow.url));
    crate::succeeded(run(&abort));
    let end = wait_until(&slow.url, id, |s| s["status"] != "running");
    assert_eq!(end["status"], "aborted", "{end}");
    assert!(end["steps_done"].as_u64().unwrap() < 3, "{end}");
    // Aborting a finished plan is refused.
    assert!(failed(run(&abort)).contains("409"));
}

#[test]
fn bad_tokens_and_tampered_plans_are_refused_and_nothing_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = RobotSim::start(&tmp.path().join("state"), 0.0);
    let plan = make_plan(
        tmp.path(),
        "two-on-target",
        &["--task", "extract", "--target", "1"],
    );
    let env = envelope(tmp.path(), "two-on-target", &plan);
    let body = env.to_string();
    // (token, idempotency key, body, expected status, expected error code)
    let cases: Vec<Case> = {
        let mut tampered = env.clone();
        tampered["plan"]["steps"][0]["arm"] = "left".into();
        let mut rehashed = env.clone();
        rehashed["plan"]["steps"][0]["object"] = 99.into();
        rehashed["plan_sha256"] =
            cairn_core::robot::envelope::plan_sha256(&rehashed["plan"]).into();
        let mut other_scene = env.clone();
        other_scene["scene"]["sha256"] = "0".repeat(64).into();
        // The plan (and the envelope's name) say single-box; the hash is two-on-target's.
        let mut misnamed = env.clone();
        misnamed["plan"]["scene"] = "elsewhere/single-box".into();
        misnamed["scene"]["name"] = "elsewhere/single-box".into();
        misnamed["plan_sha256"] =
            cairn_core::robot::envelope::plan_sha256(&misnamed["plan"]).into();
        let mut version = env.clone();
        version["version"] = 9.into();
        let mut no_operator = env.clone();
        no_operator.as_object_mut().unwrap().remove("operator");
        vec![
            (None, Some("k"), body.clone(), 401, "unauthorized"),
            (Some("wrong"), Some("k"), body.clone(), 401, "unauthorized"),
            (
                Some(TOKEN),
                None,
                body.clone(),
                400,
                "missing_idempotency_key",
            ),
            (
                Some(TOKEN),
                Some("k"),
                "{not json".into(),
                400,
                "malformed_json",
            ),
            (
                Some(TOKEN),
                Some("k"),
                no_operator.to_string(),
                400,
                "invalid_envelope",
            ),
            (
                Some(TOKEN),
                Some("k"),
                version.to_string(),
                422,
                "unsupported_version",
            ),
            (
                Some(TOKEN),
                Some("k"),
                tampered.to_string(),
                422,
                "plan_hash_mismatch",
            ),
            (
                Some(TOKEN),
                Some("k"),
                rehashed.to_string(),
                422,
                "invalid_plan",
            ),
            (
                Some(TOKEN),
                Some("k"),
                other_scene.to_string(),
                422,
                "scene_hash_mismatch",
            ),
        ]
    };
    for (token, key, body, code, error) in cases {
        let (got, answer) = post(&sim.url, token, key, &body);
        assert_eq!(
            (got, answer["error"].as_str().unwrap()),
            (code, error),
            "{answer}"
        );
        assert!(!answer["message"].as_str().unwrap().is_empty());
    }
    assert_eq!(
        get(&sim.url, "/v1/health")["plans"],
        0,
        "nothing was accepted"
    );
    // A plan for another scene, sent the usual way, is refused before it is queued.
    let other = make_plan(
        tmp.path(),
        "single-box",
        &["--task", "extract", "--target", "1"],
    );
    let mut send = vec!["send".to_string(), scene("column-of-three"), other];
    send.extend(link_args(&sim.url));
    send.extend(["--operator", "Ada", "--outbox"].map(String::from));
    send.push(tmp.path().join("outbox").display().to_string());
    let msg = failed(run(&send));
    assert!(
        msg.contains("the plan is for scene `")
            && msg.contains("single-box`, not ")
            && msg.contains("column-of-three"),
        "{msg}"
    );
}

#[test]
fn the_same_key_sent_100_times_executes_once() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = RobotSim::start(&tmp.path().join("state"), 0.0);
    let plan = make_plan(tmp.path(), "column-of-three", &["--task", "clear"]);
    let body = envelope(tmp.path(), "column-of-three", &plan).to_string();
    let ids: Vec<(u16, String)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|_| {
                s.spawn(|| {
                    (0..25)
                        .map(|_| {
                            let (code, a) = post(&sim.url, Some(TOKEN), Some("once"), &body);
                            (code, a["id"].as_str().unwrap().to_string())
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert_eq!(ids.len(), 100);
    assert_eq!(
        ids.iter().filter(|(c, _)| *c == 201).count(),
        1,
        "one creation"
    );
    assert!(
        ids.iter()
            .all(|(c, id)| (*c == 201 || *c == 200) && *id == ids[0].1)
    );
    let done = wait_until(&sim.url, &ids[0].1, |s| s["status"] == "succeeded");
    assert_eq!(
        done["progress"].as_array().unwrap().len(),
        3,
        "each step ran once"
    );
    assert_eq!(get(&sim.url, "/v1/health")["plans"], 1);
}

#[test]
fn a_killed_executor_neither_loses_nor_repeats_plans() {
    let tmp = tempfile::tempdir().unwrap();
    let state = tmp.path().join("state");
    let plan_a = make_plan(tmp.path(), "column-of-three", &["--task", "clear"]);
    let plan_b = make_plan(
        tmp.path(),
        "single-box",
        &["--task", "extract", "--target", "1"],
    );
    let a = envelope(tmp.path(), "column-of-three", &plan_a).to_string();
    let b = envelope(tmp.path(), "single-box", &plan_b).to_string();
    let mut sim = RobotSim::start(&state, 1.0);
    let (_, first) = post(&sim.url, Some(TOKEN), Some("a"), &a);
    let (_, second) = post(&sim.url, Some(TOKEN), Some("b"), &b);
    let (ida, idb) = (
        first["id"].as_str().unwrap(),
        second["id"].as_str().unwrap(),
    );
    wait_until(&sim.url, ida, |s| s["steps_done"] == 1);
    sim.kill(); // SIGKILL in the middle of the plan's second step

    let sim = RobotSim::start(&state, 0.0);
    let interrupted = get(&sim.url, &format!("/v1/plans/{ida}"));
    assert_eq!(interrupted["status"], "interrupted", "{interrupted}");
    assert_eq!(
        interrupted["steps_done"], 1,
        "the finished step is kept, not re-run"
    );
    assert!(
        interrupted["message"]
            .as_str()
            .unwrap()
            .contains("step 2 of 3")
    );
    let queued = wait_until(&sim.url, idb, |s| {
        s["status"] != "accepted" && s["status"] != "running"
    });
    assert_eq!(
        queued["status"], "succeeded",
        "the queued plan runs after the restart: {queued}"
    );
    // The retry of the interrupted plan maps to it and does not run it again.
    let (code, again) = post(&sim.url, Some(TOKEN), Some("a"), &a);
    assert_eq!((code, again["id"].as_str().unwrap()), (200, ida));
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        get(&sim.url, &format!("/v1/plans/{ida}"))["status"],
        "interrupted"
    );
}

#[test]
fn a_plan_approved_while_the_robot_is_away_goes_out_when_it_returns() {
    let tmp = tempfile::tempdir().unwrap();
    let outbox = tmp.path().join("outbox");
    let plan = make_plan(
        tmp.path(),
        "single-box",
        &["--task", "extract", "--target", "1"],
    );
    // The robot's port, with nobody listening on it yet.
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = free.local_addr().unwrap().to_string();
    let away = format!("http://{addr}");
    drop(free);
    let mut send = vec!["send".to_string(), scene("single-box"), plan.clone()];
    send.extend([
        "--to".into(),
        away,
        "--token".into(),
        TOKEN.into(),
        "--attempts".into(),
        "2".into(),
    ]);
    send.extend(["--operator", "Ada", "--json", "--outbox"].map(String::from));
    send.push(outbox.display().to_string());
    let out = run(&send);
    let stdout: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(stdout["status"], "queued");
    assert!(failed(out).contains("waits in the outbox"));
    let waiting: Vec<_> = std::fs::read_dir(&outbox).unwrap().collect();
    assert_eq!(waiting.len(), 1);

    let sim = RobotSim::start_on(&addr, &tmp.path().join("state"), 0.0);
    assert_eq!(sim.url, format!("http://{addr}"));
    // Another robot's plans stay where they are: only this robot's go to it.
    let mut elsewhere = vec!["send".to_string(), scene("single-box"), plan.clone()];
    elsewhere.extend(
        [
            "--to",
            "http://127.0.0.1:9",
            "--token",
            TOKEN,
            "--attempts",
            "1",
        ]
        .map(String::from),
    );
    elsewhere.extend(["--operator", "Ada", "--outbox"].map(String::from));
    elsewhere.push(outbox.display().to_string());
    failed(run(&elsewhere));
    let mut again = vec!["send".to_string(), scene("single-box"), plan];
    again.extend(link_args(&sim.url));
    again.extend(["--operator", "Ada", "--json", "--outbox"].map(String::from));
    again.push(outbox.display().to_string());
    let sent: Value = serde_json::from_str(&crate::succeeded(run(&again))).unwrap();
    assert_eq!(sent["key"], stdout["key"], "the same idempotency key");
    assert_eq!(get(&sim.url, "/v1/health")["plans"], 1, "sent once");
    let left: Vec<String> = std::fs::read_dir(&outbox)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    assert_eq!(left.len(), 1, "only the plan for the other robot waits");
    assert!(left[0].contains("127.0.0.1:9"), "{}", left[0]);
}

#[test]
fn a_thousand_submissions_from_eight_clients_are_all_recorded_once() {
    let out = cairn_ok(&[
        "bench",
        "robot",
        "--submissions",
        "1000",
        "--clients",
        "8",
        "--scene",
        &scene("single-box"),
        "--json",
    ]);
    let report: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["recorded"], 1000, "{report}");
    assert_eq!(report["distinct_ids"], 1000, "{report}");
    assert_eq!(report["lost"], 0);
    assert_eq!(report["duplicated"], 0);
}

/// Reads every record in a state folder; a torn or half-written record fails the parse.
fn records(state: &Path) -> Vec<cairn_core::robot::executor::PlanRecord> {
    let mut all = Vec::new();
    for entry in std::fs::read_dir(state.join("plans")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let text = std::fs::read(&path).unwrap();
            all.push(
                serde_json::from_slice(&text)
                    .unwrap_or_else(|e| panic!("{}: torn record: {e}", path.display())),
            );
        }
    }
    all
}

#[test]
fn a_hundred_kills_at_random_points_lose_and_repeat_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let state = tmp.path().join("state");
    let plan = make_plan(tmp.path(), "column-of-three", &["--task", "clear"]);
    let body = envelope(tmp.path(), "column-of-three", &plan).to_string();
    // Every answered submission, by key: what the cell promised to keep.
    let mut answered: std::collections::BTreeMap<String, String> = Default::default();
    // Steps done per plan at the last look: a restart may never add to a finished plan's.
    let mut finished: std::collections::BTreeMap<String, usize> = Default::default();
    let column = root().join("scenes").join("column-of-three");
    let mut random = 0x2545_f491_4f6c_dd1d_u64;
    for run in 0..100 {
        random ^= random << 13;
        random ^= random >> 7;
        random ^= random << 17;
        let mut sim = RobotSim::start_with("127.0.0.1:0", &state, 0.0, &column);
        // SIGKILL after 0 to 120 ms of submissions and execution, from another thread than the
        // submitter's: mid-write in some runs, between writes in others, before the first
        // submission in a few. A submission the kill cut off was never answered.
        let url = sim.url.clone();
        let stop = std::sync::atomic::AtomicBool::new(false);
        let made: Vec<(String, String)> = std::thread::scope(|s| {
            let submitter = s.spawn(|| {
                let mut made = Vec::new();
                let agent = agent();
                for i in 0.. {
                    if stop.load(std::sync::atomic::Ordering::Relaxed) {
                        break;
                    }
                    let key = format!("run{run}-{i}");
                    let sent = agent
                        .post(format!("{url}/v1/plans"))
                        .header("Authorization", format!("Bearer {TOKEN}"))
                        .header("Idempotency-Key", &key)
                        .content_type("application/json")
                        .send(&body);
                    let Ok(mut res) = sent else { break };
                    let code = res.status().as_u16();
                    let Ok(text) = res.body_mut().read_to_string() else {
                        break;
                    };
                    assert!(code == 201 || code == 200, "{code} {text}");
                    let answer: Value = serde_json::from_str(&text).unwrap();
                    made.push((key, answer["id"].as_str().unwrap().to_string()));
                }
                made
            });
            std::thread::sleep(Duration::from_millis(random % 120));
            sim.kill();
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            submitter.join().unwrap()
        });
        answered.extend(made);

        let on_disk = records(&state);
        let mut keys = std::collections::BTreeSet::new();
        for r in &on_disk {
            assert!(
                keys.insert(r.idempotency_key.clone()),
                "key {} twice",
                r.idempotency_key
            );
            let indices: Vec<usize> = r.progress.iter().map(|p| p.index).collect();
            assert_eq!(
                indices,
                (0..r.steps_done).collect::<Vec<_>>(),
                "{}: a step repeated",
                r.id
            );
            if let Some(&before) = finished.get(&r.id) {
                assert_eq!(r.steps_done, before, "{}: a finished plan ran again", r.id);
            }
            if r.status.is_final() {
                finished.insert(r.id.clone(), r.steps_done);
            }
        }
        for (key, id) in &answered {
            assert!(
                on_disk
                    .iter()
                    .any(|r| &r.idempotency_key == key && &r.id == id),
                "run {run}: the answered plan {id} ({key}) is lost"
            );
        }
    }
    assert!(
        answered.len() >= 100,
        "only {} submissions were made",
        answered.len()
    );
    // The last restart recovers the folder, and a retry maps to the plan it made.
    let sim = RobotSim::start_with("127.0.0.1:0", &state, 0.0, &column);
    for (key, id) in answered.iter().step_by(25) {
        let (code, again) = post(&sim.url, Some(TOKEN), Some(key), &body);
        assert_eq!((code, again["id"].as_str().unwrap()), (200, id.as_str()));
    }
}
