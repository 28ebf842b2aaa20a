//! Checkpoint round trip and every failure mode: torn/truncated, bit flips, wrong
//! magic, wrong version, trailing bytes, mismatched layout, missing file. Each error
//! must name the file.

use std::fs;
use std::path::{Path, PathBuf};

use learning::checkpoint::{
    Checkpoint, CheckpointError, FORMAT_VERSION, RngState, TrainingCounters,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const LAYOUT: u64 = 0x1234_5678_9abc_def0;

/// A fresh directory per test (tests run in parallel), removed when the guard drops.
fn scratch_dir(test: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-ckpt-{test}-"))
        .tempdir()
        .unwrap()
}

fn sample() -> (Checkpoint, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for _ in 0..37 {
        rng.next_u32();
    }
    let checkpoint = Checkpoint {
        layout_hash: LAYOUT,
        counters: TrainingCounters {
            updates: 12,
            frames: 3840,
            policy_version: 12,
        },
        rng: RngState::capture(&rng),
        config_json: r#"{"model":"gcn","seed":7}"#.to_owned(),
        params: (0..1000).map(|i| (i as f32 * 0.37).sin()).collect(),
        optimizer_square_avg: (0..1000).map(|i| i as f32 * 1e-4).collect(),
        optimizer_steps: 12,
    };
    (checkpoint, rng)
}

/// The sample written in a fresh directory (the guard), its path and its bytes.
fn written(test: &str) -> (tempfile::TempDir, PathBuf, Vec<u8>) {
    let dir = scratch_dir(test);
    let path = dir.path().join("latest.ckpt");
    sample().0.write(&path).unwrap();
    let bytes = fs::read(&path).unwrap();
    (dir, path, bytes)
}

fn read_bytes(path: &Path, bytes: &[u8]) -> Result<Checkpoint, CheckpointError> {
    fs::write(path, bytes).unwrap();
    Checkpoint::read(path, LAYOUT)
}

fn assert_names_file(error: &CheckpointError, path: &Path) {
    assert!(
        error.to_string().contains(&path.display().to_string()),
        "error does not name the file: {error}"
    );
}

#[test]
fn round_trip_restores_everything_and_the_rng_continues_its_stream() {
    let (original, mut rng) = sample();
    let dir = scratch_dir("round-trip");
    let path = dir.path().join("latest.ckpt");
    original.write(&path).unwrap();
    let restored = Checkpoint::read(&path, LAYOUT).unwrap();
    assert_eq!(restored, original);
    let mut resumed = restored.rng.restore();
    for _ in 0..10 {
        assert_eq!(resumed.next_u64(), rng.next_u64());
    }
    // No temporary file is left behind, and rewriting replaces the file.
    let names: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("latest.ckpt")]);
    let mut newer = original.clone();
    newer.counters.updates = 13;
    newer.write(&path).unwrap();
    assert_eq!(
        Checkpoint::read(&path, LAYOUT).unwrap().counters.updates,
        13
    );
}

#[test]
fn a_torn_or_truncated_file_is_reported_as_truncated() {
    let (_dir, path, bytes) = written("truncated");
    // Cut inside the header, inside the metadata, inside the tensors, in the checksum.
    for cut in [4, 20, 45, bytes.len() / 2, bytes.len() - 3] {
        let error = read_bytes(&path, &bytes[..cut]).unwrap_err();
        assert!(
            matches!(error, CheckpointError::Truncated { actual, .. } if actual == cut as u64),
            "cut {cut}: {error}"
        );
        assert_names_file(&error, &path);
    }
    let error = read_bytes(&path, &[]).unwrap_err();
    assert!(
        matches!(error, CheckpointError::Truncated { .. }),
        "{error}"
    );
}

#[test]
fn a_flipped_bit_anywhere_is_detected() {
    let (_dir, path, bytes) = written("bit-flip");
    for position in (0..bytes.len())
        .step_by(97)
        .chain([bytes.len() - 1, 33, 41])
    {
        let mut corrupt = bytes.clone();
        corrupt[position] ^= 0x10;
        let error = read_bytes(&path, &corrupt).unwrap_err();
        let expected = match position {
            0..8 => matches!(error, CheckpointError::WrongMagic { .. }),
            8..12 => matches!(error, CheckpointError::UnsupportedVersion { .. }),
            12..40 => matches!(error, CheckpointError::CorruptHeader { .. }),
            _ => matches!(error, CheckpointError::ChecksumMismatch { .. }),
        };
        assert!(expected, "flip at byte {position}: {error}");
        assert_names_file(&error, &path);
    }
}

#[test]
fn wrong_magic_and_wrong_version_are_named() {
    let (_dir, path, bytes) = written("magic-version");
    let error = read_bytes(
        &path,
        b"{\"not\": \"a checkpoint\"} and more bytes here.....",
    )
    .unwrap_err();
    assert!(
        matches!(error, CheckpointError::WrongMagic { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("not a priornav checkpoint"));
    let mut future = bytes.clone();
    future[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let error = read_bytes(&path, &future).unwrap_err();
    assert!(
        matches!(error, CheckpointError::UnsupportedVersion { found, supported, .. }
            if found == FORMAT_VERSION + 1 && supported == FORMAT_VERSION),
        "{error}"
    );
    assert_names_file(&error, &path);
}

#[test]
fn trailing_bytes_and_a_mismatched_layout_are_errors() {
    let (_dir, path, bytes) = written("layout");
    let mut longer = bytes.clone();
    longer.extend_from_slice(b"junk");
    let error = read_bytes(&path, &longer).unwrap_err();
    assert!(
        matches!(error, CheckpointError::TrailingBytes { .. }),
        "{error}"
    );
    fs::write(&path, &bytes).unwrap();
    let error = Checkpoint::read(&path, LAYOUT ^ 1).unwrap_err();
    assert!(
        matches!(error, CheckpointError::LayoutMismatch { found, expected, .. } if found == LAYOUT && expected == LAYOUT ^ 1),
        "{error}"
    );
    assert_names_file(&error, &path);
}

#[test]
fn a_missing_file_and_inconsistent_tensors_are_errors() {
    let dir = scratch_dir("missing");
    let path = dir.path().join("absent.ckpt");
    let error = Checkpoint::read(&path, LAYOUT).unwrap_err();
    assert!(matches!(error, CheckpointError::Io { .. }), "{error}");
    assert_names_file(&error, &path);
    let mut bad = sample().0;
    bad.optimizer_square_avg.pop();
    let error = bad.write(&path).unwrap_err();
    assert!(matches!(error, CheckpointError::Encode { .. }), "{error}");
    assert!(!path.exists());
}
