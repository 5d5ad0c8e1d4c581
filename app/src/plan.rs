//! `cairn plan` and `cairn simulate`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use cairn_core::plan::pack::{Bin, PackConfig, plan_pack};
use cairn_core::plan::planners::{
    ClearPlanner, ExtractPlanner, PlannerConfig, plan_clear, plan_extract,
};
use cairn_core::plan::replenish::{ReplenishRequest, plan_replenish};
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
    /// The new object's front-view size, W x H in mm (with --task replenish).
    #[arg(long, value_parser = parse_size)]
    size: Option<(f64, f64)>,
    /// The new object's depth into the shelf, mm (with --task replenish).
    #[arg(long, default_value_t = 80.0, value_parser = crate::args::millimetres)]
    depth: f64,
    /// The gripper fingers' thickness g, mm (with --task replenish).
    #[arg(long, default_value_t = 10.0, value_parser = crate::args::millimetres_or_zero)]
    margin: f64,
    /// Replenish without consulting collapse prediction: move whatever is in the way unchecked
    /// (paper 001's comparison).
    #[arg(long)]
    unchecked: bool,
    /// The goal bin (with --task pack): `{"origin": [x, y, z], "size": [w, d, h], "wall": t}` in
    /// mm, origin at the inner front-left-bottom corner.
    #[arg(long)]
    bin: Option<PathBuf>,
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
    let bin = match (&args.task, &args.bin) {
        (TaskName::Pack, Some(path)) => Some(Bin::load(path, &scene)?),
        (TaskName::Pack, None) => bail!("--task pack needs --bin BIN.json"),
        _ => None,
    };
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
                .map_err(anyhow::Error::from)
        }
        TaskName::Clear => {
            let planner = match args.planner {
                PlannerName::MultiStep => ClearPlanner::MultiStep,
                PlannerName::HeightOrder => ClearPlanner::HeightOrder,
                PlannerName::GraspOrder => ClearPlanner::GraspOrder,
                other => bail!(
                    "--planner {} extracts one target; clear with multi-step, grasp-order or height-order",
                    planner_flag(other)
                ),
            };
            plan_clear(&scene, &name, planner, predictor.as_ref(), &config)
                .map_err(anyhow::Error::from)
        }
        TaskName::Replenish => {
            let Some((w, h)) = args.size else {
                bail!("--task replenish needs --size WxH");
            };
            let request = ReplenishRequest {
                width: w,
                height: h,
                depth: args.depth,
                margin: args.margin,
            };
            let consulted = (!args.unchecked).then_some(predictor.as_ref());
            plan_replenish(&scene, &name, &request, consulted, &config).map_err(anyhow::Error::from)
        }
        TaskName::Pack => {
            let bin = bin.expect("loaded above for --task pack");
            let order = match args.planner {
                PlannerName::MultiStep => ClearPlanner::MultiStep,
                PlannerName::GraspOrder => ClearPlanner::GraspOrder,
                PlannerName::HeightOrder => ClearPlanner::HeightOrder,
                other => bail!(
                    "--planner {} extracts one target; pack in the order of multi-step, \
                     grasp-order or height-order",
                    planner_flag(other)
                ),
            };
            plan_pack(
                &scene,
                &name,
                &bin,
                order,
                predictor.as_ref(),
                &config,
                &PackConfig::default(),
            )
            .map_err(anyhow::Error::from)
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
        let mut doc =
            json!({"success": report.success, "steps": steps, "remaining": report.remaining});
        if let Some(p) = &report.pack {
            doc["pack"] = json!({
                "goals": p.goals,
                "filled": p.filled,
                "unoccupied_volume": (p.unoccupied * 1e4).round() / 1e4,
            });
        }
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
        if let Some(p) = &report.pack {
            println!(
                "bin: {} of {} goal poses filled, {:.1} % of the goal volume unoccupied",
                p.filled,
                p.goals,
                p.unoccupied * 100.0
            );
        }
        println!("{}", if report.success { "success" } else { "failure" });
    }
    Ok(())
}

#[derive(Args)]
pub struct BenchPlannersArgs {
    /// Number of generated scenes.
    #[arg(long, default_value_t = 200, value_parser = crate::args::count())]
    scenes: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The collapse predictor the planners consult.
    #[arg(long, value_enum, default_value = "geometric")]
    predictor: PredictorName,
    /// Print one JSON document instead of a table.
    #[arg(long)]
    json: bool,
}

/// Success rates the papers report, for the table.
const PAPER_FIGURES: [(&str, &str); 4] = [
    (
        "multi-step",
        "91.2 % (paper 000 Table 3, real robot, 3-10 objects)",
    ),
    (
        "single-step",
        "85.0 % / 65.0 % (paper 000 Table 3, 3-5 / 10 objects)",
    ),
    (
        "replenish",
        "68.0 %: 84.0 shelved, 57.5 stacked, 30.0 random (paper 001 Table 2)",
    ),
    (
        "replenish unchecked",
        "44.0 %: 60.0 shelved, 50.0 stacked, 0.0 random (paper 001 Table 2)",
    ),
];

pub fn bench_planners(args: &BenchPlannersArgs) -> Result<()> {
    use cairn_core::plan::benchmark::{BenchOptions, run};
    let predictor = args.predictor.build()?;
    let opts = BenchOptions {
        scenes: args.scenes,
        seed: args.seed,
        ..BenchOptions::default()
    };
    let bar = indicatif::ProgressBar::new(args.scenes as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} scenes ({elapsed}, about {eta} left)",
        )
        .expect("static template is valid"),
    );
    let start = std::time::Instant::now();
    let report = run(&opts, predictor.as_ref(), &|| bar.inc(1));
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if args.json {
        let planners: Vec<_> = report
            .planners
            .iter()
            .map(|p| {
                json!({
                    "name": p.planner.name(),
                    "task": p.planner.task(),
                    "success_rate": (p.success_rate() * 1e4).round() / 1e4,
                    "mean_steps": (p.mean_steps * 100.0).round() / 100.0,
                    "mean_planning_ms": (p.mean_planning_ms * 10.0).round() / 10.0,
                    "successes": p.successes,
                    "no_plan": p.no_plan,
                    "by_arrangement": p.by_arrangement.iter().map(|(a, ok, n)| {
                        json!({"arrangement": a, "successes": ok, "scenes": n})
                    }).collect::<Vec<_>>(),
                    "variants": p.variants,
                })
            })
            .collect();
        let doc = json!({
            "scenes": report.scenes,
            "skipped": report.skipped,
            "predictor": predictor.name(),
            "seconds": (seconds * 10.0).round() / 10.0,
            "planners": planners,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} scenes ({} skipped), predictor {}, {:.0} s\n",
            report.scenes,
            report.skipped,
            predictor.name(),
            seconds
        );
        println!(
            "{:<20} {:>8} {:>8} {:>7} {:>10}  {:>22}   papers",
            "planner", "success", "no plan", "steps", "plan (ms)", "shelved/stacked/random"
        );
        for p in &report.planners {
            let name = p.planner.name();
            let paper = PAPER_FIGURES
                .iter()
                .find(|(n, _)| *n == name)
                .map_or("-", |(_, f)| f);
            let rate = |ok: usize, n: usize| {
                if n == 0 {
                    "-".to_string()
                } else {
                    format!("{:.0}", ok as f64 / n as f64 * 100.0)
                }
            };
            let split: Vec<String> = p
                .by_arrangement
                .iter()
                .map(|(_, ok, n)| rate(*ok, *n))
                .collect();
            println!(
                "{:<20} {:>7.1}% {:>8} {:>7.2} {:>10.1}  {:>22}   {paper}",
                name,
                p.success_rate() * 100.0,
                p.no_plan,
                p.mean_steps,
                p.mean_planning_ms,
                split.join(" / ")
            );
        }
        for p in report.planners.iter().filter(|p| p.variants.len() > 1) {
            let made: Vec<String> = p.variants.iter().map(|(v, n)| format!("{v} {n}")).collect();
            println!("{}: plans made by {}", p.planner.name(), made.join(", "));
        }
    }
    Ok(())
}

#[derive(Args)]
pub struct CandidatesArgs {
    /// Scene folder.
    scene: PathBuf,
    /// The new object's front-view size, W x H in mm (for example 60x120).
    #[arg(long, value_parser = parse_size)]
    size: (f64, f64),
    /// The gripper fingers' thickness g, mm.
    #[arg(long, default_value_t = 10.0, value_parser = crate::args::millimetres_or_zero)]
    margin: f64,
    /// Print one JSON document instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn parse_size(text: &str) -> Result<(f64, f64), String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH in millimetres, such as 60x120, got '{text}'"))?;
    let side = |part: &str, name: &str| {
        crate::args::millimetres(part).map_err(|e| format!("{name} of '{text}': {e}"))
    };
    Ok((side(w, "width")?, side(h, "height")?))
}

pub fn candidates(args: &CandidatesArgs) -> Result<()> {
    use cairn_core::plan::replenish::{arrangement, candidates};
    if !(args.margin.is_finite() && args.margin >= 0.0) {
        bail!(
            "--margin must be a non-negative number of mm, got {}",
            args.margin
        );
    }
    let scene = scene::load(&args.scene)?;
    let missing = scene.objects_without_boxes();
    if !missing.is_empty() {
        bail!(
            "{}: objects {missing:?} have no 3D box; placement candidates need them",
            args.scene.display()
        );
    }
    let (w, h) = args.size;
    let objects = arrangement(&scene);
    let found = candidates(&scene, w, h, args.margin);
    let round = |a: [f64; 4]| a.map(|v| (v * 1000.0).round() / 1000.0);
    if args.json {
        let doc = json!({
            "objects": objects.iter().map(|(id, b, class)| json!({
                "id": id, "box": round(b.as_array()), "class": class.name(),
            })).collect::<Vec<_>>(),
            "candidates": found.iter().map(|c| json!({
                "object": c.object, "side": c.side.name(), "box": round(c.area.as_array()),
                "free": c.free, "inside": c.inside,
            })).collect::<Vec<_>>(),
            "y": "down from the shelf's top board",
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("front view, mm, (centre x, centre y, w, h), y down from the top board");
        for (id, b, class) in &objects {
            let [x, y, bw, bh] = b.as_array();
            println!("  object {id:>3}  {class:<18}  ({x:.1}, {y:.1}, {bw:.1}, {bh:.1})");
        }
        for c in &found {
            let [x, y, cw, ch] = c.area.as_array();
            let state = match (c.free, c.inside) {
                (true, true) => "free",
                (false, true) => "occupied",
                (_, false) => "outside",
            };
            println!(
                "  {:<5} of {:>3}  ({x:.1}, {y:.1}, {cw:.1}, {ch:.1})  {state}",
                c.side.name(),
                c.object
            );
        }
    }
    Ok(())
}
