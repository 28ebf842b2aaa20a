//! How Rust failures become Python exceptions: bad arguments are `ValueError`s that
//! name the value and the valid ones, stepping without a running episode is
//! `ResetNeeded`, and a Rust panic (a bug) is caught at the boundary and raised as
//! `RuntimeError` instead of unwinding into the interpreter or aborting it.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};

pyo3::create_exception!(
    _native,
    ResetNeeded,
    pyo3::exceptions::PyRuntimeError,
    "step() was called with no running episode: before the first reset(), or after the episode terminated or was truncated."
);

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A `ValueError` for `what` = `given`, listing the names it could have been.
pub fn unknown_name(what: &str, given: &str, valid: &[&str]) -> PyErr {
    value_error(format!(
        "unknown {what} {given:?}; valid {what}s: {}",
        valid.join(", ")
    ))
}

/// Runs `body`, turning a Rust panic into a `RuntimeError` that names it as a bug
/// (the state it was changing may be half-updated: the object should be dropped).
/// Every entry point from Python goes through here.
pub fn guard<T>(body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(result) => result,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".to_string());
            Err(PyRuntimeError::new_err(format!(
                "internal error in priornav's native code (a bug, please report it): {message}"
            )))
        }
    }
}

/// Any displayable error as a `ValueError` (bad input: a world file, a scene
/// directory, a graph variant), with the same message the command line prints.
pub fn invalid<E: std::fmt::Display>(error: E) -> PyErr {
    value_error(error.to_string())
}

/// An error that should not happen on validated input, as a `RuntimeError`.
pub fn internal<E: std::fmt::Display>(error: E) -> PyErr {
    PyRuntimeError::new_err(error.to_string())
}
