//! The actor's stepping logic, with no IPC, clock or signal in it: [`Actor`] owns E
//! environments of the run's room (train scenes, known objects) through a
//! [`RolloutCollector`], the policy network, and its own copy of the newest weights
//! with their policy version. [`Actor::rollout`] runs T lockstep steps into any
//! [`RolloutSink`] (in the actor process: the regions of a loaned shared-memory sample,
//! written in place) and hands back the episodes that ended in them.
//!
//! The plumbing around it (services, waiting, sending, status lines) is
//! [`crate::process`]; keeping the two apart lets tests drive an `Actor` into a plain
//! `TrajectoryBatch`.

use learning::TrajectoryBatch;
use learning::loss::LossStats;
use learning::model::{ActingWeights, Model, Policy, RolloutActivations};
use learning::update::{RolloutGradient, UpdateError};
use runtime::rollout::{CollectError, RolloutCollector, RolloutSink};
use runtime::run_config::RunConfig;
use runtime::setup;
use runtime::timing::Stopwatch;
use runtime::transport::actor_link::ActorMessages;
use runtime::transport::{MessageError, TrajectoryLayout, WeightsExpectation};
use sim::metrics::EpisodeRecord;

/// Why the actor's stepping logic failed.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    /// Building the scenes, word vectors, graph or model from the run config failed.
    #[error("cannot build the actor's {what}: {source:#}")]
    Setup {
        /// What was being built ("scenes", "model", "environments").
        what: &'static str,
        /// The underlying error.
        source: anyhow::Error,
    },
    /// The run's rollout (E environments x T steps, observation sizes) does not fit a
    /// trajectory message.
    #[error("the run's rollout of {envs} environments x {steps} steps cannot be sent: {source}")]
    MessageShape {
        /// E.
        envs: usize,
        /// T.
        steps: usize,
        /// The transport's reason.
        source: MessageError,
    },
    /// Weights of the wrong length were loaded.
    #[error("weights hold {got} floats, the model has {expected} parameters")]
    WeightsLength {
        /// The model's parameter count.
        expected: usize,
        /// The given slice's length.
        got: usize,
    },
    /// Weights with a NaN or infinite value were loaded.
    #[error("weights value {value} at index {index} is not finite")]
    NonFiniteWeights {
        /// Flat parameter index.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A rollout was asked for before any weights were loaded.
    #[error("no weights loaded yet: the actor cannot act before the learner publishes")]
    NoWeights,
    /// The environments or the policy failed while stepping.
    #[error(transparent)]
    Collect(#[from] CollectError),
    /// The rollout's gradient could not be computed (an actor-gradients run).
    #[error("cannot compute the rollout's gradient: {0}")]
    Gradient(#[from] UpdateError),
    /// A gradient was asked of an actor whose run sends trajectories.
    #[error("this run's actors send trajectories, not gradients (runtime.actor_gradients is off)")]
    NotAGradientRun,
}

/// E environments, the policy and its weights (see the module doc).
#[derive(Debug)]
pub struct Actor {
    id: u32,
    collector: RolloutCollector,
    policy: Policy<f32>,
    /// [P] the newest weights loaded (zeros until the first load).
    params: Vec<f32>,
    /// Version of `params`; `None` until the first load.
    policy_version: Option<u64>,
    layout_hash: u64,
    trajectory_layout: TrajectoryLayout,
    /// Episodes that ended in the last rollout (reused, no allocation once warm).
    finished: Vec<EpisodeRecord>,
    /// Environment steps taken so far (E per lockstep step).
    frames: u64,
    /// Learner frames per update (all actors' messages of one update), to tell the
    /// start curriculum where training stands from the weights' version.
    learner_frames_per_update: u64,
    /// +1 whenever `params` change, so that a rollout's activations are only reused
    /// for the weights they were computed with.
    weights_generation: u64,
    /// What an actor of an actor-gradients run keeps to take its rollouts' gradients;
    /// `None` when it sends trajectories.
    gradients: Option<GradientState>,
}

/// An actor-gradients actor's rollout (its own batch, not shared memory: the gradient
/// needs it after the rollout), the rollout's forward activations and the gradient.
#[derive(Debug)]
struct GradientState {
    batch: TrajectoryBatch,
    activations: RolloutActivations<f32>,
    gradient: RolloutGradient,
}

impl Actor {
    /// Actor `id` of the run `cfg`: `cfg.envs` environments over the room's train
    /// scenes with known objects, seeded from `cfg.seed` and `id`, and the run's model.
    pub fn new(cfg: &RunConfig, id: u32) -> Result<Actor, ActorError> {
        let collector = setup::training_collector(cfg, sim::seeds::actor_stream_seed(cfg.seed, id))
            .map_err(|source| ActorError::Setup {
                what: "environments",
                source,
            })?;
        let model = setup::model_for_run(cfg).map_err(|source| ActorError::Setup {
            what: "model",
            source,
        })?;
        let observation = collector.layout();
        let trajectory_layout = TrajectoryLayout::new(
            cfg.rollout,
            cfg.envs,
            observation.visual_len,
            observation.scores_len,
        )
        .map_err(|source| ActorError::MessageShape {
            envs: cfg.envs,
            steps: cfg.rollout,
            source,
        })?;
        let layout_hash = model.layout().layout_hash();
        let params = vec![0.0; model.layout().len()];
        let gradients = cfg.runtime.actor_gradients.then(|| GradientState {
            batch: collector.batch(cfg.rollout),
            activations: RolloutActivations::new(),
            gradient: RolloutGradient::new(&model, setup::learner_config(cfg).loss),
        });
        Ok(Actor {
            id,
            collector,
            policy: Policy::network(model),
            params,
            policy_version: None,
            layout_hash,
            trajectory_layout,
            // At most one episode ends per environment step.
            finished: Vec::with_capacity(cfg.envs * cfg.rollout),
            frames: 0,
            learner_frames_per_update: cfg.frames_per_update()
                * cfg.runtime.messages_per_update as u64,
            weights_generation: 0,
            gradients,
        })
    }

    /// This actor's id.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// The model's parameter layout hash (stamped on every trajectory, checked on
    /// every weights message).
    pub fn layout_hash(&self) -> u64 {
        self.layout_hash
    }

    /// T, E, V, C of this actor's trajectory messages.
    pub fn trajectory_layout(&self) -> TrajectoryLayout {
        self.trajectory_layout
    }

    /// |A|.
    pub fn num_actions(&self) -> u32 {
        // At most 5 actions (with stop).
        self.collector.num_actions() as u32
    }

    /// P, the model's parameter count.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// What this actor's link carries: its trajectory layout and expected weights.
    pub fn messages(&self) -> ActorMessages {
        ActorMessages {
            actor_id: self.id(),
            layout: self.trajectory_layout(),
            layout_hash: self.layout_hash(),
            num_actions: self.num_actions(),
            weights: self.weights_expectation(),
            sends_gradients: self.sends_gradients(),
        }
    }

    /// Whether it sends its rollouts' gradients (an actor-gradients run) rather than
    /// the trajectories.
    pub fn sends_gradients(&self) -> bool {
        self.gradients.is_some()
    }

    /// What a weights message for this actor's model must look like.
    pub fn weights_expectation(&self) -> WeightsExpectation {
        WeightsExpectation {
            layout_hash: self.layout_hash,
            len: self.params.len(),
        }
    }

    /// Version of the weights the next rollout acts with, if any were loaded.
    pub fn policy_version(&self) -> Option<u64> {
        self.policy_version
    }

    /// Environment steps taken so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Environment steps in one rollout: E x T.
    pub fn frames_per_rollout(&self) -> u64 {
        (self.trajectory_layout.envs * self.trajectory_layout.steps) as u64
    }

    /// Copies `params` into the actor's own buffer as `policy_version`. Refuses (and
    /// keeps the previous weights) on a wrong length or a non-finite value, so bad
    /// weights never act even if they bypassed transport validation.
    pub fn load_weights(&mut self, policy_version: u64, params: &[f32]) -> Result<(), ActorError> {
        if params.len() != self.params.len() {
            return Err(ActorError::WeightsLength {
                expected: self.params.len(),
                got: params.len(),
            });
        }
        if let Some((index, &value)) = params.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ActorError::NonFiniteWeights { index, value });
        }
        self.params.copy_from_slice(params);
        self.policy_version = Some(policy_version);
        self.weights_generation += 1;
        Ok(())
    }

    /// Runs T lockstep steps with the current weights, writing them time-major into
    /// `sink` (T and E must match the run's), and returns the episodes that ended in
    /// them. Does not allocate once warm.
    pub fn rollout<S: RolloutSink + ?Sized>(
        &mut self,
        sink: &mut S,
        watch: &mut Stopwatch,
    ) -> Result<&[EpisodeRecord], ActorError> {
        if self.policy_version.is_none() {
            return Err(ActorError::NoWeights);
        }
        if sink.steps() != self.trajectory_layout.steps {
            return Err(ActorError::Collect(CollectError::Shape(format!(
                "sink holds {} steps, the run's rollout is {}",
                sink.steps(),
                self.trajectory_layout.steps
            ))));
        }
        self.finished.clear();
        let version = self.policy_version.unwrap_or(0);
        self.collector
            .set_learner_frames(version.saturating_mul(self.learner_frames_per_update));
        self.collector
            .collect(&self.policy, &self.params, sink, &mut self.finished, watch)?;
        self.frames += self.frames_per_rollout();
        Ok(&self.finished)
    }

    /// An actor-gradients run's step: runs T lockstep steps with the current weights
    /// into the actor's own batch, keeping their forward activations, then takes the
    /// gradient of the rollout's loss at those weights (the backward pass on the kept
    /// activations, as the serial trainer's update does), into [`Actor::gradient`].
    /// Returns the loss terms; the episodes that ended are [`Actor::finished`].
    pub fn rollout_gradient(&mut self, watch: &mut Stopwatch) -> Result<LossStats, ActorError> {
        let version = self.policy_version.ok_or(ActorError::NoWeights)?;
        let state = self.gradients.as_mut().ok_or(ActorError::NotAGradientRun)?;
        let Policy::Network(model) = &self.policy else {
            return Err(ActorError::NotAGradientRun);
        };
        let model: &Model<f32> = model;
        self.finished.clear();
        self.collector
            .set_learner_frames(version.saturating_mul(self.learner_frames_per_update));
        state.batch.policy_versions.fill(version);
        let acting = ActingWeights::of(self.weights_generation, &self.params);
        self.collector.collect_keeping(
            &self.policy,
            &self.params,
            &mut state.batch,
            &mut self.finished,
            watch,
            (&mut state.activations, acting),
        )?;
        let stats = state.gradient.compute(
            model,
            (&self.params, acting),
            &state.batch,
            &mut state.activations,
            watch,
        )?;
        self.frames += self.frames_per_rollout();
        Ok(stats.loss)
    }

    /// The episodes that ended in the last rollout.
    pub fn finished(&self) -> &[EpisodeRecord] {
        &self.finished
    }

    /// The gradient of the last [`Actor::rollout_gradient`] (empty in a run whose
    /// actors send trajectories).
    pub fn gradient(&self) -> &[f32] {
        self.gradients
            .as_ref()
            .map_or(&[], |state| state.gradient.gradient())
    }
}
