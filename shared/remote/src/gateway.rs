//! The learner's end: remote actors' trajectories in, weights and the run's
//! configuration out.
//!
//! ```text
//!   remote actor ── priornav/trajectories ──> FIFO (bounded) ──> receive(): decode ──> caller validates
//!   remote actor <── priornav/weights ─────── publish_weights() (at most every WEIGHTS_EVERY,
//!                                              re-sent every WEIGHTS_REPEAT for late joiners)
//!   remote actor ── get priornav/config ────> run id + config.json
//! ```
//!
//! Flow control: the learner acknowledges the newest sequence number it took from each
//! remote actor (`priornav/acks`, after every round that took one and every
//! [`ACKS_REPEAT`]); an actor keeps at most
//! [`MAX_IN_FLIGHT`](crate::link::MAX_IN_FLIGHT) messages unacknowledged, as a local
//! actor has at most 2 queued in shared memory. Without it the network's buffers hold
//! dozens of messages and the remote actor's policy lag grows to match (measured: 47
//! updates). Behind that, the FIFO holds [`QUEUED_TRAJECTORIES`] messages and TCP's
//! own backpressure makes the actors' blocking puts wait.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use runtime::transport::WeightsHeader;
use runtime::transport::learner_link::{
    DropCounts, LearnerLink, LinkActors, ReceivedMessage, Round,
};
use zenoh::Wait;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::sample::Sample;

use crate::RemoteError;
use crate::credentials::{ActorTls, Credentials, write_private};
use crate::session::{
    ACKS_KEY, CONFIG_KEY, LearnerTls, ListenerSecrets, TRAJECTORIES_KEY, Transport, WEIGHTS_KEY,
    endpoint_parts, open_listening,
};
use crate::tls::{RunAuthority, learner_names};
use crate::wire::{
    RemoteTrajectory, WireError, decode_trajectory, encode_acks, encode_weights,
    max_trajectory_bytes,
};

/// Trajectories queued at the learner before remote senders wait.
pub const QUEUED_TRAJECTORIES: usize = 16;

/// Shortest interval between two weights broadcasts to remote actors: every update's
/// weights would cost a network link P × 4 bytes per update (1.05 MB for the compact
/// GCN, 14.2 MB for the paper preset); ten a second keeps remote actors' policy lag
/// within a few updates of the local ones' (V-trace corrects what is left).
pub const WEIGHTS_EVERY: Duration = Duration::from_millis(100);

/// The newest weights are sent again after this long without a newer version, so an
/// actor that joins while the learner waits for trajectories still gets them.
pub const WEIGHTS_REPEAT: Duration = Duration::from_secs(1);

/// Acknowledgements are sent again after this long without news (a lost one delays
/// an actor at most this much).
pub const ACKS_REPEAT: Duration = Duration::from_millis(100);

/// A remote actor counts as connected while its last message is at most this old.
pub const ACTOR_SEEN_WITHIN: Duration = Duration::from_secs(10);

/// What the learner's gateway has seen (the progress line and the final summary).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GatewayCounters {
    /// Messages that decoded (validation follows at the caller).
    pub decoded: u64,
    /// Messages of another run (wrong run id).
    pub wrong_run: u64,
    /// Messages that are not priornav messages or are cut or padded.
    pub malformed: u64,
    /// Weights broadcasts sent.
    pub weights_sent: u64,
}

/// The learner's Zenoh session and its three declarations.
pub struct LearnerGateway {
    endpoint: String,
    run_id: String,
    trajectories: Subscriber<FifoChannelHandler<Sample>>,
    weights: Publisher<'static>,
    acks: Publisher<'static>,
    last_acks: Option<Instant>,
    /// Answers CONFIG_KEY; undeclared on drop.
    _config: Queryable<()>,
    /// Declared last, dropped last.
    session: zenoh::Session,
    last_weights: Option<(u64, Instant)>,
    /// Remote actor id → when its last decoded message arrived and its sequence.
    actors: BTreeMap<u32, (Instant, u64)>,
    counters: GatewayCounters,
    last_rejection: Option<WireError>,
}

impl std::fmt::Debug for LearnerGateway {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnerGateway")
            .field("endpoint", &self.endpoint)
            .field("run_id", &self.run_id)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// The run-directory files the learner listens with (their names are `RunDir`'s).
#[derive(Clone, Debug)]
pub struct ListenerFiles {
    /// `remote-credentials`: the bundle remote actors are given.
    pub credentials: PathBuf,
    /// `remote-dictionary`: its `user:password` line, which Zenoh reads.
    pub dictionary: PathBuf,
    /// `remote-tls-authority.pem`: the run authority's private key (`quic/` only).
    pub tls_authority: PathBuf,
}

impl ListenerFiles {
    /// Makes what listening on `endpoint` needs, idempotently: the credentials bundle
    /// (created with a fresh password when missing), Zenoh's dictionary, and for
    /// `quic/` the run's authority (created when missing; a new one re-issues the
    /// actors' certificate in the bundle) and a fresh server certificate for the
    /// learner's names. Returns the credentials actors hold and what the learner
    /// listens with.
    pub fn prepare(
        &self,
        endpoint: &str,
        run_id: &str,
    ) -> Result<(Credentials, ListenerSecrets), RemoteError> {
        let (transport, host) = endpoint_parts(endpoint)?;
        // The bundle appears complete or not at all (written whole, then renamed), so
        // a user or an actor never copies one without its TLS part.
        let (mut credentials, mut changed) = if self.credentials.exists() {
            (Credentials::read(&self.credentials)?, false)
        } else {
            (Credentials::generate()?, true)
        };
        let tls = match transport {
            Transport::Tcp => None,
            Transport::Quic => {
                let new_authority = !self.tls_authority.exists();
                let authority = RunAuthority::read_or_create(&self.tls_authority, run_id)?;
                let authority_pem = authority.certificate()?;
                if credentials.tls.is_none() || new_authority {
                    credentials.tls = Some(ActorTls {
                        authority: authority_pem.clone(),
                        client: authority.issue_actor()?,
                    });
                    changed = true;
                }
                Some(LearnerTls {
                    authority: authority_pem,
                    server: authority.issue_learner(&learner_names(host))?,
                })
            }
        };
        // The bundle is written last: once it exists, the dictionary and the
        // authority it names exist too, so whoever waits for the bundle (a user, a
        // test, a script copying it to a remote machine) finds every file.
        write_private(
            &self.dictionary,
            &format!("{}:{}\n", credentials.user, credentials.password),
        )?;
        if changed {
            credentials.write(&self.credentials)?;
        }
        let secrets = ListenerSecrets {
            dictionary: self.dictionary.clone(),
            tls,
        };
        Ok((credentials, secrets))
    }
}

impl LearnerGateway {
    /// Listens on `endpoint` for the actors of `run_id` that authenticate with the
    /// run's credentials (made by [`ListenerFiles::prepare`] when missing), and answers
    /// their configuration query with `config_json`. `payload_len` is the float count
    /// of the run's trajectory messages: a larger message is dropped as it arrives
    /// (see [`open_listening`]), so the queue holds at most [`QUEUED_TRAJECTORIES`]
    /// messages of the run's own size.
    pub fn listen(
        endpoint: &str,
        run_id: &str,
        files: &ListenerFiles,
        config_json: &str,
        payload_len: usize,
    ) -> Result<LearnerGateway, RemoteError> {
        let (_, secrets) = files.prepare(endpoint, run_id)?;
        let session = open_listening(endpoint, &secrets, max_trajectory_bytes(payload_len))?;
        let declare = |what: &'static str| {
            move |error: zenoh::Error| RemoteError::Declare {
                what,
                message: error.to_string(),
            }
        };
        let trajectories = session
            .declare_subscriber(TRAJECTORIES_KEY)
            .with(FifoChannel::new(QUEUED_TRAJECTORIES))
            .wait()
            .map_err(declare("the trajectory subscriber"))?;
        let weights = session
            .declare_publisher(WEIGHTS_KEY)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(declare("the weights publisher"))?;
        let acks = session
            .declare_publisher(ACKS_KEY)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(declare("the acknowledgements publisher"))?;
        let answer = format!("{run_id}\n{config_json}");
        let config = session
            .declare_queryable(CONFIG_KEY)
            .callback(move |query| {
                // A failed reply only means the asking actor went away; it asks again.
                let _ = query.reply(CONFIG_KEY, answer.clone()).wait();
            })
            .wait()
            .map_err(declare("the configuration queryable"))?;
        Ok(LearnerGateway {
            endpoint: endpoint.to_string(),
            run_id: run_id.to_string(),
            trajectories,
            weights,
            acks,
            last_acks: None,
            _config: config,
            session,
            last_weights: None,
            actors: BTreeMap::new(),
            counters: GatewayCounters::default(),
            last_rejection: None,
        })
    }

    /// The address it listens on.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Takes up to `max` queued messages without waiting: each one that decodes is
    /// handed to `accept` (to be validated and used); the rest are counted and
    /// `reject` is told why.
    pub fn receive(
        &mut self,
        max: usize,
        mut accept: impl FnMut(RemoteTrajectory),
        mut reject: impl FnMut(&WireError),
    ) -> Result<usize, RemoteError> {
        let mut taken = 0;
        while taken < max {
            let sample = self
                .trajectories
                .try_recv()
                .map_err(|error| RemoteError::Receive(error.to_string()))?;
            let Some(sample) = sample else { break };
            taken += 1;
            let bytes = sample.payload().to_bytes();
            match decode_trajectory(&bytes, &self.run_id) {
                Ok(trajectory) => {
                    self.counters.decoded += 1;
                    let header = trajectory.raw_header();
                    // Overwritten, not maxed: a restarted actor counts from 0 again.
                    let earlier = self
                        .actors
                        .insert(header.actor_id, (Instant::now(), header.sequence));
                    match earlier {
                        None => tracing::debug!(actor = header.actor_id, "remote actor joined"),
                        Some((_, sequence)) if header.sequence < sequence => tracing::debug!(
                            actor = header.actor_id,
                            "remote actor restarted (its sequence went back from {sequence} to {})",
                            header.sequence
                        ),
                        Some(_) => {}
                    }
                    accept(trajectory);
                }
                Err(error) => {
                    if error.is_wrong_run() {
                        self.counters.wrong_run += 1;
                    } else {
                        self.counters.malformed += 1;
                    }
                    reject(&error);
                    self.last_rejection = Some(error);
                }
            }
        }
        let repeat_due = self.last_acks.is_none_or(|at| at.elapsed() >= ACKS_REPEAT);
        if !self.actors.is_empty() && (taken > 0 || repeat_due) {
            self.send_acks()?;
        }
        Ok(taken)
    }

    /// Tells every remote actor how far its messages have been taken.
    fn send_acks(&mut self) -> Result<(), RemoteError> {
        let acks: Vec<(u32, u64)> = self
            .actors
            .iter()
            .map(|(&id, &(_, sequence))| (id, sequence))
            .collect();
        let mut bytes = Vec::new();
        encode_acks(&mut bytes, &self.run_id, &acks);
        self.acks
            .put(bytes)
            .wait()
            .map_err(|error| RemoteError::Send(error.to_string()))?;
        self.last_acks = Some(Instant::now());
        Ok(())
    }

    /// Sends weights `policy_version` to the remote actors when due: a newer version at
    /// most every [`WEIGHTS_EVERY`], the same one again after [`WEIGHTS_REPEAT`].
    /// Returns whether it sent.
    pub fn publish_weights(
        &mut self,
        layout_hash: u64,
        policy_version: u64,
        params: &[f32],
    ) -> Result<bool, RemoteError> {
        let due = match self.last_weights {
            None => true,
            Some((version, at)) if version != policy_version => at.elapsed() >= WEIGHTS_EVERY,
            Some((_, at)) => at.elapsed() >= WEIGHTS_REPEAT,
        };
        if !due {
            return Ok(false);
        }
        self.broadcast_weights(layout_hash, policy_version, params)?;
        Ok(true)
    }

    /// Sends weights `policy_version` to the remote actors now (no rate limit; Zenoh
    /// drops it for a link that is congested).
    pub fn broadcast_weights(
        &mut self,
        layout_hash: u64,
        policy_version: u64,
        params: &[f32],
    ) -> Result<(), RemoteError> {
        let header = WeightsHeader::new(layout_hash, policy_version, params.len());
        // A fresh buffer each time: Zenoh keeps the bytes until they are on the wire.
        let mut bytes = Vec::new();
        encode_weights(&mut bytes, &self.run_id, &header, params);
        self.weights
            .put(bytes)
            .wait()
            .map_err(|error| RemoteError::Send(error.to_string()))?;
        self.last_weights = Some((policy_version, Instant::now()));
        self.counters.weights_sent += 1;
        Ok(())
    }

    /// Remote actors whose last message is at most [`ACTOR_SEEN_WITHIN`] old.
    pub fn actors_connected(&self) -> usize {
        self.actors
            .values()
            .filter(|(at, _)| at.elapsed() <= ACTOR_SEEN_WITHIN)
            .count()
    }

    /// Distinct remote actor ids seen since the start.
    pub fn actors_seen(&self) -> usize {
        self.actors.len()
    }

    /// The counters so far.
    pub fn counters(&self) -> &GatewayCounters {
        &self.counters
    }

    /// Why the last refused message was refused.
    pub fn last_rejection(&self) -> Option<&WireError> {
        self.last_rejection.as_ref()
    }

    /// Closes the session (remote actors see the learner go and wait for the next).
    pub fn close(self) {
        let _ = self.session.close().wait();
    }
}

/// The gateway as one of the learner's links ([`LearnerLink`]): weights of the run's
/// model (`layout_hash`), rate-limited; at most `limit` messages a round, the rest left
/// unacknowledged (flow control).
#[derive(Debug)]
pub struct RemoteLearnerLink {
    gateway: LearnerGateway,
    layout_hash: u64,
}

impl RemoteLearnerLink {
    /// The gateway, publishing weights of the model with `layout_hash`.
    pub fn new(gateway: LearnerGateway, layout_hash: u64) -> RemoteLearnerLink {
        RemoteLearnerLink {
            gateway,
            layout_hash,
        }
    }

    /// The gateway itself (its address and counters).
    pub fn gateway(&self) -> &LearnerGateway {
        &self.gateway
    }
}

impl LearnerLink for RemoteLearnerLink {
    fn keep_weights_current(&mut self, policy_version: u64, params: &[f32]) -> anyhow::Result<()> {
        // Repeated every WEIGHTS_REPEAT, so an actor that joins while nothing changes
        // still gets them.
        self.publish_weights(policy_version, params)
    }

    fn publish_weights(&mut self, policy_version: u64, params: &[f32]) -> anyhow::Result<()> {
        self.gateway
            .publish_weights(self.layout_hash, policy_version, params)?;
        Ok(())
    }

    fn receive(
        &mut self,
        limit: usize,
        round: &mut Round,
        dropped: &mut DropCounts,
    ) -> anyhow::Result<()> {
        self.gateway.receive(
            limit,
            |message| round.push_back(Box::new(message)),
            |error| dropped.count(error.drop_reason()),
        )?;
        Ok(())
    }

    fn actors(&self) -> LinkActors {
        LinkActors {
            label: "remote",
            connected: self.gateway.actors_connected(),
            decoded: Some(self.gateway.counters().decoded),
        }
    }

    fn wait(&self, cycle: Duration) {
        std::thread::sleep(cycle);
    }

    fn close(self: Box<Self>) -> Option<String> {
        let c = self.gateway.counters().clone();
        let line = format!(
            "remote: {} messages decoded from {} actor(s), {} malformed, {} of another run, {} weights broadcasts",
            c.decoded,
            self.gateway.actors_seen(),
            c.malformed,
            c.wrong_run,
            c.weights_sent
        );
        self.gateway.close();
        Some(line)
    }
}

impl ReceivedMessage for RemoteTrajectory {
    fn view(
        &self,
        expectation: &runtime::transport::Expectation,
    ) -> Result<runtime::transport::TrajectoryView<'_>, runtime::transport::MessageError> {
        RemoteTrajectory::view(self, expectation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::open_client;
    use runtime::transport::{EpisodeSummary, TrajectoryHeader, TrajectoryLayout};

    /// How long any one wait on the other session may take on a loaded machine.
    const PATIENCE: Duration = Duration::from_secs(60);

    use crate::test_ports::reserve_port;

    /// A listening gateway with what it holds until the test ends.
    struct Listening {
        gateway: LearnerGateway,
        run_id: String,
        credentials: Credentials,
        /// The run directory's listener files.
        _dir: tempfile::TempDir,
        /// The port's reservation, released after the gateway closed.
        _port: std::fs::File,
    }

    /// A gateway that accepts trajectories of `payload_len` floats, its run id and
    /// the credentials an actor would be given.
    fn listening(name: &str, payload_len: usize) -> Listening {
        let dir = tempfile::Builder::new()
            .prefix(&format!("priornav-gateway-{name}-"))
            .tempdir()
            .unwrap();
        let files = ListenerFiles {
            credentials: dir.path().join("remote-credentials"),
            dictionary: dir.path().join("remote-dictionary"),
            tls_authority: dir.path().join("remote-tls-authority.pem"),
        };
        let (port, lock) = reserve_port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let run_id = format!("gateway-{name}");
        let gateway =
            LearnerGateway::listen(&endpoint, &run_id, &files, "{}", payload_len).expect("listen");
        let credentials = Credentials::read(&files.credentials).unwrap();
        Listening {
            gateway,
            run_id,
            credentials,
            _dir: dir,
            _port: lock,
        }
    }

    /// Sends `first` and then a well-formed message of the run through one publisher
    /// (delivered in order), and takes messages until the well-formed one decoded.
    fn send_then_a_good_one(
        gateway: &mut LearnerGateway,
        run_id: &str,
        credentials: &Credentials,
        first: Vec<u8>,
    ) {
        let session = open_client(gateway.endpoint(), credentials).expect("the client gets in");
        let publisher = session.declare_publisher(TRAJECTORIES_KEY).wait().unwrap();
        let deadline = Instant::now() + PATIENCE;
        while !publisher
            .matching_status()
            .wait()
            .is_ok_and(|status| status.matching())
        {
            assert!(Instant::now() < deadline, "the publisher never matched");
            std::thread::sleep(Duration::from_millis(10));
        }
        let layout = TrajectoryLayout::new(2, 2, 3, 2).unwrap();
        let mut header = TrajectoryHeader::new(&layout, 1, 0, 5);
        header.push_episode(EpisodeSummary::default()).unwrap();
        let mut good = Vec::new();
        crate::wire::encode_trajectory(&mut good, run_id, &header, &vec![0.0; layout.total_len()]);
        publisher.put(first).wait().unwrap();
        publisher.put(good).wait().unwrap();
        while gateway.counters().decoded == 0 {
            assert!(Instant::now() < deadline, "the good message never arrived");
            gateway.receive(16, |_| {}, |_| {}).unwrap();
            std::thread::sleep(Duration::from_millis(10));
        }
        drop(publisher);
        let _ = session.close().wait();
    }

    #[test]
    fn a_message_larger_than_the_runs_largest_is_dropped_before_it_is_queued() {
        // 2 MB of bytes that are no priornav message, from a sender holding the run's
        // credentials: far over the limit of a run whose trajectories have 100 floats.
        let oversized = vec![0xab_u8; 2 << 20];
        let mut small = listening("small", 100);
        let (run_id, credentials) = (&small.run_id, &small.credentials);
        send_then_a_good_one(&mut small.gateway, run_id, credentials, oversized.clone());
        let counters = small.gateway.counters();
        assert_eq!(counters.malformed, 0, "{counters:?}");
        assert_eq!(counters.decoded, 1);
        small.gateway.close();

        // The control: a run whose trajectories are that large takes the same bytes
        // into its queue and counts them as malformed.
        let mut large = listening("large", 1 << 20);
        let (run_id, credentials) = (&large.run_id, &large.credentials);
        send_then_a_good_one(&mut large.gateway, run_id, credentials, oversized);
        let counters = large.gateway.counters();
        assert_eq!(counters.malformed, 1, "{counters:?}");
        assert_eq!(counters.decoded, 1);
        large.gateway.close();
    }
}
