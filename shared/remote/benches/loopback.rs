//! Remote vs local transport: what one trajectory (default size T = 20, E = 16,
//! V = 1088, C = 29, 1.5 MB) and one weights broadcast (the compact GCN's 0.26M
//! parameters, the paper preset's 3.54M) cost through a Zenoh session over loopback
//! TCP (`remote`), next to the zero-copy iceoryx2 path, measured in the same run and
//! printed as ratios.
//!
//! Both paths do the whole work of one message end to end, in one process: the sender
//! writes the rollout into its message (iceoryx2: the loaned sample; Zenoh: the
//! link's buffer, then encodes and puts it), the receiver takes it and validates every
//! value (Zenoh: after decoding). A weights round is a broadcast and the receiver
//! holding the new version.
//!
//! Run: `cargo bench -p remote --bench loopback` (medians of many rounds; compare the
//! ratios rather than absolute times across runs).

use std::hint::black_box;
use std::time::{Duration, Instant};

use remote::{Credentials, LearnerGateway, ListenerFiles, RemoteSession};
use runtime::transport::actor_link::ActorMessages;
use runtime::transport::{
    Expectation, ServiceNames, TrajectoryLayout, TransportConfig, TransportNode, ValueDomain,
    WeightsExpectation, encode_index, open_services,
};

const LAYOUT_HASH: u64 = 0xbe7c_4000;
const NUM_ACTIONS: u32 = 5;
const ACTOR_ID: u32 = 3;

/// A plausible rollout buffer of `layout` (every region valid).
fn source_payload(layout: &TrajectoryLayout) -> Vec<f32> {
    let mut payload = vec![0.0; layout.total_len()];
    let regions = layout
        .split_mut(&mut payload)
        .expect("sized from the layout");
    for (i, v) in regions.visual.iter_mut().enumerate() {
        *v = (i % 97) as f32 / 97.0;
    }
    for (i, v) in regions.scores.iter_mut().enumerate() {
        *v = (i % 89) as f32 / 89.0;
    }
    for (i, v) in regions.targets.iter_mut().enumerate() {
        *v = encode_index((i % 53) as u32);
    }
    for (i, v) in regions.actions.iter_mut().enumerate() {
        *v = encode_index(i as u32 % NUM_ACTIONS);
    }
    regions.rewards.fill(-0.01);
    regions.dones.fill(0.0);
    regions.behaviour_log_probs.fill(-1.6);
    payload
}

/// Copies `source` region by region into a message's regions.
fn write_rollout(
    out: runtime::transport::TrajectoryRegionsMut<'_>,
    layout: &TrajectoryLayout,
    source: &[f32],
) {
    use runtime::transport::Region;
    let targets = [
        (out.visual, Region::Visual),
        (out.scores, Region::Scores),
        (out.targets, Region::Targets),
        (out.actions, Region::Actions),
        (out.rewards, Region::Rewards),
        (out.dones, Region::Dones),
        (out.behaviour_log_probs, Region::BehaviourLogProbs),
    ];
    for (dst, region) in targets {
        dst.copy_from_slice(&source[layout.range(region)]);
    }
}

/// Runs `round` `warmup + rounds` times, returns the median of the timed rounds.
fn time_rounds(warmup: usize, rounds: usize, mut round: impl FnMut()) -> Duration {
    for _ in 0..warmup {
        round();
    }
    let mut samples: Vec<Duration> = (0..rounds)
        .map(|_| {
            let start = Instant::now();
            round();
            start.elapsed()
        })
        .collect();
    samples.sort();
    samples[samples.len() / 2]
}

/// Spins until `ready` holds (bounded: a broken path fails the bench, never hangs it).
fn spin_until(what: &str, mut ready: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ready() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::hint::spin_loop();
    }
}

struct Row {
    case: String,
    bytes: f64,
    local: Duration,
    remote: Duration,
}

fn main() {
    let run = format!("loopback-bench-{}", std::process::id());
    let dir = std::env::temp_dir().join(&run);
    std::fs::create_dir_all(&dir).expect("bench directory");
    let credentials_file = dir.join("remote-credentials");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .expect("a free port")
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");

    let layout = TrajectoryLayout::new(20, 16, 1088, 29).expect("default layout");
    let expectation = Expectation {
        layout_hash: LAYOUT_HASH,
        layout,
        num_actions: NUM_ACTIONS,
        domain: ValueDomain::ANY_FINITE,
    };
    let source = source_payload(&layout);
    let mut rows = Vec::new();

    // Local: iceoryx2.
    let node = TransportNode::create("loopback-bench").expect("node");
    let services = open_services(
        &node,
        &ServiceNames::for_run(&run).expect("run id"),
        &TransportConfig::default(),
    )
    .expect("services");
    let subscriber = services.trajectory_subscriber(expectation).expect("sub");
    let mut publisher = services
        .trajectory_publisher(ACTOR_ID, layout, LAYOUT_HASH, NUM_ACTIONS)
        .expect("pub");
    publisher
        .wait_for_subscriber(&node, Duration::from_secs(5), None)
        .expect("handshake");
    let local_trajectory = time_rounds(20, 200, || {
        let mut loan = publisher.loan(1).expect("loan");
        write_rollout(loan.regions(), &layout, &source);
        assert_eq!(loan.send().expect("send"), 1);
        let received = subscriber.receive().expect("receive").expect("a sample");
        black_box(received.view().expect("valid").rewards()[0]);
    });

    // Remote: a gateway and a link in this process, over loopback TCP.
    let files = ListenerFiles {
        credentials: credentials_file.clone(),
        dictionary: dir.join("remote-dictionary"),
        tls_authority: dir.join("remote-tls-authority.pem"),
    };
    let mut gateway =
        LearnerGateway::listen(&endpoint, &run, &files, "{}", layout.total_len()).expect("listen");
    let credentials = Credentials::read(&credentials_file).expect("credentials");
    let sizes = [("compact GCN", 262_533usize), ("paper GCN", 3_540_997)];
    let mut remote_trajectory = Duration::ZERO;
    let mut weights_rows = Vec::new();
    for (name, len) in sizes {
        let weights = WeightsExpectation {
            layout_hash: LAYOUT_HASH,
            len,
        };
        let session = RemoteSession::connect(&endpoint, &credentials).expect("connect");
        let mut link = session
            .into_link(
                &run,
                &ActorMessages {
                    actor_id: ACTOR_ID,
                    layout,
                    layout_hash: LAYOUT_HASH,
                    num_actions: NUM_ACTIONS,
                    weights,
                    sends_gradients: false,
                },
            )
            .expect("link");
        spin_until("the learner's subscriber", || {
            link.trajectories.learner_present()
        });
        if remote_trajectory == Duration::ZERO {
            remote_trajectory = time_rounds(20, 200, || {
                let mut loan = link.trajectories.loan(1);
                write_rollout(loan.regions(), &layout, &source);
                assert_eq!(loan.send().expect("send"), 1);
                let mut got = None;
                spin_until("a trajectory", || {
                    gateway
                        .receive(1, |message| got = Some(message), |error| panic!("{error}"))
                        .expect("receive");
                    got.is_some()
                });
                let message = got.expect("received");
                black_box(message.view(&expectation).expect("valid").rewards()[0]);
            });
        }

        // Weights: local broadcast and remote broadcast of the same parameters.
        let params: Vec<f32> = (0..len).map(|i| (i % 1000) as f32 * 1e-3).collect();
        let mut local_publisher = services.weights_publisher(weights).expect("pub");
        let mut local_subscriber = services.weights_subscriber(weights).expect("sub");
        let mut version = 0u64;
        let rounds = if len > 1_000_000 { 15 } else { 40 };
        let local = time_rounds(3, rounds, || {
            version += 1;
            assert_eq!(
                local_publisher.publish(version, &params).expect("publish"),
                1
            );
            let latest = local_subscriber.latest().expect("latest").expect("weights");
            assert_eq!(latest.policy_version, version);
        });
        drop(local_subscriber);
        drop(local_publisher);
        let remote = time_rounds(3, rounds, || {
            version += 1;
            gateway
                .broadcast_weights(LAYOUT_HASH, version, &params)
                .expect("broadcast");
            let mut held = 0;
            spin_until("the weights", || {
                if let Some(view) = link.weights.latest().expect("latest") {
                    held = view.policy_version;
                }
                held == version
            });
        });
        weights_rows.push(Row {
            case: format!("weights, {name} ({:.2}M floats)", len as f64 / 1e6),
            bytes: len as f64 * 4.0,
            local,
            remote,
        });
        link.close();
    }
    rows.push(Row {
        case: "trajectory T=20 E=16 V=1088 C=29".to_string(),
        bytes: layout.total_len() as f64 * 4.0,
        local: local_trajectory,
        remote: remote_trajectory,
    });
    rows.extend(weights_rows);
    gateway.close();
    let _ = std::fs::remove_dir_all(&dir);

    println!();
    println!(
        "remote (Zenoh, loopback TCP) vs local (iceoryx2) transport, median per message, same run"
    );
    println!(
        "{:<42} {:>8} {:>12} {:>12} {:>8} {:>11}",
        "message", "MB", "iceoryx2 µs", "Zenoh µs", "ratio", "Zenoh MB/s"
    );
    for row in &rows {
        println!(
            "{:<42} {:>8.2} {:>12.1} {:>12.1} {:>7.1}x {:>11.0}",
            row.case,
            row.bytes / 1e6,
            row.local.as_secs_f64() * 1e6,
            row.remote.as_secs_f64() * 1e6,
            row.remote.as_secs_f64() / row.local.as_secs_f64(),
            row.bytes / 1e6 / row.remote.as_secs_f64(),
        );
    }
}
