//! The serial trainer: actor and learner logic in one process. E environments are
//! stepped in lockstep by [`RolloutCollector`], every T steps the batch goes straight
//! into [`Learner::update`] (V-trace actor-critic, RMSProp), and the new weights act at
//! once, so the policy lag is always 0. It is the correctness reference for the
//! multi-process system and the baseline that system must beat.
//!
//! Plumbing (run directory, clock, progress lines, CSV) lives in [`train_serial`];
//! the math is all in `shared`.

use crate::config::RunConfig;
use crate::metrics::{EpisodeWindow, MetricsCsv, MetricsRow};
use crate::rollout::RolloutCollector;
use crate::setup;
use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared::checkpoint::RngState;
use shared::learner::{Learner, LearnerConfig, UpdateStats};
use shared::loss::LossConfig;
use shared::model::Policy;
use shared::optim::RmsPropConfig;
use sim::env::ObjectSplit;
use sim::generator::Split;
use std::path::PathBuf;

use std::time::Instant;

/// Finished episodes the rolling success rate and SPL average over.
pub const EPISODE_WINDOW: usize = 200;

/// Seed offset of the environment / action-sampling stream, so it never coincides
/// with the initialisation stream seeded by the run seed itself.
const ENV_SEED_SALT: u64 = 0x9e37_79b9_7f4a_7c15;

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
}

/// The learner's hyperparameters for a run: the paper's, with the run's learning
/// rate and return mode.
pub fn learner_config(cfg: &RunConfig) -> LearnerConfig {
    LearnerConfig {
        loss: LossConfig {
            return_mode: cfg.return_mode,
            ..LossConfig::default()
        },
        optimizer: RmsPropConfig {
            learning_rate: cfg.learning_rate,
            ..RmsPropConfig::paper(cfg.frames)
        },
    }
}

/// Trains for `cfg.frames` frames in this process, printing a progress line every
/// `cfg.log_every_s` seconds (when `verbose`) and appending to `metrics.csv`.
pub fn train_serial(cfg: &RunConfig, verbose: bool) -> Result<SerialSummary> {
    // Run directory and config.json.
    std::fs::create_dir_all(cfg.run_dir.join("checkpoints"))
        .with_context(|| format!("cannot create run directory {}", cfg.run_dir.display()))?;
    let config_json = serde_json::to_string_pretty(cfg)?;
    std::fs::write(cfg.run_dir.join("config.json"), &config_json)
        .with_context(|| format!("cannot write {}/config.json", cfg.run_dir.display()))?;
    let mut csv = MetricsCsv::open(&cfg.run_dir.join("metrics.csv"))?;

    // Environments, model, learner.
    let env_config = setup::env_config(cfg.with_stop);
    let sampler = setup::task_sampler(
        cfg.room,
        Split::Train,
        ObjectSplit::Known,
        cfg.world_seed,
        &env_config,
    )?;
    let model = setup::model_for_run(cfg)?;
    let policy = Policy::Network(Box::new(model.clone()));
    let mut learner = Learner::new(model, learner_config(cfg), cfg.seed);
    learner.set_threads(cfg.learner_threads);
    let mut collector =
        RolloutCollector::new(&env_config, sampler, cfg.envs, cfg.seed ^ ENV_SEED_SALT)
            .context("starting the environments")?;
    let mut batch = collector.batch(cfg.rollout);
    let mut window = EpisodeWindow::new(EPISODE_WINDOW);
    let mut finished = Vec::new();

    if verbose {
        println!(
            "serial training: {} {} ({:?}, {} parameters), {} envs x T={} , {} frames{}; run dir {}",
            cfg.room,
            cfg.model.slug(),
            cfg.preset,
            learner.params().len(),
            cfg.envs,
            cfg.rollout,
            cfg.frames,
            if cfg.with_stop { ", with stop" } else { "" },
            cfg.run_dir.display()
        );
    }

    let start = Instant::now();
    let mut last_log = Instant::now();
    let mut last_log_frames = 0u64;
    let mut last: Option<UpdateStats> = None;
    while learner.counters().frames < cfg.frames {
        let version = learner.counters().policy_version;
        finished.clear();
        batch.policy_versions.fill(version);
        collector.collect(&policy, learner.params(), &mut batch, &mut finished)?;
        for &episode in &finished {
            window.push(episode);
        }
        let stats = learner.update(&batch).context("update failed")?;
        last = Some(stats);
        let done = learner.counters().frames >= cfg.frames;
        if done || last_log.elapsed().as_secs_f64() >= cfg.log_every_s {
            let frames = learner.counters().frames;
            let row = MetricsRow::from_update(
                start.elapsed().as_secs_f64(),
                (frames - last_log_frames) as f64 / last_log.elapsed().as_secs_f64().max(1e-9),
                &window,
                &stats,
            );
            csv.append(&row)?;
            if verbose {
                println!("{}", progress_line(&row));
            }
            last_log = Instant::now();
            last_log_frames = frames;
        }
    }

    // Final checkpoint (the learner's own RNG state is not used by the serial loop;
    // the collector's stream is captured so a resumed run could continue it).
    let counters = learner.counters();
    let checkpoint = crate::run_dir::checkpoint_path(&cfg.run_dir, counters.updates);
    learner
        .checkpoint(
            RngState::capture(&ChaCha8Rng::seed_from_u64(cfg.seed)),
            config_json,
        )
        .write(&checkpoint)
        .with_context(|| format!("cannot write checkpoint {}", checkpoint.display()))?;
    let summary = SerialSummary {
        frames: counters.frames,
        updates: counters.updates,
        episodes: window.total(),
        wall_s: start.elapsed().as_secs_f64(),
        success_rate: window.success_rate(),
        spl: window.spl(),
        checkpoint,
    };
    if verbose {
        let frames_per_s = summary.frames as f64 / summary.wall_s.max(1e-9);
        println!(
            "done: {} frames in {:.1} s ({:.0} frames/s), {} updates, {} episodes; last {} episodes: SR {:.1}%, SPL {:.1}%{}",
            summary.frames,
            summary.wall_s,
            frames_per_s,
            summary.updates,
            summary.episodes,
            window.len(),
            100.0 * summary.success_rate,
            100.0 * summary.spl,
            last.map_or(String::new(), |s| format!(
                ", final lr {:.2e}",
                s.learning_rate
            ))
        );
        println!("checkpoint: {}", summary.checkpoint.display());
    }
    Ok(summary)
}

/// One human-readable progress line.
pub fn progress_line(row: &MetricsRow) -> String {
    format!(
        "frames {:>9} | {:>6.0} f/s | updates {:>6} | episodes {:>6} | SR {:>5.1}% SPL {:>5.1}% len {:>5.1} | loss pi {:+.4} v {:.4} H {:.3} | |g| {:.2} lr {:.2e} | lag {}/{:.1}/{}",
        row.frames,
        row.frames_per_s,
        row.updates,
        row.episodes,
        100.0 * row.success_rate,
        100.0 * row.spl,
        row.episode_length,
        row.policy_loss,
        row.value_loss,
        row.entropy,
        row.grad_norm,
        row.learning_rate,
        row.policy_lag_min,
        row.policy_lag_avg,
        row.policy_lag_max,
    )
}
