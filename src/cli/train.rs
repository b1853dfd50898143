//! `uavroute train`.

use super::ConfigArgs;
use crate::config::Config;
use crate::training::train::{train, TrainOptions, TrainSummary};
use anyhow::Result;
use clap::Args;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

/// Arguments of `train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Run folder (default: `<logging.runs_dir>/<config name>-seed<seed>`, or the first
    /// free `…-2`, `…-3` when that one already holds a run).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its checkpoint.pt; its config.yaml plus
    /// any `--set` overrides (e.g. a larger training.episodes) is the config.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Overwrite an output folder that already holds a run.
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Write machine-readable progress to this file (`-`: stdout), one JSON object per
    /// line: every `logging.progress_every` episodes, after each held-out evaluation and
    /// checkpoint, and at the end (used by scripts/sweep.py).
    #[arg(long, value_name = "PATH")]
    pub progress_json: Option<PathBuf>,
}

pub fn run(a: TrainArgs) -> Result<()> {
    let (cfg, out_dir) = match &a.resume {
        Some(dir) => {
            a.cfg.note_ignored(
                "--resume continues the run with its own config.yaml; change it with --set",
            );
            (
                Config::load(&dir.join("config.yaml"), &a.cfg.set)?,
                dir.clone(),
            )
        }
        None => {
            let cfg = a.cfg.load()?;
            let out = a
                .out
                .clone()
                .unwrap_or_else(|| default_out(&cfg, &a.cfg.path()));
            (cfg, out)
        }
    };
    let opts = TrainOptions {
        out: out_dir.clone(),
        resume: a.resume.is_some(),
        force: a.force,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        progress_json: a.progress_json.clone(),
    };
    let s = train(&cfg, &opts)?;
    // With `--progress-json -` stdout carries only JSON lines: the summary goes to
    // stderr. A closed stdout or stderr does not fail a run whose files are written.
    let mut out: Box<dyn Write> = match &a.progress_json {
        Some(p) if p.as_os_str() == "-" => Box::new(std::io::stderr()),
        _ => Box::new(std::io::stdout()),
    };
    let _ = write_summary(&mut out, &s, &out_dir, cfg.logging.rolling_window);
    Ok(())
}

/// The human summary of a finished (or interrupted) run.
fn write_summary(
    w: &mut dyn Write,
    s: &TrainSummary,
    dir: &std::path::Path,
    window: usize,
) -> std::io::Result<()> {
    let verb = if s.interrupted {
        "interrupted; checkpoint written"
    } else {
        "done"
    };
    writeln!(w, "train {verb}: {}", dir.display())?;
    writeln!(
        w,
        "  episodes {} | env steps {} | gradient steps {} | {:.1} s | {:.0} env steps/s | {:.0} grad steps/s",
        s.episodes, s.env_steps, s.grad_steps, s.wall_s, s.env_steps_per_s, s.grad_steps_per_s
    )?;
    writeln!(
        w,
        "  rolling success (last {window} episodes): {:.1}%",
        100.0 * s.rolling_success
    )?;
    if s.demonstration_episodes > 0 || s.demonstration_transitions > 0 {
        writeln!(
            w,
            "  demonstrations: {} episodes flown, {} won, {} transitions kept in the memory",
            s.demonstration_episodes, s.demonstration_successes, s.demonstration_transitions
        )?;
    }
    match (s.episodes_to_90, s.seconds_to_90) {
        (Some(e), Some(t)) => writeln!(
            w,
            "  reached 90% rolling success at episode {e} after {t:.1} s"
        )?,
        (Some(e), None) => writeln!(
            w,
            "  reached 90% rolling success at episode {e} (before the resume)"
        )?,
        _ => {}
    }
    if let Some((b, e)) = s.best_heldout {
        writeln!(
            w,
            "  best held-out greedy success {:.1}% at episode {e} -> best.pt",
            100.0 * b
        )?;
    }
    Ok(())
}

/// The default run folder; re-running the same command starts a new folder instead of
/// refusing (an explicit `--out` that holds a run is refused).
fn default_out(cfg: &Config, config_path: &std::path::Path) -> PathBuf {
    let stem = config_path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("run");
    let base = PathBuf::from(&cfg.logging.runs_dir).join(format!("{stem}-seed{}", cfg.seed));
    let occupied = |p: &PathBuf| {
        std::fs::read_dir(p)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false)
    };
    if !occupied(&base) {
        return base;
    }
    (2..)
        .map(|k| PathBuf::from(format!("{}-{k}", base.display())))
        .find(|p| !occupied(p))
        .expect("a free folder name exists")
}
