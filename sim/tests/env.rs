//! Integration tests of the episode state machine on hand-built scenes: stop and
//! no-stop success rules, rewards, step limits, resets, observations (history order,
//! noise, determinism), SPL of real episodes, the task sampler, and that stepping
//! and observing never allocate.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::action::Action;
use sim::catalog::{Class, RoomType, names};
use sim::env::{Env, EnvConfig, EnvError, ObjectSplit, STEP_REWARD, SUCCESS_REWARD, TaskSampler};
use sim::generator::{DEFAULT_WORLD_SEED, Split};
use sim::metrics::{self, EpisodeRecord};
use sim::scene::{Cell, Object, Placement, Scene};
use sim::world::World;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell as StdCell;
use std::sync::Arc;

/// Counts allocations made by the current thread (tests run on several threads).
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: StdCell<usize> = const { StdCell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(StdCell::get)
}

const N: u8 = 0;

/// A 5 x 7 room (inside x 1..=5, y 1..=7) with a Fridge at (3, 1), a counter along
/// the east wall with a Mug on it, and a Microwave (novel object) on the counter.
fn kitchen() -> Arc<World> {
    let rows = [
        "#######", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#",
        "#######",
    ];
    let furniture = |class, cells: &[(u16, u16)]| Object {
        class,
        placement: Placement::Furniture {
            cells: cells.iter().map(|&(x, y)| Cell::new(x, y)).collect(),
        },
    };
    let surface = |class, (x, y)| Object {
        class,
        placement: Placement::Surface {
            cell: Cell::new(x, y),
        },
    };
    let scene = Scene {
        room: RoomType::Kitchen,
        index: 3,
        seed: 11,
        width: 7,
        height: 9,
        footprint: rows.iter().map(|r| r.to_string()).collect(),
        objects: vec![
            furniture(names::Fridge, &[(3, 1)]),
            furniture(names::TableTop, &[(5, 5), (5, 6), (5, 7)]),
            surface(names::Mug, (5, 7)),
            surface(names::Microwave, (5, 5)),
        ],
    };
    Arc::new(World::compile(&scene, &EnvConfig::default().world).unwrap())
}

/// One scripted episode from a fixed pose.
struct Script {
    name: &'static str,
    with_stop: bool,
    step_limit: Option<u32>,
    start: (u16, u16),
    actions: Vec<Action>,
    /// Index of the action that ends the episode, if any.
    ends_at: Option<usize>,
    success: bool,
}

fn check(script: Script) {
    let cfg = EnvConfig {
        with_stop: script.with_stop,
        step_limit: script.step_limit,
        ..EnvConfig::default()
    };
    let world = kitchen();
    let mut env = Env::new(&cfg, 1);
    let (x, y) = script.start;
    env.reset_at(Arc::clone(&world), names::Fridge, Cell::new(x, y), N)
        .unwrap();
    let start_state = env.state();
    let mut ended = None;
    for (i, &action) in script.actions.iter().enumerate() {
        let outcome = env.step(action);
        let ends_now = outcome.done;
        assert_eq!(
            outcome.episode.is_some(),
            ends_now,
            "{}: record iff done",
            script.name
        );
        if ends_now {
            assert_eq!(outcome.success, script.success, "{}: success", script.name);
            let expected_reward = if script.success {
                SUCCESS_REWARD
            } else {
                STEP_REWARD
            };
            assert_eq!(
                outcome.reward, expected_reward,
                "{}: final reward",
                script.name
            );
            let record = outcome.episode.unwrap();
            assert_eq!(record.actions, i as u32 + 1, "{}: P", script.name);
            assert_eq!(record.success, script.success);
            assert_eq!(record.target, names::Fridge);
            assert_eq!(record.scene_index, 3);
            assert_eq!(
                Some(record.shortest),
                world.shortest_path_len(start_state, names::Fridge, script.with_stop)
            );
            ended = Some(i);
            break;
        }
        assert_eq!(
            outcome.reward, STEP_REWARD,
            "{}: step {i} reward",
            script.name
        );
        assert!(!outcome.success);
    }
    assert_eq!(
        ended, script.ends_at,
        "{}: where the episode ended",
        script.name
    );
    if ended.is_some() {
        assert!(env.is_done());
        let idle = env.step(Action::MoveAhead);
        assert!(idle.done && idle.episode.is_none() && idle.reward == 0.0);
    }
}

#[test]
fn episodes_follow_the_stop_and_no_stop_rules() {
    use Action::*;
    let cases = vec![
        // From (3, 6) the Fridge is 1.25 m away; one step north brings it to 1.0 m.
        Script {
            name: "with stop: approach then Stop succeeds",
            with_stop: true,
            step_limit: None,
            start: (3, 6),
            actions: vec![MoveAhead, Stop],
            ends_at: Some(1),
            success: true,
        },
        Script {
            name: "with stop: seeing the target is not enough",
            with_stop: true,
            step_limit: None,
            start: (3, 6),
            actions: vec![MoveAhead, MoveAhead, RotateLeft, RotateRight],
            ends_at: None,
            success: false,
        },
        Script {
            name: "with stop: Stop out of sight fails",
            with_stop: true,
            step_limit: None,
            start: (3, 6),
            actions: vec![Stop],
            ends_at: Some(0),
            success: false,
        },
        Script {
            name: "with stop: Stop after turning away fails",
            with_stop: true,
            step_limit: None,
            start: (3, 6),
            actions: vec![MoveAhead, RotateLeft, RotateLeft, Stop],
            ends_at: Some(3),
            success: false,
        },
        Script {
            name: "without stop: success as soon as it is visible",
            with_stop: false,
            step_limit: None,
            start: (3, 6),
            actions: vec![MoveAhead, MoveAhead],
            ends_at: Some(0),
            success: true,
        },
        Script {
            name: "without stop: Stop is a no-op step",
            with_stop: false,
            step_limit: None,
            start: (3, 6),
            actions: vec![Stop, Stop, MoveAhead],
            ends_at: Some(2),
            success: true,
        },
        Script {
            name: "MoveAhead into the west wall leaves the agent in place",
            with_stop: false,
            step_limit: None,
            start: (1, 7),
            actions: vec![
                RotateLeft,
                RotateLeft,
                MoveAhead,
                MoveAhead,
                RotateRight,
                RotateRight,
            ],
            ends_at: None,
            success: false,
        },
        Script {
            name: "the step limit ends the episode as a failure",
            with_stop: true,
            step_limit: Some(3),
            start: (3, 6),
            actions: vec![RotateLeft, RotateLeft, RotateLeft, RotateLeft],
            ends_at: Some(2),
            success: false,
        },
        Script {
            name: "a success on the last allowed step still counts",
            with_stop: true,
            step_limit: Some(2),
            start: (3, 6),
            actions: vec![MoveAhead, Stop],
            ends_at: Some(1),
            success: true,
        },
        Script {
            name: "the kitchen's default limit is 100 steps",
            with_stop: true,
            step_limit: None,
            start: (3, 6),
            actions: vec![RotateLeft; 120],
            ends_at: Some(99),
            success: false,
        },
    ];
    for case in cases {
        check(case);
    }
}

#[test]
fn moving_into_a_wall_keeps_the_pose() {
    let mut env = Env::new(&EnvConfig::default(), 0);
    env.reset_at(kitchen(), names::Fridge, Cell::new(1, 1), N)
        .unwrap();
    let before = env.pose();
    env.step(Action::MoveAhead);
    assert_eq!(env.pose(), before);
    assert_eq!(env.steps(), 1);
}

#[test]
fn resets_start_out_of_sight_and_report_errors() {
    let world = kitchen();
    let mut env = Env::new(&EnvConfig::default(), 0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut seen = std::collections::HashMap::new();
    let draws = 4000;
    for _ in 0..draws {
        env.reset(Arc::clone(&world), names::Mug, &mut rng).unwrap();
        assert!(!world.is_visible(env.state(), names::Mug));
        assert!(!env.is_done());
        assert_eq!(env.steps(), 0);
        assert_eq!(
            Some(env.shortest_path_len()),
            world.shortest_path_len(env.state(), names::Mug, true)
        );
        *seen.entry(env.state()).or_insert(0usize) += 1;
    }
    // Uniform over the start states: every one is drawn, none far more than average.
    let starts = world.start_states(names::Mug).len();
    assert_eq!(seen.len(), starts, "start states drawn");
    let mean = draws / starts;
    assert!(seen.values().all(|&n| n < 3 * mean), "counts around {mean}");

    assert!(matches!(
        env.reset(Arc::clone(&world), names::Toaster, &mut rng),
        Err(EnvError::TargetAbsent { target, scene_index: 3 }) if target == names::Toaster
    ));
    assert!(matches!(
        env.reset_at(Arc::clone(&world), names::Mug, Cell::new(3, 1), N),
        Err(EnvError::NotInRegion { .. })
    ));
    let other = EnvConfig {
        history: 0,
        ..EnvConfig::default()
    };
    assert!(matches!(
        Env::new(&other, 0).reset(Arc::clone(&world), names::Mug, &mut rng),
        Err(EnvError::InvalidConfig(msg)) if msg.contains("history")
    ));
    let mut mismatched = EnvConfig::default();
    mismatched.world.num_rays = 8;
    assert!(matches!(
        Env::new(&mismatched, 0).reset(world, names::Mug, &mut rng),
        Err(EnvError::WorldConfigMismatch { scene_index: 3 })
    ));
}

#[test]
fn observations_hold_the_last_frames_oldest_first() {
    let cfg = EnvConfig::default();
    let world = kitchen();
    let mut env = Env::new(&cfg, 9);
    let layout = env.layout();
    assert_eq!(layout.frame_len, 16 * 17);
    assert_eq!(layout.visual_len, 4 * 16 * 17);
    let mut visual = vec![f32::NAN; layout.visual_len];
    let mut scores = vec![f32::NAN; layout.scores_len];
    env.write_observation(&mut visual, &mut scores);
    assert!(
        visual.iter().chain(&scores).all(|v| *v == 0.0),
        "no episode: zeros"
    );

    env.reset_at(Arc::clone(&world), names::Fridge, Cell::new(3, 6), N)
        .unwrap();
    let mut states = vec![env.state()];
    env.write_observation(&mut visual, &mut scores);
    for slot in visual.chunks_exact(layout.frame_len) {
        assert_eq!(
            slot,
            world.frame(states[0]),
            "history starts filled with the first frame"
        );
    }
    use Action::*;
    for action in [RotateRight, MoveAhead, RotateRight, MoveAhead, RotateLeft] {
        env.step(action);
        states.push(env.state());
        env.write_observation(&mut visual, &mut scores);
        let expected: Vec<usize> = (0..layout.history)
            .map(|i| states[(states.len() + i).saturating_sub(layout.history)])
            .collect();
        for (slot, state) in visual.chunks_exact(layout.frame_len).zip(&expected) {
            assert_eq!(slot, world.frame(*state));
        }
        let (noisy, geometry) = scores.split_at(layout.num_detectors);
        for (score, base) in noisy.iter().zip(world.detector_base(env.state())) {
            assert!((score - base).abs() <= cfg.detector_noise + 1e-6);
            assert!((0.0..=1.0).contains(score));
        }
        assert_eq!(
            geometry,
            world.detector_geometry(env.state()),
            "exact, no noise"
        );
    }
}

#[test]
fn each_detector_reading_carries_the_bearing_and_distance_of_the_ray_behind_its_score() {
    let cfg = EnvConfig::default();
    let world = kitchen();
    let c = world.num_detectors();
    let rays = cfg.world.num_rays;
    let half_fov = cfg.world.fov_deg.to_radians() / 2.0;
    let bearings: Vec<f32> = (0..rays)
        .map(|ray| half_fov * (2 * ray + 1) as f32 / rays as f32 - half_fov)
        .collect();
    let (mut seen, mut unseen) = (0, 0);
    for state in 0..world.num_states() {
        let base = world.detector_base(state);
        let geometry = world.detector_geometry(state);
        assert_eq!(geometry.len(), 3 * c);
        for detector in 0..c {
            let (sin, cos, distance) = (
                geometry[detector],
                geometry[c + detector],
                geometry[2 * c + detector],
            );
            if base[detector] > 0.0 {
                seen += 1;
                // The bearing of one of the rays, and a distance within the ray range.
                assert!(
                    bearings
                        .iter()
                        .any(|b| (b.sin() - sin).abs() < 1e-6 && (b.cos() - cos).abs() < 1e-6),
                    "state {state} detector {detector}: ({sin}, {cos}) is no ray's bearing"
                );
                assert!(distance > 0.0 && distance <= 1.0, "{distance}");
            } else {
                unseen += 1;
                assert_eq!((sin, cos, distance), (0.0, 0.0, 1.0), "nothing recognised");
            }
        }
    }
    // Every detector sees some similarity in almost every view of this small kitchen
    // (the bare wall is recognised at any range); the unseen branch guards the rest.
    assert!(seen > unseen, "{seen} seen, {unseen} unseen");
}

/// The observations of a fixed random episode stream, flattened.
fn observation_stream(env_seed: u64, reset_seed: u64) -> Vec<f32> {
    let world = kitchen();
    let mut env = Env::new(&EnvConfig::default(), env_seed);
    let layout = env.layout();
    let mut rng = ChaCha8Rng::seed_from_u64(reset_seed);
    let mut out = Vec::new();
    let (mut visual, mut scores) = (vec![0.0; layout.visual_len], vec![0.0; layout.scores_len]);
    env.reset(Arc::clone(&world), names::Mug, &mut rng).unwrap();
    for _ in 0..300 {
        let action = Action::from_index(rng.random_range(0..5)).unwrap();
        if env.step(action).done {
            env.reset(Arc::clone(&world), names::Mug, &mut rng).unwrap();
        }
        env.write_observation(&mut visual, &mut scores);
        out.extend_from_slice(&visual);
        out.extend_from_slice(&scores);
    }
    out
}

#[test]
fn observations_are_deterministic_given_seeds() {
    assert_eq!(observation_stream(1, 2), observation_stream(1, 2));
    assert_ne!(
        observation_stream(1, 2),
        observation_stream(3, 2),
        "noise seed matters"
    );
    assert_ne!(
        observation_stream(1, 2),
        observation_stream(1, 4),
        "start seed matters"
    );
}

#[test]
fn stepping_and_observing_never_allocate() {
    let world = kitchen();
    let mut env = Env::new(&EnvConfig::default(), 0);
    let layout = env.layout();
    let (mut visual, mut scores) = (vec![0.0; layout.visual_len], vec![0.0; layout.scores_len]);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    env.reset(Arc::clone(&world), names::Mug, &mut rng).unwrap();
    let mut episodes = 0;
    let before = allocations();
    for _ in 0..20_000 {
        let action = Action::from_index(rng.random_range(0..5)).unwrap();
        if env.step(action).done {
            episodes += 1;
            env.reset(Arc::clone(&world), names::Mug, &mut rng).unwrap();
        }
        env.write_observation(&mut visual, &mut scores);
    }
    let during = allocations() - before;
    assert!(episodes > 10, "{episodes} episodes exercised reset");
    assert_eq!(during, 0, "allocations during step/reset/write_observation");
    // The counter itself works.
    let probe = std::hint::black_box(Box::new([1u8; 10]));
    assert!(allocations() > before && probe.len() == 10);
}

#[test]
fn spl_of_scripted_episodes() {
    // Optimal (L = P = 2), a detour (L = 2, P = 4), a failure: (1 + 0.5 + 0) / 3.
    use Action::*;
    let world = kitchen();
    let mut env = Env::new(&EnvConfig::default(), 0);
    let mut records: Vec<EpisodeRecord> = Vec::new();
    for actions in [
        vec![MoveAhead, Stop],
        vec![RotateLeft, RotateRight, MoveAhead, Stop],
        vec![Stop],
    ] {
        env.reset_at(Arc::clone(&world), names::Fridge, Cell::new(3, 6), N)
            .unwrap();
        assert_eq!(env.shortest_path_len(), 2);
        let record = actions
            .into_iter()
            .find_map(|a| env.step(a).episode)
            .unwrap();
        records.push(record);
    }
    assert!((metrics::spl(&records) - 0.5).abs() < 1e-12);
    assert!((metrics::success_rate(&records) - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn the_sampler_draws_only_present_split_categories() {
    let world = kitchen();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut known = TaskSampler::from_worlds(vec![Arc::clone(&world)], ObjectSplit::Known).unwrap();
    assert_eq!(known.targets(0), &[names::TableTop, names::Fridge]);
    let mut counts = [0usize; 2];
    for _ in 0..400 {
        let (w, target) = known.draw(&mut rng);
        assert!(Arc::ptr_eq(&w, &world));
        counts[usize::from(target == names::Fridge)] += 1;
    }
    assert!(
        counts.iter().all(|c| *c > 150),
        "uniform targets: {counts:?}"
    );
    let mut novel = TaskSampler::from_worlds(vec![Arc::clone(&world)], ObjectSplit::Novel).unwrap();
    let expected: [Class; 2] = [names::Mug, names::Microwave];
    for _ in 0..50 {
        let (_, target) = novel.next_cycling(&mut rng);
        assert!(expected.contains(&target));
    }
    assert!(matches!(
        TaskSampler::from_worlds(vec![], ObjectSplit::Known),
        Err(EnvError::NoTargets { .. })
    ));
}

#[test]
fn the_sampler_compiles_generated_splits() {
    let cfg = EnvConfig::default();
    for room in RoomType::ALL {
        let mut sampler = TaskSampler::generate(
            room,
            Split::Test,
            ObjectSplit::Novel,
            DEFAULT_WORLD_SEED,
            &cfg.world,
        )
        .unwrap();
        assert_eq!(sampler.room(), room);
        assert!(!sampler.worlds().is_empty() && sampler.worlds().len() <= 5);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut env = Env::new(&cfg, 0);
        for _ in 0..20 {
            let (world, target) = sampler.draw(&mut rng);
            assert!(room.test_categories().contains(&target));
            assert!(Split::Test.indices().contains(&world.scene().index));
            env.reset(world, target, &mut rng).unwrap();
        }
    }
}

#[test]
fn action_indices_round_trip() {
    for (i, action) in Action::ALL.iter().enumerate() {
        assert_eq!(action.index(), i);
        assert_eq!(Action::from_index(i), Some(*action));
    }
    assert_eq!(Action::from_index(5), None);
    assert_eq!(Action::action_set(true).len(), 5);
    assert_eq!(Action::action_set(false), &Action::ALL[..4]);
    assert_eq!(EnvConfig::default().num_actions(), 5);
}
