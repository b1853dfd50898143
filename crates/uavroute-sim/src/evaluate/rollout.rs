//! Running a policy on a fixed list of episodes, batched across envs: the core of
//! `eval`, of the held-out evaluation during training and of `simulate`.

use crate::policy::Policy;

use crate::sim::batch::{EnvBatch, EpisodeEnd, StepOut};

use crate::sim::scenario::Conditions;
use crate::sim::task::{Start, Task};
use anyhow::Result;
use std::collections::HashMap;

/// One recorded step of a trajectory: position, heading, the maneuver flown into it
/// and the reward it earned.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TrajPoint {
    pub north: f64,
    pub east: f64,
    pub psi: f64,
    pub action: usize,
    pub reward: f32,
}

/// Results of a rollout: one end per episode in list order, and the trajectories of
/// the episodes asked for.
pub struct Rollout {
    pub ends: Vec<EpisodeEnd>,
    pub trajectories: HashMap<usize, Vec<TrajPoint>>,
    /// The scenario conditions (ψ_f, wind) of the recorded episodes.
    pub conditions: HashMap<usize, Conditions>,
}

/// Runs `policy` on every start, `num_envs` at a time; records the trajectories of
/// the episodes in `record` (their first point is the start, with action `usize::MAX`).
pub fn run(
    task: &Task,
    policy: &mut dyn Policy,
    starts: Vec<Start>,
    num_envs: usize,
    record: &[usize],
) -> Result<Rollout> {
    let n_eps = starts.len();
    let n = num_envs.min(n_eps).max(1);
    let conditions = record
        .iter()
        .filter_map(|&i| starts.get(i).map(|s| (i, s.cond)))
        .collect();
    let mut batch = EnvBatch::with_starts(task.clone(), n, starts);
    let mut actions = vec![0usize; n];
    let mut out = StepOut::default();
    let mut ends = Vec::with_capacity(n_eps);
    let mut traj: HashMap<usize, Vec<TrajPoint>> = HashMap::new();
    let note_starts = |b: &EnvBatch, traj: &mut HashMap<usize, Vec<TrajPoint>>| {
        for i in 0..b.len() {
            let ep = b.state.episode[i];
            if b.state.active[i] && record.contains(&ep) && !traj.contains_key(&ep) {
                traj.insert(ep, vec![point(b, i, usize::MAX, 0.0)]);
            }
        }
    };
    note_starts(&batch, &mut traj);
    for i in 0..n {
        policy.begin_episode(i);
    }
    while batch.any_active() {
        policy.act(&batch.observations(), &mut actions)?;
        let before: Vec<usize> = batch.state.episode.clone();
        batch.step(&actions, &mut out);
        if !record.is_empty() {
            record_steps(&batch, &out, &before, &actions, &mut traj);
        }
        for e in &out.finished {
            policy.begin_episode(e.env);
        }
        ends.extend_from_slice(&out.finished);
        note_starts(&batch, &mut traj);
    }
    ends.sort_by_key(|e| e.episode);
    Ok(Rollout {
        ends,
        trajectories: traj,
        conditions,
    })
}

fn point(b: &EnvBatch, i: usize, action: usize, reward: f32) -> TrajPoint {
    TrajPoint {
        north: b.state.x[i],
        east: b.state.z[i],
        psi: b.state.psi[i],
        action,
        reward,
    }
}

/// Appends the step just taken to the recorded trajectories. An env that finished
/// has already reset, so its end point comes from the episode's end record.
fn record_steps(
    b: &EnvBatch,
    out: &StepOut,
    before: &[usize],
    actions: &[usize],
    traj: &mut HashMap<usize, Vec<TrajPoint>>,
) {
    for i in 0..b.len() {
        if !out.valid[i] {
            continue;
        }
        let Some(t) = traj.get_mut(&before[i]) else {
            continue;
        };
        let p = match out.finished.iter().find(|e| e.env == i) {
            Some(e) => TrajPoint {
                north: e.north,
                east: e.east,
                psi: e.psi,
                action: actions[i],
                reward: out.reward[i],
            },
            None => point(b, i, actions[i], out.reward[i]),
        };
        t.push(p);
    }
}

/// The trajectories of `record` as the JSON document `scripts/plot_trajectories.py`
/// draws (written by `eval --trajectories` and `simulate`).
pub fn trajectories_json(
    task: &Task,
    roll: &Rollout,
    record: &[usize],
    reference: Option<&[Option<f64>]>,
) -> serde_json::Value {
    let eps: Vec<serde_json::Value> = record
        .iter()
        .map(|&i| {
            let e = roll.ends[i];
            let c = roll.conditions.get(&i).copied().unwrap_or_default();
            serde_json::json!({
                "episode": i, "outcome": e.outcome.name(), "steps": e.steps, "return": e.ret,
                "psi_f": task.scenario.approach.map(|_| c.psi_f),
                "wind": task.scenario.wind.map(|_| [c.wind_speed, c.wind_dir]),
                "waypoints": task.scenario.route.map(|_| c.mission.waypoints().to_vec()),
                "capture": task.scenario.route.map(|r| r.capture),
                "zones": task.scenario.zones.map(|_| {
                    c.mission.zones().iter().map(|z| [z.north, z.east, z.radius]).collect::<Vec<_>>()
                }),
                "reference_s": reference.and_then(|r| r[i]),
                "points": roll.trajectories.get(&i),
            })
        })
        .collect();
    serde_json::json!({
        "actions": task.maneuvers.names(),
        "d_min": task.d_min,
        "half": task.half,
        "dt": task.dt,
        "episodes": eps,
    })
}
