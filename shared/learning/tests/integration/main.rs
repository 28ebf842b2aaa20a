//! Integration tests of the learning math: checkpoints, gradient checks, loss, the update step.
//!
//! One test binary for the crate's integration tests (each file below is a module):
//! the suite builds and links one release binary instead of one per file, and the
//! test harness runs the tests of every file in parallel instead of one file after
//! the other. `no_alloc.rs` stays a binary of its own: it installs a counting
//! global allocator, which tests running beside it would disturb.

mod checkpoint;
mod gradcheck;
mod loss;
mod update;
