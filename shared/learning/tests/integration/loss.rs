//! The actor-critic loss against independent reference computations: V-trace targets
//! against the explicit-sum definition (IMPALA eq. 1), on-policy V-trace against n-step
//! returns, episode ends cutting the bootstrap, and the loss gradients against central
//! finite differences (f64, same tolerance argument as `gradcheck.rs`).

use learning::loss::{
    ActorCriticLoss, LossConfig, LossGrads, ReturnMode, Rollout, Targets, log_softmax_rows,
    policy_value_loss, vtrace_targets,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STEPS: usize = 6;
const ENVS: usize = 3;
const ACTIONS: usize = 4;

struct Episode {
    actions: Vec<u32>,
    rewards: Vec<f64>,
    dones: Vec<bool>,
    behaviour_log_probs: Vec<f64>,
    logits: Vec<f64>,
    values: Vec<f64>,
    bootstrap: Vec<f64>,
}

impl Episode {
    fn random(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let len = STEPS * ENVS;
        let mut dones = vec![false; len];
        dones[2 * ENVS + 1] = true; // env 1 ends at step 2
        dones[(STEPS - 1) * ENVS + 2] = true; // env 2 ends at the last step
        Self {
            actions: (0..len)
                .map(|_| rng.random_range(0..ACTIONS as u32))
                .collect(),
            rewards: (0..len).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect(),
            dones,
            // log-probs of some other policy: ratios both above and below 1
            behaviour_log_probs: (0..len)
                .map(|_| -(rng.random::<f64>() * 2.5 + 0.1))
                .collect(),
            logits: (0..len * ACTIONS)
                .map(|_| rng.random::<f64>() * 2.0 - 1.0)
                .collect(),
            values: (0..len).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect(),
            bootstrap: (0..ENVS).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect(),
        }
    }

    fn rollout(&self) -> Rollout<'_, f64> {
        Rollout {
            steps: STEPS,
            envs: ENVS,
            actions: &self.actions,
            rewards: &self.rewards,
            dones: &self.dones,
            behaviour_log_probs: &self.behaviour_log_probs,
        }
    }

    fn taken_log_probs(&self) -> Vec<f64> {
        let mut log_probs = vec![0.0; self.logits.len()];
        log_softmax_rows(&self.logits, ACTIONS, &mut log_probs);
        self.actions
            .iter()
            .enumerate()
            .map(|(i, &a)| log_probs[i * ACTIONS + a as usize])
            .collect()
    }

    fn targets(&self, config: &LossConfig, taken: &[f64]) -> Targets<f64> {
        let mut targets = Targets::default();
        vtrace_targets(
            config,
            &self.rollout(),
            (&self.values, &self.bootstrap),
            taken,
            &mut targets,
        )
        .unwrap();
        targets
    }
}

/// V(x_t) with V(x_T) = bootstrap.
fn value_at(episode: &Episode, step: usize, env: usize) -> f64 {
    if step == STEPS {
        episode.bootstrap[env]
    } else {
        episode.values[step * ENVS + env]
    }
}

/// The explicit-sum V-trace definition, written independently of the recursion:
/// v_s = V(x_s) + Σ_{t=s}^{T-1} (Π_{i=s}^{t-1} γ_i c_i) δ_t, δ_t = ρ_t (r_t + γ_t V(x_{t+1}) - V(x_t)),
/// γ_i = γ (1 - done_i).
fn reference_vtrace(episode: &Episode, taken: &[f64], gamma: f64) -> (Vec<f64>, Vec<f64>) {
    let mut vs = vec![0.0; STEPS * ENVS];
    let mut advantages = vec![0.0; STEPS * ENVS];
    let ratio = |index: usize| {
        (taken[index] - episode.behaviour_log_probs[index])
            .exp()
            .min(1.0)
    };
    let discount = |index: usize| if episode.dones[index] { 0.0 } else { gamma };
    for env in 0..ENVS {
        for s in 0..STEPS {
            let mut total = value_at(episode, s, env);
            for t in s..STEPS {
                let mut trace = 1.0;
                for i in s..t {
                    trace *= discount(i * ENVS + env) * ratio(i * ENVS + env);
                }
                let index = t * ENVS + env;
                let delta = ratio(index)
                    * (episode.rewards[index] + discount(index) * value_at(episode, t + 1, env)
                        - value_at(episode, t, env));
                total += trace * delta;
            }
            vs[s * ENVS + env] = total;
        }
        for s in 0..STEPS {
            let index = s * ENVS + env;
            let next = if s + 1 == STEPS {
                episode.bootstrap[env]
            } else {
                vs[(s + 1) * ENVS + env]
            };
            advantages[index] = ratio(index)
                * (episode.rewards[index] + discount(index) * next - value_at(episode, s, env));
        }
    }
    (vs, advantages)
}

fn assert_all_close(what: &str, actual: &[f64], expected: &[f64]) {
    assert_eq!(actual.len(), expected.len());
    for (index, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert!(
            (a - e).abs() < 1e-12,
            "{what}[{index}]: {a} vs reference {e}"
        );
    }
}

#[test]
fn vtrace_matches_the_explicit_sum_definition_off_policy() {
    let episode = Episode::random(1);
    let taken = episode.taken_log_probs();
    let config = LossConfig::default();
    let targets = episode.targets(&config, &taken);
    let (vs, advantages) = reference_vtrace(&episode, &taken, config.gamma);
    assert_all_close("v_s", &targets.values, &vs);
    assert_all_close("advantage", &targets.advantages, &advantages);
    // The test data really is off-policy: some weights are truncated, some are not.
    assert!(targets.rhos.contains(&1.0) && targets.rhos.iter().any(|rho| *rho < 0.9));
}

/// n-step return from the definition: G_s = Σ_k γ^k r_{s+k} up to the episode end or T,
/// plus γ^{T-s} V(x_T) when the episode did not end.
fn reference_nstep(episode: &Episode, gamma: f64) -> Vec<f64> {
    let mut returns = vec![0.0; STEPS * ENVS];
    for env in 0..ENVS {
        for s in 0..STEPS {
            let (mut total, mut scale, mut ended) = (0.0, 1.0, false);
            for t in s..STEPS {
                total += scale * episode.rewards[t * ENVS + env];
                if episode.dones[t * ENVS + env] {
                    ended = true;
                    break;
                }
                scale *= gamma;
            }
            if !ended {
                total += scale * episode.bootstrap[env];
            }
            returns[s * ENVS + env] = total;
        }
    }
    returns
}

#[test]
fn on_policy_vtrace_equals_nstep_returns() {
    let mut episode = Episode::random(2);
    let taken = episode.taken_log_probs();
    episode.behaviour_log_probs = taken.clone(); // μ = π: every ratio is 1
    let vtrace = episode.targets(&LossConfig::default(), &taken);
    let nstep_config = LossConfig {
        return_mode: ReturnMode::NStep,
        ..LossConfig::default()
    };
    let nstep = episode.targets(&nstep_config, &taken);
    let reference = reference_nstep(&episode, 0.99);
    assert_all_close("vtrace on-policy", &vtrace.values, &reference);
    assert_all_close("n-step", &nstep.values, &reference);
    let advantages: Vec<f64> = reference
        .iter()
        .zip(&episode.values)
        .map(|(g, v)| g - v)
        .collect();
    assert_all_close("n-step advantage", &nstep.advantages, &advantages);
}

#[test]
fn nstep_mode_ignores_the_behaviour_policy() {
    let episode = Episode::random(3);
    let taken = episode.taken_log_probs();
    let config = LossConfig {
        return_mode: ReturnMode::NStep,
        ..LossConfig::default()
    };
    let targets = episode.targets(&config, &taken);
    assert_all_close(
        "n-step off-policy data",
        &targets.values,
        &reference_nstep(&episode, 0.99),
    );
    assert!(targets.rhos.iter().all(|rho| *rho == 1.0));
}

#[test]
fn an_episode_end_cuts_the_bootstrap_and_everything_after_it() {
    let episode = Episode::random(4);
    let taken = episode.taken_log_probs();
    for mode in [ReturnMode::VTrace, ReturnMode::NStep] {
        let config = LossConfig {
            return_mode: mode,
            ..LossConfig::default()
        };
        let before = episode.targets(&config, &taken);
        // env 1 ends at step 2: its targets at steps 0..=2 must not see later rewards,
        // later values or the bootstrap.
        let mut changed = Episode::random(4);
        for step in 3..STEPS {
            changed.rewards[step * ENVS + 1] += 100.0;
            changed.values[step * ENVS + 1] -= 50.0;
        }
        changed.bootstrap[1] += 1000.0;
        changed.bootstrap[2] += 1000.0; // env 2 ends at the last step
        let after = changed.targets(&config, &taken);
        for step in 0..=2 {
            let index = step * ENVS + 1;
            assert_eq!(
                before.values[index], after.values[index],
                "{mode:?} step {step}"
            );
            assert_eq!(
                before.advantages[index], after.advantages[index],
                "{mode:?} step {step}"
            );
        }
        let last = (STEPS - 1) * ENVS + 2;
        assert_eq!(before.values[last], after.values[last]);
        // At the terminal step the n-step target is the reward alone.
        if mode == ReturnMode::NStep {
            assert_eq!(before.values[2 * ENVS + 1], episode.rewards[2 * ENVS + 1]);
        }
        // ...while an env that did not end does see its bootstrap.
        assert_ne!(before.values[(STEPS - 1) * ENVS], {
            let mut moved = Episode::random(4);
            moved.bootstrap[0] += 1.0;
            moved.targets(&config, &taken).values[(STEPS - 1) * ENVS]
        });
    }
}

fn loss_for(
    episode: &Episode,
    config: &LossConfig,
    targets: &Targets<f64>,
    logits: &[f64],
    values: &[f64],
) -> f64 {
    let mut log_probs = vec![0.0; logits.len()];
    log_softmax_rows(logits, ACTIONS, &mut log_probs);
    let (mut d_logits, mut d_values) = (vec![0.0; logits.len()], vec![0.0; values.len()]);
    policy_value_loss(
        config,
        (&log_probs, values),
        (&episode.actions, ENVS),
        targets,
        LossGrads {
            d_logits: &mut d_logits,
            d_values: &mut d_values,
        },
    )
    .unwrap()
    .total
}

#[test]
fn loss_gradients_match_finite_differences() {
    let episode = Episode::random(5);
    let config = LossConfig::default();
    let mut loss = ActorCriticLoss::new();
    let (mut d_logits, mut d_values) = (
        vec![0.0; episode.logits.len()],
        vec![0.0; episode.values.len()],
    );
    let stats = loss
        .compute(
            &config,
            &episode.rollout(),
            (&episode.logits, &episode.values, &episode.bootstrap),
            LossGrads {
                d_logits: &mut d_logits,
                d_values: &mut d_values,
            },
        )
        .unwrap();
    // Targets are constants of the loss (stop-gradient): freeze them for the differences.
    let targets = loss.targets().clone();
    assert!(
        (loss_for(
            &episode,
            &config,
            &targets,
            &episode.logits,
            &episode.values
        ) - stats.total)
            .abs()
            < 1e-12
    );
    let step = 1e-5;
    let check = |what: &str, index: usize, numeric: f64, analytic: f64| {
        assert!(
            (numeric - analytic).abs() <= 1e-7 + 1e-5 * numeric.abs(),
            "{what}[{index}]: {numeric} vs {analytic}"
        );
    };
    for index in 0..episode.logits.len() {
        let mut probe = episode.logits.clone();
        probe[index] += step;
        let plus = loss_for(&episode, &config, &targets, &probe, &episode.values);
        probe[index] -= 2.0 * step;
        let minus = loss_for(&episode, &config, &targets, &probe, &episode.values);
        check(
            "d_logits",
            index,
            (plus - minus) / (2.0 * step),
            d_logits[index],
        );
    }
    for index in 0..episode.values.len() {
        let mut probe = episode.values.clone();
        probe[index] += step;
        let plus = loss_for(&episode, &config, &targets, &episode.logits, &probe);
        probe[index] -= 2.0 * step;
        let minus = loss_for(&episode, &config, &targets, &episode.logits, &probe);
        check(
            "d_values",
            index,
            (plus - minus) / (2.0 * step),
            d_values[index],
        );
    }
}

#[test]
fn hand_computed_single_step_loss() {
    // T = B = 1, two actions with equal logits (p = ½ each), action 0, reward 1, done,
    // V = 0.25: n-step target 1, advantage 0.75.
    let config = LossConfig {
        return_mode: ReturnMode::NStep,
        ..LossConfig::default()
    };
    let rollout = Rollout {
        steps: 1,
        envs: 1,
        actions: &[0],
        rewards: &[1.0],
        dones: &[true],
        behaviour_log_probs: &[-0.5],
    };
    let (mut d_logits, mut d_values) = (vec![0.0f64; 2], vec![0.0f64; 1]);
    let stats = ActorCriticLoss::new()
        .compute(
            &config,
            &rollout,
            (&[0.0, 0.0], &[0.25], &[123.0]),
            LossGrads {
                d_logits: &mut d_logits,
                d_values: &mut d_values,
            },
        )
        .unwrap();
    let ln2 = std::f64::consts::LN_2;
    assert!((stats.policy_loss - 0.75 * ln2).abs() < 1e-12);
    assert!((stats.value_loss - 0.5 * 0.75 * 0.75).abs() < 1e-12);
    assert!((stats.entropy - ln2).abs() < 1e-12);
    assert!((stats.total - (0.75 * ln2 + 0.5 * 0.28125 - 0.01 * ln2)).abs() < 1e-12);
    // dL/dz = -A (onehot - p) + c_e p (log p + H) = -0.75 (±½) + 0 (log p + H = 0 at uniform)
    assert!((d_logits[0] + 0.375).abs() < 1e-12 && (d_logits[1] - 0.375).abs() < 1e-12);
    // dL/dV = c_v (V - v) = 0.5 (0.25 - 1)
    assert!((d_values[0] + 0.375).abs() < 1e-12);
}

#[test]
fn malformed_inputs_are_errors_that_name_the_buffer() {
    let episode = Episode::random(6);
    let mut loss = ActorCriticLoss::new();
    let (mut d_logits, mut d_values) = (
        vec![0.0; episode.logits.len()],
        vec![0.0; episode.values.len()],
    );
    let mut bad_actions = episode.actions.clone();
    bad_actions[4] = ACTIONS as u32;
    let rollout = Rollout {
        actions: &bad_actions,
        ..episode.rollout()
    };
    let error = loss
        .compute(
            &LossConfig::default(),
            &rollout,
            (&episode.logits, &episode.values, &episode.bootstrap),
            LossGrads {
                d_logits: &mut d_logits,
                d_values: &mut d_values,
            },
        )
        .unwrap_err();
    assert_eq!(
        error,
        learning::loss::LossError::ActionOutOfRange {
            index: 4,
            action: 4,
            num_actions: ACTIONS
        }
    );
    let error = loss
        .compute(
            &LossConfig::default(),
            &episode.rollout(),
            (&episode.logits, &episode.values, &episode.bootstrap[..1]),
            LossGrads {
                d_logits: &mut d_logits,
                d_values: &mut d_values,
            },
        )
        .unwrap_err();
    assert!(error.to_string().contains("bootstrap_values"), "{error}");
}
