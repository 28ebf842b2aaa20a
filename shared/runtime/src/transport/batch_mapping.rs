//! Both directions of the mapping between trajectory messages and trajectory batches,
//! in one place so that they cannot drift apart:
//!
//! - writing: [`RolloutSink`] for [`TrajectoryRegionsMut`], so the actor's
//!   [`RolloutCollector`](crate::rollout::RolloutCollector) collects straight into a
//!   loaned message (zero-copy: no batch in between);
//! - reading: [`copy_message_into_batch`], the learner's copy of one validated message
//!   into its slot of the update batch.
//!
//! Both are time-major (`[T+1][E]` observations, `[T][E]` per-step values), indices are
//! encoded with [`encode_index`] and decoded by the view.

use crate::rollout::RolloutSink;
use crate::transport::messages::{
    TrajectoryLayout, TrajectoryRegionsMut, TrajectoryView, encode_index,
};
use learning::trajectory::TrajectoryBatch;

/// The regions of a trajectory message: E and T come from the region lengths.
impl RolloutSink for TrajectoryRegionsMut<'_> {
    fn steps(&self) -> usize {
        self.rewards.len() / self.envs()
    }
    fn envs(&self) -> usize {
        // targets: (T + 1) E, rewards: T E  =>  E = targets - rewards.
        self.targets.len() - self.rewards.len()
    }
    fn observation_mut(&mut self, t: usize) -> (&mut [f32], &mut [f32]) {
        let rows = self.targets.len();
        let e = self.envs();
        let (v, c) = (self.visual.len() / rows * e, self.scores.len() / rows * e);
        (
            &mut self.visual[t * v..(t + 1) * v],
            &mut self.scores[t * c..(t + 1) * c],
        )
    }
    fn observation(&self, t: usize) -> (&[f32], &[f32]) {
        let rows = self.targets.len();
        let e = self.envs();
        let (v, c) = (self.visual.len() / rows * e, self.scores.len() / rows * e);
        (
            &self.visual[t * v..(t + 1) * v],
            &self.scores[t * c..(t + 1) * c],
        )
    }
    fn set_target(&mut self, slot: usize, target: u32) {
        self.targets[slot] = encode_index(target);
    }
    fn set_step(&mut self, slot: usize, action: u32, reward: f32, done: bool, log_prob: f32) {
        self.actions[slot] = encode_index(action);
        self.rewards[slot] = reward;
        self.dones[slot] = if done { 1.0 } else { 0.0 };
        self.behaviour_log_probs[slot] = log_prob;
    }
}

/// Why a valid message could not be copied into the batch (a mismatch between the
/// message and the batch it was meant for; the message is dropped).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BatchCopyError {
    /// A dimension of the message differs from the batch's.
    #[error("message `{field}` = {message}, the batch holds {batch}")]
    ShapeMismatch {
        /// Which dimension (steps, envs, visual_len, scores_len).
        field: &'static str,
        /// The message's value.
        message: usize,
        /// What the batch needs (per message slot for `envs`).
        batch: usize,
    },
    /// The slot is not below the number of message slots of the batch.
    #[error("message slot {slot} is not below the batch's {slots} slots")]
    SlotOutOfRange {
        /// The requested slot.
        slot: usize,
        /// B / E.
        slots: usize,
    },
}

/// Copies one validated message (T steps of E environments) into message slot `slot`
/// of `batch` (T steps of B = slots × E environments): the message's environment `e`
/// becomes batch column `slot * E + e`. Both are time-major, so for every time step the
/// message's E rows land contiguously inside the batch's B rows of that step:
///
/// ```text
///   batch row t: [ slot 0: E columns | slot 1: E columns | ... ]   (B = M x E)
/// ```
///
/// Visual `[T+1][B][V]`, scores `[T+1][B][C]`, targets `[T+1][B]`, actions, rewards,
/// dones and behaviour log-probs `[T][B]`, and `policy_versions[slot*E..(slot+1)*E]`
/// = the message's policy version. No allocation.
pub fn copy_message_into_batch(
    view: &TrajectoryView<'_>,
    slot: usize,
    batch: &mut TrajectoryBatch,
) -> Result<(), BatchCopyError> {
    let TrajectoryLayout {
        steps,
        envs,
        visual_len,
        scores_len,
    } = view.layout();
    let mismatch = |field, message, batch| {
        Err(BatchCopyError::ShapeMismatch {
            field,
            message,
            batch,
        })
    };
    if steps != batch.steps {
        return mismatch("steps", steps, batch.steps);
    }
    if batch.envs == 0 || !batch.envs.is_multiple_of(envs) {
        return mismatch("envs", envs, batch.envs);
    }
    let observed_rows = (batch.steps + 1) * batch.envs;
    if batch.visual.len() != observed_rows * visual_len {
        return mismatch("visual_len", visual_len, batch.visual.len() / observed_rows);
    }
    if batch.scores.len() != observed_rows * scores_len {
        return mismatch("scores_len", scores_len, batch.scores.len() / observed_rows);
    }
    let slots = batch.envs / envs;
    if slot >= slots {
        return Err(BatchCopyError::SlotOutOfRange { slot, slots });
    }
    let b = batch.envs;
    let column = slot * envs;

    // Observations: T + 1 rows per environment.
    let (visual, scores) = (view.visual(), view.scores());
    let mut targets = view.targets();
    for t in 0..=steps {
        let src = t * envs;
        let dst = t * b + column;
        batch.visual[dst * visual_len..(dst + envs) * visual_len]
            .copy_from_slice(&visual[src * visual_len..(src + envs) * visual_len]);
        batch.scores[dst * scores_len..(dst + envs) * scores_len]
            .copy_from_slice(&scores[src * scores_len..(src + envs) * scores_len]);
        for (out, target) in batch.targets[dst..dst + envs].iter_mut().zip(&mut targets) {
            *out = target;
        }
    }
    // Per-step values: T rows per environment.
    let (rewards, log_probs) = (view.rewards(), view.behaviour_log_probs());
    let mut actions = view.actions();
    let mut dones = view.dones();
    for t in 0..steps {
        let src = t * envs;
        let dst = t * b + column;
        batch.rewards[dst..dst + envs].copy_from_slice(&rewards[src..src + envs]);
        batch.behaviour_log_probs[dst..dst + envs].copy_from_slice(&log_probs[src..src + envs]);
        for (out, action) in batch.actions[dst..dst + envs].iter_mut().zip(&mut actions) {
            *out = action;
        }
        for (out, done) in batch.dones[dst..dst + envs].iter_mut().zip(&mut dones) {
            *out = done;
        }
    }
    batch.policy_versions[column..column + envs].fill(view.policy_version());
    Ok(())
}
