//! `cairn plan` and `cairn simulate`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use cairn_core::plan::planners::{
    ClearPlanner, ExtractPlanner, PlannerConfig, plan_clear, plan_extract,
};
use cairn_core::plan::simulate::{SimulateOptions, simulate as run_simulation};
use cairn_core::plan::{self, Plan};
use cairn_core::scene::{self, ObjectId};
use clap::{Args, ValueEnum};
use serde_json::json;

use crate::support::PredictorName;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskName {
    /// Take one target out.
    Extract,
    /// Take everything out.
    Clear,
    /// Put a new object on the shelf.
    Replenish,
    /// Pack objects into a goal bin.
    Pack,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerName {
    /// Algorithm 1 of paper 000: the safe extraction order, checked before every pull increment.
    MultiStep,
    /// Algorithm 2 of paper 000: hold the one object the target supports, pull the target.
    Bimanual,
    /// Pull the target directly (paper 000's baseline).
    SingleStep,
    /// Paper 004's grasp order.
    GraspOrder,
    /// Highest object first (paper 002).
    HeightOrder,
}

#[derive(Args)]
pub struct PlanArgs {
    /// Scene folder.
    scene: PathBuf,
    #[arg(long, value_enum)]
    task: TaskName,
    /// The object to extract (with --task extract).
    #[arg(long)]
    target: Option<ObjectId>,
    #[arg(long, value_enum, default_value = "multi-step")]
    planner: PlannerName,
    /// The collapse predictor planning consults.
    #[arg(long, value_enum, default_value = "geometric")]
    predictor: PredictorName,
    /// Where to write the plan.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
pub struct SimulateArgs {
    /// Scene folder.
    scene: PathBuf,
    /// The plan to run.
    plan: PathBuf,
    /// Print one JSON document instead of a summary.
    #[arg(long)]
    json: bool,
}

pub fn plan(args: &PlanArgs) -> Result<()> {
    let scene = scene::load(&args.scene)?;
    let predictor = args.predictor.build()?;
    let config = PlannerConfig::default();
    let name = args.scene.display().to_string();
    let bar = crate::progress::spinner(format!("planning ({:?})", args.planner));
    let made = match args.task {
        TaskName::Extract => {
            let Some(target) = args.target else {
                bail!("--task extract needs --target ID");
            };
            let planner = match args.planner {
                PlannerName::MultiStep => ExtractPlanner::MultiStep,
                PlannerName::Bimanual => ExtractPlanner::Bimanual,
                PlannerName::SingleStep => ExtractPlanner::SingleStep,
                other => bail!(
                    "--planner {} clears a shelf; extract with multi-step, bimanual or single-step",
                    planner_flag(other)
                ),
            };
            plan_extract(&scene, &name, target, planner, predictor.as_ref(), &config)
        }
        TaskName::Clear => {
            let planner = match args.planner {
                PlannerName::MultiStep => ClearPlanner::MultiStep,
                PlannerName::HeightOrder => ClearPlanner::HeightOrder,
                PlannerName::GraspOrder => {
                    bail!(
                        "the grasp-order planner is not available yet (use multi-step or height-order)"
                    )
                }
                other => bail!(
                    "--planner {} extracts one target; clear with multi-step or height-order",
                    planner_flag(other)
                ),
            };
            plan_clear(&scene, &name, planner, predictor.as_ref(), &config)
        }
        TaskName::Replenish | TaskName::Pack => {
            bail!(
                "--task {:?} is not available yet (extract and clear are)",
                args.task
            )
        }
    };
    bar.finish_and_clear();
    let made = made.with_context(|| format!("cannot plan for {}", args.scene.display()))?;
    plan::save(&made, &args.out)?;
    eprint!("{}", plan_summary(&made));
    Ok(())
}

fn planner_flag(p: PlannerName) -> String {
    p.to_possible_value()
        .map(|v| v.get_name().to_string())
        .unwrap_or_default()
}

fn plan_summary(p: &Plan) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} plan ({}), {} steps:",
        p.task.name(),
        p.planner,
        p.steps.len()
    );
    for (i, s) in p.steps.iter().enumerate() {
        let risk = s.max_risk();
        let _ = writeln!(
            out,
            "  {:>2}. {:<8} {:>3} with the {:<5} arm   max risk {:.2}{}",
            i + 1,
            s.action.name(),
            s.object,
            s.arm.to_string(),
            risk,
            if risk > PlannerConfig::default().cp_max {
                "  (!)"
            } else {
                ""
            }
        );
    }
    out
}

pub fn simulate(args: &SimulateArgs) -> Result<()> {
    let scene = scene::load(&args.scene)?;
    let plan = plan::load(&args.plan, &scene)?;
    let bar = crate::progress::spinner(format!("simulating {} steps", plan.steps.len()));
    let report = run_simulation(&scene, &plan, &SimulateOptions::default())
        .with_context(|| format!("cannot simulate {}", args.plan.display()))?;
    bar.finish_and_clear();
    if args.json {
        let steps: Vec<_> = report
            .steps
            .iter()
            .map(|s| {
                json!({
                    "index": s.index,
                    "ok": s.ok,
                    "moved": s.moved.iter().map(|(id, _)| *id).collect::<Vec<_>>(),
                    "displacement_mm": s.moved.iter()
                        .map(|(id, d)| json!({"object": id, "mm": (d * 1e4).round() / 10.0}))
                        .collect::<Vec<_>>(),
                })
            })
            .collect();
        let doc = json!({"success": report.success, "steps": steps, "remaining": report.remaining});
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        for (s, step) in report.steps.iter().zip(&plan.steps) {
            let what = format!("{} {}", step.action.name(), step.object);
            if s.ok {
                println!("  {:>2}. {what:<12} ok", s.index + 1);
            } else {
                let moved: Vec<String> = s
                    .moved
                    .iter()
                    .map(|(id, d)| format!("{id} ({:.0} mm)", d * 1000.0))
                    .collect();
                println!(
                    "  {:>2}. {what:<12} moved {}",
                    s.index + 1,
                    moved.join(", ")
                );
            }
        }
        println!("{}", if report.success { "success" } else { "failure" });
    }
    Ok(())
}
