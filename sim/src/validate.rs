//! Scene validation and JSON load/save. Every error names the problem (which
//! object, which cell, which class) so a person editing a scene file can fix it.

use crate::catalog::{Class, Mount};
use crate::scene::{Cell, Side};
use std::path::PathBuf;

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
    OffGrid { object: usize, class: Class, cell: Cell },
    /// An object refers to a cell outside the room footprint (inside a wall).
    #[error("object #{object} ({class}) is outside the room at {cell}")]
    OutsideRoom { object: usize, class: Class, cell: Cell },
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
    NotOnSurface { object: usize, class: Class, cell: Cell },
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
}
