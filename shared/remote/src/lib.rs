//! Remote actors over Zenoh: actors on other hosts join a training run through an
//! authenticated session with the learner, over TLS with certificates on both sides
//! (`quic/`) or plain TCP (`tcp/`, unencrypted), while local actors stay on iceoryx2
//! shared memory.
//!
//! ```text
//!   host B: actor --connect quic/A:7447 ──┐  Zenoh client: user + password and the
//!   host C: actor --connect quic/A:7447 ──┤  run's certificates (the credentials bundle)
//!                                        v
//!   host A: learner serve ── LearnerGateway (Zenoh peer listening on quic/A:7447)
//!                        └── iceoryx2 services ── local actors
//! ```
//!
//! Both paths carry the same messages (`runtime::transport::messages`): the remote
//! path writes them as bytes ([`wire`]) and the receiver validates the decoded message
//! with the same `validate` / `validate_weights` the shared-memory path uses.
//!
//! Plumbing only: nothing here computes a number of the learning.
//!
//! - [`wire`]: the byte layout of both messages, decoding with named errors.
//! - [`credentials`]: the run's credentials bundle (user, password, TLS material).
//! - [`tls`]: the run's certificate authority and the certificates it issues.
//!   Both carry a `CertifiedKey` (its own file, below them).
//! - [`session`]: Zenoh configurations (listening peer, client), key expressions.
//! - [`gateway`]: the learner's end. [`link`]: the actor's end.

mod certified_key;
pub mod credentials;
pub mod gateway;
pub mod link;
pub mod session;
#[cfg(test)]
mod test_ports;
pub mod tls;
pub mod wire;

pub use credentials::{ActorTls, Credentials, CredentialsError};
pub use gateway::{GatewayCounters, LearnerGateway, ListenerFiles, RemoteLearnerLink};
pub use link::{
    RemoteLink, RemoteLoan, RemoteSession, RemoteTrajectoryPublisher, RemoteWeightsSubscriber,
    WeightsRejection,
};
pub use session::Transport;
pub use wire::{RemoteTrajectory, WireError};

/// Everything that can go wrong on the remote path.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// The address is not a usable `tcp/HOST:PORT` or `quic/HOST:PORT`.
    #[error("invalid endpoint {endpoint:?}: {reason}")]
    Endpoint {
        /// What was given.
        endpoint: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The Zenoh session could not be opened: nobody listens there, the credentials
    /// were refused, or the address cannot be bound.
    #[error(
        "cannot open a Zenoh session on {endpoint}: {message} (is the learner listening there, and are the credentials this run's?)"
    )]
    Session {
        /// The address.
        endpoint: String,
        /// Zenoh's error.
        message: String,
    },
    /// A publisher, subscriber or queryable could not be declared.
    #[error("cannot declare {what}: {message}")]
    Declare {
        /// Which declaration.
        what: &'static str,
        /// Zenoh's error.
        message: String,
    },
    /// Receiving failed.
    #[error("receive failed: {0}")]
    Receive(String),
    /// Sending failed.
    #[error("send failed: {0}")]
    Send(String),
    /// The learner at the address trains another run.
    #[error("the learner at {endpoint} trains run {served:?}, not {expected:?} (check --run-id)")]
    WrongRun {
        /// The address.
        endpoint: String,
        /// The run asked for.
        expected: String,
        /// The run it serves.
        served: String,
    },
    /// The learner answered something this version does not understand.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// The credentials file.
    #[error(transparent)]
    Credentials(#[from] CredentialsError),
    /// A TLS certificate could not be made or read.
    #[error(transparent)]
    Tls(#[from] tls::TlsError),
}
