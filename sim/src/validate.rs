//! Scene validation and JSON load/save. Every error names the problem (which
//! object, which cell, which class) so a person editing a scene file can fix it.
//!
//! [`validate`] checks structure only (shapes, placements, overlaps). Whether every
//! present target can be seen from where the agent walks is checked later, when
//! `world::World::compile` builds the reachability tables.
//!
//! Check order (the first problem found is the one reported):
//! 1. grid size and footprint rows ([`SceneError::Footprint`]), at least one floor
//!    cell ([`SceneError::NoFloor`]);
//! 2. per object, in file order: cells on the grid ([`SceneError::OffGrid`]) and
//!    inside the room ([`SceneError::OutsideRoom`]), placement kind allowed by the
//!    class ([`SceneError::MountNotAllowed`]), furniture shape
//!    ([`SceneError::BadFurnitureShape`]), wall objects against a wall
//!    ([`SceneError::NotOnWall`]);
//! 3. furniture overlaps ([`SceneError::Overlap`]);
//! 4. one wall object per face ([`SceneError::WallFaceTaken`]);
//! 5. small objects on surface furniture ([`SceneError::NotOnSurface`]), one per
//!    cell ([`SceneError::SurfaceTaken`]).

use crate::catalog::{Class, Mount};
use crate::scene::{Cell, Placement, Scene, Side};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Everything that can be wrong with a scene or a scene file.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read or written.
    #[error("cannot access scene file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file is not valid scene JSON (syntax, missing field, unknown class name).
    #[error("malformed scene JSON in {path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// Width/height out of range or footprint rows that do not match them.
    #[error("bad footprint: {0}")]
    Footprint(String),
    /// The footprint has no inside cell at all.
    #[error("the footprint has no floor cell")]
    NoFloor,
    /// An object refers to a cell outside the `width x height` grid.
    #[error("object #{object} ({class}) is off the grid at {cell}")]
    OffGrid {
        object: usize,
        class: Class,
        cell: Cell,
    },
    /// An object refers to a cell outside the room footprint (inside a wall).
    #[error("object #{object} ({class}) is outside the room at {cell}")]
    OutsideRoom {
        object: usize,
        class: Class,
        cell: Cell,
    },
    /// The class does not allow this kind of placement (a Fridge on a wall).
    #[error("object #{object}: {class} cannot be placed as {mount:?}")]
    MountNotAllowed {
        object: usize,
        class: Class,
        mount: Mount,
    },
    /// Furniture with no cells, or whose cells are not 4-connected.
    #[error("object #{object} ({class}): furniture cells must be non-empty and connected")]
    BadFurnitureShape { object: usize, class: Class },
    /// Two pieces of furniture claim the same cell.
    #[error("objects #{first} and #{second} both occupy cell {cell}")]
    Overlap {
        first: usize,
        second: usize,
        cell: Cell,
    },
    /// A wall object on a face that is not against the outside of the room.
    #[error("object #{object} ({class}) at {cell} {side:?} is not on a wall face")]
    NotOnWall {
        object: usize,
        class: Class,
        cell: Cell,
        side: Side,
    },
    /// Two wall objects on the same face.
    #[error("objects #{first} and #{second} hang on the same wall face {cell} {side:?}")]
    WallFaceTaken {
        first: usize,
        second: usize,
        cell: Cell,
        side: Side,
    },
    /// A small object not on a surface furniture cell.
    #[error("object #{object} ({class}) at {cell} is not on a surface")]
    NotOnSurface {
        object: usize,
        class: Class,
        cell: Cell,
    },
    /// Two small objects on one surface cell.
    #[error("objects #{first} and #{second} are both on surface cell {cell}")]
    SurfaceTaken {
        first: usize,
        second: usize,
        cell: Cell,
    },
    /// A present target category has no success state reachable from the start region.
    #[error("target {class} is present but cannot be seen from any reachable state")]
    UnreachableTarget { class: Class },
    /// A `world::WorldConfig` field is out of range (names the field and value).
    #[error("invalid world config: {0}")]
    InvalidWorldConfig(String),
}

/// Smallest allowed grid side, in cells: a 3 x 3 room is the least that has an
/// inside cell with walls around it.
pub const MIN_GRID_SIDE: u16 = 3;
/// Largest allowed grid side, in cells (16 m): rooms are far smaller, and the
/// bound keeps per-cell tables small.
pub const MAX_GRID_SIDE: u16 = 64;

/// Checks the structure of a scene; the first problem found wins (see the module
/// docs for the order).
pub fn validate(scene: &Scene) -> Result<(), SceneError> {
    check_footprint(scene)?;
    for (index, object) in scene.objects.iter().enumerate() {
        check_object(scene, index, object.class, &object.placement)?;
    }
    check_overlaps(scene)?;
    check_wall_faces(scene)?;
    check_surfaces(scene)?;
    Ok(())
}

fn check_footprint(scene: &Scene) -> Result<(), SceneError> {
    let sides = MIN_GRID_SIDE..=MAX_GRID_SIDE;
    if !sides.contains(&scene.width) || !sides.contains(&scene.height) {
        return Err(SceneError::Footprint(format!(
            "grid is {} x {} cells; width and height must be in {MIN_GRID_SIDE}..={MAX_GRID_SIDE}",
            scene.width, scene.height
        )));
    }
    if scene.footprint.len() != scene.height as usize {
        return Err(SceneError::Footprint(format!(
            "{} footprint rows for height {}",
            scene.footprint.len(),
            scene.height
        )));
    }
    for (y, row) in scene.footprint.iter().enumerate() {
        if row.chars().count() != scene.width as usize {
            return Err(SceneError::Footprint(format!(
                "row {y} has {} characters for width {}",
                row.chars().count(),
                scene.width
            )));
        }
        if let Some((x, bad)) = row
            .chars()
            .enumerate()
            .find(|(_, c)| *c != '.' && *c != '#')
        {
            return Err(SceneError::Footprint(format!(
                "row {y} column {x} is {bad:?}; use '.' for floor and '#' for wall"
            )));
        }
    }
    if !scene.footprint.iter().any(|row| row.contains('.')) {
        return Err(SceneError::NoFloor);
    }
    Ok(())
}

/// The cells an object refers to (its furniture cells, or the one cell it hangs
/// from or sits on).
fn placement_cells(placement: &Placement) -> &[Cell] {
    match placement {
        Placement::Furniture { cells } => cells,
        Placement::Wall { cell, .. } | Placement::Surface { cell } => std::slice::from_ref(cell),
    }
}

fn placement_mount(placement: &Placement) -> Mount {
    match placement {
        Placement::Furniture { .. } => Mount::Furniture,
        Placement::Wall { .. } => Mount::Wall,
        Placement::Surface { .. } => Mount::Surface,
    }
}

fn check_object(
    scene: &Scene,
    object: usize,
    class: Class,
    placement: &Placement,
) -> Result<(), SceneError> {
    for &cell in placement_cells(placement) {
        if cell.x >= scene.width || cell.y >= scene.height {
            return Err(SceneError::OffGrid {
                object,
                class,
                cell,
            });
        }
        if !scene.is_inside(cell) {
            return Err(SceneError::OutsideRoom {
                object,
                class,
                cell,
            });
        }
    }
    let mount = placement_mount(placement);
    if !class.info().mounts.contains(&mount) {
        return Err(SceneError::MountNotAllowed {
            object,
            class,
            mount,
        });
    }
    match placement {
        Placement::Furniture { cells } => {
            if !is_connected_shape(cells) {
                return Err(SceneError::BadFurnitureShape { object, class });
            }
        }
        Placement::Wall { cell, side } => {
            let (dx, dy) = side.delta();
            let across = cell.offset(dx, dy, scene.width, scene.height);
            if across.is_some_and(|c| scene.is_inside(c)) {
                return Err(SceneError::NotOnWall {
                    object,
                    class,
                    cell: *cell,
                    side: *side,
                });
            }
        }
        Placement::Surface { .. } => {}
    }
    Ok(())
}

/// True when `cells` is non-empty, has no repeated cell and is 4-connected.
fn is_connected_shape(cells: &[Cell]) -> bool {
    let Some(&first) = cells.first() else {
        return false;
    };
    let mut sorted = cells.to_vec();
    sorted.sort();
    sorted.dedup();
    if sorted.len() != cells.len() {
        return false;
    }
    let mut reached = vec![false; cells.len()];
    let mut stack = vec![first];
    reached[sorted.binary_search(&first).unwrap_or(0)] = true;
    let mut count = 1;
    while let Some(cell) = stack.pop() {
        for side in Side::ALL {
            let (dx, dy) = side.delta();
            let (x, y) = (cell.x as i32 + dx, cell.y as i32 + dy);
            if x < 0 || y < 0 {
                continue;
            }
            let neighbour = Cell::new(x as u16, y as u16);
            if let Ok(i) = sorted.binary_search(&neighbour)
                && !reached[i]
            {
                reached[i] = true;
                count += 1;
                stack.push(neighbour);
            }
        }
    }
    count == cells.len()
}

fn check_overlaps(scene: &Scene) -> Result<(), SceneError> {
    let mut owner: BTreeMap<Cell, usize> = BTreeMap::new();
    for (index, object) in scene.objects.iter().enumerate() {
        if let Placement::Furniture { cells } = &object.placement {
            for &cell in cells {
                if let Some(&first) = owner.get(&cell) {
                    return Err(SceneError::Overlap {
                        first,
                        second: index,
                        cell,
                    });
                }
                owner.insert(cell, index);
            }
        }
    }
    Ok(())
}

fn check_wall_faces(scene: &Scene) -> Result<(), SceneError> {
    let mut owner: BTreeMap<(Cell, Side), usize> = BTreeMap::new();
    for (index, object) in scene.objects.iter().enumerate() {
        if let Placement::Wall { cell, side } = object.placement {
            if let Some(&first) = owner.get(&(cell, side)) {
                return Err(SceneError::WallFaceTaken {
                    first,
                    second: index,
                    cell,
                    side,
                });
            }
            owner.insert((cell, side), index);
        }
    }
    Ok(())
}

fn check_surfaces(scene: &Scene) -> Result<(), SceneError> {
    let mut furniture_class: BTreeMap<Cell, Class> = BTreeMap::new();
    for object in &scene.objects {
        if let Placement::Furniture { cells } = &object.placement {
            furniture_class.extend(cells.iter().map(|&c| (c, object.class)));
        }
    }
    let mut owner: BTreeMap<Cell, usize> = BTreeMap::new();
    for (index, object) in scene.objects.iter().enumerate() {
        if let Placement::Surface { cell } = object.placement {
            let on_surface = furniture_class
                .get(&cell)
                .is_some_and(|below| below.info().surface);
            if !on_surface {
                return Err(SceneError::NotOnSurface {
                    object: index,
                    class: object.class,
                    cell,
                });
            }
            if let Some(&first) = owner.get(&cell) {
                return Err(SceneError::SurfaceTaken {
                    first,
                    second: index,
                    cell,
                });
            }
            owner.insert(cell, index);
        }
    }
    Ok(())
}

/// Parses scene JSON and validates it. `origin` names where the text came from
/// (a file path, or any label) in error messages.
pub fn parse_scene(json: &str, origin: &Path) -> Result<Scene, SceneError> {
    let scene: Scene = serde_json::from_str(json).map_err(|source| SceneError::Json {
        path: origin.to_path_buf(),
        source,
    })?;
    validate(&scene)?;
    Ok(scene)
}

/// Reads, parses and validates a scene file.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_scene(&text, path)
}

/// Validates `scene` and writes it as pretty JSON. The text goes to a temporary
/// file beside `path`, is flushed to disk and then renamed over `path`, so a
/// reader never sees a half-written scene. An invalid scene is refused (the file
/// would not load back).
pub fn save_scene(path: &Path, scene: &Scene) -> Result<(), SceneError> {
    validate(scene)?;
    let json = serde_json::to_string_pretty(scene).map_err(|source| SceneError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    let io_error = |source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file_name = path.file_name().ok_or_else(|| {
        io_error(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "the path has no file name",
        ))
    })?;
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(file_name);
    temp_name.push(format!(".tmp{}", std::process::id()));
    let temp_path = path.with_file_name(temp_name);
    let write = || -> std::io::Result<()> {
        let mut file = std::fs::File::create(&temp_path)?;
        file.write_all(json.as_bytes())?;
        file.write_all(b"\n")?;
        file.sync_all()?;
        std::fs::rename(&temp_path, path)
    };
    write().map_err(|source| {
        let _ = std::fs::remove_file(&temp_path);
        io_error(source)
    })
}
