//! The actor's side of a transport: how an actor reaches its learner, whatever carries
//! the messages. The actor's loop (actor/src/process.rs) is written once against
//! [`ActorLink`]; shared memory on one host ([`LocalActorLink`], iceoryx2) and the
//! network (`remote::RemoteLink`, Zenoh) implement it.
//!
//! ```text
//!   link.latest_weights()?            newest valid weights, if any came (non-blocking)
//!   let mut loan = link.loan(version)?
//!   rollout(loan.regions());          written in place into the outgoing message
//!   loan.push_episode(summary)?       the episodes that ended in it
//!   loan.send()? == 0                 nobody got it: recover (cleanup, wait_for_learner)
//! ```
//!
//! A third transport implements these two traits and nothing in the actor changes.

use std::time::Duration;

use super::services::{
    GradientLoan, TrajectoryLoan, TrajectoryPublisher, TransportNode, WeightsSubscriber,
};
use super::{
    EpisodeSummary, MessageError, ServiceNames, ShutdownFlag, TrajectoryLayout,
    TrajectoryRegionsMut, TransportConfig, TransportError, WeightsExpectation, WeightsView,
    open_services,
};

/// One trajectory message being written in place, on any transport.
pub trait OutgoingTrajectory {
    /// What a failed send reports.
    type Error: std::error::Error + Send + Sync + 'static;

    /// The message's regions, to write the rollout into.
    fn regions(&mut self) -> TrajectoryRegionsMut<'_>;

    /// Adds the summary of an episode that ended in this trajectory.
    fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError>;

    /// Sends it; returns how many learners got it (0: nobody).
    fn send(self) -> Result<usize, Self::Error>;
}

/// One gradient message being written in place (an actor-gradients run; see
/// [`super::gradient_message`]).
pub trait OutgoingGradient {
    /// What a failed send reports.
    type Error: std::error::Error + Send + Sync + 'static;

    /// The payload: the loss terms, then the gradient.
    fn payload_mut(&mut self) -> &mut [f32];

    /// Adds the summary of an episode that ended in the rollout.
    fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError>;

    /// Sends it; returns how many learners got it (0: nobody).
    fn send(self) -> Result<usize, Self::Error>;
}

/// The gradient message of a transport that carries none (the network: remote actors
/// send trajectories); no value of it exists.
#[derive(Debug)]
pub struct NoGradients<E> {
    never: std::convert::Infallible,
    error: std::marker::PhantomData<E>,
}

impl<E: std::error::Error + Send + Sync + 'static> OutgoingGradient for NoGradients<E> {
    type Error = E;

    fn payload_mut(&mut self) -> &mut [f32] {
        match self.never {}
    }

    fn push_episode(&mut self, _summary: EpisodeSummary) -> Result<(), MessageError> {
        match self.never {}
    }

    fn send(self) -> Result<usize, E> {
        match self.never {}
    }
}

/// How an actor reaches its learner: weights in, trajectories (or their gradients)
/// out, and whether a learner is there.
pub trait ActorLink {
    /// What the transport's failures are.
    type Error: std::error::Error + Send + Sync + 'static;

    /// A message being written (borrowing the link).
    type Loan<'a>: OutgoingTrajectory<Error = Self::Error>
    where
        Self: 'a;

    /// The newest valid weights that came since the last call, if any (non-blocking).
    /// Invalid messages are counted ([`ActorLink::weights_rejected`]) and skipped.
    fn latest_weights(&mut self) -> Result<Option<WeightsView<'_>>, Self::Error>;

    /// Invalid weights messages skipped so far.
    fn weights_rejected(&self) -> u64;

    /// Why the last one was skipped.
    fn last_weights_rejection(&self) -> Option<String>;

    /// A gradient message being written (borrowing the link).
    type GradientLoan<'a>: OutgoingGradient<Error = Self::Error>
    where
        Self: 'a;

    /// A message to write the next rollout into, stamped with the acting policy version.
    fn loan(&mut self, policy_version: u64) -> Result<Self::Loan<'_>, Self::Error>;

    /// A message to write the next rollout's gradient into (an actor-gradients run),
    /// stamped with the policy version it was taken at. A transport that carries no
    /// gradients refuses.
    fn loan_gradient(&mut self, policy_version: u64)
    -> Result<Self::GradientLoan<'_>, Self::Error>;

    /// Whether a learner takes trajectories now.
    fn learner_present(&self) -> bool;

    /// Waits at most `timeout` for a learner to take trajectories (a shutdown request
    /// ends the wait early); whether one is there.
    fn wait_for_learner(
        &self,
        timeout: Duration,
        shutdown: &ShutdownFlag,
    ) -> Result<bool, Self::Error>;

    /// Frees what a killed learner left behind (its ports), if the transport has any.
    fn cleanup_dead_nodes(&self) {}

    /// Sleeps at most `cycle` (a transport may end it early on a signal).
    fn wait(&self, cycle: Duration);

    /// Whether the learner runs on this host under the same supervisor (which then
    /// watches this actor's progress marker).
    fn is_local(&self) -> bool;
}

/// How long one dead-node cleanup may wait on a node another process is cleaning.
const CLEANUP_TIMEOUT: Duration = Duration::from_millis(50);

/// An actor's two iceoryx2 ports and the node that owns them.
pub struct LocalActorLink {
    trajectories: TrajectoryPublisher,
    weights: WeightsSubscriber,
    /// Dropped last: the node owns the ports' resources.
    node: TransportNode,
}

impl std::fmt::Debug for LocalActorLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalActorLink").finish_non_exhaustive()
    }
}

/// What an actor's link must know about the messages it carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActorMessages {
    /// The actor's index in the run.
    pub actor_id: u32,
    /// Its trajectory layout (environments × steps, observation sizes).
    pub layout: TrajectoryLayout,
    /// The hash that identifies that layout to the learner.
    pub layout_hash: u64,
    /// The policy's number of actions.
    pub num_actions: u32,
    /// What valid weights look like for its model.
    pub weights: WeightsExpectation,
    /// It sends its rollouts' gradients (an actor-gradients run), not the trajectories.
    pub sends_gradients: bool,
}

impl LocalActorLink {
    /// Opens the actor's node and the run's services, with a trajectory publisher for
    /// its layout and a weights subscriber expecting its model.
    pub fn open(
        run_id: &str,
        config: &TransportConfig,
        messages: &ActorMessages,
    ) -> Result<LocalActorLink, TransportError> {
        let names = ServiceNames::for_run(run_id)?;
        let node = TransportNode::create(&format!("priornav-actor-{}", messages.actor_id))?;
        let services = open_services(&node, &names, config)?;
        let trajectories = if messages.sends_gradients {
            services.gradient_publisher(
                messages.actor_id,
                messages.layout,
                (messages.layout_hash, messages.num_actions),
                messages.weights.len,
            )?
        } else {
            services.trajectory_publisher(
                messages.actor_id,
                messages.layout,
                messages.layout_hash,
                messages.num_actions,
            )?
        };
        let weights = services.weights_subscriber(messages.weights)?;
        Ok(LocalActorLink {
            trajectories,
            weights,
            node,
        })
    }
}

impl OutgoingTrajectory for TrajectoryLoan<'_> {
    type Error = TransportError;

    fn regions(&mut self) -> TrajectoryRegionsMut<'_> {
        TrajectoryLoan::regions(self)
    }

    fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        TrajectoryLoan::push_episode(self, summary)
    }

    fn send(self) -> Result<usize, TransportError> {
        TrajectoryLoan::send(self)
    }
}

impl OutgoingGradient for GradientLoan<'_> {
    type Error = TransportError;

    fn payload_mut(&mut self) -> &mut [f32] {
        GradientLoan::payload_mut(self)
    }

    fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        GradientLoan::push_episode(self, summary)
    }

    fn send(self) -> Result<usize, TransportError> {
        GradientLoan::send(self)
    }
}

impl ActorLink for LocalActorLink {
    type Error = TransportError;
    type Loan<'a> = TrajectoryLoan<'a>;
    type GradientLoan<'a> = GradientLoan<'a>;

    fn latest_weights(&mut self) -> Result<Option<WeightsView<'_>>, TransportError> {
        self.weights.latest()
    }

    fn weights_rejected(&self) -> u64 {
        self.weights.rejected()
    }

    fn last_weights_rejection(&self) -> Option<String> {
        self.weights.last_rejection().map(ToString::to_string)
    }

    fn loan(&mut self, policy_version: u64) -> Result<TrajectoryLoan<'_>, TransportError> {
        self.trajectories.loan(policy_version)
    }

    fn loan_gradient(&mut self, policy_version: u64) -> Result<GradientLoan<'_>, TransportError> {
        self.trajectories.loan_gradient(policy_version)
    }

    fn learner_present(&self) -> bool {
        self.trajectories.subscriber_count() > 0
    }

    fn wait_for_learner(
        &self,
        timeout: Duration,
        shutdown: &ShutdownFlag,
    ) -> Result<bool, TransportError> {
        self.trajectories
            .wait_for_subscriber(&self.node, timeout, Some(shutdown))
    }

    fn cleanup_dead_nodes(&self) {
        self.node.cleanup_dead_nodes(CLEANUP_TIMEOUT);
    }

    fn wait(&self, cycle: Duration) {
        self.node.wait(cycle);
    }

    fn is_local(&self) -> bool {
        true
    }
}
