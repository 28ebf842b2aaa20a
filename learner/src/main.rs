//! `learner`: train and evaluate visual semantic navigation agents.
//!
//! Thin binary: flags are parsed here; the work lives in the `learner` library.

use anyhow::Result;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "learner",
    version,
    about = "Train and evaluate scene-priors navigation agents"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a model: a supervisor starts 1 learner and N actor processes (restarting
    /// any that die); `--serial` runs actors and learner in this one process instead.
    Train(Box<learner::train::flags::TrainCommand>),
    /// Evaluate a trained run on the paper's four settings (seen/unseen x known/novel).
    Eval(learner::eval::EvalArgs),
    /// Export a run's checkpoint (by default the one model selection chose) as a weights
    /// file: its parameter tensors and config in safetensors (docs/WEIGHTS.md), which
    /// `learner eval --weights` evaluates.
    ExportWeights(learner::weights::ExportWeightsArgs),
    /// Evaluate the random baseline of a room type on the same protocol.
    EvalRandom(learner::eval::RandomBaselineArgs),
    /// Evaluate a scripted oracle (the target's anchor, or a random graph neighbour, as
    /// guide) on the same protocol: the calibration of the anchor world.
    EvalOracle(learner::eval::OracleArgs),
    /// Aggregate evaluation reports into the paper's tables (mean +- std over seeds).
    Table(learner::eval::TableArgs),
    /// Regenerate RESULTS.md from a results directory (written by scripts/reproduce.sh).
    Results(learner::reporting::results::ResultsArgs),
    /// Plot learning curves (SR and SPL vs frames, mean +- std over seeds) of run directories.
    PlotCurves(learner::reporting::plots::PlotCurvesArgs),
    /// Trace one episode of a run's policy (or the random one) and draw it top-down.
    RenderEpisode(learner::reporting::render_command::RenderEpisodeArgs),
    /// Print a model's parameter count and FLOPs per frame.
    ModelInfo(learner::reporting::model_info::ModelInfoArgs),
    /// The multi-process trainer's throughput model: calibrate per-frame costs on one
    /// run's time breakdowns, check them against other runs, predict N cores.
    Scaling(learner::reporting::scaling::ScalingArgs),
    /// The learner process of a multi-process run (started by `learner train`).
    #[command(hide = true)]
    Serve(learner::train::serve::ServeArgs),
}

/// The exit status of a command refused because another process holds the run
/// directory (`EX_TEMPFAIL` of sysexits.h): scripts can tell "busy" from "failed".
const RUN_DIR_BUSY_EXIT: u8 = 75;

fn main() -> ExitCode {
    runtime::diagnostics::install();
    let matches = Cli::command().get_matches();
    let mut cli = Cli::from_arg_matches(&matches).unwrap_or_else(|error| error.exit());
    if let (Command::Train(train), Some(("train", flags))) =
        (&mut cli.command, matches.subcommand())
    {
        // With --config, only the flags typed here override the file.
        train.args.given = learner::train::flags::GivenFlags::from_matches(flags);
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", sim::error_text::error_text(&err));
            if runtime::run_lock::is_busy(&err) {
                // EX_TEMPFAIL: the run directory is another process's for now.
                ExitCode::from(RUN_DIR_BUSY_EXIT)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Lets a closed stdout (`learner table ... | head`) end a report command quietly, as
/// it would any Unix tool, instead of `println!` panicking on the broken pipe. Not for
/// the training commands: they must reach their final checkpoint whatever happens to
/// their terminal.
fn default_sigpipe() {
    // SAFETY: restores the default disposition of one signal before any thread starts;
    // no handler code runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn run(cli: Cli) -> Result<()> {
    if !matches!(cli.command, Command::Train(_) | Command::Serve(_)) {
        default_sigpipe();
    }
    match cli.command {
        Command::Train(train) => learner::train::train_command(&train),
        Command::Eval(args) => learner::eval::command::eval_command_locked(&args).map(|_| ()),
        Command::ExportWeights(args) => learner::weights::export_command(&args),
        Command::EvalRandom(args) => {
            let report = args.run()?;
            print!("{}", learner::eval::report_summary(&report));
            println!("report: {}", args.report_path().display());
            Ok(())
        }
        Command::EvalOracle(args) => {
            let report = args.run()?;
            print!("{}", learner::eval::report_summary(&report));
            println!("report: {}", args.report_path().display());
            Ok(())
        }
        Command::Table(args) => {
            let (plain, _) = args.run()?;
            print!("{plain}");
            Ok(())
        }
        Command::Results(args) => learner::reporting::results::results_command(&args),
        Command::PlotCurves(args) => Ok(learner::reporting::plots::plot_curves(&args)?),
        Command::RenderEpisode(args) => learner::reporting::render_command::render_episode(&args),
        Command::ModelInfo(args) => learner::reporting::model_info::model_info(&args),
        Command::Scaling(args) => learner::reporting::scaling::scaling_command(&args),
        Command::Serve(args) => learner::train::serve::serve(&args).map(|_| ()),
    }
}
