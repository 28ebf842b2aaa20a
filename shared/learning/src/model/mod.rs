//! The two policies of the paper, two controls, and a random baseline: batched
//! forward passes into a reusable [`Workspace`], and hand-written backward passes into
//! a flat gradient buffer.
//!
//! Controls (so that a GCN gain can be attributed): **A3C-blind** is the A3C baseline
//! with the target's word vector replaced by zeros; **A3C-scores** is the A3C baseline
//! plus `s = ReLU(FC(scores [C] -> E))` as a third block of the joint input (3E wide),
//! the GCN's extra input without the graph.
//!
//! A3C baseline *(paper §3.2)*:
//! ```text
//! visual   = ReLU(FC(frames [V] -> E))          semantic = ReLU(FC(word(target) [D] -> E))
//! hidden   = ReLU(FC([visual, semantic] 2E -> H))
//! logits   = FC(hidden -> |A|)                  value    = FC(hidden -> 1)
//! ```
//! GCN *(paper §4)* adds a graph branch and widens the joint input to 3E:
//! ```text
//! s        = ReLU(FC_s(scores [C] -> E))                      (the same for every node)
//! Xw       = ReLU(FC_w(word table [N, D] -> E))               (independent of the observation)
//! h0[n]    = [s, Xw[n]]                                       [N, 2E]
//! h1       = ReLU(Â h0 W1)  [N, G]     h2 = ReLU(Â h1 W2)  [N, G]     z = Â h2 W3  [N]
//! graph    = ReLU(FC(z [N] -> E))
//! hidden   = ReLU(FC([visual, semantic, graph] 3E -> H))
//! ```
//! **The last GCN layer has no ReLU** (the paper's figure draws one after each of the
//! three layers). With a single output channel per node, a ReLU there would zero both
//! the node's feature and every gradient through it whenever its pre-activation is
//! negative, and nothing else feeds the graph embedding; the `FC(N -> E) + ReLU` that
//! follows already supplies the nonlinearity. So `z` is linear.
//!
//! Structure: every model is this A3C trunk plus one `Branch` (`branch.rs`) that
//! writes the joint input's third block (none, the scores, the GCN or the
//! target-conditioned graph), one file each: `no_branch.rs`, `scores.rs`, `gcn.rs`,
//! `target_graph.rs`. The registry (`ModelKind::branch` in `kind.rs`) maps a kind to
//! its branch; the trunk (`forward.rs`, `backward.rs`, `reuse.rs`) never asks which
//! kind it runs.
//!
//! Batching: inputs are row-major `[B, ...]`; the GCN activations are node-major
//! `[N, B, G]` so that each GCN layer is two GEMMs for the whole batch (see
//! [`crate::layers`]). Concatenated features are column blocks of one `[B, 3E]` buffer,
//! written and read in place.
//!
//! Parallelism: each GEMM runs on faer's rayon pool when the model is given more than
//! one thread *and* the product has at least [`PARALLEL_MIN_MACS`] multiply-adds;
//! smaller products run sequentially.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::layers::{
    Activation, Dense, Graph, GraphConv, GraphConvGrads, GraphInputConv, GraphInputGrads,
    GraphInputScratch, GraphInputs, NodeMajor, RowMajor, RowMajorMut,
};
use crate::params::{ParamError, ParamInit, ParamLayout};
use crate::scalar::Real;

mod adjacency;
mod backward;
mod branch;
mod forward;
mod gcn;
mod kind;
mod no_branch;
mod reuse;
mod scores;
pub mod target_graph;

pub use adjacency::AdjacencyProducts;
pub use kind::{ModelInfo, ModelKind, NodeUpdate, UnknownModel};
pub use reuse::{ActingWeights, RolloutActivations};

use adjacency::SparseAdjacency;
use branch::{Branch, BranchWork};

/// Products smaller than this many multiply-adds run single-threaded even when the model
/// is given several threads ([`Model::set_threads`]): below ~2M MACs (~20 µs on one
/// core), a rayon fork-join costs a noticeable fraction of the product itself.
///
/// Measured with `cargo bench -p learning --bench model` on the shared 2-core machine:
/// two threads were *slower* than one for every model at batches 64 and 160 (compact
/// GCN forward+backward at 160: 3.5k vs 5.2k samples/s; A3C: 93k vs 114k), because the
/// other core is busy with other work. So models default to one thread; use process-level
/// parallelism (actors, learner) instead, and enable threads only on an otherwise idle
/// machine.
pub const PARALLEL_MIN_MACS: usize = 1 << 21;

/// Input and output dimensions of a model (from the simulator's observation layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelDims {
    /// V: length of the visual input, 4 frames concatenated.
    pub visual_len: usize,
    /// C: number of detector classes. A sample's detector readings are
    /// [`ModelDims::detections_len`] floats: the C scores, then per detector the sine
    /// and the cosine of the bearing and the distance of the ray that gave its score
    /// ([`DETECTION_FIELDS`] blocks of C).
    pub scores_len: usize,
    /// D: word-vector dimension (50 for the shipped GloVe vectors).
    pub word_dim: usize,
    /// N: number of graph nodes = target categories (53).
    pub num_nodes: usize,
    /// |A|: number of actions (5 with Stop, 4 without).
    pub num_actions: usize,
}

/// Blocks of C floats in a sample's detector readings: scores, bearing sine, bearing
/// cosine, distance.
pub const DETECTION_FIELDS: usize = 4;

impl ModelDims {
    /// Floats of detector readings per sample: [`DETECTION_FIELDS`] x C.
    pub fn detections_len(&self) -> usize {
        DETECTION_FIELDS * self.scores_len
    }
}

/// Hidden widths of a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelSizes {
    /// E: width of each embedding (visual, semantic, graph, and each half of a node input).
    pub embed: usize,
    /// G: width of the two hidden GCN layers.
    pub gcn_hidden: usize,
    /// H: width of the joint hidden layer.
    pub joint_hidden: usize,
    /// G_t: features per node of TC-GCN's graph layers (the other models ignore it).
    /// Configuration files written before TC-GCN existed lack it and get the
    /// compact preset's value.
    #[serde(default = "default_node_hidden")]
    pub node_hidden: usize,
}

fn default_node_hidden() -> usize {
    ModelSizes::COMPACT.node_hidden
}

impl ModelSizes {
    /// The paper's widths: E = 512, G = 1024, H = 512 *(paper §3.2, §4)*.
    pub const PAPER: ModelSizes = ModelSizes {
        embed: 512,
        gcn_hidden: 1024,
        joint_hidden: 512,
        node_hidden: 256,
    };

    /// The default preset for 2-core machines: E = 128, G = 128, H = 128.
    ///
    /// Chosen by measurement (`cargo bench -p learning --bench model`, one core of the shared
    /// 2-core machine, observation dims V = 1088, C = 29, D = 50, N = 53):
    /// - The GCN's cost is dominated by layer 2, `2 N G²` FLOPs per frame. At the paper's
    ///   G = 1024 the GCN needs 121 MFLOP forward + 241 MFLOP backward per frame and ran at
    ///   ~210 samples/s forward+backward (batch 160): 1M frames would take ~80 core-minutes
    ///   of learner time alone.
    /// - At 128/128/128 it needs 2.9 + 5.6 MFLOP per frame (plus 3.1 + 4.9 MFLOP per call,
    ///   shared by the batch) and measured 5.2k-8.2k samples/s forward+backward at batch
    ///   160 and 22k-32k samples/s forward at batch 8 (actor inference). 1M frames then
    ///   cost ~3-4 core-minutes of model math, leaving most of a 10-20 minute, 2-core
    ///   run to the simulator, IPC and the other processes. G = 256 would roughly
    ///   quadruple layer 2 and make the 10-minute end of that range doubtful on a shared
    ///   machine.
    /// - 128 still keeps every layer wider than its inputs' information content: the
    ///   53-node graph vector, 29 scores, 50-d words, and a 1088-d visual input that is
    ///   4 x 16 rays x 17 features (the paper compresses 8192 -> 512, 16x; this is 8.5x).
    pub const COMPACT: ModelSizes = ModelSizes {
        embed: 128,
        gcn_hidden: 128,
        joint_hidden: 128,
        node_hidden: 64,
    };

    /// [`ModelSizes::PAPER`].
    pub fn paper() -> Self {
        Self::PAPER
    }

    /// [`ModelSizes::COMPACT`].
    pub fn compact() -> Self {
        Self::COMPACT
    }
}

impl Default for ModelSizes {
    fn default() -> Self {
        Self::COMPACT
    }
}

/// Errors from building or running a model.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModelError {
    /// A dimension or width is zero.
    #[error("model dimension `{name}` is zero")]
    ZeroDimension {
        /// Which dimension.
        name: &'static str,
    },
    /// A constant or input buffer has the wrong length.
    #[error("`{what}` holds {actual} values, expected {expected}")]
    Length {
        /// Which buffer (e.g. `inputs.visual`, `node_words`).
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// A constant (word table or adjacency) contains NaN or infinity.
    #[error("constant `{what}` has a non-finite value at index {index}")]
    NonFiniteConstant {
        /// Which constant.
        what: &'static str,
        /// First offending index.
        index: usize,
    },
    /// A node's detector index is not below the number of detector classes.
    #[error("node {node}'s detector is not below scores_len = {scores_len}")]
    DetectorOutOfRange {
        /// The node.
        node: usize,
        /// C.
        scores_len: usize,
    },
    /// A target category index is not a graph node.
    #[error("target {target} of sample {sample} is not below num_nodes = {num_nodes}")]
    TargetOutOfRange {
        /// Sample index in the batch.
        sample: usize,
        /// The offending target.
        target: u32,
        /// N.
        num_nodes: usize,
    },
    /// A batch of zero samples.
    #[error("empty batch")]
    EmptyBatch,
    /// `backward` was called without a matching `forward` on this workspace.
    #[error(
        "backward for a batch of {requested} samples, but the workspace holds a forward of {held:?}"
    )]
    NoMatchingForward {
        /// Batch size given to backward.
        requested: usize,
        /// Batch size of the last forward (None: no forward yet).
        held: Option<usize>,
    },
    /// The parameter buffer does not match the layout.
    #[error(transparent)]
    Params(#[from] ParamError),
}

/// The constant inputs a model holds: not parameters, never trained.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelConstants<T> {
    /// Word vectors of the graph nodes, `[N, D]` row-major; row `t` is target `t`'s vector.
    pub node_words: Vec<T>,
    /// Â, the Kipf-normalised adjacency, `[N, N]` row-major. Only the graph models use
    /// it; the A3C models accept an empty vector.
    pub adj_norm: Vec<T>,
    /// Per graph node, the index of its own detector among the C scores, if it has one.
    /// Only TC-GCN reads it; the others accept an empty vector.
    pub node_detectors: Vec<Option<usize>>,
}

/// One batch of observations.
#[derive(Clone, Copy, Debug)]
pub struct ModelInputs<'a, T> {
    /// B.
    pub batch: usize,
    /// 4 stacked frames per sample, `[B, V]`.
    pub visual: &'a [T],
    /// Detector readings per sample, `[B, 4C]` ([`ModelDims::detections_len`]; ignored
    /// by the models that do not read scores, which accept an empty slice).
    pub scores: &'a [T],
    /// Target category per sample, `[B]`, each `< N`.
    pub targets: &'a [u32],
}

/// Where a forward pass writes its results.
#[derive(Debug)]
pub struct ModelOutputs<'a, T> {
    /// Policy logits, `[B, |A|]`.
    pub logits: &'a mut [T],
    /// State values, `[B]`.
    pub values: &'a mut [T],
}

/// An A3C or GCN network: its layers (parameter ranges), constants and layout.
/// Parameters are passed to every call as a flat slice, so weights received over IPC
/// are used in place.
#[derive(Clone, Debug)]
pub struct Model<T> {
    kind: ModelKind,
    dims: ModelDims,
    sizes: ModelSizes,
    layout: ParamLayout,
    visual: Dense,
    semantic: Dense,
    /// What the kind adds to the trunk, declared after `semantic` and before `joint`
    /// (the registry's `ModelKind::branch`).
    branch: Box<dyn Branch<T>>,
    joint: Dense,
    policy: Dense,
    value: Dense,
    /// [N, D]
    node_words: Vec<T>,
    /// [N, N]
    adj_norm: Vec<T>,
    /// `adj_norm` by rows when it is sparse (TC-GCN's products over the edges only).
    adj_sparse: Option<SparseAdjacency<T>>,
    /// [N]
    adj_row_sums: Vec<T>,
    /// [N]: each node's detector (TC-GCN only; empty otherwise).
    node_detectors: Vec<Option<usize>>,
    /// [N, N]: cosine similarity of the nodes' word vectors (TC-GCN only).
    word_cosines: Vec<T>,
    threads: usize,
}

fn check_len(what: &'static str, expected: usize, actual: usize) -> Result<(), ModelError> {
    if expected == actual {
        Ok(())
    } else {
        Err(ModelError::Length {
            what,
            expected,
            actual,
        })
    }
}

fn check_finite<T: Real>(what: &'static str, values: &[T]) -> Result<(), ModelError> {
    match values.iter().position(|value| !value.is_finite()) {
        Some(index) => Err(ModelError::NonFiniteConstant { what, index }),
        None => Ok(()),
    }
}

impl<T: Real> Model<T> {
    /// Builds the network: declares its parameters and takes its constants.
    pub fn new(
        kind: ModelKind,
        dims: ModelDims,
        sizes: ModelSizes,
        constants: ModelConstants<T>,
    ) -> Result<Self, ModelError> {
        for (name, value) in [
            ("visual_len", dims.visual_len),
            ("word_dim", dims.word_dim),
            ("num_nodes", dims.num_nodes),
            ("num_actions", dims.num_actions),
            ("embed", sizes.embed),
            ("joint_hidden", sizes.joint_hidden),
        ] {
            if value == 0 {
                return Err(ModelError::ZeroDimension { name });
            }
        }
        if kind.uses_scores() && dims.scores_len == 0 {
            return Err(ModelError::ZeroDimension { name: "scores_len" });
        }
        let (nodes, embed) = (dims.num_nodes, sizes.embed);
        check_len(
            "node_words",
            nodes * dims.word_dim,
            constants.node_words.len(),
        )?;
        check_finite("node_words", &constants.node_words)?;

        let mut layout = ParamLayout::new(kind.slug());
        let relu = Activation::Relu;
        let visual = Dense::declare(
            &mut layout,
            "visual",
            (dims.visual_len, embed),
            relu,
            ParamInit::HeUniform,
        );
        let semantic = Dense::declare(
            &mut layout,
            "semantic",
            (dims.word_dim, embed),
            relu,
            ParamInit::HeUniform,
        );
        let branch = kind.branch::<T>()(&mut layout, &dims, &sizes);
        if let Some((name, _)) = branch.nonzero_widths().into_iter().find(|(_, w)| *w == 0) {
            return Err(ModelError::ZeroDimension { name });
        }
        let reads = branch.constants_read();
        let (adj_row_sums, adj_sparse) = if reads.adjacency {
            check_len("adj_norm", nodes * nodes, constants.adj_norm.len())?;
            check_finite("adj_norm", &constants.adj_norm)?;
            let row_sums = constants
                .adj_norm
                .chunks_exact(nodes)
                .map(|row| row.iter().copied().sum())
                .collect();
            let sparse = SparseAdjacency::if_sparse(&constants.adj_norm, nodes);
            (row_sums, sparse)
        } else {
            (Vec::new(), None)
        };
        let (node_detectors, word_cosines) = if reads.node_detectors {
            check_len("node_detectors", nodes, constants.node_detectors.len())?;
            if let Some(index) = constants
                .node_detectors
                .iter()
                .position(|d| d.is_some_and(|d| d >= dims.scores_len))
            {
                return Err(ModelError::DetectorOutOfRange {
                    node: index,
                    scores_len: dims.scores_len,
                });
            }
            (
                constants.node_detectors,
                target_graph::word_cosines(&constants.node_words, nodes),
            )
        } else {
            (Vec::new(), Vec::new())
        };

        let joint = Dense::declare(
            &mut layout,
            "joint",
            (2 * embed + branch.joint_width(), sizes.joint_hidden),
            relu,
            ParamInit::HeUniform,
        );
        let policy = Dense::declare(
            &mut layout,
            "policy",
            (sizes.joint_hidden, dims.num_actions),
            Activation::Identity,
            ParamInit::XavierUniform {
                gain: POLICY_INIT_GAIN,
            },
        );
        let value = Dense::declare(
            &mut layout,
            "value",
            (sizes.joint_hidden, 1),
            Activation::Identity,
            ParamInit::XavierUniform { gain: 1.0 },
        );
        Ok(Self {
            kind,
            dims,
            sizes,
            layout,
            visual,
            semantic,
            branch,
            joint,
            policy,
            value,
            node_words: constants.node_words,
            adj_sparse,
            adj_norm: constants.adj_norm,
            adj_row_sums,
            node_detectors,
            word_cosines,
            threads: 1,
        })
    }

    /// Lets large GEMMs use `threads` rayon workers (1 = always sequential).
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// The network kind.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// Input/output dimensions.
    pub fn dims(&self) -> &ModelDims {
        &self.dims
    }

    /// Hidden widths.
    pub fn sizes(&self) -> &ModelSizes {
        &self.sizes
    }

    /// Whether forward passes through a workspace under one weights generation
    /// ([`Workspace::set_weights_generation`]) reuse work computed from the weights
    /// alone (the GCN's node word embedding and node term) instead of recomputing it.
    pub fn reuses_weights_work(&self) -> bool {
        self.branch.reuses_weights_work()
    }

    /// The parameter layout.
    pub fn layout(&self) -> &ParamLayout {
        &self.layout
    }

    /// A freshly initialised parameter buffer (see [`ParamLayout::initialise`]).
    pub fn initial_params(&self, seed: u64) -> Vec<T> {
        self.layout.initialise(seed)
    }
}

/// Gain of the policy head's Xavier init: starts the policy within ~1% of uniform
/// (the usual A3C practice of a near-zero policy initialisation).
const POLICY_INIT_GAIN: f64 = 0.01;

impl<T: Real> Model<T> {
    /// Width of the joint layer's input: [visual, semantic] and the branch's block
    /// ([visual, semantic, scores] or [visual, semantic, graph]).
    fn joint_width(&self) -> usize {
        2 * self.sizes.embed + self.branch.joint_width()
    }
}

/// Every activation of a forward pass and every intermediate gradient of a backward
/// pass, kept between calls so that repeated calls allocate nothing. Buffers grow to
/// the largest batch seen and never shrink their capacity.
#[derive(Clone, Debug, Default)]
pub struct Workspace<T> {
    /// Batch of the last successful forward.
    forward_batch: Option<usize>,
    /// The weights generation the caller vouches for ([`Workspace::set_weights_generation`]).
    weights_generation: Option<u64>,
    /// [B, D]
    target_words: Vec<T>,
    /// [B, 2E or 3E]: visual | semantic | graph embeddings.
    joint_in: Vec<T>,
    /// [B, H]
    hidden: Vec<T>,
    /// Empty: heads have identity activations, so their outputs are not needed for
    /// masking and the backward pass is given this zero-row view instead.
    logits_unused: Vec<T>,
    /// [B, |A|]
    d_logits: Vec<T>,
    /// [B]
    d_values: Vec<T>,
    /// [B, H]
    d_hidden: Vec<T>,
    /// [B, 2E or 3E]
    d_joint: Vec<T>,
    /// The branch's activations and gradients.
    branch: BranchWork,
}

/// Names one set of parameter values: the caller's generation plus the slice it was
/// given, so that another parameter buffer never matches (a model of other sizes is
/// caught by [`Workspace::prepare`]; one workspace serves one model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct WeightsKey {
    generation: u64,
    address: usize,
    len: usize,
}

impl<T: Real> Workspace<T> {
    /// An empty workspace; buffers are sized by the first forward.
    pub fn new() -> Self {
        Self::default()
    }

    /// The caller's promise that every forward pass through this workspace given the
    /// same parameter slice and the same `Some(generation)` reads the same values: the
    /// GCN then computes its batch-independent work (the node word embedding and
    /// `Â Xw W_bottom`, [`flops_per_call`]) once per generation instead of once per
    /// call. An actor's rollout (weights borrowed for the whole rollout) and an
    /// evaluation (weights fixed) can promise it; `None` (the default) recomputes it in
    /// every call, as an update loop whose weights change in place must.
    pub fn set_weights_generation(&mut self, generation: Option<u64>) {
        self.weights_generation = generation;
    }

    /// The key of `params` under the caller's promise, if it made one.
    fn weights_key<P>(&self, params: &[P]) -> Option<WeightsKey> {
        self.weights_generation.map(|generation| WeightsKey {
            generation,
            address: params.as_ptr() as usize,
            len: params.len(),
        })
    }

    /// Sizes every buffer for `batch` samples of `model`.
    fn prepare(&mut self, model: &Model<T>, batch: usize) {
        let zero = T::default();
        let dims = &model.dims;
        let sizes = &model.sizes;
        let width = model.joint_width();
        self.forward_batch = None;
        let resize = |buffer: &mut Vec<T>, len: usize| buffer.resize(len, zero);
        resize(&mut self.target_words, batch * dims.word_dim);
        resize(&mut self.joint_in, batch * width);
        resize(&mut self.hidden, batch * sizes.joint_hidden);
        resize(&mut self.d_logits, batch * dims.num_actions);
        resize(&mut self.d_values, batch);
        resize(&mut self.d_hidden, batch * sizes.joint_hidden);
        resize(&mut self.d_joint, batch * width);
        model.branch.prepare(model, &mut self.branch, batch);
    }
}

/// A policy the evaluator and actors can run: a network, or the random baseline.
#[derive(Clone, Debug)]
pub enum Policy<T> {
    /// Uniform over actions: zero logits and zero values, no parameters.
    Random {
        /// |A|.
        num_actions: usize,
        /// The empty layout (zero parameters).
        layout: ParamLayout,
    },
    /// An A3C or GCN network (boxed: a model is much larger than the random variant).
    Network(Box<Model<T>>),
}

impl<T: Real> Policy<T> {
    /// The random baseline over `num_actions` actions.
    pub fn random(num_actions: usize) -> Self {
        Policy::Random {
            num_actions,
            layout: ParamLayout::new("random"),
        }
    }

    /// A network policy.
    pub fn network(model: Model<T>) -> Self {
        Policy::Network(Box::new(model))
    }

    /// The parameter layout (empty for the random policy).
    pub fn layout(&self) -> &ParamLayout {
        match self {
            Policy::Random { layout, .. } => layout,
            Policy::Network(model) => model.layout(),
        }
    }

    /// |A|.
    pub fn num_actions(&self) -> usize {
        match self {
            Policy::Random { num_actions, .. } => *num_actions,
            Policy::Network(model) => model.dims().num_actions,
        }
    }

    /// Batched forward pass (see [`Model::forward`]); the random policy writes zero
    /// logits (a uniform softmax) and zero values.
    pub fn forward(
        &self,
        params: &[T],
        workspace: &mut Workspace<T>,
        inputs: ModelInputs<'_, T>,
        outputs: ModelOutputs<'_, T>,
    ) -> Result<(), ModelError> {
        match self {
            Policy::Network(model) => model.forward(params, workspace, inputs, outputs),
            Policy::Random {
                num_actions,
                layout,
            } => {
                layout.check_len(params.len())?;
                if inputs.batch == 0 {
                    return Err(ModelError::EmptyBatch);
                }
                check_len(
                    "outputs.logits",
                    inputs.batch * num_actions,
                    outputs.logits.len(),
                )?;
                check_len("outputs.values", inputs.batch, outputs.values.len())?;
                outputs.logits.fill(T::default());
                outputs.values.fill(T::default());
                Ok(())
            }
        }
    }
}

/// The branch `kind` adds to the trunk, declared alone, for its widths and costs
/// (the element type does not change them).
fn declared_branch(kind: ModelKind, dims: &ModelDims, sizes: &ModelSizes) -> Box<dyn Branch<f32>> {
    kind.branch::<f32>()(&mut ParamLayout::new(kind.slug()), dims, sizes)
}

/// FLOPs (2 per multiply-add, GEMMs only) per frame of a forward pass and of the
/// matching backward pass, counting the work that scales with the batch size.
///
/// The graph branches also do work once per call, shared by the whole batch (the node
/// word embedding, and the GCN's `Â Xw W_bottom`): see [`flops_per_call`].
pub fn flops_per_frame(kind: ModelKind, dims: &ModelDims, sizes: &ModelSizes) -> (u64, u64) {
    let fc = |inputs: usize, outputs: usize| 2 * (inputs * outputs) as u64;
    let (embed, hidden, actions) = (sizes.embed, sizes.joint_hidden, dims.num_actions);
    let branch = declared_branch(kind, dims, sizes);
    let width = 2 * embed + branch.joint_width();
    // Layers whose input is data have no input gradient: backward = 1x forward;
    // the others: weight gradient + input gradient = 2x forward.
    let data_fed = fc(dims.visual_len, embed) + fc(dims.word_dim, embed);
    let inner = fc(width, hidden) + fc(hidden, actions) + fc(hidden, 1);
    let (branch_forward, branch_backward) = branch.flops_per_frame(dims);
    (
        data_fed + inner + branch_forward,
        data_fed + 2 * inner + branch_backward,
    )
}

/// FLOPs (2 per multiply-add) done once per forward / backward call whatever the batch
/// size: the graph branches' node word embedding and the GCN's node term
/// `Â (Xw W_bottom)`. Zero for the A3C kinds.
pub fn flops_per_call(kind: ModelKind, dims: &ModelDims, sizes: &ModelSizes) -> (u64, u64) {
    declared_branch(kind, dims, sizes).flops_per_call(dims)
}
