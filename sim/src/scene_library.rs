//! Scenes from files: a directory of scene JSON files (the format `sim export`
//! writes) and a manifest, `scenes.json`, that assigns each file to a split.
//!
//! ```text
//! my-scenes/
//!   scenes.json          {"train": ["kitchen-01.json", ..], "val": [..], "test": [..]}
//!   kitchen-01.json      one scene each (room, index, footprint, objects)
//!   ..
//! ```
//!
//! File names in the manifest are relative to its directory. A library may hold
//! several room types; a run uses the scenes of its own. Loading checks everything
//! before anything runs, and the first problem found is reported with the file it is
//! in: a manifest that is not JSON or has other keys, a listed file that is missing,
//! a scene that does not validate (the object and the reason, see
//! [`crate::validate`]) or whose targets cannot be seen from anywhere, two scenes of
//! one room type with the same index (episodes name scenes by index), a file listed
//! twice.
//!
//! [`SceneSource`] is where a run's scenes come from: generated from the world seed
//! (the built-in benchmark) or a [`SceneLibrary`].

use crate::catalog::RoomType;
use crate::generator::Split;
use crate::scene::Scene;
use crate::validate::{SceneError, load_scene};
use crate::world::{World, WorldConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The manifest's file name inside a scene directory.
pub const MANIFEST_FILE: &str = "scenes.json";

/// The manifest: scene files per split, relative to the manifest's directory.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub train: Vec<String>,
    pub val: Vec<String>,
    pub test: Vec<String>,
}

impl Manifest {
    /// The files of `split`.
    pub fn files(&self, split: Split) -> &[String] {
        match split {
            Split::Train => &self.train,
            Split::Val => &self.val,
            Split::Test => &self.test,
        }
    }

    fn files_mut(&mut self, split: Split) -> &mut Vec<String> {
        match split {
            Split::Train => &mut self.train,
            Split::Val => &mut self.val,
            Split::Test => &mut self.test,
        }
    }
}

/// Why a scene directory cannot be used. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("cannot read scene manifest {}: {error}", path.display())]
    ReadManifest {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error(
        "scene manifest {} is not {{\"train\": [files], \"val\": [files], \"test\": [files]}}: {error}",
        path.display()
    )]
    ParseManifest {
        path: PathBuf,
        error: serde_json::Error,
    },
    #[error("scene manifest {} lists no scene file", path.display())]
    Empty { path: PathBuf },
    #[error("scene manifest {} lists {file} twice", manifest.display())]
    ListedTwice { manifest: PathBuf, file: String },
    #[error("{}", scene_error_text(file, error))]
    Scene { file: PathBuf, error: SceneError },
    #[error(
        "{} and {} are both {room} scene {index} (a room type's scenes need distinct indices)",
        first.display(),
        second.display()
    )]
    DuplicateIndex {
        room: RoomType,
        index: u32,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("scene manifest {} has no {room} scene in {split}", manifest.display())]
    MissingSplit {
        manifest: PathBuf,
        room: RoomType,
        split: &'static str,
    },
    #[error(
        "{}: no known target category of {room} can be reached from a start at least \
         {min_actions} actions away, so the scene cannot train (place one of: {targets})",
        file.display()
    )]
    NoTrainingTarget {
        file: PathBuf,
        room: RoomType,
        min_actions: u32,
        targets: String,
    },
    #[error("cannot write {}: {error}", path.display())]
    Write {
        path: PathBuf,
        error: std::io::Error,
    },
}

/// A scene error with its file named once: read and parse errors already hold it.
fn scene_error_text(file: &Path, error: &SceneError) -> String {
    match error {
        SceneError::Io { .. } | SceneError::Json { .. } => error.to_string(),
        _ => format!("{}: {error}", file.display()),
    }
}

/// One scene of a library: its split, where it came from, and the scene.
#[derive(Clone, Debug)]
pub struct LibraryScene {
    pub split: Split,
    pub file: PathBuf,
    pub scene: Scene,
}

/// A loaded and checked scene directory.
#[derive(Clone, Debug)]
pub struct SceneLibrary {
    manifest_path: PathBuf,
    /// In manifest order: train, then val, then test.
    scenes: Vec<LibraryScene>,
}

impl SceneLibrary {
    /// Reads `path` (a directory holding `scenes.json`, or the manifest itself) and
    /// every scene it lists, checking each against `world` (structure, and every
    /// present target visible from somewhere; [`World::check`]).
    pub fn load(path: &Path, world: &WorldConfig) -> Result<SceneLibrary, LibraryError> {
        let manifest_path = if path.is_dir() {
            path.join(MANIFEST_FILE)
        } else {
            path.to_path_buf()
        };
        let text = std::fs::read_to_string(&manifest_path).map_err(|error| {
            LibraryError::ReadManifest {
                path: manifest_path.clone(),
                error,
            }
        })?;
        let manifest: Manifest =
            serde_json::from_str(&text).map_err(|error| LibraryError::ParseManifest {
                path: manifest_path.clone(),
                error,
            })?;
        let dir = manifest_path.parent().unwrap_or(Path::new("."));
        let mut scenes: Vec<LibraryScene> = Vec::new();
        let mut listed = std::collections::BTreeSet::new();
        for split in Split::ALL {
            for name in manifest.files(split) {
                if !listed.insert(name.as_str()) {
                    return Err(LibraryError::ListedTwice {
                        manifest: manifest_path.clone(),
                        file: name.clone(),
                    });
                }
                let file = dir.join(name);
                let scene = load_scene(&file)
                    .and_then(|scene| World::check(&scene, world).map(|()| scene))
                    .map_err(|error| LibraryError::Scene {
                        file: file.clone(),
                        error,
                    })?;
                if let Some(other) = scenes
                    .iter()
                    .find(|s| s.scene.room == scene.room && s.scene.index == scene.index)
                {
                    return Err(LibraryError::DuplicateIndex {
                        room: scene.room,
                        index: scene.index,
                        first: other.file.clone(),
                        second: file,
                    });
                }
                scenes.push(LibraryScene { split, file, scene });
            }
        }
        if scenes.is_empty() {
            return Err(LibraryError::Empty {
                path: manifest_path,
            });
        }
        Ok(SceneLibrary {
            manifest_path,
            scenes,
        })
    }

    /// Where the manifest is.
    pub fn manifest_path(&self) -> &Path {
        &self.manifest_path
    }

    /// Every scene, in manifest order.
    pub fn all(&self) -> &[LibraryScene] {
        &self.scenes
    }

    /// The scenes of `room` in `split`, in index order.
    pub fn scenes(&self, room: RoomType, split: Split) -> Vec<Scene> {
        let mut scenes: Vec<Scene> = self
            .scenes
            .iter()
            .filter(|s| s.split == split && s.scene.room == room)
            .map(|s| s.scene.clone())
            .collect();
        scenes.sort_by_key(|s| s.index);
        scenes
    }

    /// The room types the library has scenes of.
    pub fn rooms(&self) -> Vec<RoomType> {
        let mut rooms: Vec<RoomType> = self.scenes.iter().map(|s| s.scene.room).collect();
        rooms.sort();
        rooms.dedup();
        rooms
    }

    /// Whether a `room` model can be trained and evaluated on these scenes: every
    /// split holds at least one `room` scene, and every training scene offers a known
    /// target from the world's training starts (compiles each training scene).
    pub fn check_trainable(&self, room: RoomType, world: &WorldConfig) -> Result<(), LibraryError> {
        for split in Split::ALL {
            if !self
                .scenes
                .iter()
                .any(|s| s.split == split && s.scene.room == room)
            {
                return Err(LibraryError::MissingSplit {
                    manifest: self.manifest_path.clone(),
                    room,
                    split: split.name(),
                });
            }
        }
        for entry in self
            .scenes
            .iter()
            .filter(|s| s.split == Split::Train && s.scene.room == room)
        {
            let compiled =
                World::compile(&entry.scene, world).map_err(|error| LibraryError::Scene {
                    file: entry.file.clone(),
                    error,
                })?;
            let targets = world.layout.train_categories(room);
            if targets.iter().all(|c| compiled.start_states(*c).is_empty()) {
                return Err(LibraryError::NoTrainingTarget {
                    file: entry.file.clone(),
                    room,
                    min_actions: world.min_start_actions.of(room),
                    targets: targets
                        .iter()
                        .map(|c| c.name())
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        }
        Ok(())
    }
}

/// Writes `scenes` (split, scene) as `<room>-<index>.json` files into `dir` with a
/// manifest listing them; returns the manifest's path. An existing manifest there is
/// replaced.
pub fn write_library(dir: &Path, scenes: &[(Split, Scene)]) -> Result<PathBuf, LibraryError> {
    std::fs::create_dir_all(dir).map_err(|error| LibraryError::Write {
        path: dir.to_path_buf(),
        error,
    })?;
    let mut manifest = Manifest::default();
    for (split, scene) in scenes {
        let name = format!("{}-{:02}.json", scene.room.slug(), scene.index);
        crate::validate::save_scene(&dir.join(&name), scene).map_err(|error| {
            LibraryError::Scene {
                file: dir.join(&name),
                error,
            }
        })?;
        manifest.files_mut(*split).push(name);
    }
    let path = dir.join(MANIFEST_FILE);
    // A manifest always serialises (three lists of strings).
    let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
    std::fs::write(&path, text + "\n").map_err(|error| LibraryError::Write {
        path: path.clone(),
        error,
    })?;
    Ok(path)
}

/// Where a run's scenes come from.
#[derive(Clone, Debug)]
pub enum SceneSource {
    /// The built-in benchmark: 30 scenes per room type generated from the world seed
    /// (1-20 train, 21-25 val, 26-30 test).
    Generated {
        world_seed: u64,
        /// How the generator places objects (the world's `layout`).
        layout: crate::priors::PlacementLayout,
    },
    /// A user's scene directory.
    Files(Arc<SceneLibrary>),
}

impl SceneSource {
    /// The scenes of `room` in `split`, in index order.
    pub fn scenes(&self, room: RoomType, split: Split) -> Vec<Scene> {
        match self {
            SceneSource::Generated { world_seed, layout } => {
                crate::generator::split_scenes_in(*layout, room, split, *world_seed)
            }
            SceneSource::Files(library) => library.scenes(room, split),
        }
    }

    /// The scene of `room` with index `index` in any split.
    pub fn scene(&self, room: RoomType, index: u32) -> Option<Scene> {
        match self {
            SceneSource::Generated { world_seed, layout } => Split::of(index)
                .map(|_| crate::generator::generate_scene_in(*layout, room, index, *world_seed)),
            SceneSource::Files(library) => library
                .all()
                .iter()
                .find(|s| s.scene.room == room && s.scene.index == index)
                .map(|s| s.scene.clone()),
        }
    }

    /// The scene directory's manifest, for a library.
    pub fn manifest_path(&self) -> Option<&Path> {
        match self {
            SceneSource::Generated { .. } => None,
            SceneSource::Files(library) => Some(library.manifest_path()),
        }
    }
}
