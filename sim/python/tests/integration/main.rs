//! Integration tests of the Python binding's crate that need no interpreter (the
//! package's behaviour is tested from Python: `sim/python/tests/*.py`, run by
//! `tests/tests/system/python.rs`). Having an integration test also makes
//! `cargo test --workspace` build this crate's cdylib, the extension module that the
//! system test installs.

mod package;
