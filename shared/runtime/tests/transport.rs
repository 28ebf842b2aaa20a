//! Tests of the iceoryx2 transport: in-process round trips of trajectories and weights,
//! history for late weights subscribers, every validation failure, isolation of runs,
//! a real second process (publishing, being signalled, being killed), and bounded
//! backpressure on a dead learner.
//!
//! Every test uses its own run id (pid + test name + counter), so tests run in parallel
//! without meeting, and drops its ports at the end, which removes the services.

#[path = "../src/bin/transport_peer/pattern.rs"]
mod pattern;

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use runtime::transport::{
    EpisodeSummary, Expectation, MAX_EPISODES_PER_MESSAGE, MessageError, Region, ServiceNames,
    Services, TRAJECTORY_MAGIC, TrajectoryHeader, TrajectoryLayout, TransportConfig,
    TransportError, TransportNode, ValueDomain, WEIGHTS_MAGIC, WeightsExpectation, WeightsHeader,
    encode_index, open_services, validate, validate_weights,
};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// Bound of every wait on another process or port: reached only when something is
/// broken, so it can be generous for a loaded machine.
const GENEROUS: Duration = Duration::from_secs(60);

/// A run id no other test (or test process) uses.
fn run_id(test: &str) -> String {
    format!(
        "test-{}-{test}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    )
}

fn open(run: &str, config: &TransportConfig) -> (TransportNode, Services) {
    let node = TransportNode::create(&format!("test-{run}")).unwrap();
    let services = open_services(&node, &ServiceNames::for_run(run).unwrap(), config).unwrap();
    (node, services)
}

fn expectation() -> Expectation {
    Expectation {
        layout_hash: pattern::PATTERN_LAYOUT_HASH,
        layout: pattern::default_layout(),
        num_actions: pattern::PATTERN_NUM_ACTIONS,
        domain: ValueDomain::ANY_FINITE,
    }
}

/// Receives one trajectory, polling for at most `timeout`.
fn receive_within(
    subscriber: &runtime::transport::TrajectorySubscriber,
    node: &TransportNode,
    timeout: Duration,
) -> Option<runtime::transport::ReceivedTrajectory> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Some(sample) = subscriber.receive().unwrap() {
            return Some(sample);
        }
        node.wait(Duration::from_millis(1));
    }
    None
}

#[test]
fn trajectory_round_trip_in_one_process() {
    let run = run_id("roundtrip");
    let (node, services) = open(&run, &TransportConfig::default());
    let subscriber = services.trajectory_subscriber(expectation()).unwrap();
    let mut publisher = services
        .trajectory_publisher(
            7,
            pattern::default_layout(),
            pattern::PATTERN_LAYOUT_HASH,
            pattern::PATTERN_NUM_ACTIONS,
        )
        .unwrap();
    assert!(
        publisher
            .wait_for_subscriber(&node, GENEROUS, None)
            .unwrap()
    );

    for message in [0u64, 1, 2] {
        let mut loan = publisher.loan(100 + message).unwrap();
        pattern::fill(loan.regions(), message);
        for episode in pattern::episodes(message) {
            loan.push_episode(episode).unwrap();
        }
        assert_eq!(loan.send().unwrap(), 1, "one subscriber should get it");

        let received = receive_within(&subscriber, &node, GENEROUS).unwrap();
        let view = received.view().unwrap();
        assert_eq!(view.actor_id(), 7);
        assert_eq!(view.sequence(), message);
        assert_eq!(view.policy_version(), 100 + message);
        assert_eq!(view.layout(), pattern::default_layout());
        assert_eq!(view.visual().len(), 21 * 16 * 1088);
        assert_eq!(view.scores().len(), 21 * 16 * 29);
        assert_eq!(view.targets().len(), 21 * 16);
        assert_eq!(view.actions().len(), 20 * 16);
        pattern::check(&view, message).unwrap();
    }
    assert_eq!(publisher.next_sequence(), 3);
    assert!(
        subscriber.receive().unwrap().is_none(),
        "nothing else queued"
    );
}

#[test]
fn unwritten_region_is_refused() {
    let run = run_id("unwritten");
    let (node, services) = open(&run, &TransportConfig::default());
    let subscriber = services.trajectory_subscriber(expectation()).unwrap();
    let mut publisher = services
        .trajectory_publisher(
            1,
            pattern::default_layout(),
            pattern::PATTERN_LAYOUT_HASH,
            pattern::PATTERN_NUM_ACTIONS,
        )
        .unwrap();
    publisher
        .wait_for_subscriber(&node, GENEROUS, None)
        .unwrap();
    let mut loan = publisher.loan(0).unwrap();
    let regions = loan.regions();
    // Write everything but the rewards.
    regions.visual.fill(0.5);
    regions.scores.fill(0.5);
    regions.targets.fill(encode_index(3));
    regions.actions.fill(encode_index(1));
    regions.dones.fill(0.0);
    regions.behaviour_log_probs.fill(-1.0);
    assert_eq!(loan.send().unwrap(), 1);
    let received = receive_within(&subscriber, &node, GENEROUS).unwrap();
    match received.view() {
        Err(MessageError::NonFinite {
            region: Region::Rewards,
            index: 0,
            ..
        }) => {}
        other => panic!("expected NaN rewards to be refused, got {other:?}"),
    }
}

#[test]
fn weights_history_reaches_a_late_subscriber() {
    let run = run_id("weights");
    let (_node, services) = open(&run, &TransportConfig::default());
    let expected = WeightsExpectation {
        layout_hash: 0xabc,
        len: 1000,
    };
    let mut publisher = services.weights_publisher(expected).unwrap();
    let first: Vec<f32> = (0..1000).map(|i| i as f32).collect();
    let second: Vec<f32> = (0..1000).map(|i| -(i as f32) * 0.5).collect();
    assert_eq!(
        publisher.publish(1, &first).unwrap(),
        0,
        "nobody subscribed yet"
    );
    assert_eq!(publisher.publish(2, &second).unwrap(), 0);

    let mut subscriber = services.weights_subscriber(expected).unwrap();
    assert!(subscriber.current().is_none());
    publisher.update_connections().unwrap();
    let latest = subscriber
        .latest()
        .unwrap()
        .expect("history delivers the latest");
    assert_eq!(latest.policy_version, 2);
    assert_eq!(latest.params, second.as_slice());
    assert!(subscriber.latest().unwrap().is_none(), "no new weights");
    assert_eq!(subscriber.current().unwrap().policy_version, 2);

    // Two publishes before the actor looks: the newest wins.
    assert_eq!(publisher.publish(3, &first).unwrap(), 1);
    assert_eq!(publisher.publish(4, &second).unwrap(), 1);
    let latest = subscriber.latest().unwrap().unwrap();
    assert_eq!(latest.policy_version, 4);
    assert_eq!(latest.params, second.as_slice());
    assert_eq!(subscriber.rejected(), 0);

    // Wrong length is refused by the publisher before anything is loaned.
    match publisher.publish(5, &first[..10]) {
        Err(TransportError::WeightsLength {
            expected: 1000,
            got: 10,
        }) => {}
        other => panic!("expected a length error, got {other:?}"),
    }
}

#[test]
fn weights_of_another_layout_are_counted_and_dropped() {
    let run = run_id("weights-bad");
    let (_node, services) = open(&run, &TransportConfig::default());
    let actor_side = WeightsExpectation {
        layout_hash: 1,
        len: 16,
    };
    let learner_side = WeightsExpectation {
        layout_hash: 2,
        len: 16,
    };
    let mut subscriber = services.weights_subscriber(actor_side).unwrap();
    let mut publisher = services.weights_publisher(learner_side).unwrap();
    assert_eq!(publisher.publish(9, &[0.25; 16]).unwrap(), 1);
    assert!(subscriber.latest().unwrap().is_none());
    assert_eq!(subscriber.rejected(), 1);
    assert_eq!(
        subscriber.last_rejection(),
        Some(&MessageError::LayoutHashMismatch {
            expected: 1,
            got: 2
        })
    );
    assert!(
        subscriber.current().is_none(),
        "bad weights never reach the actor"
    );
}

/// A small valid trajectory built in memory (no iceoryx2), for the validation cases.
fn valid_message() -> (TrajectoryHeader, Vec<f32>, Expectation) {
    let layout = TrajectoryLayout::new(3, 2, 4, 2).unwrap();
    let mut header = TrajectoryHeader::new(&layout, 0x77, 0, 5);
    header
        .push_episode(EpisodeSummary {
            success: 1,
            actions: 6,
            shortest: 4,
            target: 52,
            scene_index: 3,
        })
        .unwrap();
    let mut payload = vec![0.0; layout.total_len()];
    let regions = layout.split_mut(&mut payload).unwrap();
    regions.visual.fill(0.1);
    regions.scores.fill(0.9);
    regions.targets.fill(encode_index(52));
    regions.actions.fill(encode_index(4));
    regions.rewards.fill(-0.01);
    regions.dones[1] = 1.0;
    regions.behaviour_log_probs.fill(0.0);
    let expected = Expectation {
        layout_hash: 0x77,
        layout,
        num_actions: 5,
        domain: ValueDomain::navigation(5),
    };
    (header, payload, expected)
}

/// Applies `corrupt` to a valid message and checks the error validation returns.
fn check(
    case: &str,
    corrupt: impl FnOnce(&mut TrajectoryHeader, &mut Vec<f32>, &TrajectoryLayout),
    expected_error: MessageError,
) {
    let (mut header, mut payload, expected) = valid_message();
    let layout = expected.layout;
    corrupt(&mut header, &mut payload, &layout);
    match validate(&header, &payload, &expected) {
        Err(error) => assert_eq!(error, expected_error, "case {case}"),
        Ok(_) => panic!("case {case}: corrupt message was accepted"),
    }
    assert!(!expected_error.to_string().is_empty());
}

#[test]
fn every_validation_failure_is_named() {
    let (header, payload, expected) = valid_message();
    let view = validate(&header, &payload, &expected).expect("the base message is valid");
    assert_eq!(view.episodes().len(), 1);
    assert_eq!(view.dones().filter(|&d| d).count(), 1);

    check(
        "wrong magic",
        |h, _, _| h.magic = WEIGHTS_MAGIC,
        MessageError::WrongMagic {
            expected: TRAJECTORY_MAGIC,
            got: WEIGHTS_MAGIC,
        },
    );
    check(
        "wrong version",
        |h, _, _| h.version = 99,
        MessageError::WrongVersion {
            expected: 1,
            got: 99,
        },
    );
    check(
        "wrong layout hash",
        |h, _, _| h.layout_hash = 0x78,
        MessageError::LayoutHashMismatch {
            expected: 0x77,
            got: 0x78,
        },
    );
    check(
        "other env count",
        |h, _, _| h.envs = 3,
        MessageError::DimensionMismatch {
            field: "envs",
            expected: 2,
            got: 3,
        },
    );
    check(
        "other action count",
        |h, _, _| h.num_actions = 4,
        MessageError::DimensionMismatch {
            field: "num_actions",
            expected: 5,
            got: 4,
        },
    );
    check(
        "truncated payload",
        |_, p, _| p.truncate(p.len() - 1),
        MessageError::PayloadLength {
            expected: 4 * 2 * (4 + 2 + 1) + 4 * 3 * 2,
            got: 4 * 2 * (4 + 2 + 1) + 4 * 3 * 2 - 1,
        },
    );
}

// NaN values make `MessageError: PartialEq` fail on equal errors; these cases are
// checked by pattern instead.
#[test]
fn non_finite_values_are_refused_by_region() {
    for (region, value) in [
        (Region::Rewards, f32::NAN),
        (Region::Visual, f32::INFINITY),
        (Region::Scores, f32::NEG_INFINITY),
        (Region::BehaviourLogProbs, f32::NAN),
    ] {
        let (header, mut payload, expected) = valid_message();
        payload[expected.layout.range(region).start + 1] = value;
        match validate(&header, &payload, &expected) {
            Err(MessageError::NonFinite {
                region: got,
                index: 1,
                value: got_value,
            }) => {
                assert_eq!(got, region);
                assert_eq!(got_value.to_bits(), value.to_bits());
            }
            other => panic!("{region}: expected NonFinite, got {other:?}"),
        }
    }
}

#[test]
fn finite_values_outside_the_tasks_domain_are_refused_by_region() {
    let floor = ValueDomain::navigation(5).min_log_prob;
    for (region, value) in [
        (Region::Rewards, 1e6),
        (Region::Rewards, 0.0),
        (Region::Rewards, 9.99),
        (Region::Visual, 1.5),
        (Region::Visual, -1.01),
        (Region::Scores, 2.0),
        (Region::Scores, -7.0),
        (Region::BehaviourLogProbs, floor - 1.0),
        (Region::BehaviourLogProbs, -1e4),
    ] {
        let (header, mut payload, expected) = valid_message();
        payload[expected.layout.range(region).start + 1] = value;
        match validate(&header, &payload, &expected) {
            Err(MessageError::OutOfDomain {
                region: got,
                index: 1,
                value: got_value,
                ..
            }) => {
                assert_eq!(got, region);
                assert_eq!(got_value, value);
            }
            other => panic!("{region} = {value}: expected OutOfDomain, got {other:?}"),
        }
        // Transport-level receivers that only ask for finiteness let it through.
        let any = Expectation {
            domain: ValueDomain::ANY_FINITE,
            ..expected
        };
        assert!(
            validate(&header, &payload, &any).is_ok(),
            "{region} = {value}"
        );
    }
    // The edges of the domain are inside it.
    let (header, mut payload, expected) = valid_message();
    let l = expected.layout;
    payload[l.range(Region::Rewards).start] = sim::env::SUCCESS_REWARD;
    payload[l.range(Region::Visual).start] = -1.0;
    payload[l.range(Region::Scores).start] = 1.0;
    payload[l.range(Region::BehaviourLogProbs).start] = floor;
    assert!(validate(&header, &payload, &expected).is_ok());
}

#[test]
fn out_of_range_values_are_refused() {
    check(
        "action out of range",
        |_, p, l| p[l.range(Region::Actions).start + 3] = encode_index(5),
        MessageError::ActionOutOfRange {
            index: 3,
            action: 5,
            num_actions: 5,
        },
    );
    check(
        "target out of range",
        |_, p, l| p[l.range(Region::Targets).start] = encode_index(53),
        MessageError::TargetOutOfRange {
            index: 0,
            target: 53,
        },
    );
    check(
        "bad done",
        |_, p, l| p[l.range(Region::Dones).start + 4] = 0.5,
        MessageError::BadDone {
            index: 4,
            value: 0.5,
        },
    );
    check(
        "positive log-prob",
        |_, p, l| p[l.range(Region::BehaviourLogProbs).start + 5] = 0.25,
        MessageError::PositiveLogProb {
            index: 5,
            value: 0.25,
        },
    );
    check(
        "too many episodes",
        |h, _, _| h.episode_count = 7,
        MessageError::TooManyEpisodes { count: 7, max: 6 },
    );
    check(
        "episode count beyond the table",
        |h, _, _| h.episode_count = u32::MAX,
        MessageError::TooManyEpisodes {
            count: u32::MAX as usize,
            max: 6,
        },
    );
    check(
        "episode success flag",
        |h, _, _| h.episodes[0].success = 2,
        MessageError::BadEpisode {
            index: 0,
            field: "success",
            value: 2,
            reason: "must be 0 or 1",
        },
    );
    check(
        "successful episode shorter than the shortest path",
        |h, _, _| h.episodes[0].actions = 3,
        MessageError::BadEpisode {
            index: 0,
            field: "shortest",
            value: 4,
            reason: "a successful episode cannot be shorter than the shortest path",
        },
    );
    check(
        "episode longer than any step limit",
        |h, _, _| h.episodes[0].actions = 201,
        MessageError::BadEpisode {
            index: 0,
            field: "actions",
            value: 201,
            reason: "must be in 1..=longest step limit",
        },
    );
    check(
        "episode target",
        |h, _, _| h.episodes[0].target = 60,
        MessageError::BadEpisode {
            index: 0,
            field: "target",
            value: 60,
            reason: "must be below 53",
        },
    );
}

#[test]
fn weights_validation() {
    let expected = WeightsExpectation {
        layout_hash: 5,
        len: 4,
    };
    let header = WeightsHeader::new(5, 12, 4);
    let params = [0.5, -1.0, 2.0, 0.0];
    let view = validate_weights(&header, &params, &expected).unwrap();
    assert_eq!(view.policy_version, 12);
    assert_eq!(view.params, &params);

    let wrong_magic = WeightsHeader {
        magic: TRAJECTORY_MAGIC,
        ..header
    };
    assert_eq!(
        validate_weights(&wrong_magic, &params, &expected).unwrap_err(),
        MessageError::WrongMagic {
            expected: WEIGHTS_MAGIC,
            got: TRAJECTORY_MAGIC
        }
    );
    let long_header = WeightsHeader { len: 5, ..header };
    assert_eq!(
        validate_weights(&long_header, &params, &expected).unwrap_err(),
        MessageError::DimensionMismatch {
            field: "len",
            expected: 4,
            got: 5
        }
    );
    assert_eq!(
        validate_weights(&header, &params[..3], &expected).unwrap_err(),
        MessageError::PayloadLength {
            expected: 4,
            got: 3
        }
    );
    let mut bad = params;
    bad[2] = f32::INFINITY;
    assert!(matches!(
        validate_weights(&header, &bad, &expected),
        Err(MessageError::NonFinite {
            region: Region::Weights,
            index: 2,
            ..
        })
    ));
}

#[test]
fn layout_bounds_and_offsets() {
    let layout = pattern::default_layout();
    // (T+1)·E·(V + C + 1) + 4·T·E
    assert_eq!(layout.total_len(), 21 * 16 * (1088 + 29 + 1) + 4 * 20 * 16);
    assert_eq!(layout.range(Region::Visual), 0..21 * 16 * 1088);
    assert_eq!(
        layout.range(Region::BehaviourLogProbs).end,
        layout.total_len()
    );
    assert!(matches!(
        TrajectoryLayout::new(0, 16, 1088, 29),
        Err(MessageError::DimensionOutOfBounds { field: "steps", .. })
    ));
    assert!(matches!(
        TrajectoryLayout::new(64, 17, 1088, 29),
        Err(MessageError::DimensionOutOfBounds {
            field: "steps * envs",
            got: 1088,
            max: 1024
        })
    ));
    let mut header = TrajectoryHeader::new(&layout, 1, 0, 5);
    for _ in 0..MAX_EPISODES_PER_MESSAGE {
        header.push_episode(EpisodeSummary::default()).unwrap();
    }
    assert!(matches!(
        header.push_episode(EpisodeSummary::default()),
        Err(MessageError::TooManyEpisodes { .. })
    ));
}

#[test]
fn run_ids_are_checked() {
    let names = ServiceNames::for_run("exp_1.a-b").unwrap();
    assert_eq!(names.trajectories, "priornav/exp_1.a-b/trajectories");
    assert_eq!(names.weights, "priornav/exp_1.a-b/weights");
    for bad in ["", "a/b", "run id", "ü", &"x".repeat(65)] {
        assert!(
            matches!(
                ServiceNames::for_run(bad),
                Err(TransportError::InvalidRunId { .. })
            ),
            "{bad:?} should be refused"
        );
    }
}

#[test]
fn bad_config_is_refused() {
    let run = run_id("badconfig");
    let node = TransportNode::create("test-badconfig").unwrap();
    let config = TransportConfig {
        max_actors: 0,
        ..TransportConfig::default()
    };
    let error = open_services(&node, &ServiceNames::for_run(&run).unwrap(), &config).unwrap_err();
    assert!(matches!(
        error,
        TransportError::InvalidConfig {
            field: "max_actors",
            ..
        }
    ));
}

#[test]
fn memory_budgets_follow_the_config() {
    let config = TransportConfig::default();
    // 8 actors + 2 spare subscribers, (buffer 1 + borrowed 1) each, + history + loan.
    let per_float = 22 * 4;
    let bytes = config.weights_memory_bytes(600_000);
    assert!(bytes >= 600_000 * per_float && bytes < 600_000 * per_float + 4096);
    // 3 subscriber slots × (2 + 2) + 1 loan = 13 trajectories of ~1.5 MB.
    let layout = pattern::default_layout();
    let trajectory = config.trajectory_memory_bytes(&layout);
    assert_eq!(
        trajectory,
        13 * (size_of::<TrajectoryHeader>() + layout.total_len() * 4)
    );
}

#[test]
fn ports_are_send() {
    fn assert_send<T: Send>() {}
    assert_send::<runtime::transport::TrajectoryPublisher>();
    assert_send::<runtime::transport::TrajectorySubscriber>();
    assert_send::<runtime::transport::WeightsPublisher>();
    assert_send::<runtime::transport::WeightsSubscriber>();
}

#[test]
fn different_runs_do_not_meet() {
    let run_a = run_id("isolation-a");
    let run_b = run_id("isolation-b");
    let (node, services_a) = open(&run_a, &TransportConfig::default());
    let services_b = open_services(
        &node,
        &ServiceNames::for_run(&run_b).unwrap(),
        &TransportConfig::default(),
    )
    .unwrap();
    let subscriber_a = services_a.trajectory_subscriber(expectation()).unwrap();
    let subscriber_b = services_b.trajectory_subscriber(expectation()).unwrap();
    let mut weights_b = services_b
        .weights_subscriber(WeightsExpectation {
            layout_hash: 1,
            len: 8,
        })
        .unwrap();
    let mut publisher_a = services_a
        .trajectory_publisher(
            0,
            pattern::default_layout(),
            pattern::PATTERN_LAYOUT_HASH,
            pattern::PATTERN_NUM_ACTIONS,
        )
        .unwrap();
    let mut weights_a = services_a
        .weights_publisher(WeightsExpectation {
            layout_hash: 1,
            len: 8,
        })
        .unwrap();

    let mut loan = publisher_a.loan(0).unwrap();
    pattern::fill(loan.regions(), 0);
    assert_eq!(loan.send().unwrap(), 1, "only run A's learner");
    assert_eq!(
        weights_a.publish(1, &[1.0; 8]).unwrap(),
        0,
        "run A has no actor"
    );

    assert!(receive_within(&subscriber_a, &node, GENEROUS).is_some());
    assert!(subscriber_b.receive().unwrap().is_none());
    assert!(weights_b.latest().unwrap().is_none());
    assert_eq!(services_b.trajectory_publisher_count(), 0);
}

/// A child process killed (SIGKILL) and reaped when the guard drops, even when the
/// test fails.
struct Peer {
    child: Child,
    stdout: BufReader<ChildStdout>,
}

impl Peer {
    fn spawn(args: &[&str]) -> Peer {
        let mut child = Command::new(env!("CARGO_BIN_EXE_transport_peer"))
            .args(args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn transport_peer");
        let stdout = BufReader::new(child.stdout.take().unwrap());
        Peer { child, stdout }
    }

    /// Reads the peer's stdout until a line equals `line`.
    fn expect_line(&mut self, line: &str) {
        let mut text = String::new();
        loop {
            text.clear();
            let read = self.stdout.read_line(&mut text).unwrap();
            assert!(read > 0, "peer closed stdout before printing {line:?}");
            if text.trim_end() == line {
                return;
            }
        }
    }

    fn signal(&self, name: &str) {
        let status = Command::new("kill")
            .args([&format!("-{name}"), &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success(), "kill -{name} failed");
    }

    /// Waits for the peer to exit by itself; panics after `timeout`.
    fn wait_exit(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(
                start.elapsed() < timeout,
                "peer did not exit within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn trajectories_cross_a_process_boundary() {
    const COUNT: u64 = 12;
    let run = run_id("xproc");
    let (node, services) = open(&run, &TransportConfig::default());
    let subscriber = services.trajectory_subscriber(expectation()).unwrap();
    let mut peer = Peer::spawn(&["publish", &run, &COUNT.to_string(), "4"]);

    let mut seen = Vec::new();
    while (seen.len() as u64) < COUNT {
        let received =
            receive_within(&subscriber, &node, GENEROUS).expect("the peer's next trajectory");
        let view = received.view().expect("a valid trajectory");
        assert_eq!(view.actor_id(), 4);
        let message = view.policy_version();
        pattern::check(&view, message).unwrap();
        seen.push(message);
    }
    assert_eq!(seen, (0..COUNT).collect::<Vec<_>>(), "all N, in order");
    peer.expect_line(&format!("sent {COUNT}"));
    peer.signal("TERM");
    let status = peer.wait_exit(GENEROUS);
    assert!(status.success(), "peer exit after SIGTERM: {status:?}");
}

#[test]
fn sigint_and_sigterm_stop_a_peer_cleanly() {
    for signal in ["INT", "TERM"] {
        let run = run_id(&format!("signal-{signal}"));
        let mut peer = Peer::spawn(&["publish", &run, "0", "1"]);
        peer.expect_line("ready");
        peer.signal(signal);
        let status = peer.wait_exit(GENEROUS);
        assert!(status.success(), "SIG{signal}: {status:?}");
        peer.expect_line("clean shutdown");
    }
}

#[test]
fn a_dead_learner_never_blocks_an_actor_forever() {
    let run = run_id("dead");
    // What each send did is told by its recipients, never by how long it took: the
    // peer never receives again after its first message, so a send that had to wait
    // for room could only end by giving up, and report 0 recipients. The only times
    // measured are lower bounds (a send that gave up waited at least the timeout) and
    // the generous bound on a send ever returning.
    let send_timeout = Duration::from_secs(2);
    let config = TransportConfig {
        send_timeout,
        ..TransportConfig::default()
    };
    let mut peer = Peer::spawn(&["idle-subscriber", &run]);
    peer.expect_line("ready");
    let (node, services) = open(&run, &config);
    let mut publisher = services
        .trajectory_publisher(
            2,
            pattern::default_layout(),
            pattern::PATTERN_LAYOUT_HASH,
            pattern::PATTERN_NUM_ACTIONS,
        )
        .unwrap();
    assert!(
        publisher
            .wait_for_subscriber(&node, GENEROUS, None)
            .unwrap()
    );
    // The peer connects its side of the queue by receiving one message (a subscriber
    // that never received is not connected, and a full queue to it is dropped at once).
    let mut loan = publisher.loan(0).unwrap();
    pattern::fill(loan.regions(), 0);
    assert_eq!(loan.send().unwrap(), 1);
    peer.expect_line("received 1");

    let mut send = |message| {
        let mut loan = publisher.loan(message).unwrap();
        pattern::fill(loan.regions(), message);
        let start = Instant::now();
        let recipients = loan.send().unwrap();
        (recipients, start.elapsed())
    };
    // The stuck learner's queue takes `trajectory_buffer` messages: each reaches it,
    // so none waited for room (a send that waits here can only give up).
    for message in 1..=config.trajectory_buffer as u64 {
        let (recipients, _) = send(message);
        assert_eq!(
            recipients, 1,
            "message {message} found no room in the queue"
        );
    }
    // ...then a send waits for the bounded backpressure timeout and gives up.
    let (recipients, elapsed) = send(10);
    assert_eq!(recipients, 0);
    assert!(
        elapsed >= send_timeout && elapsed < GENEROUS,
        "bounded wait took {elapsed:?}"
    );

    // SIGKILL: no cleanup of its own; its full queue stays registered until somebody
    // cleans dead nodes (any process creating a node does, so this may be quick).
    peer.child.kill().unwrap();
    peer.child.wait().unwrap();
    let (recipients, elapsed) = send(11);
    assert_eq!(recipients, 0);
    assert!(
        elapsed < GENEROUS,
        "send to a dead learner took {elapsed:?}"
    );

    // Dead-node cleanup removes the port: no queue is left to wait on, and a send
    // returns reaching nobody.
    node.cleanup_dead_nodes(GENEROUS);
    assert_eq!(services.trajectory_subscriber_count(), 0);
    let (recipients, elapsed) = send(12);
    assert_eq!(recipients, 0);
    assert!(elapsed < GENEROUS, "send to nobody took {elapsed:?}");
}

/// Sends one pattern message from `publisher`; returns the recipient count.
fn send_pattern(publisher: &mut runtime::transport::TrajectoryPublisher) -> usize {
    let message = publisher.next_sequence();
    let mut loan = publisher.loan(0).unwrap();
    pattern::fill(loan.regions(), message);
    loan.send().unwrap()
}

/// The learner's way of reading (serve.rs): work off a round, then take the next one.
/// Here the flooding actor refills its queue after every message the learner reads, as
/// the actors of a learner-bound run do; the quiet actor's one message must still come
/// through at once, whichever of the two connected first. (A plain `receive()` loop
/// serves the first connection with data, so in one of the two orders the quiet
/// actor's message would wait forever.)
#[test]
fn a_round_serves_every_actor_while_another_keeps_its_queue_full() {
    let config = TransportConfig::default();
    for flooder_first in [true, false] {
        let run = run_id("fair");
        let (node, services) = open(&run, &config);
        let subscriber = services.trajectory_subscriber(expectation()).unwrap();
        let publisher = |actor_id| {
            services
                .trajectory_publisher(
                    actor_id,
                    pattern::default_layout(),
                    pattern::PATTERN_LAYOUT_HASH,
                    pattern::PATTERN_NUM_ACTIONS,
                )
                .unwrap()
        };
        let (mut flooder, mut quiet) = if flooder_first {
            let flooder = publisher(1);
            (flooder, publisher(2))
        } else {
            let quiet = publisher(2);
            (publisher(1), quiet)
        };
        // A subscriber counts as connected once it has called receive.
        assert!(subscriber.receive().unwrap().is_none());
        for port in [&flooder, &quiet] {
            assert!(port.wait_for_subscriber(&node, GENEROUS, None).unwrap());
        }
        for _ in 0..config.trajectory_buffer {
            assert_eq!(send_pattern(&mut flooder), 1);
        }
        assert_eq!(send_pattern(&mut quiet), 1);

        let mut pending = std::collections::VecDeque::new();
        let mut order = Vec::new();
        while order.len() < 3 * config.trajectory_buffer && !order.contains(&2) {
            if pending.is_empty() {
                subscriber.receive_round(&mut pending).unwrap();
            }
            let received = pending.pop_front().expect("queued messages");
            let view = received.view().unwrap();
            order.push(view.actor_id());
            drop(received);
            // The flooder's queue has room again: it fills it.
            assert_eq!(send_pattern(&mut flooder), 1);
        }
        assert!(
            order
                .iter()
                .position(|&actor| actor == 2)
                .is_some_and(|at| at < 2),
            "the quiet actor waited behind the flooder (flooder first: {flooder_first}): {order:?}"
        );
    }
}

/// A round holds at most `trajectory_borrowed` samples per actor and orders them by
/// turns: every actor's first message, then every actor's second.
#[test]
fn a_round_takes_turns_and_keeps_each_actors_order() {
    let config = TransportConfig::default();
    let run = run_id("turns");
    let (node, services) = open(&run, &config);
    let subscriber = services.trajectory_subscriber(expectation()).unwrap();
    let mut publishers: Vec<_> = (0..3)
        .map(|actor_id| {
            services
                .trajectory_publisher(
                    actor_id,
                    pattern::default_layout(),
                    pattern::PATTERN_LAYOUT_HASH,
                    pattern::PATTERN_NUM_ACTIONS,
                )
                .unwrap()
        })
        .collect();
    assert!(subscriber.receive().unwrap().is_none());
    for publisher in &mut publishers {
        assert!(
            publisher
                .wait_for_subscriber(&node, GENEROUS, None)
                .unwrap()
        );
        for _ in 0..config.trajectory_buffer {
            assert_eq!(send_pattern(publisher), 1);
        }
    }
    let mut round = std::collections::VecDeque::new();
    let taken = subscriber.receive_round(&mut round).unwrap();
    assert_eq!(
        taken,
        3 * config.trajectory_buffer.min(config.trajectory_borrowed)
    );
    let order: Vec<(u32, u64)> = round
        .iter()
        .map(|received| {
            let view = received.view().unwrap();
            (view.actor_id(), view.sequence())
        })
        .collect();
    let (first_turn, second_turn) = order.split_at(3);
    let mut first_actors: Vec<u32> = first_turn.iter().map(|(actor, _)| *actor).collect();
    first_actors.sort();
    assert_eq!(first_actors, [0, 1, 2], "{order:?}");
    assert!(
        first_turn.iter().all(|(_, sequence)| *sequence == 0),
        "{order:?}"
    );
    assert!(
        second_turn.iter().all(|(_, sequence)| *sequence == 1),
        "{order:?}"
    );
    // Each actor's queue has room again; its next message waits until the learner has
    // worked off the round (released what it holds).
    for publisher in &mut publishers {
        assert_eq!(send_pattern(publisher), 1);
    }
    assert_eq!(subscriber.receive_round(&mut round).unwrap(), 0);
    round.clear();
    assert_eq!(subscriber.receive_round(&mut round).unwrap(), 3);
    assert!(
        round
            .iter()
            .all(|received| received.view().unwrap().sequence() == 2)
    );
}
