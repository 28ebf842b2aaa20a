//! The run directory on disk, owned by [`RunDir`]: `config.json`, `metrics.csv`,
//! `checkpoints/`, `snapshots/`, `logs/`, `eval.json`.
//!
//! ```text
//! runs/kitchen-gcn-s1/
//!   lock                            held by the process that owns the run (run_lock)
//!   config.json                     the RunConfig, written once at the start
//!   metrics.csv                     one row per progress line
//!   checkpoints/checkpoint-00000469.ckpt   newest last (zero-padded update count)
//!   snapshots/snapshot-00000094.ckpt       selection candidates, never pruned
//!   logs/                           the supervised processes' output (learner train)
//!   timing/<process>.json           where each training process's time went
//!   eval.json                       learner eval's report
//!   eval-last.json                  the last checkpoint's, when selection chose another
//!   remote-credentials              the remote actors' bundle: user:password, and for
//!                                   quic/ the run's certificates (with --listen)
//!   remote-dictionary               its user:password line, which Zenoh reads
//!   remote-tls-authority.pem        the run's certificate authority key (quic/ only)
//! ```
//!
//! `checkpoints/` holds the last few periodic checkpoints (resume reads the newest);
//! `snapshots/` holds one checkpoint per tenth of the frame budget, kept for model
//! selection on the validation scenes *(paper §5)*.
//!
//! Checkpoints are found by name and read newest first; a file that fails to read
//! (torn, corrupt, wrong layout) is reported and the next older one is tried, so a
//! damaged newest checkpoint never loses more than one checkpoint interval.

use crate::run_config::RunConfig;
use anyhow::{Context, Result, bail};
use learning::checkpoint::{Checkpoint, CheckpointError};
use std::path::{Path, PathBuf};

/// File name prefix and extension of checkpoints.
const CHECKPOINT_PREFIX: &str = "checkpoint-";
const CHECKPOINT_EXT: &str = ".ckpt";
/// File name prefix of selection snapshots (same extension and format).
const SNAPSHOT_PREFIX: &str = "snapshot-";

/// A run directory: the one owner of its file names. Every reader and writer of a
/// run's files goes through it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// The run directory at `path` (nothing is read or created).
    pub fn new(path: impl Into<PathBuf>) -> RunDir {
        RunDir { path: path.into() }
    }

    /// The directory itself.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `lock`: the run's lock file, held by whichever process owns the run
    /// ([`crate::run_lock::RunLock`]); it names its holder.
    pub fn lock_path(&self) -> PathBuf {
        self.path.join("lock")
    }

    /// `config.json`: the run's `RunConfig`.
    pub fn config_path(&self) -> PathBuf {
        self.path.join("config.json")
    }

    /// `metrics.csv`: one row per progress line.
    pub fn metrics_path(&self) -> PathBuf {
        self.path.join("metrics.csv")
    }

    /// `eval.json`: the evaluation report of `learner eval`.
    pub fn eval_report_path(&self) -> PathBuf {
        self.path.join("eval.json")
    }

    /// `eval-validation.json`: `learner eval --validation`'s report.
    pub fn validation_report_path(&self) -> PathBuf {
        self.path.join("eval-validation.json")
    }

    /// `selection.json`: what model selection saw and chose.
    pub fn selection_path(&self) -> PathBuf {
        self.path.join("selection.json")
    }

    /// `eval-last.json`: `learner eval`'s report of the last checkpoint on unseen
    /// scenes with novel objects, written when selection chose an earlier one.
    pub fn last_checkpoint_report_path(&self) -> PathBuf {
        self.path.join("eval-last.json")
    }

    /// `timing/`: each training process's time breakdown.
    pub fn timing_dir(&self) -> PathBuf {
        self.path.join("timing")
    }

    /// `timing/<process>.json`: where `process` (learner, actor-K, serial) wrote
    /// its time breakdown.
    pub fn timing_path(&self, process: &str) -> PathBuf {
        self.timing_dir().join(format!("{process}.json"))
    }

    /// `remote-credentials`: the bundle remote actors of this run authenticate with,
    /// user and password and for `quic/` the run's certificates (written by the learner
    /// the first time it listens).
    pub fn remote_credentials_path(&self) -> PathBuf {
        self.path.join("remote-credentials")
    }

    /// `remote-dictionary`: the bundle's `user:password` line, in the file format
    /// Zenoh's user-password authentication reads.
    pub fn remote_dictionary_path(&self) -> PathBuf {
        self.path.join("remote-dictionary")
    }

    /// `remote-tls-authority.pem`: the private key of the run's certificate authority
    /// (`quic/` endpoints; never leaves the learner's host).
    pub fn remote_tls_authority_path(&self) -> PathBuf {
        self.path.join("remote-tls-authority.pem")
    }

    /// `checkpoints/`: the last few periodic checkpoints.
    pub fn checkpoints_dir(&self) -> PathBuf {
        self.path.join("checkpoints")
    }

    /// `snapshots/`: the selection snapshots.
    pub fn snapshots_dir(&self) -> PathBuf {
        self.path.join("snapshots")
    }

    /// `logs/`: the supervised processes' output.
    pub fn logs_dir(&self) -> PathBuf {
        self.path.join("logs")
    }

    /// `progress/<child>`: where a supervised child (`learner`, `actor-K`) records
    /// that it has done its job once since it started ([`mark_progress`]).
    pub fn progress_path(&self, child: &str) -> PathBuf {
        self.progress_dir().join(child)
    }

    /// `progress/`: the supervised children's progress markers.
    pub fn progress_dir(&self) -> PathBuf {
        self.path.join("progress")
    }

    /// Whether a run has started here (its config.json exists).
    pub fn has_config(&self) -> bool {
        self.config_path().is_file()
    }

    /// Path of the checkpoint written after `updates` updates.
    pub fn checkpoint_path(&self, updates: u64) -> PathBuf {
        self.checkpoints_dir()
            .join(format!("{CHECKPOINT_PREFIX}{updates:08}{CHECKPOINT_EXT}"))
    }

    /// Path of the selection snapshot written after `updates` updates.
    pub fn snapshot_path(&self, updates: u64) -> PathBuf {
        self.snapshots_dir()
            .join(format!("{SNAPSHOT_PREFIX}{updates:08}{CHECKPOINT_EXT}"))
    }

    /// Creates the directory and its `checkpoints/` and writes `cfg` as config.json;
    /// returns the JSON written (checkpoints embed it).
    pub fn create_with_config(&self, cfg: &RunConfig) -> Result<String> {
        std::fs::create_dir_all(self.checkpoints_dir())
            .with_context(|| format!("cannot create run directory {}", self.path.display()))?;
        self.write_config(cfg)
    }

    /// Writes `cfg` as config.json; returns the JSON written.
    pub fn write_config(&self, cfg: &RunConfig) -> Result<String> {
        let json = serde_json::to_string_pretty(cfg)?;
        let path = self.config_path();
        std::fs::write(&path, &json).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(json)
    }

    /// Reads config.json.
    pub fn read_config(&self) -> Result<RunConfig> {
        let path = self.config_path();
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!("cannot read {} (is this a run directory?)", path.display())
        })?;
        serde_json::from_str(&text)
            .with_context(|| format!("malformed run config {}", path.display()))
    }

    /// Checkpoint files of the run, oldest first (by update count in the name).
    pub fn list_checkpoints(&self) -> Result<Vec<(u64, PathBuf)>> {
        list_numbered(&self.checkpoints_dir(), CHECKPOINT_PREFIX)
    }

    /// Selection snapshots of the run, oldest first (by update count in the name).
    pub fn list_snapshots(&self) -> Result<Vec<(u64, PathBuf)>> {
        list_numbered(&self.snapshots_dir(), SNAPSHOT_PREFIX)
    }

    /// The newest checkpoint that reads cleanly with `layout_hash`, plus the newer
    /// ones that were skipped. `Ok(None)` when the run has no checkpoint.
    pub fn newest_valid_checkpoint(
        &self,
        layout_hash: u64,
    ) -> Result<Option<(PathBuf, Checkpoint, Vec<SkippedCheckpoint>)>> {
        let mut skipped = Vec::new();
        for (_, path) in self.list_checkpoints()?.into_iter().rev() {
            match Checkpoint::read(&path, layout_hash) {
                Ok(checkpoint) => return Ok(Some((path, checkpoint, skipped))),
                Err(error) => skipped.push(SkippedCheckpoint { path, error }),
            }
        }
        if let Some(last) = skipped.first() {
            bail!(
                "no readable checkpoint in {}: {} file(s) failed, newest: {}",
                self.path.display(),
                skipped.len(),
                last.error
            );
        }
        Ok(None)
    }

    /// Deletes all but the newest `keep` checkpoints.
    pub fn prune_checkpoints(&self, keep: usize) -> Result<()> {
        let all = self.list_checkpoints()?;
        let excess = all.len().saturating_sub(keep);
        for (_, path) in all.into_iter().take(excess) {
            std::fs::remove_file(&path)
                .with_context(|| format!("cannot remove old checkpoint {}", path.display()))?;
        }
        Ok(())
    }
}

/// Files `<prefix><number>.ckpt` in `dir`, sorted by number; none if `dir` is missing.
fn list_numbered(dir: &Path, prefix: &str) -> Result<Vec<(u64, PathBuf)>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(err) => return Err(err).with_context(|| format!("cannot list {}", dir.display())),
    };
    let mut found = Vec::new();
    for entry in entries {
        let entry = entry.with_context(|| format!("cannot list {}", dir.display()))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(number) = name
            .strip_prefix(prefix)
            .and_then(|rest| rest.strip_suffix(CHECKPOINT_EXT))
        else {
            continue;
        };
        if let Ok(updates) = number.parse::<u64>() {
            found.push((updates, entry.path()));
        }
    }
    found.sort();
    Ok(found)
}

/// A checkpoint that could not be used, and why.
#[derive(Debug)]
pub struct SkippedCheckpoint {
    pub path: PathBuf,
    pub error: CheckpointError,
}

/// Records at `path` ([`RunDir::progress_path`]) that this process has done its job
/// once since it started (the learner: completed an update; an actor: delivered a
/// message): writes its pid, atomically (a temporary file renamed into place). The
/// supervisor reads it when the process dies ([`made_progress`]) to tell a child that
/// was working from one that fails to start. Errors are the caller's to report; a
/// missing marker only makes the supervisor count the death as a failed start.
pub fn mark_progress(path: &Path) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let temporary = path.with_extension("tmp");
    std::fs::write(&temporary, std::process::id().to_string())?;
    std::fs::rename(&temporary, path)
}

/// Whether the marker at `path` was written by process `pid` ([`mark_progress`]).
pub fn made_progress(path: &Path, pid: u32) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|text| text.trim().parse::<u32>().ok())
        == Some(pid)
}
