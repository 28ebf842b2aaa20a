//! The run directory on disk: `config.json`, `metrics.csv`, `checkpoints/`.
//!
//! ```text
//! runs/kitchen-gcn-s1/
//!   config.json                     the RunConfig, written once at the start
//!   metrics.csv                     one row per progress line
//!   checkpoints/checkpoint-00000469.ckpt   newest last (zero-padded update count)
//!   snapshots/snapshot-00000094.ckpt       selection candidates, never pruned
//! ```
//!
//! `checkpoints/` holds the last few periodic checkpoints (resume reads the newest);
//! `snapshots/` holds one checkpoint per tenth of the frame budget, kept for model
//! selection on the validation scenes *(paper §5)*.
//!
//! Checkpoints are found by name and read newest first; a file that fails to read
//! (torn, corrupt, wrong layout) is reported and the next older one is tried, so a
//! damaged newest checkpoint never loses more than one checkpoint interval.

use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::run_config::RunConfig;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// File name prefix and extension of checkpoints.
const CHECKPOINT_PREFIX: &str = "checkpoint-";
const CHECKPOINT_EXT: &str = ".ckpt";
/// File name prefix of selection snapshots (same extension and format).
const SNAPSHOT_PREFIX: &str = "snapshot-";

/// Path of the checkpoint written after `updates` updates.
pub fn checkpoint_path(run_dir: &Path, updates: u64) -> PathBuf {
    run_dir
        .join("checkpoints")
        .join(format!("{CHECKPOINT_PREFIX}{updates:08}{CHECKPOINT_EXT}"))
}

/// Path of the selection snapshot written after `updates` updates.
pub fn snapshot_path(run_dir: &Path, updates: u64) -> PathBuf {
    run_dir
        .join("snapshots")
        .join(format!("{SNAPSHOT_PREFIX}{updates:08}{CHECKPOINT_EXT}"))
}

/// Reads `config.json` of a run directory.
pub fn read_config(run_dir: &Path) -> Result<RunConfig> {
    let path = run_dir.join("config.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {} (is this a run directory?)", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("malformed run config {}", path.display()))
}

/// Checkpoint files of a run, oldest first (by update count in the name).
pub fn list_checkpoints(run_dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    list_numbered(&run_dir.join("checkpoints"), CHECKPOINT_PREFIX)
}

/// Selection snapshots of a run, oldest first (by update count in the name).
pub fn list_snapshots(run_dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    list_numbered(&run_dir.join("snapshots"), SNAPSHOT_PREFIX)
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

/// The newest checkpoint of `run_dir` that reads cleanly with `layout_hash`, plus
/// the newer ones that were skipped. `Ok(None)` when the run has no checkpoint.
pub fn newest_valid_checkpoint(
    run_dir: &Path,
    layout_hash: u64,
) -> Result<Option<(PathBuf, Checkpoint, Vec<SkippedCheckpoint>)>> {
    let mut skipped = Vec::new();
    for (_, path) in list_checkpoints(run_dir)?.into_iter().rev() {
        match Checkpoint::read(&path, layout_hash) {
            Ok(checkpoint) => return Ok(Some((path, checkpoint, skipped))),
            Err(error) => skipped.push(SkippedCheckpoint { path, error }),
        }
    }
    if let Some(last) = skipped.first() {
        bail!(
            "no readable checkpoint in {}: {} file(s) failed, newest: {}",
            run_dir.display(),
            skipped.len(),
            last.error
        );
    }
    Ok(None)
}

/// Deletes all but the newest `keep` checkpoints.
pub fn prune_checkpoints(run_dir: &Path, keep: usize) -> Result<()> {
    let all = list_checkpoints(run_dir)?;
    let excess = all.len().saturating_sub(keep);
    for (_, path) in all.into_iter().take(excess) {
        std::fs::remove_file(&path)
            .with_context(|| format!("cannot remove old checkpoint {}", path.display()))?;
    }
    Ok(())
}
