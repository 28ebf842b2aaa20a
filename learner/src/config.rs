//! The run configuration: every hyperparameter declared once, with the doc comment
//! that is its `--help` text, saved as `config.json` in every run directory.

use clap::Args;
use shared::loss::ReturnMode;
use shared::model::ModelKind;
use shared::run_config::Hyperparameters;
use sim::RoomType;
use sim::graph::GraphVariant;
use sim::world::{WorldConfig, WorldVersion};
use std::path::{Path, PathBuf};

pub use shared::run_config::{Preset, RunConfig};

/// Command-line spelling of [`ModelKind`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// The A3C baseline (no graph).
    A3c,
    /// Control: A3C with the target's word vector zeroed.
    A3cBlind,
    /// Control: A3C plus the detector scores into the joint layer, no graph.
    A3cScores,
    /// A3C plus the GCN over the knowledge graph (the paper's model).
    Gcn,
}

impl From<ModelArg> for ModelKind {
    fn from(m: ModelArg) -> ModelKind {
        match m {
            ModelArg::A3c => ModelKind::A3c,
            ModelArg::A3cBlind => ModelKind::A3cBlind,
            ModelArg::A3cScores => ModelKind::A3cScores,
            ModelArg::Gcn => ModelKind::Gcn,
        }
    }
}

/// Command-line spelling of [`ReturnMode`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReturnArg {
    /// V-trace targets (IMPALA), correcting for policy lag.
    Vtrace,
    /// Plain n-step returns (A3C).
    Nstep,
}

impl From<ReturnArg> for ReturnMode {
    fn from(r: ReturnArg) -> ReturnMode {
        match r {
            ReturnArg::Vtrace => ReturnMode::VTrace,
            ReturnArg::Nstep => ReturnMode::NStep,
        }
    }
}

/// The loss's and RMSProp's constants; each flag left out keeps A3C's / the paper's
/// value (`shared::run_config::Hyperparameters::default`), and config.json records
/// them all.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct HyperparameterArgs {
    /// Discount γ [default: 0.99].
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Entropy bonus coefficient [default: 0.01].
    #[arg(long)]
    pub entropy_coef: Option<f64>,
    /// Value loss coefficient [default: 0.5].
    #[arg(long)]
    pub value_coef: Option<f64>,
    /// V-trace ρ̄ [default: 1].
    #[arg(long)]
    pub rho_bar: Option<f64>,
    /// V-trace c̄ [default: 1].
    #[arg(long)]
    pub c_bar: Option<f64>,
    /// RMSProp decay α [default: 0.99].
    #[arg(long)]
    pub rmsprop_alpha: Option<f64>,
    /// RMSProp ε, added to sqrt(v) [default: 0.1].
    #[arg(long)]
    pub rmsprop_eps: Option<f64>,
    /// Global gradient-norm clip [default: 40].
    #[arg(long)]
    pub max_grad_norm: Option<f64>,
}

impl HyperparameterArgs {
    /// The defaults with the flags given applied, checked.
    pub fn resolve(&self) -> Result<Hyperparameters, String> {
        let d = Hyperparameters::default();
        let h = Hyperparameters {
            gamma: self.gamma.unwrap_or(d.gamma),
            entropy_coef: self.entropy_coef.unwrap_or(d.entropy_coef),
            value_coef: self.value_coef.unwrap_or(d.value_coef),
            rho_bar: self.rho_bar.unwrap_or(d.rho_bar),
            c_bar: self.c_bar.unwrap_or(d.c_bar),
            rmsprop_alpha: self.rmsprop_alpha.unwrap_or(d.rmsprop_alpha),
            rmsprop_eps: self.rmsprop_eps.unwrap_or(d.rmsprop_eps),
            max_grad_norm: self.max_grad_norm.unwrap_or(d.max_grad_norm),
        };
        h.check()?;
        Ok(h)
    }
}

/// The world of `--world VERSION` or, when given, of `--world-file FILE`.
pub fn world_config(
    version: WorldVersion,
    file: Option<&std::path::Path>,
    world_seed: u64,
) -> Result<WorldConfig, String> {
    match file {
        Some(path) => WorldConfig::load(path).map_err(|e| e.to_string()),
        None => Ok(WorldConfig::of_version(version, world_seed)),
    }
}

/// `--world v1|v2`.
pub fn parse_world(text: &str) -> Result<WorldVersion, String> {
    WorldVersion::parse(text).ok_or_else(|| format!("unknown world '{text}' (v1 or v2)"))
}

pub fn parse_room(text: &str) -> Result<RoomType, String> {
    RoomType::parse(text).ok_or_else(|| {
        format!("unknown room type '{text}' (kitchen, living_room, bedroom, bathroom)")
    })
}

fn parse_graph(text: &str) -> Result<GraphVariant, String> {
    text.parse::<GraphVariant>().map_err(|e| e.to_string())
}

/// Flags shared by every way of training (serial now; multi-process later).
#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    /// Room type to train on (one model per room type, as in the paper).
    #[arg(long, default_value = "kitchen", value_parser = parse_room)]
    pub room: RoomType,
    /// Network: the A3C baseline or the GCN scene-priors model.
    #[arg(long, value_enum, default_value_t = ModelArg::Gcn)]
    pub model: ModelArg,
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
    /// drawn per world seed, starts at least 5 actions away) or v1 (the first world).
    #[arg(long, default_value = "v2", value_parser = parse_world)]
    pub world: WorldVersion,
    /// A world definition as JSON (the `world` object of a run's config.json, every
    /// field; docs/WORLD.md) instead of --world's preset: to try other recognition
    /// ranges, start distances or appearances.
    #[arg(long, conflicts_with = "world")]
    pub world_file: Option<PathBuf>,
    /// Initial RMSProp learning rate, decayed linearly to 0 over the run (paper: 7e-4).
    #[arg(long, default_value_t = 7e-4)]
    pub lr: f64,
    /// Value targets: V-trace or plain n-step returns.
    #[arg(long, value_enum, default_value_t = ReturnArg::Vtrace)]
    pub returns: ReturnArg,
    #[command(flatten)]
    pub hyperparameters: HyperparameterArgs,
    /// Knowledge graph: mined, drop-nodes:F, drop-edges:F, full, random[:SEED]; the
    /// ablations apply to --graph-file's graph when one is given.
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
    /// Run directory (config.json, metrics.csv, checkpoints/); default runs/<room>-<model>-s<seed>.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Seconds between progress lines.
    #[arg(long, default_value_t = 5.0)]
    pub log_every: f64,
    /// Threads for the learner's large matrix products. 1 by default: on 2 cores the
    /// compact model trains ~1.9x faster single-threaded (rayon fork-join overhead
    /// outweighs the split; measured with `learner train --serial`, 60k frames).
    #[arg(long, default_value_t = 1)]
    pub learner_threads: usize,
}

impl TrainArgs {
    /// Resolves flags into a run configuration (derived values computed here, once).
    pub fn resolve(&self) -> Result<RunConfig, String> {
        let args = self;
        if args.envs == 0 || args.rollout == 0 {
            return Err("--envs and --rollout must be at least 1".into());
        }
        if !(args.lr.is_finite() && args.lr > 0.0) {
            return Err(format!("--lr must be a positive number, got {}", args.lr));
        }
        let model: ModelKind = args.model.into();
        let run_dir = args.run_dir.clone().unwrap_or_else(|| {
            PathBuf::from("runs").join(format!(
                "{}-{}{}-s{}",
                args.room.slug(),
                model.slug(),
                if args.stop { "-stop" } else { "" },
                args.seed
            ))
        });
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
            world: world_config(args.world, args.world_file.as_deref(), args.world_seed)?,
            learning_rate: args.lr,
            return_mode: args.returns.into(),
            hyperparameters: args.hyperparameters.resolve()?,
            graph: args.graph,
            graph_file: args
                .graph_file
                .as_deref()
                .map(shared::run_config::GraphFileRef::record)
                .transpose()?,
            word_vectors: args
                .word_vectors
                .as_deref()
                .map(shared::run_config::WordVectorsRef::record)
                .transpose()?,
            run_dir,
            log_every_s: args.log_every,
            learner_threads: args.learner_threads.max(1),
            runtime: shared::run_config::RuntimeConfig::default(),
        })
    }
}

/// The configuration of a training run: a new run's from `args` (refusing a directory
/// that already holds a run), or with `resume` that directory's own `config.json`
/// (the flags are then ignored). Used by both trainers.
pub fn new_or_resumed(args: &TrainArgs, resume: Option<&Path>) -> anyhow::Result<RunConfig> {
    use anyhow::Context;
    match resume {
        Some(dir) => {
            let mut cfg = shared::run_dir::read_config(dir)
                .with_context(|| format!("cannot resume {}", dir.display()))?;
            cfg.run_dir = dir.to_path_buf();
            Ok(cfg)
        }
        None => {
            let cfg = args.resolve().map_err(anyhow::Error::msg)?;
            if cfg.run_dir.join("config.json").exists() {
                anyhow::bail!(
                    "{} already holds a run: pass --resume {} to continue it, or choose another --run-dir",
                    cfg.run_dir.display(),
                    cfg.run_dir.display()
                );
            }
            Ok(cfg)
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
        let learner = crate::serial::learner_config(&cfg);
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
        let dir = std::env::temp_dir().join(format!("priornav-graph-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        struct Cleanup(PathBuf);
        impl Drop for Cleanup {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let _cleanup = Cleanup(dir.clone());
        let path = dir.join("graph.json");
        let graph = KnowledgeGraph::from_edges([(Mug, CoffeeMachine)]).unwrap();
        graph.save_json(&path).unwrap();

        let flags = ["--model", "gcn", "--graph", "drop-edges:0.5"];
        let cfg =
            resolve(&[&flags[..], &["--graph-file", path.to_str().unwrap()]].concat()).unwrap();
        let recorded = cfg.graph_file.clone().expect("recorded");
        assert!(recorded.path.is_absolute(), "{recorded:?}");
        assert_eq!(recorded.checksum.len(), 16);
        assert!(shared::setup::model_for_run(&cfg).is_ok());
        // Its runs get rows of their own in the tables.
        assert_eq!(
            crate::evaluate_run::config_method_name(&cfg),
            "GCN drop-edges:0.5 (graph.json)"
        );
        // The same graph written differently is the same graph.
        let compact: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        std::fs::write(&path, compact.to_string()).unwrap();
        assert!(shared::setup::model_for_run(&cfg).is_ok());
        // Another graph in its place is refused, naming the file.
        KnowledgeGraph::from_edges([(Mug, Sink)])
            .unwrap()
            .save_json(&path)
            .unwrap();
        let err = format!("{:#}", shared::setup::model_for_run(&cfg).unwrap_err());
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
        let dir = std::env::temp_dir().join(format!("priornav-words-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        struct Cleanup(PathBuf);
        impl Drop for Cleanup {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let _cleanup = Cleanup(dir.clone());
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
        let model = shared::setup::model_for_run(&cfg).unwrap();
        assert_eq!(model.dims().word_dim, 3);
        // Another word of the file may change; a category's vector may not.
        write(None, 0.3, 9.0);
        assert!(shared::setup::model_for_run(&cfg).is_ok());
        write(None, 0.7, 9.0);
        let err = format!("{:#}", shared::setup::model_for_run(&cfg).unwrap_err());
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

    #[test]
    fn out_of_range_hyperparameters_are_named() {
        for (flags, named) in [
            (["--gamma", "1.5"], "--gamma must be in (0, 1]"),
            (
                ["--rmsprop-alpha", "1"],
                "--rmsprop-alpha must be in [0, 1)",
            ),
            (["--entropy-coef", "NaN"], "--entropy-coef must be >= 0"),
            (["--max-grad-norm", "0"], "--max-grad-norm must be > 0"),
        ] {
            let err = resolve(&flags).unwrap_err();
            assert!(err.contains(named), "{err}");
        }
    }
}
