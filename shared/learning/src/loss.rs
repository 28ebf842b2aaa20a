//! The advantage actor-critic loss over `[T][B]` trajectories, with V-trace
//! off-policy correction (IMPALA, Espeholt et al. 2018) or plain n-step returns.
//!
//! Read top to bottom, one update's loss is:
//! 1. **Log-softmax** of the learner's logits ([`log_softmax_rows`]).
//! 2. **Targets** ([`vtrace_targets`]): V-trace value targets `v_s` and policy-gradient
//!    advantages, from the learner's values, the bootstrap value after the last step,
//!    and the clipped importance weights `ρ_t = min(ρ̄, π(a_t)/μ(a_t))`,
//!    `c_t = min(c̄, π(a_t)/μ(a_t))` (`μ`: the behaviour policy that acted). With
//!    [`ReturnMode::NStep`] the weights are 1 and the targets are n-step returns.
//! 3. **Policy, value and entropy terms and their gradients** ([`policy_value_loss`]),
//!    the targets held constant (stop-gradient), as in IMPALA.
//!
//! Scaling: the loss is summed over the T steps of a trajectory and averaged over the B
//! trajectories: `L = (1/B) Σ_b Σ_t [ -A_t log π(a_t) + c_v ½ (v_t - V_t)² - c_e H(π_t) ]`.
//! Summing over time matches A3C, where each worker's loss sums its T-step rollout;
//! averaging over environments keeps the gradient's scale independent of how many
//! environments are batched, which matters because RMSProp's ε = 0.1 makes the update
//! size depend on the gradient's magnitude.
//!
//! Episode ends: `done[t]` means the episode ended with step t's reward. The discount
//! after such a step is 0: the return at t uses only r_t, and nothing after t (in
//! particular not the next episode's first observation or the bootstrap) leaks back.

use crate::scalar::Real;

/// How value targets and advantages are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReturnMode {
    /// V-trace targets with truncated importance weights (corrects for policy lag).
    VTrace,
    /// Plain n-step bootstrapped returns (A3C), ignoring the behaviour policy.
    NStep,
}

impl ReturnMode {
    /// Every mode, the default first.
    pub const ALL: [ReturnMode; 2] = [ReturnMode::VTrace, ReturnMode::NStep];

    /// Command-line name (`vtrace`, `nstep`).
    pub fn slug(self) -> &'static str {
        match self {
            ReturnMode::VTrace => "vtrace",
            ReturnMode::NStep => "nstep",
        }
    }

    /// One line on what the mode computes (the command line's help).
    pub fn description(self) -> &'static str {
        match self {
            ReturnMode::VTrace => "V-trace targets (IMPALA), correcting for policy lag",
            ReturnMode::NStep => "plain n-step returns (A3C)",
        }
    }
}

impl std::fmt::Display for ReturnMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.slug())
    }
}

/// A return-mode name that is no [`ReturnMode::slug`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown return mode `{0}` (expected vtrace or nstep)")]
pub struct UnknownReturnMode(pub String);

impl std::str::FromStr for ReturnMode {
    type Err = UnknownReturnMode;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        ReturnMode::ALL
            .into_iter()
            .find(|mode| mode.slug() == text)
            .ok_or_else(|| UnknownReturnMode(text.to_string()))
    }
}

/// Loss hyperparameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossConfig {
    /// Discount γ (0.99, the A3C standard the paper follows).
    pub gamma: f64,
    /// Entropy bonus coefficient (0.01, A3C).
    pub entropy_coef: f64,
    /// Value loss coefficient c_v (0.5), multiplying `½ (v - V)²`.
    pub value_coef: f64,
    /// V-trace or n-step.
    pub return_mode: ReturnMode,
    /// ρ̄: truncation of the importance weight in δ_t and the advantage (1, IMPALA).
    pub rho_bar: f64,
    /// c̄: truncation of the trace-cutting weights (1, IMPALA).
    pub c_bar: f64,
}

impl Default for LossConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            entropy_coef: 0.01,
            value_coef: 0.5,
            return_mode: ReturnMode::VTrace,
            rho_bar: 1.0,
            c_bar: 1.0,
        }
    }
}

/// Errors from malformed loss inputs.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LossError {
    /// A buffer does not have the length implied by T, B and |A|.
    #[error("`{what}` holds {actual} values, expected {expected}")]
    Length {
        /// Which buffer.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// T, B or |A| is zero.
    #[error("empty rollout: steps = {steps}, envs = {envs}, actions = {actions}")]
    Empty {
        /// T.
        steps: usize,
        /// B.
        envs: usize,
        /// |A|.
        actions: usize,
    },
    /// A taken action is not a valid action index.
    #[error("action {action} at flat step {index} is not below num_actions = {num_actions}")]
    ActionOutOfRange {
        /// Flat index `t * B + b`.
        index: usize,
        /// The offending action.
        action: u32,
        /// |A|.
        num_actions: usize,
    },
}

/// What the actors recorded, time-major `[T][B]` (flat index `t * B + b`).
#[derive(Clone, Copy, Debug)]
pub struct Rollout<'a, T> {
    /// T.
    pub steps: usize,
    /// B.
    pub envs: usize,
    /// Action taken, `[T][B]`.
    pub actions: &'a [u32],
    /// Reward received, `[T][B]`.
    pub rewards: &'a [T],
    /// Whether the episode ended with this step, `[T][B]`.
    pub dones: &'a [bool],
    /// log μ(a_t | x_t) under the behaviour policy, `[T][B]`.
    pub behaviour_log_probs: &'a [T],
}

impl<T: Real> Rollout<'_, T> {
    /// Checks that T and B are non-zero and every buffer has T * B entries.
    fn check_lengths(&self) -> Result<(), LossError> {
        let len = self.steps * self.envs;
        if len == 0 {
            return Err(LossError::Empty {
                steps: self.steps,
                envs: self.envs,
                actions: 0,
            });
        }
        check_len("actions", len, self.actions.len())?;
        check_len("rewards", len, self.rewards.len())?;
        check_len("dones", len, self.dones.len())?;
        check_len("behaviour_log_probs", len, self.behaviour_log_probs.len())
    }
}

/// Checks that every action index is below `num_actions`.
fn check_actions(actions: &[u32], num_actions: usize) -> Result<(), LossError> {
    match actions
        .iter()
        .enumerate()
        .find(|(_, action)| **action as usize >= num_actions)
    {
        Some((index, &action)) => Err(LossError::ActionOutOfRange {
            index,
            action,
            num_actions,
        }),
        None => Ok(()),
    }
}

fn check_len(what: &'static str, expected: usize, actual: usize) -> Result<(), LossError> {
    if expected == actual {
        Ok(())
    } else {
        Err(LossError::Length {
            what,
            expected,
            actual,
        })
    }
}

/// Value targets and advantages, `[T][B]` each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Targets<T> {
    /// v_s: V-trace value targets (n-step returns in NStep mode).
    pub values: Vec<T>,
    /// ρ_s (r_s + γ_s v_{s+1} - V(x_s)): the policy-gradient advantages.
    pub advantages: Vec<T>,
    /// ρ_s: the truncated importance weights (1 in NStep mode).
    pub rhos: Vec<T>,
}

/// Row-wise log-softmax: `log_probs[r, :] = logits[r, :] - logsumexp(logits[r, :])`,
/// both `[rows, num_actions]`; stable for any finite logits.
pub fn log_softmax_rows<T: Real>(logits: &[T], num_actions: usize, log_probs: &mut [T]) {
    for (row, out) in logits
        .chunks_exact(num_actions)
        .zip(log_probs.chunks_exact_mut(num_actions))
    {
        let max = row
            .iter()
            .copied()
            .fold(row[0], |a, b| if b > a { b } else { a });
        let sum: T = row.iter().map(|&logit| (logit - max).exp()).sum();
        let log_norm = max + sum.ln();
        for (value, &logit) in out.iter_mut().zip(row) {
            *value = logit - log_norm;
        }
    }
}

/// V-trace targets *(Espeholt et al. 2018, eq. 1, and the advantage of §4.2)*:
/// `v_s = V(x_s) + Σ_{t≥s} γ^{t-s} (Π_{i=s}^{t-1} c_i) δ_t`,
/// `δ_t = ρ_t (r_t + γ V(x_{t+1}) - V(x_t))`, computed by the backward recursion
/// `v_s = V(x_s) + δ_s + γ_s c_s (v_{s+1} - V(x_{s+1}))` with `γ_s = γ (1 - done_s)`,
/// `v_T = V(x_T) =` the bootstrap value. Advantages: `ρ_s (r_s + γ_s v_{s+1} - V(x_s))`.
///
/// `values [T][B]` are the learner's V(x_t), `bootstrap_values [B]` its V(x_T), and
/// `target_log_probs [T][B]` its log π(a_t | x_t) (unused in NStep mode).
pub fn vtrace_targets<T: Real>(
    config: &LossConfig,
    rollout: &Rollout<'_, T>,
    (values, bootstrap_values): (&[T], &[T]),
    target_log_probs: &[T],
    targets: &mut Targets<T>,
) -> Result<(), LossError> {
    rollout.check_lengths()?;
    let (steps, envs) = (rollout.steps, rollout.envs);
    let len = steps * envs;
    check_len("values", len, values.len())?;
    check_len("bootstrap_values", envs, bootstrap_values.len())?;
    check_len("target_log_probs", len, target_log_probs.len())?;
    let zero = T::default();
    for buffer in [
        &mut targets.values,
        &mut targets.advantages,
        &mut targets.rhos,
    ] {
        buffer.clear();
        buffer.resize(len, zero);
    }
    let (gamma, rho_bar, c_bar) = (
        T::from_f64(config.gamma),
        T::from_f64(config.rho_bar),
        T::from_f64(config.c_bar),
    );
    let one = T::from_f64(1.0);
    let min = |a: T, b: T| if a < b { a } else { b };
    for (env, &bootstrap) in bootstrap_values.iter().enumerate() {
        let mut next_value = bootstrap;
        let mut next_target = bootstrap;
        for step in (0..steps).rev() {
            let index = step * envs + env;
            let (rho, c) = match config.return_mode {
                ReturnMode::NStep => (one, one),
                ReturnMode::VTrace => {
                    let ratio =
                        (target_log_probs[index] - rollout.behaviour_log_probs[index]).exp();
                    (min(rho_bar, ratio), min(c_bar, ratio))
                }
            };
            let discount = if rollout.dones[index] { zero } else { gamma };
            let value = values[index];
            let reward = rollout.rewards[index];
            let delta = rho * (reward + discount * next_value - value);
            let target = value + delta + discount * c * (next_target - next_value);
            targets.values[index] = target;
            targets.advantages[index] = rho * (reward + discount * next_target - value);
            targets.rhos[index] = rho;
            next_value = value;
            next_target = target;
        }
    }
    Ok(())
}

/// Scalar summaries of one loss evaluation (all in f64).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossStats {
    /// The optimised loss: `policy_loss + c_v value_loss - c_e entropy`.
    pub total: f64,
    /// `-(1/B) Σ A_t log π(a_t)`.
    pub policy_loss: f64,
    /// `(1/B) Σ ½ (v_t - V_t)²`.
    pub value_loss: f64,
    /// `(1/B) Σ H(π_t)` (the entropy term before its coefficient).
    pub entropy: f64,
    /// Mean policy entropy per step, in nats (log |A| is uniform).
    pub mean_entropy: f64,
    /// Mean policy-gradient advantage per step.
    pub mean_advantage: f64,
    /// Mean truncated importance weight ρ per step (1 when on-policy).
    pub mean_rho: f64,
}

/// Gradient outputs of [`policy_value_loss`].
#[derive(Debug)]
pub struct LossGrads<'a, T> {
    /// dL/d(logits), `[T*B, |A|]` (written).
    pub d_logits: &'a mut [T],
    /// dL/d(values), `[T*B]` (written).
    pub d_values: &'a mut [T],
}

/// The policy, value and entropy terms for fixed `targets` (stop-gradient), and their
/// exact gradients with respect to the logits and values.
///
/// `log_probs [T*B, |A|]` is the log-softmax of the logits; `envs` is B (the averaging
/// divisor). With `p = softmax(z)`, `w = (1/B)`:
/// `dL/dz_j = w (-A (1[j = a] - p_j) + c_e p_j (log p_j + H))`,
/// `dL/dV = w c_v (V - v)`.
pub fn policy_value_loss<T: Real>(
    config: &LossConfig,
    (log_probs, values): (&[T], &[T]),
    (actions, envs): (&[u32], usize),
    targets: &Targets<T>,
    grads: LossGrads<'_, T>,
) -> Result<LossStats, LossError> {
    let len = values.len();
    let num_actions = log_probs.len().checked_div(len).unwrap_or(0);
    if len == 0 || envs == 0 || num_actions == 0 {
        return Err(LossError::Empty {
            steps: len / envs.max(1),
            envs,
            actions: num_actions,
        });
    }
    check_len("log_probs", len * num_actions, log_probs.len())?;
    check_len("actions", len, actions.len())?;
    check_len("targets.values", len, targets.values.len())?;
    check_len("targets.advantages", len, targets.advantages.len())?;
    check_len("d_logits", len * num_actions, grads.d_logits.len())?;
    check_len("d_values", len, grads.d_values.len())?;
    check_actions(actions, num_actions)?;
    let weight = 1.0 / envs as f64;
    let (entropy_coef, value_coef) = (config.entropy_coef, config.value_coef);
    let mut stats = LossStats::default();
    let mut sum_rho = 0.0;
    for index in 0..len {
        let row = &log_probs[index * num_actions..(index + 1) * num_actions];
        let d_row = &mut grads.d_logits[index * num_actions..(index + 1) * num_actions];
        let action = actions[index] as usize;
        let advantage = targets.advantages[index].to_f64();
        // Entropy H = -Σ p log p
        let entropy: f64 = -row
            .iter()
            .map(|&lp| lp.to_f64().exp() * lp.to_f64())
            .sum::<f64>();
        // Policy loss
        stats.policy_loss -= weight * advantage * row[action].to_f64();
        stats.entropy += weight * entropy;
        for (j, (gradient, &log_prob)) in d_row.iter_mut().zip(row).enumerate() {
            let log_prob = log_prob.to_f64();
            let prob = log_prob.exp();
            let indicator = if j == action { 1.0 } else { 0.0 };
            let policy_term = -advantage * (indicator - prob);
            let entropy_term = entropy_coef * prob * (log_prob + entropy);
            *gradient = T::from_f64(weight * (policy_term + entropy_term));
        }
        // Value loss
        let error = values[index].to_f64() - targets.values[index].to_f64();
        stats.value_loss += weight * 0.5 * error * error;
        grads.d_values[index] = T::from_f64(weight * value_coef * error);
        stats.mean_advantage += advantage;
        sum_rho += targets.rhos.get(index).map_or(1.0, |rho| rho.to_f64());
    }
    stats.total = stats.policy_loss + value_coef * stats.value_loss - entropy_coef * stats.entropy;
    stats.mean_entropy = stats.entropy / weight / len as f64;
    stats.mean_advantage /= len as f64;
    stats.mean_rho = sum_rho / len as f64;
    Ok(stats)
}

/// Scratch for [`ActorCriticLoss::compute`], reused between updates.
#[derive(Clone, Debug, Default)]
pub struct ActorCriticLoss<T> {
    /// [T*B, |A|]
    log_probs: Vec<T>,
    /// [T*B]
    taken_log_probs: Vec<T>,
    targets: Targets<T>,
}

impl<T: Real> ActorCriticLoss<T> {
    /// Empty scratch.
    pub fn new() -> Self {
        Self {
            log_probs: Vec::new(),
            taken_log_probs: Vec::new(),
            targets: Targets::default(),
        }
    }

    /// The whole loss for one batch: log-softmax, targets, terms and gradients.
    /// `logits [T*B, |A|]`, `values [T*B]` and `bootstrap_values [B]` come from the
    /// learner's forward passes; gradients go to `grads`.
    pub fn compute(
        &mut self,
        config: &LossConfig,
        rollout: &Rollout<'_, T>,
        (logits, values, bootstrap_values): (&[T], &[T], &[T]),
        grads: LossGrads<'_, T>,
    ) -> Result<LossStats, LossError> {
        let len = rollout.steps * rollout.envs;
        rollout.check_lengths()?;
        let num_actions = logits.len() / len;
        if num_actions == 0 {
            return Err(LossError::Empty {
                steps: rollout.steps,
                envs: rollout.envs,
                actions: 0,
            });
        }
        check_len("logits", len * num_actions, logits.len())?;
        check_actions(rollout.actions, num_actions)?;
        self.log_probs.resize(logits.len(), T::default());
        log_softmax_rows(logits, num_actions, &mut self.log_probs);
        self.taken_log_probs.clear();
        self.taken_log_probs.extend(
            rollout
                .actions
                .iter()
                .enumerate()
                .map(|(index, &action)| self.log_probs[index * num_actions + action as usize]),
        );
        vtrace_targets(
            config,
            rollout,
            (values, bootstrap_values),
            &self.taken_log_probs,
            &mut self.targets,
        )?;
        policy_value_loss(
            config,
            (&self.log_probs, values),
            (rollout.actions, rollout.envs),
            &self.targets,
            grads,
        )
    }

    /// The targets of the last [`ActorCriticLoss::compute`].
    pub fn targets(&self) -> &Targets<T> {
        &self.targets
    }
}

#[cfg(test)]
mod tests {
    use super::ReturnMode;

    #[test]
    fn return_modes_parse_their_slugs_and_nothing_else() {
        for mode in ReturnMode::ALL {
            assert_eq!(mode.slug().parse::<ReturnMode>(), Ok(mode));
            assert_eq!(mode.to_string(), mode.slug());
        }
        let error = "v-trace".parse::<ReturnMode>().unwrap_err();
        assert!(
            error.to_string().contains("expected vtrace or nstep"),
            "{error}"
        );
    }
}
