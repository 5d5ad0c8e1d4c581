//! The planner benchmark: each planner on the same generated scenes, judged in the physics twin.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::Plan;
use super::planners::{ClearPlanner, ExtractPlanner, PlannerConfig, plan_clear, plan_extract};
use super::replenish::{ReplenishRequest, plan_replenish};
use super::simulate::{SimulateOptions, simulate};
use crate::collapse::CollapsePredictor;
use crate::scene::{ObjectId, Scene};
use crate::synth::{Arrangement, BuildOptions, GenerateOptions, generate};

/// One planner on one task, as the benchmark runs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchPlanner {
    /// Take the scene's drawn target out.
    Extract(ExtractPlanner),
    /// Take everything out.
    Clear(ClearPlanner),
    /// Put one more of the target's kind on the shelf (paper 001), with or without consulting
    /// collapse prediction.
    Replenish { checked: bool },
}

impl BenchPlanner {
    /// Every planner, extraction first (paper 000 Table 3), then clearing and replenishment
    /// (paper 001 Table 2).
    pub fn all() -> Vec<BenchPlanner> {
        vec![
            BenchPlanner::Extract(ExtractPlanner::MultiStep),
            BenchPlanner::Extract(ExtractPlanner::Bimanual),
            BenchPlanner::Extract(ExtractPlanner::SingleStep),
            BenchPlanner::Clear(ClearPlanner::MultiStep),
            BenchPlanner::Clear(ClearPlanner::GraspOrder),
            BenchPlanner::Clear(ClearPlanner::HeightOrder),
            BenchPlanner::Replenish { checked: true },
            BenchPlanner::Replenish { checked: false },
        ]
    }

    /// The task it runs: `extract`, `clear` or `replenish`.
    pub fn task(self) -> &'static str {
        match self {
            BenchPlanner::Extract(_) => "extract",
            BenchPlanner::Clear(_) => "clear",
            BenchPlanner::Replenish { .. } => "replenish",
        }
    }

    /// Unique among the benchmark's rows: extraction planners by their own name (CLI.md), the
    /// others prefixed with their task.
    pub fn name(self) -> &'static str {
        match self {
            BenchPlanner::Extract(p) => p.name(),
            BenchPlanner::Clear(ClearPlanner::MultiStep) => "clear multi-step",
            BenchPlanner::Clear(ClearPlanner::GraspOrder) => "clear grasp-order",
            BenchPlanner::Clear(ClearPlanner::HeightOrder) => "clear height-order",
            BenchPlanner::Replenish { checked: true } => "replenish",
            BenchPlanner::Replenish { checked: false } => "replenish unchecked",
        }
    }

    fn plan(
        self,
        scene: &Scene,
        target: ObjectId,
        predictor: &dyn CollapsePredictor,
        config: &PlannerConfig,
    ) -> Result<Plan, String> {
        match self {
            BenchPlanner::Extract(p) => plan_extract(scene, "bench", target, p, predictor, config)
                .map_err(|e| e.to_string()),
            BenchPlanner::Clear(p) => {
                plan_clear(scene, "bench", p, predictor, config).map_err(|e| e.to_string())
            }
            BenchPlanner::Replenish { checked } => {
                let request = restock_request(scene, target).ok_or("target has no 3D box")?;
                plan_replenish(
                    scene,
                    "bench",
                    &request,
                    checked.then_some(predictor),
                    config,
                )
                .map_err(|e| e.to_string())
            }
        }
    }
}

/// One more of the target's kind, standing upright: its front-view width and height, its depth,
/// and a 10 mm finger margin.
fn restock_request(scene: &Scene, target: ObjectId) -> Option<ReplenishRequest> {
    let b = super::replenish::planner::upright(&scene.object(target)?.box3d?);
    let (lo, hi) = b.aabb();
    Some(ReplenishRequest {
        width: (hi.x - lo.x) * 1000.0,
        height: (hi.z - lo.z) * 1000.0,
        depth: (hi.y - lo.y) * 1000.0,
        margin: 10.0,
    })
}

#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    pub scenes: usize,
    pub seed: u64,
    /// Objects per scene are drawn from this range (paper 000 Table 3 uses 3 to 10).
    pub min_objects: usize,
    pub max_objects: usize,
    pub width: u32,
    pub height: u32,
    pub planners: Vec<BenchPlanner>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            scenes: 200,
            seed: 1,
            min_objects: 3,
            max_objects: 10,
            // Planning reads heatmaps against masks; a quarter of the pixels changes no decision
            // about boxes this size and makes the benchmark four times cheaper.
            width: 320,
            height: 240,
            planners: BenchPlanner::all(),
        }
    }
}

/// One planner's record over the benchmark.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerRecord {
    pub planner: BenchPlanner,
    /// Scenes where the plan ran in the twin with nothing else moving.
    pub successes: usize,
    /// Scenes where the planner found no plan.
    pub no_plan: usize,
    pub scenes: usize,
    pub mean_steps: f64,
    pub mean_planning_ms: f64,
    /// (arrangement, successes, scenes) for shelved, stacked and random scenes, as paper 001
    /// Table 2 reports them.
    pub by_arrangement: Vec<(&'static str, usize, usize)>,
    /// How many plans each variant of the planner made (replenishment: `simple`, `bimanual`,
    /// `rearrangement`), by the plan's `planner` field.
    pub variants: std::collections::BTreeMap<String, usize>,
}

impl PlannerRecord {
    pub fn success_rate(&self) -> f64 {
        if self.scenes == 0 {
            0.0
        } else {
            self.successes as f64 / self.scenes as f64
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    pub scenes: usize,
    /// Scenes the generator could not make (skipped, with the reason in the log).
    pub skipped: usize,
    pub planners: Vec<PlannerRecord>,
}

struct Outcome {
    planner: usize,
    arrangement: &'static str,
    variant: Option<String>,
    success: bool,
    steps: usize,
    ms: f64,
}

/// The i-th benchmark scene and its target: arrangement, size and disorganization cycle with the
/// seed so that every kind of scene appears. A layout the generator cannot make is redrawn from
/// the same stream, so that the benchmark has as many scenes as asked for.
fn scene_at(opts: &BenchOptions, i: usize) -> Option<(Scene, ObjectId, Arrangement)> {
    let mut rng =
        ChaCha8Rng::seed_from_u64(opts.seed.wrapping_mul(1_000_003).wrapping_add(i as u64));
    let arrangement = [
        Arrangement::Shelved,
        Arrangement::Stacked,
        Arrangement::Random,
    ][i % 3];
    for _ in 0..REDRAWS {
        let objects = rng.random_range(opts.min_objects..=opts.max_objects);
        let disorganized = arrangement != Arrangement::Random && rng.random_bool(0.5);
        let scene = generate(&GenerateOptions {
            arrangement,
            objects,
            seed: rng.random(),
            disorganized,
            build: BuildOptions {
                width: opts.width,
                height: opts.height,
                ..BuildOptions::default()
            },
        });
        match scene {
            Ok(scene) => {
                let target = scene.objects[rng.random_range(0..scene.objects.len())].id;
                return Some((scene, target, arrangement));
            }
            Err(e) => tracing::debug!("benchmark scene {i} redrawn: {e}"),
        }
    }
    tracing::warn!("benchmark scene {i} skipped after {REDRAWS} layouts failed");
    None
}

/// Layouts tried for one benchmark scene.
const REDRAWS: usize = 10;

/// Runs every planner on every scene. `progress` is called once per finished scene.
pub fn run(
    opts: &BenchOptions,
    predictor: &dyn CollapsePredictor,
    progress: &(dyn Fn() + Sync),
) -> BenchReport {
    let config = PlannerConfig::default();
    let sim = SimulateOptions::default();
    let per_scene: Vec<Option<Vec<Outcome>>> = (0..opts.scenes)
        .into_par_iter()
        .map(|i| {
            let result = scene_at(opts, i).map(|(scene, target, arrangement)| {
                opts.planners
                    .iter()
                    .enumerate()
                    .map(|(k, planner)| {
                        let start = Instant::now();
                        let made = planner.plan(&scene, target, predictor, &config);
                        let ms = start.elapsed().as_secs_f64() * 1000.0;
                        let outcome = |success, variant: Option<String>, steps| Outcome {
                            planner: k,
                            arrangement: arrangement.name(),
                            variant,
                            success,
                            steps,
                            ms,
                        };
                        match made {
                            Ok(plan) => {
                                let report = simulate(&scene, &plan, &sim);
                                if let Ok(r) = &report
                                    && !r.success
                                {
                                    let steps: Vec<String> = plan
                                        .steps
                                        .iter()
                                        .zip(&r.steps)
                                        .map(|(s, o)| {
                                            format!(
                                                "{} {} moved {:?}",
                                                s.action.name(),
                                                s.object,
                                                o.moved
                                            )
                                        })
                                        .collect();
                                    tracing::debug!(
                                        scene = i,
                                        target,
                                        planner = planner.name(),
                                        "failed: {}",
                                        steps.join("; ")
                                    );
                                }
                                outcome(
                                    report.is_ok_and(|r| r.success),
                                    Some(plan.planner.clone()),
                                    plan.steps.len(),
                                )
                            }
                            Err(e) => {
                                tracing::debug!(
                                    scene = i,
                                    target,
                                    planner = planner.name(),
                                    "no plan: {e}"
                                );
                                outcome(false, None, 0)
                            }
                        }
                    })
                    .collect()
            });
            progress();
            result
        })
        .collect();
    let done: Vec<&Vec<Outcome>> = per_scene.iter().flatten().collect();
    let planners = opts
        .planners
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let mine: Vec<&Outcome> = done
                .iter()
                .flat_map(|v| v.iter())
                .filter(|o| o.planner == k)
                .collect();
            let planned: Vec<&&Outcome> = mine.iter().filter(|o| o.variant.is_some()).collect();
            let mean = |xs: &[f64]| {
                if xs.is_empty() {
                    0.0
                } else {
                    xs.iter().sum::<f64>() / xs.len() as f64
                }
            };
            let by_arrangement = [
                Arrangement::Shelved,
                Arrangement::Stacked,
                Arrangement::Random,
            ]
            .iter()
            .map(|a| {
                let here: Vec<&&Outcome> =
                    mine.iter().filter(|o| o.arrangement == a.name()).collect();
                (
                    a.name(),
                    here.iter().filter(|o| o.success).count(),
                    here.len(),
                )
            })
            .collect();
            let mut variants = std::collections::BTreeMap::new();
            for v in planned.iter().filter_map(|o| o.variant.clone()) {
                *variants.entry(v).or_insert(0) += 1;
            }
            PlannerRecord {
                planner: *p,
                by_arrangement,
                variants,
                successes: mine.iter().filter(|o| o.success).count(),
                no_plan: mine.len() - planned.len(),
                scenes: mine.len(),
                mean_steps: mean(&planned.iter().map(|o| o.steps as f64).collect::<Vec<_>>()),
                mean_planning_ms: mean(&mine.iter().map(|o| o.ms).collect::<Vec<_>>()),
            }
        })
        .collect();
    BenchReport {
        scenes: done.len(),
        skipped: opts.scenes - done.len(),
        planners,
    }
}
