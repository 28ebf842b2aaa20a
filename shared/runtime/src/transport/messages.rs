//! The two shared-memory message types (trajectories actor → learner, weights learner →
//! actors), their payload layout, and the validation every received message passes
//! before anyone reads it.
//!
//! Messages are plain data: a `#[repr(C)]` user header with fixed-size fields and one
//! `[f32]` payload slice. Integers that live in the payload (targets, actions) are stored
//! as `f32` bit patterns (`f32::from_bits` / `to_bits`), so the whole payload is one
//! slice that can be loaned, written in place and read in place.
//!
//! # Trajectory header ([`TrajectoryHeader`])
//!
//! | field | type | shape | units / meaning |
//! |---|---|---|---|
//! | `magic` | u64 | 1 | [`TRAJECTORY_MAGIC`] ("PNAVTRAJ") |
//! | `version` | u32 | 1 | [`MESSAGE_VERSION`] |
//! | `layout_hash` | u64 | 1 | caller's hash of observation layout + model layout |
//! | `actor_id` | u32 | 1 | which actor sent it |
//! | `sequence` | u64 | 1 | per-publisher message counter, from 0, +1 per send |
//! | `policy_version` | u64 | 1 | version of the weights that chose the actions |
//! | `steps` | u32 | 1 | T |
//! | `envs` | u32 | 1 | E |
//! | `visual_len` | u32 | 1 | V, floats of visual input per step and env |
//! | `scores_len` | u32 | 1 | C, detector scores per step and env |
//! | `num_actions` | u32 | 1 | \|A\| |
//! | `episode_count` | u32 | 1 | used entries of `episodes` |
//! | `episodes` | [`EpisodeSummary`] | [`MAX_EPISODES_PER_MESSAGE`] | episodes that ended in this trajectory |
//!
//! # Trajectory payload (`[f32]`, regions in this order, see [`TrajectoryLayout`])
//!
//! | region | stored as | shape | units / meaning |
//! |---|---|---|---|
//! | visual | f32 | [T+1][E][V] | stacked frames; row T is the bootstrap observation |
//! | scores | f32 | [T+1][E][C] | detector scores |
//! | targets | u32 bits | [T+1][E] | target category, < 53 |
//! | actions | u32 bits | [T][E] | action index, < \|A\| |
//! | rewards | f32 | [T][E] | reward of the step |
//! | dones | f32 | [T][E] | 1.0 if the episode ended with this step, else 0.0 |
//! | behaviour log-probs | f32 | [T][E] | log μ(a_t \| x_t) ≤ 0 of the acting policy |
//!
//! # Weights ([`WeightsHeader`] + `[f32]` payload)
//!
//! | field | type | shape | units / meaning |
//! |---|---|---|---|
//! | `magic` | u64 | 1 | [`WEIGHTS_MAGIC`] ("PNAVWGTS") |
//! | `version` | u32 | 1 | [`MESSAGE_VERSION`] |
//! | `layout_hash` | u64 | 1 | the parameter layout's hash |
//! | `policy_version` | u64 | 1 | learner updates applied to these weights |
//! | `len` | u64 | 1 | number of parameters P |
//! | payload | f32 | [P] | the flat parameter buffer |

use super::domain::{DomainValues, OutsideDomain, ValueDomain};
use super::region::Region;
use iceoryx2::prelude::ZeroCopySend;
use sim::catalog::RoomType;
use sim::catalog::{Class, NUM_CATEGORIES};
use sim::metrics::EpisodeRecord;
use std::ops::Range;

/// "PNAVTRAJ" as little-endian bytes: rejects anything that is not a trajectory.
pub const TRAJECTORY_MAGIC: u64 = u64::from_le_bytes(*b"PNAVTRAJ");
/// "PNAVWGTS" as little-endian bytes: rejects anything that is not a weights message.
pub const WEIGHTS_MAGIC: u64 = u64::from_le_bytes(*b"PNAVWGTS");
/// Bumped whenever a header or payload layout changes, so old and new processes refuse
/// each other instead of misreading.
pub const MESSAGE_VERSION: u32 = 1;
/// Upper bound on T × E in one message. 1024 covers the default 20 × 16 = 320 with room
/// for longer rollouts or more environments, while keeping the episode table below
/// (one entry per possible episode end) at 20 KiB.
pub const MAX_ENV_STEPS_PER_MESSAGE: usize = 1024;
/// An episode ends at most once per environment step, so a trajectory of at most
/// [`MAX_ENV_STEPS_PER_MESSAGE`] env steps can never end more episodes than this: no
/// summary ever has to be dropped.
pub const MAX_EPISODES_PER_MESSAGE: usize = MAX_ENV_STEPS_PER_MESSAGE;
/// Upper bound on V and C, only there so that a corrupt header cannot make length
/// arithmetic overflow: 4 frames × 16 rays × 17 floats = 1088 by default, the paper's
/// 2048-d ResNet features × 4 frames = 8192 is the largest sensible input.
pub const MAX_FEATURE_LEN: usize = 1 << 16;

/// Encodes a small integer (category, action) as the `f32` payload stores it.
pub fn encode_index(value: u32) -> f32 {
    f32::from_bits(value)
}

/// Decodes a payload `f32` written by [`encode_index`].
pub fn decode_index(stored: f32) -> u32 {
    stored.to_bits()
}

/// One episode that ended inside a trajectory.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("priornav::EpisodeSummary/1")]
pub struct EpisodeSummary {
    /// 1 if the episode succeeded, else 0.
    pub success: u32,
    /// P: actions the agent took (≥ 1).
    pub actions: u32,
    /// L: the shortest possible number of actions from the start (≥ 1).
    pub shortest: u32,
    /// Target category index (< 53).
    pub target: u32,
    /// Index of the scene within the actor's room type.
    pub scene_index: u32,
}

impl EpisodeSummary {
    /// The summary of a finished episode as a trajectory header carries it; `None`
    /// for an inconsistent record (no action, no shortest path, or a success shorter
    /// than the shortest path), which validation would refuse.
    pub fn of_record(record: &EpisodeRecord) -> Option<EpisodeSummary> {
        let summary = EpisodeSummary {
            success: u32::from(record.success),
            actions: record.actions,
            shortest: record.shortest,
            // At most 53 categories.
            target: record.target.index() as u32,
            scene_index: record.scene_index,
        };
        let consistent = summary.actions >= 1
            && summary.shortest >= 1
            && !(record.success && summary.shortest > summary.actions);
        consistent.then_some(summary)
    }

    /// The episode as the metrics window records it (the inverse of
    /// [`EpisodeSummary::of_record`] on a validated summary).
    pub fn record(&self) -> EpisodeRecord {
        EpisodeRecord {
            success: self.success == 1,
            actions: self.actions,
            shortest: self.shortest,
            // Validation guarantees target < 53, so it fits a u8.
            target: Class(self.target.min(u32::from(u8::MAX)) as u8),
            scene_index: self.scene_index,
        }
    }
}

/// The fixed user header of a trajectory message (see the module table).
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("priornav::TrajectoryHeader/1")]
pub struct TrajectoryHeader {
    /// [`TRAJECTORY_MAGIC`].
    pub magic: u64,
    /// [`MESSAGE_VERSION`].
    pub version: u32,
    /// Hash of observation layout + model layout, chosen by the caller.
    pub layout_hash: u64,
    /// Sending actor.
    pub actor_id: u32,
    /// Per-publisher counter, +1 per send.
    pub sequence: u64,
    /// Version of the weights that acted.
    pub policy_version: u64,
    /// T.
    pub steps: u32,
    /// E.
    pub envs: u32,
    /// V.
    pub visual_len: u32,
    /// C.
    pub scores_len: u32,
    /// |A|.
    pub num_actions: u32,
    /// Used entries of `episodes`.
    pub episode_count: u32,
    /// [MAX_EPISODES_PER_MESSAGE]; entries past `episode_count` are zero.
    pub episodes: [EpisodeSummary; MAX_EPISODES_PER_MESSAGE],
}

impl Default for TrajectoryHeader {
    /// An all-zero header (zero magic, so it never validates): what a fresh loan holds.
    fn default() -> Self {
        TrajectoryHeader {
            magic: 0,
            version: 0,
            layout_hash: 0,
            actor_id: 0,
            sequence: 0,
            policy_version: 0,
            steps: 0,
            envs: 0,
            visual_len: 0,
            scores_len: 0,
            num_actions: 0,
            episode_count: 0,
            episodes: [EpisodeSummary::default(); MAX_EPISODES_PER_MESSAGE],
        }
    }
}

impl std::fmt::Debug for TrajectoryHeader {
    /// Prints only the used episode entries, not the whole fixed table.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let used = (self.episode_count as usize).min(MAX_EPISODES_PER_MESSAGE);
        f.debug_struct("TrajectoryHeader")
            .field("magic", &format_args!("{:#018x}", self.magic))
            .field("version", &self.version)
            .field("layout_hash", &format_args!("{:#018x}", self.layout_hash))
            .field("actor_id", &self.actor_id)
            .field("sequence", &self.sequence)
            .field("policy_version", &self.policy_version)
            .field("steps", &self.steps)
            .field("envs", &self.envs)
            .field("visual_len", &self.visual_len)
            .field("scores_len", &self.scores_len)
            .field("num_actions", &self.num_actions)
            .field("episode_count", &self.episode_count)
            .field("episodes", &&self.episodes[..used])
            .finish()
    }
}

impl TrajectoryHeader {
    /// A valid header for `layout` with no episodes, sequence 0 and policy version 0.
    pub fn new(
        layout: &TrajectoryLayout,
        layout_hash: u64,
        actor_id: u32,
        num_actions: u32,
    ) -> Self {
        TrajectoryHeader {
            magic: TRAJECTORY_MAGIC,
            version: MESSAGE_VERSION,
            layout_hash,
            actor_id,
            // Bounded by TrajectoryLayout::new (T × E ≤ 1024, V and C ≤ 2^16).
            steps: layout.steps as u32,
            envs: layout.envs as u32,
            visual_len: layout.visual_len as u32,
            scores_len: layout.scores_len as u32,
            num_actions,
            ..TrajectoryHeader::default()
        }
    }

    /// The used episode summaries, `[episode_count]` (clamped to the table size).
    pub fn episodes(&self) -> &[EpisodeSummary] {
        &self.episodes[..(self.episode_count as usize).min(MAX_EPISODES_PER_MESSAGE)]
    }

    /// Appends an episode summary; fails when the table is full.
    pub fn push_episode(&mut self, summary: EpisodeSummary) -> Result<(), MessageError> {
        let used = self.episode_count as usize;
        if used >= MAX_EPISODES_PER_MESSAGE {
            return Err(MessageError::TooManyEpisodes {
                count: used + 1,
                max: MAX_EPISODES_PER_MESSAGE,
            });
        }
        self.episodes[used] = summary;
        self.episode_count += 1;
        Ok(())
    }

    /// Forgets all episode summaries (a fresh loan may hold a previous message's table).
    pub fn clear_episodes(&mut self) {
        self.episode_count = 0;
    }
}

/// The fixed user header of a weights message (see the module table).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("priornav::WeightsHeader/1")]
pub struct WeightsHeader {
    /// [`WEIGHTS_MAGIC`].
    pub magic: u64,
    /// [`MESSAGE_VERSION`].
    pub version: u32,
    /// Parameter layout hash.
    pub layout_hash: u64,
    /// Learner updates applied to these weights.
    pub policy_version: u64,
    /// P, the number of parameters.
    pub len: u64,
}

impl WeightsHeader {
    /// A valid header for `len` parameters of the layout `layout_hash`.
    pub fn new(layout_hash: u64, policy_version: u64, len: usize) -> Self {
        WeightsHeader {
            magic: WEIGHTS_MAGIC,
            version: MESSAGE_VERSION,
            layout_hash,
            policy_version,
            len: len as u64,
        }
    }
}

/// Why a message (or a layout) is refused. The receiver counts and drops such a
/// message; it never reaches the learner or the weights.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MessageError {
    /// The header's magic is not the one of this message type.
    #[error("wrong magic: expected {expected:#018x}, got {got:#018x}")]
    WrongMagic {
        /// The magic of the expected message type.
        expected: u64,
        /// The header's magic.
        got: u64,
    },
    /// The header was written by an incompatible message version.
    #[error("wrong message version: expected {expected}, got {got}")]
    WrongVersion {
        /// [`MESSAGE_VERSION`].
        expected: u32,
        /// The header's version.
        got: u32,
    },
    /// Observation or model layout differ between sender and receiver.
    #[error("layout hash mismatch: expected {expected:#018x}, got {got:#018x}")]
    LayoutHashMismatch {
        /// The receiver's layout hash.
        expected: u64,
        /// The header's layout hash.
        got: u64,
    },
    /// A dimension (T, E, V, C, |A|, weight count) differs from what the receiver expects.
    #[error("header field `{field}` is {got}, expected {expected}")]
    DimensionMismatch {
        /// Header field name.
        field: &'static str,
        /// The receiver's value.
        expected: u64,
        /// The header's value.
        got: u64,
    },
    /// A dimension is zero or too large for a message.
    #[error("`{field}` = {got} is outside 1..={max}")]
    DimensionOutOfBounds {
        /// Dimension name.
        field: &'static str,
        /// The offending value.
        got: u64,
        /// The largest allowed value.
        max: u64,
    },
    /// The payload slice's length is not what the header's dimensions imply
    /// (a truncated or oversized payload).
    #[error("payload holds {got} floats, the header implies {expected}")]
    PayloadLength {
        /// Length implied by the header.
        expected: usize,
        /// The slice's length.
        got: usize,
    },
    /// More episode summaries than the table holds or than env steps in the message.
    #[error("{count} episode summaries, at most {max} allowed")]
    TooManyEpisodes {
        /// Claimed or attempted count.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// A float is NaN or infinite.
    #[error("non-finite value {value} in region {region} at flat index {index}")]
    NonFinite {
        /// The region.
        region: Region,
        /// Flat index within the region.
        index: usize,
        /// The value.
        value: f32,
    },
    /// An action is not below |A|.
    #[error("action {action} at flat index {index} is not below num_actions = {num_actions}")]
    ActionOutOfRange {
        /// Flat index `[t][e]`.
        index: usize,
        /// The decoded action.
        action: u32,
        /// |A|.
        num_actions: u32,
    },
    /// A target category is not below 53.
    #[error("target {target} at flat index {index} is not below {NUM_CATEGORIES}")]
    TargetOutOfRange {
        /// Flat index `[t][e]`.
        index: usize,
        /// The decoded target.
        target: u32,
    },
    /// A done flag is neither 0.0 nor 1.0.
    #[error("done flag {value} at flat index {index} is neither 0 nor 1")]
    BadDone {
        /// Flat index `[t][e]`.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A log-probability is positive (a probability above 1).
    #[error("behaviour log-prob {value} at flat index {index} is positive")]
    PositiveLogProb {
        /// Flat index `[t][e]`.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A finite value outside the task's domain ([`ValueDomain`]): a reward that is
    /// not one of the task's, an observation beyond its bound, a log-probability below
    /// what the sampler can give.
    #[error(
        "{region} value {value} at flat index {index} is outside the task's domain ({allowed})"
    )]
    OutOfDomain {
        /// The region holding it.
        region: Region,
        /// Index within the region.
        index: usize,
        /// The value.
        value: f32,
        /// What the region allows, in words.
        allowed: String,
    },
    /// An episode summary's field is impossible.
    #[error("episode summary {index}: `{field}` = {value} is invalid ({reason})")]
    BadEpisode {
        /// Index in the episode table.
        index: usize,
        /// Field name.
        field: &'static str,
        /// The value.
        value: u32,
        /// What a valid value looks like.
        reason: &'static str,
    },
}

impl From<OutsideDomain> for MessageError {
    fn from(outside: OutsideDomain) -> MessageError {
        MessageError::OutOfDomain {
            region: outside.region,
            index: outside.index,
            value: outside.value,
            allowed: outside.allowed,
        }
    }
}

/// The shape of one trajectory message: T steps of E environments with V visual and C
/// score floats per step. Computes the payload's region offsets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrajectoryLayout {
    /// T.
    pub steps: usize,
    /// E.
    pub envs: usize,
    /// V.
    pub visual_len: usize,
    /// C.
    pub scores_len: usize,
}

fn check_bounds(field: &'static str, got: usize, max: usize) -> Result<(), MessageError> {
    if got == 0 || got > max {
        return Err(MessageError::DimensionOutOfBounds {
            field,
            got: got as u64,
            max: max as u64,
        });
    }
    Ok(())
}

impl TrajectoryLayout {
    /// A layout; T, E, V, C must be ≥ 1, T × E ≤ [`MAX_ENV_STEPS_PER_MESSAGE`] and V, C ≤
    /// [`MAX_FEATURE_LEN`] (so every length below fits comfortably in `usize`).
    pub fn new(
        steps: usize,
        envs: usize,
        visual_len: usize,
        scores_len: usize,
    ) -> Result<Self, MessageError> {
        check_bounds("steps", steps, MAX_ENV_STEPS_PER_MESSAGE)?;
        check_bounds("envs", envs, MAX_ENV_STEPS_PER_MESSAGE)?;
        check_bounds("steps * envs", steps * envs, MAX_ENV_STEPS_PER_MESSAGE)?;
        check_bounds("visual_len", visual_len, MAX_FEATURE_LEN)?;
        check_bounds("scores_len", scores_len, MAX_FEATURE_LEN)?;
        Ok(TrajectoryLayout {
            steps,
            envs,
            visual_len,
            scores_len,
        })
    }

    /// (T+1) × E: rows of observations.
    fn observation_rows(&self) -> usize {
        (self.steps + 1) * self.envs
    }

    /// T × E: rows of per-step values.
    fn step_rows(&self) -> usize {
        self.steps * self.envs
    }

    /// Region lengths in payload order.
    fn region_lengths(&self) -> [(Region, usize); 7] {
        let obs = self.observation_rows();
        let step = self.step_rows();
        [
            (Region::Visual, obs * self.visual_len),
            (Region::Scores, obs * self.scores_len),
            (Region::Targets, obs),
            (Region::Actions, step),
            (Region::Rewards, step),
            (Region::Dones, step),
            (Region::BehaviourLogProbs, step),
        ]
    }

    /// The range of `region` within the payload. [`Region::Weights`] is not part of a
    /// trajectory and yields an empty range.
    pub fn range(&self, region: Region) -> Range<usize> {
        let mut start = 0;
        for (r, len) in self.region_lengths() {
            if r == region {
                return start..start + len;
            }
            start += len;
        }
        0..0
    }

    /// Total payload length in floats:
    /// (T+1)·E·(V + C + 1) + 4·T·E.
    pub fn total_len(&self) -> usize {
        self.region_lengths().iter().map(|(_, len)| len).sum()
    }

    /// Splits a payload of [`Self::total_len`] floats into its regions for writing.
    pub fn split_mut<'a>(
        &self,
        payload: &'a mut [f32],
    ) -> Result<TrajectoryRegionsMut<'a>, MessageError> {
        if payload.len() != self.total_len() {
            return Err(MessageError::PayloadLength {
                expected: self.total_len(),
                got: payload.len(),
            });
        }
        let [visual, scores, targets, actions, rewards, dones, logp] =
            self.region_lengths().map(|(_, len)| len);
        let (visual_s, rest) = payload.split_at_mut(visual);
        let (scores_s, rest) = rest.split_at_mut(scores);
        let (targets_s, rest) = rest.split_at_mut(targets);
        let (actions_s, rest) = rest.split_at_mut(actions);
        let (rewards_s, rest) = rest.split_at_mut(rewards);
        let (dones_s, logp_s) = rest.split_at_mut(dones);
        debug_assert_eq!(logp_s.len(), logp);
        Ok(TrajectoryRegionsMut {
            visual: visual_s,
            scores: scores_s,
            targets: targets_s,
            actions: actions_s,
            rewards: rewards_s,
            dones: dones_s,
            behaviour_log_probs: logp_s,
        })
    }

    /// Splits a payload of [`Self::total_len`] floats into its regions for reading.
    fn split<'a>(&self, payload: &'a [f32]) -> TrajectoryRegions<'a> {
        let region = |r: Region| &payload[self.range(r)];
        TrajectoryRegions {
            visual: region(Region::Visual),
            scores: region(Region::Scores),
            targets: region(Region::Targets),
            actions: region(Region::Actions),
            rewards: region(Region::Rewards),
            dones: region(Region::Dones),
            behaviour_log_probs: region(Region::BehaviourLogProbs),
        }
    }
}

/// Mutable views of every region of a trajectory payload, written in place.
/// Targets and actions take [`encode_index`] values; dones take 0.0 / 1.0.
#[derive(Debug)]
pub struct TrajectoryRegionsMut<'a> {
    /// [T+1][E][V]
    pub visual: &'a mut [f32],
    /// [T+1][E][C]
    pub scores: &'a mut [f32],
    /// [T+1][E], u32 bits
    pub targets: &'a mut [f32],
    /// [T][E], u32 bits
    pub actions: &'a mut [f32],
    /// [T][E]
    pub rewards: &'a mut [f32],
    /// [T][E], 0.0 or 1.0
    pub dones: &'a mut [f32],
    /// [T][E], ≤ 0
    pub behaviour_log_probs: &'a mut [f32],
}

/// Read-only regions, only reachable through a validated [`TrajectoryView`].
#[derive(Clone, Copy, Debug)]
pub(super) struct TrajectoryRegions<'a> {
    pub(super) visual: &'a [f32],
    pub(super) scores: &'a [f32],
    pub(super) targets: &'a [f32],
    pub(super) actions: &'a [f32],
    pub(super) rewards: &'a [f32],
    pub(super) dones: &'a [f32],
    pub(super) behaviour_log_probs: &'a [f32],
}

/// What a receiver expects of every trajectory; anything else is refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Expectation {
    /// Observation + model layout hash.
    pub layout_hash: u64,
    /// T, E, V, C.
    pub layout: TrajectoryLayout,
    /// |A|.
    pub num_actions: u32,
    /// The values the task can produce: a finite value outside is refused too.
    pub domain: ValueDomain,
}

/// A validated trajectory, read in place from the received sample. Only
/// [`validate`] creates one.
#[derive(Clone, Copy, Debug)]
pub struct TrajectoryView<'a> {
    header: &'a TrajectoryHeader,
    layout: TrajectoryLayout,
    regions: TrajectoryRegions<'a>,
}

impl<'a> TrajectoryView<'a> {
    /// The header (already checked).
    pub fn header(&self) -> &'a TrajectoryHeader {
        self.header
    }
    /// T, E, V, C.
    pub fn layout(&self) -> TrajectoryLayout {
        self.layout
    }
    /// Sending actor.
    pub fn actor_id(&self) -> u32 {
        self.header.actor_id
    }
    /// Per-publisher message counter.
    pub fn sequence(&self) -> u64 {
        self.header.sequence
    }
    /// Version of the weights that acted.
    pub fn policy_version(&self) -> u64 {
        self.header.policy_version
    }
    /// [T+1][E][V]
    pub fn visual(&self) -> &'a [f32] {
        self.regions.visual
    }
    /// [T+1][E][C]
    pub fn scores(&self) -> &'a [f32] {
        self.regions.scores
    }
    /// [T+1][E] target categories.
    pub fn targets(&self) -> impl ExactSizeIterator<Item = u32> + 'a {
        self.regions.targets.iter().map(|&v| decode_index(v))
    }
    /// [T][E] actions.
    pub fn actions(&self) -> impl ExactSizeIterator<Item = u32> + 'a {
        self.regions.actions.iter().map(|&v| decode_index(v))
    }
    /// [T][E]
    pub fn rewards(&self) -> &'a [f32] {
        self.regions.rewards
    }
    /// [T][E] episode-end flags.
    pub fn dones(&self) -> impl ExactSizeIterator<Item = bool> + 'a {
        self.regions.dones.iter().map(|&v| v == 1.0)
    }
    /// [T][E] log μ(a_t | x_t).
    pub fn behaviour_log_probs(&self) -> &'a [f32] {
        self.regions.behaviour_log_probs
    }
    /// `[episode_count]` episodes that ended in this trajectory.
    pub fn episodes(&self) -> &'a [EpisodeSummary] {
        self.header.episodes()
    }
}

fn expect_eq(field: &'static str, expected: u64, got: u64) -> Result<(), MessageError> {
    if expected != got {
        return Err(MessageError::DimensionMismatch {
            field,
            expected,
            got,
        });
    }
    Ok(())
}

pub(super) fn check_finite(region: Region, values: &[f32]) -> Result<(), MessageError> {
    // Fast path: one branch-free pass; the slow search only runs on a bad message.
    if values.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    let (index, &value) = values
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
        .unwrap_or((0, &f32::NAN));
    Err(MessageError::NonFinite {
        region,
        index,
        value,
    })
}

/// The longest episode any room type allows (200 steps in living rooms): a summary
/// claiming more actions is corrupt.
fn max_episode_actions() -> u32 {
    RoomType::ALL
        .iter()
        .map(|room| room.step_limit())
        .max()
        .unwrap_or(u32::MAX)
}

fn check_episode(
    index: usize,
    episode: &EpisodeSummary,
    max_actions: u32,
) -> Result<(), MessageError> {
    let bad = |field, value, reason| {
        Err(MessageError::BadEpisode {
            index,
            field,
            value,
            reason,
        })
    };
    if episode.success > 1 {
        return bad("success", episode.success, "must be 0 or 1");
    }
    if episode.actions == 0 || episode.actions > max_actions {
        return bad(
            "actions",
            episode.actions,
            "must be in 1..=longest step limit",
        );
    }
    if episode.shortest == 0 {
        return bad("shortest", episode.shortest, "must be at least 1");
    }
    if episode.success == 1 && episode.shortest > episode.actions {
        return bad(
            "shortest",
            episode.shortest,
            "a successful episode cannot be shorter than the shortest path",
        );
    }
    if episode.target as usize >= NUM_CATEGORIES {
        return bad("target", episode.target, "must be below 53");
    }
    Ok(())
}

/// The checks every message starts with: magic (what kind of message), format version,
/// and layout hash (which model and observation layout it belongs to).
pub(super) fn check_identity(
    (magic, expected_magic): (u64, u64),
    version: u32,
    (layout_hash, expected_hash): (u64, u64),
) -> Result<(), MessageError> {
    if magic != expected_magic {
        return Err(MessageError::WrongMagic {
            expected: expected_magic,
            got: magic,
        });
    }
    if version != MESSAGE_VERSION {
        return Err(MessageError::WrongVersion {
            expected: MESSAGE_VERSION,
            got: version,
        });
    }
    if layout_hash != expected_hash {
        return Err(MessageError::LayoutHashMismatch {
            expected: expected_hash,
            got: layout_hash,
        });
    }
    Ok(())
}

/// The header checks a trajectory and the gradient of one share, after its identity:
/// T, E, V, C and |A| against what the receiver expects, their bounds, and the episode
/// table (count and every summary). Returns the header's layout.
pub(super) fn check_rollout_header(
    header: &TrajectoryHeader,
    want: &TrajectoryLayout,
    num_actions: u32,
) -> Result<TrajectoryLayout, MessageError> {
    expect_eq("steps", want.steps as u64, header.steps as u64)?;
    expect_eq("envs", want.envs as u64, header.envs as u64)?;
    expect_eq(
        "visual_len",
        want.visual_len as u64,
        header.visual_len as u64,
    )?;
    expect_eq(
        "scores_len",
        want.scores_len as u64,
        header.scores_len as u64,
    )?;
    expect_eq("num_actions", num_actions as u64, header.num_actions as u64)?;
    // Re-check the bounds: the expectation itself may have been built by hand.
    let layout = TrajectoryLayout::new(
        header.steps as usize,
        header.envs as usize,
        header.visual_len as usize,
        header.scores_len as usize,
    )?;
    let max_episodes = layout.step_rows().min(MAX_EPISODES_PER_MESSAGE);
    if header.episode_count as usize > max_episodes {
        return Err(MessageError::TooManyEpisodes {
            count: header.episode_count as usize,
            max: max_episodes,
        });
    }
    let max_actions = max_episode_actions();
    for (index, episode) in header.episodes().iter().enumerate() {
        check_episode(index, episode, max_actions)?;
    }
    Ok(layout)
}

/// Checks a received trajectory and returns a view of it. Checks, in order: magic,
/// version, layout hash, T/E/V/C/|A| against `expected`, bounds, payload length,
/// episode table, then every payload value (finite floats, actions < |A|, targets < 53,
/// dones 0/1, log-probs ≤ 0). Reads every float once; never panics.
pub fn validate<'a>(
    header: &'a TrajectoryHeader,
    payload: &'a [f32],
    expected: &Expectation,
) -> Result<TrajectoryView<'a>, MessageError> {
    check_identity(
        (header.magic, TRAJECTORY_MAGIC),
        header.version,
        (header.layout_hash, expected.layout_hash),
    )?;
    let layout = check_rollout_header(header, &expected.layout, expected.num_actions)?;
    if payload.len() != layout.total_len() {
        return Err(MessageError::PayloadLength {
            expected: layout.total_len(),
            got: payload.len(),
        });
    }

    let regions = layout.split(payload);
    check_finite(Region::Visual, regions.visual)?;
    check_finite(Region::Scores, regions.scores)?;
    check_finite(Region::Rewards, regions.rewards)?;
    for (index, &stored) in regions.targets.iter().enumerate() {
        let target = decode_index(stored);
        if target as usize >= NUM_CATEGORIES {
            return Err(MessageError::TargetOutOfRange { index, target });
        }
    }
    for (index, &stored) in regions.actions.iter().enumerate() {
        let action = decode_index(stored);
        if action >= header.num_actions {
            return Err(MessageError::ActionOutOfRange {
                index,
                action,
                num_actions: header.num_actions,
            });
        }
    }
    for (index, &value) in regions.dones.iter().enumerate() {
        if value != 0.0 && value != 1.0 {
            return Err(MessageError::BadDone { index, value });
        }
    }
    for (index, &value) in regions.behaviour_log_probs.iter().enumerate() {
        if !value.is_finite() {
            return Err(MessageError::NonFinite {
                region: Region::BehaviourLogProbs,
                index,
                value,
            });
        }
        if value > 0.0 {
            return Err(MessageError::PositiveLogProb { index, value });
        }
    }
    expected.domain.check(DomainValues {
        rewards: regions.rewards,
        visual: regions.visual,
        scores: regions.scores,
        behaviour_log_probs: regions.behaviour_log_probs,
    })?;
    Ok(TrajectoryView {
        header,
        layout,
        regions,
    })
}

/// What a receiver expects of every weights message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WeightsExpectation {
    /// Parameter layout hash.
    pub layout_hash: u64,
    /// P.
    pub len: usize,
}

/// A validated weights message, read in place.
#[derive(Clone, Copy, Debug)]
pub struct WeightsView<'a> {
    /// Learner updates applied to these weights.
    pub policy_version: u64,
    /// [P] flat parameters.
    pub params: &'a [f32],
}

/// Checks a received weights message: magic, version, layout hash, length (header and
/// slice), every parameter finite.
pub fn validate_weights<'a>(
    header: &WeightsHeader,
    payload: &'a [f32],
    expected: &WeightsExpectation,
) -> Result<WeightsView<'a>, MessageError> {
    check_identity(
        (header.magic, WEIGHTS_MAGIC),
        header.version,
        (header.layout_hash, expected.layout_hash),
    )?;
    expect_eq("len", expected.len as u64, header.len)?;
    if payload.len() != expected.len {
        return Err(MessageError::PayloadLength {
            expected: expected.len,
            got: payload.len(),
        });
    }
    check_finite(Region::Weights, payload)?;
    Ok(WeightsView {
        policy_version: header.policy_version,
        params: payload,
    })
}
