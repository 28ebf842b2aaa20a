//! Tests of the learning-curve plots (`learner::reporting::plots`) and the episode pictures
//! (`learner::reporting::episode_picture`): reading `metrics.csv` and `config.json`, the
//! resampled mean and standard-deviation band, the PNGs, and episode traces that
//! follow the world's transition graph.

use clap::Parser;
use learner::metrics_csv::{MetricsCsv, MetricsCsvError, MetricsRow, csv_header};
use learner::reporting::episode_picture::{
    EpisodeError, EpisodeTrace, episode_picture, render_episode_png, trace_episode,
};
use learner::reporting::plots::{
    CurveGroup, CurveMetric, MetricsPoint, PlotCurvesArgs, PlotError, curves_from_run_dirs,
    format_frames, interpolate_at, learning_curves_png, learning_curves_size, mean_curve,
    plot_curves, read_metrics_csv, run_series,
};
use learner::train::flags::TrainArgs;
use learning::model::{ModelKind, ModelSizes, Policy};
use sim::action::Action;
use sim::catalog::Class;
use sim::env::EnvConfig;
use sim::generator::{DEFAULT_WORLD_SEED, generate_scene};
use sim::world::World;
use sim::{Cell, RoomType};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A fresh, empty directory for one test's files.
fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("plots")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The 8-byte PNG signature and the IHDR chunk's width and height, read raw.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

fn row(frames: u64, success_rate: f64, spl: f64) -> MetricsRow {
    MetricsRow {
        wall_s: frames as f64 / 1000.0,
        frames,
        updates: frames / 320,
        frames_per_s: 1000.0,
        episodes: frames / 50,
        success_rate,
        spl,
        episode_length: 42.5,
        ..MetricsRow::default()
    }
}

fn point(frames: u64, success_rate: f64, spl: f64) -> MetricsPoint {
    MetricsPoint {
        wall_s: 0.0,
        frames,
        episodes: 0,
        success_rate,
        spl,
        episode_length: 0.0,
    }
}

fn write_csv(path: &Path, rows: &[MetricsRow]) {
    let mut csv = MetricsCsv::open(path).unwrap();
    for r in rows {
        csv.append(r).unwrap();
    }
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-9, "{what}: {a} vs {b}");
}

// ---------------------------------------------------------------------------
// metrics.csv
// ---------------------------------------------------------------------------

#[test]
fn metrics_written_by_the_trainer_read_back() {
    let path = scratch_dir("round_trip").join("metrics.csv");
    let rows = [
        row(0, f64::NAN, f64::NAN),
        row(3200, 0.125, 0.0625),
        row(6400, 0.5, 0.31416),
    ];
    write_csv(&path, &rows);
    let points = read_metrics_csv(&path).unwrap();
    assert_eq!(points.len(), rows.len());
    assert!(points[0].success_rate.is_nan() && points[0].spl.is_nan());
    for (p, r) in points.iter().zip(&rows).skip(1) {
        assert_eq!(p.frames, r.frames);
        assert_eq!(p.episodes, r.episodes);
        close(p.wall_s, r.wall_s, "wall_s");
        close(p.success_rate, r.success_rate, "success_rate");
        close(p.spl, r.spl, "spl");
        close(p.episode_length, r.episode_length, "episode_length");
    }
}

#[test]
fn columns_are_found_by_name_and_repeated_headers_skipped() {
    let path = scratch_dir("reordered").join("metrics.csv");
    let text = "spl,extra,frames,success_rate,wall_s,episodes,episode_length\n\
                0.1,x,100,0.2,1.5,3,40\n\
                \n\
                spl,extra,frames,success_rate,wall_s,episodes,episode_length\n\
                0.3,y,200,0.4,2.5,6,30\n";
    std::fs::write(&path, text).unwrap();
    let points = read_metrics_csv(&path).unwrap();
    assert_eq!(points.len(), 2);
    assert_eq!(points[1].frames, 200);
    close(points[1].success_rate, 0.4, "success_rate");
    close(points[1].spl, 0.3, "spl");
    assert_eq!(points[1].episodes, 6);
}

/// Appends `bad_line` to a valid two-row file and checks that reading fails with a
/// message naming the file, and containing each of `expected`.
fn check_malformed(name: &str, bad_line: &str, expected: &[&str]) {
    let path = scratch_dir(name).join("metrics.csv");
    write_csv(&path, &[row(100, 0.1, 0.05), row(200, 0.2, 0.1)]);
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str(bad_line);
    text.push('\n');
    std::fs::write(&path, text).unwrap();
    let message = read_metrics_csv(&path).unwrap_err().to_string();
    assert!(
        message.contains(&path.display().to_string()),
        "{name}: {message}"
    );
    for part in expected {
        assert!(message.contains(part), "{name}: `{message}` lacks `{part}`");
    }
}

#[test]
fn malformed_rows_are_reported_with_file_and_line() {
    let good = row(300, 0.3, 0.2).csv_line();
    let fields: Vec<&str> = good.split(',').collect();
    let with = |index: usize, value: &str| {
        let mut f = fields.clone();
        f[index] = value;
        f.join(",")
    };
    let header = csv_header();
    let column = |name: &str| header.split(',').position(|c| c == name).unwrap();
    check_malformed(
        "bad_frames",
        &with(column("frames"), "12x"),
        &["line 4", "`frames`", "`12x`", "whole number"],
    );
    check_malformed(
        "bad_spl",
        &with(column("spl"), "zero"),
        &["line 4", "`spl`", "`zero`"],
    );
    let header_has = format!("header has {}", header.split(',').count());
    check_malformed(
        "short_row",
        &fields[..5].join(","),
        &["line 4", "5 fields", &header_has],
    );
    check_malformed(
        "rate_out_of_range",
        &with(column("success_rate"), "1.5"),
        &["line 4", "`success_rate`", "1.5", "outside [0, 1]"],
    );
}

#[test]
fn a_header_without_a_needed_column_or_no_header_is_an_error() {
    let dir = scratch_dir("headers");
    let missing = dir.join("missing.csv");
    std::fs::write(
        &missing,
        "wall_s,frames,episodes,success_rate,episode_length\n",
    )
    .unwrap();
    let message = read_metrics_csv(&missing).unwrap_err().to_string();
    assert!(
        message.contains("line 1") && message.contains("`spl`"),
        "{message}"
    );
    let empty = dir.join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    assert!(matches!(
        read_metrics_csv(&empty),
        Err(PlotError::Metrics(MetricsCsvError::Empty { .. }))
    ));
    let absent = dir.join("absent.csv");
    assert!(matches!(
        read_metrics_csv(&absent),
        Err(PlotError::Metrics(MetricsCsvError::Io { .. }))
    ));
}

// ---------------------------------------------------------------------------
// Resampling and the band
// ---------------------------------------------------------------------------

fn group(runs: Vec<Vec<MetricsPoint>>) -> CurveGroup {
    CurveGroup {
        room: RoomType::Kitchen,
        method: ModelKind::Gcn,
        runs,
    }
}

#[test]
fn two_seeds_average_to_the_mean_with_a_sample_std_band() {
    let run = |sr: f64, spl: f64| {
        (0..=4)
            .map(|i| point(i * 1000, sr, spl))
            .collect::<Vec<_>>()
    };
    let g = group(vec![run(0.2, 0.1), run(0.4, 0.1)]);
    let curve = mean_curve(&g, CurveMetric::SuccessRate, 9).unwrap();
    assert_eq!(curve.runs, 2);
    assert_eq!(curve.frames.len(), 9);
    close(curve.frames[0], 0.0, "grid start");
    close(curve.frames[8], 4000.0, "grid end");
    for (m, s) in curve.mean.iter().zip(&curve.std) {
        close(*m, 30.0, "mean SR %");
        // Sample std of {20, 40}: sqrt(2 * 10^2 / 1) = 14.142...
        close(*s, 200f64.sqrt(), "std SR %");
    }
    let spl = mean_curve(&g, CurveMetric::Spl, 9).unwrap();
    assert!(spl.mean.iter().all(|m| (m - 10.0).abs() < 1e-9));
    assert!(spl.std.iter().all(|s| s.abs() < 1e-9));
    let single = mean_curve(&group(vec![run(0.7, 0.5)]), CurveMetric::SuccessRate, 5).unwrap();
    assert!(single.std.iter().all(|s| *s == 0.0));
    assert!(single.mean.iter().all(|m| (m - 70.0).abs() < 1e-9));
}

#[test]
fn runs_logged_at_different_frames_are_interpolated_onto_their_common_range() {
    // Run A rises linearly: SR = frames / 200. Run B is flat at 30 %.
    let a = vec![
        point(0, 0.0, 0.0),
        point(100, 0.5, 0.0),
        point(200, 1.0, 0.0),
    ];
    let b = vec![
        point(50, 0.3, 0.0),
        point(150, 0.3, 0.0),
        point(250, 0.3, 0.0),
    ];
    let curve = mean_curve(&group(vec![a, b]), CurveMetric::SuccessRate, 4).unwrap();
    // Common range: the latest start (50) to the earliest end (200).
    assert_eq!(curve.frames, vec![50.0, 100.0, 150.0, 200.0]);
    for (&x, &m) in curve.frames.iter().zip(&curve.mean) {
        close(m, (x / 2.0 + 30.0) / 2.0, &format!("mean at {x}"));
    }
    let series = [(0.0, 0.0), (10.0, 100.0), (30.0, 0.0)];
    assert_eq!(interpolate_at(&series, 5.0), Some(50.0));
    assert_eq!(interpolate_at(&series, 10.0), Some(100.0));
    assert_eq!(interpolate_at(&series, 20.0), Some(50.0));
    assert_eq!(interpolate_at(&series, 30.0), Some(0.0));
    assert_eq!(interpolate_at(&series, 31.0), None);
    assert_eq!(interpolate_at(&series, -1.0), None);
    assert_eq!(interpolate_at(&[], 0.0), None);
}

#[test]
fn a_restart_supersedes_rows_and_nan_rows_are_skipped() {
    let run = vec![
        point(0, f64::NAN, f64::NAN),
        point(100, 0.1, 0.0),
        point(200, 0.2, 0.0),
        point(300, 0.3, 0.0),
        // Restarted from the checkpoint at 150 frames.
        point(150, 0.15, 0.0),
        point(250, 0.25, 0.0),
    ];
    let series = run_series(&run, CurveMetric::SuccessRate);
    let frames: Vec<f64> = series.iter().map(|p| p.0).collect();
    assert_eq!(frames, vec![100.0, 150.0, 250.0]);
    close(series[2].1, 25.0, "value after the restart");
}

#[test]
fn runs_without_common_frames_or_data_are_refused() {
    let early = vec![point(0, 0.1, 0.1), point(100, 0.2, 0.1)];
    let late = vec![point(200, 0.1, 0.1), point(300, 0.2, 0.1)];
    let message = mean_curve(&group(vec![early.clone(), late]), CurveMetric::Spl, 10)
        .unwrap_err()
        .to_string();
    assert!(message.contains("share no frame range"), "{message}");
    let empty = vec![point(0, f64::NAN, f64::NAN)];
    let err = mean_curve(&group(vec![early, empty]), CurveMetric::Spl, 10).unwrap_err();
    assert!(matches!(err, PlotError::EmptyRun { run: 1, .. }), "{err}");
}

#[test]
fn frame_labels_are_short() {
    for (frames, text) in [
        (0.0, "0"),
        (750.0, "750"),
        (2500.0, "2.5k"),
        (500_000.0, "500k"),
        (1_500_000.0, "1.5M"),
        (25_000_000.0, "25M"),
    ] {
        assert_eq!(format_frames(frames), text);
    }
}

// ---------------------------------------------------------------------------
// Run directories and the PNG
// ---------------------------------------------------------------------------

#[derive(Parser)]
struct TrainCli {
    #[command(flatten)]
    args: TrainArgs,
}

/// A run directory with a real `config.json` (from `RunConfig`) and a `metrics.csv`
/// whose success rate rises to `final_sr`.
fn make_run(root: &Path, flags: &[&str], final_sr: f64) -> PathBuf {
    let mut argv = vec!["train"];
    argv.extend_from_slice(flags);
    let cli = TrainCli::parse_from(argv);
    let mut cfg = cli.args.resolve().unwrap();
    let dir = root.join(format!(
        "{}-{}-{}-s{}",
        cfg.room.slug(),
        cfg.model.slug(),
        cfg.with_stop,
        cfg.seed
    ));
    std::fs::create_dir_all(&dir).unwrap();
    cfg.run_dir = dir.clone();
    std::fs::write(
        dir.join("config.json"),
        serde_json::to_string_pretty(&cfg).unwrap(),
    )
    .unwrap();
    // Rows every ~3000 frames with a per-seed offset, as a wall-clock timer gives.
    let offset = cfg.seed * 170;
    let rows: Vec<MetricsRow> = (0..=20u64)
        .map(|i| {
            let frames = i * 3000 + offset;
            let progress = i as f64 / 20.0;
            let wiggle = 0.03 * ((i + cfg.seed) as f64).sin();
            let sr = (final_sr * progress + wiggle).clamp(0.0, 1.0);
            row(frames, sr, sr * 0.6)
        })
        .collect();
    write_csv(&dir.join("metrics.csv"), &rows);
    dir
}

#[test]
fn run_directories_are_grouped_by_room_and_method_in_a_fixed_order() {
    let root = scratch_dir("run_dirs");
    let dirs = vec![
        make_run(
            &root,
            &["--room", "bedroom", "--model", "gcn", "--seed", "2"],
            0.6,
        ),
        make_run(
            &root,
            &["--room", "kitchen", "--model", "gcn", "--seed", "1"],
            0.7,
        ),
        make_run(
            &root,
            &["--room", "bedroom", "--model", "a3c", "--seed", "1"],
            0.4,
        ),
        make_run(
            &root,
            &["--room", "bedroom", "--model", "gcn", "--seed", "1"],
            0.5,
        ),
    ];
    let groups = curves_from_run_dirs(&dirs).unwrap();
    let keys: Vec<(RoomType, ModelKind, usize)> = groups
        .iter()
        .map(|g| (g.room, g.method, g.runs.len()))
        .collect();
    assert_eq!(
        keys,
        vec![
            (RoomType::Kitchen, ModelKind::Gcn, 1),
            (RoomType::Bedroom, ModelKind::A3c, 1),
            (RoomType::Bedroom, ModelKind::Gcn, 2),
        ]
    );
    // Seed order within a group: seed 1 logs at 170 frames past seed 0's grid.
    assert_eq!(groups[2].runs[0][0].frames, 170);
    assert_eq!(groups[2].runs[1][0].frames, 340);
}

#[test]
fn duplicate_seeds_mixed_settings_and_bad_configs_are_refused() {
    let root = scratch_dir("bad_run_dirs");
    let a = make_run(
        &root,
        &["--room", "kitchen", "--model", "a3c", "--seed", "1"],
        0.5,
    );
    let stop = make_run(
        &root,
        &[
            "--room", "kitchen", "--model", "a3c", "--seed", "2", "--stop",
        ],
        0.5,
    );
    let message = curves_from_run_dirs(&[a.clone(), a.clone()])
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("seed 1") && message.contains("list each run once"),
        "{message}"
    );
    let message = curves_from_run_dirs(&[a.clone(), stop.clone()])
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("`with_stop`") && message.contains(&stop.display().to_string()),
        "{message}"
    );

    let broken = root.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::copy(a.join("metrics.csv"), broken.join("metrics.csv")).unwrap();
    for (config, expected) in [
        ("{ not json", "not valid JSON"),
        (r#"{"model": "gcn", "seed": 1}"#, "missing field `room`"),
        (
            r#"{"room": "Attic", "model": "gcn", "seed": 1}"#,
            "`room`: unknown variant `Attic`",
        ),
        (
            r#"{"room": "Kitchen", "model": "rnn", "seed": 1}"#,
            "`model`",
        ),
        (
            r#"{"room": "Kitchen", "model": "gcn", "seed": -3}"#,
            "`seed`",
        ),
    ] {
        std::fs::write(broken.join("config.json"), config).unwrap();
        let message = curves_from_run_dirs(std::slice::from_ref(&broken))
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("config.json") && message.contains(expected),
            "`{config}`: {message}"
        );
    }
    assert!(matches!(
        curves_from_run_dirs(&[]),
        Err(PlotError::NoCurves { .. })
    ));
}

#[test]
fn the_learning_curves_png_has_the_promised_size() {
    let root = scratch_dir("curves_png");
    let mut dirs = Vec::new();
    for room in ["kitchen", "living_room", "bedroom", "bathroom"] {
        for (model, final_sr) in [("a3c", 0.45), ("gcn", 0.7)] {
            for seed in ["1", "2", "3"] {
                dirs.push(make_run(
                    &root,
                    &["--room", room, "--model", model, "--seed", seed],
                    final_sr,
                ));
            }
        }
    }
    let groups = curves_from_run_dirs(&dirs).unwrap();
    assert_eq!(groups.len(), 8);
    let out = root.join("learning_curves.png");
    learning_curves_png(&groups, &out).unwrap();
    assert_eq!(png_size(&out), learning_curves_size(4, 2));

    let kitchen: Vec<CurveGroup> = groups
        .iter()
        .filter(|g| g.room == RoomType::Kitchen)
        .cloned()
        .collect();
    let one = root.join("kitchen_curves.png");
    learning_curves_png(&kitchen, &one).unwrap();
    assert_eq!(png_size(&one), learning_curves_size(1, 2));
    assert!(learning_curves_size(1, 2).0 < learning_curves_size(4, 2).0);
    assert!(learning_curves_size(1, 2).1 < learning_curves_size(4, 2).1);
    // The legend grows with the methods, outside the panels.
    assert!(learning_curves_size(4, 2).1 < learning_curves_size(4, 6).1);

    let doubled = [kitchen[0].clone(), kitchen[0].clone()];
    assert!(matches!(
        learning_curves_png(&doubled, &root.join("doubled.png")),
        Err(PlotError::DuplicateGroup { .. })
    ));
    let nowhere = root.join("no_such_dir").join("curves.png");
    let message = learning_curves_png(&kitchen, &nowhere)
        .unwrap_err()
        .to_string();
    assert!(message.contains("no_such_dir"), "{message}");
}

#[test]
fn the_plot_curves_command_writes_the_png_of_its_run_directories() {
    let root = scratch_dir("plot_command");
    let run_dirs = vec![
        make_run(
            &root,
            &["--room", "bathroom", "--model", "a3c", "--seed", "1"],
            0.4,
        ),
        make_run(
            &root,
            &["--room", "bathroom", "--model", "gcn", "--seed", "1"],
            0.6,
        ),
        make_run(
            &root,
            &["--room", "living_room", "--model", "gcn", "--seed", "4"],
            0.3,
        ),
    ];
    let out = root.join("curves.png");
    plot_curves(&PlotCurvesArgs {
        run_dirs,
        out: out.clone(),
    })
    .unwrap();
    assert_eq!(png_size(&out), learning_curves_size(2, 2));
}

// ---------------------------------------------------------------------------
// Episode traces and pictures
// ---------------------------------------------------------------------------

fn world_for(room: RoomType, index: u32, env: &EnvConfig) -> Arc<World> {
    let scene = generate_scene(room, index, DEFAULT_WORLD_SEED);
    Arc::new(World::compile(&scene, &env.world).unwrap())
}

/// The first present category with a start state, and that start state's pose.
fn task(world: &World) -> (Class, Cell, u8) {
    let target = *world
        .categories_present()
        .iter()
        .find(|c| !world.start_states(**c).is_empty())
        .unwrap();
    let pose = world.pose(world.start_states(target)[0] as usize);
    (target, pose.cell, pose.heading)
}

/// Asserts that `trace` is an episode of `world`'s transition graph from `start`.
fn check_trace(trace: &EpisodeTrace, world: &World, env: &EnvConfig, start: (Cell, u8)) {
    assert_eq!(trace.states[0], start);
    assert_eq!(trace.states.len(), trace.actions.len() + 1);
    assert_eq!(trace.record.actions as usize, trace.states.len() - 1);
    assert_eq!(trace.record.target, trace.target);
    let allowed = Action::action_set(env.with_stop);
    let state = |(cell, heading): (Cell, u8)| world.state_index(cell, heading).unwrap();
    for (step, (pair, action)) in trace.states.windows(2).zip(&trace.actions).enumerate() {
        assert!(allowed.contains(action), "step {step}: {action:?}");
        assert_eq!(
            world.successor(state(pair[0]), *action),
            state(pair[1]),
            "step {step}: {action:?} from {:?} does not lead to {:?}",
            pair[0],
            pair[1]
        );
    }
    let last = state(*trace.states.last().unwrap());
    let limit = env.step_limit_for(world.room());
    if trace.record.success {
        assert!(world.is_visible(last, trace.target));
    } else if !(env.with_stop && trace.actions.last() == Some(&Action::Stop)) {
        assert_eq!(trace.record.actions, limit);
    }
    assert!(trace.record.actions <= limit);
    let shortest = world
        .shortest_path_len(state(start), trace.target, env.with_stop)
        .unwrap();
    assert_eq!(trace.record.shortest, shortest);
}

#[test]
fn a_random_policy_trace_follows_legal_actions_and_renders() {
    let dir = scratch_dir("episodes");
    for (with_stop, room, index) in [
        (true, RoomType::Kitchen, 1),
        (false, RoomType::Bathroom, 3),
        (false, RoomType::LivingRoom, 26),
    ] {
        let env = EnvConfig {
            with_stop,
            ..EnvConfig::default()
        };
        let world = world_for(room, index, &env);
        let (target, cell, heading) = task(&world);
        let policy = Policy::<f32>::random(env.num_actions());
        let trace = trace_episode(
            &policy,
            &[],
            Arc::clone(&world),
            &env,
            target,
            cell,
            heading,
            11,
        )
        .unwrap();
        check_trace(&trace, &world, &env, (cell, heading));
        let again = trace_episode(
            &policy,
            &[],
            Arc::clone(&world),
            &env,
            target,
            cell,
            heading,
            11,
        )
        .unwrap();
        assert_eq!(again, trace, "same seed, same episode");

        let out = dir.join(format!("{}-{index}-stop{with_stop}.png", room.slug()));
        render_episode_png(&trace, &world, &out).unwrap();
        let picture = episode_picture(&trace, &world).unwrap();
        assert_eq!(png_size(&out), picture.image_size().unwrap());
        assert!(picture.title.contains(target.name()), "{}", picture.title);
        assert!(
            picture
                .title
                .contains(&format!("{} action", trace.record.actions)),
            "{}",
            picture.title
        );
        assert!(
            picture
                .title
                .contains(&format!("shortest {}", trace.record.shortest))
        );
    }
}

#[test]
fn a_gcn_policy_traces_reproducibly() {
    let env = EnvConfig::default();
    let model = runtime::setup::build_model(
        ModelKind::Gcn,
        ModelSizes::COMPACT,
        env.with_stop,
        &env.world,
        &runtime::setup::Knowledge::builtin(DEFAULT_WORLD_SEED),
    )
    .unwrap();
    let params = model.initial_params(5);
    let policy = Policy::network(model);
    let world = world_for(RoomType::Bedroom, 27, &env);
    let (target, cell, heading) = task(&world);
    let run = |seed| {
        trace_episode(
            &policy,
            &params,
            Arc::clone(&world),
            &env,
            target,
            cell,
            heading,
            seed,
        )
        .unwrap()
    };
    let trace = run(3);
    check_trace(&trace, &world, &env, (cell, heading));
    assert_eq!(run(3), trace);
    let out = scratch_dir("gcn_episode").join("bedroom-27-gcn.png");
    render_episode_png(&trace, &world, &out).unwrap();
    assert_eq!(
        png_size(&out),
        episode_picture(&trace, &world)
            .unwrap()
            .image_size()
            .unwrap()
    );
}

#[test]
fn bad_episodes_are_refused_with_the_reason() {
    let env = EnvConfig::default();
    let world = world_for(RoomType::Kitchen, 2, &env);
    let (target, cell, heading) = task(&world);
    let four_actions = Policy::<f32>::random(4);
    let err = trace_episode(
        &four_actions,
        &[],
        Arc::clone(&world),
        &env,
        target,
        cell,
        heading,
        1,
    )
    .unwrap_err();
    assert!(
        matches!(err, EpisodeError::ActionCount { policy: 4, env: 5 }),
        "{err}"
    );

    let policy = Policy::<f32>::random(5);
    let scene = world.scene();
    let outside = (0..scene.height)
        .flat_map(|y| (0..scene.width).map(move |x| Cell::new(x, y)))
        .find(|c| world.state_index(*c, 0).is_none())
        .unwrap();
    let message = trace_episode(
        &policy,
        &[],
        Arc::clone(&world),
        &env,
        target,
        outside,
        0,
        1,
    )
    .unwrap_err()
    .to_string();
    assert!(message.contains(&outside.to_string()), "{message}");

    let absent = Class::categories()
        .find(|c| !world.categories_present().contains(c))
        .unwrap();
    let err = trace_episode(
        &policy,
        &[],
        Arc::clone(&world),
        &env,
        absent,
        cell,
        heading,
        1,
    )
    .unwrap_err();
    assert!(err.to_string().contains(absent.name()), "{err}");

    let trace = trace_episode(
        &policy,
        &[],
        Arc::clone(&world),
        &env,
        target,
        cell,
        heading,
        1,
    )
    .unwrap();
    let other = world_for(RoomType::Kitchen, 3, &env);
    let out = scratch_dir("mismatch").join("x.png");
    let err = render_episode_png(&trace, &other, &out).unwrap_err();
    assert!(matches!(err, EpisodeError::WorldMismatch { .. }), "{err}");
    assert!(!out.exists());
}
