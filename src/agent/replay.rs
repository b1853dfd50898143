//! Experience replay (SPEC §6): proportional prioritized replay on a sum-tree
//! (paper eq. 12–16) or uniform replay, behind one type.
//!
//! Transitions live once in flat arrays, a ring of `capacity` slots; a sampled batch
//! is copied into reusable flat buffers that become one tensor per field. Each
//! transition carries its own bootstrap discount (`agent::nstep`): `γ^m`, or 0 after
//! a true termination.

use crate::agent::sumtree::SumTree;
use crate::config::{ReplayConfig, ReplayKind};
use crate::seeding::{stream_rng, Domain};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A priority update the memory cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    #[error("TD error {value} for transition {index} is not finite: the learner diverged")]
    NonFiniteTd { index: usize, value: f32 },
    #[error("index {index} is not a stored transition (memory holds {len})")]
    BadIndex { index: usize, len: usize },
    #[error("saved replay state does not fit: {0}")]
    BadState(String),
    #[error("{kept} demonstration transitions leave no room in replay.capacity = {capacity}")]
    NoRoom { kept: usize, capacity: usize },
}

/// The stored transitions, flat, one row per slot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Transitions {
    /// Encoded observations `[rows, obs_dim]`.
    pub obs: Vec<f32>,
    pub action: Vec<i64>,
    /// n-step return `Σ γ^k r` (the plain reward for n = 1).
    pub reward: Vec<f32>,
    /// Encoded observations n steps later `[rows, obs_dim]`.
    pub next_obs: Vec<f32>,
    /// Bootstrap factor of the target: `γ^m`, 0 after a true termination.
    pub discount: Vec<f32>,
}

impl Transitions {
    fn zeros(rows: usize, obs_dim: usize) -> Transitions {
        Transitions {
            obs: vec![0.0; rows * obs_dim],
            action: vec![0; rows],
            reward: vec![0.0; rows],
            next_obs: vec![0.0; rows * obs_dim],
            discount: vec![0.0; rows],
        }
    }

    /// The first `rows` rows.
    fn head(&self, rows: usize, obs_dim: usize) -> Transitions {
        Transitions {
            obs: self.obs[..rows * obs_dim].to_vec(),
            action: self.action[..rows].to_vec(),
            reward: self.reward[..rows].to_vec(),
            next_obs: self.next_obs[..rows * obs_dim].to_vec(),
            discount: self.discount[..rows].to_vec(),
        }
    }
}

/// Scalar state of the memory besides its arrays (saved in checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayMeta {
    pub len: usize,
    pub pos: usize,
    /// Largest `|δ| + ε` seen so far: new transitions enter with it.
    pub max_priority: f64,
    pub beta: f64,
    pub rng: ChaCha8Rng,
    /// Slots `0..kept` are never overwritten: the demonstrations
    /// (`replay.demonstrations`); the ring of the agent's transitions is the rest.
    #[serde(default)]
    pub kept: usize,
}

/// Everything a memory holds, for checkpoints: the stored rows, their leaf priorities
/// `p_i^α` (empty for uniform replay) and the scalar state.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayState {
    pub obs_dim: usize,
    pub data: Transitions,
    pub leaves: Vec<f64>,
    pub meta: ReplayMeta,
}

/// One sampled minibatch, flat, reused between samples.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub index: Vec<usize>,
    pub obs: Vec<f32>,
    pub action: Vec<i64>,
    pub reward: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub discount: Vec<f32>,
    /// Normalised importance-sampling weights (all 1 for uniform replay).
    pub weight: Vec<f32>,
    /// Rows that are kept demonstrations (`replay.demonstrations`).
    pub demonstration: Vec<bool>,
}

/// The replay memory.
#[derive(Debug, Clone)]
pub struct Replay {
    cfg: ReplayConfig,
    obs_dim: usize,
    data: Transitions,
    meta: ReplayMeta,
    /// Leaves hold `p_i^α`, `p_i = |δ_i| + ε` (eq. 12–13); `None` for uniform replay.
    tree: Option<SumTree>,
}

impl Replay {
    /// An empty memory of `obs_dim`-wide observations; its sampler draws from the run
    /// seed's agent domain.
    pub fn new(cfg: &ReplayConfig, obs_dim: usize, seed: u64) -> Replay {
        let meta = ReplayMeta {
            len: 0,
            pos: 0,
            max_priority: 1.0,
            beta: cfg.beta0,
            rng: stream_rng(seed, Domain::Agent, 1),
            kept: 0,
        };
        let tree = (cfg.kind == ReplayKind::Prioritized).then(|| SumTree::new(cfg.capacity));
        Replay {
            cfg: cfg.clone(),
            obs_dim,
            data: Transitions::zeros(cfg.capacity, obs_dim),
            meta,
            tree,
        }
    }

    /// A copy of the memory's state (the stored rows only).
    pub fn state(&self) -> ReplayState {
        ReplayState {
            obs_dim: self.obs_dim,
            data: self.data.head(self.meta.len, self.obs_dim),
            leaves: self.leaves(),
            meta: self.meta.clone(),
        }
    }

    /// Rebuilds a memory from saved state under `cfg`, which must be the config that
    /// saved it (the trainer refuses resume overrides of replay keys).
    pub fn restore(cfg: &ReplayConfig, s: ReplayState) -> Result<Replay, ReplayError> {
        let (len, d) = (s.meta.len, s.obs_dim);
        let bad = |m: String| Err(ReplayError::BadState(m));
        if len > cfg.capacity || s.meta.pos >= cfg.capacity {
            return bad(format!(
                "{len} transitions at slot {} do not fit replay.capacity = {}",
                s.meta.pos, cfg.capacity
            ));
        }
        // Before the ring wraps the next slot is the length; kept rows are never the
        // next slot.
        let (kept, pos) = (s.meta.kept, s.meta.pos);
        if kept > len || (kept > 0 && pos < kept) || (len < cfg.capacity && pos != len) {
            return bad(format!(
                "meta.kept = {kept} demonstration rows with {len} rows and next slot {pos}"
            ));
        }
        let t = &s.data;
        if t.obs.len() != len * d
            || t.next_obs.len() != len * d
            || t.action.len() != len
            || t.reward.len() != len
            || t.discount.len() != len
        {
            return bad(format!("arrays are not {len} rows of width {d}"));
        }
        let prioritized = cfg.kind == ReplayKind::Prioritized;
        if prioritized && s.leaves.len() != len {
            return bad(format!("{} leaf priorities for {len} rows", s.leaves.len()));
        }
        let mut r = Replay::new(cfg, d, 0);
        for (dst, src) in [
            (&mut r.data.obs, &t.obs),
            (&mut r.data.next_obs, &t.next_obs),
        ] {
            dst[..src.len()].copy_from_slice(src);
        }
        r.data.action[..len].copy_from_slice(&t.action);
        r.data.reward[..len].copy_from_slice(&t.reward);
        r.data.discount[..len].copy_from_slice(&t.discount);
        if let Some(tree) = &mut r.tree {
            for (i, &p) in s.leaves.iter().enumerate() {
                tree.set(i, p);
            }
        }
        r.meta = s.meta;
        Ok(r)
    }

    /// Leaf priorities `p_i^α` of the stored slots (empty for uniform replay).
    pub fn leaves(&self) -> Vec<f64> {
        match &self.tree {
            Some(t) => (0..self.meta.len).map(|i| t.get(i)).collect(),
            None => vec![],
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.meta.len
    }

    /// True before the first push.
    pub fn is_empty(&self) -> bool {
        self.meta.len == 0
    }

    /// Current IS exponent β.
    pub fn beta(&self) -> f64 {
        self.meta.beta
    }

    /// Keeps every row stored so far for the rest of the run (the demonstrations): later
    /// transitions wrap round the slots after them. Fails when no slot would be left.
    pub fn keep_stored(&mut self) -> Result<(), ReplayError> {
        if self.meta.len >= self.cfg.capacity {
            return Err(ReplayError::NoRoom {
                kept: self.meta.len,
                capacity: self.cfg.capacity,
            });
        }
        self.meta.kept = self.meta.len;
        Ok(())
    }

    /// Rows kept for the whole run ([`Replay::keep_stored`]).
    pub fn kept(&self) -> usize {
        self.meta.kept
    }

    /// Stores one transition over the oldest slot that is not kept, at the maximum
    /// priority so far.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: usize,
        reward: f32,
        next_obs: &[f32],
        discount: f32,
    ) {
        let (i, w) = (self.meta.pos, self.obs_dim);
        let d = &mut self.data;
        d.obs[i * w..(i + 1) * w].copy_from_slice(obs);
        d.next_obs[i * w..(i + 1) * w].copy_from_slice(next_obs);
        d.action[i] = action as i64;
        d.reward[i] = reward;
        d.discount[i] = discount;
        if let Some(t) = &mut self.tree {
            t.set(i, self.meta.max_priority.powf(self.cfg.alpha));
        }
        self.meta.pos = if i + 1 == self.cfg.capacity {
            self.meta.kept
        } else {
            i + 1
        };
        self.meta.len = (self.meta.len + 1).min(self.cfg.capacity);
    }
    /// Samples `k` transitions into `batch`: stratified over `k` equal segments of the
    /// priority mass with IS weights `(min_j P(j) / P(i))^β` (eq. 14–16), then anneals
    /// β by `β_inc`; or uniformly with weight 1.
    pub fn sample(&mut self, k: usize, batch: &mut Batch) {
        assert!(self.meta.len > 0, "sample from an empty memory");
        batch.index.clear();
        batch.weight.clear();
        match &self.tree {
            Some(t) => {
                let total = t.total();
                let seg = total / k as f64;
                let min_p = t.min();
                let us: Vec<f64> = (0..k)
                    .map(|j| ((j as f64 + self.meta.rng.gen::<f64>()) * seg).min(total))
                    .collect();
                t.find_many(&us, &mut batch.index);
                for &i in &batch.index {
                    batch
                        .weight
                        .push((min_p / t.get(i)).powf(self.meta.beta) as f32);
                }
                self.meta.beta = (self.meta.beta + self.cfg.beta_inc).min(1.0);
            }
            None => {
                for _ in 0..k {
                    batch.index.push(self.meta.rng.gen_range(0..self.meta.len));
                    batch.weight.push(1.0);
                }
            }
        }
        self.gather(batch);
    }

    fn gather(&self, b: &mut Batch) {
        let (d, w) = (&self.data, self.obs_dim);
        b.obs.clear();
        b.next_obs.clear();
        b.action.clear();
        b.reward.clear();
        b.discount.clear();
        b.demonstration.clear();
        for &i in &b.index {
            b.demonstration.push(i < self.meta.kept);
            b.obs.extend_from_slice(&d.obs[i * w..(i + 1) * w]);
            b.next_obs
                .extend_from_slice(&d.next_obs[i * w..(i + 1) * w]);
            b.action.push(d.action[i]);
            b.reward.push(d.reward[i]);
            b.discount.push(d.discount[i]);
        }
    }

    /// Sets `p_i = |δ_i| + ε` for the sampled transitions (no-op for uniform replay).
    /// A non-finite δ is refused: it would poison every later sample.
    pub fn update_priorities(
        &mut self,
        index: &[usize],
        td_abs: &[f32],
    ) -> Result<(), ReplayError> {
        let Some(t) = &mut self.tree else {
            return Ok(());
        };
        // Checked before any is set: a refused batch changes nothing.
        let mut leaves = Vec::with_capacity(index.len());
        let mut max_p = self.meta.max_priority;
        for (&i, &d) in index.iter().zip(td_abs) {
            if !d.is_finite() {
                return Err(ReplayError::NonFiniteTd { index: i, value: d });
            }
            if i >= self.meta.len {
                return Err(ReplayError::BadIndex {
                    index: i,
                    len: self.meta.len,
                });
            }
            let p = d.abs() as f64 + self.cfg.priority_eps;
            max_p = max_p.max(p);
            leaves.push((i, p.powf(self.cfg.alpha)));
        }
        self.meta.max_priority = max_p;
        t.set_many(&leaves);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(kind: ReplayKind, capacity: usize) -> ReplayConfig {
        ReplayConfig {
            kind,
            capacity,
            ..ReplayConfig::default()
        }
    }

    fn fill(r: &mut Replay, n: usize) {
        for i in 0..n {
            let o = [i as f32, 0.0, 0.0];
            r.push(&o, i % 5, i as f32, &o, (i % 7) as f32 * 0.1);
        }
    }

    #[test]
    fn wraps_around_at_capacity() {
        let mut r = Replay::new(&cfg(ReplayKind::Prioritized, 8), 3, 1);
        fill(&mut r, 13);
        assert_eq!(r.len(), 8);
        assert_eq!(r.meta.pos, 5);
        // Slots 0..5 hold transitions 8..13, slots 5..8 hold 5..8.
        let rewards: Vec<f32> = r.data.reward.clone();
        assert_eq!(rewards, [8.0, 9.0, 10.0, 11.0, 12.0, 5.0, 6.0, 7.0]);
        assert_eq!(r.data.obs[3 * 3], 11.0);
    }

    #[test]
    fn kept_rows_are_never_overwritten_and_survive_a_restore() {
        let c = cfg(ReplayKind::Prioritized, 8);
        let mut r = Replay::new(&c, 3, 1);
        fill(&mut r, 3);
        r.keep_stored().unwrap();
        fill(&mut r, 9);
        // The ring is slots 3..8: of the 9 later pushes (rewards 0..9) the last 5 remain.
        assert_eq!(&r.data.reward[..3], &[0.0, 1.0, 2.0], "kept rows changed");
        let mut ring = r.data.reward[3..].to_vec();
        ring.sort_by(f32::total_cmp);
        assert_eq!(ring, [4.0, 5.0, 6.0, 7.0, 8.0]);
        assert_eq!(
            r.meta.pos, 7,
            "9 pushes from slot 3 round a ring of 5 end before slot 7"
        );
        let back = Replay::restore(&c, r.state()).unwrap();
        assert_eq!(back.kept(), 3);
        let mut b = back.clone();
        fill(&mut b, 20);
        assert_eq!(&b.data.reward[..3], &[0.0, 1.0, 2.0]);
        let mut full = Replay::new(&c, 3, 1);
        fill(&mut full, 8);
        assert!(full.keep_stored().is_err(), "no slot would be left");
    }

    #[test]
    fn sampling_distribution_matches_priorities_chi_square() {
        let n = 20;
        let mut c = cfg(ReplayKind::Prioritized, n);
        c.beta_inc = 0.0;
        let mut r = Replay::new(&c, 3, 3);
        fill(&mut r, n);
        let td: Vec<f32> = (0..n).map(|i| (i as f32 + 1.0) * 0.3).collect();
        let idx: Vec<usize> = (0..n).collect();
        r.update_priorities(&idx, &td).unwrap();
        let p: Vec<f64> = td
            .iter()
            .map(|&d| (d as f64 + c.priority_eps).powf(c.alpha))
            .collect();
        let total: f64 = p.iter().sum();
        let mut counts = vec![0usize; n];
        let mut b = Batch::default();
        let draws = 4000;
        for _ in 0..draws {
            r.sample(32, &mut b);
            for &i in &b.index {
                counts[i] += 1;
            }
        }
        let m = (draws * 32) as f64;
        let chi2: f64 = (0..n)
            .map(|i| {
                let e = m * p[i] / total;
                (counts[i] as f64 - e).powi(2) / e
            })
            .sum();
        // 19 degrees of freedom: the 99.9% quantile is 43.8. Stratification only
        // lowers the statistic, so a wrong distribution is what fails this.
        assert!(chi2 < 43.8, "chi2 = {chi2}, counts = {counts:?}");
    }

    #[test]
    fn is_weights_equal_brute_force_and_beta_anneals() {
        let n = 10;
        let mut c = cfg(ReplayKind::Prioritized, n);
        c.beta0 = 0.4;
        c.beta_inc = 0.1;
        let mut r = Replay::new(&c, 3, 5);
        fill(&mut r, n);
        let td: Vec<f32> = (0..n).map(|i| 0.1 + i as f32).collect();
        r.update_priorities(&(0..n).collect::<Vec<_>>(), &td)
            .unwrap();
        let mut b = Batch::default();
        r.sample(5, &mut b);
        let pa: Vec<f64> = td
            .iter()
            .map(|&d| (d as f64 + c.priority_eps).powf(c.alpha))
            .collect();
        let total: f64 = pa.iter().sum();
        let prob: Vec<f64> = pa.iter().map(|p| p / total).collect();
        let n_f = n as f64;
        let max_w = prob
            .iter()
            .map(|&q| (n_f * q).powf(-0.4))
            .fold(0.0, f64::max);
        for (k, &i) in b.index.iter().enumerate() {
            let w = (n_f * prob[i]).powf(-0.4) / max_w;
            assert!(
                (b.weight[k] as f64 - w).abs() < 1e-6,
                "{} vs {w}",
                b.weight[k]
            );
        }
        assert!((r.meta.beta - 0.5).abs() < 1e-12);
        for _ in 0..10 {
            r.sample(5, &mut b);
        }
        assert_eq!(r.meta.beta, 1.0);
    }

    #[test]
    fn new_transitions_enter_at_the_max_priority() {
        let mut r = Replay::new(&cfg(ReplayKind::Prioritized, 4), 3, 1);
        fill(&mut r, 2);
        r.update_priorities(&[0], &[5.0]).unwrap();
        fill(&mut r, 1);
        let leaves = r.leaves();
        assert_eq!(leaves[2], leaves[0]);
        assert!(leaves[2] > leaves[1]);
    }

    #[test]
    fn non_finite_td_is_refused_and_zero_stays_sampleable() {
        let mut r = Replay::new(&cfg(ReplayKind::Prioritized, 4), 3, 1);
        fill(&mut r, 4);
        let e = r.update_priorities(&[1], &[f32::NAN]).unwrap_err();
        assert!(e.to_string().contains("not finite"));
        assert!(r.update_priorities(&[9], &[1.0]).is_err());
        r.update_priorities(&[0, 1, 2, 3], &[0.0; 4]).unwrap();
        assert!(r.leaves().iter().all(|&p| p > 0.0 && p.is_finite()));
    }

    #[test]
    fn uniform_replay_has_unit_weights_and_covers_the_memory() {
        let mut r = Replay::new(&cfg(ReplayKind::Uniform, 16), 3, 2);
        fill(&mut r, 16);
        let mut b = Batch::default();
        let mut seen = [false; 16];
        for _ in 0..50 {
            r.sample(8, &mut b);
            assert!(b.weight.iter().all(|&w| w == 1.0));
            for &i in &b.index {
                seen[i] = true;
                assert_eq!(
                    b.reward[b.index.iter().position(|&j| j == i).unwrap()],
                    i as f32
                );
            }
        }
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn state_round_trips_and_sampling_continues_identically() {
        for kind in [ReplayKind::Prioritized, ReplayKind::Uniform] {
            let c = cfg(kind, 16);
            let mut r = Replay::new(&c, 3, 9);
            fill(&mut r, 11);
            r.update_priorities(&[2, 5], &[3.0, 0.5]).unwrap();
            let mut back = Replay::restore(&c, r.state()).unwrap();
            assert_eq!(back.state(), r.state());
            let (mut a, mut b) = (Batch::default(), Batch::default());
            for _ in 0..5 {
                r.sample(4, &mut a);
                back.sample(4, &mut b);
                assert_eq!(a.index, b.index);
                assert_eq!(a.weight, b.weight);
                fill(&mut r, 3);
                fill(&mut back, 3);
            }
            assert_eq!(back.state(), r.state());
        }
    }

    #[test]
    fn restore_refuses_a_state_that_does_not_fit() {
        let c = cfg(ReplayKind::Prioritized, 16);
        let mut r = Replay::new(&c, 3, 9);
        fill(&mut r, 11);
        let small = cfg(ReplayKind::Prioritized, 8);
        assert!(Replay::restore(&small, r.state()).is_err());
        let mut cut = r.state();
        cut.data.reward.pop();
        assert!(Replay::restore(&c, cut).is_err());
    }

    #[test]
    fn batch_fields_follow_the_index() {
        let mut r = Replay::new(&cfg(ReplayKind::Prioritized, 32), 3, 4);
        fill(&mut r, 32);
        let mut b = Batch::default();
        r.sample(16, &mut b);
        for (k, &i) in b.index.iter().enumerate() {
            assert_eq!(b.obs[k * 3], i as f32);
            assert_eq!(b.action[k], (i % 5) as i64);
            assert_eq!(b.discount[k], (i % 7) as f32 * 0.1);
        }
    }
}
