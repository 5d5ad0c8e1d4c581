//! Work that must not run on the UI thread (prediction, planning, edits' reviews, simulation):
//! each job runs on its own thread and hands its result back through a channel, which the UI
//! polls once a frame.

use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::Instant;

/// A job's result, with the label it was started under.
pub struct Done<T> {
    pub id: u64,
    pub label: String,
    pub output: T,
}

/// Jobs in flight and their finished results.
pub struct Jobs<T> {
    sender: Sender<Done<T>>,
    receiver: Receiver<Done<T>>,
    running: Vec<(u64, String, Instant)>,
    next_id: u64,
}

impl<T: Send + 'static> Default for Jobs<T> {
    fn default() -> Self {
        let (sender, receiver) = channel();
        Self {
            sender,
            receiver,
            running: Vec::new(),
            next_id: 0,
        }
    }
}

impl<T: Send + 'static> Jobs<T> {
    /// Starts `work` on a new thread; `ctx` is asked to repaint when it is done, so that the
    /// result shows without waiting for input. Returns the job's id.
    pub fn spawn(
        &mut self,
        label: impl Into<String>,
        ctx: &eframe::egui::Context,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        let label = label.into();
        self.running.push((id, label.clone(), Instant::now()));
        let sender = self.sender.clone();
        let ctx = ctx.clone();
        std::thread::spawn(move || {
            let output = work();
            // The workbench may be gone; then nobody wants the result.
            let _ = sender.send(Done { id, label, output });
            ctx.request_repaint();
        });
        id
    }

    /// The results finished since the last call.
    pub fn finished(&mut self) -> Vec<Done<T>> {
        let done: Vec<Done<T>> = self.receiver.try_iter().collect();
        self.running
            .retain(|(id, _, _)| !done.iter().any(|d| d.id == *id));
        done
    }

    /// What is running, with how long it has been running, oldest first.
    pub fn running(&self) -> impl Iterator<Item = (&str, f32)> {
        self.running
            .iter()
            .map(|(_, label, start)| (label.as_str(), start.elapsed().as_secs_f32()))
    }

    pub fn is_busy(&self) -> bool {
        !self.running.is_empty()
    }
}
