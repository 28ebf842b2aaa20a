//! `learner`: training and evaluation. The crate's tree is its table of contents:
//!
//! - [`train`]: `learner train` and its two trainers: the serial one (actor and learner
//!   logic in one process: the correctness reference and the baseline the
//!   multi-process system must beat) and the multi-process one (`learner serve` and
//!   the supervisor that starts and restarts the processes).
//! - [`eval`]: the paper's evaluation protocol (seen/unseen scenes x known/novel
//!   objects), `learner eval` and the results tables.
//! - [`reporting`]: RESULTS.md, learning curves, episode pictures, model info.
//! - [`cli`]: the command-line vocabulary several commands share (value parsers, the
//!   world a pair of flags names).
//! - [`metrics_csv`]: a run's `metrics.csv`, one row per progress line.
//! - [`weights`]: the shipped weights file (safetensors: a model's parameter tensors
//!   and its run's config), `learner export-weights`; `learner eval --weights` reads it.

pub mod cli;
pub mod eval;
pub mod metrics_csv;
pub mod provenance;
pub mod reporting;
#[cfg(test)]
mod test_support;
pub mod train;
pub mod weights;
