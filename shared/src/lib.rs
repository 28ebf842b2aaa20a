//! `shared`: the learning core of priornav. Model math (A3C and GCN policies with
//! hand-written backward passes), the V-trace actor-critic loss, RMSProp, the
//! learner's update step, and the checkpoint format.
//!
//! Nothing here does I/O except [`checkpoint`], and nothing panics on data: bad input
//! comes back as an error naming the problem.
//!
//! # Layout
//! - [`checkpoint`]: the atomic, checksummed checkpoint file (the only bincode user).
//! - [`scalar`]: the `Real` element type (`f32` in production, `f64` in gradient checks).
//! - [`fnv`]: FNV-1a 64, the stable hash for layout fingerprints and checksums.
//! - [`params`]: the flat parameter buffer's layout table and seeded initialisation.
//! - [`layers`]: dense, GCN and GCN-input layers with forward and backward passes.
//! - [`loss`]: V-trace / n-step targets and the actor-critic loss with its gradients.
//! - [`model`]: `ModelDims`/`ModelSizes`/`ModelKind`, the A3C and GCN `Model`, `Workspace`,
//!   the random `Policy`, FLOP counts.
//! - [`optim`]: RMSProp with gradient-norm clipping and linear learning-rate decay.
pub mod checkpoint;
pub mod fnv;
pub mod layers;
pub mod loss;
pub mod model;
pub mod optim;
pub mod params;
pub mod scalar;
