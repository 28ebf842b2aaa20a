//! Deterministic scene generation: `(room type, index, world seed)` -> [`Scene`].
//!
//! The generator interprets the placement tables of [`crate::priors`]; it holds no
//! placement knowledge of its own beyond geometry. One scene is built in this order:
//! 1. footprint: a rectangle, sometimes with one corner cut away (an L-shape);
//! 2. the Door on a random wall face, with the floor around it kept free;
//! 3. counter runs along the walls (one cell deep, the floor in front kept free);
//! 4. furniture entries, in table order: each candidate position is accepted only
//!    if the free floor stays one connected region and every piece of furniture
//!    (and every counter cell) still touches free floor;
//! 5. the agent's region is computed (the free floor the agent walks on);
//! 6. wall and surface entries, in table order (first instances of every present
//!    entry, then the extra instances), only on wall faces and surface cells that
//!    can be seen from the region.
//!
//! Every scene is validated (and compiled into a `World`, which checks that every
//! present target is visible from the agent's region); if a check fails, the
//! generator re-seeds deterministically and tries again, so [`generate_scene`]
//! always returns a valid scene. The scene's `seed` field is the seed of the
//! attempt that succeeded.

use crate::catalog::names::Door;
use crate::catalog::{Class, NUM_CLASSES, RoomType};
use crate::priors::{
    self, CounterPrior, FootprintPrior, PlacementLayout, PlacementPrior, RoomPriors, Size, Spot,
};
use crate::scene::{Cell, Object, Placement, Scene, Side};
use crate::seeds::splitmix64;
use crate::validate::validate;
use crate::world::{World, WorldConfig};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ops::RangeInclusive;

mod builder;
mod candidates;

use builder::try_generate;

/// The world seed every published number of this project uses. Its value is
/// arbitrary (the first day of ICLR 2019); what matters is that it is fixed, so
/// "kitchen scene 7" is the same scene on every machine.
pub const DEFAULT_WORLD_SEED: u64 = 20_190_506;

/// First scene index of the prior corpus (scenes mined for the knowledge graph).
/// Far above the 30 benchmark indices, so corpus scenes never coincide with a
/// train, validation or test scene.
pub const PRIOR_CORPUS_FIRST_INDEX: u32 = 1001;

/// Attempts before [`generate_scene`] gives up. A first attempt succeeds in the
/// vast majority of cases (see the generator tests), so this bound is never
/// reached in practice; it only turns a bug into a clear panic instead of a hang.
const MAX_ATTEMPTS: u32 = 10_000;

/// Candidate positions tried per furniture spot before the spot counts as
/// infeasible (each try is one flood fill over the grid).
const FURNITURE_TRIES: usize = 40;

/// Scene split by index *(paper: 20 train, 5 validation, 5 test scenes per room type)*.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// Scene indices of the split: 1..=20, 21..=25, 26..=30.
    pub fn indices(self) -> RangeInclusive<u32> {
        match self {
            Split::Train => 1..=20,
            Split::Val => 21..=25,
            Split::Test => 26..=30,
        }
    }

    /// The split a benchmark scene index belongs to; `None` outside 1..=30.
    pub fn of(index: u32) -> Option<Split> {
        Split::ALL
            .into_iter()
            .find(|s| s.indices().contains(&index))
    }

    /// Lower-case name used on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    /// Parses `train`, `val` / `validation`, `test`, case-insensitively.
    pub fn parse(text: &str) -> Option<Split> {
        match text.to_ascii_lowercase().as_str() {
            "train" => Some(Split::Train),
            "val" | "validation" => Some(Split::Val),
            "test" => Some(Split::Test),
            _ => None,
        }
    }
}

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A split name that is none of `train`, `val`, `validation`, `test`.
#[derive(Debug, thiserror::Error)]
#[error("unknown split '{0}' (expected train, val or test)")]
pub struct UnknownSplit(pub String);

impl std::str::FromStr for Split {
    type Err = UnknownSplit;
    fn from_str(text: &str) -> Result<Split, UnknownSplit> {
        Split::parse(text).ok_or_else(|| UnknownSplit(text.to_string()))
    }
}

/// Seed of the first generation attempt for a scene, mixed from its arguments.
pub fn scene_seed(room: RoomType, index: u32, world_seed: u64) -> u64 {
    let room_code = room as u64 + 1;
    splitmix64(splitmix64(splitmix64(world_seed) ^ room_code) ^ index as u64)
}

/// Generates scene `index` of `room`. Deterministic in its arguments; always
/// returns a scene that passes [`validate`] and compiles into a `World` (every
/// present target visible from the agent's region).
///
/// # Panics
/// Only if [`MAX_ATTEMPTS`] consecutive attempts fail, which would be a bug in the
/// priors tables (the tests generate thousands of scenes).
pub fn generate_scene(room: RoomType, index: u32, world_seed: u64) -> Scene {
    generate_scene_in(PlacementLayout::Standard, room, index, world_seed)
}

/// [`generate_scene`] in `layout` (the anchor world's scenes share the standard
/// layout's seeds, so they start from the same footprints).
pub fn generate_scene_in(
    layout: PlacementLayout,
    room: RoomType,
    index: u32,
    world_seed: u64,
) -> Scene {
    let mut seed = scene_seed(room, index, world_seed);
    for _ in 0..MAX_ATTEMPTS {
        if let Some(scene) = try_generate(layout, room, index, seed)
            && accept(&scene)
        {
            return scene;
        }
        seed = splitmix64(seed);
    }
    panic!("no valid {room} scene {index} after {MAX_ATTEMPTS} attempts (world seed {world_seed})");
}

/// The checks a generated scene must pass: valid structure, and every present
/// target category visible from some state of the agent's region (`World::check`
/// with the paper's perception geometry, which world v1 and v2 share; the tables
/// `World::compile` would build on top are not needed here).
fn accept(scene: &Scene) -> bool {
    validate(scene).is_ok() && World::check(scene, &WorldConfig::v1()).is_ok()
}

/// The scenes of one split, in index order.
pub fn split_scenes(room: RoomType, split: Split, world_seed: u64) -> Vec<Scene> {
    split_scenes_in(PlacementLayout::Standard, room, split, world_seed)
}

/// [`split_scenes`] in `layout`.
pub fn split_scenes_in(
    layout: PlacementLayout,
    room: RoomType,
    split: Split,
    world_seed: u64,
) -> Vec<Scene> {
    split
        .indices()
        .map(|index| generate_scene_in(layout, room, index, world_seed))
        .collect()
}

/// `count` scenes for mining the knowledge graph, indices
/// [`PRIOR_CORPUS_FIRST_INDEX`].. (disjoint from the benchmark's 1..=30), made by
/// the same generator.
pub fn prior_corpus(
    layout: PlacementLayout,
    room: RoomType,
    count: usize,
    world_seed: u64,
) -> Vec<Scene> {
    (0..count as u32)
        .map(|i| generate_scene_in(layout, room, PRIOR_CORPUS_FIRST_INDEX + i, world_seed))
        .collect()
}

/// The agent's region of a scene: the largest connected set of free floor cells
/// (inside, not furniture) under the agent's moves (8 neighbours, a diagonal step
/// only when both orthogonal cells are free); ties go to the component holding the
/// lowest cell. Sorted. Cells of malformed objects off the grid are ignored.
pub fn reachable_floor_cells(scene: &Scene) -> Vec<Cell> {
    let (width, height) = (scene.width, scene.height);
    let cell_count = width as usize * height as usize;
    let index = |c: Cell| c.y as usize * width as usize + c.x as usize;
    let mut free = vec![false; cell_count];
    for y in 0..height {
        for x in 0..width {
            let cell = Cell::new(x, y);
            free[index(cell)] = scene.is_inside(cell);
        }
    }
    for object in &scene.objects {
        if let Placement::Furniture { cells } = &object.placement {
            for &c in cells.iter().filter(|c| c.x < width && c.y < height) {
                free[index(c)] = false;
            }
        }
    }
    let mut component = vec![u32::MAX; cell_count];
    let mut best: Vec<Cell> = Vec::new();
    let mut stack = Vec::new();
    // Cells in `Cell` order (x, then y), so the first largest component found holds
    // the lowest cell.
    for x in 0..width {
        for y in 0..height {
            let start = Cell::new(x, y);
            if !free[index(start)] || component[index(start)] != u32::MAX {
                continue;
            }
            let id = index(start) as u32;
            let mut members = vec![start];
            component[index(start)] = id;
            stack.push(start);
            while let Some(cell) = stack.pop() {
                for (dx, dy) in MOVES {
                    let Some(next) = cell.offset(dx, dy, width, height) else {
                        continue;
                    };
                    if !free[index(next)] || component[index(next)] != u32::MAX {
                        continue;
                    }
                    if dx != 0 && dy != 0 {
                        let side_a = cell.offset(dx, 0, width, height);
                        let side_b = cell.offset(0, dy, width, height);
                        let open = |c: Option<Cell>| c.is_some_and(|c| free[index(c)]);
                        if !open(side_a) || !open(side_b) {
                            continue;
                        }
                    }
                    component[index(next)] = id;
                    members.push(next);
                    stack.push(next);
                }
            }
            if members.len() > best.len() {
                best = members;
            }
        }
    }
    best.sort();
    best
}

/// The agent's 8 move directions (the world's headings).
const MOVES: [(i32, i32); 8] = crate::world::HEADING_OFFSETS;
