//! Frozen appearance vectors: what the agent's "camera" reports for each thing it
//! sees, and the prototypes the stand-in detector matches against.
//!
//! The paper feeds frozen ResNet-50 features; this simulator emits frozen features
//! directly, built so that related categories look alike and nothing carries a
//! one-hot identity channel:
//!
//! ```text
//! appearance(instance) = clamp(family_base[family] + class_offset[class] + jitter(scene seed, object index), -1, 1)
//! prototype(class)     = clamp(family_base[family] + class_offset[class], -1, 1)
//! ```
//!
//! - `family_base`: one fixed vector per [`Family`], each coordinate uniform in
//!   `[-FAMILY_SPREAD, FAMILY_SPREAD]`, drawn from a fixed seed, so two families are
//!   far apart on average.
//! - `class_offset`: one fixed vector per class, each coordinate uniform in
//!   `[-CLASS_SPREAD, CLASS_SPREAD]`: categories of one family are close but distinct.
//! - `jitter`: per instance, uniform in `[-JITTER_SPREAD, JITTER_SPREAD]`, seeded from
//!   `(scene.seed, object index)`, like a texture that differs between scenes.
//!
//! All vectors are deterministic: the same (class, dimension) always gives the same
//! prototype, on every machine, and coordinate `i` does not depend on the dimension
//! asked for (the first 8 coordinates of a 16-d vector equal the 8-d vector).
//!
//! That is world v1's [`AppearanceModel::FamilyOffsets`]. Its families line up with
//! the word vectors' neighbourhoods, so a map fitted from names to looks on the known
//! categories predicts a novel category's looks. World v2 uses
//! [`AppearanceModel::Seeded`]: every class's prototype is drawn afresh from the
//! world seed, with only a weak share of the family base mixed in:
//!
//! ```text
//! prototype(class) = clamp(family_weight * family_base[family] + seeded_offset[seed, class], -1, 1)
//! seeded_offset coordinates uniform in [-SEEDED_SPREAD, SEEDED_SPREAD]
//! ```

use crate::catalog::{Class, Family, detector_classes};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Half-width of a family base coordinate: families sit far apart (mean squared
/// coordinate difference 0.24 between two families).
pub const FAMILY_SPREAD: f32 = 0.6;
/// Half-width of a class offset coordinate: same-family classes differ by a mean
/// squared coordinate difference of 0.06, a quarter of the between-family one.
pub const CLASS_SPREAD: f32 = 0.3;
/// Half-width of a per-instance jitter coordinate: small against [`CLASS_SPREAD`], so
/// an instance stays recognisably its class.
pub const JITTER_SPREAD: f32 = 0.05;

/// Seed stream for family bases (an arbitrary fixed constant: changing it changes
/// every appearance, so it never changes).
const FAMILY_SEED: u64 = 0xFA41_17B5_0000_0000;
/// Seed stream for class offsets (fixed for the same reason).
const CLASS_SEED: u64 = 0xC1A5_5000_0000_0000;
/// Mixed into the scene seed for instance jitter, so jitter never collides with the
/// scene generator's own use of that seed.
const JITTER_SALT: u64 = 0x717E_2000_0000_0000;

/// Half-width of a seeded offset coordinate (world v2): as wide as a v1 family base, so
/// prototypes spread over the same range as in v1.
pub const SEEDED_SPREAD: f32 = 0.6;
/// Seed stream of the seeded offsets, mixed with the world seed and the class.
const SEEDED_SALT: u64 = 0x5EED_A99E_0000_0000;

/// How class prototypes are made (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AppearanceModel {
    /// World v1: fixed family base + fixed class offset.
    FamilyOffsets,
    /// World v2: `family_weight` × family base + an offset drawn from `seed` (the world
    /// seed) per class.
    Seeded { seed: u64, family_weight: f32 },
}

impl AppearanceModel {
    /// The appearance of `class` without instance jitter, `[dim]`.
    pub fn prototype(&self, class: Class, dim: usize) -> Vec<f32> {
        let mut v = vec![0.0; dim];
        self.add_class_mean(class, &mut v);
        clamp_unit(&mut v);
        v
    }

    /// The appearance of object number `object_index` of a scene with seed
    /// `scene_seed`, `[dim]`: its class prototype plus a small deterministic jitter.
    pub fn instance(
        &self,
        class: Class,
        scene_seed: u64,
        object_index: usize,
        dim: usize,
    ) -> Vec<f32> {
        let mut v = vec![0.0; dim];
        self.add_class_mean(class, &mut v);
        let seed = mix_seed(scene_seed, JITTER_SALT, object_index as u64);
        add_uniform(seed, JITTER_SPREAD, &mut v);
        clamp_unit(&mut v);
        v
    }

    /// What a blurry view of a thing of `family` shows: the mean of the prototypes of
    /// every class of that family, `[dim]`.
    pub fn family_mean(&self, family: Family, dim: usize) -> Vec<f32> {
        let members: Vec<Class> = Class::all().filter(|c| c.info().family == family).collect();
        let mut mean = vec![0.0; dim];
        for class in &members {
            for (m, p) in mean.iter_mut().zip(self.prototype(*class, dim)) {
                *m += p / members.len() as f32;
            }
        }
        mean
    }

    /// Prototypes of the detector classes in score-vector order, `[C * dim]`.
    pub fn detector_prototypes(&self, detectors: &[Class], dim: usize) -> Vec<f32> {
        detectors
            .iter()
            .flat_map(|c| self.prototype(*c, dim))
            .collect()
    }

    fn add_class_mean(&self, class: Class, out: &mut [f32]) {
        match *self {
            AppearanceModel::FamilyOffsets => add_class_mean(class, out),
            AppearanceModel::Seeded {
                seed,
                family_weight,
            } => {
                add_family_base(class, family_weight, out);
                let class_seed = mix_seed(seed, SEEDED_SALT, class.index() as u64);
                add_uniform(class_seed, SEEDED_SPREAD, out);
            }
        }
    }
}

/// Fills `out` with uniform values in `[-spread, spread]` drawn from `seed`.
fn fill_uniform(seed: u64, spread: f32, out: &mut [f32]) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for v in out.iter_mut() {
        *v = rng.random_range(-spread..=spread);
    }
}

/// Adds the family base and class offset of `class` into `out` (`[A]`), unclamped.
fn add_class_mean(class: Class, out: &mut [f32]) {
    add_family_base(class, 1.0, out);
    add_uniform(CLASS_SEED ^ class.index() as u64, CLASS_SPREAD, out);
}

/// Adds `weight` x the base vector of `class`'s family into `out`.
fn add_family_base(class: Class, weight: f32, out: &mut [f32]) {
    let mut base = vec![0.0; out.len()];
    fill_uniform(
        FAMILY_SEED ^ family_index(class.info().family),
        FAMILY_SPREAD,
        &mut base,
    );
    out.iter_mut()
        .zip(&base)
        .for_each(|(o, b)| *o += weight * b);
}

/// Adds values uniform in `[-spread, spread]` drawn from `seed` into `out`.
fn add_uniform(seed: u64, spread: f32, out: &mut [f32]) {
    let mut part = vec![0.0; out.len()];
    fill_uniform(seed, spread, &mut part);
    out.iter_mut().zip(&part).for_each(|(o, p)| *o += p);
}

/// A seed for item `index` of a stream: `base` salted, then spread by a Fibonacci
/// multiplier so neighbouring bases and indices do not collide.
fn mix_seed(base: u64, salt: u64, index: u64) -> u64 {
    (base ^ salt)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index)
}

fn family_index(family: Family) -> u64 {
    family.index() as u64
}

fn clamp_unit(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = x.clamp(-1.0, 1.0));
}

/// The appearance of `class` without instance jitter (the detector prototype), `[dim]`.
pub fn prototype(class: Class, dim: usize) -> Vec<f32> {
    let mut v = vec![0.0; dim];
    add_class_mean(class, &mut v);
    clamp_unit(&mut v);
    v
}

/// The v1 appearance of object number `object_index` of a scene with seed
/// `scene_seed`, `[dim]` ([`AppearanceModel::FamilyOffsets`]).
pub fn instance_appearance(
    class: Class,
    scene_seed: u64,
    object_index: usize,
    dim: usize,
) -> Vec<f32> {
    AppearanceModel::FamilyOffsets.instance(class, scene_seed, object_index, dim)
}

/// Prototypes of every class, `[NUM_CLASSES * dim]`, row `class.index()`.
pub fn prototype_table(dim: usize) -> Vec<f32> {
    Class::all().flat_map(|c| prototype(c, dim)).collect()
}

/// Prototypes of the detector classes in score-vector order, `[C * dim]`.
pub fn detector_prototypes(dim: usize) -> Vec<f32> {
    detector_classes()
        .flat_map(|(c, _)| prototype(c, dim))
        .collect()
}

/// Width of the detector's similarity kernel in mean squared coordinate difference:
/// an instance against its own prototype (jitter only, ~0.001) scores ~0.97, a
/// same-family class (~0.06) ~0.14, another family (~0.3) ~0.
pub const DETECTOR_KERNEL_MSD: f32 = 0.03;

/// Similarity in `[0, 1]` of a seen appearance to a prototype (both `[A]`):
/// `exp(-mean((seen - proto)^2) / DETECTOR_KERNEL_MSD)`.
pub fn similarity(seen: &[f32], prototype: &[f32]) -> f32 {
    let dim = seen.len().max(1) as f32;
    let msd: f32 = seen
        .iter()
        .zip(prototype)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f32>()
        / dim;
    (-msd / DETECTOR_KERNEL_MSD).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::names;

    fn msd(a: &[f32], b: &[f32]) -> f32 {
        a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>() / a.len() as f32
    }

    #[test]
    fn vectors_are_bounded_deterministic_and_prefix_stable() {
        for class in Class::all() {
            let p8 = prototype(class, 8);
            assert_eq!(p8, prototype(class, 8));
            assert!(p8.iter().all(|v| (-1.0..=1.0).contains(v)));
            assert_eq!(&prototype(class, 16)[..8], &p8[..]);
        }
    }

    #[test]
    fn related_categories_look_more_alike_than_unrelated_ones() {
        // Averaged over all pairs, same-family classes are closer than cross-family ones.
        let protos: Vec<Vec<f32>> = Class::all().map(|c| prototype(c, 8)).collect();
        let (mut same, mut n_same, mut cross, mut n_cross) = (0.0, 0, 0.0, 0);
        for a in Class::all() {
            for b in Class::all().filter(|b| *b > a) {
                let d = msd(&protos[a.index()], &protos[b.index()]);
                if a.info().family == b.info().family {
                    same += d;
                    n_same += 1;
                } else {
                    cross += d;
                    n_cross += 1;
                }
            }
        }
        assert!(same / n_same as f32 * 2.0 < cross / n_cross as f32);
    }

    #[test]
    fn jitter_is_small_per_instance_and_differs_between_scenes() {
        let a = instance_appearance(names::Mug, 1, 3, 8);
        let b = instance_appearance(names::Mug, 2, 3, 8);
        assert_ne!(a, b);
        assert_eq!(a, instance_appearance(names::Mug, 1, 3, 8));
        let proto = prototype(names::Mug, 8);
        assert!(
            a.iter()
                .zip(&proto)
                .all(|(x, p)| (x - p).abs() <= JITTER_SPREAD + 1e-6)
        );
        assert!(similarity(&a, &proto) > 0.9);
        assert!(similarity(&prototype(names::Fridge, 8), &proto) < 0.5);
    }
}
