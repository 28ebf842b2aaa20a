//! The evaluation settings and the fixed episode lists they are measured on.
//!
//! A setting pairs a scene split with an object split *(paper §5: seen/unseen scenes
//! x known/novel objects)*. For each (room type, setting) the evaluator draws a fixed
//! list of [`EpisodeSpec`]s from a seeded RNG, so every method (Random, A3C, GCN, each
//! seed) is measured on exactly the same episodes. The list depends only on the room,
//! the setting, the count, the eval seed, the world seed and the perception geometry:
//! not on the policy and not on the stop setting (start states are the states that do
//! not see the target, whatever the action set), so Tables 1 and 2 share episodes too.

use super::{EvalError, splitmix64};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::RoomType;
use sim::catalog::Class;
use sim::env::{EnvConfig, ObjectSplit};
use sim::generator::{Split, split_scenes};
use sim::scene::Cell;
use sim::world::{World, WorldConfig};
use std::sync::Arc;

/// Episodes per room type per setting *(paper §5: 250)*.
pub const DEFAULT_EPISODES: usize = 250;

/// Seed of the episode lists unless the user picks another. Any fixed value works;
/// what matters is that every method uses the same one.
pub const DEFAULT_EVAL_SEED: u64 = 2019;

/// Which scenes a setting runs in.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneSplit {
    /// The training scenes, 1-20 *(paper: "seen scenes")*.
    Seen,
    /// The validation scenes, 21-25 (checkpoint selection).
    Validation,
    /// The test scenes, 26-30 *(paper: "unseen scenes")*.
    Unseen,
}

impl SceneSplit {
    /// The generator's split holding these scenes.
    pub fn split(self) -> Split {
        match self {
            SceneSplit::Seen => Split::Train,
            SceneSplit::Validation => Split::Val,
            SceneSplit::Unseen => Split::Test,
        }
    }

    /// Lower-case name used in file names and seeds.
    pub fn slug(self) -> &'static str {
        match self {
            SceneSplit::Seen => "seen",
            SceneSplit::Validation => "validation",
            SceneSplit::Unseen => "unseen",
        }
    }

    /// The paper's wording, for table rows.
    pub fn label(self) -> &'static str {
        match self {
            SceneSplit::Seen => "Seen scenes",
            SceneSplit::Validation => "Validation scenes",
            SceneSplit::Unseen => "Unseen scenes",
        }
    }
}

impl std::fmt::Display for SceneSplit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.slug())
    }
}

/// One evaluation setting: a scene split crossed with an object split.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EvalSetting {
    pub scenes: SceneSplit,
    pub objects: ObjectSplit,
}

impl EvalSetting {
    /// The four settings of the paper's Tables 1 and 2, in its row order.
    pub const PAPER: [EvalSetting; 4] = [
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Known),
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Novel),
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Known),
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel),
    ];

    pub const fn new(scenes: SceneSplit, objects: ObjectSplit) -> EvalSetting {
        EvalSetting { scenes, objects }
    }

    /// Validation scenes with known objects: the setting that picks the checkpoint
    /// *(paper §5: "we select the models which perform best on the validation set")*.
    pub const fn validation() -> EvalSetting {
        EvalSetting::new(SceneSplit::Validation, ObjectSplit::Known)
    }

    /// `seen-known`, `unseen-novel`, ...
    pub fn slug(self) -> String {
        format!("{}-{}", self.scenes.slug(), objects_slug(self.objects))
    }

    /// The paper's row label: "Seen scenes, known objects".
    pub fn label(self) -> String {
        format!(
            "{}, {} objects",
            self.scenes.label(),
            objects_slug(self.objects)
        )
    }

    /// Position in the table: the paper's four first, then validation.
    pub fn row_rank(self) -> usize {
        EvalSetting::PAPER
            .iter()
            .position(|s| *s == self)
            .unwrap_or(EvalSetting::PAPER.len() + self.objects as usize)
    }

    /// A number that tells settings apart in seed mixing.
    pub(crate) fn seed_code(self) -> u64 {
        ((self.scenes as u64) << 8) | self.objects as u64
    }
}

fn objects_slug(objects: ObjectSplit) -> &'static str {
    match objects {
        ObjectSplit::Known => "known",
        ObjectSplit::Novel => "novel",
    }
}

impl std::fmt::Display for EvalSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.slug())
    }
}

/// One evaluation episode: where it runs, what to find, where the agent starts.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EpisodeSpec {
    /// Benchmark index of the scene (1..=30).
    pub scene_index: u32,
    pub target: Class,
    /// Start cell.
    pub cell: Cell,
    /// Start heading, `0..8` (0 = north, clockwise in 45-degree steps).
    pub heading: u8,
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
        let worlds = split_scenes(room, scenes.split(), world_seed)
            .iter()
            .map(|scene| World::compile(scene, cfg).map(Arc::new))
            .collect::<Result<Vec<_>, _>>()?;
        SceneSet::from_worlds(room, scenes, worlds)
    }

    /// A set of already compiled worlds, which must all be `room` scenes whose
    /// indices lie in `scenes`' split.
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
            let index = world.scene().index;
            if !scenes.split().indices().contains(&index) {
                return Err(EvalError::SceneOutsideSplit {
                    scene_index: index,
                    scenes,
                });
            }
        }
        worlds.sort_by_key(|w| w.scene().index);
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
/// [`draw_episode_specs`].
pub fn episode_specs(
    room: RoomType,
    setting: EvalSetting,
    count: usize,
    eval_seed: u64,
    world_seed: u64,
    env_config: &EnvConfig,
) -> Result<Vec<EpisodeSpec>, EvalError> {
    env_config.check()?;
    let scenes = SceneSet::generate(room, setting.scenes, world_seed, &env_config.world)?;
    draw_episode_specs(&scenes, setting.objects, count, eval_seed)
}

/// Draws `count` episodes in `scenes` for `objects` targets with an RNG seeded from
/// (`eval_seed`, room, setting): the scene uniformly among those holding at least one
/// target category of the split, the target uniformly among the split's categories
/// present there, the start uniformly among the states that do not see the target
/// (`World::start_states`), as in training (SPEC 2.4).
pub fn draw_episode_specs(
    scenes: &SceneSet,
    objects: ObjectSplit,
    count: usize,
    eval_seed: u64,
) -> Result<Vec<EpisodeSpec>, EvalError> {
    let setting = EvalSetting::new(scenes.scenes(), objects);
    if count == 0 {
        return Err(EvalError::NoEpisodes);
    }
    // Per world, the split's categories that have at least one start state.
    let candidates: Vec<(&Arc<World>, Vec<Class>)> = scenes
        .worlds()
        .iter()
        .map(|world| {
            let targets = objects
                .categories(scenes.room())
                .iter()
                .copied()
                .filter(|c| !world.start_states(*c).is_empty())
                .collect::<Vec<_>>();
            (world, targets)
        })
        .filter(|(_, targets)| !targets.is_empty())
        .collect();
    if candidates.is_empty() {
        return Err(EvalError::NoTargets {
            room: scenes.room(),
            setting,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(specs_seed(eval_seed, scenes.room(), setting));
    let mut specs = Vec::with_capacity(count);
    for _ in 0..count {
        let (world, targets) = &candidates[rng.random_range(0..candidates.len())];
        let target = targets[rng.random_range(0..targets.len())];
        let starts = world.start_states(target);
        let state = starts[rng.random_range(0..starts.len())] as usize;
        let pose = world.pose(state);
        specs.push(EpisodeSpec {
            scene_index: world.scene().index,
            target,
            cell: pose.cell,
            heading: pose.heading,
        });
    }
    Ok(specs)
}

/// The seed of one (room, setting)'s episode list: distinct streams per room and
/// setting, so adding a setting never shifts another's episodes.
fn specs_seed(eval_seed: u64, room: RoomType, setting: EvalSetting) -> u64 {
    splitmix64(splitmix64(splitmix64(eval_seed) ^ (room as u64 + 1)) ^ setting.seed_code())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_have_the_papers_labels_and_order() {
        let labels: Vec<String> = EvalSetting::PAPER.iter().map(|s| s.label()).collect();
        assert_eq!(
            labels,
            [
                "Seen scenes, known objects",
                "Seen scenes, novel objects",
                "Unseen scenes, known objects",
                "Unseen scenes, novel objects"
            ]
        );
        let ranks: Vec<usize> = EvalSetting::PAPER.iter().map(|s| s.row_rank()).collect();
        assert_eq!(ranks, [0, 1, 2, 3]);
        assert!(EvalSetting::validation().row_rank() >= 4);
        assert_eq!(EvalSetting::validation().slug(), "validation-known");
        assert_eq!(EvalSetting::validation().scenes.split(), Split::Val);
    }

    #[test]
    fn every_room_and_setting_gets_its_own_seed() {
        let mut seeds = Vec::new();
        for room in RoomType::ALL {
            for setting in EvalSetting::PAPER
                .into_iter()
                .chain([EvalSetting::validation()])
            {
                seeds.push(specs_seed(7, room, setting));
            }
        }
        let mut unique = seeds.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), seeds.len());
        assert_ne!(
            specs_seed(7, RoomType::Kitchen, EvalSetting::PAPER[0]),
            specs_seed(8, RoomType::Kitchen, EvalSetting::PAPER[0])
        );
    }
}
