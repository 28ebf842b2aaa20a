//! Integration tests of the learner crate: evaluation, learning, plots, model selection, `learner serve`, supervisor, weights files.
//!
//! One test binary for the crate's integration tests (each file below is a module):
//! the suite builds and links one release binary instead of one per file, and the
//! test harness runs the tests of every file in parallel instead of one file after
//! the other.

mod eval;
mod learning;
mod plots;
mod selection;
mod serve;
mod supervisor;
mod weights;
