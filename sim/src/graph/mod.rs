//! The knowledge graph over the 53 target categories (the paper's "scene priors").
//!
//! The paper mines Visual Genome: two categories are connected when a relationship
//! between them occurs more than three times. Visual Genome cannot be fetched here,
//! so the default graph is mined the same way from a prior corpus of generated
//! scenes that is disjoint from every train/val/test scene ([`KnowledgeGraph::mine`],
//! [`KnowledgeGraph::builtin`]); [`KnowledgeGraph::from_visual_genome`] builds it from
//! the real `relationships.json` when a user has it.
//!
//! Nodes are the categories in [`Class::categories`] order (node `i` is
//! `Class(i)`), edges are undirected and there are no self loops. The module also
//! gives the Kipf & Welling normalised adjacency the GCN multiplies by, the graph
//! ablations of the paper's Table 3 ([`GraphVariant`]), Graphviz output and JSON
//! save/load.

use crate::catalog::{Class, NUM_CATEGORIES};
use crate::scene::{Cell, Placement, Scene};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::de::{DeserializeSeed, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The paper's edge rule: a relationship must occur "more than three times", i.e.
/// an edge needs a count strictly greater than this.
pub const PAPER_THRESHOLD: u32 = 3;

/// Prior-corpus scenes per room type mined by [`KnowledgeGraph::builtin`] (all four
/// room types together, 800 scenes: the paper mines one graph for all categories).
/// Chosen with the `density_sweep` test in `sim/tests/integration/graph.rs`: with 200 scenes
/// per room the edge set is stable under a change of world seed (Jaccard ~0.84,
/// against ~0.75 at 100 per room and ~0.55 for 10-25 per room at the paper's
/// threshold 3), and generating plus mining it costs a few hundred milliseconds.
pub const BUILTIN_CORPUS_SCENES_PER_ROOM: usize = 200;

/// Edge threshold of [`KnowledgeGraph::builtin`]: a relation must occur more than
/// 40 times in the 800-scene corpus (in about 1 scene in 20). The paper's "more
/// than 3" is a count over Visual Genome's 108k sparsely annotated images; a
/// generated scene is far denser in relations, so the threshold is scaled with the
/// corpus to land in the 5-15% density band the project aims for: 156 of 1378
/// pairs (11.3%) with the default world seed.
pub const BUILTIN_THRESHOLD: u32 = 40;

/// Number of node pairs of the graph, n(n-1)/2 = 1378 for 53 nodes.
pub const NUM_NODE_PAIRS: usize = NUM_CATEGORIES * (NUM_CATEGORIES - 1) / 2;

/// Seed of the node/edge choice in [`GraphVariant::DropNodes`] and
/// [`GraphVariant::DropEdges`]: fixed so that every run (and every training seed)
/// of one ablation removes the same nodes or edges, like one ablated graph in the
/// paper's Table 3. Call [`KnowledgeGraph::drop_nodes`] directly for another choice.
pub const ABLATION_SEED: u64 = 0x5ce9e_0b1a7;

/// Seed of [`GraphVariant::Random`] when the text form names none (`random`).
pub const DEFAULT_RANDOM_GRAPH_SEED: u64 = 1;

/// Everything that can go wrong building, loading or transforming a graph.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    /// A file could not be read or written.
    #[error("cannot access graph file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A saved graph is not valid JSON of the expected shape.
    #[error("malformed knowledge-graph JSON in {origin}: {source}")]
    Json {
        origin: String,
        source: serde_json::Error,
    },
    /// A saved graph's node list is not the catalog's categories in node order
    /// (it was saved by a build with another catalog).
    #[error(
        "{origin}: node list does not match the catalog: {found} nodes, expected {expected}; first difference at position {position}"
    )]
    NodeMismatch {
        origin: String,
        position: usize,
        found: usize,
        expected: usize,
    },
    /// A name in a saved graph or a synonym table is no class at all.
    #[error("{origin}: unknown class name '{name}'")]
    UnknownClass { origin: String, name: String },
    /// An edge or synonym names a structural class, which is not a graph node.
    #[error("{class} is a structural class, not one of the 53 graph nodes")]
    NotACategory { class: Class },
    /// An edge from a node to itself (the graph has no self loops; the GCN adds them).
    #[error("self loop on {class}: the graph has no self loops")]
    SelfLoop { class: Class },
    /// An ablation fraction outside [0, 1] (or not a number).
    #[error("ablation fraction {fraction} is not in [0, 1]")]
    BadFraction { fraction: f32 },
    /// A graph-variant name that does not parse.
    #[error("unknown graph variant '{text}': {reason}")]
    BadVariant { text: String, reason: String },
    /// The Visual Genome file is not a JSON array of images with relationships
    /// (the message carries the JSON line and column and which field was wrong).
    #[error("malformed Visual Genome relationships file {path}: {source}")]
    VisualGenome {
        path: PathBuf,
        source: serde_json::Error,
    },
}

/// An undirected graph over the 53 categories without self loops.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "GraphFile", into = "GraphFile")]
pub struct KnowledgeGraph {
    /// [NUM_CATEGORIES, NUM_CATEGORIES] row-major, symmetric, false on the diagonal.
    adjacency: Vec<bool>,
}

/// The JSON form: node names in node order, then edges as name pairs.
#[derive(Serialize, Deserialize)]
struct GraphFile {
    nodes: Vec<String>,
    edges: Vec<[String; 2]>,
}

impl From<KnowledgeGraph> for GraphFile {
    fn from(graph: KnowledgeGraph) -> GraphFile {
        GraphFile {
            nodes: Class::categories().map(|c| c.name().to_string()).collect(),
            edges: graph
                .edges()
                .into_iter()
                .map(|(a, b)| [a.name().to_string(), b.name().to_string()])
                .collect(),
        }
    }
}

impl TryFrom<GraphFile> for KnowledgeGraph {
    type Error = GraphError;
    fn try_from(file: GraphFile) -> Result<KnowledgeGraph, GraphError> {
        KnowledgeGraph::from_file(file, "graph JSON")
    }
}

impl KnowledgeGraph {
    /// The graph with 53 nodes and no edge.
    pub fn empty() -> KnowledgeGraph {
        KnowledgeGraph {
            adjacency: vec![false; NUM_CATEGORIES * NUM_CATEGORIES],
        }
    }

    /// A graph with exactly these edges (duplicates and either order are fine).
    pub fn from_edges(
        edges: impl IntoIterator<Item = (Class, Class)>,
    ) -> Result<KnowledgeGraph, GraphError> {
        let mut graph = KnowledgeGraph::empty();
        for (a, b) in edges {
            graph.add_edge(a, b)?;
        }
        Ok(graph)
    }

    /// Every pair of nodes connected: n(n-1)/2 edges *(paper, Table 3 ablation)*.
    pub fn fully_connected() -> KnowledgeGraph {
        let mut adjacency = vec![true; NUM_CATEGORIES * NUM_CATEGORIES];
        for i in 0..NUM_CATEGORIES {
            adjacency[i * NUM_CATEGORIES + i] = false;
        }
        KnowledgeGraph { adjacency }
    }

    /// Connects `a` and `b`; returns whether the edge is new.
    pub fn add_edge(&mut self, a: Class, b: Class) -> Result<bool, GraphError> {
        for class in [a, b] {
            if !class.is_category() {
                return Err(GraphError::NotACategory { class });
            }
        }
        if a == b {
            return Err(GraphError::SelfLoop { class: a });
        }
        let new = !self.has_edge(a, b);
        self.set(a.index(), b.index(), true);
        Ok(new)
    }

    /// Disconnects `a` and `b`; returns whether there was an edge.
    pub fn remove_edge(&mut self, a: Class, b: Class) -> bool {
        let had = self.has_edge(a, b);
        if had {
            self.set(a.index(), b.index(), false);
        }
        had
    }

    fn set(&mut self, i: usize, j: usize, value: bool) {
        self.adjacency[i * NUM_CATEGORIES + j] = value;
        self.adjacency[j * NUM_CATEGORIES + i] = value;
    }

    /// |V| = 53, whatever the edges (dropped nodes keep their place).
    pub fn num_nodes(&self) -> usize {
        NUM_CATEGORIES
    }

    /// |E|, counting each undirected edge once.
    pub fn num_edges(&self) -> usize {
        self.adjacency.iter().filter(|e| **e).count() / 2
    }

    /// |E| / (n(n-1)/2): the fraction of node pairs that are connected.
    pub fn density(&self) -> f64 {
        self.num_edges() as f64 / NUM_NODE_PAIRS as f64
    }

    /// True when `a` and `b` are connected (false for structural classes and a == b).
    pub fn has_edge(&self, a: Class, b: Class) -> bool {
        a.is_category() && b.is_category() && self.adjacency[a.index() * NUM_CATEGORIES + b.index()]
    }

    /// The nodes connected to `class`, in node order (empty for a structural class).
    pub fn neighbours(&self, class: Class) -> Vec<Class> {
        Class::categories()
            .filter(|other| self.has_edge(class, *other))
            .collect()
    }

    /// Number of neighbours of `class`.
    pub fn degree(&self, class: Class) -> usize {
        self.neighbours(class).len()
    }

    /// Every edge once, as `(a, b)` with `a < b`, sorted.
    pub fn edges(&self) -> Vec<(Class, Class)> {
        let mut edges = Vec::new();
        for a in Class::categories() {
            for b in Class::categories().skip(a.index() + 1) {
                if self.has_edge(a, b) {
                    edges.push((a, b));
                }
            }
        }
        edges
    }

    /// Kipf & Welling's renormalised adjacency Â = D^-1/2 (A + I) D^-1/2, where D is
    /// the degree matrix of A + I *(paper, §4 cites Kipf & Welling 2017, eq. 2)*.
    /// An isolated node's row is its self loop alone, 1.0. [n, n] row-major.
    pub fn normalized_adjacency(&self) -> Vec<f32> {
        let n = NUM_CATEGORIES;
        let inverse_sqrt_degree: Vec<f32> = (0..n)
            .map(|i| {
                let degree = 1 + self.adjacency[i * n..(i + 1) * n]
                    .iter()
                    .filter(|e| **e)
                    .count();
                1.0 / (degree as f32).sqrt()
            })
            .collect();
        let mut adj_norm = vec![0.0f32; n * n];
        for i in 0..n {
            for j in 0..n {
                if i == j || self.adjacency[i * n + j] {
                    adj_norm[i * n + j] = inverse_sqrt_degree[i] * inverse_sqrt_degree[j];
                }
            }
        }
        adj_norm
    }

    /// Graphviz text (`dot -Tpng`): every node, every edge once; nodes in
    /// `highlight` (e.g. the novel categories) are filled.
    pub fn to_dot(&self, highlight: &[Class]) -> String {
        let mut dot = String::from("graph knowledge {\n  node [shape=ellipse, fontsize=10];\n");
        for class in Class::categories() {
            if highlight.contains(&class) {
                let _ = writeln!(dot, "  \"{class}\" [style=filled, fillcolor=\"#f4a582\"];");
            } else {
                let _ = writeln!(dot, "  \"{class}\";");
            }
        }
        for (a, b) in self.edges() {
            let _ = writeln!(dot, "  \"{a}\" -- \"{b}\";");
        }
        dot.push_str("}\n");
        dot
    }

    /// Pretty JSON: `{"nodes": [53 names in node order], "edges": [["Sink", "TableTop"], ..]}`.
    pub fn to_json(&self) -> String {
        // A struct of strings always serialises.
        serde_json::to_string_pretty(&GraphFile::from(self.clone())).unwrap_or_default()
    }

    /// Parses the JSON form; `origin` names the text in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<KnowledgeGraph, GraphError> {
        let file: GraphFile = serde_json::from_str(text).map_err(|source| GraphError::Json {
            origin: origin.to_string(),
            source,
        })?;
        KnowledgeGraph::from_file(file, origin)
    }

    /// Writes the JSON form to `path`.
    pub fn save_json(&self, path: &Path) -> Result<(), GraphError> {
        std::fs::write(path, self.to_json()).map_err(|source| GraphError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a graph saved by [`KnowledgeGraph::save_json`].
    pub fn load_json(path: &Path) -> Result<KnowledgeGraph, GraphError> {
        let text = std::fs::read_to_string(path).map_err(|source| GraphError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        KnowledgeGraph::from_json(&text, &path.display().to_string())
    }

    fn from_file(file: GraphFile, origin: &str) -> Result<KnowledgeGraph, GraphError> {
        let expected: Vec<&str> = Class::categories().map(Class::name).collect();
        if file.nodes.len() != expected.len()
            || file.nodes.iter().zip(&expected).any(|(f, e)| f != e)
        {
            let position = file
                .nodes
                .iter()
                .zip(&expected)
                .position(|(f, e)| f != e)
                .unwrap_or(file.nodes.len().min(expected.len()));
            return Err(GraphError::NodeMismatch {
                origin: origin.to_string(),
                position,
                found: file.nodes.len(),
                expected: expected.len(),
            });
        }
        let mut graph = KnowledgeGraph::empty();
        for [a, b] in &file.edges {
            let lookup = |name: &String| {
                Class::from_name(name).ok_or_else(|| GraphError::UnknownClass {
                    origin: origin.to_string(),
                    name: name.clone(),
                })
            };
            graph.add_edge(lookup(a)?, lookup(b)?)?;
        }
        Ok(graph)
    }
}

mod ablations;
mod mining;
mod visual_genome;

pub use ablations::*;
pub use mining::*;
pub use visual_genome::*;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_extra_synonym_names_a_category() {
        for (name, class_name) in EXTRA_SYNONYMS {
            let class = Class::from_name(class_name);
            assert!(
                class.is_some_and(Class::is_category),
                "synonym '{name}' -> '{class_name}' is not a category"
            );
        }
    }

    #[test]
    fn chebyshev_neighbourhood_includes_diagonals_only_at_distance_one() {
        let at = |x, y| [Cell::new(x, y)];
        assert!(within_one_cell(&at(3, 3), &at(4, 4)));
        assert!(within_one_cell(&at(3, 3), &at(3, 3)));
        assert!(!within_one_cell(&at(3, 3), &at(5, 3)));
        assert!(!within_one_cell(&at(3, 3), &at(1, 2)));
    }

    #[test]
    fn names_normalise() {
        assert_eq!(normalize_name("  Potted_Plant  "), "potted plant");
        assert_eq!(normalize_name("coffee   Maker"), "coffee maker");
    }
}
