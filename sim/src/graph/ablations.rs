//! The graph ablations of the paper's Table 3: dropped nodes, dropped edges, a
//! random graph of the same density, and the [`GraphVariant`] that names them.

use super::*;

impl KnowledgeGraph {
    /// Ablation: the chosen `round(fraction * 53)` nodes lose all their edges. They
    /// stay in the graph (|V| stays 53) so the model's input size is unchanged; the
    /// GCN still sees their word vectors but no neighbour reaches them. Seeded.
    pub fn drop_nodes(&self, fraction: f32, seed: u64) -> Result<KnowledgeGraph, GraphError> {
        let count = fraction_of(fraction, NUM_CATEGORIES)?;
        let mut nodes: Vec<usize> = (0..NUM_CATEGORIES).collect();
        nodes.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let mut graph = self.clone();
        for &i in &nodes[..count] {
            for j in 0..NUM_CATEGORIES {
                graph.set(i, j, false);
            }
        }
        Ok(graph)
    }

    /// Ablation: removes `round(fraction * |E|)` edges chosen uniformly. Seeded.
    pub fn drop_edges(&self, fraction: f32, seed: u64) -> Result<KnowledgeGraph, GraphError> {
        let mut edges = self.edges();
        let count = fraction_of(fraction, edges.len())?;
        edges.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let mut graph = self.clone();
        for &(a, b) in &edges[..count] {
            graph.remove_edge(a, b);
        }
        Ok(graph)
    }

    /// Ablation: a uniformly random graph with the same number of edges (so the
    /// same density), G(n, m). Seeded.
    pub fn random_like(&self, seed: u64) -> KnowledgeGraph {
        let mut pairs: Vec<(usize, usize)> = (0..NUM_CATEGORIES)
            .flat_map(|i| (i + 1..NUM_CATEGORIES).map(move |j| (i, j)))
            .collect();
        pairs.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let mut graph = KnowledgeGraph::empty();
        for &(i, j) in &pairs[..self.num_edges()] {
            graph.set(i, j, true);
        }
        graph
    }
}

/// `round(fraction * total)`, for a fraction in [0, 1].
pub(super) fn fraction_of(fraction: f32, total: usize) -> Result<usize, GraphError> {
    if !(0.0..=1.0).contains(&fraction) {
        return Err(GraphError::BadFraction { fraction });
    }
    Ok(((fraction as f64 * total as f64).round() as usize).min(total))
}

/// Which graph a model trains with *(paper, Table 3)*. Text form (also its serde
/// form, so configs name it): `mined`, `drop-nodes:0.4`, `drop-edges:0.2`, `full`,
/// `random`, `random:SEED` or `identity`.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum GraphVariant {
    /// The mined graph as is.
    Mined,
    /// The mined graph with this fraction of nodes isolated (seed [`ABLATION_SEED`]).
    DropNodes(f32),
    /// The mined graph with this fraction of edges removed (seed [`ABLATION_SEED`]).
    DropEdges(f32),
    /// Every pair connected.
    FullyConnected,
    /// A uniformly random graph with the mined graph's edge count.
    Random { seed: u64 },
    /// No edges: after normalisation Â = I, so each node sees only its own evidence
    /// (the control for what a graph model gains without any prior).
    Identity,
}

impl GraphVariant {
    /// The graph this variant makes from the mined graph `base`.
    pub fn apply(&self, base: &KnowledgeGraph) -> Result<KnowledgeGraph, GraphError> {
        match *self {
            GraphVariant::Mined => Ok(base.clone()),
            GraphVariant::DropNodes(fraction) => base.drop_nodes(fraction, ABLATION_SEED),
            GraphVariant::DropEdges(fraction) => base.drop_edges(fraction, ABLATION_SEED),
            GraphVariant::FullyConnected => Ok(KnowledgeGraph::fully_connected()),
            GraphVariant::Random { seed } => Ok(base.random_like(seed)),
            GraphVariant::Identity => Ok(KnowledgeGraph::empty()),
        }
    }
}

impl std::fmt::Display for GraphVariant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GraphVariant::Mined => f.write_str("mined"),
            GraphVariant::DropNodes(fraction) => write!(f, "drop-nodes:{fraction}"),
            GraphVariant::DropEdges(fraction) => write!(f, "drop-edges:{fraction}"),
            GraphVariant::FullyConnected => f.write_str("full"),
            GraphVariant::Random { seed } => write!(f, "random:{seed}"),
            GraphVariant::Identity => f.write_str("identity"),
        }
    }
}

impl std::str::FromStr for GraphVariant {
    type Err = GraphError;

    fn from_str(text: &str) -> Result<GraphVariant, GraphError> {
        let bad = |reason: &str| GraphError::BadVariant {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let (kind, argument) = match text.trim().split_once(':') {
            Some((kind, argument)) => (kind, Some(argument.trim())),
            None => (text.trim(), None),
        };
        let fraction = |argument: Option<&str>| {
            let value: f32 = argument
                .ok_or_else(|| bad("needs a fraction, e.g. drop-nodes:0.4"))?
                .parse()
                .map_err(|_| bad("the fraction is not a number"))?;
            if (0.0..=1.0).contains(&value) {
                Ok(value)
            } else {
                Err(bad("the fraction must be in [0, 1]"))
            }
        };
        let no_argument = |variant: GraphVariant| match argument {
            None => Ok(variant),
            Some(_) => Err(bad("takes no argument")),
        };
        match kind.to_lowercase().as_str() {
            "mined" => no_argument(GraphVariant::Mined),
            "full" | "fully-connected" => no_argument(GraphVariant::FullyConnected),
            "identity" | "none" => no_argument(GraphVariant::Identity),
            "drop-nodes" => Ok(GraphVariant::DropNodes(fraction(argument)?)),
            "drop-edges" => Ok(GraphVariant::DropEdges(fraction(argument)?)),
            "random" => match argument {
                None => Ok(GraphVariant::Random {
                    seed: DEFAULT_RANDOM_GRAPH_SEED,
                }),
                Some(seed) => Ok(GraphVariant::Random {
                    seed: seed
                        .parse()
                        .map_err(|_| bad("the seed is not an unsigned integer"))?,
                }),
            },
            _ => Err(bad(
                "expected mined, drop-nodes:F, drop-edges:F, full, random[:SEED] or identity",
            )),
        }
    }
}

impl TryFrom<String> for GraphVariant {
    type Error = GraphError;
    fn try_from(text: String) -> Result<GraphVariant, GraphError> {
        text.parse()
    }
}

impl From<GraphVariant> for String {
    fn from(variant: GraphVariant) -> String {
        variant.to_string()
    }
}
