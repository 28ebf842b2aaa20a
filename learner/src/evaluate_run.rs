//! `learner eval`: loads a trained run (its `config.json` and a checkpoint), rebuilds
//! the exact model it trained, and runs the evaluation protocol on it. The glue
//! between the run directory (files) and [`crate::eval`] (the protocol).

use crate::eval::{self, EvalArgs, EvalReport, ReportIdentity};
use crate::run_dir;
use crate::setup;
use anyhow::{Context, Result, bail};
use shared::checkpoint::Checkpoint;
use shared::model::Policy;
use std::path::Path;

/// A trained policy and its weights, loaded from a run directory.
#[derive(Debug)]
pub struct LoadedRun {
    pub config: crate::config::RunConfig,
    pub policy: Policy<f32>,
    pub params: Vec<f32>,
    pub frames_trained: u64,
    pub checkpoint: std::path::PathBuf,
}

/// Loads `run_dir`'s config and the given checkpoint, or its newest readable one
/// (reporting any newer checkpoint that had to be skipped).
pub fn load_run(run_dir: &Path, checkpoint: Option<&Path>) -> Result<LoadedRun> {
    let config = run_dir::read_config(run_dir)?;
    let model = setup::model_for_run(&config)?;
    let layout_hash = model.layout().layout_hash();
    let (path, ckpt) = match checkpoint {
        Some(path) => (path.to_path_buf(), Checkpoint::read(path, layout_hash)?),
        None => match run_dir::newest_valid_checkpoint(run_dir, layout_hash)? {
            Some((path, ckpt, skipped)) => {
                for skip in skipped {
                    eprintln!("warning: skipping unreadable checkpoint: {}", skip.error);
                }
                (path, ckpt)
            }
            None => bail!("{} has no checkpoint yet", run_dir.display()),
        },
    };
    Ok(LoadedRun {
        frames_trained: ckpt.counters.frames,
        params: ckpt.params,
        policy: Policy::Network(Box::new(model)),
        config,
        checkpoint: path,
    })
}

/// Evaluates a run on the protocol `args` describes; writes and returns the report.
pub fn eval_command(args: &EvalArgs) -> Result<EvalReport> {
    let run = load_run(&args.run_dir, args.checkpoint.as_deref())?;
    let env_config = setup::env_config(run.config.with_stop);
    let protocol = args.protocol.protocol(run.config.world_seed)?;
    let identity = ReportIdentity::trained(run.config.model, run.config.seed, run.frames_trained);
    let report = eval::evaluate_policy_settings(
        &run.policy,
        &run.params,
        run.config.room,
        &args.settings(),
        &env_config,
        &protocol,
        identity,
    )
    .with_context(|| format!("evaluating {}", run.checkpoint.display()))?;
    let path = args.report_path();
    report.save(&path)?;
    println!("checkpoint {}", run.checkpoint.display());
    print!("{}", eval::report_summary(&report));
    println!("report: {}", path.display());
    Ok(report)
}
