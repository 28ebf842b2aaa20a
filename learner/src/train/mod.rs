//! Training: the flags and config files of `learner train`, the two trainers and the
//! supervisor of the multi-process system.
//!
//! - [`flags`]: every flag of `learner train`, declared once; `--config FILE`;
//!   resolution into the run's `RunConfig` (config.json). [`train_command`] runs it.
//! - [`common`]: what both trainers share (episode window, learner config, progress line).
//! - [`serial`]: the single-process trainer (reference and baseline).
//! - [`serve`]: `learner serve`, the learner process of the multi-process system:
//!   set-up, the update step and a short event loop; [`intake`] turns the received
//!   messages into update batches.
//! - [`supervisor`]: `learner train`, starts and restarts the learner and actor processes.
//! - [`persistence`]: resume, periodic checkpoints and selection snapshots (both trainers).

/// `println!` that never panics. The learner's stdout is a pipe to the supervisor,
/// and once the supervisor is gone (killed) every write fails with EPIPE. The learner
/// then carries on to its clean stop (the kernel sends it SIGTERM when the supervisor
/// dies, `PR_SET_PDEATHSIG`) and writes its final checkpoint, instead of panicking
/// in `println!`; the lines nobody can read are dropped.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

pub mod common;
pub mod flags;
pub mod intake;
pub mod persistence;
pub mod serial;
pub mod serve;
pub mod supervisor;

/// `learner train`: the serial trainer in this process, or the supervisor of the
/// multi-process system.
pub fn train_command(train: &flags::TrainCommand) -> anyhow::Result<()> {
    if train.serial {
        let (cfg, _lock) = flags::new_or_resumed(
            &train.args,
            train.resume.as_deref(),
            "learner train --serial",
        )?;
        let shutdown = runtime::transport::ShutdownFlag::install()?;
        let summary = serial::train_serial(&cfg, true, Some(&shutdown))?;
        if summary.interrupted {
            anyhow::bail!(
                "interrupted at {} frames; continue with: learner train --serial --resume {}",
                summary.frames,
                cfg.run_dir.display()
            );
        }
        return Ok(());
    }
    let options = supervisor::SupervisorOptions {
        actors: train.actors,
        listen: train.listen.clone(),
        actor_gradients: train.actor_gradients,
        resume: train.resume.clone(),
        skip_eval: train.skip_eval,
    };
    supervisor::train_supervised(&train.args, &options)?;
    Ok(())
}
