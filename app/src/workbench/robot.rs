//! Sending the approved plan to the robot and following it there. The envelope goes through the
//! outbox (so that a plan approved while the robot is away is not lost), on a job thread; while
//! the plan is accepted or running, its status is fetched once a second, also off the UI thread.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use eframe::egui;
use serde_json::Value;

use super::{Output, Workbench};
use crate::robot::client::{self, Delivery, Link};

/// What a robot job hands back.
pub enum RobotOutput {
    Sent(Result<Sent, String>),
    Status(Result<Value, String>),
}

#[derive(Debug, Clone)]
pub struct Sent {
    pub id: Option<String>,
    pub key: String,
    pub status: String,
    /// Why it is not (yet) at the robot, when it is not.
    pub note: Option<String>,
}

pub struct RobotLink {
    /// The bearer token: typed in, or from CAIRN_ROBOT_TOKEN; never saved with the settings.
    pub token: String,
    pub sent: Option<Sent>,
    /// The plan's last status document from the robot.
    pub status: Option<Value>,
    pub error: Option<String>,
    pub outbox: PathBuf,
    last_poll: Option<Instant>,
    in_flight: bool,
}

impl Default for RobotLink {
    fn default() -> Self {
        Self {
            token: std::env::var("CAIRN_ROBOT_TOKEN").unwrap_or_default(),
            sent: None,
            status: None,
            error: None,
            outbox: client::default_outbox(),
            last_poll: None,
            in_flight: false,
        }
    }
}

fn is_final(status: &str) -> bool {
    !matches!(status, "accepted" | "running" | "queued" | "")
}

impl RobotLink {
    /// A send or a status request is in flight.
    pub fn busy(&self) -> bool {
        self.in_flight
    }

    /// One line for the status bar.
    pub fn summary(&self) -> Option<String> {
        if let Some(e) = &self.error {
            return Some(format!("Robot: {e}"));
        }
        let sent = self.sent.as_ref()?;
        Some(match (&self.status, &sent.id) {
            (Some(s), _) => format!(
                "Robot: plan {} {}, {} of {} steps{}",
                short(s["id"].as_str().unwrap_or("?")),
                s["status"].as_str().unwrap_or("?"),
                s["steps_done"],
                s["steps"],
                s["message"]
                    .as_str()
                    .map(|m| format!(" ({m})"))
                    .unwrap_or_default()
            ),
            (None, Some(id)) => format!("Robot: plan {} {}", short(id), sent.status),
            (None, None) => format!(
                "Robot: waiting in the outbox ({})",
                sent.note.as_deref().unwrap_or("robot unreachable")
            ),
        })
    }

    fn link(&self, url: &str) -> Link {
        Link {
            attempts: 3,
            ..Link::new(url, &self.token)
        }
    }
}

fn short(id: &str) -> &str {
    id.get(..8).unwrap_or(id)
}

/// Sends the approved envelope at `approved` (as written by the approval) through the outbox.
pub fn send(wb: &mut Workbench, ctx: &egui::Context, approved: &Path) {
    let text = match std::fs::read(approved) {
        Ok(t) => t,
        Err(e) => {
            wb.robot.error = Some(format!("cannot read {}: {e}", approved.display()));
            return;
        }
    };
    let envelope = match cairn_core::robot::envelope::Envelope::parse(&text) {
        Ok(e) => e,
        Err(e) => {
            wb.robot.error = Some(format!("{}: {e}", approved.display()));
            return;
        }
    };
    let outbox = wb.robot.outbox.clone();
    let link = wb.robot.link(&wb.settings.robot_url);
    wb.robot.error = None;
    wb.robot.status = None;
    wb.spawn("sending the plan to the robot", ctx, move || {
        let result = (|| {
            let key = client::enqueue(&outbox, &link, &envelope)
                .map_err(|e| format!("cannot write to the outbox {}: {e}", outbox.display()))?;
            let deliveries = client::flush(&outbox, &link)
                .map_err(|e| format!("cannot read the outbox {}: {e}", outbox.display()))?;
            outcome(deliveries, &key).unwrap_or(Err("the plan vanished from the outbox".into()))
        })();
        Output::Robot(RobotOutput::Sent(result))
    });
    wb.robot.in_flight = true;
}

/// What a flush of the outbox did with the plan under `key`, if it was there.
fn outcome(deliveries: Vec<Delivery>, key: &str) -> Option<Result<Sent, String>> {
    Some(match deliveries.into_iter().find(|d| d.key() == key)? {
        Delivery::Sent { id, status, key } => Ok(Sent {
            id: Some(id),
            key,
            status,
            note: None,
        }),
        Delivery::Refused { error, .. } => Err(error),
        Delivery::Waiting { error, key } => Ok(Sent {
            id: None,
            key,
            status: "queued".into(),
            note: Some(error),
        }),
    })
}

/// Takes a robot job's result.
pub fn finished(wb: &mut Workbench, output: RobotOutput) {
    wb.robot.in_flight = false;
    wb.robot.last_poll = Some(Instant::now());
    match output {
        RobotOutput::Sent(Ok(sent)) => {
            wb.robot.sent = Some(sent);
            wb.robot.error = None;
        }
        RobotOutput::Sent(Err(e)) => wb.robot.error = Some(e),
        RobotOutput::Status(Ok(s)) => {
            wb.robot.status = Some(s);
            wb.robot.error = None;
        }
        RobotOutput::Status(Err(e)) => wb.robot.error = Some(e),
    }
}

/// Once a frame: fetches the sent plan's status every second until it has finished, and
/// retries the outbox every ten seconds while the plan waits there.
pub fn poll(wb: &mut Workbench, ctx: &egui::Context) {
    if wb.robot.in_flight {
        return;
    }
    let Some(sent) = wb.robot.sent.clone() else {
        return;
    };
    let status = wb
        .robot
        .status
        .as_ref()
        .and_then(|s| s["status"].as_str())
        .unwrap_or(&sent.status)
        .to_string();
    if is_final(&status) {
        return;
    }
    let since = wb.robot.last_poll.map_or(Duration::MAX, |t| t.elapsed());
    let link = wb.robot.link(&wb.settings.robot_url);
    match sent.id {
        Some(id) if since >= Duration::from_secs(1) => {
            wb.robot.in_flight = true;
            wb.spawn("asking the robot for the plan's status", ctx, move || {
                Output::Robot(RobotOutput::Status(
                    client::status(&link, &id)
                        .map(|a| a.body)
                        .map_err(|e| e.to_string()),
                ))
            });
        }
        None if since >= Duration::from_secs(10) => {
            let outbox = wb.robot.outbox.clone();
            wb.robot.in_flight = true;
            wb.spawn("retrying the outbox", ctx, move || {
                let result = client::flush(&outbox, &link)
                    .map_err(|e| e.to_string())
                    .and_then(|d| outcome(d, &sent.key).unwrap_or(Ok(sent)));
                Output::Robot(RobotOutput::Sent(result))
            });
        }
        _ => ctx.request_repaint_after(Duration::from_millis(250)),
    }
}

/// The robot's address and token, in the approval dialog.
pub fn settings_ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.label("Robot:");
        ui.add(egui::TextEdit::singleline(&mut wb.settings.robot_url).desired_width(200.0));
        ui.label("Token:");
        ui.add(
            egui::TextEdit::singleline(&mut wb.robot.token)
                .password(true)
                .desired_width(120.0),
        );
    });
}
