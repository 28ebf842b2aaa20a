//! The in-memory batch of trajectories the learner consumes.
//!
//! Time-major: index `[t][b]` is flat `t * B + b`. Observations have T + 1 rows per
//! environment: rows `0..T` are the observations the actions were taken in, row `T` is
//! the observation after the last step, whose value bootstraps the returns. The serial
//! trainer fills one directly; the multi-process learner copies a received message's
//! payload into one.
//!
//! | field | type | shape | meaning |
//! |---|---|---|---|
//! | `visual` | f32 | [T+1][B][V] | 4 stacked frames |
//! | `scores` | f32 | [T+1][B][C] | detector scores in [0, 1] |
//! | `targets` | u32 | [T+1][B] | target category (can change at an episode reset) |
//! | `actions` | u32 | [T][B] | action taken |
//! | `rewards` | f32 | [T][B] | reward received |
//! | `dones` | bool | [T][B] | the episode ended with this step |
//! | `behaviour_log_probs` | f32 | [T][B] | log μ(a_t \| x_t) of the acting policy |
//! | `policy_versions` | u64 | [B] | version of the weights that acted |

use crate::model::ModelDims;

/// T steps from each of B environments.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrajectoryBatch {
    /// T.
    pub steps: usize,
    /// B.
    pub envs: usize,
    /// [T+1][B][V]
    pub visual: Vec<f32>,
    /// [T+1][B][C]
    pub scores: Vec<f32>,
    /// [T+1][B]
    pub targets: Vec<u32>,
    /// [T][B]
    pub actions: Vec<u32>,
    /// [T][B]
    pub rewards: Vec<f32>,
    /// [T][B]
    pub dones: Vec<bool>,
    /// [T][B]
    pub behaviour_log_probs: Vec<f32>,
    /// [B]
    pub policy_versions: Vec<u64>,
}

/// Why a batch cannot be used. The learner drops such a batch; it never reaches the
/// weights.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BatchError {
    /// T or B is zero.
    #[error("empty batch: steps = {steps}, envs = {envs}")]
    Empty {
        /// T.
        steps: usize,
        /// B.
        envs: usize,
    },
    /// A field's length disagrees with T, B and the model dimensions.
    #[error("batch field `{field}` holds {actual} values, expected {expected}")]
    Length {
        /// Field name.
        field: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// A float field holds NaN or infinity.
    #[error("batch field `{field}` has a non-finite value at flat index {index}")]
    NonFinite {
        /// Field name.
        field: &'static str,
        /// First offending index.
        index: usize,
    },
    /// An action is not below the model's action count.
    #[error("action {action} at flat index {index} is not below num_actions = {num_actions}")]
    ActionOutOfRange {
        /// Flat index.
        index: usize,
        /// The action.
        action: u32,
        /// |A|.
        num_actions: usize,
    },
    /// A target is not a graph node.
    #[error("target {target} at flat index {index} is not below num_nodes = {num_nodes}")]
    TargetOutOfRange {
        /// Flat index.
        index: usize,
        /// The target.
        target: u32,
        /// N.
        num_nodes: usize,
    },
    /// A behaviour log-probability is positive (probabilities are at most 1).
    #[error("behaviour log-probability {value} at flat index {index} is positive")]
    PositiveLogProb {
        /// Flat index.
        index: usize,
        /// The value.
        value: f32,
    },
}

impl TrajectoryBatch {
    /// Copies the columns (environments) `envs` of this batch into `out`, resizing it:
    /// `out` is then the batch of those environments alone, time-major like this one.
    pub fn copy_envs_into(&self, envs: std::ops::Range<usize>, out: &mut TrajectoryBatch) {
        let (steps, b, width) = (self.steps, self.envs, envs.len());
        let observed = (steps + 1) * b;
        let visual_len = self.visual.len().checked_div(observed).unwrap_or(0);
        let scores_len = self.scores.len().checked_div(observed).unwrap_or(0);
        out.steps = steps;
        out.envs = width;
        fn gather<T: Copy>(
            src: &[T],
            rows: usize,
            b: usize,
            per: usize,
            envs: &std::ops::Range<usize>,
            dst: &mut Vec<T>,
        ) {
            dst.clear();
            for t in 0..rows {
                let row = t * b;
                dst.extend_from_slice(&src[(row + envs.start) * per..(row + envs.end) * per]);
            }
        }
        gather(
            &self.visual,
            steps + 1,
            b,
            visual_len,
            &envs,
            &mut out.visual,
        );
        gather(
            &self.scores,
            steps + 1,
            b,
            scores_len,
            &envs,
            &mut out.scores,
        );
        gather(&self.targets, steps + 1, b, 1, &envs, &mut out.targets);
        gather(&self.actions, steps, b, 1, &envs, &mut out.actions);
        gather(&self.rewards, steps, b, 1, &envs, &mut out.rewards);
        gather(&self.dones, steps, b, 1, &envs, &mut out.dones);
        gather(
            &self.behaviour_log_probs,
            steps,
            b,
            1,
            &envs,
            &mut out.behaviour_log_probs,
        );
        out.policy_versions.clear();
        out.policy_versions
            .extend_from_slice(&self.policy_versions[envs]);
    }

    /// An all-zero batch of the right shape (actions 0, targets 0, no episode ends).
    pub fn zeros(steps: usize, envs: usize, dims: &ModelDims) -> Self {
        let (rows, observed) = (steps * envs, (steps + 1) * envs);
        Self {
            steps,
            envs,
            visual: vec![0.0; observed * dims.visual_len],
            scores: vec![0.0; observed * dims.detections_len()],
            targets: vec![0; observed],
            actions: vec![0; rows],
            rewards: vec![0.0; rows],
            dones: vec![false; rows],
            behaviour_log_probs: vec![0.0; rows],
            policy_versions: vec![0; envs],
        }
    }

    /// Frames in the batch: T * B.
    pub fn frames(&self) -> u64 {
        (self.steps * self.envs) as u64
    }

    /// Checks shapes, finiteness and index ranges against the model's dimensions.
    pub fn validate(&self, dims: &ModelDims) -> Result<(), BatchError> {
        let (steps, envs) = (self.steps, self.envs);
        if steps == 0 || envs == 0 {
            return Err(BatchError::Empty { steps, envs });
        }
        let (rows, observed) = (steps * envs, (steps + 1) * envs);
        let lengths = [
            ("visual", observed * dims.visual_len, self.visual.len()),
            (
                "scores",
                observed * dims.detections_len(),
                self.scores.len(),
            ),
            ("targets", observed, self.targets.len()),
            ("actions", rows, self.actions.len()),
            ("rewards", rows, self.rewards.len()),
            ("dones", rows, self.dones.len()),
            ("behaviour_log_probs", rows, self.behaviour_log_probs.len()),
            ("policy_versions", envs, self.policy_versions.len()),
        ];
        for (field, expected, actual) in lengths {
            if expected != actual {
                return Err(BatchError::Length {
                    field,
                    expected,
                    actual,
                });
            }
        }
        for (field, values) in [
            ("visual", &self.visual),
            ("scores", &self.scores),
            ("rewards", &self.rewards),
            ("behaviour_log_probs", &self.behaviour_log_probs),
        ] {
            if let Some(index) = values.iter().position(|value| !value.is_finite()) {
                return Err(BatchError::NonFinite { field, index });
            }
        }
        if let Some((index, &value)) = self
            .behaviour_log_probs
            .iter()
            .enumerate()
            .find(|(_, v)| **v > 0.0)
        {
            return Err(BatchError::PositiveLogProb { index, value });
        }
        if let Some((index, &action)) = self
            .actions
            .iter()
            .enumerate()
            .find(|(_, a)| **a as usize >= dims.num_actions)
        {
            return Err(BatchError::ActionOutOfRange {
                index,
                action,
                num_actions: dims.num_actions,
            });
        }
        if let Some((index, &target)) = self
            .targets
            .iter()
            .enumerate()
            .find(|(_, t)| **t as usize >= dims.num_nodes)
        {
            return Err(BatchError::TargetOutOfRange {
                index,
                target,
                num_nodes: dims.num_nodes,
            });
        }
        Ok(())
    }
}
