//! The bytes of the two messages on the network: the same headers and payloads as the
//! shared-memory path (`runtime::transport::messages`), written field by field in
//! little-endian order behind a preamble that names the run.
//!
//! Decoding only restores the structure (lengths, counts, the run id); whether the
//! message makes sense is decided afterwards by the same
//! [`validate`](runtime::transport::validate) / [`validate_weights`](runtime::transport::validate_weights)
//! the local path uses, so both paths accept exactly the same messages.
//!
//! # Preamble (both messages)
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `wire_magic` | u64 | [`WIRE_MAGIC`] ("PNAVWIRE") |
//! | `wire_version` | u16 | [`WIRE_VERSION`] |
//! | `kind` | u8 | 1 trajectory, 2 weights |
//! | `run_id_len` | u8 | ≤ 64 |
//! | `run_id` | bytes | the run the sender belongs to |
//!
//! # Trajectory body
//! The [`TrajectoryHeader`] fields in declaration order (`magic` u64, `version` u32,
//! `layout_hash` u64, `actor_id` u32, `sequence` u64, `policy_version` u64, `steps`,
//! `envs`, `visual_len`, `scores_len`, `num_actions`, `episode_count` u32), then
//! `episode_count` episode summaries (5 × u32 each), then `payload_len` u64 and the
//! payload's floats.
//!
//! # Weights body
//! The [`WeightsHeader`] fields (`magic` u64, `version` u32, `layout_hash` u64,
//! `policy_version` u64, `len` u64), then `payload_len` u64 and the floats.
//!
//! # Acknowledgements body (learner → remote actors, for flow control)
//! `count` u32, then `count` × (`actor_id` u32, `sequence` u64): the newest sequence
//! number the learner took from each remote actor.

use runtime::transport::services::MAX_RUN_ID_LEN;
use runtime::transport::{
    EpisodeSummary, Expectation, MAX_EPISODES_PER_MESSAGE, MessageError, TrajectoryHeader,
    TrajectoryView, WeightsExpectation, WeightsHeader, WeightsView, validate, validate_weights,
};

/// "PNAVWIRE" as little-endian bytes: rejects anything that is not a priornav message.
pub const WIRE_MAGIC: u64 = u64::from_le_bytes(*b"PNAVWIRE");
/// Bumped whenever the byte layout of this module changes.
pub const WIRE_VERSION: u16 = 1;

const KIND_TRAJECTORY: u8 = 1;
const KIND_WEIGHTS: u8 = 2;
const KIND_ACKS: u8 = 3;

/// Most acknowledgement entries one message may claim (remote actors of one run).
pub const MAX_ACK_ENTRIES: usize = 4096;

/// Why bytes from the network are not a message of this run. Every variant is a
/// rejected message, counted by the receiver; none reaches the weights.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The bytes end before the field.
    #[error("message truncated: {field} needs {needed} more bytes, {left} left")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Bytes it needs.
        needed: usize,
        /// Bytes that were left.
        left: usize,
    },
    /// Not a priornav wire message.
    #[error("not a priornav message (wire magic {got:#018x})")]
    WrongMagic {
        /// The first 8 bytes.
        got: u64,
    },
    /// Written by another wire version.
    #[error("wire version {got}, expected {expected}")]
    WrongWireVersion {
        /// Ours.
        expected: u16,
        /// Theirs.
        got: u16,
    },
    /// A weights message where a trajectory was expected, or an unknown kind.
    #[error("message kind {got}, expected {expected}")]
    WrongKind {
        /// Ours.
        expected: u8,
        /// Theirs.
        got: u8,
    },
    /// The sender belongs to another run.
    #[error("message of run {got:?}, this is run {expected:?}")]
    WrongRun {
        /// This run's id.
        expected: String,
        /// The sender's (lossy UTF-8).
        got: String,
    },
    /// More episode summaries than a message can hold.
    #[error("{count} episode summaries, at most {max}")]
    TooManyEpisodes {
        /// Claimed.
        count: usize,
        /// Allowed.
        max: usize,
    },
    /// Bytes left after the payload.
    #[error("{0} unexpected bytes after the payload")]
    TrailingBytes(usize),
}

impl WireError {
    /// True when the message is well formed but belongs to another run.
    pub fn is_wrong_run(&self) -> bool {
        matches!(self, WireError::WrongRun { .. })
    }

    /// How the learner counts a message refused for this.
    pub fn drop_reason(&self) -> runtime::transport::learner_link::DropReason {
        use runtime::transport::learner_link::DropReason;
        if self.is_wrong_run() {
            DropReason::WrongRun
        } else {
            DropReason::Malformed
        }
    }
}

/// A trajectory as it arrived from the network, owned (the header is boxed: its
/// episode table is 20 KiB). Only [`RemoteTrajectory::view`] reads it.
#[derive(Clone, Debug)]
pub struct RemoteTrajectory {
    header: Box<TrajectoryHeader>,
    payload: Vec<f32>,
}

impl RemoteTrajectory {
    /// Validates the message exactly as a shared-memory one is validated.
    pub fn view(&self, expected: &Expectation) -> Result<TrajectoryView<'_>, MessageError> {
        validate(&self.header, &self.payload, expected)
    }

    /// The header as received (not yet validated).
    pub fn raw_header(&self) -> &TrajectoryHeader {
        &self.header
    }
}

/// Weights as they arrived from the network, owned.
#[derive(Clone, Debug)]
pub struct RemoteWeights {
    header: WeightsHeader,
    payload: Vec<f32>,
}

impl RemoteWeights {
    /// Validates the message exactly as a shared-memory one is validated.
    pub fn view(&self, expected: &WeightsExpectation) -> Result<WeightsView<'_>, MessageError> {
        validate_weights(&self.header, &self.payload, expected)
    }
}

/// Appends the preamble of a `kind` message of `run_id` to `out`.
fn write_preamble(out: &mut Vec<u8>, kind: u8, run_id: &str) {
    out.extend_from_slice(&WIRE_MAGIC.to_le_bytes());
    out.extend_from_slice(&WIRE_VERSION.to_le_bytes());
    out.push(kind);
    // Run ids are checked to be at most 64 ASCII bytes where runs are created; a
    // longer one is cut here and then fails the receiver's run check.
    let id = &run_id.as_bytes()[..run_id.len().min(MAX_RUN_ID_LEN)];
    out.push(id.len() as u8);
    out.extend_from_slice(id);
}

fn write_floats(out: &mut Vec<u8>, values: &[f32]) {
    out.extend_from_slice(&(values.len() as u64).to_le_bytes());
    out.reserve(values.len() * 4);
    for value in values {
        out.extend_from_slice(&value.to_le_bytes());
    }
}

/// The most bytes a trajectory message with `payload_len` floats can take: the
/// preamble with the longest run id, the header, every episode entry a message may
/// hold, and the payload. The learner's session refuses anything larger while it
/// arrives (see [`open_listening`](crate::session::open_listening)).
pub const fn max_trajectory_bytes(payload_len: usize) -> usize {
    // magic, version, kind, run id length, run id.
    const PREAMBLE: usize = 8 + 2 + 1 + 1 + MAX_RUN_ID_LEN;
    // magic, version, layout hash, actor id, sequence, policy version, five u32
    // dimensions, episode count.
    const HEADER: usize = 8 + 4 + 8 + 4 + 8 + 8 + 5 * 4 + 4;
    const EPISODE: usize = 5 * 4;
    PREAMBLE + HEADER + MAX_EPISODES_PER_MESSAGE * EPISODE + 8 + payload_len * 4
}

/// The bytes of a trajectory message of `run_id` (`out` is cleared first, so one
/// buffer serves every send).
pub fn encode_trajectory(
    out: &mut Vec<u8>,
    run_id: &str,
    header: &TrajectoryHeader,
    payload: &[f32],
) {
    out.clear();
    write_preamble(out, KIND_TRAJECTORY, run_id);
    let h = header;
    out.extend_from_slice(&h.magic.to_le_bytes());
    out.extend_from_slice(&h.version.to_le_bytes());
    out.extend_from_slice(&h.layout_hash.to_le_bytes());
    out.extend_from_slice(&h.actor_id.to_le_bytes());
    out.extend_from_slice(&h.sequence.to_le_bytes());
    out.extend_from_slice(&h.policy_version.to_le_bytes());
    for value in [h.steps, h.envs, h.visual_len, h.scores_len, h.num_actions] {
        out.extend_from_slice(&value.to_le_bytes());
    }
    let episodes = h.episodes();
    out.extend_from_slice(&(episodes.len() as u32).to_le_bytes());
    for e in episodes {
        for value in [e.success, e.actions, e.shortest, e.target, e.scene_index] {
            out.extend_from_slice(&value.to_le_bytes());
        }
    }
    write_floats(out, payload);
}

/// The bytes of a weights message of `run_id`.
pub fn encode_weights(out: &mut Vec<u8>, run_id: &str, header: &WeightsHeader, payload: &[f32]) {
    out.clear();
    write_preamble(out, KIND_WEIGHTS, run_id);
    out.extend_from_slice(&header.magic.to_le_bytes());
    out.extend_from_slice(&header.version.to_le_bytes());
    out.extend_from_slice(&header.layout_hash.to_le_bytes());
    out.extend_from_slice(&header.policy_version.to_le_bytes());
    out.extend_from_slice(&header.len.to_le_bytes());
    write_floats(out, payload);
}

/// The bytes of an acknowledgements message of `run_id`: (actor id, newest sequence
/// taken) for each remote actor.
pub fn encode_acks(out: &mut Vec<u8>, run_id: &str, acks: &[(u32, u64)]) {
    out.clear();
    write_preamble(out, KIND_ACKS, run_id);
    let count = acks.len().min(MAX_ACK_ENTRIES);
    out.extend_from_slice(&(count as u32).to_le_bytes());
    for &(actor_id, sequence) in &acks[..count] {
        out.extend_from_slice(&actor_id.to_le_bytes());
        out.extend_from_slice(&sequence.to_le_bytes());
    }
}

/// Restores an acknowledgements message of `run_id`.
pub fn decode_acks(bytes: &[u8], run_id: &str) -> Result<Vec<(u32, u64)>, WireError> {
    let mut r = Reader { bytes };
    read_preamble(&mut r, KIND_ACKS, run_id)?;
    let count = r.u32("ack_count")? as usize;
    if count > MAX_ACK_ENTRIES {
        return Err(WireError::TooManyEpisodes {
            count,
            max: MAX_ACK_ENTRIES,
        });
    }
    let mut acks = Vec::with_capacity(count);
    for _ in 0..count {
        acks.push((r.u32("ack.actor_id")?, r.u64("ack.sequence")?));
    }
    r.finish()?;
    Ok(acks)
}

/// A bounds-checked little-endian reader.
struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], WireError> {
        if self.bytes.len() < n {
            return Err(WireError::Truncated {
                field,
                needed: n,
                left: self.bytes.len(),
            });
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], WireError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(field, N)?);
        Ok(out)
    }

    fn u8(&mut self, field: &'static str) -> Result<u8, WireError> {
        Ok(self.array::<1>(field)?[0])
    }

    fn u16(&mut self, field: &'static str) -> Result<u16, WireError> {
        self.array(field).map(u16::from_le_bytes)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, WireError> {
        self.array(field).map(u32::from_le_bytes)
    }

    fn u64(&mut self, field: &'static str) -> Result<u64, WireError> {
        self.array(field).map(u64::from_le_bytes)
    }

    /// `payload_len` u64 and that many floats; the length is checked against the bytes
    /// that are there before anything is allocated.
    fn floats(&mut self) -> Result<Vec<f32>, WireError> {
        let len = self.u64("payload_len")?;
        let needed = usize::try_from(len)
            .ok()
            .and_then(|n| n.checked_mul(4))
            .unwrap_or(usize::MAX);
        let bytes = self.take("payload", needed)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|chunk| f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]))
            .collect())
    }

    fn finish(&self) -> Result<(), WireError> {
        match self.bytes.len() {
            0 => Ok(()),
            extra => Err(WireError::TrailingBytes(extra)),
        }
    }
}

/// Reads and checks the preamble: a `kind` message of `run_id`.
fn read_preamble(reader: &mut Reader<'_>, kind: u8, run_id: &str) -> Result<(), WireError> {
    let magic = reader.u64("wire_magic")?;
    if magic != WIRE_MAGIC {
        return Err(WireError::WrongMagic { got: magic });
    }
    let version = reader.u16("wire_version")?;
    if version != WIRE_VERSION {
        return Err(WireError::WrongWireVersion {
            expected: WIRE_VERSION,
            got: version,
        });
    }
    let got_kind = reader.u8("kind")?;
    if got_kind != kind {
        return Err(WireError::WrongKind {
            expected: kind,
            got: got_kind,
        });
    }
    let id_len = reader.u8("run_id_len")? as usize;
    let id = reader.take("run_id", id_len)?;
    if id != run_id.as_bytes() {
        return Err(WireError::WrongRun {
            expected: run_id.to_string(),
            got: String::from_utf8_lossy(id).into_owned(),
        });
    }
    Ok(())
}

/// Restores a trajectory message of `run_id` from its bytes (not yet validated: see
/// [`RemoteTrajectory::view`]).
pub fn decode_trajectory(bytes: &[u8], run_id: &str) -> Result<RemoteTrajectory, WireError> {
    let mut r = Reader { bytes };
    read_preamble(&mut r, KIND_TRAJECTORY, run_id)?;
    let mut header = Box::new(TrajectoryHeader::default());
    header.magic = r.u64("magic")?;
    header.version = r.u32("version")?;
    header.layout_hash = r.u64("layout_hash")?;
    header.actor_id = r.u32("actor_id")?;
    header.sequence = r.u64("sequence")?;
    header.policy_version = r.u64("policy_version")?;
    header.steps = r.u32("steps")?;
    header.envs = r.u32("envs")?;
    header.visual_len = r.u32("visual_len")?;
    header.scores_len = r.u32("scores_len")?;
    header.num_actions = r.u32("num_actions")?;
    let count = r.u32("episode_count")? as usize;
    if count > MAX_EPISODES_PER_MESSAGE {
        return Err(WireError::TooManyEpisodes {
            count,
            max: MAX_EPISODES_PER_MESSAGE,
        });
    }
    for slot in header.episodes.iter_mut().take(count) {
        *slot = EpisodeSummary {
            success: r.u32("episode.success")?,
            actions: r.u32("episode.actions")?,
            shortest: r.u32("episode.shortest")?,
            target: r.u32("episode.target")?,
            scene_index: r.u32("episode.scene_index")?,
        };
    }
    // Bounded by MAX_EPISODES_PER_MESSAGE (1024) just above.
    header.episode_count = count as u32;
    let payload = r.floats()?;
    r.finish()?;
    Ok(RemoteTrajectory { header, payload })
}

/// Restores a weights message of `run_id` from its bytes (not yet validated: see
/// [`RemoteWeights::view`]).
pub fn decode_weights(bytes: &[u8], run_id: &str) -> Result<RemoteWeights, WireError> {
    let mut r = Reader { bytes };
    read_preamble(&mut r, KIND_WEIGHTS, run_id)?;
    let header = WeightsHeader {
        magic: r.u64("magic")?,
        version: r.u32("version")?,
        layout_hash: r.u64("layout_hash")?,
        policy_version: r.u64("policy_version")?,
        len: r.u64("len")?,
    };
    let payload = r.floats()?;
    r.finish()?;
    Ok(RemoteWeights { header, payload })
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::transport::{TrajectoryLayout, ValueDomain, encode_index};

    const RUN: &str = "wire-test-1";

    fn layout() -> TrajectoryLayout {
        TrajectoryLayout::new(3, 2, 5, 4).unwrap()
    }

    fn expectation() -> Expectation {
        Expectation {
            layout_hash: 0xfeed,
            layout: layout(),
            num_actions: 6,
            domain: ValueDomain::ANY_FINITE,
        }
    }

    /// A valid trajectory with two episodes and distinct payload values.
    fn sample() -> (TrajectoryHeader, Vec<f32>) {
        let layout = layout();
        let mut header = TrajectoryHeader::new(&layout, 0xfeed, 7, 6);
        header.sequence = 41;
        header.policy_version = 9;
        for target in [3, 11] {
            header
                .push_episode(EpisodeSummary {
                    success: 1,
                    actions: 12,
                    shortest: 6,
                    target,
                    scene_index: 2,
                })
                .unwrap();
        }
        let mut payload = vec![0.25f32; layout.total_len()];
        {
            let regions = layout.split_mut(&mut payload).unwrap();
            for (i, v) in regions.visual.iter_mut().enumerate() {
                *v = i as f32 * 0.5;
            }
            regions.targets.fill(encode_index(4));
            regions.actions.fill(encode_index(5));
            regions.dones.fill(0.0);
            regions.behaviour_log_probs.fill(-1.5);
        }
        (header, payload)
    }

    #[test]
    fn a_trajectory_survives_the_round_trip_and_validates_like_the_original() {
        let (header, payload) = sample();
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, RUN, &header, &payload);
        let remote = decode_trajectory(&bytes, RUN).unwrap();
        assert_eq!(remote.raw_header(), &header);
        let view = remote.view(&expectation()).unwrap();
        let original = validate(&header, &payload, &expectation()).unwrap();
        assert_eq!(view.visual(), original.visual());
        assert_eq!(view.episodes(), original.episodes());
        assert_eq!(view.actor_id(), 7);
        assert_eq!(view.sequence(), 41);
        assert_eq!(view.policy_version(), 9);
    }

    #[test]
    fn weights_survive_the_round_trip() {
        let params: Vec<f32> = (0..10).map(|i| i as f32 - 3.5).collect();
        let header = WeightsHeader::new(0xabc, 17, params.len());
        let mut bytes = Vec::new();
        encode_weights(&mut bytes, RUN, &header, &params);
        let remote = decode_weights(&bytes, RUN).unwrap();
        let view = remote
            .view(&WeightsExpectation {
                layout_hash: 0xabc,
                len: 10,
            })
            .unwrap();
        assert_eq!(view.policy_version, 17);
        assert_eq!(view.params, &params[..]);
    }

    #[test]
    fn acknowledgements_survive_the_round_trip_and_are_checked() {
        let acks = [(7u32, 41u64), (9, 0)];
        let mut bytes = Vec::new();
        encode_acks(&mut bytes, RUN, &acks);
        assert_eq!(decode_acks(&bytes, RUN).unwrap(), acks);
        assert!(decode_acks(&bytes, "other").unwrap_err().is_wrong_run());
        assert!(decode_acks(&bytes[..bytes.len() - 1], RUN).is_err());
    }

    #[test]
    fn another_runs_message_is_refused_by_name() {
        let (header, payload) = sample();
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, "other-run", &header, &payload);
        let error = decode_trajectory(&bytes, RUN).unwrap_err();
        assert!(error.is_wrong_run(), "{error}");
        assert!(error.to_string().contains("other-run"), "{error}");
    }

    #[test]
    fn every_truncation_is_an_error_never_a_panic() {
        let (header, payload) = sample();
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, RUN, &header, &payload);
        for cut in 0..bytes.len() {
            assert!(
                decode_trajectory(&bytes[..cut], RUN).is_err(),
                "{cut} of {} bytes decoded",
                bytes.len()
            );
        }
        bytes.push(0);
        assert_eq!(
            decode_trajectory(&bytes, RUN).unwrap_err(),
            WireError::TrailingBytes(1)
        );
    }

    #[test]
    fn the_largest_trajectory_message_is_exactly_the_bound_the_learner_accepts() {
        let layout = layout();
        let mut header = TrajectoryHeader::new(&layout, 0xfeed, 7, 6);
        for _ in 0..MAX_EPISODES_PER_MESSAGE {
            header.push_episode(EpisodeSummary::default()).unwrap();
        }
        let longest_run_id = "r".repeat(MAX_RUN_ID_LEN);
        let payload = vec![0.0f32; layout.total_len()];
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, &longest_run_id, &header, &payload);
        assert_eq!(bytes.len(), max_trajectory_bytes(layout.total_len()));
        // A message with fewer episodes and a shorter id stays under it.
        let (header, payload) = sample();
        encode_trajectory(&mut bytes, RUN, &header, &payload);
        assert!(bytes.len() < max_trajectory_bytes(layout.total_len()));
    }

    #[test]
    fn weights_are_not_a_trajectory_and_garbage_is_nothing() {
        let header = WeightsHeader::new(1, 1, 1);
        let mut bytes = Vec::new();
        encode_weights(&mut bytes, RUN, &header, &[0.5]);
        assert!(matches!(
            decode_trajectory(&bytes, RUN),
            Err(WireError::WrongKind { .. })
        ));
        assert!(matches!(
            decode_trajectory(b"hello, learner!!", RUN),
            Err(WireError::WrongMagic { .. })
        ));
    }

    #[test]
    fn a_huge_claimed_payload_is_refused_before_allocating() {
        let (header, _) = sample();
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, RUN, &header, &[]);
        // Overwrite payload_len (the last 8 bytes) with an absurd length.
        let at = bytes.len() - 8;
        bytes[at..].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(
            decode_trajectory(&bytes, RUN),
            Err(WireError::Truncated {
                field: "payload",
                ..
            })
        ));
    }

    #[test]
    fn a_decoded_message_with_bad_values_fails_the_shared_validation() {
        let (header, mut payload) = sample();
        let layout = layout();
        layout.split_mut(&mut payload).unwrap().rewards[0] = f32::NAN;
        let mut bytes = Vec::new();
        encode_trajectory(&mut bytes, RUN, &header, &payload);
        let remote = decode_trajectory(&bytes, RUN).unwrap();
        assert!(matches!(
            remote.view(&expectation()),
            Err(MessageError::NonFinite { .. })
        ));
    }
}
