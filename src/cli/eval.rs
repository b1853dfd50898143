//! `uavroute eval`: the evaluation protocol of SPEC §9 on any policy.

use super::ConfigArgs;
use crate::config::{Config, ConfigError};
use crate::evaluate::eval::{self, Report};
use crate::evaluate::policy::{Policy, PursuitPolicy, RandomPolicy};
use crate::evaluate::rollout::{self, episode_starts};
use crate::export::{self, ScriptPolicy};
use crate::seeding::Domain;
use crate::sim::env::Task;
use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Arguments of `eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// A checkpoint (checkpoint.pt, best.pt), an exported policy (with its .json
    /// sidecar), `pursuit` or `random`.
    #[arg(long)]
    pub policy: String,
    /// Episodes (default: eval.episodes).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Evaluation seed (default: eval.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also evaluate the pursuit and random baselines on the same episodes.
    #[arg(long)]
    pub baselines: bool,
    /// Skip the minimum-time reference.
    #[arg(long)]
    pub no_reference: bool,
    /// Report file.
    #[arg(long, default_value = "eval.json")]
    pub out: PathBuf,
    /// Write the trajectories of N representative episodes (some wins, every failure
    /// cause) to trajectories.json beside the report, for scripts/plot_trajectories.py.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub trajectories: usize,
}

/// A policy and the config of the task it was made for.
fn resolve(spec: &str, cfg_args: &ConfigArgs) -> Result<(Box<dyn Policy>, Config)> {
    let with_overrides =
        |c: Config| -> Result<Config> { Ok(Config::from_yaml(&c.to_yaml(), &cfg_args.set)?) };
    match spec {
        "pursuit" | "random" => {
            let cfg = cfg_args.load()?;
            let task = Task::from_config(&cfg);
            let p: Box<dyn Policy> = if spec == "pursuit" {
                Box::new(PursuitPolicy::new(&task))
            } else {
                Box::new(RandomPolicy::new(task.maneuvers.len(), cfg.eval.seed))
            };
            Ok((p, cfg))
        }
        path => {
            let path = Path::new(path);
            if !path.is_file() {
                return Err(ConfigError(format!(
                    "--policy '{}' is neither pursuit, random nor an existing file (a checkpoint .pt or an exported policy)",
                    path.display()
                ))
                .into());
            }
            if export::sidecar_path(path).is_file() && !is_checkpoint(path) {
                let p = ScriptPolicy::load(path)?;
                let cfg = with_overrides(p.config()?)?;
                Ok((Box::new(p), cfg))
            } else {
                let (critic, cfg) = crate::training::checkpoint::load_critic(path)?;
                Ok((Box::new(critic), with_overrides(cfg)?))
            }
        }
    }
}

fn is_checkpoint(path: &Path) -> bool {
    crate::training::checkpoint::load(path).is_ok()
}

fn evaluate(
    policy: &mut dyn Policy,
    task: &Task,
    starts: &[crate::sim::env::Start],
    refs: Option<&[Option<f64>]>,
    cfg: &Config,
    record: &[usize],
) -> Result<(Report, rollout::Rollout)> {
    let r = rollout::run(task, policy, starts.to_vec(), cfg.eval.num_envs, record)?;
    let mut rep = eval::report(&policy.name(), &r.ends, task.dt, refs);
    crate::runtime::configure_torch(1);
    rep.latency = Some(eval::latency(
        task,
        policy,
        starts,
        1024.min(starts.len().max(1)),
        5000,
    )?);
    Ok((rep, r))
}

pub fn run(a: EvalArgs) -> Result<()> {
    let (mut policy, mut cfg) = resolve(&a.policy, &a.cfg)?;
    if let Some(n) = a.episodes {
        cfg.eval.episodes = n;
    }
    if let Some(s) = a.seed {
        cfg.eval.seed = s;
    }
    cfg.validate()?;
    let task = Task::from_config(&cfg);
    let starts = episode_starts(&task, cfg.eval.seed, Domain::Eval, cfg.eval.episodes);
    let refs = if a.no_reference {
        None
    } else {
        Some(cached_reference(&cfg, &task, &starts)?)
    };
    let record: Vec<usize> = (0..a.trajectories.min(starts.len())).collect();
    let mut reports = vec![];
    let (rep, roll) = evaluate(
        policy.as_mut(),
        &task,
        &starts,
        refs.as_deref(),
        &cfg,
        &record,
    )?;
    reports.push(rep);
    if a.baselines {
        let mut pursuit = PursuitPolicy::new(&task);
        let mut random = RandomPolicy::new(task.maneuvers.len(), cfg.eval.seed);
        for p in [&mut pursuit as &mut dyn Policy, &mut random] {
            reports.push(evaluate(p, &task, &starts, refs.as_deref(), &cfg, &[])?.0);
        }
    }
    print!("{}", eval::table(&reports));
    let doc = serde_json::json!({
        "policy": a.policy,
        "seed": cfg.eval.seed,
        "episodes": cfg.eval.episodes,
        "config_hash": crate::fingerprint::fnv1a(cfg.to_yaml().as_bytes()),
        "reports": reports,
    });
    crate::atomic::write(&a.out, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    println!("report: {}", a.out.display());
    if a.trajectories > 0 {
        let path = a.out.with_file_name("trajectories.json");
        let names = task.maneuvers.names();
        let eps: Vec<serde_json::Value> = record
            .iter()
            .map(|&i| {
                let e = roll.ends[i];
                serde_json::json!({
                    "episode": i, "outcome": e.outcome.name(), "steps": e.steps, "return": e.ret,
                    "reference_s": refs.as_ref().and_then(|r| r[i]),
                    "points": roll.trajectories.get(&i),
                })
            })
            .collect();
        let doc = serde_json::json!({"actions": names, "d_min": task.d_min, "half": task.half, "dt": task.dt, "episodes": eps});
        crate::atomic::write(&path, serde_json::to_string(&doc)?.as_bytes())?;
        println!("trajectories: {}", path.display());
    }
    Ok(())
}

/// Reference times depend only on the task and the episode list: they are cached in
/// `<logging.runs_dir>/.reference-cache/` under a hash of both.
fn cached_reference(
    cfg: &Config,
    task: &Task,
    starts: &[crate::sim::env::Start],
) -> Result<Vec<Option<f64>>> {
    let key = format!(
        "{}|{}|{}|{}",
        serde_yaml::to_string(&cfg.env)?,
        serde_yaml::to_string(&cfg.maneuvers)?,
        cfg.eval.seed,
        starts.len()
    );
    let path = Path::new(&cfg.logging.runs_dir)
        .join(".reference-cache")
        .join(format!(
            "{}.json",
            crate::fingerprint::fnv1a(key.as_bytes())
        ));
    if let Some(v) = std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice::<Vec<Option<f64>>>(&b).ok())
    {
        if v.len() == starts.len() {
            return Ok(v);
        }
    }
    let v = reference_with_progress(task, starts);
    // The cache is an optimisation: a read-only runs folder must not fail the eval.
    let _ = crate::atomic::write(&path, serde_json::to_string(&v)?.as_bytes());
    Ok(v)
}

fn reference_with_progress(task: &Task, starts: &[crate::sim::env::Start]) -> Vec<Option<f64>> {
    let pb = if std::io::stderr().is_terminal() {
        ProgressBar::new(starts.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template("minimum-time reference [{bar:30}] {pos}/{len} ETA {eta}")
            .expect("template"),
    );
    let mut out = Vec::with_capacity(starts.len());
    for chunk in starts.chunks(100) {
        out.extend(eval::reference_times(task, chunk));
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    out
}
