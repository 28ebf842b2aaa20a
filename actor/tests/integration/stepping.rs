//! Tests of the actor's stepping logic without any IPC: weights loading and refusal,
//! rollouts into a plain `TrajectoryBatch`, seeding per actor id, and episode
//! summaries that the learner's validation accepts.

use crate::common;

use crate::common::TestRun;
use actor::{Actor, ActorError};
use learning::model::ModelKind;
use runtime::rollout::RolloutCollector;
use runtime::transport::{EpisodeSummary, TrajectoryHeader, validate};
use sim::metrics::EpisodeRecord;
use sim::seeds::actor_stream_seed as actor_seed;

/// An actor of a tiny A3C run with initial weights loaded as version 5.
fn loaded_actor(run: &TestRun, id: u32) -> (Actor, Vec<f32>) {
    let (_, _, params) = common::expectations(&run.cfg);
    let mut actor = Actor::new(&run.cfg, id).unwrap();
    actor.load_weights(5, &params).unwrap();
    (actor, params)
}

/// A batch of the run's shape, from a collector built only for its shape.
fn batch_for(run: &TestRun) -> learning::TrajectoryBatch {
    let env = runtime::setup::env_config(run.cfg.with_stop, &run.cfg.world);
    let sampler = runtime::setup::task_sampler(
        run.cfg.room,
        sim::generator::Split::Train,
        sim::env::ObjectSplit::Known,
        &runtime::setup::scene_source(&run.cfg).unwrap(),
        &env,
    )
    .unwrap();
    RolloutCollector::new(&env, sampler, run.cfg.envs, 0)
        .unwrap()
        .batch(run.cfg.rollout)
}

/// A stopwatch for the rollouts (their timing is not what these tests check).
fn watch() -> runtime::timing::Stopwatch {
    runtime::timing::Stopwatch::start("actor-test", "stepping")
}

#[test]
fn an_actor_refuses_to_act_without_weights_and_refuses_bad_weights() {
    let run = TestRun::new("no-weights", ModelKind::A3c, 2, 5);
    let (_, weights, params) = common::expectations(&run.cfg);
    let mut actor = Actor::new(&run.cfg, 0).unwrap();
    assert_eq!(actor.weights_expectation(), weights);
    assert_eq!(actor.policy_version(), None);
    let mut batch = batch_for(&run);
    assert!(matches!(
        actor.rollout(&mut batch, &mut watch()),
        Err(ActorError::NoWeights)
    ));

    // Wrong length.
    let error = actor.load_weights(1, &params[1..]).unwrap_err();
    assert!(
        matches!(error, ActorError::WeightsLength { expected, got } if expected == params.len() && got == params.len() - 1),
        "{error}"
    );
    actor.load_weights(2, &params).unwrap();
    // Non-finite: refused, the previous version stays.
    let mut poisoned = params.clone();
    poisoned[17] = f32::INFINITY;
    let error = actor.load_weights(3, &poisoned).unwrap_err();
    assert!(
        matches!(error, ActorError::NonFiniteWeights { index: 17, .. }),
        "{error}"
    );
    assert_eq!(actor.policy_version(), Some(2));
}

#[test]
fn rollouts_fill_the_batch_count_frames_and_depend_on_the_actor_id() {
    let run = TestRun::new("rollout", ModelKind::A3c, 2, 5);
    let (mut first, _) = loaded_actor(&run, 4);
    let (mut same, _) = loaded_actor(&run, 4);
    let (mut other, _) = loaded_actor(&run, 5);
    let (mut a, mut b, mut c) = (batch_for(&run), batch_for(&run), batch_for(&run));
    a.visual.fill(f32::NAN);
    for _ in 0..3 {
        first.rollout(&mut a, &mut watch()).unwrap();
        same.rollout(&mut b, &mut watch()).unwrap();
        other.rollout(&mut c, &mut watch()).unwrap();
    }
    assert_eq!(first.frames(), 3 * 2 * 5);
    assert!(a.visual.iter().all(|v| v.is_finite()), "every slot written");
    assert_eq!(a.actions, b.actions, "same run seed and id: same stream");
    assert_eq!(a.visual, b.visual);
    assert_ne!(
        (a.actions.clone(), a.visual.clone()),
        (c.actions, c.visual),
        "another id steps other episodes"
    );
    assert_ne!(actor_seed(1, 4), actor_seed(1, 5));
    assert_ne!(actor_seed(1, 4), actor_seed(2, 4));

    // A sink of the wrong length is refused, not written out of bounds.
    let mut short_batch = batch_for(&run);
    short_batch.steps = 4;
    assert!(matches!(
        first.rollout(&mut short_batch, &mut watch()),
        Err(ActorError::Collect(_))
    ));
}

#[test]
fn finished_episodes_become_summaries_the_learner_accepts() {
    let run = TestRun::new("episodes", ModelKind::A3c, 2, 5);
    let (expectation, _, _) = common::expectations(&run.cfg);
    let (mut actor, _) = loaded_actor(&run, 0);
    let mut batch = batch_for(&run);
    let mut summaries = Vec::new();
    // Kitchen episodes end within 100 steps, so 2 envs x 60 rollouts x 5 steps end some.
    for _ in 0..60 {
        for record in actor.rollout(&mut batch, &mut watch()).unwrap() {
            let summary = EpisodeSummary::of_record(record).expect("a consistent record");
            assert_eq!(summary.success, u32::from(record.success));
            assert_eq!(summary.target as usize, record.target.index());
            assert!(summary.actions <= 100);
            summaries.push(summary);
        }
    }
    assert!(summaries.len() >= 2, "only {} episodes", summaries.len());

    // The learner's validation accepts a header carrying them.
    let mut header = TrajectoryHeader::new(
        &expectation.layout,
        expectation.layout_hash,
        0,
        expectation.num_actions,
    );
    for summary in summaries.iter().take(expectation.layout.steps * 2) {
        header.push_episode(*summary).unwrap();
    }
    let layout = expectation.layout;
    let mut payload = vec![0.0f32; layout.total_len()];
    let regions = layout.split_mut(&mut payload).unwrap();
    regions.rewards.fill(sim::env::STEP_REWARD);
    regions.behaviour_log_probs.fill(-1.0);
    let view = validate(&header, &payload, &expectation).unwrap();
    assert_eq!(
        view.episodes(),
        &summaries[..summaries.len().min(layout.steps * 2)]
    );
}

#[test]
fn inconsistent_episode_records_are_not_summarised() {
    let record = |success, actions, shortest| EpisodeRecord {
        success,
        actions,
        shortest,
        target: sim::catalog::names::Mug,
        scene_index: 3,
    };
    let good = EpisodeSummary::of_record(&record(true, 9, 4)).unwrap();
    assert_eq!(
        (good.success, good.actions, good.shortest, good.scene_index),
        (1, 9, 4, 3)
    );
    assert!(
        EpisodeSummary::of_record(&record(false, 0, 4)).is_none(),
        "0 actions"
    );
    assert!(
        EpisodeSummary::of_record(&record(false, 5, 0)).is_none(),
        "0 shortest"
    );
    assert!(
        EpisodeSummary::of_record(&record(true, 3, 4)).is_none(),
        "success shorter than the shortest path"
    );
    assert!(
        EpisodeSummary::of_record(&record(false, 3, 4)).is_some(),
        "a failure may be short"
    );
}
