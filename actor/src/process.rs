//! The actor process's plumbing: waiting for the learner, the loan → rollout in place
//! → send loop, status lines and the idle clock, written once against
//! [`ActorLink`] (iceoryx2 shared memory for a local actor, Zenoh for a remote one).
//! The stepping itself is [`Actor`]'s.
//!
//! # Protocol ([`run_actor`])
//! 1. Open the run's node and services (names from `runtime.run_id`, sizes from
//!    [`RuntimeConfig::transport_config`](runtime::run_config::RuntimeConfig::transport_config)),
//!    a trajectory publisher and a weights subscriber.
//! 2. Wait (bounded, shutdown checked) for the first valid weights. History 1 delivers
//!    the learner's latest at once. A bad weights message (layout hash, length,
//!    non-finite) is counted, logged once, and ignored.
//! 3. Handshake: wait for the learner's trajectory subscriber before streaming (iceoryx2
//!    0.10: sends right after a publisher is created can reach nobody).
//! 4. Loop: take the newest weights if any (non-blocking), loan a sample stamped with
//!    the acting policy version, run the rollout straight into the sample's regions
//!    (zero copy), add the finished episodes' summaries, send. In an actor-gradients
//!    run (`runtime.actor_gradients`) the rollout goes into the actor's own batch
//!    instead, the actor takes its gradient (reusing the rollout's forward pass) and
//!    sends that, with the loss terms and the episodes, in a gradient message. A send that reaches 0
//!    learners (learner gone, restarting, or stuck with a full queue) is counted; the
//!    actor cleans dead nodes (a killed learner's port) and waits for a learner to
//!    subscribe again, then carries on with whatever weights the new learner publishes.
//! 5. Exit: on SIGINT/SIGTERM ([`ShutdownFlag`]) the loop ends after the rollout in hand
//!    ([`ActorExit::Shutdown`], exit code 0); when no trajectory has reached a learner
//!    for `max_idle` ([`ActorExit::LearnerAbsent`], exit code 3). Ports and node are
//!    dropped on return, which removes this process's shared memory.
//!
//! Every wait is an [`ActorLink::wait`] of at most [`CYCLE`], so the shutdown flag is
//! checked at least every 100 ms and no wait outlives a dead peer.

use std::time::{Duration, Instant};

use remote::RemoteError;
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use runtime::timing::Stopwatch;
use runtime::transport::actor_link::{
    ActorLink, LocalActorLink, OutgoingGradient, OutgoingTrajectory,
};
use runtime::transport::{
    EpisodeSummary, LOSS_TERMS, ShutdownFlag, TransportError, encode_loss_terms,
};

use crate::stepping::{Actor, ActorError};

/// Longest single wait: the shutdown flag is checked at least this often.
pub const CYCLE: Duration = Duration::from_millis(100);

/// Default `--max-idle-s`: ten minutes covers a learner restart with backoff, a slow
/// checkpoint resume, and a supervisor restarting everything, while an orphaned actor
/// still goes away on its own.
pub const DEFAULT_MAX_IDLE: Duration = Duration::from_secs(600);

/// Default interval of the status line on stderr.
pub const DEFAULT_STATUS_EVERY: Duration = Duration::from_secs(10);

/// Shortest interval between two dead-node cleanups while sends reach nobody: often
/// enough to free a killed learner's port quickly, rare enough to cost nothing.
const CLEANUP_EVERY: Duration = Duration::from_secs(1);

/// Settings of the process loop (the run's settings are in its `RunConfig`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActorOptions {
    /// Give up (exit code 3) when no trajectory has reached a learner for this long.
    pub max_idle: Duration,
    /// Interval of the status line on stderr.
    pub status_every: Duration,
}

impl Default for ActorOptions {
    fn default() -> Self {
        ActorOptions {
            max_idle: DEFAULT_MAX_IDLE,
            status_every: DEFAULT_STATUS_EVERY,
        }
    }
}

/// Why [`run_actor`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActorExit {
    /// SIGINT, SIGTERM or an in-process request: a clean stop.
    Shutdown,
    /// No learner took a trajectory (or published weights) for `waited`.
    LearnerAbsent {
        /// How long the actor waited.
        waited: Duration,
    },
}

impl ActorExit {
    /// The process exit code of the contract: 0 for a clean stop, 3 for giving up.
    pub fn exit_code(self) -> u8 {
        match self {
            ActorExit::Shutdown => 0,
            ActorExit::LearnerAbsent { .. } => 3,
        }
    }
}

/// Counters of one actor process, also printed in its status lines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ActorCounters {
    /// Environment steps taken (including those of undelivered trajectories).
    pub frames: u64,
    /// Trajectories that reached at least one learner.
    pub delivered: u64,
    /// Trajectories that reached nobody (learner gone, restarting, or stuck).
    pub undelivered: u64,
    /// Valid weights messages loaded.
    pub weights_loaded: u64,
    /// Invalid weights messages ignored.
    pub weights_rejected: u64,
    /// Episodes that ended (and were summarised in a trajectory header).
    pub episodes: u64,
    /// Episodes that ended but whose summary could not be sent (inconsistent record
    /// or a full episode table; never expected).
    pub summaries_dropped: u64,
    /// Times the learner vanished and the actor waited for one to subscribe again.
    pub learner_losses: u64,
}

/// What [`run_actor`] reports when it returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActorReport {
    /// Why it returned.
    pub exit: ActorExit,
    /// The final counters.
    pub counters: ActorCounters,
    /// Version of the weights it acted with last, if it ever got any.
    pub policy_version: Option<u64>,
}

/// Why the actor process failed (exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// Building or running the stepping logic failed.
    #[error(transparent)]
    Actor(#[from] ActorError),
    /// The iceoryx2 transport failed (names, services, ports, loan, send).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The remote transport failed (Zenoh session, declarations, send).
    #[error(transparent)]
    Remote(#[from] RemoteError),
}

/// The process loop's state: the actor, its link, counters and clocks.
struct ActorProcess<'a, L: ActorLink> {
    actor: Actor,
    link: L,
    options: &'a ActorOptions,
    shutdown: &'a ShutdownFlag,
    counters: ActorCounters,
    /// Last time a learner was known to be there (a delivery, or the start).
    last_contact: Instant,
    last_cleanup: Option<Instant>,
    last_status: Instant,
    frames_at_last_status: u64,
    rejection_logged: bool,
    /// Weights the transport accepted but [`Actor::load_weights`] refused.
    refused_by_actor: u64,
    /// Where the time goes: waiting for weights or a learner, taking weights, loaning
    /// a sample, inference, stepping, sending (a full queue's backpressure included).
    watch: Stopwatch,
    /// Where the breakdown is written (`timing/actor-K.json`); none for a remote actor
    /// started without a local directory.
    timing_path: Option<std::path::PathBuf>,
    /// Where a local actor records its first delivered message for the supervisor's
    /// crash-loop detection (`progress/actor-K`); none for a remote actor, which no
    /// local supervisor restarts.
    progress_path: Option<std::path::PathBuf>,
}

impl<L: ActorLink> ActorProcess<'_, L>
where
    ProcessError: From<L::Error>,
{
    fn log(&self, line: &str) {
        eprintln!("actor {}: {line}", self.actor.id());
    }

    /// Idle time so far, or the exit if it passed `max_idle`.
    fn idle_exit(&self) -> Option<ActorExit> {
        let waited = self.last_contact.elapsed();
        (waited >= self.options.max_idle).then_some(ActorExit::LearnerAbsent { waited })
    }

    /// Takes the newest valid weights, if any arrived, into the actor; counts and
    /// logs (once) rejected messages.
    fn take_weights(&mut self) -> Result<bool, ProcessError> {
        let previous = self.actor.policy_version();
        let mut loaded = None;
        let mut refused_here = 0;
        if let Some(view) = self.link.latest_weights()? {
            // The subscriber already validated them against the same expectation, so
            // the actor's own check cannot fail; if it ever did, the weights are
            // treated like any other invalid message rather than ending the process.
            let version = view.policy_version;
            match self.actor.load_weights(version, view.params) {
                Ok(()) => loaded = Some(version),
                Err(error) => {
                    refused_here = 1;
                    eprintln!(
                        "actor {}: ignored weights v{version}: {error}",
                        self.actor.id()
                    );
                }
            }
        }
        let rejected = self.link.weights_rejected() + self.refused_by_actor + refused_here;
        self.refused_by_actor += refused_here;
        if rejected > self.counters.weights_rejected {
            if !self.rejection_logged {
                let why = self
                    .link
                    .last_weights_rejection()
                    .map_or_else(String::new, |error| format!(": {error}"));
                self.log(&format!(
                    "ignored an invalid weights message{why} (further ones are only counted)"
                ));
                self.rejection_logged = true;
            }
            self.counters.weights_rejected = rejected;
        }
        let Some(version) = loaded else {
            return Ok(false);
        };
        self.counters.weights_loaded += 1;
        tracing::trace!(actor = self.actor.id(), version, "weights loaded");
        match previous {
            None => self.log(&format!("got weights v{version}")),
            Some(old) if version < old => self.log(&format!(
                "weights went back from v{old} to v{version} (the learner restarted from a checkpoint)"
            )),
            Some(_) => {}
        }
        Ok(true)
    }

    /// Step 2: waits for the first valid weights. `None` when they came.
    fn wait_for_first_weights(&mut self) -> Result<Option<ActorExit>, ProcessError> {
        loop {
            if self.take_weights()? {
                return Ok(None);
            }
            if self.shutdown.requested() {
                return Ok(Some(ActorExit::Shutdown));
            }
            if let Some(exit) = self.idle_exit() {
                return Ok(Some(exit));
            }
            self.link.wait(CYCLE);
        }
    }

    /// Steps 3 and 4: waits until a learner subscribes to the trajectories (the
    /// handshake), cleaning dead nodes now and then so a killed learner's port goes
    /// away. `None` when one is there.
    fn wait_for_learner(&mut self) -> Result<Option<ActorExit>, ProcessError> {
        loop {
            if self.shutdown.requested() {
                return Ok(Some(ActorExit::Shutdown));
            }
            if let Some(exit) = self.idle_exit() {
                return Ok(Some(exit));
            }
            if self.link.wait_for_learner(CYCLE, self.shutdown)? {
                return Ok(None);
            }
            self.take_weights()?;
            self.print_status_if_due();
        }
    }

    /// After a send reached nobody: frees a killed learner's ports (rate-limited), then
    /// waits for a learner to (re)subscribe.
    fn recover_learner(&mut self) -> Result<Option<ActorExit>, ProcessError> {
        let due = self
            .last_cleanup
            .is_none_or(|at| at.elapsed() >= CLEANUP_EVERY);
        if due {
            self.link.cleanup_dead_nodes();
            self.last_cleanup = Some(Instant::now());
        }
        if !self.link.learner_present() {
            self.counters.learner_losses += 1;
            self.log("no learner subscribed: waiting for one");
            let exit = self.wait_for_learner()?;
            if exit.is_none() {
                self.log(&format!(
                    "a learner subscribed after {:.1} s",
                    self.last_contact.elapsed().as_secs_f64()
                ));
            }
            return Ok(exit);
        }
        // A learner port is there but the send reached nobody: a learner that has not
        // received yet, or a stuck or dead one whose queue stayed full. Carry on; the
        // idle clock ends this if it never takes a trajectory again.
        Ok(self.idle_exit())
    }

    /// One rollout written in place into a loaned sample and sent.
    fn send_rollout(&mut self) -> Result<usize, ProcessError> {
        let version = self.actor.policy_version().ok_or(ActorError::NoWeights)?;
        self.watch.switch("loan");
        let mut loan = self.link.loan(version)?;
        let finished = {
            let mut regions = loan.regions();
            self.actor.rollout(&mut regions, &mut self.watch)?
        };
        summarise_episodes(finished, &mut self.counters, |s| loan.push_episode(s));
        self.counters.frames = self.actor.frames();
        self.watch.switch("send");
        let sent = loan.send();
        Ok(self.recipients(sent))
    }

    /// How many learners a send reached. A send can fail inside iceoryx2 while the
    /// learner's port is being torn down (seen when SIGINT reaches the actor and the
    /// learner at the same moment): the message is lost like one that reached nobody,
    /// counted as undelivered, and the learner-recovery path decides; never exit 1.
    fn recipients(&self, sent: Result<usize, L::Error>) -> usize {
        sent.unwrap_or_else(|error| {
            self.log(&format!("send failed, counted as undelivered: {error}"));
            0
        })
    }

    /// An actor-gradients run's step: one rollout into the actor's own batch, its
    /// gradient, and a gradient message (loss terms, gradient, the episodes) sent
    /// in its place.
    fn send_gradient(&mut self) -> Result<usize, ProcessError> {
        let version = self.actor.policy_version().ok_or(ActorError::NoWeights)?;
        let loss = self.actor.rollout_gradient(&mut self.watch)?;
        self.watch.switch("loan");
        let mut loan = self.link.loan_gradient(version)?;
        {
            let payload = loan.payload_mut();
            let (terms, gradient) = payload.split_at_mut(LOSS_TERMS);
            terms.copy_from_slice(&encode_loss_terms(&loss));
            gradient.copy_from_slice(self.actor.gradient());
        }
        summarise_episodes(self.actor.finished(), &mut self.counters, |s| {
            loan.push_episode(s)
        });
        self.counters.frames = self.actor.frames();
        self.watch.switch("send");
        let sent = loan.send();
        Ok(self.recipients(sent))
    }

    fn print_status_if_due(&mut self) {
        let elapsed = self.last_status.elapsed();
        if elapsed < self.options.status_every {
            return;
        }
        let c = self.counters;
        let rate = (c.frames - self.frames_at_last_status) as f64 / elapsed.as_secs_f64();
        let version = self
            .actor
            .policy_version()
            .map_or_else(|| "none".to_string(), |v| format!("v{v}"));
        self.log(&format!(
            "frames {} ({rate:.0} f/s) | sent {} undelivered {} | weights {version} \
             (rejected {}) | episodes {}",
            c.frames, c.delivered, c.undelivered, c.weights_rejected, c.episodes
        ));
        self.last_status = Instant::now();
        self.frames_at_last_status = c.frames;
        self.save_timing();
    }

    /// Writes the time breakdown so far into the run directory (best effort: a full
    /// disk must not stop the actor).
    fn save_timing(&self) {
        let Some(path) = &self.timing_path else {
            return;
        };
        let breakdown = self.watch.breakdown(self.counters.frames);
        if let Err(error) = breakdown.save(path) {
            self.log(&format!("cannot write {}: {error}", path.display()));
        }
    }

    /// The whole protocol (see the module doc).
    fn run(&mut self) -> Result<ActorExit, ProcessError> {
        let exit = self.run_protocol();
        self.save_timing();
        exit
    }

    /// The first delivered message: tells the supervisor this actor works.
    fn mark_progress(&self) {
        if let Some(path) = &self.progress_path
            && let Err(error) = runtime::run_dir::mark_progress(path)
        {
            self.log(&format!(
                "cannot record progress at {}: {error}",
                path.display()
            ));
        }
    }

    fn run_protocol(&mut self) -> Result<ActorExit, ProcessError> {
        self.watch.switch("waiting for weights or a learner");
        if let Some(exit) = self.wait_for_first_weights()? {
            return Ok(exit);
        }
        if let Some(exit) = self.wait_for_learner()? {
            return Ok(exit);
        }
        tracing::debug!(
            actor = self.actor.id(),
            "attached: a learner subscribes to this actor's trajectories"
        );
        self.last_contact = Instant::now();
        while !self.shutdown.requested() {
            self.watch.switch("taking weights");
            self.take_weights()?;
            let recipients = if self.actor.sends_gradients() {
                self.send_gradient()?
            } else {
                self.send_rollout()?
            };
            if recipients > 0 {
                self.counters.delivered += 1;
                self.last_contact = Instant::now();
                if self.counters.delivered == 1 {
                    tracing::debug!(actor = self.actor.id(), "first message delivered");
                    self.mark_progress();
                }
            } else {
                self.counters.undelivered += 1;
                self.watch.switch("waiting for weights or a learner");
                if let Some(exit) = self.recover_learner()? {
                    return Ok(exit);
                }
            }
            self.print_status_if_due();
        }
        Ok(ActorExit::Shutdown)
    }
}

/// Adds the summary of every episode in `finished` to the outgoing message through
/// `push`, counting the episodes and those that could not be summarised.
fn summarise_episodes(
    finished: &[sim::metrics::EpisodeRecord],
    counters: &mut ActorCounters,
    mut push: impl FnMut(EpisodeSummary) -> Result<(), runtime::transport::MessageError>,
) {
    for record in finished {
        counters.episodes += 1;
        let pushed = EpisodeSummary::of_record(record).is_some_and(|s| push(s).is_ok());
        if !pushed {
            counters.summaries_dropped += 1;
        }
    }
}

/// Runs actor `id` of the run `cfg` until shutdown or until the learner has been
/// absent for `options.max_idle` (see the module doc for the protocol). Prints a start
/// line and a status line every `options.status_every` to stderr.
pub fn run_actor(
    cfg: &RunConfig,
    id: u32,
    options: &ActorOptions,
    shutdown: &ShutdownFlag,
) -> Result<ActorReport, ProcessError> {
    let start = Instant::now();
    // Start-up (scene compilation, model) counts as "starting".
    let watch = Stopwatch::start(&format!("actor-{id}"), "starting");
    let actor = Actor::new(cfg, id)?;
    let link = LocalActorLink::open(
        &cfg.runtime.run_id,
        &cfg.runtime.transport_config(),
        &actor.messages(),
    )?;
    tracing::debug!(
        actor = id,
        run = %cfg.runtime.run_id,
        "joined the run's shared-memory services"
    );
    let timing_path = RunDir::new(&cfg.run_dir).timing_path(&format!("actor-{id}"));
    run_on_link(
        cfg,
        actor,
        link,
        (watch, Some(timing_path), start),
        options,
        shutdown,
    )
}

/// Where a remote actor finds its learner.
#[derive(Clone, Debug)]
pub struct RemoteTarget {
    /// The learner's `tcp/HOST:PORT`.
    pub endpoint: String,
    /// The run it must be training.
    pub run_id: String,
    /// The run's credentials (a copy of its `remote-credentials`).
    pub credentials: remote::Credentials,
    /// Where to write this actor's time breakdown (`timing/actor-K.json`), if anywhere.
    pub local_dir: Option<std::path::PathBuf>,
}

/// How long one configuration query waits for the learner's answer.
const CONFIG_QUERY_TIMEOUT: Duration = Duration::from_secs(2);

/// Runs remote actor `id` against the learner at `target`: connects (retrying while
/// the learner is not there yet, up to `options.max_idle`), takes the run's
/// configuration from the learner, then runs the same protocol as a local actor over
/// the network. Refused credentials look like an absent learner (Zenoh fails the open
/// either way): both are retried until `options.max_idle`, then it gives up (exit 3)
/// naming the last error; a learner of another run ends it with an error at once.
pub fn run_remote_actor(
    target: &RemoteTarget,
    id: u32,
    options: &ActorOptions,
    shutdown: &ShutdownFlag,
) -> Result<ActorReport, ProcessError> {
    let start = Instant::now();
    let watch = Stopwatch::start(&format!("actor-{id}"), "starting");
    let idle = || ActorReport {
        exit: ActorExit::LearnerAbsent {
            waited: start.elapsed(),
        },
        counters: ActorCounters::default(),
        policy_version: None,
    };
    let stopped = || ActorReport {
        exit: ActorExit::Shutdown,
        counters: ActorCounters::default(),
        policy_version: None,
    };
    // 1. An authenticated session (Zenoh reports a refused password like an absent
    //    learner, so both are retried and the last error is shown when giving up).
    let mut said = false;
    let mut attempts = 0u64;
    let session = loop {
        attempts += 1;
        tracing::debug!(actor = id, endpoint = %target.endpoint, attempts, "connecting");
        match remote::RemoteSession::connect(&target.endpoint, &target.credentials) {
            Ok(session) => {
                tracing::debug!(actor = id, endpoint = %target.endpoint, attempts, "connected");
                break session;
            }
            Err(error) => {
                if !said {
                    eprintln!("actor {id}: {error}; retrying until a learner answers");
                    said = true;
                }
                if shutdown.requested() {
                    return Ok(stopped());
                }
                if start.elapsed() >= options.max_idle {
                    eprintln!("actor {id}: giving up: {error}");
                    return Ok(idle());
                }
                std::thread::sleep(CYCLE * 5);
            }
        }
    };
    // 2. The run's configuration, from the learner itself.
    let config_json = loop {
        if let Some(json) = session.fetch_config(&target.run_id, CONFIG_QUERY_TIMEOUT)? {
            break json;
        }
        if shutdown.requested() {
            return Ok(stopped());
        }
        if start.elapsed() >= options.max_idle {
            return Ok(idle());
        }
    };
    tracing::debug!(actor = id, run = %target.run_id, "the learner sent the run's configuration");
    let mut cfg: RunConfig = serde_json::from_str(&config_json).map_err(|error| {
        RemoteError::Protocol(format!("the learner's config.json does not parse: {error}"))
    })?;
    cfg.check()
        .map_err(|error| RemoteError::Protocol(format!("the learner's config.json: {error}")))?;
    if let Some(dir) = &target.local_dir {
        cfg.run_dir = dir.clone();
    }
    let actor = Actor::new(&cfg, id)?;
    let link = session.into_link(&target.run_id, &actor.messages())?;
    let timing_path = target
        .local_dir
        .as_ref()
        .map(|dir| RunDir::new(dir).timing_path(&format!("actor-{id}")));
    eprintln!("actor {id}: remote, learner at {}", target.endpoint);
    run_on_link(
        &cfg,
        actor,
        link,
        (watch, timing_path, start),
        options,
        shutdown,
    )
}

/// The protocol on any link, from waiting for weights to the exit line.
fn run_on_link<L: ActorLink>(
    cfg: &RunConfig,
    actor: Actor,
    link: L,
    (watch, timing_path, start): (Stopwatch, Option<std::path::PathBuf>, Instant),
    options: &ActorOptions,
    shutdown: &ShutdownFlag,
) -> Result<ActorReport, ProcessError>
where
    ProcessError: From<L::Error>,
{
    let id = actor.id();
    let layout = actor.trajectory_layout();
    eprintln!(
        "actor {id}: run {} | {} {} {:?}, {} parameters | {} envs x T={} | ready in {:.2} s, \
         waiting for weights (gives up after {} s without a learner)",
        cfg.runtime.run_id,
        cfg.room,
        cfg.model.slug(),
        cfg.preset,
        actor.num_params(),
        layout.envs,
        layout.steps,
        start.elapsed().as_secs_f64(),
        options.max_idle.as_secs_f64(),
    );
    let progress_path = link
        .is_local()
        .then(|| RunDir::new(&cfg.run_dir).progress_path(&format!("actor-{id}")));
    let mut process = ActorProcess {
        actor,
        link,
        options,
        shutdown,
        counters: ActorCounters::default(),
        last_contact: Instant::now(),
        last_cleanup: None,
        last_status: Instant::now(),
        frames_at_last_status: 0,
        rejection_logged: false,
        refused_by_actor: 0,
        watch,
        timing_path,
        progress_path,
    };
    let exit = process.run()?;
    let report = ActorReport {
        exit,
        counters: process.counters,
        policy_version: process.actor.policy_version(),
    };
    let c = report.counters;
    let reason = match exit {
        ActorExit::Shutdown => "shutdown requested".to_string(),
        ActorExit::LearnerAbsent { waited } => {
            format!("no learner for {:.1} s, giving up", waited.as_secs_f64())
        }
    };
    process.log(&format!(
        "{reason}: frames {} | sent {} undelivered {} | episodes {}",
        c.frames, c.delivered, c.undelivered, c.episodes
    ));
    Ok(report)
}
