//! The learner's update step: forward, loss, backward, clip, RMSProp. No I/O, no
//! clocks, no IPC: the serial trainer and the multi-process learner both drive a
//! [`Learner`] with [`TrajectoryBatch`]es.
//!
//! One [`Learner::update`]:
//! 1. validate the batch (a bad batch is an error and changes nothing);
//! 2. forward the bootstrap observations (row T of every environment) for V(x_T);
//! 3. forward the T * B observations the actions were taken in, keeping activations;
//! 4. the actor-critic loss and its gradients w.r.t. logits and values
//!    ([`crate::loss`]);
//! 5. backward into the flat gradient buffer;
//! 6. RMSProp with global-norm clipping ([`crate::optim`]); a non-finite gradient is
//!    rejected and changes nothing;
//! 7. counters: updates + 1, frames + T * B, policy version + 1.
//!
//! With [`Learner::set_threads`]`(n > 1)`, steps 2-5 are data-parallel: the batch's
//! environments are split into n shards ([`TrajectoryBatch::copy_envs_into`]), each
//! shard's forward, loss and backward run on a thread of a pool kept for the learner's
//! life, and the gradients are summed weighted by each shard's share of the
//! environments, which is the whole batch's gradient because the loss averages over
//! environments (equal up to float rounding; a test checks it).

use crate::checkpoint::{Checkpoint, RngState, TrainingCounters};
use crate::loss::{ActorCriticLoss, LossConfig, LossError, LossGrads, LossStats, Rollout};
use crate::model::{
    ActingWeights, Model, ModelError, ModelInputs, ModelOutputs, RolloutActivations, Workspace,
};
use crate::optim::{OptimError, RmsProp, RmsPropConfig};
use crate::trajectory::{BatchError, TrajectoryBatch};

/// Hyperparameters of the update.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnerConfig {
    /// Loss settings.
    pub loss: LossConfig,
    /// Optimizer settings.
    pub optimizer: RmsPropConfig,
}

impl LearnerConfig {
    /// The paper's settings for a run of `total_frames` frames.
    pub fn paper(total_frames: u64) -> Self {
        Self {
            loss: LossConfig::default(),
            optimizer: RmsPropConfig::paper(total_frames),
        }
    }
}

/// Learner version minus behaviour version over the batch's environments
/// (`train/version_diff_{min,avg,max}`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolicyLag {
    /// Smallest lag.
    pub min: u64,
    /// Mean lag.
    pub mean: f64,
    /// Largest lag.
    pub max: u64,
}

/// What one update did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateStats {
    /// Loss terms.
    pub loss: LossStats,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    /// Clip factor applied (1 = not clipped).
    pub clip_scale: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Frames in this batch.
    pub frames: u64,
    /// Counters after the update.
    pub counters: TrainingCounters,
    /// Policy lag of the batch, measured against the version before the update.
    pub policy_lag: PolicyLag,
    /// The acting observations' forward pass was the rollout's, not recomputed
    /// ([`Learner::update_reusing`]).
    pub forward_reused: bool,
}

/// Why an update failed; in every case the weights, optimizer and counters are
/// unchanged.
#[derive(Debug, thiserror::Error)]
pub enum UpdateError {
    /// The batch is malformed.
    #[error("rejected batch: {0}")]
    Batch(#[from] BatchError),
    /// The model refused its inputs (a bug if the batch validated).
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The loss refused its inputs (a bug if the batch validated).
    #[error("loss: {0}")]
    Loss(#[from] LossError),
    /// The optimizer rejected the step (non-finite gradient).
    #[error("optimizer: {0}")]
    Optimizer(#[from] OptimError),
}

/// Why a checkpoint cannot be restored into this learner.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RestoreError {
    /// The checkpoint belongs to a different model layout.
    #[error("checkpoint layout {found:016x} does not match the model's {expected:016x}")]
    LayoutMismatch {
        /// Hash in the checkpoint.
        found: u64,
        /// This model's hash.
        expected: u64,
    },
    /// The parameter buffer has the wrong length.
    #[error("checkpoint holds {actual} parameters, the model has {expected}")]
    ParamLength {
        /// Model's count.
        expected: usize,
        /// Checkpoint's count.
        actual: usize,
    },
    /// Parameters contain NaN or infinity.
    #[error("checkpoint parameter {index} is not finite")]
    NonFiniteParam {
        /// First offending index.
        index: usize,
    },
    /// The optimizer state is unusable.
    #[error("checkpoint optimizer state: {0}")]
    Optimizer(#[from] OptimError),
}

/// The phases of one update, in order.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum UpdatePhase {
    /// Batch validation and the forward passes (bootstrap and acting observations).
    Forward,
    /// V-trace / n-step targets and the loss's gradients w.r.t. logits and values.
    Loss,
    /// The model's backward pass.
    Backward,
    /// Gradient clipping and the RMSProp step.
    Optimizer,
    /// Forward, loss and backward of a data-parallel update, all shards at once.
    ForwardBackward,
}

impl UpdatePhase {
    pub fn name(self) -> &'static str {
        match self {
            UpdatePhase::Forward => "forward",
            UpdatePhase::Loss => "loss",
            UpdatePhase::Backward => "backward",
            UpdatePhase::Optimizer => "optimizer",
            UpdatePhase::ForwardBackward => "forward + backward (data-parallel)",
        }
    }
}

/// Told when each phase of an update begins (see [`Learner::update_marked`]); `()`
/// ignores the marks.
pub trait PhaseMarks {
    fn enter(&mut self, phase: UpdatePhase);
}

impl PhaseMarks for () {
    fn enter(&mut self, _phase: UpdatePhase) {}
}

/// Parameters, optimizer and every buffer of the update, reused between updates.
#[derive(Debug)]
pub struct Learner {
    config: LearnerConfig,
    model: Model<f32>,
    params: Vec<f32>,
    optimizer: RmsProp,
    /// One per data-parallel shard (see [`Learner::set_threads`]); `workers[0]` also
    /// does the whole batch when there is one shard.
    workers: Vec<GradientWorker>,
    /// The batch's environment columns for each shard (used with 2+ shards).
    shards: Vec<TrajectoryBatch>,
    /// The combined gradient of a data-parallel update, same layout as `params`.
    grads: Vec<f32>,
    /// The threads of a data-parallel update, kept for the learner's life (new threads
    /// for every update would re-allocate and re-fault the products' scratch memory).
    pool: Option<rayon::ThreadPool>,
    counters: TrainingCounters,
    /// Changes whenever `params` do (updates and restores), so that activations
    /// computed with other weights are never taken for these.
    weights_generation: u64,
}

/// The work of an update up to its gradient on one batch: both forward passes, the
/// loss, the backward pass. The buffers are reused between updates.
#[derive(Debug)]
struct GradientWorker {
    workspace: Workspace<f32>,
    loss: ActorCriticLoss<f32>,
    /// [T*B, |A|]
    logits: Vec<f32>,
    /// [T*B]
    values: Vec<f32>,
    /// [B, |A|] (unused, the forward pass writes it)
    bootstrap_logits: Vec<f32>,
    /// [B]
    bootstrap_values: Vec<f32>,
    /// [T*B, |A|]
    d_logits: Vec<f32>,
    /// [T*B]
    d_values: Vec<f32>,
    /// dL/dparams of this worker's batch.
    grads: Vec<f32>,
}

impl GradientWorker {
    fn new(num_params: usize) -> GradientWorker {
        GradientWorker {
            workspace: Workspace::new(),
            loss: ActorCriticLoss::new(),
            logits: Vec::new(),
            values: Vec::new(),
            bootstrap_logits: Vec::new(),
            bootstrap_values: Vec::new(),
            d_logits: Vec::new(),
            d_values: Vec::new(),
            grads: vec![0.0; num_params],
        }
    }

    /// The loss of `batch` (already validated) and its gradient into `self.grads`.
    fn gradient(
        &mut self,
        model: &Model<f32>,
        params: &[f32],
        loss_config: &LossConfig,
        batch: &TrajectoryBatch,
        marks: &mut impl PhaseMarks,
    ) -> Result<LossStats, UpdateError> {
        let dims = *model.dims();
        let (steps, envs, actions) = (batch.steps, batch.envs, dims.num_actions);
        let rows = steps * envs;
        let (visual_len, scores_len) = (dims.visual_len, dims.detections_len());
        self.logits.resize(rows * actions, 0.0);
        self.values.resize(rows, 0.0);
        self.size_gradient_buffers(actions, steps, envs);
        self.bootstrap_values(model, params, batch)?;
        // Forward over the T * B acting observations
        let inputs = acting_inputs(batch, visual_len, scores_len);
        model.forward(
            params,
            &mut self.workspace,
            inputs,
            ModelOutputs {
                logits: &mut self.logits,
                values: &mut self.values,
            },
        )?;
        let outputs = (
            &self.logits[..],
            &self.values[..],
            &self.bootstrap_values[..],
        );
        let tail = GradientTail {
            loss: &mut self.loss,
            d_logits: &mut self.d_logits,
            d_values: &mut self.d_values,
            grads: &mut self.grads,
        };
        tail.run(
            model,
            params,
            loss_config,
            batch,
            outputs,
            &mut self.workspace,
            marks,
        )
    }

    /// [`GradientWorker::gradient`] with the acting observations' forward pass taken
    /// from `activations` (held for exactly these weights; the caller checked): only
    /// the bootstrap forward runs.
    fn gradient_reusing(
        &mut self,
        model: &Model<f32>,
        params: &[f32],
        loss_config: &LossConfig,
        batch: &TrajectoryBatch,
        activations: &mut RolloutActivations<f32>,
        marks: &mut impl PhaseMarks,
    ) -> Result<LossStats, UpdateError> {
        self.size_gradient_buffers(model.dims().num_actions, batch.steps, batch.envs);
        self.bootstrap_values(model, params, batch)?;
        let (workspace, logits, values) = activations.parts();
        let tail = GradientTail {
            loss: &mut self.loss,
            d_logits: &mut self.d_logits,
            d_values: &mut self.d_values,
            grads: &mut self.grads,
        };
        let outputs = (logits, values, &self.bootstrap_values[..]);
        tail.run(model, params, loss_config, batch, outputs, workspace, marks)
    }

    /// Sizes the bootstrap outputs and the loss's output gradients for a batch of
    /// `steps` x `envs` (the acting logits and values only the recomputing path needs).
    fn size_gradient_buffers(&mut self, actions: usize, steps: usize, envs: usize) {
        let rows = steps * envs;
        self.bootstrap_logits.resize(envs * actions, 0.0);
        self.bootstrap_values.resize(envs, 0.0);
        self.d_logits.resize(rows * actions, 0.0);
        self.d_values.resize(rows, 0.0);
    }

    /// V(x_T) of every environment into `bootstrap_values` (sized by the caller).
    fn bootstrap_values(
        &mut self,
        model: &Model<f32>,
        params: &[f32],
        batch: &TrajectoryBatch,
    ) -> Result<(), UpdateError> {
        let dims = *model.dims();
        let (envs, rows) = (batch.envs, batch.steps * batch.envs);
        let (visual_len, scores_len) = (dims.visual_len, dims.detections_len());
        let bootstrap_inputs = ModelInputs {
            batch: envs,
            visual: &batch.visual[rows * visual_len..],
            scores: &batch.scores[rows * scores_len..],
            targets: &batch.targets[rows..],
        };
        model.forward(
            params,
            &mut self.workspace,
            bootstrap_inputs,
            ModelOutputs {
                logits: &mut self.bootstrap_logits,
                values: &mut self.bootstrap_values,
            },
        )?;
        Ok(())
    }
}

/// The T * B acting observations of `batch` as model inputs.
fn acting_inputs(
    batch: &TrajectoryBatch,
    visual_len: usize,
    scores_len: usize,
) -> ModelInputs<'_, f32> {
    let rows = batch.steps * batch.envs;
    ModelInputs {
        batch: rows,
        visual: &batch.visual[..rows * visual_len],
        scores: &batch.scores[..rows * scores_len],
        targets: &batch.targets[..rows],
    }
}

/// The gradient of one rollout's loss, computed where the rollout was collected: the
/// actors of an actor-gradients run (the paper's A3C workers) compute it and ship it,
/// the learner only applies it ([`Learner::apply_gradient`]). Same math as the
/// learner's own update (bootstrap forward, loss, backward), reusing the rollout's
/// forward activations when they hold the weights the gradient is taken at.
#[derive(Debug)]
pub struct RolloutGradient {
    worker: GradientWorker,
    loss: LossConfig,
}

/// What [`RolloutGradient::compute`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RolloutGradientStats {
    /// The loss terms of the rollout.
    pub loss: LossStats,
    /// The acting observations' forward pass was the rollout's, not recomputed.
    pub forward_reused: bool,
}

impl RolloutGradient {
    /// Buffers for `model`'s gradient under the loss settings `loss`.
    pub fn new(model: &Model<f32>, loss: LossConfig) -> Self {
        RolloutGradient {
            worker: GradientWorker::new(model.layout().len()),
            loss,
        }
    }

    /// dL/dparams of `batch` at `params` into [`RolloutGradient::gradient`]. `acting`
    /// names `params` as their owner does ([`ActingWeights::of`]); when `activations`
    /// hold exactly those weights and this batch's shape, the acting forward pass is
    /// taken from them, otherwise it is recomputed (same gradient up to float
    /// rounding). `activations` is cleared either way. A malformed batch is an error
    /// and leaves the previous gradient's buffer in an unspecified state.
    pub fn compute(
        &mut self,
        model: &Model<f32>,
        (params, acting): (&[f32], ActingWeights),
        batch: &TrajectoryBatch,
        activations: &mut RolloutActivations<f32>,
        marks: &mut impl PhaseMarks,
    ) -> Result<RolloutGradientStats, UpdateError> {
        marks.enter(UpdatePhase::Forward);
        batch.validate(model.dims())?;
        let reusable = ActingWeights::of(acting.generation, params) == acting
            && activations.holds(acting, batch.steps, batch.envs);
        let loss = if reusable {
            self.worker
                .gradient_reusing(model, params, &self.loss, batch, activations, marks)
        } else {
            self.worker
                .gradient(model, params, &self.loss, batch, marks)
        };
        activations.clear();
        Ok(RolloutGradientStats {
            loss: loss?,
            forward_reused: reusable,
        })
    }

    /// The last computed gradient, in the parameters' layout.
    pub fn gradient(&self) -> &[f32] {
        &self.worker.grads
    }
}

/// The part of an update's gradient after the forward passes: the loss and its
/// gradients, then the backward pass on the workspace holding the acting forward.
struct GradientTail<'a> {
    loss: &'a mut ActorCriticLoss<f32>,
    d_logits: &'a mut [f32],
    d_values: &'a mut [f32],
    grads: &'a mut [f32],
}

impl GradientTail<'_> {
    #[allow(clippy::too_many_arguments)]
    fn run(
        self,
        model: &Model<f32>,
        params: &[f32],
        loss_config: &LossConfig,
        batch: &TrajectoryBatch,
        (logits, values, bootstrap_values): (&[f32], &[f32], &[f32]),
        workspace: &mut Workspace<f32>,
        marks: &mut impl PhaseMarks,
    ) -> Result<LossStats, UpdateError> {
        let dims = *model.dims();
        marks.enter(UpdatePhase::Loss);
        let rollout = Rollout {
            steps: batch.steps,
            envs: batch.envs,
            actions: &batch.actions,
            rewards: &batch.rewards,
            dones: &batch.dones,
            behaviour_log_probs: &batch.behaviour_log_probs,
        };
        let loss = self.loss.compute(
            loss_config,
            &rollout,
            (logits, values, bootstrap_values),
            LossGrads {
                d_logits: self.d_logits,
                d_values: self.d_values,
            },
        )?;
        marks.enter(UpdatePhase::Backward);
        self.grads.fill(0.0);
        model.backward(
            params,
            workspace,
            acting_inputs(batch, dims.visual_len, dims.detections_len()),
            (self.d_logits, self.d_values),
            self.grads,
        )?;
        Ok(loss)
    }
}

/// Environment columns `[start, end)` of `envs` split into `shards` contiguous,
/// near-equal ranges (the first ones one larger when it does not divide).
fn shard_ranges(envs: usize, shards: usize) -> Vec<std::ops::Range<usize>> {
    let (base, extra) = (envs / shards, envs % shards);
    let mut start = 0;
    (0..shards)
        .map(|i| {
            let len = base + usize::from(i < extra);
            let range = start..start + len;
            start += len;
            range
        })
        .collect()
}

/// The loss statistics of a batch from its shards', each weighted by its share of the
/// environments (the loss averages over environments; every shard has the same T).
fn combine_loss_stats(parts: &[(f64, LossStats)]) -> LossStats {
    let mut all = LossStats::default();
    for (share, stats) in parts {
        all.total += share * stats.total;
        all.policy_loss += share * stats.policy_loss;
        all.value_loss += share * stats.value_loss;
        all.entropy += share * stats.entropy;
        all.mean_entropy += share * stats.mean_entropy;
        all.mean_advantage += share * stats.mean_advantage;
        all.mean_rho += share * stats.mean_rho;
    }
    all
}

impl Learner {
    /// A learner with freshly initialised parameters (deterministic in `seed`).
    pub fn new(model: Model<f32>, config: LearnerConfig, seed: u64) -> Self {
        let params = model.initial_params(seed);
        let optimizer = RmsProp::new(config.optimizer, params.len());
        Self {
            config,
            workers: vec![GradientWorker::new(params.len())],
            shards: Vec::new(),
            grads: Vec::new(),
            pool: None,
            params,
            optimizer,
            model,
            counters: TrainingCounters::default(),
            weights_generation: 0,
        }
    }

    /// The model (layers, constants, layout).
    pub fn model(&self) -> &Model<f32> {
        &self.model
    }

    /// Computes each update's gradient on `threads` threads, data-parallel: the
    /// batch's environments are split into `threads` near-equal shards, each shard's
    /// forward, loss and backward run on a thread of their own (single-threaded
    /// products), and the shards' gradients are summed weighted by their share of the
    /// environments, which is the whole batch's gradient (the loss averages over
    /// environments) up to float rounding. 1 (the default) runs the update on the
    /// calling thread.
    pub fn set_threads(&mut self, threads: usize) {
        let threads = threads.max(1);
        let num_params = self.params.len();
        self.workers.truncate(threads);
        while self.workers.len() < threads {
            self.workers.push(GradientWorker::new(num_params));
        }
        self.pool = None;
        if threads > 1 {
            self.grads.resize(num_params, 0.0);
            // A pool that cannot start its threads (resource limits) leaves the update
            // on the calling thread, one shard at a time: slower, the same result.
            self.pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("learner-shard-{i}"))
                .build()
                .ok();
        }
    }

    /// The current weights (what actors receive).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// Progress counters.
    pub fn counters(&self) -> TrainingCounters {
        self.counters
    }

    /// The update's hyperparameters.
    pub fn config(&self) -> &LearnerConfig {
        &self.config
    }

    /// One training step on `batch` (see the module doc).
    pub fn update(&mut self, batch: &TrajectoryBatch) -> Result<UpdateStats, UpdateError> {
        self.update_marked(batch, &mut ())
    }

    /// [`Learner::update`], telling `marks` when each phase begins, so that a caller
    /// with a clock can time them (the math itself reads no clock).
    pub fn update_marked(
        &mut self,
        batch: &TrajectoryBatch,
        marks: &mut impl PhaseMarks,
    ) -> Result<UpdateStats, UpdateError> {
        marks.enter(UpdatePhase::Forward);
        let dims = *self.model.dims();
        batch.validate(&dims)?;
        let shards = self.workers.len().min(batch.envs);
        let (loss, grads) = if shards <= 1 {
            let worker = &mut self.workers[0];
            let loss =
                worker.gradient(&self.model, &self.params, &self.config.loss, batch, marks)?;
            (loss, &worker.grads)
        } else {
            marks.enter(UpdatePhase::ForwardBackward);
            let ranges = shard_ranges(batch.envs, shards);
            self.shards.resize_with(shards, TrajectoryBatch::default);
            for (range, shard) in ranges.iter().zip(&mut self.shards) {
                batch.copy_envs_into(range.clone(), shard);
            }
            let (model, params, loss_config) = (&self.model, &self.params, &self.config.loss);
            let gradient = |(worker, shard): (&mut GradientWorker, &TrajectoryBatch)| {
                worker.gradient(model, params, loss_config, shard, &mut ())
            };
            let results: Vec<Result<LossStats, UpdateError>> = match &self.pool {
                Some(pool) => pool.install(|| {
                    use rayon::prelude::*;
                    self.workers
                        .par_iter_mut()
                        .zip(self.shards.par_iter())
                        .map(gradient)
                        .collect()
                }),
                None => self
                    .workers
                    .iter_mut()
                    .zip(&self.shards)
                    .map(gradient)
                    .collect(),
            };
            let mut parts = Vec::with_capacity(shards);
            for (range, result) in ranges.iter().zip(results) {
                parts.push((range.len() as f64 / batch.envs as f64, result?));
            }
            self.grads.fill(0.0);
            for ((share, _), worker) in parts.iter().zip(&self.workers) {
                let share = *share as f32;
                for (sum, g) in self.grads.iter_mut().zip(&worker.grads) {
                    *sum += share * g;
                }
            }
            (combine_loss_stats(&parts), &self.grads)
        };
        // Clip and RMSProp
        marks.enter(UpdatePhase::Optimizer);
        let step = self
            .optimizer
            .step(&mut self.params, grads, self.counters.frames)?;
        Ok(self.count_update((batch.frames(), &batch.policy_versions), loss, step, false))
    }

    /// [`Learner::update_marked`] taking the acting observations' forward pass from
    /// `activations` when they were computed with exactly the current weights
    /// (`acting` names the weights the rollout acted with, as
    /// [`ActingWeights::of`]`(`[`Learner::weights_generation`]`, `[`Learner::params`]`)`
    /// gave them) and the update runs as one shard; otherwise it recomputes, as
    /// [`Learner::update_marked`] does. Same loss, gradient and new weights either way
    /// (up to float rounding; tested for every model kind). `activations` is cleared:
    /// after the update the weights differ.
    pub fn update_reusing(
        &mut self,
        batch: &TrajectoryBatch,
        activations: &mut RolloutActivations<f32>,
        marks: &mut impl PhaseMarks,
    ) -> Result<UpdateStats, UpdateError> {
        let current = ActingWeights::of(self.weights_generation, &self.params);
        let reusable =
            self.workers.len() == 1 && activations.holds(current, batch.steps, batch.envs);
        if !reusable {
            activations.clear();
            return self.update_marked(batch, marks);
        }
        marks.enter(UpdatePhase::Forward);
        let dims = *self.model.dims();
        batch.validate(&dims)?;
        let worker = &mut self.workers[0];
        let loss = worker.gradient_reusing(
            &self.model,
            &self.params,
            &self.config.loss,
            batch,
            activations,
            marks,
        );
        activations.clear();
        let loss = loss?;
        marks.enter(UpdatePhase::Optimizer);
        let step = self
            .optimizer
            .step(&mut self.params, &worker.grads, self.counters.frames)?;
        Ok(self.count_update((batch.frames(), &batch.policy_versions), loss, step, true))
    }

    /// One optimizer step with a gradient computed elsewhere: the sum, weighted by
    /// each rollout's share of the environments, of the gradients the actors of an
    /// actor-gradients run computed ([`RolloutGradient`]) on `frames` frames, with
    /// their combined `loss` and the policy versions they were taken at (one per
    /// environment, for the lag). Clipping and RMSProp as in [`Learner::update`]; a
    /// gradient of the wrong length or with a non-finite entry is refused and changes
    /// nothing.
    pub fn apply_gradient(
        &mut self,
        gradient: &[f32],
        (frames, loss): (u64, LossStats),
        policy_versions: &[u64],
        marks: &mut impl PhaseMarks,
    ) -> Result<UpdateStats, UpdateError> {
        marks.enter(UpdatePhase::Optimizer);
        let step = self
            .optimizer
            .step(&mut self.params, gradient, self.counters.frames)?;
        Ok(self.count_update((frames, policy_versions), loss, step, false))
    }

    /// The weights' generation: changes whenever [`Learner::params`] change.
    pub fn weights_generation(&self) -> u64 {
        self.weights_generation
    }

    /// Counters and stats after a successful optimizer step.
    fn count_update(
        &mut self,
        (frames, policy_versions): (u64, &[u64]),
        loss: LossStats,
        step: crate::optim::StepStats,
        forward_reused: bool,
    ) -> UpdateStats {
        let policy_lag = self.policy_lag(policy_versions);
        self.counters.updates += 1;
        self.counters.frames += frames;
        self.counters.policy_version += 1;
        self.weights_generation += 1;
        UpdateStats {
            loss,
            grad_norm: step.grad_norm,
            clip_scale: step.clip_scale,
            learning_rate: step.learning_rate,
            frames,
            counters: self.counters,
            policy_lag,
            forward_reused,
        }
    }

    /// Lag of each environment's behaviour policy behind the current weights. A
    /// behaviour version ahead of the learner (which only a restarted learner that
    /// lost updates could see) counts as lag 0.
    fn policy_lag(&self, versions: &[u64]) -> PolicyLag {
        let current = self.counters.policy_version;
        let lags = versions
            .iter()
            .map(|&version| current.saturating_sub(version));
        let (min, max, sum) = lags.fold((u64::MAX, 0, 0u64), |(min, max, sum), lag| {
            (min.min(lag), max.max(lag), sum + lag)
        });
        PolicyLag {
            min,
            mean: sum as f64 / versions.len().max(1) as f64,
            max,
        }
    }

    /// A checkpoint of the learner's state, with the caller's RNG and config.
    pub fn checkpoint(&self, rng: RngState, config_json: String) -> Checkpoint {
        Checkpoint {
            layout_hash: self.model.layout().layout_hash(),
            counters: self.counters,
            rng,
            config_json,
            params: self.params.clone(),
            optimizer_square_avg: self.optimizer.square_avg().to_vec(),
            optimizer_steps: self.optimizer.steps(),
        }
    }

    /// Replaces weights, optimizer state and counters with a checkpoint's. On error
    /// nothing changes.
    pub fn restore(&mut self, checkpoint: Checkpoint) -> Result<(), RestoreError> {
        let expected = self.model.layout().layout_hash();
        if checkpoint.layout_hash != expected {
            return Err(RestoreError::LayoutMismatch {
                found: checkpoint.layout_hash,
                expected,
            });
        }
        if checkpoint.params.len() != self.params.len() {
            return Err(RestoreError::ParamLength {
                expected: self.params.len(),
                actual: checkpoint.params.len(),
            });
        }
        if let Some(index) = checkpoint
            .params
            .iter()
            .position(|value| !value.is_finite())
        {
            return Err(RestoreError::NonFiniteParam { index });
        }
        if checkpoint.optimizer_square_avg.len() != self.params.len() {
            return Err(RestoreError::Optimizer(OptimError::Length {
                what: "square_avg",
                expected: self.params.len(),
                actual: checkpoint.optimizer_square_avg.len(),
            }));
        }
        let optimizer = RmsProp::from_state(
            self.config.optimizer,
            checkpoint.optimizer_square_avg,
            checkpoint.optimizer_steps,
        )?;
        self.optimizer = optimizer;
        self.params = checkpoint.params;
        self.counters = checkpoint.counters;
        self.weights_generation += 1;
        Ok(())
    }
}
