//! The serial trainer: actor and learner logic in one process. E environments are
//! stepped in lockstep by [`runtime::rollout::RolloutCollector`], every T steps the
//! batch goes straight into [`Learner::update_reusing`] (V-trace actor-critic,
//! RMSProp), and the new weights act at once, so the policy lag is always 0. Because
//! the update starts from the weights the rollout acted with, it reuses the rollout's
//! forward activations (`learning::model::RolloutActivations`) and only runs the
//! bootstrap forward and the backward pass. It is the correctness reference for the
//! multi-process system and the baseline that system must beat.
//!
//! Plumbing (run directory, clock, progress lines, CSV) lives in [`train_serial`];
//! the math is all in `learning`.

use crate::metrics_csv::{MetricsCsv, MetricsLog};
use crate::train::common::{EPISODE_WINDOW, learner_config, progress_line};
use crate::train::flags::RunConfig;
use crate::train::persistence::{self, CheckpointSchedule, CheckpointWriter};
use anyhow::{Context, Result};
use learning::model::{ActingWeights, Policy, RolloutActivations};
use learning::update::{Learner, UpdateStats};
use runtime::run_dir::RunDir;
use runtime::setup;
use runtime::timing::Stopwatch;
use runtime::transport::ShutdownFlag;
use sim::metrics::EpisodeWindow;
use std::path::PathBuf;

use std::time::Instant;

/// What a finished serial run reports.
#[derive(Clone, Debug)]
pub struct SerialSummary {
    pub frames: u64,
    pub updates: u64,
    pub episodes: u64,
    pub wall_s: f64,
    /// Rolling success rate over the last [`EPISODE_WINDOW`] episodes, in [0, 1].
    pub success_rate: f64,
    /// Rolling SPL over the last [`EPISODE_WINDOW`] episodes, in [0, 1].
    pub spl: f64,
    /// Path of the final checkpoint.
    pub checkpoint: PathBuf,
    /// Stopped by SIGINT/SIGTERM before the budget (the checkpoint lets it resume).
    pub interrupted: bool,
}

/// Trains until `cfg.frames` frames in this process, printing a progress line every
/// `cfg.log_every_s` seconds (when `verbose`) and appending to `metrics.csv`. A run
/// directory that already holds checkpoints is continued from its newest readable one
/// (the CLI only allows that with `--resume`). Checkpoints every
/// `cfg.runtime.checkpoint_every_s` (the last `keep_checkpoints` kept), a selection
/// snapshot after each tenth of the budget, and a final checkpoint at the end or when
/// `shutdown` (SIGINT/SIGTERM, when the caller installed it) is set; then
/// `interrupted` is set.
pub fn train_serial(
    cfg: &RunConfig,
    verbose: bool,
    shutdown: Option<&ShutdownFlag>,
) -> Result<SerialSummary> {
    let mut watch = Stopwatch::start("serial", "starting");
    // Run directory and config.json.
    let run_dir = &RunDir::new(&cfg.run_dir);
    let config_json = run_dir.create_with_config(cfg)?;

    // Model and learner, resumed from the run's newest checkpoint if it has one.
    let model = setup::model_for_run(cfg)?;
    let policy = Policy::Network(Box::new(model.clone()));
    let mut learner = Learner::new(model, learner_config(cfg), cfg.seed);
    learner.set_threads(cfg.update_threads(false));
    let rng = persistence::resume(&mut learner, run_dir, cfg.seed)?;
    let writer = CheckpointWriter {
        rng,
        config_json: &config_json,
        run_dir,
        keep: cfg.runtime.keep_checkpoints,
    };
    let resumed_at = learner.counters();
    let mut checkpoints =
        CheckpointSchedule::start(writer, cfg.frames, &learner, cfg.runtime.checkpoint_every_s)?;
    let mut metrics = MetricsLog::new(
        MetricsCsv::open_resumed(&run_dir.metrics_path(), resumed_at.frames)?,
        resumed_at,
    );

    // Environments: a resumed run draws a fresh stream (episodes in flight at the
    // checkpoint are not restored), determined by the run seed and the update count.
    let mut collector = setup::training_collector(
        cfg,
        sim::seeds::serial_stream_seed(cfg.seed, resumed_at.updates),
    )?;
    let mut batch = collector.batch(cfg.rollout);
    let mut activations = RolloutActivations::new();
    let mut window = EpisodeWindow::new(EPISODE_WINDOW);
    let mut finished = Vec::new();

    if verbose {
        println!(
            "serial training: {} {} ({:?}, {} parameters), {} envs x T={}, {} update thread(s), {} frames{}; run dir {}",
            cfg.room,
            cfg.model.slug(),
            cfg.preset,
            learner.params().len(),
            cfg.envs,
            cfg.rollout,
            cfg.update_threads(false),
            cfg.frames,
            if cfg.with_stop { ", with stop" } else { "" },
            cfg.run_dir.display()
        );
    }

    let start = Instant::now();
    let mut last: Option<UpdateStats> = None;
    let mut interrupted = false;
    while learner.counters().frames < cfg.frames {
        if shutdown.is_some_and(ShutdownFlag::requested) {
            interrupted = true;
            break;
        }
        let version = learner.counters().policy_version;
        finished.clear();
        batch.policy_versions.fill(version);
        collector.set_learner_frames(learner.counters().frames);
        // On-policy: the update starts from the weights the rollout acts with, so it
        // reuses the rollout's forward pass instead of recomputing it.
        let acting = ActingWeights::of(learner.weights_generation(), learner.params());
        collector.collect_keeping(
            &policy,
            learner.params(),
            &mut batch,
            &mut finished,
            &mut watch,
            (&mut activations, acting),
        )?;
        for &episode in &finished {
            window.push(episode);
        }
        let stats = learner
            .update_reusing(&batch, &mut activations, &mut watch)
            .context("update failed")?;
        last = Some(stats);
        watch.switch("checkpointing");
        if checkpoints.snapshot_due(&learner) {
            checkpoints.snapshot(&learner)?;
        }
        if checkpoints.periodic_due(&learner) {
            checkpoints.offer(&learner);
        }
        watch.switch("logging");
        if let Some(row) = metrics.row_if_due((cfg.log_every_s, cfg.frames), &stats, &window) {
            metrics.append(&row, stats.counters.updates)?;
            if verbose {
                println!("{}", progress_line(&row, cfg.frames));
            }
        }
    }

    // Final checkpoint (the serial loop draws its random numbers from the collector,
    // whose stream a resumed run re-seeds; the checkpoint carries the run's RNG state).
    watch.switch("checkpointing");
    let checkpoint = checkpoints.finish(&learner)?;
    let counters = learner.counters();
    let timing = watch.breakdown(counters.frames - resumed_at.frames);
    let timing_path = run_dir.timing_path("serial");
    if let Err(error) = timing.save(&timing_path) {
        eprintln!("cannot write {}: {error}", timing_path.display());
    }
    let summary = SerialSummary {
        frames: counters.frames,
        updates: counters.updates,
        episodes: window.total(),
        wall_s: start.elapsed().as_secs_f64(),
        success_rate: window.success_rate(),
        spl: window.spl(),
        checkpoint,
        interrupted,
    };
    if verbose {
        print_summary(&summary, resumed_at.frames, window.len(), last.as_ref());
        println!("time: {}", timing.line());
    }
    Ok(summary)
}

/// The serial run's closing lines: frames, time, rate, the rolling SR/SPL, the final
/// learning rate and the checkpoint.
fn print_summary(
    summary: &SerialSummary,
    frames_at_start: u64,
    window_len: usize,
    last: Option<&UpdateStats>,
) {
    let frames_per_s = (summary.frames - frames_at_start) as f64 / summary.wall_s.max(1e-9);
    println!(
        "{}: {} frames, {:.1} s in this process ({:.0} frames/s), {} updates, {} episodes; last {} episodes: SR {:.1}%, SPL {:.1}%{}",
        if summary.interrupted {
            "interrupted"
        } else {
            "done"
        },
        summary.frames,
        summary.wall_s,
        frames_per_s,
        summary.updates,
        summary.episodes,
        window_len,
        100.0 * summary.success_rate,
        100.0 * summary.spl,
        last.map_or(String::new(), |s| format!(
            ", final lr {:.2e}",
            s.learning_rate
        ))
    );
    println!("checkpoint: {}", summary.checkpoint.display());
}
