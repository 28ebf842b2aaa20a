//! `learning`: the learning math of priornav. Model math (A3C and GCN policies with
//! hand-written backward passes), the V-trace actor-critic loss, RMSProp, the
//! learner's update step, and the checkpoint format.
//!
//! Nothing here knows the simulator, IPC, processes or the command line (the crate
//! depends on neither `sim`, iceoryx2, clap nor anyhow; `tests/tests/system/
//! layering.rs` checks it). The only I/O is [`checkpoint`]'s file, and nothing panics
//! on data: bad input comes back as an error naming the problem. Input dimensions
//! come from [`ModelDims`], so the simulator's types never appear here.
//!
//! # Layout
//! - [`scalar`]: the `Real` element type (`f32` in production, `f64` in gradient checks).
//! - [`fnv`]: FNV-1a 64, the stable hash for layout fingerprints and checksums.
//! - [`params`]: the flat parameter buffer's layout table and seeded initialisation.
//! - [`layers`]: dense, GCN and GCN-input layers with forward and backward passes.
//! - [`model`]: `ModelDims`/`ModelSizes`/`ModelKind`, the A3C and GCN `Model`, its
//!   `Workspace`, the random `Policy`, FLOP counts.
//! - [`sampling`]: the behaviour policy's action and log-probability from the logits.
//! - [`loss`]: V-trace / n-step targets and the actor-critic loss with its gradients.
//! - [`optim`]: RMSProp with gradient-norm clipping and linear learning-rate decay.
//! - [`trajectory`]: `TrajectoryBatch`, the time-major batch the learner consumes.
//! - [`update`]: `Learner::update`: forward, loss, backward, clip, RMSProp.
//! - [`checkpoint`]: the atomic, checksummed checkpoint file (the only bincode user).

pub mod checkpoint;
pub mod fnv;
pub mod layers;
pub mod loss;
pub mod model;
pub mod optim;
pub mod params;
pub mod sampling;
pub mod scalar;
pub mod trajectory;
pub mod update;

pub use checkpoint::{Checkpoint, CheckpointError, RngState, TrainingCounters};
pub use loss::{LossConfig, ReturnMode};
pub use model::{
    Model, ModelConstants, ModelDims, ModelError, ModelInputs, ModelKind, ModelOutputs, ModelSizes,
    Policy, Workspace, flops_per_call, flops_per_frame,
};
pub use optim::{RmsProp, RmsPropConfig};
pub use params::ParamLayout;
pub use trajectory::{BatchError, TrajectoryBatch};
pub use update::{Learner, LearnerConfig, PhaseMarks, UpdateError, UpdatePhase, UpdateStats};
