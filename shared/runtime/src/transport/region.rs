//! The names of a message's payload regions, which every check of a message reports
//! its findings in ([`super::messages`], [`super::domain`]).

/// Which payload region a problem was found in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// [T+1][E][V] visual input.
    Visual,
    /// [T+1][E][C] detector scores.
    Scores,
    /// [T+1][E] target categories.
    Targets,
    /// [T][E] actions.
    Actions,
    /// [T][E] rewards.
    Rewards,
    /// [T][E] episode-end flags.
    Dones,
    /// [T][E] behaviour log-probabilities.
    BehaviourLogProbs,
    /// [P] flat weights.
    Weights,
    /// The loss terms of a gradient message.
    LossTerms,
    /// [P] a gradient message's gradient.
    Gradient,
}

impl std::fmt::Display for Region {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Region::Visual => "visual",
            Region::Scores => "scores",
            Region::Targets => "targets",
            Region::Actions => "actions",
            Region::Rewards => "rewards",
            Region::Dones => "dones",
            Region::BehaviourLogProbs => "behaviour log-probs",
            Region::Weights => "weights",
            Region::LossTerms => "loss terms",
            Region::Gradient => "gradient",
        })
    }
}
