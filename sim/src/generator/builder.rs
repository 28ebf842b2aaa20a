//! One generation attempt: the footprint, the door, counter runs, furniture, the
//! agent's region, then wall and surface objects (the order of the module above).

use super::*;

/// Builds one scene from `seed`; `None` when this seed leads nowhere (no wall face
/// for the door, a piece of furniture cut off from the floor).
pub(super) fn try_generate(
    layout: PlacementLayout,
    room: RoomType,
    index: u32,
    seed: u64,
) -> Option<Scene> {
    let table = layout.table(room);
    let entries = layout.entries(room);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut builder = SceneBuilder::new(&table.footprint, &mut rng);
    builder.place_door(table, &mut rng)?;
    if let Some(counters) = &table.counters {
        builder.lay_counter_runs(counters, &mut rng);
    }
    // Furniture instances in table order: a second StoveBurner must find the first.
    for entry in entries.iter().copied().filter(|e| e.is_furniture()) {
        if let Some(count) = SceneBuilder::roll(entry, &mut rng) {
            let placed = builder.place_instances(entry, count, &mut rng);
            if entry.is_required() && placed == 0 {
                return None;
            }
        }
    }
    builder.finish_furniture()?;
    // Wall and surface objects: every present entry's first instance before any
    // extra instance, so that space runs out for the extras, not for a category.
    let present: Vec<(&PlacementPrior, u8)> = entries
        .iter()
        .copied()
        .filter(|e| !e.is_furniture())
        .filter_map(|e| SceneBuilder::roll(e, &mut rng).map(|count| (e, count)))
        .collect();
    for &(entry, _) in &present {
        let placed = builder.place_instances(entry, 1, &mut rng);
        // A required wall object (the spread bathroom's TowelHolder) is required as
        // furniture is: without it the attempt is discarded.
        if entry.is_required() && placed == 0 {
            return None;
        }
    }
    for &(entry, count) in &present {
        builder.place_instances(entry, count.saturating_sub(1), &mut rng);
    }
    Some(builder.into_scene(room, index, seed))
}

/// A counter run: cells along one wall, in order.
pub(super) struct CounterRun {
    /// The wall is across this side of every run cell.
    pub(super) wall: Side,
    pub(super) cells: Vec<Cell>,
}

/// A rectangle of cells with the side its back faces (for wall-bound furniture).
#[derive(Clone, Copy)]
pub(super) struct Rect {
    pub(super) x0: u16,
    pub(super) y0: u16,
    pub(super) width: u16,
    pub(super) height: u16,
    pub(super) back: Side,
}

impl Rect {
    pub(super) fn cells(self) -> impl Iterator<Item = Cell> {
        (self.y0..self.y0 + self.height)
            .flat_map(move |y| (self.x0..self.x0 + self.width).map(move |x| Cell::new(x, y)))
    }

    /// The cells along the given side of the rectangle.
    pub(super) fn edge(self, side: Side) -> Vec<Cell> {
        self.cells()
            .filter(|c| match side {
                Side::North => c.y == self.y0,
                Side::South => c.y == self.y0 + self.height - 1,
                Side::West => c.x == self.x0,
                Side::East => c.x == self.x0 + self.width - 1,
            })
            .collect()
    }
}

pub(super) fn perpendicular(side: Side) -> [Side; 2] {
    match side {
        Side::North | Side::South => [Side::West, Side::East],
        Side::East | Side::West => [Side::North, Side::South],
    }
}

pub(super) fn chebyshev(a: Cell, b: Cell) -> u16 {
    a.x.abs_diff(b.x).max(a.y.abs_diff(b.y))
}

pub(super) fn side_bit(side: Side) -> u8 {
    1 << side as u8
}

/// Mutable state of one attempt. Per-cell vectors are `[height * width]`, row-major.
pub(super) struct SceneBuilder {
    pub(super) width: u16,
    pub(super) height: u16,
    pub(super) inside: Vec<bool>,
    /// Index into `objects` of the furniture on each cell.
    pub(super) furniture: Vec<Option<u32>>,
    /// Free floor that furniture may never take: around the door.
    pub(super) door_zone: Vec<bool>,
    /// Free floor in front of a counter run (only the run's own end piece, the
    /// Fridge, may take it).
    pub(super) aisle: Vec<bool>,
    /// Counter run cells no entry has claimed yet (blocked while furniture is placed).
    pub(super) unclaimed_run: Vec<bool>,
    pub(super) runs: Vec<CounterRun>,
    /// Bitmask of wall faces taken, per cell ([`side_bit`]).
    pub(super) faces_taken: Vec<u8>,
    pub(super) surface_taken: Vec<bool>,
    /// The agent's region, computed after the furniture pass.
    pub(super) region: Vec<bool>,
    /// Cells of every placed instance, per class index (furniture: all its cells;
    /// wall objects: the cell they hang from; small objects: their cell).
    pub(super) anchors: Vec<Vec<Cell>>,
    pub(super) objects: Vec<Object>,
    pub(super) door_cell: Cell,
}

impl SceneBuilder {
    pub(super) fn new(prior: &FootprintPrior, rng: &mut ChaCha8Rng) -> SceneBuilder {
        let width = rng.random_range(prior.width.clone());
        let height = rng.random_range(prior.height.clone());
        let n = width as usize * height as usize;
        let mut inside = vec![true; n];
        if rng.random_bool(prior.l_shape_probability) {
            let notch_w = (width * rng.random_range(prior.notch_percent.clone()) / 100).max(1);
            let notch_h = (height * rng.random_range(prior.notch_percent.clone()) / 100).max(1);
            let (east, south) = (rng.random_bool(0.5), rng.random_bool(0.5));
            let xs = if east {
                width - notch_w..width
            } else {
                0..notch_w
            };
            let ys = if south {
                height - notch_h..height
            } else {
                0..notch_h
            };
            for y in ys {
                for x in xs.clone() {
                    inside[y as usize * width as usize + x as usize] = false;
                }
            }
        }
        SceneBuilder {
            width,
            height,
            inside,
            furniture: vec![None; n],
            door_zone: vec![false; n],
            aisle: vec![false; n],
            unclaimed_run: vec![false; n],
            runs: Vec::new(),
            faces_taken: vec![0; n],
            surface_taken: vec![false; n],
            region: vec![false; n],
            anchors: vec![Vec::new(); NUM_CLASSES],
            objects: Vec::new(),
            door_cell: Cell::new(0, 0),
        }
    }

    pub(super) fn idx(&self, c: Cell) -> usize {
        c.y as usize * self.width as usize + c.x as usize
    }

    pub(super) fn all_cells(&self) -> impl Iterator<Item = Cell> + use<> {
        let (w, h) = (self.width, self.height);
        (0..h).flat_map(move |y| (0..w).map(move |x| Cell::new(x, y)))
    }

    pub(super) fn neighbour(&self, c: Cell, side: Side) -> Option<Cell> {
        let (dx, dy) = side.delta();
        c.offset(dx, dy, self.width, self.height)
    }

    pub(super) fn is_inside(&self, c: Cell) -> bool {
        self.inside[self.idx(c)]
    }

    /// The face `side` of inside cell `c` is a wall face.
    pub(super) fn is_wall_face(&self, c: Cell, side: Side) -> bool {
        self.is_inside(c) && self.neighbour(c, side).is_none_or(|n| !self.is_inside(n))
    }

    /// Free floor while furniture is being placed: inside, no furniture, not an
    /// unclaimed counter cell.
    pub(super) fn is_free(&self, c: Cell) -> bool {
        let i = self.idx(c);
        self.inside[i] && self.furniture[i].is_none() && !self.unclaimed_run[i]
    }

    pub(super) fn touches_free(&self, c: Cell) -> bool {
        Side::ALL
            .iter()
            .any(|&s| self.neighbour(c, s).is_some_and(|n| self.is_free(n)))
    }

    pub(super) fn class_at(&self, c: Cell) -> Option<Class> {
        self.furniture[self.idx(c)].map(|o| self.objects[o as usize].class)
    }

    pub(super) fn distance_to(&self, c: Cell, classes: &[Class]) -> Option<u16> {
        classes
            .iter()
            .flat_map(|class| &self.anchors[class.index()])
            .map(|&a| chebyshev(a, c))
            .min()
    }

    pub(super) fn push_object(&mut self, class: Class, placement: Placement) {
        let object = self.objects.len() as u32;
        match &placement {
            Placement::Furniture { cells } => {
                for &c in cells {
                    let i = self.idx(c);
                    self.furniture[i] = Some(object);
                    self.unclaimed_run[i] = false;
                }
                self.anchors[class.index()].extend(cells);
            }
            Placement::Wall { cell, side } => {
                let i = self.idx(*cell);
                self.faces_taken[i] |= side_bit(*side);
                self.anchors[class.index()].push(*cell);
            }
            Placement::Surface { cell } => {
                let i = self.idx(*cell);
                self.surface_taken[i] = true;
                self.anchors[class.index()].push(*cell);
            }
        }
        self.objects.push(Object { class, placement });
    }

    // --- Door and counter runs --------------------------------------------------

    pub(super) fn wall_faces(&self) -> Vec<(Cell, Side)> {
        self.all_cells()
            .flat_map(|c| Side::ALL.map(|s| (c, s)))
            .filter(|&(c, s)| self.is_wall_face(c, s))
            .collect()
    }

    pub(super) fn place_door(&mut self, table: &RoomPriors, rng: &mut ChaCha8Rng) -> Option<()> {
        let faces = self.wall_faces();
        let &(cell, side) = faces.get(rng.random_range(0..faces.len().max(1)))?;
        self.door_cell = cell;
        let reach = table.door_clearance;
        for c in self.all_cells() {
            if chebyshev(c, cell) <= reach {
                let i = self.idx(c);
                self.door_zone[i] = self.inside[i];
            }
        }
        self.push_object(Door, Placement::Wall { cell, side });
        Some(())
    }

    /// Maximal straight lines of cells with a wall across `side`, per side.
    pub(super) fn wall_stretches(&self) -> Vec<(Side, Vec<Cell>)> {
        let mut stretches = Vec::new();
        for side in Side::ALL {
            let horizontal = matches!(side, Side::North | Side::South);
            let (lines, length) = if horizontal {
                (self.height, self.width)
            } else {
                (self.width, self.height)
            };
            for line in 0..lines {
                let mut current: Vec<Cell> = Vec::new();
                for along in 0..length {
                    let c = if horizontal {
                        Cell::new(along, line)
                    } else {
                        Cell::new(line, along)
                    };
                    if self.is_wall_face(c, side) {
                        current.push(c);
                    } else if !current.is_empty() {
                        stretches.push((side, std::mem::take(&mut current)));
                    }
                }
                if !current.is_empty() {
                    stretches.push((side, current));
                }
            }
        }
        stretches
    }

    pub(super) fn lay_counter_runs(&mut self, prior: &CounterPrior, rng: &mut ChaCha8Rng) {
        let wanted = rng.random_range(prior.runs.clone()) as usize;
        let min_length = *prior.length.start() as usize;
        let mut stretches = self.wall_stretches();
        stretches.shuffle(rng);
        for (wall, stretch) in stretches {
            if self.runs.len() == wanted {
                break;
            }
            // Usable pieces of the stretch: cells neither near the door nor taken.
            let usable = |c: &Cell| {
                let i = self.idx(*c);
                self.is_free(*c) && !self.door_zone[i] && !self.aisle[i]
            };
            let pieces: Vec<&[Cell]> = stretch
                .split(|c| !usable(c))
                .filter(|p| p.len() >= min_length)
                .collect();
            let Some(piece) = pieces.get(rng.random_range(0..pieces.len().max(1))) else {
                continue;
            };
            let length = (rng.random_range(prior.length.clone()) as usize).min(piece.len());
            let start = rng.random_range(0..=piece.len() - length);
            let cells = piece[start..start + length].to_vec();
            let front: Vec<Cell> = cells
                .iter()
                .filter_map(|&c| self.neighbour(c, opposite(wall)))
                .collect();
            // The aisle in front must be free floor that is not already someone's
            // counter; then the floor must stay connected.
            if front.len() != cells.len() || front.iter().any(|&f| !self.is_free(f)) {
                continue;
            }
            for &c in &cells {
                let i = self.idx(c);
                self.unclaimed_run[i] = true;
            }
            if !self.floor_is_connected() || !self.everything_touches_floor() {
                for &c in &cells {
                    let i = self.idx(c);
                    self.unclaimed_run[i] = false;
                }
                continue;
            }
            for &f in &front {
                let i = self.idx(f);
                self.aisle[i] = true;
            }
            self.runs.push(CounterRun { wall, cells });
        }
    }

    // --- Connectivity -------------------------------------------------------------

    /// All free floor is one 4-connected region (for the agent's moves, which cut no
    /// corners, 4-connectivity is exactly reachability).
    pub(super) fn floor_is_connected(&self) -> bool {
        let total = self.all_cells().filter(|&c| self.is_free(c)).count();
        let Some(start) = self.all_cells().find(|&c| self.is_free(c)) else {
            return false;
        };
        let mut seen = vec![false; self.inside.len()];
        let mut stack = vec![start];
        seen[self.idx(start)] = true;
        let mut reached = 1;
        while let Some(c) = stack.pop() {
            for side in Side::ALL {
                if let Some(n) = self.neighbour(c, side)
                    && self.is_free(n)
                    && !seen[self.idx(n)]
                {
                    seen[self.idx(n)] = true;
                    reached += 1;
                    stack.push(n);
                }
            }
        }
        reached == total
    }

    /// Every furniture piece and every unclaimed counter cell has free floor beside
    /// it, so the agent can get next to it.
    pub(super) fn everything_touches_floor(&self) -> bool {
        let pieces_ok = self.objects.iter().all(|o| match &o.placement {
            Placement::Furniture { cells } => cells.iter().any(|&c| self.touches_free(c)),
            _ => true,
        });
        pieces_ok
            && self
                .all_cells()
                .filter(|&c| self.unclaimed_run[self.idx(c)])
                .all(|c| self.touches_free(c))
    }

    /// Places furniture on `cells` if the floor stays connected and accessible;
    /// otherwise leaves the scene unchanged and returns false.
    pub(super) fn try_furniture(&mut self, class: Class, cells: Vec<Cell>) -> bool {
        let object = self.objects.len() as u32;
        let saved_run: Vec<bool> = cells
            .iter()
            .map(|&c| self.unclaimed_run[self.idx(c)])
            .collect();
        for &c in &cells {
            let i = self.idx(c);
            self.furniture[i] = Some(object);
            self.unclaimed_run[i] = false;
        }
        // Count the new piece in the accessibility check.
        self.objects.push(Object {
            class,
            placement: Placement::Furniture {
                cells: cells.clone(),
            },
        });
        let ok = self.floor_is_connected() && self.everything_touches_floor();
        self.objects.pop();
        for (&c, &was_run) in cells.iter().zip(&saved_run) {
            let i = self.idx(c);
            self.furniture[i] = None;
            self.unclaimed_run[i] = was_run;
        }
        if ok {
            self.push_object(class, Placement::Furniture { cells });
        }
        ok
    }

    // --- Entries --------------------------------------------------------------------

    /// Rolls an entry's presence and instance count: `None` when absent.
    pub(super) fn roll(entry: &PlacementPrior, rng: &mut ChaCha8Rng) -> Option<u8> {
        if !rng.random_bool(entry.presence) {
            return None;
        }
        Some(rng.random_range(entry.count.clone()))
    }

    /// Places up to `count` instances of `entry`, each at a spot drawn among those
    /// that still have a candidate, and returns how many it placed. A
    /// [`Spot::RunPieces`] entry fills the runs once (and counts as one).
    pub(super) fn place_instances(
        &mut self,
        entry: &PlacementPrior,
        count: u8,
        rng: &mut ChaCha8Rng,
    ) -> usize {
        let mut placed = 0;
        for _ in 0..count {
            let mut open: Vec<usize> = (0..entry.spots.len()).collect();
            while let Some(choice) = self.draw_spot(entry, &open, rng) {
                if self.place_at(entry.class, &entry.spots[choice].spot, rng) {
                    placed += 1;
                    break;
                }
                open.retain(|&s| s != choice);
            }
            if entry
                .spots
                .iter()
                .any(|s| matches!(s.spot, Spot::RunPieces { .. }))
            {
                break;
            }
        }
        placed
    }

    /// Draws one of the `open` spots in proportion to its weight.
    pub(super) fn draw_spot(
        &self,
        entry: &PlacementPrior,
        open: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Option<usize> {
        let total: f64 = open.iter().map(|&s| entry.spots[s].weight.max(0.0)).sum();
        if total <= 0.0 {
            return None;
        }
        let mut pick = rng.random::<f64>() * total;
        for &s in open {
            let weight = entry.spots[s].weight.max(0.0);
            if pick < weight {
                return Some(s);
            }
            pick -= weight;
        }
        open.iter()
            .rev()
            .find(|&&s| entry.spots[s].weight > 0.0)
            .copied()
    }

    /// Places one instance at `spot`; false when the spot has no usable candidate.
    pub(super) fn place_at(&mut self, class: Class, spot: &Spot, rng: &mut ChaCha8Rng) -> bool {
        match spot {
            Spot::RunPieces { along, share } => {
                self.fill_runs(class, along, *share, rng);
                true
            }
            Spot::Wall
            | Spot::WallAbove { .. }
            | Spot::WallNear { .. }
            | Spot::WallFacing { .. }
            | Spot::WallApart { .. } => {
                let faces: Vec<(Cell, Side)> = self
                    .visible_wall_faces()
                    .into_iter()
                    .filter(|&(c, s)| self.wall_face_matches(c, s, spot))
                    .collect();
                let Some(&(cell, side)) = faces.get(rng.random_range(0..faces.len().max(1))) else {
                    return false;
                };
                self.push_object(class, Placement::Wall { cell, side });
                true
            }
            Spot::Surface { .. } | Spot::SurfaceNear { .. } | Spot::SurfaceFacing { .. } => {
                let cells: Vec<Cell> = self
                    .all_cells()
                    .filter(|&c| self.surface_matches(c, spot))
                    .collect();
                let Some(&cell) = cells.get(rng.random_range(0..cells.len().max(1))) else {
                    return false;
                };
                self.push_object(class, Placement::Surface { cell });
                true
            }
            _ => {
                let mut candidates = self.furniture_candidates(spot, rng);
                candidates.shuffle(rng);
                candidates
                    .into_iter()
                    .take(FURNITURE_TRIES)
                    .any(|cells| self.try_furniture(class, cells))
            }
        }
    }
}

impl SceneBuilder {
    pub(super) fn into_scene(self, room: RoomType, index: u32, seed: u64) -> Scene {
        let footprint = (0..self.height)
            .map(|y| {
                (0..self.width)
                    .map(|x| {
                        if self.is_inside(Cell::new(x, y)) {
                            '.'
                        } else {
                            '#'
                        }
                    })
                    .collect()
            })
            .collect();
        Scene {
            room,
            index,
            seed,
            width: self.width,
            height: self.height,
            footprint,
            objects: self.objects,
        }
    }
}

pub(super) fn opposite(side: Side) -> Side {
    match side {
        Side::North => Side::South,
        Side::East => Side::West,
        Side::South => Side::North,
        Side::West => Side::East,
    }
}
