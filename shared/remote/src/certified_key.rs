//! A certificate with its private key: what the run's authority issues
//! ([`crate::tls`]) and the credentials bundle carries to the actors
//! ([`crate::credentials`]); in a file of its own so that both import it and neither
//! imports the other for it.

/// A certificate and its private key, both PEM.
#[derive(Clone, PartialEq, Eq)]
pub struct CertifiedKey {
    /// The certificate (PEM).
    pub certificate: String,
    /// Its private key (PKCS#8 PEM).
    pub private_key: String,
}

impl std::fmt::Debug for CertifiedKey {
    /// Never prints the key.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CertifiedKey")
            .field("certificate", &self.certificate)
            .field("private_key", &"<hidden>")
            .finish()
    }
}
