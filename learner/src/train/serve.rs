//! `learner serve --run-dir DIR`: the learner process of the multi-process system.
//!
//! Plumbing only (event loop, IPC, signals, clocks, files); every number is computed by
//! [`learning::update::Learner`]. One cycle:
//!
//! ```text
//!   receive a round (every actor in turn) ──validate──> bad: counted by reason, dropped
//!        │ valid
//!        v
//!   copy_message_into_batch(view, slot)   M = messages_per_update slots of E columns
//!        │ M slots filled
//!        v
//!   Learner::update(batch) ──> publish weights (version = policy_version)
//!
//!   actor-gradients run: each message is a rollout's gradient (validated, summed,
//!   weighted by environments); M of them ──> Learner::apply_gradient ──> publish
//!        │
//!   every log_every_s: progress line + metrics.csv row
//!   every checkpoint_every_s: atomic checkpoint, prune to keep_checkpoints
//! ```
//!
//! Every transport is a [`LearnerLink`]: shared memory always
//! ([`LocalLearnerLink`]), and for remote actors (`runtime.listen`, `learner train
//! --listen quic/HOST:PORT`) a [`RemoteLearnerLink`] around the Zenoh
//! [`LearnerGateway`]. Their messages join one round, where they are validated and
//! copied alike (a network message that does not decode, or belongs to another run,
//! is counted as `malformed` / `wrong-run`); every link publishes the weights (the
//! network at most ten times a second).
//!
//! Shutdown protocol: the loop ends when the frame budget is reached or SIGINT/SIGTERM
//! sets the [`ShutdownFlag`] (checked every cycle; an idle cycle sleeps at most
//! [`RECEIVE_CYCLE`] in the local link's `wait`, which a signal interrupts). A partly
//! filled batch is discarded, a final checkpoint is written, `final: updates N frames
//! F` is printed, and every link is closed (removing this process's shared memory).
//! Exit code 0.
//!
//! Resume: the newest checkpoint that reads cleanly is restored (weights, optimizer,
//! counters: the update count and policy version continue from it). Newer checkpoints
//! that fail to read are reported and renamed to `*.ckpt.corrupt`, so that neither the
//! next resume nor pruning ever considers them again.

use crate::metrics_csv::{MetricsCsv, MetricsLog, MetricsRow};
use crate::train::common::{EPISODE_WINDOW, learner_config, progress_line};
use crate::train::persistence::{CheckpointSchedule, CheckpointWriter, resume};
use anyhow::{Context, Result};
use learning::loss::LossStats;
use learning::model::ModelDims;
use learning::trajectory::TrajectoryBatch;
use learning::update::{Learner, UpdateStats};
use remote::{LearnerGateway, RemoteLearnerLink};
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use runtime::setup;
use runtime::timing::Stopwatch;
use runtime::transport::learner_link::{DropCounts, DropReason, SequenceGaps};
use runtime::transport::learner_link::{
    LearnerLink, LinkActors, LocalLearnerLink, ReceivedMessage, Round, describe_actors,
};
use runtime::transport::{
    Expectation, GradientExpectation, GradientView, LOSS_TERMS, ShutdownFlag, TrajectoryLayout,
    ValueDomain, WeightsExpectation, copy_message_into_batch, loss_from_terms,
};
use sim::metrics::EpisodeWindow;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Sleep of an idle cycle (no trajectory queued): short enough that a message waits at
/// most 10 ms and the shutdown flag is checked 100 times a second, long enough that an
/// idle learner costs no CPU.
pub const RECEIVE_CYCLE: Duration = Duration::from_millis(10);

/// Seconds without a valid trajectory before the learner says it is waiting (once per
/// interval), so a run without actors is visible in the log.
const WAITING_NOTICE_S: f64 = 10.0;

/// Flags of the hidden `learner serve` subcommand.
#[derive(clap::Args, Clone, Debug)]
pub struct ServeArgs {
    /// Run directory holding config.json (written by `learner train`).
    #[arg(long)]
    pub run_dir: PathBuf,
}

/// The run-directory files the learner listens for remote actors with.
pub fn listener_files(run_dir: &RunDir) -> remote::ListenerFiles {
    remote::ListenerFiles {
        credentials: run_dir.remote_credentials_path(),
        dictionary: run_dir.remote_dictionary_path(),
        tls_authority: run_dir.remote_tls_authority_path(),
    }
}

/// Why the serve loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// `config.frames` frames were trained.
    BudgetReached,
    /// SIGINT or SIGTERM.
    Signal,
}

/// What a finished `learner serve` reports.
#[derive(Clone, Debug)]
pub struct ServeSummary {
    /// Why it stopped.
    pub stop: StopReason,
    /// Update counter at the end (continues across resumes).
    pub updates: u64,
    /// Frames trained at the end (continues across resumes).
    pub frames: u64,
    /// Updates done by this process.
    pub updates_this_process: u64,
    /// Messages dropped by this process.
    pub dropped: DropCounts,
    /// The final checkpoint.
    pub checkpoint: PathBuf,
}

/// The serial trainer's progress line plus the multi-process counters.
fn serve_progress_line(
    row: &MetricsRow,
    budget: u64,
    dropped: &DropCounts,
    gaps: &SequenceGaps,
    actors: &str,
) -> String {
    let breakdown = dropped.breakdown();
    format!(
        "{} | dropped {}{} | lost {} | actors {}",
        progress_line(row, budget),
        dropped.total(),
        if breakdown.is_empty() {
            String::new()
        } else {
            format!(" ({breakdown})")
        },
        gaps.lost(),
        actors
    )
}

/// Writes the learner's time breakdown into the run directory (best effort: a full
/// disk must not stop training; the next write tries again).
fn save_timing(watch: &Stopwatch, frames: u64, run_dir: &RunDir) {
    let path = run_dir.timing_path("learner");
    if let Err(error) = watch.breakdown(frames).save(&path) {
        eprintln!("cannot write {}: {error}", path.display());
    }
}

/// An actor-gradients run's next update, gathered from the gradient messages: the
/// sum of their gradients and loss terms, each weighted by its environments (divided
/// by all of them when the update is made: the loss averages over environments, so
/// that is the gradient of all the rollouts at once), their frames, and the policy
/// version each environment acted with.
struct GradientSum {
    gradient: Vec<f32>,
    /// The loss terms in the message's order ([`runtime::transport::loss_terms`]).
    loss_terms: [f64; LOSS_TERMS],
    envs: usize,
    frames: u64,
    policy_versions: Vec<u64>,
}

impl GradientSum {
    fn new(num_params: usize) -> GradientSum {
        GradientSum {
            gradient: vec![0.0; num_params],
            loss_terms: [0.0; LOSS_TERMS],
            envs: 0,
            frames: 0,
            policy_versions: Vec::new(),
        }
    }

    fn add(&mut self, view: &GradientView<'_>) {
        let envs = view.envs();
        let weight = envs as f32;
        for (sum, g) in self.gradient.iter_mut().zip(view.gradient()) {
            *sum += weight * g;
        }
        for (sum, term) in self.loss_terms.iter_mut().zip(view.loss_terms()) {
            *sum += envs as f64 * term;
        }
        self.envs += envs;
        self.frames += view.frames();
        self.policy_versions
            .extend(std::iter::repeat_n(view.policy_version(), envs));
    }

    /// Turns the weighted sums into weighted means (once every message is in) and
    /// returns the update's loss.
    fn finish(&mut self) -> LossStats {
        let envs = self.envs.max(1);
        let share = 1.0 / envs as f32;
        for g in &mut self.gradient {
            *g *= share;
        }
        loss_from_terms(self.loss_terms.map(|term| term / envs as f64))
    }

    fn clear(&mut self) {
        self.gradient.fill(0.0);
        self.loss_terms = [0.0; LOSS_TERMS];
        self.envs = 0;
        self.frames = 0;
        self.policy_versions.clear();
    }
}

/// What the learner takes from its actors: trajectories, copied into the update's
/// batch, or (an actor-gradients run) the gradients of them, summed.
enum Incoming {
    /// The update batch: `messages_per_update` slots of E columns.
    Trajectories(TrajectoryBatch),
    /// What every gradient message is checked against, and the update's sum so far.
    Gradients(GradientExpectation, GradientSum),
}

/// The learner's intake: validated messages copied into the next update's batch (or
/// summed into its gradient), with the episode window and the drop and gap counters
/// they feed.
struct Intake {
    incoming: Incoming,
    /// Slots of `batch` filled so far.
    filled: usize,
    messages_per_update: usize,
    window: EpisodeWindow,
    dropped: DropCounts,
    gaps: SequenceGaps,
    /// When the last message was taken (for the "waiting for trajectories" notice).
    last_message: Instant,
}

impl Intake {
    fn new(
        cfg: &RunConfig,
        dims: &ModelDims,
        messages_per_update: usize,
        gradients: Option<GradientExpectation>,
    ) -> Intake {
        let incoming = match gradients {
            Some(expectation) => {
                Incoming::Gradients(expectation, GradientSum::new(expectation.num_params))
            }
            None => Incoming::Trajectories(TrajectoryBatch::zeros(
                cfg.rollout,
                messages_per_update * cfg.envs,
                dims,
            )),
        };
        Intake {
            incoming,
            filled: 0,
            messages_per_update,
            window: EpisodeWindow::new(EPISODE_WINDOW),
            dropped: DropCounts::default(),
            gaps: SequenceGaps::default(),
            last_message: Instant::now(),
        }
    }

    /// Validates one received message (local or remote: the same validation) and
    /// copies it into the next free slot (or counts why it was dropped); a local sample
    /// is released at once. True when the batch is full (and the next message starts a
    /// new one).
    fn take(&mut self, received: Box<dyn ReceivedMessage>, expectation: &Expectation) -> bool {
        let copied = match &mut self.incoming {
            Incoming::Trajectories(batch) => match received.view(expectation) {
                Ok(view) => {
                    self.gaps.observe(view.actor_id(), view.sequence());
                    for summary in view.episodes() {
                        self.window.push(summary.record());
                    }
                    copy_message_into_batch(&view, self.filled, batch)
                        .map_err(|_| DropReason::Shape)
                }
                Err(error) => Err(DropReason::of(&error)),
            },
            Incoming::Gradients(expectation, sum) => match received.gradient_view(expectation) {
                Ok(view) => {
                    self.gaps.observe(view.actor_id(), view.sequence());
                    for summary in view.episodes() {
                        self.window.push(summary.record());
                    }
                    sum.add(&view);
                    Ok(())
                }
                Err(error) => Err(DropReason::of(&error)),
            },
        };
        drop(received);
        match copied {
            Ok(()) => {
                self.filled += 1;
                self.last_message = Instant::now();
            }
            Err(reason) => self.dropped.count(reason),
        }
        if self.filled == self.messages_per_update {
            self.filled = 0;
            true
        } else {
            false
        }
    }
}

/// Writes the metrics row and the progress line of `stats` when one is due
/// ([`MetricsLog`]), with the multi-process counters; true when it logged.
fn log_if_due(
    log: &mut MetricsLog,
    cfg: &RunConfig,
    stats: &UpdateStats,
    intake: &Intake,
    actors: &str,
) -> Result<bool> {
    let Some(mut row) = log.row_if_due((cfg.log_every_s, cfg.frames), stats, &intake.window) else {
        return Ok(false);
    };
    row.messages_dropped = intake.dropped.total();
    row.messages_lost = intake.gaps.lost();
    log.append(&row, stats.counters.updates)?;
    say!(
        "{}",
        serve_progress_line(&row, cfg.frames, &intake.dropped, &intake.gaps, actors)
    );
    Ok(true)
}

/// `learner serve`: runs the learner process until the budget or a signal (see the
/// module doc). Installs the signal handlers first.
pub fn serve(args: &ServeArgs) -> Result<ServeSummary> {
    let shutdown = ShutdownFlag::install()?;
    let mut watch = Stopwatch::start("learner", "starting");
    let run_dir = &RunDir::new(&args.run_dir);
    let cfg = run_dir.read_config()?;
    std::fs::create_dir_all(run_dir.checkpoints_dir())
        .with_context(|| format!("cannot create {}", run_dir.checkpoints_dir().display()))?;
    let config_json = serde_json::to_string_pretty(&cfg)?;

    // Model, learner, resume.
    let model = setup::model_for_run(&cfg)?;
    let dims = *model.dims();
    let layout_hash = model.layout().layout_hash();
    let mut learner = Learner::new(model, learner_config(&cfg), cfg.seed);
    // With the actors' gradients the learner makes only the optimizer step.
    let update_threads = if cfg.runtime.actor_gradients {
        1
    } else {
        cfg.update_threads(true)
    };
    learner.set_threads(update_threads);
    // The learner process draws no random numbers: the state is carried unchanged
    // from checkpoint to checkpoint.
    let rng = resume(&mut learner, run_dir, cfg.seed)?;
    tracing::debug!(
        updates = learner.counters().updates,
        frames = learner.counters().frames,
        "learner state ready (resumed from a checkpoint when updates > 0)"
    );
    let writer = CheckpointWriter {
        rng,
        config_json: &config_json,
        run_dir,
        keep: cfg.runtime.keep_checkpoints,
    };
    let mut checkpoints =
        CheckpointSchedule::start(writer, cfg.frames, &learner, cfg.runtime.checkpoint_every_s)?;

    // Transport: shared memory always (one node, the run's two services, our two
    // ports), the network when the run listens; every link is handled alike below.
    let layout = TrajectoryLayout::new(
        cfg.rollout,
        cfg.envs,
        dims.visual_len,
        dims.detections_len(),
    )?;
    let expectation = Expectation {
        layout_hash,
        layout,
        num_actions: dims.num_actions as u32,
        domain: ValueDomain::navigation(dims.num_actions as usize),
    };
    let local = LocalLearnerLink::open(
        &cfg.runtime.run_id,
        &cfg.runtime.transport_config(),
        expectation,
        WeightsExpectation {
            layout_hash,
            len: learner.params().len(),
        },
    )?;
    let mut links: Vec<Box<dyn LearnerLink>> = vec![Box::new(local)];
    if let Some(endpoint) = &cfg.runtime.listen {
        let gateway = LearnerGateway::listen(
            endpoint,
            &cfg.runtime.run_id,
            &listener_files(run_dir),
            &config_json,
            layout.total_len(),
        )
        .with_context(|| format!("cannot listen for remote actors on {endpoint}"))?;
        let transport = remote::session::check_endpoint(gateway.endpoint())?;
        say!(
            "listening for remote actors on {} ({}): actor --connect {} --run-id {} --credentials {} --id K",
            gateway.endpoint(),
            transport.description(),
            gateway.endpoint(),
            cfg.runtime.run_id,
            run_dir.remote_credentials_path().display()
        );
        links.push(Box::new(RemoteLearnerLink::new(gateway, layout_hash)));
    }
    for link in &mut links {
        link.publish_weights(learner.counters().policy_version, learner.params())?;
    }
    let actors = |links: &[Box<dyn LearnerLink>]| {
        let each: Vec<LinkActors> = links.iter().map(|link| link.actors()).collect();
        describe_actors(&each)
    };

    // Buffers, reused for the whole run.
    let messages_per_update = cfg.runtime.messages_per_update.max(1);
    let gradients = cfg.runtime.actor_gradients.then(|| GradientExpectation {
        layout_hash,
        layout,
        num_actions: dims.num_actions as u32,
        num_params: learner.params().len(),
    });
    let mut intake = Intake::new(&cfg, &dims, messages_per_update, gradients);
    let (csv, wall_offset_s) =
        MetricsCsv::open_resumed(&run_dir.metrics_path(), learner.counters().frames)?;
    let mut progress = MetricsLog::new((csv, wall_offset_s), learner.counters());

    say!(
        "learner: {} {} ({:?}, {} parameters), {} messages x {} envs x T={} per update, {}, {} frames; run {}",
        cfg.room,
        cfg.model.slug(),
        cfg.preset,
        learner.params().len(),
        messages_per_update,
        cfg.envs,
        cfg.rollout,
        if cfg.runtime.actor_gradients {
            "gradients computed by the actors".to_string()
        } else {
            format!("{update_threads} update thread(s)")
        },
        cfg.frames,
        cfg.runtime.run_id
    );

    let start_updates = learner.counters().updates;
    let start_frames = learner.counters().frames;
    let mut last: Option<UpdateStats> = None;
    let mut pending: Round = VecDeque::new();

    let stop = loop {
        if shutdown.requested() {
            break StopReason::Signal;
        }
        if learner.counters().frames >= cfg.frames {
            break StopReason::BudgetReached;
        }
        // A (re)started actor gets the latest weights: a local one from history at
        // once, a remote one from the next broadcast (repeated every second).
        for link in &mut links {
            link.keep_weights_current(learner.counters().policy_version, learner.params())?;
        }

        // Drain the queue until a batch is complete.
        // A round takes turns between the actors (see receive_round); its samples stay
        // borrowed until worked off, also across an update.
        if pending.is_empty() {
            watch.switch("receiving");
            // At most what one update needs from a link with flow control: the rest
            // waits unacknowledged, so remote actors keep few messages in flight
            // (their policy lag stays low).
            for link in &mut links {
                link.receive(messages_per_update, &mut pending, &mut intake.dropped)?;
            }
        }
        let received_any = !pending.is_empty();
        while let Some(received) = pending.pop_front() {
            watch.switch("validating and copying");
            let batch_full = intake.take(received, &expectation);
            if batch_full {
                let update = match &mut intake.incoming {
                    Incoming::Trajectories(batch) => learner.update_marked(batch, &mut watch),
                    Incoming::Gradients(_, sum) => {
                        let loss = sum.finish();
                        let update = learner.apply_gradient(
                            &sum.gradient,
                            (sum.frames, loss),
                            &sum.policy_versions,
                            &mut watch,
                        );
                        sum.clear();
                        update
                    }
                };
                match update {
                    Ok(stats) => {
                        if last.is_none() {
                            // The first update of this process: the supervisor counts
                            // a later death as an incident, not a failed start.
                            let marker = run_dir.progress_path("learner");
                            if let Err(error) = runtime::run_dir::mark_progress(&marker) {
                                eprintln!(
                                    "cannot record progress at {}: {error}",
                                    marker.display()
                                );
                            }
                        }
                        last = Some(stats);
                        watch.switch("publishing weights");
                        for link in &mut links {
                            link.publish_weights(stats.counters.policy_version, learner.params())?;
                        }
                        if checkpoints.snapshot_due(&learner) {
                            watch.switch("checkpointing");
                            let path = checkpoints.snapshot(&learner)?;
                            tracing::debug!(path = %path.display(), "selection snapshot written");
                        }
                    }
                    Err(error) => {
                        eprintln!("dropped a batch of {messages_per_update} messages: {error}");
                        for _ in 0..messages_per_update {
                            intake.dropped.count(DropReason::UpdateRejected);
                        }
                    }
                }
                break;
            }
        }

        let counters = learner.counters();
        if let Some(stats) = &last {
            watch.switch("logging");
            if log_if_due(&mut progress, &cfg, stats, &intake, &actors(&links))? {
                save_timing(&watch, counters.frames - start_frames, run_dir);
            }
        }
        if intake.last_message.elapsed().as_secs_f64() >= WAITING_NOTICE_S {
            say!(
                "waiting for trajectories: {} actor(s) connected, dropped {}",
                actors(&links),
                intake.dropped.total()
            );
            intake.last_message = Instant::now();
        }

        // Periodic checkpoint: a copy of the state here, the write on its own thread.
        if checkpoints.periodic_due(&learner) {
            watch.switch("checkpointing");
            checkpoints.offer(&learner);
            tracing::debug!(
                updates = learner.counters().updates,
                "periodic checkpoint handed to the writer thread"
            );
        }

        if !received_any {
            watch.switch("waiting for trajectories");
            // The first link (shared memory) waits: a signal ends it early.
            links[0].wait(RECEIVE_CYCLE);
        }
    };

    // Final checkpoint, always (also on a signal: nothing newer than it is lost),
    // after the periodic write in flight.
    watch.switch("checkpointing");
    let checkpoint = checkpoints.finish(&learner)?;
    let counters = learner.counters();
    save_timing(&watch, counters.frames - start_frames, run_dir);
    say!(
        "checkpoint {} ({})",
        checkpoint.display(),
        match stop {
            StopReason::BudgetReached => "budget reached",
            StopReason::Signal => "stopped by signal",
        }
    );
    say!(
        "final: updates {} frames {}",
        counters.updates,
        counters.frames
    );
    for link in links {
        if let Some(line) = link.close() {
            say!("{line}");
        }
    }
    Ok(ServeSummary {
        stop,
        updates: counters.updates,
        frames: counters.frames,
        updates_this_process: counters.updates - start_updates,
        dropped: intake.dropped,
        checkpoint,
    })
}
