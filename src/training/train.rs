//! `train`: the PER-DDQN training loop of paper Table II, vectorised (SPEC §6–8).
//!
//! One story, top to bottom: every env's action from one batched forward pass,
//! one lockstep env step, every transition into the one memory, a gradient step
//! every K env steps, per-episode logs, checkpoints, held-out evaluations.

use crate::agent::learner::{LearnStats, Learner};
use crate::agent::nstep::NStep;
use crate::agent::replay::{Batch, Replay};
use crate::config::{BestBy, Config, ConfigError};
use crate::evaluate::rollout;
use crate::seeding::Domain;
use crate::sim::batch::{EnvBatch, StepOut};

use crate::io::checkpoint::{self, Checkpoint, LearnAcc, Progress, RunState};
use crate::sim::task::{episode_starts, Outcome, Start, Task};
use crate::training::demonstrations;
use crate::training::logging::{self, Recorder};
use crate::training::progress::ProgressStream;
use crate::training::tensorboard;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by SIGINT/SIGTERM: the loop finishes its step, checkpoints and returns.
static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the SIGINT/SIGTERM handler once per process.
pub fn install_signal_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    });
}

/// Where and how to train.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub out: PathBuf,
    /// Continue the run in `out` from its `checkpoint.pt`.
    pub resume: bool,
    /// Overwrite a folder that already holds another run.
    pub force: bool,
    pub progress: bool,
    /// Also write the machine-readable progress stream here (`-`: stdout).
    pub progress_json: Option<PathBuf>,
}

/// What a finished (or stopped) run reports, also written as `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    pub episodes: usize,
    pub env_steps: u64,
    pub grad_steps: u64,
    pub wall_s: f64,
    pub env_steps_per_s: f64,
    pub grad_steps_per_s: f64,
    /// Success rate over the last `rolling_window` training episodes.
    pub rolling_success: f64,
    /// First episode at which the rolling success reached 90% over a full window
    /// (also when that was before a resume).
    pub episodes_to_90: Option<usize>,
    /// Wall-clock seconds of this process until then (held-out evaluations included);
    /// `None` when it was reached before a resume.
    pub seconds_to_90: Option<f64>,
    pub best_heldout: Option<(f64, usize)>,
    /// Episodes flown by `replay.demonstrations`' demonstrator, those it won, and the
    /// transitions kept from them in the replay memory (all 0 without it).
    pub demonstration_episodes: usize,
    pub demonstration_successes: usize,
    pub demonstration_transitions: usize,
    pub interrupted: bool,
}

/// A resume needs the folder's checkpoint.
fn check_resumable(dir: &Path) -> Result<()> {
    if !dir.join("checkpoint.pt").is_file() {
        return Err(ConfigError(format!(
            "cannot resume: '{}' holds no checkpoint.pt (start the run without --resume)",
            dir.display()
        ))
        .into());
    }
    Ok(())
}

/// True when the run folder holds anything.
fn occupied(dir: &Path) -> Result<bool> {
    Ok(dir.is_dir() && std::fs::read_dir(dir)?.next().is_some())
}

/// Refuses to mix two runs unless told to (before any work, so a refusal is quick).
fn refuse_occupied(opts: &TrainOptions) -> Result<()> {
    if occupied(&opts.out)? && !opts.resume && !opts.force {
        return Err(ConfigError(format!(
            "output folder '{}' already holds a run; continue it with --resume, overwrite it with --force, or choose another with --out",
            opts.out.display()
        ))
        .into());
    }
    Ok(())
}

/// Prepares the run folder: clears it for a forced new run, writes the config.
fn prepare_dir(cfg: &Config, opts: &TrainOptions) -> Result<()> {
    let dir = &opts.out;
    if occupied(dir)? && !opts.resume {
        std::fs::remove_dir_all(dir)
            .with_context(|| format!("cannot clear '{}'", dir.display()))?;
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder '{}'", dir.display()))?;
    crate::atomic::write(&dir.join("config.yaml"), cfg.to_yaml().as_bytes())
        .with_context(|| format!("output folder '{}' is not writable", dir.display()))
}

/// Config keys whose values are baked into a run's saved state: a resume must keep
/// the checkpoint's values (the checkpoint's config is the authority for them).
const BAKED_KEYS: &[&str] = &[
    "seed",
    "env",
    "maneuvers",
    "reward",
    "observation",
    "agent.hidden",
    "agent.dueling",
    "agent.gamma",
    "agent.n_step",
    "agent.time_limit_bootstrap",
    "agent.device",
    // The instant filter masks the Double-DQN target's argmax: the learned Q is the
    // filtered policy's value, so the filter cannot change inside a run.
    "filter",
    "replay.kind",
    "replay.capacity",
    "replay.alpha",
    "replay.priority_eps",
    // β is part of the saved sampler state (it anneals from β0 by β_inc per batch):
    // a new β0 could not take effect, so it is refused rather than ignored.
    "replay.beta0",
    "replay.beta_inc",
    // The demonstrations are flown into the memory when the run starts; the margin
    // loss's λ and l go with them, so one run learns from one recipe.
    "replay.demonstrations",
    // The task: its starts, conditions and observation fields are in the saved env
    // streams and the replay memory.
    "scenario",
    // The held-out episodes and the rule that keeps best.pt: the saved best score was
    // measured with them.
    "training.heldout_seed",
    "training.heldout_episodes",
    "training.best_by",
];

/// Refuses a resume config that contradicts the checkpoint's in any baked-in key.
pub fn check_resume_config(saved: &Config, wanted: &Config) -> Result<(), ConfigError> {
    match saved.first_difference(wanted, BAKED_KEYS) {
        None => Ok(()),
        Some((key, was, asked)) => Err(ConfigError(format!(
            "cannot resume with a different '{key}' (checkpoint: {was}, asked: {asked}): it is baked into the saved replay memory, networks or env streams; drop that --set, or start a new run"
        ))),
    }
}

/// The mutable pieces of a run; each component owns its state.
struct Run {
    cfg: Config,
    envs: EnvBatch,
    nstep: NStep,
    replay: Replay,
    learner: Learner,
    progress: Progress,
}

impl Run {
    fn fresh(cfg: &Config) -> Result<Run> {
        let task = Task::from_config(cfg);
        let n_actions = task.maneuvers.len();
        let a = &cfg.agent;
        let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
        let mut progress = Progress::default();
        if let Some(d) = demonstrations::fill(&task, cfg, &mut replay)? {
            progress.demonstration_episodes = d.episodes;
            progress.demonstration_successes = d.successes;
        }
        Ok(Run {
            nstep: NStep::new(cfg.env.num_envs, a.n_step, a.gamma, a.time_limit_bootstrap),
            replay,
            envs: EnvBatch::with_streams(task, cfg.env.num_envs, cfg.seed),
            learner: Learner::new(cfg, n_actions)?,
            progress,
            cfg: cfg.clone(),
        })
    }

    /// Builds a run from a full checkpoint; `cfg` may change only what the saved
    /// state does not depend on (episodes, budgets, logging, lr, ε, β0, …).
    fn from_checkpoint(cfg: &Config, path: &Path) -> Result<Run> {
        let s = match checkpoint::load(path)? {
            Checkpoint::Full(s) => s,
            Checkpoint::Policy(_) => anyhow::bail!(
                "'{}' is a policy checkpoint without training state; resume needs a run's checkpoint.pt",
                path.display()
            ),
        };
        check_resume_config(&s.config, cfg)?;
        let task = Task::from_config(cfg);
        let n_actions = task.maneuvers.len();
        let RunState {
            progress,
            learner,
            replay,
            envs,
            nstep,
            ..
        } = *s;
        if envs.x.len() != cfg.env.num_envs || nstep.num_envs() != cfg.env.num_envs {
            anyhow::bail!(
                "checkpoint '{}' holds a batch of another size than env.num_envs",
                path.display()
            );
        }
        Ok(Run {
            learner: Learner::restore(cfg, n_actions, &learner)
                .with_context(|| format!("checkpoint '{}'", path.display()))?,
            replay: Replay::restore(&cfg.replay, replay)
                .with_context(|| format!("checkpoint '{}'", path.display()))?,
            envs: EnvBatch::from_state(task, envs),
            nstep,
            progress,
            cfg: cfg.clone(),
        })
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let state = RunState {
            config: self.cfg.clone(),
            progress: self.progress.clone(),
            learner: self.learner.state(),
            replay: self.replay.state(),
            envs: self.envs.state.clone(),
            nstep: self.nstep.clone(),
        };
        checkpoint::save_full(&dir.join("checkpoint.pt"), &state)
    }

    fn save_best(&self, dir: &Path) -> Result<()> {
        checkpoint::save_policy(
            &dir.join("best.pt"),
            &self.cfg,
            &self.progress,
            self.learner.online(),
        )
    }

    fn rolling_success(&self) -> f64 {
        let r = &self.progress.recent;
        if r.is_empty() {
            return 0.0;
        }
        r.iter().map(|&s| s as f64).sum::<f64>() / r.len() as f64
    }

    /// Greedy success rate and mean episode length on the held-out set.
    fn heldout(&mut self, starts: &[Start]) -> Result<(f64, f64)> {
        let r = rollout::run(
            &self.envs.task,
            self.learner.online_mut(),
            starts.to_vec(),
            self.cfg.eval.num_envs,
            &[],
        )?;
        let wins = r
            .ends
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .count();
        let steps = r.ends.iter().map(|e| e.steps as f64).sum::<f64>() / r.ends.len() as f64;
        Ok((wins as f64 / r.ends.len() as f64, steps))
    }

    /// Every env's step into the n-step queues, completed transitions into the memory
    /// (training envs never idle: each draws its next start from its own stream, so
    /// every row of `out` is valid).
    fn store(&mut self, prev_obs: &[f32], actions: &[usize], out: &StepOut) {
        self.nstep
            .store_step(prev_obs, actions, out, &mut self.replay);
    }
}

impl LearnAcc {
    fn add(&mut self, s: LearnStats) {
        self.n += 1;
        self.loss += s.loss as f64;
        self.td += s.mean_abs_td as f64;
        self.q += s.mean_q as f64;
    }
}

fn progress_bar(total: usize, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} episodes | {msg} | ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb
}

/// Trains per `cfg` into `opts.out` (or resumes it) and returns the summary.
pub fn train(cfg: &Config, opts: &TrainOptions) -> Result<TrainSummary> {
    install_signal_handler();
    STOP.store(false, Ordering::SeqCst);
    let dir = &opts.out;
    if cfg.filter.walls == crate::config::WallTest::Rolling {
        return Err(ConfigError(
            "filter.walls: rolling is a decision-time filter (uavroute eval, export, uavroute.load_policy): train the network with filter.walls: none and put the filter on its export (scripts/ensemble.py --set filter.walls=rolling), as models/f16 is built".into(),
        )
        .into());
    }
    // The run is built (a resume checked against its checkpoint, the demonstrations
    // flown) before anything in the folder changes.
    refuse_occupied(opts)?;
    let mut run = if opts.resume {
        check_resumable(dir)?;
        Run::from_checkpoint(cfg, &dir.join("checkpoint.pt"))?
    } else {
        Run::fresh(cfg)?
    };
    prepare_dir(cfg, opts)?;
    if opts.resume {
        logging::truncate_csv(&dir.join("episodes.csv"), run.progress.episodes as u64)?;
        logging::truncate_csv(&dir.join("learner.csv"), run.learner.grad_steps())?;
        logging::truncate_csv(&dir.join("heldout.csv"), run.progress.episodes as u64)?;
        let (episodes, grads) = (run.progress.episodes as u64, run.learner.grad_steps());
        tensorboard::truncate_events(dir, |tag, step| {
            step <= if logging::counts_gradient_steps(tag) {
                grads
            } else {
                episodes
            }
        })?;
    }
    let stream = match &opts.progress_json {
        Some(p) => Some(ProgressStream::open(p, cfg.logging.progress_every)?),
        None => None,
    };
    let mut rec = Recorder::open(dir, cfg, opts.resume, stream)?;
    let t = &cfg.training;
    let heldout_starts = episode_starts(
        &run.envs.task,
        t.heldout_seed,
        Domain::HeldOut,
        t.heldout_episodes,
    );
    let n = cfg.env.num_envs;
    let a = &cfg.agent;
    let mut prev_obs = vec![0f32; run.envs.obs.len()];
    let mut actions = vec![0usize; n];
    let mut out = StepOut::default();
    let mut batch = Batch::default();
    let mut td = Vec::with_capacity(a.batch_size);
    let mut seconds_to_90 = None;
    let mut last_heldout = None;
    let pb = progress_bar(t.episodes, opts.progress);
    pb.set_position(run.progress.episodes as u64);
    let start = Instant::now();
    let (steps0, grads0) = (run.progress.env_steps, run.learner.grad_steps());
    let mut last_log = Instant::now();
    let mut last_log_steps = (run.progress.env_steps, run.learner.grad_steps());

    while run.progress.episodes < t.episodes
        && t.max_env_steps.is_none_or(|m| run.progress.env_steps < m)
        && !STOP.load(Ordering::SeqCst)
        && !rec.progress_reader_gone()
    {
        let eps = run.learner.epsilon(run.progress.env_steps);
        prev_obs.copy_from_slice(&run.envs.obs);
        run.learner.act(&run.envs.obs, n, eps, &mut actions);
        run.envs.step(&actions, &mut out);
        run.store(&prev_obs, &actions, &out);
        run.progress.env_steps += n as u64;

        if run.progress.env_steps >= a.warmup_steps as u64 && run.replay.len() >= a.batch_size {
            run.progress.train_credit += n;
            while run.progress.train_credit >= a.train_every {
                run.progress.train_credit -= a.train_every;
                run.replay.sample(a.batch_size, &mut batch);
                let stats = match run.learner.learn(&batch, &mut td) {
                    Ok(s) => s,
                    Err(e) => {
                        rec.flush()?;
                        let ck = dir.join("checkpoint.pt");
                        let kept = if ck.is_file() {
                            format!("the last good checkpoint is '{}'", ck.display())
                        } else {
                            format!("no checkpoint.pt was written yet in '{}'", dir.display())
                        };
                        return Err(e.context(format!("training stopped; {kept}")));
                    }
                };
                run.replay.update_priorities(&batch.index, &td)?;
                let acc = &mut run.progress.learn_acc;
                acc.add(stats);
                if acc.n as usize >= cfg.logging.learner_every {
                    let dt = last_log.elapsed().as_secs_f64().max(1e-9);
                    let grads = run.learner.grad_steps();
                    let env_sps = (run.progress.env_steps - last_log_steps.0) as f64 / dt;
                    let grad_sps = (grads - last_log_steps.1) as f64 / dt;
                    let k = acc.n as f64;
                    rec.learner(
                        grads,
                        run.progress.env_steps,
                        acc.loss / k,
                        acc.td / k,
                        acc.q / k,
                        run.replay.beta(),
                        run.learner.learning_rate(grads.saturating_sub(1)),
                        env_sps,
                        grad_sps,
                    )?;
                    rec.scalar("learner/epsilon", eps, grads);
                    *acc = LearnAcc::default();
                    last_log = Instant::now();
                    last_log_steps = (run.progress.env_steps, grads);
                }
            }
        }

        let (mut want_ckpt, mut want_eval) = (false, false);
        for e in &out.finished {
            if run.progress.episodes >= t.episodes {
                break;
            }
            run.progress.episodes += 1;
            let ep = run.progress.episodes;
            let recent = &mut run.progress.recent;
            recent.push_back(u8::from(e.outcome == Outcome::Success));
            if recent.len() > cfg.logging.rolling_window {
                recent.pop_front();
            }
            let full_window = recent.len() == cfg.logging.rolling_window;
            let rolling = run.rolling_success();
            if run.progress.reached_90.is_none() && full_window && rolling >= 0.9 {
                run.progress.reached_90 = Some(ep);
                seconds_to_90 = Some(start.elapsed().as_secs_f64());
            }
            let code = e.outcome.code();
            rec.episode(
                ep as u64,
                run.progress.env_steps,
                e.outcome.name(),
                code,
                e.ret,
                e.steps,
                rolling,
                eps,
            )?;
            want_ckpt |= ep.is_multiple_of(t.checkpoint_every);
            want_eval |= t.heldout_every > 0 && ep.is_multiple_of(t.heldout_every);
            pb.set_position(ep as u64);
        }
        if !out.finished.is_empty() {
            let sps =
                (run.progress.env_steps - steps0) as f64 / start.elapsed().as_secs_f64().max(1e-9);
            pb.set_message(format!(
                "rolling success {:5.1}% | {:.0} env steps/s",
                100.0 * run.rolling_success(),
                sps
            ));
        }
        if want_eval {
            heldout_eval(&mut run, &mut rec, &heldout_starts, dir)?;
            last_heldout = Some(run.progress.episodes);
        }
        if want_ckpt {
            rec.flush()?;
            run.save(dir)?;
            rec.checkpoint_written()?;
        }
    }
    let interrupted = STOP.load(Ordering::SeqCst) || rec.progress_reader_gone();
    // Whatever ended the run (episodes or env steps), its final network is evaluated.
    if !interrupted && t.heldout_every > 0 && last_heldout != Some(run.progress.episodes) {
        heldout_eval(&mut run, &mut rec, &heldout_starts, dir)?;
    }
    if t.heldout_every == 0 {
        run.save_best(dir)?;
    }
    rec.flush()?;
    run.save(dir)?;
    rec.checkpoint_written()?;
    pb.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let grads = run.learner.grad_steps();
    let summary = TrainSummary {
        episodes: run.progress.episodes,
        env_steps: run.progress.env_steps,
        grad_steps: grads,
        wall_s: wall,
        env_steps_per_s: (run.progress.env_steps - steps0) as f64 / wall.max(1e-9),
        grad_steps_per_s: (grads - grads0) as f64 / wall.max(1e-9),
        rolling_success: run.rolling_success(),
        episodes_to_90: run.progress.reached_90,
        seconds_to_90,
        best_heldout: run.progress.best_heldout,
        demonstration_episodes: run.progress.demonstration_episodes,
        demonstration_successes: run.progress.demonstration_successes,
        demonstration_transitions: run.replay.kept(),
        interrupted,
    };
    crate::atomic::write(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    rec.done(grads, interrupted)?;
    Ok(summary)
}

/// Whether a held-out result (success rate, mean decisions per episode) beats the best
/// so far under `training.best_by`.
fn better_heldout(p: &Progress, by: BestBy, success: f64, steps: f64) -> bool {
    match p.best_heldout {
        None => true,
        Some((b, _)) if success > b => true,
        Some((b, _)) => {
            by == BestBy::SuccessThenSteps
                && success == b
                && p.best_heldout_steps.is_some_and(|s| steps < s)
        }
    }
}

/// Greedy evaluation on the held-out set; keeps the best network as `best.pt`.
fn heldout_eval(run: &mut Run, rec: &mut Recorder, starts: &[Start], dir: &Path) -> Result<()> {
    let (success, steps) = run.heldout(starts)?;
    let ep = run.progress.episodes;
    rec.heldout(ep as u64, run.progress.env_steps, success, steps)?;
    if run.cfg.logging.heldout_snapshots {
        let snaps = dir.join("snapshots");
        std::fs::create_dir_all(&snaps)
            .with_context(|| format!("cannot create '{}'", snaps.display()))?;
        let p = snaps.join(format!("ep{ep:06}.pt"));
        checkpoint::save_policy(&p, &run.cfg, &run.progress, run.learner.online())?;
    }
    if better_heldout(&run.progress, run.cfg.training.best_by, success, steps) {
        run.progress.best_heldout = Some((success, ep));
        run.progress.best_heldout_steps = Some(steps);
        run.save_best(dir)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_by_success_then_steps_breaks_ties_by_fewer_steps_only() {
        let mut p = Progress::default();
        assert!(better_heldout(&p, BestBy::Success, 0.5, 100.0));
        p.best_heldout = Some((0.9, 100));
        p.best_heldout_steps = Some(120.0);
        for by in [BestBy::Success, BestBy::SuccessThenSteps] {
            assert!(better_heldout(&p, by, 0.92, 200.0), "higher success wins");
            assert!(
                !better_heldout(&p, by, 0.88, 50.0),
                "lower success never does"
            );
        }
        assert!(!better_heldout(&p, BestBy::Success, 0.9, 100.0));
        assert!(better_heldout(&p, BestBy::SuccessThenSteps, 0.9, 110.0));
        assert!(!better_heldout(&p, BestBy::SuccessThenSteps, 0.9, 120.0));
    }

    /// The instant filter masks the Double-DQN target: a resume may not switch it.
    #[test]
    fn a_resume_may_not_switch_the_filter() {
        let on = Config::from_yaml(
            "observation:\n  encoding: area\n  maneuver_margins_m: 1000\nfilter:\n  walls: instant\n",
            &[],
        )
        .unwrap();
        let off = Config::from_yaml(&on.to_yaml(), &["filter.walls=none".into()]).unwrap();
        let e = check_resume_config(&on, &off).unwrap_err();
        assert!(e.0.contains("'filter'"), "{e}");
        assert!(check_resume_config(&on, &on).is_ok());
    }
}
