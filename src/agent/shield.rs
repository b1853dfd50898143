//! The wall shield (`agent.wall_shield`; Alshiekh et al. 2018, "Safe reinforcement
//! learning via shielding"): the agent chooses only among the maneuvers after which
//! the UAV can still circle inside the area, when any can.
//!
//! It reads the encoded observation's maneuver margins (`observation.maneuver_margins_m`,
//! `sim::walls`): a margin ≥ 0 means that one decision of the maneuver leaves a
//! hard-turn circle inside the walls. From such a pose, in calm air with an instant
//! bank, some maneuver always does, so a shielded policy is never lost to a wall it
//! could have avoided. Where no maneuver is allowed (a start already heading at a
//! wall) the shield lets the critic choose among all of them. It applies wherever the
//! critic chooses: greedy acting (in [`crate::agent::critic::Critic::forward`], and
//! so in the exported graph), ε-exploration, and the Double-DQN target's argmax,
//! which makes the learned Q the value of the shielded policy.

use crate::config::Config;
use crate::sim::task::Task;
use rand::Rng;
use tch::Tensor;

/// The Q-value a forbidden maneuver reads in the shielded output: below any value a
/// critic learns, so argmax never takes it.
pub const SHIELDED_Q: f64 = -1e9;

/// Where the margins lie in the encoded observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shield {
    /// Column of the first maneuver's margin.
    at: usize,
    /// Maneuvers (one margin each).
    n: usize,
}

impl Shield {
    /// The shield of a validated config (`None` without `agent.wall_shield`).
    pub fn of(cfg: &Config) -> Option<Shield> {
        cfg.agent.wall_shield.then(|| {
            let o = Task::from_config(cfg).observer;
            Shield {
                at: o.margins_at(),
                n: o.margins_dim(),
            }
        })
    }

    /// Whether maneuver `a` is allowed in the encoded observation `row`.
    fn allowed(&self, row: &[f32], a: usize) -> bool {
        let m = &row[self.at..self.at + self.n];
        m[a] >= 0.0 || m.iter().all(|&v| v < 0.0)
    }

    /// The first best allowed maneuver by `q` in `row`.
    pub fn argmax(&self, q: &[f32], row: &[f32]) -> usize {
        (0..q.len())
            .filter(|&a| self.allowed(row, a))
            .fold(None, |best: Option<usize>, a| match best {
                Some(b) if q[b] >= q[a] => Some(b),
                _ => Some(a),
            })
            .expect("some maneuver is always allowed")
    }

    /// A maneuver drawn uniformly among those allowed in `row`.
    pub fn random(&self, row: &[f32], rng: &mut impl Rng) -> usize {
        let allowed: Vec<usize> = (0..self.n).filter(|&a| self.allowed(row, a)).collect();
        allowed[rng.gen_range(0..allowed.len())]
    }

    /// `q` with every forbidden maneuver at [`SHIELDED_Q`], as tensor ops (traced into
    /// the export).
    ///
    /// # Shapes
    /// `obs: [B, D]` (encoded), `q: [B, n]` → `[B, n]`.
    pub fn mask(&self, obs: &Tensor, q: &Tensor) -> Tensor {
        let safe = obs.narrow(1, self.at as i64, self.n as i64).ge(0.0);
        let any = safe.any_dims([1].as_slice(), true);
        q.masked_fill(&safe.logical_not().logical_and(&any), SHIELDED_Q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Three maneuvers whose margins start at column 1 of a 4-wide row.
    const S: Shield = Shield { at: 1, n: 3 };

    #[test]
    fn only_maneuvers_with_a_margin_are_taken_unless_none_has_one() {
        let q = [5.0, 1.0, 3.0];
        assert_eq!(S.argmax(&q, &[9.0, -0.1, 0.2, 0.0]), 2, "the best safe one");
        assert_eq!(S.argmax(&q, &[9.0, 0.5, 0.0, -1.0]), 0);
        assert_eq!(S.argmax(&q, &[9.0, -0.1, -0.2, -0.3]), 0, "none safe: all");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100 {
            assert_ne!(S.random(&[0.0, -0.1, 0.2, 0.0], &mut rng), 0);
        }
    }

    /// The tensor mask agrees with the host-side argmax on every row.
    #[test]
    fn the_tensor_mask_agrees_with_the_argmax() {
        let rows: [[f32; 4]; 4] = [
            [9.0, -0.1, 0.2, 0.0],
            [9.0, 0.5, 0.0, -1.0],
            [9.0, -0.1, -0.2, -0.3],
            [0.0, -1.0, -1.0, 0.3],
        ];
        let q = [
            [5.0f32, 1.0, 3.0],
            [0.0, 2.0, 1.0],
            [1.0, 2.0, 3.0],
            [4.0, 3.0, 2.0],
        ];
        let obs = Tensor::from_slice(rows.as_flattened()).view([4, 4]);
        let qt = Tensor::from_slice(q.as_flattened()).view([4, 3]);
        let a: Vec<i64> = Vec::try_from(S.mask(&obs, &qt).argmax(1, false)).unwrap();
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(a[i] as usize, S.argmax(&q[i], row), "row {i}");
        }
    }
}
