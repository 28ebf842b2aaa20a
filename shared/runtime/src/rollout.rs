//! Collecting trajectories: E environments stepped in lockstep, one batched policy
//! forward pass per step, T steps per trajectory, written time-major into reusable
//! buffers. This is the actor's half of training; the serial trainer runs it in the
//! learner's process.
//!
//! After [`RolloutCollector::collect`], slot `t < T` of every buffer holds step `t`
//! (the observation the action was chosen from, the action, its reward, whether the
//! episode ended with it) and observation slot `T` is the bootstrap observation. An
//! environment whose episode ended at step `t` is reset at once, so slot `t + 1`
//! holds the next episode's first observation; the loss cuts the return at `done`.

use crate::timing::Stopwatch;
use learning::model::{
    ActingWeights, ModelInputs, ModelOutputs, Policy, RolloutActivations, Workspace,
};
use learning::sampling::sample_action;
use learning::trajectory::TrajectoryBatch;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::action::Action;
use sim::env::{Env, EnvConfig, EnvError, ObservationLayout, TaskSampler};
use sim::metrics::EpisodeRecord;

/// Where a rollout is written, time-major: the serial trainer's [`TrajectoryBatch`],
/// or the regions of a loaned shared-memory sample (written in place, no copy).
pub trait RolloutSink {
    /// T.
    fn steps(&self) -> usize;
    /// E.
    fn envs(&self) -> usize;
    /// Visual `[E][V]` and scores `[E][C]` of observation slot `t` (`t <= T`).
    fn observation_mut(&mut self, t: usize) -> (&mut [f32], &mut [f32]);
    /// The same, read-only (the policy's input).
    fn observation(&self, t: usize) -> (&[f32], &[f32]);
    /// Target of observation `slot = t * E + e`.
    fn set_target(&mut self, slot: usize, target: u32);
    /// Action, reward, done and behaviour log-probability of step `slot = t * E + e`.
    fn set_step(&mut self, slot: usize, action: u32, reward: f32, done: bool, log_prob: f32);
}

impl RolloutSink for TrajectoryBatch {
    fn steps(&self) -> usize {
        self.steps
    }
    fn envs(&self) -> usize {
        self.envs
    }
    fn observation_mut(&mut self, t: usize) -> (&mut [f32], &mut [f32]) {
        let (v, c) = (self.visual.len(), self.scores.len());
        let rows = (self.steps + 1) * self.envs;
        let (v, c) = (v / rows * self.envs, c / rows * self.envs);
        (
            &mut self.visual[t * v..(t + 1) * v],
            &mut self.scores[t * c..(t + 1) * c],
        )
    }
    fn observation(&self, t: usize) -> (&[f32], &[f32]) {
        let rows = (self.steps + 1) * self.envs;
        let (v, c) = (
            self.visual.len() / rows * self.envs,
            self.scores.len() / rows * self.envs,
        );
        (
            &self.visual[t * v..(t + 1) * v],
            &self.scores[t * c..(t + 1) * c],
        )
    }
    fn set_target(&mut self, slot: usize, target: u32) {
        self.targets[slot] = target;
    }
    fn set_step(&mut self, slot: usize, action: u32, reward: f32, done: bool, log_prob: f32) {
        self.actions[slot] = action;
        self.rewards[slot] = reward;
        self.dones[slot] = done;
        self.behaviour_log_probs[slot] = log_prob;
    }
}

/// A start-distance curriculum for training: episodes start closer to the target
/// early in a run and at the world's minimum start distance from `frames` learner
/// frames on. With minimum m, the minimum in force at learner frame f < `frames` is
/// `1 + floor((m - 1) f / frames)`: m - 1 equal stages from 1 up. Each episode then
/// starts uniformly among the states at least that far away. `frames` 0: off, every
/// episode starts at the world's minimum. Evaluation never uses it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StartCurriculum {
    pub frames: u64,
}

impl StartCurriculum {
    /// The minimum start distance in force at `learner_frames`, for a world whose own
    /// minimum is `world_minimum`.
    pub fn minimum(&self, world_minimum: u32, learner_frames: u64) -> u32 {
        if learner_frames >= self.frames || world_minimum <= 1 {
            return world_minimum;
        }
        let stages = u128::from(world_minimum - 1);
        let reached = stages * u128::from(learner_frames) / u128::from(self.frames);
        1 + reached as u32
    }
}

/// E environments, the task sampler that feeds them, and the scratch the policy needs.
#[derive(Debug)]
pub struct RolloutCollector {
    envs: Vec<Env>,
    sampler: TaskSampler,
    curriculum: StartCurriculum,
    /// The learner frames the curriculum's minimum is taken at.
    learner_frames: u64,
    layout: ObservationLayout,
    actions: &'static [Action],
    rng: ChaCha8Rng,
    workspace: Workspace<f32>,
    /// Rollouts collected so far: the weights generation of the next one (its weights
    /// are borrowed for the whole rollout, so its steps share the GCN's node terms).
    rollouts: u64,
    /// `[E][|A|]`
    logits: Vec<f32>,
    /// `[E]`
    values: Vec<f32>,
    /// `[E]`: targets of the current observation slot (the policy's input).
    targets: Vec<u32>,
}

impl RolloutCollector {
    /// `envs` environments over `sampler`'s scenes, seeded from `seed`, each already
    /// reset into its first episode.
    pub fn new(
        env_config: &EnvConfig,
        sampler: TaskSampler,
        envs: usize,
        seed: u64,
    ) -> Result<RolloutCollector, EnvError> {
        env_config.check()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sampler = sampler;
        let mut list = Vec::with_capacity(envs);
        for _ in 0..envs {
            let mut env = Env::new(env_config, rng.random());
            let (world, target) = sampler.draw(&mut rng);
            env.reset(world, target, &mut rng)?;
            list.push(env);
        }
        let actions = Action::action_set(env_config.with_stop);
        Ok(RolloutCollector {
            envs: list,
            sampler,
            curriculum: StartCurriculum::default(),
            learner_frames: 0,
            layout: ObservationLayout::new(env_config),
            actions,
            rng,
            workspace: Workspace::new(),
            rollouts: 0,
            logits: vec![0.0; envs * actions.len()],
            values: vec![0.0; envs],
            targets: vec![0; envs],
        })
    }

    pub fn layout(&self) -> &ObservationLayout {
        &self.layout
    }

    /// Episodes that start from now on follow `curriculum` (off by default).
    pub fn set_curriculum(&mut self, curriculum: StartCurriculum) {
        self.curriculum = curriculum;
    }

    /// Where training stands, for the curriculum: the learner's frame count.
    pub fn set_learner_frames(&mut self, frames: u64) {
        self.learner_frames = frames;
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn num_actions(&self) -> usize {
        self.actions.len()
    }

    /// A batch sized for `steps` steps of these environments.
    pub fn batch(&self, steps: usize) -> TrajectoryBatch {
        let e = self.envs.len();
        let (rows, observed) = (steps * e, (steps + 1) * e);
        TrajectoryBatch {
            steps,
            envs: e,
            visual: vec![0.0; observed * self.layout.visual_len],
            scores: vec![0.0; observed * self.layout.scores_len],
            targets: vec![0; observed],
            actions: vec![0; rows],
            rewards: vec![0.0; rows],
            dones: vec![false; rows],
            behaviour_log_probs: vec![0.0; rows],
            policy_versions: vec![0; e],
        }
    }

    /// Runs `out.steps()` lockstep steps with `policy(params)`, writing them into `out`
    /// and every finished episode into `finished`. Does not allocate once warm. Its
    /// time goes to `watch`'s parts `inference` (the batched forward pass) and
    /// `stepping` (environments, observations, sampling); it returns in `stepping`.
    pub fn collect<S: RolloutSink + ?Sized>(
        &mut self,
        policy: &Policy<f32>,
        params: &[f32],
        out: &mut S,
        finished: &mut Vec<EpisodeRecord>,
        watch: &mut Stopwatch,
    ) -> Result<(), CollectError> {
        self.collect_inner(policy, params, out, finished, watch, None)
    }

    /// [`RolloutCollector::collect`], also gathering every step's forward activations
    /// into `activations`, tagged as computed with `acting` (the weights `params` are,
    /// as their owner names them), for an update that reuses them
    /// (`learning::update::Learner::update_reusing`; the serial trainer).
    #[allow(clippy::too_many_arguments)]
    pub fn collect_keeping<S: RolloutSink + ?Sized>(
        &mut self,
        policy: &Policy<f32>,
        params: &[f32],
        out: &mut S,
        finished: &mut Vec<EpisodeRecord>,
        watch: &mut Stopwatch,
        (activations, acting): (&mut RolloutActivations<f32>, ActingWeights),
    ) -> Result<(), CollectError> {
        activations.begin(acting, out.steps(), self.envs.len());
        let result = self.collect_inner(policy, params, out, finished, watch, Some(activations));
        if result.is_err() {
            activations.clear();
        }
        result
    }

    fn collect_inner<S: RolloutSink + ?Sized>(
        &mut self,
        policy: &Policy<f32>,
        params: &[f32],
        out: &mut S,
        finished: &mut Vec<EpisodeRecord>,
        watch: &mut Stopwatch,
        mut activations: Option<&mut RolloutActivations<f32>>,
    ) -> Result<(), CollectError> {
        let (e, a) = (self.envs.len(), self.actions.len());
        let (v, c) = (self.layout.visual_len, self.layout.scores_len);
        if out.envs() != e
            || out.observation(0).0.len() != e * v
            || out.observation(0).1.len() != e * c
        {
            return Err(CollectError::Shape(format!(
                "sink of {} environments x {} steps does not match {e} environments with \
                 {v} visual and {c} score values",
                out.envs(),
                out.steps()
            )));
        }
        // `params` cannot change while borrowed here: one generation per rollout.
        self.workspace.set_weights_generation(Some(self.rollouts));
        self.rollouts += 1;
        for t in 0..out.steps() {
            watch.switch("stepping");
            self.write_observations(out, t);
            {
                watch.switch("inference");
                let (visual, scores) = out.observation(t);
                policy.forward(
                    params,
                    &mut self.workspace,
                    ModelInputs {
                        batch: e,
                        visual,
                        scores,
                        targets: &self.targets,
                    },
                    ModelOutputs {
                        logits: &mut self.logits,
                        values: &mut self.values,
                    },
                )?;
                if let Some(activations) = activations.as_deref_mut() {
                    match policy {
                        Policy::Network(model) => activations.store_step(
                            model,
                            &self.workspace,
                            &self.logits,
                            &self.values,
                        ),
                        Policy::Random { .. } => activations.clear(),
                    }
                }
            }
            watch.switch("stepping");
            for (env_index, env) in self.envs.iter_mut().enumerate() {
                let logits = &self.logits[env_index * a..(env_index + 1) * a];
                let (action, log_prob) = sample_action(logits, &mut self.rng);
                let outcome = env.step(self.actions[action]);
                out.set_step(
                    t * e + env_index,
                    action as u32,
                    outcome.reward,
                    outcome.done,
                    log_prob,
                );
                if outcome.done {
                    if let Some(record) = outcome.episode {
                        finished.push(record);
                    }
                    let (world, target) = self.sampler.draw(&mut self.rng);
                    let world_minimum = world.config().min_start_actions.of(world.room());
                    let minimum = self.curriculum.minimum(world_minimum, self.learner_frames);
                    env.reset_with_minimum(world, target, minimum, &mut self.rng)?;
                }
            }
        }
        let steps = out.steps();
        self.write_observations(out, steps);
        Ok(())
    }

    fn write_observations<S: RolloutSink + ?Sized>(&mut self, out: &mut S, t: usize) {
        let (v, c, e) = (
            self.layout.visual_len,
            self.layout.scores_len,
            self.envs.len(),
        );
        let (visual, scores) = out.observation_mut(t);
        for (env_index, env) in self.envs.iter().enumerate() {
            env.write_observation(
                &mut visual[env_index * v..(env_index + 1) * v],
                &mut scores[env_index * c..(env_index + 1) * c],
            );
            self.targets[env_index] = env.target().index() as u32;
        }
        for env_index in 0..e {
            out.set_target(t * e + env_index, self.targets[env_index]);
        }
    }
}

/// Why collecting a rollout failed.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// The policy rejected its inputs (wrong parameter count, dimensions).
    #[error("policy forward pass failed: {0}")]
    Model(#[from] learning::model::ModelError),
    /// An environment could not be reset.
    #[error("environment reset failed: {0}")]
    Env(#[from] EnvError),
    /// Buffers and collector disagree on their shape.
    #[error("rollout buffers do not match the collector: {0}")]
    Shape(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curriculum_raises_the_minimum_in_equal_stages_to_the_worlds() {
        let curriculum = StartCurriculum { frames: 4_000 };
        let minima: Vec<u32> = [0, 999, 1_000, 2_500, 3_999, 4_000, 10_000]
            .iter()
            .map(|&f| curriculum.minimum(5, f))
            .collect();
        assert_eq!(minima, [1, 1, 2, 3, 4, 5, 5]);
        assert_eq!(StartCurriculum::default().minimum(5, 0), 5, "off");
        assert_eq!(curriculum.minimum(1, 0), 1);
        assert_eq!(
            StartCurriculum { frames: u64::MAX }.minimum(200, u64::MAX - 1),
            199
        );
    }
}
