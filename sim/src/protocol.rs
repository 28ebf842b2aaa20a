//! The evaluation protocol's fixed episode lists and per-episode seeds
//! (docs/PROTOCOL.md), below every process crate, so that anything that steps a
//! [`crate::env::Env`] (the Python binding, `sim/python/`) can run exactly the
//! episodes `learner eval` runs, with the same seeds.
//!
//! A setting pairs a scene split with an object split *(paper §5: seen/unseen
//! scenes x known/novel objects)* and a start rule (the training starts, or any start
//! with L >= 1). For each (room type, setting, scene) the list is drawn from its own
//! ChaCha8 stream seeded by SplitMix64 from (eval seed, room, setting, scene); each
//! episode of the list then gets its own action and detector-noise seeds from (action
//! seed, room, setting, position in the list) ([`episode_seeds`]), so its outcome
//! does not depend on the episodes batched with it.
//!
//! These are the rules of `learner::eval::episodes` (`draw_episode_specs`) and
//! `learner::eval::runner` (`evaluate_with`), written once more here because those
//! files are being reworked; the Python tests check the two bit for bit (the random
//! policy's records equal `learner eval-random`'s), until `learner::eval` re-exports
//! this module.

use crate::RoomType;
use crate::catalog::Class;
use crate::env::ObjectSplit;
use crate::generator::Split;
use crate::scene::Cell;
use crate::scene_library::SceneSource;
use crate::seeds::splitmix64;
use crate::world::{World, WorldConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::sync::Arc;

/// Episodes per scene per setting *(paper §5: 250 per scene)*.
pub const DEFAULT_EPISODES: usize = 250;

/// Seed of the episode lists unless the user picks another (`learner eval --eval-seed`).
pub const DEFAULT_EVAL_SEED: u64 = 2019;

/// Seed of the per-episode action RNGs unless the user picks another
/// (`learner eval --action-seed`).
pub const DEFAULT_ACTION_SEED: u64 = 1;

/// How many training scenes the seen settings run in (the built-in 20: 1, 5, 9, 13, 17).
pub const SEEN_EVAL_SCENE_COUNT: usize = 5;

/// Stream tag mixed into an episode's seed for its detector-noise RNG, so the noise
/// and the action samples are independent streams (`learner::eval::runner`'s).
pub const NOISE_STREAM: u64 = 0x6E6F_6973_6500_0001;

/// Positions (in index order) of the training scenes the seen settings run in, out of
/// `count`: all of them up to [`SEEN_EVAL_SCENE_COUNT`], else `i * count / 5`.
pub fn seen_subset(count: usize) -> Vec<usize> {
    if count <= SEEN_EVAL_SCENE_COUNT {
        return (0..count).collect();
    }
    (0..SEEN_EVAL_SCENE_COUNT)
        .map(|i| i * count / SEEN_EVAL_SCENE_COUNT)
        .collect()
}

/// Which scenes a setting runs in.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneSplit {
    /// Five of the training scenes *(paper: "seen scenes")*.
    Seen,
    /// The validation scenes, 21-25 (checkpoint selection).
    Validation,
    /// The test scenes, 26-30 *(paper: "unseen scenes")*.
    Unseen,
}

impl SceneSplit {
    pub const ALL: [SceneSplit; 3] = [SceneSplit::Seen, SceneSplit::Validation, SceneSplit::Unseen];

    /// The generator's split holding these scenes.
    pub fn split(self) -> Split {
        match self {
            SceneSplit::Seen => Split::Train,
            SceneSplit::Validation => Split::Val,
            SceneSplit::Unseen => Split::Test,
        }
    }

    pub fn slug(self) -> &'static str {
        match self {
            SceneSplit::Seen => "seen",
            SceneSplit::Validation => "validation",
            SceneSplit::Unseen => "unseen",
        }
    }
}

/// Which start poses a setting's episodes are drawn from.
#[derive(
    Copy, Clone, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum StartRule {
    /// The poses training starts from (at least the world's minimum start distance).
    #[default]
    Training,
    /// Every pose from which the target is not visible (L >= 1).
    AnyStart,
}

/// One evaluation setting, serialised as eval.json records it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EvalSetting {
    pub scenes: SceneSplit,
    pub objects: ObjectSplit,
    #[serde(default)]
    pub starts: StartRule,
}

impl EvalSetting {
    /// The paper's four settings, in its row order, from the training starts.
    pub const PAPER: [EvalSetting; 4] = [
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Known),
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Novel),
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Known),
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel),
    ];

    /// What `learner eval` reports: the paper's four, then the same from any start.
    pub const fn reported() -> [EvalSetting; 8] {
        let [a, b, c, d] = EvalSetting::PAPER;
        [
            a,
            b,
            c,
            d,
            a.any_start(),
            b.any_start(),
            c.any_start(),
            d.any_start(),
        ]
    }

    pub const fn new(scenes: SceneSplit, objects: ObjectSplit) -> EvalSetting {
        EvalSetting {
            scenes,
            objects,
            starts: StartRule::Training,
        }
    }

    pub const fn any_start(self) -> EvalSetting {
        EvalSetting {
            starts: StartRule::AnyStart,
            ..self
        }
    }

    /// Validation scenes with known objects (model selection).
    pub const fn validation() -> EvalSetting {
        EvalSetting::new(SceneSplit::Validation, ObjectSplit::Known)
    }

    /// `seen-known`, `unseen-novel-any-start`, `validation-known`, ...
    pub fn slug(self) -> String {
        let objects = match self.objects {
            ObjectSplit::Known => "known",
            ObjectSplit::Novel => "novel",
        };
        let starts = match self.starts {
            StartRule::Training => "",
            StartRule::AnyStart => "-any-start",
        };
        format!("{}-{objects}{starts}", self.scenes.slug())
    }

    /// The setting named `slug` (see [`EvalSetting::slug`]), among the reported
    /// settings and validation (from either start rule).
    pub fn parse(slug: &str) -> Option<EvalSetting> {
        let validation = EvalSetting::validation();
        EvalSetting::reported()
            .into_iter()
            .chain([validation, validation.any_start()])
            .find(|s| s.slug() == slug)
    }

    /// The number that tells settings apart in seed mixing (the training starts keep
    /// the code they had before the start rule existed).
    pub fn seed_code(self) -> u64 {
        ((self.starts as u64) << 16) | ((self.scenes as u64) << 8) | self.objects as u64
    }
}

/// One evaluation episode: where it runs, what to find, where the agent starts.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EpisodeSpec {
    /// Benchmark index of the scene.
    pub scene_index: u32,
    pub target: Class,
    pub cell: Cell,
    /// `0..8` (0 = north, clockwise in 45-degree steps).
    pub heading: u8,
}

/// Why an episode list could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    /// Zero episodes per scene were asked for.
    #[error("evaluation needs at least one episode per scene, got 0")]
    NoEpisodes,
    /// The scene source has no scene of the room in the setting's split.
    #[error("{origin} has no {room} scene in the {} split", scenes.slug())]
    NoScenes {
        room: RoomType,
        scenes: SceneSplit,
        origin: String,
    },
    /// No scene of the setting holds a target category of its object split.
    #[error("no {room} scene of setting {} holds a target of its object split", setting.slug())]
    NoTargets {
        room: RoomType,
        setting: EvalSetting,
    },
    /// A scene could not be compiled.
    #[error(transparent)]
    Scene(#[from] crate::SceneError),
}

/// The compiled scenes of one setting's split, in index order.
pub fn compile_split(
    room: RoomType,
    scenes: SceneSplit,
    source: &SceneSource,
    cfg: &WorldConfig,
) -> Result<Vec<Arc<World>>, ProtocolError> {
    let mut worlds = source
        .scenes(room, scenes.split())
        .iter()
        .map(|scene| World::compile(scene, cfg).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
    if worlds.is_empty() {
        return Err(ProtocolError::NoScenes {
            room,
            scenes,
            origin: source.manifest_path().map_or_else(
                || "the built-in scene set".to_string(),
                |path| path.display().to_string(),
            ),
        });
    }
    worlds.sort_by_key(|w| w.scene().index);
    Ok(worlds)
}

/// The worlds of `worlds` (a split's, in index order) a setting runs in: all of
/// them, except that the seen settings use [`seen_subset`].
pub fn evaluated_worlds(scenes: SceneSplit, worlds: &[Arc<World>]) -> Vec<&Arc<World>> {
    match scenes {
        SceneSplit::Seen => seen_subset(worlds.len())
            .into_iter()
            .map(|position| &worlds[position])
            .collect(),
        SceneSplit::Validation | SceneSplit::Unseen => worlds.iter().collect(),
    }
}

/// Draws `per_scene` episodes in each evaluated scene of `worlds` (the setting's
/// split, compiled, in index order), scene by scene: the target uniformly among the
/// object split's categories that are targets there, the start uniformly among the
/// poses the start rule allows. A scene with no target of the split gets none.
pub fn draw_episode_specs(
    room: RoomType,
    setting: EvalSetting,
    worlds: &[Arc<World>],
    per_scene: usize,
    eval_seed: u64,
) -> Result<Vec<EpisodeSpec>, ProtocolError> {
    if per_scene == 0 {
        return Err(ProtocolError::NoEpisodes);
    }
    let mut specs = Vec::new();
    for world in evaluated_worlds(setting.scenes, worlds) {
        let targets: Vec<(Class, Cow<'_, [u32]>)> = setting
            .objects
            .categories(world.config().layout, room)
            .iter()
            .filter(|c| !world.start_states(**c).is_empty())
            .map(|&c| {
                let states = match setting.starts {
                    StartRule::Training => Cow::Borrowed(world.start_states(c)),
                    StartRule::AnyStart => Cow::Owned(world.start_states_at_least(c, 1)),
                };
                (c, states)
            })
            .collect();
        if targets.is_empty() {
            continue;
        }
        let scene_index = world.scene().index;
        let mut rng = ChaCha8Rng::seed_from_u64(specs_seed(eval_seed, room, setting, scene_index));
        for _ in 0..per_scene {
            let (target, states) = &targets[rng.random_range(0..targets.len())];
            let state = states[rng.random_range(0..states.len())] as usize;
            let pose = world.pose(state);
            specs.push(EpisodeSpec {
                scene_index,
                target: *target,
                cell: pose.cell,
                heading: pose.heading,
            });
        }
    }
    if specs.is_empty() {
        return Err(ProtocolError::NoTargets { room, setting });
    }
    Ok(specs)
}

/// The seed of one (room, setting, scene)'s episode list.
fn specs_seed(eval_seed: u64, room: RoomType, setting: EvalSetting, scene_index: u32) -> u64 {
    let per_setting =
        splitmix64(splitmix64(splitmix64(eval_seed) ^ (room as u64 + 1)) ^ setting.seed_code());
    splitmix64(per_setting ^ u64::from(scene_index))
}

/// The two seeds of the `episode`-th episode (its position in the setting's list):
/// `(actions, noise)`. The actions come from `ChaCha8Rng::seed_from_u64(actions)`, one
/// draw per step (the policy's softmax sample); the detector noise from
/// `Env::new(cfg, noise)`.
pub fn episode_seeds(
    action_seed: u64,
    room: RoomType,
    setting: EvalSetting,
    episode: usize,
) -> (u64, u64) {
    let seed =
        splitmix64(splitmix64(splitmix64(action_seed) ^ (room as u64 + 1)) ^ setting.seed_code())
            ^ splitmix64(episode as u64);
    (seed, splitmix64(seed ^ NOISE_STREAM))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_parse_back_and_every_setting_has_its_own_seed_code() {
        let mut codes = Vec::new();
        for setting in EvalSetting::reported()
            .into_iter()
            .chain([EvalSetting::validation()])
        {
            assert_eq!(EvalSetting::parse(&setting.slug()), Some(setting));
            codes.push(setting.seed_code());
        }
        codes.sort();
        codes.dedup();
        assert_eq!(codes.len(), 9);
        assert_eq!(EvalSetting::PAPER[0].seed_code(), 0);
        assert_eq!(EvalSetting::parse("unseen-noval"), None);
    }
}
