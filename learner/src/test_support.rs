//! Helpers for the crate's unit tests outside `train` (compiled only for tests).

use crate::train::flags::TrainArgs;
use clap::Parser;
use runtime::run_config::RunConfig;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: TrainArgs,
}

/// The run configuration `learner train ARGS` would resolve (`argv[0]` is the command
/// name), as a test's run directory needs it.
pub fn run_config(argv: &[&str]) -> RunConfig {
    Cli::parse_from(argv).args.resolve().unwrap()
}
