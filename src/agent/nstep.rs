//! n-step returns (Sutton & Barto §7.1; Rainbow's multi-step targets): each env's last
//! `n` steps wait here, and the memory receives `(s_t, a_t, R, s_{t+m}, γ^m)` with
//! `R = Σ_{k<m} γ^k r_{t+k}` and `m = n`, or fewer steps where the episode ended.
//!
//! The stored discount already holds the episode's end: 0 after a true termination,
//! `γ^m` after a time-out when `time_limit_bootstrap` is set (a time limit is not a
//! terminal state, SPEC §3), so the learner's target is `y = R + discount·Q⁻(s', a*)`
//! whatever n is. With n = 1 this is exactly the one-step transition of the paper.

use crate::agent::replay::Replay;
use crate::sim::batch::StepOut;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One step waiting for its n-step return.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Pending {
    obs: Vec<f32>,
    action: usize,
    reward: f32,
}

/// A finished n-step transition, ready for the replay memory.
#[derive(Debug, Clone, PartialEq)]
pub struct NStepTransition<'a> {
    pub obs: &'a [f32],
    pub action: usize,
    /// `Σ_{k<m} γ^k r_{t+k}`.
    pub reward: f32,
    pub next_obs: &'a [f32],
    /// `γ^m`, or 0 when the episode truly ended within the m steps.
    pub discount: f32,
}

/// Per-env queues of the last `n` steps (the accumulator's whole state; checkpointed).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NStep {
    n: usize,
    gamma: f64,
    time_limit_bootstrap: bool,
    queues: Vec<VecDeque<Pending>>,
    /// Observation buffers of emitted steps, reused by later pushes (no allocation per
    /// env step in the training loop); not part of the state.
    #[serde(skip)]
    spare: Vec<Vec<f32>>,
}

/// Equal when the state is: the spare buffers are not part of it.
impl PartialEq for NStep {
    fn eq(&self, o: &NStep) -> bool {
        (self.n, self.gamma, self.time_limit_bootstrap, &self.queues)
            == (o.n, o.gamma, o.time_limit_bootstrap, &o.queues)
    }
}

impl NStep {
    /// Queues for `num_envs` envs, `n ≥ 1` steps each.
    pub fn new(num_envs: usize, n: usize, gamma: f64, time_limit_bootstrap: bool) -> NStep {
        assert!(n >= 1, "n-step returns need n >= 1");
        NStep {
            n,
            gamma,
            time_limit_bootstrap,
            queues: vec![VecDeque::with_capacity(n); num_envs],
            spare: vec![],
        }
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.queues.len()
    }

    /// Records env `env`'s step `(obs, action, reward) → next_obs` and hands every
    /// transition that is now complete to `emit`, oldest first.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        env: usize,
        obs: &[f32],
        action: usize,
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
        truncated: bool,
        mut emit: impl FnMut(NStepTransition),
    ) {
        let mut buf = self.spare.pop().unwrap_or_default();
        buf.clear();
        buf.extend_from_slice(obs);
        let q = &mut self.queues[env];
        q.push_back(Pending {
            obs: buf,
            action,
            reward,
        });
        let ended = terminated || truncated;
        if !ended && q.len() < self.n {
            return;
        }
        // After the episode's end every queued step completes; otherwise the oldest.
        let bootstraps = !terminated && (!truncated || self.time_limit_bootstrap);
        while !q.is_empty() {
            let (mut ret, mut g) = (0f64, 1f64);
            for p in q.iter() {
                ret += g * p.reward as f64;
                g *= self.gamma;
            }
            let head = q.pop_front().expect("not empty");
            emit(NStepTransition {
                obs: &head.obs,
                action: head.action,
                reward: ret as f32,
                next_obs,
                discount: if bootstraps { g as f32 } else { 0.0 },
            });
            self.spare.push(head.obs);
            if !ended {
                break;
            }
        }
    }

    /// Records one lockstep step of a batch — each valid env's `prev_obs` row, its
    /// action and `out`'s row — and stores every completed transition in `replay`:
    /// the one path by which flown steps, the agent's or a demonstrator's, reach the
    /// memory.
    pub fn store_step(
        &mut self,
        prev_obs: &[f32],
        actions: &[usize],
        out: &StepOut,
        replay: &mut Replay,
    ) {
        let d = prev_obs.len() / actions.len();
        debug_assert_eq!(d * actions.len(), prev_obs.len(), "one obs row per action");
        debug_assert_eq!(out.next_obs.len(), prev_obs.len(), "next_obs rows match");
        for (i, &action) in actions.iter().enumerate().filter(|&(i, _)| out.valid[i]) {
            let o = i * d..(i + 1) * d;
            self.push(
                i,
                &prev_obs[o.clone()],
                action,
                out.reward[i],
                &out.next_obs[o],
                out.terminated[i],
                out.truncated[i],
                |t| replay.push(t.obs, t.action, t.reward, t.next_obs, t.discount),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Out = (f32, usize, f32, f32, f32);

    /// Feeds `steps` (reward, terminated, truncated) with obs = step index.
    fn run(n: usize, tlb: bool, steps: &[(f32, bool, bool)]) -> Vec<Out> {
        let mut acc = NStep::new(1, n, 0.5, tlb);
        let mut out = vec![];
        for (t, &(r, term, trunc)) in steps.iter().enumerate() {
            let (o, o2) = ([t as f32], [t as f32 + 1.0]);
            acc.push(0, &o, t, r, &o2, term, trunc, |x| {
                out.push((x.obs[0], x.action, x.reward, x.next_obs[0], x.discount))
            });
        }
        out
    }

    #[test]
    fn one_step_is_the_plain_transition() {
        let steps = [(1.0, false, false), (2.0, false, false), (3.0, true, false)];
        assert_eq!(
            run(1, true, &steps),
            vec![
                (0.0, 0, 1.0, 1.0, 0.5),
                (1.0, 1, 2.0, 2.0, 0.5),
                (2.0, 2, 3.0, 3.0, 0.0)
            ]
        );
    }

    #[test]
    fn three_step_returns_by_hand_with_a_terminal_flush() {
        // γ = 0.5; rewards 1, 2, 4, 8, terminal at the 4th step.
        let steps = [
            (1.0, false, false),
            (2.0, false, false),
            (4.0, false, false),
            (8.0, true, false),
        ];
        assert_eq!(
            run(3, true, &steps),
            vec![
                (0.0, 0, 1.0 + 1.0 + 1.0, 3.0, 0.125), // 1 + .5·2 + .25·4, bootstrap γ³
                (1.0, 1, 2.0 + 2.0 + 2.0, 4.0, 0.0),   // 2 + .5·4 + .25·8, terminal
                (2.0, 2, 4.0 + 4.0, 4.0, 0.0),
                (3.0, 3, 8.0, 4.0, 0.0),
            ]
        );
    }

    #[test]
    fn a_time_out_bootstraps_only_when_configured() {
        let steps = [(1.0, false, false), (2.0, false, true)];
        assert_eq!(
            run(3, true, &steps),
            vec![(0.0, 0, 2.0, 2.0, 0.25), (1.0, 1, 2.0, 2.0, 0.5)]
        );
        assert_eq!(
            run(3, false, &steps),
            vec![(0.0, 0, 2.0, 2.0, 0.0), (1.0, 1, 2.0, 2.0, 0.0)]
        );
    }

    #[test]
    fn envs_are_independent_and_queues_start_empty_after_an_end() {
        let mut acc = NStep::new(2, 2, 0.5, true);
        let mut got = vec![];
        let o = [0.0f32];
        acc.push(0, &o, 0, 1.0, &o, true, false, |x| got.push((0, x.reward)));
        acc.push(1, &o, 0, 5.0, &o, false, false, |x| got.push((1, x.reward)));
        acc.push(0, &o, 0, 2.0, &o, false, false, |x| got.push((0, x.reward)));
        acc.push(1, &o, 0, 6.0, &o, false, false, |x| got.push((1, x.reward)));
        assert_eq!(got, vec![(0, 1.0), (1, 8.0)]);
    }
}
