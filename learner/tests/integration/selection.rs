//! A serial run's life on disk: selection snapshots after each tenth of the budget, a
//! SIGINT-style stop that leaves a checkpoint, a resume that continues the counters
//! and the curve, and model selection that evaluates every snapshot on validation and
//! picks the best success rate.

use learner::eval::command::{Selection, eval_command};
use learner::eval::{EvalArgs, ProtocolArgs};
use learner::train::flags::{Preset, TrainArgs};
use learner::train::serial::train_serial;
use learning::loss::ReturnMode;
use learning::model::ModelKind;
use runtime::transport::ShutdownFlag;
use sim::RoomType;
use sim::graph::GraphVariant;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The trainer named in the run directory's lock, as `learner train --serial` names it.
const TRAINER: &str = "learner train --serial";
/// 4 environments x T = 10: 40 frames per update.
const FRAMES_PER_UPDATE: u64 = 40;
const FRAMES: u64 = 200 * 1000;

/// A fresh directory, removed when the guard drops, even when the test fails.
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-{name}-"))
        .tempdir()
        .unwrap()
}

fn train_args(run_dir: &Path) -> TrainArgs {
    TrainArgs {
        room: RoomType::Bathroom,
        model: ModelKind::A3c,
        preset: Preset::Compact,
        frames: FRAMES,
        envs: 4,
        rollout: 10,
        stop: false,
        seed: 3,
        world_seed: sim::generator::DEFAULT_WORLD_SEED,
        world: sim::world::WorldVersion::V2,
        world_file: None,
        lr: 7e-4,
        start_curriculum_frames: 0,
        returns: ReturnMode::VTrace,
        hyperparameters: Default::default(),
        graph: GraphVariant::Mined,
        graph_file: None,
        word_vectors: None,
        scenes: None,
        run_dir: Some(run_dir.to_path_buf()),
        log_every: 0.0,
        learner_threads: 1,
        config: None,
        given: Default::default(),
    }
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|entries| entries.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    found.sort();
    found
}

/// What makes two evaluations' episodes the same: each episode's scene and start
/// distance, in order.
fn episodes(setting: &learner::eval::SettingResult) -> Vec<(u32, u32)> {
    setting
        .records
        .iter()
        .map(|e| (e.scene_index, e.shortest))
        .collect()
}

fn metrics_frames(run_dir: &Path) -> Vec<u64> {
    std::fs::read_to_string(run_dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|line| line.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_serial_run_snapshots_stops_resumes_and_selects_on_validation() {
    let tmp = temp_dir("selection");
    let run_dir = tmp.path().join("run");
    let (cfg, lock) =
        learner::train::flags::new_or_resumed(&train_args(&run_dir), None, TRAINER).unwrap();

    // First sitting: stopped (as by SIGINT) once the first snapshot exists.
    let shutdown = ShutdownFlag::install().unwrap();
    let snapshots = run_dir.join("snapshots");
    let watcher = {
        let flag = shutdown.as_atomic();
        let snapshots = snapshots.clone();
        std::thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(120);
            while files(&snapshots).is_empty() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(1));
            }
            flag.store(true, std::sync::atomic::Ordering::SeqCst);
        })
    };
    let first = train_serial(&cfg, false, Some(&shutdown)).unwrap();
    watcher.join().unwrap();
    assert!(first.interrupted, "the run was meant to stop early");
    assert!(first.frames < FRAMES, "stopped at {} frames", first.frames);
    assert!(first.checkpoint.is_file());
    // The first sitting's process is over: its lock goes with it.
    drop(lock);

    // A new run in the same directory is refused; resuming continues it.
    let refused =
        learner::train::flags::new_or_resumed(&train_args(&run_dir), None, TRAINER).unwrap_err();
    assert!(format!("{refused:#}").contains("--resume"), "{refused:#}");
    let (resumed_cfg, _lock) =
        learner::train::flags::new_or_resumed(&train_args(&run_dir), Some(&run_dir), TRAINER)
            .unwrap();
    let second = train_serial(&resumed_cfg, false, None).unwrap();
    assert!(!second.interrupted);
    assert_eq!(
        second.updates,
        FRAMES / FRAMES_PER_UPDATE,
        "counters continue"
    );
    assert_eq!(second.frames, FRAMES);
    let frames = metrics_frames(&run_dir);
    assert!(
        frames.windows(2).all(|w| w[0] < w[1]),
        "the curve is monotone in frames across the resume: {frames:?}"
    );
    assert_eq!(frames.last(), Some(&FRAMES));

    // One snapshot per tenth of the budget, the last at the end.
    let snapshot_files = files(&snapshots);
    assert_eq!(snapshot_files.len(), 10, "{snapshot_files:?}");

    // Model selection: every candidate on validation, the best SPL chosen.
    let args = EvalArgs {
        run_dir: Some(run_dir.clone()),
        checkpoint: None,
        weights: None,
        expect_records: None,
        latest: false,
        validation: false,
        setting: Vec::new(),
        out: None,
        with_random: true,
        protocol: ProtocolArgs {
            episodes: 5,
            eval_seed: 5,
            action_seed: 1,
            batch: 8,
            scenes: None,
        },
    };
    let report = eval_command(&args).unwrap();
    let selection: Selection =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("selection.json")).unwrap())
            .unwrap();
    assert!(
        selection.candidates.len() >= 10,
        "snapshots and kept checkpoints are all candidates"
    );
    let chosen = &selection.candidates[selection.chosen];
    let best = selection
        .candidates
        .iter()
        .map(|c| c.spl)
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(chosen.spl, best);
    assert_eq!(report.frames_trained, Some(chosen.frames));
    // The paper's four settings from the training starts and from any start.
    assert_eq!(report.settings.len(), 8);
    // Five episodes in each evaluated scene that holds a target of the split (some
    // bathrooms hold neither novel category); all five seen ones hold known targets.
    assert!(
        report
            .settings
            .iter()
            .all(|s| s.episodes > 0 && s.episodes % 5 == 0 && s.episodes <= 25)
    );
    assert_eq!(report.settings[0].episodes, 25);
    assert!(run_dir.join("eval.json").is_file());
    // Selection read known objects only: unless it chose the last checkpoint, the last
    // one is evaluated on unseen scenes with novel objects, on the selected report's
    // episodes, and it is what `--latest --setting unseen-novel` measures.
    let last_path = run_dir.join("eval-last.json");
    let last_candidate = selection.candidates.last().unwrap();
    let unseen_novel = learner::eval::command::LAST_CHECKPOINT_SETTING;
    let selected_novel = report.setting(unseen_novel).unwrap();
    let latest = eval_command(&EvalArgs {
        latest: true,
        with_random: false,
        setting: vec![unseen_novel],
        out: Some(tmp.path().join("latest.json")),
        ..args.clone()
    })
    .unwrap();
    assert_eq!(latest.settings.len(), 1);
    assert_eq!(latest.frames_trained, Some(last_candidate.frames));
    if selection.chosen + 1 == selection.candidates.len() {
        assert!(!last_path.exists(), "the selected report is the last one");
    } else {
        let last = learner::eval::EvalReport::load(&last_path).unwrap();
        assert_eq!(last.frames_trained, Some(last_candidate.frames));
        assert_eq!(last.settings, latest.settings);
        assert_eq!(episodes(&last.settings[0]), episodes(selected_novel));
    }
    // The random policy on the same episodes, saved and shown beside the model.
    let random = learner::eval::EvalReport::load(&run_dir.join("eval-random.json")).unwrap();
    assert_eq!(random.method, "Random");
    assert_eq!(random.settings.len(), report.settings.len());
    for (r, m) in random.settings.iter().zip(&report.settings) {
        assert_eq!(r.setting, m.setting);
        assert_eq!(episodes(r), episodes(m), "same episodes in {}", r.setting);
    }
    let markdown = std::fs::read_to_string(run_dir.join("eval.md")).unwrap();
    assert!(
        markdown.contains("| Random |") && markdown.contains("| A3C |"),
        "{markdown}"
    );
}
