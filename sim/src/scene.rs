//! Scenes as plain data: a room footprint on a 0.25 m grid, and the objects in it.
//!
//! A [`Scene`] is what the generator produces and what users save, edit and load
//! as JSON. It says nothing about agents; `world` turns a validated scene into the
//! precomputed tables an environment steps on.
//!
//! Coordinates: cell `(x, y)` with `x` growing east (right in pictures) and `y`
//! growing south (down in pictures). Cell centres are at `((x + 0.5) * 0.25,
//! (y + 0.5) * 0.25)` metres.

use crate::catalog::{Class, RoomType};
use serde::{Deserialize, Serialize};

/// Grid cell size in metres *(AI2-THOR grid size 0.25)*.
pub const CELL_SIZE_M: f32 = 0.25;

/// A grid cell, written `[x, y]` in JSON.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(from = "[u16; 2]", into = "[u16; 2]")]
pub struct Cell {
    pub x: u16,
    pub y: u16,
}

impl Cell {
    pub const fn new(x: u16, y: u16) -> Cell {
        Cell { x, y }
    }

    /// The neighbour one step away, or `None` when it would leave `width x height`.
    pub fn offset(self, dx: i32, dy: i32, width: u16, height: u16) -> Option<Cell> {
        let x = self.x as i32 + dx;
        let y = self.y as i32 + dy;
        (x >= 0 && y >= 0 && x < width as i32 && y < height as i32)
            .then(|| Cell::new(x as u16, y as u16))
    }

    /// Centre of the cell in metres.
    pub fn centre_m(self) -> (f32, f32) {
        (
            (self.x as f32 + 0.5) * CELL_SIZE_M,
            (self.y as f32 + 0.5) * CELL_SIZE_M,
        )
    }
}

impl From<[u16; 2]> for Cell {
    fn from([x, y]: [u16; 2]) -> Cell {
        Cell { x, y }
    }
}

impl From<Cell> for [u16; 2] {
    fn from(c: Cell) -> [u16; 2] {
        [c.x, c.y]
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

/// One of the four faces of a cell.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Side {
    North,
    East,
    South,
    West,
}

impl Side {
    pub const ALL: [Side; 4] = [Side::North, Side::East, Side::South, Side::West];

    /// Grid offset towards the neighbour across this face.
    pub fn delta(self) -> (i32, i32) {
        match self {
            Side::North => (0, -1),
            Side::East => (1, 0),
            Side::South => (0, 1),
            Side::West => (-1, 0),
        }
    }

    /// Midpoint of this face of `cell`, in metres.
    pub fn face_midpoint_m(self, cell: Cell) -> (f32, f32) {
        let (cx, cy) = cell.centre_m();
        let (dx, dy) = self.delta();
        let half = CELL_SIZE_M / 2.0;
        (cx + dx as f32 * half, cy + dy as f32 * half)
    }
}

/// Where an object is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// Occupies these inside cells (blocks movement, rays and sight).
    Furniture { cells: Vec<Cell> },
    /// Hangs on the `side` face of inside cell `cell`; the cell across that face
    /// is outside the footprint (a wall). `cell` may be free floor or furniture
    /// (a painting above a sofa).
    Wall { cell: Cell, side: Side },
    /// Sits on the furniture cell `cell`, which must belong to a surface class.
    Surface { cell: Cell },
}

/// One object instance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Object {
    pub class: Class,
    pub placement: Placement,
}

/// A room: footprint plus objects. The JSON form is this struct, field for field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub room: RoomType,
    /// 1-based scene index within its room type (1-20 train, 21-25 val, 26-30 test),
    /// or any number for hand-made scenes.
    pub index: u32,
    /// Seed the scene was generated from; also seeds per-instance appearance jitter.
    pub seed: u64,
    pub width: u16,
    pub height: u16,
    /// `height` rows of `width` characters: `.` inside the room, `#` outside (wall).
    pub footprint: Vec<String>,
    pub objects: Vec<Object>,
}

impl Scene {
    /// True when `cell` is on the grid and inside the room footprint.
    /// Assumes a validated footprint (rows of `width` ASCII characters).
    pub fn is_inside(&self, cell: Cell) -> bool {
        cell.x < self.width
            && cell.y < self.height
            && self
                .footprint
                .get(cell.y as usize)
                .and_then(|row| row.as_bytes().get(cell.x as usize))
                == Some(&b'.')
    }

    /// Classes present in the scene (deduplicated, sorted).
    pub fn classes_present(&self) -> Vec<Class> {
        let mut v: Vec<Class> = self.objects.iter().map(|o| o.class).collect();
        v.sort();
        v.dedup();
        v
    }
}
