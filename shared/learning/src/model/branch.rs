//! The seam between the A3C trunk and what a model adds to it: the [`Branch`] trait.
//!
//! Every model is the A3C trunk (visual and semantic embeddings, the joint layer, the
//! policy and value heads) plus one branch that writes a block of the joint input
//! beside them: nothing ([`super::no_branch`]), the detector scores
//! ([`super::scores`]), the paper's GCN ([`super::gcn`]) or the target-conditioned
//! graph ([`super::target_graph`]). The registry ([`ModelKind::branch`]) maps each
//! kind to its branch; the trunk never asks which kind it runs.
//!
//! A branch is declared once, into the model's parameter layout after the semantic
//! embedding and before the joint layer, and keeps only parameter ranges and widths.
//! Its activations live in the workspace's [`BranchWork`], a value of the branch's own
//! type that the branch alone reads and writes.

use std::any::Any;

use super::reuse::NodeRows;
use super::*;

/// Declares a branch's parameters into `layout` (after the trunk's `semantic`,
/// before its `joint`): what the registry holds for each kind.
pub(super) type DeclareBranch<T> =
    fn(&mut ParamLayout, &ModelDims, &ModelSizes) -> Box<dyn Branch<T>>;

/// Which of the model's constants a branch computes with, beyond the word table that
/// every model reads: [`Model::new`] checks and prepares only these.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct ConstantsRead {
    /// Â (`ModelConstants::adj_norm`), its row sums and its sparse rows.
    pub(super) adjacency: bool,
    /// Each node's detector (`ModelConstants::node_detectors`) and the cosines of the
    /// node words.
    pub(super) node_detectors: bool,
}

impl ConstantsRead {
    /// The word table only.
    pub(super) const WORDS_ONLY: ConstantsRead = ConstantsRead {
        adjacency: false,
        node_detectors: false,
    };
}

/// What one forward or backward call gives a branch: the model (its constants, sizes
/// and threads), the parameter buffer and the batch.
#[derive(Clone, Copy)]
pub(super) struct BranchCall<'a, T> {
    pub(super) model: &'a Model<T>,
    pub(super) params: &'a [T],
    pub(super) inputs: ModelInputs<'a, T>,
}

/// What a model adds to the A3C trunk: one block of the joint input, with its
/// parameters, forward and backward passes, costs and what its caller may keep.
///
/// Conventions: `output` is the branch's `[B, joint_width]` block of the joint input;
/// in the backward pass it holds the forward's values and `d_output` their gradient,
/// which the branch may overwrite. Gradients are added into `grads` (parameter
/// layout), never written.
pub(super) trait Branch<T>: std::fmt::Debug + Send + Sync {
    /// Width of the block it writes into the joint input (E), 0 for none.
    fn joint_width(&self) -> usize;

    /// The constants it reads ([`Model::new`] checks them); by default the word
    /// table only.
    fn constants_read(&self) -> ConstantsRead {
        ConstantsRead::WORDS_ONLY
    }

    /// The widths it was declared with that must not be zero, by their
    /// [`ModelSizes`] name; by default none beyond the trunk's.
    fn nonzero_widths(&self) -> Vec<(&'static str, usize)> {
        Vec::new()
    }

    /// Whether forward passes under one weights promise reuse work computed from the
    /// weights alone (see [`Branch::forward`]); by default not: everything is
    /// recomputed in every call.
    fn reuses_weights_work(&self) -> bool {
        false
    }

    /// Sizes its work for `batch` samples (called by [`Workspace::prepare`]).
    fn prepare(&self, model: &Model<T>, work: &mut BranchWork, batch: usize);

    /// Writes its block of the joint input. `weights` is the caller's promise
    /// ([`Workspace::set_weights_generation`]): under the same key a branch may keep
    /// work that depends on the weights only (the GCN's node terms) from an earlier
    /// call; with `None` it recomputes everything.
    fn forward(
        &self,
        call: BranchCall<'_, T>,
        weights: Option<WeightsKey>,
        work: &mut BranchWork,
        output: RowMajorMut<'_, T>,
    );

    /// Backward of [`Branch::forward`] for the batch it last ran on `work`. Leaves no
    /// weights-dependent work reusable (it may reuse those buffers for gradients).
    fn backward(
        &self,
        call: BranchCall<'_, T>,
        work: &mut BranchWork,
        output: (RowMajor<'_, T>, RowMajorMut<'_, T>),
        grads: &mut [T],
    );

    /// Gathers one rollout step's activations (`step`, after a forward over
    /// `rows.batch` samples) into rows `rows.t * rows.batch ..` of `gathered`,
    /// prepared for `rows.total` samples, so that a backward over the gathered work
    /// equals one after a forward over all steps at once ([`super::reuse`]). False
    /// when `step` holds no forward of this branch.
    fn store_step(&self, gathered: &mut BranchWork, step: &BranchWork, rows: NodeRows) -> bool;

    /// FLOPs (2 per multiply-add) per frame of its forward and backward passes, the
    /// work that scales with the batch ([`flops_per_frame`]).
    fn flops_per_frame(&self, dims: &ModelDims) -> (u64, u64);

    /// FLOPs of its forward and backward passes done once per call whatever the batch
    /// ([`flops_per_call`]); by default none.
    fn flops_per_call(&self, _dims: &ModelDims) -> (u64, u64) {
        (0, 0)
    }

    /// A boxed copy (a [`Model`] is `Clone`).
    fn clone_box(&self) -> Box<dyn Branch<T>>;
}

impl<T> Clone for Box<dyn Branch<T>> {
    fn clone(&self) -> Self {
        Branch::clone_box(&**self)
    }
}

/// A branch's activations and gradients in a [`Workspace`]: a value of the branch's
/// own work type, made on first use. One workspace serves one model.
#[derive(Debug, Default)]
pub(super) struct BranchWork(Option<Box<dyn AnyWork>>);

/// A work value behind [`BranchWork`]: any cloneable, thread-safe type.
trait AnyWork: Any + std::fmt::Debug + Send + Sync {
    fn clone_work(&self) -> Box<dyn AnyWork>;
    fn as_any(&self) -> &dyn Any;
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

impl<W: Any + Clone + std::fmt::Debug + Send + Sync> AnyWork for W {
    fn clone_work(&self) -> Box<dyn AnyWork> {
        Box::new(self.clone())
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

impl Clone for BranchWork {
    fn clone(&self) -> Self {
        BranchWork(self.0.as_deref().map(AnyWork::clone_work))
    }
}

impl BranchWork {
    /// The work of type `W`, a fresh default one if it held none (or another type's).
    pub(super) fn get_mut<W: Any + Clone + Default + std::fmt::Debug + Send + Sync>(
        &mut self,
    ) -> &mut W {
        if !self
            .0
            .as_deref()
            .is_some_and(|work| work.as_any().is::<W>())
        {
            self.0 = Some(Box::new(W::default()));
        }
        self.0
            .as_deref_mut()
            .and_then(|work| work.as_any_mut().downcast_mut::<W>())
            .expect("the slot holds a W: set just above")
    }

    /// The work of type `W`, if it holds one.
    pub(super) fn get<W: Any>(&self) -> Option<&W> {
        self.0
            .as_deref()
            .and_then(|work| work.as_any().downcast_ref::<W>())
    }
}
