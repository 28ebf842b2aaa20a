//! Scene files: JSON round trips through `save_scene` / `load_scene`, and every
//! validation error produced by a small hand-edited scene, with a message that
//! names the object, cell or class at fault.

use sim::catalog::names;
use sim::generator::{DEFAULT_WORLD_SEED, generate_scene};
use sim::scene::{Cell, Object, Placement, Scene, Side};
use sim::validate::{load_scene, parse_scene, save_scene, validate};
use sim::{RoomType, SceneError};
use std::path::Path;

/// A 5 x 4 room: a two-cell TableTop in the north-west corner with a Mug on it,
/// a Window on the north wall and a Door on the south wall.
const BASE: &str = r#"{
  "room": "Kitchen", "index": 0, "seed": 7, "width": 5, "height": 4,
  "footprint": [".....", ".....", ".....", "....."],
  "objects": [
    {"class": "TableTop", "placement": {"furniture": {"cells": [[0, 0], [1, 0]]}}},
    {"class": "Mug", "placement": {"surface": {"cell": [0, 0]}}},
    {"class": "Window", "placement": {"wall": {"cell": [3, 0], "side": "North"}}},
    {"class": "Door", "placement": {"wall": {"cell": [2, 3], "side": "South"}}}
  ]
}"#;

fn base() -> Scene {
    parse_scene(BASE, Path::new("base.json")).expect("the base scene is valid")
}

/// A fresh directory of its own, removed when the guard drops (pass or fail).
fn temp_dir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-{tag}-"))
        .tempdir()
        .unwrap()
}

fn variant_name(err: &SceneError) -> String {
    let debug = format!("{err:?}");
    debug
        .split(|c: char| !c.is_alphanumeric())
        .next()
        .unwrap_or_default()
        .to_string()
}

/// Applies `edit` to the base scene, validates it, and checks that the error is
/// `variant` and that its message mentions every word of `mentions`.
fn check(edit: impl FnOnce(&mut Scene), variant: &str, mentions: &[&str]) {
    let mut scene = base();
    edit(&mut scene);
    let err = validate(&scene).expect_err(&format!("expected {variant}"));
    assert_eq!(variant_name(&err), variant, "got {err:?}");
    let message = err.to_string();
    for word in mentions {
        assert!(
            message.contains(word),
            "{variant}: message {message:?} does not mention {word:?}"
        );
    }
    // The same scene written to JSON and parsed back fails the same way.
    let json = serde_json::to_string(&scene).unwrap();
    let reparsed = parse_scene(&json, Path::new("edited.json")).unwrap_err();
    assert_eq!(variant_name(&reparsed), variant);
}

fn push(scene: &mut Scene, class: sim::Class, placement: Placement) {
    scene.objects.push(Object { class, placement });
}

fn cells(list: &[[u16; 2]]) -> Vec<Cell> {
    list.iter().map(|&c| Cell::from(c)).collect()
}

#[test]
fn base_scene_is_valid_and_generated_scenes_parse_back() {
    validate(&base()).unwrap();
    let scene = generate_scene(RoomType::Kitchen, 3, DEFAULT_WORLD_SEED);
    let json = serde_json::to_string_pretty(&scene).unwrap();
    assert_eq!(parse_scene(&json, Path::new("k3.json")).unwrap(), scene);
}

#[test]
fn footprint_errors() {
    check(|s| s.width = 2, "Footprint", &["2 x 4", "3..=64"]);
    check(|s| s.height = 65, "Footprint", &["5 x 65"]);
    check(
        |s| s.footprint.pop().map(|_| ()).unwrap(),
        "Footprint",
        &["3 footprint rows", "height 4"],
    );
    check(
        |s| s.footprint[2] = "....".into(),
        "Footprint",
        &["row 2", "4 characters", "width 5"],
    );
    check(
        |s| s.footprint[1] = "..x..".into(),
        "Footprint",
        &["row 1 column 2", "'x'"],
    );
}

#[test]
fn no_floor() {
    check(
        |s| {
            s.footprint = vec!["#####".into(); 4];
            s.objects.clear();
        },
        "NoFloor",
        &["no floor"],
    );
}

#[test]
fn off_grid() {
    check(
        |s| {
            s.objects[1].placement = Placement::Surface {
                cell: Cell::new(5, 1),
            }
        },
        "OffGrid",
        &["#1", "Mug", "(5, 1)"],
    );
}

#[test]
fn outside_room() {
    check(
        |s| {
            s.footprint[3] = "##...".into();
            s.objects[0].placement = Placement::Furniture {
                cells: cells(&[[0, 2], [0, 3]]),
            };
            s.objects.remove(1);
        },
        "OutsideRoom",
        &["#0", "TableTop", "(0, 3)"],
    );
}

#[test]
fn mount_not_allowed() {
    check(
        |s| {
            push(
                s,
                names::Fridge,
                Placement::Wall {
                    cell: Cell::new(4, 1),
                    side: Side::East,
                },
            )
        },
        "MountNotAllowed",
        &["#4", "Fridge", "Wall"],
    );
    check(
        |s| {
            push(
                s,
                names::Wall,
                Placement::Furniture {
                    cells: cells(&[[3, 2]]),
                },
            )
        },
        "MountNotAllowed",
        &["#4", "Wall", "Furniture"],
    );
}

#[test]
fn bad_furniture_shape() {
    check(
        |s| push(s, names::Fridge, Placement::Furniture { cells: vec![] }),
        "BadFurnitureShape",
        &["#4", "Fridge"],
    );
    // Diagonal cells are not 4-connected.
    check(
        |s| {
            push(
                s,
                names::Sofa,
                Placement::Furniture {
                    cells: cells(&[[2, 1], [3, 2]]),
                },
            )
        },
        "BadFurnitureShape",
        &["#4", "Sofa"],
    );
    check(
        |s| {
            push(
                s,
                names::Sofa,
                Placement::Furniture {
                    cells: cells(&[[2, 1], [2, 1]]),
                },
            )
        },
        "BadFurnitureShape",
        &["Sofa"],
    );
}

#[test]
fn overlap() {
    check(
        |s| {
            push(
                s,
                names::Fridge,
                Placement::Furniture {
                    cells: cells(&[[1, 1], [1, 0]]),
                },
            )
        },
        "Overlap",
        &["#0", "#4", "(1, 0)"],
    );
}

#[test]
fn not_on_wall() {
    check(
        |s| {
            s.objects[2].placement = Placement::Wall {
                cell: Cell::new(3, 1),
                side: Side::North,
            }
        },
        "NotOnWall",
        &["#2", "Window", "(3, 1)", "North"],
    );
}

#[test]
fn wall_face_taken() {
    check(
        |s| {
            push(
                s,
                names::Painting,
                Placement::Wall {
                    cell: Cell::new(3, 0),
                    side: Side::North,
                },
            )
        },
        "WallFaceTaken",
        &["#2", "#4", "(3, 0)", "North"],
    );
}

#[test]
fn not_on_surface() {
    // On bare floor.
    check(
        |s| {
            push(
                s,
                names::Apple,
                Placement::Surface {
                    cell: Cell::new(3, 2),
                },
            )
        },
        "NotOnSurface",
        &["#4", "Apple", "(3, 2)"],
    );
    // On furniture that is not a surface (a Fridge).
    check(
        |s| {
            push(
                s,
                names::Fridge,
                Placement::Furniture {
                    cells: cells(&[[4, 3]]),
                },
            );
            push(
                s,
                names::Apple,
                Placement::Surface {
                    cell: Cell::new(4, 3),
                },
            );
        },
        "NotOnSurface",
        &["#5", "Apple", "(4, 3)"],
    );
}

#[test]
fn surface_taken() {
    check(
        |s| {
            push(
                s,
                names::Apple,
                Placement::Surface {
                    cell: Cell::new(0, 0),
                },
            )
        },
        "SurfaceTaken",
        &["#1", "#4", "(0, 0)"],
    );
}

#[test]
fn the_first_problem_wins() {
    // An off-grid Mug (object #1) and an overlapping Fridge (#4): the per-object
    // check of #1 comes first.
    check(
        |s| {
            s.objects[1].placement = Placement::Surface {
                cell: Cell::new(9, 9),
            };
            push(
                s,
                names::Fridge,
                Placement::Furniture {
                    cells: cells(&[[0, 0]]),
                },
            );
        },
        "OffGrid",
        &["Mug"],
    );
}

#[test]
fn malformed_json_and_unknown_class_name() {
    let err = parse_scene("{\"room\": \"Kitchen\",", Path::new("broken.json")).unwrap_err();
    assert_eq!(variant_name(&err), "Json");
    assert!(err.to_string().contains("broken.json"), "{err}");

    let spoon = BASE.replace("\"Mug\"", "\"Spoon\"");
    let err = parse_scene(&spoon, Path::new("spoon.json")).unwrap_err();
    assert_eq!(variant_name(&err), "Json");
    assert!(err.to_string().contains("Spoon"), "{err}");
    assert!(err.to_string().contains("spoon.json"), "{err}");

    let missing_field = BASE.replace("\"seed\": 7,", "");
    let err = parse_scene(&missing_field, Path::new("m.json")).unwrap_err();
    assert!(err.to_string().contains("seed"), "{err}");
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let dir = temp_dir("missing");
    let path = dir.path().join("no-such-scene.json");
    let err = load_scene(&path).unwrap_err();
    match &err {
        SceneError::Io { path: reported, .. } => assert_eq!(reported, &path),
        other => panic!("expected Io, got {other:?}"),
    }
    assert!(err.to_string().contains("no-such-scene.json"));
}

#[test]
fn save_then_load_gives_the_same_scene() {
    let dir = temp_dir("roundtrip");
    for room in RoomType::ALL {
        let scene = generate_scene(room, 26, DEFAULT_WORLD_SEED);
        let path = dir.path().join(format!("{room}.json"));
        save_scene(&path, &scene).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("\n  \"room\""),
            "pretty-printed JSON expected"
        );
        assert_eq!(load_scene(&path).unwrap(), scene);
        // Saving again over the file replaces it.
        save_scene(&path, &scene).unwrap();
        assert_eq!(load_scene(&path).unwrap(), scene);
    }
    // Only the saved files remain: no temporary file is left behind.
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "bathroom.json",
            "bedroom.json",
            "kitchen.json",
            "living_room.json"
        ]
    );
}

#[test]
fn an_invalid_scene_is_not_saved() {
    let dir = temp_dir("invalid");
    let path = dir.path().join("bad.json");
    let mut scene = base();
    scene.objects[1].placement = Placement::Surface {
        cell: Cell::new(3, 3),
    };
    let err = save_scene(&path, &scene).unwrap_err();
    assert_eq!(variant_name(&err), "NotOnSurface");
    assert!(!path.exists());
}

#[test]
fn saving_into_a_missing_directory_is_an_io_error() {
    let dir = temp_dir("nodir");
    let path = dir.path().join("absent").join("scene.json");
    let err = save_scene(&path, &base()).unwrap_err();
    match &err {
        SceneError::Io { path: reported, .. } => assert_eq!(reported, &path),
        other => panic!("expected Io, got {other:?}"),
    }
}
