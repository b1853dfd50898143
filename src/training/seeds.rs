//! `train --seeds`: S independent runs of one config in one process, seeds as a batch
//! dimension of the learner (docs/seeds.md).
//!
//! Each seed is a whole run of its own — env streams, replay memory, n-step queues,
//! ε and learning-rate schedules, target syncs, held-out evaluations, `best.pt`,
//! `checkpoint.pt`, CSVs and TensorBoard events — in `OUT/seed<K>/`, a folder that
//! every command reads as a single run's (and `train --resume OUT/seed<K>` continues
//! alone). Only the critics are shared work: a [`StackedLearner`] acts and learns for
//! every seed in one stacked pass. The seeds step in lockstep (same config, same env
//! steps), so they checkpoint together and a batch resumes as one; a seed that has
//! flown its episodes finishes and leaves the stack. `OUT/summary.json` and OUT's
//! TensorBoard run hold the protocol's figures over the seeds (docs/stability.md):
//! the interquartile mean of the final held-out success with its bootstrap CI, the
//! collapses, the episodes to 90 % rolling success.

use crate::agent::learner::{epsilon, learning_rate, Learner, LearnerState};
use crate::agent::replay::Batch;
use crate::agent::stacked::StackedLearner;
use crate::config::{Config, ConfigError};
use crate::sim::task::Task;
use crate::training::progress::ProgressStream;
use crate::training::train::{
    install_signal_handler, Lane, TrainOptions, TrainSummary, CHECKPOINT,
};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tensorboard_rs::summary::scalar;
use tensorboard_rs::summary_writer::FileWriter;

/// Held-out success a run must first reach before a drop counts as a collapse.
pub const REACH: f64 = 0.95;
/// Held-out success below which, after [`REACH`], a run collapsed.
pub const COLLAPSE: f64 = 0.90;

/// Where and how to train a batch of seeds.
#[derive(Debug, Clone)]
pub struct SeedsOptions {
    /// The batch's folder: `config.yaml`, `seeds.json`, `summary.json`, and one run
    /// folder per seed.
    pub out: PathBuf,
    pub seeds: Vec<u64>,
    pub resume: bool,
    pub force: bool,
    pub progress: bool,
    /// The batch's progress stream (`-`: stdout), as `train --progress-json`.
    pub progress_json: Option<PathBuf>,
}

/// The list of seeds of a batch folder (`seeds.json`), so that `--resume` needs the
/// folder alone.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SeedList {
    seeds: Vec<u64>,
}

/// Interquartile mean with its bootstrap 95 % CI, min and max over the seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Spread {
    pub iqm: f64,
    pub ci95: (f64, f64),
    pub min: f64,
    pub max: f64,
    pub n: usize,
}

/// One seed of the batch.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    pub seed: u64,
    pub dir: PathBuf,
    /// `None` when the seed stopped on an error (`error`).
    pub summary: Option<TrainSummary>,
    pub error: Option<String>,
    /// The final held-out success (the last evaluation).
    pub final_heldout: Option<f64>,
    /// First held-out evaluation ≥ [`REACH`] (episode), and evaluations below
    /// [`COLLAPSE`] after it.
    pub first_reach_episode: Option<usize>,
    pub collapses: usize,
}

/// What `train --seeds` reports, also written as `OUT/summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SeedsSummary {
    pub seeds: Vec<SeedRun>,
    pub final_heldout: Option<Spread>,
    pub seeds_without_collapse: usize,
    /// Episodes to 90 % rolling success, over the seeds that reached it.
    pub episodes_to_90: Option<Spread>,
    pub wall_s: f64,
    pub interrupted: bool,
}

/// The seeds of `--seeds` (`1-4`, `1,3,7-9`).
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, ConfigError> {
    crate::config::parse_seed_list(text).map_err(|e| ConfigError(format!("--seeds {e}")))
}

/// The interquartile mean (scipy's `trim_mean(x, 0.25)`: `⌊n/4⌋` cut from each end).
pub fn iqm(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let kept = &v[cut..v.len() - cut];
    kept.iter().sum::<f64>() / kept.len() as f64
}

/// [`iqm`] with the percentile 95 % CI of 2000 bootstrap resamples of the seeds.
pub fn spread(xs: &[f64]) -> Option<Spread> {
    if xs.is_empty() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let reps = 2000;
    let mut stats: Vec<f64> = (0..reps)
        .map(|_| {
            let sample: Vec<f64> = (0..xs.len())
                .map(|_| xs[rng.gen_range(0..xs.len())])
                .collect();
            iqm(&sample)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let at = |q: f64| stats[((q * (reps - 1) as f64).round() as usize).min(reps - 1)];
    Some(Spread {
        iqm: iqm(xs),
        ci95: (at(0.025), at(0.975)),
        min: xs.iter().copied().fold(f64::INFINITY, f64::min),
        max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        n: xs.len(),
    })
}

/// The held-out curve of a run folder (`heldout.csv`: episode, success rate).
fn heldout_curve(dir: &Path) -> Result<Vec<(usize, f64)>> {
    Ok(heldout_rows(dir)?
        .into_iter()
        .map(|(e, s, _)| (e, s))
        .collect())
}

/// Every held-out evaluation of a run folder: episode, success, mean steps.
fn heldout_rows(dir: &Path) -> Result<Vec<(usize, f64, f64)>> {
    let path = dir.join("heldout.csv");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read '{}'", path.display()))?;
    let mut rows = vec![];
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if let (Some(e), Some(s), Some(m)) = (f.first(), f.get(2), f.get(3)) {
            rows.push((e.parse()?, s.parse()?, m.parse()?));
        }
    }
    Ok(rows)
}

/// The first evaluation ≥ [`REACH`] and the evaluations below [`COLLAPSE`] after it.
fn collapses(curve: &[(usize, f64)]) -> (Option<usize>, usize) {
    match curve.iter().position(|&(_, s)| s >= REACH) {
        None => (None, 0),
        Some(i) => (
            Some(curve[i].0),
            curve[i..].iter().filter(|&&(_, s)| s < COLLAPSE).count(),
        ),
    }
}

/// Seed `k`'s config: the batch's with `seed = k` and no list, a single run's.
fn seed_config(cfg: &Config, seed: u64) -> Config {
    let mut c = cfg.clone();
    c.seed = seed;
    c.seeds = None;
    c
}

/// The seed list a batch folder was started with; refuses another.
fn check_seed_list(opts: &SeedsOptions) -> Result<()> {
    let path = opts.out.join("seeds.json");
    if !opts.resume {
        return Ok(());
    }
    let text = std::fs::read_to_string(&path).map_err(|_| {
        ConfigError(format!(
            "cannot resume: '{}' holds no seeds.json (it is not a batch of seeds; start it without --resume)",
            opts.out.display()
        ))
    })?;
    let saved: SeedList = serde_json::from_str(&text)
        .with_context(|| format!("'{}' is not a seed list", path.display()))?;
    if saved.seeds != opts.seeds {
        bail!(ConfigError(format!(
            "cannot resume with seeds {:?}: the batch in '{}' has {:?} (drop --seeds)",
            opts.seeds,
            opts.out.display(),
            saved.seeds
        )));
    }
    Ok(())
}

/// The seeds read back from a batch folder (for `train --resume OUT`).
pub fn saved_seeds(dir: &Path) -> Option<Vec<u64>> {
    let text = std::fs::read_to_string(dir.join("seeds.json")).ok()?;
    serde_json::from_str::<SeedList>(&text)
        .ok()
        .map(|s| s.seeds)
}

/// The batch's progress stream (`train --seeds --progress-json`): a single run's lines,
/// over the seeds, so that a driver (scripts/sweep.py) sees a batch as one trial whose
/// seeds are replicates. `episode` is the fewest episodes any seed has flown (every
/// seed is at least that far), `rolling_success` the mean over the seeds;
/// `heldout_success` is the IQM over the seeds of their k-th held-out evaluation, emitted
/// once every seed has made its k-th (so a line compares the seeds at one point of their
/// runs; a resumed batch reads the evaluations before the resume from the seeds'
/// `heldout.csv`), `heldout_mean_steps` their mean; a last `heldout` line at the end
/// holds the IQM of every seed's last evaluation (its final network's) where the
/// seeds made different numbers of them; `loss` is not given.
struct BatchProgress {
    stream: ProgressStream,
    every: usize,
    /// `episode / every` of the last `episodes` line.
    bucket: usize,
    /// Per seed: its held-out evaluations (success, mean steps) and the episode of the
    /// last one seen.
    heldout: Vec<Vec<(f64, f64)>>,
    seen: Vec<Option<usize>>,
    rounds: usize,
    /// Seeds that stopped on an error: left out of every figure from then on.
    failed: Vec<bool>,
}

impl BatchProgress {
    fn open(path: &Path, cfg: &Config, lanes: &[Lane], grads: u64) -> Result<BatchProgress> {
        let mut heldout = vec![];
        for l in lanes {
            let rows = heldout_rows(&l.dir)?;
            heldout.push(rows.into_iter().map(|(_, s, m)| (s, m)).collect::<Vec<_>>());
        }
        let mut p = BatchProgress {
            stream: ProgressStream::open(path, cfg.logging.progress_every)?,
            every: cfg.logging.progress_every,
            bucket: lanes.iter().map(|l| l.progress.episodes).min().unwrap_or(0)
                / cfg.logging.progress_every,
            // The rounds before a resume were reported by the process that flew them.
            rounds: heldout.iter().map(Vec::len).min().unwrap_or(0),
            heldout,
            seen: lanes.iter().map(|l| l.last_heldout).collect(),
            failed: lanes.iter().map(|_| false).collect(),
        };
        let env_steps = lanes
            .iter()
            .map(|l| l.progress.env_steps)
            .max()
            .unwrap_or(0);
        p.training(lanes, grads, epsilon(&cfg.agent, env_steps));
        Ok(p)
    }

    /// Sets the training figures (no line) from the seeds still counted; returns the
    /// fewest episodes among them.
    fn training(&mut self, lanes: &[Lane], grad_steps: u64, eps: f64) -> usize {
        let counted: Vec<&Lane> = lanes
            .iter()
            .zip(&self.failed)
            .filter(|(_, &f)| !f)
            .map(|(l, _)| l)
            .collect();
        let episode = counted
            .iter()
            .map(|l| l.progress.episodes)
            .min()
            .unwrap_or(0);
        let env_steps = counted
            .iter()
            .map(|l| l.progress.env_steps)
            .max()
            .unwrap_or(0);
        let rolling = counted
            .iter()
            .map(|l| crate::training::train::rolling_success(&l.progress))
            .sum::<f64>()
            / counted.len().max(1) as f64;
        self.stream
            .set_training(episode as u64, env_steps, grad_steps, rolling, eps);
        episode
    }

    /// The last `heldout` line: the IQM of every counted seed's last evaluation, where
    /// some seed's last one was not reported in a round.
    fn finish(&mut self) -> Result<()> {
        let live: Vec<&Vec<(f64, f64)>> = self
            .heldout
            .iter()
            .zip(&self.failed)
            .filter(|(h, &f)| !f && !h.is_empty())
            .map(|(h, _)| h)
            .collect();
        if live.is_empty() || live.iter().all(|h| h.len() == self.rounds) {
            return Ok(());
        }
        let success: Vec<f64> = live.iter().map(|h| h[h.len() - 1].0).collect();
        let steps = live.iter().map(|h| h[h.len() - 1].1).sum::<f64>() / live.len() as f64;
        self.stream.heldout(iqm(&success), steps)
    }

    /// The lines due after a lockstep (or after seeds finished).
    fn update(
        &mut self,
        lanes: &[Lane],
        results: &[Option<Result<TrainSummary, String>>],
        grad_steps: u64,
        eps: f64,
    ) -> Result<()> {
        for (f, r) in self.failed.iter_mut().zip(results) {
            *f |= matches!(r, Some(Err(_)));
        }
        let episode = self.training(lanes, grad_steps, eps);
        for (i, l) in lanes.iter().enumerate() {
            if l.last_heldout != self.seen[i] {
                self.seen[i] = l.last_heldout;
                let (s, m) = (l.last_heldout_success, l.last_heldout_steps);
                self.heldout[i].push((s.unwrap_or(f64::NAN), m.unwrap_or(f64::NAN)));
            }
        }
        let live = || self.heldout.iter().zip(&self.failed).filter(|(_, &f)| !f);
        let complete = live().map(|(h, _)| h.len()).min().unwrap_or(0);
        while self.rounds < complete {
            let k = self.rounds;
            let round: Vec<(f64, f64)> = live().map(|(h, _)| h[k]).collect();
            self.rounds += 1;
            let success: Vec<f64> = round.iter().map(|r| r.0).collect();
            let steps = round.iter().map(|r| r.1).sum::<f64>() / round.len() as f64;
            self.stream.heldout(iqm(&success), steps)?;
        }
        if episode / self.every > self.bucket {
            self.bucket = episode / self.every;
            self.stream.episodes()?;
        }
        Ok(())
    }
}

/// The active seeds: lane index, batch and TD buffers of each row of the stack.
struct Rows {
    lane: Vec<usize>,
    batches: Vec<Batch>,
    td: Vec<Vec<f32>>,
}

impl Rows {
    fn remove(&mut self, i: usize) {
        self.lane.remove(i);
        self.batches.remove(i);
        self.td.remove(i);
    }
}

/// Trains `opts.seeds` of `cfg` as one batch into `opts.out` (or resumes it).
pub fn train_seeds(cfg: &Config, opts: &SeedsOptions) -> Result<SeedsSummary> {
    install_signal_handler();
    if opts.seeds.is_empty() {
        bail!(ConfigError("--seeds names no seed".into()));
    }
    check_seed_list(opts)?;
    if crate::training::train::occupied(&opts.out)? && !opts.resume && !opts.force {
        bail!(ConfigError(format!(
            "output folder '{}' already holds a run; continue it with --resume, overwrite it with --force, or choose another with --out",
            opts.out.display()
        )));
    }
    if opts.force && !opts.resume && opts.out.is_dir() {
        std::fs::remove_dir_all(&opts.out)
            .with_context(|| format!("cannot clear '{}'", opts.out.display()))?;
    }
    if opts.resume {
        recover_checkpoints(&opts.out, &opts.seeds)?;
    }
    let n_actions = Task::from_config(cfg).maneuvers.len();
    let mut lanes = vec![];
    let mut states = vec![];
    for &seed in &opts.seeds {
        let c = seed_config(cfg, seed);
        let topts = TrainOptions {
            out: opts.out.join(format!("seed{seed}")),
            resume: opts.resume,
            force: opts.force,
            progress: false,
            progress_json: None,
        };
        let (lane, state): (Lane, LearnerState) =
            Lane::open(&c, &topts, false, |saved| match saved {
                Some(s) => Ok(s),
                None => Ok(Learner::new(&c, n_actions)?.state()),
            })?;
        lanes.push(lane);
        states.push(state);
    }
    // The shared config names the list trained, whichever gave it, so that
    // `train --config DIR/config.yaml` trains this batch again.
    let mut shared = cfg.clone();
    let text: Vec<String> = opts.seeds.iter().map(u64::to_string).collect();
    shared.seeds = Some(text.join(","));
    crate::atomic::write(&opts.out.join("config.yaml"), shared.to_yaml().as_bytes())?;
    let list = SeedList {
        seeds: opts.seeds.clone(),
    };
    crate::atomic::write(
        &opts.out.join("seeds.json"),
        serde_json::to_string_pretty(&list)?.as_bytes(),
    )?;
    // Seeds that finished before an interruption keep their folders as they are.
    let active: Vec<usize> = (0..lanes.len()).filter(|&i| !lanes[i].finished()).collect();
    let grads0 = states
        .iter()
        .map(|s| s.counters.grad_steps)
        .max()
        .unwrap_or(0);
    let active_states: Vec<LearnerState> = states
        .into_iter()
        .enumerate()
        .filter(|(i, _)| active.contains(i))
        .map(|(_, s)| s)
        .collect();
    let mut results: Vec<Option<Result<TrainSummary, String>>> =
        lanes.iter().map(|_| None).collect();
    let start = std::time::Instant::now();
    let mut progress = match &opts.progress_json {
        Some(p) => Some(BatchProgress::open(p, cfg, &lanes, grads0)?),
        None => None,
    };
    if !active.is_empty() {
        let mut stacked = StackedLearner::from_states(cfg, n_actions, &active_states)?;
        let mut rows = Rows {
            batches: active.iter().map(|_| Batch::default()).collect(),
            td: active.iter().map(|_| vec![]).collect(),
            lane: active,
        };
        run_batch(
            cfg,
            &opts.out,
            &mut lanes,
            &mut rows,
            &mut stacked,
            &mut results,
            progress.as_mut(),
        )?;
    }
    let summary = summarise(opts, &lanes, results, start.elapsed().as_secs_f64())?;
    crate::atomic::write(
        &opts.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    write_events(&opts.out, &summary);
    if let Some(p) = &mut progress {
        let grads = summary
            .seeds
            .iter()
            .filter_map(|s| s.summary.as_ref().map(|t| t.grad_steps))
            .max()
            .unwrap_or(0);
        p.finish()?;
        p.stream.done(grads, summary.interrupted)?;
    }
    let failed: Vec<String> = summary
        .seeds
        .iter()
        .filter_map(|s| s.error.as_ref().map(|e| format!("seed {}: {e}", s.seed)))
        .collect();
    if !failed.is_empty() {
        bail!(
            "{} (the other seeds finished: '{}')",
            failed.join("; "),
            opts.out.join("summary.json").display()
        );
    }
    Ok(summary)
}

/// The training loop of every active seed, in lockstep.
fn run_batch(
    cfg: &Config,
    out: &Path,
    lanes: &mut [Lane],
    rows: &mut Rows,
    stacked: &mut StackedLearner,
    results: &mut [Option<Result<TrainSummary, String>>],
    mut progress: Option<&mut BatchProgress>,
) -> Result<()> {
    let n = cfg.env.num_envs;
    let mut obs = vec![];
    let mut actions = vec![];
    let mut since: Vec<usize> = lanes.iter().map(|l| l.progress.episodes).collect();
    while !rows.lane.is_empty() {
        let reader_gone = progress.as_ref().is_some_and(|p| p.stream.reader_gone());
        if lanes[rows.lane[0]].stopped() || reader_gone {
            let active = rows.lane.clone();
            return checkpoint_batch(out, lanes, &active, |lane, i| {
                let s = lane.finish(true, &mut stacked.online(i), stacked.state(i))?;
                results[active[i]] = Some(Ok(s));
                Ok(())
            });
        }
        let env_steps = lanes[rows.lane[0]].progress.env_steps;
        let eps = epsilon(&cfg.agent, env_steps);
        obs.clear();
        for &l in &rows.lane {
            obs.extend_from_slice(&lanes[l].envs.obs);
        }
        actions.resize(rows.lane.len() * n, 0);
        stacked.act(&obs, n, eps, &mut actions);
        for (i, &l) in rows.lane.iter().enumerate() {
            lanes[l].step(&actions[i * n..(i + 1) * n]);
        }
        let due: Vec<usize> = rows
            .lane
            .iter()
            .map(|&l| lanes[l].grad_steps_due())
            .collect();
        if due.iter().any(|&d| d != due[0]) {
            bail!("the seeds of the batch fell out of lockstep ({due:?} gradient steps due)");
        }
        for _ in 0..due[0] {
            learn_once(lanes, rows, stacked, results, eps)?;
        }
        for (i, &l) in rows.lane.iter().enumerate() {
            let (_, ev) = lanes[l].count_episodes(eps)?;
            if ev {
                lanes[l].heldout_eval(&mut stacked.online(i))?;
            }
        }
        // All at once: the checkpoints of a batch are of one env step, so it resumes.
        // (Each seed's own multiples of the interval would checkpoint it S times an
        // interval.)
        let checkpointed = checkpoint_due(cfg, lanes, &rows.lane, &since);
        if checkpointed {
            checkpoint_batch(out, lanes, &rows.lane, |lane, i| {
                lane.checkpoint(stacked.state(i))
            })?;
            for &l in &rows.lane {
                since[l] = lanes[l].progress.episodes;
            }
        }
        for i in (0..rows.lane.len()).rev() {
            let l = rows.lane[i];
            if lanes[l].finished() {
                let s = lanes[l].finish(false, &mut stacked.online(i), stacked.state(i))?;
                results[l] = Some(Ok(s));
                stacked.retire(i)?;
                rows.remove(i);
            }
        }
        if let Some(p) = progress.as_deref_mut() {
            p.update(lanes, results, stacked.grad_steps(), eps)?;
            if checkpointed {
                p.stream.checkpoint()?;
            }
        }
    }
    Ok(())
}

/// The next generation of a seed's checkpoint, before the batch commits it.
const NEXT: &str = "checkpoint.pt.next";
/// In the batch folder while a generation is being renamed into place: every seed's
/// [`NEXT`] is whole, so a resume finishes the renames.
const COMMIT: &str = "checkpoint.commit";

/// Writes the checkpoints of every active seed as one generation: each seed's to
/// [`NEXT`], then the commit mark, then the renames over `checkpoint.pt`. A kill at
/// any point leaves one generation for all seeds (see [`recover_checkpoints`]), so the
/// batch always resumes at one env step.
fn checkpoint_batch(
    out: &Path,
    lanes: &mut [Lane],
    active: &[usize],
    mut write: impl FnMut(&mut Lane, usize) -> Result<()>,
) -> Result<()> {
    for (i, &l) in active.iter().enumerate() {
        lanes[l].checkpoint_file = NEXT;
        let r = write(&mut lanes[l], i);
        lanes[l].checkpoint_file = CHECKPOINT;
        r?;
    }
    crate::atomic::write(&out.join(COMMIT), b"renaming seed<K>/checkpoint.pt.next\n")?;
    for &l in active {
        let dir = &lanes[l].dir;
        std::fs::rename(dir.join(NEXT), dir.join(CHECKPOINT))
            .with_context(|| format!("cannot commit '{}'", dir.join(NEXT).display()))?;
    }
    std::fs::remove_file(out.join(COMMIT))
        .with_context(|| format!("cannot remove '{}'", out.join(COMMIT).display()))
}

/// After a kill: finishes a committed generation's renames, or drops an uncommitted
/// one (every seed keeps the previous generation).
fn recover_checkpoints(out: &Path, seeds: &[u64]) -> Result<()> {
    let committed = out.join(COMMIT).is_file();
    for &seed in seeds {
        let dir = out.join(format!("seed{seed}"));
        let next = dir.join(NEXT);
        if !next.is_file() {
            continue;
        }
        let done = if committed {
            std::fs::rename(&next, dir.join(CHECKPOINT))
        } else {
            std::fs::remove_file(&next)
        };
        done.with_context(|| format!("cannot recover '{}'", next.display()))?;
    }
    if committed {
        std::fs::remove_file(out.join(COMMIT))?;
    }
    Ok(())
}

/// Whether some active seed has flown `training.checkpoint_every` episodes since the
/// batch's last checkpoint (`since`: each seed's episodes then): so a kill loses less
/// than an interval of any seed. Resuming restores `since` (the episodes a checkpoint
/// holds), so the rule gives a resumed batch the checkpoints of the straight one.
fn checkpoint_due(cfg: &Config, lanes: &[Lane], active: &[usize], since: &[usize]) -> bool {
    let every = cfg.training.checkpoint_every;
    active
        .iter()
        .any(|&l| lanes[l].progress.episodes - since[l] >= every)
}

/// One gradient step of every active seed; a seed that diverges is stopped with its
/// error (its last good checkpoint kept) and the others step without it.
fn learn_once(
    lanes: &mut [Lane],
    rows: &mut Rows,
    stacked: &mut StackedLearner,
    results: &mut [Option<Result<TrainSummary, String>>],
    eps: f64,
) -> Result<()> {
    for (i, &l) in rows.lane.iter().enumerate() {
        lanes[l].sample(&mut rows.batches[i]);
    }
    loop {
        if rows.lane.is_empty() {
            return Ok(());
        }
        match stacked.learn(&rows.batches, &mut rows.td) {
            Ok(stats) => {
                let grads = stacked.grad_steps();
                let lr = learning_rate(&lanes[rows.lane[0]].cfg.agent, grads - 1);
                for (i, &l) in rows.lane.iter().enumerate() {
                    lanes[l].learned(&rows.batches[i], &rows.td[i], stats[i], grads, lr, eps)?;
                }
                return Ok(());
            }
            Err(diverged) => {
                for (i, e) in diverged.into_iter().rev() {
                    let l = rows.lane[i];
                    let err = lanes[l].failed(e.into());
                    results[l] = Some(Err(format!("{err:#}")));
                    stacked.retire(i)?;
                    rows.remove(i);
                }
            }
        }
    }
}

/// Every seed's outcome and the figures over the seeds.
fn summarise(
    opts: &SeedsOptions,
    lanes: &[Lane],
    results: Vec<Option<Result<TrainSummary, String>>>,
    wall_s: f64,
) -> Result<SeedsSummary> {
    let mut seeds = vec![];
    for ((lane, &seed), r) in lanes.iter().zip(&opts.seeds).zip(results) {
        let (summary, error) = match r {
            Some(Ok(s)) => (Some(s), None),
            Some(Err(e)) => (None, Some(e)),
            // Finished before this process: its own summary.json.
            None => (read_summary(&lane.dir), None),
        };
        let curve = heldout_curve(&lane.dir).unwrap_or_default();
        let (first_reach_episode, collapses) = collapses(&curve);
        seeds.push(SeedRun {
            seed,
            dir: lane.dir.clone(),
            summary,
            error,
            final_heldout: curve.last().map(|&(_, s)| s),
            first_reach_episode,
            collapses,
        });
    }
    let finals: Vec<f64> = seeds.iter().filter_map(|s| s.final_heldout).collect();
    let to_90: Vec<f64> = seeds
        .iter()
        .filter_map(|s| s.summary.as_ref()?.episodes_to_90.map(|e| e as f64))
        .collect();
    Ok(SeedsSummary {
        final_heldout: spread(&finals),
        seeds_without_collapse: seeds
            .iter()
            .filter(|s| s.first_reach_episode.is_some() && s.collapses == 0)
            .count(),
        episodes_to_90: spread(&to_90),
        interrupted: seeds
            .iter()
            .any(|s| s.summary.as_ref().is_some_and(|x| x.interrupted)),
        seeds,
        wall_s,
    })
}

/// A finished run's `summary.json` (its fields as `train` wrote them).
fn read_summary(dir: &Path) -> Option<TrainSummary> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// The batch's own TensorBoard run: the IQM of the seeds' held-out success at every
/// evaluation they share, and the final figures.
fn write_events(dir: &Path, s: &SeedsSummary) {
    let mut tb = FileWriter::new(dir);
    let curves: Vec<Vec<(usize, f64)>> = s
        .seeds
        .iter()
        .map(|r| heldout_curve(&r.dir).unwrap_or_default())
        .collect();
    let shortest = curves.iter().map(Vec::len).min().unwrap_or(0);
    for j in 0..shortest {
        let xs: Vec<f64> = curves.iter().map(|c| c[j].1).collect();
        let ep = curves[0][j].0;
        tb.add_summary(scalar("seeds/heldout_success_iqm", iqm(&xs) as f32), ep);
        let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        tb.add_summary(scalar("seeds/heldout_success_min", lo as f32), ep);
    }
    if let Some(f) = &s.final_heldout {
        tb.add_summary(scalar("seeds/final_heldout_iqm", f.iqm as f32), 0);
    }
    tb.add_summary(
        scalar("seeds/without_collapse", s.seeds_without_collapse as f32),
        0,
    );
    tb.flush();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_parse_ranges_and_refuse_repeats() {
        assert_eq!(parse_seeds("1-4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("1,3,7-9").unwrap(), vec![1, 3, 7, 8, 9]);
        for bad in ["", "4-1", "a", "1,1", "1-3,2"] {
            assert!(parse_seeds(bad).is_err(), "{bad}");
        }
    }

    /// IQM as scipy's trim_mean(·, 0.25) and rliable compute it, by hand.
    #[test]
    fn iqm_cuts_a_quarter_from_each_end() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0]), 2.5);
        // n = 10: two cut from each end.
        let xs: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(iqm(&xs), (3..=8).map(f64::from).sum::<f64>() / 6.0);
        assert_eq!(iqm(&[0.5, 100.0, 0.6, 0.7, -50.0]), (0.5 + 0.6 + 0.7) / 3.0);
        let s = spread(&xs).unwrap();
        assert!(s.ci95.0 <= s.iqm && s.iqm <= s.ci95.1 && s.min == 1.0 && s.max == 10.0);
    }

    #[test]
    fn a_collapse_is_a_drop_below_90_after_reaching_95() {
        let c = [
            (100, 0.5),
            (200, 0.96),
            (300, 0.89),
            (400, 0.97),
            (500, 0.80),
        ];
        assert_eq!(collapses(&c), (Some(200), 2));
        assert_eq!(collapses(&[(100, 0.94), (200, 0.5)]), (None, 0));
    }
}
