//! `train`: the PER-DDQN training loop of paper Table II, vectorised (SPEC §6–8).
//!
//! One story, top to bottom: every env's action from one batched forward pass,
//! one lockstep env step, every transition into the one memory, a gradient step
//! every K env steps, per-episode logs, checkpoints, held-out evaluations.

use crate::agent::critic::Critic;
use crate::agent::learner::{LearnStats, Learner, LearnerState};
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

/// Installs the SIGINT/SIGTERM handler once per process and clears an earlier stop.
pub fn install_signal_handler() {
    STOP.store(false, Ordering::SeqCst);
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
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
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
pub(crate) fn occupied(dir: &Path) -> Result<bool> {
    Ok(dir.is_dir() && std::fs::read_dir(dir)?.next().is_some())
}

/// Refuses to mix two runs unless told to (before any work, so a refusal is quick).
pub(crate) fn refuse_occupied(opts: &TrainOptions) -> Result<()> {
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

/// One run's everything but its learner: environments, n-step queues, replay memory,
/// progress, logs, held-out episodes. The learner is a single [`Learner`] for `train`
/// or a row of a [`crate::agent::stacked::StackedLearner`] for `train --seeds`; each
/// component owns its state.
pub(crate) struct Lane {
    pub cfg: Config,
    pub dir: PathBuf,
    pub envs: EnvBatch,
    nstep: NStep,
    pub replay: Replay,
    pub progress: Progress,
    rec: Recorder,
    heldout_starts: Vec<Start>,
    prev_obs: Vec<f32>,
    out: StepOut,
    pb: ProgressBar,
    seconds_to_90: Option<f64>,
    /// Episode of the last held-out evaluation.
    pub(crate) last_heldout: Option<usize>,
    /// The last held-out success rate (the final network's, at the end), and its mean
    /// episode length.
    pub last_heldout_success: Option<f64>,
    pub(crate) last_heldout_steps: Option<f64>,
    /// The file [`Lane::checkpoint`] writes in the run folder: `checkpoint.pt`, or the
    /// next generation of a batch's checkpoints (`train --seeds`), renamed into place
    /// once every seed has written its own.
    pub(crate) checkpoint_file: &'static str,
    start: Instant,
    steps0: u64,
    grads0: u64,
    last_log: Instant,
    last_log_steps: (u64, u64),
}

/// A run's resumable checkpoint, in its folder.
pub const CHECKPOINT: &str = "checkpoint.pt";

impl Lane {
    /// Opens the run in `opts.out`: a fresh one or, with `opts.resume`, the one its
    /// checkpoint holds; `learner` builds the learner from the saved state (`None`:
    /// fresh). Everything is checked and built before anything in the folder changes.
    pub fn open<L>(
        cfg: &Config,
        opts: &TrainOptions,
        show_progress: bool,
        learner: impl FnOnce(Option<LearnerState>) -> Result<L>,
    ) -> Result<(Lane, L)> {
        let dir = &opts.out;
        if cfg.filter.walls == crate::config::WallTest::Rolling {
            return Err(ConfigError(
                "filter.walls: rolling is a decision-time filter (uavroute eval, export, uavroute.load_policy): train the network with filter.walls: none and put the filter on its export (scripts/ensemble.py --set filter.walls=rolling), as models/f16 is built".into(),
            )
            .into());
        }
        refuse_occupied(opts)?;
        let task = Task::from_config(cfg);
        let (envs, nstep, replay, progress, saved) = if opts.resume {
            check_resumable(dir)?;
            from_checkpoint(cfg, task, &dir.join("checkpoint.pt"))?
        } else {
            let a = &cfg.agent;
            let mut replay = Replay::new(&cfg.replay, task.obs_dim(), cfg.seed);
            let mut progress = Progress::default();
            if let Some(d) = demonstrations::fill(&task, cfg, &mut replay)? {
                progress.demonstration_episodes = d.episodes;
                progress.demonstration_successes = d.successes;
            }
            let nstep = NStep::new(cfg.env.num_envs, a.n_step, a.gamma, a.time_limit_bootstrap);
            let envs = EnvBatch::with_streams(task, cfg.env.num_envs, cfg.seed);
            (envs, nstep, replay, progress, None)
        };
        let grads = saved.as_ref().map_or(0, |l| l.counters.grad_steps);
        let learner = learner(saved)
            .with_context(|| format!("checkpoint '{}'", dir.join("checkpoint.pt").display()))?;
        prepare_dir(cfg, opts)?;
        if opts.resume {
            logging::truncate_csv(&dir.join("episodes.csv"), progress.episodes as u64)?;
            logging::truncate_csv(&dir.join("learner.csv"), grads)?;
            logging::truncate_csv(&dir.join("heldout.csv"), progress.episodes as u64)?;
            let episodes = progress.episodes as u64;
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
        let rec = Recorder::open(dir, cfg, opts.resume, stream)?;
        let t = &cfg.training;
        let heldout_starts = episode_starts(
            &envs.task,
            t.heldout_seed,
            Domain::HeldOut,
            t.heldout_episodes,
        );
        let pb = progress_bar(t.episodes, show_progress);
        pb.set_position(progress.episodes as u64);
        let steps0 = progress.env_steps;
        let lane = Lane {
            prev_obs: vec![0f32; envs.obs.len()],
            out: StepOut::default(),
            cfg: cfg.clone(),
            dir: dir.clone(),
            envs,
            nstep,
            replay,
            progress,
            rec,
            heldout_starts,
            pb,
            seconds_to_90: None,
            last_heldout: None,
            last_heldout_success: None,
            last_heldout_steps: None,
            checkpoint_file: CHECKPOINT,
            start: Instant::now(),
            steps0,
            grads0: grads,
            last_log: Instant::now(),
            last_log_steps: (steps0, grads),
        };
        Ok((lane, learner))
    }

    /// Whether the run has flown its episodes or its env-step budget.
    pub fn finished(&self) -> bool {
        let t = &self.cfg.training;
        self.progress.episodes >= t.episodes
            || t.max_env_steps
                .is_some_and(|m| self.progress.env_steps >= m)
    }

    /// Whether the run must stop now (a signal, or the progress reader gone).
    pub fn stopped(&self) -> bool {
        STOP.load(Ordering::SeqCst) || self.rec.progress_reader_gone()
    }

    /// Every env's step with `actions` (chosen on `envs.obs`), into the n-step queues
    /// and the memory (training envs never idle: each draws its next start from its own
    /// stream, so every row of the step is valid).
    pub fn step(&mut self, actions: &[usize]) {
        self.prev_obs.copy_from_slice(&self.envs.obs);
        self.envs.step(actions, &mut self.out);
        self.nstep
            .store_step(&self.prev_obs, actions, &self.out, &mut self.replay);
        self.progress.env_steps += self.envs.len() as u64;
    }

    /// Gradient steps due after this env step: one every K env steps once the warm-up
    /// is over and the memory holds a batch.
    pub fn grad_steps_due(&mut self) -> usize {
        let a = &self.cfg.agent;
        if self.progress.env_steps < a.warmup_steps as u64 || self.replay.len() < a.batch_size {
            return 0;
        }
        self.progress.train_credit += self.envs.len();
        let mut due = 0;
        while self.progress.train_credit >= a.train_every {
            self.progress.train_credit -= a.train_every;
            due += 1;
        }
        due
    }

    /// Samples the next batch.
    pub fn sample(&mut self, batch: &mut Batch) {
        self.replay.sample(self.cfg.agent.batch_size, batch);
    }

    /// After a gradient step: the priorities of `batch` from `td`, the learner's logs.
    pub fn learned(
        &mut self,
        batch: &Batch,
        td: &[f32],
        stats: LearnStats,
        grads: u64,
        lr: f64,
        eps: f64,
    ) -> Result<()> {
        self.replay.update_priorities(&batch.index, td)?;
        let acc = &mut self.progress.learn_acc;
        acc.add(stats);
        if (acc.n as usize) < self.cfg.logging.learner_every {
            return Ok(());
        }
        let dt = self.last_log.elapsed().as_secs_f64().max(1e-9);
        let env_sps = (self.progress.env_steps - self.last_log_steps.0) as f64 / dt;
        let grad_sps = (grads - self.last_log_steps.1) as f64 / dt;
        let k = acc.n as f64;
        self.rec.learner(
            grads,
            self.progress.env_steps,
            acc.loss / k,
            acc.td / k,
            acc.q / k,
            self.replay.beta(),
            lr,
            env_sps,
            grad_sps,
        )?;
        self.rec.scalar("learner/epsilon", eps, grads);
        *acc = LearnAcc::default();
        self.last_log = Instant::now();
        self.last_log_steps = (self.progress.env_steps, grads);
        Ok(())
    }

    /// A gradient step that failed: the error, with where the last good checkpoint is.
    pub fn failed(&mut self, e: anyhow::Error) -> anyhow::Error {
        let _ = self.rec.flush();
        let ck = self.dir.join("checkpoint.pt");
        let kept = if ck.is_file() {
            format!("the last good checkpoint is '{}'", ck.display())
        } else {
            format!(
                "no checkpoint.pt was written yet in '{}'",
                self.dir.display()
            )
        };
        e.context(format!("training stopped; {kept}"))
    }

    /// Logs the episodes that ended in the last step; returns whether a checkpoint and
    /// a held-out evaluation are due.
    pub fn count_episodes(&mut self, eps: f64) -> Result<(bool, bool)> {
        let t = &self.cfg.training;
        let window = self.cfg.logging.rolling_window;
        let (mut want_ckpt, mut want_eval) = (false, false);
        for e in &self.out.finished {
            if self.progress.episodes >= t.episodes {
                break;
            }
            self.progress.episodes += 1;
            let ep = self.progress.episodes;
            let recent = &mut self.progress.recent;
            recent.push_back(u8::from(e.outcome == Outcome::Success));
            if recent.len() > window {
                recent.pop_front();
            }
            let full_window = recent.len() == window;
            let rolling = rolling_success(&self.progress);
            if self.progress.reached_90.is_none() && full_window && rolling >= 0.9 {
                self.progress.reached_90 = Some(ep);
                self.seconds_to_90 = Some(self.start.elapsed().as_secs_f64());
            }
            self.rec.episode(
                ep as u64,
                self.progress.env_steps,
                e.outcome.name(),
                e.outcome.code(),
                e.ret,
                e.steps,
                rolling,
                eps,
            )?;
            want_ckpt |= ep.is_multiple_of(t.checkpoint_every);
            want_eval |= t.heldout_every > 0 && ep.is_multiple_of(t.heldout_every);
            self.pb.set_position(ep as u64);
        }
        if !self.out.finished.is_empty() {
            let sps = (self.progress.env_steps - self.steps0) as f64
                / self.start.elapsed().as_secs_f64().max(1e-9);
            self.pb.set_message(format!(
                "rolling success {:5.1}% | {:.0} env steps/s",
                100.0 * rolling_success(&self.progress),
                sps
            ));
        }
        Ok((want_ckpt, want_eval))
    }

    /// Greedy evaluation of `critic` on the held-out set; keeps the best as `best.pt`.
    pub fn heldout_eval(&mut self, critic: &mut Critic) -> Result<()> {
        let r = rollout::run(
            &self.envs.task,
            critic,
            self.heldout_starts.clone(),
            self.cfg.eval.num_envs,
            &[],
        )?;
        let wins = r
            .ends
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .count();
        let steps = r.ends.iter().map(|e| e.steps as f64).sum::<f64>() / r.ends.len() as f64;
        let success = wins as f64 / r.ends.len() as f64;
        let ep = self.progress.episodes;
        self.rec
            .heldout(ep as u64, self.progress.env_steps, success, steps)?;
        self.last_heldout = Some(ep);
        self.last_heldout_success = Some(success);
        self.last_heldout_steps = Some(steps);
        if self.cfg.logging.heldout_snapshots {
            let snaps = self.dir.join("snapshots");
            std::fs::create_dir_all(&snaps)
                .with_context(|| format!("cannot create '{}'", snaps.display()))?;
            let p = snaps.join(format!("ep{ep:06}.pt"));
            checkpoint::save_policy(&p, &self.cfg, &self.progress, critic)?;
        }
        if better_heldout(&self.progress, self.cfg.training.best_by, success, steps) {
            self.progress.best_heldout = Some((success, ep));
            self.progress.best_heldout_steps = Some(steps);
            checkpoint::save_policy(&self.dir.join("best.pt"), &self.cfg, &self.progress, critic)?;
        }
        Ok(())
    }

    /// Writes `checkpoint.pt` with the learner's state (logs flushed first).
    pub fn checkpoint(&mut self, learner: LearnerState) -> Result<()> {
        self.rec.flush()?;
        let state = RunState {
            config: self.cfg.clone(),
            progress: self.progress.clone(),
            learner,
            replay: self.replay.state(),
            envs: self.envs.state.clone(),
            nstep: self.nstep.clone(),
        };
        checkpoint::save_full(&self.dir.join(self.checkpoint_file), &state)?;
        self.rec.checkpoint_written()
    }

    /// Ends the run: the final network's held-out evaluation (whatever ended it),
    /// `best.pt` without held-out evaluations, the checkpoint and `summary.json`.
    pub fn finish(
        &mut self,
        interrupted: bool,
        critic: &mut Critic,
        learner: LearnerState,
    ) -> Result<TrainSummary> {
        let every = self.cfg.training.heldout_every;
        if !interrupted && every > 0 && self.last_heldout != Some(self.progress.episodes) {
            self.heldout_eval(critic)?;
        }
        if every == 0 {
            checkpoint::save_policy(&self.dir.join("best.pt"), &self.cfg, &self.progress, critic)?;
        }
        let grads = learner.counters.grad_steps;
        self.checkpoint(learner)?;
        self.pb.finish_and_clear();
        let wall = self.start.elapsed().as_secs_f64();
        let p = &self.progress;
        let summary = TrainSummary {
            episodes: p.episodes,
            env_steps: p.env_steps,
            grad_steps: grads,
            wall_s: wall,
            env_steps_per_s: (p.env_steps - self.steps0) as f64 / wall.max(1e-9),
            grad_steps_per_s: (grads - self.grads0) as f64 / wall.max(1e-9),
            rolling_success: rolling_success(p),
            episodes_to_90: p.reached_90,
            seconds_to_90: self.seconds_to_90,
            best_heldout: p.best_heldout,
            demonstration_episodes: p.demonstration_episodes,
            demonstration_successes: p.demonstration_successes,
            demonstration_transitions: self.replay.kept(),
            interrupted,
        };
        crate::atomic::write(
            &self.dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        self.rec.done(grads, interrupted)?;
        Ok(summary)
    }
}

/// The saved pieces of a run from its full checkpoint; `cfg` may change only what the
/// saved state does not depend on (episodes, budgets, logging, lr, ε, β0, …).
#[allow(clippy::type_complexity)]
fn from_checkpoint(
    cfg: &Config,
    task: Task,
    path: &Path,
) -> Result<(EnvBatch, NStep, Replay, Progress, Option<LearnerState>)> {
    let s = match checkpoint::load(path)? {
        Checkpoint::Full(s) => s,
        Checkpoint::Policy(_) => anyhow::bail!(
            "'{}' is a policy checkpoint without training state; resume needs a run's checkpoint.pt",
            path.display()
        ),
    };
    check_resume_config(&s.config, cfg)?;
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
    let replay = Replay::restore(&cfg.replay, replay)
        .with_context(|| format!("checkpoint '{}'", path.display()))?;
    Ok((
        EnvBatch::from_state(task, envs),
        nstep,
        replay,
        progress,
        Some(learner),
    ))
}

pub(crate) fn rolling_success(p: &Progress) -> f64 {
    let r = &p.recent;
    if r.is_empty() {
        return 0.0;
    }
    r.iter().map(|&s| s as f64).sum::<f64>() / r.len() as f64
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
    let n_actions = Task::from_config(cfg).maneuvers.len();
    let (mut lane, mut learner) = Lane::open(cfg, opts, opts.progress, |saved| match saved {
        Some(s) => Learner::restore(cfg, n_actions, &s),
        None => Ok(Learner::new(cfg, n_actions)?),
    })?;
    let n = cfg.env.num_envs;
    let mut actions = vec![0usize; n];
    let mut batch = Batch::default();
    let mut td = Vec::with_capacity(cfg.agent.batch_size);
    while !lane.finished() && !lane.stopped() {
        let eps = learner.epsilon(lane.progress.env_steps);
        learner.act(&lane.envs.obs, n, eps, &mut actions);
        lane.step(&actions);
        for _ in 0..lane.grad_steps_due() {
            lane.sample(&mut batch);
            let stats = match learner.learn(&batch, &mut td) {
                Ok(s) => s,
                Err(e) => return Err(lane.failed(e)),
            };
            let grads = learner.grad_steps();
            let lr = learner.learning_rate(grads.saturating_sub(1));
            lane.learned(&batch, &td, stats, grads, lr, eps)?;
        }
        let (want_ckpt, want_eval) = lane.count_episodes(eps)?;
        if want_eval {
            lane.heldout_eval(learner.online_mut())?;
        }
        if want_ckpt {
            lane.checkpoint(learner.state())?;
        }
    }
    let interrupted = lane.stopped();
    let state = learner.state();
    lane.finish(interrupted, learner.online_mut(), state)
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
