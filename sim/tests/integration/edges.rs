//! The world's edges as they are today (`sim::edges`, `sim edges`; issue 40, item 6),
//! in the frozen worlds v2, anchor, anchor-spread and anchor-spread-bathroom, over
//! every scene (1-30) and every pose of the reachable region:
//!
//! - small targets are recognised by a ray's hit distance (to where the ray enters the
//!   object's cell or meets its wall face), so their cell centre or anchor can be
//!   farther than the recognition range: the largest eye-to-anchor distance measured is
//!   the one the grid's geometry allows, and in the anchor worlds, whose range equals
//!   the success distance, a good share of recognised (pose, target) pairs is not yet
//!   visible by the success rule;
//! - a wall object beyond the recognition range reads exactly as a bare wall in the
//!   frame when it hangs on a wall face (but the bare wall raises detector scores the
//!   blurred object does not), while one hanging from a furniture cell (a painting
//!   above a sofa) fills the item part with the Wall prototype where a bare furniture
//!   cell reads zeros, so its presence shows from across the room.
//!
//! A change to recognition, to the blurred views or to the success rule changes these
//! figures and fails here.

use sim::RoomType;
use sim::edges::{RoomEdges, SCENES, SmallKind, measure_room};
use sim::generator::DEFAULT_WORLD_SEED;
use sim::world::{WorldConfig, WorldVersion};

fn measure(version: WorldVersion, room: RoomType) -> RoomEdges {
    let cfg = WorldConfig::of_version(version, DEFAULT_WORLD_SEED);
    measure_room(room, &cfg, DEFAULT_WORLD_SEED, SCENES).unwrap()
}

/// The largest eye-to-anchor distance, metres, of a small object of `kind` whose cell
/// (or, for a wall face, the face) has a point within `range_m` of the eye: a ray
/// must reach that point to recognise it. Offsets are in cells from the eye's cell;
/// the eye is at its cell's centre.
fn geometric_bound(range_m: f64, kind: SmallKind) -> f64 {
    let range = range_m / 0.25;
    let norm = |x: f64, y: f64| (x * x + y * y).sqrt();
    let near = |d: f64| (d - 0.5).max(0.0);
    let mut best: f64 = 0.0;
    for dx in 0..12 {
        for dy in 0..12 {
            let (x, y) = (f64::from(dx), f64::from(dy));
            let anchor = match kind {
                // The cell is entered within range; the anchor is its centre.
                SmallKind::Surface if norm(near(x), near(y)) <= range => norm(x, y),
                // The cell is entered within range; the anchor is the midpoint of one
                // of its faces, the farthest at most.
                SmallKind::WallOverFurniture if norm(near(x), near(y)) <= range => {
                    norm(x + 0.5, y).max(norm(x, y + 0.5))
                }
                // The far face of a floor cell (the wall beyond it) is met within
                // range; the anchor is its midpoint.
                SmallKind::WallFace if norm(near(x), y + 0.5) <= range => norm(x, y + 0.5),
                _ => continue,
            };
            best = best.max(anchor);
        }
    }
    best * 0.25
}

/// What holds in every room of every frozen world with a recognition range.
fn assert_common(edges: &RoomEdges) {
    let name = format!("{} {}", edges.world, edges.room);
    assert!(edges.checks.all_zero(), "{name}: {:?}", edges.checks);
    assert_eq!(edges.scenes, 30, "{name}");
    let range = f64::from(
        edges
            .small_recognition_m
            .expect("a frozen world with a range"),
    );
    let a = &edges.recognition;
    // Recognition measures the ray's hit distance: never beyond the range, and the
    // rays come within 5 cm of it.
    assert!(
        a.max_ray_m <= range && a.max_ray_m > range - 0.05,
        "{name}: max ray {}",
        a.max_ray_m
    );
    for (kind, k) in &edges.recognition_by_kind {
        let bound = geometric_bound(range, *kind);
        assert!(
            k.max_success_m <= bound + 1e-9,
            "{name} {kind:?}: {} beyond the geometric bound {bound}",
            k.max_success_m
        );
        assert!(k.not_visible <= k.recognised_pairs, "{name} {kind:?}");
        assert_eq!(
            k.not_visible,
            k.not_visible_beyond_success + k.not_visible_outside_fov + k.not_visible_occluded,
            "{name} {kind:?}"
        );
    }
    // Every room has surface targets, recognised as far as the geometry allows.
    let surface = &edges.recognition_by_kind[0];
    assert_eq!(surface.0, SmallKind::Surface);
    let bound = geometric_bound(range, SmallKind::Surface);
    assert!(
        (surface.1.max_success_m - bound).abs() < 1e-9,
        "{name}: surface targets recognised up to {} m, the geometry gives {bound}",
        surface.1.max_success_m
    );
    assert_eq!(surface.1.max_centre_m, surface.1.max_success_m, "{name}");
    // Some recognised targets are not yet visible.
    assert!(
        a.not_visible_share() > 0.15 && a.not_visible_beyond_success > 0,
        "{name}: {a:?}"
    );
    // A wall object beyond range on a wall face: the frame reads bare wall, the
    // detector readings do not always.
    let face = &edges.wall_face_beyond;
    assert!(face.rays > 0, "{name}");
    assert_eq!(face.slot_differs, 0, "{name}: {face:?}");
    assert!(face.detector_differs > 0, "{name}: {face:?}");
    // A wall object beyond range over a furniture cell: every such ray shows it.
    let over = &edges.wall_over_furniture_beyond;
    assert!(over.rays > 0, "{name}");
    assert_eq!(over.slot_differs, over.rays, "{name}: {over:?}");
    assert_eq!(over.detector_differs, 0, "{name}: {over:?}");
}

/// Where wall targets hang over furniture and are recognised, they are recognised up
/// to the geometric bound of that kind.
fn assert_wall_over_furniture_at_bound(edges: &RoomEdges) {
    let range = f64::from(edges.small_recognition_m.unwrap());
    let (kind, over) = &edges.recognition_by_kind[2];
    assert_eq!(*kind, SmallKind::WallOverFurniture);
    let bound = geometric_bound(range, *kind);
    assert!(
        (over.max_success_m - bound).abs() < 1e-9,
        "{} {}: {} vs {bound}",
        edges.world,
        edges.room,
        over.max_success_m
    );
}

#[test]
fn geometric_bounds_are_the_grid_distances() {
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    // Range 4 cells: a surface cell at (4, 2) is entered within range, its centre is
    // sqrt(20) cells away; the far face of the floor cell at (4, 1) is met within
    // range at (3.5, 1.5), its midpoint is at (4, 1.5) (not reached by any wall target
    // of the frozen worlds: their largest is 1.008 m, the cell at (2, 3)); a face of
    // the cell at (4, 2) at (4.5, 2).
    assert!(close(
        geometric_bound(1.0, SmallKind::Surface),
        20f64.sqrt() / 4.0
    ));
    assert!(close(
        geometric_bound(1.0, SmallKind::WallFace),
        18.25f64.sqrt() / 4.0
    ));
    assert!(close(
        geometric_bound(1.0, SmallKind::WallOverFurniture),
        24.25f64.sqrt() / 4.0
    ));
    // Range 6 cells (world v2): (5, 4) and (5.5, 4).
    assert!(close(
        geometric_bound(1.5, SmallKind::Surface),
        41f64.sqrt() / 4.0
    ));
    assert!(close(
        geometric_bound(1.5, SmallKind::WallOverFurniture),
        46.25f64.sqrt() / 4.0
    ));
}

#[test]
fn anchor_spread_recognises_small_targets_beyond_the_success_distance() {
    let rooms: Vec<RoomEdges> = RoomType::ALL
        .iter()
        .map(|room| measure(WorldVersion::AnchorSpread, *room))
        .collect();
    for edges in &rooms {
        assert_common(edges);
        assert_eq!(edges.success_m, 1.0);
        assert_eq!(edges.small_recognition_m, Some(1.0));
        if matches!(edges.room, RoomType::LivingRoom | RoomType::Bedroom) {
            assert_wall_over_furniture_at_bound(edges);
        }
    }
    // The positive control's room, figure for figure.
    let kitchen = &rooms[0];
    assert_eq!(kitchen.room, RoomType::Kitchen);
    let a = &kitchen.recognition;
    assert_eq!(
        (a.objects, a.recognised_objects, a.recognised_pairs),
        (253, 253, 17746)
    );
    assert_eq!(
        (
            a.not_visible,
            a.not_visible_beyond_success,
            a.not_visible_outside_fov,
            a.not_visible_occluded
        ),
        (5496, 3702, 0, 1794)
    );
    // Recognised at most 3 actions before the target is visible, never from a start.
    assert_eq!((a.max_actions_to_success, a.recognised_at_starts), (3, 0));
    assert!((a.max_ray_m - 0.968).abs() < 5e-4, "{}", a.max_ray_m);
    // No wall targets in the spread kitchen; its wall objects (Window, Blinds, Door)
    // over a counter show from up to 4.65 m.
    assert_eq!(kitchen.recognition_by_kind[1].1.objects, 0);
    assert_eq!(kitchen.recognition_by_kind[2].1.objects, 0);
    let over = &kitchen.wall_over_furniture_beyond;
    assert_eq!(
        (over.rays, over.objects_told_apart, over.novel_told_apart),
        (1024, 4, 0)
    );
}

#[test]
fn the_spread_bathroom_and_the_anchor_kitchen_have_the_same_edges() {
    let bathroom = measure(WorldVersion::AnchorSpreadBathroom, RoomType::Bathroom);
    assert_common(&bathroom);
    assert_wall_over_furniture_at_bound(&bathroom);
    let a = &bathroom.recognition;
    assert_eq!(
        (a.objects, a.recognised_objects, a.recognised_pairs),
        (311, 308, 16779)
    );
    assert_eq!(
        (
            a.not_visible,
            a.not_visible_beyond_success,
            a.not_visible_outside_fov,
            a.not_visible_occluded
        ),
        (3405, 2592, 67, 746)
    );
    assert_eq!((a.max_actions_to_success, a.recognised_at_starts), (5, 0));
    // The novel Towel hangs over furniture in training scene 8 and test scene 29: there
    // its presence shows in the item part beyond the recognition range.
    let over = &bathroom.wall_over_furniture_beyond;
    assert_eq!(over.novel_told_apart_scenes, vec![8, 29]);
    assert_eq!(over.told_apart_by_class.get("Towel"), Some(&2));

    let kitchen = measure(WorldVersion::Anchor, RoomType::Kitchen);
    assert_common(&kitchen);
    let a = &kitchen.recognition;
    assert_eq!((a.recognised_pairs, a.not_visible), (11114, 3960));
    assert_eq!((a.max_actions_to_success, a.recognised_at_starts), (3, 0));
}

#[test]
fn world_v2_shows_wall_objects_over_furniture_from_afar() {
    for room in RoomType::ALL {
        let edges = measure(WorldVersion::V2, room);
        assert_common(&edges);
        assert_eq!(edges.small_recognition_m, Some(1.5));
        if room != RoomType::Kitchen {
            assert_wall_over_furniture_at_bound(&edges);
        }
        let over = &edges.wall_over_furniture_beyond;
        let novel = |class: &str| over.told_apart_by_class.get(class).copied();
        match room {
            // The novel Painting and Mirror, whose presence shows from afar.
            RoomType::LivingRoom => {
                assert_eq!((novel("Painting"), over.novel_told_apart), (Some(12), 12));
                assert!(over.max_slot_differs_m > 4.5, "{over:?}");
            }
            RoomType::Bedroom => assert_eq!((novel("Mirror"), over.novel_told_apart), (Some(6), 6)),
            RoomType::Bathroom => assert_eq!((novel("Towel"), over.novel_told_apart), (Some(3), 3)),
            RoomType::Kitchen => assert_eq!(over.novel_told_apart, 0),
        }
    }
}

#[test]
fn sim_edges_prints_the_tables_and_its_json_matches_the_library() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
            .args(args)
            .output()
            .expect("the sim binary runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let text = run(&["edges", "--worlds", "anchor-spread"]);
    assert!(
        text.contains("world anchor-spread, seed 20190506"),
        "{text}"
    );
    assert!(
        text.contains("every slot and detector reading is explained"),
        "{text}"
    );
    let kitchen = text
        .lines()
        .find(|l| l.starts_with("kitchen") && l.contains("17746"))
        .unwrap_or_else(|| panic!("no kitchen row in\n{text}"));
    assert!(
        kitchen.contains("1.118") && kitchen.contains("31.0%"),
        "{kitchen}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&run(&["edges", "--worlds", "anchor-spread", "--json"])).unwrap();
    let rooms = json.as_array().unwrap();
    assert_eq!(rooms.len(), 4);
    assert_eq!(rooms[0]["room"], "Kitchen");
    assert_eq!(rooms[0]["recognition"]["recognised_pairs"], 17746);
    assert_eq!(rooms[0]["recognition"]["not_visible"], 5496);
}
