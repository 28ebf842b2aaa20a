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

mod backward;
mod forward;
mod kind;
mod reuse;
pub mod target_graph;

pub use kind::{ModelInfo, ModelKind, NodeUpdate, UnknownModel};
pub use reuse::{ActingWeights, RolloutActivations};
pub use target_graph::AdjacencyProducts;

use target_graph::{TargetGraphBranch, TargetGraphWork};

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

/// The graph branch's layers (GCN model only).
#[derive(Clone, Debug, PartialEq)]
struct GraphBranch {
    /// FC_s: scores [C] -> E, ReLU.
    scores: Dense,
    /// FC_w: node word vector [D] -> E, ReLU.
    node_word: Dense,
    /// GCN layer 1: [2E] -> G, ReLU.
    gcn1: GraphInputConv,
    /// GCN layer 2: G -> G, ReLU.
    gcn2: GraphConv,
    /// GCN layer 3: G -> 1, linear (see the module doc).
    gcn3: GraphConv,
    /// FC: [N] -> E, ReLU.
    graph: Dense,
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
    graph_branch: Option<GraphBranch>,
    /// A3C-scores only: `FC(scores [C] -> E)` into the joint input's third block.
    scores_branch: Option<Dense>,
    /// TC-GCN only: the target-conditioned graph branch.
    target_graph: Option<TargetGraphBranch>,
    joint: Dense,
    policy: Dense,
    value: Dense,
    /// [N, D]
    node_words: Vec<T>,
    /// [N, N]
    adj_norm: Vec<T>,
    /// `adj_norm` by rows when it is sparse (TC-GCN's products over the edges only).
    adj_sparse: Option<target_graph::SparseAdjacency<T>>,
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
        if kind == ModelKind::Gcn && sizes.gcn_hidden == 0 {
            return Err(ModelError::ZeroDimension { name: "gcn_hidden" });
        }
        if kind.target_graph().is_some() && sizes.node_hidden == 0 {
            return Err(ModelError::ZeroDimension {
                name: "node_hidden",
            });
        }
        let (nodes, embed) = (dims.num_nodes, sizes.embed);
        check_len(
            "node_words",
            nodes * dims.word_dim,
            constants.node_words.len(),
        )?;
        check_finite("node_words", &constants.node_words)?;
        let adj_row_sums = match kind {
            ModelKind::A3c | ModelKind::A3cBlind | ModelKind::A3cScores => Vec::new(),
            ModelKind::Gcn | ModelKind::TcGcn | ModelKind::TcGcnSelf => {
                check_len("adj_norm", nodes * nodes, constants.adj_norm.len())?;
                check_finite("adj_norm", &constants.adj_norm)?;
                constants
                    .adj_norm
                    .chunks_exact(nodes)
                    .map(|row| row.iter().copied().sum())
                    .collect()
            }
        };

        let (node_detectors, word_cosines) = if kind.target_graph().is_some() {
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
        let graph_branch = (kind == ModelKind::Gcn).then(|| {
            let hidden = sizes.gcn_hidden;
            GraphBranch {
                scores: Dense::declare(
                    &mut layout,
                    "scores",
                    (dims.scores_len, embed),
                    relu,
                    ParamInit::HeUniform,
                ),
                node_word: Dense::declare(
                    &mut layout,
                    "node_word",
                    (dims.word_dim, embed),
                    relu,
                    ParamInit::HeUniform,
                ),
                gcn1: GraphInputConv::declare(&mut layout, "gcn1", embed, hidden),
                gcn2: GraphConv::declare(
                    &mut layout,
                    "gcn2",
                    (hidden, hidden),
                    relu,
                    ParamInit::HeUniform,
                ),
                gcn3: GraphConv::declare(
                    &mut layout,
                    "gcn3",
                    (hidden, 1),
                    Activation::Identity,
                    ParamInit::XavierUniform { gain: 1.0 },
                ),
                graph: Dense::declare(
                    &mut layout,
                    "graph",
                    (nodes, embed),
                    relu,
                    ParamInit::HeUniform,
                ),
            }
        });
        let scores_branch = (kind == ModelKind::A3cScores).then(|| {
            Dense::declare(
                &mut layout,
                "scores",
                (dims.scores_len, embed),
                relu,
                ParamInit::HeUniform,
            )
        });
        let target_graph = kind
            .target_graph()
            .map(|update| TargetGraphBranch::declare(&mut layout, &dims, &sizes, update));
        let joint_in = joint_width(kind, &sizes);
        let joint = Dense::declare(
            &mut layout,
            "joint",
            (joint_in, sizes.joint_hidden),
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
            graph_branch,
            scores_branch,
            target_graph,
            joint,
            policy,
            value,
            node_words: constants.node_words,
            adj_sparse: target_graph::SparseAdjacency::if_sparse(
                &constants.adj_norm,
                dims.num_nodes,
            ),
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

/// Width of the joint layer's input: [visual, semantic], [visual, semantic, scores]
/// or [visual, semantic, graph].
fn joint_width(kind: ModelKind, sizes: &ModelSizes) -> usize {
    match kind {
        ModelKind::A3c | ModelKind::A3cBlind => 2 * sizes.embed,
        ModelKind::A3cScores | ModelKind::Gcn | ModelKind::TcGcn | ModelKind::TcGcnSelf => {
            3 * sizes.embed
        }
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
    /// Which weights `node_embed`, `node_proj` and `node_term` hold the GCN's
    /// batch-independent work for; `None`: nothing reusable.
    weights_work_of: Option<WeightsKey>,
    /// [B, D]
    target_words: Vec<T>,
    /// [B, 2E or 3E]: visual | semantic | graph embeddings.
    joint_in: Vec<T>,
    /// [B, H]
    hidden: Vec<T>,
    /// [B, E]
    score_embed: Vec<T>,
    /// [N, E]
    node_embed: Vec<T>,
    /// [B, G]
    score_proj: Vec<T>,
    /// [N, G]
    node_proj: Vec<T>,
    /// [N, G]
    node_term: Vec<T>,
    /// [N, B, G]
    h1: Vec<T>,
    /// [N, B, G]
    product: Vec<T>,
    /// [N, B, G]
    h2: Vec<T>,
    /// [N, B]
    product3: Vec<T>,
    /// [N, B]: the GCN's output z.
    node_scores: Vec<T>,
    /// [B, N]: z transposed, the input of FC(N -> E).
    graph_in: Vec<T>,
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
    /// [B, N]
    d_graph_in: Vec<T>,
    /// [N, B]
    d_node_scores: Vec<T>,
    /// [N, B, G]
    d_h2: Vec<T>,
    /// [N, B, G]
    d_h1: Vec<T>,
    /// [B, E]
    d_score_embed: Vec<T>,
    /// [N, E]
    d_node_embed: Vec<T>,
    /// TC-GCN's graph branch.
    target_graph: TargetGraphWork<T>,
}

/// Names one set of parameter values: the caller's generation plus the slice it was
/// given, so that another parameter buffer never matches (a model of other sizes is
/// caught by [`Workspace::prepare`]; one workspace serves one model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct WeightsKey {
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
        let width = joint_width(model.kind, sizes);
        let (nodes, embed, hidden) = (dims.num_nodes, sizes.embed, sizes.gcn_hidden);
        self.forward_batch = None;
        if self.node_embed.len() != nodes * embed || self.node_term.len() != nodes * hidden {
            self.weights_work_of = None;
        }
        let resize = |buffer: &mut Vec<T>, len: usize| buffer.resize(len, zero);
        resize(&mut self.target_words, batch * dims.word_dim);
        resize(&mut self.joint_in, batch * width);
        resize(&mut self.hidden, batch * sizes.joint_hidden);
        resize(&mut self.d_logits, batch * dims.num_actions);
        resize(&mut self.d_values, batch);
        resize(&mut self.d_hidden, batch * sizes.joint_hidden);
        resize(&mut self.d_joint, batch * width);
        if model.kind == ModelKind::Gcn {
            resize(&mut self.score_embed, batch * embed);
            resize(&mut self.node_embed, nodes * embed);
            resize(&mut self.score_proj, batch * hidden);
            resize(&mut self.node_proj, nodes * hidden);
            resize(&mut self.node_term, nodes * hidden);
            for buffer in [
                &mut self.h1,
                &mut self.product,
                &mut self.h2,
                &mut self.d_h1,
                &mut self.d_h2,
            ] {
                resize(buffer, nodes * batch * hidden);
            }
            for buffer in [
                &mut self.product3,
                &mut self.node_scores,
                &mut self.graph_in,
                &mut self.d_graph_in,
                &mut self.d_node_scores,
            ] {
                resize(buffer, nodes * batch);
            }
            resize(&mut self.d_score_embed, batch * embed);
            resize(&mut self.d_node_embed, nodes * embed);
        }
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

/// FLOPs (2 per multiply-add, GEMMs only) per frame of a forward pass and of the
/// matching backward pass, counting the work that scales with the batch size.
///
/// The GCN also does work once per call, shared by the whole batch (the node word
/// embedding and `Â Xw W_bottom`): see [`flops_per_call`].
pub fn flops_per_frame(kind: ModelKind, dims: &ModelDims, sizes: &ModelSizes) -> (u64, u64) {
    let fc = |inputs: usize, outputs: usize| 2 * (inputs * outputs) as u64;
    let (embed, hidden, actions) = (sizes.embed, sizes.joint_hidden, dims.num_actions);
    let width = joint_width(kind, sizes);
    // Layers whose input is data have no input gradient: backward = 1x forward;
    // the others: weight gradient + input gradient = 2x forward.
    let data_fed = fc(dims.visual_len, embed) + fc(dims.word_dim, embed);
    let inner = fc(width, hidden) + fc(hidden, actions) + fc(hidden, 1);
    let (mut forward, mut backward) = (data_fed + inner, data_fed + 2 * inner);
    if kind == ModelKind::A3cScores {
        let scores = fc(dims.scores_len, embed);
        forward += scores;
        backward += scores;
    }
    if let Some(update) = kind.target_graph() {
        let (nodes, g) = (dims.num_nodes, sizes.node_hidden);
        let word = target_graph::word_embed_width(g);
        let propagate = fc(nodes * nodes, g);
        // X W, and X W_self beside it when the node's own features have their path.
        let products = match update {
            NodeUpdate::Mixed => 1,
            NodeUpdate::SelfAndNeighbours => 2,
        };
        let layer1 = products * fc(nodes * (target_graph::NODE_EVIDENCE + word), g) + propagate;
        let layers = 2 * (products * fc(nodes * (g + 2), g) + propagate);
        // The query, the attention logits and pooling (2 N G), the readout.
        let readout = fc(g, g) + 2 * fc(nodes, g) + fc(3 * g, embed);
        forward += layer1 + layers + readout;
        backward += 2 * (layer1 + layers + readout);
    }
    if kind == ModelKind::Gcn {
        let (nodes, gcn) = (dims.num_nodes, sizes.gcn_hidden);
        let scores = fc(dims.scores_len, embed);
        // Layer 1 per sample: P = s W_top; the sum a P + Q (not a GEMM) is not counted.
        let layer1 = fc(embed, gcn);
        let layer2 = fc(nodes * gcn, gcn) + fc(nodes * nodes, gcn);
        let layer3 = fc(nodes * gcn, 1) + fc(nodes * nodes, 1);
        let graph_fc = fc(nodes, embed);
        forward += scores + layer1 + layer2 + layer3 + graph_fc;
        // Layer 1 backward: dP = a^T dZ (N G), dW_top (E G), ds (E G).
        let layer1_backward = fc(nodes, gcn) + 2 * layer1;
        backward += scores + layer1_backward + 2 * (layer2 + layer3 + graph_fc);
    }
    (forward, backward)
}

/// FLOPs (2 per multiply-add) done once per forward / backward call whatever the batch
/// size: the GCN's node word embedding and node term `Â (Xw W_bottom)`. Zero for the
/// A3C kinds.
pub fn flops_per_call(kind: ModelKind, dims: &ModelDims, sizes: &ModelSizes) -> (u64, u64) {
    if kind.target_graph().is_some() {
        let word = target_graph::word_embed_width(sizes.node_hidden);
        let node_word = 2 * (dims.num_nodes * dims.word_dim * word) as u64;
        return (node_word, node_word);
    }
    if kind != ModelKind::Gcn {
        return (0, 0);
    }
    let (nodes, embed, gcn) = (dims.num_nodes, sizes.embed, sizes.gcn_hidden);
    let node_word = 2 * (nodes * dims.word_dim * embed) as u64;
    let node_proj = 2 * (nodes * embed * gcn) as u64;
    let node_term = 2 * (nodes * nodes * gcn) as u64;
    (
        node_word + node_proj + node_term,
        node_word + node_term + 2 * node_proj,
    )
}
