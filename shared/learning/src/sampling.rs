//! Sampling the behaviour policy's action from the network's logits, and the floor
//! of the log-probability it reports: the numbers V-trace's importance weights are
//! made of, so they live with the model, not with the plumbing that moves them.

use rand::{Rng, RngExt};

/// Samples an action index from `softmax(logits)`; returns it with its log-probability.
/// Only an action whose weight `exp(logit - max)` is positive in `f32` is ever chosen
/// (when rounding leaves `u` past every weight, the last such action), so the
/// log-probability is never below [`min_behaviour_log_prob`].
pub fn sample_action<R: Rng + ?Sized>(logits: &[f32], rng: &mut R) -> (usize, f32) {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let total: f32 = logits.iter().map(|&l| (l - max).exp()).sum();
    let log_total = total.ln();
    let mut u = rng.random::<f32>() * total;
    let mut chosen = None;
    let mut last_positive = 0;
    for (i, &l) in logits.iter().enumerate() {
        let w = (l - max).exp();
        if w > 0.0 {
            last_positive = i;
        }
        if u < w {
            chosen = Some(i);
            break;
        }
        u -= w;
    }
    let chosen = chosen.unwrap_or(last_positive);
    (chosen, logits[chosen] - max - log_total)
}

/// The smallest log-probability [`sample_action`] can report over `num_actions`
/// actions: the chosen action's weight is at least the smallest positive `f32`
/// (`exp(-103.28)`, a subnormal) and the normaliser at most `num_actions`; one more
/// unit of slack covers rounding. A behaviour log-prob below it did not come from
/// this sampler.
pub fn min_behaviour_log_prob(num_actions: usize) -> f32 {
    let smallest_weight_ln = (f32::from_bits(1) as f64).ln(); // about -103.28
    (smallest_weight_ln - (num_actions.max(1) as f64).ln() - 1.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// An RNG whose every draw is the largest: `random::<f32>()` gives `1 - 2^-24`.
    struct Largest;

    impl rand::TryRng for Largest {
        type Error = std::convert::Infallible;
        fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
            Ok(u32::MAX)
        }
        fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
            Ok(u64::MAX)
        }
        fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
            dst.fill(u8::MAX);
            Ok(())
        }
    }

    #[test]
    fn the_sampler_never_picks_an_action_of_zero_weight_nor_reports_below_its_floor() {
        // Three equal weights and one of exp(-200) = 0 in f32: 3 * (1 - 2^-24) rounds
        // to 3.0, which runs past every weight; the fallback must be the last action
        // of positive weight, not the last action.
        let logits = [0.0, 0.0, 0.0, -200.0];
        let (action, log_prob) = sample_action(&logits, &mut Largest);
        assert_eq!(action, 2);
        assert!((log_prob + 3f32.ln()).abs() < 1e-6, "log-prob {log_prob}");
        // Whatever the logits, the reported log-prob stays above the floor.
        let floor = min_behaviour_log_prob(6);
        assert!((-106.1..-105.0).contains(&floor), "floor {floor}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for spread in [1.0f32, 10.0, 50.0, 100.0, 103.0, 1e3, 1e30] {
            let logits = [
                0.0,
                -spread,
                -spread / 2.0,
                0.5 * spread.min(10.0),
                -spread,
                0.0,
            ];
            for _ in 0..2_000 {
                let (_, log_prob) = sample_action(&logits, &mut rng);
                assert!(
                    log_prob >= floor && log_prob <= 0.0,
                    "{log_prob} at spread {spread}"
                );
            }
            let (_, log_prob) = sample_action(&logits, &mut Largest);
            assert!(
                log_prob >= floor && log_prob <= 0.0,
                "{log_prob} at spread {spread}"
            );
        }
    }

    #[test]
    fn sampled_actions_follow_the_softmax() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let logits = [0.0f32, (3.0f32).ln(), f32::NEG_INFINITY, 0.0];
        let mut counts = [0usize; 4];
        for _ in 0..50_000 {
            let (a, log_p) = sample_action(&logits, &mut rng);
            counts[a] += 1;
            let expected = [0.2f32, 0.6, 0.0, 0.2][a].ln();
            assert!(
                (log_p - expected).abs() < 1e-5,
                "log p {log_p} vs {expected}"
            );
        }
        assert_eq!(counts[2], 0);
        let share = counts[1] as f64 / 50_000.0;
        assert!((share - 0.6).abs() < 0.01, "share of action 1: {share}");
    }
}
