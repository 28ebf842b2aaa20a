//! Certificates for `tls/` endpoints: a certificate authority per run, which issues the
//! learner's server certificate at every start and one client certificate for the
//! run's remote actors. Key generation and signing are rcgen's (on ring, the backend
//! rustls already uses in Zenoh's TLS link); nothing cryptographic is written here.
//!
//! What each side checks (mutual TLS, [`crate::session`]):
//! - The learner accepts only a client that presents a certificate signed by the run's
//!   authority. Its private key stays in the run directory (`remote-tls-authority.pem`,
//!   mode 0600); the actors' certificate and key travel in the credentials bundle.
//!   Someone on the path who is not given the bundle cannot open a session with the
//!   learner, so cannot read its weights, send it trajectories or relay another
//!   actor's session (the user-password challenge alone could be relayed).
//! - The actor checks the learner's certificate chain and that it names the host the
//!   actor connects to. It trusts the run's authority, but Zenoh 1.10's TLS client also
//!   adds the Web PKI roots to every trust store, so a strict pin (the run's authority
//!   only) cannot be configured through Zenoh; a publicly issued certificate for the
//!   learner's host name would also pass. The learner's names are the listening host,
//!   the machine's host name, `localhost`, `127.0.0.1` and `::1`.

use std::path::Path;

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};

pub use crate::certified_key::CertifiedKey;
use crate::credentials::{CredentialsError, create_private};

/// Why a certificate could not be made or read.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// rcgen refused (a malformed key file, a name that is no DNS name or address).
    #[error("{what}: {source}")]
    Certificate {
        /// What was being made or read.
        what: String,
        /// rcgen's error.
        source: rcgen::Error,
    },
    /// The authority's key file could not be read or written.
    #[error(transparent)]
    File(#[from] CredentialsError),
}

/// The run's certificate authority: its key (kept in the run directory) and the
/// parameters its certificate is made from.
pub struct RunAuthority {
    key: KeyPair,
    params: CertificateParams,
}

impl std::fmt::Debug for RunAuthority {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunAuthority").finish_non_exhaustive()
    }
}

fn rcgen_error(what: impl Into<String>) -> impl FnOnce(rcgen::Error) -> TlsError {
    let what = what.into();
    move |source| TlsError::Certificate { what, source }
}

fn named(common_name: String) -> DistinguishedName {
    let mut name = DistinguishedName::new();
    name.push(DnType::CommonName, common_name);
    name
}

impl RunAuthority {
    /// Reads the authority's key from `path`, or creates it (mode 0600) when the file
    /// does not exist. The certificate is made again from the key each time: the
    /// subject and key are the same, so every certificate it ever issued still verifies.
    pub fn read_or_create(path: &Path, run_id: &str) -> Result<RunAuthority, TlsError> {
        let key = if path.exists() {
            let pem = std::fs::read_to_string(path).map_err(|source| CredentialsError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            KeyPair::from_pem(&pem).map_err(rcgen_error(format!(
                "{}: not the run's certificate authority key",
                path.display()
            )))?
        } else {
            let key = KeyPair::generate().map_err(rcgen_error("generating a key"))?;
            if !create_private(path, &key.serialize_pem())? {
                // Another process created it first: use theirs.
                return RunAuthority::read_or_create(path, run_id);
            }
            key
        };
        let mut params = CertificateParams::default();
        params.distinguished_name = named(format!("priornav run {run_id} authority"));
        params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        params.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        Ok(RunAuthority { key, params })
    }

    /// The authority's certificate (PEM), the trust anchor of both sides.
    pub fn certificate(&self) -> Result<String, TlsError> {
        Ok(self
            .params
            .self_signed(&self.key)
            .map_err(rcgen_error("the authority's certificate"))?
            .pem())
    }

    /// A fresh key and server certificate for the learner, valid for `names` (DNS
    /// names or IP addresses).
    pub fn issue_learner(&self, names: &[String]) -> Result<CertifiedKey, TlsError> {
        self.issue(
            names.to_vec(),
            "priornav learner",
            ExtendedKeyUsagePurpose::ServerAuth,
        )
    }

    /// A fresh key and client certificate for the run's remote actors.
    pub fn issue_actor(&self) -> Result<CertifiedKey, TlsError> {
        self.issue(
            vec!["priornav-actor".to_string()],
            "priornav actor",
            ExtendedKeyUsagePurpose::ClientAuth,
        )
    }

    fn issue(
        &self,
        names: Vec<String>,
        common_name: &str,
        usage: ExtendedKeyUsagePurpose,
    ) -> Result<CertifiedKey, TlsError> {
        let what = format!("a certificate for {names:?}");
        let mut params = CertificateParams::new(names).map_err(rcgen_error(what.clone()))?;
        params.distinguished_name = named(common_name.to_string());
        params.is_ca = IsCa::ExplicitNoCa;
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![usage];
        params.use_authority_key_identifier_extension = true;
        let key = KeyPair::generate().map_err(rcgen_error("generating a key"))?;
        let issuer = Issuer::from_params(&self.params, &self.key);
        let certificate = params.signed_by(&key, &issuer).map_err(rcgen_error(what))?;
        Ok(CertifiedKey {
            certificate: certificate.pem(),
            private_key: key.serialize_pem(),
        })
    }
}

/// The names the learner's certificate carries when it listens on `host`: that host
/// unless it is a wildcard, this machine's host name, and the loopback names.
pub fn learner_names(host: &str) -> Vec<String> {
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let mut names = Vec::new();
    if !matches!(host, "0.0.0.0" | "::") {
        names.push(host.to_string());
    }
    if let Some(name) = machine_host_name() {
        names.push(name);
    }
    for loopback in ["localhost", "127.0.0.1", "::1"] {
        names.push(loopback.to_string());
    }
    let mut seen = std::collections::HashSet::new();
    names.retain(|name| seen.insert(name.clone()));
    names
}

/// This machine's host name (Linux: the kernel's; elsewhere `$HOSTNAME`), if any.
pub fn machine_host_name() -> Option<String> {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|name| name.trim().to_string())
        .filter(|name| !name.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_authority_is_kept_private_and_read_back_with_the_same_key() {
        let dir = tempfile::Builder::new()
            .prefix("priornav-tls-")
            .tempdir()
            .unwrap();
        let path = dir.path().join("authority.pem");
        let first = RunAuthority::read_or_create(&path, "r1").unwrap();
        let again = RunAuthority::read_or_create(&path, "r1").unwrap();
        assert_eq!(first.key.public_key_raw(), again.key.public_key_raw());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        let learner = first.issue_learner(&learner_names("10.0.0.7")).unwrap();
        assert!(
            learner
                .certificate
                .starts_with("-----BEGIN CERTIFICATE-----")
        );
        assert!(learner.private_key.contains("PRIVATE KEY"));
        assert!(!format!("{learner:?}").contains(&learner.private_key));
        // A file that is no key is a named error, not a panic.
        std::fs::write(&path, "not a key").unwrap();
        let error = RunAuthority::read_or_create(&path, "r1")
            .unwrap_err()
            .to_string();
        assert!(error.contains("authority key"), "{error}");
    }

    #[test]
    fn the_learner_is_named_by_its_host_and_the_loopback_names_but_never_a_wildcard() {
        let names = learner_names("0.0.0.0");
        assert!(!names.iter().any(|n| n == "0.0.0.0"));
        for loopback in ["localhost", "127.0.0.1", "::1"] {
            assert!(names.iter().any(|n| n == loopback), "{names:?}");
        }
        let names = learner_names("learner.lab");
        assert_eq!(names[0], "learner.lab");
        assert_eq!(
            learner_names("127.0.0.1")
                .iter()
                .filter(|n| *n == "127.0.0.1")
                .count(),
            1
        );
        assert!(!learner_names("[::]").iter().any(|n| n == "::"));
    }
}
