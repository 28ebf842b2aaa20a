//! Integration tests of the actor: the actor process, stepping, and the (ignored) throughput measurement.
//!
//! One test binary for the crate's integration tests (each file below is a module):
//! the suite builds and links one release binary instead of one per file, and the
//! test harness runs the tests of every file in parallel instead of one file after
//! the other.

mod actor_process;
mod common;
mod stepping;
mod throughput;
