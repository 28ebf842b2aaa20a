//! Builds what a run needs from its [`RunConfig`]: the environment configuration,
//! the task samplers for each split, and the policy with its constants (word vectors
//! of the 53 categories and the Kipf-normalised knowledge graph). Shared by the serial
//! trainer, evaluation and `model-info`, so every entry point builds the same model.

use crate::rollout::RolloutCollector;
use crate::run_config::{GraphFileRef, RunConfig, WordVectorsRef};
use anyhow::{Context, Result};
use learning::model::{Model, ModelConstants, ModelDims, ModelKind, ModelSizes};
use sim::RoomType;
use sim::catalog::NUM_CATEGORIES;
use sim::env::{EnvConfig, ObjectSplit, ObservationLayout, TaskSampler};
use sim::generator::Split;
use sim::graph::{GraphVariant, KnowledgeGraph};
use sim::scene_library::SceneSource;
use sim::wordvec::WordVectors;
use sim::world::WorldConfig;
use std::sync::Arc;

/// The environment configuration of a run: the paper's settings, stop or not, in
/// `world` (see `sim::world::WorldConfig`: v1, v2, anchor, anchor-spread or anchor-spread-bathroom).
pub fn env_config(with_stop: bool, world: &WorldConfig) -> EnvConfig {
    EnvConfig {
        with_stop,
        world: world.clone(),
        ..EnvConfig::default()
    }
}

/// Model input and output sizes for an environment configuration.
pub fn model_dims(env: &EnvConfig, word_dim: usize) -> ModelDims {
    let layout = ObservationLayout::new(env);
    ModelDims {
        visual_len: layout.visual_len,
        scores_len: layout.num_detectors,
        word_dim,
        num_nodes: NUM_CATEGORIES,
        num_actions: env.num_actions(),
    }
}

/// Where a model's constants come from: the knowledge graph (the user's file or the
/// built-in mined one, then the ablation) and the word vectors (the user's file or
/// the shipped GloVe 50-d).
#[derive(Clone, Debug, PartialEq)]
pub struct Knowledge {
    /// Seeds the built-in graph's mining corpus.
    pub world_seed: u64,
    /// How the mining corpus is generated (the world's layout).
    pub layout: sim::priors::PlacementLayout,
    /// The built-in name vectors (the world's), unless `word_vectors` names a file.
    pub names: sim::wordvec::NameVectors,
    pub graph: GraphVariant,
    pub graph_file: Option<GraphFileRef>,
    pub word_vectors: Option<WordVectorsRef>,
}

impl Knowledge {
    /// The built-in mined graph and the shipped word vectors.
    pub fn builtin(world_seed: u64) -> Knowledge {
        Knowledge {
            world_seed,
            layout: sim::priors::PlacementLayout::Standard,
            names: sim::wordvec::NameVectors::Glove,
            graph: GraphVariant::Mined,
            graph_file: None,
            word_vectors: None,
        }
    }

    /// What `cfg` trains with.
    pub fn of_run(cfg: &RunConfig) -> Knowledge {
        Knowledge {
            world_seed: cfg.world_seed,
            layout: cfg.world.layout,
            names: cfg.world.names,
            graph: cfg.graph,
            graph_file: cfg.graph_file.clone(),
            word_vectors: cfg.word_vectors.clone(),
        }
    }
}

/// The model's constant inputs: the category names' word vectors, the knowledge
/// graph after the configured ablation, Kipf-normalised, and each category's own
/// detector among the world's `detectors`. A recorded file that has
/// changed since it was recorded is an error naming it.
pub fn model_constants(
    knowledge: &Knowledge,
    detectors: sim::catalog::DetectorSet,
) -> Result<ModelConstants<f32>> {
    let node_words = match &knowledge.word_vectors {
        Some(file) => file.load().map_err(anyhow::Error::msg)?,
        None => match knowledge.names {
            sim::wordvec::NameVectors::Glove => WordVectors::builtin()
                .context("loading the shipped word vectors")?
                .category_table()
                .context("embedding the category names")?,
            sim::wordvec::NameVectors::RandomGaussian => sim::wordvec::random_category_table(),
        },
    };
    let base = match &knowledge.graph_file {
        Some(file) => file.load().map_err(anyhow::Error::msg)?,
        None => KnowledgeGraph::builtin_in(knowledge.layout, knowledge.world_seed),
    };
    let graph = &knowledge.graph;
    let graph = graph
        .apply(&base)
        .with_context(|| format!("building the {graph} knowledge graph"))?;
    Ok(ModelConstants {
        node_words,
        adj_norm: graph.normalized_adjacency(),
        node_detectors: detectors.category_detectors(),
    })
}

/// Builds the network; its word input size follows the word vectors' dimension.
pub fn build_model(
    kind: ModelKind,
    sizes: ModelSizes,
    with_stop: bool,
    world: &WorldConfig,
    knowledge: &Knowledge,
) -> Result<Model<f32>> {
    let constants = model_constants(knowledge, world.detectors)?;
    let word_dim = constants.node_words.len() / NUM_CATEGORIES;
    let dims = model_dims(&env_config(with_stop, world), word_dim);
    Model::new(kind, dims, sizes, constants).context("building the model")
}

/// Builds the network described by a run configuration.
pub fn model_for_run(cfg: &RunConfig) -> Result<Model<f32>> {
    build_model(
        cfg.model,
        cfg.sizes,
        cfg.with_stop,
        &cfg.world,
        &Knowledge::of_run(cfg),
    )
}

/// Where a run's scenes come from: its scene directory (re-read and checked against
/// what the run recorded), else the scenes generated from its world seed.
pub fn scene_source(cfg: &RunConfig) -> Result<SceneSource> {
    Ok(match &cfg.scenes {
        Some(files) => SceneSource::Files(Arc::new(
            files.load(&cfg.world).map_err(anyhow::Error::msg)?,
        )),
        None => SceneSource::Generated {
            world_seed: cfg.world_seed,
            layout: cfg.world.layout,
        },
    })
}

/// Compiled scenes of one split of a room type, with the targets of one object split.
pub fn task_sampler(
    room: RoomType,
    split: Split,
    objects: ObjectSplit,
    scenes: &SceneSource,
    env: &EnvConfig,
) -> Result<TaskSampler> {
    TaskSampler::from_scenes(&scenes.scenes(room, split), objects, &env.world)
        .with_context(|| format!("preparing {room} {split} scenes with {objects:?} objects"))
}

/// The training experience of a run: `cfg.envs` environments over its room's train
/// scenes with known objects, stepped and sampled from the stream `stream_seed` (see
/// `sim::seeds`), under the run's start curriculum (the caller tells it the learner's
/// frames). The actor process and the serial trainer both collect with it.
pub fn training_collector(cfg: &RunConfig, stream_seed: u64) -> Result<RolloutCollector> {
    let env = env_config(cfg.with_stop, &cfg.world);
    let sampler = task_sampler(
        cfg.room,
        Split::Train,
        ObjectSplit::Known,
        &scene_source(cfg)?,
        &env,
    )?;
    let mut collector = RolloutCollector::new(&env, sampler, cfg.envs, stream_seed)
        .context("starting the environments")?;
    collector.set_curriculum(cfg.start_curriculum());
    Ok(collector)
}

/// The learner's hyperparameters for a run, all from its config: the constants of
/// `cfg.hyperparameters`, the learning rate decaying over `cfg.frames`, the return
/// mode. (The actors of an actor-gradients run take their loss settings from it too.)
pub fn learner_config(cfg: &RunConfig) -> learning::update::LearnerConfig {
    let h = &cfg.hyperparameters;
    learning::update::LearnerConfig {
        loss: learning::loss::LossConfig {
            gamma: h.gamma,
            entropy_coef: h.entropy_coef,
            value_coef: h.value_coef,
            return_mode: cfg.return_mode,
            rho_bar: h.rho_bar,
            c_bar: h.c_bar,
        },
        optimizer: learning::optim::RmsPropConfig {
            learning_rate: cfg.learning_rate,
            alpha: h.rmsprop_alpha,
            eps: h.rmsprop_eps,
            max_grad_norm: h.max_grad_norm,
            total_frames: cfg.frames,
        },
    }
}
