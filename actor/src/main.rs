//! `actor --run-dir DIR --id K [--max-idle-s S]`: one actor process of a training run.
//! Reads `DIR/config.json`, joins the run's services and streams trajectories until
//! SIGINT/SIGTERM (exit 0) or until no learner took one for `--max-idle-s` (exit 3);
//! any error exits 1 with the message on stderr.
//!
//! `actor --connect quic/HOST:PORT --run-id ID --credentials FILE --id K [--run-dir DIR]`:
//! the same, as a remote actor of a learner on another host (started with
//! `learner train --listen`); the configuration comes from that learner, DIR (optional)
//! only receives this actor's time breakdown.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;

use actor::{ActorOptions, DEFAULT_MAX_IDLE, RemoteTarget, run_actor, run_remote_actor};
use runtime::transport::ShutdownFlag;

/// One actor process of a priornav training run (started by `learner train`, or by
/// hand to join a running training).
#[derive(Debug, Parser)]
#[command(name = "actor", version)]
struct Args {
    /// Run directory holding the run's `config.json` (a local actor). With --connect:
    /// an optional local directory for this actor's time breakdown.
    #[arg(long, required_unless_present = "connect")]
    run_dir: Option<PathBuf>,
    /// Join a learner on another host over the network instead (its `learner train
    /// --listen` address, e.g. quic/10.0.0.5:7447; tcp/ for a learner listening
    /// unencrypted).
    #[arg(long, value_name = "quic/HOST:PORT", requires_all = ["run_id", "credentials"])]
    connect: Option<String>,
    /// With --connect: the run the learner must be training (printed by `learner train
    /// --listen`).
    #[arg(long, requires = "connect")]
    run_id: Option<String>,
    /// With --connect: a copy of the run's `remote-credentials` file (for a quic/ run,
    /// copied after its learner has listened on quic/: it then carries the run's
    /// certificates).
    #[arg(long, requires = "connect")]
    credentials: Option<PathBuf>,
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
    let options = ActorOptions {
        max_idle: Duration::from_secs_f64(args.max_idle_s),
        ..ActorOptions::default()
    };
    let report = match (
        &args.connect,
        &args.run_id,
        &args.credentials,
        &args.run_dir,
    ) {
        (Some(endpoint), Some(run_id), Some(credentials), local_dir) => {
            runtime::transport::ServiceNames::for_run(run_id)?;
            let transport = remote::session::check_endpoint(endpoint)?;
            let credentials_file = credentials;
            let credentials = remote::Credentials::read(credentials_file)?;
            if transport == remote::Transport::Quic && credentials.tls.is_none() {
                bail!(
                    "{endpoint} is quic/ but {} has no TLS part: copy the run's remote-credentials again after its learner has listened on quic/",
                    credentials_file.display()
                );
            }
            if transport == remote::Transport::Tcp {
                eprintln!("actor {}: {endpoint}: {}", args.id, transport.description());
            }
            let target = RemoteTarget {
                endpoint: endpoint.clone(),
                run_id: run_id.clone(),
                credentials,
                local_dir: local_dir.clone(),
            };
            run_remote_actor(&target, args.id, &options, &shutdown)
                .with_context(|| format!("remote actor {} of {endpoint}", args.id))?
        }
        (None, _, _, Some(run_dir)) => {
            let cfg = runtime::run_dir::RunDir::new(run_dir).read_config()?;
            run_actor(&cfg, args.id, &options, &shutdown)
                .with_context(|| format!("actor {} of {}", args.id, run_dir.display()))?
        }
        // clap's requires / required_unless_present rule the rest out.
        _ => bail!("give --run-dir DIR, or --connect with --run-id and --credentials"),
    };
    Ok(report.exit.exit_code())
}

fn main() -> ExitCode {
    runtime::diagnostics::install();
    let args = Args::parse();
    match run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(error) => {
            eprintln!("actor: error: {}", sim::error_text::error_text(&error));
            ExitCode::from(1)
        }
    }
}
