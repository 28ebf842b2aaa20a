//! Scripted oracles for calibrating a world (docs/WORLD.md, The anchor world): they
//! know the map (the furniture), never the target's place. An oracle is given a
//! *guide* category per episode and walks the shortest path to a pose that sees the
//! guide. Then it searches the guide's neighbourhood: the surface cells within
//! [`sim::priors::ANCHOR_REACH`] of an instance of the guide (where the anchor layout
//! would put a target), going each time to the nearest pose that brings an unseen one
//! of them within the success distance and the field of view; once every one has
//! been in view, the poses up to [`SEARCH_MARGIN`] actions from seeing the guide. It
//! stops as soon as the target is visible. With the target's anchor as guide it
//! measures what knowing the right neighbour is worth; with a random graph neighbour
//! or a random category, what a guide without that knowledge gives.

use super::EvalError;
use super::runner::EpisodeActor;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use sim::RoomType;
use sim::action::Action;
use sim::catalog::Class;
use sim::env::Env;
use sim::graph::KnowledgeGraph;
use sim::scene::{Cell, Placement};
use sim::world::World;
use std::collections::{HashMap, HashSet, VecDeque};

/// Which guide an oracle heads for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OracleKind {
    /// The target's furniture anchor in the world's layout (`PlacementLayout::anchor_of`).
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
    /// The guide's neighbourhood cells not yet in view (set when the guide is first
    /// seen).
    unseen_spots: Option<Vec<Cell>>,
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
            OracleKind::Anchor => world.config().layout.anchor_of(self.room, target),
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
                    unseen_spots: None,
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
        // Head for the guide until it is first seen; from then on, search.
        if distance > 0 && memory.unseen_spots.is_none() {
            return descend(world, state, guide);
        }
        memory.visited.insert(state);
        let spots = memory
            .unseen_spots
            .get_or_insert_with(|| guide_neighbourhood(world, guide));
        let in_view = |s: usize, spot: &Cell| spot_in_view(world, s, *spot);
        spots.retain(|spot| !in_view(state, spot));
        if !spots.is_empty() {
            let shows_a_spot = |s: usize| spots.iter().any(|spot| in_view(s, spot));
            if let Some(action) =
                first_step_to_unvisited(world, state, shows_a_spot, &HashSet::new())
            {
                return action;
            }
            // No reachable pose shows the rest.
            spots.clear();
        }
        let visited = &memory.visited;
        (0..=SEARCH_MARGIN)
            .find_map(|margin| {
                let near_guide = |s: usize| {
                    world
                        .shortest_path_len(s, guide, false)
                        .is_some_and(|d| d <= margin)
                };
                first_step_to_unvisited(world, state, near_guide, visited)
            })
            .unwrap_or_else(|| explore(rng))
    }
}

/// The surface cells (cells of furniture that other objects may sit on) within
/// [`sim::priors::ANCHOR_REACH`] (Chebyshev) of a cell of an instance of `guide`.
fn guide_neighbourhood(world: &World, guide: Class) -> Vec<Cell> {
    let scene = world.scene();
    let cells_of = |object: &sim::scene::Object| match &object.placement {
        Placement::Furniture { cells } => cells.clone(),
        Placement::Wall { cell, .. } | Placement::Surface { cell } => vec![*cell],
    };
    let guide_cells: Vec<Cell> = scene
        .objects
        .iter()
        .filter(|object| object.class == guide)
        .flat_map(cells_of)
        .collect();
    let near_guide = |cell: &Cell| {
        guide_cells
            .iter()
            .any(|g| g.x.abs_diff(cell.x).max(g.y.abs_diff(cell.y)) <= sim::priors::ANCHOR_REACH)
    };
    let mut spots: Vec<Cell> = scene
        .objects
        .iter()
        .filter(|object| object.class.info().surface)
        .flat_map(cells_of)
        .filter(near_guide)
        .collect();
    spots.sort_by_key(|cell| (cell.y, cell.x));
    spots.dedup();
    spots
}

/// Whether an object on `spot` would be within the success distance and the field
/// of view from `state` (line of sight is not checked: a surface object's own cell
/// never hides it, and the oracle does not know what else stands on the counter).
fn spot_in_view(world: &World, state: usize, spot: Cell) -> bool {
    let config = world.config();
    let pose = world.pose(state);
    let (dx, dy) = (
        f32::from(spot.x) - f32::from(pose.cell.x),
        f32::from(spot.y) - f32::from(pose.cell.y),
    );
    let distance_m = dx.hypot(dy) * sim::scene::CELL_SIZE_M;
    if distance_m > config.visibility_m {
        return false;
    }
    if distance_m == 0.0 {
        return true;
    }
    // Heading 0 is north (y - 1), clockwise in 45-degree steps.
    let heading = f32::from(pose.heading) * std::f32::consts::FRAC_PI_4;
    let (hx, hy) = (heading.sin(), -heading.cos());
    let cos_angle = (dx * hx + dy * hy) / dx.hypot(dy);
    cos_angle >= (config.fov_deg.to_radians() / 2.0).cos() - 1e-6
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
/// nearest pose not in `visited` for which `in_region` holds.
fn first_step_to_unvisited(
    world: &World,
    state: usize,
    in_region: impl Fn(usize) -> bool,
    visited: &HashSet<usize>,
) -> Option<usize> {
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
