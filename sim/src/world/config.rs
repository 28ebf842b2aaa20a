//! [`WorldConfig`]: how a scene is turned into a world, and the two world definitions
//! (v1, v2) as presets. docs/WORLD.md explains each setting and how v2's were chosen.

use crate::appearance;
use crate::catalog::{DetectorSet, RoomType};
use crate::priors::PlacementLayout;
use crate::validate::SceneError;
use crate::wordvec::NameVectors;
use serde::{Deserialize, Serialize};

/// Which definition of the world a [`WorldConfig`] follows (docs/WORLD.md). A label:
/// the config's fields are what a world is compiled with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WorldVersion {
    /// The first world: identity readable at any range, fixed family-structured
    /// appearances, starts anywhere the target is not visible.
    V1,
    /// Limited recognition range, per-world-seed appearances, minimum start distance.
    V2,
    /// The positive control: v2's looks and starts, a detector for every target
    /// category, small objects recognised only about as far as the success distance, every
    /// small target beside one furniture anchor, and names that carry nothing.
    Anchor,
    /// The anchor world with the spread kitchen (calibration round 3): no counters,
    /// five anchors that stand apart, one novel target at each of four.
    #[serde(rename = "anchor-spread")]
    AnchorSpread,
    /// The replication's world: anchor-spread with the bathroom rebuilt on the same
    /// principles (four anchors apart, one novel target at each; its split extended to
    /// four novel targets). Everything else, the kitchen included, as anchor-spread.
    #[serde(rename = "anchor-spread-bathroom")]
    AnchorSpreadBathroom,
}

impl WorldVersion {
    pub fn name(self) -> &'static str {
        match self {
            WorldVersion::V1 => "v1",
            WorldVersion::V2 => "v2",
            WorldVersion::Anchor => "anchor",
            WorldVersion::AnchorSpread => "anchor-spread",
            WorldVersion::AnchorSpreadBathroom => "anchor-spread-bathroom",
        }
    }

    /// Every version, in the order they were defined.
    pub const ALL: [WorldVersion; 5] = [
        WorldVersion::V1,
        WorldVersion::V2,
        WorldVersion::Anchor,
        WorldVersion::AnchorSpread,
        WorldVersion::AnchorSpreadBathroom,
    ];

    pub fn parse(text: &str) -> Option<WorldVersion> {
        WorldVersion::ALL.into_iter().find(|v| v.name() == text)
    }
}

impl std::fmt::Display for WorldVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A world name that is none of [`WorldVersion::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown world '{0}' (v1, v2, anchor, anchor-spread or anchor-spread-bathroom)")]
pub struct UnknownWorld(pub String);

impl std::str::FromStr for WorldVersion {
    type Err = UnknownWorld;
    fn from_str(text: &str) -> Result<WorldVersion, UnknownWorld> {
        WorldVersion::parse(text).ok_or_else(|| UnknownWorld(text.to_string()))
    }
}

/// Minimum shortest-path length (actions until the target is visible, without Stop)
/// of an episode start, per room type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MinStartActions {
    pub kitchen: u32,
    pub living_room: u32,
    pub bedroom: u32,
    pub bathroom: u32,
}

impl MinStartActions {
    /// Every room type alike.
    pub const fn all(actions: u32) -> MinStartActions {
        MinStartActions {
            kitchen: actions,
            living_room: actions,
            bedroom: actions,
            bathroom: actions,
        }
    }

    pub fn of(&self, room: RoomType) -> u32 {
        match room {
            RoomType::Kitchen => self.kitchen,
            RoomType::LivingRoom => self.living_room,
            RoomType::Bedroom => self.bedroom,
            RoomType::Bathroom => self.bathroom,
        }
    }
}

/// World v2's recognition range of small objects (surface and wall objects), metres.
pub const V2_SMALL_RECOGNITION_M: f32 = 1.5;
/// World v2's recognition range of furniture, metres.
pub const V2_FURNITURE_RECOGNITION_M: f32 = 3.0;
/// World v2's share of the family base in a class prototype.
pub const V2_FAMILY_WEIGHT: f32 = 0.25;
/// World v2's minimum start distance per room type, chosen on the random policy
/// (docs/WORLD.md): 5 actions, 6 in bathrooms, where 5 left the random policy
/// without Stop succeeding in 59.6% of training episodes (`sim stats`).
pub const V2_MIN_START_ACTIONS: MinStartActions = MinStartActions {
    kitchen: 5,
    living_room: 5,
    bedroom: 5,
    bathroom: 6,
};

/// The anchor world's recognition range of small objects, metres: the success
/// distance. Recognition measures to where a ray meets the object and success to its
/// cell centre, so a small target is recognised up to 1.12 m away (a wall target above
/// furniture 1.23 m), a few actions before success is possible (docs/WORLD.md, The
/// world's edges).
pub const ANCHOR_SMALL_RECOGNITION_M: f32 = 1.0;

/// How a scene is turned into a world: perception and success geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// The definition these settings follow (a label; see [`WorldConfig::v1`], [`WorldConfig::v2`]).
    pub version: WorldVersion,
    /// Success distance: a target counts as visible within this many metres *(paper: 1.0)*.
    pub visibility_m: f32,
    /// Horizontal field of view in degrees *(paper: 90)*.
    pub fov_deg: f32,
    /// Number of rays per frame, evenly across the field of view.
    pub num_rays: usize,
    /// Dimension A of appearance vectors.
    pub appearance_dim: usize,
    /// Maximum ray length in metres; farther hits read as "nothing" (depth 1).
    /// 5 m spans the largest generated living rooms.
    pub ray_range_m: f32,
    /// Small objects (surface and wall objects) are recognised within this many
    /// metres. Beyond it a ray's item slot reads zeros, a wall object reads as bare
    /// wall, and the detectors get nothing from them. `None`: at any range (v1).
    pub small_recognition_m: Option<f32>,
    /// Furniture is recognised within this many metres; beyond it the ray's hit slot
    /// reads the mean prototype of its family and the detectors get nothing from it.
    /// `None`: at any range (v1).
    pub furniture_recognition_m: Option<f32>,
    /// How class prototypes are made.
    pub appearance: appearance::AppearanceModel,
    /// Episode starts are at least this many actions from seeing the target.
    pub min_start_actions: MinStartActions,
    /// Which classes have detectors. Absent from configs written before it existed:
    /// the ImageNet set, as every such run used.
    #[serde(default)]
    pub detectors: DetectorSet,
    /// How the generator places objects: the standard tables, or the anchor world's
    /// (docs/WORLD.md). Absent from configs written before it existed: standard.
    #[serde(default)]
    pub layout: PlacementLayout,
    /// The built-in vectors of the category names (used unless a run names its own
    /// `--word-vectors` file). Absent from configs written before it existed: GloVe.
    #[serde(default)]
    pub names: NameVectors,
}

impl Default for WorldConfig {
    /// World v2 with the default world seed.
    fn default() -> WorldConfig {
        WorldConfig::v2(crate::generator::DEFAULT_WORLD_SEED)
    }
}

impl WorldConfig {
    /// World v1, as every run before world v2 used it.
    pub fn v1() -> WorldConfig {
        WorldConfig {
            version: WorldVersion::V1,
            visibility_m: 1.0,
            fov_deg: 90.0,
            num_rays: 16,
            appearance_dim: 8,
            ray_range_m: 5.0,
            small_recognition_m: None,
            furniture_recognition_m: None,
            appearance: appearance::AppearanceModel::FamilyOffsets,
            min_start_actions: MinStartActions::all(1),
            detectors: DetectorSet::ImageNet,
            layout: PlacementLayout::Standard,
            names: NameVectors::Glove,
        }
    }

    /// World v2 for the scenes of `world_seed` (its appearances are drawn from it).
    pub fn v2(world_seed: u64) -> WorldConfig {
        WorldConfig {
            version: WorldVersion::V2,
            small_recognition_m: Some(V2_SMALL_RECOGNITION_M),
            furniture_recognition_m: Some(V2_FURNITURE_RECOGNITION_M),
            appearance: appearance::AppearanceModel::Seeded {
                seed: world_seed,
                family_weight: V2_FAMILY_WEIGHT,
            },
            min_start_actions: V2_MIN_START_ACTIONS,
            ..WorldConfig::v1()
        }
    }

    /// The anchor world (the positive control, docs/WORLD.md) for the scenes of
    /// `world_seed`: v2's appearances and starts, small objects recognised only within
    /// the success distance, a detector for every target category, the anchor layout
    /// and random name vectors.
    pub fn anchor(world_seed: u64) -> WorldConfig {
        WorldConfig {
            version: WorldVersion::Anchor,
            small_recognition_m: Some(ANCHOR_SMALL_RECOGNITION_M),
            detectors: DetectorSet::EveryCategory,
            layout: PlacementLayout::Anchor,
            names: NameVectors::RandomGaussian,
            ..WorldConfig::v2(world_seed)
        }
    }

    /// The anchor world with the spread kitchen ([`PlacementLayout::Spread`]): what
    /// calibration round 3 changed (docs/WORLD.md); everything else as
    /// [`WorldConfig::anchor`].
    pub fn anchor_spread(world_seed: u64) -> WorldConfig {
        WorldConfig {
            version: WorldVersion::AnchorSpread,
            layout: PlacementLayout::Spread,
            ..WorldConfig::anchor(world_seed)
        }
    }

    /// The spread world with the spread bathroom too
    /// ([`PlacementLayout::SpreadBathroom`]): the replication's world (docs/WORLD.md,
    /// The spread bathroom); everything else as [`WorldConfig::anchor_spread`].
    pub fn anchor_spread_bathroom(world_seed: u64) -> WorldConfig {
        WorldConfig {
            version: WorldVersion::AnchorSpreadBathroom,
            layout: PlacementLayout::SpreadBathroom,
            ..WorldConfig::anchor_spread(world_seed)
        }
    }

    /// Reads a world definition written as JSON: the `world` object of a run's
    /// `config.json`, every field present (docs/WORLD.md lists them). The file is
    /// checked ([`WorldConfig::check`]) before it is returned.
    pub fn load(path: &std::path::Path) -> Result<WorldConfig, WorldFileError> {
        let text = std::fs::read_to_string(path).map_err(|error| WorldFileError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        let config: WorldConfig =
            serde_json::from_str(&text).map_err(|error| WorldFileError::Parse {
                path: path.to_path_buf(),
                error,
            })?;
        config.check().map_err(|error| WorldFileError::Invalid {
            path: path.to_path_buf(),
            error,
        })?;
        Ok(config)
    }

    /// The config of `version` for the scenes of `world_seed`.
    pub fn of_version(version: WorldVersion, world_seed: u64) -> WorldConfig {
        match version {
            WorldVersion::V1 => WorldConfig::v1(),
            WorldVersion::V2 => WorldConfig::v2(world_seed),
            WorldVersion::Anchor => WorldConfig::anchor(world_seed),
            WorldVersion::AnchorSpread => WorldConfig::anchor_spread(world_seed),
            WorldVersion::AnchorSpreadBathroom => WorldConfig::anchor_spread_bathroom(world_seed),
        }
    }

    /// Floats per frame: `num_rays * (2 * appearance_dim + 1)`.
    pub fn frame_len(&self) -> usize {
        self.num_rays * (2 * self.appearance_dim + 1)
    }

    pub fn check(&self) -> Result<(), SceneError> {
        let bad = |what: String| Err(SceneError::InvalidWorldConfig(what));
        if !(self.visibility_m.is_finite() && self.visibility_m > 0.0) {
            return bad(format!(
                "visibility_m must be > 0, got {}",
                self.visibility_m
            ));
        }
        if !(self.fov_deg.is_finite() && self.fov_deg > 0.0 && self.fov_deg < 360.0) {
            return bad(format!("fov_deg must be in (0, 360), got {}", self.fov_deg));
        }
        if !(1..=256).contains(&self.num_rays) {
            return bad(format!(
                "num_rays must be in 1..=256, got {}",
                self.num_rays
            ));
        }
        if !(1..=64).contains(&self.appearance_dim) {
            return bad(format!(
                "appearance_dim must be in 1..=64, got {}",
                self.appearance_dim
            ));
        }
        if !(self.ray_range_m.is_finite() && self.ray_range_m > 0.0) {
            return bad(format!("ray_range_m must be > 0, got {}", self.ray_range_m));
        }
        for (name, range) in [
            ("small_recognition_m", self.small_recognition_m),
            ("furniture_recognition_m", self.furniture_recognition_m),
        ] {
            if let Some(metres) = range
                && !(metres.is_finite() && metres > 0.0)
            {
                return bad(format!(
                    "{name} must be > 0 (or null: any range), got {metres}"
                ));
            }
        }
        if let appearance::AppearanceModel::Seeded { family_weight, .. } = self.appearance
            && !(family_weight.is_finite() && (0.0..=1.0).contains(&family_weight))
        {
            return bad(format!(
                "appearance.family_weight must be in [0, 1], got {family_weight}"
            ));
        }
        for room in RoomType::ALL {
            let actions = self.min_start_actions.of(room);
            if !(1..=200).contains(&actions) {
                return bad(format!(
                    "min_start_actions.{} must be in 1..=200, got {actions}",
                    room.slug()
                ));
            }
        }
        Ok(())
    }
}

/// Why a world definition file could not be used. The underlying error is part of
/// the message (not a `source`), so `{:#}` prints it once.
#[derive(Debug, thiserror::Error)]
pub enum WorldFileError {
    #[error("cannot read world file {}: {error}", path.display())]
    Read {
        path: std::path::PathBuf,
        error: std::io::Error,
    },
    #[error("world file {} is not a world definition: {error}", path.display())]
    Parse {
        path: std::path::PathBuf,
        error: serde_json::Error,
    },
    #[error("world file {}: {error}", path.display())]
    Invalid {
        path: std::path::PathBuf,
        error: SceneError,
    },
}
