//! Keeping a rollout's forward activations for the update (the serial trainer).
//!
//! An on-policy rollout runs [`Model::forward`] on every step's `B` observations with
//! the weights the update then starts from, so the update's forward pass over the
//! `T * B` acting observations would recompute exactly what inference already
//! computed. [`RolloutActivations`] gathers each step's activations into one
//! workspace laid out as that batched forward would have left it (rows `t * B + b`;
//! node-major buffers `[N, T * B, G]`), with the logits and values, so that
//! [`crate::update::Learner::update_reusing`] runs only the bootstrap forward and
//! the backward pass. It is used only under a weights check: the activations carry
//! the key of the weights they were computed with, and an update whose weights
//! differ (the multi-process learner, whose actors act with older weights) recomputes.
//!
//! A row of a batched product is the same dot products as the row alone, so the
//! gathered activations equal the recomputed ones (tested for every model kind, to
//! 1e-6 relative; faer's kernels may order a sum differently for other shapes).

use super::*;

/// Names the weights a rollout acted with: the caller's generation and the slice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActingWeights {
    /// A number the owner of the weights changes whenever they change
    /// ([`crate::update::Learner::weights_generation`]).
    pub generation: u64,
    address: usize,
    len: usize,
}

impl ActingWeights {
    /// The weights `params` under the owner's `generation`.
    pub fn of<P>(generation: u64, params: &[P]) -> ActingWeights {
        ActingWeights {
            generation,
            address: params.as_ptr() as usize,
            len: params.len(),
        }
    }
}

/// One rollout's forward activations, outputs and the weights they came from.
#[derive(Clone, Debug, Default)]
pub struct RolloutActivations<T> {
    workspace: Workspace<T>,
    /// [T * B, |A|]
    logits: Vec<T>,
    /// [T * B]
    values: Vec<T>,
    steps: usize,
    batch: usize,
    /// Steps stored so far, in order.
    stored: usize,
    /// `None` until [`RolloutActivations::begin`], and after a step that did not fit.
    weights: Option<ActingWeights>,
}

impl<T: Real> RolloutActivations<T> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts gathering a rollout of `steps` steps of `batch` samples, acted with
    /// `weights`. Forgets the previous rollout.
    pub fn begin(&mut self, weights: ActingWeights, steps: usize, batch: usize) {
        self.steps = steps;
        self.batch = batch;
        self.stored = 0;
        self.weights = Some(weights);
    }

    /// Gathers the next step: `step` is the workspace right after a
    /// [`Model::forward`] of `model` over `batch` samples, `logits` and `values` its
    /// outputs. A step that does not fit (another batch size, more steps than begun,
    /// no forward held) leaves nothing reusable until the next `begin`.
    pub fn store_step(
        &mut self,
        model: &Model<T>,
        step: &Workspace<T>,
        logits: &[T],
        values: &[T],
    ) {
        let (batch, actions) = (self.batch, model.dims.num_actions);
        let fits = self.weights.is_some()
            && self.stored < self.steps
            && step.forward_batch == Some(batch)
            && logits.len() == batch * actions
            && values.len() == batch;
        if !fits {
            self.weights = None;
            return;
        }
        let (t, total) = (self.stored, self.steps * batch);
        let ws = &mut self.workspace;
        if t == 0 {
            ws.prepare(model, total);
            self.logits.resize(total * actions, T::default());
            self.values.resize(total, T::default());
        }
        copy_rows(&mut self.logits, logits, actions, t, batch);
        copy_rows(&mut self.values, values, 1, t, batch);
        let (dims, sizes) = (&model.dims, &model.sizes);
        let width = model.joint_width();
        copy_rows(
            &mut ws.target_words,
            &step.target_words,
            dims.word_dim,
            t,
            batch,
        );
        copy_rows(&mut ws.joint_in, &step.joint_in, width, t, batch);
        copy_rows(&mut ws.hidden, &step.hidden, sizes.joint_hidden, t, batch);
        let rows = NodeRows {
            nodes: dims.num_nodes,
            t,
            batch,
            total,
        };
        if !model.branch.store_step(&mut ws.branch, &step.branch, rows) {
            self.weights = None;
            return;
        }
        self.stored += 1;
        if self.stored == self.steps {
            ws.forward_batch = Some(total);
        }
    }

    /// Whether every step of a rollout of `steps` x `batch` acted with `weights` is
    /// held.
    pub fn holds(&self, weights: ActingWeights, steps: usize, batch: usize) -> bool {
        self.weights == Some(weights)
            && (self.steps, self.batch) == (steps, batch)
            && self.stored == steps
            && steps > 0
    }

    /// The gathered workspace (for [`Model::backward`] over `T * B` samples) and the
    /// logits `[T * B, |A|]` and values `[T * B]`.
    pub fn parts(&mut self) -> (&mut Workspace<T>, &[T], &[T]) {
        (&mut self.workspace, &self.logits, &self.values)
    }

    /// Forgets the held rollout (its activations are not reusable any more).
    pub fn clear(&mut self) {
        self.weights = None;
    }
}

/// Copies `src`'s `batch` rows of `width` into rows `[t * batch, (t + 1) * batch)` of
/// the row-major `dst`.
pub(super) fn copy_rows<U: Copy>(dst: &mut [U], src: &[U], width: usize, t: usize, batch: usize) {
    let len = batch * width;
    dst[t * len..(t + 1) * len].copy_from_slice(&src[..len]);
}

/// Where step `t`'s `batch` samples go in a node-major `[nodes, total, features]`
/// buffer.
#[derive(Clone, Copy)]
pub(super) struct NodeRows {
    pub(super) nodes: usize,
    pub(super) t: usize,
    pub(super) batch: usize,
    pub(super) total: usize,
}

impl NodeRows {
    /// Copies the node-major `[nodes, batch, features]` `src` into its place in `dst`.
    pub(super) fn copy<U: Copy>(self, dst: &mut [U], src: &[U], features: usize) {
        let block = self.batch * features;
        for node in 0..self.nodes {
            let at = (node * self.total + self.t * self.batch) * features;
            dst[at..at + block].copy_from_slice(&src[node * block..(node + 1) * block]);
        }
    }
}
