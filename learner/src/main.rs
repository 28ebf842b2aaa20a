//! `learner`: train and evaluate visual semantic navigation agents.
//!
//! Thin binary: flags are parsed here; the work lives in the `learner` library.

use anyhow::Result;
use clap::{Parser, Subcommand};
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

#[derive(clap::Args)]
struct TrainCommand {
    /// Run environments and updates in this one process (the reference trainer).
    #[arg(long)]
    serial: bool,
    #[command(flatten)]
    args: learner::config::TrainArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Train a model. `--serial` runs actors and learner in this one process.
    Train(TrainCommand),
    /// Evaluate a trained run on the paper's four settings (seen/unseen x known/novel).
    Eval(learner::eval::EvalArgs),
    /// Evaluate the random baseline of a room type on the same protocol.
    EvalRandom(learner::eval::RandomBaselineArgs),
    /// Aggregate evaluation reports into the paper's tables (mean +- std over seeds).
    Table(learner::eval::TableArgs),
    /// Plot learning curves (SR and SPL vs frames, mean +- std over seeds) of run directories.
    PlotCurves(learner::plots::PlotCurvesArgs),
    /// Print a model's parameter count and FLOPs per frame.
    ModelInfo(learner::info::ModelInfoArgs),
    /// The learner process of a multi-process run (started by `learner train`).
    #[command(hide = true)]
    Serve(learner::serve::ServeArgs),
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train(train) => {
            let cfg = train.args.resolve().map_err(anyhow::Error::msg)?;
            anyhow::ensure!(
                train.serial,
                "only the serial trainer exists so far: pass --serial"
            );
            learner::serial::train_serial(&cfg, true)?;
            Ok(())
        }
        Command::Eval(args) => learner::evaluate_run::eval_command(&args).map(|_| ()),
        Command::EvalRandom(args) => {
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
        Command::PlotCurves(args) => Ok(learner::plots::plot_curves(&args)?),
        Command::ModelInfo(args) => learner::info::model_info(&args),
        Command::Serve(args) => learner::serve::serve(&args).map(|_| ()),
    }
}
