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
use crate::priors::{self, CounterPrior, FootprintPrior, PlacementPrior, RoomPriors, Size, Spot};
use crate::scene::{Cell, Object, Placement, Scene, Side};
use crate::seeds::splitmix64;
use crate::validate::validate;
use crate::world::{World, WorldConfig};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ops::RangeInclusive;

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
    let mut seed = scene_seed(room, index, world_seed);
    for _ in 0..MAX_ATTEMPTS {
        if let Some(scene) = try_generate(room, index, seed)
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
    split
        .indices()
        .map(|index| generate_scene(room, index, world_seed))
        .collect()
}

/// `count` scenes for mining the knowledge graph, indices
/// [`PRIOR_CORPUS_FIRST_INDEX`].. (disjoint from the benchmark's 1..=30), made by
/// the same generator.
pub fn prior_corpus(room: RoomType, count: usize, world_seed: u64) -> Vec<Scene> {
    (0..count as u32)
        .map(|i| generate_scene(room, PRIOR_CORPUS_FIRST_INDEX + i, world_seed))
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

// ---------------------------------------------------------------------------------
// One generation attempt.
// ---------------------------------------------------------------------------------

/// Builds one scene from `seed`; `None` when this seed leads nowhere (no wall face
/// for the door, a piece of furniture cut off from the floor).
fn try_generate(room: RoomType, index: u32, seed: u64) -> Option<Scene> {
    let table = priors::table(room);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut builder = SceneBuilder::new(&table.footprint, &mut rng);
    builder.place_door(table, &mut rng)?;
    if let Some(counters) = &table.counters {
        builder.lay_counter_runs(counters, &mut rng);
    }
    // Furniture instances in table order: a second StoveBurner must find the first.
    for entry in table.entries.iter().filter(|e| e.is_furniture()) {
        if let Some(count) = SceneBuilder::roll(entry, &mut rng) {
            builder.place_instances(entry, count, &mut rng);
        }
    }
    builder.finish_furniture()?;
    // Wall and surface objects: every present entry's first instance before any
    // extra instance, so that space runs out for the extras, not for a category.
    let present: Vec<(&PlacementPrior, u8)> = table
        .entries
        .iter()
        .filter(|e| !e.is_furniture())
        .filter_map(|e| SceneBuilder::roll(e, &mut rng).map(|count| (e, count)))
        .collect();
    for &(entry, _) in &present {
        builder.place_instances(entry, 1, &mut rng);
    }
    for &(entry, count) in &present {
        builder.place_instances(entry, count.saturating_sub(1), &mut rng);
    }
    Some(builder.into_scene(room, index, seed))
}

/// A counter run: cells along one wall, in order.
struct CounterRun {
    /// The wall is across this side of every run cell.
    wall: Side,
    cells: Vec<Cell>,
}

/// A rectangle of cells with the side its back faces (for wall-bound furniture).
#[derive(Clone, Copy)]
struct Rect {
    x0: u16,
    y0: u16,
    width: u16,
    height: u16,
    back: Side,
}

impl Rect {
    fn cells(self) -> impl Iterator<Item = Cell> {
        (self.y0..self.y0 + self.height)
            .flat_map(move |y| (self.x0..self.x0 + self.width).map(move |x| Cell::new(x, y)))
    }

    /// The cells along the given side of the rectangle.
    fn edge(self, side: Side) -> Vec<Cell> {
        self.cells()
            .filter(|c| match side {
                Side::North => c.y == self.y0,
                Side::South => c.y == self.y0 + self.height - 1,
                Side::West => c.x == self.x0,
                Side::East => c.x == self.x0 + self.width - 1,
            })
            .collect()
    }
}

fn perpendicular(side: Side) -> [Side; 2] {
    match side {
        Side::North | Side::South => [Side::West, Side::East],
        Side::East | Side::West => [Side::North, Side::South],
    }
}

fn chebyshev(a: Cell, b: Cell) -> u16 {
    a.x.abs_diff(b.x).max(a.y.abs_diff(b.y))
}

fn side_bit(side: Side) -> u8 {
    1 << side as u8
}

/// Mutable state of one attempt. Per-cell vectors are `[height * width]`, row-major.
struct SceneBuilder {
    width: u16,
    height: u16,
    inside: Vec<bool>,
    /// Index into `objects` of the furniture on each cell.
    furniture: Vec<Option<u32>>,
    /// Free floor that furniture may never take: around the door.
    door_zone: Vec<bool>,
    /// Free floor in front of a counter run (only the run's own end piece, the
    /// Fridge, may take it).
    aisle: Vec<bool>,
    /// Counter run cells no entry has claimed yet (blocked while furniture is placed).
    unclaimed_run: Vec<bool>,
    runs: Vec<CounterRun>,
    /// Bitmask of wall faces taken, per cell ([`side_bit`]).
    faces_taken: Vec<u8>,
    surface_taken: Vec<bool>,
    /// The agent's region, computed after the furniture pass.
    region: Vec<bool>,
    /// Cells of every placed instance, per class index (furniture: all its cells;
    /// wall objects: the cell they hang from; small objects: their cell).
    anchors: Vec<Vec<Cell>>,
    objects: Vec<Object>,
    door_cell: Cell,
}

impl SceneBuilder {
    fn new(prior: &FootprintPrior, rng: &mut ChaCha8Rng) -> SceneBuilder {
        let width = rng.random_range(prior.width.clone());
        let height = rng.random_range(prior.height.clone());
        let n = width as usize * height as usize;
        let mut inside = vec![true; n];
        if rng.random_bool(prior.l_shape_probability) {
            let notch_w = (width * rng.random_range(prior.notch_percent.clone()) / 100).max(1);
            let notch_h = (height * rng.random_range(prior.notch_percent.clone()) / 100).max(1);
            let (east, south) = (rng.random_bool(0.5), rng.random_bool(0.5));
            let xs = if east {
                width - notch_w..width
            } else {
                0..notch_w
            };
            let ys = if south {
                height - notch_h..height
            } else {
                0..notch_h
            };
            for y in ys {
                for x in xs.clone() {
                    inside[y as usize * width as usize + x as usize] = false;
                }
            }
        }
        SceneBuilder {
            width,
            height,
            inside,
            furniture: vec![None; n],
            door_zone: vec![false; n],
            aisle: vec![false; n],
            unclaimed_run: vec![false; n],
            runs: Vec::new(),
            faces_taken: vec![0; n],
            surface_taken: vec![false; n],
            region: vec![false; n],
            anchors: vec![Vec::new(); NUM_CLASSES],
            objects: Vec::new(),
            door_cell: Cell::new(0, 0),
        }
    }

    fn idx(&self, c: Cell) -> usize {
        c.y as usize * self.width as usize + c.x as usize
    }

    fn all_cells(&self) -> impl Iterator<Item = Cell> + use<> {
        let (w, h) = (self.width, self.height);
        (0..h).flat_map(move |y| (0..w).map(move |x| Cell::new(x, y)))
    }

    fn neighbour(&self, c: Cell, side: Side) -> Option<Cell> {
        let (dx, dy) = side.delta();
        c.offset(dx, dy, self.width, self.height)
    }

    fn is_inside(&self, c: Cell) -> bool {
        self.inside[self.idx(c)]
    }

    /// The face `side` of inside cell `c` is a wall face.
    fn is_wall_face(&self, c: Cell, side: Side) -> bool {
        self.is_inside(c) && self.neighbour(c, side).is_none_or(|n| !self.is_inside(n))
    }

    /// Free floor while furniture is being placed: inside, no furniture, not an
    /// unclaimed counter cell.
    fn is_free(&self, c: Cell) -> bool {
        let i = self.idx(c);
        self.inside[i] && self.furniture[i].is_none() && !self.unclaimed_run[i]
    }

    fn touches_free(&self, c: Cell) -> bool {
        Side::ALL
            .iter()
            .any(|&s| self.neighbour(c, s).is_some_and(|n| self.is_free(n)))
    }

    fn class_at(&self, c: Cell) -> Option<Class> {
        self.furniture[self.idx(c)].map(|o| self.objects[o as usize].class)
    }

    fn distance_to(&self, c: Cell, classes: &[Class]) -> Option<u16> {
        classes
            .iter()
            .flat_map(|class| &self.anchors[class.index()])
            .map(|&a| chebyshev(a, c))
            .min()
    }

    fn push_object(&mut self, class: Class, placement: Placement) {
        let object = self.objects.len() as u32;
        match &placement {
            Placement::Furniture { cells } => {
                for &c in cells {
                    let i = self.idx(c);
                    self.furniture[i] = Some(object);
                    self.unclaimed_run[i] = false;
                }
                self.anchors[class.index()].extend(cells);
            }
            Placement::Wall { cell, side } => {
                let i = self.idx(*cell);
                self.faces_taken[i] |= side_bit(*side);
                self.anchors[class.index()].push(*cell);
            }
            Placement::Surface { cell } => {
                let i = self.idx(*cell);
                self.surface_taken[i] = true;
                self.anchors[class.index()].push(*cell);
            }
        }
        self.objects.push(Object { class, placement });
    }

    // --- Door and counter runs --------------------------------------------------

    fn wall_faces(&self) -> Vec<(Cell, Side)> {
        self.all_cells()
            .flat_map(|c| Side::ALL.map(|s| (c, s)))
            .filter(|&(c, s)| self.is_wall_face(c, s))
            .collect()
    }

    fn place_door(&mut self, table: &RoomPriors, rng: &mut ChaCha8Rng) -> Option<()> {
        let faces = self.wall_faces();
        let &(cell, side) = faces.get(rng.random_range(0..faces.len().max(1)))?;
        self.door_cell = cell;
        let reach = table.door_clearance;
        for c in self.all_cells() {
            if chebyshev(c, cell) <= reach {
                let i = self.idx(c);
                self.door_zone[i] = self.inside[i];
            }
        }
        self.push_object(Door, Placement::Wall { cell, side });
        Some(())
    }

    /// Maximal straight lines of cells with a wall across `side`, per side.
    fn wall_stretches(&self) -> Vec<(Side, Vec<Cell>)> {
        let mut stretches = Vec::new();
        for side in Side::ALL {
            let horizontal = matches!(side, Side::North | Side::South);
            let (lines, length) = if horizontal {
                (self.height, self.width)
            } else {
                (self.width, self.height)
            };
            for line in 0..lines {
                let mut current: Vec<Cell> = Vec::new();
                for along in 0..length {
                    let c = if horizontal {
                        Cell::new(along, line)
                    } else {
                        Cell::new(line, along)
                    };
                    if self.is_wall_face(c, side) {
                        current.push(c);
                    } else if !current.is_empty() {
                        stretches.push((side, std::mem::take(&mut current)));
                    }
                }
                if !current.is_empty() {
                    stretches.push((side, current));
                }
            }
        }
        stretches
    }

    fn lay_counter_runs(&mut self, prior: &CounterPrior, rng: &mut ChaCha8Rng) {
        let wanted = rng.random_range(prior.runs.clone()) as usize;
        let min_length = *prior.length.start() as usize;
        let mut stretches = self.wall_stretches();
        stretches.shuffle(rng);
        for (wall, stretch) in stretches {
            if self.runs.len() == wanted {
                break;
            }
            // Usable pieces of the stretch: cells neither near the door nor taken.
            let usable = |c: &Cell| {
                let i = self.idx(*c);
                self.is_free(*c) && !self.door_zone[i] && !self.aisle[i]
            };
            let pieces: Vec<&[Cell]> = stretch
                .split(|c| !usable(c))
                .filter(|p| p.len() >= min_length)
                .collect();
            let Some(piece) = pieces.get(rng.random_range(0..pieces.len().max(1))) else {
                continue;
            };
            let length = (rng.random_range(prior.length.clone()) as usize).min(piece.len());
            let start = rng.random_range(0..=piece.len() - length);
            let cells = piece[start..start + length].to_vec();
            let front: Vec<Cell> = cells
                .iter()
                .filter_map(|&c| self.neighbour(c, opposite(wall)))
                .collect();
            // The aisle in front must be free floor that is not already someone's
            // counter; then the floor must stay connected.
            if front.len() != cells.len() || front.iter().any(|&f| !self.is_free(f)) {
                continue;
            }
            for &c in &cells {
                let i = self.idx(c);
                self.unclaimed_run[i] = true;
            }
            if !self.floor_is_connected() || !self.everything_touches_floor() {
                for &c in &cells {
                    let i = self.idx(c);
                    self.unclaimed_run[i] = false;
                }
                continue;
            }
            for &f in &front {
                let i = self.idx(f);
                self.aisle[i] = true;
            }
            self.runs.push(CounterRun { wall, cells });
        }
    }

    // --- Connectivity -------------------------------------------------------------

    /// All free floor is one 4-connected region (for the agent's moves, which cut no
    /// corners, 4-connectivity is exactly reachability).
    fn floor_is_connected(&self) -> bool {
        let total = self.all_cells().filter(|&c| self.is_free(c)).count();
        let Some(start) = self.all_cells().find(|&c| self.is_free(c)) else {
            return false;
        };
        let mut seen = vec![false; self.inside.len()];
        let mut stack = vec![start];
        seen[self.idx(start)] = true;
        let mut reached = 1;
        while let Some(c) = stack.pop() {
            for side in Side::ALL {
                if let Some(n) = self.neighbour(c, side)
                    && self.is_free(n)
                    && !seen[self.idx(n)]
                {
                    seen[self.idx(n)] = true;
                    reached += 1;
                    stack.push(n);
                }
            }
        }
        reached == total
    }

    /// Every furniture piece and every unclaimed counter cell has free floor beside
    /// it, so the agent can get next to it.
    fn everything_touches_floor(&self) -> bool {
        let pieces_ok = self.objects.iter().all(|o| match &o.placement {
            Placement::Furniture { cells } => cells.iter().any(|&c| self.touches_free(c)),
            _ => true,
        });
        pieces_ok
            && self
                .all_cells()
                .filter(|&c| self.unclaimed_run[self.idx(c)])
                .all(|c| self.touches_free(c))
    }

    /// Places furniture on `cells` if the floor stays connected and accessible;
    /// otherwise leaves the scene unchanged and returns false.
    fn try_furniture(&mut self, class: Class, cells: Vec<Cell>) -> bool {
        let object = self.objects.len() as u32;
        let saved_run: Vec<bool> = cells
            .iter()
            .map(|&c| self.unclaimed_run[self.idx(c)])
            .collect();
        for &c in &cells {
            let i = self.idx(c);
            self.furniture[i] = Some(object);
            self.unclaimed_run[i] = false;
        }
        // Count the new piece in the accessibility check.
        self.objects.push(Object {
            class,
            placement: Placement::Furniture {
                cells: cells.clone(),
            },
        });
        let ok = self.floor_is_connected() && self.everything_touches_floor();
        self.objects.pop();
        for (&c, &was_run) in cells.iter().zip(&saved_run) {
            let i = self.idx(c);
            self.furniture[i] = None;
            self.unclaimed_run[i] = was_run;
        }
        if ok {
            self.push_object(class, Placement::Furniture { cells });
        }
        ok
    }

    // --- Entries --------------------------------------------------------------------

    /// Rolls an entry's presence and instance count: `None` when absent.
    fn roll(entry: &PlacementPrior, rng: &mut ChaCha8Rng) -> Option<u8> {
        if !rng.random_bool(entry.presence) {
            return None;
        }
        Some(rng.random_range(entry.count.clone()))
    }

    /// Places up to `count` instances of `entry`, each at a spot drawn among those
    /// that still have a candidate. A [`Spot::RunPieces`] entry fills the runs once.
    fn place_instances(&mut self, entry: &PlacementPrior, count: u8, rng: &mut ChaCha8Rng) {
        for _ in 0..count {
            let mut open: Vec<usize> = (0..entry.spots.len()).collect();
            while let Some(choice) = self.draw_spot(entry, &open, rng) {
                if self.place_at(entry.class, &entry.spots[choice].spot, rng) {
                    break;
                }
                open.retain(|&s| s != choice);
            }
            if entry
                .spots
                .iter()
                .any(|s| matches!(s.spot, Spot::RunPieces { .. }))
            {
                break;
            }
        }
    }

    /// Draws one of the `open` spots in proportion to its weight.
    fn draw_spot(
        &self,
        entry: &PlacementPrior,
        open: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Option<usize> {
        let total: f64 = open.iter().map(|&s| entry.spots[s].weight.max(0.0)).sum();
        if total <= 0.0 {
            return None;
        }
        let mut pick = rng.random::<f64>() * total;
        for &s in open {
            let weight = entry.spots[s].weight.max(0.0);
            if pick < weight {
                return Some(s);
            }
            pick -= weight;
        }
        open.iter()
            .rev()
            .find(|&&s| entry.spots[s].weight > 0.0)
            .copied()
    }

    /// Places one instance at `spot`; false when the spot has no usable candidate.
    fn place_at(&mut self, class: Class, spot: &Spot, rng: &mut ChaCha8Rng) -> bool {
        match spot {
            Spot::RunPieces { along, share } => {
                self.fill_runs(class, along, *share, rng);
                true
            }
            Spot::Wall
            | Spot::WallAbove { .. }
            | Spot::WallNear { .. }
            | Spot::WallFacing { .. } => {
                let faces: Vec<(Cell, Side)> = self
                    .visible_wall_faces()
                    .into_iter()
                    .filter(|&(c, s)| self.wall_face_matches(c, s, spot))
                    .collect();
                let Some(&(cell, side)) = faces.get(rng.random_range(0..faces.len().max(1))) else {
                    return false;
                };
                self.push_object(class, Placement::Wall { cell, side });
                true
            }
            Spot::Surface { .. } | Spot::SurfaceNear { .. } | Spot::SurfaceFacing { .. } => {
                let cells: Vec<Cell> = self
                    .all_cells()
                    .filter(|&c| self.surface_matches(c, spot))
                    .collect();
                let Some(&cell) = cells.get(rng.random_range(0..cells.len().max(1))) else {
                    return false;
                };
                self.push_object(class, Placement::Surface { cell });
                true
            }
            _ => {
                let mut candidates = self.furniture_candidates(spot, rng);
                candidates.shuffle(rng);
                candidates
                    .into_iter()
                    .take(FURNITURE_TRIES)
                    .any(|cells| self.try_furniture(class, cells))
            }
        }
    }

    // --- Furniture candidates -------------------------------------------------------

    fn furniture_candidates(&self, spot: &Spot, rng: &mut ChaCha8Rng) -> Vec<Vec<Cell>> {
        match spot {
            Spot::RunEnd { size } => self.run_end_candidates(size, rng),
            Spot::InRun { beside } => self.in_run_candidates(beside),
            Spot::AgainstWall { size } => self
                .wall_rects(size, rng)
                .into_iter()
                .map(|r| r.cells().collect())
                .collect(),
            Spot::Corner { size } => self
                .wall_rects(size, rng)
                .into_iter()
                .filter(|&r| {
                    perpendicular(r.back)
                        .iter()
                        .any(|&end| r.edge(end).iter().all(|&c| self.is_wall_face(c, end)))
                })
                .map(|r| r.cells().collect())
                .collect(),
            Spot::Beside {
                of,
                against_wall,
                size,
            } => {
                let rects = if *against_wall {
                    self.wall_rects(size, rng)
                } else {
                    self.free_rects(size, rng, false)
                };
                rects
                    .into_iter()
                    .filter(|&r| {
                        r.cells().any(|c| {
                            Side::ALL.iter().any(|&s| {
                                self.neighbour(c, s)
                                    .and_then(|n| self.class_at(n))
                                    .is_some_and(|k| of.contains(&k))
                            })
                        })
                    })
                    .map(|r| r.cells().collect())
                    .collect()
            }
            Spot::Facing { of, size } => self
                .wall_rects(size, rng)
                .into_iter()
                .filter(|&r| {
                    r.edge(r.back)
                        .iter()
                        .any(|&c| self.faces_any(c, r.back, of))
                })
                .map(|r| r.cells().collect())
                .collect(),
            Spot::FreeStanding { near, within, size } => self
                .free_rects(size, rng, true)
                .into_iter()
                .filter(|&r| {
                    near.is_empty()
                        || r.cells()
                            .filter_map(|c| self.distance_to(c, near))
                            .min()
                            .is_some_and(|d| d <= *within)
                })
                .map(|r| r.cells().collect())
                .collect(),
            _ => Vec::new(),
        }
    }

    /// A cell can take general furniture: free floor, not near the door, not in
    /// front of a counter.
    fn can_furnish(&self, c: Cell) -> bool {
        let i = self.idx(c);
        self.is_free(c) && !self.door_zone[i] && !self.aisle[i]
    }

    fn rect_at(&self, x0: u16, y0: u16, width: u16, height: u16, back: Side) -> Option<Rect> {
        (x0 + width <= self.width && y0 + height <= self.height).then_some(Rect {
            x0,
            y0,
            width,
            height,
            back,
        })
    }

    /// Rectangles of a drawn size with their back against a wall, every cell
    /// furnishable.
    fn wall_rects(&self, size: &Size, rng: &mut ChaCha8Rng) -> Vec<Rect> {
        let along = rng.random_range(size.along.clone());
        let depth = rng.random_range(size.depth.clone());
        let mut rects = Vec::new();
        for back in Side::ALL {
            let (w, h) = match back {
                Side::North | Side::South => (along, depth),
                Side::East | Side::West => (depth, along),
            };
            for c in self.all_cells() {
                let Some(r) = self.rect_at(c.x, c.y, w, h, back) else {
                    continue;
                };
                if r.cells().all(|c| self.can_furnish(c))
                    && r.edge(back).iter().all(|&c| self.is_wall_face(c, back))
                {
                    rects.push(r);
                }
            }
        }
        rects
    }

    /// Rectangles of a drawn size in either orientation, every cell furnishable;
    /// with `ring`, away from the walls and with free floor all around.
    fn free_rects(&self, size: &Size, rng: &mut ChaCha8Rng, ring: bool) -> Vec<Rect> {
        let along = rng.random_range(size.along.clone());
        let depth = rng.random_range(size.depth.clone());
        let shapes = if along == depth {
            vec![(along, depth)]
        } else {
            vec![(along, depth), (depth, along)]
        };
        let mut rects = Vec::new();
        for (w, h) in shapes {
            for c in self.all_cells() {
                let Some(r) = self.rect_at(c.x, c.y, w, h, Side::North) else {
                    continue;
                };
                if !r.cells().all(|c| self.can_furnish(c)) {
                    continue;
                }
                if ring && !self.ring_is_free(r) {
                    continue;
                }
                rects.push(r);
            }
        }
        rects
    }

    /// Every cell around `r` (8 neighbours) is inside free floor.
    fn ring_is_free(&self, r: Rect) -> bool {
        let (x0, y0) = (r.x0 as i32 - 1, r.y0 as i32 - 1);
        let (x1, y1) = (r.x0 as i32 + r.width as i32, r.y0 as i32 + r.height as i32);
        (y0..=y1).all(|y| {
            (x0..=x1).all(|x| {
                let interior = x > x0 && x < x1 && y > y0 && y < y1;
                interior
                    || (x >= 0
                        && y >= 0
                        && x < self.width as i32
                        && y < self.height as i32
                        && self.is_free(Cell::new(x as u16, y as u16)))
            })
        })
    }

    fn run_end_candidates(&self, size: &Size, rng: &mut ChaCha8Rng) -> Vec<Vec<Cell>> {
        let along = rng.random_range(size.along.clone()) as usize;
        let depth = rng.random_range(size.depth.clone());
        let mut candidates = Vec::new();
        for run in &self.runs {
            if run.cells.len() <= along {
                continue;
            }
            let ends = [&run.cells[..along], &run.cells[run.cells.len() - along..]];
            for end in ends {
                if end.iter().any(|&c| !self.unclaimed_run[self.idx(c)]) {
                    continue;
                }
                let mut cells = end.to_vec();
                let inward = opposite(run.wall);
                let mut ok = true;
                for &c in end {
                    let mut at = c;
                    for _ in 1..depth {
                        match self.neighbour(at, inward) {
                            Some(n) if self.is_free(n) && !self.door_zone[self.idx(n)] => {
                                cells.push(n);
                                at = n;
                            }
                            _ => ok = false,
                        }
                    }
                }
                if ok {
                    candidates.push(cells);
                }
            }
        }
        candidates
    }

    fn in_run_candidates(&self, beside: &[Class]) -> Vec<Vec<Cell>> {
        let mut candidates = Vec::new();
        for run in &self.runs {
            for (k, &c) in run.cells.iter().enumerate() {
                if !self.unclaimed_run[self.idx(c)] {
                    continue;
                }
                let unclaimed = |j: usize| {
                    run.cells
                        .get(j)
                        .is_some_and(|&n| self.unclaimed_run[self.idx(n)])
                };
                // Leave counter beside it (for the StoveKnob, the soap).
                let has_counter_beside = (k > 0 && unclaimed(k - 1)) || unclaimed(k + 1);
                if !has_counter_beside {
                    continue;
                }
                let touches = beside.is_empty()
                    || Side::ALL.iter().any(|&s| {
                        self.neighbour(c, s)
                            .and_then(|n| self.class_at(n))
                            .is_some_and(|k| beside.contains(&k))
                    });
                if touches {
                    candidates.push(vec![c]);
                }
            }
        }
        candidates
    }

    /// Splits every run's unclaimed stretches into pieces and claims each with
    /// probability `share`.
    fn fill_runs(
        &mut self,
        class: Class,
        along: &RangeInclusive<u16>,
        share: f64,
        rng: &mut ChaCha8Rng,
    ) {
        let stretches: Vec<Vec<Cell>> = self
            .runs
            .iter()
            .flat_map(|run| {
                run.cells
                    .split(|&c| !self.unclaimed_run[self.idx(c)])
                    .filter(|s| !s.is_empty())
                    .map(<[Cell]>::to_vec)
                    .collect::<Vec<_>>()
            })
            .collect();
        for stretch in stretches {
            let mut start = 0;
            while start < stretch.len() {
                let length = (rng.random_range(along.clone()) as usize).min(stretch.len() - start);
                let piece = stretch[start..start + length].to_vec();
                start += length;
                if rng.random_bool(share) {
                    self.push_object(class, Placement::Furniture { cells: piece });
                }
            }
        }
    }

    /// Ends the furniture pass: unclaimed counter cells become floor, the agent's
    /// region is computed, and every piece of furniture must touch it.
    fn finish_furniture(&mut self) -> Option<()> {
        self.unclaimed_run.iter_mut().for_each(|r| *r = false);
        let scene_cells = self.region_cells();
        for c in scene_cells {
            let i = self.idx(c);
            self.region[i] = true;
        }
        let all_reachable = self.objects.iter().all(|o| match &o.placement {
            Placement::Furniture { cells } => cells.iter().any(|&c| self.touches_region(c)),
            _ => true,
        });
        all_reachable.then_some(())
    }

    fn region_cells(&self) -> Vec<Cell> {
        let mut seen = vec![false; self.inside.len()];
        let mut best: Vec<Cell> = Vec::new();
        for start in self.all_cells() {
            if !self.is_free(start) || seen[self.idx(start)] {
                continue;
            }
            let mut members = vec![start];
            seen[self.idx(start)] = true;
            let mut k = 0;
            while k < members.len() {
                let c = members[k];
                k += 1;
                for side in Side::ALL {
                    if let Some(n) = self.neighbour(c, side)
                        && self.is_free(n)
                        && !seen[self.idx(n)]
                    {
                        seen[self.idx(n)] = true;
                        members.push(n);
                    }
                }
            }
            if members.len() > best.len() {
                best = members;
            }
        }
        best
    }

    fn in_region(&self, c: Cell) -> bool {
        self.region[self.idx(c)]
    }

    fn touches_region(&self, c: Cell) -> bool {
        Side::ALL
            .iter()
            .any(|&s| self.neighbour(c, s).is_some_and(|n| self.in_region(n)))
    }

    // --- Wall and surface candidates ---------------------------------------------

    /// Free wall faces the agent can see from its region: the face's cell is in the
    /// region, or it is furniture with a region cell in front of it or beside it
    /// along the wall (a painting above a one-cell-deep sofa end).
    fn visible_wall_faces(&self) -> Vec<(Cell, Side)> {
        self.wall_faces()
            .into_iter()
            .filter(|&(c, s)| self.faces_taken[self.idx(c)] & side_bit(s) == 0)
            .filter(|&(c, s)| {
                self.in_region(c)
                    || (self.furniture[self.idx(c)].is_some()
                        && std::iter::once(opposite(s))
                            .chain(perpendicular(s))
                            .any(|d| self.neighbour(c, d).is_some_and(|n| self.in_region(n))))
            })
            .collect()
    }

    fn wall_face_matches(&self, c: Cell, side: Side, spot: &Spot) -> bool {
        match spot {
            Spot::Wall => true,
            Spot::WallAbove { of } => self.class_at(c).is_some_and(|k| of.contains(&k)),
            Spot::WallNear { of, within } => self.distance_to(c, of).is_some_and(|d| d <= *within),
            Spot::WallFacing { of } => self.faces_any(c, side, of),
            _ => false,
        }
    }

    fn surface_matches(&self, c: Cell, spot: &Spot) -> bool {
        let Some(support) = self.class_at(c) else {
            return false;
        };
        let i = self.idx(c);
        if !support.info().surface || self.surface_taken[i] || !self.touches_region(c) {
            return false;
        }
        let on_ok = |on: &[Class]| on.is_empty() || on.contains(&support);
        match spot {
            Spot::Surface { on } => on_ok(on),
            Spot::SurfaceNear { on, of, within } => {
                on_ok(on) && self.distance_to(c, of).is_some_and(|d| d <= *within)
            }
            Spot::SurfaceFacing { on, of } => {
                on_ok(on)
                    && Side::ALL
                        .iter()
                        .any(|&s| self.is_wall_face(c, s) && self.faces_any(c, s, of))
            }
            _ => false,
        }
    }

    /// Something of the `of` classes is in front of the wall face `side` of `c`.
    fn faces_any(&self, c: Cell, side: Side, of: &[Class]) -> bool {
        let at = (c.x as i32, c.y as i32);
        of.iter()
            .flat_map(|k| &self.anchors[k.index()])
            .any(|t| priors::facing(at, side.delta(), (t.x as i32, t.y as i32)))
    }

    fn into_scene(self, room: RoomType, index: u32, seed: u64) -> Scene {
        let footprint = (0..self.height)
            .map(|y| {
                (0..self.width)
                    .map(|x| {
                        if self.is_inside(Cell::new(x, y)) {
                            '.'
                        } else {
                            '#'
                        }
                    })
                    .collect()
            })
            .collect();
        Scene {
            room,
            index,
            seed,
            width: self.width,
            height: self.height,
            footprint,
            objects: self.objects,
        }
    }
}

fn opposite(side: Side) -> Side {
    match side {
        Side::North => Side::South,
        Side::East => Side::West,
        Side::South => Side::North,
        Side::West => Side::East,
    }
}
