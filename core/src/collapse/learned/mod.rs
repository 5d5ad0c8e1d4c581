//! The learned predictor: the collapse network of paper 000 III-A, trained on the physics twin's
//! dataset (`cairn dataset`, training/), run in pure Rust with tract.
//!
//! It needs no 3D boxes, only depth and the instance masks, so it is the predictor that works on
//! a scene imported from a real cell. The model ships inside the binary (assets/), with its card:
//! the card, which training wrote, says how big the input is and how depth is normalised, so
//! inference reads the same numbers training used.

pub mod input;
pub mod split;

use std::path::Path;
use std::sync::{Arc, OnceLock};

use image::GrayImage;
use rayon::prelude::*;
use serde::Deserialize;
use tract_onnx::prelude::*;

use self::input::{
    Crop, DepthMm, DepthNormalisation, bilinear_at, depth_input, mask_channel, object_means,
    resample_nearest,
};
use super::{
    CollapsePredictor, Heatmap, ObjectPixels, PredictError, Prediction, mask_of_objects,
    require_target,
};
use crate::scene::{LabelImage, ObjectId, Scene};

/// The shipped model and its card.
pub const BUNDLED_MODEL: &[u8] = include_bytes!("../../../../assets/collapse-model.onnx");
pub const BUNDLED_CARD: &str = include_str!("../../../../assets/collapse-model.json");
pub const CARD_FORMAT: &str = "cairn-collapse-model/1";

static BUNDLED: OnceLock<Result<LearnedPredictor, String>> = OnceLock::new();

/// What the predictor reads of a model card; the rest of the card is for people.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ModelCard {
    pub format: String,
    pub input: CardInput,
    pub output: CardTensor,
    /// Probability from which a pixel counts as collapsing in the card's metrics.
    pub threshold: f32,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CardInput {
    pub size: u32,
    pub depth: CardDepth,
    pub target: CardTensor,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CardDepth {
    pub name: String,
    pub near_mm: f32,
    pub far_mm: f32,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CardTensor {
    pub name: String,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("model card: {0}")]
    Card(String),
    #[error("model: {0}")]
    Onnx(String),
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

fn onnx_error(e: impl std::fmt::Display) -> ModelError {
    ModelError::Onnx(format!("{e:#}"))
}

#[derive(Clone)]
pub struct LearnedPredictor {
    network: Network,
    card: ModelCard,
    normalisation: DepthNormalisation,
}

type Plan = Arc<TypedRunnableModel>;

/// The network as tract runs it.
#[derive(Clone)]
enum Network {
    /// Cut in two (`split`): the scene part runs once per scene, the target part per target.
    Split {
        scene: Plan,
        target: Plan,
        /// Where each of the target part's inputs after the mask comes from.
        links: Vec<Link>,
    },
    /// A graph that cannot be cut runs whole for every target.
    Whole {
        plan: Plan,
        /// Input positions of the depth and target tensors in the graph.
        depth_slot: usize,
        target_slot: usize,
    },
}

#[derive(Debug, Clone, Copy)]
enum Link {
    /// The normalised depth itself.
    Depth,
    /// An output of the scene part.
    Scene(usize),
}

/// Whether a model is cut in two for inference; `Never` is the reference the cut is checked
/// and measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cut {
    WhereSafe,
    Never,
}

/// What the network computed from a scene's depth, shared by all of the scene's targets.
#[derive(Clone)]
pub struct SceneFeatures {
    depth: TValue,
    scene: TVec<TValue>,
}

impl std::fmt::Debug for SceneFeatures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneFeatures")
            .field("tensors", &(1 + self.scene.len()))
            .finish()
    }
}

fn optimised(model: InferenceModel) -> Result<Plan, ModelError> {
    model
        .into_optimized()
        .map_err(onnx_error)?
        .into_runnable()
        .map_err(onnx_error)
}

impl Network {
    fn build(
        proto: &tract_onnx::pb::ModelProto,
        depth: &str,
        target: &str,
        side: usize,
        cut: Cut,
    ) -> Result<Self, ModelError> {
        let onnx = tract_onnx::onnx();
        let input = || InferenceFact::from(f32::fact([1, 1, side, side]));
        let split = match cut {
            Cut::WhereSafe => split::split(proto, depth, target),
            Cut::Never => None,
        };
        let Some(split) = split else {
            let mut model = onnx.model_for_proto_model(proto).map_err(onnx_error)?;
            let names: Vec<String> = model
                .input_outlets()
                .map_err(onnx_error)?
                .iter()
                .map(|o| model.node(o.node).name.clone())
                .collect();
            let slot = |name: &str| {
                names
                    .iter()
                    .position(|n| n == name)
                    .ok_or_else(|| ModelError::Onnx(format!("no input '{name}'")))
            };
            let (depth_slot, target_slot) = (slot(depth)?, slot(target)?);
            for s in [depth_slot, target_slot] {
                model = model.with_input_fact(s, input()).map_err(onnx_error)?;
            }
            return Ok(Network::Whole {
                plan: optimised(model)?,
                depth_slot,
                target_slot,
            });
        };
        let scene = onnx
            .model_for_proto_model(&split.scene)
            .and_then(|m| m.with_input_fact(0, input()))
            .map_err(onnx_error)?;
        let scene = optimised(scene)?;
        let mut target_model = onnx
            .model_for_proto_model(&split.target)
            .and_then(|m| m.with_input_fact(0, input()))
            .map_err(onnx_error)?;
        let mut links = Vec::with_capacity(split.links.len());
        let mut outputs = 0;
        for (i, name) in split.links.iter().enumerate() {
            let (link, fact) = if *name == split.depth {
                (Link::Depth, input())
            } else {
                let fact = scene.model().output_fact(outputs).map_err(onnx_error)?;
                outputs += 1;
                (Link::Scene(outputs - 1), InferenceFact::from(fact.clone()))
            };
            target_model = target_model
                .with_input_fact(1 + i, fact)
                .map_err(onnx_error)?;
            links.push(link);
        }
        Ok(Network::Split {
            scene,
            target: optimised(target_model)?,
            links,
        })
    }
}

impl std::fmt::Debug for LearnedPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnedPredictor")
            .field("card", &self.card)
            .finish_non_exhaustive()
    }
}

impl LearnedPredictor {
    /// The model shipped with Cairn, loaded and optimised once per process (the first call
    /// takes a moment; later ones are free).
    pub fn bundled() -> Result<&'static LearnedPredictor, ModelError> {
        BUNDLED
            .get_or_init(|| {
                LearnedPredictor::from_bytes(BUNDLED_MODEL, BUNDLED_CARD).map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(|e| ModelError::Onnx(format!("the bundled model: {e}")))
    }

    /// The bundled model if it has been loaded already; never waits. A UI asks this, and loads
    /// with [`LearnedPredictor::bundled`] off its own thread.
    pub fn bundled_if_loaded() -> Option<Result<&'static LearnedPredictor, ModelError>> {
        BUNDLED.get().map(|r| {
            r.as_ref()
                .map_err(|e| ModelError::Onnx(format!("the bundled model: {e}")))
        })
    }

    /// A model file and the card beside it (same name, `.json`).
    pub fn load(model: &Path) -> Result<Self, ModelError> {
        let card_path = model.with_extension("json");
        let bytes = std::fs::read(model).map_err(|source| ModelError::Io {
            path: model.to_path_buf(),
            source,
        })?;
        let card = std::fs::read_to_string(&card_path).map_err(|source| ModelError::Io {
            path: card_path.clone(),
            source,
        })?;
        Self::from_bytes(&bytes, &card).map_err(|e| match e {
            ModelError::Card(m) => ModelError::Card(format!("{}: {m}", card_path.display())),
            ModelError::Onnx(m) => ModelError::Onnx(format!("{}: {m}", model.display())),
            other => other,
        })
    }

    pub fn from_bytes(model: &[u8], card: &str) -> Result<Self, ModelError> {
        Self::from_bytes_cut(model, card, Cut::WhereSafe)
    }

    /// As [`LearnedPredictor::from_bytes`], choosing whether the network is cut in two.
    pub fn from_bytes_cut(model: &[u8], card: &str, cut: Cut) -> Result<Self, ModelError> {
        let card: ModelCard =
            serde_json::from_str(card).map_err(|e| ModelError::Card(e.to_string()))?;
        if card.format != CARD_FORMAT {
            return Err(ModelError::Card(format!(
                "format is '{}', expected '{CARD_FORMAT}'",
                card.format
            )));
        }
        let side = card.input.size;
        let (near, far) = (card.input.depth.near_mm, card.input.depth.far_mm);
        if !(8..=1024).contains(&side) {
            return Err(ModelError::Card(format!(
                "input.size {side} is out of range"
            )));
        }
        if !(near.is_finite() && far.is_finite() && far > near && near >= 0.0) {
            return Err(ModelError::Card(format!(
                "input.depth: near_mm {near} and far_mm {far} are not a range"
            )));
        }
        let proto = tract_onnx::onnx()
            .proto_model_for_read(&mut std::io::Cursor::new(model))
            .map_err(onnx_error)?;
        let graph = proto
            .graph
            .as_ref()
            .ok_or_else(|| ModelError::Onnx("the file holds no graph".into()))?;
        let names: Vec<&str> = graph
            .input
            .iter()
            .map(|i| i.name.as_str())
            .filter(|n| !graph.initializer.iter().any(|t| t.name == *n))
            .collect();
        for name in [&card.input.depth.name, &card.input.target.name] {
            if !names.contains(&name.as_str()) {
                return Err(ModelError::Card(format!(
                    "the model has no input '{name}' (it has {names:?})"
                )));
            }
        }
        if names.len() != 2 {
            return Err(ModelError::Onnx(format!(
                "expected two inputs, found {names:?}"
            )));
        }
        let network = Network::build(
            &proto,
            &card.input.depth.name,
            &card.input.target.name,
            side as usize,
            cut,
        )?;
        Ok(Self {
            network,
            normalisation: DepthNormalisation {
                near_mm: near,
                far_mm: far,
            },
            card,
        })
    }

    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// Side of the square input and output, pixels.
    pub fn size(&self) -> u32 {
        self.card.input.size
    }

    /// Runs the network on inputs already at its size: collapse probabilities, row-major.
    pub fn run(&self, depth: &DepthMm, target: &GrayImage) -> Result<Vec<f32>, PredictError> {
        self.run_target(&self.scene_features(depth)?, target)
    }

    /// One input image as the network's (1, 1, side, side) tensor, once its size is checked.
    fn input_tensor(
        &self,
        what: &str,
        (width, height): (u32, u32),
        values: impl FnOnce() -> Vec<f32>,
    ) -> Result<TValue, PredictError> {
        let side = self.size();
        if (width, height) != (side, side) {
            return Err(PredictError::Model(format!(
                "a {what} input of {width}x{height} for a {side}x{side} model"
            )));
        }
        let side = side as usize;
        Tensor::from_shape(&[1, 1, side, side], &values())
            .map(Tensor::into_tvalue)
            .map_err(|e| PredictError::Model(e.to_string()))
    }

    /// The part of the network that reads only the depth (already at the network's size),
    /// computed once for all of a scene's targets.
    pub fn scene_features(&self, depth: &DepthMm) -> Result<SceneFeatures, PredictError> {
        let depth = self.input_tensor("depth", depth.dimensions(), || {
            self.normalisation.apply(depth)
        })?;
        let scene = match &self.network {
            Network::Split { scene, .. } => scene
                .run(tvec![depth.clone()])
                .map_err(|e| PredictError::Model(format!("{e:#}")))?,
            Network::Whole { .. } => tvec![],
        };
        Ok(SceneFeatures { depth, scene })
    }

    /// One target's collapse probabilities (row-major, at the network's size) from the scene's
    /// features and the target's mask.
    pub fn run_target(
        &self,
        features: &SceneFeatures,
        target: &GrayImage,
    ) -> Result<Vec<f32>, PredictError> {
        let side = self.size();
        let target = self.input_tensor("target", target.dimensions(), || mask_channel(target))?;
        let outputs = match &self.network {
            Network::Split {
                target: plan,
                links,
                ..
            } => {
                let mut inputs: TVec<TValue> = tvec![target];
                for link in links {
                    inputs.push(match link {
                        Link::Depth => features.depth.clone(),
                        Link::Scene(i) => features.scene.get(*i).cloned().ok_or_else(|| {
                            PredictError::Model("scene features of another model".into())
                        })?,
                    });
                }
                plan.run(inputs)
            }
            Network::Whole {
                plan,
                depth_slot,
                target_slot,
            } => {
                let depth = features.depth.clone();
                plan.run(if depth_slot < target_slot {
                    tvec![depth, target]
                } else {
                    tvec![target, depth]
                })
            }
        }
        .map_err(|e| PredictError::Model(format!("{e:#}")))?;
        let out = outputs
            .first()
            .ok_or_else(|| PredictError::Model("no output".into()))?;
        let values = out
            .try_as_plain_ram()
            .and_then(|v| v.as_slice::<f32>().map(<[f32]>::to_vec))
            .map_err(|e| PredictError::Model(e.to_string()))?;
        if values.len() != (side * side) as usize {
            return Err(PredictError::Model(format!(
                "output of {} values for a {side}x{side} map",
                values.len()
            )));
        }
        Ok(values)
    }

    /// The scene as the network sees it, prepared once for all its targets: the inputs at the
    /// network's size and the network's depth-only part.
    pub fn view(&self, scene: &Scene) -> Result<View, PredictError> {
        let crop = Crop::of_shelf(&scene.camera, &scene.shelf);
        let depth = depth_input(&scene.depth, crop, self.size());
        Ok(View {
            crop,
            features: self.scene_features(&depth)?,
            depth,
            masks: resample_nearest(&scene.masks, crop, self.size()),
            pixels: ObjectPixels::new(&scene.masks),
        })
    }

    /// One target's heatmap: the network's output averaged over each object's pixels at the
    /// network's size (as `cairn eval-model` scores it), painted on the objects' own pixels.
    pub fn predict_in(
        &self,
        scene: &Scene,
        view: &View,
        target: ObjectId,
    ) -> Result<Heatmap, PredictError> {
        let side = self.size();
        let raw = self.run_target(&view.features, &mask_of_objects(&view.masks, &[target]))?;
        let means = object_means(&raw, &view.masks, target);
        let mut probability = std::collections::BTreeMap::new();
        for o in &scene.objects {
            if o.id == target {
                continue;
            }
            let p = match means.get(usize::from(o.id)).copied().flatten() {
                Some(p) => p,
                // Too small to survive the resampling: the upsampled output over its own pixels.
                None => {
                    let own = view.pixels.of(o.id);
                    let w = scene.masks.width();
                    let sum: f64 = own
                        .iter()
                        .map(|&i| f64::from(bilinear_at(&raw, side, view.crop, i % w, i / w)))
                        .sum();
                    (sum / own.len().max(1) as f64) as f32
                }
            };
            probability.insert(o.id, p);
        }
        Ok(view.pixels.paint(&probability))
    }
}

/// A scene prepared for the network: the crop, the depth input and the instance masks at the
/// network's size, and where each object's pixels are at the scene's.
#[derive(Debug, Clone)]
pub struct View {
    pub crop: Crop,
    pub depth: DepthMm,
    pub features: SceneFeatures,
    pub masks: LabelImage,
    pixels: ObjectPixels,
}

/// A `side` x `side` map as a numpy `.npy` file (float32), the form a second runtime's output is
/// compared with.
pub fn npy(map: &[f32], side: u32) -> Result<Vec<u8>, ModelError> {
    let tensor = Tensor::from_shape(&[side as usize, side as usize], map).map_err(onnx_error)?;
    let mut bytes = Vec::new();
    tract_onnx::tract_core::tract_data::npy::write_npy(&mut bytes, &tensor).map_err(onnx_error)?;
    Ok(bytes)
}

impl CollapsePredictor for LearnedPredictor {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn predict(&self, scene: &Scene, target: ObjectId) -> Result<Heatmap, PredictError> {
        require_target(scene, target)?;
        self.predict_in(scene, &self.view(scene)?, target)
    }

    /// The scene is prepared once, with the network's depth-only part; the targets run in
    /// parallel, one pass of the target part each.
    fn predict_all(&self, scene: &Scene) -> Result<Vec<Prediction>, PredictError> {
        let view = self.view(scene)?;
        scene
            .objects
            .par_iter()
            .map(|o| {
                self.predict_in(scene, &view, o.id)
                    .map(|heatmap| Prediction {
                        target: o.id,
                        heatmap,
                    })
            })
            .collect()
    }
}

impl CollapsePredictor for &'static LearnedPredictor {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn predict(&self, scene: &Scene, target: ObjectId) -> Result<Heatmap, PredictError> {
        (**self).predict(scene, target)
    }

    fn predict_all(&self, scene: &Scene) -> Result<Vec<Prediction>, PredictError> {
        (**self).predict_all(scene)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn card_with(edit: impl FnOnce(&mut serde_json::Value)) -> String {
        let mut card: serde_json::Value = serde_json::from_str(BUNDLED_CARD).unwrap();
        edit(&mut card);
        card.to_string()
    }

    #[test]
    fn the_bundled_model_paints_scene_sized_maps_and_spares_the_target() {
        let model = LearnedPredictor::bundled().unwrap();
        let scene = crate::testing::column(320, 240);
        let all = model.predict_all(&scene).unwrap();
        assert_eq!(all.len(), 3);
        for p in &all {
            assert_eq!(p.heatmap.dimensions(), (320, 240));
            assert!(p.heatmap.pixels().all(|v| (0.0..=1.0).contains(&v.0[0])));
            for (h, m) in p.heatmap.pixels().zip(scene.masks.pixels()) {
                if m.0[0] == p.target {
                    assert_eq!(h.0[0], 0.0, "target {} painted", p.target);
                }
            }
        }
        // Pulling the column's bottom box brings both above it down, and pulling the top one
        // moves nothing: a network that paints nothing, or everything, fails here.
        let painted = |p: &Prediction, id: ObjectId| {
            let (mut hot, mut all) = (0usize, 0usize);
            for (h, m) in p.heatmap.pixels().zip(scene.masks.pixels()) {
                if m.0[0] == id {
                    all += 1;
                    hot += usize::from(h.0[0] > 0.5);
                }
            }
            hot as f64 / all as f64
        };
        let pulling = |id: ObjectId| all.iter().find(|p| p.target == id).unwrap();
        assert!(painted(pulling(1), 2) > 0.5 && painted(pulling(1), 3) > 0.5);
        assert!(painted(pulling(3), 1) < 0.1 && painted(pulling(3), 2) < 0.1);
        // One target alone gives the batch's map.
        assert_eq!(model.predict(&scene, 1).unwrap(), all[0].heatmap);
        assert_eq!(
            model.predict(&scene, 9),
            Err(PredictError::UnknownTarget(9))
        );
    }

    #[test]
    fn the_network_cut_in_two_answers_as_the_whole_one() {
        let cut = LearnedPredictor::bundled().unwrap();
        let whole =
            LearnedPredictor::from_bytes_cut(BUNDLED_MODEL, BUNDLED_CARD, Cut::Never).unwrap();
        assert!(matches!(cut.network, Network::Split { .. }));
        assert!(matches!(whole.network, Network::Whole { .. }));
        let side = cut.size();
        // A depth with steps and slopes across the whole range, and two targets.
        let depth = DepthMm::from_fn(side, side, |x, y| {
            let step = if (x / 16 + y / 24) % 2 == 0 { 0 } else { 120 };
            image::Luma([(380 + 2 * x + y + step) as u16])
        });
        let features = cut.scene_features(&depth).unwrap();
        let mut collapsing = 0;
        for (x0, y0) in [(20, 70), (64, 40)] {
            let target = GrayImage::from_fn(side, side, |x, y| {
                let inside = (x0..x0 + 30).contains(&x) && (y0..y0 + 24).contains(&y);
                image::Luma([if inside { 255 } else { 0 }])
            });
            let a = cut.run_target(&features, &target).unwrap();
            let b = whole.run(&depth, &target).unwrap();
            assert_eq!(a, cut.run(&depth, &target).unwrap());
            let worst = a
                .iter()
                .zip(&b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            assert!(worst < 1e-5, "largest difference {worst}");
            collapsing += b.iter().filter(|&&p| p > 0.5).count();
        }
        // Not a vacuous comparison: the maps say something.
        assert!(collapsing > 0);
        let small = DepthMm::new(side / 2, side / 2);
        assert!(cut.scene_features(&small).is_err());
    }

    #[test]
    fn a_model_that_does_not_match_its_card_is_refused() {
        let err = |card: String| {
            LearnedPredictor::from_bytes(BUNDLED_MODEL, &card)
                .unwrap_err()
                .to_string()
        };
        let msg = err(card_with(|c| c["format"] = "something-else/2".into()));
        assert!(msg.contains("format"), "{msg}");
        let msg = err(card_with(|c| c["input"]["depth"]["name"] = "image".into()));
        assert!(msg.contains("no input 'image'"), "{msg}");
        let msg = err(card_with(|c| c["input"]["depth"]["far_mm"] = 10.0.into()));
        assert!(msg.contains("near_mm"), "{msg}");
        let msg = err(card_with(|c| {
            c["input"].as_object_mut().unwrap().remove("size");
        }));
        assert!(msg.contains("size"), "{msg}");
        let msg = LearnedPredictor::from_bytes(b"not a model", BUNDLED_CARD)
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("model:"), "{msg}");
    }

    #[test]
    fn inputs_of_the_wrong_size_are_an_error_not_a_panic() {
        let model = LearnedPredictor::bundled().unwrap();
        let depth = DepthMm::new(10, 10);
        let mask = GrayImage::new(10, 10);
        assert!(matches!(
            model.run(&depth, &mask),
            Err(PredictError::Model(_))
        ));
    }
}
