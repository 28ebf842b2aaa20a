//! Learning curves *(paper, appendix B)*: success rate and SPL against training
//! frames, one panel per room type, one line per method (A3C, GCN), the mean over
//! seeds with a band of plus or minus one standard deviation.
//!
//! Data flow: every run directory holds `config.json` (room, model, seed) and
//! `metrics.csv` (one row per progress line, see [`crate::metrics_csv::MetricsRow`]).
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

use crate::metrics_csv::{MetricsCsvError, read_rows};
use crate::train::common::EPISODE_WINDOW;
use learning::model::ModelKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use sim::RoomType;
use sim::render::{RenderError, ensure_fonts_registered};
use std::path::{Path, PathBuf};

mod drawing;
mod reading;
mod statistics;

pub use drawing::*;
pub use reading::*;
pub use statistics::*;

/// Points of the common frame grid: finer than any pixel column of a panel's plot
/// area needs, so a linear interpolation between them is invisible.
pub const CURVE_GRID_POINTS: usize = 200;
/// One panel's size: wide enough for 7 frame labels like "12.5M", tall enough for
/// a 0-100 % axis with 10 % steps.
pub const PANEL_WIDTH_PX: u32 = 640;
pub const PANEL_HEIGHT_PX: u32 = 420;
/// Band above everything holding the figure's title and its two subtitle lines.
pub const TITLE_BAND_PX: u32 = 100;
/// One row of the figure's legend (below the title, outside every plot area), and the
/// space above and below its rows.
const LEGEND_ROW_PX: u32 = 24;
const LEGEND_PADDING_PX: u32 = 6;
/// Band above each metric's block of panels holding its name.
pub const SECTION_BAND_PX: u32 = 40;
/// Panels per row: four rooms make the 2 x 2 grid of the brief.
const PANEL_COLUMNS: usize = 2;

/// Line and band colours, one per network in [`ModelKind::ALL`]'s order: a
/// blue/orange pair for A3C and GCN that stays distinct for red-green colour-blind
/// readers, grey for the blind control; a variant added to the registry takes the
/// next colour.
const METHOD_PALETTE: [RGBColor; 8] = [
    RGBColor(230, 97, 1),
    RGBColor(153, 153, 153),
    RGBColor(94, 60, 153),
    RGBColor(33, 102, 172),
    RGBColor(27, 158, 119),
    RGBColor(231, 41, 138),
    RGBColor(166, 118, 29),
    RGBColor(102, 166, 30),
];

/// Line and band colour per method, fixed so every figure reads the same way.
pub fn method_colour(method: ModelKind) -> RGBColor {
    let index = ModelKind::ALL
        .iter()
        .position(|kind| *kind == method)
        .unwrap_or(0);
    METHOD_PALETTE[index % METHOD_PALETTE.len()]
}

/// The name a method has in the figures' legends.
pub fn method_label(method: ModelKind) -> &'static str {
    method.description()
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
    /// `metrics.csv` could not be read (missing, empty, a bad header or row).
    #[error(transparent)]
    Metrics(#[from] MetricsCsvError),
    /// A rate is outside [0, 1] (and not NaN, which means "no episode yet").
    #[error("{path} line {line}: column `{column}` is {value}, outside [0, 1]")]
    OutOfRange {
        path: PathBuf,
        line: u64,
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
