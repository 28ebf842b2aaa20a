//! Integration tests of the simulator: CLI, the world's edges, generator, knowledge graph, priors, rendering, scene files, word vectors, world compilation.
//!
//! One test binary for the crate's integration tests (each file below is a module):
//! the suite builds and links one release binary instead of one per file, and the
//! test harness runs the tests of every file in parallel instead of one file after
//! the other. `env.rs` stays a binary of its own: it installs a counting global
//! allocator to check that stepping never allocates, which tests running beside it
//! would disturb.

mod anchor;
mod cli;
mod edges;
mod generator;
mod graph;
mod priors;
mod probe;
mod render;
mod scene_json;
mod wordvec;
mod world;
