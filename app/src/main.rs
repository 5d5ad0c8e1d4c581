//! `cairn`: the workbench (with no command, or `cairn open`) and the command line. Scripts and CI
//! rely on its command names and JSON fields, so they change only by addition; this binary is the
//! only place that turns core errors into exit codes and one-line messages.

mod args;
mod correct;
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
    /// Correct a scene's segmentation (merge, split, erase, paint, delete, label) from a list
    /// of corrections; the scene keeps who made each and when.
    Correct(correct::CorrectArgs),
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
        Command::Correct(args) => correct::run(&args),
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

#[cfg(test)]
mod tests {
    //! Every option of every command, fed the values a careless script or a fuzzer would give:
    //! parsing refuses them with a message that names the option, or takes a value the command
    //! can work with. Never a panic.

    use std::any::TypeId;

    use clap::{Arg, CommandFactory, Parser};
    use proptest::prelude::*;

    use super::Cli;

    /// Integer options where any whole number is meaningful: seeds, and indices that the
    /// command checks against the file it reads.
    const ANY_WHOLE_NUMBER: &[&str] = &["seed", "noise", "frame", "time", "worst"];

    /// Each leaf command's path from the root (`["bench", "robot"]`) and its clap definition.
    fn leaves() -> Vec<(Vec<String>, clap::Command)> {
        fn walk(
            path: Vec<String>,
            cmd: &clap::Command,
            out: &mut Vec<(Vec<String>, clap::Command)>,
        ) {
            if cmd.has_subcommands() {
                // clap's own `help` command answers with text, not a parse.
                for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
                    let mut p = path.clone();
                    p.push(sub.get_name().to_owned());
                    walk(p, sub, out);
                }
            } else {
                out.push((path, cmd.clone()));
            }
        }
        let mut root = Cli::command();
        root.build();
        let mut out = Vec::new();
        walk(Vec::new(), &root, &mut out);
        out
    }

    fn takes_value(arg: &Arg) -> bool {
        arg.get_num_args().is_some_and(|n| n.takes_values())
            && !matches!(arg.get_id().as_str(), "help" | "version")
    }

    /// Whether `arg`'s value parser takes `value`.
    fn accepts(arg: &Arg, value: &str) -> bool {
        let alone = clap::Command::new("alone").no_binary_name(true).arg(
            Arg::new("value")
                .required(true)
                .value_parser(arg.get_value_parser().clone()),
        );
        alone.try_get_matches_from([value]).is_ok()
    }

    /// A value `arg` takes, from a few that cover Cairn's kinds of argument.
    fn sample_value(path: &[String], arg: &Arg) -> String {
        let mut candidates = ["x", "1", "60x120", "0/1", "shelved"]
            .map(String::from)
            .to_vec();
        candidates.extend(
            arg.get_possible_values()
                .first()
                .map(|v| v.get_name().to_owned()),
        );
        candidates
            .into_iter()
            .find(|v| accepts(arg, v))
            .unwrap_or_else(|| panic!("no sample value for {path:?} {}", arg.get_id()))
    }

    fn push_arg(argv: &mut Vec<String>, arg: &Arg, value: String) {
        if let Some(long) = arg.get_long() {
            argv.push(format!("--{long}"));
        }
        argv.push(value);
    }

    /// The command's path and a valid value for each required argument but `except`, and for
    /// each that the parse then says is missing (`--out` unless `--connect`).
    fn base_argv(path: &[String], cmd: &clap::Command, except: &Arg) -> Vec<String> {
        let mut argv = vec!["cairn".to_owned()];
        argv.extend(path.iter().cloned());
        for arg in cmd
            .get_arguments()
            .filter(|a| a.is_required_set() && a.get_id() != except.get_id())
        {
            push_arg(&mut argv, arg, sample_value(path, arg));
        }
        for _ in 0..4 {
            let Err(e) = Cli::try_parse_from(&argv) else {
                break;
            };
            if e.kind() != clap::error::ErrorKind::MissingRequiredArgument {
                break;
            }
            let Some(clap::error::ContextValue::Strings(missing)) =
                e.get(clap::error::ContextKind::InvalidArg)
            else {
                break;
            };
            for name in missing.clone() {
                let long = name
                    .split_whitespace()
                    .next()
                    .unwrap_or("")
                    .trim_start_matches('-');
                if let Some(arg) = cmd
                    .get_arguments()
                    .find(|a| a.get_long() == Some(long) && a.get_id() != except.get_id())
                {
                    push_arg(&mut argv, arg, sample_value(path, arg));
                }
            }
        }
        argv
    }

    fn parse_with(
        path: &[String],
        cmd: &clap::Command,
        arg: &Arg,
        value: &str,
    ) -> Result<(), String> {
        let mut argv = base_argv(path, cmd, arg);
        if let Some(long) = arg.get_long() {
            argv.push(format!("--{long}={value}"));
        } else {
            argv.push(value.to_owned());
        }
        Cli::try_parse_from(&argv)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    fn is_float(arg: &Arg) -> bool {
        let id = arg.get_value_parser().type_id();
        id == TypeId::of::<f64>() || id == TypeId::of::<f32>() || id == TypeId::of::<(f64, f64)>()
    }

    fn is_integer(arg: &Arg) -> bool {
        let id = arg.get_value_parser().type_id();
        [
            TypeId::of::<usize>(),
            TypeId::of::<u32>(),
            TypeId::of::<u64>(),
        ]
        .iter()
        .any(|t| id == *t)
    }

    #[test]
    fn every_command_parses_with_its_required_arguments_alone() {
        for (path, cmd) in leaves() {
            let none = Arg::new("no such argument");
            let argv = base_argv(&path, &cmd, &none);
            if let Err(e) = Cli::try_parse_from(&argv) {
                panic!("{argv:?}: {e}");
            }
        }
    }

    #[test]
    fn numeric_options_refuse_nan_infinity_and_out_of_range_values_by_name() {
        let mut checked = 0;
        for (path, cmd) in leaves() {
            for arg in cmd.get_arguments().filter(|a| takes_value(a)) {
                let name = arg.get_long().map(|l| format!("--{l}")).unwrap_or_default();
                let mut hostile = vec![
                    "NaN",
                    "inf",
                    "-inf",
                    "-1",
                    "",
                    "1e400",
                    "18446744073709551616",
                ];
                if is_float(arg) {
                    hostile.extend(["1e308", "-1e308", "nanxnan", "1e308x1e308", "-5x10", "0x0"]);
                } else if is_integer(arg) {
                    if !ANY_WHOLE_NUMBER.contains(&arg.get_id().as_str()) {
                        hostile.push("18446744073709551615");
                    }
                } else {
                    continue;
                }
                for value in hostile {
                    match parse_with(&path, &cmd, arg, value) {
                        Ok(()) => panic!("{path:?} {name}={value:?} was accepted"),
                        Err(e) => assert!(e.contains(&name), "{path:?} {name}={value:?}: {e}"),
                    }
                }
                checked += 1;
            }
        }
        // Every numeric option of the contract is here: a refactor that drops their parsers
        // would not pass unnoticed by checking none.
        assert!(checked >= 40, "only {checked} numeric options found");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Random text, numbers and bytes into every option: an answer, never a panic, and an
        /// accepted number is finite.
        #[test]
        fn any_value_for_any_option_is_answered_without_a_panic(
            text in prop_oneof![
                any::<f64>().prop_map(|v| v.to_string()),
                any::<i64>().prop_map(|v| v.to_string()),
                any::<u64>().prop_map(|v| v.to_string()),
                "\\PC{0,12}",
                "[0-9x.eE+-]{0,10}",
            ],
        ) {
            for (path, cmd) in leaves() {
                for arg in cmd.get_arguments().filter(|a| takes_value(a)) {
                    let parsed = parse_with(&path, &cmd, arg, &text);
                    if parsed.is_ok() && is_float(arg) {
                        let finite = text.split(['x', 'X']).all(|p| p.trim().parse::<f64>().is_ok_and(f64::is_finite));
                        prop_assert!(finite, "{:?} {} took {:?}", path, arg.get_id(), text);
                    }
                }
            }
        }
    }
}
