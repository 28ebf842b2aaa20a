//! The zero-copy transport between actors and the learner, over iceoryx2
//! publish-subscribe in shared memory.
//!
//! ```text
//!   actor k: TrajectoryPublisher --- priornav/<run>/trajectories ---> TrajectorySubscriber: learner
//!   actor k: WeightsSubscriber  <--- priornav/<run>/weights -------- WeightsPublisher:     learner
//! ```
//!
//! A trajectory is written in place into a loaned shared-memory sample and read in place
//! by the learner after [`validate`]; weights are one `[f32]` slice that each actor
//! copies into its own buffer. No serialization on the data path.
//!
//! Typical actor loop:
//! ```text
//! let shutdown = ShutdownFlag::install()?;                 // first, before any port
//! let node = TransportNode::create("actor-3")?;
//! let services = open_services(&node, &ServiceNames::for_run(run_id)?, &config)?;
//! let mut trajectories = services.trajectory_publisher(3, layout, hash, num_actions)?;
//! let mut weights = services.weights_subscriber(weights_expectation)?;
//! trajectories.wait_for_subscriber(&node, timeout, Some(&shutdown))?;   // handshake
//! while !shutdown.requested() {
//!     if let Some(w) = weights.latest()? { policy.load(w.params, w.policy_version) }
//!     let mut loan = trajectories.loan(policy_version)?;
//!     rollout(loan.regions());                              // write in place
//!     if loan.send()? == 0 { /* nobody got it: learner gone or not there yet */ }
//! }
//! ```
//!
//! # iceoryx2 0.10 traps and how this module avoids them
//! - Sends right after a publisher is created can reach 0 subscribers and the sample is
//!   lost: `send()` returns the recipient count, [`TrajectoryPublisher::wait_for_subscriber`]
//!   is the handshake, and headers carry a sequence number so the learner sees gaps.
//! - A blocking backpressure strategy leaves publishers blocked on a killed subscriber
//!   until dead nodes are cleaned: the trajectory publisher retries for at most
//!   [`TransportConfig::send_timeout`] and then discards ([`open_services`] documents it),
//!   and [`cleanup_dead_nodes`] frees the dead ports. (Measured here: a subscriber
//!   only counts as connected once it has called `receive`; a full queue towards one
//!   that never did is dropped at once with 0 recipients, no wait. A killed learner
//!   that had received keeps its queue connected, and then the bounded wait applies.)
//! - The default `max_publishers` is 2 and a service's shared memory is
//!   (subscribers × (buffer + borrowed) + history + loaned) × sample size: both services
//!   are sized from [`TransportConfig`] ([`TransportConfig::weights_memory_bytes`]).
//! - A late subscriber gets history only when the publisher sends or calls
//!   `update_connections`: [`WeightsPublisher::update_connections`].
//! - The default signal handling swallows SIGINT unless the loop calls `Node::wait`, and
//!   SIGTERM kills without cleanup: nodes disable it and [`ShutdownFlag`] owns both.
//!
//! # Layout
//! - [`actor_link`]: the actor's side of any transport ([`actor_link::ActorLink`]), and
//!   its shared-memory implementation; [`newest_weights`]: the weights buffer every
//!   actor transport's subscriber keeps (below both `actor_link` and `services`).
//! - [`learner_link`]: the learner's side of any transport ([`learner_link::LearnerLink`]),
//!   drop reasons and sequence gaps, and its shared-memory implementation.
//! - [`messages`]: headers, payload layout, `TrajectoryView`, validation, `MessageError`;
//!   [`region`] names the payload's regions, [`domain`] the values a task's
//!   trajectory may hold (both below `messages`, which checks them).
//! - [`gradient_message`]: what an actor of an actor-gradients run sends instead of
//!   its trajectory (the rollout's gradient, on the trajectory service), its validation.
//! - [`batch_mapping`]: message <-> batch, both directions (collect into a loaned
//!   message; copy a validated message into its slot of the update batch).
//! - [`services`]: names, the wiring function, the four port types (the weights ports in
//!   `services/weights_ports.rs`), dead-node cleanup.
//! - [`shared_memory`]: what a run's services will map in `/dev/shm` (checked before
//!   a run starts) and what a stopped run left there.
//! - [`shutdown`]: `ShutdownFlag` (SIGINT/SIGTERM through signal-hook).

pub mod actor_link;
pub mod batch_mapping;
pub mod domain;
pub mod gradient_message;
pub mod learner_link;
pub mod messages;
pub mod newest_weights;
pub mod region;
pub mod services;
pub mod shared_memory;
pub mod shutdown;

pub use batch_mapping::{BatchCopyError, copy_message_into_batch};
pub use domain::ValueDomain;
pub use gradient_message::{
    GRADIENT_MAGIC, GradientExpectation, GradientView, LOSS_TERMS, encode_loss_terms,
    gradient_payload_len, loss_from_terms, loss_terms, validate_gradient,
};
pub use messages::{
    EpisodeSummary, Expectation, MAX_ENV_STEPS_PER_MESSAGE, MAX_EPISODES_PER_MESSAGE,
    MESSAGE_VERSION, MessageError, TRAJECTORY_MAGIC, TrajectoryHeader, TrajectoryLayout,
    TrajectoryRegionsMut, TrajectoryView, WEIGHTS_MAGIC, WeightsExpectation, WeightsHeader,
    WeightsView, decode_index, encode_index, validate, validate_weights,
};
pub use newest_weights::NewestWeights;
pub use region::Region;
pub use services::{
    DeadNodeCleanup, GradientLoan, Ipc, ReceivedTrajectory, ServiceNames, Services, TrajectoryLoan,
    TrajectoryPublisher, TrajectorySubscriber, TransportConfig, TransportNode, WeightsPublisher,
    WeightsSubscriber, cleanup_dead_nodes, open_services,
};
pub use shutdown::ShutdownFlag;

/// Everything that can go wrong in the transport. iceoryx2's errors are kept as text
/// (their types are generic over the service flavour and not worth exposing).
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// A run id that cannot be part of a service name.
    #[error("invalid run id {run_id:?}: {reason}")]
    InvalidRunId {
        /// The rejected id.
        run_id: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// iceoryx2 rejected a node or service name.
    #[error("invalid {what} name {name:?}: {message}")]
    InvalidName {
        /// "node" or "service".
        what: &'static str,
        /// The rejected name.
        name: String,
        /// iceoryx2's reason.
        message: String,
    },
    /// A [`TransportConfig`] field is unusable.
    #[error("invalid transport config: `{field}` {reason}")]
    InvalidConfig {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create iceoryx2 node: {0}")]
    Node(String),
    /// A service could not be opened or created (also: it exists with incompatible
    /// settings, e.g. another process runs with a different config or message version).
    #[error("cannot open service {service}: {message}")]
    OpenService {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        message: String,
    },
    /// A publisher or subscriber could not be created (e.g. all port slots taken).
    #[error("cannot create {port} on {service}: {message}")]
    CreatePort {
        /// Service name.
        service: String,
        /// Which port.
        port: &'static str,
        /// iceoryx2's error.
        message: String,
    },
    /// No shared-memory sample could be loaned.
    #[error("cannot loan a sample on {service}: {message}")]
    Loan {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        message: String,
    },
    /// A loaned sample could not be sent.
    #[error("cannot send on {service}: {message}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        message: String,
    },
    /// Receiving failed (e.g. too many samples held at once).
    #[error("cannot receive on {service}: {message}")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        message: String,
    },
    /// Connecting to new ports failed.
    #[error("cannot update connections on {service}: {message}")]
    Connections {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        message: String,
    },
    /// Weights of the wrong length were handed to [`WeightsPublisher::publish`].
    #[error("weights hold {got} floats, the publisher was built for {expected}")]
    WeightsLength {
        /// The publisher's parameter count.
        expected: usize,
        /// The given slice's length.
        got: usize,
    },
    /// A signal handler could not be installed.
    #[error("cannot install the {signal} handler: {message}")]
    Signal {
        /// "SIGINT" or "SIGTERM".
        signal: &'static str,
        /// The OS error.
        message: String,
    },
}
