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
    /// Train these seeds as one batch (`1-10`, `1,3,5`): one process, the critics of
    /// all seeds stacked; each seed's run in `<out>/seed<K>` (default out:
    /// `<logging.runs_dir>/<config name>-seeds<list>`), the figures over the seeds in
    /// `<out>/summary.json`. `--resume <out>` continues the batch. Takes the place of
    /// the config's `seeds` list.
    #[arg(long, value_name = "LIST")]
    pub seeds: Option<String>,
}

pub fn run(a: TrainArgs) -> Result<()> {
    let batch = a
        .resume
        .as_deref()
        .and_then(crate::training::seeds::saved_seeds);
    // The config's own list (`seeds`) makes a batch as `--seeds` does.
    let listed = match (&a.seeds, &a.resume) {
        (None, None) => a.cfg.load()?.seeds,
        _ => None,
    };
    if a.seeds.is_some() || batch.is_some() || listed.is_some() {
        return run_seeds(a, batch, listed);
    }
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

/// `train --seeds`: the batch, then its summary over the seeds.
fn run_seeds(a: TrainArgs, saved: Option<Vec<u64>>, listed: Option<String>) -> Result<()> {
    use crate::training::seeds::{parse_seeds, train_seeds, SeedsOptions};
    let list = a.seeds.clone().or(listed);
    let asked = list.as_deref().map(parse_seeds).transpose()?;
    let (cfg, out, seeds) = match (&a.resume, saved) {
        (Some(dir), Some(saved)) => {
            a.cfg.note_ignored(
                "--resume continues the batch with its own config.yaml; change it with --set",
            );
            let cfg = Config::load(&dir.join("config.yaml"), &a.cfg.set)?;
            (cfg, dir.clone(), asked.unwrap_or(saved))
        }
        (Some(dir), None) => {
            return Err(crate::config::ConfigError(format!(
                "cannot resume '{}' with --seeds: it holds no seeds.json (resume a single run without --seeds)",
                dir.display()
            ))
            .into())
        }
        (None, _) => {
            let cfg = a.cfg.load()?;
            let seeds = asked.expect("--seeds or the config's seeds was given");
            let out = a.out.clone().unwrap_or_else(|| {
                let stem = a
                    .cfg
                    .path()
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("run")
                    .to_string();
                let list = list.as_deref().unwrap_or_default().replace(',', "_");
                PathBuf::from(&cfg.logging.runs_dir).join(format!("{stem}-seeds{list}"))
            });
            (cfg, out, seeds)
        }
    };
    let opts = SeedsOptions {
        out: out.clone(),
        seeds,
        resume: a.resume.is_some(),
        force: a.force,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        progress_json: a.progress_json.clone(),
    };
    let s = train_seeds(&cfg, &opts)?;
    // With `--progress-json -` stdout carries only JSON lines, as for a single run.
    let mut w: Box<dyn Write> = match &a.progress_json {
        Some(p) if p.as_os_str() == "-" => Box::new(std::io::stderr()),
        _ => Box::new(std::io::stdout()),
    };
    let verb = if s.interrupted {
        "interrupted; checkpoints written"
    } else {
        "done"
    };
    let _ = writeln!(
        w,
        "train --seeds {verb}: {} ({:.1} s)",
        out.display(),
        s.wall_s
    );
    for r in &s.seeds {
        let fin = r
            .final_heldout
            .map_or("-".into(), |f| format!("{:.1}%", 100.0 * f));
        let _ = writeln!(
            w,
            "  seed {}: final held-out {fin}, collapses {}, {}",
            r.seed,
            r.collapses,
            r.dir.display()
        );
    }
    if let Some(f) = &s.final_heldout {
        let _ = writeln!(
            w,
            "  final held-out success: IQM {:.2}% (95% CI {:.2}–{:.2}%), min {:.2}%, over {} seeds; {} without a collapse",
            100.0 * f.iqm,
            100.0 * f.ci95.0,
            100.0 * f.ci95.1,
            100.0 * f.min,
            f.n,
            s.seeds_without_collapse
        );
    }
    Ok(())
}
