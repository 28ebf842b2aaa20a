//! What every ray of a compiled world meets, for probes of what a frame carries
//! (`sim probe`): [`RayRecord`] and [`World::ray_records`].

use super::{Grid, NUM_HEADINGS, Perception, RayHit, World};
use crate::catalog::{Class, names};
use crate::scene::CELL_SIZE_M;

/// One ray of one state: what it hit (furniture, a wall object or the bare `Wall`),
/// what sits on or hangs from that furniture cell, and how far away.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayRecord {
    pub state: u32,
    /// Index in the frame, left to right.
    pub ray: u16,
    pub hit: Class,
    /// The ray ended on a furniture cell (else on a wall face).
    pub on_furniture: bool,
    pub item: Option<Class>,
    pub distance_m: f32,
}

impl World {
    /// Every ray of every state with the classes it met, for probes of what a frame
    /// carries (recomputed from the scene on each call; nothing is stored).
    pub fn ray_records(&self) -> Vec<RayRecord> {
        let grid = match Grid::build(&self.scene) {
            Ok(grid) => grid,
            // compile() built the same grid from the same scene.
            Err(_) => unreachable!("a compiled world's scene builds its grid"),
        };
        let class_of = |entity: u32| match entity {
            Perception::BARE_WALL => names::Wall,
            e => self.scene.objects[e as usize - 1].class,
        };
        let mut records = Vec::with_capacity(self.num_states() * self.config.num_rays);
        for (rank, cell) in self.region_cells.iter().enumerate() {
            for heading in 0..NUM_HEADINGS {
                let state = (rank * NUM_HEADINGS + heading) as u32;
                grid.march_rays(*cell, heading, &self.config, |ray, hit| {
                    let (hit, on_furniture, item, distance_cells) = match hit {
                        RayHit::Nothing => return,
                        RayHit::Wall {
                            entity,
                            distance_cells,
                        } => (class_of(entity), false, None, distance_cells),
                        RayHit::Furniture {
                            entity,
                            item,
                            distance_cells,
                        } => (class_of(entity), true, item.map(class_of), distance_cells),
                    };
                    records.push(RayRecord {
                        state,
                        ray: ray as u16,
                        hit,
                        on_furniture,
                        item,
                        distance_m: distance_cells * CELL_SIZE_M,
                    });
                });
            }
        }
        records
    }
}
