//! A run's remote-actor credentials: one user and a random password, in a file that is
//! at the same time Zenoh's user-password dictionary (`user:password`, one line).
//!
//! The learner creates `remote-credentials` in the run directory (mode 0600) the first
//! time it listens and keeps it across restarts; a remote actor is given a copy
//! (`actor --credentials FILE`). Zenoh's user-password authentication is a
//! challenge-response (HMAC of a nonce with the password), so the password itself never
//! crosses the network; a session that cannot answer is refused at the handshake,
//! before it can declare a publisher.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The user name every remote actor of a run authenticates as.
pub const REMOTE_USER: &str = "priornav-actor";

/// Random bytes in a password (hex-encoded in the file: 32 characters).
const PASSWORD_BYTES: usize = 16;

/// Why credentials could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CredentialsError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not one `user:password` line.
    #[error("{path}: {reason} (expected one line `user:password`, as the learner writes it)")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: &'static str,
    },
}

/// One user and password.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The user name.
    pub user: String,
    /// The password.
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    /// Never prints the password.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials")
            .field("user", &self.user)
            .field("password", &"<hidden>")
            .finish()
    }
}

impl Credentials {
    /// Reads `path` (one `user:password` line; trailing newline allowed).
    pub fn read(path: &Path) -> Result<Credentials, CredentialsError> {
        let text = std::fs::read_to_string(path).map_err(|source| CredentialsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let malformed = |reason| CredentialsError::Malformed {
            path: path.to_path_buf(),
            reason,
        };
        let mut lines = text.lines().filter(|line| !line.trim().is_empty());
        let line = lines.next().ok_or_else(|| malformed("the file is empty"))?;
        if lines.next().is_some() {
            return Err(malformed("more than one line"));
        }
        let (user, password) = line
            .trim()
            .split_once(':')
            .ok_or_else(|| malformed("no ':' between user and password"))?;
        if user.is_empty() || password.is_empty() {
            return Err(malformed("empty user or password"));
        }
        Ok(Credentials {
            user: user.to_string(),
            password: password.to_string(),
        })
    }

    /// Reads `path`, or creates it with a fresh random password (mode 0600) when it does
    /// not exist.
    pub fn read_or_create(path: &Path) -> Result<Credentials, CredentialsError> {
        if path.exists() {
            return Credentials::read(path);
        }
        let io = |source| CredentialsError::Io {
            path: path.to_path_buf(),
            source,
        };
        let credentials = Credentials {
            user: REMOTE_USER.to_string(),
            password: random_password().map_err(io)?,
        };
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.mode(0o600);
        }
        match options.open(path) {
            Ok(mut file) => {
                writeln!(file, "{}:{}", credentials.user, credentials.password).map_err(io)?;
                file.sync_all().map_err(io)?;
                Ok(credentials)
            }
            // Another process created it first: use theirs.
            Err(error) if error.kind() == std::io::ErrorKind::AlreadyExists => {
                Credentials::read(path)
            }
            Err(error) => Err(io(error)),
        }
    }
}

/// 16 bytes from the kernel's random source, hex-encoded.
fn random_password() -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; PASSWORD_BYTES];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "priornav-credentials-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn created_credentials_are_random_private_and_read_back() {
        let dir = temp_dir("create");
        let a = Credentials::read_or_create(&dir.join("a")).unwrap();
        let b = Credentials::read_or_create(&dir.join("b")).unwrap();
        assert_eq!(a.user, REMOTE_USER);
        assert_eq!(a.password.len(), 2 * PASSWORD_BYTES);
        assert_ne!(a.password, b.password);
        assert_eq!(Credentials::read(&dir.join("a")).unwrap(), a);
        // Kept across restarts.
        assert_eq!(Credentials::read_or_create(&dir.join("a")).unwrap(), a);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.join("a"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        assert!(!format!("{a:?}").contains(&a.password));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn malformed_files_are_named_errors() {
        let dir = temp_dir("malformed");
        for (text, reason) in [
            ("", "empty"),
            ("nocolon\n", "no ':'"),
            (":pw\n", "empty user"),
            ("a:b\nc:d\n", "more than one line"),
        ] {
            let path = dir.join("c");
            std::fs::write(&path, text).unwrap();
            let error = Credentials::read(&path).unwrap_err().to_string();
            assert!(error.contains(reason), "{text:?}: {error}");
            assert!(error.contains(&path.display().to_string()), "{error}");
        }
        let missing = Credentials::read(&dir.join("missing")).unwrap_err();
        assert!(matches!(missing, CredentialsError::Io { .. }));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
