//! The episode state machine on a compiled [`World`]: actions, reset, step, rewards,
//! step limits, and the observation an agent receives (the last few frames and the
//! detector scores). Also [`TaskSampler`], which holds a room type's compiled scenes
//! and draws (scene, target) episodes from them.
//!
//! Episode rules *(paper)*:
//! - With stop, the actions are {MoveAhead, MoveBack, RotateLeft, RotateRight, Stop};
//!   the episode ends at Stop and succeeds iff the target is visible then.
//! - Without stop, the actions are the first four; the episode ends with success as
//!   soon as the target is visible after a move. A `Stop` passed anyway is a no-op
//!   step (it counts against the step limit and costs the step penalty).
//! - Reward +10 on the successful step, -0.01 on every other step.
//! - The step limit (100, or 200 in living rooms, unless configured) ends the
//!   episode as a failure.
//!
//! Observation: `visual` is `[history][frame_len]`, oldest frame first, the current
//! frame last; at reset every slot holds the first frame. `scores` is `[C]`, the
//! world's noiseless detector scores plus uniform noise in `[-detector_noise,
//! detector_noise]`, redrawn at every reset and step from the env's own seeded RNG,
//! clamped to `[0, 1]`.
//!
//! `step` and `write_observation` never allocate: history is a ring buffer of state
//! indices into the world's precomputed frames.

use crate::action::Action;
use crate::catalog::{Class, RoomType};
use crate::generator::Split;
use crate::metrics::EpisodeRecord;
use crate::priors::PlacementLayout;
use crate::scene::{Cell, Scene};
use crate::validate::SceneError;
use crate::world::{DETECTOR_GEOMETRY_FIELDS, Pose, World, WorldConfig};
use rand::rngs::SmallRng;
use rand::{Rng, RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Reward on the step that succeeds *(paper)*.
pub const SUCCESS_REWARD: f32 = 10.0;
/// Reward on every other step *(paper)*.
pub const STEP_REWARD: f32 = -0.01;

/// Every observation float lies in `[-OBSERVATION_BOUND, OBSERVATION_BOUND]`: frames
/// hold appearances (clamped to [-1, 1]) and depths in [0, 1]; detector readings hold
/// noisy scores (clamped to [0, 1]), bearing sines and cosines and distances in [0, 1].
/// A receiver refuses anything outside (the transport's value domain).
pub const OBSERVATION_BOUND: f32 = 1.0;

/// Everything that shapes an episode and its observations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EnvConfig {
    /// The agent has a Stop action and must use it to succeed.
    pub with_stop: bool,
    /// Maximum actions per episode; `None` uses the room's default (100, living room 200).
    pub step_limit: Option<u32>,
    /// Frames in the visual input: the current one and `history - 1` past ones *(paper: 4)*.
    pub history: usize,
    /// Half-width of the uniform noise added to each detector score. 0.02 is small
    /// against the ~0.8 gap between a matching and a non-matching detection.
    pub detector_noise: f32,
    /// Perception and success geometry; worlds must be compiled with this config.
    pub world: WorldConfig,
}

impl Default for EnvConfig {
    fn default() -> EnvConfig {
        EnvConfig {
            with_stop: true,
            step_limit: None,
            history: 4,
            detector_noise: 0.02,
            world: WorldConfig::default(),
        }
    }
}

impl EnvConfig {
    /// Number of actions in this setting's action set.
    pub fn num_actions(&self) -> usize {
        Action::action_set(self.with_stop).len()
    }

    /// The step limit for episodes in `room`.
    pub fn step_limit_for(&self, room: RoomType) -> u32 {
        self.step_limit.unwrap_or_else(|| room.step_limit())
    }

    /// Checks that every field is in a usable range.
    pub fn check(&self) -> Result<(), EnvError> {
        let bad = |what: String| Err(EnvError::InvalidConfig(what));
        if !(1..=64).contains(&self.history) {
            return bad(format!("history must be in 1..=64, got {}", self.history));
        }
        if self.step_limit == Some(0) {
            return bad("step_limit must be at least 1".into());
        }
        if !(self.detector_noise.is_finite() && (0.0..=1.0).contains(&self.detector_noise)) {
            return bad(format!(
                "detector_noise must be in [0, 1], got {}",
                self.detector_noise
            ));
        }
        self.world.check().map_err(EnvError::Scene)
    }
}

/// Sizes of the observation buffers, derived from an [`EnvConfig`].
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObservationLayout {
    /// Floats per frame: `num_rays * (2 * appearance_dim + 1)`.
    pub frame_len: usize,
    /// Frames in the visual input.
    pub history: usize,
    /// `history * frame_len`.
    pub visual_len: usize,
    /// Number C of detectors.
    pub num_detectors: usize,
    /// Floats of detector readings per observation: the C noisy scores, then
    /// [`World::detector_geometry`] (the bearing sines, bearing cosines and distances of
    /// the rays that gave them), `4C` in all.
    pub scores_len: usize,
}

impl ObservationLayout {
    pub fn new(cfg: &EnvConfig) -> ObservationLayout {
        let frame_len = cfg.world.frame_len();
        ObservationLayout {
            frame_len,
            history: cfg.history,
            visual_len: cfg.history * frame_len,
            num_detectors: cfg.world.detectors.len(),
            scores_len: (1 + DETECTOR_GEOMETRY_FIELDS) * cfg.world.detectors.len(),
        }
    }
}

/// Why an episode could not start (or a sampler could not be built).
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// An [`EnvConfig`] field is out of range (names the field and value).
    #[error("invalid env config: {0}")]
    InvalidConfig(String),
    /// The world was compiled with a different [`WorldConfig`] than the env's, so
    /// frames would not match the observation layout.
    #[error(
        "world of scene {scene_index} was compiled with a different WorldConfig than the env's"
    )]
    WorldConfigMismatch { scene_index: u32 },
    /// The target category has no instance in the scene.
    #[error("target {target} is not present in scene {scene_index}")]
    TargetAbsent { target: Class, scene_index: u32 },
    /// The target is visible from every state, so no episode can start.
    #[error("target {target} is visible from every state of scene {scene_index}")]
    NoStartState { target: Class, scene_index: u32 },
    /// `reset_at` was given a pose outside the agent's region (or heading >= 8).
    #[error("pose {cell} heading {heading} is not in the region of scene {scene_index}")]
    NotInRegion {
        cell: Cell,
        heading: u8,
        scene_index: u32,
    },
    /// A sampler was built from no scene with a target of its object split.
    #[error("no scene offers a target of the {objects:?} object split")]
    NoTargets { objects: ObjectSplit },
    /// A sampler was given worlds of different room types.
    #[error("sampler worlds must share one room type: {expected} vs {found}")]
    MixedRooms { expected: RoomType, found: RoomType },
    /// Compiling a scene failed.
    #[error(transparent)]
    Scene(#[from] SceneError),
}

/// What one step did.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct StepOutcome {
    pub reward: f32,
    /// The episode is over (success, Stop, or the step limit).
    pub done: bool,
    pub success: bool,
    /// The finished episode's record; `Some` exactly on the step that ends it.
    pub episode: Option<EpisodeRecord>,
}

/// The outcome of stepping an env that has no running episode.
const IDLE_OUTCOME: StepOutcome = StepOutcome {
    reward: 0.0,
    done: true,
    success: false,
    episode: None,
};

/// One environment: a world, a target, the agent's state and its frame history.
pub struct Env {
    cfg: EnvConfig,
    layout: ObservationLayout,
    world: Option<Arc<World>>,
    target: Class,
    state: usize,
    /// Actions taken this episode (P).
    steps: u32,
    step_limit: u32,
    /// L from the start state.
    shortest: u32,
    done: bool,
    /// Ring buffer `[history]` of state indices; `history_head` is the oldest.
    history: Vec<u32>,
    history_head: usize,
    /// `[C]`: current noisy detector scores.
    scores: Vec<f32>,
    noise_rng: SmallRng,
}

impl std::fmt::Debug for Env {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Env")
            .field("world", &self.world)
            .field("target", &self.target)
            .field("pose", &self.pose())
            .field("steps", &self.steps)
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

impl Env {
    /// An env with no episode yet; `seed` seeds the detector noise. The config is
    /// checked at [`Env::reset`].
    pub fn new(cfg: &EnvConfig, seed: u64) -> Env {
        let layout = ObservationLayout::new(cfg);
        Env {
            cfg: cfg.clone(),
            layout,
            world: None,
            target: Class(0),
            state: 0,
            steps: 0,
            step_limit: 0,
            shortest: 0,
            done: true,
            history: vec![0; cfg.history],
            history_head: 0,
            scores: vec![0.0; layout.num_detectors],
            noise_rng: SmallRng::seed_from_u64(seed),
        }
    }

    /// Starts an episode in `world` for `target` at a start state drawn uniformly
    /// (states from which the target is not visible).
    pub fn reset<R: Rng + ?Sized>(
        &mut self,
        world: Arc<World>,
        target: Class,
        rng: &mut R,
    ) -> Result<(), EnvError> {
        self.check_world(&world, target)?;
        let starts = world.start_states(target);
        if starts.is_empty() {
            return Err(EnvError::NoStartState {
                target,
                scene_index: world.scene().index,
            });
        }
        let state = starts[rng.random_range(0..starts.len())] as usize;
        self.begin(world, target, state);
        Ok(())
    }

    /// Starts an episode like [`Env::reset`], but from the world's start states
    /// together with the closer ones at least `min_actions` away (a start-distance
    /// curriculum's minimum, below the world's own): uniformly over both. With
    /// `min_actions` at or above the world's minimum it is [`Env::reset`], random
    /// draws included.
    pub fn reset_with_minimum<R: Rng + ?Sized>(
        &mut self,
        world: Arc<World>,
        target: Class,
        min_actions: u32,
        rng: &mut R,
    ) -> Result<(), EnvError> {
        let closer = world.closer_start_states(target, min_actions);
        let starts = world.start_states(target);
        if closer.is_empty() || starts.is_empty() {
            return self.reset(world, target, rng);
        }
        self.check_world(&world, target)?;
        let pick = rng.random_range(0..starts.len() + closer.len());
        let state = match pick.checked_sub(starts.len()) {
            None => starts[pick],
            Some(index) => closer[index],
        } as usize;
        self.begin(world, target, state);
        Ok(())
    }

    /// Starts an episode at a given pose (for tests and evaluation); the target may
    /// already be visible there.
    pub fn reset_at(
        &mut self,
        world: Arc<World>,
        target: Class,
        cell: Cell,
        heading: u8,
    ) -> Result<(), EnvError> {
        self.check_world(&world, target)?;
        let state = world
            .state_index(cell, heading)
            .ok_or(EnvError::NotInRegion {
                cell,
                heading,
                scene_index: world.scene().index,
            })?;
        self.begin(world, target, state);
        Ok(())
    }

    fn check_world(&self, world: &World, target: Class) -> Result<(), EnvError> {
        self.cfg.check()?;
        let scene_index = world.scene().index;
        if world.config() != &self.cfg.world {
            return Err(EnvError::WorldConfigMismatch { scene_index });
        }
        if !world.categories_present().contains(&target) {
            return Err(EnvError::TargetAbsent {
                target,
                scene_index,
            });
        }
        Ok(())
    }

    fn begin(&mut self, world: Arc<World>, target: Class, state: usize) {
        self.shortest = world
            .shortest_path_len(state, target, self.cfg.with_stop)
            .unwrap_or(0);
        self.step_limit = self.cfg.step_limit_for(world.room());
        self.world = Some(world);
        self.target = target;
        self.state = state;
        self.steps = 0;
        self.done = false;
        self.history.fill(state as u32);
        self.history_head = 0;
        self.refresh_scores();
    }

    /// Takes one action. Stepping with no running episode (before the first reset
    /// or after the episode ended) changes nothing and reports `done` with reward 0.
    pub fn step(&mut self, action: Action) -> StepOutcome {
        let world = match &self.world {
            Some(world) if !self.done => world,
            _ => return IDLE_OUTCOME,
        };
        self.steps += 1;
        let (ended, success) = match action {
            Action::Stop if self.cfg.with_stop => (true, world.is_visible(self.state, self.target)),
            Action::Stop => (false, false),
            movement => {
                self.state = world.successor(self.state, movement);
                let seen = !self.cfg.with_stop && world.is_visible(self.state, self.target);
                (seen, seen)
            }
        };
        let scene_index = world.scene().index;
        let done = ended || self.steps >= self.step_limit;
        self.done = done;
        self.push_history();
        self.refresh_scores();
        StepOutcome {
            reward: if success { SUCCESS_REWARD } else { STEP_REWARD },
            done,
            success,
            episode: done.then_some(EpisodeRecord {
                success,
                actions: self.steps,
                shortest: self.shortest,
                target: self.target,
                scene_index,
            }),
        }
    }

    fn push_history(&mut self) {
        if let Some(oldest) = self.history.get_mut(self.history_head) {
            *oldest = self.state as u32;
            self.history_head = (self.history_head + 1) % self.history.len();
        }
    }

    fn refresh_scores(&mut self) {
        let Some(world) = &self.world else {
            return;
        };
        let noise = self.cfg.detector_noise;
        for (score, base) in self.scores.iter_mut().zip(world.detector_base(self.state)) {
            let jitter = noise * (2.0 * self.noise_rng.random::<f32>() - 1.0);
            *score = (base + jitter).clamp(0.0, 1.0);
        }
    }

    /// Writes the observation: `visual` is `[history][frame_len]`, oldest first;
    /// `scores` is the detector readings, `[4C]` ([`ObservationLayout::scores_len`]).
    /// With no episode started, both are zero-filled.
    ///
    /// # Panics
    /// If the buffers do not have the lengths of [`Env::layout`] (a caller bug).
    pub fn write_observation(&self, visual: &mut [f32], scores: &mut [f32]) {
        assert_eq!(visual.len(), self.layout.visual_len, "visual buffer length");
        assert_eq!(scores.len(), self.layout.scores_len, "scores buffer length");
        let Some(world) = &self.world else {
            visual.fill(0.0);
            scores.fill(0.0);
            return;
        };
        let len = self.history.len();
        for (i, slot) in visual.chunks_exact_mut(self.layout.frame_len).enumerate() {
            let state = self.history[(self.history_head + i) % len];
            slot.copy_from_slice(world.frame(state as usize));
        }
        let (noisy, geometry) = scores.split_at_mut(self.scores.len());
        noisy.copy_from_slice(&self.scores);
        geometry.copy_from_slice(world.detector_geometry(self.state));
    }

    pub fn layout(&self) -> ObservationLayout {
        self.layout
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The world of the current (or last) episode.
    pub fn world(&self) -> Option<&Arc<World>> {
        self.world.as_ref()
    }

    pub fn target(&self) -> Class {
        self.target
    }

    /// The agent's state index in the current world.
    pub fn state(&self) -> usize {
        self.state
    }

    /// The agent's pose, `None` before the first reset.
    pub fn pose(&self) -> Option<Pose> {
        self.world.as_ref().map(|w| w.pose(self.state))
    }

    /// Actions taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// L: the shortest number of actions from this episode's start.
    pub fn shortest_path_len(&self) -> u32 {
        self.shortest
    }

    /// True when no episode is running.
    pub fn is_done(&self) -> bool {
        self.done
    }
}

/// Which target categories a sampler draws: the room's train ("known") or test
/// ("novel") objects *(paper, appendix A)*.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ObjectSplit {
    Known,
    Novel,
}

impl ObjectSplit {
    /// The split's categories of `room` in a world placed by `layout` (the paper's
    /// split, except where the layout changes it: the spread bathroom).
    pub fn categories(self, layout: PlacementLayout, room: RoomType) -> &'static [Class] {
        match self {
            ObjectSplit::Known => layout.train_categories(room),
            ObjectSplit::Novel => layout.test_categories(room),
        }
    }
}

/// A room type's compiled scenes and the targets each offers; draws episodes.
#[derive(Debug)]
pub struct TaskSampler {
    room: RoomType,
    objects: ObjectSplit,
    /// Only worlds with at least one target of the split.
    worlds: Vec<Arc<World>>,
    /// Per world (same order), the split's categories present there.
    targets: Vec<Vec<Class>>,
    /// Next world for [`TaskSampler::next_cycling`].
    cursor: usize,
}

impl TaskSampler {
    /// A sampler over already compiled worlds, all of one room type. Worlds without
    /// any target of `objects` are dropped.
    pub fn from_worlds(
        worlds: Vec<Arc<World>>,
        objects: ObjectSplit,
    ) -> Result<TaskSampler, EnvError> {
        let Some(room) = worlds.first().map(|w| w.room()) else {
            return Err(EnvError::NoTargets { objects });
        };
        let mut kept = Vec::with_capacity(worlds.len());
        let mut targets = Vec::with_capacity(worlds.len());
        for world in worlds {
            if world.room() != room {
                return Err(EnvError::MixedRooms {
                    expected: room,
                    found: world.room(),
                });
            }
            let present: Vec<Class> = objects
                .categories(world.config().layout, room)
                .iter()
                .copied()
                .filter(|c| !world.start_states(*c).is_empty())
                .collect();
            if !present.is_empty() {
                kept.push(world);
                targets.push(present);
            }
        }
        if kept.is_empty() {
            return Err(EnvError::NoTargets { objects });
        }
        Ok(TaskSampler {
            room,
            objects,
            worlds: kept,
            targets,
            cursor: 0,
        })
    }

    /// Generates and compiles the scenes of `split` for `room` from `world_seed`
    /// (see [`crate::generator`]) and samples `objects` targets from them.
    pub fn generate(
        room: RoomType,
        split: Split,
        objects: ObjectSplit,
        world_seed: u64,
        cfg: &WorldConfig,
    ) -> Result<TaskSampler, EnvError> {
        TaskSampler::from_scenes(
            &crate::generator::split_scenes_in(cfg.layout, room, split, world_seed),
            objects,
            cfg,
        )
    }

    /// Compiles `scenes` (all of one room type) and samples `objects` targets from them.
    pub fn from_scenes(
        scenes: &[Scene],
        objects: ObjectSplit,
        cfg: &WorldConfig,
    ) -> Result<TaskSampler, EnvError> {
        let worlds = scenes
            .iter()
            .map(|scene| World::compile(scene, cfg).map(Arc::new))
            .collect::<Result<Vec<_>, _>>()?;
        TaskSampler::from_worlds(worlds, objects)
    }

    /// Draws a scene uniformly, then a target uniformly among its split categories.
    pub fn draw<R: Rng + ?Sized>(&mut self, rng: &mut R) -> (Arc<World>, Class) {
        let scene = rng.random_range(0..self.worlds.len());
        self.pick(scene, rng)
    }

    /// Takes the scenes in turn (round robin), with a uniform target in each.
    pub fn next_cycling<R: Rng + ?Sized>(&mut self, rng: &mut R) -> (Arc<World>, Class) {
        let scene = self.cursor;
        self.cursor = (self.cursor + 1) % self.worlds.len();
        self.pick(scene, rng)
    }

    fn pick<R: Rng + ?Sized>(&self, scene: usize, rng: &mut R) -> (Arc<World>, Class) {
        let targets = &self.targets[scene];
        let target = targets[rng.random_range(0..targets.len())];
        (Arc::clone(&self.worlds[scene]), target)
    }

    pub fn room(&self) -> RoomType {
        self.room
    }

    pub fn objects(&self) -> ObjectSplit {
        self.objects
    }

    /// The worlds episodes are drawn from.
    pub fn worlds(&self) -> &[Arc<World>] {
        &self.worlds
    }

    /// The split's categories present in `worlds()[scene]`.
    pub fn targets(&self, scene: usize) -> &[Class] {
        self.targets.get(scene).map_or(&[], Vec::as_slice)
    }
}
