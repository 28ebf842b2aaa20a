//! The two iceoryx2 publish-subscribe services of a run and their ports: trajectories
//! (actors publish, the learner subscribes) and weights (the learner publishes, actors
//! subscribe). All quality-of-service settings live in [`open_services`].
//!
//! Ports are built on `ipc_threadsafe` services so they are `Send` and a process may
//! hand them to a worker thread; the extra mutex costs nothing next to a megabyte copy.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo, ReceiveError};
use iceoryx2::prelude::{NodeName, PortFactory as _, ServiceName, SignalHandlingMode};
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::ipc_threadsafe;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::TransportError;
use super::messages::{
    EpisodeSummary, Expectation, MESSAGE_VERSION, MessageError, TRAJECTORY_MAGIC, TrajectoryHeader,
    TrajectoryLayout, TrajectoryRegionsMut, TrajectoryView, WeightsExpectation, WeightsHeader,
    validate,
};
use super::newest_weights::NewestWeights;
use super::shutdown::ShutdownFlag;

mod weights_ports;
pub use weights_ports::{WeightsPublisher, WeightsSubscriber};

/// The iceoryx2 service flavour: inter-process, ports `Send + Sync`.
pub type Ipc = ipc_threadsafe::Service;

/// Extra port slots beyond the configured processes: a process that died keeps its port
/// registered until someone cleans dead nodes, and its restarted successor must still
/// find a free slot. Two covers a restart racing one stale port.
pub const RESTART_SPARE_PORTS: usize = 2;

/// Longest run id: keeps service names far below iceoryx2's 255-byte limit.
pub const MAX_RUN_ID_LEN: usize = 64;

/// Sizes and timeouts of the transport, one value shared by every process of a run (the
/// services are created by whoever comes first and opened with the same settings by the
/// rest; a process with different settings is refused when it opens them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransportConfig {
    /// Actors that may run at once: trajectory publishers and weights subscribers.
    pub max_actors: usize,
    /// Trajectories queued per actor at the learner before an actor's send waits.
    pub trajectory_buffer: usize,
    /// Trajectories the learner may hold received at once.
    pub trajectory_borrowed: usize,
    /// How long an actor's send waits for room in a full learner queue before it
    /// discards the trajectory for that learner (bounded backpressure: a dead or stuck
    /// learner never blocks an actor for longer than this per send).
    pub send_timeout: Duration,
}

/// How long an actor's send sleeps between looks at a full learner queue: a freed slot
/// is taken at most this late, against a compact learner update of tens of ms.
pub const BACKPRESSURE_POLL: Duration = Duration::from_micros(200);

impl Default for TransportConfig {
    /// 8 actors; the learner queues 2 trajectories per actor and holds 2 (enough to
    /// overlap receiving with an update); 2 s of backpressure, longer than a learner
    /// update of the compact model, far shorter than a supervisor's restart delay.
    fn default() -> Self {
        TransportConfig {
            max_actors: 8,
            trajectory_buffer: 2,
            trajectory_borrowed: 2,
            send_timeout: Duration::from_secs(2),
        }
    }
}

impl TransportConfig {
    /// Learner-side trajectory subscribers: the learner plus spares for a restart.
    fn trajectory_subscribers(&self) -> usize {
        1 + RESTART_SPARE_PORTS
    }

    /// Actor-side weights subscribers.
    fn weights_subscribers(&self) -> usize {
        self.max_actors + RESTART_SPARE_PORTS
    }

    /// Nodes (processes) on each service: actors, learner, spares, one tool.
    fn max_nodes(&self) -> usize {
        self.max_actors + 1 + RESTART_SPARE_PORTS + 1
    }

    /// Shared memory one actor's trajectory publisher maps, in bytes: iceoryx2
    /// preallocates subscribers × (buffer + borrowed) + history (0) + loaned (1)
    /// samples of the message size (header + payload).
    pub fn trajectory_memory_bytes(&self, layout: &TrajectoryLayout) -> usize {
        self.rollout_message_memory_bytes(layout.total_len())
    }

    /// [`TransportConfig::trajectory_memory_bytes`] for messages of `payload_len`
    /// floats on the trajectory service (a trajectory's, or a gradient's in an
    /// actor-gradients run: [`super::gradient_message::gradient_payload_len`]).
    pub fn rollout_message_memory_bytes(&self, payload_len: usize) -> usize {
        let samples =
            self.trajectory_subscribers() * (self.trajectory_buffer + self.trajectory_borrowed) + 1;
        samples * (size_of::<TrajectoryHeader>() + payload_len * size_of::<f32>())
    }

    /// Shared memory the learner's weights publisher maps, in bytes: subscribers ×
    /// (buffer 1 + borrowed 1) + history 1 + loaned 1 samples of P floats. This is
    /// address space; pages are only committed for the samples actually written.
    pub fn weights_memory_bytes(&self, num_params: usize) -> usize {
        let samples = self.weights_subscribers() * 2 + 2;
        samples * (size_of::<WeightsHeader>() + num_params * size_of::<f32>())
    }

    fn check(&self) -> Result<(), TransportError> {
        let bad = |field, reason| Err(TransportError::InvalidConfig { field, reason });
        if self.max_actors == 0 {
            return bad("max_actors", "must be at least 1");
        }
        if self.trajectory_buffer == 0 {
            return bad("trajectory_buffer", "must be at least 1");
        }
        if self.trajectory_borrowed == 0 {
            return bad("trajectory_borrowed", "must be at least 1");
        }
        Ok(())
    }
}

/// The service names of one run: `priornav/<run_id>/trajectories` and
/// `priornav/<run_id>/weights`. Two runs with different ids never meet.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceNames {
    /// `priornav/<run_id>/trajectories`
    pub trajectories: String,
    /// `priornav/<run_id>/weights`
    pub weights: String,
}

impl ServiceNames {
    /// Names for `run_id`, which must be 1 to [`MAX_RUN_ID_LEN`] characters of
    /// `A-Z a-z 0-9 _ - .` (no `/`, so a run id cannot reach into another namespace).
    pub fn for_run(run_id: &str) -> Result<Self, TransportError> {
        let bad = |reason| {
            Err(TransportError::InvalidRunId {
                run_id: run_id.to_string(),
                reason,
            })
        };
        if run_id.is_empty() {
            return bad("it is empty");
        }
        if run_id.len() > MAX_RUN_ID_LEN {
            return bad("it is longer than 64 bytes");
        }
        if !run_id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        {
            return bad("only A-Z, a-z, 0-9, '_', '-' and '.' are allowed");
        }
        Ok(ServiceNames {
            trajectories: format!("priornav/{run_id}/trajectories"),
            weights: format!("priornav/{run_id}/weights"),
        })
    }
}

/// What a dead-node cleanup did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DeadNodeCleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (permissions, or another process is
    /// cleaning them).
    pub failed: u64,
}

/// One process's iceoryx2 node, built with signal handling disabled so that
/// [`ShutdownFlag`] keeps SIGINT and SIGTERM (see [`super::shutdown`]).
#[derive(Debug)]
pub struct TransportNode {
    node: Node<Ipc>,
}

impl TransportNode {
    /// Creates the node; `name` (e.g. `actor-3`) shows up in iceoryx2's node listing.
    pub fn create(name: &str) -> Result<Self, TransportError> {
        let node_name = NodeName::new(name).map_err(|error| TransportError::InvalidName {
            what: "node",
            name: name.to_string(),
            message: format!("{error:?}"),
        })?;
        // iceoryx2 warns on every start that no config file was loaded (we configure
        // every service in code); show only its errors unless RUST_LOG or
        // IOX2_LOG_LEVEL says else.
        crate::diagnostics::set_iceoryx2_log_level();
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|error| TransportError::Node(error.to_string()))?;
        Ok(TransportNode { node })
    }

    /// Sleeps for `cycle`; returns early when a signal arrives (the caller then checks
    /// its [`ShutdownFlag`]).
    pub fn wait(&self, cycle: Duration) {
        // With signal handling disabled the only error is "interrupted by a signal",
        // which is exactly the early return we want.
        let _ = self.node.wait(cycle);
    }

    /// Removes the resources of every dead node on this machine (a killed actor's or
    /// learner's ports), waiting up to `timeout` per node another process is cleaning.
    /// After it, publishers no longer wait on a dead subscriber's full queue and the
    /// dead ports' slots are free again.
    pub fn cleanup_dead_nodes(&self, timeout: Duration) -> DeadNodeCleanup {
        let state = self.node.blocking_cleanup_dead_nodes(timeout);
        DeadNodeCleanup {
            cleaned: state.cleanups,
            failed: state.failed_cleanups,
        }
    }

    /// The iceoryx2 node, for anything this module does not wrap.
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }
}

/// Cleans dead nodes without a node of one's own (for the supervisor): creates a
/// short-lived node and runs [`TransportNode::cleanup_dead_nodes`].
pub fn cleanup_dead_nodes(timeout: Duration) -> Result<DeadNodeCleanup, TransportError> {
    let node = TransportNode::create("priornav-cleanup")?;
    Ok(node.cleanup_dead_nodes(timeout))
}

type TrajectoryFactory = PortFactory<Ipc, [f32], TrajectoryHeader>;
type WeightsFactory = PortFactory<Ipc, [f32], WeightsHeader>;

/// The opened services of a run; cheap to clone, every port keeps one.
#[derive(Clone, Debug)]
pub struct Services {
    trajectories: Arc<TrajectoryFactory>,
    weights: Arc<WeightsFactory>,
    names: ServiceNames,
    config: TransportConfig,
}

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(|error| TransportError::InvalidName {
        what: "service",
        name: name.to_string(),
        message: error.to_string(),
    })
}

/// Opens (or creates) both services of a run with every setting in one place.
///
/// Trajectories (actor → learner):
/// - `max_publishers = max_actors + spares`: iceoryx2's default of 2 would refuse the
///   third actor.
/// - `max_subscribers = 1 + spares`: one learner, plus a restarted one while the dead
///   one's port is still registered.
/// - `subscriber_max_buffer_size = trajectory_buffer`, `history_size = 0`: a learner
///   that (re)starts wants fresh trajectories, not old ones.
/// - `enable_safe_overflow(false)` + a bounded-retry backpressure handler on each
///   publisher (see [`Services::trajectory_publisher`]): a slow learner slows the actors
///   down instead of silently losing data, a dead one costs an actor at most
///   `send_timeout` per send.
///
/// Weights (learner → actors):
/// - `history_size = 1`: a (re)starting actor gets the latest weights at once.
/// - `subscriber_max_buffer_size = 1`, `subscriber_max_borrowed_samples = 1`,
///   `enable_safe_overflow(true)`: only the newest weights matter, a new publish
///   replaces an unread one and never waits on a slow actor. Memory is
///   (subscribers × 2 + 2) × P floats ([`TransportConfig::weights_memory_bytes`]).
/// - `max_subscribers = max_actors + spares`, `max_publishers = 1 + spares`.
pub fn open_services(
    node: &TransportNode,
    names: &ServiceNames,
    config: &TransportConfig,
) -> Result<Services, TransportError> {
    config.check()?;
    let open_error = |service: &str, error: &dyn std::fmt::Display| TransportError::OpenService {
        service: service.to_string(),
        message: error.to_string(),
    };

    // Trajectories.
    let trajectories = node
        .node
        .service_builder(&service_name(&names.trajectories)?)
        .publish_subscribe::<[f32]>()
        .user_header::<TrajectoryHeader>()
        .max_publishers(config.max_actors + RESTART_SPARE_PORTS)
        .max_subscribers(config.trajectory_subscribers())
        .max_nodes(config.max_nodes())
        .subscriber_max_buffer_size(config.trajectory_buffer)
        .subscriber_max_borrowed_samples(config.trajectory_borrowed)
        .history_size(0)
        .enable_safe_overflow(false)
        .open_or_create()
        .map_err(|error| open_error(&names.trajectories, &error))?;

    // Weights.
    let weights = node
        .node
        .service_builder(&service_name(&names.weights)?)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsHeader>()
        .max_publishers(1 + RESTART_SPARE_PORTS)
        .max_subscribers(config.weights_subscribers())
        .max_nodes(config.max_nodes())
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .history_size(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|error| open_error(&names.weights, &error))?;

    Ok(Services {
        trajectories: Arc::new(trajectories),
        weights: Arc::new(weights),
        names: names.clone(),
        config: *config,
    })
}

impl Services {
    /// The names these services were opened under.
    pub fn names(&self) -> &ServiceNames {
        &self.names
    }

    /// The settings these services were opened with.
    pub fn config(&self) -> &TransportConfig {
        &self.config
    }

    /// An actor's trajectory publisher for messages of `layout`.
    pub fn trajectory_publisher(
        &self,
        actor_id: u32,
        layout: TrajectoryLayout,
        layout_hash: u64,
        num_actions: u32,
    ) -> Result<TrajectoryPublisher, TransportError> {
        let sender = RolloutSender {
            actor_id,
            layout,
            layout_hash,
            num_actions,
        };
        self.rollout_publisher(sender, OutgoingPayload::Trajectories)
    }

    /// An actor's publisher of gradient messages (an actor-gradients run) on the
    /// trajectory service: the gradients of rollouts of `layout` for a model of
    /// `num_params` parameters ([`super::gradient_message`]).
    pub fn gradient_publisher(
        &self,
        actor_id: u32,
        layout: TrajectoryLayout,
        (layout_hash, num_actions): (u64, u32),
        num_params: usize,
    ) -> Result<TrajectoryPublisher, TransportError> {
        let sender = RolloutSender {
            actor_id,
            layout,
            layout_hash,
            num_actions,
        };
        self.rollout_publisher(sender, OutgoingPayload::Gradients { num_params })
    }

    fn rollout_publisher(
        &self,
        sender: RolloutSender,
        payload: OutgoingPayload,
    ) -> Result<TrajectoryPublisher, TransportError> {
        let RolloutSender {
            actor_id,
            layout,
            layout_hash,
            num_actions,
        } = sender;
        let send_timeout = self.config.send_timeout;
        // Bounded backpressure: retry while the learner's queue is full, for at most
        // `send_timeout`, then drop the sample for that learner only (send() reports
        // the recipients that did get it). iceoryx2 calls this handler from its
        // adaptive wait, which would otherwise spin through 10,000 `sched_yield`s
        // before it sleeps: an actor waiting for the learner would take CPU from the
        // learner it waits for. Sleeping here keeps it off the cores.
        let handler = move |info: &BackpressureInfo| {
            if info.elapsed_time < send_timeout {
                std::thread::sleep(BACKPRESSURE_POLL);
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardData
            }
        };
        let publisher = self
            .trajectories
            .publisher_builder()
            .initial_max_slice_len(payload.len(&layout))
            .max_loaned_samples(1)
            .set_backpressure_handler(handler)
            .create()
            .map_err(|error| TransportError::CreatePort {
                service: self.names.trajectories.clone(),
                port: "trajectory publisher",
                message: error.to_string(),
            })?;
        Ok(TrajectoryPublisher {
            publisher,
            services: self.clone(),
            layout,
            layout_hash,
            actor_id,
            num_actions,
            payload,
            next_sequence: 0,
        })
    }

    /// The learner's trajectory subscriber; every received message is checked against
    /// `expectation`.
    pub fn trajectory_subscriber(
        &self,
        expectation: Expectation,
    ) -> Result<TrajectorySubscriber, TransportError> {
        let subscriber = self
            .trajectories
            .subscriber_builder()
            .buffer_size(self.config.trajectory_buffer)
            .create()
            .map_err(|error| TransportError::CreatePort {
                service: self.names.trajectories.clone(),
                port: "trajectory subscriber",
                message: error.to_string(),
            })?;
        Ok(TrajectorySubscriber {
            subscriber,
            services: self.clone(),
            expectation,
        })
    }

    /// The learner's weights publisher for `expectation.len` parameters.
    pub fn weights_publisher(
        &self,
        expectation: WeightsExpectation,
    ) -> Result<WeightsPublisher, TransportError> {
        let publisher = self
            .weights
            .publisher_builder()
            .initial_max_slice_len(expectation.len)
            .max_loaned_samples(1)
            .create()
            .map_err(|error| TransportError::CreatePort {
                service: self.names.weights.clone(),
                port: "weights publisher",
                message: error.to_string(),
            })?;
        Ok(WeightsPublisher {
            publisher,
            services: self.clone(),
            expectation,
        })
    }

    /// An actor's weights subscriber; allocates its own copy of the parameters once.
    pub fn weights_subscriber(
        &self,
        expectation: WeightsExpectation,
    ) -> Result<WeightsSubscriber, TransportError> {
        let subscriber = self
            .weights
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|error| TransportError::CreatePort {
                service: self.names.weights.clone(),
                port: "weights subscriber",
                message: error.to_string(),
            })?;
        Ok(WeightsSubscriber {
            subscriber,
            services: self.clone(),
            expectation,
            newest: NewestWeights::new(expectation.len),
        })
    }

    /// Trajectory subscribers currently registered (learners, live or not yet cleaned).
    pub fn trajectory_subscriber_count(&self) -> usize {
        self.trajectories.dynamic_config().number_of_subscribers()
    }

    /// Trajectory publishers currently registered (actors).
    pub fn trajectory_publisher_count(&self) -> usize {
        self.trajectories.dynamic_config().number_of_publishers()
    }

    /// Weights subscribers currently registered (actors).
    pub fn weights_subscriber_count(&self) -> usize {
        self.weights.dynamic_config().number_of_subscribers()
    }
}

fn waited_until(
    node: &TransportNode,
    timeout: Duration,
    shutdown: Option<&ShutdownFlag>,
    mut ready: impl FnMut() -> bool,
) -> bool {
    /// Poll period of the handshake: short next to a process start, long next to a check.
    const POLL: Duration = Duration::from_millis(5);
    let start = Instant::now();
    loop {
        if ready() {
            return true;
        }
        if start.elapsed() >= timeout || shutdown.is_some_and(ShutdownFlag::requested) {
            return false;
        }
        node.wait(POLL);
    }
}

/// An actor's end of the trajectory service.
///
/// Trap (iceoryx2 0.10): a publisher only connects to a subscriber when it sends or
/// updates its connections, so a send made before the learner's subscriber exists, or
/// racing its creation, reaches 0 subscribers and the sample is gone. [`TrajectoryLoan::send`]'s
/// count says so; before streaming, call [`Self::wait_for_subscriber`] (the handshake),
/// and treat a 0 count as "not delivered" (wait and retry, or count the loss).
#[derive(Debug)]
pub struct TrajectoryPublisher {
    publisher: Publisher<Ipc, [f32], TrajectoryHeader>,
    services: Services,
    layout: TrajectoryLayout,
    layout_hash: u64,
    actor_id: u32,
    num_actions: u32,
    payload: OutgoingPayload,
    next_sequence: u64,
}

/// Who sends on the trajectory service and the rollouts it sends of.
#[derive(Clone, Copy, Debug)]
struct RolloutSender {
    actor_id: u32,
    layout: TrajectoryLayout,
    layout_hash: u64,
    num_actions: u32,
}

/// What a publisher on the trajectory service sends: trajectories, or (an
/// actor-gradients run) the gradients of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum OutgoingPayload {
    Trajectories,
    Gradients { num_params: usize },
}

impl OutgoingPayload {
    /// Floats per message.
    fn len(self, layout: &TrajectoryLayout) -> usize {
        match self {
            OutgoingPayload::Trajectories => layout.total_len(),
            OutgoingPayload::Gradients { num_params } => {
                super::gradient_message::gradient_payload_len(num_params)
            }
        }
    }
}

impl TrajectoryPublisher {
    /// Loans the next message's sample in shared memory. Every payload float starts as
    /// NaN, so a region the caller forgets to write makes the receiver refuse the
    /// message instead of training on stale data.
    pub fn loan(&mut self, policy_version: u64) -> Result<TrajectoryLoan<'_>, TransportError> {
        if self.payload != OutgoingPayload::Trajectories {
            return Err(TransportError::Loan {
                service: self.services.names.trajectories.clone(),
                message: "this publisher sends gradients, not trajectories".into(),
            });
        }
        let sample = self.loan_stamped(TRAJECTORY_MAGIC, policy_version)?;
        Ok(TrajectoryLoan {
            sample,
            layout: self.layout,
            next_sequence: &mut self.next_sequence,
            service: &self.services.names.trajectories,
        })
    }

    /// Loans the next gradient message's sample (a publisher made by
    /// [`Services::gradient_publisher`]), stamped with the policy version the rollout
    /// acted with. Every payload float starts as NaN, so a gradient left unwritten is
    /// refused by the learner.
    pub fn loan_gradient(
        &mut self,
        policy_version: u64,
    ) -> Result<GradientLoan<'_>, TransportError> {
        if self.payload == OutgoingPayload::Trajectories {
            return Err(TransportError::Loan {
                service: self.services.names.trajectories.clone(),
                message: "this publisher sends trajectories, not gradients".into(),
            });
        }
        let sample = self.loan_stamped(super::gradient_message::GRADIENT_MAGIC, policy_version)?;
        Ok(GradientLoan {
            sample,
            next_sequence: &mut self.next_sequence,
            service: &self.services.names.trajectories,
        })
    }

    /// A NaN-filled sample of this publisher's payload length with a header stamped
    /// with `magic`, this actor, the next sequence number and `policy_version`.
    fn loan_stamped(
        &mut self,
        magic: u64,
        policy_version: u64,
    ) -> Result<SampleMut<Ipc, [f32], TrajectoryHeader>, TransportError> {
        let uninit = self
            .publisher
            .loan_slice_uninit(self.payload.len(&self.layout))
            .map_err(|error| TransportError::Loan {
                service: self.services.names.trajectories.clone(),
                message: error.to_string(),
            })?;
        let mut sample = uninit.write_from_fn(|_| f32::NAN);
        let header = sample.user_header_mut();
        header.magic = magic;
        header.version = MESSAGE_VERSION;
        header.layout_hash = self.layout_hash;
        header.actor_id = self.actor_id;
        header.sequence = self.next_sequence;
        header.policy_version = policy_version;
        // Bounded by TrajectoryLayout::new (T × E ≤ 1024, V and C ≤ 2^16).
        header.steps = self.layout.steps as u32;
        header.envs = self.layout.envs as u32;
        header.visual_len = self.layout.visual_len as u32;
        header.scores_len = self.layout.scores_len as u32;
        header.num_actions = self.num_actions;
        header.episode_count = 0;
        Ok(sample)
    }

    /// Waits until at least one learner subscribes (or `timeout` passes, or shutdown is
    /// requested), then connects to it. Returns whether a learner is there.
    pub fn wait_for_subscriber(
        &self,
        node: &TransportNode,
        timeout: Duration,
        shutdown: Option<&ShutdownFlag>,
    ) -> Result<bool, TransportError> {
        let found = waited_until(node, timeout, shutdown, || {
            self.services.trajectory_subscriber_count() > 0
        });
        self.update_connections()?;
        Ok(found)
    }

    /// Connects to subscribers that appeared since the last send.
    pub fn update_connections(&self) -> Result<(), TransportError> {
        self.publisher
            .update_connections()
            .map_err(|error| TransportError::Connections {
                service: self.services.names.trajectories.clone(),
                message: error.to_string(),
            })
    }

    /// Learner subscribers registered on the service.
    pub fn subscriber_count(&self) -> usize {
        self.services.trajectory_subscriber_count()
    }

    /// The message shape.
    pub fn layout(&self) -> TrajectoryLayout {
        self.layout
    }

    /// The sequence number the next loan gets (= messages sent so far).
    pub fn next_sequence(&self) -> u64 {
        self.next_sequence
    }
}

/// A loaned trajectory sample: write the regions in place, add episode summaries, send.
/// Dropping it without sending returns the sample unsent.
#[derive(Debug)]
pub struct TrajectoryLoan<'p> {
    sample: SampleMut<Ipc, [f32], TrajectoryHeader>,
    layout: TrajectoryLayout,
    next_sequence: &'p mut u64,
    service: &'p str,
}

impl TrajectoryLoan<'_> {
    /// Mutable views of every payload region inside the shared-memory sample.
    pub fn regions(&mut self) -> TrajectoryRegionsMut<'_> {
        let layout = self.layout;
        match layout.split_mut(self.sample.payload_mut()) {
            Ok(regions) => regions,
            // The sample was loaned with exactly layout.total_len() floats.
            Err(_) => unreachable!("trajectory loan length differs from its layout"),
        }
    }

    /// Records an episode that ended in this trajectory.
    pub fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        self.sample.user_header_mut().push_episode(summary)
    }

    /// The header as it will be sent.
    pub fn header(&self) -> &TrajectoryHeader {
        self.sample.user_header()
    }

    /// Sends the sample; returns how many subscribers received it (0: nobody listening
    /// yet, or the learner's queue stayed full for `send_timeout`). The sequence number
    /// advances either way, so a receiver sees lost messages as gaps.
    pub fn send(self) -> Result<usize, TransportError> {
        *self.next_sequence += 1;
        self.sample.send().map_err(|error| TransportError::Send {
            service: self.service.to_string(),
            message: error.to_string(),
        })
    }
}

/// A loaned gradient message: write the loss terms and the gradient in place, add
/// the rollout's episode summaries, send. Dropping it without sending returns the
/// sample unsent.
#[derive(Debug)]
pub struct GradientLoan<'p> {
    sample: SampleMut<Ipc, [f32], TrajectoryHeader>,
    next_sequence: &'p mut u64,
    service: &'p str,
}

impl GradientLoan<'_> {
    /// The payload: [`super::gradient_message::LOSS_TERMS`] loss terms, then the
    /// gradient (see [`super::gradient_message`]).
    pub fn payload_mut(&mut self) -> &mut [f32] {
        self.sample.payload_mut()
    }

    /// Records an episode that ended in the rollout.
    pub fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        self.sample.user_header_mut().push_episode(summary)
    }

    /// Sends the sample, as [`TrajectoryLoan::send`] does.
    pub fn send(self) -> Result<usize, TransportError> {
        *self.next_sequence += 1;
        self.sample.send().map_err(|error| TransportError::Send {
            service: self.service.to_string(),
            message: error.to_string(),
        })
    }
}

/// A trajectory sample as the learner receives it.
type TrajectorySample = Sample<Ipc, [f32], TrajectoryHeader>;

/// The learner's end of the trajectory service.
#[derive(Debug)]
pub struct TrajectorySubscriber {
    subscriber: Subscriber<Ipc, [f32], TrajectoryHeader>,
    services: Services,
    expectation: Expectation,
}

impl TrajectorySubscriber {
    /// The next queued trajectory, if any (not yet validated: see
    /// [`ReceivedTrajectory::view`]).
    pub fn receive(&self) -> Result<Option<ReceivedTrajectory>, TransportError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|error| TransportError::Receive {
                service: self.services.names.trajectories.clone(),
                message: error.to_string(),
            })?;
        Ok(sample.map(|sample| ReceivedTrajectory {
            sample,
            expectation: self.expectation,
        }))
    }

    /// Takes every trajectory the learner may hold right now and appends it to `round`,
    /// ordered so that actors take turns: each actor's oldest queued message first, then
    /// each one's second, and so on. Returns how many were appended. Call it again
    /// once `round` has been worked off (its samples dropped).
    ///
    /// Why not [`Self::receive`] in a loop: iceoryx2 0.10's `receive` scans the
    /// connections in a fixed order and returns the first one with data, so while the
    /// actor first in that order keeps its queue non-empty (every actor of a
    /// learner-bound run does), a later actor is never served; its sends wait out
    /// `send_timeout` and are discarded. Holding what was received makes each
    /// connection stop at `trajectory_borrowed` samples, so one round visits every
    /// connection that has data.
    pub fn receive_round(
        &self,
        round: &mut VecDeque<ReceivedTrajectory>,
    ) -> Result<usize, TransportError> {
        let mut fresh = Vec::new();
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => fresh.push(sample),
                Ok(None) | Err(ReceiveError::ExceedsMaxBorrows) => break,
                Err(error) => {
                    return Err(TransportError::Receive {
                        service: self.services.names.trajectories.clone(),
                        message: error.to_string(),
                    });
                }
            }
        }
        // Turn order: a message's rank is how many earlier messages of the same
        // publisher this round holds; a stable sort by rank interleaves the actors and
        // keeps each actor's messages in sequence.
        let ranks: Vec<usize> = (0..fresh.len())
            .map(|i| {
                let origin = fresh[i].origin();
                fresh[..i]
                    .iter()
                    .filter(|earlier| earlier.origin() == origin)
                    .count()
            })
            .collect();
        let mut ranked: Vec<(usize, TrajectorySample)> = ranks.into_iter().zip(fresh).collect();
        ranked.sort_by_key(|(rank, _)| *rank);
        let count = ranked.len();
        round.extend(ranked.into_iter().map(|(_, sample)| ReceivedTrajectory {
            sample,
            expectation: self.expectation,
        }));
        Ok(count)
    }

    /// Actor publishers registered on the service.
    pub fn publisher_count(&self) -> usize {
        self.services.trajectory_publisher_count()
    }

    /// What every message is checked against.
    pub fn expectation(&self) -> &Expectation {
        &self.expectation
    }
}

/// A received trajectory sample, still in shared memory. Its payload is only reachable
/// through [`Self::view`], which validates it. Drop it soon: it occupies one of the
/// learner's `trajectory_borrowed` slots.
#[derive(Debug)]
pub struct ReceivedTrajectory {
    sample: TrajectorySample,
    expectation: Expectation,
}

impl ReceivedTrajectory {
    /// Validates the message and returns a view that reads it in place.
    pub fn view(&self) -> Result<TrajectoryView<'_>, MessageError> {
        validate(
            self.sample.user_header(),
            self.sample.payload(),
            &self.expectation,
        )
    }

    /// Validates the message as a gradient message (an actor-gradients run) and
    /// returns a view that reads it in place.
    pub fn gradient_view(
        &self,
        expected: &super::gradient_message::GradientExpectation,
    ) -> Result<super::gradient_message::GradientView<'_>, MessageError> {
        super::gradient_message::validate_gradient(
            self.sample.user_header(),
            self.sample.payload(),
            expected,
        )
    }

    /// The raw, unchecked header (for logging who sent a refused message).
    pub fn raw_header(&self) -> &TrajectoryHeader {
        self.sample.user_header()
    }
}
