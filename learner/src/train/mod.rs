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

pub mod common;
pub mod flags;
pub mod persistence;
pub mod serial;
pub mod serve;
pub mod supervisor;
