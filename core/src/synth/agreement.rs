//! How repeatable the dataset's collapse labels are. A label lists the objects that moved more
//! than 5 mm when the target was pulled out in the physics twin. Where a pile balances, or an
//! object moves about 5 mm, a change of the start far below what a depth camera resolves can
//! change the label. Moving every box by a millimetre or less and running the twin again says
//! how often that happens, and so about how high a predictor that sees only the scene can score
//! against the labels.

use std::collections::BTreeMap;

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::UnitSphere;
use rayon::prelude::*;

use super::dataset::{COLLAPSE_THRESHOLD, DatasetError, DatasetOptions, ScenePlan, generate_scene};
use crate::collapse::learned::input::{Crop, resample_nearest};
use crate::collapse::physics::PhysicsPredictor;
use crate::collapse::{Counts, mask_of_objects};
use crate::scene::{ObjectId, OrientedBox};
use crate::sim::{ids, removals};

/// How the start is perturbed.
#[derive(Debug, Clone, PartialEq)]
pub struct AgreementOptions {
    /// Perturbed runs per scene; odd, so that a majority always exists.
    pub runs: usize,
    /// Largest shift of a box's centre along each axis, metres (uniform in +-shift).
    pub shift: f64,
    /// Largest turn of a box about a random axis, radians (uniform in 0..turn).
    pub turn: f64,
    /// Seed of the perturbations; every scene and run draws its own from it.
    pub seed: u64,
}

impl Default for AgreementOptions {
    fn default() -> Self {
        Self {
            runs: 5,
            shift: 0.001,
            turn: 0.5_f64.to_radians(),
            seed: 0,
        }
    }
}

/// Pixel counts of perturbed runs' labels against the dataset's labels, pooled as
/// `cairn eval-model` pools a model's maps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelCounts {
    pub samples: usize,
    /// Every perturbed run's label against the dataset's, all runs pooled: what a predictor
    /// scores that gets one equally likely outcome exactly right.
    pub one_run: Counts,
    /// The objects that moved in most of the perturbed runs against the dataset's label: what a
    /// predictor scores that knows each object's chance of moving and says yes above one half.
    pub majority: Counts,
    /// Samples whose perturbed runs all gave the dataset's label.
    pub unanimous: usize,
}

impl LabelCounts {
    fn add(&mut self, other: &LabelCounts) {
        self.samples += other.samples;
        self.one_run.add(&other.one_run);
        self.majority.add(&other.majority);
        self.unanimous += other.unanimous;
    }
}

/// The whole measurement, and its share per arrangement.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Agreement {
    pub scenes: usize,
    pub all: LabelCounts,
    pub by_arrangement: BTreeMap<String, LabelCounts>,
}

#[derive(Debug, thiserror::Error)]
pub enum AgreementError {
    #[error("--runs must be odd and at least 1, got {0}")]
    Runs(usize),
    #[error("--shift and --turn must be finite and not negative")]
    Perturbation,
    #[error(transparent)]
    Dataset(#[from] DatasetError),
}

/// Runs the twin on each of `scenes` (from [`super::dataset::plan`] with `dataset`) as the
/// dataset does, and `opts.runs` times more with every box perturbed, and scores the perturbed
/// labels against the dataset's at the dataset's image size. `on_scene` is called after each
/// scene, from worker threads.
pub fn label_agreement(
    dataset: &DatasetOptions,
    scenes: &[ScenePlan],
    opts: &AgreementOptions,
    on_scene: &(dyn Fn() + Sync),
) -> Result<Agreement, AgreementError> {
    if opts.runs.is_multiple_of(2) {
        return Err(AgreementError::Runs(opts.runs));
    }
    if !(opts.shift.is_finite() && opts.turn.is_finite() && opts.shift >= 0.0 && opts.turn >= 0.0) {
        return Err(AgreementError::Perturbation);
    }
    let per_scene: Vec<(String, LabelCounts)> = scenes
        .par_iter()
        .map(|plan| {
            let counts = scene_agreement(dataset, plan, opts);
            on_scene();
            counts.map(|c| (plan.arrangement.name().to_string(), c))
        })
        .collect::<Result<_, DatasetError>>()?;
    let mut agreement = Agreement {
        scenes: per_scene.len(),
        ..Agreement::default()
    };
    for (arrangement, counts) in &per_scene {
        agreement.all.add(counts);
        agreement
            .by_arrangement
            .entry(arrangement.clone())
            .or_default()
            .add(counts);
    }
    Ok(agreement)
}

fn scene_agreement(
    dataset: &DatasetOptions,
    plan: &ScenePlan,
    opts: &AgreementOptions,
) -> Result<LabelCounts, DatasetError> {
    let (scene, seed) = generate_scene(dataset, plan)?;
    let crop = Crop::of_shelf(&scene.camera, &scene.shelf);
    let masks = resample_nearest(&scene.masks, crop, dataset.size);
    let boxes = scene.boxes();
    let targets: Vec<ObjectId> = ids(&boxes).into_iter().take(plan.targets).collect();
    let sim = PhysicsPredictor::default().sim;
    let moved = |boxes: &[(ObjectId, OrientedBox)]| -> Vec<Vec<ObjectId>> {
        removals(&scene.shelf, boxes, &targets, &sim)
            .iter()
            .map(|r| r.moved(COLLAPSE_THRESHOLD))
            .collect()
    };
    let reference = moved(&boxes);
    let perturbed: Vec<Vec<Vec<ObjectId>>> = (0..opts.runs)
        .map(|run| {
            let mut rng = ChaCha8Rng::seed_from_u64(
                opts.seed ^ seed.rotate_left(17) ^ (run as u64).wrapping_mul(0x9E37_79B9),
            );
            moved(&perturb(&boxes, opts, &mut rng))
        })
        .collect();

    let mut counts = LabelCounts {
        samples: targets.len(),
        ..LabelCounts::default()
    };
    for (t, truth) in reference.iter().enumerate() {
        let truth_mask = mask_of_objects(&masks, truth);
        let mut votes: BTreeMap<ObjectId, usize> = BTreeMap::new();
        let mut all_agree = true;
        for run in &perturbed {
            let label = &run[t];
            all_agree &= label == truth;
            counts.one_run.add(&Counts::of_masks(
                &mask_of_objects(&masks, label),
                &truth_mask,
            ));
            for id in label {
                *votes.entry(*id).or_default() += 1;
            }
        }
        let majority: Vec<ObjectId> = votes
            .into_iter()
            .filter(|&(_, v)| 2 * v > opts.runs)
            .map(|(id, _)| id)
            .collect();
        counts.majority.add(&Counts::of_masks(
            &mask_of_objects(&masks, &majority),
            &truth_mask,
        ));
        counts.unanimous += usize::from(all_agree);
    }
    Ok(counts)
}

/// Every box moved by up to `opts.shift` along each axis and turned by up to `opts.turn` about a
/// random axis.
fn perturb(
    boxes: &[(ObjectId, OrientedBox)],
    opts: &AgreementOptions,
    rng: &mut ChaCha8Rng,
) -> Vec<(ObjectId, OrientedBox)> {
    boxes
        .iter()
        .map(|&(id, mut b)| {
            let mut offset = || {
                if opts.shift > 0.0 {
                    rng.random_range(-opts.shift..=opts.shift)
                } else {
                    0.0
                }
            };
            b.center += Vector3::new(offset(), offset(), offset());
            let axis: [f64; 3] = rng.sample(UnitSphere);
            let angle = if opts.turn > 0.0 {
                rng.random_range(0.0..=opts.turn)
            } else {
                0.0
            };
            let turn =
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::from(axis)), angle);
            b.rotation = turn * b.rotation;
            (id, b)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::dataset::plan;

    fn small() -> DatasetOptions {
        DatasetOptions {
            count: 12,
            seed: 3,
            size: 32,
            ..DatasetOptions::default()
        }
    }

    #[test]
    fn an_unperturbed_rerun_agrees_with_every_label() {
        let dataset = small();
        let scenes = plan(&dataset);
        let opts = AgreementOptions {
            runs: 1,
            shift: 0.0,
            turn: 0.0,
            seed: 0,
        };
        let a = label_agreement(&dataset, &scenes[..1], &opts, &|| {}).unwrap();
        assert_eq!(a.all.samples, scenes[0].targets);
        assert_eq!(a.all.unanimous, a.all.samples);
        let c = a.all.one_run;
        assert_eq!(c.false_positive + c.false_negative, 0, "{c:?}");
        assert_eq!(a.all.majority, a.all.one_run);
    }

    #[test]
    fn perturbations_are_bounded_and_reproducible() {
        let boxes = vec![(
            1,
            OrientedBox::axis_aligned(
                nalgebra::Point3::new(0.1, 0.1, 0.05),
                Vector3::new(0.1, 0.08, 0.1),
            ),
        )];
        let opts = AgreementOptions::default();
        let draw = |s| perturb(&boxes, &opts, &mut ChaCha8Rng::seed_from_u64(s));
        assert_eq!(draw(4), draw(4));
        assert_ne!(draw(4), draw(5));
        for s in 0..50 {
            let b = draw(s)[0].1;
            let d = b.center - boxes[0].1.center;
            assert!(d.amax() <= opts.shift + 1e-12, "{d:?}");
            assert!(b.rotation.angle_to(&boxes[0].1.rotation) <= opts.turn + 1e-9);
        }
    }

    #[test]
    fn an_even_number_of_runs_is_refused() {
        let dataset = small();
        let opts = AgreementOptions {
            runs: 2,
            ..AgreementOptions::default()
        };
        let err = label_agreement(&dataset, &plan(&dataset)[..1], &opts, &|| {}).unwrap_err();
        assert!(err.to_string().contains("--runs"), "{err}");
    }
}
