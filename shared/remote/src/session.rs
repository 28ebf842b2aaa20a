//! Zenoh sessions as priornav uses them: the learner's listening peer and the actor's
//! client, each with multicast scouting and gossip off (nobody joins by discovery, only
//! by address) and user-password authentication on.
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

use std::path::Path;

use zenoh::Wait;

use crate::RemoteError;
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

/// Checks that `endpoint` is a Zenoh TCP locator (`tcp/HOST:PORT`), the only transport
/// built in.
pub fn check_endpoint(endpoint: &str) -> Result<(), RemoteError> {
    let bad = |reason: &'static str| RemoteError::Endpoint {
        endpoint: endpoint.to_string(),
        reason,
    };
    let address = endpoint
        .strip_prefix("tcp/")
        .ok_or_else(|| bad("must start with tcp/ (the only transport built in)"))?;
    let (host, port) = address
        .rsplit_once(':')
        .ok_or_else(|| bad("must be tcp/HOST:PORT"))?;
    if host.is_empty() {
        return Err(bad(
            "has no host (use 0.0.0.0 to listen on every interface)",
        ));
    }
    match port.parse::<u16>() {
        Ok(_) => Ok(()),
        Err(_) => Err(bad("has no valid port (0-65535)")),
    }
}

fn json_string(text: &str) -> String {
    // Config values are paths, locators and hex passwords; escaping quotes and
    // backslashes is all JSON5 needs of them.
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The learner's session: a peer listening on `endpoint`, accepting only sessions that
/// authenticate with a user and password from `dictionary` (the run's credentials
/// file).
pub fn open_listening(endpoint: &str, dictionary: &Path) -> Result<zenoh::Session, RemoteError> {
    check_endpoint(endpoint)?;
    let config = format!(
        r#"{{
            mode: "peer",
            listen: {{ endpoints: [{endpoint}] }},
            connect: {{ endpoints: [] }},
            scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
            transport: {{ auth: {{ usrpwd: {{ dictionary_file: {dictionary} }} }} }},
        }}"#,
        endpoint = json_string(endpoint),
        dictionary = json_string(&dictionary.to_string_lossy()),
    );
    open(endpoint, &config)
}

/// An actor's session: a client of the learner at `endpoint`. Fails when the learner
/// cannot be reached (or refuses the credentials) within Zenoh's connect attempt;
/// once open, Zenoh reconnects by itself whenever the link drops (a learner restart).
pub fn open_client(
    endpoint: &str,
    credentials: &Credentials,
) -> Result<zenoh::Session, RemoteError> {
    check_endpoint(endpoint)?;
    let config = format!(
        r#"{{
            mode: "client",
            connect: {{ endpoints: [{endpoint}], exit_on_failure: true }},
            scouting: {{ multicast: {{ enabled: false }} }},
            transport: {{ auth: {{ usrpwd: {{ user: {user}, password: {password} }} }} }},
        }}"#,
        endpoint = json_string(endpoint),
        user = json_string(&credentials.user),
        password = json_string(&credentials.password),
    );
    open(endpoint, &config)
}

fn open(endpoint: &str, config: &str) -> Result<zenoh::Session, RemoteError> {
    let zenoh_error = |error: zenoh::Error| RemoteError::Session {
        endpoint: endpoint.to_string(),
        message: error.to_string(),
    };
    let config = zenoh::Config::from_json5(config).map_err(zenoh_error)?;
    zenoh::open(config).wait().map_err(zenoh_error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_with_a_reason() {
        check_endpoint("tcp/127.0.0.1:7447").unwrap();
        check_endpoint("tcp/learner.lab:7447").unwrap();
        for (bad, why) in [
            ("127.0.0.1:7447", "tcp/"),
            ("udp/127.0.0.1:7447", "tcp/"),
            ("tcp/127.0.0.1", "HOST:PORT"),
            ("tcp/:7447", "no host"),
            ("tcp/127.0.0.1:99999", "port"),
        ] {
            let error = check_endpoint(bad).unwrap_err().to_string();
            assert!(error.contains(why) && error.contains(bad), "{bad}: {error}");
        }
    }
}
