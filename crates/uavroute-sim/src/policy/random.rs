//! The `random` baseline (SPEC §9): uniformly random maneuvers from a seeded stream.

use crate::policy::Policy;
use crate::seeding::{stream_rng, Domain};
use crate::sim::observation::Observations;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Uniformly random maneuvers from a seeded stream.
pub struct RandomPolicy {
    rng: ChaCha8Rng,
    n_actions: usize,
}

impl RandomPolicy {
    pub fn new(n_actions: usize, seed: u64) -> RandomPolicy {
        RandomPolicy {
            rng: stream_rng(seed, Domain::Baseline, 0),
            n_actions,
        }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for a in actions.iter_mut() {
            *a = self.rng.gen_range(0..self.n_actions);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "random".into()
    }
}
