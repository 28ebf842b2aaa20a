//! What a ray shows and what the detectors make of it: appearance, blurred view,
//! recognition range and detector similarity per entity (bare wall, scene object),
//! and [`Perception::render_ray`], which writes one ray's slot of a frame.

use super::{DETECTOR_FALLOFF_M, RayHit, WorldConfig};
use crate::appearance;
use crate::catalog::names;
use crate::scene::{CELL_SIZE_M, Placement, Scene};

/// Appearance and detector lookup tables over "entities": entity 0 is a bare wall,
/// entity `i + 1` is scene object `i`.
pub(super) struct Perception {
    /// `[num_entities][A]`.
    appearance: Vec<f32>,
    /// `[num_entities][A]`: what a ray shows of the entity beyond its recognition
    /// range (bare wall for the wall itself and wall objects, family mean for
    /// furniture, zeros for surface objects).
    blurred: Vec<f32>,
    /// `[num_entities]`: the entity's recognition range in cells (infinite: any range).
    recognition_cells: Vec<f32>,
    /// `[num_entities][C]`: similarity of each entity to each detector prototype.
    detector_similarity: Vec<f32>,
    pub(super) num_detectors: usize,
}

impl Perception {
    pub(super) const BARE_WALL: u32 = 0;

    pub(super) fn new(scene: &Scene, cfg: &WorldConfig) -> Perception {
        let dim = cfg.appearance_dim;
        let model = &cfg.appearance;
        let bare_wall = model.prototype(names::Wall, dim);
        let cells = |metres: Option<f32>| metres.map_or(f32::INFINITY, |m| m / CELL_SIZE_M);
        let (small_cells, furniture_cells) = (
            cells(cfg.small_recognition_m),
            cells(cfg.furniture_recognition_m),
        );
        let mut appearance = bare_wall.clone();
        let mut blurred = bare_wall.clone();
        let mut recognition_cells = vec![f32::INFINITY];
        for (index, object) in scene.objects.iter().enumerate() {
            appearance.extend(model.instance(object.class, scene.seed, index, dim));
            match object.placement {
                Placement::Furniture { .. } => {
                    blurred.extend(model.family_mean(object.class.info().family, dim));
                    recognition_cells.push(furniture_cells);
                }
                Placement::Wall { .. } => {
                    blurred.extend_from_slice(&bare_wall);
                    recognition_cells.push(small_cells);
                }
                Placement::Surface { .. } => {
                    blurred.extend(std::iter::repeat_n(0.0, dim));
                    recognition_cells.push(small_cells);
                }
            }
        }
        let detectors = cfg.detectors.classes();
        let prototypes = model.detector_prototypes(&detectors, dim);
        let num_detectors = detectors.len();
        let detector_similarity = appearance
            .chunks_exact(dim)
            .flat_map(|seen| {
                prototypes
                    .chunks_exact(dim)
                    .map(|proto| appearance::similarity(seen, proto))
            })
            .collect();
        Perception {
            appearance,
            blurred,
            recognition_cells,
            detector_similarity,
            num_detectors,
        }
    }

    /// What a ray shows of `entity` at `distance_cells`, and whether it is recognised
    /// there (only then does it reach the detectors).
    fn seen_at(&self, entity: u32, distance_cells: f32, dim: usize) -> (&[f32], bool) {
        let e = entity as usize;
        if distance_cells <= self.recognition_cells[e] {
            (&self.appearance[e * dim..(e + 1) * dim], true)
        } else {
            (&self.blurred[e * dim..(e + 1) * dim], false)
        }
    }

    fn entity_similarity(&self, entity: u32) -> &[f32] {
        let c = self.num_detectors;
        &self.detector_similarity[entity as usize * c..(entity as usize + 1) * c]
    }

    /// Writes one ray's `[2A + 1]` slot and folds its detector evidence into
    /// `scores` (`[C]`, running max); where this ray raises a score, the detector's
    /// `geometry` (`[3C]`: bearing sines, bearing cosines, distances, each a block of
    /// C) becomes this ray's bearing (`bearing_rad` from the heading, positive to the
    /// right) and distance over the ray range.
    pub(super) fn render_ray(
        &self,
        (hit, bearing_rad): (RayHit, f32),
        cfg: &WorldConfig,
        slot: &mut [f32],
        (scores, geometry): (&mut [f32], &mut [f32]),
    ) {
        let dim = cfg.appearance_dim;
        let range_cells = cfg.ray_range_m / CELL_SIZE_M;
        let (entity, item, distance_cells) = match hit {
            RayHit::Nothing => {
                slot.fill(0.0);
                slot[2 * dim] = 1.0;
                return;
            }
            RayHit::Wall {
                entity,
                distance_cells,
            } => (entity, None, distance_cells),
            RayHit::Furniture {
                entity,
                item,
                distance_cells,
            } => (entity, item, distance_cells),
        };
        let (hit_view, hit_recognised) = self.seen_at(entity, distance_cells, dim);
        slot[..dim].copy_from_slice(hit_view);
        let item_recognised = match item {
            Some(item) => {
                let (item_view, recognised) = self.seen_at(item, distance_cells, dim);
                slot[dim..2 * dim].copy_from_slice(item_view);
                recognised.then_some(item)
            }
            None => {
                slot[dim..2 * dim].fill(0.0);
                None
            }
        };
        let depth = (distance_cells / range_cells).min(1.0);
        slot[2 * dim] = depth;
        // Detectors see only what is recognised; beyond that the env's noise is all.
        let attenuation = (-distance_cells * CELL_SIZE_M / DETECTOR_FALLOFF_M).exp();
        let hit_recognised = hit_recognised.then_some(entity);
        let c = self.num_detectors;
        let (sines, rest) = geometry.split_at_mut(c);
        let (cosines, distances) = rest.split_at_mut(c);
        for seen in hit_recognised.into_iter().chain(item_recognised) {
            for (detector, sim) in self.entity_similarity(seen).iter().enumerate() {
                let evidence = sim * attenuation;
                if evidence > scores[detector] {
                    scores[detector] = evidence;
                    sines[detector] = bearing_rad.sin();
                    cosines[detector] = bearing_rad.cos();
                    distances[detector] = depth;
                }
            }
        }
    }
}
