//! Sum-tree and min-tree over leaf priorities in flat arrays (no per-node allocation).
//!
//! Both trees share the leaf layout: leaf `i` is node `size + i`, node `j` has
//! children `2j` and `2j+1`, the root is node 1. Parents are recomputed from their
//! children on every update (never incrementally), in f64, so the totals cannot drift.

/// Proportional-sampling tree: O(log N) update, prefix-sum search and minimum.
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    size: usize,
    sum: Vec<f64>,
    min: Vec<f64>,
}

impl SumTree {
    /// A tree of `capacity` leaves, all zero (empty leaves are never sampled and do not
    /// count towards the minimum).
    pub fn new(capacity: usize) -> SumTree {
        let size = capacity.max(1).next_power_of_two();
        SumTree {
            size,
            sum: vec![0.0; 2 * size],
            min: vec![f64::INFINITY; 2 * size],
        }
    }

    /// Sets leaf `i` to `p ≥ 0` (finite) and refreshes its ancestors.
    pub fn set(&mut self, i: usize, p: f64) {
        debug_assert!(p.is_finite() && p >= 0.0);
        let mut j = self.size + i;
        self.sum[j] = p;
        self.min[j] = if p > 0.0 { p } else { f64::INFINITY };
        while j > 1 {
            j /= 2;
            self.sum[j] = self.sum[2 * j] + self.sum[2 * j + 1];
            self.min[j] = self.min[2 * j].min(self.min[2 * j + 1]);
        }
    }

    /// Leaf `i`'s value.
    pub fn get(&self, i: usize) -> f64 {
        self.sum[self.size + i]
    }

    /// Sum of all leaves.
    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// Smallest non-zero leaf (∞ when all are zero).
    pub fn min(&self) -> f64 {
        self.min[1]
    }

    /// The leaf where the running sum passes `u ∈ [0, total)`. Never returns a
    /// zero leaf while the total is positive, whatever the rounding at the edges.
    pub fn find(&self, mut u: f64) -> usize {
        let mut j = 1;
        while j < self.size {
            let left = self.sum[2 * j];
            let right = self.sum[2 * j + 1];
            if (u < left && left > 0.0) || right <= 0.0 {
                j *= 2;
            } else {
                u -= left;
                j = 2 * j + 1;
            }
        }
        j - self.size
    }

    /// [`SumTree::find`] of every `us[q]` into `out[q]`, all descents a level at a
    /// time: the same comparisons, but the loads of different descents do not wait for
    /// one another. With a batch of seeds the trees outgrow the cache and every level
    /// of a descent is a miss; overlapped, a batch's misses cost about one descent's.
    pub fn find_many(&self, us: &[f64], out: &mut Vec<usize>) {
        let mut u = us.to_vec();
        out.clear();
        out.resize(us.len(), 1);
        let mut width = 1;
        while width < self.size {
            for (j, u) in out.iter_mut().zip(u.iter_mut()) {
                let left = self.sum[2 * *j];
                let right = self.sum[2 * *j + 1];
                if (*u < left && left > 0.0) || right <= 0.0 {
                    *j *= 2;
                } else {
                    *u -= left;
                    *j = 2 * *j + 1;
                }
            }
            width *= 2;
        }
        for j in out.iter_mut() {
            *j -= self.size;
        }
    }

    /// [`SumTree::set`] of every `(leaf, p)` in order, the ancestors recomputed a
    /// level at a time afterwards. Every ancestor ends as the sum (and min) of its
    /// children's final values, as after the sets one by one, so the tree is the same
    /// bit for bit; the loads of one level overlap (see [`SumTree::find_many`]).
    pub fn set_many(&mut self, leaves: &[(usize, f64)]) {
        let mut nodes: Vec<usize> = Vec::with_capacity(leaves.len());
        for &(i, p) in leaves {
            debug_assert!(p.is_finite() && p >= 0.0);
            let j = self.size + i;
            self.sum[j] = p;
            self.min[j] = if p > 0.0 { p } else { f64::INFINITY };
            nodes.push(j);
        }
        let mut width = 1;
        while width < self.size {
            for j in nodes.iter_mut() {
                *j /= 2;
                self.sum[*j] = self.sum[2 * *j] + self.sum[2 * *j + 1];
                self.min[*j] = self.min[2 * *j].min(self.min[2 * *j + 1]);
            }
            width *= 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn totals_match_brute_force_after_a_million_updates() {
        let cap = 1000;
        let mut t = SumTree::new(cap);
        let mut brute = vec![0.0f64; cap];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for step in 0..1_000_000 {
            let i = rng.gen_range(0..cap);
            let p = if rng.gen_bool(0.05) {
                0.0
            } else {
                rng.gen_range(1e-6..1e3)
            };
            t.set(i, p);
            brute[i] = p;
            if step % 100_000 == 0 {
                let s: f64 = brute.iter().sum();
                assert!((t.total() - s).abs() <= 1e-9 * s);
            }
        }
        let s: f64 = brute.iter().sum();
        assert!((t.total() - s).abs() <= 1e-9 * s, "{} vs {s}", t.total());
        let m = brute
            .iter()
            .copied()
            .filter(|&p| p > 0.0)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(t.min(), m);
        for (i, &p) in brute.iter().enumerate() {
            assert_eq!(t.get(i), p);
        }
    }

    #[test]
    fn find_matches_a_linear_scan() {
        let mut t = SumTree::new(13);
        let ps = [
            0.5, 0.0, 2.0, 1.0, 0.0, 0.0, 3.0, 0.25, 1.0, 0.0, 0.0, 4.0, 0.0,
        ];
        for (i, &p) in ps.iter().enumerate() {
            t.set(i, p);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..10_000 {
            let u = rng.gen_range(0.0..t.total());
            let mut acc = 0.0;
            let expect = ps
                .iter()
                .position(|&p| {
                    acc += p;
                    u < acc
                })
                .unwrap();
            assert_eq!(t.find(u), expect, "u = {u}");
        }
        // Edges: 0 and the total itself land on non-zero leaves.
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(t.total()), 11);
    }

    /// The batched descents and updates are the one-by-one ones, bit for bit,
    /// repeated leaves and zero priorities included.
    #[test]
    fn batched_find_and_set_equal_one_by_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for cap in [1, 2, 5, 1000, 10_000] {
            let (mut a, mut b) = (SumTree::new(cap), SumTree::new(cap));
            for _ in 0..200 {
                let items: Vec<(usize, f64)> = (0..64)
                    .map(|_| {
                        let p = if rng.gen_bool(0.1) {
                            0.0
                        } else {
                            rng.gen_range(1e-6..1e3)
                        };
                        (rng.gen_range(0..cap), p)
                    })
                    .collect();
                for &(i, p) in &items {
                    a.set(i, p);
                }
                b.set_many(&items);
                assert_eq!(a, b, "capacity {cap}");
                let us: Vec<f64> = (0..64).map(|_| rng.gen::<f64>() * a.total()).collect();
                let mut got = vec![];
                b.find_many(&us, &mut got);
                let want: Vec<usize> = us.iter().map(|&u| a.find(u)).collect();
                assert_eq!(got, want);
            }
        }
    }
}
