//! One trainer or evaluator per run directory: an exclusive advisory lock on the run
//! directory's `lock` file ([`RunDir::lock_path`]).
//!
//! The process that owns a run takes it before it writes anything there (the
//! supervisor of `learner train`, `learner train --serial`, `learner eval` while it
//! writes) and holds it for the run's life; the supervisor's children inherit it
//! ([`RunLock::keep_in_child`]), so the directory stays locked until every process
//! of the run has exited. The lock is the kernel's (`flock(2)` through
//! [`std::fs::File::try_lock`]): it goes with the last open descriptor, so a holder
//! killed with SIGKILL never leaves a stale lock. The file also names its holder (pid
//! and command), for the refusal's message; only the lock itself decides.

use crate::run_dir::RunDir;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::PathBuf;

/// Why a run directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum RunLockError {
    /// Another process holds the lock.
    #[error(
        "{dir} is in use by another priornav process ({holder}; lock file {lock}): one \
         trainer or evaluator per run directory. Wait for it to finish or stop it, or \
         choose another --run-dir"
    )]
    Busy {
        dir: PathBuf,
        lock: PathBuf,
        /// What the lock file says of its holder, e.g. `pid 4242, learner train`.
        holder: String,
    },
    /// The directory or its lock file could not be made or locked.
    #[error("cannot lock {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A held run-directory lock; dropping it (or the process ending) releases it.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
    /// The run directory, when this lock made it: a holder that leaves it without a
    /// run in it (a start refused after the lock) removes what it made.
    made_for: Option<RunDir>,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if let Some(dir) = &self.made_for
            && !dir.has_config()
        {
            let _ = std::fs::remove_file(&self.path);
            // Only if empty: anything else in it is not the lock's to remove.
            let _ = std::fs::remove_dir(dir.path());
        }
    }
}

/// The refusal for a lock `file` another process holds, naming it as its file says.
fn busy(dir: &RunDir, mut file: File) -> RunLockError {
    let mut said = String::new();
    let _ = file.read_to_string(&mut said);
    let holder = match said.trim() {
        "" => "a process that has not written its name yet".to_string(),
        holder => holder.to_string(),
    };
    RunLockError::Busy {
        dir: dir.path().to_path_buf(),
        lock: dir.lock_path(),
        holder,
    }
}

/// Whether the open `file` is the file now at `path` (same device and inode).
fn same_file(file: &File, path: &std::path::Path) -> std::io::Result<bool> {
    use std::os::unix::fs::MetadataExt;
    let (open, named) = (file.metadata()?, std::fs::metadata(path));
    Ok(named.is_ok_and(|named| named.dev() == open.dev() && named.ino() == open.ino()))
}

impl RunLock {
    /// Creates `dir` if needed and takes its lock without waiting; `command` names
    /// this process in the lock file (`learner train`, `learner eval`). A lock held
    /// by another process is [`RunLockError::Busy`], naming it; nothing is written.
    pub fn acquire(dir: &RunDir, command: &str) -> Result<RunLock, RunLockError> {
        let path = dir.lock_path();
        let io = |source| RunLockError::Io {
            path: path.clone(),
            source,
        };
        let created_dir = !dir.path().exists();
        std::fs::create_dir_all(dir.path()).map_err(io)?;
        // A holder that gives up on a directory it made removes the lock file
        // (see `Drop`); a file locked after that unlink is no longer the one at the
        // path, so the lock is taken again on the one that is.
        let mut file = loop {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => return Err(busy(dir, file)),
                Err(TryLockError::Error(source)) => return Err(io(source)),
            }
            if same_file(&file, &path).map_err(io)? {
                break file;
            }
        };
        let holder = format!("pid {}, {command}\n", std::process::id());
        file.set_len(0)
            .and_then(|()| file.seek(SeekFrom::Start(0)))
            .and_then(|_| file.write_all(holder.as_bytes()))
            .map_err(io)?;
        Ok(RunLock {
            file,
            path,
            made_for: created_dir.then(|| dir.clone()),
        })
    }

    /// The lock file.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// What makes a child process share the lock ([`ChildLock::keep`]).
    pub fn for_children(&self) -> ChildLock {
        use std::os::fd::AsRawFd;
        ChildLock {
            fd: self.file.as_raw_fd(),
        }
    }
}

/// A [`RunLock`]'s descriptor, for the children of its holder.
#[derive(Clone, Copy, Debug)]
pub struct ChildLock {
    fd: std::os::fd::RawFd,
}

impl ChildLock {
    /// Makes a child process share the lock: called between `fork` and `exec` (in
    /// `Command::pre_exec`), it clears close-on-exec on the lock's descriptor in the
    /// child only, so the lock is held until the child has exited too. Runs only
    /// `fcntl(2)`, which is async-signal-safe, on a descriptor the parent keeps open
    /// while the [`RunLock`] lives.
    pub fn keep(self) -> std::io::Result<()> {
        // SAFETY: fcntl on a descriptor number; no memory is touched.
        if unsafe { libc::fcntl(self.fd, libc::F_SETFD, 0) } == -1 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(())
    }
}

/// True when `error`, or an error it wraps, is a [`RunLockError::Busy`]: the learner's
/// exit status tells a busy run directory apart from a failure.
pub fn is_busy(error: &anyhow::Error) -> bool {
    error
        .chain()
        .any(|cause| matches!(cause.downcast_ref(), Some(RunLockError::Busy { .. })))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid_and_the_lock_is_released_on_drop() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = RunDir::new(tmp.path().join("run"));
        let first = RunLock::acquire(&dir, "learner train").unwrap();
        assert!(dir.path().is_dir(), "the directory is made");
        // flock locks belong to open file descriptions: a second open in the same
        // process conflicts as another process's would.
        let error = RunLock::acquire(&dir, "learner eval").unwrap_err();
        let message = error.to_string();
        let pid = format!("pid {}, learner train", std::process::id());
        assert!(matches!(error, RunLockError::Busy { .. }), "{message}");
        assert!(message.contains(&pid), "{message}");
        assert!(
            message.contains(&dir.path().display().to_string()),
            "{message}"
        );
        assert!(is_busy(&anyhow::Error::new(error).context("starting")));
        drop(first);
        let second = RunLock::acquire(&dir, "learner eval").unwrap();
        let said = std::fs::read_to_string(second.path()).unwrap();
        assert_eq!(said, format!("pid {}, learner eval\n", std::process::id()));
    }

    #[test]
    fn a_directory_made_for_a_run_that_never_started_is_removed_with_its_lock() {
        let tmp = tempfile::tempdir().unwrap();
        let fresh = RunDir::new(tmp.path().join("fresh"));
        drop(RunLock::acquire(&fresh, "learner train").unwrap());
        assert!(!fresh.path().exists(), "nothing is left of a refused start");
        // A directory that was there (a run, or anything of the user's) stays.
        let existing = RunDir::new(tmp.path().join("existing"));
        std::fs::create_dir(existing.path()).unwrap();
        drop(RunLock::acquire(&existing, "learner train").unwrap());
        assert!(existing.path().is_dir());
        // As does a new run's directory once its config.json is written.
        let started = RunDir::new(tmp.path().join("started"));
        let lock = RunLock::acquire(&started, "learner train").unwrap();
        std::fs::write(started.config_path(), "{}").unwrap();
        drop(lock);
        assert!(started.lock_path().is_file());
    }

    #[test]
    fn a_directory_that_cannot_be_made_is_an_io_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("a-file");
        std::fs::write(&file, "").unwrap();
        let error = RunLock::acquire(&RunDir::new(file.join("run")), "learner train").unwrap_err();
        assert!(matches!(error, RunLockError::Io { .. }), "{error}");
        assert!(error.to_string().contains("a-file"), "{error}");
        assert!(!is_busy(&anyhow::Error::new(error)));
    }
}
