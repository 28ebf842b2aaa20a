//! World v2's acceptance probe (`sim::probe`): names do not give away looks, and one
//! ray decodes a class up close but not beyond the recognition range; world v1 fails
//! the range part, which shows the probe can tell the two apart.

use sim::RoomType;
use sim::probe::{RoomProbe, probe_room};
use sim::world::WorldConfig;

fn probe(room: RoomType, v2: bool) -> RoomProbe {
    let seeds: Vec<u64> = (1..=20).collect();
    probe_room(room, &seeds, |seed| {
        if v2 {
            WorldConfig::v2(seed)
        } else {
            WorldConfig::v1()
        }
    })
    .unwrap()
}

#[test]
fn world_v2_passes_its_acceptance_probe() {
    for room in RoomType::ALL {
        let p = probe(room, true);
        assert!(
            p.name_to_look_accuracy <= 2.0 * p.name_to_look_chance,
            "{room}: names -> looks {:.3} vs chance {:.3}",
            p.name_to_look_accuracy,
            p.name_to_look_chance
        );
        assert!(
            p.name_to_look_r2 <= 0.05,
            "{room}: R^2 {:.3}",
            p.name_to_look_r2
        );
        assert!(
            p.ray_accuracy_within_1m >= 0.95,
            "{room}: one ray within 1 m {:.3}",
            p.ray_accuracy_within_1m
        );
        assert!(
            p.ray_accuracy_beyond_range <= 0.35,
            "{room}: one ray beyond range {:.3}",
            p.ray_accuracy_beyond_range
        );
        assert!(
            p.rays_within_1m > 1000 && p.rays_beyond_range > 100,
            "{room}: {p:?}"
        );
    }
}

#[test]
fn world_v1_shows_identity_at_any_range_and_looks_partly_follow_names() {
    let mut r2 = 0.0;
    for room in RoomType::ALL {
        let p = probe(room, false);
        assert!(
            p.ray_accuracy_beyond_range >= 0.9,
            "{room}: v1 beyond range {:.3}",
            p.ray_accuracy_beyond_range
        );
        r2 += p.name_to_look_r2 / 4.0;
    }
    assert!(
        r2 >= 0.1,
        "v1's looks follow the word vectors: mean R^2 {r2:.3}"
    );
}
