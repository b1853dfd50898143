//! The instant wall filter in training (`filter.walls: instant`, `crate::filter`):
//! the learner chooses only among the maneuvers after which the UAV can still circle
//! inside the area, when any can.
//!
//! It reads the encoded observation's maneuver margins (`observation.maneuver_margins_m`),
//! which the sim crate's observer computes with the filter's own geometry
//! (`sim::walls`): a margin ≥ 0 exactly where the filter allows the maneuver (tested
//! there), so training needs no second copy of the test and masks a whole batch of
//! next states as one tensor op. It applies wherever the learner chooses: greedy and
//! ε-exploration acting, and the Double-DQN target's argmax, which makes the learned
//! Q the value of the filtered policy. Evaluation and export fly the network behind
//! the filter itself.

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
    /// The shield of a validated config (`None` unless `filter.walls: instant`, or
    /// without the margins it reads).
    pub fn of(cfg: &Config) -> Option<Shield> {
        if cfg.filter.walls != crate::config::WallTest::Instant {
            return None;
        }
        let o = Task::from_config(cfg).observer;
        (o.margins_dim() > 0).then(|| Shield {
            at: o.margins_at(),
            n: o.margins_dim(),
        })
    }

    /// Whether maneuver `a` is allowed in the encoded observation `row`: its margin
    /// is ≥ 0, or none is (the tensor mask's rule, NaN included).
    pub fn allowed(&self, row: &[f32], a: usize) -> bool {
        let m = &row[self.at..self.at + self.n];
        m[a] >= 0.0 || !m.iter().any(|&v| v >= 0.0)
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
        let n = (0..self.n).filter(|&a| self.allowed(row, a)).count();
        let k = rng.gen_range(0..n);
        (0..self.n)
            .filter(|&a| self.allowed(row, a))
            .nth(k)
            .expect("k < the allowed count")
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
        assert_eq!(
            S.argmax(&[1.0, 2.0, 2.0], &[9.0, 0.0, 0.3, 0.1]),
            1,
            "ties: the first"
        );
        assert_eq!(S.argmax(&[2.0, 2.0, 2.0], &[9.0, -1.0, 0.3, 0.1]), 1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100 {
            assert_ne!(S.random(&[0.0, -0.1, 0.2, 0.0], &mut rng), 0);
        }
    }

    /// A critic that would always fly straight on, shielded, never leaves the area
    /// from a start whose hard-turn circle lies inside it; unshielded, it leaves from
    /// most of them (starts within 3 km of a wall, any heading).
    #[test]
    fn a_shielded_policy_never_leaves_the_area_from_a_pose_that_can_circle() {
        use crate::evaluate::rollout;
        use crate::sim::task::{Outcome, Start};
        let mut c = Config::default();
        c.observation.encoding = crate::config::Encoding::Area;
        c.observation.maneuver_margins_m = Some(1000.0);
        c.filter.walls = crate::config::WallTest::Instant;
        c.validate().unwrap();
        let task = Task::from_config(&c);
        let walls = task.wall_lookahead().unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let h = task.half;
        let starts: Vec<Start> = (0..400)
            .map(|_| {
                let (along, inset) = (rng.gen_range(-h..h), rng.gen_range(0.0..3000.0));
                let (x, z) = [(h - inset, along), (along, inset - h)][rng.gen_range(0..2)];
                Start::at(x, z, rng.gen_range(0.0..std::f64::consts::TAU))
            })
            .filter(|s| {
                let p = crate::sim::dubins::Pose {
                    x: s.x,
                    z: s.z,
                    psi: s.psi,
                };
                walls.margin(p) >= 0.0
            })
            .collect();
        let straight = || {
            let critic = crate::agent::critic::Critic::new(
                task.obs_dim(),
                &[8],
                task.maneuvers.len(),
                false,
                tch::Device::Cpu,
            );
            tch::no_grad(|| {
                for (name, mut t) in critic.named_params() {
                    let _ = t.zero_();
                    if name == "l1.bias" {
                        let _ = t.get(0).fill_(1.0); // maneuver 0: level flight
                    }
                }
            });
            critic
        };
        let left = |critic: &mut crate::agent::critic::Critic| {
            let r = rollout::run(&task, critic, starts.clone(), 64, &[]).unwrap();
            r.ends
                .iter()
                .filter(|e| e.outcome == Outcome::LeftArea)
                .count()
        };
        assert!(starts.len() > 150, "{}", starts.len());
        assert_eq!(left(&mut straight().with_shield(Shield::of(&c))), 0);
        assert!(2 * left(&mut straight()) > starts.len());
    }

    /// The tensor mask agrees with the host-side argmax on every row.
    #[test]
    fn the_tensor_mask_agrees_with_the_argmax() {
        let rows: [[f32; 4]; 5] = [
            [9.0, -0.1, 0.2, 0.0],
            [9.0, 0.5, 0.0, -1.0],
            [9.0, -0.1, -0.2, -0.3],
            [0.0, -1.0, -1.0, 0.3],
            [9.0, -1.0, 0.3, 0.1],
        ];
        let q = [
            [5.0f32, 1.0, 3.0],
            [0.0, 2.0, 1.0],
            [1.0, 2.0, 3.0],
            [4.0, 3.0, 2.0],
            [2.0, 2.0, 2.0],
        ];
        let obs = Tensor::from_slice(rows.as_flattened()).view([5, 4]);
        let qt = Tensor::from_slice(q.as_flattened()).view([5, 3]);
        let a: Vec<i64> = Vec::try_from(S.mask(&obs, &qt).argmax(1, false)).unwrap();
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(a[i] as usize, S.argmax(&q[i], row), "row {i}");
        }
    }
}
