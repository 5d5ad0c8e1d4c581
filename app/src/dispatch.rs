//! `cairn robot-sim`, `cairn send`, `cairn status`, `cairn abort` and `cairn bench robot`: the
//! robot link on the command line.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use cairn_app::robot::client::{self, Delivery, Link, LinkError};
use cairn_app::robot::server;
use cairn_core::plan::simulate::SimulateOptions;
use cairn_core::robot::envelope::{Envelope, SceneIdentity, scene_sha256};
use cairn_core::robot::executor::{Executor, KnownScene, Timing, folder_name};
use clap::Args;
use serde_json::json;

#[derive(Args)]
pub struct RobotSimArgs {
    /// Address to listen on (port 0 picks a free one; the first line printed says which).
    #[arg(long, default_value = "127.0.0.1:8750")]
    listen: String,
    /// Bearer token every call must carry (or CAIRN_ROBOT_TOKEN).
    #[arg(long, env = "CAIRN_ROBOT_TOKEN", hide_env_values = true)]
    token: String,
    /// Folder for the executor's state: accepted plans and their progress.
    #[arg(long)]
    state: PathBuf,
    /// Scenes the cell knows: scene folders, or folders of scene folders.
    #[arg(long, default_value = "scenes")]
    scenes: Vec<PathBuf>,
    /// Multiplies the robot's per-step durations (1 = a real arm's pace, 0 = as fast as the
    /// twin computes).
    #[arg(long, default_value_t = 1.0, value_parser = crate::args::time_scale)]
    time_scale: f64,
}

#[derive(Args)]
pub struct LinkArgs {
    /// The robot's base URL.
    #[arg(long, default_value = "http://127.0.0.1:8750")]
    to: String,
    /// Bearer token (or CAIRN_ROBOT_TOKEN).
    #[arg(long, env = "CAIRN_ROBOT_TOKEN", hide_env_values = true)]
    token: String,
    /// Attempts per request before giving up.
    #[arg(long, default_value_t = 5, value_parser = crate::args::attempts())]
    attempts: u32,
}

impl LinkArgs {
    fn link(&self) -> Link {
        Link {
            attempts: self.attempts.max(1),
            ..Link::new(&self.to, &self.token)
        }
    }
}

#[derive(Args)]
pub struct SendArgs {
    /// Scene folder the plan was made for.
    scene: PathBuf,
    /// The approved plan (PLAN.json).
    plan: PathBuf,
    #[command(flatten)]
    link: LinkArgs,
    /// The approving operator's name.
    #[arg(long)]
    operator: String,
    /// Outbox folder for plans waiting for the robot (default: ~/.local/state/cairn/outbox).
    #[arg(long)]
    outbox: Option<PathBuf>,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct StatusArgs {
    /// Plan id, as `cairn send` printed it.
    id: String,
    #[command(flatten)]
    link: LinkArgs,
    /// Poll until the plan has finished.
    #[arg(long)]
    wait: bool,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct BenchRobotArgs {
    /// Submissions in all.
    #[arg(long, default_value_t = 1000, value_parser = crate::args::count())]
    submissions: usize,
    /// Concurrent clients.
    #[arg(long, default_value_t = 8, value_parser = crate::args::clients())]
    clients: usize,
    /// Scene the plans are for (a one-step plan is made for it).
    #[arg(long, default_value = "scenes/single-box")]
    scene: PathBuf,
    /// The executor's pace while the plans run (0 = as fast as the twin computes, which
    /// measures the cell's own throughput; 1 = a real arm's, which measures submissions only).
    #[arg(long, default_value_t = 0.0, value_parser = crate::args::time_scale)]
    time_scale: f64,
    #[arg(long)]
    json: bool,
}

/// The scene folders under each path: itself if it holds a scene.json, else its children that do.
fn scene_dirs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut dirs = Vec::new();
    for p in paths {
        if p.join("scene.json").is_file() {
            dirs.push(p.clone());
            continue;
        }
        let entries =
            std::fs::read_dir(p).with_context(|| format!("{}: no scenes here", p.display()))?;
        let mut found: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|d| d.join("scene.json").is_file())
            .collect();
        found.sort();
        if found.is_empty() {
            bail!("{}: no scene folders (with a scene.json) here", p.display());
        }
        dirs.extend(found);
    }
    Ok(dirs)
}

fn known_scenes(paths: &[PathBuf]) -> Result<Vec<KnownScene>> {
    scene_dirs(paths)?
        .into_iter()
        .map(|dir| {
            let scene = cairn_core::scene::format::load(&dir)?;
            Ok(KnownScene {
                name: folder_name(
                    &dir.canonicalize()
                        .unwrap_or_else(|_| dir.clone())
                        .display()
                        .to_string(),
                ),
                sha256: scene_sha256(&dir)?,
                scene: Arc::new(scene),
            })
        })
        .collect()
}

pub fn robot_sim(args: &RobotSimArgs) -> Result<()> {
    if args.token.is_empty() {
        bail!("--token must not be empty");
    }
    let scenes = known_scenes(&args.scenes)?;
    let count = scenes.len();
    let timing = Timing {
        time_scale: args.time_scale.max(0.0),
        ..Timing::default()
    };
    let executor = Executor::open(&args.state, scenes, timing, SimulateOptions::default())?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the server's runtime")?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(&args.listen)
            .await
            .with_context(|| format!("cannot listen on {}", args.listen))?;
        let addr = listener.local_addr()?;
        let worker = executor.start();
        // Tests and scripts read this line for the port.
        println!("listening on http://{addr}");
        eprintln!(
            "robot-sim: {count} scenes, state in {}, {} plans on record",
            args.state.display(),
            executor.list().len()
        );
        let stop = async {
            let ctrl_c = tokio::signal::ctrl_c();
            #[cfg(unix)]
            {
                let mut term =
                    tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                        .expect("can watch SIGTERM");
                tokio::select! { _ = ctrl_c => {}, _ = term.recv() => {} }
            }
            #[cfg(not(unix))]
            {
                let _ = ctrl_c.await;
            }
        };
        server::serve(listener, executor.clone(), &args.token, stop).await?;
        executor.shutdown();
        let _ = worker.join();
        anyhow::Ok(())
    })
}

#[derive(Args)]
pub struct ApproveArgs {
    /// Scene folder the plan was made for.
    scene: PathBuf,
    /// The plan (PLAN.json).
    plan: PathBuf,
    /// The approving operator's name.
    #[arg(long)]
    operator: String,
    /// Where the envelope goes (default: PLAN.approved.json beside the plan).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The approved-plan envelope for a checked plan, approved now by `operator`.
fn approve_envelope(
    scene_dir: &std::path::Path,
    plan: &std::path::Path,
    operator: &str,
) -> Result<Envelope> {
    let scene = cairn_core::scene::format::load(scene_dir)?;
    let plan = cairn_core::plan::load(plan, &scene)?;
    let folder = scene_dir
        .canonicalize()
        .unwrap_or_else(|_| scene_dir.to_path_buf());
    let folder = folder.file_name().map(|n| n.to_string_lossy().into_owned());
    if folder.as_deref() != Some(folder_name(&plan.scene).as_str()) {
        bail!(
            "the plan is for scene `{}`, not {}",
            plan.scene,
            scene_dir.display()
        );
    }
    let operator = operator.trim();
    if operator.is_empty() {
        bail!("--operator must name the approving operator");
    }
    let identity = SceneIdentity {
        name: plan.scene.clone(),
        sha256: scene_sha256(scene_dir)?,
    };
    Ok(Envelope::new(
        &plan,
        identity,
        operator,
        &chrono::Utc::now().to_rfc3339(),
    ))
}

pub fn approve(args: &ApproveArgs) -> Result<()> {
    let envelope = approve_envelope(&args.scene, &args.plan, &args.operator)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .plan
            .file_stem()
            .map_or("PLAN".into(), |s| s.to_string_lossy().into_owned());
        args.plan.with_file_name(format!("{stem}.approved.json"))
    });
    cairn_core::io::write_atomic(&out, envelope.to_json().as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("{}", out.display());
    Ok(())
}

pub fn send(args: &SendArgs) -> Result<()> {
    let envelope = approve_envelope(&args.scene, &args.plan, &args.operator)?;
    let outbox = args.outbox.clone().unwrap_or_else(client::default_outbox);
    let link = args.link.link();
    let key = client::enqueue(&outbox, &link, &envelope)
        .with_context(|| format!("cannot write to the outbox {}", outbox.display()))?;
    let deliveries = client::flush(&outbox, &link)
        .with_context(|| format!("cannot read the outbox {}", outbox.display()))?;
    let mine = deliveries.iter().find(|d| d.key() == key);
    for d in &deliveries {
        match d {
            Delivery::Sent { key: k, id, status } if *k != key => {
                eprintln!("sent an earlier plan from the outbox: {id} ({status})")
            }
            Delivery::Refused { key: k, error } if *k != key => {
                eprintln!("an earlier plan in the outbox was refused: {error}")
            }
            _ => {}
        }
    }
    match mine {
        Some(Delivery::Sent { id, status, .. }) => {
            if args.json {
                println!("{}", json!({"id": id, "status": status, "key": key}));
            } else {
                println!("sent: plan {id}, {status}");
            }
            Ok(())
        }
        Some(Delivery::Refused { error, .. }) => bail!("{error}"),
        Some(Delivery::Waiting { error, .. }) => {
            if args.json {
                println!(
                    "{}",
                    json!({"id": null, "status": "queued", "key": key, "outbox": outbox})
                );
            }
            bail!(
                "{error}; the plan waits in the outbox {} and goes out with the next send",
                outbox.display()
            )
        }
        None => bail!("the plan was not found in the outbox {}", outbox.display()),
    }
}

fn print_status(body: &serde_json::Value, json: bool) {
    if json {
        println!("{body}");
        return;
    }
    println!(
        "plan {}: {}, {} of {} steps{}",
        body["id"].as_str().unwrap_or("?"),
        body["status"].as_str().unwrap_or("?"),
        body["steps_done"],
        body["steps"],
        body["message"]
            .as_str()
            .map(|m| format!(" ({m})"))
            .unwrap_or_default()
    );
}

pub fn status(args: &StatusArgs) -> Result<()> {
    let link = args.link.link();
    let mut seen = None;
    loop {
        let answer = client::status(&link, &args.id)?;
        let state = answer.body["status"].as_str().unwrap_or("").to_string();
        let done = !matches!(state.as_str(), "accepted" | "running");
        if !args.wait || done {
            print_status(&answer.body, args.json);
            return Ok(());
        }
        let now = (state.clone(), answer.body["steps_done"].as_u64());
        if seen.as_ref() != Some(&now) && !args.json {
            print_status(&answer.body, false);
        }
        seen = Some(now);
        std::thread::sleep(Duration::from_millis(250));
    }
}

pub fn abort(args: &StatusArgs) -> Result<()> {
    let answer = client::abort(&args.link.link(), &args.id)?;
    print_status(&answer.body, args.json);
    Ok(())
}

/// 1,000 submissions from 8 clients against a robot-sim of its own on loopback: throughput,
/// latency percentiles, and the check that none was lost or duplicated.
pub fn bench_robot(args: &BenchRobotArgs) -> Result<()> {
    let known = known_scenes(std::slice::from_ref(&args.scene))?;
    let Some(first) = known.first().and_then(|k| k.scene.objects.first()) else {
        bail!("{}: the scene has no objects", args.scene.display());
    };
    let plan = cairn_core::plan::Plan {
        scene: args.scene.display().to_string(),
        task: cairn_core::plan::Task::Extract { target: first.id },
        planner: "bench".into(),
        steps: vec![cairn_core::plan::Step::new(
            cairn_core::plan::Action::Extract,
            first.id,
            cairn_core::plan::Arm::Right,
        )],
    };
    let identity = SceneIdentity {
        name: plan.scene.clone(),
        sha256: known[0].sha256.clone(),
    };
    let state = tempfile::tempdir()?;
    // The executor runs the plans while they come in, so submissions compete with execution
    // for the state folder as at a busy cell.
    let executor = Executor::open(
        state.path(),
        known,
        Timing {
            time_scale: args.time_scale,
            ..Timing::default()
        },
        SimulateOptions::default(),
    )?;
    let worker = executor.start();
    let token = uuid::Uuid::new_v4().to_string();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let listener = runtime.block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))?;
    let addr = listener.local_addr()?;
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let serving = runtime.spawn(server::serve(listener, executor.clone(), &token, async {
        let _ = stop_rx.await;
    }));
    let link = Link::new(&format!("http://{addr}"), &token);
    let bar = crate::progress::bar(args.submissions as u64, "submissions");
    let started = Instant::now();
    let submitted = across_clients(args.clients, args.submissions, |i| {
        let envelope = Envelope::new(
            &plan,
            identity.clone(),
            &format!("bench {i}"),
            &chrono::Utc::now().to_rfc3339(),
        );
        let t = Instant::now();
        let answer = client::submit(&link, &format!("bench-{i}"), envelope.to_json().as_bytes());
        bar.inc(1);
        answer.map(|a| (t.elapsed(), a.body["id"].as_str().unwrap_or("").to_string()))
    });
    let wall = started.elapsed();
    bar.finish_and_clear();
    let mut latencies = Vec::new();
    let mut ids = std::collections::BTreeSet::new();
    for r in submitted {
        let (t, id) = r?;
        latencies.push(t);
        ids.insert(id);
    }
    // Every submission again, under its key: each must map to the plan it made.
    let replayed = (0..args.submissions.min(100))
        .filter(|i| {
            let envelope = Envelope::new(
                &plan,
                identity.clone(),
                &format!("bench {i}"),
                "2026-01-01T00:00:00Z",
            );
            matches!(
                client::submit(&link, &format!("bench-{i}"), envelope.to_json().as_bytes()),
                Err(LinkError::Refused { status: 409, .. })
            )
        })
        .count();
    // The peer in the same run: as many status reads (no disk write) from as many clients.
    let id_list: Vec<&String> = ids.iter().collect();
    let read_start = Instant::now();
    let mut reads: Vec<Duration> = across_clients(args.clients, id_list.len(), |i| {
        let t = Instant::now();
        client::status(&link, id_list[i]).map(|_| t.elapsed())
    })
    .into_iter()
    .filter_map(Result::ok)
    .collect();
    let read_wall = read_start.elapsed();
    reads.sort();
    let read_p50 = percentile_ms(&reads, 0.5);
    let recorded = executor.list().len();
    // Completions: every plan run to its end, timed from the first submission.
    let completed = if args.time_scale == 0.0 {
        let bar = crate::progress::bar(ids.len() as u64, "plans run");
        loop {
            // Counts, not a copy of every record: the poll must not slow what it measures.
            let health = executor.health();
            let done = health.plans - health.accepted - health.running;
            bar.set_position(done as u64);
            if done >= recorded {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        bar.finish_and_clear();
        Some(started.elapsed())
    } else {
        None
    };
    let outcomes = executor.list();
    let succeeded = outcomes
        .iter()
        .filter(|r| r.status == cairn_core::robot::executor::PlanStatus::Succeeded)
        .count();
    let _ = stop_tx.send(());
    runtime.block_on(serving)??;
    executor.shutdown();
    let _ = worker.join();
    latencies.sort();
    let pct = |p: f64| percentile_ms(&latencies, p);
    let lost = args.submissions.saturating_sub(recorded);
    let duplicated = recorded.saturating_sub(ids.len()) + latencies.len().saturating_sub(ids.len());
    let report = json!({
        "submissions": args.submissions,
        "clients": args.clients,
        "answered": latencies.len(),
        "distinct_ids": ids.len(),
        "recorded": recorded,
        "lost": lost,
        "duplicated": duplicated,
        "replays_refused_as_reused": replayed,
        "seconds": wall.as_secs_f64(),
        "per_second": latencies.len() as f64 / wall.as_secs_f64(),
        "latency_ms": {"p50": pct(0.5), "p95": pct(0.95), "p99": pct(0.99), "max": pct(1.0)},
        "status_reads": {
            "count": reads.len(),
            "per_second": reads.len() as f64 / read_wall.as_secs_f64(),
            "p50_ms": read_p50,
        },
        "submit_to_read_p50": pct(0.5) / read_p50.max(1e-9),
        "time_scale": args.time_scale,
        "completed": completed.map(|_| outcomes.iter().filter(|r| r.status.is_final()).count()),
        "succeeded": succeeded,
        "completion_seconds": completed.map(|t| t.as_secs_f64()),
        "completions_per_second": completed.map(|t| recorded as f64 / t.as_secs_f64()),
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{} submissions from {} clients in {:.2} s: {:.0} per second; latency p50 {:.1} ms, p95 {:.1} ms, p99 {:.1} ms, max {:.1} ms; {} recorded, {} lost, {} duplicated",
            args.submissions,
            args.clients,
            wall.as_secs_f64(),
            report["per_second"].as_f64().unwrap_or(0.0),
            pct(0.5),
            pct(0.95),
            pct(0.99),
            pct(1.0),
            recorded,
            lost,
            duplicated
        );
        println!(
            "peer, same run: {} status reads at {:.0} per second, p50 {:.1} ms; a submission's p50 is {:.1}x a read's (the fsync before the answer)",
            reads.len(),
            reads.len() as f64 / read_wall.as_secs_f64(),
            read_p50,
            pct(0.5) / read_p50.max(1e-9)
        );
        if let Some(t) = completed {
            println!(
                "execution, same run: {recorded} plans run to their end in {:.2} s from the first submission, {:.0} per second; {succeeded} succeeded",
                t.as_secs_f64(),
                recorded as f64 / t.as_secs_f64()
            );
        }
    }
    if lost > 0 || duplicated > 0 {
        bail!("{lost} submissions lost, {duplicated} duplicated");
    }
    Ok(())
}

/// Runs `work(0..count)` split over `clients` threads, each taking a contiguous share; the
/// results come back in index order.
fn across_clients<T: Send>(
    clients: usize,
    count: usize,
    work: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let share = count.div_ceil(clients.max(1));
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..clients.max(1))
            .map(|c| {
                let work = &work;
                s.spawn(move || {
                    ((c * share)..((c + 1) * share).min(count))
                        .map(work)
                        .collect::<Vec<T>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a client thread"))
            .collect()
    })
}

/// The `p`-quantile of sorted durations, in milliseconds (0 when there are none).
fn percentile_ms(sorted: &[Duration], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted.get(i).map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}
