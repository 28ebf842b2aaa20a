//! Reporting: what runs and evaluations produced, as tables, figures and pictures.
//!
//! - [`results`]: `learner results`, RESULTS.md regenerated from a results directory.
//! - [`ablations`]: its Table 3, the knowledge-graph ablations.
//! - [`comparisons`]: its method-against-method tables, runs paired by episode identity
//!   (scene, target, start pose), and the novel targets one by one.
//! - [`last_checkpoint`]: its table of the selected checkpoint against the last.
//! - [`machine`]: its Machine section, the builds generated from the runs' provenance.
//! - [`preregistered`]: the replication's registered analysis (docs/PREREGISTRATION.md).
//! - [`plots`]: learning curves (SR and SPL vs frames, mean +- std over seeds) as PNG.
//! - [`episode_picture`]: one episode traced and drawn top-down.
//! - [`inference`]: the comparisons' statistics: 95% intervals from a scene-clustered
//!   paired bootstrap (10,000 replicates) beside the episode-level one, the exact
//!   permutation test over seed means with its floor, Welch's t-test for reference.
//! - [`render_command`]: `render-episode`, one traced episode as a PNG.
//! - [`model_info`]: `model-info`, parameter count and FLOPs per frame.
//! - [`summary`]: RESULTS.md's first screen, the findings of every results directory.
//! - [`scaling`]: `scaling`, the multi-process trainer's throughput model against runs.

pub mod ablations;
pub mod comparisons;
pub mod episode_picture;
pub mod inference;
pub mod last_checkpoint;
pub mod machine;
pub mod model_info;
pub mod plots;
pub mod preregistered;
pub mod render_command;
pub mod results;
pub mod scaling;
pub mod summary;
#[cfg(test)]
mod test_runs;
