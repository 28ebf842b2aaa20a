//! What an environment is made of, from the names a Python user passes: room, world
//! (a preset or a world file), world seed, scene split, object split, the action set
//! and the episode settings, and the compiled scenes, cached per process so that
//! creating many environments of one room compiles its scenes once.

use crate::errors::{invalid, unknown_name, value_error};
use pyo3::prelude::*;
use sim::RoomType;
use sim::catalog::{Class, NUM_CATEGORIES};
use sim::env::{EnvConfig, ObjectSplit, ObservationLayout, TaskSampler};
use sim::generator::Split;
use sim::scene_library::{SceneLibrary, SceneSource};
use sim::world::{World, WorldConfig, WorldVersion};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

/// Room names as the Python API spells them (`RoomType::slug`).
pub fn room_names() -> Vec<&'static str> {
    RoomType::ALL.iter().map(|r| r.slug()).collect()
}

pub fn parse_room(name: &str) -> PyResult<RoomType> {
    RoomType::parse(name).ok_or_else(|| unknown_name("room", name, &room_names()))
}

pub fn world_names() -> Vec<&'static str> {
    WorldVersion::ALL.iter().map(|v| v.name()).collect()
}

/// The world of `world` (a preset name) or of `world_file` (a JSON world definition,
/// checked as `--world-file` checks it, with the same message).
pub fn parse_world(
    world: Option<&str>,
    world_file: Option<PathBuf>,
    world_seed: u64,
) -> PyResult<WorldConfig> {
    match (world, world_file) {
        (Some(_), Some(_)) => Err(value_error(
            "give world= (a preset) or world_file= (a JSON world definition), not both",
        )),
        (_, Some(path)) => WorldConfig::load(&path).map_err(invalid),
        (name, None) => {
            let name = name.unwrap_or("v2");
            let version = WorldVersion::parse(name)
                .ok_or_else(|| unknown_name("world", name, &world_names()))?;
            Ok(WorldConfig::of_version(version, world_seed))
        }
    }
}

pub fn parse_split(name: &str) -> PyResult<Split> {
    Split::parse(name).ok_or_else(|| unknown_name("split", name, &["train", "val", "test"]))
}

pub fn parse_objects(name: &str) -> PyResult<ObjectSplit> {
    match name.to_ascii_lowercase().as_str() {
        "known" => Ok(ObjectSplit::Known),
        "novel" => Ok(ObjectSplit::Novel),
        _ => Err(unknown_name("object split", name, &["known", "novel"])),
    }
}

/// Everything that fixes an environment's episodes and observations.
#[derive(Clone, Debug)]
pub struct Spec {
    pub room: RoomType,
    pub world_seed: u64,
    pub split: Split,
    pub objects: ObjectSplit,
    pub env: EnvConfig,
    pub layout: ObservationLayout,
    pub source: SceneSource,
    /// `[NUM_CATEGORIES][word_dim]`: the world's built-in name vectors (the model's
    /// word input), the observation's `target_vector` rows.
    pub names: Arc<Vec<f32>>,
    pub word_dim: usize,
}

/// The keyword arguments every environment takes, as the Python layer passes them.
#[derive(Clone, Debug)]
pub struct SpecArgs {
    pub room: String,
    pub world: Option<String>,
    pub world_file: Option<PathBuf>,
    pub world_seed: u64,
    pub split: String,
    pub objects: String,
    pub stop: bool,
    pub step_limit: Option<u32>,
    pub history: usize,
    pub detector_noise: f32,
    pub scenes: Option<PathBuf>,
}

impl Spec {
    pub fn new(args: SpecArgs) -> PyResult<Spec> {
        let room = parse_room(&args.room)?;
        let world = parse_world(args.world.as_deref(), args.world_file, args.world_seed)?;
        let env = EnvConfig {
            with_stop: args.stop,
            step_limit: args.step_limit,
            history: args.history,
            detector_noise: args.detector_noise,
            world,
        };
        env.check().map_err(invalid)?;
        let source = match args.scenes {
            Some(dir) => SceneSource::Files(Arc::new(
                SceneLibrary::load(&dir, &env.world).map_err(invalid)?,
            )),
            None => SceneSource::Generated {
                world_seed: args.world_seed,
                layout: env.world.layout,
            },
        };
        let names = name_vectors(&env.world)?;
        let word_dim = names.len() / NUM_CATEGORIES;
        Ok(Spec {
            room,
            world_seed: args.world_seed,
            split: parse_split(&args.split)?,
            objects: parse_objects(&args.objects)?,
            layout: ObservationLayout::new(&env),
            env,
            source,
            names,
            word_dim,
        })
    }

    /// A sampler over the split's compiled scenes (shared with every other
    /// environment of the same scenes in this process).
    pub fn sampler(&self) -> PyResult<TaskSampler> {
        let worlds = compiled_split(self.room, self.split, &self.source, &self.env.world)?;
        TaskSampler::from_worlds(worlds.to_vec(), self.objects).map_err(|e| {
            value_error(format!(
                "{} {} scenes with {} objects: {e}",
                self.room,
                self.split,
                objects_name(self.objects)
            ))
        })
    }

    pub fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    /// The name vector of category `target`, `[word_dim]`.
    pub fn target_vector(&self, target: Class) -> &[f32] {
        let row = target.index() * self.word_dim;
        &self.names[row..row + self.word_dim]
    }
}

pub fn objects_name(objects: ObjectSplit) -> &'static str {
    match objects {
        ObjectSplit::Known => "known",
        ObjectSplit::Novel => "novel",
    }
}

/// The built-in name vectors a world's model reads: the shipped GloVe vectors or the
/// anchor worlds' random ones, `[NUM_CATEGORIES][D]`, cached per kind.
pub fn name_vectors(world: &WorldConfig) -> PyResult<Arc<Vec<f32>>> {
    static TABLES: OnceLock<Mutex<HashMap<String, Arc<Vec<f32>>>>> = OnceLock::new();
    let key = format!("{:?}", world.names);
    let mut tables = TABLES
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(table) = tables.get(&key) {
        return Ok(Arc::clone(table));
    }
    let table = match world.names {
        sim::wordvec::NameVectors::Glove => sim::wordvec::WordVectors::builtin()
            .and_then(|vectors| vectors.category_table())
            .map_err(crate::errors::internal)?,
        sim::wordvec::NameVectors::RandomGaussian => sim::wordvec::random_category_table(),
    };
    let table = Arc::new(table);
    tables.insert(key, Arc::clone(&table));
    Ok(table)
}

/// The compiled scenes of (`room`, `split`) from `source` under `world`, in index
/// order, compiled once per process for each distinct (scenes, world).
pub fn compiled_split(
    room: RoomType,
    split: Split,
    source: &SceneSource,
    world: &WorldConfig,
) -> PyResult<Arc<Vec<Arc<World>>>> {
    type Cache = Mutex<HashMap<String, Arc<Vec<Arc<World>>>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let origin = match source {
        SceneSource::Generated { world_seed, layout } => {
            format!("generated {world_seed} {layout:?}")
        }
        SceneSource::Files(library) => format!("files {}", library.manifest_path().display()),
    };
    let world_json = serde_json::to_string(world).map_err(crate::errors::internal)?;
    let key = format!("{room:?} {split:?} {origin} {world_json}");
    let cache = CACHE.get_or_init(Default::default);
    if let Some(worlds) = cache
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .get(&key)
    {
        return Ok(Arc::clone(worlds));
    }
    let scenes = source.scenes(room, split);
    if scenes.is_empty() {
        return Err(value_error(format!(
            "{} has no {room} scene in the {split} split",
            source.manifest_path().map_or_else(
                || "the built-in scene set".to_string(),
                |p| p.display().to_string()
            )
        )));
    }
    let mut worlds = scenes
        .iter()
        .map(|scene| World::compile(scene, world).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()
        .map_err(invalid)?;
    worlds.sort_by_key(|w| w.scene().index);
    let worlds = Arc::new(worlds);
    cache
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .insert(key, Arc::clone(&worlds));
    Ok(worlds)
}
