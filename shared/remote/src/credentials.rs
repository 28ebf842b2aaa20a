//! A run's remote-actor credentials bundle, `remote-credentials` (mode 0600): one
//! `user:password` line and, once the learner has listened on a `quic/` endpoint, the
//! run's TLS material for actors in PEM after it (the run authority's certificate, the
//! actors' client certificate and its key; `crate::tls`).
//!
//! The learner creates the file in the run directory the first time it listens and
//! keeps it across restarts; a remote actor is given a copy (`actor --credentials
//! FILE`). Zenoh's user-password authentication is a challenge-response (HMAC of a
//! nonce with the password), so the password itself never crosses the network; a
//! session that cannot answer is refused at the handshake, before it can declare a
//! publisher. Zenoh reads its user-password dictionary from a file of `user:password`
//! lines only, so the learner also writes `remote-dictionary` (the first line alone).

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::certified_key::CertifiedKey;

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
    /// The file is not one `user:password` line, optionally followed by the run's TLS
    /// material.
    #[error(
        "{path}: {reason} (expected one line `user:password`, then for a quic/ run three PEM blocks: the run's authority certificate, the actors' certificate, its private key; as the learner writes it)"
    )]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: &'static str,
    },
}

/// One user and password, and for `quic/` endpoints what an actor needs to trust the
/// learner and be trusted by it.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The user name.
    pub user: String,
    /// The password.
    pub password: String,
    /// The run's TLS material for actors, once the learner has listened on `quic/`.
    pub tls: Option<ActorTls>,
}

/// What a remote actor of a `quic/` run holds: the run authority's certificate (the
/// trust anchor for the learner's certificate) and its own client certificate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ActorTls {
    /// The run's authority certificate (PEM).
    pub authority: String,
    /// The actors' client certificate and key.
    pub client: CertifiedKey,
}

impl std::fmt::Debug for Credentials {
    /// Never prints the password or a private key.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials")
            .field("user", &self.user)
            .field("password", &"<hidden>")
            .field("tls", &self.tls)
            .finish()
    }
}

/// PEM blocks of `text`, as (label, whole block with its BEGIN and END lines); an
/// unterminated block or text outside the blocks is an error.
fn pem_blocks(text: &str) -> Result<Vec<(String, String)>, &'static str> {
    let mut blocks = Vec::new();
    let mut open: Option<(String, String)> = None;
    for line in text.lines().map(str::trim).filter(|line| !line.is_empty()) {
        match &mut open {
            None => {
                let label = line
                    .strip_prefix("-----BEGIN ")
                    .and_then(|rest| rest.strip_suffix("-----"))
                    .ok_or("a line after `user:password` that is not part of a PEM block")?;
                open = Some((label.to_string(), format!("{line}\n")));
            }
            Some((label, block)) => {
                block.push_str(line);
                block.push('\n');
                if line == format!("-----END {label}-----") {
                    blocks.push(open.take().expect("open block"));
                }
            }
        }
    }
    match open {
        Some(_) => Err("a PEM block without its END line"),
        None => Ok(blocks),
    }
}

impl Credentials {
    /// Reads `path`: one `user:password` line (trailing newline allowed), then
    /// optionally the three PEM blocks of [`ActorTls`].
    pub fn read(path: &Path) -> Result<Credentials, CredentialsError> {
        let text = std::fs::read_to_string(path).map_err(|source| CredentialsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let malformed = |reason| CredentialsError::Malformed {
            path: path.to_path_buf(),
            reason,
        };
        let text = text.trim_start();
        let (line, rest) = text.split_once('\n').unwrap_or((text, ""));
        if line.trim().is_empty() {
            return Err(malformed("the file is empty"));
        }
        let (user, password) = line
            .trim()
            .split_once(':')
            .ok_or_else(|| malformed("no ':' between user and password"))?;
        if user.is_empty() || password.is_empty() {
            return Err(malformed("empty user or password"));
        }
        let blocks = pem_blocks(rest).map_err(malformed)?;
        let tls = match blocks.as_slice() {
            [] => None,
            [(a, authority), (c, certificate), (k, private_key)]
                if a == "CERTIFICATE" && c == "CERTIFICATE" && k == "PRIVATE KEY" =>
            {
                Some(ActorTls {
                    authority: authority.clone(),
                    client: CertifiedKey {
                        certificate: certificate.clone(),
                        private_key: private_key.clone(),
                    },
                })
            }
            _ => {
                return Err(malformed(
                    "the TLS part is not an authority certificate, a certificate and a private key",
                ));
            }
        };
        Ok(Credentials {
            user: user.to_string(),
            password: password.to_string(),
            tls,
        })
    }

    /// The file's text: the `user:password` line, then the TLS blocks if any.
    fn to_text(&self) -> String {
        let mut text = format!("{}:{}\n", self.user, self.password);
        if let Some(tls) = &self.tls {
            for block in [
                &tls.authority,
                &tls.client.certificate,
                &tls.client.private_key,
            ] {
                text.push_str(block.trim_end());
                text.push('\n');
            }
        }
        text
    }

    /// Replaces `path` with these credentials (mode 0600, written to a temporary file
    /// and renamed, so a reader never sees half a file).
    pub fn write(&self, path: &Path) -> Result<(), CredentialsError> {
        write_private(path, &self.to_text())
    }

    /// New credentials: [`REMOTE_USER`] with a fresh random password, no TLS part.
    pub fn generate() -> Result<Credentials, CredentialsError> {
        let password = random_password().map_err(|source| CredentialsError::Io {
            path: PathBuf::from("/dev/urandom"),
            source,
        })?;
        Ok(Credentials {
            user: REMOTE_USER.to_string(),
            password,
            tls: None,
        })
    }
}

fn temporary_beside(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

fn write_temporary(path: &Path, text: &str) -> Result<PathBuf, CredentialsError> {
    let temporary = temporary_beside(path);
    let io = |source| CredentialsError::Io {
        path: temporary.clone(),
        source,
    };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(&temporary).map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)?;
    file.sync_all().map_err(io)?;
    Ok(temporary)
}

/// Writes `text` to `path` (mode 0600) through a temporary file and a rename.
pub(crate) fn write_private(path: &Path, text: &str) -> Result<(), CredentialsError> {
    let temporary = write_temporary(path, text)?;
    std::fs::rename(&temporary, path).map_err(|source| CredentialsError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Creates `path` with `text` (mode 0600) unless it exists; false when another
/// process had created it (its content is then left as it is).
pub(crate) fn create_private(path: &Path, text: &str) -> Result<bool, CredentialsError> {
    let temporary = write_temporary(path, text)?;
    let linked = std::fs::hard_link(&temporary, path);
    let _ = std::fs::remove_file(&temporary);
    match linked {
        Ok(()) => Ok(true),
        Err(error) if error.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(source) => Err(CredentialsError::Io {
            path: path.to_path_buf(),
            source,
        }),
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

    /// The listener's files under `dir`, named as in a run directory.
    fn listener_files(dir: &std::path::Path) -> crate::ListenerFiles {
        crate::ListenerFiles {
            credentials: dir.join("remote-credentials"),
            dictionary: dir.join("remote-dictionary"),
            tls_authority: dir.join("remote-tls-authority.pem"),
        }
    }

    /// A fresh directory, removed when the guard drops (pass or fail).
    fn temp_dir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("priornav-credentials-{name}-"))
            .tempdir()
            .unwrap()
    }

    #[test]
    fn created_credentials_are_random_private_and_read_back() {
        let tmp = temp_dir("create");
        let dir = tmp.path();
        let a = Credentials::generate().unwrap();
        let b = Credentials::generate().unwrap();
        a.write(&dir.join("a")).unwrap();
        assert_eq!(a.user, REMOTE_USER);
        assert_eq!(a.password.len(), 2 * PASSWORD_BYTES);
        assert_ne!(a.password, b.password);
        assert_eq!(Credentials::read(&dir.join("a")).unwrap(), a);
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
        // create_private never replaces what another process created.
        assert!(!create_private(&dir.join("a"), "x:y\n").unwrap());
        assert_eq!(Credentials::read(&dir.join("a")).unwrap(), a);
    }

    #[test]
    fn a_tls_bundle_is_made_once_read_back_whole_and_kept_across_listens() {
        let tmp = temp_dir("tls");
        let dir = tmp.path();
        let files = listener_files(dir);
        let (first, secrets) = files.prepare("quic/127.0.0.1:7447", "run-a").unwrap();
        let tls = first.tls.clone().expect("a quic/ bundle has its TLS part");
        assert!(tls.client.private_key.contains("PRIVATE KEY"));
        assert!(!format!("{first:?}").contains(&tls.client.private_key));
        assert_eq!(Credentials::read(&files.credentials).unwrap(), first);
        assert_eq!(
            std::fs::read_to_string(&files.dictionary).unwrap(),
            format!("{}:{}\n", first.user, first.password)
        );
        assert!(secrets.tls.is_some());
        // A restart keeps the bundle (actors hold copies) and issues a new server
        // certificate from the same authority.
        let (again, secrets_again) = files.prepare("quic/127.0.0.1:7447", "run-a").unwrap();
        assert_eq!(again, first);
        assert_ne!(
            secrets_again.tls.unwrap().server.certificate,
            secrets.tls.unwrap().server.certificate
        );
        // A tcp/ run's bundle has no TLS part.
        let tcp = crate::ListenerFiles {
            credentials: dir.join("tcp-credentials"),
            ..files.clone()
        };
        let (plain, plain_secrets) = tcp.prepare("tcp/127.0.0.1:7447", "run-b").unwrap();
        assert!(plain.tls.is_none() && plain_secrets.tls.is_none());
    }

    #[test]
    fn the_bundle_is_written_last_so_its_presence_means_every_listener_file_is_there() {
        let tmp = temp_dir("order");
        let dir = tmp.path();
        let files = listener_files(dir);
        // A directory where the dictionary goes: writing it fails.
        std::fs::create_dir(&files.dictionary).unwrap();
        assert!(files.prepare("quic/127.0.0.1:7447", "run-a").is_err());
        assert!(
            !files.credentials.exists(),
            "the bundle appeared before the dictionary was written"
        );
        // Once the dictionary can be written, all three appear.
        std::fs::remove_dir(&files.dictionary).unwrap();
        files.prepare("quic/127.0.0.1:7447", "run-a").unwrap();
        for file in [&files.credentials, &files.dictionary, &files.tls_authority] {
            assert!(file.exists(), "{}", file.display());
        }
    }

    #[test]
    fn malformed_files_are_named_errors() {
        let tmp = temp_dir("malformed");
        let dir = tmp.path();
        for (text, reason) in [
            ("", "empty"),
            ("nocolon\n", "no ':'"),
            (":pw\n", "empty user"),
            ("a:b\nc:d\n", "not part of a PEM block"),
            (
                "a:b\n-----BEGIN CERTIFICATE-----\nAAAA\n",
                "without its END line",
            ),
            (
                "a:b\n-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n",
                "the TLS part",
            ),
        ] {
            let path = dir.join("c");
            std::fs::write(&path, text).unwrap();
            let error = Credentials::read(&path).unwrap_err().to_string();
            assert!(error.contains(reason), "{text:?}: {error}");
            assert!(error.contains(&path.display().to_string()), "{error}");
        }
        let missing = Credentials::read(&dir.join("missing")).unwrap_err();
        assert!(matches!(missing, CredentialsError::Io { .. }));
    }
}
