//! `uavroute train`.

use super::ConfigArgs;
use crate::config::Config;
use crate::training::train::{train, TrainOptions};
use anyhow::Result;
use clap::Args;
use std::io::IsTerminal;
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
    let (cfg, out) = match &a.resume {
        Some(dir) => (
            Config::load(&dir.join("config.yaml"), &a.cfg.set)?,
            dir.clone(),
        ),
        None => {
            let cfg = a.cfg.load()?;
            let out = a
                .out
                .clone()
                .unwrap_or_else(|| default_out(&cfg, &a.cfg.config));
            (cfg, out)
        }
    };
    let opts = TrainOptions {
        out: out.clone(),
        resume: a.resume.is_some(),
        force: a.force,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        progress_json: a.progress_json.clone(),
    };
    let s = train(&cfg, &opts)?;
    let verb = if s.interrupted {
        "interrupted; checkpoint written"
    } else {
        "done"
    };
    println!("train {verb}: {}", out.display());
    println!(
        "  episodes {} | env steps {} | gradient steps {} | {:.1} s | {:.0} env steps/s | {:.0} grad steps/s",
        s.episodes, s.env_steps, s.grad_steps, s.wall_s, s.env_steps_per_s, s.grad_steps_per_s
    );
    println!(
        "  rolling success (last {} episodes): {:.1}%",
        cfg.logging.rolling_window,
        100.0 * s.rolling_success
    );
    if let (Some(e), Some(t)) = (s.episodes_to_90, s.seconds_to_90) {
        println!("  reached 90% rolling success at episode {e} after {t:.1} s");
    }
    if let Some((b, e)) = s.best_heldout {
        println!(
            "  best held-out greedy success {:.1}% at episode {e} -> best.pt",
            100.0 * b
        );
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
