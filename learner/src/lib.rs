//! `learner`: training and evaluation. The serial trainer (actor and learner logic in
//! one process: the correctness reference and the baseline the multi-process system
//! must beat), the evaluation protocol, and the command-line entry point.
//!
//! # Layout
//! - [`checkpoints`]: resume, periodic checkpoints and selection snapshots (both trainers).
//! - [`config`]: every hyperparameter, declared once; the run's `config.json`.
//! - [`serial`]: the single-process trainer (reference and baseline).
//! - [`serve`]: `learner serve`, the learner process of the multi-process system.
//! - [`supervisor`]: `learner train`, starts and restarts the learner and actor processes.
//! - [`metrics`]: rolling success rate / SPL and the `metrics.csv` writer.
//! - [`info`]: `model-info`, parameter count and FLOPs per frame.
//! - [`evaluate_run`]: `learner eval`, a run directory's checkpoint through the protocol.
//! - [`plots`]: learning curves (SR and SPL vs frames, mean +- std over seeds) as PNG.
//! - [`episode_picture`]: one episode traced and drawn top-down.
//! - [`render_episode`]: `render-episode`, one traced episode as a PNG.
//! - [`results`]: `learner results`, RESULTS.md regenerated from a results directory.
//! - [`eval`]: the paper's evaluation protocol (seen/unseen scenes x known/novel objects).

pub mod checkpoints;
pub mod config;
pub mod episode_picture;
pub mod eval;
pub mod evaluate_run;
pub mod info;
pub mod metrics;
pub mod plots;
pub mod render_episode;
pub mod results;
pub mod serial;
pub mod serve;
pub mod supervisor;

// Moved to `shared` (the actor process needs them too); re-exported for existing paths.
pub use shared::{rollout, run_dir, setup};
