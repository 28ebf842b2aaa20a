//! Tests of the learner process's pure pieces: the message -> batch copy (on hand-built,
//! validated messages whose every value names its position), drop reasons, sequence
//! gaps, episode records.

use learning::model::{DETECTION_FIELDS, ModelDims};
use learning::trajectory::TrajectoryBatch;
use runtime::transport::learner_link::{
    DropCounts, DropReason, LinkActors, SequenceGaps, describe_actors,
};
use runtime::transport::{
    BatchCopyError, EpisodeSummary, Expectation, MessageError, TrajectoryHeader, TrajectoryLayout,
    ValueDomain, copy_message_into_batch, encode_index, validate,
};

const HASH: u64 = 0x5eed;
const NUM_ACTIONS: u32 = 5;
const T: usize = 3;
const E: usize = 2;
const V: usize = 4;
/// Floats of detector readings per observation: 2 detectors x 4 fields.
const C: usize = 2 * DETECTION_FIELDS;

/// Encodes (message, t, e, k) into one float, so every copied value says where it came
/// from: 1000·message + 100·t + 10·e + k.
fn tag(message: usize, t: usize, e: usize, k: usize) -> f32 {
    (1000 * message + 100 * t + 10 * e + k) as f32
}

/// A valid message whose values are tags of `message`; targets, actions and dones are
/// small integers that are also distinct per (t, e) within their ranges.
fn message(message: usize, policy_version: u64) -> (TrajectoryHeader, Vec<f32>, Expectation) {
    let layout = TrajectoryLayout::new(T, E, V, C).unwrap();
    let mut header = TrajectoryHeader::new(&layout, HASH, message as u32, NUM_ACTIONS);
    header.policy_version = policy_version;
    let mut payload = vec![0.0; layout.total_len()];
    let regions = layout.split_mut(&mut payload).unwrap();
    for t in 0..=T {
        for e in 0..E {
            for k in 0..V {
                regions.visual[(t * E + e) * V + k] = tag(message, t, e, k);
            }
            for k in 0..C {
                regions.scores[(t * E + e) * C + k] = -tag(message, t, e, k);
            }
            regions.targets[t * E + e] = encode_index(((message * 7 + t * E + e) % 53) as u32);
        }
    }
    for t in 0..T {
        for e in 0..E {
            let i = t * E + e;
            regions.actions[i] = encode_index(((message + i) % NUM_ACTIONS as usize) as u32);
            regions.rewards[i] = tag(message, t, e, 0);
            regions.dones[i] = if (message + i).is_multiple_of(3) {
                1.0
            } else {
                0.0
            };
            regions.behaviour_log_probs[i] = -tag(message, t, e, 1);
        }
    }
    let expectation = Expectation {
        layout_hash: HASH,
        layout,
        num_actions: NUM_ACTIONS,
        // Tags, not task values: only the copy is under test.
        domain: ValueDomain::ANY_FINITE,
    };
    (header, payload, expectation)
}

fn dims() -> ModelDims {
    ModelDims {
        visual_len: V,
        scores_len: C / DETECTION_FIELDS,
        word_dim: 3,
        num_nodes: 53,
        num_actions: NUM_ACTIONS as usize,
    }
}

#[test]
fn messages_land_in_their_columns_time_major() {
    let slots = 3;
    let b = slots * E;
    let mut batch = TrajectoryBatch::zeros(T, b, &dims());
    // Fill slots out of order: the slot, not the arrival order, decides the columns.
    for (slot, m) in [(2, 7), (0, 4), (1, 9)] {
        let (header, payload, expectation) = message(m, 100 + m as u64);
        let view = validate(&header, &payload, &expectation).unwrap();
        copy_message_into_batch(&view, slot, &mut batch).unwrap();
    }
    let message_of_slot = [4, 9, 7];
    for t in 0..=T {
        for column in 0..b {
            let (slot, e) = (column / E, column % E);
            let m = message_of_slot[slot];
            let row = t * b + column;
            for k in 0..V {
                assert_eq!(
                    batch.visual[row * V + k],
                    tag(m, t, e, k),
                    "visual t{t} col{column} k{k}"
                );
            }
            for k in 0..C {
                assert_eq!(
                    batch.scores[row * C + k],
                    -tag(m, t, e, k),
                    "scores t{t} col{column}"
                );
            }
            assert_eq!(
                batch.targets[row],
                ((m * 7 + t * E + e) % 53) as u32,
                "target t{t} col{column}"
            );
        }
    }
    for t in 0..T {
        for column in 0..b {
            let (slot, e) = (column / E, column % E);
            let m = message_of_slot[slot];
            let (row, i) = (t * b + column, t * E + e);
            assert_eq!(batch.actions[row], ((m + i) % NUM_ACTIONS as usize) as u32);
            assert_eq!(batch.rewards[row], tag(m, t, e, 0));
            assert_eq!(batch.dones[row], (m + i).is_multiple_of(3));
            assert_eq!(batch.behaviour_log_probs[row], -tag(m, t, e, 1));
        }
    }
    assert_eq!(batch.policy_versions, vec![104, 104, 109, 109, 107, 107]);
    assert!(batch.validate(&dims()).is_ok());
}

#[test]
fn mismatched_batches_and_slots_are_named_errors() {
    let (header, payload, expectation) = message(1, 0);
    let view = validate(&header, &payload, &expectation).unwrap();
    let check = |mut batch: TrajectoryBatch, slot: usize, expected: BatchCopyError| {
        let before = batch.clone();
        assert_eq!(
            copy_message_into_batch(&view, slot, &mut batch),
            Err(expected)
        );
        assert_eq!(batch, before, "a refused copy must not write anything");
    };
    check(
        TrajectoryBatch::zeros(T, 2 * E, &dims()),
        2,
        BatchCopyError::SlotOutOfRange { slot: 2, slots: 2 },
    );
    check(
        TrajectoryBatch::zeros(T + 1, 2 * E, &dims()),
        0,
        BatchCopyError::ShapeMismatch {
            field: "steps",
            message: T,
            batch: T + 1,
        },
    );
    check(
        TrajectoryBatch::zeros(T, 2 * E + 1, &dims()),
        0,
        BatchCopyError::ShapeMismatch {
            field: "envs",
            message: E,
            batch: 2 * E + 1,
        },
    );
    let wider = ModelDims {
        visual_len: V + 1,
        ..dims()
    };
    check(
        TrajectoryBatch::zeros(T, 2 * E, &wider),
        0,
        BatchCopyError::ShapeMismatch {
            field: "visual_len",
            message: V,
            batch: V + 1,
        },
    );
}

#[test]
fn drop_reasons_are_counted_by_class() {
    let mut counts = DropCounts::default();
    let errors = [
        MessageError::LayoutHashMismatch {
            expected: 1,
            got: 2,
        },
        MessageError::LayoutHashMismatch {
            expected: 1,
            got: 3,
        },
        MessageError::NonFinite {
            region: runtime::transport::Region::Rewards,
            index: 0,
            value: f32::NAN,
        },
        MessageError::BadDone {
            index: 1,
            value: 0.5,
        },
    ];
    for error in &errors {
        counts.count(DropReason::of(error));
    }
    counts.count(DropReason::UpdateRejected);
    assert_eq!(counts.total(), 5);
    assert_eq!(counts.get(DropReason::Layout), 2);
    assert_eq!(counts.get(DropReason::Magic), 0);
    assert_eq!(
        counts.breakdown(),
        "layout 2, non-finite 1, out-of-range 1, update-rejected 1"
    );
    assert_eq!(DropCounts::default().breakdown(), "");
}

#[test]
fn undecodable_remote_messages_are_counted_apart_from_other_runs_messages() {
    use remote::wire::{decode_trajectory, encode_trajectory};
    use runtime::transport::{TrajectoryHeader, TrajectoryLayout};
    let layout = TrajectoryLayout::new(2, 1, 3, 2).unwrap();
    let header = TrajectoryHeader::new(&layout, 5, 0, 4);
    let mut bytes = Vec::new();
    encode_trajectory(&mut bytes, "run-b", &header, &vec![0.0; layout.total_len()]);
    let mut counts = DropCounts::default();
    for error in [
        decode_trajectory(&bytes, "run-a").unwrap_err(),
        decode_trajectory(&bytes[..bytes.len() - 1], "run-b").unwrap_err(),
        decode_trajectory(b"garbage", "run-b").unwrap_err(),
    ] {
        counts.count(error.drop_reason());
    }
    assert_eq!(counts.breakdown(), "malformed 2, wrong-run 1");
}

#[test]
fn the_actor_count_shows_remote_actors_only_when_the_learner_listens() {
    let local = LinkActors {
        label: "local",
        connected: 2,
        decoded: None,
    };
    assert_eq!(describe_actors(&[local]), "2");
    let local = LinkActors {
        connected: 1,
        ..local
    };
    let remote = LinkActors {
        label: "remote",
        connected: 2,
        decoded: Some(57),
    };
    assert_eq!(
        describe_actors(&[local, remote]),
        "1 local + 2 remote (57 messages)"
    );
}

#[test]
fn sequence_gaps_count_lost_messages_not_restarts() {
    let mut gaps = SequenceGaps::default();
    assert_eq!(gaps.observe(0, 0), 0);
    assert_eq!(gaps.observe(0, 1), 0);
    assert_eq!(gaps.observe(0, 4), 2, "2 and 3 never arrived");
    assert_eq!(
        gaps.observe(1, 5),
        0,
        "first message of an actor: no history"
    );
    assert_eq!(gaps.observe(0, 0), 0, "actor 0 restarted");
    assert_eq!(gaps.observe(0, 2), 1);
    assert_eq!(gaps.lost(), 3);
}

#[test]
fn episode_summaries_become_records() {
    let record = EpisodeSummary {
        success: 1,
        actions: 8,
        shortest: 4,
        target: 12,
        scene_index: 3,
    }
    .record();
    assert!(record.success);
    assert_eq!(
        (record.actions, record.shortest, record.scene_index),
        (8, 4, 3)
    );
    assert_eq!(record.target.index(), 12);
    assert_eq!(record.spl_term(), 0.5);
}
