//! The evaluation settings and the fixed episode lists they are measured on: the
//! protocol's types and rules are `sim::protocol`'s (one code for `learner eval` and
//! the Python binding), re-exported here; this module adds [`SceneSet`], a room's
//! compiled split checked for mixed rooms and duplicate indices, and the drawing of a
//! list from one.
//!
//! A setting pairs a scene split with an object split *(paper §5: seen/unseen scenes
//! x known/novel objects)* and a start rule (the training starts, or any start with
//! L >= 1). For each (room type, setting) the evaluator draws a fixed list of
//! [`EpisodeSpec`]s, a fixed number per scene, from seeded RNGs, so every method
//! (Random, A3C, GCN, each seed) is measured on exactly the same episodes
//! (`sim::protocol` says what the list depends on).

use super::EvalError;
use sim::RoomType;
use sim::env::{EnvConfig, ObjectSplit};
use sim::protocol::{self, ProtocolError};
use sim::scene_library::SceneSource;
use sim::world::{World, WorldConfig};
use std::sync::Arc;

pub use sim::protocol::{
    DEFAULT_EPISODES, DEFAULT_EVAL_SEED, EpisodeSpec, EvalSetting, SEEN_EVAL_SCENE_COUNT,
    SEEN_EVAL_SCENES, SceneSplit, StartPose, StartRule, episode_seeds, seen_subset,
};

impl From<ProtocolError> for EvalError {
    fn from(error: ProtocolError) -> EvalError {
        match error {
            ProtocolError::NoEpisodes => EvalError::NoEpisodes,
            ProtocolError::NoScenes {
                room,
                scenes,
                origin,
            } => EvalError::NoScenes {
                room,
                scenes,
                origin,
            },
            ProtocolError::NoTargets { room, setting } => EvalError::NoTargets { room, setting },
            ProtocolError::Scene(error) => EvalError::Scene(error),
        }
    }
}

/// The compiled scenes of one (room type, scene split), shared by the settings that
/// run in them (known and novel objects use the same scenes).
#[derive(Clone, Debug)]
pub struct SceneSet {
    room: RoomType,
    scenes: SceneSplit,
    /// In scene-index order.
    worlds: Vec<Arc<World>>,
}

impl SceneSet {
    /// Generates and compiles the split's scenes from `world_seed` (see
    /// `sim::generator`) with the perception geometry `cfg`.
    pub fn generate(
        room: RoomType,
        scenes: SceneSplit,
        world_seed: u64,
        cfg: &WorldConfig,
    ) -> Result<SceneSet, EvalError> {
        let source = SceneSource::Generated {
            world_seed,
            layout: cfg.layout,
        };
        SceneSet::load(room, scenes, &source, cfg)
    }

    /// Compiles the split's scenes from `source` with the perception geometry `cfg`;
    /// a source without a `room` scene in the split is an error naming it.
    pub fn load(
        room: RoomType,
        scenes: SceneSplit,
        source: &SceneSource,
        cfg: &WorldConfig,
    ) -> Result<SceneSet, EvalError> {
        let worlds = protocol::compile_split(room, scenes, source, cfg)?;
        SceneSet::from_worlds(room, scenes, worlds)
    }

    /// A set of already compiled worlds, which must all be `room` scenes with
    /// distinct indices.
    pub fn from_worlds(
        room: RoomType,
        scenes: SceneSplit,
        mut worlds: Vec<Arc<World>>,
    ) -> Result<SceneSet, EvalError> {
        for world in &worlds {
            if world.room() != room {
                return Err(EvalError::MixedRooms {
                    expected: room,
                    found: world.room(),
                    scene_index: world.scene().index,
                });
            }
        }
        worlds.sort_by_key(|w| w.scene().index);
        if let Some(pair) = worlds
            .windows(2)
            .find(|pair| pair[0].scene().index == pair[1].scene().index)
        {
            return Err(EvalError::DuplicateScene {
                scene_index: pair[0].scene().index,
                scenes,
            });
        }
        Ok(SceneSet {
            room,
            scenes,
            worlds,
        })
    }

    pub fn room(&self) -> RoomType {
        self.room
    }

    pub fn scenes(&self) -> SceneSplit {
        self.scenes
    }

    /// The compiled scenes, in index order.
    pub fn worlds(&self) -> &[Arc<World>] {
        &self.worlds
    }

    /// The world of benchmark scene `scene_index`, if it is in this set.
    pub fn world(&self, scene_index: u32) -> Option<&Arc<World>> {
        self.worlds.iter().find(|w| w.scene().index == scene_index)
    }
}

/// Draws the fixed episode list of `setting` for `room`: generates the setting's
/// scenes from `world_seed` with `env_config`'s perception geometry, then calls
/// [`draw_episode_specs`] with `per_scene` episodes per scene.
pub fn episode_specs(
    room: RoomType,
    setting: EvalSetting,
    per_scene: usize,
    eval_seed: u64,
    world_seed: u64,
    env_config: &EnvConfig,
) -> Result<Vec<EpisodeSpec>, EvalError> {
    env_config.check()?;
    let scenes = SceneSet::generate(room, setting.scenes, world_seed, &env_config.world)?;
    draw_episode_specs(
        &scenes,
        setting.objects,
        setting.starts,
        per_scene,
        eval_seed,
    )
}

/// Draws `per_scene` episodes in each evaluated scene of `scenes` for `objects`
/// targets from the start rule `starts`: `sim::protocol::draw_episode_specs` on the
/// set's worlds.
pub fn draw_episode_specs(
    scenes: &SceneSet,
    objects: ObjectSplit,
    starts: StartRule,
    per_scene: usize,
    eval_seed: u64,
) -> Result<Vec<EpisodeSpec>, EvalError> {
    let setting = EvalSetting {
        scenes: scenes.scenes(),
        objects,
        starts,
    };
    Ok(protocol::draw_episode_specs(
        scenes.room(),
        setting,
        scenes.worlds(),
        per_scene,
        eval_seed,
    )?)
}
