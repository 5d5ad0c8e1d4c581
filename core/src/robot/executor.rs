//! The reference robot executor: it accepts approved plans once (by idempotency key), runs them
//! one at a time in the physics twin with a robot's per-step timing, stops a plan when an object
//! falls, and keeps every plan's record on disk so that a restart loses nothing and re-runs no
//! finished step.
//!
//! The state folder holds one JSON file per plan (`plans/ID.json`), rewritten atomically on every
//! change and before the submitter is answered. On start, plans that were running are marked
//! `interrupted` (the cell's state after a crash is unknown, so a person must look before anything
//! moves again) and accepted ones are queued again in submission order.
//!
//! Two locks: the state lock guards the records in memory and is never held across disk I/O, so
//! status reads never wait for a write; the write lock orders the changes, each of which is
//! decided, written to disk, and only then shown in memory. A change whose write fails is not
//! shown: memory never claims what the disk does not hold.

use std::collections::{HashMap, VecDeque};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::envelope::{Envelope, EnvelopeError, canonical_json, sha256};
use crate::plan::simulate::{Rehearsal, SimulateOptions};
use crate::plan::{Action, Plan};
use crate::scene::{ObjectId, Scene};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlanStatus {
    Accepted,
    Running,
    Succeeded,
    Failed,
    Aborted,
    Interrupted,
}

impl PlanStatus {
    pub fn is_final(self) -> bool {
        !matches!(self, PlanStatus::Accepted | PlanStatus::Running)
    }

    pub fn name(self) -> &'static str {
        match self {
            PlanStatus::Accepted => "accepted",
            PlanStatus::Running => "running",
            PlanStatus::Succeeded => "succeeded",
            PlanStatus::Failed => "failed",
            PlanStatus::Aborted => "aborted",
            PlanStatus::Interrupted => "interrupted",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Moved {
    pub object: ObjectId,
    pub mm: f64,
}

/// One finished step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepProgress {
    pub index: usize,
    pub action: String,
    pub object: ObjectId,
    pub arm: String,
    /// Nothing else moved.
    pub ok: bool,
    /// Other objects that moved more than 5 mm.
    pub moved: Vec<Moved>,
    pub started_at: String,
    pub finished_at: String,
}

/// Everything the executor knows about one submitted plan; also its file in the state folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    pub id: String,
    /// Submission order.
    pub seq: u64,
    pub idempotency_key: String,
    /// SHA-256 of the envelope's canonical JSON: a replay under the same key must match it.
    pub envelope_sha256: String,
    pub envelope: Envelope,
    pub status: PlanStatus,
    pub steps: usize,
    pub steps_done: usize,
    pub progress: Vec<StepProgress>,
    pub message: Option<String>,
    pub abort_requested: bool,
    pub submitted_at: String,
    pub updated_at: String,
}

/// How long each action takes on the robot, seconds, before `time_scale`.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    pub extract: f64,
    pub hold: f64,
    pub release: f64,
    pub carry: f64,
    pub place: f64,
    pub push: f64,
    /// Multiplies every duration: 1 is a real cell's pace, 0 runs as fast as the twin computes.
    pub time_scale: f64,
}

impl Default for Timing {
    fn default() -> Self {
        // A UR-class arm: approach, grasp, withdraw about 4 s; regrasps and releases 1-2 s.
        Self {
            extract: 4.0,
            hold: 1.5,
            release: 1.0,
            carry: 5.0,
            place: 3.0,
            push: 3.0,
            time_scale: 1.0,
        }
    }
}

impl Timing {
    fn of(&self, action: Action) -> Duration {
        let s = match action {
            Action::Extract => self.extract,
            Action::Hold => self.hold,
            Action::Release => self.release,
            Action::Move => self.carry,
            Action::Place => self.place,
            Action::Push | Action::Topple => self.push,
        };
        // try_from: a NaN or an overflowing product is no duration to wait, not a panic.
        Duration::try_from_secs_f64((s * self.time_scale).max(0.0)).unwrap_or(Duration::ZERO)
    }
}

/// A scene the cell knows, by content hash.
pub struct KnownScene {
    pub name: String,
    pub sha256: String,
    pub scene: Arc<Scene>,
}

/// Where plan records go. The state folder on disk in a cell; the fault-injection tests put a
/// writer in its place that fails (disk full, read-only folder) or panics on command.
pub trait RecordWriter: Send + Sync {
    fn write(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()>;
}

/// Atomic writes into the state folder, synced before they count as done.
pub struct AtomicFiles;

impl RecordWriter for AtomicFiles {
    fn write(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        crate::io::write_atomic(path, bytes)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    #[error(transparent)]
    Envelope(#[from] EnvelopeError),
    #[error("idempotency key already used for a different submission (plan {existing_id})")]
    KeyReused { existing_id: String },
    #[error("cannot record the plan: {0}")]
    Store(std::io::Error),
}

#[derive(Debug, thiserror::Error)]
pub enum AbortError {
    #[error("no plan {0}")]
    NotFound(String),
    #[error("plan {id} has already {}", .status.name())]
    Finished { id: String, status: PlanStatus },
    /// The abort is not on disk, so it did not happen: the plan goes on as before.
    #[error("cannot record the abort of plan {id}: {source}")]
    Store {
        id: String,
        #[source]
        source: std::io::Error,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("cannot use state folder {}: {source}", .dir.display())]
    Dir {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {message}", .path.display())]
    Record { path: PathBuf, message: String },
}

/// A new submission, or the earlier one a retry maps to.
#[derive(Debug)]
pub enum Submitted {
    Created(PlanRecord),
    Replayed(PlanRecord),
}

/// What the executor reports about itself (the API's health document).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Health {
    pub plans: usize,
    pub accepted: usize,
    pub running: usize,
    /// Times the worker thread failed (panicked) and was started again.
    pub worker_restarts: u64,
    /// What the last failure of the worker was.
    pub last_fault: Option<String>,
    /// The last write of a record that failed, while no later write has succeeded.
    pub storage_error: Option<String>,
}

impl Health {
    /// Whether the cell can be trusted with new plans: no write is failing. A worker restart
    /// alone leaves it `ok`, since the worker was started again and the fault is reported.
    pub fn is_ok(&self) -> bool {
        self.storage_error.is_none()
    }
}

struct State {
    plans: HashMap<String, PlanRecord>,
    by_key: HashMap<String, String>,
    queue: VecDeque<String>,
    next_seq: u64,
    shutdown: bool,
    /// The plan the worker is on, so that a fault can be put on its record.
    current: Option<String>,
    worker_restarts: u64,
    last_fault: Option<String>,
    storage_error: Option<String>,
}

impl State {
    /// What a submission under `key` maps to when the key is already taken: the plan it made
    /// (same envelope), or a refusal (another envelope).
    fn earlier(&self, key: &str, envelope_sha256: &str) -> Option<Result<Submitted, SubmitError>> {
        let id = self.by_key.get(key)?;
        let existing = &self.plans[id];
        Some(if existing.envelope_sha256 == envelope_sha256 {
            Ok(Submitted::Replayed(existing.clone()))
        } else {
            Err(SubmitError::KeyReused {
                existing_id: id.clone(),
            })
        })
    }
}

struct Shared {
    state: Mutex<State>,
    /// Held from deciding a change until it is on disk and in memory; never by a reader.
    writes: Mutex<()>,
    wake: Condvar,
    dir: PathBuf,
    writer: Box<dyn RecordWriter>,
    scenes: Vec<KnownScene>,
    timing: Timing,
    sim: SimulateOptions,
}

/// The executor; clones share it.
#[derive(Clone)]
pub struct Executor {
    shared: Arc<Shared>,
}

fn now() -> String {
    chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Millis, true)
}

/// The last component of a scene path as a plan names it (`scenes/default/` is `default`).
pub fn folder_name(scene: &str) -> String {
    Path::new(scene)
        .file_name()
        .map_or_else(|| scene.to_string(), |n| n.to_string_lossy().into_owned())
}

fn plans_dir(dir: &Path) -> PathBuf {
    dir.join("plans")
}

/// A panic's message, as far as it has one.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

fn read_records(dir: &Path) -> Result<Vec<PlanRecord>, OpenError> {
    let dir_error = |source| OpenError::Dir {
        dir: dir.to_path_buf(),
        source,
    };
    let mut records = Vec::new();
    for entry in std::fs::read_dir(plans_dir(dir)).map_err(dir_error)? {
        let path = entry.map_err(dir_error)?.path();
        if path.extension().is_none_or(|e| e != "json") {
            continue; // temporaries of an interrupted write
        }
        let record_error = |message: String| OpenError::Record {
            path: path.clone(),
            message,
        };
        let text = std::fs::read(&path).map_err(|e| record_error(e.to_string()))?;
        let record: PlanRecord =
            serde_json::from_slice(&text).map_err(|e| record_error(e.to_string()))?;
        records.push(record);
    }
    records.sort_by_key(|r| r.seq);
    Ok(records)
}

impl Executor {
    /// Opens (or creates) the state folder and recovers its plans; `start` begins executing.
    pub fn open(
        dir: &Path,
        scenes: Vec<KnownScene>,
        timing: Timing,
        sim: SimulateOptions,
    ) -> Result<Executor, OpenError> {
        Self::open_with_writer(dir, scenes, timing, sim, Box::new(AtomicFiles))
    }

    /// `open`, with records written through `writer`.
    pub fn open_with_writer(
        dir: &Path,
        scenes: Vec<KnownScene>,
        timing: Timing,
        sim: SimulateOptions,
        writer: Box<dyn RecordWriter>,
    ) -> Result<Executor, OpenError> {
        std::fs::create_dir_all(plans_dir(dir)).map_err(|source| OpenError::Dir {
            dir: dir.to_path_buf(),
            source,
        })?;
        let records = read_records(dir)?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                plans: HashMap::new(),
                by_key: HashMap::new(),
                queue: VecDeque::new(),
                next_seq: records.last().map_or(0, |r| r.seq + 1),
                shutdown: false,
                current: None,
                worker_restarts: 0,
                last_fault: None,
                storage_error: None,
            }),
            writes: Mutex::new(()),
            wake: Condvar::new(),
            dir: dir.to_path_buf(),
            writer,
            scenes,
            timing,
            sim,
        });
        // Recovered changes are written before the records are shown (persist takes the
        // state lock itself).
        let mut records = records;
        for r in &mut records {
            if r.status == PlanStatus::Running {
                r.status = PlanStatus::Interrupted;
                r.message = Some(format!(
                    "the executor stopped during step {} of {}; steps 1 to {} were done; check the cell before planning again",
                    r.steps_done + 1,
                    r.steps,
                    r.steps_done
                ));
                r.updated_at = now();
                shared.persist(r).map_err(|e| OpenError::Record {
                    path: plans_dir(dir).join(format!("{}.json", r.id)),
                    message: e.to_string(),
                })?;
            }
        }
        let mut state = shared.lock();
        for r in records {
            if r.status == PlanStatus::Accepted {
                state.queue.push_back(r.id.clone());
            }
            state.by_key.insert(r.idempotency_key.clone(), r.id.clone());
            state.plans.insert(r.id.clone(), r);
        }
        drop(state);
        Ok(Executor { shared })
    }

    /// Starts the thread that executes queued plans, one at a time. A panic during a plan fails
    /// that plan (recorded as such), is counted in `health`, and the worker goes on with the
    /// next plan.
    pub fn start(&self) -> std::thread::JoinHandle<()> {
        let me = self.clone();
        std::thread::Builder::new()
            .name("executor".into())
            .spawn(move || {
                while let Err(panic) = std::panic::catch_unwind(AssertUnwindSafe(|| me.work())) {
                    let message = panic_message(panic.as_ref());
                    // Recording the fault writes to disk too, and may fail the same way.
                    if std::panic::catch_unwind(AssertUnwindSafe(|| me.fault(&message))).is_err() {
                        tracing::error!("cannot record the worker's failure: {message}");
                    }
                }
            })
            .expect("can spawn the executor thread")
    }

    /// Stops the executor thread after its current step (recorded); the running plan stays
    /// `running` on disk and is reported interrupted on the next start.
    pub fn shutdown(&self) {
        self.shared.lock().shutdown = true;
        self.shared.wake.notify_all();
    }

    /// Checks and records a submission; the same key and body again returns the first record.
    pub fn submit(&self, key: &str, body: &[u8]) -> Result<Submitted, SubmitError> {
        let envelope = Envelope::parse(body)?;
        let envelope_sha256 = sha256(
            canonical_json(&serde_json::to_value(&envelope).expect("envelope to JSON")).as_bytes(),
        );
        if let Some(earlier) = self.shared.lock().earlier(key, &envelope_sha256) {
            return earlier;
        }
        let (plan, _) = self.check(&envelope)?;
        let _writing = self.shared.write_lock();
        // Another request with the key may have won while the plan was checked.
        let seq = {
            let state = self.shared.lock();
            if let Some(earlier) = state.earlier(key, &envelope_sha256) {
                return earlier;
            }
            state.next_seq
        };
        let t = now();
        let record = PlanRecord {
            id: uuid::Uuid::new_v4().to_string(),
            seq,
            idempotency_key: key.to_string(),
            envelope_sha256,
            envelope,
            status: PlanStatus::Accepted,
            steps: plan.steps.len(),
            steps_done: 0,
            progress: Vec::new(),
            message: None,
            abort_requested: false,
            submitted_at: t.clone(),
            updated_at: t,
        };
        // On disk before anyone hears of it.
        self.shared.persist(&record).map_err(SubmitError::Store)?;
        let mut state = self.shared.lock();
        state.next_seq += 1;
        state.by_key.insert(key.to_string(), record.id.clone());
        state.plans.insert(record.id.clone(), record.clone());
        state.queue.push_back(record.id.clone());
        drop(state);
        self.shared.wake.notify_all();
        Ok(Submitted::Created(record))
    }

    /// The plan the envelope carries, checked against the scene it names.
    fn check(&self, envelope: &Envelope) -> Result<(Plan, &KnownScene), EnvelopeError> {
        let scenes = &self.shared.scenes;
        let known = scenes
            .iter()
            .find(|s| s.sha256 == envelope.scene.sha256)
            .or_else(|| {
                // Plans name scenes by the path they were planned from; the cell by folder name.
                let name = folder_name(&envelope.scene.name);
                scenes.iter().find(|s| s.name == name)
            })
            .ok_or_else(|| EnvelopeError::UnknownScene {
                name: envelope.scene.name.clone(),
                sha256: envelope.scene.sha256.clone(),
            })?;
        let plan = envelope.check_against(&known.scene, &known.sha256)?;
        if folder_name(&plan.scene) != known.name {
            return Err(EnvelopeError::SceneNameMismatch {
                plan: plan.scene.clone(),
                envelope: format!("{} (the scene with that content here)", known.name),
            });
        }
        Ok((plan, known))
    }

    pub fn get(&self, id: &str) -> Option<PlanRecord> {
        self.shared.lock().plans.get(id).cloned()
    }

    /// Every plan, in submission order.
    pub fn list(&self) -> Vec<PlanRecord> {
        let mut all: Vec<PlanRecord> = self.shared.lock().plans.values().cloned().collect();
        all.sort_by_key(|r| r.seq);
        all
    }

    /// Counts and faults, without copying any record.
    pub fn health(&self) -> Health {
        let state = self.shared.lock();
        let count = |s: PlanStatus| state.plans.values().filter(|p| p.status == s).count();
        Health {
            plans: state.plans.len(),
            accepted: count(PlanStatus::Accepted),
            running: count(PlanStatus::Running),
            worker_restarts: state.worker_restarts,
            last_fault: state.last_fault.clone(),
            storage_error: state.storage_error.clone(),
        }
    }

    /// Aborts a plan: at once if it has not started, after the current step if it is running.
    /// The abort counts only once it is on disk (a lost abort could let the plan run after a
    /// crash); when that write fails nothing changes and the caller hears why.
    pub fn abort(&self, id: &str) -> Result<PlanRecord, AbortError> {
        let _writing = self.shared.write_lock();
        let mut record = self
            .get(id)
            .ok_or_else(|| AbortError::NotFound(id.to_string()))?;
        if record.status.is_final() {
            return Err(AbortError::Finished {
                id: id.to_string(),
                status: record.status,
            });
        }
        record.abort_requested = true;
        if record.status == PlanStatus::Accepted {
            record.status = PlanStatus::Aborted;
            record.message = Some("aborted before it started".into());
        }
        record.updated_at = now();
        self.shared
            .persist(&record)
            .map_err(|source| AbortError::Store {
                id: id.to_string(),
                source,
            })?;
        let mut state = self.shared.lock();
        state.plans.insert(id.to_string(), record.clone());
        state.queue.retain(|q| q != id);
        drop(state);
        self.shared.wake.notify_all();
        Ok(record)
    }

    fn work(&self) {
        loop {
            let id = {
                let mut state = self.shared.lock();
                loop {
                    if state.shutdown {
                        return;
                    }
                    if let Some(id) = state.queue.pop_front() {
                        state.current = Some(id.clone());
                        break id;
                    }
                    state = self
                        .shared
                        .wake
                        .wait(state)
                        .unwrap_or_else(PoisonError::into_inner);
                }
            };
            self.run(&id);
            self.shared.lock().current = None;
        }
    }

    /// After a panic of the worker: the plan it was on fails (it may have stopped mid-step, so
    /// a person must look), and the fault is counted for `health`.
    fn fault(&self, message: &str) {
        tracing::error!("the executor's worker failed and starts again: {message}");
        let current = {
            let mut state = self.shared.lock();
            state.worker_restarts += 1;
            state.last_fault = Some(message.to_string());
            state.current.take()
        };
        if let Some(id) = current {
            self.update_if(
                &id,
                |r| !r.status.is_final(),
                |r| {
                    r.status = PlanStatus::Failed;
                    r.message = Some(format!(
                        "the executor failed during step {} of {} ({message}); check the cell before planning again",
                        r.steps_done + 1,
                        r.steps
                    ));
                },
            );
        }
    }

    /// Changes a plan's record on disk, then in memory; true when the disk took it.
    fn update(&self, id: &str, change: impl FnOnce(&mut PlanRecord)) -> bool {
        self.update_if(id, |_| true, change)
    }

    /// `update` when the record as it now is `applies`, decided under the write lock so that no
    /// other change (an abort) comes between the look and the write; false when it did not
    /// apply.
    ///
    /// When the write fails the plan cannot go on unrecorded: its record in memory is marked
    /// failed (on disk it stays as last written, and a restart reports it interrupted if it
    /// was running), and `health` reports the storage error until a write succeeds.
    fn update_if(
        &self,
        id: &str,
        applies: impl FnOnce(&PlanRecord) -> bool,
        change: impl FnOnce(&mut PlanRecord),
    ) -> bool {
        let _writing = self.shared.write_lock();
        let Some(mut record) = self.get(id) else {
            return false;
        };
        if !applies(&record) {
            return false;
        }
        change(&mut record);
        record.updated_at = now();
        let written = self.shared.persist(&record);
        if let Err(e) = &written {
            tracing::error!("cannot record plan {id}: {e}");
            record.status = PlanStatus::Failed;
            record.message = Some(format!(
                "stopped: the state folder refused the plan's record ({e}); check the cell and the disk"
            ));
        }
        self.shared.lock().plans.insert(id.to_string(), record);
        written.is_ok()
    }

    fn run(&self, id: &str) {
        // A plan aborted between leaving the queue and this point is not started.
        if !self.update_if(
            id,
            |r| r.status == PlanStatus::Accepted,
            |r| r.status = PlanStatus::Running,
        ) {
            return;
        }
        let Some(record) = self.get(id) else {
            return;
        };
        let checked = self.check(&record.envelope);
        let (plan, known) = match checked {
            Ok(x) => x,
            Err(e) => {
                self.update(id, |r| {
                    r.status = PlanStatus::Failed;
                    r.message = Some(format!("refused at start: {e}"));
                });
                return;
            }
        };
        let scene = Arc::clone(&known.scene);
        let opts = self.shared.sim.clone();
        let mut rehearsal = match Rehearsal::new(&scene, &plan, &opts) {
            Ok(r) => r,
            Err(e) => {
                self.update(id, |r| {
                    r.status = PlanStatus::Failed;
                    r.message = Some(format!("cannot run in the physics twin: {e}"));
                });
                return;
            }
        };
        for (index, step) in plan.steps.iter().enumerate() {
            if self.stop_requested(id) {
                return self.stopped(id, index);
            }
            let started = Instant::now();
            let started_at = now();
            let report = match rehearsal.step() {
                Some(Ok(r)) => r.clone(),
                Some(Err(e)) => {
                    self.update(id, |r| {
                        r.status = PlanStatus::Failed;
                        r.message = Some(format!("step {}: {e}", index + 1));
                    });
                    return;
                }
                None => break,
            };
            // The robot's pace: the step lasts as long as the arm would take.
            // An abort during the wait still lets the arm finish the motion it is in.
            let _finished_in_time =
                self.wait_or_stop(id, self.shared.timing.of(step.action), started);
            let progress = StepProgress {
                index,
                action: step.action.name().into(),
                object: step.object,
                arm: step.arm.to_string(),
                ok: report.ok,
                moved: report
                    .moved
                    .iter()
                    .map(|(o, d)| Moved {
                        object: *o,
                        mm: (d * 1000.0 * 10.0).round() / 10.0,
                    })
                    .collect(),
                started_at,
                finished_at: now(),
            };
            let fell: Vec<String> = progress
                .moved
                .iter()
                .map(|m| format!("object {} moved {:.0} mm", m.object, m.mm))
                .collect();
            // The step and, when something fell, the stop go to disk as one write.
            let recorded = self.update(id, |r| {
                r.progress.push(progress);
                r.steps_done = index + 1;
                if !fell.is_empty() {
                    r.status = PlanStatus::Failed;
                    r.message = Some(format!(
                        "stopped after step {}: {} (an object fell, paper 000 Algorithm 1)",
                        index + 1,
                        fell.join(", ")
                    ));
                }
            });
            if !recorded || !fell.is_empty() {
                return;
            }
        }
        if self.stop_requested(id) && rehearsal.done() < plan.steps.len() {
            return self.stopped(id, rehearsal.done());
        }
        let report = rehearsal.finish();
        self.update(id, |r| {
            if report.success {
                r.status = PlanStatus::Succeeded;
                r.message = None;
            } else {
                r.status = PlanStatus::Failed;
                r.message = Some(format!(
                    "every step ran but the task is not done: objects {:?} remain",
                    report.remaining
                ));
            }
        });
    }

    fn stop_requested(&self, id: &str) -> bool {
        let state = self.shared.lock();
        state.shutdown || state.plans.get(id).is_some_and(|r| r.abort_requested)
    }

    /// After an abort (or a shutdown) between steps.
    fn stopped(&self, id: &str, done: usize) {
        if self.shared.lock().shutdown {
            return; // stays `running` on disk: the next start reports it interrupted
        }
        self.update(id, |r| {
            r.status = PlanStatus::Aborted;
            r.message = Some(format!("aborted after {done} of {} steps", r.steps));
        });
    }

    /// Waits until `since + length`; false when an abort or shutdown came first.
    fn wait_or_stop(&self, id: &str, length: Duration, since: Instant) -> bool {
        let mut state = self.shared.lock();
        loop {
            if state.shutdown || state.plans.get(id).is_some_and(|r| r.abort_requested) {
                return false;
            }
            let left = length.saturating_sub(since.elapsed());
            if left.is_zero() {
                return true;
            }
            state = self
                .shared
                .wake
                .wait_timeout(state, left)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

impl Shared {
    /// The records in memory. A panic elsewhere cannot leave them half-changed (every change
    /// replaces a whole record), so a poisoned lock is taken as it is.
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn write_lock(&self) -> MutexGuard<'_, ()> {
        self.writes.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Writes a record; called with the write lock held and the state lock free. Keeps
    /// `storage_error` current for `health`.
    fn persist(&self, record: &PlanRecord) -> std::io::Result<()> {
        let path = plans_dir(&self.dir).join(format!("{}.json", record.id));
        let text = serde_json::to_vec_pretty(record).expect("a record serialises");
        let written = self.writer.write(&path, &text);
        self.lock().storage_error = written.as_ref().err().map(|e| e.to_string());
        written
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{Arm, Step, Task};
    use crate::robot::envelope::SceneIdentity;

    fn cell(dir: &Path, time_scale: f64) -> Executor {
        cell_writing(dir, time_scale, Box::new(AtomicFiles))
    }

    fn cell_writing(dir: &Path, time_scale: f64, writer: Box<dyn RecordWriter>) -> Executor {
        let scene = Arc::new(crate::testing::column(64, 48));
        Executor::open_with_writer(
            dir,
            vec![KnownScene {
                name: "column".into(),
                sha256: "c0ffee".into(),
                scene,
            }],
            Timing {
                time_scale,
                ..Timing::default()
            },
            SimulateOptions::default(),
            writer,
        )
        .unwrap()
    }

    /// What the faulty disk does to the next writes.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Fault {
        None,
        /// ENOSPC on every write.
        Full,
        /// The folder went read-only.
        ReadOnly,
        /// Writes from this one on (counting from 1) fail as a full disk would.
        FullFrom(usize),
        /// This write (counting from 1) panics, as a bug in the write path would.
        PanicAt(usize),
    }

    /// Atomic files, but for the fault it is told to inject.
    #[derive(Clone)]
    struct FaultyDisk {
        fault: Arc<Mutex<Fault>>,
        writes: Arc<std::sync::atomic::AtomicUsize>,
    }

    impl FaultyDisk {
        fn new(fault: Fault) -> Self {
            FaultyDisk {
                fault: Arc::new(Mutex::new(fault)),
                writes: Default::default(),
            }
        }

        fn set(&self, fault: Fault) {
            *self.fault.lock().unwrap() = fault;
        }
    }

    impl RecordWriter for FaultyDisk {
        fn write(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
            use std::io::{Error, ErrorKind};
            let n = self
                .writes
                .fetch_add(1, std::sync::atomic::Ordering::SeqCst)
                + 1;
            let fault = *self.fault.lock().unwrap();
            match fault {
                Fault::Full => Err(Error::from(ErrorKind::StorageFull)),
                Fault::ReadOnly => Err(Error::from(ErrorKind::ReadOnlyFilesystem)),
                Fault::FullFrom(k) if n >= k => Err(Error::from(ErrorKind::StorageFull)),
                Fault::PanicAt(k) if n == k => panic!("injected fault in write {n}"),
                _ => crate::io::write_atomic(path, bytes),
            }
        }
    }

    fn files(dir: &Path) -> usize {
        std::fs::read_dir(plans_dir(dir))
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "json")
            })
            .count()
    }

    fn envelope(steps: &[(Action, ObjectId)]) -> Vec<u8> {
        let plan = Plan {
            scene: "column".into(),
            task: Task::Extract {
                target: steps.last().expect("a step").1,
            },
            planner: "test".into(),
            steps: steps
                .iter()
                .map(|(a, o)| Step::new(*a, *o, Arm::Right))
                .collect(),
        };
        let id = SceneIdentity {
            name: "column".into(),
            sha256: "c0ffee".into(),
        };
        Envelope::new(&plan, id, "Ada", "2026-12-12T10:00:00Z")
            .to_json()
            .into_bytes()
    }

    fn wait_final(ex: &Executor, id: &str) -> PlanRecord {
        for _ in 0..2000 {
            let r = ex.get(id).unwrap();
            if r.status.is_final() {
                return r;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        panic!("plan {id} never finished: {:?}", ex.get(id));
    }

    const TOP_DOWN: [(Action, ObjectId); 3] = [
        (Action::Extract, 3),
        (Action::Extract, 2),
        (Action::Extract, 1),
    ];

    #[test]
    fn a_safe_plan_runs_to_the_end_and_its_record_survives() {
        let dir = tempfile::tempdir().unwrap();
        let ex = cell(dir.path(), 0.0);
        ex.start();
        let Submitted::Created(r) = ex.submit("k1", &envelope(&TOP_DOWN)).unwrap() else {
            panic!("a new key creates a plan");
        };
        let done = wait_final(&ex, &r.id);
        assert_eq!(done.status, PlanStatus::Succeeded, "{:?}", done.message);
        assert_eq!((done.steps_done, done.steps), (3, 3));
        assert!(done.progress.iter().all(|p| p.ok));
        ex.shutdown();
        let again = cell(dir.path(), 0.0);
        assert_eq!(again.get(&r.id).unwrap(), done);
    }

    #[test]
    fn the_same_key_runs_once_and_a_different_body_under_it_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let ex = cell(dir.path(), 0.0);
        let body = envelope(&TOP_DOWN);
        let mut ids = std::collections::BTreeSet::new();
        for _ in 0..20 {
            match ex.submit("same", &body).unwrap() {
                Submitted::Created(r) | Submitted::Replayed(r) => ids.insert(r.id),
            };
        }
        assert_eq!(ids.len(), 1);
        assert_eq!(ex.list().len(), 1);
        let other = envelope(&[(Action::Extract, 3)]);
        assert!(matches!(
            ex.submit("same", &other),
            Err(SubmitError::KeyReused { .. })
        ));
    }

    #[test]
    fn pulling_the_bottom_box_stops_the_plan_when_the_column_falls() {
        let dir = tempfile::tempdir().unwrap();
        let ex = cell(dir.path(), 0.0);
        ex.start();
        let bottom_first = [
            (Action::Extract, 1),
            (Action::Extract, 2),
            (Action::Extract, 3),
        ];
        let Submitted::Created(r) = ex.submit("k", &envelope(&bottom_first)).unwrap() else {
            panic!()
        };
        let done = wait_final(&ex, &r.id);
        assert_eq!(done.status, PlanStatus::Failed);
        assert_eq!(done.steps_done, 1, "nothing runs after the fall");
        assert!(done.message.unwrap().contains("fell"));
    }

    #[test]
    fn unknown_objects_and_scenes_are_refused_before_anything_is_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let ex = cell(dir.path(), 0.0);
        let err = ex
            .submit("a", &envelope(&[(Action::Extract, 9)]))
            .unwrap_err();
        assert!(
            matches!(&err, SubmitError::Envelope(e) if e.code() == "invalid_plan"),
            "{err}"
        );
        let mut other: serde_json::Value = serde_json::from_slice(&envelope(&TOP_DOWN)).unwrap();
        other["scene"]["sha256"] = "beef".into();
        let err = ex.submit("b", other.to_string().as_bytes()).unwrap_err();
        assert!(
            matches!(&err, SubmitError::Envelope(e) if e.code() == "scene_hash_mismatch"),
            "{err}"
        );
        assert!(ex.list().is_empty());
        assert_eq!(std::fs::read_dir(plans_dir(dir.path())).unwrap().count(), 0);
    }

    #[test]
    fn an_abort_stops_a_running_plan_between_steps() {
        let dir = tempfile::tempdir().unwrap();
        // Each extraction takes 4 s at this pace: the abort lands during the first.
        let ex = cell(dir.path(), 1.0);
        ex.start();
        let Submitted::Created(r) = ex.submit("k", &envelope(&TOP_DOWN)).unwrap() else {
            panic!()
        };
        while ex.get(&r.id).unwrap().status != PlanStatus::Running {
            std::thread::sleep(Duration::from_millis(5));
        }
        ex.abort(&r.id).unwrap();
        let done = wait_final(&ex, &r.id);
        assert_eq!(done.status, PlanStatus::Aborted);
        assert!(done.steps_done <= 1, "{done:?}");
        assert!(matches!(ex.abort(&r.id), Err(AbortError::Finished { .. })));
    }

    #[test]
    fn a_restart_reports_the_running_plan_interrupted_and_runs_the_queued_one() {
        let dir = tempfile::tempdir().unwrap();
        let first = cell(dir.path(), 1.0);
        let worker = first.start();
        let Submitted::Created(running) = first.submit("a", &envelope(&TOP_DOWN)).unwrap() else {
            panic!()
        };
        let Submitted::Created(queued) = first.submit("b", &envelope(&TOP_DOWN[..1])).unwrap()
        else {
            panic!()
        };
        while first.get(&running.id).unwrap().status != PlanStatus::Running {
            std::thread::sleep(Duration::from_millis(5));
        }
        // The first executor stops after the step in progress, leaving the plan running on
        // disk, as a crash would (a killed process is tested end to end).
        first.shutdown();
        worker.join().unwrap();
        let second = cell(dir.path(), 0.0);
        let r = second.get(&running.id).unwrap();
        assert_eq!(r.status, PlanStatus::Interrupted);
        assert!(r.message.unwrap().contains("check the cell"));
        second.start();
        assert_eq!(
            wait_final(&second, &queued.id).status,
            PlanStatus::Succeeded
        );
        // The interrupted plan is not run again, and its key still maps to it.
        assert_eq!(
            second.get(&running.id).unwrap().status,
            PlanStatus::Interrupted
        );
        assert!(matches!(
            second.submit("a", &envelope(&TOP_DOWN)).unwrap(),
            Submitted::Replayed(p) if p.id == running.id
        ));
    }

    #[test]
    fn a_submission_the_disk_refuses_is_neither_queued_nor_shown_and_a_retry_goes_through() {
        let dir = tempfile::tempdir().unwrap();
        let disk = FaultyDisk::new(Fault::Full);
        let ex = cell_writing(dir.path(), 0.0, Box::new(disk.clone()));
        let body = envelope(&TOP_DOWN);
        let err = ex.submit("k", &body).unwrap_err();
        assert!(matches!(err, SubmitError::Store(_)), "{err}");
        assert!(
            ex.list().is_empty(),
            "nothing in memory that is not on disk"
        );
        assert_eq!(files(dir.path()), 0);
        let health = ex.health();
        assert!(
            !health.is_ok() && health.storage_error.is_some(),
            "{health:?}"
        );
        disk.set(Fault::ReadOnly);
        assert!(matches!(ex.submit("k", &body), Err(SubmitError::Store(_))));
        // The disk is back: the retry under the same key creates the plan once, and it runs.
        disk.set(Fault::None);
        ex.start();
        let Submitted::Created(r) = ex.submit("k", &body).unwrap() else {
            panic!("the refused submissions made nothing the key maps to");
        };
        assert!(ex.health().is_ok());
        assert_eq!(wait_final(&ex, &r.id).status, PlanStatus::Succeeded);
        assert_eq!(files(dir.path()), 1);
    }

    #[test]
    fn an_abort_the_disk_refuses_changes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let disk = FaultyDisk::new(Fault::None);
        let ex = cell_writing(dir.path(), 0.0, Box::new(disk.clone()));
        let Submitted::Created(r) = ex.submit("k", &envelope(&TOP_DOWN)).unwrap() else {
            panic!()
        };
        disk.set(Fault::ReadOnly);
        let err = ex.abort(&r.id).unwrap_err();
        assert!(matches!(err, AbortError::Store { .. }), "{err}");
        let now = ex.get(&r.id).unwrap();
        assert_eq!(
            (now.status, now.abort_requested),
            (PlanStatus::Accepted, false)
        );
        // Not aborted, so still queued: it runs once the disk is back.
        disk.set(Fault::None);
        ex.start();
        assert_eq!(wait_final(&ex, &r.id).status, PlanStatus::Succeeded);
        // And what memory said all along is what a restart reads.
        ex.shutdown();
        assert_eq!(cell(dir.path(), 0.0).get(&r.id), ex.get(&r.id));
    }

    #[test]
    fn a_step_the_disk_refuses_stops_the_plan_and_a_restart_calls_it_interrupted() {
        let dir = tempfile::tempdir().unwrap();
        // Write 1 is the submission, 2 the start, 3 the first step's record.
        let disk = FaultyDisk::new(Fault::FullFrom(3));
        let ex = cell_writing(dir.path(), 0.0, Box::new(disk.clone()));
        ex.start();
        let Submitted::Created(r) = ex.submit("k", &envelope(&TOP_DOWN)).unwrap() else {
            panic!()
        };
        let stopped = wait_final(&ex, &r.id);
        assert_eq!(stopped.status, PlanStatus::Failed);
        assert!(
            stopped.message.as_deref().unwrap().contains("refused"),
            "{stopped:?}"
        );
        assert_eq!(stopped.steps_done, 1, "the second step never ran");
        assert!(ex.health().storage_error.is_some());
        ex.shutdown();
        let again = cell(dir.path(), 0.0);
        again.start();
        let r = again.get(&r.id).unwrap();
        assert_eq!(r.status, PlanStatus::Interrupted, "{r:?}");
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(again.get(&r.id).unwrap().steps_done, 0, "and not run again");
    }

    #[test]
    fn a_panicking_worker_fails_its_plan_is_reported_and_runs_the_next() {
        let dir = tempfile::tempdir().unwrap();
        // Write 3 is the first step's record of the first plan.
        let disk = FaultyDisk::new(Fault::PanicAt(3));
        let ex = cell_writing(dir.path(), 0.0, Box::new(disk));
        let Submitted::Created(first) = ex.submit("a", &envelope(&TOP_DOWN)).unwrap() else {
            panic!()
        };
        let Submitted::Created(second) = ex.submit("b", &envelope(&TOP_DOWN)).unwrap() else {
            panic!()
        };
        ex.start();
        let failed = wait_final(&ex, &first.id);
        assert_eq!(failed.status, PlanStatus::Failed);
        assert!(
            failed
                .message
                .as_deref()
                .unwrap()
                .contains("injected fault"),
            "{failed:?}"
        );
        assert_eq!(wait_final(&ex, &second.id).status, PlanStatus::Succeeded);
        let health = ex.health();
        assert_eq!(health.worker_restarts, 1);
        assert!(health.last_fault.unwrap().contains("injected fault"));
        // Nothing was left poisoned: every call still answers.
        assert!(ex.abort(&first.id).is_err());
        assert_eq!(ex.list().len(), 2);
        ex.shutdown();
        assert_eq!(
            cell(dir.path(), 0.0).get(&first.id).unwrap().status,
            PlanStatus::Failed
        );
    }
}
