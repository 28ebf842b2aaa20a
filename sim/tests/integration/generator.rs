//! The scene generator: determinism, validity of all 120 benchmark scenes (they
//! pass `validate` and compile into a `World`), the split helpers, the prior
//! corpus, the reachable-floor helper and room sizes against docs/WORLD.md (Scenes).
//! Generation speed is measured by `cargo bench -p sim --bench step` (`generate`), not
//! asserted here.
//!
//! Run with `--nocapture` to see the measured size figures.

use sim::catalog::names;
use sim::generator::{
    DEFAULT_WORLD_SEED, PRIOR_CORPUS_FIRST_INDEX, Split, generate_scene, prior_corpus,
    reachable_floor_cells, scene_seed, split_scenes,
};
use sim::priors;
use sim::priors::PlacementLayout;
use sim::scene::{Cell, Placement, Scene};
use sim::validate::validate;
use sim::world::{World, WorldConfig};
use sim::{Class, RoomType};
use std::collections::BTreeSet;

fn benchmark_scenes(room: RoomType) -> Vec<Scene> {
    (1..=30)
        .map(|i| generate_scene(room, i, DEFAULT_WORLD_SEED))
        .collect()
}

fn json(scene: &Scene) -> String {
    serde_json::to_string(scene).unwrap()
}

#[test]
fn same_arguments_give_the_same_scene_and_different_ones_differ() {
    for room in RoomType::ALL {
        let a = generate_scene(room, 4, DEFAULT_WORLD_SEED);
        let b = generate_scene(room, 4, DEFAULT_WORLD_SEED);
        assert_eq!(json(&a), json(&b), "{room}");
        let other_index = generate_scene(room, 5, DEFAULT_WORLD_SEED);
        assert_ne!(a.objects, other_index.objects, "{room}: index 4 vs 5");
        let other_world = generate_scene(room, 4, DEFAULT_WORLD_SEED + 1);
        assert_ne!(a.objects, other_world.objects, "{room}: world seed");
    }
    // Different rooms with the same index and seed are different rooms.
    let kitchen = generate_scene(RoomType::Kitchen, 1, 9);
    let bath = generate_scene(RoomType::Bathroom, 1, 9);
    assert_ne!(kitchen.seed, bath.seed);
}

#[test]
fn the_seed_mix_is_fixed() {
    // Pinned values: a change here silently changes every benchmark scene.
    // Computed independently (SplitMix64 written out in Python).
    assert_eq!(
        scene_seed(RoomType::Kitchen, 1, DEFAULT_WORLD_SEED),
        3_118_982_922_531_872_158
    );
    assert_eq!(
        scene_seed(RoomType::Bathroom, 1, DEFAULT_WORLD_SEED),
        12_552_631_192_359_479_347
    );
    let seeds: BTreeSet<u64> = RoomType::ALL
        .iter()
        .flat_map(|&r| (1..=30).map(move |i| scene_seed(r, i, DEFAULT_WORLD_SEED)))
        .collect();
    assert_eq!(seeds.len(), 120, "seeds of the 120 scenes are distinct");
    let scene = generate_scene(RoomType::Bedroom, 12, DEFAULT_WORLD_SEED);
    assert_eq!(scene.room, RoomType::Bedroom);
    assert_eq!(scene.index, 12);
}

#[test]
fn all_benchmark_scenes_validate_and_compile() {
    // World v1: starts anywhere the target is not visible, so every present category
    // must have one (world v2's minimum start distance drops some; see world.rs).
    let cfg = WorldConfig::v1();
    let mut first_attempt = 0;
    for room in RoomType::ALL {
        for scene in benchmark_scenes(room) {
            let name = format!("{room} {}", scene.index);
            validate(&scene).unwrap_or_else(|e| panic!("{name}: {e}"));
            let world = World::compile(&scene, &cfg).unwrap_or_else(|e| panic!("{name}: {e}"));
            let doors = scene
                .objects
                .iter()
                .filter(|o| o.class == names::Door)
                .count();
            assert_eq!(doors, 1, "{name}: every room has one door");
            // Every room category that is present can be navigated to.
            for class in world.categories_present() {
                assert!(
                    !world.start_states(*class).is_empty(),
                    "{name}: no start state for {class}"
                );
            }
            if scene.seed == scene_seed(room, scene.index, DEFAULT_WORLD_SEED) {
                first_attempt += 1;
            }
        }
    }
    println!("{first_attempt} of 120 scenes were accepted at the first attempt");
    assert!(first_attempt >= 100, "retries are the exception");
}

#[test]
fn scenes_contain_their_room_categories_and_only_documented_extras() {
    for room in RoomType::ALL {
        let scenes = benchmark_scenes(room);
        let own: BTreeSet<Class> = room.all_categories().collect();
        let table: BTreeSet<Class> = priors::table(room)
            .entries
            .iter()
            .map(|e| e.class)
            .collect();
        for class in &own {
            let present = scenes
                .iter()
                .filter(|s| s.objects.iter().any(|o| o.class == *class))
                .count();
            assert!(
                present >= 18,
                "{room}: {class} is present in only {present} of 30 scenes"
            );
        }
        // Categories of other room types appear only where the tables put them on
        // purpose (the real-world prior asks for them).
        let extras: BTreeSet<Class> = scenes
            .iter()
            .flat_map(|s| s.objects.iter().map(|o| o.class))
            .filter(|c| c.is_category() && !own.contains(c))
            .collect();
        let expected: BTreeSet<Class> = match room {
            RoomType::Kitchen => [names::Blinds].into(),
            RoomType::Bathroom => [names::Mirror].into(),
            _ => BTreeSet::new(),
        };
        assert_eq!(extras, expected, "{room}");
        assert!(extras.iter().all(|c| table.contains(c)));
    }
}

#[test]
fn split_helpers() {
    assert_eq!(Split::Train.indices(), 1..=20);
    assert_eq!(Split::Val.indices(), 21..=25);
    assert_eq!(Split::Test.indices(), 26..=30);
    assert_eq!(Split::of(1), Some(Split::Train));
    assert_eq!(Split::of(20), Some(Split::Train));
    assert_eq!(Split::of(21), Some(Split::Val));
    assert_eq!(Split::of(30), Some(Split::Test));
    assert_eq!(Split::of(0), None);
    assert_eq!(Split::of(31), None);
    for split in Split::ALL {
        assert_eq!(split.to_string().parse::<Split>().unwrap(), split);
    }
    assert_eq!("Validation".parse::<Split>().unwrap(), Split::Val);
    let err = "dev".parse::<Split>().unwrap_err();
    assert!(err.to_string().contains("dev"));

    let val = split_scenes(RoomType::Kitchen, Split::Val, DEFAULT_WORLD_SEED);
    let indices: Vec<u32> = val.iter().map(|s| s.index).collect();
    assert_eq!(indices, [21, 22, 23, 24, 25]);
    assert_eq!(
        json(&val[2]),
        json(&generate_scene(RoomType::Kitchen, 23, DEFAULT_WORLD_SEED))
    );
}

#[test]
fn the_prior_corpus_is_disjoint_from_the_benchmark() {
    let corpus = prior_corpus(
        PlacementLayout::Standard,
        RoomType::LivingRoom,
        12,
        DEFAULT_WORLD_SEED,
    );
    assert_eq!(corpus.len(), 12);
    assert!(corpus.iter().all(|s| s.index >= PRIOR_CORPUS_FIRST_INDEX));
    let indices: BTreeSet<u32> = corpus.iter().map(|s| s.index).collect();
    assert_eq!(indices.len(), 12);
    let benchmark: BTreeSet<String> = benchmark_scenes(RoomType::LivingRoom)
        .iter()
        .map(|s| serde_json::to_string(&s.objects).unwrap())
        .collect();
    for scene in &corpus {
        validate(scene).unwrap();
        assert!(!benchmark.contains(&serde_json::to_string(&scene.objects).unwrap()));
    }
}

fn scene_from(width: u16, footprint: &[&str], furniture: &[(&str, &[[u16; 2]])]) -> Scene {
    let objects: Vec<String> = furniture
        .iter()
        .map(|(class, cells)| {
            format!(
                r#"{{"class": "{class}", "placement": {{"furniture": {{"cells": {cells:?}}}}}}}"#
            )
        })
        .collect();
    let text = format!(
        r#"{{"room": "Bedroom", "index": 0, "seed": 0, "width": {width}, "height": {},
            "footprint": {footprint:?}, "objects": [{}]}}"#,
        footprint.len(),
        objects.join(",")
    );
    serde_json::from_str(&text).unwrap()
}

/// Two free pockets touching only at a corner are separate: the agent cannot cut
/// a corner between two blocked cells.
#[test]
fn reachable_floor_cells_follows_the_move_rules() {
    let rows = ["....", "....", "...."];
    let scene = scene_from(
        4,
        &rows,
        &[
            ("Dresser", &[[2, 0], [2, 1], [3, 1]]),
            ("Desk", &[[0, 2], [1, 2]]),
        ],
    );
    // Free: (0,0) (1,0) (0,1) (1,1) | (3,0) | (2,2) (3,2); (1,1)-(2,2) is a cut corner.
    assert_eq!(
        reachable_floor_cells(&scene),
        [
            Cell::new(0, 0),
            Cell::new(0, 1),
            Cell::new(1, 0),
            Cell::new(1, 1)
        ]
    );
    // Freeing (1,2) joins the bottom pocket; (3,0) stays cut off.
    let scene = scene_from(
        4,
        &rows,
        &[("Dresser", &[[2, 0], [2, 1], [3, 1]]), ("Desk", &[[0, 2]])],
    );
    let region = reachable_floor_cells(&scene);
    assert_eq!(region.len(), 7);
    assert!(!region.contains(&Cell::new(3, 0)));
    // Equal components: the one holding the lowest cell (smallest x, then y) wins.
    let split = scene_from(3, &[".#.", ".#.", ".#."], &[]);
    assert_eq!(
        reachable_floor_cells(&split),
        [Cell::new(0, 0), Cell::new(0, 1), Cell::new(0, 2)]
    );
}

fn free_floor_count(scene: &Scene) -> usize {
    let mut blocked = BTreeSet::new();
    for object in &scene.objects {
        if let Placement::Furniture { cells } = &object.placement {
            blocked.extend(cells.iter().copied());
        }
    }
    (0..scene.height)
        .flat_map(|y| (0..scene.width).map(move |x| Cell::new(x, y)))
        .filter(|&c| scene.is_inside(c) && !blocked.contains(&c))
        .count()
}

/// Medians of reachable floor cells (AI2-THOR's, docs/WORLD.md, Scenes), per room type.
fn spec_median(room: RoomType) -> f64 {
    match room {
        RoomType::Kitchen => 95.0,
        RoomType::LivingRoom => 220.0,
        RoomType::Bedroom => 95.0,
        RoomType::Bathroom => 35.0,
    }
}

#[test]
fn reachable_floor_sizes_match_the_spec() {
    for room in RoomType::ALL {
        let scenes = benchmark_scenes(room);
        let mut sizes: Vec<usize> = Vec::new();
        for scene in &scenes {
            let reachable = reachable_floor_cells(scene).len();
            let free = free_floor_count(scene);
            assert!(
                reachable * 100 >= free * 95,
                "{room} {}: only {reachable} of {free} free cells are reachable",
                scene.index
            );
            sizes.push(reachable);
        }
        sizes.sort();
        let median = (sizes[14] + sizes[15]) as f64 / 2.0;
        let (min, max) = (sizes[0], sizes[29]);
        println!(
            "{room}: reachable floor cells median {median} min {min} max {max} (docs/WORLD.md ~{})",
            spec_median(room)
        );
        let target = spec_median(room);
        assert!(
            (median - target).abs() <= 0.25 * target,
            "{room}: median {median} is not within 25% of {target}"
        );
        // Scenes differ in size.
        assert!(
            max as f64 >= 1.3 * min as f64,
            "{room}: sizes {min}..{max} have too little spread"
        );
    }
}

#[test]
fn footprints_include_l_shapes() {
    let l_shaped = RoomType::ALL
        .iter()
        .flat_map(|&r| benchmark_scenes(r))
        .filter(|s| s.footprint.iter().any(|row| row.contains('#')))
        .count();
    assert!(
        (10..=80).contains(&l_shaped),
        "{l_shaped} of 120 scenes are L-shaped"
    );
}

/// FNV-1a over bytes (a fingerprint, not a security hash).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &b| {
        (hash ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The 120 benchmark scenes and the first prior-corpus scenes of every room type are
/// exactly the scenes every committed result was measured on: a change to the
/// generator or to its acceptance check that alters any of them fails here. (The
/// fingerprint was taken before `accept` switched from `World::compile` to the
/// cheaper `World::check`.)
#[test]
fn generated_scenes_are_the_benchmarks_scenes() {
    let mut text = String::new();
    for room in RoomType::ALL {
        for scene in benchmark_scenes(room) {
            text.push_str(&json(&scene));
        }
        for scene in prior_corpus(PlacementLayout::Standard, room, 20, DEFAULT_WORLD_SEED) {
            text.push_str(&json(&scene));
        }
    }
    let fingerprint = fnv1a(text.as_bytes());
    println!("scene fingerprint {fingerprint:#018x}");
    assert_eq!(fingerprint, SCENES_FINGERPRINT);
}

/// See [`generated_scenes_are_the_benchmarks_scenes`].
const SCENES_FINGERPRINT: u64 = 0x451f_3552_2e1e_7597;
