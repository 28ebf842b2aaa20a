//! The gradient message of an actor-gradients run (`runtime.actor_gradients`): an actor
//! computes the gradient of its own rollout's loss (the paper's A3C workers) and sends
//! it on the trajectory service instead of the trajectory; the learner only applies it.
//!
//! It travels on the trajectory service with the trajectory's header type, so it needs
//! no service, port or queue of its own: the header's magic says which message it is.
//!
//! # Header ([`TrajectoryHeader`], as for a trajectory)
//!
//! | field | meaning here |
//! |---|---|
//! | `magic` | [`GRADIENT_MAGIC`] ("PNAVGRAD") |
//! | `version`, `layout_hash`, `actor_id`, `sequence` | as for a trajectory |
//! | `policy_version` | version of the weights the rollout acted with and the gradient was taken at |
//! | `steps`, `envs`, `visual_len`, `scores_len`, `num_actions` | the rollout the gradient is of (T, E, V, C, \|A\|) |
//! | `episode_count`, `episodes` | the episodes that ended in that rollout |
//!
//! # Payload (`[f32]`, [`gradient_payload_len`]`(P)` floats)
//!
//! | region | shape | meaning |
//! |---|---|---|
//! | loss terms | [[`LOSS_TERMS`]] | total, policy, value, entropy, mean entropy, mean advantage, mean ρ of the rollout's loss (for the learner's log) |
//! | gradient | [P] | dL/dparams of the rollout's loss, in the parameters' layout |

use learning::loss::LossStats;

use super::messages::{
    EpisodeSummary, MessageError, TrajectoryHeader, TrajectoryLayout, check_finite, check_identity,
    check_rollout_header,
};
use super::region::Region;

/// "PNAVGRAD" as little-endian bytes: a gradient message on the trajectory service.
pub const GRADIENT_MAGIC: u64 = u64::from_le_bytes(*b"PNAVGRAD");

/// Floats of loss terms before the gradient.
pub const LOSS_TERMS: usize = 7;

/// Payload length of a gradient message for a model of `num_params` parameters.
pub fn gradient_payload_len(num_params: usize) -> usize {
    LOSS_TERMS + num_params
}

/// `loss`'s terms in the payload's order: total, policy, value, entropy, mean
/// entropy, mean advantage, mean ρ.
pub fn loss_terms(loss: &LossStats) -> [f64; LOSS_TERMS] {
    [
        loss.total,
        loss.policy_loss,
        loss.value_loss,
        loss.entropy,
        loss.mean_entropy,
        loss.mean_advantage,
        loss.mean_rho,
    ]
}

/// The loss of terms in the payload's order ([`loss_terms`]' inverse).
pub fn loss_from_terms(terms: [f64; LOSS_TERMS]) -> LossStats {
    let [
        total,
        policy_loss,
        value_loss,
        entropy,
        mean_entropy,
        mean_advantage,
        mean_rho,
    ] = terms;
    LossStats {
        total,
        policy_loss,
        value_loss,
        entropy,
        mean_entropy,
        mean_advantage,
        mean_rho,
    }
}

/// `loss` as the payload's loss terms.
pub fn encode_loss_terms(loss: &LossStats) -> [f32; LOSS_TERMS] {
    loss_terms(loss).map(|term| term as f32)
}

/// What a learner expects of every gradient message; anything else is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GradientExpectation {
    /// The model's parameter layout hash.
    pub layout_hash: u64,
    /// The rollout's T, E, V, C.
    pub layout: TrajectoryLayout,
    /// |A|.
    pub num_actions: u32,
    /// P.
    pub num_params: usize,
}

/// A validated gradient message, read in place.
#[derive(Clone, Copy, Debug)]
pub struct GradientView<'a> {
    header: &'a TrajectoryHeader,
    loss_terms: &'a [f32],
    gradient: &'a [f32],
}

impl<'a> GradientView<'a> {
    /// Sending actor.
    pub fn actor_id(&self) -> u32 {
        self.header.actor_id
    }
    /// Per-publisher message counter.
    pub fn sequence(&self) -> u64 {
        self.header.sequence
    }
    /// Version of the weights the rollout acted with and the gradient was taken at.
    pub fn policy_version(&self) -> u64 {
        self.header.policy_version
    }
    /// E, the rollout's environments.
    pub fn envs(&self) -> usize {
        self.header.envs as usize
    }
    /// T x E, the rollout's frames.
    pub fn frames(&self) -> u64 {
        u64::from(self.header.steps) * u64::from(self.header.envs)
    }
    /// The rollout's loss terms, in the payload's order ([`loss_from_terms`] makes
    /// them a loss).
    pub fn loss_terms(&self) -> [f64; LOSS_TERMS] {
        std::array::from_fn(|i| f64::from(self.loss_terms[i]))
    }
    /// [P] dL/dparams.
    pub fn gradient(&self) -> &'a [f32] {
        self.gradient
    }
    /// The episodes that ended in the rollout.
    pub fn episodes(&self) -> &'a [EpisodeSummary] {
        self.header.episodes()
    }
}

/// Checks a received gradient message and returns a view of it: magic, version, layout
/// hash, the rollout's T/E/V/C/|A| and episode table (as for a trajectory), payload
/// length, then every float finite. Never panics. (The size of a finite gradient is
/// not bounded here: the learner's global-norm clipping bounds the step it makes.)
pub fn validate_gradient<'a>(
    header: &'a TrajectoryHeader,
    payload: &'a [f32],
    expected: &GradientExpectation,
) -> Result<GradientView<'a>, MessageError> {
    check_identity(
        (header.magic, GRADIENT_MAGIC),
        header.version,
        (header.layout_hash, expected.layout_hash),
    )?;
    check_rollout_header(header, &expected.layout, expected.num_actions)?;
    let want = gradient_payload_len(expected.num_params);
    if payload.len() != want {
        return Err(MessageError::PayloadLength {
            expected: want,
            got: payload.len(),
        });
    }
    let (loss_terms, gradient) = payload.split_at(LOSS_TERMS);
    check_finite(Region::LossTerms, loss_terms)?;
    check_finite(Region::Gradient, gradient)?;
    Ok(GradientView {
        header,
        loss_terms,
        gradient,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::messages::{MESSAGE_VERSION, TRAJECTORY_MAGIC};

    const PARAMS: usize = 12;

    fn expectation() -> GradientExpectation {
        GradientExpectation {
            layout_hash: 0xfeed,
            layout: TrajectoryLayout::new(4, 3, 5, 2).unwrap(),
            num_actions: 4,
            num_params: PARAMS,
        }
    }

    fn message() -> (TrajectoryHeader, Vec<f32>) {
        let expected = expectation();
        let mut header = TrajectoryHeader::new(&expected.layout, expected.layout_hash, 1, 4);
        header.magic = GRADIENT_MAGIC;
        header.policy_version = 9;
        header
            .push_episode(EpisodeSummary {
                success: 1,
                actions: 7,
                shortest: 5,
                target: 3,
                scene_index: 0,
            })
            .unwrap();
        let loss = LossStats {
            total: 1.5,
            policy_loss: -0.25,
            value_loss: 2.0,
            entropy: 1.3,
            mean_entropy: 1.2,
            mean_advantage: 0.1,
            mean_rho: 1.0,
        };
        let mut payload = encode_loss_terms(&loss).to_vec();
        payload.extend((0..PARAMS).map(|i| i as f32 * 0.5 - 2.0));
        (header, payload)
    }

    #[test]
    fn a_gradient_message_reads_back_what_was_written() {
        let (header, payload) = message();
        let view = validate_gradient(&header, &payload, &expectation()).unwrap();
        assert_eq!(view.frames(), 12);
        assert_eq!(view.envs(), 3);
        assert_eq!(view.policy_version(), 9);
        assert_eq!(view.gradient(), &payload[LOSS_TERMS..]);
        let loss = loss_from_terms(view.loss_terms());
        assert_eq!(
            (loss.policy_loss, loss.value_loss, loss.mean_rho),
            (-0.25, 2.0, 1.0)
        );
        assert_eq!(view.episodes().len(), 1);
    }

    #[test]
    fn a_malformed_gradient_message_is_refused_naming_the_fault() {
        let expected = expectation();
        let check = |header: &TrajectoryHeader, payload: &[f32]| {
            validate_gradient(header, payload, &expected).unwrap_err()
        };
        // A trajectory is not a gradient.
        let (mut header, payload) = message();
        header.magic = TRAJECTORY_MAGIC;
        assert!(matches!(
            check(&header, &payload),
            MessageError::WrongMagic { .. }
        ));
        let (mut header, payload) = message();
        header.version = MESSAGE_VERSION + 1;
        assert!(matches!(
            check(&header, &payload),
            MessageError::WrongVersion { .. }
        ));
        let (mut header, payload) = message();
        header.layout_hash = 1;
        assert!(matches!(
            check(&header, &payload),
            MessageError::LayoutHashMismatch { .. }
        ));
        let (mut header, payload) = message();
        header.envs = 4;
        assert!(matches!(
            check(&header, &payload),
            MessageError::DimensionMismatch { field: "envs", .. }
        ));
        // One parameter short, one too many.
        let (header, payload) = message();
        assert!(matches!(
            check(&header, &payload[..payload.len() - 1]),
            MessageError::PayloadLength { .. }
        ));
        let mut longer = payload.clone();
        longer.push(0.0);
        assert!(matches!(
            check(&header, &longer),
            MessageError::PayloadLength { .. }
        ));
        // Non-finite gradient or loss term: named with its region and index.
        let mut poisoned = payload.clone();
        poisoned[LOSS_TERMS + 5] = f32::NAN;
        assert!(matches!(
            check(&header, &poisoned),
            MessageError::NonFinite {
                region: Region::Gradient,
                index: 5,
                ..
            }
        ));
        let mut poisoned = payload.clone();
        poisoned[2] = f32::INFINITY;
        assert!(matches!(
            check(&header, &poisoned),
            MessageError::NonFinite {
                region: Region::LossTerms,
                index: 2,
                ..
            }
        ));
        // An impossible episode summary.
        let (mut header, payload) = message();
        header.episodes[0].shortest = 9;
        assert!(matches!(
            check(&header, &payload),
            MessageError::BadEpisode {
                field: "shortest",
                ..
            }
        ));
        let (mut header, payload) = message();
        header.episode_count = 13;
        assert!(matches!(
            check(&header, &payload),
            MessageError::TooManyEpisodes { .. }
        ));
    }
}
