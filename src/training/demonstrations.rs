//! Demonstrations in the replay memory (`replay.demonstrations`): a baseline (or the
//! lag-aware search's witnesses) flies training-like episodes before the first
//! training step, and their transitions are kept for the whole run (see
//! [`crate::config::DemonstrationsConfig`] for why).

use crate::agent::nstep::NStep;
use crate::agent::replay::Replay;
use crate::config::{Config, ConfigError, ROLLING_WITNESS};
use crate::evaluate::{roll_reference, rollout};
use crate::policy::{self, Policy, PursuitPolicy};
use crate::seeding::{stream_rng, Domain};
use crate::sim::batch::{EnvBatch, StepOut};
use crate::sim::task::{Outcome, Start, Task};
use anyhow::Result;

/// Envs a baseline flies at once (its episodes are independent).
const BATCH: usize = 64;

/// Search nodes per start for a witness: a tenth of the reference's budget, since a
/// start whose witness is not found soon is simply not stored.
const WITNESS_BUDGET: usize = roll_reference::NODE_BUDGET / 10;

/// What the demonstrator stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Demonstrated {
    /// Episodes stored: the demonstrator's, and its rescues (for [`ROLLING_WITNESS`],
    /// the starts pursuit loses that have a witness).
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

/// Where flown steps go: through an n-step queue per env into the memory.
struct Recorder<'a> {
    replay: &'a mut Replay,
    nstep: NStep,
    prev_obs: Vec<f32>,
    successes: usize,
}

impl Recorder<'_> {
    /// Flies `actions` on `envs` and stores every valid env's step.
    fn step(&mut self, envs: &mut EnvBatch, actions: &[usize], out: &mut StepOut) {
        self.prev_obs.clear();
        self.prev_obs.extend_from_slice(&envs.obs);
        envs.step(actions, out);
        self.nstep
            .store_step(&self.prev_obs, actions, out, self.replay);
        self.successes += out
            .finished
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .count();
    }
}

/// A baseline flies every start, [`BATCH`] at a time.
fn fly_baseline(
    task: &Task,
    pilot: &mut dyn Policy,
    starts: Vec<Start>,
    rec: &mut Recorder,
) -> Result<()> {
    let n = BATCH.min(starts.len());
    let mut envs = EnvBatch::with_starts(task.clone(), n, starts);
    let (mut actions, mut out) = (vec![0usize; n], StepOut::default());
    for i in 0..n {
        pilot.begin_episode(i);
    }
    while envs.any_active() {
        pilot.act(&envs.observations(), &mut actions)?;
        rec.step(&mut envs, &actions, &mut out);
        for e in &out.finished {
            pilot.begin_episode(e.env);
        }
    }
    Ok(())
}

/// The starts pursuit loses and the search wins within [`WITNESS_BUDGET`], each flown
/// by its witness: what pursuit already flies the agent learns by itself, and stored
/// pursuit episodes would drown the rare wall starts (with all of them stored, 1000
/// starts of `configs/f16.yaml` made a policy that flies pursuit). Returns the
/// episodes stored.
fn fly_witnesses(task: &Task, starts: Vec<Start>, rec: &mut Recorder) -> Result<usize> {
    let mut pursuit = PursuitPolicy::new(task);
    let r = rollout::run(task, &mut pursuit, starts.clone(), BATCH, &[])?;
    let lost = r.ends.iter().filter(|e| e.outcome != Outcome::Success);
    let (mut a, mut out, mut stored) = ([0usize], StepOut::default(), 0);
    for start in lost.map(|e| starts[e.episode]) {
        let Some(witness) = roll_reference::search(task, start, WITNESS_BUDGET).1 else {
            continue;
        };
        let mut envs = EnvBatch::with_starts(task.clone(), 1, vec![start]);
        for &w in &witness {
            a[0] = w;
            rec.step(&mut envs, &a, &mut out);
        }
        // A witness ends its episode (with a win); anything else would carry a half
        // episode in the n-step queue into the next start.
        anyhow::ensure!(!envs.any_active(), "a witness did not end its episode");
        stored += 1;
    }
    Ok(stored)
}

/// Whether `p` loses each of `starts`.
fn losses(task: &Task, p: &mut dyn Policy, starts: &[Start]) -> Result<Vec<bool>> {
    let mut lost = vec![false; starts.len()];
    if !starts.is_empty() {
        for e in rollout::run(task, p, starts.to_vec(), BATCH, &[])?.ends {
            lost[e.episode] = e.outcome != Outcome::Success;
        }
    }
    Ok(lost)
}

/// Of `screened`, the starts pursuit loses and `pilot` wins
/// (`replay.demonstrations.rescues`).
fn rescues(task: &Task, pilot: &mut dyn Policy, screened: Vec<Start>) -> Result<Vec<Start>> {
    let by_pursuit = losses(task, &mut PursuitPolicy::new(task), &screened)?;
    let lost: Vec<Start> = screened
        .into_iter()
        .zip(by_pursuit)
        .filter_map(|(s, l)| l.then_some(s))
        .collect();
    let by_pilot = losses(task, pilot, &lost)?;
    Ok(lost
        .into_iter()
        .zip(by_pilot)
        .filter_map(|(s, l)| (!l).then_some(s))
        .collect())
}

/// Flies the configured demonstrations into `replay` and keeps them there; `None`
/// when none are configured.
pub fn fill(task: &Task, cfg: &Config, replay: &mut Replay) -> Result<Option<Demonstrated>> {
    let d = &cfg.replay.demonstrations;
    let Some(name) = &d.policy else {
        return Ok(None);
    };
    let a = &cfg.agent;
    let mut rec = Recorder {
        replay,
        nstep: NStep::new(BATCH, a.n_step, a.gamma, a.time_limit_bootstrap),
        prev_obs: vec![],
        successes: 0,
    };
    let mut starts = starts(task, cfg.seed, d.episodes + d.rescues);
    let screened = starts.split_off(d.episodes);
    let mut episodes = d.episodes;
    if name == ROLLING_WITNESS {
        if !roll_reference::applies(task) {
            return Err(ConfigError(format!(
                "replay.demonstrations.policy: {ROLLING_WITNESS} needs roll dynamics on a single target (scenario.roll.enabled, no route, no zones); use a baseline"
            ))
            .into());
        }
        episodes = fly_witnesses(task, starts, &mut rec)?;
    } else {
        let mut pilot = policy::baseline(name, task, cfg.seed)
            .map_err(|e| ConfigError(format!("replay.demonstrations.policy: {}", e.0)))?
            .ok_or_else(|| {
                ConfigError(format!(
                    "replay.demonstrations.policy = '{name}' is not a baseline; use one of {}, {ROLLING_WITNESS} (or null for none)",
                    policy::BASELINES.join(", ")
                ))
            })?;
        fly_baseline(task, pilot.as_mut(), starts, &mut rec)?;
        let rescued = rescues(task, pilot.as_mut(), screened)?;
        episodes += rescued.len();
        if !rescued.is_empty() {
            fly_baseline(task, pilot.as_mut(), rescued, &mut rec)?;
        }
    }
    let successes = rec.successes;
    replay.keep_stored().map_err(|e| {
        ConfigError(format!(
            "replay.demonstrations: {e}; raise replay.capacity or lower replay.demonstrations.episodes (or .rescues)"
        ))
    })?;
    Ok(Some(Demonstrated {
        episodes,
        successes,
        transitions: replay.kept(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// On wall starts with the roll model, some episodes pursuit loses have witnesses:
    /// those are stored, flown by the witness, and each is won (the stored flights'
    /// outcomes count); the witness needs roll dynamics.
    #[test]
    fn rolling_witnesses_win_wall_starts_pursuit_loses() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.scenario.roll.enabled = true;
        cfg.env.edge_start_fraction = 1.0;
        cfg.replay.capacity = 200_000;
        cfg.replay.demonstrations.policy = Some(ROLLING_WITNESS.into());
        cfg.replay.demonstrations.episodes = 300;
        let mut task = Task::from_config(&cfg);
        task.edge_start.1 = 2500.0; // a narrower band: more starts that pursuit loses
        let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
        let got = fill(&task, &cfg, &mut replay).unwrap().unwrap();
        let mut pursuit = PursuitPolicy::new(&task);
        let r = rollout::run(&task, &mut pursuit, starts(&task, cfg.seed, 300), 64, &[]).unwrap();
        let lost = r
            .ends
            .iter()
            .filter(|e| e.outcome != Outcome::Success)
            .count();
        assert!(
            got.episodes > 0 && got.episodes <= lost,
            "{got:?}, pursuit lost {lost}"
        );
        assert_eq!(got.successes, got.episodes, "every stored witness wins");

        cfg.scenario.roll.enabled = false;
        let e = fill_error(&cfg);
        assert!(
            e.contains("replay.demonstrations.policy") && e.contains("roll"),
            "{e}"
        );
    }

    /// The error `fill` gives for `cfg`'s task.
    fn fill_error(cfg: &Config) -> String {
        let task = Task::from_config(cfg);
        let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
        fill(&task, cfg, &mut replay).unwrap_err().to_string()
    }

    /// The config knows no policies: the name is checked here, against the registry.
    #[test]
    fn a_demonstrator_that_is_no_baseline_is_named_with_the_registry() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.replay.demonstrations.policy = Some("pursuuit".into());
        let e = fill_error(&cfg);
        assert!(
            e.contains("'pursuuit' is not a baseline") && e.contains("tangent_graph"),
            "{e}"
        );
    }

    #[test]
    fn a_demonstrator_that_does_not_apply_is_named() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.replay.demonstrations.policy = Some("tangent_graph".into());
        let e = fill_error(&cfg);
        assert!(
            e.contains("replay.demonstrations.policy") && e.contains("tangent_graph"),
            "{e}"
        );
    }

    /// Rescues are exactly the screened starts (the stream after the demonstration
    /// episodes) that pursuit loses and the demonstrator wins, each stored as a won
    /// episode; the route search rescues some of them.
    #[test]
    fn rescues_are_the_screened_starts_pursuit_loses_and_the_demonstrator_wins() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.scenario.route.enabled = true;
        cfg.observation.encoding = crate::config::Encoding::Area;
        cfg.replay.capacity = 200_000;
        cfg.replay.demonstrations.policy = Some("dubins_route_search".into());
        cfg.replay.demonstrations.episodes = 10;
        cfg.replay.demonstrations.rescues = 1000;
        cfg.validate().unwrap();
        let task = Task::from_config(&cfg);
        let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
        let got = fill(&task, &cfg, &mut replay).unwrap().unwrap();

        let all = starts(&task, cfg.seed, 1010);
        let won = |name: &str| {
            let mut p = policy::baseline(name, &task, 0).unwrap().unwrap();
            let r = rollout::run(&task, p.as_mut(), all.clone(), 64, &[]).unwrap();
            let mut won = vec![false; all.len()];
            for e in r.ends {
                won[e.episode] = e.outcome == Outcome::Success;
            }
            won
        };
        let (pursuit, search) = (won("waypoint_pursuit"), won("dubins_route_search"));
        let rescued = (10..1010).filter(|&i| !pursuit[i] && search[i]).count();
        let first = (0..10).filter(|&i| search[i]).count();
        assert!(rescued >= 1, "{rescued} rescues");
        assert_eq!(
            (got.episodes, got.successes),
            (10 + rescued, first + rescued)
        );
    }

    #[test]
    fn rescues_without_a_baseline_demonstrator_are_refused() {
        let mut cfg = Config::from_yaml("", &[]).unwrap();
        cfg.replay.demonstrations.policy = Some(ROLLING_WITNESS.into());
        cfg.replay.demonstrations.rescues = 10;
        let e = cfg.validate().unwrap_err().0;
        assert!(e.contains("replay.demonstrations.rescues"), "{e}");
        cfg.replay.demonstrations.policy = None;
        let e = cfg.validate().unwrap_err().0;
        assert!(e.contains("replay.demonstrations.policy"), "{e}");
    }
}
