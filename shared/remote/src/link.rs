//! The remote actor's end: the run's configuration from the learner, then weights in
//! and trajectories out, with the same loan → write in place → send shape as the
//! shared-memory [`TrajectoryPublisher`](runtime::transport::TrajectoryPublisher):
//! [`RemoteLink`] implements [`ActorLink`], so the actor's loop does not care which
//! one it holds.
//!
//! ```text
//!   RemoteSession::connect(endpoint, credentials)     authenticated Zenoh client
//!     .fetch_config(run_id, timeout) -> config.json   from the learner's queryable
//!     .into_link(run_id, &actor_messages)            trajectory publisher + weights subscriber
//! ```
//!
//! Once open, the session survives the learner: Zenoh reconnects to the address by
//! itself, the declarations are restored, and the new learner's weights arrive.

use std::time::{Duration, Instant};

use runtime::transport::actor_link::{ActorLink, ActorMessages, NoGradients, OutgoingTrajectory};
use runtime::transport::{
    EpisodeSummary, MessageError, NewestWeights, ShutdownFlag, TrajectoryHeader, TrajectoryLayout,
    TrajectoryRegionsMut, WeightsExpectation, WeightsView,
};
use zenoh::Wait;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

use crate::RemoteError;
use crate::credentials::Credentials;
use crate::session::{ACKS_KEY, CONFIG_KEY, TRAJECTORIES_KEY, WEIGHTS_KEY, open_client};
use crate::wire::{WireError, decode_acks, decode_weights, encode_trajectory};

/// Most messages a remote actor keeps sent but not yet acknowledged by the learner
/// (see `gateway`'s flow control): 4 lets a real network pipeline messages while the
/// remote actor's policy lag stays within a few updates of a local one's (whose queue
/// holds 2).
pub const MAX_IN_FLIGHT: u64 = 4;

/// How long a send waits for acknowledgements before it goes out anyway (a learner
/// that restarted knows nothing of the old ones), like a local send's bounded wait.
pub const ACK_WAIT: Duration = Duration::from_secs(2);

/// Poll interval while waiting for acknowledgements.
const ACK_POLL: Duration = Duration::from_millis(1);

/// An authenticated session with a learner, before the actor knows its model.
pub struct RemoteSession {
    endpoint: String,
    session: zenoh::Session,
}

impl std::fmt::Debug for RemoteSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteSession")
            .field("endpoint", &self.endpoint)
            .finish_non_exhaustive()
    }
}

impl RemoteSession {
    /// Opens a session with the learner at `endpoint`. Fails when the learner is not
    /// reachable or refuses the credentials (Zenoh reports both as a failed open).
    pub fn connect(
        endpoint: &str,
        credentials: &Credentials,
    ) -> Result<RemoteSession, RemoteError> {
        Ok(RemoteSession {
            endpoint: endpoint.to_string(),
            session: open_client(endpoint, credentials)?,
        })
    }

    /// Asks the learner for its run's `config.json`; `Ok(None)` when no answer came
    /// within `timeout` (the learner is starting or restarting: ask again).
    pub fn fetch_config(
        &self,
        run_id: &str,
        timeout: Duration,
    ) -> Result<Option<String>, RemoteError> {
        let replies = self
            .session
            .get(CONFIG_KEY)
            .timeout(timeout)
            .wait()
            .map_err(|error| RemoteError::Receive(error.to_string()))?;
        let deadline = Instant::now() + timeout;
        while let Ok(Some(reply)) =
            replies.recv_timeout(deadline.saturating_duration_since(Instant::now()))
        {
            let Ok(sample) = reply.result() else { continue };
            let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
            let Some((served, config)) = text.split_once('\n') else {
                return Err(RemoteError::Protocol(
                    "the learner's configuration answer has no run id line".to_string(),
                ));
            };
            if served != run_id {
                return Err(RemoteError::WrongRun {
                    endpoint: self.endpoint.clone(),
                    expected: run_id.to_string(),
                    served: served.to_string(),
                });
            }
            return Ok(Some(config.to_string()));
        }
        Ok(None)
    }

    /// Declares this actor's trajectory publisher and weights subscriber.
    pub fn into_link(
        self,
        run_id: &str,
        messages: &ActorMessages,
    ) -> Result<RemoteLink, RemoteError> {
        let ActorMessages {
            actor_id,
            layout,
            layout_hash,
            num_actions,
            weights,
            sends_gradients: _,
        } = *messages;
        let declare = |what: &'static str| {
            move |error: zenoh::Error| RemoteError::Declare {
                what,
                message: error.to_string(),
            }
        };
        let publisher = self
            .session
            .declare_publisher(TRAJECTORIES_KEY)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(declare("the trajectory publisher"))?;
        let subscriber = self
            .session
            .declare_subscriber(WEIGHTS_KEY)
            .with(RingChannel::new(1))
            .wait()
            .map_err(declare("the weights subscriber"))?;
        let acks = self
            .session
            .declare_subscriber(ACKS_KEY)
            .with(RingChannel::new(1))
            .wait()
            .map_err(declare("the acknowledgements subscriber"))?;
        Ok(RemoteLink {
            trajectories: RemoteTrajectoryPublisher {
                publisher,
                run_id: run_id.to_string(),
                header: Box::new(TrajectoryHeader::new(
                    &layout,
                    layout_hash,
                    actor_id,
                    num_actions,
                )),
                payload: vec![f32::NAN; layout.total_len()],
                layout,
                next_sequence: 0,
                acks,
                acked: 0,
                actor_id,
            },
            weights: RemoteWeightsSubscriber {
                subscriber,
                run_id: run_id.to_string(),
                expectation: weights,
                newest: NewestWeights::new(weights.len),
            },
            endpoint: self.endpoint,
            session: self.session,
        })
    }
}

/// A remote actor's two ports and the session they live on.
pub struct RemoteLink {
    /// Trajectories out.
    pub trajectories: RemoteTrajectoryPublisher,
    /// Weights in.
    pub weights: RemoteWeightsSubscriber,
    endpoint: String,
    /// Dropped last.
    session: zenoh::Session,
}

impl std::fmt::Debug for RemoteLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteLink")
            .field("endpoint", &self.endpoint)
            .finish_non_exhaustive()
    }
}

impl RemoteLink {
    /// The learner's address.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Closes the session.
    pub fn close(self) {
        let RemoteLink {
            trajectories,
            weights,
            session,
            ..
        } = self;
        drop(trajectories);
        drop(weights);
        let _ = session.close().wait();
    }
}

/// Trajectories to the learner.
pub struct RemoteTrajectoryPublisher {
    publisher: Publisher<'static>,
    run_id: String,
    header: Box<TrajectoryHeader>,
    payload: Vec<f32>,
    layout: TrajectoryLayout,
    next_sequence: u64,
    acks: Subscriber<RingChannelHandler<Sample>>,
    /// Every message below this sequence number is taken (or given up on).
    acked: u64,
    actor_id: u32,
}

impl RemoteTrajectoryPublisher {
    /// Takes the newest acknowledgement for this actor, if one arrived.
    fn refresh_acks(&mut self) {
        while let Ok(Some(sample)) = self.acks.try_recv() {
            let bytes = sample.payload().to_bytes();
            // Another run's or a malformed acknowledgement is ignored: it can only
            // delay this actor by ACK_WAIT, never change what it sends.
            if let Ok(acks) = decode_acks(&bytes, &self.run_id)
                && let Some(&(_, sequence)) = acks.iter().find(|(id, _)| *id == self.actor_id)
            {
                self.acked = sequence + 1;
            }
        }
    }

    /// Waits (at most [`ACK_WAIT`]) until fewer than [`MAX_IN_FLIGHT`] messages before
    /// `sequence` are unacknowledged.
    fn wait_for_window(&mut self, sequence: u64) {
        let start = Instant::now();
        loop {
            self.refresh_acks();
            if sequence.saturating_sub(self.acked) < MAX_IN_FLIGHT || start.elapsed() >= ACK_WAIT {
                return;
            }
            std::thread::sleep(ACK_POLL);
        }
    }

    /// Whether a learner's trajectory subscriber is there (Zenoh's matching status).
    pub fn learner_present(&self) -> bool {
        self.publisher
            .matching_status()
            .wait()
            .map(|status| status.matching())
            .unwrap_or(false)
    }

    /// The next message, to be written in place. Every payload float starts as NaN, as
    /// a shared-memory loan's does.
    pub fn loan(&mut self, policy_version: u64) -> RemoteLoan<'_> {
        self.payload.fill(f32::NAN);
        self.header.sequence = self.next_sequence;
        self.header.policy_version = policy_version;
        self.header.clear_episodes();
        RemoteLoan { publisher: self }
    }

    /// The message shape.
    pub fn layout(&self) -> TrajectoryLayout {
        self.layout
    }
}

/// A trajectory being written: regions in place, episode summaries, send.
pub struct RemoteLoan<'p> {
    publisher: &'p mut RemoteTrajectoryPublisher,
}

impl RemoteLoan<'_> {
    /// Mutable views of every payload region.
    pub fn regions(&mut self) -> TrajectoryRegionsMut<'_> {
        let layout = self.publisher.layout;
        match layout.split_mut(&mut self.publisher.payload) {
            Ok(regions) => regions,
            // The buffer was allocated with exactly layout.total_len() floats.
            Err(_) => unreachable!("remote trajectory buffer length differs from its layout"),
        }
    }

    /// Records an episode that ended in this trajectory.
    pub fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        self.publisher.header.push_episode(summary)
    }

    /// Encodes and sends the message; returns 1 when a learner was subscribed, else 0
    /// (the message went nowhere). Waits first while [`MAX_IN_FLIGHT`] earlier messages
    /// are unacknowledged (at most [`ACK_WAIT`]), then while the network is full
    /// (backpressure). The sequence number advances either way.
    pub fn send(self) -> Result<usize, RemoteError> {
        let p = self.publisher;
        let sequence = p.next_sequence;
        p.next_sequence += 1;
        if !p.learner_present() {
            // Nothing before this one will be acknowledged by a learner that is gone.
            p.acked = sequence + 1;
            return Ok(0);
        }
        p.wait_for_window(sequence);
        // A fresh buffer each time: Zenoh keeps the bytes until they are on the wire.
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, &p.run_id, &p.header, &p.payload);
        p.publisher
            .put(bytes)
            .wait()
            .map_err(|error| RemoteError::Send(error.to_string()))?;
        Ok(1)
    }
}

/// Why a weights message from the network was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WeightsRejection {
    /// Not decodable, or another run's.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// Decoded, but failed the shared validation.
    #[error(transparent)]
    Invalid(#[from] MessageError),
}

/// Weights from the learner (the newest wins).
pub struct RemoteWeightsSubscriber {
    subscriber: Subscriber<RingChannelHandler<Sample>>,
    run_id: String,
    expectation: WeightsExpectation,
    newest: NewestWeights<WeightsRejection>,
}

impl RemoteWeightsSubscriber {
    /// The newest valid weights if any arrived since the last call; invalid ones are
    /// counted ([`Self::rejected`]).
    pub fn latest(&mut self) -> Result<Option<WeightsView<'_>>, RemoteError> {
        loop {
            let sample = self
                .subscriber
                .try_recv()
                .map_err(|error| RemoteError::Receive(error.to_string()))?;
            let Some(sample) = sample else { break };
            let bytes = sample.payload().to_bytes();
            match decode_weights(&bytes, &self.run_id) {
                Ok(weights) => match weights.view(&self.expectation) {
                    Ok(view) => self.newest.accept(view),
                    Err(error) => self.newest.reject(error.into()),
                },
                Err(error) => self.newest.reject(error.into()),
            }
        }
        Ok(self.newest.take_update())
    }

    /// Invalid weights messages dropped so far.
    pub fn rejected(&self) -> u64 {
        self.newest.rejected()
    }

    /// Why the last invalid message was dropped.
    pub fn last_rejection(&self) -> Option<&WeightsRejection> {
        self.newest.last_rejection()
    }
}

/// Poll interval of the remote link's waits (Zenoh has no wait on a node).
const POLL: Duration = Duration::from_millis(10);

impl OutgoingTrajectory for RemoteLoan<'_> {
    type Error = RemoteError;

    fn regions(&mut self) -> TrajectoryRegionsMut<'_> {
        RemoteLoan::regions(self)
    }

    fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        RemoteLoan::push_episode(self, summary)
    }

    fn send(self) -> Result<usize, RemoteError> {
        RemoteLoan::send(self)
    }
}

impl ActorLink for RemoteLink {
    type Error = RemoteError;
    type Loan<'a> = RemoteLoan<'a>;
    type GradientLoan<'a> = NoGradients<RemoteError>;

    fn latest_weights(&mut self) -> Result<Option<WeightsView<'_>>, RemoteError> {
        self.weights.latest()
    }

    fn weights_rejected(&self) -> u64 {
        self.weights.rejected()
    }

    fn last_weights_rejection(&self) -> Option<String> {
        self.weights.last_rejection().map(ToString::to_string)
    }

    fn loan(&mut self, policy_version: u64) -> Result<RemoteLoan<'_>, RemoteError> {
        Ok(self.trajectories.loan(policy_version))
    }

    /// Gradients are not carried over the network (a run with remote actors cannot
    /// be an actor-gradients run: `RunConfig::check` refuses it).
    fn loan_gradient(
        &mut self,
        _policy_version: u64,
    ) -> Result<NoGradients<RemoteError>, RemoteError> {
        Err(RemoteError::Protocol(
            "remote actors send trajectories: gradients are not carried over the network".into(),
        ))
    }

    fn learner_present(&self) -> bool {
        self.trajectories.learner_present()
    }

    fn wait_for_learner(
        &self,
        timeout: Duration,
        shutdown: &ShutdownFlag,
    ) -> Result<bool, RemoteError> {
        let start = Instant::now();
        loop {
            if self.trajectories.learner_present() {
                return Ok(true);
            }
            if shutdown.requested() || start.elapsed() >= timeout {
                return Ok(false);
            }
            std::thread::sleep(POLL);
        }
    }

    // The session needs no cleaning: Zenoh drops a dead peer's declarations itself.

    fn wait(&self, cycle: Duration) {
        std::thread::sleep(cycle.min(POLL * 10));
    }

    fn is_local(&self) -> bool {
        false
    }
}
