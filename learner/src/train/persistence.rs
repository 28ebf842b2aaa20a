//! A training run's checkpoints on disk, shared by both trainers (`serial` and
//! `serve`): resuming from the newest readable checkpoint, periodic checkpoints pruned
//! to the last few (written on a thread of their own, [`BackgroundCheckpoints`], so the
//! update loop only pays for a copy of the learner's state), and the selection
//! snapshots (one per tenth of the frame budget) that model selection later evaluates
//! on the validation scenes. [`CheckpointSchedule`] is when each is written, the same
//! for both trainers.
//!
//! File plumbing only; what a checkpoint holds is [`learning::checkpoint`]'s business.

use anyhow::{Context, Result};
use learning::checkpoint::{Checkpoint, RngState};
use learning::update::Learner;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use runtime::run_dir::RunDir;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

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
    /// A copy of the learner's state as a checkpoint, for [`BackgroundCheckpoints`].
    pub fn state(&self, learner: &Learner) -> Checkpoint {
        learner.checkpoint(self.rng, self.config_json.to_string())
    }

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

/// Says what went wrong with a periodic checkpoint (nothing when it was written):
/// training goes on, the newest checkpoint on disk stays what it was, and the next
/// one tries again.
pub fn report_checkpoint(outcome: &CheckpointOutcome) {
    if let Ok(path) = &outcome.result {
        tracing::debug!(updates = outcome.updates, path = %path.display(), "checkpoint written");
    }
    if let Err(error) = &outcome.result {
        say!(
            "warning: checkpoint at update {} not written: {error:#}; training goes on, the \
             newest checkpoint on disk is unchanged and the next one tries again",
            outcome.updates
        );
    }
}

/// What became of one periodic checkpoint handed to [`BackgroundCheckpoints`].
#[derive(Debug)]
pub struct CheckpointOutcome {
    /// The learner's update count it holds.
    pub updates: u64,
    /// Where it went, or why it could not be written (the previous checkpoints are
    /// untouched then: a write goes to a temporary file renamed into place).
    pub result: Result<PathBuf>,
}

/// Periodic checkpoints written by a thread of their own: [`BackgroundCheckpoints::offer`]
/// hands over a copy of the learner's state and returns at once, the thread encodes,
/// writes (atomically, checksummed: [`Checkpoint::write`]) and prunes. At most one write
/// is in flight; an offer made while one is still going is declined, and the caller
/// offers again later. A failed write (disk full, directory gone) comes back as an
/// outcome and training goes on; the next offer retries.
#[derive(Debug)]
pub struct BackgroundCheckpoints {
    requests: Option<mpsc::SyncSender<Checkpoint>>,
    outcomes: mpsc::Receiver<CheckpointOutcome>,
    thread: Option<JoinHandle<()>>,
    in_flight: bool,
}

impl BackgroundCheckpoints {
    /// Starts the writer for `run_dir`'s checkpoints, keeping the newest `keep`.
    pub fn start(run_dir: RunDir, keep: usize) -> Result<BackgroundCheckpoints> {
        let (requests, incoming) = mpsc::sync_channel::<Checkpoint>(1);
        let (report, outcomes) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("checkpoints".into())
            .spawn(move || {
                for checkpoint in incoming {
                    let updates = checkpoint.counters.updates;
                    let path = run_dir.checkpoint_path(updates);
                    let result = checkpoint
                        .write(&path)
                        .with_context(|| format!("cannot write checkpoint {}", path.display()))
                        .and_then(|()| run_dir.prune_checkpoints(keep.max(1)))
                        .map(|()| path);
                    if report.send(CheckpointOutcome { updates, result }).is_err() {
                        break;
                    }
                }
            })
            .context("cannot start the checkpoint thread")?;
        Ok(BackgroundCheckpoints {
            requests: Some(requests),
            outcomes,
            thread: Some(thread),
            in_flight: false,
        })
    }

    /// Whether a write is still going.
    pub fn busy(&self) -> bool {
        self.in_flight
    }

    /// Hands `checkpoint` to the writer; `false` (and nothing done) while the previous
    /// write is still in flight.
    pub fn offer(&mut self, checkpoint: Checkpoint) -> bool {
        if self.in_flight {
            return false;
        }
        let Some(requests) = &self.requests else {
            return false;
        };
        self.in_flight = requests.send(checkpoint).is_ok();
        self.in_flight
    }

    /// The outcome of the write in flight, if it has finished.
    pub fn poll(&mut self) -> Option<CheckpointOutcome> {
        let outcome = self.outcomes.try_recv().ok()?;
        self.in_flight = false;
        Some(outcome)
    }

    /// Waits for the write in flight (if any), stops the thread and returns that
    /// write's outcome.
    pub fn finish(mut self) -> Option<CheckpointOutcome> {
        let outcome = if self.in_flight {
            self.outcomes.recv().ok()
        } else {
            None
        };
        self.stop();
        outcome
    }

    fn stop(&mut self) {
        self.requests = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for BackgroundCheckpoints {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The checkpoint side of a training loop, the same in the serial trainer and in
/// `learner serve`: after an update, a selection snapshot when one is due; between
/// updates, the periodic checkpoint (a copy of the learner's state handed to
/// [`BackgroundCheckpoints`]) every `every_s` seconds once an update has happened
/// since the last one; at the end, the final checkpoint after the write in flight.
pub struct CheckpointSchedule<'a> {
    writer: CheckpointWriter<'a>,
    snapshots: SnapshotSchedule,
    background: BackgroundCheckpoints,
    every_s: f64,
    last: std::time::Instant,
    last_updates: u64,
}

impl<'a> CheckpointSchedule<'a> {
    /// The schedule of a run of `budget` frames whose learner is `learner` (fresh or
    /// resumed), writing with `writer`, a periodic checkpoint every `every_s` seconds.
    pub fn start(
        writer: CheckpointWriter<'a>,
        budget: u64,
        learner: &Learner,
        every_s: f64,
    ) -> Result<CheckpointSchedule<'a>> {
        let background = BackgroundCheckpoints::start(writer.run_dir.clone(), writer.keep)?;
        Ok(CheckpointSchedule {
            snapshots: SnapshotSchedule::new(budget, learner.counters().frames),
            background,
            writer,
            every_s,
            last: std::time::Instant::now(),
            last_updates: learner.counters().updates,
        })
    }

    /// Whether a selection snapshot is due after the update that brought the learner
    /// to its frames (then [`CheckpointSchedule::snapshot`] writes it).
    pub fn snapshot_due(&mut self, learner: &Learner) -> bool {
        self.snapshots.due(learner.counters().frames)
    }

    /// Writes the selection snapshot of the learner as it is now.
    pub fn snapshot(&self, learner: &Learner) -> Result<PathBuf> {
        self.writer.snapshot(learner)
    }

    /// Reports a finished periodic write; true when a new one is due now (then
    /// [`CheckpointSchedule::offer`] hands it over).
    pub fn periodic_due(&mut self, learner: &Learner) -> bool {
        if let Some(outcome) = self.background.poll() {
            report_checkpoint(&outcome);
        }
        self.last.elapsed().as_secs_f64() >= self.every_s
            && learner.counters().updates > self.last_updates
            && !self.background.busy()
    }

    /// Hands a copy of the learner's state to the background writer.
    pub fn offer(&mut self, learner: &Learner) {
        self.background.offer(self.writer.state(learner));
        self.last = std::time::Instant::now();
        self.last_updates = learner.counters().updates;
    }

    /// The final checkpoint, after the periodic write in flight; its path.
    pub fn finish(self, learner: &Learner) -> Result<PathBuf> {
        if let Some(outcome) = self.background.finish() {
            report_checkpoint(&outcome);
        }
        self.writer.checkpoint(learner)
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
    use learning::checkpoint::TrainingCounters;

    /// Generous bound on one background checkpoint write (a few kB) on a loaded
    /// machine: reached only if the writer is stuck.
    const WRITE_PATIENCE: std::time::Duration = std::time::Duration::from_secs(60);

    /// A fresh directory, removed when the guard drops, even when the test fails.
    fn temp_dir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("priornav-persistence-{name}-"))
            .tempdir()
            .unwrap()
    }

    fn state(updates: u64) -> Checkpoint {
        Checkpoint {
            layout_hash: 7,
            counters: TrainingCounters {
                updates,
                frames: updates * 640,
                policy_version: updates,
            },
            rng: RngState::capture(&ChaCha8Rng::seed_from_u64(1)),
            config_json: "{}".into(),
            params: vec![updates as f32; 1000],
            optimizer_square_avg: vec![0.5; 1000],
            optimizer_steps: updates,
        }
    }

    /// Offers `checkpoint` and waits for its outcome (at most [`WRITE_PATIENCE`]).
    fn write(writer: &mut BackgroundCheckpoints, checkpoint: Checkpoint) -> CheckpointOutcome {
        let updates = checkpoint.counters.updates;
        assert!(writer.offer(checkpoint), "the writer was idle");
        let deadline = std::time::Instant::now() + WRITE_PATIENCE;
        loop {
            if let Some(outcome) = writer.poll() {
                return outcome;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "checkpoint {updates} was not written within {WRITE_PATIENCE:?}"
            );
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    #[test]
    fn background_checkpoints_are_written_pruned_and_readable() {
        let dir = temp_dir("written");
        let run_dir = RunDir::new(dir.path());
        std::fs::create_dir_all(run_dir.checkpoints_dir()).unwrap();
        let mut writer = BackgroundCheckpoints::start(run_dir.clone(), 3).unwrap();
        for updates in 1..=5 {
            let outcome = write(&mut writer, state(updates));
            assert_eq!(outcome.updates, updates);
            assert_eq!(outcome.result.unwrap(), run_dir.checkpoint_path(updates));
        }
        assert!(writer.finish().is_none(), "nothing was in flight");
        let kept: Vec<u64> = run_dir
            .list_checkpoints()
            .unwrap()
            .into_iter()
            .map(|(u, _)| u)
            .collect();
        assert_eq!(kept, [3, 4, 5]);
        let (_, newest, skipped) = run_dir.newest_valid_checkpoint(7).unwrap().unwrap();
        assert!(skipped.is_empty());
        assert_eq!(newest, state(5));
    }

    #[test]
    fn an_offer_while_a_write_is_in_flight_is_declined_and_finish_waits_for_it() {
        let dir = temp_dir("busy");
        let run_dir = RunDir::new(dir.path());
        std::fs::create_dir_all(run_dir.checkpoints_dir()).unwrap();
        let mut writer = BackgroundCheckpoints::start(run_dir.clone(), 3).unwrap();
        assert!(writer.offer(state(1)));
        assert!(writer.busy());
        assert!(!writer.offer(state(2)), "one write at a time");
        let outcome = writer.finish().expect("the write in flight");
        assert_eq!(outcome.updates, 1);
        assert!(outcome.result.is_ok());
        assert!(run_dir.checkpoint_path(1).is_file());
        assert!(!run_dir.checkpoint_path(2).exists());
    }

    #[test]
    fn a_failed_background_write_is_reported_keeps_the_previous_checkpoint_and_is_retried() {
        let dir = temp_dir("failing");
        let run_dir = RunDir::new(dir.path());
        std::fs::create_dir_all(run_dir.checkpoints_dir()).unwrap();
        let mut writer = BackgroundCheckpoints::start(run_dir.clone(), 3).unwrap();
        assert!(write(&mut writer, state(1)).result.is_ok());
        // The checkpoint directory disappears behind a regular file: writes fail
        // (also for root, which file permissions would not stop).
        let aside = dir.path().join("checkpoints.aside");
        std::fs::rename(run_dir.checkpoints_dir(), &aside).unwrap();
        std::fs::write(run_dir.checkpoints_dir(), b"not a directory").unwrap();
        let failed = write(&mut writer, state(2));
        let error = format!("{:#}", failed.result.unwrap_err());
        assert!(error.contains("cannot write checkpoint"), "{error}");
        assert!(error.contains("checkpoint-00000002"), "{error}");
        // The directory comes back: the previous checkpoint is intact, the retry works.
        std::fs::remove_file(run_dir.checkpoints_dir()).unwrap();
        std::fs::rename(&aside, run_dir.checkpoints_dir()).unwrap();
        let (_, previous, _) = run_dir.newest_valid_checkpoint(7).unwrap().unwrap();
        assert_eq!(previous, state(1));
        assert!(write(&mut writer, state(3)).result.is_ok());
        let (_, newest, _) = run_dir.newest_valid_checkpoint(7).unwrap().unwrap();
        assert_eq!(newest, state(3));
    }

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
