//! `learner serve --run-dir DIR`: the learner process of the multi-process system.
//!
//! Plumbing only (event loop, IPC, signals, clocks, files); every number is computed by
//! [`learning::update::Learner`]. One cycle:
//!
//! ```text
//!   Intake (intake.rs): receive a round (every actor in turn) ──validate──> bad:
//!        │ valid                                       counted by reason, dropped
//!        v
//!   copy_message_into_batch(view, slot)   M = messages_per_update slots of E columns
//!        │ M slots filled (the rest of the round stays pending)
//!        v
//!   LearnerProcess::update: Learner::update(batch) ──> publish weights
//!                                                      (version = policy_version)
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
use crate::train::common::{learner_config, progress_line};
use crate::train::intake::{Intake, ReadyUpdate};
use crate::train::persistence::{CheckpointSchedule, CheckpointWriter, resume};
use anyhow::{Context, Result};
use learning::update::{Learner, UpdateStats};
use remote::{LearnerGateway, RemoteLearnerLink};
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use runtime::setup;
use runtime::timing::Stopwatch;
use runtime::transport::learner_link::{DropCounts, SequenceGaps};
use runtime::transport::learner_link::{
    LearnerLink, LinkActors, LocalLearnerLink, describe_actors,
};
use runtime::transport::{
    Expectation, GradientExpectation, ShutdownFlag, TrajectoryLayout, ValueDomain,
    WeightsExpectation,
};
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

/// Writes the metrics row and the progress line of `stats` when one is due
/// ([`MetricsLog`]), with the multi-process counters; true when it logged.
fn log_row_if_due(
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

/// The learner process once set up: the learner, its links to the actors, the intake
/// and the schedules of checkpoints and metrics rows, with the clock that times them.
struct LearnerProcess<'a> {
    cfg: RunConfig,
    run_dir: &'a RunDir,
    learner: Learner,
    links: Vec<Box<dyn LearnerLink>>,
    expectation: Expectation,
    intake: Intake,
    checkpoints: CheckpointSchedule<'a>,
    progress: MetricsLog,
    watch: Stopwatch,
    /// The last update's statistics (none before this process's first update).
    last: Option<UpdateStats>,
    start_updates: u64,
    start_frames: u64,
}

/// `learner serve`: runs the learner process until the budget or a signal (see the
/// module doc). Installs the signal handlers first.
pub fn serve(args: &ServeArgs) -> Result<ServeSummary> {
    let shutdown = ShutdownFlag::install()?;
    let watch = Stopwatch::start("learner", "starting");
    let run_dir = &RunDir::new(&args.run_dir);
    let cfg = run_dir.read_config()?;
    let config_json = serde_json::to_string_pretty(&cfg)?;
    let mut process = LearnerProcess::start(cfg, &config_json, run_dir, watch)?;
    let stop = process.run(&shutdown)?;
    process.finish(stop)
}

impl<'a> LearnerProcess<'a> {
    /// Restores the learner from the run's newest checkpoint, opens every link and
    /// publishes the weights.
    fn start(
        cfg: RunConfig,
        config_json: &'a str,
        run_dir: &'a RunDir,
        watch: Stopwatch,
    ) -> Result<LearnerProcess<'a>> {
        std::fs::create_dir_all(run_dir.checkpoints_dir())
            .with_context(|| format!("cannot create {}", run_dir.checkpoints_dir().display()))?;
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
            config_json,
            run_dir,
            keep: cfg.runtime.keep_checkpoints,
        };
        let checkpoints = CheckpointSchedule::start(
            writer,
            cfg.frames,
            &learner,
            cfg.runtime.checkpoint_every_s,
        )?;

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
            domain: ValueDomain::navigation(dims.num_actions),
        };
        let links = open_links(&cfg, config_json, run_dir, expectation, &learner)?;

        let messages_per_update = cfg.runtime.messages_per_update.max(1);
        let gradients = cfg.runtime.actor_gradients.then(|| GradientExpectation {
            layout_hash,
            layout,
            num_actions: dims.num_actions as u32,
            num_params: learner.params().len(),
        });
        let intake = Intake::new(
            (cfg.rollout, cfg.envs),
            &dims,
            messages_per_update,
            gradients,
        );
        let (csv, wall_offset_s) =
            MetricsCsv::open_resumed(&run_dir.metrics_path(), learner.counters().frames)?;
        let progress = MetricsLog::new((csv, wall_offset_s), learner.counters());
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
        let counters = learner.counters();
        Ok(LearnerProcess {
            cfg,
            run_dir,
            learner,
            links,
            expectation,
            intake,
            checkpoints,
            progress,
            watch,
            last: None,
            start_updates: counters.updates,
            start_frames: counters.frames,
        })
    }

    /// The event loop: until the budget or a signal, keep the actors' weights current,
    /// work off what arrived into updates, log and checkpoint when due, and wait when
    /// nothing came.
    fn run(&mut self, shutdown: &ShutdownFlag) -> Result<StopReason> {
        loop {
            if shutdown.requested() {
                return Ok(StopReason::Signal);
            }
            if self.learner.counters().frames >= self.cfg.frames {
                return Ok(StopReason::BudgetReached);
            }
            // A (re)started actor gets the latest weights: a local one from history at
            // once, a remote one from the next broadcast (repeated every second).
            let policy_version = self.learner.counters().policy_version;
            for link in &mut self.links {
                link.keep_weights_current(policy_version, self.learner.params())?;
            }
            self.watch.switch("receiving");
            let received_any = self.intake.receive(&mut self.links)?;
            self.watch.switch("validating and copying");
            if let Some(ready) = self.intake.next_update(&self.expectation) {
                let update = update_step(&mut self.learner, ready, &mut self.watch);
                self.after_update(update)?;
            }
            self.log_if_due()?;
            self.checkpoint_if_due();
            if !received_any {
                self.watch.switch("waiting for trajectories");
                // The first link (shared memory) waits: a signal ends it early.
                self.links[0].wait(RECEIVE_CYCLE);
            }
        }
    }

    /// After an update: marks the process's progress once, publishes the weights and
    /// writes a selection snapshot when one is due; a refused update drops its
    /// messages.
    fn after_update(&mut self, update: Result<UpdateStats>) -> Result<()> {
        let stats = match update {
            Ok(stats) => stats,
            Err(error) => {
                let messages = self.intake.messages_per_update();
                eprintln!("dropped a batch of {messages} messages: {error}");
                self.intake.count_rejected_update();
                return Ok(());
            }
        };
        if self.last.is_none() {
            // The first update of this process: the supervisor counts a later death as
            // an incident, not a failed start.
            let marker = self.run_dir.progress_path("learner");
            if let Err(error) = runtime::run_dir::mark_progress(&marker) {
                eprintln!("cannot record progress at {}: {error}", marker.display());
            }
        }
        self.last = Some(stats);
        self.watch.switch("publishing weights");
        for link in &mut self.links {
            link.publish_weights(stats.counters.policy_version, self.learner.params())?;
        }
        if self.checkpoints.snapshot_due(&self.learner) {
            self.watch.switch("checkpointing");
            let path = self.checkpoints.snapshot(&self.learner)?;
            tracing::debug!(path = %path.display(), "selection snapshot written");
        }
        Ok(())
    }

    /// The metrics row and progress line when one is due (with the time breakdown),
    /// and the "waiting for trajectories" notice when none came for a while.
    fn log_if_due(&mut self) -> Result<()> {
        if let Some(stats) = &self.last {
            self.watch.switch("logging");
            let actors = actors_line(&self.links);
            if log_row_if_due(&mut self.progress, &self.cfg, stats, &self.intake, &actors)? {
                let frames = self.learner.counters().frames - self.start_frames;
                save_timing(&self.watch, frames, self.run_dir);
            }
        }
        if self.intake.last_message.elapsed().as_secs_f64() >= WAITING_NOTICE_S {
            say!(
                "waiting for trajectories: {} actor(s) connected, dropped {}",
                actors_line(&self.links),
                self.intake.dropped.total()
            );
            self.intake.last_message = Instant::now();
        }
        Ok(())
    }

    /// Periodic checkpoint: a copy of the state here, the write on its own thread.
    fn checkpoint_if_due(&mut self) {
        if self.checkpoints.periodic_due(&self.learner) {
            self.watch.switch("checkpointing");
            self.checkpoints.offer(&self.learner);
            tracing::debug!(
                updates = self.learner.counters().updates,
                "periodic checkpoint handed to the writer thread"
            );
        }
    }

    /// The final checkpoint, always (also on a signal: nothing newer than it is lost),
    /// after the periodic write in flight; then every link is closed.
    fn finish(mut self, stop: StopReason) -> Result<ServeSummary> {
        self.watch.switch("checkpointing");
        let checkpoint = self.checkpoints.finish(&self.learner)?;
        let counters = self.learner.counters();
        save_timing(
            &self.watch,
            counters.frames - self.start_frames,
            self.run_dir,
        );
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
        for link in self.links {
            if let Some(line) = link.close() {
                say!("{line}");
            }
        }
        Ok(ServeSummary {
            stop,
            updates: counters.updates,
            frames: counters.frames,
            updates_this_process: counters.updates - self.start_updates,
            dropped: self.intake.dropped,
            checkpoint,
        })
    }
}

/// One update from a complete intake: the learner's update of the trajectory batch,
/// or the optimizer step with the actors' summed gradients (cleared after).
fn update_step(
    learner: &mut Learner,
    ready: ReadyUpdate<'_>,
    watch: &mut Stopwatch,
) -> Result<UpdateStats> {
    let stats = match ready {
        ReadyUpdate::Trajectories(batch) => learner.update_marked(batch, watch)?,
        ReadyUpdate::Gradients(sum) => {
            let loss = sum.finish();
            let update = learner.apply_gradient(
                &sum.gradient,
                (sum.frames, loss),
                &sum.policy_versions,
                watch,
            );
            sum.clear();
            update?
        }
    };
    Ok(stats)
}

/// Transport: shared memory always (one node, the run's two services, our two ports),
/// the network when the run listens; every link is handled alike. Publishes the
/// learner's weights on each.
fn open_links(
    cfg: &RunConfig,
    config_json: &str,
    run_dir: &RunDir,
    expectation: Expectation,
    learner: &Learner,
) -> Result<Vec<Box<dyn LearnerLink>>> {
    let layout_hash = expectation.layout_hash;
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
            config_json,
            expectation.layout.total_len(),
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
    Ok(links)
}

/// The progress line's description of the connected actors, over every link.
fn actors_line(links: &[Box<dyn LearnerLink>]) -> String {
    let each: Vec<LinkActors> = links.iter().map(|link| link.actors()).collect();
    describe_actors(&each)
}
