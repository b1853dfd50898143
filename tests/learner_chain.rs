//! The learner solves a tiny deterministic MDP whose optimal Q is known.
//!
//! A chain of 6 states s = 0..5, observation `[s/5, 0, 1]`; action 0 moves right,
//! action 1 moves left (floored at 0), others stay. Reaching s = 5 ends the episode
//! with reward 1; every other step earns 0. With γ = 0.9 the optimal values are
//! `Q*(s, right) = γ^(4−s)` and `Q*(s, other) = γ·V*(s')`.

use uavroute::agent::learner::Learner;
use uavroute::agent::replay::{Batch, Replay};
use uavroute::config::{Config, ReplayKind};

const N: usize = 6;
const GAMMA: f64 = 0.9;

fn obs(s: usize) -> [f32; 3] {
    [s as f32 / (N - 1) as f32, 0.0, 1.0]
}

fn next(s: usize, a: usize) -> usize {
    match a {
        0 => (s + 1).min(N - 1),
        1 => s.saturating_sub(1),
        _ => s,
    }
}

fn v_star(s: usize) -> f64 {
    if s == N - 1 {
        0.0
    } else {
        GAMMA.powi((N - 2 - s) as i32)
    }
}

fn q_star(s: usize, a: usize) -> f64 {
    let s1 = next(s, a);
    if s1 == N - 1 {
        1.0
    } else {
        GAMMA * v_star(s1)
    }
}

fn solve(kind: ReplayKind) -> Vec<f32> {
    let mut cfg = Config::default();
    cfg.agent.gamma = GAMMA;
    cfg.agent.hidden = vec![32, 32];
    cfg.agent.batch_size = 32;
    cfg.agent.lr = 3e-3;
    cfg.agent.target_update_every = 50;
    cfg.replay.kind = kind;
    cfg.replay.capacity = 1000;
    let mut learner = Learner::new(&cfg, 5).unwrap();
    let mut replay = Replay::new(&cfg.replay, 3, 0);
    for _ in 0..4 {
        for s in 0..N - 1 {
            for a in 0..5 {
                let s1 = next(s, a);
                let done = s1 == N - 1;
                replay.push(
                    &obs(s),
                    a,
                    if done { 1.0 } else { 0.0 },
                    &obs(s1),
                    if done { 0.0 } else { GAMMA as f32 },
                );
            }
        }
    }
    let mut b = Batch::default();
    let mut td = vec![];
    for _ in 0..3000 {
        replay.sample(32, &mut b);
        learner.learn(&b, &mut td).unwrap();
        replay.update_priorities(&b.index, &td).unwrap();
    }
    let all: Vec<f32> = (0..N - 1).flat_map(obs).collect();
    learner.online().q_values(&all)
}

fn check(q: &[f32]) {
    for s in 0..N - 1 {
        for a in 0..5 {
            let got = q[s * 5 + a] as f64;
            let want = q_star(s, a);
            assert!(
                (got - want).abs() < 0.05,
                "Q({s},{a}) = {got:.3}, optimal {want:.3}"
            );
        }
        let best = (0..5)
            .max_by(|&i, &j| q[s * 5 + i].total_cmp(&q[s * 5 + j]))
            .unwrap();
        assert_eq!(best, 0, "greedy action in state {s} moves right");
    }
}

#[test]
fn prioritized_learner_finds_the_optimal_q() {
    check(&solve(ReplayKind::Prioritized));
}

#[test]
fn uniform_learner_finds_the_optimal_q() {
    check(&solve(ReplayKind::Uniform));
}
