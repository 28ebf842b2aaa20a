//! The evaluation settings and the fixed episode lists they are measured on.
//!
//! A setting pairs a scene split with an object split *(paper §5: seen/unseen scenes
//! x known/novel objects)* and a start rule (the training starts, or any start with
//! L >= 1). For each (room type, setting) the evaluator draws a fixed list of
//! [`EpisodeSpec`]s, a fixed number per scene, from seeded RNGs, so every method
//! (Random, A3C, GCN, each seed) is measured on exactly the same episodes. The list
//! depends only on the room, the setting, the count, the eval seed, the world seed and
//! the world definition: not on the policy and not on the stop setting (start states
//! are the states that do not see the target, whatever the action set), so Tables 1
//! and 2 share episodes too.

use super::EvalError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::RoomType;
use sim::catalog::Class;
use sim::env::{EnvConfig, ObjectSplit};
use sim::generator::Split;
use sim::scene::Cell;
use sim::scene_library::SceneSource;
use sim::seeds::splitmix64;
use sim::world::{World, WorldConfig};
use std::borrow::Cow;
use std::sync::Arc;

/// Episodes per scene per setting *(paper §5: 250 per scene)*: 1,250 per setting in
/// the five unseen (and the five validation) scenes.
pub const DEFAULT_EPISODES: usize = 250;

/// The training scenes the seen settings run in: a fixed subset of five of the 20
/// (the paper's 250 episodes per scene in all 20 would make the seen rows four times
/// as costly as the unseen ones for little extra information). Every fourth scene, so
/// the subset is spread over the generator's index seeds. This is what
/// [`seen_subset`] picks from the built-in scenes.
pub const SEEN_EVAL_SCENES: [u32; 5] = [1, 5, 9, 13, 17];

/// How many training scenes the seen settings run in.
pub const SEEN_EVAL_SCENE_COUNT: usize = 5;

/// Positions (in index order) of the training scenes the seen settings run in, out
/// of `count`: all of them up to [`SEEN_EVAL_SCENE_COUNT`], else that many spread
/// evenly, `i * count / 5` for i = 0..5 (of the built-in 20: [`SEEN_EVAL_SCENES`]).
pub fn seen_subset(count: usize) -> Vec<usize> {
    if count <= SEEN_EVAL_SCENE_COUNT {
        return (0..count).collect();
    }
    (0..SEEN_EVAL_SCENE_COUNT)
        .map(|i| i * count / SEEN_EVAL_SCENE_COUNT)
        .collect()
}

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

/// Which start poses a setting's episodes are drawn from.
#[derive(
    Copy, Clone, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum StartRule {
    /// The poses training starts from: at least the world's `min_start_actions` for
    /// the room type away from seeing the target (world v2: L >= 5, bathrooms L >= 6;
    /// world v1: L >= 1). The paper's tables use these.
    #[default]
    Training,
    /// Every pose from which the target is not visible (L >= 1), for comparison with
    /// evaluations that impose no minimum distance.
    AnyStart,
}

/// One evaluation setting: a scene split crossed with an object split, from the
/// training starts or from any start.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EvalSetting {
    pub scenes: SceneSplit,
    pub objects: ObjectSplit,
    /// Absent in reports written before the rule existed, which used the training starts.
    #[serde(default)]
    pub starts: StartRule,
}

impl EvalSetting {
    /// The four settings of the paper's Tables 1 and 2, in its row order.
    pub const PAPER: [EvalSetting; 4] = [
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Known),
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Novel),
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Known),
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel),
    ];

    /// The paper's four settings from any start (L >= 1), reported beside them.
    pub const PAPER_ANY_START: [EvalSetting; 4] = [
        EvalSetting::PAPER[0].any_start(),
        EvalSetting::PAPER[1].any_start(),
        EvalSetting::PAPER[2].any_start(),
        EvalSetting::PAPER[3].any_start(),
    ];

    /// What `learner eval` and the random baseline measure: [`EvalSetting::PAPER`],
    /// then [`EvalSetting::PAPER_ANY_START`].
    pub const fn reported() -> [EvalSetting; 8] {
        let [a, b, c, d] = EvalSetting::PAPER;
        let [e, f, g, h] = EvalSetting::PAPER_ANY_START;
        [a, b, c, d, e, f, g, h]
    }

    /// A setting with the training starts.
    pub const fn new(scenes: SceneSplit, objects: ObjectSplit) -> EvalSetting {
        EvalSetting {
            scenes,
            objects,
            starts: StartRule::Training,
        }
    }

    /// The same scenes and objects from any start.
    pub const fn any_start(self) -> EvalSetting {
        EvalSetting {
            starts: StartRule::AnyStart,
            ..self
        }
    }

    /// Validation scenes with known objects: the setting that picks the checkpoint
    /// *(paper §5: "we select the models which perform best on the validation set")*.
    pub const fn validation() -> EvalSetting {
        EvalSetting::new(SceneSplit::Validation, ObjectSplit::Known)
    }

    /// `seen-known`, `unseen-novel`, ..., `seen-known-any-start`.
    pub fn slug(self) -> String {
        let starts = match self.starts {
            StartRule::Training => "",
            StartRule::AnyStart => "-any-start",
        };
        format!(
            "{}-{}{starts}",
            self.scenes.slug(),
            objects_slug(self.objects)
        )
    }

    /// The paper's row label: "Seen scenes, known objects" (the training starts; the
    /// any-start settings get their own table, so their label is the same).
    pub fn label(self) -> String {
        format!(
            "{}, {} objects",
            self.scenes.label(),
            objects_slug(self.objects)
        )
    }

    /// Position in the table: the paper's four first, then validation; the
    /// any-start settings in the same order after all of those.
    pub fn row_rank(self) -> usize {
        let training = EvalSetting {
            starts: StartRule::Training,
            ..self
        };
        let rank = EvalSetting::PAPER
            .iter()
            .position(|s| *s == training)
            .unwrap_or(EvalSetting::PAPER.len() + self.objects as usize);
        rank + (self.starts as usize) * (EvalSetting::PAPER.len() + 2)
    }

    /// A number that tells settings apart in seed mixing (the training starts keep
    /// the code they had before the rule existed).
    pub(crate) fn seed_code(self) -> u64 {
        ((self.starts as u64) << 16) | ((self.scenes as u64) << 8) | self.objects as u64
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

impl EpisodeSpec {
    /// Where the episode starts.
    pub fn start(&self) -> StartPose {
        StartPose {
            cell: self.cell,
            heading: self.heading,
        }
    }
}

/// An episode's start pose: its cell and heading, as eval.json records it for every
/// episode (`runner::SettingResult::starts`), so that comparisons can check that two
/// runs ran the same episodes (`reporting::comparisons::paired_episodes`).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct StartPose {
    pub cell: Cell,
    /// `0..8` (0 = north, clockwise in 45-degree steps).
    pub heading: u8,
}

impl std::fmt::Display for StartPose {
    /// `(3, 7) heading 2`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} heading {}", self.cell, self.heading)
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
        let worlds = source
            .scenes(room, scenes.split())
            .iter()
            .map(|scene| World::compile(scene, cfg).map(Arc::new))
            .collect::<Result<Vec<_>, _>>()?;
        if worlds.is_empty() {
            return Err(EvalError::NoScenes {
                room,
                scenes,
                origin: source.manifest_path().map_or_else(
                    || "the built-in scene set".to_string(),
                    |path| path.display().to_string(),
                ),
            });
        }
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

/// The scenes of `scenes` a setting runs in: the whole split, except that the seen
/// settings use a fixed subset of the training scenes ([`seen_subset`]).
fn evaluated_worlds(scenes: &SceneSet) -> Vec<&Arc<World>> {
    let worlds = scenes.worlds();
    match scenes.scenes() {
        SceneSplit::Seen => seen_subset(worlds.len())
            .into_iter()
            .map(|position| &worlds[position])
            .collect(),
        SceneSplit::Validation | SceneSplit::Unseen => worlds.iter().collect(),
    }
}

/// Draws `per_scene` episodes in each evaluated scene of `scenes` (see
/// [`evaluated_worlds`]) for `objects` targets, scene by scene in index order, each
/// scene with its own RNG seeded from (`eval_seed`, room, setting, scene): the target
/// uniformly among the split's categories that are targets there (they have a
/// training start state, `World::start_states`), the start uniformly among the
/// states `starts` allows, as training draws them (docs/PROTOCOL.md). A scene holding no
/// target category of the split gets no episodes.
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
    if per_scene == 0 {
        return Err(EvalError::NoEpisodes);
    }
    let mut specs = Vec::new();
    for world in evaluated_worlds(scenes) {
        // The training starts are the world's own list; any start is computed.
        let targets: Vec<(Class, Cow<'_, [u32]>)> = objects
            .categories(world.config().layout, scenes.room())
            .iter()
            .filter(|c| !world.start_states(**c).is_empty())
            .map(|&c| {
                let states = match starts {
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
        let mut rng =
            ChaCha8Rng::seed_from_u64(specs_seed(eval_seed, scenes.room(), setting, scene_index));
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
        return Err(EvalError::NoTargets {
            room: scenes.room(),
            setting,
        });
    }
    Ok(specs)
}

/// The seed of one (room, setting, scene)'s episodes: distinct streams per room,
/// setting and scene, so adding a setting or a scene never shifts another's episodes.
fn specs_seed(eval_seed: u64, room: RoomType, setting: EvalSetting, scene_index: u32) -> u64 {
    let per_setting =
        splitmix64(splitmix64(splitmix64(eval_seed) ^ (room as u64 + 1)) ^ setting.seed_code());
    splitmix64(per_setting ^ u64::from(scene_index))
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
                seeds.push(specs_seed(7, room, setting, 1));
                seeds.push(specs_seed(7, room, setting, 2));
                seeds.push(specs_seed(7, room, setting.any_start(), 1));
            }
        }
        let mut unique = seeds.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), seeds.len());
        assert_ne!(
            specs_seed(7, RoomType::Kitchen, EvalSetting::PAPER[0], 1),
            specs_seed(8, RoomType::Kitchen, EvalSetting::PAPER[0], 1)
        );
    }
}
