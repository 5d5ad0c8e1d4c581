//! Work in progress kept on disk as it changes: the plan under edit, annotations and mask
//! corrections not yet saved, with the scene they belong to. A crash then loses none of it, and the next start
//! offers it back. The file goes away once nothing is unsaved (saved, or left on purpose).

use std::path::{Path, PathBuf};

use cairn_core::perception::correct::Correction;
use cairn_core::scene::ObjectId;
use serde::{Deserialize, Serialize};

const FORMAT: &str = "cairn-autosave";
const VERSION: u32 = 1;

/// What was unsaved, as of `saved_at`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub format: String,
    pub version: u32,
    pub saved_at: String,
    /// The scene folder the work is on; `None` for the built-in scene.
    pub scene: Option<PathBuf>,
    /// The plan as its file would hold it, and the path typed for it.
    pub plan: Option<String>,
    pub plan_path: String,
    /// (supporter, supported) as the annotator had them.
    pub annotations: Option<Vec<(ObjectId, ObjectId)>>,
    /// Corrections to the masks not yet saved, in order, to be made again on the scene as saved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrections: Option<Vec<Correction>>,
}

impl Snapshot {
    pub fn new(
        scene: Option<PathBuf>,
        plan: Option<String>,
        plan_path: String,
        annotations: Option<Vec<(ObjectId, ObjectId)>>,
    ) -> Self {
        Snapshot {
            format: FORMAT.into(),
            version: VERSION,
            saved_at: String::new(),
            scene,
            plan,
            plan_path,
            annotations,
            corrections: None,
        }
    }

    /// One line for the dialog that offers the work back.
    pub fn describe(&self) -> String {
        let scene = self
            .scene
            .as_ref()
            .map_or("the built-in scene".into(), |d| d.display().to_string());
        let mut what = Vec::new();
        if self.plan.is_some() {
            what.push("a plan with unsaved edits".to_string());
        }
        if let Some(a) = &self.annotations {
            what.push(format!("{} support relations not saved", a.len()));
        }
        if let Some(c) = &self.corrections {
            what.push(format!("{} mask corrections not saved", c.len()));
        }
        format!(
            "{} on {scene} (as of {})",
            what.join(" and "),
            self.saved_at
        )
    }
}

/// The autosave file and what was last written to it.
pub struct Autosave {
    path: PathBuf,
    /// The snapshot on disk (without its time), so that a frame with no change writes nothing;
    /// `None` until the first write or removal, since a previous run may have left a file.
    written: Option<Option<Snapshot>>,
    /// Why the last write failed, for the status bar.
    pub error: Option<String>,
}

impl Autosave {
    pub fn at(path: PathBuf) -> Self {
        Autosave {
            path,
            written: None,
            error: None,
        }
    }

    /// Where a desktop user's autosave lives (beside the workbench's settings).
    pub fn default_path() -> Option<PathBuf> {
        eframe::storage_dir("Cairn").map(|d| d.join("autosave.json"))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The work a previous run left unsaved, if its file is there and readable. A file that is
    /// there but unreadable is kept (renamed aside), never silently dropped.
    pub fn left_over(&self) -> Result<Option<Snapshot>, String> {
        let bytes = match std::fs::read(&self.path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("{}: {e}", self.path.display())),
        };
        match serde_json::from_slice::<Snapshot>(&bytes) {
            Ok(s) if s.format == FORMAT && s.version == VERSION => Ok(Some(s)),
            Ok(s) => Err(format!(
                "{}: not an autosave this Cairn reads ({} version {})",
                self.path.display(),
                s.format,
                s.version
            )),
            Err(e) => {
                let aside = self.path.with_extension("unreadable.json");
                let _ = std::fs::rename(&self.path, &aside);
                Err(format!(
                    "{}: unreadable ({e}); kept as {}",
                    self.path.display(),
                    aside.display()
                ))
            }
        }
    }

    /// Keeps `now` on disk (atomically), or removes the file when nothing is unsaved. Writes
    /// only when the work changed.
    pub fn keep(&mut self, now: Option<Snapshot>) {
        if self.written.as_ref() == Some(&now) {
            return;
        }
        let result = match &now {
            Some(snapshot) => {
                let mut stamped = snapshot.clone();
                stamped.saved_at =
                    chrono::Local::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, false);
                let text = serde_json::to_vec_pretty(&stamped).expect("a snapshot serialises");
                self.path
                    .parent()
                    .map_or(Ok(()), std::fs::create_dir_all)
                    .and_then(|()| cairn_core::io::write_atomic(&self.path, &text))
            }
            None => match std::fs::remove_file(&self.path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
                _ => Ok(()),
            },
        };
        match result {
            Ok(()) => {
                self.written = Some(now);
                self.error = None;
            }
            Err(e) => {
                // Tried again next frame; the status bar says why meanwhile.
                self.error = Some(format!("cannot autosave to {}: {e}", self.path.display()));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_is_kept_until_nothing_is_unsaved_and_a_broken_file_is_set_aside() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = Autosave::at(dir.path().join("sub/autosave.json"));
        assert_eq!(a.left_over(), Ok(None));
        let work = Snapshot::new(None, None, String::new(), Some(vec![(1, 2)]));
        a.keep(Some(work.clone()));
        let back = Autosave::at(a.path().to_path_buf())
            .left_over()
            .unwrap()
            .unwrap();
        assert_eq!(back.annotations, Some(vec![(1, 2)]));
        assert!(!back.saved_at.is_empty());
        a.keep(None);
        assert!(!a.path().exists());
        std::fs::write(a.path(), b"{ torn").unwrap();
        let err = a.left_over().unwrap_err();
        assert!(err.contains("unreadable"), "{err}");
        assert!(dir.path().join("sub/autosave.unreadable.json").exists());
    }
}
