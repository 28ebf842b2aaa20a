//! The checkpoint file: everything needed to resume a training run bit-for-bit.
//!
//! Contents: parameters, RMSProp state, counters (updates, frames, policy version),
//! the learner's RNG state, the run config as an opaque JSON string, and the parameter
//! layout hash. Every bincode call of the crate lives in this module.
//!
//! Format (all integers little-endian):
//!
//! | offset | field | type |
//! |---|---|---|
//! | 0 | magic `PRNAVCKP` | 8 bytes |
//! | 8 | format version ([`FORMAT_VERSION`]) | u32 |
//! | 12 | reserved, 0 | u32 |
//! | 16 | total file length | u64 |
//! | 24 | metadata length M | u64 |
//! | 32 | FNV-1a 64 of bytes 0..32 (header checksum) | u64 |
//! | 40 | metadata: bincode 2 (standard config) of counters, RNG, config, hash, lengths | M bytes |
//! | 40+M | parameters | P × f32 |
//! | ... | RMSProp squared-gradient averages | P × f32 |
//! | len-8 | FNV-1a 64 of bytes 0..len-8 (body checksum) | u64 |
//!
//! The header carries the total length so a torn (short) file is reported as
//! truncated rather than as corrupt, and has its own checksum so a flipped bit in a
//! length field is not mistaken for truncation. Writes go to a temporary file in the
//! same directory, which is fsynced, renamed over the target, and the directory
//! fsynced: a crash leaves either the old file or the new one, never a mix.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::fnv::Fnv1a64;

/// First 8 bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"PRNAVCKP";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// Bytes before the metadata.
const HEADER_LEN: usize = 40;
/// Bytes of the trailing body checksum.
const CHECKSUM_LEN: usize = 8;
/// Upper bound on decoded metadata (the config JSON dominates; a few KiB in practice).
const METADATA_LIMIT: usize = 1 << 24;

/// Progress counters of a training run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrainingCounters {
    /// Optimizer updates applied.
    pub updates: u64,
    /// Environment frames consumed by the learner.
    pub frames: u64,
    /// Version of the current weights (incremented by every update).
    pub policy_version: u64,
}

/// The exact state of a `ChaCha8Rng`: seed, stream and position in the stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte key.
    pub seed: [u8; 32],
    /// The stream id.
    pub stream: u64,
    /// Position in the stream, in 32-bit words.
    pub word_pos: u128,
}

impl RngState {
    /// Captures `rng`'s state.
    pub fn capture(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    /// A generator that continues exactly where the captured one was.
    pub fn restore(&self) -> ChaCha8Rng {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// Everything a checkpoint holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// `ParamLayout::layout_hash` of the model the parameters belong to.
    pub layout_hash: u64,
    /// Progress counters.
    pub counters: TrainingCounters,
    /// The learner's RNG.
    pub rng: RngState,
    /// The run configuration, as JSON (opaque here).
    pub config_json: String,
    /// The flat parameter buffer.
    pub params: Vec<f32>,
    /// RMSProp's squared-gradient averages (same length as `params`).
    pub optimizer_square_avg: Vec<f32>,
    /// RMSProp steps taken.
    pub optimizer_steps: u64,
}

/// The bincode-encoded part of the file.
#[derive(Serialize, Deserialize)]
struct Metadata {
    layout_hash: u64,
    counters: TrainingCounters,
    rng: RngState,
    config_json: String,
    params_len: u64,
    optimizer_len: u64,
    optimizer_steps: u64,
}

/// Why a checkpoint could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The operating system refused an operation (open, write, fsync, rename).
    #[error("checkpoint {path}: {operation} failed: {source}")]
    Io {
        /// The file (or directory) concerned.
        path: PathBuf,
        /// What was being done.
        operation: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is shorter than its header says (or than a header): a torn write.
    #[error("checkpoint {path}: truncated: {actual} bytes, expected {expected}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Bytes required.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// The file is longer than its header says.
    #[error("checkpoint {path}: {actual} bytes, but the header says {expected}: trailing data")]
    TrailingBytes {
        /// The file.
        path: PathBuf,
        /// Length recorded in the header.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// The file does not start with [`MAGIC`]: not a checkpoint.
    #[error("checkpoint {path}: not a priornav checkpoint (magic {found:02x?})")]
    WrongMagic {
        /// The file.
        path: PathBuf,
        /// The first bytes found.
        found: [u8; 8],
    },
    /// Written by a different format version.
    #[error("checkpoint {path}: format version {found}, this build reads version {supported}")]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// [`FORMAT_VERSION`].
        supported: u32,
    },
    /// The header's checksum does not match: a corrupted length field.
    #[error("checkpoint {path}: header checksum mismatch (corrupt header)")]
    CorruptHeader {
        /// The file.
        path: PathBuf,
    },
    /// The body's checksum does not match: flipped bits or a torn overwrite.
    #[error(
        "checkpoint {path}: checksum mismatch (stored {stored:016x}, computed {computed:016x}): corrupt file"
    )]
    ChecksumMismatch {
        /// The file.
        path: PathBuf,
        /// Checksum stored in the file.
        stored: u64,
        /// Checksum of the bytes read.
        computed: u64,
    },
    /// The metadata cannot be decoded or disagrees with the file's layout.
    #[error("checkpoint {path}: malformed metadata: {detail}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The parameters belong to a different model layout.
    #[error(
        "checkpoint {path}: parameter layout {found:016x} does not match the model's {expected:016x}"
    )]
    LayoutMismatch {
        /// The file.
        path: PathBuf,
        /// Layout hash in the file.
        found: u64,
        /// Layout hash of the model it is loaded into.
        expected: u64,
    },
    /// The checkpoint could not be encoded (e.g. mismatched tensor lengths).
    #[error("checkpoint {path}: cannot encode: {detail}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

fn io_error(
    path: &Path,
    operation: &'static str,
) -> impl FnOnce(std::io::Error) -> CheckpointError {
    let path = path.to_path_buf();
    move |source| CheckpointError::Io {
        path,
        operation,
        source,
    }
}

fn read_u32(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap_or([0; 4]))
}

fn read_u64(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap_or([0; 8]))
}

impl Checkpoint {
    /// The file's bytes.
    fn encode(&self, path: &Path) -> Result<Vec<u8>, CheckpointError> {
        if self.optimizer_square_avg.len() != self.params.len() {
            return Err(CheckpointError::Encode {
                path: path.to_path_buf(),
                detail: format!(
                    "{} parameters but {} optimizer entries",
                    self.params.len(),
                    self.optimizer_square_avg.len()
                ),
            });
        }
        let metadata = Metadata {
            layout_hash: self.layout_hash,
            counters: self.counters,
            rng: self.rng,
            config_json: self.config_json.clone(),
            params_len: self.params.len() as u64,
            optimizer_len: self.optimizer_square_avg.len() as u64,
            optimizer_steps: self.optimizer_steps,
        };
        let metadata = bincode::serde::encode_to_vec(&metadata, bincode::config::standard())
            .map_err(|error| CheckpointError::Encode {
                path: path.to_path_buf(),
                detail: error.to_string(),
            })?;
        let tensor_bytes = 4 * (self.params.len() + self.optimizer_square_avg.len());
        let total = HEADER_LEN + metadata.len() + tensor_bytes + CHECKSUM_LEN;
        let mut bytes = Vec::with_capacity(total);
        bytes.extend_from_slice(&MAGIC);
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
        bytes.extend_from_slice(&(total as u64).to_le_bytes());
        bytes.extend_from_slice(&(metadata.len() as u64).to_le_bytes());
        let header_checksum = Fnv1a64::hash(&bytes);
        bytes.extend_from_slice(&header_checksum.to_le_bytes());
        bytes.extend_from_slice(&metadata);
        for value in self.params.iter().chain(&self.optimizer_square_avg) {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
        let body_checksum = Fnv1a64::hash(&bytes);
        bytes.extend_from_slice(&body_checksum.to_le_bytes());
        debug_assert_eq!(bytes.len(), total);
        Ok(bytes)
    }

    /// Writes atomically: temporary file in the same directory, fsync, rename, fsync
    /// of the directory.
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        let bytes = self.encode(path)?;
        let directory = match path.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => parent.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let file_name = path
            .file_name()
            .map(|name| name.to_string_lossy().into_owned())
            .unwrap_or_default();
        let temporary = directory.join(format!(".{file_name}.tmp-{}", std::process::id()));
        let result = (|| {
            let mut file =
                File::create(&temporary).map_err(io_error(&temporary, "create temporary file"))?;
            file.write_all(&bytes)
                .map_err(io_error(&temporary, "write"))?;
            file.sync_all().map_err(io_error(&temporary, "fsync"))?;
            drop(file);
            fs::rename(&temporary, path).map_err(io_error(path, "rename into place"))?;
            File::open(&directory)
                .and_then(|dir| dir.sync_all())
                .map_err(io_error(&directory, "fsync directory"))
        })();
        if result.is_err() {
            let _ = fs::remove_file(&temporary);
        }
        result
    }

    /// Reads and verifies a checkpoint written for a model with layout hash
    /// `expected_layout_hash`.
    pub fn read(path: &Path, expected_layout_hash: u64) -> Result<Checkpoint, CheckpointError> {
        let bytes = fs::read(path).map_err(io_error(path, "read"))?;
        Self::decode(path, &bytes, expected_layout_hash)
    }

    fn decode(
        path: &Path,
        bytes: &[u8],
        expected_layout_hash: u64,
    ) -> Result<Checkpoint, CheckpointError> {
        let path_buf = || path.to_path_buf();
        let actual = bytes.len() as u64;
        let truncated = |expected: usize| CheckpointError::Truncated {
            path: path_buf(),
            expected: expected as u64,
            actual,
        };
        if bytes.len() < MAGIC.len() {
            return Err(truncated(HEADER_LEN));
        }
        if bytes[..8] != MAGIC {
            let mut found = [0; 8];
            found.copy_from_slice(&bytes[..8]);
            return Err(CheckpointError::WrongMagic {
                path: path_buf(),
                found,
            });
        }
        if bytes.len() < 12 {
            return Err(truncated(HEADER_LEN));
        }
        let version = read_u32(bytes, 8);
        if version != FORMAT_VERSION {
            return Err(CheckpointError::UnsupportedVersion {
                path: path_buf(),
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        if bytes.len() < HEADER_LEN {
            return Err(truncated(HEADER_LEN));
        }
        if Fnv1a64::hash(&bytes[..32]) != read_u64(bytes, 32) {
            return Err(CheckpointError::CorruptHeader { path: path_buf() });
        }
        let total = read_u64(bytes, 16);
        let metadata_len = read_u64(bytes, 24);
        if actual < total {
            return Err(CheckpointError::Truncated {
                path: path_buf(),
                expected: total,
                actual,
            });
        }
        if actual > total {
            return Err(CheckpointError::TrailingBytes {
                path: path_buf(),
                expected: total,
                actual,
            });
        }
        let body_end = bytes.len() - CHECKSUM_LEN.min(bytes.len());
        let stored = if bytes.len() >= HEADER_LEN + CHECKSUM_LEN {
            read_u64(bytes, body_end)
        } else {
            0
        };
        let computed = Fnv1a64::hash(&bytes[..body_end]);
        if stored != computed {
            return Err(CheckpointError::ChecksumMismatch {
                path: path_buf(),
                stored,
                computed,
            });
        }
        let malformed = |detail: String| CheckpointError::Malformed {
            path: path_buf(),
            detail,
        };
        let metadata_end = usize::try_from(metadata_len)
            .ok()
            .and_then(|len| HEADER_LEN.checked_add(len))
            .filter(|end| *end <= body_end && *end - HEADER_LEN <= METADATA_LIMIT)
            .ok_or_else(|| malformed(format!("metadata length {metadata_len} exceeds the file")))?;
        let (metadata, used): (Metadata, usize) = bincode::serde::decode_from_slice(
            &bytes[HEADER_LEN..metadata_end],
            bincode::config::standard().with_limit::<METADATA_LIMIT>(),
        )
        .map_err(|error| malformed(error.to_string()))?;
        if used != metadata_end - HEADER_LEN {
            return Err(malformed(format!(
                "metadata decodes to {used} of {} bytes",
                metadata_end - HEADER_LEN
            )));
        }
        let tensor_bytes = body_end - metadata_end;
        let expected_tensor_bytes = metadata
            .params_len
            .checked_add(metadata.optimizer_len)
            .and_then(|n| n.checked_mul(4));
        if expected_tensor_bytes != Some(tensor_bytes as u64)
            || metadata.params_len != metadata.optimizer_len
        {
            return Err(malformed(format!(
                "{} parameters and {} optimizer entries do not fill {tensor_bytes} tensor bytes",
                metadata.params_len, metadata.optimizer_len
            )));
        }
        if metadata.layout_hash != expected_layout_hash {
            return Err(CheckpointError::LayoutMismatch {
                path: path_buf(),
                found: metadata.layout_hash,
                expected: expected_layout_hash,
            });
        }
        let mut floats = bytes[metadata_end..body_end]
            .chunks_exact(4)
            .map(|chunk| f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]));
        let params: Vec<f32> = floats.by_ref().take(metadata.params_len as usize).collect();
        let optimizer_square_avg: Vec<f32> = floats.collect();
        Ok(Checkpoint {
            layout_hash: metadata.layout_hash,
            counters: metadata.counters,
            rng: metadata.rng,
            config_json: metadata.config_json,
            params,
            optimizer_square_avg,
            optimizer_steps: metadata.optimizer_steps,
        })
    }
}
