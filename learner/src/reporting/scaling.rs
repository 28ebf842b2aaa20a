//! The multi-process trainer's throughput model (`learner scaling`): per-frame costs
//! measured in one run's time breakdowns predict the frames/s of other numbers of
//! cores, actors and learner threads; the command checks the prediction against
//! other measured runs and draws both.
//!
//! The model. A frame costs the learner `s` seconds of work that runs on one thread
//! (checking and copying messages, the optimiser, publishing weights, the loss) and
//! `p` CPU seconds that its data-parallel forward + backward spreads over its update
//! threads; it costs the actors `a` CPU seconds (inference, stepping, sending). On N
//! cores with A actors and t learner threads the run is held by the tightest of
//!
//! - the cores:   u N / (s + p + a)
//! - the learner: 1 / (s + p / min(t, N))
//! - the actors:  min(A, N) / a   (each actor is one thread)
//!
//! which names the bottleneck; u is the share of its cores the calibration run kept
//! busy (its CPU time over cores x wall time: waiting on each other, the processes
//! leave some idle), assumed the same elsewhere. Costs are taken from the calibration
//! run's CPU time
//! (`cpu_s` of each `timing/<process>.json`) and the learner's single-threaded parts
//! (wall time, which is CPU time for a busy single thread).

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use runtime::timing::TimeBreakdown;
use std::path::{Path, PathBuf};

/// The learner's parts that run on one thread (everything but the data-parallel
/// forward + backward, waiting and start-up).
const LEARNER_SERIAL_PARTS: [&str; 7] = [
    "validating and copying",
    "publishing weights",
    "optimizer",
    "loss",
    "receiving",
    "checkpointing",
    "logging",
];

/// What one multi-process run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredRun {
    pub dir: PathBuf,
    pub cores: usize,
    pub actors: usize,
    pub learner_threads: usize,
    /// Frames the learner trained per second of its life after start-up.
    pub frames_per_s: f64,
    pub learner: TimeBreakdown,
    pub actor_frames: u64,
    /// The actors' CPU time after their start-up.
    pub actor_cpu_s: f64,
}

/// Wall time of a breakdown after its start-up part.
fn active_wall_s(breakdown: &TimeBreakdown) -> f64 {
    let starting = breakdown.parts.get("starting").copied().unwrap_or(0.0);
    (breakdown.wall_s - starting).max(1e-9)
}

/// Per-frame costs, seconds (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCosts {
    /// Learner work on one thread.
    pub learner_serial: f64,
    /// Learner forward + backward CPU time, spread over its threads.
    pub learner_parallel: f64,
    /// Actor CPU time.
    pub actors: f64,
    /// Share of its cores the calibration run kept busy, in (0, 1].
    pub core_utilisation: f64,
}

/// Which limit holds a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    Cores,
    Learner,
    Actors,
}

impl Bound {
    pub fn name(self) -> &'static str {
        match self {
            Bound::Cores => "cores",
            Bound::Learner => "learner",
            Bound::Actors => "actors",
        }
    }
}

impl FrameCosts {
    /// The costs `run` measured.
    pub fn of(run: &MeasuredRun) -> FrameCosts {
        let frames = run.learner.frames.max(1) as f64;
        let serial: f64 = LEARNER_SERIAL_PARTS
            .iter()
            .filter_map(|part| run.learner.parts.get(*part))
            .sum();
        let starting = run.learner.parts.get("starting").copied().unwrap_or(0.0);
        let parallel_cpu = (run.learner.cpu_s - serial - starting).max(0.0);
        let busy = (run.learner.cpu_s - starting + run.actor_cpu_s)
            / (run.cores.max(1) as f64 * active_wall_s(&run.learner));
        FrameCosts {
            learner_serial: serial / frames,
            learner_parallel: parallel_cpu / frames,
            actors: run.actor_cpu_s / run.actor_frames.max(1) as f64,
            core_utilisation: busy.clamp(1e-3, 1.0),
        }
    }

    /// Predicted frames/s on `cores` cores with `actors` actors and `threads` learner
    /// threads, and the limit that sets it.
    pub fn predict(&self, cores: usize, actors: usize, threads: usize) -> (f64, Bound) {
        let (n, a, t) = (cores.max(1) as f64, actors.max(1), threads.max(1));
        let bounds = [
            (
                self.core_utilisation * n
                    / (self.learner_serial + self.learner_parallel + self.actors),
                Bound::Cores,
            ),
            (
                1.0 / (self.learner_serial + self.learner_parallel / t.min(cores.max(1)) as f64),
                Bound::Learner,
            ),
            (a.min(cores.max(1)) as f64 / self.actors, Bound::Actors),
        ];
        bounds
            .into_iter()
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .expect("three bounds")
    }

    /// The best split of `cores` cores between actors and learner threads (each from 1
    /// to `cores`), by the model.
    pub fn best_split(&self, cores: usize) -> (usize, usize, f64, Bound) {
        let mut best = (1, 1, 0.0, Bound::Cores);
        for actors in 1..=cores.max(1) {
            for threads in 1..=cores.max(1) {
                let (fps, bound) = self.predict(cores, actors, threads);
                if fps > best.2 * 1.001 {
                    best = (actors, threads, fps, bound);
                }
            }
        }
        best
    }
}

/// Reads a finished multi-process run: its config (actors, learner threads) and the
/// breakdowns its learner and actors wrote (with CPU time and cores).
pub fn read_run(dir: &Path) -> Result<MeasuredRun> {
    let run_dir = RunDir::new(dir);
    let cfg: RunConfig = run_dir
        .read_config()
        .with_context(|| format!("{} is not a run directory", dir.display()))?;
    let learner = TimeBreakdown::load(&run_dir.timing_path("learner"))
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("{} has no learner time breakdown", dir.display()))?;
    if learner.cpu_s <= 0.0 || learner.cores == 0 {
        bail!(
            "{}: the learner's time breakdown has no CPU time or cores (written by an older learner)",
            dir.display()
        );
    }
    let (mut actor_frames, mut actor_cpu_s) = (0, 0.0);
    for id in 0..cfg.runtime.actors {
        let path = run_dir.timing_path(&format!("actor-{id}"));
        let actor = TimeBreakdown::load(&path).map_err(anyhow::Error::msg)?;
        actor_frames += actor.frames;
        // Start-up (compiling the scenes) is CPU-bound: its wall time is CPU time.
        actor_cpu_s += (actor.cpu_s - actor.parts.get("starting").copied().unwrap_or(0.0)).max(0.0);
    }
    Ok(MeasuredRun {
        dir: dir.to_path_buf(),
        cores: learner.cores,
        actors: cfg.runtime.actors,
        learner_threads: cfg.update_threads(true).min(learner.cores),
        frames_per_s: learner.frames as f64 / active_wall_s(&learner),
        learner,
        actor_frames,
        actor_cpu_s,
    })
}

/// `learner scaling`.
#[derive(clap::Args, Debug)]
pub struct ScalingArgs {
    /// The run whose per-frame costs calibrate the model (a finished `learner train`
    /// run directory).
    #[arg(long)]
    pub calibrate: PathBuf,
    /// Further measured runs to check the model against.
    pub measured: Vec<PathBuf>,
    /// Draw predicted and measured frames/s against cores into this PNG.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Largest core count to predict.
    #[arg(long, default_value_t = 16)]
    pub max_cores: usize,
}

pub fn scaling_command(args: &ScalingArgs) -> Result<()> {
    let calibration = read_run(&args.calibrate)?;
    let costs = FrameCosts::of(&calibration);
    println!(
        "per-frame costs from {} ({} cores, {} actors, {} learner threads): learner {:.1} us on one thread + {:.1} us spread over its threads, actors {:.1} us; cores {:.0}% busy",
        calibration.dir.display(),
        calibration.cores,
        calibration.actors,
        calibration.learner_threads,
        1e6 * costs.learner_serial,
        1e6 * costs.learner_parallel,
        1e6 * costs.actors,
        100.0 * costs.core_utilisation
    );
    let mut measured = vec![calibration.clone()];
    for dir in &args.measured {
        measured.push(read_run(dir)?);
    }
    println!(
        "{:>5} {:>6} {:>7} {:>10} {:>10} {:>6}  bound   run",
        "cores", "actors", "threads", "measured", "predicted", "error"
    );
    for run in &measured {
        let (predicted, bound) = costs.predict(run.cores, run.actors, run.learner_threads);
        println!(
            "{:>5} {:>6} {:>7} {:>10.0} {:>10.0} {:>5.0}%  {:<7} {}",
            run.cores,
            run.actors,
            run.learner_threads,
            run.frames_per_s,
            predicted,
            100.0 * (predicted - run.frames_per_s) / run.frames_per_s,
            bound.name(),
            run.dir.display()
        );
    }
    println!("predicted, best split of N cores between actors and learner threads:");
    let mut curve = Vec::new();
    for cores in 1..=args.max_cores.max(1) {
        let (actors, threads, fps, bound) = costs.best_split(cores);
        println!(
            "{cores:>5} cores: {fps:>8.0} frames/s with {actors} actor(s), {threads} learner thread(s) ({} bound)",
            bound.name()
        );
        curve.push((cores as f64, fps));
    }
    if let Some(out) = &args.out {
        let points: Vec<MeasuredPoint> = measured.iter().map(MeasuredPoint::from).collect();
        draw(&curve, &points, out)?;
        println!("plot: {}", out.display());
    }
    Ok(())
}

/// A whole number of frames/s (or cores) as a tick label, thousands separated:
/// `0`, `5,000`, `45,000`; a tick between whole numbers gets no label.
fn whole_number_label(value: f64) -> String {
    if (value - value.round()).abs() > 1e-6 {
        return String::new();
    }
    let digits = format!("{}", value.round().abs() as u64);
    let mut text = String::new();
    for (index, digit) in digits.chars().enumerate() {
        if index > 0 && (digits.len() - index) % 3 == 0 {
            text.push(',');
        }
        text.push(digit);
    }
    if value < -0.5 {
        format!("-{text}")
    } else {
        text
    }
}

/// Which way [`spread_labels`] moves a label off a crowded row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Spread {
    Up,
    Down,
}

/// Where labels wanted at the pixel rows `wanted` go so that no two are closer than
/// `gap`: a label with room stays at its row, crowded ones move `direction` only
/// (into the free side of the curve), keeping their order; of labels wanted at one
/// row, the earlier in `wanted` ends up higher. Same order as `wanted`.
fn spread_labels(wanted: &[i32], gap: i32, direction: Spread) -> Vec<i32> {
    let mut order: Vec<usize> = (0..wanted.len()).collect();
    match direction {
        // Bottom first, each at most `gap` above the one below it.
        Spread::Up => order.sort_by_key(|&i| (std::cmp::Reverse(wanted[i]), std::cmp::Reverse(i))),
        // Top first, each at least `gap` below the one above it.
        Spread::Down => order.sort_by_key(|&i| (wanted[i], i)),
    }
    let mut rows = vec![0; wanted.len()];
    let mut previous: Option<i32> = None;
    for index in order {
        let row = match (direction, previous) {
            (_, None) => wanted[index],
            (Spread::Up, Some(below)) => wanted[index].min(below - gap),
            (Spread::Down, Some(above)) => wanted[index].max(above + gap),
        };
        rows[index] = row;
        previous = Some(row);
    }
    rows
}

/// One measured run as the figure shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasuredPoint {
    pub cores: usize,
    pub actors: usize,
    pub frames_per_s: f64,
}

impl From<&MeasuredRun> for MeasuredPoint {
    fn from(run: &MeasuredRun) -> MeasuredPoint {
        MeasuredPoint {
            cores: run.cores,
            actors: run.actors,
            frames_per_s: run.frames_per_s,
        }
    }
}

/// Pixel height of a point label's row, and its distance from its point.
const POINT_LABEL_PX: u32 = 13;
const POINT_LABEL_OFFSET_PX: i32 = 18;

/// Draws the model's curve (frames/s against cores) and the measured runs, each
/// labelled with its actors, into the PNG `out`.
pub fn draw(curve: &[(f64, f64)], measured: &[MeasuredPoint], out: &Path) -> Result<()> {
    sim::render::ensure_fonts_registered()?;
    let text = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing {}: {e}", out.display());
    let root = BitMapBackend::new(out, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(text)?;
    let y_max = curve
        .iter()
        .map(|p| p.1)
        .chain(measured.iter().map(|r| r.frames_per_s))
        .fold(1.0, f64::max)
        * 1.1;
    let x_max = curve.last().map_or(2.0, |p| p.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Multi-process trainer: frames/s against cores",
            ("sans-serif", 24),
        )
        .margin(16)
        .margin_right(40)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5..x_max + 0.5, 0.0..y_max)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc("cores")
        .y_desc("frames/s")
        // One label per core at most (the formatter leaves fractional ticks blank).
        .x_labels((x_max as usize).clamp(2, 16))
        .x_label_formatter(&|x| whole_number_label(*x))
        .y_label_formatter(&|y| whole_number_label(*y))
        .max_light_lines(1)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(text)?;
    chart
        .draw_series(LineSeries::new(
            curve.iter().copied(),
            ShapeStyle::from(&BLUE).stroke_width(2),
        ))
        .map_err(text)?
        .label("model, best split of the cores")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(
            measured
                .iter()
                .map(|r| Circle::new((r.cores as f64, r.frames_per_s), 5, RED.filled())),
        )
        .map_err(text)?
        .label("measured (one point per run)")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, RED.filled()));
    // The curve rises to the right: the upper left corner is free.
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(text)?;
    // Labels in pixels, stacked where points crowd (runs with the same cores and
    // similar frames/s) and joined to their points by a leader line. The curve rises
    // to the right, so a label goes up-left of its point, or down-right where the
    // y axis leaves no room on the left; either way off the curve.
    let label_style = ("sans-serif", POINT_LABEL_PX).into_font().color(&BLACK);
    let plot_left = chart.plotting_area().get_pixel_range().0.start;
    // Highest frames/s first, so labels of points in one pixel row keep their order.
    let mut order: Vec<usize> = (0..measured.len()).collect();
    order.sort_by(|&a, &b| {
        measured[b]
            .frames_per_s
            .total_cmp(&measured[a].frames_per_s)
    });
    let mut labels = Vec::with_capacity(order.len());
    for &index in &order {
        let run = &measured[index];
        let point = chart.backend_coord(&(run.cores as f64, run.frames_per_s));
        let actors = match run.actors {
            1 => "1 actor".to_string(),
            n => format!("{n} actors"),
        };
        let width = root
            .estimate_text_size(&actors, &label_style)
            .map_err(text)?
            .0 as i32;
        let left = point.0 - POINT_LABEL_OFFSET_PX - width >= plot_left;
        let wanted = if left {
            point.1 - POINT_LABEL_PX as i32 / 3
        } else {
            point.1 + POINT_LABEL_PX as i32
        };
        labels.push((point, actors, left, wanted));
    }
    // Left labels sit above the curve and move up; right ones below it and move down.
    let mut rows = vec![0; labels.len()];
    for (side, direction) in [(true, Spread::Up), (false, Spread::Down)] {
        let members: Vec<usize> = (0..labels.len()).filter(|&i| labels[i].2 == side).collect();
        let wanted: Vec<i32> = members.iter().map(|&i| labels[i].3).collect();
        let spread = spread_labels(&wanted, POINT_LABEL_PX as i32 + 3, direction);
        for (&i, row) in members.iter().zip(spread) {
            rows[i] = row;
        }
    }
    for ((point, actors, left, _), row) in labels.into_iter().zip(rows) {
        let (anchor, end) = if left {
            (HPos::Right, point.0 - POINT_LABEL_OFFSET_PX)
        } else {
            (HPos::Left, point.0 + POINT_LABEL_OFFSET_PX)
        };
        root.draw(&PathElement::new(
            vec![point, (end + if left { 2 } else { -2 }, row)],
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(text)?;
        let style = label_style.clone().pos(Pos::new(anchor, VPos::Center));
        root.draw(&Text::new(actors, (end, row), style))
            .map_err(text)?;
    }
    root.present().map_err(text)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn costs() -> FrameCosts {
        FrameCosts {
            learner_serial: 10e-6,
            learner_parallel: 100e-6,
            actors: 50e-6,
            core_utilisation: 1.0,
        }
    }

    #[test]
    fn the_tightest_bound_sets_the_prediction() {
        let c = costs();
        // 1 core: everything shares it, 1 / 160 us.
        let (fps, bound) = c.predict(1, 2, 2);
        assert!((fps - 6250.0).abs() < 1e-6, "{fps}");
        assert_eq!(bound, Bound::Cores);
        // 16 cores, 1 actor: the actor's thread limits, 1 / 50 us.
        let (fps, bound) = c.predict(16, 1, 16);
        assert!((fps - 20_000.0).abs() < 1e-6, "{fps}");
        assert_eq!(bound, Bound::Actors);
        // 16 cores, 16 actors, 1 learner thread: the learner, 1 / 110 us.
        let (fps, bound) = c.predict(16, 16, 1);
        assert!((fps - 1e6 / 110.0).abs() < 1e-6, "{fps}");
        assert_eq!(bound, Bound::Learner);
    }

    #[test]
    fn tick_labels_are_whole_numbers_with_thousands_separated() {
        assert_eq!(whole_number_label(0.0), "0");
        assert_eq!(whole_number_label(2.0), "2");
        assert_eq!(whole_number_label(5000.0), "5,000");
        assert_eq!(whole_number_label(45000.0), "45,000");
        assert_eq!(whole_number_label(1_234_567.0), "1,234,567");
        assert_eq!(whole_number_label(2.5), "");
    }

    #[test]
    fn crowded_point_labels_are_stacked_apart_one_way_and_lone_ones_stay_put() {
        // Four runs a few pixels apart, one far below.
        let wanted = [100, 104, 98, 102, 300];
        for direction in [Spread::Up, Spread::Down] {
            let rows = spread_labels(&wanted, 16, direction);
            assert_eq!(rows[4], 300, "{direction:?}");
            let mut crowded: Vec<i32> = rows[..4].to_vec();
            crowded.sort_unstable();
            assert!(crowded.windows(2).all(|w| w[1] - w[0] >= 16), "{rows:?}");
            // Only the chosen way, and in the points' order.
            match direction {
                Spread::Up => assert!(rows.iter().zip(&wanted).all(|(r, w)| r <= w)),
                Spread::Down => assert!(rows.iter().zip(&wanted).all(|(r, w)| r >= w)),
            }
            assert!(rows[2] < rows[0] && rows[0] < rows[3] && rows[3] < rows[1]);
        }
        // Labels wanted at one row: the earlier one ends up higher.
        assert_eq!(spread_labels(&[50, 50], 16, Spread::Up), vec![34, 50]);
        assert_eq!(spread_labels(&[50, 50], 16, Spread::Down), vec![50, 66]);
        assert_eq!(spread_labels(&[], 16, Spread::Up), Vec::<i32>::new());
    }

    /// The figure of docs/PERFORMANCE.md's scaling table (its measured frames/s and
    /// the model from its rounded costs), drawn to a temporary file: the drawing works
    /// on crowded points.
    #[test]
    fn the_scaling_figure_draws_crowded_measurements() {
        let c = FrameCosts {
            learner_serial: 4.7e-6,
            learner_parallel: 235e-6,
            actors: 96e-6,
            core_utilisation: 0.96,
        };
        let curve: Vec<(f64, f64)> = (1..=16).map(|n| (n as f64, c.best_split(n).2)).collect();
        let measured = [
            (2, 2, 5687.0),
            (2, 1, 5369.0),
            (2, 3, 5764.0),
            (2, 4, 5646.0),
            (1, 2, 3305.0),
        ]
        .map(|(cores, actors, frames_per_s)| MeasuredPoint {
            cores,
            actors,
            frames_per_s,
        });
        let dir = tempfile::Builder::new()
            .prefix("priornav-scaling-")
            .tempdir()
            .unwrap();
        let out = dir.path().join("scaling.png");
        draw(&curve, &measured, &out).unwrap();
        assert!(std::fs::metadata(&out).unwrap().len() > 1000);
    }

    #[test]
    fn more_cores_never_predict_fewer_frames_and_the_serial_part_caps_them() {
        let c = costs();
        let curve: Vec<f64> = (1..=64).map(|n| c.best_split(n).2).collect();
        assert!(curve.windows(2).all(|w| w[1] >= w[0] * 0.999), "{curve:?}");
        assert!(curve[63] <= 1.0 / c.learner_serial + 1e-6);
    }
}
