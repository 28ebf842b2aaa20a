//! `actor`: the actor process of priornav's multi-process trainer. One actor owns E
//! environments of its run's room type (train scenes, known objects), steps them in
//! lockstep with one batched policy forward pass per step, and streams T-step
//! trajectories to the learner over iceoryx2, written in place into loaned
//! shared-memory samples; it takes the newest weights the learner publishes between
//! rollouts and keeps running across learner restarts. A remote actor
//! (`actor --connect`) runs the same loop over a Zenoh session with a learner on
//! another host (`remote`), taking the run's configuration from that learner.
//!
//! Architecture invariant: depends on `learning`, `runtime`, `remote` and `sim` only,
//! never on `learner`.
//!
//! # Layout
//! - [`stepping`]: `Actor`, the stepping logic (environments, policy, own weights copy),
//!   no IPC, clock or signals.
//! - [`process`]: `run_actor` / `run_remote_actor`, the plumbing (the link to the
//!   learner, handshake, loan/rollout/send loop, learner loss and return, idle clock,
//!   status lines).

pub mod process;
pub mod stepping;

pub use process::{
    ActorCounters, ActorExit, ActorOptions, ActorReport, CYCLE, DEFAULT_MAX_IDLE,
    DEFAULT_STATUS_EVERY, ProcessError, RemoteTarget, run_actor, run_remote_actor,
};
pub use stepping::{Actor, ActorError};
