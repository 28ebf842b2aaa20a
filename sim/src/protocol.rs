//! The evaluation protocol's settings, fixed episode lists and per-episode seeds
//! (docs/PROTOCOL.md), below every process crate: `learner eval` (through
//! `learner::eval::episodes`, which adds the checked scene sets) and the Python
//! binding (`sim/python/`) draw and seed episodes with this one code, so a Python
//! agent runs exactly the episodes, with the same seeds, that `learner eval` runs.
//!
//! A setting pairs a scene split with an object split *(paper §5: seen/unseen scenes
//! x known/novel objects)* and a start rule (the training starts, or any start with
//! L >= 1). For each (room type, setting) a fixed list of [`EpisodeSpec`]s is drawn,
//! a fixed number per scene, each scene from its own ChaCha8 stream seeded by
//! SplitMix64 from (eval seed, room, setting, scene), so every method (Random, A3C,
//! GCN, each seed) is measured on exactly the same episodes. The list depends only on
//! the room, the setting, the count, the eval seed, the world seed and the world
//! definition: not on the policy and not on the stop setting (start states are the
//! states that do not see the target, whatever the action set), so Tables 1 and 2
//! share episodes too. Each episode of a list then gets its own action and
//! detector-noise seeds from (action seed, room, setting, position in the list)
//! ([`episode_seeds`]), so its outcome does not depend on the episodes batched with it.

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

/// Seed of the per-episode action RNGs unless the user picks another
/// (`learner eval --action-seed`).
pub const DEFAULT_ACTION_SEED: u64 = 1;

/// Stream tag mixed into an episode's seed for its detector-noise RNG, so the noise
/// and the action samples are independent streams.
pub const NOISE_STREAM: u64 = 0x6E6F_6973_6500_0001;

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
    pub const ALL: [SceneSplit; 3] = [SceneSplit::Seen, SceneSplit::Validation, SceneSplit::Unseen];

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

    /// The setting named `slug` (see [`EvalSetting::slug`]), among the reported
    /// settings and validation (from either start rule).
    pub fn parse(slug: &str) -> Option<EvalSetting> {
        let validation = EvalSetting::validation();
        EvalSetting::reported()
            .into_iter()
            .chain([validation, validation.any_start()])
            .find(|s| s.slug() == slug)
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
    pub fn seed_code(self) -> u64 {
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
/// split, compiled, in index order; see [`evaluated_worlds`]), scene by scene, each
/// scene with its own RNG seeded from (`eval_seed`, room, setting, scene): the target
/// uniformly among the object split's categories that are targets there (they have a
/// training start state, `World::start_states`), the start uniformly among the
/// states the start rule allows, as training draws them (docs/PROTOCOL.md). A scene
/// holding no target category of the split gets no episodes.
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

/// The seed of one (room, setting, scene)'s episodes: distinct streams per room,
/// setting and scene, so adding a setting or a scene never shifts another's episodes.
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
