//! Independent, reproducible RNG streams derived from one seed.
//!
//! Every consumer of randomness names its [`Domain`], so the training envs, the
//! held-out set and the final evaluation never share episodes even when a user
//! gives them the same seed number.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Who draws from a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    /// Starts of training episodes, one stream per env.
    TrainEnvs = 1,
    /// ε-greedy draws and replay sampling of the learner.
    Agent = 2,
    /// The held-out set evaluated during training.
    HeldOut = 3,
    /// The final evaluation (`uavroute eval`).
    Eval = 4,
    /// The random baseline policy.
    Baseline = 5,
    /// Starts of the demonstration episodes flown into the replay memory before
    /// training (`replay.demonstrations`).
    Demonstrations = 6,
}

/// SplitMix64 finaliser: decorrelates nearby seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Stream `index` of `domain` under `seed`.
pub fn stream_rng(seed: u64, domain: Domain, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ mix(domain as u64)));
    rng.set_stream(index);
    rng
}

/// A 64-bit seed for libraries that take one (torch's generator).
pub fn derived_seed(seed: u64, domain: Domain) -> i64 {
    (mix(seed ^ mix(domain as u64 + 100)) >> 1) as i64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_by_domain_and_index_and_repeat_by_seed() {
        let draw = |s, d, i| stream_rng(s, d, i).gen::<u64>();
        assert_eq!(draw(1, Domain::Eval, 0), draw(1, Domain::Eval, 0));
        assert_ne!(draw(1, Domain::Eval, 0), draw(1, Domain::HeldOut, 0));
        assert_ne!(draw(1, Domain::Eval, 0), draw(1, Domain::Eval, 1));
        assert_ne!(draw(1, Domain::Eval, 0), draw(2, Domain::Eval, 0));
    }
}
