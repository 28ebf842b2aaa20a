//! Transport benchmark: what one trajectory (default size T = 20, E = 16, V = 1088,
//! C = 29, 1.5 MB) and one weights broadcast (0.6M and 6M floats) cost through the
//! zero-copy iceoryx2 transport, next to the same payload serialized with bincode over a
//! Unix domain socket, measured in the same run and printed as ratios.
//!
//! Both paths do the same work end to end: the sender gets the data from its own buffer
//! into the channel (iceoryx2: copy into the loaned sample; socket: bincode-encode into
//! the stream), the receiver validates every value (iceoryx2: in place; socket: after
//! decoding into fresh vectors). The socket receiver runs on a second thread and
//! acknowledges each message with one byte, so a round counts delivery, not queueing.
//!
//! Run: `cargo bench -p runtime --bench transport` (medians of many rounds; the machine
//! is shared, so compare the ratios rather than absolute times across runs).
//! This file is the only place that uses bincode for transport.

use std::hint::black_box;
use std::io::{BufReader, BufWriter, Read, Write};
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

use runtime::transport::{
    Expectation, Region, ServiceNames, TrajectoryHeader, TrajectoryLayout, TransportConfig,
    TransportNode, ValueDomain, WeightsExpectation, WeightsHeader, encode_index, open_services,
    validate, validate_weights,
};
use serde::{Deserialize, Serialize};

const LAYOUT_HASH: u64 = 0xbe7c_4000;
const NUM_ACTIONS: u32 = 5;

/// What the socket path sends for a trajectory: the header's scalar fields and the
/// payload as one vector in the same region layout.
#[derive(Serialize, Deserialize)]
struct WireTrajectory {
    magic: u64,
    version: u32,
    layout_hash: u64,
    actor_id: u32,
    sequence: u64,
    policy_version: u64,
    steps: u32,
    envs: u32,
    visual_len: u32,
    scores_len: u32,
    num_actions: u32,
    payload: Vec<f32>,
}

/// What the socket path sends for weights.
#[derive(Serialize, Deserialize)]
struct WireWeights {
    header: (u64, u32, u64, u64, u64),
    params: Vec<f32>,
}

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

fn median(mut samples: Vec<Duration>) -> Duration {
    samples.sort();
    samples[samples.len() / 2]
}

/// Runs `round` `warmup + rounds` times, returns the median of the timed rounds.
fn time_rounds(warmup: usize, rounds: usize, mut round: impl FnMut()) -> Duration {
    for _ in 0..warmup {
        round();
    }
    let samples = (0..rounds)
        .map(|_| {
            let start = Instant::now();
            round();
            start.elapsed()
        })
        .collect();
    median(samples)
}

fn bincode_config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// A socket pair whose far end runs `serve` for every message on a second thread
/// and acknowledges each with one byte.
fn socket_server<T: serde::de::DeserializeOwned + 'static>(
    mut check: impl FnMut(T) + Send + 'static,
) -> (
    BufWriter<UnixStream>,
    UnixStream,
    std::thread::JoinHandle<()>,
) {
    let (near, far) = UnixStream::pair().expect("socket pair");
    let ack = near.try_clone().expect("clone socket");
    let server = std::thread::spawn(move || {
        let mut ack_writer = far.try_clone().expect("clone socket");
        let mut reader = BufReader::with_capacity(1 << 20, far);
        while let Ok(message) =
            bincode::serde::decode_from_std_read::<T, _, _>(&mut reader, bincode_config())
        {
            check(message);
            if ack_writer.write_all(&[1]).is_err() {
                break;
            }
        }
    });
    (BufWriter::with_capacity(1 << 20, near), ack, server)
}

fn wait_ack(ack: &mut UnixStream) {
    let mut byte = [0u8; 1];
    ack.read_exact(&mut byte).expect("ack");
}

struct Row {
    case: String,
    zero_copy: Duration,
    socket: Duration,
}

fn main() {
    let run = format!("bench-{}", std::process::id());
    let node = TransportNode::create("transport-bench").expect("node");
    let services = open_services(
        &node,
        &ServiceNames::for_run(&run).expect("run id"),
        &TransportConfig::default(),
    )
    .expect("services");
    let mut rows = Vec::new();

    // Trajectory, default size.
    let layout = TrajectoryLayout::new(20, 16, 1088, 29).expect("default layout");
    let expectation = Expectation {
        layout_hash: LAYOUT_HASH,
        layout,
        num_actions: NUM_ACTIONS,
        domain: ValueDomain::ANY_FINITE,
    };
    let source = source_payload(&layout);
    let subscriber = services.trajectory_subscriber(expectation).expect("sub");
    let mut publisher = services
        .trajectory_publisher(0, layout, LAYOUT_HASH, NUM_ACTIONS)
        .expect("pub");
    publisher
        .wait_for_subscriber(&node, Duration::from_secs(5), None)
        .expect("handshake");
    let regions: Vec<_> = [
        Region::Visual,
        Region::Scores,
        Region::Targets,
        Region::Actions,
        Region::Rewards,
        Region::Dones,
        Region::BehaviourLogProbs,
    ]
    .iter()
    .map(|&r| layout.range(r))
    .collect();
    let zero_copy = time_rounds(20, 200, || {
        let mut loan = publisher.loan(1).expect("loan");
        let out = loan.regions();
        let targets = [
            out.visual,
            out.scores,
            out.targets,
            out.actions,
            out.rewards,
            out.dones,
            out.behaviour_log_probs,
        ];
        for (dst, range) in targets.into_iter().zip(&regions) {
            dst.copy_from_slice(&source[range.clone()]);
        }
        assert_eq!(loan.send().expect("send"), 1);
        let received = subscriber.receive().expect("receive").expect("a sample");
        let view = received.view().expect("valid");
        black_box(view.rewards()[0]);
    });
    // The transport alone: loan (+ NaN poison), send, receive, no write, no validation.
    let transport_only = time_rounds(20, 200, || {
        let loan = publisher.loan(1).expect("loan");
        assert_eq!(loan.send().expect("send"), 1);
        let received = subscriber.receive().expect("receive").expect("a sample");
        black_box(received.raw_header().sequence);
    });
    // (Built inside the closure: capturing a TrajectoryHeader by copy trips a rustc
    // 1.95 ICE on the cross-crate array length.)
    let (mut writer, mut ack, server) = socket_server(move |wire: WireTrajectory| {
        let mut header = TrajectoryHeader::new(&layout, LAYOUT_HASH, wire.actor_id, NUM_ACTIONS);
        header.sequence = wire.sequence;
        header.policy_version = wire.policy_version;
        let view = validate(&header, &wire.payload, &expectation).expect("valid");
        black_box(view.rewards()[0]);
    });
    let mut wire = WireTrajectory {
        magic: runtime::transport::TRAJECTORY_MAGIC,
        version: runtime::transport::MESSAGE_VERSION,
        layout_hash: LAYOUT_HASH,
        actor_id: 0,
        sequence: 0,
        policy_version: 1,
        steps: 20,
        envs: 16,
        visual_len: 1088,
        scores_len: 29,
        num_actions: NUM_ACTIONS,
        payload: source.clone(),
    };
    let socket = time_rounds(5, 60, || {
        wire.sequence += 1;
        bincode::serde::encode_into_std_write(&wire, &mut writer, bincode_config())
            .expect("encode");
        writer.flush().expect("flush");
        wait_ack(&mut ack);
    });
    // Both handles of the near end must close for the server to see end of stream.
    drop(writer);
    drop(ack);
    server.join().expect("server thread");
    rows.push(Row {
        case: format!(
            "trajectory T=20 E=16 V=1088 C=29 ({:.2} MB)",
            layout.total_len() as f64 * 4.0 / 1e6
        ),
        zero_copy,
        socket,
    });
    drop(publisher);
    drop(subscriber);

    // Weights broadcasts.
    for (len, rounds) in [(600_000usize, 40usize), (6_000_000, 12)] {
        let expectation = WeightsExpectation {
            layout_hash: LAYOUT_HASH,
            len,
        };
        let params: Vec<f32> = (0..len).map(|i| (i % 1000) as f32 * 1e-3).collect();
        let mut weights_publisher = services.weights_publisher(expectation).expect("pub");
        let mut weights_subscriber = services.weights_subscriber(expectation).expect("sub");
        let mut version = 0u64;
        let zero_copy = time_rounds(3, rounds, || {
            version += 1;
            assert_eq!(
                weights_publisher
                    .publish(version, &params)
                    .expect("publish"),
                1
            );
            let latest = weights_subscriber
                .latest()
                .expect("latest")
                .expect("weights");
            assert_eq!(latest.policy_version, version);
        });
        let (mut writer, mut ack, server) = socket_server(move |wire: WireWeights| {
            let (magic, message_version, layout_hash, policy_version, wire_len) = wire.header;
            let header = WeightsHeader {
                magic,
                version: message_version,
                layout_hash,
                policy_version,
                len: wire_len,
            };
            let view = validate_weights(&header, &wire.params, &expectation).expect("valid");
            black_box(view.params[0]);
        });
        let template = WeightsHeader::new(LAYOUT_HASH, 0, len);
        let mut wire = WireWeights {
            header: (
                template.magic,
                template.version,
                template.layout_hash,
                0,
                template.len,
            ),
            params: params.clone(),
        };
        let socket = time_rounds(2, rounds, || {
            wire.header.3 += 1;
            bincode::serde::encode_into_std_write(&wire, &mut writer, bincode_config())
                .expect("encode");
            writer.flush().expect("flush");
            wait_ack(&mut ack);
        });
        drop(writer);
        drop(ack);
        server.join().expect("server thread");
        rows.push(Row {
            case: format!(
                "weights {:.1}M floats ({:.1} MB)",
                len as f64 / 1e6,
                len as f64 * 4e-6
            ),
            zero_copy,
            socket,
        });
    }

    println!();
    println!("transport benchmark (median per message, same run)");
    println!(
        "{:<46} {:>14} {:>18} {:>8}",
        "payload", "iceoryx2 µs", "UDS+bincode µs", "ratio"
    );
    for row in &rows {
        println!(
            "{:<46} {:>14.1} {:>18.1} {:>7.1}x",
            row.case,
            row.zero_copy.as_secs_f64() * 1e6,
            row.socket.as_secs_f64() * 1e6,
            row.socket.as_secs_f64() / row.zero_copy.as_secs_f64()
        );
    }
    println!(
        "trajectory transport alone (loan + NaN poison + send + receive, no write/validate): {:.1} µs",
        transport_only.as_secs_f64() * 1e6
    );
    println!(
        "iceoryx2 rows: sender copies its buffer into the loaned sample, receiver validates in place"
    );
    println!("(trajectory) or validates and copies into the actor's buffer (weights).");
    println!(
        "UDS rows: bincode encode into the socket, decode on a second thread, validate, 1-byte ack."
    );
}
