//! The paper's evaluation protocol *(paper §5)*: separate models per room type, four
//! settings (seen/unseen scenes x known/novel objects), each from the training starts
//! and from any start, 250 fixed episodes per scene, success rate and SPL, and the
//! results tables in the layout of the paper's Tables 1 (with Stop) and 2 (without
//! Stop), mean ± std over training seeds.
//!
//! Flow: [`episodes`] draws a fixed episode list per (room, setting) from the eval
//! seed, identical for every method; [`runner`] runs a list with a policy (actions
//! sampled from its softmax, per-episode seeded RNGs) in lockstep batches and
//! measures it; [`tables`] saves what one evaluation measured and aggregates many
//! into tables. [`evaluate_policy_all_settings`] does the four settings for one
//! (policy, params); the `learner eval` subcommand loads a checkpoint and calls it
//! with [`EvalArgs`]; [`best_on_validation`] picks the checkpoint from validation
//! results.
//!
//! # Layout
//! - [`episodes`]: [`EvalSetting`], [`EpisodeSpec`], [`SceneSet`], [`episode_specs`].
//! - [`runner`]: [`evaluate`], [`EpisodeActor`], [`PolicyActor`], [`SettingResult`].
//! - [`tables`]: [`EvalReport`], [`aggregate`], [`markdown_table`], [`plain_table`].
//! - [`command`]: `learner eval`: a run directory's checkpoints through the protocol.

pub mod command;
pub mod episodes;
pub mod oracle;
pub mod runner;
pub mod tables;

pub use episodes::{
    DEFAULT_EPISODES, DEFAULT_EVAL_SEED, EpisodeSpec, EvalSetting, SEEN_EVAL_SCENES, SceneSet,
    SceneSplit, StartRule, draw_episode_specs, episode_specs,
};
pub use runner::{
    DEFAULT_BATCH, EpisodeActor, EvalOptions, PolicyActor, SettingResult, evaluate, evaluate_with,
};
pub use tables::{
    AverageCell, EvalReport, MeanStd, RANDOM_METHOD, Table, TableCell, TableEntry, aggregate,
    canonical_method, is_table_method, markdown_table, plain_table, report_tables,
};

use learning::model::{ModelError, ModelKind, Policy};
use sim::RoomType;
use sim::env::{EnvConfig, EnvError};
use sim::scene_library::{SceneLibrary, SceneSource};
use sim::validate::SceneError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why an evaluation could not run (or a report could not be read or written).
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// An episode list of zero episodes was requested or given.
    #[error("evaluation needs at least one episode, got none")]
    NoEpisodes,
    /// The lockstep batch size is 0.
    #[error("the evaluation batch size must be at least 1")]
    ZeroBatch,
    /// No scene of the setting holds a target category of its object split.
    #[error("no {room} scene of setting {setting} holds a target of its object split")]
    NoTargets {
        room: RoomType,
        setting: EvalSetting,
    },
    /// An episode names a scene that is not in the scene set being evaluated.
    #[error("episode scene {scene_index} is not among the {scenes} {room} scenes being evaluated")]
    UnknownScene {
        room: RoomType,
        scenes: SceneSplit,
        scene_index: u32,
    },
    /// A scene set was given two worlds with one index (episodes name scenes by index).
    #[error("two {scenes} scenes have index {scene_index}")]
    DuplicateScene {
        scene_index: u32,
        scenes: SceneSplit,
    },
    /// The scene source has no scene of the room type in a split a setting needs.
    #[error("{origin} has no {room} scene in the {scenes} split")]
    NoScenes {
        room: RoomType,
        scenes: SceneSplit,
        origin: String,
    },
    /// A scene directory (`--scenes`) could not be used.
    #[error("{0}")]
    Library(#[from] sim::scene_library::LibraryError),
    /// A scene set was given a world of another room type.
    #[error("scene {scene_index} is a {found} scene, but the scene set is for {expected}")]
    MixedRooms {
        expected: RoomType,
        found: RoomType,
        scene_index: u32,
    },
    /// The setting's scene split is not the scene set's.
    #[error("setting {setting} runs in {} scenes, but the scene set holds {scenes} scenes", setting.scenes)]
    SettingMismatch {
        setting: EvalSetting,
        scenes: SceneSplit,
    },
    /// The actor (policy) chooses among a different number of actions than the
    /// environment's action set has.
    #[error(
        "the policy has {actor} actions, but the action set {} Stop has {expected}",
        if *with_stop { "with" } else { "without" }
    )]
    ActionCount {
        actor: usize,
        with_stop: bool,
        expected: usize,
    },
    /// The actor returned an action index outside the action set.
    #[error("the policy chose action {action}, but the action set has {num_actions} actions")]
    ActionOutOfRange { action: usize, num_actions: usize },
    /// An episode never produced a record (an evaluator bug, reported instead of panicking).
    #[error("episode {episode} ended without an episode record")]
    EpisodeUnfinished { episode: usize },
    /// The policy's forward pass rejected its inputs (parameter count, dimensions).
    #[error("policy forward pass failed: {0}")]
    Model(#[from] ModelError),
    /// An environment could not start an episode (bad pose, config mismatch).
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    /// A scene could not be compiled.
    #[error("scene: {0}")]
    Scene(#[from] SceneError),
    /// A report file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A report file is not a valid report.
    #[error("{}: not a valid evaluation report: {source}", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
}

/// Everything that fixes what an evaluation measures, apart from the policy and the
/// environment configuration.
#[derive(Clone, Debug)]
pub struct EvalProtocol {
    /// Episodes per scene per setting *(paper: 250)*.
    pub episodes: usize,
    /// Seed of the episode lists.
    pub eval_seed: u64,
    /// World seed of the run (recorded in the report; the built-in scenes are
    /// generated from it).
    pub world_seed: u64,
    /// A scene directory to evaluate in instead of the scenes generated from
    /// `world_seed`.
    pub scene_files: Option<Arc<SceneLibrary>>,
    /// Lockstep width and action-sampling seed.
    pub options: EvalOptions,
}

impl EvalProtocol {
    /// Where the evaluated scenes come from, for a world whose generator places
    /// objects in `layout`.
    pub fn scene_source(&self, layout: sim::priors::PlacementLayout) -> SceneSource {
        match &self.scene_files {
            Some(library) => SceneSource::Files(Arc::clone(library)),
            None => SceneSource::Generated {
                world_seed: self.world_seed,
                layout,
            },
        }
    }
}

impl Default for EvalProtocol {
    fn default() -> EvalProtocol {
        EvalProtocol {
            episodes: DEFAULT_EPISODES,
            eval_seed: DEFAULT_EVAL_SEED,
            world_seed: sim::generator::DEFAULT_WORLD_SEED,
            scene_files: None,
            options: EvalOptions::default(),
        }
    }
}

/// Which policy a report describes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReportIdentity {
    /// `Random`, `A3C`, `GCN`, or an ablation's name.
    pub method: String,
    /// Training seed; `None` for the random baseline.
    pub seed: Option<u64>,
    /// Frames trained; `None` for the random baseline.
    pub frames_trained: Option<u64>,
}

impl ReportIdentity {
    /// The random baseline.
    pub fn random() -> ReportIdentity {
        ReportIdentity {
            method: RANDOM_METHOD.to_string(),
            seed: None,
            frames_trained: None,
        }
    }

    /// A trained network of `kind`.
    pub fn trained(kind: ModelKind, seed: u64, frames_trained: u64) -> ReportIdentity {
        ReportIdentity {
            method: kind.label().to_string(),
            seed: Some(seed),
            frames_trained: Some(frames_trained),
        }
    }
}

/// Evaluates `policy(params)` in `room` on each of `settings` (fixed episode lists
/// from `protocol.eval_seed`), generating each scene split once. The action set and
/// step limit follow `env_config` (the run's own stop setting).
pub fn evaluate_policy_settings(
    policy: &Policy<f32>,
    params: &[f32],
    room: RoomType,
    settings: &[EvalSetting],
    env_config: &EnvConfig,
    protocol: &EvalProtocol,
    identity: ReportIdentity,
) -> Result<EvalReport, EvalError> {
    let mut actor = PolicyActor::new(policy, params, env_config, protocol.options.batch);
    evaluate_actor_settings(&mut actor, room, settings, env_config, protocol, identity)
}

/// [`evaluate_policy_settings`] for any [`EpisodeActor`] (a policy, a scripted oracle).
pub fn evaluate_actor_settings(
    actor: &mut dyn EpisodeActor,
    room: RoomType,
    settings: &[EvalSetting],
    env_config: &EnvConfig,
    protocol: &EvalProtocol,
    identity: ReportIdentity,
) -> Result<EvalReport, EvalError> {
    env_config.check()?;
    let mut scene_sets: Vec<SceneSet> = Vec::new();
    let mut results = Vec::with_capacity(settings.len());
    for setting in settings {
        let scenes = match scene_sets.iter().position(|s| s.scenes() == setting.scenes) {
            Some(index) => &scene_sets[index],
            None => {
                scene_sets.push(SceneSet::load(
                    room,
                    setting.scenes,
                    &protocol.scene_source(env_config.world.layout),
                    &env_config.world,
                )?);
                &scene_sets[scene_sets.len() - 1]
            }
        };
        let specs = draw_episode_specs(
            scenes,
            setting.objects,
            setting.starts,
            protocol.episodes,
            protocol.eval_seed,
        )?;
        results.push(evaluate_with(
            &mut *actor,
            scenes,
            *setting,
            &specs,
            env_config,
            &protocol.options,
        )?);
    }
    Ok(EvalReport {
        room,
        method: identity.method,
        seed: identity.seed,
        with_stop: env_config.with_stop,
        frames_trained: identity.frames_trained,
        eval_seed: protocol.eval_seed,
        action_seed: protocol.options.action_seed,
        world_seed: protocol.world_seed,
        scene_files: protocol
            .scene_files
            .as_ref()
            .map(|library| library.manifest_path().to_path_buf()),
        settings: results,
        provenance: Some(crate::provenance::this_process()),
    })
}

/// The reported settings ([`EvalSetting::reported`]: the paper's four from the
/// training starts and from any start) for one (policy, params).
pub fn evaluate_policy_all_settings(
    policy: &Policy<f32>,
    params: &[f32],
    room: RoomType,
    env_config: &EnvConfig,
    protocol: &EvalProtocol,
    identity: ReportIdentity,
) -> Result<EvalReport, EvalError> {
    evaluate_policy_settings(
        policy,
        params,
        room,
        &EvalSetting::reported(),
        env_config,
        protocol,
        identity,
    )
}

/// The random baseline (uniform over the action set) on the reported settings.
pub fn evaluate_random_baseline(
    room: RoomType,
    env_config: &EnvConfig,
    protocol: &EvalProtocol,
) -> Result<EvalReport, EvalError> {
    let policy = Policy::random(env_config.num_actions());
    evaluate_policy_all_settings(
        &policy,
        &[],
        room,
        env_config,
        protocol,
        ReportIdentity::random(),
    )
}

/// Picks the checkpoint to report *(paper §5: "we select the models which perform
/// best on the validation set")*: the candidate with the highest validation SPL, ties
/// broken by success rate, then by the earlier candidate. SPL rather than SR because
/// SR saturates: late snapshots that reach the target faster would lose to an early
/// one that is as sure but slower. `None` for no candidates.
pub fn best_on_validation<T>(candidates: &[(T, SettingResult)]) -> Option<&T> {
    let mut best: Option<&(T, SettingResult)> = None;
    for candidate in candidates {
        let better = best.is_none_or(|(_, current)| {
            (candidate.1.spl, candidate.1.success_rate) > (current.spl, current.success_rate)
        });
        if better {
            best = Some(candidate);
        }
    }
    best.map(|(item, _)| item)
}

/// One line per setting: "seen-known  SPL 2.4%  SR 3.5%  mean length 12.3 (L 8.1)  N 250".
pub fn report_summary(report: &EvalReport) -> String {
    let mut out = format!(
        "{} {} ({} stop{}{})\n",
        report.method,
        report.room,
        if report.with_stop { "with" } else { "without" },
        report.seed.map_or(String::new(), |s| format!(", seed {s}")),
        report
            .frames_trained
            .map_or(String::new(), |f| format!(", {f} frames")),
    );
    for result in &report.settings {
        let _ = writeln!(
            out,
            "  {:<18} SPL {:5.1}%  SR {:5.1}%  mean length {:6.1} (L {:4.1})  N {}",
            result.setting.slug(),
            100.0 * result.spl,
            100.0 * result.success_rate,
            result.mean_length,
            result.mean_shortest,
            result.episodes
        );
    }
    out
}

/// Flags that fix the protocol, shared by `eval` and `eval-random`.
#[derive(clap::Args, Clone, Debug)]
pub struct ProtocolArgs {
    /// Episodes per scene per setting (paper: 250 per scene; the seen settings run in
    /// five of the training scenes, 1, 5, 9, 13 and 17).
    #[arg(long, default_value_t = DEFAULT_EPISODES)]
    pub episodes: usize,
    /// Seed of the fixed episode lists; keep it equal across the methods you compare.
    #[arg(long, default_value_t = DEFAULT_EVAL_SEED)]
    pub eval_seed: u64,
    /// Seed of the stochastic action sampling (actions are drawn from the softmax).
    #[arg(long, default_value_t = 1)]
    pub action_seed: u64,
    /// Episodes stepped in lockstep (one batched forward pass per step).
    #[arg(long, default_value_t = DEFAULT_BATCH)]
    pub batch: usize,
    /// Evaluate in this scene directory (scenes.json manifest and scene files, as
    /// `learner train --scenes` reads) instead of the run's own scenes; name the
    /// report with --out to keep the run's eval.json.
    #[arg(long)]
    pub scenes: Option<PathBuf>,
}

impl ProtocolArgs {
    /// The protocol: in `--scenes`' directory when given, else in `run_scenes` (a
    /// run's own scene directory) or the scenes generated from `world_seed`. Scene
    /// files are checked against `world`.
    pub fn protocol(
        &self,
        world_seed: u64,
        run_scenes: Option<Arc<SceneLibrary>>,
        world: &sim::world::WorldConfig,
    ) -> Result<EvalProtocol, EvalError> {
        if self.episodes == 0 {
            return Err(EvalError::NoEpisodes);
        }
        if self.batch == 0 {
            return Err(EvalError::ZeroBatch);
        }
        let scene_files = match &self.scenes {
            Some(dir) => Some(Arc::new(SceneLibrary::load(dir, world)?)),
            None => run_scenes,
        };
        Ok(EvalProtocol {
            episodes: self.episodes,
            eval_seed: self.eval_seed,
            world_seed,
            scene_files,
            options: EvalOptions {
                batch: self.batch,
                action_seed: self.action_seed,
            },
        })
    }
}

/// One of [`EvalSetting::reported`] by its slug (`unseen-novel`, `seen-known-any-start`).
fn parse_reported_setting(name: &str) -> Result<EvalSetting, String> {
    let reported = EvalSetting::reported();
    reported
        .iter()
        .find(|setting| setting.slug() == name)
        .copied()
        .ok_or_else(|| {
            let names: Vec<String> = reported.iter().map(|s| s.slug()).collect();
            format!("unknown setting `{name}`; one of: {}", names.join(", "))
        })
}

/// `learner eval`: evaluate a trained run's checkpoint, or a weights file, on the
/// paper's four settings (or on the validation setting, to pick the checkpoint).
#[derive(clap::Args, Clone, Debug)]
pub struct EvalArgs {
    /// Run directory of the trained model (its config.json and checkpoints/). With
    /// --weights it may be left out: the config is then the one in the weights file.
    #[arg(long, required_unless_present = "weights")]
    pub run_dir: Option<PathBuf>,
    /// Checkpoint file to evaluate. Default: model selection, the run's snapshot or
    /// kept checkpoint with the best validation SPL (written to
    /// <run_dir>/selection.json).
    #[arg(long, conflicts_with = "latest")]
    pub checkpoint: Option<PathBuf>,
    /// A weights file to evaluate (`learner export-weights`, docs/WEIGHTS.md): with
    /// --run-dir, with that run's config.json (which must build a model of the file's
    /// tensors), the report going to <run_dir>/eval.json as for a checkpoint; alone,
    /// with the run's config stored in the file, the report going to
    /// runs/eval-<file stem>.json. No model selection: the file is one checkpoint's.
    #[arg(long, conflicts_with_all = ["checkpoint", "latest"])]
    pub weights: Option<PathBuf>,
    /// Fail unless the evaluation reproduces this report (an earlier eval.json of the
    /// same weights; it may be the report being overwritten): the same room, method,
    /// seed, frames and seeds, and for every evaluated setting the same episode
    /// records, one by one.
    #[arg(long)]
    pub expect_records: Option<PathBuf>,
    /// Evaluate the run's newest valid checkpoint instead of selecting on validation.
    #[arg(long)]
    pub latest: bool,
    /// Evaluate on the validation scenes with known objects only (checkpoint selection).
    #[arg(long, conflicts_with = "setting")]
    pub validation: bool,
    /// Evaluate these settings only (repeat for several), by name: seen-known,
    /// seen-novel, unseen-known, unseen-novel, each also with -any-start. Default: all
    /// eight.
    #[arg(long, value_parser = parse_reported_setting)]
    pub setting: Vec<EvalSetting>,
    /// Where to write the JSON report; default <run_dir>/eval.json (eval-validation.json).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also run the random policy on the same episodes (written beside the report as
    /// eval-random.json) and show it in the table, to read the numbers against.
    #[arg(long)]
    pub with_random: bool,
    #[command(flatten)]
    pub protocol: ProtocolArgs,
}

impl EvalArgs {
    /// The settings to evaluate: the paper's four from the training starts and from
    /// any start, or validation only.
    pub fn settings(&self) -> Vec<EvalSetting> {
        if self.validation {
            vec![EvalSetting::validation()]
        } else if !self.setting.is_empty() {
            self.setting.clone()
        } else {
            EvalSetting::reported().to_vec()
        }
    }

    /// Where the report goes: `--out`, else the run directory's eval.json
    /// (eval-validation.json), else, for a weights file evaluated alone,
    /// `runs/eval-<file stem>[-validation].json`.
    pub fn report_path(&self) -> PathBuf {
        if let Some(out) = &self.out {
            return out.clone();
        }
        match (&self.run_dir, &self.weights) {
            (Some(run_dir), _) => {
                let run_dir = runtime::run_dir::RunDir::new(run_dir);
                if self.validation {
                    run_dir.validation_report_path()
                } else {
                    run_dir.eval_report_path()
                }
            }
            (None, weights) => {
                let stem = weights
                    .as_deref()
                    .and_then(Path::file_stem)
                    .unwrap_or_default()
                    .to_string_lossy();
                let suffix = if self.validation { "-validation" } else { "" };
                PathBuf::from("runs").join(format!("eval-{stem}{suffix}.json"))
            }
        }
    }

    /// The run directory; an error when neither it nor a weights file was given
    /// (the command line cannot say that, a caller building the arguments can).
    pub fn run_dir(&self) -> anyhow::Result<&Path> {
        self.run_dir
            .as_deref()
            .ok_or_else(|| anyhow::anyhow!("learner eval needs --run-dir DIR or --weights FILE"))
    }

    /// Whether the evaluation runs model selection first: no checkpoint, weights
    /// file, `--latest` or `--validation` says which weights to evaluate.
    pub fn selects(&self) -> bool {
        self.checkpoint.is_none() && self.weights.is_none() && !self.latest && !self.validation
    }
}

/// `learner eval-random`: the random baseline of one room type.
#[derive(clap::Args, Clone, Debug)]
pub struct RandomBaselineArgs {
    /// Room type.
    #[arg(long, default_value = "kitchen")]
    pub room: RoomType,
    /// Use the action set with Stop (Table 1); without it, Table 2.
    #[arg(long)]
    pub stop: bool,
    /// World seed the scenes are generated from (use the trained runs' value).
    #[arg(long, default_value_t = sim::generator::DEFAULT_WORLD_SEED)]
    pub world_seed: u64,
    /// World definition: v2, v1, anchor, anchor-spread or anchor-spread-bathroom (use the trained runs' value).
    #[arg(long, default_value = "v2")]
    pub world: sim::world::WorldVersion,
    /// A world definition as JSON instead of --world's preset (use the trained runs'
    /// `world` object of config.json).
    #[arg(long, conflicts_with = "world")]
    pub world_file: Option<PathBuf>,
    /// Where to write the JSON report; default runs/eval-random-<room>[-stop].json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub protocol: ProtocolArgs,
}

/// The world, environment and protocol of a policy that is not a trained run (the
/// random baseline, an oracle): from its `--world`/`--world-file`, `--world-seed`,
/// `--stop` and protocol flags.
fn untrained_setup(
    (world, world_file, world_seed): (sim::world::WorldVersion, Option<&Path>, u64),
    stop: bool,
    protocol: &ProtocolArgs,
) -> anyhow::Result<(sim::world::WorldConfig, EnvConfig, EvalProtocol)> {
    let world =
        crate::cli::world_config(world, world_file, world_seed).map_err(anyhow::Error::msg)?;
    let env_config = runtime::setup::env_config(stop, &world);
    let protocol = protocol.protocol(world_seed, None, &world)?;
    Ok((world, env_config, protocol))
}

/// `--out`, else `runs/<stem>-<room>[-stop].json`.
fn untrained_report_path(out: &Option<PathBuf>, stem: &str, room: RoomType, stop: bool) -> PathBuf {
    out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{stem}-{}{}.json",
            room.slug(),
            if stop { "-stop" } else { "" }
        ))
    })
}

impl RandomBaselineArgs {
    /// Runs the baseline and writes its report; returns it.
    pub fn run(&self) -> anyhow::Result<EvalReport> {
        let world = (self.world, self.world_file.as_deref(), self.world_seed);
        let (_, env_config, protocol) = untrained_setup(world, self.stop, &self.protocol)?;
        let report = evaluate_random_baseline(self.room, &env_config, &protocol)?;
        report.save(&self.report_path())?;
        Ok(report)
    }

    /// Where the report goes.
    pub fn report_path(&self) -> PathBuf {
        untrained_report_path(&self.out, "eval-random", self.room, self.stop)
    }
}

/// `learner eval-oracle`: a scripted oracle (eval::oracle) on the reported settings
/// of one room type, for calibrating a world; it never trains.
#[derive(clap::Args, Clone, Debug)]
pub struct OracleArgs {
    /// Which guide the oracle heads for.
    #[arg(long, value_enum)]
    pub oracle: oracle::OracleKind,
    /// Room type.
    #[arg(long, default_value = "kitchen")]
    pub room: RoomType,
    /// Use the action set with Stop (the oracle stops when the target is visible).
    #[arg(long)]
    pub stop: bool,
    /// World seed the scenes (and the mined graph) come from.
    #[arg(long, default_value_t = sim::generator::DEFAULT_WORLD_SEED)]
    pub world_seed: u64,
    /// World definition (the oracle is meant for `anchor`, `anchor-spread` and `anchor-spread-bathroom`).
    #[arg(long, default_value = "anchor")]
    pub world: sim::world::WorldVersion,
    /// A world definition as JSON instead of --world's preset.
    #[arg(long, conflicts_with = "world")]
    pub world_file: Option<PathBuf>,
    /// Where to write the JSON report; default runs/eval-oracle-<kind>-<room>[-stop].json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub protocol: ProtocolArgs,
}

impl OracleArgs {
    /// Runs the oracle and writes its report; returns it.
    pub fn run(&self) -> anyhow::Result<EvalReport> {
        let world = (self.world, self.world_file.as_deref(), self.world_seed);
        let (world, env_config, protocol) = untrained_setup(world, self.stop, &self.protocol)?;
        let graph = sim::graph::KnowledgeGraph::builtin_in(world.layout, self.world_seed);
        let mut actor = oracle::Oracle::new(self.oracle, self.room, graph, self.stop);
        let identity = ReportIdentity {
            method: self.oracle.method_name().to_string(),
            seed: None,
            frames_trained: None,
        };
        let report = evaluate_actor_settings(
            &mut actor,
            self.room,
            &EvalSetting::reported(),
            &env_config,
            &protocol,
            identity,
        )?;
        report.save(&self.report_path())?;
        Ok(report)
    }

    /// Where the report goes.
    pub fn report_path(&self) -> PathBuf {
        let stem = format!("eval-oracle-{}", self.oracle.slug());
        untrained_report_path(&self.out, &stem, self.room, self.stop)
    }
}

/// `learner table`: aggregate saved reports into the paper's tables.
#[derive(clap::Args, Clone, Debug)]
pub struct TableArgs {
    /// Report files (eval.json of each run and the random baselines).
    #[arg(required = true)]
    pub reports: Vec<PathBuf>,
    /// Write the Markdown tables (Table 1 with Stop, Table 2 without) to this file;
    /// the plain-text tables are printed either way.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

impl TableArgs {
    /// Loads the reports, prints nothing; returns (plain text, Markdown) of the
    /// tables for the stop settings present, writing the Markdown to `--out`.
    pub fn run(&self) -> Result<(String, String), EvalError> {
        let reports = self
            .reports
            .iter()
            .map(|path| EvalReport::load(path))
            .collect::<Result<Vec<_>, _>>()?;
        let table = aggregate(&reports);
        let (mut plain, mut markdown) = (String::new(), String::new());
        for with_stop in [true, false] {
            if reports.iter().any(|r| r.with_stop == with_stop) {
                plain.push_str(&plain_table(&table, with_stop));
                plain.push('\n');
                markdown.push_str(&markdown_table(&table, with_stop));
                markdown.push('\n');
            }
        }
        if let Some(path) = &self.out {
            write_text(path, &markdown)?;
        }
        Ok((plain, markdown))
    }
}

fn write_text(path: &Path, text: &str) -> Result<(), EvalError> {
    std::fs::write(path, text).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::catalog::names;
    use sim::metrics::EpisodeRecord;

    fn result(successes: &[(bool, u32, u32)]) -> SettingResult {
        let records = successes
            .iter()
            .map(|&(success, actions, shortest)| EpisodeRecord {
                success,
                actions,
                shortest,
                target: names::Bed,
                scene_index: 21,
            })
            .collect();
        SettingResult::from_records(EvalSetting::validation(), records)
    }

    #[test]
    fn the_best_validation_spl_picks_the_checkpoint() {
        let candidates = vec![
            ("early", result(&[(true, 10, 5), (false, 100, 5)])), // SPL 0.25, SR 0.5
            ("middle", result(&[(true, 5, 5), (false, 100, 5)])), // SPL 0.5, SR 0.5
            ("late", result(&[(true, 10, 5), (true, 10, 5)])),    // SPL 0.5, SR 1.0
            ("last", result(&[(true, 10, 5), (true, 10, 5)])),    // tie with "late"
        ];
        // "middle" and "late" tie on SPL; SR breaks the tie; "last" ties "late" and
        // the earlier candidate wins.
        assert_eq!(best_on_validation(&candidates), Some(&"late"));
        assert_eq!(best_on_validation(&candidates[..2]), Some(&"middle"));
        assert_eq!(best_on_validation::<&str>(&[]), None);
        // SPL comes first: a quick checkpoint beats a surer but slower one.
        let sure_or_quick = vec![
            ("sure", result(&[(true, 15, 5), (true, 15, 5)])), // SPL 0.33, SR 1.0
            (
                "quick",
                result(&[(true, 5, 5), (true, 5, 5), (false, 100, 5)]),
            ), // SPL 0.67, SR 0.67
        ];
        assert_eq!(best_on_validation(&sure_or_quick), Some(&"quick"));
    }

    #[test]
    fn setting_names_parse_to_the_reported_settings_and_a_bad_one_lists_them() {
        for setting in EvalSetting::reported() {
            assert_eq!(parse_reported_setting(&setting.slug()), Ok(setting));
        }
        let unseen_novel = EvalSetting::new(SceneSplit::Unseen, sim::env::ObjectSplit::Novel);
        assert_eq!(parse_reported_setting("unseen-novel"), Ok(unseen_novel));
        let error = parse_reported_setting("unseen-noval").unwrap_err();
        assert!(
            error.contains("`unseen-noval`") && error.contains("seen-known-any-start"),
            "{error}"
        );
        // Validation picks checkpoints; it is not a reported setting.
        assert!(parse_reported_setting("validation-known").is_err());

        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            eval: EvalArgs,
        }
        use clap::Parser as _;
        let parse = |extra: &[&str]| {
            Cli::try_parse_from(["eval", "--run-dir", "r"].iter().chain(extra)).map(|c| c.eval)
        };
        assert_eq!(parse(&[]).unwrap().settings(), EvalSetting::reported());
        let chosen = ["--setting", "unseen-novel", "--setting", "seen-known"];
        assert_eq!(
            parse(&chosen).unwrap().settings(),
            [unseen_novel, EvalSetting::PAPER[0]]
        );
        assert!(parse(&["--setting", "unseen-novel", "--validation"]).is_err());
        assert!(parse(&["--setting", "nowhere"]).is_err());
    }

    #[test]
    fn a_weights_file_is_evaluated_with_or_without_its_run_directory() {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            eval: EvalArgs,
        }
        use clap::Parser as _;
        let parse =
            |argv: &[&str]| Cli::try_parse_from(["eval"].iter().chain(argv)).map(|c| c.eval);
        let alone = parse(&["--weights", "w/kitchen-gcn-stop-s1.safetensors"]).unwrap();
        assert!(!alone.selects());
        assert_eq!(
            alone.report_path(),
            Path::new("runs/eval-kitchen-gcn-stop-s1.json")
        );
        assert!(alone.run_dir().is_err());
        let with_run = parse(&["--weights", "w.safetensors", "--run-dir", "r"]).unwrap();
        assert_eq!(with_run.report_path(), Path::new("r/eval.json"));
        assert!(parse(&["--run-dir", "r"]).unwrap().selects());
        // Neither a run nor weights; weights with another choice of checkpoint.
        assert!(parse(&[]).is_err());
        assert!(parse(&["--weights", "w", "--checkpoint", "c"]).is_err());
        assert!(parse(&["--weights", "w", "--latest"]).is_err());
    }

    #[test]
    fn protocol_flags_reject_zero_episodes_and_batches() {
        let flags = ProtocolArgs {
            episodes: 0,
            eval_seed: 1,
            action_seed: 1,
            batch: 4,
            scenes: None,
        };
        let world = sim::world::WorldConfig::default();
        assert!(matches!(
            flags.protocol(5, None, &world),
            Err(EvalError::NoEpisodes)
        ));
        let flags = ProtocolArgs {
            episodes: 10,
            batch: 0,
            ..flags
        };
        assert!(matches!(
            flags.protocol(5, None, &world),
            Err(EvalError::ZeroBatch)
        ));
        let flags = ProtocolArgs { batch: 4, ..flags };
        let protocol = flags.protocol(5, None, &world).unwrap();
        assert_eq!(
            (
                protocol.episodes,
                protocol.world_seed,
                protocol.options.batch
            ),
            (10, 5, 4)
        );
    }
}
