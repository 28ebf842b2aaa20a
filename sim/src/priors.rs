//! Placement priors as data: one [`RoomPriors`] table per room type, which the
//! scene generator (`generator`) interprets. Nothing here is code that places
//! objects; the tables say *what* goes *where* and how likely, so the priors can
//! be read, reviewed and changed in one place (docs/WORLD.md, Placement priors).
//!
//! A table holds the room's footprint size range, the counter runs (kitchen
//! counters, the bathroom vanity), and an ordered list of [`PlacementPrior`]
//! entries. Each entry names a class, the probability that the entry is present in
//! a scene, how many instances it places, and weighted [`Spot`] alternatives that
//! say where an instance goes (on which surface classes, on a wall face near which
//! class, beside which furniture, ...).
//!
//! How the generator reads an entry:
//! - Furniture entries are placed first (in table order), then wall and surface
//!   entries (in table order), so that "near X" can refer to anything placed
//!   earlier and small objects are only put where the agent can see them.
//! - For each instance, the spots that have at least one free candidate are
//!   collected and one is drawn in proportion to its weight. A spot that refers to
//!   an absent anchor (a Mug "near the CoffeeMachine" in a scene without one) has no
//!   candidate, so the other spots take over: the prior holds whenever the anchor
//!   exists. An instance with no feasible spot is dropped, except that a furniture
//!   entry of presence 1 is required: when none of it fits, the attempt is discarded
//!   and the generator draws the scene again from the next seed.
//! - A class may have several entries (a kitchen's counters and its dining table
//!   are both TableTop); each entry is present independently.
//! - "Near" is the Chebyshev distance in cells between the candidate cell and a
//!   cell of the anchor (for a wall object, the inside cell it hangs from).
//!
//! Every category of a room type (train and novel) has entries in its table, and
//! novel categories are placed by the same kind of rules as known ones. A table
//! may also place a category of another room type where the real-world prior asks
//! for it (Blinds over a kitchen window, a Mirror above a bathroom Sink); such
//! objects are in the scene and visible, but targets are only ever drawn from the
//! room type's own categories.

use crate::catalog::names::*;
use crate::catalog::{Class, Mount, RoomType};
use std::ops::RangeInclusive;

/// The placement priors of one room type.
#[derive(Debug)]
pub struct RoomPriors {
    pub room: RoomType,
    pub footprint: FootprintPrior,
    /// Inside cells within this Chebyshev distance of the door's cell stay free
    /// floor, so the doorway is never blocked.
    pub door_clearance: u16,
    /// Counter runs along the walls, laid before any furniture entry; `None` when
    /// the room has none.
    pub counters: Option<CounterPrior>,
    /// Placement entries; furniture entries are placed first, then the others,
    /// each group in this order.
    pub entries: &'static [PlacementPrior],
}

/// Size of the room's bounding rectangle and how often it is L-shaped.
#[derive(Debug)]
pub struct FootprintPrior {
    /// Grid width in cells (x, east).
    pub width: RangeInclusive<u16>,
    /// Grid height in cells (y, south).
    pub height: RangeInclusive<u16>,
    /// Probability that one corner of the rectangle is cut away (an L-shape).
    pub l_shape_probability: f64,
    /// Size of the cut corner, as a percentage of the width and of the height.
    pub notch_percent: RangeInclusive<u16>,
}

/// Counter runs: straight lines of cells along walls, one cell deep. Entries with
/// [`Spot::RunEnd`], [`Spot::InRun`] and [`Spot::RunPieces`] fill them; run cells
/// that no entry claims become floor again (a gap in the counter).
#[derive(Debug)]
pub struct CounterPrior {
    /// Number of runs, each along a different straight wall.
    pub runs: RangeInclusive<u8>,
    /// Cells per run (clipped to the wall's length).
    pub length: RangeInclusive<u16>,
}

/// Size of a furniture piece: `along` cells parallel to the wall it stands
/// against (for free-standing pieces: either axis), `depth` cells away from it.
#[derive(Debug)]
pub struct Size {
    pub along: RangeInclusive<u16>,
    pub depth: RangeInclusive<u16>,
}

/// Where an instance can go. Furniture spots give the piece's size; wall and
/// surface spots place a single-cell object.
#[derive(Debug)]
pub enum Spot {
    // --- Furniture ---------------------------------------------------------------
    /// At one end of a counter run, covering its last `size.along` run cells and
    /// reaching `size.depth` cells into the room (the Fridge).
    RunEnd { size: Size },
    /// One cell of a counter run that still has an unclaimed run cell beside it;
    /// when `beside` is not empty, the cell must also touch (4-neighbour) a piece
    /// of one of those classes (a second StoveBurner next to the first).
    InRun { beside: &'static [Class] },
    /// Splits the run cells still unclaimed into pieces of `along` cells and claims
    /// each piece with probability `share` (under-counter Cabinets, then TableTop
    /// counter for the rest). The entry's `count` is ignored: as many pieces as fit.
    RunPieces {
        along: RangeInclusive<u16>,
        share: f64,
    },
    /// Back against a straight wall.
    AgainstWall { size: Size },
    /// Back against a wall and one end against another (a room corner).
    Corner { size: Size },
    /// Touching (4-neighbour) a piece of one of the `of` classes, optionally with
    /// its back against a wall (a Nightstand beside the Bed's head).
    Beside {
        of: &'static [Class],
        against_wall: bool,
        size: Size,
    },
    /// Back against a wall, with a piece of one of the `of` classes in front of it
    /// (see [`facing`]): a TV stand opposite the Sofa.
    Facing { of: &'static [Class], size: Size },
    /// Away from the walls with a ring of free floor around it; when `near` is not
    /// empty, within `within` cells of a piece of one of those classes.
    FreeStanding {
        near: &'static [Class],
        within: u16,
        size: Size,
    },
    /// Against a wall (`against_wall`) or free standing with a ring of free floor,
    /// every cell more than `beyond` cells from each piece of the `from` classes
    /// placed so far: anchors that stand apart (the spread anchor layout).
    Apart {
        from: &'static [Class],
        beyond: u16,
        against_wall: bool,
        size: Size,
    },
    // --- Wall objects ------------------------------------------------------------
    /// Any free wall face the agent can see.
    Wall,
    /// A wall face whose inside cell is furniture of one of the `of` classes
    /// (a Mirror above the Sink).
    WallAbove { of: &'static [Class] },
    /// A wall face whose inside cell is within `within` cells of one of the `of`
    /// classes.
    WallNear { of: &'static [Class], within: u16 },
    /// A wall face looking at a piece of one of the `of` classes (see [`facing`]).
    WallFacing { of: &'static [Class] },
    /// A wall face whose inside cell is more than `beyond` cells from every instance
    /// of the `from` classes placed so far: a wall anchor that stands apart (the spread
    /// bathroom's TowelHolder), or a wall object kept out of every anchor's reach.
    WallApart { from: &'static [Class], beyond: u16 },
    // --- Small objects -------------------------------------------------------------
    /// A free cell of surface furniture of one of the `on` classes (empty: any
    /// surface class).
    Surface { on: &'static [Class] },
    /// As [`Spot::Surface`], within `within` cells of one of the `of` classes.
    SurfaceNear {
        on: &'static [Class],
        of: &'static [Class],
        within: u16,
    },
    /// As [`Spot::Surface`], on a cell against a wall that looks at a piece of one
    /// of the `of` classes (a Television on a dresser facing the Bed).
    SurfaceFacing {
        on: &'static [Class],
        of: &'static [Class],
    },
}

impl Spot {
    /// The kind of placement this spot produces.
    pub fn mount(&self) -> Mount {
        match self {
            Spot::RunEnd { .. }
            | Spot::InRun { .. }
            | Spot::RunPieces { .. }
            | Spot::AgainstWall { .. }
            | Spot::Corner { .. }
            | Spot::Beside { .. }
            | Spot::Facing { .. }
            | Spot::FreeStanding { .. }
            | Spot::Apart { .. } => Mount::Furniture,
            Spot::Wall
            | Spot::WallAbove { .. }
            | Spot::WallNear { .. }
            | Spot::WallFacing { .. }
            | Spot::WallApart { .. } => Mount::Wall,
            Spot::Surface { .. } | Spot::SurfaceNear { .. } | Spot::SurfaceFacing { .. } => {
                Mount::Surface
            }
        }
    }

    /// The classes this spot refers to as anchors or supports.
    pub fn referenced_classes(&self) -> impl Iterator<Item = Class> {
        let (first, second): (&[Class], &[Class]) = match self {
            Spot::InRun { beside } => (beside, &[]),
            Spot::Beside { of, .. }
            | Spot::Facing { of, .. }
            | Spot::WallAbove { of }
            | Spot::WallNear { of, .. }
            | Spot::WallFacing { of } => (of, &[]),
            Spot::FreeStanding { near, .. } => (near, &[]),
            Spot::Apart { from, .. } | Spot::WallApart { from, .. } => (from, &[]),
            Spot::Surface { on } => (on, &[]),
            Spot::SurfaceNear { on, of, .. } | Spot::SurfaceFacing { on, of } => (on, of),
            Spot::RunEnd { .. }
            | Spot::RunPieces { .. }
            | Spot::AgainstWall { .. }
            | Spot::Corner { .. }
            | Spot::Wall => (&[], &[]),
        };
        first.iter().chain(second).copied()
    }
}

/// A spot with its relative weight among the entry's alternatives.
#[derive(Debug)]
pub struct WeightedSpot {
    pub weight: f64,
    pub spot: Spot,
}

/// One line of a room's table.
#[derive(Debug)]
pub struct PlacementPrior {
    pub class: Class,
    /// Probability that this entry places anything in a scene.
    pub presence: f64,
    /// Number of instances when present (drawn uniformly).
    pub count: RangeInclusive<u8>,
    /// Weighted alternatives: either all furniture spots, or wall and surface
    /// spots mixed (a Towel hangs on a wall or lies on the bathtub).
    pub spots: &'static [WeightedSpot],
}

impl PlacementPrior {
    /// True for an entry present with probability 1: a generation attempt that cannot
    /// place one of its instances fails, and the generator tries the next seed (the
    /// spread kitchen's and the spread bathroom's anchors; no other table has such an
    /// entry).
    pub fn is_required(&self) -> bool {
        self.presence >= 1.0
    }

    /// True for an entry of furniture spots (placed in the first pass).
    pub fn is_furniture(&self) -> bool {
        self.spots
            .first()
            .is_some_and(|s| s.spot.mount() == Mount::Furniture)
    }
}

/// The placement priors of `room`.
pub fn table(room: RoomType) -> &'static RoomPriors {
    match room {
        RoomType::Kitchen => &KITCHEN,
        RoomType::LivingRoom => &LIVING_ROOM,
        RoomType::Bedroom => &BEDROOM,
        RoomType::Bathroom => &BATHROOM,
    }
}

/// True when something at `target` is in front of a wall face: looking from
/// `face_cell` away from the wall on `wall_side`, `target` is at least
/// [`FACING_MIN_DISTANCE`] cells ahead and no further to the side than ahead
/// (inside a 90-degree cone, the agent's field of view).
pub fn facing(face_cell: (i32, i32), wall_side: (i32, i32), target: (i32, i32)) -> bool {
    let (into_x, into_y) = (-wall_side.0, -wall_side.1);
    let (dx, dy) = (target.0 - face_cell.0, target.1 - face_cell.1);
    let ahead = dx * into_x + dy * into_y;
    let sideways = (dx * into_y - dy * into_x).abs();
    ahead >= FACING_MIN_DISTANCE && sideways <= ahead
}

/// A Television or TV stand "faces" the sofa only from across some floor: 2 cells
/// (0.5 m) ahead at least.
pub const FACING_MIN_DISTANCE: i32 = 2;

// ---------------------------------------------------------------------------------
// The tables (kept out of rustfmt so they read as tables). Shorthands keep them
// short: `entry(class, presence, count, spots)`, `at(weight, spot)`.
// ---------------------------------------------------------------------------------

const fn size(along: RangeInclusive<u16>, depth: RangeInclusive<u16>) -> Size {
    Size { along, depth }
}

const fn at(weight: f64, spot: Spot) -> WeightedSpot {
    WeightedSpot { weight, spot }
}

const fn entry(
    class: Class,
    presence: f64,
    count: RangeInclusive<u8>,
    spots: &'static [WeightedSpot],
) -> PlacementPrior {
    PlacementPrior {
        class,
        presence,
        count,
        spots,
    }
}

/// Kitchen counter surfaces (the counter top and the under-counter cabinets).
const COUNTER: &[Class] = &[TableTop, Cabinet];
/// Any surface class.
const ANY: &[Class] = &[];

/// Food: near the Fridge, on a table, or next to a Bowl *(docs/WORLD.md, Placement priors)*.
#[rustfmt::skip]
const FOOD_SPOTS: &[WeightedSpot] = &[
    at(0.4, Spot::SurfaceNear { on: ANY, of: &[Fridge], within: 3 }),
    at(0.3, Spot::Surface { on: &[TableTop] }),
    at(0.25, Spot::SurfaceNear { on: ANY, of: &[Bowl], within: 1 }),
    at(0.05, Spot::Surface { on: ANY }),
];

/// Countertop appliances: near the CoffeeMachine or the StoveBurner.
#[rustfmt::skip]
const APPLIANCE_SPOTS: &[WeightedSpot] = &[
    at(0.8, Spot::SurfaceNear { on: COUNTER, of: &[CoffeeMachine, StoveBurner], within: 2 }),
    at(0.2, Spot::Surface { on: COUNTER }),
];

#[rustfmt::skip]
static KITCHEN: RoomPriors = RoomPriors {
    room: RoomType::Kitchen,
    footprint: FootprintPrior { width: 9..=13, height: 10..=13, l_shape_probability: 0.3, notch_percent: 25..=40 },
    door_clearance: 1,
    counters: Some(CounterPrior { runs: 2..=4, length: 6..=12 }),
    entries: &[
        // Counter runs: the Fridge ends one, Sink and StoveBurners sit inside, the
        // rest is under-counter Cabinet and TableTop counter.
        entry(Fridge, 0.92, 1..=1, &[
            at(0.85, Spot::RunEnd { size: size(2..=2, 2..=2) }),
            at(0.15, Spot::Corner { size: size(2..=2, 2..=2) }),
        ]),
        entry(Sink, 0.92, 1..=1, &[at(1.0, Spot::InRun { beside: &[] })]),
        entry(StoveBurner, 0.9, 1..=3, &[
            at(0.95, Spot::InRun { beside: &[StoveBurner] }),
            at(0.05, Spot::InRun { beside: &[] }),
        ]),
        entry(Cabinet, 0.88, 1..=1, &[at(1.0, Spot::RunPieces { along: 1..=3, share: 0.45 })]),
        entry(TableTop, 0.95, 1..=1, &[at(1.0, Spot::RunPieces { along: 1..=4, share: 1.0 })]),
        // A dining table or island.
        entry(TableTop, 0.7, 1..=1, &[
            at(1.0, Spot::FreeStanding { near: &[], within: 0, size: size(2..=3, 2..=3) }),
        ]),
        // A potted plant on the floor (a second entry puts one on a surface).
        entry(HousePlant, 0.35, 1..=1, &[at(1.0, Spot::Corner { size: size(1..=1, 1..=1) })]),
        // Wall objects: the Sink is often under a Window with Blinds.
        entry(Window, 0.9, 1..=2, &[
            at(0.75, Spot::WallAbove { of: &[Sink] }),
            at(0.25, Spot::Wall),
        ]),
        entry(Blinds, 0.6, 1..=1, &[at(1.0, Spot::WallNear { of: &[Window], within: 1 })]),
        // Small objects, most constrained first.
        entry(StoveKnob, 0.95, 1..=2, &[
            at(1.0, Spot::SurfaceNear { on: COUNTER, of: &[StoveBurner], within: 1 }),
        ]),
        entry(Pan, 0.9, 1..=2, &[
            at(0.8, Spot::Surface { on: &[StoveBurner] }),
            at(0.2, Spot::Surface { on: COUNTER }),
        ]),
        entry(CoffeeMachine, 0.9, 1..=1, &[at(1.0, Spot::Surface { on: COUNTER })]),
        entry(HousePlant, 0.75, 1..=1, &[at(1.0, Spot::Surface { on: &[TableTop] })]),
        entry(Toaster, 0.88, 1..=1, APPLIANCE_SPOTS),
        entry(Microwave, 0.88, 1..=1, APPLIANCE_SPOTS),
        entry(Mug, 0.9, 1..=3, &[
            at(0.55, Spot::SurfaceNear { on: COUNTER, of: &[CoffeeMachine], within: 1 }),
            at(0.3, Spot::SurfaceNear { on: ANY, of: &[Sink], within: 2 }),
            at(0.15, Spot::Surface { on: &[TableTop] }),
        ]),
        entry(Bowl, 0.88, 1..=2, &[
            at(0.3, Spot::SurfaceNear { on: ANY, of: &[Sink], within: 2 }),
            at(0.7, Spot::Surface { on: &[TableTop] }),
        ]),
        entry(Plate, 0.88, 1..=3, &[
            at(0.4, Spot::SurfaceNear { on: ANY, of: &[Sink], within: 2 }),
            at(0.6, Spot::Surface { on: COUNTER }),
        ]),
        entry(Knife, 0.88, 1..=2, &[
            at(0.5, Spot::SurfaceNear { on: ANY, of: &[Plate], within: 1 }),
            at(0.5, Spot::Surface { on: COUNTER }),
        ]),
        entry(ButterKnife, 0.88, 1..=2, &[
            at(0.5, Spot::SurfaceNear { on: ANY, of: &[Plate, Bread], within: 1 }),
            at(0.5, Spot::Surface { on: COUNTER }),
        ]),
        entry(Container, 0.88, 1..=2, &[at(1.0, Spot::Surface { on: ANY })]),
        entry(Bread, 0.88, 1..=2, FOOD_SPOTS),
        entry(Apple, 0.9, 1..=3, FOOD_SPOTS),
        entry(Tomato, 0.88, 1..=2, FOOD_SPOTS),
        entry(Potato, 0.88, 1..=2, FOOD_SPOTS),
        entry(Lettuce, 0.88, 1..=2, FOOD_SPOTS),
    ],
};

#[rustfmt::skip]
static LIVING_ROOM: RoomPriors = RoomPriors {
    room: RoomType::LivingRoom,
    footprint: FootprintPrior { width: 14..=18, height: 14..=19, l_shape_probability: 0.35, notch_percent: 25..=40 },
    door_clearance: 1,
    counters: None,
    entries: &[
        entry(Sofa, 0.95, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(4..=6, 2..=2) })]),
        // Coffee table in front of the sofa.
        entry(TableTop, 0.92, 1..=1, &[
            at(0.9, Spot::FreeStanding { near: &[Sofa], within: 2, size: size(2..=3, 2..=3) }),
            at(0.1, Spot::FreeStanding { near: &[], within: 0, size: size(2..=3, 2..=3) }),
        ]),
        entry(ArmChair, 0.7, 1..=2, &[
            at(0.7, Spot::FreeStanding { near: &[TableTop], within: 2, size: size(2..=2, 2..=2) }),
            at(0.3, Spot::Corner { size: size(2..=2, 2..=2) }),
        ]),
        // A TV stand opposite the sofa.
        entry(Shelf, 0.7, 1..=1, &[at(1.0, Spot::Facing { of: &[Sofa], size: size(3..=4, 1..=1) })]),
        // A dining or side table, with chairs around it.
        entry(TableTop, 0.6, 1..=1, &[
            at(1.0, Spot::FreeStanding { near: &[], within: 0, size: size(2..=3, 2..=3) }),
        ]),
        entry(Chair, 0.92, 2..=4, &[
            at(0.85, Spot::Beside { of: &[TableTop], against_wall: false, size: size(1..=1, 1..=1) }),
            at(0.15, Spot::AgainstWall { size: size(1..=1, 1..=1) }),
        ]),
        entry(Shelf, 0.6, 1..=2, &[at(1.0, Spot::AgainstWall { size: size(2..=4, 1..=1) })]),
        entry(Dresser, 0.4, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(3..=3, 1..=2) })]),
        entry(HousePlant, 0.5, 1..=2, &[
            at(0.6, Spot::Corner { size: size(1..=1, 1..=1) }),
            at(0.4, Spot::Beside { of: &[Sofa], against_wall: true, size: size(1..=1, 1..=1) }),
        ]),
        // Wall objects.
        entry(Window, 0.9, 1..=3, &[at(1.0, Spot::Wall)]),
        entry(Television, 0.92, 1..=1, &[
            at(0.6, Spot::WallFacing { of: &[Sofa] }),
            at(0.35, Spot::SurfaceFacing { on: &[Shelf, Dresser], of: &[Sofa] }),
            at(0.05, Spot::Surface { on: &[Shelf, Dresser, TableTop] }),
        ]),
        entry(PaintingHanger, 0.88, 1..=2, &[
            at(0.6, Spot::WallNear { of: &[Sofa], within: 2 }),
            at(0.4, Spot::Wall),
        ]),
        entry(Painting, 0.9, 1..=3, &[
            at(0.4, Spot::WallNear { of: &[PaintingHanger], within: 1 }),
            at(0.25, Spot::WallNear { of: &[Sofa], within: 2 }),
            at(0.3, Spot::WallNear { of: &[Shelf, Dresser], within: 1 }),
            at(0.05, Spot::Wall),
        ]),
        // Small objects.
        entry(Statue, 0.88, 1..=2, &[
            at(0.8, Spot::SurfaceNear { on: &[TableTop, Shelf, Dresser], of: &[Painting], within: 3 }),
            at(0.2, Spot::Surface { on: &[TableTop, Shelf] }),
        ]),
        entry(HousePlant, 0.6, 1..=1, &[at(1.0, Spot::Surface { on: &[TableTop, Shelf, Dresser] })]),
        entry(WateringCan, 0.88, 1..=1, &[
            at(0.8, Spot::SurfaceNear { on: ANY, of: &[HousePlant], within: 2 }),
            at(0.2, Spot::Surface { on: ANY }),
        ]),
        entry(Box, 0.88, 1..=2, &[
            at(0.5, Spot::Surface { on: &[Shelf, Dresser] }),
            at(0.5, Spot::Surface { on: &[TableTop] }),
        ]),
        entry(Cloth, 0.88, 1..=2, &[
            at(0.6, Spot::Surface { on: &[Sofa] }),
            at(0.4, Spot::Surface { on: &[TableTop, Dresser] }),
        ]),
        entry(Newspaper, 0.88, 1..=2, &[
            at(0.6, Spot::Surface { on: &[TableTop] }),
            at(0.4, Spot::Surface { on: &[Sofa] }),
        ]),
        entry(KeyChain, 0.88, 1..=2, &[
            at(0.5, Spot::Surface { on: &[TableTop] }),
            at(0.5, Spot::Surface { on: &[Shelf, Dresser] }),
        ]),
    ],
};

#[rustfmt::skip]
static BEDROOM: RoomPriors = RoomPriors {
    room: RoomType::Bedroom,
    footprint: FootprintPrior { width: 10..=12, height: 10..=14, l_shape_probability: 0.25, notch_percent: 25..=40 },
    door_clearance: 1,
    counters: None,
    entries: &[
        entry(Bed, 0.95, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(3..=4, 5..=6) })]),
        entry(Nightstand, 0.9, 1..=2, &[
            at(1.0, Spot::Beside { of: &[Bed], against_wall: true, size: size(1..=2, 1..=1) }),
        ]),
        entry(Dresser, 0.8, 1..=1, &[
            at(0.6, Spot::Facing { of: &[Bed], size: size(3..=4, 1..=2) }),
            at(0.4, Spot::AgainstWall { size: size(3..=4, 1..=2) }),
        ]),
        // A wardrobe.
        entry(Cabinet, 0.88, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(2..=3, 1..=2) })]),
        entry(Desk, 0.7, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(3..=4, 1..=2) })]),
        entry(Shelf, 0.6, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(2..=3, 1..=1) })]),
        entry(TableTop, 0.9, 1..=1, &[
            at(0.5, Spot::FreeStanding { near: &[], within: 0, size: size(2..=2, 2..=2) }),
            at(0.5, Spot::AgainstWall { size: size(2..=2, 1..=2) }),
        ]),
        entry(ArmChair, 0.3, 1..=1, &[at(1.0, Spot::Corner { size: size(2..=2, 2..=2) })]),
        entry(HousePlant, 0.4, 1..=1, &[at(1.0, Spot::Corner { size: size(1..=1, 1..=1) })]),
        // Wall objects.
        entry(Window, 0.9, 1..=2, &[at(1.0, Spot::Wall)]),
        entry(Blinds, 0.9, 1..=2, &[
            at(0.9, Spot::WallNear { of: &[Window], within: 1 }),
            at(0.1, Spot::Wall),
        ]),
        entry(LightSwitch, 0.92, 1..=1, &[at(1.0, Spot::WallNear { of: &[Door], within: 2 })]),
        entry(Painting, 0.9, 1..=2, &[
            at(0.55, Spot::WallNear { of: &[Bed], within: 2 }),
            at(0.3, Spot::WallNear { of: &[Dresser, Shelf, Desk], within: 1 }),
            at(0.15, Spot::Wall),
        ]),
        entry(Mirror, 0.88, 1..=1, &[
            at(0.6, Spot::WallAbove { of: &[Dresser] }),
            at(0.2, Spot::WallNear { of: &[Dresser], within: 1 }),
            at(0.2, Spot::Wall),
        ]),
        entry(Television, 0.88, 1..=1, &[
            at(0.5, Spot::WallFacing { of: &[Bed] }),
            at(0.4, Spot::SurfaceFacing { on: &[Dresser, Shelf], of: &[Bed] }),
            at(0.1, Spot::Surface { on: &[Dresser, Desk, Shelf] }),
        ]),
        // Small objects.
        entry(Lamp, 0.9, 1..=2, &[
            at(0.6, Spot::Surface { on: &[Nightstand] }),
            at(0.4, Spot::Surface { on: &[Desk, Dresser] }),
        ]),
        entry(AlarmClock, 0.9, 1..=1, &[
            at(0.7, Spot::Surface { on: &[Nightstand] }),
            at(0.3, Spot::Surface { on: &[Dresser, Desk, Shelf] }),
        ]),
        entry(Laptop, 0.88, 1..=1, &[
            at(0.5, Spot::Surface { on: &[Desk] }),
            at(0.4, Spot::Surface { on: &[Bed] }),
            at(0.1, Spot::Surface { on: &[TableTop] }),
        ]),
        entry(CellPhone, 0.88, 1..=2, &[
            at(0.4, Spot::Surface { on: &[Bed] }),
            at(0.6, Spot::Surface { on: &[Nightstand, Desk] }),
        ]),
        entry(Book, 0.9, 1..=3, &[
            at(0.4, Spot::Surface { on: &[Shelf] }),
            at(0.6, Spot::Surface { on: &[Nightstand, Desk, Bed, TableTop] }),
        ]),
        entry(Pen, 0.88, 1..=2, &[
            at(0.6, Spot::SurfaceNear { on: ANY, of: &[Book, Laptop], within: 1 }),
            at(0.4, Spot::Surface { on: &[Desk, Nightstand] }),
        ]),
        entry(Pencil, 0.88, 1..=2, &[
            at(0.6, Spot::SurfaceNear { on: ANY, of: &[Book, Laptop, Pen], within: 1 }),
            at(0.4, Spot::Surface { on: &[Desk, Nightstand] }),
        ]),
        entry(Statue, 0.88, 1..=1, &[
            at(0.8, Spot::SurfaceNear { on: &[Shelf, Dresser, TableTop, Desk], of: &[Painting], within: 3 }),
            at(0.2, Spot::Surface { on: &[Shelf, Dresser, TableTop] }),
        ]),
        entry(Candle, 0.88, 1..=2, &[at(1.0, Spot::Surface { on: &[Dresser, Nightstand, Shelf, TableTop] })]),
        entry(CreditCard, 0.88, 1..=1, &[at(1.0, Spot::Surface { on: &[Dresser, Nightstand, Desk, TableTop, Bed] })]),
        entry(KeyChain, 0.88, 1..=1, &[at(1.0, Spot::Surface { on: &[Dresser, Nightstand, TableTop, Desk, Shelf] })]),
        entry(Bowl, 0.88, 1..=1, &[at(1.0, Spot::Surface { on: &[TableTop, Dresser, Desk, Shelf, Nightstand] })]),
        entry(Box, 0.88, 1..=2, &[at(1.0, Spot::Surface { on: &[Shelf, Desk, Dresser, TableTop, Cabinet] })]),
        entry(HousePlant, 0.75, 1..=1, &[at(1.0, Spot::Surface { on: &[TableTop, Dresser, Shelf, Desk] })]),
    ],
};

#[rustfmt::skip]
static BATHROOM: RoomPriors = RoomPriors {
    room: RoomType::Bathroom,
    footprint: FootprintPrior { width: 6..=8, height: 6..=9, l_shape_probability: 0.2, notch_percent: 25..=35 },
    door_clearance: 1,
    // The vanity: a short run holding the Sink and its cabinets.
    counters: Some(CounterPrior { runs: 1..=1, length: 2..=4 }),
    entries: &[
        entry(Bathtub, 0.9, 1..=1, &[at(1.0, Spot::Corner { size: size(4..=5, 2..=2) })]),
        entry(Toilet, 0.95, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(2..=2, 2..=2) })]),
        entry(Sink, 0.95, 1..=1, &[at(1.0, Spot::InRun { beside: &[] })]),
        entry(Cabinet, 0.9, 1..=1, &[at(1.0, Spot::RunPieces { along: 1..=3, share: 1.0 })]),
        entry(Shelf, 0.35, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(1..=2, 1..=1) })]),
        // Wall objects: a Mirror above the Sink, the Towel by its holder.
        entry(Mirror, 0.8, 1..=1, &[at(1.0, Spot::WallAbove { of: &[Sink] })]),
        entry(ShowerDoor, 0.9, 1..=1, &[
            at(0.85, Spot::WallNear { of: &[Bathtub], within: 1 }),
            at(0.15, Spot::Wall),
        ]),
        entry(TowelHolder, 0.9, 1..=2, &[
            at(0.5, Spot::WallNear { of: &[ShowerDoor, Bathtub], within: 2 }),
            at(0.4, Spot::WallNear { of: &[Sink], within: 2 }),
            at(0.1, Spot::Wall),
        ]),
        entry(Towel, 0.88, 1..=2, &[
            at(0.8, Spot::WallNear { of: &[TowelHolder], within: 1 }),
            at(0.2, Spot::Surface { on: &[Bathtub, Cabinet, Toilet] }),
        ]),
        entry(LightSwitch, 0.9, 1..=1, &[at(1.0, Spot::WallNear { of: &[Door], within: 2 })]),
        entry(Window, 0.5, 1..=1, &[at(1.0, Spot::Wall)]),
        entry(Painting, 0.85, 1..=1, &[
            at(0.5, Spot::WallNear { of: &[Toilet, Bathtub], within: 2 }),
            at(0.5, Spot::Wall),
        ]),
        entry(ToiletPaper, 0.9, 1..=2, &[
            at(0.5, Spot::WallNear { of: &[Toilet], within: 1 }),
            at(0.3, Spot::Surface { on: &[Toilet] }),
            at(0.2, Spot::Surface { on: &[Cabinet, Shelf] }),
        ]),
        // Small objects.
        entry(SoapBottle, 0.9, 1..=2, &[
            at(0.7, Spot::SurfaceNear { on: &[Sink, Cabinet], of: &[Sink], within: 1 }),
            at(0.3, Spot::Surface { on: &[Bathtub] }),
        ]),
        entry(SoapBar, 0.88, 1..=2, &[
            at(0.75, Spot::SurfaceNear { on: ANY, of: &[Sink, SoapBottle], within: 1 }),
            at(0.25, Spot::Surface { on: &[Bathtub] }),
        ]),
        entry(SprayBottle, 0.88, 1..=1, &[at(1.0, Spot::Surface { on: &[Cabinet, Shelf, Toilet] })]),
        entry(Candle, 0.88, 1..=2, &[
            at(0.5, Spot::Surface { on: &[Bathtub] }),
            at(0.5, Spot::Surface { on: &[Cabinet, Shelf, Toilet] }),
        ]),
        entry(Watch, 0.88, 1..=1, &[
            at(0.7, Spot::Surface { on: &[Cabinet, Shelf, Sink] }),
            at(0.3, Spot::Surface { on: &[Toilet, Bathtub] }),
        ]),
    ],
};

/// How a scene's objects are placed: the standard tables above, or the anchor layout
/// of the positive-control world (docs/WORLD.md, The anchor world).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlacementLayout {
    /// The tables of [`table`].
    #[default]
    Standard,
    /// The footprint, counters, furniture and the non-target wall objects of
    /// [`table`], and then, instead of the room's own small objects, [`anchor_objects`]:
    /// every small target within [`ANCHOR_REACH`] cells of its one furniture anchor.
    Anchor,
    /// The anchor layout with the kitchen rebuilt so that its anchors stand apart
    /// ([`SPREAD_KITCHEN`]: no counter runs, each anchor a single piece more than
    /// [`SPREAD_APART`] cells from the others, one novel target on each); the other
    /// rooms as [`PlacementLayout::Anchor`].
    Spread,
    /// The spread layout with the bathroom rebuilt the same way ([`SPREAD_BATHROOM`]:
    /// four anchors apart, three furniture pieces and a TowelHolder on the wall, one
    /// novel target at each), and the bathroom's split extended to four novel targets
    /// ([`SPREAD_BATHROOM_TEST`]); the kitchen as [`PlacementLayout::Spread`], the
    /// other rooms as [`PlacementLayout::Anchor`]. The replication's world
    /// (docs/WORLD.md, The spread bathroom).
    SpreadBathroom,
}

impl PlacementLayout {
    /// Chebyshev cells within which two instances are "next to" each other when the
    /// knowledge graph is mined from this layout's prior corpus.
    pub fn mining_reach(self) -> u16 {
        match self {
            PlacementLayout::Standard => 1,
            PlacementLayout::Anchor | PlacementLayout::Spread | PlacementLayout::SpreadBathroom => {
                ANCHOR_REACH
            }
        }
    }

    /// The known ("train") target categories of `room` in this layout: the paper's
    /// (appendix A), except the spread bathroom's ([`SPREAD_BATHROOM_TRAIN`]).
    pub fn train_categories(self, room: RoomType) -> &'static [Class] {
        match (self, room) {
            (PlacementLayout::SpreadBathroom, RoomType::Bathroom) => &SPREAD_BATHROOM_TRAIN,
            _ => room.train_categories(),
        }
    }

    /// The novel ("test") target categories of `room` in this layout, never targets
    /// in training: the paper's, except the spread bathroom's ([`SPREAD_BATHROOM_TEST`]).
    pub fn test_categories(self, room: RoomType) -> &'static [Class] {
        match (self, room) {
            (PlacementLayout::SpreadBathroom, RoomType::Bathroom) => &SPREAD_BATHROOM_TEST,
            _ => room.test_categories(),
        }
    }

    /// Known and novel categories of `room` in this layout.
    pub fn all_categories(self, room: RoomType) -> impl Iterator<Item = Class> {
        self.train_categories(room)
            .iter()
            .chain(self.test_categories(room))
            .copied()
    }

    /// The room table this layout builds `room` from: [`table`], except the anchor
    /// layout's kitchen, which is larger with shorter counter runs
    /// ([`ANCHOR_KITCHEN`]).
    pub fn table(self, room: RoomType) -> &'static RoomPriors {
        match (self, room) {
            (PlacementLayout::Anchor, RoomType::Kitchen) => &ANCHOR_KITCHEN,
            (PlacementLayout::Spread | PlacementLayout::SpreadBathroom, RoomType::Kitchen) => {
                &SPREAD_KITCHEN
            }
            (PlacementLayout::SpreadBathroom, RoomType::Bathroom) => &SPREAD_BATHROOM,
            _ => table(room),
        }
    }

    /// The placement entries of `room` in this layout, in table order (furniture
    /// entries first among them, as the generator reads them).
    pub fn entries(self, room: RoomType) -> Vec<&'static PlacementPrior> {
        let base = self.table(room).entries.iter();
        match self {
            PlacementLayout::Standard => base.collect(),
            // Written for this layout: its wall targets (TowelHolder, ShowerDoor,
            // LightSwitch) are the table's own entries, kept whole.
            PlacementLayout::SpreadBathroom if room == RoomType::Bathroom => {
                base.chain(self.anchored_objects(room).iter()).collect()
            }
            PlacementLayout::Anchor | PlacementLayout::Spread | PlacementLayout::SpreadBathroom => {
                let categories: Vec<Class> = self.all_categories(room).collect();
                base.filter(|e| e.is_furniture() || !categories.contains(&e.class))
                    .chain(self.anchored_objects(room).iter())
                    .collect()
            }
        }
    }

    /// The small targets this layout places beside their anchors (none in the
    /// standard layout).
    pub fn anchored_objects(self, room: RoomType) -> &'static [PlacementPrior] {
        match (self, room) {
            (PlacementLayout::Standard, _) => &[],
            (PlacementLayout::Spread | PlacementLayout::SpreadBathroom, RoomType::Kitchen) => {
                &SPREAD_KITCHEN_ANCHORED
            }
            (PlacementLayout::SpreadBathroom, RoomType::Bathroom) => &SPREAD_BATHROOM_ANCHORED,
            _ => anchor_objects(room),
        }
    }

    /// The furniture anchor of a small target in this layout of `room`, if the
    /// layout places it.
    pub fn anchor_of(self, room: RoomType, class: Class) -> Option<Class> {
        self.anchored_objects(room)
            .iter()
            .find(|entry| entry.class == class)
            .and_then(|entry| entry.spots.first())
            .and_then(|spot| spot.spot.referenced_classes().last())
    }
}

/// The anchor layout's kitchen: the standard kitchen's entries in a larger room
/// (13-16 cells a side instead of 9-13) with three or four short counter runs (4-7
/// cells instead of 2-4 runs of 6-12), so that the three anchors stand apart and the
/// counters no longer line most walls (docs/WORLD.md, calibration round 2).
#[rustfmt::skip]
static ANCHOR_KITCHEN: RoomPriors = RoomPriors {
    room: RoomType::Kitchen,
    footprint: FootprintPrior { width: 13..=16, height: 13..=16, l_shape_probability: 0.3, notch_percent: 25..=40 },
    counters: Some(CounterPrior { runs: 3..=4, length: 4..=7 }),
    ..KITCHEN
};

/// Cells (Chebyshev) between a small target of the anchor layout and its anchor.
/// One would leave a one-cell Sink room for about three objects (one per surface
/// cell); two holds a group of three or four.
pub const ANCHOR_REACH: u16 = 2;

/// An anchor-layout entry: one instance of `class` in `spots` (one of the `NEAR_*`
/// spots below), present in 95% of scenes.
const fn near_anchor(class: Class, spots: &'static [WeightedSpot]) -> PlacementPrior {
    PlacementPrior {
        class,
        presence: 0.95,
        count: 1..=1,
        spots,
    }
}

#[rustfmt::skip]
const NEAR_SINK: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Sink], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_FRIDGE: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Fridge], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_STOVE: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[StoveBurner], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_CABINET: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Cabinet], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_SOFA: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Sofa], within: ANCHOR_REACH })];
#[rustfmt::skip]
const WALL_NEAR_SOFA: &[WeightedSpot] = &[at(1.0, Spot::WallNear { of: &[Sofa], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_SHELF: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Shelf], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_BED: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Bed], within: ANCHOR_REACH })];
#[rustfmt::skip]
const NEAR_DRESSER: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[Dresser], within: ANCHOR_REACH })];
#[rustfmt::skip]
const WALL_NEAR_DRESSER: &[WeightedSpot] = &[at(1.0, Spot::WallNear { of: &[Dresser], within: ANCHOR_REACH })];

/// The small targets of the anchor layout, by anchor; each anchor holds one or two
/// novel targets (bold in docs/WORLD.md) beside known ones. The room's other small
/// categories are absent in this layout, so they are never targets there.
#[rustfmt::skip]
pub fn anchor_objects(room: RoomType) -> &'static [PlacementPrior] {
    static KITCHEN_ANCHORED: [PlacementPrior; 9] = [
        near_anchor(Bowl, NEAR_SINK), near_anchor(Plate, NEAR_SINK), near_anchor(Mug, NEAR_SINK),
        near_anchor(Tomato, NEAR_FRIDGE), near_anchor(Apple, NEAR_FRIDGE),
        near_anchor(Pan, NEAR_STOVE), near_anchor(StoveKnob, NEAR_STOVE),
        near_anchor(Toaster, NEAR_STOVE), near_anchor(Microwave, NEAR_STOVE),
    ];
    static LIVING_ROOM_ANCHORED: [PlacementPrior; 8] = [
        near_anchor(Cloth, NEAR_SOFA), near_anchor(Newspaper, NEAR_SOFA),
        near_anchor(PaintingHanger, WALL_NEAR_SOFA), near_anchor(Painting, WALL_NEAR_SOFA),
        near_anchor(Television, NEAR_SHELF), near_anchor(Box, NEAR_SHELF),
        near_anchor(KeyChain, NEAR_SHELF), near_anchor(Statue, NEAR_SHELF),
    ];
    static BEDROOM_ANCHORED: [PlacementPrior; 8] = [
        near_anchor(CellPhone, NEAR_BED), near_anchor(Laptop, NEAR_BED), near_anchor(Book, NEAR_BED),
        near_anchor(Mirror, WALL_NEAR_DRESSER), near_anchor(Television, NEAR_DRESSER),
        near_anchor(Lamp, NEAR_DRESSER), near_anchor(Candle, NEAR_DRESSER), near_anchor(AlarmClock, NEAR_DRESSER),
    ];
    static BATHROOM_ANCHORED: [PlacementPrior; 6] = [
        near_anchor(SoapBottle, NEAR_SINK), near_anchor(Watch, NEAR_SINK), near_anchor(SoapBar, NEAR_SINK),
        near_anchor(Candle, NEAR_CABINET), near_anchor(ToiletPaper, NEAR_CABINET), near_anchor(Towel, NEAR_CABINET),
    ];
    match room {
        RoomType::Kitchen => &KITCHEN_ANCHORED,
        RoomType::LivingRoom => &LIVING_ROOM_ANCHORED,
        RoomType::Bedroom => &BEDROOM_ANCHORED,
        RoomType::Bathroom => &BATHROOM_ANCHORED,
    }
}

/// The furniture anchor of a small target in the anchor layout of `room`, if the
/// layout places it.
pub fn anchor_of(room: RoomType, class: Class) -> Option<Class> {
    PlacementLayout::Anchor.anchor_of(room, class)
}

/// Cells (Chebyshev) that every anchor of the spread kitchen keeps from the others
/// it is placed after: more than twice [`ANCHOR_REACH`], so no surface cell is
/// within reach of two anchors.
pub const SPREAD_APART: u16 = 2 * ANCHOR_REACH + 1;

/// The spread anchor layout's kitchen (calibration round 3, docs/WORLD.md): no counter
/// runs, so no counter piece stands next to every anchor; five anchors, each a single
/// piece placed more than [`SPREAD_APART`] cells from those before it (the Fridge in a
/// corner, a free-standing TableTop, then Sink, StoveBurner and Cabinet against the
/// walls), and a floor HousePlant. Each anchor but the Fridge holds one novel and one or two
/// known targets ([`SPREAD_KITCHEN_ANCHORED`]).
#[rustfmt::skip]
static SPREAD_KITCHEN: RoomPriors = RoomPriors {
    room: RoomType::Kitchen,
    footprint: FootprintPrior { width: 14..=17, height: 14..=17, l_shape_probability: 0.3, notch_percent: 20..=30 },
    door_clearance: 1,
    counters: None,
    entries: &[
        entry(Fridge, 1.0, 1..=1, &[at(1.0, Spot::Corner { size: size(2..=2, 2..=2) })]),
        // The free-standing table first: it needs the most room.
        entry(TableTop, 1.0, 1..=1, &[at(1.0, Spot::Apart {
            from: &[Fridge], beyond: SPREAD_APART, against_wall: false, size: size(2..=2, 2..=2),
        })]),
        entry(Sink, 1.0, 1..=1, &[at(1.0, Spot::Apart {
            from: &[Fridge, TableTop], beyond: SPREAD_APART, against_wall: true, size: size(2..=2, 1..=1),
        })]),
        entry(StoveBurner, 1.0, 1..=1, &[at(1.0, Spot::Apart {
            from: &[Fridge, TableTop, Sink], beyond: SPREAD_APART, against_wall: true, size: size(2..=2, 1..=1),
        })]),
        entry(Cabinet, 1.0, 1..=1, &[at(1.0, Spot::Apart {
            from: &[Fridge, TableTop, Sink, StoveBurner], beyond: SPREAD_APART, against_wall: true,
            size: size(2..=2, 1..=1),
        })]),
        entry(HousePlant, 0.8, 1..=1, &[at(1.0, Spot::Corner { size: size(1..=1, 1..=1) })]),
        entry(Window, 0.9, 1..=2, &[at(1.0, Spot::Wall)]),
        entry(Blinds, 0.6, 1..=1, &[at(1.0, Spot::WallNear { of: &[Window], within: 1 })]),
    ],
};

#[rustfmt::skip]
const NEAR_TABLE: &[WeightedSpot] = &[at(1.0, Spot::SurfaceNear { on: ANY, of: &[TableTop], within: ANCHOR_REACH })];

/// The spread kitchen's small targets by anchor: Sink {Bowl, **Mug**}, StoveBurner
/// {Pan, **Microwave**}, Cabinet {Plate, **Toaster**}, TableTop {Bread, Potato,
/// **Apple**} (novel in bold); one object per surface cell, and each anchor has as
/// many surface cells as its group.
#[rustfmt::skip]
static SPREAD_KITCHEN_ANCHORED: [PlacementPrior; 9] = [
    near_anchor(Mug, NEAR_SINK), near_anchor(Bowl, NEAR_SINK),
    near_anchor(Microwave, NEAR_STOVE), near_anchor(Pan, NEAR_STOVE),
    near_anchor(Toaster, NEAR_CABINET), near_anchor(Plate, NEAR_CABINET),
    near_anchor(Apple, NEAR_TABLE), near_anchor(Bread, NEAR_TABLE), near_anchor(Potato, NEAR_TABLE),
];

/// The spread bathroom (the replication's room, docs/WORLD.md, The spread bathroom):
/// the spread kitchen's principles with the bathroom's own anchor categories. No
/// vanity counter run; four anchors that are graph nodes, each placed more than
/// [`SPREAD_APART`] cells from those before it: a Sink, a Cabinet and a TableTop (a
/// washstand table), 2 x 1 each against the walls, then a TowelHolder on a wall. The
/// Toilet (not a graph node), the ShowerDoor and the LightSwitch keep more than twice
/// [`ANCHOR_REACH`] from every anchor, so none stands within the mining reach of an
/// anchor's group. Each anchor holds one known and one novel target
/// ([`SPREAD_BATHROOM_ANCHORED`]).
#[rustfmt::skip]
static SPREAD_BATHROOM: RoomPriors = RoomPriors {
    room: RoomType::Bathroom,
    footprint: FootprintPrior { width: 13..=16, height: 13..=16, l_shape_probability: 0.3, notch_percent: 20..=30 },
    door_clearance: 1,
    counters: None,
    entries: &[
        entry(Sink, 1.0, 1..=1, &[at(1.0, Spot::AgainstWall { size: size(2..=2, 1..=1) })]),
        entry(Cabinet, 1.0, 1..=1, &[at(1.0, Spot::Apart {
            from: &[Sink], beyond: SPREAD_APART, against_wall: true, size: size(2..=2, 1..=1),
        })]),
        entry(TableTop, 1.0, 1..=1, &[at(1.0, Spot::Apart {
            from: &[Sink, Cabinet], beyond: SPREAD_APART, against_wall: true, size: size(2..=2, 1..=1),
        })]),
        entry(Toilet, 0.9, 1..=1, &[at(1.0, Spot::Apart {
            from: SPREAD_BATHROOM_FURNITURE_ANCHORS, beyond: 2 * ANCHOR_REACH, against_wall: true,
            size: size(1..=1, 1..=1),
        })]),
        // Wall objects, in this order: the wall anchor first, so that the others can
        // keep away from it.
        entry(TowelHolder, 1.0, 1..=1, &[at(1.0, Spot::WallApart {
            from: SPREAD_BATHROOM_FURNITURE_ANCHORS, beyond: SPREAD_APART,
        })]),
        entry(ShowerDoor, 0.9, 1..=1, &[at(1.0, Spot::WallApart {
            from: SPREAD_BATHROOM_ANCHORS, beyond: 2 * ANCHOR_REACH,
        })]),
        entry(LightSwitch, 0.9, 1..=1, &[at(1.0, Spot::WallApart {
            from: SPREAD_BATHROOM_ANCHORS, beyond: 2 * ANCHOR_REACH,
        })]),
        entry(Window, 0.5, 1..=1, &[at(1.0, Spot::WallApart {
            from: SPREAD_BATHROOM_ANCHORS, beyond: ANCHOR_REACH,
        })]),
    ],
};

/// The spread bathroom's furniture anchors.
const SPREAD_BATHROOM_FURNITURE_ANCHORS: &[Class] = &[Sink, Cabinet, TableTop];
/// All four of its anchors.
const SPREAD_BATHROOM_ANCHORS: &[Class] = &[Sink, Cabinet, TableTop, TowelHolder];

#[rustfmt::skip]
const WALL_NEAR_TOWEL_HOLDER: &[WeightedSpot] = &[at(1.0, Spot::WallNear { of: &[TowelHolder], within: ANCHOR_REACH })];
#[rustfmt::skip]
const WALL_NEAR_TABLE: &[WeightedSpot] = &[at(1.0, Spot::WallNear { of: &[TableTop], within: ANCHOR_REACH })];

/// The spread bathroom's targets by anchor: Sink {SoapBottle, **SoapBar**}, Cabinet
/// {Candle, **SprayBottle**}, TableTop {Painting on the wall above it, **Watch**},
/// TowelHolder {ToiletPaper, **Towel**, both on the wall beside it} (novel in bold).
#[rustfmt::skip]
static SPREAD_BATHROOM_ANCHORED: [PlacementPrior; 8] = [
    near_anchor(SoapBar, NEAR_SINK), near_anchor(SoapBottle, NEAR_SINK),
    near_anchor(SprayBottle, NEAR_CABINET), near_anchor(Candle, NEAR_CABINET),
    near_anchor(Watch, NEAR_TABLE), near_anchor(Painting, WALL_NEAR_TABLE),
    near_anchor(Towel, WALL_NEAR_TOWEL_HOLDER), near_anchor(ToiletPaper, WALL_NEAR_TOWEL_HOLDER),
];

/// The spread bathroom's known targets: the paper's bathroom train categories less
/// SprayBottle and Watch, which become novel ([`SPREAD_BATHROOM_TEST`]).
#[rustfmt::skip]
pub static SPREAD_BATHROOM_TRAIN: [Class; 9] = [
    Painting, Candle, LightSwitch, Sink, Cabinet, TowelHolder, ToiletPaper, ShowerDoor, SoapBottle,
];

/// The spread bathroom's novel targets: the paper's two (SoapBar, Towel) and two of
/// its known ones (SprayBottle, Watch), so that each of the four anchors holds one.
/// The smallest change to the catalogue that gives a bathroom four anchors with a
/// novel target each; only this layout reads it.
#[rustfmt::skip]
pub static SPREAD_BATHROOM_TEST: [Class; 4] = [SoapBar, Towel, SprayBottle, Watch];
