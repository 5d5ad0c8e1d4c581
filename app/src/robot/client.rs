//! The robot API's client (blocking, for the command line and the workbench's job threads), and
//! the outbox: every approved plan is written there before it is sent, and leaves it only when
//! the robot has answered for it, so that a plan approved while the robot is unreachable goes out
//! when it comes back, under the same idempotency key.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Where the robot is and how to reach it.
#[derive(Debug, Clone)]
pub struct Link {
    /// Base URL, such as `http://127.0.0.1:8750`.
    pub url: String,
    pub token: String,
    /// Attempts per request before giving up (1 = no retry).
    pub attempts: u32,
    /// Wait before the first retry; doubled after each, up to 5 s.
    pub backoff: Duration,
    pub timeout: Duration,
}

impl Link {
    pub fn new(url: &str, token: &str) -> Self {
        Self {
            url: url.trim_end_matches('/').to_string(),
            token: token.to_string(),
            attempts: 5,
            backoff: Duration::from_millis(200),
            timeout: Duration::from_secs(10),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The robot could not be reached (or answered 5xx / 429) after every attempt.
    #[error("the robot at {url} is unreachable after {attempts} attempts: {last}")]
    Unreachable {
        url: String,
        attempts: u32,
        last: String,
    },
    /// The robot answered and refused.
    #[error("the robot refused ({status} {code}): {message}")]
    Refused {
        status: u16,
        code: String,
        message: String,
        body: Value,
    },
    #[error("the robot's answer is not JSON: {0}")]
    BadAnswer(String),
}

/// What a request came back with.
#[derive(Debug, Clone)]
pub struct Answer {
    pub status: u16,
    pub body: Value,
}

fn agent(link: &Link) -> ureq::Agent {
    ureq::Agent::config_builder()
        .timeout_global(Some(link.timeout))
        .http_status_as_error(false)
        .build()
        .into()
}

/// Sends one request with retries: connection failures, 5xx and 429 are retried with back-off,
/// other answers are returned (4xx as [`LinkError::Refused`]).
fn request(
    link: &Link,
    method: &str,
    path: &str,
    body: Option<(&str, &[u8])>,
) -> Result<Answer, LinkError> {
    let agent = agent(link);
    let url = format!("{}{path}", link.url);
    let mut wait = link.backoff;
    let mut last = String::new();
    for attempt in 1..=link.attempts.max(1) {
        let auth = format!("Bearer {}", link.token);
        let sent = match (method, body) {
            ("POST", Some((key, bytes))) => agent
                .post(&url)
                .header("Authorization", &auth)
                .header("Idempotency-Key", key)
                .content_type("application/json")
                .send(bytes),
            ("POST", None) => agent.post(&url).header("Authorization", &auth).send_empty(),
            _ => agent.get(&url).header("Authorization", &auth).call(),
        };
        match sent {
            Ok(mut response) => {
                let status = response.status().as_u16();
                let text = response.body_mut().read_to_string().unwrap_or_default();
                if status >= 500 || status == 429 {
                    last = format!("HTTP {status}: {text}");
                } else {
                    let body: Value = serde_json::from_str(&text)
                        .map_err(|e| LinkError::BadAnswer(format!("HTTP {status}: {e}")))?;
                    if status >= 400 {
                        return Err(LinkError::Refused {
                            status,
                            code: body["error"].as_str().unwrap_or("?").to_string(),
                            message: body["message"].as_str().unwrap_or("").to_string(),
                            body,
                        });
                    }
                    return Ok(Answer { status, body });
                }
            }
            Err(e) => last = e.to_string(),
        }
        if attempt < link.attempts {
            tracing::info!(
                "attempt {attempt} to reach {url} failed ({last}); retrying in {wait:?}"
            );
            std::thread::sleep(wait);
            wait = (wait * 2).min(Duration::from_secs(5));
        }
    }
    Err(LinkError::Unreachable {
        url,
        attempts: link.attempts.max(1),
        last,
    })
}

/// Submits an envelope under an idempotency key.
pub fn submit(link: &Link, key: &str, envelope: &[u8]) -> Result<Answer, LinkError> {
    request(link, "POST", "/v1/plans", Some((key, envelope)))
}

pub fn status(link: &Link, id: &str) -> Result<Answer, LinkError> {
    request(link, "GET", &format!("/v1/plans/{id}"), None)
}

pub fn abort(link: &Link, id: &str) -> Result<Answer, LinkError> {
    request(link, "POST", &format!("/v1/plans/{id}/abort"), None)
}

// ---------------------------------------------------------------------------------------------
// The outbox.

/// One approved plan waiting to be sent, in `OUTBOX/`, one file per robot and key.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Pending {
    pub key: String,
    /// The robot it is for: a flush sends only the plans for the robot it talks to.
    pub to: String,
    /// The envelope as approved; every retry sends this same document.
    pub envelope: Value,
    pub queued_at: String,
}

/// What became of one pending plan when the outbox was flushed.
#[derive(Debug)]
pub enum Delivery {
    /// The robot accepted it (now or earlier): its plan id and status.
    Sent {
        key: String,
        id: String,
        status: String,
    },
    /// The robot refused it; it moved to `OUTBOX/refused/`.
    Refused { key: String, error: String },
    /// Still waiting.
    Waiting { key: String, error: String },
}

impl Delivery {
    /// The idempotency key of the plan it is about.
    pub fn key(&self) -> &str {
        match self {
            Delivery::Sent { key, .. }
            | Delivery::Refused { key, .. }
            | Delivery::Waiting { key, .. } => key,
        }
    }
}

/// The default outbox: `$XDG_STATE_HOME/cairn/outbox`, else `~/.local/state/cairn/outbox`.
pub fn default_outbox() -> PathBuf {
    if let Some(state) = std::env::var_os("XDG_STATE_HOME").filter(|s| !s.is_empty()) {
        return PathBuf::from(state).join("cairn").join("outbox");
    }
    match std::env::var_os("HOME").filter(|s| !s.is_empty()) {
        Some(home) => PathBuf::from(home).join(".local/state/cairn/outbox"),
        None => PathBuf::from(".cairn-outbox"),
    }
}

/// The idempotency key of an approval: one per plan and scene, so that sending the same plan
/// for the same scene twice runs it once.
pub fn key_for(envelope: &cairn_core::robot::envelope::Envelope) -> String {
    let both = format!("{}:{}", envelope.scene.sha256, envelope.plan_sha256);
    cairn_core::robot::envelope::sha256(both.as_bytes())[..32].to_string()
}

/// Puts an envelope in the outbox (atomically) unless one with its key is already waiting, and
/// returns the key. A waiting one is kept as it is: its bytes are what the robot may have seen.
pub fn enqueue(
    outbox: &Path,
    link: &Link,
    envelope: &cairn_core::robot::envelope::Envelope,
) -> std::io::Result<String> {
    std::fs::create_dir_all(outbox)?;
    let key = key_for(envelope);
    let file = cairn_core::robot::envelope::sha256(format!("{}\n{key}", link.url).as_bytes());
    let path = outbox.join(format!("{}.json", &file[..32]));
    if !path.exists() {
        let pending = Pending {
            key: key.clone(),
            to: link.url.clone(),
            envelope: serde_json::to_value(envelope).expect("envelope to JSON"),
            queued_at: chrono::Utc::now().to_rfc3339(),
        };
        let text = serde_json::to_string_pretty(&pending).expect("pending to JSON") + "\n";
        cairn_core::io::write_atomic(&path, text.as_bytes())?;
    }
    Ok(key)
}

/// Every waiting plan, oldest first.
pub fn pending(outbox: &Path) -> std::io::Result<Vec<(PathBuf, Pending)>> {
    let mut all = Vec::new();
    let entries = match std::fs::read_dir(outbox) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(all),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let text = std::fs::read_to_string(&path)?;
        match serde_json::from_str::<Pending>(&text) {
            Ok(p) => all.push((path, p)),
            Err(e) => tracing::warn!("{}: not an outbox entry ({e}); left alone", path.display()),
        }
    }
    all.sort_by(|a, b| {
        a.1.queued_at
            .cmp(&b.1.queued_at)
            .then(a.1.key.cmp(&b.1.key))
    });
    Ok(all)
}

/// Sends every plan waiting for this link's robot; each leaves the outbox once the robot has
/// answered for it.
pub fn flush(outbox: &Path, link: &Link) -> std::io::Result<Vec<Delivery>> {
    let mut out = Vec::new();
    // Once the robot is unreachable, the rest wait without each paying for every retry.
    let mut unreachable: Option<String> = None;
    for (path, p) in pending(outbox)?
        .into_iter()
        .filter(|(_, p)| p.to == link.url)
    {
        if let Some(error) = &unreachable {
            out.push(Delivery::Waiting {
                key: p.key,
                error: error.clone(),
            });
            continue;
        }
        let bytes = serde_json::to_vec(&p.envelope).expect("envelope to JSON");
        match submit(link, &p.key, &bytes) {
            Ok(a) => {
                std::fs::remove_file(&path)?;
                out.push(Delivery::Sent {
                    key: p.key,
                    id: a.body["id"].as_str().unwrap_or("").to_string(),
                    status: a.body["status"].as_str().unwrap_or("").to_string(),
                });
            }
            // The same plan was approved again (another time or operator) and is already there.
            Err(LinkError::Refused {
                status: 409, body, ..
            }) if body["error"] == "idempotency_key_reused" => {
                std::fs::remove_file(&path)?;
                let id = body["plan_id"].as_str().unwrap_or("").to_string();
                let status = status_of(link, &id);
                out.push(Delivery::Sent {
                    key: p.key,
                    id,
                    status,
                });
            }
            Err(e @ LinkError::Refused { .. }) => {
                let refused = outbox.join("refused");
                std::fs::create_dir_all(&refused)?;
                std::fs::rename(&path, refused.join(path.file_name().expect("a file name")))?;
                out.push(Delivery::Refused {
                    key: p.key,
                    error: e.to_string(),
                });
            }
            Err(e) => {
                unreachable = Some(e.to_string());
                out.push(Delivery::Waiting {
                    key: p.key,
                    error: e.to_string(),
                });
            }
        }
    }
    Ok(out)
}

fn status_of(link: &Link, id: &str) -> String {
    status(link, id)
        .ok()
        .and_then(|a| a.body["status"].as_str().map(str::to_string))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use std::io::{BufRead, BufReader, Read, Write};
    use std::net::TcpListener;
    use std::time::Instant;

    use super::*;

    /// One request as the stub robot saw it.
    struct Seen {
        at: Instant,
        key: Option<String>,
        body: Vec<u8>,
    }

    /// A robot that answers each request with the next of `answers` (status, JSON body) and
    /// closes the connection; the requests come back when it has answered them all.
    fn stub_robot(answers: &[(u16, &str)]) -> (String, std::thread::JoinHandle<Vec<Seen>>) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let answers: Vec<(u16, String)> =
            answers.iter().map(|(s, b)| (*s, (*b).to_owned())).collect();
        let handle = std::thread::spawn(move || {
            let mut seen = Vec::new();
            for (status, body) in answers {
                let (stream, _) = listener.accept().unwrap();
                let mut reader = BufReader::new(stream);
                let (mut length, mut key) = (0usize, None);
                loop {
                    let mut line = String::new();
                    reader.read_line(&mut line).unwrap();
                    let line = line.trim_end();
                    if line.is_empty() {
                        break;
                    }
                    if let Some((name, value)) = line.split_once(':') {
                        match name.to_ascii_lowercase().as_str() {
                            "content-length" => length = value.trim().parse().unwrap(),
                            "idempotency-key" => key = Some(value.trim().to_owned()),
                            _ => {}
                        }
                    }
                }
                let mut sent = vec![0; length];
                reader.read_exact(&mut sent).unwrap();
                seen.push(Seen {
                    at: Instant::now(),
                    key,
                    body: sent,
                });
                let mut stream = reader.into_inner();
                write!(
                    stream,
                    "HTTP/1.1 {status} X\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{body}",
                    body.len()
                )
                .unwrap();
            }
            seen
        });
        (url, handle)
    }

    fn link(url: &str, attempts: u32) -> Link {
        Link {
            attempts,
            backoff: Duration::from_millis(40),
            ..Link::new(url, "t")
        }
    }

    #[test]
    fn busy_and_failing_answers_are_retried_with_doubling_waits_and_the_same_key() {
        let (url, robot) = stub_robot(&[
            (503, r#"{"error":"busy"}"#),
            (429, r#"{"error":"slow down"}"#),
            (201, r#"{"id":"p1","status":"accepted"}"#),
        ]);
        let answer = submit(&link(&url, 5), "key-1", b"{\"plan\":1}").unwrap();
        assert_eq!(
            (answer.status, answer.body["id"].as_str()),
            (201, Some("p1"))
        );
        let seen = robot.join().unwrap();
        assert_eq!(seen.len(), 3);
        for s in &seen {
            assert_eq!(s.key.as_deref(), Some("key-1"));
            assert_eq!(s.body, b"{\"plan\":1}");
        }
        // The first wait is the link's back-off, the second twice that.
        assert!(seen[1].at - seen[0].at >= Duration::from_millis(40));
        assert!(seen[2].at - seen[1].at >= Duration::from_millis(80));
    }

    #[test]
    fn a_refusal_is_not_retried() {
        let (url, robot) = stub_robot(&[(400, r#"{"error":"bad_plan","message":"no steps"}"#)]);
        match submit(&link(&url, 5), "key-2", b"{}") {
            Err(LinkError::Refused {
                status,
                code,
                message,
                ..
            }) => {
                assert_eq!(
                    (status, code.as_str(), message.as_str()),
                    (400, "bad_plan", "no steps")
                );
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
        assert_eq!(robot.join().unwrap().len(), 1);
    }

    #[test]
    fn a_robot_failing_every_attempt_is_unreachable_with_its_last_answer() {
        let (url, robot) = stub_robot(&[(503, "{}"), (502, "{}"), (500, r#"{"error":"storage"}"#)]);
        match status(&link(&url, 3), "p1") {
            Err(LinkError::Unreachable { attempts, last, .. }) => {
                assert_eq!(attempts, 3);
                assert!(last.contains("500") && last.contains("storage"), "{last}");
            }
            other => panic!("expected unreachable, got {other:?}"),
        }
        assert_eq!(robot.join().unwrap().len(), 3);
    }

    #[test]
    fn no_robot_listening_is_unreachable_after_every_attempt() {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let started = Instant::now();
        let err = status(&link(&format!("http://127.0.0.1:{port}"), 3), "p1").unwrap_err();
        assert!(
            matches!(err, LinkError::Unreachable { attempts: 3, .. }),
            "{err}"
        );
        // Two waits: 40 ms, then 80 ms.
        assert!(started.elapsed() >= Duration::from_millis(120));
    }
}
