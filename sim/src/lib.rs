//! `sim`: a fast, deterministic, feature-level stand-in for AI2-THOR that keeps the
//! task of "Visual Semantic Navigation using Scene Priors" intact: 4 room types x
//! 30 scenes, the paper's 53 target categories and object split, 45-degree turns on a
//! 0.25 m grid, the 1 m visibility success rule, rewards, step limits and SPL, with
//! object placements that follow real-world priors so a knowledge graph is useful.
//!
//! This crate depends on nothing else in the workspace and knows nothing of models
//! or IPC.
//!
//! # Layout
//! - [`catalog`]: the 53 categories, structural classes, room types and object split.
//! - [`scene`]: scenes as plain data (footprint, objects), JSON-serialisable.
//! - [`validate`]: scene checks and JSON load/save with errors that name the problem.
//! - [`priors`]: placement priors, one data table per room type.
//! - [`generator`]: deterministic scene generation from (room, index, world seed).
//! - [`scene_library`]: the user's scenes: a directory of scene files and a manifest
//!   assigning them to train / val / test; [`scene_library::SceneSource`] says where
//!   a run's scenes come from.
//! - [`appearance`]: frozen appearance vectors and the detector prototypes.
//! - [`world`]: a scene compiled into lookup tables (reachability, visibility, frames,
//!   shortest-path distances).
//! - [`env`]: the episode state machine: reset, step, rewards, observations.
//! - [`metrics`]: success rate and SPL.
//! - [`protocol`]: the evaluation's fixed episode lists and per-episode seeds.
//! - [`wordvec`]: fastText / GloVe text loaders and the shipped 50-d vectors.
//! - [`graph`]: the knowledge graph: mining, Visual Genome loader, normalisation,
//!   ablations.
//! - [`render`]: top-down PNG pictures of scenes, agent poses and paths.
//! - [`edges`]: what a frame shows of small objects against the success rule, measured
//!   (`sim edges`).

pub mod action;
pub mod appearance;
pub mod catalog;
pub mod edges;
pub mod env;
pub mod error_text;
pub mod generator;
pub mod graph;
pub mod metrics;
pub mod priors;
pub mod probe;
pub mod protocol;
pub mod render;
pub mod scene;
pub mod scene_library;
pub mod seeds;
pub mod validate;
pub mod wordvec;
pub mod world;

pub use catalog::{Class, RoomType};
pub use scene::{Cell, Placement, Scene, Side};
pub use validate::SceneError;
