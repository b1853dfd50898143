//! Brute-force checks of the references (tests only): the fewest decisions over
//! discrete action sequences, flown in the real environment batch (so scenarios —
//! wind, the approach heading — apply as they do to any policy).

use crate::sim::batch::{EnvBatch, StepOut};

use crate::sim::task::{Outcome, Start, Task};

/// Steps of one discrete action sequence, success checked at each step.
pub fn fly(task: &Task, start: Start, actions: &[usize]) -> Option<u32> {
    let mut b = EnvBatch::with_starts(task.clone(), 1, vec![start]);
    let mut out = StepOut::default();
    for (k, &a) in actions.iter().enumerate() {
        b.step(&[a], &mut out);
        if let Some(e) = out.finished.first() {
            return (e.outcome == Outcome::Success).then_some(k as u32 + 1);
        }
    }
    None
}

/// Fewest steps over every sequence `turn^a, opposite turn^b, level^c`
/// (hard turns, a, b ≤ 40, 120 steps at most).
pub fn brute_force_structured(task: &Task, start: Start) -> Option<u32> {
    let mut best: Option<u32> = None;
    for (turn, back) in [(2usize, 1usize), (1, 2)] {
        for a in 0..=40 {
            for b in 0..=40 {
                let mut seq = vec![turn; a];
                seq.extend(std::iter::repeat_n(back, b));
                seq.resize(120, 0);
                if let Some(s) = fly(task, start, &seq) {
                    best = Some(best.map_or(s, |x| x.min(s)));
                }
            }
        }
    }
    best
}

/// Fewest steps over all hard-left / hard-right / level sequences up to
/// `max_depth` (depth-first, pruned by the straight-line lower bound).
pub fn brute_force_full(task: &Task, start: Start, max_depth: u32) -> Option<u32> {
    let mut best = max_depth + 1;
    let b = EnvBatch::with_starts(task.clone(), 1, vec![start]);
    dfs(&b, 0, &mut best);
    (best <= max_depth).then_some(best)
}

fn dfs(b: &EnvBatch, depth: u32, best: &mut u32) {
    let t = &b.task;
    // The ground speed is at most v0 + W: a bound that holds in wind too.
    let speed = t.v0 + b.state.cond[0].wind_speed;
    let remaining = ((b.state.dist[0] - t.d_min) / (speed * t.dt))
        .ceil()
        .max(1.0) as u32;
    if depth + remaining >= *best {
        return;
    }
    for a in [0usize, 1, 2] {
        let mut c = b.clone();
        let mut out = StepOut::default();
        c.step(&[a], &mut out);
        match out.finished.first().map(|e| e.outcome) {
            Some(Outcome::Success) => *best = (*best).min(depth + 1),
            Some(_) => {}
            None => dfs(&c, depth + 1, best),
        }
    }
}

pub fn check(rt: Option<f64>, bs: Option<u32>, dt: f64, what: &str, s: Start) {
    match (rt, bs) {
        (Some(rt), Some(bs)) => {
            let bt = bs as f64 * dt;
            assert!(
                rt <= bt + 1e-6,
                "reference {rt} s slower than {what} {bt} s at {s:?}"
            );
            assert!(
                bt <= rt + 3.0 * dt,
                "reference {rt} s far below {what} {bt} s at {s:?}"
            );
        }
        (None, None) => {}
        (a, b) => panic!("reference {a:?} vs {what} {b:?} at {s:?}"),
    }
}
