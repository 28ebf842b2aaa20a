//! What both trainers (serial and `learner serve`) share: the size of the rolling
//! window of finished episodes ([`sim::metrics::EpisodeWindow`]), the learner's
//! hyperparameters from a run config, and the progress line.

use crate::metrics_csv::MetricsRow;
pub use runtime::setup::learner_config;

/// Finished episodes the rolling success rate and SPL average over.
pub const EPISODE_WINDOW: usize = 200;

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
