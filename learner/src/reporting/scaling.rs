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
        draw(&curve, &measured, out)?;
        println!("plot: {}", out.display());
    }
    Ok(())
}

fn draw(curve: &[(f64, f64)], measured: &[MeasuredRun], out: &Path) -> Result<()> {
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
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5..x_max + 0.5, 0.0..y_max)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc("cores")
        .y_desc("frames/s")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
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
                .map(|r| Circle::new((r.cores as f64, r.frames_per_s), 6, RED.filled())),
        )
        .map_err(text)?
        .label("measured (one point per run)")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, RED.filled()));
    chart
        .draw_series(measured.iter().map(|r| {
            Text::new(
                format!("{} actor(s)", r.actors),
                (r.cores as f64 + 0.1, r.frames_per_s),
                ("sans-serif", 13).into_font(),
            )
        }))
        .map_err(text)?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(text)?;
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
    fn more_cores_never_predict_fewer_frames_and_the_serial_part_caps_them() {
        let c = costs();
        let curve: Vec<f64> = (1..=64).map(|n| c.best_split(n).2).collect();
        assert!(curve.windows(2).all(|w| w[1] >= w[0] * 0.999), "{curve:?}");
        assert!(curve[63] <= 1.0 / c.learner_serial + 1e-6);
    }
}
