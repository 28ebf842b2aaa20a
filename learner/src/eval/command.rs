//! `learner eval`: loads a trained run (its `config.json` and a checkpoint), rebuilds
//! the exact model it trained, and runs the evaluation protocol on it. The glue
//! between the run directory (files) and [`crate::eval`] (the protocol).
//!
//! Model selection *(paper §5: "we select the models which perform best on the
//! validation set")*: by default every selection snapshot and kept checkpoint of the
//! run is evaluated on the validation scenes with known objects, the one with the best
//! SPL (success rate breaking ties) is evaluated on the reported settings, and the
//! candidates' validation figures are written to `<run_dir>/selection.json`.
//! Selection reads known objects only, so when it picks an earlier checkpoint than the
//! last, the last one is evaluated on unseen scenes with novel objects too and written
//! beside the report (`eval-last.json`): the figure selection could not have favoured.
//!
//! A weights file (`learner eval --weights FILE`, [`crate::weights`]) is one
//! checkpoint's parameters: it is evaluated as that checkpoint would be, with the run
//! directory's config.json when `--run-dir` is given, else with the config stored in
//! the file, and `--expect-records` checks that it reproduces an earlier report.

use crate::eval::{self, EvalArgs, EvalReport, EvalSetting, ReportIdentity, SettingResult};
use anyhow::{Context, Result, bail};
use learning::checkpoint::Checkpoint;
use learning::model::{ModelKind, Policy};
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use runtime::run_lock::RunLock;
use runtime::setup;
use serde::{Deserialize, Serialize};
use sim::graph::GraphVariant;
use sim::scene_library::SceneSource;
use std::path::{Path, PathBuf};

/// A trained policy and its weights, loaded from a run directory.
#[derive(Debug)]
pub struct LoadedRun {
    pub config: runtime::run_config::RunConfig,
    pub policy: Policy<f32>,
    pub params: Vec<f32>,
    pub frames_trained: u64,
    pub checkpoint: PathBuf,
}

/// A run's config, the model it trained, and one of its checkpoints.
pub struct RunCheckpoint {
    pub config: RunConfig,
    pub model: learning::model::Model<f32>,
    pub path: PathBuf,
    pub checkpoint: Checkpoint,
}

/// Reads `run_dir`'s config, rebuilds its model, and reads the given checkpoint or the
/// run's newest readable one (reporting any newer checkpoint that had to be skipped).
pub fn read_run_checkpoint(run_dir: &Path, checkpoint: Option<&Path>) -> Result<RunCheckpoint> {
    let config = RunDir::new(run_dir).read_config()?;
    let model = setup::model_for_run(&config)?;
    let layout_hash = model.layout().layout_hash();
    let (path, checkpoint) = match checkpoint {
        Some(path) => (path.to_path_buf(), Checkpoint::read(path, layout_hash)?),
        None => match RunDir::new(run_dir).newest_valid_checkpoint(layout_hash)? {
            Some((path, ckpt, skipped)) => {
                for skip in skipped {
                    eprintln!("warning: skipping unreadable checkpoint: {}", skip.error);
                }
                (path, ckpt)
            }
            None => bail!("{} has no checkpoint yet", run_dir.display()),
        },
    };
    Ok(RunCheckpoint {
        config,
        model,
        path,
        checkpoint,
    })
}

/// Loads `run_dir`'s config and the given checkpoint, or its newest readable one.
pub fn load_run(run_dir: &Path, checkpoint: Option<&Path>) -> Result<LoadedRun> {
    let run = read_run_checkpoint(run_dir, checkpoint)?;
    Ok(LoadedRun {
        frames_trained: run.checkpoint.counters.frames,
        params: run.checkpoint.params,
        policy: Policy::Network(Box::new(run.model)),
        config: run.config,
        checkpoint: run.path,
    })
}

/// Loads a weights file: the model from `run_dir`'s config.json when given (checked
/// against the file's tensors; a config that differs from the one stored in the file
/// in more than its provenance is reported), else from the config stored in the file.
pub fn load_weights(weights: &Path, run_dir: Option<&Path>) -> Result<LoadedRun> {
    let file = crate::weights::WeightsFile::read(weights)?;
    let stored = &file.metadata().config;
    let config = match run_dir {
        Some(dir) => {
            let config = RunDir::new(dir).read_config()?;
            let differences = config_differences(&config, stored);
            if !differences.is_empty() {
                eprintln!(
                    "warning: {} differs from the config {} was exported with in {}; evaluating with the run directory's",
                    RunDir::new(dir).config_path().display(),
                    weights.display(),
                    differences.join(", ")
                );
            }
            config
        }
        None => stored.clone(),
    };
    let model = setup::model_for_run(&config)
        .with_context(|| format!("building the model of {}", weights.display()))?;
    let params = file.params(model.layout(), config.model.slug())?;
    Ok(LoadedRun {
        frames_trained: file.metadata().frames,
        params,
        policy: Policy::Network(Box::new(model)),
        config,
        checkpoint: weights.to_path_buf(),
    })
}

/// The top-level keys in which two run configs differ, their provenance and the run
/// directory's path (where it trained) aside.
fn config_differences(a: &RunConfig, b: &RunConfig) -> Vec<String> {
    let object = |config: &RunConfig| match serde_json::to_value(config) {
        Ok(serde_json::Value::Object(mut map)) => {
            map.remove("provenance");
            map.remove("run_dir");
            map
        }
        _ => serde_json::Map::new(),
    };
    let (a, b) = (object(a), object(b));
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|key| a.get(*key) != b.get(*key))
        .cloned()
        .collect()
}

/// Checks that `report` reproduces `expected`: the same room, method, seed, Stop,
/// frames trained and seeds, and for each of `report`'s settings the same episode
/// records, in order, and the same start poses where both reports record them.
/// Returns the number of episodes compared; the error says what differs (the first
/// differing record or start pose of each setting, and how many differ).
pub fn compare_records(report: &EvalReport, expected: &EvalReport) -> Result<usize, String> {
    let mut problems = Vec::new();
    let identity = |r: &EvalReport| {
        format!(
            "{} {} seed {:?}, stop {}, {:?} frames, eval seed {}, action seed {}, world seed {}",
            r.method,
            r.room.slug(),
            r.seed,
            r.with_stop,
            r.frames_trained,
            r.eval_seed,
            r.action_seed,
            r.world_seed
        )
    };
    if identity(report) != identity(expected) {
        problems.push(format!(
            "evaluated {}, expected {}",
            identity(report),
            identity(expected)
        ));
    }
    let mut compared = 0;
    for result in &report.settings {
        let Some(other) = expected.setting(result.setting) else {
            problems.push(format!("{}: not in the expected report", result.setting));
            continue;
        };
        if result.records.len() != other.records.len() {
            problems.push(format!(
                "{}: {} episodes, expected {}",
                result.setting,
                result.records.len(),
                other.records.len()
            ));
            continue;
        }
        let differing: Vec<usize> = (0..result.records.len())
            .filter(|&i| result.records[i] != other.records[i])
            .collect();
        if let Some(&first) = differing.first() {
            problems.push(format!(
                "{}: {} of {} records differ, the first at episode {first}: {:?}, expected {:?}",
                result.setting,
                differing.len(),
                result.records.len(),
                result.records[first],
                other.records[first]
            ));
        }
        // Start poses where both reports have them (eval.json written before they
        // were recorded has none).
        if let (Some(starts), Some(expected_starts)) = (&result.starts, &other.starts) {
            let differing = starts
                .iter()
                .zip(expected_starts)
                .filter(|(a, b)| a != b)
                .count();
            let first = starts.iter().zip(expected_starts).position(|(a, b)| a != b);
            if let Some(first) = first {
                problems.push(format!(
                    "{}: {differing} of {} start poses differ, the first at episode {first}: \
                     {}, expected {}",
                    result.setting,
                    starts.len(),
                    starts[first],
                    expected_starts[first]
                ));
            }
        }
        compared += result.records.len();
    }
    if problems.is_empty() {
        Ok(compared)
    } else {
        Err(problems.join("; "))
    }
}

/// One checkpoint model selection considered, and how it did on validation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelectionCandidate {
    pub checkpoint: PathBuf,
    pub frames: u64,
    pub updates: u64,
    /// Validation success rate and SPL, in [0, 1].
    pub success_rate: f64,
    pub spl: f64,
}

/// What model selection saw and chose: `<run_dir>/selection.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// The validation setting, episodes per candidate and the episode-list seed.
    pub setting: String,
    pub episodes: usize,
    pub eval_seed: u64,
    pub candidates: Vec<SelectionCandidate>,
    /// Index into `candidates` of the chosen checkpoint.
    pub chosen: usize,
}

/// The run's selection candidates: its snapshots and kept checkpoints, oldest first,
/// one per update count.
fn selection_candidates(run_dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let run_dir = RunDir::new(run_dir);
    let mut all = run_dir.list_snapshots()?;
    for (updates, path) in run_dir.list_checkpoints()? {
        if !all.iter().any(|(u, _)| *u == updates) {
            all.push((updates, path));
        }
    }
    all.sort();
    Ok(all)
}

/// Model selection: evaluates every candidate checkpoint of `run_dir` on the
/// validation setting and loads the best (see [`eval::best_on_validation`]).
/// Unreadable candidates are reported and skipped. Writes `selection.json`.
pub fn select_on_validation(run_dir: &Path, args: &EvalArgs) -> Result<(LoadedRun, Selection)> {
    let config = RunDir::new(run_dir).read_config()?;
    let model = setup::model_for_run(&config)?;
    let layout_hash = model.layout().layout_hash();
    let policy = Policy::Network(Box::new(model));
    let env_config = setup::env_config(config.with_stop, &config.world);
    let protocol = run_protocol(args, &config)?;
    let setting = EvalSetting::validation();

    let mut scored: Vec<(SelectionCandidate, SettingResult)> = Vec::new();
    for (updates, path) in selection_candidates(run_dir)? {
        let checkpoint = match Checkpoint::read(&path, layout_hash) {
            Ok(checkpoint) => checkpoint,
            Err(error) => {
                eprintln!("warning: skipping unreadable checkpoint: {error}");
                continue;
            }
        };
        let report = eval::evaluate_policy_settings(
            &policy,
            &checkpoint.params,
            config.room,
            &[setting],
            &env_config,
            &protocol,
            ReportIdentity::random(),
        )
        .with_context(|| format!("validating {}", path.display()))?;
        let result = report.settings.into_iter().next().context("no result")?;
        println!(
            "validation {:>9} frames: SR {:5.1}% SPL {:5.1}%  ({})",
            checkpoint.counters.frames,
            100.0 * result.success_rate,
            100.0 * result.spl,
            path.display()
        );
        let candidate = SelectionCandidate {
            checkpoint: path,
            frames: checkpoint.counters.frames,
            updates,
            success_rate: result.success_rate,
            spl: result.spl,
        };
        scored.push((candidate, result));
    }
    let Some(best) = eval::best_on_validation(&scored) else {
        bail!(
            "{} has no readable checkpoint to select from",
            run_dir.display()
        );
    };
    let chosen = scored
        .iter()
        .position(|(c, _)| c.checkpoint == best.checkpoint)
        .unwrap_or(0);
    let selection = Selection {
        setting: setting.slug(),
        episodes: protocol.episodes,
        eval_seed: protocol.eval_seed,
        candidates: scored.into_iter().map(|(c, _)| c).collect(),
        chosen,
    };
    let path = RunDir::new(run_dir).selection_path();
    std::fs::write(&path, serde_json::to_string_pretty(&selection)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    let chosen = &selection.candidates[selection.chosen];
    println!(
        "selected {} ({} frames, validation SPL {:.1}%, SR {:.1}%)",
        chosen.checkpoint.display(),
        chosen.frames,
        100.0 * chosen.spl,
        100.0 * chosen.success_rate
    );
    let run = load_run(run_dir, Some(&chosen.checkpoint))?;
    Ok((run, selection))
}

/// The setting whose figures at the last checkpoint are reported beside the selected
/// one's: unseen scenes with novel objects, from the training starts.
pub const LAST_CHECKPOINT_SETTING: EvalSetting = EvalSetting::PAPER[3];

/// Where the last checkpoint's report goes: the run directory's `eval-last.json`
/// ([`RunDir::last_checkpoint_report_path`]), or with `--out FILE.json` beside that
/// report, `FILE-last.json`.
pub fn last_checkpoint_report_path(args: &EvalArgs) -> PathBuf {
    match &args.out {
        Some(report_path) => {
            let stem = report_path
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy();
            report_path.with_file_name(format!("{stem}-last.json"))
        }
        None => RunDir::new(args.run_dir.as_deref().unwrap_or(Path::new(".")))
            .last_checkpoint_report_path(),
    }
}

/// After model selection: evaluates the last candidate (the weights training ended
/// with) on [`LAST_CHECKPOINT_SETTING`] and saves it at `out`, unless selection chose
/// that very checkpoint, in which case the selected report already holds its figures
/// and a stale file from an earlier evaluation is removed. The same episodes as the
/// selected checkpoint's, so the two compare pairwise.
fn evaluate_last_checkpoint(
    run_dir: &Path,
    selection: &Selection,
    args: &EvalArgs,
    out: &Path,
) -> Result<()> {
    let last = selection.candidates.len().saturating_sub(1);
    if selection.chosen == last {
        match std::fs::remove_file(out) {
            Ok(()) => {}
            Err(error) if error.kind() == std::io::ErrorKind::NotFound => {}
            Err(error) => {
                return Err(error).with_context(|| format!("cannot remove {}", out.display()));
            }
        }
        return Ok(());
    }
    let candidate = &selection.candidates[last];
    let run = load_run(run_dir, Some(&candidate.checkpoint))?;
    let report = evaluate_run(&run, args, &[LAST_CHECKPOINT_SETTING])?;
    report.save(out)?;
    if let Some(result) = report.settings.first() {
        println!(
            "last checkpoint ({} frames, {}): {LAST_CHECKPOINT_SETTING} SR {:.1}% SPL {:.1}%  ({})",
            run.frames_trained,
            run.checkpoint.display(),
            100.0 * result.success_rate,
            100.0 * result.spl,
            out.display()
        );
    }
    Ok(())
}

/// The checkpoint model selection chose for `run_dir` (its `selection.json`), if it
/// has been run and the file is readable.
pub fn selected_checkpoint(run_dir: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(RunDir::new(run_dir).selection_path()).ok()?;
    let selection: Selection = serde_json::from_str(&text).ok()?;
    let chosen = selection.candidates.get(selection.chosen)?;
    Some(chosen.checkpoint.clone())
}

/// The table name of a trained run: `A3C`, `GCN`, or for a graph ablation
/// `GCN <variant>` (e.g. `GCN drop-edges:0.2`).
pub fn run_method_name(kind: ModelKind, graph: &GraphVariant) -> String {
    match graph {
        GraphVariant::Mined => kind.label().to_string(),
        _ if !kind.uses_graph() => kind.label().to_string(),
        variant => format!("{} {variant}", kind.label()),
    }
}

/// The no-prior controls the reports compare with: every target-conditioned graph
/// kind on the identity graph (`TC-GCN identity`), with the kind it controls.
pub fn identity_controls() -> impl Iterator<Item = (ModelKind, String)> {
    ModelKind::ALL
        .into_iter()
        .filter(|kind| kind.target_graph().is_some())
        .map(|kind| (kind, run_method_name(kind, &GraphVariant::Identity)))
}

/// The table name of a run from its config: [`run_method_name`], with the graph
/// file's name in parentheses when a GCN was trained on the user's graph
/// (`GCN (vg.json)`, `GCN drop-edges:0.4 (vg.json)`), so it gets rows of its own.
pub fn config_method_name(cfg: &runtime::run_config::RunConfig) -> String {
    let name = run_method_name(cfg.model, &cfg.graph);
    match &cfg.graph_file {
        Some(file) if cfg.model.uses_graph() => {
            let file_name = file.path.file_name().unwrap_or(file.path.as_os_str());
            format!("{name} ({})", file_name.to_string_lossy())
        }
        _ => name,
    }
}

/// The protocol `args` describes for the run `config`: in the run's own scenes (its
/// scene directory, re-checked, or the built-in ones) unless `--scenes` names others.
fn run_protocol(args: &EvalArgs, config: &RunConfig) -> Result<eval::EvalProtocol> {
    let run_scenes = match setup::scene_source(config)? {
        SceneSource::Files(library) => Some(library),
        SceneSource::Generated { .. } => None,
    };
    Ok(args
        .protocol
        .protocol(config.world_seed, run_scenes, &config.world)?)
}

/// Evaluates a loaded run's checkpoint on `settings` of the protocol `args` describes.
fn evaluate_run(run: &LoadedRun, args: &EvalArgs, settings: &[EvalSetting]) -> Result<EvalReport> {
    let env_config = setup::env_config(run.config.with_stop, &run.config.world);
    let protocol = run_protocol(args, &run.config)?;
    let identity = ReportIdentity {
        method: config_method_name(&run.config),
        seed: Some(run.config.seed),
        frames_trained: Some(run.frames_trained),
    };
    eval::evaluate_policy_settings(
        &run.policy,
        &run.params,
        run.config.room,
        settings,
        &env_config,
        &protocol,
        identity,
    )
    .with_context(|| format!("evaluating {}", run.checkpoint.display()))
}

/// `learner eval`: [`eval_command`] with the run directory locked while it writes
/// there (selection.json, eval.json, eval-last.json), so it never interleaves with a
/// trainer or another evaluation of the run. An evaluation of a given checkpoint whose
/// report goes outside the run directory writes nothing there and takes no lock: it
/// may run while the run trains.
pub fn eval_command_locked(args: &EvalArgs) -> Result<EvalReport> {
    let _lock = match &args.run_dir {
        Some(run_dir) if args.selects() || in_directory(&args.report_path(), run_dir) => {
            Some(RunLock::acquire(&RunDir::new(run_dir), "learner eval")?)
        }
        _ => None,
    };
    eval_command(args)
}

/// Whether `path` lies in `dir` (compared as absolute paths, so `./run/eval.json` is in `run`).
fn in_directory(path: &Path, dir: &Path) -> bool {
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let dir = absolute(dir);
    absolute(path).ancestors().any(|ancestor| ancestor == dir)
}

/// Evaluates a run on the protocol `args` describes; writes and returns the report.
/// The caller holds the run directory's lock (see [`eval_command_locked`]).
pub fn eval_command(args: &EvalArgs) -> Result<EvalReport> {
    // Read first: it may be the report this evaluation overwrites.
    let expected = match &args.expect_records {
        Some(path) => Some((path, EvalReport::load(path)?)),
        None => None,
    };
    let (run, selection) = if let Some(weights) = &args.weights {
        (load_weights(weights, args.run_dir.as_deref())?, None)
    } else if !args.selects() {
        (load_run(args.run_dir()?, args.checkpoint.as_deref())?, None)
    } else {
        let (run, selection) = select_on_validation(args.run_dir()?, args)?;
        (run, Some(selection))
    };
    let report = evaluate_run(&run, args, &args.settings())?;
    let path = args.report_path();
    if let Some(selection) = &selection {
        // Before the report: a run with eval.json counts as evaluated (reproduce.sh).
        let last = last_checkpoint_report_path(args);
        evaluate_last_checkpoint(args.run_dir()?, selection, args, &last)?;
    }
    report.save(&path)?;
    let baseline = if args.with_random {
        let env_config = setup::env_config(run.config.with_stop, &run.config.world);
        let protocol = run_protocol(args, &run.config)?;
        let random = Policy::random(env_config.num_actions());
        let baseline = eval::evaluate_policy_settings(
            &random,
            &[],
            run.config.room,
            &args.settings(),
            &env_config,
            &protocol,
            ReportIdentity::random(),
        )
        .context("evaluating the random policy")?;
        let stem = path.file_stem().unwrap_or_default().to_string_lossy();
        baseline.save(&path.with_file_name(format!("{stem}-random.json")))?;
        Some(baseline)
    } else {
        None
    };
    let (plain, markdown) = eval::report_tables(&report, baseline.as_ref());
    let markdown_path = path.with_extension("md");
    std::fs::write(&markdown_path, &markdown)
        .with_context(|| format!("cannot write {}", markdown_path.display()))?;
    match &args.weights {
        Some(weights) => println!("weights {}", weights.display()),
        None => println!("checkpoint {}", run.checkpoint.display()),
    }
    print!("{}", eval::report_summary(&report));
    print!("\n{plain}");
    println!("report: {} and {}", path.display(), markdown_path.display());
    if let Some((expected_path, expected)) = &expected {
        match compare_records(&report, expected) {
            Ok(episodes) => println!(
                "records identical to {} ({} settings, {episodes} episodes)",
                expected_path.display(),
                report.settings.len()
            ),
            Err(differences) => bail!(
                "the evaluation (saved at {}) does not reproduce {}: {differences}",
                path.display(),
                expected_path.display()
            ),
        }
    }
    Ok(report)
}
