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
/// corpus to land in the 5-15% density band the project aims for: 154 of 1378
/// pairs (11.2%) with the default world seed.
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

    /// Mines a graph from scenes: counts "on" (a surface object on a furniture
    /// cell: object, furniture), "above" (a wall object whose inside cell is a
    /// furniture cell: wall object, furniture) and "next to" (two instances whose
    /// cells come within 1 cell of each other, Chebyshev; furniture by any of its
    /// cells, wall objects at their inside cell) between instances, once per
    /// instance pair and relation. A pair already related by "on" or "above" is not
    /// also counted as "next to" (the specific relation wins, as one annotation in
    /// Visual Genome has one predicate). Only pairs of two different target
    /// categories count. Two categories are connected iff the count of one single
    /// relation between them exceeds `threshold` (the paper: more than 3).
    pub fn mine(scenes: &[Scene], threshold: u32) -> (KnowledgeGraph, MiningReport) {
        let mut counter = RelationCounter::default();
        for scene in scenes {
            count_scene_relations(scene, &mut counter);
        }
        counter.finish(scenes.len(), threshold)
    }

    /// The default graph: mined ([`KnowledgeGraph::mine`]) from the prior corpus of
    /// every room type ([`crate::generator::prior_corpus`], scene indices disjoint
    /// from the 1..=30 train/val/test scenes), [`BUILTIN_CORPUS_SCENES_PER_ROOM`]
    /// scenes each, with [`BUILTIN_THRESHOLD`]. Deterministic in `world_seed`.
    pub fn builtin(world_seed: u64) -> KnowledgeGraph {
        KnowledgeGraph::builtin_with_report(world_seed).0
    }

    /// [`KnowledgeGraph::builtin`] and what mining saw (counts, density).
    pub fn builtin_with_report(world_seed: u64) -> (KnowledgeGraph, MiningReport) {
        let scenes: Vec<Scene> = crate::catalog::RoomType::ALL
            .into_iter()
            .flat_map(|room| {
                crate::generator::prior_corpus(room, BUILTIN_CORPUS_SCENES_PER_ROOM, world_seed)
            })
            .collect();
        KnowledgeGraph::mine(&scenes, BUILTIN_THRESHOLD)
    }

    /// Builds the graph from Visual Genome's `relationships.json`: a JSON array of
    /// images `{"image_id": .., "relationships": [{"predicate": "on", "subject":
    /// {"name": "mug"}, "object": {"names": ["table"]}}, ..]}`. Subject and object
    /// are named by `name`, or else the first of `names`; names map to categories
    /// through `synonyms`; predicates are compared lower-cased with spaces
    /// collapsed, and empty predicates are skipped. Counts per (pair, predicate),
    /// with [`KnowledgeGraph::mine`]'s edge rule. Other fields are ignored. The file
    /// is streamed image by image, so the full 2.3M-relationship file fits in memory.
    pub fn from_visual_genome(
        path: &Path,
        synonyms: &Synonyms,
        threshold: u32,
    ) -> Result<(KnowledgeGraph, MiningReport), GraphError> {
        let file = std::fs::File::open(path).map_err(|source| GraphError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let json_error = |source| GraphError::VisualGenome {
            path: path.to_path_buf(),
            source,
        };
        let mut deserializer = serde_json::Deserializer::from_reader(std::io::BufReader::new(file));
        let mut counter = RelationCounter::default();
        let mut images = 0usize;
        VisualGenomeImages {
            counter: &mut counter,
            synonyms,
            images: &mut images,
        }
        .deserialize(&mut deserializer)
        .map_err(json_error)?;
        deserializer.end().map_err(json_error)?;
        Ok(counter.finish(images, threshold))
    }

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
fn fraction_of(fraction: f32, total: usize) -> Result<usize, GraphError> {
    if !(0.0..=1.0).contains(&fraction) {
        return Err(GraphError::BadFraction { fraction });
    }
    Ok(((fraction as f64 * total as f64).round() as usize).min(total))
}

/// What mining saw and decided.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MiningReport {
    /// Scenes (or Visual Genome images) mined.
    pub scene_count: usize,
    /// An edge needs one relation's count strictly above this.
    pub threshold: u32,
    /// Relations found between two instances, whatever their classes (for Visual
    /// Genome: every relationship entry with a predicate).
    pub relations_seen: u64,
    /// Of those, relations between two different target categories (the counted ones).
    pub relations_counted: u64,
    /// Visual Genome only: names (normalised) that map to no class, most frequent
    /// first, with how often they occurred as a subject or object; empty for scenes.
    #[serde(default)]
    pub unmapped_names: Vec<(String, u64)>,
    /// Count of every (pair, relation) that occurred, sorted by (a, b, relation), `a < b`.
    pub pairs: Vec<PairCount>,
    /// Edges of the mined graph.
    pub num_edges: usize,
    /// Edge density of the mined graph (edges / 1378 pairs).
    pub density: f64,
}

/// How often one relation occurred between two categories (unordered, `a < b`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PairCount {
    pub a: Class,
    pub b: Class,
    /// `on`, `next to`, `above` for scenes; the normalised predicate for Visual Genome.
    pub relation: String,
    pub count: u32,
}

impl MiningReport {
    /// Count of `relation` between `a` and `b` (either order); 0 if it never occurred.
    pub fn count(&self, a: Class, b: Class, relation: &str) -> u32 {
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.pairs
            .iter()
            .find(|p| p.a == a && p.b == b && p.relation == relation)
            .map_or(0, |p| p.count)
    }
}

/// The relations mined from scenes.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum SceneRelation {
    /// A surface object on a furniture cell.
    On,
    /// Two instances within one cell of each other (Chebyshev).
    NextTo,
    /// A wall object hanging over a furniture cell.
    Above,
}

impl SceneRelation {
    /// The name used in [`PairCount::relation`], spelled like Visual Genome's predicates.
    pub fn as_str(self) -> &'static str {
        match self {
            SceneRelation::On => "on",
            SceneRelation::NextTo => "next to",
            SceneRelation::Above => "above",
        }
    }
}

/// Per (unordered category pair, relation) occurrence counts.
#[derive(Default)]
struct RelationCounter {
    counts: BTreeMap<(Class, Class), BTreeMap<String, u32>>,
    seen: u64,
    counted: u64,
    /// Visual Genome names that map to no class (normalised), with their counts.
    unmapped: HashMap<String, u64>,
}

impl RelationCounter {
    fn record(&mut self, a: Class, b: Class, relation: &str) {
        self.seen += 1;
        if !a.is_category() || !b.is_category() || a == b {
            return;
        }
        self.counted += 1;
        let key = if a < b { (a, b) } else { (b, a) };
        let per_relation = self.counts.entry(key).or_default();
        match per_relation.get_mut(relation) {
            Some(count) => *count = count.saturating_add(1),
            None => {
                per_relation.insert(relation.to_string(), 1);
            }
        }
    }

    fn finish(self, scene_count: usize, threshold: u32) -> (KnowledgeGraph, MiningReport) {
        let mut graph = KnowledgeGraph::empty();
        let mut pairs = Vec::new();
        for ((a, b), per_relation) in self.counts {
            for (relation, count) in per_relation {
                if count > threshold {
                    graph.set(a.index(), b.index(), true);
                }
                pairs.push(PairCount {
                    a,
                    b,
                    relation,
                    count,
                });
            }
        }
        let mut unmapped_names: Vec<(String, u64)> = self.unmapped.into_iter().collect();
        unmapped_names.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        let report = MiningReport {
            scene_count,
            threshold,
            relations_seen: self.seen,
            relations_counted: self.counted,
            unmapped_names,
            pairs,
            num_edges: graph.num_edges(),
            density: graph.density(),
        };
        (graph, report)
    }
}

/// Records every on / above / next-to relation between the instances of one scene.
fn count_scene_relations(scene: &Scene, counter: &mut RelationCounter) {
    let objects = &scene.objects;
    let mut furniture_at: HashMap<Cell, usize> = HashMap::new();
    for (i, object) in objects.iter().enumerate() {
        if let Placement::Furniture { cells } = &object.placement {
            for cell in cells {
                furniture_at.insert(*cell, i);
            }
        }
    }
    // The cells each instance is at: furniture its cells, the others their one cell.
    let cells_of: Vec<&[Cell]> = objects
        .iter()
        .map(|object| match &object.placement {
            Placement::Furniture { cells } => cells.as_slice(),
            Placement::Wall { cell, .. } | Placement::Surface { cell } => {
                std::slice::from_ref(cell)
            }
        })
        .collect();

    let mut related: HashSet<(usize, usize)> = HashSet::new();
    for (i, object) in objects.iter().enumerate() {
        let (cell, relation) = match &object.placement {
            Placement::Surface { cell } => (cell, SceneRelation::On),
            Placement::Wall { cell, .. } => (cell, SceneRelation::Above),
            Placement::Furniture { .. } => continue,
        };
        if let Some(&furniture) = furniture_at.get(cell) {
            counter.record(object.class, objects[furniture].class, relation.as_str());
            related.insert((i.min(furniture), i.max(furniture)));
        }
    }
    for i in 0..objects.len() {
        for j in i + 1..objects.len() {
            if !related.contains(&(i, j)) && within_one_cell(cells_of[i], cells_of[j]) {
                counter.record(
                    objects[i].class,
                    objects[j].class,
                    SceneRelation::NextTo.as_str(),
                );
            }
        }
    }
}

/// True when some cell of `a` and some cell of `b` are at Chebyshev distance <= 1.
fn within_one_cell(a: &[Cell], b: &[Cell]) -> bool {
    a.iter().any(|p| {
        b.iter()
            .any(|q| p.x.abs_diff(q.x) <= 1 && p.y.abs_diff(q.y) <= 1)
    })
}

// --- Visual Genome ---------------------------------------------------------

#[derive(Deserialize)]
struct VgImage {
    #[serde(default)]
    image_id: Option<u64>,
    relationships: Vec<VgRelationship>,
}

#[derive(Deserialize)]
struct VgRelationship {
    predicate: String,
    subject: VgObject,
    object: VgObject,
}

#[derive(Deserialize)]
struct VgObject {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    names: Vec<String>,
}

impl VgObject {
    fn name(&self) -> Option<&str> {
        self.name
            .as_deref()
            .or(self.names.first().map(String::as_str))
    }
}

/// Streams the top-level array of images, counting as it goes.
struct VisualGenomeImages<'a> {
    counter: &'a mut RelationCounter,
    synonyms: &'a Synonyms,
    images: &'a mut usize,
}

impl<'de> DeserializeSeed<'de> for VisualGenomeImages<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<(), D::Error> {
        deserializer.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for VisualGenomeImages<'_> {
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON array of Visual Genome images")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(image) = seq.next_element::<VgImage>()? {
            *self.images += 1;
            for (number, relationship) in image.relationships.iter().enumerate() {
                let predicate = normalize_name(&relationship.predicate);
                if predicate.is_empty() {
                    continue;
                }
                let where_ = || {
                    let image = image.image_id.map_or_else(
                        || format!("#{} (no image_id)", *self.images),
                        |id| id.to_string(),
                    );
                    format!("image {image}, relationship #{number}")
                };
                let subject = vg_name(&relationship.subject, "subject", where_)?;
                let object = vg_name(&relationship.object, "object", where_)?;
                match (self.synonyms.lookup(subject), self.synonyms.lookup(object)) {
                    (Some(a), Some(b)) => self.counter.record(a, b, &predicate),
                    // Unmapped names are seen but never counted.
                    (a, b) => {
                        self.counter.seen += 1;
                        for (name, class) in [(subject, a), (object, b)] {
                            if class.is_none() {
                                *self
                                    .counter
                                    .unmapped
                                    .entry(normalize_name(name))
                                    .or_default() += 1;
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The name of a relationship's subject or object, or an error saying where
/// (`where_`: which image and relationship) the name is missing.
fn vg_name<'r, E: serde::de::Error>(
    object: &'r VgObject,
    role: &str,
    where_: impl Fn() -> String,
) -> Result<&'r str, E> {
    object.name().ok_or_else(|| {
        E::custom(format!(
            "{}: {role} has neither \"name\" nor \"names\"",
            where_()
        ))
    })
}

/// Lower case, `_`/`-` as spaces, runs of whitespace collapsed, trimmed.
fn normalize_name(name: &str) -> String {
    name.to_lowercase()
        .split(|c: char| c.is_whitespace() || c == '_' || c == '-')
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Extra names for categories, beyond each category's own words, as Visual
/// Genome's annotators wrote them. Structural classes (couch, sofa, toilet, desk)
/// deliberately map to nothing: they are not graph nodes.
const EXTRA_SYNONYMS: &[(&str, &str)] = &[
    ("plant", "HousePlant"),
    ("potted plant", "HousePlant"),
    ("houseplant", "HousePlant"),
    ("flower pot", "HousePlant"),
    ("knob", "StoveKnob"),
    ("basin", "Sink"),
    ("washbasin", "Sink"),
    ("table", "TableTop"),
    ("counter", "TableTop"),
    ("countertop", "TableTop"),
    ("counter top", "TableTop"),
    ("tabletop", "TableTop"),
    ("cupboard", "Cabinet"),
    ("cabinets", "Cabinet"),
    ("refrigerator", "Fridge"),
    ("knives", "Knife"),
    ("frying pan", "Pan"),
    ("skillet", "Pan"),
    ("coffee maker", "CoffeeMachine"),
    ("espresso machine", "CoffeeMachine"),
    ("stove", "StoveBurner"),
    ("stovetop", "StoveBurner"),
    ("stove top", "StoveBurner"),
    ("burner", "StoveBurner"),
    ("dish", "Plate"),
    ("cup", "Mug"),
    ("coffee cup", "Mug"),
    ("coffee mug", "Mug"),
    ("microwave oven", "Microwave"),
    ("tv", "Television"),
    ("television set", "Television"),
    ("tv screen", "Television"),
    ("chairs", "Chair"),
    ("carton", "Box"),
    ("cardboard box", "Box"),
    ("rag", "Cloth"),
    ("dishcloth", "Cloth"),
    ("keys", "KeyChain"),
    ("key", "KeyChain"),
    ("keychain", "KeyChain"),
    ("picture", "Painting"),
    ("poster", "Painting"),
    ("artwork", "Painting"),
    ("picture hanger", "PaintingHanger"),
    ("sculpture", "Statue"),
    ("figurine", "Statue"),
    ("phone", "CellPhone"),
    ("cellphone", "CellPhone"),
    ("cell phone", "CellPhone"),
    ("mobile phone", "CellPhone"),
    ("smartphone", "CellPhone"),
    ("switch", "LightSwitch"),
    ("lightswitch", "LightSwitch"),
    ("candles", "Candle"),
    ("table lamp", "Lamp"),
    ("books", "Book"),
    ("blind", "Blinds"),
    ("window blinds", "Blinds"),
    ("window shade", "Blinds"),
    ("laptop computer", "Laptop"),
    ("clock", "AlarmClock"),
    ("wristwatch", "Watch"),
    ("toilet roll", "ToiletPaper"),
    ("toilet tissue", "ToiletPaper"),
    ("shower curtain", "ShowerDoor"),
    ("shower screen", "ShowerDoor"),
    ("soap dispenser", "SoapBottle"),
    ("soap", "SoapBar"),
    ("bar of soap", "SoapBar"),
    ("towel rack", "TowelHolder"),
    ("towel bar", "TowelHolder"),
    ("towel ring", "TowelHolder"),
    ("bath towel", "Towel"),
];

/// Maps object names as annotators write them (`refrigerator`, `coffee mug`,
/// `Potted Plant`) to categories.
#[derive(Clone, Debug, PartialEq)]
pub struct Synonyms {
    /// Normalised name -> category.
    names: HashMap<String, Class>,
}

impl Default for Synonyms {
    /// Every category's own words (`coffee machine`, and `coffeemachine`) plus
    /// common names from the table below (`refrigerator` -> Fridge, `tv` ->
    /// Television, `table`/`counter` -> TableTop, `plant` -> HousePlant, ...).
    fn default() -> Synonyms {
        let mut synonyms = Synonyms::empty();
        for class in Class::categories() {
            let words = crate::wordvec::split_class_name(class.name());
            synonyms.names.insert(words.join(" "), class);
            synonyms.names.insert(words.concat(), class);
        }
        for (name, class_name) in EXTRA_SYNONYMS {
            // The table is static and a unit test checks every entry, so a bad entry
            // cannot slip through; skip rather than panic.
            if let Some(class) = Class::from_name(class_name).filter(|c| c.is_category()) {
                synonyms.names.insert(normalize_name(name), class);
            }
        }
        synonyms
    }
}

impl Synonyms {
    /// A table that maps nothing.
    pub fn empty() -> Synonyms {
        Synonyms {
            names: HashMap::new(),
        }
    }

    /// Adds or replaces a name; fails for a structural class (not a graph node).
    pub fn insert(&mut self, name: &str, class: Class) -> Result<(), GraphError> {
        if !class.is_category() {
            return Err(GraphError::NotACategory { class });
        }
        self.names.insert(normalize_name(name), class);
        Ok(())
    }

    /// The built-in table extended (and overridden) by a JSON file of
    /// `{"annotator's name": "Category", ..}`; [`Synonyms::extra_table_json`] writes
    /// the built-in extra names in that form. Errors name the file and the entry.
    pub fn load_json(path: &Path) -> Result<Synonyms, GraphError> {
        let text = std::fs::read_to_string(path).map_err(|source| GraphError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let origin = path.display().to_string();
        let table: std::collections::BTreeMap<String, String> = serde_json::from_str(&text)
            .map_err(|source| GraphError::Json {
                origin: origin.clone(),
                source,
            })?;
        let mut synonyms = Synonyms::default();
        for (name, class_name) in table {
            let class = Class::from_name(&class_name).ok_or_else(|| GraphError::UnknownClass {
                origin: format!("{origin} (entry '{name}')"),
                name: class_name.clone(),
            })?;
            synonyms.insert(&name, class)?;
        }
        Ok(synonyms)
    }

    /// The built-in names beyond each category's own words, as the JSON a
    /// `--synonyms` file holds (pretty, sorted by name).
    pub fn extra_table_json() -> String {
        let table: std::collections::BTreeMap<&str, &str> =
            EXTRA_SYNONYMS.iter().copied().collect();
        serde_json::to_string_pretty(&table).unwrap_or_default()
    }

    /// Number of names.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when no name maps.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The category a name means: the normalised name itself, else without a
    /// plural `s`/`es`, else (for several words) its last word, the head noun
    /// (`coffee table` -> `table`), with the same plural rule.
    pub fn lookup(&self, name: &str) -> Option<Class> {
        let name = normalize_name(name);
        self.lookup_singular(&name).or_else(|| {
            let (_, head) = name.rsplit_once(' ')?;
            self.lookup_singular(head)
        })
    }

    fn lookup_singular(&self, name: &str) -> Option<Class> {
        let get = |n: &str| self.names.get(n).copied();
        get(name)
            .or_else(|| name.strip_suffix('s').and_then(get))
            .or_else(|| name.strip_suffix("es").and_then(get))
    }
}

// --- Ablation variants -----------------------------------------------------

/// Which graph a model trains with *(paper, Table 3)*. Text form (also its serde
/// form, so configs name it): `mined`, `drop-nodes:0.4`, `drop-edges:0.2`, `full`,
/// `random` or `random:SEED`.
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
                "expected mined, drop-nodes:F, drop-edges:F, full or random[:SEED]",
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
