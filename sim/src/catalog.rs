//! The classes of things that exist in the world: the 53 target categories of the
//! paper (appendix A), which are the knowledge graph's nodes, and the structural
//! classes (walls, doors, sofas, ...) that are visible but never targets.
//!
//! Everything here is static data. A [`Class`] is a small index into [`CLASSES`];
//! the first [`NUM_CATEGORIES`] entries are the target categories in canonical
//! graph-node order, so `class.index()` is also the node index for targets.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The four AI2-THOR room types *(paper)*. Written `Kitchen`, `LivingRoom`, ..; the
/// command line's spellings (`kitchen`, `living_room`, ..) read too.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum RoomType {
    #[serde(alias = "kitchen")]
    Kitchen,
    #[serde(alias = "living_room")]
    LivingRoom,
    #[serde(alias = "bedroom")]
    Bedroom,
    #[serde(alias = "bathroom")]
    Bathroom,
}

impl RoomType {
    pub const ALL: [RoomType; 4] = [
        RoomType::Kitchen,
        RoomType::LivingRoom,
        RoomType::Bedroom,
        RoomType::Bathroom,
    ];

    /// Lower-case name used on the command line (`kitchen`, `living_room`, ...).
    pub fn slug(self) -> &'static str {
        match self {
            RoomType::Kitchen => "kitchen",
            RoomType::LivingRoom => "living_room",
            RoomType::Bedroom => "bedroom",
            RoomType::Bathroom => "bathroom",
        }
    }

    /// Parses a slug or the CamelCase name, case-insensitively, ignoring `_`/`-`.
    pub fn parse(text: &str) -> Option<RoomType> {
        let key: String = text
            .chars()
            .filter(|c| *c != '_' && *c != '-')
            .flat_map(char::to_lowercase)
            .collect();
        RoomType::ALL
            .into_iter()
            .find(|r| format!("{r:?}").to_lowercase() == key)
    }

    /// Episode step limit *(paper, appendix C)*: 200 for the larger living rooms.
    pub fn step_limit(self) -> u32 {
        match self {
            RoomType::LivingRoom => 200,
            _ => 100,
        }
    }

    /// Target categories used for training in this room type *(paper, appendix A)*.
    pub fn train_categories(self) -> &'static [Class] {
        match self {
            RoomType::Kitchen => &KITCHEN_TRAIN,
            RoomType::LivingRoom => &LIVING_ROOM_TRAIN,
            RoomType::Bedroom => &BEDROOM_TRAIN,
            RoomType::Bathroom => &BATHROOM_TRAIN,
        }
    }

    /// Novel target categories, never targets during training *(paper, appendix A)*.
    pub fn test_categories(self) -> &'static [Class] {
        match self {
            RoomType::Kitchen => &KITCHEN_TEST,
            RoomType::LivingRoom => &LIVING_ROOM_TEST,
            RoomType::Bedroom => &BEDROOM_TEST,
            RoomType::Bathroom => &BATHROOM_TEST,
        }
    }

    /// Train and test categories together.
    pub fn all_categories(self) -> impl Iterator<Item = Class> {
        self.train_categories()
            .iter()
            .chain(self.test_categories())
            .copied()
    }
}

impl std::fmt::Display for RoomType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.slug())
    }
}

/// Coarse visual families. Categories of one family share a base appearance, so
/// related things look alike to the agent (there is no one-hot identity channel).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    Food,
    Kitchenware,
    Appliance,
    Furniture,
    Decor,
    Electronics,
    Textile,
    Paper,
    Toiletry,
    Structure,
}

impl Family {
    pub const COUNT: usize = 10;
    pub fn index(self) -> usize {
        self as usize
    }
}

/// How an instance of a class may be placed in a scene.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Mount {
    /// Occupies one or more floor cells; blocks movement, rays and sight.
    Furniture,
    /// Hangs on a wall face (between an inside cell and the outside).
    Wall,
    /// Sits on a surface furniture cell (at most one small object per cell).
    Surface,
}

/// Static description of one class.
#[derive(Debug)]
pub struct ClassInfo {
    /// CamelCase name as in AI2-THOR (`CoffeeMachine`); also the JSON spelling.
    pub name: &'static str,
    pub family: Family,
    /// Placements the class allows (validation checks scene files against it).
    pub mounts: &'static [Mount],
    /// For furniture: other objects may sit on its cells.
    pub surface: bool,
    /// ImageNet-1k class standing in for this one in the detector, if any.
    pub detector: Option<&'static str>,
}

/// Index of a class in [`CLASSES`]. Targets come first: `0..NUM_CATEGORIES`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Class(pub u8);

/// Number of target categories = number of knowledge-graph nodes *(paper)*.
pub const NUM_CATEGORIES: usize = 53;

const F: &[Mount] = &[Mount::Furniture];
const W: &[Mount] = &[Mount::Wall];
const S: &[Mount] = &[Mount::Surface];
const WS: &[Mount] = &[Mount::Wall, Mount::Surface];

const fn c(
    name: &'static str,
    family: Family,
    mounts: &'static [Mount],
    surface: bool,
    detector: Option<&'static str>,
) -> ClassInfo {
    ClassInfo {
        name,
        family,
        mounts,
        surface,
        detector,
    }
}

use Family::*;

/// All classes. The first 53 are the targets in graph-node order (kitchen's,
/// then the living room's new ones, bedroom's, bathroom's); then structural classes.
#[rustfmt::skip]
pub static CLASSES: [ClassInfo; 64] = [
    // --- Kitchen (22) ---
    c("HousePlant", Decor, &[Mount::Furniture, Mount::Surface], false, None),
    c("StoveKnob", Appliance, S, false, None),
    c("Sink", Appliance, F, true, Some("washbasin")),
    c("TableTop", Furniture, F, true, None),
    c("Potato", Food, S, false, None),
    c("Bread", Food, S, false, None),
    c("Tomato", Food, S, false, None),
    c("Knife", Kitchenware, S, false, None),
    c("Cabinet", Furniture, F, true, None),
    c("Fridge", Appliance, F, false, Some("refrigerator")),
    c("Container", Kitchenware, S, false, Some("ashcan")),
    c("ButterKnife", Kitchenware, S, false, None),
    c("Lettuce", Food, S, false, None),
    c("Pan", Kitchenware, S, false, Some("frying pan")),
    c("Bowl", Kitchenware, S, false, Some("mixing bowl")),
    c("CoffeeMachine", Appliance, S, false, None),
    c("StoveBurner", Appliance, F, true, None),
    c("Plate", Kitchenware, S, false, Some("plate")),
    c("Mug", Kitchenware, S, false, Some("coffee mug")),
    c("Apple", Food, S, false, Some("Granny Smith")),
    c("Microwave", Appliance, S, false, Some("microwave")),
    c("Toaster", Appliance, S, false, Some("toaster")),
    // --- Living room, new (10) ---
    c("Television", Electronics, &[Mount::Wall, Mount::Surface], false, Some("television")),
    c("Chair", Furniture, F, false, Some("folding chair")),
    c("Box", Paper, S, false, Some("carton")),
    c("Cloth", Textile, S, false, None),
    c("Newspaper", Paper, S, false, None),
    c("KeyChain", Decor, S, false, None),
    c("WateringCan", Decor, S, false, Some("watering can")),
    c("PaintingHanger", Decor, W, false, None),
    c("Painting", Decor, W, false, None),
    c("Statue", Decor, S, false, None),
    // --- Bedroom, new (13) ---
    c("CellPhone", Electronics, S, false, Some("cellular telephone")),
    c("LightSwitch", Electronics, W, false, None),
    c("Candle", Decor, S, false, Some("candle")),
    c("Bed", Furniture, F, true, Some("four-poster")),
    c("Lamp", Electronics, S, false, Some("table lamp")),
    c("Book", Paper, S, false, None),
    c("CreditCard", Paper, S, false, None),
    c("Pen", Paper, S, false, None),
    c("Pencil", Paper, S, false, None),
    c("Blinds", Textile, W, false, Some("window shade")),
    c("Laptop", Electronics, S, false, Some("laptop")),
    c("AlarmClock", Electronics, S, false, Some("analog clock")),
    c("Mirror", Decor, W, false, None),
    // --- Bathroom, new (8) ---
    c("SprayBottle", Toiletry, S, false, None),
    c("TowelHolder", Structure, W, false, None),
    c("Watch", Electronics, S, false, Some("digital watch")),
    c("ToiletPaper", Paper, WS, false, Some("toilet tissue")),
    c("ShowerDoor", Toiletry, W, false, Some("shower curtain")),
    c("SoapBottle", Toiletry, S, false, Some("soap dispenser")),
    c("SoapBar", Toiletry, S, false, None),
    c("Towel", Textile, WS, false, Some("bath towel")),
    // --- Structural, never targets (11); counters are TableTop ---
    c("Wall", Structure, &[], false, None),
    c("Window", Structure, W, false, None),
    c("Door", Structure, W, false, None),
    c("Toilet", Toiletry, F, true, Some("toilet seat")),
    c("Bathtub", Toiletry, F, true, Some("bathtub")),
    c("Sofa", Furniture, F, true, Some("studio couch")),
    c("ArmChair", Furniture, F, false, None),
    c("Dresser", Furniture, F, true, None),
    c("Shelf", Furniture, F, true, None),
    c("Desk", Furniture, F, true, Some("desk")),
    c("Nightstand", Furniture, F, true, None),
];

/// Total number of classes (targets + structural).
pub const NUM_CLASSES: usize = CLASSES.len();

impl Class {
    /// Looks a class up by its exact CamelCase name.
    pub fn from_name(name: &str) -> Option<Class> {
        CLASSES
            .iter()
            .position(|c| c.name == name)
            .map(|i| Class(i as u8))
    }

    pub fn info(self) -> &'static ClassInfo {
        &CLASSES[self.0 as usize]
    }

    pub fn name(self) -> &'static str {
        self.info().name
    }

    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// True for the 53 target categories (graph nodes).
    pub fn is_category(self) -> bool {
        self.index() < NUM_CATEGORIES
    }

    /// Target categories in graph-node order.
    pub fn categories() -> impl Iterator<Item = Class> {
        (0..NUM_CATEGORIES as u8).map(Class)
    }

    /// Every class, targets first.
    pub fn all() -> impl Iterator<Item = Class> {
        (0..NUM_CLASSES as u8).map(Class)
    }

    /// Panics on an unknown name: for the static tables below only.
    const fn named(name: &str) -> Class {
        let mut i = 0;
        while i < CLASSES.len() {
            if const_str_eq(CLASSES[i].name, name) {
                return Class(i as u8);
            }
            i += 1;
        }
        panic!("unknown class name in a static table");
    }
}

const fn const_str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

impl std::fmt::Display for Class {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Class {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Class {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Class, D::Error> {
        let name = String::deserialize(d)?;
        Class::from_name(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown object class '{name}'")))
    }
}

/// Well-known classes by name, for readable code in the generator and tests.
#[allow(non_upper_case_globals)]
pub mod names {
    use super::Class;
    macro_rules! named {
        ($($id:ident),* $(,)?) => { $(pub const $id: Class = Class::named(stringify!($id));)* };
    }
    #[rustfmt::skip]
    named!(
        HousePlant, StoveKnob, Sink, TableTop, Potato, Bread, Tomato, Knife, Cabinet, Fridge,
        Container, ButterKnife, Lettuce, Pan, Bowl, CoffeeMachine, StoveBurner, Plate, Mug,
        Apple, Microwave, Toaster, Television, Chair, Box, Cloth, Newspaper, KeyChain,
        WateringCan, PaintingHanger, Painting, Statue, CellPhone, LightSwitch, Candle, Bed,
        Lamp, Book, CreditCard, Pen, Pencil, Blinds, Laptop, AlarmClock, Mirror, SprayBottle,
        TowelHolder, Watch, ToiletPaper, ShowerDoor, SoapBottle, SoapBar, Towel, Wall, Window,
        Door, Toilet, Bathtub, Sofa, ArmChair, Dresser, Shelf, Desk, Nightstand,
    );
}

use names::*;

#[rustfmt::skip]
static KITCHEN_TRAIN: [Class; 18] = [
    HousePlant, StoveKnob, Sink, TableTop, Potato, Bread, Tomato, Knife, Cabinet, Fridge,
    Container, ButterKnife, Lettuce, Pan, Bowl, CoffeeMachine, StoveBurner, Plate,
];
#[rustfmt::skip]
static KITCHEN_TEST: [Class; 4] = [Mug, Apple, Microwave, Toaster];
#[rustfmt::skip]
static LIVING_ROOM_TRAIN: [Class; 10] = [
    Television, HousePlant, Chair, TableTop, Box, Cloth, Newspaper, KeyChain, WateringCan,
    PaintingHanger,
];
#[rustfmt::skip]
static LIVING_ROOM_TEST: [Class; 2] = [Painting, Statue];
#[rustfmt::skip]
static BEDROOM_TRAIN: [Class; 19] = [
    Painting, HousePlant, CellPhone, LightSwitch, Candle, TableTop, Bed, Lamp, Statue, Book,
    CreditCard, KeyChain, Bowl, Pen, Box, Pencil, Blinds, Laptop, AlarmClock,
];
#[rustfmt::skip]
static BEDROOM_TEST: [Class; 3] = [Television, Mirror, Cabinet];
#[rustfmt::skip]
static BATHROOM_TRAIN: [Class; 11] = [
    SprayBottle, Painting, Candle, LightSwitch, Sink, Cabinet, TowelHolder, Watch, ToiletPaper,
    ShowerDoor, SoapBottle,
];
#[rustfmt::skip]
static BATHROOM_TEST: [Class; 2] = [SoapBar, Towel];

/// Names of the detector classes (the stand-in for ImageNet-1k scores), in
/// score-vector order, with the class each one responds to.
pub fn detector_classes() -> impl Iterator<Item = (Class, &'static str)> {
    Class::all().filter_map(|c| c.info().detector.map(|d| (c, d)))
}

/// Which classes a world has detectors for (each scores how much a view looks like
/// its class).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectorSet {
    /// The classes with an ImageNet-1k counterpart ([`detector_classes`]), as the
    /// paper's ImageNet scores: 27 of the 53 target categories have none.
    #[default]
    ImageNet,
    /// One detector per target category, in graph-node order ([`Class::categories`]).
    EveryCategory,
}

impl DetectorSet {
    /// The detector classes in score-vector order.
    pub fn classes(self) -> Vec<Class> {
        match self {
            DetectorSet::ImageNet => detector_classes().map(|(class, _)| class).collect(),
            DetectorSet::EveryCategory => Class::categories().collect(),
        }
    }

    /// Number C of detectors (length of the score vector).
    pub fn len(self) -> usize {
        match self {
            DetectorSet::ImageNet => num_detector_classes(),
            DetectorSet::EveryCategory => NUM_CATEGORIES,
        }
    }

    /// Never empty; here for clippy's `len` convention.
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// Per target category (graph node order, [`Class::categories`]), the index of
    /// its own detector in [`DetectorSet::classes`] order, if it has one.
    pub fn category_detectors(self) -> Vec<Option<usize>> {
        let detectors = self.classes();
        Class::categories()
            .map(|category| detectors.iter().position(|d| *d == category))
            .collect()
    }
}

/// A room type name that is none of the four ([`RoomType::parse`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown room type '{0}' (kitchen, living_room, bedroom, bathroom)")]
pub struct UnknownRoom(pub String);

impl std::str::FromStr for RoomType {
    type Err = UnknownRoom;
    /// [`RoomType::parse`]; every binary's `--room` reads it this way.
    fn from_str(text: &str) -> Result<RoomType, UnknownRoom> {
        RoomType::parse(text).ok_or_else(|| UnknownRoom(text.to_string()))
    }
}

/// Number of ImageNet detector classes ([`detector_classes`]).
pub fn num_detector_classes() -> usize {
    detector_classes().count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn the_split_covers_exactly_the_53_categories() {
        let mut union: BTreeSet<&Class> = BTreeSet::new();
        for room in RoomType::ALL {
            let train: BTreeSet<_> = room.train_categories().iter().collect();
            let test: BTreeSet<_> = room.test_categories().iter().collect();
            assert!(train.is_disjoint(&test), "{room}: train and test overlap");
            union.extend(train);
            union.extend(test);
        }
        assert_eq!(union.len(), NUM_CATEGORIES);
        assert!(union.iter().all(|c| c.is_category()));
    }

    #[test]
    fn names_are_unique_and_round_trip() {
        for class in Class::all() {
            assert_eq!(Class::from_name(class.name()), Some(class));
        }
        assert_eq!(Class::from_name("Spoon"), None);
    }

    #[test]
    fn fewer_than_half_the_categories_have_a_detector() {
        let with = Class::categories()
            .filter(|c| c.info().detector.is_some())
            .count();
        assert!(with * 2 < NUM_CATEGORIES, "{with} of 53 have detectors");
        assert_eq!(RoomType::parse("living_room"), Some(RoomType::LivingRoom));
        assert_eq!(RoomType::parse("Kitchen"), Some(RoomType::Kitchen));
    }
}
