//! The lag-aware reference (SPEC §12.1): which episodes an aircraft that *rolls* can
//! win at all.
//!
//! The minimum-time reference ([`crate::evaluate::reference`]) banks instantly, so it
//! calls winnable some starts near a wall that no rolling aircraft can turn away from
//! in time: its first turn begins only after the delay and the roll-in, and bulges
//! outward. Its time stays a lower bound, and what it cannot win no rolling aircraft
//! can (the roll model never banks beyond its command, so a rolling path turns no
//! faster than the reference's), so only its *winnable* episodes need a second look.
//!
//! Each one is decided by an exhaustive search over the discrete decisions, flown in
//! the real environment batch (the episode's own drawn roll parameters, the walls,
//! every outcome rule): depth first over every maneuver of the library, and at each
//! node the pursuit rule flown from there to the end of the episode. A pursuit
//! continuation that wins proves the episode **winnable** (the search's action prefix
//! plus pursuit is a witness); a search in which every sequence ends in a failure
//! before a win proves it **unwinnable** by any policy of this action space. A search
//! that exceeds its node budget is **undecided**, and the report counts it as
//! winnable, so the lag-aware share is never flattering.
//!
//! Single-target tasks without zones only ([`applies`]): a route's reference is a
//! feasible path, not a bound, so "the reference cannot win it" proves nothing there,
//! and the search's pursuit continuations are blind to zones.

use crate::config::Config;
use crate::evaluate::reference::{self, cache_file, cached, chunked};
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::batch::{EnvBatch, StepOut};
use crate::sim::task::{Outcome, Start, Task};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the search, part of the reference cache key.
pub const ALGORITHM: &str = "roll-dfs-pursuit-v1";

/// Search nodes (decisions expanded) per episode before it is called undecided.
pub const NODE_BUDGET: usize = 200_000;

/// What the search proved about one episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// A witness sequence wins.
    Winnable,
    /// Every decision sequence fails before it wins.
    Unwinnable,
    /// The node budget ran out first.
    Undecided,
}

/// Result of one subtree: a winning continuation (actions, in order), no win, or the
/// budget ran out.
enum Node {
    Won(Vec<usize>),
    Lost,
    OutOfBudget,
}

/// The search of one start, with its node budget.
struct Search<'a> {
    task: &'a Task,
    pursuit: PursuitPolicy,
    nodes: usize,
    budget: usize,
}

impl Search<'_> {
    /// The pursuit rule's actions from `b` to the end of the episode, when they win.
    fn pursuit_wins(&mut self, b: &EnvBatch) -> Option<Vec<usize>> {
        let mut c = b.clone();
        let (mut out, mut a, mut flown) = (StepOut::default(), [0usize], vec![]);
        loop {
            self.pursuit.act(&c.observations(), &mut a).ok()?;
            c.step(&a, &mut out);
            flown.push(a[0]);
            if let Some(e) = out.finished.first() {
                return (e.outcome == Outcome::Success).then_some(flown);
            }
        }
    }

    /// Depth first below `b` (an episode in progress).
    fn expand(&mut self, b: &EnvBatch) -> Node {
        if let Some(flown) = self.pursuit_wins(b) {
            return Node::Won(flown);
        }
        self.nodes += 1;
        if self.nodes > self.budget {
            return Node::OutOfBudget;
        }
        let mut out = StepOut::default();
        for a in 0..self.task.maneuvers.maneuvers.len() {
            let mut c = b.clone();
            c.step(&[a], &mut out);
            match out.finished.first().map(|e| e.outcome) {
                Some(Outcome::Success) => return Node::Won(vec![a]),
                Some(_) => {}
                None => match self.expand(&c) {
                    Node::Lost => {}
                    Node::Won(rest) => return Node::Won([vec![a], rest].concat()),
                    Node::OutOfBudget => return Node::OutOfBudget,
                },
            }
        }
        Node::Lost
    }
}

/// The search's verdict on one start, with at most `budget` nodes, and for a
/// winnable one the witness: an action sequence that wins it.
pub fn search(task: &Task, start: Start, budget: usize) -> (Verdict, Option<Vec<usize>>) {
    let mut s = Search {
        task,
        pursuit: PursuitPolicy::new(task),
        nodes: 0,
        budget,
    };
    let root = EnvBatch::with_starts(task.clone(), 1, vec![start]);
    match s.expand(&root) {
        Node::Won(w) => (Verdict::Winnable, Some(w)),
        Node::Lost => (Verdict::Unwinnable, None),
        Node::OutOfBudget => (Verdict::Undecided, None),
    }
}

/// True when the lag-aware reference applies to `task`: roll dynamics on a single
/// target without zones (module doc).
pub fn applies(task: &Task) -> bool {
    task.scenario.roll.is_some() && task.scenario.route.is_none() && task.scenario.zones.is_none()
}

/// The verdict on every start the instant-bank reference can win (`reference[i]` is
/// `Some`); `None` where it cannot, which no rolling aircraft wins either. Needs the
/// roll scenario (without it the reference's winnable episodes are what it says).
pub fn verdicts(task: &Task, starts: &[Start], reference: &[Option<f64>]) -> Vec<Option<Verdict>> {
    let items: Vec<(Start, bool)> = starts
        .iter()
        .zip(reference)
        .map(|(&s, r)| (s, r.is_some()))
        .collect();
    chunked(
        &items,
        |&(s, winnable)| winnable.then(|| search(task, s, NODE_BUDGET).0),
        &mut |_| {},
    )
}

/// [`verdicts`], cached beside the reference times: keyed by this search (and its
/// budget) as well as by the task and episodes, and read back only when it decides
/// exactly the episodes `reference` can win.
pub fn cached_verdicts(
    cache_dir: &Path,
    cfg: &Config,
    task: &Task,
    eval_seed: u64,
    starts: &[Start],
    reference: &[Option<f64>],
) -> Vec<Option<Verdict>> {
    let key = format!(
        "{ALGORITHM}|{NODE_BUDGET}|{}|{}",
        reference::ALGORITHM,
        crate::evaluate::approach_reference::ALGORITHM
    );
    let path = cache_file(cache_dir, &key, cfg, eval_seed, starts.len());
    let v = cached(&path, starts.len(), || verdicts(task, starts, reference));
    if decides_the_winnable(&v, reference) {
        v
    } else {
        verdicts(task, starts, reference)
    }
}

/// True when `verdicts` has a verdict exactly where `reference` can win.
pub fn decides_the_winnable(verdicts: &[Option<Verdict>], reference: &[Option<f64>]) -> bool {
    verdicts.len() == reference.len()
        && verdicts
            .iter()
            .zip(reference)
            .all(|(v, r)| v.is_some() == r.is_some())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::brute_force::{brute_force_structured, fly};
    use crate::evaluate::reference::Reference;
    use crate::seeding::Domain;
    use crate::sim::task::episode_starts;

    /// The default task, with the roll model fitted to the F-16 when `roll`.
    fn task(roll: bool) -> Task {
        let mut c = Config::default();
        c.scenario.roll.enabled = roll;
        Task::from_config(&c)
    }

    /// Heading North (ψ = 0) at the North wall, `gap` metres beyond the hard-turn
    /// radius; the target (the origin) lies behind.
    fn at_the_wall(t: &Task, gap: f64) -> Start {
        Start::at(t.half - t.turn_radius - gap, 0.0, 0.0)
    }

    /// True when some sequence of the library's maneuvers has won or is still in
    /// flight after `depth` decisions: every sequence enumerated, no shortcut.
    fn some_sequence_survives(b: &EnvBatch, depth: u32) -> bool {
        if depth == 0 {
            return true;
        }
        (0..b.task.maneuvers.maneuvers.len()).any(|a| {
            let mut c = b.clone();
            let mut out = StepOut::default();
            c.step(&[a], &mut out);
            match out.finished.first() {
                Some(e) => e.outcome == Outcome::Success,
                None => some_sequence_survives(&c, depth - 1),
            }
        })
    }

    #[test]
    fn a_wall_the_instant_bank_clears_is_unwinnable_with_the_roll_in() {
        // 40 m beyond the turn radius: a hard turn begun at once stays inside (the
        // reference wins), but the delay and the roll-in carry a rolling aircraft
        // more than 40 m further (about v·δ = 54 m before the bank even starts).
        let (instant, rolling) = (task(false), task(true));
        let s = at_the_wall(&rolling, 40.0);
        assert!(Reference::new(&rolling).solve(s).is_some());
        let (v, w) = search(&instant, at_the_wall(&instant, 40.0), NODE_BUDGET);
        assert_eq!(v, Verdict::Winnable);
        assert!(fly(&instant, at_the_wall(&instant, 40.0), &w.unwrap()).is_some());
        assert_eq!(
            search(&rolling, s, NODE_BUDGET),
            (Verdict::Unwinnable, None)
        );
        // The proof by enumeration: every sequence fails within 10 decisions (level
        // flight reaches the wall in 8). The roll-in costs about 130–150 m: 200 m
        // beyond the turn radius a rolling aircraft wins, and its witness replays.
        let root = EnvBatch::with_starts(rolling.clone(), 1, vec![s]);
        assert!(!some_sequence_survives(&root, 10));
        let roomy = at_the_wall(&rolling, 200.0);
        let (v, w) = search(&rolling, roomy, NODE_BUDGET);
        assert_eq!(v, Verdict::Winnable);
        assert!(fly(&rolling, roomy, &w.unwrap()).is_some());
    }

    #[test]
    fn every_witness_wins_when_replayed() {
        let t = task(true);
        let starts = episode_starts(&t, 20240607, Domain::Eval, 300);
        let refs = crate::evaluate::reference::times(&t, &starts, |_| {});
        let mut wins = 0;
        for (&s, r) in starts.iter().zip(&refs) {
            if r.is_none() {
                continue;
            }
            match search(&t, s, 20_000) {
                (Verdict::Winnable, Some(w)) => {
                    assert!(fly(&t, s, &w).is_some(), "witness loses at {s:?}");
                    wins += 1;
                }
                (Verdict::Unwinnable | Verdict::Undecided, None) => {}
                other => panic!("a verdict and its witness disagree: {other:?}"),
            }
        }
        assert!(wins > 250, "{wins} witnesses");
    }

    #[test]
    fn no_other_sequence_wins_an_episode_proven_unwinnable() {
        // The witnesses are pursuit continuations, so test with other policies: every
        // "hard turn a decisions, the opposite turn b, then level" sequence (a, b ≤ 40)
        // and the random policy never win an episode the search proved unwinnable.
        let t = task(true);
        let starts = episode_starts(&t, 1, Domain::Eval, 2000);
        let refs = crate::evaluate::reference::times(&t, &starts, |_| {});
        let v = verdicts(&t, &starts, &refs);
        assert!(decides_the_winnable(&v, &refs));
        let proven: Vec<Start> = (0..starts.len())
            .filter(|&i| v[i] == Some(Verdict::Unwinnable))
            .map(|i| starts[i])
            .collect();
        assert!(
            proven.len() >= 3,
            "{} wall starts proven unwinnable in 2000",
            proven.len()
        );
        for &s in &proven {
            assert_eq!(
                brute_force_structured(&t, s),
                None,
                "a turn sequence wins {s:?}"
            );
        }
        let mut random = crate::policy::RandomPolicy::new(t.maneuvers.maneuvers.len(), 7);
        let ends = crate::evaluate::rollout::run(&t, &mut random, proven.clone(), 64, &[])
            .unwrap()
            .ends;
        assert!(ends.iter().all(|e| e.outcome != Outcome::Success));
    }
}
