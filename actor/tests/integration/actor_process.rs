//! Tests of the actor process against a learner played by the test with the transport
//! API: the spawned `actor` binary streams valid trajectories stamped with the version
//! of the weights it was given, ignores bad weights, carries episode summaries, stops
//! with exit code 0 on SIGTERM (and on SIGINT while waiting for weights) and gives up
//! with exit code 3 when no learner exists, and keeps running across a learner
//! restart.
//!
//! Every test has its own run id, so the tests run in parallel without meeting. Every
//! wait is on state (a message, a log line, an exit), bounded by the generous
//! constants below.

use crate::common;

use std::fs::File;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::common::{FakeLearner, TestRun, read_log, wait_until};
use learning::model::ModelKind;
use runtime::transport::WeightsExpectation;

/// Long enough for an actor to build its scenes and model on a busy 2-core machine.
const STARTUP: Duration = Duration::from_secs(60);
/// Bound of a signalled actor's exit (it checks the flag every 100 ms; the rest is a
/// loaded machine's scheduling).
const SHUTDOWN: Duration = Duration::from_secs(60);

/// A spawned `actor` process, killed (SIGKILL) and reaped on drop so that a failing
/// assertion never leaves it running.
struct ActorChild {
    child: Child,
}

impl ActorChild {
    fn spawn(run: &TestRun, id: u32, extra: &[&str]) -> ActorChild {
        let log = File::create(run.log_path(&format!("actor-{id}"))).unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_actor"))
            .arg("--run-dir")
            .arg(&run.dir)
            .args(["--id", &id.to_string()])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap();
        ActorChild { child }
    }

    fn signal(&self, signal: &str) {
        let status = Command::new("kill")
            .args([signal, &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success(), "kill {signal} failed");
    }

    /// The exit status if the process ends within `timeout`.
    fn wait_within(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Some(status) = self.child.try_wait().unwrap() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for ActorChild {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Receives trajectories until `done` says stop, checking each one's validity and
/// returning (policy version, sequence, episodes) per message.
fn receive_until(
    learner: &FakeLearner,
    timeout: Duration,
    mut done: impl FnMut(&[(u64, u64, usize)]) -> bool,
) -> Vec<(u64, u64, usize)> {
    let start = Instant::now();
    let mut seen = Vec::new();
    while !done(&seen) {
        assert!(
            start.elapsed() < timeout,
            "timed out after {} messages: {seen:?}",
            seen.len()
        );
        let Some(sample) = learner.receive_within(Duration::from_millis(100)) else {
            continue;
        };
        let view = sample
            .view()
            .unwrap_or_else(|error| panic!("actor sent an invalid trajectory: {error}"));
        seen.push((
            view.policy_version(),
            view.sequence(),
            view.episodes().len(),
        ));
    }
    seen
}

#[test]
fn spawned_actor_follows_published_weights_ignores_bad_ones_and_stops_on_sigterm() {
    let run = TestRun::new("follow", ModelKind::A3c, 2, 5);
    let (expectation, weights, params) = common::expectations(&run.cfg);
    let mut learner = FakeLearner::new(&run.cfg, expectation, weights);
    learner.weights.publish(7, &params).unwrap();
    let mut actor = ActorChild::spawn(&run, 3, &[]);
    let log = run.log_path("actor-3");

    // Version 7 acts; episodes end and are summarised (kitchen episodes last at most
    // 100 steps, so 2 environments end one within 50 messages of 5 steps).
    let seen = receive_until(&learner, STARTUP, |seen| {
        seen.iter().map(|s| s.2).sum::<usize>() >= 2
    });
    assert!(seen.iter().all(|&(version, _, _)| version == 7), "{seen:?}");
    assert!(
        seen.windows(2).all(|w| w[1].1 > w[0].1),
        "sequence numbers increase: {seen:?}"
    );
    let first = learner.receive_within(STARTUP).unwrap();
    let view = first.view().unwrap();
    assert_eq!(view.actor_id(), 3);
    drop(first);

    // Bad weights: non-finite values, and a wrong layout hash from a second
    // publisher. Both are ignored (and logged once); version 7 keeps acting.
    let mut poisoned = params.clone();
    poisoned[0] = f32::NAN;
    learner.weights.publish(50, &poisoned).unwrap();
    let mut impostor = learner
        .services
        .weights_publisher(WeightsExpectation {
            layout_hash: weights.layout_hash ^ 1,
            ..weights
        })
        .unwrap();
    impostor.publish(60, &params).unwrap();
    assert!(
        wait_until(STARTUP, || {
            let _ = learner.receive_within(Duration::from_millis(10));
            read_log(&log).contains("ignored an invalid weights message")
        }),
        "no rejection logged:\n{}",
        read_log(&log)
    );
    let after_bad = receive_until(&learner, STARTUP, |seen| seen.len() >= 5);
    assert!(
        after_bad.iter().all(|&(version, _, _)| version == 7),
        "bad weights must never act: {after_bad:?}"
    );
    drop(impostor);

    // New good weights: trajectories switch to version 8 and never go back.
    let shifted: Vec<f32> = params.iter().map(|p| p * 0.5).collect();
    learner.weights.publish(8, &shifted).unwrap();
    let switched = receive_until(&learner, STARTUP, |seen| {
        seen.iter().filter(|s| s.0 == 8).count() >= 5
    });
    let first_eight = switched.iter().position(|s| s.0 == 8).unwrap();
    assert!(
        switched[first_eight..].iter().all(|s| s.0 == 8),
        "{switched:?}"
    );

    // SIGTERM: a clean stop with exit code 0 within a few seconds.
    actor.signal("-TERM");
    let status = actor
        .wait_within(SHUTDOWN)
        .expect("actor still running a minute after SIGTERM");
    assert_eq!(status.code(), Some(0), "log:\n{}", read_log(&log));
    assert!(read_log(&log).contains("shutdown requested"));
}

#[test]
fn spawned_actor_without_a_learner_gives_up_with_exit_code_3() {
    let run = TestRun::new("no-learner", ModelKind::A3c, 2, 5);
    let mut actor = ActorChild::spawn(&run, 0, &["--max-idle-s", "2"]);
    let start = Instant::now();
    let status = actor
        .wait_within(STARTUP)
        .expect("actor without a learner never gave up");
    let log = read_log(&run.log_path("actor-0"));
    assert_eq!(status.code(), Some(3), "log:\n{log}");
    assert!(start.elapsed() >= Duration::from_secs(2));
    assert!(log.contains("giving up"), "log:\n{log}");
}

#[test]
fn spawned_actor_reports_a_missing_run_dir_with_exit_code_1() {
    let run = TestRun::new("missing", ModelKind::A3c, 2, 5);
    std::fs::remove_file(run.dir.join("config.json")).unwrap();
    let mut actor = ActorChild::spawn(&run, 0, &[]);
    let status = actor.wait_within(STARTUP).unwrap();
    assert_eq!(status.code(), Some(1));
    assert!(read_log(&run.log_path("actor-0")).contains("config.json"));
}

/// The counters of an actor's last line, `actor K: shutdown requested: frames F | sent D
/// undelivered U | episodes E`: (F, D, U).
fn final_counters(log: &str) -> (u64, u64, u64) {
    let line = log
        .lines()
        .rfind(|line| line.contains("shutdown requested: frames"))
        .unwrap_or_else(|| panic!("no final line:\n{log}"));
    let after = |marker: &str| -> u64 {
        line.split(marker)
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no number after {marker:?} in {line:?}"))
    };
    (after("frames "), after("sent "), after("undelivered "))
}

#[test]
fn spawned_actor_keeps_running_across_a_learner_restart() {
    let run = TestRun::new("restart", ModelKind::A3c, 2, 5);
    let (expectation, weights, params) = common::expectations(&run.cfg);
    // The first learner: version 3 acts.
    let mut first = FakeLearner::new(&run.cfg, expectation, weights);
    first.weights.publish(3, &params).unwrap();
    let mut actor = ActorChild::spawn(&run, 1, &[]);
    let log = run.log_path("actor-1");
    let seen = receive_until(&first, STARTUP, |seen| seen.len() >= 3);
    assert!(seen.iter().all(|s| s.0 == 3), "{seen:?}");
    drop(first);
    // Sends now reach nobody: the actor notices the learner is gone and waits for one
    // (only then can the restarted learner's arrival be told from no loss at all).
    assert!(
        wait_until(STARTUP, || read_log(&log)
            .contains("no learner subscribed: waiting for one")),
        "the actor never noticed the learner was gone:\n{}",
        read_log(&log)
    );

    // A restarted learner (resumed from an older checkpoint: a lower version).
    let mut second = FakeLearner::new(&run.cfg, expectation, weights);
    second.weights.publish(2, &params).unwrap();
    let seen = receive_until(&second, STARTUP, |seen| {
        seen.iter().filter(|s| s.0 == 2).count() >= 3
    });
    assert!(seen.iter().all(|s| s.0 == 2 || s.0 == 3), "{seen:?}");
    let text = read_log(&log);
    assert!(text.contains("a learner subscribed after"), "{text}");
    assert!(
        text.contains("weights went back from v3 to v2"),
        "the actor did not switch to the restarted learner's weights:\n{text}"
    );

    actor.signal("-TERM");
    let status = actor
        .wait_within(SHUTDOWN)
        .expect("actor still running a minute after SIGTERM");
    let text = read_log(&log);
    assert_eq!(status.code(), Some(0), "log:\n{text}");
    let (frames, delivered, undelivered) = final_counters(&text);
    assert!(delivered >= 6, "{text}");
    assert!(undelivered >= 1, "the loss was counted:\n{text}");
    assert_eq!(frames, (delivered + undelivered) * 10, "{text}");
    assert!(
        !text.contains("ignored"),
        "no weights were rejected:\n{text}"
    );
    drop(second);
}

#[test]
fn spawned_actor_waiting_for_weights_stops_on_sigint_with_exit_code_0() {
    let run = TestRun::new("sigint", ModelKind::A3c, 2, 5);
    let mut actor = ActorChild::spawn(&run, 0, &[]);
    let log = run.log_path("actor-0");
    assert!(
        wait_until(STARTUP, || read_log(&log).contains("waiting for weights")),
        "actor never started:\n{}",
        read_log(&log)
    );
    actor.signal("-INT");
    let status = actor
        .wait_within(SHUTDOWN)
        .expect("actor still running a minute after SIGINT");
    assert_eq!(status.code(), Some(0), "log:\n{}", read_log(&log));
}
