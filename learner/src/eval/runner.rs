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
use super::episodes::{EpisodeSpec, EvalSetting, SceneSet, StartPose, episode_seeds};
use learning::model::{ModelInputs, ModelOutputs, Policy, Workspace};
use learning::sampling::sample_action;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::action::Action;
use sim::env::{Env, EnvConfig, ObservationLayout};
use sim::metrics::{self, EpisodeRecord};
use sim::world::World;
use std::sync::Arc;

/// Episodes stepped in lockstep unless configured: large enough that the batched
/// forward pass runs at GEMM speed, small enough that the tail of a list (when fewer
/// episodes remain than slots) stays short.
pub const DEFAULT_BATCH: usize = 32;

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
            action_seed: sim::protocol::DEFAULT_ACTION_SEED,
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
///
/// Saved with the episode records as columns (see [`stored`]); reports written as a
/// list of records, and reports written before the start poses were recorded, still
/// load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "stored::Setting", try_from = "stored::Setting")]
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
    /// One record per episode, in the order of the episode list.
    pub records: Vec<EpisodeRecord>,
    /// Each episode's start pose, `starts[i]` that of `records[i]`: every evaluation
    /// records them ([`evaluate_with`]); `None` in reports written before eval.json
    /// had them, and in results built from bare records ([`SettingResult::from_records`]).
    pub starts: Option<Vec<StartPose>>,
}

/// A setting result as eval.json stores it: the episode records as columns,
/// `success` a string of `0`/`1`, then one array per field, and the start poses as
/// `start_x` and `start_y` (the cell) and `start_heading` (a string of digits `0` to
/// `7`, one per episode). A report of 10,000 episodes takes ~0.18 MB without the
/// start poses (instead of ~1.5 MB as a list of objects), ~0.24 MB with them.
/// Reading accepts a list of records too, and columns without the start poses
/// (reports written before them); columns of unequal length, a start column without
/// the other two, or a character that is not a digit of its range are an error
/// naming the field.
mod stored {
    use super::super::episodes::{EvalSetting, StartPose};
    use serde::{Deserialize, Serialize};
    use sim::catalog::Class;
    use sim::metrics::EpisodeRecord;
    use sim::scene::Cell;

    #[derive(Serialize, Deserialize)]
    pub(super) struct Setting {
        setting: EvalSetting,
        episodes: usize,
        success_rate: f64,
        spl: f64,
        mean_length: f64,
        mean_shortest: f64,
        records: Records,
    }

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Records {
        Columns(Columns),
        Rows(Vec<EpisodeRecord>),
    }

    #[derive(Serialize, Deserialize)]
    struct Columns {
        success: String,
        actions: Vec<u32>,
        shortest: Vec<u32>,
        target: Vec<Class>,
        scene_index: Vec<u32>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        start_x: Option<Vec<u16>>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        start_y: Option<Vec<u16>>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        start_heading: Option<String>,
    }

    /// `text`'s characters as digits below `radix`; an error names `field`, the first
    /// character that is not one, and `what` it should be.
    fn digits(field: &str, text: &str, radix: u32, what: &str) -> Result<Vec<u8>, String> {
        text.chars()
            .enumerate()
            .map(|(i, c)| match c.to_digit(10) {
                Some(d) if d < radix => Ok(d as u8),
                _ => Err(format!("records.{field}[{i}] is '{c}', not {what}")),
            })
            .collect()
    }

    impl From<super::SettingResult> for Setting {
        fn from(result: super::SettingResult) -> Setting {
            let records = &result.records;
            let starts = result.starts.as_deref();
            let columns = Columns {
                success: records
                    .iter()
                    .map(|r| if r.success { '1' } else { '0' })
                    .collect(),
                actions: records.iter().map(|r| r.actions).collect(),
                shortest: records.iter().map(|r| r.shortest).collect(),
                target: records.iter().map(|r| r.target).collect(),
                scene_index: records.iter().map(|r| r.scene_index).collect(),
                start_x: starts.map(|s| s.iter().map(|p| p.cell.x).collect()),
                start_y: starts.map(|s| s.iter().map(|p| p.cell.y).collect()),
                start_heading: starts.map(|s| {
                    s.iter()
                        .map(|p| char::from_digit(u32::from(p.heading), 10).unwrap_or('?'))
                        .collect()
                }),
            };
            Setting {
                setting: result.setting,
                episodes: result.episodes,
                success_rate: result.success_rate,
                spl: result.spl,
                mean_length: result.mean_length,
                mean_shortest: result.mean_shortest,
                records: Records::Columns(columns),
            }
        }
    }

    impl TryFrom<Setting> for super::SettingResult {
        type Error = String;

        fn try_from(stored: Setting) -> Result<super::SettingResult, String> {
            let (records, starts) = match stored.records {
                Records::Rows(records) => (records, None),
                Records::Columns(columns) => from_columns(columns)?,
            };
            Ok(super::SettingResult {
                setting: stored.setting,
                episodes: stored.episodes,
                success_rate: stored.success_rate,
                spl: stored.spl,
                mean_length: stored.mean_length,
                mean_shortest: stored.mean_shortest,
                records,
                starts,
            })
        }
    }

    type Episodes = (Vec<EpisodeRecord>, Option<Vec<StartPose>>);

    fn from_columns(columns: Columns) -> Result<Episodes, String> {
        let n = columns.success.len();
        let mut lengths = vec![
            ("actions", columns.actions.len()),
            ("shortest", columns.shortest.len()),
            ("target", columns.target.len()),
            ("scene_index", columns.scene_index.len()),
        ];
        let starts = match (&columns.start_x, &columns.start_y, &columns.start_heading) {
            (None, None, None) => None,
            (Some(x), Some(y), Some(heading)) => {
                lengths.extend([
                    ("start_x", x.len()),
                    ("start_y", y.len()),
                    ("start_heading", heading.len()),
                ]);
                Some((x, y, heading))
            }
            (x, y, heading) => {
                let present = |name, there: bool| there.then_some(name);
                let given: Vec<&str> = [
                    present("start_x", x.is_some()),
                    present("start_y", y.is_some()),
                    present("start_heading", heading.is_some()),
                ]
                .into_iter()
                .flatten()
                .collect();
                return Err(format!(
                    "records has {} without the rest of start_x, start_y and start_heading",
                    given.join(" and ")
                ));
            }
        };
        for (name, len) in lengths {
            if len != n {
                return Err(format!(
                    "records.{name} has {len} entries, records.success has {n}"
                ));
            }
        }
        let successes = digits("success", &columns.success, 2, "0 or 1")?;
        let records = (0..n)
            .map(|i| EpisodeRecord {
                success: successes[i] == 1,
                actions: columns.actions[i],
                shortest: columns.shortest[i],
                target: columns.target[i],
                scene_index: columns.scene_index[i],
            })
            .collect();
        let starts = match starts {
            None => None,
            Some((x, y, heading)) => {
                let headings = digits("start_heading", heading, 8, "a heading from 0 to 7")?;
                Some(
                    (0..n)
                        .map(|i| StartPose {
                            cell: Cell::new(x[i], y[i]),
                            heading: headings[i],
                        })
                        .collect(),
                )
            }
        };
        Ok((records, starts))
    }
}

impl SettingResult {
    /// The metrics of `records` (all zero for an empty list), without start poses.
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
            starts: None,
        }
    }

    /// [`SettingResult::from_records`] with each episode's start pose, `starts[i]`
    /// that of `records[i]`.
    ///
    /// # Panics
    /// When `starts` and `records` are not equally long (a caller's bug: both come
    /// from one episode list).
    pub fn from_records_at(
        setting: EvalSetting,
        records: Vec<EpisodeRecord>,
        starts: Vec<StartPose>,
    ) -> SettingResult {
        assert_eq!(
            starts.len(),
            records.len(),
            "one start pose per episode record"
        );
        SettingResult {
            starts: Some(starts),
            ..SettingResult::from_records(setting, records)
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
    let start = |episode: usize| -> Result<(Env, ChaCha8Rng), EvalError> {
        let spec = &specs[episode];
        let (actions_seed, noise_seed) =
            episode_seeds(options.action_seed, scenes.room(), setting, episode);
        let mut env = Env::new(env_config, noise_seed);
        env.reset_at(
            Arc::clone(&worlds[episode]),
            spec.target,
            spec.cell,
            spec.heading,
        )?;
        Ok((env, ChaCha8Rng::seed_from_u64(actions_seed)))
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
    let starts = specs.iter().map(EpisodeSpec::start).collect();
    Ok(SettingResult::from_records_at(setting, records, starts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::episodes::SceneSplit;
    use sim::catalog::names;
    use sim::env::ObjectSplit;
    use sim::scene::Cell;

    fn result(starts: bool) -> SettingResult {
        let records = vec![
            EpisodeRecord {
                success: true,
                actions: 7,
                shortest: 5,
                target: names::Mug,
                scene_index: 26,
            },
            EpisodeRecord {
                success: false,
                actions: 100,
                shortest: 12,
                target: names::Apple,
                scene_index: 27,
            },
        ];
        let setting = EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel);
        if starts {
            let poses = vec![
                StartPose {
                    cell: Cell::new(3, 11),
                    heading: 0,
                },
                StartPose {
                    cell: Cell::new(14, 2),
                    heading: 7,
                },
            ];
            SettingResult::from_records_at(setting, records, poses)
        } else {
            SettingResult::from_records(setting, records)
        }
    }

    fn load(value: &serde_json::Value) -> Result<SettingResult, String> {
        serde_json::from_value(value.clone()).map_err(|e| e.to_string())
    }

    #[test]
    fn start_poses_are_saved_as_columns_and_reports_without_them_still_load() {
        let with = result(true);
        let text = serde_json::to_string(&with).unwrap();
        for column in [
            r#""success":"10""#,
            r#""start_x":[3,14],"start_y":[11,2],"start_heading":"07""#,
        ] {
            assert!(text.contains(column), "{column} not in {text}");
        }
        assert_eq!(serde_json::from_str::<SettingResult>(&text).unwrap(), with);

        // Written before the start poses (columns without them, or a list of
        // records): the same records, no start poses.
        let without = result(false);
        let old = serde_json::to_string(&without).unwrap();
        assert!(!old.contains("start_"), "{old}");
        let loaded: SettingResult = serde_json::from_str(&old).unwrap();
        assert_eq!(
            (loaded.records.clone(), loaded.starts.clone()),
            (with.records.clone(), None)
        );
        assert_eq!(loaded, without);
        let mut rows: serde_json::Value = serde_json::from_str(&text).unwrap();
        rows["records"] = serde_json::to_value(&with.records).unwrap();
        assert_eq!(load(&rows).unwrap(), without);
    }

    #[test]
    fn every_evaluated_episode_records_its_start_pose() {
        // The random policy on 3 episodes in each unseen kitchen: the records carry
        // their specs' start poses, in the episode list's order.
        let config = EnvConfig::default();
        let setting = EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel);
        let scenes = SceneSet::generate(
            sim::RoomType::Kitchen,
            setting.scenes,
            sim::generator::DEFAULT_WORLD_SEED,
            &config.world,
        )
        .unwrap();
        let specs = super::super::episodes::draw_episode_specs(
            &scenes,
            setting.objects,
            setting.starts,
            3,
            7,
        )
        .unwrap();
        let random = Policy::random(config.num_actions());
        let result = evaluate(
            &random,
            &[],
            &scenes,
            setting,
            &specs,
            &config,
            &EvalOptions::default(),
        )
        .unwrap();
        let starts: Vec<StartPose> = specs.iter().map(EpisodeSpec::start).collect();
        assert_eq!(result.starts.as_deref(), Some(&starts[..]));
        assert_eq!(result.records.len(), specs.len());
    }

    #[test]
    fn broken_start_columns_are_named() {
        let good: serde_json::Value = serde_json::to_value(result(true)).unwrap();
        let broken = |change: &dyn Fn(&mut serde_json::Value)| {
            let mut value = good.clone();
            change(&mut value["records"]);
            load(&value).unwrap_err()
        };
        for (change, problem) in [
            (
                &(|r: &mut serde_json::Value| r["start_heading"] = "0".into())
                    as &dyn Fn(&mut serde_json::Value),
                "records.start_heading has 1 entries, records.success has 2",
            ),
            (
                &|r: &mut serde_json::Value| r["start_x"] = serde_json::json!([3, 14, 1]),
                "records.start_x has 3 entries",
            ),
            (
                &|r: &mut serde_json::Value| r["start_heading"] = "08".into(),
                "records.start_heading[1] is '8', not a heading from 0 to 7",
            ),
            (
                &|r: &mut serde_json::Value| {
                    r.as_object_mut().unwrap().remove("start_y");
                },
                "records has start_x and start_heading without the rest",
            ),
            (
                &|r: &mut serde_json::Value| r["success"] = "1x".into(),
                "records.success[1] is 'x', not 0 or 1",
            ),
        ] {
            let error = broken(change);
            assert!(error.contains(problem), "{problem:?} not in {error:?}");
        }
    }
}
