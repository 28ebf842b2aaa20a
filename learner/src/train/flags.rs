//! Every flag of `learner train`, declared once, with the doc comment that is its
//! `--help` text: how to run the training ([`TrainCommand`]) and the run configuration
//! ([`TrainArgs`]), saved as `config.json` in every run directory.

use clap::Args;
use learning::loss::ReturnMode;
use learning::model::ModelKind;
use runtime::run_config::Hyperparameters;
use sim::RoomType;
use sim::graph::GraphVariant;
use sim::world::{WorldConfig, WorldVersion};
use std::path::{Path, PathBuf};

use crate::cli::{model_parser, return_mode_parser, world_config};
pub use runtime::run_config::{Preset, RunConfig};
use runtime::run_dir::RunDir;
use runtime::run_lock::RunLock;

/// The loss's and RMSProp's constants; each flag left out keeps A3C's / the paper's
/// value (`runtime::run_config::Hyperparameters::default`), and config.json records
/// them all.
#[derive(clap::Args, Clone, Debug)]
pub struct HyperparameterArgs {
    /// Discount γ.
    #[arg(long, default_value_t = Hyperparameters::default().gamma)]
    pub gamma: f64,
    /// Entropy bonus coefficient.
    #[arg(long, default_value_t = Hyperparameters::default().entropy_coef)]
    pub entropy_coef: f64,
    /// Value loss coefficient.
    #[arg(long, default_value_t = Hyperparameters::default().value_coef)]
    pub value_coef: f64,
    /// V-trace ρ̄.
    #[arg(long, default_value_t = Hyperparameters::default().rho_bar)]
    pub rho_bar: f64,
    /// V-trace c̄.
    #[arg(long, default_value_t = Hyperparameters::default().c_bar)]
    pub c_bar: f64,
    /// RMSProp decay α.
    #[arg(long, default_value_t = Hyperparameters::default().rmsprop_alpha)]
    pub rmsprop_alpha: f64,
    /// RMSProp ε, added to sqrt(v).
    #[arg(long, default_value_t = Hyperparameters::default().rmsprop_eps)]
    pub rmsprop_eps: f64,
    /// Global gradient-norm clip.
    #[arg(long, default_value_t = Hyperparameters::default().max_grad_norm)]
    pub max_grad_norm: f64,
}

impl Default for HyperparameterArgs {
    /// The flags' defaults, as if none were given.
    fn default() -> Self {
        let h = Hyperparameters::default();
        Self {
            gamma: h.gamma,
            entropy_coef: h.entropy_coef,
            value_coef: h.value_coef,
            rho_bar: h.rho_bar,
            c_bar: h.c_bar,
            rmsprop_alpha: h.rmsprop_alpha,
            rmsprop_eps: h.rmsprop_eps,
            max_grad_norm: h.max_grad_norm,
        }
    }
}

impl HyperparameterArgs {
    /// The flags' values (each defaulting to [`Hyperparameters::default`]'s), checked.
    pub fn resolve(&self) -> Result<Hyperparameters, String> {
        let h = Hyperparameters {
            gamma: self.gamma,
            entropy_coef: self.entropy_coef,
            value_coef: self.value_coef,
            rho_bar: self.rho_bar,
            c_bar: self.c_bar,
            rmsprop_alpha: self.rmsprop_alpha,
            rmsprop_eps: self.rmsprop_eps,
            max_grad_norm: self.max_grad_norm,
        };
        h.check()?;
        Ok(h)
    }
}

pub fn parse_graph(text: &str) -> Result<GraphVariant, String> {
    text.parse::<GraphVariant>().map_err(|e| e.to_string())
}

/// `learner train`: how to run the training (one process or a supervisor with actor
/// processes, resume, remote actors, the final evaluation) and the run's own flags.
#[derive(clap::Args, Debug)]
pub struct TrainCommand {
    /// Run environments and updates in this one process (the reference trainer).
    #[arg(long)]
    pub serial: bool,
    /// Actor processes (multi-process training; default 2: on 2 cores one core for the
    /// learner, one shared by the actors' inference). With --resume: the run's own.
    #[arg(long, conflicts_with = "serial")]
    pub actors: Option<usize>,
    /// Continue the run in this directory with its own config.json (the training flags
    /// are then ignored); the learner resumes from its newest valid checkpoint.
    #[arg(long, conflicts_with = "config")]
    pub resume: Option<std::path::PathBuf>,
    /// Also let remote actors join over the network, on this Zenoh address:
    /// quic/HOST:PORT (encrypted, certificates on both sides; for example
    /// quic/0.0.0.0:7447) or tcp/HOST:PORT (unencrypted). They authenticate with the
    /// run's `remote-credentials` file. With --resume: changes the run's address (none
    /// keeps the run's own).
    #[arg(long, conflicts_with = "serial", value_name = "quic/HOST:PORT")]
    pub listen: Option<String>,
    /// The actors compute their rollouts' gradients (reusing each rollout's forward
    /// pass) and send those instead of the trajectories, as the paper's A3C workers
    /// do; the learner only makes the RMSProp steps. Local actors only (not with
    /// --listen). With --resume: the run's own.
    #[arg(long, conflicts_with_all = ["serial", "listen"])]
    pub actor_gradients: bool,
    /// Skip the evaluation on the paper's protocol at the end of a finished run.
    #[arg(long, conflicts_with = "serial")]
    pub skip_eval: bool,
    #[command(flatten)]
    pub args: TrainArgs,
}

/// Flags shared by every way of training (serial and multi-process).
#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    /// Start from this configuration file, JSON or TOML (by extension `.toml`), in
    /// config.json's format: every key optional, unknown keys are errors, flags given
    /// on the command line override it. A run's config.json is a valid --config.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The flags typed on the command line (clap ids), filled by the binary from its
    /// argument matches; with --config only these override the file.
    #[arg(skip)]
    pub given: GivenFlags,
    /// Room type to train on (one model per room type, as in the paper).
    #[arg(long, default_value = "kitchen")]
    pub room: RoomType,
    /// Network (docs/MODEL.md, Networks).
    #[arg(long, default_value_t = ModelKind::Gcn, value_parser = model_parser())]
    pub model: ModelKind,
    /// Hidden widths.
    #[arg(long, value_enum, default_value_t = Preset::Compact)]
    pub preset: Preset,
    /// Training budget in environment frames (steps that reach the learner). The default
    /// takes about 10 minutes on 2 cores for the compact GCN: `learner train` (2 actors)
    /// measured 4.2k-5.2k frames/s end to end on a loaded 2-core machine (kitchen).
    #[arg(long, default_value_t = 3_000_000)]
    pub frames: u64,
    /// Environments stepped in lockstep (one batched forward pass per step).
    #[arg(long, default_value_t = 16)]
    pub envs: usize,
    /// Trajectory length T (steps per environment per update).
    #[arg(long, default_value_t = 20)]
    pub rollout: usize,
    /// Train with the Stop action (episodes end at Stop, success iff the target is visible).
    #[arg(long)]
    pub stop: bool,
    /// Run seed: initialisation, environments, action sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// World seed: with (room, index) it determines every scene (and, in world v2,
    /// every appearance).
    #[arg(long, default_value_t = sim::generator::DEFAULT_WORLD_SEED)]
    pub world_seed: u64,
    /// World definition (docs/WORLD.md): v2 (limited recognition range, appearances
    /// drawn per world seed, starts at least 5 actions away), v1 (the first world),
    /// anchor, anchor-spread or anchor-spread-bathroom (the positive controls: only the
    /// graph leads to a novel target).
    #[arg(long, default_value = "v2")]
    pub world: WorldVersion,
    /// A world definition as JSON (the `world` object of a run's config.json, every
    /// field; docs/WORLD.md) instead of --world's preset: to try other recognition
    /// ranges, start distances or appearances.
    #[arg(long, conflicts_with = "world")]
    pub world_file: Option<PathBuf>,
    /// Initial RMSProp learning rate, decayed linearly to 0 over the run (the paper's).
    #[arg(long, default_value_t = learning::optim::RmsPropConfig::paper(0).learning_rate)]
    pub lr: f64,
    /// Start-distance curriculum: for this many frames training episodes may start
    /// closer to the target than the world's minimum (from 1 action, raised in equal
    /// stages), then at the world's minimum; 0: off. Evaluation always starts at the
    /// world's minimum. Helps the with-Stop setting learn to stop (docs/WORLD.md).
    #[arg(long, default_value_t = 0)]
    pub start_curriculum_frames: u64,
    /// Value targets: V-trace or plain n-step returns.
    #[arg(long, default_value_t = ReturnMode::VTrace, value_parser = return_mode_parser())]
    pub returns: ReturnMode,
    #[command(flatten)]
    pub hyperparameters: HyperparameterArgs,
    /// Knowledge graph: mined, drop-nodes:F, drop-edges:F, full, random[:SEED], or
    /// identity (no edges: each node sees only itself); the ablations apply to
    /// --graph-file's graph when one is given.
    #[arg(long, default_value = "mined", value_parser = parse_graph)]
    pub graph: GraphVariant,
    /// A knowledge graph as JSON (`sim graph --json` writes the mined one; nodes and
    /// edges by category name) instead of the built-in mined graph. The run records
    /// its path and checksum; evaluation refuses a file that has changed since.
    #[arg(long)]
    pub graph_file: Option<PathBuf>,
    /// Word vectors of the category names instead of the shipped GloVe 6B 50-d: a
    /// GloVe text or fastText `.vec` file, any dimension (the model's word input
    /// follows it). Every word of every category name must be in it. The run records
    /// the path and a checksum of the categories' vectors.
    #[arg(long)]
    pub word_vectors: Option<PathBuf>,
    /// A scene directory (scene files and a scenes.json manifest assigning each to
    /// train, val or test; `sim export --split all --out DIR` writes one) instead of
    /// the built-in scenes. Every scene is checked before training starts; the run
    /// records the manifest and a checksum of the scenes.
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Run directory (config.json, metrics.csv, checkpoints/); default
    /// runs/<room>-<model>[-stop]-s<seed> (-stop with --stop).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Seconds between progress lines and metrics.csv rows (0: after every update).
    #[arg(long, default_value_t = 5.0)]
    pub log_every: f64,
    /// Threads of the learner's update, data-parallel: the batch's environments are
    /// split into this many shards whose forward and backward passes run at once, and
    /// their gradients are combined into the whole batch's (the same step up to float
    /// rounding). 1 runs the update on one thread; 0 lets the trainer choose: 1 for
    /// --serial, 2 for the multi-process learner on a machine with 2+ cores.
    #[arg(long, default_value_t = 0)]
    pub learner_threads: usize,
}

/// The clap ids of the training flags typed on the command line.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GivenFlags(std::collections::BTreeSet<String>);

impl GivenFlags {
    /// The ids in `matches` whose value came from the command line (not a default).
    pub fn from_matches(matches: &clap::ArgMatches) -> GivenFlags {
        GivenFlags(
            matches
                .ids()
                .filter(|id| {
                    matches.value_source(id.as_str())
                        == Some(clap::parser::ValueSource::CommandLine)
                })
                .map(|id| id.as_str().to_string())
                .collect(),
        )
    }

    pub fn contains(&self, id: &str) -> bool {
        self.0.contains(id)
    }
}

/// Which config.json keys each training flag sets (dotted paths), for `--config`:
/// a flag given on the command line replaces these keys of the file.
const FLAG_KEYS: &[(&str, &[&str])] = &[
    ("room", &["room"]),
    ("model", &["model"]),
    ("preset", &["preset", "sizes"]),
    ("frames", &["frames"]),
    ("envs", &["envs"]),
    ("rollout", &["rollout"]),
    ("stop", &["with_stop"]),
    ("seed", &["seed"]),
    ("world_seed", &["world_seed"]),
    ("world", &["world"]),
    ("world_file", &["world"]),
    ("lr", &["learning_rate"]),
    ("start_curriculum_frames", &["start_curriculum_frames"]),
    ("returns", &["return_mode"]),
    ("gamma", &["hyperparameters.gamma"]),
    ("entropy_coef", &["hyperparameters.entropy_coef"]),
    ("value_coef", &["hyperparameters.value_coef"]),
    ("rho_bar", &["hyperparameters.rho_bar"]),
    ("c_bar", &["hyperparameters.c_bar"]),
    ("rmsprop_alpha", &["hyperparameters.rmsprop_alpha"]),
    ("rmsprop_eps", &["hyperparameters.rmsprop_eps"]),
    ("max_grad_norm", &["hyperparameters.max_grad_norm"]),
    ("graph", &["graph"]),
    ("graph_file", &["graph_file"]),
    ("word_vectors", &["word_vectors"]),
    ("scenes", &["scenes"]),
    ("run_dir", &["run_dir"]),
    ("log_every", &["log_every_s"]),
    ("learner_threads", &["learner_threads"]),
];

/// Keys of config.json whose objects a config file may give in part (the rest keep
/// their defaults); any other object (the world, a recorded file) is given whole.
const PARTIAL_OBJECTS: [&str; 3] = ["hyperparameters", "runtime", "sizes"];

/// The default run directory: `runs/<room>-<model>[-stop]-s<seed>`.
pub fn default_run_dir(room: RoomType, model: ModelKind, with_stop: bool, seed: u64) -> PathBuf {
    PathBuf::from("runs").join(format!(
        "{}-{}{}-s{}",
        room.slug(),
        model.slug(),
        if with_stop { "-stop" } else { "" },
        seed
    ))
}

/// Reads a config file as a JSON value: TOML when the name ends in `.toml`, else JSON.
fn read_config_file(path: &Path) -> Result<serde_json::Value, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read config file {}: {e}", path.display()))?;
    let is_toml = path
        .extension()
        .is_some_and(|ext| ext.eq_ignore_ascii_case("toml"));
    let value: serde_json::Value = if is_toml {
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| format!("config file {} is not valid TOML: {e}", path.display()))?;
        serde_json::to_value(table).map_err(|e| format!("config file {}: {e}", path.display()))?
    } else {
        serde_json::from_str(&text)
            .map_err(|e| format!("config file {} is not valid JSON: {e}", path.display()))?
    };
    if !value.is_object() {
        return Err(format!(
            "config file {} must hold an object of settings (the format of a run's config.json)",
            path.display()
        ));
    }
    Ok(value)
}

/// The first key of `file` that `known` does not have, as a dotted path, checked one
/// level into [`PARTIAL_OBJECTS`] and the world.
fn unknown_key(
    file: &serde_json::Value,
    known: &serde_json::Value,
) -> Option<(String, Vec<String>)> {
    let (file, known) = (file.as_object()?, known.as_object()?);
    for (key, value) in file {
        let Some(known_value) = known.get(key) else {
            return Some((key.clone(), known.keys().cloned().collect()));
        };
        let nested = PARTIAL_OBJECTS.contains(&key.as_str()) || key == "world";
        if nested
            && let (Some(inner), Some(known_inner)) = (value.as_object(), known_value.as_object())
            && let Some(inner_key) = inner.keys().find(|k| !known_inner.contains_key(*k))
        {
            return Some((
                format!("{key}.{inner_key}"),
                known_inner.keys().cloned().collect(),
            ));
        }
    }
    None
}

/// Sets the dotted `path` of `target` to the same path's value in `source`.
fn copy_key(target: &mut serde_json::Value, source: &serde_json::Value, path: &str) {
    let mut from = source;
    let mut to = target;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let Some(value) = from.get(*part) else { return };
        from = value;
        if i + 1 == parts.len() {
            to[*part] = from.clone();
        } else {
            to = &mut to[*part];
        }
    }
}

impl TrainArgs {
    /// Resolves the flags (over `--config`'s file when one is given) into a run
    /// configuration, every value checked ([`RunConfig::check`]).
    pub fn resolve(&self) -> Result<RunConfig, String> {
        let cfg = match &self.config {
            Some(path) => self.resolve_over_file(path)?,
            None => self.resolve_flags()?,
        };
        cfg.check()?;
        Ok(cfg)
    }

    /// The configuration of `--config FILE` with the flags given on the command line
    /// applied over it. Keys the file leaves out take the flags' defaults; a world
    /// left out is `--world`'s preset of the resolved world seed; sizes left out
    /// follow the preset; the run directory left out is the default for the resolved
    /// room, model and seed; recorded files (graph, word vectors, scenes) are read
    /// again and must still hold what the file recorded.
    fn resolve_over_file(&self, path: &Path) -> Result<RunConfig, String> {
        let named = |error: String| format!("config file {}: {error}", path.display());
        let mut file = read_config_file(path)?;
        // A run's config.json is a valid config file: its provenance is that run's
        // (the new run records its own, in `new_or_resumed`).
        if let Some(keys) = file.as_object_mut() {
            keys.remove("provenance");
        }
        let flags = serde_json::to_value(self.resolve_flags()?).map_err(|e| e.to_string())?;
        if let Some((key, known)) = unknown_key(&file, &flags) {
            return Err(named(format!(
                "unknown key '{key}' (known here: {})",
                known.join(", ")
            )));
        }
        let mut merged = flags.clone();
        for (key, value) in file.as_object().into_iter().flatten() {
            match (value.as_object(), PARTIAL_OBJECTS.contains(&key.as_str())) {
                (Some(inner), true) => {
                    for (inner_key, inner_value) in inner {
                        merged[key][inner_key] = inner_value.clone();
                    }
                }
                _ => merged[key] = value.clone(),
            }
        }
        let given = |id: &str| self.given.contains(id);
        for (id, keys) in FLAG_KEYS {
            if given(id) {
                for key in *keys {
                    copy_key(&mut merged, &flags, key);
                }
            }
        }
        let in_file = |key: &str| file.get(key).is_some();
        let world_seed = merged["world_seed"].as_u64().unwrap_or(self.world_seed);
        if !in_file("world") && !given("world") && !given("world_file") {
            let world = WorldConfig::of_version(self.world, world_seed);
            merged["world"] = serde_json::to_value(world).map_err(|e| e.to_string())?;
        }
        // A new run: the supervisor gives it a run id of its own.
        merged["runtime"]["run_id"] = serde_json::Value::String(String::new());
        let mut cfg: RunConfig = serde_path_to_error::deserialize(&merged)
            .map_err(|error| named(format!("key '{}': {}", error.path(), error.inner())))?;
        if !in_file("sizes") && !given("preset") {
            cfg.sizes = cfg.preset.sizes();
        }
        if !in_file("run_dir") && !given("run_dir") {
            cfg.run_dir = default_run_dir(cfg.room, cfg.model, cfg.with_stop, cfg.seed);
        }
        if !given("graph_file")
            && let Some(recorded) = &cfg.graph_file
        {
            recorded.load().map_err(named)?;
        }
        if !given("word_vectors")
            && let Some(recorded) = &cfg.word_vectors
        {
            recorded.load().map_err(named)?;
        }
        if !given("scenes")
            && let Some(recorded) = &cfg.scenes
        {
            let library = recorded.load(&cfg.world).map_err(named)?;
            library
                .check_trainable(cfg.room, &cfg.world)
                .map_err(|e| named(e.to_string()))?;
        }
        cfg.check().map_err(named)?;
        Ok(cfg)
    }

    /// Resolves the flags alone into a run configuration (derived values computed
    /// here, once).
    fn resolve_flags(&self) -> Result<RunConfig, String> {
        let args = self;
        let model = args.model;
        let run_dir = args
            .run_dir
            .clone()
            .unwrap_or_else(|| default_run_dir(args.room, model, args.stop, args.seed));
        let world = world_config(args.world, args.world_file.as_deref(), args.world_seed)?;
        let scenes = args
            .scenes
            .as_deref()
            .map(|dir| runtime::run_config::SceneFilesRef::record(dir, args.room, &world))
            .transpose()?;
        Ok(RunConfig {
            room: args.room,
            model,
            preset: args.preset,
            sizes: args.preset.sizes(),
            frames: args.frames,
            envs: args.envs,
            rollout: args.rollout,
            with_stop: args.stop,
            seed: args.seed,
            world_seed: args.world_seed,
            world,
            learning_rate: args.lr,
            start_curriculum_frames: args.start_curriculum_frames,
            return_mode: args.returns,
            hyperparameters: args.hyperparameters.resolve()?,
            graph: args.graph,
            graph_file: args
                .graph_file
                .as_deref()
                .map(runtime::run_config::GraphFileRef::record)
                .transpose()?,
            word_vectors: args
                .word_vectors
                .as_deref()
                .map(runtime::run_config::WordVectorsRef::record)
                .transpose()?,
            scenes,
            run_dir,
            log_every_s: args.log_every,
            learner_threads: args.learner_threads,
            runtime: runtime::run_config::RuntimeConfig::default(),
            provenance: None,
        })
    }
}

/// The configuration of a training run: a new run's from `args` (refusing a directory
/// that already holds a run), or with `resume` that directory's own `config.json`
/// (the flags are then ignored), with the run directory's lock taken for `command`
/// (the trainer's name in the lock file) before anything is read there or written:
/// a directory another trainer or evaluator holds is refused, naming its pid. Used by
/// both trainers; the caller holds the lock for the run's life.
pub fn new_or_resumed(
    args: &TrainArgs,
    resume: Option<&Path>,
    command: &str,
) -> anyhow::Result<(RunConfig, RunLock)> {
    use anyhow::Context;
    match resume {
        Some(dir) => {
            let run_dir = RunDir::new(dir);
            if !run_dir.has_config() {
                anyhow::bail!(
                    "cannot resume {}: it holds no run (no config.json)",
                    dir.display()
                );
            }
            let lock = RunLock::acquire(&run_dir, command)?;
            let mut cfg = run_dir
                .read_config()
                .with_context(|| format!("cannot resume {}", dir.display()))?;
            cfg.run_dir = dir.to_path_buf();
            cfg.check().map_err(|error| {
                anyhow::anyhow!("cannot resume {}: config.json: {error}", dir.display())
            })?;
            // A run recorded before provenance was keeps none: its start is unknown.
            if let Some(provenance) = &mut cfg.provenance {
                provenance
                    .resumed_by
                    .push(crate::provenance::this_process());
            }
            Ok((cfg, lock))
        }
        None => {
            let mut cfg = args.resolve().map_err(anyhow::Error::msg)?;
            cfg.provenance = Some(runtime::run_config::RunProvenance {
                created_by: crate::provenance::this_process(),
                resumed_by: Vec::new(),
            });
            let run_dir = RunDir::new(&cfg.run_dir);
            let lock = RunLock::acquire(&run_dir, command)?;
            if run_dir.has_config() {
                anyhow::bail!(
                    "{} already holds a run: pass --resume {} to continue it, or choose another --run-dir",
                    cfg.run_dir.display(),
                    cfg.run_dir.display()
                );
            }
            Ok((cfg, lock))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        train: TrainArgs,
    }

    fn resolve(flags: &[&str]) -> Result<RunConfig, String> {
        let argv = std::iter::once("train").chain(flags.iter().copied());
        Cli::try_parse_from(argv)
            .map_err(|e| e.to_string())?
            .train
            .resolve()
    }

    #[test]
    fn the_help_shows_each_default_from_the_value_training_uses() {
        use clap::CommandFactory;
        let help = Cli::command().render_long_help().to_string();
        let h = Hyperparameters::default();
        for (flag, value) in [
            ("--gamma", h.gamma),
            ("--rmsprop-eps", h.rmsprop_eps),
            ("--max-grad-norm", h.max_grad_norm),
            (
                "--lr",
                learning::optim::RmsPropConfig::paper(0).learning_rate,
            ),
        ] {
            let entry = help
                .split("\n\n")
                .find(|entry| entry.trim_start().starts_with(&format!("{flag} <")))
                .unwrap_or_else(|| panic!("{flag} is not in the help:\n{help}"));
            assert!(
                entry.contains(&format!("[default: {value}]")),
                "{flag}'s help does not show {value}: {entry}"
            );
        }
        let defaults = HyperparameterArgs::default().resolve().unwrap();
        assert_eq!(
            defaults, h,
            "the programmatic default is the flags' default"
        );
    }

    #[test]
    fn every_hyperparameter_reaches_config_json_and_the_learner() {
        let cfg = resolve(&[]).unwrap();
        assert_eq!(cfg.hyperparameters, Hyperparameters::default());
        let cfg = resolve(&[
            "--gamma",
            "0.95",
            "--entropy-coef",
            "0.02",
            "--max-grad-norm",
            "10",
        ])
        .unwrap();
        let json: serde_json::Value = serde_json::to_value(&cfg).unwrap();
        let h = &json["hyperparameters"];
        assert_eq!(h["gamma"], 0.95);
        assert_eq!(h["entropy_coef"], 0.02);
        assert_eq!(h["value_coef"], 0.5);
        assert_eq!(h["rmsprop_alpha"], 0.99);
        for key in ["rho_bar", "c_bar", "rmsprop_eps", "max_grad_norm"] {
            assert!(h[key].is_number(), "{key} recorded");
        }
        let learner = crate::train::common::learner_config(&cfg);
        assert_eq!(learner.loss.gamma, 0.95);
        assert_eq!(learner.loss.entropy_coef, 0.02);
        assert_eq!(learner.optimizer.max_grad_norm, 10.0);
        assert_eq!(learner.optimizer.total_frames, cfg.frames);
        // A config.json written before the constants were recorded reads as the defaults.
        let mut old = json.clone();
        old.as_object_mut().unwrap().remove("hyperparameters");
        let old: RunConfig = serde_json::from_value(old).unwrap();
        assert_eq!(old.hyperparameters, Hyperparameters::default());
    }

    #[test]
    fn a_graph_file_is_recorded_used_and_checked_when_the_model_is_built() {
        use sim::catalog::names::{CoffeeMachine, Mug, Sink};
        use sim::graph::KnowledgeGraph;
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let path = dir.join("graph.json");
        let graph = KnowledgeGraph::from_edges([(Mug, CoffeeMachine)]).unwrap();
        graph.save_json(&path).unwrap();

        let flags = ["--model", "gcn", "--graph", "drop-edges:0.5"];
        let cfg =
            resolve(&[&flags[..], &["--graph-file", path.to_str().unwrap()]].concat()).unwrap();
        let recorded = cfg.graph_file.clone().expect("recorded");
        assert!(recorded.path.is_absolute(), "{recorded:?}");
        assert_eq!(recorded.checksum.len(), 16);
        assert!(runtime::setup::model_for_run(&cfg).is_ok());
        // Its runs get rows of their own in the tables.
        assert_eq!(
            crate::eval::command::config_method_name(&cfg),
            "GCN drop-edges:0.5 (graph.json)"
        );
        // The same graph written differently is the same graph.
        let compact: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        std::fs::write(&path, compact.to_string()).unwrap();
        assert!(runtime::setup::model_for_run(&cfg).is_ok());
        // Another graph in its place is refused, naming the file.
        KnowledgeGraph::from_edges([(Mug, Sink)])
            .unwrap()
            .save_json(&path)
            .unwrap();
        let err = format!("{:#}", runtime::setup::model_for_run(&cfg).unwrap_err());
        assert!(err.contains("holds another graph"), "{err}");
        assert!(err.contains("graph.json"), "{err}");
        // A file that is not a graph stops training before it starts.
        std::fs::write(&path, "{\"nodes\": 3}").unwrap();
        let err = resolve(&["--graph-file", path.to_str().unwrap()]).unwrap_err();
        assert!(err.contains("graph.json"), "{err}");
        let err = resolve(&["--graph-file", "/nonexistent/graph.json"]).unwrap_err();
        assert!(err.contains("/nonexistent/graph.json"), "{err}");
    }

    #[test]
    fn word_vectors_of_any_dimension_are_recorded_used_and_checked() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let mut words: Vec<String> = sim::catalog::Class::categories()
            .flat_map(|c| sim::wordvec::split_class_name(c.name()))
            .collect();
        words.sort();
        words.dedup();
        // A fastText-style file: header "count dim", 3-d vectors, one extra word.
        let write = |skip: Option<&str>, first: f32, extra: f32| {
            let kept: Vec<&String> = words.iter().filter(|w| Some(w.as_str()) != skip).collect();
            let mut text = format!("{} 3\n", kept.len() + 1);
            for (i, word) in kept.iter().enumerate() {
                let v = if i == 0 { first } else { i as f32 * 0.01 };
                text.push_str(&format!("{word} {v} 0.5 -0.25\n"));
            }
            text.push_str(&format!("zebra {extra} 1 1\n"));
            let path = dir.join("words.vec");
            std::fs::write(&path, text).unwrap();
            path
        };
        let path = write(None, 0.3, 0.0);
        let cfg = resolve(&["--model", "gcn", "--word-vectors", path.to_str().unwrap()]).unwrap();
        let recorded = cfg.word_vectors.clone().expect("recorded");
        assert_eq!(recorded.dim, 3);
        let model = runtime::setup::model_for_run(&cfg).unwrap();
        assert_eq!(model.dims().word_dim, 3);
        let model_words = |cfg: &RunConfig| {
            let knowledge = runtime::setup::Knowledge::of_run(cfg);
            runtime::setup::model_constants(&knowledge, cfg.world.detectors)
                .unwrap()
                .node_words
        };
        let words_at_start = model_words(&cfg);
        // The categories' vectors are resolved once, into config.json: the model is
        // built from the recorded table, so the source file may change or go.
        let table = recorded.table.clone().expect("the table is recorded");
        assert_eq!(table.len(), sim::catalog::NUM_CATEGORIES);
        let first = sim::catalog::Class::categories().next().unwrap().name();
        assert!(table[0].starts_with(&format!("{first} ")), "{}", table[0]);
        assert_eq!(recorded.source.as_ref().expect("source").bytes, {
            std::fs::metadata(&path).unwrap().len()
        });
        write(None, 0.7, 9.0);
        assert_eq!(model_words(&cfg), words_at_start);
        std::fs::remove_file(&path).unwrap();
        assert_eq!(model_words(&cfg), words_at_start);
        // A table edited by hand is refused, naming where it is.
        let mut edited = cfg.clone();
        let tables = edited
            .word_vectors
            .as_mut()
            .unwrap()
            .table
            .as_mut()
            .unwrap();
        tables[5] = tables[5].replacen(" ", " 1", 1);
        let err = format!("{:#}", runtime::setup::model_for_run(&edited).unwrap_err());
        assert!(
            err.contains("other word vectors") && err.contains("word_vectors.table"),
            "{err}"
        );
        // A run recorded before tables were reads the file, and checks it.
        let mut old = cfg.clone();
        old.word_vectors.as_mut().unwrap().table = None;
        write(None, 0.3, 9.0);
        assert!(runtime::setup::model_for_run(&old).is_ok());
        write(None, 0.7, 9.0);
        let err = format!("{:#}", runtime::setup::model_for_run(&old).unwrap_err());
        assert!(
            err.contains("other word vectors") && err.contains("words.vec"),
            "{err}"
        );
        // A category word missing from the file: named with the file, before training.
        let missing = words
            .iter()
            .find(|w| w.as_str() == "coffee")
            .unwrap()
            .clone();
        let path = write(Some(&missing), 0.3, 0.0);
        let err = resolve(&["--word-vectors", path.to_str().unwrap()]).unwrap_err();
        assert!(
            err.contains("'coffee'") && err.contains("CoffeeMachine") && err.contains("words.vec"),
            "{err}"
        );
    }

    /// Resolves `flags` the way the binary does: the typed flags recorded as given.
    fn resolve_given(flags: &[&str]) -> Result<RunConfig, String> {
        use clap::{CommandFactory, FromArgMatches};
        let argv = std::iter::once("train").chain(flags.iter().copied());
        let matches = Cli::command()
            .try_get_matches_from(argv)
            .map_err(|e| e.to_string())?;
        let mut train = Cli::from_arg_matches(&matches)
            .map_err(|e| e.to_string())?
            .train;
        train.given = GivenFlags::from_matches(&matches);
        train.resolve()
    }

    /// A test's own directory (tempfile's, removed when it drops).
    struct TempDir(tempfile::TempDir);
    impl TempDir {
        fn new(name: &str) -> TempDir {
            let prefix = format!("priornav-{name}-");
            TempDir(tempfile::Builder::new().prefix(&prefix).tempdir().unwrap())
        }
        fn write(&self, name: &str, text: &str) -> String {
            let path = self.0.path().join(name);
            std::fs::write(&path, text).unwrap();
            path.to_str().unwrap().to_string()
        }
    }

    #[test]
    fn every_training_flag_says_which_config_keys_it_sets() {
        use clap::CommandFactory;
        let command = Cli::command();
        let config = serde_json::to_value(resolve(&[]).unwrap()).unwrap();
        for arg in command.get_arguments() {
            let id = arg.get_id().as_str();
            if ["config", "help"].contains(&id) {
                continue;
            }
            let keys = FLAG_KEYS
                .iter()
                .find(|(flag, _)| *flag == id)
                .unwrap_or_else(|| panic!("--{id} is missing from FLAG_KEYS"))
                .1;
            for key in keys {
                let mut value = &config;
                for part in key.split('.') {
                    value = value
                        .get(part)
                        .unwrap_or_else(|| panic!("--{id} names '{key}', not in config.json"));
                }
            }
        }
    }

    #[test]
    fn a_run_config_is_a_valid_config_file_and_flags_override_it() {
        let dir = TempDir::new("config-file");
        let original = resolve(&[
            "--room",
            "bathroom",
            "--model",
            "a3c",
            "--frames",
            "12345",
            "--gamma",
            "0.9",
            "--world-seed",
            "77",
            "--run-dir",
            "runs/x",
        ])
        .unwrap();
        // As a run's config.json is written: with the provenance of the run that made
        // it, which is that run's, not the copy's.
        let mut recorded = original.clone();
        recorded.provenance = Some(runtime::run_config::RunProvenance {
            created_by: crate::provenance::this_process(),
            resumed_by: Vec::new(),
        });
        let path = dir.write(
            "config.json",
            &serde_json::to_string_pretty(&recorded).unwrap(),
        );
        let copy = resolve_given(&["--config", &path, "--run-dir", "runs/y"]).unwrap();
        assert_eq!(
            copy.provenance, None,
            "resolving never invents a provenance"
        );
        assert_eq!(
            RunConfig {
                run_dir: original.run_dir.clone(),
                ..copy.clone()
            },
            original
        );
        assert_eq!(copy.run_dir, PathBuf::from("runs/y"));
        // A typed flag wins over the file; a flag left at its default does not.
        let over = resolve_given(&[
            "--config",
            &path,
            "--frames",
            "500",
            "--entropy-coef",
            "0.03",
        ])
        .unwrap();
        assert_eq!(over.frames, 500);
        assert_eq!(over.hyperparameters.entropy_coef, 0.03);
        assert_eq!(over.hyperparameters.gamma, 0.9, "the file's value stays");
        assert_eq!(over.room, RoomType::Bathroom);
        assert_eq!(over.world_seed, 77);
    }

    #[test]
    fn a_partial_toml_file_fills_the_rest_with_defaults() {
        let dir = TempDir::new("config-toml");
        let path = dir.write(
            "run.toml",
            "room = \"bedroom\"\nseed = 4\nworld_seed = 9\npreset = \"paper\"\n\n\
             [hyperparameters]\nvalue_coef = 0.25\n",
        );
        let cfg = resolve_given(&["--config", &path]).unwrap();
        let defaults = resolve(&[]).unwrap();
        assert_eq!(cfg.room, RoomType::Bedroom);
        assert_eq!(cfg.hyperparameters.value_coef, 0.25);
        assert_eq!(cfg.hyperparameters.gamma, defaults.hyperparameters.gamma);
        assert_eq!(cfg.sizes, Preset::Paper.sizes(), "sizes follow the preset");
        assert_eq!(
            cfg.world,
            WorldConfig::v2(9),
            "the world follows the world seed"
        );
        assert_eq!(cfg.run_dir, PathBuf::from("runs/bedroom-gcn-s4"));
        assert_eq!(cfg.frames, defaults.frames);
    }

    #[test]
    fn a_run_without_local_actors_needs_a_listening_address() {
        let dir = TempDir::new("config-listen");
        let alone = dir.write("alone.json", r#"{"runtime": {"actors": 0}}"#);
        let err = resolve_given(&["--config", &alone]).unwrap_err();
        assert!(err.contains("0 only with --listen"), "{err}");
        let remote_only = dir.write(
            "remote.json",
            r#"{"runtime": {"actors": 0, "listen": "tcp/127.0.0.1:7447"}}"#,
        );
        let cfg = resolve_given(&["--config", &remote_only]).unwrap();
        assert_eq!(cfg.runtime.actors, 0);
        assert_eq!(cfg.runtime.listen.as_deref(), Some("tcp/127.0.0.1:7447"));
    }

    #[test]
    fn actor_gradients_are_refused_with_remote_actors_and_kept_in_the_config() {
        let dir = TempDir::new("config-actor-gradients");
        let both = dir.write(
            "both.json",
            r#"{"runtime": {"actor_gradients": true, "listen": "tcp/127.0.0.1:7447"}}"#,
        );
        let err = resolve_given(&["--config", &both]).unwrap_err();
        assert!(
            err.contains("runtime.actor_gradients") && err.contains("--listen"),
            "{err}"
        );
        let local = dir.write("local.json", r#"{"runtime": {"actor_gradients": true}}"#);
        let cfg = resolve_given(&["--config", &local]).unwrap();
        assert!(cfg.runtime.actor_gradients);
        // Absent (an older config.json): the learner computes the gradients.
        let older = dir.write("older.json", r#"{"runtime": {"actors": 2}}"#);
        assert!(
            !resolve_given(&["--config", &older])
                .unwrap()
                .runtime
                .actor_gradients
        );
    }

    #[test]
    fn bad_config_files_are_refused_naming_the_key() {
        let dir = TempDir::new("config-bad");
        for (name, text, expected) in [
            (
                "a.json",
                r#"{"frames": 10, "fraems": 3}"#,
                "unknown key 'fraems'",
            ),
            (
                "b.json",
                r#"{"hyperparameters": {"gama": 0.9}}"#,
                "unknown key 'hyperparameters.gama'",
            ),
            (
                "c.json",
                r#"{"envs": 0}"#,
                "envs (--envs) must be in 1..=4096, got 0",
            ),
            ("d.json", r#"{"envs": "four"}"#, "key 'envs'"),
            (
                "e.json",
                r#"{"runtime": {"actors": 9}}"#,
                "runtime.actors (--actors; 0 only with --listen) must be in 1..=8, got 9",
            ),
            ("f.json", r#"{"frames": 10"#, "is not valid JSON"),
            ("g.toml", "frames = ", "is not valid TOML"),
            ("h.json", "[1, 2]", "must hold an object"),
            ("i.json", r#"{"world": {"version": "v2"}}"#, "key 'world'"),
        ] {
            let path = dir.write(name, text);
            let err = resolve_given(&["--config", &path]).unwrap_err();
            assert!(err.contains(expected), "{name}: {err}");
            assert!(err.contains(name), "{name} names the file: {err}");
        }
        let err = resolve_given(&["--config", "/nonexistent/run.toml"]).unwrap_err();
        assert!(err.contains("/nonexistent/run.toml"), "{err}");
    }

    #[test]
    fn out_of_range_hyperparameters_are_named() {
        for (flags, named) in [
            (
                ["--gamma", "1.5"],
                "hyperparameters.gamma (--gamma) must be in (0, 1]",
            ),
            (
                ["--rmsprop-alpha", "1"],
                "(--rmsprop-alpha) must be in [0, 1)",
            ),
            (["--entropy-coef", "NaN"], "(--entropy-coef) must be >= 0"),
            (["--max-grad-norm", "0"], "(--max-grad-norm) must be > 0"),
            (["--envs", "0"], "envs (--envs) must be in 1..=4096, got 0"),
            (["--frames", "0"], "frames (--frames) must be at least 1"),
            (
                ["--lr", "0"],
                "learning_rate (--lr) must be a positive number",
            ),
            (
                ["--log-every", "NaN"],
                "log_every_s (--log-every) must be a number >= 0",
            ),
        ] {
            let err = resolve(&flags).unwrap_err();
            assert!(err.contains(named), "{err}");
        }
    }
}
