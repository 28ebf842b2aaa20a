//! Episode pictures *(paper, appendix D: qualitative results)*: run one episode of
//! a policy from a chosen pose and draw it top-down: the path with a heading tick
//! per state, the target's instances ringed, start and end marked, the agent's
//! final field of view, and a title with the target, the outcome and the actions
//! taken against the shortest path.
//!
//! [`trace_episode`] runs the episode exactly as training and evaluation do: the
//! policy's batched forward pass at batch 1 and actions sampled from its softmax with
//! [`learning::sampling::sample_action`], so a picture shows what the agent really does,
//! not its greedy caricature. [`render_episode_png`] draws a trace with
//! [`sim::render::render_scene_png`].

use learning::model::{ModelError, ModelInputs, ModelOutputs, Policy, Workspace};
use learning::sampling::sample_action;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::action::Action;
use sim::catalog::Class;
use sim::env::{Env, EnvConfig, EnvError, ObservationLayout};
use sim::metrics::EpisodeRecord;
use sim::render::{RenderError, ScenePicture, render_scene_png};
use sim::world::World;
use sim::{Cell, RoomType};
use std::path::Path;
use std::sync::Arc;

/// Pixels per cell of an episode picture: small objects' codes stay legible and a
/// 200-step living-room path still fits a screen.
pub const EPISODE_CELL_PX: u32 = 36;

/// One episode, state by state.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeTrace {
    pub room: RoomType,
    /// Index of the scene the episode ran in.
    pub scene_index: u32,
    pub target: Class,
    /// The episode had a Stop action.
    pub with_stop: bool,
    /// `[P + 1]`: every (cell, heading) visited, the start first; one entry per action
    /// after it (a Stop or a blocked move repeats the state).
    pub states: Vec<(Cell, u8)>,
    /// `[P]`: the actions taken; `actions[i]` leads from `states[i]` to `states[i + 1]`.
    pub actions: Vec<Action>,
    /// The finished episode as training and evaluation count it (P, L, success).
    pub record: EpisodeRecord,
}

impl EpisodeTrace {
    /// The picture's title: scene, target, outcome, actions taken vs shortest path.
    pub fn title(&self) -> String {
        let record = &self.record;
        let plural = |n: u32| if n == 1 { "" } else { "s" };
        let outcome = if record.success {
            format!(
                "success in {} action{} (shortest {}, SPL {:.2})",
                record.actions,
                plural(record.actions),
                record.shortest,
                record.spl_term()
            )
        } else if self.with_stop && self.actions.last() == Some(&Action::Stop) {
            format!(
                "failure: stopped after {} action{} with {} not in view (shortest {})",
                record.actions,
                plural(record.actions),
                self.target,
                record.shortest
            )
        } else {
            format!(
                "failure: step limit after {} actions (shortest {})",
                record.actions, record.shortest
            )
        };
        format!(
            "{} {}: find {}, {outcome}",
            crate::reporting::plots::room_title(self.room),
            self.scene_index,
            self.target
        )
    }
}

/// Why an episode could not be traced or drawn.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The episode could not start (target absent, pose outside the region, world
    /// compiled with another config, bad env config).
    #[error("cannot start the episode: {0}")]
    Env(#[from] EnvError),
    /// The policy rejected its inputs (parameter count, dimensions).
    #[error("policy forward pass failed: {0}")]
    Model(#[from] ModelError),
    /// The policy's action head does not match the env's action set.
    #[error(
        "the policy has {policy} actions but the env has {env} ({})",
        if *.env == 5 { "with stop" } else { "without stop" }
    )]
    ActionCount { policy: usize, env: usize },
    /// The trace is from another scene than the world it is drawn on.
    #[error(
        "the trace ran in {trace_room} {trace_scene}, but the world is {world_room} {world_scene}"
    )]
    WorldMismatch {
        trace_room: RoomType,
        trace_scene: u32,
        world_room: RoomType,
        world_scene: u32,
    },
    /// The trace has no states, or a state off the world's grid.
    #[error("bad episode trace: {0}")]
    BadTrace(String),
    /// Drawing or writing the picture failed.
    #[error(transparent)]
    Render(#[from] RenderError),
}

/// Runs one episode of `policy(params)` in `world` for `target`, starting at `(cell,
/// heading)`. `action_seed` seeds action sampling and the detector noise, so a trace
/// is reproducible. Ends when the episode does (success, Stop, or the step limit).
#[allow(clippy::too_many_arguments)]
pub fn trace_episode(
    policy: &Policy<f32>,
    params: &[f32],
    world: Arc<World>,
    env_config: &EnvConfig,
    target: Class,
    cell: Cell,
    heading: u8,
    action_seed: u64,
) -> Result<EpisodeTrace, EpisodeError> {
    let actions = Action::action_set(env_config.with_stop);
    if policy.num_actions() != actions.len() {
        return Err(EpisodeError::ActionCount {
            policy: policy.num_actions(),
            env: actions.len(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(action_seed);
    let mut env = Env::new(env_config, rng.random());
    let (room, scene_index) = (world.room(), world.scene().index);
    env.reset_at(Arc::clone(&world), target, cell, heading)?;

    let layout = ObservationLayout::new(env_config);
    // Batch-1 buffers: [1, V], [1, C], [1], [1, |A|], [1].
    let mut visual = vec![0.0f32; layout.visual_len];
    let mut scores = vec![0.0f32; layout.scores_len];
    let targets = [target.index() as u32];
    let mut logits = vec![0.0f32; actions.len()];
    let mut values = [0.0f32];
    let mut workspace = Workspace::new();

    let step_limit = env_config.step_limit_for(room) as usize;
    let mut states = Vec::with_capacity(step_limit + 1);
    let mut taken = Vec::with_capacity(step_limit);
    states.push((cell, heading));
    let record = loop {
        env.write_observation(&mut visual, &mut scores);
        policy.forward(
            params,
            &mut workspace,
            ModelInputs {
                batch: 1,
                visual: &visual,
                scores: &scores,
                targets: &targets,
            },
            ModelOutputs {
                logits: &mut logits,
                values: &mut values,
            },
        )?;
        let (index, _log_prob) = sample_action(&logits, &mut rng);
        let action = actions[index];
        let outcome = env.step(action);
        taken.push(action);
        let pose = world.pose(env.state());
        states.push((pose.cell, pose.heading));
        if outcome.done {
            // `Env::step` attaches the record exactly on the step that ends a running
            // episode, and this episode was running.
            break outcome.episode.ok_or_else(|| {
                EpisodeError::BadTrace("the env ended the episode without a record".into())
            })?;
        }
    };
    Ok(EpisodeTrace {
        room,
        scene_index,
        target,
        with_stop: env_config.with_stop,
        states,
        actions: taken,
        record,
    })
}

/// The scene picture of `trace` on `world`: path, target ringed, agent and field of
/// view at the final state, [`EpisodeTrace::title`] as title.
pub fn episode_picture<'a>(
    trace: &EpisodeTrace,
    world: &'a World,
) -> Result<ScenePicture<'a>, EpisodeError> {
    let scene = world.scene();
    if trace.room != world.room() || trace.scene_index != scene.index {
        return Err(EpisodeError::WorldMismatch {
            trace_room: trace.room,
            trace_scene: trace.scene_index,
            world_room: world.room(),
            world_scene: scene.index,
        });
    }
    let &(end_cell, end_heading) = trace
        .states
        .last()
        .ok_or_else(|| EpisodeError::BadTrace("the trace has no states".into()))?;
    let config = world.config();
    Ok(ScenePicture::new(scene)
        .with_cell_px(EPISODE_CELL_PX)
        .with_path(trace.states.clone())
        .with_target(trace.target)
        .with_agent(end_cell, end_heading)
        .with_fov(config.fov_deg, config.visibility_m)
        .with_title(trace.title()))
}

/// Draws `trace` on `world` (see [`episode_picture`]) and writes the PNG `out`.
pub fn render_episode_png(
    trace: &EpisodeTrace,
    world: &World,
    out: &Path,
) -> Result<(), EpisodeError> {
    let picture = episode_picture(trace, world)?;
    render_scene_png(&picture, out)?;
    Ok(())
}
