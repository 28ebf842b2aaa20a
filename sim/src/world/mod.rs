//! A scene compiled into lookup tables, so that an environment step is a handful of
//! array reads: the agent's region, the move graph, which target categories are
//! visible from each state, each state's observation frame and noiseless detector
//! scores, and shortest-path distances to every present category.
//!
//! # Model of the world
//! - **Blocked cells**: outside the footprint (walls, and everything off the grid) and
//!   furniture cells. Free floor = inside and not furniture.
//! - **Region**: the largest connected component of free floor under the move graph
//!   (everything the agent can reach); ties are broken by the component holding the
//!   lowest cell in `Cell` order (smallest `(x, y)`, as the generator does).
//!   [`World::region_cells`] lists it in row-major order.
//! - **Pose**: cell + heading `0..8`, heading 0 = north (`y - 1`), clockwise, 45 degrees
//!   each: offsets N(0,-1) NE(1,-1) E(1,0) SE(1,1) S(0,1) SW(-1,1) W(-1,0) NW(-1,-1).
//!   RotateRight = heading + 1. State index = `8 * rank(cell in region) + heading`.
//! - **Moves**: MoveAhead / MoveBack step along +/- the heading offset; a diagonal
//!   move needs both orthogonal neighbours free (no corner cutting); a blocked move
//!   leaves the state unchanged. The move graph is symmetric (MoveAhead from `a` to
//!   `b` iff MoveBack from `b` to `a`; the rotations invert each other).
//! - **Visibility** of a target category from a state: some instance has an anchor
//!   within `visibility_m` (Euclidean, metres, inclusive) of the eye (the cell
//!   centre), within `fov_deg / 2` of the heading direction (inclusive), and the
//!   segment from the eye to the anchor crosses no blocked cell except the anchor's
//!   own cell (for a wall object: the inside cell it hangs from, which may be low
//!   furniture, e.g. a painting above a sofa). Anchors: furniture -> every occupied
//!   cell's centre; surface object -> its cell's centre; wall object -> the midpoint
//!   of its face.
//! - **Line of sight** is an exact grid traversal (Amanatides-Woo in integer
//!   half-cell coordinates, so there is no rounding). A cell counts as crossed when
//!   the segment passes through its interior. When the segment passes exactly
//!   through a grid corner, the two cells it grazes there occlude only if *both*
//!   are blocked (a diagonal crack between two blocked cells is closed, one blocked
//!   cell touched at its corner does not hide what is behind it). The segment ends
//!   at the anchor, so the cell beyond a wall object's face is never entered.
//! - **Frame**: `num_rays` rays evenly across the field of view, left to right, at
//!   angles `heading + (fov / 2) * (2i + 1 - R) / R`, marched from the eye to the first
//!   blocked cell within `ray_range_m`. Per ray, `2A + 1` floats: the appearance of
//!   what it hit (the furniture instance; for a wall cell the wall object on the
//!   entered face if any, else the `Wall` prototype), the appearance of the item on it
//!   (the small object on a furniture cell, else a wall object hanging from that
//!   furniture cell, else zeros; nothing for walls), and the hit distance divided by
//!   `ray_range_m`. A ray that hits nothing in range reports zeros and depth 1.
//! - **Recognition range** (world v2): a thing's identity shows only within its
//!   range (`small_recognition_m` for surface and wall objects,
//!   `furniture_recognition_m` for furniture). Beyond it the ray shows a blurred view:
//!   zeros for a surface object, bare wall for a wall object, the family mean for
//!   furniture; depth and geometry stay exact to the wall.
//! - **Detector** (the stand-in for ImageNet scores): for each detector class `k`,
//!   `max over rays and over the recognised hit/item slots of similarity(seen,
//!   prototype_k) * exp(-distance_m / DETECTOR_FALLOFF_M)`, in `[0, 1]`. The
//!   environment adds noise, which is all a detector reports of unrecognised things.
//! - **Shortest paths**: per present category, a multi-source BFS from its success
//!   states (those that see it); distance without stop = actions until the target is
//!   visible, with stop = that + 1. Episode start states for a category are region
//!   states that do not see it and are at least `min_start_actions` (of the room
//!   type) actions from seeing it.

use crate::action::Action;
use crate::catalog::{Class, NUM_CATEGORIES, RoomType};
use crate::scene::{CELL_SIZE_M, Cell, Placement, Scene, Side};
use crate::validate::SceneError;
use std::collections::VecDeque;

use perception::Perception;

mod config;
mod perception;
mod rays;

pub use config::{
    MinStartActions, V2_FAMILY_WEIGHT, V2_FURNITURE_RECOGNITION_M, V2_MIN_START_ACTIONS,
    V2_SMALL_RECOGNITION_M, WorldConfig, WorldVersion,
};
pub use rays::RayRecord;

/// Number of headings: 45-degree turns *(paper: rotation 45)*.
pub const NUM_HEADINGS: usize = 8;

/// Grid offset `(dx, dy)` of one step along each heading, heading 0 = north.
pub const HEADING_OFFSETS: [(i32, i32); NUM_HEADINGS] = [
    (0, -1),
    (1, -1),
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
];

/// Distance over which detector confidence falls by a factor e: things across a
/// kitchen (~3 m) still register, but much weaker than things at arm's length.
pub const DETECTOR_FALLOFF_M: f32 = 3.0;

/// Unreachable marker in the distance tables.
const NO_PATH: u16 = u16::MAX;
/// Marker for "no object" in per-cell lookup tables.
const NONE: u32 = u32::MAX;

/// Where the agent is and which way it faces.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Pose {
    pub cell: Cell,
    /// `0..8`, 0 = north, clockwise in 45-degree steps.
    pub heading: u8,
}

/// The part of compiling that can fail: the grid, the agent's region and which
/// categories each of its states sees.
struct Sighted {
    grid: Grid,
    region_cells: Vec<Cell>,
    cell_rank: Vec<u32>,
    /// Per state, a bit per category visible from it.
    visible: Vec<u64>,
    /// Categories with an instance in the scene, sorted.
    categories_present: Vec<Class>,
}

fn sight(scene: &Scene, cfg: &WorldConfig) -> Result<Sighted, SceneError> {
    cfg.check()?;
    crate::validate::validate(scene)?;
    let grid = Grid::build(scene)?;
    let (region_cells, cell_rank) = largest_region(&grid);
    if region_cells.is_empty() {
        return Err(SceneError::NoFloor);
    }
    let anchors = target_anchors(scene, &grid);
    let visible = visibility_masks(&region_cells, &anchors, &grid, cfg);
    let mut categories_present: Vec<Class> = scene
        .objects
        .iter()
        .map(|o| o.class)
        .filter(|c| c.is_category())
        .collect();
    categories_present.sort();
    categories_present.dedup();
    for class in &categories_present {
        let bit = 1u64 << class.index();
        if !visible.iter().any(|m| m & bit != 0) {
            return Err(SceneError::UnreachableTarget { class: *class });
        }
    }
    Ok(Sighted {
        grid,
        region_cells,
        cell_rank,
        visible,
        categories_present,
    })
}

/// What a ray ran into.
#[derive(Copy, Clone, Debug, PartialEq)]
enum RayHit {
    /// Nothing blocking within range.
    Nothing,
    /// A wall (outside cell); `entity` is the wall object on the entered face or the
    /// bare-wall entity.
    Wall { entity: u32, distance_cells: f32 },
    /// A furniture cell; `item` is what sits on / hangs from it.
    Furniture {
        entity: u32,
        item: Option<u32>,
        distance_cells: f32,
    },
}

/// The static grid: what occupies each cell, row-major `[height * width]`.
struct Grid {
    width: i32,
    height: i32,
    /// Outside the footprint or furniture.
    blocked: Vec<bool>,
    /// Object index of the furniture on the cell, or [`NONE`].
    furniture: Vec<u32>,
    /// Object index of the small object on the cell, or [`NONE`].
    surface_item: Vec<u32>,
    /// Object index of the wall object on each face (Side order N, E, S, W), or [`NONE`].
    wall_object: Vec<[u32; 4]>,
}

fn side_slot(side: Side) -> usize {
    match side {
        Side::North => 0,
        Side::East => 1,
        Side::South => 2,
        Side::West => 3,
    }
}

impl Grid {
    fn build(scene: &Scene) -> Result<Grid, SceneError> {
        let (width, height) = (scene.width as i32, scene.height as i32);
        if scene.footprint.len() != scene.height as usize
            || scene
                .footprint
                .iter()
                .any(|row| row.len() != scene.width as usize)
        {
            return Err(SceneError::Footprint(format!(
                "expected {} rows of {} characters",
                scene.height, scene.width
            )));
        }
        let n = (width * height) as usize;
        let mut grid = Grid {
            width,
            height,
            blocked: vec![true; n],
            furniture: vec![NONE; n],
            surface_item: vec![NONE; n],
            wall_object: vec![[NONE; 4]; n],
        };
        for y in 0..height {
            for x in 0..width {
                let inside = scene.is_inside(Cell::new(x as u16, y as u16));
                grid.blocked[(y * width + x) as usize] = !inside;
            }
        }
        for (index, object) in scene.objects.iter().enumerate() {
            let off_grid = |cell: Cell| SceneError::OffGrid {
                object: index,
                class: object.class,
                cell,
            };
            match &object.placement {
                Placement::Furniture { cells } => {
                    for &cell in cells {
                        let i = grid.index(cell).ok_or_else(|| off_grid(cell))?;
                        grid.blocked[i] = true;
                        grid.furniture[i] = index as u32;
                    }
                }
                Placement::Wall { cell, side } => {
                    let i = grid.index(*cell).ok_or_else(|| off_grid(*cell))?;
                    grid.wall_object[i][side_slot(*side)] = index as u32;
                }
                Placement::Surface { cell } => {
                    let i = grid.index(*cell).ok_or_else(|| off_grid(*cell))?;
                    grid.surface_item[i] = index as u32;
                }
            }
        }
        Ok(grid)
    }

    fn index(&self, cell: Cell) -> Option<usize> {
        self.index_xy(cell.x as i32, cell.y as i32)
    }

    fn index_xy(&self, x: i32, y: i32) -> Option<usize> {
        (x >= 0 && y >= 0 && x < self.width && y < self.height)
            .then(|| (y * self.width + x) as usize)
    }

    /// Off-grid cells are blocked (the grid edge is a wall).
    fn is_blocked(&self, x: i32, y: i32) -> bool {
        self.index_xy(x, y).is_none_or(|i| self.blocked[i])
    }

    /// Where a move along `heading` from `(x, y)` lands, if it is allowed.
    fn move_target(&self, x: i32, y: i32, heading: usize) -> Option<(i32, i32)> {
        let (dx, dy) = HEADING_OFFSETS[heading];
        let (nx, ny) = (x + dx, y + dy);
        if self.is_blocked(nx, ny) {
            return None;
        }
        if dx != 0 && dy != 0 && (self.is_blocked(x + dx, y) || self.is_blocked(x, y + dy)) {
            return None;
        }
        Some((nx, ny))
    }

    /// Exact line of sight from `from` to `to`, both in half-cell units (cell `(x, y)`
    /// spans `[2x, 2x + 2]`); `from` must be a cell centre. Cells in `allowed` (grid
    /// indices) do not occlude. See the module docs for the corner rule.
    fn line_of_sight(&self, from: (i32, i32), to: (i32, i32), allowed: [usize; 2]) -> bool {
        let opaque = |x: i32, y: i32| match self.index_xy(x, y) {
            None => true,
            Some(i) => self.blocked[i] && !allowed.contains(&i),
        };
        let (dx, dy) = (to.0 - from.0, to.1 - from.1);
        let (sx, sy) = (dx.signum(), dy.signum());
        let (adx, ady) = (dx.abs() as i64, dy.abs() as i64);
        let (mut cx, mut cy) = (from.0.div_euclid(2), from.1.div_euclid(2));
        // Distance (half-cell units, along each axis) from the start to the next grid
        // line crossed; the crossing happens at t = nx / adx (resp. ny / ady).
        let first = |c: i32, s: i32, p: i32| -> i64 {
            if s > 0 {
                (2 * (c + 1) - p) as i64
            } else {
                (p - 2 * c) as i64
            }
        };
        let mut nx = first(cx, sx, from.0);
        let mut ny = first(cy, sy, from.1);
        loop {
            let x_ends = sx == 0 || nx >= adx;
            let y_ends = sy == 0 || ny >= ady;
            if x_ends && y_ends {
                return true;
            }
            // Compare t_x = nx / adx with t_y = ny / ady without division.
            let order = if x_ends {
                std::cmp::Ordering::Greater
            } else if y_ends {
                std::cmp::Ordering::Less
            } else {
                (nx * ady).cmp(&(ny * adx))
            };
            match order {
                std::cmp::Ordering::Less => {
                    cx += sx;
                    nx += 2;
                }
                std::cmp::Ordering::Greater => {
                    cy += sy;
                    ny += 2;
                }
                std::cmp::Ordering::Equal => {
                    if opaque(cx + sx, cy) && opaque(cx, cy + sy) {
                        return false;
                    }
                    cx += sx;
                    cy += sy;
                    nx += 2;
                    ny += 2;
                }
            }
            if opaque(cx, cy) {
                return false;
            }
        }
    }

    /// Marches a ray from the centre of `(x, y)` along `angle_rad` (clockwise from
    /// north) up to `range_cells`, returning the first blocked cell it enters.
    /// `bare_wall` is the entity used for walls without a wall object.
    /// Marches the `cfg.num_rays` rays of pose (`cell`, `heading`), left to right, and
    /// calls `f(ray, hit)` for each.
    fn march_rays(
        &self,
        cell: Cell,
        heading: usize,
        cfg: &WorldConfig,
        mut f: impl FnMut(usize, RayHit),
    ) {
        let range_cells = cfg.ray_range_m / CELL_SIZE_M;
        let heading_rad = (heading as f32 * 45.0).to_radians();
        for ray in 0..cfg.num_rays {
            let hit = self.march(
                cell.x as i32,
                cell.y as i32,
                heading_rad + ray_bearing_rad(cfg, ray),
                range_cells,
                Perception::BARE_WALL,
            );
            f(ray, hit);
        }
    }

    fn march(&self, x: i32, y: i32, angle_rad: f32, range_cells: f32, bare_wall: u32) -> RayHit {
        let (dir_x, dir_y) = (angle_rad.sin(), -angle_rad.cos());
        let (mut cx, mut cy) = (x, y);
        let step_x = if dir_x > 0.0 { 1 } else { -1 };
        let step_y = if dir_y > 0.0 { 1 } else { -1 };
        // The eye is at the centre, half a cell from every face.
        let t_delta_x = if dir_x != 0.0 {
            1.0 / dir_x.abs()
        } else {
            f32::INFINITY
        };
        let t_delta_y = if dir_y != 0.0 {
            1.0 / dir_y.abs()
        } else {
            f32::INFINITY
        };
        let mut t_max_x = 0.5 * t_delta_x;
        let mut t_max_y = 0.5 * t_delta_y;
        loop {
            // Ties (exact corners) step along x, entering through an east/west face.
            let (t, exit_side) = if t_max_x <= t_max_y {
                let t = t_max_x;
                t_max_x += t_delta_x;
                (t, if step_x > 0 { Side::East } else { Side::West })
            } else {
                let t = t_max_y;
                t_max_y += t_delta_y;
                (t, if step_y > 0 { Side::South } else { Side::North })
            };
            if t > range_cells {
                return RayHit::Nothing;
            }
            let (px, py) = (cx, cy);
            match exit_side {
                Side::East | Side::West => cx += step_x,
                Side::North | Side::South => cy += step_y,
            }
            let Some(i) = self.index_xy(cx, cy) else {
                return self.wall_hit(px, py, exit_side, t, bare_wall);
            };
            if !self.blocked[i] {
                continue;
            }
            if self.furniture[i] == NONE {
                return self.wall_hit(px, py, exit_side, t, bare_wall);
            }
            let surface = self.surface_item[i];
            let hanging = self.wall_object[i].iter().copied().find(|o| *o != NONE);
            let item = if surface != NONE {
                Some(surface)
            } else {
                hanging
            };
            return RayHit::Furniture {
                entity: self.furniture[i] + 1,
                item: item.map(|o| o + 1),
                distance_cells: t,
            };
        }
    }

    /// A wall entered from inside cell `(px, py)` through its `side` face.
    fn wall_hit(&self, px: i32, py: i32, side: Side, t: f32, bare_wall: u32) -> RayHit {
        let object = self
            .index_xy(px, py)
            .map_or(NONE, |i| self.wall_object[i][side_slot(side)]);
        let entity = if object == NONE {
            bare_wall
        } else {
            object + 1
        };
        RayHit::Wall {
            entity,
            distance_cells: t,
        }
    }
}

/// A point an instance can be seen at, for the visibility test.
struct Anchor {
    /// Bit of the target category in the visibility mask.
    category_bit: u64,
    /// Half-cell coordinates.
    point: (i32, i32),
    /// Grid indices that do not occlude this anchor (its own cell; twice if one).
    allowed: [usize; 2],
}

/// Blocks of C floats in [`World::detector_geometry`]: bearing sine, bearing cosine,
/// distance.
pub const DETECTOR_GEOMETRY_FIELDS: usize = 3;

/// Angle of ray `ray` from the heading, positive to the right: the rays split the
/// field of view evenly and each looks through the middle of its share.
fn ray_bearing_rad(cfg: &WorldConfig, ray: usize) -> f32 {
    let half_fov = cfg.fov_deg.to_radians() / 2.0;
    half_fov * (2 * ray + 1) as f32 / cfg.num_rays as f32 - half_fov
}

/// A scene compiled for stepping. Cheap to share (`Arc<World>`), immutable.
pub struct World {
    scene: Scene,
    config: WorldConfig,
    /// Region cells in row-major order; the state of `(region_cells[r], h)` is `8r + h`.
    region_cells: Vec<Cell>,
    /// Rank in `region_cells` of each grid cell (row-major), or [`NONE`].
    cell_rank: Vec<u32>,
    grid_width: usize,
    /// `[num_states][4]`: successor under MoveAhead, MoveBack, RotateLeft, RotateRight.
    transitions: Vec<[u32; 4]>,
    /// `[num_states]`: bit `c` set when target category `c` is visible.
    visible: Vec<u64>,
    /// Present target categories in graph-node order.
    categories_present: Vec<Class>,
    /// For each category index, its row in `distances`, or `u8::MAX` when absent.
    category_slot: [u8; NUM_CATEGORIES],
    /// `[categories_present.len()][num_states]`: actions until the category is visible.
    distances: Vec<u16>,
    /// Per present category (same order), states from which it is not visible.
    start_states: Vec<Vec<u32>>,
    /// Per present category (same order), the states closer than the world's minimum
    /// start distance but not seeing it (1 <= distance < minimum), farthest first:
    /// the extra starts of a start-distance curriculum.
    closer_starts: Vec<Vec<u32>>,
    /// `[num_states][frame_len]`.
    frames: Vec<f32>,
    frame_len: usize,
    /// `[num_states][C]`: noiseless detector scores.
    detector_base: Vec<f32>,
    /// `[num_states][3C]`: per detector, where its score came from (see
    /// [`World::detector_geometry`]).
    detector_geometry: Vec<f32>,
    num_detectors: usize,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("room", &self.scene.room)
            .field("index", &self.scene.index)
            .field("region_cells", &self.region_cells.len())
            .field("categories_present", &self.categories_present)
            .finish_non_exhaustive()
    }
}

impl World {
    /// Compiles `scene`. Fails when the config is out of range, the scene is
    /// malformed ([`crate::validate::validate`] runs first), or a present target category cannot be seen from any state of the
    /// agent's region ([`SceneError::UnreachableTarget`]).
    pub fn compile(scene: &Scene, cfg: &WorldConfig) -> Result<World, SceneError> {
        let Sighted {
            grid,
            region_cells,
            cell_rank,
            visible,
            categories_present,
        } = sight(scene, cfg)?;
        let num_states = region_cells.len() * NUM_HEADINGS;
        let width = grid.width as usize;

        // Move graph.
        let mut transitions = Vec::with_capacity(num_states);
        for cell in &region_cells {
            let (x, y) = (cell.x as i32, cell.y as i32);
            let here = cell_rank[y as usize * width + x as usize] as usize * NUM_HEADINGS;
            for heading in 0..NUM_HEADINGS {
                let moved = |h: usize| match grid.move_target(x, y, h) {
                    Some((nx, ny)) => {
                        cell_rank[ny as usize * width + nx as usize] * NUM_HEADINGS as u32
                            + heading as u32
                    }
                    None => (here + heading) as u32,
                };
                let ahead = moved(heading);
                let back = moved((heading + NUM_HEADINGS / 2) % NUM_HEADINGS);
                let left = (here + (heading + NUM_HEADINGS - 1) % NUM_HEADINGS) as u32;
                let right = (here + (heading + 1) % NUM_HEADINGS) as u32;
                transitions.push([ahead, back, left, right]);
            }
        }

        let mut category_slot = [u8::MAX; NUM_CATEGORIES];
        for (slot, class) in categories_present.iter().enumerate() {
            category_slot[class.index()] = slot as u8;
        }

        // Shortest paths and start states.
        let mut distances = vec![NO_PATH; categories_present.len() * num_states];
        let mut start_states = Vec::with_capacity(categories_present.len());
        let mut closer_starts = Vec::with_capacity(categories_present.len());
        let min_start = cfg.min_start_actions.of(scene.room);
        for (slot, class) in categories_present.iter().enumerate() {
            let bit = 1u64 << class.index();
            let dist = &mut distances[slot * num_states..(slot + 1) * num_states];
            bfs_from_success(&transitions, &visible, bit, dist);
            start_states.push(states_at_least(dist, min_start));
            closer_starts.push(states_closer_than(dist, min_start));
        }

        // Frames and detector scores.
        let perception = Perception::new(scene, cfg);
        let frame_len = cfg.frame_len();
        let num_detectors = perception.num_detectors;
        let mut frames = vec![0.0; num_states * frame_len];
        let mut detector_base = vec![0.0; num_states * num_detectors];
        let geometry_len = DETECTOR_GEOMETRY_FIELDS * num_detectors;
        let mut detector_geometry = vec![0.0; num_states * geometry_len];
        let slot_len = 2 * cfg.appearance_dim + 1;
        for (rank, cell) in region_cells.iter().enumerate() {
            for heading in 0..NUM_HEADINGS {
                let state = rank * NUM_HEADINGS + heading;
                let frame = &mut frames[state * frame_len..(state + 1) * frame_len];
                let scores = &mut detector_base[state * num_detectors..(state + 1) * num_detectors];
                let geometry =
                    &mut detector_geometry[state * geometry_len..(state + 1) * geometry_len];
                // No evidence: bearing (0, 0), distance 1 (as depth reads nothing in range).
                geometry[2 * num_detectors..].fill(1.0);
                grid.march_rays(*cell, heading, cfg, |ray, hit| {
                    let slot = &mut frame[ray * slot_len..(ray + 1) * slot_len];
                    let bearing = ray_bearing_rad(cfg, ray);
                    perception.render_ray((hit, bearing), cfg, slot, (scores, geometry));
                });
            }
        }

        Ok(World {
            scene: scene.clone(),
            config: cfg.clone(),
            region_cells,
            cell_rank,
            grid_width: width,
            transitions,
            visible,
            categories_present,
            category_slot,
            distances,
            start_states,
            closer_starts,
            frames,
            frame_len,
            detector_base,
            detector_geometry,
            num_detectors,
        })
    }

    /// Whether `scene` compiles with `cfg`, without building the tables: every error
    /// [`World::compile`] can report is found here (configuration, structure, no
    /// floor, a target visible from nowhere), at a fraction of the cost.
    pub fn check(scene: &Scene, cfg: &WorldConfig) -> Result<(), SceneError> {
        sight(scene, cfg).map(|_| ())
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn room(&self) -> RoomType {
        self.scene.room
    }

    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The agent's region, row-major.
    pub fn region_cells(&self) -> &[Cell] {
        &self.region_cells
    }

    /// `8 * region_cells().len()`.
    pub fn num_states(&self) -> usize {
        self.transitions.len()
    }

    /// The state of `(cell, heading)`, or `None` when the cell is not in the region
    /// or `heading >= 8`.
    pub fn state_index(&self, cell: Cell, heading: u8) -> Option<usize> {
        if heading as usize >= NUM_HEADINGS || cell.x as usize >= self.grid_width {
            return None;
        }
        let rank = *self
            .cell_rank
            .get(cell.y as usize * self.grid_width + cell.x as usize)?;
        (rank != NONE).then(|| rank as usize * NUM_HEADINGS + heading as usize)
    }

    /// The pose of a state. Panics if `state >= num_states()`.
    pub fn pose(&self, state: usize) -> Pose {
        Pose {
            cell: self.region_cells[state / NUM_HEADINGS],
            heading: (state % NUM_HEADINGS) as u8,
        }
    }

    /// The state after taking `action` in `state` (Stop stays). Panics if `state >=
    /// num_states()`.
    pub fn successor(&self, state: usize, action: Action) -> usize {
        match action {
            Action::MoveAhead => self.transitions[state][0] as usize,
            Action::MoveBack => self.transitions[state][1] as usize,
            Action::RotateLeft => self.transitions[state][2] as usize,
            Action::RotateRight => self.transitions[state][3] as usize,
            Action::Stop => state,
        }
    }

    /// Bit `c` set when target category `c` is visible from `state` (0 when out of range).
    pub fn visible_mask(&self, state: usize) -> u64 {
        self.visible.get(state).copied().unwrap_or(0)
    }

    /// True when an instance of `class` is visible from `state`.
    pub fn is_visible(&self, state: usize, class: Class) -> bool {
        class.is_category() && self.visible_mask(state) & (1u64 << class.index()) != 0
    }

    /// Minimum number of actions from `state` until `class` is visible, plus the
    /// final Stop when `with_stop`. `None` when the class is absent or unreachable.
    pub fn shortest_path_len(&self, state: usize, class: Class, with_stop: bool) -> Option<u32> {
        let slot = self.slot(class)?;
        let d = *self.distances.get(slot * self.num_states() + state)?;
        (d != NO_PATH).then(|| d as u32 + with_stop as u32)
    }

    /// Present target categories, in graph-node order.
    pub fn categories_present(&self) -> &[Class] {
        &self.categories_present
    }

    /// Episode start states for `class`: states that do not see it and can reach a
    /// state that does. Empty when the class is absent.
    pub fn start_states(&self, class: Class) -> &[u32] {
        self.slot(class)
            .map_or(&[], |slot| self.start_states[slot].as_slice())
    }

    /// The states from which `class` is not visible, at least `min_actions` actions
    /// away but closer than the world's minimum start distance: what a start-distance
    /// curriculum adds to [`World::start_states`] while its minimum is below the
    /// world's. Empty when `min_actions` is at least the world's minimum or the class
    /// is absent.
    pub fn closer_start_states(&self, class: Class, min_actions: u32) -> &[u32] {
        let Some(slot) = self.slot(class) else {
            return &[];
        };
        let num_states = self.num_states();
        let dist = &self.distances[slot * num_states..(slot + 1) * num_states];
        let closer = &self.closer_starts[slot];
        let floor = min_actions.max(1);
        let keep = closer.partition_point(|&s| u32::from(dist[s as usize]) >= floor);
        &closer[..keep]
    }

    /// States from which `class` is not visible and at least `min_actions` actions
    /// away (at least 1 whatever `min_actions` says), in state order: the start states
    /// of another minimum than the world's own (the evaluation's any-start episodes use
    /// 1). Empty when the class is absent.
    pub fn start_states_at_least(&self, class: Class, min_actions: u32) -> Vec<u32> {
        let Some(slot) = self.slot(class) else {
            return Vec::new();
        };
        let num_states = self.num_states();
        states_at_least(
            &self.distances[slot * num_states..(slot + 1) * num_states],
            min_actions,
        )
    }

    /// The frame seen from `state`, `[num_rays][2A + 1]` flattened. Panics if `state
    /// >= num_states()`.
    pub fn frame(&self, state: usize) -> &[f32] {
        &self.frames[state * self.frame_len..(state + 1) * self.frame_len]
    }

    /// Floats per frame.
    pub fn frame_len(&self) -> usize {
        self.frame_len
    }

    /// Noiseless detector scores from `state`, `[C]` in
    /// [`crate::catalog::detector_classes`] order. Panics if `state >= num_states()`.
    pub fn detector_base(&self, state: usize) -> &[f32] {
        &self.detector_base[state * self.num_detectors..(state + 1) * self.num_detectors]
    }

    /// Where each detector's score came from, `[3C]`: the sines of the bearings, the
    /// cosines, then the distances (over the ray range) of the ray that gave each score;
    /// `(0, 0, 1)` for a detector that nothing recognised raised above zero. The bearing
    /// is the ray's angle from the heading, positive to the right. Exact (the env's
    /// noise is on the scores only). Panics if `state >= num_states()`.
    pub fn detector_geometry(&self, state: usize) -> &[f32] {
        let len = DETECTOR_GEOMETRY_FIELDS * self.num_detectors;
        &self.detector_geometry[state * len..(state + 1) * len]
    }

    /// Length C of the detector score vector.
    pub fn num_detectors(&self) -> usize {
        self.num_detectors
    }

    fn slot(&self, class: Class) -> Option<usize> {
        let slot = *self.category_slot.get(class.index())?;
        (slot != u8::MAX).then_some(slot as usize)
    }
}

/// The largest connected component of free floor under the move graph; returns its
/// cells (row-major) and the rank of every grid cell in it ([`NONE`] outside).
fn largest_region(grid: &Grid) -> (Vec<Cell>, Vec<u32>) {
    let n = grid.blocked.len();
    let mut component = vec![NONE; n];
    let (mut best, mut best_size, mut count) = (NONE, 0usize, 0u32);
    let mut best_lowest = (i32::MAX, i32::MAX);
    let mut queue = VecDeque::new();
    for start in 0..n {
        if grid.blocked[start] || component[start] != NONE {
            continue;
        }
        let mut size = 0;
        let mut lowest = (i32::MAX, i32::MAX);
        component[start] = count;
        queue.push_back(start);
        while let Some(i) = queue.pop_front() {
            size += 1;
            let (x, y) = ((i as i32) % grid.width, (i as i32) / grid.width);
            lowest = lowest.min((x, y));
            for heading in 0..NUM_HEADINGS {
                if let Some((nx, ny)) = grid.move_target(x, y, heading) {
                    let j = (ny * grid.width + nx) as usize;
                    if component[j] == NONE {
                        component[j] = count;
                        queue.push_back(j);
                    }
                }
            }
        }
        // Ties go to the component holding the lowest cell in `Cell` order (x, then
        // y), as in `generator::reachable_floor_cells`.
        if size > best_size || (size == best_size && lowest < best_lowest) {
            best = count;
            best_size = size;
            best_lowest = lowest;
        }
        count += 1;
    }
    let mut cells = Vec::with_capacity(best_size);
    let mut rank = vec![NONE; n];
    for i in 0..n {
        if best != NONE && component[i] == best {
            rank[i] = cells.len() as u32;
            let (x, y) = ((i as i32) % grid.width, (i as i32) / grid.width);
            cells.push(Cell::new(x as u16, y as u16));
        }
    }
    (cells, rank)
}

/// Anchors of every target-category instance (see the module docs).
fn target_anchors(scene: &Scene, grid: &Grid) -> Vec<Anchor> {
    let mut anchors = Vec::new();
    for object in scene.objects.iter().filter(|o| o.class.is_category()) {
        let category_bit = 1u64 << object.class.index();
        let centre = |cell: Cell| (2 * cell.x as i32 + 1, 2 * cell.y as i32 + 1);
        match &object.placement {
            Placement::Furniture { cells } => {
                for &cell in cells {
                    if let Some(i) = grid.index(cell) {
                        anchors.push(Anchor {
                            category_bit,
                            point: centre(cell),
                            allowed: [i, i],
                        });
                    }
                }
            }
            Placement::Surface { cell } => {
                if let Some(i) = grid.index(*cell) {
                    anchors.push(Anchor {
                        category_bit,
                        point: centre(*cell),
                        allowed: [i, i],
                    });
                }
            }
            Placement::Wall { cell, side } => {
                if let Some(i) = grid.index(*cell) {
                    let (dx, dy) = side.delta();
                    let (cx, cy) = centre(*cell);
                    anchors.push(Anchor {
                        category_bit,
                        point: (cx + dx, cy + dy),
                        allowed: [i, i],
                    });
                }
            }
        }
    }
    anchors
}

/// `[num_states]` visibility bitmasks.
fn visibility_masks(
    region_cells: &[Cell],
    anchors: &[Anchor],
    grid: &Grid,
    cfg: &WorldConfig,
) -> Vec<u64> {
    // Work in half-cell units (exact for centres and face midpoints).
    let reach = f64::from(cfg.visibility_m) / f64::from(CELL_SIZE_M) * 2.0;
    let reach_sq = reach * reach + 1e-9;
    let cos_half_fov = (f64::from(cfg.fov_deg).to_radians() / 2.0).cos() - 1e-9;
    let headings: Vec<(f64, f64)> = HEADING_OFFSETS
        .iter()
        .map(|&(dx, dy)| {
            let norm = f64::from(dx * dx + dy * dy).sqrt();
            (f64::from(dx) / norm, f64::from(dy) / norm)
        })
        .collect();
    let mut masks = Vec::with_capacity(region_cells.len() * NUM_HEADINGS);
    for cell in region_cells {
        let eye = (2 * cell.x as i32 + 1, 2 * cell.y as i32 + 1);
        let mut per_heading = [0u64; NUM_HEADINGS];
        for anchor in anchors {
            let (vx, vy) = (anchor.point.0 - eye.0, anchor.point.1 - eye.1);
            let dist_sq = f64::from(vx * vx + vy * vy);
            if dist_sq > reach_sq {
                continue;
            }
            // Skip the traversal when no heading could see this anchor.
            let dist = dist_sq.sqrt();
            let in_fov = |h: &(f64, f64)| {
                dist == 0.0 || (h.0 * f64::from(vx) + h.1 * f64::from(vy)) / dist >= cos_half_fov
            };
            if !headings.iter().any(in_fov) {
                continue;
            }
            if !grid.line_of_sight(eye, anchor.point, anchor.allowed) {
                continue;
            }
            for (mask, h) in per_heading.iter_mut().zip(&headings) {
                if in_fov(h) {
                    *mask |= anchor.category_bit;
                }
            }
        }
        masks.extend_from_slice(&per_heading);
    }
    masks
}

/// Multi-source BFS from the states whose mask has `bit`; the move graph is
/// symmetric, so forward edges give distances *to* the sources. `dist` is
/// `[num_states]`, prefilled with [`NO_PATH`].
/// States whose distance to seeing a category is at least `min_actions` (and at least
/// 1: a state at distance 0 sees it) and finite.
fn states_at_least(dist: &[u16], min_actions: u32) -> Vec<u32> {
    (0..dist.len() as u32)
        .filter(|&s| {
            let d = dist[s as usize];
            d != NO_PATH && u32::from(d) >= min_actions.max(1)
        })
        .collect()
}

/// States with `1 <= dist < min_actions`, farthest first (ties in state order).
fn states_closer_than(dist: &[u16], min_actions: u32) -> Vec<u32> {
    let mut states: Vec<u32> = (0..dist.len() as u32)
        .filter(|&s| {
            let d = dist[s as usize];
            d != NO_PATH && d >= 1 && u32::from(d) < min_actions
        })
        .collect();
    states.sort_by_key(|&s| std::cmp::Reverse(dist[s as usize]));
    states
}

fn bfs_from_success(transitions: &[[u32; 4]], visible: &[u64], bit: u64, dist: &mut [u16]) {
    let mut queue = VecDeque::new();
    for (s, mask) in visible.iter().enumerate() {
        if mask & bit != 0 {
            dist[s] = 0;
            queue.push_back(s as u32);
        }
    }
    while let Some(s) = queue.pop_front() {
        let next_dist = dist[s as usize].saturating_add(1).min(NO_PATH - 1);
        for &t in &transitions[s as usize] {
            if dist[t as usize] == NO_PATH {
                dist[t as usize] = next_dist;
                queue.push_back(t);
            }
        }
    }
}
