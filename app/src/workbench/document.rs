//! The scene being worked on: where it came from, the scene itself, and its neighbours in its
//! folder (for going through a folder one scene after another).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cairn_core::collapse::CollapsePredictor;
use cairn_core::collapse::geometric::GeometricPredictor;
use cairn_core::collapse::learned::LearnedPredictor;
use cairn_core::collapse::physics::PhysicsPredictor;
use cairn_core::scene::{self, Scene};
use serde::{Deserialize, Serialize};

/// The bundled default scene, so that the workbench opens on something from any folder.
const DEFAULT_SCENE: [(&str, &[u8]); 4] = [
    (
        "scene.json",
        include_bytes!("../../../scenes/default/scene.json"),
    ),
    (
        "depth.png",
        include_bytes!("../../../scenes/default/depth.png"),
    ),
    (
        "masks.png",
        include_bytes!("../../../scenes/default/masks.png"),
    ),
    ("rgb.png", include_bytes!("../../../scenes/default/rgb.png")),
];

/// A fresh id for a scene state; ids are never reused within a run, so caches can key on them.
pub fn next_state_id() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// A scene as the workbench holds it: one of these per state of the scene (as loaded, and
/// after each step of a plan), each with an id that caches key on.
#[derive(Clone)]
pub struct State {
    pub id: u64,
    pub scene: Arc<Scene>,
}

pub struct Document {
    /// What the title bar and the approval show.
    pub name: String,
    /// The folder it was loaded from; for the built-in scene, a private copy.
    pub dir: PathBuf,
    pub built_in: bool,
    pub state: State,
    /// Scene folders beside this one, sorted, this one included.
    pub siblings: Vec<PathBuf>,
    /// Keeps the built-in scene's private copy alive.
    _copy: Option<tempfile::TempDir>,
}

impl Document {
    /// Who saves work on this scene, and where: the annotator's name (which must be given) and
    /// the scene's folder, or for the read-only built-in scene the folder typed for a copy.
    pub fn save_target(&self, annotator: &str, copy_to: &str) -> Result<(String, PathBuf), String> {
        let by = annotator.trim();
        if by.is_empty() {
            return Err("type your name as annotator before saving".into());
        }
        let dir = if self.built_in {
            let to = copy_to.trim();
            if to.is_empty() {
                return Err(
                    "the built-in scene is read-only: type a folder to save a copy to".into(),
                );
            }
            PathBuf::from(to)
        } else {
            self.dir.clone()
        };
        Ok((by.to_string(), dir))
    }

    /// Loads a scene folder. The error is the whole list of problems, file and field each.
    pub fn open(dir: &Path) -> Result<Document, String> {
        let scene = scene::load(dir).map_err(|e| e.to_string())?;
        Ok(Document {
            name: dir.display().to_string(),
            dir: dir.to_path_buf(),
            built_in: false,
            state: State {
                id: next_state_id(),
                scene: Arc::new(scene),
            },
            siblings: siblings(dir),
            _copy: None,
        })
    }

    /// The scene built into the binary.
    pub fn built_in() -> Result<Document, String> {
        let copy = tempfile::tempdir().map_err(|e| format!("cannot make a scratch folder: {e}"))?;
        for (name, bytes) in DEFAULT_SCENE {
            std::fs::write(copy.path().join(name), bytes)
                .map_err(|e| format!("cannot unpack the built-in scene: {e}"))?;
        }
        let mut doc = Document::open(copy.path())?;
        doc.name = "default".to_string();
        doc.built_in = true;
        doc.siblings = Vec::new();
        doc._copy = Some(copy);
        Ok(doc)
    }

    /// The name as the title bar shows it.
    pub fn title(&self) -> String {
        if self.built_in {
            format!("{} (built in)", self.name)
        } else {
            self.name.clone()
        }
    }

    /// The scene folder `step` places after (positive) or before (negative) this one.
    pub fn sibling(&self, step: isize) -> Option<&PathBuf> {
        let here = self.siblings.iter().position(|p| p == &self.dir)?;
        let there = here as isize + step;
        (0..self.siblings.len() as isize)
            .contains(&there)
            .then(|| &self.siblings[there as usize])
    }
}

/// Folders next to `dir` that hold a scene, sorted by name.
fn siblings(dir: &Path) -> Vec<PathBuf> {
    let Some(parent) = dir.parent() else {
        return vec![dir.to_path_buf()];
    };
    let parent = if parent.as_os_str().is_empty() {
        Path::new(".")
    } else {
        parent
    };
    let mut found: Vec<PathBuf> = std::fs::read_dir(parent)
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.join("scene.json").is_file())
                .map(|p| {
                    // Keep the form the user gave, so the current folder is found among them.
                    if parent == Path::new(".") {
                        p.strip_prefix("./").map(Path::to_path_buf).unwrap_or(p)
                    } else {
                        p
                    }
                })
                .collect()
        })
        .unwrap_or_default();
    found.sort();
    if !found.iter().any(|p| p == dir) {
        found.push(dir.to_path_buf());
        found.sort();
    }
    found
}

/// The collapse predictors the workbench offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PredictorKind {
    Physics,
    Geometric,
    Learned,
}

impl PredictorKind {
    pub const ALL: [PredictorKind; 3] = [
        PredictorKind::Geometric,
        PredictorKind::Physics,
        PredictorKind::Learned,
    ];

    pub fn name(self) -> &'static str {
        match self {
            PredictorKind::Physics => "physics",
            PredictorKind::Geometric => "geometric",
            PredictorKind::Learned => "learned",
        }
    }

    /// The predictor, or why it is not available. The learned one loads its model on first
    /// use, which takes a moment: the UI thread asks [`PredictorKind::build_now`] instead.
    pub fn build(self) -> Result<Arc<dyn CollapsePredictor>, String> {
        match self {
            PredictorKind::Physics => Ok(Arc::new(PhysicsPredictor::default())),
            PredictorKind::Geometric => Ok(Arc::new(GeometricPredictor::default())),
            PredictorKind::Learned => LearnedPredictor::bundled()
                .map(|p| Arc::new(p) as Arc<dyn CollapsePredictor>)
                .map_err(|e| e.to_string()),
        }
    }

    /// The predictor if it can be had without waiting, for the UI thread: the learned one while
    /// its model is still loading is an error that says so.
    pub fn build_now(self) -> Result<Arc<dyn CollapsePredictor>, String> {
        self.availability()?;
        self.build()
    }

    /// Whether the predictor can be used now, without waiting: the learned model starts loading
    /// on a thread of its own the first time it is asked for.
    pub fn availability(self) -> Result<(), String> {
        match self {
            PredictorKind::Physics | PredictorKind::Geometric => Ok(()),
            PredictorKind::Learned => match LearnedPredictor::bundled_if_loaded() {
                Some(loaded) => loaded.map(|_| ()).map_err(|e| e.to_string()),
                None => {
                    static LOADING: std::sync::Once = std::sync::Once::new();
                    LOADING.call_once(|| {
                        std::thread::spawn(|| {
                            if let Err(e) = LearnedPredictor::bundled() {
                                tracing::error!("{e}");
                            }
                        });
                    });
                    Err("loading the trained collapse model...".into())
                }
            },
        }
    }
}
