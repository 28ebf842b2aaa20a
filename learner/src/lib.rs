//! `learner`: training and evaluation. The serial trainer (actor and learner logic in
//! one process: the correctness reference and the baseline the multi-process system
//! must beat), the evaluation protocol, and the command-line entry point.
//!
//! # Layout
//! - [`config`]: every hyperparameter, declared once; the run's `config.json`.
//! - [`rollout`]: E environments in lockstep with one batched forward pass per step.
//! - [`serial`]: the single-process trainer (reference and baseline).
//! - [`metrics`]: rolling success rate / SPL and the `metrics.csv` writer.
//! - [`setup`]: builds env config, task samplers and the model from a run config.
//! - [`info`]: `model-info`, parameter count and FLOPs per frame.
//! - [`evaluate_run`]: `learner eval`, a run directory's checkpoint through the protocol.
//! - [`run_dir`]: run-directory layout, checkpoint discovery with fallback, pruning.
//! - [`eval`]: the paper's evaluation protocol (seen/unseen scenes x known/novel objects).

pub mod config;
pub mod episode_picture;
pub mod eval;
pub mod evaluate_run;
pub mod info;
pub mod metrics;
pub mod plots;
pub mod rollout;
pub mod run_dir;
pub mod serial;
pub mod setup;
