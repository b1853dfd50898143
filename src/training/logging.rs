//! Run logs (SPEC §8): TensorBoard event files plus CSV mirrors of the same scalars,
//! so curves can be read without TensorBoard (scripts/plot_curves.py does).
//!
//! The event files sit in the run folder itself, so `tensorboard --logdir runs` names
//! each run by its folder; a fresh run also logs its config (TEXT and HPARAMS tabs).

use crate::config::Config;
use crate::training::progress::ProgressStream;
use crate::training::tensorboard;
use anyhow::{Context, Result};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;
use tensorboard_rs::summary::scalar;
use tensorboard_rs::summary_writer::FileWriter;

/// Header of `episodes.csv`.
pub const EPISODE_HEADER: &str = "episode,env_steps,outcome,return,length,rolling_success,epsilon";
/// Header of `learner.csv`.
pub const LEARNER_HEADER: &str =
    "grad_step,env_steps,loss,mean_abs_td,mean_q,beta,lr,env_steps_per_s,grad_steps_per_s";
/// Header of `heldout.csv`.
pub const HELDOUT_HEADER: &str = "episode,env_steps,success_rate,mean_steps";

/// Writes every scalar to TensorBoard and its CSV mirror.
pub struct Recorder {
    tb: FileWriter,
    episodes: BufWriter<File>,
    learner: BufWriter<File>,
    heldout: BufWriter<File>,
    /// `train --progress-json`: the same events as JSON lines.
    progress: Option<ProgressStream>,
}

fn open_csv(path: &Path, header: &str) -> Result<BufWriter<File>> {
    let fresh = !path.exists();
    let f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("cannot open '{}' for writing", path.display()))?;
    let mut w = BufWriter::new(f);
    if fresh {
        writeln!(w, "{header}")?;
    }
    Ok(w)
}

/// On resume: drops CSV rows logged after the checkpoint (first column > `keep_upto`),
/// so the mirror holds each episode or step once.
pub fn truncate_csv(path: &Path, keep_upto: u64) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let reader = BufReader::new(File::open(path)?);
    let mut kept = String::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line?;
        let first = line.split(',').next().unwrap_or("");
        let keep = i == 0
            || first
                .parse::<u64>()
                .map(|v| v <= keep_upto)
                .unwrap_or(false);
        if keep {
            kept.push_str(&line);
            kept.push('\n');
        }
    }
    crate::atomic::write(path, kept.as_bytes())
}

/// Whether a scalar tag's step is the gradient step (`learner/…`, `perf/…`) rather
/// than the episode (`episode/…`, `heldout/…`).
pub fn counts_gradient_steps(tag: &str) -> bool {
    tag.starts_with("learner/") || tag.starts_with("perf/")
}

impl Recorder {
    /// Opens (or, on resume, appends to) the logs of the run folder `dir`; a fresh run
    /// (`resumed` false) also logs `cfg` as text and as HParams. `progress` also gets
    /// every event.
    pub fn open(
        dir: &Path,
        cfg: &Config,
        resumed: bool,
        progress: Option<ProgressStream>,
    ) -> Result<Recorder> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create '{}'", dir.display()))?;
        let mut tb = FileWriter::new(dir);
        if !resumed {
            let group = dir.file_name().and_then(|n| n.to_str()).unwrap_or("run");
            tb.add_summary(tensorboard::config_text(cfg), 0);
            tb.add_summary(tensorboard::hparams(cfg, group), 0);
        }
        Ok(Recorder {
            tb,
            episodes: open_csv(&dir.join("episodes.csv"), EPISODE_HEADER)?,
            learner: open_csv(&dir.join("learner.csv"), LEARNER_HEADER)?,
            heldout: open_csv(&dir.join("heldout.csv"), HELDOUT_HEADER)?,
            progress,
        })
    }

    /// True once the reader of the progress stream has gone away.
    pub fn progress_reader_gone(&self) -> bool {
        self.progress.as_ref().is_some_and(|p| p.reader_gone())
    }

    /// One scalar into TensorBoard.
    pub fn scalar(&mut self, tag: &str, value: f64, step: u64) {
        self.tb
            .add_summary(scalar(tag, value as f32), step as usize);
    }

    /// Per-episode scalars: return, length, outcome, rolling success (paper's
    /// "cumulative winning rate"), ε.
    #[allow(clippy::too_many_arguments)]
    pub fn episode(
        &mut self,
        episode: u64,
        env_steps: u64,
        outcome: &str,
        outcome_code: usize,
        ret: f64,
        length: u32,
        rolling_success: f64,
        epsilon: f64,
    ) -> Result<()> {
        self.scalar("episode/return", ret, episode);
        self.scalar("episode/length", length as f64, episode);
        self.scalar("episode/outcome", outcome_code as f64, episode);
        self.scalar(
            "episode/success",
            f64::from(u8::from(outcome == "success")),
            episode,
        );
        self.scalar("episode/rolling_success", rolling_success, episode);
        self.scalar("episode/epsilon", epsilon, episode);
        writeln!(
            self.episodes,
            "{episode},{env_steps},{outcome},{ret:.6},{length},{rolling_success:.4},{epsilon:.5}"
        )?;
        if let Some(p) = &mut self.progress {
            p.episode(episode, env_steps, rolling_success, epsilon)?;
        }
        Ok(())
    }

    /// Learner scalars averaged over `logging.learner_every` gradient steps.
    #[allow(clippy::too_many_arguments)]
    pub fn learner(
        &mut self,
        grad_step: u64,
        env_steps: u64,
        loss: f64,
        mean_abs_td: f64,
        mean_q: f64,
        beta: f64,
        lr: f64,
        env_sps: f64,
        grad_sps: f64,
    ) -> Result<()> {
        self.scalar("learner/loss", loss, grad_step);
        self.scalar("learner/mean_abs_td", mean_abs_td, grad_step);
        self.scalar("learner/mean_q", mean_q, grad_step);
        self.scalar("learner/beta", beta, grad_step);
        self.scalar("learner/lr", lr, grad_step);
        self.scalar("perf/env_steps_per_s", env_sps, grad_step);
        self.scalar("perf/grad_steps_per_s", grad_sps, grad_step);
        writeln!(
            self.learner,
            "{grad_step},{env_steps},{loss:.6},{mean_abs_td:.6},{mean_q:.6},{beta:.6},{lr:.3e},{env_sps:.1},{grad_sps:.1}"
        )?;
        if let Some(p) = &mut self.progress {
            p.learner(grad_step, loss);
        }
        Ok(())
    }

    /// A greedy evaluation on the held-out set.
    pub fn heldout(
        &mut self,
        episode: u64,
        env_steps: u64,
        success: f64,
        mean_steps: f64,
    ) -> Result<()> {
        self.scalar("heldout/success_rate", success, episode);
        self.scalar("heldout/mean_steps", mean_steps, episode);
        writeln!(
            self.heldout,
            "{episode},{env_steps},{success:.5},{mean_steps:.2}"
        )?;
        if let Some(p) = &mut self.progress {
            p.heldout(success, mean_steps)?;
        }
        Ok(())
    }

    /// `checkpoint.pt` was just written.
    pub fn checkpoint_written(&mut self) -> Result<()> {
        match &mut self.progress {
            Some(p) => p.checkpoint(),
            None => Ok(()),
        }
    }

    /// The run ended; `interrupted` when a signal stopped it.
    pub fn done(&mut self, grad_steps: u64, interrupted: bool) -> Result<()> {
        match &mut self.progress {
            Some(p) => p.done(grad_steps, interrupted),
            None => Ok(()),
        }
    }

    /// Flushes every log to disk.
    pub fn flush(&mut self) -> Result<()> {
        self.tb.flush();
        self.episodes.flush()?;
        self.learner.flush()?;
        self.heldout.flush()?;
        Ok(())
    }
}
