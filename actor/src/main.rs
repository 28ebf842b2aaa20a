//! `actor --run-dir DIR --id K [--max-idle-s S]`: one actor process of a training run.
//! Reads `DIR/config.json`, joins the run's services and streams trajectories until
//! SIGINT/SIGTERM (exit 0) or until no learner took one for `--max-idle-s` (exit 3);
//! any error exits 1 with the message on stderr.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;

use actor::{ActorOptions, DEFAULT_MAX_IDLE, run_actor};
use runtime::transport::ShutdownFlag;

/// One actor process of a priornav training run (started by `learner train`, or by
/// hand to join a running training).
#[derive(Debug, Parser)]
#[command(name = "actor", version)]
struct Args {
    /// Run directory holding the run's `config.json`.
    #[arg(long)]
    run_dir: PathBuf,
    /// This actor's id (labels its trajectories and seeds its environments).
    #[arg(long)]
    id: u32,
    /// Give up (exit code 3) after this many seconds without a learner.
    #[arg(long, default_value_t = DEFAULT_MAX_IDLE.as_secs_f64())]
    max_idle_s: f64,
}

fn run(args: &Args) -> Result<u8> {
    // Signals first, before any iceoryx2 resource exists.
    let shutdown = ShutdownFlag::install().context("installing signal handlers")?;
    if !(args.max_idle_s.is_finite() && args.max_idle_s > 0.0) {
        bail!(
            "--max-idle-s must be a positive number of seconds, got {}",
            args.max_idle_s
        );
    }
    let cfg = runtime::run_dir::RunDir::new(&args.run_dir).read_config()?;
    let options = ActorOptions {
        max_idle: Duration::from_secs_f64(args.max_idle_s),
        ..ActorOptions::default()
    };
    let report = run_actor(&cfg, args.id, &options, &shutdown)
        .with_context(|| format!("actor {} of {}", args.id, args.run_dir.display()))?;
    Ok(report.exit.exit_code())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(error) => {
            eprintln!("actor: error: {}", sim::error_text::error_text(&error));
            ExitCode::from(1)
        }
    }
}
