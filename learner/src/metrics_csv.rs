//! A run's `metrics.csv`: one row per progress line, written by both trainers and
//! read back by the plots and RESULTS.md.

use crate::train::common::EpisodeWindow;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// One row of `metrics.csv`.
#[derive(Clone, Debug, Default)]
pub struct MetricsRow {
    pub wall_s: f64,
    pub frames: u64,
    pub updates: u64,
    pub frames_per_s: f64,
    pub episodes: u64,
    pub success_rate: f64,
    pub spl: f64,
    pub episode_length: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub grad_norm: f64,
    pub learning_rate: f64,
    pub policy_lag_min: f64,
    pub policy_lag_avg: f64,
    pub policy_lag_max: f64,
    /// Trajectory messages the learner refused so far (invalid; see `learner serve`).
    pub messages_dropped: u64,
    /// Trajectory messages missing from the actors' sequences so far (discarded after
    /// the actor's send timeout, or sent while no learner listened).
    pub messages_lost: u64,
}

/// Column names, in the order [`MetricsRow::csv_line`] writes them.
pub const CSV_HEADER: &str = "wall_s,frames,updates,frames_per_s,episodes,success_rate,spl,\
episode_length,policy_loss,value_loss,entropy,grad_norm,learning_rate,\
policy_lag_min,policy_lag_avg,policy_lag_max,messages_dropped,messages_lost";

impl MetricsRow {
    /// The row after an update: its stats, the rolling episode window, the clock.
    pub fn from_update(
        wall_s: f64,
        frames_per_s: f64,
        window: &EpisodeWindow,
        stats: &learning::update::UpdateStats,
    ) -> MetricsRow {
        MetricsRow {
            wall_s,
            frames: stats.counters.frames,
            updates: stats.counters.updates,
            frames_per_s,
            episodes: window.total(),
            success_rate: window.success_rate(),
            spl: window.spl(),
            episode_length: window.mean_length(),
            policy_loss: stats.loss.policy_loss,
            value_loss: stats.loss.value_loss,
            entropy: stats.loss.mean_entropy,
            grad_norm: stats.grad_norm,
            learning_rate: stats.learning_rate,
            policy_lag_min: stats.policy_lag.min as f64,
            policy_lag_avg: stats.policy_lag.mean,
            policy_lag_max: stats.policy_lag.max as f64,
            messages_dropped: 0,
            messages_lost: 0,
        }
    }

    pub fn csv_line(&self) -> String {
        format!(
            "{:.3},{},{},{:.1},{},{:.5},{:.5},{:.2},{:.6},{:.6},{:.6},{:.4},{:.3e},{},{:.3},{},{},{}",
            self.wall_s,
            self.frames,
            self.updates,
            self.frames_per_s,
            self.episodes,
            self.success_rate,
            self.spl,
            self.episode_length,
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.grad_norm,
            self.learning_rate,
            self.policy_lag_min,
            self.policy_lag_avg,
            self.policy_lag_max,
            self.messages_dropped,
            self.messages_lost,
        )
    }
}

/// Appends rows to `metrics.csv`, writing the header when the file is new, and
/// flushing every row so a killed run keeps what it logged.
#[derive(Debug)]
pub struct MetricsCsv {
    file: std::fs::File,
}

impl MetricsCsv {
    pub fn open(path: &Path) -> Result<MetricsCsv> {
        let is_new = !path.exists()
            || std::fs::metadata(path)
                .map(|m| m.len() == 0)
                .unwrap_or(true);
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open metrics file {}", path.display()))?;
        if is_new {
            writeln!(file, "{CSV_HEADER}")
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        Ok(MetricsCsv { file })
    }

    /// Opens `metrics.csv` of a run that continues from a checkpoint at `frames_done`
    /// frames: rows logged after that checkpoint (work the resumed run redoes) and any
    /// torn last line are removed, so the curve stays monotone in frames. Returns the
    /// writer and the wall time of the last kept row, the offset the resumed run's clock
    /// continues from (0 for a new file).
    pub fn open_resumed(path: &Path, frames_done: u64) -> Result<(MetricsCsv, f64)> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(err) => {
                return Err(err).with_context(|| format!("cannot read {}", path.display()));
            }
        };
        let mut kept = String::new();
        let mut wall_offset = 0.0;
        for line in text.lines().skip(1) {
            let mut fields = line.split(',');
            let wall = fields.next().and_then(|f| f.parse::<f64>().ok());
            let frames = fields.next().and_then(|f| f.parse::<u64>().ok());
            let complete = line.split(',').count() == CSV_HEADER.split(',').count();
            if let (Some(wall), Some(frames), true) = (wall, frames, complete)
                && frames <= frames_done
            {
                kept.push_str(line);
                kept.push('\n');
                wall_offset = wall;
            }
        }
        if !text.is_empty() {
            let mut temporary = path.as_os_str().to_owned();
            temporary.push(".tmp");
            std::fs::write(&temporary, format!("{CSV_HEADER}\n{kept}"))
                .and_then(|()| std::fs::rename(&temporary, path))
                .with_context(|| format!("cannot rewrite {}", path.display()))?;
        }
        Ok((MetricsCsv::open(path)?, wall_offset))
    }

    pub fn append(&mut self, row: &MetricsRow) -> Result<()> {
        writeln!(self.file, "{}", row.csv_line()).context("cannot append to metrics.csv")?;
        self.file.flush().context("cannot flush metrics.csv")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_csv_drops_rows_after_the_checkpoint_and_torn_lines() {
        let dir = std::env::temp_dir().join(format!("metrics-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("metrics.csv");
        let row = |wall_s, frames| MetricsRow {
            wall_s,
            frames,
            ..MetricsRow::default()
        };
        {
            let mut csv = MetricsCsv::open(&path).unwrap();
            for (wall, frames) in [(5.0, 100), (10.0, 200), (15.0, 300)] {
                csv.append(&row(wall, frames)).unwrap();
            }
        }
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("20.0,40"); // torn by a kill
        std::fs::write(&path, text).unwrap();

        let (mut csv, offset) = MetricsCsv::open_resumed(&path, 250).unwrap();
        assert_eq!(offset, 10.0);
        csv.append(&row(12.0, 260)).unwrap();
        let frames: Vec<u64> = std::fs::read_to_string(&path)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
            .collect();
        assert_eq!(frames, vec![100, 200, 260]);

        let (_, fresh) = MetricsCsv::open_resumed(&dir.join("new.csv"), 0).unwrap();
        assert_eq!(fresh, 0.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
    #[test]
    fn csv_line_has_one_field_per_header_column() {
        let columns = CSV_HEADER.split(',').count();
        assert_eq!(MetricsRow::default().csv_line().split(',').count(), columns);
    }
}
