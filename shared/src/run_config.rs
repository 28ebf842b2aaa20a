//! The resolved configuration of a training run, as saved in `config.json` in every
//! run directory. One source of truth: the learner writes it, actors and evaluation
//! read it, so every process builds the same environments and model.

use crate::loss::ReturnMode;
use crate::model::{ModelKind, ModelSizes};
use serde::{Deserialize, Serialize};
use sim::RoomType;
use sim::graph::GraphVariant;
use std::path::PathBuf;

/// Which hidden widths to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Sized for 2-core machines (see `shared::model::ModelSizes::COMPACT`).
    Compact,
    /// The paper's widths: E = 512, G = 1024, H = 512.
    Paper,
}

impl Preset {
    pub fn sizes(self) -> ModelSizes {
        match self {
            Preset::Compact => ModelSizes::COMPACT,
            Preset::Paper => ModelSizes::PAPER,
        }
    }
}

/// The resolved configuration of a run, as saved in `config.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub room: RoomType,
    pub model: ModelKind,
    pub preset: Preset,
    pub sizes: ModelSizes,
    pub frames: u64,
    pub envs: usize,
    pub rollout: usize,
    pub with_stop: bool,
    pub seed: u64,
    pub world_seed: u64,
    pub learning_rate: f64,
    pub return_mode: ReturnMode,
    pub graph: GraphVariant,
    pub run_dir: PathBuf,
    pub log_every_s: f64,
    pub learner_threads: usize,
}

impl RunConfig {
    /// Frames per update: every environment contributes one trajectory of T steps.
    pub fn frames_per_update(&self) -> u64 {
        (self.envs * self.rollout) as u64
    }
}
