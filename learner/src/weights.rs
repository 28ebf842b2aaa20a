//! The weights file: a trained model's parameter tensors, by name and shape, in the
//! safetensors format (docs/WEIGHTS.md), so that a result can be shipped and re-checked
//! without its checkpoints, and read from numpy or PyTorch
//! (`safetensors.numpy.load_file`).
//!
//! A checkpoint (`learning::checkpoint`) is for resuming a run: it holds the optimizer
//! state and the RNG as well, in priornav's own format. A weights file holds only what
//! evaluation needs: one little-endian `F32` tensor per entry of the model's
//! [`ParamLayout`] (`visual.weight` `[1088, 128]`, ...), and in the safetensors header's
//! `__metadata__` one key, [`METADATA_KEY`], whose value is a JSON object
//! ([`WeightsMetadata`]): the model kind, room, world, graph, sizes, seed, frames and
//! the checkpoint it came from, the layout hash, an FNV-1a 64 checksum of the
//! parameters, and the run's whole `config.json`, so that the file evaluates alone.
//!
//! Reading checks, in this order, and reports the first failure as a [`WeightsError`]
//! naming the file (never a panic): the file is readable; it is a valid safetensors
//! file (the crate checks the header's length, JSON, dtypes and offsets); it carries
//! priornav's metadata of a format version this build reads; and, against the model
//! its config builds ([`WeightsFile::params`]), every tensor of the layout is present
//! with dtype `F32` and its exact shape, no other tensor is, the layout hash agrees
//! and the parameters' checksum matches (a flipped bit in the data, which safetensors
//! itself cannot see, is caught there).

use anyhow::{Context, Result, bail};
use learning::fnv::Fnv1a64;
use learning::model::{ModelKind, ModelSizes};
use learning::params::ParamLayout;
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use sim::RoomType;
use sim::graph::GraphVariant;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The one key of the safetensors header's `__metadata__` a priornav weights file has.
pub const METADATA_KEY: &str = "priornav";
/// [`WeightsMetadata::format`] of every priornav weights file.
pub const FORMAT: &str = "priornav-weights";
/// The metadata version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// What a weights file says about itself: the JSON value of [`METADATA_KEY`].
///
/// Everything but `config` summarises it for a reader of the file alone (a numpy user
/// has the tensors' names and shapes and needs to know which model they belong to);
/// `config` is the run's `config.json`, from which `learner eval --weights` rebuilds
/// the model and the world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WeightsMetadata {
    /// [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The run directory's name (`kitchen-tc-gcn-self-stop-s1`).
    pub run: String,
    /// The method's name in the tables (`TC-GCN-self identity`).
    pub method: String,
    /// The model kind (`--model`'s slug).
    pub model: ModelKind,
    pub room: RoomType,
    pub with_stop: bool,
    /// The world's version (`anchor-spread`); its whole definition is `config.world`.
    pub world: String,
    pub world_seed: u64,
    /// The knowledge graph the model was trained on (`mined`, `identity`, ...).
    pub graph: GraphVariant,
    pub sizes: ModelSizes,
    /// The training seed.
    pub seed: u64,
    /// Frames and updates the weights were trained for (the checkpoint's counters).
    pub frames: u64,
    pub updates: u64,
    /// The checkpoint the weights were exported from, relative to the run directory
    /// (`checkpoints/checkpoint-00024990.ckpt`), and whether model selection chose it.
    pub checkpoint: String,
    pub selected: bool,
    /// Scalars in all tensors together.
    pub parameters: usize,
    /// `ParamLayout::layout_hash` of the model, 16 hex digits.
    pub layout_hash: String,
    /// FNV-1a 64 of the parameters' little-endian bytes in layout order, 16 hex digits.
    pub checksum: String,
    /// The run's `config.json`.
    pub config: RunConfig,
}

/// Why a weights file could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// The operating system refused an operation.
    #[error("weights file {path}: {operation} failed: {source}")]
    Io {
        path: PathBuf,
        operation: &'static str,
        source: std::io::Error,
    },
    /// Not a safetensors file, or one whose header is corrupt or disagrees with its
    /// length (the safetensors crate's check).
    #[error("weights file {path}: not a valid safetensors file: {detail}")]
    NotSafetensors { path: PathBuf, detail: String },
    /// A safetensors file, but not one priornav wrote.
    #[error(
        "weights file {path}: no `{METADATA_KEY}` metadata in its header: not a priornav weights file (write one with `learner export-weights`)"
    )]
    NoMetadata { path: PathBuf },
    /// The metadata does not parse as [`WeightsMetadata`].
    #[error("weights file {path}: malformed `{METADATA_KEY}` metadata: {detail}")]
    BadMetadata { path: PathBuf, detail: String },
    /// Another format or format version.
    #[error(
        "weights file {path}: format {format} version {version}; this build reads {FORMAT} version {FORMAT_VERSION}"
    )]
    UnsupportedFormat {
        path: PathBuf,
        format: String,
        version: u32,
    },
    /// A tensor of the model is not in the file.
    #[error("weights file {path}: no tensor `{name}`, which the {model} model needs")]
    MissingTensor {
        path: PathBuf,
        name: String,
        model: String,
    },
    /// The file holds a tensor the model does not have.
    #[error("weights file {path}: tensor `{name}` is not a parameter of the {model} model")]
    UnexpectedTensor {
        path: PathBuf,
        name: String,
        model: String,
    },
    /// A tensor is not `F32`.
    #[error("weights file {path}: tensor `{name}` is {found}, not F32")]
    WrongDtype {
        path: PathBuf,
        name: String,
        found: String,
    },
    /// A tensor has another shape than the model's.
    #[error(
        "weights file {path}: tensor `{name}` has shape {found:?}, the {model} model's is {expected:?}"
    )]
    WrongShape {
        path: PathBuf,
        name: String,
        model: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    /// The tensors fit, but the metadata's layout hash is another model's.
    #[error(
        "weights file {path}: exported from a model with layout {found}, the config builds layout {expected:016x} ({model})"
    )]
    LayoutMismatch {
        path: PathBuf,
        model: String,
        found: String,
        expected: u64,
    },
    /// The parameters are not the ones exported: corrupt data.
    #[error(
        "weights file {path}: parameter checksum {computed:016x}, the metadata says {stored}: corrupt tensor data"
    )]
    ChecksumMismatch {
        path: PathBuf,
        stored: String,
        computed: u64,
    },
    /// The file could not be encoded (a buffer of the wrong length, a bad name).
    #[error("weights file {path}: cannot encode: {detail}")]
    Encode { path: PathBuf, detail: String },
}

fn io_error(path: &Path, operation: &'static str) -> impl FnOnce(std::io::Error) -> WeightsError {
    let path = path.to_path_buf();
    move |source| WeightsError::Io {
        path,
        operation,
        source,
    }
}

/// FNV-1a 64 of `params`' little-endian bytes, in order.
pub fn params_checksum(params: &[f32]) -> u64 {
    let mut hasher = Fnv1a64::new();
    for value in params {
        hasher.write(&value.to_le_bytes());
    }
    hasher.finish()
}

/// 16 lowercase hex digits.
pub fn hex(value: u64) -> String {
    format!("{value:016x}")
}

/// The bytes of a weights file holding `params` (laid out by `layout`) with
/// `metadata`, whose `parameters`, `layout_hash` and `checksum` are set here from
/// `layout` and `params`. Deterministic: the same arguments give the same bytes.
pub fn encode(
    path: &Path,
    layout: &ParamLayout,
    params: &[f32],
    metadata: &WeightsMetadata,
) -> Result<Vec<u8>, WeightsError> {
    let encode_error = |detail: String| WeightsError::Encode {
        path: path.to_path_buf(),
        detail,
    };
    layout
        .check_len(params.len())
        .map_err(|error| encode_error(error.to_string()))?;
    let metadata = WeightsMetadata {
        format: FORMAT.to_string(),
        format_version: FORMAT_VERSION,
        parameters: params.len(),
        layout_hash: hex(layout.layout_hash()),
        checksum: hex(params_checksum(params)),
        ..metadata.clone()
    };
    let json = serde_json::to_string(&metadata).map_err(|e| encode_error(e.to_string()))?;
    let bytes: Vec<u8> = params.iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut views = Vec::with_capacity(layout.entries().len());
    for entry in layout.entries() {
        let range = entry.range();
        let view = TensorView::new(
            Dtype::F32,
            entry.shape.clone(),
            &bytes[4 * range.start..4 * range.end],
        )
        .map_err(|e| encode_error(format!("tensor `{}`: {e}", entry.name)))?;
        views.push((entry.name.clone(), view));
    }
    let info = HashMap::from([(METADATA_KEY.to_string(), json)]);
    safetensors::serialize(views, Some(info)).map_err(|e| encode_error(e.to_string()))
}

/// Writes a weights file atomically (a temporary file beside it, fsynced, renamed):
/// see [`encode`].
pub fn write(
    path: &Path,
    layout: &ParamLayout,
    params: &[f32],
    metadata: &WeightsMetadata,
) -> Result<(), WeightsError> {
    let bytes = encode(path, layout, params, metadata)?;
    let directory = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&directory).map_err(io_error(&directory, "create directory"))?;
    let file_name = path
        .file_name()
        .map(|name| name.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temporary = directory.join(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = (|| {
        use std::io::Write;
        let mut file = std::fs::File::create(&temporary)
            .map_err(io_error(&temporary, "create temporary file"))?;
        file.write_all(&bytes)
            .map_err(io_error(&temporary, "write"))?;
        file.sync_all().map_err(io_error(&temporary, "fsync"))?;
        std::fs::rename(&temporary, path).map_err(io_error(path, "rename into place"))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
}

/// A weights file read and checked as safetensors, with its metadata; the tensors are
/// checked against a model by [`WeightsFile::params`].
#[derive(Debug)]
pub struct WeightsFile {
    path: PathBuf,
    bytes: Vec<u8>,
    metadata: WeightsMetadata,
}

impl WeightsFile {
    /// Reads `path` and checks its header and metadata.
    pub fn read(path: &Path) -> Result<WeightsFile, WeightsError> {
        let bytes = std::fs::read(path).map_err(io_error(path, "read"))?;
        WeightsFile::decode(path, bytes)
    }

    /// [`WeightsFile::read`] of bytes already in memory (`path` names them in errors).
    pub fn decode(path: &Path, bytes: Vec<u8>) -> Result<WeightsFile, WeightsError> {
        let (_, header) =
            SafeTensors::read_metadata(&bytes).map_err(|e| WeightsError::NotSafetensors {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })?;
        let json = header
            .metadata()
            .as_ref()
            .and_then(|map| map.get(METADATA_KEY))
            .ok_or_else(|| WeightsError::NoMetadata {
                path: path.to_path_buf(),
            })?;
        let bad = |detail: String| WeightsError::BadMetadata {
            path: path.to_path_buf(),
            detail,
        };
        // Format and version first, so that a newer file says so rather than failing
        // on a field this build does not know.
        #[derive(Deserialize)]
        struct Version {
            format: String,
            format_version: u32,
        }
        let version: Version = serde_json::from_str(json).map_err(|e| bad(e.to_string()))?;
        if version.format != FORMAT || version.format_version != FORMAT_VERSION {
            return Err(WeightsError::UnsupportedFormat {
                path: path.to_path_buf(),
                format: version.format,
                version: version.format_version,
            });
        }
        let metadata: WeightsMetadata =
            serde_json::from_str(json).map_err(|e| bad(e.to_string()))?;
        Ok(WeightsFile {
            path: path.to_path_buf(),
            bytes,
            metadata,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What the file says about itself.
    pub fn metadata(&self) -> &WeightsMetadata {
        &self.metadata
    }

    /// The tensors' names and shapes, in name order.
    pub fn tensors(&self) -> Result<Vec<(String, Vec<usize>)>, WeightsError> {
        let tensors = self.safetensors()?;
        let mut list: Vec<(String, Vec<usize>)> = tensors
            .iter()
            .map(|(name, view)| (name.to_string(), view.shape().to_vec()))
            .collect();
        list.sort();
        Ok(list)
    }

    fn safetensors(&self) -> Result<SafeTensors<'_>, WeightsError> {
        SafeTensors::deserialize(&self.bytes).map_err(|e| WeightsError::NotSafetensors {
            path: self.path.clone(),
            detail: e.to_string(),
        })
    }

    /// The flat parameter buffer of the model `layout` describes (of kind `model`, for
    /// the messages), after checking every tensor against it, the layout hash and the
    /// checksum.
    pub fn params(&self, layout: &ParamLayout, model: &str) -> Result<Vec<f32>, WeightsError> {
        let path = || self.path.clone();
        let tensors = self.safetensors()?;
        for (name, _) in tensors.iter() {
            if layout.entry(name).is_err() {
                return Err(WeightsError::UnexpectedTensor {
                    path: path(),
                    name: name.to_string(),
                    model: model.to_string(),
                });
            }
        }
        let mut params = vec![0.0f32; layout.len()];
        for entry in layout.entries() {
            let view = tensors
                .tensor(&entry.name)
                .map_err(|_| WeightsError::MissingTensor {
                    path: path(),
                    name: entry.name.clone(),
                    model: model.to_string(),
                })?;
            if view.dtype() != Dtype::F32 {
                return Err(WeightsError::WrongDtype {
                    path: path(),
                    name: entry.name.clone(),
                    found: view.dtype().to_string(),
                });
            }
            if view.shape() != entry.shape.as_slice() {
                return Err(WeightsError::WrongShape {
                    path: path(),
                    name: entry.name.clone(),
                    model: model.to_string(),
                    expected: entry.shape.clone(),
                    found: view.shape().to_vec(),
                });
            }
            // safetensors checked that the data holds shape x 4 bytes.
            for (value, chunk) in params[entry.range()]
                .iter_mut()
                .zip(view.data().chunks_exact(4))
            {
                *value = f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
            }
        }
        if self.metadata.layout_hash != hex(layout.layout_hash()) {
            return Err(WeightsError::LayoutMismatch {
                path: path(),
                model: model.to_string(),
                found: self.metadata.layout_hash.clone(),
                expected: layout.layout_hash(),
            });
        }
        let computed = params_checksum(&params);
        if self.metadata.checksum != hex(computed) {
            return Err(WeightsError::ChecksumMismatch {
                path: path(),
                stored: self.metadata.checksum.clone(),
                computed,
            });
        }
        Ok(params)
    }
}

/// The metadata of the weights of a run's checkpoint, before [`encode`] fills in the
/// parameter count, layout hash and checksum.
pub fn metadata_for(
    config: &RunConfig,
    run: &str,
    checkpoint: &str,
    selected: bool,
    counters: learning::checkpoint::TrainingCounters,
) -> WeightsMetadata {
    WeightsMetadata {
        format: FORMAT.to_string(),
        format_version: FORMAT_VERSION,
        run: run.to_string(),
        method: crate::eval::command::config_method_name(config),
        model: config.model,
        room: config.room,
        with_stop: config.with_stop,
        world: config.world.version.to_string(),
        world_seed: config.world_seed,
        graph: config.graph,
        sizes: config.sizes,
        seed: config.seed,
        frames: counters.frames,
        updates: counters.updates,
        checkpoint: checkpoint.to_string(),
        selected,
        parameters: 0,
        layout_hash: String::new(),
        checksum: String::new(),
        config: config.clone(),
    }
}

/// Which checkpoint of a run `learner export-weights` exports.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CheckpointChoice {
    /// The one model selection chose (`selection.json`, written by `learner eval`).
    Selected,
    /// The run's newest readable checkpoint.
    Latest,
    /// This checkpoint file.
    File(PathBuf),
}

impl std::str::FromStr for CheckpointChoice {
    type Err = std::convert::Infallible;

    fn from_str(text: &str) -> Result<CheckpointChoice, Self::Err> {
        Ok(match text {
            "selected" => CheckpointChoice::Selected,
            "latest" => CheckpointChoice::Latest,
            file => CheckpointChoice::File(PathBuf::from(file)),
        })
    }
}

/// `learner export-weights`: a run's checkpoint as a weights file.
#[derive(clap::Args, Clone, Debug)]
pub struct ExportWeightsArgs {
    /// Run directory (its config.json, selection.json and checkpoints).
    #[arg(long)]
    pub run_dir: PathBuf,
    /// Which checkpoint: `selected` (the one model selection chose, named in
    /// <run_dir>/selection.json), `latest` (the newest readable checkpoint), or a
    /// checkpoint file.
    #[arg(long, default_value = "selected")]
    pub checkpoint: CheckpointChoice,
    /// The weights file to write (safetensors; docs/WEIGHTS.md).
    #[arg(long)]
    pub out: PathBuf,
}

/// `<directory name>/<file name>` of a checkpoint, its name relative to the run
/// directory (`checkpoints/checkpoint-00024990.ckpt`).
fn relative_checkpoint_name(path: &Path) -> String {
    let file = path.file_name().unwrap_or_default().to_string_lossy();
    match path.parent().and_then(Path::file_name) {
        Some(parent) => format!("{}/{file}", parent.to_string_lossy()),
        None => file.into_owned(),
    }
}

/// The checkpoint `selection.json` names, as recorded there.
fn recorded_selection(run_dir: &Path) -> Result<PathBuf> {
    let selection_path = RunDir::new(run_dir).selection_path();
    let text = std::fs::read_to_string(&selection_path).with_context(|| {
        format!(
            "cannot read {} (model selection has not run: `learner eval --run-dir {}` writes it; or export --checkpoint latest|FILE)",
            selection_path.display(),
            run_dir.display()
        )
    })?;
    let selection: crate::eval::command::Selection = serde_json::from_str(&text)
        .with_context(|| format!("malformed {}", selection_path.display()))?;
    let chosen = selection
        .candidates
        .get(selection.chosen)
        .with_context(|| format!("{}: `chosen` is out of range", selection_path.display()))?;
    Ok(chosen.checkpoint.clone())
}

/// The checkpoint `selection.json` names, found where it was recorded or, for a run
/// directory that has moved since, under the same name in `run_dir`.
pub fn selected_checkpoint_file(run_dir: &Path) -> Result<PathBuf> {
    let recorded = recorded_selection(run_dir)?;
    let moved = run_dir.join(relative_checkpoint_name(&recorded));
    for candidate in [&recorded, &moved] {
        if candidate.is_file() {
            return Ok(candidate.clone());
        }
    }
    bail!(
        "the selected checkpoint {} ({}) is not on disk, neither there nor at {}: results keep no checkpoints, so the run must be retrained to export it",
        recorded.display(),
        RunDir::new(run_dir).selection_path().display(),
        moved.display()
    )
}

/// The run directory's name (of its absolute path, so `.` is named too).
fn run_name(run_dir: &Path) -> String {
    std::path::absolute(run_dir)
        .ok()
        .and_then(|path| path.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_default()
}

/// What [`export_weights`] wrote.
#[derive(Debug)]
pub struct Exported {
    pub checkpoint: PathBuf,
    pub metadata: WeightsMetadata,
    pub bytes: u64,
}

/// `learner export-weights`: reads the run's config and the chosen checkpoint, writes
/// its parameters as a weights file, and reads the file back to check it holds exactly
/// those parameters.
pub fn export_weights(args: &ExportWeightsArgs) -> Result<Exported> {
    let checkpoint = match &args.checkpoint {
        CheckpointChoice::Selected => Some(selected_checkpoint_file(&args.run_dir)?),
        CheckpointChoice::Latest => None,
        CheckpointChoice::File(path) => Some(path.clone()),
    };
    let run = crate::eval::command::read_run_checkpoint(&args.run_dir, checkpoint.as_deref())?;
    let is_selected = recorded_selection(&args.run_dir)
        .is_ok_and(|path| relative_checkpoint_name(&path) == relative_checkpoint_name(&run.path));
    let metadata = metadata_for(
        &run.config,
        &run_name(&args.run_dir),
        &relative_checkpoint_name(&run.path),
        is_selected,
        run.checkpoint.counters,
    );
    let layout = run.model.layout();
    write(&args.out, layout, &run.checkpoint.params, &metadata)?;
    let file = WeightsFile::read(&args.out)?;
    let params = file.params(layout, run.config.model.slug())?;
    if params != run.checkpoint.params {
        bail!(
            "{} does not read back as the parameters of {}",
            args.out.display(),
            run.path.display()
        );
    }
    let bytes = std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0);
    Ok(Exported {
        checkpoint: run.path,
        metadata: file.metadata().clone(),
        bytes,
    })
}

/// `learner export-weights` with its summary line.
pub fn export_command(args: &ExportWeightsArgs) -> Result<()> {
    let exported = export_weights(args)?;
    let m = &exported.metadata;
    println!(
        "wrote {} ({} bytes): {} {} seed {}, {} frames, {} parameters, from {}{}",
        args.out.display(),
        exported.bytes,
        m.method,
        m.room.slug(),
        m.seed,
        m.frames,
        m.parameters,
        exported.checkpoint.display(),
        if m.selected { " (selected)" } else { "" }
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use learning::checkpoint::TrainingCounters;

    fn temp_dir() -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix("priornav-weights-")
            .tempdir()
            .unwrap()
    }

    /// A TC-GCN-self run's config, its model's layout and initial parameters, and the
    /// metadata of their export.
    fn fixture(argv: &[&str]) -> (RunConfig, ParamLayout, Vec<f32>, WeightsMetadata) {
        let config = crate::test_support::run_config(argv);
        let model = runtime::setup::model_for_run(&config).unwrap();
        let params = model.initial_params(7);
        let counters = TrainingCounters {
            updates: 12,
            frames: 480,
            policy_version: 12,
        };
        let metadata = metadata_for(
            &config,
            "kitchen-x-s1",
            "checkpoints/checkpoint-00000012.ckpt",
            true,
            counters,
        );
        (config, model.layout().clone(), params, metadata)
    }

    const TC_GCN_SELF: &[&str] = &[
        "train",
        "--model",
        "tc-gcn-self",
        "--world",
        "anchor-spread",
        "--stop",
    ];

    #[test]
    fn a_weights_file_reads_back_its_parameters_names_shapes_and_metadata() {
        let (config, layout, params, metadata) = fixture(TC_GCN_SELF);
        let dir = temp_dir();
        let path = dir.path().join("w.safetensors");
        write(&path, &layout, &params, &metadata).unwrap();
        let file = WeightsFile::read(&path).unwrap();
        assert_eq!(file.params(&layout, "tc-gcn-self").unwrap(), params);
        let m = file.metadata();
        assert_eq!(
            (m.format.as_str(), m.format_version),
            (FORMAT, FORMAT_VERSION)
        );
        assert_eq!(m.parameters, layout.len());
        assert_eq!(m.layout_hash, hex(layout.layout_hash()));
        assert_eq!(m.checksum, hex(params_checksum(&params)));
        assert_eq!((m.frames, m.updates, m.selected), (480, 12, true));
        assert_eq!(m.model, ModelKind::TcGcnSelf);
        assert_eq!(m.world, "anchor-spread");
        assert_eq!(m.config, config);
        let mut expected: Vec<(String, Vec<usize>)> = layout
            .entries()
            .iter()
            .map(|e| (e.name.clone(), e.shape.clone()))
            .collect();
        expected.sort();
        assert_eq!(file.tensors().unwrap(), expected);
        // Deterministic bytes: exporting twice gives the same file.
        let again = encode(&path, &layout, &params, &metadata).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), again);
    }

    #[test]
    fn bad_files_are_errors_that_name_the_problem() {
        let (_, layout, params, metadata) = fixture(TC_GCN_SELF);
        let dir = temp_dir();
        let path = dir.path().join("w.safetensors");
        let good = encode(&path, &layout, &params, &metadata).unwrap();
        let read = |bytes: Vec<u8>| {
            WeightsFile::decode(&path, bytes).and_then(|f| f.params(&layout, "tc-gcn-self"))
        };

        let missing = WeightsFile::read(&dir.path().join("absent.safetensors")).unwrap_err();
        assert!(matches!(missing, WeightsError::Io { .. }), "{missing}");
        assert!(missing.to_string().contains("absent.safetensors"));

        for bytes in [
            Vec::new(),
            b"not a weights file".to_vec(),
            good[..good.len() - 3].to_vec(),
            good[..20].to_vec(),
        ] {
            let error = read(bytes).unwrap_err();
            assert!(
                matches!(error, WeightsError::NotSafetensors { .. }),
                "{error}"
            );
        }
        // A corrupt header: a byte of its JSON changed.
        let mut corrupt = good.clone();
        corrupt[9] = b'#';
        let error = read(corrupt).unwrap_err();
        assert!(
            matches!(error, WeightsError::NotSafetensors { .. }),
            "{error}"
        );

        // A flipped bit in the tensor data, which safetensors cannot see.
        let mut flipped = good.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 0x10;
        let error = read(flipped).unwrap_err();
        assert!(
            matches!(error, WeightsError::ChecksumMismatch { .. }),
            "{error}"
        );

        // A safetensors file without priornav's metadata.
        let view = TensorView::new(Dtype::F32, vec![1], &[0, 0, 0, 0]).unwrap();
        let foreign = safetensors::serialize([("x", view)], None).unwrap();
        let error = read(foreign).unwrap_err();
        assert!(matches!(error, WeightsError::NoMetadata { .. }), "{error}");

        // A newer format version is named as such.
        let pattern = b"\\\"format_version\\\":1";
        let at = good
            .windows(pattern.len())
            .position(|w| w == pattern)
            .unwrap();
        let mut newer = good.clone();
        newer[at + pattern.len() - 1] = b'9';
        let error = read(newer).unwrap_err();
        assert!(
            matches!(error, WeightsError::UnsupportedFormat { version: 9, .. }),
            "{error}"
        );
    }

    #[test]
    fn tensors_that_do_not_fit_the_model_are_refused() {
        let (_, layout, params, metadata) = fixture(TC_GCN_SELF);
        let dir = temp_dir();
        let path = dir.path().join("w.safetensors");
        let good = encode(&path, &layout, &params, &metadata).unwrap();
        let file = WeightsFile::decode(&path, good).unwrap();

        // Another model kind's layout: A3C-scores has tensors TC-GCN-self lacks.
        let (_, a3c_layout, _, _) = fixture(&["train", "--model", "a3c-scores", "--stop"]);
        let error = file.params(&a3c_layout, "a3c-scores").unwrap_err();
        assert!(
            matches!(
                error,
                WeightsError::UnexpectedTensor { .. } | WeightsError::MissingTensor { .. }
            ),
            "{error}"
        );
        // The same model without Stop: the policy head has another shape.
        let (_, no_stop, _, _) = fixture(&[
            "train",
            "--model",
            "tc-gcn-self",
            "--world",
            "anchor-spread",
        ]);
        let error = file.params(&no_stop, "tc-gcn-self").unwrap_err();
        assert!(matches!(error, WeightsError::WrongShape { .. }), "{error}");
        assert!(error.to_string().contains("has shape"), "{error}");

        // A file missing one tensor of the model.
        let mut fewer = ParamLayout::new(layout.kind_tag());
        for entry in &layout.entries()[1..] {
            fewer.push(&entry.name, &entry.shape, entry.init);
        }
        let short = encode(
            &path,
            &fewer,
            &params[layout.entries()[0].len()..],
            &metadata,
        )
        .unwrap();
        let error = WeightsFile::decode(&path, short)
            .unwrap()
            .params(&layout, "tc-gcn-self")
            .unwrap_err();
        assert!(
            matches!(error, WeightsError::MissingTensor { .. }),
            "{error}"
        );

        // Same names and shapes, another model kind's layout hash.
        let mut renamed = ParamLayout::new("other-kind");
        for entry in layout.entries() {
            renamed.push(&entry.name, &entry.shape, entry.init);
        }
        let error = file.params(&renamed, "other-kind").unwrap_err();
        assert!(
            matches!(error, WeightsError::LayoutMismatch { .. }),
            "{error}"
        );

        // A buffer that is not the layout's length is not encoded.
        let error = encode(&path, &layout, &params[1..], &metadata).unwrap_err();
        assert!(matches!(error, WeightsError::Encode { .. }), "{error}");
    }
}
