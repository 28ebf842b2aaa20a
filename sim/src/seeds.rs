//! Seed derivation: how every random stream of a run follows from its explicit seeds
//! (world seed for scenes, run seed for initialisation and experience, eval seed for
//! episode lists). One place, so that no two streams can collide by accident.
//!
//! - scenes: [`crate::generator::scene_seed`] mixes (world seed, room, index);
//! - the model's initialisation: the run seed itself;
//! - the serial trainer's environments and action sampling: [`serial_stream_seed`];
//! - actor `k`'s environments and action sampling: [`actor_stream_seed`];
//! - evaluation episodes and their action sampling: mixed from the eval seed with
//!   [`splitmix64`] (see the `learner` crate's `eval` module).

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a fixed, well-mixing bijection on
/// u64, used instead of `std` hashing, whose output may change between releases.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed offset of the serial trainer's environment / action-sampling stream, so it
/// never coincides with the initialisation stream seeded by the run seed itself.
const SERIAL_SEED_SALT: u64 = 0x9e37_79b9_7f4a_7c15;

/// Multiplier mixing the update count into a resumed serial run's stream seed.
const RESUME_SEED_MIX: u64 = 0xd1b5_4a32_d192_ed03;

/// Added to the run seed before mixing in the actor id, so an actor's environment and
/// action-sampling stream never coincides with the learner's initialisation stream
/// (seeded by the run seed itself) nor with the serial trainer's stream.
const ACTOR_SEED_SALT: u64 = 0xa5a5_1f2e_3d4c_5b6a;

/// Odd 64-bit constant (2^64 / golden ratio) that spreads consecutive actor ids over
/// the seed space.
const ACTOR_SEED_STRIDE: u64 = 0x9e37_79b9_7f4a_7c15;

/// The seed of the serial trainer's environments and action sampling in a run seeded
/// `seed`, (re)started after `updates` updates: a resumed run continues with a fresh
/// stream rather than replaying the first one.
pub fn serial_stream_seed(seed: u64, updates: u64) -> u64 {
    seed ^ SERIAL_SEED_SALT ^ updates.wrapping_mul(RESUME_SEED_MIX)
}

/// The seed of actor `id`'s environments and action sampling in a run seeded `seed`:
/// distinct per actor, the same on every restart of that actor.
pub fn actor_stream_seed(seed: u64, id: u32) -> u64 {
    (seed ^ ACTOR_SEED_SALT).wrapping_add((u64::from(id) + 1).wrapping_mul(ACTOR_SEED_STRIDE))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_of_one_run_differ() {
        let seed = 7;
        let streams = [
            seed,
            serial_stream_seed(seed, 0),
            serial_stream_seed(seed, 100),
            actor_stream_seed(seed, 0),
            actor_stream_seed(seed, 1),
        ];
        for (i, a) in streams.iter().enumerate() {
            for b in &streams[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn splitmix64_is_the_published_finaliser() {
        // First output of SplitMix64 seeded 0 (reference implementation).
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
