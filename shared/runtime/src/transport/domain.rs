//! The task's value domain: what a received trajectory's finite values may be
//! ([`ValueDomain`]), checked by [`super::validate`] after finiteness (which turns an
//! [`OutsideDomain`] into `MessageError::OutOfDomain`).

use super::region::Region;

/// The values a trajectory of the task can hold, beyond being finite: a message
/// outside them is refused (`MessageError::OutOfDomain`), so a buggy actor or a
/// holder of the remote credentials cannot feed the update a reward of 1e6.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueDomain {
    /// The reward values a step can carry; `None`: any finite reward.
    pub rewards: Option<[f32; 2]>,
    /// Every visual and detector float lies within `[-bound, bound]`.
    pub observation_bound: f32,
    /// Behaviour log-probabilities lie within `[min_log_prob, 0]`.
    pub min_log_prob: f32,
}

impl ValueDomain {
    /// The navigation task's domain: rewards are `sim::env::SUCCESS_REWARD` or
    /// `sim::env::STEP_REWARD`, observations within `sim::env::OBSERVATION_BOUND`,
    /// log-probs no lower than the sampler can report over `num_actions`
    /// ([`learning::sampling::min_behaviour_log_prob`]).
    pub fn navigation(num_actions: usize) -> ValueDomain {
        ValueDomain {
            rewards: Some([sim::env::SUCCESS_REWARD, sim::env::STEP_REWARD]),
            observation_bound: sim::env::OBSERVATION_BOUND,
            min_log_prob: learning::sampling::min_behaviour_log_prob(num_actions),
        }
    }

    /// Only finiteness (and log-probs at most 0): for transport tests and benches,
    /// whose payloads are tags, not a task's values.
    pub const ANY_FINITE: ValueDomain = ValueDomain {
        rewards: None,
        observation_bound: f32::MAX,
        min_log_prob: f32::MIN,
    };
}

/// The regions of a trajectory that [`ValueDomain::check`] reads.
#[derive(Clone, Copy, Debug)]
pub(super) struct DomainValues<'a> {
    pub(super) rewards: &'a [f32],
    pub(super) visual: &'a [f32],
    pub(super) scores: &'a [f32],
    pub(super) behaviour_log_probs: &'a [f32],
}

/// The first value found outside the domain: its region, its index there, the value
/// and what the domain allows.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct OutsideDomain {
    pub(super) region: Region,
    pub(super) index: usize,
    pub(super) value: f32,
    pub(super) allowed: String,
}

impl ValueDomain {
    /// The checks of the domain on values already known to be finite. Each is one
    /// branch-free pass; the search for the culprit only runs on a bad message.
    pub(super) fn check(&self, values: DomainValues<'_>) -> Result<(), OutsideDomain> {
        let first_outside =
            |region: Region, values: &[f32], inside: &dyn Fn(f32) -> bool, allowed: String| {
                if values.iter().all(|&v| inside(v)) {
                    return Ok(());
                }
                let (index, &value) = values
                    .iter()
                    .enumerate()
                    .find(|(_, v)| !inside(**v))
                    .unwrap_or((0, &f32::NAN));
                Err(OutsideDomain {
                    region,
                    index,
                    value,
                    allowed,
                })
            };
        if let Some(rewards) = self.rewards {
            first_outside(
                Region::Rewards,
                values.rewards,
                &|v| rewards.contains(&v),
                format!("one of {rewards:?}"),
            )?;
        }
        let bound = self.observation_bound;
        let within = |v: f32| v.abs() <= bound;
        let allowed = || format!("within [-{bound}, {bound}]");
        first_outside(Region::Visual, values.visual, &within, allowed())?;
        first_outside(Region::Scores, values.scores, &within, allowed())?;
        let floor = self.min_log_prob;
        first_outside(
            Region::BehaviourLogProbs,
            values.behaviour_log_probs,
            &|v| v >= floor,
            format!("at least {floor}"),
        )
    }
}
