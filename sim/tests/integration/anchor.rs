//! The anchor world (the positive control): its layout keeps every small target
//! beside its anchor, its detectors cover every target category, its names carry
//! nothing, and its graph is mined from its own corpus.

use sim::catalog::{Class, DetectorSet, NUM_CATEGORIES, RoomType, names};
use sim::env::{Env, EnvConfig, ObservationLayout};
use sim::generator::{DEFAULT_WORLD_SEED, Split, generate_scene, generate_scene_in};
use sim::graph::KnowledgeGraph;
use sim::priors::{ANCHOR_REACH, PlacementLayout, SPREAD_APART, anchor_of};
use sim::scene::Placement;
use sim::wordvec::{NameVectors, RANDOM_NAME_DIM, random_category_table};
use sim::world::{World, WorldConfig, WorldVersion};

fn cells_of(placement: &Placement) -> Vec<sim::Cell> {
    match placement {
        Placement::Furniture { cells } => cells.clone(),
        Placement::Wall { cell, .. } | Placement::Surface { cell } => vec![*cell],
    }
}

const ANCHOR_LAYOUTS: [PlacementLayout; 2] = [PlacementLayout::Anchor, PlacementLayout::Spread];

#[test]
fn every_small_target_of_the_anchor_layouts_sits_beside_its_anchor() {
    for (layout, room) in ANCHOR_LAYOUTS
        .into_iter()
        .flat_map(|layout| RoomType::ALL.map(|room| (layout, room)))
    {
        let anchored: Vec<Class> = layout
            .anchored_objects(room)
            .iter()
            .map(|e| e.class)
            .collect();
        let mut placed = 0;
        for index in Split::Train.indices() {
            let scene = generate_scene_in(layout, room, index, DEFAULT_WORLD_SEED);
            for object in scene.objects.iter().filter(|o| {
                !matches!(o.placement, Placement::Furniture { .. })
                    && room.all_categories().any(|c| c == o.class)
            }) {
                // A small target of the room: only the anchored ones are placed...
                assert!(
                    anchored.contains(&object.class),
                    "{layout:?} {room} scene {index}: {} is not an anchored target",
                    object.class
                );
                // ...and each within ANCHOR_REACH of an instance of its anchor.
                let anchor = layout.anchor_of(room, object.class).unwrap();
                let here = cells_of(&object.placement)[0];
                let near = scene.objects.iter().filter(|o| o.class == anchor).any(|o| {
                    cells_of(&o.placement).iter().any(|c| {
                        c.x.abs_diff(here.x) <= ANCHOR_REACH && c.y.abs_diff(here.y) <= ANCHOR_REACH
                    })
                });
                assert!(
                    near,
                    "{layout:?} {room} scene {index}: {} is not beside a {anchor}",
                    object.class
                );
                placed += 1;
            }
        }
        assert!(
            placed > 20 * anchored.len() / 2,
            "{layout:?} {room}: only {placed} placed"
        );
    }
}

#[test]
fn the_spread_kitchens_anchors_stand_apart_so_no_surface_is_within_reach_of_two() {
    let layout = PlacementLayout::Spread;
    let room = RoomType::Kitchen;
    let anchors = [
        names::Fridge,
        names::Sink,
        names::StoveBurner,
        names::Cabinet,
        names::TableTop,
    ];
    for index in 1..=30 {
        let scene = generate_scene_in(layout, room, index, DEFAULT_WORLD_SEED);
        let pieces: Vec<(Class, Vec<sim::Cell>)> = scene
            .objects
            .iter()
            .filter(|o| matches!(o.placement, Placement::Furniture { .. }))
            .filter(|o| anchors.contains(&o.class))
            .map(|o| (o.class, cells_of(&o.placement)))
            .collect();
        // Every anchor once: the world's calibration assumes all five are there.
        for anchor in anchors {
            assert_eq!(
                pieces.iter().filter(|(c, _)| *c == anchor).count(),
                1,
                "kitchen scene {index}: {anchor} is not placed exactly once"
            );
        }
        for (i, (a, cells_a)) in pieces.iter().enumerate() {
            for (b, cells_b) in &pieces[i + 1..] {
                let gap = cells_a
                    .iter()
                    .flat_map(|p| {
                        cells_b
                            .iter()
                            .map(move |q| p.x.abs_diff(q.x).max(p.y.abs_diff(q.y)))
                    })
                    .min()
                    .unwrap();
                assert!(
                    gap > SPREAD_APART,
                    "kitchen scene {index}: {a} and {b} are {gap} cells apart"
                );
            }
        }
    }
    // One novel target at each anchor but the Fridge, and the other rooms as in the
    // anchor layout.
    let novel = room.test_categories();
    for anchor in [
        names::Sink,
        names::StoveBurner,
        names::Cabinet,
        names::TableTop,
    ] {
        assert_eq!(
            novel
                .iter()
                .filter(|c| layout.anchor_of(room, **c) == Some(anchor))
                .count(),
            1,
            "not one novel target by the {anchor}"
        );
    }
    for other in [RoomType::LivingRoom, RoomType::Bedroom, RoomType::Bathroom] {
        assert_eq!(
            generate_scene_in(layout, other, 3, DEFAULT_WORLD_SEED),
            generate_scene_in(PlacementLayout::Anchor, other, 3, DEFAULT_WORLD_SEED)
        );
    }
    assert_eq!(
        "anchor-spread".parse::<WorldVersion>().unwrap(),
        WorldVersion::AnchorSpread
    );
    let cfg = WorldConfig::of_version(WorldVersion::AnchorSpread, 3);
    assert_eq!(cfg.layout, layout);
    assert_eq!(
        WorldConfig {
            version: WorldVersion::Anchor,
            layout: PlacementLayout::Anchor,
            ..cfg
        },
        WorldConfig::anchor(3),
        "the spread world differs from the anchor world in its layout only"
    );
}

#[test]
fn each_kitchen_anchor_holds_a_novel_target_and_the_standard_layout_is_untouched() {
    let novel = RoomType::Kitchen.test_categories();
    for anchor in [names::Sink, names::Fridge, names::StoveBurner] {
        assert!(
            novel
                .iter()
                .any(|c| anchor_of(RoomType::Kitchen, *c) == Some(anchor)),
            "no novel target by the {anchor}"
        );
    }
    // The standard layout is what generate_scene has always made.
    for index in [1, 21, 26] {
        assert_eq!(
            generate_scene_in(PlacementLayout::Standard, RoomType::Kitchen, index, 7),
            generate_scene(RoomType::Kitchen, index, 7)
        );
    }
}

#[test]
fn the_anchor_world_has_a_detector_per_category_and_recognises_small_things_only_at_the_success_distance()
 {
    let cfg = WorldConfig::anchor(DEFAULT_WORLD_SEED);
    assert_eq!(cfg.version, WorldVersion::Anchor);
    assert_eq!(
        WorldConfig::of_version(WorldVersion::Anchor, 3).version,
        WorldVersion::Anchor
    );
    assert_eq!(
        "anchor".parse::<WorldVersion>().unwrap(),
        WorldVersion::Anchor
    );
    assert!("v3".parse::<WorldVersion>().is_err());
    assert_eq!(cfg.small_recognition_m, Some(cfg.visibility_m));
    assert_eq!(cfg.detectors, DetectorSet::EveryCategory);
    assert_eq!(DetectorSet::EveryCategory.len(), NUM_CATEGORIES);
    assert!(
        DetectorSet::EveryCategory
            .category_detectors()
            .iter()
            .enumerate()
            .all(|(node, d)| *d == Some(node))
    );
    let env = EnvConfig {
        world: cfg.clone(),
        ..EnvConfig::default()
    };
    let layout = ObservationLayout::new(&env);
    assert_eq!(layout.num_detectors, NUM_CATEGORIES);
    assert_eq!(layout.scores_len, 4 * NUM_CATEGORIES);
    // A scene compiles and its detector readings have the world's width.
    let scene = generate_scene_in(cfg.layout, RoomType::Kitchen, 1, DEFAULT_WORLD_SEED);
    let world = std::sync::Arc::new(World::compile(&scene, &cfg).unwrap());
    assert_eq!(world.num_detectors(), NUM_CATEGORIES);
    let target = world.categories_present()[0];
    let mut env = Env::new(&env, 1);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    env.reset(world, target, &mut rng).unwrap();
    let (mut visual, mut scores) = (vec![0.0; layout.visual_len], vec![0.0; layout.scores_len]);
    env.write_observation(&mut visual, &mut scores);
    // Old configs (no `detectors`, `layout`, `names`) read as the standard world.
    let mut json: serde_json::Value = serde_json::to_value(WorldConfig::v2(5)).unwrap();
    for field in ["detectors", "layout", "names"] {
        json.as_object_mut().unwrap().remove(field);
    }
    assert_eq!(
        serde_json::from_value::<WorldConfig>(json).unwrap(),
        WorldConfig::v2(5)
    );
}

#[test]
fn the_anchor_worlds_names_are_fixed_standard_normal_vectors_that_say_nothing() {
    let table = random_category_table();
    assert_eq!(table, random_category_table(), "deterministic");
    assert_eq!(table.len(), NUM_CATEGORIES * RANDOM_NAME_DIM);
    let n = table.len() as f64;
    let mean = table.iter().map(|v| *v as f64).sum::<f64>() / n;
    let var = table
        .iter()
        .map(|v| (*v as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    assert!(
        mean.abs() < 0.05 && (var - 1.0).abs() < 0.1,
        "mean {mean}, var {var}"
    );
    // Categories that share a word (Knife, ButterKnife) are no closer than chance.
    let row = |c: Class| {
        let i = Class::categories().position(|x| x == c).unwrap();
        &table[i * RANDOM_NAME_DIM..(i + 1) * RANDOM_NAME_DIM]
    };
    let cosine = |a: &[f32], b: &[f32]| {
        let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
        let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
        dot / (norm(a) * norm(b))
    };
    assert!(cosine(row(names::Knife), row(names::ButterKnife)).abs() < 0.5);
    assert_eq!(NameVectors::default(), NameVectors::Glove);
}

#[test]
fn the_anchor_worlds_graphs_tie_each_novel_kitchen_target_to_its_anchor() {
    for layout in ANCHOR_LAYOUTS {
        let graph = KnowledgeGraph::builtin_in(layout, DEFAULT_WORLD_SEED);
        for novel in RoomType::Kitchen.test_categories() {
            let anchor = layout.anchor_of(RoomType::Kitchen, *novel).unwrap();
            assert!(
                graph.has_edge(*novel, anchor),
                "{layout:?}: {novel} is not linked to its anchor {anchor}"
            );
        }
    }
    // In the spread kitchen a novel target's only kitchen neighbours are its anchor
    // and its anchor-mates: no other anchor's group is one edge away.
    let layout = PlacementLayout::Spread;
    let graph = KnowledgeGraph::builtin_in(layout, DEFAULT_WORLD_SEED);
    for novel in RoomType::Kitchen.test_categories() {
        let anchor = layout.anchor_of(RoomType::Kitchen, *novel);
        for neighbour in graph.neighbours(*novel) {
            let group = layout
                .anchor_of(RoomType::Kitchen, neighbour)
                .or(Some(neighbour));
            assert_eq!(
                group, anchor,
                "{novel} is linked to {neighbour}, outside its group"
            );
        }
    }
    // The standard world's graph is mined as before (156 edges at the default seed).
    assert_eq!(KnowledgeGraph::builtin(DEFAULT_WORLD_SEED).num_edges(), 156);
}

/// The spread bathroom's four anchors: three furniture pieces and a wall anchor.
const SPREAD_BATHROOM_ANCHORS: [Class; 4] = [
    names::Sink,
    names::Cabinet,
    names::TableTop,
    names::TowelHolder,
];

#[test]
fn the_spread_bathrooms_anchors_stand_apart_and_each_holds_one_novel_target_beside_a_known_one() {
    let layout = PlacementLayout::SpreadBathroom;
    let room = RoomType::Bathroom;
    let novel = layout.test_categories(room);
    let known = layout.train_categories(room);
    // The split: the paper's two novel bathroom targets and two of its known ones.
    assert_eq!(
        novel,
        &[
            names::SoapBar,
            names::Towel,
            names::SprayBottle,
            names::Watch
        ]
    );
    assert!(novel.iter().all(|c| !known.contains(c)));
    let paper: Vec<Class> = room.all_categories().collect();
    let mut ours: Vec<Class> = layout.all_categories(room).collect();
    ours.sort();
    let mut theirs = paper.clone();
    theirs.sort();
    assert_eq!(ours, theirs, "the same categories, split differently");
    for anchor in SPREAD_BATHROOM_ANCHORS {
        let group: Vec<Class> = layout
            .anchored_objects(room)
            .iter()
            .map(|e| e.class)
            .filter(|c| layout.anchor_of(room, *c) == Some(anchor))
            .collect();
        assert_eq!(
            group.iter().filter(|c| novel.contains(c)).count(),
            1,
            "{anchor}: {group:?}"
        );
        assert_eq!(
            group.iter().filter(|c| known.contains(c)).count(),
            1,
            "{anchor}: {group:?}"
        );
    }
    for index in 1..=30 {
        let scene = generate_scene_in(layout, room, index, DEFAULT_WORLD_SEED);
        let pieces: Vec<(Class, Vec<sim::Cell>)> = scene
            .objects
            .iter()
            .filter(|o| SPREAD_BATHROOM_ANCHORS.contains(&o.class))
            .map(|o| (o.class, cells_of(&o.placement)))
            .collect();
        for anchor in SPREAD_BATHROOM_ANCHORS {
            assert_eq!(
                pieces.iter().filter(|(c, _)| *c == anchor).count(),
                1,
                "bathroom scene {index}: {anchor} is not placed exactly once"
            );
        }
        let gap = |a: &[sim::Cell], b: &[sim::Cell]| {
            a.iter()
                .flat_map(|p| {
                    b.iter()
                        .map(move |q| p.x.abs_diff(q.x).max(p.y.abs_diff(q.y)))
                })
                .min()
                .unwrap()
        };
        for (i, (a, cells_a)) in pieces.iter().enumerate() {
            for (b, cells_b) in &pieces[i + 1..] {
                let apart = gap(cells_a, cells_b);
                assert!(
                    apart > SPREAD_APART,
                    "bathroom scene {index}: {a} and {b} are {apart} cells apart"
                );
            }
        }
        // Every small target of the room is beside its anchor; the wall targets that
        // belong to no group (ShowerDoor, LightSwitch) keep out of every group's reach.
        for object in scene.objects.iter().filter(|o| {
            !matches!(o.placement, Placement::Furniture { .. })
                && layout.all_categories(room).any(|c| c == o.class)
                && !SPREAD_BATHROOM_ANCHORS.contains(&o.class)
        }) {
            let here = cells_of(&object.placement);
            let nearest_anchor = |anchor: Class| {
                let (_, cells) = pieces.iter().find(|(c, _)| *c == anchor).unwrap();
                gap(&here, cells)
            };
            match layout.anchor_of(room, object.class) {
                Some(anchor) => assert!(
                    nearest_anchor(anchor) <= ANCHOR_REACH,
                    "bathroom scene {index}: {} is not beside its {anchor}",
                    object.class
                ),
                None => {
                    for anchor in SPREAD_BATHROOM_ANCHORS {
                        assert!(
                            nearest_anchor(anchor) > 2 * ANCHOR_REACH,
                            "bathroom scene {index}: {} is within reach of the {anchor}'s group",
                            object.class
                        );
                    }
                }
            }
        }
    }
    // The other rooms are anchor-spread's, scene for scene.
    for other in [RoomType::Kitchen, RoomType::LivingRoom, RoomType::Bedroom] {
        assert_eq!(
            generate_scene_in(layout, other, 3, DEFAULT_WORLD_SEED),
            generate_scene_in(PlacementLayout::Spread, other, 3, DEFAULT_WORLD_SEED)
        );
        assert_eq!(
            layout.test_categories(other),
            PlacementLayout::Spread.test_categories(other)
        );
    }
    let cfg = WorldConfig::of_version(WorldVersion::AnchorSpreadBathroom, 3);
    assert_eq!(
        "anchor-spread-bathroom".parse::<WorldVersion>().unwrap(),
        WorldVersion::AnchorSpreadBathroom
    );
    assert_eq!(cfg.layout, layout);
    assert_eq!(
        WorldConfig {
            version: WorldVersion::AnchorSpread,
            layout: PlacementLayout::Spread,
            ..cfg
        },
        WorldConfig::anchor_spread(3),
        "the replication's world differs from anchor-spread in its layout only"
    );
}

#[test]
fn the_spread_bathrooms_graph_ties_each_novel_target_to_its_group_only() {
    let layout = PlacementLayout::SpreadBathroom;
    let room = RoomType::Bathroom;
    let graph = KnowledgeGraph::builtin_in(layout, DEFAULT_WORLD_SEED);
    let bathroom: Vec<Class> = layout.all_categories(room).collect();
    for novel in layout.test_categories(room) {
        let anchor = layout.anchor_of(room, *novel).unwrap();
        assert!(
            graph.has_edge(*novel, anchor),
            "{novel} is not linked to its anchor {anchor}"
        );
        // Among the bathroom's categories, its neighbours are its anchor and its
        // anchor-mate.
        for neighbour in graph.neighbours(*novel) {
            if !bathroom.contains(&neighbour) {
                continue;
            }
            let group = layout.anchor_of(room, neighbour).or(Some(neighbour));
            assert_eq!(
                group,
                Some(anchor),
                "{novel} is linked to {neighbour}, outside its group"
            );
        }
    }
    // The spread kitchen's graph ties hold in this layout too.
    for novel in RoomType::Kitchen.test_categories() {
        let anchor = layout.anchor_of(RoomType::Kitchen, *novel).unwrap();
        assert!(graph.has_edge(*novel, anchor));
    }
}
