//! The registry of model variants: [`ModelKind`], what each one is and reads, and the
//! branch it adds to the A3C trunk (`ModelKind::branch`, the one place that maps a
//! kind to code), all declared by one `registry!` entry per model.

use serde::{Deserialize, Serialize};

use super::branch::DeclareBranch;
use super::gcn::GcnBranch;
use super::no_branch::NoBranch;
use super::scores::ScoresBranch;
use super::target_graph::TargetGraphBranch;
use crate::scalar::Real;

/// Declares [`ModelKind`] from the registry's entries, one per model in table order:
/// the variant (with its doc), its [`ModelInfo`] row and the branch it adds to the A3C
/// trunk. Generates the enum, [`ModelKind::ALL`], [`ModelKind::info`] and
/// `ModelKind::branch`, so a model is registered by one entry.
macro_rules! registry {
    ($($(#[doc = $doc:literal])* $variant:ident => $info:expr, $branch:expr;)*) => {
        /// Which network.
        ///
        /// This enum is the registry of model variants: every property that the
        /// trainer, evaluation, tables, plots and `model-info` need of a variant (its
        /// names, which inputs it reads) is a method here, and `ModelKind::branch`
        /// says which branch it adds to the A3C trunk. A new variant is its branch's
        /// file and one entry of the `registry!` table (docs/MODEL.md, "Adding a
        /// model").
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum ModelKind {
            $($(#[doc = $doc])* $variant,)*
        }

        impl ModelKind {
            /// Every kind, in table order.
            pub const ALL: [ModelKind; [$(ModelKind::$variant),*].len()] =
                [$(ModelKind::$variant),*];

            /// The registry row of this kind.
            pub const fn info(self) -> ModelInfo {
                match self {
                    $(ModelKind::$variant => $info,)*
                }
            }

            /// The branch this kind adds to the A3C trunk beside the visual and
            /// semantic embeddings: the only place that maps a kind to the code it runs.
            pub(super) fn branch<T: Real>(self) -> DeclareBranch<T> {
                match self {
                    $(ModelKind::$variant => $branch,)*
                }
            }
        }
    };
}

// The registry: one entry per model, `Variant => ModelInfo row, branch;`.
registry! {
    /// The A3C baseline without the graph *(paper §3.2)*.
    A3c => ModelInfo {
        slug: "a3c",
        label: "A3C",
        description: "A3C",
        uses_scores: false,
        uses_graph: false,
        knows_target: true,
        node_order_free: true,
        target_graph: None,
    }, NoBranch::declare;

    /// Control: A3C with the target's word vector zeroed (what knowing the target buys).
    A3cBlind => ModelInfo {
        slug: "a3c-blind",
        label: "A3C-blind",
        description: "A3C-blind (no target word)",
        uses_scores: false,
        uses_graph: false,
        knows_target: false,
        node_order_free: true,
        target_graph: None,
    }, NoBranch::declare;

    /// Control: A3C plus the detector scores through `FC(C -> E)` into the joint layer,
    /// no graph (the GCN's extra input without the graph).
    A3cScores => ModelInfo {
        slug: "a3c-scores",
        label: "A3C-scores",
        description: "A3C-scores (detector input, no graph)",
        uses_scores: true,
        uses_graph: false,
        knows_target: true,
        node_order_free: true,
        target_graph: None,
    }, ScoresBranch::declare;

    /// A3C plus the GCN over the knowledge graph *(paper §4)*.
    Gcn => ModelInfo {
        slug: "gcn",
        label: "GCN",
        description: "GCN (scene priors)",
        uses_scores: true,
        uses_graph: true,
        knows_target: true,
        node_order_free: false,
        target_graph: None,
    }, GcnBranch::declare;

    /// A3C plus a target-conditioned, permutation-equivariant graph branch: per-node
    /// detector evidence and the target flag in every node ([`target_graph`]).
    TcGcn => ModelInfo {
        slug: "tc-gcn",
        label: "TC-GCN",
        description: "TC-GCN (target-conditioned graph)",
        uses_scores: true,
        uses_graph: true,
        knows_target: true,
        node_order_free: true,
        target_graph: Some(NodeUpdate::Mixed),
    }, |layout, dims, sizes| TargetGraphBranch::declare(layout, dims, sizes, NodeUpdate::Mixed);

    /// TC-GCN whose layers keep each node's own features on a path of their own,
    /// `Â (X W) + X W_self`, so that a neighbour's evidence cannot pass for the node's
    /// ([`NodeUpdate::SelfAndNeighbours`]).
    TcGcnSelf => ModelInfo {
        slug: "tc-gcn-self",
        label: "TC-GCN-self",
        description: "TC-GCN-self (own evidence on its own path)",
        uses_scores: true,
        uses_graph: true,
        knows_target: true,
        node_order_free: true,
        target_graph: Some(NodeUpdate::SelfAndNeighbours),
    }, |layout, dims, sizes| {
        TargetGraphBranch::declare(layout, dims, sizes, NodeUpdate::SelfAndNeighbours)
    };
}

/// How a layer of the target-conditioned graph branch combines a node's own features
/// with its neighbours'.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NodeUpdate {
    /// `Â (X W)`: through Â's self-loop only, so a node's own evidence is averaged with
    /// its neighbours' (weight `1 / (d + 1)` for a node of degree `d`).
    Mixed,
    /// `Â (X W) + X W_self`: the node's own features through a weight of their own,
    /// its neighbours' through Â (GraphSAGE's separation, Hamilton et al. 2017).
    SelfAndNeighbours,
}

/// What a model variant is and reads: one row of the registry ([`ModelKind::info`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModelInfo {
    /// Lower-case command-line and file name (`a3c`, `gcn`), also the parameter
    /// layout's kind tag.
    pub slug: &'static str,
    /// The method's name in tables and reports (`A3C`, `GCN`).
    pub label: &'static str,
    /// A figure legend's longer name (`GCN (scene priors)`).
    pub description: &'static str,
    /// Whether the network reads the detector scores.
    pub uses_scores: bool,
    /// Whether the network reads the knowledge graph (so graph ablations and graph
    /// files apply to it).
    pub uses_graph: bool,
    /// Whether the network is told the target (everything but the blind control).
    pub knows_target: bool,
    /// Whether relabelling the graph's nodes (the word table, the graph, the detector
    /// map and the targets together) leaves its outputs unchanged: no parameter
    /// belongs to a node index (false for the GCN, whose readout reads `z` by node).
    pub node_order_free: bool,
    /// The target-conditioned graph branch's node update, for the kinds that have that
    /// branch (and so a `--graph identity` control that reports and scripts name
    /// `<label> identity` and `<slug>-identity`).
    pub target_graph: Option<NodeUpdate>,
}

impl ModelKind {
    /// Lower-case name (`a3c`, `a3c-blind`, `a3c-scores`, `gcn`), also the layout's
    /// kind tag.
    pub fn slug(self) -> &'static str {
        self.info().slug
    }

    /// The method's name in tables and reports (`A3C`, `A3C-blind`, `GCN`).
    pub fn label(self) -> &'static str {
        self.info().label
    }

    /// A figure legend's longer name.
    pub fn description(self) -> &'static str {
        self.info().description
    }

    /// Parses [`ModelKind::slug`].
    pub fn parse(text: &str) -> Option<Self> {
        ModelKind::ALL.into_iter().find(|kind| kind.slug() == text)
    }

    /// The kind whose [`ModelKind::label`] is `label`, ignoring ASCII case.
    pub fn from_label(label: &str) -> Option<Self> {
        ModelKind::ALL
            .into_iter()
            .find(|kind| kind.label().eq_ignore_ascii_case(label.trim()))
    }

    /// Whether the network reads the detector scores.
    pub fn uses_scores(self) -> bool {
        self.info().uses_scores
    }

    /// Whether the network reads the knowledge graph.
    pub fn uses_graph(self) -> bool {
        self.info().uses_graph
    }

    /// Whether the network is told the target.
    pub fn knows_target(self) -> bool {
        self.info().knows_target
    }

    /// Whether relabelling the graph's nodes leaves the outputs unchanged.
    pub fn node_order_free(self) -> bool {
        self.info().node_order_free
    }

    /// The node update of the kind's target-conditioned graph branch, if it has one.
    pub fn target_graph(self) -> Option<NodeUpdate> {
        self.info().target_graph
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.slug())
    }
}

/// A model name that is no [`ModelKind::slug`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown model `{given}` (expected one of: {expected})")]
pub struct UnknownModel {
    /// What was given.
    pub given: String,
    /// The slugs, comma-separated.
    pub expected: String,
}

impl std::str::FromStr for ModelKind {
    type Err = UnknownModel;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        ModelKind::parse(text).ok_or_else(|| UnknownModel {
            given: text.to_string(),
            expected: ModelKind::ALL.map(ModelKind::slug).join(", "),
        })
    }
}
