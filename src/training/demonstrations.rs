//! Demonstrations in the replay memory (`replay.demonstrations`): a baseline flies
//! training-like episodes before the first training step, and their transitions are
//! kept for the whole run (see [`crate::config::DemonstrationsConfig`] for why).

use crate::agent::nstep::NStep;
use crate::agent::replay::Replay;
use crate::config::{Config, ConfigError};
use crate::policy;
use crate::seeding::{stream_rng, Domain};
use crate::sim::batch::{EnvBatch, StepOut};
use crate::sim::task::{Outcome, Start, Task};
use anyhow::Result;

/// Envs the demonstrator flies at once (its episodes are independent).
const BATCH: usize = 64;

/// What the demonstrator stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Demonstrated {
    pub episodes: usize,
    pub successes: usize,
    pub transitions: usize,
}

/// The demonstration episodes' starts: the training distribution (edge and near
/// starts included), from their own stream so they are not the agent's episodes.
fn starts(task: &Task, seed: u64, n: usize) -> Vec<Start> {
    (0..n)
        .map(|j| {
            task.sample_training_start(&mut stream_rng(seed, Domain::Demonstrations, j as u64))
        })
        .collect()
}

/// Flies the configured demonstrations into `replay` and keeps them there; `None`
/// when none are configured.
pub fn fill(task: &Task, cfg: &Config, replay: &mut Replay) -> Result<Option<Demonstrated>> {
    let d = &cfg.replay.demonstrations;
    let Some(name) = &d.policy else {
        return Ok(None);
    };
    let mut pilot = policy::baseline(name, task, cfg.seed)
        .map_err(|e| ConfigError(format!("replay.demonstrations.policy: {}", e.0)))?
        .expect("validated as a baseline name");
    let a = &cfg.agent;
    let n = BATCH.min(d.episodes);
    let mut envs = EnvBatch::with_starts(task.clone(), n, starts(task, cfg.seed, d.episodes));
    let mut nstep = NStep::new(n, a.n_step, a.gamma, a.time_limit_bootstrap);
    let (mut actions, mut out) = (vec![0usize; n], StepOut::default());
    let mut prev_obs = vec![0f32; envs.obs.len()];
    let (dim, mut successes) = (task.obs_dim(), 0);
    for i in 0..n {
        pilot.begin_episode(i);
    }
    while envs.any_active() {
        pilot.act(&envs.observations(), &mut actions)?;
        prev_obs.copy_from_slice(&envs.obs);
        envs.step(&actions, &mut out);
        for (i, &action) in actions.iter().enumerate().filter(|&(i, _)| out.valid[i]) {
            let o = i * dim..(i + 1) * dim;
            nstep.push(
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
        for e in &out.finished {
            pilot.begin_episode(e.env);
            successes += usize::from(e.outcome == Outcome::Success);
        }
    }
    replay.keep_stored()?;
    Ok(Some(Demonstrated {
        episodes: d.episodes,
        successes,
        transitions: replay.kept(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::rollout;

    /// The kept rows are the demonstrator's episodes, step for step: as many
    /// transitions as it flew decisions (an n-step queue completes every step by the
    /// episode's end), its actions, and the successes a rollout of the same policy on
    /// the same starts reports.
    #[test]
    fn the_kept_rows_are_the_demonstrators_episodes() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.env.num_envs = 4;
        cfg.agent.n_step = 3;
        cfg.replay.capacity = 200_000;
        cfg.replay.demonstrations.policy = Some("pursuit".into());
        cfg.replay.demonstrations.episodes = 100;
        let task = Task::from_config(&cfg);
        let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
        let got = fill(&task, &cfg, &mut replay).unwrap().unwrap();

        let mut pursuit = policy::baseline("pursuit", &task, cfg.seed)
            .unwrap()
            .unwrap();
        let r = rollout::run(
            &task,
            pursuit.as_mut(),
            starts(&task, cfg.seed, 100),
            64,
            &[],
        )
        .unwrap();
        let steps: usize = r.ends.iter().map(|e| e.steps as usize).sum();
        let wins = r
            .ends
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .count();
        assert_eq!(
            got,
            Demonstrated {
                episodes: 100,
                successes: wins,
                transitions: steps
            }
        );
        assert_eq!(replay.len(), steps);
        assert!(wins > 90, "pursuit wins most episodes ({wins})");
        // Every stored action is pursuit's choice for the stored observation.
        let state = replay.state();
        let d = task.obs_dim();
        let mut probe = EnvBatch::with_starts(task.clone(), 1, starts(&task, cfg.seed, 1));
        let obs0 = probe.obs.clone();
        assert!(
            (0..state.data.action.len()).any(|i| state.data.obs[i * d..(i + 1) * d] == obs0[..]),
            "the first episode's start is stored"
        );
        let mut acts = [0usize; 1];
        for _ in 0..50 {
            pursuit.act(&probe.observations(), &mut acts).unwrap();
            let row = (0..state.data.action.len())
                .find(|&i| state.data.obs[i * d..(i + 1) * d] == probe.obs[..])
                .expect("each step of the first episode is stored");
            assert_eq!(state.data.action[row] as usize, acts[0]);
            let mut out = StepOut::default();
            probe.step(&acts, &mut out);
            if !probe.any_active() {
                break;
            }
        }
    }

    #[test]
    fn a_demonstrator_that_does_not_apply_is_named() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.replay.demonstrations.policy = Some("tangent_graph".into());
        let task = Task::from_config(&cfg);
        let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
        let e = fill(&task, &cfg, &mut replay).unwrap_err().to_string();
        assert!(
            e.contains("replay.demonstrations.policy") && e.contains("tangent_graph"),
            "{e}"
        );
    }
}
