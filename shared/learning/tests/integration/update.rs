//! `Learner::update` end to end: it learns a contextual bandit (so the signs of the
//! loss, backward pass and optimizer all line up), rejects bad batches and non-finite
//! gradients without touching the weights, measures policy lag, and resumes from a
//! checkpoint bit-for-bit.

use learning::loss::log_softmax_rows;
use learning::model::{ActingWeights, RolloutActivations};
use learning::{
    BatchError, Learner, LearnerConfig, Model, ModelConstants, ModelDims, ModelInputs, ModelKind,
    ModelOutputs, ModelSizes, RngState, TrajectoryBatch, UpdateError, Workspace,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ACTIONS: usize = 4;
const STEPS: usize = 5;
const ENVS: usize = 16;

fn dims() -> ModelDims {
    ModelDims {
        visual_len: 8,
        scores_len: 3,
        word_dim: 4,
        num_nodes: 6,
        num_actions: ACTIONS,
    }
}

fn model(kind: ModelKind) -> Model<f32> {
    let dims = dims();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let nodes = dims.num_nodes;
    // A ring graph, Kipf-normalised (every degree is 3 with the self loop).
    let mut adj_norm = vec![0.0f32; nodes * nodes];
    for node in 0..nodes {
        for other in [node, (node + 1) % nodes, (node + nodes - 1) % nodes] {
            adj_norm[node * nodes + other] = 1.0 / 3.0;
        }
    }
    let constants = ModelConstants {
        node_words: (0..nodes * dims.word_dim)
            .map(|_| rng.random::<f32>() - 0.5)
            .collect(),
        adj_norm,
        node_detectors: (0..nodes).map(|n| (n < 3).then_some(n)).collect(),
    };
    Model::new(
        kind,
        dims,
        ModelSizes {
            embed: 16,
            gcn_hidden: 16,
            joint_hidden: 32,
            node_hidden: 8,
        },
        constants,
    )
    .unwrap()
}

fn config() -> LearnerConfig {
    let mut config = LearnerConfig::paper(1 << 40);
    // A larger step than the paper's 7e-4 so the test converges in a few hundred updates.
    config.optimizer.learning_rate = 5e-3;
    config
}

/// Observations whose first ACTIONS features one-hot the rewarded action, plus noise.
fn observe(rng: &mut ChaCha8Rng, visual: &mut [f32], scores: &mut [f32]) -> usize {
    let correct = rng.random_range(0..ACTIONS);
    for (index, value) in visual.iter_mut().enumerate() {
        *value = if index == correct {
            1.0
        } else {
            0.1 * rng.random::<f32>()
        };
    }
    scores.iter_mut().for_each(|s| *s = rng.random::<f32>());
    correct
}

/// A bandit batch acted by the learner's current policy: reward 1 for the one-hot
/// action, every step ends its episode.
fn bandit_batch(learner: &Learner, rng: &mut ChaCha8Rng) -> TrajectoryBatch {
    let dims = dims();
    let mut batch = TrajectoryBatch::zeros(STEPS, ENVS, &dims);
    let rows = (STEPS + 1) * ENVS;
    let mut correct = vec![0; rows];
    for (row, correct) in correct.iter_mut().enumerate() {
        *correct = observe(
            rng,
            &mut batch.visual[row * dims.visual_len..][..dims.visual_len],
            &mut batch.scores[row * dims.detections_len()..][..dims.detections_len()],
        );
        batch.targets[row] = (row % dims.num_nodes) as u32;
    }
    let (mut logits, mut values) = (vec![0.0; rows * ACTIONS], vec![0.0; rows]);
    let inputs = ModelInputs {
        batch: rows,
        visual: &batch.visual,
        scores: &batch.scores,
        targets: &batch.targets,
    };
    learner
        .model()
        .forward(
            learner.params(),
            &mut Workspace::new(),
            inputs,
            ModelOutputs {
                logits: &mut logits,
                values: &mut values,
            },
        )
        .unwrap();
    let mut log_probs = vec![0.0; logits.len()];
    log_softmax_rows(&logits, ACTIONS, &mut log_probs);
    for row in 0..STEPS * ENVS {
        let probs: Vec<f32> = log_probs[row * ACTIONS..][..ACTIONS]
            .iter()
            .map(|lp| lp.exp())
            .collect();
        let mut draw = rng.random::<f32>();
        let action = probs.iter().position(|p| {
            draw -= p;
            draw < 0.0
        });
        let action = action.unwrap_or(ACTIONS - 1);
        batch.actions[row] = action as u32;
        batch.behaviour_log_probs[row] = log_probs[row * ACTIONS + action].min(0.0);
        batch.rewards[row] = if action == correct[row] { 1.0 } else { 0.0 };
        batch.dones[row] = true;
    }
    batch
        .policy_versions
        .fill(learner.counters().policy_version);
    batch
}

/// Fraction of fresh contexts where the greedy action is the rewarded one.
fn greedy_accuracy(learner: &Learner, rng: &mut ChaCha8Rng) -> f64 {
    let batch = bandit_batch(learner, &mut ChaCha8Rng::seed_from_u64(rng.random()));
    let rows = STEPS * ENVS;
    let (mut logits, mut values) = (vec![0.0; rows * ACTIONS], vec![0.0; rows]);
    let dims = dims();
    let inputs = ModelInputs {
        batch: rows,
        visual: &batch.visual[..rows * dims.visual_len],
        scores: &batch.scores[..rows * dims.detections_len()],
        targets: &batch.targets[..rows],
    };
    learner
        .model()
        .forward(
            learner.params(),
            &mut Workspace::new(),
            inputs,
            ModelOutputs {
                logits: &mut logits,
                values: &mut values,
            },
        )
        .unwrap();
    let hits = (0..rows)
        .filter(|&row| {
            let row_logits = &logits[row * ACTIONS..][..ACTIONS];
            let best = (0..ACTIONS)
                .max_by(|&a, &b| row_logits[a].total_cmp(&row_logits[b]))
                .unwrap();
            batch.visual[row * dims.visual_len + best] == 1.0
        })
        .count();
    hits as f64 / rows as f64
}

fn learns_the_bandit(kind: ModelKind) {
    let mut learner = Learner::new(model(kind), config(), 1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let before = greedy_accuracy(&learner, &mut rng);
    let mut first_entropy = None;
    let mut last = None;
    for _ in 0..400 {
        let batch = bandit_batch(&learner, &mut rng);
        let stats = learner.update(&batch).unwrap();
        first_entropy.get_or_insert(stats.loss.mean_entropy);
        last = Some(stats);
    }
    let after = greedy_accuracy(&learner, &mut rng);
    let last = last.unwrap();
    assert!(
        before < 0.5,
        "{kind:?}: an untrained policy should be near chance, got {before}"
    );
    assert!(
        after > 0.9,
        "{kind:?}: greedy accuracy after training {after} (before {before})"
    );
    assert!(
        last.loss.mean_entropy < first_entropy.unwrap(),
        "{kind:?}: the policy should sharpen"
    );
    assert_eq!(last.counters.updates, 400);
    assert_eq!(last.counters.frames, 400 * (STEPS * ENVS) as u64);
}

#[test]
fn the_a3c_learner_learns_a_contextual_bandit() {
    learns_the_bandit(ModelKind::A3c);
}

#[test]
fn the_gcn_learner_learns_a_contextual_bandit() {
    learns_the_bandit(ModelKind::Gcn);
}

#[test]
fn the_tc_gcn_learner_learns_a_contextual_bandit() {
    learns_the_bandit(ModelKind::TcGcn);
}

#[test]
fn a_malformed_batch_is_rejected_and_changes_nothing() {
    let mut learner = Learner::new(model(ModelKind::Gcn), config(), 1);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let params = learner.params().to_vec();
    let mut batch = bandit_batch(&learner, &mut rng);
    batch.rewards[7] = f32::NAN;
    let error = learner.update(&batch).unwrap_err();
    assert!(
        matches!(
            error,
            UpdateError::Batch(BatchError::NonFinite {
                field: "rewards",
                index: 7
            })
        ),
        "{error}"
    );
    let mut batch = bandit_batch(&learner, &mut rng);
    batch.targets.pop();
    let error = learner.update(&batch).unwrap_err();
    assert!(
        matches!(
            error,
            UpdateError::Batch(BatchError::Length {
                field: "targets",
                ..
            })
        ),
        "{error}"
    );
    assert_eq!(learner.params(), &params[..]);
    assert_eq!(learner.counters().updates, 0);
}

#[test]
fn a_non_finite_gradient_is_rejected_and_changes_nothing() {
    let mut learner = Learner::new(model(ModelKind::A3c), config(), 1);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    learner.update(&bandit_batch(&learner, &mut rng)).unwrap();
    let (params, counters) = (learner.params().to_vec(), learner.counters());
    let mut batch = bandit_batch(&learner, &mut rng);
    batch.rewards.fill(f32::MAX); // finite data whose gradient overflows f32
    let error = learner.update(&batch).unwrap_err();
    assert!(matches!(error, UpdateError::Optimizer(_)), "{error}");
    assert_eq!(learner.params(), &params[..]);
    assert_eq!(learner.counters(), counters);
    // ...and the learner still works afterwards.
    learner.update(&bandit_batch(&learner, &mut rng)).unwrap();
}

#[test]
fn policy_lag_is_measured_against_the_version_before_the_update() {
    let mut learner = Learner::new(model(ModelKind::A3c), config(), 1);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..3 {
        learner.update(&bandit_batch(&learner, &mut rng)).unwrap();
    }
    let mut batch = bandit_batch(&learner, &mut rng);
    for (env, version) in batch.policy_versions.iter_mut().enumerate() {
        *version = [3, 2, 1, 3][env % 4];
    }
    let stats = learner.update(&batch).unwrap();
    assert_eq!((stats.policy_lag.min, stats.policy_lag.max), (0, 2));
    assert!((stats.policy_lag.mean - 0.75).abs() < 1e-12);
    assert_eq!(stats.counters.policy_version, 4);
}

#[test]
fn restoring_a_checkpoint_resumes_bit_for_bit() {
    let mut original = Learner::new(model(ModelKind::Gcn), config(), 1);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..3 {
        original.update(&bandit_batch(&original, &mut rng)).unwrap();
    }
    let checkpoint = original.checkpoint(RngState::capture(&rng), "{}".into());
    let mut resumed = Learner::new(model(ModelKind::Gcn), config(), 999);
    resumed.restore(checkpoint.clone()).unwrap();
    assert_eq!(resumed.counters(), original.counters());
    let batch = bandit_batch(&original, &mut rng);
    let a = original.update(&batch).unwrap();
    let b = resumed.update(&batch).unwrap();
    assert_eq!(a, b);
    assert_eq!(original.params(), resumed.params());
    // A checkpoint of the other model kind is refused.
    let mut other = Learner::new(model(ModelKind::A3c), config(), 1);
    assert!(other.restore(checkpoint).is_err());
}

#[test]
fn a_batch_of_some_environments_keeps_their_columns() {
    let learner = Learner::new(model(ModelKind::A3c), config(), 1);
    let batch = bandit_batch(&learner, &mut ChaCha8Rng::seed_from_u64(5));
    let mut part = TrajectoryBatch::default();
    batch.copy_envs_into(3..7, &mut part);
    let (v, c) = (dims().visual_len, dims().detections_len());
    assert_eq!((part.steps, part.envs), (STEPS, 4));
    for t in 0..=STEPS {
        for e in 0..4 {
            let (src, dst) = (t * ENVS + 3 + e, t * 4 + e);
            assert_eq!(part.visual[dst * v..][..v], batch.visual[src * v..][..v]);
            assert_eq!(part.scores[dst * c..][..c], batch.scores[src * c..][..c]);
            assert_eq!(part.targets[dst], batch.targets[src]);
            if t < STEPS {
                assert_eq!(part.actions[dst], batch.actions[src]);
                assert_eq!(part.rewards[dst], batch.rewards[src]);
                assert_eq!(part.dones[dst], batch.dones[src]);
            }
        }
    }
    assert_eq!(part.policy_versions, batch.policy_versions[3..7]);
    part.validate(&dims()).unwrap();
}

/// The data-parallel update (the batch's environments split over threads, gradients
/// weighted by each shard's share) takes the same step as the single-threaded one, up
/// to float rounding, for even and uneven splits and episodes that cross steps.
#[test]
fn data_parallel_updates_equal_the_single_threaded_one() {
    for kind in ModelKind::ALL {
        let probe = Learner::new(model(kind), config(), 7);
        let mut full = bandit_batch(&probe, &mut ChaCha8Rng::seed_from_u64(11));
        for (i, done) in full.dones.iter_mut().enumerate() {
            *done = i % 3 == 0;
        }
        for (envs, threads) in [(ENVS, 2), (ENVS - 1, 2), (ENVS - 3, 3)] {
            let mut batch = TrajectoryBatch::default();
            full.copy_envs_into(0..envs, &mut batch);
            let mut single = Learner::new(model(kind), config(), 7);
            let mut parallel = Learner::new(model(kind), config(), 7);
            parallel.set_threads(threads);
            let (a, b) = (
                single.update(&batch).unwrap(),
                parallel.update(&batch).unwrap(),
            );
            let close = |x: f64, y: f64, what: &str| {
                assert!(
                    (x - y).abs() <= 1e-5 * (1.0 + x.abs()),
                    "{kind:?} envs {envs} threads {threads}: {what} {x} vs {y}"
                );
            };
            close(a.loss.total, b.loss.total, "loss");
            close(a.loss.mean_entropy, b.loss.mean_entropy, "entropy");
            close(a.loss.value_loss, b.loss.value_loss, "value loss");
            close(a.grad_norm, b.grad_norm, "gradient norm");
            assert_eq!(a.counters, b.counters);
            let scale = single.params().iter().fold(0.0f32, |m, p| m.max(p.abs()));
            let worst = single
                .params()
                .iter()
                .zip(parallel.params())
                .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
            assert!(
                worst <= 1e-6 * (1.0 + scale),
                "{kind:?} envs {envs} threads {threads}: params differ by {worst}"
            );
            // And the step moved the weights: the comparison is not between no-ops.
            assert!(single.params() != probe.params());
        }
    }
}

/// Gathers `batch`'s forward activations step by step, as a rollout's inference
/// would (one workspace, B rows per call, the weights promised for the rollout), for
/// `learner`'s current weights.
fn rollout_activations(
    learner: &Learner,
    batch: &TrajectoryBatch,
    acting: ActingWeights,
) -> RolloutActivations<f32> {
    let dims = dims();
    let (v, c) = (dims.visual_len, dims.detections_len());
    let mut activations = RolloutActivations::new();
    activations.begin(acting, batch.steps, batch.envs);
    let mut workspace = Workspace::new();
    workspace.set_weights_generation(Some(acting.generation));
    let (mut logits, mut values) = (vec![0.0; batch.envs * ACTIONS], vec![0.0; batch.envs]);
    for t in 0..batch.steps {
        let rows = t * batch.envs..(t + 1) * batch.envs;
        learner
            .model()
            .forward(
                learner.params(),
                &mut workspace,
                ModelInputs {
                    batch: batch.envs,
                    visual: &batch.visual[rows.start * v..rows.end * v],
                    scores: &batch.scores[rows.start * c..rows.end * c],
                    targets: &batch.targets[rows.clone()],
                },
                ModelOutputs {
                    logits: &mut logits,
                    values: &mut values,
                },
            )
            .unwrap();
        activations.store_step(learner.model(), &workspace, &logits, &values);
    }
    activations
}

/// Asserts two updates agree: loss terms, gradient norm, counters and new weights.
fn assert_same_update(
    what: &str,
    (a, b): (&learning::UpdateStats, &learning::UpdateStats),
    (x, y): (&Learner, &Learner),
) {
    let close = |p: f64, q: f64, term: &str| {
        assert!(
            (p - q).abs() <= 1e-6 * (1.0 + p.abs()),
            "{what}: {term} {p} vs {q}"
        );
    };
    close(a.loss.total, b.loss.total, "loss");
    close(a.loss.policy_loss, b.loss.policy_loss, "policy loss");
    close(a.loss.value_loss, b.loss.value_loss, "value loss");
    close(a.loss.mean_entropy, b.loss.mean_entropy, "entropy");
    close(a.grad_norm, b.grad_norm, "gradient norm");
    assert_eq!(a.counters, b.counters, "{what}");
    let scale = x.params().iter().fold(0.0f32, |m, p| m.max(p.abs()));
    let worst = x
        .params()
        .iter()
        .zip(y.params())
        .fold(0.0f32, |m, (p, q)| m.max((p - q).abs()));
    assert!(
        worst <= 1e-6 * (1.0 + scale),
        "{what}: new weights differ by {worst}"
    );
}

#[test]
fn reusing_the_rollouts_forward_pass_equals_recomputing_it_for_every_model_kind() {
    for kind in ModelKind::ALL {
        let mut recomputing = Learner::new(model(kind), config(), 7);
        let mut reusing = Learner::new(model(kind), config(), 7);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for update in 0..3 {
            let mut batch = bandit_batch(&recomputing, &mut rng);
            for (i, done) in batch.dones.iter_mut().enumerate() {
                *done = (i + update) % 3 == 0;
            }
            let acting = ActingWeights::of(reusing.weights_generation(), reusing.params());
            let mut activations = rollout_activations(&reusing, &batch, acting);
            let before = reusing.params().to_vec();
            let b = reusing
                .update_reusing(&batch, &mut activations, &mut ())
                .unwrap();
            let a = recomputing.update(&batch).unwrap();
            assert!(b.forward_reused && !a.forward_reused, "{kind:?}");
            assert_same_update(
                &format!("{kind:?} update {update}"),
                (&a, &b),
                (&recomputing, &reusing),
            );
            assert!(
                reusing.params() != &before[..],
                "{kind:?}: the step moved nothing"
            );
            // Used once: the weights changed, so the same activations are refused.
            assert!(!activations.holds(acting, batch.steps, batch.envs));
        }
    }
}

#[test]
fn activations_of_other_weights_are_never_reused() {
    for kind in ModelKind::ALL {
        let mut recomputing = Learner::new(model(kind), config(), 7);
        let mut reusing = Learner::new(model(kind), config(), 7);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // Gathered with the first weights, offered after one update: recomputed.
        let first = bandit_batch(&reusing, &mut rng);
        let stale = ActingWeights::of(reusing.weights_generation(), reusing.params());
        let mut old = rollout_activations(&reusing, &first, stale);
        reusing.update(&first).unwrap();
        recomputing.update(&first).unwrap();
        let second = bandit_batch(&reusing, &mut rng);
        let a = recomputing.update(&second).unwrap();
        let b = reusing.update_reusing(&second, &mut old, &mut ()).unwrap();
        assert!(!b.forward_reused, "{kind:?}: stale activations were reused");
        assert_same_update(
            &format!("{kind:?} stale"),
            (&a, &b),
            (&recomputing, &reusing),
        );

        // A rollout that stopped short, or a data-parallel learner: recomputed too.
        let third = bandit_batch(&reusing, &mut rng);
        let acting = ActingWeights::of(reusing.weights_generation(), reusing.params());
        let mut short = rollout_activations(&reusing, &third, acting);
        short.begin(acting, third.steps, third.envs);
        assert!(!short.holds(acting, third.steps, third.envs));
        let b = reusing.update_reusing(&third, &mut short, &mut ()).unwrap();
        assert!(!b.forward_reused);
        let mut sharded = Learner::new(model(kind), config(), 7);
        sharded.set_threads(2);
        let batch = bandit_batch(&sharded, &mut rng);
        let acting = ActingWeights::of(sharded.weights_generation(), sharded.params());
        let mut activations = rollout_activations(&sharded, &batch, acting);
        let b = sharded
            .update_reusing(&batch, &mut activations, &mut ())
            .unwrap();
        assert!(!b.forward_reused);
        // A restored checkpoint is other weights, whatever its counters say.
        let mut restored = Learner::new(model(kind), config(), 7);
        let batch = bandit_batch(&restored, &mut rng);
        let acting = ActingWeights::of(restored.weights_generation(), restored.params());
        let mut activations = rollout_activations(&restored, &batch, acting);
        let checkpoint = Learner::new(model(kind), config(), 8).checkpoint(
            RngState::capture(&ChaCha8Rng::seed_from_u64(1)),
            "{}".into(),
        );
        restored.restore(checkpoint).unwrap();
        let b = restored
            .update_reusing(&batch, &mut activations, &mut ())
            .unwrap();
        assert!(!b.forward_reused);
    }
}

/// The actor-gradients split of an update: the gradient taken where the rollout was
/// collected (with its activations, or recomputed) and the learner's optimizer step on
/// it give the update the learner would have made itself, for every model kind.
#[test]
fn a_rollout_gradient_applied_by_the_learner_equals_the_learners_own_update() {
    use learning::update::RolloutGradient;
    for kind in ModelKind::ALL {
        let mut own = Learner::new(model(kind), config(), 7);
        let mut applying = Learner::new(model(kind), config(), 7);
        let mut gradient = RolloutGradient::new(applying.model(), config().loss);
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for update in 0..3 {
            let mut batch = bandit_batch(&own, &mut rng);
            for (i, done) in batch.dones.iter_mut().enumerate() {
                *done = (i + update) % 4 == 0;
            }
            // An actor's copy of the weights, under the actor's own generation.
            let actor_params = applying.params().to_vec();
            let acting = ActingWeights::of(100 + update as u64, &actor_params);
            let mut activations = rollout_activations(&applying, &batch, acting);
            // Reuse when the activations hold these weights, recompute otherwise.
            let reuse = update != 1;
            if !reuse {
                activations.clear();
            }
            let stats = gradient
                .compute(
                    applying.model(),
                    (&actor_params, acting),
                    &batch,
                    &mut activations,
                    &mut (),
                )
                .unwrap();
            assert_eq!(stats.forward_reused, reuse, "{kind:?} update {update}");
            assert!(!activations.holds(acting, batch.steps, batch.envs));
            let b = applying
                .apply_gradient(
                    gradient.gradient(),
                    (batch.frames(), stats.loss),
                    &batch.policy_versions,
                    &mut (),
                )
                .unwrap();
            let a = own.update(&batch).unwrap();
            assert_same_update(
                &format!("{kind:?} update {update}"),
                (&a, &b),
                (&own, &applying),
            );
        }
    }
}

#[test]
fn a_shipped_gradient_of_the_wrong_length_or_not_finite_changes_nothing() {
    let mut learner = Learner::new(model(ModelKind::TcGcn), config(), 7);
    let before = learner.params().to_vec();
    let counters = learner.counters();
    let len = learner.params().len();
    let short = vec![0.1f32; len - 1];
    assert!(matches!(
        learner.apply_gradient(&short, (80, Default::default()), &[0; 16], &mut ()),
        Err(UpdateError::Optimizer(_))
    ));
    let mut poisoned = vec![0.1f32; len];
    poisoned[len / 2] = f32::INFINITY;
    assert!(matches!(
        learner.apply_gradient(&poisoned, (80, Default::default()), &[0; 16], &mut ()),
        Err(UpdateError::Optimizer(_))
    ));
    assert_eq!(learner.params(), &before[..]);
    assert_eq!(learner.counters(), counters);
    // A good one moves the weights and counts its frames.
    let stats = learner
        .apply_gradient(
            &vec![0.1f32; len],
            (80, Default::default()),
            &[0; 16],
            &mut (),
        )
        .unwrap();
    assert_eq!(stats.counters.frames, counters.frames + 80);
    assert_ne!(learner.params(), &before[..]);
}
