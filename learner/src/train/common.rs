//! What both trainers (serial and `learner serve`) share: the rolling window of
//! finished episodes, the learner's hyperparameters from a run config, and the
//! progress line.

use crate::metrics_csv::MetricsRow;
use learning::loss::LossConfig;
use learning::optim::RmsPropConfig;
use learning::update::LearnerConfig;
use runtime::run_config::RunConfig;
use sim::metrics::EpisodeRecord;
use std::collections::VecDeque;

/// Finished episodes the rolling success rate and SPL average over.
pub const EPISODE_WINDOW: usize = 200;

/// The last `capacity` finished episodes.
#[derive(Debug)]
pub struct EpisodeWindow {
    capacity: usize,
    episodes: VecDeque<EpisodeRecord>,
    /// Episodes seen since the start, including those that left the window.
    total: u64,
}

impl EpisodeWindow {
    pub fn new(capacity: usize) -> EpisodeWindow {
        EpisodeWindow {
            capacity: capacity.max(1),
            episodes: VecDeque::with_capacity(capacity.max(1)),
            total: 0,
        }
    }

    pub fn push(&mut self, episode: EpisodeRecord) {
        if self.episodes.len() == self.capacity {
            self.episodes.pop_front();
        }
        self.episodes.push_back(episode);
        self.total += 1;
    }

    /// Episodes in the window.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// Episodes finished since the start.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Success rate over the window, in [0, 1]; NaN when empty.
    pub fn success_rate(&self) -> f64 {
        self.mean(|e| f64::from(u8::from(e.success)))
    }

    /// SPL over the window *(paper)*; NaN when empty.
    pub fn spl(&self) -> f64 {
        self.mean(EpisodeRecord::spl_term)
    }

    /// Mean episode length in actions; NaN when empty.
    pub fn mean_length(&self) -> f64 {
        self.mean(|e| f64::from(e.actions))
    }

    fn mean(&self, f: impl Fn(&EpisodeRecord) -> f64) -> f64 {
        if self.episodes.is_empty() {
            return f64::NAN;
        }
        self.episodes.iter().map(f).sum::<f64>() / self.episodes.len() as f64
    }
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
    use super::{EpisodeRecord, EpisodeWindow, budget_progress};
    use sim::catalog::names;

    fn episode(success: bool, actions: u32, shortest: u32) -> EpisodeRecord {
        EpisodeRecord {
            success,
            actions,
            shortest,
            target: names::Mug,
            scene_index: 1,
        }
    }

    #[test]
    fn window_keeps_the_latest_episodes_and_averages_them() {
        let mut window = EpisodeWindow::new(2);
        assert!(window.success_rate().is_nan());
        window.push(episode(false, 100, 5));
        window.push(episode(true, 10, 5));
        window.push(episode(true, 5, 5));
        assert_eq!(window.len(), 2);
        assert_eq!(window.total(), 3);
        assert_eq!(window.success_rate(), 1.0);
        // SPL terms 5/10 and 5/5.
        assert!((window.spl() - 0.75).abs() < 1e-12);
        assert_eq!(window.mean_length(), 7.5);
    }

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
