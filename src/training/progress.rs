//! The machine-readable progress stream of `train --progress-json PATH`: one JSON object
//! per line, for drivers such as `scripts/sweep.py` (Ray Tune) that report a running
//! trainer's metrics and stop poor runs early.
//!
//! Lines, each with every field (`null` until known): `episodes` every
//! `logging.progress_every` episodes, `heldout` after each held-out evaluation,
//! `checkpoint` after each `checkpoint.pt`, and `done` at the end (`interrupted` set).

use anyhow::{Context, Result};
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

/// One line of the stream: the latest value of every metric.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ProgressLine {
    pub event: &'static str,
    pub episode: u64,
    pub env_steps: u64,
    pub grad_steps: u64,
    /// Success over the last `logging.rolling_window` training episodes.
    pub rolling_success: f64,
    pub epsilon: f64,
    /// Mean loss of the last `logging.learner_every` gradient steps.
    pub loss: Option<f64>,
    /// Greedy success on the held-out set at the last evaluation, and its mean length.
    pub heldout_success: Option<f64>,
    pub heldout_mean_steps: Option<f64>,
    /// Seconds since this process started training.
    pub wall_s: f64,
    /// Only on `done`: stopped by a signal (checkpoint written) rather than finished.
    pub interrupted: Option<bool>,
}

/// Writes [`ProgressLine`]s to a file or stdout, one flushed line per event.
pub struct ProgressStream {
    out: Box<dyn Write>,
    every: u64,
    latest: ProgressLine,
    start: Instant,
    /// The reader closed its end (a broken pipe): nothing more is written, and the
    /// trainer stops cleanly, checkpoint included, as on SIGTERM.
    reader_gone: bool,
}

impl ProgressStream {
    /// A stream into `path` (`-`: stdout), with an `episodes` line every `every` episodes.
    pub fn open(path: &Path, every: usize) -> Result<ProgressStream> {
        let out: Box<dyn Write> = if path.as_os_str() == "-" {
            Box::new(std::io::stdout())
        } else {
            let f = File::create(path).with_context(|| {
                format!("cannot write the progress stream '{}'", path.display())
            })?;
            Box::new(BufWriter::new(f))
        };
        Ok(ProgressStream {
            out,
            every: every as u64,
            latest: ProgressLine::default(),
            start: Instant::now(),
            reader_gone: false,
        })
    }

    /// True once the reader has gone away (the run should stop and checkpoint).
    pub fn reader_gone(&self) -> bool {
        self.reader_gone
    }

    fn emit(&mut self, event: &'static str) -> Result<()> {
        if self.reader_gone {
            return Ok(());
        }
        self.latest.event = event;
        self.latest.wall_s = self.start.elapsed().as_secs_f64();
        let line = serde_json::to_string(&self.latest)?;
        match writeln!(self.out, "{line}").and_then(|()| self.out.flush()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                self.reader_gone = true;
                Ok(())
            }
            r => Ok(r.context("cannot write the progress stream")?),
        }
    }

    /// A finished training episode; emits `episodes` on multiples of the period.
    pub fn episode(&mut self, episode: u64, env_steps: u64, rolling: f64, eps: f64) -> Result<()> {
        let l = &mut self.latest;
        (l.episode, l.env_steps, l.rolling_success, l.epsilon) = (episode, env_steps, rolling, eps);
        if episode.is_multiple_of(self.every) {
            self.emit("episodes")?;
        }
        Ok(())
    }

    /// Sets the training figures without a line (a batch of seeds emits its own).
    pub fn set_training(
        &mut self,
        episode: u64,
        env_steps: u64,
        grad_steps: u64,
        rolling: f64,
        eps: f64,
    ) {
        let l = &mut self.latest;
        (l.episode, l.env_steps, l.grad_steps) = (episode, env_steps, grad_steps);
        (l.rolling_success, l.epsilon) = (rolling, eps);
    }

    /// An `episodes` line now.
    pub fn episodes(&mut self) -> Result<()> {
        self.emit("episodes")
    }

    /// A learner log point (mean loss over the logging period).
    pub fn learner(&mut self, grad_steps: u64, loss: f64) {
        (self.latest.grad_steps, self.latest.loss) = (grad_steps, Some(loss));
    }

    /// A held-out evaluation.
    pub fn heldout(&mut self, success: f64, mean_steps: f64) -> Result<()> {
        self.latest.heldout_success = Some(success);
        self.latest.heldout_mean_steps = Some(mean_steps);
        self.emit("heldout")
    }

    /// `checkpoint.pt` was written.
    pub fn checkpoint(&mut self) -> Result<()> {
        self.emit("checkpoint")
    }

    /// The run ended (finished or interrupted).
    pub fn done(&mut self, grad_steps: u64, interrupted: bool) -> Result<()> {
        self.latest.grad_steps = grad_steps;
        self.latest.interrupted = Some(interrupted);
        self.emit("done")
    }
}
