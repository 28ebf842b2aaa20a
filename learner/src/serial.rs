//! The serial trainer: actor and learner logic in one process. E environments are
//! stepped in lockstep by [`RolloutCollector`], every T steps the batch goes straight
//! into [`Learner::update`] (V-trace actor-critic, RMSProp), and the new weights act at
//! once, so the policy lag is always 0. It is the correctness reference for the
//! multi-process system and the baseline that system must beat.
//!
//! Plumbing (run directory, clock, progress lines, CSV) lives in [`train_serial`];
//! the math is all in `shared`.

use crate::checkpoints::{self, CheckpointWriter, SnapshotSchedule};
use crate::config::RunConfig;
use crate::metrics::{EpisodeWindow, MetricsCsv, MetricsRow};
use crate::rollout::RolloutCollector;
use crate::setup;
use anyhow::{Context, Result};
use shared::learner::{Learner, LearnerConfig, UpdateStats};
use shared::loss::LossConfig;
use shared::model::Policy;
use shared::optim::RmsPropConfig;
use shared::transport::ShutdownFlag;
use sim::env::ObjectSplit;
use sim::generator::Split;
use std::path::PathBuf;

use std::time::Instant;

/// Finished episodes the rolling success rate and SPL average over.
pub const EPISODE_WINDOW: usize = 200;

/// Seed offset of the environment / action-sampling stream, so it never coincides
/// with the initialisation stream seeded by the run seed itself.
const ENV_SEED_SALT: u64 = 0x9e37_79b9_7f4a_7c15;

/// Multiplier mixing the update count into a resumed run's environment seed.
const RESUME_SEED_MIX: u64 = 0xd1b5_4a32_d192_ed03;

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

/// The learner's hyperparameters for a run, all from its config: the constants of
/// `cfg.hyperparameters`, the learning rate decaying over `cfg.frames`, the return mode.
pub fn learner_config(cfg: &RunConfig) -> LearnerConfig {
    let h = &cfg.hyperparameters;
    LearnerConfig {
        loss: LossConfig {
            gamma: h.gamma,
            entropy_coef: h.entropy_coef,
            value_coef: h.value_coef,
            return_mode: cfg.return_mode,
            rho_bar: h.rho_bar,
            c_bar: h.c_bar,
        },
        optimizer: RmsPropConfig {
            learning_rate: cfg.learning_rate,
            alpha: h.rmsprop_alpha,
            eps: h.rmsprop_eps,
            max_grad_norm: h.max_grad_norm,
            total_frames: cfg.frames,
        },
    }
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
    // Run directory and config.json.
    std::fs::create_dir_all(cfg.run_dir.join("checkpoints"))
        .with_context(|| format!("cannot create run directory {}", cfg.run_dir.display()))?;
    let config_json = serde_json::to_string_pretty(cfg)?;
    std::fs::write(cfg.run_dir.join("config.json"), &config_json)
        .with_context(|| format!("cannot write {}/config.json", cfg.run_dir.display()))?;

    // Model and learner, resumed from the run's newest checkpoint if it has one.
    let model = setup::model_for_run(cfg)?;
    let policy = Policy::Network(Box::new(model.clone()));
    let mut learner = Learner::new(model, learner_config(cfg), cfg.seed);
    learner.set_threads(cfg.learner_threads);
    let rng = checkpoints::resume(&mut learner, &cfg.run_dir, cfg.seed)?;
    let writer = CheckpointWriter {
        rng,
        config_json: &config_json,
        run_dir: &cfg.run_dir,
        keep: cfg.runtime.keep_checkpoints,
    };
    let resumed_at = learner.counters();
    let mut snapshots = SnapshotSchedule::new(cfg.frames, resumed_at.frames);
    let (mut csv, wall_offset_s) =
        MetricsCsv::open_resumed(&cfg.run_dir.join("metrics.csv"), resumed_at.frames)?;

    // Environments: a resumed run draws a fresh stream (episodes in flight at the
    // checkpoint are not restored), determined by the run seed and the update count.
    let env_config = setup::env_config(cfg.with_stop, &cfg.world);
    let sampler = setup::task_sampler(
        cfg.room,
        Split::Train,
        ObjectSplit::Known,
        &setup::scene_source(cfg)?,
        &env_config,
    )?;
    let env_seed = cfg.seed ^ ENV_SEED_SALT ^ resumed_at.updates.wrapping_mul(RESUME_SEED_MIX);
    let mut collector = RolloutCollector::new(&env_config, sampler, cfg.envs, env_seed)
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
    let mut last_log_frames = resumed_at.frames;
    let mut last_checkpoint = Instant::now();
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
        collector.collect(&policy, learner.params(), &mut batch, &mut finished)?;
        for &episode in &finished {
            window.push(episode);
        }
        let stats = learner.update(&batch).context("update failed")?;
        last = Some(stats);
        let frames = stats.counters.frames;
        if snapshots.due(frames) {
            writer.snapshot(&learner)?;
        }
        if last_checkpoint.elapsed().as_secs_f64() >= cfg.runtime.checkpoint_every_s {
            writer.checkpoint(&learner)?;
            last_checkpoint = Instant::now();
        }
        let done = frames >= cfg.frames;
        if done || last_log.elapsed().as_secs_f64() >= cfg.log_every_s {
            let row = MetricsRow::from_update(
                wall_offset_s + start.elapsed().as_secs_f64(),
                (frames - last_log_frames) as f64 / last_log.elapsed().as_secs_f64().max(1e-9),
                &window,
                &stats,
            );
            csv.append(&row)?;
            if verbose {
                println!("{}", progress_line(&row, cfg.frames));
            }
            last_log = Instant::now();
            last_log_frames = frames;
        }
    }

    // Final checkpoint (the serial loop draws its random numbers from the collector,
    // whose stream a resumed run re-seeds; the checkpoint carries the run's RNG state).
    let checkpoint = writer.checkpoint(&learner)?;
    let counters = learner.counters();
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
        let frames_per_s = (summary.frames - resumed_at.frames) as f64 / summary.wall_s.max(1e-9);
        println!(
            "{}: {} frames, {:.1} s in this process ({:.0} frames/s), {} updates, {} episodes; last {} episodes: SR {:.1}%, SPL {:.1}%{}",
            if interrupted { "interrupted" } else { "done" },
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

/// "37% of 1.50M, ETA 2m05s": the share of the budget done and the time left at
/// `frames_per_s` (the rate since the previous line); no ETA before a rate exists.
pub fn budget_progress(frames: u64, budget: u64, frames_per_s: f64) -> String {
    let share = 100.0 * frames as f64 / budget.max(1) as f64;
    let left = budget.saturating_sub(frames) as f64;
    let eta = if frames_per_s > 0.0 && frames_per_s.is_finite() {
        let seconds = (left / frames_per_s).round() as u64;
        format!(", ETA {}m{:02}s", seconds / 60, seconds % 60)
    } else {
        String::new()
    };
    format!("{share:.0}% of {:.2}M{eta}", budget as f64 / 1e6)
}

/// One human-readable progress line.
pub fn progress_line(row: &MetricsRow, budget: u64) -> String {
    format!(
        "frames {:>9} ({}) | {:>6.0} f/s | updates {:>6} | episodes {:>6} | SR {:>5.1}% SPL {:>5.1}% len {:>5.1} | loss pi {:+.4} v {:.4} H {:.3} | |g| {:.2} lr {:.2e} | lag {}/{:.1}/{}",
        row.frames,
        budget_progress(row.frames, budget, row.frames_per_s),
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

#[cfg(test)]
mod tests {
    use super::budget_progress;

    #[test]
    fn progress_shows_the_share_of_the_budget_and_the_time_left() {
        // 600k of 1.5M at 3,000 frames/s: 900k left, 300 s.
        assert_eq!(
            budget_progress(600_000, 1_500_000, 3_000.0),
            "40% of 1.50M, ETA 5m00s"
        );
        // No rate yet: no ETA; past the budget: 0 s left.
        assert_eq!(budget_progress(0, 1_500_000, 0.0), "0% of 1.50M");
        assert_eq!(
            budget_progress(1_600_000, 1_500_000, 10.0),
            "107% of 1.50M, ETA 0m00s"
        );
    }
}
