//! Learning curves *(paper, appendix B)*: success rate and SPL against training
//! frames, one panel per room type, one line per method (A3C, GCN), the mean over
//! seeds with a band of plus or minus one standard deviation.
//!
//! Data flow: every run directory holds `config.json` (room, model, seed) and
//! `metrics.csv` (one row per progress line, see [`crate::metrics_csv::CSV_HEADER`]).
//! [`curves_from_run_dirs`] reads them into [`CurveGroup`]s (one per room and
//! method); [`mean_curve`] puts a group's runs on a common frame grid and averages
//! them; [`learning_curves_png`] draws every group.
//!
//! Resampling: seeds log at different frame counts (rows are written on a wall-clock
//! timer), so each run is linearly interpolated onto [`CURVE_GRID_POINTS`] evenly
//! spaced frame counts spanning the range every run of the group covers (from the
//! latest first row to the earliest last row). Nothing is extrapolated: a run that
//! stopped early shortens its group's curve rather than inventing values. Rows with a
//! NaN value (no episode finished yet) are skipped. A run that was restarted from a
//! checkpoint appends rows whose frame count goes back; the later rows supersede the
//! earlier ones from that frame count on, as they describe the run that continued.
//!
//! The band is the sample standard deviation over seeds (divisor n - 1, the usual
//! error band for 3 seeds); a group with one run has no band.

use crate::metrics_csv::CSV_HEADER;
use learning::model::ModelKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use sim::RoomType;
use sim::render::{RenderError, ensure_fonts_registered};
use std::path::{Path, PathBuf};

/// Points of the common frame grid: finer than any pixel column of a panel's plot
/// area needs, so a linear interpolation between them is invisible.
pub const CURVE_GRID_POINTS: usize = 200;
/// One panel's size: wide enough for 7 frame labels like "12.5M", tall enough for
/// a 0-100 % axis with 10 % steps and a two-line legend.
pub const PANEL_WIDTH_PX: u32 = 640;
pub const PANEL_HEIGHT_PX: u32 = 420;
/// Band above everything holding the figure's title and subtitle.
pub const TITLE_BAND_PX: u32 = 76;
/// Band above each metric's block of panels holding its name.
pub const SECTION_BAND_PX: u32 = 40;
/// Panels per row: four rooms make the 2 x 2 grid of the brief.
const PANEL_COLUMNS: usize = 2;

/// Line and band colour per method, fixed so every figure reads the same way: a
/// blue/orange pair that stays distinct for red-green colour-blind readers.
pub fn method_colour(method: ModelKind) -> RGBColor {
    match method {
        ModelKind::A3c => RGBColor(230, 97, 1),
        ModelKind::A3cBlind => RGBColor(153, 153, 153),
        ModelKind::A3cScores => RGBColor(94, 60, 153),
        ModelKind::Gcn => RGBColor(33, 102, 172),
    }
}

/// The name a method has in the paper's figures and tables.
pub fn method_label(method: ModelKind) -> &'static str {
    match method {
        ModelKind::A3c => "A3C",
        ModelKind::A3cBlind => "A3C-blind (no target word)",
        ModelKind::A3cScores => "A3C-scores (detector input, no graph)",
        ModelKind::Gcn => "GCN (scene priors)",
    }
}

/// A room type as a figure names it ("Living room", not `living_room`).
pub fn room_title(room: RoomType) -> &'static str {
    match room {
        RoomType::Kitchen => "Kitchen",
        RoomType::LivingRoom => "Living room",
        RoomType::Bedroom => "Bedroom",
        RoomType::Bathroom => "Bathroom",
    }
}

/// Opacity of the +- 1 std band: light enough that two overlapping bands and both
/// mean lines stay readable.
const BAND_OPACITY: f64 = 0.22;
const LINE_WIDTH_PX: u32 = 3;
const TITLE_FONT_PX: u32 = 26;
const SUBTITLE_FONT_PX: u32 = 17;
const SECTION_FONT_PX: u32 = 22;
const CAPTION_FONT_PX: u32 = 20;
const AXIS_LABEL_FONT_PX: u32 = 16;
const TICK_FONT_PX: u32 = 14;
const LEGEND_FONT_PX: u32 = 15;

/// One row of `metrics.csv`, the columns the curves and their readers use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetricsPoint {
    /// Seconds since the run started.
    pub wall_s: f64,
    /// Environment frames consumed by the learner so far.
    pub frames: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Success rate over the rolling episode window, in [0, 1]; NaN before the first episode.
    pub success_rate: f64,
    /// SPL over the rolling episode window, in [0, 1]; NaN before the first episode.
    pub spl: f64,
    /// Mean episode length in actions over the window; NaN before the first episode.
    pub episode_length: f64,
}

/// Which metric a curve shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveMetric {
    SuccessRate,
    Spl,
}

impl CurveMetric {
    /// The metric in percent.
    pub fn percent(self, point: &MetricsPoint) -> f64 {
        100.0
            * match self {
                CurveMetric::SuccessRate => point.success_rate,
                CurveMetric::Spl => point.spl,
            }
    }

    pub fn name(self) -> &'static str {
        match self {
            CurveMetric::SuccessRate => "success rate",
            CurveMetric::Spl => "SPL",
        }
    }

    fn axis_label(self) -> &'static str {
        match self {
            CurveMetric::SuccessRate => "success rate (%)",
            CurveMetric::Spl => "SPL (%)",
        }
    }
}

/// The runs (seeds) of one method in one room type.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveGroup {
    pub room: RoomType,
    pub method: ModelKind,
    /// One `metrics.csv` per seed, rows in file order.
    pub runs: Vec<Vec<MetricsPoint>>,
}

/// A group's curve on the common frame grid, in percent.
#[derive(Clone, Debug, PartialEq)]
pub struct MeanCurve {
    /// `[points]`: frame counts, increasing.
    pub frames: Vec<f64>,
    /// `[points]`: mean over runs.
    pub mean: Vec<f64>,
    /// `[points]`: sample standard deviation over runs (0 with one run).
    pub std: Vec<f64>,
    /// Runs averaged.
    pub runs: usize,
}

/// Everything that can go wrong reading runs or drawing curves. Every variant names
/// the file, run or group concerned.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `metrics.csv` is empty: not even a header line.
    #[error("{path} is empty: expected the header line `{CSV_HEADER}`")]
    EmptyCsv { path: PathBuf },
    /// The header lacks a column the curves need.
    #[error("{path} line 1: the header has no `{column}` column")]
    MissingColumn { path: PathBuf, column: &'static str },
    /// A data row has a different number of fields than the header.
    #[error("{path} line {line}: {found} fields, but the header has {expected}")]
    FieldCount {
        path: PathBuf,
        line: usize,
        expected: usize,
        found: usize,
    },
    /// A field is not a number of its column's type.
    #[error("{path} line {line}: column `{column}` is `{text}`, not {expected}")]
    BadNumber {
        path: PathBuf,
        line: usize,
        column: &'static str,
        text: String,
        expected: &'static str,
    },
    /// A rate is outside [0, 1] (and not NaN, which means "no episode yet").
    #[error("{path} line {line}: column `{column}` is {value}, outside [0, 1]")]
    OutOfRange {
        path: PathBuf,
        line: usize,
        column: &'static str,
        value: f64,
    },
    /// `config.json` is not JSON or lacks a field, or a field has the wrong form.
    #[error("{path}: {reason}")]
    BadConfig { path: PathBuf, reason: String },
    /// Two run directories of one room and method have the same seed.
    #[error("{first} and {second} are both {room} {method} seed {seed}: list each run once")]
    DuplicateSeed {
        first: PathBuf,
        second: PathBuf,
        room: RoomType,
        method: &'static str,
        seed: u64,
    },
    /// Two runs of one room and method differ in a setting the curves do not
    /// separate (stop action, graph variant), so averaging them would mix experiments.
    #[error(
        "{first} and {second} are both {room} {method} but differ in `{setting}`: plot them separately"
    )]
    MixedSettings {
        first: PathBuf,
        second: PathBuf,
        room: RoomType,
        method: &'static str,
        setting: &'static str,
    },
    /// Nothing to draw.
    #[error("no learning curves to draw: {reason}")]
    NoCurves { reason: String },
    /// A run of a group has no row with a finite value of the metric.
    #[error("{room} {method} run #{run}: no row with a finite {metric}")]
    EmptyRun {
        room: RoomType,
        method: &'static str,
        run: usize,
        metric: &'static str,
    },
    /// A group's runs cover no common frame range.
    #[error(
        "{room} {method}: the runs share no frame range (latest start {start}, earliest end {end})"
    )]
    NoOverlap {
        room: RoomType,
        method: &'static str,
        start: f64,
        end: f64,
    },
    /// Two groups have the same room and method.
    #[error("two curve groups are both {room} {method}: merge their runs")]
    DuplicateGroup {
        room: RoomType,
        method: &'static str,
    },
    /// The bundled font or the output path is unusable.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// Drawing or writing the PNG failed.
    #[error("cannot draw or write {path}: {message}")]
    Draw { path: PathBuf, message: String },
}

/// `learner plot-curves`: the learning curves of finished or running trainings.
#[derive(clap::Args, Debug, Clone)]
pub struct PlotCurvesArgs {
    /// Run directories, each with config.json and metrics.csv; the seeds of one room
    /// type and model are averaged.
    #[arg(required = true)]
    pub run_dirs: Vec<PathBuf>,
    /// The PNG to write.
    #[arg(long, default_value = "learning_curves.png")]
    pub out: PathBuf,
}

/// Reads the runs, writes the PNG, and prints each group's final mean +- std.
pub fn plot_curves(args: &PlotCurvesArgs) -> Result<(), PlotError> {
    let groups = curves_from_run_dirs(&args.run_dirs)?;
    learning_curves_png(&groups, &args.out)?;
    for group in &groups {
        let mut line = format!(
            "{:<12} {:<19} {} run{}",
            room_title(group.room),
            method_label(group.method),
            group.runs.len(),
            if group.runs.len() == 1 { "" } else { "s" }
        );
        for metric in [CurveMetric::SuccessRate, CurveMetric::Spl] {
            let curve = mean_curve(group, metric, CURVE_GRID_POINTS)?;
            let last = curve.frames.len() - 1;
            line.push_str(&format!(
                " | {} {:.1} \u{b1} {:.1} % at {} frames",
                metric.name(),
                curve.mean[last],
                curve.std[last],
                format_frames(curve.frames[last])
            ));
        }
        println!("{line}");
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

// ---------------------------------------------------------------------------
// Reading runs
// ---------------------------------------------------------------------------

/// Reads `metrics.csv`. Columns are found by name in the header, so files with extra
/// or reordered columns read the same; a repeated header line (files concatenated)
/// is skipped; blank lines are skipped.
pub fn read_metrics_csv(path: &Path) -> Result<Vec<MetricsPoint>, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut lines = text.lines().enumerate();
    let header = loop {
        match lines.next() {
            Some((_, line)) if line.trim().is_empty() => continue,
            Some((_, line)) => break line.trim(),
            None => {
                return Err(PlotError::EmptyCsv {
                    path: path.to_path_buf(),
                });
            }
        }
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |column: &'static str| {
        names
            .iter()
            .position(|n| *n == column)
            .ok_or(PlotError::MissingColumn {
                path: path.to_path_buf(),
                column,
            })
    };
    let columns = Columns {
        wall_s: column("wall_s")?,
        frames: column("frames")?,
        episodes: column("episodes")?,
        success_rate: column("success_rate")?,
        spl: column("spl")?,
        episode_length: column("episode_length")?,
    };
    let mut points = Vec::new();
    for (index, line) in lines {
        let line = line.trim();
        if line.is_empty() || line == header {
            continue;
        }
        let row = Row {
            path,
            line: index + 1,
            fields: line.split(',').map(str::trim).collect(),
        };
        if row.fields.len() != names.len() {
            return Err(PlotError::FieldCount {
                path: path.to_path_buf(),
                line: row.line,
                expected: names.len(),
                found: row.fields.len(),
            });
        }
        points.push(MetricsPoint {
            wall_s: row.float(columns.wall_s, "wall_s")?,
            frames: row.integer(columns.frames, "frames")?,
            episodes: row.integer(columns.episodes, "episodes")?,
            success_rate: row.rate(columns.success_rate, "success_rate")?,
            spl: row.rate(columns.spl, "spl")?,
            episode_length: row.float(columns.episode_length, "episode_length")?,
        });
    }
    Ok(points)
}

/// Field index of each column [`MetricsPoint`] reads.
struct Columns {
    wall_s: usize,
    frames: usize,
    episodes: usize,
    success_rate: usize,
    spl: usize,
    episode_length: usize,
}

/// One data line of `metrics.csv`, split into fields.
struct Row<'a> {
    path: &'a Path,
    /// 1-based line number in the file.
    line: usize,
    fields: Vec<&'a str>,
}

impl Row<'_> {
    fn bad(&self, column: &'static str, index: usize, expected: &'static str) -> PlotError {
        PlotError::BadNumber {
            path: self.path.to_path_buf(),
            line: self.line,
            column,
            text: self.fields[index].to_string(),
            expected,
        }
    }

    fn integer(&self, index: usize, column: &'static str) -> Result<u64, PlotError> {
        self.fields[index]
            .parse()
            .map_err(|_| self.bad(column, index, "a whole number"))
    }

    fn float(&self, index: usize, column: &'static str) -> Result<f64, PlotError> {
        self.fields[index]
            .parse()
            .map_err(|_| self.bad(column, index, "a number"))
    }

    /// A value in [0, 1], or NaN (no episode in the window yet).
    fn rate(&self, index: usize, column: &'static str) -> Result<f64, PlotError> {
        let value = self.float(index, column)?;
        if value.is_nan() || (0.0..=1.0).contains(&value) {
            Ok(value)
        } else {
            Err(PlotError::OutOfRange {
                path: self.path.to_path_buf(),
                line: self.line,
                column,
                value,
            })
        }
    }
}

/// What identifies a run in its `config.json`.
struct RunIdentity {
    room: RoomType,
    method: ModelKind,
    seed: u64,
    /// Settings that must agree within a group: `with_stop` and `graph`, when present.
    settings: [(&'static str, Option<serde_json::Value>); 2],
}

fn read_run_identity(path: &Path) -> Result<RunIdentity, PlotError> {
    let bad = |reason: String| PlotError::BadConfig {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let config: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let field = |name: &str| {
        config
            .get(name)
            .cloned()
            .ok_or_else(|| bad(format!("no `{name}` field")))
    };
    let room_value = field("room")?;
    let room = serde_json::from_value::<RoomType>(room_value.clone())
        .ok()
        .or_else(|| room_value.as_str().and_then(RoomType::parse))
        .ok_or_else(|| bad(format!("`room` is {room_value}, not a room type")))?;
    let model_value = field("model")?;
    let method = serde_json::from_value::<ModelKind>(model_value.clone())
        .map_err(|_| bad(format!("`model` is {model_value}, not \"a3c\" or \"gcn\"")))?;
    let seed_value = field("seed")?;
    let seed = seed_value
        .as_u64()
        .ok_or_else(|| bad(format!("`seed` is {seed_value}, not a whole number")))?;
    Ok(RunIdentity {
        room,
        method,
        seed,
        settings: [
            ("with_stop", config.get("with_stop").cloned()),
            ("graph", config.get("graph").cloned()),
        ],
    })
}

/// Reads every run directory (`config.json` + `metrics.csv`) and groups the runs by
/// room and method. Groups come in [`RoomType::ALL`] order, A3C before GCN; runs
/// within a group by seed. Refuses a seed listed twice and runs of one group that
/// differ in the stop setting or the graph variant.
pub fn curves_from_run_dirs(dirs: &[PathBuf]) -> Result<Vec<CurveGroup>, PlotError> {
    struct Run {
        dir: PathBuf,
        identity: RunIdentity,
        points: Vec<MetricsPoint>,
    }
    if dirs.is_empty() {
        return Err(PlotError::NoCurves {
            reason: "no run directories given".into(),
        });
    }
    let mut runs: Vec<Run> = Vec::with_capacity(dirs.len());
    for dir in dirs {
        let identity = read_run_identity(&dir.join("config.json"))?;
        let points = read_metrics_csv(&dir.join("metrics.csv"))?;
        for other in &runs {
            let (a, b) = (&other.identity, &identity);
            if a.room != b.room || a.method != b.method {
                continue;
            }
            let named = |second: &PathBuf| (other.dir.clone(), second.clone());
            if a.seed == b.seed {
                let (first, second) = named(dir);
                return Err(PlotError::DuplicateSeed {
                    first,
                    second,
                    room: b.room,
                    method: method_label(b.method),
                    seed: b.seed,
                });
            }
            if let Some(((setting, _), _)) = a
                .settings
                .iter()
                .zip(&b.settings)
                .find(|((_, x), (_, y))| x != y)
            {
                let (first, second) = named(dir);
                return Err(PlotError::MixedSettings {
                    first,
                    second,
                    room: b.room,
                    method: method_label(b.method),
                    setting,
                });
            }
        }
        runs.push(Run {
            dir: dir.clone(),
            identity,
            points,
        });
    }
    let order = |run: &Run| {
        let room = RoomType::ALL
            .iter()
            .position(|r| *r == run.identity.room)
            .unwrap_or(RoomType::ALL.len());
        (room, run.identity.method.slug(), run.identity.seed)
    };
    runs.sort_by_key(|run| order(run));
    let mut groups: Vec<CurveGroup> = Vec::new();
    for run in runs {
        match groups.last_mut() {
            Some(group)
                if group.room == run.identity.room && group.method == run.identity.method =>
            {
                group.runs.push(run.points);
            }
            _ => groups.push(CurveGroup {
                room: run.identity.room,
                method: run.identity.method,
                runs: vec![run.points],
            }),
        }
    }
    Ok(groups)
}

// ---------------------------------------------------------------------------
// Resampling and averaging
// ---------------------------------------------------------------------------

/// A run's `(frames, percent)` series, strictly increasing in frames: NaN rows
/// skipped, and rows a restart superseded dropped (see the module doc).
pub fn run_series(run: &[MetricsPoint], metric: CurveMetric) -> Vec<(f64, f64)> {
    let mut series: Vec<(f64, f64)> = Vec::with_capacity(run.len());
    for point in run {
        let frames = point.frames as f64;
        // A row at or before an earlier row's frame count means the run went back
        // (restart from a checkpoint): the newer rows describe the run from here on.
        while series.last().is_some_and(|&(last, _)| last >= frames) {
            series.pop();
        }
        let value = metric.percent(point);
        if value.is_finite() {
            series.push((frames, value));
        }
    }
    series
}

/// Linear interpolation of `series` (strictly increasing x) at `x`; `None` outside
/// its x range or for an empty series.
pub fn interpolate_at(series: &[(f64, f64)], x: f64) -> Option<f64> {
    let (&(first_x, first_y), &(last_x, _)) = (series.first()?, series.last()?);
    if !(first_x..=last_x).contains(&x) {
        return None;
    }
    if x == first_x {
        return Some(first_y);
    }
    // First point at or beyond x; it has a predecessor because x > first_x.
    let upper = series.partition_point(|&(px, _)| px < x);
    let (x1, y1) = series[upper];
    let (x0, y0) = series[upper - 1];
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

/// The group's mean and standard deviation (percent) of `metric` over its runs, on
/// `grid_points` evenly spaced frame counts across the range all runs cover.
pub fn mean_curve(
    group: &CurveGroup,
    metric: CurveMetric,
    grid_points: usize,
) -> Result<MeanCurve, PlotError> {
    let method = method_label(group.method);
    if group.runs.is_empty() {
        return Err(PlotError::NoCurves {
            reason: format!("{} {method} has no runs", group.room),
        });
    }
    let mut all_series = Vec::with_capacity(group.runs.len());
    for (run, points) in group.runs.iter().enumerate() {
        let series = run_series(points, metric);
        if series.is_empty() {
            return Err(PlotError::EmptyRun {
                room: group.room,
                method,
                run,
                metric: metric.name(),
            });
        }
        all_series.push(series);
    }
    let start = all_series
        .iter()
        .map(|s| s[0].0)
        .fold(f64::NEG_INFINITY, f64::max);
    let end = all_series
        .iter()
        .map(|s| s[s.len() - 1].0)
        .fold(f64::INFINITY, f64::min);
    if end < start {
        return Err(PlotError::NoOverlap {
            room: group.room,
            method,
            start,
            end,
        });
    }
    let points = if end > start { grid_points.max(2) } else { 1 };
    let frames: Vec<f64> = (0..points)
        .map(|i| match points {
            1 => start,
            // The last point is `end` exactly, so no rounding pushes it past a run's end.
            _ if i == points - 1 => end,
            _ => start + (end - start) * i as f64 / (points - 1) as f64,
        })
        .collect();
    let runs = all_series.len();
    let mut mean = Vec::with_capacity(points);
    let mut std = Vec::with_capacity(points);
    let mut values = vec![0.0; runs];
    for &x in &frames {
        for (value, series) in values.iter_mut().zip(&all_series) {
            // Inside every run's range by construction of the grid.
            *value = interpolate_at(series, x).unwrap_or(f64::NAN);
        }
        let m = values.iter().sum::<f64>() / runs as f64;
        let variance = if runs > 1 {
            values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (runs - 1) as f64
        } else {
            0.0
        };
        mean.push(m);
        std.push(variance.sqrt());
    }
    Ok(MeanCurve {
        frames,
        mean,
        std,
        runs,
    })
}

// ---------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------

/// Width and height of the PNG [`learning_curves_png`] writes for `rooms` room types:
/// a block of panels per metric (success rate above SPL), each block
/// `min(rooms, 2)` panels wide and `ceil(rooms / 2)` high.
pub fn learning_curves_size(rooms: usize) -> (u32, u32) {
    let rooms = rooms.max(1);
    let columns = rooms.min(PANEL_COLUMNS) as u32;
    let rows = rooms.div_ceil(PANEL_COLUMNS) as u32;
    (
        columns * PANEL_WIDTH_PX,
        TITLE_BAND_PX + 2 * (SECTION_BAND_PX + rows * PANEL_HEIGHT_PX),
    )
}

/// Draws success rate and SPL learning curves of `groups` into the PNG `out`, of
/// [`learning_curves_size`] for the number of distinct rooms.
pub fn learning_curves_png(groups: &[CurveGroup], out: &Path) -> Result<(), PlotError> {
    if groups.is_empty() {
        return Err(PlotError::NoCurves {
            reason: "no curve groups".into(),
        });
    }
    for (i, a) in groups.iter().enumerate() {
        if groups[..i]
            .iter()
            .any(|b| a.room == b.room && a.method == b.method)
        {
            return Err(PlotError::DuplicateGroup {
                room: a.room,
                method: method_label(a.method),
            });
        }
    }
    let rooms: Vec<RoomType> = RoomType::ALL
        .into_iter()
        .filter(|room| groups.iter().any(|g| g.room == *room))
        .collect();
    // Curves first, so a bad group fails before any file is touched.
    let mut panels: Vec<Panel> = Vec::with_capacity(2 * rooms.len());
    for metric in [CurveMetric::SuccessRate, CurveMetric::Spl] {
        for &room in &rooms {
            let mut lines = Vec::new();
            let mut methods: Vec<&CurveGroup> = groups.iter().filter(|g| g.room == room).collect();
            methods.sort_by_key(|g| g.method.slug());
            for group in methods {
                lines.push((group.method, mean_curve(group, metric, CURVE_GRID_POINTS)?));
            }
            panels.push(Panel {
                room,
                metric,
                lines,
            });
        }
    }
    ensure_fonts_registered()?;
    if let Some(dir) = out.parent()
        && !dir.as_os_str().is_empty()
        && !dir.is_dir()
    {
        return Err(PlotError::Render(RenderError::MissingDirectory {
            path: out.to_path_buf(),
            dir: dir.to_path_buf(),
        }));
    }
    let draw_error = |message: String| PlotError::Draw {
        path: out.to_path_buf(),
        message,
    };
    let size = learning_curves_size(rooms.len());
    let root = BitMapBackend::new(out, size).into_drawing_area();
    draw_figure(&root, &panels, rooms.len()).map_err(draw_error)?;
    root.present().map_err(|e| draw_error(e.to_string()))
}

/// One panel: one room, one metric, a line per method.
struct Panel {
    room: RoomType,
    metric: CurveMetric,
    lines: Vec<(ModelKind, MeanCurve)>,
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw_figure(root: &Area, panels: &[Panel], rooms: usize) -> Result<(), String> {
    let text = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(text)?;
    let seeds: Vec<usize> = panels
        .iter()
        .flat_map(|p| p.lines.iter().map(|(_, c)| c.runs))
        .collect();
    let (fewest, most) = (
        seeds.iter().copied().min().unwrap_or(0),
        seeds.iter().copied().max().unwrap_or(0),
    );
    let seeds_text = if fewest == most {
        format!("{most}")
    } else {
        format!("{fewest}-{most}")
    };
    // Two short lines, so the title fits the one-room figure (one panel wide).
    let subtitle = format!("mean over {seeds_text} seeds, shaded band = \u{b1}1 std");
    let (title_band, body) = root.split_vertically(TITLE_BAND_PX);
    title_band
        .draw(&Text::new(
            "Learning curves",
            (16, 12),
            ("sans-serif", TITLE_FONT_PX).into_font().color(&BLACK),
        ))
        .map_err(text)?;
    title_band
        .draw(&Text::new(
            subtitle,
            (16, 12 + TITLE_FONT_PX as i32 + 8),
            ("sans-serif", SUBTITLE_FONT_PX)
                .into_font()
                .color(&RGBColor(60, 60, 60)),
        ))
        .map_err(text)?;
    let rows = rooms.div_ceil(PANEL_COLUMNS) as u32;
    let columns = rooms.min(PANEL_COLUMNS);
    let block_height = SECTION_BAND_PX + rows * PANEL_HEIGHT_PX;
    let (top, bottom) = body.split_vertically(block_height);
    for (block, panels) in [top, bottom].iter().zip(panels.chunks(rooms)) {
        let (section, grid) = block.split_vertically(SECTION_BAND_PX);
        let metric = panels
            .first()
            .map_or(CurveMetric::SuccessRate, |p| p.metric);
        let heading = match metric {
            CurveMetric::SuccessRate => "Success rate (%)",
            CurveMetric::Spl => "SPL: success weighted by path length (%)",
        };
        section
            .draw(&Text::new(
                heading,
                (16, 8),
                ("sans-serif", SECTION_FONT_PX)
                    .into_font()
                    .color(&RGBColor(60, 60, 60)),
            ))
            .map_err(text)?;
        let cells = grid.split_evenly((rows as usize, columns));
        for (cell, panel) in cells.iter().zip(panels) {
            draw_panel(cell, panel)?;
        }
    }
    Ok(())
}

fn draw_panel(area: &Area, panel: &Panel) -> Result<(), String> {
    let text = |e: DrawingAreaErrorKind<_>| e.to_string();
    let x_end = panel
        .lines
        .iter()
        .filter_map(|(_, c)| c.frames.last().copied())
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{}: {}", room_title(panel.room), panel.metric.name()),
            ("sans-serif", CAPTION_FONT_PX),
        )
        .margin(12)
        .margin_right(24)
        .x_label_area_size(46)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_end, 0.0..100.0)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc("frames")
        .y_desc(panel.metric.axis_label())
        .x_labels(7)
        .y_labels(11)
        .x_label_formatter(&|x| format_frames(*x))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .axis_desc_style(("sans-serif", AXIS_LABEL_FONT_PX))
        .label_style(("sans-serif", TICK_FONT_PX))
        .max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(text)?;
    for (method, curve) in &panel.lines {
        let colour = method_colour(*method);
        if curve.runs > 1 {
            let upper = curve
                .frames
                .iter()
                .zip(curve.mean.iter().zip(&curve.std))
                .map(|(&x, (&m, &s))| (x, (m + s).min(100.0)));
            let lower = curve
                .frames
                .iter()
                .zip(curve.mean.iter().zip(&curve.std))
                .rev()
                .map(|(&x, (&m, &s))| (x, (m - s).max(0.0)));
            let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    colour.mix(BAND_OPACITY).filled(),
                )))
                .map_err(text)?;
        }
    }
    for (method, curve) in &panel.lines {
        let colour = method_colour(*method);
        let style = colour.stroke_width(LINE_WIDTH_PX);
        let label = format!(
            "{}, {} seed{}",
            method_label(*method),
            curve.runs,
            if curve.runs == 1 { "" } else { "s" }
        );
        chart
            .draw_series(LineSeries::new(
                curve.frames.iter().copied().zip(curve.mean.iter().copied()),
                style,
            ))
            .map_err(text)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", LEGEND_FONT_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(text)
}

/// Frame counts as axis labels: `0`, `500k`, `1.5M`, `25M`.
pub fn format_frames(frames: f64) -> String {
    let (scaled, suffix) = if frames.abs() >= 1e6 {
        (frames / 1e6, "M")
    } else if frames.abs() >= 1e3 {
        (frames / 1e3, "k")
    } else {
        (frames, "")
    };
    let mut text = format!("{scaled:.2}");
    while text.ends_with('0') {
        text.pop();
    }
    if text.ends_with('.') {
        text.pop();
    }
    format!("{text}{suffix}")
}
