//! Integration tests of `World::compile` on small hand-built scenes: region,
//! moves, visibility (distance, field of view, occlusion, wall objects), shortest
//! paths against a brute-force search, frames, detector scores, and errors.

use sim::SceneError;
use sim::action::Action;
use sim::appearance;
use sim::catalog::{Class, RoomType, detector_classes, names};
use sim::scene::{Cell, Object, Placement, Scene, Side};
use sim::world::{NUM_HEADINGS, V2_MIN_START_ACTIONS, World, WorldConfig};
use std::collections::{HashSet, VecDeque};

const N: u8 = 0;
const NE: u8 = 1;
const E: u8 = 2;
const S: u8 = 4;

/// A scene from a footprint (`.` inside, `#` outside) and objects.
fn scene(rows: &[&str], objects: Vec<Object>) -> Scene {
    Scene {
        room: RoomType::Kitchen,
        index: 1,
        seed: 7,
        width: rows[0].len() as u16,
        height: rows.len() as u16,
        footprint: rows.iter().map(|r| r.to_string()).collect(),
        objects,
    }
}

fn furniture(class: Class, cells: &[(u16, u16)]) -> Object {
    Object {
        class,
        placement: Placement::Furniture {
            cells: cells.iter().map(|&(x, y)| Cell::new(x, y)).collect(),
        },
    }
}

fn on_wall(class: Class, (x, y): (u16, u16), side: Side) -> Object {
    Object {
        class,
        placement: Placement::Wall {
            cell: Cell::new(x, y),
            side,
        },
    }
}

fn on_surface(class: Class, (x, y): (u16, u16)) -> Object {
    Object {
        class,
        placement: Placement::Surface {
            cell: Cell::new(x, y),
        },
    }
}

/// A 5 x 7 room whose inside spans x 1..=5, y 1..=7 of a 7 x 9 grid.
const ROOM: [&str; 9] = [
    "#######", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#",
    "#######",
];

fn compile(scene: &Scene) -> World {
    World::compile(scene, &WorldConfig::default()).expect("scene compiles")
}

fn state(world: &World, (x, y): (u16, u16), heading: u8) -> usize {
    world
        .state_index(Cell::new(x, y), heading)
        .unwrap_or_else(|| panic!("({x}, {y}) is not in the region"))
}

/// One visibility case: the scene's objects, the agent pose, the target, the answer.
struct Sight {
    name: &'static str,
    rows: &'static [&'static str],
    objects: Vec<Object>,
    agent: (u16, u16),
    heading: u8,
    target: Class,
    visible: bool,
}

fn check(case: Sight) {
    let world = compile(&scene(case.rows, case.objects));
    let s = state(&world, case.agent, case.heading);
    assert_eq!(
        world.is_visible(s, case.target),
        case.visible,
        "case '{}': visibility of {}",
        case.name,
        case.target
    );
    // Success states are exactly the states at distance 0.
    assert_eq!(
        world.shortest_path_len(s, case.target, false) == Some(0),
        case.visible,
        "case '{}': distance 0 iff visible",
        case.name
    );
}

#[test]
fn visibility_follows_distance_fov_and_occlusion() {
    let fridge_at = |x, y| furniture(names::Fridge, &[(x, y)]);
    let cases = vec![
        Sight {
            name: "in view at 0.75 m",
            rows: &ROOM,
            objects: vec![fridge_at(3, 2)],
            agent: (3, 5),
            heading: N,
            target: names::Fridge,
            visible: true,
        },
        Sight {
            name: "exactly 1.0 m counts",
            rows: &ROOM,
            objects: vec![fridge_at(3, 1)],
            agent: (3, 5),
            heading: N,
            target: names::Fridge,
            visible: true,
        },
        Sight {
            name: "1.25 m is too far",
            rows: &ROOM,
            objects: vec![fridge_at(3, 1)],
            agent: (3, 6),
            heading: N,
            target: names::Fridge,
            visible: false,
        },
        Sight {
            name: "behind furniture",
            rows: &ROOM,
            objects: vec![fridge_at(3, 2), furniture(names::Cabinet, &[(3, 3)])],
            agent: (3, 5),
            heading: N,
            target: names::Fridge,
            visible: false,
        },
        Sight {
            name: "behind a wall",
            rows: &[
                "#######", "#.....#", "#.....#", "#.###.#", "#.....#", "#.....#", "#######",
            ],
            objects: vec![fridge_at(3, 2)],
            agent: (3, 4),
            heading: N,
            target: names::Fridge,
            visible: false,
        },
        Sight {
            name: "outside the 90 degree field of view (facing east)",
            rows: &ROOM,
            objects: vec![fridge_at(3, 2)],
            agent: (3, 5),
            heading: E,
            target: names::Fridge,
            visible: false,
        },
        Sight {
            name: "facing away",
            rows: &ROOM,
            objects: vec![fridge_at(3, 2)],
            agent: (3, 5),
            heading: S,
            target: names::Fridge,
            visible: false,
        },
        Sight {
            name: "exactly on the fov edge counts (45 degrees off north-east)",
            rows: &ROOM,
            objects: vec![fridge_at(3, 2)],
            agent: (3, 4),
            heading: NE,
            target: names::Fridge,
            visible: true,
        },
        Sight {
            name: "painting on the north wall at 0.875 m",
            rows: &ROOM,
            objects: vec![on_wall(names::Painting, (3, 1), Side::North)],
            agent: (3, 4),
            heading: N,
            target: names::Painting,
            visible: true,
        },
        Sight {
            name: "painting on the north wall at 1.125 m",
            rows: &ROOM,
            objects: vec![on_wall(names::Painting, (3, 1), Side::North)],
            agent: (3, 5),
            heading: N,
            target: names::Painting,
            visible: false,
        },
        Sight {
            name: "painting above a sofa",
            rows: &ROOM,
            objects: vec![
                furniture(names::Sofa, &[(2, 1), (3, 1), (4, 1)]),
                on_wall(names::Painting, (3, 1), Side::North),
            ],
            agent: (3, 3),
            heading: N,
            target: names::Painting,
            visible: true,
        },
        Sight {
            name: "painting seen at a grazing angle along its own wall",
            rows: &ROOM,
            objects: vec![on_wall(names::Painting, (1, 3), Side::West)],
            agent: (1, 6),
            heading: N,
            target: names::Painting,
            visible: true,
        },
        Sight {
            name: "painting seen from behind its wall is hidden",
            rows: &["#######", "#.....#", "#.#...#", "#.....#", "#######"],
            objects: vec![on_wall(names::Painting, (2, 3), Side::North)],
            agent: (2, 1),
            heading: S,
            target: names::Painting,
            visible: false,
        },
        Sight {
            name: "mug on a counter cell",
            rows: &ROOM,
            objects: vec![
                furniture(names::TableTop, &[(2, 1), (3, 1), (4, 1)]),
                on_surface(names::Mug, (3, 1)),
            ],
            agent: (3, 4),
            heading: N,
            target: names::Mug,
            visible: true,
        },
        Sight {
            name: "grazing one blocked corner does not occlude",
            rows: &ROOM,
            objects: vec![fridge_at(2, 2), furniture(names::Cabinet, &[(2, 4)])],
            agent: (1, 5),
            heading: N,
            target: names::Fridge,
            visible: true,
        },
        Sight {
            name: "a diagonal crack between two blocked cells is closed",
            rows: &ROOM,
            objects: vec![
                fridge_at(2, 2),
                furniture(names::Cabinet, &[(2, 4)]),
                furniture(names::Chair, &[(1, 3)]),
            ],
            agent: (1, 5),
            heading: N,
            target: names::Fridge,
            visible: false,
        },
    ];
    for case in cases {
        check(case);
    }
}

#[test]
fn moves_respect_walls_and_corners() {
    let world = compile(&scene(&ROOM, vec![furniture(names::Cabinet, &[(3, 2)])]));
    // MoveAhead into the north wall leaves the state unchanged.
    let s = state(&world, (2, 1), N);
    assert_eq!(world.successor(s, Action::MoveAhead), s);
    // MoveBack from there goes south one cell, heading kept.
    assert_eq!(
        world.successor(s, Action::MoveBack),
        state(&world, (2, 2), N)
    );
    // Diagonal north-east from (2, 2) to the free (3, 1) would cut the Cabinet's
    // corner at (3, 2).
    let s = state(&world, (2, 2), NE);
    assert_eq!(world.successor(s, Action::MoveAhead), s);
    // North-east from (4, 3) is clear.
    let s = state(&world, (4, 3), NE);
    assert_eq!(
        world.successor(s, Action::MoveAhead),
        state(&world, (5, 2), NE)
    );
    // Rotations wrap around.
    let s = state(&world, (2, 3), 7);
    assert_eq!(
        world.successor(s, Action::RotateRight),
        state(&world, (2, 3), 0)
    );
    assert_eq!(
        world.successor(state(&world, (2, 3), 0), Action::RotateLeft),
        s
    );
    assert_eq!(world.successor(s, Action::Stop), s);
    // The furniture cell is not in the region; the region is every other inside cell.
    assert_eq!(world.state_index(Cell::new(3, 2), N), None);
    assert_eq!(world.region_cells().len(), 5 * 7 - 1);
    assert_eq!(world.num_states(), (5 * 7 - 1) * NUM_HEADINGS);
    assert_eq!(world.state_index(Cell::new(2, 3), 8), None);
}

#[test]
fn the_region_is_the_largest_component() {
    // A wall of furniture splits the room into a 5x2 part (north) and a 5x4 part.
    let rows = &ROOM;
    let divider = furniture(names::TableTop, &[(1, 3), (2, 3), (3, 3), (4, 3), (5, 3)]);
    let world = compile(&scene(rows, vec![divider]));
    assert_eq!(world.region_cells().len(), 5 * 4);
    assert!(world.region_cells().iter().all(|c| c.y >= 4));
    assert_eq!(world.state_index(Cell::new(1, 1), N), None);
}

#[test]
fn equal_components_go_to_the_lowest_cell() {
    // Two 4-cell pockets: top-right (lowest cell (4, 1)) and bottom-left ((1, 4)).
    let rows = [
        "#######", "####..#", "####..#", "#######", "#..####", "#..####", "#######",
    ];
    let world = compile(&scene(&rows, vec![]));
    assert_eq!(world.region_cells().len(), 4);
    assert_eq!(world.region_cells()[0], Cell::new(1, 4));
}

/// Exhaustive forward BFS from one state until a state that sees `target`.
fn brute_force_distance(world: &World, start: usize, target: Class) -> Option<u32> {
    let moves = [
        Action::MoveAhead,
        Action::MoveBack,
        Action::RotateLeft,
        Action::RotateRight,
    ];
    let mut seen = HashSet::from([start]);
    let mut frontier = VecDeque::from([(start, 0u32)]);
    while let Some((s, d)) = frontier.pop_front() {
        if world.is_visible(s, target) {
            return Some(d);
        }
        for action in moves {
            let t = world.successor(s, action);
            if seen.insert(t) {
                frontier.push_back((t, d + 1));
            }
        }
    }
    None
}

#[test]
fn shortest_paths_match_brute_force_on_every_state() {
    let rows = [
        "########", "#......#", "#......#", "#...##.#", "#......#", "########",
    ];
    let objects = vec![
        furniture(names::Fridge, &[(1, 1)]),
        furniture(names::TableTop, &[(3, 2), (4, 2)]),
        on_surface(names::Mug, (4, 2)),
        on_wall(names::Painting, (6, 4), Side::East),
    ];
    let world = compile(&scene(&rows, objects));
    assert_eq!(
        world.categories_present(),
        &[names::TableTop, names::Fridge, names::Mug, names::Painting]
    );
    for &target in world.categories_present() {
        let mut starts = 0;
        for s in 0..world.num_states() {
            let expected = brute_force_distance(&world, s, target);
            assert_eq!(
                world.shortest_path_len(s, target, false),
                expected,
                "{target} from {s}"
            );
            assert_eq!(
                world.shortest_path_len(s, target, true),
                expected.map(|d| d + 1),
                "{target} from {s} with stop"
            );
            let minimum = world.config().min_start_actions.of(world.room());
            starts += usize::from(expected.is_some_and(|d| d > 0 && d >= minimum));
        }
        let listed = world.start_states(target);
        assert_eq!(listed.len(), starts, "{target}: start states");
        assert!(
            listed
                .iter()
                .all(|&s| !world.is_visible(s as usize, target))
        );
    }
    assert_eq!(world.shortest_path_len(0, names::Toaster, false), None);
    assert!(world.start_states(names::Toaster).is_empty());
}

#[test]
fn a_target_in_a_walled_off_pocket_is_unreachable() {
    // The pocket at x 5 is separated from the main room by a full column of wall.
    let rows = ["#######", "#...#.#", "#...#.#", "#...#.#", "#######"];
    let objects = vec![furniture(names::Fridge, &[(5, 2)])];
    match World::compile(&scene(&rows, objects), &WorldConfig::default()) {
        Err(SceneError::UnreachableTarget { class }) => assert_eq!(class, names::Fridge),
        other => panic!("expected UnreachableTarget, got {other:?}"),
    }
}

#[test]
fn bad_config_and_bad_scenes_are_errors() {
    let ok = scene(&ROOM, vec![]);
    let cfg = WorldConfig {
        num_rays: 0,
        ..WorldConfig::default()
    };
    assert!(matches!(
        World::compile(&ok, &cfg),
        Err(SceneError::InvalidWorldConfig(msg)) if msg.contains("num_rays")
    ));
    let off = scene(&ROOM, vec![furniture(names::Fridge, &[(30, 2)])]);
    assert!(World::compile(&off, &WorldConfig::default()).is_err());
    let mut ragged = scene(&ROOM, vec![]);
    ragged.footprint[2].push('.');
    assert!(World::compile(&ragged, &WorldConfig::default()).is_err());
}

#[test]
fn a_ray_straight_at_a_painting_reports_its_appearance_and_depth() {
    let objects = vec![
        furniture(names::Fridge, &[(5, 7)]),
        on_wall(names::Painting, (3, 1), Side::North),
    ];
    let sc = scene(&ROOM, objects);
    let dim = 8;
    let painting = appearance::instance_appearance(names::Painting, sc.seed, 1, dim);
    // One ray, exactly along the heading; then the default 16 rays, whose two
    // central ones (+-2.8 degrees) still hit the painting's face.
    for (rays, central) in [(1usize, vec![0usize]), (16, vec![7, 8])] {
        let cfg = WorldConfig {
            num_rays: rays,
            ..WorldConfig::v1()
        };
        let world = World::compile(&sc, &cfg).unwrap();
        let frame = world.frame(state(&world, (3, 4), N));
        assert_eq!(frame.len(), rays * (2 * dim + 1));
        for ray in central {
            let slot = &frame[ray * (2 * dim + 1)..(ray + 1) * (2 * dim + 1)];
            assert_eq!(
                &slot[..dim],
                &painting[..],
                "{rays} rays, ray {ray}: hit appearance"
            );
            assert!(
                slot[dim..2 * dim].iter().all(|v| *v == 0.0),
                "nothing on a wall"
            );
            // 3.5 cells = 0.875 m to the face, straight ahead; slightly more off-axis.
            let expected = 0.875
                / 5.0
                / (if rays == 1 {
                    1.0
                } else {
                    2.8125f32.to_radians().cos()
                });
            assert!(
                (slot[2 * dim] - expected).abs() < 1e-5,
                "depth {}",
                slot[2 * dim]
            );
        }
    }
}

#[test]
fn furniture_rays_report_the_item_on_the_cell() {
    let objects = vec![
        furniture(names::TableTop, &[(2, 2), (3, 2), (4, 2)]),
        on_surface(names::Mug, (3, 2)),
    ];
    let sc = scene(&ROOM, objects);
    let cfg = WorldConfig {
        num_rays: 1,
        ..WorldConfig::v1()
    };
    let world = World::compile(&sc, &cfg).unwrap();
    let frame = world.frame(state(&world, (3, 5), N));
    let dim = cfg.appearance_dim;
    assert_eq!(
        &frame[..dim],
        &appearance::instance_appearance(names::TableTop, 7, 0, dim)[..]
    );
    assert_eq!(
        &frame[dim..2 * dim],
        &appearance::instance_appearance(names::Mug, 7, 1, dim)[..]
    );
    assert!((frame[2 * dim] - 0.625 / 5.0).abs() < 1e-6);
    // Facing south, the ray hits the bare south wall: Wall prototype, no item.
    let frame = world.frame(state(&world, (3, 5), S));
    assert_eq!(&frame[..dim], &appearance::prototype(names::Wall, dim)[..]);
    assert!(frame[dim..2 * dim].iter().all(|v| *v == 0.0));
    assert!((frame[2 * dim] - 0.625 / 5.0).abs() < 1e-6);
}

#[test]
fn rays_beyond_range_see_nothing() {
    let cfg = WorldConfig {
        ray_range_m: 0.5,
        num_rays: 1,
        ..WorldConfig::default()
    };
    let world = World::compile(&scene(&ROOM, vec![]), &cfg).unwrap();
    let frame = world.frame(state(&world, (3, 5), N));
    assert!(frame[..16].iter().all(|v| *v == 0.0));
    assert_eq!(frame[16], 1.0);
}

#[test]
fn detector_responds_to_what_is_in_front() {
    let world = compile(&scene(&ROOM, vec![furniture(names::Fridge, &[(3, 1)])]));
    let fridge = detector_classes()
        .position(|(c, _)| c == names::Fridge)
        .unwrap();
    let facing = world.detector_base(state(&world, (3, 2), N));
    let away = world.detector_base(state(&world, (3, 2), S));
    assert_eq!(facing.len(), world.num_detectors());
    assert!(
        facing[fridge] > 0.8,
        "fridge score facing it: {}",
        facing[fridge]
    );
    assert!(
        away[fridge] < 0.05,
        "fridge score facing away: {}",
        away[fridge]
    );
    assert!(facing.iter().chain(away).all(|v| (0.0..=1.0).contains(v)));
    // A class of another family barely responds.
    let laptop = detector_classes()
        .position(|(c, _)| c == names::Laptop)
        .unwrap();
    assert!(
        facing[laptop] < 0.5,
        "laptop score facing a fridge: {}",
        facing[laptop]
    );
}

#[test]
fn compiling_is_deterministic() {
    let sc = scene(
        &ROOM,
        vec![
            furniture(names::Fridge, &[(3, 1)]),
            on_wall(names::Painting, (1, 4), Side::West),
        ],
    );
    let (a, b) = (compile(&sc), compile(&sc));
    for s in 0..a.num_states() {
        assert_eq!(a.frame(s), b.frame(s));
        assert_eq!(a.detector_base(s), b.detector_base(s));
        assert_eq!(a.visible_mask(s), b.visible_mask(s));
    }
}

#[test]
fn every_generated_benchmark_scene_compiles_with_usable_tables() {
    use sim::generator::{DEFAULT_WORLD_SEED, Split, generate_scene};
    for room in RoomType::ALL {
        let mut total_l = 0u64;
        let mut episodes = 0u64;
        for split in Split::ALL {
            for index in split.indices() {
                let sc = generate_scene(room, index, DEFAULT_WORLD_SEED);
                let world = World::compile(&sc, &WorldConfig::default())
                    .unwrap_or_else(|e| panic!("{room} scene {index}: {e}"));
                let v1 = World::compile(&sc, &WorldConfig::v1()).unwrap();
                let minimum = V2_MIN_START_ACTIONS.of(room);
                let mut targets_with_starts = 0;
                for &target in world.categories_present() {
                    // World v1 has a start for every present category; v2 keeps those
                    // at least the minimum away, which some categories lack.
                    assert!(
                        !v1.start_states(target).is_empty(),
                        "{room} {index}: {target} has no start"
                    );
                    let starts = world.start_states(target);
                    targets_with_starts += usize::from(!starts.is_empty());
                    for &s in starts {
                        assert!(
                            world.shortest_path_len(s as usize, target, false).unwrap() >= minimum
                        );
                        let l = world.shortest_path_len(s as usize, target, true).unwrap();
                        assert!(l >= 2, "a start state needs a move and a Stop");
                        total_l += u64::from(l);
                        episodes += 1;
                    }
                }
                assert!(
                    targets_with_starts > 0,
                    "{room} {index}: no target has a start"
                );
            }
        }
        let mean_l = total_l as f64 / episodes as f64;
        eprintln!("{room}: mean shortest path with stop {mean_l:.1}");
        // Episodes must be solvable well within the step limit on average.
        assert!(
            mean_l < f64::from(room.step_limit()) / 4.0,
            "{room}: mean L {mean_l}"
        );
    }
}

/// A 3-wide corridor 15 cells (3.75 m) long, a table with a mug at its north end.
const CORRIDOR: [&str; 17] = [
    "#####", "#...#", "#...#", "#...#", "#...#", "#...#", "#...#", "#...#", "#...#", "#...#",
    "#...#", "#...#", "#...#", "#...#", "#...#", "#...#", "#####",
];

#[test]
fn world_v2_recognises_small_objects_up_close_and_furniture_farther() {
    let sc = scene(
        &CORRIDOR,
        vec![
            furniture(names::TableTop, &[(2, 1)]),
            on_surface(names::Mug, (2, 1)),
        ],
    );
    let cfg = WorldConfig {
        num_rays: 1,
        ..WorldConfig::default()
    };
    let world = World::compile(&sc, &cfg).unwrap();
    let dim = cfg.appearance_dim;
    let model = cfg.appearance;
    let table = model.instance(names::TableTop, sc.seed, 0, dim);
    let mug = model.instance(names::Mug, sc.seed, 1, dim);
    let mug_detector = detector_classes()
        .position(|(c, _)| c == names::Mug)
        .expect("a mug detector");
    // The eye is at the cell centre: the table's face is y - 1.5 cells away.
    let view = |y: u16| {
        let state = state(&world, (2, y), N);
        (
            world.frame(state).to_vec(),
            world.detector_base(state)[mug_detector],
        )
    };

    // 5.5 cells = 1.375 m: both recognised.
    let (near, near_mug) = view(7);
    assert_eq!(&near[..dim], &table[..]);
    assert_eq!(&near[dim..2 * dim], &mug[..]);
    assert!(near_mug > 0.5, "mug detector up close: {near_mug}");

    // 7.5 cells = 1.875 m: beyond the mug's 1.5 m, within the table's 3 m.
    let (middle, middle_mug) = view(9);
    assert_eq!(&middle[..dim], &table[..]);
    assert!(middle[dim..2 * dim].iter().all(|v| *v == 0.0), "{middle:?}");
    assert!(middle_mug < 0.1, "mug detector beyond range: {middle_mug}");

    // 13.5 cells = 3.375 m: the table shows only its family; depth stays exact.
    let (far, _) = view(15);
    let family = model.family_mean(names::TableTop.info().family, dim);
    assert_eq!(&far[..dim], &family[..]);
    assert_ne!(&far[..dim], &table[..]);
    assert!((far[2 * dim] - 13.5 * 0.25 / cfg.ray_range_m).abs() < 1e-6);

    // World v1 recognises both at any range.
    let v1 = WorldConfig {
        num_rays: 1,
        ..WorldConfig::v1()
    };
    let world = World::compile(&sc, &v1).unwrap();
    let frame = world.frame(state(&world, (2, 15), N));
    assert_eq!(
        &frame[dim..2 * dim],
        &appearance::instance_appearance(names::Mug, sc.seed, 1, dim)[..]
    );
}

#[test]
fn world_v2_starts_are_at_least_the_minimum_distance_away() {
    let sc =
        sim::generator::generate_scene(RoomType::Kitchen, 1, sim::generator::DEFAULT_WORLD_SEED);
    let minimum = V2_MIN_START_ACTIONS.of(RoomType::Kitchen);
    let v2 = World::compile(&sc, &WorldConfig::default()).unwrap();
    let v1 = World::compile(&sc, &WorldConfig::v1()).unwrap();
    let mut closer_in_v1 = 0;
    for &class in v2.categories_present() {
        for &start in v2.start_states(class) {
            let length = v2.shortest_path_len(start as usize, class, false).unwrap();
            assert!(length >= minimum, "{class}: start {start} at {length}");
        }
        closer_in_v1 += v1
            .start_states(class)
            .iter()
            .filter(|&&s| v1.shortest_path_len(s as usize, class, false).unwrap() < minimum)
            .count();
    }
    assert!(closer_in_v1 > 0, "v1 starts include closer ones");
}

#[test]
fn curriculum_starts_add_exactly_the_closer_states_a_reduced_minimum_allows() {
    let sc =
        sim::generator::generate_scene(RoomType::Kitchen, 2, sim::generator::DEFAULT_WORLD_SEED);
    let minimum = V2_MIN_START_ACTIONS.of(RoomType::Kitchen);
    let world = World::compile(&sc, &WorldConfig::default()).unwrap();
    let mut added_any = false;
    for &class in world.categories_present() {
        let length = |s: u32| world.shortest_path_len(s as usize, class, false).unwrap();
        assert!(world.closer_start_states(class, minimum).is_empty());
        for floor in 1..minimum {
            let closer = world.closer_start_states(class, floor);
            assert!(
                closer
                    .iter()
                    .all(|&s| (floor..minimum).contains(&length(s)))
            );
            let mut union: Vec<u32> = world
                .start_states(class)
                .iter()
                .chain(closer)
                .copied()
                .collect();
            union.sort_unstable();
            assert_eq!(
                union,
                world.start_states_at_least(class, floor),
                "{class} >= {floor}"
            );
            added_any |= !closer.is_empty();
        }
    }
    assert!(
        added_any,
        "a kitchen has poses closer than {minimum} actions"
    );
}

#[test]
fn a_reset_at_the_worlds_minimum_is_a_plain_reset() {
    use rand::SeedableRng;
    let sc =
        sim::generator::generate_scene(RoomType::Kitchen, 2, sim::generator::DEFAULT_WORLD_SEED);
    let world = std::sync::Arc::new(World::compile(&sc, &WorldConfig::default()).unwrap());
    let cfg = sim::env::EnvConfig {
        with_stop: false,
        ..sim::env::EnvConfig::default()
    };
    let minimum = V2_MIN_START_ACTIONS.of(RoomType::Kitchen);
    let target = world.categories_present()[0];
    let (mut plain, mut floored) = (sim::env::Env::new(&cfg, 3), sim::env::Env::new(&cfg, 3));
    let mut rng_plain = rand::rngs::SmallRng::seed_from_u64(9);
    let mut rng_floored = rand::rngs::SmallRng::seed_from_u64(9);
    for _ in 0..50 {
        plain.reset(world.clone(), target, &mut rng_plain).unwrap();
        floored
            .reset_with_minimum(world.clone(), target, minimum, &mut rng_floored)
            .unwrap();
        assert_eq!(plain.pose(), floored.pose());
    }
    let mut starts_closer = 0;
    for _ in 0..200 {
        floored
            .reset_with_minimum(world.clone(), target, 1, &mut rng_floored)
            .unwrap();
        let shortest = floored.shortest_path_len();
        assert!(shortest >= 1);
        starts_closer += usize::from(shortest < minimum);
    }
    assert!(
        starts_closer > 0,
        "a minimum of 1 starts some episodes closer"
    );
}

#[test]
fn world_v2_appearances_follow_the_world_seed() {
    let (a, b) = (WorldConfig::v2(1).appearance, WorldConfig::v2(2).appearance);
    assert_ne!(a.prototype(names::Mug, 8), b.prototype(names::Mug, 8));
    assert_eq!(
        a.prototype(names::Mug, 8),
        WorldConfig::v2(1).appearance.prototype(names::Mug, 8)
    );
}

#[test]
fn check_finds_exactly_the_errors_compile_reports() {
    let pocket = ["#######", "#...#.#", "#...#.#", "#...#.#", "#######"];
    let mut ragged = scene(&ROOM, vec![]);
    ragged.footprint[2].push('.');
    let mut cases = vec![
        scene(&ROOM, vec![furniture(names::Fridge, &[(3, 1)])]),
        scene(&pocket, vec![furniture(names::Fridge, &[(5, 2)])]),
        scene(&ROOM, vec![furniture(names::Fridge, &[(30, 2)])]),
        ragged,
        scene(&["###", "###", "###"], vec![]),
    ];
    cases.extend((1..=5).map(|i| sim::generator::generate_scene(RoomType::Bedroom, i, 1)));
    let bad_config = WorldConfig {
        fov_deg: 0.0,
        ..WorldConfig::default()
    };
    for cfg in [WorldConfig::default(), WorldConfig::v1(), bad_config] {
        for case in &cases {
            let compiled = World::compile(case, &cfg).err().map(|e| e.to_string());
            let checked = World::check(case, &cfg).err().map(|e| e.to_string());
            assert_eq!(checked, compiled, "scene {:?}", case.footprint);
        }
    }
}

/// The value domain receivers enforce (`sim::env::OBSERVATION_BOUND`) holds for every
/// state of every world definition: frames, detector scores and their geometry.
#[test]
fn every_observation_float_lies_within_the_documented_bound() {
    use sim::env::OBSERVATION_BOUND;
    use sim::generator::{DEFAULT_WORLD_SEED, Split, generate_scene_in};
    let bound = OBSERVATION_BOUND;
    for config in [
        WorldConfig::v1(),
        WorldConfig::v2(DEFAULT_WORLD_SEED),
        WorldConfig::anchor(DEFAULT_WORLD_SEED),
    ] {
        for room in [RoomType::Kitchen, RoomType::Bathroom] {
            for index in Split::Test.indices() {
                let sc = generate_scene_in(config.layout, room, index, DEFAULT_WORLD_SEED);
                let world = World::compile(&sc, &config).unwrap();
                let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
                for state in 0..world.num_states() {
                    for &v in world
                        .frame(state)
                        .iter()
                        .chain(world.detector_geometry(state))
                    {
                        min = min.min(v);
                        max = max.max(v);
                    }
                    assert!(
                        world
                            .detector_base(state)
                            .iter()
                            .all(|s| (0.0..=1.0).contains(s)),
                        "{:?} {room} {index}: a detector score outside [0, 1]",
                        config.version
                    );
                }
                assert!(
                    -bound <= min && max <= bound,
                    "{:?} {room} {index}: observations span [{min}, {max}]",
                    config.version
                );
            }
        }
    }
}
