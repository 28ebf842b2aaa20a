//! Episode records and the paper's two metrics: success rate and Success weighted
//! by (normalised inverse) Path Length, SPL = (1/N) sum_i S_i * L_i / max(P_i, L_i)
//! *(paper, following Anderson et al. 2018)*, where L_i is the shortest-path length
//! from the episode's start and P_i the number of actions the agent took (both
//! counting the final Stop in the stop setting).

use crate::catalog::Class;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What happened in one finished episode.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The episode ended in success.
    pub success: bool,
    /// P: actions taken, the final Stop included.
    pub actions: u32,
    /// L: the shortest possible number of actions from the start state.
    pub shortest: u32,
    pub target: Class,
    /// Index of the scene the episode ran in.
    pub scene_index: u32,
}

impl EpisodeRecord {
    /// This episode's SPL term: `S * L / max(P, L)`; 0 for a failure, and 1 for a
    /// success with `L = P = 0` (the target was seen at the start).
    pub fn spl_term(&self) -> f64 {
        if !self.success {
            return 0.0;
        }
        let longest = self.actions.max(self.shortest);
        if longest == 0 {
            1.0
        } else {
            f64::from(self.shortest) / f64::from(longest)
        }
    }
}

/// SPL over `episodes`, in `[0, 1]`; 0 for no episodes.
pub fn spl(episodes: &[EpisodeRecord]) -> f64 {
    if episodes.is_empty() {
        return 0.0;
    }
    episodes.iter().map(EpisodeRecord::spl_term).sum::<f64>() / episodes.len() as f64
}

/// Fraction of successful episodes, in `[0, 1]`; 0 for no episodes.
pub fn success_rate(episodes: &[EpisodeRecord]) -> f64 {
    if episodes.is_empty() {
        return 0.0;
    }
    episodes.iter().filter(|e| e.success).count() as f64 / episodes.len() as f64
}

/// The last `capacity` finished episodes: the rolling success rate and SPL the
/// trainers log (each trainer keeps one).
#[derive(Debug)]
pub struct EpisodeWindow {
    capacity: usize,
    episodes: VecDeque<EpisodeRecord>,
    /// Episodes seen since the start, including those that left the window.
    total: u64,
}

impl EpisodeWindow {
    pub fn new(capacity: usize) -> EpisodeWindow {
        EpisodeWindow {
            capacity: capacity.max(1),
            episodes: VecDeque::with_capacity(capacity.max(1)),
            total: 0,
        }
    }

    pub fn push(&mut self, episode: EpisodeRecord) {
        if self.episodes.len() == self.capacity {
            self.episodes.pop_front();
        }
        self.episodes.push_back(episode);
        self.total += 1;
    }

    /// Episodes in the window.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// Episodes finished since the start.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Success rate over the window, in [0, 1]; NaN when empty.
    pub fn success_rate(&self) -> f64 {
        self.mean(|e| f64::from(u8::from(e.success)))
    }

    /// SPL over the window *(paper)*; NaN when empty.
    pub fn spl(&self) -> f64 {
        self.mean(EpisodeRecord::spl_term)
    }

    /// Mean episode length in actions; NaN when empty.
    pub fn mean_length(&self) -> f64 {
        self.mean(|e| f64::from(e.actions))
    }

    fn mean(&self, f: impl Fn(&EpisodeRecord) -> f64) -> f64 {
        if self.episodes.is_empty() {
            return f64::NAN;
        }
        self.episodes.iter().map(f).sum::<f64>() / self.episodes.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::names;

    fn episode(success: bool, actions: u32, shortest: u32) -> EpisodeRecord {
        EpisodeRecord {
            success,
            actions,
            shortest,
            target: names::Mug,
            scene_index: 1,
        }
    }

    #[test]
    fn spl_matches_hand_computed_values() {
        // Optimal success 1, success taking twice the shortest path 0.5, failure 0,
        // success at L = 4 in P = 5 steps 0.8: mean (1 + 0.5 + 0 + 0.8) / 4 = 0.575.
        let episodes = [
            episode(true, 6, 6),
            episode(true, 10, 5),
            episode(false, 3, 3),
            episode(true, 5, 4),
        ];
        assert!((spl(&episodes) - 0.575).abs() < 1e-12);
        assert!((success_rate(&episodes) - 0.75).abs() < 1e-12);
        assert_eq!(spl(&[]), 0.0);
        assert_eq!(success_rate(&[]), 0.0);
    }

    #[test]
    fn spl_never_exceeds_one_even_if_p_is_shorter_than_l() {
        // P < L cannot happen with exact L, but the metric stays bounded anyway.
        assert_eq!(episode(true, 2, 7).spl_term(), 1.0);
        assert_eq!(episode(true, 0, 0).spl_term(), 1.0);
    }

    #[test]
    fn window_keeps_the_latest_episodes_and_averages_them() {
        let mut window = EpisodeWindow::new(2);
        assert!(window.success_rate().is_nan());
        window.push(episode(false, 100, 5));
        window.push(episode(true, 10, 5));
        window.push(episode(true, 5, 5));
        assert_eq!(window.len(), 2);
        assert_eq!(window.total(), 3);
        assert_eq!(window.success_rate(), 1.0);
        // SPL terms 5/10 and 5/5.
        assert!((window.spl() - 0.75).abs() < 1e-12);
        assert_eq!(window.mean_length(), 7.5);
    }
}
