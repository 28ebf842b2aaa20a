//! Mining a graph from scenes, the paper's way with our scenes standing in for
//! Visual Genome: relations between instances counted per category pair.

use super::*;

impl KnowledgeGraph {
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
        KnowledgeGraph::mine_within(scenes, threshold, 1)
    }

    /// [`KnowledgeGraph::mine`] with "next to" meaning within `reach` cells
    /// (Chebyshev) instead of 1: the anchor world places small targets up to
    /// `priors::ANCHOR_REACH` cells from their anchor and mines its graph at that reach.
    pub fn mine_within(
        scenes: &[Scene],
        threshold: u32,
        reach: u16,
    ) -> (KnowledgeGraph, MiningReport) {
        let mut counter = RelationCounter::default();
        for scene in scenes {
            count_scene_relations(scene, reach, &mut counter);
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

    /// [`KnowledgeGraph::builtin`] mined from the prior corpus of `layout` (the anchor
    /// world's graph comes from its own scenes).
    pub fn builtin_in(layout: crate::priors::PlacementLayout, world_seed: u64) -> KnowledgeGraph {
        KnowledgeGraph::builtin_in_with_report(layout, world_seed).0
    }

    /// [`KnowledgeGraph::builtin`] and what mining saw (counts, density).
    pub fn builtin_with_report(world_seed: u64) -> (KnowledgeGraph, MiningReport) {
        KnowledgeGraph::builtin_in_with_report(crate::priors::PlacementLayout::Standard, world_seed)
    }

    /// [`KnowledgeGraph::builtin_in`] and what mining saw.
    pub fn builtin_in_with_report(
        layout: crate::priors::PlacementLayout,
        world_seed: u64,
    ) -> (KnowledgeGraph, MiningReport) {
        let scenes: Vec<Scene> = crate::catalog::RoomType::ALL
            .into_iter()
            .flat_map(|room| {
                crate::generator::prior_corpus(
                    layout,
                    room,
                    BUILTIN_CORPUS_SCENES_PER_ROOM,
                    world_seed,
                )
            })
            .collect();
        KnowledgeGraph::mine_within(&scenes, BUILTIN_THRESHOLD, layout.mining_reach())
    }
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
pub(super) struct RelationCounter {
    pub(super) counts: BTreeMap<(Class, Class), BTreeMap<String, u32>>,
    pub(super) seen: u64,
    pub(super) counted: u64,
    /// Visual Genome names that map to no class (normalised), with their counts.
    pub(super) unmapped: HashMap<String, u64>,
}

impl RelationCounter {
    pub(super) fn record(&mut self, a: Class, b: Class, relation: &str) {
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

    pub(super) fn finish(
        self,
        scene_count: usize,
        threshold: u32,
    ) -> (KnowledgeGraph, MiningReport) {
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
pub(super) fn count_scene_relations(scene: &Scene, reach: u16, counter: &mut RelationCounter) {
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
            if !related.contains(&(i, j)) && within_cells(cells_of[i], cells_of[j], reach) {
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
#[cfg(test)]
pub(super) fn within_one_cell(a: &[Cell], b: &[Cell]) -> bool {
    within_cells(a, b, 1)
}

/// True when some cell of `a` and some cell of `b` are at Chebyshev distance <= `reach`.
pub(super) fn within_cells(a: &[Cell], b: &[Cell], reach: u16) -> bool {
    a.iter().any(|p| {
        b.iter()
            .any(|q| p.x.abs_diff(q.x) <= reach && p.y.abs_diff(q.y) <= reach)
    })
}
