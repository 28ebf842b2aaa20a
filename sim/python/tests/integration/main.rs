//! Integration tests of the Python binding's crate that need no interpreter (the
//! package's behaviour is tested from Python: `sim/python/tests/*.py`, run by
//! `tests/tests/system/python.rs`). Depending on the library (an rlib besides the
//! cdylib), this target also makes `cargo test --workspace` build the cdylib, the
//! extension module that the system test installs; it uses nothing of it, so no
//! PyO3 symbol is linked here.

mod package;
