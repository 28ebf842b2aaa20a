//! `transport_peer`: the second process of the transport tests (it is not part of
//! training). It plays an actor or an idle learner on a run's services so that tests can
//! cross a real process boundary, kill a peer, or signal one.
//!
//! ```text
//! transport_peer publish <run_id> <count> <actor_id>
//!     publishes <count> default-size trajectories (message k carries policy version k
//!     and the contents of `pattern::fill(k)`), resending any that reached nobody, then
//!     waits for SIGINT/SIGTERM and exits 0 (exit 3 if no signal came within 120 s).
//!     Prints "ready" once its ports exist and "sent <count>" when done.
//! transport_peer idle-subscriber <run_id>
//!     subscribes to the trajectories, prints "ready", receives exactly one message
//!     (prints "received 1") and then never again. For the dead-subscriber test,
//!     which kills it.
//! ```

mod pattern;

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use runtime::transport::{
    Expectation, ServiceNames, ShutdownFlag, TransportConfig, TransportError, TransportNode,
    ValueDomain, open_services,
};

/// How long the peer waits for the test's subscriber, and later for its signal.
const PEER_TIMEOUT: Duration = Duration::from_secs(120);
/// Sleep between checks of the shutdown flag.
const CYCLE: Duration = Duration::from_millis(5);

fn main() -> ExitCode {
    // RUST_LOG shows iceoryx2's and the runtime's diagnostics of the peer too.
    runtime::diagnostics::install();
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(code) => code,
        Err(message) => {
            eprintln!("transport_peer: {message}");
            ExitCode::from(2)
        }
    }
}

fn say(line: &str) {
    println!("{line}");
    let _ = std::io::stdout().flush();
}

fn parse<T: std::str::FromStr>(args: &[String], index: usize, what: &str) -> Result<T, String> {
    args.get(index)
        .ok_or_else(|| format!("missing argument <{what}>"))?
        .parse()
        .map_err(|_| format!("argument <{what}> is not a number: {:?}", args[index]))
}

fn run(args: &[String]) -> Result<ExitCode, String> {
    let text = |error: TransportError| error.to_string();
    // Signals first, before any iceoryx2 resource exists.
    let shutdown = ShutdownFlag::install().map_err(text)?;
    let mode = args.first().map(String::as_str).unwrap_or("");
    let run_id = args.get(1).ok_or("missing argument <run_id>")?;
    let names = ServiceNames::for_run(run_id).map_err(text)?;
    let node =
        TransportNode::create(&format!("transport-peer-{}", std::process::id())).map_err(text)?;
    let services = open_services(&node, &names, &TransportConfig::default()).map_err(text)?;
    let layout = pattern::default_layout();

    match mode {
        "publish" => {
            let count: u64 = parse(args, 2, "count")?;
            let actor_id: u32 = parse(args, 3, "actor_id")?;
            let mut publisher = services
                .trajectory_publisher(
                    actor_id,
                    layout,
                    pattern::PATTERN_LAYOUT_HASH,
                    pattern::PATTERN_NUM_ACTIONS,
                )
                .map_err(text)?;
            say("ready");
            if count > 0
                && !publisher
                    .wait_for_subscriber(&node, PEER_TIMEOUT, Some(&shutdown))
                    .map_err(text)?
            {
                return Err("no subscriber appeared".into());
            }
            for message in 0..count {
                // Resend until somebody got it (the 0-recipient trap).
                loop {
                    let mut loan = publisher.loan(message).map_err(text)?;
                    pattern::fill(loan.regions(), message);
                    for episode in pattern::episodes(message) {
                        loan.push_episode(episode).map_err(|e| e.to_string())?;
                    }
                    if loan.send().map_err(text)? > 0 {
                        break;
                    }
                    if shutdown.requested() {
                        return Ok(ExitCode::SUCCESS);
                    }
                    node.wait(CYCLE);
                }
            }
            say(&format!("sent {count}"));
        }
        "idle-subscriber" => {
            let subscriber = services
                .trajectory_subscriber(Expectation {
                    layout_hash: pattern::PATTERN_LAYOUT_HASH,
                    layout,
                    num_actions: pattern::PATTERN_NUM_ACTIONS,
                    domain: ValueDomain::ANY_FINITE,
                })
                .map_err(text)?;
            say("ready");
            // Receive exactly one message (this connects the subscriber's side), then
            // never again, so the queue fills up behind it.
            let start = Instant::now();
            while subscriber.receive().map_err(text)?.is_none() {
                if shutdown.requested() || start.elapsed() > PEER_TIMEOUT {
                    return Ok(ExitCode::from(3));
                }
                node.wait(CYCLE);
            }
            say("received 1");
            wait_for_signal(&node, &shutdown);
            return Ok(ExitCode::SUCCESS);
        }
        other => return Err(format!("unknown mode {other:?}")),
    }
    Ok(if wait_for_signal(&node, &shutdown) {
        say("clean shutdown");
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

/// Sleeps until the shutdown flag is set; false after [`PEER_TIMEOUT`].
fn wait_for_signal(node: &TransportNode, shutdown: &ShutdownFlag) -> bool {
    let start = Instant::now();
    while !shutdown.requested() {
        if start.elapsed() > PEER_TIMEOUT {
            return false;
        }
        node.wait(CYCLE);
    }
    true
}
