//! A training run's checkpoints on disk, shared by both trainers (`serial` and
//! `serve`): resuming from the newest readable checkpoint, periodic checkpoints pruned
//! to the last few, and the selection snapshots (one per tenth of the frame budget)
//! that model selection later evaluates on the validation scenes.
//!
//! File plumbing only; what a checkpoint holds is [`learning::checkpoint`]'s business.

use anyhow::{Context, Result};
use learning::checkpoint::RngState;
use learning::update::Learner;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use runtime::run_dir::RunDir;
use std::path::{Path, PathBuf};

/// Selection snapshots per run: one each time training passes another tenth of the
/// frame budget, the last one at the end.
pub const SNAPSHOTS_PER_RUN: u64 = 10;

/// Resumes the learner from the newest readable checkpoint of `run_dir` (or leaves it
/// fresh), printing `resumed from PATH at update N` or `starting fresh`. Unreadable
/// newer checkpoints are reported and set aside. Returns the RNG state to carry on
/// (a fresh one seeded with `seed` when starting fresh).
pub fn resume(learner: &mut Learner, run_dir: &RunDir, seed: u64) -> Result<RngState> {
    let layout_hash = learner.model().layout().layout_hash();
    match run_dir.newest_valid_checkpoint(layout_hash)? {
        Some((path, checkpoint, skipped)) => {
            for skip in skipped {
                say!(
                    "skipped corrupt checkpoint {}: {}",
                    skip.path.display(),
                    skip.error
                );
                set_aside_corrupt(&skip.path);
            }
            let rng = checkpoint.rng;
            learner
                .restore(checkpoint)
                .with_context(|| format!("cannot restore {}", path.display()))?;
            say!(
                "resumed from {} at update {}",
                path.display(),
                learner.counters().updates
            );
            Ok(rng)
        }
        None => {
            say!("starting fresh");
            Ok(RngState::capture(&ChaCha8Rng::seed_from_u64(seed)))
        }
    }
}

/// Renames an unreadable checkpoint to `*.corrupt` so that it is kept for inspection
/// but no longer listed (a later checkpoint with the same update count may replace
/// it, and pruning by update count must not keep it instead of good ones).
fn set_aside_corrupt(path: &Path) {
    let mut aside = path.as_os_str().to_owned();
    aside.push(".corrupt");
    if let Err(error) = std::fs::rename(path, &aside) {
        eprintln!("warning: cannot rename {}: {error}", path.display());
    }
}

/// Writes a run's checkpoints and snapshots: everything but the learner is fixed for
/// the whole run, so it is given once.
#[derive(Debug)]
pub struct CheckpointWriter<'a> {
    pub rng: RngState,
    pub config_json: &'a str,
    pub run_dir: &'a RunDir,
    /// Periodic checkpoints kept after pruning (at least 1).
    pub keep: usize,
}

impl CheckpointWriter<'_> {
    /// Writes an atomic checkpoint after `learner.counters().updates` updates and
    /// prunes old ones to the newest `keep`. Returns its path.
    pub fn checkpoint(&self, learner: &Learner) -> Result<PathBuf> {
        let path = self.run_dir.checkpoint_path(learner.counters().updates);
        learner
            .checkpoint(self.rng, self.config_json.to_string())
            .write(&path)
            .with_context(|| format!("cannot write checkpoint {}", path.display()))?;
        self.run_dir.prune_checkpoints(self.keep.max(1))?;
        Ok(path)
    }

    /// Writes a selection snapshot (same format as a checkpoint, never pruned) after
    /// `learner.counters().updates` updates. Returns its path.
    pub fn snapshot(&self, learner: &Learner) -> Result<PathBuf> {
        let path = self.run_dir.snapshot_path(learner.counters().updates);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        learner
            .checkpoint(self.rng, self.config_json.to_string())
            .write(&path)
            .with_context(|| format!("cannot write snapshot {}", path.display()))?;
        Ok(path)
    }
}

/// When the next selection snapshot is due: after each tenth of the frame budget.
/// Built from the frames already trained, so a resumed run neither repeats nor skips
/// a snapshot it had not yet written.
#[derive(Clone, Debug)]
pub struct SnapshotSchedule {
    budget: u64,
    /// Snapshots whose frame mark has been passed and handled.
    taken: u64,
}

impl SnapshotSchedule {
    /// Schedule for a budget of `budget` frames, `frames_done` already trained (the
    /// marks at or below it count as taken).
    pub fn new(budget: u64, frames_done: u64) -> SnapshotSchedule {
        let mut schedule = SnapshotSchedule { budget, taken: 0 };
        while schedule.taken < SNAPSHOTS_PER_RUN && frames_done >= schedule.mark(schedule.taken) {
            schedule.taken += 1;
        }
        schedule
    }

    /// Frame count at which snapshot `index` (0-based) is due.
    fn mark(&self, index: u64) -> u64 {
        (self.budget.saturating_mul(index + 1) / SNAPSHOTS_PER_RUN).max(1)
    }

    /// Whether a snapshot is due now that `frames` are trained; marks every passed mark
    /// as taken (one snapshot even if one update passed several marks).
    pub fn due(&mut self, frames: u64) -> bool {
        let mut due = false;
        while self.taken < SNAPSHOTS_PER_RUN && frames >= self.mark(self.taken) {
            self.taken += 1;
            due = true;
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshots_fall_on_each_tenth_of_the_budget() {
        let mut schedule = SnapshotSchedule::new(1000, 0);
        let due: Vec<u64> = (1..=1000)
            .step_by(50)
            .map(|f| f + 49)
            .filter(|&frames| schedule.due(frames))
            .collect();
        assert_eq!(due, vec![100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]);
        assert!(!schedule.due(5000), "no more than ten snapshots");
    }

    #[test]
    fn one_update_past_several_marks_takes_one_snapshot() {
        let mut schedule = SnapshotSchedule::new(1000, 0);
        assert!(schedule.due(350));
        assert!(!schedule.due(399));
        assert!(schedule.due(400));
    }

    #[test]
    fn a_resumed_schedule_continues_from_the_frames_done() {
        let mut schedule = SnapshotSchedule::new(1000, 430);
        assert!(!schedule.due(431));
        assert!(schedule.due(500));
        let finished = SnapshotSchedule::new(1000, 1000);
        assert_eq!(finished.taken, SNAPSHOTS_PER_RUN);
    }
}
