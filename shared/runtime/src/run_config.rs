//! The resolved configuration of a training run, as saved in `config.json` in every
//! run directory. One source of truth: the learner writes it, actors and evaluation
//! read it, so every process builds the same environments and model.

use learning::loss::{LossConfig, ReturnMode};
use learning::model::{ModelKind, ModelSizes};
use learning::optim::RmsPropConfig;
use serde::{Deserialize, Serialize};
use sim::RoomType;
use sim::graph::{GraphVariant, KnowledgeGraph};
use sim::scene_library::SceneLibrary;
use sim::world::WorldConfig;
use std::path::{Path, PathBuf};

/// Which hidden widths to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Sized for 2-core machines (see `learning::model::ModelSizes::COMPACT`).
    Compact,
    /// The paper's widths: E = 512, G = 1024, H = 512.
    Paper,
}

impl Preset {
    pub fn sizes(self) -> ModelSizes {
        match self {
            Preset::Compact => ModelSizes::COMPACT,
            Preset::Paper => ModelSizes::PAPER,
        }
    }
}

/// The resolved configuration of a run, as saved in `config.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub room: RoomType,
    pub model: ModelKind,
    pub preset: Preset,
    pub sizes: ModelSizes,
    pub frames: u64,
    pub envs: usize,
    pub rollout: usize,
    pub with_stop: bool,
    pub seed: u64,
    pub world_seed: u64,
    /// The world's definition (docs/WORLD.md). Config files written before world v2
    /// have none and are v1 runs.
    #[serde(default = "WorldConfig::v1")]
    pub world: WorldConfig,
    pub learning_rate: f64,
    /// Training episodes start closer to the target for this many learner frames,
    /// then at the world's minimum start distance
    /// ([`crate::rollout::StartCurriculum`]); 0: off. Config files written before it
    /// existed have none: off.
    #[serde(default)]
    pub start_curriculum_frames: u64,
    pub return_mode: ReturnMode,
    /// The loss's and the optimiser's constants. Config files written before they
    /// were recorded have none: those runs used the defaults.
    #[serde(default)]
    pub hyperparameters: Hyperparameters,
    pub graph: GraphVariant,
    /// The user's knowledge graph the variant applies to, when the run was trained
    /// with `--graph-file`; `None`: the built-in mined graph.
    #[serde(default)]
    pub graph_file: Option<GraphFileRef>,
    /// The user's word vectors, when the run was trained with `--word-vectors`;
    /// `None`: the shipped GloVe 6B 50-d vectors.
    #[serde(default)]
    pub word_vectors: Option<WordVectorsRef>,
    /// The user's scene directory, when the run was trained with `--scenes`; `None`:
    /// the built-in scenes generated from `world_seed`.
    #[serde(default)]
    pub scenes: Option<SceneFilesRef>,
    pub run_dir: PathBuf,
    pub log_every_s: f64,
    /// Threads of the learner's data-parallel update; 0 lets the trainer choose
    /// ([`RunConfig::update_threads`]).
    pub learner_threads: usize,
    /// Multi-process runtime settings (absent in serial runs' older config files).
    #[serde(default)]
    pub runtime: RuntimeConfig,
    /// The command and build that made the run, and each that resumed it. Config files
    /// written before it was recorded have none. Never read to build anything.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<RunProvenance>,
}

/// Where a run came from: the command that created it and those that resumed it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunProvenance {
    pub created_by: Provenance,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resumed_by: Vec<Provenance>,
}

/// The command line and the build of one process that wrote a file (config.json,
/// eval.json), as sample-factory records them: enough to rerun it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The program and its arguments, as given.
    pub command_line: Vec<String>,
    /// The working directory the command ran in (relative paths are relative to it).
    pub working_dir: PathBuf,
    /// The crate version of the binary (Cargo.toml's `version`).
    pub version: String,
    /// The git commit the binary was built from, or `unknown` outside a checkout.
    pub commit: String,
    /// Whether the checkout had uncommitted changes to the binaries' sources when it
    /// was built; `None`: unknown (no checkout).
    pub dirty: Option<bool>,
    /// `rustc --version` of the compiler that built it.
    pub rustc: String,
}

/// A knowledge graph file a run was trained with: where it was and what it held.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphFileRef {
    pub path: PathBuf,
    /// FNV-1a 64 (hex) of the graph's canonical JSON (its nodes and edges, as
    /// `KnowledgeGraph::to_json` writes them), so re-formatting the file keeps it
    /// valid and changing an edge does not.
    pub checksum: String,
}

impl GraphFileRef {
    /// Reads the graph at `path` (an error names the file and the problem) and records it.
    pub fn record(path: &std::path::Path) -> Result<GraphFileRef, String> {
        let graph = KnowledgeGraph::load_json(path).map_err(|e| e.to_string())?;
        Ok(GraphFileRef {
            // Absolute, so evaluation from another directory finds it.
            path: std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()),
            checksum: graph_checksum(&graph),
        })
    }

    /// Reads the recorded graph again; a file that is gone, unreadable or holds
    /// another graph than the run recorded is an error naming the file.
    pub fn load(&self) -> Result<KnowledgeGraph, String> {
        let graph = KnowledgeGraph::load_json(&self.path).map_err(|e| e.to_string())?;
        let checksum = graph_checksum(&graph);
        if checksum != self.checksum {
            return Err(format!(
                "{} holds another graph than the run was trained with (checksum {checksum}, \
                 the run recorded {}); restore the file or train a new run",
                self.path.display(),
                self.checksum
            ));
        }
        Ok(graph)
    }
}

/// A scene directory a run was trained with: where its manifest was and what the
/// scenes held.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFilesRef {
    /// The manifest, `scenes.json`.
    pub manifest: PathBuf,
    /// FNV-1a 64 (hex) of every scene's canonical JSON with its split, in manifest
    /// order: re-formatting a file keeps it valid; moving an object, or a scene to
    /// another split, does not.
    pub checksum: String,
}

impl SceneFilesRef {
    /// Reads the directory (or manifest) at `path` and every scene it lists, checks
    /// that a `room` model can train on them in `world`, and records them; the first
    /// problem is an error naming its file.
    pub fn record(
        path: &Path,
        room: RoomType,
        world: &WorldConfig,
    ) -> Result<SceneFilesRef, String> {
        let library = SceneLibrary::load(path, world).map_err(|e| e.to_string())?;
        library
            .check_trainable(room, world)
            .map_err(|e| e.to_string())?;
        let manifest = library.manifest_path();
        Ok(SceneFilesRef {
            manifest: std::fs::canonicalize(manifest).unwrap_or_else(|_| manifest.to_path_buf()),
            checksum: library_checksum(&library),
        })
    }

    /// Reads the recorded scenes again; a directory that is gone, holds an invalid
    /// scene, or holds other scenes than the run recorded is an error naming it.
    pub fn load(&self, world: &WorldConfig) -> Result<SceneLibrary, String> {
        let library = SceneLibrary::load(&self.manifest, world).map_err(|e| e.to_string())?;
        let checksum = library_checksum(&library);
        if checksum != self.checksum {
            return Err(format!(
                "{} lists other scenes than the run was trained with (checksum {checksum}, the \
                 run recorded {}); restore the scenes or train a new run",
                self.manifest.display(),
                self.checksum
            ));
        }
        Ok(library)
    }
}

fn library_checksum(library: &SceneLibrary) -> String {
    let mut hasher = learning::fnv::Fnv1a64::new();
    for entry in library.all() {
        hasher.write(entry.split.name().as_bytes());
        hasher.write(b"\n");
        // A scene is plain data with string keys: it always serialises.
        let json = serde_json::to_string(&entry.scene).unwrap_or_default();
        hasher.write(json.as_bytes());
        hasher.write(b"\n");
    }
    format!("{:016x}", hasher.finish())
}

/// A word-vector file a run was trained with: where it was, what it was, and the
/// categories' vectors the model reads, resolved from it once when the run was made.
/// Every process (actors, restarted actors, remote actors, evaluation) builds the
/// model from `table`, so none opens the source file again, which may be gigabytes
/// and on another host.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WordVectorsRef {
    pub path: PathBuf,
    /// Dimension of the vectors (the model's word input size).
    pub dim: usize,
    /// FNV-1a 64 (hex) of the 53 categories' vectors the model reads (f32, little
    /// endian, in node order): other words in the file may change, these may not.
    pub checksum: String,
    /// The source file as it was read. Config files written before the table was
    /// recorded have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<SourceFileRef>,
    /// The categories' vectors, one `Name v1 .. vD` line per category in node order
    /// (each value printed as the shortest decimal that reads back to the same f32).
    /// Config files written before it existed have none: those runs read `path`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<Vec<String>>,
}

/// A source file's size and checksum as a run read it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceFileRef {
    pub bytes: u64,
    /// CRC-32 (IEEE) of the whole file, 8 hex digits.
    pub crc32: String,
}

impl WordVectorsRef {
    /// Streams the file (GloVe text or fastText `.vec`, any dimension, any size),
    /// keeping only the category names' words, and records the categories' vectors;
    /// a category word missing from it is an error naming the word, the category and
    /// the file.
    pub fn record(path: &std::path::Path) -> Result<WordVectorsRef, String> {
        let started = std::time::Instant::now();
        let (words, source) =
            sim::wordvec::WordVectors::load_category_words(path).map_err(|e| e.to_string())?;
        tracing::debug!(
            path = %path.display(),
            bytes = source.bytes,
            seconds = started.elapsed().as_secs_f64(),
            "word vectors read"
        );
        let table = words.category_table().map_err(|e| e.to_string())?;
        let dim = words.dim();
        let lines = sim::catalog::Class::categories()
            .zip(table.chunks_exact(dim))
            .map(|(class, row)| {
                let mut line = class.name().to_string();
                for value in row {
                    line.push(' ');
                    line.push_str(&value.to_string());
                }
                line
            })
            .collect();
        Ok(WordVectorsRef {
            path: std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()),
            dim,
            checksum: vectors_checksum(&table),
            source: Some(SourceFileRef {
                bytes: source.bytes,
                crc32: format!("{:08x}", source.crc32),
            }),
            table: Some(lines),
        })
    }

    /// The categories' vectors `[53 * dim]`: the recorded table (a run recorded
    /// before tables were, from the recorded file), refused when they differ from
    /// the recorded checksum.
    pub fn load(&self) -> Result<Vec<f32>, String> {
        let (table, origin) = match &self.table {
            Some(lines) => (
                self.parse_table(lines)?,
                "config.json's word_vectors.table".to_string(),
            ),
            None => (
                sim::wordvec::WordVectors::load_category_words(&self.path)
                    .and_then(|(words, _)| words.category_table())
                    .map_err(|e| e.to_string())?,
                self.path.display().to_string(),
            ),
        };
        let checksum = vectors_checksum(&table);
        if checksum != self.checksum {
            return Err(format!(
                "{origin} gives the categories other word vectors than the run was trained with \
                 (checksum {checksum}, the run recorded {}); restore it or train a new run",
                self.checksum
            ));
        }
        Ok(table)
    }

    /// Reads the recorded table back: one line per category, in node order, of
    /// `dim` values.
    fn parse_table(&self, lines: &[String]) -> Result<Vec<f32>, String> {
        let bad = |why: String| format!("config.json's word_vectors.table: {why}");
        if lines.len() != sim::catalog::NUM_CATEGORIES {
            return Err(bad(format!(
                "{} lines, expected one per category ({})",
                lines.len(),
                sim::catalog::NUM_CATEGORIES
            )));
        }
        let mut table = Vec::with_capacity(lines.len() * self.dim);
        for (class, line) in sim::catalog::Class::categories().zip(lines) {
            let mut tokens = line.split_ascii_whitespace();
            if tokens.next() != Some(class.name()) {
                return Err(bad(format!(
                    "the line of {} does not start with its name",
                    class.name()
                )));
            }
            let start = table.len();
            for token in tokens {
                let value = token
                    .parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("{}: malformed number '{token}'", class.name())))?;
                table.push(value);
            }
            if table.len() - start != self.dim {
                return Err(bad(format!(
                    "{} has {} values, expected dimension {}",
                    class.name(),
                    table.len() - start,
                    self.dim
                )));
            }
        }
        Ok(table)
    }
}

fn vectors_checksum(table: &[f32]) -> String {
    let mut hasher = learning::fnv::Fnv1a64::new();
    for value in table {
        hasher.write(&value.to_le_bytes());
    }
    format!("{:016x}", hasher.finish())
}

fn graph_checksum(graph: &KnowledgeGraph) -> String {
    format!(
        "{:016x}",
        learning::fnv::Fnv1a64::hash(graph.to_json().as_bytes())
    )
}

/// The loss's and RMSProp's constants of a run (the learning rate, its linear decay
/// over `frames` and the return mode are [`RunConfig`] fields of their own).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hyperparameters {
    /// Discount γ.
    pub gamma: f64,
    /// Entropy bonus coefficient.
    pub entropy_coef: f64,
    /// Value loss coefficient, multiplying `½ (v - V)²`.
    pub value_coef: f64,
    /// V-trace ρ̄ (truncation of the importance weight in δ_t and the advantage).
    pub rho_bar: f64,
    /// V-trace c̄ (truncation of the trace-cutting weights).
    pub c_bar: f64,
    /// RMSProp's decay α of the squared-gradient average.
    pub rmsprop_alpha: f64,
    /// RMSProp's ε, added to sqrt(v).
    pub rmsprop_eps: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f64,
}

impl Default for Hyperparameters {
    /// A3C's and the paper's: [`LossConfig::default`] and [`RmsPropConfig::paper`].
    fn default() -> Hyperparameters {
        let loss = LossConfig::default();
        let rmsprop = RmsPropConfig::paper(0);
        Hyperparameters {
            gamma: loss.gamma,
            entropy_coef: loss.entropy_coef,
            value_coef: loss.value_coef,
            rho_bar: loss.rho_bar,
            c_bar: loss.c_bar,
            rmsprop_alpha: rmsprop.alpha,
            rmsprop_eps: rmsprop.eps,
            max_grad_norm: rmsprop.max_grad_norm,
        }
    }
}

impl Hyperparameters {
    /// The first value out of range, named by its config key and flag: γ in (0, 1],
    /// coefficients >= 0 and finite, ρ̄ and c̄ > 0, α in [0, 1), ε and the clip > 0.
    pub fn check(&self) -> Result<(), String> {
        let checks: [RangeCheck; 8] = [
            ("gamma", self.gamma, |v| v > 0.0 && v <= 1.0, "in (0, 1]"),
            ("entropy-coef", self.entropy_coef, |v| v >= 0.0, ">= 0"),
            ("value-coef", self.value_coef, |v| v >= 0.0, ">= 0"),
            ("rho-bar", self.rho_bar, |v| v > 0.0, "> 0"),
            ("c-bar", self.c_bar, |v| v > 0.0, "> 0"),
            (
                "rmsprop-alpha",
                self.rmsprop_alpha,
                |v| (0.0..1.0).contains(&v),
                "in [0, 1)",
            ),
            ("rmsprop-eps", self.rmsprop_eps, |v| v > 0.0, "> 0"),
            ("max-grad-norm", self.max_grad_norm, |v| v > 0.0, "> 0"),
        ];
        for (name, value, ok, range) in checks {
            if !(value.is_finite() && ok(value)) {
                let key = name.replace('-', "_");
                return Err(format!(
                    "hyperparameters.{key} (--{name}) must be {range}, got {value}"
                ));
            }
        }
        Ok(())
    }
}

/// (flag name, value, whether it is in range, the range in words).
type RangeCheck = (&'static str, f64, fn(f64) -> bool, &'static str);

/// Settings of the multi-process system (actors + learner + supervisor).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuntimeConfig {
    /// Names this run's iceoryx2 services (`priornav/<run_id>/...`), so two runs on
    /// one machine never meet. Set by the supervisor when it creates the run.
    pub run_id: String,
    /// Actor processes the supervisor starts (each owns `envs` environments).
    pub actors: usize,
    /// Trajectory messages (one per actor rollout, `envs` environments each) per update.
    pub messages_per_update: usize,
    /// Seconds between checkpoints (a final one is always written on shutdown).
    pub checkpoint_every_s: f64,
    /// Checkpoints kept in `checkpoints/` (older ones are deleted).
    pub keep_checkpoints: usize,
    /// Most actors that may ever be attached at once (sizes the shared memory).
    pub max_actors: usize,
    /// Where the learner listens for remote actors (`quic/HOST:PORT` or `tcp/HOST:PORT`,
    /// over Zenoh);
    /// `None`: local actors only. Absent in older config files.
    #[serde(default)]
    pub listen: Option<String>,
    /// Each actor computes its rollout's gradient (with the rollout's forward pass
    /// reused, as the serial trainer does) and sends it instead of the trajectory, as
    /// the paper's A3C workers do; the learner sums `messages_per_update` of them
    /// (weighted by environments) and makes one RMSProp step. `learner train
    /// --actor-gradients`; local actors only. Absent in older config files (false:
    /// the learner computes the gradients from the trajectories).
    #[serde(default)]
    pub actor_gradients: bool,
}

impl Default for RuntimeConfig {
    /// Two actors (measured best on 2 cores: one core each for the learner and for
    /// the actors' inference), one message from each per update, a checkpoint every
    /// second (written on a thread of its own, so a killed learner loses at most ~1 s
    /// of updates), the last 3 kept.
    fn default() -> Self {
        RuntimeConfig {
            run_id: String::new(),
            actors: 2,
            messages_per_update: 2,
            checkpoint_every_s: 1.0,
            keep_checkpoints: 3,
            max_actors: 8,
            listen: None,
            actor_gradients: false,
        }
    }
}

impl RuntimeConfig {
    /// The transport settings every process of this run opens the services with (the
    /// services are created by whoever comes first, so all must agree): `max_actors`
    /// from this config, queue sizes and the send timeout at their defaults.
    pub fn transport_config(&self) -> crate::transport::TransportConfig {
        crate::transport::TransportConfig {
            max_actors: self.max_actors,
            ..crate::transport::TransportConfig::default()
        }
    }
}

impl RunConfig {
    /// The threads the learner's update runs on: `learner_threads`, or with 0 the
    /// trainer's choice: 1 for the serial trainer (the evaluation protocol runs two at
    /// a time, one per core), and for the multi-process learner 2 where the machine
    /// has 2 or more cores (measured on 2 cores: the learner's forward + backward is
    /// the bottleneck, and two shards beside the actors' inference are 1.4x faster
    /// than one; docs/PERFORMANCE.md).
    pub fn update_threads(&self, multi_process: bool) -> usize {
        match self.learner_threads {
            0 if multi_process => std::thread::available_parallelism()
                .map_or(1, |n| n.get())
                .min(2),
            0 => 1,
            threads => threads,
        }
    }

    /// Every value in its range, checked before any process starts (a bad value would
    /// otherwise stop each child at start-up, over and over); the error names the
    /// config key, the flag that sets it, the allowed range and the value.
    pub fn check(&self) -> Result<(), String> {
        fn count(
            key: &str,
            flag: &str,
            value: usize,
            range: std::ops::RangeInclusive<usize>,
        ) -> Result<(), String> {
            if range.contains(&value) {
                Ok(())
            } else {
                Err(format!(
                    "{key}{flag} must be in {}..={}, got {value}",
                    range.start(),
                    range.end()
                ))
            }
        }
        fn positive(key: &str, flag: &str, value: f64) -> Result<(), String> {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "{key}{flag} must be a positive number, got {value}"
                ))
            }
        }
        if self.frames == 0 {
            return Err("frames (--frames) must be at least 1, got 0".into());
        }
        count("envs", " (--envs)", self.envs, 1..=4096)?;
        count("rollout", " (--rollout)", self.rollout, 1..=10_000)?;
        positive("learning_rate", " (--lr)", self.learning_rate)?;
        if !(self.log_every_s.is_finite() && self.log_every_s >= 0.0) {
            return Err(format!(
                "log_every_s (--log-every) must be a number >= 0 (0: after every update), got {}",
                self.log_every_s
            ));
        }
        count(
            "learner_threads",
            " (--learner-threads; 0: chosen by the trainer)",
            self.learner_threads,
            0..=1024,
        )?;
        for (key, value) in [
            ("sizes.embed", self.sizes.embed),
            ("sizes.gcn_hidden", self.sizes.gcn_hidden),
            ("sizes.joint_hidden", self.sizes.joint_hidden),
        ] {
            count(key, "", value, 1..=16_384)?;
        }
        self.hyperparameters.check()?;
        self.world.check().map_err(|e| format!("world: {e}"))?;
        let runtime = &self.runtime;
        count("runtime.max_actors", "", runtime.max_actors, 1..=64)?;
        // Without local actors the learner only makes sense when remote ones can join.
        let fewest_actors = usize::from(runtime.listen.is_none());
        count(
            "runtime.actors",
            if runtime.listen.is_none() {
                " (--actors; 0 only with --listen)"
            } else {
                " (--actors)"
            },
            runtime.actors,
            fewest_actors..=runtime.max_actors,
        )?;
        if runtime.actor_gradients && runtime.listen.is_some() {
            return Err(
                "runtime.actor_gradients (--actor-gradients) works with local actors only: \
                 remote actors (--listen) send trajectories, so train them without it"
                    .into(),
            );
        }
        count(
            "runtime.messages_per_update",
            "",
            runtime.messages_per_update,
            1..=4096,
        )?;
        positive("runtime.checkpoint_every_s", "", runtime.checkpoint_every_s)?;
        count(
            "runtime.keep_checkpoints",
            "",
            runtime.keep_checkpoints,
            1..=10_000,
        )?;
        Ok(())
    }

    /// The run's start-distance curriculum.
    pub fn start_curriculum(&self) -> crate::rollout::StartCurriculum {
        crate::rollout::StartCurriculum {
            frames: self.start_curriculum_frames,
        }
    }

    /// Frames per update in the serial trainer: every environment contributes one
    /// trajectory of T steps.
    pub fn frames_per_update(&self) -> u64 {
        (self.envs * self.rollout) as u64
    }
}
