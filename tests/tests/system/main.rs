//! System tests: multi-process runs with the real binaries (runtime, supervisor, remote
//! actors, the reproduce script, own data), the Python package's pytest suite and the
//! workspace's layering.
//!
//! One test binary for the crate's integration tests (each file below is a module):
//! the suite builds and links one release binary instead of one per file, and the
//! test harness runs the tests of every file in parallel instead of one file after
//! the other.

mod diagnostics;
mod harness;
mod kill_storm;
mod layering;
mod own_data;
mod python;
mod remote_actors;
mod reproduce;
mod run_lock;
mod runtime;
mod supervisor;
