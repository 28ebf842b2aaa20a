//! Weights files (`learner export-weights`, `learner eval --weights`, docs/WEIGHTS.md):
//! a checkpoint exported as safetensors evaluates to exactly the records the
//! checkpoint does, with its run directory's config or with the config stored in the
//! file alone; bad input is an error naming the problem; and every shipped file
//! (`results/*/weights/*.safetensors`) reproduces its run's committed eval.json.

use learner::eval::command::{Selection, SelectionCandidate, eval_command};
use learner::eval::{EvalArgs, EvalReport, EvalSetting, ProtocolArgs};
use learner::train::flags::{Preset, TrainArgs, new_or_resumed};
use learner::train::serial::train_serial;
use learner::weights::{CheckpointChoice, ExportWeightsArgs, WeightsFile, export_weights};
use learning::loss::ReturnMode;
use learning::model::ModelKind;
use sim::RoomType;
use sim::graph::GraphVariant;
use std::path::{Path, PathBuf};

const TRAINER: &str = "learner train --serial";
/// 4 environments x T = 10: 40 frames per update, 10 updates.
const FRAMES: u64 = 400;

fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-{name}-"))
        .tempdir()
        .unwrap()
}

/// A headline-like run, tiny: the positive control's kitchen with Stop.
fn train_args(run_dir: &Path, model: ModelKind) -> TrainArgs {
    TrainArgs {
        room: RoomType::Kitchen,
        model,
        preset: Preset::Compact,
        frames: FRAMES,
        envs: 4,
        rollout: 10,
        stop: true,
        seed: 2,
        world_seed: sim::generator::DEFAULT_WORLD_SEED,
        world: sim::world::WorldVersion::AnchorSpread,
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

/// A few episodes of the headline setting and of one from any start.
fn eval_args(run_dir: Option<&Path>, out: PathBuf) -> EvalArgs {
    EvalArgs {
        run_dir: run_dir.map(Path::to_path_buf),
        checkpoint: None,
        weights: None,
        expect_records: None,
        latest: false,
        validation: false,
        setting: vec![EvalSetting::PAPER[3], EvalSetting::reported()[4]],
        out: Some(out),
        with_random: false,
        protocol: ProtocolArgs {
            episodes: 3,
            eval_seed: 2019,
            action_seed: 1,
            batch: 8,
            scenes: None,
        },
    }
}

/// The report without the command and build that made it.
fn without_provenance(mut report: EvalReport) -> EvalReport {
    report.provenance = None;
    report
}

fn error_text(error: anyhow::Error) -> String {
    format!("{error:#}")
}

#[test]
fn exported_weights_evaluate_to_the_records_of_their_checkpoint() {
    let tmp = temp_dir("weights");
    let run_dir = tmp.path().join("kitchen-tc-gcn-self-stop-s2");
    let (cfg, lock) =
        new_or_resumed(&train_args(&run_dir, ModelKind::TcGcnSelf), None, TRAINER).unwrap();
    train_serial(&cfg, false, None).unwrap();
    drop(lock);
    let snapshot = std::fs::read_dir(run_dir.join("snapshots"))
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .min()
        .unwrap();

    // Model selection chose the first snapshot, recorded where the run no longer is:
    // `selected` finds it in the run directory under the same name.
    let recorded = Path::new("/moved/away/kitchen-tc-gcn-self-stop-s2/snapshots")
        .join(snapshot.file_name().unwrap());
    let selection = Selection {
        setting: "validation-known".into(),
        episodes: 3,
        eval_seed: 2019,
        candidates: vec![SelectionCandidate {
            checkpoint: recorded,
            frames: 40,
            updates: 1,
            success_rate: 0.0,
            spl: 0.0,
        }],
        chosen: 0,
    };
    std::fs::write(
        run_dir.join("selection.json"),
        serde_json::to_string(&selection).unwrap(),
    )
    .unwrap();
    let weights = tmp.path().join("kitchen-tc-gcn-self-stop-s2.safetensors");
    let exported = export_weights(&ExportWeightsArgs {
        run_dir: run_dir.clone(),
        checkpoint: CheckpointChoice::Selected,
        out: weights.clone(),
    })
    .unwrap();
    assert_eq!(exported.checkpoint, snapshot);
    let metadata = &exported.metadata;
    assert!(metadata.selected);
    assert_eq!(metadata.run, "kitchen-tc-gcn-self-stop-s2");
    assert_eq!(metadata.method, "TC-GCN-self");
    assert_eq!(metadata.world, "anchor-spread");
    assert_eq!(
        metadata.checkpoint,
        format!(
            "snapshots/{}",
            snapshot.file_name().unwrap().to_string_lossy()
        )
    );

    // The checkpoint, the weights with the run's config, and the weights alone: the
    // same report, record for record, but for the provenance of the report.
    let checkpoint_report = tmp.path().join("checkpoint.json");
    let by_checkpoint = eval_command(&EvalArgs {
        checkpoint: Some(snapshot.clone()),
        ..eval_args(Some(&run_dir), checkpoint_report.clone())
    })
    .unwrap();
    assert_eq!(by_checkpoint.frames_trained, Some(metadata.frames));
    assert!(by_checkpoint.settings.iter().all(|s| s.episodes > 0));
    let with_run = eval_command(&EvalArgs {
        weights: Some(weights.clone()),
        expect_records: Some(checkpoint_report.clone()),
        ..eval_args(Some(&run_dir), tmp.path().join("with-run.json"))
    })
    .unwrap();
    let alone = eval_command(&EvalArgs {
        weights: Some(weights.clone()),
        expect_records: Some(checkpoint_report.clone()),
        ..eval_args(None, tmp.path().join("alone.json"))
    })
    .unwrap();
    assert_eq!(
        without_provenance(with_run),
        without_provenance(by_checkpoint.clone())
    );
    assert_eq!(without_provenance(alone), without_provenance(by_checkpoint));

    // The last checkpoint's weights are not the selected ones: --expect-records says
    // they do not reproduce the snapshot's report.
    let latest = tmp.path().join("latest.safetensors");
    let exported = export_weights(&ExportWeightsArgs {
        run_dir: run_dir.clone(),
        checkpoint: CheckpointChoice::Latest,
        out: latest.clone(),
    })
    .unwrap();
    assert!(!exported.metadata.selected);
    assert_eq!(exported.metadata.frames, FRAMES);
    let error = eval_command(&EvalArgs {
        weights: Some(latest),
        expect_records: Some(checkpoint_report.clone()),
        ..eval_args(None, tmp.path().join("latest.json"))
    })
    .unwrap_err();
    assert!(
        error_text(error).contains("does not reproduce"),
        "a different checkpoint is caught"
    );

    // Bad input: errors that say what is wrong.
    let bad = |weights: &Path, run_dir: Option<&Path>| {
        error_text(
            eval_command(&EvalArgs {
                weights: Some(weights.to_path_buf()),
                ..eval_args(run_dir, tmp.path().join("bad.json"))
            })
            .unwrap_err(),
        )
    };
    let missing = bad(&tmp.path().join("absent.safetensors"), None);
    assert!(missing.contains("absent.safetensors") && missing.contains("read failed"));
    let bytes = std::fs::read(&weights).unwrap();
    let truncated = tmp.path().join("truncated.safetensors");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    assert!(bad(&truncated, None).contains("not a valid safetensors file"));
    // Another model's run directory: its config builds other tensors.
    let other = tmp.path().join("kitchen-a3c-scores-stop-s2");
    let (other_cfg, _other_lock) =
        new_or_resumed(&train_args(&other, ModelKind::A3cScores), None, TRAINER).unwrap();
    runtime::run_dir::RunDir::new(&other)
        .create_with_config(&other_cfg)
        .unwrap();
    let wrong_model = bad(&weights, Some(&other));
    assert!(
        wrong_model.contains("not a parameter of the a3c-scores model")
            || wrong_model.contains("which the a3c-scores model needs"),
        "{wrong_model}"
    );
    // Export errors: no selection yet; a selected checkpoint that is not on disk.
    let export = |run_dir: &Path, checkpoint| {
        error_text(
            export_weights(&ExportWeightsArgs {
                run_dir: run_dir.to_path_buf(),
                checkpoint,
                out: tmp.path().join("never.safetensors"),
            })
            .unwrap_err(),
        )
    };
    assert!(export(&other, CheckpointChoice::Selected).contains("selection.json"));
    assert!(export(&other, CheckpointChoice::Latest).contains("no checkpoint"));
    let gone = Selection {
        candidates: vec![SelectionCandidate {
            checkpoint: run_dir.join("snapshots/snapshot-99999999.ckpt"),
            ..selection.candidates[0].clone()
        }],
        ..selection
    };
    std::fs::write(
        run_dir.join("selection.json"),
        serde_json::to_string(&gone).unwrap(),
    )
    .unwrap();
    assert!(export(&run_dir, CheckpointChoice::Selected).contains("not on disk"));
    assert!(!tmp.path().join("never.safetensors").exists());
}

/// The committed results' weights files, with the run directory each belongs to.
fn shipped_weights() -> Vec<(PathBuf, PathBuf)> {
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../results");
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(&results) else {
        return found;
    };
    for entry in entries.flatten() {
        let Ok(files) = std::fs::read_dir(entry.path().join("weights")) else {
            continue;
        };
        for file in files.flatten() {
            let path = file.path();
            if path.extension().is_some_and(|e| e == "safetensors") {
                let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
                found.push((path.clone(), entry.path().join("runs").join(stem)));
            }
        }
    }
    found.sort();
    found
}

/// Every shipped weights file, re-evaluated on the headline setting (unseen scenes,
/// novel targets, from the training starts: all 1,250 episodes, as committed) with its
/// run's committed config.json, reproduces the records of the run's committed
/// eval.json exactly. One file per method keeps the test to seconds per method;
/// `PRIORNAV_ALL_WEIGHTS=1` re-checks every file. Passes, saying so, while no weights
/// are shipped (docs/WEIGHTS.md says which are missing and why).
#[test]
fn shipped_weights_reproduce_their_committed_records() {
    let shipped = shipped_weights();
    if shipped.is_empty() {
        eprintln!("no shipped weights under results/*/weights/: nothing to re-check");
        return;
    }
    let all = std::env::var_os("PRIORNAV_ALL_WEIGHTS").is_some();
    let tmp = temp_dir("shipped-weights");
    let mut methods_seen = Vec::new();
    for (weights, run_dir) in shipped {
        let method = WeightsFile::read(&weights)
            .unwrap()
            .metadata()
            .method
            .clone();
        if !all && methods_seen.contains(&method) {
            continue;
        }
        methods_seen.push(method);
        let committed = run_dir.join("eval.json");
        assert!(
            committed.is_file(),
            "{} has no run directory with an eval.json at {}",
            weights.display(),
            run_dir.display()
        );
        let args = EvalArgs {
            weights: Some(weights.clone()),
            expect_records: Some(committed),
            setting: vec![EvalSetting::PAPER[3]],
            protocol: ProtocolArgs {
                episodes: learner::eval::DEFAULT_EPISODES,
                eval_seed: learner::eval::DEFAULT_EVAL_SEED,
                action_seed: 1,
                batch: learner::eval::DEFAULT_BATCH,
                scenes: None,
            },
            ..eval_args(Some(&run_dir), tmp.path().join("shipped.json"))
        };
        if let Err(error) = eval_command(&args) {
            panic!("{}: {}", weights.display(), error_text(error));
        }
    }
}
