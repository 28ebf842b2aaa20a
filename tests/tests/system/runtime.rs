//! System tests of the multi-process runtime with `learner serve` and `actor`
//! processes started by the test itself (the supervisor has its own file): streaming
//! and clean shutdown, a learner killed with SIGKILL and restarted, a corrupt newest
//! checkpoint, a rogue publisher injecting malformed trajectories, and two runs side
//! by side.
//!
//! Every test has its own [`TestRun`] (directory and iceoryx2 run id), so they run in
//! parallel; the harness kills whatever a failing test leaves running. Configs are tiny
//! (A3C compact, 2 environments, T = 5: 10 frames per message, one message per update),
//! so `frames == 10 × updates` holds exactly in every metrics row of such a run.
//! No test asserts wall-clock speed; timeouts are generous upper bounds.

use std::path::Path;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::ServiceName;
use learning::checkpoint::Checkpoint;
use runtime::transport::{
    Expectation, Ipc, MessageError, Region, TrajectoryHeader, TrajectoryLayout, TransportNode,
    ValueDomain, encode_index, validate,
};
use system_tests::{MetricsRow, Proc, TestRun, wait_until};

/// Upper bound for a process start plus the first updates on a loaded 2-core machine.
const STARTUP: Duration = Duration::from_secs(45);
/// Upper bound for a process to exit after SIGINT (final checkpoint included).
const SHUTDOWN: Duration = Duration::from_secs(20);

/// Frames each message of a run carries: E × T.
fn frames_per_message(run: &TestRun) -> u64 {
    (run.config.envs * run.config.rollout) as u64
}

/// Every row so far has exactly `frames = updates × E × T` (one message per update):
/// the learner trained on this run's messages only, whole.
fn assert_frames_are_own_messages(run: &TestRun) {
    let per_message = frames_per_message(run);
    let rows = run.metrics();
    assert!(!rows.is_empty(), "no metrics rows:\n{}", run.all_logs());
    for row in &rows {
        assert_eq!(
            row.frames(),
            row.updates() * per_message,
            "row {row:?}: frames should be updates x {per_message}"
        );
    }
}

/// The number after `key ` in `line` (e.g. `"at update 12"` with key `"at update"`).
fn number_after(line: &str, key: &str) -> Option<u64> {
    let rest = &line[line.find(key)? + key.len()..];
    rest.split_whitespace()
        .next()?
        .trim_matches(',')
        .parse()
        .ok()
}

/// The last progress line of a learner log (`frames ... | dropped N ...`).
fn last_progress_line(log: &str) -> Option<&str> {
    log.lines()
        .rev()
        .find(|line| line.starts_with("frames") && line.contains("| dropped"))
}

#[test]
fn learner_and_actor_stream_checkpoint_and_stop_cleanly() {
    let mut run = TestRun::new("smoke");
    run.write_config();
    let learner = run.spawn_learner_serve("learner");
    let actor = run.spawn_actor("actor", 0);

    // Trajectories arrive and updates advance.
    let first = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= 10)
        .unwrap_or_else(|| panic!("no updates within {STARTUP:?}:\n{}", run.all_logs()));
    let later = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= first.updates() + 20)
        .unwrap_or_else(|| panic!("updates stopped at {first:?}:\n{}", run.all_logs()));
    assert!(later.frames() > first.frames());
    assert_frames_are_own_messages(&run);

    // The actor acts with advancing weight versions: if it kept version 0, the lag
    // (learner version - behaviour version) would be about the update count (>= 30).
    // The bound is structural, not a speed: one message per update, and at most
    // trajectory_buffer (2) queued + trajectory_borrowed (2) held + 1 being rolled out
    // + 1 sent before the newest weights arrived are in flight at once.
    assert!(
        later.get("policy_lag_max") <= 8.0,
        "policy lag {} at update {}: the actor does not follow the weights:\n{}",
        later.get("policy_lag_max"),
        later.updates(),
        run.all_logs()
    );
    assert!(
        run.log(learner).contains("starting fresh"),
        "{}",
        run.all_logs()
    );
    assert!(
        run.log(actor).contains(&format!("run {}", run.run_id)),
        "the actor's start line names its run:\n{}",
        run.all_logs()
    );

    // A periodic checkpoint (every second) is written while it runs.
    assert!(
        wait_until(STARTUP, || !run.checkpoints().is_empty()),
        "no checkpoint:\n{}",
        run.all_logs()
    );

    // SIGINT ends both cleanly, with a final checkpoint at the final update count.
    let live = run.markers().capture_live();
    assert!(live.ids.len() >= 4, "services and ports seen: {live:?}");
    // Actor first: stopping both at once races the actor's send against the learner's
    // exit (reported: the actor can exit 1 with SendError::InternalError).
    run.interrupt_and_expect_clean_exit(actor, SHUTDOWN);
    run.interrupt_and_expect_clean_exit(learner, SHUTDOWN);
    let log = run.log(learner);
    let final_line = log
        .lines()
        .find(|line| line.starts_with("final: updates"))
        .unwrap_or_else(|| panic!("no final line:\n{log}"));
    let updates = number_after(final_line, "updates").expect("final update count");
    let frames = number_after(final_line, "frames").expect("final frame count");
    assert!(updates >= later.updates(), "{final_line}");
    assert_eq!(frames, updates * frames_per_message(&run), "{final_line}");
    let newest = run.checkpoints().pop().expect("a checkpoint");
    assert_eq!(
        newest.0, updates,
        "the final checkpoint is at the final update"
    );

    // Nothing of the run is left in shared memory: the ids are this run's services and
    // ports (captured while it ran), so entries of tests running in parallel do not
    // count.
    assert!(
        wait_until(SHUTDOWN, || live.leftovers().is_empty()
            && run.markers().existing_services().is_empty()),
        "left behind: {:?}, services {:?}",
        live.leftovers(),
        run.markers().existing_services()
    );
}

#[test]
fn killed_learner_resumes_from_its_newest_checkpoint() {
    let mut run = TestRun::new("learner-kill");
    run.write_config();
    let learner = run.spawn_learner_serve("learner-1");
    let actor = run.spawn_actor("actor", 0);
    assert!(
        wait_until(STARTUP, || run.checkpoints().len() >= 2),
        "fewer than 2 checkpoints:\n{}",
        run.all_logs()
    );

    // SIGKILL: no final checkpoint, the newest on disk is what a restart must find.
    run.signal(learner, "KILL");
    assert!(run.wait_exit(learner, SHUTDOWN).is_some());
    let before = run.checkpoints();
    let (newest_updates, newest_path) = before.last().cloned().expect("checkpoints");
    let frames_at_kill = run.last_metrics().map_or(0, |row| row.frames());

    let restarted = run.spawn_learner_serve("learner-2");
    let resumed = run
        .wait_for_line(restarted, "resumed from", STARTUP)
        .unwrap_or_else(|| panic!("the restarted learner did not resume:\n{}", run.all_logs()));
    assert_eq!(
        resumed,
        format!(
            "resumed from {} at update {newest_updates}",
            newest_path.display()
        )
    );

    // The actor (still running) streams to the new learner: updates continue from N.
    // (The killed learner may have logged many updates after its newest checkpoint:
    // wait for both conditions, not for a number of updates that assumes a speed.)
    run.wait_for_metrics(STARTUP, |row| {
        row.updates() >= newest_updates + 20 && row.frames() > frames_at_kill
    })
    .unwrap_or_else(|| panic!("no updates after the restart:\n{}", run.all_logs()));
    assert!(
        wait_until(STARTUP, || run
            .checkpoints()
            .iter()
            .any(|checkpoint| !before.contains(checkpoint))),
        "the restarted learner wrote no checkpoint:\n{}",
        run.all_logs()
    );
    let first_new = run
        .checkpoints()
        .into_iter()
        .filter(|checkpoint| !before.contains(checkpoint))
        .min()
        .expect("a new checkpoint");
    assert!(
        first_new.0 > newest_updates,
        "first new checkpoint {first_new:?} after resuming at {newest_updates}"
    );
    // The counters continued: rows written by the new learner keep frames = 10 x updates.
    assert_frames_are_own_messages(&run);

    // Actor first: stopping both at once races the actor's send against the learner's
    // exit (reported: the actor can exit 1 with SendError::InternalError).
    run.interrupt_and_expect_clean_exit(actor, SHUTDOWN);
    run.interrupt_and_expect_clean_exit(restarted, SHUTDOWN);
}

/// Inverts 16 bytes in the middle of a file.
fn flip_middle_bytes(path: &Path) {
    let mut bytes = std::fs::read(path).expect("checkpoint readable");
    let middle = bytes.len() / 2;
    for byte in &mut bytes[middle..middle + 16] {
        *byte = !*byte;
    }
    std::fs::write(path, bytes).expect("checkpoint writable");
}

#[test]
fn corrupt_newest_checkpoint_is_skipped_for_the_previous_one() {
    let mut run = TestRun::new("corrupt");
    run.write_config();
    let learner = run.spawn_learner_serve("learner-1");
    let actor = run.spawn_actor("actor", 0);
    assert!(
        wait_until(STARTUP, || run.checkpoints().len() >= 2),
        "fewer than 2 checkpoints:\n{}",
        run.all_logs()
    );
    // Actor first: stopping both at once races the actor's send against the learner's
    // exit (reported: the actor can exit 1 with SendError::InternalError).
    run.interrupt_and_expect_clean_exit(actor, SHUTDOWN);
    run.interrupt_and_expect_clean_exit(learner, SHUTDOWN);

    let checkpoints = run.checkpoints();
    let [.., (previous_updates, previous_path), (_, newest_path)] = checkpoints.as_slice() else {
        panic!("expected at least 2 checkpoints, found {checkpoints:?}");
    };
    assert!(Checkpoint::read(newest_path, run.layout_hash()).is_ok());
    flip_middle_bytes(newest_path);
    assert!(
        Checkpoint::read(newest_path, run.layout_hash()).is_err(),
        "flipping bytes must make the checkpoint unreadable"
    );

    let restarted = run.spawn_learner_serve("learner-2");
    let resumed = run
        .wait_for_line(restarted, "resumed from", STARTUP)
        .unwrap_or_else(|| panic!("no resume line:\n{}", run.all_logs()));
    assert_eq!(
        resumed,
        format!(
            "resumed from {} at update {previous_updates}",
            previous_path.display()
        )
    );
    let log = run.log(restarted);
    let skipped = format!("skipped corrupt checkpoint {}: ", newest_path.display());
    assert!(
        log.lines().any(|line| line.starts_with(&skipped)),
        "expected a line starting with {skipped:?}:\n{log}"
    );
    run.signal(restarted, "INT");
    run.expect_clean_exit(restarted, SHUTDOWN);
}

/// A rogue actor: a trajectory publisher opened with iceoryx2 directly on a run's
/// service, so it can send headers and payloads that `runtime::transport`'s own
/// publisher would never produce (e.g. a payload shorter than its header claims).
struct RoguePublisher {
    publisher: Publisher<Ipc, [f32], TrajectoryHeader>,
    _node: TransportNode,
}

impl RoguePublisher {
    fn open(run: &TestRun, max_len: usize) -> RoguePublisher {
        let node = TransportNode::create("rogue-actor").expect("node");
        let name = ServiceName::new(&run.markers().names.trajectories).expect("name");
        let factory = node
            .node()
            .service_builder(&name)
            .publish_subscribe::<[f32]>()
            .user_header::<TrajectoryHeader>()
            .open()
            .expect("the learner created the trajectory service");
        // Like a real actor: wait at most 2 s for room in the learner's queue.
        let publisher = factory
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .max_loaned_samples(1)
            .set_backpressure_handler(|info: &BackpressureInfo| {
                if info.elapsed_time < Duration::from_secs(2) {
                    BackpressureAction::Retry
                } else {
                    BackpressureAction::DiscardData
                }
            })
            .create()
            .expect("a publisher slot");
        RoguePublisher {
            publisher,
            _node: node,
        }
    }

    /// Sends until the learner got it (a send can reach nobody while connections are
    /// being set up, or while the learner's queue stays full); panics if it has not
    /// after [`STARTUP`].
    fn send(&self, header: &TrajectoryHeader, payload: &[f32]) {
        let deadline = std::time::Instant::now() + STARTUP;
        while std::time::Instant::now() < deadline {
            self.publisher.update_connections().expect("connections");
            let sample = self
                .publisher
                .loan_slice_uninit(payload.len())
                .expect("loan");
            let mut sample = sample.write_from_slice(payload);
            *sample.user_header_mut() = *header;
            if sample.send().expect("send") > 0 {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("the learner never received the rogue message");
    }
}

/// A message that passes validation for `expectation`: zeros, target 0, action 0, no
/// episode end, log-probability -1.
fn valid_message(expectation: &Expectation, sequence: u64) -> (Box<TrajectoryHeader>, Vec<f32>) {
    let layout = expectation.layout;
    let mut header = Box::new(TrajectoryHeader::new(
        &layout,
        expectation.layout_hash,
        3,
        expectation.num_actions,
    ));
    header.sequence = sequence;
    let mut payload = vec![0.0; layout.total_len()];
    let regions = layout.split_mut(&mut payload).expect("sized payload");
    regions.targets.fill(encode_index(0));
    regions.actions.fill(encode_index(0));
    regions.rewards.fill(sim::env::STEP_REWARD);
    regions.behaviour_log_probs.fill(-1.0);
    (header, payload)
}

/// The run's model and what its learner expects of a trajectory.
fn trajectory_expectation(run: &TestRun) -> (learning::Model<f32>, Expectation) {
    let cfg = &run.config;
    let model = runtime::setup::model_for_run(cfg).expect("the run's model");
    let dims = *model.dims();
    let expectation = Expectation {
        layout_hash: model.layout().layout_hash(),
        layout: TrajectoryLayout::new(
            cfg.rollout,
            cfg.envs,
            dims.visual_len,
            dims.detections_len(),
        )
        .unwrap(),
        num_actions: dims.num_actions as u32,
        domain: ValueDomain::navigation(dims.num_actions as usize),
    };
    (model, expectation)
}

#[test]
fn malformed_trajectories_are_dropped_by_reason_and_training_goes_on() {
    let mut run = TestRun::new("rogue");
    run.write_config();
    let learner = run.spawn_learner_serve("learner");
    let actor = run.spawn_actor("actor", 0);
    let before = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= 5)
        .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));

    let (model, expectation) = trajectory_expectation(&run);
    let layout_hash = model.layout().layout_hash();
    let layout = expectation.layout;
    let (valid_header, valid_payload) = valid_message(&expectation, 0);
    validate(&valid_header, &valid_payload, &expectation).expect("the base message is valid");

    // Wrong layout hash.
    let mut wrong_hash = valid_header.clone();
    wrong_hash.layout_hash ^= 1;
    // NaN reward.
    let mut nan_reward = valid_payload.clone();
    nan_reward[layout.range(Region::Rewards).start] = f32::NAN;
    // Action out of range.
    let mut bad_action = valid_payload.clone();
    bad_action[layout.range(Region::Actions).start + 1] = encode_index(expectation.num_actions);
    // Truncated: the header claims T steps, the payload lacks the last region.
    let truncated = &valid_payload[..layout.range(Region::BehaviourLogProbs).start];
    // Finite but poisoned: a reward of 1e6, which no world gives.
    let mut poisoned_reward = valid_payload.clone();
    poisoned_reward[layout.range(Region::Rewards).start + 2] = 1e6;
    let malformed: [(&TrajectoryHeader, &[f32], &str); 5] = [
        (&wrong_hash, &valid_payload, "layout"),
        (&valid_header, &nan_reward, "non-finite"),
        (&valid_header, &bad_action, "out-of-range"),
        (&valid_header, truncated, "length"),
        (&valid_header, &poisoned_reward, "out-of-domain"),
    ];
    // Each one fails validation for exactly the intended reason.
    let reasons: Vec<bool> = malformed
        .iter()
        .map(|(header, payload, _)| validate(header, payload, &expectation))
        .zip([
            |e: &MessageError| matches!(e, MessageError::LayoutHashMismatch { .. }),
            |e: &MessageError| {
                matches!(
                    e,
                    MessageError::NonFinite {
                        region: Region::Rewards,
                        ..
                    }
                )
            },
            |e: &MessageError| matches!(e, MessageError::ActionOutOfRange { .. }),
            |e: &MessageError| matches!(e, MessageError::PayloadLength { .. }),
            |e: &MessageError| {
                matches!(
                    e,
                    MessageError::OutOfDomain {
                        region: Region::Rewards,
                        ..
                    }
                )
            },
        ])
        .map(|(result, intended)| result.as_ref().err().is_some_and(intended))
        .collect();
    assert_eq!(reasons, [true; 5]);

    // One at a time: each message is sent only once the learner has counted the one
    // before, so the test checks validation and counting, never a race with a queue.
    let rogue = RoguePublisher::open(&run, layout.total_len());
    for (sent, (header, payload, reason)) in malformed.iter().enumerate() {
        rogue.send(header, payload);
        let counted = format!("| dropped {} ", sent + 1);
        assert!(
            wait_until(STARTUP, || last_progress_line(&run.log(learner))
                .is_some_and(|line| line.contains(&counted))),
            "the {reason} message was never counted ({counted:?}):\n{}",
            run.all_logs()
        );
    }

    // The learner counts each by reason and keeps training on the real actor's data.
    let expected = "dropped 5 (layout 1, length 1, non-finite 1, out-of-range 1, out-of-domain 1)";
    let line = last_progress_line(&run.log(learner)).map(str::to_string);
    assert!(
        line.as_deref().is_some_and(|line| line.contains(expected)),
        "expected a progress line with {expected:?}, got {line:?}"
    );
    let counted = run.metrics().last().map(|row| row.get("messages_dropped"));
    assert_eq!(
        counted,
        Some(5.0),
        "metrics.csv counts the dropped messages"
    );
    let after = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= before.updates() + 20)
        .unwrap_or_else(|| {
            panic!(
                "training stopped after the rogue messages:\n{}",
                run.all_logs()
            )
        });
    assert!(after.frames() > before.frames());
    assert_frames_are_own_messages(&run);
    drop(rogue);

    // Actor first: stopping both at once races the actor's send against the learner's
    // exit (reported: the actor can exit 1 with SendError::InternalError).
    run.interrupt_and_expect_clean_exit(actor, SHUTDOWN);
    run.interrupt_and_expect_clean_exit(learner, SHUTDOWN);
    let (updates, path) = run.checkpoints().pop().expect("final checkpoint");
    let checkpoint = Checkpoint::read(&path, layout_hash).expect("final checkpoint reads");
    assert_eq!(checkpoint.counters.updates, updates);
    assert!(
        checkpoint.params.iter().all(|w| w.is_finite()),
        "non-finite weights in {}",
        path.display()
    );
    assert!(
        checkpoint
            .optimizer_square_avg
            .iter()
            .all(|v| v.is_finite())
    );
}

/// One of the two runs of the isolation test: learner and actor, finishing on its own
/// frame budget.
struct BudgetedRun {
    run: TestRun,
    learner: Proc,
    actor: Proc,
}

impl BudgetedRun {
    fn start(name: &str, envs: usize, rollout: usize, updates: u64) -> BudgetedRun {
        let mut run = TestRun::new(name);
        run.config.envs = envs;
        run.config.rollout = rollout;
        run.config.frames = updates * (envs * rollout) as u64;
        run.write_config();
        let learner = run.spawn_learner_serve("learner");
        let actor = run.spawn_actor("actor", 0);
        BudgetedRun {
            run,
            learner,
            actor,
        }
    }

    /// Waits for the learner to finish its budget, then stops the actor; returns the
    /// learner's final line.
    fn finish(&mut self) -> String {
        let run = &mut self.run;
        run.expect_clean_exit(self.learner, Duration::from_secs(90));
        run.signal(self.actor, "INT");
        run.expect_clean_exit(self.actor, SHUTDOWN);
        let log = run.log(self.learner);
        assert!(log.contains("budget reached"), "{log}");
        log.lines()
            .find(|line| line.starts_with("final: updates"))
            .unwrap_or_else(|| panic!("no final line:\n{log}"))
            .to_string()
    }
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    // 10 and 21 frames per message: a message of the other run would be dropped for
    // its shape, or change a frame count away from a multiple of the run's own size.
    let mut small = BudgetedRun::start("isolation-a", 2, 5, 60);
    let mut large = BudgetedRun::start("isolation-b", 3, 7, 30);
    let small_final = small.finish();
    let large_final = large.finish();
    assert_eq!(small_final, "final: updates 60 frames 600");
    assert_eq!(large_final, "final: updates 30 frames 630");
    for budgeted in [&small, &large] {
        let run = &budgeted.run;
        assert_frames_are_own_messages(run);
        let log = run.log(budgeted.learner);
        let progress = last_progress_line(&log).unwrap_or_else(|| panic!("no progress:\n{log}"));
        assert!(
            progress.contains("| dropped 0 |"),
            "the learner of {} dropped messages: {progress}",
            run.run_id
        );
    }
    let small_rows: Vec<MetricsRow> = small.run.metrics();
    assert!(
        small_rows.iter().any(|row| row.frames() % 21 != 0),
        "the 10-frame run's counts are told apart from 21-frame messages: {small_rows:?}"
    );
}

/// An actor-gradients run (`runtime.actor_gradients`): the actors send their rollouts'
/// gradients, the learner applies them. The updates advance with exactly one message's
/// frames each (one message per update), the actor follows the weights, a trajectory
/// sent to such a learner is dropped as the wrong kind of message, a gradient message
/// with a NaN is dropped as non-finite, a killed actor's successor carries on, and the
/// final checkpoint holds finite weights at the final update.
#[test]
fn an_actor_gradients_run_applies_the_actors_gradients_and_refuses_anything_else() {
    let mut run = TestRun::new("actor-gradients");
    run.config.runtime.actor_gradients = true;
    run.write_config();
    let learner = run.spawn_learner_serve("learner");
    let actor = run.spawn_actor("actor", 0);
    let first = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= 10)
        .unwrap_or_else(|| panic!("no updates within {STARTUP:?}:\n{}", run.all_logs()));
    assert!(
        run.log(learner)
            .contains("gradients computed by the actors"),
        "{}",
        run.all_logs()
    );
    assert_frames_are_own_messages(&run);
    // As for trajectories (learner_and_actor_stream_checkpoint_and_stop_cleanly): an
    // actor that kept version 0 would lag by about the update count.
    let later = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= first.updates() + 20)
        .unwrap_or_else(|| panic!("updates stopped at {first:?}:\n{}", run.all_logs()));
    assert!(
        later.get("policy_lag_max") <= 8.0,
        "policy lag {}:\n{}",
        later.get("policy_lag_max"),
        run.all_logs()
    );

    // A valid trajectory is not a gradient; a gradient with a NaN is refused.
    let (model, expectation) = trajectory_expectation(&run);
    let (trajectory_header, trajectory) = valid_message(&expectation, 0);
    let mut gradient_header = trajectory_header.clone();
    gradient_header.magic = runtime::transport::GRADIENT_MAGIC;
    let mut gradient = vec![0.0f32; runtime::transport::gradient_payload_len(model.layout().len())];
    gradient[runtime::transport::LOSS_TERMS + 3] = f32::NAN;
    let rogue = RoguePublisher::open(&run, trajectory.len().max(gradient.len()));
    let messages: [(&TrajectoryHeader, &[f32], &str); 2] = [
        (&trajectory_header, &trajectory, "| dropped 1 (magic 1)"),
        (
            &gradient_header,
            &gradient,
            "| dropped 2 (magic 1, non-finite 1)",
        ),
    ];
    for (header, payload, counted) in messages {
        rogue.send(header, payload);
        assert!(
            wait_until(STARTUP, || last_progress_line(&run.log(learner))
                .is_some_and(|line| line.contains(counted))),
            "never counted ({counted:?}):\n{}",
            run.all_logs()
        );
    }
    drop(rogue);

    // A killed actor's successor carries on from the newest weights.
    run.signal(actor, "KILL");
    assert!(
        run.wait_exit(actor, SHUTDOWN).is_some(),
        "the actor survived SIGKILL"
    );
    let before = run.last_metrics().expect("metrics").updates();
    let successor = run.spawn_actor("actor-again", 0);
    let after = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= before + 20)
        .unwrap_or_else(|| panic!("no updates after the restart:\n{}", run.all_logs()));
    assert!(after.frames() > later.frames());
    assert_frames_are_own_messages(&run);

    run.interrupt_and_expect_clean_exit(successor, SHUTDOWN);
    run.interrupt_and_expect_clean_exit(learner, SHUTDOWN);
    let (updates, path) = run.checkpoints().pop().expect("final checkpoint");
    let checkpoint = Checkpoint::read(&path, model.layout().layout_hash()).expect("it reads");
    assert_eq!(checkpoint.counters.updates, updates);
    assert!(checkpoint.params.iter().all(|w| w.is_finite()));
}
