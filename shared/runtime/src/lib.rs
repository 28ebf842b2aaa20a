//! `runtime`: what the actor and learner processes share besides the math. The
//! zero-copy iceoryx2 transport, the run configuration every process reads, the
//! set-up of environments, task samplers and models from it, rollout collection, and
//! the run directory.
//!
//! This is the plumbing layer: IPC, signals, files. The math it drives lives in the
//! `learning` crate, the world in `sim`.
//!
//! # Layout
//! - [`transport`]: messages, their validation, the mapping between messages and
//!   trajectory batches (both directions), ports, shutdown.
//! - [`run_config`]: `RunConfig`, the run's `config.json` (one source for every process).
//! - [`setup`]: builds env config, task samplers and the model from a run config.
//! - [`rollout`]: E environments in lockstep, one batched forward per step, into a
//!   `TrajectoryBatch` (used by the actor process and the serial trainer).
//! - [`run_dir`]: run-directory layout, checkpoint discovery with fallback, pruning.
//! - [`run_lock`]: one trainer or evaluator per run directory (an advisory lock).
//! - [`timing`]: where a process's time goes (`Stopwatch`, `TimeBreakdown`).
//! - [`diagnostics`]: `RUST_LOG`'s diagnostics on stderr in every process, and the
//!   latest warnings kept for error messages (a failed Zenoh connection's reason).

pub mod diagnostics;
pub mod rollout;
pub mod run_config;
pub mod run_dir;
pub mod run_lock;
pub mod setup;
pub mod timing;
pub mod transport;
