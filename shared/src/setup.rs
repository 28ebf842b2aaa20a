//! Builds what a run needs from its [`RunConfig`]: the environment configuration,
//! the task samplers for each split, and the policy with its constants (word vectors
//! of the 53 categories and the Kipf-normalised knowledge graph). Shared by the serial
//! trainer, evaluation and `model-info`, so every entry point builds the same model.

use crate::model::{Model, ModelConstants, ModelDims, ModelKind, ModelSizes};
use crate::run_config::{GraphFileRef, RunConfig};
use anyhow::{Context, Result};
use sim::RoomType;
use sim::catalog::NUM_CATEGORIES;
use sim::env::{EnvConfig, ObjectSplit, ObservationLayout, TaskSampler};
use sim::generator::Split;
use sim::graph::{GraphVariant, KnowledgeGraph};
use sim::wordvec::WordVectors;
use sim::world::WorldConfig;

/// The environment configuration of a run: the paper's settings, stop or not, in
/// `world` (see `sim::world::WorldConfig`: v1 or v2).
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
        scores_len: layout.scores_len,
        word_dim,
        num_nodes: NUM_CATEGORIES,
        num_actions: env.num_actions(),
    }
}

/// The model's constant inputs: the shipped word vectors and the knowledge graph
/// (the user's `graph_file`, else the built-in mined one) after the configured
/// ablation, Kipf-normalised.
pub fn model_constants(
    world_seed: u64,
    graph: &GraphVariant,
    graph_file: Option<&GraphFileRef>,
) -> Result<ModelConstants<f32>> {
    let words = WordVectors::builtin().context("loading the shipped word vectors")?;
    let node_words = words
        .category_table()
        .context("embedding the category names")?;
    let base = match graph_file {
        Some(file) => file.load().map_err(anyhow::Error::msg)?,
        None => KnowledgeGraph::builtin(world_seed),
    };
    let graph = graph
        .apply(&base)
        .with_context(|| format!("building the {graph} knowledge graph"))?;
    Ok(ModelConstants {
        node_words,
        adj_norm: graph.normalized_adjacency(),
    })
}

/// Builds the network for a run.
pub fn build_model(
    kind: ModelKind,
    sizes: ModelSizes,
    with_stop: bool,
    world: &WorldConfig,
    world_seed: u64,
    graph: &GraphVariant,
    graph_file: Option<&GraphFileRef>,
) -> Result<Model<f32>> {
    let constants = model_constants(world_seed, graph, graph_file)?;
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
        cfg.world_seed,
        &cfg.graph,
        cfg.graph_file.as_ref(),
    )
}

/// Compiled scenes of one split of a room type, with the targets of one object split.
pub fn task_sampler(
    room: RoomType,
    split: Split,
    objects: ObjectSplit,
    world_seed: u64,
    env: &EnvConfig,
) -> Result<TaskSampler> {
    TaskSampler::generate(room, split, objects, world_seed, &env.world)
        .with_context(|| format!("preparing {room} {split} scenes with {objects:?} objects"))
}
