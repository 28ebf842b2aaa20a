//! Statistics that can decide whether one method beats another: a 95% confidence
//! interval of the difference from a paired hierarchical bootstrap, and Welch's
//! t-test over seed means. Pure functions of their inputs (the bootstrap's resampling
//! is seeded), so RESULTS.md regenerates to the same text.
//!
//! The bootstrap respects the protocol's structure: training seeds are independent
//! draws of each method (resampled per method), and every method runs the same fixed
//! episode list (resampled once per replicate and shared by both methods, which is the
//! pairing). A replicate's difference is the mean over its resampled seeds of each
//! method's mean over the resampled episodes.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Bootstrap replicates behind every interval.
pub const BOOTSTRAP_REPLICATES: usize = 2000;
/// Seed of the bootstrap's resampling.
pub const BOOTSTRAP_SEED: u64 = 0x0b00_7571_2a90;

/// One method's per-episode values (SPL or success as 0/1) per training seed, every
/// seed on the same episode list in the same order.
pub type SeedEpisodes = Vec<Vec<f64>>;

/// A difference `a - b` with its evidence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Mean of `a`'s seed means minus `b`'s.
    pub difference: f64,
    /// 95% percentile interval of the bootstrap's differences.
    pub ci_low: f64,
    pub ci_high: f64,
    /// Two-sided p of Welch's t-test over seed means (`None` with fewer than 2 seeds
    /// of either method, or no variance at all).
    pub welch_p: Option<f64>,
    /// Seeds of each method.
    pub n_a: usize,
    pub n_b: usize,
}

impl Comparison {
    /// Whether the interval excludes zero.
    pub fn decided(&self) -> bool {
        self.ci_low > 0.0 || self.ci_high < 0.0
    }
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// Compares `a` with `b`; `None` when either has no seed or the seeds' episode lists
/// differ in length (they are not the same protocol).
pub fn compare(a: &SeedEpisodes, b: &SeedEpisodes) -> Option<Comparison> {
    let episodes = a.first()?.len();
    if b.is_empty() || episodes == 0 || a.iter().chain(b).any(|seed| seed.len() != episodes) {
        return None;
    }
    let seed_means = |m: &SeedEpisodes| m.iter().map(|s| mean(s)).collect::<Vec<f64>>();
    let (means_a, means_b) = (seed_means(a), seed_means(b));
    let difference = mean(&means_a) - mean(&means_b);
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut replicates = Vec::with_capacity(BOOTSTRAP_REPLICATES);
    let mut picked = vec![0usize; episodes];
    for _ in 0..BOOTSTRAP_REPLICATES {
        for slot in picked.iter_mut() {
            *slot = rng.random_range(0..episodes);
        }
        let method_mean = |m: &SeedEpisodes, rng: &mut ChaCha8Rng| {
            let total: f64 = (0..m.len())
                .map(|_| {
                    let seed = &m[rng.random_range(0..m.len())];
                    picked.iter().map(|&e| seed[e]).sum::<f64>() / episodes as f64
                })
                .sum();
            total / m.len() as f64
        };
        let value = method_mean(a, &mut rng) - method_mean(b, &mut rng);
        replicates.push(value);
    }
    replicates.sort_by(f64::total_cmp);
    let at = |q: f64| replicates[((q * (BOOTSTRAP_REPLICATES - 1) as f64).round()) as usize];
    Some(Comparison {
        difference,
        ci_low: at(0.025),
        ci_high: at(0.975),
        welch_p: welch_p(&means_a, &means_b),
        n_a: a.len(),
        n_b: b.len(),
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
        // with a little seed noise: the interval is around +0.4 and excludes 0.
        let seeds = |rate: f64, shift: usize| -> SeedEpisodes {
            (0..3)
                .map(|s| {
                    (0..200)
                        .map(|e| f64::from(((e + s * 7 + shift) % 100) < (rate * 100.0) as usize))
                        .collect()
                })
                .collect()
        };
        let (a, b) = (seeds(0.8, 0), seeds(0.4, 3));
        let clear = compare(&a, &b).unwrap();
        assert!((clear.difference - 0.4).abs() < 0.02, "{clear:?}");
        assert!(
            clear.decided() && clear.ci_low > 0.3 && clear.ci_high < 0.5,
            "{clear:?}"
        );
        assert!(clear.welch_p.unwrap() < 0.001, "{clear:?}");
        // The same method against itself (shifted seeds): no difference shown.
        let same = compare(&seeds(0.5, 0), &seeds(0.5, 11)).unwrap();
        assert!(!same.decided(), "{same:?}");
        // Deterministic.
        assert_eq!(compare(&a, &b), compare(&a, &b));
        // Different episode lists are no comparison.
        assert_eq!(compare(&a, &vec![vec![1.0; 10]]), None);
    }
}
