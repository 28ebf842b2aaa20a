//! Running a fixed episode list: environments stepped in lockstep batches with one
//! batched policy forward pass per step (as in the rollout collector), and the
//! per-setting result (episode records, success rate, SPL, mean length).
//!
//! Actions are *sampled* from the policy's softmax, not taken greedily: this is how
//! A3C agents are evaluated in the paper's line of work (an argmax policy can loop
//! forever between two states, and the paper's random baseline is the uniform
//! softmax). Every episode owns its RNGs, derived from (action seed, room, setting,
//! episode number): one for actions and one for the detector noise. So an episode's
//! outcome does not depend on which other episodes share its batch, and batch 1 and
//! batch 32 give identical results for any policy whose forward pass is exact per row
//! (the random policy, any hand-written [`EpisodeActor`]); a network's batched GEMM
//! may round differently at another batch size, which can flip a rare sample.

use super::EvalError;
use super::episodes::{EpisodeSpec, EvalSetting, SceneSet};
use learning::model::{ModelInputs, ModelOutputs, Policy, Workspace};
use learning::sampling::sample_action;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::action::Action;
use sim::env::{Env, EnvConfig, ObservationLayout};
use sim::metrics::{self, EpisodeRecord};
use sim::seeds::splitmix64;
use sim::world::World;
use std::sync::Arc;

/// Episodes stepped in lockstep unless configured: large enough that the batched
/// forward pass runs at GEMM speed, small enough that the tail of a list (when fewer
/// episodes remain than slots) stays short.
pub const DEFAULT_BATCH: usize = 32;

/// Stream tag mixed into an episode's seed for its detector-noise RNG, so the noise
/// and the action samples are independent streams.
const NOISE_STREAM: u64 = 0x6E6F_6973_6500_0001;

/// How to run an episode list: lockstep width and the action-sampling seed.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EvalOptions {
    /// Episodes stepped in lockstep (one batched forward pass per step).
    pub batch: usize,
    /// Seed of the per-episode action and detector-noise RNGs.
    pub action_seed: u64,
}

impl Default for EvalOptions {
    fn default() -> EvalOptions {
        EvalOptions {
            batch: DEFAULT_BATCH,
            action_seed: 1,
        }
    }
}

/// Chooses actions for a batch of running episodes. The evaluator calls it once per
/// lockstep step with the running environments; [`PolicyActor`] runs a [`Policy`],
/// tests plug in an oracle.
pub trait EpisodeActor {
    /// |A|: actions are indices into `Action::action_set(with_stop)`.
    fn num_actions(&self) -> usize;

    /// Writes an action index for `envs[i]` into `actions[i]`, drawing any randomness
    /// from `rngs[i]` (episode `i`'s own action RNG). All three slices have one
    /// entry per running episode.
    fn choose_actions(
        &mut self,
        envs: &[Env],
        rngs: &mut [ChaCha8Rng],
        actions: &mut [usize],
    ) -> Result<(), EvalError>;
}

/// A [`Policy`] with its parameters and the reusable buffers of its forward pass;
/// samples actions from the softmax of its logits.
pub struct PolicyActor<'a> {
    policy: &'a Policy<f32>,
    params: &'a [f32],
    layout: ObservationLayout,
    workspace: Workspace<f32>,
    /// `[B][V]`: stacked frames.
    visual: Vec<f32>,
    /// `[B][C]`: detector scores.
    scores: Vec<f32>,
    /// `[B]`: target categories (graph node indices).
    targets: Vec<u32>,
    /// `[B][|A|]`
    logits: Vec<f32>,
    /// `[B]`
    values: Vec<f32>,
}

impl<'a> PolicyActor<'a> {
    /// Buffers sized for `batch` episodes of `env_config`'s observation layout.
    pub fn new(
        policy: &'a Policy<f32>,
        params: &'a [f32],
        env_config: &EnvConfig,
        batch: usize,
    ) -> PolicyActor<'a> {
        let layout = ObservationLayout::new(env_config);
        // `params` is borrowed for the actor's life: one weights generation throughout.
        let mut workspace = Workspace::new();
        workspace.set_weights_generation(Some(0));
        let mut actor = PolicyActor {
            policy,
            params,
            layout,
            workspace,
            visual: Vec::new(),
            scores: Vec::new(),
            targets: Vec::new(),
            logits: Vec::new(),
            values: Vec::new(),
        };
        actor.reserve(batch);
        actor
    }

    /// Grows the buffers to hold `batch` rows (no-op when they already do).
    fn reserve(&mut self, batch: usize) {
        if self.targets.len() >= batch {
            return;
        }
        self.visual.resize(batch * self.layout.visual_len, 0.0);
        self.scores.resize(batch * self.layout.scores_len, 0.0);
        self.targets.resize(batch, 0);
        self.logits.resize(batch * self.policy.num_actions(), 0.0);
        self.values.resize(batch, 0.0);
    }
}

impl EpisodeActor for PolicyActor<'_> {
    fn num_actions(&self) -> usize {
        self.policy.num_actions()
    }

    fn choose_actions(
        &mut self,
        envs: &[Env],
        rngs: &mut [ChaCha8Rng],
        actions: &mut [usize],
    ) -> Result<(), EvalError> {
        let batch = envs.len();
        self.reserve(batch);
        let (v, c, a) = (
            self.layout.visual_len,
            self.layout.scores_len,
            self.policy.num_actions(),
        );
        for (row, env) in envs.iter().enumerate() {
            env.write_observation(
                &mut self.visual[row * v..(row + 1) * v],
                &mut self.scores[row * c..(row + 1) * c],
            );
            self.targets[row] = env.target().index() as u32;
        }
        self.policy.forward(
            self.params,
            &mut self.workspace,
            ModelInputs {
                batch,
                visual: &self.visual[..batch * v],
                scores: &self.scores[..batch * c],
                targets: &self.targets[..batch],
            },
            ModelOutputs {
                logits: &mut self.logits[..batch * a],
                values: &mut self.values[..batch],
            },
        )?;
        for ((row_logits, rng), action) in self
            .logits
            .chunks_exact(a)
            .zip(rngs.iter_mut())
            .zip(actions.iter_mut())
        {
            *action = sample_action(row_logits, rng).0;
        }
        Ok(())
    }
}

/// What one setting measured. Rates are fractions in `[0, 1]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettingResult {
    pub setting: EvalSetting,
    /// N.
    pub episodes: usize,
    /// Fraction of successful episodes.
    pub success_rate: f64,
    /// (1/N) Σ S_i L_i / max(P_i, L_i).
    pub spl: f64,
    /// Mean P (actions taken, the final Stop included) over all episodes.
    pub mean_length: f64,
    /// Mean L (shortest possible actions) over all episodes.
    pub mean_shortest: f64,
    /// One record per episode, in the order of the episode list. Saved as columns
    /// (see [`record_columns`]); reports written as a list of records still load.
    #[serde(with = "record_columns")]
    pub records: Vec<EpisodeRecord>,
}

/// The episode records of a report as columns: `success` a string of `0`/`1`, then
/// one array per field. A report of 10,000 episodes takes ~0.2 MB instead of ~1.5 MB
/// as a list of objects. Reading accepts both forms; columns of unequal length are
/// an error naming the field.
mod record_columns {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use sim::catalog::Class;
    use sim::metrics::EpisodeRecord;

    #[derive(Serialize, Deserialize)]
    struct Columns {
        success: String,
        actions: Vec<u32>,
        shortest: Vec<u32>,
        target: Vec<Class>,
        scene_index: Vec<u32>,
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Stored {
        Columns(Columns),
        Rows(Vec<EpisodeRecord>),
    }

    pub fn serialize<S: Serializer>(records: &[EpisodeRecord], s: S) -> Result<S::Ok, S::Error> {
        Columns {
            success: records
                .iter()
                .map(|r| if r.success { '1' } else { '0' })
                .collect(),
            actions: records.iter().map(|r| r.actions).collect(),
            shortest: records.iter().map(|r| r.shortest).collect(),
            target: records.iter().map(|r| r.target).collect(),
            scene_index: records.iter().map(|r| r.scene_index).collect(),
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<EpisodeRecord>, D::Error> {
        use serde::de::Error;
        let columns = match Stored::deserialize(d)? {
            Stored::Rows(records) => return Ok(records),
            Stored::Columns(columns) => columns,
        };
        let n = columns.success.len();
        for (name, len) in [
            ("actions", columns.actions.len()),
            ("shortest", columns.shortest.len()),
            ("target", columns.target.len()),
            ("scene_index", columns.scene_index.len()),
        ] {
            if len != n {
                return Err(D::Error::custom(format!(
                    "records.{name} has {len} entries, records.success has {n}"
                )));
            }
        }
        columns
            .success
            .chars()
            .enumerate()
            .map(|(i, flag)| {
                let success = match flag {
                    '1' => true,
                    '0' => false,
                    other => {
                        return Err(D::Error::custom(format!(
                            "records.success[{i}] is '{other}', not 0 or 1"
                        )));
                    }
                };
                Ok(EpisodeRecord {
                    success,
                    actions: columns.actions[i],
                    shortest: columns.shortest[i],
                    target: columns.target[i],
                    scene_index: columns.scene_index[i],
                })
            })
            .collect()
    }
}

impl SettingResult {
    /// The metrics of `records` (all zero for an empty list).
    pub fn from_records(setting: EvalSetting, records: Vec<EpisodeRecord>) -> SettingResult {
        let mean = |value: fn(&EpisodeRecord) -> u32| {
            if records.is_empty() {
                0.0
            } else {
                records.iter().map(|r| f64::from(value(r))).sum::<f64>() / records.len() as f64
            }
        };
        SettingResult {
            setting,
            episodes: records.len(),
            success_rate: metrics::success_rate(&records),
            spl: metrics::spl(&records),
            mean_length: mean(|r| r.actions),
            mean_shortest: mean(|r| r.shortest),
            records,
        }
    }
}

/// Runs `specs` with `policy(params)` in `scenes`: see [`evaluate_with`].
pub fn evaluate(
    policy: &Policy<f32>,
    params: &[f32],
    scenes: &SceneSet,
    setting: EvalSetting,
    specs: &[EpisodeSpec],
    env_config: &EnvConfig,
    options: &EvalOptions,
) -> Result<SettingResult, EvalError> {
    let mut actor = PolicyActor::new(policy, params, env_config, options.batch);
    evaluate_with(&mut actor, scenes, setting, specs, env_config, options)
}

/// Runs every episode of `specs` to its end in `scenes` under `env_config` (its
/// action set, with or without Stop, and its step limit), `options.batch` episodes in
/// lockstep, with actions from `actor`. Each episode starts at its spec's pose
/// (`Env::reset_at`); a slot whose episode ends takes the next spec at once.
///
/// Errors before running anything when the setting's scenes are not `scenes`', a
/// spec names a scene outside `scenes`, or the actor's action count is not the
/// action set's; during the run when the actor fails or returns an index outside
/// the action set.
pub fn evaluate_with<A: EpisodeActor + ?Sized>(
    actor: &mut A,
    scenes: &SceneSet,
    setting: EvalSetting,
    specs: &[EpisodeSpec],
    env_config: &EnvConfig,
    options: &EvalOptions,
) -> Result<SettingResult, EvalError> {
    env_config.check()?;
    if options.batch == 0 {
        return Err(EvalError::ZeroBatch);
    }
    if specs.is_empty() {
        return Err(EvalError::NoEpisodes);
    }
    if setting.scenes != scenes.scenes() {
        return Err(EvalError::SettingMismatch {
            setting,
            scenes: scenes.scenes(),
        });
    }
    let action_set = Action::action_set(env_config.with_stop);
    if actor.num_actions() != action_set.len() {
        return Err(EvalError::ActionCount {
            actor: actor.num_actions(),
            with_stop: env_config.with_stop,
            expected: action_set.len(),
        });
    }
    let worlds = specs
        .iter()
        .map(|spec| {
            scenes
                .world(spec.scene_index)
                .cloned()
                .ok_or(EvalError::UnknownScene {
                    room: scenes.room(),
                    scenes: scenes.scenes(),
                    scene_index: spec.scene_index,
                })
        })
        .collect::<Result<Vec<Arc<World>>, _>>()?;
    let episode_seed = |episode: usize| {
        splitmix64(
            splitmix64(splitmix64(options.action_seed) ^ (scenes.room() as u64 + 1))
                ^ setting.seed_code(),
        ) ^ splitmix64(episode as u64)
    };
    let start = |episode: usize| -> Result<(Env, ChaCha8Rng), EvalError> {
        let spec = &specs[episode];
        let seed = episode_seed(episode);
        let mut env = Env::new(env_config, splitmix64(seed ^ NOISE_STREAM));
        env.reset_at(
            Arc::clone(&worlds[episode]),
            spec.target,
            spec.cell,
            spec.heading,
        )?;
        Ok((env, ChaCha8Rng::seed_from_u64(seed)))
    };

    // Running episodes: parallel vectors, one entry per occupied slot.
    let width = options.batch.min(specs.len());
    let mut envs = Vec::with_capacity(width);
    let mut rngs = Vec::with_capacity(width);
    let mut episode_of = Vec::with_capacity(width);
    let mut next_episode = 0;
    while envs.len() < width {
        let (env, rng) = start(next_episode)?;
        envs.push(env);
        rngs.push(rng);
        episode_of.push(next_episode);
        next_episode += 1;
    }
    let mut records: Vec<Option<EpisodeRecord>> = vec![None; specs.len()];
    let mut actions = vec![0usize; width];
    while !envs.is_empty() {
        let running = envs.len();
        actor.choose_actions(&envs, &mut rngs, &mut actions[..running])?;
        // Backwards, so swap_remove only moves slots already stepped this round.
        for slot in (0..running).rev() {
            let action = *action_set
                .get(actions[slot])
                .ok_or(EvalError::ActionOutOfRange {
                    action: actions[slot],
                    num_actions: action_set.len(),
                })?;
            let outcome = envs[slot].step(action);
            if !outcome.done {
                continue;
            }
            records[episode_of[slot]] = outcome.episode;
            if next_episode < specs.len() {
                let (env, rng) = start(next_episode)?;
                envs[slot] = env;
                rngs[slot] = rng;
                episode_of[slot] = next_episode;
                next_episode += 1;
            } else {
                envs.swap_remove(slot);
                rngs.swap_remove(slot);
                episode_of.swap_remove(slot);
            }
        }
    }
    let records = records
        .into_iter()
        .enumerate()
        .map(|(episode, record)| record.ok_or(EvalError::EpisodeUnfinished { episode }))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(SettingResult::from_records(setting, records))
}
