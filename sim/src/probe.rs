//! Probes of what a world gives away, the acceptance checks of world v2
//! (docs/WORLD.md, `sim probe`):
//!
//! - **Names → looks.** A ridge regression from a category's word vector to its
//!   appearance prototype, fitted on the known categories of every room type (those
//!   novel in none), predicts
//!   each novel (test) category's prototype; the prediction counts as right when the
//!   nearest prototype among all of the room's categories is the novel category's own.
//!   Chance is 1 / (number of the room's categories). Averaged over world seeds (v2
//!   draws the prototypes from the world seed).
//! - **One ray → class.** A nearest-class-mean classifier (linear: class `k` scores
//!   `2 mu_k . x - |mu_k|^2`) on a single ray's slot, fitted on the rays of training
//!   scenes, decodes the class of what the ray met on held-out scenes: the small
//!   object on the furniture cell from the slot's item part when the cell carries
//!   one, else the furniture or wall object from its hit part. Its accuracy is
//!   reported within 1 m and beyond that thing's recognition range (world v2's ranges,
//!   also for v1, so the two compare).
//!
//! Pure computation on generated scenes; nothing here touches files.

use crate::SceneError;
use crate::catalog::{Class, NUM_CLASSES, RoomType, names};
use crate::generator::generate_scene_in;
use crate::wordvec::{WordVecError, WordVectors};
use crate::world::{
    RayRecord, V2_FURNITURE_RECOGNITION_M, V2_SMALL_RECOGNITION_M, World, WorldConfig,
};
use serde::Serialize;

/// Ridge penalty of the names → looks regression: of 1, 10, 30 and 100, the one whose
/// fit explains world v1's novel looks best (mean R^2 0.20), so that the probe gives a
/// learnable map its best chance to show.
pub const RIDGE_LAMBDA: f64 = 30.0;
/// Scenes whose rays fit the ray classifier (the training split).
pub const FIT_SCENES: std::ops::RangeInclusive<u32> = 1..=20;
/// Held-out scenes the ray classifier is scored on (the test split).
pub const SCORE_SCENES: std::ops::RangeInclusive<u32> = 26..=30;

/// The probe figures of one room type.
#[derive(Clone, Debug, Serialize)]
pub struct RoomProbe {
    pub room: RoomType,
    /// Names → looks: share of novel categories whose predicted prototype is nearest
    /// their own, over every world seed probed.
    pub name_to_look_accuracy: f64,
    /// 1 / (number of the room's categories).
    pub name_to_look_chance: f64,
    /// Names → looks: share of the novel prototypes' variance (around the known
    /// prototypes' mean) that the regression explains, `1 - SSE / SST`, pooled over
    /// the seeds. 0: no better than guessing the mean look; below 0: worse.
    pub name_to_look_r2: f64,
    /// One ray → class accuracy within 1 m, on held-out scenes.
    pub ray_accuracy_within_1m: f64,
    /// Rays scored within 1 m.
    pub rays_within_1m: usize,
    /// One ray → class accuracy beyond the thing's recognition range.
    pub ray_accuracy_beyond_range: f64,
    /// Rays scored beyond the recognition range.
    pub rays_beyond_range: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    #[error(transparent)]
    WordVectors(#[from] WordVecError),
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("no world seeds to probe")]
    NoSeeds,
}

/// Probes `room` in the world `config_for(world_seed)`: names → looks over every seed
/// of `world_seeds`, one ray → class with the first seed's scenes.
pub fn probe_room(
    room: RoomType,
    world_seeds: &[u64],
    config_for: impl Fn(u64) -> WorldConfig,
) -> Result<RoomProbe, ProbeError> {
    let words = WordVectors::builtin()?;
    let first = *world_seeds.first().ok_or(ProbeError::NoSeeds)?;
    let mut total = NamesToLooks::default();
    for &seed in world_seeds {
        let one = names_to_looks(room, &words, &config_for(seed))?;
        total.right += one.right;
        total.tried += one.tried;
        total.sse += one.sse;
        total.sst += one.sst;
    }
    let categories = room.all_categories().count();
    let config = config_for(first);
    let rays = RayProbe::new(room, first, &config)?;
    Ok(RoomProbe {
        room,
        name_to_look_accuracy: total.right as f64 / total.tried.max(1) as f64,
        name_to_look_chance: 1.0 / categories as f64,
        name_to_look_r2: 1.0 - total.sse / total.sst.max(f64::MIN_POSITIVE),
        ray_accuracy_within_1m: rays.within.accuracy(),
        rays_within_1m: rays.within.total,
        ray_accuracy_beyond_range: rays.beyond.accuracy(),
        rays_beyond_range: rays.beyond.total,
    })
}

/// The names → looks probe's tallies.
#[derive(Clone, Copy, Debug, Default)]
struct NamesToLooks {
    right: usize,
    tried: usize,
    /// Squared error of the predicted novel prototypes.
    sse: f64,
    /// Squared distance of the novel prototypes from the known prototypes' mean.
    sst: f64,
}

/// The names → looks probe of one room in one world.
fn names_to_looks(
    room: RoomType,
    words: &WordVectors,
    config: &WorldConfig,
) -> Result<NamesToLooks, ProbeError> {
    let dim = config.appearance_dim;
    let word = |class: Class| -> Result<Vec<f64>, ProbeError> {
        let mut v: Vec<f64> = words
            .embed_name(class.name())?
            .iter()
            .map(|&x| f64::from(x))
            .collect();
        v.push(1.0); // bias
        Ok(v)
    };
    let look = |class: Class| -> Vec<f64> {
        config
            .appearance
            .prototype(class, dim)
            .into_iter()
            .map(f64::from)
            .collect()
    };
    // Fitted on every known category of every room type (more data than one room's
    // agent ever has as targets: the stronger test), never on a novel one.
    let train = known_categories();
    let xs = train
        .iter()
        .map(|&c| word(c))
        .collect::<Result<Vec<_>, _>>()?;
    let ys: Vec<Vec<f64>> = train.iter().map(|&c| look(c)).collect();
    let weights = ridge(&xs, &ys, RIDGE_LAMBDA);
    let all: Vec<Class> = room.all_categories().collect();
    let prototypes: Vec<Vec<f64>> = all.iter().map(|&c| look(c)).collect();
    let mean: Vec<f64> = (0..dim)
        .map(|j| ys.iter().map(|y| y[j]).sum::<f64>() / ys.len() as f64)
        .collect();
    let squared =
        |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum() };
    let mut tally = NamesToLooks::default();
    for &novel in room.test_categories() {
        let x = word(novel)?;
        let predicted: Vec<f64> = (0..dim)
            .map(|j| x.iter().zip(&weights).map(|(xi, row)| xi * row[j]).sum())
            .collect();
        let actual = look(novel);
        tally.sse += squared(&predicted, &actual);
        tally.sst += squared(&mean, &actual);
        tally.tried += 1;
        if all[nearest(&predicted, &prototypes)] == novel {
            tally.right += 1;
        }
    }
    Ok(tally)
}

/// The categories that are known (training) targets in some room type and novel in
/// none.
fn known_categories() -> Vec<Class> {
    let novel: Vec<Class> = RoomType::ALL
        .iter()
        .flat_map(|r| r.test_categories().iter().copied())
        .collect();
    let mut known: Vec<Class> = RoomType::ALL
        .iter()
        .flat_map(|r| r.train_categories().iter().copied())
        .filter(|c| !novel.contains(c))
        .collect();
    known.sort();
    known.dedup();
    known
}

/// Ridge regression `W = (X^T X + lambda I)^-1 X^T Y`; rows of `xs` and `ys` are
/// samples. Returns `W` as `[features][outputs]`.
fn ridge(xs: &[Vec<f64>], ys: &[Vec<f64>], lambda: f64) -> Vec<Vec<f64>> {
    let features = xs[0].len();
    let outputs = ys[0].len();
    let mut gram = vec![vec![0.0; features]; features];
    let mut cross = vec![vec![0.0; outputs]; features];
    for (x, y) in xs.iter().zip(ys) {
        for ((gram_row, cross_row), xi) in gram.iter_mut().zip(&mut cross).zip(x) {
            for (g, xj) in gram_row.iter_mut().zip(x) {
                *g += xi * xj;
            }
            for (c, yj) in cross_row.iter_mut().zip(y) {
                *c += xi * yj;
            }
        }
    }
    for (i, row) in gram.iter_mut().enumerate() {
        row[i] += lambda;
    }
    solve(gram, cross)
}

/// Solves `A X = B` by Gauss-Jordan elimination with partial pivoting (`A` symmetric
/// positive definite here, so every pivot is non-zero).
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    let n = a.len();
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&r, &s| a[r][col].abs().total_cmp(&a[s][col].abs()))
            .unwrap_or(col);
        a.swap(col, pivot);
        b.swap(col, pivot);
        let p = a[col][col];
        for v in a[col].iter_mut() {
            *v /= p;
        }
        for v in b[col].iter_mut() {
            *v /= p;
        }
        let (pivot_a, pivot_b) = (a[col].clone(), b[col].clone());
        for (row, (a_row, b_row)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
            let factor = a_row[col];
            if row != col && factor != 0.0 {
                for (v, p) in a_row.iter_mut().zip(&pivot_a) {
                    *v -= factor * p;
                }
                for (v, p) in b_row.iter_mut().zip(&pivot_b) {
                    *v -= factor * p;
                }
            }
        }
    }
    b
}

/// Index of the row of `candidates` nearest `x` (Euclidean).
fn nearest(x: &[f64], candidates: &[Vec<f64>]) -> usize {
    let distance = |c: &Vec<f64>| -> f64 { c.iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum() };
    (0..candidates.len())
        .min_by(|&i, &j| distance(&candidates[i]).total_cmp(&distance(&candidates[j])))
        .unwrap_or(0)
}

#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    right: usize,
    total: usize,
}

impl Tally {
    fn accuracy(&self) -> f64 {
        self.right as f64 / self.total.max(1) as f64
    }
}

/// The one ray → class probe of one room in one world.
struct RayProbe {
    within: Tally,
    beyond: Tally,
}

impl RayProbe {
    fn new(room: RoomType, world_seed: u64, config: &WorldConfig) -> Result<RayProbe, ProbeError> {
        let dim = config.appearance_dim;
        let slot_len = 2 * dim + 1;
        // Class means of the fitting scenes' rays, one table per part of the slot:
        // the item part for rays whose furniture cell carries an item, the hit part
        // for the others.
        let mut sums = [
            vec![vec![0.0f64; dim]; NUM_CLASSES],
            vec![vec![0.0f64; dim]; NUM_CLASSES],
        ];
        let mut counts = [vec![0usize; NUM_CLASSES], vec![0usize; NUM_CLASSES]];
        for index in FIT_SCENES {
            let world = World::compile(
                &generate_scene_in(config.layout, room, index, world_seed),
                config,
            )?;
            for_each_labelled_ray(&world, slot_len, |record, slot, label| {
                let (table, part) = slot_part(record, slot, dim);
                counts[table][label.index()] += 1;
                for (s, v) in sums[table][label.index()].iter_mut().zip(part) {
                    *s += f64::from(*v);
                }
            });
        }
        let means: Vec<Vec<(Class, Vec<f64>)>> = (0..2)
            .map(|table| {
                Class::all()
                    .filter(|c| counts[table][c.index()] > 0)
                    .map(|c| {
                        let n = counts[table][c.index()] as f64;
                        (c, sums[table][c.index()].iter().map(|s| s / n).collect())
                    })
                    .collect()
            })
            .collect();
        let candidates: Vec<Vec<Vec<f64>>> = means
            .iter()
            .map(|table| table.iter().map(|(_, m)| m.clone()).collect())
            .collect();

        let mut probe = RayProbe {
            within: Tally::default(),
            beyond: Tally::default(),
        };
        for index in SCORE_SCENES {
            let world = World::compile(
                &generate_scene_in(config.layout, room, index, world_seed),
                config,
            )?;
            for_each_labelled_ray(&world, slot_len, |record, slot, label| {
                let (table, part) = slot_part(record, slot, dim);
                let x: Vec<f64> = part.iter().map(|&v| f64::from(v)).collect();
                let correct = !candidates[table].is_empty()
                    && means[table][nearest(&x, &candidates[table])].0 == label;
                // The labelled thing's range: a small object's, unless it is furniture.
                let range = if record.item.is_none() && record.on_furniture {
                    V2_FURNITURE_RECOGNITION_M
                } else {
                    V2_SMALL_RECOGNITION_M
                };
                let tally = if record.distance_m <= 1.0 {
                    Some(&mut probe.within)
                } else if record.distance_m > range {
                    Some(&mut probe.beyond)
                } else {
                    None
                };
                if let Some(tally) = tally {
                    tally.total += 1;
                    tally.right += usize::from(correct);
                }
            });
        }
        Ok(probe)
    }
}

/// The part of a ray's slot that carries the labelled thing: (table, floats), table 1
/// and the item part `[A..2A]` for a ray whose furniture cell carries an item, else
/// table 0 and the hit part `[0..A]`.
fn slot_part<'s>(record: &RayRecord, slot: &'s [f32], dim: usize) -> (usize, &'s [f32]) {
    if record.item.is_some() {
        (1, &slot[dim..2 * dim])
    } else {
        (0, &slot[..dim])
    }
}

/// Calls `f(record, slot, label)` for every ray of `world` that met a category: the
/// label is the item on the hit furniture cell if any, else what was hit; rays that
/// met only bare wall or non-category structure are skipped.
fn for_each_labelled_ray(
    world: &World,
    slot_len: usize,
    mut f: impl FnMut(&RayRecord, &[f32], Class),
) {
    for record in world.ray_records() {
        let label = record.item.unwrap_or(record.hit);
        if label == names::Wall || !label.is_category() {
            continue;
        }
        let frame = world.frame(record.state as usize);
        let ray = record.ray as usize;
        f(&record, &frame[ray * slot_len..(ray + 1) * slot_len], label);
    }
}

/// Success rate and SPL of the uniformly random policy without Stop on `episodes`
/// episodes of `room`'s training scenes with known objects, drawn as training draws
/// them (scene, target and start uniform). The calibration figure of `sim stats`;
/// `learner random-baseline` runs the protocol's fixed episodes.
pub fn random_policy_without_stop(
    room: RoomType,
    world_seed: u64,
    config: &WorldConfig,
    episodes: usize,
    seed: u64,
) -> Result<(f64, f64), crate::env::EnvError> {
    use crate::action::Action;
    use crate::env::{Env, EnvConfig, ObjectSplit, TaskSampler};
    use crate::generator::Split;
    use rand::{RngExt, SeedableRng};

    let env_config = EnvConfig {
        with_stop: false,
        world: config.clone(),
        ..EnvConfig::default()
    };
    let mut sampler =
        TaskSampler::generate(room, Split::Train, ObjectSplit::Known, world_seed, config)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut env = Env::new(&env_config, seed);
    let actions = Action::action_set(false);
    let mut records = Vec::with_capacity(episodes);
    while records.len() < episodes {
        let (world, target) = sampler.draw(&mut rng);
        env.reset(world, target, &mut rng)?;
        loop {
            let action = actions[rng.random_range(0..actions.len())];
            if let Some(record) = env.step(action).episode {
                records.push(record);
                break;
            }
        }
    }
    Ok((
        crate::metrics::success_rate(&records),
        crate::metrics::spl(&records),
    ))
}
