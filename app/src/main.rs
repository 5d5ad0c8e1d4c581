//! `cairn`: the workbench (with no command, or `cairn open`) and the command line. Scripts and CI
//! rely on its command names and JSON fields, so they change only by addition; this binary is the
//! only place that turns core errors into exit codes and one-line messages.

mod dispatch;
mod import;
mod inspect;
mod model;
mod plan;
mod progress;
mod recording;
mod scenes;
mod support;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

// Heatmaps and images are megabyte-sized buffers allocated and freed by the dozen per scene; the
// system allocator hands each back to the kernel and page-faults it in again.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "cairn",
    version,
    about = "See and correct a robot's extraction plan before it runs"
)]
struct Cli {
    /// Without a command, the workbench opens on the built-in default scene.
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Record scenes (and plans) for the Rerun viewer: to an .rrd file, or live.
    Record(recording::RecordArgs),
    /// Open the workbench on a scene folder, optionally with a plan.
    Open {
        /// Scene folder.
        scene: PathBuf,
        /// A plan to load (PLAN.json).
        #[arg(long)]
        plan: Option<PathBuf>,
    },
    /// Build a scene from a BOXES.json list: settle, render, compute ground truth.
    Build(scenes::BuildArgs),
    /// Generate a random scene in one of the papers' arrangements.
    Generate(scenes::GenerateArgs),
    /// Import a recorded frame (depth image or MCAP recording): segment the objects, write a
    /// scene folder.
    Import(import::ImportArgs),
    /// Score segmentation on generated scenes with sensor noise: mask IoU, object counts, box
    /// errors, arrangement classes.
    EvalSegmentation(import::EvalSegmentationArgs),
    /// Write a training dataset for the learned collapse predictor: generated scenes, collapse
    /// labels from the physics twin.
    Dataset(model::DatasetArgs),
    /// Score the learned collapse model on a dataset split: pixel accuracy, IoU, precision.
    EvalModel(model::EvalModelArgs),
    /// How repeatable the dataset's collapse labels are: the twin run again on scenes whose
    /// boxes moved by a millimetre or less, scored against the labels.
    EvalLabels(model::EvalLabelsArgs),
    /// Infer support relations and a safe extraction order with a collapse predictor.
    Support(support::SupportArgs),
    /// Precision and recall of a predictor's relations against scenes' ground truth.
    Eval(support::EvalArgs),
    /// Write the collapse heatmap for pulling out one object.
    Predict(support::PredictArgs),
    /// Plan a task: extract a target or clear the shelf.
    Plan(plan::PlanArgs),
    /// Run a plan in the physics twin and report what moved at each step.
    Simulate(plan::SimulateArgs),
    /// Placement candidates for a new object beside or on the objects (paper 001 eqs. 2-4).
    Candidates(plan::CandidatesArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The reference robot executor: takes approved plans over HTTP and runs them in the twin.
    RobotSim(dispatch::RobotSimArgs),
    /// Approve a plan: write its approved-plan envelope (scene hash, operator, plan hash).
    Approve(dispatch::ApproveArgs),
    /// Send an approved plan to the robot (through the outbox, with retries).
    Send(dispatch::SendArgs),
    /// A sent plan's status and per-step progress.
    Status(dispatch::StatusArgs),
    /// Abort a sent plan (after its current step if it is running).
    Abort(dispatch::StatusArgs),
    /// Show a scene's objects and ground-truth support relations.
    Inspect {
        /// Scene folder.
        scene: PathBuf,
        /// Print one JSON document instead of a table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Each extraction planner's success rate in the physics twin over generated scenes.
    Planners(plan::BenchPlannersArgs),
    /// The robot API under load: submissions from concurrent clients on loopback.
    Robot(dispatch::BenchRobotArgs),
    /// Importing a frame, and the point-cloud stages on its cloud (voxel grid, RANSAC,
    /// clustering).
    Import(import::BenchImportArgs),
    /// The learned collapse predictor: milliseconds per heatmap and per scene.
    Predict(model::BenchPredictArgs),
}

/// Rust starts programs with SIGPIPE ignored, which turns `cairn eval ... | head` into a panic in
/// `println!` once `head` has read enough; the default action ends the process as it ends any
/// other command-line tool. Sockets are unaffected: the standard library sends with
/// MSG_NOSIGNAL.
fn end_quietly_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default has no preconditions; no handler
    // runs Rust code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            // Keep the contract of one `error:` line; clap's usage hint follows on later lines.
            let text = e.render().to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            return ExitCode::from(2);
        }
    };
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("CAIRN_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    let result = match cli.command {
        None => cairn_app::workbench::run(None, None),
        // The cell's server keeps running when a client goes away; every other command prints
        // and ends, and ends quietly when whoever reads it stops reading.
        Some(command @ Command::RobotSim(_)) => run(command),
        Some(command) => {
            end_quietly_on_closed_pipe();
            run(command)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line, the whole chain of causes: scripts grep it, people read it.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Open { scene, plan } => cairn_app::workbench::run(Some(scene), plan),
        Command::Build(args) => scenes::build(&args),
        Command::Generate(args) => scenes::generate(&args),
        Command::Import(args) => import::import(&args),
        Command::EvalSegmentation(args) => import::eval_segmentation(&args),
        Command::Bench(BenchCommand::Import(args)) => import::bench_import(&args),
        Command::Bench(BenchCommand::Predict(args)) => model::bench_predict(&args),
        Command::Inspect { scene, json } => inspect::run(&scene, json),
        Command::Dataset(args) => model::dataset(&args),
        Command::EvalModel(args) => model::eval_model(&args),
        Command::EvalLabels(args) => model::eval_labels(&args),
        Command::Support(args) => support::support(&args),
        Command::Eval(args) => support::eval(&args),
        Command::Predict(args) => support::predict(&args),
        Command::Plan(args) => plan::plan(&args),
        Command::Simulate(args) => plan::simulate(&args),
        Command::Bench(BenchCommand::Planners(args)) => plan::bench_planners(&args),
        Command::Candidates(args) => plan::candidates(&args),
        Command::Record(args) => recording::run(&args),
        Command::RobotSim(args) => dispatch::robot_sim(&args),
        Command::Approve(args) => dispatch::approve(&args),
        Command::Send(args) => dispatch::send(&args),
        Command::Status(args) => dispatch::status(&args),
        Command::Abort(args) => dispatch::abort(&args),
        Command::Bench(BenchCommand::Robot(args)) => dispatch::bench_robot(&args),
    }
}
