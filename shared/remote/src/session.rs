//! Zenoh sessions as priornav uses them: the learner's listening peer and the actor's
//! client, each with multicast scouting and gossip off (nobody joins by discovery, only
//! by address) and user-password authentication on; on `quic/` endpoints, Zenoh's QUIC
//! transport (TLS 1.3) with a certificate on each side ([`crate::tls`]).
//!
//! Zenoh's `tls/` (TLS over TCP) is refused with its reason: in Zenoh 1.10.2 that link
//! reads and writes one rustls connection from two tasks at once through an
//! `UnsafeCell` (eclipse-zenoh/zenoh#2557), and that data race corrupted a remote
//! actor's memory in our CI. QUIC gives the sending and the receiving task a stream
//! each, so it carries the same certificates without the race.
//!
//! Key expressions (one learner per listening address, so they need no run id; the
//! run id travels in every message's preamble and is checked by the receiver):
//!
//! | key | from → to | what |
//! |---|---|---|
//! | [`TRAJECTORIES_KEY`] | actors → learner | trajectory messages (`wire`) |
//! | [`WEIGHTS_KEY`] | learner → actors | weights messages (`wire`) |
//! | [`ACKS_KEY`] | learner → actors | newest sequence taken per actor (flow control) |
//! | [`CONFIG_KEY`] | learner, queried by an actor | `run_id` line + `config.json` |

use zenoh::Wait;

use crate::RemoteError;
use crate::certified_key::CertifiedKey;
use crate::credentials::Credentials;

/// Trajectories, remote actors → learner.
pub const TRAJECTORIES_KEY: &str = "priornav/trajectories";
/// Weights, learner → remote actors.
pub const WEIGHTS_KEY: &str = "priornav/weights";
/// Acknowledgements, learner → remote actors: how far the learner has taken each
/// actor's messages, so an actor keeps at most a few in flight.
pub const ACKS_KEY: &str = "priornav/acks";
/// The run's id and configuration, answered by the learner.
pub const CONFIG_KEY: &str = "priornav/config";

/// How a remote endpoint carries its traffic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// `tcp/HOST:PORT`: plain TCP. Authenticated (user and password), not encrypted:
    /// anyone on the path can read the weights and trajectories, and alter them.
    Tcp,
    /// `quic/HOST:PORT` (UDP): Zenoh's QUIC transport, TLS 1.3 with certificates on
    /// both sides ([`crate::tls`]): encrypted, and only holders of the run's bundle
    /// get in.
    Quic,
}

impl Transport {
    /// How the progress lines describe it.
    pub fn description(self) -> &'static str {
        match self {
            Transport::Tcp => {
                "unencrypted TCP: anyone on the path can read and alter the traffic; use quic/ on a network you do not trust"
            }
            Transport::Quic => "QUIC (TLS 1.3), certificates checked on both sides",
        }
    }
}

/// Checks that `endpoint` is a Zenoh TCP or QUIC locator (`tcp/HOST:PORT`,
/// `quic/HOST:PORT`), the transports built in, and says which.
pub fn check_endpoint(endpoint: &str) -> Result<Transport, RemoteError> {
    endpoint_parts(endpoint).map(|(transport, _)| transport)
}

/// The transport and host of a checked endpoint.
pub fn endpoint_parts(endpoint: &str) -> Result<(Transport, &str), RemoteError> {
    let bad = |reason: &'static str| RemoteError::Endpoint {
        endpoint: endpoint.to_string(),
        reason,
    };
    let (transport, address) = if let Some(address) = endpoint.strip_prefix("tcp/") {
        (Transport::Tcp, address)
    } else if let Some(address) = endpoint.strip_prefix("quic/") {
        (Transport::Quic, address)
    } else if endpoint.starts_with("tls/") {
        return Err(bad(
            "uses tls/, which priornav does not offer: Zenoh 1.10.2's TLS link shares one rustls connection between two tasks without a lock (eclipse-zenoh/zenoh#2557) and can corrupt memory; use quic/HOST:PORT, encrypted with the same certificates",
        ));
    } else {
        return Err(bad(
            "must start with tcp/ or quic/ (the transports built in)",
        ));
    };
    let (host, port) = address
        .rsplit_once(':')
        .ok_or_else(|| bad("must be tcp/HOST:PORT or quic/HOST:PORT"))?;
    if host.is_empty() {
        return Err(bad(
            "has no host (use 0.0.0.0 to listen on every interface)",
        ));
    }
    match port.parse::<u16>() {
        Ok(_) => Ok((transport, host)),
        Err(_) => Err(bad("has no valid port (0-65535)")),
    }
}

fn json_string(text: &str) -> String {
    // Config values are paths, locators, hex passwords and base64; escaping quotes and
    // backslashes is all JSON5 needs of them.
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

fn base64(text: &str) -> String {
    use base64::Engine;
    json_string(&base64::engine::general_purpose::STANDARD.encode(text))
}

/// What the learner listens with: Zenoh's user-password dictionary file and, on a
/// `quic/` endpoint, its certificate and the authority it accepts actors from.
#[derive(Debug)]
pub struct ListenerSecrets {
    /// The `user:password` dictionary Zenoh reads.
    pub dictionary: std::path::PathBuf,
    /// For `quic/`: the run authority's certificate and the learner's own.
    pub tls: Option<LearnerTls>,
}

/// The learner's side of a `quic/` endpoint.
#[derive(Debug)]
pub struct LearnerTls {
    /// The run authority's certificate (PEM): actors' certificates must chain to it.
    pub authority: String,
    /// The learner's server certificate and key.
    pub server: CertifiedKey,
}

/// The `tls` entry of a Zenoh configuration's `transport.link` (QUIC's TLS 1.3 reads
/// it), or nothing for TCP.
fn tls_section(tls: Option<(&str, &CertifiedKey)>, side: &str) -> String {
    let Some((authority, own)) = tls else {
        return String::new();
    };
    format!(
        r#"tls: {{
                root_ca_certificate_base64: {authority},
                {side}_certificate_base64: {certificate},
                {side}_private_key_base64: {key},
                enable_mtls: true,
                verify_name_on_connect: true,
            }},"#,
        authority = base64(authority),
        certificate = base64(&own.certificate),
        key = base64(&own.private_key),
    )
}

/// Bytes a Zenoh network message adds to the value it carries (key expression,
/// encoding, timestamp, framing), with room to spare: the receive limit is the largest
/// priornav message plus this.
pub const ZENOH_MESSAGE_OVERHEAD: usize = 4096;

/// The learner's session: a peer listening on `endpoint`, accepting only sessions that
/// authenticate with a user and password of the dictionary (the run's credentials)
/// and, on `quic/`, present a certificate of the run's authority. A message larger than
/// `max_message_bytes` (plus [`ZENOH_MESSAGE_OVERHEAD`]) is dropped by Zenoh while it
/// arrives, before it is reassembled or queued (Zenoh's own limit is 1 GiB), so no
/// sender, not even one holding the run's credentials, can make the learner buffer
/// more than that per message.
pub fn open_listening(
    endpoint: &str,
    secrets: &ListenerSecrets,
    max_message_bytes: usize,
) -> Result<zenoh::Session, RemoteError> {
    let transport = check_endpoint(endpoint)?;
    let tls = match (transport, &secrets.tls) {
        (Transport::Tcp, _) => None,
        (Transport::Quic, Some(tls)) => Some((tls.authority.as_str(), &tls.server)),
        (Transport::Quic, None) => {
            return Err(RemoteError::Endpoint {
                endpoint: endpoint.to_string(),
                reason: "is quic/ but the learner has no certificate for it",
            });
        }
    };
    let config = format!(
        r#"{{
            mode: "peer",
            listen: {{ endpoints: [{endpoint}] }},
            connect: {{ endpoints: [] }},
            scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
            transport: {{
                link: {{
                    {tls}
                    rx: {{ max_message_size: {max_message_size} }},
                }},
                auth: {{ usrpwd: {{ dictionary_file: {dictionary} }} }},
            }},
        }}"#,
        endpoint = json_string(endpoint),
        tls = tls_section(tls, "listen"),
        max_message_size = max_message_bytes.saturating_add(ZENOH_MESSAGE_OVERHEAD),
        dictionary = json_string(&secrets.dictionary.to_string_lossy()),
    );
    open(endpoint, &config)
}

/// An actor's session: a client of the learner at `endpoint`. Fails when the learner
/// cannot be reached, refuses the credentials or (on `quic/`) the certificate, or
/// presents one that does not verify, within Zenoh's connect attempt; once open, Zenoh
/// reconnects by itself whenever the link drops (a learner restart).
pub fn open_client(
    endpoint: &str,
    credentials: &Credentials,
) -> Result<zenoh::Session, RemoteError> {
    let transport = check_endpoint(endpoint)?;
    let tls = match (transport, &credentials.tls) {
        (Transport::Tcp, _) => None,
        (Transport::Quic, Some(tls)) => Some((tls.authority.as_str(), &tls.client)),
        (Transport::Quic, None) => {
            return Err(RemoteError::Endpoint {
                endpoint: endpoint.to_string(),
                reason: "is quic/ but the credentials file has no TLS part (copy the run's remote-credentials again after its learner has listened on quic/)",
            });
        }
    };
    let config = format!(
        r#"{{
            mode: "client",
            connect: {{ endpoints: [{endpoint}], exit_on_failure: true }},
            scouting: {{ multicast: {{ enabled: false }} }},
            transport: {{
                link: {{ {tls} }},
                auth: {{ usrpwd: {{ user: {user}, password: {password} }} }},
            }},
        }}"#,
        endpoint = json_string(endpoint),
        tls = tls_section(tls, "connect"),
        user = json_string(&credentials.user),
        password = json_string(&credentials.password),
    );
    open(endpoint, &config)
}

fn open(endpoint: &str, config: &str) -> Result<zenoh::Session, RemoteError> {
    // Zenoh returns "Unable to connect to any of [..]" and logs why (refused,
    // unreachable, a certificate or password refused) as a warning: the error names
    // what it logged while opening.
    let mark = runtime::diagnostics::ProblemMark::now();
    let zenoh_error = |error: zenoh::Error| RemoteError::Session {
        endpoint: endpoint.to_string(),
        message: with_logged_reasons(&error.to_string(), &mark.problems_since("zenoh")),
    };
    let config = zenoh::Config::from_json5(config).map_err(zenoh_error)?;
    tracing::debug!(endpoint, "opening a Zenoh session");
    let session = zenoh::open(config).wait().map_err(zenoh_error)?;
    tracing::debug!(endpoint, "Zenoh session open");
    Ok(session)
}

/// Zenoh's error with the warnings and errors it logged on the way (the reason a
/// connection failed is only there), each without Zenoh's source locations, without
/// the warning that repeats the error and without one that another repeats whole
/// (Zenoh logs a reason, then "Unable to connect to ...! " and the reason again):
/// `error; Zenoh logged: first; second`.
fn with_logged_reasons(error: &str, logged: &[String]) -> String {
    let error = without_source_locations(error);
    let cleaned: Vec<String> = logged
        .iter()
        .map(|text| without_source_locations(text))
        .filter(|text| !text.is_empty() && *text != error)
        .collect();
    let reasons: Vec<String> = cleaned
        .iter()
        .filter(|text| {
            !cleaned
                .iter()
                .any(|other| other != *text && other.contains(text.as_str()))
        })
        .cloned()
        .collect();
    if reasons.is_empty() {
        return error;
    }
    format!("{error}; Zenoh logged: {}", reasons.join("; "))
}

/// `text` without the source locations Zenoh's errors carry (` at
/// /home/.../zenoh-link-tcp-1.10.2/src/unicast.rs:287.`), spaces collapsed.
fn without_source_locations(text: &str) -> String {
    let mut kept = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find(" at ") {
        let after = &rest[start + " at ".len()..];
        let end = after
            .find(|c: char| c.is_whitespace() || c == ']')
            .unwrap_or(after.len());
        let is_location = after[..end]
            .trim_end_matches('.')
            .rsplit_once(".rs:")
            .is_some_and(|(_, line)| !line.is_empty() && line.bytes().all(|b| b.is_ascii_digit()));
        if is_location {
            kept.push_str(&rest[..start]);
            rest = &after[end..];
        } else {
            kept.push_str(&rest[..start + " at ".len()]);
            rest = after;
        }
    }
    kept.push_str(rest);
    kept.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_with_a_reason() {
        assert_eq!(
            check_endpoint("tcp/127.0.0.1:7447").unwrap(),
            Transport::Tcp
        );
        assert_eq!(
            check_endpoint("tcp/learner.lab:7447").unwrap(),
            Transport::Tcp
        );
        assert_eq!(
            check_endpoint("quic/learner.lab:7447").unwrap(),
            Transport::Quic
        );
        assert_eq!(endpoint_parts("quic/10.0.0.7:7447").unwrap().1, "10.0.0.7");
        for (bad, why) in [
            ("127.0.0.1:7447", "tcp/"),
            ("udp/127.0.0.1:7447", "quic/"),
            ("tls/127.0.0.1:7447", "eclipse-zenoh/zenoh#2557"),
            ("quic/127.0.0.1", "HOST:PORT"),
            ("tcp/127.0.0.1", "HOST:PORT"),
            ("tcp/:7447", "no host"),
            ("tcp/127.0.0.1:99999", "port"),
        ] {
            let error = check_endpoint(bad).unwrap_err().to_string();
            assert!(error.contains(why) && error.contains(bad), "{bad}: {error}");
        }
    }

    #[test]
    fn zenoh_messages_lose_their_source_locations_and_keep_their_reason() {
        let error = "Unable to connect to any of [Single(tcp/127.0.0.1:9)]!  at \
                     /r/zenoh-1.10.2/src/net/runtime/orchestrator.rs:447.";
        let logged = [
            "Can not create a new TCP link bound to tcp/127.0.0.1:9: [127.0.0.1:9: \
             Connection refused (os error 111)]"
                .to_string(),
            "Unable to connect to tcp/127.0.0.1:9! Can not create a new TCP link bound to \
             tcp/127.0.0.1:9: [127.0.0.1:9: Connection refused (os error 111) at \
             /r/zenoh-link-commons-1.10.2/src/tcp.rs:105.] at /r/tcp.rs:133."
                .to_string(),
            error.to_string(),
        ];
        assert_eq!(
            with_logged_reasons(error, &logged),
            "Unable to connect to any of [Single(tcp/127.0.0.1:9)]!; Zenoh logged: Unable to \
             connect to tcp/127.0.0.1:9! Can not create a new TCP link bound to \
             tcp/127.0.0.1:9: [127.0.0.1:9: Connection refused (os error 111)]"
        );
        // Nothing logged: the error alone; an " at " that is no location stays.
        assert_eq!(with_logged_reasons("bad at home", &[]), "bad at home");
    }

    /// A client whose learner is not there fails with the reason Zenoh logged (the
    /// refused TCP connection), not only "Unable to connect": no timing involved, Zenoh
    /// logs the reason before `open` returns.
    #[test]
    fn a_failed_connection_names_the_reason_zenoh_logged() {
        runtime::diagnostics::install();
        // A port nobody listens on, reserved so no other test can take it meanwhile.
        let (port, _reservation) = crate::test_ports::reserve_port();
        let credentials = Credentials {
            user: "priornav".into(),
            password: "0123456789abcdef".into(),
            tls: None,
        };
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let error = open_client(&endpoint, &credentials)
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("Zenoh logged") && error.contains("Connection refused"),
            "{error}"
        );
        assert!(!error.contains(".rs:"), "{error}");
    }
}
