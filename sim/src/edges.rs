//! The world's edges, measured (issue 40, item 6; `sim edges`): what the agent's
//! observation shows of small objects (surface and wall objects) against the success
//! rule, read from a compiled [`World`] pose by pose and ray by ray.
//!
//! - **Recognition against success.** Recognition compares a ray's hit distance (the
//!   distance from the eye to where the ray *enters* the object's cell, or meets the
//!   wall face) with the recognition range; success ([`World::is_visible`]) measures
//!   from the eye to the instance's anchor (a surface object's cell centre, a wall
//!   object's face midpoint), within the field of view and with a clear line of
//!   sight. For every pose of the reachable region and every small target instance
//!   (a surface or wall object whose class is one of the room's target categories) we
//!   take the rays that recognise it and report the largest ray distance, the largest
//!   eye-to-cell-centre distance, the largest eye-to-anchor distance (as the success
//!   check measures), and how many (pose, instance) pairs are recognised while the
//!   category is not yet visible, with the reason (anchor beyond the success distance,
//!   outside the field of view, line of sight blocked).
//! - **A wall object beyond range against a bare wall.** For every ray that meets a
//!   wall object it does not recognise (on a wall face, or hanging from the furniture
//!   cell the ray hit, like a painting above a sofa), we build the observation the
//!   same pose would give if that object were not there (the face bare, the
//!   furniture cell without an item) and count the rays whose slot differs (any of
//!   its `2A + 1` floats) and those whose state's noiseless detector readings differ
//!   (scores, bearings or distances).
//!
//! Recognition is read from the observation itself: a ray recognises an object when
//! the object's slot part holds the instance's appearance, and does not when it holds
//! the blurred view (zeros for a surface object, the Wall prototype for a wall object,
//! the family mean for furniture). Which object a ray met is found by marching the
//! ray again over the scene (the same arithmetic as the world's), and every ray is
//! checked against [`World::ray_records`] (class met, item, distance, bit for bit);
//! the detector readings are rebuilt from the rays recognised in the frame and checked
//! against [`World::detector_base`] and [`World::detector_geometry`] bit for bit, so
//! the detectors are shown to see exactly what the frame shows. The `checks` tally
//! counts every disagreement; all are zero for the built-in worlds
//! (`sim/tests/integration/edges.rs`).
//!
//! Pure computation on generated scenes; nothing here touches files.

use crate::SceneError;
use crate::appearance::similarity;
use crate::catalog::{Class, RoomType, names};
use crate::generator::generate_scene_in;
use crate::scene::{CELL_SIZE_M, Cell, Placement, Scene, Side};
use crate::world::{
    DETECTOR_FALLOFF_M, DETECTOR_GEOMETRY_FIELDS, HEADING_OFFSETS, NUM_HEADINGS, World, WorldConfig,
};
use serde::Serialize;

/// The benchmark scenes of a room type: training, validation and test.
pub const SCENES: std::ops::RangeInclusive<u32> = 1..=30;

/// How a small object is mounted, for the per-kind figures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SmallKind {
    /// On a furniture cell (a Mug on a counter).
    Surface,
    /// On the wall face of a free floor cell.
    WallFace,
    /// On the wall face of a furniture cell (a Painting above a Sofa): a ray that
    /// hits the furniture cell shows it in the item part.
    WallOverFurniture,
}

impl SmallKind {
    pub const ALL: [SmallKind; 3] = [
        SmallKind::Surface,
        SmallKind::WallFace,
        SmallKind::WallOverFurniture,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SmallKind::Surface => "surface",
            SmallKind::WallFace => "wall face",
            SmallKind::WallOverFurniture => "wall over furniture",
        }
    }
}

/// Where a largest distance was found.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Witness {
    pub scene: u32,
    /// The agent's cell and heading.
    pub cell: [u16; 2],
    pub heading: u8,
    pub class: String,
    /// The instance's cell (a wall object: the inside cell it hangs from).
    pub object_cell: [u16; 2],
}

/// Recognition against success for one kind of small target (or all of them).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Recognition {
    /// Small target instances in the scenes.
    pub objects: usize,
    /// Of those, recognised from at least one pose.
    pub recognised_objects: usize,
    /// (pose, instance) pairs where some ray of the pose recognises the instance.
    pub recognised_pairs: usize,
    /// Of those, pairs whose category is not visible from the pose
    /// ([`World::is_visible`]): the target is recognised before success is possible.
    pub not_visible: usize,
    /// Of `not_visible`: the instance's anchor is farther than the success distance.
    pub not_visible_beyond_success: usize,
    /// Of `not_visible`: within the distance, outside the field of view.
    pub not_visible_outside_fov: usize,
    /// Of `not_visible`: within distance and field of view, line of sight blocked.
    pub not_visible_occluded: usize,
    /// Largest number of actions from a recognising pose to one that sees the
    /// category ([`World::shortest_path_len`], without Stop): how early recognition
    /// comes.
    pub max_actions_to_success: u32,
    /// Pairs whose pose is at least the world's minimum start distance from seeing the
    /// category: episode starts that recognise their target.
    pub recognised_at_starts: usize,
    /// Largest hit distance of a recognising ray, metres (what recognition measures).
    pub max_ray_m: f64,
    /// Largest eye-to-cell-centre distance of a recognised pair, metres.
    pub max_centre_m: f64,
    /// Largest eye-to-anchor distance of a recognised pair, metres (what the success
    /// check measures: the cell centre, or a wall object's face midpoint).
    pub max_success_m: f64,
    /// Where `max_success_m` was found.
    pub max_success_at: Witness,
}

impl Recognition {
    /// Share of recognised pairs whose category is not visible.
    pub fn not_visible_share(&self) -> f64 {
        self.not_visible as f64 / self.recognised_pairs.max(1) as f64
    }

    fn absorb(&mut self, other: &Recognition) {
        self.objects += other.objects;
        self.recognised_objects += other.recognised_objects;
        self.recognised_pairs += other.recognised_pairs;
        self.not_visible += other.not_visible;
        self.not_visible_beyond_success += other.not_visible_beyond_success;
        self.not_visible_outside_fov += other.not_visible_outside_fov;
        self.not_visible_occluded += other.not_visible_occluded;
        self.max_actions_to_success = self
            .max_actions_to_success
            .max(other.max_actions_to_success);
        self.recognised_at_starts += other.recognised_at_starts;
        self.max_ray_m = self.max_ray_m.max(other.max_ray_m);
        self.max_centre_m = self.max_centre_m.max(other.max_centre_m);
        if other.max_success_m > self.max_success_m {
            self.max_success_m = other.max_success_m;
            self.max_success_at = other.max_success_at.clone();
        }
    }
}

/// Rays that meet a wall object they do not recognise, against the same pose with the
/// object taken away.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Unrecognised {
    /// Such rays.
    pub rays: usize,
    /// Of those, rays whose slot differs from the slot without the object.
    pub slot_differs: usize,
    /// Of those, rays whose pose's noiseless detector readings (scores, bearings,
    /// distances) differ from the readings without the object.
    pub detector_differs: usize,
    /// Of `detector_differs`, rays where some score differs by more than twice the
    /// env's detector noise ([`crate::env::EnvConfig`]'s `detector_noise`, ±0.02), so
    /// that even one noisy reading tells the two apart.
    pub detector_differs_beyond_noise: usize,
    /// Largest difference of one detector score (before the env's ±0.02 noise).
    pub max_score_difference: f64,
    /// Largest hit distance of a ray whose slot differs, metres.
    pub max_slot_differs_m: f64,
    /// Distinct wall objects with at least one ray that differs (slot or detector).
    pub objects_told_apart: usize,
    /// Of those, instances of the room's novel (test) target categories.
    pub novel_told_apart: usize,
    /// `objects_told_apart` by class name.
    pub told_apart_by_class: std::collections::BTreeMap<String, usize>,
    /// The scene of each novel target told apart (`novel_told_apart` entries).
    pub novel_told_apart_scenes: Vec<u32>,
}

impl Unrecognised {
    fn absorb(&mut self, other: &Unrecognised) {
        self.rays += other.rays;
        self.slot_differs += other.slot_differs;
        self.detector_differs += other.detector_differs;
        self.detector_differs_beyond_noise += other.detector_differs_beyond_noise;
        self.max_score_difference = self.max_score_difference.max(other.max_score_difference);
        self.max_slot_differs_m = self.max_slot_differs_m.max(other.max_slot_differs_m);
        self.objects_told_apart += other.objects_told_apart;
        self.novel_told_apart += other.novel_told_apart;
        self.novel_told_apart_scenes
            .extend_from_slice(&other.novel_told_apart_scenes);
        for (class, n) in &other.told_apart_by_class {
            *self.told_apart_by_class.entry(class.clone()).or_default() += n;
        }
    }
}

/// Consistency of the measurement with the world; every field is zero when the
/// measurement reads the world right.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Checks {
    /// Rays examined (every ray of every pose).
    pub rays: usize,
    /// Rays whose re-marched hit disagrees with [`World::ray_records`].
    pub rays_unmatched: usize,
    /// Ray slots that hold neither the appearance nor the blurred view of what the ray
    /// met (or a non-zero item part where there is no item).
    pub slots_unexplained: usize,
    /// Rays whose recognition (read from the slot) disagrees with the rule "hit
    /// distance within the thing's recognition range".
    pub recognition_rule_violations: usize,
    /// Poses whose detector readings, rebuilt from the rays recognised in the frame,
    /// differ from the world's.
    pub detector_states_unexplained: usize,
}

impl Checks {
    pub fn all_zero(&self) -> bool {
        self.rays_unmatched == 0
            && self.slots_unexplained == 0
            && self.recognition_rule_violations == 0
            && self.detector_states_unexplained == 0
    }

    fn absorb(&mut self, other: &Checks) {
        self.rays += other.rays;
        self.rays_unmatched += other.rays_unmatched;
        self.slots_unexplained += other.slots_unexplained;
        self.recognition_rule_violations += other.recognition_rule_violations;
        self.detector_states_unexplained += other.detector_states_unexplained;
    }
}

/// The edges of one room type in one world, over its scenes.
#[derive(Clone, Debug, Serialize)]
pub struct RoomEdges {
    pub world: String,
    pub room: RoomType,
    pub scenes: usize,
    /// Small objects' recognition range, metres (`None`: any range).
    pub small_recognition_m: Option<f32>,
    /// The success distance, metres.
    pub success_m: f32,
    /// Every small target.
    pub recognition: Recognition,
    /// Per kind, in [`SmallKind::ALL`] order.
    pub recognition_by_kind: Vec<(SmallKind, Recognition)>,
    /// Rays on a wall face whose wall object they do not recognise.
    pub wall_face_beyond: Unrecognised,
    /// Rays on a furniture cell whose item is a wall object they do not recognise.
    pub wall_over_furniture_beyond: Unrecognised,
    /// Rays on a bare wall face farther than the small recognition range (the
    /// population a wall object beyond range is compared with).
    pub bare_face_rays_beyond: usize,
    pub checks: Checks,
}

/// Measures `room` of the world `cfg` over `scenes` (world seed `world_seed`).
pub fn measure_room(
    room: RoomType,
    cfg: &WorldConfig,
    world_seed: u64,
    scenes: std::ops::RangeInclusive<u32>,
) -> Result<RoomEdges, SceneError> {
    let mut edges = RoomEdges {
        world: cfg.version.name().to_string(),
        room,
        scenes: 0,
        small_recognition_m: cfg.small_recognition_m,
        success_m: cfg.visibility_m,
        recognition: Recognition::default(),
        recognition_by_kind: SmallKind::ALL
            .iter()
            .map(|k| (*k, Recognition::default()))
            .collect(),
        wall_face_beyond: Unrecognised::default(),
        wall_over_furniture_beyond: Unrecognised::default(),
        bare_face_rays_beyond: 0,
        checks: Checks::default(),
    };
    for index in scenes {
        let scene = generate_scene_in(cfg.layout, room, index, world_seed);
        let world = World::compile(&scene, cfg)?;
        let one = measure_world(&world);
        edges.scenes += 1;
        for (total, (_, part)) in edges.recognition_by_kind.iter_mut().zip(&one.by_kind) {
            total.1.absorb(part);
        }
        edges.wall_face_beyond.absorb(&one.wall_face);
        edges
            .wall_over_furniture_beyond
            .absorb(&one.wall_over_furniture);
        edges.bare_face_rays_beyond += one.bare_face_beyond;
        edges.checks.absorb(&one.checks);
    }
    let mut all = Recognition::default();
    for (_, part) in &edges.recognition_by_kind {
        all.absorb(part);
    }
    edges.recognition = all;
    Ok(edges)
}

/// The figures of one compiled scene.
struct SceneEdges {
    by_kind: Vec<(SmallKind, Recognition)>,
    wall_face: Unrecognised,
    wall_over_furniture: Unrecognised,
    bare_face_beyond: usize,
    checks: Checks,
}

/// The scene's cells as the world's ray march reads them.
struct Cells {
    width: i32,
    height: i32,
    blocked: Vec<bool>,
    furniture: Vec<Option<usize>>,
    surface: Vec<Option<usize>>,
    /// Wall object on each face, in [`Side::ALL`] order.
    wall: Vec<[Option<usize>; 4]>,
}

fn side_slot(side: Side) -> usize {
    Side::ALL.iter().position(|s| *s == side).unwrap_or(0)
}

/// What a ray met: the object indices of the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Met {
    Wall {
        object: Option<usize>,
    },
    Furniture {
        furniture: usize,
        item: Option<usize>,
    },
}

impl Cells {
    fn new(scene: &Scene) -> Cells {
        let (width, height) = (i32::from(scene.width), i32::from(scene.height));
        let n = (width * height) as usize;
        let mut cells = Cells {
            width,
            height,
            blocked: vec![true; n],
            furniture: vec![None; n],
            surface: vec![None; n],
            wall: vec![[None; 4]; n],
        };
        for y in 0..scene.height {
            for x in 0..scene.width {
                cells.blocked[usize::from(y) * usize::from(scene.width) + usize::from(x)] =
                    !scene.is_inside(Cell::new(x, y));
            }
        }
        for (index, object) in scene.objects.iter().enumerate() {
            match &object.placement {
                Placement::Furniture { cells: occupied } => {
                    for cell in occupied {
                        if let Some(i) = cells.index(i32::from(cell.x), i32::from(cell.y)) {
                            cells.blocked[i] = true;
                            cells.furniture[i] = Some(index);
                        }
                    }
                }
                Placement::Wall { cell, side } => {
                    if let Some(i) = cells.index(i32::from(cell.x), i32::from(cell.y)) {
                        cells.wall[i][side_slot(*side)] = Some(index);
                    }
                }
                Placement::Surface { cell } => {
                    if let Some(i) = cells.index(i32::from(cell.x), i32::from(cell.y)) {
                        cells.surface[i] = Some(index);
                    }
                }
            }
        }
        cells
    }

    fn index(&self, x: i32, y: i32) -> Option<usize> {
        (x >= 0 && y >= 0 && x < self.width && y < self.height)
            .then(|| (y * self.width + x) as usize)
    }

    /// The world's ray march (`sim::world`'s `Grid::march`), operation for operation
    /// in the same f32 arithmetic, returning the scene objects met and the hit
    /// distance in cells. Checked ray for ray against [`World::ray_records`].
    fn march(&self, x: i32, y: i32, angle_rad: f32, range_cells: f32) -> Option<(Met, f32)> {
        let (dir_x, dir_y) = (angle_rad.sin(), -angle_rad.cos());
        let (mut cx, mut cy) = (x, y);
        let step_x = if dir_x > 0.0 { 1 } else { -1 };
        let step_y = if dir_y > 0.0 { 1 } else { -1 };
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
                return None;
            }
            let (px, py) = (cx, cy);
            match exit_side {
                Side::East | Side::West => cx += step_x,
                Side::North | Side::South => cy += step_y,
            }
            let wall = |cells: &Cells| Met::Wall {
                object: cells
                    .index(px, py)
                    .and_then(|i| cells.wall[i][side_slot(exit_side)]),
            };
            let Some(i) = self.index(cx, cy) else {
                return Some((wall(self), t));
            };
            if !self.blocked[i] {
                continue;
            }
            let Some(furniture) = self.furniture[i] else {
                return Some((wall(self), t));
            };
            let item = self.surface[i]
                .or_else(|| self.wall[i].iter().copied().find(Option::is_some).flatten());
            return Some((Met::Furniture { furniture, item }, t));
        }
    }
}

/// The world's ray bearing (`sim::world`'s `ray_bearing_rad`), in the same f32
/// arithmetic.
fn ray_bearing_rad(cfg: &WorldConfig, ray: usize) -> f32 {
    let half_fov = cfg.fov_deg.to_radians() / 2.0;
    half_fov * (2 * ray + 1) as f32 / cfg.num_rays as f32 - half_fov
}

/// What one ray shows, as the detectors read it: entities are 0 for bare wall and
/// `i + 1` for scene object `i`.
#[derive(Clone, Copy, Debug)]
struct RayView {
    bearing_rad: f32,
    distance_cells: f32,
    hit: Option<(usize, bool)>,
    item: Option<(usize, bool)>,
}

/// The appearance tables of a world's entities, rebuilt from its config.
struct Looks {
    dim: usize,
    appearance: Vec<Vec<f32>>,
    blurred: Vec<Vec<f32>>,
    /// Recognition range in cells (as the world computes it).
    range_cells: Vec<f32>,
    /// `[entity][C]`: similarity to each detector prototype.
    similarity: Vec<Vec<f32>>,
}

impl Looks {
    fn new(scene: &Scene, cfg: &WorldConfig) -> Looks {
        let dim = cfg.appearance_dim;
        let model = &cfg.appearance;
        let wall = model.prototype(names::Wall, dim);
        let cells = |metres: Option<f32>| metres.map_or(f32::INFINITY, |m| m / CELL_SIZE_M);
        let mut appearance = vec![wall.clone()];
        let mut blurred = vec![wall.clone()];
        let mut range_cells = vec![f32::INFINITY];
        for (index, object) in scene.objects.iter().enumerate() {
            appearance.push(model.instance(object.class, scene.seed, index, dim));
            match object.placement {
                Placement::Furniture { .. } => {
                    blurred.push(model.family_mean(object.class.info().family, dim));
                    range_cells.push(cells(cfg.furniture_recognition_m));
                }
                Placement::Wall { .. } => {
                    blurred.push(wall.clone());
                    range_cells.push(cells(cfg.small_recognition_m));
                }
                Placement::Surface { .. } => {
                    blurred.push(vec![0.0; dim]);
                    range_cells.push(cells(cfg.small_recognition_m));
                }
            }
        }
        let prototypes = model.detector_prototypes(&cfg.detectors.classes(), dim);
        let similarity = appearance
            .iter()
            .map(|seen| {
                prototypes
                    .chunks_exact(dim)
                    .map(|proto| similarity(seen, proto))
                    .collect()
            })
            .collect();
        Looks {
            dim,
            appearance,
            blurred,
            range_cells,
            similarity,
        }
    }

    /// Whether `part` shows `entity` recognised (`Some(true)`: its appearance),
    /// blurred (`Some(false)`), or neither (`None`).
    fn read(&self, entity: usize, part: &[f32]) -> Option<bool> {
        if part == self.appearance[entity].as_slice() {
            Some(true)
        } else if part == self.blurred[entity].as_slice() {
            Some(false)
        } else {
            None
        }
    }

    /// The view of `entity` as a ray shows it.
    fn view(&self, entity: usize, recognised: bool) -> &[f32] {
        if recognised {
            &self.appearance[entity]
        } else {
            &self.blurred[entity]
        }
    }

    /// The noiseless detector readings of a pose from its rays, as the world makes
    /// them: `(scores [C], geometry [3C])`.
    fn readings(&self, rays: &[RayView], cfg: &WorldConfig) -> (Vec<f32>, Vec<f32>) {
        let c = self.similarity[0].len();
        let mut scores = vec![0.0f32; c];
        let mut geometry = vec![0.0f32; DETECTOR_GEOMETRY_FIELDS * c];
        geometry[2 * c..].fill(1.0);
        let range_cells = cfg.ray_range_m / CELL_SIZE_M;
        for ray in rays {
            let depth = (ray.distance_cells / range_cells).min(1.0);
            let attenuation = (-ray.distance_cells * CELL_SIZE_M / DETECTOR_FALLOFF_M).exp();
            let seen = [ray.hit, ray.item];
            for (entity, _) in seen.iter().flatten().filter(|(_, recognised)| *recognised) {
                for (detector, sim) in self.similarity[*entity].iter().enumerate() {
                    let evidence = sim * attenuation;
                    if evidence > scores[detector] {
                        scores[detector] = evidence;
                        geometry[detector] = ray.bearing_rad.sin();
                        geometry[c + detector] = ray.bearing_rad.cos();
                        geometry[2 * c + detector] = depth;
                    }
                }
            }
        }
        (scores, geometry)
    }
}

/// Distance in cells between two points given in half-cell units.
fn half_cell_distance(a: (i32, i32), b: (i32, i32)) -> f64 {
    let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
    (dx * dx + dy * dy).sqrt() / 2.0
}

/// A small target instance: its kind, class, cell centre and anchor (half cells).
#[derive(Clone, Copy, Debug)]
struct Small {
    kind: SmallKind,
    class: Class,
    cell: Cell,
    centre: (i32, i32),
    anchor: (i32, i32),
}

fn measure_world(world: &World) -> SceneEdges {
    let scene = world.scene();
    let cfg = world.config();
    let room = scene.room;
    let cells = Cells::new(scene);
    let looks = Looks::new(scene, cfg);
    let dim = looks.dim;
    let slot_len = 2 * dim + 1;
    let range_cells = cfg.ray_range_m / CELL_SIZE_M;
    let small_range_cells = cfg
        .small_recognition_m
        .map_or(f32::INFINITY, |m| m / CELL_SIZE_M);
    let targets: Vec<Class> = cfg.layout.all_categories(room).collect();
    let novel = cfg.layout.test_categories(room);

    // The small target instances of the scene.
    let small: Vec<Option<Small>> = scene
        .objects
        .iter()
        .map(|object| {
            if !targets.contains(&object.class) {
                return None;
            }
            let centre = |cell: Cell| (2 * i32::from(cell.x) + 1, 2 * i32::from(cell.y) + 1);
            match object.placement {
                Placement::Furniture { .. } => None,
                Placement::Surface { cell } => Some(Small {
                    kind: SmallKind::Surface,
                    class: object.class,
                    cell,
                    centre: centre(cell),
                    anchor: centre(cell),
                }),
                Placement::Wall { cell, side } => {
                    let (dx, dy) = side.delta();
                    let (cx, cy) = centre(cell);
                    let on_furniture = cells
                        .index(i32::from(cell.x), i32::from(cell.y))
                        .is_some_and(|i| cells.furniture[i].is_some());
                    Some(Small {
                        kind: if on_furniture {
                            SmallKind::WallOverFurniture
                        } else {
                            SmallKind::WallFace
                        },
                        class: object.class,
                        cell,
                        centre: (cx, cy),
                        anchor: (cx + dx, cy + dy),
                    })
                }
            }
        })
        .collect();
    let kind_slot = |kind: SmallKind| SmallKind::ALL.iter().position(|k| *k == kind).unwrap_or(0);
    let mut by_kind: Vec<(SmallKind, Recognition)> = SmallKind::ALL
        .iter()
        .map(|k| (*k, Recognition::default()))
        .collect();
    for s in small.iter().flatten() {
        by_kind[kind_slot(s.kind)].1.objects += 1;
    }
    let mut recognised_ever = vec![false; scene.objects.len()];
    let mut told_apart = vec![false; scene.objects.len()];
    let mut wall_face = Unrecognised::default();
    let mut wall_over_furniture = Unrecognised::default();
    let mut bare_face_beyond = 0;
    let mut checks = Checks::default();

    let records = world.ray_records();
    let mut next_record = 0;
    let cos_half_fov = (f64::from(cfg.fov_deg).to_radians() / 2.0).cos() - 1e-9;
    let success_cells = f64::from(cfg.visibility_m) / f64::from(CELL_SIZE_M);
    let min_start = cfg.min_start_actions.of(room).max(1);
    let noise_width = 2.0 * f64::from(crate::env::EnvConfig::default().detector_noise);

    for state in 0..world.num_states() {
        let pose = world.pose(state);
        let heading = usize::from(pose.heading);
        let frame = world.frame(state);
        let heading_rad = (pose.heading as f32 * 45.0).to_radians();
        let mut views: Vec<RayView> = Vec::with_capacity(cfg.num_rays);
        // (ray index in `views`, wall object, slot differs, over furniture).
        let mut unrecognised_walls: Vec<(usize, usize, bool, bool)> = Vec::new();
        // Small target instances recognised from this pose.
        let mut recognised_here: Vec<usize> = Vec::new();
        for ray in 0..cfg.num_rays {
            checks.rays += 1;
            let slot = &frame[ray * slot_len..(ray + 1) * slot_len];
            let bearing_rad = ray_bearing_rad(cfg, ray);
            let met = cells.march(
                i32::from(pose.cell.x),
                i32::from(pose.cell.y),
                heading_rad + bearing_rad,
                range_cells,
            );
            // The world's record of this ray, if it hit something.
            let record = records
                .get(next_record)
                .filter(|r| r.state as usize == state && usize::from(r.ray) == ray);
            if record.is_some() {
                next_record += 1;
            }
            let Some((met, distance_cells)) = met else {
                if record.is_some() {
                    checks.rays_unmatched += 1;
                }
                if slot[..2 * dim].iter().any(|v| *v != 0.0) || slot[2 * dim] != 1.0 {
                    checks.slots_unexplained += 1;
                }
                continue;
            };
            let class_of = |object: usize| scene.objects[object].class;
            let matches = record.is_some_and(|r| {
                let (hit, on_furniture, item) = match met {
                    Met::Wall { object } => (object.map_or(names::Wall, class_of), false, None),
                    Met::Furniture { furniture, item } => {
                        (class_of(furniture), true, item.map(class_of))
                    }
                };
                r.hit == hit
                    && r.on_furniture == on_furniture
                    && r.item == item
                    && r.distance_m.to_bits() == (distance_cells * CELL_SIZE_M).to_bits()
            });
            if !matches {
                checks.rays_unmatched += 1;
            }
            let (hit_entity, item_entity) = match met {
                Met::Wall { object } => (object.map_or(0, |o| o + 1), None),
                Met::Furniture { furniture, item } => (furniture + 1, item.map(|o| o + 1)),
            };
            let hit_read = looks.read(hit_entity, &slot[..dim]);
            let item_part = &slot[dim..2 * dim];
            let item_read = match item_entity {
                Some(entity) => looks.read(entity, item_part),
                None => item_part.iter().all(|v| *v == 0.0).then_some(false),
            };
            let depth = (distance_cells / range_cells).min(1.0);
            let (Some(hit_recognised), Some(item_recognised)) = (hit_read, item_read) else {
                checks.slots_unexplained += 1;
                continue;
            };
            if slot[2 * dim] != depth {
                checks.slots_unexplained += 1;
            }
            let within = |entity: usize| distance_cells <= looks.range_cells[entity];
            if hit_recognised != within(hit_entity)
                || item_entity.is_some_and(|e| item_recognised != within(e))
            {
                checks.recognition_rule_violations += 1;
            }
            let view_index = views.len();
            views.push(RayView {
                bearing_rad,
                distance_cells,
                hit: Some((hit_entity, hit_recognised)),
                item: item_entity.map(|e| (e, item_recognised)),
            });
            // (a) small targets this ray recognises.
            let recognised_object = match (met, item_entity) {
                (Met::Wall { object: Some(o) }, _) if hit_recognised => Some(o),
                (Met::Furniture { .. }, Some(e)) if item_recognised => Some(e - 1),
                _ => None,
            };
            if let Some(object) = recognised_object.filter(|o| small[*o].is_some()) {
                let part =
                    &mut by_kind[kind_slot(small[object].map_or(SmallKind::Surface, |s| s.kind))].1;
                part.max_ray_m = part
                    .max_ray_m
                    .max(f64::from(distance_cells) * f64::from(CELL_SIZE_M));
                if !recognised_here.contains(&object) {
                    recognised_here.push(object);
                }
            }
            // (b) wall objects this ray meets and does not recognise, and bare faces.
            let is_wall_object =
                |o: usize| matches!(scene.objects[o].placement, Placement::Wall { .. });
            match met {
                Met::Wall { object: Some(o) } if !hit_recognised => {
                    // Without the object: a bare face.
                    let differs =
                        slot[..dim] != *looks.view(0, true) || item_part.iter().any(|v| *v != 0.0);
                    unrecognised_walls.push((view_index, o, differs, false));
                }
                Met::Wall { object: None } if distance_cells > small_range_cells => {
                    bare_face_beyond += 1;
                }
                Met::Furniture { item: Some(o), .. } if is_wall_object(o) && !item_recognised => {
                    // Without the object: the furniture cell with nothing on it.
                    let differs = item_part.iter().any(|v| *v != 0.0);
                    unrecognised_walls.push((view_index, o, differs, true));
                }
                _ => {}
            }
        }

        // The detectors see exactly what the frame shows.
        let (scores, geometry) = looks.readings(&views, cfg);
        let bitwise = |a: &[f32], b: &[f32]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        if !bitwise(&scores, world.detector_base(state))
            || !bitwise(&geometry, world.detector_geometry(state))
        {
            checks.detector_states_unexplained += 1;
        }

        // (b) the same pose without each unrecognised wall object.
        for &(view_index, object, slot_differs, over_furniture) in &unrecognised_walls {
            let mut without = views.clone();
            if over_furniture {
                without[view_index].item = None;
            } else {
                without[view_index].hit = Some((0, true));
            }
            let (cf_scores, cf_geometry) = looks.readings(&without, cfg);
            let detector_differs =
                !bitwise(&cf_scores, &scores) || !bitwise(&cf_geometry, &geometry);
            let score_difference = cf_scores
                .iter()
                .zip(&scores)
                .map(|(a, b)| f64::from((a - b).abs()))
                .fold(0.0, f64::max);
            let tally = if over_furniture {
                &mut wall_over_furniture
            } else {
                &mut wall_face
            };
            tally.rays += 1;
            tally.slot_differs += usize::from(slot_differs);
            tally.detector_differs += usize::from(detector_differs);
            tally.detector_differs_beyond_noise += usize::from(score_difference > noise_width);
            tally.max_score_difference = tally.max_score_difference.max(score_difference);
            if slot_differs {
                tally.max_slot_differs_m = tally
                    .max_slot_differs_m
                    .max(f64::from(views[view_index].distance_cells) * f64::from(CELL_SIZE_M));
            }
            if (slot_differs || detector_differs) && !told_apart[object] {
                told_apart[object] = true;
                tally.objects_told_apart += 1;
                *tally
                    .told_apart_by_class
                    .entry(scene.objects[object].class.name().to_string())
                    .or_default() += 1;
                if novel.contains(&scene.objects[object].class) {
                    tally.novel_told_apart += 1;
                    tally.novel_told_apart_scenes.push(scene.index);
                }
            }
        }

        // (a) the pairs of this pose.
        let eye = (
            2 * i32::from(pose.cell.x) + 1,
            2 * i32::from(pose.cell.y) + 1,
        );
        let (hx, hy) = HEADING_OFFSETS[heading % NUM_HEADINGS];
        let norm = f64::from(hx * hx + hy * hy).sqrt();
        for &object in &recognised_here {
            let Some(s) = small[object] else { continue };
            let part = &mut by_kind[kind_slot(s.kind)].1;
            if !recognised_ever[object] {
                recognised_ever[object] = true;
                part.recognised_objects += 1;
            }
            part.recognised_pairs += 1;
            let centre_cells = half_cell_distance(eye, s.centre);
            let anchor_cells = half_cell_distance(eye, s.anchor);
            part.max_centre_m = part.max_centre_m.max(centre_cells * f64::from(CELL_SIZE_M));
            let anchor_m = anchor_cells * f64::from(CELL_SIZE_M);
            if anchor_m > part.max_success_m {
                part.max_success_m = anchor_m;
                part.max_success_at = Witness {
                    scene: scene.index,
                    cell: [pose.cell.x, pose.cell.y],
                    heading: pose.heading,
                    class: s.class.name().to_string(),
                    object_cell: [s.cell.x, s.cell.y],
                };
            }
            if let Some(actions) = world.shortest_path_len(state, s.class, false) {
                part.max_actions_to_success = part.max_actions_to_success.max(actions);
                part.recognised_at_starts += usize::from(actions >= min_start);
            }
            if world.is_visible(state, s.class) {
                continue;
            }
            part.not_visible += 1;
            let (vx, vy) = (f64::from(s.anchor.0 - eye.0), f64::from(s.anchor.1 - eye.1));
            let length = (vx * vx + vy * vy).sqrt();
            let in_fov = length == 0.0
                || (f64::from(hx) * vx + f64::from(hy) * vy) / (norm * length) >= cos_half_fov;
            if anchor_cells > success_cells + 1e-9 {
                part.not_visible_beyond_success += 1;
            } else if !in_fov {
                part.not_visible_outside_fov += 1;
            } else {
                part.not_visible_occluded += 1;
            }
        }
    }
    if next_record != records.len() {
        checks.rays_unmatched += records.len() - next_record;
    }
    SceneEdges {
        by_kind,
        wall_face,
        wall_over_furniture,
        bare_face_beyond,
        checks,
    }
}
