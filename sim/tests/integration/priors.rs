//! Placement priors: the tables are consistent with the catalog, and the generated
//! scenes follow them statistically.
//!
//! Each statistical check measures a relation (a Mug near the CoffeeMachine or the
//! Sink, a Pan on a StoveBurner, ...) over 100 scenes per room type (the 30
//! benchmark scenes and 70 prior-corpus scenes), in the scenes where the subject
//! and its anchors are present. It reports
//! - the scene rate: scenes where some instance of the subject satisfies it;
//! - the instance rate: instances that satisfy it;
//! - the baseline: the rate for a placement drawn uniformly among all the places
//!   the subject could have gone (every visible surface cell, or wall face).
//!
//! It asserts the scene rate is above a floor and the instance rate clearly above
//! the baseline, so placing objects at random would fail. Run with `--nocapture`
//! to see the figures.

use sim::catalog::names::*;
use sim::catalog::{CLASSES, Mount};
use sim::generator::{DEFAULT_WORLD_SEED, generate_scene, prior_corpus, reachable_floor_cells};
use sim::priors::PlacementLayout;
use sim::priors::{self, Spot};
use sim::scene::{Cell, Placement, Scene, Side};
use sim::{Class, RoomType};
use std::collections::{BTreeMap, BTreeSet};

// ---------------------------------------------------------------------------------
// Table consistency.
// ---------------------------------------------------------------------------------

#[test]
fn every_room_category_has_an_entry_with_allowed_mounts() {
    for room in RoomType::ALL {
        let table = priors::table(room);
        assert_eq!(table.room, room);
        let classes: BTreeSet<Class> = table.entries.iter().map(|e| e.class).collect();
        for class in room.all_categories() {
            assert!(classes.contains(&class), "{room}: no entry for {class}");
        }
        for entry in table.entries {
            let class = entry.class;
            assert!(
                entry.presence > 0.0 && entry.presence <= 1.0,
                "{room} {class}: presence {}",
                entry.presence
            );
            assert!(*entry.count.start() >= 1 && !entry.count.is_empty());
            assert!(!entry.spots.is_empty(), "{room} {class}: no spot");
            let furniture = entry.is_furniture();
            for spot in entry.spots {
                assert!(spot.weight > 0.0, "{room} {class}: weight {}", spot.weight);
                let mount = spot.spot.mount();
                assert!(
                    class.info().mounts.contains(&mount),
                    "{room}: {class} cannot be placed as {mount:?} ({:?})",
                    spot.spot
                );
                assert_eq!(
                    mount == Mount::Furniture,
                    furniture,
                    "{room} {class}: furniture and other spots mixed"
                );
                // Supports named by surface spots are surface classes.
                if let Spot::Surface { on }
                | Spot::SurfaceNear { on, .. }
                | Spot::SurfaceFacing { on, .. } = &spot.spot
                {
                    for support in *on {
                        assert!(
                            support.info().surface,
                            "{room} {class}: {support} is no surface"
                        );
                    }
                }
                // Anchors are placed by this table or are the Door.
                for anchor in spot.spot.referenced_classes() {
                    assert!(
                        anchor == Door || classes.contains(&anchor),
                        "{room} {class}: refers to {anchor}, which the table never places"
                    );
                }
            }
            // Small-object categories come 1 to 3 at a time (docs/WORLD.md, Placement priors).
            if entry.spots.iter().all(|s| s.spot.mount() == Mount::Surface) {
                assert!(*entry.count.end() <= 3, "{room} {class}: {:?}", entry.count);
            }
        }
        // Every room category is present with high probability: the chance that at
        // least one of its entries is present.
        for class in room.all_categories() {
            let absent: f64 = table
                .entries
                .iter()
                .filter(|e| e.class == class)
                .map(|e| 1.0 - e.presence)
                .product();
            assert!(
                1.0 - absent >= 0.8,
                "{room} {class}: presence {}",
                1.0 - absent
            );
        }
    }
    assert_eq!(CLASSES[Door.index()].name, "Door");
}

#[test]
fn facing_is_a_cone_in_front_of_the_wall() {
    // A face on the north wall at (5, 0) looks south (+y).
    let north = Side::North.delta();
    assert!(priors::facing((5, 0), north, (5, 4)));
    assert!(
        priors::facing((5, 0), north, (8, 3)),
        "45 degrees is inside"
    );
    assert!(!priors::facing((5, 0), north, (9, 3)), "beyond 45 degrees");
    assert!(!priors::facing((5, 0), north, (5, 1)), "too close");
    // The same target seen from an east-wall face at (9, 4) looking west.
    assert!(priors::facing((9, 4), Side::East.delta(), (5, 4)));
    assert!(
        !priors::facing((9, 4), Side::West.delta(), (5, 4)),
        "behind the wall"
    );
}

// ---------------------------------------------------------------------------------
// Statistics over generated scenes.
// ---------------------------------------------------------------------------------

fn scenes(room: RoomType) -> Vec<Scene> {
    let mut scenes: Vec<Scene> = (1..=30)
        .map(|i| generate_scene(room, i, DEFAULT_WORLD_SEED))
        .collect();
    scenes.extend(prior_corpus(
        PlacementLayout::Standard,
        room,
        70,
        DEFAULT_WORLD_SEED,
    ));
    scenes
}

/// One scene with lookup tables for the checks.
struct Analysed<'s> {
    scene: &'s Scene,
    furniture: BTreeMap<Cell, Class>,
    region: BTreeSet<Cell>,
}

impl<'s> Analysed<'s> {
    fn new(scene: &'s Scene) -> Analysed<'s> {
        let mut furniture = BTreeMap::new();
        for object in &scene.objects {
            if let Placement::Furniture { cells } = &object.placement {
                furniture.extend(cells.iter().map(|&c| (c, object.class)));
            }
        }
        let region = reachable_floor_cells(scene).into_iter().collect();
        Analysed {
            scene,
            furniture,
            region,
        }
    }

    fn has(&self, class: Class) -> bool {
        self.scene.objects.iter().any(|o| o.class == class)
    }

    fn placements(&self, class: Class) -> Vec<&'s Placement> {
        self.scene
            .objects
            .iter()
            .filter(|o| o.class == class)
            .map(|o| &o.placement)
            .collect()
    }

    /// Every cell of every instance of the classes (furniture: all cells; wall
    /// objects: the cell they hang from; small objects: their cell).
    fn anchor_cells(&self, classes: &[Class]) -> Vec<Cell> {
        self.scene
            .objects
            .iter()
            .filter(|o| classes.contains(&o.class))
            .flat_map(|o| match &o.placement {
                Placement::Furniture { cells } => cells.clone(),
                Placement::Wall { cell, .. } | Placement::Surface { cell } => vec![*cell],
            })
            .collect()
    }

    fn neighbours(&self, c: Cell) -> impl Iterator<Item = Cell> {
        let (w, h) = (self.scene.width, self.scene.height);
        Side::ALL.into_iter().filter_map(move |s| {
            let (dx, dy) = s.delta();
            c.offset(dx, dy, w, h)
        })
    }

    fn touches_region(&self, c: Cell) -> bool {
        self.neighbours(c).any(|n| self.region.contains(&n))
    }

    /// Where an object of `mount` kind could have gone: visible surface cells, or
    /// wall faces whose cell is in (or beside) the region.
    fn alternatives(&self, mount: Mount) -> Vec<Placement> {
        let scene = self.scene;
        let mut out = Vec::new();
        for y in 0..scene.height {
            for x in 0..scene.width {
                let cell = Cell::new(x, y);
                if !scene.is_inside(cell) {
                    continue;
                }
                match mount {
                    Mount::Surface => {
                        if self.furniture.get(&cell).is_some_and(|k| k.info().surface)
                            && self.touches_region(cell)
                        {
                            out.push(Placement::Surface { cell });
                        }
                    }
                    Mount::Wall => {
                        let seen = self.region.contains(&cell) || self.touches_region(cell);
                        for side in Side::ALL {
                            let (dx, dy) = side.delta();
                            let wall = cell
                                .offset(dx, dy, scene.width, scene.height)
                                .is_none_or(|n| !scene.is_inside(n));
                            if wall && seen {
                                out.push(Placement::Wall { cell, side });
                            }
                        }
                    }
                    Mount::Furniture => {}
                }
            }
        }
        out
    }
}

fn cell_of(placement: &Placement) -> Cell {
    match placement {
        Placement::Furniture { cells } => cells[0],
        Placement::Wall { cell, .. } | Placement::Surface { cell } => *cell,
    }
}

fn mount_of(placement: &Placement) -> Mount {
    match placement {
        Placement::Furniture { .. } => Mount::Furniture,
        Placement::Wall { .. } => Mount::Wall,
        Placement::Surface { .. } => Mount::Surface,
    }
}

fn chebyshev(a: Cell, b: Cell) -> u16 {
    a.x.abs_diff(b.x).max(a.y.abs_diff(b.y))
}

/// Within `within` cells of any anchor cell.
fn near(cells: &[Cell], c: Cell, within: u16) -> bool {
    cells.iter().any(|&a| chebyshev(a, c) <= within)
}

struct Measured {
    scenes: usize,
    scene_hits: usize,
    instances: usize,
    instance_hits: usize,
    baseline: f64,
}

impl Measured {
    fn scene_rate(&self) -> f64 {
        self.scene_hits as f64 / self.scenes.max(1) as f64
    }
    fn instance_rate(&self) -> f64 {
        self.instance_hits as f64 / self.instances.max(1) as f64
    }
}

/// Measures `relation` for `subject` over the scenes where it and every class of
/// `needs` are present.
fn measure(
    scenes: &[Scene],
    subject: Class,
    needs: &[Class],
    relation: impl Fn(&Analysed, &Placement) -> bool,
) -> Measured {
    let mut m = Measured {
        scenes: 0,
        scene_hits: 0,
        instances: 0,
        instance_hits: 0,
        baseline: 0.0,
    };
    for scene in scenes {
        let a = Analysed::new(scene);
        if !a.has(subject) || !needs.iter().all(|&n| a.has(n)) {
            continue;
        }
        let placed = a.placements(subject);
        let hits = placed.iter().filter(|p| relation(&a, p)).count();
        m.scenes += 1;
        m.scene_hits += usize::from(hits > 0);
        m.instances += placed.len();
        m.instance_hits += hits;
        let alternatives = a.alternatives(mount_of(placed[0]));
        let good = alternatives.iter().filter(|p| relation(&a, p)).count();
        m.baseline += good as f64 / alternatives.len().max(1) as f64;
    }
    m.baseline /= m.scenes.max(1) as f64;
    m
}

/// Measures and asserts: scene rate >= `min_scene_rate`, instance rate at least
/// `margin` above the random baseline, and enough scenes to judge.
fn check(room: RoomType, what: &str, m: Measured, min_scene_rate: f64, margin: f64) {
    println!(
        "{room:<12} {what:<58} scenes {:>3}  scene rate {:.2}  instance rate {:.2}  baseline {:.2}",
        m.scenes,
        m.scene_rate(),
        m.instance_rate(),
        m.baseline
    );
    assert!(
        m.scenes >= 40,
        "{room} {what}: only {} scenes to judge",
        m.scenes
    );
    assert!(
        m.scene_rate() >= min_scene_rate,
        "{room} {what}: scene rate {:.2} < {min_scene_rate}",
        m.scene_rate()
    );
    assert!(
        m.instance_rate() >= m.baseline + margin,
        "{room} {what}: instance rate {:.2} is not {margin} above the baseline {:.2}",
        m.instance_rate(),
        m.baseline
    );
}

/// The subject hangs on a face of (or sits on) furniture of these classes.
fn on_class(a: &Analysed, p: &Placement, classes: &[Class]) -> bool {
    a.furniture
        .get(&cell_of(p))
        .is_some_and(|k| classes.contains(k))
}

/// A wall object, or a small object against a wall, looks at one of `classes`.
fn faces(a: &Analysed, p: &Placement, classes: &[Class]) -> bool {
    let targets = a.anchor_cells(classes);
    let c = cell_of(p);
    let sides: Vec<Side> = match p {
        Placement::Wall { side, .. } => vec![*side],
        _ => Side::ALL
            .into_iter()
            .filter(|s| {
                let (dx, dy) = s.delta();
                c.offset(dx, dy, a.scene.width, a.scene.height)
                    .is_none_or(|n| !a.scene.is_inside(n))
            })
            .collect(),
    };
    sides.iter().any(|s| {
        targets.iter().any(|t| {
            priors::facing(
                (c.x as i32, c.y as i32),
                s.delta(),
                (t.x as i32, t.y as i32),
            )
        })
    })
}

#[test]
fn kitchen_priors_hold() {
    let room = RoomType::Kitchen;
    let scenes = scenes(room);
    let near_of = |classes: &'static [Class], within: u16| {
        move |a: &Analysed, p: &Placement| near(&a.anchor_cells(classes), cell_of(p), within)
    };
    check(
        room,
        "Mug within 1 m (4 cells) of the CoffeeMachine or Sink",
        measure(
            &scenes,
            Mug,
            &[CoffeeMachine, Sink],
            near_of(&[CoffeeMachine, Sink], 4),
        ),
        0.8,
        0.1,
    );
    check(
        room,
        "Mug next to the CoffeeMachine (1) or Sink (2)",
        measure(&scenes, Mug, &[CoffeeMachine, Sink], |a, p| {
            near(&a.anchor_cells(&[CoffeeMachine]), cell_of(p), 1)
                || near(&a.anchor_cells(&[Sink]), cell_of(p), 2)
        }),
        0.7,
        0.3,
    );
    check(
        room,
        "Pan on a StoveBurner",
        measure(&scenes, Pan, &[StoveBurner], |a, p| {
            on_class(a, p, &[StoveBurner])
        }),
        0.7,
        0.4,
    );
    check(
        room,
        "StoveKnob beside a StoveBurner",
        measure(
            &scenes,
            StoveKnob,
            &[StoveBurner],
            near_of(&[StoveBurner], 1),
        ),
        1.0,
        0.5,
    );
    check(
        room,
        "Toaster within 2 of the CoffeeMachine or StoveBurner",
        measure(
            &scenes,
            Toaster,
            &[CoffeeMachine, StoveBurner],
            near_of(&[CoffeeMachine, StoveBurner], 2),
        ),
        0.7,
        0.2,
    );
    check(
        room,
        "Microwave within 2 of the CoffeeMachine or StoveBurner",
        measure(
            &scenes,
            Microwave,
            &[CoffeeMachine, StoveBurner],
            near_of(&[CoffeeMachine, StoveBurner], 2),
        ),
        0.7,
        0.2,
    );
    check(
        room,
        "Apple within 3 of the Fridge or next to a Bowl",
        measure(&scenes, Apple, &[Fridge, Bowl], |a, p| {
            near(&a.anchor_cells(&[Fridge]), cell_of(p), 3)
                || near(&a.anchor_cells(&[Bowl]), cell_of(p), 1)
        }),
        0.6,
        0.15,
    );
    check(
        room,
        "Window above the Sink",
        measure(&scenes, Window, &[Sink], |a, p| on_class(a, p, &[Sink])),
        0.6,
        0.3,
    );
    check(
        room,
        "Blinds next to a Window",
        measure(&scenes, Blinds, &[Window], near_of(&[Window], 1)),
        1.0,
        0.5,
    );
    // The Fridge ends a counter run: it touches counter furniture.
    let mut fridge_scenes = 0;
    let mut at_counter = 0;
    for scene in &scenes {
        let a = Analysed::new(scene);
        let fridge = a.anchor_cells(&[Fridge]);
        if fridge.is_empty() {
            continue;
        }
        fridge_scenes += 1;
        let counter = [TableTop, Cabinet, Sink, StoveBurner];
        let touches = fridge.iter().any(|&c| {
            a.neighbours(c)
                .any(|n| a.furniture.get(&n).is_some_and(|k| counter.contains(k)))
        });
        at_counter += usize::from(touches);
    }
    println!("{room:<12} Fridge against a counter run: {at_counter} of {fridge_scenes}");
    assert!(at_counter * 10 >= fridge_scenes * 7);
}

#[test]
fn living_room_priors_hold() {
    let room = RoomType::LivingRoom;
    let scenes = scenes(room);
    check(
        room,
        "Painting near the Sofa (2), a PaintingHanger (1) or a Shelf (1)",
        measure(&scenes, Painting, &[Sofa], |a, p| {
            near(
                &a.anchor_cells(&[PaintingHanger, Shelf, Dresser]),
                cell_of(p),
                1,
            ) || near(&a.anchor_cells(&[Sofa]), cell_of(p), 2)
        }),
        0.85,
        0.3,
    );
    check(
        room,
        "Television facing the Sofa",
        measure(&scenes, Television, &[Sofa], |a, p| faces(a, p, &[Sofa])),
        0.8,
        0.3,
    );
    check(
        room,
        "Statue within 3 cells of a Painting",
        measure(&scenes, Statue, &[Painting], |a, p| {
            near(&a.anchor_cells(&[Painting]), cell_of(p), 3)
        }),
        0.6,
        0.2,
    );
    check(
        room,
        "WateringCan within 2 of a HousePlant",
        measure(&scenes, WateringCan, &[HousePlant], |a, p| {
            near(&a.anchor_cells(&[HousePlant]), cell_of(p), 2)
        }),
        0.7,
        0.3,
    );
}

#[test]
fn bedroom_priors_hold() {
    let room = RoomType::Bedroom;
    let scenes = scenes(room);
    check(
        room,
        "Painting near the Bed (2) or above a Dresser, Shelf or Desk (1)",
        measure(&scenes, Painting, &[Bed], |a, p| {
            near(&a.anchor_cells(&[Bed]), cell_of(p), 2)
                || near(&a.anchor_cells(&[Dresser, Shelf, Desk]), cell_of(p), 1)
        }),
        0.8,
        0.3,
    );
    check(
        room,
        "Television facing the Bed",
        measure(&scenes, Television, &[Bed], |a, p| faces(a, p, &[Bed])),
        0.7,
        0.2,
    );
    check(
        room,
        "Mirror above or beside the Dresser",
        measure(&scenes, Mirror, &[Dresser], |a, p| {
            near(&a.anchor_cells(&[Dresser]), cell_of(p), 1)
        }),
        0.7,
        0.4,
    );
    check(
        room,
        "LightSwitch within 2 cells of the Door",
        measure(&scenes, LightSwitch, &[], |a, p| {
            near(&a.anchor_cells(&[Door]), cell_of(p), 2)
        }),
        1.0,
        0.5,
    );
    check(
        room,
        "Blinds next to a Window",
        measure(&scenes, Blinds, &[Window], |a, p| {
            near(&a.anchor_cells(&[Window]), cell_of(p), 1)
        }),
        0.85,
        0.5,
    );
    check(
        room,
        "Statue within 3 cells of a Painting",
        measure(&scenes, Statue, &[Painting], |a, p| {
            near(&a.anchor_cells(&[Painting]), cell_of(p), 3)
        }),
        0.6,
        0.15,
    );
    check(
        room,
        "AlarmClock on a Nightstand",
        measure(&scenes, AlarmClock, &[Nightstand], |a, p| {
            on_class(a, p, &[Nightstand])
        }),
        0.6,
        0.3,
    );
}

#[test]
fn bathroom_priors_hold() {
    let room = RoomType::Bathroom;
    let scenes = scenes(room);
    check(
        room,
        "Towel next to a TowelHolder",
        measure(&scenes, Towel, &[TowelHolder], |a, p| {
            near(&a.anchor_cells(&[TowelHolder]), cell_of(p), 1)
        }),
        0.7,
        0.3,
    );
    check(
        room,
        "TowelHolder within 2 of the ShowerDoor, Bathtub or Sink",
        measure(&scenes, TowelHolder, &[], |a, p| {
            near(&a.anchor_cells(&[ShowerDoor, Bathtub, Sink]), cell_of(p), 2)
        }),
        0.8,
        0.1,
    );
    check(
        room,
        "SoapBar next to the Sink or a SoapBottle",
        measure(&scenes, SoapBar, &[Sink], |a, p| {
            near(&a.anchor_cells(&[Sink, SoapBottle]), cell_of(p), 1)
        }),
        0.7,
        0.2,
    );
    check(
        room,
        "Mirror above the Sink",
        measure(&scenes, Mirror, &[Sink], |a, p| on_class(a, p, &[Sink])),
        1.0,
        0.5,
    );
    check(
        room,
        "LightSwitch within 2 cells of the Door",
        measure(&scenes, LightSwitch, &[], |a, p| {
            near(&a.anchor_cells(&[Door]), cell_of(p), 2)
        }),
        1.0,
        0.4,
    );
    check(
        room,
        "ShowerDoor next to the Bathtub",
        measure(&scenes, ShowerDoor, &[Bathtub], |a, p| {
            near(&a.anchor_cells(&[Bathtub]), cell_of(p), 1)
        }),
        0.75,
        0.2,
    );
}
