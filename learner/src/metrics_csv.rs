//! A run's `metrics.csv`: one row per progress line, written by both trainers and
//! read back by the plots and RESULTS.md. [`MetricsRow`] is the one definition of
//! the file: its fields are the columns (the header is their names), written and read
//! through serde and the `csv` crate. Readers find columns by name, so files from
//! older versions with fewer columns still read (missing columns take their
//! defaults).

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize, Serializer};
use sim::metrics::EpisodeWindow;
use std::path::{Path, PathBuf};

/// Serialises an `f64` with `P` decimals (the file stays as compact as it was
/// written by hand, and identical from run to run).
fn fixed<const P: usize, S: Serializer>(value: &f64, serializer: S) -> Result<S::Ok, S::Error> {
    serializer.collect_str(&format_args!("{value:.P$}"))
}

/// Serialises an `f64` in scientific notation with 3 decimals (learning rates).
fn scientific<S: Serializer>(value: &f64, serializer: S) -> Result<S::Ok, S::Error> {
    serializer.collect_str(&format_args!("{value:.3e}"))
}

/// Serialises an `f64` as `Display` does (`2`, not `2.0`: whole policy lags).
fn plain<S: Serializer>(value: &f64, serializer: S) -> Result<S::Ok, S::Error> {
    serializer.collect_str(value)
}

/// One row of `metrics.csv`; the field order is the column order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MetricsRow {
    /// Seconds since the run started (continued across resumes).
    #[serde(serialize_with = "fixed::<3, _>")]
    pub wall_s: f64,
    /// Environment frames consumed by the learner so far.
    pub frames: u64,
    pub updates: u64,
    #[serde(serialize_with = "fixed::<1, _>")]
    pub frames_per_s: f64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Rolling success rate in [0, 1]; NaN before the first episode.
    #[serde(serialize_with = "fixed::<5, _>")]
    pub success_rate: f64,
    /// Rolling SPL in [0, 1]; NaN before the first episode.
    #[serde(serialize_with = "fixed::<5, _>")]
    pub spl: f64,
    /// Rolling mean episode length in actions.
    #[serde(serialize_with = "fixed::<2, _>")]
    pub episode_length: f64,
    #[serde(serialize_with = "fixed::<6, _>")]
    pub policy_loss: f64,
    #[serde(serialize_with = "fixed::<6, _>")]
    pub value_loss: f64,
    #[serde(serialize_with = "fixed::<6, _>")]
    pub entropy: f64,
    #[serde(serialize_with = "fixed::<4, _>")]
    pub grad_norm: f64,
    #[serde(serialize_with = "scientific")]
    pub learning_rate: f64,
    #[serde(serialize_with = "plain")]
    pub policy_lag_min: f64,
    #[serde(serialize_with = "fixed::<3, _>")]
    pub policy_lag_avg: f64,
    #[serde(serialize_with = "plain")]
    pub policy_lag_max: f64,
    /// Trajectory messages the learner refused so far (invalid; see `learner serve`).
    pub messages_dropped: u64,
    /// Trajectory messages missing from the actors' sequences so far (discarded after
    /// the actor's send timeout, or sent while no learner listened).
    pub messages_lost: u64,
}

/// Why `metrics.csv` could not be read.
#[derive(Debug, thiserror::Error)]
pub enum MetricsCsvError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Not even a header line.
    #[error("{path} is empty: expected the header line `{header}`", header = csv_header())]
    Empty { path: PathBuf },
    /// The header lacks a column the reader needs.
    #[error("{path} line 1: the header has no `{column}` column")]
    MissingColumn { path: PathBuf, column: &'static str },
    /// A data row has a different number of fields than the header.
    #[error("{path} line {line}: {found} fields, but the header has {expected}")]
    FieldCount {
        path: PathBuf,
        line: u64,
        expected: usize,
        found: usize,
    },
    /// A field is not a value of its column's type.
    #[error("{path} line {line}: column `{column}` is `{text}`, not {expected}")]
    BadValue {
        path: PathBuf,
        line: u64,
        column: String,
        text: String,
        expected: &'static str,
    },
    /// The file is not CSV at all (for example not UTF-8).
    #[error("{path}: {message}")]
    Malformed { path: PathBuf, message: String },
}

/// The header line: the column names, in field order.
pub fn csv_header() -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    // A row of defaults serialises without error; its first line is the header.
    let _ = writer.serialize(MetricsRow::default());
    let bytes = writer.into_inner().unwrap_or_default();
    String::from_utf8_lossy(&bytes)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string()
}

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

    /// The row as one CSV line (no newline), as [`MetricsCsv::append`] writes it.
    pub fn csv_line(&self) -> String {
        let mut writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        let _ = writer.serialize(self);
        let bytes = writer.into_inner().unwrap_or_default();
        String::from_utf8_lossy(&bytes).trim_end().to_string()
    }
}

/// Reads every row of `metrics.csv` with its 1-based line number. Columns are found
/// by name (`required` must all be in the header; others missing take defaults),
/// blank lines and repeated header lines (files concatenated) are skipped.
pub fn read_rows(
    path: &Path,
    required: &[&'static str],
) -> Result<Vec<(u64, MetricsRow)>, MetricsCsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| MetricsCsvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_rows(&text, path, required, false)
}

/// Parses `text` (the contents of `path`). With `skip_bad`, rows that do not read
/// (a torn last line) are left out instead of failing.
fn parse_rows(
    text: &str,
    path: &Path,
    required: &[&'static str],
    skip_bad: bool,
) -> Result<Vec<(u64, MetricsRow)>, MetricsCsvError> {
    let path_buf = || path.to_path_buf();
    if text.trim().is_empty() {
        return Err(MetricsCsvError::Empty { path: path_buf() });
    }
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let malformed = |error: csv::Error| MetricsCsvError::Malformed {
        path: path_buf(),
        message: error.to_string(),
    };
    let headers = reader.headers().map_err(malformed)?.clone();
    if let Some(column) = required
        .iter()
        .find(|column| !headers.iter().any(|h| h == **column))
    {
        return Err(MetricsCsvError::MissingColumn {
            path: path_buf(),
            column,
        });
    }
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = match record {
            Ok(record) => record,
            Err(_) if skip_bad => continue,
            Err(error) => return Err(malformed(error)),
        };
        if record == headers {
            continue;
        }
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != headers.len() {
            if skip_bad {
                continue;
            }
            return Err(MetricsCsvError::FieldCount {
                path: path_buf(),
                line,
                expected: headers.len(),
                found: record.len(),
            });
        }
        match record.deserialize::<MetricsRow>(Some(&headers)) {
            Ok(row) => rows.push((line, row)),
            Err(_) if skip_bad => continue,
            Err(error) => {
                let field = match error.kind() {
                    csv::ErrorKind::Deserialize { err, .. } => err.field(),
                    _ => None,
                };
                let index = field.map_or(0, |f| f as usize);
                let expected = match error.kind() {
                    csv::ErrorKind::Deserialize { err, .. }
                        if matches!(err.kind(), csv::DeserializeErrorKind::ParseInt(_)) =>
                    {
                        "a whole number"
                    }
                    _ => "a number",
                };
                return Err(MetricsCsvError::BadValue {
                    path: path_buf(),
                    line,
                    column: headers.get(index).unwrap_or("?").to_string(),
                    text: record.get(index).unwrap_or("").to_string(),
                    expected,
                });
            }
        }
    }
    Ok(rows)
}

/// The last row of `metrics.csv`, if the file reads and has one.
pub fn last_row(path: &Path) -> Option<MetricsRow> {
    read_rows(path, &[]).ok()?.pop().map(|(_, row)| row)
}

/// Appends rows to `metrics.csv`, writing the header when the file is new, and
/// flushing every row so a killed run keeps what it logged.
#[derive(Debug)]
pub struct MetricsCsv {
    writer: csv::Writer<std::fs::File>,
    path: PathBuf,
}

impl MetricsCsv {
    pub fn open(path: &Path) -> Result<MetricsCsv> {
        let is_new = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open metrics file {}", path.display()))?;
        let writer = csv::WriterBuilder::new()
            .has_headers(is_new)
            .from_writer(file);
        Ok(MetricsCsv {
            writer,
            path: path.to_path_buf(),
        })
    }

    /// Opens `metrics.csv` of a run that continues from a checkpoint at `frames_done`
    /// frames: rows logged after that checkpoint (work the resumed run redoes) and any
    /// torn line are removed, so the curve stays monotone in frames. Returns the writer
    /// and the wall time of the last kept row, the offset the resumed run's clock
    /// continues from (0 for a new file).
    pub fn open_resumed(path: &Path, frames_done: u64) -> Result<(MetricsCsv, f64)> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(err) => {
                return Err(err).with_context(|| format!("cannot read {}", path.display()));
            }
        };
        if text.is_empty() {
            return Ok((MetricsCsv::open(path)?, 0.0));
        }
        let kept: Vec<MetricsRow> = match parse_rows(&text, path, &[], true) {
            Ok(rows) => rows
                .into_iter()
                .map(|(_, row)| row)
                .filter(|row| row.frames <= frames_done)
                .collect(),
            // Only a header that does not read (a file torn inside it): start over.
            Err(_) => Vec::new(),
        };
        let wall_offset = kept.last().map_or(0.0, |row| row.wall_s);
        let mut temporary = path.as_os_str().to_owned();
        temporary.push(".tmp");
        let temporary = PathBuf::from(temporary);
        {
            let mut writer = csv::Writer::from_path(&temporary)
                .with_context(|| format!("cannot write {}", temporary.display()))?;
            if kept.is_empty() {
                writer
                    .write_record(csv_header().split(','))
                    .with_context(|| format!("cannot write {}", temporary.display()))?;
            }
            for row in &kept {
                writer
                    .serialize(row)
                    .with_context(|| format!("cannot write {}", temporary.display()))?;
            }
            writer
                .flush()
                .with_context(|| format!("cannot write {}", temporary.display()))?;
        }
        std::fs::rename(&temporary, path)
            .with_context(|| format!("cannot rewrite {}", path.display()))?;
        Ok((MetricsCsv::open(path)?, wall_offset))
    }

    pub fn append(&mut self, row: &MetricsRow) -> Result<()> {
        self.writer
            .serialize(row)
            .with_context(|| format!("cannot append to {}", self.path.display()))?;
        self.writer
            .flush()
            .with_context(|| format!("cannot flush {}", self.path.display()))
    }
}

/// When a training loop writes a metrics row, the same in the serial trainer and in
/// `learner serve`: every `log_every_s` seconds and at the end of the budget, once an
/// update has happened since the last row; the row's wall time continues the run's
/// (across resumes) and its rate is the frames since the last row over the time.
#[derive(Debug)]
pub struct MetricsLog {
    csv: MetricsCsv,
    /// Wall time of the run before this process.
    wall_offset_s: f64,
    start: std::time::Instant,
    last_row: std::time::Instant,
    last_row_frames: u64,
    logged_updates: u64,
}

impl MetricsLog {
    /// The log of a process whose learner starts at `counters` (fresh or resumed),
    /// appending to `csv` (from [`MetricsCsv::open_resumed`], with its wall offset).
    pub fn new(
        (csv, wall_offset_s): (MetricsCsv, f64),
        counters: learning::checkpoint::TrainingCounters,
    ) -> MetricsLog {
        let now = std::time::Instant::now();
        MetricsLog {
            csv,
            wall_offset_s,
            start: now,
            last_row: now,
            last_row_frames: counters.frames,
            logged_updates: counters.updates,
        }
    }

    /// The row of `stats` (the newest update's) when one is due: `log_every_s` since
    /// the last row or the budget reached, and an update since the last row.
    pub fn row_if_due(
        &self,
        (log_every_s, budget): (f64, u64),
        stats: &learning::update::UpdateStats,
        window: &EpisodeWindow,
    ) -> Option<MetricsRow> {
        let counters = stats.counters;
        let elapsed = self.last_row.elapsed().as_secs_f64();
        let due = counters.frames >= budget || elapsed >= log_every_s;
        if counters.updates <= self.logged_updates || !due {
            return None;
        }
        Some(MetricsRow::from_update(
            self.wall_offset_s + self.start.elapsed().as_secs_f64(),
            (counters.frames - self.last_row_frames) as f64 / elapsed.max(1e-9),
            window,
            stats,
        ))
    }

    /// Appends `row` and starts the next interval.
    pub fn append(&mut self, row: &MetricsRow, updates: u64) -> Result<()> {
        self.csv.append(row)?;
        self.last_row = std::time::Instant::now();
        self.last_row_frames = row.frames;
        self.logged_updates = updates;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_csv_drops_rows_after_the_checkpoint_and_torn_lines() {
        let dir = tempfile::Builder::new()
            .prefix("metrics-resume-")
            .tempdir()
            .unwrap();
        let path = dir.path().join("metrics.csv");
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

        let (_, fresh) = MetricsCsv::open_resumed(&dir.path().join("new.csv"), 0).unwrap();
        assert_eq!(fresh, 0.0);
    }
    #[test]
    fn the_header_names_every_field_and_a_row_reads_back_equal() {
        let header = csv_header();
        assert!(header.starts_with("wall_s,frames,updates,frames_per_s,episodes,"));
        assert!(header.ends_with(",messages_dropped,messages_lost"));
        let row = MetricsRow {
            wall_s: 1.5,
            frames: 3200,
            success_rate: 0.25,
            learning_rate: 7e-4,
            policy_lag_max: 2.0,
            messages_lost: 3,
            ..MetricsRow::default()
        };
        assert_eq!(row.csv_line().split(',').count(), header.split(',').count());
        assert!(row.csv_line().starts_with("1.500,3200,0,0.0,0,0.25000,"));
        let text = format!("{header}\n{}\n", row.csv_line());
        let rows = parse_rows(&text, Path::new("m.csv"), &[], false).unwrap();
        assert_eq!(rows, vec![(2, row)]);
    }
}
