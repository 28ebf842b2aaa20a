//! `shared`: the learning core of priornav. Model math (A3C and GCN policies with
//! hand-written backward passes), the V-trace actor-critic loss, RMSProp, the
//! learner's update step, and the checkpoint format.
//!
//! Nothing here does I/O except [`checkpoint`], and nothing panics on data: bad input
//! comes back as an error naming the problem. Input dimensions come from
//! [`ModelDims`], so this crate does not depend on the simulator's types.
//!
//! # Layout
//! - [`scalar`]: the `Real` element type (`f32` in production, `f64` in gradient checks).
//! - [`fnv`]: FNV-1a 64, the stable hash for layout fingerprints and checksums.
//! - [`params`]: the flat parameter buffer's layout table and seeded initialisation.
//! - [`layers`]: dense, GCN and GCN-input layers with forward and backward passes.
//! - [`model`]: `ModelDims`/`ModelSizes`/`ModelKind`, the A3C and GCN `Model`, its
//!   `Workspace`, the random `Policy`, FLOP counts.
//! - [`loss`]: V-trace / n-step targets and the actor-critic loss with its gradients.
//! - [`optim`]: RMSProp with gradient-norm clipping and linear learning-rate decay.
//! - [`trajectory`]: `TrajectoryBatch`, the time-major batch the learner consumes.
//! - [`learner`]: `Learner::update`: forward, loss, backward, clip, RMSProp (no I/O).
//! - [`transport`]: the zero-copy iceoryx2 transport: messages, validation, ports, shutdown.
//! - [`run_config`]: `RunConfig`, the run's `config.json` (one source for every process).
//! - [`setup`]: builds env config, task samplers and the model from a run config.
//! - [`rollout`]: E environments in lockstep, one batched forward per step, into a
//!   `TrajectoryBatch` (used by the actor process and the serial trainer).
//! - [`run_dir`]: run-directory layout, checkpoint discovery with fallback, pruning.
//! - [`checkpoint`]: the atomic, checksummed checkpoint file (the only bincode user).

pub mod checkpoint;
pub mod fnv;
pub mod layers;
pub mod learner;
pub mod loss;
pub mod model;
pub mod optim;
pub mod params;
pub mod rollout;
pub mod run_config;
pub mod run_dir;
pub mod scalar;
pub mod setup;
pub mod trajectory;
pub mod transport;

pub use checkpoint::{Checkpoint, CheckpointError, RngState, TrainingCounters};
pub use learner::{Learner, LearnerConfig, UpdateError, UpdateStats};
pub use loss::{LossConfig, ReturnMode};
pub use model::{
    Model, ModelConstants, ModelDims, ModelError, ModelInputs, ModelKind, ModelOutputs, ModelSizes,
    Policy, Workspace, flops_per_call, flops_per_frame,
};
pub use optim::{RmsProp, RmsPropConfig};
pub use params::ParamLayout;
pub use trajectory::{BatchError, TrajectoryBatch};
