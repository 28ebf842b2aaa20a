//! Training: the flags and config files of `learner train`, the two trainers and the
//! supervisor of the multi-process system.
//!
//! - [`flags`]: every training flag, declared once; `--config FILE`; resolution into
//!   the run's `RunConfig` (config.json).
//! - [`common`]: what both trainers share (episode window, learner config, progress line).
//! - [`serial`]: the single-process trainer (reference and baseline).
//! - [`serve`]: `learner serve`, the learner process of the multi-process system.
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
pub mod persistence;
pub mod serial;
pub mod serve;
pub mod supervisor;
