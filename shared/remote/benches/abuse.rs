//! The abuse half of `scripts/bench_abuse.sh`: a burst against a learner's listening
//! port while it trains. Not a timed test; the script measures the learner (frames/s
//! before, during and after, its memory) while this runs.
//!
//! Rounds of two kinds of traffic, one after the other, repeated until `--seconds`
//! have passed (at least one round):
//! - `--connections N` connections (at most `--concurrency` open at once), each
//!   sending between 0 and 64 KiB of random bytes and closing: TCP connections on
//!   `tcp/`, UDP sockets sending the bytes as datagrams of at most 1,400 bytes on
//!   `quic/`. No handshake ever completes (on `quic/` they are not even a QUIC
//!   Initial packet);
//! - `--oversized M` messages of `--oversized-mb` MB of bytes that are no priornav
//!   message, put on the trajectories key through a session that holds the run's
//!   credentials (the worst sender short of the learner's own code): the learner's
//!   session drops each while it arrives, because it is larger than the run's largest
//!   trajectory. After the puts the tool asks the learner for the run's
//!   configuration over the same link and waits for the answer, so a round ends
//!   only when the learner has read every byte of it.
//!
//! Run by the script; by hand: `cargo bench -p remote --bench abuse -- --endpoint
//! tcp/127.0.0.1:PORT --credentials RUN_DIR/remote-credentials`.

use std::io::Write;
use std::net::{TcpStream, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use remote::Credentials;
use remote::Transport;
use remote::session::{CONFIG_KEY, TRAJECTORIES_KEY, check_endpoint, open_client};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

struct Options {
    endpoint: String,
    credentials: PathBuf,
    connections: usize,
    concurrency: usize,
    oversized: usize,
    oversized_mb: usize,
    seconds: f64,
}

fn parse_options() -> Result<Options, String> {
    let mut options = Options {
        endpoint: String::new(),
        credentials: PathBuf::new(),
        connections: 1000,
        concurrency: 32,
        oversized: 20,
        oversized_mb: 32,
        seconds: 0.0,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        // cargo bench passes --bench to every bench binary.
        if flag == "--bench" {
            continue;
        }
        let value = args.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let number = || {
            value
                .parse::<usize>()
                .map_err(|_| format!("{flag} needs a whole number, got '{value}'"))
        };
        match flag.as_str() {
            "--endpoint" => options.endpoint = value.clone(),
            "--credentials" => options.credentials = PathBuf::from(&value),
            "--connections" => options.connections = number()?,
            "--concurrency" => options.concurrency = number()?.max(1),
            "--oversized" => options.oversized = number()?,
            "--oversized-mb" => options.oversized_mb = number()?,
            "--seconds" => options.seconds = number()? as f64,
            _ => return Err(format!("unknown option '{flag}'")),
        }
    }
    if options.endpoint.is_empty() || options.credentials.as_os_str().is_empty() {
        return Err("--endpoint and --credentials are required".into());
    }
    Ok(options)
}

/// xorshift64*: random enough for garbage, and no dependency.
fn next_random(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_f491_4f6c_dd1d)
}

/// The largest garbage datagram: under a typical path MTU, as a QUIC packet is.
const GARBAGE_DATAGRAM: usize = 1400;

/// Sends `bytes` to `address` over `transport`: a TCP connection that writes them and
/// closes, or a UDP socket that sends them as datagrams. False when no connection
/// could be made (TCP refused; UDP cannot tell).
fn send_garbage(transport: Transport, address: &str, bytes: &[u8]) -> bool {
    match transport {
        Transport::Tcp => match TcpStream::connect(address) {
            Ok(mut stream) => {
                let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
                // The learner may close first: that is the point.
                let _ = stream.write_all(bytes);
                true
            }
            Err(_) => false,
        },
        Transport::Quic => {
            let Ok(socket) = UdpSocket::bind("0.0.0.0:0") else {
                return false;
            };
            if socket.connect(address).is_err() {
                return false;
            }
            for datagram in bytes.chunks(GARBAGE_DATAGRAM) {
                // A refused datagram (ICMP unreachable) is the point, too.
                let _ = socket.send(datagram);
            }
            true
        }
    }
}

/// Opens `count` connections to `address`, `concurrency` at a time, each sending
/// random bytes and closing. Returns (connected, refused or reset).
fn garbage_connections(
    transport: Transport,
    address: &str,
    count: usize,
    concurrency: usize,
) -> (u64, u64) {
    let mut noise = vec![0u8; 64 << 10];
    let mut state = 0x9e37_79b9_7f4a_7c15;
    for chunk in noise.chunks_mut(8) {
        let bytes = next_random(&mut state).to_le_bytes();
        chunk.copy_from_slice(&bytes[..chunk.len()]);
    }
    let next = AtomicUsize::new(0);
    let connected = AtomicU64::new(0);
    let failed = AtomicU64::new(0);
    std::thread::scope(|scope| {
        for worker in 0..concurrency.min(count.max(1)) {
            let (next, connected, failed, noise) = (&next, &connected, &failed, &noise);
            scope.spawn(move || {
                let mut state = 0x51_7cc1_b727_220a ^ (worker as u64 + 1);
                while next.fetch_add(1, Ordering::Relaxed) < count {
                    let len = (next_random(&mut state) % noise.len() as u64) as usize;
                    if send_garbage(transport, address, &noise[..len]) {
                        connected.fetch_add(1, Ordering::Relaxed);
                    } else {
                        failed.fetch_add(1, Ordering::Relaxed);
                    }
                }
            });
        }
    });
    (connected.into_inner(), failed.into_inner())
}

fn fail(code: i32, message: impl std::fmt::Display) -> ! {
    eprintln!("abuse: {message}");
    std::process::exit(code);
}

fn main() {
    let options = parse_options().unwrap_or_else(|message| fail(2, message));
    let transport = check_endpoint(&options.endpoint).unwrap_or_else(|error| fail(2, error));
    // A checked endpoint is TRANSPORT/HOST:PORT; the garbage goes to HOST:PORT.
    let address = options
        .endpoint
        .split_once('/')
        .map_or(options.endpoint.as_str(), |(_, address)| address);
    let session = (options.oversized > 0).then(|| {
        let credentials =
            Credentials::read(&options.credentials).unwrap_or_else(|error| fail(2, error));
        open_client(&options.endpoint, &credentials).unwrap_or_else(|error| fail(1, error))
    });
    let publisher = session.as_ref().map(|session| {
        session
            .declare_publisher(TRAJECTORIES_KEY)
            .congestion_control(CongestionControl::Block)
            .wait()
            .unwrap_or_else(|error| fail(1, error))
    });
    let message = vec![0x5a_u8; options.oversized_mb << 20];

    let start = Instant::now();
    let (mut rounds, mut connected, mut refused, mut put, mut garbage_s, mut oversized_s) =
        (0u64, 0u64, 0u64, 0u64, 0.0f64, 0.0f64);
    loop {
        let round = Instant::now();
        let (ok, failed) =
            garbage_connections(transport, address, options.connections, options.concurrency);
        connected += ok;
        refused += failed;
        garbage_s += round.elapsed().as_secs_f64();
        if let (Some(session), Some(publisher)) = (&session, &publisher) {
            let round = Instant::now();
            for _ in 0..options.oversized {
                if publisher.put(message.clone()).wait().is_ok() {
                    put += 1;
                }
            }
            // The answer travels behind every byte put before the question.
            let answered = session
                .get(CONFIG_KEY)
                .timeout(Duration::from_secs(60))
                .wait()
                .ok()
                .is_some_and(|replies| replies.recv().is_ok());
            if !answered {
                fail(
                    1,
                    "the learner did not answer the configuration query within 60 s",
                );
            }
            oversized_s += round.elapsed().as_secs_f64();
        }
        rounds += 1;
        if start.elapsed().as_secs_f64() >= options.seconds {
            break;
        }
    }
    println!(
        "burst: {rounds} round(s) in {:.1} s; garbage: {} connections in {garbage_s:.1} s ({connected} connected and sent up to 64 KiB of random bytes, {refused} refused); oversized: {put} messages of {} MB put with the run's credentials in {oversized_s:.1} s",
        start.elapsed().as_secs_f64(),
        rounds * options.connections as u64,
        options.oversized_mb,
    );
    drop(publisher);
    if let Some(session) = session {
        let _ = session.close().wait();
    }
}
