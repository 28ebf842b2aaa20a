//! One environment's episodes, as both the single and the vector environment run
//! them: the episode draw (scene uniformly, then a target among the split's
//! categories there, then a start pose, as training draws them), its seeding, the
//! step's Gymnasium outcome and the observation written into caller-owned slices.
//! Nothing here knows Python; nothing on the step path allocates.
//!
//! Seeding: `reset(Some(seed))` reseeds the episode stream (ChaCha8 from `seed`) and
//! the detector noise (SplitMix64 of `seed` with [`NOISE_TAG`]); `reset(None)` draws
//! the next episode from the streams as they are. So the same seed gives the same
//! episodes, and an autoreset in the vector environment is the single environment's
//! `reset()` without a seed.

use crate::spec::Spec;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::action::Action;
use sim::catalog::Class;
use sim::env::{Env, EnvError, StepOutcome, TaskSampler};
use sim::metrics::EpisodeRecord;
use sim::scene::Cell;
use sim::seeds::splitmix64;
use sim::world::World;
use std::sync::Arc;

/// Mixed into a reset seed to seed the detector noise apart from the episode draw.
pub const NOISE_TAG: u64 = 0x7079_6e61_765f_6e73;

/// What a step did, in Gymnasium's terms.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Transition {
    pub reward: f64,
    /// Success, or Stop (which ends the episode whether or not it succeeds).
    pub terminated: bool,
    /// The step limit ended the episode.
    pub truncated: bool,
    pub success: bool,
    /// The finished episode's SPL, on the step that ends it.
    pub spl: Option<f64>,
}

/// The step's reward as the decimal it stands for (`-0.01`, not `f64::from(-0.01f32)`
/// = -0.009999999776...): Python's rewards are floats, and Gymnasium users compare
/// and sum them as such.
fn decimal_reward(reward: f32) -> f64 {
    if reward == sim::env::STEP_REWARD {
        -0.01
    } else if reward == sim::env::SUCCESS_REWARD {
        10.0
    } else {
        f64::from(reward)
    }
}

/// The episode facts a Gymnasium info dict carries at every step.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct EpisodeInfo {
    pub scene_index: u32,
    pub target: Class,
    /// L: the fewest actions from the start to success.
    pub shortest: u32,
    /// Actions taken so far.
    pub steps: u32,
}

impl Default for EpisodeInfo {
    fn default() -> EpisodeInfo {
        EpisodeInfo {
            scene_index: 0,
            target: Class(0),
            shortest: 0,
            steps: 0,
        }
    }
}

/// Why a step was refused.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum StepRefused {
    /// No reset yet.
    NeverReset,
    /// The episode terminated or was truncated.
    EpisodeOver,
}

/// An environment with its own episode stream.
pub struct Episodes {
    sampler: TaskSampler,
    env: Env,
    rng: ChaCha8Rng,
    /// Reset at least once.
    started: bool,
    /// `[4C]`: the env's detector readings before they are split into scores and geometry.
    readings: Vec<f32>,
    /// The states visited this episode (for the picture).
    path: Vec<(Cell, u8)>,
}

impl Episodes {
    /// An environment of `spec` whose streams are seeded from `seed` (the first reset
    /// may reseed them).
    pub fn new(spec: &Spec, sampler: TaskSampler, seed: u64) -> Episodes {
        Episodes {
            sampler,
            env: Env::new(&spec.env, splitmix64(seed ^ NOISE_TAG)),
            rng: ChaCha8Rng::seed_from_u64(seed),
            started: false,
            readings: vec![0.0; spec.layout.scores_len],
            // Room for every state of the longest episode: pushing never allocates.
            path: Vec::with_capacity(spec.env.step_limit_for(spec.room) as usize + 1),
        }
    }

    /// Starts the next episode: reseeded from `seed` when given.
    pub fn reset(&mut self, spec: &Spec, seed: Option<u64>) -> Result<(), EnvError> {
        if let Some(seed) = seed {
            self.env = Env::new(&spec.env, splitmix64(seed ^ NOISE_TAG));
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        let (world, target) = self.sampler.draw(&mut self.rng);
        self.env.reset(world, target, &mut self.rng)?;
        self.begin();
        Ok(())
    }

    /// Starts an episode in `world` for `target` at a given pose (or a start pose
    /// drawn from the episode stream), reseeding first when `seed` is given.
    pub fn reset_to(
        &mut self,
        spec: &Spec,
        seed: Option<u64>,
        world: Arc<World>,
        target: Class,
        pose: Option<(Cell, u8)>,
    ) -> Result<(), EnvError> {
        if let Some(seed) = seed {
            self.env = Env::new(&spec.env, splitmix64(seed ^ NOISE_TAG));
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        match pose {
            Some((cell, heading)) => self.env.reset_at(world, target, cell, heading)?,
            None => self.env.reset(world, target, &mut self.rng)?,
        }
        self.begin();
        Ok(())
    }

    fn begin(&mut self) {
        self.started = true;
        self.path.clear();
        if let Some(pose) = self.env.pose() {
            self.path.push((pose.cell, pose.heading));
        }
    }

    /// Takes `action` (an index already checked against the action set).
    pub fn step(&mut self, action: Action) -> Result<Transition, StepRefused> {
        if !self.started {
            return Err(StepRefused::NeverReset);
        }
        if self.env.is_done() {
            return Err(StepRefused::EpisodeOver);
        }
        let with_stop = self.env.config().with_stop;
        let StepOutcome {
            reward,
            done,
            success,
            episode,
        } = self.env.step(action);
        if let Some(pose) = self.env.pose()
            && self.path.len() < self.path.capacity()
        {
            self.path.push((pose.cell, pose.heading));
        }
        let terminated = success || (with_stop && action == Action::Stop);
        Ok(Transition {
            reward: decimal_reward(reward),
            terminated,
            truncated: done && !terminated,
            success,
            spl: episode.as_ref().map(EpisodeRecord::spl_term),
        })
    }

    /// The current episode's facts.
    pub fn info(&self) -> EpisodeInfo {
        EpisodeInfo {
            scene_index: self.env.world().map_or(0, |w| w.scene().index),
            target: self.env.target(),
            shortest: self.env.shortest_path_len(),
            steps: self.env.steps(),
        }
    }

    /// Writes the observation: `visual` `[history * frame_len]`, `scores` `[C]`,
    /// `geometry` `[3C]` (bearing sines, cosines, distances), `target_vector` `[D]`;
    /// returns the target's category index.
    pub fn write_observation(
        &mut self,
        spec: &Spec,
        visual: &mut [f32],
        scores: &mut [f32],
        geometry: &mut [f32],
        target_vector: &mut [f32],
    ) -> u32 {
        self.env.write_observation(visual, &mut self.readings);
        let (noisy, rays) = self.readings.split_at(scores.len());
        scores.copy_from_slice(noisy);
        geometry.copy_from_slice(rays);
        let target = self.env.target();
        target_vector.copy_from_slice(spec.target_vector(target));
        target.index() as u32
    }

    pub fn env(&self) -> &Env {
        &self.env
    }

    pub fn sampler(&self) -> &TaskSampler {
        &self.sampler
    }

    /// The states visited in this episode, its start first.
    pub fn path(&self) -> &[(Cell, u8)] {
        &self.path
    }

    pub fn is_running(&self) -> bool {
        self.started && !self.env.is_done()
    }

    pub fn started(&self) -> bool {
        self.started
    }
}
