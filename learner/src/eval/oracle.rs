//! Scripted oracles for calibrating a world (docs/WORLD.md, The anchor world): they
//! know the map, never the target's place. An oracle is given a *guide* category per
//! episode, walks the shortest path to a pose that sees the guide, then searches
//! the poses that see the guide, nearest unvisited first (then those up to
//! [`SEARCH_MARGIN`] actions from seeing it), and stops as soon as the target is
//! visible. With the target's anchor as guide it measures what knowing the
//! right neighbour is worth; with a random graph neighbour, what the graph alone
//! would give without knowing which neighbour matters.

use super::EvalError;
use super::runner::EpisodeActor;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use sim::RoomType;
use sim::action::Action;
use sim::catalog::Class;
use sim::env::Env;
use sim::graph::KnowledgeGraph;
use sim::world::World;
use std::collections::{HashMap, HashSet, VecDeque};

/// Which guide an oracle heads for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OracleKind {
    /// The target's furniture anchor in the anchor layout (`sim::priors::anchor_of`).
    Anchor,
    /// A neighbour of the target in the run's knowledge graph, drawn uniformly per
    /// episode from the episode's own RNG.
    RandomNeighbour,
    /// Any other category present in the scene, drawn uniformly per episode: a guide
    /// that carries no prior about the target.
    RandomCategory,
}

impl OracleKind {
    /// The method name of its reports.
    pub fn method_name(self) -> &'static str {
        match self {
            OracleKind::Anchor => "Oracle (anchor)",
            OracleKind::RandomNeighbour => "Oracle (random neighbour)",
            OracleKind::RandomCategory => "Oracle (random category)",
        }
    }

    /// Its name in file names (`anchor`, `random-neighbour`, `random-category`).
    pub fn slug(self) -> &'static str {
        match self {
            OracleKind::Anchor => "anchor",
            OracleKind::RandomNeighbour => "random-neighbour",
            OracleKind::RandomCategory => "random-category",
        }
    }
}

/// What one running episode's oracle remembers: its guide and the guide-seeing
/// poses it has stood in.
#[derive(Debug, Default)]
struct EpisodeMemory {
    guide: Option<Class>,
    visited: HashSet<usize>,
}

/// A scripted oracle over a batch of running episodes.
#[derive(Debug)]
pub struct Oracle {
    kind: OracleKind,
    room: RoomType,
    graph: KnowledgeGraph,
    with_stop: bool,
    /// Per running episode, keyed by its action RNG's seed (unique per episode and
    /// carried with the episode when the evaluator moves slots).
    memory: HashMap<[u8; 32], EpisodeMemory>,
}

const MOVES: [Action; 4] = [
    Action::MoveAhead,
    Action::MoveBack,
    Action::RotateLeft,
    Action::RotateRight,
];

impl Oracle {
    pub fn new(kind: OracleKind, room: RoomType, graph: KnowledgeGraph, with_stop: bool) -> Self {
        Oracle {
            kind,
            room,
            graph,
            with_stop,
            memory: HashMap::new(),
        }
    }

    fn pick_guide(&self, world: &World, target: Class, rng: &mut ChaCha8Rng) -> Option<Class> {
        match self.kind {
            OracleKind::Anchor => sim::priors::anchor_of(self.room, target),
            OracleKind::RandomNeighbour => {
                let neighbours = self.graph.neighbours(target);
                (!neighbours.is_empty()).then(|| neighbours[rng.random_range(0..neighbours.len())])
            }
            OracleKind::RandomCategory => {
                let others: Vec<Class> = world
                    .categories_present()
                    .iter()
                    .copied()
                    .filter(|c| *c != target)
                    .collect();
                (!others.is_empty()).then(|| others[rng.random_range(0..others.len())])
            }
        }
    }

    /// The next action of one episode (an index into the action set).
    fn act(&mut self, env: &Env, rng: &mut ChaCha8Rng) -> usize {
        let Some(world) = env.world() else {
            return 0;
        };
        let (state, target) = (env.state(), env.target());
        if world.is_visible(state, target) {
            // With Stop the episode succeeds now; without, it already ended.
            return if self.with_stop { 4 } else { 0 };
        }
        let key = rng.get_seed();
        if env.steps() == 0 || !self.memory.contains_key(&key) {
            let guide = self.pick_guide(world, target, rng);
            self.memory.insert(
                key,
                EpisodeMemory {
                    guide,
                    visited: HashSet::new(),
                },
            );
        }
        let memory = self.memory.get_mut(&key).expect("inserted above");
        let explore = |rng: &mut ChaCha8Rng| rng.random_range(0..MOVES.len());
        let Some(guide) = memory.guide else {
            return explore(rng);
        };
        let Some(distance) = world.shortest_path_len(state, guide, false) else {
            // The guide is not in this scene (or not a category): wander.
            return explore(rng);
        };
        if distance > 0 {
            return descend(world, state, guide);
        }
        memory.visited.insert(state);
        // The poses that see the guide first, then those up to SEARCH_MARGIN actions
        // from seeing it.
        (0..=SEARCH_MARGIN)
            .find_map(|margin| {
                first_step_to_unvisited(world, state, (guide, margin), &memory.visited)
            })
            .unwrap_or_else(|| explore(rng))
    }
}

/// The move that brings `state` one action closer to seeing `guide`.
fn descend(world: &World, state: usize, guide: Class) -> usize {
    let distance = |s: usize| world.shortest_path_len(s, guide, false).unwrap_or(u32::MAX);
    (0..MOVES.len())
        .min_by_key(|&a| distance(world.successor(state, MOVES[a])))
        .unwrap_or(0)
}

/// How far (in actions from seeing the guide) the local search goes once every pose
/// that sees the guide has been visited.
const SEARCH_MARGIN: u32 = 2;

/// Breadth-first over the move graph from `state`: the first action towards the
/// nearest pose not in `visited` that is at most `margin` actions from seeing `guide`.
fn first_step_to_unvisited(
    world: &World,
    state: usize,
    (guide, margin): (Class, u32),
    visited: &HashSet<usize>,
) -> Option<usize> {
    let in_region = |s: usize| {
        world
            .shortest_path_len(s, guide, false)
            .is_some_and(|d| d <= margin)
    };
    let mut first_action: HashMap<usize, usize> = HashMap::new();
    let mut queue = VecDeque::new();
    first_action.insert(state, usize::MAX);
    queue.push_back(state);
    while let Some(here) = queue.pop_front() {
        if here != state && in_region(here) && !visited.contains(&here) {
            return first_action.get(&here).copied();
        }
        let inherited = first_action[&here];
        for (index, action) in MOVES.iter().enumerate() {
            let next = world.successor(here, *action);
            if let std::collections::hash_map::Entry::Vacant(slot) = first_action.entry(next) {
                slot.insert(if here == state { index } else { inherited });
                queue.push_back(next);
            }
        }
    }
    None
}

impl EpisodeActor for Oracle {
    fn num_actions(&self) -> usize {
        Action::action_set(self.with_stop).len()
    }

    fn choose_actions(
        &mut self,
        envs: &[Env],
        rngs: &mut [ChaCha8Rng],
        actions: &mut [usize],
    ) -> Result<(), EvalError> {
        let running: HashSet<[u8; 32]> = rngs.iter().map(|rng| rng.get_seed()).collect();
        self.memory.retain(|key, _| running.contains(key));
        for ((env, rng), action) in envs.iter().zip(rngs.iter_mut()).zip(actions.iter_mut()) {
            *action = self.act(env, rng);
        }
        Ok(())
    }
}
