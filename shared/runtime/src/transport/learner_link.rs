//! The learner's side of a transport: rounds of trajectories in, weights out, and the
//! counters every transport shares (why a message was dropped, which were lost). The
//! learner's serve loop (learner/src/train/serve.rs) holds a list of
//! [`LearnerLink`]s, shared memory first ([`LocalLearnerLink`], iceoryx2) and the
//! network when it listens (`remote::RemoteLearnerLink`, Zenoh), and treats every message
//! alike: the same validation, the same copy into the batch, the same counters.
//!
//! ```text
//!   each cycle:   link.keep_weights_current(version, params)   late subscribers catch up
//!                 link.receive(limit, &mut round, &mut dropped) a round, refused ones counted
//!   per message:  message.view(&expectation)                    validated, read in place
//!   per update:   link.publish_weights(version, params)
//! ```
//!
//! A third transport implements [`LearnerLink`] and [`ReceivedMessage`] and is pushed
//! onto that list; nothing else in the learner changes.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use super::services::{TrajectorySubscriber, TransportNode, WeightsPublisher};
use super::{
    Expectation, GRADIENT_MAGIC, GradientExpectation, GradientView, MessageError,
    ReceivedTrajectory, ServiceNames, TRAJECTORY_MAGIC, TrajectoryView, TransportConfig,
    TransportError, WeightsExpectation, open_services,
};

/// Why the learner dropped a message: the coarse class of its [`MessageError`] (or of
/// a failure before or after validation). Counted per class and shown in the progress
/// line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum DropReason {
    /// Not the kind of message the run expects (wrong magic: not a trajectory, or in
    /// an actor-gradients run not a gradient).
    Magic,
    /// Written by an incompatible message version.
    Version,
    /// Another model or observation layout (layout hash).
    Layout,
    /// T, E, V, C or |A| differ, or are out of bounds, or the batch refused the shape.
    Shape,
    /// Payload length differs from the header's dimensions.
    Length,
    /// The episode table is too long or holds an impossible episode.
    Episodes,
    /// NaN or infinity in the payload.
    NonFinite,
    /// An action, target, done flag or log-probability outside its range.
    OutOfRange,
    /// A finite value outside the task's domain: a reward that is not one of the
    /// world's, an observation beyond its bound, a log-prob below the sampler's floor.
    OutOfDomain,
    /// The update refused the batch the message was part of (counted per message).
    UpdateRejected,
    /// A network message that does not decode (not priornav's, cut, padded).
    Malformed,
    /// A network message of another run.
    WrongRun,
}

impl DropReason {
    /// Every reason, in display order.
    pub const ALL: [DropReason; 12] = [
        DropReason::Magic,
        DropReason::Version,
        DropReason::Layout,
        DropReason::Shape,
        DropReason::Length,
        DropReason::Episodes,
        DropReason::NonFinite,
        DropReason::OutOfRange,
        DropReason::OutOfDomain,
        DropReason::UpdateRejected,
        DropReason::Malformed,
        DropReason::WrongRun,
    ];

    /// The class of a validation failure.
    pub fn of(error: &MessageError) -> DropReason {
        match error {
            MessageError::WrongMagic { .. } => DropReason::Magic,
            MessageError::WrongVersion { .. } => DropReason::Version,
            MessageError::LayoutHashMismatch { .. } => DropReason::Layout,
            MessageError::DimensionMismatch { .. } | MessageError::DimensionOutOfBounds { .. } => {
                DropReason::Shape
            }
            MessageError::PayloadLength { .. } => DropReason::Length,
            MessageError::TooManyEpisodes { .. } | MessageError::BadEpisode { .. } => {
                DropReason::Episodes
            }
            MessageError::NonFinite { .. } => DropReason::NonFinite,
            MessageError::ActionOutOfRange { .. }
            | MessageError::TargetOutOfRange { .. }
            | MessageError::BadDone { .. }
            | MessageError::PositiveLogProb { .. } => DropReason::OutOfRange,
            MessageError::OutOfDomain { .. } => DropReason::OutOfDomain,
        }
    }

    /// Short name for the progress line.
    pub fn name(self) -> &'static str {
        match self {
            DropReason::Magic => "magic",
            DropReason::Version => "version",
            DropReason::Layout => "layout",
            DropReason::Shape => "shape",
            DropReason::Length => "length",
            DropReason::Episodes => "episodes",
            DropReason::NonFinite => "non-finite",
            DropReason::OutOfRange => "out-of-range",
            DropReason::OutOfDomain => "out-of-domain",
            DropReason::UpdateRejected => "update-rejected",
            DropReason::Malformed => "malformed",
            DropReason::WrongRun => "wrong-run",
        }
    }
}

/// Dropped messages, counted by [`DropReason`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct DropCounts {
    counts: [u64; DropReason::ALL.len()],
}

impl DropCounts {
    /// Counts one dropped message.
    pub fn count(&mut self, reason: DropReason) {
        self.counts[reason as usize] += 1;
    }

    /// Messages dropped for `reason`.
    pub fn get(&self, reason: DropReason) -> u64 {
        self.counts[reason as usize]
    }

    /// Messages dropped in all.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// `"layout 2, non-finite 1"`: the non-zero counts; empty when nothing was dropped.
    pub fn breakdown(&self) -> String {
        DropReason::ALL
            .iter()
            .filter(|&&reason| self.get(reason) > 0)
            .map(|&reason| format!("{} {}", reason.name(), self.get(reason)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Detects lost messages from each actor's sequence numbers (the actor's send reached
/// nobody, e.g. while the learner was down, or the queue stayed full).
#[derive(Clone, Debug, Default)]
pub struct SequenceGaps {
    /// actor id -> the sequence number expected next.
    next: BTreeMap<u32, u64>,
    /// Messages missing in the sequences seen so far.
    lost: u64,
}

impl SequenceGaps {
    /// Records a received message; returns how many of this actor's messages were
    /// skipped before it. A sequence number below the expected one means the actor
    /// restarted (its counter began again at 0) and is not a loss.
    pub fn observe(&mut self, actor_id: u32, sequence: u64) -> u64 {
        let gap = match self.next.get(&actor_id) {
            Some(&expected) if sequence > expected => sequence - expected,
            _ => 0,
        };
        self.next.insert(actor_id, sequence + 1);
        self.lost += gap;
        gap
    }

    /// Messages lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }
}

/// A trajectory the learner received, on any transport: read only through a
/// validated view. Dropping it releases whatever the transport holds for it (a local
/// sample's shared-memory slot).
pub trait ReceivedMessage {
    /// Validates the message against `expectation` and returns a view that reads it.
    fn view(&self, expectation: &Expectation) -> Result<TrajectoryView<'_>, MessageError>;

    /// Validates the message as a gradient message (an actor-gradients run) and
    /// returns a view that reads it. A transport that carries only trajectories (the
    /// network) keeps this default: what it received is not a gradient.
    fn gradient_view(
        &self,
        _expectation: &GradientExpectation,
    ) -> Result<GradientView<'_>, MessageError> {
        Err(MessageError::WrongMagic {
            expected: GRADIENT_MAGIC,
            got: TRAJECTORY_MAGIC,
        })
    }
}

/// A round of received messages, from every link, in the order they are worked off.
pub type Round = VecDeque<Box<dyn ReceivedMessage>>;

/// Who feeds a link: the actors connected now and, for a transport that decodes
/// messages, how many it decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkActors {
    /// What the progress line calls this link's actors (`local`, `remote`).
    pub label: &'static str,
    /// Actors connected now.
    pub connected: usize,
    /// Messages decoded so far (none for shared memory, read in place).
    pub decoded: Option<u64>,
}

/// How the learner reaches its actors on one transport.
pub trait LearnerLink {
    /// Called every cycle: lets actors that (re)connected since the last weights get
    /// them (a transport may repeat the newest weights, rate-limited).
    fn keep_weights_current(&mut self, policy_version: u64, params: &[f32]) -> anyhow::Result<()>;

    /// Publishes new weights after an update (a transport may rate-limit it).
    fn publish_weights(&mut self, policy_version: u64, params: &[f32]) -> anyhow::Result<()>;

    /// Appends what arrived to `round` without waiting, taking turns between actors;
    /// at most `limit` messages for a transport with flow control (what is left stays
    /// unacknowledged, so its actors keep few messages in flight). Messages refused
    /// before validation (not decodable, another run's) are counted in `dropped`.
    fn receive(
        &mut self,
        limit: usize,
        round: &mut Round,
        dropped: &mut DropCounts,
    ) -> anyhow::Result<()>;

    /// The actors feeding it.
    fn actors(&self) -> LinkActors;

    /// Sleeps at most `cycle` while nothing arrived (a transport may end it early on a
    /// signal or a message).
    fn wait(&self, cycle: Duration);

    /// Closes it; returns a summary line for the log, if it has one.
    fn close(self: Box<Self>) -> Option<String>;
}

impl ReceivedMessage for ReceivedTrajectory {
    /// Its own expectation is the subscriber's, the same the learner passes.
    fn view(&self, _expectation: &Expectation) -> Result<TrajectoryView<'_>, MessageError> {
        ReceivedTrajectory::view(self)
    }

    fn gradient_view(
        &self,
        expectation: &GradientExpectation,
    ) -> Result<GradientView<'_>, MessageError> {
        ReceivedTrajectory::gradient_view(self, expectation)
    }
}

/// The learner's two iceoryx2 ports and the node that owns them.
#[derive(Debug)]
pub struct LocalLearnerLink {
    trajectories: TrajectorySubscriber,
    weights: WeightsPublisher,
    /// The latest round, before it joins the learner's.
    scratch: VecDeque<ReceivedTrajectory>,
    /// Dropped last: the node owns the ports' resources.
    node: TransportNode,
}

impl LocalLearnerLink {
    /// Opens the learner's node and the run's services, with a trajectory subscriber
    /// that checks every message against `expectation` and a weights publisher.
    pub fn open(
        run_id: &str,
        config: &TransportConfig,
        expectation: Expectation,
        weights: WeightsExpectation,
    ) -> Result<LocalLearnerLink, TransportError> {
        let names = ServiceNames::for_run(run_id)?;
        let node = TransportNode::create("learner")?;
        let services = open_services(&node, &names, config)?;
        let trajectories = services.trajectory_subscriber(expectation)?;
        let weights = services.weights_publisher(weights)?;
        Ok(LocalLearnerLink {
            trajectories,
            weights,
            scratch: VecDeque::new(),
            node,
        })
    }
}

impl LearnerLink for LocalLearnerLink {
    fn keep_weights_current(&mut self, _version: u64, _params: &[f32]) -> anyhow::Result<()> {
        // History 1 holds the newest weights; a late subscriber gets them once the
        // publisher updates its connections.
        Ok(self.weights.update_connections()?)
    }

    fn publish_weights(&mut self, policy_version: u64, params: &[f32]) -> anyhow::Result<()> {
        self.weights.publish(policy_version, params)?;
        Ok(())
    }

    fn receive(
        &mut self,
        _limit: usize,
        round: &mut Round,
        _dropped: &mut DropCounts,
    ) -> anyhow::Result<()> {
        // Every queued sample: a connection stops at its borrow limit, so one round
        // visits every actor with data (see receive_round).
        self.trajectories.receive_round(&mut self.scratch)?;
        round.extend(
            self.scratch
                .drain(..)
                .map(|sample| Box::new(sample) as Box<dyn ReceivedMessage>),
        );
        Ok(())
    }

    fn actors(&self) -> LinkActors {
        LinkActors {
            label: "local",
            connected: self.trajectories.publisher_count(),
            decoded: None,
        }
    }

    fn wait(&self, cycle: Duration) {
        self.node.wait(cycle);
    }

    fn close(self: Box<Self>) -> Option<String> {
        None
    }
}

/// `2`, or `2 local + 1 remote (57 messages)`: the actors of every link, for the
/// progress line.
pub fn describe_actors(links: &[LinkActors]) -> String {
    if let [only] = links {
        return only.connected.to_string();
    }
    links
        .iter()
        .map(|link| match link.decoded {
            None => format!("{} {}", link.connected, link.label),
            Some(decoded) => format!("{} {} ({decoded} messages)", link.connected, link.label),
        })
        .collect::<Vec<_>>()
        .join(" + ")
}
