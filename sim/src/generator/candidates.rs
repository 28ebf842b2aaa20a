//! Where an entry may go: candidate furniture positions (against a wall, free
//! standing, at the end of or inside a counter run) and the wall faces and surface
//! cells that match a placement spot.

use super::builder::*;
use super::*;

impl SceneBuilder {
    // --- Furniture candidates -------------------------------------------------------

    pub(super) fn furniture_candidates(&self, spot: &Spot, rng: &mut ChaCha8Rng) -> Vec<Vec<Cell>> {
        match spot {
            Spot::RunEnd { size } => self.run_end_candidates(size, rng),
            Spot::InRun { beside } => self.in_run_candidates(beside),
            Spot::AgainstWall { size } => self
                .wall_rects(size, rng)
                .into_iter()
                .map(|r| r.cells().collect())
                .collect(),
            Spot::Corner { size } => self
                .wall_rects(size, rng)
                .into_iter()
                .filter(|&r| {
                    perpendicular(r.back)
                        .iter()
                        .any(|&end| r.edge(end).iter().all(|&c| self.is_wall_face(c, end)))
                })
                .map(|r| r.cells().collect())
                .collect(),
            Spot::Beside {
                of,
                against_wall,
                size,
            } => {
                let rects = if *against_wall {
                    self.wall_rects(size, rng)
                } else {
                    self.free_rects(size, rng, false)
                };
                rects
                    .into_iter()
                    .filter(|&r| {
                        r.cells().any(|c| {
                            Side::ALL.iter().any(|&s| {
                                self.neighbour(c, s)
                                    .and_then(|n| self.class_at(n))
                                    .is_some_and(|k| of.contains(&k))
                            })
                        })
                    })
                    .map(|r| r.cells().collect())
                    .collect()
            }
            Spot::Facing { of, size } => self
                .wall_rects(size, rng)
                .into_iter()
                .filter(|&r| {
                    r.edge(r.back)
                        .iter()
                        .any(|&c| self.faces_any(c, r.back, of))
                })
                .map(|r| r.cells().collect())
                .collect(),
            Spot::FreeStanding { near, within, size } => self
                .free_rects(size, rng, true)
                .into_iter()
                .filter(|&r| {
                    near.is_empty()
                        || r.cells()
                            .filter_map(|c| self.distance_to(c, near))
                            .min()
                            .is_some_and(|d| d <= *within)
                })
                .map(|r| r.cells().collect())
                .collect(),
            Spot::Apart {
                from,
                beyond,
                against_wall,
                size,
            } => {
                let rects = if *against_wall {
                    self.wall_rects(size, rng)
                } else {
                    self.free_rects(size, rng, true)
                };
                rects
                    .into_iter()
                    .filter(|&r| {
                        r.cells()
                            .all(|c| self.distance_to(c, from).is_none_or(|d| d > *beyond))
                    })
                    .map(|r| r.cells().collect())
                    .collect()
            }
            _ => Vec::new(),
        }
    }

    /// A cell can take general furniture: free floor, not near the door, not in
    /// front of a counter.
    pub(super) fn can_furnish(&self, c: Cell) -> bool {
        let i = self.idx(c);
        self.is_free(c) && !self.door_zone[i] && !self.aisle[i]
    }

    pub(super) fn rect_at(
        &self,
        x0: u16,
        y0: u16,
        width: u16,
        height: u16,
        back: Side,
    ) -> Option<Rect> {
        (x0 + width <= self.width && y0 + height <= self.height).then_some(Rect {
            x0,
            y0,
            width,
            height,
            back,
        })
    }

    /// Rectangles of a drawn size with their back against a wall, every cell
    /// furnishable.
    pub(super) fn wall_rects(&self, size: &Size, rng: &mut ChaCha8Rng) -> Vec<Rect> {
        let along = rng.random_range(size.along.clone());
        let depth = rng.random_range(size.depth.clone());
        let mut rects = Vec::new();
        for back in Side::ALL {
            let (w, h) = match back {
                Side::North | Side::South => (along, depth),
                Side::East | Side::West => (depth, along),
            };
            for c in self.all_cells() {
                let Some(r) = self.rect_at(c.x, c.y, w, h, back) else {
                    continue;
                };
                if r.cells().all(|c| self.can_furnish(c))
                    && r.edge(back).iter().all(|&c| self.is_wall_face(c, back))
                {
                    rects.push(r);
                }
            }
        }
        rects
    }

    /// Rectangles of a drawn size in either orientation, every cell furnishable;
    /// with `ring`, away from the walls and with free floor all around.
    pub(super) fn free_rects(&self, size: &Size, rng: &mut ChaCha8Rng, ring: bool) -> Vec<Rect> {
        let along = rng.random_range(size.along.clone());
        let depth = rng.random_range(size.depth.clone());
        let shapes = if along == depth {
            vec![(along, depth)]
        } else {
            vec![(along, depth), (depth, along)]
        };
        let mut rects = Vec::new();
        for (w, h) in shapes {
            for c in self.all_cells() {
                let Some(r) = self.rect_at(c.x, c.y, w, h, Side::North) else {
                    continue;
                };
                if !r.cells().all(|c| self.can_furnish(c)) {
                    continue;
                }
                if ring && !self.ring_is_free(r) {
                    continue;
                }
                rects.push(r);
            }
        }
        rects
    }

    /// Every cell around `r` (8 neighbours) is inside free floor.
    pub(super) fn ring_is_free(&self, r: Rect) -> bool {
        let (x0, y0) = (r.x0 as i32 - 1, r.y0 as i32 - 1);
        let (x1, y1) = (r.x0 as i32 + r.width as i32, r.y0 as i32 + r.height as i32);
        (y0..=y1).all(|y| {
            (x0..=x1).all(|x| {
                let interior = x > x0 && x < x1 && y > y0 && y < y1;
                interior
                    || (x >= 0
                        && y >= 0
                        && x < self.width as i32
                        && y < self.height as i32
                        && self.is_free(Cell::new(x as u16, y as u16)))
            })
        })
    }

    pub(super) fn run_end_candidates(&self, size: &Size, rng: &mut ChaCha8Rng) -> Vec<Vec<Cell>> {
        let along = rng.random_range(size.along.clone()) as usize;
        let depth = rng.random_range(size.depth.clone());
        let mut candidates = Vec::new();
        for run in &self.runs {
            if run.cells.len() <= along {
                continue;
            }
            let ends = [&run.cells[..along], &run.cells[run.cells.len() - along..]];
            for end in ends {
                if end.iter().any(|&c| !self.unclaimed_run[self.idx(c)]) {
                    continue;
                }
                let mut cells = end.to_vec();
                let inward = opposite(run.wall);
                let mut ok = true;
                for &c in end {
                    let mut at = c;
                    for _ in 1..depth {
                        match self.neighbour(at, inward) {
                            Some(n) if self.is_free(n) && !self.door_zone[self.idx(n)] => {
                                cells.push(n);
                                at = n;
                            }
                            _ => ok = false,
                        }
                    }
                }
                if ok {
                    candidates.push(cells);
                }
            }
        }
        candidates
    }

    pub(super) fn in_run_candidates(&self, beside: &[Class]) -> Vec<Vec<Cell>> {
        let mut candidates = Vec::new();
        for run in &self.runs {
            for (k, &c) in run.cells.iter().enumerate() {
                if !self.unclaimed_run[self.idx(c)] {
                    continue;
                }
                let unclaimed = |j: usize| {
                    run.cells
                        .get(j)
                        .is_some_and(|&n| self.unclaimed_run[self.idx(n)])
                };
                // Leave counter beside it (for the StoveKnob, the soap).
                let has_counter_beside = (k > 0 && unclaimed(k - 1)) || unclaimed(k + 1);
                if !has_counter_beside {
                    continue;
                }
                let touches = beside.is_empty()
                    || Side::ALL.iter().any(|&s| {
                        self.neighbour(c, s)
                            .and_then(|n| self.class_at(n))
                            .is_some_and(|k| beside.contains(&k))
                    });
                if touches {
                    candidates.push(vec![c]);
                }
            }
        }
        candidates
    }

    /// Splits every run's unclaimed stretches into pieces and claims each with
    /// probability `share`.
    pub(super) fn fill_runs(
        &mut self,
        class: Class,
        along: &RangeInclusive<u16>,
        share: f64,
        rng: &mut ChaCha8Rng,
    ) {
        let stretches: Vec<Vec<Cell>> = self
            .runs
            .iter()
            .flat_map(|run| {
                run.cells
                    .split(|&c| !self.unclaimed_run[self.idx(c)])
                    .filter(|s| !s.is_empty())
                    .map(<[Cell]>::to_vec)
                    .collect::<Vec<_>>()
            })
            .collect();
        for stretch in stretches {
            let mut start = 0;
            while start < stretch.len() {
                let length = (rng.random_range(along.clone()) as usize).min(stretch.len() - start);
                let piece = stretch[start..start + length].to_vec();
                start += length;
                if rng.random_bool(share) {
                    self.push_object(class, Placement::Furniture { cells: piece });
                }
            }
        }
    }

    /// Ends the furniture pass: unclaimed counter cells become floor, the agent's
    /// region is computed, and every piece of furniture must touch it.
    pub(super) fn finish_furniture(&mut self) -> Option<()> {
        self.unclaimed_run.iter_mut().for_each(|r| *r = false);
        let scene_cells = self.region_cells();
        for c in scene_cells {
            let i = self.idx(c);
            self.region[i] = true;
        }
        let all_reachable = self.objects.iter().all(|o| match &o.placement {
            Placement::Furniture { cells } => cells.iter().any(|&c| self.touches_region(c)),
            _ => true,
        });
        all_reachable.then_some(())
    }

    pub(super) fn region_cells(&self) -> Vec<Cell> {
        let mut seen = vec![false; self.inside.len()];
        let mut best: Vec<Cell> = Vec::new();
        for start in self.all_cells() {
            if !self.is_free(start) || seen[self.idx(start)] {
                continue;
            }
            let mut members = vec![start];
            seen[self.idx(start)] = true;
            let mut k = 0;
            while k < members.len() {
                let c = members[k];
                k += 1;
                for side in Side::ALL {
                    if let Some(n) = self.neighbour(c, side)
                        && self.is_free(n)
                        && !seen[self.idx(n)]
                    {
                        seen[self.idx(n)] = true;
                        members.push(n);
                    }
                }
            }
            if members.len() > best.len() {
                best = members;
            }
        }
        best
    }

    pub(super) fn in_region(&self, c: Cell) -> bool {
        self.region[self.idx(c)]
    }

    pub(super) fn touches_region(&self, c: Cell) -> bool {
        Side::ALL
            .iter()
            .any(|&s| self.neighbour(c, s).is_some_and(|n| self.in_region(n)))
    }

    // --- Wall and surface candidates ---------------------------------------------

    /// Free wall faces the agent can see from its region: the face's cell is in the
    /// region, or it is furniture with a region cell in front of it or beside it
    /// along the wall (a painting above a one-cell-deep sofa end).
    pub(super) fn visible_wall_faces(&self) -> Vec<(Cell, Side)> {
        self.wall_faces()
            .into_iter()
            .filter(|&(c, s)| self.faces_taken[self.idx(c)] & side_bit(s) == 0)
            .filter(|&(c, s)| {
                self.in_region(c)
                    || (self.furniture[self.idx(c)].is_some()
                        && std::iter::once(opposite(s))
                            .chain(perpendicular(s))
                            .any(|d| self.neighbour(c, d).is_some_and(|n| self.in_region(n))))
            })
            .collect()
    }

    pub(super) fn wall_face_matches(&self, c: Cell, side: Side, spot: &Spot) -> bool {
        match spot {
            Spot::Wall => true,
            Spot::WallAbove { of } => self.class_at(c).is_some_and(|k| of.contains(&k)),
            Spot::WallNear { of, within } => self.distance_to(c, of).is_some_and(|d| d <= *within),
            Spot::WallFacing { of } => self.faces_any(c, side, of),
            Spot::WallApart { from, beyond } => {
                self.distance_to(c, from).is_none_or(|d| d > *beyond)
            }
            _ => false,
        }
    }

    pub(super) fn surface_matches(&self, c: Cell, spot: &Spot) -> bool {
        let Some(support) = self.class_at(c) else {
            return false;
        };
        let i = self.idx(c);
        if !support.info().surface || self.surface_taken[i] || !self.touches_region(c) {
            return false;
        }
        let on_ok = |on: &[Class]| on.is_empty() || on.contains(&support);
        match spot {
            Spot::Surface { on } => on_ok(on),
            Spot::SurfaceNear { on, of, within } => {
                on_ok(on) && self.distance_to(c, of).is_some_and(|d| d <= *within)
            }
            Spot::SurfaceFacing { on, of } => {
                on_ok(on)
                    && Side::ALL
                        .iter()
                        .any(|&s| self.is_wall_face(c, s) && self.faces_any(c, s, of))
            }
            _ => false,
        }
    }

    /// Something of the `of` classes is in front of the wall face `side` of `c`.
    pub(super) fn faces_any(&self, c: Cell, side: Side, of: &[Class]) -> bool {
        let at = (c.x as i32, c.y as i32);
        of.iter()
            .flat_map(|k| &self.anchors[k.index()])
            .any(|t| priors::facing(at, side.delta(), (t.x as i32, t.y as i32)))
    }
}
