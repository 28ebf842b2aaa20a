//! Simulator speed: `step` + `write_observation` with a random action stream on
//! generated kitchens and living rooms (target: >= 300,000 steps/s on one core,
//! observation included), `reset`, `World::compile` per scene, and `generate_scene`
//! per room type (a scene with its acceptance checks: a speed no test asserts, since
//! a test's verdict must not depend on the machine).
//!
//! Run: `cargo bench -p sim --bench step`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::action::Action;
use sim::catalog::RoomType;
use sim::env::{Env, EnvConfig};
use sim::generator::{DEFAULT_WORLD_SEED, generate_scene};
use sim::world::World;
use std::hint::black_box;
use std::sync::Arc;

/// Steps per measured iteration: long enough to cross several episode ends.
const STEPS_PER_ITER: usize = 1000;
/// Length of the pre-drawn action stream (a power of two, cycled).
const ACTION_STREAM: usize = 1 << 16;
/// Train scene used for stepping.
const SCENE_INDEX: u32 = 1;

fn world(room: RoomType, cfg: &EnvConfig) -> Arc<World> {
    let scene = generate_scene(room, SCENE_INDEX, DEFAULT_WORLD_SEED);
    Arc::new(World::compile(&scene, &cfg.world).expect("generated scenes compile"))
}

fn bench_step(c: &mut Criterion) {
    let cfg = EnvConfig::default();
    let mut group = c.benchmark_group("step_and_observe");
    group.throughput(Throughput::Elements(STEPS_PER_ITER as u64));
    for room in [RoomType::Kitchen, RoomType::LivingRoom] {
        let world = world(room, &cfg);
        let target = world.categories_present()[0];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let actions: Vec<Action> = (0..ACTION_STREAM)
            .map(|_| Action::ALL[rng.random_range(0..cfg.num_actions())])
            .collect();
        let mut env = Env::new(&cfg, 2);
        env.reset(Arc::clone(&world), target, &mut rng).unwrap();
        let layout = env.layout();
        let mut visual = vec![0.0f32; layout.visual_len];
        let mut scores = vec![0.0f32; layout.scores_len];
        let mut cursor = 0usize;
        group.bench_function(room.slug(), |b| {
            b.iter(|| {
                for _ in 0..STEPS_PER_ITER {
                    let action = actions[cursor & (ACTION_STREAM - 1)];
                    cursor += 1;
                    if env.step(action).done {
                        env.reset(Arc::clone(&world), target, &mut rng).unwrap();
                    }
                    env.write_observation(&mut visual, &mut scores);
                }
                black_box((&visual, &scores));
            })
        });
    }
    group.finish();
}

fn bench_reset(c: &mut Criterion) {
    let cfg = EnvConfig::default();
    let world = world(RoomType::Kitchen, &cfg);
    let target = world.categories_present()[0];
    let mut env = Env::new(&cfg, 2);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    c.bench_function("reset/kitchen", |b| {
        b.iter(|| env.reset(Arc::clone(&world), target, &mut rng).unwrap())
    });
}

fn bench_compile(c: &mut Criterion) {
    let cfg = EnvConfig::default();
    let mut group = c.benchmark_group("compile");
    for room in RoomType::ALL {
        let scene = generate_scene(room, SCENE_INDEX, DEFAULT_WORLD_SEED);
        group.bench_function(room.slug(), |b| {
            b.iter(|| World::compile(black_box(&scene), &cfg.world).unwrap())
        });
    }
    group.finish();
}

fn bench_generate(c: &mut Criterion) {
    let mut group = c.benchmark_group("generate");
    for room in RoomType::ALL {
        let mut index = 500;
        group.bench_function(room.slug(), |b| {
            b.iter(|| {
                index += 1;
                generate_scene(room, black_box(index), DEFAULT_WORLD_SEED)
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    bench_step,
    bench_reset,
    bench_compile,
    bench_generate
);
criterion_main!(benches);
