//! `learner render-episode`: one episode of a trained run (or of the random policy)
//! traced and drawn top-down: the path with headings, the target ringed, start and
//! end marked, the outcome in the title (like the paper's appendix D).

use crate::eval::command::load_run;
use crate::reporting::episode_picture::{render_episode_png, trace_episode};
use anyhow::{Context, Result, bail};
use clap::Args;
use learning::model::Policy;
use rand::SeedableRng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;
use runtime::setup;
use sim::scene_library::{SceneLibrary, SceneSource};
use sim::world::{World, WorldConfig, WorldVersion};
use sim::{Cell, Class, RoomType};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct RenderEpisodeArgs {
    /// Trained run to take the policy from (its checkpoint selected by `learner eval`,
    /// else its newest); without it the random policy acts.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Room type (only without --run-dir; a run has its own).
    #[arg(long, default_value = "kitchen")]
    pub room: RoomType,
    /// With the Stop action (only without --run-dir).
    #[arg(long)]
    pub stop: bool,
    /// Scene index: 1-30 in the built-in scenes (26-30 are the unseen test scenes),
    /// a scene file's `index` in a scene directory.
    #[arg(long, default_value_t = 26)]
    pub scene: u32,
    /// Target category (CamelCase); default: the first of the room's novel categories
    /// present in the scene.
    #[arg(long)]
    pub target: Option<String>,
    /// Start pose `x,y,heading`; default: drawn from the target's start states.
    #[arg(long)]
    pub start: Option<String>,
    /// Seed of the start draw and the action sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// World definition of a random-policy episode (a run's own world otherwise).
    #[arg(long, default_value = "v2")]
    pub world: WorldVersion,
    /// Take the scene from this scene directory (scenes.json manifest and scene
    /// files) instead of the run's own scenes or the built-in ones.
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn render_episode(args: &RenderEpisodeArgs) -> Result<()> {
    let (policy, params, room, with_stop, scenes, world) = match &args.run_dir {
        Some(dir) => {
            // The checkpoint `learner eval` selected, else the newest.
            let checkpoint = crate::eval::command::selected_checkpoint(dir);
            let run = load_run(dir, checkpoint.as_deref())?;
            let config = run.config;
            (
                run.policy,
                run.params,
                config.room,
                config.with_stop,
                setup::scene_source(&config)?,
                config.world,
            )
        }
        None => {
            let seed = sim::generator::DEFAULT_WORLD_SEED;
            let world = WorldConfig::of_version(args.world, seed);
            let actions = setup::env_config(args.stop, &world).num_actions();
            (
                Policy::random(actions),
                Vec::new(),
                args.room,
                args.stop,
                SceneSource::Generated {
                    world_seed: seed,
                    layout: world.layout,
                },
                world,
            )
        }
    };
    let env_config = setup::env_config(with_stop, &world);
    let scenes = match &args.scenes {
        Some(dir) => SceneSource::Files(Arc::new(SceneLibrary::load(dir, &env_config.world)?)),
        None => scenes,
    };
    let scene = scenes.scene(room, args.scene).with_context(|| {
        format!(
            "{} has no {room} scene {}",
            scenes
                .manifest_path()
                .map_or("the built-in scene set (1-30)".to_string(), |path| path
                    .display()
                    .to_string()),
            args.scene
        )
    })?;
    let world = Arc::new(World::compile(&scene, &env_config.world)?);
    let target = match &args.target {
        Some(name) => Class::from_name(name).with_context(|| {
            format!("unknown category '{name}' (CamelCase, e.g. CoffeeMachine)")
        })?,
        // The first novel category that is a target here (present, with a start at
        // least the world's minimum distance away), else the first known one.
        None => *env_config
            .world
            .layout
            .test_categories(room)
            .iter()
            .chain(env_config.world.layout.train_categories(room))
            .find(|c| !world.start_states(**c).is_empty())
            .context("no target category of this room type has a start state in this scene")?,
    };
    if !world.categories_present().contains(&target) {
        bail!("{target} is not present in {room} scene {}", args.scene);
    }
    let (cell, heading) = match &args.start {
        Some(text) => parse_pose(text)?,
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
            let state = *world
                .start_states(target)
                .choose(&mut rng)
                .with_context(|| {
                    format!(
                        "{target} has no start state in {room} scene {}: every pose sees it or is \
                         closer than the world's minimum of {} actions (give --start)",
                        args.scene,
                        world.config().min_start_actions.of(room)
                    )
                })?;
            let pose = world.pose(state as usize);
            (pose.cell, pose.heading)
        }
    };
    let trace = trace_episode(
        &policy,
        &params,
        Arc::clone(&world),
        &env_config,
        target,
        cell,
        heading,
        args.seed,
    )?;
    render_episode_png(&trace, &world, &args.out)?;
    println!("{}", trace.title());
    println!("wrote {}", args.out.display());
    Ok(())
}

fn parse_pose(text: &str) -> Result<(Cell, u8)> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, h] = parts.as_slice() else {
        bail!("expected --start x,y,heading, got '{text}'");
    };
    let heading: u8 = h
        .parse()
        .with_context(|| format!("bad heading in '{text}'"))?;
    if heading >= 8 {
        bail!("heading must be 0-7, got {heading}");
    }
    Ok((
        Cell::new(
            x.parse().with_context(|| format!("bad x in '{text}'"))?,
            y.parse().with_context(|| format!("bad y in '{text}'"))?,
        ),
        heading,
    ))
}
