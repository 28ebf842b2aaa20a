//! [`ShutdownFlag`]: SIGINT and SIGTERM turned into an `Arc<AtomicBool>` that every
//! actor, learner and supervisor loop polls, so a signal ends the process through its
//! normal path (final checkpoint, ports dropped, shared memory removed) instead of
//! killing it mid-write.
//!
//! Why not iceoryx2's own handling: with `SignalHandlingMode::HandleTerminationRequests`
//! (its default) iceoryx2 installs a handler that only records the signal, so SIGINT is
//! swallowed unless the loop happens to call `Node::wait`, and its handler replaces
//! (does not chain) any handler installed before it. This module's nodes are therefore
//! built with `SignalHandlingMode::Disabled` (see [`super::TransportNode`]); a `WaitSet`
//! must be built with `.signal_handling_mode(SignalHandlingMode::Disabled)` too, or its
//! first wait would take the signals away from this flag.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

use super::TransportError;

/// Set once SIGINT or SIGTERM arrived (or [`ShutdownFlag::request`] was called).
///
/// Shutdown protocol: install it first thing in `main`; every loop checks
/// [`ShutdownFlag::requested`] at least once per cycle (`Node::wait` returns early on a
/// signal, so a loop sleeping in it wakes at once), leaves the loop, finishes the work
/// in hand (the learner writes its final checkpoint), and returns from `main`, dropping
/// its ports. A second signal is treated like the first: the flag is already set.
/// The handlers stay registered for the life of the process.
#[derive(Clone, Debug)]
pub struct ShutdownFlag {
    flag: Arc<AtomicBool>,
}

impl ShutdownFlag {
    /// Registers SIGINT and SIGTERM handlers that set the flag.
    pub fn install() -> Result<Self, TransportError> {
        let flag = Arc::new(AtomicBool::new(false));
        for (signal, name) in [(SIGINT, "SIGINT"), (SIGTERM, "SIGTERM")] {
            signal_hook::flag::register(signal, Arc::clone(&flag)).map_err(|error| {
                TransportError::Signal {
                    signal: name,
                    message: error.to_string(),
                }
            })?;
        }
        Ok(ShutdownFlag { flag })
    }

    /// Whether shutdown was requested.
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }

    /// Requests shutdown from inside the process (same effect as a signal).
    pub fn request(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }

    /// The underlying flag, for code that wants to share it directly.
    pub fn as_atomic(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.flag)
    }
}
