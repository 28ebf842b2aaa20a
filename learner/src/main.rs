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

#[derive(Subcommand)]
enum Command {
    /// Print a model's parameter count and FLOPs per frame.
    ModelInfo(learner::info::ModelInfoArgs),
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
        Command::ModelInfo(args) => learner::info::model_info(&args),
    }
}
