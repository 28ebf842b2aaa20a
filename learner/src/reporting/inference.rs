//! Statistics that can decide whether one method beats another: 95% confidence
//! intervals of the difference from two paired hierarchical bootstraps, Welch's t-test
//! over seed means and an exact permutation test over seed means. Pure functions of
//! their inputs (the bootstraps' resampling is seeded), so RESULTS.md regenerates to
//! the same text.
//!
//! Both bootstraps respect the protocol's structure: training seeds are independent
//! draws of each method (resampled per method), and every method runs the same fixed
//! episode list (resampled once per replicate and shared by both methods, which is the
//! pairing). A replicate's difference is the mean over its resampled seeds of each
//! method's mean over the resampled episodes.
//!
//! - The episode-level bootstrap resamples the episodes as if they were independent.
//! - The scene-clustered bootstrap knows that they are not: the episodes come from a
//!   handful of test scenes, so it resamples the scenes first, then the episodes
//!   within each drawn scene, then the seeds. Its interval is the wider, honest one
//!   when a method's advantage differs from scene to scene.
//!
//! The permutation test relabels the seed means of the two methods in every way the
//! two sample sizes allow, C(n_a + n_b, n_a) of them, and counts the relabellings whose
//! absolute difference of means is at least the observed one. With so few seeds it has
//! a floor: 5 against 5 seeds give 252 relabellings, and the observed one and its
//! mirror always count, so p cannot go below 2/252 = 0.008 however large the effect.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Replicates of the episode-level bootstrap.
pub const BOOTSTRAP_REPLICATES: usize = 2000;
/// Replicates of the scene-clustered bootstrap (docs/PREREGISTRATION.md registers
/// 10,000 for the replication's analysis).
pub const SCENE_BOOTSTRAP_REPLICATES: usize = 10_000;
/// Seed of the episode-level bootstrap's resampling.
pub const BOOTSTRAP_SEED: u64 = 0x0b00_7571_2a90;
/// Seed of the scene-clustered bootstrap's resampling.
pub const SCENE_BOOTSTRAP_SEED: u64 = 0x5ce0_e0b0_0757;
/// The most relabellings the exact permutation test enumerates (10 against 10 seeds
/// are 184,756); beyond it the test is not run.
pub const MAX_RELABELLINGS: u64 = 2_000_000;

/// One method's per-episode values (SPL or success as 0/1) per training seed, every
/// seed on the same episode list in the same order.
pub type SeedEpisodes = Vec<Vec<f64>>;

/// An exact permutation test's two-sided p and the smallest p its sample sizes allow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Permutation {
    pub p: f64,
    /// The smallest p any data could give: 2 / C(n_a + n_b, n_a) for equal sample
    /// sizes (a relabelling and its mirror are as extreme), 1 / C(n_a + n_b, n_a)
    /// otherwise.
    pub floor: f64,
    /// C(n_a + n_b, n_a).
    pub relabellings: u64,
}

/// A difference `a - b` with its evidence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Mean of `a`'s seed means minus `b`'s.
    pub difference: f64,
    /// 95% percentile interval of the episode-level bootstrap's differences.
    pub ci_low: f64,
    pub ci_high: f64,
    /// 95% percentile interval of the scene-clustered bootstrap's differences.
    pub scene_ci_low: f64,
    pub scene_ci_high: f64,
    /// Two-sided p of Welch's t-test over seed means (`None` with fewer than 2 seeds
    /// of either method, or no variance at all).
    pub welch_p: Option<f64>,
    /// The exact permutation test over seed means (`None` beyond
    /// [`MAX_RELABELLINGS`]).
    pub permutation: Option<Permutation>,
    /// Seeds of each method.
    pub n_a: usize,
    pub n_b: usize,
    /// Distinct scenes of the episode list.
    pub scenes: usize,
}

impl Comparison {
    /// Whether the episode-level interval excludes zero.
    pub fn decided(&self) -> bool {
        self.ci_low > 0.0 || self.ci_high < 0.0
    }

    /// Whether the scene-clustered interval excludes zero.
    pub fn decided_by_scenes(&self) -> bool {
        self.scene_ci_low > 0.0 || self.scene_ci_high < 0.0
    }
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// The 2.5% and 97.5% points of `replicates` (sorted here).
fn percentile_interval(replicates: &mut [f64]) -> (f64, f64) {
    replicates.sort_by(f64::total_cmp);
    let last = (replicates.len() - 1) as f64;
    let at = |q: f64| replicates[((q * last).round()) as usize];
    (at(0.025), at(0.975))
}

/// One method's replicate value: the mean over `m.len()` seeds drawn with
/// replacement of each drawn seed's mean over the episodes `picked`.
fn method_mean(m: &SeedEpisodes, picked: &[usize], rng: &mut ChaCha8Rng) -> f64 {
    let total: f64 = (0..m.len())
        .map(|_| {
            let seed = &m[rng.random_range(0..m.len())];
            picked.iter().map(|&e| seed[e]).sum::<f64>() / picked.len() as f64
        })
        .sum();
    total / m.len() as f64
}

/// Compares `a` with `b`, whose every seed ran the episodes whose scenes are
/// `scenes` (one entry per episode, in the episode list's order); `None` when either
/// has no seed, or a seed's episode list is not `scenes.len()` long (callers check
/// that the runs share their episodes before they get here:
/// `comparisons::paired_episodes`).
pub fn compare(a: &SeedEpisodes, b: &SeedEpisodes, scenes: &[u32]) -> Option<Comparison> {
    let episodes = scenes.len();
    if a.is_empty()
        || b.is_empty()
        || episodes == 0
        || a.iter().chain(b).any(|seed| seed.len() != episodes)
    {
        return None;
    }
    let seed_means = |m: &SeedEpisodes| m.iter().map(|s| mean(s)).collect::<Vec<f64>>();
    let (means_a, means_b) = (seed_means(a), seed_means(b));
    let difference = mean(&means_a) - mean(&means_b);

    // Episode level: the episodes drawn with replacement from the whole list.
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut replicates = Vec::with_capacity(BOOTSTRAP_REPLICATES);
    let mut picked = vec![0usize; episodes];
    for _ in 0..BOOTSTRAP_REPLICATES {
        for slot in picked.iter_mut() {
            *slot = rng.random_range(0..episodes);
        }
        let value = method_mean(a, &picked, &mut rng) - method_mean(b, &picked, &mut rng);
        replicates.push(value);
    }
    let (ci_low, ci_high) = percentile_interval(&mut replicates);

    // Scene-clustered: scenes drawn with replacement, then as many episodes as the
    // drawn scene has, drawn with replacement within it.
    let clusters = scene_clusters(scenes);
    let mut rng = ChaCha8Rng::seed_from_u64(SCENE_BOOTSTRAP_SEED);
    replicates.clear();
    for _ in 0..SCENE_BOOTSTRAP_REPLICATES {
        picked.clear();
        for _ in 0..clusters.len() {
            let cluster = &clusters[rng.random_range(0..clusters.len())];
            for _ in 0..cluster.len() {
                picked.push(cluster[rng.random_range(0..cluster.len())]);
            }
        }
        let value = method_mean(a, &picked, &mut rng) - method_mean(b, &picked, &mut rng);
        replicates.push(value);
    }
    let (scene_ci_low, scene_ci_high) = percentile_interval(&mut replicates);

    Some(Comparison {
        difference,
        ci_low,
        ci_high,
        scene_ci_low,
        scene_ci_high,
        welch_p: welch_p(&means_a, &means_b),
        permutation: permutation_test(&means_a, &means_b),
        n_a: a.len(),
        n_b: b.len(),
        scenes: clusters.len(),
    })
}

/// The episodes of each scene of `scenes` (one entry per episode), scenes in the
/// order they first appear.
fn scene_clusters(scenes: &[u32]) -> Vec<Vec<usize>> {
    let mut clusters: Vec<(u32, Vec<usize>)> = Vec::new();
    for (episode, &scene) in scenes.iter().enumerate() {
        match clusters.iter_mut().find(|(s, _)| *s == scene) {
            Some((_, members)) => members.push(episode),
            None => clusters.push((scene, vec![episode])),
        }
    }
    clusters.into_iter().map(|(_, members)| members).collect()
}

/// `C(n, k)`, saturating.
fn binomial(n: usize, k: usize) -> u64 {
    let k = k.min(n - k.min(n));
    let mut value: u128 = 1;
    for i in 0..k {
        value = value * (n - i) as u128 / (i + 1) as u128;
        if value > u128::from(u64::MAX) {
            return u64::MAX;
        }
    }
    value as u64
}

/// The exact two-sided permutation test of the difference of means between the
/// samples `a` and `b`: every way of splitting their pooled values into groups of
/// `a.len()` and `b.len()`, p the share of splits whose absolute difference of means
/// is at least the observed one (the observed split among them). `None` when either
/// sample is empty or there are more than [`MAX_RELABELLINGS`] splits.
pub fn permutation_test(a: &[f64], b: &[f64]) -> Option<Permutation> {
    let (n_a, n_b) = (a.len(), b.len());
    if n_a == 0 || n_b == 0 {
        return None;
    }
    let relabellings = binomial(n_a + n_b, n_a);
    if relabellings > MAX_RELABELLINGS {
        return None;
    }
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let total: f64 = pooled.iter().sum();
    let statistic = |sum_a: f64| (sum_a / n_a as f64 - (total - sum_a) / n_b as f64).abs();
    let observed = statistic(a.iter().sum());
    // Sums of the same values added in another order differ in the last bits.
    let tolerance = 1e-12 * (1.0 + pooled.iter().map(|v| v.abs()).sum::<f64>());
    let mut extreme = 0u64;
    // The first n_a positions of every n_a-subset, in lexicographic order.
    let mut chosen: Vec<usize> = (0..n_a).collect();
    loop {
        let sum: f64 = chosen.iter().map(|&i| pooled[i]).sum();
        if statistic(sum) >= observed - tolerance {
            extreme += 1;
        }
        // The next subset: the rightmost index that can move, moved, the rest after it.
        let Some(i) = (0..n_a).rev().find(|&i| chosen[i] < i + n_b) else {
            break;
        };
        chosen[i] += 1;
        for j in i + 1..n_a {
            chosen[j] = chosen[j - 1] + 1;
        }
    }
    let least = if n_a == n_b { 2 } else { 1 }.min(relabellings);
    Some(Permutation {
        p: extreme as f64 / relabellings as f64,
        floor: least as f64 / relabellings as f64,
        relabellings,
    })
}

/// A paired difference `a - b` of the same runs measured twice (run `i` of `a` is run
/// `i` of `b`, e.g. two checkpoints of one training run), on one shared episode list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedComparison {
    /// Mean over the runs of `a`'s mean minus `b`'s.
    pub difference: f64,
    /// 95% percentile interval of the scene-clustered bootstrap (scenes, episodes
    /// within them, and runs, each run's two measurements drawn together).
    pub scene_ci_low: f64,
    pub scene_ci_high: f64,
    /// The exact sign-flip permutation test over the runs' differences.
    pub permutation: Option<Permutation>,
    pub runs: usize,
}

/// Compares two measurements of the same runs on the episodes whose scenes are
/// `scenes`; `None` without runs, with unequal run counts or a run's episode list not
/// `scenes.len()` long.
pub fn compare_paired(
    a: &SeedEpisodes,
    b: &SeedEpisodes,
    scenes: &[u32],
) -> Option<PairedComparison> {
    let episodes = scenes.len();
    if a.is_empty()
        || a.len() != b.len()
        || episodes == 0
        || a.iter().chain(b).any(|run| run.len() != episodes)
    {
        return None;
    }
    let differences: Vec<f64> = a.iter().zip(b).map(|(x, y)| mean(x) - mean(y)).collect();
    let clusters = scene_clusters(scenes);
    let mut rng = ChaCha8Rng::seed_from_u64(SCENE_BOOTSTRAP_SEED);
    let mut replicates = Vec::with_capacity(SCENE_BOOTSTRAP_REPLICATES);
    let mut picked = Vec::with_capacity(episodes);
    for _ in 0..SCENE_BOOTSTRAP_REPLICATES {
        picked.clear();
        for _ in 0..clusters.len() {
            let cluster = &clusters[rng.random_range(0..clusters.len())];
            for _ in 0..cluster.len() {
                picked.push(cluster[rng.random_range(0..cluster.len())]);
            }
        }
        let total: f64 = (0..a.len())
            .map(|_| {
                let run = rng.random_range(0..a.len());
                picked.iter().map(|&e| a[run][e] - b[run][e]).sum::<f64>() / picked.len() as f64
            })
            .sum();
        replicates.push(total / a.len() as f64);
    }
    let (scene_ci_low, scene_ci_high) = percentile_interval(&mut replicates);
    Some(PairedComparison {
        difference: mean(&differences),
        scene_ci_low,
        scene_ci_high,
        permutation: sign_flip_test(&differences),
        runs: a.len(),
    })
}

/// The exact two-sided sign-flip permutation test of paired differences: every one
/// of the `2^n` ways of flipping their signs, p the share whose absolute mean is at
/// least the observed one; its floor is `2 / 2^n` (the observed signs and their
/// mirror). `None` without differences or beyond [`MAX_RELABELLINGS`].
pub fn sign_flip_test(differences: &[f64]) -> Option<Permutation> {
    let n = differences.len();
    if n == 0 || n >= 63 || (1u64 << n) > MAX_RELABELLINGS {
        return None;
    }
    let relabellings = 1u64 << n;
    let observed = differences.iter().sum::<f64>().abs();
    let tolerance = 1e-12 * (1.0 + differences.iter().map(|v| v.abs()).sum::<f64>());
    let extreme = (0..relabellings)
        .filter(|signs| {
            let sum: f64 = differences
                .iter()
                .enumerate()
                .map(|(i, d)| if signs >> i & 1 == 1 { -d } else { *d })
                .sum();
            sum.abs() >= observed - tolerance
        })
        .count();
    Some(Permutation {
        p: extreme as f64 / relabellings as f64,
        floor: 2.0 / relabellings as f64,
        relabellings,
    })
}

/// Two-sided p of Welch's unequal-variance t-test between two samples; `None` with
/// fewer than 2 values in either or zero variance in both.
pub fn welch_p(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let variance = |x: &[f64]| {
        let m = mean(x);
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64
    };
    let (va, vb) = (variance(a) / a.len() as f64, variance(b) / b.len() as f64);
    if va + vb <= 0.0 {
        return None;
    }
    let t = (mean(a) - mean(b)) / (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va * va / (a.len() - 1) as f64 + vb * vb / (b.len() - 1) as f64);
    Some(student_t_two_sided_p(t, df))
}

/// `P(|T| >= |t|)` for Student's t with `df` degrees of freedom:
/// `I_{df / (df + t^2)}(df / 2, 1 / 2)`.
pub fn student_t_two_sided_p(t: f64, df: f64) -> f64 {
    regularized_incomplete_beta(df / (df + t * t), df / 2.0, 0.5).clamp(0.0, 1.0)
}

/// `I_x(a, b)` by its continued fraction (Lentz's method), using the symmetry
/// `I_x(a, b) = 1 - I_{1-x}(b, a)` where the fraction converges slowly.
pub fn regularized_incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_fraction(x, a, b) / a
    } else {
        1.0 - ln_front.exp() * beta_fraction(1.0 - x, b, a) / b
    }
}

fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut c = 1.0;
    let mut d = 1.0 - (a + b) * x / (a + 1.0);
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let even = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
        for numerator in [
            even,
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 + numerator * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + numerator / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            h *= d * c;
        }
        if (d * c - 1.0).abs() < 1e-14 {
            break;
        }
    }
    h
}

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, 9 terms; relative error below 1e-14).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const COEFFS: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 - x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = COEFFS[0];
    for (i, c) in COEFFS.iter().enumerate().skip(1) {
        sum += c / (x + i as f64);
    }
    let t = x + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_p_values_match_the_tables() {
        // Two-sided critical values: t = 2.776 at df 4 and t = 12.706 at df 1 give
        // p = 0.05; t = 0 gives 1; df large approaches the normal (1.96 -> 0.05).
        for (t, df, p) in [
            (2.776_445, 4.0, 0.05),
            (12.706_2, 1.0, 0.05),
            (4.604_095, 4.0, 0.01),
            (1.959_964, 1e6, 0.05),
        ] {
            let got = student_t_two_sided_p(t, df);
            assert!((got - p).abs() < 1e-4, "t {t} df {df}: {got} vs {p}");
        }
        assert!((student_t_two_sided_p(0.0, 3.0) - 1.0).abs() < 1e-12);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn welch_matches_a_hand_computed_example() {
        // a = [1, 2, 3], b = [4, 5, 6, 7]: t = -3.5 / sqrt(1/3 + 1.6667/4) = -4.041,
        // df = 4.96 (Welch-Satterthwaite); two-sided p = 0.0101 (scipy's ttest_ind with
        // equal_var=False gives 0.01011).
        let p = welch_p(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0, 7.0]).unwrap();
        assert!((p - 0.0101).abs() < 2e-4, "{p}");
        assert_eq!(welch_p(&[1.0], &[2.0, 3.0]), None);
        assert_eq!(welch_p(&[1.0, 1.0], &[1.0, 1.0]), None);
    }

    #[test]
    fn the_bootstrap_interval_covers_a_clear_difference_and_straddles_none() {
        // Method a succeeds on 80% of 200 shared episodes, b on 40%, three seeds each
        // with a little seed noise: the interval is around +0.4 and excludes 0. The
        // episodes come from 4 scenes of 50, each with the same rates: clustering by
        // scene changes little.
        let seeds = |rate: f64, shift: usize| -> SeedEpisodes {
            (0..3)
                .map(|s| {
                    (0..200)
                        .map(|e| f64::from(((e + s * 7 + shift) % 100) < (rate * 100.0) as usize))
                        .collect()
                })
                .collect()
        };
        let scenes: Vec<u32> = (0..200).map(|e| 26 + e / 50).collect();
        let (a, b) = (seeds(0.8, 0), seeds(0.4, 3));
        let clear = compare(&a, &b, &scenes).unwrap();
        assert!((clear.difference - 0.4).abs() < 0.02, "{clear:?}");
        assert!(
            clear.decided() && clear.ci_low > 0.3 && clear.ci_high < 0.5,
            "{clear:?}"
        );
        assert!(
            clear.decided_by_scenes() && clear.scene_ci_low > 0.3 && clear.scene_ci_high < 0.5,
            "{clear:?}"
        );
        assert_eq!(clear.scenes, 4);
        assert!(clear.welch_p.unwrap() < 0.001, "{clear:?}");
        // 3 vs 3 seeds, fully separated: the permutation test's floor, 2 / C(6, 3).
        let permutation = clear.permutation.unwrap();
        assert_eq!(permutation.relabellings, 20);
        assert_eq!((permutation.p, permutation.floor), (0.1, 0.1));
        // The same method against itself (shifted seeds): no difference shown.
        let same = compare(&seeds(0.5, 0), &seeds(0.5, 11), &scenes).unwrap();
        assert!(!same.decided() && !same.decided_by_scenes(), "{same:?}");
        // Deterministic.
        assert_eq!(compare(&a, &b, &scenes), compare(&a, &b, &scenes));
        // Different episode lists are no comparison.
        assert_eq!(compare(&a, &vec![vec![1.0; 10]], &scenes), None);
        assert_eq!(compare(&a, &b, &scenes[..10]), None);
    }

    #[test]
    fn the_scene_clustered_interval_widens_when_the_advantage_depends_on_the_scene() {
        // Five scenes of 100 episodes; a's lead over b is +60, +50, -30, -20 and +10
        // points scene by scene (mean +14), the same in each of three seeds per method.
        // Across 500 episodes that mean looks decided; across five scenes it is not.
        let (rate_a, rate_b) = ([0.8, 0.7, 0.2, 0.3, 0.5], [0.2, 0.2, 0.5, 0.5, 0.4]);
        let scenes: Vec<u32> = (0..500).map(|e| 26 + e / 100).collect();
        let method = |rates: [f64; 5], shift: usize| -> SeedEpisodes {
            (0..3)
                .map(|s| {
                    (0..500)
                        .map(|e| {
                            let rate = rates[e / 100];
                            f64::from(((e + 3 * s + shift) % 100) < (rate * 100.0) as usize)
                        })
                        .collect()
                })
                .collect()
        };
        let c = compare(&method(rate_a, 0), &method(rate_b, 50), &scenes).unwrap();
        assert!((c.difference - 0.14).abs() < 1e-9, "{c:?}");
        assert!(c.decided(), "episode level: {c:?}");
        assert!(!c.decided_by_scenes(), "scene-clustered: {c:?}");
        assert!(
            c.scene_ci_high - c.scene_ci_low > 2.0 * (c.ci_high - c.ci_low),
            "{c:?}"
        );
    }

    #[test]
    fn the_permutation_test_counts_every_relabelling_of_the_seed_means() {
        // Pooled [1, 2, 3, 5] split 2 + 2 (6 ways): |difference| 2.5, 1.5, 0.5, 0.5,
        // 1.5, 2.5; the observed {1, 2} against {3, 5} is 2.5: p = 2/6.
        let t = permutation_test(&[1.0, 2.0], &[3.0, 5.0]).unwrap();
        assert_eq!(t.relabellings, 6);
        assert!((t.p - 2.0 / 6.0).abs() < 1e-12 && (t.floor - 2.0 / 6.0).abs() < 1e-12);
        // Unequal sizes, no mirror: [10] against [1, 2, 3] is the most extreme of 4.
        let t = permutation_test(&[10.0], &[1.0, 2.0, 3.0]).unwrap();
        assert_eq!((t.p, t.floor, t.relabellings), (0.25, 0.25, 4));
        // 5 against 5, fully separated: the floor the issue names, 2/252 = 0.008.
        let t = permutation_test(&[6.0, 7.0, 8.0, 9.0, 10.0], &[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(t.relabellings, 252);
        assert!((t.p - 2.0 / 252.0).abs() < 1e-12 && t.p == t.floor, "{t:?}");
        // No difference at all: every relabelling is as extreme.
        assert_eq!(permutation_test(&[1.0, 1.0], &[1.0, 1.0]).unwrap().p, 1.0);
        // Overlapping samples are not extreme: [1, 4] against [2, 3] has difference 0.
        assert_eq!(permutation_test(&[1.0, 4.0], &[2.0, 3.0]).unwrap().p, 1.0);
        assert_eq!(permutation_test(&[], &[1.0]), None);
        assert_eq!(binomial(10, 5), 252);
        assert_eq!(binomial(20, 10), 184_756);
    }

    #[test]
    fn the_paired_comparison_flips_the_signs_of_the_runs_differences() {
        // Sign flips of [0.1, 0.2, 0.3]: 8 sign patterns, |sum| 0.6 twice (all +, all
        // -), so p = 2/8, the floor.
        let t = sign_flip_test(&[0.1, 0.2, 0.3]).unwrap();
        assert_eq!((t.p, t.floor, t.relabellings), (0.25, 0.25, 8));
        // [0.3, -0.1]: |sum| of the four patterns 0.2, 0.4, 0.4, 0.2: p = 1.
        assert_eq!(sign_flip_test(&[0.3, -0.1]).unwrap().p, 1.0);
        // Two measurements of three runs on 2 scenes of 4 episodes: b is a with one
        // more success in every run: -1/8 in each, never above 0 in a replicate,
        // and every sign the same.
        let scenes = [26, 26, 26, 26, 27, 27, 27, 27];
        let a: SeedEpisodes = (0..3)
            .map(|r| (0..8).map(|e| f64::from(e % 3 == r)).collect())
            .collect();
        let mut b = a.clone();
        for run in &mut b {
            let first_failure = run.iter().position(|v| *v == 0.0).unwrap();
            run[first_failure] = 1.0;
        }
        let c = compare_paired(&a, &b, &scenes).unwrap();
        assert!((c.difference + 0.125).abs() < 1e-12, "{c:?}");
        assert!(
            c.scene_ci_low <= c.difference && c.difference <= c.scene_ci_high,
            "{c:?}"
        );
        assert!(c.scene_ci_high <= 0.0, "{c:?}");
        assert_eq!(c.permutation.unwrap().p, 0.25);
        assert_eq!(c.runs, 3);
        assert_eq!(compare_paired(&a, &b[..2].to_vec(), &scenes), None);
    }
}
